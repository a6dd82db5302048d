//! `railmill`: railmill's own force controller, beyond the paper.
//!
//! **Why.** On the experiment twin the controlled force error of the best baseline
//! (`pi-admittance-gs`) lies at 2–16 Hz, around its loop crossover (docs/railmill-controller.md,
//! "What limits the baseline"): the slow part of the burr field is rejected, and what is left is
//! the loop's response to the field's slope changes, which its gains cannot answer faster because
//! of the loop latency (interface queue and set-point filter, the sensor's transport, filter and
//! 100 Hz sample age, the conditioning low-pass: about 25 ms in all). Raising the gains of a PI
//! loop behind that latency makes it ring.
//!
//! **Law.** The normal channel is the PI-admittance law of `pi-admittance-gs`
//! ([`crate::laws::PiAdmittanceControl`]): ẋ_c = s(k̂)(k_p E + ∫k_i E dt), limited to
//! ±v_max and to the common guarded-approach bounds, integrated to x_c, with conditional
//! integration and both gains scheduled by s(k̂) = k_n/k̂ on FDAFC's contact-stiffness estimator
//! (the same estimator, with the same settings and switches). The feed is the nominal one.
//!
//! **Smith predictor** (`railmill.predictor`). The error E is formed on a predicted force,
//!
//!   F̂_n = F_n + β·k̂·(x_c − M(x_c)),
//!
//! where F_n is the conditioned force every controller receives, x_c the loop's own last
//! command, and M the latency model: a pure delay of `model_delay_s`, a first-order lag of
//! `model_lag_s`, held between sensor samples like the measurement
//! (`railmill.sample_hold`, on `ControllerInput::new_sample`), then the conditioning's own
//! second-order Butterworth at `conditioning.lowpass_hz` (the same filter as
//! [`crate::conditioning::Butterworth6`]).
//! k̂ is the stiffness estimate times `model_stiffness_factor`. Where the model holds
//! (F_n ≈ k̂·M(x_c) + disturbance), F̂_n ≈ k̂·x_c + disturbance: the loop acts on its own
//! motion without the latency, and on the disturbance as the sensor shows it. β blends the
//! prediction in after each contact onset with time constant `predictor_blend_s` and is 0 out of
//! contact (the model's free-space motion produced no force).
//!
//! **Stability.** With the prediction exact, the loop that the PI gains see is the latency-free
//! contact k̂·x_c, i.e. s² + k k_p s + k k_i with the scheduled gains: stable for any positive
//! gains. The latency stays in the disturbance path only. A model error (delay, lag or stiffness)
//! leaves a residual k·M − k̂·M̂ inside the loop; its size bounds the gains. The tuner's margin run
//! (contact stiffness ×1.5 must finish its pass) is the same check every controller passes, and
//! `railmill robustness` measures the rest (docs/railmill-controller.md).
//!
//! Nothing here allocates; the delay line is a fixed array of [`MAX_DELAY_CYCLES`] + 1 samples.

use railmill_core::cycle::ControllerOutput;

use crate::fdafc::{NormalCfg, StiffnessEstimator};
use crate::force_controller::{ControllerInput, ForceController};
use crate::laws::{AdmittanceMotion, Common};
use crate::params::{ControlParams, RailmillParams};

/// Longest model delay in control cycles (`railmill.model_delay_s` ≤ this · `loop.dt_s`).
pub(crate) const MAX_DELAY_CYCLES: usize = 255;
const LINE: usize = MAX_DELAY_CYCLES + 1;

/// A scalar second-order Butterworth low-pass, the same design as the conditioning's
/// [`crate::conditioning::Butterworth6`] (bilinear transform with pre-warping, direct form II
/// transposed), started at steady state on its first sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lowpass2 {
    cutoff_hz: f64,
    dt: f64,
    b: [f64; 3],
    a: [f64; 2],
    z1: f64,
    z2: f64,
    primed: bool,
}

impl Lowpass2 {
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            dt: 0.0,
            b: [1.0, 0.0, 0.0],
            a: [0.0, 0.0],
            z1: 0.0,
            z2: 0.0,
            primed: false,
        }
    }
    fn design(&mut self, dt: f64) {
        if dt == self.dt {
            return;
        }
        self.dt = dt;
        (self.b, self.a) = crate::conditioning::butterworth2(self.cutoff_hz, dt);
    }
    pub fn step(&mut self, x: f64, dt: f64) -> f64 {
        self.design(dt);
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        if !self.primed {
            self.z2 = x * b2 - x * a2;
            self.z1 = x * b1 - x * a1 + self.z2;
            self.primed = true;
        }
        let y = x * b0 + self.z1;
        self.z1 = x * b1 - y * a1 + self.z2;
        self.z2 = x * b2 - y * a2;
        y
    }
}

/// The latency model M: delay line → first-order lag → (optionally) held between sensor
/// samples → the conditioning's low-pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LatencyModel {
    line: [f64; LINE],
    head: usize,
    lag: f64,
    held: f64,
    lowpass: Lowpass2,
    primed: bool,
}

impl LatencyModel {
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            line: [0.0; LINE],
            head: 0,
            lag: 0.0,
            held: 0.0,
            lowpass: Lowpass2::new(cutoff_hz),
            primed: false,
        }
    }
    /// Push this cycle's `x` and return M(x): `x` of `delay` cycles ago (≤ [`MAX_DELAY_CYCLES`])
    /// through the lag `lag_s`, held unless `sample` (a sensor sample arrived this cycle; pass
    /// `true` every cycle for no hold), then the low-pass. The first call starts every state
    /// at `x`.
    pub fn step(&mut self, x: f64, delay: usize, lag_s: f64, sample: bool, dt: f64) -> f64 {
        if !self.primed {
            self.line = [x; LINE];
            self.lag = x;
            self.held = x;
            self.primed = true;
        }
        self.line[self.head] = x;
        let delayed = self.line[(self.head + LINE - delay.min(MAX_DELAY_CYCLES)) % LINE];
        self.head = (self.head + 1) % LINE;
        let a = if lag_s > 0.0 { dt / (lag_s + dt) } else { 1.0 };
        self.lag += a * (delayed - self.lag);
        if sample {
            self.held = self.lag;
        }
        self.lowpass.step(self.held, dt)
    }
}

railmill_core::slewed! {
    /// The numeric settings that slew on a parameter change (from the `railmill` section).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Gains from(r: RailmillParams, p: &ControlParams) {
        slew kp: f64 [kp_m_per_s_n],
        slew ki: f64 [ki_m_per_s2_n],
        slew v_max: f64 [v_max_mm_s],
        /// k_n, N/m (another section's key).
        slew k_nominal: f64 = p.tuning.k_contact_nominal_n_per_mm * 1000.0,
        slew delay_s: f64 [model_delay_s],
        slew lag_s: f64 [model_lag_s],
        slew stiffness_factor: f64 [model_stiffness_factor],
        slew blend_s: f64 [predictor_blend_s],
    }
}

/// Diagnostics of the predictor (the last cycle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct PredictorState {
    /// The correction β·k̂·(x_c − M(x_c)) added to the measured force, N.
    pub correction_n: f64,
    /// β, the blend after contact onset (0 out of contact).
    pub blend: f64,
}

/// `railmill` (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RailmillControl {
    pub common: Common,
    g: Gains,
    target: (Common, Gains),
    /// The Smith predictor (`railmill.predictor`).
    pub predictor: bool,
    /// The model holds between sensor samples (`railmill.sample_hold`).
    pub sample_hold: bool,
    /// The estimator's settings (FDAFC's `normal` section).
    pub est_cfg: NormalCfg,
    pub est: StiffnessEstimator,
    model: LatencyModel,
    pub last: PredictorState,
    motion: AdmittanceMotion,
}

impl RailmillControl {
    pub fn new(p: &ControlParams) -> Self {
        let common = Common::from(p);
        let g = Gains::from_params(&p.railmill, p);
        let est_cfg = NormalCfg::from_params(&p.normal, false);
        Self {
            common,
            g,
            target: (common, g),
            predictor: p.railmill.predictor,
            sample_hold: p.railmill.sample_hold,
            est_cfg,
            est: StiffnessEstimator::new(est_cfg.k_contact_prior),
            model: LatencyModel::new(p.conditioning.lowpass_hz),
            last: PredictorState::default(),
            motion: AdmittanceMotion::default(),
        }
    }
    pub(crate) fn set_target(&mut self, p: &ControlParams) {
        self.common.slew_tau = p.slew.time_constant_s;
        let t = Self::new(p);
        self.target = (t.common, t.g);
        // Switches and the estimator's settings take effect at once (they are not gains).
        self.predictor = t.predictor;
        self.sample_hold = t.sample_hold;
        self.est_cfg = t.est_cfg;
    }
    /// The contact stiffness in use, N/m: the estimate, or the prior without the estimator.
    /// `x` = the offset last commanded (the admittance's and the estimator's dither).
    fn stiffness(&mut self, x: f64, f_n: f64, in_contact: bool, dt: f64) -> f64 {
        if self.est_cfg.estimator {
            self.est.update(x, f_n, in_contact, dt, &self.est_cfg)
        } else {
            self.est_cfg.k_contact_prior
        }
    }
    /// The predicted force F̂_n and this cycle's predictor state.
    /// `x` = the offset last commanded (the admittance's and the estimator's dither).
    fn predict(&mut self, x: f64, f_n: f64, k: f64, input: &ControllerInput, dt: f64) -> f64 {
        let in_contact = input.in_contact;
        let g = &self.g;
        let delay = ((g.delay_s / dt).round().max(0.0) as usize).min(MAX_DELAY_CYCLES);
        let sample = input.new_sample || !self.sample_hold;
        let m = self.model.step(x, delay, g.lag_s, sample, dt);
        let blend = if in_contact && self.predictor {
            let b = if g.blend_s > 0.0 {
                dt / (g.blend_s + dt)
            } else {
                1.0
            };
            self.last.blend + b * (1.0 - self.last.blend)
        } else {
            0.0
        };
        let correction = blend * g.stiffness_factor * k * (x - m);
        self.last = PredictorState {
            correction_n: correction,
            blend,
        };
        f_n + correction
    }
}

impl ForceController for RailmillControl {
    fn update(&mut self, input: &ControllerInput, dt: f64) -> ControllerOutput {
        let al = self.common.alpha(dt);
        let (tc, tg) = self.target;
        self.common.slew(&tc, al);
        self.g.slew_toward(&tg, al);
        let (_, f_n) = self.common.forces(input);
        // The offset last commanded: the admittance's and the estimator's dither on it.
        let x_sent = self.motion.x + self.est.dither;
        let k = self.stiffness(x_sent, f_n, input.in_contact, dt);
        let sched = self.g.k_nominal / k;
        let f_hat = self.predict(x_sent, f_n, k, input, dt);
        let (kp, ki, vmax) = (self.g.kp, self.g.ki, self.g.v_max);
        let (g_lo, g_hi) = self.common.rate_bounds(input.in_contact, self.motion.x, dt);
        let bounds = (g_lo.max(-vmax), g_hi.min(vmax));
        let e = input.path.f_n_ref - f_hat;
        // The integral is the velocity ∫k_i(k̂)E dt, so a change of the schedule does not step
        // the command.
        let trial = self.motion.integral + sched * ki * e * dt;
        let v_trial = sched * kp * e + trial;
        let mut out = self
            .motion
            .step(&self.common, input, e, (trial, v_trial), bounds, dt);
        out.x_c += self.est.dither;
        out.x_c_rate += self.est.dither_v;
        out.diag.jacobian = if input.in_contact { k } else { 0.0 };
        out
    }
    fn reset(&mut self) {
        self.motion = AdmittanceMotion::default();
        self.est = StiffnessEstimator::new(self.est_cfg.k_contact_prior);
        self.model = LatencyModel::new(self.model.lowpass.cutoff_hz);
        self.last = PredictorState::default();
        self.common.x_touch = f64::NEG_INFINITY;
        self.common.was_in_contact = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conditioning::Butterworth6;
    use nalgebra::Vector6;

    /// With the predictor off, railmill is `pi-admittance-gs`'s law: given the same gains, the
    /// same commands cycle by cycle (so `pi-admittance-gs`, tuned by the same procedure, is the
    /// predictor's fair ablation).
    #[test]
    fn predictor_off_is_the_pi_admittance_gs_law() {
        let mut p = ControlParams::default();
        p.railmill.predictor = false;
        p.railmill.kp_m_per_s_n = p.pi_admittance.kp_m_per_s_n;
        p.railmill.ki_m_per_s2_n = p.pi_admittance.ki_m_per_s2_n;
        p.railmill.v_max_mm_s = p.pi_admittance.v_max_mm_s;
        let mut a = RailmillControl::new(&p);
        let mut b = crate::laws::PiAdmittanceControl::new(&p, true);
        let k = 4.0e4;
        let (mut xa, mut moved) = (0.0_f64, 0.0_f64);
        for i in 0..3000 {
            // a surface at 1 mm with a slow burr-like wave; contact with hysteresis-free onset
            let d = 1e-3 + 2e-4 * (i as f64 * 0.004).sin();
            let f = (k * (xa - d)).max(0.0);
            let input = ControllerInput {
                wrench: railmill_core::cycle::ContactWrench::from_magnitudes(0.5 * f, f),
                in_contact: f > 5.0,
                new_sample: i % 10 == 0,
                path: crate::force_controller::PathState {
                    f_n_ref: 50.0,
                    f_t_ref: 25.0,
                    feed_nominal: 0.005,
                    ..Default::default()
                },
                ..Default::default()
            };
            let (oa, ob) = (a.update(&input, 1e-3), b.update(&input, 1e-3));
            assert_eq!(oa.x_c, ob.x_c, "cycle {i}");
            assert_eq!(oa.x_c_rate, ob.x_c_rate, "cycle {i}");
            moved = moved.max(oa.x_c);
            xa = oa.x_c;
        }
        assert!(moved > 1e-3, "the loop reached the surface ({moved} m)");
    }

    /// The scalar low-pass is the conditioning's filter: the same output sample by sample.
    #[test]
    fn lowpass_matches_the_conditioning_filter() {
        let dt = 1e-3;
        let mut a = Lowpass2::new(40.0);
        let mut b = Butterworth6::new(40.0, dt);
        for i in 0..500 {
            let x = if i < 3 {
                1.0
            } else {
                (i as f64 * 0.07).sin() * 5.0 + 2.0
            };
            let ya = a.step(x, dt);
            let yb = b.step(&Vector6::repeat(x), dt)[0];
            assert!((ya - yb).abs() < 1e-12, "sample {i}: {ya} vs {yb}");
        }
    }

    /// The model delays by exactly `delay` cycles (lag and low-pass off).
    #[test]
    fn latency_model_delays_by_the_cycles_given() {
        let mut m = LatencyModel::new(0.0);
        let out: Vec<f64> = (0..20)
            .map(|i| m.step(i as f64, 7, 0.0, true, 1e-3))
            .collect();
        for (i, y) in out.iter().enumerate() {
            let want = (i as f64 - 7.0).max(0.0);
            assert_eq!(*y, want, "cycle {i}");
        }
    }

    /// Against a plant that is exactly the model (F = k·M(x_c) + d), the predicted force is
    /// k·x_c + d: the latency is gone from the loop, and with it the ringing. The same gains
    /// without the predictor overshoot more.
    #[test]
    fn exact_model_removes_the_latency_from_the_loop() {
        let mut p = ControlParams::default();
        p.normal.stiffness_estimator = false;
        p.conditioning.deadband_compensation = false;
        // gains three times the pole placement: too much for the latency, fine without it
        p.railmill.kp_m_per_s_n *= 3.0;
        p.railmill.ki_m_per_s2_n *= 3.0;
        let k = p.normal.k_contact_prior_n_per_mm * 1000.0;
        let run = |predictor: bool| {
            let mut p = p.clone();
            p.railmill.predictor = predictor;
            p.railmill.predictor_blend_s = 0.0;
            let mut c = RailmillControl::new(&p);
            let mut plant = LatencyModel::new(p.conditioning.lowpass_hz);
            let delay = (p.railmill.model_delay_s / 1e-3).round() as usize;
            let (mut x, mut peak, mut hat_err) = (0.0_f64, 0.0_f64, 0.0_f64);
            for i in 0..3000 {
                // contact from the start: the surface at x = 0
                // the sensor samples every tenth cycle, as the model assumes
                let sample = i % 10 == 0;
                let f = k * plant.step(x, delay, p.railmill.model_lag_s, sample, 1e-3);
                let input = ControllerInput {
                    wrench: railmill_core::cycle::ContactWrench::from_magnitudes(0.0, f),
                    in_contact: true,
                    new_sample: sample,
                    path: crate::force_controller::PathState {
                        f_n_ref: 50.0,
                        feed_nominal: 0.005,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                let x_before = c.motion.x;
                let out = c.update(&input, 1e-3);
                if predictor && i > 0 {
                    // F̂ = k·x_c(previous) exactly
                    let f_hat = f + c.last.correction_n;
                    hat_err = hat_err.max((f_hat - k * x_before).abs());
                }
                x = out.x_c;
                peak = peak.max(f);
            }
            (peak, hat_err)
        };
        let (peak_on, hat_err) = run(true);
        let (peak_off, _) = run(false);
        assert!(hat_err < 1e-6, "F̂ − k·x_c = {hat_err}");
        assert!(
            peak_on < 55.0 && peak_off > peak_on + 5.0,
            "peak force with predictor {peak_on:.2} N, without {peak_off:.2} N"
        );
    }
}
