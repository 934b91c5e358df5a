//! Reproducible white Gaussian noise for disturbances and measurement noise.
//!
//! The generator is the project's one, [`crate::rng::Gaussian`] (SplitMix64 and Box–Muller). Each signal
//! derives its own stream from `(seed, stream)`, so the disturbance and the measurement noise of one simulation are independent and a
//! sweep point's noise does not depend on how the sweep is split into chunks.

pub use crate::rng::Gaussian;

/// Stream numbers of the signals of one simulation.
pub const DISTURBANCE_STREAM: u64 = 1;
/// Stream number of the measurement noise.
pub const NOISE_STREAM: u64 = 2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_reproducibility() {
        let mut g = Gaussian::new(42, DISTURBANCE_STREAM);
        let xs: Vec<f64> = (0..200_000).map(|_| g.next()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
        let mut h = Gaussian::new(42, DISTURBANCE_STREAM);
        assert_eq!(h.next(), xs[0]);
        let mut other = Gaussian::new(42, NOISE_STREAM);
        assert_ne!(other.next(), xs[0]);
    }
}
