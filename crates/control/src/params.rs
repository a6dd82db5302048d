//! Every controller parameter: one TOML file with serde types, `deny_unknown_fields`, and range
//! checks whose errors name the key, the value and the allowed range.
//!
//! Units: SI inside; keys carry a unit suffix where people think in other units
//! (`feed_nominal_mm_s`, `spindle_rpm`, `k_contact_nominal_n_per_mm`). Every section has a
//! default (the `paper` preset, produced by the tuning procedure of [`crate::tuning`]), so a user
//! file may contain only the sections and keys it changes.
//!
//! (Long because it is the whole controller file's schema: every section declared once, in the
//! file's order; its tests are in `src/tests/params.rs`.)

use railmill_core::SpecError;
use railmill_core::spec::{Checker, Loaded, ParamDoc, Presets};
use serde::{Deserialize, Serialize};

/// Error in a controller parameter file.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("{origin}: {source}")]
    Parse {
        origin: String,
        source: toml::de::Error,
    },
    /// A value outside its allowed range (railmill-core's one configuration error).
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("unknown controller preset `{0}` (known: {known})", known = PRESETS.names().join(", "))]
    UnknownPreset(String),
    #[error("unknown switch `{name}` for controller `{controller}` (its switches: {known})")]
    UnknownSwitch {
        name: String,
        controller: String,
        known: String,
    },
    #[error("reading `{path}`: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// Tangential loop update law (Eqs. 12–13): see `docs/paper-mapping.md` (control chapter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeedUpdate {
    /// v_c = z·e every cycle (Eq. 13 as printed): a proportional law, leaves a steady error.
    Proportional,
    /// v_c(k) = v_c(k−1) + z·e·dt: an integrating update law, no steady error. Default.
    Incremental,
}

/// How the normal-force reference follows the feed (Eqs. 14–17).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceLaw {
    /// F_dd = f_dn·(f_z/f̄_z)^κ exactly (Eq. 14 with Eq. 11's exponent κ). Default.
    Power,
    /// F_dd = f_dn·(f_z/f̄_z)·[1 + γ·(f_z − f̄_z)/f̄_z] (Eq. 17, ratio corrected).
    Scheduled,
}

/// Which stiffness the paper's condition M_d²K_dC_d⁻¹ > M_dC_d (⇔ ζ < 1/2) is kept on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DampingCondition {
    /// On the desired impedance itself: C_d < 2ζ_max√(M_d K_d) (the literal reading).
    Desired,
    /// On the contact error dynamics the Lyapunov function of Eq. 29 is written for:
    /// C_d < 2ζ_max√(M_d (K_d + k_contact_min)).
    Contact,
}

railmill_core::params! {
    pub struct LoopParams in "loop", ranges(p: ControlParams) {
        /// Control period, s (1 kHz in the paper).
        pub dt_s: f64 = 0.001, "s", Range::Closed(1e-5, 0.1);
        /// Force-sensor sample period, s (100 Hz in the paper's experiment).
        pub sensor_period_s: f64 = 0.01, "s", Range::Closed(p.loop_.dt_s, 1.0);
    }
}

railmill_core::params! {
    pub struct TangentialParams in "tangential", ranges(p: ControlParams) {
        /// Z′ of Eq. 10: number of cutter flutes.
        pub flutes: u32 = 4, "", Range::Closed(1.0, 64.0);
        /// n of Eq. 10: spindle speed, rev/min.
        pub spindle_rpm: f64 = 24000.0, "r/min", Range::Closed(1.0, 200_000.0);
        /// v_d: nominal (expected) feed speed, mm/s.
        pub feed_nominal_mm_s: f64 = 5.0, "mm/s", Range::Closed(0.01, 1000.0);
        /// κ: exponent of the feed per tooth in the force law (Eq. 11: 0.75).
        pub force_exponent: f64 = 0.75, "", Range::Open(0.0, 2.0);
        /// δ_f: bound of the feed-per-tooth correction, fraction of the nominal (0.3 = ±30 %).
        pub feed_bound: f64 = 0.3, "", Range::Open(0.0, 1.0);
        /// Update law of Eqs. 12–13.
        pub update: FeedUpdate = FeedUpdate::Incremental, "";
        /// Closed-loop time constant of the incremental law at the operating point, s.
        pub time_constant_s: f64 = 0.1, "s", Range::Positive;
        /// Dimensionless loop gain of the proportional law (used when `update = "proportional"`).
        pub gain_proportional: f64 = 1.0, "", Range::Closed(0.0, 100.0);
        /// Rate limit of the relative feed correction, 1/s.
        pub rate_limit_per_s: f64 = 2.0, "1/s", Range::Positive;
        /// Lower bound of the force used to normalise the error, N.
        pub force_floor_n: f64 = 5.0, "N", Range::Positive;
        /// Switch (beyond the paper): the relative feed correction changes no faster than
        /// `rate_limit_per_s` (off: only the ±δ_f bound of Section 4.2).
        pub rate_limit: bool = true, "";
    }
}

railmill_core::params! {
    pub struct CouplingParams in "coupling", ranges(p: ControlParams) {
        pub law: ReferenceLaw = ReferenceLaw::Power, "";
        /// γ of Eqs. 16–17; |γ|·δ_f < 1 is required.
        pub gamma: f64 = -0.25, "";
    }
}

railmill_core::params! {
    pub struct NormalParams in "normal", ranges(p: ControlParams), default(default_tuning().normal) {
        /// Initial desired inertia M_d, kg.
        pub m_d_kg: f64, "kg", Range::Closed(p.normal.m_min_kg, p.normal.m_max_kg);
        /// Initial desired damping C_d, N·s/m.
        pub c_d_ns_per_m: f64, "N·s/m", Range::Closed(p.normal.c_min_ns_per_m, p.normal.c_max_ns_per_m);
        /// Initial desired stiffness K_d, N/m.
        pub k_d_n_per_m: f64, "N/m", Range::Closed(p.normal.k_min_n_per_m, p.normal.k_max_n_per_m);
        pub m_min_kg: f64, "kg", Range::Positive;
        pub m_max_kg: f64, "kg", Range::Positive;
        pub c_min_ns_per_m: f64, "N·s/m", Range::Positive;
        pub c_max_ns_per_m: f64, "N·s/m", Range::Positive;
        pub k_min_n_per_m: f64, "N/m", Range::Positive;
        pub k_max_n_per_m: f64, "N/m", Range::Positive;
        /// Which stiffness the condition M_d K_d > C_d² (ζ < 1/2) is kept on.
        pub damping_condition: DampingCondition, "";
        /// Damping-ratio ceiling used to keep that condition with margin, 0 < ζ_max < 0.5.
        pub zeta_max: f64, "", Range::Open(0.0, 0.5);
        /// Lowest contact stiffness the estimate ∂F_n/∂x_c may take, N/mm (projection bound).
        pub k_contact_min_n_per_mm: f64, "N/mm", Range::Positive;
        /// Highest contact stiffness the estimate may take, N/mm (projection bound).
        pub k_contact_max_n_per_mm: f64, "N/mm", Range::Positive;
        /// Prior of the estimate before the first contact (the tuning's nominal stiffness), N/mm.
        pub k_contact_prior_n_per_mm: f64, "N/mm", Range::Closed(p.normal.k_contact_min_n_per_mm, p.normal.k_contact_max_n_per_mm);
        /// Forgetting horizon of the stiffness estimator (recursive least squares), s.
        pub estimator_horizon_s: f64, "s", Range::Closed(10.0 * p.loop_.dt_s, 1e4);
        /// Time constant of the filter both estimator signals go through before they are
        /// differentiated, s.
        pub estimator_filter_s: f64, "s", Range::Positive;
        /// Lag applied to the commanded offset so it matches the measured force's lag
        /// (motion loop + force filter + half a sensor period), s.
        pub estimator_lag_s: f64, "s", Range::Positive;
        /// RMS filtered normal speed below which the estimate is held (no excitation), mm/s.
        pub estimator_excitation_mm_s: f64, "mm/s", Range::Positive;
        /// Force amplitude of the estimator's dither, N (0 = no dither: the rate fit). In contact
        /// a sinusoid of amplitude `estimator_dither_n`/k̂ at `estimator_dither_hz` is added to
        /// the commanded offset, and k̂ is the ratio of the force's to the offset's component at
        /// that frequency (a lock-in; the dither is the instrument: it is uncorrelated with the
        /// surface, so the estimate is not biased by an offset that follows the surface; it reads
        /// k·|H| of the motion chain at the dither frequency). Off in every shipped preset: the
        /// presets are tuned on the rate fit (docs/plant.md, "Numerics").
        pub estimator_dither_n: f64, "N", Range::NonNegative;
        /// Frequency of the dither, Hz: below the motion chain's corner (its magnitude there is
        /// read as 1) and the sensor's Nyquist frequency.
        pub estimator_dither_hz: f64, "Hz", Range::Closed(0.01, 0.25 / p.loop_.sensor_period_s);
        /// Averaging horizon of the lock-in (two cascaded first-order low-passes of half this
        /// each), s; at least two dither periods.
        pub estimator_dither_horizon_s: f64, "s", Range::Closed(2.0 / p.normal.estimator_dither_hz, 1e4);
        /// Damping-ratio floor of the contact loop (projection of C from below), 0 < ζ_min < ζ_max.
        pub zeta_min: f64, "", Range::Open(0.0, p.normal.zeta_max);
        /// Band kept on the contact loop's natural frequency √((K_d + k̂)/M_d)/2π, Hz
        /// (projection of M).
        pub bandwidth_min_hz: f64, "Hz", Range::Positive;
        pub bandwidth_max_hz: f64, "Hz", Range::Closed(p.normal.bandwidth_min_hz, 0.1 / p.loop_.dt_s);
        /// Feed-forward of F_dd changes through the stiffness estimate (Fig. 2's expected
        /// normal force path): Δx_ff = ΔF_dd/k̂.
        pub feedforward: bool, "";
        /// Bandwidth of the critically damped prefilter of that feed-forward, Hz.
        pub feedforward_hz: f64, "Hz", Range::Open(0.0, 0.1 / p.loop_.dt_s);
        /// Pass the part of each feed-forward change that moves the offset no faster than the
        /// guarded approach speed (`safety.approach_speed_mm_s`) directly, without the prefilter
        /// (a ramp of F_dd, the coupling's smooth F_dd updates); only the excess (a step) is shaped
        /// by the prefilter. The rate term then leaves the directly fed-forward force rate
        /// k̂·ẋ_direct out of Ḟ_n (it damps deviations from the commanded smooth change, not the
        /// change itself).
        pub feedforward_direct: bool, "";
        /// Compare the measured force with the reference delayed like the measurement: during a
        /// smooth change of F_dd (the direct feed-forward part) the admittance is driven by
        /// F_dd − τ_lp·Ḟ_direct − F_n, τ_lp = √2/ω_lp the group delay of the conditioning's
        /// Butterworth low-pass; otherwise the loop regulates the delayed measurement onto the
        /// reference and the true force misses it by τ_lp·Ḟ_dd on every ramp.
        pub lag_compensation: bool, "";
        /// Bumpless re-anchoring at each contact onset: the admittance offset reached in the
        /// approach is handed to the feed-forward offset (x_c unchanged), so the desired stiffness
        /// K_d acts about the surface where contact was declared instead of about the nominal path
        /// (whose distance from the real edge would otherwise leave a steady error K_d·x_adm).
        pub anchor_at_contact: bool, "";
        /// Asymmetric rule on the stiffness estimate: it may rise at once but fall only at the
        /// forgetting rate 1/`estimator_horizon_s`. Off (the default): the recursive least-squares
        /// estimate is used as it is, in both directions (docs/fdafc.md, "The stiffness estimate").
        pub estimator_fall_limit: bool, "";
        /// Identify a stiffness *decrease* at rest: while the offset is at rest (this
        /// cycle's lagged, filtered ẋ_c below `estimator_excitation_mm_s`, so the rate form learns
        /// nothing), a measured force below what the estimate held at the start of the rest
        /// predicts from the lagged offset, F_pred = F₀ + k̂₀·(x − x₀) (x ≥ x₀ − 1 % of the
        /// penetration F₀/k̂₀ implies), is read on the linear-contact model the estimator is built
        /// on as a softer contact, k̂ = k̂₀·F_n/F_pred (never above k̂₀, never below k̂₀/4); the
        /// least-squares statistics are re-seeded with it. A force *rise* at rest is left to the
        /// rate form.
        pub estimator_rest_decrease: bool, "";
        /// Re-place M_d and C_d on the at-rest estimate: while k̂ comes from the at-rest
        /// rule, M_d and C_d are scaled by (K_d + k̂)/(K_d + k̂_prev), so the contact loop keeps its
        /// bandwidth √((K_d + k̂)/M_d), its damping ratio and its time constant against a force step
        /// C_d/(K_d + k̂) when the contact softens (the projection alone would leave them on the
        /// slow edge of the new band). Changes of the least-squares estimate are left to the
        /// projection.
        pub reschedule_on_estimate: bool, "";
        /// Continuous re-anchoring: in contact the admittance offset x_adm is handed to
        /// the feed-forward offset at this rate, 1/s (x_c unchanged, bumpless), so the desired
        /// stiffness K_d acts about a point that follows the surface slowly and leaves no steady
        /// error K_d·x_adm within a long contact (the loop is type 1 against its own K_d spring
        /// below this rate). 0 = off (only the re-anchoring at contact onset); ≤ 0.1/dt.
        pub anchor_rate_per_s: f64, "1/s", Range::Closed(0.0, 0.1 / p.loop_.dt_s);
        /// Switch (beyond the paper): continuous re-anchoring at `anchor_rate_per_s` (off: only the
        /// re-anchoring at contact onset, if `anchor_at_contact`).
        pub anchor_continuous: bool, "";
        /// Switch (beyond the paper): the Jacobian ∂F_n/∂x_c that the gradient law, the projection
        /// bands and the feed-forward use is the online least-squares stiffness estimate (off: it
        /// stays at `k_contact_prior_n_per_mm`, and the at-rest rule and re-placement never act).
        pub stiffness_estimator: bool, "";
        /// Switch (beyond the paper): the projection places the contact loop on the stiffness
        /// estimate k̂ — M_d on the bandwidth band (K_d + k̂)/ω², C_d on the damping band
        /// ζ ∈ [ζ_min, ζ_max] of K_d + k̂ (off: the same bands, placed once on the prior
        /// `k_contact_prior_n_per_mm`).
        pub gain_schedule: bool, "";
        /// Switch (beyond the paper): force-rate feedback, the admittance driven by
        /// E − `force_rate_gain_s`·Ḟ_n.
        pub force_rate: bool, "";
        /// Force-rate feedback gain T_d, s (used when `force_rate`).
        pub force_rate_gain_s: f64, "s", Range::NonNegative;
        /// Gradient-descent rates of Eq. 27 (fraction of the bound range per second per unit of
        /// normalised signal).
        pub eta_m_per_s: f64, "1/s", Range::NonNegative;
        pub eta_c_per_s: f64, "1/s", Range::NonNegative;
        pub eta_k_per_s: f64, "1/s", Range::NonNegative;
        /// Normalisation of the RBF inputs and output.
        pub x_scale_mm: f64, "mm", Range::Positive;
        pub v_scale_mm_s: f64, "mm/s", Range::Positive;
        pub a_scale_mm_s2: f64, "mm/s²", Range::Positive;
        pub force_scale_n: f64, "N", Range::Positive;
        /// Switch (beyond the paper): the gradient step is divided by 1 + ξᵀξ (normalised gradient).
        pub gradient_normalisation: bool, "";
        /// Switch (beyond the paper): the force error enters the gradient law saturated at
        /// ±`gradient_error_limit_n`.
        pub gradient_error_limit: bool, "";
        /// The force error enters the gradient law saturated at ± this, N.
        pub gradient_error_limit_n: f64, "N", Range::Positive;
        /// Switch (beyond the paper): σ-modification of the Eq. 27 gradient law (leakage of K_d
        /// toward `k_d_n_per_m` at `leakage_per_s`).
        pub leakage: bool, "";
        /// σ of the leakage: every cycle in contact K_d also moves toward its tuned value
        /// `k_d_n_per_m` at this rate, 1/s; ≤ 0.1/dt.
        pub leakage_per_s: f64, "1/s", Range::Closed(0.0, 0.1 / p.loop_.dt_s);
        /// Switch (beyond the paper): dead-zone of the gradient law, no adaptation while
        /// |F_dd − F_n| ≤ `adaptation_dead_zone_n`.
        pub adaptation_dead_zone: bool, "";
        /// Width of that dead-zone, N.
        pub adaptation_dead_zone_n: f64, "N", Range::NonNegative;
    }
}

railmill_core::params! {
    pub struct RbfParams in "rbf", ranges(p: ControlParams) {
        /// Learning rate of the weight update (normalised LMS step), 0 < η < 2; paper: 0.5.
        pub learning_rate: f64 = 0.5, "", Range::Open(0.0, 2.0);
        /// Distance of the six centres from the origin of the normalised input cube.
        pub centre_radius: f64 = 0.5, "", Range::Open(0.0, 1.0);
    }
}

/// Which sign the gradient law of Eq. 27 takes (`fdafc_paper.gradient_sign`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GradientSign {
    /// As printed: ΔM_d = +η_m·e·(∂y/∂ψ̂)·e_M (and C_d, K_d alike), the chain rule taken with
    /// ∂ψ̂/∂θ = +[e_M, e_C, e_K] (the impedance's force at fixed motion).
    Printed,
    /// Steepest descent for the position-based loop the paper runs: the offset the admittance
    /// produces falls when a parameter rises, ∂x_c/∂θ = −(dt/D)·[e_M, e_C, e_K], so
    /// Δθ = −η·e·(∂y/∂x_c)·ξ_θ.
    Descent,
}

railmill_core::params! {
    /// FDAFC as the paper prints it (Sections 4.2–4.3, Eqs. 12–29): the `fdafc-paper` controller.
    /// Shared with the other controllers: `loop`, `tangential.flutes`, `spindle_rpm`,
    /// `feed_nominal_mm_s`, `force_exponent` (κ of the normalisation), `feed_bound` (δ_f),
    /// `force_floor_n`, `coupling.gamma` (γ of Eqs. 16–17), `conditioning`, `safety`, `slew`,
    /// `motion`. The paper gives δ_f = 0.3, six neurons, learning rate 0.5 at 1 ms; every other
    /// value here comes from the tuning procedure ([`crate::tuning`]).
    pub struct FdafcPaperParams in "fdafc_paper", ranges(p: ControlParams), default(default_tuning().fdafc_paper) {
        /// Loop gain of Eq. 13's proportional law at the operating point: the speed coefficient is
        /// z = gain·v_d/(κ·max(F_dt, `tangential.force_floor_n`)) (the feed-per-tooth
        /// normalisation of Section 4.1), dimensionless.
        pub feed_gain: f64, "", Range::Closed(0.0, 100.0);
        /// Initial M_d, C_d, K_d of Eq. 18 (SI) and their bounds.
        pub m_d_kg: f64, "kg", Range::Closed(p.fdafc_paper.m_min_kg, p.fdafc_paper.m_max_kg);
        pub c_d_ns_per_m: f64, "N·s/m", Range::Closed(p.fdafc_paper.c_min_ns_per_m, p.fdafc_paper.c_max_ns_per_m);
        pub k_d_n_per_m: f64, "N/m", Range::Closed(p.fdafc_paper.k_min_n_per_m, p.fdafc_paper.k_max_n_per_m);
        pub m_min_kg: f64, "kg", Range::Positive;
        pub m_max_kg: f64, "kg", Range::Positive;
        pub c_min_ns_per_m: f64, "N·s/m", Range::Positive;
        pub c_max_ns_per_m: f64, "N·s/m", Range::Positive;
        pub k_min_n_per_m: f64, "N/m", Range::Positive;
        pub k_max_n_per_m: f64, "N/m", Range::Positive;
        /// The condition M_d²K_dC_d⁻¹ > M_dC_d (⇔ C_d < 2·½·√(M_dK_d)) is kept with this damping
        /// ratio ceiling on the desired impedance, 0 < ζ_max < 0.5.
        pub zeta_max: f64, "", Range::Open(0.0, 0.5);
        /// Rates of Eq. 27 (fraction of each parameter's bound range per second per unit of
        /// normalised signal).
        pub eta_m_per_s: f64, "1/s", Range::NonNegative;
        pub eta_c_per_s: f64, "1/s", Range::NonNegative;
        pub eta_k_per_s: f64, "1/s", Range::NonNegative;
        /// Sign of Eq. 27 (see [`GradientSign`]).
        pub gradient_sign: GradientSign, "";
        /// Normalisation of the network's inputs [e_K, e_C, e_M] and output (Eq. 24).
        pub x_scale_mm: f64, "mm", Range::Positive;
        pub v_scale_mm_s: f64, "mm/s", Range::Positive;
        pub a_scale_mm_s2: f64, "mm/s²", Range::Positive;
        pub force_scale_n: f64, "N", Range::Positive;
        /// Learning rate of the weight update (Eq. 28 reading), 0 < η < 2; paper: 0.5.
        pub rbf_learning_rate: f64, "", Range::Open(0.0, 2.0);
        /// Distance of the six centres from the origin of the normalised input cube.
        pub rbf_centre_radius: f64, "", Range::Open(0.0, 1.0);
    }
}

railmill_core::params! {
    pub struct ImpedanceParams in "impedance", ranges(p: ControlParams), default(default_tuning().impedance) {
        pub m_d_kg: f64, "kg", Range::Positive;
        pub c_d_ns_per_m: f64, "N·s/m", Range::Positive;
        pub k_d_n_per_m: f64, "N/m", Range::Positive;
    }
}

railmill_core::params! {
    pub struct PiAdmittanceParams in "pi_admittance", ranges(p: ControlParams), default(default_tuning().pi_admittance) {
        /// Proportional gain force error → normal velocity, (m/s)/N.
        pub kp_m_per_s_n: f64, "(m/s)/N", Range::NonNegative;
        /// Integral gain, (m/s²)/N.
        pub ki_m_per_s2_n: f64, "(m/s²)/N", Range::NonNegative;
        /// Normal velocity limit (approach speed), mm/s.
        pub v_max_mm_s: f64, "mm/s", Range::Positive;
    }
}

railmill_core::params! {
    /// `[railmill]`: railmill's own controller ([`crate::railmill`]): the gain-scheduled
    /// PI-admittance law with a Smith predictor on the loop latency. The gains default to the
    /// PI-admittance pole placement; the latency model to the loop of a 1 kHz position interface
    /// with a 100 Hz force sensor (see the keys).
    pub struct RailmillParams in "railmill", ranges(p: ControlParams), default(railmill_default()) {
        /// Proportional gain force error → normal velocity at the nominal contact stiffness,
        /// (m/s)/N (scheduled by k_n/k̂).
        pub kp_m_per_s_n: f64, "(m/s)/N", Range::NonNegative;
        /// Integral gain at the nominal contact stiffness, (m/s²)/N (scheduled by k_n/k̂).
        pub ki_m_per_s2_n: f64, "(m/s²)/N", Range::NonNegative;
        /// Normal velocity limit, mm/s.
        pub v_max_mm_s: f64, "mm/s", Range::Positive;
        /// Smith predictor: the loop is closed on the measured force plus k̂ times the modelled
        /// difference between the undelayed and the delayed, lagged, conditioned response to x_c
        /// (beyond the paper; a switch).
        pub predictor: bool, "";
        /// Pure delay of the latency model, s: from x_c to the force sample it shows up in
        /// (interface queue, sensor transport and jitter). The default 5.5 ms = 4 ms interface
        /// queue + 1 ms transport + 0.5 ms mean jitter. At most 255 control cycles.
        pub model_delay_s: f64, "s", Range::Closed(0.0, crate::railmill::MAX_DELAY_CYCLES as f64 * p.loop_.dt_s);
        /// First-order lag of the latency model, s (the interface's set-point filter and the
        /// sensor's own filter; the conditioning low-pass is modelled exactly, from
        /// `conditioning.lowpass_hz`). Default 6.5 ms = 2 ms set-point filter + 1/(2π·35 Hz).
        pub model_lag_s: f64, "s", Range::Closed(0.0, 1.0);
        /// The model holds its response between sensor samples, as the measurement is held
        /// (`ControllerInput::new_sample`); off, the sample age is part of the delay (a switch).
        pub sample_hold: bool, "";
        /// The model's contact stiffness as a factor on the stiffness estimate k̂ (1: the
        /// estimate as it is).
        pub model_stiffness_factor: f64, "", Range::Closed(0.0, 100.0);
        /// After a contact onset the prediction is blended in over this time constant, s (the
        /// model starts from the free-space motion, which the force did not see).
        pub predictor_blend_s: f64, "s", Range::Closed(0.0, 10.0);
    }
}

railmill_core::params! {
    pub struct TuningParams in "tuning", ranges(p: ControlParams) {
        /// Nominal contact stiffness the defaults are placed against, N/mm.
        pub k_contact_nominal_n_per_mm: f64 = 60.0, "N/mm", Range::Positive;
        /// Closed-loop natural frequency of the normal loop, Hz.
        pub bandwidth_hz: f64 = 5.0, "Hz", Range::Open(0.0, 0.1 / p.loop_.dt_s);
        /// Closed-loop damping ratio of the fixed-gain baselines.
        pub zeta_baseline: f64 = 0.7, "", Range::Open(0.0, 2.0);
        /// Steady-state force error ratio the fixed impedance accepts, K/(K + k).
        pub impedance_error_ratio: f64 = 0.05, "", Range::Open(0.0, 1.0);
    }
}

railmill_core::params! {
    pub struct ConditioningParams in "conditioning", ranges(p: ControlParams) {
        /// Cut-off of the second-order Butterworth low-pass, Hz (0 = off).
        pub lowpass_hz: f64 = 40.0, "Hz", Range::Closed(0.0, 0.45 / p.loop_.dt_s);
        /// Deadband on each contact-frame force component, N.
        pub deadband_n: f64 = 0.2, "N", Range::NonNegative;
        /// Every controller receives the force with the deadband's shift undone outside the band
        /// (F + d·sign F; inside ±d it stays 0), so that a loop with integral action regulates the
        /// force itself and not the force less d. The contact detector and the force limit work on
        /// the deadbanded force either way.
        pub deadband_compensation: bool = true, "";
        /// Normal force that declares contact, N.
        pub contact_on_n: f64 = 5.0, "N", Range::Positive;
        /// Normal force below which contact is lost, N (< contact_on_n: hysteresis).
        pub contact_off_n: f64 = 2.0, "N", Range::Open(0.0, p.conditioning.contact_on_n);
        /// Consecutive cycles a contact change must persist.
        pub debounce_cycles: u32 = 5, "", Range::Closed(0.0, 10_000.0);
        /// Samples averaged for the bias (tare) at start; 0 = no automatic tare.
        pub tare_samples: u32 = 20, "", Range::Closed(0.0, 100_000.0);
        /// Remove the tool weight using the robot model's tool mass and centre of mass.
        pub gravity_compensation: bool = true, "";
    }
}

railmill_core::params! {
    pub struct SafetyParams in "safety", ranges(p: ControlParams) {
        /// Hard force limit on |F| in the contact frame, N: retract at once.
        pub max_force_n: f64 = 400.0, "N", Range::Positive;
        /// Sensor periods without a new sample before the sensor counts as stale.
        pub stale_periods: u32 = 5, "", Range::Closed(1.0, 10_000.0);
        /// The longest wait for the first sensor sample after the start, s: the sensor chain's
        /// latency (transport delay, filter start) is not a stale stream; longer → stale retract.
        pub first_sample_timeout_s: f64 = 1.0, "s", Range::Open(0.0, 60.0);
        /// Retract speed along −n, mm/s.
        pub retract_speed_mm_s: f64 = 5.0, "mm/s", Range::Positive;
        /// Feed deceleration when stopping, mm/s².
        pub feed_decel_mm_s2: f64 = 50.0, "mm/s²", Range::Positive;
        /// Normal offset limits, mm (x_c never leaves [min, max]).
        pub x_c_min_mm: f64 = -10.0, "mm", Range::Closed(-1000.0, 0.0);
        pub x_c_max_mm: f64 = 20.0, "mm", Range::Open(0.0, 1000.0);
        /// Maximum feed speed, mm/s.
        pub max_feed_mm_s: f64 = 10.0, "mm/s", Range::Positive;
        /// Guarded approach: out of contact (the conditioned `in_contact` flag) every controller
        /// with a normal loop limits |ẋ_c| to this, mm/s. Default from the impact-force budget
        /// ΔF = k·v·(t_detect + 1/ω_b) ≤ 10 N at the nominal contact stiffness
        /// (docs/fdafc.md, "The guarded approach").
        pub approach_speed_mm_s: f64 = 3.0, "mm/s", Range::Open(0.0, 1000.0);
        /// Oscillation detector (crates/control/src/safety.rs, `OscillationDetector`): RMS of the
        /// high-passed |F| above which a sustained oscillation retracts, N (0 = off).
        pub oscillation_rms_n: f64 = 15.0, "N", Range::Closed(0.0, p.safety.max_force_n);
        /// Its averaging window, s.
        pub oscillation_window_s: f64 = 2.0, "s", Range::Open(0.0, 60.0);
        /// The lowest oscillation frequency it detects, Hz (high-pass corner at half of it).
        pub oscillation_min_hz: f64 = 1.0, "Hz", Range::Closed(1.0 / p.safety.oscillation_window_s, 0.5 / p.loop_.sensor_period_s);
    }
}

railmill_core::params! {
    pub struct SlewParams in "slew", ranges(p: ControlParams) {
        /// Time constant with which gains move to new values after a parameter change, s.
        pub time_constant_s: f64 = 0.2, "s", Range::Closed(0.0, 100.0);
    }
}

/// The motion loop's task-space PD: critically damped at 20 Hz (well above the 5 Hz force
/// loop), rad/s.
const MOTION_W: f64 = 2.0 * std::f64::consts::PI * 20.0;

railmill_core::params! {
    pub struct MotionParams in "motion", ranges(p: ControlParams) {
        /// Task-space PD on the pose error (Eq. 4 input): position stiffness, 1/s².
        pub kp_pos_per_s2: f64 = MOTION_W * MOTION_W, "1/s²", Range::NonNegative;
        /// Position damping, 1/s.
        pub kd_pos_per_s: f64 = 2.0 * MOTION_W, "1/s", Range::NonNegative;
        /// Orientation stiffness, 1/s².
        pub kp_rot_per_s2: f64 = MOTION_W * MOTION_W, "1/s²", Range::NonNegative;
        /// Orientation damping, 1/s.
        pub kd_rot_per_s: f64 = 2.0 * MOTION_W, "1/s", Range::NonNegative;
    }
}

/// All controller parameters (`presets/controller/paper.toml`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    #[serde(rename = "loop")]
    pub loop_: LoopParams,
    pub tangential: TangentialParams,
    pub coupling: CouplingParams,
    pub normal: NormalParams,
    pub rbf: RbfParams,
    pub fdafc_paper: FdafcPaperParams,
    pub impedance: ImpedanceParams,
    pub pi_admittance: PiAdmittanceParams,
    pub railmill: RailmillParams,
    pub tuning: TuningParams,
    pub conditioning: ConditioningParams,
    pub safety: SafetyParams,
    pub slew: SlewParams,
    pub motion: MotionParams,
    /// Redundancy resolution (Eqs. 3–5) of `railmill-robot`; absent = the robot crate's
    /// defaults. Checked against the robot's joint count when a `ControlCycle` is built.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub redundancy: Option<railmill_robot::RedundancyParams>,
    /// The tuner's record, in a file `railmill tune` wrote (the controllers ignore it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tuned: Option<crate::provenance::TunedBy>,
}

/// The embedded paper preset.
pub const PAPER_PRESET: &str = include_str!("../../../presets/controller/paper.toml");

/// The tuning procedure run on the default sections (the source of the tuned defaults).
fn default_tuning() -> crate::tuning::Tuned {
    crate::tuning::tune(
        &TuningParams::default(),
        &LoopParams::default(),
        &ConditioningParams::default(),
        &MotionParams::default(),
    )
}
/// The `[railmill]` defaults: the PI-admittance gains of the tuning, the latency model of a
/// 1 kHz position interface with a 100 Hz sensor.
fn railmill_default() -> RailmillParams {
    {
        let pi = default_tuning().pi_admittance;
        RailmillParams {
            kp_m_per_s_n: pi.kp_m_per_s_n,
            ki_m_per_s2_n: pi.ki_m_per_s2_n,
            v_max_mm_s: pi.v_max_mm_s,
            predictor: true,
            model_delay_s: 0.0055,
            model_lag_s: 0.0065,
            sample_hold: true,
            model_stiffness_factor: 1.0,
            predictor_blend_s: 0.05,
        }
    }
}

/// The built-in controller presets (files under `presets/controller/`): `paper` (the
/// pole-placement procedure of `tuning.rs` and the paper's values) and, per controller
/// with gains, `tuned-<kind>`: what `railmill tune` wrote (docs/contest.md), each carrying its
/// `[tuned]` record.
pub const PRESETS: Presets = Presets {
    kind: "controller",
    ext: "toml",
    list: &[
        ("paper", PAPER_PRESET),
        (
            "tuned-impedance",
            include_str!("../../../presets/controller/tuned-impedance.toml"),
        ),
        (
            "tuned-pi-admittance",
            include_str!("../../../presets/controller/tuned-pi-admittance.toml"),
        ),
        (
            "tuned-pi-admittance-gs",
            include_str!("../../../presets/controller/tuned-pi-admittance-gs.toml"),
        ),
        (
            "tuned-fdafc-normal",
            include_str!("../../../presets/controller/tuned-fdafc-normal.toml"),
        ),
        (
            "tuned-fdafc",
            include_str!("../../../presets/controller/tuned-fdafc.toml"),
        ),
        (
            "tuned-fdafc-paper",
            include_str!("../../../presets/controller/tuned-fdafc-paper.toml"),
        ),
        (
            "tuned-railmill",
            include_str!("../../../presets/controller/tuned-railmill.toml"),
        ),
    ],
};

impl ControlParams {
    /// Sets the cell's facts (control and sensor periods, flutes, spindle speed, nominal feed)
    /// on these parameters: whoever builds a cell calls this before [`ControlParams::validate`].
    pub fn set_cell_facts(&mut self, f: &railmill_core::CellFacts) {
        self.loop_.dt_s = f.control_period_s;
        self.loop_.sensor_period_s = f.sensor_period_s;
        self.tangential.flutes = f.flutes;
        self.tangential.spindle_rpm = f.spindle_rpm;
        self.tangential.feed_nominal_mm_s = f.feed_mm_s;
    }

    /// A built-in preset by name (one of [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        match PRESETS.get(name) {
            Some(text) => Self::from_toml_str(text, &PRESETS.path(name)),
            None => Err(ParamError::UnknownPreset(name.to_string())),
        }
    }

    /// A preset name or a path to a controller file (railmill-core's one rule,
    /// [`Presets::load`]).
    pub fn load(name_or_path: &str) -> Result<Self, ParamError> {
        match PRESETS.load(name_or_path) {
            Ok(Loaded::Preset(n, _)) => Self::preset(n),
            Ok(Loaded::File(text)) => Self::from_toml_str(&text, name_or_path),
            Err(e) if e.is_unknown_name() => Err(ParamError::UnknownPreset(e.name)),
            Err(e) => Err(ParamError::Io {
                path: e.name,
                source: e.source,
            }),
        }
    }

    /// Parse and validate; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ParamError> {
        let p: Self = toml::from_str(text).map_err(|source| ParamError::Parse {
            origin: origin.to_string(),
            source,
        })?;
        p.validate(origin)?;
        Ok(p)
    }

    /// The parameters as a TOML file (a user's starting point).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Every section's declared ranges, then the checks that tie keys together; errors name
    /// the key, the value and the allowed range.
    pub fn validate(&self, origin: &str) -> Result<(), ParamError> {
        let c = Checker::new(origin);
        self.loop_.check(&c, self)?;
        self.tangential.check(&c, self)?;
        self.coupling.check(&c, self)?;
        let (t, g) = (&self.tangential, &self.coupling);
        if !g.gamma.is_finite() || g.gamma.abs() * t.feed_bound >= 1.0 {
            return Err(c
                .outside(
                    "coupling.gamma",
                    g.gamma,
                    format_args!(
                        "|gamma|·tangential.feed_bound < 1, i.e. |gamma| < {}",
                        1.0 / t.feed_bound
                    ),
                )
                .into());
        }
        self.normal.check(&c, self)?;
        self.check_damping_condition(&c)?;
        self.rbf.check(&c, self)?;
        self.fdafc_paper.check(&c, self)?;
        // The initial point must satisfy the paper's condition (M_d²K_dC_d⁻¹ > M_dC_d).
        let q = &self.fdafc_paper;
        let c_allowed = 2.0 * q.zeta_max * (q.m_d_kg * q.k_d_n_per_m).sqrt();
        if q.c_d_ns_per_m > c_allowed {
            return Err(c
                .outside(
                    "fdafc_paper.c_d_ns_per_m",
                    q.c_d_ns_per_m,
                    format_args!(
                        "≤ 2·zeta_max·√(M_d·K_d) = {c_allowed:.1} (M_d²K_dC_d⁻¹ > M_dC_d)"
                    ),
                )
                .into());
        }
        self.impedance.check(&c, self)?;
        self.pi_admittance.check(&c, self)?;
        self.railmill.check(&c, self)?;
        self.tuning.check(&c, self)?;
        self.conditioning.check(&c, self)?;
        self.safety.check(&c, self)?;
        let s = &self.safety;
        if s.max_feed_mm_s < t.feed_nominal_mm_s {
            let top = t.feed_nominal_mm_s * (1.0 + t.feed_bound);
            return Err(c
                .outside(
                    "safety.max_feed_mm_s",
                    s.max_feed_mm_s,
                    format_args!(
                        "≥ tangential.feed_nominal_mm_s = {} (corrected feed reaches {top})",
                        t.feed_nominal_mm_s
                    ),
                )
                .into());
        }
        self.slew.check(&c, self)?;
        self.motion.check(&c, self)?;
        Ok(())
    }

    /// The normal loop's initial point satisfies the damping condition the adaptation keeps,
    /// and the lower damping bound is reachable under it at the bounds' corner.
    fn check_damping_condition(&self, c: &Checker) -> Result<(), SpecError> {
        let n = &self.normal;
        let k_cond = n.k_d_n_per_m
            + match n.damping_condition {
                DampingCondition::Desired => 0.0,
                DampingCondition::Contact => n.k_contact_prior_n_per_mm * 1000.0,
            };
        let c_allowed = 2.0 * n.zeta_max * (n.m_d_kg * k_cond).sqrt();
        if n.c_d_ns_per_m > c_allowed {
            return Err(c.outside(
                "normal.c_d_ns_per_m",
                n.c_d_ns_per_m,
                format_args!("≤ 2·zeta_max·√(M_d·K) = {c_allowed:.1} (M_d²K_dC_d⁻¹ > M_dC_d)"),
            ));
        }
        let k_low = match n.damping_condition {
            DampingCondition::Desired => 0.0,
            DampingCondition::Contact => n.k_contact_min_n_per_mm * 1000.0,
        };
        let c_floor = 2.0 * n.zeta_max * (n.m_min_kg * (n.k_min_n_per_m + k_low)).sqrt();
        if n.c_min_ns_per_m > c_floor {
            return Err(c.outside(
                "normal.c_min_ns_per_m",
                n.c_min_ns_per_m,
                format_args!("≤ {c_floor:.1} (the damping condition at m_min_kg, k_min_n_per_m)"),
            ));
        }
        Ok(())
    }

    /// The documentation of every declared parameter, its ranges evaluated for these
    /// parameters (`railmill control show --docs`).
    pub fn docs(&self) -> Vec<ParamDoc> {
        [
            LoopParams::docs(self),
            TangentialParams::docs(self),
            CouplingParams::docs(self),
            NormalParams::docs(self),
            RbfParams::docs(self),
            FdafcPaperParams::docs(self),
            ImpedanceParams::docs(self),
            PiAdmittanceParams::docs(self),
            RailmillParams::docs(self),
            TuningParams::docs(self),
            ConditioningParams::docs(self),
            SafetyParams::docs(self),
            SlewParams::docs(self),
            MotionParams::docs(self),
        ]
        .concat()
    }
}
