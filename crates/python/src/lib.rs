//! `swarmsteer._swarmsteer`: the native module behind the Python package `swarmsteer`.
//!
//! A thin shell over `swarmsteer-core` and `swarmsteer-io`: arguments are checked and
//! converted here, every computation is the library's own, every library error becomes
//! a Python exception carrying the library's message ([`errors`]), and the GIL is
//! released while fields are solved, policies decide and swarms move.

mod control;
mod convert;
mod envs;
mod errors;
mod field;
mod run;
mod sim;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _swarmsteer(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(field::load_map, m)?)?;
    m.add_class::<field::PyField>()?;
    m.add_class::<control::PyController>()?;
    m.add_class::<sim::PySimulation>()?;
    m.add_class::<envs::PyGatherBatch>()?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::coils, m)?)?;
    m.add(
        "POLICIES",
        swarmsteer_core::steer::PolicySpec::NAMES.to_vec(),
    )?;
    m.add(
        "PRESETS",
        swarmsteer_core::sim::PRESETS
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
