use crate::common;
use railmill_control::controller::*;
use railmill_control::safety::*;
use railmill_control::{ControlParams, Controller};

fn monitor() -> SafetyMonitor {
    SafetyMonitor::new(SafetyCfg::from_params(&ControlParams::default()))
}
const OK: SafetyInput = SafetyInput {
    finite: true,
    new_sample: true,
    force_norm: 10.0,
};

#[test]
fn max_offset_and_max_feed_never_exceeded() {
    let mut s = monitor();
    let c = s.cfg;
    for (feed, x) in [
        (1.0, 1.0),
        (-1.0, -1.0),
        (0.004, 0.001),
        (f64::MAX, f64::MAX),
    ] {
        assert!(s.check(&OK, 1e-3));
        let p = ControllerOutput {
            feed_speed: feed,
            x_c: x,
            ..Default::default()
        };
        let o = s.supervise(Some(&p), 1e-3);
        assert!(
            o.feed_speed >= 0.0 && o.feed_speed <= c.max_feed,
            "feed {}",
            o.feed_speed
        );
        assert!(o.x_c >= c.x_min && o.x_c <= c.x_max, "x_c {}", o.x_c);
        assert_eq!(o.diag.x_c_saturated, x != 0.001);
    }
}

#[test]
fn nan_holds_and_latches() {
    let mut s = monitor();
    s.check(&OK, 1e-3);
    s.supervise(
        Some(&ControllerOutput {
            feed_speed: 0.005,
            x_c: 0.001,
            ..Default::default()
        }),
        1e-3,
    );
    assert!(!s.check(
        &SafetyInput {
            finite: false,
            ..OK
        },
        1e-3
    ));
    let o = s.supervise(None, 1e-3);
    assert_eq!(o.diag.safety, SafetyState::Hold);
    assert_eq!(o.x_c, 0.001);
    assert!(
        o.feed_speed < 0.005 && o.feed_speed > 0.0,
        "feed ramps: {}",
        o.feed_speed
    );
    // Latched even when the input is fine again, until reset.
    assert!(!s.check(&OK, 1e-3));
    s.reset();
    assert!(s.check(&OK, 1e-3));
    // A non-finite controller output is caught too.
    let o = s.supervise(
        Some(&ControllerOutput {
            x_c: f64::NAN,
            ..Default::default()
        }),
        1e-3,
    );
    assert_eq!(o.diag.safety, SafetyState::Hold);
    assert!(o.x_c.is_finite());
}

#[test]
fn stale_and_force_limit() {
    let mut s = monitor();
    let stale = s.cfg.stale_time;
    s.check(&OK, 1e-3);
    s.supervise(
        Some(&ControllerOutput {
            feed_speed: 0.005,
            x_c: 0.002,
            ..Default::default()
        }),
        1e-3,
    );
    let mut k = 0;
    while s.check(
        &SafetyInput {
            new_sample: false,
            ..OK
        },
        1e-3,
    ) {
        k += 1;
        s.supervise(
            Some(&ControllerOutput {
                feed_speed: 0.005,
                x_c: 0.002,
                ..Default::default()
            }),
            1e-3,
        );
    }
    assert_eq!(k, (stale / 1e-3).round() as usize);
    let o = s.supervise(None, 1e-3);
    assert_eq!(o.diag.safety, SafetyState::StaleRetract);
    assert!(o.x_c < 0.002 && o.feed_speed > 0.0 && o.feed_speed < 0.005);
    // Force limit wins over stale and stops the feed at once.
    let mut s = monitor();
    s.check(&OK, 1e-3);
    s.supervise(
        Some(&ControllerOutput {
            feed_speed: 0.005,
            x_c: 0.002,
            ..Default::default()
        }),
        1e-3,
    );
    assert!(!s.check(
        &SafetyInput {
            force_norm: 1e4,
            ..OK
        },
        1e-3
    ));
    let o = s.supervise(None, 1e-3);
    assert_eq!(
        (o.diag.safety, o.feed_speed),
        (SafetyState::ForceRetract, 0.0)
    );
    assert!(o.x_c < 0.002);
}

/// Per-cycle change of the command (Δx_c, Δfeed) for cycles 1000..3000, with a parameter
/// change to `q` at cycle 1000 (q = p: no change).
fn steps_after_change(
    kind: ControllerKind,
    p: &ControlParams,
    q: &ControlParams,
) -> (Vec<(f64, f64)>, ControllerOutput) {
    let mut c = Controller::new(kind, p);
    let input = common::steady_cut_input();
    let mut last = c.update(&input, 1e-3);
    let mut steps = Vec::new();
    for i in 0..3000 {
        if i == 1000 {
            c.set_params(q);
        }
        let o = c.update(&input, 1e-3);
        if i >= 1000 {
            steps.push((o.x_c - last.x_c, o.feed_speed - last.feed_speed));
        }
        last = o;
    }
    (steps, last)
}

/// Max per-cycle command step caused by the change: |Δx_c − Δx_c⁰| + |Δfeed − Δfeed⁰| against
/// the same run without a change (the input is a fixed force that does not respond to x_c, so
/// an integrating controller moves steadily on its own; that motion is not the bump).
fn max_bump(kind: ControllerKind, p: &ControlParams, q: &ControlParams) -> (f64, ControllerOutput) {
    let (base, _) = steps_after_change(kind, p, p);
    let (st, last) = steps_after_change(kind, p, q);
    let bump = st
        .iter()
        .zip(&base)
        .map(|(a, b)| (a.0 - b.0).abs() + (a.1 - b.1).abs())
        .fold(0.0, f64::max);
    (bump, last)
}

#[test]
fn parameter_change_is_bumpless() {
    let p = ControlParams::default();
    let mut q = p.clone();
    q.impedance.k_d_n_per_m *= 3.0;
    q.impedance.c_d_ns_per_m *= 0.5;
    q.pi_admittance.kp_m_per_s_n *= 3.0;
    q.tangential.time_constant_s *= 0.3;
    q.normal.eta_k_per_s *= 2.0;
    q.normal.bandwidth_min_hz *= 0.5;
    q.normal.bandwidth_max_hz *= 0.5;
    let mut abrupt = q.clone();
    abrupt.slew.time_constant_s = 0.0;
    for kind in ControllerKind::ALL {
        let (slewed, last) = max_bump(kind, &p, &q);
        let (jump, _) = max_bump(kind, &p, &abrupt);
        println!(
            "{kind}: max command step after the change {slewed:.3e} (abrupt switch: {jump:.3e})"
        );
        // Never faster than 10 mm/s of command motion per cycle, and never worse than switching.
        assert!(slewed <= 1e-5 + 1e-12, "{kind}: {slewed}");
        assert!(slewed <= jump + 1e-12, "{kind}: {slewed} vs {jump}");
        if kind == ControllerKind::Impedance {
            // The gains did reach the new values.
            assert!(
                (last.diag.k_d - q.impedance.k_d_n_per_m).abs() < 1e-3 * q.impedance.k_d_n_per_m
            );
        }
    }
}

/// The at-rest rule and the re-placement (`normal.estimator_rest_decrease`, `normal.reschedule_on_estimate`)
/// turned off, and on again, while running in a steady cut: the switch itself changes nothing
/// (the command is the one of the run without the change, to the bit here: no state is reset;
/// the rule starts from the estimate it finds and the re-placement scales only on a later
/// at-rest softening).
#[test]
fn estimator_rest_switches_change_bumplessly() {
    let p = ControlParams::default();
    let mut off = p.clone();
    off.normal.estimator_rest_decrease = false;
    off.normal.reschedule_on_estimate = false;
    for kind in [ControllerKind::FdafcNormal, ControllerKind::Fdafc] {
        for (from, to) in [(&p, &off), (&off, &p)] {
            let (step, _) = max_bump(kind, from, to);
            println!("{kind}: command difference after switching {step:.3e} m");
            assert!(step <= 1e-12, "{kind}: {step}");
        }
    }
}

/// The shared switch `conditioning.deadband_compensation` turned off, and on again, while
/// running in a steady cut. The compensation is the inverse of the conditioning's map, not a
/// gain, so it changes at once (it must match the conditioning's deadband in every cycle;
/// `ControlCycle::set_params` changes both together, tested in
/// `cycle::deadband_change_leaves_every_controller_unmoved`). Switching it alone is a step of
/// d = 0.2 N in the force the loops regulate, which they answer smoothly: in the 0.2 s after the
/// switch (the fixed input makes the loops drift toward their limits, and where a limit is met
/// later the difference of two runs is the drift itself, not a bump) the command moves by less
/// than the bumpless bound of 10 µm per cycle.
#[test]
fn deadband_switch_changes_bumplessly() {
    let p = ControlParams::default();
    let mut off = p.clone();
    off.conditioning.deadband_compensation = false;
    let bump = |kind, from: &ControlParams, to: &ControlParams| {
        let (base, _) = steps_after_change(kind, from, from);
        let (st, _) = steps_after_change(kind, from, to);
        st.iter()
            .zip(&base)
            .take(200)
            .map(|(a, b)| (a.0 - b.0).abs() + (a.1 - b.1).abs())
            .fold(0.0, f64::max)
    };
    for kind in ControllerKind::ALL {
        if kind == ControllerKind::None {
            continue;
        }
        for (from, to) in [(&p, &off), (&off, &p)] {
            let step = bump(kind, from, to);
            println!("{kind}: command step after switching {step:.3e} m");
            // (the PI-admittances, railmill's among them, run on their velocity limit under
            // this fixed input, which the 0.2 N change does not move them off)
            let saturated = matches!(
                kind,
                ControllerKind::PiAdmittance
                    | ControllerKind::PiAdmittanceGs
                    | ControllerKind::Railmill
            );
            assert!(
                saturated || step > 0.0,
                "{kind}: the switch changed nothing"
            );
            // fdafc-paper's feed law is Eq. 13's static v_c = z·e: it answers the step of d in
            // F_t with z·d in the same cycle (z = g·v_d/(κ·F_dt), no dynamics to smooth it).
            let bound = if kind == ControllerKind::FdafcPaper {
                let (f, d) = (&p.fdafc_paper, p.conditioning.deadband_n);
                let z = f.feed_gain * 0.005 / (p.tangential.force_exponent * 30.0);
                1e-5 + z * d * (1.0 + 1e-9)
            } else {
                1e-5
            };
            assert!(step <= bound, "{kind}: {step} > {bound}");
        }
    }
}

/// The wait for the first sample is the sensor chain's latency, not a stale stream: a first
/// sample later than `stale_periods` sensor periods but within `first_sample_timeout_s` does
/// not trip, one that never comes trips at that timeout, and after the first sample the
/// stale limit is the stream's again.
#[test]
fn the_first_sample_has_its_own_timeout() {
    let none = SafetyInput {
        new_sample: false,
        ..OK
    };
    let dt = 1e-3;
    let mut s = monitor();
    let (stale, first) = (s.cfg.stale_time, s.cfg.first_sample_timeout);
    assert!(first > 4.0 * stale, "{first} vs {stale}");
    // 4 stale times without a sample, then the first one: no fault
    let wait = (4.0 * stale / dt).round() as usize;
    assert!((0..wait).all(|_| s.check(&none, dt)));
    assert!(s.check(&OK, dt));
    // then a gap of the stream's stale time trips
    let k = (0..100_000).take_while(|_| s.check(&none, dt)).count();
    assert_eq!(k, (stale / dt).round() as usize);
    assert_eq!(s.state(), SafetyState::StaleRetract);
    // a sensor that never delivers trips at the first-sample timeout
    let mut s = monitor();
    let k = (0..100_000).take_while(|_| s.check(&none, dt)).count();
    assert_eq!(k, (first / dt).round() as usize);
    assert_eq!(s.state(), SafetyState::StaleRetract);
}
