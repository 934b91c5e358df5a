//! Controllability and the controller-canonical transform of Section 3.5.1.
//!
//! For a controllable single-input pair `(A, b)` with characteristic polynomial
//! `λⁿ + a_{n-1} λ^{n-1} + … + a₀`, the transform `T` satisfies
//!
//! ```text
//!                            ⎡  0        I_{n−1}        ⎤   ⎡A₁₁  A₁₂⎤
//! T⁻¹ b = e_n,   T⁻¹ A T = A_w = ⎣ −a₀   −a₁  ⋯  −a_{n−1} ⎦ = ⎣A₂₁  A₂₂⎦ ,
//! ```
//!
//! the companion matrix the appendix routines build as `Aw` (`T = ctrb(A,B) * inv(ctrb(Aw,Bw))`). Here `T` is
//! formed column by column from `A T = T A_w`, `T e_n = b`:
//!
//! ```text
//! t_n = b,    t_{j−1} = A t_j + a_{j−1} b    (j = n, …, 2),
//! ```
//!
//! which is `ctrb(A,B) · ctrb(Aw,Bw)⁻¹` without forming either inverse. Row vectors are mapped back to the
//! original coordinates, `G = [F | 1] T⁻¹`, by an LU solve with `Tᵀ`.
//!
//! Controllability is tested twice before `T` is trusted:
//! 1. the *staircase* test (Paige 1981): an orthogonal similarity brings `(A, b)` to `(H, β e₁)` with `H` upper
//!    Hessenberg; the pair is controllable iff every subdiagonal `h_{i+1,i}` is nonzero, and
//!    `min |h_{i+1,i}| / ‖A‖_F` measures how far it is from losing that (zeroing that entry is a perturbation
//!    of that size which makes the pair uncontrollable);
//! 2. the condition number `κ₁(T)`, which bounds how many digits the canonical-form computations keep.

use nalgebra::{DMatrix, DVector, Hessenberg, LU};

use crate::error::{Error, Result};
use crate::numeric;
use crate::poly;
use crate::validate;

/// Relative staircase measure below which `(A, b)` is treated as uncontrollable.
pub const STAIRCASE_TOL: f64 = 1e-13;
/// Condition number `κ₁(T)` above which the canonical transform is too ill-conditioned to trust.
pub const COND_T_TOL: f64 = 1e12;

/// Controllability matrix `[B, AB, …, A^{n-1}B]` (`n x n·m`).
pub fn ctrb(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = validate::square("A", a)?;
    let m = validate::with_rows("B", b, n, "A")?;
    let mut out = DMatrix::zeros(n, n * m);
    let mut blk = b.clone();
    for k in 0..n {
        out.view_mut((0, k * m), (n, m)).copy_from(&blk);
        if k + 1 < n {
            blk = a * &blk;
        }
    }
    Ok(out)
}

/// The staircase controllability measure of a single-input pair: `min_i |h_{i+1,i}| / ‖A‖_F` of the
/// controller-Hessenberg form `(Qᵀ A Q, Qᵀ b) = (H, β e₁)`. Zero means uncontrollable; for `n = 1` it is 1
/// when `b ≠ 0`. Also returns the Hessenberg matrix `H` (similar to `A`).
pub fn staircase(a: &DMatrix<f64>, b: &DVector<f64>) -> (f64, DMatrix<f64>) {
    let n = a.nrows();
    let (Some(eb), ea) = (numeric::exponent(b.amax()), numeric::exponent(a.amax())) else {
        return (0.0, a.clone());
    };
    if n == 1 {
        return (1.0, a.clone());
    }
    let Some(ea) = ea else {
        return (0.0, a.clone());
    };
    // The measure does not depend on the scales of A and b: compute it on A / 2^ea and b / 2^eb, of unit size
    // (exact), so that 1e-300·b is not taken for zero nor 1e300·A overflow; H is scaled back exactly.
    let (a, b) = (&numeric::ldexp(a, -ea), &numeric::ldexp(b, -eb));
    let bn = b.norm();
    let anorm = a.norm();
    // Householder reflector P = I - 2 v vᵀ / vᵀv with P b = ∓‖b‖ e₁.
    let mut v = b.clone();
    let alpha = if b[0] >= 0.0 { bn } else { -bn };
    v[0] += alpha;
    let vv = v.dot(&v);
    // A1 = P A P, applied as two rank-one updates.
    let mut a1 = a.clone();
    let w = a1.tr_mul(&v); // Aᵀ v
    a1 -= &v * (w.transpose() * (2.0 / vv)); // P A = A - 2 v (vᵀ A) / vᵀv
    let z = &a1 * &v;
    a1 -= (&z * v.transpose()) * (2.0 / vv); // (P A) P
    let h = if n > 2 { Hessenberg::new(a1).unpack_h() } else { a1 };
    let mut min_sub = f64::INFINITY;
    for i in 0..n - 1 {
        min_sub = min_sub.min(h[(i + 1, i)].abs());
    }
    (min_sub / anorm, numeric::ldexp(&h, ea))
}

/// Condition number in the 1-norm from a matrix and the LU factors of its transpose.
fn cond1(t: &DMatrix<f64>, lu_t: &LU<f64, nalgebra::Dyn, nalgebra::Dyn>) -> f64 {
    let n = t.nrows();
    let norm1 = |m: &DMatrix<f64>| (0..m.ncols()).map(|j| m.column(j).lp_norm(1)).fold(0.0, f64::max);
    match lu_t.solve(&DMatrix::identity(n, n)) {
        // (Tᵀ)⁻¹ = (T⁻¹)ᵀ, whose ∞-norm is the 1-norm of T⁻¹.
        Some(inv_t) => {
            let inf_norm = (0..n).map(|i| inv_t.row(i).lp_norm(1)).fold(0.0, f64::max);
            norm1(t) * inf_norm
        }
        None => f64::INFINITY,
    }
}

/// The controller-canonical form of a single-input pair.
#[derive(Clone, Debug)]
pub struct CanonicalForm {
    /// The transform: `x = T w`.
    pub t: DMatrix<f64>,
    /// `T⁻¹ A T`, the companion matrix `A_w`.
    pub aw: DMatrix<f64>,
    /// Characteristic polynomial of `A`, lowest degree first, leading 1 omitted.
    pub coeffs: Vec<f64>,
    /// `κ₁(T)`.
    pub cond: f64,
    /// The staircase measure of controllability.
    pub staircase: f64,
    lu_t: LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

/// Runs the staircase test; `observer` selects the wording for the dual pair `(Aᵀ, Cᵀ)`.
pub fn require_controllable(a: &DMatrix<f64>, b: &DVector<f64>, observer: bool) -> Result<(f64, DMatrix<f64>)> {
    let (mu, h) = staircase(a, b);
    if !(mu > STAIRCASE_TOL) {
        let test = match (b.amax() == 0.0, observer) {
            (true, true) => "‖C‖ (C is zero)",
            (true, false) => "‖B‖ (B is zero)",
            (false, true) => "the staircase measure min|h_{i+1,i}|/‖A‖_F of (Aᵀ, Cᵀ)",
            (false, false) => "the staircase measure min|h_{i+1,i}|/‖A‖_F",
        };
        return Err(Error::failed_test(observer, test, mu, STAIRCASE_TOL));
    }
    Ok((mu, h))
}

impl CanonicalForm {
    /// Computes the transform of Section 3.5.1 for a controllable pair `(A, b)`.
    ///
    /// # Errors
    /// Shape and finiteness errors naming `A` or `B`; [`Error::NotControllable`] when the staircase test or
    /// the condition of `T` fails.
    pub fn new(a: &DMatrix<f64>, b: &DVector<f64>) -> Result<Self> {
        let n = validate::square("A", a)?;
        validate::vec_len("B", b, n, "the order of A")?;
        let (mu, h) = require_controllable(a, b, false)?;
        let coeffs = poly::charpoly_hessenberg(&h);
        let mut t = DMatrix::zeros(n, n);
        t.set_column(n - 1, b);
        for j in (1..n).rev() {
            let col = a * t.column(j) + b * coeffs[j];
            t.set_column(j - 1, &col);
        }
        validate::finite_output("the canonical transform T", t.iter().chain(coeffs.iter()))?;
        let lu_t = LU::new(t.transpose());
        let cond = cond1(&t, &lu_t);
        if !(cond < COND_T_TOL) {
            // The columns t_j grow like ‖A‖^(n-j): a large κ₁(T) that equilibrating the columns removes comes
            // from the scale of A, not from nearly lost controllability (the staircase test passed).
            let d: Vec<f64> = (0..n).map(|j| t.column(j).amax()).collect();
            let te = DMatrix::from_fn(n, n, |i, j| t[(i, j)] / d[j]);
            let cond_eq = cond1(&te, &LU::new(te.transpose()));
            if cond_eq < COND_T_TOL {
                return Err(Error::Numerical {
                    detail: format!(
                        "(A, B) is controllable (staircase measure {mu:.3e}), but A is too badly scaled for the \
                         canonical transform: κ₁(T) = {cond:.3e}, of which the column scaling alone accounts for \
                         all but {cond_eq:.3e} (‖A‖_F = {:.3e}); rescale the states or the time unit",
                        a.norm()
                    ),
                });
            }
            return Err(Error::failed_test(
                false,
                "the condition number κ₁(T) of the canonical transform",
                cond,
                COND_T_TOL,
            ));
        }
        let mut aw = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            aw[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            aw[(n - 1, j)] = -coeffs[j];
        }
        Ok(CanonicalForm {
            t,
            aw,
            coeffs,
            cond,
            staircase: mu,
            lu_t,
        })
    }

    /// The order `n`.
    pub fn n(&self) -> usize {
        self.t.nrows()
    }

    /// `A₁₁`, the leading `(n-1) x (n-1)` block of `A_w` (ones on the superdiagonal).
    pub fn a11(&self) -> DMatrix<f64> {
        let m = self.n() - 1;
        self.aw.view((0, 0), (m, m)).into_owned()
    }

    /// `A₁₂`, the last column of `A_w` without its last entry (`e_{n-1}`).
    pub fn a12(&self) -> DVector<f64> {
        let m = self.n() - 1;
        self.aw.view((0, m), (m, 1)).column(0).into_owned()
    }

    /// Maps a row vector from canonical to original coordinates: returns `g` with `g T = w`, i.e. `g = w T⁻¹`.
    pub fn row_to_original(&self, w: &DVector<f64>) -> Result<DVector<f64>> {
        let mut g = w.clone();
        self.solve_in_place(&mut g)?;
        Ok(g)
    }

    /// Overwrites `w` with `w T⁻¹` (the LU solve with `Tᵀ`, in place).
    fn solve_in_place(&self, w: &mut DVector<f64>) -> Result<()> {
        if self.lu_t.solve_mut(w) {
            Ok(())
        } else {
            Err(Error::Numerical {
                detail: "the canonical transform T is singular".to_string(),
            })
        }
    }

    /// `[F | 1] T⁻¹` for `F` of length `n-1`: the surface whose canonical coordinates are normalised to
    /// `G T = [F | 1]`.
    pub fn surface_from_f(&self, f: &[f64]) -> Result<DVector<f64>> {
        let n = self.n();
        let mut w = DVector::zeros(n);
        w.rows_mut(0, n - 1).copy_from_slice(f);
        w[n - 1] = 1.0;
        self.solve_in_place(&mut w)?;
        Ok(w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testutil::thesis;

    #[test]
    fn defining_identities_hold() {
        let (a, b) = thesis();
        let c = CanonicalForm::new(&a, &b).unwrap();
        let n = 3;
        // T⁻¹ b = e_n  ⇔  b = T e_n
        assert!((c.t.column(n - 1) - &b).norm() < 1e-14);
        // T⁻¹ A T = Aw  ⇔  A T = T Aw
        assert!((&a * &c.t - &c.t * &c.aw).norm() < 1e-12 * a.norm() * c.t.norm());
        assert_eq!(c.a11(), DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]));
        assert_eq!(c.a12(), DVector::from_column_slice(&[0.0, 1.0]));
    }

    #[test]
    fn ctrb_stacks_krylov_blocks() {
        let (a, b) = thesis();
        let cx = ctrb(&a, &DMatrix::from_column_slice(3, 1, b.as_slice())).unwrap();
        assert_eq!(cx.column(1), (&a * &b).column(0));
        assert_eq!(cx.column(2), (&a * &a * &b).column(0));
    }

    #[test]
    fn uncontrollable_pair_is_rejected_by_staircase() {
        // A diagonal with a zero entry of b: the second mode is not reachable.
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.9]);
        let b = DVector::from_column_slice(&[1.0, 0.0]);
        match CanonicalForm::new(&a, &b).unwrap_err() {
            Error::NotControllable { detail } => {
                assert!(detail.starts_with("the staircase measure"), "{detail}");
                let measure: f64 = detail
                    .split(" = ")
                    .nth(1)
                    .unwrap()
                    .split(' ')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                assert!(measure < 1e-15, "{detail}");
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn near_uncontrollable_pair_is_rejected_by_conditioning() {
        // Two modes 1e-7 apart, both reachable: the staircase passes, T is hopelessly ill-conditioned.
        let a = DMatrix::from_row_slice(3, 3, &[0.5, 0.0, 0.0, 0.0, 0.5 + 1e-7, 0.0, 0.0, 0.0, 0.5 + 2e-7]);
        let b = DVector::from_column_slice(&[1.0, 1.0, 1.0]);
        let e = CanonicalForm::new(&a, &b).unwrap_err();
        assert!(matches!(e, Error::NotControllable { .. }), "{e}");
    }

    #[test]
    fn zero_b_is_named() {
        let (a, _) = thesis();
        let e = CanonicalForm::new(&a, &DVector::zeros(3)).unwrap_err();
        assert!(e.to_string().contains("B is zero"), "{e}");
    }
}
