//! Inputs shared by the Rust benches.

use nalgebra::DMatrix;

/// The continuous beam of Section 4.1 with the printed `+2ζω_rp` damping entry: `(A, B)`.
pub fn beam_continuous() -> (DMatrix<f64>, DMatrix<f64>) {
    let (f_rp, f_rz, zeta, a) = (5.8, 6.0, 0.002, 1.2);
    let (wp, wz) = (2.0 * std::f64::consts::PI * f_rp, 2.0 * std::f64::consts::PI * f_rz);
    let r = wp / wz;
    #[rustfmt::skip]
    let ac = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0,         0.0,
        0.0, 0.0, 1.0 - r * r, 2.0 * zeta * (r - r * r),
        0.0, 0.0, 0.0,         wp,
        0.0, 0.0, -wp,         2.0 * zeta * wp,
    ]);
    let bc = DMatrix::from_column_slice(4, 1, &[0.0, a * r * r, 0.0, a * wp]);
    (ac, bc)
}
