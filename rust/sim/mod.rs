//! Chapter 4: the closed loop, sample by sample.

pub mod noise;
pub mod step;
pub mod trajectory;
