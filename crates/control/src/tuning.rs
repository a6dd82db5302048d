//! The documented tuning procedure that produces the default gains (no hand tuning on any test
//! scenario). Pole placement of the normal loop against a nominal contact stiffness k_n, with
//! the closed-loop natural frequency ω_b set by the sensor rate (ω_b = 2π·f_sensor/20: 5 Hz for
//! the paper's 100 Hz sensor, so the held-sample delay costs < 10° of phase at ω_b):
//!
//! * `impedance` (Hogan, fixed): K = k_n·ε/(1−ε) for a steady-state error ratio ε = K/(K+k_n);
//!   M = (K+k_n)/ω_b²; C = 2ζ_b√(M(K+k_n)) — the contact loop M s² + C s + (K+k_n) gets its
//!   poles at ω_b with damping ζ_b.
//! * `pi-admittance`: ẋ_c = k_p E + k_i∫E; on the contact the loop is s² + k_n k_p s + k_n k_i,
//!   so k_p = 2ζ_bω_b/k_n, k_i = ω_b²/k_n. Approach speed limit 10 mm/s.
//! * `fdafc` normal loop: starts at the impedance's M with K at its floor (a damper: integral
//!   force control) and the damping band ζ ∈ [0.45, 0.49] just under the paper's condition
//!   (ζ < 1/2 on the stiffness the condition is kept on); bounds M ∈ [M/4, 4M],
//!   K ∈ [K/100, 4K], C from the ζ band at the extreme M, K and k̂; the force error enters the gradient saturated at ±5 N (the
//!   nominal 5 % error of 100 N), so a transient cannot step faster than designed. RBF normalisation: force scale
//!   F_s = 100 N, x_s = F_s/k_n, v_s = x_s ω_b, a_s = x_s ω_b². Adaptation rates η by time-scale
//!   separation: the K adaptation's rate at the nominal point, λ = η ΔK F_s²/(k_n F_s²), is set to
//!   ω_b/10 (ten times slower than the loop it tunes); η_m = η_c = η_k. The gradient step is
//!   normalised and the projection's damping band bounds C from below: without them, with the
//!   paper's 100 Hz held sensor, the gradient on C (regressor ė, the signal the sensor delay
//!   corrupts most) drives the damping down until the contact loop limit-cycles (the
//!   spring–damper plant of `src/tests/plant.rs`, `closed_loop_tools::diagnose_adaptation_variants`;
//!   docs/fdafc.md, "The Eq. 27 gradient step").
use crate::params::{
    ConditioningParams, DampingCondition, FdafcPaperParams, GradientSign, ImpedanceParams,
    LoopParams, MotionParams, NormalParams, PiAdmittanceParams, TuningParams,
};

/// The tuned sections.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tuned {
    pub normal: NormalParams,
    pub impedance: ImpedanceParams,
    pub pi_admittance: PiAdmittanceParams,
    pub fdafc_paper: FdafcPaperParams,
}

/// Run the tuning procedure (see the module docs).
pub(crate) fn tune(
    t: &TuningParams,
    l: &LoopParams,
    cond: &ConditioningParams,
    motion: &MotionParams,
) -> Tuned {
    let kn = t.k_contact_nominal_n_per_mm * 1000.0;
    let w = 2.0 * std::f64::consts::PI * t.bandwidth_hz;
    let eps = t.impedance_error_ratio;
    let k0 = kn * eps / (1.0 - eps);
    let m0 = (k0 + kn) / (w * w);
    let c_imp = 2.0 * t.zeta_baseline * (m0 * (k0 + kn)).sqrt();
    // FDAFC normal loop. The contact loop M s² + C s + (K + k_e) is kept at ω_b by projecting
    // M on a ±25 % band around (K + k̂)/ω_b² (k̂ the online stiffness estimate) and its damping
    // on ζ ∈ [ζ_min, ζ_max] = [0.45, 0.49] (ζ_max < 1/2: the paper's condition with margin).
    // As much damping as the condition allows: the band sits just under ζ = 1/2 (2 % margin).
    let zeta_max = 0.49;
    let zeta_min = 0.45;
    let condition = DampingCondition::Contact;
    // Stiffness estimate: prior = the nominal, projection on [k_n/10, 10 k_n].
    let (k_env_lo, k_env_hi) = (kn / 10.0, 10.0 * kn);
    // K_d ∈ [1 %, 400 %] of the impedance's value and starts at the floor: the impedance is then
    // a damper, C ẋ_c ≈ E, i.e. integral force control (no steady error); Eq. 27 raises K_d
    // while the force is above its reference with x_c > 0 and lowers it back afterwards.
    let (k_min, k_max) = (k0 / 100.0, 4.0 * k0);
    // M range: the bandwidth band at contact stiffnesses k_n/4 … 4 k_n.
    let (m_min, m_max) = (m0 / 4.0, 4.0 * m0);
    let zeta0 = 0.5 * (zeta_min + zeta_max);
    // Force-rate feedback adds ζ_rate = k_e T_d ω/(2 k_e) = T_d ω_b/2 to the contact loop at
    // the design point; ζ_rate = 0.3 brings the total to ζ_baseline-like 0.6–0.75.
    let zeta_rate = 0.3;
    let c0 = 2.0 * zeta0 * (m0 * (k_min + kn)).sqrt();
    let c_min = 2.0 * zeta_min * (m_min * (k_min + k_env_lo)).sqrt();
    let c_max = 2.0 * zeta_max * (m_max * (k_max + k_env_hi)).sqrt();
    let f_s = 100.0;
    let x_s = f_s / kn;
    let lambda = w / 10.0;
    let eta = lambda * kn / (k_max - k_min) * (f_s * f_s) / (f_s * f_s);
    // Estimator: regressor lag = motion loop (critically damped at ω_m = √kp: 2/ω_m) + the force
    // filter's group delay (√2/ω_lp of a 2nd-order Butterworth) + half a sensor period;
    // forgetting horizon 0.2 s (ten loop time constants 1/ω_b ≈ 32 ms, well below the time
    // between changes of the contact); rate filter 1/(4ω_b) = 8 ms; excitation threshold
    // 0.3 mm/s RMS (10 µm of motion per loop time constant: ≈ 0.6 N at k_n, the sensor's
    // noise amplitude).
    let w_motion = motion.kp_pos_per_s2.sqrt();
    let w_lp = 2.0 * std::f64::consts::PI * cond.lowpass_hz;
    let lag = 2.0 / w_motion + std::f64::consts::SQRT_2 / w_lp + 0.5 * l.sensor_period_s;
    let normal = NormalParams {
        m_d_kg: m0,
        c_d_ns_per_m: c0,
        k_d_n_per_m: k_min,
        m_min_kg: m_min,
        m_max_kg: m_max,
        c_min_ns_per_m: c_min,
        c_max_ns_per_m: c_max,
        k_min_n_per_m: k_min,
        k_max_n_per_m: k_max,
        damping_condition: condition,
        zeta_max,
        k_contact_min_n_per_mm: k_env_lo / 1000.0,
        k_contact_max_n_per_mm: k_env_hi / 1000.0,
        k_contact_prior_n_per_mm: kn / 1000.0,
        estimator_horizon_s: 0.2,
        estimator_filter_s: 0.25 / w,
        estimator_lag_s: lag,
        estimator_excitation_mm_s: 0.3,
        estimator_dither_n: 0.0,
        estimator_dither_hz: 4.0,
        estimator_dither_horizon_s: 1.0,
        zeta_min,
        bandwidth_min_hz: t.bandwidth_hz / 1.25,
        bandwidth_max_hz: t.bandwidth_hz * 1.25,
        feedforward: true,
        feedforward_hz: 4.0 * t.bandwidth_hz,
        feedforward_direct: true,
        lag_compensation: true,
        anchor_at_contact: true,
        estimator_fall_limit: false,
        estimator_rest_decrease: true,
        reschedule_on_estimate: true,
        anchor_rate_per_s: lambda,
        anchor_continuous: true,
        stiffness_estimator: true,
        gain_schedule: true,
        force_rate: true,
        force_rate_gain_s: 2.0 * zeta_rate / w,
        eta_m_per_s: eta,
        eta_c_per_s: eta,
        eta_k_per_s: eta,
        x_scale_mm: x_s * 1000.0,
        v_scale_mm_s: x_s * w * 1000.0,
        a_scale_mm_s2: x_s * w * w * 1000.0,
        force_scale_n: f_s,
        gradient_normalisation: true,
        gradient_error_limit: true,
        gradient_error_limit_n: 5.0,
        leakage: true,
        leakage_per_s: lambda,
        adaptation_dead_zone: false,
        adaptation_dead_zone_n: 0.0,
    };
    // FDAFC as printed: the impedance's M and K (the same pole placement), C the largest the
    // paper's condition allows on the desired impedance (ζ_max = 0.49 of √(M K)), the same
    // bound ranges, rates and normalisation as railmill's FDAFC above; the feed loop's gain 1
    // (`tangential.gain_proportional`'s value); the network as Section 4.3 sets it.
    let zeta_paper = 0.49;
    let c0_paper = 2.0 * zeta_paper * (m0 * k0).sqrt();
    let fdafc_paper = FdafcPaperParams {
        feed_gain: 1.0,
        m_d_kg: m0,
        c_d_ns_per_m: c0_paper,
        k_d_n_per_m: k0,
        m_min_kg: m_min,
        m_max_kg: m_max,
        c_min_ns_per_m: c0_paper / 10.0,
        c_max_ns_per_m: 2.0 * zeta_paper * (m_max * k_max).sqrt(),
        k_min_n_per_m: k_min,
        k_max_n_per_m: k_max,
        zeta_max: zeta_paper,
        eta_m_per_s: eta,
        eta_c_per_s: eta,
        eta_k_per_s: eta,
        gradient_sign: GradientSign::Printed,
        x_scale_mm: x_s * 1000.0,
        v_scale_mm_s: x_s * w * 1000.0,
        a_scale_mm_s2: x_s * w * w * 1000.0,
        force_scale_n: f_s,
        rbf_learning_rate: 0.5,
        rbf_centre_radius: 0.5,
    };
    let impedance = ImpedanceParams {
        m_d_kg: m0,
        c_d_ns_per_m: c_imp,
        k_d_n_per_m: k0,
    };
    let pi_admittance = PiAdmittanceParams {
        kp_m_per_s_n: 2.0 * t.zeta_baseline * w / kn,
        ki_m_per_s2_n: w * w / kn,
        v_max_mm_s: 10.0,
    };
    Tuned {
        normal,
        impedance,
        pi_admittance,
        fdafc_paper,
    }
}
