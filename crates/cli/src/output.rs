//! Shared output helpers and the `presets` command.

use anyhow::Context;
use clap::Subcommand;
use serde::Serialize;

use crate::Ctx;

/// Every built-in preset file, embedded from the repository's `presets/` folder.
/// Every embedded preset file: each kind's registry (the list its loader reads), the robot's
/// URDF twin and the paper's tables, as `(path under presets/, text)`.
fn preset_files() -> Vec<(String, &'static str)> {
    let kinds = [
        railmill_robot::PRESETS,
        railmill_process::config::PRESETS,
        railmill_sim::scenario::PRESETS,
        railmill_control::PRESETS,
        railmill_cell::config::PRESETS,
    ];
    let mut files: Vec<(String, &'static str)> = kinds
        .iter()
        .flat_map(|k| {
            k.list
                .iter()
                .map(move |(n, t)| (format!("{}/{n}.{}", k.kind, k.ext), *t))
        })
        .collect();
    files.push(("robot/paper-7dof.urdf".into(), railmill_robot::PAPER_URDF));
    files.push(("paper/tables.toml".into(), crate::report::PAPER_TABLES));
    files
}

/// `stdout` closed by its reader (`railmill … | head`): not a failure of the command. `main`
/// ends quietly when a command returns this.
#[derive(Debug)]
pub struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stdout was closed by its reader")
    }
}

impl std::error::Error for StdoutClosed {}

/// The error of a failed write to stdout: [`StdoutClosed`] for a closed pipe, else the I/O
/// error, said to be stdout's.
pub fn stdout_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        anyhow::Error::new(StdoutClosed)
    } else {
        anyhow::Error::new(e).context("writing to stdout")
    }
}

/// `println!` for command output: a failed write is returned (with `?`, so only inside a
/// function returning `anyhow::Result`) instead of a panic. `println!` panics when the reader
/// closes the pipe (`railmill rail show | head`); SIGPIPE is deliberately left ignored, as
/// Rust sets it, so that the real cell's sockets report a closed peer as an error instead of
/// killing the process.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err($crate::output::stdout_error)?
    }};
}

/// `print!` for command output; see [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut o = std::io::stdout().lock();
        write!(o, $($arg)*)
            .and_then(|()| o.flush())
            .map_err($crate::output::stdout_error)?
    }};
}

/// A progress bar on stderr for work of `len` steps, drawn only when stderr is a terminal
/// and the output is not `--json` (hidden otherwise: logs and pipes get no bar).
pub fn progress(ctx: Ctx, len: Option<u64>, what: &str) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    let target = if ctx.json || !std::io::stderr().is_terminal() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let pb = ProgressBar::with_draw_target(len, target);
    let template = if len.is_some() {
        "{msg} [{bar:40}] {percent:>3}% {elapsed_precise} (eta {eta})"
    } else {
        "{spinner} {msg} {elapsed_precise}"
    };
    pb.set_style(
        ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// Print a serialisable value as pretty JSON on stdout: one document, nothing else.
///
/// A reader that closes the pipe early (`railmill --json … | head -c 100`) gets
/// [`StdoutClosed`], which `main` ends on quietly.
pub fn print_json<T: Serialize>(value: &T) -> anyhow::Result<()> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(value)?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

#[derive(Subcommand)]
pub enum PresetsCmd {
    /// List the built-in preset files.
    List,
    /// Print one preset file to start your own from (e.g. `robot/paper-7dof.toml`;
    /// the extension may be left out: a name with a `.toml` file is that file, as the
    /// commands' preset names are, `robot/paper-7dof.urdf` only with its extension).
    Print {
        /// KIND/NAME as `presets list` shows it.
        name: String,
    },
}

#[derive(Serialize)]
struct PresetEntry {
    kind: String,
    name: String,
    path: String,
    bytes: usize,
}

fn entries() -> Vec<PresetEntry> {
    let mut out: Vec<PresetEntry> = preset_files()
        .into_iter()
        .map(|(path, text)| {
            let (kind, name) = path.split_once('/').unwrap_or(("", &path));
            PresetEntry {
                kind: kind.to_string(),
                name: name.to_string(),
                bytes: text.len(),
                path,
            }
        })
        .collect();
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out
}

/// Find a preset by `kind/name[.ext]`.
fn find(name: &str) -> anyhow::Result<&'static str> {
    let all = entries();
    let wanted = name.trim_start_matches("presets/");
    let hits: Vec<&PresetEntry> = all
        .iter()
        .filter(|e| {
            e.path == wanted || e.path.rsplit_once('.').map(|(stem, _)| stem) == Some(wanted)
        })
        .collect();
    // `robot/paper-7dof` names the TOML preset, as `--robot paper-7dof` does; its URDF
    // twin is asked for with the extension.
    let toml_only: Vec<&PresetEntry> = hits
        .iter()
        .copied()
        .filter(|e| e.path.ends_with(".toml"))
        .collect();
    let hits = if hits.len() > 1 && toml_only.len() == 1 {
        toml_only
    } else {
        hits
    };
    match hits.as_slice() {
        [one] => preset_files()
            .into_iter()
            .find(|(p, _)| *p == one.path)
            .map(|(_, t)| t)
            .with_context(|| format!("preset `{}` is listed but not embedded", one.path)),
        [] => {
            let names: Vec<&str> = all.iter().map(|e| e.path.as_str()).collect();
            anyhow::bail!(
                "no preset named `{name}`; the presets are: {}",
                names.join(", ")
            )
        }
        many => {
            let names: Vec<&str> = many.iter().map(|e| e.path.as_str()).collect();
            anyhow::bail!(
                "`{name}` matches several presets ({}); give the extension",
                names.join(", ")
            )
        }
    }
}

pub fn presets(ctx: Ctx, cmd: PresetsCmd) -> anyhow::Result<()> {
    match cmd {
        PresetsCmd::List => {
            let all = entries();
            if ctx.json {
                print_json(&all)
            } else {
                for e in &all {
                    outln!("{:<40} {:>7} bytes", e.path, e.bytes);
                }
                Ok(())
            }
        }
        PresetsCmd::Print { name } => {
            let text = find(&name)?;
            if ctx.json {
                print_json(&serde_json::json!({ "name": name, "text": text }))
            } else {
                out!("{text}");
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file under `presets/` is listed, with its text, by the registries the loaders read
    /// (a preset file added without its registry entry fails here).
    #[test]
    fn the_registries_list_every_preset_file() {
        fn walk(dir: &std::path::Path, root: &std::path::Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    walk(&p, root, out);
                } else {
                    let rel = p
                        .strip_prefix(root)
                        .unwrap()
                        .to_string_lossy()
                        .replace('\\', "/");
                    if !rel.starts_with('.') && !rel.ends_with(".md") && !rel.contains("/.") {
                        out.push(rel);
                    }
                }
            }
        }
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../presets");
        let mut on_disk = Vec::new();
        walk(&root, &root, &mut on_disk);
        on_disk.sort();
        let listed: Vec<String> = entries().into_iter().map(|e| e.path).collect();
        assert_eq!(listed, on_disk);
        for (path, text) in preset_files() {
            assert_eq!(
                std::fs::read_to_string(root.join(&path)).unwrap(),
                text,
                "{path}"
            );
        }
    }
}
