//! One run, described once: the [`Scenario`] that `simulate`, sweep plans and the loop analysis all start from.
//!
//! A scenario holds the design (model, observer gain, surface, sliding law), the true plant, the loop options
//! (delays, actuator limit, divergence bound), the desired states, the initial states, the exogenous signals and
//! their seed. [`Scenario::prepare`] validates all of it once — every check lives in [`crate::validate`] — and
//! returns a [`Prepared`] run whose fixed quantities (`A - H C`, `G (I - A)`, `(G B)⁻¹`, row-major plant) are
//! computed. Sweeps ([`crate::Plan::new`]) validate the same scenario with the grid's axes standing in for the
//! values they vary.
//!
//! A new loop option is a field here (with its default in [`Scenario::new`]), its check in
//! [`crate::validate`] called from [`Options::validate`] or [`Scenario::prepare`], its use in
//! [`crate::sim::step`], and its key in the bindings' scenario conversion.

use crate::error::Result;
use crate::sim::step::Loop;
use crate::system::{Design, Options, Plant};
use crate::validate;

/// An exogenous signal of a run: none, given samples (one per sample), or white Gaussian noise of a standard
/// deviation, drawn from the scenario's seed (see [`crate::sim::noise`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Exogenous {
    /// Identically zero (the step skips the addition).
    #[default]
    None,
    /// One value per sample.
    Samples(Vec<f64>),
    /// White Gaussian noise of this standard deviation.
    White(f64),
}

impl Exogenous {
    /// Checks the samples (`channels` finite values per sample, row-major) or the level (non-negative,
    /// finite), naming `arg`.
    pub fn check(&self, arg: &str, steps: usize, channels: usize) -> Result<()> {
        match self {
            Exogenous::None => Ok(()),
            Exogenous::Samples(a) => validate::channel_samples(arg, a, steps, channels),
            Exogenous::White(std) => validate::level(arg, *std).map(|_| ()),
        }
    }
}

/// One closed-loop run.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The controller: design model, `H`, `G`, `K`, `φ`.
    pub design: Design,
    /// The true plant ([`Scenario::new`] starts from the design model: an exact model).
    pub plant: Plant,
    /// Delays, actuator limit, divergence bound.
    pub options: Options,
    /// Sampling period (for the `settling_time` metric).
    pub ts: f64,
    /// Desired states `x_d(0) … x_d(N)`, row-major, `n` values a row; needed by `simulate` and sweeps.
    pub xd: Option<Vec<f64>>,
    /// Initial plant state (zeros if `None`).
    pub x0: Option<Vec<f64>>,
    /// Initial estimate (zeros if `None`).
    pub xh0: Option<Vec<f64>>,
    /// Input disturbance `w` (`m` values a sample, row-major).
    pub disturbance: Exogenous,
    /// Measurement noise `v` (`p` values a sample, row-major).
    pub noise: Exogenous,
    /// Seed of the generated noise.
    pub seed: u64,
}

impl Scenario {
    /// The run of `design` on an exact model, with default options, zero initial states, no signals, `Ts = 1`
    /// and no desired states yet.
    pub fn new(design: Design) -> Self {
        let plant = Plant::from(&design);
        Scenario {
            design,
            plant,
            options: Options::default(),
            ts: 1.0,
            xd: None,
            x0: None,
            xh0: None,
            disturbance: Exogenous::None,
            noise: Exogenous::None,
            seed: 0,
        }
    }

    /// The desired states, validated (finite, at least two rows of `n`), and the number of samples `N`.
    ///
    /// # Errors
    /// [`crate::Error::Parameter`] naming `xd` when it is missing; those of [`validate::desired_states`].
    pub fn desired_states(&self) -> Result<(&[f64], usize)> {
        let xd = self
            .xd
            .as_deref()
            .ok_or_else(|| crate::Error::parameter("xd", "the desired states are needed"))?;
        let steps = validate::desired_states(xd, self.design.a.nrows())?;
        Ok((xd, steps))
    }

    /// The initial states `(x0, xh0)` for a plant of order `plant_order`, zeros where not given, checked.
    pub(crate) fn initial_states(&self, plant_order: usize) -> Result<(Vec<f64>, Vec<f64>)> {
        let n = self.design.a.nrows();
        let x0 = self.x0.clone().unwrap_or_else(|| vec![0.0; plant_order]);
        let xh0 = self.xh0.clone().unwrap_or_else(|| vec![0.0; n]);
        validate::slice_len("x0", &x0, plant_order, "the order of the plant")?;
        validate::slice_len("xh0", &xh0, n, "the order of the design model")?;
        Ok((x0, xh0))
    }

    /// Validates the whole run once and computes what the loop needs.
    ///
    /// # Errors
    /// Everything [`Loop::new`] refuses (shapes, finiteness, `φ`, `K`, `G B`, delays, limits), a missing or bad
    /// `xd`, initial states of the wrong order, bad signal samples or levels — each naming its argument.
    pub fn prepare(&self) -> Result<Prepared<'_>> {
        let lp = Loop::new(&self.design, &self.plant, self.options.clone())?;
        let (xd, steps) = self.desired_states()?;
        let (x0, xh0) = self.initial_states(lp.plant_order())?;
        self.disturbance.check("disturbance", steps, lp.inputs())?;
        self.noise.check("noise", steps, lp.outputs())?;
        Ok(Prepared {
            scenario: self,
            lp,
            xd,
            steps,
            x0,
            xh0,
        })
    }
}

impl Default for Scenario {
    /// The scenario of an empty design (every use refuses it until a design is filled in).
    fn default() -> Self {
        Scenario::new(Design::default())
    }
}

/// A validated run: the scenario and the loop's fixed quantities.
#[derive(Clone, Debug)]
pub struct Prepared<'a> {
    pub(crate) scenario: &'a Scenario,
    pub(crate) lp: Loop,
    pub(crate) xd: &'a [f64],
    pub(crate) steps: usize,
    pub(crate) x0: Vec<f64>,
    pub(crate) xh0: Vec<f64>,
}

impl Prepared<'_> {
    /// The number of samples `N`.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The prepared loop.
    pub fn loop_(&self) -> &Loop {
        &self.lp
    }
}
