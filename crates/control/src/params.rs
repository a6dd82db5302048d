//! Every controller parameter: one TOML file with serde types, `deny_unknown_fields`, and range
//! checks whose errors name the key, the value and the allowed range.
//!
//! Units: SI inside; keys carry a unit suffix where people think in other units
//! (`feed_nominal_mm_s`, `spindle_rpm`, `k_contact_nominal_n_per_mm`). Every section has a
//! default (the `paper` preset, produced by the tuning procedure of [`crate::tuning`]), so a user
//! file may contain only the sections and keys it changes.

use serde::{Deserialize, Serialize};

pub use crate::switches::{SwitchInfo, switches};

/// Error in a controller parameter file.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("{origin}: {source}")]
    Parse {
        origin: String,
        source: toml::de::Error,
    },
    #[error("{origin}: key `{key}` = {value} is out of range; allowed: {allowed}")]
    Range {
        origin: String,
        key: String,
        value: String,
        allowed: String,
    },
    #[error("unknown controller preset `{0}` (known: {known})", known = preset_names().join(", "))]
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopParams {
    /// Control period, s (1 kHz in the paper).
    pub dt_s: f64,
    /// Force-sensor sample period, s (100 Hz in the paper's experiment).
    pub sensor_period_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TangentialParams {
    /// Z′ of Eq. 10: number of cutter flutes.
    pub flutes: u32,
    /// n of Eq. 10: spindle speed, rev/min.
    pub spindle_rpm: f64,
    /// v_d: nominal (expected) feed speed, mm/s.
    pub feed_nominal_mm_s: f64,
    /// κ: exponent of the feed per tooth in the force law (Eq. 11: 0.75).
    pub force_exponent: f64,
    /// δ_f: bound of the feed-per-tooth correction, fraction of the nominal (0.3 = ±30 %).
    pub feed_bound: f64,
    /// Update law of Eqs. 12–13.
    pub update: FeedUpdate,
    /// Closed-loop time constant of the incremental law at the operating point, s.
    pub time_constant_s: f64,
    /// Dimensionless loop gain of the proportional law (used when `update = "proportional"`).
    pub gain_proportional: f64,
    /// Rate limit of the relative feed correction, 1/s.
    pub rate_limit_per_s: f64,
    /// Lower bound of the force used to normalise the error, N.
    pub force_floor_n: f64,
    /// Switch (beyond the paper): the relative feed correction changes no faster than
    /// `rate_limit_per_s` (off: only the ±δ_f bound of Section 4.2).
    pub rate_limit: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingParams {
    pub law: ReferenceLaw,
    /// γ of Eqs. 16–17; |γ|·δ_f < 1 is required.
    pub gamma: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NormalParams {
    /// Initial desired inertia M_d, kg.
    pub m_d_kg: f64,
    /// Initial desired damping C_d, N·s/m.
    pub c_d_ns_per_m: f64,
    /// Initial desired stiffness K_d, N/m.
    pub k_d_n_per_m: f64,
    pub m_min_kg: f64,
    pub m_max_kg: f64,
    pub c_min_ns_per_m: f64,
    pub c_max_ns_per_m: f64,
    pub k_min_n_per_m: f64,
    pub k_max_n_per_m: f64,
    /// Which stiffness the condition M_d K_d > C_d² (ζ < 1/2) is kept on.
    pub damping_condition: DampingCondition,
    /// Damping-ratio ceiling used to keep that condition with margin, 0 < ζ_max < 0.5.
    pub zeta_max: f64,
    /// Lowest contact stiffness the estimate ∂F_n/∂x_c may take, N/mm (projection bound).
    pub k_contact_min_n_per_mm: f64,
    /// Highest contact stiffness the estimate may take, N/mm (projection bound).
    pub k_contact_max_n_per_mm: f64,
    /// Prior of the estimate before the first contact (the tuning's nominal stiffness), N/mm.
    pub k_contact_prior_n_per_mm: f64,
    /// Forgetting horizon of the stiffness estimator (recursive least squares), s.
    pub estimator_horizon_s: f64,
    /// Time constant of the filter both estimator signals go through before they are
    /// differentiated, s.
    pub estimator_filter_s: f64,
    /// Lag applied to the commanded offset so it matches the measured force's lag
    /// (motion loop + force filter + half a sensor period), s.
    pub estimator_lag_s: f64,
    /// RMS filtered normal speed below which the estimate is held (no excitation), mm/s.
    pub estimator_excitation_mm_s: f64,
    /// Damping-ratio floor of the contact loop (projection of C from below), 0 < ζ_min < ζ_max.
    pub zeta_min: f64,
    /// Band kept on the contact loop's natural frequency √((K_d + k̂)/M_d)/2π, Hz
    /// (projection of M).
    pub bandwidth_min_hz: f64,
    pub bandwidth_max_hz: f64,
    /// Feed-forward of F_dd changes through the stiffness estimate (Fig. 2's expected
    /// normal force path): Δx_ff = ΔF_dd/k̂.
    pub feedforward: bool,
    /// Bandwidth of the critically damped prefilter of that feed-forward, Hz.
    pub feedforward_hz: f64,
    /// Pass the part of each feed-forward change that moves the offset no faster than the
    /// guarded approach speed (`safety.approach_speed_mm_s`) directly, without the prefilter
    /// (a ramp of F_dd, the coupling's smooth F_dd updates); only the excess (a step) is shaped
    /// by the prefilter. The rate term then leaves the directly fed-forward force rate
    /// k̂·ẋ_direct out of Ḟ_n (it damps deviations from the commanded smooth change, not the
    /// change itself).
    pub feedforward_direct: bool,
    /// Compare the measured force with the reference delayed like the measurement: during a
    /// smooth change of F_dd (the direct feed-forward part) the admittance is driven by
    /// F_dd − τ_lp·Ḟ_direct − F_n, τ_lp = √2/ω_lp the group delay of the conditioning's
    /// Butterworth low-pass; otherwise the loop regulates the delayed measurement onto the
    /// reference and the true force misses it by τ_lp·Ḟ_dd on every ramp.
    pub lag_compensation: bool,
    /// Bumpless re-anchoring at each contact onset: the admittance offset reached in the
    /// approach is handed to the feed-forward offset (x_c unchanged), so the desired stiffness
    /// K_d acts about the surface where contact was declared instead of about the nominal path
    /// (whose distance from the real edge would otherwise leave a steady error K_d·x_adm).
    pub anchor_at_contact: bool,
    /// Asymmetric rule on the stiffness estimate: it may rise at once but fall only at the
    /// forgetting rate 1/`estimator_horizon_s`. Off (the default): the recursive least-squares
    /// estimate is used as it is, in both directions (docs/fdafc.md, "The stiffness estimate").
    pub estimator_fall_limit: bool,
    /// Identify a stiffness *decrease* at rest: while the offset is at rest (this
    /// cycle's lagged, filtered ẋ_c below `estimator_excitation_mm_s`, so the rate form learns
    /// nothing), a measured force below what the estimate held at the start of the rest
    /// predicts from the lagged offset, F_pred = F₀ + k̂₀·(x − x₀) (x ≥ x₀ − 1 % of the
    /// penetration F₀/k̂₀ implies), is read on the linear-contact model the estimator is built
    /// on as a softer contact, k̂ = k̂₀·F_n/F_pred (never above k̂₀, never below k̂₀/4); the
    /// least-squares statistics are re-seeded with it. A force *rise* at rest is left to the
    /// rate form.
    pub estimator_rest_decrease: bool,
    /// Re-place M_d and C_d on the at-rest estimate: while k̂ comes from the at-rest
    /// rule, M_d and C_d are scaled by (K_d + k̂)/(K_d + k̂_prev), so the contact loop keeps its
    /// bandwidth √((K_d + k̂)/M_d), its damping ratio and its time constant against a force step
    /// C_d/(K_d + k̂) when the contact softens (the projection alone would leave them on the
    /// slow edge of the new band). Changes of the least-squares estimate are left to the
    /// projection.
    pub reschedule_on_estimate: bool,
    /// Continuous re-anchoring: in contact the admittance offset x_adm is handed to
    /// the feed-forward offset at this rate, 1/s (x_c unchanged, bumpless), so the desired
    /// stiffness K_d acts about a point that follows the surface slowly and leaves no steady
    /// error K_d·x_adm within a long contact (the loop is type 1 against its own K_d spring
    /// below this rate). 0 = off (only the re-anchoring at contact onset); ≤ 0.1/dt.
    pub anchor_rate_per_s: f64,
    /// Switch (beyond the paper): continuous re-anchoring at `anchor_rate_per_s` (off: only the
    /// re-anchoring at contact onset, if `anchor_at_contact`).
    pub anchor_continuous: bool,
    /// Switch (beyond the paper): the Jacobian ∂F_n/∂x_c that the gradient law, the projection
    /// bands and the feed-forward use is the online least-squares stiffness estimate (off: it
    /// stays at `k_contact_prior_n_per_mm`, and the at-rest rule and re-placement never act).
    pub stiffness_estimator: bool,
    /// Switch (beyond the paper): the projection places the contact loop on the stiffness
    /// estimate k̂ — M_d on the bandwidth band (K_d + k̂)/ω², C_d on the damping band
    /// ζ ∈ [ζ_min, ζ_max] of K_d + k̂ (off: the same bands, placed once on the prior
    /// `k_contact_prior_n_per_mm`).
    pub gain_schedule: bool,
    /// Switch (beyond the paper): force-rate feedback, the admittance driven by
    /// E − `force_rate_gain_s`·Ḟ_n.
    pub force_rate: bool,
    /// Force-rate feedback gain T_d, s (used when `force_rate`).
    pub force_rate_gain_s: f64,
    /// Gradient-descent rates of Eq. 27 (fraction of the bound range per second per unit of
    /// normalised signal).
    pub eta_m_per_s: f64,
    pub eta_c_per_s: f64,
    pub eta_k_per_s: f64,
    /// Normalisation of the RBF inputs and output.
    pub x_scale_mm: f64,
    pub v_scale_mm_s: f64,
    pub a_scale_mm_s2: f64,
    pub force_scale_n: f64,
    /// Switch (beyond the paper): the gradient step is divided by 1 + ξᵀξ (normalised gradient).
    pub gradient_normalisation: bool,
    /// Switch (beyond the paper): the force error enters the gradient law saturated at
    /// ±`gradient_error_limit_n`.
    pub gradient_error_limit: bool,
    /// The force error enters the gradient law saturated at ± this, N.
    pub gradient_error_limit_n: f64,
    /// Switch (beyond the paper): σ-modification of the Eq. 27 gradient law (leakage of K_d
    /// toward `k_d_n_per_m` at `leakage_per_s`).
    pub leakage: bool,
    /// σ of the leakage: every cycle in contact K_d also moves toward its tuned value
    /// `k_d_n_per_m` at this rate, 1/s; ≤ 0.1/dt.
    pub leakage_per_s: f64,
    /// Switch (beyond the paper): dead-zone of the gradient law, no adaptation while
    /// |F_dd − F_n| ≤ `adaptation_dead_zone_n`.
    pub adaptation_dead_zone: bool,
    /// Width of that dead-zone, N.
    pub adaptation_dead_zone_n: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RbfParams {
    /// Learning rate of the weight update (normalised LMS step), 0 < η < 2; paper: 0.5.
    pub learning_rate: f64,
    /// Distance of the six centres from the origin of the normalised input cube.
    pub centre_radius: f64,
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

/// FDAFC as the paper prints it (Sections 4.2–4.3, Eqs. 12–29): the `fdafc-paper` controller.
/// Shared with the other controllers: `loop`, `tangential.flutes`, `spindle_rpm`,
/// `feed_nominal_mm_s`, `force_exponent` (κ of the normalisation), `feed_bound` (δ_f),
/// `force_floor_n`, `coupling.gamma` (γ of Eqs. 16–17), `conditioning`, `safety`, `slew`,
/// `motion`. The paper gives δ_f = 0.3, six neurons, learning rate 0.5 at 1 ms; every other
/// value here comes from the tuning procedure ([`crate::tuning`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FdafcPaperParams {
    /// Loop gain of Eq. 13's proportional law at the operating point: the speed coefficient is
    /// z = gain·v_d/(κ·max(F_dt, `tangential.force_floor_n`)) (the feed-per-tooth
    /// normalisation of Section 4.1), dimensionless.
    pub feed_gain: f64,
    /// Initial M_d, C_d, K_d of Eq. 18 (SI) and their bounds.
    pub m_d_kg: f64,
    pub c_d_ns_per_m: f64,
    pub k_d_n_per_m: f64,
    pub m_min_kg: f64,
    pub m_max_kg: f64,
    pub c_min_ns_per_m: f64,
    pub c_max_ns_per_m: f64,
    pub k_min_n_per_m: f64,
    pub k_max_n_per_m: f64,
    /// The condition M_d²K_dC_d⁻¹ > M_dC_d (⇔ C_d < 2·½·√(M_dK_d)) is kept with this damping
    /// ratio ceiling on the desired impedance, 0 < ζ_max < 0.5.
    pub zeta_max: f64,
    /// Rates of Eq. 27 (fraction of each parameter's bound range per second per unit of
    /// normalised signal).
    pub eta_m_per_s: f64,
    pub eta_c_per_s: f64,
    pub eta_k_per_s: f64,
    /// Sign of Eq. 27 (see [`GradientSign`]).
    pub gradient_sign: GradientSign,
    /// Normalisation of the network's inputs [e_K, e_C, e_M] and output (Eq. 24).
    pub x_scale_mm: f64,
    pub v_scale_mm_s: f64,
    pub a_scale_mm_s2: f64,
    pub force_scale_n: f64,
    /// Learning rate of the weight update (Eq. 28 reading), 0 < η < 2; paper: 0.5.
    pub rbf_learning_rate: f64,
    /// Distance of the six centres from the origin of the normalised input cube.
    pub rbf_centre_radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpedanceParams {
    pub m_d_kg: f64,
    pub c_d_ns_per_m: f64,
    pub k_d_n_per_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PiAdmittanceParams {
    /// Proportional gain force error → normal velocity, (m/s)/N.
    pub kp_m_per_s_n: f64,
    /// Integral gain, (m/s²)/N.
    pub ki_m_per_s2_n: f64,
    /// Normal velocity limit (approach speed), mm/s.
    pub v_max_mm_s: f64,
}

/// `[railmill]`: railmill's own controller ([`crate::railmill`]): the gain-scheduled
/// PI-admittance law with a Smith predictor on the loop latency. The gains default to the
/// PI-admittance pole placement; the latency model to the loop of a 1 kHz position interface
/// with a 100 Hz force sensor (see the keys).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RailmillParams {
    /// Proportional gain force error → normal velocity at the nominal contact stiffness,
    /// (m/s)/N (scheduled by k_n/k̂).
    pub kp_m_per_s_n: f64,
    /// Integral gain at the nominal contact stiffness, (m/s²)/N (scheduled by k_n/k̂).
    pub ki_m_per_s2_n: f64,
    /// Normal velocity limit, mm/s.
    pub v_max_mm_s: f64,
    /// Smith predictor: the loop is closed on the measured force plus k̂ times the modelled
    /// difference between the undelayed and the delayed, lagged, conditioned response to x_c
    /// (beyond the paper; a switch).
    pub predictor: bool,
    /// Pure delay of the latency model, s: from x_c to the force sample it shows up in
    /// (interface queue, sensor transport and jitter). The default 5.5 ms = 4 ms interface
    /// queue + 1 ms transport + 0.5 ms mean jitter. At most 255 control cycles.
    pub model_delay_s: f64,
    /// First-order lag of the latency model, s (the interface's set-point filter and the
    /// sensor's own filter; the conditioning low-pass is modelled exactly, from
    /// `conditioning.lowpass_hz`). Default 6.5 ms = 2 ms set-point filter + 1/(2π·35 Hz).
    pub model_lag_s: f64,
    /// The model holds its response between sensor samples, as the measurement is held
    /// (`ControllerInput::new_sample`); off, the sample age is part of the delay (a switch).
    pub sample_hold: bool,
    /// The model's contact stiffness as a factor on the stiffness estimate k̂ (1: the
    /// estimate as it is).
    pub model_stiffness_factor: f64,
    /// After a contact onset the prediction is blended in over this time constant, s (the
    /// model starts from the free-space motion, which the force did not see).
    pub predictor_blend_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TuningParams {
    /// Nominal contact stiffness the defaults are placed against, N/mm.
    pub k_contact_nominal_n_per_mm: f64,
    /// Closed-loop natural frequency of the normal loop, Hz.
    pub bandwidth_hz: f64,
    /// Closed-loop damping ratio of the fixed-gain baselines.
    pub zeta_baseline: f64,
    /// Steady-state force error ratio the fixed impedance accepts, K/(K + k).
    pub impedance_error_ratio: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConditioningParams {
    /// Cut-off of the second-order Butterworth low-pass, Hz (0 = off).
    pub lowpass_hz: f64,
    /// Deadband on each contact-frame force component, N.
    pub deadband_n: f64,
    /// Every controller receives the force with the deadband's shift undone outside the band
    /// (F + d·sign F; inside ±d it stays 0), so that a loop with integral action regulates the
    /// force itself and not the force less d. The contact detector and the force limit work on
    /// the deadbanded force either way.
    pub deadband_compensation: bool,
    /// Normal force that declares contact, N.
    pub contact_on_n: f64,
    /// Normal force below which contact is lost, N (< contact_on_n: hysteresis).
    pub contact_off_n: f64,
    /// Consecutive cycles a contact change must persist.
    pub debounce_cycles: u32,
    /// Samples averaged for the bias (tare) at start; 0 = no automatic tare.
    pub tare_samples: u32,
    /// Remove the tool weight using the robot model's tool mass and centre of mass.
    pub gravity_compensation: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyParams {
    /// Hard force limit on |F| in the contact frame, N: retract at once.
    pub max_force_n: f64,
    /// Sensor periods without a new sample before the sensor counts as stale.
    pub stale_periods: u32,
    /// The longest wait for the first sensor sample after the start, s: the sensor chain's
    /// latency (transport delay, filter start) is not a stale stream; longer → stale retract.
    pub first_sample_timeout_s: f64,
    /// Retract speed along −n, mm/s.
    pub retract_speed_mm_s: f64,
    /// Feed deceleration when stopping, mm/s².
    pub feed_decel_mm_s2: f64,
    /// Normal offset limits, mm (x_c never leaves [min, max]).
    pub x_c_min_mm: f64,
    pub x_c_max_mm: f64,
    /// Maximum feed speed, mm/s.
    pub max_feed_mm_s: f64,
    /// Guarded approach: out of contact (the conditioned `in_contact` flag) every controller
    /// with a normal loop limits |ẋ_c| to this, mm/s. Default from the impact-force budget
    /// ΔF = k·v·(t_detect + 1/ω_b) ≤ 10 N at the nominal contact stiffness
    /// (docs/fdafc.md, "The guarded approach").
    pub approach_speed_mm_s: f64,
    /// Oscillation detector (crates/control/src/safety.rs, `OscillationDetector`): RMS of the
    /// high-passed |F| above which a sustained oscillation retracts, N (0 = off).
    pub oscillation_rms_n: f64,
    /// Its averaging window, s.
    pub oscillation_window_s: f64,
    /// The lowest oscillation frequency it detects, Hz (high-pass corner at half of it).
    pub oscillation_min_hz: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlewParams {
    /// Time constant with which gains move to new values after a parameter change, s.
    pub time_constant_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionParams {
    /// Task-space PD on the pose error (Eq. 4 input): position stiffness, 1/s².
    pub kp_pos_per_s2: f64,
    /// Position damping, 1/s.
    pub kd_pos_per_s: f64,
    /// Orientation stiffness, 1/s².
    pub kp_rot_per_s2: f64,
    /// Orientation damping, 1/s.
    pub kd_rot_per_s: f64,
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

impl Default for LoopParams {
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            sensor_period_s: 0.01,
        }
    }
}
impl Default for TangentialParams {
    fn default() -> Self {
        Self {
            flutes: 4,
            spindle_rpm: 24000.0,
            feed_nominal_mm_s: 5.0,
            force_exponent: 0.75,
            feed_bound: 0.3,
            update: FeedUpdate::Incremental,
            time_constant_s: 0.1,
            gain_proportional: 1.0,
            rate_limit_per_s: 2.0,
            force_floor_n: 5.0,
            rate_limit: true,
        }
    }
}
impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            law: ReferenceLaw::Power,
            gamma: -0.25,
        }
    }
}
/// The tuning procedure run on the default sections (the source of the tuned defaults).
fn default_tuning() -> crate::tuning::Tuned {
    crate::tuning::tune(
        &TuningParams::default(),
        &LoopParams::default(),
        &ConditioningParams::default(),
        &MotionParams::default(),
    )
}
impl Default for NormalParams {
    fn default() -> Self {
        default_tuning().normal
    }
}
impl Default for RbfParams {
    fn default() -> Self {
        Self {
            learning_rate: 0.5,
            centre_radius: 0.5,
        }
    }
}
impl Default for FdafcPaperParams {
    fn default() -> Self {
        default_tuning().fdafc_paper
    }
}
impl Default for ImpedanceParams {
    fn default() -> Self {
        default_tuning().impedance
    }
}
impl Default for PiAdmittanceParams {
    fn default() -> Self {
        default_tuning().pi_admittance
    }
}
impl Default for RailmillParams {
    fn default() -> Self {
        let pi = default_tuning().pi_admittance;
        Self {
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
impl Default for TuningParams {
    fn default() -> Self {
        Self {
            k_contact_nominal_n_per_mm: 60.0,
            bandwidth_hz: 5.0,
            zeta_baseline: 0.7,
            impedance_error_ratio: 0.05,
        }
    }
}
impl Default for ConditioningParams {
    fn default() -> Self {
        Self {
            lowpass_hz: 40.0,
            deadband_n: 0.2,
            deadband_compensation: true,
            contact_on_n: 5.0,
            contact_off_n: 2.0,
            debounce_cycles: 5,
            tare_samples: 20,
            gravity_compensation: true,
        }
    }
}
impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            max_force_n: 400.0,
            stale_periods: 5,
            first_sample_timeout_s: 1.0,
            retract_speed_mm_s: 5.0,
            feed_decel_mm_s2: 50.0,
            x_c_min_mm: -10.0,
            x_c_max_mm: 20.0,
            max_feed_mm_s: 10.0,
            approach_speed_mm_s: 3.0,
            oscillation_rms_n: 15.0,
            oscillation_window_s: 2.0,
            oscillation_min_hz: 1.0,
        }
    }
}
impl Default for SlewParams {
    fn default() -> Self {
        Self {
            time_constant_s: 0.2,
        }
    }
}
impl Default for MotionParams {
    fn default() -> Self {
        // Critically damped task-space PD at 20 Hz (well above the 5 Hz force loop).
        let w = 2.0 * std::f64::consts::PI * 20.0;
        Self {
            kp_pos_per_s2: w * w,
            kd_pos_per_s: 2.0 * w,
            kp_rot_per_s2: w * w,
            kd_rot_per_s: 2.0 * w,
        }
    }
}
pub(crate) struct Checker<'a> {
    pub(crate) origin: &'a str,
}

impl Checker<'_> {
    pub(crate) fn err(
        &self,
        key: &str,
        value: impl std::fmt::Display,
        allowed: &str,
    ) -> ParamError {
        ParamError::Range {
            origin: self.origin.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }
    /// lo < v < hi (open) when `open`, else lo ≤ v ≤ hi.
    pub(crate) fn range(
        &self,
        key: &str,
        v: f64,
        lo: f64,
        hi: f64,
        open: bool,
    ) -> Result<(), ParamError> {
        let ok = v.is_finite()
            && if open {
                v > lo && v < hi
            } else {
                v >= lo && v <= hi
            };
        if ok {
            Ok(())
        } else {
            let (l, r) = if open { ("(", ")") } else { ("[", "]") };
            Err(self.err(key, v, &format!("{l}{lo}, {hi}{r}")))
        }
    }
    pub(crate) fn pos(&self, key: &str, v: f64) -> Result<(), ParamError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.err(key, v, "a finite value > 0"))
        }
    }
    pub(crate) fn nonneg(&self, key: &str, v: f64) -> Result<(), ParamError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(key, v, "a finite value ≥ 0"))
        }
    }
    pub(crate) fn ordered(&self, key: &str, lo: f64, v: f64, hi: f64) -> Result<(), ParamError> {
        if lo <= v && v <= hi {
            Ok(())
        } else {
            Err(self.err(key, v, &format!("[{lo}, {hi}] (its min/max keys)")))
        }
    }
}

/// The built-in controller presets (files under `presets/controller/`): `paper` (the
/// pole-placement procedure of [`crate::tuning`] and the paper's values) and, per controller
/// with gains, `tuned-<kind>`: what `railmill tune` wrote (docs/contest.md), each carrying its
/// `[tuned]` record.
pub const PRESETS: &[(&str, &str)] = &[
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
];

/// The names of [`PRESETS`].
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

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
        match PRESETS.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Self::from_toml_str(text, &format!("presets/controller/{n}.toml")),
            None => Err(ParamError::UnknownPreset(name.to_string())),
        }
    }

    /// A preset name or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Self, ParamError> {
        if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
            let text = std::fs::read_to_string(name_or_path).map_err(|source| ParamError::Io {
                path: name_or_path.to_string(),
                source,
            })?;
            Self::from_toml_str(&text, name_or_path)
        } else {
            Self::preset(name_or_path)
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

    /// Range checks; errors name the key, the value and the allowed range.
    pub fn validate(&self, origin: &str) -> Result<(), ParamError> {
        let c = Checker { origin };
        let l = &self.loop_;
        c.range("loop.dt_s", l.dt_s, 1e-5, 0.1, false)?;
        c.range(
            "loop.sensor_period_s",
            l.sensor_period_s,
            l.dt_s,
            1.0,
            false,
        )?;

        let t = &self.tangential;
        if !(1..=64).contains(&t.flutes) {
            return Err(c.err("tangential.flutes", t.flutes, "[1, 64]"));
        }
        c.range(
            "tangential.spindle_rpm",
            t.spindle_rpm,
            1.0,
            200_000.0,
            false,
        )?;
        c.range(
            "tangential.feed_nominal_mm_s",
            t.feed_nominal_mm_s,
            0.01,
            1000.0,
            false,
        )?;
        c.range(
            "tangential.force_exponent",
            t.force_exponent,
            0.0,
            2.0,
            true,
        )?;
        c.range("tangential.feed_bound", t.feed_bound, 0.0, 1.0, true)?;
        c.pos("tangential.time_constant_s", t.time_constant_s)?;
        c.range(
            "tangential.gain_proportional",
            t.gain_proportional,
            0.0,
            100.0,
            false,
        )?;
        c.pos("tangential.rate_limit_per_s", t.rate_limit_per_s)?;
        c.pos("tangential.force_floor_n", t.force_floor_n)?;

        let g = &self.coupling;
        if !g.gamma.is_finite() || g.gamma.abs() * t.feed_bound >= 1.0 {
            return Err(c.err(
                "coupling.gamma",
                g.gamma,
                &format!(
                    "|gamma|·tangential.feed_bound < 1, i.e. |gamma| < {}",
                    1.0 / t.feed_bound
                ),
            ));
        }

        let n = &self.normal;
        for (k, v) in [
            ("normal.m_min_kg", n.m_min_kg),
            ("normal.m_max_kg", n.m_max_kg),
            ("normal.c_min_ns_per_m", n.c_min_ns_per_m),
            ("normal.c_max_ns_per_m", n.c_max_ns_per_m),
            ("normal.k_min_n_per_m", n.k_min_n_per_m),
            ("normal.k_max_n_per_m", n.k_max_n_per_m),
            ("normal.k_contact_min_n_per_mm", n.k_contact_min_n_per_mm),
            ("normal.estimator_horizon_s", n.estimator_horizon_s),
            ("normal.estimator_filter_s", n.estimator_filter_s),
            ("normal.estimator_lag_s", n.estimator_lag_s),
            (
                "normal.estimator_excitation_mm_s",
                n.estimator_excitation_mm_s,
            ),
            ("normal.feedforward_hz", n.feedforward_hz),
            ("normal.x_scale_mm", n.x_scale_mm),
            ("normal.v_scale_mm_s", n.v_scale_mm_s),
            ("normal.a_scale_mm_s2", n.a_scale_mm_s2),
            ("normal.force_scale_n", n.force_scale_n),
            ("normal.gradient_error_limit_n", n.gradient_error_limit_n),
        ] {
            c.pos(k, v)?;
        }
        c.ordered("normal.m_d_kg", n.m_min_kg, n.m_d_kg, n.m_max_kg)?;
        c.ordered(
            "normal.c_d_ns_per_m",
            n.c_min_ns_per_m,
            n.c_d_ns_per_m,
            n.c_max_ns_per_m,
        )?;
        c.ordered(
            "normal.k_d_n_per_m",
            n.k_min_n_per_m,
            n.k_d_n_per_m,
            n.k_max_n_per_m,
        )?;
        c.range("normal.zeta_max", n.zeta_max, 0.0, 0.5, true)?;
        c.range("normal.zeta_min", n.zeta_min, 0.0, n.zeta_max, true)?;
        c.ordered(
            "normal.k_contact_prior_n_per_mm",
            n.k_contact_min_n_per_mm,
            n.k_contact_prior_n_per_mm,
            n.k_contact_max_n_per_mm,
        )?;
        c.range(
            "normal.estimator_horizon_s",
            n.estimator_horizon_s,
            10.0 * l.dt_s,
            1e4,
            false,
        )?;
        c.pos("normal.bandwidth_min_hz", n.bandwidth_min_hz)?;
        c.range(
            "normal.bandwidth_max_hz",
            n.bandwidth_max_hz,
            n.bandwidth_min_hz,
            0.1 / l.dt_s,
            false,
        )?;
        c.range(
            "normal.feedforward_hz",
            n.feedforward_hz,
            0.0,
            0.1 / l.dt_s,
            true,
        )?;
        for (k, v) in [
            ("normal.eta_m_per_s", n.eta_m_per_s),
            ("normal.eta_c_per_s", n.eta_c_per_s),
            ("normal.eta_k_per_s", n.eta_k_per_s),
            ("normal.force_rate_gain_s", n.force_rate_gain_s),
            ("normal.adaptation_dead_zone_n", n.adaptation_dead_zone_n),
        ] {
            c.nonneg(k, v)?;
        }
        c.range(
            "normal.leakage_per_s",
            n.leakage_per_s,
            0.0,
            0.1 / l.dt_s,
            false,
        )?;
        c.range(
            "normal.anchor_rate_per_s",
            n.anchor_rate_per_s,
            0.0,
            0.1 / l.dt_s,
            false,
        )?;
        // The initial point must satisfy the damping condition the adaptation keeps.
        let k_cond = n.k_d_n_per_m
            + match n.damping_condition {
                DampingCondition::Desired => 0.0,
                DampingCondition::Contact => n.k_contact_prior_n_per_mm * 1000.0,
            };
        let c_allowed = 2.0 * n.zeta_max * (n.m_d_kg * k_cond).sqrt();
        if n.c_d_ns_per_m > c_allowed {
            return Err(c.err(
                "normal.c_d_ns_per_m",
                n.c_d_ns_per_m,
                &format!("≤ 2·zeta_max·√(M_d·K) = {c_allowed:.1} (M_d²K_dC_d⁻¹ > M_dC_d)"),
            ));
        }
        // The lower damping bound must be reachable under the condition at the bounds' corner.
        let k_low = match n.damping_condition {
            DampingCondition::Desired => 0.0,
            DampingCondition::Contact => n.k_contact_min_n_per_mm * 1000.0,
        };
        let c_floor = 2.0 * n.zeta_max * (n.m_min_kg * (n.k_min_n_per_m + k_low)).sqrt();
        if n.c_min_ns_per_m > c_floor {
            return Err(c.err(
                "normal.c_min_ns_per_m",
                n.c_min_ns_per_m,
                &format!("≤ {c_floor:.1} (the damping condition at m_min_kg, k_min_n_per_m)"),
            ));
        }

        c.range("rbf.learning_rate", self.rbf.learning_rate, 0.0, 2.0, true)?;
        c.range("rbf.centre_radius", self.rbf.centre_radius, 0.0, 1.0, true)?;

        self.validate_fdafc_paper(&c)?;

        let i = &self.impedance;
        c.pos("impedance.m_d_kg", i.m_d_kg)?;
        c.pos("impedance.c_d_ns_per_m", i.c_d_ns_per_m)?;
        c.pos("impedance.k_d_n_per_m", i.k_d_n_per_m)?;
        let p = &self.pi_admittance;
        c.nonneg("pi_admittance.kp_m_per_s_n", p.kp_m_per_s_n)?;
        c.nonneg("pi_admittance.ki_m_per_s2_n", p.ki_m_per_s2_n)?;
        c.pos("pi_admittance.v_max_mm_s", p.v_max_mm_s)?;
        let r = &self.railmill;
        c.nonneg("railmill.kp_m_per_s_n", r.kp_m_per_s_n)?;
        c.nonneg("railmill.ki_m_per_s2_n", r.ki_m_per_s2_n)?;
        c.pos("railmill.v_max_mm_s", r.v_max_mm_s)?;
        c.range(
            "railmill.model_delay_s",
            r.model_delay_s,
            0.0,
            crate::railmill::MAX_DELAY_CYCLES as f64 * l.dt_s,
            false,
        )?;
        c.range("railmill.model_lag_s", r.model_lag_s, 0.0, 1.0, false)?;
        c.range(
            "railmill.model_stiffness_factor",
            r.model_stiffness_factor,
            0.0,
            100.0,
            false,
        )?;
        c.range(
            "railmill.predictor_blend_s",
            r.predictor_blend_s,
            0.0,
            10.0,
            false,
        )?;

        let u = &self.tuning;
        c.pos(
            "tuning.k_contact_nominal_n_per_mm",
            u.k_contact_nominal_n_per_mm,
        )?;
        c.range(
            "tuning.bandwidth_hz",
            u.bandwidth_hz,
            0.0,
            0.1 / l.dt_s,
            true,
        )?;
        c.range("tuning.zeta_baseline", u.zeta_baseline, 0.0, 2.0, true)?;
        c.range(
            "tuning.impedance_error_ratio",
            u.impedance_error_ratio,
            0.0,
            1.0,
            true,
        )?;

        let k = &self.conditioning;
        c.range(
            "conditioning.lowpass_hz",
            k.lowpass_hz,
            0.0,
            0.45 / l.dt_s,
            false,
        )?;
        c.nonneg("conditioning.deadband_n", k.deadband_n)?;
        c.pos("conditioning.contact_on_n", k.contact_on_n)?;
        c.range(
            "conditioning.contact_off_n",
            k.contact_off_n,
            0.0,
            k.contact_on_n,
            true,
        )?;
        if k.debounce_cycles > 10_000 {
            return Err(c.err(
                "conditioning.debounce_cycles",
                k.debounce_cycles,
                "[0, 10000]",
            ));
        }
        if k.tare_samples > 100_000 {
            return Err(c.err("conditioning.tare_samples", k.tare_samples, "[0, 100000]"));
        }

        let s = &self.safety;
        c.pos("safety.max_force_n", s.max_force_n)?;
        if !(1..=10_000).contains(&s.stale_periods) {
            return Err(c.err("safety.stale_periods", s.stale_periods, "[1, 10000]"));
        }
        c.range(
            "safety.first_sample_timeout_s",
            s.first_sample_timeout_s,
            0.0,
            60.0,
            true,
        )?;
        c.pos("safety.retract_speed_mm_s", s.retract_speed_mm_s)?;
        c.pos("safety.feed_decel_mm_s2", s.feed_decel_mm_s2)?;
        c.range("safety.x_c_min_mm", s.x_c_min_mm, -1000.0, 0.0, false)?;
        c.range("safety.x_c_max_mm", s.x_c_max_mm, 0.0, 1000.0, true)?;
        c.pos("safety.max_feed_mm_s", s.max_feed_mm_s)?;
        c.range(
            "safety.approach_speed_mm_s",
            s.approach_speed_mm_s,
            0.0,
            1000.0,
            true,
        )?;
        c.range(
            "safety.oscillation_rms_n",
            s.oscillation_rms_n,
            0.0,
            s.max_force_n,
            false,
        )?;
        c.range(
            "safety.oscillation_window_s",
            s.oscillation_window_s,
            0.0,
            60.0,
            true,
        )?;
        let nyquist = 0.5 / self.loop_.sensor_period_s;
        c.range(
            "safety.oscillation_min_hz",
            s.oscillation_min_hz,
            1.0 / s.oscillation_window_s,
            nyquist,
            false,
        )
        .map_err(|_| {
            c.err(
                "safety.oscillation_min_hz",
                s.oscillation_min_hz,
                &format!(
                    "[1/safety.oscillation_window_s = {}, the sensor's Nyquist frequency {nyquist}] Hz: a window holds at least one cycle",
                    1.0 / s.oscillation_window_s
                ),
            )
        })?;
        let top = t.feed_nominal_mm_s * (1.0 + t.feed_bound);
        if s.max_feed_mm_s < t.feed_nominal_mm_s {
            return Err(c.err(
                "safety.max_feed_mm_s",
                s.max_feed_mm_s,
                &format!(
                    "≥ tangential.feed_nominal_mm_s = {} (corrected feed reaches {top})",
                    t.feed_nominal_mm_s
                ),
            ));
        }
        c.range(
            "slew.time_constant_s",
            self.slew.time_constant_s,
            0.0,
            100.0,
            false,
        )?;
        let m = &self.motion;
        c.nonneg("motion.kp_pos_per_s2", m.kp_pos_per_s2)?;
        c.nonneg("motion.kd_pos_per_s", m.kd_pos_per_s)?;
        c.nonneg("motion.kp_rot_per_s2", m.kp_rot_per_s2)?;
        c.nonneg("motion.kd_rot_per_s", m.kd_rot_per_s)?;
        Ok(())
    }
}
