//! Point–plane contacts.

use crate::ast::{self, ExprKind};
use crate::check::expr::Ctx;
use crate::check::{Checker, Deferred};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::units::Dim;

impl<'a> Checker<'a> {
    pub(super) fn contact(&mut self, c: &'a ast::ContactDef) -> Contact {
        let owner = format!("contact `{}`", c.name.name);
        let (point_frame, point) = match &c.point.kind {
            ExprKind::Field { base, field } => match &base.kind {
                ExprKind::Name(b) => match self.frame(b) {
                    Some(FrameRef::Body(body)) => {
                        let r = self.marker(body, b, field, &Ctx::ITEM);
                        (FrameRef::Body(body), r.map(|r| r.id))
                    }
                    Some(FrameRef::Ground) => {
                        self.error(
                            Diagnostic::error(
                                codes::WRONG_KIND,
                                c.point.span,
                                "expected a marker of a body, found a point of `ground`",
                            )
                            .label("ground does not touch itself"),
                        );
                        (FrameRef::Ground, None)
                    }
                    None => (FrameRef::Ground, None),
                },
                _ => {
                    self.error(
                        Diagnostic::error(
                            codes::WRONG_KIND,
                            c.point.span,
                            "expected a marker `BODY.MARKER`",
                        )
                        .label("not a marker"),
                    );
                    (FrameRef::Ground, None)
                }
            },
            ExprKind::Name(b) => match self.frame(b) {
                Some(FrameRef::Body(body)) => (
                    FrameRef::Body(body),
                    Some(self.vec_const([0.0; 3], Dim::LENGTH, b.span)),
                ),
                _ => (FrameRef::Ground, None),
            },
            _ => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        c.point.span,
                        "expected a marker `BODY.MARKER`",
                    )
                    .label("the contact point is a marker")
                    .hint("declare a marker in the body and name it here: `pelvis.tuber`"),
                );
                (FrameRef::Ground, None)
            }
        };
        let point = self.or_err(point);
        let plane_frame = self.frame(&c.plane_body).unwrap_or(FrameRef::Ground);
        let plane_origin = self.constant(
            &c.origin,
            Ty::vec3(Dim::LENGTH),
            "the origin of a contact plane",
        );
        let plane_normal = self.constant(
            &c.normal,
            Ty::vec3(Dim::NONE),
            "the normal of a contact plane",
        );
        self.deferred.push((plane_normal, Deferred::Axis));
        let props = self.props(&c.props, &["stiffness", "damping", "smoothing"], &owner);
        let stiffness = match props.get("stiffness") {
            Some(p) => self.constant(&p.value, Ty::scalar(Dim::STIFFNESS), "a contact stiffness"),
            None => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        c.name.span,
                        format!("{owner} has no `stiffness`"),
                    )
                    .label("stiffness missing")
                    .hint("add e.g. `stiffness 2e5 N/m;`"),
                );
                self.err
            }
        };
        let damping = match props.get("damping") {
            Some(p) => self.constant(&p.value, Ty::scalar(Dim::DAMPING), "a contact damping"),
            None => self.num(0.0, Dim::DAMPING, c.name.span),
        };
        let smoothing = match props.get("smoothing") {
            Some(p) => {
                let id = self.constant(
                    &p.value,
                    Ty::scalar(Dim::LENGTH),
                    "a contact smoothing length",
                );
                self.deferred.push((
                    id,
                    Deferred::Positive("a contact smoothing length", Dim::LENGTH),
                ));
                id
            }
            None => self.num(1e-3, Dim::LENGTH, c.name.span),
        };
        Contact {
            name: c.name.name.clone(),
            span: c.span,
            point_frame,
            point,
            plane_frame,
            plane_origin,
            plane_normal,
            stiffness,
            damping,
            smoothing,
        }
    }
}
