//! A real SIGTERM (and SIGINT) to the process while the loop runs through both protocols:
//! the cycle finishes, the loop safe-stops, RDT stop reaches the sensor, the log is complete.
//! The handlers are process-wide: no other test of this binary installs them or raises a signal.

use crate::common;

use common::{TestForceController, q0, tmp};
use railmill_cell::cell::{EndReason, LoopConfig, Mode, Watchdogs, log_columns};
use railmill_cell::emulator::SpringPlant;
use railmill_cell::recorder::{Log, LogFormat, Recorder};
use railmill_cell::rt::RtOptions;
use std::sync::atomic::Ordering;
use std::time::Duration;

#[test]
fn sigterm_and_sigint_stop_the_loop_safely() {
    let _serial = common::serial();
    let flag = railmill_cell::signals::stop_on_signals().unwrap();
    for sig in [libc::SIGTERM, libc::SIGINT] {
        flag.store(false, Ordering::SeqCst);
        let mut rig = common::rig(
            SpringPlant::new(q0(), 2, q0()[2], 1e4),
            1000.0,
            |_| {},
            |_| {},
        );
        let mut ctrl = TestForceController::new(q0(), 2);
        let bin = tmp(&format!("signal-{sig}.bin"));
        let mut rec =
            Recorder::create(&bin, LogFormat::Bin, 7, "", &log_columns::<7>(), 10_000).unwrap();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            // SAFETY: raise() sends a signal to this process; the handler only sets a flag.
            unsafe { libc::raise(sig) };
        });
        let lc = LoopConfig {
            period_s: 0.004,
            // This test is about the signals. The late-robot watchdog has its own test
            // (loop_faults::late_robot_stops_commanding_and_reports); its 20 ms default was
            // tripped here once in CI by a 24 ms stall of the normal-priority emulator thread.
            watchdogs: Watchdogs {
                robot_late_budget_ms: 500.0,
                ..Watchdogs::default()
            },
            rt: RtOptions::none(),
            max_cycles: Some(10_000),
            sensor_watchdog: true,
        };
        let rep = rig.run(&mut ctrl, &lc, Some(&mut rec), &flag);
        killer.join().unwrap();
        let rows = rec.rows();
        drop(rec);
        std::thread::sleep(Duration::from_millis(20));
        let (fs, _) = common::finish(rig);
        assert_eq!(rep.reason, EndReason::Interrupted, "signal {sig}: {rep:?}");
        assert_eq!(rep.final_mode, Mode::Stopped);
        assert!(
            rep.cycles < 200,
            "stopped within the safe-stop ramp: {rep:?}"
        );
        assert_eq!(fs.stops, 1, "RDT stop: {fs:?}");
        assert_eq!(Log::read(&bin).unwrap().rows() as u64, rows);
        assert_eq!(rows, rep.cycles, "log flushed on the way out");
    }
}
