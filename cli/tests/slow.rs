//! The slow tier of this crate's integration tests (wall-clock runs against rigs across UDP, runs recorded in real time, the tutorial's rig step, and the large fuzz run of the binary): one
//! binary, built and run with `--features slow-tests` (the README's test
//! command passes `--all-features`); `cargo test --workspace` leaves it out.

mod mutations;
mod recording_paced;
mod recording_support;
mod rig_faults;
mod rig_protocol;
mod tutorial_rig;
mod tutorial_steps;
