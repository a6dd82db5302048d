//! `railmill export-fmu`: the control cycle as an FMI 2.0 co-simulation FMU (railmill-fmu).
//!
//! The FMU's binary is railmill-fmu's cdylib, built once with
//! `cargo build --release -p railmill-fmu`; it is taken from `--library`, or else from beside
//! the `railmill` executable (where cargo puts both: `target/release/`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use railmill_control::{ControlParams, ControllerKind};
use railmill_sim::Scenario;

use crate::Ctx;

#[derive(Args)]
pub struct ExportFmuArgs {
    /// Controller: none, impedance, pi-admittance, fdafc-normal, fdafc.
    #[arg(long, default_value = "fdafc")]
    pub controller: String,
    /// Controller parameter preset or TOML file (default: the scenario's `control.params`).
    #[arg(long)]
    pub params: Option<String>,
    /// The cell the FMU controls (its robot, rail edge and cell facts: control and sensor
    /// periods, flutes, spindle speed, nominal feed): a scenario preset or file.
    #[arg(long, default_value = "paper-sim")]
    pub scenario: String,
    /// The FMU binary (railmill-fmu's cdylib); default: beside this executable.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// The .fmu file to write.
    #[arg(long)]
    pub out: PathBuf,
}

fn default_library() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the railmill executable")?;
    let dir = exe
        .parent()
        .context("the railmill executable has no folder")?;
    Ok(dir.join(railmill_fmu::cdylib_file_name()))
}

pub fn export_fmu(ctx: Ctx, a: ExportFmuArgs) -> anyhow::Result<()> {
    let Ok(kind) = a.controller.parse::<ControllerKind>() else {
        anyhow::bail!(
            "--controller `{}`: unknown (one of {})",
            a.controller,
            ControllerKind::ALL.map(ControllerKind::name).join(", ")
        );
    };
    let sc = Scenario::load(&a.scenario)?;
    let params = match &a.params {
        Some(p) => ControlParams::load(p)
            .with_context(|| format!("--params `{p}`"))
            .and_then(|p| {
                railmill_sim::run::with_cell_facts(&sc, p)
                    .with_context(|| format!("--params with the cell facts of `{}`", a.scenario))
            })?,
        None => railmill_sim::run::control_params(&sc)?,
    };
    let library = match &a.library {
        Some(l) => l.clone(),
        None => default_library()?,
    };
    if !library.is_file() {
        anyhow::bail!(
            "the FMU binary {} is not there: build it with `cargo build --release -p railmill-fmu` (it lands beside target/release/railmill) or give --library PATH",
            library.display()
        );
    }
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        anyhow::bail!(
            "--out {}: the folder {} does not exist",
            a.out.display(),
            dir.display()
        );
    }
    railmill_fmu::export(&sc, &params, kind.name(), &library, &a.out)?;
    if ctx.json {
        return crate::output::print_json(&json!({
            "fmu": a.out,
            "controller": a.controller,
            "scenario": sc.name,
            "library": library,
            "step_s": sc.control_dt(),
        }));
    }
    outln!(
        "wrote {} (FMI 2.0 co-simulation: `{}` on the cell of `{}`, one control cycle per {} s step)",
        a.out.display(),
        a.controller,
        sc.name,
        sc.control_dt()
    );
    Ok(())
}
