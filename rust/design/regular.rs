//! The orthogonal regular form of a pair `(A, B)` with `m ≥ 1` inputs (Utkin & Young 1978; Edwards & Spurgeon,
//! *Sliding Mode Control*, 1998, §4.2 for the continuous case).
//!
//! A Householder QR factorisation `B = Q [R; 0]` gives the orthogonal `T_r` (the rows of `Qᵀ` with its first `m`
//! moved to the end) with
//!
//! ```text
//!           ⎡ 0  ⎤                  ⎡A₁₁  A₁₂⎤
//! T_r B  =  ⎣ B₂ ⎦,    T_r A T_rᵀ =  ⎣A₂₁  A₂₂⎦,     B₂ = R (m x m, upper triangular, nonsingular),
//! ```
//!
//! `A₁₁` of order `n - m`. A surface `s = G x` is written `G = S T_r`, `S = [S₁ S₂]`; on `s = 0` the coordinates
//! `z = T_r x` obey `z₂ = -M z₁` with `M = S₂⁻¹ S₁`, so the sliding motion is
//!
//! ```text
//! z₁(k+1) = (A₁₁ - A₁₂ M) z₁(k),
//! ```
//!
//! a state-feedback problem on `(A₁₁, A₁₂)` with `m` "inputs" `z₂`. The normalisation `G B = S₂ B₂ = I_m` fixes
//! `S₂ = B₂⁻¹`, so `G = B₂⁻¹ [M  I] T_r`. For one input this is the surface `[F 1] T⁻¹` of the canonical route
//! (both are normalised to `G B = 1` and both place the same sliding poles), computed without the
//! controllability matrix, whose condition number grows like `‖A‖ⁿ`: `T_r` is orthogonal (condition 1).
//!
//! **Controllability.** `(A, B)` is controllable iff `(A₁₁, A₁₂)` is (a left eigenvector `w` of `A₁₁` with
//! `wᵀ A₁₂ = 0` is, as `v = T_rᵀ [w; 0]`, a left eigenvector of `A` with `vᵀ B = 0`). The test is the PBH rank
//! test at each eigenvalue `λ` of `A₁₁`: `σ_min([A₁₁ - λI, A₁₂]) / ‖A‖_F`; a failure names the eigenvalue and
//! its left eigenvector `v` in the original coordinates. For one input the staircase measure of the canonical
//! route is reported with it, so both routes name the same test.

use nalgebra::{Complex, DMatrix, DVector, QR, SVD};

use crate::design::canonical;
use crate::design::riccati;
use crate::eig;
use crate::error::{Error, Result};
use crate::validate;

/// Relative PBH measure `σ_min([A₁₁ - λI, A₁₂]) / ‖A‖_F` below which a mode counts as unreachable.
pub const PBH_TOL: f64 = 1e-13;
/// `σ_min(B) / σ_max(B)` at or below which `B` counts as rank deficient (times `max(n, m)`).
pub const RANK_TOL: f64 = f64::EPSILON;

/// The orthogonal regular form of `(A, B)`.
#[derive(Clone, Debug)]
pub struct RegularForm {
    /// The orthogonal transform: `z = T_r x`, `T_r B = [0; B₂]`.
    pub tr: DMatrix<f64>,
    /// `T_r A T_rᵀ`.
    pub az: DMatrix<f64>,
    /// `B₂` (`m x m`, upper triangular).
    pub b2: DMatrix<f64>,
    /// Number of inputs.
    pub m: usize,
    /// `κ₂(B) = σ_max(B) / σ_min(B)` (also `κ₂(B₂)`).
    pub cond_b: f64,
    /// The smallest PBH measure over the eigenvalues of `A₁₁` (1 when `m = n`).
    pub pbh: f64,
}

/// Validates `A` (`n x n`) and `B` (`n x m`, `1 ≤ m ≤ n`), both finite; returns `(n, m)`.
pub fn validate_inputs(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(usize, usize)> {
    let n = validate::square("A", a)?;
    let m = validate::with_rows("B", b, n, "A")?;
    if m > n {
        return Err(Error::shape(
            "B",
            format!("has m = {m} columns (inputs), more than the n = {n} states; at most n inputs can be independent"),
        ));
    }
    Ok((n, m))
}

/// Which pair a controllability failure is reported for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pair {
    /// `(A, B)`, a surface design.
    Control,
    /// `(Aᵀ, Cᵀ)`, the dual of an observer design.
    Observer,
}

fn fmt_vec(v: &[Complex<f64>]) -> String {
    let real = v.iter().all(|z| z.im.abs() <= 1e-12 * z.norm().max(1e-300));
    let parts: Vec<String> = v
        .iter()
        .map(|z| {
            if real {
                format!("{:.4}", z.re)
            } else {
                format!("{:.4}{:+.4}i", z.re, z.im)
            }
        })
        .collect();
    format!("[{}]", parts.join(", "))
}

fn fmt_c(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!("{:.6}{:+.6}i", z.re, z.im)
    }
}

impl RegularForm {
    /// Computes the regular form; `B` must have full column rank and `(A, B)` must be controllable.
    ///
    /// # Errors
    /// Shapes and finiteness naming `A` or `B`; [`Error::Parameter`] naming `B` with its rank when its columns
    /// are dependent; [`Error::NotControllable`] naming the unreachable mode and its left eigenvector.
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Self> {
        Self::with_pair(a, b, Pair::Control)
    }

    /// [`RegularForm::new`] with the wording of `pair` in errors (`B` is `Cᵀ` for [`Pair::Observer`]).
    pub fn with_pair(a: &DMatrix<f64>, b: &DMatrix<f64>, pair: Pair) -> Result<Self> {
        let (n, m) = validate_inputs(a, b)?;
        let bname = if pair == Pair::Control { "B" } else { "C" };
        let Some(eb) = riccati::exponent(b.amax()) else {
            return Err(uncontrollable(
                pair,
                format!("‖{bname}‖ ({bname} is zero) = 0.000e0 fails the tolerance {PBH_TOL:.3e}"),
            ));
        };
        // Scale B by a power of two (exact): the transform depends only on the range of B.
        let bs = riccati::ldexp(b, -eb);
        validate::finite_output("B scaled to unit size", bs.iter())?;
        let sv = bs.clone().singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        let tol = RANK_TOL * n.max(m) as f64 * smax;
        if !(smin > tol) {
            let rank = sv.iter().filter(|s| **s > tol).count();
            let what = if pair == Pair::Control {
                "columns (inputs)"
            } else {
                "rows (outputs)"
            };
            return Err(Error::parameter(
                bname,
                format!(
                    "has rank {rank} < {m}: its {m} {what} are linearly dependent (σ_min/σ_max = {:.3e}); each must \
                     act in a direction of its own, so drop or combine the dependent ones",
                    smin / smax
                ),
            ));
        }
        let qr = QR::new(bs.clone());
        let mut qt = DMatrix::<f64>::identity(n, n);
        qr.q_tr_mul(&mut qt);
        let mut tr = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            let src = (i + m) % n; // rows m..n of Qᵀ first, then rows 0..m
            tr.set_row(i, &qt.row(src));
        }
        let r = &qt * &bs;
        // R is upper triangular: its entries below the diagonal are rounding, set to zero.
        let b2 = riccati::ldexp(&r.view((0, 0), (m, m)).into_owned(), eb).upper_triangle();
        let az = &tr * a * tr.transpose();
        let az = DMatrix::from_fn(n, n, |i, j| az[(i, j)]);
        validate::finite_output("the regular form T_r A T_rᵀ", az.iter())?;
        let mut form = RegularForm {
            tr,
            az,
            b2,
            m,
            cond_b: smax / smin,
            pbh: 1.0,
        };
        if m < n {
            form.pbh = form.require_controllable(a, b, pair)?;
        }
        Ok(form)
    }

    /// The order `n`.
    pub fn n(&self) -> usize {
        self.tr.nrows()
    }

    /// `A₁₁` (`(n-m) x (n-m)`).
    pub fn a11(&self) -> DMatrix<f64> {
        let k = self.n() - self.m;
        self.az.view((0, 0), (k, k)).into_owned()
    }

    /// `A₁₂` (`(n-m) x m`).
    pub fn a12(&self) -> DMatrix<f64> {
        let k = self.n() - self.m;
        self.az.view((0, k), (k, self.m)).into_owned()
    }

    /// `T_r Q T_rᵀ`, symmetrised.
    pub fn to_z(&self, q: &DMatrix<f64>) -> DMatrix<f64> {
        let qz = &self.tr * q * self.tr.transpose();
        (&qz + qz.transpose()) * 0.5
    }

    /// The surface `G = B₂⁻¹ [M  I] T_r` (`m x n`) for the sliding gain `M` (`m x (n-m)`), so that `G B = I`.
    pub fn surface_from_m(&self, mgain: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let (n, m) = (self.n(), self.m);
        let mut s = DMatrix::<f64>::zeros(m, n);
        s.view_mut((0, 0), (m, n - m)).copy_from(mgain);
        for i in 0..m {
            s[(i, n - m + i)] = 1.0;
        }
        let st = &s * &self.tr;
        // B₂ is upper triangular: solve B₂ G = [M I] T_r by back substitution.
        let g = self.b2.solve_upper_triangular(&st).ok_or_else(|| Error::Numerical {
            detail: "B₂ of the regular form is singular".to_string(),
        })?;
        validate::finite_output("the surface G", g.iter())?;
        Ok(g)
    }

    /// The PBH test on `(A₁₁, A₁₂)`; returns the smallest measure.
    fn require_controllable(&self, a: &DMatrix<f64>, b: &DMatrix<f64>, pair: Pair) -> Result<f64> {
        let (n, m) = (self.n(), self.m);
        let k = n - m;
        let a11 = self.a11();
        let a12 = self.a12();
        let anorm = a.norm();
        let mut worst = (f64::INFINITY, Complex::new(0.0, 0.0), DVector::<Complex<f64>>::zeros(k));
        if anorm > 0.0 {
            let ea = riccati::exponent(anorm).unwrap_or(0);
            let (a11s, a12s) = (riccati::ldexp(&a11, -ea), riccati::ldexp(&a12, -ea));
            let scale = anorm * riccati::pow2(-ea);
            validate::finite_output("the regular form's A₁₁", a11s.iter().chain(a12s.iter()))?;
            for lam in eig::eigenvalues(&a11s)? {
                let mat = DMatrix::<Complex<f64>>::from_fn(k, n, |i, j| {
                    if j < k {
                        Complex::new(a11s[(i, j)], 0.0) - if i == j { lam } else { Complex::new(0.0, 0.0) }
                    } else {
                        Complex::new(a12s[(i, j - k)], 0.0)
                    }
                });
                let svd = SVD::new(mat, true, false);
                let s = svd.singular_values[k - 1] / scale;
                if s < worst.0 {
                    let u = svd.u.as_ref().map(|u| u.column(k - 1).into_owned()).unwrap_or_default();
                    worst = (s, lam * riccati::pow2(ea), u);
                }
            }
        } else {
            worst = (0.0, Complex::new(0.0, 0.0), {
                let mut e = DVector::zeros(k);
                e[0] = Complex::new(1.0, 0.0);
                e
            });
        }
        let (mu, lam, w) = worst;
        if mu > PBH_TOL {
            return Ok(mu);
        }
        // The left eigenvector w of A₁₁ (conjugated: wᴴ [A₁₁ - λI, A₁₂] ≈ 0) in the original coordinates.
        let mut v: Vec<Complex<f64>> = (0..n)
            .map(|j| (0..k).fold(Complex::new(0.0, 0.0), |acc, i| acc + w[i].conj() * self.tr[(i, j)]))
            .collect();
        // A phase that makes the largest entry real and positive (a real mode then has a real vector).
        if let Some(big) = v.iter().cloned().max_by(|x, y| x.norm().total_cmp(&y.norm())) {
            if big.norm() > 0.0 {
                let ph = big.conj() / big.norm();
                v.iter_mut().for_each(|z| *z *= ph);
            }
        }
        let (bn, an) = if pair == Pair::Control { ("B", "A") } else { ("C", "A") };
        let direction = if pair == Pair::Control {
            format!(
                "the mode λ = {} of A is unreachable from the inputs: its left eigenvector v = {} (vᵀ{an} = λ vᵀ) \
                 has vᵀ{bn} ≈ 0",
                fmt_c(lam),
                fmt_vec(&v)
            )
        } else {
            format!(
                "the mode λ = {} of A is unseen by the outputs: its eigenvector v = {} ({an} v = λ v) has {bn} v ≈ 0",
                fmt_c(lam),
                fmt_vec(&v)
            )
        };
        let test = if m == 1 {
            let (stair, _) = canonical::staircase(a, &b.column(0).into_owned());
            format!(
                "the staircase measure min|h_{{i+1,i}}|/‖A‖_F = {stair:.3e} fails the tolerance {:.3e} (the PBH \
                 measure σ_min([A₁₁ − λI, A₁₂])/‖A‖_F of the regular form is {mu:.3e}); {direction}",
                canonical::STAIRCASE_TOL
            )
        } else {
            format!(
                "the PBH measure σ_min([A₁₁ − λI, A₁₂])/‖A‖_F of the regular form = {mu:.3e} fails the tolerance \
                 {PBH_TOL:.3e}; {direction}"
            )
        };
        Err(uncontrollable(pair, test))
    }
}

fn uncontrollable(pair: Pair, detail: String) -> Error {
    match pair {
        Pair::Control => Error::NotControllable { detail },
        Pair::Observer => Error::NotObservable { detail },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd_mat(seed: &mut u64, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| crate::testutil::rnd(seed))
    }

    #[test]
    fn defining_identities_hold_on_seeded_random_pairs() {
        let mut seed = 5u64;
        for n in 1..=8 {
            for m in 1..=n {
                let a = rnd_mat(&mut seed, n, n);
                let b = rnd_mat(&mut seed, n, m);
                let f = RegularForm::new(&a, &b).unwrap();
                let eye = DMatrix::<f64>::identity(n, n);
                assert!((&f.tr * f.tr.transpose() - &eye).norm() < 1e-14 * n as f64);
                let tb = &f.tr * &b;
                assert!(tb.view((0, 0), (n - m, m)).norm() < 1e-14 * b.norm(), "n={n} m={m}");
                assert!((tb.view((n - m, 0), (m, m)) - &f.b2).norm() < 1e-14 * b.norm());
                for i in 0..m {
                    for j in 0..i {
                        assert_eq!(f.b2[(i, j)], 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn rank_deficient_b_names_the_rank() {
        let a = DMatrix::<f64>::identity(3, 3);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 1.0, 2.0, 0.5, 1.0]);
        let e = RegularForm::new(&a, &b).unwrap_err();
        assert!(e.to_string().starts_with("B: has rank 1 < 2"), "{e}");
    }

    #[test]
    fn uncontrollable_mode_is_named_with_its_left_eigenvector() {
        // Mode 0.7 lives on the third state, which neither input reaches.
        let a = DMatrix::from_row_slice(3, 3, &[0.5, 1.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0, 0.7]);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let e = RegularForm::new(&a, &b).unwrap_err();
        let s = e.to_string();
        assert!(matches!(e, Error::NotControllable { .. }), "{s}");
        assert!(s.contains("λ = 0.700000"), "{s}");
        assert!(
            s.contains("[0.0000, 0.0000, 1.0000]") || s.contains("[-0.0000, -0.0000, 1.0000]"),
            "{s}"
        );
    }

    #[test]
    fn single_input_failure_reports_the_staircase_too() {
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.9]);
        let b = DMatrix::from_column_slice(2, 1, &[1.0, 0.0]);
        let s = RegularForm::new(&a, &b).unwrap_err().to_string();
        assert!(
            s.starts_with("(A, B) is not controllable: the staircase measure"),
            "{s}"
        );
        assert!(s.contains("λ = 0.900000"), "{s}");
    }

    #[test]
    fn zero_b_and_too_many_inputs() {
        let a = DMatrix::<f64>::identity(2, 2);
        let e = RegularForm::new(&a, &DMatrix::zeros(2, 1)).unwrap_err();
        assert!(e.to_string().contains("B is zero"), "{e}");
        let e = RegularForm::new(&a, &DMatrix::identity(2, 3)).unwrap_err();
        assert!(e.to_string().contains("more than the n = 2 states"), "{e}");
    }
}
