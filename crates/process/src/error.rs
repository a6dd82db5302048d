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
    /// A value outside its allowed range (railmill-core's one configuration error).
    #[error(transparent)]
    Spec(#[from] railmill_core::SpecError),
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
