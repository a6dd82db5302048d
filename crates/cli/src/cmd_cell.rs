//! `railmill run|emulate|replay` and `railmill bench rt` (owned by the cell work; placeholder).
use crate::Ctx;
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct RunArgs {}
#[derive(Subcommand)]
pub enum EmulateCmd {
    /// ATI Net F/T RDT emulator.
    FtSensor,
}
#[derive(Args)]
pub struct ReplayArgs {}
#[derive(Args)]
pub struct BenchRtArgs {}
pub fn run(_ctx: Ctx, _a: RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("run: not built yet")
}
pub fn emulate(_ctx: Ctx, _c: EmulateCmd) -> anyhow::Result<()> {
    anyhow::bail!("emulate: not built yet")
}
pub fn replay(_ctx: Ctx, _a: ReplayArgs) -> anyhow::Result<()> {
    anyhow::bail!("replay: not built yet")
}
pub fn bench_rt(_ctx: Ctx, _a: BenchRtArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench rt: not built yet")
}
