//! Reproducible white Gaussian noise for disturbances and measurement noise, drawn `W` lanes at a time with the
//! same bits on every width.
//!
//! **Uniforms: SplitMix64 as a counter.** Each signal of a simulation has a key, `κ = mix(seed ⊕ stream ·
//! 0xD1B54A32D192ED03)`, and its `t`-th 64-bit word is `mix(κ + (t + 1) γ)` (`γ = 0x9E3779B97F4A7C15`, `mix` the
//! SplitMix64 finaliser; Steele, Lea & Flood, *Fast splittable pseudorandom number generators*, OOPSLA 2014):
//! the SplitMix64 sequence of state `κ`, computed from the counter instead of a carried state, so a vector of
//! lanes with different keys advances one shared counter. The disturbance and the measurement noise of one
//! simulation have different streams (independent keys), and a sweep point's noise depends on its seed alone,
//! not on how the sweep is split into batches.
//!
//! **Normals: Box–Muller from lane operations.** Draw pair `c` takes the words `t = 2c` and `2c + 1`:
//! `a = 2 - 1.b₁` (the top 52 bits of the first word as the mantissa of a number in `[1, 2)`, so `a ∈ (0, 1]`)
//! and `v = 1.b₂ - 1 ∈ [0, 1)`, and returns `r cos(2πv)`, then `r sin(2πv)`, with `r = √(-2 ln a)`. `ln` and
//! `sin`/`cos` are polynomials built from additions, multiplications, fused multiply-adds, one division, a
//! square root, comparisons and selections — all correctly rounded IEEE operations or exact bit manipulations
//! (the lane operations of the loop), so one lane of a vector and the scalar `f64` give the same bits:
//!
//! * `ln a = e ln 2 + 2 atanh(s)`, `a = 2^e μ` with `μ ∈ [√½, √2)`, `s = (μ - 1) / (μ + 1)`, and
//!   `2 atanh(s) = 2s (1 + s²/3 + … + s²⁰/21)` (`|s| ≤ 0.1716`, truncation below `2⁻⁵⁶`);
//! * `2πv = (q + x) π/2` with `q` the integer nearest `4v` and `|x| ≤ ½`; `sin` and `cos` of `φ = x π/2`
//!   (`|φ| ≤ π/4`) by their Taylor polynomials to `φ¹⁷` and `φ¹⁸` (truncation below `10⁻¹⁹`), then the
//!   quadrant `q` swaps and negates them.
//!
//! Both functions are accurate to a few units in the last place; the tests check the distribution (moments,
//! a chi-square test of the normal's deciles, and a Kolmogorov–Smirnov test against scipy in the Python
//! tests) and the bits on 1, 4, 8 and 16 lanes. The robust search keeps its own generator,
//! [`crate::rng::Gaussian`].

use crate::sim::lanes::Lanes;

/// Stream numbers of the signals of one simulation.
pub const DISTURBANCE_STREAM: u64 = 1;
/// Stream number of the measurement noise.
pub const NOISE_STREAM: u64 = 2;

/// SplitMix64's increment.
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;
/// The bits of `1.0`, and the mantissa field.
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;
const MANTISSA: u64 = 0x000F_FFFF_FFFF_FFFF;

/// SplitMix64's finaliser, lane by lane.
#[inline(always)]
fn mix<V: Lanes>(z: V::U) -> V::U {
    let z = V::u_mul(V::u_xor(z, V::u_shr(z, 30)), 0xBF58_476D_1CE4_E5B9);
    let z = V::u_mul(V::u_xor(z, V::u_shr(z, 27)), 0x94D0_49BB_1331_11EB);
    V::u_xor(z, V::u_shr(z, 31))
}

/// The key of stream `stream` of seed `seed`.
pub fn key(seed: u64, stream: u64) -> u64 {
    mix::<f64>(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// The number in `[1, 2)` whose mantissa is the top 52 bits of `z`.
#[inline(always)]
fn unit<V: Lanes>(z: V::U) -> V {
    V::from_bits(V::u_or(V::u_shr(z, 12), V::u_splat(ONE_BITS)))
}

/// `ln a` for `a ∈ (0, 1]` normal (module docs).
#[inline(always)]
pub(crate) fn ln<V: Lanes>(a: V) -> V {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1; // 0x3FE62E42FEE00000: e · LN2_HI is exact
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    // 1/(2k+1), k = 10 … 1
    const L: [f64; 10] = [
        1.0 / 21.0,
        1.0 / 19.0,
        1.0 / 17.0,
        1.0 / 15.0,
        1.0 / 13.0,
        1.0 / 11.0,
        1.0 / 9.0,
        1.0 / 7.0,
        1.0 / 5.0,
        1.0 / 3.0,
    ];
    let bits = a.to_bits();
    // e + 2⁵² + 1023 exactly, from the biased exponent as a mantissa
    let biased = V::from_bits(V::u_or(V::u_shr(bits, 52), V::u_splat(0x4330_0000_0000_0000)));
    let e = biased.sub(V::splat(4_503_599_627_371_519.0));
    let mu = V::from_bits(V::u_or(V::u_and(bits, V::u_splat(MANTISSA)), V::u_splat(ONE_BITS)));
    let big = mu.gt(V::splat(std::f64::consts::SQRT_2));
    let mu = V::select(big, mu.mul(V::splat(0.5)), mu);
    let e = V::select(big, e.add(V::splat(1.0)), e);
    let f = mu.sub(V::splat(1.0));
    let s = f.div(f.add(V::splat(2.0)));
    let s2 = s.mul(s);
    let mut q = V::splat(L[0]);
    for &l in &L[1..] {
        q = q.fma(s2, V::splat(l));
    }
    let two_s = s.add(s);
    let log_mu = two_s.mul(s2).fma(q, two_s);
    e.fma(V::splat(LN2_HI), e.fma(V::splat(LN2_LO), log_mu))
}

/// `(cos 2πv, sin 2πv)` for `v ∈ [0, 1)` a multiple of `2⁻⁵²` (module docs).
#[inline(always)]
pub(crate) fn cos_sin_turn<V: Lanes>(v: V) -> (V, V) {
    // (-1)^k / (2k+1)!, k = 8 … 1, and (-1)^k / (2k)!, k = 9 … 1
    const S: [f64; 8] = [
        1.0 / 355_687_428_096_000.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 39_916_800.0,
        1.0 / 362_880.0,
        -1.0 / 5040.0,
        1.0 / 120.0,
        -1.0 / 6.0,
    ];
    const C: [f64; 9] = [
        -1.0 / 6_402_373_705_728_000.0,
        1.0 / 20_922_789_888_000.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 479_001_600.0,
        -1.0 / 3_628_800.0,
        1.0 / 40320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
        -0.5,
    ];
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵²: (t + ROUND) - ROUND is t rounded to an integer
    let t = v.mul(V::splat(4.0));
    let q = t.add(V::splat(ROUND)).sub(V::splat(ROUND));
    let phi = t.sub(q).mul(V::splat(std::f64::consts::FRAC_PI_2));
    let p2 = phi.mul(phi);
    let mut ps = V::splat(S[0]);
    for &c in &S[1..] {
        ps = ps.fma(p2, V::splat(c));
    }
    let mut pc = V::splat(C[0]);
    for &c in &C[1..] {
        pc = pc.fma(p2, V::splat(c));
    }
    let sin = phi.mul(p2).fma(ps, phi);
    let cos = p2.fma(pc, V::splat(1.0));
    // quadrant q ∈ {0, 1, 2, 3, 4}: odd swaps; cos negated for 1, 2; sin for 2, 3
    let d = q.sub(V::splat(2.0)).abs();
    let swap = V::and(d.gt(V::splat(0.5)), d.le(V::splat(1.5)));
    let (c, s) = (V::select(swap, sin, cos), V::select(swap, cos, sin));
    let neg_c = V::and(q.gt(V::splat(0.5)), q.le(V::splat(2.5)));
    let neg_s = V::and(q.gt(V::splat(1.5)), q.le(V::splat(3.5)));
    let m1 = V::splat(-1.0);
    (V::select(neg_c, c.mul(m1), c), V::select(neg_s, s.mul(m1), s))
}

/// Standard normal variates on `W` lanes, one key per lane, one counter for all (module docs).
#[derive(Clone, Copy)]
pub(crate) struct Normal<V: Lanes> {
    key: V::U,
    /// The next pair's index.
    pair: u64,
    /// The pair's second value, and whether it is due.
    spare: V,
    odd: bool,
}

impl<V: Lanes> Normal<V> {
    /// The generator of the lanes' keys (the first `W` of `keys`, see [`key`]).
    #[inline(always)]
    pub(crate) fn new(keys: &[u64]) -> Self {
        Normal {
            key: V::u_load(keys),
            pair: 0,
            spare: V::splat(0.0),
            odd: false,
        }
    }

    /// The next standard normal variate of every lane.
    #[inline(always)]
    #[allow(clippy::should_implement_trait)]
    pub(crate) fn next(&mut self) -> V {
        if self.odd {
            self.odd = false;
            return self.spare;
        }
        let t = self.pair.wrapping_mul(2);
        let z1 = mix::<V>(V::u_add(self.key, V::u_splat(t.wrapping_add(1).wrapping_mul(GAMMA))));
        let z2 = mix::<V>(V::u_add(self.key, V::u_splat(t.wrapping_add(2).wrapping_mul(GAMMA))));
        self.pair = self.pair.wrapping_add(1);
        let a = V::splat(2.0).sub(unit::<V>(z1));
        let v = unit::<V>(z2).sub(V::splat(1.0));
        let r = ln(a).mul(V::splat(-2.0)).sqrt();
        let (c, s) = cos_sin_turn(v);
        self.spare = r.mul(s);
        self.odd = true;
        r.mul(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draws(seed: u64, stream: u64, count: usize) -> Vec<f64> {
        let mut g = Normal::<f64>::new(&[key(seed, stream)]);
        (0..count).map(|_| g.next()).collect()
    }

    #[test]
    fn moments_and_reproducibility() {
        let xs = draws(42, DISTURBANCE_STREAM, 400_000);
        let nf = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / nf;
        let m = |p: i32| xs.iter().map(|x| (x - mean).powi(p)).sum::<f64>() / nf;
        let (var, skew, kurt) = (m(2), m(3), m(4));
        // standard errors: mean 1/√N = 0.0016, var √(2/N) = 0.0022, skewness √(6/N) = 0.0039, kurtosis
        // √(24/N) = 0.0077; five of each
        assert!(mean.abs() < 0.008, "{mean}");
        assert!((var - 1.0).abs() < 0.011, "{var}");
        assert!(skew.abs() < 0.02, "{skew}");
        assert!((kurt - 3.0).abs() < 0.04, "{kurt}");
        assert_eq!(draws(42, DISTURBANCE_STREAM, 3), xs[..3]);
        assert_ne!(draws(42, NOISE_STREAM, 1)[0], xs[0]);
        assert_ne!(draws(43, DISTURBANCE_STREAM, 1)[0], xs[0]);
    }

    #[test]
    fn chi_square_of_the_deciles() {
        // the deciles of N(0, 1)
        let q = [
            -1.281_551_565_544_6,
            -0.841_621_233_572_9,
            -0.524_400_512_708_0,
            -0.253_347_103_135_8,
            0.0,
            0.253_347_103_135_8,
            0.524_400_512_708_0,
            0.841_621_233_572_9,
            1.281_551_565_544_6,
        ];
        for seed in [0u64, 1, 2, u64::MAX] {
            let xs = draws(seed, NOISE_STREAM, 200_000);
            let mut counts = [0usize; 10];
            for x in &xs {
                counts[q.iter().filter(|&&b| *x > b).count()] += 1;
            }
            let e = xs.len() as f64 / 10.0;
            let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
            // 9 degrees of freedom: P(χ² > 27.88) = 0.001
            assert!(chi2 < 27.88, "seed {seed}: χ² = {chi2}, counts {counts:?}");
        }
    }

    #[test]
    fn ln_and_the_turn_are_accurate() {
        let mut worst_ln = 0.0f64;
        let mut a = 1.0f64;
        while a > 1e-300 {
            for f in [1.0, 0.9999, 0.75, 0.7071, 0.7072, 0.5000001] {
                let x = a * f;
                let err = (ln(x) - x.ln()).abs() / x.ln().abs().max(1e-300);
                if x != 1.0 {
                    worst_ln = worst_ln.max(err);
                }
            }
            a *= 0.37;
        }
        assert_eq!(ln(1.0f64), 0.0);
        assert!(worst_ln < 4.0 * f64::EPSILON, "{worst_ln:e}");
        let mut worst = 0.0f64;
        for i in 0..100_000u64 {
            let v = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 12) as f64 * (1.0 / (1u64 << 52) as f64);
            let (c, s) = cos_sin_turn(v);
            let th = std::f64::consts::TAU * v;
            worst = worst.max((c - th.cos()).abs()).max((s - th.sin()).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "{worst:e}");
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_same_bits_on_every_width() {
        use crate::sim::lanes::{F64x4, F64x8, X2};
        let keys: Vec<u64> = (0..16).map(|l| key(1000 + 7 * l, DISTURBANCE_STREAM)).collect();
        let want: Vec<Vec<f64>> = keys
            .iter()
            .map(|&k| {
                let mut g = Normal::<f64>::new(&[k]);
                (0..301).map(|_| g.next()).collect()
            })
            .collect();
        #[inline(always)]
        fn run<V: Lanes>(keys: &[u64], want: &[Vec<f64>]) {
            for first in (0..16).step_by(V::W) {
                let mut g = Normal::<V>::new(&keys[first..]);
                for (i, _) in want[0].iter().enumerate() {
                    let mut got = [0.0; 16];
                    g.next().store(&mut got);
                    for l in 0..V::W {
                        assert_eq!(
                            got[l].to_bits(),
                            want[first + l][i].to_bits(),
                            "W={} lane {} draw {i}",
                            V::W,
                            first + l
                        );
                    }
                }
            }
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2(keys: &[u64], want: &[Vec<f64>]) {
            run::<F64x4>(keys, want);
            run::<X2<F64x4>>(keys, want);
        }
        #[target_feature(enable = "avx512f,avx512dq,fma")]
        unsafe fn avx512(keys: &[u64], want: &[Vec<f64>]) {
            run::<F64x8>(keys, want);
            run::<X2<F64x8>>(keys, want);
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected.
            unsafe { avx2(&keys, &want) };
        }
        if std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected.
            unsafe { avx512(&keys, &want) };
        }
    }
}
