//! The metrics of the reaching phase and of chattering of a recorded run, and the largest disturbance that keeps
//! a run's band within a width (`rust/sim/reaching.rs`).

use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

use super::convert::Scenario;
use super::errors::run;

/// `settled_step`, `tail_band`, `hf_energy` (`m` values each, in that order) of the run's `s` and `u`
/// (`(N,)` for one input or `(N, m)`, row-major), for a run of `steps` samples at `ts`, against `width` (one per
/// input), over the tail `tail` and above `cutoff` (`None`: the defaults of `crate::ReachingOptions`); every
/// value `inf` for a diverged run.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(super) fn reaching_metrics(
    s: PyReadonlyArrayDyn<'_, f64>,
    u: PyReadonlyArrayDyn<'_, f64>,
    width: Vec<f64>,
    tail: Option<f64>,
    cutoff: Option<f64>,
    ts: f64,
    steps: usize,
    diverged: bool,
) -> PyResult<Vec<f64>> {
    let flat = |a: PyReadonlyArrayDyn<'_, f64>| a.as_array().iter().cloned().collect::<Vec<f64>>();
    let (s, u) = (flat(s), flat(u));
    run(|| {
        let options = crate::ReachingOptions {
            width: None,
            tail,
            cutoff,
        };
        // the widths stand where each run's boundary layers would
        let p = options.params(&width, ts, steps)?;
        crate::reaching_metrics(&p, &s, &u, diverged)
    })
}

/// `(amplitude, infeasible, band, runs, search)` of `sim::reaching::largest_disturbance` for the scenario's run
/// and the disturbance shape (`(N,)` or `(N, m)`, row-major); `search` is `"found"`, `"unbounded"` or
/// `"none feasible"`. Releases the GIL, and
/// runs Python's signal handlers before each simulation (Ctrl-C interrupts the search).
#[pyfunction]
pub(super) fn largest_disturbance(
    py: Python<'_>,
    scenario: Scenario,
    shape: PyReadonlyArrayDyn<'_, f64>,
    width: Vec<f64>,
    tail: f64,
    rtol: f64,
    max_amplitude: f64,
) -> PyResult<(f64, f64, Vec<f64>, usize, &'static str)> {
    let shape: Vec<f64> = shape.as_array().iter().cloned().collect();
    // Before each simulation, the GIL taken back for a moment to run Python's signal handlers: Ctrl-C (or any
    // handler that raises) ends the search with the handler's exception.
    let mut raised: Option<PyErr> = None;
    let mut stop = || match Python::attach(|py| py.check_signals()) {
        Ok(()) => false,
        Err(e) => {
            raised = Some(e);
            true
        }
    };
    let found = py.detach(|| {
        run(|| {
            crate::sim::reaching::largest_disturbance_until(
                &scenario,
                &shape,
                &width,
                tail,
                rtol,
                max_amplitude,
                &mut stop,
            )
        })
    })?;
    let Some(r) = found else {
        return Err(raised.expect("the search stops only when a signal handler raised"));
    };
    let search = match r.search {
        crate::Search::Found => "found",
        crate::Search::Unbounded => "unbounded",
        crate::Search::NoneFeasible => "none feasible",
    };
    Ok((r.amplitude, r.infeasible, r.band, r.runs, search))
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(reaching_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(largest_disturbance, m)?)?;
    m.add(
        "REACHING_METRICS",
        pyo3::types::PyTuple::new(m.py(), crate::REACHING_METRICS)?,
    )?;
    Ok(())
}
