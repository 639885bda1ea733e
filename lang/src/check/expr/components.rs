//! Lists (vectors and matrices) and fields: `v.x` and `body.marker`.

use super::{Ctx, Kind};
use crate::ast::{self, Expr, ExprKind, Ident};
use crate::check::{Checker, R, Sym, TE};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;

impl<'a> Checker<'a> {
    pub(super) fn list(
        &mut self,
        items: &'a [Expr],
        unit: Option<&ast::Unit>,
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let u = match unit {
            Some(u) => Some(self.unit(u)?),
            None => None,
        };
        let kind = unit.map_or(Kind::Other, Kind::of_unit);
        let mut comps: Vec<R> = Vec::with_capacity(items.len());
        for it in items {
            let r = self.lower_at(it, cx, d);
            comps.push(match u {
                Some(u) => self.scale(r, Some(u), kind, it.span),
                None => r,
            });
        }
        if items.len() != 3 {
            self.error(
                Diagnostic::error(
                    codes::SHAPE,
                    span,
                    format!("expected 3 components, found {}", items.len()),
                )
                .label("a vector has three components")
                .hint("write `[x, y, z]`"),
            );
            return None;
        }
        let comps: Vec<TE> = comps.into_iter().collect::<Option<Vec<_>>>()?;
        let first = comps[0].ty;
        if first.shape == Shape::Vec3 && comps.iter().all(|c| c.ty.shape == Shape::Vec3) {
            // Three rows: a matrix.
            for (c, it) in comps.iter().zip(items).skip(1) {
                if c.ty != first {
                    let diag = self
                        .mismatch(first, c.ty, it)
                        .label(format!("expected {}, like the first row", first.dim.name()));
                    self.error(diag);
                    return None;
                }
            }
            let mut m = [self.err; 9];
            for (r, c) in comps.iter().enumerate() {
                for k in 0..3 {
                    m[3 * r + k] =
                        self.push(Ex::Component(c.id, k as u8), Ty::scalar(first.dim), span);
                }
            }
            return self.te(Ex::Mat3(m), Ty::mat3(first.dim), span);
        }
        for (c, it) in comps.iter().zip(items) {
            if c.ty.shape != Shape::Scalar {
                self.error(
                    Diagnostic::error(
                        codes::SHAPE,
                        it.span,
                        format!("expected a scalar component, found {}", c.ty.describe()),
                    )
                    .label("a component of a vector is a number"),
                );
                return None;
            }
        }
        // The first dimensioned component sets the dimension: `[0, y, 0] m`
        // style mistakes are then reported on the bare number.
        let want = comps
            .iter()
            .map(|c| c.ty.dim)
            .find(|d| !d.is_none())
            .unwrap_or(Dim::NONE);
        let mut ok = true;
        for (c, it) in comps.iter().zip(items) {
            if c.ty.dim != want {
                let diag = self.mismatch(Ty::scalar(want), c.ty, it).label(format!(
                    "expected {}, like the other components",
                    want.name()
                ));
                self.error(diag);
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        if comps.iter().any(|c| self.kind(c.id) == Kind::Angle) {
            for (c, it) in comps.iter().zip(items) {
                if self.kind(c.id) == Kind::Plain {
                    let d =
                        self.plain_number(c.id, it, "expected an angle, like the other components");
                    self.error(d);
                    ok = false;
                }
            }
            if !ok {
                return None;
            }
        }
        self.te(
            Ex::Vec3([comps[0].id, comps[1].id, comps[2].id]),
            Ty::vec3(want),
            span,
        )
    }

    pub(super) fn field(
        &mut self,
        base: &'a Expr,
        field: &'a Ident,
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        if let ExprKind::Name(b) = &base.kind {
            let local = cx.locals.iter().any(|l| l.name == b.name);
            let sym = if local {
                None
            } else {
                self.scope.get(b.name.as_str()).map(|e| e.sym)
            };
            match sym {
                Some(Sym::Body(body)) => return self.marker(body, b, field, cx),
                Some(Sym::Table(_)) => {
                    self.error(
                        Diagnostic::error(
                            codes::WRONG_KIND,
                            span,
                            format!(
                                "expected a value, found the column `{}` of table `{}`",
                                field.name, b.name
                            ),
                        )
                        .label("a table column")
                        .hint(format!(
                            "spline it over the table's first column: `spline({}.{}, x)`",
                            b.name, field.name
                        )),
                    );
                    return None;
                }
                _ if !local && b.name == "ground" => {
                    self.error(
                        Diagnostic::error(
                            codes::UNKNOWN_NAME,
                            field.span,
                            format!("`ground` has no marker `{}`", field.name),
                        )
                        .label("not a marker")
                        .hint("a point fixed in ground is written as a vector: `[x, y, z] m`"),
                    );
                    return None;
                }
                _ => {}
            }
        }
        let v = self.lower_at(base, cx, d)?;
        let k = match field.name.as_str() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            other => {
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    field.span,
                    format!("unknown component `{other}`"),
                )
                .label("not a component");
                diag = diag.hint("a 3-vector has the components `x`, `y` and `z`");
                self.error(diag);
                return None;
            }
        };
        if v.ty.shape != Shape::Vec3 {
            self.error(
                Diagnostic::error(
                    codes::SHAPE,
                    base.span,
                    format!("expected a 3-vector, found {}", v.ty.describe()),
                )
                .label(format!("`.{}` takes a component of a vector", field.name)),
            );
            return None;
        }
        self.te(Ex::Component(v.id, k), Ty::scalar(v.ty.dim), span)
    }

    /// `body.marker`: the marker's location in the body frame.
    pub(crate) fn marker(&mut self, body: BodyId, b: &Ident, field: &Ident, cx: &Ctx) -> R {
        if cx.in_fn || cx.in_param {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    b.span.to(field.span),
                    format!(
                        "a {} cannot use the marker `{}.{}`",
                        if cx.in_fn { "function" } else { "parameter" },
                        b.name,
                        field.name
                    ),
                )
                .label("marker used here")
                .hint("markers are points of bodies; use them in placements, paths and outputs"),
            );
            return None;
        }
        let slot = self.bodies.get(body.index())?;
        if let Some((_, _, loc)) = slot.markers.iter().find(|(n, _, _)| *n == field.name) {
            return *loc;
        }
        let names: Vec<&str> = slot.markers.iter().map(|(n, _, _)| n.as_str()).collect();
        let mut d = Diagnostic::error(
            codes::UNKNOWN_NAME,
            field.span,
            format!("body `{}` has no marker `{}`", b.name, field.name),
        )
        .label("unknown marker");
        if let Some(s) = suggest(&field.name, names.iter().copied()) {
            d = d.hint(format!("did you mean `{}.{s}`?", b.name));
        } else if names.is_empty() {
            d = d.hint(format!(
                "declare it in the body: `marker {} [x, y, z] m;`",
                field.name
            ));
        }
        self.error(d);
        None
    }
}
