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
//!
//! **Balancing.** [`RegularForm::new`] first balances the pair ([`crate::design::balance`]): `x = D x̃` with
//! `D` a diagonal of powers of two, `Ã = D⁻¹ A D`, `B̃ = D⁻¹ B` (exact), and computes the orthogonal form of
//! `(Ã, B̃)`. The transform from the original state is then `T = T_r D⁻¹` (`z = T x`, `T B = [0; B₂]`), no
//! longer orthogonal, and a surface is `G = B₂⁻¹ [M  I] T_r D⁻¹`; the sliding motion `A₁₁ - A₁₂ M` and its
//! eigenvalues are those of the pair as given. The orthogonal transform is not invariant to a scaling of the
//! states, and on a graded pair its errors of size `eps ‖A‖` swamp the small entries; in balanced coordinates
//! each state keeps its own scale. [`RegularForm::orthogonal`] is the form without balancing (`D = I`).
//!
//! **Rounding of the surface.** `G` in double precision carries a relative error of `eps` in each entry; in the
//! regular form that tilts `ker G`, and `M`, by about `eps ‖B₂‖ ‖B₂⁻¹ [M I]‖ ‖[I; -M]‖`, which moves the sliding
//! matrix `A₁₁ - A₁₂ M` by that times `‖A₁₂‖` ([`RegularForm::surface_rounding`]). `‖B₂‖ ‖B₂⁻¹ [M I]‖` is the
//! norm of the oblique projector `B (G B)⁻¹ G` (in balanced coordinates). Poles far from what `A` can reach
//! (`A` tiny beside them) need a huge `M`: then `G B = I` no longer holds to a single digit in double precision
//! and the poles are refused ([`RegularForm::require_reachable`]).

use nalgebra::{Complex, DMatrix, DVector, SMatrix, QR, SVD};

use crate::design::balance::{self, Balanced};
use crate::design::canonical;
use crate::eig;
use crate::error::{Error, Result};
use crate::numeric;
use crate::validate;

/// Relative PBH measure `σ_min([A₁₁ - λI, A₁₂]) / ‖A‖_F` below which a mode counts as unreachable.
pub const PBH_TOL: f64 = 1e-13;
/// `σ_min(B) / σ_max(B)` at or below which `B` counts as rank deficient (times `max(n, m)`).
pub const RANK_TOL: f64 = f64::EPSILON;
/// Relative change of the sliding matrix, from rounding the surface to double, at or above which
/// [`RegularForm::require_reachable`] refuses the poles (no correct digit).
pub const UNREACHABLE_LIMIT: f64 = 1.0;

/// The orthogonal regular form of the balanced pair `(D⁻¹ A D, D⁻¹ B)` (`D = I` for
/// [`RegularForm::orthogonal`]).
#[derive(Clone, Debug)]
pub struct RegularForm {
    /// The orthogonal transform of the balanced pair: `z = T_r x̃ = T_r D⁻¹ x`, `T_r D⁻¹ B = [0; B₂]` (with
    /// `D = I`, `z = T_r x`; the transform of the original state is [`RegularForm::transform`]).
    pub tr: DMatrix<f64>,
    /// `T_r D⁻¹ A D T_rᵀ` (`T_r A T_rᵀ` for `D = I`).
    pub az: DMatrix<f64>,
    /// `B₂` (`m x m`, upper triangular): `T B = [0; B₂]` for `T = T_r D⁻¹`.
    pub b2: DMatrix<f64>,
    /// Number of inputs.
    pub m: usize,
    /// `κ₂(B) = σ_max(B) / σ_min(B)` of `B` as given.
    pub cond_b: f64,
    /// The smallest PBH measure over the eigenvalues of `A₁₁`, relative to `‖D⁻¹ A D‖_F` (1 when `m = n`).
    pub pbh: f64,
    /// The diagonal of the balancing `D` (powers of two, `x = D x̃`; all ones for [`RegularForm::orthogonal`]).
    pub scale: DVector<f64>,
    /// `κ₂(B₂) = κ₂(D⁻¹ B)`, the conditioning of the input directions the surface is normalised on.
    pub cond_b2: f64,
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
    /// Computes the regular form of the balanced pair (see the module docs); `B` must have full column rank and
    /// `(A, B)` must be controllable.
    ///
    /// # Errors
    /// Shapes and finiteness naming `A` or `B`; [`Error::Parameter`] naming `B` with its rank when its columns
    /// are dependent; [`Error::NotControllable`] naming the unreachable mode and its left eigenvector.
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Self> {
        Self::with_pair(a, b, Pair::Control)
    }

    /// [`RegularForm::new`] with the wording of `pair` in errors (`B` is `Cᵀ` for [`Pair::Observer`]).
    pub fn with_pair(a: &DMatrix<f64>, b: &DMatrix<f64>, pair: Pair) -> Result<Self> {
        validate_inputs(a, b)?;
        let bal = balance::balance_pair(a, b);
        Self::of_balanced(a, b, &bal, pair)
    }

    /// The orthogonal regular form of `(A, B)` itself, without balancing (`D = I`, `T_r` orthogonal with
    /// `T_r B = [0; B₂]`).
    ///
    /// # Errors
    /// As [`RegularForm::new`].
    pub fn orthogonal(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Self> {
        let (n, _) = validate_inputs(a, b)?;
        let bal = Balanced {
            a: a.clone(),
            b: b.clone(),
            exponents: vec![0; n],
            sweeps: 0,
        };
        Self::of_balanced(a, b, &bal, Pair::Control)
    }

    /// The form from a balancing `bal` of `(a, b)`.
    fn of_balanced(a: &DMatrix<f64>, b: &DMatrix<f64>, bal: &Balanced, pair: Pair) -> Result<Self> {
        let (n, m) = validate_inputs(a, b)?;
        let bname = if pair == Pair::Control { "B" } else { "C" };
        let Some(eb) = numeric::exponent(b.amax()) else {
            return Err(uncontrollable(
                pair,
                format!("‖{bname}‖ ({bname} is zero) = 0.000e0 fails the tolerance {PBH_TOL:.3e}"),
            ));
        };
        // Scale B by a power of two (exact): the transform depends only on the range of B.
        let bs = numeric::ldexp(b, -eb);
        validate::finite_output("B scaled to unit size", bs.iter())?;
        // One column has a single singular value, its length (κ₂ = 1 exactly, and it is nonzero: B ≠ 0).
        let sv = if m == 1 {
            DVector::from_element(1, bs.norm())
        } else {
            bs.clone().singular_values()
        };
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
        // The transform: a QR of the balanced B̃, scaled by a power of two to unit size (exact).
        let ebt = numeric::exponent(bal.b.amax()).unwrap_or(eb);
        let bs = numeric::ldexp(&bal.b, -ebt);
        validate::finite_output("D⁻¹ B scaled to unit size", bs.iter())?;
        let cond_b2 = if m == 1 {
            1.0
        } else {
            let sv2 = bs.clone().singular_values();
            sv2.max() / sv2.min()
        };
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
        let b2 = numeric::ldexp(&r.view((0, 0), (m, m)).into_owned(), ebt).upper_triangle();
        let az = &tr * &bal.a * tr.transpose();
        let az = DMatrix::from_fn(n, n, |i, j| az[(i, j)]);
        validate::finite_output("the regular form T_r A T_rᵀ", az.iter())?;
        let mut form = RegularForm {
            tr,
            az,
            b2,
            m,
            cond_b: smax / smin,
            pbh: 1.0,
            scale: bal.scale(),
            cond_b2: if cond_b2.is_finite() { cond_b2 } else { f64::INFINITY },
        };
        if m < n {
            form.pbh = form.require_controllable(a, b, &bal.a, pair)?;
        }
        Ok(form)
    }

    /// The transform of the original state, `T = T_r D⁻¹` (`z = T x`, `T B = [0; B₂]`; `T_r` for `D = I`).
    pub fn transform(&self) -> DMatrix<f64> {
        let mut t = self.tr.clone();
        for (j, d) in self.scale.iter().enumerate() {
            t.column_mut(j).iter_mut().for_each(|v| *v /= d);
        }
        t
    }

    /// Whether the pair was balanced by a `D ≠ I`.
    pub fn is_balanced(&self) -> bool {
        self.scale.iter().any(|d| *d != 1.0)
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

    /// The weight of `Σ xᵀ Q x` in the coordinates `z`: `T⁻ᵀ Q T⁻¹ = T_r D Q D T_rᵀ`, symmetrised, times a power
    /// of two that brings `D Q D` to unit size (the surfaces do not depend on the scale of `Q`; with `D = I` and
    /// `Q` of unit size, `T_r Q T_rᵀ`).
    pub fn to_z(&self, q: &DMatrix<f64>) -> DMatrix<f64> {
        let qd = if self.is_balanced() {
            let e: Vec<i32> = self.scale.iter().map(|d| numeric::exponent(*d).unwrap_or(0)).collect();
            let top = q
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(k, v)| numeric::exponent(v.abs()).unwrap_or(0) + e[k % q.nrows()] + e[k / q.nrows()])
                .max()
                .unwrap_or(0);
            DMatrix::from_fn(q.nrows(), q.ncols(), |i, j| {
                numeric::times_pow2(q[(i, j)], e[i] + e[j] - top)
            })
        } else {
            q.clone()
        };
        let qz = &self.tr * qd * self.tr.transpose();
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
        let g = self.balanced_surface(&s)?;
        // G = G̃ D⁻¹ (powers of two: exact unless an entry leaves the range of f64).
        let mut g = g;
        for (j, d) in self.scale.iter().enumerate() {
            let e = numeric::exponent(*d).unwrap_or(0);
            g.column_mut(j)
                .iter_mut()
                .for_each(|v| *v = numeric::times_pow2(*v, -e));
        }
        validate::finite_output("the surface G", g.iter())?;
        Ok(g)
    }

    /// `G̃ = B₂⁻¹ S T_r` for `S = [M I]`, the surface of the balanced pair.
    fn balanced_surface(&self, s: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let st = s * &self.tr;
        // B₂ is upper triangular: solve B₂ G̃ = [M I] T_r by back substitution.
        let g = self.b2.solve_upper_triangular(&st).ok_or_else(|| Error::Numerical {
            detail: "B₂ of the regular form is singular".to_string(),
        })?;
        validate::finite_output("the surface G", g.iter())?;
        Ok(g)
    }

    /// The norm `‖B₂‖_F ‖B₂⁻¹ [M I]‖_F` of the oblique projector `B (G B)⁻¹ G` of the surface for `M`, in
    /// balanced coordinates (at least 1; large when `ker G` nearly contains an input direction).
    pub fn projector_norm(&self, mgain: &DMatrix<f64>) -> f64 {
        let (n, m) = (self.n(), self.m);
        let mut s = DMatrix::<f64>::zeros(m, n);
        s.view_mut((0, 0), (m, n - m)).copy_from(mgain);
        for i in 0..m {
            s[(i, n - m + i)] = 1.0;
        }
        match self.b2.solve_upper_triangular(&s) {
            Some(x) => self.b2.norm() * x.norm(),
            None => f64::INFINITY,
        }
    }

    /// The perturbation of the sliding matrix `A₁₁ - A₁₂ M`, per unit roundoff, that rounding the surface `G`
    /// of `M` to double precision causes: `‖B₂‖ ‖B₂⁻¹ [M I]‖ · ‖[I; -M]‖ · ‖A₁₂‖` (Frobenius norms; see the
    /// module docs). Divided by the size of the sliding matrix and multiplied by the eigenvector condition of
    /// the placed poles, it bounds the relative pole error that the rounded `G` keeps.
    pub fn surface_rounding(&self, mgain: &DMatrix<f64>) -> f64 {
        let k = self.n() - self.m;
        let a12 = self.az.view((0, k), (k, self.m)).norm();
        self.projector_norm(mgain) * (1.0 + mgain.norm_squared()).sqrt() * a12
    }

    /// Refuses poles whose surface keeps no correct digit: `rounding`, the relative change of the sliding
    /// matrix that rounding `G` to double causes (`eps` [`RegularForm::surface_rounding`] over the size
    /// `‖A₁₁‖ + ‖A₁₂‖ ‖M‖` of the sliding matrix), at or above [`UNREACHABLE_LIMIT`]. (The eigenvector
    /// condition of the poles is left out: it makes the estimate, not the refusal.)
    ///
    /// # Errors
    /// [`Error::Poles`] naming `poles`, with the size of `A`, of the gain `M` and of the projector.
    pub fn require_reachable(&self, poles: &[Complex<f64>], mgain: &DMatrix<f64>, rounding: f64) -> Result<()> {
        if rounding < UNREACHABLE_LIMIT {
            return Ok(());
        }
        let k = self.n() - self.m;
        let biggest = poles.iter().map(|z| z.norm()).fold(0.0f64, f64::max);
        Err(Error::poles(
            "poles",
            format!(
                "the sliding motion A₁₁ − A₁₂M cannot be given these poles (largest modulus {biggest:.3e}) to even \
                 one digit in double precision: A (‖A₁₁‖ = {:.3e}, ‖A₁₂‖ = {:.3e} in the regular form) reaches them \
                 only with ‖M‖ = {:.3e}, a surface whose oblique projector B (G B)⁻¹ G has norm {:.3e}, so G \
                 rounded to double loses G B = I and the poles (it moves the sliding matrix by {rounding:.1e} of \
                 its size); choose \
                 poles of the size of the eigenvalues of A₁₁, or rescale A (the time unit)",
                self.az.view((0, 0), (k, k)).norm(),
                self.az.view((0, k), (k, self.m)).norm(),
                mgain.norm(),
                self.projector_norm(mgain),
            ),
        ))
    }

    /// The PBH test on `(A₁₁, A₁₂)` relative to `‖Ã‖_F` (`ab` the balanced `A`); returns the smallest measure.
    fn require_controllable(&self, a: &DMatrix<f64>, b: &DMatrix<f64>, ab: &DMatrix<f64>, pair: Pair) -> Result<f64> {
        let (n, m) = (self.n(), self.m);
        let k = n - m;
        let a11 = self.a11();
        let a12 = self.a12();
        let anorm = ab.norm();
        let mut worst = (f64::INFINITY, Complex::new(0.0, 0.0), DVector::<Complex<f64>>::zeros(k));
        if anorm > 0.0 {
            let ea = numeric::exponent(anorm).unwrap_or(0);
            let (a11s, a12s) = (numeric::ldexp(&a11, -ea), numeric::ldexp(&a12, -ea));
            let scale = anorm * numeric::pow2(-ea);
            validate::finite_output("the regular form's A₁₁", a11s.iter().chain(a12s.iter()))?;
            let pencil = |lam: Complex<f64>| {
                DMatrix::<Complex<f64>>::from_fn(k, n, |i, j| {
                    if j < k {
                        Complex::new(a11s[(i, j)], 0.0) - if i == j { lam } else { Complex::new(0.0, 0.0) }
                    } else {
                        Complex::new(a12s[(i, j - k)], 0.0)
                    }
                })
            };
            let ev = eig::eigenvalues(&a11s)?;
            let mut lowest: Option<Complex<f64>> = None;
            for (idx, &lam) in ev.iter().enumerate() {
                // [A₁₁ − λ̄I, A₁₂] is the conjugate of [A₁₁ − λI, A₁₂], with the same singular values: each
                // conjugate pair is measured once. The singular vectors are formed only for the failing mode.
                if lam.im != 0.0 && ev[..idx].contains(&lam.conj()) {
                    continue;
                }
                let s = pbh_smin(&a11s, &a12s, lam).unwrap_or_else(|| {
                    if lam.im == 0.0 {
                        let real = DMatrix::<f64>::from_fn(k, n, |r, c| {
                            if c < k {
                                a11s[(r, c)] - if r == c { lam.re } else { 0.0 }
                            } else {
                                a12s[(r, c - k)]
                            }
                        });
                        real.singular_values()[k - 1]
                    } else {
                        pencil(lam).singular_values()[k - 1]
                    }
                }) / scale;
                if s < worst.0 {
                    worst.0 = s;
                    lowest = Some(lam);
                }
            }
            if let Some(lam) = lowest.filter(|_| worst.0 <= PBH_TOL) {
                let svd = SVD::new(pencil(lam), true, false);
                let u = svd.u.as_ref().map(|u| u.column(k - 1).into_owned()).unwrap_or_default();
                worst = (worst.0, lam * numeric::pow2(ea), u);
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
        // The left eigenvector w of A₁₁ (conjugated: wᴴ [A₁₁ - λI, A₁₂] ≈ 0) in the original coordinates:
        // ṽ = T_rᵀ [w; 0] of the balanced pair, v = D⁻¹ ṽ (vᵀ A = λ vᵀ), to unit length.
        let mut v: Vec<Complex<f64>> = (0..n)
            .map(|j| (0..k).fold(Complex::new(0.0, 0.0), |acc, i| acc + w[i].conj() * self.tr[(i, j)]) / self.scale[j])
            .collect();
        let len = v.iter().fold(0.0f64, |s, z| s.hypot(z.norm()));
        if len > 0.0 && len.is_finite() {
            v.iter_mut().for_each(|z| *z /= len);
        }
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

/// `σ_min([A₁₁ − λI, A₁₂])` of one input (`A₁₂` a column) and orders `n` up to 8, on fixed-size matrices (no
/// allocation); `None` for other shapes, which the caller measures on the heap. The same singular values as the
/// heap SVD up to rounding: the measure enters a tolerance test and an error estimate, not a design.
fn pbh_smin(a11s: &DMatrix<f64>, a12s: &DMatrix<f64>, lam: Complex<f64>) -> Option<f64> {
    macro_rules! fixed {
        ($(($k:literal, $n:literal)),*) => {
            match (a12s.nrows(), a12s.ncols()) {
                $(($k, 1) => {
                    return Some(if lam.im == 0.0 {
                        SMatrix::<f64, $k, $n>::from_fn(|r, c| {
                            if c < $k {
                                a11s[(r, c)] - if r == c { lam.re } else { 0.0 }
                            } else {
                                a12s[(r, 0)]
                            }
                        })
                        .singular_values_unordered()
                        .min()
                    } else {
                        SMatrix::<Complex<f64>, $k, $n>::from_fn(|r, c| {
                            if c < $k {
                                Complex::new(a11s[(r, c)], 0.0) - if r == c { lam } else { Complex::new(0.0, 0.0) }
                            } else {
                                Complex::new(a12s[(r, 0)], 0.0)
                            }
                        })
                        .singular_values_unordered()
                        .min()
                    });
                })*
                _ => None,
            }
        };
    }
    fixed!((1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7), (7, 8))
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
                let eye = DMatrix::<f64>::identity(n, n);
                for f in [
                    RegularForm::new(&a, &b).unwrap(),
                    RegularForm::orthogonal(&a, &b).unwrap(),
                ] {
                    assert!((&f.tr * f.tr.transpose() - &eye).norm() < 1e-14 * n as f64);
                    // T = T_r D⁻¹ maps B to [0; B₂] and A to the form (relative to the balanced sizes).
                    let t = f.transform();
                    let bt = DMatrix::from_fn(n, m, |i, j| b[(i, j)] / f.scale[i]);
                    let tb = &t * &b;
                    assert!(tb.view((0, 0), (n - m, m)).norm() < 1e-14 * bt.norm(), "n={n} m={m}");
                    assert!((tb.view((n - m, 0), (m, m)) - &f.b2).norm() < 1e-14 * bt.norm());
                    let tinv = DMatrix::from_fn(n, n, |i, j| f.scale[i] * f.tr[(j, i)]);
                    assert!((&t * &tinv - &eye).norm() < 1e-14 * n as f64);
                    let at = DMatrix::from_fn(n, n, |i, j| a[(i, j)] / f.scale[i] * f.scale[j]);
                    assert!((&t * &a * &tinv - &f.az).norm() < 1e-13 * at.norm(), "n={n} m={m}");
                    for i in 0..m {
                        for j in 0..i {
                            assert_eq!(f.b2[(i, j)], 0.0);
                        }
                    }
                }
                assert!(RegularForm::orthogonal(&a, &b).unwrap().scale.iter().all(|d| *d == 1.0));
            }
        }
    }

    #[test]
    fn fixed_size_pbh_measure_agrees_with_the_heap_svd() {
        // Real and complex λ, orders 2 to 8 with one input: the fixed-size σ_min against the heap SVD's.
        let mut seed = 23u64;
        for n in 2..=8 {
            let k = n - 1;
            let a11 = rnd_mat(&mut seed, k, k);
            let a12 = rnd_mat(&mut seed, k, 1);
            let mut lams: Vec<Complex<f64>> = eig::eigenvalues(&a11).unwrap();
            lams.push(Complex::new(0.3, 0.4));
            for lam in lams {
                let heap = DMatrix::<Complex<f64>>::from_fn(k, n, |r, c| {
                    if c < k {
                        Complex::new(a11[(r, c)], 0.0) - if r == c { lam } else { Complex::new(0.0, 0.0) }
                    } else {
                        Complex::new(a12[(r, 0)], 0.0)
                    }
                })
                .singular_values()[k - 1];
                let got = pbh_smin(&a11, &a12, lam).unwrap();
                assert!(
                    (got - heap).abs() <= 1e-14 * a11.norm().max(1.0),
                    "n = {n} λ = {lam}: {got:e} {heap:e}"
                );
            }
        }
        assert!(pbh_smin(
            &rnd_mat(&mut seed, 8, 8),
            &rnd_mat(&mut seed, 8, 1),
            Complex::new(0.0, 0.0)
        )
        .is_none());
        assert!(pbh_smin(
            &rnd_mat(&mut seed, 2, 2),
            &rnd_mat(&mut seed, 2, 2),
            Complex::new(0.0, 0.0)
        )
        .is_none());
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

    /// `(D₀⁻¹ A₀ D₀, D₀⁻¹ B₀)` with `D₀ = diag(10^u)`, `u` uniform in `[-2, 2]` (four decades).
    fn graded(seed: &mut u64, n: usize, m: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let d: Vec<f64> = (0..n).map(|_| 10f64.powf(2.0 * crate::testutil::rnd(seed))).collect();
        let a = rnd_mat(seed, n, n);
        let b = rnd_mat(seed, n, m);
        (
            DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]),
            DMatrix::from_fn(n, m, |i, j| b[(i, j)] / d[i]),
        )
    }

    #[test]
    fn balanced_form_undoes_the_scaling_on_g_and_q() {
        let mut seed = 61u64;
        for n in 2..=7 {
            for m in 1..n.min(4) {
                let (a, b) = graded(&mut seed, n, m);
                let f = RegularForm::new(&a, &b).unwrap();
                let o = RegularForm::orthogonal(&a, &b).unwrap();
                // The same surface from the same sliding gain in both forms' own coordinates is a different
                // matrix, but each satisfies G B = I in the original coordinates.
                let mg = rnd_mat(&mut seed, m, n - m);
                for form in [&f, &o] {
                    let g = form.surface_from_m(&mg).unwrap();
                    let gb = &g * &b;
                    assert!((gb - DMatrix::<f64>::identity(m, m)).norm() < 1e-10 * form.projector_norm(&mg));
                    // ker G is {z₂ = -M z₁}: G T⁻¹ [I; -M] = 0.
                    let tinv = DMatrix::from_fn(n, n, |i, j| form.scale[i] * form.tr[(j, i)]);
                    let mut basis = DMatrix::<f64>::zeros(n, n - m);
                    basis
                        .view_mut((0, 0), (n - m, n - m))
                        .copy_from(&DMatrix::identity(n - m, n - m));
                    basis.view_mut((n - m, 0), (m, n - m)).copy_from(&(-&mg));
                    let k = &g * &tinv * &basis;
                    assert!(k.norm() < 1e-12 * g.norm() * tinv.norm() * basis.norm(), "n={n} m={m}");
                    // The weight: zᵀ Q_z z = xᵀ Q x up to the power of two of to_z.
                    let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
                    let qz = form.to_z(&q);
                    let back = tinv.transpose() * &q * &tinv;
                    let ratio = qz[(0, 0)] / back[(0, 0)];
                    assert_eq!(ratio.log2().fract(), 0.0, "a power of two: {ratio}");
                    assert!((&back * ratio - &qz).norm() < 1e-10 * qz.norm(), "n={n} m={m}");
                }
            }
        }
    }

    #[test]
    fn balancing_is_applied_to_graded_pairs_only() {
        let (a, b) = crate::testutil::thesis();
        let b = DMatrix::from_column_slice(3, 1, b.as_slice());
        let f = RegularForm::new(&a, &b).unwrap();
        let o = RegularForm::orthogonal(&a, &b).unwrap();
        assert_eq!(f.is_balanced(), f.scale.iter().any(|d| *d != 1.0));
        if !f.is_balanced() {
            assert_eq!(f.tr, o.tr);
        }
        let mut seed = 67u64;
        let graded_balanced = (0..20)
            .filter(|_| {
                let (a, b) = graded(&mut seed, 5, 2);
                RegularForm::new(&a, &b).unwrap().is_balanced()
            })
            .count();
        assert!(graded_balanced >= 18, "{graded_balanced}");
    }

    /// A refusal of poles that `A` cannot reach: this form's (naming the poles and the projector), or the robust
    /// placement's when the eigenvectors for distinct poles collapse onto `range B` first.
    fn assert_unreachable_refused(e: &Error, n: usize, m: usize) {
        let s = e.to_string();
        match e {
            Error::Poles { .. } => {
                assert!(s.starts_with("poles: the sliding motion"), "{s}");
                assert!(s.contains("oblique projector"), "{s}");
            }
            Error::Numerical { .. } if n - m >= 2 => {
                assert!(s.contains("no well-conditioned eigenvector basis"), "{s}")
            }
            _ => panic!("n={n} m={m}: {s}"),
        }
    }

    #[test]
    fn unreachable_poles_of_a_tiny_a_are_refused_not_returned_with_g_b_off() {
        // A of size 1e-20: poles of size 0.5 need ‖M‖ ~ 1e20 and a projector of norm ~1e20, so G B = I cannot
        // hold in double precision. The design must refuse; with one pole per input (n - m = 1, where the
        // placement itself succeeds) it is this form's refusal.
        let mut seed = 71u64;
        for (n, m) in [(2, 1), (3, 2), (4, 3), (4, 2), (5, 1)] {
            for scale in [1e-20, 1e-30, 1e-100] {
                let a = rnd_mat(&mut seed, n, n).map(|v| v * scale);
                let b = rnd_mat(&mut seed, n, m);
                let poles: Vec<Complex<f64>> = (0..n - m)
                    .map(|i| Complex::new(-0.5 + i as f64 / (n - m) as f64, 0.0))
                    .collect();
                let e = crate::design::surface::place_g(&a, &b, &poles, crate::design::surface::Route::Regular)
                    .unwrap_err();
                assert_unreachable_refused(&e, n, m);
                if n - m == 1 {
                    assert!(matches!(e, Error::Poles { .. }), "{e}");
                }
            }
        }
        // A of size 1e-10: reachable, with an estimate that says how many digits are left.
        let a = rnd_mat(&mut seed, 2, 2).map(|v| v * 1e-10);
        let b = rnd_mat(&mut seed, 2, 1);
        let s = crate::design::surface::place_g(
            &a,
            &b,
            &[Complex::new(0.5, 0.0)],
            crate::design::surface::Route::Regular,
        )
        .unwrap();
        let gb_err = ((&s.g * &b)[(0, 0)] - 1.0).abs();
        assert!(
            s.error_estimate > 1e-9 && gb_err <= 1e3 * s.error_estimate,
            "{gb_err:e} {:e}",
            s.error_estimate
        );
        // Poles of the size of A's eigenvalues are reachable and kept.
        let a = rnd_mat(&mut seed, 2, 2).map(|v| v * 1e-20);
        let b = rnd_mat(&mut seed, 2, 1);
        let s = crate::design::surface::place_g(
            &a,
            &b,
            &[Complex::new(1e-21, 0.0)],
            crate::design::surface::Route::Regular,
        )
        .unwrap();
        assert!(((&s.g * &b)[(0, 0)] - 1.0).abs() < 1e-12);
        assert!(s.error_estimate < 1e-10, "{:e}", s.error_estimate);
    }

    #[test]
    fn a_near_1e_minus_150_with_b_near_1e150_designs_in_scaled_coordinates() {
        let mut seed = 73u64;
        for (n, m) in [(2, 1), (3, 1), (4, 2), (5, 3), (3, 2)] {
            let a = rnd_mat(&mut seed, n, n).map(|v| v * 1e-150);
            let b = rnd_mat(&mut seed, n, m).map(|v| v * 1e150);
            let f = RegularForm::new(&a, &b).unwrap();
            assert!(f.az.iter().chain(f.b2.iter()).all(|v| v.is_finite()));
            let q = DMatrix::<f64>::identity(n, n);
            let s = crate::design::surface::lqsmc(&a, &b, &q, crate::design::surface::Route::Regular).unwrap();
            assert!(
                (&s.g * &b - DMatrix::<f64>::identity(m, m)).norm() < 1e-12,
                "n={n} m={m}"
            );
            assert!(s.g.iter().all(|v| v.is_finite()));
            if n - m == 1 {
                // One pole of the size of A is placed.
                let s = crate::design::surface::place_g(
                    &a,
                    &b,
                    &[Complex::new(-1e-151, 0.0)],
                    crate::design::surface::Route::Regular,
                )
                .unwrap();
                assert!(
                    (&s.g * &b - DMatrix::<f64>::identity(m, m)).norm() < 1e-9,
                    "n={n} m={m}"
                );
            }
            // Poles of size 0.5 are refused as unreachable.
            let poles: Vec<Complex<f64>> = (0..n - m).map(|i| Complex::new(0.5 - 0.1 * i as f64, 0.0)).collect();
            let e =
                crate::design::surface::place_g(&a, &b, &poles, crate::design::surface::Route::Regular).unwrap_err();
            assert_unreachable_refused(&e, n, m);
        }
    }
}
