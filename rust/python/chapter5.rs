//! Chapter 5's research directions (issue 12), one binding each: the LQR surface that penalises the equivalent
//! control, the LTR observer and the loop transfers at the plant input, and the frequency-shaped surface. Each
//! design takes milliseconds at most, so they keep the GIL.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::{mat, out_cvec, out_mat, out_vec, vec1, C128s1, F64s1, F64s2};
use super::errors::run;

/// `(G, cost, gradient, stationarity, lqsmc G, lqsmc cost, start costs, iterations)`.
type LqrSurfaceOut<'py> = (F64s1<'py>, f64, F64s1<'py>, f64, F64s1<'py>, f64, F64s1<'py>, usize);

#[pyfunction]
#[pyo3(signature = (a, b, q, r, x0 = None, starts = 6, seed = 0))]
#[allow(clippy::too_many_arguments)]
pub(super) fn lqr_surface<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: f64,
    x0: Option<PyReadonlyArray2<'py, f64>>,
    starts: usize,
    seed: u64,
) -> PyResult<LqrSurfaceOut<'py>> {
    let x0 = x0.map(|x| mat(&x));
    let s = run(|| crate::lqr_surface(&mat(&a), &vec1(&b), &mat(&q), r, x0.as_ref(), starts, seed))?;
    Ok((
        out_vec(py, &s.g),
        s.cost,
        out_vec(py, &s.gradient),
        s.stationarity,
        out_vec(py, &s.lqsmc_g),
        s.lqsmc_cost,
        PyArray1::from_slice(py, &s.start_costs),
        s.iterations,
    ))
}

/// `(cost, gradient, normalised G, spectral radius of the sliding motion)`.
#[pyfunction]
#[pyo3(signature = (a, b, q, r, g, x0 = None))]
pub(super) fn sliding_cost<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: f64,
    g: PyReadonlyArray1<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(f64, F64s1<'py>, F64s1<'py>, f64)> {
    let x0 = x0.map(|x| mat(&x));
    let c = run(|| crate::sliding_cost(&mat(&a), &vec1(&b), &mat(&q), r, &vec1(&g), x0.as_ref()))?;
    Ok((c.cost, out_vec(py, &c.gradient), out_vec(py, &c.g), c.radius))
}

#[pyfunction]
#[pyo3(signature = (a, b, c, q, q0 = None, rn = 1.0))]
pub(super) fn ltr_observer<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    q: f64,
    q0: Option<PyReadonlyArray2<'py, f64>>,
    rn: f64,
) -> PyResult<F64s1<'py>> {
    let q0 = q0.map(|x| mat(&x));
    let h = run(|| crate::ltr_observer(&mat(&a), &vec1(&b), &vec1(&c), q, q0.as_ref(), rn))?;
    Ok(out_vec(py, &h))
}

/// `(L_obs, L_sf, gap, frequency of the gap)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(super) fn loop_transfer<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    h: PyReadonlyArray1<'py, f64>,
    gamma: f64,
    omega: PyReadonlyArray1<'py, f64>,
) -> PyResult<(C128s1<'py>, C128s1<'py>, f64, f64)> {
    let w: Vec<f64> = omega.as_array().iter().cloned().collect();
    let lt = run(|| crate::loop_transfer(&mat(&a), &vec1(&b), &vec1(&c), &vec1(&g), &vec1(&h), gamma, &w))?;
    Ok((
        out_cvec(py, &lt.observer),
        out_cvec(py, &lt.state_feedback),
        lt.gap,
        lt.gap_omega,
    ))
}

/// `(A_f, B_f, C_f, D_f)`.
#[pyfunction]
pub(super) fn resonant_filter<'py>(
    py: Python<'py>,
    f_hz: f64,
    zeta: f64,
    ts: f64,
) -> PyResult<(F64s2<'py>, F64s1<'py>, F64s1<'py>, f64)> {
    let f = run(|| crate::resonant_filter(f_hz, zeta, ts))?;
    Ok((out_mat(py, &f.a), out_vec(py, &f.b), out_vec(py, &f.c), f.d))
}

/// `(G_a, A_a, B_a, Q_a)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(super) fn frequency_shaped_lqsmc<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    cz: PyReadonlyArray1<'py, f64>,
    fa: PyReadonlyArray2<'py, f64>,
    fb: PyReadonlyArray1<'py, f64>,
    fc: PyReadonlyArray1<'py, f64>,
    fd: f64,
    q: PyReadonlyArray2<'py, f64>,
    weight: f64,
) -> PyResult<(F64s1<'py>, F64s2<'py>, F64s1<'py>, F64s2<'py>)> {
    let filter = crate::WeightingFilter {
        a: mat(&fa),
        b: vec1(&fb),
        c: vec1(&fc),
        d: fd,
    };
    let fs = run(|| crate::frequency_shaped_lqsmc(&mat(&a), &vec1(&b), &vec1(&cz), &filter, &mat(&q), weight))?;
    Ok((
        out_vec(py, &fs.g),
        out_mat(py, &fs.a),
        out_vec(py, &fs.b),
        out_mat(py, &fs.q),
    ))
}

/// Registers this module's functions.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(lqr_surface, m)?)?;
    m.add_function(wrap_pyfunction!(sliding_cost, m)?)?;
    m.add_function(wrap_pyfunction!(ltr_observer, m)?)?;
    m.add_function(wrap_pyfunction!(loop_transfer, m)?)?;
    m.add_function(wrap_pyfunction!(resonant_filter, m)?)?;
    m.add_function(wrap_pyfunction!(frequency_shaped_lqsmc, m)?)?;
    Ok(())
}
