//! Chapter 5's research directions, one binding each: the LQR surface that penalises the equivalent control,
//! the LTR observer and the loop transfers at the plant input, and the frequency-shaped surface. Every matrix
//! crosses as a 2-D array (`B`: `n x m`, `C`: `p x n`, `G`: `m x n`, `H`: `n x p`); the Python wrappers give one
//! channel its 1-D arrays. Each design takes milliseconds at most, so they keep the GIL.

use numpy::{Complex64, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::{mat, out_cvec, out_mat, vec1, C128s1, F64s1, F64s2};
use super::errors::run;

/// `(G, cost, gradient, stationarity, lqsmc G, lqsmc cost, start costs, iterations)`.
type LqrSurfaceOut<'py> = (F64s2<'py>, f64, F64s2<'py>, f64, F64s2<'py>, f64, F64s1<'py>, usize);

#[pyfunction]
#[pyo3(signature = (a, b, q, r, x0 = None, starts = 6, seed = 0))]
#[allow(clippy::too_many_arguments)]
pub(super) fn lqr_surface<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
    starts: usize,
    seed: u64,
) -> PyResult<LqrSurfaceOut<'py>> {
    let x0 = x0.map(|x| mat(&x));
    let s = run(|| crate::lqr_surface(&mat(&a), &mat(&b), &mat(&q), &mat(&r), x0.as_ref(), starts, seed))?;
    Ok((
        out_mat(py, &s.g),
        s.cost,
        out_mat(py, &s.gradient),
        s.stationarity,
        out_mat(py, &s.lqsmc_g),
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
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(f64, F64s2<'py>, F64s2<'py>, f64)> {
    let x0 = x0.map(|x| mat(&x));
    let c = run(|| crate::sliding_cost(&mat(&a), &mat(&b), &mat(&q), &mat(&r), &mat(&g), x0.as_ref()))?;
    Ok((c.cost, out_mat(py, &c.gradient), out_mat(py, &c.g), c.radius))
}

/// `H` (`n x p`).
#[pyfunction]
#[pyo3(signature = (a, b, c, q, q0, rn))]
pub(super) fn ltr_observer<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    q: f64,
    q0: Option<PyReadonlyArray2<'py, f64>>,
    rn: PyReadonlyArray2<'py, f64>,
) -> PyResult<F64s2<'py>> {
    let q0 = q0.map(|x| mat(&x));
    let h = run(|| crate::ltr_observer(&mat(&a), &mat(&b), &mat(&c), q, q0.as_ref(), &mat(&rn)))?;
    Ok(out_mat(py, &h))
}

/// The `m x m` transfers of every frequency, row by row, one frequency after the other.
fn flat(ms: &[nalgebra::DMatrix<Complex64>]) -> Vec<Complex64> {
    ms.iter()
        .flat_map(|m| (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)])))
        .collect()
}

/// `(L_obs, L_sf, gaps, gap, frequency of the gap)`; `L_obs` and `L_sf` flattened (`N m²`, see [`flat`]).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(super) fn loop_transfer<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    h: PyReadonlyArray2<'py, f64>,
    gammas: PyReadonlyArray1<'py, f64>,
    omega: PyReadonlyArray1<'py, f64>,
) -> PyResult<(C128s1<'py>, C128s1<'py>, F64s1<'py>, f64, f64)> {
    let w: Vec<f64> = omega.as_array().iter().cloned().collect();
    let gm: Vec<f64> = gammas.as_array().iter().cloned().collect();
    let lt = run(|| crate::loop_transfer(&mat(&a), &mat(&b), &mat(&c), &mat(&g), &mat(&h), &gm, &w))?;
    Ok((
        out_cvec(py, &flat(&lt.observer)),
        out_cvec(py, &flat(&lt.state_feedback)),
        PyArray1::from_slice(py, &lt.gaps),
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
    Ok((
        out_mat(py, &f.a),
        PyArray1::from_slice(py, f.b.as_slice()),
        PyArray1::from_slice(py, f.c.as_slice()),
        f.d,
    ))
}

/// One weighting filter `(A_f, B_f, C_f, D_f)` as it crosses.
type FilterIn<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    f64,
);

/// `(G_a, A_a, B_a, Q_a)`; `filters` one per row of `Cz` or a single one, `weights` likewise.
#[pyfunction]
pub(super) fn frequency_shaped_lqsmc<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    cz: PyReadonlyArray2<'py, f64>,
    filters: Vec<FilterIn<'py>>,
    q: PyReadonlyArray2<'py, f64>,
    weights: PyReadonlyArray1<'py, f64>,
) -> PyResult<(F64s2<'py>, F64s2<'py>, F64s2<'py>, F64s2<'py>)> {
    let filters: Vec<crate::WeightingFilter> = filters
        .iter()
        .map(|(fa, fb, fc, fd)| crate::WeightingFilter {
            a: mat(fa),
            b: vec1(fb),
            c: vec1(fc),
            d: *fd,
        })
        .collect();
    let ws: Vec<f64> = weights.as_array().iter().cloned().collect();
    let fs = run(|| crate::frequency_shaped_lqsmc(&mat(&a), &mat(&b), &mat(&cz), &filters, &mat(&q), &ws))?;
    Ok((
        out_mat(py, &fs.g),
        out_mat(py, &fs.a),
        out_mat(py, &fs.b),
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
