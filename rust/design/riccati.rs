//! The discrete algebraic Riccati equation and the discrete LQ regulator.
//!
//! $$P = A^{\mathsf T} P A - A^{\mathsf T} P B (R + B^{\mathsf T} P B)^{-1} B^{\mathsf T} P A + Q,$$
//!
//! solved for the *stabilising* `P` (every eigenvalue of `A - B K` inside the unit circle), with
//! `K = (R + BᵀPB)⁻¹ BᵀPA` and `u = -K x` (MATLAB's `dlqr` convention).
//!
//! **Method.** The structure-preserving doubling algorithm (SDA; Chu, Fan, Lin & Wang, *Structure-preserving
//! algorithms for periodic discrete-time algebraic Riccati equations*, Int. J. Control 77, 2004; Lin & Xu,
//! SIAM J. Matrix Anal. Appl. 28, 2006): with `A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`,
//!
//! $$W_k = I + G_k H_k,\quad A_{k+1} = A_k W_k^{-1} A_k,\quad G_{k+1} = G_k + A_k W_k^{-1} G_k A_k^{\mathsf T},\quad
//!   H_{k+1} = H_k + A_k^{\mathsf T} H_k W_k^{-1} A_k,$$
//!
//! `H_k → P` quadratically, and `A_k → 0` like `(A - BK)^{2^k}`: a vanishing `A_k` certifies that the limit is the
//! stabilising solution. It needs only small LU solves, which suits the millions of 3x3 and 4x4 problems a sweep
//! of `lqsmc` designs poses. Where `(Q, A)` has undetectable modes off the unit circle the doubling can settle
//! on a non-stabilising solution (`A_k` does not vanish); then the stabilising one, if it exists, is reached by
//! Newton–Hewer iteration (Hewer, IEEE TAC 16, 1971) started from the gain of the regularised problem
//! `Q + ‖Q‖ I`, each Stein equation solved by Smith's doubling. When the doubling result's residual is not at
//! round-off level (cheap control, `‖B R⁻¹ Bᵀ‖` large: doubling loses about `eps·‖B R⁻¹ Bᵀ‖`), Newton steps in
//! defect-correction form refine it; when even that cannot start (the gain of a poor doubling result does not
//! stabilise), a single-input problem restarts Newton–Hewer from the deadbeat gain.
//! The result is always checked: finite,
//! residual below [`RESIDUAL_TOL`] relative to `‖P‖`, and `ρ(A - BK) < 1`.

use nalgebra::allocator::Allocator;
use nalgebra::{Cholesky, Complex, Const, DMatrix, DVector, DefaultAllocator, Dim, DimMin, OMatrix, SMatrix};

use crate::eig;
use crate::error::{Error, Result};
use crate::validate;

/// Relative residual `‖R(P)‖_F / max(‖P‖_F, ‖Q‖_F)` above which a solution is rejected.
pub const RESIDUAL_TOL: f64 = 1e-8;
const MAX_DOUBLING: usize = 80;
const MAX_NEWTON: usize = 60;
/// Newton refinement steps at most (from a doubling result with residual ~1e-1 under extreme cheap control,
/// Newton's quadratic convergence needs about ten).
const MAX_REFINE: usize = 30;
/// Relative residual below which no Newton refinement is attempted.
const REFINE_BELOW: f64 = 1e-14;

/// A solution of the DARE with its quality measures.
#[derive(Clone, Debug)]
pub struct DareSolution {
    /// The stabilising solution `P` (symmetric positive semidefinite).
    pub p: DMatrix<f64>,
    /// The gain `K = (R + BᵀPB)⁻¹ BᵀPA` (`m x n`).
    pub k: DMatrix<f64>,
    /// Relative residual of the equation at `P`.
    pub residual: f64,
    /// Doubling (plus Newton) iterations used.
    pub iterations: usize,
}

/// The discrete LQ regulator.
#[derive(Clone, Debug)]
pub struct Lqr {
    /// Gain `K` (`m x n`), `u = -K x`.
    pub k: DMatrix<f64>,
    /// Riccati solution `P`.
    pub p: DMatrix<f64>,
    /// Closed-loop eigenvalues `eig(A - B K)`, sorted.
    pub poles: Vec<Complex<f64>>,
}

fn validate_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = validate::square("A", a)?;
    let m = validate::with_rows("B", b, n, "A")?;
    let q = validate::psd("Q", q, n, "the order of A")?;
    let r = validate::pd("R", r, m, "the number of columns of B")?;
    Ok((q, r))
}

/// Solves the DARE for its stabilising solution. See the module docs for the method.
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] when `Q` is not symmetric positive semidefinite or `R` not
/// symmetric positive definite; [`Error::Riccati`] when no stabilising solution exists (for instance `(A, B)`
/// not stabilisable, or `(Q, A)` with an unobservable mode on the unit circle).
pub fn dare(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<DareSolution> {
    let (q, r) = validate_dare(a, b, q, r)?;
    dare_unchecked(a, b, &q, &r)
}

/// [`dare`] followed by the closed-loop poles.
pub fn dlqr(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<Lqr> {
    let s = dare(a, b, q, r)?;
    let poles = eig::eigenvalues(&(a - b * &s.k))?;
    Ok(Lqr { k: s.k, p: s.p, poles })
}

/// Converts a matrix of any storage to a heap matrix (for the rare paths that need [`eig`] or
/// [`acker_unchecked`](crate::design::acker::acker_unchecked), and for the returned [`DareSolution`]).
fn to_dyn<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> DMatrix<f64>
where
    DefaultAllocator: Allocator<R, C>,
{
    DMatrix::from_iterator(m.nrows(), m.ncols(), m.iter().cloned())
}

/// `(K, R(P), ‖R(P)‖_F / max(‖P‖_F, ‖Q‖_F))` at some `P`.
type GainResidual<D, M> = (OMatrix<f64, M, D>, OMatrix<f64, D, D>, f64);
/// `(P, K, relative residual)` of a refined solution.
type Refined<D, M> = (OMatrix<f64, D, D>, OMatrix<f64, M, D>, f64);

/// The gain `K`, the residual matrix `R(P) = AᵀPA - P - AᵀPB K + Q` and its relative size at a given `P`.
fn gain_and_residual<D, M>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    p: &OMatrix<f64, D, D>,
) -> Option<GainResidual<D, M>>
where
    D: DimMin<D, Output = D>,
    M: DimMin<M, Output = M>,
    DefaultAllocator:
        Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<D> + Allocator<M>,
{
    let pb = p * b;
    let pa = p * a;
    let s = r + b.tr_mul(&pb);
    let bpa = b.tr_mul(&pa);
    let k = Cholesky::new(s)?.solve(&bpa);
    let res = a.tr_mul(&pa) - p - a.tr_mul(&pb) * &k + q;
    let res = (&res + res.transpose()) * 0.5;
    let scale = p.norm().max(q.norm()).max(f64::MIN_POSITIVE);
    let rel = res.norm() / scale;
    Some((k, res, rel))
}

/// Newton steps in defect-correction form: with `K = K(P)` and `F = A - B K`, the Newton update `X` solves
/// the Stein equation `X - Fᵀ X F = R(P)`. Doubling loses accuracy like `eps·‖B R⁻¹ Bᵀ‖` when control is cheap
/// (small `R` or large `B`); these steps restore it to the conditioning of the equation. Stops when the
/// residual stops decreasing, keeping the iterate with the smallest residual.
fn refine<D, M>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    mut p: OMatrix<f64, D, D>,
) -> Option<Refined<D, M>>
where
    D: DimMin<D, Output = D>,
    M: DimMin<M, Output = M>,
    DefaultAllocator:
        Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<D> + Allocator<M>,
{
    let (mut k, mut res, mut rel) = gain_and_residual(a, b, q, r, &p)?;
    for _ in 0..MAX_REFINE {
        if rel <= REFINE_BELOW {
            break;
        }
        let f = a - b * &k;
        let Some(x) = stein(&f, &res) else { break };
        let p_new = &p + x;
        let Some((k_new, res_new, rel_new)) = gain_and_residual(a, b, q, r, &p_new) else {
            break;
        };
        if !(rel_new < rel) {
            break;
        }
        (p, k, res, rel) = (p_new, k_new, res_new, rel_new);
    }
    Some((p, k, rel))
}

/// Whether every entry is finite. Without the early exit of `Iterator::all`, so that the check, made on every
/// doubling step, compiles to straight-line code for the small fixed sizes.
fn all_finite<D: Dim>(m: &OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    m.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// SDA from `(A, G = B R⁻¹ Bᵀ, H = Q)`. Returns `(P, iterations, ‖A_k‖ / ‖A‖)`.
///
/// Heap matrices of order up to 8 (the multi-input problems, which [`dare_unchecked`] leaves on the heap) are
/// doubled on fixed-size copies: only `A`, `G` and `H` take part, so the number of inputs does not matter here.
fn doubling<D>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
) -> Option<(OMatrix<f64, D, D>, usize, f64)>
where
    D: DimMin<D, Output = D>,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    macro_rules! fixed {
        ($($n:literal),*) => {
            match a.nrows() {
                $($n => {
                    let fix = |m: &OMatrix<f64, D, D>| SMatrix::<f64, $n, $n>::from_iterator(m.iter().cloned());
                    let (p, it, decay) = doubling_kernel::<Const<$n>>(&fix(a), &fix(g), &fix(q))?;
                    let (rows, cols) = a.shape_generic();
                    return Some((OMatrix::from_iterator_generic(rows, cols, p.iter().cloned()), it, decay));
                })*
                _ => {}
            }
        };
    }
    if D::try_to_usize().is_none() {
        fixed!(1, 2, 3, 4, 5, 6, 7, 8);
    }
    doubling_kernel(a, g, q)
}

/// The doubling steps of [`doubling`].
fn doubling_kernel<D>(
    a: &OMatrix<f64, D, D>,
    g: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
) -> Option<(OMatrix<f64, D, D>, usize, f64)>
where
    D: DimMin<D, Output = D>,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (rows, cols) = a.shape_generic();
    let anorm = a.norm().max(f64::MIN_POSITIVE);
    let (mut ak, mut gk, mut hk) = (a.clone(), g.clone(), q.clone());
    let id = OMatrix::<f64, D, D>::identity_generic(rows, cols);
    // Iterations in a row with H settled; a settled H whose A_k does not vanish is not the stabilising P.
    let mut settled = 0;
    for it in 1..=MAX_DOUBLING {
        let w = &id + &gk * &hk;
        let lu = w.lu();
        let x1 = lu.solve(&ak)?;
        let x2 = lu.solve(&gk)?;
        let a_next = &ak * &x1;
        let g_next = &gk + &ak * x2 * ak.transpose();
        let h_next = &hk + ak.tr_mul(&hk) * &x1;
        if !(all_finite(&a_next) & all_finite(&g_next) & all_finite(&h_next)) {
            return None;
        }
        let diff = (&h_next - &hk).norm();
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        let decay = ak.norm() / anorm;
        settled = if diff <= 1e-14 * hk.norm() { settled + 1 } else { 0 };
        if settled >= 1 && decay < 1e-6 || settled >= 4 {
            return Some((hk, it, decay));
        }
    }
    None
}

/// Smith's doubling for the Stein equation `X = Fᵀ X F + M` with `ρ(F) < 1`.
fn stein<D>(f: &OMatrix<f64, D, D>, m: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    D: Dim,
    DefaultAllocator: Allocator<D, D>,
{
    let (mut fk, mut x) = (f.clone(), m.clone());
    for _ in 0..MAX_DOUBLING {
        let x_next = &x + fk.tr_mul(&x) * &fk;
        let diff = (&x_next - &x).norm();
        x = x_next;
        fk = &fk * &fk;
        if !all_finite(&x) {
            return None;
        }
        if diff <= 1e-15 * x.norm().max(f64::MIN_POSITIVE) || fk.norm() == 0.0 {
            return Some((&x + x.transpose()) * 0.5);
        }
    }
    None
}

/// Newton–Hewer iteration from a stabilising gain `k0`.
fn newton<D, M>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    mut k: OMatrix<f64, M, D>,
) -> Option<(OMatrix<f64, D, D>, usize)>
where
    D: DimMin<D, Output = D>,
    M: DimMin<M, Output = M>,
    DefaultAllocator:
        Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<D> + Allocator<M>,
{
    let mut p_prev: Option<OMatrix<f64, D, D>> = None;
    for it in 1..=MAX_NEWTON {
        let f = a - b * &k;
        if eig::spectral_radius(&to_dyn(&f)).ok()? >= 1.0 {
            return None;
        }
        let m = q + k.transpose() * r * &k;
        let p = stein(&f, &m)?;
        let s = r + b.tr_mul(&(&p * b));
        k = Cholesky::new(s)?.solve(&b.tr_mul(&(&p * a)));
        if let Some(pp) = &p_prev {
            if (&p - pp).norm() <= 1e-13 * p.norm().max(f64::MIN_POSITIVE) {
                return Some((p, it));
            }
        }
        p_prev = Some(p);
    }
    None
}

fn no_solution(detail: String) -> Error {
    Error::Riccati { detail }
}

/// A solution from [`dare_generic`]: `P` (`D x D`), `K` (`M x D`), the relative residual and the iterations.
pub(crate) struct Solution<D: Dim, M: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<M, D>,
{
    pub p: OMatrix<f64, D, D>,
    pub k: OMatrix<f64, M, D>,
    pub residual: f64,
    pub iterations: usize,
}

/// [`dare`] on already validated (symmetrised) weights.
///
/// Single-input problems of order up to 8 (the `(n-1)`-state problems of `lqsmc`, the observer's dual) run
/// on stack-allocated fixed-size matrices; the rest on heap matrices. Both are [`dare_generic`], the same
/// arithmetic.
pub(crate) fn dare_unchecked(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DareSolution> {
    macro_rules! fixed {
        ($($n:literal),*) => {
            if b.ncols() == 1 {
                match a.nrows() {
                    $($n => {
                        let fix = |m: &DMatrix<f64>| SMatrix::<f64, $n, $n>::from_iterator(m.iter().cloned());
                        let b = SMatrix::<f64, $n, 1>::from_iterator(b.iter().cloned());
                        let r = SMatrix::<f64, 1, 1>::new(r[(0, 0)]);
                        return dare_generic(&fix(a), &b, &fix(q), &r).map(Into::into);
                    })*
                    _ => {}
                }
            }
        };
    }
    fixed!(1, 2, 3, 4, 5, 6, 7, 8);
    dare_generic(a, b, q, r).map(Into::into)
}

impl<D: Dim, M: Dim> From<Solution<D, M>> for DareSolution
where
    DefaultAllocator: Allocator<D, D> + Allocator<M, D>,
{
    fn from(s: Solution<D, M>) -> Self {
        DareSolution {
            p: to_dyn(&s.p),
            k: to_dyn(&s.k),
            residual: s.residual,
            iterations: s.iterations,
        }
    }
}

/// The solver of the module docs for `A` (`D x D`), `B` (`D x M`), validated symmetric `Q` and `R`, with `D`
/// and `M` fixed (`Const<N>`, stack matrices) or dynamic (`Dyn`).
pub(crate) fn dare_generic<D, M>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
) -> Result<Solution<D, M>>
where
    D: DimMin<D, Output = D>,
    M: DimMin<M, Output = M>,
    DefaultAllocator:
        Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<D> + Allocator<M>,
{
    let (nd, _) = a.shape_generic();
    let n = a.nrows();
    let chol = Cholesky::new(r.clone())
        .ok_or_else(|| Error::weight("R", "must be positive definite (Cholesky factorisation failed)"))?;
    // G = B R⁻¹ Bᵀ = Yᵀ Y with Y = L⁻¹ Bᵀ.
    let y = chol
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or_else(|| Error::weight("R", "must be positive definite (singular Cholesky factor)"))?;
    let g = y.tr_mul(&y);
    let mut iterations = 0;
    let mut candidate: Option<OMatrix<f64, D, D>> = None;
    if let Some((p, it, decay)) = doubling(a, &g, q) {
        iterations = it;
        if decay < 1e-6 {
            candidate = Some(p);
        }
    }
    if candidate.is_none() {
        // Stabilising gain of the regularised problem, then Newton–Hewer on the real one.
        let qreg = q + OMatrix::<f64, D, D>::identity_generic(nd, nd) * q.norm().max(1.0);
        let (preg, it, decay) = doubling(a, &g, &qreg).ok_or_else(|| {
            no_solution(
                "no stabilising solution: the doubling iteration diverged even with Q regularised, so (A, B) \
                 is not stabilisable"
                    .to_string(),
            )
        })?;
        iterations += it;
        if decay >= 1e-6 {
            return Err(no_solution(format!(
                "no stabilising solution: (A, B) is not stabilisable (the doubling iterate ‖A_k‖/‖A‖ = {decay:.3e} \
                 does not vanish even with Q regularised)"
            )));
        }
        let (k0, _, _) = gain_and_residual(a, b, &qreg, r, &preg)
            .ok_or_else(|| no_solution("R + BᵀPB is not positive definite".to_string()))?;
        let (p, it) = newton(a, b, q, r, k0).ok_or_else(|| {
            no_solution(
                "no stabilising solution: Newton's iteration did not converge to a stabilising P; (Q, A) probably \
                 has an unobservable mode on the unit circle"
                    .to_string(),
            )
        })?;
        iterations += it;
        candidate = Some(p);
    }
    let p = candidate.expect("set above");
    validate::finite_output("the Riccati solution P", p.iter())?;
    let (mut p, mut k, mut residual) = refine(a, b, q, r, p)
        .ok_or_else(|| no_solution("R + BᵀPB is not positive definite at the computed P".to_string()))?;
    if !(residual <= RESIDUAL_TOL) && b.ncols() == 1 {
        // Extreme cheap control (R below ~1e-13‖Q‖) can leave the doubling result too far off for its gain to
        // stabilise, so Newton has nowhere to start. A single input has a stabilising gain at hand, the
        // deadbeat one; Newton–Hewer from it converges monotonically to the stabilising solution.
        let zeros = vec![0.0; n];
        let b1 = DVector::from_iterator(n, b.iter().cloned());
        if let Ok(k0) = crate::design::acker::acker_unchecked(&to_dyn(a), &b1, &zeros) {
            let (md, _) = b.transpose().shape_generic();
            let k0 = OMatrix::<f64, M, D>::from_iterator_generic(md, nd, k0.iter().cloned());
            if k0.iter().all(|v| v.is_finite()) && eig::certify_stable(&(a - b * &k0)) {
                if let Some((p2, it)) = newton(a, b, q, r, k0) {
                    iterations += it;
                    if let Some((p2, k2, res2)) = refine(a, b, q, r, p2) {
                        if res2 < residual {
                            (p, k, residual) = (p2, k2, res2);
                        }
                    }
                }
            }
        }
    }
    validate::finite_output("the gain K", k.iter())?;
    if !(residual <= RESIDUAL_TOL) {
        return Err(no_solution(format!(
            "the computed solution has relative residual {residual:.3e} > {RESIDUAL_TOL:.0e}"
        )));
    }
    let closed = a - b * &k;
    if !eig::certify_stable(&closed) {
        let rho = eig::spectral_radius(&to_dyn(&closed))?;
        if !(rho < 1.0) {
            return Err(no_solution(format!(
                "no stabilising solution: the closed loop A - BK has spectral radius {rho:.12} >= 1"
            )));
        }
    }
    Ok(Solution {
        p,
        k,
        residual,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    #[test]
    fn scalar_unstable_with_zero_q_needs_newton() {
        // P = 4P - 4P²/(1+P) has roots 0 and 3; only P = 3 stabilises (A - BK = 0.5).
        let s = dare(&m(1, 1, &[2.0]), &m(1, 1, &[1.0]), &m(1, 1, &[0.0]), &m(1, 1, &[1.0])).unwrap();
        assert!((s.p[(0, 0)] - 3.0).abs() < 1e-12, "{}", s.p);
        assert!((s.k[(0, 0)] - 1.5).abs() < 1e-12);
    }

    #[test]
    fn double_integrator_residual_vanishes() {
        let a = m(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        let b = m(2, 1, &[0.005, 0.1]);
        let s = dare(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap();
        assert!(s.residual < 1e-13, "{}", s.residual);
        assert!(eig::spectral_radius(&(&a - &b * &s.k)).unwrap() < 1.0);
    }

    #[test]
    fn multi_input_seeded() {
        // Orders on either side of the fixed-size limit 8, single- and multi-input.
        let mut seed = 99u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in [1usize, 2, 3, 5, 8, 9] {
            for mm in [1usize, 2] {
                let a = DMatrix::from_fn(n, n, |_, _| 1.5 * rnd());
                let b = DMatrix::from_fn(n, mm, |_, _| rnd());
                let s = dare(&a, &b, &DMatrix::identity(n, n), &DMatrix::identity(mm, mm)).unwrap();
                assert!(s.residual < 1e-10, "n={n} m={mm}: {}", s.residual);
            }
        }
    }

    #[test]
    fn cheap_control_loses_no_accuracy() {
        // Regression: with R = 1e-12 the doubling alone left a relative residual of ~1e-5 (and raised); the
        // defect-correction Newton steps bring it back to round-off.
        let a = m(3, 3, &[0.3, 1.0, -0.2, 0.0, 0.9, 0.5, 0.4, -0.6, 0.7]);
        let b = m(3, 1, &[1.0, 0.5, -0.3]);
        for r in [1e-6, 1e-10, 1e-12, 1e-14, 1e-16] {
            let s = dare(&a, &b, &DMatrix::identity(3, 3), &m(1, 1, &[r])).unwrap();
            assert!(s.residual < 1e-13, "R = {r}: residual {}", s.residual);
        }
    }

    #[test]
    fn unstabilisable_is_an_error() {
        // The second mode (eigenvalue 2) is unreachable.
        let a = m(2, 2, &[0.5, 0.0, 0.0, 2.0]);
        let b = m(2, 1, &[1.0, 0.0]);
        let e = dare(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap_err();
        assert!(matches!(e, Error::Riccati { .. }), "{e}");
    }

    #[test]
    fn unit_circle_unobservable_mode_is_an_error() {
        // A rotation with Q = 0: the only candidate P = 0 leaves the loop on the unit circle.
        let a = m(2, 2, &[0.0, -1.0, 1.0, 0.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let e = dare(&a, &b, &DMatrix::zeros(2, 2), &m(1, 1, &[1.0])).unwrap_err();
        assert!(matches!(e, Error::Riccati { .. }), "{e}");
    }

    #[test]
    fn r_not_positive_definite_is_named() {
        let e = dare(&m(1, 1, &[0.5]), &m(1, 1, &[1.0]), &m(1, 1, &[1.0]), &m(1, 1, &[0.0])).unwrap_err();
        assert!(e.to_string().starts_with("R: must be positive definite"), "{e}");
    }
}
