//! This CPU's floating-point bound at the vector widths the sweep kernel uses: `cargo bench --bench fma_bound`.
//!
//! Times long runs of independent fused multiply-adds (and, separately, additions) on 256-bit (AVX2, 4 lanes)
//! and 512-bit (AVX-512F, 8 lanes) registers — 12 independent accumulator chains, so that latency is hidden and
//! the issue rate is what is measured — and reports vector instructions per nanosecond, per core (one thread).
//! The sweep kernel's compute bound is then `(vector FMA/ns) · W / (floating-point vector instructions of one
//! sample-step per lane)`; `benches/README.md` counts the step's operations and sets the two side by side.
//!
//! Run without `--bench` (as `cargo test --benches` does) it only checks that the loops run and give finite sums.

use std::hint::black_box;
use std::time::Instant;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// `iters` rounds of 12 independent `acc = acc · m + c` on 512-bit vectors; returns the sum of the lanes.
    #[target_feature(enable = "avx512f,fma")]
    pub unsafe fn fma512(iters: u64, m: f64, c: f64) -> f64 {
        let (vm, vc) = (_mm512_set1_pd(m), _mm512_set1_pd(c));
        let mut a = [_mm512_set1_pd(1.0); 12];
        for i in 0..12 {
            a[i] = _mm512_set1_pd(1.0 + i as f64);
        }
        for _ in 0..iters {
            for ai in a.iter_mut() {
                *ai = _mm512_fmadd_pd(*ai, vm, vc);
            }
        }
        let mut s = _mm512_setzero_pd();
        for ai in a {
            s = _mm512_add_pd(s, ai);
        }
        _mm512_reduce_add_pd(s)
    }

    #[target_feature(enable = "avx512f")]
    pub unsafe fn add512(iters: u64, c: f64) -> f64 {
        let vc = _mm512_set1_pd(c);
        let mut a = [_mm512_set1_pd(1.0); 12];
        for _ in 0..iters {
            for ai in a.iter_mut() {
                *ai = _mm512_add_pd(*ai, vc);
            }
        }
        let mut s = _mm512_setzero_pd();
        for ai in a {
            s = _mm512_add_pd(s, ai);
        }
        _mm512_reduce_add_pd(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma256(iters: u64, m: f64, c: f64) -> f64 {
        let (vm, vc) = (_mm256_set1_pd(m), _mm256_set1_pd(c));
        let mut a = [_mm256_set1_pd(1.0); 12];
        for i in 0..12 {
            a[i] = _mm256_set1_pd(1.0 + i as f64);
        }
        for _ in 0..iters {
            for ai in a.iter_mut() {
                *ai = _mm256_fmadd_pd(*ai, vm, vc);
            }
        }
        let mut out = [0.0; 4];
        let mut s = _mm256_setzero_pd();
        for ai in a {
            s = _mm256_add_pd(s, ai);
        }
        _mm256_storeu_pd(out.as_mut_ptr(), s);
        out.iter().sum()
    }

    #[target_feature(enable = "avx2")]
    pub unsafe fn add256(iters: u64, c: f64) -> f64 {
        let vc = _mm256_set1_pd(c);
        let mut a = [_mm256_set1_pd(1.0); 12];
        for _ in 0..iters {
            for ai in a.iter_mut() {
                *ai = _mm256_add_pd(*ai, vc);
            }
        }
        let mut out = [0.0; 4];
        let mut s = _mm256_setzero_pd();
        for ai in a {
            s = _mm256_add_pd(s, ai);
        }
        _mm256_storeu_pd(out.as_mut_ptr(), s);
        out.iter().sum()
    }
}

/// Best of `repeat` runs: vector instructions per nanosecond.
fn rate(repeat: usize, iters: u64, f: impl Fn(u64) -> f64) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeat {
        let t = Instant::now();
        let s = black_box(f(black_box(iters)));
        assert!(s.is_finite());
        best = best.min(t.elapsed().as_secs_f64());
    }
    (12 * iters) as f64 / (best * 1e9)
}

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let (iters, repeat) = if bench { (200_000_000u64, 7) } else { (10_000, 1) };
    #[cfg(target_arch = "x86_64")]
    {
        // m < 1 and c small keep the accumulators finite and normal
        let (m, c) = (0.999_999_9, 1e-3);
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected.
            let f = rate(repeat, iters, |i| unsafe { x86::fma256(i, m, c) });
            let a = rate(repeat, iters, |i| unsafe { x86::add256(i, c) });
            println!(
                "avx2    (4 lanes): {f:.3} vector FMA/ns ({:.2} GFLOP/s), {a:.3} vector add/ns",
                f * 8.0
            );
        }
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected.
            let f = rate(repeat, iters, |i| unsafe { x86::fma512(i, m, c) });
            let a = rate(repeat, iters, |i| unsafe { x86::add512(i, c) });
            println!(
                "avx512f (8 lanes): {f:.3} vector FMA/ns ({:.2} GFLOP/s), {a:.3} vector add/ns",
                f * 16.0
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_bound measures x86-64 vector units only");
}
