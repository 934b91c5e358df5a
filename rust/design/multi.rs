//! The surface designs on the orthogonal regular form, for `m ≥ 1` inputs ([`crate::design::regular`]), the
//! equivalent matrices and Theorem 1 for `m ≥ 1`, batches, and the observer gains for `p ≥ 1` outputs.
//!
//! **Surfaces.** With `z = T_r x`, `T_r B = [0; B₂]` and `G = B₂⁻¹ [M  I] T_r` (so `G B = I_m`), the sliding
//! motion is `z₁(k+1) = (A₁₁ - A₁₂ M) z₁(k)`:
//!
//! - `place_g`: `M` places the `n - m` eigenvalues of `A₁₁ - A₁₂ M`. One input: Ackermann's formula on
//!   `(A₁₁, a₁₂)` (the gain is unique); several: the robust placement of [`crate::design::place`].
//! - `lqsmc`: `Σ xᵀ Q x = Σ zᵀ Q_z z` with `Q_z = T_r Q T_rᵀ = [[Q₁₁, Q₁₂], [Q₂₁, Q₂₂]]`; on the sliding motion
//!   `z₂ = -M z₁` acts as the control of `z₁(k+1) = A₁₁ z₁ + A₁₂ z₂`, with the cost's cross term `2 z₁ᵀ Q₁₂ z₂`.
//!   With `Q₂₂ ≻ 0`, `Â = A₁₁ - A₁₂ Q₂₂⁻¹ Q₂₁`, `Q̂ = Q₁₁ - Q₁₂ Q₂₂⁻¹ Q₂₁`: `K = dlqr(Â, A₁₂, Q̂, Q₂₂)` and
//!   `M = K + Q₂₂⁻¹ Q₂₁`. For one input this is the surface of Section 3.5.2 (the optimal sliding motion is
//!   unique and both routes normalise `G B = 1`).
//!
//! Each design also returns an estimate of its relative error, from the conditioning of the problem (not of
//! the coordinates): for `place_g` the eigenvalue sensitivity `eps κ₂(X) (‖A₁₁‖ + ‖A₁₂‖‖M‖ + ρ) / ν`
//! of the placed sliding motion (`X` its unit eigenvectors, `ρ` the rounding of `G` itself,
//! [`RegularForm::surface_rounding`]; poles whose `eps ρ` exceeds the size of the sliding matrix are refused); for
//! `lqsmc` `eps (κ₂(B) + ‖W‖ (‖Q̂‖ + ‖Â‖² ‖P‖) / ‖P‖ + 1/μ)`, `W` the solution of `W = A_clᵀ W A_cl + I` for the
//! optimal sliding motion `A_cl` (the amplification of a perturbation of the reduced Riccati equation into its
//! solution, as in Sun's condition number), `P` that solution and `μ` the PBH measure of the regular form (a
//! nearly uncontrollable pair is sensitive to perturbations of `A` of size `eps ‖A‖`).
//!
//! **Theorem 1 for m ≥ 1.** With `Γ = diag(γᵢ)`, `γᵢ = 1 - Kᵢ/φᵢ`, inside the boundary layer the law gives
//!
//! ```text
//! A_eq = A - B (G B)⁻¹ (G A - Γ G),      A_s = A - B (G B)⁻¹ G A.
//! ```
//!
//! `G A_eq = Γ G` and `G A_s = 0`, and `ker G` is invariant under both with the same restriction (the sliding
//! motion); in the splitting `ℝⁿ = ker G ⊕ span B` both are block triangular, so
//! `det(λI - A_eq) = ∏(λ - γᵢ) · det(λI - A_s) / λᵐ`: `eig(A_eq) = {γ₁ … γ_m} ∪ eig(A_s on ker G)`, and `A_s` has
//! (at least) `m` zero eigenvalues. **Condition 1** (m ≥ 1): the `n - m` eigenvalues of
//! `A - B (G B)⁻¹ G (A - I)` (that is `A_eq` at `Γ = I`) other than its `m` eigenvalues at 1 lie inside the unit
//! circle. **Condition 2**: `ρ(A_eq) < 1`, which adds `|γᵢ| < 1` (`0 < Kᵢ < 2φᵢ`) for every channel.

use nalgebra::{Complex, DMatrix, LU};
use rayon::prelude::*;

use crate::design::acker::acker_unchecked;
use crate::design::equivalent;
use crate::design::place::robust_place;
use crate::design::regular::{Pair, RegularForm};
use crate::design::riccati::{self, Definiteness};
use crate::eig;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

/// A surface with its estimated relative error.
#[derive(Clone, Debug)]
pub struct Surface {
    /// `G` (`m x n`), `G B = I_m`.
    pub g: DMatrix<f64>,
    /// The sliding gain `M` (`m x (n-m)`) in regular-form coordinates.
    pub m_gain: DMatrix<f64>,
    /// Estimated relative error of the design (see the module docs).
    pub error_estimate: f64,
}

fn check_pole_count(n: usize, m: usize, p: usize) -> Result<()> {
    if p + m != n {
        return Err(Error::poles(
            "poles",
            format!(
                "place_g needs n - m = {} poles for n = {n} states and m = {m} inputs (the eigenvalues of the sliding \
                 motion, A_s on ker G; the other m eigenvalues of A_eq are γᵢ = 1 - Kᵢ/φᵢ), got {p}",
                n - m
            ),
        ));
    }
    Ok(())
}

/// Eigenvalue-assignment surface on the regular form: `n - m` poles of the sliding motion.
///
/// # Errors
/// Shapes and finiteness; [`Error::Parameter`] for a rank-deficient `B`; [`Error::Uncontrollable`];
/// [`Error::Poles`] for a wrong count, a lonely complex pole, or a pole repeated more than `rank A₁₂` times.
pub fn place_g(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[Complex<f64>]) -> Result<Surface> {
    let (n, m) = crate::design::regular::validate_inputs(a, b)?;
    check_pole_count(n, m, poles.len())?;
    poly::from_roots("poles", poles)?;
    let form = RegularForm::new(a, b)?;
    place_g_on(&form, poles)
}

/// [`place_g`] on a computed regular form (poles validated for conjugacy by the caller or here).
pub fn place_g_on(form: &RegularForm, poles: &[Complex<f64>]) -> Result<Surface> {
    let (n, m) = (form.n(), form.m);
    check_pole_count(n, m, poles.len())?;
    let coeffs = poly::from_roots("poles", poles)?;
    if n == m {
        let g = form.surface_from_m(&DMatrix::zeros(m, 0))?;
        return Ok(Surface {
            g,
            m_gain: DMatrix::zeros(m, 0),
            error_estimate: f64::EPSILON * form.cond_b,
        });
    }
    let (a11, a12) = (form.a11(), form.a12());
    let repeated = poles
        .iter()
        .enumerate()
        .any(|(i, z)| poles[..i].iter().any(|w| (w - z).norm() <= 1e-9 * z.norm().max(1.0)));
    let (mg, sens) = if m == 1 && repeated {
        let k = acker_unchecked(&a11, &a12.column(0).into_owned(), &coeffs)?;
        let mg = DMatrix::from_row_slice(1, n - 1, k.as_slice());
        validate::finite_output("the sliding gain M", mg.iter())?;
        let sens = eigen_sensitivity(&a11, &a12, &mg, poles);
        (mg, sens)
    } else {
        let p = robust_place(&a11, &a12, poles, "A₁₂")?;
        (p.k, p.error_estimate)
    };
    validate::finite_output("the sliding gain M", mg.iter())?;
    let g = form.surface_from_m(&mg)?;
    // The surface itself, rounded to double, moves the sliding matrix by eps times `surface_rounding`: that
    // amplified by the same eigenvector condition, relative to the size of the sliding motion's data.
    let size = a11.norm() + a12.norm() * mg.norm();
    let rep = form.surface_rounding(&mg);
    let rounding = rep / size.max(f64::MIN_POSITIVE);
    form.require_reachable(poles, &mg, f64::EPSILON * rounding)?;
    let est = (sens * (1.0 + rounding)).min(1.0);
    Ok(Surface {
        g,
        m_gain: mg,
        error_estimate: est + f64::EPSILON * form.cond_b,
    })
}

/// `eps κ₂(X) (‖A₁₁‖ + ‖A₁₂‖‖M‖) / ν` for the unit eigenvectors `X` of `A₁₁ - A₁₂ M` at the requested poles
/// (a repeated pole, whose eigenvectors are dependent, counts as `eps^(1/k)` for multiplicity `k`).
fn eigen_sensitivity(a11: &DMatrix<f64>, a12: &DMatrix<f64>, mg: &DMatrix<f64>, poles: &[Complex<f64>]) -> f64 {
    let acl = a11 - a12 * mg;
    if !acl.iter().all(|v| v.is_finite()) {
        return 1.0;
    }
    let k = acl.nrows();
    let nu = acl
        .norm()
        .max(poles.iter().map(|z| z.norm()).fold(0.0, f64::max))
        .max(f64::MIN_POSITIVE);
    let size = (a11.norm() + a12.norm() * mg.norm()) / nu;
    let mult = poles
        .iter()
        .map(|z| {
            poles
                .iter()
                .filter(|w| (*w - z).norm() <= 1e-9 * z.norm().max(1.0))
                .count()
        })
        .max()
        .unwrap_or(1);
    if mult > 1 {
        return f64::EPSILON.powf(1.0 / mult as f64) * size;
    }
    let x = DMatrix::<Complex<f64>>::from_fn(k, k, |_, _| Complex::new(0.0, 0.0));
    let mut x = x;
    for (j, lam) in poles.iter().enumerate() {
        let mat = DMatrix::<Complex<f64>>::from_fn(k, k, |r, s| {
            Complex::new(acl[(r, s)], 0.0) - if r == s { *lam } else { Complex::new(0.0, 0.0) }
        });
        let svd = nalgebra::SVD::new(mat, false, true);
        let vt = svd.v_t.expect("v_t");
        let col = vt.row(k - 1).adjoint();
        x.set_column(j, &col);
    }
    let sv = x.singular_values();
    let cond = if sv.min() > 0.0 {
        sv.max() / sv.min()
    } else {
        f64::INFINITY
    };
    (f64::EPSILON * cond * size).min(1.0)
}

/// Relative size of `Q₂₂`'s smallest eigenvalue below which `lqsmc` refuses the weight.
pub const Q22_TOL: f64 = 1e-12;

/// LQ-optimal surface on the regular form.
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] when `Q` is not symmetric positive semidefinite or its corner
/// `Q₂₂ = (T_r Q T_rᵀ)₂₂` is not positive definite; [`Error::Parameter`] for a rank-deficient `B`;
/// [`Error::Uncontrollable`]; [`Error::Riccati`] when the reduced problem has no stabilising solution.
pub fn lqsmc(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<Surface> {
    let (n, _) = crate::design::regular::validate_inputs(a, b)?;
    let q = riccati::weight("Q", q, n, "the order of A", Definiteness::Semidefinite)?;
    let form = RegularForm::new(a, b)?;
    lqsmc_on(&form, &q)
}

/// Relative agreement within which [`place_g_auto`] keeps the canonical route's bits (Python's
/// `design.AGREEMENT_TOL`).
pub const AGREEMENT_TOL: f64 = 1e-8;
/// Estimated relative error above which a design warns (Python's `design.ACCURACY_LIMIT`, `AccuracyWarning`),
/// and beyond which the regular route's surface is refused where the canonical route failed.
pub const ACCURACY_LIMIT: f64 = 1e-6;

/// The single-input `method="auto"` rule, given both routes' outcomes: the canonical surface where the regular
/// one confirms it to `tol` (max norm, relative to the regular surface's largest entry), otherwise the regular
/// surface; where one route fails the other's result stands (the regular one only within [`ACCURACY_LIMIT`]).
/// Returns the surface and the estimated relative error to warn about (zero for the canonical surface).
fn auto_route(
    canonical: Result<nalgebra::DVector<f64>>,
    regular: Result<Surface>,
    tol: f64,
) -> Result<(nalgebra::DVector<f64>, f64)> {
    let regular = match regular {
        Ok(s) => s,
        // The regular route failed: the canonical route's surface, or its error.
        Err(_) => return canonical.map(|g| (g, 0.0)),
    };
    let gr = nalgebra::DVector::from_iterator(regular.g.ncols(), regular.g.row(0).iter().copied());
    let est = regular.error_estimate;
    match canonical {
        Ok(gc) => {
            let top = gr.amax();
            let agree = if top > 0.0 && top.is_finite() {
                gc.iter().zip(gr.iter()).all(|(c, r)| (c / top - r / top).abs() <= tol)
            } else {
                gc == gr
            };
            Ok(if agree { (gc, 0.0) } else { (gr, est) })
        }
        Err(_) if est <= ACCURACY_LIMIT => Ok((gr, est)),
        Err(e) => Err(e),
    }
}

/// Single-input `lqsmc(method="auto")`: the regular route (measured at least as accurate on all but 4 of 86
/// cases, each within its own estimate, benches/accuracy.py), the canonical route's surface or error where the
/// regular route fails. Returns the surface and the estimate to warn about (zero for the canonical surface).
///
/// # Errors
/// Those of [`crate::design::surface::lqsmc`] when both routes fail.
pub fn lqsmc_auto(
    a: &DMatrix<f64>,
    b: &nalgebra::DVector<f64>,
    q: &DMatrix<f64>,
) -> Result<(nalgebra::DVector<f64>, f64)> {
    let bm = DMatrix::from_column_slice(b.len(), 1, b.as_slice());
    match lqsmc(a, &bm, q) {
        Ok(s) => Ok((
            nalgebra::DVector::from_iterator(s.g.ncols(), s.g.row(0).iter().copied()),
            s.error_estimate,
        )),
        Err(_) => crate::design::surface::lqsmc(a, b, q).map(|g| (g, 0.0)),
    }
}

/// Single-input `place_g(method="auto")`: both routes, then the rule of `auto_route` with [`AGREEMENT_TOL`].
///
/// # Errors
/// Those of [`crate::design::surface::place_g`] when both routes fail or the regular result is too inaccurate.
pub fn place_g_auto(
    a: &DMatrix<f64>,
    b: &nalgebra::DVector<f64>,
    poles: &[Complex<f64>],
) -> Result<(nalgebra::DVector<f64>, f64)> {
    let canonical = crate::design::surface::place_g(a, b, poles);
    let bm = DMatrix::from_column_slice(b.len(), 1, b.as_slice());
    auto_route(canonical, place_g(a, &bm, poles), AGREEMENT_TOL)
}

/// [`lqsmc`] on a computed regular form and a validated, symmetric `Q`.
pub fn lqsmc_on(form: &RegularForm, q: &DMatrix<f64>) -> Result<Surface> {
    let (n, m) = (form.n(), form.m);
    let k = n - m;
    // The surface does not depend on the scale of Q: work with Q / 2^e of unit size (exact).
    let q = riccati::ldexp(q, -riccati::exponent(q.amax()).unwrap_or(0));
    let qz = form.to_z(&q);
    validate::finite_output("the transformed weight T_r Q T_rᵀ", qz.iter())?;
    let q22 = qz.view((k, k), (m, m)).into_owned();
    let q22_min = nalgebra::SymmetricEigen::new(q22.clone()).eigenvalues.min();
    if !(q22_min > Q22_TOL * qz.norm()) {
        return Err(Error::weight(
            "Q",
            format!(
                "the transformed weight T_r Q T_rᵀ must have a positive definite corner Q22 (m x m, the weight on \
                 the input directions range(B) that the surface normalises to G B = I), but its smallest eigenvalue \
                 is {q22_min:.6e} (relative to ‖Q‖ = 1)"
            ),
        ));
    }
    if k == 0 {
        return Ok(Surface {
            g: form.surface_from_m(&DMatrix::zeros(m, 0))?,
            m_gain: DMatrix::zeros(m, 0),
            error_estimate: f64::EPSILON * form.cond_b,
        });
    }
    let q11 = qz.view((0, 0), (k, k)).into_owned();
    let q12 = qz.view((0, k), (k, m)).into_owned();
    let chol = nalgebra::Cholesky::new(q22.clone()).ok_or_else(|| {
        Error::weight(
            "Q",
            "the corner Q22 of T_r Q T_rᵀ is not positive definite in floating point",
        )
    })?;
    let q22_inv_q21 = chol.solve(&q12.transpose()); // m x k
    let qhat = &q11 - &q12 * &q22_inv_q21;
    let qhat = (&qhat + qhat.transpose()) * 0.5;
    let (a11, a12) = (form.a11(), form.a12());
    let ahat = &a11 - &a12 * &q22_inv_q21;
    let sol = riccati::dare_unchecked(&ahat, &a12, &qhat, &q22)?;
    let mg = &sol.k + &q22_inv_q21;
    validate::finite_output("the sliding gain M", mg.iter())?;
    let g = form.surface_from_m(&mg)?;
    let acl = &a11 - &a12 * &mg;
    let w = riccati::stein(&acl, &DMatrix::identity(k, k)).map_or(f64::INFINITY, |w| w.norm());
    let amp = (qhat.norm() + ahat.norm_squared() * sol.p.norm()) / sol.p.norm().max(f64::MIN_POSITIVE);
    // A perturbation of A of size eps ‖A‖ moves A₁₂ by as much; relative to the distance to uncontrollability
    // (the PBH measure) that is the sensitivity of a nearly uncontrollable problem.
    let error_estimate = (f64::EPSILON * (form.cond_b + w * amp + 1.0 / form.pbh)).min(1.0);
    Ok(Surface {
        g,
        m_gain: mg,
        error_estimate,
    })
}

/// One result per row of a batch.
pub type Rows = Vec<Result<Surface>>;

/// [`lqsmc`] for every weight on one plant (the regular form computed once; rows in parallel, each row's
/// arithmetic independent of the thread count).
///
/// # Errors
/// Only for the shared data; per-row failures are in the rows.
pub fn lqsmc_batch(a: &DMatrix<f64>, b: &DMatrix<f64>, qs: &[DMatrix<f64>]) -> Result<Rows> {
    let (n, _) = crate::design::regular::validate_inputs(a, b)?;
    let form = RegularForm::new(a, b)?;
    Ok(qs
        .par_iter()
        .map(|q| {
            let q = riccati::weight("Q", q, n, "the order of A", Definiteness::Semidefinite)?;
            lqsmc_on(&form, &q)
        })
        .collect())
}

/// [`place_g`] for every pole set on one plant.
///
/// # Errors
/// Only for the shared data; per-row failures are in the rows.
pub fn place_g_batch(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[Vec<Complex<f64>>]) -> Result<Rows> {
    crate::design::regular::validate_inputs(a, b)?;
    let form = RegularForm::new(a, b)?;
    Ok(poles.par_iter().map(|p| place_g_on(&form, p)).collect())
}

/// Validates `G` (`m x n`) against `B` (`n x m`) and returns the LU of `G B`, refused when `G B` is singular to
/// working precision (`σ_min(G B) <= SURFACE_TOL ‖G‖ ‖B‖`).
pub fn surface_gb(g: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let (n, m) = (b.nrows(), b.ncols());
    validate::exact("G", g, m, n, "one row per input, one column per state")?;
    if m == 1 {
        let gb = validate::surface_gb(g.row(0).transpose().as_slice(), b.as_slice())?;
        return Ok(DMatrix::from_element(1, 1, gb));
    }
    let gb = g * b;
    validate::finite_output("G B", gb.iter())?;
    let (eg, ebb) = (
        riccati::exponent(g.amax()).unwrap_or(0),
        riccati::exponent(b.amax()).unwrap_or(0),
    );
    let (gs, bs) = (riccati::ldexp(g, -eg), riccati::ldexp(b, -ebb));
    let gbs = &gs * &bs;
    validate::finite_output("G B", gbs.iter())?;
    let sv = gbs.singular_values();
    let smin = sv.min();
    if !(smin > validate::SURFACE_TOL * gs.norm() * bs.norm()) {
        return Err(Error::Surface {
            detail: format!(
                "G B ({m}x{m}) is singular to working precision (σ_min(G B) / (‖G‖ ‖B‖) = {:.3e} <= {:.0e}); the \
                 control law solves with G B",
                smin / (gs.norm() * bs.norm()),
                validate::SURFACE_TOL
            ),
        });
    }
    Ok(gb)
}

fn gammas_checked(gammas: &[f64], m: usize) -> Result<Vec<f64>> {
    let g: Vec<f64> = match gammas.len() {
        1 => vec![gammas[0]; m],
        l if l == m => gammas.to_vec(),
        l => {
            return Err(Error::shape(
                "gamma",
                format!("must be a scalar or have one entry per input (m = {m}), got {l}"),
            ))
        }
    };
    if let Some(i) = g.iter().position(|v| !v.is_finite()) {
        return Err(Error::parameter(
            "gamma",
            format!("entry {i} must be finite, got {}", g[i]),
        ));
    }
    Ok(g)
}

/// `(G B)⁻¹ X` by LU.
fn gb_solve(gb: &DMatrix<f64>, x: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    LU::new(gb.clone()).solve(x).ok_or_else(|| Error::Surface {
        detail: "G B is singular".to_string(),
    })
}

/// `A_s = A - B (G B)⁻¹ G A` for `B` (`n x m`) and `G` (`m x n`).
pub fn sliding_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    crate::design::regular::validate_inputs(a, b)?;
    let gb = surface_gb(g, b)?;
    let m = a - b * gb_solve(&gb, &(g * a))?;
    validate::finite_output("A_s", m.iter())?;
    Ok(m)
}

/// `A_eq = A - B (G B)⁻¹ (G A - Γ G)`, `Γ = diag(γᵢ)` (`gammas` of length 1, broadcast, or `m`).
pub fn equivalent_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, gammas: &[f64]) -> Result<DMatrix<f64>> {
    crate::design::regular::validate_inputs(a, b)?;
    let gb = surface_gb(g, b)?;
    let gam = gammas_checked(gammas, b.ncols())?;
    let mut row = g * a;
    for (i, gi) in gam.iter().enumerate() {
        let r = row.row(i) - g.row(i) * *gi;
        row.set_row(i, &r);
    }
    let m = a - b * gb_solve(&gb, &row)?;
    validate::finite_output("A_eq", m.iter())?;
    Ok(m)
}

/// Theorem 1 and Conditions 1–2 for `m ≥ 1` (see the module docs).
#[derive(Clone, Debug)]
pub struct DesignReport {
    /// `γᵢ = 1 - Kᵢ/φᵢ` (length `m`).
    pub gammas: Vec<f64>,
    /// Eigenvalues of `A_s` (sorted).
    pub eig_as: Vec<Complex<f64>>,
    /// Eigenvalues of `A_eq` (sorted).
    pub eig_aeq: Vec<Complex<f64>>,
    /// `{γᵢ} ∪ eig(A_s)` without its `m` eigenvalues nearest zero (sorted).
    pub predicted_eig_aeq: Vec<Complex<f64>>,
    /// The `m` eigenvalues of `A_s` that Theorem 1 says are zero.
    pub as_zero_eigenvalues: Vec<Complex<f64>>,
    /// Largest distance between `eig(A_eq)` and the prediction (a diagnostic).
    pub eigenvalue_error: f64,
    /// The characteristic-polynomial comparison, as for one input, with `∏(λ - γᵢ) det(λI - A_s)/λᵐ`.
    pub theorem1_error: f64,
    /// `theorem1_error <= THEOREM1_TOL · n · κ`, `κ = max(1, ‖B‖ ‖(G B)⁻¹‖ ‖G‖)`.
    pub theorem1_holds: bool,
    /// The `m` lowest coefficients of `det(λI - A_s)`, largest in modulus relative to `max(1, ‖A_s‖)^(n-j)`.
    pub as_det: f64,
    /// `σ_min(A_eq) > 1e-10 σ_max(A_eq)`.
    pub aeq_nonsingular: bool,
    /// Distinct eigenvalues of `A_eq` (as for one input).
    pub aeq_distinct: usize,
    /// Spectral radius over the `n - m` eigenvalues of `A_eq(Γ = I)` other than its `m` eigenvalues at 1.
    pub condition1_radius: f64,
    /// Condition 1.
    pub condition1: bool,
    /// `ρ(A_eq)`.
    pub condition2_radius: f64,
    /// Condition 2.
    pub condition2: bool,
}

fn remove_nearest_k(ev: &[Complex<f64>], target: Complex<f64>, k: usize) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
    let mut rest = ev.to_vec();
    let mut removed = Vec::new();
    for _ in 0..k.min(rest.len()) {
        let idx = (0..rest.len())
            .min_by(|&i, &j| (rest[i] - target).norm().total_cmp(&(rest[j] - target).norm()))
            .unwrap_or(0);
        removed.push(rest.remove(idx));
    }
    (rest, removed)
}

/// Builds the [`DesignReport`] for `(A, B, G, Γ)`.
pub fn design_report(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, gammas: &[f64]) -> Result<DesignReport> {
    let (n, m) = crate::design::regular::validate_inputs(a, b)?;
    let gam = gammas_checked(gammas, m)?;
    let a_s = sliding_matrix(a, b, g)?;
    let a_eq = equivalent_matrix(a, b, g, &gam)?;
    let a_c1 = equivalent_matrix(a, b, g, &[1.0])?;
    let eig_as = eig::eigenvalues(&a_s)?;
    let eig_aeq = eig::eigenvalues(&a_eq)?;
    let eig_c1 = eig::eigenvalues(&a_c1)?;
    let (mut predicted, zeros) = remove_nearest_k(&eig_as, Complex::new(0.0, 0.0), m);
    predicted.extend(gam.iter().map(|v| Complex::new(*v, 0.0)));
    eig::sort(&mut predicted);
    let eigenvalue_error = eig::match_distance(&eig_aeq, &predicted);
    let c_s = poly::charpoly(&a_s);
    let mut pred = c_s[m..].to_vec();
    for gi in &gam {
        poly::mul_monic(&mut pred, &[-gi]);
    }
    let c_eq = poly::charpoly(&a_eq);
    let nu = a_eq
        .norm()
        .max(a_s.norm())
        .max(gam.iter().fold(0.0f64, |x, v| x.max(v.abs())))
        .max(1.0);
    let theorem1_error = equivalent::theorem1_gap(&c_eq, &pred, n, nu);
    let gb = surface_gb(g, b)?;
    let gb_inv_norm = gb_solve(&gb, &DMatrix::identity(m, m))?.norm();
    let kappa = (b.norm() * g.norm() * gb_inv_norm).max(1.0);
    let sn = a_s.norm().max(1.0);
    let as_det = (0..m).fold(0.0f64, |acc, j| acc.max(c_s[j].abs() / sn.powi((n - j) as i32)));
    let (c1_rest, _) = remove_nearest_k(&eig_c1, Complex::new(1.0, 0.0), m);
    let checks = equivalent::aeq_checks(&a_eq, &eig_aeq, &c1_rest);
    Ok(DesignReport {
        gammas: gam,
        aeq_nonsingular: checks.aeq_nonsingular,
        aeq_distinct: checks.aeq_distinct,
        eig_as,
        eig_aeq,
        predicted_eig_aeq: predicted,
        as_zero_eigenvalues: zeros,
        eigenvalue_error,
        theorem1_error,
        theorem1_holds: theorem1_error <= equivalent::THEOREM1_TOL * n as f64 * kappa,
        as_det,
        condition1_radius: checks.condition1_radius,
        condition1: checks.condition1_radius < 1.0,
        condition2_radius: checks.condition2_radius,
        condition2: checks.condition2_radius < 1.0,
    })
}

/// An observer gain `H` (`n x p`) with `eig(A - H C) = poles`, for `C` (`p x n`): the robust placement on the
/// dual pair `(Aᵀ, Cᵀ)`, with its eigenvalue error estimate.
///
/// # Errors
/// Shapes and finiteness; [`Error::Poles`]; [`Error::Parameter`] naming `C` for dependent rows;
/// [`Error::Unobservable`] naming the unseen mode and its eigenvector.
pub fn observer_gain(a: &DMatrix<f64>, c: &DMatrix<f64>, poles: &[Complex<f64>]) -> Result<(DMatrix<f64>, f64)> {
    let n = crate::design::observer::output_pair(a, c)?;
    crate::design::observer::pole_count(poles, n)?;
    poly::from_roots("poles", poles)?;
    let (at, ct) = (a.transpose(), c.transpose());
    RegularForm::with_pair(&at, &ct, Pair::Observer)?;
    let p = robust_place(&at, &ct, poles, "C")?;
    validate::finite_output("the observer gain H", p.k.iter())?;
    Ok((p.k.transpose(), p.error_estimate))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{rnd, thesis};
    use nalgebra::DVector;

    fn col(b: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_column_slice(b.len(), 1, b.as_slice())
    }

    #[test]
    fn single_input_surfaces_equal_the_canonical_ones() {
        let (a, b) = thesis();
        let poles = [Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)];
        let g = place_g(&a, &col(&b), &poles).unwrap().g;
        let g0 = crate::place_g(&a, &b, &poles).unwrap();
        assert!((g.row(0).transpose() - &g0).norm() < 1e-13 * g0.norm(), "{g} {g0}");
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let g = lqsmc(&a, &col(&b), &q).unwrap().g;
        let g0 = crate::lqsmc(&a, &b, &q).unwrap();
        assert!((g.row(0).transpose() - &g0).norm() < 1e-13 * g0.norm(), "{g} {g0}");
    }

    #[test]
    fn multi_input_designs_place_and_normalise_on_seeded_random_pairs() {
        let mut seed = 17u64;
        for n in 2..=8 {
            for m in 1..n {
                let a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed));
                let b = DMatrix::from_fn(n, m, |_, _| rnd(&mut seed));
                let mut poles: Vec<Complex<f64>> = (0..n - m)
                    .map(|i| Complex::new(-0.7 + 1.4 * i as f64 / n as f64, 0.0))
                    .collect();
                if n - m >= 2 {
                    poles[0] = Complex::new(0.2, 0.3);
                    poles[1] = Complex::new(0.2, -0.3);
                }
                let s = place_g(&a, &b, &poles).unwrap();
                assert!((&s.g * &b - DMatrix::identity(m, m)).norm() < 1e-12, "n={n} m={m}");
                let gam: Vec<f64> = (0..m).map(|i| 0.55 + 0.1 * i as f64).collect();
                let r = design_report(&a, &b, &s.g, &gam).unwrap();
                assert!(r.theorem1_holds, "n={n} m={m}: {:e}", r.theorem1_error);
                let mut want = poles.clone();
                want.extend(gam.iter().map(|v| Complex::new(*v, 0.0)));
                eig::sort(&mut want);
                assert!(
                    eig::match_distance(&r.eig_aeq, &want) < 1e-7,
                    "n={n} m={m}: {:?}",
                    r.eig_aeq
                );
                let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
                let s = lqsmc(&a, &b, &q).unwrap();
                assert!((&s.g * &b - DMatrix::identity(m, m)).norm() < 1e-12);
                let r = design_report(&a, &b, &s.g, &[0.5]).unwrap();
                assert!(r.condition1_radius < 1.0 && r.condition2, "n={n} m={m}");
            }
        }
    }

    #[test]
    fn singular_gb_is_refused() {
        let a = DMatrix::<f64>::identity(3, 3);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let g = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 2.0, 2.0, 0.0]);
        let e = sliding_matrix(&a, &b, &g).unwrap_err();
        assert!(e.to_string().contains("singular to working precision"), "{e}");
    }

    #[test]
    fn multi_output_observer_places() {
        let mut seed = 23u64;
        let a = DMatrix::from_fn(5, 5, |_, _| rnd(&mut seed));
        let c = DMatrix::from_fn(2, 5, |_, _| rnd(&mut seed));
        let poles: Vec<Complex<f64>> = vec![
            Complex::new(0.1, 0.2),
            Complex::new(0.1, -0.2),
            Complex::new(0.3, 0.0),
            Complex::new(-0.2, 0.0),
            Complex::new(0.0, 0.0),
        ];
        let (h, _) = observer_gain(&a, &c, &poles).unwrap();
        let ev = eig::eigenvalues(&(&a - &h * &c)).unwrap();
        let mut want = poles.clone();
        eig::sort(&mut want);
        assert!(eig::match_distance(&ev, &want) < 1e-9, "{ev:?}");
    }

    #[test]
    fn batches_equal_single_designs() {
        let mut seed = 29u64;
        let a = DMatrix::from_fn(4, 4, |_, _| rnd(&mut seed));
        let b = DMatrix::from_fn(4, 2, |_, _| rnd(&mut seed));
        let qs = vec![
            DMatrix::identity(4, 4),
            DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, -1.0, 1.0, 1.0])),
        ];
        let rows = lqsmc_batch(&a, &b, &qs).unwrap();
        assert_eq!(rows[0].as_ref().unwrap().g, lqsmc(&a, &b, &qs[0]).unwrap().g);
        assert!(matches!(rows[1], Err(Error::Weight { .. })));
        let p = vec![
            vec![Complex::new(0.1, 0.0), Complex::new(0.2, 0.0)],
            vec![Complex::new(0.1, 0.0)],
        ];
        let rows = place_g_batch(&a, &b, &p).unwrap();
        assert_eq!(rows[0].as_ref().unwrap().g, place_g(&a, &b, &p[0]).unwrap().g);
        assert!(matches!(rows[1], Err(Error::Poles { .. })));
    }
}
