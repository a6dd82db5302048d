//! One tuning procedure for every controller (`railmill tune`).
//!
//! * **Coordinates.** Each controller declares its gains ([`gains`]): a gain is a factor on
//!   the base file's values of one or more keys (keys that must move together, such as a
//!   value and its bounds, share one factor), bounded in `[lo, hi]` and searched on a log
//!   scale (u ∈ [0, 1] ↦ lo·(hi/lo)^u), so that gains spanning decades are searched evenly.
//! * **Cost** ([`cost_of_runs`]): over the tuning seeds, the mean of each run's mean over the
//!   scenario's segments of `normal_error_n + tangential_error_n + w_p2p·p2p_n +
//!   w_overcut·overcut_max_mm`. A run that does not finish its pass (safety stop, cut-off,
//!   failed simulation) costs `w_fail·(2 − fraction of the pass done)`. Stability margin: the
//!   gains must also finish the pass on the first tuning seed with the contact stiffness
//!   × `margin_stiffness` (a gain margin on the force loop, whose loop gain is proportional to
//!   the contact stiffness); if not, the same failure cost is added. A parameter set the
//!   controller refuses (a bound crossed) costs `5·w_fail`, above every failing run.
//! * **Optimiser.** argmin's Nelder–Mead on u, from the base file's gains (u₀) with the
//!   initial simplex u₀ − 0.3·eᵢ (+ where − would leave [0, 1]); a point outside [0, 1]ⁿ is
//!   evaluated at its projection, and the optimiser is given that cost plus
//!   `w_fail`·(distance)² (the history records the projection's factors and its own cost,
//!   what the written file's gains give). It runs until the evaluation
//!   budget is spent (the same budget for every controller, however many gains it has); the
//!   result is the best point evaluated.
//! * **Seeds.** Tuning seeds are 1 ..= k ([`super::tuning_seeds`]), never an evaluation seed.
//!
//! The output is the base file with the gains replaced and a `[tuned]` record
//! ([`railmill_control::TunedBy`]); [`check_tuned`] checks a file against it.
//!
//! (The tuner and its check share the coordinates, the cost and the replay; about 230 lines
//! are the tests, among them the check that the shipped presets are its output.)

use std::sync::Mutex;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;

use railmill_control::{ControlParams, ControllerKind, TunedBy};

use super::{ContestError, ControllerSpec, Job, SeedRun, run_jobs, with_seed};
use crate::scenario::Scenario;

/// One tuner coordinate: a factor on the base values of `keys`, in `[lo, hi]`, log-scaled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    pub name: &'static str,
    pub keys: &'static [&'static str],
    pub lo: f64,
    pub hi: f64,
}

const fn gain(name: &'static str, keys: &'static [&'static str], lo: f64, hi: f64) -> Gain {
    Gain { name, keys, lo, hi }
}

const IMPEDANCE: &[Gain] = &[
    gain("m_d", &["impedance.m_d_kg"], 0.1, 10.0),
    gain("c_d", &["impedance.c_d_ns_per_m"], 0.1, 10.0),
    gain("k_d", &["impedance.k_d_n_per_m"], 0.1, 10.0),
];
const PI_ADMITTANCE: &[Gain] = &[
    gain("kp", &["pi_admittance.kp_m_per_s_n"], 0.1, 10.0),
    gain("ki", &["pi_admittance.ki_m_per_s2_n"], 0.1, 10.0),
];
const FDAFC_NORMAL: &[Gain] = &[
    gain(
        "bandwidth",
        &["normal.bandwidth_min_hz", "normal.bandwidth_max_hz"],
        0.25,
        4.0,
    ),
    gain(
        "k_d",
        &[
            "normal.k_d_n_per_m",
            "normal.k_min_n_per_m",
            "normal.k_max_n_per_m",
        ],
        0.1,
        10.0,
    ),
    gain("force_rate", &["normal.force_rate_gain_s"], 0.1, 10.0),
    gain(
        "adaptation",
        &[
            "normal.eta_m_per_s",
            "normal.eta_c_per_s",
            "normal.eta_k_per_s",
        ],
        0.1,
        10.0,
    ),
];
const FDAFC: &[Gain] = &[
    FDAFC_NORMAL[0],
    FDAFC_NORMAL[1],
    FDAFC_NORMAL[2],
    FDAFC_NORMAL[3],
    gain("feed", &["tangential.time_constant_s"], 0.25, 4.0),
];

const FDAFC_PAPER: &[Gain] = &[
    gain(
        "m_d",
        &[
            "fdafc_paper.m_d_kg",
            "fdafc_paper.m_min_kg",
            "fdafc_paper.m_max_kg",
        ],
        0.1,
        10.0,
    ),
    gain(
        "c_d",
        &[
            "fdafc_paper.c_d_ns_per_m",
            "fdafc_paper.c_min_ns_per_m",
            "fdafc_paper.c_max_ns_per_m",
        ],
        0.1,
        10.0,
    ),
    gain(
        "k_d",
        &[
            "fdafc_paper.k_d_n_per_m",
            "fdafc_paper.k_min_n_per_m",
            "fdafc_paper.k_max_n_per_m",
        ],
        0.1,
        10.0,
    ),
    gain(
        "adaptation",
        &[
            "fdafc_paper.eta_m_per_s",
            "fdafc_paper.eta_c_per_s",
            "fdafc_paper.eta_k_per_s",
        ],
        0.1,
        10.0,
    ),
    gain("feed", &["fdafc_paper.feed_gain"], 0.25, 4.0),
];

const RAILMILL: &[Gain] = &[
    gain("kp", &["railmill.kp_m_per_s_n"], 0.1, 10.0),
    gain("ki", &["railmill.ki_m_per_s2_n"], 0.1, 10.0),
    gain(
        "model_time",
        &["railmill.model_delay_s", "railmill.model_lag_s"],
        0.25,
        4.0,
    ),
    gain(
        "model_stiffness",
        &["railmill.model_stiffness_factor"],
        0.25,
        4.0,
    ),
];

/// The gains `railmill tune` searches for controller `kind` (empty: nothing to tune). The
/// PI-admittance pair is the same for the fixed and the gain-scheduled form (the schedule
/// scales those gains by k_n/k̂).
pub fn gains(kind: ControllerKind) -> &'static [Gain] {
    match kind {
        ControllerKind::None => &[],
        ControllerKind::Impedance => IMPEDANCE,
        ControllerKind::PiAdmittance | ControllerKind::PiAdmittanceGs => PI_ADMITTANCE,
        ControllerKind::FdafcNormal => FDAFC_NORMAL,
        ControllerKind::Fdafc => FDAFC,
        ControllerKind::FdafcPaper => FDAFC_PAPER,
        ControllerKind::Railmill => RAILMILL,
    }
}

/// The declared weights of the cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostWeights {
    /// N of cost per N of peak-to-peak force.
    pub p2p: f64,
    /// N of cost per mm of the deepest overcut.
    pub overcut_per_mm: f64,
    /// Cost of a run that does not finish its pass (scaled by 2 − fraction done).
    pub failure: f64,
    /// Contact-stiffness factor of the stability-margin run.
    pub margin_stiffness: f64,
}

/// The weights every tuning uses.
pub const WEIGHTS: CostWeights = CostWeights {
    p2p: 0.1,
    overcut_per_mm: 2.0,
    failure: 1000.0,
    margin_stiffness: 1.5,
};

impl CostWeights {
    /// As recorded in a `[tuned]` section.
    pub fn to_vec(&self) -> Vec<f64> {
        vec![
            self.p2p,
            self.overcut_per_mm,
            self.failure,
            self.margin_stiffness,
        ]
    }
}

/// Edge of the initial simplex in u: large enough that a start on an unstable plateau (every
/// nearby point stopping at the same place) still has a vertex where the pass goes on longer.
pub const SIMPLEX_STEP: f64 = 0.3;
/// Cost of a parameter set the controller refuses, in units of `failure`: above every run
/// that fails (at most 2 per tuning seed's mean and 2 for the margin run).
pub const REFUSED: f64 = 5.0;
/// What the `[tuned]` record says of the optimiser.
pub const METHOD: &str = "argmin 0.11 Nelder-Mead (alpha 1, gamma 2, rho 0.5, sigma 0.5) on log-scaled factors u in [0,1]^n, initial simplex u0 - 0.3 e_i (+ where - leaves [0,1]), refused sets 5 x failure, until the budget is spent; best point evaluated";

/// The cost of one run's pass on `sc` (see the module doc).
pub fn run_cost(sc: &Scenario, run: &SeedRun, w: &CostWeights) -> f64 {
    use super::Metric as M;
    let fail = |done: f64| w.failure * (2.0 - done.clamp(0.0, 1.0));
    match &run.result {
        Err(_) => fail(0.0),
        Ok(r) => match run.completed() {
            None => fail(r.reached_mm / sc.length_mm()),
            Some(r) => {
                let per: Vec<f64> = sc
                    .segments
                    .iter()
                    .filter_map(|g| r.segment(&g.name))
                    .map(|s| {
                        M::NormalErrorN.of(s)
                            + M::TangentialErrorN.of(s)
                            + w.p2p * M::P2pN.of(s)
                            + w.overcut_per_mm * M::OvercutMaxMm.of(s)
                    })
                    .collect();
                let c = per.iter().sum::<f64>() / per.len().max(1) as f64;
                if c.is_finite() { c } else { fail(0.0) }
            }
        },
    }
}

/// The cost of the tuning runs: `runs` are the seeds' runs then the margin run.
pub fn cost_of_runs(sc: &Scenario, runs: &[SeedRun], w: &CostWeights) -> f64 {
    let (margin, seeds) = runs.split_last().expect("at least the margin run");
    let mean = seeds.iter().map(|r| run_cost(sc, r, w)).sum::<f64>() / seeds.len() as f64;
    let margin_cost = match &margin.result {
        Ok(_) if margin.completed().is_some() => 0.0,
        Ok(r) => w.failure * (2.0 - (r.reached_mm / sc.length_mm()).clamp(0.0, 1.0)),
        Err(_) => 2.0 * w.failure,
    };
    mean + margin_cost
}

/// The cost of `params` for controller `kind` on `seeds` of `sc` (the seeds' runs and the
/// margin run in parallel).
pub fn evaluate(
    sc: &Scenario,
    kind: ControllerKind,
    params: &ControlParams,
    seeds: &[u64],
    w: &CostWeights,
) -> Result<f64, ContestError> {
    let spec = ControllerSpec::with_params(kind.name(), kind, params.clone());
    let margin = crate::sweep::apply(
        sc,
        super::robustness::STIFFNESS_KEY,
        w.margin_stiffness,
        true,
    )?;
    let mut jobs: Vec<Job> = seeds
        .iter()
        .map(|&s| Job {
            scenario: with_seed(sc, s),
            controller: &spec,
        })
        .collect();
    jobs.push(Job {
        scenario: with_seed(&margin, seeds[0]),
        controller: &spec,
    });
    let runs = run_jobs(&jobs, &|| {});
    Ok(cost_of_runs(sc, &runs, w))
}

fn key_err(key: &str, message: &str) -> ContestError {
    ContestError::Tune(format!("controller parameter `{key}`: {message}"))
}

fn lookup<'a>(v: &'a mut toml::Value, key: &str) -> Option<&'a mut toml::Value> {
    let mut cur = v;
    for p in key.split('.') {
        cur = cur.as_table_mut()?.get_mut(p)?;
    }
    Some(cur)
}

/// The value of a numeric key (`section.key`) of `p`.
pub fn get_key(p: &ControlParams, key: &str) -> Result<f64, ContestError> {
    let mut v = toml::Value::try_from(p).map_err(|e| key_err(key, &e.to_string()))?;
    match lookup(&mut v, key) {
        Some(toml::Value::Float(x)) => Ok(*x),
        Some(toml::Value::Integer(x)) => Ok(*x as f64),
        Some(_) => Err(key_err(key, "is not a number")),
        None => Err(key_err(key, "no such key")),
    }
}

/// `base` with every gain's keys multiplied by its factor (the `[tuned]` record dropped),
/// validated; a refused set is `Ok(Err(message))`.
pub fn apply_factors(
    base: &ControlParams,
    gains: &[Gain],
    factors: &[f64],
) -> Result<Result<ControlParams, String>, ContestError> {
    let mut v = toml::Value::try_from(base).map_err(|e| ContestError::Tune(e.to_string()))?;
    for (g, f) in gains.iter().zip(factors) {
        for key in g.keys {
            match lookup(&mut v, key) {
                Some(toml::Value::Float(x)) => *x *= f,
                Some(_) => return Err(key_err(key, "is not a float")),
                None => return Err(key_err(key, "no such key")),
            }
        }
    }
    if let Some(t) = v.as_table_mut() {
        t.remove("tuned");
    }
    let text = toml::to_string(&v).map_err(|e| ContestError::Tune(e.to_string()))?;
    Ok(ControlParams::from_toml_str(&text, "tuned gains").map_err(|e| e.to_string()))
}

fn factor(g: &Gain, u: f64) -> f64 {
    g.lo * (g.hi / g.lo).powf(u)
}

/// The scenario `name` (preset or file), cut to `length_mm` when given (1 ..= its length).
pub fn tuning_scenario(name: &str, length_mm: Option<f64>) -> Result<Scenario, ContestError> {
    let mut sc = Scenario::load(name)?;
    if let Some(l) = length_mm {
        if !(l.is_finite() && l >= 1.0 && l <= sc.length_mm()) {
            return Err(ContestError::Tune(format!(
                "length {l} mm is out of range (allowed 1 ..= {} mm, the scenario's length)",
                sc.length_mm()
            )));
        }
        sc.set_length_mm(l);
        sc.validate(&format!("{name} cut to {l} mm"))?;
    }
    Ok(sc)
}

/// What one tuning is asked to do.
#[derive(Debug, Clone)]
pub struct TuneSetup {
    /// The scenario's name as given (preset or file), recorded.
    pub scenario_name: String,
    /// The machined length `scenario` was cut to, mm (recorded; `None`: its own).
    pub length_mm: Option<f64>,
    /// The scenario, already cut to `length_mm`.
    pub scenario: Scenario,
    pub kind: ControllerKind,
    /// The base parameters' name as given (preset or file), recorded.
    pub base_name: String,
    pub base: ControlParams,
    pub seeds: Vec<u64>,
    pub budget: usize,
    pub weights: CostWeights,
}

/// One evaluation: factors and cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub factors: Vec<f64>,
    pub cost: f64,
}

/// What a tuning produced.
#[derive(Debug, Clone)]
pub struct TuneOutput {
    /// The base with the best gains and the `[tuned]` record.
    pub params: ControlParams,
    pub record: TunedBy,
    pub history: Vec<Evaluation>,
}

struct Problem<'a> {
    setup: &'a TuneSetup,
    gains: &'static [Gain],
    history: Mutex<Vec<Evaluation>>,
    failure: Mutex<Option<ContestError>>,
    progress: &'a (dyn Fn(usize, f64, f64) + Sync),
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let n_done = self.history.lock().expect("history lock").len();
        if n_done >= self.setup.budget || self.failure.lock().expect("lock").is_some() {
            // the budget is spent: nothing more is evaluated (the optimiser's remaining
            // requests get +∞ and the result is taken from the history)
            return Ok(f64::INFINITY);
        }
        let w = &self.setup.weights;
        let clamped: Vec<f64> = u.iter().map(|x| x.clamp(0.0, 1.0)).collect();
        let outside: f64 = u.iter().zip(&clamped).map(|(a, b)| (a - b).powi(2)).sum();
        let factors: Vec<f64> = self
            .gains
            .iter()
            .zip(&clamped)
            .map(|(g, &x)| factor(g, x))
            .collect();
        let cost = match apply_factors(&self.setup.base, self.gains, &factors) {
            Err(e) => {
                *self.failure.lock().expect("lock") = Some(e);
                return Ok(f64::INFINITY);
            }
            Ok(Err(_refused)) => REFUSED * w.failure,
            Ok(Ok(p)) => match evaluate(
                &self.setup.scenario,
                self.setup.kind,
                &p,
                &self.setup.seeds,
                w,
            ) {
                Ok(c) => c,
                Err(e) => {
                    *self.failure.lock().expect("lock") = Some(e);
                    return Ok(f64::INFINITY);
                }
            },
        };
        // The history holds the cost of the point evaluated (the projection, whose factors
        // are recorded and written to the file); only the optimiser sees the penalty that
        // pushes it back into the box.
        let mut h = self.history.lock().expect("history lock");
        h.push(Evaluation { factors, cost });
        let best = h.iter().map(|e| e.cost).fold(f64::INFINITY, f64::min);
        (self.progress)(h.len(), cost, best);
        Ok(cost + w.failure * outside)
    }
}

/// Run the tuning. `progress(evaluations done, this cost, best cost)` after each evaluation.
pub fn tune(
    setup: &TuneSetup,
    progress: &(dyn Fn(usize, f64, f64) + Sync),
) -> Result<TuneOutput, ContestError> {
    let gains = gains(setup.kind);
    if gains.is_empty() {
        return Err(ContestError::Tune(format!(
            "controller `{}` has no gains to tune",
            setup.kind
        )));
    }
    if setup.budget == 0 {
        return Err(ContestError::Tune("the budget must be at least 1".into()));
    }
    if let Some(s) = setup
        .seeds
        .iter()
        .find(|&&s| s == 0 || s > super::TUNING_SEED_MAX)
    {
        return Err(ContestError::Seeds(format!(
            "tuning seed {s} is not a tuning seed (1 ..= {})",
            super::TUNING_SEED_MAX
        )));
    }
    // the start: the base file's gains, factor 1 on every key
    let u0: Vec<f64> = gains
        .iter()
        .map(|g| {
            if !(g.lo <= 1.0 && 1.0 <= g.hi) {
                return Err(ContestError::Tune(format!(
                    "gain `{}`: its bounds [{}, {}] do not contain the base value (factor 1)",
                    g.name, g.lo, g.hi
                )));
            }
            Ok((1.0 / g.lo).ln() / (g.hi / g.lo).ln())
        })
        .collect::<Result<_, _>>()?;
    let mut simplex = vec![u0.clone()];
    for i in 0..u0.len() {
        let mut v = u0.clone();
        v[i] += if v[i] - SIMPLEX_STEP >= 0.0 {
            -SIMPLEX_STEP
        } else {
            SIMPLEX_STEP
        };
        simplex.push(v);
    }
    let problem = Problem {
        setup,
        gains,
        history: Mutex::new(Vec::new()),
        failure: Mutex::new(None),
        progress,
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(0.0)
        .map_err(|e| ContestError::Tune(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(setup.budget as u64))
        .run()
        .map_err(|e| ContestError::Tune(format!("Nelder-Mead: {e}")))?;
    let problem = res
        .problem
        .problem
        .expect("the executor returns its problem");
    if let Some(e) = problem.failure.into_inner().expect("lock") {
        return Err(e);
    }
    let history = problem.history.into_inner().expect("lock");
    let best = history
        .iter()
        .enumerate()
        .min_by(|(i, a), (j, b)| a.cost.total_cmp(&b.cost).then(i.cmp(j)))
        .map(|(_, e)| e.clone())
        .ok_or_else(|| ContestError::Tune("no evaluation was made".into()))?;
    let mut params = apply_factors(&setup.base, gains, &best.factors)?
        .map_err(|e| ContestError::Tune(format!("the best point is refused: {e}")))?;
    let record = TunedBy {
        controller: setup.kind.name().to_string(),
        scenario: setup.scenario_name.clone(),
        length_mm: setup.length_mm,
        base: setup.base_name.clone(),
        seeds: setup.seeds.clone(),
        budget: setup.budget as u32,
        method: METHOD.to_string(),
        weights: setup.weights.to_vec(),
        gains: gains.iter().map(|g| g.name.to_string()).collect(),
        factors: best.factors.clone(),
        cost: best.cost,
        history: history.iter().map(|e| e.cost).collect(),
    };
    params.tuned = Some(record.clone());
    Ok(TuneOutput {
        params,
        record,
        history,
    })
}

/// The TOML text `railmill tune` writes: a header for people, then the parameters with the
/// `[tuned]` record.
pub fn tuned_toml(out: &TuneOutput) -> Result<String, ContestError> {
    let r = &out.record;
    let body = toml::to_string(&out.params).map_err(|e| ContestError::Tune(e.to_string()))?;
    Ok(format!(
        "# railmill controller parameters for `{}`, written by `railmill tune` (docs/contest.md):\n\
         # the base `{}` with the gains {} tuned on `{}` seeds {:?} ({} evaluations; cost {:.6}).\n\
         # Do not edit by hand: the [tuned] record is checked against the gains.\n\n{body}",
        r.controller,
        r.base,
        r.gains.join(", "),
        r.scenario,
        r.seeds,
        r.budget,
        r.cost
    ))
}

/// Relative tolerance of a re-evaluated cost against a recorded one (the runs are
/// deterministic; this only absorbs a different floating-point contraction on another
/// machine).
pub const COST_TOLERANCE: f64 = 1e-9;

/// What [`check_tuned`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct TunedCheck {
    pub recorded_cost: f64,
    pub cost: f64,
    pub replayed: Vec<f64>,
}

/// Check a tuner's output file against its `[tuned]` record:
/// 1. the file is its base with exactly the recorded factors on the declared gains (no other
///    key differs);
/// 2. the recorded cost is the lowest of the recorded history of `budget` evaluations;
/// 3. the cost of the file's gains, re-evaluated at the recorded seeds, equals the recorded
///    cost;
/// 4. the tuning replayed with the recorded inputs on a budget of `replay` evaluations asks
///    for the same first evaluations and gets the same costs.
pub fn check_tuned(p: &ControlParams, replay: usize) -> Result<TunedCheck, ContestError> {
    let bad = |m: String| ContestError::Tune(m);
    let r = p
        .tuned
        .as_ref()
        .ok_or_else(|| bad("no [tuned] record: not a tuner's output".into()))?;
    // the record's controller as the file names it (a name no controller has declares no
    // gains, and is refused below as recorded gains that are not its declared ones)
    let kind = r.controller.parse::<ControllerKind>();
    let gains = kind.as_ref().map_or(&[][..], |&k| gains(k));
    let names: Vec<&str> = gains.iter().map(|g| g.name).collect();
    if r.gains != names || r.factors.len() != gains.len() {
        return Err(bad(format!(
            "recorded gains {:?} are not `{}`'s declared gains {names:?}",
            r.gains, r.controller
        )));
    }
    if r.weights != WEIGHTS.to_vec() || r.method != METHOD {
        return Err(bad(
            "the record's cost weights or method are not the tuner's: re-tune".into(),
        ));
    }
    let base = ControlParams::load(&r.base).map_err(|e| bad(format!("base `{}`: {e}", r.base)))?;
    let mut expect = apply_factors(&base, gains, &r.factors)?
        .map_err(|e| bad(format!("the recorded factors are refused: {e}")))?;
    expect.tuned = p.tuned.clone();
    if &expect != p {
        return Err(bad(format!(
            "the file is not its base `{}` with the recorded factors {:?} on {names:?}: a key differs",
            r.base, r.factors
        )));
    }
    let min = r.history.iter().copied().fold(f64::INFINITY, f64::min);
    if r.history.len() != r.budget as usize || min != r.cost {
        return Err(bad(format!(
            "the recorded cost {} is not the lowest of the {} recorded evaluations (lowest {min}, budget {})",
            r.cost,
            r.history.len(),
            r.budget
        )));
    }
    let sc = tuning_scenario(&r.scenario, r.length_mm)?;
    let mut plain = p.clone();
    plain.tuned = None;
    let kind = kind.map_err(|e| bad(e.to_string()))?;
    let cost = evaluate(&sc, kind, &plain, &r.seeds, &WEIGHTS)?;
    if (cost - r.cost).abs() > COST_TOLERANCE * r.cost.abs().max(1.0) {
        return Err(bad(format!(
            "the gains' cost at seeds {:?} of `{}` is {cost}, the record says {}: the file is not what the tuner wrote, or the plant changed since (re-tune)",
            r.seeds, r.scenario, r.cost
        )));
    }
    let setup = TuneSetup {
        scenario_name: r.scenario.clone(),
        length_mm: r.length_mm,
        scenario: sc,
        kind,
        base_name: r.base.clone(),
        base,
        seeds: r.seeds.clone(),
        budget: replay.min(r.budget as usize),
        weights: WEIGHTS,
    };
    let out = tune(&setup, &|_, _, _| {})?;
    let replayed: Vec<f64> = out.history.iter().map(|e| e.cost).collect();
    for (i, (a, b)) in replayed.iter().zip(&r.history).enumerate() {
        if (a - b).abs() > COST_TOLERANCE * b.abs().max(1.0) {
            return Err(bad(format!(
                "replay: evaluation {i} costs {a}, the record says {b}: the recorded optimisation does not reproduce"
            )));
        }
    }
    Ok(TunedCheck {
        recorded_cost: r.cost,
        cost,
        replayed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_declared_gain_is_a_float_key_of_the_paper_preset_with_factor_one_inside() {
        let p = ControlParams::preset("paper").unwrap();
        for kind in ControllerKind::ALL {
            for g in gains(kind) {
                assert!(g.lo < 1.0 && 1.0 < g.hi, "{kind} {}", g.name);
                for k in g.keys {
                    get_key(&p, k).unwrap_or_else(|e| panic!("{kind} {}: {e}", g.name));
                }
            }
        }
        // factor 1 everywhere is the base itself
        let ones = vec![1.0; FDAFC.len()];
        assert_eq!(apply_factors(&p, FDAFC, &ones).unwrap().unwrap(), p);
        // a factor multiplies every key of its gain
        let q = apply_factors(&p, PI_ADMITTANCE, &[2.0, 0.5])
            .unwrap()
            .unwrap();
        assert_eq!(
            q.pi_admittance.kp_m_per_s_n,
            2.0 * p.pi_admittance.kp_m_per_s_n
        );
        assert_eq!(
            q.pi_admittance.ki_m_per_s2_n,
            0.5 * p.pi_admittance.ki_m_per_s2_n
        );
        // a refused set is reported, not an error of the tuner
        let bad = [gain("x", &["normal.bandwidth_min_hz"], 0.1, 10.0)];
        assert!(apply_factors(&p, &bad, &[10.0]).unwrap().is_err());
    }

    #[test]
    fn log_scale_maps_the_unit_interval_onto_the_bounds() {
        let g = gain("k", &["impedance.k_d_n_per_m"], 0.1, 10.0);
        assert!((factor(&g, 0.0) - 0.1).abs() < 1e-15);
        assert!((factor(&g, 0.5) - 1.0).abs() < 1e-12);
        assert!((factor(&g, 1.0) - 10.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod tuning_runs {
    use super::*;

    /// paper-experiment cut to its first 120 mm (segment X, 50–120 mm): a tuning run in well
    /// under a second.
    fn short() -> (tempdir::Dir, String) {
        let mut sc = Scenario::preset("paper-experiment").unwrap();
        sc.set_length_mm(120.0);
        sc.duration_s = 60.0;
        let dir = tempdir::Dir::new("tune");
        let path = dir.path.join("short.toml");
        std::fs::write(&path, toml::to_string(&sc).unwrap()).unwrap();
        (dir, path.to_string_lossy().into_owned())
    }

    mod tempdir {
        /// A scratch folder removed on drop.
        pub struct Dir {
            pub path: std::path::PathBuf,
        }
        impl Dir {
            pub fn new(tag: &str) -> Self {
                let path = std::env::temp_dir().join(format!(
                    "railmill-{tag}-{}-{:?}",
                    std::process::id(),
                    std::thread::current().id()
                ));
                std::fs::create_dir_all(&path).unwrap();
                Self { path }
            }
        }
        impl Drop for Dir {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.path);
            }
        }
    }

    /// pi-admittance tuned from `paper` on `scenario`, tuning seed 1, with this budget.
    fn pi_admittance_setup(scenario: &str, budget: usize) -> TuneSetup {
        TuneSetup {
            scenario_name: scenario.to_string(),
            length_mm: None,
            scenario: Scenario::load(scenario).unwrap(),
            kind: ControllerKind::PiAdmittance,
            base_name: "paper".into(),
            base: ControlParams::preset("paper").unwrap(),
            seeds: vec![1],
            budget,
            weights: WEIGHTS,
        }
    }

    #[test]
    fn a_tuning_spends_its_budget_keeps_the_best_and_its_output_checks() {
        let (dir, scenario) = short();
        let setup = pi_admittance_setup(&scenario, 5);
        let out = tune(&setup, &|_, _, _| {}).unwrap();
        let r = &out.record;
        assert_eq!(r.history.len(), 5, "the budget is spent exactly");
        let min = r.history.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(r.cost, min);
        assert!(
            r.history.iter().all(|c| c.is_finite() && *c > 0.0),
            "{:?}",
            r.history
        );
        // the first evaluation is the base itself (factor 1 on every gain)
        assert!(
            out.history[0]
                .factors
                .iter()
                .all(|f| (f - 1.0).abs() < 1e-12)
        );
        let base_cost = evaluate(
            &setup.scenario,
            ControllerKind::PiAdmittance,
            &setup.base,
            &[1],
            &WEIGHTS,
        )
        .unwrap();
        assert_eq!(base_cost, r.history[0]);
        // the written file reads back and checks against its record
        let path = dir.path.join("tuned.toml");
        std::fs::write(&path, tuned_toml(&out).unwrap()).unwrap();
        let p = ControlParams::load(path.to_str().unwrap()).unwrap();
        assert_eq!(p, out.params);
        let c = check_tuned(&p, 2).unwrap();
        assert_eq!(c.cost, r.cost);
        assert_eq!(c.replayed, r.history[..2].to_vec());
        // a hand-edited gain fails the check
        let mut edited = p.clone();
        edited.pi_admittance.kp_m_per_s_n *= 1.01;
        let e = check_tuned(&edited, 1).unwrap_err().to_string();
        assert!(e.contains("not its base"), "{e}");
        // so does a hand-edited gain whose record is edited to match
        let mut forged = edited.clone();
        let rec = forged.tuned.as_mut().unwrap();
        let i = rec.gains.iter().position(|g| g == "kp").unwrap();
        rec.factors[i] *= 1.01;
        let e = check_tuned(&forged, 1).unwrap_err().to_string();
        assert!(e.contains("cost") || e.contains("not its base"), "{e}");
        // and a recorded cost that is not the best of the history
        let mut wrong = p.clone();
        wrong.tuned.as_mut().unwrap().cost *= 0.5;
        assert!(check_tuned(&wrong, 1).is_err());
        // a file without a record is not a tuner's output
        assert!(check_tuned(&ControlParams::preset("paper").unwrap(), 1).is_err());
    }

    /// A point the optimiser asks for outside [0, 1]ⁿ is evaluated at its projection: the
    /// history records the projection's factors and that point's own cost (what a file with
    /// those gains re-evaluates to), and only the optimiser sees the penalty w_fail·distance².
    #[test]
    fn a_point_outside_the_box_is_recorded_at_its_projection_with_its_own_cost() {
        let (_dir, scenario) = short();
        let setup = pi_admittance_setup(&scenario, 1);
        let gains = gains(ControllerKind::PiAdmittance);
        let problem = Problem {
            setup: &setup,
            gains,
            history: Mutex::new(Vec::new()),
            failure: Mutex::new(None),
            progress: &|_, _, _| {},
        };
        let u0 = (1.0 / gains[1].lo).ln() / (gains[1].hi / gains[1].lo).ln();
        // kp 0.2 below its lower bound, ki at its base value
        let seen = problem.cost(&vec![-0.2, u0]).unwrap();
        let h = problem.history.into_inner().unwrap();
        assert_eq!(h.len(), 1);
        assert_eq!(
            h[0].factors,
            vec![factor(&gains[0], 0.0), factor(&gains[1], u0)]
        );
        let p = apply_factors(&setup.base, gains, &h[0].factors)
            .unwrap()
            .unwrap();
        let own = evaluate(
            &setup.scenario,
            ControllerKind::PiAdmittance,
            &p,
            &[1],
            &WEIGHTS,
        )
        .unwrap();
        assert_eq!(
            h[0].cost, own,
            "the history holds the projection's own cost"
        );
        let penalty = WEIGHTS.failure * 0.2 * 0.2;
        assert!(
            (seen - own - penalty).abs() < 1e-9 * seen,
            "the optimiser sees {seen} = {own} + {penalty}"
        );
    }
}

#[cfg(test)]
mod shipped {
    use super::*;

    /// Every controller with gains ships a `tuned-<kind>` preset, and each is what the tuner
    /// writes: its base with the recorded factors, its cost re-evaluated at the recorded seeds
    /// equal to the recorded one, the first two evaluations of the optimisation replayed.
    #[test]
    fn shipped_presets_are_the_tuners_output() {
        let names = railmill_control::PRESETS.names();
        for kind in ControllerKind::ALL {
            let name = format!("tuned-{kind}");
            assert_eq!(
                names.contains(&name.as_str()),
                !gains(kind).is_empty(),
                "{kind}: a controller with gains ships a tuned preset, one without does not"
            );
        }
        for name in names.iter().filter(|n| n.starts_with("tuned-")) {
            let p = ControlParams::preset(name).unwrap();
            let r = p
                .tuned
                .as_ref()
                .unwrap_or_else(|| panic!("{name}: no [tuned] record"));
            assert_eq!(format!("tuned-{}", r.controller), *name);
            let c = check_tuned(&p, 2).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(c.replayed.len(), 2.min(r.budget as usize));
        }
    }
}
