//! The Rust errors of railmill as the Python exceptions of `railmill.errors`, with the key,
//! value and range (or argument and shape) as attributes.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use railmill_control::ParamError;
use railmill_sim::ScenarioError;
use railmill_sim::contest::ContestError;
use railmill_sim::run::SimError;
use railmill_sim::sweep::SweepError;

/// An instance of `railmill.errors.<class>` with `message` and the attributes `fields`.
pub fn raise(
    py: Python<'_>,
    class: &str,
    message: impl Into<String>,
    fields: &[(&str, Option<Py<PyAny>>)],
) -> PyErr {
    let message = message.into();
    let build = || -> PyResult<PyErr> {
        let cls = py.import("railmill.errors")?.getattr(class)?;
        let kw = PyDict::new(py);
        for (k, v) in fields {
            kw.set_item(*k, v)?;
        }
        Ok(PyErr::from_value(cls.call((message.clone(),), Some(&kw))?))
    };
    build().unwrap_or_else(|e| e)
}

fn s(py: Python<'_>, v: &str) -> Option<Py<PyAny>> {
    v.into_pyobject(py).ok().map(|o| o.into_any().unbind())
}

/// A `ConfigError` about `key` (None: the whole file).
pub fn config(
    py: Python<'_>,
    message: impl Into<String>,
    key: Option<&str>,
    origin: Option<&str>,
) -> PyErr {
    raise(
        py,
        "ConfigError",
        message,
        &[
            ("key", key.and_then(|k| s(py, k))),
            ("origin", origin.and_then(|o| s(py, o))),
        ],
    )
}

pub fn unknown_key(
    py: Python<'_>,
    message: impl Into<String>,
    key: &str,
    known: Option<Vec<String>>,
) -> PyErr {
    let known = known.and_then(|k| k.into_pyobject(py).ok().map(|o| o.into_any().unbind()));
    raise(
        py,
        "UnknownKeyError",
        message,
        &[("key", s(py, key)), ("known", known)],
    )
}

pub fn range(
    py: Python<'_>,
    message: impl Into<String>,
    origin: &str,
    key: &str,
    value: &str,
    allowed: &str,
) -> PyErr {
    raise(
        py,
        "RangeError",
        message,
        &[
            ("key", s(py, key)),
            ("origin", s(py, origin)),
            ("value", s(py, value)),
            ("allowed", s(py, allowed)),
        ],
    )
}

pub fn scenario(py: Python<'_>, e: ScenarioError) -> PyErr {
    let msg = e.to_string();
    match &e {
        ScenarioError::Spec(e) => range(py, msg, &e.origin, &e.key, &e.value, &e.range),
        ScenarioError::Invalid { origin, key, .. } => config(py, msg, Some(key), Some(origin)),
        ScenarioError::UnknownPreset { name, .. } => config(py, msg, None, Some(name)),
        ScenarioError::Io { origin, .. } | ScenarioError::Parse { origin, .. } => {
            config(py, msg, None, Some(origin))
        }
    }
}

pub fn params(py: Python<'_>, e: &ParamError) -> PyErr {
    let msg = e.to_string();
    match e {
        ParamError::Spec(e) => range(py, msg, &e.origin, &e.key, &e.value, &e.range),
        ParamError::Parse { origin, .. } => config(py, msg, None, Some(origin)),
        ParamError::UnknownPreset(name) => config(py, msg, None, Some(name)),
        ParamError::UnknownSwitch { name, .. } => unknown_key(py, msg, name, None),
        ParamError::Io { path, .. } => config(py, msg, None, Some(path)),
    }
}

pub fn sim(py: Python<'_>, e: SimError) -> PyErr {
    match e {
        SimError::Scenario(e) => scenario(py, e),
        SimError::Params(e) => params(py, &e),
        other => raise(py, "SimulationError", other.to_string(), &[]),
    }
}

pub fn sweep(py: Python<'_>, e: SweepError) -> PyErr {
    let msg = e.to_string();
    match e {
        SweepError::Scenario(e) => scenario(py, e),
        SweepError::UnknownKey { key, .. } => unknown_key(py, msg, &key, None),
        SweepError::Syntax { arg, .. } => config(py, msg, Some(&arg), None),
        SweepError::Repeated { key, .. } => config(py, msg, Some(&key), None),
        SweepError::TooLarge { .. } => config(py, msg, Some("vary"), None),
    }
}

/// A contest's error: a controller spec as a `ConfigError` on `controllers`, the rest as the
/// scenario's or sweep's errors, or a `SimulationError`.
pub fn contest(py: Python<'_>, e: ContestError) -> PyErr {
    let msg = e.to_string();
    match e {
        ContestError::Controller { spec, .. } => config(py, msg, Some("controllers"), Some(&spec)),
        ContestError::Scenario(e) => scenario(py, e),
        ContestError::Sweep(e) => sweep(py, e),
        ContestError::Seeds(_) | ContestError::Tune(_) | ContestError::Ablate(_) => {
            raise(py, "SimulationError", msg, &[])
        }
    }
}

/// The error of a number of evaluation seeds `n` out of range, as a `RangeError` on `seeds`.
pub fn contest_seeds(py: Python<'_>, e: ContestError, n: usize) -> PyErr {
    use railmill_sim::contest::{MAX_SEEDS, stats::MIN_SEEDS};
    match e {
        ContestError::Seeds(m) => range(
            py,
            m,
            "compare",
            "seeds",
            &n.to_string(),
            &format!("{MIN_SEEDS} ..= {MAX_SEEDS}"),
        ),
        other => contest(py, other),
    }
}

/// A `ShapeError` for array `argument`.
pub fn shape(py: Python<'_>, argument: &str, expected: &str, got: &[usize]) -> PyErr {
    let got_t = pyo3::types::PyTuple::new(py, got)
        .ok()
        .map(|t| t.into_any().unbind());
    raise(
        py,
        "ShapeError",
        format!("`{argument}` has shape {got:?}; expected {expected}"),
        &[
            ("argument", s(py, argument)),
            ("expected", s(py, expected)),
            ("got", got_t),
        ],
    )
}

/// A `NonFiniteError` for entry `index` of array `argument`.
pub fn non_finite(py: Python<'_>, argument: &str, index: &[usize], value: f64) -> PyErr {
    let idx = pyo3::types::PyTuple::new(py, index)
        .ok()
        .map(|t| t.into_any().unbind());
    raise(
        py,
        "NonFiniteError",
        format!("`{argument}`{index:?} is {value}: every entry must be finite"),
        &[("argument", s(py, argument)), ("index", idx)],
    )
}
