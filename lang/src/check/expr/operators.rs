//! Unary and binary operators: the shapes and dimensions they combine, and
//! powers.

use super::Ctx;
use super::literals::{int_literal, is_bare_literal};
use crate::ast::{BinOp, Expr, ExprKind};
use crate::check::{Checker, R};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;

pub(super) fn shape_word(s: Shape) -> &'static str {
    match s {
        Shape::Scalar => "a scalar",
        Shape::Vec3 => "a 3-vector",
        Shape::Mat3 => "a 3×3 matrix",
        Shape::Bool => "a condition",
    }
}

impl<'a> Checker<'a> {
    /// `a op b op c …` as the parser nests it (leaning left), iteratively.
    pub(super) fn binary_chain(&mut self, e: &'a Expr, cx: &Ctx, d: usize) -> R {
        let mut spine: Vec<&'a Expr> = Vec::new();
        let mut cur = e;
        while let ExprKind::Binary { lhs, .. } = &cur.kind {
            spine.push(cur);
            cur = lhs;
        }
        let mut acc = self.lower_at(cur, cx, d);
        for node in spine.into_iter().rev() {
            let ExprKind::Binary { op, lhs, rhs } = &node.kind else {
                continue;
            };
            acc = self.binary(*op, acc, lhs, rhs, node.span, cx, d);
        }
        acc
    }

    #[allow(clippy::too_many_arguments)]
    fn binary(
        &mut self,
        op: BinOp,
        l: R,
        lhs: &'a Expr,
        rhs: &'a Expr,
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        if op == BinOp::Pow {
            return self.power(l, lhs, rhs, span, cx, d);
        }
        let r = self.lower_at(rhs, cx, d);
        let (l, r) = (l?, r?);
        let num = |t: Ty| t.shape != Shape::Bool;
        let sym = op.symbol();
        match op {
            BinOp::Add | BinOp::Sub | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
                let comparison = !matches!(op, BinOp::Add | BinOp::Sub);
                for (t, at) in [(l.ty, lhs), (r.ty, rhs)] {
                    if !num(t) || (comparison && t.shape != Shape::Scalar) {
                        self.error(
                            Diagnostic::error(
                                codes::SHAPE,
                                at.span,
                                format!(
                                    "expected {}, found {}",
                                    if comparison { "a scalar" } else { "a number" },
                                    t.describe()
                                ),
                            )
                            .label(format!(
                                "`{sym}` needs {}",
                                if comparison { "scalars" } else { "numbers" }
                            )),
                        );
                        return None;
                    }
                }
                if l.ty != r.ty {
                    // Blame the side that is a bare literal, if one is.
                    let (want, got, at, other) = if is_bare_literal(lhs) && !is_bare_literal(rhs) {
                        (r.ty, l.ty, lhs, rhs)
                    } else {
                        (l.ty, r.ty, rhs, lhs)
                    };
                    let side = if std::ptr::eq(at, rhs) {
                        "the left-hand side"
                    } else {
                        "the right-hand side"
                    };
                    let diag = self
                        .mismatch(want, got, at)
                        .label(format!(
                            "expected {}, like {side}",
                            if want.shape == Shape::Scalar {
                                want.dim.name()
                            } else {
                                want.describe()
                            }
                        ))
                        .note(
                            other.span,
                            format!(
                                "this is {}",
                                if want.shape == Shape::Scalar {
                                    want.dim.name()
                                } else {
                                    want.describe()
                                }
                            ),
                        );
                    self.error(diag);
                    return None;
                }
                if !self.plain_beside_angle(l, lhs, r, rhs) {
                    return None;
                }
                let ty = if comparison { Ty::BOOL } else { l.ty };
                self.te(Ex::Bin(op, l.id, r.id), ty, span)
            }
            BinOp::Mul => {
                use Shape::*;
                let shape = match (l.ty.shape, r.ty.shape) {
                    (Scalar, s) | (s, Scalar) if s != Bool => Some(s),
                    (Mat3, Vec3) => Some(Vec3),
                    (Mat3, Mat3) => Some(Mat3),
                    _ => None,
                };
                let Some(shape) = shape else {
                    let mut diag = Diagnostic::error(
                        codes::SHAPE,
                        span,
                        format!(
                            "cannot multiply {} by {}",
                            shape_word(l.ty.shape),
                            shape_word(r.ty.shape)
                        ),
                    )
                    .label("no such product");
                    diag = match (l.ty.shape, r.ty.shape) {
                        (Vec3, Vec3) => diag.hint("use `dot(a, b)` for the scalar product or `cross(a, b)` for the vector product"),
                        (Vec3, Mat3) => diag.hint("a matrix applies to a vector from the left: `R * v`"),
                        _ => diag,
                    };
                    self.error(diag);
                    return None;
                };
                self.te(
                    Ex::Bin(BinOp::Mul, l.id, r.id),
                    Ty {
                        shape,
                        dim: l.ty.dim.mul(r.ty.dim),
                    },
                    span,
                )
            }
            BinOp::Div => {
                if r.ty.shape != Shape::Scalar || !num(l.ty) {
                    let diag = Diagnostic::error(
                        codes::SHAPE,
                        span,
                        format!(
                            "cannot divide {} by {}",
                            shape_word(l.ty.shape),
                            shape_word(r.ty.shape)
                        ),
                    )
                    .label("the divisor must be a scalar");
                    self.error(diag);
                    return None;
                }
                self.te(
                    Ex::Bin(BinOp::Div, l.id, r.id),
                    Ty {
                        shape: l.ty.shape,
                        dim: l.ty.dim.div(r.ty.dim),
                    },
                    span,
                )
            }
            BinOp::Eq | BinOp::Ne => {
                let ok = l.ty == r.ty && matches!(l.ty.shape, Shape::Scalar | Shape::Bool);
                if !ok {
                    let diag = self.mismatch(l.ty, r.ty, rhs).label(format!(
                        "`{sym}` compares two scalars of one dimension, or two conditions"
                    ));
                    self.error(diag);
                    return None;
                }
                if !self.plain_beside_angle(l, lhs, r, rhs) {
                    return None;
                }
                self.te(Ex::Bin(op, l.id, r.id), Ty::BOOL, span)
            }
            BinOp::And | BinOp::Or => {
                let a = self.expect(Some(l), Ty::BOOL, lhs, None);
                let b = self.expect(Some(r), Ty::BOOL, rhs, None);
                let (a, b) = (a?, b?);
                self.te(Ex::Bin(op, a, b), Ty::BOOL, span)
            }
            BinOp::Pow => None,
        }
    }

    fn power(&mut self, l: R, lhs: &'a Expr, rhs: &'a Expr, span: Span, cx: &Ctx, d: usize) -> R {
        let n = int_literal(rhs);
        let r = if n.is_none() {
            self.lower_at(rhs, cx, d)
        } else {
            None
        };
        let l = l?;
        if l.ty.shape != Shape::Scalar {
            self.error(
                Diagnostic::error(
                    codes::SHAPE,
                    lhs.span,
                    format!("expected a scalar, found {}", l.ty.describe()),
                )
                .label("`^` raises scalars to a power"),
            );
            return None;
        }
        if let Some(n) = n {
            let Some(dim) = l.ty.dim.pow(n) else {
                self.error(
                    Diagnostic::error(
                        codes::DIMENSION,
                        rhs.span,
                        "exponent too large for a dimensioned base",
                    )
                    .label("too large"),
                );
                return None;
            };
            return self.te(Ex::PowI(l.id, n), Ty::scalar(dim), span);
        }
        let r = r?;
        if !l.ty.dim.is_none() {
            self.error(
                Diagnostic::error(codes::DIMENSION, rhs.span, format!("expected an integer literal, found an expression: the base is {}", l.ty.dim.name()))
                    .label("a dimensioned base needs a whole-number exponent written out")
                    .note(lhs.span, format!("this is {}", l.ty.dim.name()))
                    .hint("write the exponent as a number (`x^2`, `x^-1`), or make the base dimensionless"),
            );
            return None;
        }
        let e = self.expect(Some(r), Ty::scalar(Dim::NONE), rhs, Some("an exponent"))?;
        self.te(Ex::Bin(BinOp::Pow, l.id, e), Ty::scalar(Dim::NONE), span)
    }
}
