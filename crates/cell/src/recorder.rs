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

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const MAGIC: &[u8; 8] = b"RMCLOG01";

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

/// Where the writer thread puts the rows.
enum Sink {
    Plain(BufWriter<File>, LogFormat),
    Mcap(Box<crate::mcap_log::McapRowWriter<BufWriter<File>>>),
}

impl Sink {
    fn write_row(&mut self, row: &[f64]) -> std::io::Result<()> {
        match self {
            Sink::Plain(w, f) => encode(w, *f, row),
            Sink::Mcap(m) => m.write_row(row).map_err(std::io::Error::other),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sink::Plain(w, _) => w.flush(),
            Sink::Mcap(m) => m.flush().map_err(std::io::Error::other),
        }
    }
    fn finish(self) -> std::io::Result<()> {
        match self {
            Sink::Plain(mut w, _) => w.flush(),
            Sink::Mcap(m) => m.finish().map_err(std::io::Error::other),
        }
    }
}

/// The ring shared by the loop thread (producer) and the writer thread (consumer).
struct Ring {
    slots: Box<[AtomicU64]>,
    rows: u64,
    ncols: usize,
    /// Rows published by the loop (monotonic).
    head: AtomicU64,
    /// Rows handed to the OS by the writer (monotonic); slots below it are free.
    tail: AtomicU64,
    /// Write everything published up to here now (flush / close).
    flush_to: AtomicU64,
    closing: AtomicBool,
    /// The writer writes what is waiting once this long has passed since its last write, µs.
    flush_interval_us: AtomicU64,
    failed: AtomicBool,
    error: Mutex<Option<String>>,
}

/// The writer's default flush interval: rows waiting this long are written even when the
/// batch is not full.
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_millis(5);

/// Default ring size for `flush_every`: four batches, at least 256 rows, at most 16384.
pub fn default_ring_rows(flush_every: u32) -> u32 {
    (flush_every.saturating_mul(4)).clamp(256, 16_384)
}

/// How long [`Recorder::close`] waits for the writer thread to finish.
pub const CLOSE_TIMEOUT: Duration = Duration::from_secs(10);

/// Writes rows (through the writer thread).
pub struct Recorder {
    ring: Arc<Ring>,
    /// The writer thread; `None` once the log is closed.
    writer: Option<JoinHandle<()>>,
    /// Why the close failed other than by a write (the writer timed out or panicked).
    close_error: Option<String>,
    waker: std::thread::Thread,
    path: PathBuf,
    batch: u64,
    since_wake: u64,
    published: u64,
    dropped: u64,
}

impl Recorder {
    /// Creates the log, writes its header and starts the writer thread, with the default
    /// ring ([`default_ring_rows`]).
    pub fn create(
        path: &Path,
        format: LogFormat,
        joints: usize,
        config_toml: &str,
        columns: &[String],
        flush_every: u32,
    ) -> Result<Self, LogError> {
        Self::with_ring(
            path,
            format,
            joints,
            config_toml,
            columns,
            flush_every,
            default_ring_rows(flush_every),
        )
    }

    /// As [`Recorder::create`] with a ring of `ring_rows` rows (the crash-loss bound). The
    /// writer's batch is `flush_every` rows, at most half the ring.
    pub fn with_ring(
        path: &Path,
        format: LogFormat,
        joints: usize,
        config_toml: &str,
        columns: &[String],
        flush_every: u32,
        ring_rows: u32,
    ) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let ring_rows = u64::from(ring_rows.max(2));
        let batch = u64::from(flush_every.max(1)).min(ring_rows / 2).max(1);
        let f = File::create(path).map_err(io)?;
        let ncols = columns.len();
        let row_bytes = match format {
            LogFormat::Bin => ncols * 8,
            LogFormat::Csv => ncols * 26 + 2,
            LogFormat::Mcap => ncols * 40 + 256,
        };
        let mut w = BufWriter::with_capacity(row_bytes * batch as usize + 4096, f);
        let sink = match format {
            LogFormat::Mcap => Sink::Mcap(Box::new(
                crate::mcap_log::McapRowWriter::new(w, joints, config_toml, columns, CELL_MCAP)
                    .map_err(|e| LogError::Format {
                        path: path.to_path_buf(),
                        what: e.to_string(),
                    })?,
            )),
            LogFormat::Bin => {
                w.write_all(MAGIC).map_err(io)?;
                w.write_all(&(joints as u32).to_le_bytes()).map_err(io)?;
                w.write_all(&(ncols as u32).to_le_bytes()).map_err(io)?;
                w.write_all(&(config_toml.len() as u32).to_le_bytes())
                    .map_err(io)?;
                w.write_all(config_toml.as_bytes()).map_err(io)?;
                for c in columns {
                    w.write_all(&(c.len() as u16).to_le_bytes()).map_err(io)?;
                    w.write_all(c.as_bytes()).map_err(io)?;
                }
                w.flush().map_err(io)?;
                Sink::Plain(w, format)
            }
            LogFormat::Csv => {
                writeln!(w, "# railmill cell log v1 joints={joints}").map_err(io)?;
                for line in config_toml.lines() {
                    writeln!(w, "#| {line}").map_err(io)?;
                }
                writeln!(w, "{}", columns.join(",")).map_err(io)?;
                w.flush().map_err(io)?;
                Sink::Plain(w, format)
            }
        };
        let ring = Arc::new(Ring {
            slots: (0..ring_rows as usize * ncols)
                .map(|_| AtomicU64::new(0))
                .collect(),
            rows: ring_rows,
            ncols,
            head: AtomicU64::new(0),
            tail: AtomicU64::new(0),
            flush_to: AtomicU64::new(0),
            closing: AtomicBool::new(false),
            flush_interval_us: AtomicU64::new(DEFAULT_FLUSH_INTERVAL.as_micros() as u64),
            failed: AtomicBool::new(false),
            error: Mutex::new(None),
        });
        let r2 = ring.clone();
        let writer = std::thread::Builder::new()
            .name("railmill-log".into())
            .spawn(move || writer_thread(&r2, sink, batch))
            .map_err(io)?;
        let waker = writer.thread().clone();
        Ok(Self {
            ring,
            writer: Some(writer),
            close_error: None,
            waker,
            path: path.to_path_buf(),
            batch,
            since_wake: 0,
            published: 0,
            dropped: 0,
        })
    }

    /// Sets the writer's flush interval (default [`DEFAULT_FLUSH_INTERVAL`]; at least 1 ms):
    /// rows that waited this long are written even when the batch is not full.
    pub fn set_flush_interval(&mut self, every: Duration) {
        let us = every.as_micros().clamp(1000, u128::from(u32::MAX)) as u64;
        self.ring.flush_interval_us.store(us, Ordering::Relaxed);
        self.waker.unpark();
    }

    /// The writer's flush interval.
    pub fn flush_interval(&self) -> Duration {
        Duration::from_micros(self.ring.flush_interval_us.load(Ordering::Relaxed))
    }

    /// A crash of the process loses at most this many rows (the ring: rows not yet handed to
    /// the OS are always in it).
    pub fn max_rows_lost_on_crash(&self) -> u32 {
        self.ring.rows as u32
    }
    /// Rows per write of the writer thread (while it keeps up, a crash loses at most one less
    /// plus the rows of its wake-up time).
    pub fn batch_rows(&self) -> u64 {
        self.batch
    }
    /// Rows accepted (handed to the ring).
    pub fn rows(&self) -> u64 {
        self.published
    }
    /// Rows dropped because the ring was full (the writer fell behind by the whole ring).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn writer_error(&self) -> LogError {
        let what = self
            .ring
            .error
            .lock()
            .map(|e| e.clone())
            .unwrap_or_default()
            .unwrap_or_else(|| "stopped".into());
        LogError::Writer {
            path: self.path.clone(),
            what,
        }
    }

    /// Appends one row: copies it into the ring and returns; never waits for the writer, never
    /// allocates. A full ring drops the row (counted in [`Recorder::dropped`]).
    pub fn write(&mut self, row: &[f64]) -> Result<(), LogError> {
        let ring = &*self.ring;
        if row.len() != ring.ncols {
            return Err(LogError::RowWidth {
                got: row.len(),
                expected: ring.ncols,
            });
        }
        if ring.failed.load(Ordering::Relaxed) {
            return Err(self.writer_error());
        }
        if self.writer.is_none() {
            return Err(LogError::Closed {
                path: self.path.clone(),
            });
        }
        let head = self.published;
        if head - ring.tail.load(Ordering::Acquire) >= ring.rows {
            self.dropped += 1;
            return Ok(());
        }
        let base = (head % ring.rows) as usize * ring.ncols;
        for (slot, v) in ring.slots[base..base + ring.ncols].iter().zip(row) {
            slot.store(v.to_bits(), Ordering::Relaxed);
        }
        ring.head.store(head + 1, Ordering::Release);
        self.published += 1;
        self.since_wake += 1;
        if self.since_wake >= self.batch {
            self.since_wake = 0;
            self.waker.unpark();
        }
        Ok(())
    }

    /// Waits (up to 10 s) until every accepted row is handed to the OS, and keeps the log
    /// open. Not for the loop body (a cycle never waits for the writer); the loop's end is
    /// [`Recorder::close`].
    pub fn flush(&mut self) -> Result<(), LogError> {
        let ring = &*self.ring;
        ring.flush_to.store(self.published, Ordering::Release);
        self.waker.unpark();
        let end = Instant::now() + Duration::from_secs(10);
        while ring.tail.load(Ordering::Acquire) < self.published {
            if ring.failed.load(Ordering::Relaxed) {
                return Err(self.writer_error());
            }
            if Instant::now() > end {
                return Err(LogError::Writer {
                    path: self.path.clone(),
                    what: "did not catch up within 10 s".into(),
                });
            }
            self.waker.unpark();
            std::thread::sleep(Duration::from_micros(200));
        }
        Ok(())
    }

    /// Ends the log: the writer hands every accepted row to the OS, writes the format's end
    /// (MCAP's summary and footer) and stops; the first failure of any of that is the error,
    /// so a final write that fails is reported. Waits at most [`CLOSE_TIMEOUT`] for the
    /// writer (a writer stuck in the OS past that is left behind, and said so). Not for the
    /// loop body: [`crate::cell::run_cell`] calls it once, after its last cycle, on every
    /// end. Closing again gives the same answer; a row written after the close is
    /// [`LogError::Closed`]. Dropping a recorder closes it too, but can only ignore a failure.
    pub fn close(&mut self) -> Result<(), LogError> {
        if let Some(w) = self.writer.take() {
            let ring = &*self.ring;
            ring.flush_to.store(self.published, Ordering::Release);
            ring.closing.store(true, Ordering::Release);
            self.waker.unpark();
            let end = Instant::now() + CLOSE_TIMEOUT;
            while !w.is_finished() && Instant::now() < end {
                self.waker.unpark();
                std::thread::sleep(Duration::from_micros(200));
            }
            if !w.is_finished() {
                let left = self.published - ring.tail.load(Ordering::Acquire);
                self.close_error = Some(format!(
                    "did not finish within {} s ({left} rows not yet written)",
                    CLOSE_TIMEOUT.as_secs()
                ));
            } else if w.join().is_err() {
                self.close_error = Some("the writer thread panicked".into());
            }
        }
        if self.ring.failed.load(Ordering::Acquire) {
            return Err(self.writer_error());
        }
        match &self.close_error {
            Some(what) => Err(LogError::Writer {
                path: self.path.clone(),
                what: what.clone(),
            }),
            None => Ok(()),
        }
    }
}

impl Drop for Recorder {
    /// The fallback for a recorder that was not closed (a panic, an early return): closes it
    /// as [`Recorder::close`] does, but a failure can only be ignored here.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The writer: waits for a batch (or a flush / close), encodes the rows, hands them to the OS
/// with one `write`, then releases their slots.
fn writer_thread(ring: &Ring, mut w: Sink, batch: u64) {
    let mut row = vec![0.0f64; ring.ncols];
    let mut last_write = Instant::now();
    loop {
        let interval = Duration::from_micros(ring.flush_interval_us.load(Ordering::Relaxed));
        let head = ring.head.load(Ordering::Acquire);
        let tail = ring.tail.load(Ordering::Relaxed);
        let flush_to = ring.flush_to.load(Ordering::Acquire).min(head);
        let closing = ring.closing.load(Ordering::Acquire);
        let avail = head - tail;
        let n = if flush_to > tail || last_write.elapsed() >= interval {
            avail
        } else {
            avail / batch * batch
        };
        if n > 0 {
            let mut r: std::io::Result<()> = Ok(());
            for k in tail..tail + n {
                let base = (k % ring.rows) as usize * ring.ncols;
                for (v, slot) in row.iter_mut().zip(&ring.slots[base..base + ring.ncols]) {
                    *v = f64::from_bits(slot.load(Ordering::Relaxed));
                }
                r = r.and_then(|_| w.write_row(&row));
            }
            r = r.and_then(|_| w.flush());
            if let Err(e) = r {
                if let Ok(mut g) = ring.error.lock() {
                    *g = Some(e.to_string());
                }
                ring.failed.store(true, Ordering::Release);
                return;
            }
            ring.tail.store(tail + n, Ordering::Release);
            last_write = Instant::now();
            continue;
        }
        if closing {
            if let Err(e) = w.finish() {
                if let Ok(mut g) = ring.error.lock() {
                    *g = Some(e.to_string());
                }
                ring.failed.store(true, Ordering::Release);
            }
            return;
        }
        // wake by itself at the flush interval (a full batch or a flush wakes it sooner): a
        // row waits at most about one interval before it is written
        std::thread::park_timeout(interval);
    }
}

fn encode(w: &mut BufWriter<File>, format: LogFormat, row: &[f64]) -> std::io::Result<()> {
    match format {
        LogFormat::Mcap => Err(std::io::Error::other("MCAP rows go through McapRowWriter")),
        LogFormat::Bin => row.iter().try_for_each(|v| w.write_all(&v.to_le_bytes())),
        LogFormat::Csv => {
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    w.write_all(b",")?;
                }
                write!(w, "{v:?}")?;
            }
            w.write_all(b"\n")
        }
    }
}

/// A log read back.
#[derive(Debug, Clone)]
pub struct Log {
    pub joints: usize,
    pub config_toml: String,
    pub columns: Vec<String>,
    /// Row-major values.
    pub data: Vec<f64>,
    /// The file ended in a partial row (a write cut short, e.g. by a crash), which was not
    /// read: a reader should say so (`replay` does).
    pub partial_last_row: bool,
}

impl Log {
    pub fn rows(&self) -> usize {
        if self.columns.is_empty() {
            0
        } else {
            self.data.len() / self.columns.len()
        }
    }
    pub fn row(&self, i: usize) -> &[f64] {
        let n = self.columns.len();
        &self.data[i * n..(i + 1) * n]
    }
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Reads a log of either format (told apart by the binary magic).
    pub fn read(path: &Path) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let fmt = |what: String| LogError::Format {
            path: path.to_path_buf(),
            what,
        };
        let mut f = BufReader::new(File::open(path).map_err(io)?);
        let mut magic = [0u8; 8];
        let got = f.read(&mut magic).map_err(io)?;
        if got == 8 && &magic == crate::mcap_log::MAGIC {
            let mut bytes = magic.to_vec();
            f.read_to_end(&mut bytes).map_err(io)?;
            let m = crate::mcap_log::read(&bytes).map_err(|e| fmt(e.to_string()))?;
            if let Some(kind) = m
                .record
                .as_deref()
                .filter(|k| *k != CELL_MCAP.schema_prefix)
            {
                return Err(fmt(format!(
                    "a railmill MCAP record of kind `{kind}`, not a cell log (`{}`){}",
                    CELL_MCAP.schema_prefix,
                    if kind == "railmill.sim" {
                        ": a simulated trace of `simulate --out` or `reproduce --out`"
                    } else {
                        ""
                    }
                )));
            }
            return Ok(Log {
                joints: m.joints,
                config_toml: m.config_toml,
                columns: m.columns,
                data: m.data,
                partial_last_row: m.partial_last_row,
            });
        }
        if got == 8 && &magic == MAGIC {
            let mut rest = Vec::new();
            f.read_to_end(&mut rest).map_err(io)?;
            let mut p = 0usize;
            let mut take = |n: usize| -> Result<&[u8], LogError> {
                if p + n > rest.len() {
                    return Err(fmt(format!("header truncated at byte {}", p + 8)));
                }
                p += n;
                Ok(&rest[p - n..p])
            };
            let u32le = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize;
            let joints = u32le(take(4)?);
            let ncols = u32le(take(4)?);
            let clen = u32le(take(4)?);
            let config_toml = String::from_utf8(take(clen)?.to_vec())
                .map_err(|_| fmt("config is not UTF-8".into()))?;
            let mut columns = Vec::with_capacity(ncols);
            for _ in 0..ncols {
                let b = take(2)?;
                let l = u16::from_le_bytes([b[0], b[1]]) as usize;
                columns.push(
                    String::from_utf8(take(l)?.to_vec())
                        .map_err(|_| fmt("column name is not UTF-8".into()))?,
                );
            }
            let body = &rest[p..];
            let row_bytes = ncols * 8;
            if ncols == 0 {
                return Err(fmt("no columns".into()));
            }
            // a crash can leave a partial last row: not read, and reported
            let whole = body.len() / row_bytes * row_bytes;
            let partial_last_row = whole != body.len();
            let data = body[..whole]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect();
            return Ok(Log {
                joints,
                config_toml,
                columns,
                data,
                partial_last_row,
            });
        }
        // the CSV log's first line, in full: a Markdown file starting "# railmill" is not one
        let csv_line = b"# railmill cell log v1 joints=";
        let mut start = magic[..got].to_vec();
        if start.as_slice() == &csv_line[..got.min(8)] {
            let mut more = vec![0u8; csv_line.len() - got];
            let n = f.read(&mut more).map_err(io)?;
            start.extend_from_slice(&more[..n]);
        }
        if start.as_slice() != csv_line {
            return Err(fmt(
                "not a railmill cell log: it starts with neither the binary log's magic (RMCLOG01), MCAP's, nor the CSV log's line `# railmill cell log v1 joints=N`"
                    .into(),
            ));
        }
        // CSV. Every row is a line ending in '\n'; a crash can leave the last line without
        // its end (and a number cut short): that line is not read, and reported.
        let mut file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let ends_in_newline = len == 0 || {
            use std::io::{Seek, SeekFrom};
            let mut last = [0u8; 1];
            file.seek(SeekFrom::End(-1)).map_err(io)?;
            file.read_exact(&mut last).map_err(io)?;
            file.seek(SeekFrom::Start(0)).map_err(io)?;
            last[0] == b'\n'
        };
        let mut joints = 0;
        let mut config = String::new();
        let mut columns: Vec<String> = Vec::new();
        let mut data = Vec::new();
        let mut partial_last_row = false;
        let mut lines = BufReader::new(file).lines().enumerate().peekable();
        while let Some((ln, line)) = lines.next() {
            let line = line.map_err(io)?;
            if let Some(rest) = line.strip_prefix("#| ") {
                config.push_str(rest);
                config.push('\n');
            } else if line == "#|" {
                config.push('\n');
            } else if let Some(rest) = line.strip_prefix("# railmill cell log v1 joints=") {
                joints = rest
                    .trim()
                    .parse()
                    .map_err(|_| fmt(format!("line {}: bad joints {rest:?}", ln + 1)))?;
            } else if line.starts_with('#') {
                continue;
            } else if columns.is_empty() {
                columns = line.split(',').map(str::to_string).collect();
            } else if lines.peek().is_none() && !ends_in_newline {
                partial_last_row = true;
            } else {
                let before = data.len();
                for (i, v) in line.split(',').enumerate() {
                    match v.parse::<f64>() {
                        Ok(x) => data.push(x),
                        Err(_) => {
                            return Err(fmt(format!(
                                "line {}, column {}: {v:?} is not a number",
                                ln + 1,
                                i + 1
                            )));
                        }
                    }
                }
                let got = data.len() - before;
                if got != columns.len() {
                    return Err(fmt(format!(
                        "line {}: {got} values where the header has {} columns",
                        ln + 1,
                        columns.len()
                    )));
                }
            }
        }
        if columns.is_empty() {
            return Err(fmt("no header row (not a railmill cell log?)".into()));
        }

        Ok(Log {
            joints,
            config_toml: config,
            columns,
            data,
            partial_last_row,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cols() -> Vec<String> {
        vec!["a".into(), "b".into(), "c".into()]
    }

    #[test]
    fn both_formats_roundtrip_exactly() {
        let dir = std::env::temp_dir().join(format!("railmill-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for fmt in [LogFormat::Bin, LogFormat::Csv, LogFormat::Mcap] {
            let p = dir.join(match fmt {
                LogFormat::Csv => "x.csv",
                LogFormat::Bin => "x.bin",
                LogFormat::Mcap => "x.mcap",
            });
            assert_eq!(LogFormat::from_path(&p), fmt);
            let rows = [
                [0.1 + 0.2, -0.0, f64::MIN_POSITIVE],
                [1e300, 1.0 / 3.0, 123456789.0],
            ];
            {
                let mut r =
                    Recorder::create(&p, fmt, 7, "a = 1\n\n[b]\nc = \"x\"\n", &cols(), 10).unwrap();
                for row in &rows {
                    r.write(row).unwrap();
                }
                assert!(matches!(r.write(&[1.0]), Err(LogError::RowWidth { .. })));
            }
            let log = Log::read(&p).unwrap();
            assert_eq!(log.joints, 7);
            assert_eq!(log.config_toml, "a = 1\n\n[b]\nc = \"x\"\n");
            assert_eq!(log.columns, cols());
            assert_eq!(log.rows(), 2);
            for (i, row) in rows.iter().enumerate() {
                for (a, b) in row.iter().zip(log.row(i)) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{fmt:?}");
                }
            }
        }
    }

    #[test]
    fn a_partial_last_row_is_reported_and_a_partial_inner_row_is_an_error() {
        let dir = std::env::temp_dir().join(format!("railmill-part-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["p.bin", "p.csv"] {
            let p = dir.join(name);
            {
                let fmt = LogFormat::from_path(&p);
                let mut r = Recorder::create(&p, fmt, 7, "", &cols(), 10).unwrap();
                for i in 0..3 {
                    r.write(&[i as f64, 1.5, -2.0]).unwrap();
                }
            }
            let whole = Log::read(&p).unwrap();
            assert_eq!((whole.rows(), whole.partial_last_row), (3, false), "{name}");
            // cut the file inside its last row
            let bytes = std::fs::read(&p).unwrap();
            let cut = if name.ends_with(".bin") {
                bytes.len() - 5
            } else {
                bytes.len() - 4
            };
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let part = Log::read(&p).unwrap();
            assert_eq!((part.rows(), part.partial_last_row), (2, true), "{name}");
            assert_eq!(part.row(1), whole.row(1));
        }
        // a short line with lines after it is not a crash's tail: an error naming the line
        let p = dir.join("inner.csv");
        {
            let mut r = Recorder::create(&p, LogFormat::Csv, 7, "", &cols(), 10).unwrap();
            for i in 0..3 {
                r.write(&[i as f64, 1.5, -2.0]).unwrap();
            }
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let n = lines.len();
        let short = lines[n - 2].rsplit_once(',').unwrap().0.to_string();
        let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        broken[n - 2] = short;
        std::fs::write(&p, broken.join("\n") + "\n").unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(
            e.contains(&format!(
                "line {}: 2 values where the header has 3 columns",
                n - 1
            )),
            "{e}"
        );
        // and a complete last line with too few values is not a cut: an error too
        let mut broken: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        broken[n - 1] = lines[n - 1].rsplit_once(',').unwrap().0.to_string();
        std::fs::write(&p, broken.join("\n") + "\n").unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(e.contains(&format!("line {n}: 2 values")), "{e}");
    }

    /// The child half of the crash test: writes rows, notes how many the recorder
    /// accepted, and aborts the process (no destructors, no flush). Does nothing unless the
    /// parent test started this binary for it.
    #[test]
    fn crash_child() {
        let Ok(p) = std::env::var("RAILMILL_CRASH_LOG") else {
            return;
        };
        let p = PathBuf::from(p);
        let fmt = LogFormat::from_path(&p);
        let mut r = Recorder::with_ring(&p, fmt, 1, "", &cols(), 16, 64).unwrap();
        // this test is about the batches: no flush by time
        r.set_flush_interval(Duration::from_secs(3600));
        // paced like a loop (a batch per millisecond), so the writer normally keeps up
        for i in 0..1000 {
            r.write(&[i as f64, 0.0, 1.0]).unwrap();
            if i % 16 == 15 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        std::fs::write(
            p.with_extension("accepted"),
            format!("{} {}", r.rows(), r.dropped()),
        )
        .unwrap();
        std::process::abort();
    }

    #[test]
    fn a_process_crash_loses_at_most_the_ring() {
        let dir = std::env::temp_dir().join(format!("railmill-crash-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["c.bin", "c.csv", "c.mcap"] {
            let p = dir.join(name);
            let st = std::process::Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "recorder::tests::crash_child", "--nocapture"])
                .env("RAILMILL_CRASH_LOG", &p)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .status()
                .unwrap();
            assert!(!st.success(), "the child must crash (abort)");
            let acc = std::fs::read_to_string(p.with_extension("accepted")).unwrap();
            let mut it = acc.split(' ').map(|x| x.parse::<u64>().unwrap());
            let (accepted, dropped) = (it.next().unwrap(), it.next().unwrap());
            assert_eq!(accepted + dropped, 1000);
            let log = Log::read(&p).unwrap();
            let survived = log.rows() as u64;
            // the bound: at most the ring (64 rows) of what was accepted is lost
            assert!(
                survived + 64 >= accepted && survived <= accepted,
                "{name}: {survived} rows survive of {accepted} accepted, bound 64"
            );
            // the writer hands whole batches of 16 to the OS: the unflushed tail was lost
            assert!(
                survived < accepted && survived % 16 == 0,
                "{name}: {survived}"
            );
            let vals: Vec<f64> = (0..log.rows()).map(|i| log.row(i)[0]).collect();
            assert!(
                vals.windows(2).all(|w| w[1] > w[0]),
                "{name}: rows in order"
            );
            if dropped == 0 {
                assert!(vals.iter().enumerate().all(|(i, v)| *v == i as f64));
            }
        }
    }

    /// Rows that do not fill a batch are written once the flush interval has passed, with no
    /// flush and no close: a crash then loses at most about one interval of rows.
    #[test]
    fn rows_short_of_a_batch_are_written_after_the_flush_interval() {
        let p = std::env::temp_dir().join(format!("railmill-timed-{}.bin", std::process::id()));
        let mut r = Recorder::with_ring(&p, LogFormat::Bin, 1, "", &cols(), 1000, 4000).unwrap();
        assert_eq!(r.flush_interval(), DEFAULT_FLUSH_INTERVAL);
        for i in 0..3 {
            r.write(&[i as f64, 0.0, 1.0]).unwrap();
        }
        let t0 = Instant::now();
        let mut on_disk = 0;
        while t0.elapsed() < Duration::from_secs(5) {
            on_disk = Log::read(&p).unwrap().rows();
            if on_disk == 3 {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let waited = t0.elapsed();
        assert_eq!(
            on_disk, 3,
            "3 rows of a 1000-row batch not written in {waited:?}"
        );
        // a longer interval holds them back (the batch rule alone)
        r.set_flush_interval(Duration::from_secs(3600));
        std::thread::sleep(Duration::from_millis(30));
        r.write(&[3.0, 0.0, 1.0]).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(Log::read(&p).unwrap().rows(), 3);
        drop(r);
        assert_eq!(
            Log::read(&p).unwrap().rows(),
            4,
            "the close writes the rest"
        );
        let _ = std::fs::remove_file(&p);
    }

    /// The writer thread blocked in `write` (a pipe nobody reads): the loop's writes still
    /// return at once; what does not fit the ring is dropped and counted, not waited for.
    #[test]
    fn a_stuck_writer_never_blocks_the_loop() {
        use std::os::unix::fs::OpenOptionsExt;
        let p = std::env::temp_dir().join(format!("railmill-fifo-{}", std::process::id()));
        let _ = std::fs::remove_file(&p);
        let ok = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "mkfifo");
        // the read end, opened first (non-blocking) so the writer's open does not wait
        let mut rd = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&p)
            .unwrap();
        let mut r = Recorder::with_ring(&p, LogFormat::Bin, 1, "", &cols(), 1, 8).unwrap();
        // 2.4 MB of rows against a 64 KiB pipe: the writer blocks early
        for i in 0..100_000 {
            r.write(&[i as f64, 0.0, 1.0]).unwrap();
        }
        assert_eq!(r.rows() + r.dropped(), 100_000);
        assert!(r.dropped() > 90_000, "dropped {}", r.dropped());
        // unblock: drain the pipe until the writer closes it
        let drain = std::thread::spawn(move || {
            let mut buf = vec![0u8; 1 << 16];
            let mut total = 0usize;
            let end = Instant::now() + Duration::from_secs(20);
            while Instant::now() < end {
                match rd.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => total += n,
                    Err(_) => std::thread::sleep(Duration::from_millis(1)),
                }
            }
            total
        });
        let accepted = r.rows();
        drop(r);
        let total = drain.join().unwrap();
        let header = 8 + 12 + 3 * 3;
        assert_eq!(total, header + accepted as usize * 24);
        let _ = std::fs::remove_file(&p);
    }

    /// The child half of the failing-close test: a log whose rows can no longer reach the
    /// file (the process's file-size limit set just above the header: EFBIG) after the
    /// header did. Writes what `close` returned, twice, and what a later write returned.
    /// Does nothing unless the parent test started this binary for it.
    #[test]
    fn full_disk_child() {
        let Ok(p) = std::env::var("RAILMILL_FULL_LOG") else {
            return;
        };
        let p = PathBuf::from(p);
        let fmt = LogFormat::from_path(&p);
        // the rows wait for their batch of 1000 (no timed flush): only the close writes them
        let mut r = Recorder::with_ring(&p, fmt, 1, "", &cols(), 1000, 4000).unwrap();
        r.set_flush_interval(Duration::from_secs(3600));
        let header = std::fs::metadata(&p).unwrap().len();
        let lim = libc::rlimit {
            rlim_cur: header + 8,
            rlim_max: libc::RLIM_INFINITY,
        };
        // SAFETY: SIG_IGN for SIGXFSZ (a write past the limit then fails with EFBIG instead
        // of killing the process) and setrlimit on a valid struct: plain system calls, in a
        // process of its own that writes nothing else.
        unsafe {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            assert_eq!(libc::setrlimit(libc::RLIMIT_FSIZE, &lim), 0);
        }
        for i in 0..10 {
            r.write(&[i as f64, 0.5, -1.0]).unwrap();
        }
        let first = format!("{:?}", r.close());
        let again = format!("{:?}", r.close());
        let later = format!("{:?}", r.write(&[0.0, 0.0, 0.0]));
        // SAFETY: as above; the limit lifted again for the report file
        let inf = libc::rlimit {
            rlim_cur: libc::RLIM_INFINITY,
            rlim_max: libc::RLIM_INFINITY,
        };
        unsafe { libc::setrlimit(libc::RLIMIT_FSIZE, &inf) };
        std::fs::write(
            p.with_extension("closed"),
            format!("{first}\n{again}\n{later}\n"),
        )
        .unwrap();
    }

    /// The last rows fail to reach the file after the header did: `close` returns that
    /// failure as a typed error, in every format, and keeps returning it; a row after the
    /// close is refused.
    #[test]
    fn a_failing_final_write_is_reported_by_close() {
        let dir = std::env::temp_dir().join(format!("railmill-full-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["f.bin", "f.csv", "f.mcap"] {
            let p = dir.join(name);
            let st = std::process::Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "recorder::tests::full_disk_child", "--nocapture"])
                .env("RAILMILL_FULL_LOG", &p)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .status()
                .unwrap();
            assert!(st.success(), "{name}: the child ran");
            let got = std::fs::read_to_string(p.with_extension("closed")).unwrap();
            let lines: Vec<&str> = got.lines().collect();
            assert_eq!(lines.len(), 3, "{got}");
            for l in &lines[..2] {
                assert!(
                    l.starts_with("Err(Writer") && l.contains("too large"),
                    "{name}: {l}"
                );
            }
            assert!(lines[2].starts_with("Err("), "{name}: {}", lines[2]);
        }
        // and a close that succeeds: every row on disk, MCAP's footer written, then refused
        let p = std::env::temp_dir().join(format!("railmill-close-{}.mcap", std::process::id()));
        let mut r = Recorder::with_ring(&p, LogFormat::Mcap, 1, "", &cols(), 1000, 4000).unwrap();
        r.set_flush_interval(Duration::from_secs(3600));
        for i in 0..10 {
            r.write(&[i as f64, 0.5, -1.0]).unwrap();
        }
        r.close().unwrap();
        r.close().unwrap();
        assert!(matches!(
            r.write(&[0.0, 0.0, 0.0]),
            Err(LogError::Closed { .. })
        ));
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[bytes.len() - 8..], crate::mcap_log::MAGIC, "footer");
        assert_eq!(Log::read(&p).unwrap().rows(), 10);
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn writing_a_row_does_not_allocate() {
        let p = std::env::temp_dir().join(format!("railmill-noalloc-{}.csv", std::process::id()));
        let mut r = Recorder::create(&p, LogFormat::Csv, 1, "", &cols(), 50).unwrap();
        let mut rb =
            Recorder::create(&p.with_extension("bin"), LogFormat::Bin, 1, "", &cols(), 50).unwrap();
        assert_no_alloc::assert_no_alloc(|| {
            for i in 0..500 {
                r.write(&[i as f64 * 0.1, -1.5e-7, 3.0]).unwrap();
                rb.write(&[i as f64 * 0.1, -1.5e-7, 3.0]).unwrap();
            }
        });
    }

    #[test]
    fn garbage_is_a_typed_error() {
        let p = std::env::temp_dir().join(format!("railmill-garbage-{}.csv", std::process::id()));
        std::fs::write(&p, "# railmill cell log v1 joints=1\na,b\n1,zz\n").unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(e.contains("line 3, column 2"), "{e}");
        // a file that is not a log says so (it was read as a CSV log with a bad row)
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(e.contains("not a railmill cell log"), "{e}");
        // also one that starts as the CSV log's line does (a Markdown title), and a short one
        for text in ["# railmill\n\nrailmill is a Rust library\n", "# rail"] {
            std::fs::write(&p, text).unwrap();
            let e = Log::read(&p).unwrap_err().to_string();
            assert!(e.contains("not a railmill cell log"), "{text:?}: {e}");
        }
        // an MCAP record that is not a cell log (a trace's columns) says so
        let pm = p.with_extension("mcap");
        let mut w = crate::mcap_log::McapRowWriter::new(
            std::io::BufWriter::new(File::create(&pm).unwrap()),
            7,
            "",
            &["t_s".to_string(), "f_n_n".to_string()],
            crate::mcap_log::Layout {
                schema_prefix: "railmill.sim",
                ..CELL_MCAP
            },
        )
        .unwrap();
        w.write_row(&[0.0, 1.0]).unwrap();
        w.finish().unwrap();
        let e = Log::read(&pm).unwrap_err().to_string();
        assert!(
            e.contains("not a cell log") && e.contains("simulated trace"),
            "{e}"
        );
        let p2 = p.with_extension("bin");
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&[7, 0, 0, 0, 3, 0]);
        std::fs::write(&p2, b).unwrap();
        assert!(
            Log::read(&p2)
                .unwrap_err()
                .to_string()
                .contains("truncated")
        );
    }
}
