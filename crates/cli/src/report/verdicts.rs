//! The verdicts of `reproduce`: each of the paper's figures that railmill is held to, beside
//! railmill's figure, with the rule and whether it holds. The report's "Against the paper"
//! section and the JSON's `verdicts` are both made from this one list, and `reproduce --check`
//! fails when any verdict fails.
//!
//! The rules:
//! - calibration: the uncontrolled run (`none`) within ±15 % of the paper's uncontrolled
//!   figures (Tables 2–4 tracking errors; Table 5 mean, SD and peak-to-peak);
//! - reduction: `fdafc` against `none` reduces each error (Tables 2–4) and the resultant SD and
//!   peak-to-peak (Table 5) by at least the paper's reduction, computed from the paper's own
//!   two figures;
//! - mean change: `fdafc` keeps the resultant mean within 4 % of `none`'s (Table 5: the paper's
//!   changes are +3.3 %, +1.4 %, −1.8 %);
//! - baseline: `fdafc` does not do worse than `impedance` or `pi-admittance` on any segment
//!   (mean and maximum tangential and normal error; in the experiment also the resultant SD and
//!   peak-to-peak).

use railmill_control::ControllerKind;
use railmill_sim::{RunResult, SegmentMetrics};
use serde::Serialize;

use super::{find, pget, red};

/// The tolerance of the calibration rule (relative).
pub const CALIBRATION_TOLERANCE: f64 = 0.15;
/// The largest change of the resultant mean `fdafc` may make (percent of `none`'s).
pub const MEAN_CHANGE_PERCENT: f64 = 4.0;

/// One checked figure.
#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    /// Unique and stable: `GROUP.SCENARIO.SEGMENT.QUANTITY[.BASELINE]`.
    pub id: String,
    /// `calibration`, `reduction`, `mean_change` or `baseline`.
    pub group: &'static str,
    pub scenario: &'static str,
    pub segment: String,
    /// What is compared, with its unit in the name (`tangential_error_n`,
    /// `sd_reduction_percent`, …).
    pub quantity: String,
    /// The paper's figure (none for `baseline`: the paper has no figures for the baselines).
    pub paper: Option<f64>,
    /// railmill's figure.
    pub railmill: f64,
    /// What railmill's figure is held to: the paper's figure, or the baseline's in railmill.
    pub reference: f64,
    /// Where [`Self::reference`] comes from: `paper`, `impedance` or `pi-admittance`.
    pub reference_source: &'static str,
    /// The rule, for people: `within ±15 %`, `≥ 95.0 %`, `≤ impedance`, …
    pub rule: String,
    pub pass: bool,
}

fn segment<'a>(
    runs: &'a [RunResult],
    controller: ControllerKind,
    seg: &str,
) -> Option<&'a SegmentMetrics> {
    find(runs, controller).and_then(|r| r.segment(seg))
}

/// Every verdict of the paper-sim (`sim`) and paper-experiment (`exp`) runs, in report order.
pub fn verdicts(p: &toml::Table, sim: &[RunResult], exp: &[RunResult]) -> Vec<Verdict> {
    let mut out = Vec::new();
    let pct = 100.0 * CALIBRATION_TOLERANCE;
    // calibration
    for (runs, scenario, key, segs, quantities) in [
        (
            sim,
            "paper-sim",
            "simulation",
            ["A", "B", "C"],
            &["tangential_error_n", "normal_error_n"][..],
        ),
        (
            exp,
            "paper-experiment",
            "experiment",
            ["X", "Y", "Z"],
            &["mean_n", "sd_n", "p2p_n"][..],
        ),
    ] {
        for seg in segs {
            let Some(m) = segment(runs, ControllerKind::None, seg) else {
                continue;
            };
            for &q in quantities {
                let (Some(t), Some(v)) = (pget(p, &[key, seg, "none", q]), metric(m, q)) else {
                    continue;
                };
                out.push(Verdict {
                    id: format!("calibration.{scenario}.{seg}.{q}"),
                    group: "calibration",
                    scenario,
                    segment: seg.to_string(),
                    quantity: q.to_string(),
                    paper: Some(t),
                    railmill: v,
                    reference: t,
                    reference_source: "paper",
                    rule: format!("within ±{pct:.0} %"),
                    pass: (v / t - 1.0).abs() <= CALIBRATION_TOLERANCE,
                });
            }
        }
    }
    // reductions: simulation
    for seg in ["A", "B", "C"] {
        let (Some(n), Some(f)) = (
            segment(sim, ControllerKind::None, seg),
            segment(sim, ControllerKind::Fdafc, seg),
        ) else {
            continue;
        };
        for q in ["tangential_error_n", "normal_error_n"] {
            let (Some(pn), Some(pc)) = (
                pget(p, &["simulation", seg, "none", q]),
                pget(p, &["simulation", seg, "compound", q]),
            ) else {
                continue;
            };
            let (Some(a), Some(b)) = (metric(n, q), metric(f, q)) else {
                continue;
            };
            out.push(reduction("paper-sim", seg, q, red(pn, pc), red(a, b)));
        }
    }
    // reductions and mean change: experiment
    for seg in ["X", "Y", "Z"] {
        let (Some(n), Some(f)) = (
            segment(exp, ControllerKind::None, seg),
            segment(exp, ControllerKind::Fdafc, seg),
        ) else {
            continue;
        };
        for q in ["sd_n", "p2p_n"] {
            let (Some(pn), Some(pc)) = (
                pget(p, &["experiment", seg, "none", q]),
                pget(p, &["experiment", seg, "compound", q]),
            ) else {
                continue;
            };
            let (Some(a), Some(b)) = (metric(n, q), metric(f, q)) else {
                continue;
            };
            out.push(reduction(
                "paper-experiment",
                seg,
                q,
                red(pn, pc),
                red(a, b),
            ));
        }
        if let (Some(pn), Some(pc)) = (
            pget(p, &["experiment", seg, "none", "mean_n"]),
            pget(p, &["experiment", seg, "compound", "mean_n"]),
        ) {
            let dm = 100.0 * (f.mean_n / n.mean_n - 1.0);
            out.push(Verdict {
                id: format!("mean_change.paper-experiment.{seg}.mean_change_percent"),
                group: "mean_change",
                scenario: "paper-experiment",
                segment: seg.to_string(),
                quantity: "mean_change_percent".into(),
                paper: Some(100.0 * (pc / pn - 1.0)),
                railmill: dm,
                reference: MEAN_CHANGE_PERCENT,
                reference_source: "paper",
                rule: format!("|change| ≤ {MEAN_CHANGE_PERCENT:.0} %"),
                pass: dm.abs() <= MEAN_CHANGE_PERCENT,
            });
        }
    }
    // against the baselines
    for (runs, scenario, segs, exp_figures) in [
        (sim, "paper-sim", ["A", "B", "C"], false),
        (exp, "paper-experiment", ["X", "Y", "Z"], true),
    ] {
        for seg in segs {
            let Some(fm) = segment(runs, ControllerKind::Fdafc, seg) else {
                continue;
            };
            for base in [ControllerKind::Impedance, ControllerKind::PiAdmittance] {
                let Some(b) = segment(runs, base, seg) else {
                    continue;
                };
                let mut qs = vec![
                    "tangential_error_n",
                    "normal_error_n",
                    "max_tangential_error_n",
                    "max_normal_error_n",
                ];
                if exp_figures {
                    qs.extend(["sd_n", "p2p_n"]);
                }
                for q in qs {
                    let (Some(x), Some(y)) = (metric(fm, q), metric(b, q)) else {
                        continue;
                    };
                    out.push(Verdict {
                        id: format!("baseline.{scenario}.{seg}.{q}.{base}"),
                        group: "baseline",
                        scenario,
                        segment: seg.to_string(),
                        quantity: q.to_string(),
                        paper: None,
                        railmill: x,
                        reference: y,
                        reference_source: base.name(),
                        rule: format!("≤ `{base}`"),
                        pass: x <= y,
                    });
                }
            }
        }
    }
    out
}

fn reduction(scenario: &'static str, seg: &str, q: &str, paper: f64, railmill: f64) -> Verdict {
    let quantity = format!("{}_reduction_percent", q.trim_end_matches("_n"));
    Verdict {
        id: format!("reduction.{scenario}.{seg}.{quantity}"),
        group: "reduction",
        scenario,
        segment: seg.to_string(),
        quantity,
        paper: Some(paper),
        railmill,
        reference: paper,
        reference_source: "paper",
        rule: format!("≥ {paper:.2} %"),
        pass: railmill >= paper,
    }
}

/// A segment metric by its JSON name (the quantities the verdicts use).
fn metric(m: &SegmentMetrics, q: &str) -> Option<f64> {
    let v = match q {
        "tangential_error_n" => m.tangential_error_n,
        "normal_error_n" => m.normal_error_n,
        "max_tangential_error_n" => m.max_tangential_error_n,
        "max_normal_error_n" => m.max_normal_error_n,
        "mean_n" => m.mean_n,
        "sd_n" => m.sd_n,
        "p2p_n" => m.p2p_n,
        _ => return None,
    };
    v.is_finite().then_some(v)
}

/// The "Against the paper" section of the report, from [`verdicts`].
pub fn markdown(v: &[Verdict]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("### Against the paper\n\n");
    let failed = v.iter().filter(|x| !x.pass).count();
    let _ = writeln!(
        out,
        "{} of {} verdicts hold{} (`railmill reproduce --check` exits non-zero when one fails; `--json` lists them under `verdicts`).\n",
        v.len() - failed,
        v.len(),
        if failed == 0 {
            String::new()
        } else {
            format!("; {failed} do not (marked **NO**)")
        }
    );
    let yes = |x: &Verdict| if x.pass { "yes" } else { "**NO**" };
    let groups = [
        (
            "calibration",
            "Calibration: the uncontrolled run (`none`) against the paper's uncontrolled figures",
            "paper (N)",
            "railmill `none` (N)",
        ),
        (
            "reduction",
            "FDAFC's reductions (`fdafc` against `none`) against the paper's (from its own two figures)",
            "paper (%)",
            "railmill (%)",
        ),
        (
            "mean_change",
            "The resultant mean under `fdafc` against `none`'s (paper-experiment)",
            "paper (%)",
            "railmill (%)",
        ),
        (
            "baseline",
            "`fdafc` against the baselines (railmill's figures only: the paper has none for them)",
            "baseline (N)",
            "`fdafc` (N)",
        ),
    ];
    for (g, title, paper_col, rm_col) in groups {
        let rows: Vec<&Verdict> = v.iter().filter(|x| x.group == g).collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(out, "{title}:\n");
        let _ = writeln!(
            out,
            "| scenario | segment | quantity | {paper_col} | {rm_col} | rule | holds |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|---|---|");
        for x in rows {
            let shown = if g == "baseline" {
                x.reference
            } else {
                x.paper.unwrap_or(f64::NAN)
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {:.2} | {:.2} | {} | {} |",
                x.scenario,
                x.segment,
                x.quantity,
                shown,
                x.railmill,
                x.rule,
                yes(x)
            );
        }
        out.push('\n');
    }
    out
}
