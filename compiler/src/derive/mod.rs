//! Symbolic derivation on the DAG: the model lowered into it, then the
//! kinematics, dynamics, loops, paths, contacts, reactions, outputs and
//! force Jacobians built from it.

pub mod contacts;
pub mod derivative;
pub mod dynamics;
pub mod force_jacobians;
pub mod geometry;
pub mod joint_reactions;
pub mod kinematics;
pub mod loops;
pub mod lower;
pub mod outputs;
pub mod paths;
pub mod reactions;
