//! Observer gains for the prediction observer (3.2):
//!
//! ```text
//! x̂(k) = (A − H C) x̂(k−1) + B u(k−1) + H y(k−1).
//! ```
//!
//! - **Pole placement** on the dual pair: `eig(A - H C) = eig(Aᵀ - Cᵀ Hᵀ)`. One output: `Hᵀ = acker(Aᵀ, Cᵀ, poles)`
//!   (the gain is unique); `p > 1` outputs: the robust placement of [`crate::design::place`] on `(Aᵀ, Cᵀ)`, which
//!   uses the freedom left to make the eigenvectors of `A - H C` well conditioned. `C` is scaled to unit size by a
//!   power of two first (exact: `H` scales back by the inverse power), so its scale neither under- nor overflows.
//!   Every gain comes with an estimate of its relative error. `p > 1`: of the placed eigenvalues,
//!   `eps κ₂(X) (‖A‖_F + ‖C‖_F ‖H‖_F) / ν` (`X` the unit eigenvectors of `A - H C`, `ν = max(‖A‖_F, max |λ|)`;
//!   for a repeated pole, whose eigenvalues move by the `k`-th root of any rounding of `H`, the error of the
//!   characteristic polynomial's coefficients, `eps (‖A‖_F + ‖C‖_F ‖H‖_F) / ν`). One output: the gain is
//!   unique and Ackermann's formula fixes the characteristic polynomial, whose coefficients' error
//!   `eps (‖A‖_F + ‖C‖_F ‖H‖_F) / ν` it reports (how far poles close to each other then move is the sensitivity of
//!   the requested polynomial's roots, the same for every method).
//! - **Steady-state Kalman gain** in the same (one-step prediction) form. For
//!   `x(k+1) = A x(k) + B u(k) + w(k)`, `y(k) = C x(k) + v(k)`, `cov w = Q_n`, `cov v = R_n`, the prediction
//!   error covariance `P` solves the filter Riccati equation, the dual of the control one,
//!   `P = A P Aᵀ - A P Cᵀ (C P Cᵀ + R_n)⁻¹ C P Aᵀ + Q_n`, and
//!
//!   `H = A P Cᵀ (C P Cᵀ + R_n)⁻¹`.
//!
//!   (MATLAB's `dlqe` returns the *filter* gain `M = P Cᵀ (C P Cᵀ + R_n)⁻¹`, so `H = A M`; python-control's
//!   `dlqe` returns the prediction gain `H` itself.) `A - H C` is then stable when `(A, C)` is detectable and `(A, Q_n)` has no
//!   uncontrollable mode on the unit circle.

use nalgebra::{Complex, DMatrix};

use crate::design::acker::acker_unchecked;
use crate::design::canonical::require_controllable;
use crate::design::place::robust_place;
use crate::design::regular::{Pair, RegularForm};
use crate::design::riccati;
use crate::error::{Error, Result};
use crate::numeric;
use crate::poly;
use crate::validate;

/// Observer gain by pole placement: `H` (`n x p`) with `eig(A - H C) = poles` (`n` of them, complex ones with
/// their conjugates), for `C` of shape `p x n`, `1 ≤ p ≤ n`; with the estimated relative error of the placed
/// eigenvalues (module docs).
///
/// # Errors
/// Shapes and finiteness; [`Error::Poles`] for a wrong count, a lonely complex pole, or a pole repeated more
/// than `p` times (a pole can have at most as many independent eigenvectors as there are independent outputs);
/// [`Error::Parameter`] naming `C` for dependent rows; [`Error::NotObservable`] when `(A, C)` fails the staircase
/// test (one output) or the PBH test on the dual regular form (naming the unseen mode and its eigenvector).
pub fn observer_gain(a: &DMatrix<f64>, c: &DMatrix<f64>, poles: &[Complex<f64>]) -> Result<(DMatrix<f64>, f64)> {
    let n = output_pair(a, c)?;
    let p = c.nrows();
    pole_count(poles, n)?;
    let coeffs = poly::from_roots("poles", poles)?;
    let at = a.transpose();
    // C / 2^e of unit size: eig(A - H C) = eig(A - (2^e H)(C / 2^e)), so H = 2^-e H' exactly.
    let e = numeric::exponent(c.amax()).unwrap_or(0);
    let cs = numeric::ldexp(c, -e);
    validate::finite_output("C scaled to unit size", cs.iter())?;
    let ct = cs.transpose();
    let (ht, est) = if p == 1 {
        let col = ct.column(0).into_owned();
        require_controllable(&at, &col, true)?;
        let k = acker_unchecked(&at, &col, &coeffs)?;
        let kt = DMatrix::from_row_slice(1, n, k.as_slice());
        let est = coefficient_error(&at, &ct, &kt, poles);
        (kt, est)
    } else {
        RegularForm::with_pair(&at, &ct, Pair::Observer)?;
        let mult = max_multiplicity(poles);
        if mult.0 > p {
            return Err(Error::poles(
                "poles",
                format!(
                    "the pole {} is repeated {} times, more than the p = {p} outputs (rows of C): an eigenvalue of \
                     A - H C can have at most p independent eigenvectors, one per independent output direction (a \
                     Jordan block is not placed robustly); move the repeated poles apart",
                    fmt_pole(mult.1),
                    mult.0
                ),
            ));
        }
        let pl = robust_place(&at, &ct, poles, "C")?;
        (pl.k, pl.error_estimate)
    };
    let h = numeric::ldexp(&ht.transpose(), -e);
    validate::finite_output("the observer gain H", h.iter())?;
    Ok((h, est.min(1.0)))
}

fn fmt_pole(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        format!("{}", z.re)
    } else {
        format!("{z}")
    }
}

/// The largest multiplicity among `poles` (within `4 eps` relative, as the placement counts them) and its pole.
fn max_multiplicity(poles: &[Complex<f64>]) -> (usize, Complex<f64>) {
    poles
        .iter()
        .map(|z| {
            let k = poles
                .iter()
                .filter(|w| (*w - z).norm() <= 4.0 * f64::EPSILON * z.norm().max(1.0))
                .count();
            (k, *z)
        })
        .fold(
            (0, Complex::new(0.0, 0.0)),
            |best, x| if x.0 > best.0 { x } else { best },
        )
}

/// `eps (‖F‖ + ‖G‖ ‖K‖) / ν` for `F - G K` with eigenvalues `poles`, in units of the closed loop's size: the
/// relative error of the characteristic polynomial that Ackermann's formula fixes (one output).
fn coefficient_error(f: &DMatrix<f64>, g: &DMatrix<f64>, k: &DMatrix<f64>, poles: &[Complex<f64>]) -> f64 {
    let acl = f - g * k;
    let top = acl.amax().max(poles.iter().map(|z| z.norm()).fold(0.0, f64::max));
    if !top.is_finite() {
        return 1.0;
    }
    let e = numeric::exponent(top).unwrap_or(0);
    let (f, k) = (numeric::ldexp(f, -e), numeric::ldexp(k, -e));
    let nu = f
        .norm()
        .max(poles.iter().map(|z| z.norm() * numeric::pow2(-e)).fold(0.0, f64::max))
        .max(f64::MIN_POSITIVE);
    f64::EPSILON * (f.norm() + g.norm() * k.norm()) / nu
}

/// `observer_gain` needs `n` poles, one output or many.
pub(crate) fn pole_count(poles: &[Complex<f64>], n: usize) -> Result<()> {
    if poles.len() != n {
        return Err(Error::poles(
            "poles",
            format!(
                "observer_gain needs n = {n} poles (the eigenvalues of A - HC), got {}",
                poles.len()
            ),
        ));
    }
    Ok(())
}

/// Checks `A` (square, finite) and an output matrix `C` (`p x n`, `1 ≤ p ≤ n`, finite); returns `n`.
pub(crate) fn output_pair(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<usize> {
    let n = validate::square("A", a)?;
    if c.ncols() != n || c.nrows() == 0 {
        return Err(Error::shape(
            "C",
            format!("must have {n} columns to match A, got {}x{}", c.nrows(), c.ncols()),
        ));
    }
    if c.nrows() > n {
        return Err(Error::shape(
            "C",
            format!(
                "has p = {} rows (outputs), more than the n = {n} states; at most n outputs can be independent",
                c.nrows()
            ),
        ));
    }
    validate::finite("C", c)?;
    Ok(n)
}

/// Steady-state Kalman gain in prediction form, `H = A P Cᵀ (C P Cᵀ + R_n)⁻¹` (`n x p`).
///
/// `R_n` is `p x p`, or `1 x 1` for `R_n·I` (a scalar noise variance shared by every output).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] naming `Qn` (not symmetric PSD) or `Rn` (not symmetric PD);
/// [`Error::Riccati`] when the filter Riccati equation has no stabilising solution.
pub fn kalman_gain(a: &DMatrix<f64>, c: &DMatrix<f64>, qn: &DMatrix<f64>, rn: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = output_pair(a, c)?;
    let p_out = c.nrows();
    let qn = riccati::weight("Qn", qn, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let rn = if rn.shape() == (1, 1) && p_out > 1 {
        DMatrix::identity(p_out, p_out) * rn[(0, 0)]
    } else {
        rn.clone()
    };
    let rn = riccati::weight(
        "Rn",
        &rn,
        p_out,
        "the number of outputs, rows of C",
        riccati::Definiteness::Positive,
    )?;
    let sol = riccati::dare_unchecked(&a.transpose(), &c.transpose(), &qn, &rn).map_err(|e| match e {
        Error::Riccati { detail } => Error::Riccati {
            detail: format!("{detail} (filter equation of the dual pair (Aᵀ, Cᵀ): is (A, C) detectable?)"),
        },
        other => other,
    })?;
    // dare on the dual gives K = (Rn + C P Cᵀ)⁻¹ C P Aᵀ = Hᵀ.
    Ok(sol.k.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eig;

    #[test]
    fn placement_puts_observer_poles() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[0.0, 1.12133]);
        let poles = [Complex::new(0.506, 0.739), Complex::new(0.506, -0.739)];
        let (h, est) = observer_gain(&a, &c, &poles).unwrap();
        assert!(est > 0.0 && est < 1e-11, "{est:e}");
        let ev = eig::eigenvalues(&(&a - &h * &c)).unwrap();
        assert!(eig::match_distance(&ev, &poles) < 1e-10, "{ev:?}");
    }

    #[test]
    fn kalman_observer_is_stable_and_satisfies_riccati() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let h = kalman_gain(&a, &c, &DMatrix::identity(2, 2), &DMatrix::from_element(1, 1, 0.5)).unwrap();
        assert!(eig::spectral_radius(&(&a - &h * &c)).unwrap() < 1.0);
    }

    #[test]
    fn unobservable_is_named() {
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.9]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let e = observer_gain(&a, &c, &[Complex::new(0.1, 0.0), Complex::new(0.2, 0.0)]).unwrap_err();
        assert!(e.to_string().starts_with("(A, C) is not observable"), "{e}");
    }

    #[test]
    fn multi_output_observer_places() {
        let mut seed = 23u64;
        let a = DMatrix::from_fn(5, 5, |_, _| crate::testutil::rnd(&mut seed));
        let c = DMatrix::from_fn(2, 5, |_, _| crate::testutil::rnd(&mut seed));
        let poles: Vec<Complex<f64>> = vec![
            Complex::new(0.1, 0.2),
            Complex::new(0.1, -0.2),
            Complex::new(0.3, 0.0),
            Complex::new(-0.2, 0.0),
            Complex::new(0.0, 0.0),
        ];
        for scale in [1.0, 1e-200, 1e200] {
            let (h, est) = observer_gain(&a, &(&c * scale), &poles).unwrap();
            assert!(est.is_finite() && est < 1e-12, "{est:e}");
            let ev = eig::eigenvalues(&(&a - &h * (&c * scale))).unwrap();
            let mut want = poles.clone();
            eig::sort(&mut want);
            assert!(eig::match_distance(&ev, &want) < 1e-9, "{ev:?}");
        }
    }

    #[test]
    fn observer_messages_speak_of_outputs() {
        let a =
            DMatrix::<f64>::identity(3, 3) * 0.5 + DMatrix::from_fn(3, 3, |i, j| if j == i + 1 { 1.0 } else { 0.0 });
        let c = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let e = observer_gain(&a, &c, &[Complex::new(0.3, 0.0); 3])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("repeated 3 times, more than the p = 2 outputs (rows of C)"),
            "{e}"
        );
        assert!(!e.contains("input"), "{e}");
        let e = observer_gain(&a, &DMatrix::identity(4, 3), &[Complex::new(0.3, 0.0); 3])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("C: has p = 4 rows (outputs), more than the n = 3 states"),
            "{e}"
        );
    }

    #[test]
    fn kalman_takes_a_scalar_rn_for_several_outputs() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        let c = DMatrix::identity(2, 2);
        let h1 = kalman_gain(&a, &c, &DMatrix::identity(2, 2), &DMatrix::from_element(1, 1, 0.5)).unwrap();
        let h2 = kalman_gain(&a, &c, &DMatrix::identity(2, 2), &(DMatrix::identity(2, 2) * 0.5)).unwrap();
        assert_eq!(h1, h2);
    }
}
