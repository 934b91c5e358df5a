//! Eigenvalues of small dense real matrices, in a canonical order.
//!
//! A real Schur decomposition (Francis double-shift QR, nalgebra's `Schur`) with a bounded number of
//! iterations, so that a pathological input returns an error instead of looping. Complex eigenvalues of a real
//! matrix come out as exact conjugate pairs (from its 2x2 Schur blocks).

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim, OMatrix, Schur};

use crate::error::{Error, Result};

/// Eigenvalues of `m`, sorted by real part, then imaginary part (the order of `numpy.sort_complex`).
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>> {
    let n = m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if !m.iter().all(|v| v.is_finite()) {
        return Err(Error::Numerical {
            detail: format!("a {n}x{n} matrix whose eigenvalues were needed overflowed to non-finite entries"),
        });
    }
    if n == 1 {
        return Ok(vec![Complex::new(m[(0, 0)], 0.0)]);
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, 200 * n).ok_or_else(|| Error::Numerical {
        detail: format!("the Schur iteration for the eigenvalues of a {n}x{n} matrix did not converge"),
    })?;
    let mut ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().cloned().collect();
    sort(&mut ev);
    Ok(ev)
}

/// Sorts complex numbers by real part, then imaginary part.
pub fn sort(ev: &mut [Complex<f64>]) {
    ev.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
}

/// Spectral radius `max |λ|`.
pub fn spectral_radius(m: &DMatrix<f64>) -> Result<f64> {
    Ok(eigenvalues(m)?.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Certifies `ρ(F) < 1` without eigenvalues: `ρ(F)^m ≤ ‖F^m‖` for every norm, so `‖F^(2^j)‖_F < 1` for some
/// `j ≤ 40` proves stability. Returns `false` when no such `j` is found (ρ ≥ 1, or ρ within about `1e-12` of it);
/// the caller then decides with [`spectral_radius`]. A few small matrix products, cheaper than a Schur form.
pub fn certify_stable<D: Dim>(f: &OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut p = f.clone();
    for _ in 0..=40 {
        let nrm = p.norm();
        if nrm < 1.0 {
            return true;
        }
        if !(nrm < 1e150) {
            return false;
        }
        p = &p * &p;
    }
    false
}

/// The largest distance between `a` and `b` under the best greedy pairing (each element of `a`, taken in
/// order of its distance to its nearest partner, is matched to its nearest unused element of `b`).
/// Returns infinity when the lengths differ.
pub fn match_distance(a: &[Complex<f64>], b: &[Complex<f64>]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    let mut used = vec![false; b.len()];
    let mut worst: f64 = 0.0;
    let mut order: Vec<usize> = (0..a.len()).collect();
    let nearest = |z: Complex<f64>| b.iter().map(|w| (z - w).norm()).fold(f64::INFINITY, f64::min);
    order.sort_by(|&i, &j| nearest(a[i]).total_cmp(&nearest(a[j])));
    for i in order {
        // NaN distances count as infinite, so an unused partner is always found.
        let mut best = (f64::INFINITY, usize::MAX);
        for (j, w) in b.iter().enumerate() {
            let d = (a[i] - w).norm();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            if !used[j] && (best.1 == usize::MAX || d < best.0) {
                best = (d, j);
            }
        }
        used[best.1] = true;
        worst = worst.max(best.0);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_has_conjugate_pair() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        let ev = eigenvalues(&m).unwrap();
        assert!((ev[0] - Complex::new(0.0, -2.0)).norm() < 1e-14);
        assert!((ev[1] - Complex::new(0.0, 2.0)).norm() < 1e-14);
        assert!((spectral_radius(&m).unwrap() - 2.0).abs() < 1e-14);
    }

    #[test]
    fn stability_certificate() {
        let slow = DMatrix::from_row_slice(2, 2, &[0.9999, 100.0, 0.0, 0.5]);
        assert!(certify_stable(&slow));
        let unstable = DMatrix::from_row_slice(2, 2, &[1.0001, 0.0, 0.0, 0.1]);
        assert!(!certify_stable(&unstable));
        let marginal = DMatrix::from_row_slice(2, 2, &[0.0, -1.0, 1.0, 0.0]);
        assert!(!certify_stable(&marginal));
    }

    #[test]
    fn matching_is_order_free() {
        let a = [Complex::new(1.0, 0.0), Complex::new(2.0, 1.0)];
        let b = [Complex::new(2.0, 1.0 + 1e-9), Complex::new(1.0, 0.0)];
        assert!(match_distance(&a, &b) < 2e-9);
        assert_eq!(match_distance(&a, &b[..1]), f64::INFINITY);
    }

    #[test]
    fn companion_of_known_roots() {
        // λ³ - 6λ² + 11λ - 6 = (λ-1)(λ-2)(λ-3)
        let m = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 6.0, -11.0, 6.0]);
        let ev = eigenvalues(&m).unwrap();
        for (z, r) in ev.iter().zip([1.0, 2.0, 3.0]) {
            assert!((z - Complex::new(r, 0.0)).norm() < 1e-10, "{ev:?}");
        }
    }
}
