//! The cell assembled from its file, as a library call: from a cell file's `[controller]`
//! and `[rail]` to the controller that runs on the cell, with no simulator and no binary.
//!
//! [`CellRail::from_config`] reads `[rail] edge = …` (a rail preset of railmill-process or a
//! rail file; the scenarios' calibrated contacts are the presets `paper-sim-cosim` and
//! `paper-experiment-cosim`), the robot model (`rail.robot`, default `paper-7dof`) and the
//! controller parameters (`controller.params`, default `paper`; `tuned` is the tuner's preset
//! of the named controller), lays the rail's co-simulation contact from the model's home tool
//! point `rail.approach_mm` ahead along world x (as the simulator lays it), moves it onto the
//! registered rail where `[rail.registration]` is given, and sets the cell's facts
//! ([`railmill_core::CellFacts`]: the cell's period and sensor period, the rail's cutter,
//! spindle speed and feed, and, with a sensor, the watchdog's stale-sensor window) on the
//! parameters. [`CellRail::controller`] then builds the control cycle at the robot's first
//! reported posture.

use std::sync::Arc;

use nalgebra::Vector3;
use railmill_control::{ControlCycle, ControlParams, ControllerKind};
use railmill_core::CellFacts;
use railmill_process::{CosimContact, ProcessConfig, RailPath};
use railmill_robot::{JointVec, Robot7, RobotWorkspace, forward_kinematics};

use crate::config::{CellConfig, SensorSection};
use crate::registration::{PlacedPath, register};

/// What can go wrong assembling a cell; each names the cell file's key.
#[derive(Debug, thiserror::Error)]
pub enum AssembleError {
    /// A key of the cell file: its name and what is wrong with it.
    #[error("{key}: {message}")]
    Key { key: String, message: String },
    /// The cell file names a simulator scenario: a cell names its rail.
    #[error("{}", scenario_refusal(.0))]
    Scenario(String),
    /// `[rail.registration]` does not fit the rail.
    #[error(transparent)]
    Registration(#[from] crate::registration::RegistrationError),
    /// The control cycle could not be built at the start posture.
    #[error("{context}: {message}")]
    Cycle { context: String, message: String },
}

/// What a cell file that names a simulator scenario (`[rail] scenario = …`) is told.
pub fn scenario_refusal(scenario: &str) -> String {
    format!(
        "rail.scenario = {scenario:?} names a simulator scenario; a cell names its rail: edge = \"{scenario}-cosim\" is the scenario's calibrated contact (a rail preset or a rail file, `railmill presets list`), with rail.robot and rail.approach_mm if not paper-7dof and 2 mm"
    )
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

/// A cell's rail and controller settings, built once before any link is opened.
pub struct CellRail {
    /// The controller the cell file names.
    pub kind: ControllerKind,
    /// The robot model.
    pub model: Robot7,
    /// The controller's path, on the registered rail where `[rail.registration]` is given.
    pub path: PlacedPath<RailPath>,
    /// Controller parameters with the cell's facts set.
    pub params: ControlParams,
    /// The cell's facts (with a sensor, the watchdog owns the stale-sensor window).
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
    /// The cell file's rail, or `None` for the `hold` controller (which needs none): the rail
    /// and its cutter, the robot model, the path laid (and registered), the cell's facts, the
    /// controller parameters with them set. A `[rail] scenario` file is refused with
    /// [`AssembleError::Scenario`].
    pub fn from_config(cfg: &CellConfig) -> Result<Option<Self>, AssembleError> {
        let Some(kind) = cfg
            .controller
            .control_kind()
            .map_err(|e| key("controller.kind", e))?
        else {
            return Ok(None);
        };
        let (edge, process) = rail_of(cfg)?;
        let robot = cfg
            .rail
            .as_ref()
            .and_then(|r| r.robot.as_deref())
            .unwrap_or(DEFAULT_ROBOT);
        let model = Robot7::load(robot).map_err(|e| key("rail.robot", e))?;
        let approach = cfg
            .rail
            .as_ref()
            .and_then(|r| r.approach_mm)
            .unwrap_or(DEFAULT_APPROACH_MM)
            * 1e-3;
        let named = format!("rail.edge {edge:?}");
        let facts = cell_facts(cfg, &process);
        let params = cell_params(cfg, kind, &facts, &named)?;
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
        let path = lay_path(cfg, &model, process, approach)?;
        Ok(Some(Self {
            kind,
            model,
            path,
            params,
            facts,
            approach,
            cutter_radius,
            segments,
            named,
        }))
    }

    /// The control cycle of the cell's controller over its path at the posture `q0`, with the
    /// cell's parameters, told who owns the stale-sensor window (the cell's facts).
    pub fn controller(
        &self,
        q0: &JointVec<7>,
    ) -> Result<ControlCycle<7, PlacedPath<RailPath>>, AssembleError> {
        let mut cycle =
            ControlCycle::new(&self.model, &self.params, self.kind, self.path.clone(), q0)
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
        cycle.set_stale_owner(&self.facts);
        Ok(cycle)
    }
}

/// The rail the cell file names (`rail.edge`) and its process configuration.
fn rail_of(cfg: &CellConfig) -> Result<(String, ProcessConfig), AssembleError> {
    let rail = cfg.rail.as_ref().ok_or_else(|| {
        key(
            "rail",
            "the cell file has no [rail] section (edge = \"paper-sim-cosim\" or a rail file)",
        )
    })?;
    let edge = match (&rail.edge, &rail.scenario) {
        (Some(e), _) => e,
        (None, Some(sc)) => return Err(AssembleError::Scenario(sc.clone())),
        (None, None) => return Err(key("rail.edge", "missing (a rail preset or a rail file)")),
    };
    let process = ProcessConfig::load(edge).map_err(|e| key("rail.edge", e))?;
    Ok((edge.clone(), process))
}

/// The cell's facts: its period and sensor period, the rail's cutter, spindle speed and feed;
/// with a sensor, the watchdog owns the stale-sensor window (`watchdogs.sensor_stale_periods`
/// loop cycles), which the control cycle's monitor then counts.
pub fn cell_facts(cfg: &CellConfig, process: &ProcessConfig) -> CellFacts {
    let has_sensor = !matches!(cfg.sensor, SensorSection::None);
    CellFacts {
        control_period_s: cfg.cell.period_s,
        sensor_period_s: cfg.cell.sensor_period_s.unwrap_or(cfg.cell.period_s),
        flutes: process.cutter.flutes,
        spindle_rpm: process.cut.spindle_rpm,
        feed_mm_s: process.cut.feed_mm_s,
        stale_after_s: has_sensor.then(|| cfg.watchdogs.stale_after_s(cfg.cell.period_s)),
    }
}

/// The controller parameters the cell file names, with the cell's facts set, validated.
fn cell_params(
    cfg: &CellConfig,
    kind: ControllerKind,
    facts: &CellFacts,
    named: &str,
) -> Result<ControlParams, AssembleError> {
    let params_name = match cfg.controller.params.as_deref() {
        None => DEFAULT_PARAMS.to_string(),
        Some("tuned") => format!("tuned-{}", kind.name()),
        Some(p) => p.to_string(),
    };
    let mut params = ControlParams::load(&params_name).map_err(|e| key("controller.params", e))?;
    params.set_cell_facts(facts);
    params
        .validate(&format!(
            "controller parameters with the cell's facts ({named})"
        ))
        .map_err(|e| key("controller.params", e))?;
    Ok(params)
}

/// The controller's path: the rail's contact laid from the model's home tool point
/// `approach` ahead along world x, moved onto the registered rail where
/// `[rail.registration]` is given.
fn lay_path(
    cfg: &CellConfig,
    model: &Robot7,
    process: ProcessConfig,
    approach: f64,
) -> Result<PlacedPath<RailPath>, AssembleError> {
    let mut ws = RobotWorkspace::new(model);
    let home = forward_kinematics(model, &mut ws, &model.home());
    let start = home.translation.vector + Vector3::x() * approach;
    let contact =
        Arc::new(CosimContact::placed_at(process, start).map_err(|e| key("rail.edge", e))?);
    let path = RailPath::new(contact, approach);
    Ok(
        match cfg.rail.as_ref().and_then(|r| r.registration.as_ref()) {
            None => PlacedPath::unplaced(path),
            Some(reg) => {
                let m = register(&path, approach, reg)?;
                PlacedPath::placed(path, m)
            }
        },
    )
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
        assert_eq!(rail.named, "rail.edge \"paper-sim\"");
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
        // with a sensor, the watchdog owns the stale-sensor window: 25 cycles of 4 ms
        assert_eq!(rail.facts.stale_after_s, Some(25.0 * 0.004));
        // the controller at home
        let ctrl = rail.controller(&rail.model.home()).unwrap();
        assert_eq!(ctrl.path().length(), rail.path.length());
    }

    #[test]
    fn a_scenario_rail_is_refused_with_what_to_write() {
        let text = crate::config::PRESETS
            .get("loopback-emulators")
            .unwrap()
            .replace("edge = \"paper-sim-cosim\"", "scenario = \"paper-sim\"");
        let e = CellConfig::from_toml_str(&text, "a scenario cell")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("edge = \"paper-sim-cosim\""), "{e}");
    }

    /// With a sensor the cell's watchdog owns the stale-sensor window, and the control
    /// cycle's monitor (the one supervisor) counts it: a gap of the window's length leaves it
    /// running, one cycle more retracts.
    #[test]
    fn the_cells_watchdog_window_is_the_monitors() {
        use railmill_core::{CycleInput, JointState, SafetyState, WrenchSample};
        let cfg = loopback_on_edge("edge = \"paper-sim-cosim\"");
        let rail = CellRail::from_config(&cfg).unwrap().unwrap();
        let window = u64::from(cfg.watchdogs.sensor_stale_periods);
        let q = rail.model.home();
        let after_gap = |gap: u64| {
            let mut cycle = rail.controller(&q).unwrap();
            let mut input = CycleInput {
                t: 0.0,
                dt: cfg.cell.period_s,
                sample: None,
                state: JointState {
                    q,
                    qd: nalgebra::SVector::zeros(),
                    t: 0.0,
                },
            };
            let sample = WrenchSample {
                force: Vector3::zeros(),
                torque: Vector3::zeros(),
                seq: 0,
                t: 0.0,
            };
            for k in 0..(20 + gap) {
                input.sample = (k < 20).then_some(sample);
                cycle.step(&input);
            }
            cycle.output().safety
        };
        assert_eq!(after_gap(window), SafetyState::Normal);
        assert_eq!(after_gap(window + 1), SafetyState::StaleRetract);
        // the controller's own preset would have latched long before (5 sensor periods)
        assert!(rail.params.safety.stale_periods < 25);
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
