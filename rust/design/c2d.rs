//! Zero-order-hold discretisation.
//!
//! For `ẋ = A_c x + B_c u` with `u` held constant over each sampling period `T_s`,
//!
//! ```text
//!     ⎛⎡A_c  B_c⎤    ⎞   ⎡Φ  Γ⎤
//! exp ⎜⎣ 0    0 ⎦ T_s⎟ = ⎣0  I⎦ ,    Φ = e^(A_c T_s),   Γ = ∫₀^T_s e^(A_c τ) dτ B_c
//!     ⎝              ⎠
//! ```
//!
//! (Van Loan, *Computing integrals involving the matrix exponential*, IEEE TAC 23, 1978). The exponential is
//! nalgebra's scaling-and-squaring Padé approximant (Higham, SIAM J. Matrix Anal. Appl. 26, 2005).

use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::validate;

/// Largest `‖[A_c B_c]·T_s‖₁` accepted.
pub const MAX_NORM: f64 = 1e15;

/// `(Φ, Γ)` of the zero-order-hold equivalent of `(A_c, B_c)` at sampling period `ts`.
///
/// # Errors
/// Shapes and finiteness of `Ac`, `Bc`; [`Error::Parameter`] when `Ts` is not a positive finite number;
/// [`Error::Numerical`] when the exponential overflows.
pub fn c2d(ac: &DMatrix<f64>, bc: &DMatrix<f64>, ts: f64) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = validate::square("Ac", ac)?;
    let m = validate::with_rows("Bc", bc, n, "Ac")?;
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::parameter(
            "Ts",
            format!("the sampling period must be a positive finite number, got {ts}"),
        ));
    }
    // nalgebra's exp picks its number of squarings from norms of powers of the matrix; past about 1e30 those
    // overflow and the squaring count saturates (it would loop for ever). No physical Ac·Ts comes near.
    let norm1 = (0..n).map(|j| (ac.column(j) * ts).lp_norm(1)).fold(0.0, f64::max)
        + (0..m).map(|j| (bc.column(j) * ts).lp_norm(1)).fold(0.0, f64::max);
    if !(norm1 <= MAX_NORM) {
        return Err(Error::parameter(
            "Ts",
            format!("‖[Ac Bc]·Ts‖₁ = {norm1:.3e} exceeds {MAX_NORM:.0e}; rescale the model's time or units"),
        ));
    }
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(ac * ts));
    big.view_mut((0, n), (n, m)).copy_from(&(bc * ts));
    // nalgebra's exp unwraps an LU solve that cannot fail for finite input; guard against overflow anyway.
    let e = std::panic::catch_unwind(|| big.exp()).map_err(|_| Error::Numerical {
        detail: "the matrix exponential of [Ac Bc; 0 0]·Ts failed".to_string(),
    })?;
    if !e.iter().all(|v| v.is_finite()) {
        return Err(Error::Numerical {
            detail: format!(
                "exp(Ac·Ts) overflows (‖Ac·Ts‖_F = {:.3e}); choose a shorter Ts",
                (ac * ts).norm()
            ),
        });
    }
    Ok((e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_is_exact() {
        let ac = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let bc = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (a, b) = c2d(&ac, &bc, 0.1).unwrap();
        assert!((a - DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0])).norm() < 1e-15);
        assert!((b - DMatrix::from_row_slice(2, 1, &[0.005, 0.1])).norm() < 1e-15);
    }

    #[test]
    fn huge_norm_is_rejected_not_looped_on() {
        let ac = DMatrix::from_element(2, 2, 1e280);
        let e = c2d(&ac, &DMatrix::from_element(2, 1, 1.0), 0.5).unwrap_err();
        assert!(e.to_string().contains("rescale"), "{e}");
    }

    #[test]
    fn bad_sampling_period() {
        let ac = DMatrix::identity(1, 1);
        for ts in [0.0, -1.0, f64::NAN] {
            let e = c2d(&ac, &ac, ts).unwrap_err();
            assert!(e.to_string().starts_with("Ts:"), "{e}");
        }
    }
}
