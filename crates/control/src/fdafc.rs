//! FDAFC normal force–displacement loop (Eqs. 18–29): the admittance of Eq. 18 with M_d, C_d,
//! K_d adapted by normalised gradient descent (Eq. 27) on E(k) = ½e_f² (Eq. 26), the plant
//! Jacobian ∂F_n/∂x_c (Eq. 25's quantity) estimated online, the parameters projected on their
//! bounds and on the contact loop's damping band ζ ∈ [ζ_min, ζ_max] (ζ_max < 1/2: the paper's
//! condition M_d²K_dC_d⁻¹ > M_dC_d on the contact stiffness) and bandwidth band, the expected
//! normal force fed forward through the stiffness estimate (Fig. 2), the RBF identifier of
//! Eqs. 19–22/28 run alongside, and the Lyapunov function of Eq. 29 computed as a diagnostic.
//!
//! (Over 600 lines as one loop: the stages of `NormalLoop::update_guarded` and the estimator
//! share its settings and state; its tests are in `src/tests/`.)

use nalgebra::Vector3;

use crate::admittance::Admittance;
use crate::params::{DampingCondition, NormalParams};
use crate::rbf::Rbf;

railmill_core::slewed! {
    /// The numeric settings of the normal loop: on a parameter change each `slew` field moves
    /// toward its new value with the slew time constant, each `snap` field takes it at once.
    /// A `[key]` field is the `normal` key in SI (rad/s for a frequency), scaled by its declared
    /// unit; an `= expr` field is gated by a switch (`anchor_rate`, `t_d`, `g_max`, `sigma`,
    /// `dead_zone`), derived (`g_max`) or set at run time (`v_direct`, `meas_lag` by the
    /// controller, `adapt` by the controller kind).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct NormalCfg from(n: NormalParams, adapt: bool) {
        slew pub m0: f64 [m_d_kg],
        slew pub c0: f64 [c_d_ns_per_m],
        slew pub k0: f64 [k_d_n_per_m],
        slew pub m_lo: f64 [m_min_kg],
        slew pub m_hi: f64 [m_max_kg],
        slew pub c_lo: f64 [c_min_ns_per_m],
        slew pub c_hi: f64 [c_max_ns_per_m],
        slew pub k_lo: f64 [k_min_n_per_m],
        slew pub k_hi: f64 [k_max_n_per_m],
        snap pub condition: DampingCondition [damping_condition],
        slew pub zeta_max: f64 [zeta_max],
        slew pub k_contact_min: f64 [k_contact_min_n_per_mm],
        slew pub k_contact_max: f64 [k_contact_max_n_per_mm],
        slew pub k_contact_prior: f64 [k_contact_prior_n_per_mm],
        slew pub est_horizon: f64 [estimator_horizon_s],
        slew pub est_filter: f64 [estimator_filter_s],
        slew pub est_lag: f64 [estimator_lag_s],
        slew pub est_excitation: f64 [estimator_excitation_mm_s],
        /// Dither force amplitude, N (0 = the rate fit), frequency, rad/s, lock-in horizon, s.
        slew pub est_dither: f64 [estimator_dither_n],
        slew pub est_dither_w: f64 [estimator_dither_hz],
        slew pub est_dither_t: f64 [estimator_dither_horizon_s],
        slew pub zeta_min: f64 [zeta_min],
        slew pub w_lo: f64 [bandwidth_min_hz],
        slew pub w_hi: f64 [bandwidth_max_hz],
        snap pub feedforward: bool [feedforward],
        slew pub w_ff: f64 [feedforward_hz],
        snap pub anchor: bool [anchor_at_contact],
        snap pub est_fall_limit: bool [estimator_fall_limit],
        snap pub est_rest: bool [estimator_rest_decrease],
        snap pub reschedule: bool [reschedule_on_estimate],
        /// Continuous re-anchoring rate, 1/s (0 = off).
        slew pub anchor_rate: f64 = if n.anchor_continuous { n.anchor_rate_per_s } else { 0.0 },
        snap pub ff_direct: bool [feedforward_direct],
        /// Speed up to which a feed-forward change is passed without the prefilter, m/s (set by
        /// the controller from `safety.approach_speed_mm_s`; 0 = everything prefiltered).
        slew pub v_direct: f64 = 0.0,
        snap pub lag_comp: bool [lag_compensation],
        /// Group delay of the conditioning low-pass, s (set by the controller from
        /// `conditioning.lowpass_hz`; 0 = none).
        slew pub meas_lag: f64 = 0.0,
        /// `normal.stiffness_estimator`: k̂ from the least-squares estimator (else the prior).
        snap pub estimator: bool [stiffness_estimator],
        /// `normal.gain_schedule`: the projection bands placed on k̂ (else on the prior).
        snap pub schedule: bool [gain_schedule],
        /// `normal.gradient_normalisation`: the gradient step divided by 1 + ξᵀξ.
        snap pub normalise: bool [gradient_normalisation],
        /// Force-rate gain T_d, s (0 when `normal.force_rate` is off).
        slew pub t_d: f64 = if n.force_rate { n.force_rate_gain_s } else { 0.0 },
        slew pub eta_m: f64 [eta_m_per_s],
        slew pub eta_c: f64 [eta_c_per_s],
        slew pub eta_k: f64 [eta_k_per_s],
        slew pub x_s: f64 [x_scale_mm],
        slew pub v_s: f64 [v_scale_mm_s],
        slew pub a_s: f64 [a_scale_mm_s2],
        slew pub f_s: f64 [force_scale_n],
        /// Saturation of the normalised force error in the gradient law (f64::MAX when
        /// `normal.gradient_error_limit` is off).
        slew pub g_max: f64 = if n.gradient_error_limit {
            n.gradient_error_limit_n / n.force_scale_n
        } else {
            f64::MAX
        },
        /// σ of the leakage toward the tuned point, 1/s (0 when `normal.leakage` is off).
        slew pub sigma: f64 = if n.leakage { n.leakage_per_s } else { 0.0 },
        /// Dead-zone on |e_f| (N) below which the gradient law is off (0 when
        /// `normal.adaptation_dead_zone` is off).
        slew pub dead_zone: f64 = if n.adaptation_dead_zone { n.adaptation_dead_zone_n } else { 0.0 },
        snap pub adapt: bool = adapt,
    }
}

impl NormalCfg {
    /// The stiffness the damping condition is kept on for a given K_d and contact stiffness
    /// estimate k̂: K_d (literal reading) or K_d + k̂ (the contact loop's stiffness).
    pub fn k_condition(&self, k: f64, k_env: f64) -> f64 {
        match self.condition {
            DampingCondition::Desired => k,
            DampingCondition::Contact => k + k_env,
        }
    }
}

/// Online estimate of the contact stiffness ∂F_n/∂x_c: recursive least squares with
/// exponential forgetting on the rate model Ḟ_n = k·ẋ_c. Both signals go through the same
/// first-order filter and are differentiated (a band-pass, which removes the unknown surface
/// position and any force offset); the commanded offset is first lagged like the measured force
/// (motion loop + force filter + sensor hold), so the ratio of the two rates is the stiffness.
/// The rate form keeps a sudden change of the environment (a stiffness jump at constant x_c:
/// an impulse in Ḟ while ẋ ≈ 0) from biasing the estimate, which a position-increment form
/// would do. The estimate is held while the motion is not exciting (RMS filtered ẋ below
/// `est_excitation`), projected on [k_contact_min, k_contact_max], and only updated in contact;
/// the filters restart at each contact onset (the free-space motion carries no stiffness
/// information).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StiffnessEstimator {
    x_m: f64,
    x_f: f64,
    f_f: f64,
    pxx: f64,
    pxf: f64,
    active: bool,
    /// At rest (see `rest_decrease`) since the last moving cycle, and the estimate and the
    /// reference point (filtered force, filtered lagged offset: the same 8 ms filter on both,
    /// so the pair is lag-matched and low in noise) when the rest began.
    rest: bool,
    k0: f64,
    f0: f64,
    x0: f64,
    /// This cycle's estimate came from the at-rest rule (not from the least-squares fit).
    pub at_rest: bool,
    pub k: f64,
    /// Lock-in (with a dither, `est_dither` > 0): the dither's phase, rad; the demodulated
    /// offset and force rates through two cascaded low-passes, [re₁, im₁, re₂, im₂]; the time
    /// since the lock-in restarted at contact onset, s.
    phase: f64,
    lock_x: [f64; 4],
    lock_f: [f64; 4],
    t_lock: f64,
    /// The dither this cycle's command carries (the controller adds it to x_c), m, and its
    /// rate, m/s; 0 out of contact and without a dither.
    pub dither: f64,
    pub dither_v: f64,
}

impl StiffnessEstimator {
    pub fn new(prior: f64) -> Self {
        Self {
            x_m: 0.0,
            x_f: 0.0,
            f_f: 0.0,
            pxx: 0.0,
            pxf: 0.0,
            active: false,
            rest: false,
            k0: prior,
            f0: 0.0,
            x0: 0.0,
            at_rest: false,
            k: prior,
            phase: 0.0,
            lock_x: [0.0; 4],
            lock_f: [0.0; 4],
            t_lock: 0.0,
            dither: 0.0,
            dither_v: 0.0,
        }
    }
    /// One cycle: x_c = the offset commanded in the previous cycle, f_n = measured force.
    pub fn update(&mut self, x_c: f64, f_n: f64, in_contact: bool, dt: f64, c: &NormalCfg) -> f64 {
        if c.est_dither > 0.0 {
            return self.lock_in(x_c, f_n, in_contact, dt, c);
        }
        self.x_m += (x_c - self.x_m) * (dt / (c.est_lag + dt));
        self.at_rest = false;
        if !in_contact {
            self.active = false;
            return self.k;
        }
        if !self.active {
            self.active = true;
            self.rest = false;
            self.x_f = self.x_m;
            self.f_f = f_n;
        }
        let a = dt / (c.est_filter + dt);
        let dx = (self.x_m - self.x_f) * a / dt;
        let df = (f_n - self.f_f) * a / dt;
        self.x_f += dx * dt;
        self.f_f += df * dt;
        // λ = 1 − dt/T (first order in dt/T; T ≥ 10 dt is validated).
        let lam = 1.0 - dt / c.est_horizon;
        // Data selection: a passive contact has Ḟ·ẋ ≥ 0; a sample with Ḟ·ẋ < 0 comes from a change
        // of the environment (or noise at rest) and says nothing about ∂F_n/∂x_c.
        if dx * df >= 0.0 {
            self.pxx = lam * self.pxx + dx * dx;
            self.pxf = lam * self.pxf + dx * df;
        }
        // Excitation: Σλⁱẋ² ≥ (samples in the horizon)·v_ex².
        let p_min = c.est_excitation * c.est_excitation * (c.est_horizon / dt);
        let k_prev = self.k;
        if self.pxx > p_min {
            let k = (self.pxf / self.pxx).clamp(c.k_contact_min, c.k_contact_max);
            // The fall limit (`estimator_fall_limit`) lets the estimate rise at once but fall only
            // with the forgetting horizon (a low estimate makes the scheduled loop faster than
            // designed). Off by default: a high estimate is not the safe side either — it schedules M_d
            // and C_d for a stiffer contact, and the loop then answers an overforce (an entry
            // too deep: an overcut) sluggishly, ∫E = C_d·ΔF/k_e; the force-rate term keeps the
            // damping of an under-estimated loop (it scales with the real stiffness).
            self.k = if c.est_fall_limit {
                k.max(self.k * (1.0 - dt / c.est_horizon))
            } else {
                k
            };
        }
        // At rest: this cycle's (lagged, band-passed) offset rate is below the excitation
        // threshold, so this sample carries no stiffness information for the rate form.
        if c.est_rest && dx.abs() < c.est_excitation {
            self.rest_decrease(f_n, c);
            if c.est_fall_limit {
                self.k = self.k.max(k_prev * (1.0 - dt / c.est_horizon));
                self.pxf = self.k * self.pxx;
            }
            self.at_rest = true;
        } else {
            self.rest = false;
        }
        self.k
    }
}

/// One step of two cascaded first-order low-passes (gain `b` each) of the complex sample
/// (re, im): `s` = [re₁, im₁, re₂, im₂].
fn low_pass2(s: &mut [f64; 4], re: f64, im: f64, b: f64) {
    s[0] += (re - s[0]) * b;
    s[1] += (im - s[1]) * b;
    s[2] += (s[0] - s[2]) * b;
    s[3] += (s[1] - s[3]) * b;
}

impl StiffnessEstimator {
    /// The estimate with a dither (an instrumental-variable fit). In contact the controller adds
    /// d = (F_d/k̂)·sin φ to its commanded offset (φ advancing at ω_d); the offset x_c and the
    /// force F_n (both through the rate filter, which removes the surface position and any
    /// offset) are demodulated by e^(−iφ) and averaged over the horizon T (two cascaded
    /// first-order low-passes of T/2: a rate that is constant over a stretch, a tracked slope,
    /// leaks in as 1/(ωT)², not 1/(ωT)). With F_n = k·(H x_c − x_s) (H the motion and sensor
    /// chain), the force's component at ω_d over the offset's is k·H(ω_d) plus the surface's
    /// component at ω_d over the offset's, and the dither, uncorrelated with the surface, makes
    /// the offset's component grow with T while the surface's averages out: the closed loop's
    /// tracking of the surface (ẋ_c ≈ ẋ_s, which biases the rate fit low) does not enter. The
    /// loop's own answer to the dither's force is part of x_c and of F_n alike, so it cancels
    /// in the ratio. The magnitude ratio is used (a delay in the chain changes the phase, not
    /// the magnitude); |H(ω_d)| is read as 1, so ω_d lies well below the chain's corner. The
    /// estimate is taken once the lock-in has run for one horizon and the offset carries at
    /// least a quarter of the dither's rate amplitude (the loop cancels less than that), and is
    /// held otherwise; projected on [k_contact_min, k_contact_max]. No at-rest rule: the dither
    /// keeps the offset moving.
    fn lock_in(&mut self, x_c: f64, f_n: f64, in_contact: bool, dt: f64, c: &NormalCfg) -> f64 {
        self.at_rest = false;
        if !in_contact {
            self.active = false;
            self.dither = 0.0;
            self.dither_v = 0.0;
            return self.k;
        }
        if !self.active {
            self.active = true;
            self.x_f = x_c;
            self.f_f = f_n;
            self.lock_x = [0.0; 4];
            self.lock_f = [0.0; 4];
            self.t_lock = 0.0;
            self.phase = 0.0;
        }
        let a = dt / (c.est_filter + dt);
        let dx = (x_c - self.x_f) * a / dt;
        let df = (f_n - self.f_f) * a / dt;
        self.x_f += dx * dt;
        self.f_f += df * dt;
        let (s, co) = self.phase.sin_cos();
        let b = dt / (0.5 * c.est_dither_t + dt);
        low_pass2(&mut self.lock_x, dx * co, -dx * s, b);
        low_pass2(&mut self.lock_f, df * co, -df * s, b);
        self.t_lock += dt;
        let mx = self.lock_x[2].hypot(self.lock_x[3]);
        let mf = self.lock_f[2].hypot(self.lock_f[3]);
        // The dither's rate amplitude is (F_d/k̂)·ω_d; its demodulated component half that.
        let expected = 0.5 * c.est_dither / self.k * c.est_dither_w;
        if self.t_lock >= c.est_dither_t && mx >= 0.25 * expected {
            self.k = (mf / mx).clamp(c.k_contact_min, c.k_contact_max);
        }
        self.phase = (self.phase + c.est_dither_w * dt) % std::f64::consts::TAU;
        let amp = c.est_dither / self.k;
        let (s, co) = self.phase.sin_cos();
        self.dither = amp * s;
        self.dither_v = amp * c.est_dither_w * co;
        self.k
    }

    /// At rest (the offset not moving: this cycle's filtered, lagged ẋ below the excitation
    /// threshold) the rate form learns nothing, and it rejects the one signal a softer contact
    /// gives there (Ḟ < 0 at ẋ ≈ 0). On the model the estimator is built on (a linear contact
    /// F_n = k·(x − x_s) on a fixed surface) a force below the one the estimate held at the
    /// start of the rest predicts from the lagged offset, F_pred = F₀ + k̂₀·(x_m − x₀) (the
    /// reference point (x₀, F₀) the filtered pair (x_f, f_f) at the start, compared with the
    /// unfiltered pair (x_m, F_n) now: both pairs lag-matched, the reference low in noise, the
    /// comparison without the filter's delay), means
    /// k = k̂₀·F_n/F_pred: the secant through the surface the held estimate implies. On a fixed
    /// contact it lies between k̂₀ and the true stiffness while x_m ≥ x₀ (it tends to the truth
    /// as the penetration grows); moving back out by δ it can pick up an extra error
    /// ≈ (δ/p₀)·|k_e/k̂₀ − 1| (p₀ = F₀/k̂₀), so it is used there only while δ ≤ 1 % of p₀ (the
    /// noise-level drift of a loop at rest). Taken only downward: a rise at rest is seen by the
    /// rate form, and if the fall came from the surface receding instead, the estimate is low
    /// by the same factor — the under-estimate side, which the force-rate term keeps damped
    /// (ζ ≥ 0.75 for k̂ ≥ k_e/4; the factor is bounded at 1/4 for that reason). The
    /// least-squares statistics are re-seeded with the result (Σẋḟ = k̂·Σẋ²), so the excited
    /// samples afterwards refine k̂ instead of averaging it with the stiffer past. Recomputed
    /// every cycle from the values at the start of the rest (noise cannot ratchet it down).
    fn rest_decrease(&mut self, f_n: f64, c: &NormalCfg) {
        if !self.rest {
            self.rest = true;
            self.k0 = self.k;
            self.f0 = self.f_f;
            self.x0 = self.x_f;
        }
        let dx = self.x_m - self.x0;
        let f_pred = self.f0 + self.k0 * dx;
        // Moving back out by δ the secant can pick up an error ≈ (δ/p₀)·|k_e/k̂₀ − 1| from a
        // wrong k̂₀ (p₀ = F₀/k̂₀ the penetration it implies): allowed while δ ≤ 1 % of p₀
        // (noise-level drift at rest), not beyond.
        let out_ok = -dx <= 0.01 * self.f0.max(0.0) / self.k0;
        self.k = if out_ok && f_pred > 0.0 && f_n < f_pred {
            (self.k0 * f_n.max(0.0) / f_pred)
                .max(0.25 * self.k0)
                .max(c.k_contact_min)
        } else {
            self.k0
        };
        self.pxf = self.k * self.pxx;
    }
}

/// Eq. 29 with e the contact error coordinate (see the mapping document):
/// V = ½M/C(Ke + Cė)² + ½(M²K/C − MC)ė² + ½KCe² (+ ½‖W̃‖², reported separately).
/// Positive definite for every M, C, K > 0 (its quadratic form has determinant
/// M³K³/C² > 0); with constant parameters and M ë + C ė + K e = 0, dV/dt = −K²e² (Eq. 31).
pub(crate) fn lyapunov(m: f64, c: f64, k: f64, e: f64, e_dot: f64) -> f64 {
    0.5 * m / c * (k * e + c * e_dot).powi(2)
        + 0.5 * (m * m * k / c - m * c) * e_dot * e_dot
        + 0.5 * k * c * e * e
}

/// Output of one normal-loop update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct NormalOut {
    pub x: f64,
    pub v: f64,
    pub a: f64,
    pub x_clamped: bool,
    pub constrained: bool,
    pub jacobian: f64,
    pub jacobian_rbf: f64,
    pub x_ff: f64,
    pub lyapunov: f64,
    pub id_error: f64,
}

/// What the identification stage of [`NormalLoop::update_guarded`] found.
struct Identified {
    /// The regressor ξ (Eq. 24) of the state that produced the force now measured.
    xi: Vector3<f64>,
    id_error: f64,
    jacobian_rbf: f64,
    /// The contact stiffness estimate (the prior with the estimator off), N/m.
    k_env: f64,
    /// ∂F_n/∂x_c: `k_env` in contact, 0 in free space, N/m.
    jacobian: f64,
}

/// Critically damped second-order prefilter of the feed-forward offset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Prefilter {
    pub target: f64,
    pub x: f64,
    pub v: f64,
    pub a: f64,
}

impl Prefilter {
    /// Exact zero-order-hold step would need exp(); the semi-implicit Euler rule is stable
    /// for ω·dt < 2 (validated: feedforward_hz ≤ 0.1/dt gives ω·dt ≤ 0.63).
    fn step(&mut self, w: f64, dt: f64) {
        let a = w * w * (self.target - self.x) - 2.0 * w * self.v;
        self.v += dt * a;
        self.x += dt * self.v;
        self.a = a;
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NormalLoop {
    pub cfg: NormalCfg,
    pub adm: Admittance,
    pub rbf: Rbf,
    pub est: StiffnessEstimator,
    pub ff: Prefilter,
    f_dd_prev: f64,
    x_prev: f64,
    f_lp: f64,
    fr_lp: f64,
    /// Offset rate of the direct (unfiltered) feed-forward part this cycle, m/s.
    v_ff_direct: f64,
    was_in_contact: bool,
    /// The stiffness estimate M_d and C_d were last placed on (re-placement).
    k_env_prev: f64,
    pub m: f64,
    pub c: f64,
    pub k: f64,
}

impl NormalLoop {
    pub fn new(cfg: NormalCfg, rbf: Rbf) -> Self {
        Self {
            cfg,
            adm: Admittance::default(),
            rbf,
            est: StiffnessEstimator::new(cfg.k_contact_prior),
            ff: Prefilter::default(),
            f_dd_prev: f64::NAN,
            x_prev: 0.0,
            f_lp: 0.0,
            fr_lp: 0.0,
            v_ff_direct: 0.0,
            was_in_contact: false,
            k_env_prev: cfg.k_contact_prior,
            m: cfg.m0,
            c: cfg.c0,
            k: cfg.k0,
        }
    }
    pub fn reset(&mut self) {
        self.adm = Admittance::default();
        self.rbf.reset();
        self.est = StiffnessEstimator::new(self.cfg.k_contact_prior);
        self.ff = Prefilter::default();
        self.f_dd_prev = f64::NAN;
        self.x_prev = 0.0;
        self.f_lp = 0.0;
        self.fr_lp = 0.0;
        self.v_ff_direct = 0.0;
        self.was_in_contact = false;
        self.k_env_prev = self.cfg.k_contact_prior;
        self.m = self.cfg.m0;
        self.c = self.cfg.c0;
        self.k = self.cfg.k0;
    }

    /// Normalised impedance state [e_K, e_C, e_M] (Eq. 24).
    pub fn regressor(&self) -> Vector3<f64> {
        Vector3::new(
            self.adm.x / self.cfg.x_s,
            self.adm.v / self.cfg.v_s,
            self.adm.a / self.cfg.a_s,
        )
    }

    /// Projection after the gradient step: M, C, K into their bounds; M on the bandwidth band
    /// (K + k̂)/ω_hi² ≤ M ≤ (K + k̂)/ω_lo²; C on the damping band
    /// 2ζ_min√(M·K_cond) ≤ C ≤ 2ζ_max√(M·K_cond) (the upper side is the paper's condition
    /// M²K C⁻¹ > M C with margin, read on K_cond; it wins over every other bound).
    /// Returns true when a constraint was active.
    pub fn project(&mut self, k_env: f64) -> bool {
        let c = &self.cfg;
        let (m0, c0, k0) = (self.m, self.c, self.k);
        self.k = self.k.clamp(c.k_lo, c.k_hi);
        let k_loop = self.k + k_env;
        let m_lo = (k_loop / (c.w_hi * c.w_hi)).clamp(c.m_lo, c.m_hi);
        let m_hi = (k_loop / (c.w_lo * c.w_lo)).clamp(m_lo, c.m_hi);
        self.m = self.m.clamp(m_lo, m_hi);
        let root = (self.m * c.k_condition(self.k, k_env)).sqrt();
        let c_hi = c.c_hi.min(2.0 * c.zeta_max * root);
        let c_lo = c.c_lo.max(2.0 * c.zeta_min * root).min(c_hi);
        self.c = self.c.clamp(c_lo, c_hi);
        (m0, c0, k0) != (self.m, self.c, self.k)
    }

    /// One cycle: f_dd = expected normal force F_dd, f_n = measured F_n (no rate limit).
    #[cfg(test)]
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        f_dd: f64,
        f_n: f64,
        in_contact: bool,
        dt: f64,
        x_min: f64,
        x_max: f64,
    ) -> NormalOut {
        let free = (f64::NEG_INFINITY, f64::INFINITY);
        self.update_guarded(f_dd, f_n, in_contact, dt, (x_min, x_max), free)
    }

    /// One cycle with the offset rate ẋ_c = ẋ_adm + ẋ_ff bounded to `v_lim = (lo, hi)` (m/s;
    /// the guarded approach out of contact, unbounded in contact). The admittance state is the limited
    /// motion (anti-windup), so nothing jumps when the limit lifts at contact.
    ///
    /// The stages: [`Self::re_anchor`] at and in contact, [`Self::identify`] the contact
    /// (RBF identifier, stiffness estimate, re-placement), [`Self::adapt`] M, C, K (Eq. 27,
    /// σ-modification) and project them, [`Self::feed_forward`] the expected normal force,
    /// [`Self::admittance_error`] (lag compensation, force-rate feedback), the admittance step,
    /// and the Lyapunov diagnostic.
    pub fn update_guarded(
        &mut self,
        f_dd: f64,
        f_n: f64,
        in_contact: bool,
        dt: f64,
        x_lim: (f64, f64),
        v_lim: (f64, f64),
    ) -> NormalOut {
        let (x_min, x_max) = x_lim;
        let e_f = f_dd - f_n;
        self.re_anchor(in_contact, dt);
        let id = self.identify(f_n, in_contact, dt);
        self.adapt(e_f, &id, in_contact, dt);
        let constrained = self.project(if self.cfg.schedule {
            id.k_env
        } else {
            self.cfg.k_contact_prior
        });
        self.feed_forward(f_dd, id.k_env, in_contact, dt, x_lim);
        let (e_m, e_adm) = self.admittance_error(e_f, f_n, id.k_env, in_contact, dt);
        let x_clamped = self.adm.step_limited(
            e_adm,
            [self.m, self.c, self.k],
            dt,
            (x_min - self.ff.x, x_max - self.ff.x),
            (
                v_lim.0 - self.ff.v - self.v_ff_direct,
                v_lim.1 - self.ff.v - self.v_ff_direct,
            ),
        );
        // The estimator's dither (0 without one or out of contact) rides on the command.
        let x = self.adm.x + self.ff.x + self.est.dither;
        self.x_prev = x;
        // Lyapunov diagnostic on the contact error coordinate e = x_c − x_eq = (K x_c − E)/K_eff.
        let k_eff = self.k + id.jacobian;
        let e = (self.k * self.adm.x - e_m) / k_eff;
        let v = lyapunov(self.m, self.c, k_eff, e, self.adm.v) + 0.5 * id.id_error * id.id_error;
        NormalOut {
            x,
            v: self.adm.v + self.ff.v + self.v_ff_direct + self.est.dither_v,
            a: self.adm.a + self.ff.a,
            x_clamped,
            constrained,
            jacobian: id.jacobian,
            jacobian_rbf: id.jacobian_rbf,
            x_ff: self.ff.x,
            lyapunov: v,
            id_error: id.id_error,
        }
    }

    /// Bumpless re-anchoring at contact onset: the offset the admittance reached in the
    /// approach becomes part of the feed-forward offset (target and state shift together, so
    /// the prefilter sees no step and x_c, ẋ_c are unchanged); K_d then acts about the surface
    /// just found, not about the nominal path. Continuous re-anchoring: in contact a fraction
    /// β·dt of x_adm moves to the feed-forward offset every cycle (x_c, ẋ_c unchanged): below
    /// β the K_d spring acts about a point that follows the surface, so a long contact
    /// accumulates no steady error K_d·x_adm.
    fn re_anchor(&mut self, in_contact: bool, dt: f64) {
        let cfg = &self.cfg;
        if cfg.anchor && in_contact && !self.was_in_contact {
            self.ff.x += self.adm.x;
            self.ff.target += self.adm.x;
            self.adm.x = 0.0;
        }
        if in_contact && cfg.anchor_rate > 0.0 {
            let d = cfg.anchor_rate * dt * self.adm.x;
            self.ff.x += d;
            self.ff.target += d;
            self.adm.x -= d;
        }
        self.was_in_contact = in_contact;
    }

    /// Identification stage: the RBF identifier learns the force the state that produced it
    /// gives; ∂F_n/∂x_c is the stiffness estimate in contact, 0 in free space (the prior when
    /// the estimator is switched off). Re-placement on the at-rest estimate: M_d ∝ K_d + k̂
    /// keeps ω = √((K_d + k̂)/M_d), C_d ∝ K_d + k̂ then keeps ζ = C_d/(2√(M_d(K_d + k̂))) and
    /// the time constant against a force step C_d/(K_d + k̂) (∫E = C_d·ΔF/k_e): the
    /// gradient's position inside the bands is kept, the loop is re-placed for the contact now
    /// estimated. Only while k̂ comes from the at-rest rule (a softer contact found at rest,
    /// where the projection alone would leave M_d and C_d on the slow edge of the new band);
    /// the least-squares estimate's own moves (its transient after a jump among them) are left
    /// to the projection: that transient is not information about the contact, and re-placing
    /// on it moves the loop onto the fast edge of its band while it bounces off the surface
    /// (docs/fdafc.md).
    fn identify(&mut self, f_n: f64, in_contact: bool, dt: f64) -> Identified {
        let cfg = self.cfg;
        let xi = self.regressor();
        self.rbf.forward(&xi);
        let id_error = self.rbf.learn(f_n / cfg.f_s);
        let jacobian_rbf = self.rbf.jacobian_at_last(&xi) * cfg.f_s / cfg.x_s;
        let k_env = if cfg.estimator {
            self.est.update(self.x_prev, f_n, in_contact, dt, &cfg)
        } else {
            cfg.k_contact_prior
        };
        let jacobian = if in_contact { k_env } else { 0.0 };
        if cfg.reschedule && self.est.at_rest && k_env != self.k_env_prev {
            let r = (self.k + k_env) / (self.k + self.k_env_prev);
            self.m *= r;
            self.c *= r;
        }
        self.k_env_prev = k_env;
        Identified {
            xi,
            id_error,
            jacobian_rbf,
            k_env,
            jacobian,
        }
    }

    /// Adaptation stage, in contact. Eq. 27: Δθ = −η ∂E/∂θ, ∂E/∂θ = −e_f·(∂F_n/∂x_c)·(∂x_c/∂θ)
    /// and ∂x_c/∂θ = −(dt/D)[e_K, e_C, e_M] (admittance.rs); the positive factor dt/D and the
    /// scales are absorbed in η (fraction of the bound range per second). Normalised
    /// gradient: the step is divided by 1 + ξᵀξ, so a large regressor (a held sensor sample's
    /// jump in ë) cannot make a large step; the normalised force error is saturated at
    /// ±g_max (a transient cannot outrun the time-scale separation). Dead-zone (optional): no
    /// gradient step while |e_f| is within the noise band.
    ///
    /// σ-modification (leakage): θ̇ = −η∂E/∂θ − σ(θ − θ*), θ* the tuned point. The MIT-rule
    /// gradient on the instantaneous error raises K_d whenever the force is above its
    /// reference with x_c > 0 (an impact, a falling reference) and nothing but the opposite
    /// error brings it back; every unit of K_d above the floor then costs a steady error
    /// K_d·x_adm. The leakage returns the parameters to the design with time constant 1/σ
    /// once the transient that moved them is over. Only K_d leaks: M_d and C_d are held by
    /// their projection bands (docs/fdafc.md, "The Eq. 27 gradient step").
    fn adapt(&mut self, e_f: f64, id: &Identified, in_contact: bool, dt: f64) {
        let cfg = self.cfg;
        if !(cfg.adapt && in_contact) {
            return;
        }
        let xi = id.xi;
        let j_n = id.jacobian * cfg.x_s / cfg.f_s;
        if e_f.abs() > cfg.dead_zone {
            let den = if cfg.normalise {
                1.0 + xi.norm_squared()
            } else {
                1.0
            };
            let g = (e_f / cfg.f_s).clamp(-cfg.g_max, cfg.g_max) * j_n / den;
            self.k -= cfg.eta_k * dt * (cfg.k_hi - cfg.k_lo) * g * xi.x;
            self.c -= cfg.eta_c * dt * (cfg.c_hi - cfg.c_lo) * g * xi.y;
            self.m -= cfg.eta_m * dt * (cfg.m_hi - cfg.m_lo) * g * xi.z;
        }
        if cfg.sigma > 0.0 {
            self.k -= cfg.sigma * dt * (self.k - cfg.k0);
        }
    }

    /// Feed-forward of the expected normal force (Fig. 2): in contact a change of F_dd moves
    /// the offset by ΔF_dd/k̂ at once (through the prefilter), so the impedance only has to
    /// correct what the estimate misses. The part a smooth change needs (up to the approach
    /// speed) is applied directly (state and target shift together: no prefilter lag); the
    /// rest is shaped.
    fn feed_forward(
        &mut self,
        f_dd: f64,
        k_env: f64,
        in_contact: bool,
        dt: f64,
        x_lim: (f64, f64),
    ) {
        let cfg = &self.cfg;
        let (x_min, x_max) = x_lim;
        self.v_ff_direct = 0.0;
        if cfg.feedforward && in_contact && self.f_dd_prev.is_finite() {
            let dx = (f_dd - self.f_dd_prev) / k_env;
            let step = if cfg.ff_direct {
                dx.clamp(-cfg.v_direct * dt, cfg.v_direct * dt)
            } else {
                0.0
            };
            let x0 = self.ff.x;
            self.ff.x = (self.ff.x + step).clamp(x_min, x_max);
            self.v_ff_direct = (self.ff.x - x0) / dt;
            self.ff.target = (self.ff.target + dx).clamp(x_min, x_max);
        }
        self.f_dd_prev = f_dd;
        self.ff.step(cfg.w_ff, dt);
    }

    /// The error the admittance is driven by, and the measurement-side error. Force-rate
    /// feedback (on the measurement, not on the reference): the admittance is driven by
    /// E − T_d·Ḟ_n, which adds k_e·T_d to the contact loop's damping
    /// (M s² + (C + k_e T_d) s + K + k_e): damping that scales with the real contact stiffness,
    /// so a stiffness jump the estimate has not caught yet does not leave the loop
    /// underdamped. Ḟ_n by a dirty derivative with the estimator's filter. Only the direct,
    /// smooth part of the rate the feed-forward commands is taken out of Ḟ_n: the prefiltered
    /// step part needs the damping (docs/fdafc.md, "The feed-forward of the expected normal
    /// force"). The reference as the measurement sees it is delayed by the low-pass group
    /// delay (first order, on the smooth directly fed-forward part of the change); the force
    /// rate the direct feed-forward commands passes the same first-order filter as Ḟ_n
    /// (matched lag), so the rate term damps the deviation from it, not the commanded smooth
    /// change itself.
    fn admittance_error(
        &mut self,
        e_f: f64,
        f_n: f64,
        k_env: f64,
        in_contact: bool,
        dt: f64,
    ) -> (f64, f64) {
        let cfg = &self.cfg;
        let a_f = dt / (cfg.est_filter + dt);
        let f_dot = (f_n - self.f_lp) * a_f / dt;
        self.f_lp += f_dot * dt;
        let e_m = if cfg.lag_comp && in_contact {
            e_f - cfg.meas_lag * k_env * self.v_ff_direct
        } else {
            e_f
        };
        let f_dot_ref = if cfg.ff_direct && in_contact {
            k_env * self.v_ff_direct
        } else {
            0.0
        };
        self.fr_lp += (f_dot_ref - self.fr_lp) * a_f;
        (e_m, e_m - cfg.t_d * (f_dot - self.fr_lp))
    }
}
