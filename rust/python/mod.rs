//! The Python bindings: the only PyO3 code in the crate (feature `python`).
//!
//! Each function converts NumPy arrays to nalgebra matrices, calls the core, converts the result back, and maps
//! [`Error`] variants to the exception classes of [`errors`] (one table). The Python package (`python/obdsmc`)
//! coerces user input (1-D or 2-D vectors, scalar weights, complex poles) before calling in, so these functions
//! take float64 arrays of fixed rank. A panic inside the core (a bug) is caught and raised as `RuntimeError`, never as a
//! crash. The design routines take microseconds, less than releasing the GIL costs, so they keep it.

mod errors;

use nalgebra::{DMatrix, DVector};
use numpy::ndarray::Array2;
use numpy::{Complex64, IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error::Error;
use errors::{run, ParameterError, ShapeError};

fn mat(a: &PyReadonlyArray2<'_, f64>) -> DMatrix<f64> {
    let v = a.as_array();
    DMatrix::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

fn vec1(a: &PyReadonlyArray1<'_, f64>) -> DVector<f64> {
    let v = a.as_array();
    DVector::from_iterator(v.len(), v.iter().cloned())
}

fn cvec(a: &PyReadonlyArray1<'_, Complex64>) -> Vec<Complex64> {
    a.as_array().iter().cloned().collect()
}

fn out_mat<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn out_vec<'py>(py: Python<'py>, v: &DVector<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

fn out_cvec<'py>(py: Python<'py>, v: &[Complex64]) -> Bound<'py, PyArray1<Complex64>> {
    PyArray1::from_slice(py, v)
}

#[pyfunction]
fn ctrb<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = run(|| crate::ctrb(&mat(&a), &mat(&b)))?;
    Ok(out_mat(py, &m))
}

#[pyfunction]
fn charpoly<'py>(py: Python<'py>, a: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let a = mat(&a);
    run(|| crate::validate::square("A", &a))?;
    let c = crate::poly::charpoly(&a);
    Ok(PyArray1::from_vec(py, c))
}

/// Returns `(T, Aw, coefficients lowest first, cond(T), staircase measure)`.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn canonical_form<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    f64,
)> {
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
fn acker<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let k = run(|| crate::acker(&mat(&a), &vec1(&b), &cvec(&poles)))?;
    Ok(out_vec(py, &k))
}

#[pyfunction]
fn dare<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, f64, usize)> {
    let s = run(|| crate::dare(&mat(&a), &mat(&b), &mat(&q), &mat(&r)))?;
    Ok((out_mat(py, &s.p), s.residual, s.iterations))
}

#[pyfunction]
#[allow(clippy::type_complexity)]
fn dlqr<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray2<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    r: PyReadonlyArray2<'py, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<Complex64>>,
)> {
    let l = run(|| crate::dlqr(&mat(&a), &mat(&b), &mat(&q), &mat(&r)))?;
    Ok((out_mat(py, &l.k), out_mat(py, &l.p), out_cvec(py, &l.poles)))
}

#[pyfunction]
fn place_g<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = run(|| crate::place_g(&mat(&a), &vec1(&b), &cvec(&poles)))?;
    Ok(out_vec(py, &g))
}

#[pyfunction]
fn lqsmc<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = run(|| crate::lqsmc(&mat(&a), &vec1(&b), &mat(&q)))?;
    Ok(out_vec(py, &g))
}

#[pyfunction]
fn sliding_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = run(|| crate::sliding_matrix(&mat(&a), &vec1(&b), &vec1(&g)))?;
    Ok(out_mat(py, &m))
}

#[pyfunction]
fn equivalent_matrix<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    gamma: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = run(|| crate::equivalent_matrix(&mat(&a), &vec1(&b), &vec1(&g), gamma))?;
    Ok(out_mat(py, &m))
}

#[pyfunction]
fn design_report<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    gamma: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let r = run(|| crate::design_report(&mat(&a), &vec1(&b), &vec1(&g), gamma))?;
    let d = PyDict::new(py);
    d.set_item("gamma", r.gamma)?;
    d.set_item("eig_As", out_cvec(py, &r.eig_as))?;
    d.set_item("eig_Aeq", out_cvec(py, &r.eig_aeq))?;
    d.set_item("predicted_eig_Aeq", out_cvec(py, &r.predicted_eig_aeq))?;
    d.set_item("As_zero_eigenvalue", (r.as_zero_eigenvalue.re, r.as_zero_eigenvalue.im))?;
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

#[pyfunction]
fn observer_gain<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    poles: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let h = run(|| crate::observer_gain(&mat(&a), &vec1(&c), &cvec(&poles)))?;
    Ok(out_vec(py, &h))
}

#[pyfunction]
fn kalman_gain<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    c: PyReadonlyArray2<'py, f64>,
    qn: PyReadonlyArray2<'py, f64>,
    rn: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let h = run(|| crate::kalman_gain(&mat(&a), &mat(&c), &mat(&qn), &mat(&rn)))?;
    Ok(out_mat(py, &h))
}

#[pyfunction]
#[pyo3(name = "c2d")]
#[allow(clippy::type_complexity)]
fn c2d_py<'py>(
    py: Python<'py>,
    ac: PyReadonlyArray2<'py, f64>,
    bc: PyReadonlyArray2<'py, f64>,
    ts: f64,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    let (a, b) = run(|| crate::c2d(&mat(&ac), &mat(&bc), ts))?;
    Ok((out_mat(py, &a), out_mat(py, &b)))
}

fn signal(arr: &Option<Vec<f64>>, std: Option<f64>, seed: u64) -> crate::Signal<'_> {
    match (arr, std) {
        (Some(a), _) => crate::Signal::Array(a),
        (None, Some(s)) => crate::Signal::White { std: s, seed },
        (None, None) => crate::Signal::Zero,
    }
}

/// One closed-loop simulation; releases the GIL while it runs. Returns a dict of arrays and `diverged_at`.
#[pyfunction]
#[pyo3(signature = (design, plant, xd, x0, xh0, observer_delay, input_delay, u_max, divergence_bound, disturbance,
                    disturbance_std, noise, noise_std, seed))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    design: DesignArg<'py>,
    plant: PlantArg<'py>,
    xd: PyReadonlyArray2<'py, f64>,
    x0: PyReadonlyArray1<'py, f64>,
    xh0: PyReadonlyArray1<'py, f64>,
    observer_delay: usize,
    input_delay: usize,
    u_max: Option<f64>,
    divergence_bound: f64,
    disturbance: Option<PyReadonlyArray1<'py, f64>>,
    disturbance_std: Option<f64>,
    noise: Option<PyReadonlyArray1<'py, f64>>,
    noise_std: Option<f64>,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let (design, plant) = (design.core(), plant.core());
    let opts = crate::Options {
        observer_delay,
        input_delay,
        u_max,
        divergence_bound,
    };
    let xd_view = xd.as_array();
    let n_cols = xd_view.ncols();
    if n_cols != design.a.nrows() {
        return Err(ShapeError::new_err(format!(
            "xd: must have one column per state of the design model ({}), got {}",
            design.a.nrows(),
            n_cols
        )));
    }
    let xd_rows: Vec<f64> = xd_view.iter().cloned().collect(); // row-major (C order iteration)
    let (x0, xh0) = (vec1(&x0), vec1(&xh0));
    let w: Option<Vec<f64>> = disturbance.map(|d| d.as_array().iter().cloned().collect());
    let v: Option<Vec<f64>> = noise.map(|d| d.as_array().iter().cloned().collect());
    let tr = py.detach(|| {
        run(|| {
            let lp = crate::Loop::new(&design, &plant, opts)?;
            crate::simulate(
                &lp,
                &xd_rows,
                &x0,
                &xh0,
                signal(&w, disturbance_std, seed),
                signal(&v, noise_std, seed),
            )
        })
    })?;
    let (n, np) = (design.a.nrows(), plant.a.nrows());
    let d = PyDict::new(py);
    let rows = |v: Vec<f64>, cols: usize| Array2::from_shape_vec((tr.len, cols), v).map(|arr| arr.into_pyarray(py));
    d.set_item(
        "x",
        rows(tr.x.clone(), np).map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
    )?;
    d.set_item(
        "xh",
        rows(tr.xh.clone(), n).map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
    )?;
    d.set_item("u", PyArray1::from_slice(py, &tr.u))?;
    d.set_item("s", PyArray1::from_slice(py, &tr.s))?;
    d.set_item("y", PyArray1::from_slice(py, &tr.y))?;
    d.set_item("diverged_at", tr.diverged_at)?;
    Ok(d)
}

/// A design from Python: the tuple `(A, B, C, H, G, K, phi)`.
#[derive(FromPyObject)]
struct DesignArg<'py>(
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    f64,
    f64,
);

impl DesignArg<'_> {
    fn core(&self) -> crate::Design {
        crate::Design {
            a: mat(&self.0),
            b: vec1(&self.1),
            c: vec1(&self.2),
            h: vec1(&self.3),
            g: vec1(&self.4),
            k: self.5,
            phi: self.6,
        }
    }
}

/// A plant from Python: the tuple `(A, B, C)`.
#[derive(FromPyObject)]
struct PlantArg<'py>(
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
);

impl PlantArg<'_> {
    fn core(&self) -> crate::Plant {
        crate::Plant {
            a: mat(&self.0),
            b: vec1(&self.1),
            c: vec1(&self.2),
        }
    }
}

/// The boundary-layer loop matrix and its layout `(plant, estimate, u_line, y_line)` as `(start, stop)` pairs.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn loop_matrix<'py>(
    py: Python<'py>,
    design: DesignArg<'py>,
    plant: PlantArg<'py>,
    observer_delay: usize,
    input_delay: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<(usize, usize)>)> {
    let (d, p) = (design.core(), plant.core());
    let lm = run(|| crate::loop_matrix(&d, &p, observer_delay, input_delay))?;
    let l = &lm.layout;
    let layout = vec![
        (l.plant.start, l.plant.end),
        (l.estimate.start, l.estimate.end),
        (l.u_line.start, l.u_line.end),
        (l.y_line.start, l.y_line.end),
    ];
    Ok((out_mat(py, &lm.m), layout))
}

/// Eigenvalues (by decreasing modulus), ρ, the dominant eigenvalue, its part's name and nominal distance.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn loop_stability<'py>(
    py: Python<'py>,
    design: DesignArg<'py>,
    plant: PlantArg<'py>,
    observer_delay: usize,
    input_delay: usize,
) -> PyResult<(Bound<'py, PyArray1<Complex64>>, f64, (f64, f64), &'static str, f64)> {
    let (d, p) = (design.core(), plant.core());
    let s = run(|| crate::stability(&d, &p, observer_delay, input_delay))?;
    Ok((
        out_cvec(py, &s.eigenvalues),
        s.rho,
        (s.dominant.re, s.dominant.im),
        s.dominant_part.name(),
        s.nominal_distance,
    ))
}

/// ρ of the loop for the varied delay 0..=max_delay ("observer" or "input"), the other delay held at `other`.
#[pyfunction]
fn delay_rhos<'py>(
    py: Python<'py>,
    design: DesignArg<'py>,
    plant: PlantArg<'py>,
    kind: &str,
    max_delay: usize,
    other: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let kind = match kind {
        "observer" => crate::DelayKind::Observer,
        "input" => crate::DelayKind::Input,
        other => {
            return Err(ParameterError::new_err(format!(
                "kind: must be 'observer' or 'input', got {other:?}"
            )))
        }
    };
    let (d, p) = (design.core(), plant.core());
    let r = py.detach(|| run(|| crate::delay_rhos(&d, &p, kind, max_delay, other)))?;
    Ok(PyArray1::from_vec(py, r))
}

/// The robust search of `analysis::robust`: returns `(params (M x p), rho (M), cost (M), best index, G of best)`.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn robust_search<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    c: PyReadonlyArray1<'py, f64>,
    h: PyReadonlyArray1<'py, f64>,
    phi: f64,
    ap: PyReadonlyArray2<'py, f64>,
    bp: PyReadonlyArray1<'py, f64>,
    cp: PyReadonlyArray1<'py, f64>,
    observer_delay: usize,
    input_delay: usize,
    xd: Option<PyReadonlyArray2<'py, f64>>,
    family: &str,
    bounds: Vec<(f64, f64)>,
    samples: usize,
    rounds: usize,
    seed: u64,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    usize,
    Bound<'py, PyArray1<f64>>,
)> {
    use crate::analysis::robust::{search, Family, Problem};
    let family = match family {
        "lqsmc" => Family::Lqsmc,
        "place_g" => Family::PlaceG,
        other => {
            return Err(ParameterError::new_err(format!(
                "family: must be 'lqsmc' or 'place_g', got {other:?}"
            )))
        }
    };
    let n = a.as_array().nrows();
    // A placeholder surface: the search replaces G (and K = φ(1 - γ)) for every candidate.
    let g0 = DVector::from_element(n, 1.0);
    let design = crate::Design {
        a: mat(&a),
        b: vec1(&b),
        c: vec1(&c),
        h: vec1(&h),
        g: g0,
        k: 0.0,
        phi,
    };
    let plant = crate::Plant {
        a: mat(&ap),
        b: vec1(&bp),
        c: vec1(&cp),
    };
    let xd_rows: Option<Vec<f64>> = xd.map(|x| x.as_array().iter().cloned().collect());
    let (all, best) = py.detach(|| {
        run(|| {
            if !(phi.is_finite() && phi > 0.0) {
                return Err(Error::parameter(
                    "phi",
                    format!("the boundary-layer thickness must be positive, got {phi}"),
                ));
            }
            let prob = Problem {
                design,
                plant,
                observer_delay,
                input_delay,
                xd: xd_rows.as_deref(),
                bounds,
                family,
            };
            search(&prob, samples, rounds, seed)
        })
    })?;
    let dim = all.first().map(|c| c.params.len()).unwrap_or(0);
    let params = Array2::from_shape_fn((all.len(), dim), |(i, j)| all[i].params[j]).into_pyarray(py);
    let rho = PyArray1::from_vec(py, all.iter().map(|c| c.rho).collect());
    let cost = PyArray1::from_vec(py, all.iter().map(|c| c.cost).collect());
    let g = PyArray1::from_slice(py, &all[best].g);
    Ok((params, rho, cost, best, g))
}

/// A thread pool for one call, never rayon's global one: a process forked after the global pool started (a
/// `ProcessPoolExecutor` worker on Linux) inherits it without its threads, and parallel work there would wait
/// forever. Starting the threads costs some tens of microseconds, against milliseconds of work.
fn fresh_pool() -> PyResult<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the thread pool: {e}")))
}

fn batch_out<'py>(
    py: Python<'py>,
    n: usize,
    rows: crate::design::batch::Rows,
) -> (Bound<'py, PyArray2<f64>>, Vec<String>) {
    let g = Array2::from_shape_fn((rows.len(), n), |(i, j)| match &rows[i] {
        Ok(v) => v[j],
        Err(_) => f64::NAN,
    });
    let reasons = rows
        .iter()
        .map(|r| r.as_ref().err().map(|e| e.to_string()).unwrap_or_default())
        .collect();
    (g.into_pyarray(py), reasons)
}

/// `lqsmc` for each `Qs[i]` (an `M x n x n` array): `(G (M x n), reasons)` with NaN rows and a reason where a
/// row failed. Releases the GIL.
#[pyfunction]
fn lqsmc_batch<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    qs: numpy::PyReadonlyArray3<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<String>)> {
    let (a, b) = (mat(&a), vec1(&b));
    let view = qs.as_array();
    let (m, r, c) = view.dim();
    let qs: Vec<DMatrix<f64>> = (0..m).map(|i| DMatrix::from_fn(r, c, |j, k| view[[i, j, k]])).collect();
    let n = a.nrows();
    let pool = fresh_pool()?;
    let rows = py.detach(|| pool.install(|| run(|| crate::lqsmc_batch(&a, &b, &qs))))?;
    Ok(batch_out(py, n, rows))
}

/// `place_g` for each row of `poles` (`M x (n-1)` complex): `(G (M x n), reasons)`. Releases the GIL.
#[pyfunction]
fn place_g_batch<'py>(
    py: Python<'py>,
    a: PyReadonlyArray2<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    poles: PyReadonlyArray2<'py, Complex64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<String>)> {
    let (a, b) = (mat(&a), vec1(&b));
    let view = poles.as_array();
    let rows_p: Vec<Vec<Complex64>> = view.rows().into_iter().map(|r| r.iter().cloned().collect()).collect();
    let n = a.nrows();
    let pool = fresh_pool()?;
    let rows = py.detach(|| pool.install(|| run(|| crate::place_g_batch(&a, &b, &rows_p))))?;
    Ok(batch_out(py, n, rows))
}

fn base_signal(arr: Option<PyReadonlyArray1<'_, f64>>, std: Option<f64>) -> crate::BaseSignal {
    match (arr, std) {
        (Some(a), _) => crate::BaseSignal::Array(a.as_array().iter().cloned().collect()),
        (None, Some(s)) => crate::BaseSignal::White(s),
        (None, None) => crate::BaseSignal::None,
    }
}

/// One grid axis from Python: `(key, values)`.
fn axis_values(key: &str, v: &Bound<'_, PyAny>) -> PyResult<crate::Values> {
    let f1 = |v: &Bound<'_, PyAny>| -> PyResult<Vec<f64>> {
        Ok(v.extract::<PyReadonlyArray1<'_, f64>>()?
            .as_array()
            .iter()
            .cloned()
            .collect())
    };
    let u1 = |v: &Bound<'_, PyAny>| -> PyResult<Vec<usize>> {
        Ok(v.extract::<PyReadonlyArray1<'_, u64>>()?
            .as_array()
            .iter()
            .map(|&d| d as usize)
            .collect())
    };
    Ok(match key {
        "G" => {
            let g = v.extract::<PyReadonlyArray2<'_, f64>>()?;
            let view = g.as_array();
            crate::Values::G {
                n: view.ncols(),
                rows: view.iter().cloned().collect(),
            }
        }
        "K" => crate::Values::K(f1(v)?),
        "phi" => crate::Values::Phi(f1(v)?),
        "observer_delay" => crate::Values::ObserverDelay(u1(v)?),
        "input_delay" => crate::Values::InputDelay(u1(v)?),
        "input_gain" => crate::Values::InputGain(f1(v)?),
        "disturbance" => crate::Values::Disturbance(f1(v)?),
        "noise" => crate::Values::Noise(f1(v)?),
        "seed" => crate::Values::Seed(v.extract::<PyReadonlyArray1<'_, u64>>()?.as_array().to_vec()),
        "plant" => {
            let (a, b, c) = v.extract::<(
                numpy::PyReadonlyArray3<'_, f64>,
                PyReadonlyArray2<'_, f64>,
                PyReadonlyArray2<'_, f64>,
            )>()?;
            let (a, b, c) = (a.as_array(), b.as_array(), c.as_array());
            let (m, np, _) = a.dim();
            crate::Values::Plant(
                (0..m)
                    .map(|i| crate::Plant {
                        a: DMatrix::from_fn(np, np, |j, k| a[[i, j, k]]),
                        b: DVector::from_iterator(b.ncols(), b.row(i).iter().cloned()),
                        c: DVector::from_iterator(c.ncols(), c.row(i).iter().cloned()),
                    })
                    .collect(),
            )
        }
        other => return Err(ParameterError::new_err(format!("grid: unknown key {other:?}"))),
    })
}

/// A validated sweep (see `rust/sim/sweep.rs`); `run` simulates a range of its points with the GIL released.
#[pyclass(module = "obdsmc._core", frozen)]
struct SweepPlan {
    plan: crate::Plan,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl SweepPlan {
    #[new]
    #[pyo3(signature = (design, plant, xd, ts, x0, xh0, observer_delay, input_delay, u_max, divergence_bound,
                        disturbance, disturbance_std, noise, noise_std, seed, metrics, groups, threads))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        design: DesignArg<'py>,
        plant: PlantArg<'py>,
        xd: PyReadonlyArray2<'py, f64>,
        ts: f64,
        x0: PyReadonlyArray1<'py, f64>,
        xh0: PyReadonlyArray1<'py, f64>,
        observer_delay: usize,
        input_delay: usize,
        u_max: Option<f64>,
        divergence_bound: f64,
        disturbance: Option<PyReadonlyArray1<'py, f64>>,
        disturbance_std: Option<f64>,
        noise: Option<PyReadonlyArray1<'py, f64>>,
        noise_std: Option<f64>,
        seed: u64,
        metrics: Vec<String>,
        groups: Vec<Vec<(String, Bound<'py, PyAny>)>>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let design = design.core();
        let xd_view = xd.as_array();
        if xd_view.ncols() != design.a.nrows() {
            return Err(ShapeError::new_err(format!(
                "xd: must have one column per state of the design model ({}), got {}",
                design.a.nrows(),
                xd_view.ncols()
            )));
        }
        let base = crate::Base {
            design,
            plant: plant.core(),
            ts,
            xd: xd_view.iter().cloned().collect(),
            x0: x0.as_array().to_vec(),
            xh0: xh0.as_array().to_vec(),
            observer_delay,
            input_delay,
            u_max,
            divergence_bound,
            disturbance: base_signal(disturbance, disturbance_std),
            noise: base_signal(noise, noise_std),
            seed,
        };
        let groups = groups
            .iter()
            .map(|g| g.iter().map(|(k, v)| axis_values(k, v)).collect::<PyResult<Vec<_>>>())
            .collect::<PyResult<Vec<_>>>()?;
        let list = run(|| {
            metrics
                .iter()
                .map(|m| crate::Metric::from_name(m))
                .collect::<crate::Result<Vec<_>>>()
        })?;
        let set = run(|| crate::MetricSet::new(&list))?;
        // A pool of its own, never rayon's global one: a process forked after the global pool started (a
        // ProcessPoolExecutor worker on Linux) inherits it without its threads, and any parallel work there would
        // wait forever. Built fresh, in the forked worker too, it has its threads.
        let pool = match threads {
            Some(0) => return Err(ParameterError::new_err("threads: must be at least 1, got 0")),
            None => fresh_pool()?,
            Some(t) => rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| PyRuntimeError::new_err(format!("threads: cannot start {t} threads: {e}")))?,
        };
        let plan = py.detach(|| pool.install(|| run(|| crate::Plan::new(base, groups, set))))?;
        Ok(SweepPlan { plan, pool })
    }

    /// Number of points.
    fn __len__(&self) -> usize {
        self.plan.len()
    }

    /// The group lengths.
    #[getter]
    fn shape(&self) -> Vec<usize> {
        self.plan.shape().to_vec()
    }

    /// The metric names, in the column order of `run`'s output.
    #[getter]
    fn metrics(&self) -> Vec<&'static str> {
        self.plan.metrics().list().iter().map(|m| m.name()).collect()
    }

    /// The unusable surfaces as `(row of the G axis, reason)`.
    #[getter]
    fn failures(&self) -> Vec<(usize, String)> {
        self.plan.failures()
    }

    /// Simulates points `start .. start + len(div)` into `out` (`len(div) x len(metrics)`) and `div`
    /// (`diverged_at`, -1 if not diverged, -2 if the surface is unusable). Releases the GIL.
    #[pyo3(signature = (start, out, div, baseline=false))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        start: usize,
        mut out: numpy::PyReadwriteArray2<'py, f64>,
        mut div: numpy::PyReadwriteArray1<'py, i64>,
        baseline: bool,
    ) -> PyResult<()> {
        let out = out
            .as_slice_mut()
            .map_err(|_| ShapeError::new_err("out: must be a C-contiguous float64 array"))?;
        let div = div
            .as_slice_mut()
            .map_err(|_| ShapeError::new_err("div: must be a C-contiguous int64 array"))?;
        let isa = if baseline {
            crate::Isa::Baseline
        } else {
            crate::Isa::Auto
        };
        let (plan, pool) = (&self.plan, &self.pool);
        py.detach(|| pool.install(|| run(|| plan.run(start, out, div, isa))))
    }
}

/// The metrics of a recorded run, the same bits as a sweep's (see `rust/sim/metrics.rs`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn trajectory_metrics(
    metrics: Vec<String>,
    c: PyReadonlyArray1<'_, f64>,
    xd: PyReadonlyArray2<'_, f64>,
    ts: f64,
    y: PyReadonlyArray1<'_, f64>,
    u: PyReadonlyArray1<'_, f64>,
    s: PyReadonlyArray1<'_, f64>,
    phi: f64,
    diverged: bool,
) -> PyResult<Vec<f64>> {
    let xd: Vec<f64> = xd.as_array().iter().cloned().collect();
    let c = c.as_array().to_vec();
    let (y, u, s) = (y.as_array().to_vec(), u.as_array().to_vec(), s.as_array().to_vec());
    run(|| {
        let list = metrics
            .iter()
            .map(|m| crate::Metric::from_name(m))
            .collect::<crate::Result<Vec<_>>>()?;
        let set = crate::MetricSet::new(&list)?;
        let rf = crate::Reference::new(&c, &xd, ts);
        crate::trajectory_metrics(&set, &rf, &y, &u, &s, phi, diverged)
    })
}

/// The vector unit the sweep kernel uses on this CPU, and the lanes per batch.
#[pyfunction]
fn simd_level() -> (&'static str, usize) {
    (crate::simd_level(), crate::LANES)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_function(wrap_pyfunction!(ctrb, m)?)?;
    m.add_function(wrap_pyfunction!(charpoly, m)?)?;
    m.add_function(wrap_pyfunction!(canonical_form, m)?)?;
    m.add_function(wrap_pyfunction!(acker, m)?)?;
    m.add_function(wrap_pyfunction!(dare, m)?)?;
    m.add_function(wrap_pyfunction!(dlqr, m)?)?;
    m.add_function(wrap_pyfunction!(place_g, m)?)?;
    m.add_function(wrap_pyfunction!(lqsmc, m)?)?;
    m.add_function(wrap_pyfunction!(sliding_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(equivalent_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(design_report, m)?)?;
    m.add_function(wrap_pyfunction!(observer_gain, m)?)?;
    m.add_function(wrap_pyfunction!(kalman_gain, m)?)?;
    m.add_function(wrap_pyfunction!(c2d_py, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(loop_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(loop_stability, m)?)?;
    m.add_function(wrap_pyfunction!(delay_rhos, m)?)?;
    m.add_function(wrap_pyfunction!(robust_search, m)?)?;
    m.add_function(wrap_pyfunction!(lqsmc_batch, m)?)?;
    m.add_function(wrap_pyfunction!(place_g_batch, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_class::<SweepPlan>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
