//! `railmill simulate|reproduce|scenarios|sweep` and `railmill bench sim`.
//!
//! (Long because it holds four commands and their shared output, each a short function.)

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use serde_json::{Map, Value, json};

use railmill_control::ControllerKind;
use railmill_sim::run::{RunOptions, simulate as run_sim};
use railmill_sim::scenario::PRESETS;
use railmill_sim::sweep::{Vary, plan};
use railmill_sim::{RunResult, Scenario, SegmentMetrics};

use crate::Ctx;
use crate::report;

#[derive(Args)]
pub struct SimulateArgs {
    /// Scenario preset name or TOML file.
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// Controller: none, impedance, pi-admittance, pi-admittance-gs, fdafc-normal, fdafc,
    /// fdafc-paper, railmill (default: the scenario's).
    #[arg(long)]
    pub controller: Option<String>,
    /// Write metrics.csv, the trace (CSV and MCAP), a figure of the run (PNG and SVG) and
    /// summary.json into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args)]
pub struct ReproduceArgs {
    /// Report directory.
    #[arg(long, default_value = "railmill-report")]
    pub out: PathBuf,
    /// Skip the PNG/SVG figures (report.md, metrics.csv and traces/*.csv only; figures an
    /// earlier run left in the directory are removed).
    #[arg(long)]
    pub no_figures: bool,
    /// Exit non-zero when any verdict against the paper fails (after writing everything).
    #[arg(long)]
    pub check: bool,
    /// Held-out seeds (1000, 1001, …) every controller also runs on, for the 95 % intervals
    /// and the verdicts between controllers, 2 ..= 1000.
    #[arg(long, default_value_t = crate::cmd_contest::REPRODUCE_SEEDS)]
    pub seeds: usize,
}

#[derive(Args)]
pub struct ScenariosArgs {}

#[derive(Args)]
pub struct SweepArgs {
    /// Scenario preset name or TOML file.
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// Controller (default: the scenario's).
    #[arg(long)]
    pub controller: Option<String>,
    /// KEY=LO:HI:N (absolute) or KEY*=LO:HI:N (times the scenario's value); repeat with
    /// other keys for a grid (at most 10000 points).
    #[arg(long, required = true)]
    pub vary: Vec<String>,
    /// Shorten the machined length to this many mm, 1 ..= the scenario's length (segments
    /// are clipped), for quick studies.
    #[arg(long, allow_negative_numbers = true)]
    pub length_mm: Option<f64>,
    /// Write sweep.csv (a row per point and segment: the varied values, then the segment's
    /// figures) and sweep.json (what --json prints) into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Scenario preset name or TOML file whose pass is timed.
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// Controller for the pass.
    #[arg(long, default_value = "fdafc")]
    pub controller: String,
    /// Number of timed passes (the median is reported).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    pub runs: usize,
}

/// The file that marks an output directory whose writing has not finished.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// Creates `--out` and marks it incomplete, before anything is simulated: an unwritable
/// directory fails at once instead of after the run, and a directory whose writing is cut
/// short (an error, a full disk, a kill) says so.
fn open_out(dir: &std::path::Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let marker = dir.join(INCOMPLETE);
    std::fs::write(
        &marker,
        "railmill is writing this directory, or was stopped while writing it: its files are \
         incomplete or from an earlier run. The file is removed when the writing is done.\n",
    )
    .with_context(|| format!("--out {}: cannot write {}", dir.display(), marker.display()))
}

/// Writes the output with `write`, then removes the marker of [`open_out`]; on an error the
/// marker stays and the error says the directory is incomplete.
fn write_out<T>(
    dir: &std::path::Path,
    write: impl FnOnce() -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let incomplete = || {
        format!(
            "--out {}: the directory is incomplete (marked by its {INCOMPLETE} file)",
            dir.display()
        )
    };
    let v = write().with_context(incomplete)?;
    std::fs::remove_file(dir.join(INCOMPLETE)).with_context(incomplete)?;
    Ok(v)
}

/// The controller `--controller` names.
fn controller_kind(c: &str) -> anyhow::Result<ControllerKind> {
    c.parse().map_err(|_| {
        anyhow::anyhow!(
            "unknown controller `{c}` (one of {})",
            ControllerKind::ALL.map(ControllerKind::name).join(", ")
        )
    })
}

fn segment_json(m: &SegmentMetrics) -> Value {
    json!({
        "tangential_error_n": m.tangential_error_n,
        "normal_error_n": m.normal_error_n,
        "normal_error_own_ref_n": m.normal_error_own_ref_n,
        "max_tangential_error_n": m.max_tangential_error_n,
        "max_normal_error_n": m.max_normal_error_n,
        "tangential_error_bias_n": m.tangential_error_bias_n,
        "tangential_error_varying_n": m.tangential_error_varying_n,
        "normal_error_bias_n": m.normal_error_bias_n,
        "normal_error_varying_n": m.normal_error_varying_n,
        "mean_n": m.mean_n,
        "sd_n": m.sd_n,
        "p2p_n": m.p2p_n,
        "overcut_um": m.overcut_um,
        "overcut_mean_um": m.overcut_mean_um,
        "roughness_ra_um": m.roughness_ra_um,
        "feed_mean_mm_s": m.feed_mean_mm_s,
        "feed_min_mm_s": m.feed_min_mm_s,
        "feed_max_mm_s": m.feed_max_mm_s,
        "machining_time_s": m.machining_time_s,
        "contact_fraction": m.contact_fraction,
        "displacement_error_um": m.displacement_error_um,
        "contact_stiffness_n_per_um": m.contact_stiffness_n_per_um,
        "identification": m.identification,
    })
}

fn segments_json(r: &RunResult) -> Value {
    let mut m = Map::new();
    for s in &r.segments {
        m.insert(s.name.clone(), segment_json(s));
    }
    Value::Object(m)
}

fn progress_bar(ctx: Ctx, len: u64, what: &str) -> indicatif::ProgressBar {
    crate::output::progress(ctx, Some(len), what)
}

pub fn simulate(ctx: Ctx, a: SimulateArgs) -> anyhow::Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    let controller = a
        .controller
        .as_deref()
        .map_or(Ok(sc.control.controller), controller_kind)?;
    if let Some(dir) = &a.out {
        open_out(dir)?;
    }
    let pb = progress_bar(ctx, 1000, &format!("{} / {controller}", sc.name));
    let cb = |f: f64| pb.set_position((f * 1000.0) as u64);
    let t0 = Instant::now();
    let r = run_sim(
        &sc,
        controller,
        &RunOptions {
            trace: a.out.is_some(),
            progress: Some(&cb),
        },
    )?;
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let summary = json!({
        "scenario": r.scenario,
        "controller": r.controller,
        "completed": r.completed,
        "sim_time_s": r.sim_time_s,
        "reached_mm": r.reached_mm,
        "safety_stop": r.safety_stop.map(|st| json!({
            "reason": st.reason_name(),
            "t_s": st.t_s,
            "s_mm": st.s_mm,
            "reaction_complete": st.reaction_complete,
            "in_contact_at_end": st.in_contact_at_end,
            "plant_diverged_at_s": st.plant_diverged_at_s,
        })),
        "wall_s": wall,
        "trace_rate_hz": r.trace.rate_hz,
        "segments": segments_json(&r),
    });
    let mut figures = report::FiguresWritten::default();
    if let Some(dir) = &a.out {
        figures = write_out(dir, || {
            let stem = dir.join(format!("{}-{}", r.scenario, r.controller));
            report::write_trace_csv(&stem.with_extension("csv"), &r.trace)?;
            report::write_trace_mcap(&stem.with_extension("mcap"), &r.trace, &sc.to_toml_string())?;
            report::write_metrics_csv(&dir.join("metrics.csv"), std::slice::from_ref(&r))?;
            let figures = report::write_run_figures(dir, &r);
            let p = dir.join("summary.json");
            std::fs::write(&p, serde_json::to_string_pretty(&summary)?)
                .with_context(|| format!("writing {}", p.display()))?;
            Ok(figures)
        })?;
        for (f, why) in &figures.failed {
            eprintln!(
                "warning: figure {f} not drawn: {why} (the CSV, MCAP and summary are written)"
            );
        }
    }
    if ctx.json {
        return crate::output::print_json(&summary);
    }
    outln!(
        "{} with `{}`: {:.1} s simulated ({}), {:.0} mm reached, {:.2} s wall",
        r.scenario,
        r.controller,
        r.sim_time_s,
        match (&r.safety_stop, r.completed) {
            (Some(st), _) => format!(
                "ended by the safety layer: {} at {:.2} s, {:.1} mm",
                st.reason_name(),
                st.t_s,
                st.s_mm
            ),
            (None, true) => "path done".to_string(),
            (None, false) => "cut off by duration_s".to_string(),
        },
        r.reached_mm,
        wall
    );
    out!("{}", report::peer_table(std::slice::from_ref(&r)));
    if let Some(dir) = &a.out {
        outln!(
            "wrote {}: the trace at {} Hz as CSV and MCAP, metrics.csv, summary.json{}",
            dir.display(),
            r.trace.rate_hz,
            if figures.written.is_empty() {
                String::new()
            } else {
                format!(", figures {}", figures.written.join(", "))
            }
        );
    }
    Ok(())
}

pub fn reproduce(ctx: Ctx, a: ReproduceArgs) -> anyhow::Result<()> {
    let sim_sc = Scenario::preset("paper-sim")?;
    let exp_sc = Scenario::preset("paper-experiment")?;
    railmill_sim::contest::evaluation_seeds(a.seeds).context("--seeds")?;
    let jobs: Vec<(&Scenario, ControllerKind)> = [&sim_sc, &exp_sc]
        .into_iter()
        .flat_map(|s| ControllerKind::ALL.map(move |c| (s, c)))
        .collect();
    open_out(&a.out)?;
    let pb = progress_bar(ctx, 1000 * jobs.len() as u64, "reproduce");
    let done: Vec<AtomicU64> = jobs.iter().map(|_| AtomicU64::new(0)).collect();
    let t0 = Instant::now();
    let results: Vec<anyhow::Result<RunResult>> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, (sc, c))| {
            let cb = |f: f64| {
                done[i].store((f * 1000.0) as u64, Ordering::Relaxed);
                pb.set_position(done.iter().map(|d| d.load(Ordering::Relaxed)).sum());
            };
            run_sim(
                sc,
                *c,
                &RunOptions {
                    trace: true,
                    progress: Some(&cb),
                },
            )
            .with_context(|| format!("{} with `{c}`", sc.name))
        })
        .collect();
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let mut sim = Vec::new();
    let mut exp = Vec::new();
    for r in results {
        let r = r?;
        if r.scenario == "paper-sim" {
            sim.push(r)
        } else {
            exp.push(r)
        }
    }
    let header = format!(
        "Generated by `railmill reproduce` in {wall:.1} s wall ({} runs on {} threads). Scenarios: `paper-sim` ({} mm at {} mm/s, {} Hz control, sensor {} Hz) and `paper-experiment` ({} mm, sensor {} Hz). The plant and its calibration: docs/paper-mapping.md (sim chapter).\n",
        jobs.len(),
        rayon::current_num_threads(),
        sim_sc.length_mm(),
        sim_sc.feed_mm_s(),
        sim_sc.control.rate_hz,
        sim_sc.sensor.rate_hz,
        exp_sc.length_mm(),
        exp_sc.sensor.rate_hz
    );
    let toml_of = |name: &str| {
        if name == exp_sc.name {
            exp_sc.to_toml_string()
        } else {
            sim_sc.to_toml_string()
        }
    };
    let (contest_json, contest_md) =
        crate::cmd_contest::reproduce_contest(ctx, &[&sim_sc, &exp_sc], a.seeds)?;
    let written = write_out(&a.out, || {
        let w = report::write_report(&a.out, &sim, &exp, &header, !a.no_figures, &toml_of)?;
        let mut text = std::fs::read_to_string(&w.report)?;
        text.push_str(&format!("\n{contest_md}"));
        std::fs::write(&w.report, text)
            .with_context(|| format!("writing {}", w.report.display()))?;
        Ok(w)
    })?;
    for (f, why) in &written.figures.failed {
        eprintln!("warning: figure {f} not drawn: {why} (the tables and report.md are written)");
    }
    let verdicts = report::verdicts::verdicts(&report::paper()?, &sim, &exp);
    let failed: Vec<&str> = verdicts
        .iter()
        .filter(|v| !v.pass)
        .map(|v| v.id.as_str())
        .collect();
    if ctx.json {
        let mut v = report::reproduce_json(&sim, &exp);
        if let Value::Object(o) = &mut v {
            o.insert("railmill".into(), build_json());
            o.insert(
                "scenarios".into(),
                json!({
                    "paper-sim": scenario_json(&sim_sc),
                    "paper-experiment": scenario_json(&exp_sc),
                }),
            );
            o.insert("paper".into(), serde_json::to_value(report::paper()?)?);
            o.insert("verdicts".into(), serde_json::to_value(&verdicts)?);
            o.insert(
                "verdicts_summary".into(),
                json!({"total": verdicts.len(), "passed": verdicts.len() - failed.len(), "failed": failed}),
            );
            o.insert(
                "figures".into(),
                json!({
                    "written": written.figures.written,
                    "failed": written.figures.failed.iter().map(|(f, why)| json!({"figure": f, "error": why})).collect::<Vec<_>>(),
                }),
            );
            o.insert("report".into(), json!(written.report.display().to_string()));
            o.insert("contest".into(), contest_json);
        }
        crate::output::print_json(&v)?;
    } else {
        outln!("{header}");
        out!("{}", report::paper_tables(&sim, &exp)?);
        outln!(
            "\n## All controllers: paper-sim\n\n{}",
            report::peer_table(&sim)
        );
        outln!(
            "## All controllers: paper-experiment\n\n{}",
            report::peer_table(&exp)
        );
        outln!("{contest_md}");
        outln!("report: {}", written.report.display());
    }
    if a.check && !failed.is_empty() {
        anyhow::bail!(
            "--check: {} of {} verdicts against the paper fail: {}",
            failed.len(),
            verdicts.len(),
            failed.join(", ")
        );
    }
    Ok(())
}

/// The binary's version and the git revision it was built from (`unknown` outside git).
pub fn build_json() -> Value {
    json!({
        "version": env!("CARGO_PKG_VERSION"),
        "git_revision": env!("RAILMILL_GIT_REVISION"),
    })
}

/// What identifies a scenario's run: its seed and the SHA-256 of its resolved TOML text (the
/// scenario with its `[process]` table laid over its rail, as `to_toml_string` writes it).
fn scenario_json(sc: &Scenario) -> Value {
    use sha2::{Digest, Sha256};
    let text = sc.to_toml_string();
    let hash = Sha256::digest(text.as_bytes());
    let hex: String = hash.iter().map(|b| format!("{b:02x}")).collect();
    json!({
        "name": sc.name,
        "seed": sc.seed,
        "resolved_toml_sha256": hex,
        "rail_edge": sc.rail.edge,
    })
}

pub fn scenarios(ctx: Ctx, _a: ScenariosArgs) -> anyhow::Result<()> {
    let mut list = Vec::new();
    for (name, _) in PRESETS.list {
        let s = Scenario::preset(name)?;
        list.push(json!({
            "name": s.name,
            "description": s.description,
            "rail_edge": s.rail.edge,
            "length_mm": s.length_mm(),
            "feed_mm_s": s.feed_mm_s(),
            "control_rate_hz": s.control.rate_hz,
            "sensor_rate_hz": s.sensor.rate_hz,
            "controller": s.control.controller,
            "segments": s.segments.iter().map(|g| json!({"name": g.name, "from_mm": g.from_mm, "to_mm": g.to_mm})).collect::<Vec<_>>(),
        }));
    }
    if ctx.json {
        return crate::output::print_json(&list);
    }
    for ((name, _), v) in PRESETS.list.iter().zip(&list) {
        let segs: Vec<String> = v["segments"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|g| {
                format!(
                    "{} {}–{}",
                    g["name"].as_str().unwrap_or(""),
                    g["from_mm"],
                    g["to_mm"]
                )
            })
            .collect();
        outln!(
            "{:<18} {}\n{:<18} segments (mm): {}   (railmill presets print scenario/{})",
            name,
            v["description"].as_str().unwrap_or(""),
            "",
            segs.join(", "),
            name
        );
    }
    Ok(())
}

pub fn sweep(ctx: Ctx, a: SweepArgs) -> anyhow::Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    let controller = a
        .controller
        .as_deref()
        .map_or(Ok(sc.control.controller), controller_kind)?;
    let vary: Vec<Vary> = a
        .vary
        .iter()
        .map(|v| Vary::parse(v))
        .collect::<Result<_, _>>()?;
    let points = plan(&sc, &vary, a.length_mm)?;
    if let Some(dir) = &a.out {
        open_out(dir)?;
    }
    let pb = progress_bar(ctx, points.len() as u64, "sweep");
    let results: Vec<anyhow::Result<RunResult>> = points
        .par_iter()
        .map(|(set, s)| {
            let r =
                run_sim(s, controller, &RunOptions::default()).with_context(|| format!("{set:?}"));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut rows = Vec::new();
    for ((set, _), r) in points.iter().zip(results) {
        let r = r?;
        let mut setm = Map::new();
        for (k, v) in set {
            setm.insert(k.clone(), json!(v));
        }
        rows.push((set.clone(), r, setm));
    }
    let out: Vec<Value> = rows.iter().map(|(_, r, setm)| json!({"set": setm, "completed": r.completed, "segments": segments_json(r)})).collect();
    let doc = json!({"scenario": sc.name, "controller": controller, "points": out});
    if let Some(dir) = &a.out {
        write_out(dir, || write_sweep(dir, &rows, &doc))?;
    }
    if ctx.json {
        return crate::output::print_json(&doc);
    }
    let keys: Vec<String> = rows
        .first()
        .map(|(set, _, _)| set.iter().map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    outln!(
        "sweep of {} with `{controller}`: {} points",
        sc.name,
        rows.len()
    );
    outln!(
        "| {} | segment | tangential err (N) | normal err (N) | mean (N) | SD (N) | p2p (N) | overcut (µm) | Ra (µm) |",
        keys.join(" | ")
    );
    outln!(
        "|{}---|---|---|---|---|---|---|---|",
        "---|".repeat(keys.len())
    );
    for (set, r, _) in &rows {
        let vals: Vec<String> = set.iter().map(|(_, v)| format!("{v:.4}")).collect();
        for m in &r.segments {
            outln!(
                "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {:.2} |",
                vals.join(" | "),
                m.name,
                m.tangential_error_n,
                m.normal_error_n,
                m.mean_n,
                m.sd_n,
                m.p2p_n,
                m.overcut_um,
                m.roughness_ra_um
            );
        }
    }
    Ok(())
}

/// One point of a sweep: the varied keys' values, the run, the values as JSON.
type SweepRow = (Vec<(String, f64)>, RunResult, Map<String, Value>);

/// sweep.csv (a row per point and segment) and sweep.json in `dir`.
fn write_sweep(dir: &std::path::Path, rows: &[SweepRow], doc: &Value) -> anyhow::Result<()> {
    let p = dir.join("sweep.csv");
    let mut w = csv::Writer::from_path(&p).with_context(|| format!("writing {}", p.display()))?;
    let mut header_done = false;
    for (set, r, _) in rows {
        for m in &r.segments {
            let Value::Object(obj) = segment_json(m) else {
                continue;
            };
            if !header_done {
                let mut h: Vec<String> = set.iter().map(|(k, _)| k.clone()).collect();
                h.push("completed".into());
                h.push("segment".into());
                h.extend(obj.keys().cloned());
                w.write_record(&h)?;
                header_done = true;
            }
            let mut row: Vec<String> = set.iter().map(|(_, v)| format!("{v:?}")).collect();
            row.push(r.completed.to_string());
            row.push(m.name.clone());
            row.extend(obj.values().map(|v| v.to_string()));
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    let j = dir.join("sweep.json");
    std::fs::write(&j, serde_json::to_string_pretty(doc)?)
        .with_context(|| format!("writing {}", j.display()))?;
    Ok(())
}

pub fn bench(ctx: Ctx, a: BenchArgs) -> anyhow::Result<()> {
    let controller = controller_kind(&a.controller)?;
    if a.runs == 0 {
        anyhow::bail!("--runs must be at least 1");
    }
    let sc = Scenario::load(&a.scenario)?;
    let mut walls = Vec::with_capacity(a.runs);
    let mut cpus = Vec::with_capacity(a.runs);
    let mut last = None;
    for _ in 0..a.runs {
        let t0 = Instant::now();
        let c0 = railmill_robot::timing::thread_cpu_ns();
        let r = run_sim(&sc, controller, &RunOptions::default())?;
        cpus.push((railmill_robot::timing::thread_cpu_ns() - c0) as f64 * 1e-9);
        walls.push(t0.elapsed().as_secs_f64());
        last = Some(r);
    }
    walls.sort_by(f64::total_cmp);
    cpus.sort_by(f64::total_cmp);
    let wall = walls[walls.len() / 2];
    // the pass's own CPU time: on a shared machine the wall time also holds the waits for a core
    let cpu = cpus[cpus.len() / 2];
    let r = last.expect("runs ≥ 1");
    let mut out = json!({
        "scenario": sc.name,
        "controller": a.controller,
        "runs": a.runs,
        "wall_s": wall,
        "realtime_factor": r.sim_time_s / wall,
        "cpu_s": cpu,
        "realtime_factor_cpu": r.sim_time_s / cpu,
        "physics_step_ns": wall / r.physics_steps as f64 * 1e9,
        "sim_time_s": r.sim_time_s,
        "control_cycles": r.control_cycles,
        "physics_steps": r.physics_steps,
        "completed": r.completed,
    });
    if sc.name == "paper-sim" {
        // the key earlier versions reported
        out["paper_sim_wall_s"] = json!(wall);
    }
    if ctx.json {
        return crate::output::print_json(&out);
    }
    outln!(
        "{} with `{}` ({:.0} s simulated, {} control cycles, {} physics steps): median {:.3} s wall ({:.3} s CPU) over {} runs; {:.0}× real time; {:.0} ns per physics step",
        sc.name,
        a.controller,
        r.sim_time_s,
        r.control_cycles,
        r.physics_steps,
        wall,
        cpu,
        a.runs,
        r.sim_time_s / wall,
        wall / r.physics_steps as f64 * 1e9
    );
    Ok(())
}
