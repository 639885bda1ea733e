//! hilc-lang: the `.hil` language.
//!
//! Text → syntax tree ([`parse`]) → resolved, dimension-checked model
//! ([`check`]). No I/O: callers hand in file texts and a [`Loader`] for
//! imports and tables; every mistake comes back as a [`diag::Diagnostic`]
//! with a span, and nothing here panics on any input.

pub mod ast;
pub mod diag;
pub mod parse;
pub mod source;
pub mod units;

pub use diag::{Diagnostic, Severity};
pub use source::{FileId, SourceMap, Span};
