//! The intermediate representation: the hash-consed expression DAG, the
//! straight-line tapes scheduled from it, and the layout of the data
//! buffer they read and write.

pub mod expr;
pub(crate) mod layout;
pub mod tape;
