//! Reading a log back, in any of its formats.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use super::{CELL_MCAP, LogError, MAGIC};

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
