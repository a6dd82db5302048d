//! `railmill robot …` and `railmill bench robot` (owned by the robot work; placeholder).
use crate::Ctx;
use clap::{Args, Subcommand};

#[derive(Subcommand)]
pub enum RobotCmd {
    /// Show the robot model.
    Show,
}
#[derive(Args)]
pub struct BenchArgs {}

pub fn run(_ctx: Ctx, _c: RobotCmd) -> anyhow::Result<()> {
    anyhow::bail!("robot: not built yet")
}
pub fn bench(_ctx: Ctx, _a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench robot: not built yet")
}
