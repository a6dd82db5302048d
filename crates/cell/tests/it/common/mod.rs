//! Test fixtures: a small force controller for protocol-level loop tests, and helpers.
#![allow(dead_code)]

use nalgebra::SVector;
use railmill_cell::cell::{LoopConfig, RunReport, run_cell};
use railmill_cell::emulator::{
    FtEmuStats, FtEmulator, FtEmulatorConfig, PlantFeed, RsiEmuStats, RsiEmulator,
    RsiEmulatorConfig, SpringPlant,
};
use railmill_cell::netft::{NetFtConfig, NetFtDriver};
use railmill_cell::recorder::Recorder;
use railmill_cell::rsi_driver::{RsiConfig, RsiDriver};
use railmill_cell::rt::RtOptions;
use railmill_control::hw::JointCommand;
use railmill_control::{CycleInput, CycleOutput, CycleStep};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, MutexGuard};

/// A one-axis integral force controller: pushes joint `j` into a spring until the sensor
/// reads `f_ref` (the force is −F_z), while joint 0 feeds at `feed` m/s. Enough to exercise
/// the loop and the protocols; the paper's controller is `railmill-control`'s.
#[derive(Clone)]
pub struct TestForceController {
    pub j: usize,
    pub f_ref: f64,
    pub ki: f64,
    pub feed: f64,
    pub q0: SVector<f64, 7>,
    pub x_c: f64,
    pub s: f64,
    pub last_f: f64,
    pub steps: u64,
    pub on_step: Option<fn(u64)>,
    pub out: CycleOutput<7>,
}

impl TestForceController {
    pub fn new(q0: SVector<f64, 7>, j: usize) -> Self {
        Self {
            j,
            f_ref: 20.0,
            ki: 2e-5,
            feed: 0.005,
            q0,
            x_c: 0.0,
            s: 0.0,
            last_f: 0.0,
            steps: 0,
            on_step: None,
            out: CycleOutput::hold(q0, nalgebra::Isometry3::identity()),
        }
    }
}

impl CycleStep<7> for TestForceController {
    fn step(&mut self, input: &CycleInput<7>) -> &CycleOutput<7> {
        let (t, dt) = (input.t, input.dt);
        if let Some(s) = &input.sample {
            self.last_f = -s.force.z;
        }
        if let Some(f) = self.on_step {
            f(self.steps);
        }
        self.steps += 1;
        let e = self.f_ref - self.last_f;
        // a nonlinear, rounding-sensitive update, so replay has something to get wrong
        self.x_c += self.ki * e * dt * (1.0 + 0.1 * (t * 3.0).sin());
        self.s += self.feed * dt;
        let mut q = self.q0;
        q[0] += self.s;
        q[self.j] += self.x_c;
        let mut qd = SVector::zeros();
        qd[0] = self.feed;
        let o = &mut self.out;
        o.command = JointCommand { q, qd };
        o.controller.feed_speed = self.feed;
        o.controller.x_c = self.x_c;
        o.controller.f_n_ref = self.f_ref;
        o.s = self.s;
        o.wrench.force.y = self.last_f;
        o.controller.diag.m_d = e;
        o.controller.diag.c_d = e.exp2().ln_1p();
        o
    }
}

pub fn q0() -> SVector<f64, 7> {
    SVector::<f64, 7>::from_column_slice(&[1.0, 0.1, -0.5, 0.8, 0.0, 0.6, 0.0])
}

pub fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("railmill-cell-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Both emulators on 127.0.0.1 (free ports) serving one plant, and both real drivers
/// connected to them.
pub struct Rig {
    pub ft: FtEmulator,
    pub rsi: RsiEmulator,
    pub sensor: NetFtDriver,
    pub robot: RsiDriver,
    pub plant: Arc<Mutex<SpringPlant<7>>>,
}

/// A [`Rig`] around `plant`, the F/T emulator streaming at `ft_rate_hz`; the closures may
/// change the emulator settings (faults) before they start.
/// The last CPU this process may run on (`None` where the affinity cannot be read).
pub fn last_cpu() -> Option<usize> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most size_of bytes into it,
    // and CPU_ISSET reads within it for c < CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        (0..libc::CPU_SETSIZE as usize)
            .rev()
            .find(|&c| libc::CPU_ISSET(c, &set))
    }
}

/// The robot side plays a hard real-time controller that the loop must answer within its
/// 4 ms cycle: the robot thread at SCHED_FIFO 55 and the loop at 50, both on one CPU, where
/// permitted (else each falls back as `rt::apply` does). On one vCPU a hypervisor stall
/// ("steal") freezes the robot's clock together with the loop instead of letting it run on
/// while only the loop's vCPU is stalled; the robot, highest on its CPU, still preempts a
/// slow loop when its cycle is due. See `peers.rs` (`realtime_prefix`) for the measurements.
/// Returns (robot, loop).
pub fn colocated_rt() -> (RtOptions, RtOptions) {
    let cpu = last_cpu();
    let at = |prio| RtOptions {
        fifo_priority: Some(prio),
        cpu,
        ..RtOptions::none()
    };
    (at(55), at(50))
}

pub fn rig(
    plant: SpringPlant<7>,
    ft_rate_hz: f64,
    ft_cfg: impl FnOnce(&mut FtEmulatorConfig),
    rsi_cfg: impl FnOnce(&mut RsiEmulatorConfig),
) -> Rig {
    let plant = Arc::new(Mutex::new(plant));
    let mut fc = FtEmulatorConfig::loopback(ft_rate_hz);
    ft_cfg(&mut fc);
    let ft = FtEmulator::spawn(fc, PlantFeed::<7, _>(plant.clone())).unwrap();
    let sensor = NetFtDriver::connect(&NetFtConfig {
        address: "127.0.0.1".into(),
        rdt_port: ft.rdt_addr.port(),
        calib_port: ft.calib_addr.unwrap().port(),
        bind: "127.0.0.1:0".into(),
        ..NetFtConfig::default()
    })
    .unwrap();
    let robot = RsiDriver::bind(&RsiConfig {
        listen: "127.0.0.1:0".into(),
        robot_address: Some("127.0.0.1".into()),
        ..RsiConfig::default()
    })
    .unwrap();
    let mut rc = RsiEmulatorConfig::loopback(robot.local_addr().unwrap());
    rc.rt = colocated_rt().0;
    rsi_cfg(&mut rc);
    let rsi = RsiEmulator::spawn::<7, _>(rc, plant.clone()).unwrap();
    Rig {
        ft,
        rsi,
        sensor,
        robot,
        plant,
    }
}

impl Rig {
    /// The loop over this rig's drivers.
    pub fn run<C: CycleStep<7>>(
        &mut self,
        ctrl: &mut C,
        cfg: &LoopConfig,
        rec: Option<&mut Recorder>,
        stop: &AtomicBool,
    ) -> RunReport {
        run_cell(&mut self.sensor, &mut self.robot, ctrl, cfg, rec, stop).unwrap()
    }
}

/// Stops both emulators; their final counters.
pub fn finish(rig: Rig) -> (FtEmuStats, RsiEmuStats) {
    let Rig { ft, rsi, .. } = rig;
    (ft.shutdown(), rsi.shutdown())
}

/// The loop and protocol tests are timing-sensitive (robot-clocked at 4 ms on a shared
/// machine): each holds this for its whole run, so that no two of them, from any module of
/// this test binary, overlap.
static SERIAL: Mutex<()> = Mutex::new(());

/// Waits for the other timing-sensitive tests to finish; see [`SERIAL`].
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}
