//! The cell file (TOML): loop, real-time options, sensor driver, robot driver, controller,
//! recorder, watchdogs. Unknown keys and out-of-range values are errors naming the file,
//! the key and the allowed range.

use crate::cell::Watchdogs;
use crate::netft::NetFtConfig;
use crate::recorder::LogFormat;
use crate::rsi_driver::RsiConfig;
use crate::rt::RtOptions;
use railmill_control::ControllerKind;
use railmill_core::spec::{Checker, Presets, Range, SpecError};
use serde::{Deserialize, Serialize};

/// Built-in cell presets (`presets/cell/*.toml`).
pub const PRESETS: Presets = Presets {
    kind: "cell",
    ext: "toml",
    list: &[
        (
            "loopback-emulators",
            include_str!("../../../presets/cell/loopback-emulators.toml"),
        ),
        (
            "kuka-netft",
            include_str!("../../../presets/cell/kuka-netft.toml"),
        ),
    ],
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    pub cell: CellSection,
    #[serde(default)]
    pub rt: RtOptions,
    pub sensor: SensorSection,
    pub robot: RobotSection,
    pub controller: ControllerSection,
    /// The rail the controller machines (required by every controller but `hold`).
    #[serde(default)]
    pub rail: Option<RailSection>,
    #[serde(default)]
    pub recorder: RecorderSection,
    #[serde(default)]
    pub watchdogs: Watchdogs,
    /// Written by `railmill run` into the log's copy of the cell file: the joint posture the
    /// controller was built at (replay rebuilds it there). Not for cell files people write.
    #[serde(default)]
    pub start: Option<StartSection>,
}

/// `[start]` of a log's cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSection {
    /// Joint positions, m (linear track) and rad.
    pub q0: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    pub name: String,
    /// Control period, s (the dt the controller gets; for a robot-clocked link the robot's
    /// interpolation cycle, e.g. 0.004 for RSI).
    pub period_s: f64,
    /// Stop after this long (None: until the path is done or SIGINT/SIGTERM).
    #[serde(default)]
    pub max_seconds: Option<f64>,
    /// Period of the force/torque sensor's samples, s (a cell fact the controller counts
    /// staleness in). Default: the control period (the loop polls the newest sample once a
    /// cycle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_period_s: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "driver", rename_all = "lowercase")]
pub enum SensorSection {
    /// ATI Net F/T over RDT.
    Netft(NetFtConfig),
    /// No sensor (bring-up of the robot link only; the sensor watchdog is disabled).
    None,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "driver", rename_all = "lowercase")]
pub enum RobotSection {
    /// KUKA RSI.
    Rsi(RsiConfig),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// `fdafc` (default), `fdafc-normal`, `pi-admittance`, `impedance`, `none` — the
    /// controllers of railmill-control, run by its `ControlCycle` — or `hold` (hold the start
    /// posture: link bring-up, no rail needed).
    #[serde(default = "default_kind")]
    pub kind: String,
    /// Controller parameters: a preset name of railmill-control (`paper`) or a TOML file.
    /// Default: `paper`; `tuned` is the tuner's preset of the named controller. The cell's
    /// facts (period, sensor period, cutter, feed) are set from the cell and its rail; no
    /// gain is touched.
    #[serde(default)]
    pub params: Option<String>,
}

fn default_kind() -> String {
    "fdafc".into()
}

impl RailSection {
    /// `edge` names the rail; `scenario` is refused with what to write instead.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(sc) = &self.scenario {
            return Err(crate::assemble::scenario_refusal(sc));
        }
        if self.edge.is_none() {
            return Err("[rail] names no rail: write edge = \"paper-sim-cosim\" (a rail preset or a rail file)".into());
        }
        Ok(())
    }
}

impl ControllerSection {
    /// The railmill-control controller, or `None` for `hold`.
    pub fn control_kind(&self) -> Result<Option<ControllerKind>, String> {
        if self.kind == "hold" {
            return Ok(None);
        }
        self.kind.parse().map(Some).map_err(|_| {
            let names: Vec<_> = ControllerKind::ALL.iter().map(|k| k.name()).collect();
            format!(
                "controller.kind = {:?}: allowed {}, hold",
                self.kind,
                names.join(", ")
            )
        })
    }
}

/// `[rail]`: what is machined. `edge` names a rail (railmill-process: a rail preset such as
/// `paper-sim`, `paper-experiment`, `full-blade`, or a rail TOML file), which
/// [`crate::assemble::CellRail::from_config`] builds the controller's path from with no
/// simulator; the scenarios' calibrated contacts are the rail presets `paper-sim-cosim` and
/// `paper-experiment-cosim`. A cell does not name a simulator scenario: `scenario` is read
/// only to refuse it with what to write instead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RailSection {
    /// The rail: a rail preset name or a rail TOML file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<String>,
    /// Refused: a cell names its rail (`edge`), not a simulator scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// With `edge`: the robot model (a preset name or a `.toml`/`.urdf` file), default
    /// `paper-7dof`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// With `edge`: free-space approach before the edge, mm, 0..=100 (default 2, as the
    /// scenarios'): the path starts this far before the edge at the model's home tool point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach_mm: Option<f64>,
    /// Where the real edge lies: two touched-off points in the robot's world frame (see
    /// [`crate::registration`]). Absent: the path is laid as programmed (the simulator's
    /// placement: from the robot model's home tool point along world x).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub registration: Option<crate::registration::Registration>,
}

railmill_core::params! {
    /// `[recorder]`: the log the loop writes.
    pub struct RecorderSection in "recorder", ranges(p: CellConfig) {
        /// Log file; `None`: no log.
        pub path: Option<String> = None, "";
        /// `bin` or `csv` (default: from the file name).
        pub format: Option<LogFormat> = None, "";
        /// The writer thread hands rows to the OS in batches of this many.
        pub flush_every: u32 = 100, "", Range::Closed(1.0, 100_000.0);
        /// ... and writes whatever rows are waiting once this many ms have passed since its last
        /// write, so that a crash loses at most about this long of the log (1..=1000).
        pub flush_ms: u32 = crate::recorder::DEFAULT_FLUSH_INTERVAL.as_millis() as u32, "ms",
            Range::Closed(1.0, 1000.0);
        /// Rows the ring between the loop and the writer holds: the hard bound on the rows a
        /// crash loses (default: 4 × flush_every, 256..=16384).
        pub ring_rows: Option<u32> = None, "",
            Range::Closed(p.recorder.flush_every.saturating_mul(2).into(), 1e6),
            because "at least 2 × flush_every";
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{origin}: {source}")]
    Toml {
        origin: String,
        source: toml::de::Error,
    },
    /// A value outside its range.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// Any other inconsistency: what is wrong, naming the key.
    #[error("{origin}: {what}")]
    Range { origin: String, what: String },
    #[error("cell {0:?}: not a file and not a preset (presets: {1})")]
    Unknown(String, String),
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
}

impl CellConfig {
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let c: CellConfig = toml::from_str(text).map_err(|source| ConfigError::Toml {
            origin: origin.into(),
            source,
        })?;
        c.validate(origin)?;
        Ok(c)
    }

    /// A preset name or a path to a TOML file (railmill-core's one rule,
    /// [`railmill_core::spec::load_named_or_file`]). Returns the config and its text.
    pub fn load(name_or_path: &str) -> Result<(Self, String), ConfigError> {
        use railmill_core::spec::Loaded;
        match PRESETS.load(name_or_path) {
            Ok(Loaded::Preset(n, text)) => Ok((
                Self::from_toml_str(text, &format!("preset {n}"))?,
                text.to_string(),
            )),
            Ok(Loaded::File(text)) => Ok((Self::from_toml_str(&text, name_or_path)?, text)),
            Err(e) if e.source.kind() == std::io::ErrorKind::NotFound => {
                Err(ConfigError::Unknown(e.name, e.presets))
            }
            Err(e) => Err(ConfigError::Io(e.name, e.source)),
        }
    }

    /// Checks the values against their ranges; errors name `origin`, the key, the value and
    /// the allowed range (railmill-core's [`SpecError`] for a value outside its range).
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let c = Checker::new(origin);
        let other = |what: String| ConfigError::Range {
            origin: origin.into(),
            what,
        };
        let p = self.cell.period_s;
        c.range("cell.period_s", p, 1e-4, 0.1)?;
        if let Some(s) = self.cell.max_seconds {
            c.check("cell.max_seconds", s, Range::AboveTo(0.0, 1e6))?;
        }
        if self.controller.control_kind().map_err(other)?.is_some() && self.rail.is_none() {
            return Err(other(format!(
                "controller.kind = {:?} needs a [rail] section (edge = \"paper-sim\": a rail preset or a rail file); only \"hold\" runs without one",
                self.controller.kind
            )));
        }
        if let Some(r) = &self.rail {
            r.validate().map_err(other)?;
            if let Some(a) = r.approach_mm {
                c.range("rail.approach_mm", a, 0.0, 100.0)?;
            }
        }
        if let Some(sp) = self.cell.sensor_period_s {
            c.range("cell.sensor_period_s", sp, 1e-4, 1.0)?;
        }
        self.recorder.check(&c, self)?;
        let RobotSection::Rsi(r) = &self.robot;
        c.check("robot.ipoc_tick_s", r.ipoc_tick_s, Range::AboveTo(0.0, 1.0))?;
        c.check(
            "robot.max_step_rad",
            r.max_step_rad,
            Range::AboveTo(0.0, 0.1),
        )?;
        c.check("robot.max_step_m", r.max_step_m, Range::AboveTo(0.0, 0.05))?;
        self.rt.validate(&c, p)?;
        self.watchdogs.validate(&c)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load() {
        for (n, _) in PRESETS.list {
            CellConfig::load(n).unwrap();
        }
    }

    #[test]
    fn errors_name_the_key() {
        let (_, text) = CellConfig::load("loopback-emulators").unwrap();
        let bad = text.replace("period_s = 0.004", "period_s = 5.0");
        match CellConfig::from_toml_str(&bad, "x.toml").unwrap_err() {
            ConfigError::Spec(e) => {
                assert_eq!(
                    (&*e.origin, &*e.key, &*e.value, &*e.range),
                    ("x.toml", "cell.period_s", "5", "0.0001..=0.1")
                );
                assert_eq!(
                    e.to_string(),
                    "x.toml: cell.period_s = 5 outside 0.0001..=0.1"
                );
            }
            other => panic!("not a range error: {other}"),
        }
        let bad = text.replace("flush_every = 100", "flush_every = 0");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "x.toml: recorder.flush_every = 0 outside 1..=100000");
        let bad = text.replace("[cell]", "[cell]\nbogus = 1");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
        let bad = text.replace("kind = \"fdafc\"", "kind = \"pid\"");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("controller.kind = \"pid\"") && e.contains("fdafc-normal"),
            "{e}"
        );
        let i = text.find("[rail]").unwrap();
        let j = i + text[i..].find("\n[recorder]").unwrap();
        let bad = format!("{}{}", &text[..i], &text[j..]);
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs a [rail] section"), "{e}");
        let hold = bad.replace("kind = \"fdafc\"", "kind = \"hold\"");
        CellConfig::from_toml_str(&hold, "x.toml").unwrap();
        // the real-time keys: a spin margin longer than the period, a CPU not on this machine
        let bad = text.replace("spin_margin_us = 150", "spin_margin_us = 5000");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.toml") && e.contains("rt.spin_margin_us = 5000") && e.contains("4000 µs"),
            "{e}"
        );
        let bad = text.replace("# cpu = 1", "cpu = 4096");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rt.cpu = 4096 outside") && e.contains("no such CPU"),
            "{e}"
        );
        let bad = text.replace("wait = \"hybrid\"", "wait = \"busy\"");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("busy") && e.contains("hybrid"), "{e}");
        let (c, _) = CellConfig::load("loopback-emulators").unwrap();
        assert_eq!(
            c.rt.wait,
            crate::rt::WaitStrategy::Hybrid,
            "hybrid is the default"
        );
    }
}
