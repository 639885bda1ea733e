//! Forward dynamics and the run of a `forward for …` scenario.
//!
//! - `dynamics.rs`: the accelerations at one state ([`ForwardDynamics`]),
//!   loops included, and which engine evaluates the model ([`Evaluator`]);
//! - `projection.rs`: the state projected back onto the loop constraints
//!   after a step ([`Projection`]);
//! - `run.rs`: the fixed-step loop ([`run_forward`], [`run_forward_coupled`]);
//! - `topics.rs`: what it records, with the topics' ids ([`topics`]).

mod dynamics;
mod projection;
mod run;
mod topics;

pub use dynamics::{Baumgarte, DynamicsError, Evaluator, ForwardDynamics, RATE_BOUND, STATE_BOUND};
pub use projection::Projection;
pub use run::{ForwardRun, run_forward, run_forward_coupled};
pub use topics::{ForwardTopics, topics};
