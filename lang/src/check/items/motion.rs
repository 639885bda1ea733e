//! A joint's elementary motions: joint shorthands (`revolute`, `universal`,
//! …) expanded, each motion's axis and amount resolved.

use crate::ast::{self, AxisSpec, ExprKind, ShArg};
use crate::check::expr::{Allow, Ctx};
use crate::check::{Checker, Deferred, Sym, motion_dim, motion_word};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;

/// Where a motion's axis comes from.
pub(super) enum AxisSrc<'a> {
    Named {
        index: usize,
        negative: bool,
        span: Span,
    },
    Expr(&'a ast::Expr),
    Name(&'a ast::Ident),
}

/// Where a motion's amount comes from.
pub(super) enum AmountSrc<'a> {
    /// The coordinate declared by this identifier.
    Decl(&'a ast::Ident),
    Fixed(&'a ast::Expr),
    By(&'a ast::Expr),
    Use(&'a ast::Ident),
}

const SHORTHANDS: &[(&str, &str)] = &[
    ("revolute", "(AXIS, NAME)"),
    ("prismatic", "(AXIS, NAME)"),
    ("universal", "(A1, A2, N1, N2)"),
    ("spherical", "(N1, N2, N3)"),
    ("weld", ""),
];

impl<'a> Checker<'a> {
    pub(super) fn expand_shorthand(
        &mut self,
        sh: &'a ast::Shorthand,
    ) -> Vec<(ast::MotionKind, AxisSrc<'a>, AmountSrc<'a>)> {
        use ast::MotionKind::{Rotate, Translate};
        let name = sh.name.name.as_str();
        let Some((_, sig)) = SHORTHANDS.iter().find(|(n, _)| *n == name) else {
            let mut d = Diagnostic::error(
                codes::UNKNOWN_NAME,
                sh.name.span,
                format!("unknown joint shorthand `{name}`"),
            )
            .label("not a shorthand");
            d = match suggest(name, SHORTHANDS.iter().map(|(n, _)| *n)) {
                Some(s) => d.hint(format!("did you mean `{s}`?")),
                None => d.hint("joint shorthands: `revolute(AXIS, NAME)`, `prismatic(AXIS, NAME)`, `universal(A1, A2, N1, N2)`, `spherical(N1, N2, N3)`, `weld`"),
            };
            self.error(d);
            return Vec::new();
        };
        let arity = match name {
            "revolute" | "prismatic" => 2,
            "universal" => 4,
            "spherical" => 3,
            _ => 0,
        };
        if sh.args.len() != arity {
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    sh.span,
                    format!(
                        "`{name}` takes {arity} argument{}, found {}",
                        if arity == 1 { "" } else { "s" },
                        sh.args.len()
                    ),
                )
                .label(format!("expected `{name}{sig}`")),
            );
            return Vec::new();
        }
        let axis = |ck: &mut Checker<'a>, a: &'a ShArg| -> Option<AxisSrc<'a>> {
            match a {
                ShArg::Axis(AxisSpec::Named {
                    index,
                    negative,
                    span,
                }) => Some(AxisSrc::Named {
                    index: *index,
                    negative: *negative,
                    span: *span,
                }),
                ShArg::Axis(AxisSpec::Vector(e)) | ShArg::Expr(e) => Some(AxisSrc::Expr(e)),
                ShArg::Coord {
                    name,
                    initial: None,
                } => Some(AxisSrc::Name(name)),
                ShArg::Coord {
                    name,
                    initial: Some(_),
                } => {
                    ck.error(
                        Diagnostic::error(
                            codes::ARGUMENTS,
                            name.span,
                            "expected an axis, found a coordinate",
                        )
                        .label("an axis goes here"),
                    );
                    None
                }
            }
        };
        let coord = |ck: &mut Checker<'a>, a: &'a ShArg| -> Option<AmountSrc<'a>> {
            match a {
                ShArg::Coord { name, .. } => Some(AmountSrc::Decl(name)),
                ShArg::Axis(AxisSpec::Named { span, .. }) => {
                    ck.error(
                        Diagnostic::error(
                            codes::ARGUMENTS,
                            *span,
                            format!(
                                "expected a coordinate name, found the axis `{}`",
                                ck.text(*span)
                            ),
                        )
                        .label("a coordinate name goes here")
                        .hint("`x`, `y` and `z` are axes; give the coordinate another name"),
                    );
                    None
                }
                ShArg::Axis(AxisSpec::Vector(e)) | ShArg::Expr(e) => {
                    ck.error(
                        Diagnostic::error(
                            codes::ARGUMENTS,
                            e.span,
                            "expected a coordinate name, found an expression",
                        )
                        .label("a coordinate name goes here"),
                    );
                    None
                }
            }
        };
        let mut out = Vec::new();
        match name {
            "revolute" | "prismatic" => {
                let kind = if name == "revolute" {
                    Rotate
                } else {
                    Translate
                };
                if let (Some(a), Some(c)) = (axis(self, &sh.args[0]), coord(self, &sh.args[1])) {
                    out.push((kind, a, c));
                }
            }
            "universal" => {
                let (a1, a2) = (axis(self, &sh.args[0]), axis(self, &sh.args[1]));
                let (c1, c2) = (coord(self, &sh.args[2]), coord(self, &sh.args[3]));
                if let (Some(a1), Some(c1)) = (a1, c1) {
                    out.push((Rotate, a1, c1));
                }
                if let (Some(a2), Some(c2)) = (a2, c2) {
                    out.push((Rotate, a2, c2));
                }
            }
            "spherical" => {
                for (k, index) in [2usize, 0, 1].into_iter().enumerate() {
                    if let Some(c) = coord(self, &sh.args[k]) {
                        out.push((
                            Rotate,
                            AxisSrc::Named {
                                index,
                                negative: false,
                                span: sh.name.span,
                            },
                            c,
                        ));
                    }
                }
            }
            _ => {}
        }
        out
    }

    pub(super) fn motion(
        &mut self,
        j: JointId,
        kind: ast::MotionKind,
        axis: AxisSrc<'a>,
        amount: AmountSrc<'a>,
        span: Span,
    ) -> Option<Motion> {
        let jname = self.joints[j.index()].def.name.name.clone();
        let axis = match axis {
            AxisSrc::Named {
                index,
                negative,
                span,
            } => {
                let mut v = [0.0; 3];
                v[index.min(2)] = if negative { -1.0 } else { 1.0 };
                Some(self.vec_const(v, Dim::NONE, span))
            }
            AxisSrc::Expr(e) => {
                let id = self.value(
                    e,
                    Ty::vec3(Dim::NONE),
                    Allow::Const,
                    &format!("an axis of joint `{jname}`"),
                );
                if let Some(id) = id {
                    self.deferred.push((id, Deferred::Axis));
                }
                id
            }
            AxisSrc::Name(n) => {
                let r = self.name(n, &Ctx::ITEM);
                let fake = ast::Expr {
                    kind: ExprKind::Name(n.clone()),
                    span: n.span,
                };
                let id = r.and_then(|r| {
                    if r.ty == Ty::vec3(Dim::NONE) {
                        Some(r.id)
                    } else {
                        let d = self
                            .mismatch(Ty::vec3(Dim::NONE), r.ty, &fake)
                            .label("expected an axis");
                        self.error(d);
                        None
                    }
                });
                let id =
                    id.filter(|id| self.require_const(*id, &format!("an axis of joint `{jname}`")));
                if let Some(id) = id {
                    self.deferred.push((id, Deferred::Axis));
                }
                id
            }
        };
        let dim = motion_dim(kind);
        let amount = match amount {
            AmountSrc::Decl(name) => {
                let c = *self.coord_at.get(&name.span)?;
                self.coords[c.index()].used = true;
                Some(Amount::Coord(c))
            }
            AmountSrc::Fixed(e) => {
                let what = format!("a `fixed` {}", motion_word(kind));
                self.value(e, Ty::scalar(dim), Allow::Const, &what)
                    .filter(|id| {
                        kind != ast::MotionKind::Rotate
                            || self.require_angle(*id, e, "a rotation is by an angle")
                    })
                    .map(Amount::Fixed)
            }
            AmountSrc::By(e) => {
                let mark = self.coord_uses.len();
                let what = format!("the amount of a {}", motion_word(kind));
                let id = self
                    .value(e, Ty::scalar(dim), Allow::Dynamic, &what)
                    .filter(|id| {
                        kind != ast::MotionKind::Rotate
                            || self.require_angle(*id, e, "a rotation is by an angle")
                    });
                let used: Vec<CoordId> = self.coord_uses.drain(mark..).collect();
                for c in used {
                    if let Some(slot) = self.coords.get_mut(c.index()) {
                        slot.used = true;
                    }
                }
                id.map(Amount::By)
            }
            AmountSrc::Use(id) => self.coord_use(j, id, kind).map(Amount::Coord),
        };
        let axis = axis?;
        Some(Motion {
            kind: match kind {
                ast::MotionKind::Rotate => MotionKind::Rotate,
                ast::MotionKind::Translate => MotionKind::Translate,
            },
            axis,
            amount: amount?,
            span,
        })
    }

    /// `rotate x q`: a coordinate declared elsewhere in the same joint.
    fn coord_use(
        &mut self,
        j: JointId,
        id: &'a ast::Ident,
        kind: ast::MotionKind,
    ) -> Option<CoordId> {
        let jname = self.joints[j.index()].def.name.name.clone();
        match self.scope.get(id.name.as_str()).map(|e| (e.sym, e.span)) {
            Some((Sym::Coord(c), at)) => {
                let owner = self.coords[c.index()].joint;
                if owner != j {
                    let other = self.joints[owner.index()].def.name.name.clone();
                    self.error(
                        Diagnostic::error(
                            codes::COORDINATE,
                            id.span,
                            format!(
                                "`{}` is a coordinate of joint `{other}`, not of `{jname}`",
                                id.name
                            ),
                        )
                        .label("declared in another joint")
                        .note(at, "declared here")
                        .hint(format!(
                            "declare a coordinate of `{jname}`, or couple the motion with `by {}`",
                            id.name
                        )),
                    );
                    return None;
                }
                self.coords[c.index()].used = true;
                let want = motion_dim(kind);
                if self.coords[c.index()].dim != Some(want) {
                    return None;
                }
                Some(c)
            }
            Some((other, at)) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!(
                            "expected a coordinate, found the {} `{}`",
                            other.kind(),
                            id.name
                        ),
                    )
                    .label("not a coordinate")
                    .note(at, "defined here")
                    .hint(format!(
                        "write `fixed {}` for a constant amount or `by {}` for an expression",
                        id.name, id.name
                    )),
                );
                None
            }
            None => {
                let local: Vec<&'a str> = self.joints[j.index()]
                    .coords
                    .iter()
                    .map(|c| self.coords[c.index()].name.name.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    id.span,
                    format!("unknown coordinate `{}`", id.name),
                )
                .label("not declared in this joint");
                d = match suggest(&id.name, local.iter().copied()) {
                    Some(s) => d.hint(format!("did you mean `{s}`?")),
                    None => d.hint(format!(
                        "declare it: `{} {} free {};`",
                        if kind == ast::MotionKind::Rotate {
                            "rotate"
                        } else {
                            "translate"
                        },
                        "z",
                        id.name
                    )),
                };
                self.error(d);
                None
            }
        }
    }
}
