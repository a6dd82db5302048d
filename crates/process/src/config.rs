//! Typed configuration of the process model (one TOML file per rail preset).
//!
//! Units are in the key names (`_mm`, `_m`, `_deg`, `_n_mm` …) because people think in them;
//! the model converts to SI once, when it is built. Every section has defaults (the paper's
//! No. 9 blade and cell), so a user file only lists what differs. Unknown keys are errors.
//!
//! (Long because it is the whole rail file's schema, every section declared once, in the
//! file's order.)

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

railmill_core::params! {
    /// The switch blade's top edge along its arc length σ from the tip.
    ///
    /// Top width: a straight planing taper `w = taper_slope·σ` up to `taper_end_m`, then a
    /// quadratic (value and slope continuous at the taper end) up to `head_width_mm` at
    /// `head_start_m`, constant after. Defaults: the paper's Chinese No. 9 blade, taken as the
    /// 60 kg/m 1:18 blade data (1:193 taper to 27.4 mm at 5.277 m, 72.2 mm at 10.96 m) with all
    /// lengths scaled by 0.6 (assumption: a No. 9 blade is shorter; the paper gives no drawing).
    pub struct BladeConfig in "blade", ranges(p: ProcessConfig), error(ProcessError) {
        /// Slope of the planing taper.
        pub taper_slope_mm_per_m: f64 = 5.0 / 0.963 / 0.6, "mm/m", Range::Closed(0.1, 100.0);
        /// End of the straight taper along the blade.
        pub taper_end_m: f64 = 5.277 * 0.6, "m", Range::Closed(0.01, 40.0);
        /// Start of the full head width.
        pub head_start_m: f64 = 10.96 * 0.6, "m", Range::Closed(p.blade.taper_end_m, 40.0),
            because "from blade.taper_end_m";
        /// Top width of the full head.
        pub head_width_mm: f64 = 72.2, "mm", Range::Closed(1.0, 200.0)
            => BladeConfig::check_widths;
        /// Lowering below the stock-rail top: h(w) = lowering_amp·exp(−w/lowering_scale).
        pub lowering_amp_mm: f64 = 22.4, "mm", Range::Closed(0.0, 100.0);
        pub lowering_scale_mm: f64 = 9.4, "mm", Range::Closed(0.1, 1000.0);
        /// Included angle of the edge: linear in width from `angle_tip_deg` (w = 0) to
        /// `angle_head_deg` (w = head width).
        pub angle_tip_deg: f64 = 40.0, "deg", Range::Closed(10.0, 170.0);
        pub angle_head_deg: f64 = 100.0, "deg", Range::Closed(10.0, 170.0);
        /// Lean of the machined side face from vertical.
        pub side_lean_deg: f64 = 14.0, "deg", Range::Closed(-45.0, 45.0);
        /// Radius of the lead curve in plan (0 = straight). About 180 m for a No. 9 turnout
        /// (assumption).
        pub lead_radius_m: f64 = 180.0, "m", if p.blade.lead_radius_m != 0.0 {
            Range::Closed(10.0, 1.0e6)
        } else {
            Range::Any
        };
    }
}

impl BladeConfig {
    /// The width at the taper end must lie below the head width, and the quadratic zone
    /// between them must keep the width growing.
    fn check_widths(&self, c: &Checker, _: &ProcessConfig) -> Result<(), ProcessError> {
        let (b, o) = (self, c.origin());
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
        Ok(())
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

/// The milled pass: a stretch of the blade. Written by hand, not declared with `params!`:
/// its length and start have no default (a rail file must give them).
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

impl PassConfig {
    /// The ranges, then the named stretches: in order along the pass, each non-empty, none
    /// overlapping the one before it (a sample counts in one stretch only), names unique
    /// (reports key on them).
    fn check(&self, chk: &Checker) -> Result<(), ProcessError> {
        let (p, o) = (self, chk.origin());
        chk.range("pass.length_mm", p.length_mm, 1.0, 40_000.0)?;
        chk.range("pass.blade_start_mm", p.blade_start_mm, -1000.0, 40_000.0)?;
        chk.range("pass.grid_mm", p.grid_mm, 0.01, 10.0)?;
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
        Ok(())
    }
}

railmill_core::params! {
    /// Where the rail sits in the world frame.
    pub struct PlacementConfig in "placement", ranges(p: ProcessConfig), error(ProcessError) {
        /// World position of the blade tip's edge point at stock-rail-top height (σ = 0, h = 0), m.
        /// The rail runs along +x; the machined (gauge) side faces +y; the lead curve bends to −y.
        pub origin_m: [f64; 3] = [0.0, 0.0, 0.0], "m", Range::Closed(-1.0e3, 1.0e3);
        /// Which way the edge's cross-section faces the cutter: `bisector` (the blade upright,
        /// n the wedge bisector, tilted down into the corner) or `horizontal` (the section
        /// turned about the tangent so that n is horizontal, n = ẑ × t, +y for a pass along +x,
        /// and b = t × n = +z: a vertical cutter axis, the simulated cell's convention; t is the
        /// plan tangent, the lowering's slope (≤ 0.025, with a kink at the blade tip) is left out
        /// of the frame so that the tool's orientation does not jump there).
        pub normal: NormalConvention = NormalConvention::Bisector, "";
    }
}

/// See [`PlacementConfig::normal`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum NormalConvention {
    #[default]
    Bisector,
    Horizontal,
}

railmill_core::params! {
    /// The burr field along the edge and the hard spots. A bound is checked before the key it
    /// bounds (`order`), the file keeps the means first.
    pub struct BurrConfig in "burr", ranges(p: ProcessConfig),
        order(
            height_min_mm, height_max_mm, height_mean_mm, height_sd_mm,
            root_min_mm, root_max_mm, root_mean_mm, root_sd_mm,
            corr_length_mm, hard_spot_rate_per_m, hard_spot_length_mm, hard_spot_factor,
        ),
        error(ProcessError) {
        pub height_mean_mm: f64 = 0.2, "mm",
            Range::Closed(p.burr.height_min_mm, p.burr.height_max_mm),
            because "burr.height_min_mm ..= burr.height_max_mm";
        pub height_sd_mm: f64 = 0.3, "mm", Range::Closed(0.0, 5.0);
        pub height_min_mm: f64 = 0.1, "mm", Range::Closed(0.0, 5.0);
        pub height_max_mm: f64 = 1.0, "mm", Range::Closed(p.burr.height_min_mm, 5.0),
            because "from burr.height_min_mm";
        pub root_mean_mm: f64 = 1.2, "mm", Range::Closed(p.burr.root_min_mm, p.burr.root_max_mm),
            because "burr.root_min_mm ..= burr.root_max_mm";
        pub root_sd_mm: f64 = 0.4, "mm", Range::Closed(0.0, 5.0);
        pub root_min_mm: f64 = 0.1, "mm", Range::Closed(0.0, 5.0);
        pub root_max_mm: f64 = 2.0, "mm", Range::Closed(p.burr.root_min_mm, 5.0),
            because "from burr.root_min_mm";
        /// Correlation length of the (exponentially correlated) height and root fields.
        pub corr_length_mm: f64 = 15.0, "mm", Range::Closed(0.1, 10_000.0);
        /// Mean number of hard spots per metre (Poisson).
        pub hard_spot_rate_per_m: f64 = 5.0, "1/m", Range::Closed(0.0, 1000.0);
        /// Length of one hard spot (raised-cosine bump).
        pub hard_spot_length_mm: f64 = 15.0, "mm", Range::Closed(0.1, 1000.0);
        /// Peak factor on the cutting coefficients inside a hard spot (e.g. 370/280 HB).
        pub hard_spot_factor: f64 = 1.30, "", Range::Closed(1.0, 3.0);
    }
}

railmill_core::params! {
    /// Deviation of the real edge from the nominal (CAD) edge along the in-material normal: the
    /// rail's straightness and placement error as the nominal path sees it.
    pub struct EdgeErrorConfig in "edge_error", ranges(p: ProcessConfig), error(ProcessError) {
        /// SD of the stationary random part, mm.
        pub sd_mm: f64 = 0.15, "mm", Range::Closed(0.0, 2.0);
        /// Length scale of its correlation, mm.
        pub corr_length_mm: f64 = 40.0, "mm", Range::Closed(0.1, 100_000.0);
        /// Shape of the correlation: `exponential` (exp(−|Δs|/ℓ): a rough, nowhere differentiable
        /// path) or `smooth` (Matérn-3/2, (1 + |Δs|/ℓ)·exp(−|Δs|/ℓ): a once differentiable path,
        /// spectrum ∝ k⁻⁴ at short wavelengths, as a bent steel rail's line).
        pub kernel: FieldKernel = FieldKernel::Smooth, "";
        /// Deterministic part: the real edge's offset from the programmed path along n as knots
        /// `[s_mm, offset_mm]` (+ = toward the tool, more material), piecewise linear in the pass
        /// coordinate, held beyond the ends; added to the random part. The long-travel
        /// registration / straightness error of the rail on its fixture (empty = none).
        pub knots_mm: Vec<[f64; 2]> = Vec::new(), "mm" => |e: &Self, c: &Checker, _| {
            crate::profile::check_knots(c.origin(), "edge_error.knots_mm", &e.knots_mm, -10.0, 10.0)
        };
    }
}

/// See [`EdgeErrorConfig::kernel`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum FieldKernel {
    Exponential,
    #[default]
    Smooth,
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

railmill_core::params! {
    /// The nominal cut.
    pub struct CutConfig in "cut", ranges(p: ProcessConfig), error(ProcessError) {
        pub feed_mm_s: f64 = 5.0, "mm/s", Range::Closed(0.01, 500.0);
        pub spindle_rpm: f64 = 24000.0, "r/min", Range::Closed(100.0, 100_000.0);
        /// Chamfer leg along each face the nominal path cuts (standard: at least 1 mm × 45°).
        pub chamfer_leg_mm: f64 = 1.15, "mm", Range::Closed(0.05, 10.0);
        /// Smallest chamfer leg that is acceptable (for the overcut/undercut report).
        pub chamfer_min_mm: f64 = 1.0, "mm", Range::Closed(0.0, p.cut.chamfer_leg_mm),
            because "up to cut.chamfer_leg_mm";
        pub law: LawKind = LawKind::Mechanistic, "";
    }
}

railmill_core::params! {
    /// The cutter.
    pub struct CutterConfig in "cutter", ranges(p: ProcessConfig), error(ProcessError) {
        pub diameter_mm: f64 = 6.0, "mm", Range::Closed(0.5, 50.0);
        pub flutes: u32 = 4, "", Range::Closed(1.0, 12.0);
        pub helix_deg: f64 = 30.0, "deg", Range::Closed(0.0, 60.0);
        /// Radial run-out amplitude of the tooth tips.
        pub runout_um: f64 = 2.0, "µm", Range::Closed(0.0, 100.0);
        pub runout_phase_deg: f64 = 0.0, "deg", Range::Closed(-360.0, 360.0);
        /// Fluted length, centred on the tool point along the cutter axis.
        pub flute_length_mm: f64 = 16.0, "mm", Range::Closed(1.0, 100.0);
        pub mode: MillingMode = MillingMode::Up, "";
    }
}

railmill_core::params! {
    /// The rail steel.
    pub struct MaterialConfig in "material", ranges(p: ProcessConfig), error(ProcessError) {
        /// U71Mn or U75V (informative).
        pub grade: String = "U71Mn".into(), "";
        /// Brinell hardness (260–300 HB; head-hardened 340–390 HB). Cutting coefficients are
        /// given at 280 HB and scale with HB/280.
        pub hardness_hb: f64 = 280.0, "HB", Range::Closed(150.0, 450.0);
    }
}

railmill_core::params! {
    /// The paper's empirical law, Eq. 11, in its own units (N with mm inputs), with the split of
    /// Eq. 14 into tangential, normal and axial parts.
    pub struct EmpiricalConfig in "empirical", ranges(p: ProcessConfig), error(ProcessError) {
        /// Correction factor K_F of Eq. 11 (calibrated to the mechanistic law).
        pub k_f: f64 = 826.0, "", Range::Closed(0.0, 1.0e5);
        pub exp_ae: f64 = 0.88, "", Range::Closed(0.1, 2.0);
        pub exp_fz: f64 = 0.75, "", Range::Closed(0.1, 2.0);
        pub exp_d: f64 = 0.86, "", Range::Closed(0.0, 2.0);
        /// Shares of the resultant: tangential (C_t), normal (C_1 of Eq. 14), axial; the three
        /// must satisfy C_t² + C_n² + C_b² = 1 so that Eq. 11 is the resultant.
        pub c_t: f64 = 0.7034, "", Range::Closed(0.0, 1.0);
        pub c_n: f64 = 0.7094, "", Range::Closed(0.0, 1.0);
        pub c_b: f64 = 0.0454, "", Range::Closed(0.0, 1.0)
            => EmpiricalConfig::check_shares;
    }
}

impl EmpiricalConfig {
    /// C_t² + C_n² + C_b² = 1 within 0.01.
    fn check_shares(&self, c: &Checker, _: &ProcessConfig) -> Result<(), ProcessError> {
        let (e, o) = (self, c.origin());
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
        Ok(())
    }
}

railmill_core::params! {
    /// The mechanistic tooth-by-tooth law (Kienzle cutting term + edge terms).
    pub struct MechanisticConfig in "mechanistic", ranges(p: ProcessConfig), error(ProcessError) {
        /// Kienzle specific cutting force at h = 1 mm, b = 1 mm (rail steel ≈ 1700–1900 N/mm²).
        pub kc11_n_mm2: f64 = 1800.0, "N/mm²", Range::Closed(0.0, 10_000.0);
        pub mc: f64 = 0.24, "", Range::Closed(0.0, 0.9);
        /// Radial and axial cutting coefficients as ratios of the tangential one.
        pub radial_ratio: f64 = 0.45, "", Range::Closed(0.0, 5.0);
        pub axial_ratio: f64 = 0.3, "", Range::Closed(0.0, 5.0);
        /// Edge (rubbing/ploughing) coefficients per unit engaged edge length.
        pub k_te_n_mm: f64 = 34.0, "N/mm", Range::Closed(0.0, 1000.0);
        pub k_re_n_mm: f64 = 283.5, "N/mm", Range::Closed(0.0, 1000.0);
        pub k_ae_n_mm: f64 = 6.0, "N/mm", Range::Closed(0.0, 1000.0);
        /// Axial slices of the engagement (4–32).
        pub slices: u32 = 12, "", Range::Closed(4.0, crate::law::MAX_SLICES as f64);
    }
}

railmill_core::params! {
    /// Penalty contact between tool and edge, and friction.
    ///
    /// The edge (and the tool, spindle and sensor behind it) yields elastically by u under the
    /// normal force: k_edge·u + c_edge·u̇ = F_n. The cutter removes material only to its
    /// periphery minus u. k_edge grows with the top width (the thin tip is compliant).
    pub struct ContactConfig in "contact", ranges(p: ProcessConfig), error(ProcessError) {
        pub k_edge_n_mm: f64 = 300.0, "N/mm", Range::Closed(1.0, 1.0e6);
        pub k_edge_per_width_n_mm2: f64 = 20.0, "N/mm²", Range::Closed(0.0, 1.0e5);
        /// Thin-edge stiffness along the pass: a factor on k_edge as knots `[s_mm, factor]`,
        /// piecewise linear, held beyond the ends (empty = 1 everywhere). The width term above is
        /// the section's own growth; this is what the section model does not know (a tip that is
        /// not supported by the chairs, a clamp, a slender stretch). Its knots are checked
        /// with the edge error's, before the cut ([`ProcessConfig::validate`]).
        pub k_edge_factor: Vec<[f64; 2]> = Vec::new(), "";
        pub c_edge_n_s_mm: f64 = 0.05, "N·s/mm", Range::Closed(0.0, 1.0e3);
        /// Regularised Coulomb friction on the flank: μ·F_n·tanh(|v|/v_reg), plus viscous c_v·|v|.
        pub mu: f64 = 0.1, "", Range::Closed(0.0, 2.0);
        pub v_reg_mm_s: f64 = 0.5, "mm/s", Range::Closed(1.0e-4, 1.0e3);
        pub viscous_n_s_mm: f64 = 0.02, "N·s/mm", Range::Closed(0.0, 1.0e3);
    }
}

railmill_core::params! {
    /// The six-axis force/torque sensor.
    pub struct SensorConfig in "sensor", ranges(p: ProcessConfig), error(ProcessError) {
        pub rate_hz: f64 = 100.0, "Hz", Range::Closed(1.0, 100_000.0);
        pub noise_force_n: f64 = 0.2, "N", Range::Closed(0.0, 100.0);
        pub noise_torque_nm: f64 = 0.005, "N·m", Range::Closed(0.0, 10.0);
        /// SD of the random constant bias per axis (drawn once from the seed).
        pub bias_force_n: f64 = 0.5, "N", Range::Closed(0.0, 100.0);
        pub bias_torque_nm: f64 = 0.02, "N·m", Range::Closed(0.0, 10.0);
        /// Random-walk drift of the force bias, N/√s.
        pub drift_force_n_sqrt_s: f64 = 0.01, "N/√s", Range::Closed(0.0, 10.0);
        pub resolution_force_n: f64 = 0.025, "N", Range::Closed(0.0, 10.0);
        pub resolution_torque_nm: f64 = 0.000_5, "N·m", Range::Closed(0.0, 1.0);
        /// Transport delay from measurement to delivery.
        pub delay_s: f64 = 0.002, "s", Range::Closed(0.0, 1.0);
        /// Spread of the transport delay, s: each sample is delivered `delay_s + u·jitter_s` after
        /// it was measured, u uniform on [0, 1) and drawn per sample (a sample waits for the next
        /// fieldbus cycle, whose phase against the sensor's clock is random). Below one sample
        /// period, so that samples stay in order.
        pub jitter_s: f64 = 0.0, "s", Range::Closed(0.0, 0.99 / p.sensor.rate_hz),
            because "below one sample period (1 / sensor.rate_hz), so that samples stay in order";
        /// Anti-alias filter (2nd-order Butterworth) cut-off; 0 = none.
        pub cutoff_hz: f64 = 30.0, "Hz", Range::Closed(0.0, p.sensor.rate_hz / 2.0),
            because "up to sensor.rate_hz / 2";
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

    /// Every key against its declared range, section by section, then the checks that tie
    /// keys together; the first error is reported. Every message names the key, the value and
    /// the allowed range.
    pub fn validate(&self, o: &str) -> Result<(), ProcessError> {
        let c = Checker::new(o);
        self.blade.check(&c, self)?;
        self.pass.check(&c)?;
        self.placement.check(&c, self)?;
        self.burr.check(&c, self)?;
        self.edge_error.check(&c, self)?;
        let factor = &self.contact.k_edge_factor;
        crate::profile::check_knots(o, "contact.k_edge_factor", factor, 0.01, 100.0)?;
        self.cut.check(&c, self)?;
        self.cutter.check(&c, self)?;
        self.check_chamfer_fits(o)?;
        self.material.check(&c, self)?;
        self.empirical.check(&c, self)?;
        self.mechanistic.check(&c, self)?;
        self.contact.check(&c, self)?;
        self.sensor.check(&c, self)?;
        self.cosim.check(&c, self)?;
        self.validate_together(o)
    }

    /// The two chamfer legs fit on the cutter's diameter.
    fn check_chamfer_fits(&self, o: &str) -> Result<(), ProcessError> {
        let (c, t) = (&self.cut, &self.cutter);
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
        Ok(())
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
