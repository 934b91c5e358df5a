//! Helpers shared by the unit tests.

/// A seeded linear congruential generator: uniform numbers in [-1, 1), the same on every platform.
pub(crate) fn rnd(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}
