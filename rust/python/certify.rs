//! Certificates beyond local stability: the lifted boundary-layer loop with its exogenous inputs and the
//! peak-to-peak gains of `analysis::band`. The gain sum releases the GIL.

use pyo3::prelude::*;

use super::convert::{out_mat, F64s2, Scenario};
use super::errors::run;

/// `(M, layout, E_w, E_v, X_p, C_s, C_u)` of `analysis::band::lifted`; the layout as in `loop_matrix`.
type LiftedOut<'py> = (
    F64s2<'py>,
    Vec<(usize, usize)>,
    F64s2<'py>,
    F64s2<'py>,
    F64s2<'py>,
    F64s2<'py>,
    F64s2<'py>,
);

/// The lifted loop of a scenario: transition matrix, layout, inputs `E_w`, `E_v`, the law's estimate `X_p`,
/// and the outputs `C_s`, `C_u`.
#[pyfunction]
pub(super) fn lifted_loop<'py>(py: Python<'py>, scenario: Scenario) -> PyResult<LiftedOut<'py>> {
    let (d, p, o) = (&scenario.design, &scenario.plant, &scenario.options);
    let lf = run(|| crate::analysis::band::lifted(d, p, &o.delays()))?;
    let l = &lf.layout;
    let layout = vec![
        (l.plant.start, l.plant.end),
        (l.estimate.start, l.estimate.end),
        (l.u_line.start, l.u_line.end),
        (l.y_line.start, l.y_line.end),
    ];
    Ok((
        out_mat(py, &lf.m),
        layout,
        out_mat(py, &lf.e_w),
        out_mat(py, &lf.e_v),
        out_mat(py, &lf.x_p),
        out_mat(py, &lf.c_s),
        out_mat(py, &lf.c_u),
    ))
}

/// `(lower, tail, steps, rho, rho_hat, weight_cond, converged)` of `analysis::band::band_gains`.
type GainsOut<'py> = (F64s2<'py>, F64s2<'py>, usize, f64, f64, f64, bool);

/// The ℓ₁ norms of the lifted loop's impulse responses (rows `s`, `x`, `u`; columns `w`, `v`): partial sums
/// and certified tails.
#[pyfunction]
pub(super) fn band_gains<'py>(
    py: Python<'py>,
    scenario: Scenario,
    rtol: f64,
    max_steps: usize,
) -> PyResult<GainsOut<'py>> {
    let (d, p, o) = (&scenario.design, &scenario.plant, &scenario.options);
    let opts = crate::analysis::band::BandOptions { rtol, max_steps };
    let dl = o.delays();
    let (_, g) = py.detach(|| run(|| crate::analysis::band::band_for(d, p, &dl, &opts)))?;
    Ok((
        out_mat(py, &g.lower),
        out_mat(py, &g.tail),
        g.steps,
        g.rho,
        g.rho_hat,
        g.weight_cond,
        g.converged,
    ))
}

/// Registers the functions.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(lifted_loop, m)?)?;
    m.add_function(wrap_pyfunction!(band_gains, m)?)?;
    Ok(())
}
