//! The domain types every part of the loop shares: the design (Chapter 3's output), the true plant, and the
//! loop's options. They are plain data; [`crate::Scenario`] validates them together.
//!
//! A plant has `m ≥ 1` inputs and `p ≥ 1` outputs: `B` is `n x m`, `C` is `p x n` (strictly proper: there is no
//! `D`). The surface `G` is `m x n` (one sliding variable per input), the observer gain `H` is `n x p`, and the
//! sliding gain `K` and the boundary layer `φ` have one value per input. With `m = p = 1` these are the
//! single-input vectors held as one-column (or one-row) matrices.

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::validate;

/// The design: model, observer gain, surface and sliding law.
#[derive(Clone, Debug)]
pub struct Design {
    /// Model state matrix `A` (`n x n`).
    pub a: DMatrix<f64>,
    /// Model input matrix `B` (`n x m`).
    pub b: DMatrix<f64>,
    /// Model output matrix `C` (`p x n`).
    pub c: DMatrix<f64>,
    /// Observer gain `H` (`n x p`).
    pub h: DMatrix<f64>,
    /// Sliding surface `G` (`m x n`).
    pub g: DMatrix<f64>,
    /// Sliding gains `K_i ≥ 0`, one per input.
    pub k: Vec<f64>,
    /// Boundary-layer thicknesses `φ_i > 0`, one per input.
    pub phi: Vec<f64>,
}

impl Default for Design {
    /// An empty design (order 0), refused by every check: the start of a [`crate::Scenario`] built field by
    /// field.
    fn default() -> Self {
        Design {
            a: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, 1),
            c: DMatrix::zeros(1, 0),
            h: DMatrix::zeros(0, 1),
            g: DMatrix::zeros(1, 0),
            k: vec![0.0],
            phi: vec![1.0],
        }
    }
}

/// A column vector as an `n x 1` matrix.
pub fn column(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}

/// A vector as a `1 x n` row.
pub fn row(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_row_slice(1, v.len(), v.as_slice())
}

impl Design {
    /// The single-input, single-output design from the vectors `B`, `C`, `H`, `G` and scalars `K`, `φ`.
    pub fn siso(
        a: DMatrix<f64>,
        b: &DVector<f64>,
        c: &DVector<f64>,
        h: &DVector<f64>,
        g: &DVector<f64>,
        k: f64,
        phi: f64,
    ) -> Self {
        Design {
            a,
            b: column(b),
            c: row(c),
            h: column(h),
            g: row(g),
            k: vec![k],
            phi: vec![phi],
        }
    }

    /// The number of inputs `m` (columns of `B`).
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// The number of outputs `p` (rows of `C`).
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }

    /// Checks shapes and finiteness (naming the matrix), `φ_i > 0`, `K_i ≥ 0` and `γ_i = 1 - K_i/φ_i` finite;
    /// returns the order `n`.
    pub fn validate(&self) -> Result<usize> {
        let n = validate::square("A", &self.a)?;
        let (m, p) = validate::model_io(&self.b, &self.c, n, "")?;
        validate::exact("H", &self.h, n, p, "n x p: the order of A by the outputs of C")?;
        validate::exact("G", &self.g, m, n, "m x n: the inputs of B by the order of A")?;
        validate::per_input("K", &self.k, m)?;
        validate::per_input("phi", &self.phi, m)?;
        for (i, (&k, &phi)) in self.k.iter().zip(&self.phi).enumerate() {
            validate::boundary_layer(&validate::channel("phi", i, m), phi)?;
            validate::sliding_gain(&validate::channel("K", i, m), k)?;
            validate::gamma(k, phi)?;
        }
        Ok(n)
    }
}

/// The true plant `(A_p, B_p, C_p)` (order `n_p`, the design's `m` inputs and `p` outputs).
#[derive(Clone, Debug)]
pub struct Plant {
    /// `A_p` (`n_p x n_p`).
    pub a: DMatrix<f64>,
    /// `B_p` (`n_p x m`).
    pub b: DMatrix<f64>,
    /// `C_p` (`p x n_p`).
    pub c: DMatrix<f64>,
}

impl Plant {
    /// The single-input, single-output plant of vectors `B_p`, `C_p`.
    pub fn siso(a: DMatrix<f64>, b: &DVector<f64>, c: &DVector<f64>) -> Self {
        Plant {
            a,
            b: column(b),
            c: row(c),
        }
    }

    /// Checks shapes and finiteness (naming the plant's matrix); returns the order `n_p`.
    pub fn validate(&self) -> Result<usize> {
        let order = validate::square("plant A", &self.a)?;
        validate::model_io(&self.b, &self.c, order, "plant ")?;
        Ok(order)
    }

    /// Checks that the plant has the design's `m` inputs and `p` outputs.
    pub fn validate_for(&self, d: &Design) -> Result<usize> {
        let order = self.validate()?;
        validate::same_io(&self.b, &self.c, &d.b, &d.c)?;
        Ok(order)
    }
}

impl From<&Design> for Plant {
    /// The design model as the plant (an exact model).
    fn from(d: &Design) -> Self {
        Plant {
            a: d.a.clone(),
            b: d.b.clone(),
            c: d.c.clone(),
        }
    }
}

/// The switching law that computes `u(k)` from the sliding variables `s(k) = G (x_d(k) - x̂(k))` (equations in
/// [`crate::sim::step`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Law {
    /// The thesis's law (3.3): equivalent control and `K_i sat(s_i/φ_i)` with the boundary layer (3.6), so that
    /// `s_i(k+1) = s_i(k) - K_i sat(s_i(k)/φ_i)` on an exact model.
    #[default]
    BoundaryLayer,
    /// Gao, Wang & Homaifa's reaching law (IEEE Trans. Ind. Electron. 42(2), 1995),
    /// `s_i(k+1) = (1 - q_i T) s_i(k) - ε_i T sgn(s_i(k))` on an exact model, per input.
    Reaching {
        /// `q_i T`, one per input, `0 < q_i T < 1`.
        qt: Vec<f64>,
        /// `ε_i T`, one per input, `ε_i T > 0`.
        et: Vec<f64>,
    },
    /// Su, Drakunov & Özgüner's `O(T²)` law (IEEE Trans. Autom. Control 45(3), 2000): the equivalent control
    /// towards `s(k+1) = 0` and a one-step estimate of the disturbance, the previous sample's deviation of `s`
    /// from its prediction, so that `s(k+1) = δ(k) - δ(k-1)` on an exact model (`δ` the disturbance's effect on
    /// `s`; equations in [`crate::sim::step`]).
    DisturbanceEstimate,
    /// Bartoszewicz's switching-free reaching law (IEEE Trans. Ind. Electron. 45(4), 1998),
    /// `s_i(k+1) = s_{d,i}(k+1) + δ_i(k) - (d_{l,i} + d_{u,i})/2` with the reference
    /// `s_{d,i}(k) = s_i(0) max(k* - k, 0)/k*`, so that `|s_i(k) - s_{d,i}(k)| ≤ (d_{u,i} - d_{l,i})/2` for
    /// `k ≥ 1` when `d_{l,i} ≤ δ_i ≤ d_{u,i}`.
    Bartoszewicz {
        /// `d_{l,i}`, the lower bounds of the disturbance's effect on `s_i`, one per input.
        lower: Vec<f64>,
        /// `d_{u,i} ≥ d_{l,i}`, the upper bounds.
        upper: Vec<f64>,
        /// `k* ≥ 1`, the samples the reference takes to reach `0`.
        steps: usize,
    },
    /// The implicit (Euler-backward) discretisation of the sign law (Acary & Brogliato 2010; Brogliato &
    /// Polyakov 2021): `s_i(k+1) = s_i(k) - K_i sgn(s_i(k+1))` solved exactly,
    /// `s_i(k+1) = s_i(k) - proj_[-K_i, K_i](s_i(k))`, with the controller's `K_i` as the gain of one sample.
    Implicit,
    /// Seeber & Andritsch's proper implicit discretisation of the super-twisting controller (Automatica 173,
    /// 2025, 112027), per input on the one-step dynamics `s_i(k+1) = s_i(k) - ν_i(k) + δ_i(k)` of the loop:
    /// the implicit Euler step of the super-twisting closed loop solved in closed form from the predicted next
    /// value `ζ_i(k) = s_i(k) + V_i(k) + d̂_i(k-1)` (`V` the integrator in units of `s`, `d̂` the previous sample's
    /// deviation of `s` from its prediction), so that `s(k+1) = δ(k) - δ(k-1)` on an exact model once inside the
    /// band `|ζ_i| ≤ k_{2,i} T²`; with actuator limits the integrator is conditioned (equations in
    /// [`crate::sim::step`]).
    SuperTwisting {
        /// `k_{1,i} T`, one per input, finite and `> 0`.
        k1t: Vec<f64>,
        /// `k_{2,i} T²`, one per input, finite and `> 0`.
        k2t2: Vec<f64>,
    },
}

impl Law {
    /// The law's name in the bindings (`"boundary_layer"`, `"gao"`, `"su"`, `"bartoszewicz"`, `"implicit"`,
    /// `"super_twisting"`).
    pub fn name(&self) -> &'static str {
        match self {
            Law::BoundaryLayer => "boundary_layer",
            Law::Reaching { .. } => "gao",
            Law::DisturbanceEstimate => "su",
            Law::Bartoszewicz { .. } => "bartoszewicz",
            Law::Implicit => "implicit",
            Law::SuperTwisting { .. } => "super_twisting",
        }
    }

    /// `(q_i T, ε_i T)` of the reaching law, `None` for another law.
    pub fn reaching(&self) -> Option<(&[f64], &[f64])> {
        match self {
            Law::Reaching { qt, et } => Some((qt, et)),
            _ => None,
        }
    }

    /// Whether the law uses `K` and `φ` as the boundary-layer law does (`K` alone for [`Law::Implicit`]).
    pub fn uses(&self, gain: &str) -> bool {
        match self {
            Law::BoundaryLayer => gain == "K" || gain == "phi",
            Law::Implicit => gain == "K",
            _ => false,
        }
    }

    /// The law's parameters for a design of `m` inputs: one value per input, finite, `d_{l,i} ≤ d_{u,i}` and
    /// `k* ≥ 1` for [`Law::Bartoszewicz`], those of [`validate::reaching_law`] for [`Law::Reaching`] and of
    /// [`validate::super_twisting_law`] for [`Law::SuperTwisting`].
    pub fn validate_for(&self, m: usize) -> Result<()> {
        match self {
            Law::Reaching { qt, et } => validate::reaching_law(qt, et, m),
            Law::SuperTwisting { k1t, k2t2 } => validate::super_twisting_law(k1t, k2t2, m),
            Law::Bartoszewicz { lower, upper, steps } => {
                validate::per_input("d_lower", lower, m)?;
                validate::per_input("d_upper", upper, m)?;
                for (i, (&l, &u)) in lower.iter().zip(upper).enumerate() {
                    let name = |s: &str| validate::channel(s, i, m);
                    if !l.is_finite() {
                        return Err(crate::Error::parameter(
                            &name("d_lower"),
                            format!("must be finite, got {l}"),
                        ));
                    }
                    if !u.is_finite() || u < l {
                        return Err(crate::Error::parameter(
                            &name("d_upper"),
                            format!("must be finite and at least d_lower = {l}, got {u}"),
                        ));
                    }
                }
                if *steps == 0 {
                    return Err(crate::Error::parameter(
                        "reaching_steps",
                        "must be at least 1 (the samples the reference takes to reach the surface)",
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// Loop options. The three delay placements and the predictor are described, with their equations, in
/// [`crate::sim::step`].
#[derive(Clone, Debug)]
pub struct Options {
    /// Late observer data: `u` and `y` reach the observer `d` samples late (the plant applies `u(k)`).
    pub observer_delay: usize,
    /// Unseen plant-input delay `d_in`: the plant applies `u(k - d_in)`, the observer is fed the computed input.
    pub input_delay: usize,
    /// Seen plant-input (computational) delay `d_c`: the plant applies `u(k - d_c)` and the observer is fed
    /// that applied input.
    pub computation_delay: usize,
    /// Predicting observer: the law sees the late estimate of `x(k - d)` propagated `d = observer_delay`
    /// samples with the inputs the observer has been fed since (Smith-predictor-like).
    pub predictor: bool,
    /// Actuator limits `|u_i| ≤ u_max,i`, one per input, if any.
    pub u_max: Option<Vec<f64>>,
    /// A simulation whose plant or observer state exceeds this (∞-norm), or becomes non-finite, has diverged.
    pub divergence_bound: f64,
    /// The switching law ([`Law::BoundaryLayer`], the thesis's (3.3), by default).
    pub law: Law,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            observer_delay: 0,
            input_delay: 0,
            computation_delay: 0,
            predictor: false,
            u_max: None,
            divergence_bound: 1e6,
            law: Law::BoundaryLayer,
        }
    }
}

impl Options {
    /// Checks the delays against [`validate::MAX_DELAY`], `u_max,i > 0` and a positive divergence bound.
    pub fn validate(&self) -> Result<()> {
        validate::delay("observer_delay", self.observer_delay)?;
        validate::delay("input_delay", self.input_delay)?;
        validate::delay("computation_delay", self.computation_delay)?;
        validate::actuator_limits(self.u_max.as_deref())?;
        validate::divergence_bound(self.divergence_bound)?;
        Ok(())
    }

    /// [`Options::validate`], and `u_max` and the law's parameters of one value per input of a design with `m`
    /// inputs ([`validate::reaching_law`]).
    pub fn validate_for(&self, m: usize) -> Result<()> {
        self.validate()?;
        if let Some(u) = &self.u_max {
            validate::per_input("u_max", u, m)?;
        }
        self.law.validate_for(m)
    }
}

impl Options {
    /// Where the delays sit, for the loop analysis.
    pub fn delays(&self) -> Delays {
        Delays {
            observer: self.observer_delay,
            input: self.input_delay,
            computation: self.computation_delay,
            predictor: self.predictor,
        }
    }
}

/// The loop's delays and the predictor (the fields of [`Options`] of the same meaning), as the loop analysis
/// ([`crate::analysis::loop_matrix`]) takes them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Delays {
    /// [`Options::observer_delay`].
    pub observer: usize,
    /// [`Options::input_delay`].
    pub input: usize,
    /// [`Options::computation_delay`].
    pub computation: usize,
    /// [`Options::predictor`].
    pub predictor: bool,
}

impl Delays {
    /// Only an observer delay and an unseen input delay (no computational delay).
    pub fn new(observer: usize, input: usize) -> Self {
        Delays {
            observer,
            input,
            ..Delays::default()
        }
    }
}
