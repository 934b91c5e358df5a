//! One sample of the OBDSMC loop, (3.2)–(3.6), with delay lines, a true plant and disturbances.
//!
//! At sample `k`, in this order:
//!
//! 1. measurement `y(k) = C_p x(k) + v(k)`;
//! 2. observer (3.2), for `k ≥ 1`: `x̂(k) = (A - H C) x̂(k-1) + B u_o + H y_o` with, for an observer-input delay of
//!    `d` samples, `u_o = u(k-1-d)`, `y_o = y(k-1-d)` (zero before `k = 0`); `x̂(0) = x̂₀`;
//! 3. sliding variable `s(k) = G (x_d(k) - x̂(k))` and the law (3.3)
//!    `u(k) = (G B)⁻¹ [G((I - A) x̂(k) + Δx_d(k)) + K sat(s(k)/φ)]`, `Δx_d(k) = x_d(k+1) - x_d(k)`, `sat` of (3.6);
//!    with an actuator limit, `u(k)` is clipped to `[-u_max, u_max]` (the clipped value is what the plant and the
//!    observer receive);
//! 4. true plant `x(k+1) = A_p x(k) + B_p (u_a(k) + w(k))`, `u_a(k) = u(k - d_in)` for a plant-input delay of
//!    `d_in` samples (zero before `k = 0`).
//!
//! The design model `(A, B, C)` of the observer and the law may differ from the plant `(A_p, B_p, C_p)`, in
//! order too. Nothing is allocated per step: the state holds its buffers and the delay lines are rings.
//!
//! The arithmetic is fixed, so that the batched kernel ([`crate::sim::batch`]) reproduces it bit for bit: every
//! product `M v` is a left-to-right [`dot`] per row, the observer row is `((F x̂)_i + b_i u_o) + h_i y_o` with
//! `F = A - H C`, the law is [`law`] with `G Δx_d = G x_d(k+1) - G x_d(k)`, and the plant row is
//! `(A_p x)_i + b_i (u_a + w)`. No operation is fused (Rust never contracts `a * b + c`).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::validate;

/// The design: model, observer gain, surface and sliding law.
#[derive(Clone, Debug)]
pub struct Design {
    /// Model state matrix `A` (`n x n`).
    pub a: DMatrix<f64>,
    /// Model input vector `B` (`n`).
    pub b: DVector<f64>,
    /// Model output row `C` (`n`).
    pub c: DVector<f64>,
    /// Observer gain `H` (`n`).
    pub h: DVector<f64>,
    /// Sliding surface `G` (`n`).
    pub g: DVector<f64>,
    /// Sliding gain `K ≥ 0`.
    pub k: f64,
    /// Boundary-layer thickness `φ > 0`.
    pub phi: f64,
}

impl Design {
    /// Checks shapes and finiteness (naming the matrix), `φ > 0` and `K ≥ 0`; returns the order `n`.
    pub fn validate(&self) -> Result<usize> {
        let n = validate::square("A", &self.a)?;
        for (arg, v) in [("B", &self.b), ("C", &self.c), ("H", &self.h), ("G", &self.g)] {
            validate::vec_len(arg, v, n, "the order of A")?;
        }
        if !(self.phi.is_finite() && self.phi > 0.0) {
            return Err(Error::parameter(
                "phi",
                format!("the boundary-layer thickness must be positive, got {}", self.phi),
            ));
        }
        if !(self.k.is_finite() && self.k >= 0.0) {
            return Err(Error::parameter(
                "K",
                format!("the sliding gain must be non-negative and finite, got {}", self.k),
            ));
        }
        Ok(n)
    }
}

/// The true plant `(A_p, B_p, C_p)` (order `n_p`).
#[derive(Clone, Debug)]
pub struct Plant {
    /// `A_p` (`n_p x n_p`).
    pub a: DMatrix<f64>,
    /// `B_p` (`n_p`).
    pub b: DVector<f64>,
    /// `C_p` (`n_p`).
    pub c: DVector<f64>,
}

impl Plant {
    /// Checks shapes and finiteness (naming the plant's matrix); returns the order `n_p`.
    pub fn validate(&self) -> Result<usize> {
        let np = validate::square("plant A", &self.a)?;
        validate::vec_len("plant B", &self.b, np, "the order of the plant's A")?;
        validate::vec_len("plant C", &self.c, np, "the order of the plant's A")?;
        Ok(np)
    }
}

/// Loop options.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Observer-input delay `d` in samples.
    pub observer_delay: usize,
    /// Plant-input delay `d_in` in samples.
    pub input_delay: usize,
    /// Actuator limit `|u| ≤ u_max`, if any.
    pub u_max: Option<f64>,
    /// A simulation whose plant or observer state exceeds this (∞-norm), or becomes non-finite, has diverged.
    pub divergence_bound: f64,
}

/// The longest delay line accepted, in samples (a delay of `N` or more samples already acts like `N` in a run of
/// `N` samples; this bound keeps a typo from allocating gigabytes).
pub const MAX_DELAY: usize = 100_000;

impl Default for Options {
    fn default() -> Self {
        Options {
            observer_delay: 0,
            input_delay: 0,
            u_max: None,
            divergence_bound: 1e6,
        }
    }
}

/// The loop's fixed quantities, precomputed once. Matrices are row-major.
#[derive(Clone, Debug)]
pub struct Loop {
    n: usize,
    np: usize,
    f: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
    g: Vec<f64>,
    gm: Vec<f64>,
    gb: f64,
    k: f64,
    phi: f64,
    ap: Vec<f64>,
    bp: Vec<f64>,
    cp: Vec<f64>,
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
    tmp_x: DVector<f64>,
    tmp_xh: DVector<f64>,
    // Rings of the last d+1 values u(k-1), …, u(k-1-d) and y(k-1), …, y(k-1-d); `obs_head` is the oldest.
    u_obs: Vec<f64>,
    y_obs: Vec<f64>,
    obs_head: usize,
    // Ring of the last d_in+1 controls for the plant input.
    u_in: Vec<f64>,
    in_head: usize,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Measurement `y(k)`.
    pub y: f64,
    /// Control `u(k)` (after the actuator limit).
    pub u: f64,
    /// Sliding variable `s(k)`.
    pub s: f64,
    /// `false` once the state has left the divergence bound or become non-finite (`x(k+1)` or `x̂(k)`), or the
    /// measurement or the control is not finite.
    pub ok: bool,
}

/// `sat(z)` of (3.6).
#[inline]
pub fn sat(z: f64) -> f64 {
    z.clamp(-1.0, 1.0)
}

/// `Σ aᵢ bᵢ` summed left to right from `a₀ b₀`: the one dot product of the loop, so that the batched kernel
/// ([`crate::sim::batch`]), which repeats these operations lane by lane, gives the same bits.
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = a[0] * b[0];
    for i in 1..a.len() {
        acc += a[i] * b[i];
    }
    acc
}

/// `u = ((G(I - A) x̂ + G Δx_d) + K sat(s/φ)) / (G B)`, the law (3.3), given `G(I - A) x̂` and `G Δx_d`.
#[inline(always)]
pub(crate) fn law(gm_xh: f64, g_dxd: f64, k: f64, s: f64, phi: f64, gb: f64) -> f64 {
    ((gm_xh + g_dxd) + k * sat(s / phi)) / gb
}

/// `A - H C`, row-major.
pub(crate) fn observer_matrix(a: &DMatrix<f64>, h: &DVector<f64>, c: &DVector<f64>) -> Vec<f64> {
    let n = a.nrows();
    (0..n * n)
        .map(|ij| a[(ij / n, ij % n)] - h[ij / n] * c[ij % n])
        .collect()
}

/// The row `G (I - A)`: entry `j` is `g_j - Σ_i g_i a_ij` (summed left to right).
pub(crate) fn law_row(a: &DMatrix<f64>, g: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; g.len()];
    law_row_into(a, g, &mut out);
    out
}

/// [`law_row`] into `out`.
pub(crate) fn law_row_into(a: &DMatrix<f64>, g: &[f64], out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        let mut acc = g[0] * a[(0, j)];
        for (i, gi) in g.iter().enumerate().skip(1) {
            acc += gi * a[(i, j)];
        }
        *o = g[j] - acc;
    }
}

/// A matrix as a row-major vector.
pub(crate) fn row_major(a: &DMatrix<f64>) -> Vec<f64> {
    let (r, c) = a.shape();
    (0..r * c).map(|ij| a[(ij / c, ij % c)]).collect()
}

impl Loop {
    /// Validates the design, plant and options and precomputes `A - HC`, `Aᵀ G` and `G B`.
    ///
    /// # Errors
    /// Shapes and finiteness naming the matrix; [`Error::Parameter`] for `φ ≤ 0`, `K < 0`, `u_max ≤ 0` or a
    /// non-positive divergence bound; [`Error::Surface`] for `G B = 0`.
    pub fn new(d: &Design, p: &Plant, opts: Options) -> Result<Self> {
        let n = d.validate()?;
        let np = p.validate()?;
        for (arg, dl) in [
            ("observer_delay", opts.observer_delay),
            ("input_delay", opts.input_delay),
        ] {
            if dl > MAX_DELAY {
                return Err(Error::parameter(
                    arg,
                    format!("must be at most {MAX_DELAY} samples, got {dl}"),
                ));
            }
        }
        if let Some(m) = opts.u_max {
            if !(m > 0.0) {
                return Err(Error::parameter(
                    "u_max",
                    format!("the actuator limit must be positive, got {m}"),
                ));
            }
        }
        if !(opts.divergence_bound > 0.0) {
            return Err(Error::parameter(
                "divergence_bound",
                format!("must be positive, got {}", opts.divergence_bound),
            ));
        }
        let (g, b) = (d.g.as_slice(), d.b.as_slice());
        let gb = dot(g, b);
        if !(gb.abs() > crate::design::equivalent::SURFACE_TOL * d.g.norm() * d.b.norm()) {
            return Err(Error::Surface {
                detail: format!("G B = {gb:.6e} is zero to working precision; the control law (3.3) divides by it"),
            });
        }
        Ok(Loop {
            n,
            np,
            f: observer_matrix(&d.a, &d.h, &d.c),
            b: b.to_vec(),
            h: d.h.as_slice().to_vec(),
            g: g.to_vec(),
            gm: law_row(&d.a, g),
            gb,
            k: d.k,
            phi: d.phi,
            ap: row_major(&p.a),
            bp: p.b.as_slice().to_vec(),
            cp: p.c.as_slice().to_vec(),
            opts,
        })
    }

    /// Model order `n`.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Plant order `n_p`.
    pub fn plant_order(&self) -> usize {
        self.np
    }

    /// The options.
    pub fn options(&self) -> &Options {
        &self.opts
    }

    /// A fresh state at `k = 0` with plant state `x0` and observer state `xh0`.
    ///
    /// # Errors
    /// Wrong lengths or non-finite entries of `x0`, `xh0`.
    pub fn state(&self, x0: &DVector<f64>, xh0: &DVector<f64>) -> Result<State> {
        validate::vec_len("x0", x0, self.np, "the order of the plant")?;
        validate::vec_len("xh0", xh0, self.n, "the order of the design model")?;
        Ok(State {
            k: 0,
            x: x0.clone(),
            xh: xh0.clone(),
            tmp_x: DVector::zeros(self.np),
            tmp_xh: DVector::zeros(self.n),
            u_obs: vec![0.0; self.opts.observer_delay + 1],
            y_obs: vec![0.0; self.opts.observer_delay + 1],
            obs_head: 0,
            u_in: vec![0.0; self.opts.input_delay + 1],
            in_head: 0,
        })
    }

    /// One sample `k = st.k`, advancing `st` to `k + 1`. `xd_k` and `xd_k1` are `x_d(k)` and `x_d(k+1)`; `w` and
    /// `v` the disturbance and measurement noise at `k`.
    #[inline]
    pub fn step(&self, st: &mut State, xd_k: &[f64], xd_k1: &[f64], w: f64, v: f64) -> Sample {
        let n = self.n;
        // 1. measurement
        let y = dot(&self.cp, st.x.as_slice()) + v;
        // 2. observer (3.2) for k ≥ 1, from the oldest entries of the observer delay line
        if st.k >= 1 {
            let u_o = st.u_obs[st.obs_head];
            let y_o = st.y_obs[st.obs_head];
            let xh = st.xh.as_slice();
            for (i, t) in st.tmp_xh.iter_mut().enumerate() {
                *t = (dot(&self.f[i * n..(i + 1) * n], xh) + self.b[i] * u_o) + self.h[i] * y_o;
            }
            std::mem::swap(&mut st.xh, &mut st.tmp_xh);
        }
        // 3. sliding variable and law (3.3)
        let xh = st.xh.as_slice();
        let (g_xd0, g_xd1) = (dot(&self.g, xd_k), dot(&self.g, xd_k1));
        let s = g_xd0 - dot(&self.g, xh);
        let mut u = law(dot(&self.gm, xh), g_xd1 - g_xd0, self.k, s, self.phi, self.gb);
        if let Some(m) = self.opts.u_max {
            u = u.clamp(-m, m);
        }
        // delay lines: replace the oldest observer entries by u(k), y(k)
        st.u_obs[st.obs_head] = u;
        st.y_obs[st.obs_head] = y;
        st.obs_head = (st.obs_head + 1) % st.u_obs.len();
        st.u_in[st.in_head] = u;
        st.in_head = (st.in_head + 1) % st.u_in.len();
        // the entry just past the newest is the oldest: u(k - d_in)
        let u_a = st.u_in[st.in_head % st.u_in.len()];
        // 4. plant
        let (x, np) = (st.x.as_slice(), self.np);
        let drive = u_a + w;
        for (i, t) in st.tmp_x.iter_mut().enumerate() {
            *t = dot(&self.ap[i * np..(i + 1) * np], x) + self.bp[i] * drive;
        }
        std::mem::swap(&mut st.x, &mut st.tmp_x);
        st.k += 1;
        let bound = self.opts.divergence_bound;
        let ok = y.is_finite()
            && u.is_finite()
            && st.x.iter().all(|v| v.is_finite() && v.abs() <= bound)
            && st.xh.iter().all(|v| v.is_finite() && v.abs() <= bound);
        Sample { y, u, s, ok }
    }
}
