//! Chapter 4's loop: one recorded simulation of a [`Scenario`], the metrics of a recorded run, and the vector
//! unit of the sweep kernel.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::Scenario;
use super::errors::run;

/// One closed-loop simulation of `scenario` (`xd` required); releases the GIL while it runs. Returns a dict of
/// arrays `x`, `xh`, `u`, `s`, `y` and `diverged_at`.
#[pyfunction]
pub(super) fn simulate<'py>(py: Python<'py>, scenario: Scenario) -> PyResult<Bound<'py, PyDict>> {
    let sc = &scenario.0;
    let (n, np) = (sc.design.a.nrows(), sc.plant.a.nrows());
    let tr = py.detach(|| run(|| crate::simulate(sc)))?;
    let len = tr.len;
    let rows = |v: Vec<f64>, cols: usize| {
        Array2::from_shape_vec((len, cols), v)
            .map(|arr| arr.into_pyarray(py))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    };
    let d = PyDict::new(py);
    d.set_item("x", rows(tr.x, np)?)?;
    d.set_item("xh", rows(tr.xh, n)?)?;
    d.set_item("u", PyArray1::from_slice(py, &tr.u))?;
    d.set_item("s", PyArray1::from_slice(py, &tr.s))?;
    d.set_item("y", PyArray1::from_slice(py, &tr.y))?;
    d.set_item("diverged_at", tr.diverged_at)?;
    Ok(d)
}

/// The metrics of a recorded run of `scenario` (its `C`, `xd`, `ts` and `phi`), the same bits as a sweep's (see
/// `rust/sim/metrics.rs`).
#[pyfunction]
pub(super) fn trajectory_metrics(
    metrics: Vec<String>,
    scenario: Scenario,
    y: PyReadonlyArray1<'_, f64>,
    u: PyReadonlyArray1<'_, f64>,
    s: PyReadonlyArray1<'_, f64>,
    diverged: bool,
) -> PyResult<Vec<f64>> {
    let c = scenario.design.c.as_slice();
    let (y, u, s) = (y.as_array().to_vec(), u.as_array().to_vec(), s.as_array().to_vec());
    run(|| {
        let (xd, _) = scenario.desired_states()?;
        let list = metrics
            .iter()
            .map(|m| crate::Metric::from_name(m))
            .collect::<crate::Result<Vec<_>>>()?;
        let set = crate::MetricSet::new(&list)?;
        let rf = crate::Reference::new(c, xd, scenario.ts);
        crate::trajectory_metrics(&set, &rf, &y, &u, &s, scenario.design.phi, diverged)
    })
}

/// The vector unit the sweep kernel uses on this CPU, and the lanes per batch.
#[pyfunction]
pub(super) fn simd_level() -> (&'static str, usize) {
    (crate::simd_level(), crate::LANES)
}
