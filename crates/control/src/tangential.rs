//! FDAFC tangential force–speed loop (Eqs. 10–13) and the normal-force reference update
//! (Eqs. 14–17).

use crate::params::{FeedUpdate, ReferenceLaw, TangentialParams};

/// Eq. 10: feed per tooth f_z = V / (Z′·n), with n in rev/min; m per tooth.
pub(crate) fn feed_per_tooth(feed_speed: f64, flutes: u32, spindle_rpm: f64) -> f64 {
    feed_speed / (flutes as f64 * spindle_rpm / 60.0)
}

/// Eq. 11: the force law's dependence on the feed per tooth, F ∝ f_z^κ (the other factors of
/// Eq. 11 — K_F, a_e, a_p, Z″, d — cancel in every ratio the controller takes).
pub(crate) fn force_ratio(fz: f64, fz_nominal: f64, kappa: f64) -> f64 {
    (fz / fz_nominal).powf(kappa)
}

/// Eqs. 14–17, ratio as Eq. 14 implies it (a slower feed lowers the expected normal force):
/// `u = f_z/f̄_z − 1` is the relative feed-per-tooth correction.
/// * `Power`: F_dd = f_dn·(1+u)^κ (Eq. 14 divided by itself, exact);
/// * `Scheduled`: F_dd = f_dn·(1+u)·[1 + γ·ρ], ρ = u saturated to ±δ_f before evaluation
///   (Eq. 17 with the ratio of Eq. 15 turned the right way up). γ = κ − 1 = −0.25 makes it the
///   first-order expansion of the power law.
pub(crate) fn normal_reference(
    f_dn: f64,
    u: f64,
    law: ReferenceLaw,
    kappa: f64,
    gamma: f64,
    bound: f64,
) -> f64 {
    match law {
        ReferenceLaw::Power => f_dn * force_ratio((1.0 + u).max(0.0), 1.0, kappa),
        ReferenceLaw::Scheduled => {
            let rho = u.clamp(-bound, bound);
            f_dn * (1.0 + u) * (1.0 + gamma * rho)
        }
    }
}

railmill_core::slewed! {
    /// The numeric settings of the feed loop (from the `tangential` section): on a parameter
    /// change each `slew` field moves toward its new value with the slew time constant, each
    /// `snap` field takes it at once.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct FeedLoopCfg from(t: TangentialParams) {
        snap pub mode: FeedUpdate [update],
        /// κ, the force-law exponent (Eq. 11).
        slew pub kappa: f64 [force_exponent],
        /// δ_f.
        slew pub bound: f64 [feed_bound],
        /// τ of the incremental law, s.
        slew pub time_constant: f64 [time_constant_s],
        /// z_p of the proportional law (dimensionless).
        slew pub gain_proportional: f64 [gain_proportional],
        /// |du/dt| limit, 1/s.
        slew pub rate_limit: f64 [rate_limit_per_s],
        /// Lower bound of the normalising force, N.
        slew pub force_floor: f64 [force_floor_n],
        /// `tangential.rate_limit`: the rate limit applies (else only the ±δ_f bound).
        snap pub rate_limited: bool [rate_limit],
    }
}

/// Result of one feed-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct FeedLoopOut {
    /// u = f_z/f̄_z − 1 = −v_c/v_d.
    pub u: f64,
    pub saturated: bool,
    pub rate_limited: bool,
}

/// Eqs. 12–13 with the sign corrected (the loop slows the feed when F_t > F_dt):
/// v_t = v_d − v_c with v_c = z·(F_t − F_dt). In feed-per-tooth normalised form
/// (u = −v_c/v_d, e_n = (F_dt − F_t)/(κ·max(F_dt, F_floor))):
/// * incremental: u(k) = u(k−1) + (dt/τ)·e_n — with F_t ∝ (1+u)^κ the linearised loop is
///   du/dt = −(u−u*)/τ, whatever the force level (the normalisation is the gain schedule);
/// * proportional: u(k) = z_p·e_n (Eq. 13 as printed: leaves a steady error).
///
/// The correction is saturated to ±δ_f (before the reference update evaluates it), rate
/// limited, and the incremental state is the applied (saturated, rate-limited) value, so it
/// cannot wind up. Without contact (F_t = 0: "only speed control") u returns to 0.
/// F_t is the force the controllers share ([`crate::laws::Common::forces`]: with the
/// conditioning's deadband shift undone when `conditioning.deadband_compensation`, so the
/// integrating law settles on the true force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FeedLoop {
    pub cfg: FeedLoopCfg,
    u: f64,
}

impl FeedLoop {
    pub fn new(cfg: FeedLoopCfg) -> Self {
        Self { cfg, u: 0.0 }
    }
    pub fn reset(&mut self) {
        self.u = 0.0;
    }
    pub fn update(&mut self, f_t: f64, f_t_ref: f64, active: bool, dt: f64) -> FeedLoopOut {
        let c = &self.cfg;
        let target = if active {
            let e_n = (f_t_ref - f_t) / (c.kappa * f_t_ref.max(c.force_floor));
            match c.mode {
                FeedUpdate::Incremental => self.u + dt / c.time_constant * e_n,
                FeedUpdate::Proportional => c.gain_proportional * e_n,
            }
        } else {
            0.0
        };
        let sat = target.clamp(-c.bound, c.bound);
        let saturated = sat != target;
        let new = if c.rate_limited {
            let step = c.rate_limit * dt;
            sat.clamp(self.u - step, self.u + step)
        } else {
            sat
        };
        let rate_limited = new != sat;
        self.u = new;
        FeedLoopOut {
            u: new,
            saturated,
            rate_limited,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::params::ControlParams;
    use approx::assert_relative_eq;

    /// The default feed loop's settings with the law `mode`.
    pub(crate) fn feed_cfg(mode: FeedUpdate) -> FeedLoopCfg {
        let t = ControlParams::default().tangential;
        FeedLoopCfg {
            mode,
            ..FeedLoopCfg::from_params(&t)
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
        assert_eq!(l.u, 0.0);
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
}
