//! `railmill control …` and `railmill bench control`.
use crate::Ctx;
use anyhow::Context;
use clap::{Args, Subcommand};
use railmill_control::{ControlParams, ControllerKind};

#[derive(Subcommand)]
pub enum ControlCmd {
    /// Show controller parameters (TOML: a starting file for your own).
    Show(ShowArgs),
}

#[derive(Args)]
pub struct ShowArgs {
    /// Only the sections this controller uses (none, impedance, pi-admittance, pi-admittance-gs,
    /// fdafc-normal, fdafc, fdafc-paper, railmill).
    #[arg(long)]
    controller: Option<String>,
    /// Preset name or TOML file.
    #[arg(long, default_value = "paper")]
    params: String,
    /// The documentation of every parameter instead (key, type, unit, allowed range for these
    /// parameters, description), from the parameters' one declaration.
    #[arg(long)]
    docs: bool,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Cycles to time per sample.
    #[arg(long, default_value_t = 2000, allow_negative_numbers = true)]
    cycles: usize,
    /// Samples (the median is reported).
    #[arg(long, default_value_t = 31, allow_negative_numbers = true)]
    samples: usize,
    /// Controller to time.
    #[arg(long, default_value = "fdafc")]
    controller: String,
}

/// The sections each controller reads (all also use loop, conditioning, safety, slew, motion).
fn sections(kind: ControllerKind) -> &'static [&'static str] {
    match kind {
        ControllerKind::None => &[
            "loop",
            "tangential",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::Impedance => &[
            "loop",
            "tangential",
            "impedance",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::PiAdmittance => &[
            "loop",
            "tangential",
            "pi_admittance",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::PiAdmittanceGs => &[
            "loop",
            "tangential",
            "pi_admittance",
            "normal",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::Railmill => &[
            "loop",
            "tangential",
            "railmill",
            "normal",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::FdafcPaper => &[
            "loop",
            "tangential",
            "coupling",
            "fdafc_paper",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::FdafcNormal => &[
            "loop",
            "tangential",
            "normal",
            "rbf",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
        ControllerKind::Fdafc => &[
            "loop",
            "tangential",
            "coupling",
            "normal",
            "rbf",
            "tuning",
            "conditioning",
            "safety",
            "slew",
            "motion",
            "redundancy",
        ],
    }
}

pub fn run(ctx: Ctx, c: ControlCmd) -> anyhow::Result<()> {
    match c {
        ControlCmd::Show(a) => show(ctx, a),
    }
}

fn show(ctx: Ctx, a: ShowArgs) -> anyhow::Result<()> {
    let p = ControlParams::load(&a.params)
        .with_context(|| format!("loading controller parameters `{}`", a.params))?;
    let kind = a
        .controller
        .as_deref()
        .map(str::parse::<ControllerKind>)
        .transpose()?;
    if a.docs {
        return docs(ctx, &p, kind);
    }
    let mut p = p;
    // Show the redundancy section too (absent in a file = the robot crate's defaults).
    p.redundancy.get_or_insert_with(Default::default);
    let value = toml::Value::try_from(&p).context("serialising the parameters")?;
    let mut table = value.as_table().cloned().unwrap_or_default();
    if let Some(k) = kind {
        let keep = sections(k);
        table.retain(|name, _| keep.iter().any(|k| **k == name[..]));
    }
    if ctx.json {
        let mut obj = serde_json::to_value(&table)?;
        if let (Some(k), Some(o)) = (kind, obj.as_object_mut()) {
            o.insert(
                "controller".into(),
                serde_json::Value::String(k.to_string()),
            );
        }
        crate::output::print_json(&obj)
    } else {
        outln!("# railmill controller parameters (from `{}`)", a.params);
        if let Some(k) = kind {
            outln!(
                "# sections used by the `{k}` controller; omitted sections take the paper defaults"
            );
        }
        out!("{}", toml::to_string(&table)?);
        Ok(())
    }
}

/// `control show --docs`: one row per declared parameter, as a Markdown table or JSON.
fn docs(ctx: Ctx, p: &ControlParams, kind: Option<ControllerKind>) -> anyhow::Result<()> {
    let keep = kind.map(sections);
    let rows: Vec<_> = p
        .docs()
        .into_iter()
        .filter(|d| {
            let section = d.key.split_once('.').map_or(d.key, |(s, _)| s);
            keep.is_none_or(|k| k.contains(&section))
        })
        .collect();
    if ctx.json {
        let rows: Vec<_> = rows
            .iter()
            .map(|d| {
                serde_json::json!({"key": d.key, "type": d.ty, "unit": d.unit,
                       "range": d.range.to_string(), "doc": d.doc})
            })
            .collect();
        return crate::output::print_json(&rows);
    }
    outln!("| key | type | unit | allowed | description |");
    outln!("|---|---|---|---|---|");
    for d in rows {
        outln!(
            "| `{}` | {} | {} | {} | {} |",
            d.key,
            d.ty,
            d.unit,
            d.range,
            d.doc.replace('|', "\\|")
        );
    }
    Ok(())
}

pub fn bench(ctx: Ctx, a: BenchArgs) -> anyhow::Result<()> {
    let kind: ControllerKind = a.controller.parse()?;
    anyhow::ensure!(
        a.cycles > 0 && a.samples > 0,
        "--cycles and --samples must be > 0"
    );
    let mut b =
        railmill_control::bench::BenchCycle::new(kind).context("building the benchmark cycle")?;
    for _ in 0..a.cycles {
        std::hint::black_box(b.step());
    }
    let mut per_cycle = Vec::with_capacity(a.samples);
    for _ in 0..a.samples {
        let t0 = std::time::Instant::now();
        for _ in 0..a.cycles {
            std::hint::black_box(b.step());
        }
        per_cycle.push(t0.elapsed().as_nanos() as f64 / a.cycles as f64);
    }
    per_cycle.sort_by(f64::total_cmp);
    let median = per_cycle[per_cycle.len() / 2];
    if ctx.json {
        crate::output::print_json(&serde_json::json!({
            "cycle_ns": median,
            "controller": kind.to_string(),
            "cycles_per_sample": a.cycles,
            "samples": a.samples,
            "min_ns": per_cycle[0],
            "max_ns": per_cycle[per_cycle.len() - 1],
        }))
    } else {
        outln!(
            "control cycle ({kind}): median {median:.0} ns per cycle (min {:.0}, max {:.0}; {} samples × {} cycles)",
            per_cycle[0],
            per_cycle[per_cycle.len() - 1],
            a.samples,
            a.cycles
        );
        Ok(())
    }
}
