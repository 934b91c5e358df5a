//! Beyond the thesis (its Chapter 5): exact local stability of the delayed, mismatched loop.

pub mod band;
pub mod loop_matrix;
pub mod margin;
pub mod robust;
pub mod stability;
