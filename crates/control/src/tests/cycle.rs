//! The full control cycle ([`crate::ControlCycle`]) on the kinematic test cell ([`super::cell`]).

use super::cell::*;
use super::plant;
use crate::force_controller::{Controller, ForceController};
use crate::*;
use assert_no_alloc::assert_no_alloc;
use nalgebra::Vector3;
use railmill_robot::{RobotWorkspace, forward_kinematics};

/// The counting allocator `assert_no_alloc` checks against; without debug assertions (a
/// `--release` test run) the crate's default `disable_release` removes it and the check.
#[cfg(debug_assertions)]
#[global_allocator]
static A: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;

/// Run the cycle on the kinematic cell; surface at depth `depth` along n (m) below the path.
fn run(
    kind: ControllerKind,
    steps: usize,
    depth: f64,
    mut tamper: impl FnMut(usize, &mut Option<crate::hw::WrenchSample>),
) -> (Vec<CycleOutput<7>>, f64) {
    let m = robot();
    let path = line(&m);
    let p = ControlParams::default();
    let mut cyc = ControlCycle::new(&m, &p, kind, path, &m.home()).unwrap();
    let mut ws = RobotWorkspace::new(&m);
    let (mut q, mut qd) = (m.home(), nalgebra::SVector::<f64, 7>::zeros());
    let dt = p.loop_.dt_s;
    let mut outs = Vec::with_capacity(steps);
    let mut max_pose_err: f64 = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let tool = forward_kinematics(&m, &mut ws, &q);
        let x_n = (-Vector3::z()).dot(&(tool.translation.vector - path.p0));
        let f_n = if x_n > depth {
            60_000.0 * (x_n - depth)
        } else {
            0.0
        };
        // Force on the tool: −n·F_n (pushes out of the material) and −t·F_t.
        let f_world = Vector3::z() * f_n - Vector3::x() * (0.5 * f_n);
        let mut sample = if i % 10 == 0 {
            Some(sensor_reading(&m, &mut ws, &q, f_world, i as u64, t))
        } else {
            None
        };
        tamper(i, &mut sample);
        let st = state(q, qd, t);
        let out = *cyc.step(&input(t, dt, sample.as_ref(), &st));
        q = out.command.q;
        qd = out.command.qd;
        if i > 200 {
            let e =
                (out.pose_desired.translation.vector - out.pose_measured.translation.vector).norm();
            max_pose_err = max_pose_err.max(e);
        }
        outs.push(out);
    }
    (outs, max_pose_err)
}

#[test]
fn cycle_advances_path_follows_pose_and_makes_contact() {
    let (outs, err) = run(ControllerKind::Fdafc, 3000, 0.5e-3, |_, _| {});
    let last = outs.last().unwrap();
    println!(
        "s = {:.4} m, x_c = {:.3} mm, F_n = {:.2} N, pose error max {:.3} mm",
        last.s,
        last.controller.x_c * 1e3,
        last.wrench.normal(),
        err * 1e3
    );
    assert!(last.s > 0.005, "path advanced: {}", last.s);
    assert!(
        err < 1e-3,
        "task-space PD keeps the tool on the desired pose (max error {err})"
    );
    assert!(outs.iter().any(|o| o.in_contact), "reached the surface");
    assert_eq!(last.safety, SafetyState::Normal);
    assert!(outs.iter().all(|o| {
        o.command
            .q
            .iter()
            .chain(o.command.qd.iter())
            .all(|v| v.is_finite())
    }));
}

/// `ControlCycle::set_params` with a new `conditioning.deadband_n` in a cut: the conditioner's
/// deadband and the shared compensation (`conditioning.deadband_compensation`) change in the
/// same cycle, so every controller sees the same force as before and the command is the one of
/// the run without the change (to rounding); with the compensation off a controller sees the
/// step of the conditioned force.
#[test]
fn deadband_change_leaves_every_controller_unmoved() {
    let go = |kind: ControllerKind, compensate: bool, change: bool| {
        let m = robot();
        let path = line(&m);
        let mut p = ControlParams::default();
        p.conditioning.deadband_compensation = compensate;
        let mut q_p = p.clone();
        q_p.conditioning.deadband_n = 0.6;
        let mut cyc = ControlCycle::new(&m, &p, kind, path, &m.home()).unwrap();
        let mut ws = RobotWorkspace::new(&m);
        let (mut q, mut qd) = (m.home(), nalgebra::SVector::<f64, 7>::zeros());
        let dt = p.loop_.dt_s;
        let mut outs = Vec::new();
        for i in 0..3000 {
            if change && i == 2000 {
                cyc.set_params(&q_p).unwrap();
            }
            let t = i as f64 * dt;
            let tool = forward_kinematics(&m, &mut ws, &q);
            let x_n = (-Vector3::z()).dot(&(tool.translation.vector - path.p0));
            let f_n = if x_n > 0.5e-3 {
                60_000.0 * (x_n - 0.5e-3)
            } else {
                0.0
            };
            let f_world = Vector3::z() * f_n - Vector3::x() * (0.5 * f_n);
            let sample =
                (i % 10 == 0).then(|| sensor_reading(&m, &mut ws, &q, f_world, i as u64, t));
            let out = *cyc.step(&input(t, dt, sample.as_ref(), &state(q, qd, t)));
            q = out.command.q;
            qd = out.command.qd;
            outs.push(out);
        }
        outs
    };
    for (kind, compensate) in [
        (ControllerKind::Fdafc, true),
        (ControllerKind::FdafcPaper, true),
        (ControllerKind::PiAdmittance, true),
        (ControllerKind::PiAdmittanceGs, true),
        (ControllerKind::Railmill, true),
        (ControllerKind::Impedance, true),
        (ControllerKind::PiAdmittance, false),
    ] {
        let (a, b) = (go(kind, compensate, false), go(kind, compensate, true));
        assert!(
            a[1999].in_contact && a[1999].wrench.normal() > 5.0,
            "{kind}: in the cut"
        );
        let d = a[2000..]
            .iter()
            .zip(&b[2000..])
            .map(|(x, y)| {
                (x.controller.x_c - y.controller.x_c).abs()
                    + (x.controller.feed_speed - y.controller.feed_speed).abs()
            })
            .fold(0.0, f64::max);
        println!("{kind}: largest command difference after the deadband change {d:.3e}");
        if compensate {
            assert!(d < 1e-9, "{kind}: {d}");
        } else {
            assert!(
                d > 1e-7,
                "{kind}: uncompensated, it should see the step ({d})"
            );
        }
    }
}

#[test]
fn step_does_not_allocate() {
    let m = robot();
    let path = line(&m);
    let p = ControlParams::default();
    let mut ws = RobotWorkspace::new(&m);
    for kind in ControllerKind::ALL {
        let mut cyc = ControlCycle::new(&m, &p, kind, path, &m.home()).unwrap();
        let (mut q, mut qd) = (m.home(), nalgebra::SVector::<f64, 7>::zeros());
        let samples: Vec<_> = (0..500)
            .map(|i| sensor_reading(&m, &mut ws, &q, Vector3::z() * 40.0, i, 0.0))
            .collect();
        assert_no_alloc(|| {
            for (i, smp) in samples.iter().enumerate() {
                let st = state(q, qd, i as f64 * 1e-3);
                let out = cyc.step(&input(
                    i as f64 * 1e-3,
                    1e-3,
                    if i % 10 == 0 { Some(smp) } else { None },
                    &st,
                ));
                q = out.command.q;
                qd = out.command.qd;
            }
        });
    }
}

#[test]
fn nan_input_holds() {
    let (outs, _) = run(ControllerKind::Fdafc, 1500, 0.5e-3, |i, s| {
        if i == 1000 {
            if let Some(w) = s.as_mut() {
                w.force.x = f64::NAN;
            }
        }
    });
    let before = outs[999].controller;
    for o in &outs[1000..] {
        assert_eq!(o.safety, SafetyState::Hold);
        assert!((o.controller.x_c - before.x_c).abs() < 1e-12, "x_c frozen");
        assert!(o.command.q.iter().all(|v| v.is_finite()));
    }
    assert!(
        outs.last().unwrap().controller.feed_speed == 0.0,
        "feed ramped to zero"
    );
}

#[test]
fn stale_sensor_ramps_feed_and_retracts() {
    let (outs, _) = run(ControllerKind::Fdafc, 2500, 0.5e-3, |i, s| {
        if i >= 1000 {
            *s = None;
        }
    });
    // The last sample arrives at cycle 990; stale after stale_periods (5) × 10 ms.
    let k = outs
        .iter()
        .position(|o| o.safety == SafetyState::StaleRetract)
        .expect("stale detected");
    println!("stale detected at cycle {k}");
    assert!((1039..=1042).contains(&k), "{k}");
    let x0 = outs[k - 1].controller.x_c;
    let xe = outs.last().unwrap().controller.x_c;
    assert!(xe < x0 - 1e-3, "retracted along −n: {x0} → {xe}");
    let f = |j: usize| outs[j].controller.feed_speed;
    assert!(
        f(k + 1) > 0.0 || f(k) == 0.0,
        "feed ramps rather than jumps"
    );
    assert_eq!(f(outs.len() - 1), 0.0);
}

#[test]
fn force_limit_retracts_at_once() {
    let (outs, _) = run(ControllerKind::Impedance, 2000, 0.5e-3, |i, s| {
        if i == 1000 {
            if let Some(w) = s.as_mut() {
                w.force *= 50.0;
            }
        }
    });
    let k = outs
        .iter()
        .position(|o| o.safety == SafetyState::ForceRetract)
        .expect("force limit tripped");
    assert_eq!(k, 1000, "the raw reading trips the limit in the same cycle");
    assert_eq!(outs[k].controller.feed_speed, 0.0, "feed stops at once");
    assert!(
        outs[k + 1].controller.x_c < outs[k - 1].controller.x_c,
        "retracting"
    );
}

#[test]
#[ignore]
fn timing_breakdown() {
    use std::time::Instant;
    let m = robot();
    let mut ws = RobotWorkspace::new(&m);
    let q = m.home();
    let qd = nalgebra::SVector::<f64, 7>::repeat(0.01);
    let n = 20000;
    let mut res = railmill_robot::RedundancyResolver::new(&m, Default::default()).unwrap();
    let acc = nalgebra::Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(forward_kinematics(&m, &mut ws, &q));
    }
    println!("fk {:.0} ns", t0.elapsed().as_nanos() as f64 / n as f64);
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(railmill_robot::tool_jacobian(&m, &mut ws, &q));
    }
    println!("jac {:.0} ns", t0.elapsed().as_nanos() as f64 / n as f64);
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(res.acceleration(&m, &mut ws, &q, &qd, &acc));
    }
    println!(
        "resolver.acceleration {:.0} ns",
        t0.elapsed().as_nanos() as f64 / n as f64
    );
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(railmill_robot::rnea(&m, &mut ws, &q, &qd, &qd, None));
    }
    println!("rnea {:.0} ns", t0.elapsed().as_nanos() as f64 / n as f64);
    let p = ControlParams::default();
    for kind in [ControllerKind::Impedance, ControllerKind::Fdafc] {
        let mut c = Controller::new(kind, &p);
        let input = plant::steady_cut_input();
        let t0 = Instant::now();
        for _ in 0..n {
            std::hint::black_box(c.update(&input, 1e-3));
        }
        println!(
            "{kind} update {:.0} ns",
            t0.elapsed().as_nanos() as f64 / n as f64
        );
    }
    let mut b = crate::bench::BenchCycle::new(ControllerKind::Fdafc).unwrap();
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(b.step());
    }
    println!(
        "full cycle {:.0} ns",
        t0.elapsed().as_nanos() as f64 / n as f64
    );
}

/// The feed-forward equals the robot crate's RNEA with the contact wrench passed in.
#[test]
fn command_is_position_setpoints_independent_of_the_measured_state() {
    // A position interface: the set-points integrate the cycle's own commanded joint state
    // (closed-loop inverse kinematics of the command), so with the nominal path (no force
    // loop) a robot that lags behind or is displaced by the contact does not change them; and
    // the position set-point is the trapezoidal integral of the velocity set-point.
    let m = robot();
    let p = ControlParams::default();
    let q0 = m.home();
    let mut ws = RobotWorkspace::new(&m);
    let mut a = ControlCycle::new(&m, &p, ControllerKind::None, line(&m), &q0).unwrap();
    let mut b = ControlCycle::new(&m, &p, ControllerKind::None, line(&m), &q0).unwrap();
    let mut prev: Option<crate::hw::JointCommand<7>> = None;
    for i in 0..400u64 {
        let smp = sensor_reading(&m, &mut ws, &q0, Vector3::new(0.0, 0.0, 30.0), i, 0.0);
        let ca = a
            .step(&input(
                i as f64 * 1e-3,
                1e-3,
                Some(&smp),
                &state(q0, nalgebra::SVector::zeros(), 0.0),
            ))
            .command;
        // the second robot lags: it sits 0.5 mrad behind on every joint and moves
        let lag = nalgebra::SVector::<f64, 7>::repeat(-5e-4);
        let cb = b
            .step(&input(
                i as f64 * 1e-3,
                1e-3,
                Some(&smp),
                &state(q0 + lag, nalgebra::SVector::repeat(0.01), 0.0),
            ))
            .command;
        assert_eq!(
            ca, cb,
            "cycle {i}: the set-points follow the measured state"
        );
        if let Some(p) = prev {
            let integ = p.q + (p.qd + ca.qd) * 0.5e-3;
            assert!(
                (integ - ca.q).norm() < 1e-12,
                "cycle {i}: q is not the integral of qd"
            );
        }
        prev = Some(ca);
    }
    let moved = (prev.unwrap().q - q0).norm();
    assert!(moved > 1e-4, "the command moved along the path ({moved})");
}

#[test]
fn path_end_sets_done_and_stops_feed() {
    let m = robot();
    let mut path = line(&m);
    path.length = 0.001;
    let p = ControlParams::default();
    let mut cyc = ControlCycle::new(&m, &p, ControllerKind::None, path, &m.home()).unwrap();
    let (mut q, mut qd) = (m.home(), nalgebra::SVector::<f64, 7>::zeros());
    let mut done_at = None;
    let mut ws = RobotWorkspace::new(&m);
    for i in 0..2000 {
        let smp = sensor_reading(&m, &mut ws, &q, Vector3::zeros(), i, 0.0);
        let out = *cyc.step(&input(
            i as f64 * 1e-3,
            1e-3,
            Some(&smp),
            &state(q, qd, 0.0),
        ));
        q = out.command.q;
        qd = out.command.qd;
        if out.done && done_at.is_none() {
            done_at = Some(i);
            assert_eq!(out.controller.feed_speed, 0.0);
            assert!((out.s - 0.001).abs() < 1e-12);
        }
    }
    assert!(
        done_at.is_some(),
        "reached the end of a 1 mm edge at 5 mm/s"
    );
}
