//! The metrics of the reaching phase and of chattering of a recorded run (`rust/sim/reaching.rs`).

use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

use super::errors::run;

/// `settled_step`, `tail_band`, `hf_energy` (`m` values each, in that order) of the run's `s` and `u`
/// (`(N,)` for one input or `(N, m)`, row-major), for a run of `steps` samples at `ts`; every value `inf` for a
/// diverged run.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(super) fn reaching_metrics(
    s: PyReadonlyArrayDyn<'_, f64>,
    u: PyReadonlyArrayDyn<'_, f64>,
    width: Vec<f64>,
    tail: f64,
    cutoff: f64,
    ts: f64,
    steps: usize,
    diverged: bool,
) -> PyResult<Vec<f64>> {
    let flat = |a: PyReadonlyArrayDyn<'_, f64>| a.as_array().iter().cloned().collect::<Vec<f64>>();
    let (s, u) = (flat(s), flat(u));
    run(|| {
        let p = crate::ReachingParams::new(&width, tail, cutoff, ts, steps)?;
        crate::reaching_metrics(&p, &s, &u, diverged)
    })
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(reaching_metrics, m)?)?;
    m.add(
        "REACHING_METRICS",
        pyo3::types::PyTuple::new(m.py(), crate::REACHING_METRICS)?,
    )?;
    Ok(())
}
