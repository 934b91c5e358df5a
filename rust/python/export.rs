//! The controller for a target: its prepared coefficients for the C generator, and the controller run one
//! sample at a time from live measurements (see `rust/sim/controller.rs`).

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::Scenario;
use super::errors::run;
use crate::sim::controller::{Coefficients, Runtime};

/// A row-major `rows x cols` matrix as a NumPy array.
fn matrix<'py>(py: Python<'py>, v: &[f64], rows: usize, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let arr = Array2::from_shape_vec((rows, cols), v.to_vec())
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py).into_any())
}

/// The prepared coefficients of the controller of `scenario` (its design and the options `observer_delay`,
/// `computation_delay`, `predictor`, `u_max`), exactly as the loop's step uses them: a dict with the sizes `n`,
/// `m`, `p`, `observer_delay`, `computation_delay`, `predict` and the arrays `F` = `A - H C` (n x n), `A`, `B`
/// (n x m), `H` (n x p), `G`, `GM` = `G (I - A)` (m x n), `inv_GB` (m x m), `K`, `inv_phi`, `u_max` (m, or None).
#[pyfunction]
pub(super) fn controller_coefficients<'py>(py: Python<'py>, scenario: Scenario) -> PyResult<Bound<'py, PyDict>> {
    let sc = &scenario.0;
    let c = run(|| Coefficients::new(&sc.design, &sc.options))?;
    let (n, m, p) = (c.n, c.m, c.p);
    let d = PyDict::new(py);
    d.set_item("n", n)?;
    d.set_item("m", m)?;
    d.set_item("p", p)?;
    d.set_item("observer_delay", c.observer_delay)?;
    d.set_item("computation_delay", c.computation_delay)?;
    d.set_item("predict", c.predict)?;
    d.set_item("F", matrix(py, &c.f, n, n)?)?;
    d.set_item("A", matrix(py, &c.a, n, n)?)?;
    d.set_item("B", matrix(py, &c.b, n, m)?)?;
    d.set_item("H", matrix(py, &c.h, n, p)?)?;
    d.set_item("G", matrix(py, &c.g, m, n)?)?;
    d.set_item("GM", matrix(py, &c.gm, m, n)?)?;
    d.set_item("inv_GB", matrix(py, &c.inv_gb, m, m)?)?;
    d.set_item("K", PyArray1::from_slice(py, &c.k))?;
    d.set_item("inv_phi", PyArray1::from_slice(py, &c.inv_phi))?;
    d.set_item("u_max", c.u_max.as_ref().map(|u| PyArray1::from_slice(py, u)))?;
    Ok(d)
}

/// The controller of a scenario (its design, `observer_delay`, `computation_delay`, `predictor`, `u_max` and
/// `xh0`) run one sample at a time: `step(y, xd_k, xd_k1)` returns `(u, s)` as 1-D arrays of `m` values.
#[pyclass(module = "obdsmc._core")]
pub(super) struct ControllerRuntime {
    rt: Runtime,
}

#[pymethods]
impl ControllerRuntime {
    #[new]
    fn new(scenario: Scenario) -> PyResult<Self> {
        let sc = &scenario.0;
        let n = sc.design.a.nrows();
        let xh0 = sc.xh0.clone().unwrap_or_else(|| vec![0.0; n]);
        Ok(ControllerRuntime {
            rt: run(|| Runtime::new(&sc.design, &sc.options, &xh0))?,
        })
    }

    /// One sample: `(u(k), s(k))` from `y(k)` (p), `x_d(k)` and `x_d(k+1)` (n).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        y: PyReadonlyArray1<'_, f64>,
        xd_k: PyReadonlyArray1<'_, f64>,
        xd_k1: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let m = self.rt.dims().1;
        let (mut u, mut s) = (vec![0.0; m], vec![0.0; m]);
        let (y, xd_k, xd_k1) = (y.as_array(), xd_k.as_array(), xd_k1.as_array());
        let flat = |a: numpy::ndarray::ArrayView1<'_, f64>| a.iter().cloned().collect::<Vec<f64>>();
        let (y, xd_k, xd_k1) = (flat(y), flat(xd_k), flat(xd_k1));
        run(|| self.rt.step(&y, &xd_k, &xd_k1, &mut u, &mut s))?;
        Ok((u.into_pyarray(py), s.into_pyarray(py)))
    }

    /// Back to `k = 0` with the initial estimate.
    fn reset(&mut self) {
        self.rt.reset();
    }

    /// The index of the next sample.
    #[getter]
    fn k(&self) -> usize {
        self.rt.k()
    }

    /// The observer's state `x̂(k)` after sample `k` (the initial estimate before the first).
    #[getter]
    fn xh<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.rt.estimate())
    }
}

/// Registers the function and the class.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(controller_coefficients, m)?)?;
    m.add_class::<ControllerRuntime>()
}
