//! An expression checked against the type (shape and dimension) due, with
//! a mismatch diagnostic that proposes the fix.

use super::literals::{is_bare_literal, literal_unit, without_parens};
use crate::ast::Expr;
use crate::check::{Checker, R};
use crate::diag::{Diagnostic, codes};
use crate::model::*;

impl<'a> Checker<'a> {
    /// A diagnostic for "expected `want`, found `got`" at `at`, with a unit
    /// hint where a bare literal is given a dimension.
    pub(crate) fn mismatch(&self, want: Ty, got: Ty, at: &Expr) -> Diagnostic {
        if want.shape != got.shape {
            let mut d = Diagnostic::error(
                codes::SHAPE,
                at.span,
                format!("expected {}, found {}", want.describe(), got.describe()),
            );
            if want.shape == Shape::Vec3 && got.shape == Shape::Scalar {
                d = d.hint("write a vector as `[x, y, z] UNIT`");
            }
            return d;
        }
        let mut d = Diagnostic::error(
            codes::DIMENSION,
            at.span,
            format!("expected {}, found {}", want.dim.name(), got.dim.name()),
        );
        if got.dim.is_none() && !want.dim.is_none() && is_bare_literal(at) {
            d = d.hint(format!(
                "did you mean `{} {}`?",
                without_parens(self.text(at.span).trim()),
                want.dim.si_unit()
            ));
        } else if let Some(u) = literal_unit(at) {
            let shown = self.text(u.span);
            let of = if got.dim.is_none() {
                "angle (dimensionless)".to_string()
            } else {
                got.dim.name()
            };
            d = d.hint(if want.dim.is_none() {
                format!("`{shown}` is a unit of {of}; an angle takes `deg` or `rad`, a plain number no unit")
            } else {
                format!("`{shown}` is a unit of {of}; {} is measured in `{}`", want.dim.name(), want.dim.si_unit())
            });
        }
        d
    }

    /// Checks `r` against `want`; reports a mismatch (label: "expected …").
    pub(crate) fn expect(
        &mut self,
        r: R,
        want: Ty,
        at: &Expr,
        what: Option<&str>,
    ) -> Option<ExprId> {
        let label = match what {
            Some(w) => format!(
                "expected {} for {w}",
                if want.shape == Shape::Scalar {
                    want.dim.name()
                } else {
                    want.describe()
                }
            ),
            None => format!(
                "expected {}",
                if want.shape == Shape::Scalar {
                    want.dim.name()
                } else {
                    want.describe()
                }
            ),
        };
        self.expect_labelled(r, want, at, label)
    }

    pub(crate) fn expect_labelled(
        &mut self,
        r: R,
        want: Ty,
        at: &Expr,
        label: String,
    ) -> Option<ExprId> {
        let r = r?;
        if r.ty == want {
            return Some(r.id);
        }
        let d = self.mismatch(want, r.ty, at).label(label);
        self.error(d);
        None
    }
}
