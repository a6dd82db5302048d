//! The cell assembled from its file, as a library call: from a cell file's `[controller]`
//! and `[rail]` to the controller that runs on the cell, with no simulator and no binary.
//!
//! [`CellRail::from_config`] reads `[rail] edge = …` (a rail preset of railmill-process or a
//! rail file), the robot model (`rail.robot`, default `paper-7dof`) and the controller
//! parameters (`controller.params`, default `paper`; `tuned` is the tuner's preset of the
//! named controller), lays the rail's co-simulation contact from the model's home tool point
//! `rail.approach_mm` ahead along world x (as the simulator lays it), moves it onto the
//! registered rail where `[rail.registration]` is given, and sets the cell's facts
//! ([`railmill_core::CellFacts`]: the cell's period and sensor period, the rail's cutter,
//! spindle speed and feed) on the parameters. [`CellRail::controller`] then builds the
//! control cycle at the robot's first reported posture.
//!
//! A cell file that names a simulator scenario (`[rail] scenario = …`) is resolved by whoever
//! has the simulator (the `railmill` binary) into [`RailParts`], and assembled by
//! [`CellRail::from_parts`], the same call the `edge` form ends in.

use std::sync::Arc;

use nalgebra::Vector3;
use railmill_control::{ControlCycle, ControlParams, ControllerKind};
use railmill_core::CellFacts;
use railmill_process::{CosimContact, ProcessConfig, RailPath};
use railmill_robot::{JointVec, Robot7, RobotWorkspace, forward_kinematics};

use crate::config::{CellConfig, SensorSection};
use crate::control_adapter::CycleController;
use crate::registration::{PlacedPath, register};

/// What can go wrong assembling a cell; each names the cell file's key.
#[derive(Debug, thiserror::Error)]
pub enum AssembleError {
    /// A key of the cell file: its name and what is wrong with it.
    #[error("{key}: {message}")]
    Key { key: String, message: String },
    /// The cell file names a simulator scenario, which this library does not resolve.
    #[error(
        "rail.scenario = {0:?} names a simulator scenario, which only the `railmill` binary resolves; name the rail instead: edge = \"paper-sim\" (a rail preset or a rail file, `railmill presets list`), with rail.robot and rail.approach_mm if not paper-7dof and 2 mm"
    )]
    Scenario(String),
    /// `[rail.registration]` does not fit the rail.
    #[error(transparent)]
    Registration(#[from] crate::registration::RegistrationError),
    /// The control cycle could not be built at the start posture.
    #[error("{context}: {message}")]
    Cycle { context: String, message: String },
}

fn key(key: &str, message: impl ToString) -> AssembleError {
    AssembleError::Key {
        key: key.to_string(),
        message: message.to_string(),
    }
}

/// A named evaluation segment along the edge, mm (edge arc length).
#[derive(Debug, Clone, PartialEq)]
pub struct RailSegment {
    pub name: String,
    pub from_mm: f64,
    pub to_mm: f64,
}

/// The resolved parts of a cell's rail: what [`CellRail::from_parts`] assembles.
pub struct RailParts {
    /// The robot model.
    pub model: Robot7,
    /// The rail's contact, laid in the robot's world frame.
    pub contact: Arc<CosimContact>,
    /// Free-space approach before the edge, m.
    pub approach: f64,
    /// Cutter radius, m.
    pub cutter_radius: f64,
    /// The controller parameters, before the cell's facts are set.
    pub params: ControlParams,
    /// The cell's facts.
    pub facts: CellFacts,
    /// Evaluation segments along the edge.
    pub segments: Vec<RailSegment>,
    /// How the rail is named in messages (`rail.edge "paper-sim"`).
    pub named: String,
}

/// A cell's rail and controller settings, built once before any link is opened.
pub struct CellRail {
    /// The controller the cell file names.
    pub kind: ControllerKind,
    /// The robot model.
    pub model: Robot7,
    /// The controller's path, on the registered rail where `[rail.registration]` is given.
    pub path: PlacedPath<RailPath>,
    /// Controller parameters with the cell's facts set (before the stale-sensor handover of
    /// [`CellRail::controller`]).
    pub params: ControlParams,
    /// The cell's facts.
    pub facts: CellFacts,
    /// Free-space approach before the edge, m (s_edge = s_path − approach).
    pub approach: f64,
    /// Cutter radius, m.
    pub cutter_radius: f64,
    /// Evaluation segments along the edge.
    pub segments: Vec<RailSegment>,
    /// How the rail is named in messages.
    pub named: String,
}

/// Default robot model of a `[rail] edge` cell.
pub const DEFAULT_ROBOT: &str = "paper-7dof";
/// Default free-space approach of a `[rail] edge` cell, mm (the scenarios').
pub const DEFAULT_APPROACH_MM: f64 = 2.0;
/// Default controller parameters of a `[rail] edge` cell.
pub const DEFAULT_PARAMS: &str = "paper";

impl CellRail {
    /// The cell file's rail, or `None` for the `hold` controller (which needs none). A
    /// `[rail] scenario` file is refused with [`AssembleError::Scenario`].
    pub fn from_config(cfg: &CellConfig) -> Result<Option<Self>, AssembleError> {
        let Some(kind) = cfg
            .controller
            .control_kind()
            .map_err(|e| key("controller.kind", e))?
        else {
            return Ok(None);
        };
        let rail = cfg.rail.as_ref().ok_or_else(|| {
            key(
                "rail",
                "the cell file has no [rail] section (edge = \"paper-sim\" or a rail file)",
            )
        })?;
        let edge = match (&rail.edge, &rail.scenario) {
            (Some(e), _) => e,
            (None, Some(sc)) => return Err(AssembleError::Scenario(sc.clone())),
            (None, None) => return Err(key("rail.edge", "missing (a rail preset or a rail file)")),
        };
        let process = ProcessConfig::load(edge).map_err(|e| key("rail.edge", e))?;
        let robot = rail.robot.as_deref().unwrap_or(DEFAULT_ROBOT);
        let model = Robot7::load(robot).map_err(|e| key("rail.robot", e))?;
        let approach = rail.approach_mm.unwrap_or(DEFAULT_APPROACH_MM) * 1e-3;
        let mut ws = RobotWorkspace::new(&model);
        let home = forward_kinematics(&model, &mut ws, &model.home());
        let start = home.translation.vector + Vector3::x() * approach;
        let cutter_radius = process.cutter.diameter_mm * 0.5e-3;
        let segments = process
            .pass
            .segments
            .iter()
            .map(|g| RailSegment {
                name: g.name.clone(),
                from_mm: g.from_mm,
                to_mm: g.to_mm,
            })
            .collect();
        let facts = CellFacts {
            control_period_s: cfg.cell.period_s,
            sensor_period_s: cfg.cell.sensor_period_s.unwrap_or(cfg.cell.period_s),
            flutes: process.cutter.flutes,
            spindle_rpm: process.cut.spindle_rpm,
            feed_mm_s: process.cut.feed_mm_s,
        };
        let contact =
            Arc::new(CosimContact::placed_at(process, start).map_err(|e| key("rail.edge", e))?);
        let params_name = match cfg.controller.params.as_deref() {
            None => DEFAULT_PARAMS.to_string(),
            Some("tuned") => format!("tuned-{}", kind.name()),
            Some(p) => p.to_string(),
        };
        let params = ControlParams::load(&params_name).map_err(|e| key("controller.params", e))?;
        let parts = RailParts {
            model,
            contact,
            approach,
            cutter_radius,
            params,
            facts,
            segments,
            named: format!("rail.edge {edge:?}"),
        };
        Self::from_parts(cfg, kind, parts).map(Some)
    }

    /// Assembles resolved parts: the path (registered where `[rail.registration]` is given)
    /// and the parameters with the cell's facts set, validated.
    pub fn from_parts(
        cfg: &CellConfig,
        kind: ControllerKind,
        parts: RailParts,
    ) -> Result<Self, AssembleError> {
        let RailParts {
            model,
            contact,
            approach,
            cutter_radius,
            mut params,
            facts,
            segments,
            named,
        } = parts;
        params.set_cell_facts(&facts);
        params
            .validate(&format!(
                "controller parameters with the cell's facts ({named})"
            ))
            .map_err(|e| key("controller.params", e))?;
        let path = RailPath::new(contact, approach);
        let reg = cfg.rail.as_ref().and_then(|r| r.registration.as_ref());
        let path = match reg {
            None => PlacedPath::unplaced(path),
            Some(reg) => {
                let m = register(&path, approach, reg)?;
                PlacedPath::placed(path, m)
            }
        };
        Ok(Self {
            kind,
            model,
            path,
            params,
            facts,
            approach,
            cutter_radius,
            segments,
            named,
        })
    }

    /// The control cycle of the cell's controller over its path at the posture `q0`, with the
    /// cell's parameters (the stale-sensor latch handed to the cell's watchdog, see
    /// [`hand_staleness_to_the_cell`]), and the note of what that handover changed.
    pub fn controller(
        &self,
        cfg: &CellConfig,
        q0: &JointVec<7>,
    ) -> Result<(CycleController<7, PlacedPath<RailPath>>, Option<String>), AssembleError> {
        let mut params = self.params.clone();
        let note = hand_staleness_to_the_cell(cfg, &mut params);
        let cycle = ControlCycle::new(&self.model, &params, self.kind, self.path.clone(), q0)
            .map_err(|e| {
                let laid = if self.path.placement().is_some() {
                    "is laid on the registered rail, [rail.registration]"
                } else {
                    "starts at the model's home tool point"
                };
                AssembleError::Cycle {
                    context: format!(
                        "building the {} control cycle at the robot's start posture (the path of {} {laid})",
                        self.kind, self.named
                    ),
                    message: e.to_string(),
                }
            })?;
        Ok((CycleController::new(cycle, &self.model), note))
    }
}

/// In a cell with a sensor, the cell's watchdog owns the stale-sensor reaction (hold the
/// feed, ramp, retract, and resume when samples return: [`crate::cell`]). The control cycle's
/// own monitor latches `StaleRetract` for good after `safety.stale_periods` sensor periods
/// without a sample (5 ms in the `paper` preset at 1 kHz), well before the cell's watchdog
/// (`watchdogs.sensor_stale_periods` loop cycles) acts, so a short outage would end the pass
/// instead of being held and resumed. The controller is not called while the cell holds, so
/// moving its latch just past the cell's window leaves it as the backstop it is for embedded
/// use. Returns the note the run prints when it moved it.
pub fn hand_staleness_to_the_cell(cfg: &CellConfig, params: &mut ControlParams) -> Option<String> {
    if matches!(cfg.sensor, SensorSection::None) {
        return None;
    }
    let window = f64::from(cfg.watchdogs.sensor_stale_periods + 1) * cfg.cell.period_s;
    let sp = params.loop_.sensor_period_s;
    let have = params.safety.stale_periods;
    if f64::from(have) * sp > window {
        return None;
    }
    // one more loop period of margin on top of the window
    let need = ((window + cfg.cell.period_s) / sp).ceil() as u32;
    params.safety.stale_periods = need;
    Some(format!(
        "controller safety.stale_periods raised from {have} to {need} sensor periods ({:.1} ms): the cell's watchdog (watchdogs.sensor_stale_periods = {} cycles, {:.1} ms) owns the stale-sensor reaction",
        f64::from(need) * sp * 1e3,
        cfg.watchdogs.sensor_stale_periods,
        window * 1e3
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use railmill_core::TaskPath;

    /// The loopback-emulators preset with its rail named as a rail file names it.
    fn loopback_on_edge(edge_lines: &str) -> CellConfig {
        let text = crate::config::PRESETS.get("loopback-emulators").unwrap();
        let i = text.find("[rail]").unwrap();
        let j = i + text[i..].find("\n[recorder]").unwrap();
        let text = format!("{}[rail]\n{edge_lines}\n{}", &text[..i], &text[j..]);
        CellConfig::from_toml_str(&text, "loopback-emulators on a rail file").unwrap()
    }

    #[test]
    fn a_cell_is_built_from_the_loopback_preset_on_a_rail_without_the_binary() {
        let cfg = loopback_on_edge("edge = \"paper-sim\"");
        let rail = CellRail::from_config(&cfg)
            .unwrap()
            .expect("fdafc needs a rail");
        assert_eq!(rail.kind, ControllerKind::Fdafc);
        // the cell's facts: its period, the rail's cutter and cut
        let rail_cfg = ProcessConfig::load("paper-sim").unwrap();
        assert_eq!(rail.params.loop_.dt_s, 0.004);
        assert_eq!(rail.params.loop_.sensor_period_s, 0.004);
        assert_eq!(rail.params.tangential.flutes, rail_cfg.cutter.flutes);
        assert_eq!(rail.params.tangential.spindle_rpm, rail_cfg.cut.spindle_rpm);
        assert_eq!(
            rail.params.tangential.feed_nominal_mm_s,
            rail_cfg.cut.feed_mm_s
        );
        // the path: the rail's pass after 2 mm of approach, from the home tool point
        let len = rail_cfg.pass.length_mm * 1e-3 + 2e-3;
        assert!(
            (rail.path.length() - len).abs() < 1e-9,
            "{}",
            rail.path.length()
        );
        let mut ws = RobotWorkspace::new(&rail.model);
        let home = forward_kinematics(&rail.model, &mut ws, &rail.model.home());
        assert!((rail.path.sample(0.0).p - home.translation.vector).norm() < 1e-5);
        assert_eq!(rail.segments.len(), rail_cfg.pass.segments.len());
        // the controller at home, with the stale-sensor latch handed to the cell's watchdog
        let (ctrl, note) = rail.controller(&cfg, &rail.model.home()).unwrap();
        assert!(note.unwrap().contains("safety.stale_periods raised"));
        assert_eq!(ctrl.cycle.path().length(), rail.path.length());
    }

    #[test]
    fn a_scenario_rail_is_refused_with_what_to_write() {
        let cfg = loopback_on_edge("scenario = \"paper-sim\"");
        let e = CellRail::from_config(&cfg).err().unwrap().to_string();
        assert!(e.contains("edge = \"paper-sim\""), "{e}");
    }

    #[test]
    fn a_bad_rail_names_the_key() {
        let cfg = loopback_on_edge("edge = \"no-such-rail\"");
        let e = CellRail::from_config(&cfg).err().unwrap().to_string();
        assert!(e.starts_with("rail.edge: "), "{e}");
        let cfg = loopback_on_edge("edge = \"paper-sim\"\nrobot = \"no-such-robot\"");
        let e = CellRail::from_config(&cfg).err().unwrap().to_string();
        assert!(e.starts_with("rail.robot: "), "{e}");
    }
}
