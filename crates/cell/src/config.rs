//! The cell file (TOML): loop, real-time options, sensor driver, robot driver, controller,
//! recorder, watchdogs. Unknown keys and out-of-range values are errors naming the file,
//! the key and the allowed range.

use crate::cell::Watchdogs;
use crate::netft::NetFtConfig;
use crate::recorder::LogFormat;
use crate::rsi_driver::RsiConfig;
use crate::rt::RtOptions;
use serde::{Deserialize, Serialize};

/// Built-in cell presets (`presets/cell/*.toml`).
pub const PRESETS: &[(&str, &str)] = &[
    (
        "loopback-emulators",
        include_str!("../../../presets/cell/loopback-emulators.toml"),
    ),
    (
        "kuka-netft",
        include_str!("../../../presets/cell/kuka-netft.toml"),
    ),
];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    pub cell: CellSection,
    #[serde(default)]
    pub rt: RtOptions,
    pub sensor: SensorSection,
    pub robot: RobotSection,
    pub controller: ControllerSection,
    #[serde(default)]
    pub recorder: RecorderSection,
    #[serde(default)]
    pub watchdogs: Watchdogs,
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
    /// `hold`: hold the start posture (link bring-up). The paper's controllers run through
    /// railmill-control's ControlCycle (see docs/cell.md for its state).
    pub kind: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderSection {
    /// Log file; `None`: no log.
    pub path: Option<String>,
    /// `bin` or `csv` (default: from the file name).
    pub format: Option<LogFormat>,
    /// Hand the buffer to the OS every this many cycles (a crash loses at most one less).
    pub flush_every: u32,
}

impl Default for RecorderSection {
    fn default() -> Self {
        Self {
            path: None,
            format: None,
            flush_every: 100,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{origin}: {source}")]
    Toml {
        origin: String,
        source: toml::de::Error,
    },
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
        c.validate().map_err(|what| ConfigError::Range {
            origin: origin.into(),
            what,
        })?;
        Ok(c)
    }

    /// A preset name or a path to a TOML file. Returns the config and its text.
    pub fn load(name_or_path: &str) -> Result<(Self, String), ConfigError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Ok((
                Self::from_toml_str(text, &format!("preset {name_or_path}"))?,
                text.to_string(),
            ));
        }
        let p = std::path::Path::new(name_or_path);
        if p.exists() {
            let text =
                std::fs::read_to_string(p).map_err(|e| ConfigError::Io(name_or_path.into(), e))?;
            return Ok((Self::from_toml_str(&text, name_or_path)?, text));
        }
        Err(ConfigError::Unknown(
            name_or_path.into(),
            PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", "),
        ))
    }

    pub fn validate(&self) -> Result<(), String> {
        let p = self.cell.period_s;
        if !(p.is_finite() && (1e-4..=0.1).contains(&p)) {
            return Err(format!("cell.period_s = {p} outside 0.0001..=0.1"));
        }
        if let Some(s) = self.cell.max_seconds {
            if !(s.is_finite() && s > 0.0 && s <= 1e6) {
                return Err(format!("cell.max_seconds = {s} outside 0 < s ≤ 1e6"));
            }
        }
        if self.controller.kind != "hold" {
            return Err(format!(
                "controller.kind = {:?}: allowed \"hold\" (the paper's controllers need railmill-control's ControlCycle, not yet available to the cell)",
                self.controller.kind
            ));
        }
        if !(1..=100_000).contains(&self.recorder.flush_every) {
            return Err(format!(
                "recorder.flush_every = {} outside 1..=100000",
                self.recorder.flush_every
            ));
        }
        let RobotSection::Rsi(r) = &self.robot;
        if !(r.ipoc_tick_s.is_finite() && r.ipoc_tick_s > 0.0 && r.ipoc_tick_s <= 1.0) {
            return Err(format!(
                "robot.ipoc_tick_s = {} outside 0 < x ≤ 1",
                r.ipoc_tick_s
            ));
        }
        if !(r.max_step_rad > 0.0 && r.max_step_rad <= 0.1) {
            return Err(format!(
                "robot.max_step_rad = {} outside 0 < x ≤ 0.1",
                r.max_step_rad
            ));
        }
        if !(r.max_step_m > 0.0 && r.max_step_m <= 0.05) {
            return Err(format!(
                "robot.max_step_m = {} outside 0 < x ≤ 0.05",
                r.max_step_m
            ));
        }
        if let Some(prio) = self.rt.fifo_priority {
            if !(1..=99).contains(&prio) {
                return Err(format!("rt.fifo_priority = {prio} outside 1..=99"));
            }
        }
        self.watchdogs.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load() {
        for (n, _) in PRESETS {
            CellConfig::load(n).unwrap();
        }
    }

    #[test]
    fn errors_name_the_key() {
        let (_, text) = CellConfig::load("loopback-emulators").unwrap();
        let bad = text.replace("period_s = 0.004", "period_s = 5.0");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x.toml") && e.contains("cell.period_s = 5") && e.contains("0.0001..=0.1"),
            "{e}"
        );
        let bad = text.replace("[cell]", "[cell]\nbogus = 1");
        let e = CellConfig::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
        let bad = text.replace("kind = \"hold\"", "kind = \"fdafc\"");
        assert!(
            CellConfig::from_toml_str(&bad, "x.toml")
                .unwrap_err()
                .to_string()
                .contains("controller.kind")
        );
    }
}
