//! Typed configuration of the process model (one TOML file per rail preset).
//!
//! Units are in the key names (`_mm`, `_m`, `_deg`, `_n_mm` …) because people think in them;
//! the model converts to SI once, when it is built. Every section has defaults (the paper's
//! No. 9 blade and cell), so a user file only lists what differs. Unknown keys are errors.

use serde::{Deserialize, Serialize};

use railmill_core::spec::{Checker, Loaded, Presets, Range};

use crate::error::ProcessError;

/// The built-in rail presets: the rail TOML files under `presets/rail/`.
pub const PRESETS: Presets = Presets {
    kind: "rail",
    ext: "toml",
    list: &[
        (
            "paper-sim",
            include_str!("../../../presets/rail/paper-sim.toml"),
        ),
        (
            "paper-experiment",
            include_str!("../../../presets/rail/paper-experiment.toml"),
        ),
        (
            "full-blade",
            include_str!("../../../presets/rail/full-blade.toml"),
        ),
        (
            "paper-sim-cosim",
            include_str!("../../../presets/rail/paper-sim-cosim.toml"),
        ),
        (
            "paper-experiment-cosim",
            include_str!("../../../presets/rail/paper-experiment-cosim.toml"),
        ),
    ],
};

/// The TOML text of a built-in preset.
pub fn preset_text(name: &str) -> Result<&'static str, ProcessError> {
    PRESETS
        .get(name)
        .ok_or_else(|| ProcessError::UnknownPreset {
            name: name.to_string(),
            known: PRESETS.names().join(", "),
        })
}

/// The whole process configuration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProcessConfig {
    /// Preset or user name.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seed of every random field (burrs, hard spots, edge error, sensor).
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub blade: BladeConfig,
    pub pass: PassConfig,
    #[serde(default)]
    pub placement: PlacementConfig,
    #[serde(default)]
    pub burr: BurrConfig,
    #[serde(default)]
    pub edge_error: EdgeErrorConfig,
    #[serde(default)]
    pub cut: CutConfig,
    #[serde(default)]
    pub cutter: CutterConfig,
    #[serde(default)]
    pub material: MaterialConfig,
    #[serde(default)]
    pub empirical: EmpiricalConfig,
    #[serde(default)]
    pub mechanistic: MechanisticConfig,
    #[serde(default)]
    pub contact: ContactConfig,
    #[serde(default)]
    pub sensor: SensorConfig,
    /// The co-simulation contact of Section 5.2 (the simulated cell's reduced model).
    #[serde(default)]
    pub cosim: crate::cosim::CosimConfig,
}

/// Length of the sensor model's queue of samples in flight (`sensor::DELAY_CAP`; a test in
/// `tests/it/config_sensor.rs` holds the two together: a delay at the limit loses no sample).
pub const SENSOR_QUEUE: usize = 64;

/// Longest nominal pass (`pass.length_mm / cut.feed_mm_s`), s: the simulator's cap on a run's
/// duration (`duration_s ≤ 1e5`).
pub const MAX_PASS_TIME_S: f64 = 1.0e5;

/// Most hard spots per hard-spot length (`burr.hard_spot_rate_per_m · hard_spot_length`).
pub const MAX_HARD_SPOTS_PER_LENGTH: f64 = 0.5;

fn default_seed() -> u64 {
    20260527
}

/// The switch blade's top edge along its arc length σ from the tip.
///
/// Top width: a straight planing taper `w = taper_slope·σ` up to `taper_end_m`, then a
/// quadratic (value and slope continuous at the taper end) up to `head_width_mm` at
/// `head_start_m`, constant after. Defaults: the paper's Chinese No. 9 blade, taken as the
/// 60 kg/m 1:18 blade data (1:193 taper to 27.4 mm at 5.277 m, 72.2 mm at 10.96 m) with all
/// lengths scaled by 0.6 (assumption: a No. 9 blade is shorter; the paper gives no drawing).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct BladeConfig {
    pub taper_slope_mm_per_m: f64,
    pub taper_end_m: f64,
    pub head_start_m: f64,
    pub head_width_mm: f64,
    /// Lowering below the stock-rail top: h(w) = lowering_amp·exp(−w/lowering_scale).
    pub lowering_amp_mm: f64,
    pub lowering_scale_mm: f64,
    /// Included angle of the edge: linear in width from `angle_tip_deg` (w = 0) to
    /// `angle_head_deg` (w = head width).
    pub angle_tip_deg: f64,
    pub angle_head_deg: f64,
    /// Lean of the machined side face from vertical.
    pub side_lean_deg: f64,
    /// Radius of the lead curve in plan (0 = straight). About 180 m for a No. 9 turnout
    /// (assumption).
    pub lead_radius_m: f64,
}

impl Default for BladeConfig {
    fn default() -> Self {
        Self {
            taper_slope_mm_per_m: 5.0 / 0.963 / 0.6,
            taper_end_m: 5.277 * 0.6,
            head_start_m: 10.96 * 0.6,
            head_width_mm: 72.2,
            lowering_amp_mm: 22.4,
            lowering_scale_mm: 9.4,
            angle_tip_deg: 40.0,
            angle_head_deg: 100.0,
            side_lean_deg: 14.0,
            lead_radius_m: 180.0,
        }
    }
}

/// A named stretch of the pass.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SegmentConfig {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
    #[serde(default)]
    pub what: String,
}

/// The milled pass: a stretch of the blade.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PassConfig {
    /// Pass length (0 < L ≤ 40 000 mm).
    pub length_mm: f64,
    /// Blade arc length at pass s = 0 (negative: the pass starts in free space before the tip).
    pub blade_start_mm: f64,
    /// Resolution of the removed-material record, mm.
    #[serde(default = "default_grid")]
    pub grid_mm: f64,
    #[serde(default)]
    pub segments: Vec<SegmentConfig>,
}

fn default_grid() -> f64 {
    0.1
}

/// Where the rail sits in the world frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PlacementConfig {
    /// World position of the blade tip's edge point at stock-rail-top height (σ = 0, h = 0), m.
    /// The rail runs along +x; the machined (gauge) side faces +y; the lead curve bends to −y.
    pub origin_m: [f64; 3],
    /// Which way the edge's cross-section faces the cutter: `bisector` (the blade upright, n
    /// the wedge bisector, tilted down into the corner) or `horizontal` (the section turned about
    /// the tangent so that n is horizontal, n = ẑ × t, +y for a pass along +x, and b = t × n
    /// = +z: a vertical cutter axis, the simulated cell's convention; t is the plan tangent,
    /// the lowering's slope (≤ 0.025, with a kink at the blade tip) is left out of the frame so
    /// that the tool's orientation does not jump there).
    pub normal: NormalConvention,
}

/// See [`PlacementConfig::normal`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum NormalConvention {
    #[default]
    Bisector,
    Horizontal,
}

impl Default for PlacementConfig {
    fn default() -> Self {
        Self {
            origin_m: [0.0, 0.0, 0.0],
            normal: NormalConvention::Bisector,
        }
    }
}

/// The burr field along the edge and the hard spots.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct BurrConfig {
    pub height_mean_mm: f64,
    pub height_sd_mm: f64,
    pub height_min_mm: f64,
    pub height_max_mm: f64,
    pub root_mean_mm: f64,
    pub root_sd_mm: f64,
    pub root_min_mm: f64,
    pub root_max_mm: f64,
    /// Correlation length of the (exponentially correlated) height and root fields.
    pub corr_length_mm: f64,
    /// Mean number of hard spots per metre (Poisson).
    pub hard_spot_rate_per_m: f64,
    /// Length of one hard spot (raised-cosine bump).
    pub hard_spot_length_mm: f64,
    /// Peak factor on the cutting coefficients inside a hard spot (e.g. 370/280 HB).
    pub hard_spot_factor: f64,
}

impl Default for BurrConfig {
    fn default() -> Self {
        Self {
            height_mean_mm: 0.2,
            height_sd_mm: 0.3,
            height_min_mm: 0.1,
            height_max_mm: 1.0,
            root_mean_mm: 1.2,
            root_sd_mm: 0.4,
            root_min_mm: 0.1,
            root_max_mm: 2.0,
            corr_length_mm: 15.0,
            hard_spot_rate_per_m: 5.0,
            hard_spot_length_mm: 15.0,
            hard_spot_factor: 1.30,
        }
    }
}

/// Deviation of the real edge from the nominal (CAD) edge along the in-material normal: the
/// rail's straightness and placement error as the nominal path sees it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeErrorConfig {
    /// SD of the stationary random part, mm.
    pub sd_mm: f64,
    /// Length scale of its correlation, mm.
    pub corr_length_mm: f64,
    /// Shape of the correlation: `exponential` (exp(−|Δs|/ℓ): a rough, nowhere differentiable
    /// path) or `smooth` (Matérn-3/2, (1 + |Δs|/ℓ)·exp(−|Δs|/ℓ): a once differentiable path,
    /// spectrum ∝ k⁻⁴ at short wavelengths, as a bent steel rail's line).
    pub kernel: FieldKernel,
    /// Deterministic part: the real edge's offset from the programmed path along n as knots
    /// `[s_mm, offset_mm]` (+ = toward the tool, more material), piecewise linear in the pass
    /// coordinate, held beyond the ends; added to the random part. The long-travel
    /// registration / straightness error of the rail on its fixture (empty = none).
    pub knots_mm: Vec<[f64; 2]>,
}

/// See [`EdgeErrorConfig::kernel`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum FieldKernel {
    Exponential,
    #[default]
    Smooth,
}

impl Default for EdgeErrorConfig {
    fn default() -> Self {
        Self {
            sd_mm: 0.15,
            corr_length_mm: 40.0,
            kernel: FieldKernel::Smooth,
            knots_mm: Vec::new(),
        }
    }
}

/// The force law in use.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    Empirical,
    Mechanistic,
}

impl std::str::FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "empirical" => Ok(Self::Empirical),
            "mechanistic" => Ok(Self::Mechanistic),
            other => Err(format!(
                "unknown force law `{other}` (empirical, mechanistic)"
            )),
        }
    }
}

impl std::fmt::Display for LawKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Empirical => "empirical",
            Self::Mechanistic => "mechanistic",
        })
    }
}

/// Milling direction of the peripheral cut.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum MillingMode {
    /// Conventional: the chip starts at zero thickness; the feed-direction force resists the feed.
    Up,
    /// Climb: the chip starts at its thickest; the cutter is pulled along the feed.
    Down,
}

/// The nominal cut.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CutConfig {
    pub feed_mm_s: f64,
    pub spindle_rpm: f64,
    /// Chamfer leg along each face the nominal path cuts (standard: at least 1 mm × 45°).
    pub chamfer_leg_mm: f64,
    /// Smallest chamfer leg that is acceptable (for the overcut/undercut report).
    pub chamfer_min_mm: f64,
    pub law: LawKind,
}

impl Default for CutConfig {
    fn default() -> Self {
        Self {
            feed_mm_s: 5.0,
            spindle_rpm: 24000.0,
            chamfer_leg_mm: 1.15,
            chamfer_min_mm: 1.0,
            law: LawKind::Mechanistic,
        }
    }
}

/// The cutter.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CutterConfig {
    pub diameter_mm: f64,
    pub flutes: u32,
    pub helix_deg: f64,
    /// Radial run-out amplitude of the tooth tips.
    pub runout_um: f64,
    pub runout_phase_deg: f64,
    /// Fluted length, centred on the tool point along the cutter axis.
    pub flute_length_mm: f64,
    pub mode: MillingMode,
}

impl Default for CutterConfig {
    fn default() -> Self {
        Self {
            diameter_mm: 6.0,
            flutes: 4,
            helix_deg: 30.0,
            runout_um: 2.0,
            runout_phase_deg: 0.0,
            flute_length_mm: 16.0,
            mode: MillingMode::Up,
        }
    }
}

/// The rail steel.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// U71Mn or U75V (informative).
    pub grade: String,
    /// Brinell hardness (260–300 HB; head-hardened 340–390 HB). Cutting coefficients are
    /// given at 280 HB and scale with HB/280.
    pub hardness_hb: f64,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            grade: "U71Mn".into(),
            hardness_hb: 280.0,
        }
    }
}

/// The paper's empirical law, Eq. 11, in its own units (N with mm inputs), with the split of
/// Eq. 14 into tangential, normal and axial parts.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct EmpiricalConfig {
    /// Correction factor K_F of Eq. 11 (calibrated to the mechanistic law).
    pub k_f: f64,
    pub exp_ae: f64,
    pub exp_fz: f64,
    pub exp_d: f64,
    /// Shares of the resultant: tangential (C_t), normal (C_1 of Eq. 14), axial; the three
    /// must satisfy C_t² + C_n² + C_b² = 1 so that Eq. 11 is the resultant.
    pub c_t: f64,
    pub c_n: f64,
    pub c_b: f64,
}

impl Default for EmpiricalConfig {
    fn default() -> Self {
        Self {
            k_f: 826.0,
            exp_ae: 0.88,
            exp_fz: 0.75,
            exp_d: 0.86,
            c_t: 0.7034,
            c_n: 0.7094,
            c_b: 0.0454,
        }
    }
}

/// The mechanistic tooth-by-tooth law (Kienzle cutting term + edge terms).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MechanisticConfig {
    /// Kienzle specific cutting force at h = 1 mm, b = 1 mm (rail steel ≈ 1700–1900 N/mm²).
    pub kc11_n_mm2: f64,
    pub mc: f64,
    /// Radial and axial cutting coefficients as ratios of the tangential one.
    pub radial_ratio: f64,
    pub axial_ratio: f64,
    /// Edge (rubbing/ploughing) coefficients per unit engaged edge length.
    pub k_te_n_mm: f64,
    pub k_re_n_mm: f64,
    pub k_ae_n_mm: f64,
    /// Axial slices of the engagement (4–32).
    pub slices: u32,
}

impl Default for MechanisticConfig {
    fn default() -> Self {
        Self {
            kc11_n_mm2: 1800.0,
            mc: 0.24,
            radial_ratio: 0.45,
            axial_ratio: 0.3,
            k_te_n_mm: 34.0,
            k_re_n_mm: 283.5,
            k_ae_n_mm: 6.0,
            slices: 12,
        }
    }
}

/// Penalty contact between tool and edge, and friction.
///
/// The edge (and the tool, spindle and sensor behind it) yields elastically by u under the
/// normal force: k_edge·u + c_edge·u̇ = F_n. The cutter removes material only to its
/// periphery minus u. k_edge grows with the top width (the thin tip is compliant).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ContactConfig {
    pub k_edge_n_mm: f64,
    pub k_edge_per_width_n_mm2: f64,
    /// Thin-edge stiffness along the pass: a factor on k_edge as knots `[s_mm, factor]`,
    /// piecewise linear, held beyond the ends (empty = 1 everywhere). The width term above is
    /// the section's own growth; this is what the section model does not know (a tip that is
    /// not supported by the chairs, a clamp, a slender stretch).
    pub k_edge_factor: Vec<[f64; 2]>,
    pub c_edge_n_s_mm: f64,
    /// Regularised Coulomb friction on the flank: μ·F_n·tanh(|v|/v_reg), plus viscous c_v·|v|.
    pub mu: f64,
    pub v_reg_mm_s: f64,
    pub viscous_n_s_mm: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            k_edge_n_mm: 300.0,
            k_edge_per_width_n_mm2: 20.0,
            k_edge_factor: Vec::new(),
            c_edge_n_s_mm: 0.05,
            mu: 0.1,
            v_reg_mm_s: 0.5,
            viscous_n_s_mm: 0.02,
        }
    }
}

/// The six-axis force/torque sensor.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    pub rate_hz: f64,
    pub noise_force_n: f64,
    pub noise_torque_nm: f64,
    /// SD of the random constant bias per axis (drawn once from the seed).
    pub bias_force_n: f64,
    pub bias_torque_nm: f64,
    /// Random-walk drift of the force bias, N/√s.
    pub drift_force_n_sqrt_s: f64,
    pub resolution_force_n: f64,
    pub resolution_torque_nm: f64,
    /// Transport delay from measurement to delivery.
    pub delay_s: f64,
    /// Spread of the transport delay, s: each sample is delivered `delay_s + u·jitter_s` after
    /// it was measured, u uniform on [0, 1) and drawn per sample (a sample waits for the next
    /// fieldbus cycle, whose phase against the sensor's clock is random). Below one sample
    /// period, so that samples stay in order.
    pub jitter_s: f64,
    /// Anti-alias filter (2nd-order Butterworth) cut-off; 0 = none.
    pub cutoff_hz: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            noise_force_n: 0.2,
            noise_torque_nm: 0.005,
            bias_force_n: 0.5,
            bias_torque_nm: 0.02,
            drift_force_n_sqrt_s: 0.01,
            resolution_force_n: 0.025,
            resolution_torque_nm: 0.000_5,
            delay_s: 0.002,
            jitter_s: 0.0,
            cutoff_hz: 30.0,
        }
    }
}

impl ProcessConfig {
    /// Parse and validate TOML; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ProcessError> {
        let cfg: ProcessConfig = toml::from_str(text).map_err(|e| ProcessError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        cfg.validate(origin)?;
        Ok(cfg)
    }

    /// A built-in preset.
    pub fn preset(name: &str) -> Result<Self, ProcessError> {
        Self::from_toml_str(preset_text(name)?, &format!("preset rail/{name}"))
    }

    /// A preset name or a path to a rail file (railmill-core's one rule, [`Presets::load`]).
    pub fn load(name_or_path: &str) -> Result<Self, ProcessError> {
        match PRESETS.load(name_or_path) {
            Ok(Loaded::Preset(n, _)) => Self::preset(n),
            Ok(Loaded::File(text)) => Self::from_toml_str(&text, name_or_path),
            Err(e) if e.is_unknown_name() => Err(ProcessError::UnknownPreset {
                name: e.name,
                known: e.presets,
            }),
            Err(e) => Err(ProcessError::Io {
                path: e.name,
                message: e.source.to_string(),
            }),
        }
    }

    /// Range checks; every message names the key, the value and the allowed range.
    pub fn validate(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let b = &self.blade;
        chk.range(
            "blade.taper_slope_mm_per_m",
            b.taper_slope_mm_per_m,
            0.1,
            100.0,
        )?;
        chk.range("blade.taper_end_m", b.taper_end_m, 0.01, 40.0)?;
        chk.range_because(
            "blade.head_start_m",
            b.head_start_m,
            (b.taper_end_m, 40.0),
            "from blade.taper_end_m",
        )?;
        chk.range("blade.head_width_mm", b.head_width_mm, 1.0, 200.0)?;
        let w1 = b.taper_slope_mm_per_m * b.taper_end_m;
        if w1 >= b.head_width_mm {
            return Err(ProcessError::Inconsistent {
                origin: o.into(),
                key: "blade.head_width_mm".into(),
                message: format!(
                    "{} must be above the width at the taper end ({w1:.2} mm = \
                     blade.taper_slope_mm_per_m · blade.taper_end_m)",
                    b.head_width_mm
                ),
            });
        }
        // The quadratic zone must keep the width growing.
        let d = b.head_start_m - b.taper_end_m;
        if d > 0.0 {
            let c = (b.head_width_mm - w1 - b.taper_slope_mm_per_m * d) / (d * d);
            let end_slope = b.taper_slope_mm_per_m + 2.0 * c * d;
            if end_slope < 0.0 {
                return Err(ProcessError::Inconsistent {
                    origin: o.into(),
                    key: "blade.head_start_m".into(),
                    message: format!(
                        "{}: the curved zone from the taper end (blade.taper_end_m = {}, width \
                         {w1:.2} mm at blade.taper_slope_mm_per_m = {}) to the head would make the \
                         width shrink (end slope {end_slope:.3} mm/m); raise blade.head_width_mm \
                         (= {}) or shorten blade.head_start_m",
                        b.head_start_m, b.taper_end_m, b.taper_slope_mm_per_m, b.head_width_mm
                    ),
                });
            }
        }
        chk.range("blade.lowering_amp_mm", b.lowering_amp_mm, 0.0, 100.0)?;
        chk.range("blade.lowering_scale_mm", b.lowering_scale_mm, 0.1, 1000.0)?;
        chk.range("blade.angle_tip_deg", b.angle_tip_deg, 10.0, 170.0)?;
        chk.range("blade.angle_head_deg", b.angle_head_deg, 10.0, 170.0)?;
        chk.range("blade.side_lean_deg", b.side_lean_deg, -45.0, 45.0)?;
        if b.lead_radius_m != 0.0 {
            chk.range("blade.lead_radius_m", b.lead_radius_m, 10.0, 1.0e6)?;
        }
        let p = &self.pass;
        chk.range("pass.length_mm", p.length_mm, 1.0, 40_000.0)?;
        chk.range("pass.blade_start_mm", p.blade_start_mm, -1000.0, 40_000.0)?;
        chk.range("pass.grid_mm", p.grid_mm, 0.01, 10.0)?;
        // Named stretches: in order along the pass, each non-empty, none overlapping the one
        // before it (a sample counts in one stretch only), names unique (reports key on them).
        for (i, s) in p.segments.iter().enumerate() {
            let key = format!("pass.segments[{i}] ({})", s.name);
            if s.name.trim().is_empty() {
                return Err(ProcessError::Inconsistent {
                    origin: o.into(),
                    key: format!("pass.segments[{i}].name"),
                    message: "must not be empty (the reports name each segment)".into(),
                });
            }
            if let Some(j) = p.segments[..i].iter().position(|g| g.name == s.name) {
                return Err(ProcessError::Inconsistent {
                    origin: o.into(),
                    key: format!("pass.segments[{i}].name"),
                    message: format!(
                        "`{}` is already the name of pass.segments[{j}] (the reports name each segment)",
                        s.name
                    ),
                });
            }
            match i.checked_sub(1).map(|j| (j, &p.segments[j])) {
                None => chk.range(&format!("{key}.from_mm"), s.from_mm, 0.0, p.length_mm)?,
                Some((j, prev)) => chk.range_because(
                    &format!("{key}.from_mm"),
                    s.from_mm,
                    (prev.to_mm, p.length_mm),
                    format!(
                        "segments follow each other along the pass without overlapping \
                         (pass.segments[{j}].to_mm = {}, pass.length_mm = {})",
                        prev.to_mm, p.length_mm
                    ),
                )?,
            };
            chk.check_because(
                &format!("{key}.to_mm"),
                s.to_mm,
                Range::AboveTo(s.from_mm, p.length_mm),
                "a segment ends after it starts and within the pass (from_mm, pass.length_mm)",
            )?;
        }
        for (i, v) in self.placement.origin_m.iter().enumerate() {
            chk.range(&format!("placement.origin_m[{i}]"), *v, -1.0e3, 1.0e3)?;
        }
        let r = &self.burr;
        chk.range("burr.height_min_mm", r.height_min_mm, 0.0, 5.0)?;
        chk.range_because(
            "burr.height_max_mm",
            r.height_max_mm,
            (r.height_min_mm, 5.0),
            "from burr.height_min_mm",
        )?;
        chk.range_because(
            "burr.height_mean_mm",
            r.height_mean_mm,
            (r.height_min_mm, r.height_max_mm),
            "burr.height_min_mm ..= burr.height_max_mm",
        )?;
        chk.range("burr.height_sd_mm", r.height_sd_mm, 0.0, 5.0)?;
        chk.range("burr.root_min_mm", r.root_min_mm, 0.0, 5.0)?;
        chk.range_because(
            "burr.root_max_mm",
            r.root_max_mm,
            (r.root_min_mm, 5.0),
            "from burr.root_min_mm",
        )?;
        chk.range_because(
            "burr.root_mean_mm",
            r.root_mean_mm,
            (r.root_min_mm, r.root_max_mm),
            "burr.root_min_mm ..= burr.root_max_mm",
        )?;
        chk.range("burr.root_sd_mm", r.root_sd_mm, 0.0, 5.0)?;
        chk.range("burr.corr_length_mm", r.corr_length_mm, 0.1, 10_000.0)?;
        chk.range(
            "burr.hard_spot_rate_per_m",
            r.hard_spot_rate_per_m,
            0.0,
            1000.0,
        )?;
        chk.range(
            "burr.hard_spot_length_mm",
            r.hard_spot_length_mm,
            0.1,
            1000.0,
        )?;
        chk.range("burr.hard_spot_factor", r.hard_spot_factor, 1.0, 3.0)?;
        chk.range("edge_error.sd_mm", self.edge_error.sd_mm, 0.0, 2.0)?;
        chk.range(
            "edge_error.corr_length_mm",
            self.edge_error.corr_length_mm,
            0.1,
            100_000.0,
        )?;
        crate::profile::check_knots(
            o,
            "edge_error.knots_mm",
            &self.edge_error.knots_mm,
            -10.0,
            10.0,
        )?;
        crate::profile::check_knots(
            o,
            "contact.k_edge_factor",
            &self.contact.k_edge_factor,
            0.01,
            100.0,
        )?;
        let c = &self.cut;
        chk.range("cut.feed_mm_s", c.feed_mm_s, 0.01, 500.0)?;
        chk.range("cut.spindle_rpm", c.spindle_rpm, 100.0, 100_000.0)?;
        chk.range("cut.chamfer_leg_mm", c.chamfer_leg_mm, 0.05, 10.0)?;
        chk.range_because(
            "cut.chamfer_min_mm",
            c.chamfer_min_mm,
            (0.0, c.chamfer_leg_mm),
            "up to cut.chamfer_leg_mm",
        )?;
        let t = &self.cutter;
        chk.range("cutter.diameter_mm", t.diameter_mm, 0.5, 50.0)?;
        chk.range("cutter.flutes", f64::from(t.flutes), 1.0, 12.0)?;
        chk.range("cutter.helix_deg", t.helix_deg, 0.0, 60.0)?;
        chk.range("cutter.runout_um", t.runout_um, 0.0, 100.0)?;
        chk.range("cutter.runout_phase_deg", t.runout_phase_deg, -360.0, 360.0)?;
        chk.range("cutter.flute_length_mm", t.flute_length_mm, 1.0, 100.0)?;
        if c.chamfer_leg_mm * 2.0 > t.diameter_mm {
            return Err(ProcessError::Inconsistent {
                origin: o.into(),
                key: "cut.chamfer_leg_mm".into(),
                message: format!(
                    "{} needs a cutter of at least twice that diameter (cutter.diameter_mm = {})",
                    c.chamfer_leg_mm, t.diameter_mm
                ),
            });
        }
        chk.range(
            "material.hardness_hb",
            self.material.hardness_hb,
            150.0,
            450.0,
        )?;
        let e = &self.empirical;
        chk.range("empirical.k_f", e.k_f, 0.0, 1.0e5)?;
        chk.range("empirical.exp_ae", e.exp_ae, 0.1, 2.0)?;
        chk.range("empirical.exp_fz", e.exp_fz, 0.1, 2.0)?;
        chk.range("empirical.exp_d", e.exp_d, 0.0, 2.0)?;
        chk.range("empirical.c_t", e.c_t, 0.0, 1.0)?;
        chk.range("empirical.c_n", e.c_n, 0.0, 1.0)?;
        chk.range("empirical.c_b", e.c_b, 0.0, 1.0)?;
        let norm = (e.c_t * e.c_t + e.c_n * e.c_n + e.c_b * e.c_b).sqrt();
        if (norm - 1.0).abs() > 0.01 {
            return Err(ProcessError::Inconsistent {
                origin: o.into(),
                key: "empirical.c_t, empirical.c_n, empirical.c_b".into(),
                message: format!(
                    "c_t² + c_n² + c_b² must be 1 within 0.01 (Eq. 11 is the resultant); \
                     got |c| = {norm:.4} from {}, {}, {}",
                    e.c_t, e.c_n, e.c_b
                ),
            });
        }
        let m = &self.mechanistic;
        chk.range("mechanistic.kc11_n_mm2", m.kc11_n_mm2, 0.0, 10_000.0)?;
        chk.range("mechanistic.mc", m.mc, 0.0, 0.9)?;
        chk.range("mechanistic.radial_ratio", m.radial_ratio, 0.0, 5.0)?;
        chk.range("mechanistic.axial_ratio", m.axial_ratio, 0.0, 5.0)?;
        chk.range("mechanistic.k_te_n_mm", m.k_te_n_mm, 0.0, 1000.0)?;
        chk.range("mechanistic.k_re_n_mm", m.k_re_n_mm, 0.0, 1000.0)?;
        chk.range("mechanistic.k_ae_n_mm", m.k_ae_n_mm, 0.0, 1000.0)?;
        chk.range(
            "mechanistic.slices",
            f64::from(m.slices),
            4.0,
            crate::law::MAX_SLICES as f64,
        )?;
        let k = &self.contact;
        chk.range("contact.k_edge_n_mm", k.k_edge_n_mm, 1.0, 1.0e6)?;
        chk.range(
            "contact.k_edge_per_width_n_mm2",
            k.k_edge_per_width_n_mm2,
            0.0,
            1.0e5,
        )?;
        chk.range("contact.c_edge_n_s_mm", k.c_edge_n_s_mm, 0.0, 1.0e3)?;
        chk.range("contact.mu", k.mu, 0.0, 2.0)?;
        chk.range("contact.v_reg_mm_s", k.v_reg_mm_s, 1.0e-4, 1.0e3)?;
        chk.range("contact.viscous_n_s_mm", k.viscous_n_s_mm, 0.0, 1.0e3)?;
        let s = &self.sensor;
        chk.range("sensor.rate_hz", s.rate_hz, 1.0, 100_000.0)?;
        chk.range("sensor.noise_force_n", s.noise_force_n, 0.0, 100.0)?;
        chk.range("sensor.noise_torque_nm", s.noise_torque_nm, 0.0, 10.0)?;
        chk.range("sensor.bias_force_n", s.bias_force_n, 0.0, 100.0)?;
        chk.range("sensor.bias_torque_nm", s.bias_torque_nm, 0.0, 10.0)?;
        chk.range(
            "sensor.drift_force_n_sqrt_s",
            s.drift_force_n_sqrt_s,
            0.0,
            10.0,
        )?;
        chk.range("sensor.resolution_force_n", s.resolution_force_n, 0.0, 10.0)?;
        chk.range(
            "sensor.resolution_torque_nm",
            s.resolution_torque_nm,
            0.0,
            1.0,
        )?;
        chk.range("sensor.delay_s", s.delay_s, 0.0, 1.0)?;
        chk.range_because(
            "sensor.jitter_s",
            s.jitter_s,
            (0.0, 0.99 / s.rate_hz),
            "below one sample period (1 / sensor.rate_hz), so that samples stay in order",
        )?;
        chk.range_because(
            "sensor.cutoff_hz",
            s.cutoff_hz,
            (0.0, s.rate_hz / 2.0),
            "up to sensor.rate_hz / 2",
        )?;
        self.cosim.validate(o)?;
        self.validate_together(o)
    }

    /// The checks of values that are each in range but do not fit together (called by
    /// [`ProcessConfig::validate`] once every value is known to be finite and in its range).
    fn validate_together(&self, o: &str) -> Result<(), ProcessError> {
        self.check_sensor_queue(o)?;
        self.check_hard_spots(o)?;
        self.check_grid(o)?;
        self.check_pass_time(o)?;
        self.check_cosim_engagement(o)?;
        Ok(())
    }

    /// The sensor holds the samples in flight (measured, not yet delivered) in a queue of
    /// [`SENSOR_QUEUE`]; a longer delay dropped samples without a word (a 1 s delay at 1 kHz
    /// delivered none at all).
    fn check_sensor_queue(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let s = &self.sensor;
        let in_flight_max = (SENSOR_QUEUE - 2) as f64;
        chk.range_because(
            "sensor.delay_s",
            s.delay_s,
            (0.0, in_flight_max / s.rate_hz - s.jitter_s),
            format!(
                "at most {in_flight_max} sample periods in flight with sensor.jitter_s = {} \
                 (sensor.rate_hz = {})",
                s.jitter_s, s.rate_hz
            ),
        )?;
        Ok(())
    }

    /// Overlapping hard spots multiply their factors: more than [`MAX_HARD_SPOTS_PER_LENGTH`]
    /// spots per spot length gives products of many factors (1000 spots of 1 m per metre at a
    /// factor of 3 gave forces of 1e277 N).
    fn check_hard_spots(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let r = &self.burr;
        let per_spot = r.hard_spot_rate_per_m * r.hard_spot_length_mm * 1e-3;
        if r.hard_spot_factor > 1.0 && per_spot > MAX_HARD_SPOTS_PER_LENGTH {
            chk.range_because(
                "burr.hard_spot_rate_per_m",
                r.hard_spot_rate_per_m,
                (
                    0.0,
                    MAX_HARD_SPOTS_PER_LENGTH / (r.hard_spot_length_mm * 1e-3),
                ),
                format!(
                    "at most {MAX_HARD_SPOTS_PER_LENGTH} spots per spot length \
                     (burr.hard_spot_length_mm = {}; overlapping spots multiply their factors)",
                    r.hard_spot_length_mm
                ),
            )?;
        }
        Ok(())
    }

    /// The removed-material record: the step reads it max(half chord, 1.5 cells) ahead of the
    /// cutter axis, which must stay within the cutter's reach (1.5 cells ≤ its radius), and a
    /// cell must resolve the fields the cut follows (at most half a correlation length).
    fn check_grid(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let mut grid_max = (
            self.cutter.diameter_mm / 3.0,
            "cutter.diameter_mm / 3".to_string(),
        );
        let mut tighter = |v: f64, why: &str| {
            if v < grid_max.0 {
                grid_max = (v, why.to_string());
            }
        };
        tighter(self.burr.corr_length_mm / 2.0, "burr.corr_length_mm / 2");
        if self.edge_error.sd_mm > 0.0 {
            tighter(
                self.edge_error.corr_length_mm / 2.0,
                "edge_error.corr_length_mm / 2",
            );
        }
        chk.range_because(
            "pass.grid_mm",
            self.pass.grid_mm,
            (0.01, grid_max.0.min(10.0)),
            format!(
                "a cell of the removed-material record at most {} = {} mm",
                grid_max.1, grid_max.0
            ),
        )?;
        Ok(())
    }

    /// The nominal pass must end within the simulator's time cap [`MAX_PASS_TIME_S`] (and the
    /// open-loop check within 1e8 steps of 1 ms): a 40 m pass at 0.01 mm/s took 4e9 steps.
    fn check_pass_time(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let length = self.pass.length_mm;
        chk.range_because(
            "cut.feed_mm_s",
            self.cut.feed_mm_s,
            ((length / MAX_PASS_TIME_S).max(0.01), 500.0),
            format!(
                "the pass of pass.length_mm = {length} mm must take at most {MAX_PASS_TIME_S} s"
            ),
        )?;
        Ok(())
    }

    /// The reduced (co-simulation) model's engagement must lie on the cutter.
    fn check_cosim_engagement(&self, o: &str) -> Result<(), ProcessError> {
        let chk = Checker::new(o);
        let (c, t) = (&self.cosim, &self.cutter);
        chk.range_because(
            "cosim.radial_depth_mm",
            c.radial_depth_mm,
            (0.0, t.diameter_mm.min(10.0)),
            format!(
                "a radial depth of cut at most the cutter's diameter (cutter.diameter_mm = {})",
                t.diameter_mm
            ),
        )?;
        chk.range_because(
            "cosim.axial_depth_mm",
            c.axial_depth_mm,
            (0.01, t.flute_length_mm.min(50.0)),
            format!(
                "an axial depth of cut at most the fluted length (cutter.flute_length_mm = {})",
                t.flute_length_mm
            ),
        )?;
        Ok(())
    }

    /// Serialize back to TOML (for `presets print`-style output).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}
