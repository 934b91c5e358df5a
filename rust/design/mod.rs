//! Chapter 3: the design of the sliding hyperplane and of the observer.
//!
//! The surface designs (`place_g`, `lqsmc` and their batches) are one path for `m ≥ 1` inputs in [`surface`],
//! with the coordinates as a strategy ([`surface::Route`]): the orthogonal [`regular`] form, or for one input the
//! controller-[`canonical`] form of the appendix routines.

pub mod acker;
pub mod balance;
pub mod c2d;
pub mod canonical;
pub mod equivalent;
pub mod observer;
pub mod place;
pub mod regular;
pub mod riccati;
pub mod surface;

// Chapter 5's research directions.
pub mod eq_penalty;
pub mod freq_shaped;
pub mod ltr;
