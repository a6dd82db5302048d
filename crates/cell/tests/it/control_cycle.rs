//! railmill-control's ControlCycle (FDAFC) inside the cell loop, through both real protocols
//! against the emulators; its log replays bit-identically and the loop does not allocate.
//! (The emulated plant here is the joint-spring test plant, not the simulated milling cell:
//! this checks the wiring, timing, recording and replay of the real controller, not its
//! force tracking.)

use crate::common;

use railmill_cell::cell::{EndReason, LoopConfig, Watchdogs, log_columns};
use railmill_cell::emulator::SpringPlant;
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::replay::replay;
use railmill_control::bench::StraightEdge;
use railmill_control::{ControlCycle, ControlParams, ControllerKind};
use railmill_robot::{Robot7, RobotWorkspace, forward_kinematics};
use std::sync::atomic::AtomicBool;

pub(crate) fn controller(m: &Robot7) -> ControlCycle<7, StraightEdge> {
    let q = m.home();
    let mut ws = RobotWorkspace::new(m);
    let tool = forward_kinematics(m, &mut ws, &q);
    let path = StraightEdge {
        p0: tool.translation.vector,
        length: 1.0,
    };
    let cycle = ControlCycle::new(
        m,
        &ControlParams::default(),
        ControllerKind::Fdafc,
        path,
        &q,
    )
    .unwrap();
    // the cell owns the stale-sensor window (10 cycles of 4 ms), as a cell file's facts say
    let mut cycle = cycle;
    cycle.set_stale_owner(&railmill_control::CellFacts {
        control_period_s: 0.004,
        sensor_period_s: 0.01,
        flutes: 4,
        spindle_rpm: 24000.0,
        feed_mm_s: 5.0,
        stale_after_s: Some(10.0 * 0.004),
    });
    cycle
}

#[test]
fn fdafc_cycle_runs_through_both_protocols_and_replays_bit_identically() {
    let _serial = common::serial();
    let m = Robot7::preset("paper-7dof").unwrap();
    let q0 = m.home();
    // a spring on joint 3 pushing back 2e4 N/rad beyond the start posture, a 100 Hz sensor
    let mut rig = common::rig(
        SpringPlant::new(q0, 2, q0[2] - 1e-4, 2e4),
        100.0,
        |_| {},
        |_| {},
    );
    let mut ctrl = controller(&m);
    let bin = common::tmp("fdafc.bin");
    let mut rec = Recorder::create(&bin, LogFormat::Bin, 7, "", &log_columns::<7>(), 50).unwrap();
    let lc = LoopConfig {
        period_s: 0.004,
        // a 100 Hz sensor in a 250 Hz loop: 2-3 cycles between samples
        watchdogs: Watchdogs {
            sensor_stale_periods: 10,
            ..Watchdogs::default()
        },
        // below the robot emulator, on its CPU (common::colocated_rt)
        rt: common::colocated_rt().1,
        max_cycles: Some(300),
        sensor_watchdog: true,
    };
    let rep = rig.run(&mut ctrl, &lc, Some(&mut rec), &AtomicBool::new(false));
    drop(rec);
    let rs = rig.rsi.stats();
    common::finish(rig);
    assert_eq!(rep.reason, EndReason::CycleLimit, "{rep:?}");
    // one late for the loop's end (see loop_faults.rs)
    assert!(rs.late <= 1 && rs.invalid == 0, "{rs:?}");
    assert_eq!(rep.stale_events, 0, "{rep:?}");
    let log = Log::read(&bin).unwrap();
    let r = replay::<7, _>(&log, &mut controller(&m)).unwrap();
    assert!(r.bit_identical, "{r:?}");
    assert_eq!(r.stepped as u64, rep.run_cycles);
    // the controller really ran: the path advanced
    let s = log.col("s").unwrap();
    assert!(log.row(log.rows() - 1)[s] > 0.0, "path did not advance");
}

/// A sensor that stops streaming after 0.5 s, under the control cycle in the cell: the cycle's
/// safety monitor (the one supervisor) counts the cell's window (10 cycles), ramps the feed to
/// zero and retracts along −n down to `safety.x_c_min_mm`; the loop then safe-stops and
/// reports the stale sensor. The log shows Run → Retract → SafeStop → Stopped.
#[test]
fn a_stale_sensor_is_the_monitors_retract_then_a_safe_stop() {
    let _serial = common::serial();
    let m = Robot7::preset("paper-7dof").unwrap();
    let q0 = m.home();
    let mut rig = common::rig(
        SpringPlant::new(q0, 2, q0[2] - 1e-4, 2e4),
        100.0,
        |f| f.faults.stall_after_s = Some(0.5),
        |_| {},
    );
    let mut ctrl = controller(&m);
    let bin = common::tmp("stale-cycle.bin");
    let mut rec = Recorder::create(&bin, LogFormat::Bin, 7, "", &log_columns::<7>(), 50).unwrap();
    let lc = LoopConfig {
        period_s: 0.004,
        watchdogs: Watchdogs {
            sensor_stale_periods: 10,
            ..Watchdogs::default()
        },
        rt: common::colocated_rt().1,
        max_cycles: Some(5000),
        sensor_watchdog: true,
    };
    let rep = rig.run(&mut ctrl, &lc, Some(&mut rec), &AtomicBool::new(false));
    drop(rec);
    let (ft, _) = common::finish(rig);
    assert_eq!(rep.reason, EndReason::SensorStale, "{rep:?}");
    assert_eq!(rep.stale_events, 1, "{rep:?}");
    assert!(ft.stops >= 1);
    let log = Log::read(&bin).unwrap();
    let col = |n: &str| log.col(n).unwrap();
    let (mode, x_c, feed) = (col("mode"), col("x_c"), col("feed_speed"));
    let mut seq: Vec<i32> = Vec::new();
    for i in 0..log.rows() {
        let md = log.row(i)[mode] as i32;
        if seq.last() != Some(&md) {
            seq.push(md);
        }
    }
    if seq.first() == Some(&6) {
        seq.remove(0); // the start phase (until the first sample), when there was one
    }
    assert_eq!(seq, vec![0, 3, 4, 5], "modes in order");
    // the retract: from where x_c was down to x_c_min, the feed at zero at its end
    let first = (0..log.rows()).find(|&i| log.row(i)[mode] == 3.0).unwrap();
    let last = (0..log.rows()).rfind(|&i| log.row(i)[mode] == 3.0).unwrap();
    let x_min = ControlParams::default().safety.x_c_min_mm * 1e-3;
    assert!(
        log.row(first)[x_c] > x_min + 1e-3,
        "{}",
        log.row(first)[x_c]
    );
    assert!(
        (log.row(last)[x_c] - x_min).abs() < 1e-9,
        "{}",
        log.row(last)[x_c]
    );
    assert_eq!(log.row(last)[feed], 0.0);
    // the stall was seen within the window: the retract started ≤ 10 cycles after the last
    // sample (plus the sample period)
    let present = col("sample_present");
    let last_sample = (0..first).rfind(|&i| log.row(i)[present] == 1.0).unwrap();
    assert!(first - last_sample <= 11, "{last_sample} → {first}");
}
