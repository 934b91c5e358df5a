//! Many simulations side by side: the one step of [`crate::sim::step`] run on SIMD vectors of simulations.
//!
//! A sweep hands the kernel [`LANES`] points at a time (a `Batch`); the kernel runs them as groups of
//! `W` lanes — one AVX-512 vector of 8, one AVX2 vector of 4, or one `f64` at a time on the baseline
//! target — with the state of a group in registers for the whole run: model and plant orders up to 8 (and the
//! (2, 4) pair of the thesis's reduced design) are fixed at compile time, other orders run the same code with
//! run-time sizes. The kernel is compiled for each vector unit and the widest the CPU has is picked at run time
//! ([`simd_level`]), so one binary runs everywhere.
//!
//! **Divergence, deferred.** Testing every state entry against the bound at every sample costs as much as a
//! third of the step. The kernel instead accumulates, per lane, `Σ_k (‖x(k+1)‖² + ‖x̂(k)‖² + u(k)² + y(k)²)`
//! (two short chains of fused multiply-adds per sample, one addition carried over, no branch): a lane whose sum is
//! at most `T = (1 - 10⁻⁶) min(bound², f64::MAX)` has every entry within the bound and every value finite at every
//! sample (the sum of non-negative terms is at least each term, and a NaN or ∞ makes it fail), so it did not
//! diverge. The sum is tested at the end of every block of 32 samples: a group whose every lane passes goes on
//! unchecked; once a lane fails, the group is taken back to the start of that block (its state, `G x_d`, the noise
//! generators, the predictor's sum and the ring slots the block overwrote, saved there) and runs it again with the
//! exact per-sample test of `ok_mask` of [`crate::sim::step`], and the following blocks too until every lane not yet
//! diverged passes the deferred test again. The arithmetic is the same, so its results are the same bits, and
//! `diverged_at` is exact; a lane that diverges costs its group one block run twice, not a second run. A group
//! whose every lane has diverged stops there.
//!
//! **Metrics, blocked.** The step loop stores `y`, `u`, `s` of 32 samples; the metrics (`Acc::push`) then reads the
//! block in one pass per signal (the error, the distance to the final value, the control, the sliding variables),
//! each pass compiled for the metrics asked for, so the loop carries only the state in registers and the metric
//! set is tested once a block.
//!
//! **Bit for bit.** Each lane performs exactly the operations of the step of [`crate::sim::step`] and the metrics of
//! [`crate::sim::metrics`] as `simulate` does on one `f64`; tests compare every vector path with the scalar one.
//!
//! The lanes of one batch share the design model, the observer gain, the reference and the delays; each lane has
//! its own surface, `K`, `φ`, plant, disturbance and noise levels and seed.

// Lane loops index several arrays in step (`for l in 0..LANES`).
#![allow(clippy::needless_range_loop)]

#[cfg(target_arch = "x86_64")]
use crate::sim::lanes::{F64x4, F64x8};
use crate::sim::lanes::{Lanes, X2};
use crate::sim::metrics::{Acc, MetricSet, Reference};
use crate::sim::noise::{key, Normal, DISTURBANCE_STREAM, NOISE_STREAM};
use crate::sim::predictor::Running;
use crate::sim::reaching::ReachingParams;
use crate::sim::step::{g_xd, ok_mask, step, Buf, Coefs, Dynamic, Fixed, LawCoefs, Order, PlantCoefs, Rings};

/// Points per batch of the sweep plans: a multiple of every vector width.
pub const LANES: usize = 32;

use crate::sim::step::BLOCK;

/// The widest lane type's width.
const MAX_W: usize = 16;

/// One value per point of a batch.
pub(crate) type Row = [f64; LANES];

/// Which code path runs the kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The widest vector unit the CPU has (AVX-512F with DQ, AVX2 with FMA, or the baseline).
    Auto,
    /// AVX2 with FMA even where AVX-512 exists (falls back to the baseline without AVX2), for checking paths.
    Avx2,
    /// The baseline target only (one lane at a time), for checking the other paths against.
    Baseline,
}

/// The vector unit [`Isa::Auto`] uses on this CPU: `"avx512f"`, `"avx2"` or `"baseline"`.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx512f_fma() {
            return "avx512f";
        }
        if has_avx2_fma() {
            return "avx2";
        }
    }
    "baseline"
}

#[cfg(target_arch = "x86_64")]
fn has_avx512f_fma() -> bool {
    // AVX-512DQ for the 64-bit multiply of the noise generator (every AVX-512 CPU but Xeon Phi has it)
    std::is_x86_feature_detected!("avx512f")
        && std::is_x86_feature_detected!("avx512dq")
        && std::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// How an exogenous signal is produced; its level is per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Exo<'a> {
    /// Identically zero (the step skips the addition).
    Zero,
    /// `level · a[k]`.
    Array(&'a [f64]),
    /// `level · N(0, 1)` from the lane's seed.
    White,
}

/// What every simulation of a batch shares. Matrices are row-major.
pub(crate) struct Common<'a> {
    pub n: usize,
    pub np: usize,
    /// Inputs `m` and outputs `p`.
    pub m: usize,
    pub p: usize,
    /// `A - H C` (`n x n`).
    pub f: &'a [f64],
    /// `A` (`n x n`) and whether the law sees the prediction over the observer delay.
    pub a: &'a [f64],
    pub predictor: bool,
    /// `B` (`n x m`).
    pub b: &'a [f64],
    /// `H` (`n x p`).
    pub h: &'a [f64],
    /// `N + 1` rows of `n`.
    pub xd: &'a [f64],
    pub reference: &'a Reference,
    pub x0: &'a [f64],
    pub xh0: &'a [f64],
    /// `u_max,i` (`m`).
    pub u_max: Option<&'a [f64]>,
    /// The switching law and its parameters.
    pub law: LawCoefs<'a>,
    pub bound: f64,
    /// `m` values a sample (disturbance), `p` (noise).
    pub w: Exo<'a>,
    pub v: Exo<'a>,
    pub metrics: &'a MetricSet,
    /// The parameters of the metrics of the reaching phase, when the set asks for one
    /// ([`MetricSet::reaching_params`]).
    pub reaching: Option<&'a ReachingParams>,
    /// The plant `(A_p, B_p, C_p)` (row-major) when every point has the same one: the kernel then broadcasts its
    /// entries instead of loading one vector per lane (the same arithmetic, fewer loads).
    pub plant: Option<(&'a [f64], &'a [f64], &'a [f64])>,
}

/// The per-point parameters of one batch. All points have the delays `observer_delay`, `input_delay`,
/// `computation_delay`.
#[derive(Clone, Debug)]
pub(crate) struct Batch {
    /// `G` (`m x n`).
    pub g: Vec<Row>,
    /// `G (I - A)` (`m x n`).
    pub gm: Vec<Row>,
    /// `(G B)⁻¹` (`m x m`).
    pub inv_gb: Vec<Row>,
    /// `K_i`, `φ_i`, `1 / φ_i` (`m` each).
    pub k: Vec<Row>,
    pub phi: Vec<Row>,
    pub inv_phi: Vec<Row>,
    /// `A_p`, row-major `np x np`; `B_p` (`np x m`), `C_p` (`p x np`).
    pub ap: Vec<Row>,
    pub bp: Vec<Row>,
    pub cp: Vec<Row>,
    pub w_level: Row,
    pub v_level: Row,
    pub seed: [u64; LANES],
    pub observer_delay: usize,
    pub input_delay: usize,
    pub computation_delay: usize,
}

impl Batch {
    pub(crate) fn new(n: usize, np: usize, m: usize, p: usize) -> Self {
        let z = [0.0; LANES];
        Batch {
            g: vec![z; m * n],
            gm: vec![z; m * n],
            inv_gb: vec![z; m * m],
            k: vec![z; m],
            phi: vec![z; m],
            inv_phi: vec![z; m],
            ap: vec![z; np * np],
            bp: vec![z; np * m],
            cp: vec![z; p * np],
            w_level: z,
            v_level: z,
            seed: [0; LANES],
            observer_delay: 0,
            input_delay: 0,
            computation_delay: 0,
        }
    }
}

/// Runs one batch: the metrics of point `l` go to `out[l * m .. (l + 1) * m]` (`m` metrics, in the set's
/// order), the sample at which it diverged (or -1) to `div[l]`.
pub(crate) fn run_batch(isa: Isa, c: &Common, bt: &Batch, out: &mut [f64], div: &mut [i64]) {
    macro_rules! orders {
        ($(($n:literal, $np:literal, $m:literal, $p:literal)),*) => {
            match (c.n, c.np, c.m, c.p) {
                $(($n, $np, $m, $p) => dispatch(isa, Fixed::<$n, $np, $m, $p>, c, bt, out, div),)*
                (n, np, m, p) => dispatch(isa, Dynamic { n, np, m, p }, c, bt, out, div),
            }
        };
    }
    orders!(
        (1, 1, 1, 1),
        (2, 2, 1, 1),
        (3, 3, 1, 1),
        (4, 4, 1, 1),
        (5, 5, 1, 1),
        (6, 6, 1, 1),
        (7, 7, 1, 1),
        (8, 8, 1, 1),
        (2, 4, 1, 1),
        (4, 4, 2, 1),
        (4, 4, 2, 2)
    )
}

fn dispatch<O: Order>(isa: Isa, o: O, c: &Common, bt: &Batch, out: &mut [f64], div: &mut [i64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Auto && has_avx512f_fma() {
            // SAFETY: the CPU has AVX-512F, AVX-512DQ and FMA, the features the function enables.
            unsafe { kernel_avx512(o, c, bt, out, div) };
            return;
        }
        if isa != Isa::Baseline && has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA, the features the function enables.
            unsafe { kernel_avx2(o, c, bt, out, div) };
            return;
        }
    }
    let _ = isa;
    kernel::<f64, O>(o, c, bt, out, div);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,fma")]
unsafe fn kernel_avx512<O: Order>(o: O, c: &Common, bt: &Batch, out: &mut [f64], div: &mut [i64]) {
    kernel::<X2<F64x8>, O>(o, c, bt, out, div);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2<O: Order>(o: O, c: &Common, bt: &Batch, out: &mut [f64], div: &mut [i64]) {
    kernel::<X2<F64x4>, O>(o, c, bt, out, div);
}

/// The sizes of the parts of a group's scratch buffer, in order.
fn scratch_parts(o: impl Order, bt: &Batch) -> [usize; 20] {
    let (n, np, m, p) = (o.n(), o.np(), o.m(), o.p());
    let (obs, inp) = (bt.observer_delay + 1, bt.input_delay + bt.computation_delay + 1);
    [
        m * n,                                           // g
        m * n,                                           // gm
        m * m,                                           // inv_gb
        m,                                               // k
        m,                                               // inv_phi
        m,                                               // phi
        np * np,                                         // ap
        np * m,                                          // bp
        p * np,                                          // cp
        (bt.observer_delay + 1) * m,                     // u_obs
        (bt.observer_delay + 1) * p,                     // y_obs
        (bt.input_delay + bt.computation_delay + 1) * m, // u_in
        m,                                               // gxd
        m + p,                                           // w, v
        n,                                               // the predictor's running sum
        obs.min(BLOCK) * m,                              // the checkpoint of u_obs: the slots a block writes
        obs.min(BLOCK) * p,                              // of y_obs
        inp.min(BLOCK) * m,                              // of u_in
        n,                                               // of the running sum
        np + n + m + 1,                                  // of x, x̂, G x_d and the deferred test's sum
    ]
}

/// The batch as groups of `V::W` lanes.
#[inline(always)]
fn kernel<V: Lanes, O: Order>(o: O, c: &Common, bt: &Batch, out: &mut [f64], div: &mut [i64]) {
    let nm = c.metrics.len();
    let w = V::W;
    // One scratch buffer for the coefficients, the delay lines and the block's signals of every group.
    let len: usize = scratch_parts(o, bt).iter().sum();
    let mut scratch = vec![V::splat(0.0); len];
    // The predictor's A^d and A^d B for this batch's delay, as simulate computes them.
    let running = if c.predictor {
        Running::new(c.a, c.b, c.n, c.m, bt.observer_delay)
    } else {
        None
    };
    let running = running.as_ref().map(|r| (&r.ad[..], &r.adb[..]));
    for first in (0..LANES).step_by(w) {
        let (o_grp, d_grp) = (&mut out[first * nm..(first + w) * nm], &mut div[first..first + w]);
        group::<V, O>(o, c, bt, running, first, &mut scratch, o_grp, d_grp);
    }
}

/// Per-lane rows, loaded from lane `first` into `dst`.
#[inline(always)]
fn load<V: Lanes>(dst: &mut [V], rows: &[Row], first: usize) {
    for (d, r) in dst.iter_mut().zip(rows) {
        *d = lanes::<V>(r, first);
    }
}

/// An exogenous signal's values at sample `k` into `out` (one per channel; white noise: a draw per lane and
/// channel, channel 0 first).
#[inline(always)]
fn exo<V: Lanes>(sig: Exo, k: usize, level: V, gen: &mut Normal<V>, out: &mut [V]) {
    let ch = out.len();
    match sig {
        Exo::Zero => {}
        Exo::Array(a) => {
            for (j, o) in out.iter_mut().enumerate() {
                *o = level.mul(V::splat(a[k * ch + j]));
            }
        }
        Exo::White => {
            for o in out.iter_mut() {
                *o = level.mul(gen.next());
            }
        }
    }
}

/// `V::W` lanes of row `r`, from lane `first`.
#[inline(always)]
fn lanes<V: Lanes>(r: &Row, first: usize) -> V {
    V::load(&r[first..])
}

/// `count` slots of `width` values of a ring of `slots` slots, from slot `head` on (wrapping), into `backup`.
#[inline(always)]
fn save_slots<V: Lanes>(ring: &[V], width: usize, slots: usize, head: usize, count: usize, backup: &mut [V]) {
    for i in 0..count {
        let at = (head + i) % slots * width;
        backup[i * width..(i + 1) * width].copy_from_slice(&ring[at..at + width]);
    }
}

/// The slots [`save_slots`] saved, back into the ring.
#[inline(always)]
fn restore_slots<V: Lanes>(ring: &mut [V], width: usize, slots: usize, head: usize, count: usize, backup: &[V]) {
    for i in 0..count {
        let at = (head + i) % slots * width;
        ring[at..at + width].copy_from_slice(&backup[i * width..(i + 1) * width]);
    }
}

/// Runs lanes `first .. first + W` of the batch, block by block: a block runs with the deferred divergence test
/// of the module docs, and if a lane still running fails it the group is taken back to the block's start (its
/// state, delay lines and generators, saved there) and runs the block again with the exact per-sample test of
/// `simulate`, and the following blocks too until every lane still running passes the deferred test again.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn group<V: Lanes, O: Order>(
    o: O,
    c: &Common,
    bt: &Batch,
    running: Option<(&[f64], &[f64])>,
    first: usize,
    scratch: &mut [V],
    out: &mut [f64],
    div: &mut [i64],
) {
    let (n, np, m, p) = (o.n(), o.np(), o.m(), o.p());
    let w = V::W;
    let rf = c.reference;
    let set = c.metrics;
    let steps = rf.steps();
    let bound_ok = c.bound.min(f64::MAX);
    div.fill(-1);
    // The initial state beyond the bound: every lane diverged at sample 0, as `simulate` reports it.
    if c.x0.iter().chain(c.xh0).any(|v| !(v.abs() <= c.bound)) {
        div.fill(0);
        Acc::<V>::new(rf, m, set, c.reaching).finish(set, rf, u32::MAX, out);
        return;
    }
    // The coefficients as lane vectors: shared ones splatted, per-lane ones loaded.
    let parts = scratch_parts(o, bt);
    let mut rest = &mut scratch[..];
    let mut take = |i: usize| {
        let (a, b) = std::mem::take(&mut rest).split_at_mut(parts[i]);
        rest = b;
        a
    };
    let (g, gm, inv_gb, kk, inv_phi, phi) = (take(0), take(1), take(2), take(3), take(4), take(5));
    let (ap, bp, cp) = (take(6), take(7), take(8));
    let (u_obs, y_obs, u_in) = (take(9), take(10), take(11));
    let (gxd, wv, sum) = (take(12), take(13), take(14));
    let (save_uo, save_yo, save_ui, save_sum) = (take(15), take(16), take(17), take(18));
    // In memory, not in registers the step loop needs.
    let save_state = take(19);
    // y, u, s of a block, on the stack for fixed orders.
    let (mut by, mut bu, mut bs) = (o.bp::<V>(), o.bm::<V>(), o.bm::<V>());
    let (buf_y, buf_u, buf_s) = (by.as_mut(), bu.as_mut(), bs.as_mut());
    load(g, &bt.g[..m * n], first);
    load(gm, &bt.gm[..m * n], first);
    load(inv_gb, &bt.inv_gb[..m * m], first);
    load(kk, &bt.k[..m], first);
    load(inv_phi, &bt.inv_phi[..m], first);
    load(phi, &bt.phi[..m], first);
    // The per-input gains (and, for one input, 1/(G B)) as local arrays: with fixed orders they stay in
    // registers for the whole run instead of being loaded at every sample.
    let (mut k_loc, mut iphi_loc, mut igb_loc) = (o.sm::<V>(), o.sm::<V>(), o.sm::<V>());
    k_loc.as_mut().copy_from_slice(kk);
    iphi_loc.as_mut().copy_from_slice(inv_phi);
    if m == 1 {
        igb_loc.as_mut().copy_from_slice(inv_gb);
    }
    if c.plant.is_none() {
        load(ap, &bt.ap[..np * np], first);
        load(bp, &bt.bp[..np * m], first);
        load(cp, &bt.cp[..p * np], first);
    }
    let coefs = Coefs {
        f: c.f,
        a: c.a,
        predict: if c.predictor { bt.observer_delay } else { 0 },
        running,
        input_delay: bt.input_delay,
        b: c.b,
        h: c.h,
        g,
        gm,
        inv_gb: if m == 1 { igb_loc.as_ref() } else { &*inv_gb },
        k: k_loc.as_ref(),
        inv_phi: iphi_loc.as_ref(),
        plant: match c.plant {
            Some((a, b, c)) => PlantCoefs::Shared { a, b, c },
            None => PlantCoefs::Lanes { a: ap, b: bp, c: cp },
        },
        u_max: c.u_max,
        law: c.law,
        disturbed: !matches!(c.w, Exo::Zero),
        noisy: !matches!(c.v, Exo::Zero),
    };
    let phi = &*phi;
    let zero = V::splat(0.0);
    let mut rings = Rings::new(sum, u_obs, y_obs, u_in, m);
    let mut save_law = Buf::<V>::zeros(crate::sim::step::LAW_MEMORY * m);
    let (mut x, mut xh) = (o.snp::<V>(), o.sn::<V>());
    for (xi, &v) in x.as_mut().iter_mut().zip(c.x0) {
        *xi = V::splat(v);
    }
    for (xi, &v) in xh.as_mut().iter_mut().zip(c.xh0) {
        *xi = V::splat(v);
    }
    let keys = |stream: u64| -> [u64; MAX_W] { std::array::from_fn(|l| key(bt.seed[first + l.min(w - 1)], stream)) };
    let (mut gen_w, mut gen_v) = (
        Normal::<V>::new(&keys(DISTURBANCE_STREAM)),
        Normal::<V>::new(&keys(NOISE_STREAM)),
    );
    let (w_level, v_level) = (lanes::<V>(&bt.w_level, first), lanes::<V>(&bt.v_level, first));
    let _ = gxd;
    let mut gxd = o.sm::<V>();
    g_xd(coefs.g, &c.xd[..n], gxd.as_mut());
    let mut acc = Acc::<V>::new(rf, m, set, c.reaching);
    let all = if w == 32 { u32::MAX } else { (1u32 << w) - 1 };
    let (mut alive, mut sum) = (all, zero);
    let limit = V::splat((1.0 - 1e-6) * (bound_ok * bound_ok).min(f64::MAX));
    wv.fill(zero);
    let (wk, vk) = wv.split_at_mut(m);
    let (obs_slots, in_slots) = (rings.obs_slots, rings.in_slots);
    // The samples `k0 .. k0 + len`, with the exact test (`true`) or the deferred one (`false`). The inner loop
    // carries only the state (the accumulators are not touched in it, so the register allocator keeps the
    // state, not them, in registers); the block's metrics follow it.
    macro_rules! block {
        ($checked:expr, $k0:expr, $len:expr) => {
            for j in 0..$len {
                let k = $k0 + j;
                exo(c.w, k, w_level, &mut gen_w, wk);
                exo(c.v, k, v_level, &mut gen_v, vk);
                let xd1 = &c.xd[(k + 1) * n..(k + 2) * n];
                let (yj, uj, sj) = (
                    &mut buf_y[j * p..(j + 1) * p],
                    &mut buf_u[j * m..(j + 1) * m],
                    &mut buf_s[j * m..(j + 1) * m],
                );
                step(
                    o,
                    &coefs,
                    x.as_mut(),
                    xh.as_mut(),
                    gxd.as_mut(),
                    &mut rings,
                    k,
                    xd1,
                    wk,
                    vk,
                    yj,
                    uj,
                    sj,
                );
                if $checked {
                    let ok = V::bits(ok_mask(&x.as_ref()[..np], &xh.as_ref()[..n], yj, uj, bound_ok));
                    let newly = alive & !ok;
                    if newly != 0 {
                        for l in 0..w {
                            if newly >> l & 1 == 1 {
                                div[l] = k as i64;
                            }
                        }
                        alive &= ok;
                    }
                }
                {
                    // Two short chains per sample and one addition carried from sample to sample.
                    let (xs, xhs) = (&x.as_ref()[..np], &xh.as_ref()[..n]);
                    let mut q = uj[0].mul(uj[0]);
                    for i in 1..m {
                        q = uj[i].fma(uj[i], q);
                    }
                    for l in 0..p {
                        q = yj[l].fma(yj[l], q);
                    }
                    for i in 0..np {
                        q = xs[i].fma(xs[i], q);
                    }
                    let mut r = xhs[0].mul(xhs[0]);
                    for i in 1..n {
                        r = xhs[i].fma(xhs[i], r);
                    }
                    sum = sum.add(q.add(r));
                }
            }
        };
    }
    // Whether every lane still running passes the deferred test (a diverged lane's sum fails it for good).
    let passing = |sum: V, alive: u32| (V::bits(sum.le(limit)) | (all & !alive)) == all;
    let mut checked = false;
    let mut k0 = 0;
    while k0 < steps {
        let len = BLOCK.min(steps - k0);
        if !checked {
            // The block's starting point: the state, `G x_d`, the generators, the predictor's sum, the ring slots
            // the block will overwrite (at most one a sample per ring) and the deferred test's sum.
            save_state[..np].copy_from_slice(x.as_ref());
            save_state[np..np + n].copy_from_slice(xh.as_ref());
            save_state[np + n..np + n + m].copy_from_slice(gxd.as_ref());
            save_state[np + n + m] = sum;
            let gens = (gen_w, gen_v);
            let (oh, ih) = (rings.obs_head, rings.in_head);
            let (no, ni) = (len.min(obs_slots), len.min(in_slots));
            save_slots(rings.u_obs, m, obs_slots, oh, no, save_uo);
            save_slots(rings.y_obs, p, obs_slots, oh, no, save_yo);
            save_slots(rings.u_in, m, in_slots, ih, ni, save_ui);
            if c.predictor {
                save_sum.copy_from_slice(&rings.sum[..n]);
            }
            // the law's memory (Su et al.'s r(k-1), Bartoszewicz's s(0), the super-twisting V(k) and σ(k-1))
            save_law.as_mut().copy_from_slice(rings.law.as_ref());
            block!(false, k0, len);
            if !passing(sum, alive) {
                // A lane may have diverged in this block: back to its start, and the block's samples checked.
                x.as_mut().copy_from_slice(&save_state[..np]);
                xh.as_mut().copy_from_slice(&save_state[np..np + n]);
                gxd.as_mut().copy_from_slice(&save_state[np + n..np + n + m]);
                sum = save_state[np + n + m];
                (gen_w, gen_v) = gens;
                restore_slots(rings.u_obs, m, obs_slots, oh, no, save_uo);
                restore_slots(rings.y_obs, p, obs_slots, oh, no, save_yo);
                restore_slots(rings.u_in, m, in_slots, ih, ni, save_ui);
                if c.predictor {
                    rings.sum[..n].copy_from_slice(save_sum);
                }
                rings.law.as_mut().copy_from_slice(save_law.as_ref());
                (rings.obs_head, rings.in_head) = (oh, ih);
                checked = true;
            }
        }
        if checked {
            block!(true, k0, len);
            // Back to the deferred test once every lane still running passes it.
            checked = !passing(sum, alive);
        }
        acc.push_sized(
            p,
            m,
            set,
            k0,
            &rf.r[k0 * p..],
            &buf_y[..len * p],
            &buf_u[..len * m],
            &buf_s[..len * m],
            phi,
        );
        k0 += len;
        if alive == 0 {
            break;
        }
    }
    acc.finish(set, rf, all & !alive, out);
}
