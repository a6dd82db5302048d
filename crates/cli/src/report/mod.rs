//! The `reproduce` report: Tables 2–5 with the paper's figures beside railmill's, a peer table
//! of every controller, CSV traces, and figures equivalent to Figs. 5–10 and 12.

pub mod figures;
mod trace_figures;
pub mod verdicts;

pub use trace_figures::{
    ENTRY_MM, FIGURE_STEMS, FiguresWritten, caption, entry_window, write_figures, write_run_figures,
};

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use railmill_control::ControllerKind;
use railmill_sim::{RunResult, Trace};
use serde_json::{Map, Value, json};

/// The paper's figures (a copy of shared/paper/tables.toml kept in the repository).
pub const PAPER_TABLES: &str = include_str!("../../../../presets/paper/tables.toml");

/// The paper's figures, parsed.
pub fn paper() -> anyhow::Result<toml::Table> {
    PAPER_TABLES
        .parse::<toml::Table>()
        .context("presets/paper/tables.toml")
}

pub(crate) fn pget(p: &toml::Table, path: &[&str]) -> Option<f64> {
    let mut cur: &toml::Value = p.get(path[0])?;
    for k in &path[1..] {
        cur = cur.get(k)?;
    }
    cur.as_float()
        .or_else(|| cur.as_integer().map(|i| i as f64))
}

pub(crate) fn find(runs: &[RunResult], controller: ControllerKind) -> Option<&RunResult> {
    runs.iter().find(|r| r.controller == controller)
}

/// The `reproduce --json` object of the issue.
pub fn reproduce_json(sim: &[RunResult], exp: &[RunResult]) -> Value {
    let mut simulation = Map::new();
    for seg in ["A", "B", "C"] {
        let mut per = Map::new();
        for c in ControllerKind::ALL {
            if let Some(m) = find(sim, c).and_then(|r| r.segment(seg)) {
                per.insert(
                    c.to_string(),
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
                    }),
                );
            }
        }
        simulation.insert(seg.to_string(), Value::Object(per));
    }
    let mut experiment = Map::new();
    for seg in ["X", "Y", "Z"] {
        let mut per = Map::new();
        for c in ControllerKind::ALL {
            if let Some(m) = find(exp, c).and_then(|r| r.segment(seg)) {
                per.insert(
                    c.to_string(),
                    json!({"mean_n": m.mean_n, "sd_n": m.sd_n, "p2p_n": m.p2p_n}),
                );
            }
        }
        experiment.insert(seg.to_string(), Value::Object(per));
    }
    json!({"simulation": simulation, "experiment": experiment})
}

pub(crate) fn red(before: f64, after: f64) -> f64 {
    if before.abs() < 1e-12 {
        0.0
    } else {
        100.0 * (1.0 - after / before)
    }
}

fn f2(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.2}"),
        _ => "–".to_string(),
    }
}

/// What Tables 2–4 are, on which plant, and what to read next (the report's note before them).
const NOTE_SIM: &str = "**Tables 2–4: what they are.** The plant is the co-simulation replica of \
Section 5.2 (`paper-sim`): railmill-sim's 7-DOF arm on its linear axis cutting a penalty \
contact along the `paper-sim` rail (burr field, edge error, thin-edge stiffness), not a twin of \
a real cell. Each figure is the mean |F − F_ref| over the segment (N), tangential and normal, \
at the control rate. The paper's \"without force control\" is railmill's `none` (the robot \
follows the program; the path stands off the real edge by the misalignment knots, 1.55 / 3.0 / \
1.75–1.58 mm in A / B / C, which is how `none` is calibrated to the paper's uncontrolled \
figures), \"normal force control only\" is `fdafc-normal`, \"compound\" is `fdafc`. The \
displacement error is the mean normal error over the local contact stiffness. **Overcut** (the \
peer tables' `overcut`, 0.6–1.6 mm under force control): a force loop holds the force, i.e. the \
depth into burr plus stock, so where the burr is lower than its mean the cutter goes deeper \
than the programmed surface; in A the misalignment is met at the blade's end before the loop \
reacts. Read next: `docs/paper-mapping.md` in the repository, the sim chapter (calibration, \
the `overcut` row) and the control chapter (the controllers).\n\n";

/// What Table 5 is, on which plant, and what to read next (the report's note before it).
const NOTE_EXP: &str = "**Table 5: what it is.** The paper measured a real cell (a six-axis \
sensor at 100 Hz). railmill's `paper-experiment` is the same simulated plant set to the \
experiment: a 1000 mm mid-blade section of the `paper-experiment` rail, the sensor at 100 Hz, \
the burr field (mean 0.65 mm, SD 0.36 mm, kept within 0–1.262 mm) calibrated so that `none` \
matches the paper's uncontrolled row. So the `none` rows agree by construction (the \
calibration verdicts below check it), and the `fdafc` rows are what the controller does on the \
twin of the real cell (the robot behind a position interface with its delay, a compliant \
structure, the linear axis, the sensor chain with its noise; the tooth forces tooth-averaged). \
The simulated SD under `fdafc` (about 1 N) is **not** comparable to the paper's measured 7.57 N: \
the controlled figures depend strongly on the burr field's correlation length, which the \
uncontrolled calibration does not identify and which is a set value (docs/plant.md). The verdicts compare the reductions (%) and the change of \
the mean, not the SDs themselves. Under `fdafc` the resultant stays at its reference, so the \
mean change is that reference against `none`'s mean in each segment. The flat stretches of the \
uncontrolled force in Fig. 12 are where the burr field reaches its bounds (0 and 1.262 mm): the \
robot follows the program, so the depth of cut, and with it the force, is constant there. \
Read next: `docs/plant.md` in the repository (the plant, its calibration and the burr \
field's spectrum).\n\n";

/// Tables 2–4 (simulation) and 5 (experiment) with the paper's figures beside railmill's,
/// and the honest verdict on the targets.
pub fn paper_tables(sim: &[RunResult], exp: &[RunResult]) -> anyhow::Result<String> {
    let p = paper()?;
    let mut out = String::new();
    let none = find(sim, ControllerKind::None);
    let normal = find(sim, ControllerKind::FdafcNormal);
    let comp = find(sim, ControllerKind::Fdafc);
    out.push_str(NOTE_SIM);
    for (i, seg) in ["A", "B", "C"].iter().enumerate() {
        let g = |r: Option<&RunResult>, f: fn(&railmill_sim::SegmentMetrics) -> f64| {
            r.and_then(|r| r.segment(seg)).map(f)
        };
        writeln!(
            out,
            "### Table {}: force tracking error, segment {seg} (N)\n",
            i + 2
        )?;
        writeln!(
            out,
            "| | without force control (paper) | `none` (railmill) | normal force control only (paper) | `fdafc-normal` (railmill) | compound (paper) | `fdafc` (railmill) | reduction paper | reduction railmill |"
        )?;
        writeln!(out, "|---|---|---|---|---|---|---|---|---|")?;
        let pt_none = pget(&p, &["simulation", seg, "none", "tangential_error_n"]);
        let pt_comp = pget(&p, &["simulation", seg, "compound", "tangential_error_n"]);
        let rt_none = g(none, |m| m.tangential_error_n);
        let rt_comp = g(comp, |m| m.tangential_error_n);
        writeln!(
            out,
            "| tangential | {} | {} | – | {} | {} | {} | {} | {} |",
            f2(pt_none),
            f2(rt_none),
            f2(g(normal, |m| m.tangential_error_n)),
            f2(pt_comp),
            f2(rt_comp),
            pt_none
                .zip(pt_comp)
                .map(|(a, b)| format!("{:.0} %", red(a, b)))
                .unwrap_or_default(),
            rt_none
                .zip(rt_comp)
                .map(|(a, b)| format!("{:.0} %", red(a, b)))
                .unwrap_or_default(),
        )?;
        let pn_none = pget(&p, &["simulation", seg, "none", "normal_error_n"]);
        let pn_comp = pget(&p, &["simulation", seg, "compound", "normal_error_n"]);
        let rn_none = g(none, |m| m.normal_error_n);
        let rn_comp = g(comp, |m| m.normal_error_n);
        writeln!(
            out,
            "| normal | {} | {} | {} | {} | {} | {} | {} | {} |",
            f2(pn_none),
            f2(rn_none),
            f2(pget(
                &p,
                &["simulation", seg, "normal_only", "normal_error_n"]
            )),
            f2(g(normal, |m| m.normal_error_n)),
            f2(pn_comp),
            f2(rn_comp),
            pn_none
                .zip(pn_comp)
                .map(|(a, b)| format!("{:.0} %", red(a, b)))
                .unwrap_or_default(),
            rn_none
                .zip(rn_comp)
                .map(|(a, b)| format!("{:.0} %", red(a, b)))
                .unwrap_or_default(),
        )?;
        let seg_comp = comp.and_then(|r| r.segment(seg));
        writeln!(
            out,
            "\nDisplacement error under compound control (mean normal error / local contact stiffness, here {} N/µm on average): paper {} µm, railmill {} µm.\n",
            seg_comp
                .and_then(|m| m.contact_stiffness_n_per_um)
                .map(|k| format!("{k:.4}"))
                .unwrap_or_else(|| "–".into()),
            f2(pget(&p, &["simulation", seg, "displacement_error_um"])),
            f2(seg_comp.and_then(|m| m.displacement_error_um)),
        )?;
        error_split(
            &mut out,
            seg,
            none,
            normal,
            comp,
            [pt_none.zip(pt_comp), pn_none.zip(pn_comp)],
        )?;
    }
    writeln!(
        out,
        "### Table 5: resultant milling force, paper-experiment (N, at the sensor rate)\n"
    )?;
    out.push_str(NOTE_EXP);
    writeln!(
        out,
        "| segment | source | mean | SD | peak-to-peak | mean change | SD reduction | p2p reduction |"
    )?;
    writeln!(out, "|---|---|---|---|---|---|---|---|")?;
    let enone = find(exp, ControllerKind::None);
    let ecomp = find(exp, ControllerKind::Fdafc);
    for seg in ["X", "Y", "Z"] {
        let pm = |c: &str, k: &str| pget(&p, &["experiment", seg, c, k]);
        let rm = |r: Option<&RunResult>| {
            r.and_then(|r| r.segment(seg))
                .map(|m| (m.mean_n, m.sd_n, m.p2p_n))
        };
        writeln!(
            out,
            "| {seg} | paper, without | {} | {} | {} | | | |",
            f2(pm("none", "mean_n")),
            f2(pm("none", "sd_n")),
            f2(pm("none", "p2p_n"))
        )?;
        if let (Some(a), Some(b), Some(c)) = (
            pm("none", "mean_n"),
            pm("none", "sd_n"),
            pm("none", "p2p_n"),
        ) {
            let (d, e, f) = (
                pm("compound", "mean_n").unwrap_or(f64::NAN),
                pm("compound", "sd_n").unwrap_or(f64::NAN),
                pm("compound", "p2p_n").unwrap_or(f64::NAN),
            );
            writeln!(
                out,
                "| {seg} | paper, compound | {d:.2} | {e:.2} | {f:.2} | {:+.1} % | {:.1} % | {:.1} % |",
                100.0 * (d / a - 1.0),
                red(b, e),
                red(c, f)
            )?;
        }
        if let Some((a, b, c)) = rm(enone) {
            writeln!(
                out,
                "| {seg} | railmill `none` | {a:.2} | {b:.2} | {c:.2} | | | |"
            )?;
            if let Some((d, e, f)) = rm(ecomp) {
                writeln!(
                    out,
                    "| {seg} | railmill `fdafc` | {d:.2} | {e:.2} | {f:.2} | {:+.1} % | {:.1} % | {:.1} % |",
                    100.0 * (d / a - 1.0),
                    red(b, e),
                    red(c, f)
                )?;
            }
        }
    }
    out.push('\n');
    out.push_str(&verdicts::markdown(&verdicts::verdicts(&p, sim, exp)));
    Ok(out)
}

/// One segment's error split into its constant part (the signed mean of F − F_ref) and its
/// varying part (the SD about that mean), for `none`, `fdafc-normal` and `fdafc`, with the
/// reduction of the varying part beside the paper's reduction of the whole error (`paper`:
/// the paper's (without, compound) mean |error|, tangential then normal).
fn error_split<'a>(
    out: &mut String,
    seg: &str,
    none: Option<&'a RunResult>,
    normal: Option<&'a RunResult>,
    comp: Option<&'a RunResult>,
    paper: [Option<(f64, f64)>; 2],
) -> std::fmt::Result {
    let m = |r: Option<&'a RunResult>| r.and_then(|r| r.segment(seg));
    let Some(n) = m(none) else {
        return Ok(());
    };
    let share = |bias: f64, total: f64| 100.0 * bias.abs() / total.max(1e-12);
    writeln!(
        out,
        "The error of segment {seg} split (N): the constant part is the signed mean of F − F_ref, which any integral action removes; the varying part is the SD about it. Without force control the constant part is {:.0} % (tangential) and {:.0} % (normal) of the mean |error|.\n",
        share(n.tangential_error_bias_n, n.tangential_error_n),
        share(n.normal_error_bias_n, n.normal_error_n),
    )?;
    writeln!(
        out,
        "| | tangential constant | tangential varying | normal constant | normal varying |"
    )?;
    writeln!(out, "|---|---|---|---|---|")?;
    for (name, r) in [("none", none), ("fdafc-normal", normal), ("fdafc", comp)] {
        if let Some(x) = m(r) {
            writeln!(
                out,
                "| `{name}` | {:+.2} | {:.2} | {:+.2} | {:.2} |",
                x.tangential_error_bias_n,
                x.tangential_error_varying_n,
                x.normal_error_bias_n,
                x.normal_error_varying_n
            )?;
        }
    }
    if let Some(c) = m(comp) {
        let p = |i: usize| {
            paper[i]
                .map(|(a, b)| format!("{:.0} %", red(a, b)))
                .unwrap_or_else(|| "–".into())
        };
        writeln!(
            out,
            "\nReduction of the varying part by `fdafc`: tangential {:.0} %, normal {:.0} % (the paper's reduction of the whole error: {} / {}).\n",
            red(n.tangential_error_varying_n, c.tangential_error_varying_n),
            red(n.normal_error_varying_n, c.normal_error_varying_n),
            p(0),
            p(1),
        )?;
    }
    Ok(())
}

/// The peer table: every controller on every segment of one scenario.
pub fn peer_table(runs: &[RunResult]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| segment | controller | tangential err (N) | normal err (N) | max tang. err (N) | max normal err (N) | mean (N) | SD (N) | p2p (N) | overcut max/mean (µm) | Ra (µm) | feed mean/min/max (mm/s) | time (s) |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let segs: Vec<String> = runs
        .first()
        .map(|r| r.segments.iter().map(|s| s.name.clone()).collect())
        .unwrap_or_default();
    for seg in &segs {
        for c in ControllerKind::ALL {
            if let Some(m) = find(runs, c).and_then(|r| r.segment(seg)) {
                let _ = writeln!(
                    out,
                    "| {seg} | `{c}` | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1}/{:.1} | {:.2} | {:.2}/{:.2}/{:.2} | {:.1} |",
                    m.tangential_error_n,
                    m.normal_error_n,
                    m.max_tangential_error_n,
                    m.max_normal_error_n,
                    m.mean_n,
                    m.sd_n,
                    m.p2p_n,
                    m.overcut_um,
                    m.overcut_mean_um,
                    m.roughness_ra_um,
                    m.feed_mean_mm_s,
                    m.feed_min_mm_s,
                    m.feed_max_mm_s,
                    m.machining_time_s
                );
            }
        }
    }
    out
}

/// Write one trace as CSV.
pub fn write_trace_csv(path: &Path, trace: &Trace) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(Trace::COLUMNS)?;
    for i in 0..trace.len() {
        w.write_record(trace.row(i).iter().map(|v| format!("{v:.6}")))?;
    }
    w.flush()?;
    Ok(())
}

/// The MCAP layout of a simulated trace: the pass (time, arc length, feed), the measured
/// wrench (the sensor's samples in the contact frame), the plant's true contact force, the
/// references, the tool (deflection, depth of cut) and the controller's state (x_c, the
/// impedance, the stiffness estimate, the feed correction).
pub const TRACE_MCAP: railmill_cell::mcap_log::Layout = railmill_cell::mcap_log::Layout {
    group: trace_group,
    time_column: "t_s",
    mode: None,
    schema_prefix: "railmill.sim",
};

fn trace_group(c: &str) -> &'static str {
    match c {
        "t_s" | "s_mm" | "feed_mm_s" => "/pass",
        "f_t_n" | "f_n_n" | "f_res_n" => "/wrench",
        "f_t_true_n" | "f_n_true_n" => "/wrench/true",
        "f_t_ref_n" | "f_n_ref_n" => "/references",
        "deflection_um" | "depth_um" => "/tool",
        _ => "/controller",
    }
}

/// Write one trace as MCAP ([`TRACE_MCAP`]); `config_toml` (the resolved scenario) goes
/// into its header.
pub fn write_trace_mcap(path: &Path, trace: &Trace, config_toml: &str) -> anyhow::Result<()> {
    let f = std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?;
    let cols: Vec<String> = Trace::COLUMNS.iter().map(|c| c.to_string()).collect();
    let mut w = railmill_cell::mcap_log::McapRowWriter::new(
        std::io::BufWriter::new(f),
        7,
        config_toml,
        &cols,
        TRACE_MCAP,
    )
    .with_context(|| format!("writing {}", path.display()))?;
    for i in 0..trace.len() {
        w.write_row(&trace.row(i))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Write per-segment metrics of several runs as one CSV.
pub fn write_metrics_csv(path: &Path, runs: &[RunResult]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header_done = false;
    for r in runs {
        for m in &r.segments {
            let Value::Object(obj) = serde_json::to_value(m)? else {
                continue;
            };
            if !header_done {
                let mut h = vec!["scenario".to_string(), "controller".to_string()];
                h.extend(obj.keys().cloned());
                w.write_record(&h)?;
                header_done = true;
            }
            let mut row = vec![r.scenario.clone(), r.controller.to_string()];
            row.extend(obj.values().map(|v| match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            }));
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    Ok(())
}

/// Write the whole report directory (the figures only with `figures`; without, the figures
/// an earlier run left are removed). A figure that cannot be drawn does not stop the rest:
/// the tables, CSV files and report.md are written, and report.md gives the reason.
pub fn write_report(
    dir: &Path,
    sim: &[RunResult],
    exp: &[RunResult],
    header: &str,
    figures: bool,
    scenario_toml: &dyn Fn(&str) -> String,
) -> anyhow::Result<ReportWritten> {
    std::fs::create_dir_all(dir.join("traces"))
        .with_context(|| format!("creating {}", dir.display()))?;
    let fig_dir = dir.join("figures");
    if figures {
        std::fs::create_dir_all(&fig_dir)
            .with_context(|| format!("creating {}", fig_dir.display()))?;
    } else {
        remove_stale_figures(&fig_dir)?;
    }
    for r in sim.iter().chain(exp) {
        let stem = dir
            .join("traces")
            .join(format!("{}-{}", r.scenario, r.controller));
        write_trace_csv(&stem.with_extension("csv"), &r.trace)?;
        write_trace_mcap(
            &stem.with_extension("mcap"),
            &r.trace,
            &scenario_toml(&r.scenario),
        )?;
    }
    write_metrics_csv(
        &dir.join("metrics.csv"),
        &sim.iter().chain(exp).cloned().collect::<Vec<_>>(),
    )?;
    let figs = if figures {
        write_figures(&fig_dir, sim, exp)
    } else {
        FiguresWritten::default()
    };
    let mut md = String::new();
    writeln!(
        md,
        "# railmill reproduce: the paper's Tables 2–5 and Figs. 5–10, 12\n"
    )?;
    md.push_str(header);
    md.push('\n');
    md.push_str(&paper_tables(sim, exp)?);
    writeln!(md, "\n## All controllers: paper-sim\n")?;
    md.push_str(&peer_table(sim));
    writeln!(md, "\n## All controllers: paper-experiment\n")?;
    md.push_str(&peer_table(exp));
    if figures {
        writeln!(md, "\n## Figures\n")?;
        for f in &figs.written {
            writeln!(md, "![{f}](figures/{f}.png) ([SVG](figures/{f}.svg))\n")?;
            if let Some(c) = caption(f) {
                writeln!(md, "*{c}*\n")?;
            }
        }
        for (f, why) in &figs.failed {
            writeln!(md, "- `{f}` could not be drawn: {why}\n")?;
        }
    } else {
        writeln!(md, "\n(Figures not drawn: `--no-figures`.)\n")?;
    }
    writeln!(
        md,
        "## Files\n\n- `metrics.csv`: every segment of every run\n- `traces/SCENARIO-CONTROLLER.csv`: one row per trace sample, at {} Hz (paper-sim) and {} Hz (paper-experiment) of simulated time, columns {}\n- `traces/SCENARIO-CONTROLLER.mcap`: the same trace as MCAP (Foxglove, Rerun): channels `/pass`, `/wrench` (the sensor's samples, contact frame), `/wrench/true`, `/references`, `/tool`, `/controller` (x_c, M_d, C_d, K_d, the stiffness estimate, the feed correction), JSON with JSON schemas; the resolved scenario is in its `railmill.log` metadata\n",
        sim.first().map(|r| r.trace.rate_hz).unwrap_or(0.0),
        exp.first().map(|r| r.trace.rate_hz).unwrap_or(0.0),
        Trace::COLUMNS.join(", ")
    )?;
    let path = dir.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(ReportWritten {
        report: path,
        figures: figs,
    })
}

/// What [`write_report`] wrote.
#[derive(Debug)]
pub struct ReportWritten {
    /// The report.md path.
    pub report: std::path::PathBuf,
    pub figures: FiguresWritten,
}

/// Removes the figures of [`FIGURE_STEMS`] from `fig_dir`, and the folder when that leaves it
/// empty: a report written without figures must not sit beside an earlier run's.
fn remove_stale_figures(fig_dir: &Path) -> anyhow::Result<()> {
    if !fig_dir.is_dir() {
        return Ok(());
    }
    for stem in FIGURE_STEMS {
        for ext in ["png", "svg"] {
            let f = fig_dir.join(format!("{stem}.{ext}"));
            if f.exists() {
                std::fs::remove_file(&f)
                    .with_context(|| format!("removing the stale figure {}", f.display()))?;
            }
        }
    }
    let empty = std::fs::read_dir(fig_dir)
        .with_context(|| format!("reading {}", fig_dir.display()))?
        .next()
        .is_none();
    if empty {
        std::fs::remove_dir(fig_dir).with_context(|| format!("removing {}", fig_dir.display()))?;
    }
    Ok(())
}
