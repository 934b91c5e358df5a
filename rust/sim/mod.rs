//! Chapter 4: the closed loop, sample by sample, one simulation at a time or millions side by side.

pub mod controller;
pub mod kernel;
pub(crate) mod lanes;
pub mod metrics;
pub mod noise;
pub mod predictor;
pub mod reaching;
pub mod scenario;
pub mod step;
pub mod sweep;
pub mod trajectory;

/// A matrix as a row-major vector (for the bindings).
pub fn step_row_major(a: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    step::row_major(a)
}
