//! Controllers side by side on the same held-out seeds of one scenario, with verdicts.
//!
//! Verdicts, for every pair (A, B) in the order given:
//! * both finished every pass: per segment and metric, [`stats::verdict`] on their intervals
//!   ("A beats B on sd_n in Y" only where the intervals separate, else "no difference shown");
//! * one finished every pass and the other did not (a safety stop, a cut-off, a failed
//!   simulation on some seed): the one that finished beats the other on `stops`; its figures
//!   are not compared with figures taken over the other's surviving seeds only;
//! * neither finished every pass: no difference shown on `stops`.

use std::collections::BTreeMap;

use serde::Serialize;

use super::stats::{self, Outcome};
use super::{ControllerSpec, ControllerSummary, Job, Metric, run_jobs, summarise, with_seed};
use crate::scenario::Scenario;

/// One verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    pub a: String,
    pub b: String,
    /// Segment name; empty for `stops`.
    pub segment: String,
    /// A metric name, or `stops` (finishing every pass).
    pub metric: String,
    pub outcome: Outcome,
    /// For people: "pi-admittance beats fdafc on sd_n in Y", "no difference shown …".
    pub text: String,
}

/// The result of [`compare`]: exactly the JSON of `railmill --json compare`.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub scenario: String,
    pub seeds: Vec<u64>,
    pub controllers: BTreeMap<String, ControllerSummary>,
    pub verdicts: Vec<Verdict>,
    /// Controller labels in the order given (the JSON object is sorted by name).
    #[serde(skip)]
    pub order: Vec<String>,
    /// Segment names in the scenario's order.
    #[serde(skip)]
    pub segment_order: Vec<String>,
}

fn text(a: &str, b: &str, metric: &str, segment: &str, o: Outcome) -> String {
    let at = if segment.is_empty() {
        String::new()
    } else {
        format!(" in {segment}")
    };
    match o {
        Outcome::ABeatsB => format!("{a} beats {b} on {metric}{at}"),
        Outcome::BBeatsA => format!("{b} beats {a} on {metric}{at}"),
        Outcome::ALower => format!("{a} is lower than {b} on {metric}{at}"),
        Outcome::AHigher => format!("{a} is higher than {b} on {metric}{at}"),
        Outcome::NoDifferenceShown => {
            format!("no difference shown between {a} and {b} on {metric}{at}")
        }
    }
}

/// The verdicts between every pair of `summaries` (label, summary) in order.
pub fn verdicts(segments: &[String], summaries: &[(&str, &ControllerSummary)]) -> Vec<Verdict> {
    let mut out = Vec::new();
    for (i, (a, sa)) in summaries.iter().enumerate() {
        for (b, sb) in &summaries[i + 1..] {
            let mut push = |segment: &str, metric: &str, outcome| {
                out.push(Verdict {
                    a: a.to_string(),
                    b: b.to_string(),
                    segment: segment.to_string(),
                    metric: metric.to_string(),
                    outcome,
                    text: text(a, b, metric, segment, outcome),
                })
            };
            match (sa.all_completed(), sb.all_completed()) {
                (true, true) => {
                    for seg in segments {
                        for m in Metric::ALL {
                            let outcome = match (sa.get(seg, m), sb.get(seg, m)) {
                                (Some(ea), Some(eb)) => stats::verdict(ea, eb, m.better()),
                                _ => Outcome::NoDifferenceShown,
                            };
                            push(seg, m.name(), outcome);
                        }
                    }
                }
                (true, false) => push("", "stops", Outcome::ABeatsB),
                (false, true) => push("", "stops", Outcome::BBeatsA),
                (false, false) => push("", "stops", Outcome::NoDifferenceShown),
            }
        }
    }
    out
}

/// Run every controller of `controllers` on `seeds` of `sc` (all runs in parallel) and
/// compare them. `done` is called after each run.
pub fn compare(
    sc: &Scenario,
    controllers: &[ControllerSpec],
    seeds: &[u64],
    done: &(dyn Fn() + Sync),
) -> Comparison {
    let jobs: Vec<Job> = controllers
        .iter()
        .flat_map(|c| {
            seeds.iter().map(move |&s| Job {
                scenario: with_seed(sc, s),
                controller: c,
            })
        })
        .collect();
    let runs = run_jobs(&jobs, done);
    let summaries: Vec<(String, ControllerSummary)> = controllers
        .iter()
        .zip(runs.chunks(seeds.len().max(1)))
        .map(|(c, r)| (c.label.clone(), summarise(sc, r)))
        .collect();
    let segment_order: Vec<String> = sc.segments.iter().map(|g| g.name.clone()).collect();
    let refs: Vec<(&str, &ControllerSummary)> =
        summaries.iter().map(|(l, s)| (l.as_str(), s)).collect();
    let verdicts = verdicts(&segment_order, &refs);
    Comparison {
        scenario: sc.name.clone(),
        seeds: seeds.to_vec(),
        order: controllers.iter().map(|c| c.label.clone()).collect(),
        controllers: summaries.into_iter().collect(),
        verdicts,
        segment_order,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contest::stats::Estimate;

    fn summary(values: &[(&str, Metric, f64, f64)], stops: usize) -> ControllerSummary {
        let mut segments = super::super::SegmentEstimates::new();
        for (seg, m, lo, hi) in values {
            segments.entry(seg.to_string()).or_default().insert(
                m.name(),
                Estimate {
                    mean: 0.5 * (lo + hi),
                    ci95: [*lo, *hi],
                    n: 5,
                },
            );
        }
        ControllerSummary {
            segments,
            stops: (0..stops)
                .map(|i| super::super::Stop {
                    seed: 1000 + i as u64,
                    reason: "force-retract".into(),
                    t_s: None,
                    s_mm: None,
                    reaction_complete: Some(true),
                    plant_diverged_at_s: None,
                    message: None,
                })
                .collect(),
        }
    }

    #[test]
    fn verdicts_claim_only_separated_intervals_and_stops_outrank_figures() {
        let a = summary(
            &[
                ("Y", Metric::SdN, 1.0, 1.2),
                ("Y", Metric::P2pN, 10.0, 14.0),
            ],
            0,
        );
        let b = summary(
            &[
                ("Y", Metric::SdN, 1.5, 1.9),
                ("Y", Metric::P2pN, 13.0, 15.0),
            ],
            0,
        );
        let c = summary(&[("Y", Metric::SdN, 0.1, 0.2)], 1);
        let segs = vec!["Y".to_string()];
        let v = verdicts(&segs, &[("a", &a), ("b", &b), ("c", &c)]);
        let find = |x: &str, y: &str, m: &str| {
            v.iter()
                .find(|d| d.a == x && d.b == y && d.metric == m)
                .unwrap()
                .clone()
        };
        let sd = find("a", "b", "sd_n");
        assert_eq!(sd.outcome, Outcome::ABeatsB);
        assert_eq!(sd.text, "a beats b on sd_n in Y");
        assert_eq!(find("a", "b", "p2p_n").outcome, Outcome::NoDifferenceShown);
        // a metric neither reports: no difference shown
        assert_eq!(
            find("a", "b", "normal_error_n").outcome,
            Outcome::NoDifferenceShown
        );
        // c stopped on one seed: its better-looking SD over the surviving seeds is not
        // compared; a and b beat it on stops
        let s = find("a", "c", "stops");
        assert_eq!(s.outcome, Outcome::ABeatsB);
        assert!(!v.iter().any(|d| d.b == "c" && d.metric == "sd_n"));
        // every pair × segment × metric, and one stops verdict per pair with c
        assert_eq!(v.len(), Metric::ALL.len() + 2);
    }
}
