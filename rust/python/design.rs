//! Chapter 3's design routines, one binding each, with the signatures of `_core.pyi`, and the batched designs.
//!
//! A single design takes microseconds, less than releasing the GIL costs, so these keep it; the batches release
//! it and run on a pool of their own (see [`super::pool`]).

use nalgebra::DMatrix;
use numpy::{Complex64, IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{cvec, mat, out_cvec, out_mat, out_vec, vec1, C128s1, F64s1, F64s2};
use super::errors::run;
use super::pool::fresh_pool;
use crate::Route;

/// The matrices `X[i]` of an `M x r x c` array.
fn stack3(x: &PyReadonlyArray3<'_, f64>) -> Vec<DMatrix<f64>> {
    let view = x.as_array();
    let (k, r, c) = view.dim();
    (0..k).map(|i| DMatrix::from_fn(r, c, |j, l| view[[i, j, l]])).collect()
}

/// The rows of an `M x k` complex array.
fn rows_c(x: &PyReadonlyArray2<'_, Complex64>) -> Vec<Vec<Complex64>> {
    x.as_array()
        .rows()
        .into_iter()
        .map(|r| r.iter().cloned().collect())
        .collect()
}

/// Runs a batch with the GIL released, on a fresh pool of the default size.
fn pooled<T: Send>(py: Python<'_>, f: impl FnOnce() -> crate::Result<T> + Send) -> PyResult<T> {
    let pool = fresh_pool(None)?;
    py.detach(|| pool.install(|| run(f)))
}

/// The reason of each failed row (empty where it succeeded).
fn reasons<T, E: std::fmt::Display>(rows: &[std::result::Result<T, E>]) -> Vec<String> {
    rows.iter()
        .map(|r| r.as_ref().err().map(|e| e.to_string()).unwrap_or_default())
        .collect()
}

#[pyfunction]
pub(super) fn ctrb<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
) -> PyResult<F64s2<'py>> {
    let m = run(|| crate::ctrb(&mat(&a), &mat(&b)))?;
    Ok(out_mat(py, &m))
}

/// Returns `(T, Aw, coefficients lowest first, cond(T), staircase measure)`.
#[pyfunction]
pub(super) fn canonical_form<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
) -> PyResult<(F64s2<'py>, F64s2<'py>, F64s1<'py>, f64, f64)> {
    let cf = run(|| crate::CanonicalForm::new(&mat(&a), &vec1(&b)))?;
    Ok((
        out_mat(py, &cf.t),
        out_mat(py, &cf.aw),
        PyArray1::from_slice(py, &cf.coeffs),
        cf.cond,
        cf.staircase,
    ))
}

#[pyfunction]
pub(super) fn acker<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<F64s1<'py>> {
    let k = run(|| crate::acker(&mat(&a), &vec1(&b), &cvec(&poles)))?;
    Ok(out_vec(py, &k))
}

#[pyfunction]
pub(super) fn dare<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
) -> PyResult<(F64s2<'py>, f64, usize)> {
    let s = run(|| crate::dare(&mat(&a), &mat(&b), &mat(&q), &mat(&r)))?;
    Ok((out_mat(py, &s.p), s.residual, s.iterations))
}

#[pyfunction]
pub(super) fn dlqr<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
) -> PyResult<(F64s2<'py>, F64s2<'py>, C128s1<'py>)> {
    let l = run(|| crate::dlqr(&mat(&a), &mat(&b), &mat(&q), &mat(&r)))?;
    Ok((out_mat(py, &l.k), out_mat(py, &l.p), out_cvec(py, &l.poles)))
}

/// `(G (m x n), estimated relative error)` of one surface design by `method`.
type Designed<'py> = (F64s2<'py>, f64);

#[pyfunction]
pub(super) fn place_g<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
    method: &str,
) -> PyResult<Designed<'py>> {
    let s = run(|| crate::place_g(&mat(&a), &mat(&b), &cvec(&poles), Route::parse("method", method)?))?;
    Ok((out_mat(py, &s.g), s.error_estimate))
}

#[pyfunction]
pub(super) fn lqsmc<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    method: &str,
) -> PyResult<Designed<'py>> {
    let s = run(|| crate::lqsmc(&mat(&a), &mat(&b), &mat(&q), Route::parse("method", method)?))?;
    Ok((out_mat(py, &s.g), s.error_estimate))
}

#[pyfunction]
pub(super) fn sliding_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
) -> PyResult<F64s2<'py>> {
    let m = run(|| crate::sliding_matrix(&mat(&a), &mat(&b), &mat(&g)))?;
    Ok(out_mat(py, &m))
}

#[pyfunction]
pub(super) fn equivalent_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    gammas: PyReadonlyArray1<'py, f64>,
) -> PyResult<F64s2<'py>> {
    let gam = gammas.as_array().to_vec();
    let m = run(|| crate::equivalent_matrix(&mat(&a), &mat(&b), &mat(&g), &gam))?;
    Ok(out_mat(py, &m))
}

/// The design report as a dict, keys in the order `_core.pyi` documents (`gamma` and `As_zero_eigenvalues` of
/// length `m`).
#[pyfunction]
pub(super) fn design_report<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    g: PyReadonlyArray2<'py, f64>,
    gammas: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let gam = gammas.as_array().to_vec();
    let r = run(|| crate::design_report(&mat(&a), &mat(&b), &mat(&g), &gam))?;
    let d = PyDict::new(py);
    d.set_item("gamma", PyArray1::from_vec(py, r.gammas.clone()))?;
    d.set_item("eig_As", out_cvec(py, &r.eig_as))?;
    d.set_item("eig_Aeq", out_cvec(py, &r.eig_aeq))?;
    d.set_item("predicted_eig_Aeq", out_cvec(py, &r.predicted_eig_aeq))?;
    d.set_item("As_zero_eigenvalues", out_cvec(py, &r.as_zero_eigenvalues))?;
    d.set_item("theorem1_error", r.theorem1_error)?;
    d.set_item("eigenvalue_error", r.eigenvalue_error)?;
    d.set_item("As_det", r.as_det)?;
    d.set_item("theorem1_holds", r.theorem1_holds)?;
    d.set_item("Aeq_nonsingular", r.aeq_nonsingular)?;
    d.set_item("Aeq_distinct", r.aeq_distinct)?;
    d.set_item("condition1_radius", r.condition1_radius)?;
    d.set_item("condition1", r.condition1)?;
    d.set_item("condition2_radius", r.condition2_radius)?;
    d.set_item("condition2", r.condition2)?;
    Ok(d)
}

/// Observer gain for `C` (`p x n`): `(H (n x p), estimated relative error)`.
#[pyfunction]
pub(super) fn observer_gain<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<(F64s2<'py>, f64)> {
    let (h, est) = run(|| crate::observer_gain(&mat(&a), &mat(&c), &cvec(&poles)))?;
    Ok((out_mat(py, &h), est))
}

#[pyfunction]
pub(super) fn kalman_gain<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    qn: PyReadonlyArray2<'py, f64>,
    rn: PyReadonlyArray2<'py, f64>,
) -> PyResult<F64s2<'py>> {
    let h = run(|| crate::kalman_gain(&mat(&a), &mat(&c), &mat(&qn), &mat(&rn)))?;
    Ok(out_mat(py, &h))
}

#[pyfunction]
#[pyo3(name = "c2d")]
pub(super) fn c2d_py<'py>(
    py: Python<'py>,
    ac: PyReadonlyArray2<'py, f64>,
    bc: PyReadonlyArray2<'py, f64>,
    ts: f64,
) -> PyResult<(F64s2<'py>, F64s2<'py>)> {
    let (a, b) = run(|| crate::c2d(&mat(&ac), &mat(&bc), ts))?;
    Ok((out_mat(py, &a), out_mat(py, &b)))
}

type Batch<'py> = (Bound<'py, numpy::PyArray3<f64>>, F64s1<'py>, Vec<String>);

/// `(G (M x m x n), estimates (M,), reasons)`: NaN rows (and estimates) and a reason where a row failed.
fn batch_out<'py>(py: Python<'py>, n: usize, m: usize, rows: crate::design::surface::Rows) -> Batch<'py> {
    let g = numpy::ndarray::Array3::from_shape_fn((rows.len(), m, n), |(i, r, c)| match &rows[i] {
        Ok(s) => s.g[(r, c)],
        Err(_) => f64::NAN,
    });
    let est: Vec<f64> = rows
        .iter()
        .map(|r| r.as_ref().map(|s| s.error_estimate).unwrap_or(f64::NAN))
        .collect();
    (g.into_pyarray(py), PyArray1::from_vec(py, est), reasons(&rows))
}

/// `lqsmc` by `method` for each `Qs[i]` (an `M x n x n` array), each row by the rule of the single call.
/// Releases the GIL.
#[pyfunction]
pub(super) fn lqsmc_batch<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    qs: PyReadonlyArray3<'py, f64>,
    method: &str,
) -> PyResult<Batch<'py>> {
    let (a, b) = (mat(&a), mat(&b));
    let qs = stack3(&qs);
    let (n, m) = (a.nrows(), b.ncols());
    let route = run(|| Route::parse("method", method))?;
    let rows = pooled(py, || crate::lqsmc_batch(&a, &b, &qs, route))?;
    Ok(batch_out(py, n, m, rows))
}

/// `place_g` by `method` for each row of `poles` (`M x (n-m)` complex). Releases the GIL.
#[pyfunction]
pub(super) fn place_g_batch<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    poles: PyReadonlyArray2<'py, Complex64>,
    method: &str,
) -> PyResult<Batch<'py>> {
    let (a, b) = (mat(&a), mat(&b));
    let rows_p = rows_c(&poles);
    let (n, m) = (a.nrows(), b.ncols());
    let route = run(|| Route::parse("method", method))?;
    let rows = pooled(py, || crate::place_g_batch(&a, &b, &rows_p, route))?;
    Ok(batch_out(py, n, m, rows))
}

/// Returns `(T_r, T_r A T_rᵀ, B₂, κ₂(B), PBH measure)` of the regular form.
#[pyfunction]
pub(super) fn regular_form<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
) -> PyResult<(F64s2<'py>, F64s2<'py>, F64s2<'py>, f64, f64)> {
    let f = run(|| crate::design::regular::RegularForm::orthogonal(&mat(&a), &mat(&b)))?;
    Ok((
        out_mat(py, &f.tr),
        out_mat(py, &f.az),
        out_mat(py, &f.b2),
        f.cond_b,
        f.pbh,
    ))
}
