//! Chapter 4's loop: one recorded simulation of a [`Scenario`], the metrics of a recorded run, and the vector
//! unit of the sweep kernel.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArrayDyn};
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
    let (m, p) = (tr.inputs, tr.outputs);
    let len = tr.len;
    let rows = |v: Vec<f64>, cols: usize| {
        Array2::from_shape_vec((len, cols), v)
            .map(|arr| arr.into_pyarray(py))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    };
    let d = PyDict::new(py);
    d.set_item("x", rows(tr.x, np)?)?;
    d.set_item("xh", rows(tr.xh, n)?)?;
    // One input (output): 1-D arrays; several: (N, m) and (N, p).
    let signal = |v: Vec<f64>, cols: usize| -> PyResult<Bound<'py, PyAny>> {
        if cols == 1 {
            Ok(PyArray1::from_vec(py, v).into_any())
        } else {
            Ok(rows(v, cols)?.into_any())
        }
    };
    d.set_item("u", signal(tr.u, m)?)?;
    d.set_item("s", signal(tr.s, m)?)?;
    d.set_item("y", signal(tr.y, p)?)?;
    d.set_item("diverged_at", tr.diverged_at)?;
    Ok(d)
}

/// The metrics of a recorded run of `scenario` (its `C`, `xd`, `ts` and `phi`), the same bits as a sweep's (see
/// `rust/sim/metrics.rs`).
#[pyfunction]
pub(super) fn trajectory_metrics(
    metrics: Vec<String>,
    scenario: Scenario,
    y: PyReadonlyArrayDyn<'_, f64>,
    u: PyReadonlyArrayDyn<'_, f64>,
    s: PyReadonlyArrayDyn<'_, f64>,
    diverged: bool,
) -> PyResult<Vec<f64>> {
    let c = crate::sim::step_row_major(&scenario.design.c);
    let p = scenario.design.c.nrows();
    // Row-major whatever the rank: (N,) for one channel, (N, m) or (N, p) for several.
    let flat = |a: PyReadonlyArrayDyn<'_, f64>| a.as_array().iter().cloned().collect::<Vec<f64>>();
    let (y, u, s) = (flat(y), flat(u), flat(s));
    run(|| {
        let (xd, _) = scenario.desired_states()?;
        let set = crate::MetricSet::from_names(&metrics)?;
        let rf = crate::Reference::new(&c, p, xd, scenario.ts);
        crate::trajectory_metrics(&set, &rf, &y, &u, &s, &scenario.design.phi, diverged)
    })
}

/// Per output of `scenario`'s design model, whether its reference `C x_d` steps (see
/// `rust/sim/metrics.rs`, `Reference::stepping`): the outputs `settling_time` and `overshoot` consider.
#[pyfunction]
pub(super) fn reference_steps(scenario: Scenario) -> PyResult<Vec<bool>> {
    let c = crate::sim::step_row_major(&scenario.design.c);
    let p = scenario.design.c.nrows();
    run(|| {
        let (xd, _) = scenario.desired_states()?;
        Ok(crate::Reference::new(&c, p, xd, scenario.ts).stepping())
    })
}

/// The vector unit the sweep kernel uses on this CPU, and the lanes per batch.
#[pyfunction]
pub(super) fn simd_level() -> (&'static str, usize) {
    (crate::simd_level(), crate::LANES)
}

/// `(G B, (G B)⁻¹)` of a surface `G` (`m x n`) and an input matrix `B` (`n x m`), as the loop checks them:
/// `SurfaceError` for a singular or ill-conditioned `G B` (naming σ_min and cond), `ShapeError` for shapes that
/// do not fit.
#[pyfunction]
pub(super) fn loop_surface<'py>(
    py: Python<'py>,
    b: numpy::PyReadonlyArray2<'_, f64>,
    g: numpy::PyReadonlyArray2<'_, f64>,
) -> PyResult<(super::convert::F64s2<'py>, super::convert::F64s2<'py>)> {
    let (b, g) = (super::convert::mat(&b), super::convert::mat(&g));
    let (gb, inv) = run(|| {
        let (n, m) = b.shape();
        crate::validate::exact("G", &g, m, n, "m x n: the inputs of B by the order of the model")?;
        crate::validate::surface_gb_matrix(&g, &b)
    })?;
    let m = b.ncols();
    let to = |v: &[f64]| super::convert::out_mat(py, &nalgebra::DMatrix::from_row_slice(m, m, v));
    Ok((to(&gb), to(&inv)))
}
