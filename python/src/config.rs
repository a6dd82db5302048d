//! `Scenario` and `ControllerParams`: a scenario or a controller's parameters loaded from a
//! preset name or a file, read and changed key by key from Python (dotted keys, as the TOML
//! files and `railmill sweep --vary` name them). Every change re-validates the whole
//! configuration, with the library's own checks, so an error names the key, the value and
//! the allowed range exactly as the CLI does.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use railmill_control::ControlParams;
use railmill_sim::Scenario;

use crate::errors;

/// A TOML value as a Python object (tables as dicts, arrays as lists).
pub fn to_py(py: Python<'_>, v: &toml::Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any().unbind()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// A Python object as a TOML value, for `key` (named in the errors).
fn from_py(py: Python<'_>, key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| {
            errors::config(
                py,
                format!("`{key}`: {v} does not fit a 64-bit integer"),
                Some(key),
                None,
            )
        })?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract()?;
            let sub = format!("{key}.{k}");
            t.insert(k, from_py(py, &sub, &x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(from_py(py, &format!("{key}[{i}]"), &x?)?);
        }
        return Ok(toml::Value::Array(a));
    }
    // numpy scalars and other numbers
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(PyTypeError::new_err(format!(
        "`{key}`: a {} cannot be a TOML value (use bool, int, float, str, list or dict)",
        v.get_type().name()?
    )))
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a bool",
        toml::Value::Datetime(_) => "a datetime",
        toml::Value::Array(_) => "a list",
        toml::Value::Table(_) => "a table",
    }
}

/// Every leaf key of `v`, dotted (lists are leaves).
pub fn leaf_keys(v: &toml::Value) -> Vec<String> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, x, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    let mut out = Vec::new();
    walk("", v, &mut out);
    out
}

fn lookup<'a>(v: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(v, |cur, p| cur.as_table()?.get(p))
}

fn lookup_mut<'a>(v: &'a mut toml::Value, key: &str) -> Option<&'a mut toml::Value> {
    key.split('.')
        .try_fold(v, |cur, p| cur.as_table_mut()?.get_mut(p))
}

fn unknown(py: Python<'_>, what: &str, key: &str, root: &toml::Value) -> PyErr {
    let keys = leaf_keys(root);
    // the keys under the longest prefix of `key` that exists, to point at the right table
    let mut prefix = key;
    let near: Vec<String> = loop {
        let under: Vec<String> = keys
            .iter()
            .filter(|k| k.starts_with(prefix) && !prefix.is_empty())
            .cloned()
            .collect();
        if !under.is_empty() || prefix.is_empty() {
            break under;
        }
        prefix = prefix.rsplit_once('.').map(|(a, _)| a).unwrap_or("");
    };
    let hint = if near.is_empty() {
        format!("the top-level keys are {}", top_level(root).join(", "))
    } else {
        format!("keys there: {}", near.join(", "))
    };
    errors::unknown_key(
        py,
        format!("{what} has no key `{key}` ({hint})"),
        key,
        Some(keys),
    )
}

fn top_level(root: &toml::Value) -> Vec<String> {
    root.as_table()
        .map(|t| t.keys().cloned().collect())
        .unwrap_or_default()
}

/// `root` with `key` set to the Python value `value`, whose type must be the key's (an int is
/// taken for a float key).
fn set_key(
    py: Python<'_>,
    what: &str,
    root: &mut toml::Value,
    key: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let snapshot = root.clone();
    let new = from_py(py, key, value)?;
    let Some(entry) = lookup_mut(root, key) else {
        return Err(unknown(py, what, key, &snapshot));
    };
    let new = match (&*entry, new) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (old, new) if std::mem::discriminant(old) == std::mem::discriminant(&new) => new,
        (old, new) => {
            return Err(errors::config(
                py,
                format!(
                    "`{key}` is {}; got {} ({})",
                    type_name(old),
                    type_name(&new),
                    value.repr()?
                ),
                Some(key),
                None,
            ));
        }
    };
    *entry = new;
    Ok(())
}

/// A scenario: everything one simulated run needs (railmill-sim `Scenario`).
///
/// `Scenario.load("paper-sim")` or `Scenario.load("my.toml")`; `sc["process.cut.feed_mm_s"]`
/// reads a key, `sc["process.cut.feed_mm_s"] = 6.0` changes it (validated at once:
/// `RangeError` / `UnknownKeyError` / `ConfigError` name the key).
#[pyclass(module = "railmill._railmill", name = "Scenario")]
#[derive(Clone)]
pub struct PyScenario {
    pub sc: Scenario,
    /// The file or preset it came from (relative files it names are found beside it).
    pub origin: String,
}

impl PyScenario {
    fn value(&self) -> toml::Value {
        toml::Value::try_from(&self.sc).expect("a scenario serialises")
    }
    /// The scenario with seed `seed` (railmill-sim's `Scenario::with_seed`: as a file with
    /// that seed reads, the process's random fields as well as the sensor's noise).
    pub fn with_seed(mut self, py: Python<'_>, seed: u64) -> PyResult<Self> {
        self.sc = self
            .sc
            .with_seed(seed, &self.origin)
            .map_err(|e| errors::scenario(py, e))?;
        Ok(self)
    }
    /// A scenario argument: a `Scenario` or a preset name / file.
    pub fn from_arg(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(s) = v.extract::<PyRef<PyScenario>>() {
            return Ok(s.clone());
        }
        if let Ok(name) = v.extract::<String>() {
            return Self::load(py, &name);
        }
        Err(PyTypeError::new_err(
            "scenario: a railmill.Scenario, a preset name or a .toml file",
        ))
    }
}

#[pymethods]
impl PyScenario {
    /// A scenario preset (`paper-sim`, `paper-experiment`, `full-blade`) or a `.toml` file.
    #[staticmethod]
    pub fn load(py: Python<'_>, name_or_file: &str) -> PyResult<Self> {
        let sc = Scenario::load(name_or_file).map_err(|e| errors::scenario(py, e))?;
        let presets = railmill_sim::scenario::PRESETS;
        let origin = if presets.get(name_or_file).is_some() {
            presets.path(name_or_file)
        } else {
            name_or_file.to_string()
        };
        Ok(Self { sc, origin })
    }

    /// A scenario from TOML text; `origin` names it in errors, and relative files it names are
    /// looked up beside `origin`.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    pub fn from_toml(py: Python<'_>, text: &str, origin: &str) -> PyResult<Self> {
        let sc = Scenario::from_toml_str(text, origin).map_err(|e| errors::scenario(py, e))?;
        Ok(Self {
            sc,
            origin: origin.to_string(),
        })
    }

    /// The scenario as a TOML file (loads back with `from_toml`).
    pub fn to_toml(&self) -> String {
        self.sc.to_toml_string()
    }

    #[getter]
    fn name(&self) -> String {
        self.sc.name.clone()
    }
    #[getter]
    fn origin(&self) -> String {
        self.origin.clone()
    }
    /// The seed of every random draw of a run.
    #[getter]
    fn seed(&self) -> u64 {
        self.sc.seed
    }
    /// The controller a run uses when none is given.
    #[getter]
    fn controller(&self) -> String {
        self.sc.control.controller.to_string()
    }
    /// Machined length, mm.
    #[getter]
    fn length_mm(&self) -> f64 {
        self.sc.length_mm()
    }

    /// The scenario with its machined length cut to `length_mm` (1 ..= its length; the
    /// evaluation segments clipped, those beyond it dropped), as `railmill sweep --length-mm`
    /// cuts it. Raises RangeError.
    fn shortened(&self, py: Python<'_>, length_mm: f64) -> PyResult<Self> {
        let mut points = railmill_sim::sweep::plan(&self.sc, &[], Some(length_mm))
            .map_err(|e| errors::sweep(py, e))?;
        let (_, sc) = points
            .pop()
            .expect("a plan without varied keys has one point");
        Ok(Self {
            sc,
            origin: self.origin.clone(),
        })
    }

    /// Every key, dotted (lists such as `segments` are one key).
    fn keys(&self) -> Vec<String> {
        leaf_keys(&self.value())
    }

    fn __contains__(&self, key: &str) -> bool {
        lookup(&self.value(), key).is_some()
    }

    fn __getitem__(&self, py: Python<'_>, key: &str) -> PyResult<Py<PyAny>> {
        let v = self.value();
        match lookup(&v, key) {
            Some(x) => to_py(py, x),
            None => Err(unknown(py, "the scenario", key, &v)),
        }
    }

    fn __setitem__(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut v = self.value();
        set_key(py, "the scenario", &mut v, key, value)?;
        self.sc =
            Scenario::from_toml_value(v, &self.origin).map_err(|e| errors::scenario(py, e))?;
        Ok(())
    }

    /// A copy (changes to it leave this one alone).
    fn copy(&self) -> Self {
        self.clone()
    }
    fn __copy__(&self) -> Self {
        self.clone()
    }
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }
    /// Pickles as its TOML text and origin (Ray, multiprocessing).
    fn __reduce__(&self, py: Python<'_>) -> PyResult<(Py<PyAny>, (String, String))> {
        let ctor = py
            .import("railmill._railmill")?
            .getattr("Scenario")?
            .getattr("from_toml")?
            .unbind();
        Ok((ctor, (self.to_toml(), self.origin.clone())))
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .extract::<PyRef<PyScenario>>()
            .is_ok_and(|o| o.sc == self.sc)
    }
    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, origin={:?}, seed={}, controller={:?})",
            self.sc.name, self.origin, self.sc.seed, self.sc.control.controller
        )
    }
}

/// A controller's parameters (railmill-control `ControlParams`): the `paper` preset or a
/// `.toml` file, read and changed key by key like a `Scenario` (`p["tangential.feed_bound"]`).
#[pyclass(module = "railmill._railmill", name = "ControllerParams")]
#[derive(Clone)]
pub struct PyControllerParams {
    pub p: ControlParams,
    pub origin: String,
}

impl PyControllerParams {
    fn value(&self) -> toml::Value {
        toml::Value::try_from(&self.p).expect("controller parameters serialise")
    }
}

#[pymethods]
impl PyControllerParams {
    /// A controller-parameter preset (`paper`) or a `.toml` file.
    #[staticmethod]
    pub fn load(py: Python<'_>, name_or_file: &str) -> PyResult<Self> {
        let p = ControlParams::load(name_or_file).map_err(|e| errors::params(py, &e))?;
        Ok(Self {
            p,
            origin: name_or_file.to_string(),
        })
    }

    /// The parameters `scenario` gives `controller` (default: the scenario's controller):
    /// the preset or file its `control.params` names, where `tuned` names each controller's
    /// tuner output `tuned-<kind>` (railmill-sim's `params_name`). Without the scenario's cell
    /// facts, which a run sets on any parameters it is given.
    #[staticmethod]
    #[pyo3(signature = (scenario, controller = None))]
    pub fn of_scenario(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        controller: Option<&str>,
    ) -> PyResult<Self> {
        let sc = PyScenario::from_arg(py, scenario)?.sc;
        let kind = crate::sim::controller_kind(py, &sc, controller)?;
        let name = railmill_sim::run::params_name(&sc, kind);
        Self::load(py, &name)
    }

    /// Parameters from TOML text (sections and keys left out take their defaults).
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    pub fn from_toml(py: Python<'_>, text: &str, origin: &str) -> PyResult<Self> {
        let p = ControlParams::from_toml_str(text, origin).map_err(|e| errors::params(py, &e))?;
        Ok(Self {
            p,
            origin: origin.to_string(),
        })
    }

    pub fn to_toml(&self) -> String {
        self.p.to_toml_string()
    }
    #[getter]
    fn origin(&self) -> String {
        self.origin.clone()
    }
    fn keys(&self) -> Vec<String> {
        leaf_keys(&self.value())
    }
    fn __contains__(&self, key: &str) -> bool {
        lookup(&self.value(), key).is_some()
    }
    fn __getitem__(&self, py: Python<'_>, key: &str) -> PyResult<Py<PyAny>> {
        let v = self.value();
        match lookup(&v, key) {
            Some(x) => to_py(py, x),
            None => Err(unknown(py, "the controller parameters", key, &v)),
        }
    }
    fn __setitem__(&mut self, py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut v = self.value();
        set_key(py, "the controller parameters", &mut v, key, value)?;
        let p: ControlParams = v.try_into().map_err(|e: toml::de::Error| {
            errors::config(
                py,
                format!("{}: `{key}`: {}", self.origin, e.to_string().trim_end()),
                Some(key),
                Some(&self.origin),
            )
        })?;
        p.validate(&self.origin)
            .map_err(|e| errors::params(py, &e))?;
        self.p = p;
        Ok(())
    }
    fn copy(&self) -> Self {
        self.clone()
    }
    fn __copy__(&self) -> Self {
        self.clone()
    }
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }
    fn __reduce__(&self, py: Python<'_>) -> PyResult<(Py<PyAny>, (String, String))> {
        let ctor = py
            .import("railmill._railmill")?
            .getattr("ControllerParams")?
            .getattr("from_toml")?
            .unbind();
        Ok((ctor, (self.to_toml(), self.origin.clone())))
    }
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .extract::<PyRef<PyControllerParams>>()
            .is_ok_and(|o| o.p == self.p)
    }
    fn __repr__(&self) -> String {
        format!("ControllerParams(origin={:?})", self.origin)
    }
}
