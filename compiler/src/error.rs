//! Why a checked model could not be compiled.
//!
//! Guarantee: [`crate::compile`] reports every failure as a
//! [`CompileError`] and never panics on a model the checker accepted. Each
//! error carries the span of the model element concerned, so the CLI can
//! render it like a diagnostic.

use crate::backend::jit::JitError;
use crate::spline::SplineError;
use hilc_lang::Span;
use std::fmt;

/// A compilation failure.
#[derive(Debug)]
pub enum CompileError {
    /// The model uses a construct the compiler does not implement yet.
    Unsupported { what: String, span: Span },
    /// A table column cannot be made into a spline.
    Table {
        table: String,
        column: String,
        reason: SplineError,
        span: Span,
    },
    /// The model breaks an invariant the checker promises (a shape that
    /// does not fit, a function called with the wrong number of
    /// arguments, a cyclic definition, …). Reported instead of panicking;
    /// it points to a checker bug.
    Malformed { what: String, span: Span },
    /// Cranelift failed.
    Jit(JitError),
}

impl CompileError {
    /// Where in the model the problem is (`Span::default()` for JIT errors).
    pub fn span(&self) -> Span {
        match self {
            CompileError::Unsupported { span, .. }
            | CompileError::Table { span, .. }
            | CompileError::Malformed { span, .. } => *span,
            CompileError::Jit(_) => Span::default(),
        }
    }

    pub(crate) fn unsupported(what: impl Into<String>, span: Span) -> CompileError {
        CompileError::Unsupported {
            what: what.into(),
            span,
        }
    }

    pub(crate) fn malformed(what: impl Into<String>, span: Span) -> CompileError {
        CompileError::Malformed {
            what: what.into(),
            span,
        }
    }
}

impl fmt::Display for CompileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CompileError::Unsupported { what, .. } => {
                write!(f, "not supported by the compiler yet: {what}")
            }
            CompileError::Table {
                table,
                column,
                reason,
                ..
            } => write!(
                f,
                "column `{column}` of table `{table}` cannot be interpolated: {reason}"
            ),
            CompileError::Malformed { what, .. } => {
                write!(
                    f,
                    "internal error: the checked model is inconsistent: {what}"
                )
            }
            CompileError::Jit(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for CompileError {}

impl From<JitError> for CompileError {
    fn from(e: JitError) -> CompileError {
        CompileError::Jit(e)
    }
}
