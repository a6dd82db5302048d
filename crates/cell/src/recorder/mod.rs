//! The cycle recorder: every cycle's inputs, outputs and diagnostics as one row of f64
//! columns, in CSV (for people), a compact little-endian binary (for volume) or MCAP (for
//! Foxglove and other robotics viewers: a channel per signal group, see [`crate::mcap_log`]).
//!
//! Both formats carry the cell configuration (TOML) and the column names in their header, so
//! a log is enough to rebuild the controller and replay it. Values are stored exactly (binary:
//! the f64 bits; CSV: Rust's shortest round-trip decimal), which is what makes replay
//! bit-identical.
//!
//! The loop thread never writes to the file: [`Recorder::write`] copies the row into a
//! preallocated single-producer/single-consumer ring (one `AtomicU64` per value, so no
//! `unsafe`) and returns; a writer thread encodes the rows and hands them to the OS in
//! batches of `flush_every` rows (one `write`). The loop never waits for the writer: a row
//! that finds the ring full is dropped and counted ([`Recorder::dropped`]), never waited for.
//! (So a producer faster than the writer, such as a copy of a whole log in a tight loop,
//! needs a ring as long as what it writes, or it loses rows; they are counted.)
//!
//! The end: [`Recorder::close`] has the writer write every accepted row and the format's end
//! (MCAP's summary and footer), and returns the first write that failed as a typed error.
//! [`crate::cell::run_cell`] closes its recorder on every end, normal or faulted; dropping a
//! recorder that was not closed (a panic, an early return) closes it, ignoring a failure.
//!
//! Crash loss: a row is lost by a crash of the process if it had not yet been handed to the
//! OS. Those rows are always in the ring (its slots are released only after the write), so a
//! crash loses at most `ring_rows` rows ([`Recorder::max_rows_lost_on_crash`], a hard bound).
//! While the writer keeps up it writes each batch when its `flush_every`-th row arrives, and
//! whatever rows are waiting once [`DEFAULT_FLUSH_INTERVAL`] (or
//! [`Recorder::set_flush_interval`]) has passed since its last write: it wakes by itself at
//! that interval, so the loss is then at most the rows of one interval plus the writer's
//! wake-up time (5 ms: 2 cycles at 250 Hz, 5 at 1 kHz), whatever `flush_every` is. The loop
//! thread does nothing more for this: the timing is the writer's.
//! (The file is not fsynced in the loop: a power loss can lose what the OS held.) Writing a
//! row does not allocate.

mod read;
#[cfg(test)]
mod tests;
mod write;

pub use read::Log;
pub use write::{CLOSE_TIMEOUT, DEFAULT_FLUSH_INTERVAL, Recorder, default_ring_rows};

use std::path::{Path, PathBuf};

pub(super) const MAGIC: &[u8; 8] = b"RMCLOG01";

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("log {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("log {path}: {what}")]
    Format { path: PathBuf, what: String },
    #[error("log: row has {got} values, the header names {expected} columns")]
    RowWidth { got: usize, expected: usize },
    #[error("log {path}: the writer thread failed: {what}")]
    Writer { path: PathBuf, what: String },
    #[error("log {path}: a row written after the log was closed")]
    Closed { path: PathBuf },
}

/// Log file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    Csv,
    #[default]
    Bin,
    Mcap,
}

impl LogFormat {
    /// From a file name: `.csv` → CSV, `.mcap` → MCAP, anything else → binary.
    pub fn from_path(p: &Path) -> Self {
        let ext = |e: &str| p.extension().is_some_and(|x| x.eq_ignore_ascii_case(e));
        if ext("csv") {
            LogFormat::Csv
        } else if ext("mcap") {
            LogFormat::Mcap
        } else {
            LogFormat::Bin
        }
    }
}

/// The cell log's MCAP layout: [`crate::mcap_log::cell_group`]'s channels, `t` as the time,
/// the loop's mode changes as safety events.
pub const CELL_MCAP: crate::mcap_log::Layout = crate::mcap_log::Layout {
    group: crate::mcap_log::cell_group,
    time_column: "t",
    mode: Some(("mode", mode_name)),
    schema_prefix: "railmill.cell",
};

fn mode_name(m: f64) -> &'static str {
    use crate::cell::Mode;
    const ALL: [Mode; 6] = [
        Mode::Run,
        Mode::Hold,
        Mode::Retract,
        Mode::SafeStop,
        Mode::Stopped,
        Mode::Start,
    ];
    ALL.iter()
        .find(|x| **x as u8 as f64 == m)
        .map(|x| match x {
            Mode::Run => "Run",
            Mode::Hold => "Hold",
            Mode::Retract => "Retract",
            Mode::SafeStop => "SafeStop",
            Mode::Stopped => "Stopped",
            Mode::Start => "Start",
        })
        .unwrap_or("unknown")
}
