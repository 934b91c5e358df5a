//! Balancing of a pair `(A, B)` by a diagonal similarity of powers of two, in the manner of SLICOT's `TB01ID`
//! (job `'B'`: the system matrix `S = [A B]`), with radix 2.
//!
//! With `D = diag(2^e₁ … 2^eₙ)` and `x = D x̃`, the balanced pair is
//!
//! ```text
//! Ã = D⁻¹ A D,      B̃ = D⁻¹ B,
//! ```
//!
//! chosen so that for every state `i` the 1-norm of the off-diagonal part of column `i` of `Ã` is close to that of
//! row `i` of `[Ã B̃]` (Parlett & Reinsch 1969; LAPACK `dgebal`; `TB01ID` adds `B` to the rows). Each state is
//! visited in turn; its factor `f = 2^k` is the power of two that brings `c f` and `r / f` (column and row norm)
//! within a factor 4 of each other, applied only when it lowers `c + r` by at least 5 % (`FACTOR`), so the sum
//! of the moduli of the off-diagonal entries of `A` and of all of `B` falls at every change and the sweeps end.
//! A state whose column (row) is zero is balanced against `‖S‖₁ / MAXRED` instead, `TB01ID`'s bound on the
//! reduction of such a row (column).
//!
//! **Exact.** Multiplying by a power of two is exact unless the result overflows or falls below the normal range
//! (a subnormal result drops bits). Every factor is limited so that each changed entry stays normal and finite,
//! and `|eᵢ| ≤ MAX_EXPONENT`; so `Ã`, `B̃` carry no rounding at all, `D Ã D⁻¹` reproduces `A` bit for bit, and
//! the spectrum and the transfer function are those of the pair as given.
//!
//! The norms are taken as `log₂` of sums scaled to their largest term, so that they neither overflow nor
//! underflow whatever the sizes of the entries, and `D` is the same for `(2^s A, 2^s B)` as for `(A, B)`.
//!
//! **Why.** A graded pair (`D₀⁻¹ A₀ D₀` with `D₀` over several decades) has entries of very different sizes;
//! an orthogonal transform of it (the regular form, a Householder QR of `B`) makes errors of size `eps ‖A‖` in
//! every entry, which are large relative to the small ones. Computed on the balanced pair, those errors are
//! relative to the graded scale of each state instead.

use nalgebra::{DMatrix, DVector};

use crate::numeric::{exponent, pow2, times_pow2};

/// A change of a state's factor must lower its `c + r` below `FACTOR` times its previous value.
pub const FACTOR: f64 = 0.95;
/// `TB01ID`'s `MAXRED`: a zero column (row) counts as `‖[A B]‖₁ / MAXRED`.
pub const MAXRED: f64 = 10.0;
/// Largest `|eᵢ|` of a factor `2^eᵢ` of `D`.
pub const MAX_EXPONENT: i32 = 1000;
/// Sweeps after which the iteration stops even if a state would still change (each change lowers a positive
/// sum by 5 %; the bound is far beyond what the range of `f64` allows and is never met in practice).
pub const MAX_SWEEPS: usize = 2000;

/// A balanced pair.
#[derive(Clone, Debug)]
pub struct Balanced {
    /// `D⁻¹ A D`.
    pub a: DMatrix<f64>,
    /// `D⁻¹ B`.
    pub b: DMatrix<f64>,
    /// The exponents `eᵢ` of `D = diag(2^eᵢ)`.
    pub exponents: Vec<i32>,
    /// Sweeps over the states taken (the last one changed nothing unless [`MAX_SWEEPS`] was reached).
    pub sweeps: usize,
}

impl Balanced {
    /// The diagonal of `D` (`x = D x̃`).
    pub fn scale(&self) -> DVector<f64> {
        DVector::from_iterator(self.exponents.len(), self.exponents.iter().map(|e| pow2(*e)))
    }

    /// Whether `D = I`.
    pub fn is_identity(&self) -> bool {
        self.exponents.iter().all(|e| *e == 0)
    }
}

/// The binary exponent of a normal `x ≠ 0` (`2^e ≤ |x| < 2^(e+1)`), `None` for zero or subnormal `x`.
fn normal_exponent(x: f64) -> Option<i32> {
    let biased = ((x.to_bits() >> 52) & 0x7ff) as i32;
    if biased == 0 {
        None
    } else {
        Some(biased - 1023)
    }
}

/// `log₂ Σ |xᵢ|` without over- or underflow (relative to the largest term), `None` when all are zero.
fn log2_sum(xs: impl Iterator<Item = f64> + Clone) -> Option<f64> {
    let e = xs.clone().filter_map(|x| exponent(x.abs())).max()?;
    let s: f64 = xs.map(|x| times_pow2(x.abs(), -e)).sum();
    Some(e as f64 + s.log2())
}

/// Smallest and largest normal exponent of a result.
const EMIN: i32 = -1022;
const EMAX: i32 = 1023;

/// The range `[kmin, kmax]` of `k` for which dividing `row` by `2^k` and multiplying `col` by `2^k` is exact
/// (every nonzero result normal and finite).
fn exact_range(row: impl Iterator<Item = f64>, col: impl Iterator<Item = f64>) -> (i32, i32) {
    let (mut kmin, mut kmax) = (-2 * MAX_EXPONENT, 2 * MAX_EXPONENT);
    for x in row.filter(|x| *x != 0.0) {
        match normal_exponent(x) {
            // x / 2^k with exponent e - k in [EMIN, EMAX].
            Some(e) => {
                kmax = kmax.min(e - EMIN);
                kmin = kmin.max(e - EMAX);
            }
            // A subnormal entry may grow (exact) but not shrink.
            None => kmax = kmax.min(0),
        }
    }
    for x in col.filter(|x| *x != 0.0) {
        match normal_exponent(x) {
            Some(e) => {
                kmax = kmax.min(EMAX - e);
                kmin = kmin.max(EMIN - e);
            }
            None => kmin = kmin.max(0),
        }
    }
    (kmin, kmax)
}

/// Balances `(A, B)` (`n x n`, `n x m`, finite; `m = 0` balances `A` alone). See the module docs.
pub fn balance_pair(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Balanced {
    let n = a.nrows();
    let m = b.ncols();
    let mut a = a.clone();
    let mut b = b.clone();
    let mut exponents = vec![0i32; n];
    let lsnorm = (0..n)
        .filter_map(|j| log2_sum(a.column(j).iter().copied()))
        .chain((0..m).filter_map(|j| log2_sum(b.column(j).iter().copied())))
        .fold(f64::NEG_INFINITY, f64::max);
    if lsnorm == f64::NEG_INFINITY {
        return Balanced {
            a,
            b,
            exponents,
            sweeps: 0,
        };
    }
    // log₂ of TB01ID's MAXNRM = ‖S‖₁ / MAXRED.
    let lmaxnrm = lsnorm - MAXRED.log2();
    let mut sweeps = 0;
    while sweeps < MAX_SWEEPS {
        sweeps += 1;
        let mut changed = false;
        for i in 0..n {
            let row = || {
                (0..n)
                    .filter(move |j| *j != i)
                    .map(|j| a[(i, j)])
                    .chain((0..m).map(|j| b[(i, j)]))
            };
            let col = || (0..n).filter(move |j| *j != i).map(|j| a[(j, i)]);
            // log₂ of the column and row norms (−∞ for zero).
            let mut lc = log2_sum(col()).unwrap_or(f64::NEG_INFINITY);
            let mut lr = log2_sum(row()).unwrap_or(f64::NEG_INFINITY);
            if lc == f64::NEG_INFINITY && lr == f64::NEG_INFINITY {
                continue;
            }
            if lc == f64::NEG_INFINITY {
                if lr <= lmaxnrm {
                    continue;
                }
                lc = lmaxnrm;
            }
            if lr == f64::NEG_INFINITY {
                if lc <= lmaxnrm {
                    continue;
                }
                lr = lmaxnrm;
            }
            let (kmin, kmax) = exact_range(row(), col());
            let kmin = kmin.max(-MAX_EXPONENT - exponents[i]);
            let kmax = kmax.min(MAX_EXPONENT - exponents[i]);
            // The power of two that balances c 2^k against r 2^-k (each step of k moves c/r by 4).
            let mut k = 0i32;
            let (mut c, mut r) = (lc, lr);
            while c < r - 1.0 && k < kmax {
                k += 1;
                c += 1.0;
                r -= 1.0;
            }
            while c - 1.0 >= r && k > kmin {
                k -= 1;
                c -= 1.0;
                r += 1.0;
            }
            // c 2^k + r 2^-k < FACTOR (c + r), relative to the larger of c and r.
            let t = lc.max(lr);
            let after = (c - t).exp2() + (r - t).exp2();
            let before = (lc - t).exp2() + (lr - t).exp2();
            if k == 0 || after >= FACTOR * before {
                continue;
            }
            changed = true;
            exponents[i] += k;
            let (down, up) = (pow2(-k), pow2(k));
            for j in (0..n).filter(|j| *j != i) {
                a[(i, j)] *= down;
                a[(j, i)] *= up;
            }
            for j in 0..m {
                b[(i, j)] *= down;
            }
        }
        if !changed {
            break;
        }
    }
    Balanced {
        a,
        b,
        exponents,
        sweeps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::rnd;

    fn rnd_mat(seed: &mut u64, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| rnd(seed))
    }

    /// `(D₀⁻¹ A₀ D₀, D₀⁻¹ B₀)` with `D₀ = diag(10^u)`, `u` uniform over `decades`.
    fn graded(seed: &mut u64, n: usize, m: usize, decades: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let d: Vec<f64> = (0..n).map(|_| 10f64.powf(decades * 0.5 * rnd(seed))).collect();
        let a = rnd_mat(seed, n, n);
        let b = rnd_mat(seed, n, m);
        (
            DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]),
            DMatrix::from_fn(n, m, |i, j| b[(i, j)] / d[i]),
        )
    }

    /// `max over states of max(c/r, r/c)` of the off-diagonal column and row 1-norms (B in the rows).
    fn worst_ratio(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        let n = a.nrows();
        (0..n)
            .map(|i| {
                let c: f64 = (0..n).filter(|j| *j != i).map(|j| a[(j, i)].abs()).sum();
                let r: f64 = (0..n).filter(|j| *j != i).map(|j| a[(i, j)].abs()).sum::<f64>() + b.row(i).abs().sum();
                (c / r).max(r / c)
            })
            .fold(1.0, f64::max)
    }

    fn offdiag_sum(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        let n = a.nrows();
        let mut s = b.abs().sum();
        for i in 0..n {
            for j in (0..n).filter(|j| *j != i) {
                s += a[(i, j)].abs();
            }
        }
        s
    }

    /// `D X D⁻¹` and `D Y` from the exponents, entry by entry (exact).
    fn undo(bal: &Balanced) -> (DMatrix<f64>, DMatrix<f64>) {
        let e = &bal.exponents;
        let a = DMatrix::from_fn(bal.a.nrows(), bal.a.ncols(), |i, j| {
            times_pow2(bal.a[(i, j)], e[i] - e[j])
        });
        let b = DMatrix::from_fn(bal.b.nrows(), bal.b.ncols(), |i, j| times_pow2(bal.b[(i, j)], e[i]));
        (a, b)
    }

    fn bits(m: &DMatrix<f64>) -> Vec<u64> {
        m.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn balancing_is_exact_and_undone_bit_for_bit_on_seeded_pairs() {
        let mut seed = 41u64;
        for n in 1..=8 {
            for m in 1..=n.min(3) {
                for decades in [0.0, 4.0, 12.0, 40.0] {
                    let (a, b) = graded(&mut seed, n, m, decades);
                    let bal = balance_pair(&a, &b);
                    let (a0, b0) = undo(&bal);
                    assert_eq!(bits(&a0), bits(&a), "n={n} m={m} decades={decades}");
                    assert_eq!(bits(&b0), bits(&b), "n={n} m={m} decades={decades}");
                    // The direct similarity with the scale vector gives the same bits.
                    let d = bal.scale();
                    let direct = DMatrix::from_fn(n, n, |i, j| a[(i, j)] / d[i] * d[j]);
                    assert_eq!(bits(&direct), bits(&bal.a));
                    // The diagonal is untouched, and the spectrum with it.
                    for i in 0..n {
                        assert_eq!(bal.a[(i, i)].to_bits(), a[(i, i)].to_bits());
                    }
                    assert!(bal.sweeps < MAX_SWEEPS);
                }
            }
        }
    }

    #[test]
    fn balancing_a_balanced_pair_changes_nothing() {
        let mut seed = 43u64;
        for n in 2..=8 {
            for m in 1..=3.min(n) {
                let (a, b) = graded(&mut seed, n, m, 4.0);
                let bal = balance_pair(&a, &b);
                let again = balance_pair(&bal.a, &bal.b);
                assert!(again.is_identity(), "n={n} m={m}: {:?}", again.exponents);
                assert_eq!(bits(&again.a), bits(&bal.a));
            }
        }
    }

    #[test]
    fn balancing_evens_the_norms_of_graded_pairs() {
        let mut seed = 47u64;
        let mut improved = 0;
        let mut cases = 0;
        for n in 3..=8 {
            for m in 1..=2 {
                for _ in 0..5 {
                    let (a, b) = graded(&mut seed, n, m, 4.0);
                    let bal = balance_pair(&a, &b);
                    let (before, after) = (worst_ratio(&a, &b), worst_ratio(&bal.a, &bal.b));
                    // Never worse in the quantity the iteration lowers, and the state norms within a small factor.
                    assert!(offdiag_sum(&bal.a, &bal.b) <= offdiag_sum(&a, &b), "n={n} m={m}");
                    assert!(after <= 40.0, "n={n} m={m}: ratio {before:.1e} -> {after:.1e}");
                    cases += 1;
                    if after * 100.0 <= before {
                        improved += 1;
                    }
                }
            }
        }
        // Four decades of grading: the ratio falls by 100x or more on most pairs.
        assert!(improved * 4 >= cases * 3, "{improved} of {cases}");
    }

    #[test]
    fn a_scalar_power_of_two_does_not_change_d() {
        let mut seed = 53u64;
        let (a, b) = graded(&mut seed, 6, 2, 4.0);
        let e0 = balance_pair(&a, &b).exponents;
        for s in [-900, -60, 7, 900] {
            let f = pow2(s);
            let bal = balance_pair(&a.map(|v| v * f), &b.map(|v| v * f));
            assert_eq!(bal.exponents, e0, "2^{s}");
        }
    }

    #[test]
    fn extreme_and_degenerate_pairs_stay_exact() {
        // A near 1e-150, B near 1e150: the rows are scaled down, nothing under- or overflows.
        let mut seed = 59u64;
        let a = rnd_mat(&mut seed, 4, 4).map(|v| v * 1e-150);
        let b = rnd_mat(&mut seed, 4, 2).map(|v| v * 1e150);
        let bal = balance_pair(&a, &b);
        let (a0, b0) = undo(&bal);
        assert_eq!(bits(&a0), bits(&a));
        assert_eq!(bits(&b0), bits(&b));
        assert!(bal.a.iter().chain(bal.b.iter()).all(|v| v.is_finite()));
        assert!(bal.b.amax() < 1e150 && bal.b.amax() > 0.0, "{}", bal.b);
        // Subnormal and huge entries side by side.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 4e-310, 0.0, 1e300, 2.0, 1e-300, 0.0, 3.0, 1e308]);
        let b = DMatrix::from_column_slice(3, 1, &[1e-320, 1.0, 1e307]);
        let bal = balance_pair(&a, &b);
        let (a0, b0) = undo(&bal);
        assert_eq!(bits(&a0), bits(&a));
        assert_eq!(bits(&b0), bits(&b));
        // Zero matrices, a zero B, a diagonal A, n = 1.
        for (a, b) in [
            (DMatrix::zeros(3, 3), DMatrix::zeros(3, 1)),
            (DMatrix::identity(3, 3), DMatrix::zeros(3, 2)),
            (
                DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 2.0, 3.0])),
                DMatrix::zeros(3, 1),
            ),
            (DMatrix::from_element(1, 1, 0.5), DMatrix::from_element(1, 1, 1e200)),
        ] {
            let bal = balance_pair(&a, &b);
            let (a0, b0) = undo(&bal);
            assert_eq!(bits(&a0), bits(&a));
            assert_eq!(bits(&b0), bits(&b));
        }
    }
}
