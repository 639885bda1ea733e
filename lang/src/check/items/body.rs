//! Bodies: markers, mass, centre of mass and inertia.

use crate::ast::{self, ExprKind};
use crate::check::expr::{Allow, Ctx};
use crate::check::{Checker, Deferred, TE};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::units::Dim;

impl<'a> Checker<'a> {
    pub(super) fn markers(&mut self, b: BodyId) {
        let def = self.bodies[b.index()].def;
        for mk in &def.markers {
            if let Some((_, first, _)) = self.bodies[b.index()]
                .markers
                .iter()
                .find(|(n, _, _)| *n == mk.name.name)
            {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        mk.name.span,
                        format!(
                            "marker `{}` of body `{}` is defined twice",
                            mk.name.name, def.name.name
                        ),
                    )
                    .label("second definition")
                    .note(first, "first defined here"),
                );
                continue;
            }
            let what = format!("marker `{}.{}`", def.name.name, mk.name.name);
            let id = self.value(&mk.location, Ty::vec3(Dim::LENGTH), Allow::Const, &what);
            let r = id.map(|id| TE {
                id,
                ty: Ty::vec3(Dim::LENGTH),
            });
            self.bodies[b.index()]
                .markers
                .push((mk.name.name.clone(), mk.name.span, r));
        }
    }

    pub(super) fn body(&mut self, b: BodyId) -> Body {
        let def = self.bodies[b.index()].def;
        let owner = format!("body `{}`", def.name.name);
        let props = self.props(&def.props, &["mass", "com", "inertia"], &owner);
        let mass = match props.get("mass") {
            Some(p) => {
                let id = self.constant(
                    &p.value,
                    Ty::scalar(Dim::MASS),
                    &format!("the mass of `{}`", def.name.name),
                );
                self.deferred.push((id, Deferred::Mass(b)));
                id
            }
            None => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        def.name.span,
                        format!("body `{}` has no `mass`", def.name.name),
                    )
                    .label("mass missing")
                    .hint("add e.g. `mass 1 kg;`"),
                );
                self.err
            }
        };
        let com = match props.get("com") {
            Some(p) => self.constant(
                &p.value,
                Ty::vec3(Dim::LENGTH),
                &format!("the centre of mass of `{}`", def.name.name),
            ),
            None => self.vec_const([0.0; 3], Dim::LENGTH, def.name.span),
        };
        let inertia = match props.get("inertia") {
            Some(p) => {
                let id = self.inertia(&p.value, &def.name.name);
                let id = self.or_err(id);
                self.deferred.push((id, Deferred::Inertia(b)));
                id
            }
            None => {
                self.error(
                    Diagnostic::error(codes::STATEMENT, def.name.span, format!("body `{}` has no `inertia`", def.name.name))
                        .label("inertia missing")
                        .hint("add `inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] kg*m^2;`, or `inertia diag(0, 0, 0) kg*m^2;` for a point mass"),
                );
                self.err
            }
        };
        let markers = self.bodies[b.index()]
            .markers
            .clone()
            .into_iter()
            .map(|(name, span, r)| Marker {
                name,
                span,
                location: r.map_or(self.err, |r| r.id),
            })
            .collect();
        Body {
            name: def.name.name.clone(),
            span: def.span,
            mass,
            com,
            inertia,
            markers,
            joint: JointId(u32::MAX),
        }
    }

    /// `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] UNIT` or any 3×3 inertia expression.
    fn inertia(&mut self, e: &'a ast::Expr, body: &str) -> Option<ExprId> {
        let what = format!("the inertia of `{body}`");
        let want = Ty::mat3(Dim::INERTIA);
        if let ExprKind::List { items, unit } = &e.kind
            && items.len() == 6
        {
            let u = match unit {
                Some(u) => Some(self.unit(u)?),
                None => None,
            };
            let mut c = Vec::with_capacity(6);
            for it in items {
                let mut r = self.lower(it, &Ctx::ITEM);
                if let (Some(v), Some((k, d))) = (r, u) {
                    if let Ex::Num(x) = self.exprs.get(v.id) {
                        let x = *x * k;
                        r = self.te(Ex::Num(x), Ty::scalar(v.ty.dim.mul(d)), it.span);
                    } else {
                        let n = self.num(k, d, it.span);
                        r = self.te(
                            Ex::Bin(BinOp::Mul, n, v.id),
                            Ty::scalar(v.ty.dim.mul(d)),
                            it.span,
                        );
                    }
                }
                c.push(self.expect(r, Ty::scalar(Dim::INERTIA), it, None));
            }
            let c: Vec<ExprId> = c.into_iter().collect::<Option<Vec<_>>>()?;
            let m = [c[0], c[3], c[4], c[3], c[1], c[5], c[4], c[5], c[2]];
            let id = self.push(Ex::Mat3(m), want, e.span);
            return self.require_const(id, &what).then_some(id);
        }
        let r = self.lower(e, &Ctx::ITEM);
        if let Some(v) = r
            && v.ty.shape != Shape::Mat3
        {
            self.error(
                Diagnostic::error(
                    codes::SHAPE,
                    e.span,
                    format!(
                        "expected a 3×3 matrix of inertia, found {}",
                        v.ty.describe()
                    ),
                )
                .label("expected an inertia matrix")
                .hint(
                    "write `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] kg*m^2` or `diag(Ixx, Iyy, Izz) kg*m^2`",
                ),
            );
            return None;
        }
        let id = self.expect(r, want, e, None)?;
        self.require_const(id, &what).then_some(id)
    }
}
