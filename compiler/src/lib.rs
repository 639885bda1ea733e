//! hilc-compiler: from a checked `.hil` model to native code.
//!
//! Pipeline: checked model (from `hilc-lang`) → kinematic tree and
//! expression DAG → symbolic derivatives with shared subexpressions →
//! a scheduled tape per stage → Cranelift JIT (or the reference
//! interpreter). Knows nothing of rigs, networks, files or clocks.

pub mod expr;
pub mod interp;
pub mod jit;
pub mod spline;
pub mod tape;
