//! hilc-runtime: the fixed-step loop over a compiled model.
//!
//! - [`forward`]: accelerations from the equations of motion, loops included.
//! - [`integrate`]: fixed-step integrators over the forward dynamics.
//! - [`linalg`]: small allocation-free dense solves.

pub mod forward;
pub mod integrate;
pub mod linalg;
