//! `simulate`, the sweep's parts and `record_cycles`: railmill-sim's runs, with their results
//! handed to Python as dicts of floats and numpy arrays (the trace columns are moved into
//! numpy, not copied). The runs release the GIL.

use std::time::Instant;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

use railmill_control::hw::RobotLink;
use railmill_control::{ControllerKind, SafetyState};
use railmill_sim::contest::compare::compare as run_compare;
use railmill_sim::contest::{ControllerSpec, evaluation_seeds};
use railmill_sim::run::{RunOptions, SimError, SimWorld, simulate_with};
use railmill_sim::sweep::{Vary, plan};
use railmill_sim::{RunResult, Scenario, SegmentMetrics, Trace};

use crate::config::{PyControllerParams, PyScenario};
use crate::errors;

/// The controller a name gives (default: the scenario's).
pub fn controller_kind(py: Python<'_>, sc: &Scenario, c: Option<&str>) -> PyResult<ControllerKind> {
    let Some(c) = c else {
        return Ok(sc.control.controller);
    };
    c.parse().map_err(|_| {
        errors::config(
            py,
            format!(
                "unknown controller `{c}` (one of {})",
                ControllerKind::ALL.map(ControllerKind::name).join(", ")
            ),
            Some("controller"),
            None,
        )
    })
}

/// The metrics of one segment, keyed as `railmill --json simulate` keys them (and the rest
/// of the segment's figures). A figure that is not known (None) is NaN.
fn segment_dict<'py>(py: Python<'py>, m: &SegmentMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let nan = f64::NAN;
    for (k, v) in [
        ("from_mm", m.from_mm),
        ("to_mm", m.to_mm),
        ("tangential_error_n", m.tangential_error_n),
        ("normal_error_n", m.normal_error_n),
        ("normal_error_own_ref_n", m.normal_error_own_ref_n),
        ("max_tangential_error_n", m.max_tangential_error_n),
        ("max_normal_error_n", m.max_normal_error_n),
        ("tangential_error_bias_n", m.tangential_error_bias_n),
        ("tangential_error_varying_n", m.tangential_error_varying_n),
        ("normal_error_bias_n", m.normal_error_bias_n),
        ("normal_error_varying_n", m.normal_error_varying_n),
        ("mean_n", m.mean_n),
        ("sd_n", m.sd_n),
        ("p2p_n", m.p2p_n),
        ("overcut_um", m.overcut_um),
        ("overcut_mean_um", m.overcut_mean_um),
        ("roughness_ra_um", m.roughness_ra_um),
        ("roughness_kinematic_um", m.roughness_kinematic_um),
        ("roughness_deflection_um", m.roughness_deflection_um),
        ("feed_mean_mm_s", m.feed_mean_mm_s),
        ("feed_min_mm_s", m.feed_min_mm_s),
        ("feed_max_mm_s", m.feed_max_mm_s),
        ("machining_time_s", m.machining_time_s),
        ("contact_fraction", m.contact_fraction),
        (
            "displacement_error_um",
            m.displacement_error_um.unwrap_or(nan),
        ),
        (
            "contact_stiffness_n_per_um",
            m.contact_stiffness_n_per_um.unwrap_or(nan),
        ),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("samples", m.samples)?;
    // nested, as railmill-sim serialises it (None when the controller has no estimate)
    d.set_item("identification", crate::json::to_py(py, &m.identification)?)?;
    Ok(d)
}

fn segments_dict<'py>(py: Python<'py>, r: &RunResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for s in &r.segments {
        d.set_item(&s.name, segment_dict(py, s)?)?;
    }
    Ok(d)
}

/// The trace columns as numpy arrays named as the CSV columns (`t_s`, `f_n_n`, …): each Vec
/// becomes the array's buffer (no copy).
fn trace_dict<'py>(py: Python<'py>, t: Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let cols = [
        t.t,
        t.s_mm,
        t.f_t,
        t.f_n,
        t.f_res,
        t.f_t_true,
        t.f_n_true,
        t.f_t_ref,
        t.f_n_ref,
        t.feed_mm_s,
        t.x_c_um,
        t.deflection_um,
        t.depth_um,
    ];
    for (name, col) in Trace::COLUMNS.iter().zip(cols) {
        d.set_item(*name, PyArray1::from_vec(py, col))?;
    }
    Ok(d)
}

/// The result of one simulated run.
#[pyclass(module = "railmill._railmill", name = "SimResult", frozen)]
pub struct PySimResult {
    #[pyo3(get)]
    scenario: String,
    #[pyo3(get)]
    controller: String,
    /// True when the path was completed (not cut off by `duration_s`).
    #[pyo3(get)]
    completed: bool,
    /// Simulated time, s.
    #[pyo3(get)]
    sim_time_s: f64,
    /// Edge length reached, mm.
    #[pyo3(get)]
    reached_mm: f64,
    #[pyo3(get)]
    control_cycles: u64,
    #[pyo3(get)]
    physics_steps: u64,
    /// The safety fault that ended the run (`reason`, `t_s`, `s_mm`, `reaction_complete`,
    /// `in_contact_at_end`, as `railmill --json simulate` prints it), or None.
    #[pyo3(get)]
    safety_stop: Option<Py<PyDict>>,
    /// Wall time of the run inside railmill-sim, s (the rest of the call is Python's).
    #[pyo3(get)]
    run_wall_s: f64,
    /// Segment name → metric name (with its unit) → value.
    #[pyo3(get)]
    segments: Py<PyDict>,
    /// Trace column (`t_s`, `s_mm`, `f_t_n`, …) → numpy array; empty with `trace=False`.
    #[pyo3(get)]
    trace: Py<PyDict>,
}

#[pymethods]
impl PySimResult {
    fn __repr__(&self) -> String {
        format!(
            "SimResult(scenario={:?}, controller={:?}, completed={}, sim_time_s={}, reached_mm={})",
            self.scenario,
            self.controller,
            if self.completed { "True" } else { "False" },
            self.sim_time_s,
            self.reached_mm
        )
    }
}

/// Runs `scenario` with `controller`: see `railmill.simulate`.
#[pyfunction]
#[pyo3(signature = (scenario, controller = None, *, seed = None, params = None, trace = true))]
pub fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: Option<&str>,
    seed: Option<u64>,
    params: Option<PyRef<'_, PyControllerParams>>,
    trace: bool,
) -> PyResult<PySimResult> {
    let mut psc = PyScenario::from_arg(py, scenario)?;
    if let Some(s) = seed {
        psc = psc.with_seed(py, s)?;
    }
    let sc = psc.sc;
    let controller = controller_kind(py, &sc, controller)?;
    let params = params.map(|p| p.p.clone());
    let (r, wall) = py
        .detach(|| {
            let t0 = Instant::now();
            let r = simulate_with(
                &sc,
                controller,
                params.as_ref(),
                &RunOptions {
                    trace,
                    progress: None,
                },
            );
            r.map(|r| (r, t0.elapsed().as_secs_f64()))
        })
        .map_err(|e| errors::sim(py, e))?;
    let segments = segments_dict(py, &r)?.unbind();
    let safety_stop = match &r.safety_stop {
        Some(st) => {
            let d = PyDict::new(py);
            d.set_item("reason", st.reason_name())?;
            d.set_item("t_s", st.t_s)?;
            d.set_item("s_mm", st.s_mm)?;
            d.set_item("reaction_complete", st.reaction_complete)?;
            d.set_item("in_contact_at_end", st.in_contact_at_end)?;
            d.set_item("plant_diverged_at_s", st.plant_diverged_at_s)?;
            Some(d.unbind())
        }
        None => None,
    };
    let RunResult {
        scenario,
        controller,
        completed,
        sim_time_s,
        reached_mm,
        control_cycles,
        physics_steps,
        trace,
        ..
    } = r;
    Ok(PySimResult {
        scenario,
        controller: controller.to_string(),
        completed,
        sim_time_s,
        reached_mm,
        control_cycles,
        physics_steps,
        safety_stop,
        run_wall_s: wall,
        segments,
        trace: trace_dict(py, trace)?.unbind(),
    })
}

fn parse_vary(py: Python<'_>, vary: Vec<String>) -> PyResult<Vec<Vary>> {
    vary.iter()
        .map(|v| Vary::parse(v).map_err(|e| errors::sweep(py, e)))
        .collect()
}

/// A sweep row as `railmill --json sweep` prints one point: `set`, `completed`, `segments`.
fn row<'py>(py: Python<'py>, set: &[(String, f64)], r: &RunResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = PyDict::new(py);
    for (k, v) in set {
        s.set_item(k, v)?;
    }
    d.set_item("set", s)?;
    d.set_item("completed", r.completed)?;
    d.set_item("segments", segments_dict(py, r)?)?;
    Ok(d)
}

/// One planned sweep point: the (key, value) pairs set, and the point's scenario as TOML.
type PlannedPoint = (Vec<(String, f64)>, String);

/// The grid of a sweep: a list of (set, scenario TOML) pairs, one per point, in the order
/// `railmill sweep` runs and prints them.
#[pyfunction]
#[pyo3(signature = (scenario, vary, length_mm = None))]
pub fn _sweep_plan(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    vary: Vec<String>,
    length_mm: Option<f64>,
) -> PyResult<Vec<PlannedPoint>> {
    let sc = PyScenario::from_arg(py, scenario)?.sc;
    let vary = parse_vary(py, vary)?;
    let points = plan(&sc, &vary, length_mm).map_err(|e| errors::sweep(py, e))?;
    Ok(points
        .into_iter()
        .map(|(set, s)| (set, s.to_toml_string()))
        .collect())
}

/// One sweep point from its scenario TOML (what a Ray task runs): the row without `set`.
#[pyfunction]
pub fn _run_point<'py>(
    py: Python<'py>,
    scenario_toml: &str,
    origin: &str,
    controller: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = Scenario::from_toml_str(scenario_toml, origin).map_err(|e| errors::scenario(py, e))?;
    let controller = controller_kind(py, &sc, Some(controller))?;
    let r = py
        .detach(|| railmill_sim::run::simulate(&sc, controller, &RunOptions::default()))
        .map_err(|e| errors::sim(py, e))?;
    row(py, &[], &r)
}

/// The sweep on this machine's threads (rayon), as `railmill sweep`.
#[pyfunction]
#[pyo3(signature = (scenario, vary, controller = None, length_mm = None))]
pub fn _sweep_local<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    vary: Vec<String>,
    controller: Option<&str>,
    length_mm: Option<f64>,
) -> PyResult<Bound<'py, PyList>> {
    let sc = PyScenario::from_arg(py, scenario)?.sc;
    let controller = controller_kind(py, &sc, controller)?;
    let vary = parse_vary(py, vary)?;
    let points = plan(&sc, &vary, length_mm).map_err(|e| errors::sweep(py, e))?;
    let results: Vec<Result<RunResult, SimError>> = py.detach(|| {
        points
            .par_iter()
            .map(|(_, s)| railmill_sim::run::simulate(s, controller, &RunOptions::default()))
            .collect()
    });
    let out = PyList::empty(py);
    for ((set, _), r) in points.iter().zip(results) {
        let r = r.map_err(|e| errors::sim(py, e))?;
        out.append(row(py, set, &r)?)?;
    }
    Ok(out)
}

/// The controller specs of `compare`: a comma-separated string (as `--controllers`) or a
/// sequence of `KIND` / `KIND@PARAMS`; None or empty: every controller. A label given twice
/// is refused, as by the CLI.
fn controller_specs(
    py: Python<'_>,
    controllers: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<ControllerSpec>> {
    let names: Vec<String> = match controllers {
        None => Vec::new(),
        Some(c) => match c.extract::<String>() {
            Ok(s) => s.split(',').map(str::to_string).collect(),
            Err(_) => c.extract::<Vec<String>>().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(
                    "controllers: a comma-separated str or a sequence of str (KIND or KIND@PARAMS)",
                )
            })?,
        },
    };
    let names: Vec<String> = if names.is_empty() {
        ControllerKind::ALL.map(|k| k.name().to_string()).to_vec()
    } else {
        names
    };
    let mut out: Vec<ControllerSpec> = Vec::new();
    for n in names {
        let s = ControllerSpec::parse(&n).map_err(|e| errors::contest(py, e))?;
        if out.iter().any(|o| o.label == s.label) {
            return Err(errors::config(
                py,
                format!("controllers: `{}` is given twice", s.label),
                Some("controllers"),
                None,
            ));
        }
        out.push(s);
    }
    Ok(out)
}

/// Controllers side by side on the same held-out seeds of `scenario`, as
/// `railmill --json compare --scenario S --seeds N --controllers a,b`: the same dict.
///
/// `controllers`: `KIND` (the scenario's parameters for it) or `KIND@PARAMS` (a controller
/// preset or TOML file), as a list or one comma-separated str; default every controller.
/// `seeds`: the number of held-out evaluation seeds, 1000, 1001, … (2 ..= 1000). Every
/// controller runs on every seed (in parallel, the GIL released).
///
/// Returns `{"scenario", "seeds", "controllers": {label: {"segments": {segment: {metric:
/// {"mean": float, "ci95": [lo, hi]}}}, "stops": [...]}}, "verdicts": [{"a", "b",
/// "segment", "metric", "outcome", "text"}]}`. Raises RangeError (`seeds`), ConfigError
/// (`controllers`).
#[pyfunction]
#[pyo3(signature = (scenario, controllers = None, *, seeds = 10))]
pub fn compare(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controllers: Option<&Bound<'_, PyAny>>,
    seeds: usize,
) -> PyResult<Py<PyAny>> {
    let sc = PyScenario::from_arg(py, scenario)?.sc;
    let n = seeds;
    let seeds = evaluation_seeds(n).map_err(|e| errors::contest_seeds(py, e, n))?;
    let controllers = controller_specs(py, controllers)?;
    let c = py.detach(|| run_compare(&sc, &controllers, &seeds, &|| ()));
    crate::json::to_py(py, &c)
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

/// Records the control cycle's inputs and outputs on the simulated cell, cycle by cycle: see
/// `railmill.record_cycles`.
#[pyfunction]
#[pyo3(signature = (scenario, controller = None, *, duration_s, seed = None, params = None))]
pub fn record_cycles<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controller: Option<&str>,
    duration_s: f64,
    seed: Option<u64>,
    params: Option<PyRef<'py, PyControllerParams>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut psc = PyScenario::from_arg(py, scenario)?;
    if let Some(s) = seed {
        psc = psc.with_seed(py, s)?;
    }
    let sc = psc.sc;
    let controller = controller_kind(py, &sc, controller)?;
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= sc.duration_s) {
        return Err(errors::range(
            py,
            format!(
                "duration_s = {duration_s} is out of range (allowed > 0 ..= the scenario's duration_s, {})",
                sc.duration_s
            ),
            "record_cycles",
            "duration_s",
            &duration_s.to_string(),
            &format!("(0, {}]", sc.duration_s),
        ));
    }
    let params = params.map(|p| p.p.clone());
    let world =
        SimWorld::build_with_params(&sc, params.as_ref()).map_err(|e| errors::sim(py, e))?;
    let mut cycle = world
        .control_cycle(controller)
        .map_err(|e| errors::sim(py, e))?;
    let SimWorld { mut plant, dt, .. } = world;
    let n = (duration_s / dt).ceil() as usize;
    let mut rec = Record::with_capacity(n);
    let res: Result<(), String> = py.detach(|| {
        for k in 0..n {
            let t = k as f64 * dt;
            // read → step → write on the plant's ports, with what crosses them recorded
            let input = railmill_sim::run::read_ports(&mut plant, t, dt);
            let (sample, state) = (input.sample, input.state);
            let out = *cycle.step(&input);
            plant
                .arm
                .write_command(&out.command)
                .map_err(|e| e.to_string())?;
            rec.t.push(t);
            rec.dt.push(dt);
            match sample {
                Some(w) => {
                    rec.sample_new.push(true);
                    rec.seq.push(w.seq as i64);
                    rec.wrench.extend(w.force.iter().chain(w.torque.iter()));
                }
                None => {
                    rec.sample_new.push(false);
                    rec.seq.push(rec.seq.last().copied().unwrap_or(-1));
                    let last: Vec<f64> = if rec.wrench.len() >= 6 {
                        rec.wrench[rec.wrench.len() - 6..].to_vec()
                    } else {
                        vec![0.0; 6]
                    };
                    rec.wrench.extend(last);
                }
            }
            rec.q.extend(state.q.iter());
            rec.qd.extend(state.qd.iter());
            rec.cmd_q.extend(out.command.q.iter());
            rec.cmd_qd.extend(out.command.qd.iter());
            rec.s.push(out.s);
            rec.feed.push(out.controller.feed_speed);
            rec.x_c.push(out.controller.x_c);
            rec.f_t_ref.push(out.controller.f_t_ref);
            rec.f_n_ref.push(out.controller.f_n_ref);
            rec.safety.push(safety_code(out.safety));
            plant.advance(dt);
        }
        Ok(())
    });
    res.map_err(|m| errors::raise(py, "SimulationError", m, &[]))?;
    rec.into_dict(py)
}

/// The columns `record_cycles` returns.
#[derive(Default)]
struct Record {
    t: Vec<f64>,
    dt: Vec<f64>,
    sample_new: Vec<bool>,
    seq: Vec<i64>,
    wrench: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    cmd_q: Vec<f64>,
    cmd_qd: Vec<f64>,
    s: Vec<f64>,
    feed: Vec<f64>,
    x_c: Vec<f64>,
    f_t_ref: Vec<f64>,
    f_n_ref: Vec<f64>,
    safety: Vec<i32>,
}

impl Record {
    fn with_capacity(n: usize) -> Self {
        let mut r = Self::default();
        for c in [
            &mut r.t,
            &mut r.dt,
            &mut r.s,
            &mut r.feed,
            &mut r.x_c,
            &mut r.f_t_ref,
            &mut r.f_n_ref,
        ] {
            c.reserve(n);
        }
        for c in [&mut r.q, &mut r.qd, &mut r.cmd_q, &mut r.cmd_qd] {
            c.reserve(7 * n);
        }
        r.wrench.reserve(6 * n);
        r
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let n = self.t.len();
        let d = PyDict::new(py);
        let col = |v: Vec<f64>, w: usize| -> PyResult<Bound<'_, PyAny>> {
            let a = PyArray1::from_vec(py, v);
            Ok(if w == 1 {
                a.into_any()
            } else {
                a.reshape([n, w])?.into_any()
            })
        };
        d.set_item("t_s", col(self.t, 1)?)?;
        d.set_item("dt_s", col(self.dt, 1)?)?;
        d.set_item("sample_new", PyArray1::from_vec(py, self.sample_new))?;
        d.set_item("sample_seq", PyArray1::from_vec(py, self.seq))?;
        d.set_item("wrench_sensor_n_nm", col(self.wrench, 6)?)?;
        d.set_item("q", col(self.q, 7)?)?;
        d.set_item("qd", col(self.qd, 7)?)?;
        d.set_item("command_q", col(self.cmd_q, 7)?)?;
        d.set_item("command_qd", col(self.cmd_qd, 7)?)?;
        d.set_item("s_m", col(self.s, 1)?)?;
        d.set_item("feed_m_s", col(self.feed, 1)?)?;
        d.set_item("x_c_m", col(self.x_c, 1)?)?;
        d.set_item("f_t_ref_n", col(self.f_t_ref, 1)?)?;
        d.set_item("f_n_ref_n", col(self.f_n_ref, 1)?)?;
        d.set_item("safety", PyArray1::from_vec(py, self.safety))?;
        Ok(d)
    }
}
