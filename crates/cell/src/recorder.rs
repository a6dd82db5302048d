//! The cycle recorder: every cycle's inputs, outputs and diagnostics as one row of f64
//! columns, in CSV (for people) or a compact little-endian binary (for volume).
//!
//! Both formats carry the cell configuration (TOML) and the column names in their header, so
//! a log is enough to rebuild the controller and replay it. Values are stored exactly (binary:
//! the f64 bits; CSV: Rust's shortest round-trip decimal), which is what makes replay
//! bit-identical.
//!
//! Crash loss: rows go into a buffer sized for `flush_every` rows and are handed to the OS
//! (one `write`) every `flush_every` rows, so a crash of the process loses at most
//! `flush_every − 1` rows (the OS keeps what it was handed; a power loss can lose more, as
//! the file is not fsynced in the loop). Writing a row does not allocate.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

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
}

/// Log file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    Csv,
    #[default]
    Bin,
}

impl LogFormat {
    /// From a file name: `.csv` → CSV, anything else → binary.
    pub fn from_path(p: &Path) -> Self {
        if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
            LogFormat::Csv
        } else {
            LogFormat::Bin
        }
    }
}

/// Writes rows.
pub struct Recorder {
    w: BufWriter<File>,
    path: PathBuf,
    format: LogFormat,
    ncols: usize,
    flush_every: u32,
    since_flush: u32,
    rows: u64,
}

impl Recorder {
    /// Creates the log and writes its header.
    pub fn create(
        path: &Path,
        format: LogFormat,
        joints: usize,
        config_toml: &str,
        columns: &[String],
        flush_every: u32,
    ) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let flush_every = flush_every.max(1);
        let f = File::create(path).map_err(io)?;
        let row_bytes = match format {
            LogFormat::Bin => columns.len() * 8,
            LogFormat::Csv => columns.len() * 26 + 2,
        };
        let mut w = BufWriter::with_capacity(row_bytes * flush_every as usize + 4096, f);
        match format {
            LogFormat::Bin => {
                w.write_all(MAGIC).map_err(io)?;
                w.write_all(&(joints as u32).to_le_bytes()).map_err(io)?;
                w.write_all(&(columns.len() as u32).to_le_bytes())
                    .map_err(io)?;
                w.write_all(&(config_toml.len() as u32).to_le_bytes())
                    .map_err(io)?;
                w.write_all(config_toml.as_bytes()).map_err(io)?;
                for c in columns {
                    w.write_all(&(c.len() as u16).to_le_bytes()).map_err(io)?;
                    w.write_all(c.as_bytes()).map_err(io)?;
                }
            }
            LogFormat::Csv => {
                writeln!(w, "# railmill cell log v1 joints={joints}").map_err(io)?;
                for line in config_toml.lines() {
                    writeln!(w, "#| {line}").map_err(io)?;
                }
                writeln!(w, "{}", columns.join(",")).map_err(io)?;
            }
        }
        w.flush().map_err(io)?;
        Ok(Self {
            w,
            path: path.to_path_buf(),
            format,
            ncols: columns.len(),
            flush_every,
            since_flush: 0,
            rows: 0,
        })
    }

    /// At most this many rows are lost by a crash of the process.
    pub fn max_rows_lost_on_crash(&self) -> u32 {
        self.flush_every - 1
    }
    pub fn rows(&self) -> u64 {
        self.rows
    }
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row. Allocation-free.
    pub fn write(&mut self, row: &[f64]) -> Result<(), LogError> {
        if row.len() != self.ncols {
            return Err(LogError::RowWidth {
                got: row.len(),
                expected: self.ncols,
            });
        }
        let r = match self.format {
            LogFormat::Bin => row
                .iter()
                .try_for_each(|v| self.w.write_all(&v.to_le_bytes())),
            LogFormat::Csv => (|| {
                for (i, v) in row.iter().enumerate() {
                    if i > 0 {
                        self.w.write_all(b",")?;
                    }
                    write!(self.w, "{v:?}")?;
                }
                self.w.write_all(b"\n")
            })(),
        };
        r.map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.rows += 1;
        self.since_flush += 1;
        if self.since_flush >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), LogError> {
        self.since_flush = 0;
        self.w.flush().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.w.flush();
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
            // a crash can leave a partial last row: drop it
            let whole = body.len() / row_bytes * row_bytes;
            let data = body[..whole]
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect();
            return Ok(Log {
                joints,
                config_toml,
                columns,
                data,
            });
        }
        // CSV
        let f = BufReader::new(File::open(path).map_err(io)?);
        let mut joints = 0;
        let mut config = String::new();
        let mut columns: Vec<String> = Vec::new();
        let mut data = Vec::new();
        for (ln, line) in f.lines().enumerate() {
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
                if data.len() - before != columns.len() {
                    // a partial last line (crash): drop it
                    data.truncate(before);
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
        for fmt in [LogFormat::Bin, LogFormat::Csv] {
            let p = dir.join(if fmt == LogFormat::Csv {
                "x.csv"
            } else {
                "x.bin"
            });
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
    fn a_crash_loses_at_most_flush_every_minus_one_rows() {
        let dir = std::env::temp_dir().join(format!("railmill-crash-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for fmt in [LogFormat::Bin, LogFormat::Csv] {
            let p = dir.join(if fmt == LogFormat::Csv {
                "c.csv"
            } else {
                "c.bin"
            });
            let mut r = Recorder::create(&p, fmt, 1, "", &cols(), 16).unwrap();
            for i in 0..1000 {
                r.write(&[i as f64, 0.0, 1.0]).unwrap();
            }
            let bound = r.max_rows_lost_on_crash() as usize;
            // a crash: the process dies without running destructors
            std::mem::forget(r);
            let log = Log::read(&p).unwrap();
            assert!(
                log.rows() >= 1000 - bound,
                "{fmt:?}: {} rows survive, bound {bound}",
                log.rows()
            );
            assert!(
                log.rows() < 1000,
                "the test must actually lose the unflushed tail"
            );
            assert_eq!(log.row(log.rows() - 1)[0], (log.rows() - 1) as f64);
        }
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
        std::fs::write(&p, "a,b\n1,zz\n").unwrap();
        let e = Log::read(&p).unwrap_err().to_string();
        assert!(e.contains("line 2, column 2"), "{e}");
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
