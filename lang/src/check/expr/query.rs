//! Queries of the kinematics (`position`, `velocity`, …) and points given
//! in a frame.

use super::Ctx;
use crate::ast::{self, Expr, ExprKind, Ident};
use crate::check::{Checker, R, Sym};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;

impl<'a> Checker<'a> {
    pub(super) fn query(
        &mut self,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let name = func.name.as_str();
        let want = if name == "position" { 2 } else { 1 };
        if args.len() != want || args.iter().any(|a| a.name.is_some()) {
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!(
                        "`{name}` takes {want} argument{}, found {}",
                        if want == 1 { "" } else { "s" },
                        args.len()
                    ),
                )
                .label(match name {
                    "position" => "expected `position(BODY, [x, y, z] m)`",
                    "reaction" | "reaction_moment" => "expected the name of a joint, or `ground`",
                    "activation" => "expected the name of a muscle",
                    _ => "expected the name of a muscle or ligament",
                }),
            );
            return None;
        }
        let ExprKind::Name(target) = &args[0].value.kind else {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    args[0].value.span,
                    "expected a name, found an expression".to_string(),
                )
                .label(format!("`{name}` takes a name")),
            );
            return None;
        };
        let q = match name {
            "reaction" | "reaction_moment" if target.name == "ground" => {
                if name == "reaction" {
                    (Query::GroundReactionForce, Ty::vec3(Dim::FORCE))
                } else {
                    (Query::GroundReactionMoment, Ty::vec3(Dim::TORQUE))
                }
            }
            "reaction" | "reaction_moment" => {
                let j = self.lookup_kind(target, "joint", |s| {
                    if let Sym::Joint(j) = s { Some(j) } else { None }
                })?;
                if name == "reaction" {
                    (Query::ReactionForce(j), Ty::vec3(Dim::FORCE))
                } else {
                    (Query::ReactionMoment(j), Ty::vec3(Dim::TORQUE))
                }
            }
            "activation" => {
                let m = self.lookup_kind(target, "muscle", |s| {
                    if let Sym::Muscle(m) = s {
                        Some(m)
                    } else {
                        None
                    }
                })?;
                (Query::Activation(m), Ty::scalar(Dim::NONE))
            }
            "force" | "length" => {
                let kind = if name == "force" {
                    "muscle, ligament or contact"
                } else {
                    "muscle or ligament"
                };
                let force = name == "force";
                let q = self.lookup_kind(target, kind, |s| match s {
                    Sym::Muscle(m) => Some(if force {
                        Query::MuscleForce(m)
                    } else {
                        Query::MuscleLength(m)
                    }),
                    Sym::Ligament(l) => Some(if force {
                        Query::LigamentForce(l)
                    } else {
                        Query::LigamentLength(l)
                    }),
                    Sym::Contact(c) if force => Some(Query::ContactForce(c)),
                    _ => None,
                })?;
                (q, Ty::scalar(if force { Dim::FORCE } else { Dim::LENGTH }))
            }
            _ => {
                let frame = self.frame(target)?;
                let v = &args[1].value;
                let loc = self.point_in(frame, v, cx, d)?;
                (Query::Position(frame, loc), Ty::vec3(Dim::LENGTH))
            }
        };
        self.te(Ex::Query(q.0), q.1, span)
    }

    /// A point given in `frame`: a length3 expression, or a marker that must
    /// belong to `frame`'s body.
    pub(crate) fn point_in(
        &mut self,
        frame: FrameRef,
        e: &'a Expr,
        cx: &Ctx,
        d: usize,
    ) -> Option<ExprId> {
        if let ExprKind::Field { base, field } = &e.kind
            && let ExprKind::Name(b) = &base.kind
            && let Some(Sym::Body(owner)) = self.scope.get(b.name.as_str()).map(|x| x.sym)
            && frame != FrameRef::Body(owner)
        {
            let fname = match frame {
                FrameRef::Ground => "ground".to_string(),
                FrameRef::Body(fb) => self
                    .bodies
                    .get(fb.index())
                    .map(|s| s.def.name.name.clone())
                    .unwrap_or_default(),
            };
            self.error(
                            Diagnostic::error(codes::WRONG_KIND, e.span, format!("expected a point of `{fname}`, found the marker `{}.{}` of `{}`", b.name, field.name, b.name))
                                .label(format!("a marker of `{}`", b.name))
                                .hint(format!("use a marker of `{fname}`, or give the point in `{fname}`'s frame as `[x, y, z] m`")),
                        );
            return None;
        }
        let r = self.lower_at(e, cx, d);
        self.expect(r, Ty::vec3(Dim::LENGTH), e, None)
    }
}
