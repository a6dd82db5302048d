//! The control laws `none`, `impedance`, `pi-admittance(-gs)` and `fdafc(-normal)` behind
//! [`ForceController`] (dispatched by [`crate::force_controller::Controller`]), with bumpless
//! parameter changes: a new parameter set becomes the *target*; the numeric gains in use move
//! toward it with the first-order time constant `slew.time_constant_s`, and no state is reset,
//! so the command is continuous. Every law takes its forces through the same stage,
//! [`Common::forces`] (the conditioning's deadband shift undone when
//! `conditioning.deadband_compensation`), its references from the path, and the same guarded
//! approach ([`Common::rate_bounds`]).

use railmill_core::cycle::{ControllerOutput, Diagnostics};

use crate::admittance::Admittance;
use crate::conditioning::deadband_inverse;
use crate::fdafc::{NormalCfg, NormalLoop, StiffnessEstimator};
use crate::force_controller::{ControllerInput, ForceController};
use crate::params::{ControlParams, PiAdmittanceParams, ReferenceLaw};
use crate::rbf::Rbf;
use crate::tangential::{FeedLoop, FeedLoopCfg, feed_per_tooth, normal_reference};

fn mv(x: &mut f64, target: f64, a: f64) {
    *x += a * (target - *x);
}

/// Settings all controllers share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Common {
    pub x_min: f64,
    pub x_max: f64,
    pub flutes: u32,
    pub spindle_rpm: f64,
    pub slew_tau: f64,
    /// Guarded approach speed, m/s (`safety.approach_speed_mm_s`): the bound on |ẋ_c| while
    /// the conditioned `in_contact` flag is false.
    pub v_approach: f64,
    /// The offset at which contact was last declared, m (−∞ before the first contact): where
    /// the surface was last found. Out of contact, moving back up to it is not guarded.
    pub x_touch: f64,
    /// The `in_contact` flag of the previous cycle.
    pub was_in_contact: bool,
    /// The conditioning's deadband d whose shift [`Common::forces`] undoes, N (0 = the
    /// conditioned force as it comes).
    pub deadband: f64,
}

impl Common {
    pub(crate) fn from(p: &ControlParams) -> Self {
        Self {
            x_min: p.safety.x_c_min_mm / 1000.0,
            x_max: p.safety.x_c_max_mm / 1000.0,
            flutes: p.tangential.flutes,
            spindle_rpm: p.tangential.spindle_rpm,
            slew_tau: p.slew.time_constant_s,
            v_approach: p.safety.approach_speed_mm_s / 1000.0,
            x_touch: f64::NEG_INFINITY,
            was_in_contact: false,
            deadband: if p.conditioning.deadband_compensation {
                p.conditioning.deadband_n
            } else {
                0.0
            },
        }
    }
    /// The forces every controller regulates, (F_t, F_n), N: the conditioned wrench's
    /// magnitudes with the deadband's shift undone ([`deadband_inverse`]: exact outside ±d,
    /// 0 inside), so a loop with integral action settles on the true force, not the force
    /// less d.
    pub fn forces(&self, input: &ControllerInput) -> (f64, f64) {
        (
            deadband_inverse(input.wrench.tangential(), self.deadband),
            deadband_inverse(input.wrench.normal(), self.deadband),
        )
    }
    /// Guarded approach: the bounds (lo, hi) on ẋ_c this cycle, from the offset `x` before the
    /// step. In contact none (`x` at the cycle contact is declared is remembered as the touch
    /// point). Out of contact |ẋ_c| ≤ v_approach, except that up to the last touch point (a
    /// contact lost in the cut) the loop may return at its own speed: that is where the
    /// surface was just found (docs/fdafc.md, "The guarded approach"). Before the first
    /// contact the whole approach is guarded.
    pub fn rate_bounds(&mut self, in_contact: bool, x: f64, dt: f64) -> (f64, f64) {
        let rising = in_contact && !self.was_in_contact;
        self.was_in_contact = in_contact;
        if in_contact {
            if rising {
                self.x_touch = x;
            }
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        let v = self.v_approach;
        let hi = if x < self.x_touch {
            v.max((self.x_touch - x) / dt)
        } else {
            v
        };
        (-v, hi)
    }
    pub(crate) fn alpha(&self, dt: f64) -> f64 {
        if self.slew_tau <= 0.0 {
            1.0
        } else {
            dt / (self.slew_tau + dt)
        }
    }
    /// One step of a parameter slew that has `slewing` seconds left: the blend factor toward
    /// the target (1 on the step that ends it), or `None` once the slew is over.
    pub(crate) fn slew_step(&self, slewing: &mut f64, dt: f64) -> Option<f64> {
        if *slewing <= 0.0 {
            return None;
        }
        *slewing -= dt;
        Some(if *slewing <= 0.0 { 1.0 } else { self.alpha(dt) })
    }
    pub(crate) fn slew(&mut self, t: &Self, a: f64) {
        mv(&mut self.x_min, t.x_min, a);
        mv(&mut self.x_max, t.x_max, a);
        mv(&mut self.spindle_rpm, t.spindle_rpm, a);
        mv(&mut self.v_approach, t.v_approach, a);
        self.flutes = t.flutes;
        self.slew_tau = t.slew_tau;
        // The inverse of the conditioning's map, not a gain: it follows the conditioning at
        // once (ControlCycle::set_params changes both in one cycle).
        self.deadband = t.deadband;
    }
    pub(crate) fn base_output(&self, input: &ControllerInput, feed: f64) -> ControllerOutput {
        ControllerOutput {
            feed_speed: feed,
            f_t_ref: input.path.f_t_ref,
            f_n_ref: input.path.f_n_ref,
            diag: Diagnostics {
                feed_per_tooth: feed_per_tooth(feed, self.flutes, self.spindle_rpm),
                ..Diagnostics::default()
            },
            ..ControllerOutput::default()
        }
    }
}

/// `none`: nominal path, constant feed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NoForceControl {
    pub common: Common,
}

impl ForceController for NoForceControl {
    fn update(&mut self, input: &ControllerInput, _dt: f64) -> ControllerOutput {
        self.common.base_output(input, input.path.feed_nominal)
    }
    fn reset(&mut self) {}
}

/// Fixed-gain position-based impedance (Hogan) on the normal channel, constant feed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImpedanceControl {
    pub common: Common,
    pub mck: [f64; 3],
    target: (Common, [f64; 3]),
    adm: Admittance,
}

impl ImpedanceControl {
    pub fn new(p: &ControlParams) -> Self {
        let common = Common::from(p);
        let i = &p.impedance;
        let mck = [i.m_d_kg, i.c_d_ns_per_m, i.k_d_n_per_m];
        Self {
            common,
            mck,
            target: (common, mck),
            adm: Admittance::default(),
        }
    }
    pub(crate) fn set_target(&mut self, p: &ControlParams) {
        self.common.slew_tau = p.slew.time_constant_s;
        let t = Self::new(p);
        self.target = (t.common, t.mck);
    }
}

impl ForceController for ImpedanceControl {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        let a = self.common.alpha(dt);
        let (tc, tm) = self.target;
        self.common.slew(&tc, a);
        for (g, t) in self.mck.iter_mut().zip(tm) {
            mv(g, t, a);
        }
        let (_, f_n) = self.common.forces(input);
        let e = input.path.f_n_ref - f_n;
        let [m, c, k] = self.mck;
        let v_lim = self.common.rate_bounds(input.in_contact, self.adm.x, dt);
        let sat = self.adm.step_limited(
            e,
            [m, c, k],
            dt,
            (self.common.x_min, self.common.x_max),
            v_lim,
        );
        let mut out = self.common.base_output(input, input.path.feed_nominal);
        out.x_c = self.adm.x;
        out.x_c_rate = self.adm.v;
        out.x_c_acc = self.adm.a;
        out.diag.m_d = m;
        out.diag.c_d = c;
        out.diag.k_d = k;
        out.diag.x_c_saturated = sat;
        out
    }
    fn reset(&mut self) {
        self.adm = Admittance::default();
        self.common.x_touch = f64::NEG_INFINITY;
        self.common.was_in_contact = false;
    }
}

/// The motion stage of the PI-admittance laws (`pi-admittance`, `pi-admittance-gs`, `railmill`):
/// the proposed offset rate limited to its bounds and integrated to x_c inside the offset
/// limits, the trial integral kept only where that does not push further into a limit
/// (conditional integration), and the offset's rate and acceleration as applied.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct AdmittanceMotion {
    /// The law's integral state (its meaning is the law's).
    pub integral: f64,
    /// x_c, m; its rate, m/s; its acceleration, m/s².
    pub x: f64,
    pub v: f64,
    pub a: f64,
}

impl AdmittanceMotion {
    /// One step from the error `e`, the law's trial integral and trial rate, and the rate
    /// bounds: x_c and its derivatives in a fresh output of `common`.
    pub(crate) fn step(
        &mut self,
        common: &Common,
        input: &ControllerInput,
        e: f64,
        (trial, v_trial): (f64, f64),
        (v_lo, v_hi): (f64, f64),
        dt: f64,
    ) -> ControllerOutput {
        let v = v_trial.max(v_lo).min(v_hi);
        let x_trial = self.x + v * dt;
        let x = x_trial.clamp(common.x_min, common.x_max);
        let saturated = v != v_trial || x != x_trial;
        if !saturated || (e * v_trial < 0.0) {
            self.integral = trial;
        }
        let v_applied = (x - self.x) / dt;
        self.a = (v_applied - self.v) / dt;
        self.v = v_applied;
        self.x = x;
        let mut out = common.base_output(input, input.path.feed_nominal);
        out.x_c = x;
        out.x_c_rate = self.v;
        out.x_c_acc = self.a;
        out.diag.x_c_saturated = x != x_trial;
        out
    }
}
railmill_core::slewed! {
    /// The PI-admittance gains (from the `pi_admittance` section) and the stiffness they were
    /// placed for; they slew on a parameter change.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct PiGains from(q: PiAdmittanceParams, p: &ControlParams) {
        slew pub kp: f64 [kp_m_per_s_n],
        slew pub ki: f64 [ki_m_per_s2_n],
        slew pub v_max: f64 [v_max_mm_s],
        /// k_n, N/m (`tuning.k_contact_nominal_n_per_mm`).
        slew pub k_nominal: f64 = p.tuning.k_contact_nominal_n_per_mm * 1000.0,
    }
}

/// PI force control through an admittance (as industrial force-control packages do): the force
/// error commands a normal velocity ẋ_c = k_p E + k_i∫E dt, limited to ±v_max, integrated
/// to x_c. Conditional integration (the integral holds while the velocity or x_c saturates).
/// Out of contact the common guarded-approach bounds of [`Common::rate_bounds`] apply as well
/// (`pi_admittance.v_max_mm_s` stays its own limit, in and out of contact).
///
/// `pi-admittance-gs` (`scheduled`): the same law with both gains scheduled on the contact
/// stiffness estimate of FDAFC ([`StiffnessEstimator`], the `normal` section's estimator
/// settings): k_p, k_i × k_n/k̂ with k_n = `tuning.k_contact_nominal_n_per_mm` (the stiffness the
/// gains were placed for), so the contact loop s² + k̂k_p s + k̂k_i keeps its poles at ω_b with
/// damping ζ_b whatever the contact. The integral is then kept as the velocity ∫k_i(k̂)E dt, so
/// a change of the schedule does not step the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PiAdmittanceControl {
    pub common: Common,
    pub gains: PiGains,
    target: (Common, PiGains),
    motion: AdmittanceMotion,
    /// Gain scheduling on the stiffness estimate (`pi-admittance-gs`).
    pub scheduled: bool,
    /// The estimator's settings (FDAFC's `normal` section).
    pub est_cfg: NormalCfg,
    pub est: StiffnessEstimator,
}

impl PiAdmittanceControl {
    pub fn new(p: &ControlParams, scheduled: bool) -> Self {
        let common = Common::from(p);
        let gains = PiGains::from_params(&p.pi_admittance, p);
        let est_cfg = NormalCfg::from_params(&p.normal, false);
        Self {
            common,
            gains,
            target: (common, gains),
            motion: AdmittanceMotion::default(),
            scheduled,
            est_cfg,
            est: StiffnessEstimator::new(est_cfg.k_contact_prior),
        }
    }
    pub(crate) fn set_target(&mut self, p: &ControlParams) {
        self.common.slew_tau = p.slew.time_constant_s;
        let t = Self::new(p, self.scheduled);
        self.target = (t.common, t.gains);
        // The estimator's settings take effect at once (they are not gains of the loop).
        self.est_cfg = t.est_cfg;
    }
    /// The schedule factor k_n/k̂ (1 when not scheduled).
    fn schedule(&mut self, f_n: f64, in_contact: bool, dt: f64) -> f64 {
        if !self.scheduled {
            return 1.0;
        }
        let k = if self.est_cfg.estimator {
            // The command carried the estimator's dither on top of the admittance's offset.
            let x_c = self.motion.x + self.est.dither;
            self.est.update(x_c, f_n, in_contact, dt, &self.est_cfg)
        } else {
            self.est_cfg.k_contact_prior
        };
        self.gains.k_nominal / k
    }
}

impl ForceController for PiAdmittanceControl {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        let al = self.common.alpha(dt);
        let (tc, tg) = self.target;
        self.common.slew(&tc, al);
        self.gains.slew_toward(&tg, al);
        let PiGains {
            kp,
            ki,
            v_max: vmax,
            ..
        } = self.gains;
        let (_, f_n) = self.common.forces(input);
        let sched = self.schedule(f_n, input.in_contact, dt);
        let (g_lo, g_hi) = self.common.rate_bounds(input.in_contact, self.motion.x, dt);
        let bounds = (g_lo.max(-vmax), g_hi.min(vmax));
        let e = input.path.f_n_ref - f_n;
        let integral = self.motion.integral;
        // Unscheduled: the integral is ∫E (v = k_p E + k_i∫E); scheduled: ∫k_i(k̂)E (a velocity).
        let (trial, v_trial) = if self.scheduled {
            let trial = integral + sched * ki * e * dt;
            (trial, sched * kp * e + trial)
        } else {
            let trial = integral + e * dt;
            (trial, kp * e + ki * trial)
        };
        let mut out = self
            .motion
            .step(&self.common, input, e, (trial, v_trial), bounds, dt);
        if self.scheduled {
            out.x_c += self.est.dither;
            out.x_c_rate += self.est.dither_v;
            out.diag.jacobian = if input.in_contact {
                self.gains.k_nominal / sched
            } else {
                0.0
            };
        }
        out
    }
    fn reset(&mut self) {
        self.motion = AdmittanceMotion::default();
        self.est = StiffnessEstimator::new(self.est_cfg.k_contact_prior);
        self.common.x_touch = f64::NEG_INFINITY;
        self.common.was_in_contact = false;
    }
}

/// FDAFC: the normal loop (always) and, when `compound`, the tangential loop and the coupling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fdafc {
    pub compound: bool,
    pub common: Common,
    pub feed: FeedLoop,
    pub normal: NormalLoop,
    pub law: ReferenceLaw,
    pub gamma: f64,
    target: (Common, FeedLoopCfg, NormalCfg, f64),
    /// Time left of a parameter change in progress, s (slewing stops once settled).
    slewing: f64,
}

impl Fdafc {
    pub fn new(p: &ControlParams, compound: bool) -> Self {
        let common = Common::from(p);
        let fcfg = FeedLoopCfg::from_params(&p.tangential);
        let mut ncfg = NormalCfg::from_params(&p.normal, true);
        ncfg.v_direct = p.safety.approach_speed_mm_s / 1000.0;
        ncfg.meas_lag =
            std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI * p.conditioning.lowpass_hz);
        let rbf = Rbf::new(p.rbf.centre_radius, p.rbf.learning_rate);
        Self {
            compound,
            common,
            feed: FeedLoop::new(fcfg),
            normal: NormalLoop::new(ncfg, rbf),
            law: p.coupling.law,
            gamma: p.coupling.gamma,
            target: (common, fcfg, ncfg, p.coupling.gamma),
            slewing: 0.0,
        }
    }
    pub(crate) fn set_target(&mut self, p: &ControlParams) {
        self.common.slew_tau = p.slew.time_constant_s;
        let t = Self::new(p, self.compound);
        self.target = (t.common, t.feed.cfg, t.normal.cfg, t.gamma);
        self.law = t.law;
        self.normal.rbf.eta = t.normal.rbf.eta;
        // Slew for 20 time constants (residual e^-20), then snap to the target.
        self.slewing = 20.0 * self.common.slew_tau + 1e-12;
    }
    fn slew(&mut self, dt: f64) {
        let Some(a) = self.common.slew_step(&mut self.slewing, dt) else {
            return;
        };
        let (tc, tf, tn, tg) = self.target;
        self.common.slew(&tc, a);
        self.feed.cfg.slew_toward(&tf, a);
        self.normal.cfg.slew_toward(&tn, a);
        mv(&mut self.gamma, tg, a);
    }
}

impl ForceController for Fdafc {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        self.slew(dt);
        let (f_t, f_n) = self.common.forces(input);
        let v_d = input.path.feed_nominal;
        let (fl, f_dd) = if self.compound {
            let fl = self
                .feed
                .update(f_t, input.path.f_t_ref, input.in_contact, dt);
            let c = &self.feed.cfg;
            (
                fl,
                normal_reference(
                    input.path.f_n_ref,
                    fl.u,
                    self.law,
                    c.kappa,
                    self.gamma,
                    c.bound,
                ),
            )
        } else {
            (Default::default(), input.path.f_n_ref)
        };
        let feed = v_d * (1.0 + fl.u);
        let x_now = self.normal.adm.x + self.normal.ff.x;
        let v_lim = self.common.rate_bounds(input.in_contact, x_now, dt);
        let n = self.normal.update_guarded(
            f_dd,
            f_n,
            input.in_contact,
            dt,
            (self.common.x_min, self.common.x_max),
            v_lim,
        );
        let mut out = self.common.base_output(input, feed);
        out.x_c = n.x;
        out.x_c_rate = n.v;
        out.x_c_acc = n.a;
        out.f_n_ref = f_dd;
        out.diag.m_d = self.normal.m;
        out.diag.c_d = self.normal.c;
        out.diag.k_d = self.normal.k;
        out.diag.lyapunov = n.lyapunov;
        out.diag.jacobian = n.jacobian;
        out.diag.jacobian_rbf = n.jacobian_rbf;
        out.diag.x_ff = n.x_ff;
        out.diag.feed_correction = fl.u;
        out.diag.feed_saturated = fl.saturated;
        out.diag.feed_rate_limited = fl.rate_limited;
        out.diag.x_c_saturated = n.x_clamped;
        out.diag.mck_constrained = n.constrained;
        out
    }
    fn reset(&mut self) {
        self.feed.reset();
        self.normal.reset();
        self.common.x_touch = f64::NEG_INFINITY;
        self.common.was_in_contact = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conditioning::deadband;
    use crate::params::{ConditioningParams, FeedUpdate};
    use crate::tangential::tests::feed_cfg;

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
        for kind in crate::force_controller::ControllerKind::ALL {
            let c = crate::force_controller::Controller::new(kind, &p);
            assert_eq!(common_deadband(&c), d, "{kind}");
        }
        p.conditioning.deadband_compensation = false;
        for kind in crate::force_controller::ControllerKind::ALL {
            let c = crate::force_controller::Controller::new(kind, &p);
            assert_eq!(common_deadband(&c), 0.0, "{kind}");
        }
    }

    fn common_deadband(c: &crate::force_controller::Controller) -> f64 {
        use crate::force_controller::Controller as C;
        match c {
            C::None(x) => x.common.deadband,
            C::Impedance(x) => x.common.deadband,
            C::PiAdmittance(x) => x.common.deadband,
            C::Fdafc(x) => x.common.deadband,
            C::FdafcPaper(x) => x.common.deadband,
            C::Railmill(x) => x.common.deadband,
        }
    }
}
