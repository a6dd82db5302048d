//! FDAFC's normal loop (`fdafc.rs` `NormalLoop`): Eqs. 27 and 29, the damping condition, the
//! feed-forward, the anchors, the deadband compensation and the lag compensation.

use crate::conditioning::{deadband, deadband_inverse};
use crate::fdafc::{NormalCfg, NormalLoop, lyapunov};
use crate::params::*;
use crate::rbf::Rbf;
use approx::assert_relative_eq;
use proptest::prelude::*;

/// The default normal loop with its settings edited by `edit`.
fn normal_loop_with(edit: impl FnOnce(&mut NormalCfg)) -> NormalLoop {
    let mut cfg = NormalCfg::from_params(&ControlParams::default().normal, true);
    edit(&mut cfg);
    NormalLoop::new(cfg, Rbf::new(0.5, 0.5))
}

/// These tests set the impedance state x_adm and call the loop "in contact" from the first
/// cycle; the re-anchoring at contact onset (tested on its own below) would hand that x_adm
/// to the feed-forward offset. They are about the laws at a given impedance state.
pub(super) fn normal_loop() -> NormalLoop {
    normal_loop_with(|c| c.anchor = false)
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
        let mut n = normal_loop_with(|c| {
            c.anchor = anchor;
            c.adapt = false;
            // The onset anchor alone (the continuous one is tested below).
            c.anchor_rate = 0.0;
        });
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
        let mut n = normal_loop_with(|c| {
            c.anchor = false;
            c.adapt = false;
            c.anchor_rate = rate;
        });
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
        let mut n = normal_loop_with(|_| {});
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
