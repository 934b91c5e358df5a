//! # obdsmc — observer-based discrete sliding mode control
//!
//! The numerical core of the `obdsmc` Python package, free of Python: `cargo test` and the Rust benches run
//! without an interpreter. The layout follows the thesis *Hyperplane design in observer-based discrete sliding
//! mode control*: [`design`] is its Chapter 3, [`sim`] its Chapter 4. The PyO3 bindings live in `python/` behind the `python` feature.
//!
//! Conventions: `B` is `n x m`, `C` is `p x n`, a surface `G` is `m x n` and an observer gain `H` is `n x p`, for
//! every `m, p ≥ 1` (one channel is the case `m = 1` or `p = 1` of the same functions). State feedback is
//! `u = -K x` (closed loop `A - B K`).

// `!(x < tol)` is deliberate throughout: it is true for NaN, so a NaN measure fails a check instead of passing.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod design;
pub mod eig;
pub mod error;
mod numeric;
pub mod poly;
pub mod rng;
pub mod sim;
pub mod system;
pub mod validate;

#[cfg(test)]
mod testutil;

#[cfg(feature = "python")]
mod python;

pub use analysis::loop_matrix::{law_memory, loop_matrix, loop_matrix_for, loop_matrix_law, Layout, LoopMatrix};
pub use analysis::stability::{
    delay_margin, delay_rhos, delay_rhos_for, delay_rhos_law, stability, stability_for, stability_law, DelayKind, Part,
    Stability,
};
pub use design::acker::acker;
pub use design::c2d::c2d;
pub use design::canonical::{ctrb, CanonicalForm};
pub use design::equivalent::{design_report, equivalent_matrix, sliding_matrix, DesignReport};
pub use design::observer::{kalman_gain, observer_gain};
pub use design::riccati::{dare, dlqr, DareSolution, Lqr};
pub use design::surface::{lqsmc, lqsmc_batch, place_g, place_g_batch, Route, Surface};
pub use error::{Error, Result};
pub use nalgebra::Complex;
pub use sim::kernel::{simd_level, Isa, LANES};
pub use sim::metrics::{trajectory_metrics, Column, Metric, MetricSet, Reference, STEP_THRESHOLD};
pub use sim::reaching::{
    largest_disturbance, reaching_metrics, HighPass, LargestDisturbance, ReachingOptions, ReachingParams, Search,
    DEFAULT_TAIL, REACHING_METRICS,
};
pub use sim::scenario::{Exogenous, Prepared, Scenario};
pub use sim::step::{Loop, Sample, State};
pub use sim::sweep::{Plan, Values};
pub use sim::trajectory::{simulate, Trajectory};
pub use system::{Delays, Design, Law, Options, Plant};
// Chapter 5's research directions.
pub use design::eq_penalty::{lqr_surface, sliding_cost, LqrSurface, SlidingCost};
pub use design::freq_shaped::{augment, frequency_shaped_lqsmc, resonant_filter, FrequencyShaped, WeightingFilter};
pub use design::ltr::{loop_transfer, ltr_observer, LoopTransfer};
