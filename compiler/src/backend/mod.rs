//! The two evaluators of a scheduled program: Cranelift native code and
//! the reference interpreter, bit for bit alike.

pub mod interp;
pub mod jit;
