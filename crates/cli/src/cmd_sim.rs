//! `railmill simulate|reproduce|scenarios|sweep` and `railmill bench sim` (owned by the sim work; placeholder).
use crate::Ctx;
use clap::Args;

#[derive(Args)]
pub struct SimulateArgs {}
#[derive(Args)]
pub struct ReproduceArgs {}
#[derive(Args)]
pub struct ScenariosArgs {}
#[derive(Args)]
pub struct SweepArgs {}
#[derive(Args)]
pub struct BenchArgs {}
pub fn simulate(_ctx: Ctx, _a: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("simulate: not built yet")
}
pub fn reproduce(_ctx: Ctx, _a: ReproduceArgs) -> anyhow::Result<()> {
    anyhow::bail!("reproduce: not built yet")
}
pub fn scenarios(_ctx: Ctx, _a: ScenariosArgs) -> anyhow::Result<()> {
    anyhow::bail!("scenarios: not built yet")
}
pub fn sweep(_ctx: Ctx, _a: SweepArgs) -> anyhow::Result<()> {
    anyhow::bail!("sweep: not built yet")
}
pub fn bench(_ctx: Ctx, _a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench sim: not built yet")
}
