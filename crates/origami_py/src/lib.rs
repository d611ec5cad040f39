//! `origami._core`: the Python bindings of `origami_core`. This file only registers the domains.

mod control;
mod errors;
mod filter;
mod json;
mod kinematics;
mod pattern;
mod physics;
mod segment;
mod utils;

use pyo3::prelude::*;

/// The compiled core of the `origami` package. Use it through `origami`, not directly.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    utils::register(m)?;
    pattern::register(m)?;
    kinematics::register(m)?;
    filter::register(m)?;
    physics::register(m)?;
    segment::register(m)?;
    control::register(m)?;
    Ok(())
}
