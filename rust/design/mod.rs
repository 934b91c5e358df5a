//! Chapter 3: the design of the sliding hyperplane and of the observer.

pub mod acker;
pub mod balance;
pub mod batch;
pub mod c2d;
pub mod canonical;
pub mod equivalent;
pub mod observer;
pub mod riccati;
pub mod surface;

// Chapter 5's research directions (issue 12; single input).
pub mod eq_penalty;
pub mod freq_shaped;
pub mod ltr;
// The orthogonal regular form, robust placement, and the designs for m ≥ 1 on them.
pub mod multi;
pub mod place;
pub mod regular;
