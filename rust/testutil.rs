//! Helpers shared by the unit tests.

/// A seeded linear congruential generator: uniform numbers in [-1, 1), the same on every platform.
pub(crate) fn rnd(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// The Section 3.5 example system `(A, B)`.
pub(crate) fn thesis() -> (nalgebra::DMatrix<f64>, nalgebra::DVector<f64>) {
    (
        nalgebra::DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 8.0, 7.0]),
        nalgebra::DVector::from_column_slice(&[1.0, 2.0, 3.0]),
    )
}
