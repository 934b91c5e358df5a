//! The two sliding-hyperplane designs of Section 3.5: `place_g` (3.5.1) and `lqsmc` (3.5.2).
//!
//! Both work in the controller-canonical coordinates `x = T w` of [`CanonicalForm`], where the sliding motion
//! `s = G T w = 0` of the first `n-1` states is the state-feedback system
//!
//! ```text
//! w₁(k+1) = A₁₁ w₁(k) + A₁₂ w₂(k),    w₂ = −F w₁,
//! ```
//!
//! with the normalisation `G T = [F | 1]`, so `G = [F | 1] T⁻¹`. By Theorem 1 the eigenvalues of `A₁₁ - A₁₂F`
//! are those of `A_s` (3.11) other than its zero, and `A_eq` (3.12) adds `γ = 1 - K/φ`.
//!
//! - `place_g`: `F = acker(A₁₁, A₁₂, poles)` — the `n-1` eigenvalues of `A_s` are placed where asked.
//! - `lqsmc`: with `T'QT = [[Q₁₁, Q₁₂], [Q₂₁, Q₂₂]]`, `Q̂ = Q₁₁ - Q₁₂Q₂₂⁻¹Q₂₁`, `Â = A₁₁ - A₁₂Q₂₂⁻¹Q₂₁`, the LQ
//!   gain `K_lq = dlqr(Â, A₁₂, Q̂, Q₂₂)` and `F = K_lq + Q₂₂⁻¹Q₂₁` minimise `Σ x̃ᵀ Q x̃` over the sliding motion.
//!
//! These are the appendix routines `place_g.m` and `lqsmc.m` step for step, with `inv(T)` replaced by a solve.

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, Const, DMatrix, DVector, DefaultAllocator, Dim, DimMin, Dyn, OMatrix, SMatrix, U1};

use crate::design::acker::acker_unchecked;
use crate::design::canonical::CanonicalForm;
use crate::design::riccati;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

/// Relative size `Q₂₂ / ‖T'QT‖_F` at or below which `lqsmc` rejects the weight.
pub const Q22_TOL: f64 = 1e-12;

/// Eigenvalue-assignment surface (Section 3.5.1, appendix `place_g.m`).
///
/// `poles` are the `n-1` desired eigenvalues of `A_s` (and of `A_eq` besides `γ`); complex ones need their
/// conjugates. Returns `G` (length `n`) with `G T = [F | 1]`.
///
/// # Errors
/// Shapes and finiteness; [`Error::Poles`] for a count other than `n-1` or a lonely complex pole;
/// [`Error::NotControllable`].
pub fn place_g(a: &DMatrix<f64>, b: &DVector<f64>, poles: &[Complex<f64>]) -> Result<DVector<f64>> {
    let n = crate::design::canonical::validate_pair(a, b)?;
    if poles.len() + 1 != n {
        return Err(Error::poles(
            "poles",
            format!(
                "place_g needs n - 1 = {} poles (the eigenvalues of A_s other than its zero; the last eigenvalue \
                 of A_eq is γ = 1 - K/φ), got {}",
                n - 1,
                poles.len()
            ),
        ));
    }
    let c = poly::from_roots("poles", poles)?;
    let cf = CanonicalForm::new(a, b)?;
    let g = place_g_canonical(&cf, &c)?;
    validate::finite_output("the surface G", g.iter())?;
    Ok(g)
}

/// `place_g` on a computed canonical form and desired polynomial coefficients (`n-1` of them).
pub fn place_g_canonical(cf: &CanonicalForm, c: &[f64]) -> Result<DVector<f64>> {
    let n = cf.n();
    let f = if n == 1 {
        DVector::zeros(0)
    } else {
        acker_unchecked(&cf.a11(), &cf.a12(), c)?
    };
    cf.surface_from_f(f.as_slice())
}

/// LQ-optimal surface (Section 3.5.2, appendix `lqsmc.m`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] when `Q` is not symmetric positive semidefinite or its transformed
/// corner `Q₂₂ = (TᵀQT)_{nn}` is not positive; [`Error::NotControllable`]; [`Error::Riccati`] when the reduced
/// LQ problem has no stabilising solution.
pub fn lqsmc(a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>) -> Result<DVector<f64>> {
    let n = crate::design::canonical::validate_pair(a, b)?;
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let cf = CanonicalForm::new(a, b)?;
    let g = lqsmc_canonical(&cf, &q)?;
    validate::finite_output("the surface G", g.iter())?;
    Ok(g)
}

/// `lqsmc` on a computed canonical form and a validated, symmetric `Q`.
///
/// Orders 2 to 9 (reduced problems of order 1 to 8) run on stack-allocated fixed-size matrices, the rest on
/// heap matrices; both are `lqsmc_generic`, the same arithmetic.
pub fn lqsmc_canonical(cf: &CanonicalForm, q: &DMatrix<f64>) -> Result<DVector<f64>> {
    macro_rules! fixed {
        ($(($n:literal, $m:literal)),*) => {
            match cf.n() {
                $($n => {
                    let fix = |x: &DMatrix<f64>| SMatrix::<f64, $n, $n>::from_iterator(x.iter().cloned());
                    return lqsmc_generic(cf, &fix(&cf.t), &fix(&cf.aw), &fix(q), Const::<$m>);
                })*
                _ => {}
            }
        };
    }
    fixed!((2, 1), (3, 2), (4, 3), (5, 4), (6, 5), (7, 6), (8, 7), (9, 8));
    let m = Dyn(cf.n().saturating_sub(1));
    lqsmc_generic(cf, &cf.t, &cf.aw, q, m)
}

/// The steps of [`lqsmc_canonical`] for `T`, `A_w` and `Q` of order `D`, with `m = n - 1` of dimension `M`.
fn lqsmc_generic<D, M>(
    cf: &CanonicalForm,
    t: &OMatrix<f64, D, D>,
    aw: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
    m: M,
) -> Result<DVector<f64>>
where
    D: Dim,
    M: DimMin<M, Output = M>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<M, M>
        + Allocator<M, U1>
        + Allocator<U1, M>
        + Allocator<M>
        + Allocator<U1, U1>
        + Allocator<U1>,
{
    let n = t.nrows();
    // The surface does not depend on the scale of Q: work with Q / 2^e of unit size (exact), so that neither
    // 1e-170·Q nor 1e170·Q under- or overflows in T'QT and its norms.
    let q = riccati::ldexp(q, -riccati::exponent(q.amax()).unwrap_or(0));
    let qw = t.tr_mul(&(&q * t));
    let qw = (&qw + qw.transpose()) * 0.5;
    let q22 = qw[(n - 1, n - 1)];
    if !(q22 > Q22_TOL * qw.norm()) {
        return Err(Error::weight(
            "Q",
            format!(
                "the transformed weight T'QT must have a positive last diagonal entry Q22 (it weights the state \
                 the surface normalises to 1), got Q22 = {q22:.6e}"
            ),
        ));
    }
    if n == 1 {
        return cf.surface_from_f(&[]);
    }
    let mm = m.value();
    let q11: OMatrix<f64, M, M> = qw.generic_view((0, 0), (m, m)).into_owned();
    let q12: OMatrix<f64, M, U1> = qw.generic_view((0, mm), (m, U1)).into_owned(); // (n-1) x 1
    let q21_over = q12.transpose() / q22; // Q₂₂⁻¹ Q₂₁, 1 x (n-1)
    let qhat = &q11 - &q12 * &q21_over;
    let qhat = (&qhat + qhat.transpose()) * 0.5;
    let a11: OMatrix<f64, M, M> = aw.generic_view((0, 0), (m, m)).into_owned();
    let a12: OMatrix<f64, M, U1> = aw.generic_view((0, mm), (m, U1)).into_owned();
    let ahat = a11 - &a12 * &q21_over;
    let r = OMatrix::<f64, U1, U1>::new(q22);
    let sol = riccati::dare_generic(&ahat, &a12, &qhat, &r)?;
    let f = sol.k + q21_over;
    cf.surface_from_f(f.as_slice())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::equivalent;
    use crate::eig;

    use crate::testutil::thesis;

    fn round4(v: &DVector<f64>) -> Vec<f64> {
        v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
    }

    #[test]
    fn section_3_5_1_example() {
        let (a, b) = thesis();
        let g = place_g(&a, &b, &[Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)]).unwrap();
        assert_eq!(round4(&g), vec![3.42, 0.995, -1.47]);
        let aeq = equivalent::equivalent_matrix(&a, &b, &g, 0.75).unwrap();
        let ev = eig::eigenvalues(&aeq).unwrap();
        let want = [Complex::new(0.1, 0.0), Complex::new(0.75, 0.0), Complex::new(0.8, 0.0)];
        assert!(eig::match_distance(&ev, &want) < 1e-10, "{ev:?}");
    }

    #[test]
    fn section_3_5_2_example() {
        let (a, b) = thesis();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let g = lqsmc(&a, &b, &q).unwrap();
        assert_eq!(round4(&g), vec![2.3035, 0.6859, -0.8917]);
        let ev = eig::eigenvalues(&equivalent::equivalent_matrix(&a, &b, &g, 0.75).unwrap()).unwrap();
        let printed: Vec<f64> = ev.iter().map(|z| (z.re * 1e4).round() / 1e4).collect();
        assert_eq!(printed, vec![-0.3846, 0.2081, 0.75]);
    }

    #[test]
    fn normalisation_g_t_is_f_one() {
        let (a, b) = thesis();
        let g = place_g(&a, &b, &[Complex::new(0.2, 0.3), Complex::new(0.2, -0.3)]).unwrap();
        let cf = CanonicalForm::new(&a, &b).unwrap();
        let gt = cf.t.tr_mul(&g);
        assert!((gt[2] - 1.0).abs() < 1e-12, "{gt}");
    }

    #[test]
    fn q22_not_positive_is_rejected() {
        let (a, b) = thesis();
        let e = lqsmc(&a, &b, &DMatrix::zeros(3, 3)).unwrap_err();
        assert!(e.to_string().contains("Q22"), "{e}");
    }

    #[test]
    fn fixed_size_and_heap_paths_agree_on_either_side_of_the_boundary() {
        // `lqsmc_canonical` runs orders 2 to 9 on fixed-size matrices and larger ones on the heap. On the fixed
        // orders the heap path gives the same surface up to round-off; on orders 9 and 10 (either side of the
        // boundary) both paths design a stable sliding motion normalised to `G T = [F | 1]`.
        let mut seed = 11u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in [2usize, 3, 4, 8, 9, 10] {
            let (a, b, cf) = loop {
                let a = DMatrix::from_fn(n, n, |_, _| rnd() / (n as f64).sqrt());
                let b = DVector::from_fn(n, |_, _| rnd());
                if let Ok(cf) = CanonicalForm::new(&a, &b) {
                    if cf.cond < 1e5 {
                        break (a, b, cf);
                    }
                }
            };
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
            let g = lqsmc_canonical(&cf, &q).unwrap();
            let heap = lqsmc_generic(&cf, &cf.t, &cf.aw, &q, Dyn(n - 1)).unwrap();
            let diff = (&g - &heap).norm() / g.norm();
            assert!(diff < 1e-13 * cf.cond, "n = {n}: the paths differ by {diff:e}");
            assert!((cf.t.tr_mul(&g)[n - 1] - 1.0).abs() < 1e-9, "n = {n}");
            let report = equivalent::design_report(&a, &b, &g, 0.5).unwrap();
            assert!(
                report.condition1_radius < 1.0,
                "n = {n}: radius {}",
                report.condition1_radius
            );
        }
    }

    #[test]
    fn wrong_count_for_place_g() {
        let (a, b) = thesis();
        let e = place_g(&a, &b, &[Complex::new(0.1, 0.0); 3]).unwrap_err();
        assert!(e.to_string().contains("n - 1 = 2 poles"), "{e}");
    }
}

#[cfg(test)]
mod properties {
    //! Property tests on random systems: the designed spectra are where Theorem 1 says, for both designs.
    use super::*;
    use crate::design::equivalent;
    use proptest::prelude::*;

    /// A random pair `(A, b)` of order 2 to 6 with entries in [-1, 1].
    fn system() -> impl Strategy<Value = (DMatrix<f64>, DVector<f64>)> {
        (2usize..=6).prop_flat_map(|n| {
            (
                prop::collection::vec(-1.0f64..1.0, n * n),
                prop::collection::vec(-1.0f64..1.0, n),
            )
                .prop_map(move |(a, b)| (DMatrix::from_row_slice(n, n, &a), DVector::from_column_slice(&b)))
        })
    }

    fn well_conditioned(a: &DMatrix<f64>, b: &DVector<f64>) -> bool {
        CanonicalForm::new(a, b).map(|cf| cf.cond < 1e6).unwrap_or(false)
    }

    proptest! {
        // A fixed seed: CI runs the same 300 cases every time (and `failure_persistence` stays off).
        #![proptest_config(ProptestConfig {
            cases: 300,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261212),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn place_g_gives_a_eq_the_characteristic_polynomial_of_poles_and_gamma(
            (a, b) in system(),
            gamma in -0.9f64..0.9,
        ) {
            prop_assume!(well_conditioned(&a, &b));
            let n = a.nrows();
            let mut want: Vec<Complex<f64>> =
                (0..n - 1).map(|i| Complex::new(-0.8 + 1.5 * i as f64 / n as f64, 0.0)).collect();
            let g = place_g(&a, &b, &want).unwrap();
            want.push(Complex::new(gamma, 0.0));
            // Compared on coefficients: eigenvalues of the non-normal A_eq amplify round-off by their own
            // condition numbers, the coefficients only by κ(T).
            let got = poly::charpoly(&equivalent::equivalent_matrix(&a, &b, &g, gamma).unwrap());
            let expect = poly::from_roots("poles", &want).unwrap();
            let cond = CanonicalForm::new(&a, &b).unwrap().cond;
            let err = got.iter().zip(&expect).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            prop_assert!(err < 1e-13 * cond * (1.0 + a.norm()).powi(n as i32), "err {err:e} cond {cond:e}");
        }

        #[test]
        fn lqsmc_sliding_motion_is_stable_and_normalised((a, b) in system(), d in prop::collection::vec(0.1f64..10.0, 6)) {
            prop_assume!(well_conditioned(&a, &b));
            let n = a.nrows();
            let q = DMatrix::from_diagonal(&DVector::from_column_slice(&d[..n]));
            let g = lqsmc(&a, &b, &q).unwrap();
            let cf = CanonicalForm::new(&a, &b).unwrap();
            prop_assert!((cf.t.tr_mul(&g)[n - 1] - 1.0).abs() < 1e-9);
            let report = equivalent::design_report(&a, &b, &g, 0.5).unwrap();
            prop_assert!(report.theorem1_holds);
            // The n-1 eigenvalues of A_s besides its zero are the LQ-optimal closed loop: inside the unit circle.
            prop_assert!(report.condition1_radius < 1.0, "radius {}", report.condition1_radius);
        }
    }
}
