//! FDAFC tangential force–speed loop (Eqs. 10–13) and the normal-force reference update
//! (Eqs. 14–17).

use crate::params::{FeedUpdate, ReferenceLaw};

/// Eq. 10: feed per tooth f_z = V / (Z′·n), with n in rev/min; m per tooth.
pub fn feed_per_tooth(feed_speed: f64, flutes: u32, spindle_rpm: f64) -> f64 {
    feed_speed / (flutes as f64 * spindle_rpm / 60.0)
}

/// Eq. 11: the force law's dependence on the feed per tooth, F ∝ f_z^κ (the other factors of
/// Eq. 11 — K_F, a_e, a_p, Z″, d — cancel in every ratio the controller takes).
pub fn force_ratio(fz: f64, fz_nominal: f64, kappa: f64) -> f64 {
    (fz / fz_nominal).powf(kappa)
}

/// Eqs. 14–17, ratio as Eq. 14 implies it (a slower feed lowers the expected normal force):
/// `u = f_z/f̄_z − 1` is the relative feed-per-tooth correction.
/// * `Power`: F_dd = f_dn·(1+u)^κ (Eq. 14 divided by itself, exact);
/// * `Scheduled`: F_dd = f_dn·(1+u)·[1 + γ·ρ], ρ = u saturated to ±δ_f before evaluation
///   (Eq. 17 with the ratio of Eq. 15 turned the right way up). γ = κ − 1 = −0.25 makes it the
///   first-order expansion of the power law.
pub fn normal_reference(
    f_dn: f64,
    u: f64,
    law: ReferenceLaw,
    kappa: f64,
    gamma: f64,
    bound: f64,
) -> f64 {
    match law {
        ReferenceLaw::Power => f_dn * (1.0 + u).max(0.0).powf(kappa),
        ReferenceLaw::Scheduled => {
            let rho = u.clamp(-bound, bound);
            f_dn * (1.0 + u) * (1.0 + gamma * rho)
        }
    }
}

railmill_core::slewed! {
    /// The numeric settings of the feed loop: on a parameter change each `slew` field moves
    /// toward its new value with the slew time constant, each `snap` field takes it at once.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct FeedLoopCfg {
        snap pub mode: FeedUpdate,
        /// κ, the force-law exponent (Eq. 11).
        slew pub kappa: f64,
        /// δ_f.
        slew pub bound: f64,
        /// τ of the incremental law, s.
        slew pub time_constant: f64,
        /// z_p of the proportional law (dimensionless).
        slew pub gain_proportional: f64,
        /// |du/dt| limit, 1/s.
        slew pub rate_limit: f64,
        /// Lower bound of the normalising force, N.
        slew pub force_floor: f64,
        /// `tangential.rate_limit`: the rate limit applies (else only the ±δ_f bound).
        snap pub rate_limited: bool,
    }
}

/// Result of one feed-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeedLoopOut {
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
/// F_t is the force the controllers share ([`crate::controllers::Common::forces`]: with the
/// conditioning's deadband shift undone when `conditioning.deadband_compensation`, so the
/// integrating law settles on the true force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedLoop {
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
    pub fn u(&self) -> f64 {
        self.u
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
