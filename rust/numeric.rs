//! The arithmetic every part of the core shares: a fixed-order dot product and exact scaling by powers of two.
//!
//! A leaf module: it imports nothing from the crate, so the design, the loop and the checks can all use it
//! without depending on each other.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

/// `Σ aᵢ bᵢ` summed left to right from `a₀ b₀`, unfused: the reference `r(k) = C x_d(k)` and `G B`.
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = a[0] * b[0];
    for i in 1..a.len() {
        acc += a[i] * b[i];
    }
    acc
}

/// `2^e` for an exponent in the normal range of `f64` (clamped to it).
#[inline]
pub(crate) fn pow2(e: i32) -> f64 {
    f64::from_bits(((e.clamp(-1022, 1023) + 1023) as u64) << 52)
}

/// `x · 2^e` in two steps (exact whenever the result is normal: the intermediate lies between `x` and it).
#[inline]
pub(crate) fn times_pow2(x: f64, e: i32) -> f64 {
    x * pow2(e / 2) * pow2(e - e / 2)
}

/// The exponent `e` with `2^e <= x < 2^(e+1)` for a finite `x > 0`; `None` for zero.
pub(crate) fn exponent(x: f64) -> Option<i32> {
    let biased = ((x.to_bits() >> 52) & 0x7ff) as i32;
    if !(x > 0.0) {
        None
    } else if biased == 0 {
        Some(x.log2().floor() as i32) // subnormal
    } else {
        Some(biased - 1023)
    }
}

/// `m · 2^e`, exact unless the result leaves the range of `f64` (in two steps for `|e| > 1022`).
pub(crate) fn ldexp<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>, e: i32) -> OMatrix<f64, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    let (e1, e2) = (e / 2, e - e / 2);
    let (f1, f2) = (pow2(e1), pow2(e2));
    m.map(|v| v * f1 * f2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn powers_of_two_are_exact() {
        for e in -1022..=1023 {
            assert_eq!(pow2(e), 2f64.powi(e));
            assert_eq!(exponent(pow2(e)), Some(e));
            assert_eq!(exponent(pow2(e) * 1.999), Some(e));
        }
        assert_eq!(exponent(0.0), None);
        assert_eq!(exponent(f64::MIN_POSITIVE / 4.0), Some(-1024));
        assert_eq!(times_pow2(3.0, -1072), f64::from_bits(12)); // 3 · 2^-1072, subnormal and exact
        let m = DMatrix::from_row_slice(2, 2, &[1.0, -3.0, 0.5, 7.0]);
        assert_eq!(ldexp(&ldexp(&m, -1060), 1060), m); // beyond one power of two, through subnormals
        assert_eq!(ldexp(&m, 1000)[(1, 1)], 7.0 * 2f64.powi(1000));
    }

    #[test]
    fn dot_sums_left_to_right() {
        // (1e16 + 1) - 1e16 is 0 in f64 when summed left to right, 1 in any other order.
        assert_eq!(dot(&[1e16, 1.0, -1e16], &[1.0, 1.0, 1.0]), 0.0);
        assert_eq!(dot(&[2.0], &[3.0]), 6.0);
    }
}
