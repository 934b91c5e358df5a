//! The arithmetic every part of the core shares: a fixed-order dot product, exact scaling by powers of two, and
//! the Stein (discrete Lyapunov) equation `X = Fᵀ X F + M` that the Riccati solver, the design estimates and the
//! equivalent-control penalty all solve.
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

/// Doublings of [`stein`] at most: `2^80` terms of the series, far beyond any `F` with `ρ(F) < 1` in double
/// precision (a spectral radius of `1 - 1e-16` needs about 60).
pub(crate) const STEIN_MAX_DOUBLING: usize = 80;
/// [`stein`] stops when the last correction added is at most `STEIN_TOL ‖X‖_F`.
///
/// The doubling converges quadratically: the correction `F_kᵀ X_k F_k` of step `k` sums the `2^k` terms of
/// the series after the first `2^k`, so once it is `δ ‖X‖` the next is about `δ² ‖X‖`, and the truncation
/// left behind is far below the rounding of `X` itself (`n eps ‖X‖` per step). `1e-15` (about `4.5 eps`) sits
/// just above `eps / 2`, where the rounded sum stops changing: it asks for no correction that rounding cannot
/// make, and any looser value would leave a truncation of `δ² ≈ 1e-30` just as well but gains no doubling in
/// practice. (The equivalent-control penalty's former copy stopped at `1e-16`; on the beam's `lqr_surface`
/// the results are the same to the bit.)
pub(crate) const STEIN_TOL: f64 = 1e-15;

/// Whether every entry is finite (no early exit, so that the check compiles to straight-line code for the
/// small fixed sizes).
fn all_finite<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> bool
where
    DefaultAllocator: Allocator<R, C>,
{
    m.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// The solution `X` of the Stein equation `X = Fᵀ X F + M` (`F`, `M` square of one order, `ρ(F) < 1`), by
/// Smith's doubling: `X₀ = M`, `F₀ = F`, `X_{k+1} = X_k + F_kᵀ X_k F_k`, `F_{k+1} = F_k²`, so that
/// `X_k = Σ_{j < 2^k} (Fʲ)ᵀ M Fʲ`; symmetrised at the end (`M` symmetric in every use). Stops at
/// [`STEIN_TOL`]; `None` when it has not converged within [`STEIN_MAX_DOUBLING`] doublings (`ρ(F) ≥ 1`, or so
/// close to 1 that the series does not settle) or an entry overflows.
///
/// (Heap matrices are solved on the heap: a fixed-size copy of the small orders rounds differently, and the
/// search of `lqr_surface` near the stability boundary, `R = 1000` on the beam, stalled at a stationarity of
/// 1e-5 instead of 4e-10 on such a change.)
pub(crate) fn stein<D: Dim>(f: &OMatrix<f64, D, D>, m: &OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    DefaultAllocator: Allocator<D, D>,
{
    let (mut fk, mut x) = (f.clone(), m.clone());
    for _ in 0..STEIN_MAX_DOUBLING {
        let x_next = &x + fk.tr_mul(&x) * &fk;
        let diff = (&x_next - &x).norm();
        x = x_next;
        fk = &fk * &fk;
        if !(all_finite(&x) & all_finite(&fk)) {
            return None;
        }
        if diff <= STEIN_TOL * x.norm().max(f64::MIN_POSITIVE) || fk.norm() == 0.0 {
            return Some((&x + x.transpose()) * 0.5);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// `X` of `X - Fᵀ X F = M` by the Kronecker-product system `(I - Fᵀ ⊗ Fᵀ) vec X = vec M` (LU).
    fn kron_solve(f: &DMatrix<f64>, m: &DMatrix<f64>) -> DMatrix<f64> {
        let n = f.nrows();
        let ft = f.transpose();
        // vec(Fᵀ X F) = (Fᵀ ⊗ Fᵀ) vec X (column-major vec).
        let big = DMatrix::from_fn(n * n, n * n, |r, c| {
            let (i, j) = (r % n, r / n);
            let (k, l) = (c % n, c / n);
            (if r == c { 1.0 } else { 0.0 }) - ft[(i, k)] * ft[(j, l)]
        });
        let x = big
            .lu()
            .solve(&DMatrix::from_column_slice(n * n, 1, m.as_slice()))
            .expect("I - Fᵀ ⊗ Fᵀ is nonsingular for ρ(F) < 1");
        DMatrix::from_column_slice(n, n, x.as_slice())
    }

    #[test]
    fn stein_matches_a_kronecker_product_solve_on_seeded_random_cases() {
        // Orders 1 to 10, spectral radii from 0.1 to 0.999,
        // definite and indefinite right-hand sides, and non-normal F (a large upper triangle).
        let mut seed = 20261225u64;
        for n in 1..=10usize {
            for (rho, skew) in [(0.1, 0.0), (0.7, 0.0), (0.95, 3.0), (0.999, 0.0)] {
                let mut f = DMatrix::from_fn(n, n, |i, j| rnd(&mut seed) + if j > i { skew } else { 0.0 });
                let r = f.complex_eigenvalues().iter().fold(0.0f64, |r, z| r.max(z.norm()));
                if r > 0.0 {
                    f *= rho / r;
                }
                let g = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed));
                for m in [&g * g.transpose() + DMatrix::identity(n, n), &g + g.transpose()] {
                    let x = stein(&f, &m).expect("converges for ρ(F) < 1");
                    let want = kron_solve(&f, &m);
                    let res = (&x - f.transpose() * &x * &f - &m).norm() / (x.norm() + m.norm());
                    let err = (&x - &want).norm() / want.norm();
                    assert!(res < 1e-13, "n = {n}, ρ = {rho}: residual {res:e}");
                    // The solve's own condition grows like 1 / (1 - ρ²) (and with the non-normality).
                    let cond = 1.0 / (1.0 - rho * rho) * (1.0 + skew).powi(2 * n as i32).min(1e6);
                    assert!(
                        err < 1e-13 * cond,
                        "n = {n}, ρ = {rho}: {err:e} from the Kronecker solve"
                    );
                    assert_eq!(x, x.transpose(), "symmetric");
                }
            }
        }
    }

    #[test]
    fn stein_refuses_an_unstable_f_and_solves_a_nilpotent_one_exactly() {
        let f = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        assert!(stein(&f, &DMatrix::identity(2, 2)).is_none(), "ρ(F) = 1");
        let f = DMatrix::from_row_slice(2, 2, &[0.0, 2.0, 0.0, 0.0]);
        // X = M + FᵀMF: one doubling, then F² = 0.
        let x = stein(&f, &DMatrix::identity(2, 2)).unwrap();
        assert_eq!(x, DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 5.0]));
        let fixed = stein(
            &nalgebra::Matrix2::new(0.0, 2.0, 0.0, 0.0),
            &nalgebra::Matrix2::identity(),
        )
        .unwrap();
        assert_eq!(fixed.as_slice(), x.as_slice(), "fixed-size and heap matrices agree");
    }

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
