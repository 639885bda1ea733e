//! hilc-compiler: from a checked `.hil` model to native code.
//!
//! Pipeline: checked model (from `hilc-lang`) → [`lower`] (expressions into
//! the hash-consed [`expr::Graph`], parameters as inputs, functions and
//! driven coordinates inlined) → [`kinematics`] (poses, Jacobians, ā, ᾱ),
//! [`dynamics`] (M, τc, τg), [`loops`] (g, G, η̄) and [`paths`] (muscle and
//! ligament lengths, moment arms, ligament forces), derived symbolically
//! with shared subexpressions → [`tape::schedule`] into one tape per
//! [`Stage`] over a flat buffer described by [`Layout`] → Cranelift
//! ([`jit`]) or the reference [`interp`]reter. Knows nothing of rigs,
//! networks, files or clocks.
//!
//! Entry point: [`compile`] → [`CompiledModel`]; per run:
//! [`CompiledModel::new_data`] → setters on [`Data`] →
//! [`CompiledModel::run`] → readers ([`CompiledModel::mass_matrix`], …).

pub mod compiled;
pub mod derivative;
pub mod dynamics;
pub mod error;
pub mod expr;
pub mod geometry;
pub mod interp;
pub mod jit;
pub mod kinematics;
pub mod layout;
pub mod loops;
pub mod lower;
pub mod paths;
pub mod spline;
pub mod tape;

pub use compiled::{
    BodyKinematics, CompileStats, CompiledModel, Data, DataError, Engine, LigamentState, MusclePath, Names, Stage,
    compile,
};
pub use error::CompileError;
pub use layout::{BodySlots, Layout, LigamentSlots, LoopRows, MuscleSlots, ParamSlots, SlotRange};

#[cfg(test)]
mod compiled_tests;
#[cfg(test)]
mod testmodel;
