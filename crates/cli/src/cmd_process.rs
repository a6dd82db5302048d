//! `railmill rail …` and `railmill process …` (owned by the process work; placeholder).
use crate::Ctx;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum RailCmd {
    /// Geometry samples.
    Show,
}
#[derive(Subcommand)]
pub enum ProcessCmd {
    /// Open-loop force statistics.
    Forces,
}
pub fn run_rail(_ctx: Ctx, _c: RailCmd) -> anyhow::Result<()> {
    anyhow::bail!("rail: not built yet")
}
pub fn run_process(_ctx: Ctx, _c: ProcessCmd) -> anyhow::Result<()> {
    anyhow::bail!("process: not built yet")
}
