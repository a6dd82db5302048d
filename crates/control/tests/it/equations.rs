//! One test (or more) per paper equation of Section 4, and the conditioning pieces.
use approx::assert_relative_eq;
use nalgebra::{Rotation3, Vector3, Vector6};
use proptest::prelude::*;
use railmill_control::admittance::Admittance;
use railmill_control::conditioning::*;
use railmill_control::fdafc::{NormalCfg, NormalLoop, lyapunov};
use railmill_control::params::*;
use railmill_control::rbf::Rbf;
use railmill_control::tangential::*;

fn feed_cfg(mode: FeedUpdate) -> FeedLoopCfg {
    let t = ControlParams::default().tangential;
    FeedLoopCfg {
        mode,
        kappa: t.force_exponent,
        bound: t.feed_bound,
        time_constant: t.time_constant_s,
        gain_proportional: t.gain_proportional,
        rate_limit: t.rate_limit_per_s,
        force_floor: t.force_floor_n,
        rate_limited: t.rate_limit,
    }
}

#[test]
fn eq10_feed_per_tooth() {
    // 5 mm/s, 4 flutes, 24000 rpm = 400 rev/s → 5e-3 / 1600 m per tooth.
    assert_relative_eq!(
        feed_per_tooth(5e-3, 4, 24000.0),
        3.125e-6,
        max_relative = 1e-12
    );
}

#[test]
fn eq11_force_ratio_power_law() {
    assert_relative_eq!(force_ratio(2.0, 1.0, 0.75), 2f64.powf(0.75));
    assert_relative_eq!(force_ratio(1.0, 1.0, 0.75), 1.0);
}

/// Static plant of the tangential channel: F_t = F0·(1+u)^κ.
fn settle(mode: FeedUpdate, f0: f64, f_ref: f64) -> (f64, f64) {
    let mut l = FeedLoop::new(feed_cfg(mode));
    let mut u = 0.0;
    let mut f = f0;
    for _ in 0..20_000 {
        f = f0 * (1.0_f64 + u).powf(0.75);
        u = l.update(f, f_ref, true, 1e-3).u;
    }
    (u, f - f_ref)
}

#[test]
fn eq12_sign_slows_feed_when_force_high() {
    let mut l = FeedLoop::new(feed_cfg(FeedUpdate::Incremental));
    let o = l.update(60.0, 45.0, true, 1e-3);
    assert!(
        o.u < 0.0,
        "force above reference must slow the feed, got u = {}",
        o.u
    );
    let mut l = FeedLoop::new(feed_cfg(FeedUpdate::Proportional));
    assert!(l.update(60.0, 45.0, true, 1e-3).u < 0.0);
    let mut l = FeedLoop::new(feed_cfg(FeedUpdate::Incremental));
    assert!(
        l.update(30.0, 45.0, true, 1e-3).u > 0.0,
        "force below reference speeds up"
    );
}

#[test]
fn eq13_incremental_has_no_steady_error_proportional_does() {
    // The cut at the nominal feed gives 20 % more force than wanted.
    let (ui, ei) = settle(FeedUpdate::Incremental, 54.0, 45.0);
    let (up, ep) = settle(FeedUpdate::Proportional, 54.0, 45.0);
    println!(
        "incremental: u = {ui:.4}, error {ei:.4} N; proportional: u = {up:.4}, error {ep:.4} N"
    );
    assert!(ei.abs() < 1e-3, "incremental steady error {ei}");
    assert!(ep.abs() > 1.0, "proportional law keeps an error ({ep})");
    // Exact incremental solution: (1+u)^0.75 = 45/54.
    assert_relative_eq!(ui, (45.0f64 / 54.0).powf(1.0 / 0.75) - 1.0, epsilon = 1e-4);
}

/// `conditioning.deadband_compensation`, the shared stage every controller takes its forces
/// through (`Common::forces`). The conditioning's continuous deadband shifts every force above d
/// toward zero by d; the incremental feed law is an integrator, so on the conditioned force it
/// settles with the true force d above its reference (the bias passes one-to-one). With the
/// shift undone the true force settles on the reference.
#[test]
fn feed_loop_deadband_compensation_removes_the_deadband_bias() {
    let d = ConditioningParams::default().deadband_n;
    assert!(d > 0.0);
    let run = |comp: f64| {
        let mut l = FeedLoop::new(feed_cfg(FeedUpdate::Incremental));
        let (f0, f_ref) = (30.0, 27.0);
        let mut u = 0.0;
        let mut f = f0;
        for _ in 0..20_000 {
            f = f0 * (1.0_f64 + u).powf(0.75);
            u = l
                .update(deadband_inverse(deadband(f, d), comp), f_ref, true, 1e-3)
                .u;
        }
        f - f_ref
    };
    let (off, on) = (run(0.0), run(d));
    println!("steady F_t − F_dt: without compensation {off:.5} N, with {on:.2e} N (d = {d} N)");
    assert!(
        (off - d).abs() < 1e-4,
        "uncompensated loop holds F_dt + d: {off}"
    );
    assert!(on.abs() < 1e-4, "compensated loop holds F_dt: {on}");
    // Every controller's shared stage takes d from the conditioning when the switch is on, 0
    // when off.
    let mut p = ControlParams::default();
    for kind in railmill_control::ControllerKind::ALL {
        let c = railmill_control::Controller::new(kind, &p);
        assert_eq!(common_deadband(&c), d, "{kind}");
    }
    p.conditioning.deadband_compensation = false;
    for kind in railmill_control::ControllerKind::ALL {
        let c = railmill_control::Controller::new(kind, &p);
        assert_eq!(common_deadband(&c), 0.0, "{kind}");
    }
}

fn common_deadband(c: &railmill_control::Controller) -> f64 {
    use railmill_control::Controller as C;
    match c {
        C::None(x) => x.common.deadband,
        C::Impedance(x) => x.common.deadband,
        C::PiAdmittance(x) => x.common.deadband,
        C::Fdafc(x) => x.common.deadband,
        C::FdafcPaper(x) => x.common.deadband,
        C::Railmill(x) => x.common.deadband,
    }
}

proptest! {
    /// deadband_inverse undoes deadband outside the band, and returns 0 inside it.
    #[test]
    fn deadband_inverse_undoes_the_shift(x in -100.0f64..100.0, d in 0.0f64..2.0) {
        let y = deadband(x, d);
        let back = deadband_inverse(y, d);
        if x.abs() > d {
            prop_assert!((back - x).abs() < 1e-9 * (1.0 + x.abs()));
        } else {
            prop_assert_eq!(back, 0.0);
        }
    }
}

#[test]
fn eq13_bound_antiwindup_rate_limit() {
    let mut l = FeedLoop::new(feed_cfg(FeedUpdate::Incremental));
    let mut last = 0.0;
    let mut saw_sat = false;
    for _ in 0..10_000 {
        let o = l.update(500.0, 45.0, true, 1e-3);
        assert!(o.u >= -0.3 - 1e-12, "bounded to −δ_f");
        assert!((o.u - last).abs() <= 2.0 * 1e-3 + 1e-12, "rate limit");
        last = o.u;
        saw_sat |= o.saturated;
    }
    assert!(saw_sat);
    assert_relative_eq!(last, -0.3);
    // No windup: the first cycle with a low force moves u up at once.
    let o = l.update(10.0, 45.0, true, 1e-3);
    assert!(o.u > -0.3, "integrator wound up: {}", o.u);
    // Out of contact the correction returns to zero (speed control only).
    for _ in 0..1000 {
        l.update(0.0, 45.0, false, 1e-3);
    }
    assert_eq!(l.u(), 0.0);
}

#[test]
fn eq14_17_slower_feed_lowers_normal_reference() {
    for law in [ReferenceLaw::Power, ReferenceLaw::Scheduled] {
        let slow = normal_reference(50.0, -0.2, law, 0.75, -0.25, 0.3);
        let fast = normal_reference(50.0, 0.2, law, 0.75, -0.25, 0.3);
        assert!(slow < 50.0 && fast > 50.0, "{law:?}: {slow} {fast}");
        assert_eq!(normal_reference(50.0, 0.0, law, 0.75, -0.25, 0.3), 50.0);
    }
    // Power law exact.
    assert_relative_eq!(
        normal_reference(50.0, -0.2, ReferenceLaw::Power, 0.75, 0.0, 0.3),
        50.0 * 0.8f64.powf(0.75_f64)
    );
    // Eq. 15 as printed would give the inverse ratio: f_dd/f_dn = f̄_z/f_z > 1 for a slower feed.
    let printed: f64 = 1.0 / 0.8;
    assert!(
        printed > 1.0
            && normal_reference(50.0, -0.2, ReferenceLaw::Power, 0.75, 0.0, 0.3) / 50.0 < 1.0
    );
}

#[test]
fn eq16_17_scheduled_form_is_first_order_of_power_law() {
    // γ = κ − 1 makes (1+u)(1+γu) match (1+u)^κ to first order: error O(u²) ≤ 0.2·u² on ±δ_f (the u² coefficients are −0.094 and −0.25).
    for i in -30..=30 {
        let u = i as f64 / 100.0;
        let p = normal_reference(1.0, u, ReferenceLaw::Power, 0.75, -0.25, 0.3);
        let s = normal_reference(1.0, u, ReferenceLaw::Scheduled, 0.75, -0.25, 0.3);
        assert!((p - s).abs() <= 0.2 * u * u + 1e-12, "u = {u}: {p} vs {s}");
    }
    // γ = 0 recovers the linear mapping.
    assert_relative_eq!(
        normal_reference(1.0, 0.2, ReferenceLaw::Scheduled, 0.75, 0.0, 0.3),
        1.2
    );
}

#[test]
fn eq16_gamma_bound_checked_at_load() {
    let e = ControlParams::from_toml_str("[coupling]\ngamma = 4.0\n", "test.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("coupling.gamma") && e.contains("test.toml"),
        "{e}"
    );
    assert!(ControlParams::from_toml_str("[coupling]\ngamma = 3.0\n", "t").is_ok());
}

#[test]
fn eq18_free_space_degenerates_to_position_control() {
    let (m, c, k) = (64.0, 1500.0, 3158.0);
    let mut a = Admittance::default();
    for _ in 0..20_000 {
        a.step(50.0, m, c, k, 1e-3, -1.0, 1.0);
    }
    assert_relative_eq!(a.x, 50.0 / k, max_relative = 1e-6);
}

#[test]
fn eq18_discretisation_stable_over_whole_parameter_range() {
    let n = NormalParams::default();
    let mut worst: f64 = 0.0;
    for &m in &[n.m_min_kg, n.m_d_kg, n.m_max_kg, 1e-3, 1e4] {
        for &c in &[0.0, n.c_min_ns_per_m, n.c_max_ns_per_m, 1e5] {
            for &k in &[n.k_min_n_per_m, n.k_max_n_per_m, 1e7] {
                let t = Admittance::transition(m, c, k, 1e-3);
                let r = t
                    .complex_eigenvalues()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                worst = worst.max(r);
                assert!(r < 1.0, "spectral radius {r} at M={m} C={c} K={k}");
            }
        }
    }
    println!("worst spectral radius over the grid: {worst}");
    // Contrast: explicit Euler is unstable at a light-inertia corner (M=1e-3, K=1e7 at 1 kHz).
    let (m, c, k, dt) = (1e-3f64, 0.0f64, 1e7f64, 1e-3f64);
    let expl = nalgebra::Matrix2::new(1.0, dt, -k / m * dt, 1.0 - c / m * dt);
    assert!(expl.complex_eigenvalues().iter().any(|z| z.norm() > 1.0));
}

#[test]
fn eq19_centres_width_weights() {
    let r = Rbf::new(0.5, 0.5);
    let c = r.centres();
    assert_eq!(c.len(), 6);
    let mean: Vector3<f64> = c.iter().sum::<Vector3<f64>>() / 6.0;
    assert!(mean.norm() < 1e-12, "centres symmetric about the origin");
    for i in 0..3 {
        assert_eq!(
            c.iter().filter(|v| v[i].abs() > 0.0).count(),
            2,
            "two neurons per input axis"
        );
    }
    // Mean pairwise distance: 3 pairs at 2r, 12 pairs at r√2.
    let expect = (3.0 * 1.0 + 12.0 * 0.5 * 2f64.sqrt()) / 15.0;
    assert_relative_eq!(r.width(), expect, max_relative = 1e-12);
    assert!(r.weights().iter().all(|w| *w == 0.0));
}

#[test]
fn eq21_25_28_identifier_learns_and_jacobian_matches_finite_difference() {
    let mut r = Rbf::new(0.5, 0.5);
    // Persistently exciting input, plant y = 0.3 + 0.6 ξ1.
    let mut err0 = 0.0;
    let mut err_end = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * 1e-3;
        let xi = Vector3::new(
            0.5 * (7.0 * t).sin(),
            0.2 * (3.0 * t).cos(),
            0.1 * (11.0 * t).sin(),
        );
        r.forward(&xi);
        let e = r.learn(0.3 + 0.6 * xi.x).abs();
        if k < 100 {
            err0 += e;
        }
        if k >= 19_900 {
            err_end += e;
        }
    }
    assert!(err_end < 0.2 * err0, "identifier error {err0} → {err_end}");
    let xi = Vector3::new(0.1, 0.0, 0.0);
    let j = r.jacobian(&xi);
    let h = 1e-6;
    let (mut a, mut b) = (r, r);
    let fd = (a.forward(&(xi + Vector3::new(h, 0.0, 0.0)))
        - b.forward(&(xi - Vector3::new(h, 0.0, 0.0))))
        / (2.0 * h);
    assert_relative_eq!(j, fd, max_relative = 1e-5);
    // The slope itself is poorly identified at η = 0.5 (the fast normalised update tracks the
    // current value rather than the global shape); printed, and the reason fdafc takes the
    // Jacobian from a least-squares stiffness estimate instead (docs/paper-mapping.md, Eq. 25).
    println!("learned slope at ξ1 = 0.1: {j:.3} (plant: 0.6)");
}

fn normal_loop() -> NormalLoop {
    let p = ControlParams::default();
    let mut cfg = NormalCfg::from_params(&p.normal, true);
    // These tests set the impedance state x_adm and call the loop "in contact" from the first
    // cycle; the re-anchoring at contact onset (tested on its own below) would hand that x_adm
    // to the feed-forward offset. They are about the laws at a given impedance state.
    cfg.anchor = false;
    NormalLoop::new(cfg, Rbf::new(0.5, 0.5))
}

#[test]
fn eq27_gradient_lowers_stiffness_while_force_too_low() {
    let mut n = normal_loop();
    // The pure gradient law of Eq. 27 (the preset's leakage is tested below), with the
    // Jacobian held at the prior (the force here is set by hand, not by a contact).
    n.cfg.sigma = 0.0;
    n.cfg.est_excitation = f64::INFINITY;
    n.cfg.est_rest = false;
    // Start above the floor (the preset starts on it).
    n.k = 0.5 * (n.cfg.k_lo + n.cfg.k_hi);
    let k0 = n.k;
    // In contact, pushed in (x_c > 0) and the force still below the reference.
    n.adm.x = 1e-3;
    for _ in 0..100 {
        let f_n = 40.0;
        n.update(50.0, f_n, true, 1e-3, -0.01, 0.02);
    }
    assert!(n.k < k0, "K {k0} → {}", n.k);
    // And raises it while the force is above the reference with x_c > 0.
    let k1 = n.k;
    for _ in 0..100 {
        n.update(50.0, 60.0, true, 1e-3, -0.01, 0.02);
    }
    assert!(n.k > k1, "K {k1} → {}", n.k);
    // No adaptation out of contact.
    let mut n = normal_loop();
    n.update(50.0, 0.0, false, 1e-3, -0.01, 0.02);
    assert_eq!(n.k, n.cfg.k0);
}

/// σ-modification: with the force on its reference (no gradient) K_d returns to its tuned value
/// as exp(−σt); the pure law (σ = 0) leaves it where a transient put it. Dead-zone: no gradient
/// step while |e_f| is inside it.
#[test]
fn eq27_leakage_returns_k_to_the_tuned_point_and_dead_zone_holds() {
    let dt = 1e-3;
    let mut n = normal_loop();
    let sigma = n.cfg.sigma;
    assert!(sigma > 0.0, "the preset leaks");
    let k_start = 0.5 * (n.cfg.k_lo + n.cfg.k_hi);
    let mut pure = n;
    pure.cfg.sigma = 0.0;
    for l in [&mut n, &mut pure] {
        l.k = k_start;
        l.adm.x = 1e-3;
    }
    // 0.5 s in contact with F_n = F_dd (x_c stays put: E = 0 and the admittance is at rest
    // apart from K_d's pull, which moves x by < 1 µm here).
    let steps = 500;
    for _ in 0..steps {
        n.update(50.0, 50.0, true, dt, -0.01, 0.02);
        pure.update(50.0, 50.0, true, dt, -0.01, 0.02);
    }
    let expect = n.cfg.k0 + (k_start - n.cfg.k0) * (1.0 - sigma * dt).powi(steps);
    assert!(
        (n.k - expect).abs() < 1e-3 * (k_start - n.cfg.k0),
        "K {} expected {expect}",
        n.k
    );
    assert!(
        (pure.k - k_start).abs() < 1e-6 * k_start,
        "pure law moved K: {}",
        pure.k
    );
    // Dead-zone: an error of 0.8 N inside a 1 N zone leaves K alone, 1.2 N moves it.
    let mut d = normal_loop();
    d.cfg.sigma = 0.0;
    d.cfg.dead_zone = 1.0;
    // Jacobian held at the prior: the force is set by hand, not by a contact.
    d.cfg.est_excitation = f64::INFINITY;
    d.cfg.est_rest = false;
    d.k = k_start;
    d.adm.x = 1e-3;
    for _ in 0..100 {
        d.update(50.0, 50.8, true, dt, -0.01, 0.02);
    }
    assert_eq!(d.k, k_start);
    for _ in 0..100 {
        d.update(50.0, 51.2, true, dt, -0.01, 0.02);
    }
    assert!(
        d.k > k_start,
        "K {} did not rise outside the dead-zone",
        d.k
    );
}

#[test]
fn damping_condition_algebra() {
    // M²K/C > MC  ⇔  MK > C²  ⇔  ζ = C/(2√(MK)) < 1/2, for M, C, K > 0.
    proptest!(|(m in 0.01f64..1e3, c in 0.01f64..1e5, k in 0.01f64..1e6)| {
        let lhs = m * m * k / c > m * c;
        let zeta = c / (2.0 * (m * k).sqrt());
        prop_assume!((zeta - 0.5).abs() > 1e-9);
        prop_assert_eq!(lhs, zeta < 0.5);
    });
}

#[test]
fn damping_condition_kept_by_projection() {
    let mut n = normal_loop();
    let c = n.cfg;
    // Every corner of the parameters and of the stiffness estimate's range.
    for &k_env in &[c.k_contact_min, c.k_contact_prior, c.k_contact_max] {
        for &(m, cc, k) in &[
            (1e9, 1e9, -5.0),
            (1e-9, 1e-9, 1e9),
            (1e9, 1e-9, -5.0),
            (1e-9, 1e9, 1e9),
        ] {
            n.m = m;
            n.c = cc;
            n.k = k;
            assert!(n.project(k_env));
            let kc = c.k_condition(n.k, k_env);
            assert!(
                n.m * n.m * kc / n.c > n.m * n.c,
                "condition M²K/C > MC on K = {kc}"
            );
            assert!(n.m <= c.m_hi && n.m >= c.m_lo, "M {}", n.m);
            assert!(n.k >= c.k_lo && n.k <= c.k_hi, "K {}", n.k);
            assert!(n.c <= c.c_hi && n.c >= c.c_lo, "C {}", n.c);
            // The damping band on the contact loop, from below as well as above.
            let zeta = n.c / (2.0 * (n.m * kc).sqrt());
            assert!(
                zeta <= c.zeta_max + 1e-12 && zeta >= c.zeta_min - 1e-12,
                "ζ {zeta} at k̂ = {k_env}"
            );
        }
    }
}

#[test]
fn eq29_lyapunov_positive_definite_and_decreasing() {
    proptest!(|(m in 0.1f64..200.0, c in 1.0f64..1e4, k in 10.0f64..1e5, e in -1e-2f64..1e-2, ed in -0.1f64..0.1)| {
        prop_assume!(e.abs() + ed.abs() > 1e-6);
        prop_assert!(lyapunov(m, c, k, e, ed) > 0.0);
    });
    // Along M ë + C ė + K e = 0 (fine RK4), dV/dt = −K² e² (Eq. 31).
    let (m, c, k) = (64.0, 1500.0, 63000.0);
    let (mut e, mut ed) = (1e-3, 0.0);
    let h = 1e-5;
    let f = |e: f64, ed: f64| (ed, -(c * ed + k * e) / m);
    for _ in 0..2000 {
        let v0 = lyapunov(m, c, k, e, ed);
        let expect = -k * k * e * e;
        let (k1, l1) = f(e, ed);
        let (k2, l2) = f(e + 0.5 * h * k1, ed + 0.5 * h * l1);
        let (k3, l3) = f(e + 0.5 * h * k2, ed + 0.5 * h * l2);
        let (k4, l4) = f(e + h * k3, ed + h * l3);
        e += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        ed += h / 6.0 * (l1 + 2.0 * l2 + 2.0 * l3 + l4);
        let v1 = lyapunov(m, c, k, e, ed);
        let dv = (v1 - v0) / h;
        assert!(dv <= 1e-9 * v0.abs().max(1.0));
        assert_relative_eq!(
            dv,
            expect,
            max_relative = 2e-2,
            epsilon = 1e-3 * k * k * 1e-6
        );
    }
}

#[test]
fn butterworth_dc_gain_and_cutoff() {
    let dt = 1e-3;
    let mut f = Butterworth6::new(40.0, dt);
    let x = Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
    let mut y = Vector6::zeros();
    for _ in 0..100 {
        y = f.step(&x, dt);
    }
    assert_relative_eq!(y, x, epsilon = 1e-9);
    // Amplitude at the cut-off ≈ 1/√2.
    let mut f = Butterworth6::new(40.0, dt);
    let mut peak: f64 = 0.0;
    for k in 0..4000 {
        let s = (2.0 * std::f64::consts::PI * 40.0 * k as f64 * dt).sin();
        let y = f.step(&Vector6::new(s, 0.0, 0.0, 0.0, 0.0, 0.0), dt);
        if k > 2000 {
            peak = peak.max(y[0].abs());
        }
    }
    assert!(
        (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.02,
        "gain at cut-off {peak}"
    );
}

#[test]
fn deadband_is_continuous() {
    assert_eq!(deadband(0.1, 0.2), 0.0);
    assert_relative_eq!(deadband(0.5, 0.2), 0.3);
    assert_relative_eq!(deadband(-0.5, 0.2), -0.3);
}

#[test]
fn contact_hysteresis_and_debounce() {
    let mut d = ContactDetector::new(5.0, 2.0, 3);
    for _ in 0..3 {
        assert!(!d.update(6.0), "debounced");
    }
    assert!(d.update(6.0));
    // Between off and on: stays in contact (hysteresis).
    for _ in 0..10 {
        assert!(d.update(3.0));
    }
    // A short dip below off is ignored.
    d.update(1.0);
    d.update(1.0);
    assert!(d.update(3.0));
    for _ in 0..3 {
        d.update(1.0);
    }
    assert!(!d.update(1.0));
}

#[test]
fn gravity_removal_makes_reading_orientation_independent() {
    let p = ConditioningParams {
        lowpass_hz: 0.0,
        deadband_n: 0.0,
        tare_samples: 0,
        ..Default::default()
    };
    let load = ToolLoad {
        mass: 8.0,
        com_sensor: Vector3::new(0.01, 0.0, 0.12),
        gravity: Vector3::new(0.0, 0.0, -9.81),
    };
    let mut c = Conditioner::new(&p, load, 1e-3);
    let frame = ContactFrame {
        t: Vector3::x(),
        n: Vector3::y(),
        b: Vector3::z(),
    };
    let contact_world = Vector3::new(-20.0, -50.0, 3.0);
    for (i, ax) in [
        (0.0, 0.0, 0.0),
        (0.4, 0.0, 0.0),
        (0.0, -0.7, 0.2),
        (1.2, 0.3, -0.5),
    ]
    .into_iter()
    .enumerate()
    {
        let r = Rotation3::from_euler_angles(ax.0, ax.1, ax.2);
        // What the sensor reads: (contact + weight) in the sensor frame; torque of the weight.
        let w = load.gravity * load.mass;
        let f_s = r.inverse() * (contact_world + w);
        let t_s = load.com_sensor.cross(&(r.inverse() * w));
        let raw = Vector6::new(f_s.x, f_s.y, f_s.z, t_s.x, t_s.y, t_s.z);
        let out = c.process(&raw, &r, &frame, true, 1e-3);
        assert_relative_eq!(out.wrench.force, contact_world, epsilon = 1e-9);
        assert!(
            out.wrench.torque.norm() < 1e-9,
            "pose {i}: torque {}",
            out.wrench.torque
        );
    }
}

#[test]
fn tare_removes_bias_and_rotation_into_contact_frame() {
    let p = ConditioningParams {
        lowpass_hz: 0.0,
        deadband_n: 0.0,
        tare_samples: 10,
        gravity_compensation: false,
        ..Default::default()
    };
    let load = ToolLoad {
        mass: 0.0,
        com_sensor: Vector3::zeros(),
        gravity: Vector3::zeros(),
    };
    let mut c = Conditioner::new(&p, load, 1e-3);
    let bias = Vector6::new(3.0, -2.0, 1.0, 0.1, 0.2, 0.3);
    let r = Rotation3::identity();
    // Contact frame rotated 90° about z: t = y_world, n = −x_world.
    let frame = ContactFrame {
        t: Vector3::y(),
        n: -Vector3::x(),
        b: Vector3::z(),
    };
    for _ in 0..10 {
        // Held copies between samples do not count toward the tare.
        assert!(c.process(&(bias * 5.0), &r, &frame, false, 1e-3).taring);
        assert!(c.process(&bias, &r, &frame, true, 1e-3).taring);
    }
    let f = Vector3::new(40.0, -10.0, 0.0); // world: pushes the tool along +x = −n.
    let raw = bias + Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    let out = c.process(&raw, &r, &frame, true, 1e-3);
    assert_relative_eq!(out.wrench.normal(), 40.0, epsilon = 1e-9);
    assert_relative_eq!(out.wrench.tangential(), 10.0, epsilon = 1e-9);
}

#[test]
fn params_errors_name_key_and_range() {
    let e = ControlParams::from_toml_str("[normal]\nzeta_max = 0.6\n", "mine.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("normal.zeta_max") && e.contains("0.6") && e.contains("0 < x < 0.5"),
        "{e}"
    );
    let e = ControlParams::from_toml_str("[safety]\nbogus = 1\n", "mine.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bogus") && e.contains("mine.toml"), "{e}");
    let e = ControlParams::from_toml_str("[tangential]\nfeed_bound = 1.5\n", "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("tangential.feed_bound"), "{e}");
    // The damping condition is checked at load too.
    let e = ControlParams::from_toml_str("[normal]\nc_d_ns_per_m = 5000.0\n", "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("normal.c_d_ns_per_m"), "{e}");
}

#[test]
fn stiffness_estimator_finds_the_contact_stiffness_and_does_not_fall_on_a_force_jump() {
    let cfg = normal_loop().cfg;
    let mut est = railmill_control::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
    // A linear contact of 90 N/mm behind the same lag the estimator assumes, excited by a
    // slow sine of the offset; the force carries ±0.5 N of noise.
    let k_true = 90_000.0;
    let (mut x_lag, mut seed) = (0.0f64, 12345u64);
    for i in 0..3000 {
        let t = i as f64 * 1e-3;
        let x_c = 1e-3 + 2e-4 * (2.0 * std::f64::consts::PI * 3.0 * t).sin();
        x_lag += (x_c - x_lag) * (1e-3 / (cfg.est_lag + 1e-3));
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let noise = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.0;
        let f = k_true * (x_lag - 0.5e-3) + noise;
        est.update(x_c, f, true, 1e-3, &cfg);
    }
    println!("estimate {:.0} N/m (true {k_true})", est.k);
    assert!((est.k - k_true).abs() < 0.05 * k_true, "{}", est.k);
    // No motion: the force may jump (a stiffness change at rest), the estimate is held.
    let held = est.k;
    for _ in 0..1000 {
        est.update(1e-3, 150.0, true, 1e-3, &cfg);
    }
    // It may rise a little (a jump of the force while the lagged offset still creeps reads as a
    // stiffer contact); the data selection (Ḟ·ẋ < 0 rejected) and the excitation hold keep it
    // from falling on a force change the motion did not cause.
    println!("after a force jump at rest: {:.0} N/m", est.k);
    assert!(est.k >= 0.9 * held, "held {held} → {}", est.k);
}

#[test]
fn feedforward_moves_the_offset_by_the_reference_change_over_the_stiffness() {
    let mut n = normal_loop();
    n.cfg.adapt = false;
    // Hold the stiffness estimate at its prior (F_n here is set by hand, not by a contact), and
    // no force-rate term (the force here jumps, it does not follow x_c): the feed-forward alone.
    n.cfg.est_excitation = f64::INFINITY;
    n.cfg.est_rest = false;
    n.cfg.t_d = 0.0;
    // In contact, balanced (F_n = F_dd): only the feed-forward moves x_c.
    for _ in 0..100 {
        n.update(50.0, 50.0, true, 1e-3, -0.01, 0.02);
    }
    let x0 = n.adm.x + n.ff.x;
    let k = n.est.k;
    for _ in 0..500 {
        n.update(80.0, 80.0, true, 1e-3, -0.01, 0.02);
    }
    let dx = n.adm.x + n.ff.x - x0;
    assert_relative_eq!(dx, 30.0 / k, max_relative = 1e-3);
    // Switched off, the same reference change does not move the offset (E = 0 throughout).
    let mut n = normal_loop();
    n.cfg.adapt = false;
    n.cfg.est_excitation = f64::INFINITY;
    n.cfg.est_rest = false;
    n.cfg.t_d = 0.0;
    n.cfg.feedforward = false;
    for _ in 0..100 {
        n.update(50.0, 50.0, true, 1e-3, -0.01, 0.02);
    }
    let x0 = n.adm.x;
    for _ in 0..500 {
        n.update(80.0, 80.0, true, 1e-3, -0.01, 0.02);
    }
    assert!((n.adm.x - x0).abs() < 1e-9);
}

/// Re-anchoring at contact onset (`normal.anchor_at_contact`): bumpless (the command x_c is the
/// same as without it through the onset), and afterwards the desired stiffness acts about the
/// surface where contact was declared. On a spring 3 mm beyond the nominal path (K_d on its
/// floor, no adaptation) the steady force error is then K_d·(penetration) instead of
/// K_d·(3 mm + penetration).
#[test]
fn anchor_at_contact_is_bumpless_and_removes_the_path_offset_error() {
    let dt = 1e-3;
    let (k_env, x_surf, f_ref, v_app) = (90_000.0, 3e-3, 50.0, 3e-3);
    let run = |anchor: bool| {
        let p = ControlParams::default();
        let mut cfg = NormalCfg::from_params(&p.normal, true);
        cfg.anchor = anchor;
        cfg.adapt = false;
        // The onset anchor alone (the continuous one is tested below).
        cfg.anchor_rate = 0.0;
        let mut n = NormalLoop::new(cfg, Rbf::new(0.5, 0.5));
        let (mut f_n, mut in_contact) = (0.0, false);
        let mut xs = Vec::new();
        for _ in 0..4000 {
            let v_lim = if in_contact {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (-v_app, v_app)
            };
            let o = n.update_guarded(f_ref, f_n, in_contact, dt, (-0.01, 0.02), v_lim);
            xs.push((in_contact, o.x));
            // Perfect servo, linear spring; contact declared above 5 N.
            f_n = (k_env * (o.x - x_surf)).max(0.0);
            in_contact = f_n > 5.0;
        }
        (f_ref - f_n, n.adm.x, n.k, xs)
    };
    let (e_a, xa_a, k_a, xs_a) = run(true);
    let (e_n, xa_n, k_n, xs_n) = run(false);
    let onset = xs_a.iter().position(|s| s.0).unwrap();
    assert_eq!(onset, xs_n.iter().position(|s| s.0).unwrap());
    for i in onset.saturating_sub(5)..onset + 5 {
        assert!(
            // Only the K_d floor acting about another point differs: K_d·3 mm/D per cycle.
            (xs_a[i].1 - xs_n[i].1).abs() < 1e-7,
            "x_c differs at the onset: {} vs {}",
            xs_a[i].1,
            xs_n[i].1
        );
    }
    println!(
        "steady E: anchored {e_a:.4} N (x_adm {:.3} mm), nominal-path anchor {e_n:.4} N (x_adm {:.3} mm)",
        xa_a * 1e3,
        xa_n * 1e3
    );
    // Type-1 loop: E = K_d·x_adm in steady state.
    assert_relative_eq!(e_a, k_a * xa_a, max_relative = 0.05);
    assert_relative_eq!(e_n, k_n * xa_n, max_relative = 0.05);
    assert!(xa_n > x_surf && xa_a < 1e-3, "x_adm {xa_a} / {xa_n}");
    assert!(e_a.abs() < 0.25 * e_n.abs(), "{e_a} vs {e_n}");
}

/// Continuous re-anchoring (`normal.anchor_rate_per_s`): on the same spring 3 mm
/// beyond the nominal path, *without* the onset anchor, the steady error K_d·x_adm that the
/// nominal-path anchor leaves (K_d·(3 mm + penetration)) decays to nothing at the rate β: the
/// loop is type 1 against its own K_d spring. The hand-over itself does not move the command:
/// the largest change of x_c from one cycle to the next stays within 1 % of the run without
/// it (7.25 µm, the contact transient).
#[test]
fn continuous_anchor_removes_the_steady_error_of_a_long_contact() {
    let dt = 1e-3;
    let (k_env, x_surf, f_ref, v_app) = (90_000.0, 3e-3, 50.0, 3e-3);
    let run = |rate: f64| {
        let p = ControlParams::default();
        let mut cfg = NormalCfg::from_params(&p.normal, true);
        cfg.anchor = false;
        cfg.adapt = false;
        cfg.anchor_rate = rate;
        let mut n = NormalLoop::new(cfg, Rbf::new(0.5, 0.5));
        let (mut f_n, mut in_contact) = (0.0, false);
        let (mut x_prev, mut max_step) = (0.0f64, 0.0f64);
        for _ in 0..6000 {
            let v_lim = if in_contact {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (-v_app, v_app)
            };
            let o = n.update_guarded(f_ref, f_n, in_contact, dt, (-0.01, 0.02), v_lim);
            max_step = max_step.max((o.x - x_prev).abs());
            x_prev = o.x;
            f_n = (k_env * (o.x - x_surf)).max(0.0);
            in_contact = f_n > 5.0;
        }
        (f_ref - f_n, n.adm.x, max_step)
    };
    let beta = ControlParams::default().normal.anchor_rate_per_s;
    let (e_on, xa_on, step_on) = run(beta);
    let (e_off, xa_off, step_off) = run(0.0);
    println!(
        "steady E after 6 s: continuous anchor (β = {beta:.2}/s) {e_on:.5} N (x_adm {:.4} mm), \
         without {e_off:.4} N (x_adm {:.3} mm); largest x_c step {:.3} / {:.3} µm",
        xa_on * 1e3,
        xa_off * 1e3,
        step_on * 1e6,
        step_off * 1e6
    );
    assert!(beta > 0.0);
    assert!(e_off > 0.08, "{e_off}");
    assert!(e_on.abs() < 0.01 * e_off, "{e_on} vs {e_off}");
    assert!(xa_on.abs() < 0.01 * xa_off.abs(), "{xa_on} vs {xa_off}");
    assert!(step_on <= 1.01 * step_off, "{step_on} vs {step_off}");
}

/// `conditioning.deadband_compensation` on FDAFC's normal loop. The conditioned force is the true force less d
/// (the conditioning's deadband, outside ±d); with the continuous anchor the loop is type 1 and
/// settles where the force it is given equals F_dd: the true force d above it. With the shift
/// undone the true force settles on F_dd.
#[test]
fn normal_loop_deadband_compensation_removes_the_deadband_bias() {
    let dt = 1e-3;
    let d = ConditioningParams::default().deadband_n;
    let (k_env, x_surf, f_ref) = (60_000.0, 1e-3, 50.0);
    let run = |comp: f64| {
        let p = ControlParams::default();
        let cfg = NormalCfg::from_params(&p.normal, true);
        let mut n = NormalLoop::new(cfg, Rbf::new(0.5, 0.5));
        // Start in contact at the reference force (perfect servo, linear spring).
        let mut x = x_surf + f_ref / k_env;
        n.ff.x = x;
        n.ff.target = x;
        for _ in 0..20_000 {
            let f_true = (k_env * (x - x_surf)).max(0.0);
            x = n
                .update(
                    f_ref,
                    deadband_inverse(deadband(f_true, d), comp),
                    true,
                    dt,
                    -0.01,
                    0.02,
                )
                .x;
        }
        k_env * (x - x_surf) - f_ref
    };
    let (off, on) = (run(0.0), run(d));
    println!("steady F_n − F_dd: without compensation {off:.5} N, with {on:.2e} N (d = {d} N)");
    assert!(
        (off - d).abs() < 2e-3,
        "uncompensated loop holds F_dd + d: {off}"
    );
    assert!(on.abs() < 2e-3, "compensated loop holds F_dd: {on}");
}

/// Direct feed-forward (`normal.feedforward_direct`): the part of a change of F_dd that moves
/// the offset no faster than the approach speed is applied without the prefilter, so a ramp
/// is followed without the prefilter's lag 2/ω_ff; a step is still shaped (its first cycle moves
/// the offset by at most v_app·dt plus the prefilter's first step).
#[test]
fn direct_feedforward_follows_a_ramp_without_lag_and_still_shapes_a_step() {
    let dt = 1e-3;
    let v_app = 3e-3;
    let mk = |direct: bool| {
        let mut n = normal_loop();
        n.cfg.adapt = false;
        n.cfg.est_excitation = f64::INFINITY;
        n.cfg.est_rest = false;
        n.cfg.t_d = 0.0;
        n.cfg.ff_direct = direct;
        n.cfg.v_direct = v_app;
        n
    };
    let rate = -40.0; // N/s
    let mut lag = [0.0; 2];
    for (i, direct) in [true, false].into_iter().enumerate() {
        let mut n = mk(direct);
        for _ in 0..100 {
            n.update(80.0, 80.0, true, dt, -0.01, 0.02);
        }
        // Balanced (F_n = F_dd): only the feed-forward moves x_c.
        let mut f = 80.0;
        for _ in 0..500 {
            f += rate * dt;
            n.update(f, f, true, dt, -0.01, 0.02);
        }
        // Lag of the offset behind its target, in seconds of the ramp.
        lag[i] = (n.ff.target - n.ff.x) / (rate / n.est.k);
    }
    let w_ff = normal_loop().cfg.w_ff;
    println!(
        "ramp lag: direct {:.3} ms, prefiltered {:.3} ms (2/ω_ff = {:.3} ms)",
        lag[0] * 1e3,
        lag[1] * 1e3,
        2e3 / w_ff
    );
    assert!(lag[0].abs() < 1e-6, "direct lag {}", lag[0]);
    // 2/ω_ff continuous; the semi-implicit Euler prefilter lags one cycle less.
    assert_relative_eq!(lag[1], 2.0 / w_ff - dt, max_relative = 0.01);
    // A 30 N step: the first cycle moves the offset by ≤ v_app·dt + ω²dt²·Δx; it completes.
    let mut n = mk(true);
    for _ in 0..100 {
        n.update(50.0, 50.0, true, dt, -0.01, 0.02);
    }
    let x0 = n.ff.x;
    let dx = 30.0 / n.est.k;
    n.update(80.0, 80.0, true, dt, -0.01, 0.02);
    let first = n.ff.x - x0;
    assert!(
        first <= v_app * dt + w_ff * w_ff * dt * dt * dx + 1e-12,
        "first step {first}"
    );
    for _ in 0..500 {
        n.update(80.0, 80.0, true, dt, -0.01, 0.02);
    }
    assert_relative_eq!(n.ff.x - x0, dx, max_relative = 1e-3);
}

/// Lag compensation (`normal.lag_compensation`): when the true force is on a ramping reference
/// the measurement, delayed by the low-pass group delay τ, reads F_dd(t − τ); with the
/// compensation the admittance sees no error and stays at rest, without it it sees τ·Ḟ_dd and
/// drifts (the loop would pull the true force off the ramp by that much).
#[test]
fn lag_compensation_sees_no_error_when_the_true_force_is_on_a_ramp() {
    let dt = 1e-3;
    let tau = std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI * 40.0);
    // The drift the ramp causes: against the same run without the ramp (the warm-up's start in
    // contact at 80 N leaves a small K_d pull of its own).
    let run = |comp: bool, rate: f64| {
        let mut n = normal_loop();
        n.cfg.adapt = false;
        n.cfg.est_excitation = f64::INFINITY;
        n.cfg.est_rest = false;
        n.cfg.ff_direct = true;
        n.cfg.v_direct = 3e-3;
        n.cfg.lag_comp = comp;
        n.cfg.meas_lag = tau;
        for _ in 0..100 {
            n.update(80.0, 80.0, true, dt, -0.01, 0.02);
        }
        for i in 1..=500 {
            let t = i as f64 * dt;
            let f_dd = 80.0 + rate * t;
            let f_meas = 80.0 + rate * (t - tau).max(0.0);
            n.update(f_dd, f_meas, true, dt, -0.01, 0.02);
        }
        n.adm.v
    };
    let with = run(true, -40.0) - run(true, 0.0);
    let without = run(false, -40.0) - run(false, 0.0);
    println!(
        "admittance drift on the ramp: compensated {:.5} mm/s, not {:.5} mm/s",
        with * 1e3,
        without * 1e3
    );
    assert!(without.abs() > 1e-5, "{without}");
    assert!(with.abs() < 0.02 * without.abs(), "{with} vs {without}");
}

/// `normal.estimator_fall_limit` off (the preset): excited on 90 N/mm, then at
/// rest for 1 s (the estimate is held: no excitation), then excited again on a contact that
/// has softened to 45 N/mm — the estimate follows the new data at once (the old ones have been
/// forgotten meanwhile); with the fall limit on it may fall only as exp(−t/horizon) and is still
/// far above after 0.1 s.
#[test]
fn stiffness_estimate_follows_a_softer_contact_without_the_fall_limit() {
    let run = |limit: bool| {
        let mut cfg = normal_loop().cfg;
        cfg.est_fall_limit = limit;
        let mut est = railmill_control::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
        let mut x_lag = 0.0f64;
        let mut at_01 = 0.0;
        for i in 0..4000 {
            let t = i as f64 * 1e-3;
            let k_true = if t < 3.0 { 90_000.0 } else { 45_000.0 };
            let moving = !(2.0..3.0).contains(&t);
            let x_c = if moving {
                1e-3 + 2e-4 * (2.0 * std::f64::consts::PI * 3.0 * t).sin()
            } else {
                1e-3
            };
            x_lag += (x_c - x_lag) * (1e-3 / (cfg.est_lag + 1e-3));
            est.update(x_c, k_true * (x_lag - 0.5e-3), true, 1e-3, &cfg);
            if i == 3100 {
                at_01 = est.k;
            }
        }
        (at_01, est.k)
    };
    let (free_01, free_end) = run(false);
    let (lim_01, lim_end) = run(true);
    println!(
        "0.1 s after the drop: {:.1} N/mm (fall limit: {:.1}); after 1 s: {:.1} ({:.1})",
        free_01 / 1e3,
        lim_01 / 1e3,
        free_end / 1e3,
        lim_end / 1e3
    );
    assert!(
        lim_01 >= 90_000.0 * (-0.1f64 / 0.2).exp() * 0.99,
        "limit {lim_01}"
    );
    assert!(free_01 < 0.9 * lim_01, "{free_01} vs {lim_01}");
    assert!((free_end - 45_000.0).abs() < 0.05 * 45_000.0, "{free_end}");
}

/// A linear contact behind the lag the estimator assumes (`x_lag` is the tool's offset as the
/// measured force sees it): F = k·(x_lag − x_s) + noise.
struct LaggedContact {
    x_lag: f64,
    seed: u64,
}
impl LaggedContact {
    fn new(x0: f64) -> Self {
        Self {
            x_lag: x0,
            seed: 0x2545_F491_4F6C_DD1D,
        }
    }
    fn force(&mut self, x_c: f64, k: f64, x_s: f64, noise: f64, cfg: &NormalCfg) -> f64 {
        self.x_lag += (x_c - self.x_lag) * (1e-3 / (cfg.est_lag + 1e-3));
        self.seed ^= self.seed << 13;
        self.seed ^= self.seed >> 7;
        self.seed ^= self.seed << 17;
        let u = (self.seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        k * (self.x_lag - x_s) + 2.0 * noise * u
    }
}

/// `normal.estimator_rest_decrease`: excited on 90 N/mm, then at rest (the estimate
/// held for lack of excitation) for 0.5 s with ±0.5 N of noise — the at-rest rule does not
/// ratchet on the noise — then the contact softens to 45 N/mm at constant offset. The rate
/// form cannot see it (Ḟ < 0 at ẋ = 0 is rejected, and there is no excitation): the estimate
/// stays at 90. The at-rest rule reads the force's shortfall against the held estimate's
/// prediction as the softer contact: 45 N/mm within a few cycles.
#[test]
fn rest_decrease_finds_a_softer_contact_at_rest() {
    let run = |rest: bool| {
        let mut cfg = normal_loop().cfg;
        cfg.est_rest = rest;
        let mut est = railmill_control::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
        let mut plant = LaggedContact::new(0.0);
        let (mut k_rest_min, mut k_rest_max, mut k_at_20ms) = (f64::INFINITY, 0.0f64, 0.0);
        let mut k_before = 0.0;
        for i in 0..4000 {
            let t = i as f64 * 1e-3;
            let x_c = if t < 2.0 {
                1e-3 + 2e-4 * (2.0 * std::f64::consts::PI * 3.0 * t).sin()
            } else {
                1e-3
            };
            let k_true = if t < 3.5 { 90_000.0 } else { 45_000.0 };
            let f = plant.force(x_c, k_true, 0.5e-3, 0.5, &cfg);
            est.update(x_c, f, true, 1e-3, &cfg);
            if (3.0..3.5).contains(&t) {
                k_rest_min = k_rest_min.min(est.k);
                k_rest_max = k_rest_max.max(est.k);
                k_before = est.k;
            }
            if i == 3520 {
                k_at_20ms = est.k;
            }
        }
        (k_before, k_rest_min, k_rest_max, k_at_20ms, est.k)
    };
    let (on_before, on_min, on_max, on_20, on_end) = run(true);
    let (off_before, _, _, off_20, off_end) = run(false);
    println!(
        "at rest on 90 N/mm: {:.2}..{:.2} N/mm (held {:.2}); 20 ms after the softening to 45: \
         {:.2} N/mm (rule off: {:.2}); 0.5 s after: {:.2} ({:.2})",
        on_min / 1e3,
        on_max / 1e3,
        off_before / 1e3,
        on_20 / 1e3,
        off_20 / 1e3,
        on_end / 1e3,
        off_end / 1e3
    );
    // Before the softening both hold the excited estimate; the noise moves the rule's value
    // down by at most its own amplitude over the force and never ratchets it down.
    assert!(
        (off_before - 90_000.0).abs() < 0.05 * 90_000.0,
        "{off_before}"
    );
    assert!(
        on_max <= off_before * (1.0 + 1e-9),
        "{on_max} vs {off_before}"
    );
    // The rule's value is k̂₀·F_n/F_pred: a noise sample of −a on F ≈ 45 N lowers it by a/F
    // (1.1 % for a = 0.5 N), and only while it lasts.
    let dip = 1.0 - 0.5 / 45.0 - 0.002;
    assert!(on_min > dip * off_before, "{on_min} vs {off_before}");
    assert!(on_before > dip * off_before);
    // After it: the rule finds the softer contact, the rate form alone does not.
    assert!((on_20 - 45_000.0).abs() < 0.03 * 45_000.0, "{on_20}");
    assert!((on_end - 45_000.0).abs() < 0.03 * 45_000.0, "{on_end}");
    assert!(
        off_20 > 0.95 * off_before && off_end > 0.95 * off_before,
        "{off_end}"
    );
}

proptest! {
    /// The at-rest rule never moves the estimate beyond the truth: below the excitation
    /// threshold (no least-squares update), moving into the material or standing still, on a
    /// fixed linear contact, the estimate stays between the held value k̂₀ and the true
    /// stiffness (it is the secant through the surface the held estimate implies, which tends to
    /// the truth as the penetration grows); it only ever lowers k̂ (a stiffer truth leaves
    /// it at k̂₀); moving out of the material (where the secant would amplify the held
    /// estimate's error) it is used only within 1 % of the implied penetration, so it stays
    /// within ≈ 1 % of that band there; never below k̂₀/4 in any case.
    #[test]
    fn rest_decrease_stays_between_the_held_estimate_and_the_truth(
        k_true_mm in 20.0f64..200.0,
        prior_ratio in 0.5f64..2.0,
        speed_mm_s in -0.2f64..0.2,
        pen_mm in 0.2f64..2.0,
    ) {
        let mut cfg = normal_loop().cfg;
        cfg.est_rest = true;
        let k_true = k_true_mm * 1000.0;
        let k0 = (k_true * prior_ratio).clamp(cfg.k_contact_min, cfg.k_contact_max);
        let mut est = railmill_control::fdafc::StiffnessEstimator::new(k0);
        // The tool stands at the penetration pen_mm (the lag state already there), then moves
        // at speed_mm_s, below the excitation threshold.
        let x_s = 0.0;
        let x0 = pen_mm * 1e-3;
        let mut plant = LaggedContact::new(x0);
        // The estimator's own lag state settles on x0 out of contact first.
        for _ in 0..2000 {
            est.update(x0, 0.0, false, 1e-3, &cfg);
        }
        let (lo, hi) = (k0.min(k_true), k0.max(k_true));
        for i in 0..1500 {
            let x_c = x0 + speed_mm_s * 1e-3 * (i as f64 * 1e-3);
            let f = plant.force(x_c, k_true, x_s, 0.0, &cfg);
            if f <= 0.0 {
                break;
            }
            let k = est.update(x_c, f, true, 1e-3, &cfg);
            // Moving out, the rule is allowed down to 1 % of the implied penetration
            // p₀ = F₀/k̂₀, where the secant's excess error is ≤ 1.02 %·|k_e/k̂₀ − 1|.
            let slack = if speed_mm_s < 0.0 {
                0.0102 * (k_true / k0 - 1.0).abs()
            } else {
                0.0
            };
            prop_assert!(k >= lo * (1.0 - slack - 1e-9) && k <= hi * (1.0 + 1e-9),
                "k̂ {k} outside [{lo}, {hi}] (slack {slack}) at step {i}");
            prop_assert!(k >= 0.25 * k0 * (1.0 - 1e-9));
            if k_true >= k0 && speed_mm_s >= 0.0 {
                prop_assert!((k - k0).abs() <= 1e-9 * k0, "k̂ {k} moved from {k0}");
            }
        }
    }
}

/// `normal.reschedule_on_estimate`, on the normal loop in closed loop with a lagged
/// linear contact (a 5 ms servo): settled on 90 N/mm at rest, the contact softens to 45 N/mm
/// at constant offset. A force step d on this damper-type loop leaves ∫E dt = C_d·d/k_e
/// (docs/fdafc.md, "The stiffness estimate"). Without the at-rest rule C_d stays placed on
/// the stiff contact until the motion has re-identified it; with it k̂ falls at once but the
/// projection alone leaves M_d (and with it C_d) on the slow edge of the new band; with the
/// re-placement C_d/(K_d + k̂) and M_d/(K_d + k̂) — the loop's time constant against a force
/// step and its bandwidth — are the same just after the softening as before, and ∫E is
/// smallest. (Once the loop moves, the least-squares fit takes over and the projection
/// alone places M_d, C_d again.)
#[test]
fn rest_replacement_keeps_the_loop_time_constant_when_the_contact_softens() {
    let run = |rest: bool, repl: bool| {
        let mut n = normal_loop();
        n.cfg.est_rest = rest;
        n.cfg.reschedule = repl;
        let dt = 1e-3;
        let (mut x, mut x_c) = (0.0f64, 0.0f64);
        let x_s = 0.5e-3;
        let (mut ratio_before, mut int_e) = ((0.0, 0.0), 0.0);
        let mut ratio_after = (0.0, 0.0);
        let mut seed = 99u64;
        for i in 0..5000 {
            let t = i as f64 * dt;
            let k_true = if t < 4.0 { 90_000.0 } else { 45_000.0 };
            x += (x_c - x) * (dt / (0.005 + dt));
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let noise = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2;
            let f = (k_true * (x - x_s)).max(0.0) + noise;
            // A reference that moves early on (so the estimate is excited and found), then
            // holds: 30 → 60 N over 0.5–1.5 s, constant after.
            let f_ref = 30.0 + 30.0 * ((t - 0.5) / 1.0).clamp(0.0, 1.0);
            let out = n.update(f_ref, f, f > 5.0 || x > x_s, dt, -0.01, 0.02);
            x_c = out.x;
            let kl = n.k + n.est.k;
            if (3.9..4.0).contains(&t) {
                ratio_before = (n.m / kl, n.c / kl);
            }
            // Just after the softening, while the tool has not moved yet (the at-rest rule's
            // estimate; the least-squares fit takes over once the loop moves).
            if (4.002..4.003).contains(&t) {
                ratio_after = (n.m / kl, n.c / kl);
            }
            if t >= 4.0 {
                int_e += (f_ref - f) * dt;
            }
        }
        (ratio_before, ratio_after, int_e, n.est.k)
    };
    let (b_on, a_on, ie_on, k_on) = run(true, true);
    let (b_est, a_est, ie_est, k_est) = run(true, false);
    let (_, _, ie_off, k_off) = run(false, false);
    println!(
        "∫E after the softening: re-placed {ie_on:.3} N·s, at-rest estimate only {ie_est:.3}, \
         neither {ie_off:.3} (final k̂ {:.1} / {:.1} / {:.1} N/mm); C_d/(K_d+k̂) {:.4} → {:.4} s \
         (re-placed), {:.4} → {:.4} s (estimate only); M_d/(K_d+k̂) {:.3e} → {:.3e} vs {:.3e} → {:.3e}",
        k_on / 1e3,
        k_est / 1e3,
        k_off / 1e3,
        b_on.1,
        a_on.1,
        b_est.1,
        a_est.1,
        b_on.0,
        a_on.0,
        b_est.0,
        a_est.0
    );
    // Re-placed: the time constant and the bandwidth are kept through the softening.
    assert!(
        (a_on.1 - b_on.1).abs() < 0.02 * b_on.1,
        "{b_on:?} → {a_on:?}"
    );
    assert!(
        (a_on.0 - b_on.0).abs() < 0.02 * b_on.0,
        "{b_on:?} → {a_on:?}"
    );
    // Projection only: the time constant has grown (M_d on the slow edge of the new band).
    assert!(a_est.1 > 1.1 * b_est.1, "{b_est:?} → {a_est:?}");
    // ∫E: each part lowers it; all settle on the softer contact.
    assert!(
        ie_on < ie_est && ie_est < ie_off,
        "{ie_on} {ie_est} {ie_off}"
    );
    for k in [k_on, k_est, k_off] {
        assert!((k - 45_000.0).abs() < 0.1 * 45_000.0, "{k}");
    }
}
