//! Many simulations side by side: the loop of [`crate::sim::step`] on [`LANES`] simulations at once.
//!
//! Struct of arrays: every state component, gain and plant entry is an array of `LANES` values, one per
//! simulation, so each operation of the loop is one loop over the lanes that the compiler turns into vector
//! instructions. The model orders 2 and 4 are specialised at compile time (every inner loop unrolled); other
//! orders run the same code with run-time sizes. The kernel is compiled three times, for the baseline target and
//! with AVX2 or AVX-512 enabled, and the fastest the CPU supports is picked at run time ([`simd_level`]), so one
//! binary runs everywhere.
//!
//! **Bit for bit.** Each lane performs exactly the operations of [`crate::Loop::step`], in the same order
//! ([`crate::sim::step`] fixes it), and the metrics of [`crate::sim::metrics`]. Vector instructions compute each
//! IEEE operation exactly as the scalar ones do and Rust never fuses a multiply and an add, so every level gives
//! the same bits as the scalar loop; tests compare them.
//!
//! The lanes of one batch share the design model, the observer gain, the reference and the delays; each lane has
//! its own surface, `K`, `φ`, plant, disturbance and noise levels and seed.

// Lane loops index several arrays in step (`for l in 0..LANES`): the form the compiler vectorises.
#![allow(clippy::needless_range_loop)]

use crate::sim::metrics::{Acc, MetricSet, Reference};
use crate::sim::noise::{Gaussian, DISTURBANCE_STREAM, NOISE_STREAM};
use crate::sim::step::law;

/// Simulations per batch. Four AVX-512 vectors (eight AVX2 ones): enough independent work per instruction to
/// hide the latency of the loop's dependency chain.
pub const LANES: usize = 32;

/// One value per lane.
pub(crate) type V = [f64; LANES];

/// Which code path runs the kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The widest vector unit the CPU has (AVX-512, AVX2, or the baseline).
    Auto,
    /// The baseline target only (SSE2 on x86-64), for checking the other paths against.
    Baseline,
}

/// The vector unit [`Isa::Auto`] uses on this CPU: `"avx512f"`, `"avx2"` or `"baseline"`.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
    }
    "baseline"
}

/// A model and plant order, known at compile time ([`Fixed`]) or not ([`Dynamic`]).
pub(crate) trait Order: Copy {
    /// `n` values per lane: a local array when `n` is known at compile time (so that the state can live in
    /// registers), a vector otherwise.
    type Sn: AsRef<[V]> + AsMut<[V]>;
    /// `n_p` values per lane.
    type Snp: AsRef<[V]> + AsMut<[V]>;
    fn n(self) -> usize;
    fn np(self) -> usize;
    fn sn(self) -> Self::Sn;
    fn snp(self) -> Self::Snp;
}

#[derive(Clone, Copy)]
pub(crate) struct Fixed<const N: usize, const NP: usize>;

impl<const N: usize, const NP: usize> Order for Fixed<N, NP> {
    type Sn = [V; N];
    type Snp = [V; NP];
    #[inline(always)]
    fn sn(self) -> [V; N] {
        [[0.0; LANES]; N]
    }
    #[inline(always)]
    fn snp(self) -> [V; NP] {
        [[0.0; LANES]; NP]
    }
    #[inline(always)]
    fn n(self) -> usize {
        N
    }
    #[inline(always)]
    fn np(self) -> usize {
        NP
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Dynamic {
    n: usize,
    np: usize,
}

impl Order for Dynamic {
    type Sn = Vec<V>;
    type Snp = Vec<V>;
    #[inline(always)]
    fn sn(self) -> Vec<V> {
        vec![[0.0; LANES]; self.n]
    }
    #[inline(always)]
    fn snp(self) -> Vec<V> {
        vec![[0.0; LANES]; self.np]
    }
    #[inline(always)]
    fn n(self) -> usize {
        self.n
    }
    #[inline(always)]
    fn np(self) -> usize {
        self.np
    }
}

/// How an exogenous signal is produced; its level is per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Exo<'a> {
    /// Identically zero.
    Zero,
    /// `level · a[k]`.
    Array(&'a [f64]),
    /// `level · N(0, 1)` from the lane's seed.
    White,
}

/// What every simulation of a sweep shares. Matrices are row-major.
pub(crate) struct Common<'a> {
    pub n: usize,
    pub np: usize,
    /// `A - H C` (`n x n`).
    pub f: &'a [f64],
    pub b: &'a [f64],
    pub h: &'a [f64],
    /// `N + 1` rows of `n`.
    pub xd: &'a [f64],
    pub reference: &'a Reference,
    pub x0: &'a [f64],
    pub xh0: &'a [f64],
    pub u_max: Option<f64>,
    pub bound: f64,
    pub w: Exo<'a>,
    pub v: Exo<'a>,
    pub metrics: &'a MetricSet,
    /// The plant `(A_p, B_p, C_p)` (row-major) when every lane has the same one: the kernel then broadcasts its
    /// entries instead of loading one per lane (same arithmetic, fewer loads).
    pub plant: Option<(&'a [f64], &'a [f64], &'a [f64])>,
}

/// The per-lane parameters of one batch. All lanes have the delays `od`, `id`.
#[derive(Clone, Debug)]
pub(crate) struct Batch {
    pub g: Vec<V>,
    /// `G (I - A)`.
    pub gm: Vec<V>,
    pub gb: V,
    pub k: V,
    pub phi: V,
    /// `A_p`, row-major `np x np`.
    pub ap: Vec<V>,
    pub bp: Vec<V>,
    pub cp: Vec<V>,
    pub w_level: V,
    pub v_level: V,
    pub seed: [u64; LANES],
    pub od: usize,
    pub id: usize,
}

impl Batch {
    pub(crate) fn new(n: usize, np: usize) -> Self {
        let z = [0.0; LANES];
        Batch {
            g: vec![z; n],
            gm: vec![z; n],
            gb: z,
            k: z,
            phi: z,
            ap: vec![z; np * np],
            bp: vec![z; np],
            cp: vec![z; np],
            w_level: z,
            v_level: z,
            seed: [0; LANES],
            od: 0,
            id: 0,
        }
    }
}

/// Scratch space of the kernel (the delay lines), reused from batch to batch.
#[derive(Default)]
pub(crate) struct Workspace {
    ring_u: Vec<V>,
    ring_y: Vec<V>,
    ring_in: Vec<V>,
}

/// Runs one batch: the metrics of lane `l` go to `out[l * m .. (l + 1) * m]` (`m` metrics, in the set's order),
/// the sample at which it diverged (or -1) to `div[l]`.
pub(crate) fn run_batch(isa: Isa, c: &Common, bt: &Batch, ws: &mut Workspace, out: &mut [f64], div: &mut [i64]) {
    match (c.n, c.np) {
        (2, 2) => dispatch(isa, Fixed::<2, 2>, c, bt, ws, out, div),
        (4, 4) => dispatch(isa, Fixed::<4, 4>, c, bt, ws, out, div),
        (n, np) => dispatch(isa, Dynamic { n, np }, c, bt, ws, out, div),
    }
}

fn dispatch<O: Order>(isa: Isa, o: O, c: &Common, bt: &Batch, ws: &mut Workspace, out: &mut [f64], div: &mut [i64]) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Auto {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, the only feature the function enables.
            unsafe { kernel_avx512(o, c, bt, ws, out, div) };
            return;
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature the function enables.
            unsafe { kernel_avx2(o, c, bt, ws, out, div) };
            return;
        }
    }
    let _ = isa;
    kernel(o, c, bt, ws, out, div);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn kernel_avx512<O: Order>(o: O, c: &Common, bt: &Batch, ws: &mut Workspace, out: &mut [f64], div: &mut [i64]) {
    kernel(o, c, bt, ws, out, div);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn kernel_avx2<O: Order>(o: O, c: &Common, bt: &Batch, ws: &mut Workspace, out: &mut [f64], div: &mut [i64]) {
    kernel(o, c, bt, ws, out, div);
}

/// `t = Σ_j m[j] v[j]` lane by lane, left to right, with one coefficient per lane.
#[inline(always)]
fn dot_lanes(m: &[V], v: &[V]) -> V {
    let mut t = [0.0; LANES];
    for l in 0..LANES {
        t[l] = m[0][l] * v[0][l];
    }
    for j in 1..m.len() {
        for l in 0..LANES {
            t[l] += m[j][l] * v[j][l];
        }
    }
    t
}

/// `t = Σ_j m[j] v[j]` lane by lane, left to right, with coefficients shared by the lanes.
#[inline(always)]
fn dot_shared(m: &[f64], v: &[V]) -> V {
    let mut t = [0.0; LANES];
    for l in 0..LANES {
        t[l] = m[0] * v[0][l];
    }
    for j in 1..m.len() {
        for l in 0..LANES {
            t[l] += m[j] * v[j][l];
        }
    }
    t
}

/// `t = Σ_j m[j] x[j]` lane by lane with a shared vector `x`.
#[inline(always)]
fn dot_fixed_vector(m: &[V], x: &[f64]) -> V {
    let mut t = [0.0; LANES];
    for l in 0..LANES {
        t[l] = m[0][l] * x[0];
    }
    for j in 1..m.len() {
        for l in 0..LANES {
            t[l] += m[j][l] * x[j];
        }
    }
    t
}

#[inline(always)]
fn kernel<O: Order>(o: O, c: &Common, bt: &Batch, ws: &mut Workspace, out: &mut [f64], div: &mut [i64]) {
    let (n, np) = (o.n(), o.np());
    let set = c.metrics;
    let m = set.len();
    let rf = c.reference;
    let steps = rf.steps();
    let (f, b, h) = (&c.f[..n * n], &c.b[..n], &c.h[..n]);
    let (g, gm) = (&bt.g[..n], &bt.gm[..n]);
    let (ap, bp, cp) = (&bt.ap[..np * np], &bt.bp[..np], &bt.cp[..np]);
    let z = [0.0; LANES];
    for (buf, len) in [
        (&mut ws.ring_u, bt.od + 1),
        (&mut ws.ring_y, bt.od + 1),
        (&mut ws.ring_in, bt.id + 1),
    ] {
        buf.clear();
        buf.resize(len, z);
    }
    let (mut x_s, mut xt_s, mut xh_s, mut xht_s) = (o.snp(), o.snp(), o.sn(), o.sn());
    let (x, xt) = (&mut x_s.as_mut()[..np], &mut xt_s.as_mut()[..np]);
    let (xh, xht) = (&mut xh_s.as_mut()[..n], &mut xht_s.as_mut()[..n]);
    let (ring_u, ring_y, ring_in) = (&mut ws.ring_u[..], &mut ws.ring_y[..], &mut ws.ring_in[..]);
    let (ro, ri) = (ring_u.len(), ring_in.len());
    for i in 0..np {
        x[i] = [c.x0[i]; LANES];
    }
    for i in 0..n {
        xh[i] = [c.xh0[i]; LANES];
    }
    let bound = c.bound;
    let div = &mut div[..LANES];
    div.fill(-1);
    // The initial state beyond the bound: every lane diverged at sample 0, as `simulate` reports it.
    if c.x0.iter().chain(c.xh0).any(|v| !(v.abs() <= bound)) {
        div.fill(0);
        let acc = Acc::<LANES>::new(rf);
        for l in 0..LANES {
            acc.finish(set, rf, l, true, &mut out[l * m..(l + 1) * m]);
        }
        return;
    }
    // `v.abs() <= bound_ok` is false for NaN and for ±∞ even when the bound is ∞, as in `Loop::step`.
    let bound_ok = bound.min(f64::MAX);
    let mut gen_w: [Gaussian; LANES] = std::array::from_fn(|l| Gaussian::new(bt.seed[l], DISTURBANCE_STREAM));
    let mut gen_v: [Gaussian; LANES] = std::array::from_fn(|l| Gaussian::new(bt.seed[l], NOISE_STREAM));
    let mut acc = Acc::<LANES>::new(rf);
    let mut alive = [true; LANES];
    let mut n_alive = LANES;
    let (mut oh, mut ih) = (0usize, 0usize);
    let mut gxd0 = dot_fixed_vector(g, &c.xd[..n]);
    for k in 0..steps {
        let xd1 = &c.xd[(k + 1) * n..(k + 2) * n];
        let mut w = z;
        let mut v = z;
        for (sig, level, gen, val) in [
            (c.w, &bt.w_level, &mut gen_w, &mut w),
            (c.v, &bt.v_level, &mut gen_v, &mut v),
        ] {
            match sig {
                Exo::Zero => {}
                Exo::Array(a) => {
                    for l in 0..LANES {
                        val[l] = level[l] * a[k];
                    }
                }
                Exo::White => {
                    for l in 0..LANES {
                        val[l] = level[l] * gen[l].next();
                    }
                }
            }
        }
        // 1. measurement
        let mut y = match c.plant {
            Some((_, _, cs)) => dot_shared(&cs[..np], x),
            None => dot_lanes(cp, x),
        };
        for l in 0..LANES {
            y[l] += v[l];
        }
        // 2. observer, from the oldest entries of the observer delay line
        if k >= 1 {
            let (uo, yo) = (&ring_u[oh], &ring_y[oh]);
            for i in 0..n {
                let t = dot_shared(&f[i * n..(i + 1) * n], xh);
                for l in 0..LANES {
                    xht[i][l] = (t[l] + b[i] * uo[l]) + h[i] * yo[l];
                }
            }
            xh.copy_from_slice(xht);
        }
        // 3. sliding variable and law (3.3)
        let gxd1 = dot_fixed_vector(g, xd1);
        let gxh = dot_lanes(g, xh);
        let gmxh = dot_lanes(gm, xh);
        let mut s = z;
        let mut u = z;
        for l in 0..LANES {
            s[l] = gxd0[l] - gxh[l];
            u[l] = law(gmxh[l], gxd1[l] - gxd0[l], bt.k[l], s[l], bt.phi[l], bt.gb[l]);
        }
        if let Some(lim) = c.u_max {
            for ul in u.iter_mut() {
                *ul = ul.clamp(-lim, lim);
            }
        }
        gxd0 = gxd1;
        // delay lines
        ring_u[oh] = u;
        ring_y[oh] = y;
        oh += 1;
        if oh == ro {
            oh = 0;
        }
        ring_in[ih] = u;
        ih += 1;
        if ih == ri {
            ih = 0;
        }
        let ua = ring_in[ih];
        // 4. plant
        let mut drive = z;
        for l in 0..LANES {
            drive[l] = ua[l] + w[l];
        }
        match c.plant {
            Some((a_s, b_s, _)) => {
                for i in 0..np {
                    let t = dot_shared(&a_s[i * np..(i + 1) * np], x);
                    for l in 0..LANES {
                        xt[i][l] = t[l] + b_s[i] * drive[l];
                    }
                }
            }
            None => {
                for i in 0..np {
                    let t = dot_lanes(&ap[i * np..(i + 1) * np], x);
                    for l in 0..LANES {
                        xt[i][l] = t[l] + bp[i][l] * drive[l];
                    }
                }
            }
        }
        x.copy_from_slice(xt);
        // divergence
        let mut ok = [false; LANES];
        for l in 0..LANES {
            ok[l] = u[l].is_finite() & y[l].is_finite();
        }
        for xi in x.iter().chain(xh.iter()) {
            for l in 0..LANES {
                ok[l] &= xi[l].abs() <= bound_ok;
            }
        }
        acc.push(set, k, k + 1 == steps, rf.r[k], &y, &u, &s, &bt.phi);
        let mut newly = false;
        for l in 0..LANES {
            newly |= alive[l] & !ok[l];
        }
        if newly {
            for l in 0..LANES {
                if alive[l] && !ok[l] {
                    alive[l] = false;
                    div[l] = k as i64;
                    n_alive -= 1;
                }
            }
            if n_alive == 0 {
                break;
            }
        }
    }
    for l in 0..LANES {
        acc.finish(set, rf, l, !alive[l], &mut out[l * m..(l + 1) * m]);
    }
}
