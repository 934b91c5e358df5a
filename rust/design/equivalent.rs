//! The equivalent matrices of Sections 3.3–3.4, Theorem 1, and Conditions 1 and 2.
//!
//! ```text
//! A_s  = (I − B G / (G B)) A                                  (3.11)
//! A_eq = A − B G (A − γ I) / (G B) = A_s + γ B G / (G B)      (3.12),    γ = 1 − K/φ.
//! ```
//!
//! `A_s` governs the tracking error during sliding (`s = 0`); `A_eq` governs it inside the boundary layer
//! (`|s| ≤ φ`), where the control law (3.3) is linear. **Theorem 1**: `A_s` has a zero eigenvalue, and
//! `eig(A_eq) = {γ} ∪ (eig(A_s) without that zero)`.
//!
//! The hypotheses the thesis states (`A_eq` nonsingular with at least `n-1` distinct eigenvalues) are needed by
//! its proof, not by the result: with `P = B G/(G B)` (a projector onto `span B` along `ker G`) one has
//! `P A_eq = γ P` and `P A_s = 0`, so in the splitting `ℝⁿ = ker G ⊕ span B` both matrices are block upper
//! triangular with the same block `M = (I - P) A` on `ker G` and the corner `γ`, resp. `0`. Hence
//! `det(λI - A_eq) = (λ - γ) det(λI - M)` and `det(λI - A_s) = λ det(λI - M)` for every `G` with `G B ≠ 0`.
//! [`design_report`] checks this identity on characteristic polynomials (well conditioned even for multiple
//! eigenvalues) and reports the hypotheses separately.
//!
//! **Condition 1** (Furuta): the matrix `A - BG/(GB)(A - I)` is `A_eq` at `γ = 1`, so by Theorem 1 one of its
//! eigenvalues is exactly 1 whatever `G` is; read literally the condition could never hold. We read it, as its
//! use in Section 3.1 requires, as: *its other `n-1` eigenvalues* (those of `A_s` without the zero) lie inside
//! the unit circle. **Condition 2**: every eigenvalue of `A_eq` lies inside the unit circle (this adds
//! `|γ| < 1`, that is `0 < K < 2φ`). Theorem 2 (Condition 1 implies Condition 2 when `|γ| < 1`) follows.

use nalgebra::{Complex, DMatrix, DVector};

use crate::eig;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

pub use crate::validate::SURFACE_TOL;
/// Tolerance of the Theorem 1 check, relative to the size of the characteristic-polynomial coefficients.
pub const THEOREM1_TOL: f64 = 1e-9;

fn validate_surface(a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>) -> Result<(usize, f64)> {
    let n = validate::square("A", a)?;
    validate::vec_len("B", b, n, "the order of A")?;
    validate::vec_len("G", g, n, "the order of A")?;
    let gb = validate::surface_gb(g.as_slice(), b.as_slice())?;
    Ok((n, gb))
}

/// `A_s = (I - B G / (G B)) A`, equation (3.11).
pub fn sliding_matrix(a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>) -> Result<DMatrix<f64>> {
    let (_, gb) = validate_surface(a, b, g)?;
    // (I - b gᵀ/gb) A = A - b (gᵀ A) / gb
    let ga = a.tr_mul(g); // Aᵀ g = (gᵀ A)ᵀ
    let m = a - b * (ga.transpose() / gb);
    validate::finite_output("A_s", m.iter())?;
    Ok(m)
}

/// `A_eq = A - B G / (G B) (A - γ I)`, equation (3.12).
pub fn equivalent_matrix(a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>, gamma: f64) -> Result<DMatrix<f64>> {
    if !gamma.is_finite() {
        return Err(Error::parameter("gamma", format!("must be finite, got {gamma}")));
    }
    let (_, gb) = validate_surface(a, b, g)?;
    // gᵀ (A - γ I) = gᵀ A - γ gᵀ
    let row = a.tr_mul(g) - g * gamma;
    let m = a - b * (row.transpose() / gb);
    validate::finite_output("A_eq", m.iter())?;
    Ok(m)
}

/// What Theorem 1 and Conditions 1–2 say about a surface `G` and `γ`.
#[derive(Clone, Debug)]
pub struct DesignReport {
    /// `γ = 1 - K/φ`.
    pub gamma: f64,
    /// Eigenvalues of `A_s` (sorted).
    pub eig_as: Vec<Complex<f64>>,
    /// Eigenvalues of `A_eq` (sorted).
    pub eig_aeq: Vec<Complex<f64>>,
    /// Theorem 1's prediction: `{γ} ∪ eig(A_s)` without its eigenvalue nearest zero (sorted).
    pub predicted_eig_aeq: Vec<Complex<f64>>,
    /// The eigenvalue of `A_s` that Theorem 1 says is zero (the one of smallest modulus).
    pub as_zero_eigenvalue: Complex<f64>,
    /// Largest distance between `eig(A_eq)` and the prediction under the best pairing (a diagnostic: for a
    /// multiple eigenvalue it is of the order `eps^(1/k)` even when the theorem holds exactly).
    pub eigenvalue_error: f64,
    /// Theorem 1 compared where it is well conditioned, on characteristic polynomials:
    /// `max_j |coef_j(det(λI - A_eq)) - coef_j((λ - γ) det(λI - A_s)/λ)| / (binom(n, j) ν^(n-j))` with
    /// `ν = max(1, ‖A_eq‖_F, ‖A_s‖_F, |γ|)`, the units in which coefficient `j` is computed (so the measure does
    /// not grow with the scale of `A`).
    pub theorem1_error: f64,
    /// `theorem1_error <= THEOREM1_TOL · n · κ` with `κ = max(1, ‖B‖‖G‖/|G B|)`, the amplification of rounding
    /// by the projector `B G / (G B)` that both matrices contain.
    pub theorem1_holds: bool,
    /// Theorem 1 part 1: `|det(A_s)|`, relative to `max(1, ‖A_s‖_F)ⁿ` (zero when `A_s` is singular).
    pub as_det: f64,
    /// Hypothesis of Theorem 1: `A_eq` is nonsingular, `σ_min(A_eq) > 1e-10 σ_max(A_eq)`.
    pub aeq_nonsingular: bool,
    /// Number of distinct eigenvalues of `A_eq`, clustered within `max(1e-6, eps^(1/n))·max(1, ‖A_eq‖_F)` (the
    /// resolution at which computed eigenvalues of a defective matrix can be told apart); the theorem assumes
    /// at least `n-1`.
    pub aeq_distinct: usize,
    /// Spectral radius over the `n-1` eigenvalues of `A - BG/(GB)(A - I)` other than its eigenvalue 1.
    pub condition1_radius: f64,
    /// Condition 1 (read as in the module docs).
    pub condition1: bool,
    /// Spectral radius of `A_eq`.
    pub condition2_radius: f64,
    /// Condition 2: `ρ(A_eq) < 1`.
    pub condition2: bool,
}

/// `binom(n, j)` as a float.
fn binomial(n: usize, j: usize) -> f64 {
    (0..j.min(n - j)).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn remove_nearest(ev: &[Complex<f64>], target: Complex<f64>) -> (Vec<Complex<f64>>, Complex<f64>) {
    let idx = (0..ev.len())
        .min_by(|&i, &j| (ev[i] - target).norm().total_cmp(&(ev[j] - target).norm()))
        .unwrap_or(0);
    let mut rest = ev.to_vec();
    let removed = rest.remove(idx);
    (rest, removed)
}

/// The Theorem 1 measure on characteristic polynomials (lowest coefficient first):
/// `max_j |c_eq[j] - pred[j]| / (binom(n, j) ν^(n-j))`. Shared by the single- and multi-input reports.
pub(crate) fn theorem1_gap(c_eq: &[f64], pred: &[f64], n: usize, nu: f64) -> f64 {
    c_eq.iter().zip(pred).enumerate().fold(0.0f64, |m, (j, (x, y))| {
        m.max((x - y).abs() / (binomial(n, j) * nu.powi((n - j) as i32)))
    })
}

/// What a report reads off `A_eq` and off the Condition 1 matrix, for one input or many.
pub(crate) struct AeqChecks {
    pub(crate) aeq_nonsingular: bool,
    pub(crate) aeq_distinct: usize,
    pub(crate) condition1_radius: f64,
    pub(crate) condition2_radius: f64,
}

/// `σ_min(A_eq) > 1e-10 σ_max(A_eq)`, the distinct eigenvalues of `A_eq` (clustered within
/// `max(1e-6, eps^(1/n))·max(1, ‖A_eq‖_F)`), the radius of `eig_c1` without the eigenvalue 1 (given by `c1_rest`,
/// what is left of `eig(A_eq(γ = 1))` once its eigenvalues at 1 are removed), and `ρ(A_eq)`.
pub(crate) fn aeq_checks(a_eq: &DMatrix<f64>, eig_aeq: &[Complex<f64>], c1_rest: &[Complex<f64>]) -> AeqChecks {
    let n = a_eq.nrows();
    let sv = a_eq.clone().singular_values();
    let (smin, smax) = sv
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), s| (lo.min(*s), hi.max(*s)));
    let cluster = 1e-6f64.max(f64::EPSILON.powf(1.0 / n as f64)) * a_eq.norm().max(1.0);
    let condition1_radius = c1_rest.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let condition2_radius = eig_aeq.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let mut distinct: Vec<Complex<f64>> = Vec::new();
    for z in eig_aeq {
        if distinct.iter().all(|w| (z - w).norm() > cluster) {
            distinct.push(*z);
        }
    }
    AeqChecks {
        aeq_nonsingular: smin > 1e-10 * smax,
        aeq_distinct: distinct.len(),
        condition1_radius,
        condition2_radius,
    }
}

/// Builds the [`DesignReport`] for `(A, B, G, γ)`.
pub fn design_report(a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>, gamma: f64) -> Result<DesignReport> {
    let a_s = sliding_matrix(a, b, g)?;
    let a_eq = equivalent_matrix(a, b, g, gamma)?;
    let a_c1 = equivalent_matrix(a, b, g, 1.0)?;
    let eig_as = eig::eigenvalues(&a_s)?;
    let eig_aeq = eig::eigenvalues(&a_eq)?;
    let eig_c1 = eig::eigenvalues(&a_c1)?;
    let (mut predicted, zero) = remove_nearest(&eig_as, Complex::new(0.0, 0.0));
    predicted.push(Complex::new(gamma, 0.0));
    eig::sort(&mut predicted);
    let n = a.nrows();
    let eigenvalue_error = eig::match_distance(&eig_aeq, &predicted);
    // Characteristic polynomials: det(λI - A_s) = λ ḡ(λ) + c₀ with c₀ = ±det(A_s) ≈ 0.
    let c_s = poly::charpoly(&a_s);
    let mut pred = c_s[1..].to_vec();
    poly::mul_monic(&mut pred, &[-gamma]);
    let c_eq = poly::charpoly(&a_eq);
    // Coefficient j of a characteristic polynomial is a sum of binom(n, j) principal minors of order n - j, so
    // it scales like binom(n, j) ν^(n-j) with ν the size of the matrix; compared in those units the check reads
    // the same for A and for 1e5·A (as if made on the matrices divided by ν).
    let nu = a_eq.norm().max(a_s.norm()).max(gamma.abs()).max(1.0);
    let theorem1_error = theorem1_gap(&c_eq, &pred, n, nu);
    // A_eq and A_s carry the rounding of the projector B G / (G B), amplified by ‖B‖‖G‖/|G B|.
    let kappa = (b.norm() * g.norm() / g.dot(b).abs()).max(1.0);
    let as_det = c_s[0].abs() / a_s.norm().max(1.0).powi(n as i32);
    let (c1_rest, _) = remove_nearest(&eig_c1, Complex::new(1.0, 0.0));
    let checks = aeq_checks(&a_eq, &eig_aeq, &c1_rest);
    Ok(DesignReport {
        gamma,
        aeq_nonsingular: checks.aeq_nonsingular,
        aeq_distinct: checks.aeq_distinct,
        eig_as,
        eig_aeq,
        predicted_eig_aeq: predicted,
        as_zero_eigenvalue: zero,
        eigenvalue_error,
        theorem1_error,
        theorem1_holds: theorem1_error <= THEOREM1_TOL * n as f64 * kappa,
        as_det,
        condition1_radius: checks.condition1_radius,
        condition1: checks.condition1_radius < 1.0,
        condition2_radius: checks.condition2_radius,
        condition2: checks.condition2_radius < 1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theorem1_on_seeded_random_surfaces() {
        let mut seed = 2024u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in 1..=8 {
            for _ in 0..5 {
                let a = DMatrix::from_fn(n, n, |_, _| rnd());
                let b = DVector::from_fn(n, |_, _| rnd());
                let g = DVector::from_fn(n, |_, _| rnd());
                let gamma = rnd();
                let r = design_report(&a, &b, &g, gamma).unwrap();
                assert!(r.theorem1_holds, "n={n}: error {}", r.theorem1_error);
                assert!(r.as_zero_eigenvalue.norm() < 1e-8 * (1.0 + a.norm()));
            }
        }
    }

    #[test]
    fn theorem1_holds_for_a_deadbeat_surface_whose_hypotheses_fail() {
        // All of A_s's assignable eigenvalues at 0 and γ = 0: A_eq is nilpotent (singular, one distinct
        // eigenvalue). Its computed eigenvalues scatter by eps^(1/n), the polynomial check does not.
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 2.0, 0.0, 1.0, 0.0, 1.0, 3.0, 0.0, 1.0, 0.0, 1.0, 2.0, 0.5, 1.0, 0.0, 1.0,
            ],
        );
        let b = DVector::from_column_slice(&[0.0, 0.0, 1.0, 1.0]);
        let g = crate::place_g(&a, &b, &[Complex::new(0.0, 0.0); 3]).unwrap();
        let r = design_report(&a, &b, &g, 0.0).unwrap();
        assert!(r.theorem1_holds, "{}", r.theorem1_error);
        assert!(!r.aeq_nonsingular);
        assert!(r.aeq_distinct < 3, "{}", r.aeq_distinct);
    }

    #[test]
    fn g_orthogonal_to_b_is_rejected() {
        let a = DMatrix::identity(2, 2);
        let b = DVector::from_column_slice(&[1.0, 0.0]);
        let g = DVector::from_column_slice(&[0.0, 1.0]);
        let e = sliding_matrix(&a, &b, &g).unwrap_err();
        assert!(e.to_string().contains("G B = 0.000000e0"), "{e}");
    }

    #[test]
    fn the_two_forms_of_3_12_agree() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 8.0, 7.0]);
        let b = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let g = DVector::from_column_slice(&[3.42, 0.995, -1.47]);
        let gb = g.dot(&b);
        let bg = &b * g.transpose() / gb;
        let lhs = equivalent_matrix(&a, &b, &g, 0.75).unwrap();
        let rhs = sliding_matrix(&a, &b, &g).unwrap() + bg * 0.75;
        assert!((lhs - rhs).norm() < 1e-12);
    }

    #[test]
    fn theorem1_check_does_not_fail_on_scale() {
        // Regression: with ‖A‖ ≈ 7e4 the absolute-size tolerance reported Theorem 1 as failing on a well-posed
        // design. The check must hold for c·A for every c (the theorem is exact), designed with place_g.
        let mut seed = 77u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in 2..=7 {
            for c in [1e-6, 1.0, 7e4, 1e8, 1e12] {
                let a = DMatrix::from_fn(n, n, |_, _| rnd() * c);
                let b = DVector::from_fn(n, |_, _| rnd());
                let g = DVector::from_fn(n, |_, _| rnd());
                let r = design_report(&a, &b, &g, 0.5).unwrap();
                assert!(r.theorem1_holds, "n={n} c={c}: error {:e}", r.theorem1_error);
            }
        }
    }
}
