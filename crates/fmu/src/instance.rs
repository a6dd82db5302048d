//! One FMU instance in safe Rust: its configuration (from the FMU's resources), its variables'
//! values, and the control cycle. The C API (`ffi`) only translates calls into these methods.
//!
//! Life cycle (FMI 2.0 co-simulation): [`Instance::new`] at `fmi2Instantiate`; parameters and
//! start values set until [`Instance::exit_initialization`], which builds the controller
//! parameters from the parameter values (validated by railmill-control: an out-of-range value
//! is an error naming the key) and the control cycle at the input posture; then
//! [`Instance::do_step`] once per communication step: one `ControlCycle::step`, which does not
//! allocate.

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

use nalgebra::Vector3;
use railmill_control::hw::{JointState, WrenchSample};
use railmill_control::path::{PathSample, TaskPath};
use railmill_control::{ControlCycle, ControlParams, ControllerKind, SafetyState};
use railmill_process::CosimContact;
use railmill_process::RailPath;
use railmill_robot::{JointVec, Robot7};
use railmill_sim::Scenario;

use crate::vars::{Input, Output, Role, Value, Var, VarType, model_description, variables};

/// The files an FMU's `resources/` folder holds.
pub const SCENARIO_FILE: &str = "scenario.toml";
pub const CONTROLLER_FILE: &str = "controller.toml";

/// What goes wrong in an instance (each is logged to the host and answered with fmi2Error).
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("resources `{path}`: {message}")]
    Resources { path: String, message: String },
    #[error(
        "the GUID {given} is not this FMU's ({own}): the modelDescription.xml and the resources differ"
    )]
    Guid { given: String, own: String },
    #[error("{0}")]
    Config(String),
    #[error("value reference {vr} is not a {ty:?} variable of this FMU")]
    BadReference { vr: u32, ty: VarType },
    #[error("`{name}` (value reference {vr}) is an output; outputs cannot be set")]
    SetOutput { name: String, vr: u32 },
    #[error("`{name}` is a parameter: it can be set only before fmi2ExitInitializationMode")]
    LateParameter { name: String },
    #[error("`{name}`: {message}")]
    Value { name: String, message: String },
    #[error("{0} before fmi2ExitInitializationMode")]
    NotInitialised(&'static str),
    #[error("communication step size {h} s: it must be finite and > 0")]
    Step { h: f64 },
}

/// The controller's path: the rail edge of the FMU's scenario, as the simulator lays it,
/// moved by the `rail.offset_*` inputs.
pub struct FmuPath {
    inner: RailPath,
    offset: Rc<Cell<[f64; 3]>>,
}

impl TaskPath for FmuPath {
    fn length(&self) -> f64 {
        self.inner.length()
    }
    fn sample(&self, s: f64) -> PathSample {
        let mut p = self.inner.sample(s);
        let o = self.offset.get();
        // no offset leaves the sample as the simulator's path gives it (adding +0 would turn
        // a -0 coordinate into +0)
        if o != [0.0; 3] {
            p.p += Vector3::from(o);
        }
        p
    }
}

/// The inputs as the cycle reads them.
#[derive(Debug, Clone, Copy)]
struct Inputs {
    force: [f64; 3],
    torque: [f64; 3],
    seq: i32,
    q: [f64; 7],
    qd: [f64; 7],
}

/// The outputs of the last step.
#[derive(Debug, Clone, Copy, Default)]
struct Outputs {
    q: [f64; 7],
    qd: [f64; 7],
    feed: f64,
    s: f64,
    x_c: f64,
    f_t_ref: f64,
    f_n_ref: f64,
    contact: [f64; 3],
    m_d: f64,
    c_d: f64,
    k_d: f64,
    feed_per_tooth: f64,
    in_contact: bool,
    taring: bool,
    done: bool,
    safety: i32,
}

/// The FMU's configuration, read from its resources.
pub struct Config {
    pub scenario: Scenario,
    pub params: ControlParams,
    pub controller: ControllerKind,
    pub vars: Vec<Var>,
    pub guid: String,
    pub description: String,
}

fn controller_kind(name: &str) -> Result<ControllerKind, FmuError> {
    name.parse()
        .map_err(|e| FmuError::Config(format!("controller `{name}`: {e}")))
}

/// The start posture and joint types of a scenario's robot.
fn robot_facts(sc: &Scenario) -> Result<(Robot7, [bool; 7], [f64; 7]), FmuError> {
    let model = Robot7::load(&sc.robot.model)
        .map_err(|e| FmuError::Config(format!("robot `{}`: {e}", sc.robot.model)))?;
    let prismatic = std::array::from_fn(|i| model.is_prismatic(i));
    let q0 = model.home();
    Ok((model, prismatic, std::array::from_fn(|i| q0[i])))
}

impl Config {
    /// The configuration of a scenario, a controller and its parameters: the variable table
    /// and the model description, as `export-fmu` packs them and the binary checks them.
    pub fn new(
        scenario: Scenario,
        params: ControlParams,
        controller: &str,
    ) -> Result<Self, FmuError> {
        let kind = controller_kind(controller)?;
        let (_, prismatic, q0) = robot_facts(&scenario)?;
        let pv = toml::Value::try_from(&params)
            .map_err(|e| FmuError::Config(format!("controller parameters: {e}")))?;
        let vars = variables(&pv, controller, &prismatic, &q0)
            .map_err(|e| FmuError::Config(e.to_string()))?;
        let (description, guid) = model_description(
            &vars,
            &format!("railmill-{controller}"),
            scenario.control_dt(),
        );
        Ok(Self {
            scenario,
            params,
            controller: kind,
            vars,
            guid,
            description,
        })
    }

    /// The configuration in a `resources/` folder: `scenario.toml` (a rail or robot file it
    /// names relatively lies beside it) and `controller.toml`, whose first line is
    /// `# controller = "<kind>"`.
    pub fn from_resources(dir: &Path) -> Result<Self, FmuError> {
        let read = |name: &str| -> Result<(PathBuf, String), FmuError> {
            let p = dir.join(name);
            std::fs::read_to_string(&p)
                .map(|t| (p.clone(), t))
                .map_err(|e| FmuError::Resources {
                    path: p.display().to_string(),
                    message: e.to_string(),
                })
        };
        let (sp, st) = read(SCENARIO_FILE)?;
        let mut scenario = Scenario::from_toml_str(&st, &sp.to_string_lossy())
            .map_err(|e| FmuError::Config(e.to_string()))?;
        let robot_file = dir.join(&scenario.robot.model);
        if robot_file.is_file() {
            scenario.robot.model = robot_file.to_string_lossy().into_owned();
        }
        let (cp, ct) = read(CONTROLLER_FILE)?;
        let controller = ct
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# controller = \""))
            .and_then(|l| l.strip_suffix('"'))
            .ok_or_else(|| FmuError::Resources {
                path: cp.display().to_string(),
                message: "the first line must be `# controller = \"<kind>\"`".into(),
            })?
            .to_string();
        let params = ControlParams::from_toml_str(&ct, &cp.to_string_lossy())
            .map_err(|e| FmuError::Config(e.to_string()))?;
        Self::new(scenario, params, &controller)
    }

    /// `controller.toml` as the resources hold it.
    pub fn controller_file(&self, controller: &str) -> String {
        format!(
            "# controller = \"{controller}\"\n# railmill controller parameters (railmill control show), with the scenario's cell facts\n{}",
            self.params.to_toml_string()
        )
    }
}

/// Where an instance is in the FMI life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Instantiated or in initialisation mode: parameters and start values may be set.
    Setup,
    /// Initialised: steps run.
    Stepping,
}

/// One FMU instance.
pub struct Instance {
    cfg: Config,
    model: Robot7,
    workpiece: Arc<CosimContact>,
    approach: f64,
    /// Current value of every parameter variable (same index as `cfg.vars`; None otherwise).
    params: Vec<Option<Value>>,
    inputs: Inputs,
    offset: Rc<Cell<[f64; 3]>>,
    outputs: Outputs,
    last_seq: Option<i32>,
    cycle: Option<ControlCycle<7, FmuPath>>,
    phase: Phase,
}

fn safety_code(s: SafetyState) -> i32 {
    match s {
        SafetyState::Normal => 0,
        SafetyState::Hold => 1,
        SafetyState::StaleRetract => 2,
        SafetyState::ForceRetract => 3,
        SafetyState::OscillationRetract => 4,
    }
}

impl Instance {
    /// An instance of the FMU whose resources are in `dir`, for a host that read GUID `guid`.
    pub fn new(dir: &Path, guid: &str) -> Result<Self, FmuError> {
        let cfg = Config::from_resources(dir)?;
        if cfg.guid != guid {
            return Err(FmuError::Guid {
                given: guid.to_string(),
                own: cfg.guid.clone(),
            });
        }
        Self::from_config(cfg)
    }

    /// An instance of a configuration (no resources folder).
    pub fn from_config(cfg: Config) -> Result<Self, FmuError> {
        let (model, workpiece, _) =
            railmill_sim::run::build(&cfg.scenario).map_err(|e| FmuError::Config(e.to_string()))?;
        let approach = cfg.scenario.rail.approach_mm * 1e-3;
        let mut inst = Self {
            params: Vec::new(),
            inputs: Inputs {
                force: [0.0; 3],
                torque: [0.0; 3],
                seq: -1,
                q: [0.0; 7],
                qd: [0.0; 7],
            },
            offset: Rc::new(Cell::new([0.0; 3])),
            outputs: Outputs::default(),
            last_seq: None,
            cycle: None,
            phase: Phase::Setup,
            model,
            workpiece,
            approach,
            cfg,
        };
        inst.reset();
        Ok(inst)
    }

    /// Back to the state after instantiation: every variable at its start value.
    pub fn reset(&mut self) {
        self.params = self
            .cfg
            .vars
            .iter()
            .map(|v| match v.role {
                Role::Param(_) | Role::Controller => Some(v.start.clone()),
                _ => None,
            })
            .collect();
        self.offset.set([0.0; 3]);
        self.outputs = Outputs::default();
        self.last_seq = None;
        self.cycle = None;
        self.phase = Phase::Setup;
        for i in 0..self.cfg.vars.len() {
            let v = &self.cfg.vars[i];
            match (&v.role, &v.start) {
                (Role::Input(inp), start) => {
                    let (inp, start) = (*inp, start.clone());
                    self.write_input(inp, &start);
                }
                (Role::Output(Output::CommandQ(j)), Value::Real(x)) => self.outputs.q[*j] = *x,
                _ => {}
            }
        }
    }

    pub fn vars(&self) -> &[Var] {
        &self.cfg.vars
    }

    fn var_index(&self, vr: u32, ty: VarType) -> Result<usize, FmuError> {
        // value references are 1, 2, … in table order
        let i = (vr as usize).wrapping_sub(1);
        match self.cfg.vars.get(i) {
            Some(v) if v.start.ty() == ty => Ok(i),
            _ => Err(FmuError::BadReference { vr, ty }),
        }
    }

    fn write_input(&mut self, inp: Input, v: &Value) {
        match (inp, v) {
            (Input::Force(i), Value::Real(x)) => self.inputs.force[i] = *x,
            (Input::Torque(i), Value::Real(x)) => self.inputs.torque[i] = *x,
            (Input::Seq, Value::Integer(x)) => self.inputs.seq = *x,
            (Input::Q(i), Value::Real(x)) => self.inputs.q[i] = *x,
            (Input::Qd(i), Value::Real(x)) => self.inputs.qd[i] = *x,
            (Input::RailOffset(i), Value::Real(x)) => {
                let mut o = self.offset.get();
                o[i] = *x;
                self.offset.set(o);
            }
            _ => {}
        }
    }

    fn read_output(&self, o: Output) -> Value {
        let u = &self.outputs;
        match o {
            Output::CommandQ(i) => Value::Real(u.q[i]),
            Output::CommandQd(i) => Value::Real(u.qd[i]),
            Output::Feed => Value::Real(u.feed),
            Output::S => Value::Real(u.s),
            Output::Xc => Value::Real(u.x_c),
            Output::FtRef => Value::Real(u.f_t_ref),
            Output::FnRef => Value::Real(u.f_n_ref),
            Output::ContactForce(i) => Value::Real(u.contact[i]),
            Output::Md => Value::Real(u.m_d),
            Output::Cd => Value::Real(u.c_d),
            Output::Kd => Value::Real(u.k_d),
            Output::FeedPerTooth => Value::Real(u.feed_per_tooth),
            Output::InContact => Value::Boolean(u.in_contact),
            Output::Taring => Value::Boolean(u.taring),
            Output::Done => Value::Boolean(u.done),
            Output::Safety => Value::Integer(u.safety),
        }
    }

    fn read_input(&self, inp: Input) -> Value {
        let i = &self.inputs;
        match inp {
            Input::Force(k) => Value::Real(i.force[k]),
            Input::Torque(k) => Value::Real(i.torque[k]),
            Input::Seq => Value::Integer(i.seq),
            Input::Q(k) => Value::Real(i.q[k]),
            Input::Qd(k) => Value::Real(i.qd[k]),
            Input::RailOffset(k) => Value::Real(self.offset.get()[k]),
        }
    }

    /// The value of variable `vr` of type `ty`.
    pub fn get(&self, vr: u32, ty: VarType) -> Result<Value, FmuError> {
        let i = self.var_index(vr, ty)?;
        Ok(match &self.cfg.vars[i].role {
            Role::Input(inp) => self.read_input(*inp),
            Role::Output(o) => self.read_output(*o),
            Role::Param(_) | Role::Controller => {
                self.params[i].clone().expect("a parameter has a value")
            }
        })
    }

    /// Sets variable `vr` (its type is `v`'s). Parameters only before initialisation ends;
    /// outputs never.
    pub fn set(&mut self, vr: u32, v: Value) -> Result<(), FmuError> {
        let i = self.var_index(vr, v.ty())?;
        let var = &self.cfg.vars[i];
        match &var.role {
            Role::Input(inp) => {
                let inp = *inp;
                self.write_input(inp, &v);
                Ok(())
            }
            Role::Output(_) => Err(FmuError::SetOutput {
                name: var.name.clone(),
                vr,
            }),
            Role::Param(_) | Role::Controller => {
                if self.phase != Phase::Setup {
                    return Err(FmuError::LateParameter {
                        name: var.name.clone(),
                    });
                }
                if let Value::Real(x) = v
                    && !x.is_finite()
                {
                    return Err(FmuError::Value {
                        name: var.name.clone(),
                        message: format!("{x} is not finite"),
                    });
                }
                self.params[i] = Some(v);
                Ok(())
            }
        }
    }

    /// The controller parameters from the parameter variables, validated (the errors name
    /// the key, the value and the allowed range).
    fn built_params(&self) -> Result<(ControlParams, ControllerKind), FmuError> {
        let mut root =
            toml::Value::try_from(&self.cfg.params).map_err(|e| FmuError::Config(e.to_string()))?;
        let mut kind = self.cfg.controller;
        for (var, val) in self.cfg.vars.iter().zip(&self.params) {
            let Some(val) = val else { continue };
            match &var.role {
                Role::Controller => {
                    if let Value::String(s) = val {
                        kind = controller_kind(s)?;
                    }
                }
                Role::Param(key) => {
                    let entry = key
                        .split('.')
                        .try_fold(&mut root, |cur, p| cur.as_table_mut()?.get_mut(p))
                        .ok_or_else(|| FmuError::Config(format!("no key `{key}`")))?;
                    *entry = match val {
                        Value::Real(x) => toml::Value::Float(*x),
                        Value::Integer(x) => toml::Value::Integer(i64::from(*x)),
                        Value::Boolean(x) => toml::Value::Boolean(*x),
                        Value::String(x) => toml::Value::String(x.clone()),
                    };
                }
                _ => {}
            }
        }
        let params: ControlParams = root.try_into().map_err(|e: toml::de::Error| {
            FmuError::Config(format!("FMU parameters: {}", e.to_string().trim_end()))
        })?;
        params
            .validate("FMU parameters")
            .map_err(|e| FmuError::Config(e.to_string()))?;
        Ok((params, kind))
    }

    /// Ends initialisation: builds the controller parameters and the control cycle at the
    /// posture of the `q` inputs.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        let (params, kind) = self.built_params()?;
        let path = FmuPath {
            inner: RailPath::new(self.workpiece.clone(), self.approach),
            offset: self.offset.clone(),
        };
        let q0 = JointVec::<7>::from_column_slice(&self.inputs.q);
        let cycle = ControlCycle::new(&self.model, &params, kind, path, &q0)
            .map_err(|e| FmuError::Config(format!("building the control cycle: {e}")))?;
        self.outputs.q = self.inputs.q;
        // the counter's value at initialisation is "no new sample yet"
        self.last_seq = Some(self.inputs.seq);
        self.cycle = Some(cycle);
        self.phase = Phase::Stepping;
        Ok(())
    }

    /// One control cycle at time `t` over the step `h`: the wrench inputs are a new sample when
    /// `sensor.seq` changed since the last step (or since initialisation). Allocation-free.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmuError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(FmuError::Step { h });
        }
        let Some(cycle) = self.cycle.as_mut() else {
            return Err(FmuError::NotInitialised("fmi2DoStep"));
        };
        let inp = &self.inputs;
        let new = self.last_seq != Some(inp.seq);
        self.last_seq = Some(inp.seq);
        let sample = WrenchSample {
            force: Vector3::from(inp.force),
            torque: Vector3::from(inp.torque),
            seq: inp.seq as u32 as u64,
            t,
        };
        let state = JointState {
            q: JointVec::<7>::from(inp.q),
            qd: JointVec::<7>::from(inp.qd),
            t,
        };
        let out = cycle.step(&railmill_control::CycleInput {
            t,
            dt: h,
            sample: new.then_some(sample),
            state,
        });
        let c = &out.controller;
        self.outputs = Outputs {
            q: out.command.q.into(),
            qd: out.command.qd.into(),
            feed: c.feed_speed,
            s: out.s,
            x_c: c.x_c,
            f_t_ref: c.f_t_ref,
            f_n_ref: c.f_n_ref,
            contact: out.wrench.force.into(),
            m_d: c.diag.m_d,
            c_d: c.diag.c_d,
            k_d: c.diag.k_d,
            feed_per_tooth: c.diag.feed_per_tooth,
            in_contact: out.in_contact,
            taring: out.taring,
            done: out.done,
            safety: safety_code(out.safety),
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance() -> Instance {
        let sc = Scenario::preset("paper-sim").unwrap();
        let params = railmill_sim::run::control_params(&sc).unwrap();
        Instance::from_config(Config::new(sc, params, "fdafc").unwrap()).unwrap()
    }

    fn vr(inst: &Instance, name: &str) -> u32 {
        inst.vars().iter().find(|v| v.name == name).unwrap().vr
    }

    #[test]
    fn an_out_of_range_parameter_is_an_error_naming_its_key() {
        let mut inst = instance();
        let r = vr(&inst, "tangential.feed_bound");
        inst.set(r, Value::Real(5.0)).unwrap();
        let e = inst.exit_initialization().unwrap_err().to_string();
        assert!(
            e.contains("tangential.feed_bound") && e.contains('5'),
            "{e}"
        );
        // a NaN parameter is refused when set
        let e = inst.set(r, Value::Real(f64::NAN)).unwrap_err().to_string();
        assert!(e.contains("tangential.feed_bound"), "{e}");
        let e = inst
            .set(vr(&inst, "command.q[1]"), Value::Real(0.0))
            .unwrap_err();
        assert!(matches!(e, FmuError::SetOutput { .. }));
        assert!(matches!(
            inst.set(9999, Value::Real(0.0)),
            Err(FmuError::BadReference { .. })
        ));
    }

    #[test]
    fn a_step_does_not_allocate() {
        let mut inst = instance();
        inst.exit_initialization().unwrap();
        inst.do_step(0.0, 0.001).unwrap();
        assert_no_alloc::assert_no_alloc(|| {
            for k in 1..200 {
                inst.inputs.seq = k / 10;
                inst.do_step(k as f64 * 0.001, 0.001).unwrap();
            }
        });
        assert!(inst.outputs.q.iter().all(|v| v.is_finite()));
    }
}

#[cfg(test)]
#[global_allocator]
static A: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;
