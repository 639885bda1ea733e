//! Static optimisation (docs/theory.md §6.2–§6.4,
//! seed §3.3.2): the two quadratic programs an
//! inverse-dynamics run solves every step.
//!
//! - [`loop_redundancy`]: stage 1 (3.12–3.13), the split of the generalised
//!   force between muscle torques τm and loop-closure multipliers λc; closed
//!   form on one Cholesky factor.
//! - [`muscle`]: stage 2 (3.14–3.16), the muscle-recruitment problem
//!   `min aᵀ O a` s.t. `R a = τm`, `0 ≤ a ≤ 1`, its infeasibility fallback
//!   (reserve actuators), the solution record and the KKT residual shared by
//!   both stage-2 solvers.
//! - [`active_set`]: the real-time stage-2 solver (a warm-started
//!   primal–dual active-set method, Newton on the dual).
//! - `reference` (feature `reference-qp`, which the tests and benches
//!   enable): stage 2 through Clarabel's interior-point method, the
//!   reference the real-time solver is tested against; allocates.
//!
//! Guarantees: [`LoopRedundancy::solve`] and [`ActiveSetSolver::solve`]
//! allocate nothing (all buffers are sized at construction); every stage-2
//! outcome has a [`MuscleStatus`] — an infeasible step is flagged and
//! carries its reserve torques, never silently wrong activations.

pub mod active_set;
pub mod loop_redundancy;
pub mod muscle;
#[cfg(feature = "reference-qp")]
pub mod reference;

pub use active_set::{ActiveSetSettings, ActiveSetSolver};
pub use loop_redundancy::LoopRedundancy;
pub use muscle::{KktResidual, MuscleModel, MuscleSolution, MuscleStatus, kkt_residual};
#[cfg(feature = "reference-qp")]
pub use reference::ClarabelReference;

/// A weight vector or dimension handed to a constructor is unusable.
#[derive(Clone, Debug, PartialEq)]
pub enum SetupError {
    /// A weight vector has `found` entries where `expected` are needed.
    Length { expected: usize, found: usize },
    /// Weight `index` is `value`, not a finite positive number.
    NotPositive { index: usize, value: f64 },
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::Length { expected, found } => {
                write!(f, "expected {expected} weights, found {found}")
            }
            SetupError::NotPositive { index, value } => {
                write!(
                    f,
                    "expected a finite positive weight, found {value} at index {index}"
                )
            }
        }
    }
}

impl std::error::Error for SetupError {}

/// Checks that `weights` has `expected` finite positive entries.
fn check_weights(weights: &[f64], expected: usize) -> Result<(), SetupError> {
    if weights.len() != expected {
        return Err(SetupError::Length {
            expected,
            found: weights.len(),
        });
    }
    match weights.iter().position(|w| !(*w > 0.0 && w.is_finite())) {
        Some(index) => Err(SetupError::NotPositive {
            index,
            value: weights[index],
        }),
        None => Ok(()),
    }
}
