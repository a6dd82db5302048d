//! Writing: the loop's side (a row into the ring) and the writer thread's (the rows to the file).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{CELL_MCAP, LogError, LogFormat, MAGIC};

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
