//! The arithmetic of the loop on `W` simulations at once: one lane (`f64`, for [`crate::simulate`]) or a SIMD
//! vector of 4 (AVX2 + FMA) or 8 (AVX-512F + DQ) lanes (for sweeps).
//!
//! The step of [`crate::sim::step`] is written once, generic over [`Lanes`]; every implementation computes each
//! operation exactly as IEEE 754 defines it for one `f64`, lane by lane, so one lane of a vector and the scalar
//! type give the same bits. In particular:
//!
//! * [`Lanes::fma`] is the fused multiply-add `a·b + c` with one rounding (`f64::mul_add`, which is correctly
//!   rounded on every target; the vector types use the FMA instructions);
//! * [`Lanes::max`] and [`Lanes::min`] have the semantics of the x86 `maxpd`/`minpd` instructions,
//!   `max(a, b) = if a > b { a } else { b }` and `min(a, b) = if a < b { a } else { b }` (so a NaN first operand
//!   gives the second), written out the same way for the scalar type.
//!
//! * [`Lanes::div`] and [`Lanes::sqrt`] are correctly rounded (IEEE 754), and the `u_*` operations on `u64`
//!   lanes are exact integer arithmetic modulo `2⁶⁴` (the 64-bit multiply is built from 32-bit ones where the
//!   vector unit lacks it), so the counter-based generator of [`crate::sim::noise`] gives the same bits on
//!   every width.
//!
//! The vector types are only ever used inside functions compiled with the matching target features (see
//! [`crate::sim::kernel`]); their methods are `#[inline(always)]` so that the intrinsics inline there.

/// The most lanes any [`Lanes`] type holds (a pair of AVX-512 vectors): buffers that take the lanes of one
/// value out of a vector are sized by it.
pub(crate) const WIDEST: usize = 16;

/// `W` values of `f64` and the operations the loop needs.
pub(crate) trait Lanes: Copy {
    /// Number of lanes.
    const W: usize;
    /// A per-lane truth value.
    type Mask: Copy;
    fn splat(v: f64) -> Self;
    /// The first `W` values of `s`.
    fn load(s: &[f64]) -> Self;
    /// Into the first `W` values of `s`.
    fn store(self, s: &mut [f64]);
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// `self · b + c`, rounded once.
    fn fma(self, b: Self, c: Self) -> Self;
    /// `if self > o { self } else { o }`.
    fn max(self, o: Self) -> Self;
    /// `if self < o { self } else { o }`.
    fn min(self, o: Self) -> Self;
    fn abs(self) -> Self;
    /// `self <= o` (false for NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// `self > o` (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `if m { a } else { b }`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Bit `l` set where lane `l` of `m` is true.
    fn bits(m: Self::Mask) -> u32;
    /// `self / o`, correctly rounded.
    fn div(self, o: Self) -> Self;
    /// `√self`, correctly rounded.
    fn sqrt(self) -> Self;

    /// `W` values of `u64` (the counter-based generator of [`crate::sim::noise`]); every operation is the
    /// exact integer one, modulo `2⁶⁴`.
    type U: Copy;
    fn u_splat(v: u64) -> Self::U;
    /// The first `W` values of `s`.
    fn u_load(s: &[u64]) -> Self::U;
    fn u_add(a: Self::U, b: Self::U) -> Self::U;
    fn u_xor(a: Self::U, b: Self::U) -> Self::U;
    fn u_or(a: Self::U, b: Self::U) -> Self::U;
    fn u_and(a: Self::U, b: Self::U) -> Self::U;
    /// `a >> s` (logical), `s < 64`.
    fn u_shr(a: Self::U, s: u32) -> Self::U;
    /// The low 64 bits of `a · c` (`wrapping_mul`).
    fn u_mul(a: Self::U, c: u64) -> Self::U;
    /// The `f64` of these bits, lane by lane (a reinterpretation, no conversion).
    fn from_bits(u: Self::U) -> Self;
    /// The bits of `self`, lane by lane.
    fn to_bits(self) -> Self::U;
}

impl Lanes for f64 {
    const W: usize = 1;
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        s[0]
    }
    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        s[0] = self;
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        self.mul_add(b, c)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn bits(m: bool) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    type U = u64;
    #[inline(always)]
    fn u_splat(v: u64) -> u64 {
        v
    }
    #[inline(always)]
    fn u_load(s: &[u64]) -> u64 {
        s[0]
    }
    #[inline(always)]
    fn u_add(a: u64, b: u64) -> u64 {
        a.wrapping_add(b)
    }
    #[inline(always)]
    fn u_xor(a: u64, b: u64) -> u64 {
        a ^ b
    }
    #[inline(always)]
    fn u_or(a: u64, b: u64) -> u64 {
        a | b
    }
    #[inline(always)]
    fn u_and(a: u64, b: u64) -> u64 {
        a & b
    }
    #[inline(always)]
    fn u_shr(a: u64, s: u32) -> u64 {
        a >> s
    }
    #[inline(always)]
    fn u_mul(a: u64, c: u64) -> u64 {
        a.wrapping_mul(c)
    }
    #[inline(always)]
    fn from_bits(u: u64) -> f64 {
        f64::from_bits(u)
    }
    #[inline(always)]
    fn to_bits(self) -> u64 {
        f64::to_bits(self)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{F64x4, F64x8};

#[cfg(target_arch = "x86_64")]
mod x86 {
    // SAFETY (every `unsafe` block of this module): the intrinsics need AVX2 + FMA (F64x4) or AVX-512F (F64x8);
    // these types are only constructed inside functions compiled with those target features (F64x8: AVX-512F
    // and AVX-512DQ), which are only
    // called after `is_x86_feature_detected!` confirmed them (crate::sim::kernel). Loads and stores check the
    // slice length first.
    use super::Lanes;
    use std::arch::x86_64::*;

    /// Four lanes in an AVX register.
    #[derive(Clone, Copy)]
    pub(crate) struct F64x4(__m256d);

    impl Lanes for F64x4 {
        const W: usize = 4;
        type Mask = __m256d;
        #[inline(always)]
        fn splat(v: f64) -> Self {
            unsafe { F64x4(_mm256_set1_pd(v)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            assert!(s.len() >= 4);
            unsafe { F64x4(_mm256_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn store(self, s: &mut [f64]) {
            assert!(s.len() >= 4);
            unsafe { _mm256_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            unsafe { F64x4(_mm256_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_max_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_min_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe { F64x4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn and(a: __m256d, b: __m256d) -> __m256d {
            unsafe { _mm256_and_pd(a, b) }
        }
        #[inline(always)]
        fn select(m: __m256d, a: Self, b: Self) -> Self {
            unsafe { F64x4(_mm256_blendv_pd(b.0, a.0, m)) }
        }
        #[inline(always)]
        fn bits(m: __m256d) -> u32 {
            unsafe { _mm256_movemask_pd(m) as u32 }
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            unsafe { F64x4(_mm256_div_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { F64x4(_mm256_sqrt_pd(self.0)) }
        }
        type U = __m256i;
        #[inline(always)]
        fn u_splat(v: u64) -> __m256i {
            unsafe { _mm256_set1_epi64x(v as i64) }
        }
        #[inline(always)]
        fn u_load(s: &[u64]) -> __m256i {
            assert!(s.len() >= 4);
            unsafe { _mm256_loadu_si256(s.as_ptr() as *const __m256i) }
        }
        #[inline(always)]
        fn u_add(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_add_epi64(a, b) }
        }
        #[inline(always)]
        fn u_xor(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_xor_si256(a, b) }
        }
        #[inline(always)]
        fn u_or(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_or_si256(a, b) }
        }
        #[inline(always)]
        fn u_and(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_and_si256(a, b) }
        }
        #[inline(always)]
        fn u_shr(a: __m256i, s: u32) -> __m256i {
            unsafe { _mm256_srl_epi64(a, _mm_cvtsi32_si128(s as i32)) }
        }
        #[inline(always)]
        fn u_mul(a: __m256i, c: u64) -> __m256i {
            // (a_lo c_lo) + ((a_hi c_lo + a_lo c_hi) << 32), modulo 2⁶⁴: AVX2 has no 64-bit multiply
            unsafe {
                let (clo, chi) = (
                    _mm256_set1_epi64x((c & 0xFFFF_FFFF) as i64),
                    _mm256_set1_epi64x((c >> 32) as i64),
                );
                let lo = _mm256_mul_epu32(a, clo);
                let cross = _mm256_add_epi64(
                    _mm256_mul_epu32(_mm256_srli_epi64::<32>(a), clo),
                    _mm256_mul_epu32(a, chi),
                );
                _mm256_add_epi64(lo, _mm256_slli_epi64::<32>(cross))
            }
        }
        #[inline(always)]
        fn from_bits(u: __m256i) -> Self {
            unsafe { F64x4(_mm256_castsi256_pd(u)) }
        }
        #[inline(always)]
        fn to_bits(self) -> __m256i {
            unsafe { _mm256_castpd_si256(self.0) }
        }
    }

    /// Eight lanes in an AVX-512 register.
    #[derive(Clone, Copy)]
    pub(crate) struct F64x8(__m512d);

    impl Lanes for F64x8 {
        const W: usize = 8;
        type Mask = __mmask8;
        #[inline(always)]
        fn splat(v: f64) -> Self {
            unsafe { F64x8(_mm512_set1_pd(v)) }
        }
        #[inline(always)]
        fn load(s: &[f64]) -> Self {
            assert!(s.len() >= 8);
            unsafe { F64x8(_mm512_loadu_pd(s.as_ptr())) }
        }
        #[inline(always)]
        fn store(self, s: &mut [f64]) {
            assert!(s.len() >= 8);
            unsafe { _mm512_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { F64x8(_mm512_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { F64x8(_mm512_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { F64x8(_mm512_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            unsafe { F64x8(_mm512_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // vmaxpd: `a > b ? a : b`, the second operand for a NaN or for two zeros (tested in kernel.rs).
            unsafe { F64x8(_mm512_max_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            unsafe { F64x8(_mm512_min_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe { F64x8(_mm512_abs_pd(self.0)) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn and(a: __mmask8, b: __mmask8) -> __mmask8 {
            a & b
        }
        #[inline(always)]
        fn select(m: __mmask8, a: Self, b: Self) -> Self {
            unsafe { F64x8(_mm512_mask_blend_pd(m, b.0, a.0)) }
        }
        #[inline(always)]
        fn bits(m: __mmask8) -> u32 {
            m as u32
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            unsafe { F64x8(_mm512_div_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { F64x8(_mm512_sqrt_pd(self.0)) }
        }
        type U = __m512i;
        #[inline(always)]
        fn u_splat(v: u64) -> __m512i {
            unsafe { _mm512_set1_epi64(v as i64) }
        }
        #[inline(always)]
        fn u_load(s: &[u64]) -> __m512i {
            assert!(s.len() >= 8);
            unsafe { _mm512_loadu_si512(s.as_ptr() as *const _) }
        }
        #[inline(always)]
        fn u_add(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_add_epi64(a, b) }
        }
        #[inline(always)]
        fn u_xor(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_xor_si512(a, b) }
        }
        #[inline(always)]
        fn u_or(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_or_si512(a, b) }
        }
        #[inline(always)]
        fn u_and(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_and_si512(a, b) }
        }
        #[inline(always)]
        fn u_shr(a: __m512i, s: u32) -> __m512i {
            unsafe { _mm512_srl_epi64(a, _mm_cvtsi32_si128(s as i32)) }
        }
        #[inline(always)]
        fn u_mul(a: __m512i, c: u64) -> __m512i {
            // vpmullq (AVX-512DQ, which the AVX-512 kernel requires)
            unsafe { _mm512_mullo_epi64(a, _mm512_set1_epi64(c as i64)) }
        }
        #[inline(always)]
        fn from_bits(u: __m512i) -> Self {
            unsafe { F64x8(_mm512_castsi512_pd(u)) }
        }
        #[inline(always)]
        fn to_bits(self) -> __m512i {
            unsafe { _mm512_castpd_si512(self.0) }
        }
    }
}

/// Two lane vectors side by side: `2 W` lanes whose two halves are independent chains of the same operations, so
/// that the CPU overlaps them and the loop's latency is hidden.
#[derive(Clone, Copy)]
pub(crate) struct X2<V>(V, V);

impl<V: Lanes> Lanes for X2<V> {
    const W: usize = 2 * V::W;
    type Mask = (V::Mask, V::Mask);
    #[inline(always)]
    fn splat(v: f64) -> Self {
        X2(V::splat(v), V::splat(v))
    }
    #[inline(always)]
    fn load(s: &[f64]) -> Self {
        X2(V::load(s), V::load(&s[V::W..]))
    }
    #[inline(always)]
    fn store(self, s: &mut [f64]) {
        self.0.store(s);
        self.1.store(&mut s[V::W..]);
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        X2(self.0.add(o.0), self.1.add(o.1))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        X2(self.0.sub(o.0), self.1.sub(o.1))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        X2(self.0.mul(o.0), self.1.mul(o.1))
    }
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        X2(self.0.fma(b.0, c.0), self.1.fma(b.1, c.1))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        X2(self.0.max(o.0), self.1.max(o.1))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        X2(self.0.min(o.0), self.1.min(o.1))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        X2(self.0.abs(), self.1.abs())
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        (self.0.le(o.0), self.1.le(o.1))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        (self.0.gt(o.0), self.1.gt(o.1))
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        (V::and(a.0, b.0), V::and(a.1, b.1))
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        X2(V::select(m.0, a.0, b.0), V::select(m.1, a.1, b.1))
    }
    #[inline(always)]
    fn bits(m: Self::Mask) -> u32 {
        V::bits(m.0) | V::bits(m.1) << V::W
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        X2(self.0.div(o.0), self.1.div(o.1))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        X2(self.0.sqrt(), self.1.sqrt())
    }
    type U = (V::U, V::U);
    #[inline(always)]
    fn u_splat(v: u64) -> Self::U {
        (V::u_splat(v), V::u_splat(v))
    }
    #[inline(always)]
    fn u_load(s: &[u64]) -> Self::U {
        (V::u_load(s), V::u_load(&s[V::W..]))
    }
    #[inline(always)]
    fn u_add(a: Self::U, b: Self::U) -> Self::U {
        (V::u_add(a.0, b.0), V::u_add(a.1, b.1))
    }
    #[inline(always)]
    fn u_xor(a: Self::U, b: Self::U) -> Self::U {
        (V::u_xor(a.0, b.0), V::u_xor(a.1, b.1))
    }
    #[inline(always)]
    fn u_or(a: Self::U, b: Self::U) -> Self::U {
        (V::u_or(a.0, b.0), V::u_or(a.1, b.1))
    }
    #[inline(always)]
    fn u_and(a: Self::U, b: Self::U) -> Self::U {
        (V::u_and(a.0, b.0), V::u_and(a.1, b.1))
    }
    #[inline(always)]
    fn u_shr(a: Self::U, s: u32) -> Self::U {
        (V::u_shr(a.0, s), V::u_shr(a.1, s))
    }
    #[inline(always)]
    fn u_mul(a: Self::U, c: u64) -> Self::U {
        (V::u_mul(a.0, c), V::u_mul(a.1, c))
    }
    #[inline(always)]
    fn from_bits(u: Self::U) -> Self {
        X2(V::from_bits(u.0), V::from_bits(u.1))
    }
    #[inline(always)]
    fn to_bits(self) -> Self::U {
        (self.0.to_bits(), self.1.to_bits())
    }
}
