//! The whole loop on loopback through both real protocols (Net F/T RDT + KUKA RSI) against
//! the emulators serving one plant: normal pass, each fault injected and handled, SIGINT-style
//! stop, replay bit-identity, and no allocation inside the loop.

use crate::common;

use common::{Rig, TestForceController, finish, q0, tmp};
use railmill_cell::cell::{EndReason, LoopConfig, Mode, RunReport, Watchdogs};
use railmill_cell::emulator::{FtEmulatorConfig, RsiEmuStats, RsiEmulatorConfig, SpringPlant};
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::replay::replay;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

// ---- a per-thread counting allocator: counts what the loop thread allocates
struct Counting;
thread_local! { static ALLOCS: Cell<u64> = const { Cell::new(0) }; }
// SAFETY: forwards to the system allocator unchanged; only bumps a thread-local counter
// (const-initialised, no destructor, so touching it cannot allocate or recurse).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

static AT_STEP_10: AtomicU64 = AtomicU64::new(u64::MAX);
static AT_STEP_150: AtomicU64 = AtomicU64::new(u64::MAX);
fn count_allocs(step: u64) {
    let n = ALLOCS.with(|c| c.get());
    if step == 10 {
        AT_STEP_10.store(n, Ordering::SeqCst);
    }
    if step == 150 {
        AT_STEP_150.store(n, Ordering::SeqCst);
    }
}

const J: usize = 2; // the joint pushing into the spring
const K: f64 = 1e4; // N per rad of penetration

fn rig(
    ft_cfg: impl FnOnce(&mut FtEmulatorConfig),
    rsi_cfg: impl FnOnce(&mut RsiEmulatorConfig),
) -> Rig {
    common::rig(
        SpringPlant::new(q0(), J, q0()[J], K),
        1000.0,
        ft_cfg,
        rsi_cfg,
    )
}

fn loop_cfg(max_cycles: u64) -> LoopConfig {
    LoopConfig {
        period_s: 0.004,
        watchdogs: Watchdogs {
            sensor_stale_periods: 10,
            ..Watchdogs::default()
        },
        // SCHED_FIFO where permitted (as in production), on the robot emulator's CPU, below it
        rt: common::colocated_rt().1,
        max_cycles: Some(max_cycles),
        sensor_watchdog: true,
    }
}

fn controller() -> TestForceController {
    let mut c = TestForceController::new(q0(), J);
    c.ki = 5e-4;
    c
}

/// Runs the loop; returns its report and the robot emulator's counters at the moment the
/// loop ended (afterwards nobody answers the robot, which then counts late telegrams).
fn run(
    rig: &mut Rig,
    ctrl: &mut TestForceController,
    cfg: &LoopConfig,
    rec: Option<&mut Recorder>,
    stop: &AtomicBool,
) -> (RunReport, RsiEmuStats) {
    let rep = rig.run(ctrl, cfg, rec, stop);
    (rep, rig.rsi.stats())
}

/// At the loop's end the robot may already have sent the next telegram, which nobody
/// answers: one late telegram is the loop's end, not a fault. Every other telegram must have
/// been answered in its cycle, validly, from the right peer, and the robot must not have
/// broken off. No late answer is allowed: the emulator thread and the loop share one CPU, the
/// robot above the loop (`common::colocated_rt`).
fn assert_robot_answered(rsi: &RsiEmuStats) {
    assert!(
        rsi.late <= 1 && rsi.invalid == 0 && rsi.foreign == 0 && !rsi.broke_off,
        "{rsi:?}"
    );
}

#[test]
fn a_pass_through_both_protocols_tracks_force_records_and_replays_bit_identically() {
    let _serial = common::serial();
    let mut r = rig(|_| {}, |_| {});
    let mut ctrl = controller();
    ctrl.on_step = Some(count_allocs);
    let cols = railmill_cell::cell::log_columns::<7>();
    let bin = tmp("pass.bin");
    let csv = tmp("pass.csv");
    let mut rec = Recorder::create(
        &bin,
        LogFormat::Bin,
        7,
        "[cell]\nname = \"test\"\n",
        &cols,
        50,
    )
    .unwrap();
    let stop = AtomicBool::new(false);
    let (rep, rsi) = run(&mut r, &mut ctrl, &loop_cfg(400), Some(&mut rec), &stop);
    drop(rec);
    let plant_force = {
        let p = r.plant.lock().unwrap();
        (p.q[J] - q0()[J]).max(0.0) * K
    };
    let sensor_stats = *r.sensor.stats();
    let robot_stats = *r.robot.stats();
    let (ft, _) = finish(r);
    assert_eq!(rep.reason, EndReason::CycleLimit, "{rep:?}");
    assert_eq!(rep.final_mode, Mode::Stopped);
    // robot-clocked: every telegram answered in its cycle, none rejected
    assert_robot_answered(&rsi);
    assert!(rsi.accepted >= 400, "{rsi:?}");
    assert_eq!(
        robot_stats.malformed + robot_stats.foreign,
        0,
        "{robot_stats:?}"
    );
    // A telegram superseded before it was answered means the loop thread was held up for
    // more than a cycle (seen on the shared 2-core VM at load ~11); tolerated at 1 %.
    assert!(
        robot_stats.unanswered <= 1 + robot_stats.telegrams / 100,
        "{robot_stats:?}"
    );
    // the sensor stream: nothing lost, stopped at the end
    assert_eq!(
        sensor_stats.lost + sensor_stats.malformed,
        0,
        "{sensor_stats:?}"
    );
    assert!(ft.stops >= 1, "RDT stop sent on shutdown: {ft:?}");
    // the integral force loop converged: time constant 1/(ki K) = 0.2 s, 1.6 s run
    assert!(
        (plant_force - 20.0).abs() < 1.5,
        "force at the end {plant_force} N"
    );
    // nothing allocated on the loop thread between the 10th and the 150th cycle
    let (a, b) = (
        AT_STEP_10.load(Ordering::SeqCst),
        AT_STEP_150.load(Ordering::SeqCst),
    );
    assert!(a != u64::MAX && b != u64::MAX);
    assert_eq!(b - a, 0, "allocations inside the loop");

    // replay: bit-identical from the binary log, and from a CSV copy of it
    let log = Log::read(&bin).unwrap();
    assert_eq!(log.rows() as u64, rep.cycles);
    let rr = replay::<7, _>(&log, &mut controller()).unwrap();
    assert!(
        rr.bit_identical && rr.stepped as u64 == rep.run_cycles,
        "{rr:?}"
    );
    // ... and from a CSV and an MCAP copy (MCAP: a JSON message per signal group and row).
    // The copy writes as fast as it can, faster than the writer encodes: a ring as long as
    // the log, so that no row is dropped (the recorder drops rather than wait).
    let copy = |path: &std::path::Path, fmt: LogFormat| {
        let mut c = Recorder::with_ring(
            path,
            fmt,
            7,
            &log.config_toml,
            &log.columns,
            100,
            log.rows() as u32,
        )
        .unwrap();
        for i in 0..log.rows() {
            c.write(log.row(i)).unwrap();
        }
        c.close().unwrap();
        assert_eq!((c.rows(), c.dropped()), (log.rows() as u64, 0), "{fmt:?}");
        let back = Log::read(path).unwrap();
        assert_eq!((back.rows(), &back.columns), (log.rows(), &log.columns));
        assert!(!back.partial_last_row);
        let bits = |d: &[f64]| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert!(
            bits(&back.data) == bits(&log.data),
            "{fmt:?}: the values, exactly"
        );
        back
    };
    for (path, fmt) in [(csv, LogFormat::Csv), (tmp("pass.mcap"), LogFormat::Mcap)] {
        let back = copy(&path, fmt);
        let rr = replay::<7, _>(&back, &mut controller()).unwrap();
        assert!(
            rr.bit_identical && rr.stepped as u64 == rep.run_cycles,
            "{fmt:?}: {rr:?}"
        );
    }
    // and the check can fail: a controller with a gain changed in the last bit
    let mut other = controller();
    other.ki = f64::from_bits(other.ki.to_bits() + 1);
    let bad = replay::<7, _>(&log, &mut other).unwrap();
    assert!(!bad.bit_identical && bad.mismatches > 0, "{bad:?}");
}

/// A robot link that refuses its 31st command: the loop ends in that error, and still ends
/// the sensor stream and closes the log, whose 30 rows are on disk with the format's end
/// (MCAP's footer) written; the recorder refuses rows after that.
#[test]
fn a_loop_ended_by_an_error_ends_the_stream_and_closes_the_log() {
    use railmill_cell::cell::{CellError, CellRobot, CellSensor, log_columns, run_cell};
    use railmill_cell::recorder::LogError;
    use railmill_cell::rt::RtOptions;
    use railmill_control::hw::{
        ForceTorqueSource, JointCommand, JointState, RobotLink, WrenchSample,
    };
    struct Flaky(u32);
    impl RobotLink<7> for Flaky {
        type Error = std::io::Error;
        fn read_state(&mut self) -> Result<JointState<7>, Self::Error> {
            Ok(JointState {
                q: q0(),
                qd: nalgebra::SVector::zeros(),
                t: 0.0,
            })
        }
        fn write_command(&mut self, _: &JointCommand<7>) -> Result<(), Self::Error> {
            self.0 += 1;
            if self.0 > 30 {
                return Err(std::io::Error::other("link down"));
            }
            Ok(())
        }
    }
    impl CellRobot<7> for Flaky {}
    #[derive(Default)]
    struct Counted {
        begins: u32,
        ends: u32,
    }
    impl ForceTorqueSource for Counted {
        type Error = std::convert::Infallible;
        fn poll(&mut self) -> Result<Option<WrenchSample>, Self::Error> {
            Ok(None)
        }
    }
    impl CellSensor for Counted {
        fn begin(&mut self) -> Result<(), Self::Error> {
            self.begins += 1;
            Ok(())
        }
        fn end(&mut self) -> Result<(), Self::Error> {
            self.ends += 1;
            Ok(())
        }
    }
    let mut ctrl = controller();
    let cols = log_columns::<7>();
    let p = tmp("error-end.mcap");
    // batches of 1000 and no timed flush: the 30 rows reach the file only by the close
    let mut rec = Recorder::create(&p, LogFormat::Mcap, 7, "", &cols, 1000).unwrap();
    rec.set_flush_interval(Duration::from_secs(3600));
    let cfg = LoopConfig {
        period_s: 0.001,
        watchdogs: Watchdogs::default(),
        rt: RtOptions::none(),
        max_cycles: Some(1000),
        sensor_watchdog: false,
    };
    let mut sensor = Counted::default();
    let e = run_cell(
        &mut sensor,
        &mut Flaky(0),
        &mut ctrl,
        &cfg,
        Some(&mut rec),
        &AtomicBool::new(false),
    )
    .unwrap_err();
    assert!(
        matches!(&e, CellError::Robot(m) if m.contains("link down")),
        "{e}"
    );
    assert_eq!((sensor.begins, sensor.ends), (1, 1), "RDT start and stop");
    assert_eq!(rec.rows(), 30);
    assert!(matches!(
        rec.write(&vec![0.0; cols.len()]),
        Err(LogError::Closed { .. })
    ));
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(
        &bytes[bytes.len() - 8..],
        railmill_cell::mcap_log::MAGIC,
        "MCAP footer"
    );
    let log = Log::read(&p).unwrap();
    assert_eq!((log.rows(), log.partial_last_row), (30, false));
}

#[test]
fn late_robot_stops_commanding_and_reports() {
    let _serial = common::serial();
    let mut r = rig(
        |_| {},
        |c| {
            c.faults.pause_after_s = Some(0.3);
            c.faults.pause_for_s = 0.5;
        },
    );
    let mut ctrl = controller();
    let stop = AtomicBool::new(false);
    let (rep, _) = run(&mut r, &mut ctrl, &loop_cfg(5000), None, &stop);
    let replies_at_end = r.robot.stats().replies;
    std::thread::sleep(Duration::from_millis(600)); // the robot comes back; nobody answers it
    let (ft, rsi) = finish(r);
    assert_eq!(rep.reason, EndReason::RobotLate, "{rep:?}");
    assert!(rep.robot_silent_ms >= 20.0, "{rep:?}");
    assert!(rep.cycles < 120, "{rep:?}");
    assert!(
        rsi.late > 0,
        "after the loop stopped the robot sees no answers (it would break off): {rsi:?}"
    );
    assert!(
        replies_at_end as f64 <= rep.cycles as f64,
        "no commands after the stop"
    );
    assert!(ft.stops >= 1, "RDT stop still sent: {ft:?}");
}

#[test]
fn interrupt_finishes_the_cycle_safe_stops_sends_rdt_stop_and_flushes() {
    let _serial = common::serial();
    let mut r = rig(|_| {}, |_| {});
    let mut ctrl = controller();
    let bin = tmp("sigint.bin");
    let cols = railmill_cell::cell::log_columns::<7>();
    let mut rec = Recorder::create(&bin, LogFormat::Bin, 7, "", &cols, 1000).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        s2.store(true, Ordering::SeqCst);
    });
    let (rep, rsi) = run(&mut r, &mut ctrl, &loop_cfg(100_000), Some(&mut rec), &stop);
    t.join().unwrap();
    let rows = rec.rows();
    drop(rec);
    let (ft, _) = finish(r);
    assert_eq!(rep.reason, EndReason::Interrupted, "{rep:?}");
    assert_eq!(rep.final_mode, Mode::Stopped);
    assert_eq!(ft.stops, 1, "RDT stop sent once: {ft:?}");
    assert_robot_answered(&rsi);
    // flushed: every cycle is in the file although flush_every (1000) was never reached
    let log = Log::read(&bin).unwrap();
    assert_eq!(log.rows() as u64, rows);
    assert_eq!(rows, rep.cycles);
    // the safe stop ramps the feed down: the last command rows do not move
    let q1 = log.col("cmd_q1").unwrap();
    let n = log.rows();
    assert_eq!(log.row(n - 1)[q1], log.row(n - 2)[q1]);
}
