//! `railmill emulate`: the protocol emulators (an F/T box, a KUKA RSI controller, both on one simulated world).

use super::{EmulateCmd, RsiArgs};
use crate::Ctx;
use crate::output::print_json;
use anyhow::{Context, bail};
use nalgebra::Vector3;
use railmill_cell::emulator::{
    EmulatedPlant, FtEmulator, FtEmulatorConfig, PlantFeed, RecordedFeed, RsiEmulator,
    RsiEmulatorConfig,
};
use railmill_cell::recorder::Log;
use railmill_cell::rt::{self};
use railmill_control::hw::{JointCommand, JointState, RobotLink};
use railmill_sim::Scenario;
use railmill_sim::run::{SimWorld, WorldPlant};
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The scenario of a cell run at the cell's control period: the control rate set to
/// 1/`period_s`, the physics sub-steps scaled so that the scenario's physics step (and the
/// arm-dynamics rate) stay what they were, the sensor and trace rates capped at the control
/// rate, the robot interface's cycle set to the cell's period. A scenario already at that rate is unchanged. Validated again afterwards.
pub fn cell_scenario(name_or_path: &str, period_s: f64) -> anyhow::Result<Scenario> {
    let mut sc = Scenario::load(name_or_path)?;
    let rate = 1.0 / period_s;
    let old = sc.control.rate_hz;
    if (old - rate).abs() > 1e-9 * rate {
        let scale = old / rate;
        let sub = (sc.plant.substeps as f64 * scale).round().max(1.0) as u32;
        let arm = (sc.plant.arm_substeps as f64 * scale).round().max(1.0) as u32;
        sc.control.rate_hz = rate;
        sc.plant.substeps = sub;
        sc.plant.arm_substeps = arm.min(sub);
        sc.sensor.rate_hz = sc.sensor.rate_hz.min(rate);
        sc.trace.rate_hz = sc.trace.rate_hz.min(rate);
        // the emulated robot's interface runs on the cell's cycle (RSI's IPO cycle): its
        // delay and filter stay as the scenario gives them
        sc.plant.interface.cycle_ms = 0.0;
    }
    sc.validate(&format!(
        "{name_or_path} at the cell's control period {period_s} s"
    ))?;
    Ok(sc)
}

/// The simulated world of railmill-sim (its plant) behind the emulators: the RSI emulator
/// writes the joint set-points to the plant's arm port and advances it one interpolation cycle
/// at a time (the emulator's clock); the F/T emulator streams the newest sample of the plant's
/// sensor port (sensor frame, tool weight and noise included, as a real sensor reads). The
/// plant's robot takes position set-points exactly as in `railmill simulate`: it computes its
/// own feed-forward of the commanded motion, as a robot controller does.
pub struct SimPlant {
    plant: WorldPlant,
}

impl SimPlant {
    /// The scenario's plant at rest at the robot's home posture (the start of the path),
    /// holding it against gravity, advanced one cycle so the sensor has a first sample.
    pub fn new(sc: &Scenario, cycle_s: f64) -> anyhow::Result<Self> {
        let SimWorld { mut plant, q0, .. } = SimWorld::build(sc)?;
        plant
            .arm
            .write_command(&JointCommand::hold(q0))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        plant.advance(cycle_s);
        Ok(Self { plant })
    }
}

impl EmulatedPlant<7> for SimPlant {
    fn command(&mut self, cmd: &JointCommand<7>) {
        // the simulated arm port never fails
        let _ = self.plant.arm.write_command(cmd);
    }
    fn advance(&mut self, dt: f64) {
        self.plant.advance(dt);
    }
    fn joint_state(&self) -> JointState<7> {
        let (q, qd) = self.plant.joints();
        JointState {
            q: *q,
            qd: *qd,
            t: self.plant.time(),
        }
    }
    fn wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        match self.plant.sensor.last() {
            Some(s) => (s.force, s.torque),
            None => (Vector3::zeros(), Vector3::zeros()),
        }
    }
}

fn parse_addr(what: &str, s: &str) -> anyhow::Result<SocketAddr> {
    s.parse()
        .with_context(|| format!("{what} {s:?} is not an IP:port"))
}

fn ft_config(
    host: &str,
    rdt: u16,
    calib: u16,
    http: u16,
    rate: f64,
) -> anyhow::Result<FtEmulatorConfig> {
    let ip: std::net::IpAddr = host
        .parse()
        .with_context(|| format!("host {host:?} is not an IP address"))?;
    let mut c = FtEmulatorConfig::loopback(rate);
    c.rdt_bind = SocketAddr::new(ip, rdt);
    c.calib_bind = Some(SocketAddr::new(ip, calib));
    c.http_bind = Some(SocketAddr::new(ip, http));
    Ok(c)
}

/// `--seconds` of an emulator, checked: `Duration::from_secs_f64` panics on a negative,
/// NaN or too large value.
fn emulator_seconds(seconds: Option<f64>) -> anyhow::Result<Option<f64>> {
    match seconds {
        Some(s) if !(s.is_finite() && s > 0.0 && s <= 1e6) => {
            bail!("--seconds {s}: allowed 0 < s ≤ 1e6 (leave it out to run until SIGINT/SIGTERM)")
        }
        other => Ok(other),
    }
}

/// What an F/T emulator failing to start was binding (an "Address already in use" of its
/// own names no address).
fn ft_spawn_context(c: &FtEmulatorConfig) -> String {
    let opt = |a: Option<SocketAddr>| a.map(|a| a.to_string()).unwrap_or_else(|| "-".into());
    format!(
        "starting the Net F/T emulator on RDT udp {}, calibration tcp {}, netftapi2.xml http {} (--rdt-port, --calib-port, --http-port; 0 = any free port)",
        c.rdt_bind,
        opt(c.calib_bind),
        opt(c.http_bind)
    )
}

/// What an RSI emulator failing to start was binding.
fn rsi_spawn_context(c: &RsiEmulatorConfig) -> String {
    format!("starting the RSI robot emulator on udp {} (--bind)", c.bind)
}

fn wait_until(
    seconds: Option<f64>,
    stop: &std::sync::atomic::AtomicBool,
    mut finished: impl FnMut() -> bool,
) {
    let end = seconds.map(|s| Instant::now() + Duration::from_secs_f64(s));
    while !stop.load(Ordering::Relaxed) && !finished() && end.is_none_or(|e| Instant::now() < e) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The simulated world of `--scenario` at the emulator's cycle, shared by its servers.
fn shared_plant(scenario: &str, cycle_s: f64) -> anyhow::Result<Arc<Mutex<SimPlant>>> {
    let sc =
        cell_scenario(scenario, cycle_s).with_context(|| format!("--scenario {scenario:?}"))?;
    Ok(Arc::new(Mutex::new(SimPlant::new(&sc, cycle_s)?)))
}

fn cycle_s(cycle_ms: f64) -> anyhow::Result<f64> {
    if !(cycle_ms.is_finite() && (0.5..=100.0).contains(&cycle_ms)) {
        bail!("--cycle-ms {cycle_ms}: allowed 0.5..=100");
    }
    Ok(cycle_ms * 1e-3)
}

/// Advances a plant nobody commands (the F/T emulator alone) in real time, on absolute
/// deadlines of `cycle_s`.
fn spawn_plant_clock(
    plant: Arc<Mutex<SimPlant>>,
    cycle_s: f64,
) -> (
    Arc<std::sync::atomic::AtomicBool>,
    std::thread::JoinHandle<()>,
) {
    let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f2 = flag.clone();
    let h = std::thread::spawn(move || {
        let mut timer = rt::DeadlineTimer::new(Duration::from_secs_f64(cycle_s));
        while !f2.load(Ordering::Relaxed) {
            timer.wait();
            plant
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .advance(cycle_s);
        }
    });
    (flag, h)
}

fn rsi_config(a: &RsiArgs) -> anyhow::Result<RsiEmulatorConfig> {
    cycle_s(a.cycle_ms)?;
    let mut c = RsiEmulatorConfig::loopback(parse_addr("--sensor", &a.sensor)?);
    c.bind = parse_addr("--bind", &a.bind)?;
    c.cycle_s = a.cycle_ms * 1e-3;
    c.ipoc_step = a.cycle_ms.round().max(1.0) as u64;
    c.timeout_packets = a.timeout_packets;
    // the robot's interpolation clock does not jitter by this machine's wake-up latency
    c.rt.wait = railmill_cell::rt::WaitStrategy::Hybrid;
    Ok(c)
}

pub fn emulate(ctx: Ctx, c: EmulateCmd) -> anyhow::Result<()> {
    emulator_seconds(match &c {
        EmulateCmd::FtSensor(a) => a.seconds,
        EmulateCmd::RobotRsi(a) => a.seconds,
        EmulateCmd::Cell(a) => a.rsi.seconds,
    })?;
    let stop =
        railmill_cell::signals::stop_on_signals().context("installing SIGINT/SIGTERM handlers")?;
    match c {
        EmulateCmd::FtSensor(a) => {
            let cfg = ft_config(&a.host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?;
            let ft_context = ft_spawn_context(&cfg);
            let mut plant_clock = None;
            let emu = match &a.replay {
                Some(p) => {
                    let log = Log::read(p)?;
                    let col = |n: &str| {
                        log.col(n)
                            .with_context(|| format!("{}: no column {n}", p.display()))
                    };
                    let (t, f0, present) = (col("t")?, col("sensor_fx")?, col("sample_present")?);
                    let samples: Vec<_> = (0..log.rows())
                        .map(|i| log.row(i))
                        .filter(|r| r[present] == 1.0)
                        .map(|r| {
                            (
                                r[t],
                                Vector3::new(r[f0], r[f0 + 1], r[f0 + 2]),
                                Vector3::new(r[f0 + 3], r[f0 + 4], r[f0 + 5]),
                            )
                        })
                        .collect();
                    if samples.is_empty() {
                        bail!("{}: the log has no sensor samples", p.display());
                    }
                    FtEmulator::spawn(cfg, RecordedFeed { samples }).context(ft_context)?
                }
                None => match &a.force {
                    Some(force) => {
                        if force.len() != 3 {
                            bail!("--force takes 3 values FX,FY,FZ (got {})", force.len());
                        }
                        if let Some((i, v)) = force.iter().enumerate().find(|(_, v)| !v.is_finite())
                        {
                            bail!(
                                "--force: value {} is {v}; it must be a finite force in N",
                                i + 1
                            );
                        }
                        let f = Vector3::new(force[0], force[1], force[2]);
                        FtEmulator::spawn(
                            cfg,
                            railmill_cell::emulator::FnFeed(move |_t| (f, Vector3::zeros())),
                        )
                        .context(ft_context)?
                    }
                    None => {
                        let cycle_s = cycle_s(a.cycle_ms)?;
                        let plant = shared_plant(&a.scenario, cycle_s)?;
                        plant_clock = Some(spawn_plant_clock(plant.clone(), cycle_s));
                        FtEmulator::spawn(cfg, PlantFeed::<7, _>(plant)).context(ft_context)?
                    }
                },
            };
            eprintln!(
                "Net F/T emulator: RDT udp {}, calibration tcp {}, netftapi2.xml http {}",
                emu.rdt_addr,
                emu.calib_addr.map(|a| a.to_string()).unwrap_or_default(),
                emu.http_addr.map(|a| a.to_string()).unwrap_or_default()
            );
            wait_until(a.seconds, &stop, || false);
            let s = emu.shutdown();
            if let Some((flag, h)) = plant_clock {
                flag.store(true, Ordering::SeqCst);
                let _ = h.join();
            }
            if ctx.json {
                print_json(&serde_json::json!({ "ft_sensor": s }))?;
            } else {
                outln!(
                    "served {} records, {} starts, {} stops, {} calibration, {} http",
                    s.records_sent,
                    s.starts,
                    s.stops,
                    s.calib_served,
                    s.http_served
                );
            }
        }
        EmulateCmd::RobotRsi(a) => {
            let cfg = rsi_config(&a)?;
            let plant = shared_plant(&a.scenario, cfg.cycle_s)?;
            let rsi_context = rsi_spawn_context(&cfg);
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant).context(rsi_context)?;
            eprintln!(
                "RSI robot emulator on {}, sending to {}",
                emu.addr, a.sensor
            );
            wait_until(a.seconds, &stop, || emu.is_finished());
            emu.stop_flag().store(true, Ordering::SeqCst);
            let s = emu.join();
            if ctx.json {
                print_json(&serde_json::json!({ "robot_rsi": s }))?;
            } else {
                outln!(
                    "{} cycles, {} accepted, {} late, {} invalid, broke off: {}",
                    s.cycles,
                    s.accepted,
                    s.late,
                    s.invalid,
                    s.broke_off
                );
            }
        }
        EmulateCmd::Cell(a) => {
            // One plant behind both protocols: the robot moves it over RSI (advancing it one
            // interpolation cycle per telegram), the sensor streams its sensor port.
            let cfg = rsi_config(&a.rsi)?;
            let plant = shared_plant(&a.rsi.scenario, cfg.cycle_s)?;
            let ft_cfg = ft_config(&a.ft_host, a.rdt_port, a.calib_port, a.http_port, a.rate_hz)?;
            let ft_context = ft_spawn_context(&ft_cfg);
            let ft =
                FtEmulator::spawn(ft_cfg, PlantFeed::<7, _>(plant.clone())).context(ft_context)?;
            let rsi_context = rsi_spawn_context(&cfg);
            let mut emu = RsiEmulator::spawn::<7, _>(cfg, plant.clone()).context(rsi_context)?;
            eprintln!(
                "cell emulator: RSI robot {} → {}, Net F/T RDT {} (calibration {})",
                emu.addr,
                a.rsi.sensor,
                ft.rdt_addr,
                ft.calib_addr.map(|x| x.to_string()).unwrap_or_default()
            );
            wait_until(a.rsi.seconds, &stop, || emu.is_finished());
            emu.stop_flag().store(true, Ordering::SeqCst);
            let rs = emu.join();
            let fs = ft.shutdown();
            let (force, _) = plant.lock().map(|p| p.wrench()).unwrap_or_default();
            if ctx.json {
                print_json(
                    &serde_json::json!({ "robot_rsi": rs, "ft_sensor": fs, "final_force_n": [force.x, force.y, force.z] }),
                )?;
            } else {
                outln!(
                    "RSI: {} cycles, {} accepted, {} late, {} invalid; RDT: {} records",
                    rs.cycles,
                    rs.accepted,
                    rs.late,
                    rs.invalid,
                    fs.records_sent
                );
            }
        }
    }
    Ok(())
}
