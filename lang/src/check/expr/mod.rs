//! Expressions: names resolved, types (shape and dimension) inferred, units
//! converted to SI, lowered into the model's arena.
//!
//! Each lowered node also gets flags saying whether it depends on time,
//! coordinates, splines or queries, so that a context that needs a constant
//! (a mass) or a function of time only (a driven coordinate) can say exactly
//! which name broke the rule. Left-leaning operator chains (`a + b + … + z`,
//! the shape the parser gives) are walked iteratively; all other nesting is
//! bounded by [`MAX_DEPTH`].
//!
//! This file holds the contexts, the arena and the dispatch over syntax;
//! each kind of expression is typed and lowered in a file of its own.

mod builtins;
mod calls;
mod components;
mod depends;
mod expect;
mod kind;
mod literals;
mod names;
mod operators;
mod query;
mod spline;

use crate::ast::{Expr, ExprKind, UnaryOp};
use crate::check::{Checker, R, TE};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;

pub(crate) use kind::{Kind, type_is_angle};
pub(crate) use literals::{is_bare_literal, without_parens};

/// Deepest nesting (other than left-leaning operator chains) the checker
/// follows; deeper expressions are reported.
pub const MAX_DEPTH: usize = 200;

pub(crate) const TIME: u8 = 1;
pub(crate) const COORD: u8 = 2;
pub(crate) const SPLINE: u8 = 4;
pub(crate) const QUERY: u8 = 8;

/// A function-local name (argument or `let`).
pub(crate) struct Local {
    pub name: String,
    pub ty: Option<Ty>,
    pub slot: u32,
    /// Declared as an angle (an argument) or computed as one (a `let`).
    pub kind: Kind,
}

/// Where an expression is being checked.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'c> {
    pub locals: &'c [Local],
    /// Inside a `fn`: coordinates and `t` are not visible.
    pub in_fn: bool,
    /// A `param` value: coordinates, `t` and markers are not visible.
    pub in_param: bool,
    /// An `output`: `reaction(…)`, `force(…)`, … are available.
    pub queries: bool,
}

impl Ctx<'static> {
    pub const ITEM: Ctx<'static> = Ctx {
        locals: &[],
        in_fn: false,
        in_param: false,
        queries: false,
    };
    pub const PARAM: Ctx<'static> = Ctx {
        locals: &[],
        in_fn: false,
        in_param: true,
        queries: false,
    };
    pub const FN: Ctx<'static> = Ctx {
        locals: &[],
        in_fn: true,
        in_param: false,
        queries: false,
    };
    pub const OUTPUT: Ctx<'static> = Ctx {
        locals: &[],
        in_fn: false,
        in_param: false,
        queries: true,
    };
}

/// What an expression may depend on.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Allow {
    /// Parameters only.
    Const,
    /// Time and parameters (and splines of them).
    Driven,
    /// Coordinates, time and parameters.
    Dynamic,
}

/// The operands of a node (for flags and searches).
pub(crate) fn operands(ex: &Ex) -> Vec<ExprId> {
    ex.operands()
}

impl<'a> Checker<'a> {
    /// Pushes a node, computing its flags from its operands.
    pub(crate) fn push(&mut self, ex: Ex, ty: Ty, span: Span) -> ExprId {
        let mut f = match &ex {
            Ex::Time => TIME,
            Ex::Coord(_) => COORD,
            Ex::Spline { .. } => SPLINE,
            Ex::Query(_) => QUERY,
            Ex::Call(fid, _) => self.fns.get(fid.index()).map_or(0, |s| s.flags),
            _ => 0,
        };
        for o in operands(&ex) {
            f |= self.flags.get(o.index()).copied().unwrap_or(0);
        }
        let kind = self.node_kind(&ex);
        let id = self.exprs.push(ex, ty, span);
        self.flags.push(f);
        self.kinds.push(kind);
        id
    }

    /// The kind of an expression (see [`Kind`]).
    pub(crate) fn kind(&self, id: ExprId) -> Kind {
        self.kinds.get(id.index()).copied().unwrap_or(Kind::Other)
    }

    /// Overrides the kind the node's operands gave it (a literal with a
    /// unit, a function's local).
    pub(crate) fn set_kind(&mut self, id: ExprId, kind: Kind) {
        if let Some(k) = self.kinds.get_mut(id.index()) {
            *k = kind;
        }
    }

    pub(crate) fn te(&mut self, ex: Ex, ty: Ty, span: Span) -> R {
        let id = self.push(ex, ty, span);
        Some(TE { id, ty })
    }

    pub(crate) fn num(&mut self, v: f64, dim: Dim, span: Span) -> ExprId {
        self.push(Ex::Num(v), Ty::scalar(dim), span)
    }

    pub(crate) fn vec_const(&mut self, v: [f64; 3], dim: Dim, span: Span) -> ExprId {
        let c = v.map(|x| self.num(x, dim, span));
        self.push(Ex::Vec3(c), Ty::vec3(dim), span)
    }

    pub(crate) fn identity(&mut self, span: Span) -> ExprId {
        let c: [ExprId; 9] =
            std::array::from_fn(|k| self.num(if k % 4 == 0 { 1.0 } else { 0.0 }, Dim::NONE, span));
        self.push(Ex::Mat3(c), Ty::mat3(Dim::NONE), span)
    }

    pub(crate) fn lower(&mut self, e: &'a Expr, cx: &Ctx) -> R {
        self.lower_at(e, cx, 0)
    }

    fn too_deep(&mut self, span: Span) -> R {
        if !self.deep_reported {
            self.deep_reported = true;
            self.error(
                Diagnostic::error(codes::TOO_DEEP, span, "expression nested too deeply")
                    .label(format!("more than {MAX_DEPTH} levels deep here"))
                    .hint("split the expression with `let` bindings in a `fn`, or into several `param`s"),
            );
        }
        None
    }

    fn lower_at(&mut self, e: &'a Expr, cx: &Ctx, depth: usize) -> R {
        if depth > MAX_DEPTH {
            return self.too_deep(e.span);
        }
        let d = depth + 1;
        match &e.kind {
            ExprKind::Number { value, unit, .. } => self.number(*value, unit.as_ref(), e.span),
            ExprKind::Bool(b) => self.te(Ex::Bool(*b), Ty::BOOL, e.span),
            ExprKind::Name(id) => self.name(id, cx),
            ExprKind::List { items, unit } => self.list(items, unit.as_ref(), e.span, cx, d),
            ExprKind::Call { func, args, unit } => {
                let r = self.call(func, args, e.span, cx, d);
                match unit {
                    Some(u) => {
                        let kind = Kind::of_unit(u);
                        let u = self.unit(u);
                        self.scale(r, u, kind, e.span)
                    }
                    None => r,
                }
            }
            ExprKind::Field { base, field } => self.field(base, field, e.span, cx, d),
            ExprKind::Unary { op, operand } => {
                let r = self.lower_at(operand, cx, d)?;
                match op {
                    UnaryOp::Neg => {
                        if r.ty.shape == Shape::Bool {
                            self.error(
                                Diagnostic::error(
                                    codes::SHAPE,
                                    operand.span,
                                    "expected a number, found a condition",
                                )
                                .label("cannot negate a condition")
                                .hint("use `not` to negate a condition"),
                            );
                            return None;
                        }
                        if let Ex::Num(v) = self.exprs.get(r.id) {
                            let v = -*v;
                            let kind = self.kind(r.id);
                            let n = self.te(Ex::Num(v), r.ty, e.span)?;
                            self.set_kind(n.id, kind);
                            return Some(n);
                        }
                        self.te(Ex::Neg(r.id), r.ty, e.span)
                    }
                    UnaryOp::Not => {
                        let id = self.expect(Some(r), Ty::BOOL, operand, None)?;
                        self.te(Ex::Not(id), Ty::BOOL, e.span)
                    }
                }
            }
            ExprKind::Binary { .. } => self.binary_chain(e, cx, d),
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                let c = self.lower_at(cond, cx, d);
                let c = self.expect(c, Ty::BOOL, cond, None);
                let a = self.lower_at(then, cx, d);
                let b = self.lower_at(otherwise, cx, d);
                let (c, a, b) = (c?, a?, b?);
                if a.ty != b.ty {
                    let mut diag = self.mismatch(a.ty, b.ty, otherwise).label(format!(
                        "expected {}, like the first branch",
                        a.ty.describe()
                    ));
                    diag = diag.note(then.span, format!("this is {}", a.ty.describe()));
                    self.error(diag);
                    return None;
                }
                if !self.plain_beside_angle(a, then, b, otherwise) {
                    return None;
                }
                self.te(Ex::If(c, a.id, b.id), a.ty, e.span)
            }
            ExprKind::Paren(inner) => self.lower_at(inner, cx, d),
        }
    }
}
