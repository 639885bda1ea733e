//! Independent numeric references for the test suite.
//!
//! `reference` is a textbook rigid-multibody oracle (frames, Jacobians,
//! RNEA, CRBA, random trees and their `.hil` text); `rng` is the seeded
//! generator behind every random test case and bench of the workspace;
//! `mutate` the random edits of `.hil` text the never-crash tests feed the
//! front end and the binary; `udp_proxy` the fault-injecting proxy of the
//! rig protocol's tests; `alloc` the counting allocator of the
//! allocation-free tests.
//!
//! Its only library dependency is nalgebra, so every crate of the
//! workspace can take it as a dev-dependency.

pub mod alloc;
pub mod mutate;
pub mod reference;
pub mod rng;
pub mod udp_proxy;

use std::path::{Path, PathBuf};

/// The shipped models, `models/*.hil`, in name order.
pub fn shipped_models() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut models: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    models.sort();
    assert!(
        models.len() >= 9,
        "expected the shipped models in {}",
        dir.display()
    );
    models
}
