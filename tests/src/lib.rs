//! Independent numeric references for the test suite.
//!
//! `reference` is a textbook rigid-multibody oracle (frames, Jacobians,
//! RNEA, CRBA, random trees and their `.hil` text); `rng` is the tiny
//! deterministic generator behind the random test cases; `alloc` the
//! counting allocator of the allocation-free tests.

pub mod alloc;
pub mod reference;
pub mod rng;
