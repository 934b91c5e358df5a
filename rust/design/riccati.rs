//! The discrete algebraic Riccati equation and the discrete LQ regulator.
//!
//! ```text
//! P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q,
//! ```
//!
//! solved for the *stabilising* `P` (every eigenvalue of `A - B K` inside the unit circle), with
//! `K = (R + BᵀPB)⁻¹ BᵀPA` and `u = -K x` (MATLAB's `dlqr` convention).
//!
//! **Method.** The structure-preserving doubling algorithm (SDA; Chu, Fan, Lin & Wang, *Structure-preserving
//! algorithms for periodic discrete-time algebraic Riccati equations*, Int. J. Control 77, 2004; Lin & Xu,
//! SIAM J. Matrix Anal. Appl. 28, 2006): with `A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`,
//!
//! ```text
//! W_k = I + G_k H_k,   A_{k+1} = A_k W_k⁻¹ A_k,   G_{k+1} = G_k + A_k W_k⁻¹ G_k A_kᵀ,
//! H_{k+1} = H_k + A_kᵀ H_k W_k⁻¹ A_k,
//! ```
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
use nalgebra::{Cholesky, Complex, Const, DMatrix, DefaultAllocator, Dim, DimMin, OMatrix, SMatrix};

use crate::eig;
use crate::error::{Error, Result};
use crate::numeric::{exponent, ldexp, pow2, stein};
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
    let q = weight("Q", q, n, "the order of A", Definiteness::Symmetric)?;
    let r = weight("R", r, m, "the number of columns of B", Definiteness::Positive)?;
    Ok((q, r))
}

/// What a weight must be besides symmetric.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Definiteness {
    /// Any symmetric matrix (the state weight of [`dare`]: indefinite `Q` is allowed).
    Symmetric,
    /// Positive semidefinite, within [`validate::PSD_TOL`] relative to its norm.
    Semidefinite,
    /// Positive definite: its Cholesky factorisation exists in floating point (condition numbers up to about
    /// `1/eps` pass; the solver never inverts it where that would lose the accuracy).
    Positive,
}

/// A symmetric weight of order `n`, checked for `kind`, returned symmetrised.
///
/// The checks run on the weight scaled by a power of two to unit size (exact), so that neither `1e300·Q` nor
/// `1e-300·Q` over- or underflows in them; eigenvalues in messages are of the weight as given.
pub(crate) fn weight(arg: &str, m: &DMatrix<f64>, n: usize, why: &str, kind: Definiteness) -> Result<DMatrix<f64>> {
    validate::exact(arg, m, n, n, why)?;
    let e = exponent(m.amax()).unwrap_or(0);
    let ms = validate::symmetrised(arg, &ldexp(m, -e))?;
    let lmin = |s: &DMatrix<f64>| {
        let ev = nalgebra::SymmetricEigen::try_new(s.clone(), f64::EPSILON, 10_000);
        ev.map(|ev| ev.eigenvalues.min()).unwrap_or(f64::NAN) * pow2(e / 2) * pow2(e - e / 2)
    };
    match kind {
        Definiteness::Symmetric => {}
        Definiteness::Semidefinite => {
            let shifted = &ms + DMatrix::identity(n, n) * (validate::PSD_TOL * ms.norm()).max(f64::MIN_POSITIVE);
            if Cholesky::new(shifted).is_none() {
                return Err(Error::weight(
                    arg,
                    format!(
                        "must be positive semidefinite, but its smallest eigenvalue is {:.6e}",
                        lmin(&ms)
                    ),
                ));
            }
        }
        Definiteness::Positive => {
            let ok = Cholesky::new(ms.clone()).is_some_and(|c| c.l().diagonal().iter().all(|d| *d > 0.0));
            if !ok {
                return Err(Error::weight(
                    arg,
                    format!(
                        "must be positive definite, but its smallest eigenvalue is {:.6e}",
                        lmin(&ms)
                    ),
                ));
            }
        }
    }
    Ok(ldexp(&ms, e))
}

/// Solves the DARE for its stabilising solution. See the module docs for the method.
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] when `Q` is not symmetric or `R` not symmetric positive definite;
/// [`Error::Riccati`] when no stabilising solution exists (`(A, B)` not stabilisable, naming the unreachable
/// mode, or a mode on the unit circle that the cost does not see); [`Error::Numerical`] when the data are so
/// badly scaled that the solution or its iteration overflows.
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
    let k = gain_solve(s, &bpa)?;
    let res = a.tr_mul(&pa) - p - a.tr_mul(&pb) * &k + q;
    let res = (&res + res.transpose()) * 0.5;
    let scale = p.norm().max(q.norm()).max(f64::MIN_POSITIVE);
    let rel = res.norm() / scale;
    Some((k, res, rel))
}

/// `S⁻¹ X` for the symmetric `S = R + BᵀPB`: by Cholesky when `S` is positive definite (always for `Q ⪰ 0`), by
/// LU otherwise (an indefinite `Q` can make it indefinite but invertible).
fn gain_solve<M, D>(s: OMatrix<f64, M, M>, x: &OMatrix<f64, M, D>) -> Option<OMatrix<f64, M, D>>
where
    M: DimMin<M, Output = M>,
    D: Dim,
    DefaultAllocator: Allocator<M, M> + Allocator<M, D> + Allocator<M>,
{
    match Cholesky::new(s.clone()) {
        Some(c) => Some(c.solve(x)),
        None => s.lu().solve(x),
    }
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
    // Iterations in a row with H settled.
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
        // A settled H is the stabilising P once A_k ~ (A - BK)^(2^k) has vanished; that can take long after H
        // settles (a loop near the unit circle, or a non-normal one whose powers first grow), so a settled H
        // whose A_k does not vanish is kept iterating; if it never does, it is not the stabilising P.
        if settled >= 1 && decay < 1e-6 {
            return Some((hk, it, decay));
        }
    }
    None
}

/// Whether `ρ(F) < 1`: the cheap certificate first, the eigenvalues when it does not decide.
fn is_stable<D: Dim>(f: &OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    eig::certify_stable(f) || eig::spectral_radius(&to_dyn(f)).is_ok_and(|rho| rho < 1.0)
}

/// Newton–Hewer iteration (Hewer, IEEE TAC 16, 1971) from a stabilising gain `k`: with `F = A - B K`, solve the
/// Stein equation `P = Fᵀ P F + Q + Kᵀ R K`, then `K ← (R + BᵀPB)⁻¹ BᵀPA`. For `Q ⪰ 0` every gain stays
/// stabilising and `P` decreases monotonically to the stabilising solution, quadratically at the end, however
/// cheap the control or ill-conditioned `R` (nothing here inverts `R`). Returns the iterate with the smallest
/// residual, `(P, K(P), relative residual, iterations)`, or `None` if no iterate was stabilising.
fn newton<D, M>(
    a: &OMatrix<f64, D, D>,
    b: &OMatrix<f64, D, M>,
    q: &OMatrix<f64, D, D>,
    r: &OMatrix<f64, M, M>,
    mut k: OMatrix<f64, M, D>,
) -> Option<(Refined<D, M>, usize)>
where
    D: DimMin<D, Output = D>,
    M: DimMin<M, Output = M>,
    DefaultAllocator:
        Allocator<D, D> + Allocator<D, M> + Allocator<M, D> + Allocator<M, M> + Allocator<D> + Allocator<M>,
{
    let mut best: Option<Refined<D, M>> = None;
    let mut p_prev: Option<OMatrix<f64, D, D>> = None;
    let mut stalled = 0;
    let mut its = 0;
    for it in 1..=MAX_NEWTON {
        its = it;
        let f = a - b * &k;
        if !is_stable(&f) {
            break;
        }
        let m = q + k.transpose() * r * &k;
        let Some(p) = stein(&f, &m) else { break };
        let Some((k_new, _, rel)) = gain_and_residual(a, b, q, r, &p) else {
            break;
        };
        let improved = best.as_ref().is_none_or(|(_, _, r0)| rel < *r0);
        let settled = p_prev
            .as_ref()
            .is_some_and(|pp| (&p - pp).norm() <= 1e-15 * p.norm().max(f64::MIN_POSITIVE));
        stalled = if improved { 0 } else { stalled + 1 };
        p_prev = Some(p.clone());
        k = k_new.clone();
        if improved {
            best = Some((p, k_new, rel));
        }
        if settled || rel <= REFINE_BELOW * 1e-2 || stalled >= 3 {
            break;
        }
    }
    best.map(|b| (b, its))
}

/// `σ_min(M) / ‖M‖_F` for a complex matrix `M = X + iY` (zero for a zero matrix), from the real SVD of
/// `[[X, -Y], [Y, X]]`, whose singular values are those of `M`, each twice.
fn relative_smin(m: &DMatrix<Complex<f64>>) -> f64 {
    let (r, c) = m.shape();
    let mut e = DMatrix::<f64>::zeros(2 * r, 2 * c);
    for i in 0..r {
        for j in 0..c {
            let z = m[(i, j)];
            e[(i, j)] = z.re;
            e[(i + r, j + c)] = z.re;
            e[(i, j + c)] = -z.im;
            e[(i + r, j)] = z.im;
        }
    }
    let nrm = e.norm();
    if nrm == 0.0 || !nrm.is_finite() {
        return 0.0;
    }
    let sv = match e.try_svd(false, false, f64::EPSILON, 10_000) {
        Some(svd) => svd.singular_values,
        None => return 0.0,
    };
    sv.iter().cloned().fold(f64::INFINITY, f64::min) * std::f64::consts::SQRT_2 / nrm
}

/// Relative PBH measure below which a mode counts as unreachable (or unseen) in a diagnosis.
const PBH_TOL: f64 = 1e-10;

/// Why no stabilising solution was found, measured: an unreachable mode `|λ| ≥ 1` of `(A, B)` (PBH:
/// `σ_min([A - λI, B])`), for `Q ⪰ 0` a mode on the unit circle unseen by `Q` (`σ_min([A - λI; Q])`), else the
/// closed loop the iteration reached; an iteration that `overflow`ed on a pair with neither defect is reported
/// as bad scaling. Each block of a PBH matrix is scaled to unit size first, so the measures do not depend on
/// the scales of `A`, `B` and `Q`.
fn diagnose(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, reached: Option<f64>, overflow: bool) -> Error {
    let n = a.nrows();
    let ev = match eig::eigenvalues(a) {
        Ok(ev) => ev,
        Err(e) => return e,
    };
    let c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let unit = |m: DMatrix<Complex<f64>>| {
        let s = m.iter().fold(0.0f64, |s, z| s.max(z.norm()));
        if s > 0.0 {
            m.map(|z| z / s)
        } else {
            m
        }
    };
    let (ac, bc, qc) = (c(a), unit(c(b)), unit(c(q)));
    let id = DMatrix::<Complex<f64>>::identity(n, n);
    let fmt = |z: &Complex<f64>| {
        if z.im == 0.0 {
            format!("{:.6e}", z.re)
        } else {
            format!(
                "{:.6e} {} {:.6e}i",
                z.re,
                if z.im < 0.0 { "-" } else { "+" },
                z.im.abs()
            )
        }
    };
    for z in ev.iter().filter(|z| z.norm() >= 1.0 - 1e-10) {
        let shifted = &ac - &id * *z;
        let mut pbh = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
        pbh.view_mut((0, 0), (n, n)).copy_from(&unit(shifted));
        pbh.view_mut((0, n), (n, b.ncols())).copy_from(&bc);
        let mu = relative_smin(&pbh);
        if mu < PBH_TOL {
            return no_solution(format!(
                "no stabilising solution: (A, B) is not stabilisable, the mode λ = {} (|λ| = {:.6e}) is \
                 unreachable (σ_min([A - λI, B]) / ‖[A - λI, B]‖_F = {mu:.3e} < {PBH_TOL:.0e})",
                fmt(z),
                z.norm()
            ));
        }
    }
    let q_psd = nalgebra::SymmetricEigen::try_new(q.clone(), f64::EPSILON, 10_000)
        .is_some_and(|e| e.eigenvalues.min() >= -validate::PSD_TOL * q.norm());
    if q_psd {
        for z in ev.iter().filter(|z| (z.norm() - 1.0).abs() < 1e-6) {
            let mut pbh = DMatrix::<Complex<f64>>::zeros(2 * n, n);
            pbh.view_mut((0, 0), (n, n)).copy_from(&unit(&ac - &id * *z));
            pbh.view_mut((n, 0), (n, n)).copy_from(&qc);
            let mu = relative_smin(&pbh);
            if mu < 1e-8 {
                return no_solution(format!(
                    "no stabilising solution: the mode λ = {} of A on the unit circle is not seen by Q \
                     (σ_min([A - λI; Q]) / ‖[A - λI; Q]‖_F = {mu:.3e}), so no feedback that is optimal for this \
                     cost moves it",
                    fmt(z)
                ));
            }
        }
    }
    if overflow {
        return Error::Numerical {
            detail: format!(
                "the Riccati iteration overflowed although (A, B) has no unreachable unstable mode: the data are \
                 too badly scaled (‖A‖_F = {:.3e}, ‖B‖_F = {:.3e}, ‖Q‖_F = {:.3e}); rescale the states, inputs or \
                 time",
                a.norm(),
                b.norm(),
                q.norm()
            ),
        };
    }
    no_solution(match reached {
        Some(rho) => format!(
            "no stabilising solution: (A, B) is stabilisable, but the iteration from a stabilising gain ended \
             with the closed loop at spectral radius {rho:.12} (the symplectic pencil has eigenvalues on or \
             numerically at the unit circle)"
        ),
        None => "no stabilising solution: (A, B) is stabilisable, but Newton's iteration from a stabilising gain \
                 lost stability at its first step (the symplectic pencil has eigenvalues on or numerically at the \
                 unit circle, or Q is so indefinite that R + BᵀPB is singular)"
            .to_string(),
    })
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
///
/// The equation is first scaled exactly: `B ← B/2^b` and `R ← R/4^b` leave `P` unchanged and divide `K` by
/// `2^b`; then `Q ← Q/2^s`, `R ← R/2^s` divide `P` by `2^s`. With `2^b ≈ ‖B‖` and `2^s ≈ max(‖Q‖, ‖R‖/4^b)` the
/// scaled problem has unit-sized data, so `c·Q`, `c·R`, `c·B` give the same answer (exactly, for powers of two)
/// from `c = 1e-300` to `1e300`, and problems the scaling does not change are computed unscaled, bit for bit.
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
    let eb = exponent(b.amax()).unwrap_or(0);
    let er = exponent(r.amax()).ok_or_else(|| Error::weight("R", "must be positive definite, but it is zero"))?;
    let es = match exponent(q.amax()) {
        Some(eq) => eq.max(er - 2 * eb),
        None => er - 2 * eb,
    };
    let (bs, qs, rs) = (ldexp(b, -eb), ldexp(q, -es), ldexp(r, -2 * eb - es));
    let top = rs.amax().max(qs.amax());
    if !(1.0..4.0).contains(&top) || !all_finite(&rs) {
        return Err(Error::Numerical {
            detail: format!(
                "the Riccati equation is too badly scaled to solve in floating point: ‖R‖ / ‖B‖² = 2^{} and ‖Q‖ \
                 = {:.3e} (rescale the inputs or the states)",
                er - 2 * eb,
                q.amax()
            ),
        });
    }
    let s = dare_scaled(a, &bs, &qs, &rs)?;
    let p = ldexp(&s.p, es);
    let k = ldexp(&s.k, -eb);
    validate::finite_output("the Riccati solution P", p.iter())?;
    validate::finite_output("the gain K", k.iter())?;
    Ok(Solution { p, k, ..s })
}

/// Whether `ρ(F) < 1 - margin`: by the norms of `F^(2^j)` (`ρ ≤ ‖F^(2^j)‖^(2^-j)`, a few products and
/// conclusive for the loops a well-posed design gives), else by the eigenvalues.
fn stable_with_margin<D: Dim>(f: &OMatrix<f64, D, D>, margin: f64) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut p = f.clone();
    // ‖F^(2^j)‖ < (1 - margin)^(2^j) proves ρ(F) < 1 - margin.
    let mut bound = 1.0 - margin;
    for _ in 0..=40 {
        let nrm = p.norm();
        if nrm < bound {
            return true;
        }
        if !(nrm < 1e150) || bound == 0.0 {
            break;
        }
        p = &p * &p;
        bound *= bound;
    }
    eig::spectral_radius(&to_dyn(f)).is_ok_and(|rho| rho < 1.0 - margin)
}

/// Accepts `(P, K)` with relative residual `res`: small (`res <=` [`RESIDUAL_TOL`]) and stabilising with a
/// margin, `ρ(A - BK) < 1 - 100·res`, so that the residual cannot hide a loop on the unit circle (an iteration
/// that creeps towards a solution that does not exist leaves a residual of the size of its distance to it).
fn accept<D, M>(a: &OMatrix<f64, D, D>, b: &OMatrix<f64, D, M>, k: &OMatrix<f64, M, D>, res: f64) -> bool
where
    D: Dim,
    M: Dim,
    DefaultAllocator: Allocator<D, D> + Allocator<D, M> + Allocator<M, D>,
{
    res <= RESIDUAL_TOL && all_finite(&(a - b * k)) && stable_with_margin(&(a - b * k), 100.0 * res)
}

/// The solver on scaled data (see [`dare_generic`]).
fn dare_scaled<D, M>(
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
    let (md, _) = r.shape_generic();
    let chol = Cholesky::new(r.clone())
        .ok_or_else(|| Error::weight("R", "must be positive definite (Cholesky factorisation failed)"))?;
    // G = B R⁻¹ Bᵀ = Yᵀ Y with Y = L⁻¹ Bᵀ.
    let y = chol
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or_else(|| Error::weight("R", "must be positive definite (singular Cholesky factor)"))?;
    let g = y.tr_mul(&y);
    let mut iterations = 0;
    // Stage 1: doubling, refined by Newton steps in defect-correction form.
    if let Some((p, it, decay)) = doubling(a, &g, q) {
        iterations = it;
        if decay < 1e-6 && all_finite(&p) {
            if let Some((p, k, residual)) = refine(a, b, q, r, p) {
                if accept(a, b, &k, residual) {
                    return Ok(Solution {
                        p,
                        k,
                        residual,
                        iterations,
                    });
                }
            }
        }
    }
    // Stage 2: Newton–Hewer from the gain of the auxiliary problem (A, B, I, I), which has a stabilising
    // solution exactly when (A, B) is stabilisable (its cost sees every mode). It covers what doubling cannot:
    // a stabilising solution beside other solutions (undetectable modes of (Q, A) off the unit circle),
    // indefinite Q, cheap control and ill-conditioned R (G = B R⁻¹ Bᵀ huge), loops near the unit circle.
    let id = OMatrix::<f64, D, D>::identity_generic(nd, nd);
    let rid = OMatrix::<f64, M, M>::identity_generic(md, md);
    let aux = doubling(a, &(b * b.transpose()), &id);
    let overflow = aux.is_none();
    let k0 = aux
        .filter(|(_, _, decay)| *decay < 1e-6)
        .and_then(|(p0, it, _)| {
            iterations += it;
            gain_and_residual(a, b, &id, &rid, &p0).map(|g| g.0)
        })
        .filter(|k0| k0.iter().all(|v| v.is_finite()) && is_stable(&(a - b * k0)));
    let fail = |reached: Option<f64>, overflow: bool| diagnose(&to_dyn(a), &to_dyn(b), &to_dyn(q), reached, overflow);
    let Some(k0) = k0 else {
        return Err(fail(None, overflow));
    };
    let Some(((p, k, res), it)) = newton(a, b, q, r, k0) else {
        return Err(fail(None, false));
    };
    iterations += it;
    let (p, k, residual) = match refine(a, b, q, r, p.clone()) {
        Some((p2, k2, r2)) if r2 < res => (p2, k2, r2),
        _ => (p, k, res),
    };
    if accept(a, b, &k, residual) {
        return Ok(Solution {
            p,
            k,
            residual,
            iterations,
        });
    }
    let rho = eig::spectral_radius(&to_dyn(&(a - b * &k))).ok();
    if rho.is_some_and(|rho| rho < 1.0 - 100.0 * residual) {
        return Err(no_solution(format!(
            "the computed solution has relative residual {residual:.3e} > {RESIDUAL_TOL:.0e}"
        )));
    }
    Err(fail(rho, false))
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

    /// Residual `‖AᵀPA - P - AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q‖_F / max(‖P‖_F, ‖Q‖_F)` recomputed from scratch, and
    /// `ρ(A - BK)`.
    fn check(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, s: &DareSolution) -> (f64, f64) {
        let p = &s.p;
        let bpa = b.transpose() * p * a;
        let k = (r + b.transpose() * p * b).lu().solve(&bpa).unwrap();
        let res = a.transpose() * p * a - p - a.transpose() * p * b * &k + q;
        let rho = eig::spectral_radius(&(a - b * &s.k)).unwrap();
        (res.norm() / p.norm().max(q.norm()), rho)
    }

    #[test]
    fn indefinite_q_python_control_cases() {
        // python-control's mateqn_test.py::test_dare, both with indefinite Q (det Q = -1).
        let cases = [
            (
                m(2, 2, &[-0.6, 0.0, -0.1, -0.4]),
                m(2, 2, &[2.0, 1.0, 0.0, 1.0]),
                m(2, 2, &[2.0, 1.0, 1.0, 0.0]),
                DMatrix::identity(2, 2),
            ),
            (
                m(2, 2, &[1.0, 0.0, -1.0, 1.0]),
                m(2, 1, &[1.0, 0.0]),
                m(2, 2, &[0.0, 1.0, 1.0, 1.0]),
                m(1, 1, &[2.0]),
            ),
        ];
        for (a, b, q, r) in cases {
            let s = dare(&a, &b, &q, &r).unwrap();
            let (res, rho) = check(&a, &b, &q, &r, &s);
            assert!(res < 1e-14 && rho < 1.0, "residual {res:e}, ρ = {rho}");
        }
    }

    #[test]
    fn barely_unstable_scalar_with_zero_q() {
        // P = a²P - a²P²/(1 + P) with a = 1 + δ: P = a² - 1, K = aP/(1 + P) and A - BK = 1/a. Was refused as
        // "an unobservable mode on the unit circle".
        for delta in [1e-4, 1e-8, 1e-11] {
            let a = 1.0 + delta;
            let s = dare(&m(1, 1, &[a]), &m(1, 1, &[1.0]), &m(1, 1, &[0.0]), &m(1, 1, &[1.0])).unwrap();
            let p = (a - 1.0) * (a + 1.0);
            assert!(
                (s.p[(0, 0)] - p).abs() < 1e-14 * p / delta,
                "δ = {delta}: P = {} vs {p}",
                s.p[(0, 0)]
            );
            assert!((a - s.k[(0, 0)] - 1.0 / a).abs() < 1e-15, "δ = {delta}");
        }
        // And barely stable: P = 0 is the stabilising solution.
        let s = dare(
            &m(1, 1, &[1.0 - 1e-8]),
            &m(1, 1, &[1.0]),
            &m(1, 1, &[0.0]),
            &m(1, 1, &[1.0]),
        )
        .unwrap();
        assert_eq!(s.p[(0, 0)], 0.0);
    }

    #[test]
    fn r_with_condition_number_near_1e17() {
        let a = m(3, 3, &[0.3, 1.0, -0.2, 0.0, 0.9, 0.5, 0.4, -0.6, 1.1]);
        let b = m(3, 2, &[1.0, 0.0, 0.5, 1.0, -0.3, 0.2]);
        // λ_min ≈ 1e-17, λ_max ≈ 1, exactly representable and positive definite.
        for r in [
            m(2, 2, &[1.0, 0.0, 0.0, 1e-17]),
            m(2, 2, &[1.0, 1e-9, 1e-9, 1.1e-17]),
            m(2, 2, &[1e-17, 0.0, 0.0, 1.0]),
        ] {
            let s = dare(&a, &b, &DMatrix::identity(3, 3), &r).unwrap();
            let (res, rho) = check(&a, &b, &DMatrix::identity(3, 3), &r, &s);
            assert!(res < 1e-12 && rho < 1.0, "R = {r}: residual {res:e}, ρ = {rho}");
        }
    }

    #[test]
    fn multi_input_cheap_control() {
        let mut seed = 5u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in [2usize, 3, 5, 8, 9] {
            for mm in [2usize, 3] {
                let a = DMatrix::from_fn(n, n, |_, _| 1.2 * rnd());
                let b = DMatrix::from_fn(n, mm, |_, _| rnd());
                let q = DMatrix::identity(n, n) * 3.0;
                for rr in [1e-14, 1e-15, 1e-16, 1e-17] {
                    let r = DMatrix::identity(mm, mm) * (rr * 3.0);
                    let s = dare(&a, &b, &q, &r).unwrap_or_else(|e| panic!("n={n} m={mm} R={rr}: {e}"));
                    let (res, rho) = check(&a, &b, &q, &r, &s);
                    assert!(
                        res < 1e-10 && rho < 1.0,
                        "n={n} m={mm} R={rr}: residual {res:e}, ρ = {rho}"
                    );
                }
            }
        }
    }

    #[test]
    fn scale_invariance_of_p_and_k() {
        // P(A, cB, Q, c²R) = P and K = K/c; P(A, B, cQ, cR) = cP; exact for powers of two, to rounding otherwise.
        let a = m(3, 3, &[0.3, 1.0, -0.2, 0.0, 0.9, 0.5, 0.4, -0.6, 1.1]);
        let b = m(3, 1, &[1.0, 0.5, -0.3]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[1.0, 2.0, 0.5]));
        let r = m(1, 1, &[0.7]);
        let s0 = dare(&a, &b, &q, &r).unwrap();
        for c in [1e-300, 1e-170, 3e-50, 1.0 / 3.0, 7.0, 1e100, 1e150] {
            let s = dare(&a, &b, &(&q * c), &(&r * c)).unwrap_or_else(|e| panic!("c = {c}: {e}"));
            assert!((&s.p / c - &s0.p).norm() < 1e-13 * s0.p.norm(), "c = {c}");
            assert!((&s.k - &s0.k).norm() < 1e-13 * s0.k.norm(), "c = {c}");
        }
        for c in [1e-150, 1e-100, 1e-3, 1e100, 1e150] {
            let s = dare(&a, &(&b * c), &q, &(&r * (c * c))).unwrap_or_else(|e| panic!("c = {c}: {e}"));
            assert!((&s.p - &s0.p).norm() < 1e-13 * s0.p.norm(), "c = {c}");
        }
        let s = dare(&a, &(&b * 0.25), &(&q * 1024.0), &(&r * 1024.0 / 16.0)).unwrap();
        assert_eq!(s.p, &s0.p * 1024.0);
        assert_eq!(s.k, &s0.k * 4.0);
    }

    #[test]
    fn unstabilisable_names_the_mode_and_overflow_is_not_called_unstabilisable() {
        let a = m(2, 2, &[0.5, 0.0, 0.0, 2.0]);
        let b = m(2, 1, &[1.0, 0.0]);
        let e = dare(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap_err();
        assert!(
            e.to_string().contains("not stabilisable, the mode λ = 2.000000e0"),
            "{e}"
        );
        // A controllable pair whose solution does not fit in a double.
        let a = m(2, 2, &[0.5e200, 1e200, 0.0, 2e200]);
        let b = m(2, 1, &[0.0, 1.0]);
        let e = dare(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap_err();
        assert!(
            matches!(e, Error::Numerical { .. }) && !e.to_string().contains("stabilisable"),
            "{e}"
        );
    }

    #[test]
    fn unit_circle_modes_unseen_by_q_are_refused_with_the_mode() {
        // A rotation, a double integrator and a Jordan block at -1, each with Q = 0: every candidate P leaves
        // a mode on the unit circle.
        for (a, b) in [
            (m(2, 2, &[0.0, -1.0, 1.0, 0.0]), m(2, 1, &[0.0, 1.0])),
            (m(2, 2, &[1.0, 1.0, 0.0, 1.0]), m(2, 1, &[0.0, 1.0])),
            (m(2, 2, &[-1.0, 1.0, 0.0, -1.0]), m(2, 1, &[0.0, 1.0])),
        ] {
            let e = dare(&a, &b, &DMatrix::zeros(2, 2), &m(1, 1, &[1.0])).unwrap_err();
            assert!(e.to_string().contains("unit circle"), "{a}: {e}");
        }
    }
}
