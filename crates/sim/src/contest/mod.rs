//! The contest between controllers: every controller run on the same seeds of the same
//! scenario, its per-segment metrics summarised as a mean and a 95 % confidence interval over
//! the seeds, and verdicts that claim a difference only where the intervals separate.
//!
//! Generic over scenarios and controllers: a scenario is any [`Scenario`] (its segments are
//! the ones reported), a controller any [`ControllerSpec`] (a controller kind and its
//! parameters). Nothing here knows the plant; a run is [`crate::run::simulate_with`].
//!
//! * [`stats`]: means, intervals, paired differences, the verdict rule;
//! * [`compare`]: controllers side by side on held-out seeds;
//! * [`tune`]: one tuning procedure for every controller;
//! * [`ablate`]: what each switch of a controller contributes;
//! * [`robustness`]: stability and degradation under perturbed plants.
//!
//! The procedure (cost, budget, seed sets, interval method) is documented in `docs/contest.md`.

pub mod ablate;
pub mod compare;
pub mod robustness;
pub mod stats;
pub mod tune;

use rayon::prelude::*;
use serde::Serialize;

use railmill_control::{ControlParams, ControllerKind};

use crate::metrics::SegmentMetrics;
use crate::result::RunResult;
use crate::run::{RunOptions, simulate_with};
use crate::scenario::Scenario;
use stats::{Better, Estimate};

/// Seeds `1 ..= TUNING_SEED_MAX` are for tuning; evaluation seeds start at
/// [`EVALUATION_SEED_BASE`]: the two sets never meet.
pub const TUNING_SEED_MAX: u64 = 999;
/// The first evaluation (held-out) seed.
pub const EVALUATION_SEED_BASE: u64 = 1000;
/// Most seeds one command runs per condition.
pub const MAX_SEEDS: usize = 1000;

/// The tuning seeds `1 ..= k`.
pub fn tuning_seeds(k: usize) -> Result<Vec<u64>, ContestError> {
    if k == 0 || k as u64 > TUNING_SEED_MAX {
        return Err(ContestError::Seeds(format!(
            "{k} tuning seeds: allowed 1 ..= {TUNING_SEED_MAX} (tuning seeds are 1 ..= {TUNING_SEED_MAX})"
        )));
    }
    Ok((1..=k as u64).collect())
}

/// The held-out evaluation seeds `1000 .. 1000 + n`, disjoint from every tuning seed.
pub fn evaluation_seeds(n: usize) -> Result<Vec<u64>, ContestError> {
    if !(stats::MIN_SEEDS..=MAX_SEEDS).contains(&n) {
        return Err(ContestError::Seeds(format!(
            "{n} evaluation seeds: allowed {} ..= {MAX_SEEDS} (a 95 % interval needs at least {})",
            stats::MIN_SEEDS,
            stats::MIN_SEEDS
        )));
    }
    Ok((EVALUATION_SEED_BASE..EVALUATION_SEED_BASE + n as u64).collect())
}

/// What can go wrong in a contest.
#[derive(Debug, thiserror::Error)]
pub enum ContestError {
    #[error("seeds: {0}")]
    Seeds(String),
    #[error("controller `{spec}`: {message}")]
    Controller { spec: String, message: String },
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    #[error(transparent)]
    Sweep(#[from] crate::sweep::SweepError),
    #[error("{0}")]
    Tune(String),
    #[error("{0}")]
    Ablate(String),
}

/// The six metrics every segment reports in a contest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Mean |F_t − f_dt|, N.
    TangentialErrorN,
    /// Mean |F_n − F_dd|, N.
    NormalErrorN,
    /// Mean resultant force, N.
    MeanN,
    /// SD of the resultant force, N.
    SdN,
    /// Peak-to-peak of the resultant force, N.
    P2pN,
    /// Deepest cut beyond the intended surface, mm.
    OvercutMaxMm,
}

impl Metric {
    pub const ALL: [Metric; 6] = [
        Metric::TangentialErrorN,
        Metric::NormalErrorN,
        Metric::MeanN,
        Metric::SdN,
        Metric::P2pN,
        Metric::OvercutMaxMm,
    ];
    /// The metric's key in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Metric::TangentialErrorN => "tangential_error_n",
            Metric::NormalErrorN => "normal_error_n",
            Metric::MeanN => "mean_n",
            Metric::SdN => "sd_n",
            Metric::P2pN => "p2p_n",
            Metric::OvercutMaxMm => "overcut_max_mm",
        }
    }
    /// Its value in one segment of one run.
    pub fn of(self, m: &SegmentMetrics) -> f64 {
        match self {
            Metric::TangentialErrorN => m.tangential_error_n,
            Metric::NormalErrorN => m.normal_error_n,
            Metric::MeanN => m.mean_n,
            Metric::SdN => m.sd_n,
            Metric::P2pN => m.p2p_n,
            Metric::OvercutMaxMm => m.overcut_um * 1e-3,
        }
    }
    /// Which way is better: lower for errors, spread and overcut; the mean force is a level.
    pub fn better(self) -> Better {
        match self {
            Metric::MeanN => Better::Neither,
            _ => Better::Lower,
        }
    }
}

/// A controller in a contest: a kind and its parameters.
#[derive(Debug, Clone)]
pub struct ControllerSpec {
    /// The name it is reported under (what the user wrote: `pi-admittance`,
    /// `fdafc@my-gains.toml`).
    pub label: String,
    /// The controller.
    pub kind: ControllerKind,
    /// Its parameters; `None` = the scenario's (`control.params`, resolved per kind).
    pub params: Option<ControlParams>,
}

impl ControllerSpec {
    /// `KIND` (the scenario's parameters for it) or `KIND@PARAMS` (a controller preset name
    /// or TOML file).
    pub fn parse(spec: &str) -> Result<Self, ContestError> {
        let err = |message: String| ContestError::Controller {
            spec: spec.to_string(),
            message,
        };
        let (kind, params) = match spec.split_once('@') {
            Some((k, p)) => (k.trim(), Some(p.trim())),
            None => (spec.trim(), None),
        };
        let Ok(kind) = kind.parse::<ControllerKind>() else {
            return Err(err(format!(
                "unknown controller `{kind}` (one of {}; KIND or KIND@PARAMS)",
                ControllerKind::ALL.map(ControllerKind::name).join(", ")
            )));
        };
        let params = match params {
            Some(p) => Some(ControlParams::load(p).map_err(|e| err(e.to_string()))?),
            None => None,
        };
        Ok(Self {
            label: spec.trim().to_string(),
            kind,
            params,
        })
    }
    /// A spec with explicit parameters.
    pub fn with_params(label: &str, kind: ControllerKind, params: ControlParams) -> Self {
        Self {
            label: label.to_string(),
            kind,
            params: Some(params),
        }
    }
}

/// One run of a contest: the seed and what came of it.
#[derive(Debug, Clone)]
pub struct SeedRun {
    pub seed: u64,
    /// The run, or the error that ended it (a diverged simulation).
    pub result: Result<RunResult, String>,
}

/// How a run that did not finish the pass ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stop {
    pub seed: u64,
    /// `force-retract`, `oscillation-retract`, `stale-retract`, `hold` (a safety stop),
    /// `cut-off` (duration_s ran out) or `error` (the simulation failed).
    pub reason: String,
    /// When and where, where known.
    pub t_s: Option<f64>,
    pub s_mm: Option<f64>,
    /// For a safety stop: its reaction (feed to zero, retract) finished.
    pub reaction_complete: Option<bool>,
    /// For a safety stop: the simulated plant diverged after it latched, at this time, s
    /// (the run ended there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_diverged_at_s: Option<f64>,
    /// The error text, for `error`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

impl SeedRun {
    /// The completed pass, if the run finished it without a safety stop.
    pub fn completed(&self) -> Option<&RunResult> {
        match &self.result {
            Ok(r) if r.completed && r.safety_stop.is_none() => Some(r),
            _ => None,
        }
    }
    /// How the run failed to finish the pass, if it did.
    pub fn stop(&self) -> Option<Stop> {
        match &self.result {
            Err(e) => Some(Stop {
                seed: self.seed,
                reason: "error".into(),
                t_s: None,
                s_mm: None,
                reaction_complete: None,
                plant_diverged_at_s: None,
                message: Some(e.clone()),
            }),
            Ok(r) => match (&r.safety_stop, r.completed) {
                (Some(st), _) => Some(Stop {
                    seed: self.seed,
                    reason: st.reason_name().into(),
                    t_s: Some(st.t_s),
                    s_mm: Some(st.s_mm),
                    reaction_complete: Some(st.reaction_complete),
                    plant_diverged_at_s: st.plant_diverged_at_s,
                    message: None,
                }),
                (None, false) => Some(Stop {
                    seed: self.seed,
                    reason: "cut-off".into(),
                    t_s: Some(r.sim_time_s),
                    s_mm: Some(r.reached_mm),
                    reaction_complete: None,
                    plant_diverged_at_s: None,
                    message: None,
                }),
                (None, true) => None,
            },
        }
    }
}

/// One run to do: a scenario (its seed set), a controller.
pub struct Job<'a> {
    pub scenario: Scenario,
    pub controller: &'a ControllerSpec,
}

/// The scenario `sc` with seed `seed` (every random draw of the run follows it).
pub fn with_seed(sc: &Scenario, seed: u64) -> Scenario {
    let mut s = sc.clone();
    s.set_seed(seed);
    s
}

/// Run every job in parallel (rayon); results in job order. `done` is called after each.
pub fn run_jobs(jobs: &[Job], done: &(dyn Fn() + Sync)) -> Vec<SeedRun> {
    jobs.par_iter()
        .map(|j| {
            let r = simulate_with(
                &j.scenario,
                j.controller.kind,
                j.controller.params.as_ref(),
                &RunOptions::default(),
            )
            .map_err(|e| e.to_string());
            done();
            SeedRun {
                seed: j.scenario.seed,
                result: r,
            }
        })
        .collect()
}

/// `controller` on `seeds` of `sc`.
pub fn run_seeds(
    sc: &Scenario,
    controller: &ControllerSpec,
    seeds: &[u64],
    done: &(dyn Fn() + Sync),
) -> Vec<SeedRun> {
    let jobs: Vec<Job> = seeds
        .iter()
        .map(|&s| Job {
            scenario: with_seed(sc, s),
            controller,
        })
        .collect();
    run_jobs(&jobs, done)
}

/// A metric's estimate in every segment: `segments[SEG][METRIC]`.
pub type SegmentEstimates =
    std::collections::BTreeMap<String, std::collections::BTreeMap<&'static str, Estimate>>;

/// One controller over its seeds.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    /// Per segment, per metric: mean and 95 % interval over the completed runs (empty when
    /// fewer than two runs completed).
    pub segments: SegmentEstimates,
    /// The runs that did not finish the pass.
    pub stops: Vec<Stop>,
}

impl ControllerSummary {
    /// Every run finished its pass.
    pub fn all_completed(&self) -> bool {
        self.stops.is_empty()
    }
    /// The estimate of `metric` in `segment`.
    pub fn get(&self, segment: &str, metric: Metric) -> Option<&Estimate> {
        self.segments.get(segment)?.get(metric.name())
    }
}

/// The value of every metric in every segment of `sc`, one vector per (segment, metric) over
/// the completed runs, in run order.
pub fn metric_values(sc: &Scenario, runs: &[&RunResult]) -> Vec<(String, Metric, Vec<f64>)> {
    let mut out = Vec::new();
    for g in &sc.segments {
        for m in Metric::ALL {
            let v = runs
                .iter()
                .filter_map(|r| r.segment(&g.name).map(|s| m.of(s)))
                .collect();
            out.push((g.name.clone(), m, v));
        }
    }
    out
}

/// Summarise the runs of one controller on `sc`.
pub fn summarise(sc: &Scenario, runs: &[SeedRun]) -> ControllerSummary {
    let done: Vec<&RunResult> = runs.iter().filter_map(SeedRun::completed).collect();
    let mut segments = SegmentEstimates::new();
    for (seg, m, v) in metric_values(sc, &done) {
        if let Ok(e) = stats::estimate(&v) {
            segments.entry(seg).or_default().insert(m.name(), e);
        }
    }
    ControllerSummary {
        segments,
        stops: runs.iter().filter_map(SeedRun::stop).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// paper-experiment cut to its first 150 mm (segment X from 50 mm).
    fn short() -> Scenario {
        let mut sc = Scenario::preset("paper-experiment").unwrap();
        sc.set_length_mm(150.0);
        sc.duration_s = 80.0;
        sc
    }

    #[test]
    fn seed_sets_are_disjoint_and_bounded() {
        let t = tuning_seeds(TUNING_SEED_MAX as usize).unwrap();
        let e = evaluation_seeds(MAX_SEEDS).unwrap();
        assert!(t.iter().all(|s| !e.contains(s)));
        assert_eq!(e[0], EVALUATION_SEED_BASE);
        assert!(tuning_seeds(0).is_err() && tuning_seeds(1000).is_err());
        assert!(evaluation_seeds(1).is_err() && evaluation_seeds(MAX_SEEDS + 1).is_err());
    }

    /// A contest seed is the scenario as a file with that `seed` reads: it reseeds the burr
    /// field and the edge error as well as the sensor, so that held-out seeds are other rails.
    #[test]
    fn a_contest_seed_reseeds_the_process_as_the_file_would() {
        let sc = Scenario::preset("paper-experiment").unwrap();
        let mut v: toml::Value = toml::from_str(&sc.to_toml_string()).unwrap();
        v.as_table_mut()
            .unwrap()
            .insert("seed".into(), toml::Value::Integer(1234));
        let from_file = Scenario::from_toml_value(v, "test").unwrap();
        let s = with_seed(&sc, 1234);
        assert_eq!(s.process.seed, 1234);
        assert_eq!(s, from_file);
    }

    #[test]
    fn controller_specs_name_kind_and_parameters() {
        let s = ControllerSpec::parse("pi-admittance@paper").unwrap();
        assert_eq!(
            (s.label.as_str(), s.kind),
            ("pi-admittance@paper", ControllerKind::PiAdmittance)
        );
        assert!(s.params.is_some());
        assert!(ControllerSpec::parse("fdafc").unwrap().params.is_none());
        let e = ControllerSpec::parse("pid").unwrap_err().to_string();
        assert_eq!(
            e,
            "controller `pid`: unknown controller `pid` (one of none, impedance, pi-admittance, \
             pi-admittance-gs, fdafc-normal, fdafc, fdafc-paper, railmill; KIND or KIND@PARAMS)"
        );
        let e = ControllerSpec::parse("fdafc@nowhere.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("nowhere.toml"), "{e}");
    }

    /// A normal pass of the twin finishes for every controller but `fdafc-paper`; 40 ms of
    /// loop delay makes fdafc's force loop a limit cycle that the oscillation detector ends in
    /// a controlled retract. `fdafc-paper`, the paper's algorithm as printed, does not regulate
    /// the twin (docs/fdafc.md, "fdafc-paper on the experiment twin"): with the `paper`
    /// preset's impedance the paper's condition C_d² < M_dK_d leaves its contact mode a
    /// damping ratio of about 0.1, and it oscillates at 3–5 Hz and is retracted, named and out
    /// of contact, before segment X; its tuned preset (the best set the tuner evaluated, every
    /// one of which had a safety stop) bounces on and off the edge at about 1 Hz and is
    /// retracted the same way. When a re-tuning finds a set that regulates, the last
    /// assertions fail and must say so.
    #[test]
    fn a_normal_pass_finishes_for_every_controller_and_a_delayed_loop_retracts() {
        let sc = short();
        let specs: Vec<ControllerSpec> = ControllerKind::ALL
            .iter()
            .map(|c| ControllerSpec::parse(c.name()).unwrap())
            .collect();
        let delayed = crate::sweep::apply(&sc, "sensor.delay_ms", 40.0, false).unwrap();
        let fdafc = ControllerSpec::parse("fdafc").unwrap();
        let paper = ControllerSpec::parse("fdafc-paper@paper").unwrap();
        let mut jobs: Vec<Job> = specs
            .iter()
            .map(|c| Job {
                scenario: with_seed(&sc, 1000),
                controller: c,
            })
            .collect();
        jobs.push(Job {
            scenario: with_seed(&delayed, 1000),
            controller: &fdafc,
        });
        jobs.push(Job {
            scenario: with_seed(&sc, 1000),
            controller: &paper,
        });
        let runs = run_jobs(&jobs, &|| {});
        let (normal, extra) = runs.split_at(ControllerKind::ALL.len());
        let (delayed_run, paper_run) = (&extra[0], &extra[1]);
        for (c, r) in ControllerKind::ALL.iter().zip(normal) {
            if *c != ControllerKind::FdafcPaper {
                assert!(r.completed().is_some(), "{c}: {:?}", r.stop());
            }
        }
        // A controlled retract: named, its reaction finished, out of contact, the run ended
        // soon after.
        let retracted = |r: &SeedRun, what: &str| {
            let st = r.stop().unwrap_or_else(|| panic!("{what}: finished"));
            assert_eq!(st.reason, "oscillation-retract", "{what}: {st:?}");
            assert_eq!(st.reaction_complete, Some(true), "{what}");
            let rr = r.result.as_ref().unwrap();
            let ss = rr.safety_stop.unwrap();
            assert!(!ss.in_contact_at_end, "{what}");
            assert!(
                rr.sim_time_s < ss.t_s + crate::run::SAFETY_STOP_AFTER_S,
                "{what}"
            );
            ss
        };
        // 40 ms of loop delay: fdafc's loop oscillates, long before any force limit
        retracted(delayed_run, "fdafc, 40 ms delay");
        let s = summarise(&sc, std::slice::from_ref(delayed_run));
        assert!(s.segments.is_empty() && s.stops.len() == 1);
        // fdafc-paper with the paper preset: retracted before segment X begins (50 mm)
        let ss = retracted(paper_run, "fdafc-paper@paper");
        assert!(ss.s_mm < 50.0, "{ss:?}");
        // fdafc-paper tuned: its bounce on and off the edge is retracted before segment X
        let i = ControllerKind::ALL
            .iter()
            .position(|c| *c == ControllerKind::FdafcPaper)
            .unwrap();
        let ss = retracted(
            &normal[i],
            "fdafc-paper tuned (regulates now? update this test and docs/fdafc.md)",
        );
        assert!(ss.s_mm < 50.0, "{ss:?}");
    }
}
