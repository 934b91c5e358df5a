//! The equivalent matrices of Sections 3.3–3.4, Theorem 1, and Conditions 1 and 2, for `m ≥ 1` inputs.
//!
//! ```text
//! A_s  = (I − B G / (G B)) A                                  (3.11)
//! A_eq = A − B G (A − γ I) / (G B) = A_s + γ B G / (G B)      (3.12),    γ = 1 − K/φ,
//! ```
//!
//! and for `B` (`n x m`), `G` (`m x n`), `Γ = diag(γᵢ)`, `γᵢ = 1 - Kᵢ/φᵢ` (the law channel by channel inside the
//! boundary layer) the same with `(G B)⁻¹`:
//!
//! ```text
//! A_eq = A - B (G B)⁻¹ (G A - Γ G),      A_s = A_eq(Γ = 0) = A - B (G B)⁻¹ G A.
//! ```
//!
//! Both are formed by one routine ([`equivalent_matrix`]; [`sliding_matrix`] is `Γ = 0`), with `G B` checked and
//! inverted once by [`validate::surface_gb_matrix`], the check the loop uses.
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
//! For `m ≥ 1` the same argument with the projector `B (G B)⁻¹ G`: `G A_eq = Γ G`, `G A_s = 0`, and
//! `det(λI - A_eq) = ∏(λ - γᵢ) · det(λI - A_s) / λᵐ`, so `A_s` has (at least) `m` zero eigenvalues.
//!
//! **Condition 1** (Furuta): the matrix `A - BG/(GB)(A - I)` is `A_eq` at `γ = 1`, so by Theorem 1 one of its
//! eigenvalues is exactly 1 whatever `G` is; read literally the condition could never hold. We read it, as its
//! use in Section 3.1 requires, as: *its other `n-m` eigenvalues* (those of `A_s` without its `m` zeros) lie
//! inside the unit circle. **Condition 2**: every eigenvalue of `A_eq` lies inside the unit circle (this adds
//! `|γᵢ| < 1`, that is `0 < Kᵢ < 2φᵢ`). Theorem 2 (Condition 1 implies Condition 2 when `|γᵢ| < 1`) follows.

use nalgebra::{Complex, DMatrix};

use crate::design::surface::inputs;
use crate::eig;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

pub use crate::validate::SURFACE_TOL;
/// Tolerance of the Theorem 1 check, relative to the size of the characteristic-polynomial coefficients.
pub const THEOREM1_TOL: f64 = 1e-9;

/// Validates `(A, B, G)` (`G` of shape `m x n`) and returns `(n, m, (G B)⁻¹)` (row-major), `G B` checked by
/// [`validate::surface_gb_matrix`].
fn validate_surface(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>) -> Result<(usize, usize, Vec<f64>)> {
    let (n, m) = inputs(a, b)?;
    if m == 1 && g.nrows() == 1 {
        validate::slice_len("G", g.as_slice(), n, "the order of A")?;
    } else if m == 1 {
        return Err(Error::shape(
            "G",
            format!(
                "must be a vector of shape (n,) or (1, n), got shape ({}, {})",
                g.nrows(),
                g.ncols()
            ),
        ));
    } else {
        validate::exact("G", g, m, n, "one row per input, one column per state")?;
    }
    let (_, inv) = validate::surface_gb_matrix(g, b)?;
    Ok((n, m, inv))
}

/// `γ` of one entry per input (a single entry is broadcast), each finite.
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
        let at = if m == 1 { String::new() } else { format!("entry {i} ") };
        return Err(Error::parameter("gamma", format!("{at}must be finite, got {}", g[i])));
    }
    Ok(g)
}

/// `A - B (G B)⁻¹ (G A - Γ G)` from the checked `(G B)⁻¹` (row-major) and `Γ`.
fn layer(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, inv: &[f64], gam: &[f64]) -> DMatrix<f64> {
    let m = b.ncols();
    let mut row = g * a;
    for (i, gi) in gam.iter().enumerate() {
        if *gi != 0.0 {
            let r = row.row(i) - g.row(i) * *gi;
            row.set_row(i, &r);
        }
    }
    let x = DMatrix::from_row_slice(m, m, inv) * row;
    a - b * x
}

/// `A_s = A - B (G B)⁻¹ G A`, equation (3.11) (`(I - B G / (G B)) A` for one input).
///
/// # Errors
/// Shapes and finiteness; [`Error::Surface`] when `G B` is singular to working precision.
pub fn sliding_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let (_, m, inv) = validate_surface(a, b, g)?;
    let out = layer(a, b, g, &inv, &vec![0.0; m]);
    validate::finite_output("A_s", out.iter())?;
    Ok(out)
}

/// `A_eq = A - B (G B)⁻¹ (G A - Γ G)`, equation (3.12), `Γ = diag(γᵢ)` (`gammas` of length 1, broadcast, or `m`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Parameter`] for a `γ` that is not finite; [`Error::Surface`].
pub fn equivalent_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, gammas: &[f64]) -> Result<DMatrix<f64>> {
    let (_, m, inv) = validate_surface(a, b, g)?;
    let gam = gammas_checked(gammas, m)?;
    let out = layer(a, b, g, &inv, &gam);
    validate::finite_output("A_eq", out.iter())?;
    Ok(out)
}

/// What Theorem 1 and Conditions 1–2 say about a surface `G` and `Γ`.
#[derive(Clone, Debug)]
pub struct DesignReport {
    /// `γᵢ = 1 - Kᵢ/φᵢ` (length `m`).
    pub gammas: Vec<f64>,
    /// Eigenvalues of `A_s` (sorted).
    pub eig_as: Vec<Complex<f64>>,
    /// Eigenvalues of `A_eq` (sorted).
    pub eig_aeq: Vec<Complex<f64>>,
    /// Theorem 1's prediction: `{γᵢ} ∪ eig(A_s)` without its `m` eigenvalues nearest zero (sorted).
    pub predicted_eig_aeq: Vec<Complex<f64>>,
    /// The `m` eigenvalues of `A_s` that Theorem 1 says are zero (those of smallest modulus).
    pub as_zero_eigenvalues: Vec<Complex<f64>>,
    /// Largest distance between `eig(A_eq)` and the prediction under the best pairing (a diagnostic: for a
    /// multiple eigenvalue it is of the order `eps^(1/k)` even when the theorem holds exactly).
    pub eigenvalue_error: f64,
    /// Theorem 1 compared where it is well conditioned, on characteristic polynomials:
    /// `max_j |coef_j(det(λI - A_eq)) - coef_j(∏(λ - γᵢ) det(λI - A_s)/λᵐ)| / (binom(n, j) ν^(n-j))` with
    /// `ν = max(1, ‖A_eq‖_F, ‖A_s‖_F, maxᵢ |γᵢ|)`, the units in which coefficient `j` is computed (so the measure
    /// does not grow with the scale of `A`).
    pub theorem1_error: f64,
    /// `theorem1_error <= THEOREM1_TOL · n · κ` with `κ = max(1, ‖B‖ ‖(G B)⁻¹‖ ‖G‖)`, the amplification of
    /// rounding by the projector `B (G B)⁻¹ G` that both matrices contain.
    pub theorem1_holds: bool,
    /// Theorem 1 part 1: the `m` lowest coefficients of `det(λI - A_s)` (zero), the largest in modulus relative
    /// to `max(1, ‖A_s‖_F)^(n-j)` (for one input `|det(A_s)| / max(1, ‖A_s‖_F)ⁿ`).
    pub as_det: f64,
    /// Hypothesis of Theorem 1: `A_eq` is nonsingular, `σ_min(A_eq) > 1e-10 σ_max(A_eq)`.
    pub aeq_nonsingular: bool,
    /// Number of distinct eigenvalues of `A_eq`, clustered within `max(1e-6, eps^(1/n))·max(1, ‖A_eq‖_F)` (the
    /// resolution at which computed eigenvalues of a defective matrix can be told apart); the theorem assumes
    /// at least `n-1` (one input).
    pub aeq_distinct: usize,
    /// Spectral radius over the `n-m` eigenvalues of `A_eq(Γ = I)` other than its `m` eigenvalues at 1.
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

/// `ev` without its `k` entries nearest `target` (taken one at a time), and those entries.
fn remove_nearest(ev: &[Complex<f64>], target: Complex<f64>, k: usize) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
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

/// The Theorem 1 measure on characteristic polynomials (lowest coefficient first):
/// `max_j |c_eq[j] - pred[j]| / (binom(n, j) ν^(n-j))`.
fn theorem1_gap(c_eq: &[f64], pred: &[f64], n: usize, nu: f64) -> f64 {
    c_eq.iter().zip(pred).enumerate().fold(0.0f64, |m, (j, (x, y))| {
        m.max((x - y).abs() / (binomial(n, j) * nu.powi((n - j) as i32)))
    })
}

/// Builds the [`DesignReport`] for `(A, B, G, Γ)` (`gammas` of length 1, broadcast, or `m`).
///
/// # Errors
/// Those of [`equivalent_matrix`]; [`Error::Numerical`] when an eigenvalue solve fails.
pub fn design_report(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, gammas: &[f64]) -> Result<DesignReport> {
    let (n, m, inv) = validate_surface(a, b, g)?;
    let gam = gammas_checked(gammas, m)?;
    let a_s = layer(a, b, g, &inv, &vec![0.0; m]);
    let a_eq = layer(a, b, g, &inv, &gam);
    let a_c1 = layer(a, b, g, &inv, &vec![1.0; m]);
    for (what, x) in [("A_s", &a_s), ("A_eq", &a_eq), ("A_eq(Γ = I)", &a_c1)] {
        validate::finite_output(what, x.iter())?;
    }
    let eig_as = eig::eigenvalues(&a_s)?;
    let eig_aeq = eig::eigenvalues(&a_eq)?;
    let eig_c1 = eig::eigenvalues(&a_c1)?;
    let (mut predicted, zeros) = remove_nearest(&eig_as, Complex::new(0.0, 0.0), m);
    predicted.extend(gam.iter().map(|v| Complex::new(*v, 0.0)));
    eig::sort(&mut predicted);
    let eigenvalue_error = eig::match_distance(&eig_aeq, &predicted);
    // Characteristic polynomials: det(λI - A_s) = λᵐ ḡ(λ) + (m lowest coefficients ≈ 0).
    let c_s = poly::charpoly(&a_s);
    let mut pred = c_s[m..].to_vec();
    for gi in &gam {
        poly::mul_monic(&mut pred, &[-gi]);
    }
    let c_eq = poly::charpoly(&a_eq);
    // Coefficient j of a characteristic polynomial is a sum of binom(n, j) principal minors of order n - j, so
    // it scales like binom(n, j) ν^(n-j) with ν the size of the matrix; compared in those units the check reads
    // the same for A and for 1e5·A (as if made on the matrices divided by ν).
    let nu = a_eq
        .norm()
        .max(a_s.norm())
        .max(gam.iter().fold(0.0f64, |x, v| x.max(v.abs())))
        .max(1.0);
    let theorem1_error = theorem1_gap(&c_eq, &pred, n, nu);
    // A_eq and A_s carry the rounding of the projector B (G B)⁻¹ G, amplified by ‖B‖ ‖(G B)⁻¹‖ ‖G‖.
    let inv_norm = inv.iter().map(|v| v * v).sum::<f64>().sqrt();
    let kappa = (b.norm() * g.norm() * inv_norm).max(1.0);
    let sn = a_s.norm().max(1.0);
    let as_det = (0..m).fold(0.0f64, |acc, j| acc.max(c_s[j].abs() / sn.powi((n - j) as i32)));
    let (c1_rest, _) = remove_nearest(&eig_c1, Complex::new(1.0, 0.0), m);
    let sv = a_eq.clone().singular_values();
    let (smin, smax) = sv
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), s| (lo.min(*s), hi.max(*s)));
    let cluster = 1e-6f64.max(f64::EPSILON.powf(1.0 / n as f64)) * a_eq.norm().max(1.0);
    let mut distinct: Vec<Complex<f64>> = Vec::new();
    for z in &eig_aeq {
        if distinct.iter().all(|w| (z - w).norm() > cluster) {
            distinct.push(*z);
        }
    }
    let condition1_radius = c1_rest.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let condition2_radius = eig_aeq.iter().map(|z| z.norm()).fold(0.0, f64::max);
    Ok(DesignReport {
        gammas: gam,
        aeq_nonsingular: smin > 1e-10 * smax,
        aeq_distinct: distinct.len(),
        eig_as,
        eig_aeq,
        predicted_eig_aeq: predicted,
        as_zero_eigenvalues: zeros,
        eigenvalue_error,
        theorem1_error,
        theorem1_holds: theorem1_error <= THEOREM1_TOL * n as f64 * kappa,
        as_det,
        condition1_radius,
        condition1: condition1_radius < 1.0,
        condition2_radius,
        condition2: condition2_radius < 1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::surface::{column, Route};
    use crate::system::row;
    use nalgebra::DVector;

    fn report(a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>, gamma: f64) -> DesignReport {
        design_report(a, &column(b), &row(g), &[gamma]).unwrap()
    }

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
                let r = report(&a, &b, &g, gamma);
                assert!(r.theorem1_holds, "n={n}: error {}", r.theorem1_error);
                assert!(r.as_zero_eigenvalues[0].norm() < 1e-8 * (1.0 + a.norm()));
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
        let g = crate::place_g(&a, &column(&b), &[Complex::new(0.0, 0.0); 3], Route::Auto)
            .unwrap()
            .row();
        let r = report(&a, &b, &g, 0.0);
        assert!(r.theorem1_holds, "{}", r.theorem1_error);
        assert!(!r.aeq_nonsingular);
        assert!(r.aeq_distinct < 3, "{}", r.aeq_distinct);
    }

    #[test]
    fn g_orthogonal_to_b_is_rejected() {
        let a = DMatrix::identity(2, 2);
        let b = DVector::from_column_slice(&[1.0, 0.0]);
        let g = DVector::from_column_slice(&[0.0, 1.0]);
        let e = sliding_matrix(&a, &column(&b), &row(&g)).unwrap_err();
        assert!(e.to_string().contains("G B = 0.000000e0"), "{e}");
    }

    #[test]
    fn the_two_forms_of_3_12_agree() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 8.0, 7.0]);
        let b = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let g = DVector::from_column_slice(&[3.42, 0.995, -1.47]);
        let gb = g.dot(&b);
        let bg = &b * g.transpose() / gb;
        let lhs = equivalent_matrix(&a, &column(&b), &row(&g), &[0.75]).unwrap();
        let rhs = sliding_matrix(&a, &column(&b), &row(&g)).unwrap() + bg * 0.75;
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
                let r = report(&a, &b, &g, 0.5);
                assert!(r.theorem1_holds, "n={n} c={c}: error {:e}", r.theorem1_error);
            }
        }
    }

    #[test]
    fn singular_gb_is_refused_for_several_inputs() {
        let a = DMatrix::<f64>::identity(3, 3);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let g = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 2.0, 2.0, 0.0]);
        let e = sliding_matrix(&a, &b, &g).unwrap_err();
        assert!(e.to_string().contains("singular to working precision"), "{e}");
    }

    #[test]
    fn wrong_gamma_count_and_g_shape_are_named() {
        let a = DMatrix::<f64>::identity(3, 3);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let g = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let e = equivalent_matrix(&a, &b, &g, &[0.1, 0.2, 0.3]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("gamma: must be a scalar or have one entry per input (m = 2)"),
            "{e}"
        );
        let e = equivalent_matrix(&a, &b, &DMatrix::zeros(1, 3), &[0.1]).unwrap_err();
        assert!(e.to_string().starts_with("G: must be 2x3"), "{e}");
        let b1 = column(&DVector::from_column_slice(&[1.0, 0.0, 0.0]));
        let e = equivalent_matrix(&a, &b1, &DMatrix::zeros(2, 3), &[0.1]).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("G: must be a vector of shape (n,) or (1, n), got shape (2, 3)"),
            "{e}"
        );
        let e = sliding_matrix(
            &a,
            &column(&DVector::from_column_slice(&[1.0, 0.0])),
            &DMatrix::zeros(1, 3),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("B: must have length 3 to match the order of A, got 2"),
            "{e}"
        );
        let e = equivalent_matrix(
            &a,
            &column(&DVector::from_column_slice(&[1.0, 0.0, 0.0])),
            &DMatrix::zeros(1, 2),
            &[0.1],
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("G: must have length 3"), "{e}");
    }
}
