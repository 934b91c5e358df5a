//! The Python bindings: the only PyO3 code in the crate (feature `python`), split by domain like the core.
//!
//! - [`errors`]: the exception classes from one table, the mapping from [`crate::Error`], the panic catcher;
//! - [`convert`]: NumPy arrays in and out, and the [`convert::Scenario`] of one run from one Python dict;
//! - [`design`], [`sim`], [`sweep`], [`analysis`]: the entry points of Chapters 3, 4, the sweeps and Chapter 5;
//! - [`pool`]: a thread pool of its own for every parallel call.
//!
//! Each entry point converts its arguments, calls the core (releasing the GIL for long work), converts the result
//! back and maps errors. The Python package coerces user input (1-D or 2-D vectors, scalar weights, complex poles,
//! `Model` and `Controller` objects) first, so these take float64 arrays of fixed rank. This module only
//! registers: the functions, the class, the exceptions and the core's limits (`MAX_DELAY`, `SURFACE_TOL`,
//! `ACCURACY_LIMIT`, `METRICS`), so that Python need not copy them.

mod analysis;
mod certify; // certificates beyond local stability
mod chapter5; // Chapter 5's research directions
mod convert;
mod design;
mod errors;
mod export; // the controller for a target
mod pool;
mod reaching; // metrics of the reaching phase and of chattering
mod sim;
mod sweep;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    chapter5::register(m)?; // Chapter 5's research directions
    certify::register(m)?; // certificates beyond local stability
    reaching::register(m)?; // metrics of the reaching phase and of chattering
    m.add_function(wrap_pyfunction!(design::ctrb, m)?)?;
    m.add_function(wrap_pyfunction!(design::canonical_form, m)?)?;
    m.add_function(wrap_pyfunction!(design::acker, m)?)?;
    m.add_function(wrap_pyfunction!(design::dare, m)?)?;
    m.add_function(wrap_pyfunction!(design::dlqr, m)?)?;
    m.add_function(wrap_pyfunction!(design::place_g, m)?)?;
    m.add_function(wrap_pyfunction!(design::lqsmc, m)?)?;
    m.add_function(wrap_pyfunction!(design::sliding_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(design::equivalent_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_report, m)?)?;
    m.add_function(wrap_pyfunction!(design::observer_gain, m)?)?;
    m.add_function(wrap_pyfunction!(design::kalman_gain, m)?)?;
    m.add_function(wrap_pyfunction!(design::c2d_py, m)?)?;
    m.add_function(wrap_pyfunction!(design::lqsmc_batch, m)?)?;
    m.add_function(wrap_pyfunction!(design::place_g_batch, m)?)?;
    m.add_function(wrap_pyfunction!(design::regular_form, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::trajectory_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(sim::reference_steps, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simd_level, m)?)?;
    // The loop's G B check for m inputs
    m.add_function(wrap_pyfunction!(sim::loop_surface, m)?)?;
    m.add_class::<sweep::SweepPlan>()?;
    export::register(m)?;
    m.add_function(wrap_pyfunction!(analysis::loop_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::loop_stability, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::delay_rhos, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::delay_margin_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::robust_search, m)?)?;
    m.add("MAX_DELAY", crate::validate::MAX_DELAY)?;
    m.add("SURFACE_TOL", crate::validate::SURFACE_TOL)?;
    m.add("STEP_THRESHOLD", crate::STEP_THRESHOLD)?;
    m.add("ACCURACY_LIMIT", crate::design::surface::ACCURACY_LIMIT)?;
    let metrics = crate::Metric::ALL.iter().map(|m| m.name());
    m.add("METRICS", PyTuple::new(m.py(), metrics)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
