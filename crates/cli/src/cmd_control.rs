//! `railmill control …` and `railmill bench control` (owned by the control work; placeholder).
use crate::Ctx;
use clap::{Args, Subcommand};

#[derive(Subcommand)]
pub enum ControlCmd {
    /// Show controller parameters.
    Show,
}
#[derive(Args)]
pub struct BenchArgs {}
pub fn run(_ctx: Ctx, _c: ControlCmd) -> anyhow::Result<()> {
    anyhow::bail!("control: not built yet")
}
pub fn bench(_ctx: Ctx, _a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench control: not built yet")
}
