//! The predicting observer's sum in `O(n²)` a sample: the running form of
//!
//! ```text
//! x̂_p(k) = A^d x̂(k) + S(k),   S(k) = Σ_{j=0}^{d-1} A^{d-1-j} B u_c(k-d+j),
//! ```
//!
//! (module docs of [`crate::sim::step`]). Computed directly, `S(k)` costs `d` matrix-vector products a sample,
//! `O(N d n²)` for a run. It obeys the recurrence
//!
//! ```text
//! S(k+1) = A S(k) + B u_c(k) - (A^d B) u_c(k-d),
//! ```
//!
//! one product with `A` and two with `n x m` matrices a sample, with `A^d` and `A^d B` computed once. Rounding
//! errors of the recurrence are carried forward by `A` (and the cancelled term `A^d B u_c(k-d)` is as large as
//! `‖A^d‖` makes it), so the sum is **re-anchored**: at every sample `k` that is a multiple of `d` it is
//! recomputed exactly, `z ← A z + B u_c(k-d+j)`, `j = 0 … d-1`, from `z = 0`. That costs `d` products once every
//! `d` samples — one a sample on average — and limits the carried error to at most `d - 1` samples of the
//! recurrence. A sample then costs `A^d x̂` plus the recurrence plus the amortised anchor, about three
//! matrix-vector products whatever `d` is.
//!
//! **Where the running sum is refused** (the step then computes the direct sum, as for every `d` before):
//!
//! * `d <` [`RUNNING_FROM`]: the direct sum is no dearer;
//! * `‖A^d‖_∞ >` [`MAX_GROWTH`] or `A^d` not finite: the recurrence's error grows with `‖A^d‖` (measured and
//!   bounded in the tests below), and a `‖A^d‖` beyond it would let the cancellation swamp the sum.
//!
//! Within those limits the predictor's output differs from the direct sum's by rounding only; the test
//! `running_sum_stays_within_its_bound` measures `max_k |u_running(k) - u_direct(k)|` on stable, marginally
//! stable (integrators, the beam) and unstable models and asserts the bound
//! `16 · d · ε · (1 + ‖A^d‖_∞) · max(1, max_k |u(k)|)` (the measured constant is 1.4).

/// The smallest observer delay run with the running sum.
pub const RUNNING_FROM: usize = 4;

/// The largest `‖A^d‖_∞` (maximum absolute row sum) with which the running sum is used.
pub const MAX_GROWTH: f64 = 1e4;

/// `A^d` (`n x n`) and `A^d B` (`n x m`), row-major, for the running sum over `d` samples; `None` where it is
/// refused (module docs).
#[derive(Clone, Debug)]
pub(crate) struct Running {
    pub ad: Vec<f64>,
    pub adb: Vec<f64>,
}

/// `x y` of row-major `r x s` and `s x t` matrices, each entry summed left to right with fused multiply-adds.
fn matmul(x: &[f64], y: &[f64], r: usize, s: usize, t: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * t];
    for i in 0..r {
        for j in 0..t {
            let mut acc = x[i * s] * y[j];
            for l in 1..s {
                acc = x[i * s + l].mul_add(y[l * t + j], acc);
            }
            out[i * t + j] = acc;
        }
    }
    out
}

impl Running {
    /// The running sum of the predictor over `d` samples of the model `(A, B)` (row-major, `n x n` and
    /// `n x m`), or `None` where the module docs refuse it.
    pub(crate) fn new(a: &[f64], b: &[f64], n: usize, m: usize, d: usize) -> Option<Self> {
        if d < RUNNING_FROM {
            return None;
        }
        // A^d by repeated squaring (a fixed sequence of products for a given d, so every caller gets the same
        // bits).
        let mut result: Option<Vec<f64>> = None;
        let mut pow = a.to_vec();
        let mut e = d;
        loop {
            if e & 1 == 1 {
                result = Some(match result {
                    None => pow.clone(),
                    Some(r) => matmul(&r, &pow, n, n, n),
                });
            }
            e >>= 1;
            if e == 0 {
                break;
            }
            pow = matmul(&pow, &pow, n, n, n);
        }
        let ad = result.expect("d >= 1");
        let growth = norm_inf(&ad, n);
        if !(growth <= MAX_GROWTH) {
            return None;
        }
        let adb = matmul(&ad, b, n, n, m);
        Some(Running { ad, adb })
    }
}

/// `‖X‖_∞` of a row-major `n x n` matrix (NaN if an entry is).
pub(crate) fn norm_inf(x: &[f64], n: usize) -> f64 {
    x.chunks_exact(n)
        .map(|row| row.iter().map(|v| v.abs()).sum::<f64>())
        .fold(
            0.0,
            |a: f64, r| if r.is_nan() || a.is_nan() { f64::NAN } else { a.max(r) },
        )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::Scenario;
    use crate::sim::step::{row_major, Loop};
    use crate::system::{Design, Options, Plant};
    use crate::testutil::rnd;
    use nalgebra::{DMatrix, DVector};

    /// `u(k)` of `steps` samples of the loop, with the running sum or (with `direct`) the direct sum.
    fn controls(lp: &Loop, steps: usize, xd: &[f64], direct: bool) -> Vec<f64> {
        let mut lp = lp.clone();
        if direct {
            lp.drop_running();
        }
        let n = lp.n();
        let m = lp.inputs();
        let x0 = vec![0.1; lp.plant_order()];
        let mut st = lp.state(&DVector::from_column_slice(&x0), &DVector::zeros(n)).unwrap();
        let mut out = Vec::new();
        for k in 0..steps {
            let w: Vec<f64> = (0..m).map(|j| 0.05 * ((k * 7 + j) as f64 * 0.31).sin()).collect();
            let v = vec![0.0; lp.outputs()];
            let s = lp.step(&mut st, &xd[k * n..(k + 1) * n], &xd[(k + 1) * n..(k + 2) * n], &w, &v);
            out.extend(s.u);
        }
        out
    }

    /// A design on `(A, B)` with a surface `G = Bᵀ`, a small observer gain and a unit boundary layer.
    fn design(a: DMatrix<f64>, b: DMatrix<f64>, seed: &mut u64) -> Design {
        let (n, m) = (a.nrows(), b.ncols());
        Design {
            c: DMatrix::from_fn(1, n, |_, j| if j == 0 { 1.0 } else { 0.3 * rnd(seed) }),
            h: DMatrix::from_fn(n, 1, |_, _| 0.05 * rnd(seed)),
            g: b.transpose(),
            a,
            b,
            k: vec![0.1; m],
            phi: vec![1.0; m],
        }
    }

    fn max_abs(v: &[f64]) -> f64 {
        v.iter().fold(0.0f64, |a, b| a.max(b.abs()))
    }

    #[test]
    fn running_sum_stays_within_its_bound() {
        let mut seed = 41u64;
        let eps = f64::EPSILON;
        // (model, delays): stable, an integrator chain (the beam's shape), mildly unstable.
        let beam = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.01, 0.0, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 0.0, 1.0, 0.01, 0.0, 0.0, 0.0, 0.98,
            ],
        );
        let stable = DMatrix::from_fn(3, 3, |_, _| 0.5 * rnd(&mut seed) / 3.0);
        let unstable = DMatrix::from_row_slice(2, 2, &[1.02, 0.1, 0.0, 0.97]);
        let mut worst = 0.0f64;
        for (a, b) in [
            (beam.clone(), DMatrix::from_row_slice(4, 1, &[0.0, 0.0, 0.0, 0.01])),
            (stable, DMatrix::from_fn(3, 1, |_, _| rnd(&mut seed))),
            (unstable, DMatrix::from_row_slice(2, 1, &[0.0, 0.1])),
            (
                beam,
                DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.01, 0.01, 0.0, 0.0, 0.01]),
            ),
        ] {
            let d = design(a.clone(), b.clone(), &mut seed);
            let (n, m) = (a.nrows(), b.ncols());
            for delay in [4, 5, 17, 64, 250] {
                let Some(run) = Running::new(&row_major(&a), &row_major(&b), n, m, delay) else {
                    // refused: only beyond the growth limit
                    let mut p = a.clone();
                    for _ in 1..delay {
                        p = &p * &a;
                    }
                    assert!(
                        norm_inf(&row_major(&p), n) > MAX_GROWTH * 0.99,
                        "refused n={n} d={delay}"
                    );
                    continue;
                };
                let growth = norm_inf(&run.ad, n);
                let opts = Options {
                    observer_delay: delay,
                    predictor: true,
                    ..Options::default()
                };
                let lp = Loop::new(&d, &Plant::from(&d), opts).unwrap();
                assert!(lp.has_running());
                let steps = 1500;
                let xd: Vec<f64> = (0..=steps).flat_map(|k| vec![((k / 300) % 2) as f64; n]).collect();
                let fast = controls(&lp, steps, &xd, false);
                let slow = controls(&lp, steps, &xd, true);
                let err = fast.iter().zip(&slow).fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
                let scale = max_abs(&slow).max(1.0);
                let bound = 16.0 * delay as f64 * eps * (1.0 + growth) * scale;
                assert!(
                    err <= bound,
                    "n={n} m={m} d={delay} ‖A^d‖={growth:e}: {err:e} > {bound:e}"
                );
                worst = worst.max(err / (delay as f64 * eps * (1.0 + growth) * scale));
            }
        }
        // the measured constant, for the docs' bound (printed with --nocapture)
        println!("worst err / (d ε (1 + ‖A^d‖) max|u|) = {worst:.3}");
    }

    #[test]
    fn refused_below_the_threshold_and_beyond_the_growth_limit() {
        let a = [1.5, 0.0, 0.0, 0.5];
        let b = [1.0, 1.0];
        assert!(Running::new(&a, &b, 2, 1, RUNNING_FROM - 1).is_none());
        // 1.5^22 ≈ 7.5e3 is allowed, 1.5^23 ≈ 1.1e4 is not
        assert!(Running::new(&a, &b, 2, 1, 22).is_some());
        assert!(Running::new(&a, &b, 2, 1, 23).is_none());
        // overflow to ∞ is refused, not used
        assert!(Running::new(&a, &b, 2, 1, 5000).is_none());
        // a power of a nilpotent matrix is exactly zero: the sum is exact
        let r = Running::new(&[0.0, 1.0, 0.0, 0.0], &b, 2, 1, 4).unwrap();
        assert_eq!(r.ad, vec![0.0; 4]);
    }

    #[test]
    fn long_delays_run_in_linear_time_and_agree_with_sweeps() {
        // d = 2000 over 4000 samples: the direct sum would be 8e6 products; the running sum ~1.2e4.
        let mut seed = 7u64;
        let a = DMatrix::from_fn(3, 3, |_, _| 0.4 * rnd(&mut seed) / 3.0);
        let b = DMatrix::from_fn(3, 1, |_, _| rnd(&mut seed));
        let d = design(a, b, &mut seed);
        let steps = 4000;
        let sc = Scenario {
            options: Options {
                observer_delay: 2000,
                predictor: true,
                ..Options::default()
            },
            xd: Some((0..=steps).flat_map(|_| vec![1.0; 3]).collect()),
            x0: Some(vec![0.2, 0.0, -0.1]),
            ..Scenario::new(d)
        };
        let tr = crate::simulate(&sc).unwrap();
        assert_eq!(tr.diverged_at, None);
        let lp = Loop::new(&sc.design, &sc.plant, sc.options.clone()).unwrap();
        assert!(lp.has_running());
        let direct = {
            let xd = sc.xd.as_ref().unwrap();
            controls_from(&lp, &sc, xd, steps)
        };
        let err = tr.u.iter().zip(&direct).fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
        assert!(err <= 1e-12 * max_abs(&direct).max(1.0), "{err:e}");
    }

    /// `u(k)` of the scenario with the direct sum.
    fn controls_from(lp: &Loop, sc: &Scenario, xd: &[f64], steps: usize) -> Vec<f64> {
        let mut lp = lp.clone();
        lp.drop_running();
        let n = lp.n();
        let x0 = DVector::from_column_slice(sc.x0.as_ref().unwrap());
        let mut st = lp.state(&x0, &DVector::zeros(n)).unwrap();
        (0..steps)
            .flat_map(|k| {
                lp.step(
                    &mut st,
                    &xd[k * n..(k + 1) * n],
                    &xd[(k + 1) * n..(k + 2) * n],
                    &[0.0],
                    &[0.0],
                )
                .u
            })
            .collect()
    }
}
