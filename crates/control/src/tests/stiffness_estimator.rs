//! FDAFC's contact-stiffness estimate (`fdafc.rs` `StiffnessEstimator`).

use super::normal_loop::normal_loop;
use crate::fdafc::NormalCfg;
use proptest::prelude::*;

#[test]
fn stiffness_estimator_finds_the_contact_stiffness_and_does_not_fall_on_a_force_jump() {
    let cfg = normal_loop().cfg;
    let mut est = crate::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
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
        let mut est = crate::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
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
        let mut est = crate::fdafc::StiffnessEstimator::new(cfg.k_contact_prior);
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
        let mut est = crate::fdafc::StiffnessEstimator::new(k0);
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

/// The estimate in closed loop: the rate fit's bias and the lock-in that avoids it.
mod closed_loop_bias {
    use crate::fdafc::*;
    use crate::params::ControlParams;

    /// A tiny deterministic generator (xorshift64*), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        /// Standard normal (Box–Muller).
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform().max(1e-300), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// The closed-loop model of docs/plant.md "Numerics": a surface that moves like the burr
    /// field (a Gauss–Markov height on knots 125 ms apart, SD 0.36 mm, correlation 1 s: 5 mm at
    /// 5 mm/s, linear between the knots), a commanded offset that follows it 25 ms late (the
    /// loop tracking it) plus the estimator's dither, the command reaching the tool through the
    /// tuning's motion model (critically damped at ω_m, 2/ω_m = 16 ms) and 5 ms of transport,
    /// and the force k·(x_tool − x_s) measured with 0.2 N of noise at 1 kHz. Returns the lowest
    /// and the mean estimate over the last 15 s of a 20 s run, as fractions of k.
    fn closed_loop(k: f64, seed: u64, dither: (f64, f64, f64)) -> (f64, f64) {
        let dt = 1e-3;
        let p = ControlParams::default();
        let mut c = NormalCfg::from_params(&p.normal, false);
        c.est_dither = dither.0;
        c.est_dither_w = std::f64::consts::TAU * dither.1;
        c.est_dither_t = dither.2;
        let mut est = StiffnessEstimator::new(c.k_contact_prior);
        let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let n = 20_000;
        let knot = 125;
        let rho: f64 = (-0.125f64).exp();
        let mut h = vec![0.0f64; n / knot + 2];
        for i in 1..h.len() {
            h[i] = rho * h[i - 1] + (1.0 - rho * rho).sqrt() * 0.36e-3 * rng.normal();
        }
        let surf = |i: usize| {
            let (j, r) = (i / knot, (i % knot) as f64 / knot as f64);
            h[j] + r * (h[j + 1] - h[j])
        };
        let w_m = 2.0 / 0.016;
        let (mut x_t, mut v_t) = (0.0f64, 0.0f64);
        let mut cmd = vec![0.0f64; n];
        let (mut lo, mut sum, mut cnt) = (f64::MAX, 0.0, 0.0);
        let p0 = 1e-3;
        for i in 0..n {
            let follow = surf(i.saturating_sub(25));
            cmd[i] = follow + p0 + est.dither;
            // 5 ms of transport, then the motion loop (semi-implicit Euler, ω_m·dt = 0.125).
            let target = cmd[i.saturating_sub(5)];
            v_t += dt * (w_m * w_m * (target - x_t) - 2.0 * w_m * v_t);
            x_t += dt * v_t;
            if i < 200 {
                x_t = target;
                v_t = 0.0;
            }
            let f = k * (x_t - surf(i)) + 0.2 * rng.normal();
            // The estimator sees the previous cycle's command.
            let x_prev = cmd[i.saturating_sub(1)];
            let kh = est.update(x_prev, f, true, dt, &c);
            if i >= 5000 {
                lo = lo.min(kh / k);
                sum += kh / k;
                cnt += 1.0;
            }
        }
        (lo, sum / cnt)
    }

    /// The bias the lock-in removes: on the closed-loop model the rate fit Ḟ_n = k·ẋ_c falls to
    /// 0.52–0.62 of the true 13.8 N/mm at its lowest (three surfaces), because ẋ_c ≈ ẋ_s.
    #[test]
    fn rate_fit_reads_a_soft_contact_when_the_offset_follows_the_surface() {
        for seed in 1..4 {
            let (lo, mean) = closed_loop(13.8e3, seed, (0.0, 15.0, 2.0));
            println!("rate fit, seed {seed}: lowest {lo:.3}, mean {mean:.3} of k");
            assert!(lo < 0.7, "seed {seed}: lowest {lo}");
        }
    }

    /// The lock-in on the same model (dither 0.2 N at 15 Hz, horizon 2 s): its estimate is the
    /// contact stiffness times the chain's magnitude |H(ω_d)| at the dither frequency (the
    /// model's motion loop: 1/(1 + (ω_d/ω_m)²) = 0.64), mean within 8 % of k·|H| and never below
    /// 0.75·k·|H| after the first 5 s, at 13.8 and 58 N/mm: the offset's tracking of the surface
    /// no longer enters. It fails if that bias returns (the rate fit's 0.5). What it does not
    /// remove is |H(ω_d)| itself, which the controller does not know (docs/plant.md, "Numerics").
    #[test]
    fn lock_in_is_unbiased_by_the_tracked_surface_up_to_the_chain_magnitude() {
        let w = std::f64::consts::TAU * 15.0;
        let h = 1.0 / (1.0 + (w * 0.016 / 2.0).powi(2));
        for k in [13.8e3, 58e3] {
            for seed in 1..4 {
                let (lo, mean) = closed_loop(k, seed, (0.2, 15.0, 2.0));
                println!(
                    "lock-in, {:.1} N/mm, seed {seed}: lowest {:.3}, mean {:.3} of k·|H|",
                    k / 1e3,
                    lo / h,
                    mean / h
                );
                assert!(
                    (mean / h - 1.0).abs() < 0.08,
                    "{k} seed {seed}: mean {mean}"
                );
                assert!(lo / h > 0.75, "{k} seed {seed}: lowest {lo}");
            }
        }
    }
}
