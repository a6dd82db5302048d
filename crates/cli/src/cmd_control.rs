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
    /// Only the sections this controller uses (none, impedance, pi-admittance, fdafc-normal, fdafc).
    #[arg(long)]
    controller: Option<String>,
    /// Preset name or TOML file.
    #[arg(long, default_value = "paper")]
    params: String,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Cycles to time per sample.
    #[arg(long, default_value_t = 2000)]
    cycles: usize,
    /// Samples (the median is reported).
    #[arg(long, default_value_t = 31)]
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
    let value = toml::Value::try_from(&p).context("serialising the parameters")?;
    let mut table = value.as_table().cloned().unwrap_or_default();
    if let Some(k) = kind {
        let keep = sections(k);
        table.retain(|name, _| keep.contains(&name.as_str()));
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
        println!("# railmill controller parameters (from `{}`)", a.params);
        if let Some(k) = kind {
            println!(
                "# sections used by the `{k}` controller; omitted sections take the paper defaults"
            );
        }
        print!("{}", toml::to_string(&table)?);
        Ok(())
    }
}

pub fn bench(_ctx: Ctx, _a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "bench control: needs railmill-robot on main (the cycle runs redundancy resolution and RNEA)"
    )
}
