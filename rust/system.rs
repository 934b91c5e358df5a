//! The domain types every part of the loop shares: the design (Chapter 3's output), the true plant, and the
//! loop's options. They are plain data; [`crate::Scenario`] validates them together.

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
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

impl Default for Design {
    /// An empty design (order 0), refused by every check: the start of a [`crate::Scenario`] built field by
    /// field.
    fn default() -> Self {
        Design {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            h: DVector::zeros(0),
            g: DVector::zeros(0),
            k: 0.0,
            phi: 1.0,
        }
    }
}

impl Design {
    /// Checks shapes and finiteness (naming the matrix), `φ > 0` and `K ≥ 0`; returns the order `n`.
    pub fn validate(&self) -> Result<usize> {
        let n = validate::square("A", &self.a)?;
        for (arg, v) in [("B", &self.b), ("C", &self.c), ("H", &self.h), ("G", &self.g)] {
            validate::vec_len(arg, v, n, "the order of A")?;
        }
        validate::boundary_layer("phi", self.phi)?;
        validate::sliding_gain("K", self.k)?;
        validate::gamma(self.k, self.phi)?;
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
        let order = validate::square("plant A", &self.a)?;
        validate::vec_len("plant B", &self.b, order, "the order of the plant's A")?;
        validate::vec_len("plant C", &self.c, order, "the order of the plant's A")?;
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

/// Loop options. The three delay placements and the predictor are described, with their equations, in
/// [`crate::sim::step`].
#[derive(Clone, Copy, Debug)]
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
    /// Actuator limit `|u| ≤ u_max`, if any.
    pub u_max: Option<f64>,
    /// A simulation whose plant or observer state exceeds this (∞-norm), or becomes non-finite, has diverged.
    pub divergence_bound: f64,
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
        }
    }
}

impl Options {
    /// Checks the delays against [`validate::MAX_DELAY`], `u_max > 0` and a positive divergence bound.
    pub fn validate(&self) -> Result<()> {
        validate::delay("observer_delay", self.observer_delay)?;
        validate::delay("input_delay", self.input_delay)?;
        validate::delay("computation_delay", self.computation_delay)?;
        validate::actuator_limit(self.u_max)?;
        validate::divergence_bound(self.divergence_bound)?;
        Ok(())
    }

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
    /// Only an observer delay and an unseen input delay (the two delays of obdsmc ≤ 0.3).
    pub fn new(observer: usize, input: usize) -> Self {
        Delays {
            observer,
            input,
            ..Delays::default()
        }
    }
}
