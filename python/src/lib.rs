//! railmill's Python extension module `railmill._railmill` (PyO3). The Python package
//! `railmill` (python/railmill) re-exports it with docstrings, the sweep executors and the
//! exceptions; `python/railmill/_railmill.pyi` types it.

use pyo3::prelude::*;

mod config;
mod errors;
mod json;
mod robot;
mod sim;

#[pymodule]
fn _railmill(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<config::PyScenario>()?;
    m.add_class::<config::PyControllerParams>()?;
    m.add_class::<sim::PySimResult>()?;
    m.add_class::<robot::PyRobot>()?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::record_cycles, m)?)?;
    m.add_function(wrap_pyfunction!(sim::compare, m)?)?;
    m.add_function(wrap_pyfunction!(sim::_sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sim::_sweep_local, m)?)?;
    m.add_function(wrap_pyfunction!(sim::_run_point, m)?)?;
    m.add_function(wrap_pyfunction!(robot::_bench_rust, m)?)?;
    m.add(
        "CONTROLLERS",
        railmill_control::ControllerKind::ALL
            .map(railmill_control::ControllerKind::name)
            .to_vec(),
    )?;
    m.add("SCENARIOS", railmill_sim::scenario::PRESETS.names())?;
    Ok(())
}
