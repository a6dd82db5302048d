//! `railmill compare|tune|ablate|robustness`: the contest between controllers
//! (railmill-sim's `contest` module; the procedure is docs/contest.md).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use railmill_control::{ControlParams, ControllerKind};
use railmill_sim::Scenario;
use railmill_sim::contest::ablate::{Ablation, TABLE_METRICS, ablate as run_ablate, shown};
use railmill_sim::contest::compare::{Comparison, compare as run_compare};
use railmill_sim::contest::robustness::{PERTURBATIONS, Robustness, robustness as run_robustness};
use railmill_sim::contest::stats::{Estimate, Outcome};
use railmill_sim::contest::tune::{
    TuneSetup, WEIGHTS, check_tuned, gains, tune as run_tune, tuned_toml, tuning_scenario,
};
use railmill_sim::contest::{ControllerSpec, Metric, evaluation_seeds, tuning_seeds};

use crate::Ctx;

#[derive(Args)]
pub struct CompareArgs {
    /// Scenario preset name or TOML file.
    #[arg(long, default_value = "paper-experiment")]
    pub scenario: String,
    /// Number of held-out evaluation seeds (seeds 1000, 1001, …), 2 ..= 1000.
    #[arg(long, default_value_t = 10)]
    pub seeds: usize,
    /// Controllers, comma-separated: KIND (the scenario's parameters for it) or KIND@PARAMS
    /// (a controller preset or TOML file). Default: every controller.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Option<Vec<String>>,
}

#[derive(Args)]
pub struct TuneArgs {
    /// Controller kind to tune.
    #[arg(long, required_unless_present = "check")]
    pub controller: Option<String>,
    /// Scenario preset name or TOML file the cost is evaluated on.
    #[arg(long, default_value = "paper-experiment")]
    pub scenario: String,
    /// Number of tuning seeds (seeds 1 ..= N), 1 ..= 999.
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Cut the scenario's machined length to this many mm for the tuning (recorded), 1 ..=
    /// the scenario's length.
    #[arg(long, allow_negative_numbers = true)]
    pub length_mm: Option<f64>,
    /// Cost evaluations (the same for every controller), 1 ..= 10000.
    #[arg(long, default_value_t = 40)]
    pub budget: usize,
    /// Controller parameters to start from (preset name or TOML file); every key that is not
    /// a tuned gain stays as this file has it.
    #[arg(long, default_value = "paper")]
    pub base: String,
    /// Write the tuned controller TOML here (default: print it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead of tuning: check a tuner's output (preset name or file) against its [tuned]
    /// record: the file is its base with the recorded factors, its cost re-evaluated at the
    /// recorded seeds equals the recorded cost, and the optimisation replays.
    #[arg(long, conflicts_with = "controller")]
    pub check: Option<String>,
    /// Evaluations replayed by --check, 1 ..= the recorded budget.
    #[arg(long, default_value_t = 2, requires = "check")]
    pub replay: usize,
}

#[derive(Args)]
pub struct AblateArgs {
    /// Scenario preset name or TOML file.
    #[arg(long, default_value = "paper-experiment")]
    pub scenario: String,
    /// Controller: KIND or KIND@PARAMS.
    #[arg(long, default_value = "fdafc")]
    pub controller: String,
    /// Number of held-out evaluation seeds (seeds 1000, 1001, …), 2 ..= 1000.
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
}

#[derive(Args)]
pub struct RobustnessArgs {
    /// Scenario preset name or TOML file.
    #[arg(long, default_value = "paper-experiment")]
    pub scenario: String,
    /// Controllers, comma-separated (KIND or KIND@PARAMS). Default: every controller.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Option<Vec<String>>,
    /// Number of held-out evaluation seeds (seeds 1000, 1001, …), 2 ..= 1000.
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
}

fn bar(ctx: Ctx, len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(
        Some(len),
        if ctx.json {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    pb.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} runs {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn specs(list: &Option<Vec<String>>) -> anyhow::Result<Vec<ControllerSpec>> {
    let names: Vec<String> = match list {
        Some(l) if !l.is_empty() => l.clone(),
        _ => ControllerKind::ALL.map(|k| k.name().to_string()).to_vec(),
    };
    let mut out: Vec<ControllerSpec> = Vec::new();
    for n in names {
        let s = ControllerSpec::parse(&n)?;
        if out.iter().any(|o| o.label == s.label) {
            anyhow::bail!("--controllers: `{}` is given twice", s.label);
        }
        out.push(s);
    }
    Ok(out)
}

fn est(e: Option<&Estimate>, digits: usize) -> String {
    match e {
        Some(e) => format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            e.mean,
            e.ci95[0],
            e.ci95[1],
            d = digits
        ),
        None => "–".to_string(),
    }
}

fn digits(m: Metric) -> usize {
    match m {
        Metric::OvercutMaxMm => 3,
        _ => 2,
    }
}

/// The comparison as Markdown tables (one per segment) and its verdicts.
pub fn compare_table(c: &Comparison) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "`{}` on {} held-out seeds ({}–{}): mean [95 % interval] over the seeds\n",
        c.scenario,
        c.seeds.len(),
        c.seeds.first().copied().unwrap_or(0),
        c.seeds.last().copied().unwrap_or(0)
    );
    for seg in &c.segment_order {
        let _ = writeln!(out, "Segment {seg}\n");
        let _ = write!(out, "| controller |");
        for m in Metric::ALL {
            let _ = write!(out, " {} |", m.name());
        }
        let _ = writeln!(out, "\n|---|{}", "---|".repeat(Metric::ALL.len()));
        for name in &c.order {
            let s = &c.controllers[name];
            let _ = write!(out, "| `{name}` |");
            for m in Metric::ALL {
                let _ = write!(out, " {} |", est(s.get(seg, m), digits(m)));
            }
            let _ = writeln!(out);
        }
        let _ = writeln!(out);
    }
    for name in &c.order {
        for st in &c.controllers[name].stops {
            let _ = writeln!(
                out,
                "`{name}` did not finish seed {}: {}{}",
                st.seed,
                st.reason,
                match (st.t_s, st.s_mm) {
                    (Some(t), Some(s)) => format!(" at t = {t:.2} s, s = {s:.1} mm"),
                    _ => st
                        .message
                        .clone()
                        .map(|m| format!(": {m}"))
                        .unwrap_or_default(),
                }
            );
        }
    }
    let shown: Vec<&str> = c
        .verdicts
        .iter()
        .filter(|v| v.outcome != Outcome::NoDifferenceShown)
        .map(|v| v.text.as_str())
        .collect();
    let _ = writeln!(
        out,
        "\nVerdicts (intervals that separate): {} of {}; every other pair, metric and segment: no difference shown.",
        shown.len(),
        c.verdicts.len()
    );
    for t in shown {
        let _ = writeln!(out, "- {t}");
    }
    out
}

pub fn compare(ctx: Ctx, a: CompareArgs) -> anyhow::Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    let seeds = evaluation_seeds(a.seeds)?;
    let controllers = specs(&a.controllers)?;
    let pb = bar(ctx, (seeds.len() * controllers.len()) as u64, "compare");
    let c = run_compare(&sc, &controllers, &seeds, &|| pb.inc(1));
    pb.finish_and_clear();
    if ctx.json {
        return crate::output::print_json(&c);
    }
    out!("{}", compare_table(&c));
    Ok(())
}

pub fn tune(ctx: Ctx, a: TuneArgs) -> anyhow::Result<()> {
    if let Some(name) = &a.check {
        let p = ControlParams::load(name)?;
        let budget = p.tuned.as_ref().map(|r| r.budget as usize).unwrap_or(0);
        if !(1..=budget.max(1)).contains(&a.replay) {
            anyhow::bail!(
                "--replay {} is out of range (allowed 1 ..= {budget}, the recorded budget)",
                a.replay
            );
        }
        let r = check_tuned(&p, a.replay).with_context(|| format!("--check {name}"))?;
        if ctx.json {
            return crate::output::print_json(&serde_json::json!({
                "file": name,
                "ok": true,
                "recorded_cost": r.recorded_cost,
                "cost": r.cost,
                "replayed": r.replayed,
            }));
        }
        outln!(
            "{name}: the tuner's output: cost {} re-evaluated = {} recorded; {} evaluations replayed identically",
            r.cost,
            r.recorded_cost,
            r.replayed.len()
        );
        return Ok(());
    }
    let name = a
        .controller
        .as_deref()
        .expect("clap requires --controller without --check");
    let Ok(kind) = name.parse::<ControllerKind>() else {
        anyhow::bail!(
            "unknown controller `{name}` (one of {})",
            ControllerKind::ALL.map(ControllerKind::name).join(", ")
        );
    };
    if gains(kind).is_empty() {
        anyhow::bail!(
            "--controller {kind}: it has no gains to tune (tunable: {})",
            ControllerKind::ALL
                .into_iter()
                .filter(|&k| !gains(k).is_empty())
                .map(ControllerKind::name)
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !(1..=10_000).contains(&a.budget) {
        anyhow::bail!(
            "--budget {} is out of range (allowed 1 ..= 10000)",
            a.budget
        );
    }
    if let Some(out) = &a.out
        && let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        anyhow::bail!(
            "--out {}: the folder {} does not exist",
            out.display(),
            dir.display()
        );
    }
    let setup = TuneSetup {
        scenario_name: a.scenario.clone(),
        length_mm: a.length_mm,
        scenario: tuning_scenario(&a.scenario, a.length_mm)?,
        kind,
        base_name: a.base.clone(),
        base: ControlParams::load(&a.base)?,
        seeds: tuning_seeds(a.seeds)?,
        budget: a.budget,
        weights: WEIGHTS,
    };
    let pb = ProgressBar::with_draw_target(
        Some(a.budget as u64),
        if ctx.json {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        },
    );
    pb.set_style(
        ProgressStyle::with_template(
            "tune {msg} [{bar:40}] {pos}/{len} evaluations {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let t0 = std::time::Instant::now();
    let out = run_tune(&setup, &|n, _c, best| {
        pb.set_position(n as u64);
        pb.set_message(format!("{kind}: best cost {best:.4}"));
    })?;
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let text = tuned_toml(&out)?;
    if let Some(path) = &a.out {
        std::fs::write(path, &text)
            .with_context(|| format!("--out {}: writing", path.display()))?;
    }
    let r = &out.record;
    if ctx.json {
        return crate::output::print_json(&serde_json::json!({
            "controller": r.controller,
            "scenario": r.scenario,
            "base": r.base,
            "seeds": r.seeds,
            "budget": r.budget,
            "gains": r.gains,
            "factors": r.factors,
            "cost": r.cost,
            "start_cost": r.history.first(),
            "history": r.history,
            "wall_s": wall,
            "out": a.out.as_ref().map(|p| p.display().to_string()),
        }));
    }
    match &a.out {
        Some(p) => {
            outln!(
                "tuned `{kind}` on `{}` seeds {:?}: cost {:.4} (start {:.4}) after {} evaluations in {wall:.0} s",
                r.scenario,
                r.seeds,
                r.cost,
                r.history.first().copied().unwrap_or(f64::NAN),
                r.budget
            );
            for (g, f) in r.gains.iter().zip(&r.factors) {
                outln!("  {g}: ×{f:.4} of `{}`", r.base);
            }
            outln!("wrote {}", p.display());
        }
        None => out!("{text}"),
    }
    Ok(())
}

/// Each switch that is on, with the controller that has it off.
type Variants = Vec<(String, ControllerSpec)>;

/// The parameter sets of `kind` with each of its switches turned off, one at a time, and the
/// switches its parameters already have off.
fn switch_variants(
    spec: &ControllerSpec,
    sc: &Scenario,
) -> anyhow::Result<(Variants, Vec<String>)> {
    let kind = spec.kind;
    let base = match &spec.params {
        Some(p) => p.clone(),
        None => ControlParams::load(&railmill_sim::run::params_name(sc, kind))?,
    };
    let mut variants = Vec::new();
    let mut off = Vec::new();
    for sw in railmill_control::switches(kind) {
        if base.switch(kind, sw.name)? {
            let mut p = base.clone();
            p.set_switch(kind, sw.name, false)?;
            variants.push((
                sw.name.to_string(),
                ControllerSpec::with_params(&format!("{} -{}", spec.label, sw.name), kind, p),
            ));
        } else {
            off.push(sw.name.to_string());
        }
    }
    Ok((variants, off))
}

/// The ablation as a Markdown table.
pub fn ablate_table(a: &Ablation) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "`{}` on `{}`, {} held-out seeds: contribution of each switch = metric with the switch off − all on (mean [95 % interval], paired over seeds); * = the interval excludes 0 (positive: the switch lowers the metric)\n",
        a.controller,
        a.scenario,
        a.seeds.len()
    );
    let _ = write!(out, "| switch | segment |");
    for m in TABLE_METRICS {
        let _ = write!(out, " Δ {} |", m.name());
    }
    let _ = writeln!(
        out,
        " pairs |\n|---|---|{}---|",
        "---|".repeat(TABLE_METRICS.len())
    );
    for seg in &a.segment_order {
        let _ = write!(out, "| (all on: values) | {seg} |");
        for m in TABLE_METRICS {
            let _ = write!(out, " {} |", est(a.all_on.get(seg, m), 2));
        }
        let _ = writeln!(out, " {} |", a.seeds.len() - a.all_on.stops.len());
    }
    for s in &a.switches {
        for seg in &a.segment_order {
            let _ = write!(out, "| `{}` | {seg} |", s.switch);
            for m in TABLE_METRICS {
                let e = s.segments.get(seg).and_then(|x| x.get(m.name()));
                let mark = if e.is_some_and(shown) { " *" } else { "" };
                let _ = write!(out, " {}{mark} |", est(e, 3));
            }
            let _ = writeln!(out, " {} |", s.pairs);
        }
        for st in &s.stops {
            let _ = writeln!(
                out,
                "| `{}` off: seed {} stopped | {} | | | | | |",
                s.switch, st.seed, st.reason
            );
        }
    }
    if !a.off_in_params.is_empty() {
        let _ = writeln!(
            out,
            "\nOff in the parameters (not ablated): {}",
            a.off_in_params.join(", ")
        );
    }
    out
}

pub fn ablate(ctx: Ctx, a: AblateArgs) -> anyhow::Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    let seeds = evaluation_seeds(a.seeds)?;
    let spec = ControllerSpec::parse(&a.controller)?;
    let (variants, off) = switch_variants(&spec, &sc)?;
    if variants.is_empty() {
        anyhow::bail!(
            "--controller {}: no switch is on, nothing to ablate",
            a.controller
        );
    }
    let pb = bar(ctx, (seeds.len() * (variants.len() + 1)) as u64, "ablate");
    let r = run_ablate(&sc, &spec, &variants, off, &seeds, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if ctx.json {
        return crate::output::print_json(&r);
    }
    out!("{}", ablate_table(&r));
    Ok(())
}

/// The robustness table, one per controller.
pub fn robustness_table(r: &Robustness) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "`{}` on {} held-out seeds under perturbed plants: finished passes, the safety reaction that ended the others, and the mean over the seeds and segments of each metric (× its unperturbed value)\n",
        r.scenario,
        r.seeds.len()
    );
    let metrics = [Metric::NormalErrorN, Metric::SdN, Metric::P2pN];
    for name in &r.order {
        let _ = writeln!(out, "`{name}`\n");
        let _ = write!(out, "| perturbation | finished | stopped by |");
        for m in metrics {
            let _ = write!(out, " {} |", m.name());
        }
        let _ = writeln!(out, "\n|---|---|---|{}", "---|".repeat(metrics.len()));
        for row in &r.controllers[name] {
            let mut reasons: Vec<String> = row
                .summary
                .stops
                .iter()
                .map(|s| match s.plant_diverged_at_s {
                    Some(_) => format!("{} (then the plant diverged)", s.reason),
                    None => s.reason.clone(),
                })
                .collect();
            reasons.sort();
            reasons.dedup();
            let _ = write!(
                out,
                "| {} | {}/{} | {} |",
                row.perturbation,
                row.finished,
                row.runs,
                if reasons.is_empty() {
                    "–".to_string()
                } else {
                    reasons.join(", ")
                }
            );
            for m in metrics {
                let vals: Vec<f64> = r
                    .segment_order
                    .iter()
                    .filter_map(|s| row.summary.get(s, m).map(|e| e.mean))
                    .collect();
                let ratios: Vec<f64> = r
                    .segment_order
                    .iter()
                    .filter_map(|s| {
                        row.ratio_to_nominal
                            .get(s)
                            .and_then(|x| x.get(m.name()))
                            .copied()
                    })
                    .collect();
                if vals.is_empty() {
                    let _ = write!(out, " – |");
                } else {
                    let v = vals.iter().sum::<f64>() / vals.len() as f64;
                    if ratios.is_empty() {
                        let _ = write!(out, " {v:.2} |");
                    } else {
                        let q = ratios.iter().sum::<f64>() / ratios.len() as f64;
                        let _ = write!(out, " {v:.2} (×{q:.2}) |");
                    }
                }
            }
            let _ = writeln!(out);
        }
        let _ = writeln!(out);
    }
    out
}

pub fn robustness(ctx: Ctx, a: RobustnessArgs) -> anyhow::Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    let seeds = evaluation_seeds(a.seeds)?;
    let controllers = specs(&a.controllers)?;
    let pb = bar(
        ctx,
        (seeds.len() * controllers.len() * PERTURBATIONS.len()) as u64,
        "robustness",
    );
    let r = run_robustness(&sc, &controllers, PERTURBATIONS, &seeds, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if ctx.json {
        return crate::output::print_json(&r);
    }
    out!("{}", robustness_table(&r));
    Ok(())
}

/// Seeds `reproduce` runs every controller on for its intervals and verdicts, by default.
pub const REPRODUCE_SEEDS: usize = 3;

/// The contest part of `reproduce`: every controller on `seeds` held-out seeds of each of
/// `scenarios`, as (JSON `{SCENARIO: comparison}`, Markdown section).
pub fn reproduce_contest(
    ctx: Ctx,
    scenarios: &[&Scenario],
    seeds: usize,
) -> anyhow::Result<(serde_json::Value, String)> {
    let seeds = evaluation_seeds(seeds)?;
    let controllers = specs(&None)?;
    let pb = bar(
        ctx,
        (scenarios.len() * seeds.len() * controllers.len()) as u64,
        "reproduce: controllers on held-out seeds",
    );
    let mut json = serde_json::Map::new();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## Controllers on held-out seeds: 95 % intervals and verdicts\n\nEvery controller on the same {} held-out seeds of each scenario; \"A beats B\" only where the intervals separate (docs/contest.md).\n",
        seeds.len()
    );
    for sc in scenarios {
        let c = run_compare(sc, &controllers, &seeds, &|| pb.inc(1));
        let _ = writeln!(md, "### {}\n\n{}", sc.name, compare_table(&c));
        json.insert(sc.name.clone(), serde_json::to_value(&c)?);
    }
    pb.finish_and_clear();
    Ok((serde_json::Value::Object(json), md))
}
