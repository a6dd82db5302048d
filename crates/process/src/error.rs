//! Typed errors of the process crate.

/// Everything that can go wrong building or querying a process model.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// A preset name that is not built in.
    #[error("unknown rail preset `{name}` (built-in presets: {known})")]
    UnknownPreset { name: String, known: String },
    /// A file that cannot be read.
    #[error("cannot read `{path}`: {message}")]
    Io { path: String, message: String },
    /// TOML that does not parse or has an unknown key or a wrong type.
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside its allowed range.
    #[error("{origin}: key `{key}` = {value} is out of range (allowed: {allowed})")]
    Range {
        origin: String,
        key: String,
        value: f64,
        allowed: String,
    },
    /// A configuration that is inconsistent as a whole.
    #[error("{origin}: {message}")]
    Invalid { origin: String, message: String },
    /// A key whose value does not fit the others (a duplicated name, a segment that overlaps
    /// the one before it, a cutter too small for the chamfer, …): the key, and what is wrong.
    #[error("{origin}: `{key}`: {message}")]
    Inconsistent {
        origin: String,
        key: String,
        message: String,
    },
    /// A query at an arc length outside the pass.
    #[error("arc length s = {s_mm:.3} mm is outside the pass [0, {length_mm:.3}] mm")]
    OutOfPass { s_mm: f64, length_mm: f64 },
}

pub(crate) fn range(
    origin: &str,
    key: &str,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<(), ProcessError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ProcessError::Range {
            origin: origin.to_string(),
            key: key.to_string(),
            value,
            allowed: format!("{lo} ..= {hi}"),
        })
    }
}

/// [`range`] with a bound that another key sets: `why` says which (it follows the range in
/// the message, e.g. "≤ cutter.diameter_mm / 3").
pub(crate) fn range_because(
    origin: &str,
    key: &str,
    value: f64,
    (lo, hi): (f64, f64),
    why: &str,
) -> Result<(), ProcessError> {
    range(origin, key, value, lo, hi).map_err(|e| match e {
        ProcessError::Range {
            origin,
            key,
            value,
            allowed,
        } => ProcessError::Range {
            origin,
            key,
            value,
            allowed: format!("{allowed}: {why}"),
        },
        other => other,
    })
}

/// `lo < value ≤ hi` (finite): a length that must not be empty.
pub(crate) fn above(
    origin: &str,
    key: &str,
    value: f64,
    (lo, hi): (f64, f64),
    why: &str,
) -> Result<(), ProcessError> {
    if value.is_finite() && value > lo && value <= hi {
        Ok(())
    } else {
        Err(ProcessError::Range {
            origin: origin.to_string(),
            key: key.to_string(),
            value,
            allowed: format!("above {lo}, up to {hi}: {why}"),
        })
    }
}
