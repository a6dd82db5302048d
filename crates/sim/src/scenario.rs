//! Scenario files: everything one simulated run needs (robot, rail, burrs, cutter, spindle,
//! feed, sensor, controller, plant, segments, seed, duration), as TOML with serde types.
//!
//! Unknown keys are errors (`deny_unknown_fields`); every number is range-checked after
//! parsing and an out-of-range value names the file, the key, the value and the allowed range.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A built-in scenario: name, one-line description, TOML text.
pub struct Preset {
    pub name: &'static str,
    pub text: &'static str,
}

/// The scenario presets embedded in the binary (files under `presets/scenario/`).
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "paper-sim",
        text: include_str!("../../../presets/scenario/paper-sim.toml"),
    },
    Preset {
        name: "paper-experiment",
        text: include_str!("../../../presets/scenario/paper-experiment.toml"),
    },
    Preset {
        name: "full-blade",
        text: include_str!("../../../presets/scenario/full-blade.toml"),
    },
];

/// What can be wrong with a scenario.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    #[error("unknown scenario `{name}` (built-in: {known}; or give a .toml file)")]
    UnknownPreset { name: String, known: String },
    #[error("{origin}: cannot read: {message}")]
    Io { origin: String, message: String },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{origin}: `{key}` = {value} is out of range (allowed {range})")]
    Range {
        origin: String,
        key: String,
        value: String,
        range: String,
    },
    #[error("{origin}: `{key}`: {message}")]
    Invalid {
        origin: String,
        key: String,
        message: String,
    },
}

/// One simulated run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (the preset name for built-ins).
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// Seed of every random draw in the run (burr field, sensor noise).
    pub seed: u64,
    /// Cap on simulated time, s (the run also ends when the path is done).
    pub duration_s: f64,
    pub robot: RobotSection,
    pub rail: RailSection,
    pub process: ProcessSection,
    pub burrs: BurrSection,
    pub cutter: CutterSection,
    pub feed: FeedSection,
    pub sensor: SensorSection,
    pub control: ControlSection,
    pub plant: PlantSection,
    #[serde(default)]
    pub trace: TraceSection,
    /// Named evaluation segments along the machined length.
    pub segments: Vec<Segment>,
}

/// The robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// Robot preset name or file (railmill-robot `RobotModel::load`).
    pub model: String,
}

/// The workpiece edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RailSection {
    /// Rail-edge preset of railmill-process (`paper-sim`, `paper-experiment`, `full-blade`).
    pub edge: String,
    /// Machined length from the start of the edge, mm.
    pub length_mm: f64,
    /// Free-space approach before the edge begins, mm (the tool starts this far before it).
    pub approach_mm: f64,
    /// Engaged thin-edge thickness at the start of the machined length, as a fraction of
    /// `process.axial_depth_mm` (the blade tip is thin).
    pub tip_thickness_fraction: f64,
    /// Length over which the thin edge grows to its full thickness (and the included angle
    /// to its full value), mm.
    pub ramp_mm: f64,
    /// Where the real edge lies relative to the programmed path along n (+ = more material):
    /// the long-travel straightness/registration error, as knots `[s_mm, offset_mm]`,
    /// piecewise linear, held beyond the ends. Empty = the edge is where it was programmed.
    #[serde(default)]
    pub misalignment_mm: Vec<[f64; 2]>,
    /// The thin edge's normal stiffness grows from `process.normal_factor_tip` to full between
    /// these two places, mm (the edge thickens and its included angle opens).
    pub stiffening_from_mm: f64,
    pub stiffening_to_mm: f64,
    /// Where the real blade's profile features (thin-edge growth) lie along the rail relative
    /// to the program, mm (+ = later): the longitudinal registration error.
    pub registration_mm: f64,
}

/// The tool–rail interaction (the plant's process parameters; calibrated, see docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSection {
    /// Force law of railmill-process (`penalty` or `kienzle`).
    pub force_law: String,
    /// Penalty contact stiffness of the tool–rail contact, N/µm.
    pub contact_stiffness_n_per_um: f64,
    /// Contact damping, N·s/m.
    pub contact_damping_n_s_per_m: f64,
    /// Coulomb-like tangential coefficient (friction law of the co-simulation).
    pub friction: f64,
    /// Force-law correction factor K_F of Eq. 11.
    pub k_f: f64,
    /// Nominal radial depth of cut a_e (stock to remove beyond the burr), mm.
    pub radial_depth_mm: f64,
    /// Axial depth of cut a_p at the full thin-edge thickness, mm.
    pub axial_depth_mm: f64,
    /// Normal contact stiffness of the thin edge relative to the full edge (the weak thin
    /// edge with its small included angle yields more); grows to 1 over
    /// `rail.stiffening_from_mm ..= rail.stiffening_to_mm`.
    pub normal_factor_tip: f64,
}

/// The burr field along the edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BurrSection {
    /// Mean burr height, mm.
    pub mean_height_mm: f64,
    /// Standard deviation of the burr height, mm.
    pub sd_height_mm: f64,
    /// Correlation length of the burr field along the edge, mm.
    pub correlation_mm: f64,
}

/// Cutter and spindle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CutterSection {
    /// Cutter diameter, mm.
    pub diameter_mm: f64,
    /// Number of flutes Z'.
    pub flutes: u32,
    /// Spindle speed n, r/min.
    pub spindle_rpm: f64,
}

/// Feed along the edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedSection {
    /// Initial (nominal) feed speed V, mm/s.
    pub initial_mm_s: f64,
}

/// Force/torque sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSection {
    /// Sample rate, Hz (≤ the control rate; samples are held between).
    pub rate_hz: f64,
    /// White-noise SD per force axis, N.
    pub noise_sd_n: f64,
    /// Anti-alias low-pass of the sensor electronics, Hz.
    pub bandwidth_hz: f64,
}

/// Controller and control rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Default controller (`none`, `impedance`, `pi-admittance`, `fdafc-normal`, `fdafc`).
    pub controller: String,
    /// Controller parameter preset name or file (railmill-control).
    pub params: String,
}

/// The simulated arm: servo, compliance, integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Physics sub-steps per control period (fixed step = control period / sub-steps): the
    /// tool body, its contact and the sensor filter run at this step.
    pub substeps: u32,
    /// Arm-dynamics steps per control period (the 7-DOF forward dynamics with the servo);
    /// `substeps` must be a multiple of it.
    pub arm_substeps: u32,
    /// Joint-servo bandwidth (PD on top of RNEA feed-forward), Hz.
    pub servo_bandwidth_hz: f64,
    /// Joint-servo damping ratio.
    pub servo_damping_ratio: f64,
    /// Stiffness each joint's servo gives at the tool point, N/µm (K_p,i gets k·|J_i|² on top
    /// of M_ii ω²): the position loops of an industrial arm are stiff; the ~1 N/µm compliance
    /// at the tool is the structure's (`tool_stiffness_n_per_um`).
    pub servo_stiffness_n_per_um: f64,
    /// Tool-point compliance of the arm, as a Cartesian spring between the rigid-arm tool point
    /// and the tool, N/µm.
    pub tool_stiffness_n_per_um: f64,
    /// Modal mass of the tool on that spring, kg.
    pub tool_modal_mass_kg: f64,
    /// Damping ratio of the tool mode.
    pub tool_damping_ratio: f64,
}

/// Trace recording for CSV files and figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceSection {
    /// Trace rate, Hz (0 = no trace).
    pub rate_hz: f64,
}

impl Default for TraceSection {
    fn default() -> Self {
        Self { rate_hz: 100.0 }
    }
}

/// A named evaluation window along the machined length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
}

/// The controller names the scenario accepts (those of railmill-control's `ControllerKind`).
pub const CONTROLLERS: &[&str] = &[
    "none",
    "impedance",
    "pi-admittance",
    "fdafc-normal",
    "fdafc",
];

struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn range(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(ScenarioError::Range {
                origin: self.origin.to_string(),
                key: key.to_string(),
                value: format!("{v}"),
                range: format!("{lo} ..= {hi}"),
            })
        }
    }
    fn invalid(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin.to_string(),
            key: key.to_string(),
            message: message.into(),
        }
    }
}

impl Scenario {
    /// A built-in scenario by name.
    pub fn preset(name: &str) -> Result<Self, ScenarioError> {
        match PRESETS.iter().find(|p| p.name == name) {
            Some(p) => Self::from_toml_str(p.text, &format!("presets/scenario/{name}.toml")),
            None => Err(ScenarioError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS
                    .iter()
                    .map(|p| p.name)
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }

    /// A preset name, or a path to a `.toml` file.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if PRESETS.iter().any(|p| p.name == name_or_path) {
            return Self::preset(name_or_path);
        }
        if name_or_path.ends_with(".toml") || std::path::Path::new(name_or_path).exists() {
            let text = std::fs::read_to_string(name_or_path).map_err(|e| ScenarioError::Io {
                origin: name_or_path.to_string(),
                message: e.to_string(),
            })?;
            return Self::from_toml_str(&text, name_or_path);
        }
        Self::preset(name_or_path)
    }

    /// Parse and validate; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.validate(origin)?;
        Ok(s)
    }

    /// Parse from an already-edited TOML value (used by `sweep`).
    pub fn from_toml_value(value: toml::Value, origin: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = value
            .try_into()
            .map_err(|e: toml::de::Error| ScenarioError::Parse {
                origin: origin.to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
        s.validate(origin)?;
        Ok(s)
    }

    /// The scenario as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Range checks naming the key.
    pub fn validate(&self, origin: &str) -> Result<(), ScenarioError> {
        let c = Checker { origin };
        c.range("duration_s", self.duration_s, 0.01, 1.0e5)?;
        if self.robot.model.is_empty() {
            return Err(c.invalid("robot.model", "must name a robot preset or file"));
        }
        if self.rail.edge.is_empty() {
            return Err(c.invalid("rail.edge", "must name a rail-edge preset"));
        }
        c.range("rail.length_mm", self.rail.length_mm, 1.0, 1.0e5)?;
        c.range("rail.approach_mm", self.rail.approach_mm, 0.0, 100.0)?;
        c.range(
            "rail.tip_thickness_fraction",
            self.rail.tip_thickness_fraction,
            0.01,
            1.0,
        )?;
        c.range("rail.ramp_mm", self.rail.ramp_mm, 1.0, 1.0e5)?;
        let mut last = f64::NEG_INFINITY;
        for (i, [s, d]) in self.rail.misalignment_mm.iter().enumerate() {
            c.range(
                &format!("rail.misalignment_mm[{i}][0]"),
                *s,
                last.max(-1e5),
                1e5,
            )?;
            c.range(&format!("rail.misalignment_mm[{i}][1]"), *d, -10.0, 10.0)?;
            last = *s;
        }
        c.range(
            "rail.stiffening_from_mm",
            self.rail.stiffening_from_mm,
            0.0,
            1e5,
        )?;
        c.range(
            "rail.stiffening_to_mm",
            self.rail.stiffening_to_mm,
            self.rail.stiffening_from_mm + 1.0,
            1e5,
        )?;
        c.range(
            "rail.registration_mm",
            self.rail.registration_mm,
            -500.0,
            500.0,
        )?;
        let p = &self.process;
        if !["penalty", "kienzle"].contains(&p.force_law.as_str()) {
            return Err(c.invalid(
                "process.force_law",
                format!("`{}` is not one of penalty, kienzle", p.force_law),
            ));
        }
        c.range(
            "process.contact_stiffness_n_per_um",
            p.contact_stiffness_n_per_um,
            1e-4,
            1e3,
        )?;
        c.range(
            "process.contact_damping_n_s_per_m",
            p.contact_damping_n_s_per_m,
            0.0,
            1e6,
        )?;
        c.range("process.friction", p.friction, 0.0, 3.0)?;
        c.range("process.k_f", p.k_f, 1e-3, 1e3)?;
        c.range("process.radial_depth_mm", p.radial_depth_mm, 0.0, 10.0)?;
        c.range("process.axial_depth_mm", p.axial_depth_mm, 0.01, 50.0)?;
        c.range("process.normal_factor_tip", p.normal_factor_tip, 0.01, 1.0)?;
        let b = &self.burrs;
        c.range("burrs.mean_height_mm", b.mean_height_mm, 0.0, 5.0)?;
        c.range("burrs.sd_height_mm", b.sd_height_mm, 0.0, 5.0)?;
        c.range("burrs.correlation_mm", b.correlation_mm, 0.01, 1.0e4)?;
        c.range("cutter.diameter_mm", self.cutter.diameter_mm, 0.5, 100.0)?;
        c.range("cutter.flutes", self.cutter.flutes as f64, 1.0, 16.0)?;
        c.range(
            "cutter.spindle_rpm",
            self.cutter.spindle_rpm,
            100.0,
            100_000.0,
        )?;
        c.range("feed.initial_mm_s", self.feed.initial_mm_s, 0.01, 200.0)?;
        c.range("control.rate_hz", self.control.rate_hz, 50.0, 20_000.0)?;
        c.range(
            "sensor.rate_hz",
            self.sensor.rate_hz,
            1.0,
            self.control.rate_hz,
        )?;
        c.range("sensor.noise_sd_n", self.sensor.noise_sd_n, 0.0, 100.0)?;
        c.range("sensor.bandwidth_hz", self.sensor.bandwidth_hz, 1.0, 1.0e5)?;
        if !CONTROLLERS.contains(&self.control.controller.as_str()) {
            return Err(c.invalid(
                "control.controller",
                format!(
                    "`{}` is not one of {}",
                    self.control.controller,
                    CONTROLLERS.join(", ")
                ),
            ));
        }
        let pl = &self.plant;
        c.range("plant.substeps", pl.substeps as f64, 1.0, 1000.0)?;
        c.range(
            "plant.arm_substeps",
            pl.arm_substeps as f64,
            1.0,
            pl.substeps as f64,
        )?;
        if pl.substeps % pl.arm_substeps != 0 {
            return Err(c.invalid(
                "plant.arm_substeps",
                format!(
                    "{} does not divide plant.substeps = {}",
                    pl.arm_substeps, pl.substeps
                ),
            ));
        }
        c.range(
            "plant.servo_bandwidth_hz",
            pl.servo_bandwidth_hz,
            0.5,
            500.0,
        )?;
        c.range(
            "plant.servo_damping_ratio",
            pl.servo_damping_ratio,
            0.05,
            5.0,
        )?;
        c.range(
            "plant.tool_stiffness_n_per_um",
            pl.tool_stiffness_n_per_um,
            1e-3,
            1e3,
        )?;
        c.range("plant.tool_modal_mass_kg", pl.tool_modal_mass_kg, 1e-3, 1e3)?;
        c.range("plant.tool_damping_ratio", pl.tool_damping_ratio, 0.0, 5.0)?;
        // The fastest mode (tool on its spring against the contact) must be resolved by the
        // fixed step: ω·h < 0.5 keeps the semi-implicit integrator accurate, not just stable.
        let k = (pl.tool_stiffness_n_per_um + p.contact_stiffness_n_per_um) * 1e6;
        let omega = (k / pl.tool_modal_mass_kg).sqrt();
        let h = 1.0 / (self.control.rate_hz * pl.substeps as f64);
        if omega * h > 0.5 {
            return Err(c.invalid(
                "plant.substeps",
                format!(
                    "{} sub-steps give a step of {:.3e} s, too coarse for the tool mode \
                     ({:.0} Hz); need ω·h ≤ 0.5, i.e. at least {} sub-steps",
                    pl.substeps,
                    h,
                    omega / std::f64::consts::TAU,
                    (omega / (0.5 * self.control.rate_hz)).ceil()
                ),
            ));
        }
        c.range(
            "trace.rate_hz",
            self.trace.rate_hz,
            0.0,
            self.control.rate_hz,
        )?;
        if self.segments.is_empty() {
            return Err(c.invalid("segments", "at least one segment is needed"));
        }
        for (i, sg) in self.segments.iter().enumerate() {
            let key = format!("segments[{i}]");
            if sg.name.is_empty() {
                return Err(c.invalid(&format!("{key}.name"), "must not be empty"));
            }
            c.range(
                &format!("{key}.from_mm"),
                sg.from_mm,
                0.0,
                self.rail.length_mm,
            )?;
            c.range(
                &format!("{key}.to_mm"),
                sg.to_mm,
                sg.from_mm,
                self.rail.length_mm,
            )?;
            if sg.to_mm <= sg.from_mm {
                return Err(c.invalid(&format!("{key}.to_mm"), "must be greater than from_mm"));
            }
        }
        Ok(())
    }

    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control.rate_hz
    }

    /// Physics step, s.
    pub fn physics_dt(&self) -> f64 {
        self.control_dt() / self.plant.substeps as f64
    }

    /// Machining time at the nominal feed, s.
    pub fn nominal_time_s(&self) -> f64 {
        (self.rail.length_mm + self.rail.approach_mm) / self.feed.initial_mm_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_and_validate() {
        for p in PRESETS {
            let s = Scenario::preset(p.name).unwrap();
            assert_eq!(s.name, p.name);
        }
        let s = Scenario::preset("paper-sim").unwrap();
        assert_eq!(s.rail.length_mm, 2098.0);
        assert_eq!(s.feed.initial_mm_s, 5.0);
        assert_eq!(s.control.rate_hz, 1000.0);
        let names: Vec<_> = s
            .segments
            .iter()
            .map(|g| (g.name.as_str(), g.from_mm, g.to_mm))
            .collect();
        assert_eq!(
            names,
            vec![("A", 0.0, 60.0), ("B", 60.0, 250.0), ("C", 250.0, 2098.0)]
        );
        let e = Scenario::preset("paper-experiment").unwrap();
        assert_eq!(e.rail.length_mm, 1000.0);
        assert_eq!(e.sensor.rate_hz, 100.0);
        let names: Vec<_> = e.segments.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, vec!["X", "Y", "Z"]);
    }

    #[test]
    fn unknown_key_is_named() {
        let text = PRESETS[0].text.replace("[feed]", "[feed]\nspeed_mm_s = 3");
        let err = Scenario::from_toml_str(&text, "my.toml").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("my.toml") && msg.contains("speed_mm_s"),
            "{msg}"
        );
    }

    #[test]
    fn out_of_range_names_key_value_and_range() {
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.feed.initial_mm_s = -1.0;
        let err = s.validate("x.toml").unwrap_err();
        assert_eq!(
            err,
            ScenarioError::Range {
                origin: "x.toml".into(),
                key: "feed.initial_mm_s".into(),
                value: "-1".into(),
                range: "0.01 ..= 200".into()
            }
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.sensor.rate_hz = 5000.0;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("sensor.rate_hz")
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.control.controller = "pid".into();
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("control.controller")
        );
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.segments[1].to_mm = 5000.0;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("segments[1].to_mm")
        );
    }

    #[test]
    fn too_coarse_step_is_refused() {
        let mut s = Scenario::preset("paper-sim").unwrap();
        s.plant.substeps = 1;
        let msg = s.validate("x").unwrap_err().to_string();
        assert!(msg.contains("plant.substeps"), "{msg}");
    }

    #[test]
    fn unknown_preset_lists_known() {
        let msg = Scenario::load("nope").unwrap_err().to_string();
        assert!(msg.contains("paper-sim") && msg.contains("nope"), "{msg}");
    }

    #[test]
    fn round_trips_through_toml() {
        let s = Scenario::preset("paper-experiment").unwrap();
        let back = Scenario::from_toml_str(&s.to_toml_string(), "rt").unwrap();
        assert_eq!(s, back);
    }
}
