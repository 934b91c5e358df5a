//! This CPU's floating-point bound at the vector widths the sweep kernel uses: `cargo bench --bench fma_bound`.
//!
//! Times long runs of independent fused multiply-adds (and, separately, additions) on 256-bit (AVX2, 4 lanes)
//! and 512-bit (AVX-512F, 8 lanes) registers — 12 independent accumulator chains, so that latency is hidden and
//! the throughput is what is measured — and reports vector instructions per nanosecond of wall time and of CPU time, one thread.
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

/// CPU time of this process, in seconds (`utime + stime` of `/proc/self/stat`, ticks of 1/100 s), as in
/// `benches/sweep.rs`; `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

/// Vector instructions per nanosecond: best of `repeat` runs of wall time, and per CPU-nanosecond (of the same
/// run; other load on a shared machine disturbs it less).
fn rate(repeat: usize, iters: u64, f: impl Fn(u64) -> f64) -> (f64, f64) {
    let (mut best, mut best_cpu) = (f64::INFINITY, f64::NAN);
    for _ in 0..repeat {
        let (t, c) = (Instant::now(), cpu_seconds());
        let s = black_box(f(black_box(iters)));
        assert!(s.is_finite());
        let (dt, dc) = (t.elapsed().as_secs_f64(), cpu_seconds().zip(c).map(|(b, a)| b - a));
        if dt < best {
            best = dt;
            best_cpu = dc.unwrap_or(f64::NAN);
        }
    }
    let ops = (12 * iters) as f64;
    (ops / (best * 1e9), ops / (best_cpu * 1e9))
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
            let (f, fc) = rate(repeat, iters, |i| unsafe { x86::fma256(i, m, c) });
            let (a, ac) = rate(repeat, iters, |i| unsafe { x86::add256(i, c) });
            println!("avx2    (4 lanes): {f:.3} vector FMA/ns ({fc:.3} per CPU-ns), {a:.3} vector add/ns ({ac:.3} per CPU-ns)");
        }
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected.
            let (f, fc) = rate(repeat, iters, |i| unsafe { x86::fma512(i, m, c) });
            let (a, ac) = rate(repeat, iters, |i| unsafe { x86::add512(i, c) });
            println!("avx512f (8 lanes): {f:.3} vector FMA/ns ({fc:.3} per CPU-ns), {a:.3} vector add/ns ({ac:.3} per CPU-ns)");
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_bound measures x86-64 vector units only");
}
