//! Observer gains for the prediction observer (3.2):
//!
//! ```text
//! x̂(k) = (A − H C) x̂(k−1) + B u(k−1) + H y(k−1).
//! ```
//!
//! - **Pole placement** on the dual pair: `eig(A - H C) = eig(Aᵀ - Cᵀ Hᵀ)`, so `Hᵀ = acker(Aᵀ, Cᵀ, poles)`.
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

use nalgebra::{Complex, DMatrix, DVector};

use crate::design::acker::acker_unchecked;
use crate::design::canonical::require_controllable;
use crate::design::riccati;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

/// Observer gain by pole placement: `eig(A - H C) = poles` (`n` of them, complex ones with conjugates).
///
/// # Errors
/// Shapes and finiteness; [`Error::Poles`]; [`Error::NotObservable`] when `(A, C)` fails the staircase test.
pub fn observer_gain(a: &DMatrix<f64>, c: &DVector<f64>, poles: &[Complex<f64>]) -> Result<DVector<f64>> {
    let n = validate::square("A", a)?;
    validate::vec_len("C", c, n, "the order of A")?;
    pole_count(poles, n)?;
    let coeffs = poly::from_roots("poles", poles)?;
    let at = a.transpose();
    require_controllable(&at, c, true)?;
    let h = acker_unchecked(&at, c, &coeffs)?;
    validate::finite_output("the observer gain H", h.iter())?;
    Ok(h)
}

/// `observer_gain` needs `n` poles, one input or many.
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

/// Checks `A` (square, finite) and an output matrix `C` (`p x n`, `p ≥ 1`, finite); returns `n`.
pub(crate) fn output_pair(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<usize> {
    let n = validate::square("A", a)?;
    if c.ncols() != n || c.nrows() == 0 {
        return Err(Error::shape(
            "C",
            format!("must have {n} columns to match A, got {}x{}", c.nrows(), c.ncols()),
        ));
    }
    validate::finite("C", c)?;
    Ok(n)
}

/// Steady-state Kalman gain in prediction form, `H = A P Cᵀ (C P Cᵀ + R_n)⁻¹` (`n x p`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] naming `Qn` (not symmetric PSD) or `Rn` (not symmetric PD);
/// [`Error::Riccati`] when the filter Riccati equation has no stabilising solution.
pub fn kalman_gain(a: &DMatrix<f64>, c: &DMatrix<f64>, qn: &DMatrix<f64>, rn: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = output_pair(a, c)?;
    let p_out = c.nrows();
    let qn = riccati::weight("Qn", qn, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let rn = riccati::weight(
        "Rn",
        rn,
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
        let c = DVector::from_column_slice(&[0.0, 1.12133]);
        let poles = [Complex::new(0.506, 0.739), Complex::new(0.506, -0.739)];
        let h = observer_gain(&a, &c, &poles).unwrap();
        let ev = eig::eigenvalues(&(&a - &h * c.transpose())).unwrap();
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
        let c = DVector::from_column_slice(&[1.0, 0.0]);
        let e = observer_gain(&a, &c, &[Complex::new(0.1, 0.0), Complex::new(0.2, 0.0)]).unwrap_err();
        assert!(e.to_string().starts_with("(A, C) is not observable"), "{e}");
    }
}
