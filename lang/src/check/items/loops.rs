//! Kinematic loops: two frames held together along chosen directions.

use super::motion::AxisSrc;
use crate::ast::{self, AxisSpec, ShArg};
use crate::check::expr::Allow;
use crate::check::{Checker, Deferred, motion_dim};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    pub(super) fn loop_(&mut self, l: &'a ast::LoopDef) -> Loop {
        let from = self.frame(&l.from);
        let to = self.frame(&l.to);
        if let (Some(a), Some(b)) = (from, to)
            && a == b
        {
            self.error(
                Diagnostic::error(
                    codes::LOOP,
                    l.to.span,
                    format!("loop `{}` closes `{}` on itself", l.name.name, l.to.name),
                )
                .label("the same frame on both sides")
                .hint("a loop holds the motion of one frame relative to another"),
            );
        }
        let mut holds: Vec<Hold> = Vec::new();
        let mut named: HashMap<(bool, usize, bool), Span> = HashMap::new();
        let mut add = |ck: &mut Checker<'a>,
                       kind: ast::MotionKind,
                       axis: AxisSrc<'a>,
                       target: Option<&'a ast::Expr>,
                       span: Span,
                       holds: &mut Vec<Hold>| {
            if let AxisSrc::Named {
                index, negative, ..
            } = axis
            {
                let key = (kind == ast::MotionKind::Rotate, index, negative);
                if let Some(first) = named.get(&key) {
                    let first = *first;
                    ck.error(
                        Diagnostic::error(codes::LOOP, span, format!("loop `{}` holds the same direction twice", l.name.name))
                            .label("held again")
                            .note(first, "first held here")
                            .hint("each direction is held once; a repeated hold makes the constraints redundant"),
                    );
                    return;
                }
                named.insert(key, span);
            }
            let axis_id = match axis {
                AxisSrc::Named {
                    index,
                    negative,
                    span,
                } => {
                    let mut v = [0.0; 3];
                    v[index.min(2)] = if negative { -1.0 } else { 1.0 };
                    ck.vec_const(v, Dim::NONE, span)
                }
                AxisSrc::Name(_) => ck.err,
                AxisSrc::Expr(e) => {
                    let id = ck.value(e, Ty::vec3(Dim::NONE), Allow::Const, "the axis of a hold");
                    if let Some(id) = id {
                        ck.deferred.push((id, Deferred::Axis));
                    }
                    ck.or_err(id)
                }
            };
            let target = target.map(|e| {
                let id = ck
                    .value(
                        e,
                        Ty::scalar(motion_dim(kind)),
                        Allow::Driven,
                        "the target of a hold",
                    )
                    .filter(|id| {
                        kind != ast::MotionKind::Rotate
                            || ck.require_angle(*id, e, "a held rotation is an angle")
                    });
                ck.or_err(id)
            });
            holds.push(Hold {
                kind: if kind == ast::MotionKind::Rotate {
                    MotionKind::Rotate
                } else {
                    MotionKind::Translate
                },
                axis: axis_id,
                target,
                span,
            });
        };
        for h in &l.holds {
            let axis = match &h.axis {
                AxisSpec::Named {
                    index,
                    negative,
                    span,
                } => AxisSrc::Named {
                    index: *index,
                    negative: *negative,
                    span: *span,
                },
                AxisSpec::Vector(e) => AxisSrc::Expr(e),
            };
            add(self, h.kind, axis, h.target.as_ref(), h.span, &mut holds);
        }
        for sh in &l.shorthands {
            if sh.name.name != "planar" {
                let mut d = Diagnostic::error(
                    codes::LOOP,
                    sh.name.span,
                    format!("unknown loop shorthand `{}`", sh.name.name),
                )
                .label("not a loop shorthand");
                d = match suggest(&sh.name.name, ["planar"]) {
                    Some(s) => d.hint(format!("did you mean `{s}`?")),
                    None => d.hint(
                        "loops take `hold rotate|translate AXIS;` statements or `= planar(AXIS)`",
                    ),
                };
                self.error(d);
                continue;
            }
            let [
                ShArg::Axis(AxisSpec::Named {
                    index,
                    negative,
                    span,
                }),
            ] = sh.args.as_slice()
            else {
                self.error(
                    Diagnostic::error(
                        codes::LOOP,
                        sh.span,
                        "expected `planar(x)`, `planar(y)` or `planar(z)`",
                    )
                    .label("`planar` takes the plane's normal axis"),
                );
                continue;
            };
            add(
                self,
                ast::MotionKind::Translate,
                AxisSrc::Named {
                    index: *index,
                    negative: *negative,
                    span: *span,
                },
                None,
                sh.span,
                &mut holds,
            );
            for k in (0..3).filter(|k| k != index) {
                add(
                    self,
                    ast::MotionKind::Rotate,
                    AxisSrc::Named {
                        index: k,
                        negative: false,
                        span: *span,
                    },
                    None,
                    sh.span,
                    &mut holds,
                );
            }
        }
        if l.holds.is_empty() && l.shorthands.is_empty() {
            self.error(
                Diagnostic::error(
                    codes::LOOP,
                    l.name.span,
                    format!("loop `{}` holds nothing", l.name.name),
                )
                .label("no `hold`")
                .hint("add `hold translate z;` statements, or write `= planar(z);`"),
            );
        }
        Loop {
            name: l.name.name.clone(),
            span: l.span,
            from: from.unwrap_or(FrameRef::Ground),
            to: to.unwrap_or(FrameRef::Ground),
            holds,
        }
    }
}
