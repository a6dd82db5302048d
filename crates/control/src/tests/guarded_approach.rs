//! Guarded approach (`safety.approach_speed_mm_s`): out of contact every controller with a
//! normal loop limits |ẋ_c| to the approach speed; in contact it does not; the state follows
//! the limited motion, so x_c is continuous when contact is declared.
//! `cargo test -p railmill-control --lib tests::guarded_approach:: -- --nocapture`

use crate::ControlParams;
use crate::force_controller::*;
use crate::params::ParamError;
use railmill_core::cycle::ContactWrench;

const DT: f64 = 1e-3;

/// Every controller with a normal loop (the guard applies to each).
const NORMAL_LOOPS: [ControllerKind; 5] = [
    ControllerKind::Impedance,
    ControllerKind::PiAdmittance,
    ControllerKind::FdafcNormal,
    ControllerKind::Fdafc,
    ControllerKind::Railmill,
];

fn input(in_contact: bool) -> ControllerInput {
    ControllerInput {
        t: 0.0,
        // No force measured, 50 N wanted: every normal loop drives toward the surface.
        wrench: ContactWrench::from_magnitudes(0.0, 0.0),
        in_contact,
        new_sample: true,
        path: PathState {
            s: 0.0,
            feed_nominal: 5e-3,
            f_t_ref: 45.0,
            f_n_ref: 50.0,
        },
        tool: Default::default(),
    }
}

/// Runs `n` cycles on `inp`; returns (max |ẋ_c| from the x_c differences, max |x_c_rate|
/// reported, last x_c).
fn run_on(ctl: &mut Controller, inp: &ControllerInput, n: usize, x0: f64) -> (f64, f64, f64) {
    let (mut max_dx, mut max_rate, mut x) = (0.0f64, 0.0f64, x0);
    for _ in 0..n {
        let o = ctl.update(inp, DT);
        max_dx = max_dx.max(((o.x_c - x) / DT).abs());
        max_rate = max_rate.max(o.x_c_rate.abs());
        x = o.x_c;
    }
    (max_dx, max_rate, x)
}

/// [`run_on`] with the default input, in or out of contact.
fn run(ctl: &mut Controller, in_contact: bool, n: usize, x0: f64) -> (f64, f64, f64) {
    run_on(ctl, &input(in_contact), n, x0)
}

#[test]
fn rate_is_limited_out_of_contact_and_not_in_contact() {
    let p = ControlParams::preset("paper").unwrap();
    let v_app = p.safety.approach_speed_mm_s / 1000.0;
    for kind in NORMAL_LOOPS {
        // Out of contact for 0.5 s: the rate never exceeds the approach speed, and the limit is
        // what sets the motion (the tool moves at the approach speed, it is not merely slow).
        let mut ctl = Controller::new(kind, &p);
        let (dx, rate, x_free) = run(&mut ctl, false, 500, 0.0);
        println!(
            "{kind:>14}: out of contact max |Δx_c/dt| {:.3} mm/s, max |x_c_rate| {:.3} mm/s, x_c after 0.5 s {:.3} mm",
            dx * 1e3,
            rate * 1e3,
            x_free * 1e3
        );
        assert!(dx <= v_app * (1.0 + 1e-9), "{kind}: |ẋ_c| {dx} > {v_app}");
        assert!(rate <= v_app * (1.0 + 1e-9), "{kind}: x_c_rate {rate}");
        assert!(
            x_free > 0.9 * v_app * 0.5,
            "{kind}: x_c {x_free} — the limit is not what bounds the motion"
        );
        // Contact declared: the first step is continuous (no jump of x_c: the state is the
        // limited motion), then the loop's own dynamics exceed the approach speed.
        let o = ctl.update(&input(true), DT);
        let step = ((o.x_c - x_free) / DT).abs();
        // (the PI-admittance laws may step to their own velocity limit at once)
        let bound = if kind == ControllerKind::PiAdmittance {
            p.pi_admittance.v_max_mm_s / 1000.0
        } else if kind == ControllerKind::Railmill {
            p.railmill.v_max_mm_s / 1000.0
        } else {
            2.0 * v_app
        };
        assert!(
            step <= bound * (1.0 + 1e-9),
            "{kind}: x_c jumped at contact, {step} m/s"
        );
        let (dx_c, _, _) = run(&mut ctl, true, 200, o.x_c);
        println!(
            "{kind:>14}: in contact max |Δx_c/dt| {:.3} mm/s, first step {:.3} mm/s",
            dx_c * 1e3,
            step * 1e3
        );
        assert!(
            dx_c > 2.0 * v_app,
            "{kind}: in contact still limited ({dx_c} m/s)"
        );
        // A fresh controller in contact from the start is not limited either.
        let mut fresh = Controller::new(kind, &p);
        let (dx_f, _, _) = run(&mut fresh, true, 200, 0.0);
        assert!(dx_f > 2.0 * v_app, "{kind}: in contact limited ({dx_f})");
    }
}

/// The limit also holds when moving away (|ẋ_c|, both signs): x_c well inside the surface side
/// with contact lost and a force far above the reference.
#[test]
fn rate_is_limited_in_both_directions() {
    let p = ControlParams::preset("paper").unwrap();
    let v_app = p.safety.approach_speed_mm_s / 1000.0;
    for kind in NORMAL_LOOPS {
        let mut ctl = Controller::new(kind, &p);
        let mut inp = input(false);
        inp.wrench = ContactWrench::from_magnitudes(0.0, 300.0);
        let (max_dx, _, x) = run_on(&mut ctl, &inp, 300, 0.0);
        assert!(x < -0.9 * v_app * 0.3, "{kind}: did not retract, x_c {x}");
        assert!(max_dx <= v_app * (1.0 + 1e-9), "{kind}: {max_dx}");
    }
}

/// The none controller has no normal loop: x_c stays 0.
#[test]
fn none_is_unaffected() {
    let p = ControlParams::preset("paper").unwrap();
    let mut ctl = Controller::new(ControllerKind::None, &p);
    let (_, _, x) = run(&mut ctl, false, 100, 0.0);
    assert_eq!(x, 0.0);
}

#[test]
fn approach_speed_is_range_checked() {
    for bad in ["0.0", "-1.0", "1000.0", "nan", "inf"] {
        let text = format!("[safety]\napproach_speed_mm_s = {bad}\n");
        match ControlParams::from_toml_str(&text, "test.toml") {
            Err(ParamError::Spec(e)) => assert_eq!(e.key, "safety.approach_speed_mm_s"),
            other => panic!("{bad}: {other:?}"),
        }
    }
    let ok = ControlParams::from_toml_str("[safety]\napproach_speed_mm_s = 5.0\n", "t").unwrap();
    assert_eq!(ok.safety.approach_speed_mm_s, 5.0);
}

/// The default's physical argument (docs/fdafc.md, "The guarded approach"): arriving at v on a
/// contact of stiffness k, the force grows at k·v until contact is declared (worst sensor hold,
/// Butterworth group delay √2/ω_c and debounce) and then for about 1/ω_b while the normal loop
/// takes over; that impact overshoot ΔF = k·v·(t_detect + 1/ω_b) must stay within a 10 N
/// budget at the nominal contact stiffness the loops are tuned for.
#[test]
fn default_approach_speed_meets_the_impact_budget() {
    let p = ControlParams::preset("paper").unwrap();
    let k = p.tuning.k_contact_nominal_n_per_mm * 1000.0;
    let w_b = 2.0 * std::f64::consts::PI * p.tuning.bandwidth_hz;
    let w_c = 2.0 * std::f64::consts::PI * p.conditioning.lowpass_hz;
    let t_detect = p.loop_.sensor_period_s
        + std::f64::consts::SQRT_2 / w_c
        + p.conditioning.debounce_cycles as f64 * p.loop_.dt_s;
    let v = p.safety.approach_speed_mm_s / 1000.0;
    let df = k * v * (t_detect + 1.0 / w_b);
    let v_budget = 10.0 / (k * (t_detect + 1.0 / w_b));
    println!(
        "t_detect {:.1} ms, 1/ω_b {:.1} ms, ΔF at {:.1} mm/s = {df:.2} N, budget speed {:.2} mm/s",
        t_detect * 1e3,
        1e3 / w_b,
        v * 1e3,
        v_budget * 1e3
    );
    assert!(df <= 10.0, "ΔF {df} N");
    // Not needlessly slow either: within 10 % of the budget speed.
    assert!(v >= 0.9 * v_budget, "{v} vs {v_budget}");
}
