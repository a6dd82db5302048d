//! Shared output helpers and the `presets` command.

use clap::Subcommand;

use crate::Ctx;

/// Print a serialisable value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

#[derive(Subcommand)]
pub enum PresetsCmd {
    /// List the built-in presets.
    List,
    /// Print one preset file (KIND/NAME, e.g. robot/paper-7dof) to start your own from.
    Print { name: String },
}

pub fn presets(_ctx: Ctx, _cmd: PresetsCmd) -> anyhow::Result<()> {
    anyhow::bail!("presets: not wired yet")
}
