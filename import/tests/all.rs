//! The integration tests of hilc-import, one binary.

mod diagnostics;
mod mutations;
mod opensim_reference;
mod shared_models;
mod support;
