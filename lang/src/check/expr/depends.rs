//! What an expression may depend on (constants, time, coordinates), with
//! the name that breaks the rule.

use super::{Allow, COORD, QUERY, SPLINE, TIME, operands};
use crate::check::Checker;
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::source::Span;

impl<'a> Checker<'a> {
    /// Reports an expression that depends on more than `allow` permits.
    pub(crate) fn require(&mut self, id: ExprId, allow: Allow, what: &str) -> bool {
        let bad = match allow {
            Allow::Const => TIME | COORD | SPLINE | QUERY,
            Allow::Driven => COORD | QUERY,
            Allow::Dynamic => QUERY,
        };
        let f = self.flags.get(id.index()).copied().unwrap_or(0) & bad;
        if f == 0 {
            return true;
        }
        let (wspan, desc) = self.witness(id, f);
        let mut d = match allow {
            Allow::Const => Diagnostic::error(
                codes::NOT_CONSTANT,
                self.exprs.span(id),
                format!("{what} must be constant, found an expression of {desc}"),
            )
            .label("not constant")
            .hint("a constant may use numbers, parameters and functions of them"),
            Allow::Driven => Diagnostic::error(
                codes::NOT_CONSTANT,
                self.exprs.span(id),
                format!("{what} may depend only on `t` and parameters, found {desc}"),
            )
            .label("depends on the model's state")
            .hint("use `by EXPR` for an amount that depends on coordinates"),
            Allow::Dynamic => Diagnostic::error(
                codes::NOT_CONSTANT,
                self.exprs.span(id),
                format!("{what} cannot use {desc}"),
            )
            .label("only an `output` can use this"),
        };
        if wspan != self.exprs.span(id) {
            d = d.note(wspan, format!("{desc} used here"));
        }
        self.error(d);
        false
    }

    pub(crate) fn require_const(&mut self, id: ExprId, what: &str) -> bool {
        self.require(id, Allow::Const, what)
    }

    /// The span and description of a node under `id` with one of `flags`.
    fn witness(&self, mut id: ExprId, flags: u8) -> (Span, String) {
        loop {
            match self.exprs.get(id) {
                Ex::Time => return (self.exprs.span(id), "the time `t`".to_string()),
                Ex::Coord(c) => {
                    let name = self
                        .coords
                        .get(c.index())
                        .map(|s| s.name.name.as_str())
                        .unwrap_or("?");
                    return (self.exprs.span(id), format!("the coordinate `{name}`"));
                }
                Ex::Spline { .. } => return (self.exprs.span(id), "a spline".to_string()),
                Ex::Query(_) => {
                    return (self.exprs.span(id), "a query of the simulation".to_string());
                }
                ex => {
                    let next = operands(ex)
                        .into_iter()
                        .find(|o| self.flags.get(o.index()).copied().unwrap_or(0) & flags != 0);
                    match next {
                        Some(n) if n != id => id = n,
                        // A call whose function body uses a spline.
                        _ => {
                            return (
                                self.exprs.span(id),
                                "a spline (inside a function)".to_string(),
                            );
                        }
                    }
                }
            }
        }
    }
}
