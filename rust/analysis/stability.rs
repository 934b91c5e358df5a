//! Spectral radius of the boundary-layer loop, the part of the loop its dominant mode belongs to, and the
//! delay margin.

use nalgebra::Complex;

use crate::analysis::loop_matrix::{loop_matrix, MAX_LOOP_DELAY};
use crate::design::equivalent::equivalent_matrix;
use crate::eig;
use crate::error::{Error, Result};
use crate::sim::step::{Design, Plant};

/// Which part of the loop a mode belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// An eigenvalue of `A_eq` (3.12): the tracking error inside the layer.
    Aeq,
    /// An eigenvalue of `A - HC`: the estimation error (3.7).
    Observer,
    /// Neither: created or moved by the delay lines or the model/plant mismatch.
    Delay,
}

impl Part {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Part::Aeq => "A_eq",
            Part::Observer => "observer",
            Part::Delay => "delay/mismatch",
        }
    }
}

/// The spectrum of the loop matrix and what dominates it.
#[derive(Clone, Debug)]
pub struct Stability {
    /// Eigenvalues of `M`, sorted by decreasing modulus.
    pub eigenvalues: Vec<Complex<f64>>,
    /// `ρ(M)`.
    pub rho: f64,
    /// The eigenvalue of largest modulus.
    pub dominant: Complex<f64>,
    /// The part it belongs to: the nominal spectrum part (`A_eq` or observer) whose eigenvalue it coincides
    /// with to `1e-6` relative, else [`Part::Delay`]. With neither delay nor mismatch every mode is nominal.
    pub dominant_part: Part,
    /// Distance from the dominant eigenvalue to the nearest nominal eigenvalue.
    pub nominal_distance: f64,
}

/// Tolerance (relative to `max(1, |λ|)`) for a mode to count as a nominal `A_eq` or observer mode.
pub const NOMINAL_TOL: f64 = 1e-6;

/// Eigenvalues, ρ and the dominant part of the loop with the given delays.
pub fn stability(d: &Design, p: &Plant, observer_delay: usize, input_delay: usize) -> Result<Stability> {
    let lm = loop_matrix(d, p, observer_delay, input_delay)?;
    let mut ev = eig::eigenvalues(&lm.m)?;
    ev.sort_by(|a, b| {
        b.norm()
            .total_cmp(&a.norm())
            .then(a.re.total_cmp(&b.re))
            .then(a.im.total_cmp(&b.im))
    });
    let dominant = ev[0];
    let gamma = 1.0 - d.k / d.phi;
    let aeq = eig::eigenvalues(&equivalent_matrix(&d.a, &d.b, &d.g, gamma)?)?;
    let obs = eig::eigenvalues(&(&d.a - &d.h * d.c.transpose()))?;
    let nearest = |set: &[Complex<f64>]| set.iter().map(|z| (z - dominant).norm()).fold(f64::INFINITY, f64::min);
    let (da, dobs) = (nearest(&aeq), nearest(&obs));
    let tol = NOMINAL_TOL * dominant.norm().max(1.0);
    let dominant_part = if da <= tol && da <= dobs {
        Part::Aeq
    } else if dobs <= tol {
        Part::Observer
    } else {
        Part::Delay
    };
    Ok(Stability {
        rho: dominant.norm(),
        eigenvalues: ev,
        dominant,
        dominant_part,
        nominal_distance: da.min(dobs),
    })
}

/// Which delay [`delay_rhos`] varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelayKind {
    /// Observer-input delay `d`.
    Observer,
    /// Plant-input delay `d_in`.
    Input,
}

/// `ρ(M)` for the varied delay `0, 1, …, max_delay` (the other held at `other`).
pub fn delay_rhos(d: &Design, p: &Plant, kind: DelayKind, max_delay: usize, other: usize) -> Result<Vec<f64>> {
    if max_delay > MAX_LOOP_DELAY {
        return Err(Error::parameter(
            "max_delay",
            format!("must be at most {MAX_LOOP_DELAY} samples, got {max_delay}"),
        ));
    }
    if other > MAX_LOOP_DELAY {
        return Err(Error::parameter(
            "other_delay",
            format!("must be at most {MAX_LOOP_DELAY} samples, got {other}"),
        ));
    }
    (0..=max_delay)
        .map(|j| {
            let (od, id) = match kind {
                DelayKind::Observer => (j, other),
                DelayKind::Input => (other, j),
            };
            eig::spectral_radius(&loop_matrix(d, p, od, id)?.m)
        })
        .collect()
}

/// The delay margin: the largest `j` such that the loop is stable for every delay `0..=j`, or `None` when it
/// is unstable already without it.
pub fn delay_margin(rhos: &[f64]) -> Option<usize> {
    let first_unstable = rhos.iter().position(|r| !(*r < 1.0)).unwrap_or(rhos.len());
    first_unstable.checked_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn margin_counts_the_stable_prefix() {
        assert_eq!(delay_margin(&[0.9, 0.95, 1.01, 0.9]), Some(1));
        assert_eq!(delay_margin(&[1.2]), None);
        assert_eq!(delay_margin(&[0.5, 0.6]), Some(1));
    }

    #[test]
    fn nominal_loop_is_labelled_by_its_parts() {
        // Scalar plant: A_eq = γ, observer eigenvalue a - h c.
        let d = Design {
            a: DMatrix::from_element(1, 1, 0.9),
            b: DVector::from_element(1, 1.0),
            c: DVector::from_element(1, 1.0),
            h: DVector::from_element(1, 0.1), // observer pole 0.8
            g: DVector::from_element(1, 1.0),
            k: 0.5,
            phi: 1.0, // γ = 0.5
        };
        let p = Plant {
            a: d.a.clone(),
            b: d.b.clone(),
            c: d.c.clone(),
        };
        let s = stability(&d, &p, 0, 0).unwrap();
        assert!((s.rho - 0.8).abs() < 1e-12);
        assert_eq!(s.dominant_part, Part::Observer);
        let slow_obs = Design {
            h: DVector::from_element(1, 0.6),
            ..d.clone()
        }; // observer pole 0.3
        assert_eq!(stability(&slow_obs, &p, 0, 0).unwrap().dominant_part, Part::Aeq);
        let delayed = stability(&d, &p, 3, 0).unwrap();
        assert_eq!(delayed.eigenvalues.len(), 2 + 3 + 3);
    }
}
