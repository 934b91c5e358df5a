//! One sample of the OBDSMC loop, (3.2)–(3.6), with delay lines, a true plant and disturbances — written once,
//! for one simulation ([`Loop::step`], [`crate::simulate`]) and for many side by side (the sweep kernel,
//! [`crate::sim::kernel`]), so that the two cannot disagree. The plant has `m ≥ 1` inputs and `p ≥ 1` outputs.
//!
//! # Where a delay sits
//!
//! Three delays, each of its own name (they combine; each is `0` by default):
//!
//! | option | name | the plant applies | the observer is fed |
//! |---|---|---|---|
//! | `observer_delay = d` | late observer data | `u(k)` | `u(k-1-d)`, `y(k-1-d)` |
//! | `input_delay = d_in` | unseen plant-input delay | `u(k - d_in)` | the computed `u(k-1)`, `y(k-1)` |
//! | `computation_delay = d_c` | seen plant-input (computational) delay | `u(k - d_c)` | the applied `u(k-1-d_c)`, `y(k-1)` |
//!
//! Under a computational delay alone the estimation error obeys `e(k) = (A - H C) e(k-1)` on an exact model
//! (the observer is fed what the plant received); under an unseen input delay it does not. Combined, the
//! applied input is `u_c(k) = u(k - d_c)`, the observer is fed `u_c(k-1-d)`, and the plant applies
//! `u_c(k - d_in) = u(k - d_c - d_in)`. With `m` inputs every line holds `m`-vectors (`p`-vectors for `y`).
//!
//! **Predicting observer** (`predictor = true`): with late observer data the observer's state `x̂(k)` estimates
//! `x(k - d)`; the law then sees, instead of `x̂(k)`, the prediction
//!
//! ```text
//! x̂_p(k) = A^d x̂(k) + Σ_{j=0}^{d-1} A^{d-1-j} B u_c(k-d+j),
//! ```
//!
//! computed as `z ← A z + B u_c(k-d+j)`, `j = 0 … d-1`, from `z = x̂(k)`, with the inputs the observer has been
//! fed since (already computed; zero before `k = 0`): a Smith-predictor-like correction. From
//! `d =` [`crate::sim::predictor::RUNNING_FROM`] on (and while `‖A^d‖_∞` stays within
//! [`crate::sim::predictor::MAX_GROWTH`]) the sum is kept running instead, `O(n²)` a sample whatever `d` is, and
//! re-anchored every `d` samples ([`crate::sim::predictor`]). On an exact model with
//! only late observer data it recovers `x̂_p(k) = x(k)` once the observer has converged. The recorded `x̂` stays
//! the observer's state.
//!
//! # The step
//!
//! At sample `k`, in this order:
//!
//! 1. measurement `y(k) = C_p x(k) + v(k)` (`p` values);
//! 2. observer (3.2), for `k ≥ 1`: `x̂(k) = (A - H C) x̂(k-1) + B u_o + H y_o` with `u_o = u_c(k-1-d)`,
//!    `y_o = y(k-1-d)` (zero before `k = 0`); `x̂(0) = x̂₀`; then, with the predictor, `x̂_p(k)` (else
//!    `x̂_p(k) = x̂(k)`);
//! 3. sliding variables `s(k) = G (x_d(k) - x̂_p(k))` (`m` values) and the law (3.3)
//!    `u(k) = (G B)⁻¹ [G((I - A) x̂_p(k) + Δx_d(k)) + K sat(s(k)/φ)]`, `Δx_d(k) = x_d(k+1) - x_d(k)`, with `sat`
//!    of (3.6) channel by channel (`K sat(s/φ)` is the vector of `K_i sat(s_i/φ_i)`); with actuator limits,
//!    `u_i(k)` is clipped to `[-u_max,i, u_max,i]` (the clipped value is what the plant and the observer
//!    receive); with Gao's reaching law ([`crate::Law::Reaching`]) the law is instead
//!    `u(k) = (G B)⁻¹ [G((I - A) x̂_p(k) + Δx_d(k)) + (qT) s(k) + (εT) sgn(s(k))]`, channel by channel with
//!    `q_i T`, `ε_i T`, so that `s(k+1) = (1 - qT) s(k) - εT sgn(s(k))` on an exact model (Gao, Wang & Homaifa,
//!    IEEE Trans. Ind. Electron. 42(2), 1995); with Su, Drakunov & Özgüner's law
//!    ([`crate::Law::DisturbanceEstimate`], IEEE Trans. Autom. Control 45(3), 2000)
//!    `u(k) = (G B)⁻¹ [eq(k) + s(k)] + d̂(k)` with `eq(k) = G((I - A) x̂_p(k) + Δx_d(k))`, the estimate
//!    `d̂(k) = (G B)⁻¹ s(k) + r(k-1)` (`d̂(0) = 0`) and the memory `r(k) = u(k) - (G B)⁻¹ [eq(k) + s(k)]` of the
//!    limited `u(k)`: `(G B) d̂(k)` is `s(k) - σ(k-1)`, the deviation of `s(k)` from its prediction
//!    `σ(k-1) = s(k-1) + eq(k-1) - G B u(k-1)`, so that `s(k+1) = δ(k) - δ(k-1)` on an exact model (`δ(k)` the
//!    disturbance's effect, `s(k+1) - σ(k)`); with Bartoszewicz's law ([`crate::Law::Bartoszewicz`], IEEE Trans.
//!    Ind. Electron. 45(4), 1998) `u(k) = (G B)⁻¹ [eq(k) + s(k) - s_d(k+1) + (d_l + d_u)/2]` with
//!    `s_d(k+1) = s(0) max(k* - k - 1, 0)/k*`; with the implicit law ([`crate::Law::Implicit`])
//!    `u(k) = (G B)⁻¹ [eq(k) + proj_[-K, K](s(k))]`, so that `s(k+1) = s(k) - proj_[-K, K](s(k))`; with the
//!    super-twisting law ([`crate::Law::SuperTwisting`], Seeber & Andritsch, Automatica 173, 2025)
//!    `u(k) = (G B)⁻¹ [eq(k) + ν(k)]`, `ν = a sgn(ζ) ρ - V(k+1)` with `a = k_1 T`, `b = k_2 T²`, the predicted next
//!    value `ζ(k) = s(k) + V(k) + d̂(k-1)`, `d̂(k-1) = s(k) - σ(k-1)` (`d̂(-1) = 0`), the integrator
//!    `V(k+1) = V(k) - proj_[-b, b](ζ)` and `ρ = 2c/(a + √(a² + 4c))`, `c = max(|ζ| - b, 0)` (the implicit Euler
//!    step solved in closed form), and the prediction `σ(k) = s(k) - ν(k)`; where a limit clips a channel of a
//!    lane, the applied `ν_a = G B u - eq` conditions the integrator,
//!    `V(k+1) = V(k) - proj_[-b, b](ν_a + V(k))` (the step at the realizable `ζ_r` for which the law returns
//!    `ν_a`), and `σ(k) = s(k) - ν_a`. The memories (`r`, `s(0)`, `V` and `σ`;
//!    `2 m` values) are the law's memory in the step's state, carried in [`State`] by one
//!    simulation. The same limits follow;
//! 4. true plant `x(k+1) = A_p x(k) + B_p (u(k - d_c - d_in) + w(k))` (zero before `k = 0`).
//!
//! The design model `(A, B, C)` of the observer and the law may differ from the plant `(A_p, B_p, C_p)`, in
//! order too (not in `m` or `p`). The delay lines are rings of `m`- and `p`-vectors; nothing is allocated per
//! step (run-time sizes up to 16 use stack buffers).
//!
//! # The arithmetic, fixed
//!
//! The step is generic over the lane type (`Lanes`: `f64` or a SIMD vector) and every lane performs the same
//! IEEE operations in the same order, so a sweep point and its `simulate` run agree bit for bit. With
//! `fma(a, b, c) = a·b + c` rounded once and `dot(a, x) = fma(a_{n-1}, x_{n-1}, … fma(a_1, x_1, a_0 x_0))`:
//!
//! * `y_l = dot(C_{p,l}, x)`, then `y_l + v_l` when the scenario has measurement noise;
//! * observer row `i`: starting from `b_{i,0} u_{o,0}`, `fma(b_{i,j}, u_{o,j}, ·)` for `j = 1 … m-1`, then
//!   `fma(h_{i,l}, y_{o,l}, ·)` for `l = 0 … p-1`, then `fma(F_{i,j}, x̂_j, ·)` for `j = 0 … n-1`, with
//!   `F = A - H C` (the delayed inputs first: they are known before `x̂(k-1)` is); for `m = p = 1` this is
//!   `fma(F_{i,n-1}, x̂_{n-1}, … fma(F_{i,0}, x̂_0, fma(h_i, y_o, b_i u_o)))`;
//! * `s_i = G_i x_d(k) - dot(G_i, x̂)` with `G x_d(k)` carried from the previous sample;
//! * `v_i = fma(K_i, sat(s_i · (1/φ_i)), dot((G(I - A))_i, x̂) + (G_i x_d(k+1) - G_i x_d(k)))`, with
//!   `sat(z) = min(max(z, -1), 1)` (x86 `maxpd`/`minpd` rules); then `u_i = dot(((G B)⁻¹)_i, v)` (for one input
//!   `(1/(G B)) · v`) and, with a limit, `min(max(u_i, -u_max,i), u_max,i)`; with the reaching law
//!   `v_i = fma(ε_i T, sgn(s_i), fma(q_i T, s_i, dot((G(I - A))_i, x̂) + (G_i x_d(k+1) - G_i x_d(k))))` with
//!   `sgn(s) = select(s > 0, 1, select(0 > s, -1, 0))` (0 for `s = ±0` and for a NaN); with Su et al.'s law
//!   `v_i = eq_i + s_i`, `a_i = dot(((G B)⁻¹)_i, v)`, `u_i = a_i + (dot(((G B)⁻¹)_i, s) + r_i)` (`u_i = a_i` at
//!   `k = 0`), the limit, then `r_i = u_i - a_i`; with Bartoszewicz's
//!   `v_i = fma(-c_k, s_i(0), eq_i + s_i) + 0.5 (d_{l,i} + d_{u,i})`, `c_k = max(k* - k - 1, 0) as f64 / k*`;
//!   with the super-twisting law `ζ_i = (s_i + V_i) + (s_i - σ_i)` (`s_i + V_i` at `k = 0`),
//!   `V_i ← V_i - min(max(ζ_i, 0 - b_i), b_i)`, `c_i = max(|ζ_i| - b_i, 0)`,
//!   `ρ_i = (2 c_i) / (a_i + sqrt(a_i a_i + 4 c_i))`, `ν_i = a_i select(ζ_i > 0, ρ_i, 0 - ρ_i) - V_i`,
//!   `v_i = eq_i + ν_i`, `σ_i = s_i - ν_i`; after the limits, where `Σ_i |u_i - clip(u_i)| > 0` on a lane,
//!   `ν_{a,i} = dot(G_i, B u) - eq_i` (`(B u)_l = dot(B_l, u)`), `V_i = V_i(k) - min(max(ν_{a,i} + V_i(k),
//!   0 - b_i), b_i)` and `σ_i = s_i - ν_{a,i}`;
//!   with the implicit law `v_i = min(max(s_i, 0 - K_i), K_i) + eq_i` (`eq_i` the sum
//!   `dot((G(I - A))_i, x̂) + (G_i x_d(k+1) - G_i x_d(k))` of the boundary-layer law);
//! * plant row `i`: `dot(A_{p,i}, x)`, then `fma(b_{p,i,j}, u_{a,j} + w_j, ·)` for `j = 0 … m-1` (`u_a` alone
//!   without a disturbance);
//! * prediction row `i`: `dot(A_i, z)`, then `fma(b_{i,j}, u_{c,j}, ·)` for `j = 0 … m-1`; with the running
//!   sum, `x̂_{p,i} = dot((A^d)_i, x̂) + S_i`, the anchor `S_i = dot(B_i, u_c(k-d))` followed by the prediction
//!   rows from `z = S`, and the update row `i` `dot(A_i, S)`, then `fma(b_{i,j}, u_{c,j}(k), ·)`, then
//!   `fma(-(A^d B)_{i,j}, u_{c,j}(k-d), ·)` for `j = 0 … m-1`.
//!
//! `(G B)⁻¹` (an `m x m` matrix, `1/(G B)` for one input) and the reciprocals `1/φ_i` are computed once per
//! design; multiplying by them instead of solving or dividing keeps the divider off the loop's critical path.
//! This order differs from the obdsmc 0.1 step (no FMA, two divisions) by a few units in the last place per
//! sample; the tests bound the difference on their cases.

// Row loops index a coefficient array and the state by the same index (`for j in 0..n`), written out so that
// every product keeps its place in the fixed order of the module docs.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::sim::lanes::Lanes;
use crate::sim::predictor::Running;
use crate::system::{Design, Law, Options, Plant};
use crate::validate;

/// `sat(z)` of (3.6), the plain clamp (the reference implementations of the tests use it).
#[inline]
pub fn sat(z: f64) -> f64 {
    z.clamp(-1.0, 1.0)
}

/// `A - H C`, row-major: entry `(i, j)` is `a_ij - Σ_l h_il c_lj` (summed left to right from `l = 0`).
pub(crate) fn observer_matrix(a: &DMatrix<f64>, h: &DMatrix<f64>, c: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let p = c.nrows();
    (0..n * n)
        .map(|ij| {
            let (i, j) = (ij / n, ij % n);
            let mut hc = h[(i, 0)] * c[(0, j)];
            for l in 1..p {
                hc += h[(i, l)] * c[(l, j)];
            }
            a[(i, j)] - hc
        })
        .collect()
}

/// The row `g (I - A)` into `out`: entry `j` is `g_j - Σ_i g_i a_ij` (summed left to right).
pub(crate) fn law_row_into(a: &DMatrix<f64>, g: &[f64], out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        let mut acc = g[0] * a[(0, j)];
        for (i, gi) in g.iter().enumerate().skip(1) {
            acc += gi * a[(i, j)];
        }
        *o = g[j] - acc;
    }
}

/// `G (I - A)` of a surface `G` (`m x n`, row-major `g`) into `out` (row-major), row by row.
pub(crate) fn law_rows_into(a: &DMatrix<f64>, g: &[f64], out: &mut [f64]) {
    let n = a.nrows();
    for (gi, oi) in g.chunks_exact(n).zip(out.chunks_exact_mut(n)) {
        law_row_into(a, gi, oi);
    }
}

/// A matrix as a row-major vector.
pub(crate) fn row_major(a: &DMatrix<f64>) -> Vec<f64> {
    let (r, c) = a.shape();
    (0..r * c).map(|ij| a[(ij / c, ij % c)]).collect()
}

// ---------------------------------------------------------------------------------------------------------------
// The one step

/// A model and plant order and the numbers of inputs and outputs, known at compile time ([`Fixed`]) or not
/// ([`Dynamic`]): with [`Fixed`] every loop over a row is unrolled and the temporaries are local arrays
/// (registers).
pub(crate) trait Order: Copy {
    /// `n` values.
    type Sn<V: Lanes>: AsRef<[V]> + AsMut<[V]>;
    /// `n_p` values.
    type Snp<V: Lanes>: AsRef<[V]> + AsMut<[V]>;
    /// `m` values.
    type Sm<V: Lanes>: AsRef<[V]> + AsMut<[V]>;
    /// A block of [`BLOCK`] samples of `m` values, and of `p` values.
    type Bm<V: Lanes>: AsRef<[V]> + AsMut<[V]>;
    type Bp<V: Lanes>: AsRef<[V]> + AsMut<[V]>;
    fn bm<V: Lanes>(self) -> Self::Bm<V>;
    fn bp<V: Lanes>(self) -> Self::Bp<V>;
    fn n(self) -> usize;
    fn np(self) -> usize;
    fn m(self) -> usize;
    fn p(self) -> usize;
    fn sn<V: Lanes>(self) -> Self::Sn<V>;
    fn snp<V: Lanes>(self) -> Self::Snp<V>;
    fn sm<V: Lanes>(self) -> Self::Sm<V>;
}

/// Samples per block of the sweep kernel's metrics.
pub(crate) const BLOCK: usize = 32;

/// A block of [`BLOCK`] samples of `C` values each, on the stack, seen as one flat slice.
#[derive(Clone, Copy)]
pub(crate) struct Blk<V, const C: usize>([[V; C]; BLOCK]);

impl<V, const C: usize> AsRef<[V]> for Blk<V, C> {
    #[inline(always)]
    fn as_ref(&self) -> &[V] {
        self.0.as_flattened()
    }
}

impl<V, const C: usize> AsMut<[V]> for Blk<V, C> {
    #[inline(always)]
    fn as_mut(&mut self) -> &mut [V] {
        self.0.as_flattened_mut()
    }
}

/// Orders `N` (model) and `NP` (plant), `M` inputs and `P` outputs fixed at compile time.
#[derive(Clone, Copy)]
pub(crate) struct Fixed<const N: usize, const NP: usize, const M: usize = 1, const P: usize = 1>;

impl<const N: usize, const NP: usize, const M: usize, const P: usize> Order for Fixed<N, NP, M, P> {
    type Sn<V: Lanes> = [V; N];
    type Snp<V: Lanes> = [V; NP];
    type Sm<V: Lanes> = [V; M];
    type Bm<V: Lanes> = Blk<V, M>;
    type Bp<V: Lanes> = Blk<V, P>;
    #[inline(always)]
    fn bm<V: Lanes>(self) -> Blk<V, M> {
        Blk([[V::splat(0.0); M]; BLOCK])
    }
    #[inline(always)]
    fn bp<V: Lanes>(self) -> Blk<V, P> {
        Blk([[V::splat(0.0); P]; BLOCK])
    }
    #[inline(always)]
    fn n(self) -> usize {
        N
    }
    #[inline(always)]
    fn np(self) -> usize {
        NP
    }
    #[inline(always)]
    fn m(self) -> usize {
        M
    }
    #[inline(always)]
    fn p(self) -> usize {
        P
    }
    #[inline(always)]
    fn sn<V: Lanes>(self) -> [V; N] {
        [V::splat(0.0); N]
    }
    #[inline(always)]
    fn snp<V: Lanes>(self) -> [V; NP] {
        [V::splat(0.0); NP]
    }
    #[inline(always)]
    fn sm<V: Lanes>(self) -> [V; M] {
        [V::splat(0.0); M]
    }
}

/// Values of a run-time count: on the stack up to [`INLINE`] of them (no allocation per step), on the heap
/// beyond.
#[derive(Clone)]
pub(crate) enum Buf<V> {
    Inline([V; INLINE], usize),
    Heap(Vec<V>),
}

/// The most values a [`Buf`] holds on the stack.
pub(crate) const INLINE: usize = 16;

impl<V: Lanes> Buf<V> {
    #[inline(always)]
    pub(crate) fn zeros(len: usize) -> Self {
        if len <= INLINE {
            Buf::Inline([V::splat(0.0); INLINE], len)
        } else {
            Buf::Heap(vec![V::splat(0.0); len])
        }
    }
}

impl<V> AsRef<[V]> for Buf<V> {
    #[inline(always)]
    fn as_ref(&self) -> &[V] {
        match self {
            Buf::Inline(a, len) => &a[..*len],
            Buf::Heap(v) => v,
        }
    }
}

impl<V> AsMut<[V]> for Buf<V> {
    #[inline(always)]
    fn as_mut(&mut self) -> &mut [V] {
        match self {
            Buf::Inline(a, len) => &mut a[..*len],
            Buf::Heap(v) => v,
        }
    }
}

/// Orders and channel counts known at run time.
#[derive(Clone, Copy)]
pub(crate) struct Dynamic {
    pub n: usize,
    pub np: usize,
    pub m: usize,
    pub p: usize,
}

impl Order for Dynamic {
    type Sn<V: Lanes> = Buf<V>;
    type Snp<V: Lanes> = Buf<V>;
    type Sm<V: Lanes> = Buf<V>;
    type Bm<V: Lanes> = Vec<V>;
    type Bp<V: Lanes> = Vec<V>;
    #[inline(always)]
    fn bm<V: Lanes>(self) -> Vec<V> {
        vec![V::splat(0.0); BLOCK * self.m]
    }
    #[inline(always)]
    fn bp<V: Lanes>(self) -> Vec<V> {
        vec![V::splat(0.0); BLOCK * self.p]
    }
    #[inline(always)]
    fn n(self) -> usize {
        self.n
    }
    #[inline(always)]
    fn np(self) -> usize {
        self.np
    }
    #[inline(always)]
    fn m(self) -> usize {
        self.m
    }
    #[inline(always)]
    fn p(self) -> usize {
        self.p
    }
    #[inline(always)]
    fn sn<V: Lanes>(self) -> Buf<V> {
        Buf::zeros(self.n)
    }
    #[inline(always)]
    fn snp<V: Lanes>(self) -> Buf<V> {
        Buf::zeros(self.np)
    }
    #[inline(always)]
    fn sm<V: Lanes>(self) -> Buf<V> {
        Buf::zeros(self.m)
    }
}

/// What the step needs of the design and the plant, one value per lane. Matrices are row-major.
#[derive(Clone, Copy)]
pub(crate) struct Coefs<'a, V> {
    /// `A - H C` (`n x n`), shared by the lanes (a scalar broadcast at its use can serve several vectors).
    pub f: &'a [f64],
    /// `A` (`n x n`), for the predictor.
    pub a: &'a [f64],
    /// Samples the predictor propagates (`observer_delay` with the predictor, else 0).
    pub predict: usize,
    /// `A^d` and `A^d B` (row-major) where the predictor keeps its sum running ([`crate::sim::predictor`]);
    /// `None`: the direct sum.
    pub running: Option<(&'a [f64], &'a [f64])>,
    /// The unseen input delay `d_in`: `u_c(k)` sits `d_in` slots past the oldest of the input line.
    pub input_delay: usize,
    /// `B` (`n x m`).
    pub b: &'a [f64],
    /// `H` (`n x p`).
    pub h: &'a [f64],
    /// `G` (`m x n`).
    pub g: &'a [V],
    /// `G (I - A)` (`m x n`).
    pub gm: &'a [V],
    /// `(G B)⁻¹` (`m x m`; `1 / (G B)` for one input).
    pub inv_gb: &'a [V],
    /// `K_i` (`m`).
    pub k: &'a [V],
    /// `1 / φ_i` (`m`).
    pub inv_phi: &'a [V],
    /// The true plant.
    pub plant: PlantCoefs<'a, V>,
    /// `u_max,i` (`m`), if limited.
    pub u_max: Option<&'a [f64]>,
    /// The switching law and its parameters (shared by the lanes).
    pub law: LawCoefs<'a>,
    /// Whether `w` and `v` are added (a scenario without them skips the additions).
    pub disturbed: bool,
    pub noisy: bool,
}

/// The switching law as the step reads it ([`crate::Law`]; the parameters are shared by the lanes, `m` values
/// each).
#[derive(Clone, Copy, Debug)]
pub(crate) enum LawCoefs<'a> {
    /// The boundary-layer law (3.3), `K_i` and `1/φ_i` from [`Coefs`].
    BoundaryLayer,
    /// Gao's reaching law, `(q_i T, ε_i T)`.
    Reaching { qt: &'a [f64], et: &'a [f64] },
    /// Su, Drakunov & Özgüner's law (its memory `r(k-1)` in [`Rings::law`]).
    DisturbanceEstimate,
    /// Bartoszewicz's law, `d_{l,i}`, `d_{u,i}` and `k*` (the memory `s(0)` in [`Rings::law`]).
    Bartoszewicz {
        lower: &'a [f64],
        upper: &'a [f64],
        steps: usize,
    },
    /// The implicit sign law with `K_i` from [`Coefs`].
    Implicit,
    /// The super-twisting law, `k_{1,i} T` and `k_{2,i} T²` (the integrator `V(k)` and the prediction
    /// `σ(k-1)` in [`Rings::law`]).
    SuperTwisting { k1t: &'a [f64], k2t2: &'a [f64] },
}

impl<'a> LawCoefs<'a> {
    /// The law as the step reads it.
    pub(crate) fn of(law: &'a Law) -> Self {
        match law {
            Law::BoundaryLayer => LawCoefs::BoundaryLayer,
            Law::Reaching { qt, et } => LawCoefs::Reaching { qt, et },
            Law::DisturbanceEstimate => LawCoefs::DisturbanceEstimate,
            Law::Bartoszewicz { lower, upper, steps } => LawCoefs::Bartoszewicz {
                lower,
                upper,
                steps: *steps,
            },
            Law::Implicit => LawCoefs::Implicit,
            Law::SuperTwisting { k1t, k2t2 } => LawCoefs::SuperTwisting { k1t, k2t2 },
        }
    }
}

/// The true plant `(A_p, B_p, C_p)` (row-major; `B_p` is `n_p x m`, `C_p` is `p x n_p`): the same for every lane
/// (broadcast at its use, one load for several vectors) or one per lane.
#[derive(Clone, Copy)]
pub(crate) enum PlantCoefs<'a, V> {
    Shared { a: &'a [f64], b: &'a [f64], c: &'a [f64] },
    Lanes { a: &'a [V], b: &'a [V], c: &'a [V] },
}

/// Entry `i` of a coefficient array as a lane vector.
trait Entries<V>: Copy {
    fn at(self, i: usize) -> V;
}

/// Entries shared by the lanes.
#[derive(Clone, Copy)]
struct Shared<'a>(&'a [f64]);

/// One vector of entries per coefficient.
#[derive(Clone, Copy)]
struct PerLane<'a, V>(&'a [V]);

impl<V: Lanes> Entries<V> for Shared<'_> {
    #[inline(always)]
    fn at(self, i: usize) -> V {
        V::splat(self.0[i])
    }
}

impl<V: Lanes> Entries<V> for PerLane<'_, V> {
    #[inline(always)]
    fn at(self, i: usize) -> V {
        self.0[i]
    }
}

/// `y_l = dot(C_{p,l}, x)` for the `y.len()` outputs.
#[inline(always)]
fn output<V: Lanes, E: Entries<V>>(c: E, x: &[V], y: &mut [V]) {
    let np = x.len();
    for (l, yl) in y.iter_mut().enumerate() {
        let mut acc = c.at(l * np).mul(x[0]);
        for j in 1..np {
            acc = c.at(l * np + j).fma(x[j], acc);
        }
        *yl = acc;
    }
}

/// `x ← A_p x + B_p drive`, row `i` as `dot(A_{p,i}, x)` then `fma(b_{i,j}, drive_j, ·)`.
#[inline(always)]
fn advance<V: Lanes, O: Order, E: Entries<V>>(o: O, a: E, b: E, x: &mut [V], drive: &[V]) {
    let np = x.len();
    let m = o.m();
    let mut t = o.snp::<V>();
    for (i, ti) in t.as_mut().iter_mut().enumerate() {
        let mut acc = a.at(i * np).mul(x[0]);
        for j in 1..np {
            acc = a.at(i * np + j).fma(x[j], acc);
        }
        for j in 0..m {
            acc = b.at(i * m + j).fma(drive[j], acc);
        }
        *ti = acc;
    }
    x.copy_from_slice(t.as_ref());
}

/// The delay lines of a group of lanes: `u_obs`, `y_obs` hold the last `d + 1` vectors `u_c(k-1) … u_c(k-1-d)`
/// and `y(k-1) … y(k-1-d)` (`m` and `p` values a slot; `obs_head` is the oldest slot), `u_in` the last
/// `d_in + d_c + 1` controls.
pub(crate) struct Rings<'a, V> {
    /// The predictor's running sum `S(k)` (`n` values; unused without it).
    pub sum: &'a mut [V],
    pub u_obs: &'a mut [V],
    pub y_obs: &'a mut [V],
    pub u_in: &'a mut [V],
    pub obs_head: usize,
    pub in_head: usize,
    /// Slots of the observer lines (`d + 1`) and of the plant-input line (`d_in + d_c + 1`).
    pub obs_slots: usize,
    pub in_slots: usize,
    /// The law's memory, `2 m` values: `r(k-1)` of Su et al.'s law and `s(0)` of Bartoszewicz's in the first
    /// `m`, the super-twisting law's integrator `V(k)` in the first `m` and its prediction `σ(k-1)` of `s(k)` in
    /// the next `m` (unused by the other laws).
    pub law: Buf<V>,
}

/// Values of the law's memory per input ([`Rings::law`]).
pub(crate) const LAW_MEMORY: usize = 2;

impl<'a, V: Lanes> Rings<'a, V> {
    /// Zeroed lines (the loop's inputs before `k = 0`) of `m` inputs.
    pub(crate) fn new(sum: &'a mut [V], u_obs: &'a mut [V], y_obs: &'a mut [V], u_in: &'a mut [V], m: usize) -> Self {
        for r in [&mut *sum, &mut *u_obs, &mut *y_obs, &mut *u_in] {
            r.fill(V::splat(0.0));
        }
        let (obs_slots, in_slots) = (u_obs.len() / m, u_in.len() / m);
        Rings {
            sum,
            u_obs,
            y_obs,
            u_in,
            obs_head: 0,
            in_head: 0,
            obs_slots,
            in_slots,
            law: Buf::zeros(LAW_MEMORY * m),
        }
    }
}

impl<V> Rings<'_, V> {
    /// The observer slot `j` places after the oldest (`u_c(k-1-d+j)` before this sample's entry replaces the
    /// oldest).
    #[inline(always)]
    fn slot(&self, j: usize) -> usize {
        let idx = self.obs_head + j;
        if idx >= self.obs_slots {
            idx - self.obs_slots
        } else {
            idx
        }
    }

    /// The `m` inputs of observer slot `j` past the oldest.
    #[inline(always)]
    fn obs_slot(&self, j: usize, m: usize) -> &[V] {
        let at = self.slot(j) * m;
        &self.u_obs[at..at + m]
    }
}

/// `dot(a, x)` of the module docs, one lane vector per entry.
#[inline(always)]
fn dot_lanes<V: Lanes>(a: &[V], x: &[V]) -> V {
    let mut acc = a[0].mul(x[0]);
    for j in 1..a.len() {
        acc = a[j].fma(x[j], acc);
    }
    acc
}

/// `dot(a, x)` with `x` shared by the lanes.
#[inline(always)]
fn dot_shared<V: Lanes>(a: &[V], x: &[f64]) -> V {
    let mut acc = a[0].mul(V::splat(x[0]));
    for j in 1..a.len() {
        acc = a[j].fma(V::splat(x[j]), acc);
    }
    acc
}

/// `G x_d` of a desired state (`m` values into `out`), as the step carries it from sample to sample.
#[inline(always)]
pub(crate) fn g_xd<V: Lanes>(g: &[V], xd: &[f64], out: &mut [V]) {
    let n = xd.len();
    for (i, o) in out.iter_mut().enumerate() {
        *o = dot_shared(&g[i * n..(i + 1) * n], xd);
    }
}

/// Sample `k` of the loop (module docs) on every lane: `x` is `x(k)` on entry and `x(k+1)` on return, `xh`
/// `x̂(k-1)` on entry and `x̂(k)` on return, `gxd` holds `G x_d(k)` on entry and `G x_d(k+1)` on return (`m`
/// values); `xd1` is `x_d(k+1)`, `w` (`m`) and `v` (`p`) the disturbance and the measurement noise at `k`. The
/// step writes `y(k)` (`p`), `u(k)` (`m`) and `s(k)` (`m`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn step<V: Lanes, O: Order>(
    o: O,
    c: &Coefs<'_, V>,
    x: &mut [V],
    xh: &mut [V],
    gxd: &mut [V],
    rings: &mut Rings<'_, V>,
    k: usize,
    xd1: &[f64],
    w: &[V],
    v: &[V],
    y: &mut [V],
    u: &mut [V],
    s: &mut [V],
) {
    let (n, np, m, p) = (o.n(), o.np(), o.m(), o.p());
    let (x, xh) = (&mut x[..np], &mut xh[..n]);
    let (y, u, s, gxd) = (&mut y[..p], &mut u[..m], &mut s[..m], &mut gxd[..m]);
    let (f, b, h, g, gm) = (
        &c.f[..n * n],
        &c.b[..n * m],
        &c.h[..n * p],
        &c.g[..m * n],
        &c.gm[..m * n],
    );
    let (inv_gb, kk, inv_phi) = (&c.inv_gb[..m * m], &c.k[..m], &c.inv_phi[..m]);
    // 1. measurement
    match c.plant {
        PlantCoefs::Shared { c: cp, .. } => output(Shared(&cp[..p * np]), x, y),
        PlantCoefs::Lanes { c: cp, .. } => output(PerLane(&cp[..p * np]), x, y),
    }
    if c.noisy {
        for l in 0..p {
            y[l] = y[l].add(v[l]);
        }
    }
    // 2. observer (3.2) for k ≥ 1, from the oldest entries of the observer delay line
    if k >= 1 {
        let (hu, hy) = (rings.obs_head * m, rings.obs_head * p);
        let (u_o, y_o) = (&rings.u_obs[hu..hu + m], &rings.y_obs[hy..hy + p]);
        let mut t = o.sn::<V>();
        for (i, ti) in t.as_mut().iter_mut().enumerate() {
            let mut acc = V::splat(b[i * m]).mul(u_o[0]);
            for j in 1..m {
                acc = V::splat(b[i * m + j]).fma(u_o[j], acc);
            }
            for l in 0..p {
                acc = V::splat(h[i * p + l]).fma(y_o[l], acc);
            }
            for j in 0..n {
                acc = V::splat(f[i * n + j]).fma(xh[j], acc);
            }
            *ti = acc;
        }
        xh.copy_from_slice(t.as_ref());
    }
    // the predictor: x̂_p(k) from x̂(k) and u_c(k-d) … u_c(k-1), the slots after the oldest
    let mut xp;
    let est: &[V] = if c.predict > 0 {
        let a = &c.a[..n * n];
        xp = o.sn::<V>();
        let zp = xp.as_mut();
        let mut t = o.sn::<V>();
        match c.running {
            None => {
                zp.copy_from_slice(xh);
                for j in 1..=c.predict {
                    let uc = rings.obs_slot(j, m);
                    for (i, ti) in t.as_mut().iter_mut().enumerate() {
                        let mut acc = V::splat(a[i * n]).mul(zp[0]);
                        for l in 1..n {
                            acc = V::splat(a[i * n + l]).fma(zp[l], acc);
                        }
                        for jj in 0..m {
                            acc = V::splat(b[i * m + jj]).fma(uc[jj], acc);
                        }
                        *ti = acc;
                    }
                    zp.copy_from_slice(t.as_ref());
                }
            }
            Some((ad, _)) => {
                // the anchor: S(k) = Σ A^{d-1-j} B u_c(k-d+j) directly, from z = B u_c(k-d)
                if k % c.predict == 0 {
                    let at = rings.slot(1) * m;
                    let (sum, uc) = (&mut rings.sum[..n], &rings.u_obs[at..at + m]);
                    for (i, si) in sum.iter_mut().enumerate() {
                        let mut acc = V::splat(b[i * m]).mul(uc[0]);
                        for jj in 1..m {
                            acc = V::splat(b[i * m + jj]).fma(uc[jj], acc);
                        }
                        *si = acc;
                    }
                    for j in 2..=c.predict {
                        let at = rings.slot(j) * m;
                        let uc = &rings.u_obs[at..at + m];
                        let sum = &rings.sum[..n];
                        for (i, ti) in t.as_mut().iter_mut().enumerate() {
                            let mut acc = V::splat(a[i * n]).mul(sum[0]);
                            for l in 1..n {
                                acc = V::splat(a[i * n + l]).fma(sum[l], acc);
                            }
                            for jj in 0..m {
                                acc = V::splat(b[i * m + jj]).fma(uc[jj], acc);
                            }
                            *ti = acc;
                        }
                        rings.sum[..n].copy_from_slice(t.as_ref());
                    }
                }
                // x̂_p(k) = A^d x̂(k) + S(k)
                let (ad, sum) = (&ad[..n * n], &rings.sum[..n]);
                for (i, zi) in zp.iter_mut().enumerate() {
                    let mut acc = V::splat(ad[i * n]).mul(xh[0]);
                    for l in 1..n {
                        acc = V::splat(ad[i * n + l]).fma(xh[l], acc);
                    }
                    *zi = acc.add(sum[i]);
                }
            }
        }
        zp
    } else {
        xh
    };
    // 3. sliding variables and law (3.3), channel by channel, then (G B)⁻¹
    let mut pre = o.sm::<V>();
    // the super-twisting law's V(k) and eq(k), for the conditioning under a limit (made for that law only)
    let mut kept = match (c.law, c.u_max) {
        (LawCoefs::SuperTwisting { .. }, Some(_)) => Some((o.sm::<V>(), o.sm::<V>())),
        _ => None,
    };
    for i in 0..m {
        let (gi, gmi) = (&g[i * n..(i + 1) * n], &gm[i * n..(i + 1) * n]);
        let gxd1 = dot_shared(gi, xd1);
        let si = gxd[i].sub(dot_lanes(gi, est));
        let eq = dot_lanes(gmi, est).add(gxd1.sub(gxd[i]));
        pre.as_mut()[i] = match c.law {
            LawCoefs::BoundaryLayer => {
                let z = si.mul(inv_phi[i]).max(V::splat(-1.0)).min(V::splat(1.0));
                kk[i].fma(z, eq)
            }
            LawCoefs::Reaching { qt, et } => {
                // sgn(s_i): +1, -1, or 0 (also for a NaN, which the q T s_i term carries on)
                let (zero, one) = (V::splat(0.0), V::splat(1.0));
                let sg = V::select(si.gt(zero), one, V::select(zero.gt(si), V::splat(-1.0), zero));
                V::splat(et[i]).fma(sg, V::splat(qt[i]).fma(si, eq))
            }
            // towards s(k+1) = 0; the estimate is added after (G B)⁻¹, below
            LawCoefs::DisturbanceEstimate => eq.add(si),
            LawCoefs::Bartoszewicz { lower, upper, steps } => {
                if k == 0 {
                    rings.law.as_mut()[i] = si;
                }
                // s_d(k+1) = s(0) c_k, c_k = max(k* - k - 1, 0) / k*
                let ck = steps.saturating_sub(k + 1) as f64 / steps as f64;
                let mid = 0.5 * (lower[i] + upper[i]);
                V::splat(-ck).fma(rings.law.as_ref()[i], eq.add(si)).add(V::splat(mid))
            }
            LawCoefs::Implicit => si.max(V::splat(0.0).sub(kk[i])).min(kk[i]).add(eq),
            LawCoefs::SuperTwisting { k1t, k2t2 } => {
                let zero = V::splat(0.0);
                let mem = rings.law.as_mut();
                let vi = mem[i];
                // ζ(k) = s(k) + V(k) + d̂(k-1), d̂(k-1) = s(k) - σ(k-1) (d̂(-1) = 0)
                let zeta = if k >= 1 {
                    si.add(vi).add(si.sub(mem[m + i]))
                } else {
                    si.add(vi)
                };
                let (a, b) = (k1t[i], V::splat(k2t2[i]));
                // V(k+1) = V(k) - proj_[-b, b](ζ); ρ = |ŝ|^½ from ρ² + a ρ = max(|ζ| - b, 0)
                let v1 = vi.sub(zeta.max(zero.sub(b)).min(b));
                let c = zeta.abs().sub(b).max(zero);
                let rho = V::splat(2.0)
                    .mul(c)
                    .div(V::splat(a).add(V::splat(a * a).add(V::splat(4.0).mul(c)).sqrt()));
                let root = V::select(zeta.gt(zero), rho, zero.sub(rho));
                let nu = V::splat(a).mul(root).sub(v1);
                mem[i] = v1;
                mem[m + i] = si.sub(nu);
                if let Some((v_old, eqs)) = kept.as_mut() {
                    v_old.as_mut()[i] = vi;
                    eqs.as_mut()[i] = eq;
                }
                eq.add(nu)
            }
        };
        s[i] = si;
        gxd[i] = gxd1;
    }
    let pre = pre.as_ref();
    // u(k) in registers (a local array), then to the output and the input line: the plant's drive reads it
    // back through one store, not two
    let mut ul = o.sm::<V>();
    if let LawCoefs::DisturbanceEstimate = c.law {
        // a = (G B)⁻¹ (eq + s), u = a + d̂ with d̂(k) = (G B)⁻¹ s(k) + r(k-1) (d̂(0) = 0), clipped, and the
        // memory r(k) = u(k) - a
        let r = rings.law.as_mut();
        for (i, uo) in ul.as_mut().iter_mut().enumerate() {
            let row = &inv_gb[i * m..(i + 1) * m];
            let a = dot_lanes(row, pre);
            let mut ui = if k >= 1 { a.add(dot_lanes(row, s).add(r[i])) } else { a };
            if let Some(lim) = c.u_max {
                ui = ui.max(V::splat(-lim[i])).min(V::splat(lim[i]));
            }
            r[i] = ui.sub(a);
            *uo = ui;
        }
    } else if let (LawCoefs::SuperTwisting { k2t2, .. }, Some(lim), Some((v_old, eqs))) = (c.law, c.u_max, &kept) {
        // the conditioned super-twisting law: where a limit clips a channel of a lane, that lane's ν is the
        // applied ν_a = G B u - eq, the integrator steps with the realizable ζ_r for which the law returns ν_a,
        // V(k+1) = V(k) - proj_[-b, b](ν_a + V(k)), and σ(k) = s(k) - ν_a
        let zero = V::splat(0.0);
        let mut clipped = zero;
        for (i, uo) in ul.as_mut().iter_mut().enumerate() {
            let mut ui = inv_gb[i * m].mul(pre[0]);
            for j in 1..m {
                ui = inv_gb[i * m + j].fma(pre[j], ui);
            }
            let uc = ui.max(V::splat(-lim[i])).min(V::splat(lim[i]));
            clipped = clipped.add(ui.sub(uc).abs());
            *uo = uc;
        }
        let any = clipped.gt(zero);
        // B u (n values), then (G B u)_i = dot(G_i, B u)
        let mut bu = o.sn::<V>();
        for (l, bl) in bu.as_mut().iter_mut().enumerate() {
            let mut acc = V::splat(b[l * m]).mul(ul.as_ref()[0]);
            for j in 1..m {
                acc = V::splat(b[l * m + j]).fma(ul.as_ref()[j], acc);
            }
            *bl = acc;
        }
        let mem = rings.law.as_mut();
        for i in 0..m {
            let nu_a = dot_lanes(&g[i * n..(i + 1) * n], bu.as_ref()).sub(eqs.as_ref()[i]);
            let (b, v0) = (V::splat(k2t2[i]), v_old.as_ref()[i]);
            let v1 = v0.sub(nu_a.add(v0).max(zero.sub(b)).min(b));
            mem[i] = V::select(any, v1, mem[i]);
            mem[m + i] = V::select(any, s[i].sub(nu_a), mem[m + i]);
        }
    } else {
        for (i, uo) in ul.as_mut().iter_mut().enumerate() {
            let mut ui = inv_gb[i * m].mul(pre[0]);
            for j in 1..m {
                ui = inv_gb[i * m + j].fma(pre[j], ui);
            }
            if let Some(lim) = c.u_max {
                ui = ui.max(V::splat(-lim[i])).min(V::splat(lim[i]));
            }
            *uo = ui;
        }
    }
    u.copy_from_slice(ul.as_ref());
    // delay lines: u(k) into the input line; the slot just past the newest is the oldest, u(k - d_c - d_in),
    // and `d_in` slots further sits the applied u_c(k) = u(k - d_c)
    let hi = rings.in_head * m;
    rings.u_in[hi..hi + m].copy_from_slice(ul.as_ref());
    rings.in_head += 1;
    if rings.in_head == rings.in_slots {
        rings.in_head = 0;
    }
    let mut applied = rings.in_head + c.input_delay;
    if applied >= rings.in_slots {
        applied -= rings.in_slots;
    }
    // replace the oldest observer entries by u_c(k), y(k)
    let (hu, hy) = (rings.obs_head * m, rings.obs_head * p);
    for j in 0..m {
        rings.u_obs[hu + j] = rings.u_in[applied * m + j];
    }
    // the running sum, S(k+1) = A S(k) + B u_c(k) - (A^d B) u_c(k-d), unless k + 1 is an anchor
    if let Some((_, adb)) = c.running {
        if (k + 1) % c.predict != 0 {
            let (a, adb) = (&c.a[..n * n], &adb[..n * m]);
            let old = rings.slot(1) * m;
            let (uc, uo) = (&rings.u_obs[hu..hu + m], &rings.u_obs[old..old + m]);
            let sum = &rings.sum[..n];
            let mut t = o.sn::<V>();
            for (i, ti) in t.as_mut().iter_mut().enumerate() {
                let mut acc = V::splat(a[i * n]).mul(sum[0]);
                for l in 1..n {
                    acc = V::splat(a[i * n + l]).fma(sum[l], acc);
                }
                for jj in 0..m {
                    acc = V::splat(b[i * m + jj]).fma(uc[jj], acc);
                }
                for jj in 0..m {
                    acc = V::splat(-adb[i * m + jj]).fma(uo[jj], acc);
                }
                *ti = acc;
            }
            rings.sum[..n].copy_from_slice(t.as_ref());
        }
    }
    rings.y_obs[hy..hy + p].copy_from_slice(y);
    rings.obs_head += 1;
    if rings.obs_head == rings.obs_slots {
        rings.obs_head = 0;
    }
    let hi = rings.in_head * m;
    let mut drive = o.sm::<V>();
    drive.as_mut().copy_from_slice(&rings.u_in[hi..hi + m]);
    if c.disturbed {
        for (dj, wj) in drive.as_mut().iter_mut().zip(w) {
            *dj = dj.add(*wj);
        }
    }
    // 4. plant
    match c.plant {
        PlantCoefs::Shared { a, b, .. } => advance(o, Shared(&a[..np * np]), Shared(&b[..np * m]), x, drive.as_ref()),
        PlantCoefs::Lanes { a, b, .. } => advance(o, PerLane(&a[..np * np]), PerLane(&b[..np * m]), x, drive.as_ref()),
    }
}

/// The divergence test of one step on every lane, exactly: `y` and `u` finite and every entry of `x(k+1)` and
/// `x̂(k)` finite and within `bound` (`bound_ok = min(bound, f64::MAX)`, so ∞ is refused even with an infinite
/// bound).
#[inline(always)]
pub(crate) fn ok_mask<V: Lanes>(x: &[V], xh: &[V], y: &[V], u: &[V], bound_ok: f64) -> V::Mask {
    let (bound, max) = (V::splat(bound_ok), V::splat(f64::MAX));
    let mut ok = V::and(y[0].abs().le(max), u[0].abs().le(max));
    for v in &y[1..] {
        ok = V::and(ok, v.abs().le(max));
    }
    for v in &u[1..] {
        ok = V::and(ok, v.abs().le(max));
    }
    for v in x {
        ok = V::and(ok, v.abs().le(bound));
    }
    for v in xh {
        ok = V::and(ok, v.abs().le(bound));
    }
    ok
}

// ---------------------------------------------------------------------------------------------------------------
// One simulation

/// The loop's fixed quantities for one simulation, precomputed once. Matrices are row-major.
#[derive(Clone, Debug)]
pub struct Loop {
    n: usize,
    plant_order: usize,
    m: usize,
    p: usize,
    f: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
    g: Vec<f64>,
    gm: Vec<f64>,
    inv_gb: Vec<f64>,
    k: Vec<f64>,
    inv_phi: Vec<f64>,
    phi: Vec<f64>,
    ap: Vec<f64>,
    bp: Vec<f64>,
    cp: Vec<f64>,
    running: Option<Running>,
    opts: Options,
}

/// The evolving part of one simulation: plant and observer states and the delay lines.
#[derive(Clone, Debug)]
pub struct State {
    /// Sample index `k` of the next step.
    pub k: usize,
    /// Plant state `x(k)`.
    pub x: DVector<f64>,
    /// Observer state `x̂(k-1)` before the step, `x̂(k)` after the observer update.
    pub xh: DVector<f64>,
    // `G x_d(k)`, carried from step to step (NaN before the first).
    gxd: Vec<f64>,
    // the predictor's running sum (`n` values)
    sum: Vec<f64>,
    // the law's memory (`LAW_MEMORY * m` values, [`Rings::law`])
    law: Vec<f64>,
    u_obs: Vec<f64>,
    y_obs: Vec<f64>,
    u_in: Vec<f64>,
    obs_head: usize,
    in_head: usize,
}

/// What one step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Measurement `y(k)` (`p` values).
    pub y: Vec<f64>,
    /// Control `u(k)` (after the actuator limit; `m` values).
    pub u: Vec<f64>,
    /// Sliding variables `s(k)` (`m` values).
    pub s: Vec<f64>,
    /// `false` once the state has left the divergence bound or become non-finite (`x(k+1)` or `x̂(k)`), or the
    /// measurement or the control is not finite.
    pub ok: bool,
}

impl Loop {
    /// Validates the design, plant and options and precomputes `A - HC`, `G (I - A)`, `(G B)⁻¹` and `1/φ_i`.
    ///
    /// # Errors
    /// Shapes and finiteness naming the matrix (a plant with other `m` or `p` than the design named);
    /// [`crate::Error::Parameter`] for `φ_i ≤ 0`, `K_i < 0`, `u_max,i ≤ 0`, a non-positive divergence bound or a
    /// delay over [`crate::validate::MAX_DELAY`]; [`crate::Error::Surface`] for a singular or ill-conditioned `G B`.
    pub fn new(d: &Design, p: &Plant, opts: Options) -> Result<Self> {
        let n = d.validate()?;
        let plant_order = p.validate_for(d)?;
        let (m, np_out) = (d.inputs(), d.outputs());
        opts.validate_for(m)?;
        let (_, inv_gb) = validate::surface_gb_matrix(&d.g, &d.b)?;
        let g = row_major(&d.g);
        let mut gm = vec![0.0; m * n];
        law_rows_into(&d.a, &g, &mut gm);
        let (a, b) = (row_major(&d.a), row_major(&d.b));
        let running = if opts.predictor {
            Running::new(&a, &b, n, m, opts.observer_delay)
        } else {
            None
        };
        Ok(Loop {
            n,
            plant_order,
            m,
            p: np_out,
            f: observer_matrix(&d.a, &d.h, &d.c),
            a,
            b,
            h: row_major(&d.h),
            g,
            gm,
            inv_gb,
            k: d.k.clone(),
            inv_phi: d.phi.iter().map(|phi| 1.0 / phi).collect(),
            phi: d.phi.clone(),
            ap: row_major(&p.a),
            bp: row_major(&p.b),
            cp: row_major(&p.c),
            running,
            opts,
        })
    }

    /// Model order `n`.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Plant order `n_p`.
    pub fn plant_order(&self) -> usize {
        self.plant_order
    }

    /// Number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.m
    }

    /// Number of outputs `p`.
    pub fn outputs(&self) -> usize {
        self.p
    }

    /// The boundary layers `φ_i`.
    pub fn phi(&self) -> &[f64] {
        &self.phi
    }

    /// The options.
    pub fn options(&self) -> &Options {
        &self.opts
    }

    /// Whether the predictor keeps its sum running ([`crate::sim::predictor`]).
    pub fn has_running(&self) -> bool {
        self.running.is_some()
    }

    /// The direct sum from now on (the reference of the predictor's tests).
    #[cfg(test)]
    pub(crate) fn drop_running(&mut self) {
        self.running = None;
    }

    pub(crate) fn coefs(&self, disturbed: bool, noisy: bool) -> Coefs<'_, f64> {
        Coefs {
            f: &self.f,
            a: &self.a,
            predict: if self.opts.predictor {
                self.opts.observer_delay
            } else {
                0
            },
            running: self.running.as_ref().map(|r| (&r.ad[..], &r.adb[..])),
            input_delay: self.opts.input_delay,
            b: &self.b,
            h: &self.h,
            g: &self.g,
            gm: &self.gm,
            inv_gb: &self.inv_gb,
            k: &self.k,
            inv_phi: &self.inv_phi,
            plant: PlantCoefs::Shared {
                a: &self.ap,
                b: &self.bp,
                c: &self.cp,
            },
            u_max: self.opts.u_max.as_deref(),
            law: LawCoefs::of(&self.opts.law),
            disturbed,
            noisy,
        }
    }

    /// A fresh state at `k = 0` with plant state `x0` and observer state `xh0`.
    ///
    /// # Errors
    /// Wrong lengths or non-finite entries of `x0`, `xh0`.
    pub fn state(&self, x0: &DVector<f64>, xh0: &DVector<f64>) -> Result<State> {
        validate::vec_len("x0", x0, self.plant_order, "the order of the plant")?;
        validate::vec_len("xh0", xh0, self.n, "the order of the design model")?;
        Ok(self.fresh_state(x0.as_slice(), xh0.as_slice()))
    }

    /// A fresh state from checked initial states.
    pub(crate) fn fresh_state(&self, x0: &[f64], xh0: &[f64]) -> State {
        State {
            k: 0,
            x: DVector::from_column_slice(x0),
            xh: DVector::from_column_slice(xh0),
            gxd: vec![f64::NAN; self.m],
            sum: vec![0.0; self.n],
            law: vec![0.0; LAW_MEMORY * self.m],
            u_obs: vec![0.0; (self.opts.observer_delay + 1) * self.m],
            y_obs: vec![0.0; (self.opts.observer_delay + 1) * self.p],
            u_in: vec![0.0; (self.opts.input_delay + self.opts.computation_delay + 1) * self.m],
            obs_head: 0,
            in_head: 0,
        }
    }

    /// One sample `k = st.k`, advancing `st` to `k + 1`. `xd_k` and `xd_k1` are `x_d(k)` and `x_d(k+1)`; `w`
    /// (`m` values) and `v` (`p` values) the disturbance and measurement noise at `k` (always added;
    /// [`crate::simulate`] skips the additions of a scenario without them, as sweeps do).
    #[inline]
    pub fn step(&self, st: &mut State, xd_k: &[f64], xd_k1: &[f64], w: &[f64], v: &[f64]) -> Sample {
        let (mut y, mut u, mut s) = (vec![0.0; self.p], vec![0.0; self.m], vec![0.0; self.m]);
        let ok = self.step_into(st, xd_k, xd_k1, w, v, true, true, &mut y, &mut u, &mut s);
        Sample { y, u, s, ok }
    }

    /// [`Loop::step`] writing `y(k)`, `u(k)`, `s(k)` into the given slices; returns whether the step stayed
    /// within the divergence bound.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn step_into(
        &self,
        st: &mut State,
        xd_k: &[f64],
        xd_k1: &[f64],
        w: &[f64],
        v: &[f64],
        disturbed: bool,
        noisy: bool,
        y: &mut [f64],
        u: &mut [f64],
        s: &mut [f64],
    ) -> bool {
        let c = self.coefs(disturbed, noisy);
        if st.k == 0 {
            g_xd(c.g, xd_k, &mut st.gxd);
        }
        let mut rings = Rings {
            sum: &mut st.sum,
            u_obs: &mut st.u_obs,
            y_obs: &mut st.y_obs,
            u_in: &mut st.u_in,
            obs_head: st.obs_head,
            in_head: st.in_head,
            obs_slots: self.opts.observer_delay + 1,
            in_slots: self.opts.input_delay + self.opts.computation_delay + 1,
            law: Buf::Heap(std::mem::take(&mut st.law)),
        };
        let o = Dynamic {
            n: self.n,
            np: self.plant_order,
            m: self.m,
            p: self.p,
        };
        step(
            o,
            &c,
            st.x.as_mut_slice(),
            st.xh.as_mut_slice(),
            &mut st.gxd,
            &mut rings,
            st.k,
            xd_k1,
            w,
            v,
            y,
            u,
            s,
        );
        let (oh, ih) = (rings.obs_head, rings.in_head);
        st.obs_head = oh;
        st.in_head = ih;
        if let Buf::Heap(law) = rings.law {
            st.law = law;
        }
        st.k += 1;
        let bound_ok = self.opts.divergence_bound.min(f64::MAX);
        ok_mask(st.x.as_slice(), st.xh.as_slice(), y, u, bound_ok)
    }
}
