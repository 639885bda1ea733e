//! Model items: settings, bodies, coordinates, joints (with their
//! shorthands), rigs, loops, muscles, ligaments (with their laws), contacts,
//! motions, scenarios and outputs.
//!
//! Each item is checked on its own and becomes its [`crate::model`] form;
//! a part that fails is replaced by the error sentinel so the rest of the
//! item is still checked.

use super::expr::{Allow, Ctx, Kind};
use super::{Checker, CoordDecl, Deferred, Parts, Sym, motion_dim, motion_word};
use crate::ast::{self, AxisSpec, ExprKind, JointStmt, ModelItem, Prop, ShArg};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;
use std::collections::HashMap;

/// Where a motion's axis comes from.
enum AxisSrc<'a> {
    Named {
        index: usize,
        negative: bool,
        span: Span,
    },
    Expr(&'a ast::Expr),
    Name(&'a ast::Ident),
}

/// Where a motion's amount comes from.
enum AmountSrc<'a> {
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
    pub(crate) fn or_err(&mut self, id: Option<ExprId>) -> ExprId {
        match id {
            Some(id) => id,
            None => {
                self.err_uses += 1;
                self.err
            }
        }
    }

    /// Lowers `e`, checks it against `want` and what it may depend on.
    pub(crate) fn value(
        &mut self,
        e: &'a ast::Expr,
        want: Ty,
        allow: Allow,
        what: &str,
    ) -> Option<ExprId> {
        let r = self.lower(e, &Ctx::ITEM);
        let id = self.expect(r, want, e, None)?;
        self.require(id, allow, what).then_some(id)
    }

    pub(crate) fn constant(&mut self, e: &'a ast::Expr, want: Ty, what: &str) -> ExprId {
        let id = self.value(e, want, Allow::Const, what);
        self.or_err(id)
    }

    /// The properties of a block by key; reports unknown and repeated keys.
    fn props(
        &mut self,
        props: &'a [Prop],
        known: &[&str],
        owner: &str,
    ) -> HashMap<&'a str, &'a Prop> {
        let mut out: HashMap<&'a str, &'a Prop> = HashMap::new();
        for p in props {
            let key = p.key.name.as_str();
            if !known.contains(&key) {
                let mut d = Diagnostic::error(
                    codes::STATEMENT,
                    p.key.span,
                    format!("unknown property `{key}` of {owner}"),
                )
                .label("not a property here");
                d = match suggest(key, known.iter().copied()) {
                    Some(s) => d.hint(format!("did you mean `{s}`?")),
                    None => d.hint(format!(
                        "{owner} takes {}",
                        known
                            .iter()
                            .map(|k| format!("`{k}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )),
                };
                self.error(d);
                continue;
            }
            if let Some(first) = out.get(key) {
                let first = first.key.span;
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        p.key.span,
                        format!("`{key}` is given twice in {owner}"),
                    )
                    .label("second time")
                    .note(first, "first given here")
                    .hint("remove one of them"),
                );
                continue;
            }
            out.insert(key, p);
        }
        out
    }

    pub(super) fn items(&mut self, m: &'a ast::ModelDef) -> Parts {
        let span = m.name.span;
        let (gravity, muscle_stress, activation_weight, loop_weight) = self.settings(m);
        for b in 0..self.bodies.len() {
            self.markers(BodyId(b as u32));
        }
        let bodies: Vec<Body> = (0..self.bodies.len())
            .map(|b| self.body(BodyId(b as u32)))
            .collect();
        self.coord_pass();
        let joints: Vec<Joint> = (0..self.joints.len())
            .map(|j| self.joint(JointId(j as u32)))
            .collect();
        let rigs = self.rigs.clone().into_iter().map(|r| self.rig(r)).collect();
        let loops = self
            .loops
            .clone()
            .into_iter()
            .map(|l| self.loop_(l))
            .collect();
        let muscles = self
            .muscles
            .clone()
            .into_iter()
            .map(|el| self.muscle(el, muscle_stress, activation_weight))
            .collect();
        let ligaments = self
            .ligaments
            .clone()
            .into_iter()
            .map(|el| self.ligament(el))
            .collect();
        let contacts = self
            .contacts
            .clone()
            .into_iter()
            .map(|c| self.contact(c))
            .collect();
        let motions = self
            .motions
            .clone()
            .into_iter()
            .map(|mo| self.motion_file(mo))
            .collect();
        let scenarios = self
            .scenarios
            .clone()
            .into_iter()
            .map(|s| self.scenario(s, span))
            .collect();
        let outputs = self.outputs(m);
        Parts {
            gravity,
            muscle_stress,
            loop_weight,
            bodies,
            joints,
            muscles,
            ligaments,
            loops,
            rigs,
            contacts,
            motions,
            scenarios,
            outputs,
        }
    }

    fn settings(&mut self, m: &'a ast::ModelDef) -> (ExprId, ExprId, ExprId, ExprId) {
        let mut got: HashMap<&'a str, (Span, ExprId)> = HashMap::new();
        for item in &m.items {
            let ModelItem::Setting(s) = item else {
                continue;
            };
            let key = s.key.name.as_str();
            if let Some((first, _)) = got.get(key) {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        s.key.span,
                        format!("`{key}` is set twice"),
                    )
                    .label("second setting")
                    .note(first, "first set here")
                    .hint("remove one of them"),
                );
                continue;
            }
            let (want, what) = match key {
                "gravity" => (Ty::vec3(Dim::ACCELERATION), "gravity"),
                "muscle_stress" => (Ty::scalar(Dim::PRESSURE), "the muscle stress"),
                _ => (Ty::scalar(Dim::NONE), "a weight"),
            };
            let id = self.constant(&s.value, want, what);
            // Accepted by the grammar but not (yet) by static optimisation:
            // refused, never silently left at 1.
            let ignored = match key {
                "loop_weight" => Some(
                    "static optimisation weighs loop forces and joint torques alike (P = E, docs/theory.md §6.2); a weight of its own is not supported yet",
                ),
                _ => None,
            };
            if let Some(why) = ignored {
                self.error(
                    Diagnostic::error(
                        codes::UNSUPPORTED,
                        s.key.span,
                        format!("`{key}` has no effect: {why}"),
                    )
                    .label("not used")
                    .hint(format!("remove `{key}`")),
                );
            }
            if key == "muscle_stress" {
                self.deferred
                    .push((id, Deferred::Positive("the muscle stress", Dim::PRESSURE)));
            }
            if key == "activation_weight" {
                // The weight of every muscle that names none: stage 2
                // divides by it.
                self.deferred
                    .push((id, Deferred::Positive("the activation weight", Dim::NONE)));
            }
            got.insert(key, (s.key.span, id));
        }
        let span = m.name.span;
        let gravity = match got.get("gravity") {
            Some((_, id)) => *id,
            None => self.vec_const([0.0, -9.80665, 0.0], Dim::ACCELERATION, span),
        };
        let stress = match got.get("muscle_stress") {
            Some((_, id)) => *id,
            None => self.num(1e6, Dim::PRESSURE, span),
        };
        let aw = match got.get("activation_weight") {
            Some((_, id)) => *id,
            None => self.num(1.0, Dim::NONE, span),
        };
        let lw = match got.get("loop_weight") {
            Some((_, id)) => *id,
            None => self.num(1.0, Dim::NONE, span),
        };
        (gravity, stress, aw, lw)
    }

    fn markers(&mut self, b: BodyId) {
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
            let r = id.map(|id| super::TE {
                id,
                ty: Ty::vec3(Dim::LENGTH),
            });
            self.bodies[b.index()]
                .markers
                .push((mk.name.name.clone(), mk.name.span, r));
        }
    }

    fn body(&mut self, b: BodyId) -> Body {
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

    /// Gives every coordinate its dimension, initial value or drive.
    fn coord_pass(&mut self) {
        for c in &mut self.coords {
            c.dim = Some(c.motion_dim.unwrap_or(Dim::NONE));
        }
        for i in 0..self.coords.len() {
            let name = self.coords[i].name;
            let fixed_dim = self.coords[i].motion_dim;
            let kind = match self.coords[i].decl {
                CoordDecl::Measured => CoordKind::Measured,
                CoordDecl::Free(init) => {
                    let initial = match init {
                        Some(e) => {
                            let what = format!("the initial value of `{}`", name.name);
                            let id = self.coord_value(i, e, fixed_dim, Allow::Const, &what);
                            self.or_err(id)
                        }
                        None => {
                            let dim = self.coords[i].dim.unwrap_or(Dim::NONE);
                            self.num(0.0, dim, name.span)
                        }
                    };
                    CoordKind::Free { initial }
                }
                CoordDecl::Driven(e) => {
                    let what = format!("driven coordinate `{}`", name.name);
                    let id = self.coord_value(i, e, fixed_dim, Allow::Driven, &what);
                    CoordKind::Driven {
                        value: self.or_err(id),
                    }
                }
            };
            self.coord_kinds.push((CoordId(i as u32), kind));
        }
    }

    /// A coordinate's initial value or drive; a coordinate no motion types
    /// takes its dimension from it.
    fn coord_value(
        &mut self,
        i: usize,
        e: &'a ast::Expr,
        dim: Option<Dim>,
        allow: Allow,
        what: &str,
    ) -> Option<ExprId> {
        let r = self.lower(e, &Ctx::ITEM);
        let want = match (dim, r) {
            (Some(d), _) => Ty::scalar(d),
            (None, Some(v))
                if v.ty.shape == Shape::Scalar
                    && (v.ty.dim == Dim::NONE || v.ty.dim == Dim::LENGTH) =>
            {
                self.coords[i].dim = Some(v.ty.dim);
                v.ty
            }
            (None, Some(v)) => {
                self.error(
                    Diagnostic::error(
                        codes::COORDINATE,
                        e.span,
                        format!("expected an angle or a length, found {}", v.ty.describe()),
                    )
                    .label("a coordinate is an angle or a length"),
                );
                return None;
            }
            (None, None) => return None,
        };
        let label = format!(
            "expected {}: `{}` {}",
            want.dim.name(),
            self.coords[i].name.name,
            if want.dim.is_none() {
                "is an angle"
            } else {
                "is a length"
            }
        );
        let id = self.expect_labelled(r, want, e, label)?;
        if want.dim.is_none() {
            let name = &self.coords[i].name.name;
            let label = match allow {
                Allow::Const => format!("the initial value of `{name}` is an angle"),
                _ => format!("`{name}` is an angle"),
            };
            if !self.require_angle(id, e, &label) {
                return None;
            }
        }
        self.require(id, allow, what).then_some(id)
    }

    fn joint(&mut self, j: JointId) -> Joint {
        let def = self.joints[j.index()].def;
        let parent = self.frame(&def.parent);
        let child = if def.child.name == "ground" {
            self.error(
                Diagnostic::error(
                    codes::TOPOLOGY,
                    def.child.span,
                    "`ground` cannot be the child of a joint",
                )
                .label("the inertial frame does not move")
                .hint(format!(
                    "swap the frames: `joint {}: {} -> ground` is written `{}: ground -> {}`",
                    def.name.name, def.parent.name, def.name.name, def.parent.name
                )),
            );
            None
        } else {
            match self.frame(&def.child) {
                Some(FrameRef::Body(b)) => Some(b),
                _ => None,
            }
        };
        self.joints[j.index()].parent = parent;
        self.joints[j.index()].child = child;
        let jname = def.name.name.clone();

        let mut placements: [Option<(ExprId, ExprId, Span)>; 2] = [None, None];
        for stmt in &def.stmts {
            let JointStmt::Placement(p) = stmt else {
                continue;
            };
            let k = usize::from(p.side == ast::Side::Child);
            let word = if k == 0 { "parent" } else { "child" };
            if let Some((_, _, first)) = placements[k] {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        p.span,
                        format!("`{word} at` is given twice in joint `{jname}`"),
                    )
                    .label("second placement")
                    .note(first, "first given here"),
                );
                continue;
            }
            let frame = if k == 0 {
                parent
            } else {
                child.map(FrameRef::Body)
            };
            let what = format!("the placement of joint `{jname}`");
            let at = match frame {
                Some(f) => self.point_in(f, &p.at, &Ctx::ITEM, 0),
                None => {
                    let r = self.lower(&p.at, &Ctx::ITEM);
                    self.expect(r, Ty::vec3(Dim::LENGTH), &p.at, None)
                }
            };
            let at = at.filter(|id| self.require_const(*id, &what));
            let at = self.or_err(at);
            let orient = match &p.orient {
                Some((seq, angles)) => {
                    let o = self.orientation(seq, angles, &what);
                    self.or_err(o)
                }
                None => self.identity(p.span),
            };
            placements[k] = Some((at, orient, p.span));
        }
        let span = def.name.span;
        let (parent_at, parent_orient) = match placements[0] {
            Some((a, o, _)) => (a, o),
            None => (
                self.vec_const([0.0; 3], Dim::LENGTH, span),
                self.identity(span),
            ),
        };
        let (child_at, child_orient) = match placements[1] {
            Some((a, o, _)) => (a, o),
            None => (
                self.vec_const([0.0; 3], Dim::LENGTH, span),
                self.identity(span),
            ),
        };

        let mut motions = Vec::new();
        if let Some(sh) = &def.shorthand {
            for (kind, axis, amount) in self.expand_shorthand(sh) {
                if let Some(m) = self.motion(j, kind, axis, amount, sh.span) {
                    motions.push(m);
                }
            }
        }
        for stmt in &def.stmts {
            let JointStmt::Motion(m) = stmt else { continue };
            let axis = match &m.axis {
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
            let amount = match &m.amount {
                ast::Amount::Free { name, .. }
                | ast::Amount::Measured { name }
                | ast::Amount::Driven { name, .. } => AmountSrc::Decl(name),
                ast::Amount::Fixed(e) => AmountSrc::Fixed(e),
                ast::Amount::By(e) => AmountSrc::By(e),
                ast::Amount::Use(id) => AmountSrc::Use(id),
            };
            if let Some(mo) = self.motion(j, m.kind, axis, amount, m.span) {
                motions.push(mo);
            }
        }
        Joint {
            name: jname,
            span: def.span,
            parent: parent.unwrap_or(FrameRef::Ground),
            child: child.unwrap_or(BodyId(u32::MAX)),
            parent_at,
            parent_orient,
            motions,
            child_at,
            child_orient,
        }
    }

    /// `orient SEQ [a, b, c] UNIT`: R = R_SEQ[0](a) · R_SEQ[1](b) · R_SEQ[2](c).
    fn orientation(
        &mut self,
        seq: &'a ast::Ident,
        angles: &'a ast::Expr,
        what: &str,
    ) -> Option<ExprId> {
        let axes: Vec<Builtin> = seq
            .name
            .chars()
            .filter_map(|c| match c {
                'x' => Some(Builtin::RotX),
                'y' => Some(Builtin::RotY),
                'z' => Some(Builtin::RotZ),
                _ => None,
            })
            .collect();
        let v = self
            .value(angles, Ty::vec3(Dim::NONE), Allow::Const, what)
            .filter(|v| self.require_angle(*v, angles, "the orientation is given by angles"));
        if axes.len() != 3 || seq.name.chars().count() != 3 {
            self.error(
                Diagnostic::error(codes::UNKNOWN_NAME, seq.span, format!("unknown rotation sequence `{}`", seq.name))
                    .label("expected three of `x`, `y`, `z`")
                    .hint("write the body-fixed sequence, e.g. `orient xyz [a, b, c] deg` for Rx(a)·Ry(b)·Rz(c)"),
            );
            return None;
        }
        let v = v?;
        let span = angles.span;
        let mut acc: Option<ExprId> = None;
        for (k, b) in axes.into_iter().enumerate() {
            let a = self.push(Ex::Component(v, k as u8), Ty::scalar(Dim::NONE), span);
            let r = self.push(Ex::Builtin(b, vec![a]), Ty::mat3(Dim::NONE), span);
            acc = Some(match acc {
                None => r,
                Some(prev) => self.push(Ex::Bin(BinOp::Mul, prev, r), Ty::mat3(Dim::NONE), span),
            });
        }
        acc
    }

    fn expand_shorthand(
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

    fn motion(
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

    fn rig(&mut self, r: &'a ast::RigDef) -> Rig {
        let joint = self.lookup_kind(&r.joint, "joint", |s| {
            if let Sym::Joint(j) = s { Some(j) } else { None }
        });
        let mut position: Vec<CoordId> = Vec::new();
        let mut force: Vec<CoordId> = Vec::new();
        let mut listed: HashMap<CoordId, Span> = HashMap::new();
        let mut torque_feedback = false;
        let mut dislocation = None;
        let mut limits = Vec::new();
        let mut seen: HashMap<&'a str, Span> = HashMap::new();
        const KEYS: &[&str] = &["position", "force", "torque_feedback", "dislocation"];
        let rname = &r.name.name;
        for st in &r.stmts {
            let key = st.key.name.as_str();
            if let Some(first) = seen.get(key) {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        st.key.span,
                        format!("`{key}` is given twice in rig `{rname}`"),
                    )
                    .label("second time")
                    .note(first, "first given here")
                    .hint("list all coordinates in one statement"),
                );
                continue;
            }
            seen.insert(key, st.key.span);
            match key {
                "position" | "force" => {
                    let Some(j) = joint else { continue };
                    let want_measured = key == "force";
                    for a in &st.args {
                        let ExprKind::Name(n) = &a.kind else {
                            self.error(
                                Diagnostic::error(
                                    codes::RIG,
                                    a.span,
                                    "expected a coordinate name, found an expression",
                                )
                                .label("not a name"),
                            );
                            continue;
                        };
                        let Some(c) = self.rig_coord(j, n, want_measured) else {
                            continue;
                        };
                        if let Some(first) = listed.get(&c) {
                            let first = *first;
                            self.error(
                                Diagnostic::error(codes::RIG, n.span, format!("rig `{rname}` lists `{}` twice", n.name))
                                    .label("listed again")
                                    .note(first, "first listed here")
                                    .hint("each direction of the joint is either position- or force-controlled, once"),
                            );
                            continue;
                        }
                        listed.insert(c, n.span);
                        if want_measured {
                            force.push(c)
                        } else {
                            position.push(c)
                        }
                    }
                }
                "torque_feedback" => {
                    if let Some(a) = st.args.first() {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                a.span,
                                "`torque_feedback` takes no value",
                            )
                            .label("remove this"),
                        );
                    }
                    torque_feedback = true;
                }
                _ => {
                    let limit = RigLimit::from_name(key);
                    if key != "dislocation" && limit.is_none() {
                        let names = KEYS
                            .iter()
                            .copied()
                            .chain(RigLimit::ALL.iter().map(|l| l.name()));
                        let hint = match suggest(key, names) {
                            Some(s) => format!("did you mean `{s}`?"),
                            None => format!(
                                "a rig block takes `position`, `force`, `torque_feedback`, `dislocation` and the limits {}",
                                RigLimit::ALL
                                    .iter()
                                    .map(|l| format!("`{}`", l.name()))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        };
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                st.key.span,
                                format!("unknown rig statement `{key}`"),
                            )
                            .label("not a rig statement")
                            .hint(hint),
                        );
                        continue;
                    }
                    let [value] = st.args.as_slice() else {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                st.span,
                                format!("expected one value for `{key}`, found {}", st.args.len()),
                            )
                            .label("one value expected")
                            .hint(format!("write `{key} VALUE;`")),
                        );
                        continue;
                    };
                    if key == "dislocation" {
                        let id = self.constant(
                            value,
                            Ty::scalar(Dim::LENGTH),
                            "the dislocation threshold",
                        );
                        self.deferred.push((
                            id,
                            Deferred::Positive("the dislocation threshold", Dim::LENGTH),
                        ));
                        dislocation = Some(id);
                    } else if let Some(limit) = limit {
                        let id = self.constant(value, Ty::scalar(limit.dim()), limit.described());
                        if limit == RigLimit::MaxAngle {
                            self.require_angle(id, value, "`max_angle` is an angle");
                        }
                        self.deferred
                            .push((id, Deferred::Positive(limit.described(), limit.dim())));
                        limits.push((limit, id));
                    }
                }
            }
        }
        if let Some(j) = joint {
            let coords = self.joints[j.index()].coords.clone();
            let jname = self.joints[j.index()].def.name.name.clone();
            let mut missing = Vec::new();
            for c in coords {
                let slot = &self.coords[c.index()];
                if slot.duplicate
                    || matches!(slot.decl, CoordDecl::Driven(_))
                    || listed.contains_key(&c)
                {
                    continue;
                }
                missing.push(c);
            }
            for c in missing {
                let slot = &self.coords[c.index()];
                let measured = matches!(slot.decl, CoordDecl::Measured);
                let (name, at) = (slot.name.name.clone(), slot.name.span);
                self.error(
                    Diagnostic::error(
                        codes::RIG,
                        r.name.span,
                        format!("rig `{rname}` does not cover `{name}` of joint `{jname}`"),
                    )
                    .label(format!(
                        "`{name}` is neither position- nor force-controlled"
                    ))
                    .note(
                        at,
                        format!(
                            "{} coordinate of `{jname}`",
                            if measured { "measured" } else { "free" }
                        ),
                    )
                    .hint(format!(
                        "add `{name}` to `{}`",
                        if measured { "force" } else { "position" }
                    )),
                );
            }
        }
        Rig {
            name: rname.clone(),
            span: r.span,
            joint: joint.unwrap_or(JointId(u32::MAX)),
            position,
            force,
            torque_feedback,
            dislocation,
            limits,
        }
    }

    fn rig_coord(&mut self, j: JointId, n: &ast::Ident, want_measured: bool) -> Option<CoordId> {
        let jname = self.joints[j.index()].def.name.name.clone();
        let list = if want_measured { "force" } else { "position" };
        let c = match self.scope.get(n.name.as_str()).map(|e| e.sym) {
            Some(Sym::Coord(c)) => c,
            _ => {
                let own: Vec<&'a str> = self.joints[j.index()]
                    .coords
                    .iter()
                    .map(|c| self.coords[c.index()].name.name.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    codes::RIG,
                    n.span,
                    format!(
                        "expected a coordinate of joint `{jname}`, found `{}`",
                        n.name
                    ),
                )
                .label("not a coordinate of the joint");
                if let Some(s) = suggest(&n.name, own.iter().copied()) {
                    d = d.hint(format!("did you mean `{s}`?"));
                }
                self.error(d);
                return None;
            }
        };
        let slot = &self.coords[c.index()];
        if slot.joint != j {
            let other = self.joints[slot.joint.index()].def.name.name.clone();
            self.error(
                Diagnostic::error(
                    codes::RIG,
                    n.span,
                    format!(
                        "`{}` is a coordinate of joint `{other}`, not of `{jname}`",
                        n.name
                    ),
                )
                .label("another joint's coordinate")
                .note(slot.name.span, "declared here"),
            );
            return None;
        }
        let (kind, fix) = match slot.decl {
            CoordDecl::Measured if !want_measured => ("measured", "move it to `force`"),
            CoordDecl::Free(_) if want_measured => ("free", "move it to `position`"),
            CoordDecl::Driven(_) => (
                "driven",
                "a driven coordinate follows its expression; the rig controls free and measured ones",
            ),
            _ => return Some(c),
        };
        let at = slot.name.span;
        self.error(
            Diagnostic::error(
                codes::RIG,
                n.span,
                format!(
                    "expected a {} coordinate in `{list}`, found the {kind} coordinate `{}`",
                    if want_measured { "measured" } else { "free" },
                    n.name
                ),
            )
            .label(format!("{kind} coordinate"))
            .note(at, "declared here")
            .hint(fix),
        );
        None
    }

    fn loop_(&mut self, l: &'a ast::LoopDef) -> Loop {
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

    fn path(&mut self, el: &'a ast::ElementDef, what: &str) -> Vec<PathPoint> {
        let owner = format!("{what} `{}`", el.name.name);
        let points = match el.paths.as_slice() {
            [] => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        el.name.span,
                        format!("{owner} has no `path`"),
                    )
                    .label("path missing")
                    .hint("add `path BODY [x, y, z] m, BODY [x, y, z] m;`"),
                );
                return Vec::new();
            }
            [(points, _)] => points,
            [(points, first), (_, second), ..] => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        *second,
                        format!("`path` is given twice in {owner}"),
                    )
                    .label("second path")
                    .note(*first, "first path")
                    .hint("list all points, in order, in one `path`"),
                );
                points
            }
        };
        let mut out = Vec::new();
        let mut ok = true;
        for p in points {
            let Some(frame) = self.frame(&p.body) else {
                ok = false;
                continue;
            };
            let loc = self
                .point_in(frame, &p.location, &Ctx::ITEM, 0)
                .filter(|id| self.require(*id, Allow::Dynamic, "a path point"));
            let when = p.when.as_ref().map(|w| {
                let r = self.lower(w, &Ctx::ITEM);
                let id = self.expect(r, Ty::BOOL, w, None);
                self.or_err(id)
            });
            let location = self.or_err(loc);
            out.push(PathPoint {
                frame,
                location,
                when,
                span: p.span,
            });
        }
        if points.len() < 2 {
            let span = el.paths.first().map_or(el.name.span, |(_, s)| *s);
            self.error(
                Diagnostic::error(codes::PATH, span, format!("the path of {owner} needs at least 2 points, found {}", points.len()))
                    .label("too few points")
                    .hint("give an origin and an insertion on different bodies: `path pelvis [..] m, femur [..] m;`"),
            );
        } else if ok && out.windows(2).all(|w| w[0].frame == w[1].frame) {
            let frame = out.first().map(|p| p.frame);
            let fname = match frame {
                Some(FrameRef::Body(b)) => self
                    .bodies
                    .get(b.index())
                    .map(|s| s.def.name.name.clone())
                    .unwrap_or_default(),
                _ => "ground".to_string(),
            };
            let span = el.paths.first().map_or(el.name.span, |(_, s)| *s);
            self.error(
                Diagnostic::error(
                    codes::PATH,
                    span,
                    format!("{owner} spans no joint: all its points are on `{fname}`"),
                )
                .label("every point on one body")
                .hint("attach one end to another body, so that the element crosses a joint"),
            );
        }
        out
    }

    fn muscle(
        &mut self,
        el: &'a ast::ElementDef,
        stress: ExprId,
        default_weight: ExprId,
    ) -> Muscle {
        let owner = format!("muscle `{}`", el.name.name);
        let path = self.path(el, "muscle");
        if let Some(law) = el.laws.first() {
            self.error(
                Diagnostic::error(
                    codes::STATEMENT,
                    law.span,
                    format!("{owner} takes no `law`"),
                )
                .label("a muscle's force is its activation times its isometric force")
                .hint("give `pcsa` or `max_force`; `law` is for ligaments"),
            );
        }
        let props = self.props(&el.props, &["pcsa", "max_force", "weight"], &owner);
        let max_force = match (props.get("pcsa"), props.get("max_force")) {
            (Some(p), None) => {
                let a = self.constant(
                    &p.value,
                    Ty::scalar(Dim::AREA),
                    "the cross-section of a muscle",
                );
                self.deferred
                    .push((a, Deferred::Positive("a muscle's cross-section", Dim::AREA)));
                self.push(
                    Ex::Bin(BinOp::Mul, a, stress),
                    Ty::scalar(Dim::FORCE),
                    p.span,
                )
            }
            (None, Some(p)) => {
                let f = self.constant(
                    &p.value,
                    Ty::scalar(Dim::FORCE),
                    "the isometric force of a muscle",
                );
                self.deferred.push((
                    f,
                    Deferred::Positive("a muscle's isometric force", Dim::FORCE),
                ));
                f
            }
            (Some(a), Some(b)) => {
                self.error(
                    Diagnostic::error(codes::STATEMENT, b.key.span, format!("{owner} has both `pcsa` and `max_force`"))
                        .label("second strength")
                        .note(a.key.span, "`pcsa` given here")
                        .hint("give one: the isometric force is `pcsa · muscle_stress`, or `max_force` directly"),
                );
                self.err
            }
            (None, None) => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        el.name.span,
                        format!("{owner} needs `pcsa` or `max_force`"),
                    )
                    .label("strength missing")
                    .hint("add e.g. `pcsa 10 cm^2;` or `max_force 500 N;`"),
                );
                self.err
            }
        };
        let weight = match props.get("weight") {
            Some(p) => {
                let id = self.constant(&p.value, Ty::scalar(Dim::NONE), "a muscle's weight");
                // Stage 2 divides by it: zero, negative or NaN has no meaning.
                self.deferred
                    .push((id, Deferred::Positive("a muscle's weight", Dim::NONE)));
                id
            }
            None => default_weight,
        };
        Muscle {
            name: el.name.name.clone(),
            span: el.span,
            path,
            max_force,
            weight,
        }
    }

    fn ligament(&mut self, el: &'a ast::ElementDef) -> Ligament {
        let owner = format!("ligament `{}`", el.name.name);
        let path = self.path(el, "ligament");
        let props = self.props(&el.props, &["slack_length", "ref_strain"], &owner);
        let slack = match (props.get("slack_length"), props.get("ref_strain")) {
            (Some(p), None) => {
                let id = self.constant(&p.value, Ty::scalar(Dim::LENGTH), "a slack length");
                self.deferred
                    .push((id, Deferred::Positive("a slack length", Dim::LENGTH)));
                SlackSpec::Length(id)
            }
            (None, Some(p)) => SlackSpec::RefStrain(self.constant(
                &p.value,
                Ty::scalar(Dim::NONE),
                "a reference strain",
            )),
            (Some(a), Some(b)) => {
                let (first, second) = if a.span.lo < b.span.lo {
                    (a, b)
                } else {
                    (b, a)
                };
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        second.key.span,
                        format!("{owner} has both `slack_length` and `ref_strain`"),
                    )
                    .label("second slack specification")
                    .note(first.key.span, "first given here")
                    .hint("give one of them"),
                );
                SlackSpec::Length(self.err)
            }
            (None, None) => {
                self.error(
                    Diagnostic::error(codes::STATEMENT, el.name.span, format!("{owner} needs `slack_length` or `ref_strain`"))
                        .label("slack length missing")
                        .hint("add e.g. `slack_length 30 mm;` or `ref_strain 0.02;` (the strain in the initial pose)"),
                );
                SlackSpec::Length(self.err)
            }
        };
        let law = match el.laws.as_slice() {
            [] => {
                self.error(
                    Diagnostic::error(codes::STATEMENT, el.name.span, format!("{owner} has no `law`"))
                        .label("force law missing")
                        .hint("add e.g. `law blankevoort(stiffness = 5000 N, spread = 0.03, damping = 3 N*s/m);` (from `stdlib/ligaments.hil`)"),
                );
                None
            }
            [law, rest @ ..] => {
                if let Some(second) = rest.first() {
                    self.error(
                        Diagnostic::error(
                            codes::STATEMENT,
                            second.span,
                            format!("{owner} has two laws"),
                        )
                        .label("second law")
                        .note(law.span, "first law")
                        .hint("a ligament has one force law; write a `fn` that combines them"),
                    );
                }
                self.law(law)
            }
        };
        let law = law.unwrap_or(Law {
            func: FnId(u32::MAX),
            inputs: Vec::new(),
            args: Vec::new(),
            span: el.span,
        });
        if law.func.0 == u32::MAX {
            self.err_uses += 1;
        }
        Ligament {
            name: el.name.name.clone(),
            span: el.span,
            path,
            slack,
            law,
        }
    }

    fn law(&mut self, call: &'a ast::LawCall) -> Option<Law> {
        let f = self.lookup_kind(&call.func, "function", |s| {
            if let Sym::Fn(f) = s { Some(f) } else { None }
        });
        let Some(f) = f else {
            if !self.scope.contains_key(call.func.name.as_str())
                && (call.func.name == "blankevoort" || call.func.name == "linear_spring")
                && let Some(last) = self.diags.last_mut()
            {
                last.hints.push(
                    "it is in the standard library: add `import \"stdlib/ligaments.hil\";`"
                        .to_string(),
                );
            }
            for a in &call.args {
                let _ = self.lower(&a.value, &Ctx::ITEM);
            }
            return None;
        };
        let params = self.fns[f.index()].params.clone();
        let decl = self.fns[f.index()].def.name.span;
        let fname = call.func.name.clone();
        let mut inputs = Vec::new();
        let mut ok = true;
        for (name, ty, span) in &params {
            let Some(input) = LawInput::from_name(name) else {
                break;
            };
            if let Some(ty) = ty
                && *ty != Ty::scalar(input.dim())
            {
                self.error(
                    Diagnostic::error(
                        codes::DIMENSION,
                        call.func.span,
                        format!(
                            "expected `{name}` of law `{fname}` to be {}, found {}",
                            input.dim().name(),
                            ty.describe()
                        ),
                    )
                    .label("used as a force law here")
                    .note(
                        *span,
                        format!("the compiler supplies `{name}` as {}", input.dim().name()),
                    ),
                );
                ok = false;
            }
            inputs.push(input);
        }
        let bound = self.bind_args(&fname, &params, inputs.len(), &call.args, call.span, decl);
        let bound = bound?;
        let mut args = Vec::new();
        for (a, (pname, pty, _)) in bound.iter().zip(params.iter().skip(inputs.len())) {
            let r = self.lower(&a.value, &Ctx::ITEM);
            let Some(pty) = pty else {
                ok = false;
                continue;
            };
            let id = self.expect(r, *pty, &a.value, Some(&format!("`{pname}`")));
            let id =
                id.filter(|id| self.require_const(*id, &format!("the law argument `{pname}`")));
            let angle = self.fns[f.index()]
                .angle_params
                .get(
                    params
                        .iter()
                        .position(|(n, _, _)| n == pname)
                        .unwrap_or(usize::MAX),
                )
                .copied()
                .unwrap_or(false);
            let id = id.filter(|id| {
                !angle || self.require_angle(*id, &a.value, &format!("`{pname}` is an angle"))
            });
            match id {
                Some(id) => args.push(id),
                None => ok = false,
            }
        }
        if let Some(ret) = self.fns[f.index()].ret
            && ret != Ty::scalar(Dim::FORCE)
        {
            self.error(
                Diagnostic::error(
                    codes::DIMENSION,
                    call.func.span,
                    format!(
                        "expected a law returning force, found `{fname}` returning {}",
                        ret.describe()
                    ),
                )
                .label("not a force law")
                .note(self.fns[f.index()].def.ret.span(), "declared here"),
            );
            ok = false;
        }
        (ok && self.fns[f.index()].callable).then_some(Law {
            func: f,
            inputs,
            args,
            span: call.span,
        })
    }

    fn contact(&mut self, c: &'a ast::ContactDef) -> Contact {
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

    fn motion_file(&mut self, mo: &'a ast::MotionDef) -> MotionFile {
        let owner = format!("motion `{}`", mo.name.name);
        let dir = super::files::dir_of(&self.src.file(mo.span.file).name).to_string();
        let resolved_path = super::files::join(&dir, &mo.path.value);
        let mut maps: Vec<ColumnMap> = Vec::new();
        for m in &mo.maps {
            let Some(c) = self.lookup_kind(&m.coord, "coordinate", |s| {
                if let Sym::Coord(c) = s { Some(c) } else { None }
            }) else {
                continue;
            };
            if let Some(first) = maps.iter().find(|x| x.coord == c) {
                let first = first.span;
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        m.coord.span,
                        format!("`{}` is mapped twice in {owner}", m.coord.name),
                    )
                    .label("second mapping")
                    .note(first, "first mapping"),
                );
                continue;
            }
            let slot = &self.coords[c.index()];
            if !matches!(slot.decl, CoordDecl::Free(_)) {
                let kind = if matches!(slot.decl, CoordDecl::Measured) {
                    "measured"
                } else {
                    "driven"
                };
                self.error(
                    Diagnostic::error(
                        codes::SCENARIO,
                        m.coord.span,
                        format!(
                            "expected a free coordinate, found the {kind} coordinate `{}`",
                            m.coord.name
                        ),
                    )
                    .label("a motion prescribes free coordinates")
                    .note(slot.name.span, "declared here"),
                );
                continue;
            }
            let dim = slot.dim.unwrap_or(Dim::NONE);
            let (factor, udim) = match &m.unit {
                Some(u) => match self.unit(u) {
                    Some(x) => x,
                    None => continue,
                },
                None => (1.0, dim),
            };
            if udim != dim {
                let shown = m.unit.as_ref().map(|u| self.text(u.span)).unwrap_or("");
                self.error(
                    Diagnostic::error(
                        codes::DIMENSION,
                        m.unit.as_ref().map_or(m.span, |u| u.span),
                        format!("expected {}, found {}", dim.name(), udim.name()),
                    )
                    .label(format!("`{}` is {}", m.coord.name, super::dim_word(dim)))
                    .hint(format!(
                        "`{shown}` is a unit of {}; use e.g. `{}`",
                        udim.name(),
                        if dim.is_none() { "deg" } else { "mm" }
                    )),
                );
                continue;
            }
            maps.push(ColumnMap {
                coord: c,
                column: m.column.name.clone(),
                scale: if m.negate { -factor } else { factor },
                span: m.span,
            });
        }
        let props = self.props(&mo.props, &["smooth"], &owner);
        let smooth = props.get("smooth").map(|p| {
            let id = self.constant(&p.value, Ty::scalar(Dim::FREQUENCY), "a smoothing cut-off");
            self.deferred.push((
                id,
                Deferred::Positive("a smoothing cut-off", Dim::FREQUENCY),
            ));
            id
        });
        MotionFile {
            name: mo.name.name.clone(),
            span: mo.span,
            path: mo.path.value.clone(),
            resolved_path,
            maps,
            smooth,
        }
    }

    fn scenario(&mut self, s: &'a ast::ScenarioDef, model_span: Span) -> Scenario {
        use ast::ScenarioStmt as St;
        let owner = format!("scenario `{}`", s.name.name);
        let mut kind: Option<(ScenarioKind, Span)> = None;
        let mut step: Option<(ExprId, Span)> = None;
        let mut cycle: Option<(ExprId, Span)> = None;
        let mut rig: Option<(RigId, Span)> = None;
        let mut integrator: Option<(Integrator, Span)> = None;
        let mut initial: Vec<(CoordId, ExprId)> = Vec::new();
        let mut sets: Vec<(ParamId, ExprId)> = Vec::new();
        let once = |ck: &mut Checker<'a>, first: Option<Span>, span: Span, what: &str| -> bool {
            if let Some(first) = first {
                ck.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        span,
                        format!("{what} is given twice in {owner}"),
                    )
                    .label("second time")
                    .note(first, "first given here"),
                );
                return false;
            }
            true
        };
        for st in &s.stmts {
            match st {
                St::Forward { span, .. } | St::Inverse { span, .. } if kind.is_some() => {
                    once(
                        self,
                        kind.as_ref().map(|k| k.1),
                        *span,
                        "the analysis (`forward` or `inverse`)",
                    );
                }
                St::Forward { duration, span } => {
                    let id =
                        self.constant(duration, Ty::scalar(Dim::TIME), "a scenario's duration");
                    self.deferred
                        .push((id, Deferred::Positive("a scenario's duration", Dim::TIME)));
                    kind = Some((ScenarioKind::Forward { duration: id }, *span));
                }
                St::Inverse { motion, span } => {
                    let m = self.lookup_kind(motion, "motion", |x| {
                        if let Sym::Motion(m) = x {
                            Some(m)
                        } else {
                            None
                        }
                    });
                    let m = m.unwrap_or_else(|| {
                        self.err_uses += 1;
                        MotionId(u32::MAX)
                    });
                    kind = Some((ScenarioKind::Inverse { motion: m }, *span));
                }
                St::Initial { coord, value, span } => {
                    let Some(c) = self.lookup_kind(coord, "coordinate", |x| {
                        if let Sym::Coord(c) = x { Some(c) } else { None }
                    }) else {
                        continue;
                    };
                    if !matches!(self.coords[c.index()].decl, CoordDecl::Free(_)) {
                        self.error(
                            Diagnostic::error(
                                codes::SCENARIO,
                                coord.span,
                                format!("expected a free coordinate, found `{}`", coord.name),
                            )
                            .label("only free coordinates have initial values")
                            .note(self.coords[c.index()].name.span, "declared here"),
                        );
                        continue;
                    }
                    if let Some((_, _)) = initial.iter().find(|(x, _)| *x == c) {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                *span,
                                format!("`initial {}` is given twice in {owner}", coord.name),
                            )
                            .label("second time"),
                        );
                        continue;
                    }
                    let dim = self.coords[c.index()].dim.unwrap_or(Dim::NONE);
                    let id = self.constant(
                        value,
                        Ty::scalar(dim),
                        &format!("the initial value of `{}`", coord.name),
                    );
                    if dim.is_none()
                        && id != self.err
                        && !self.require_angle(
                            id,
                            value,
                            &format!("the initial value of `{}` is an angle", coord.name),
                        )
                    {
                        continue;
                    }
                    initial.push((c, id));
                }
                St::Set { param, value, span } => {
                    let Some(p) = self.lookup_kind(param, "parameter", |x| {
                        if let Sym::Param(p) = x { Some(p) } else { None }
                    }) else {
                        continue;
                    };
                    if sets.iter().any(|(x, _)| *x == p) {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                *span,
                                format!("`set {}` is given twice in {owner}", param.name),
                            )
                            .label("second time"),
                        );
                        continue;
                    }
                    let Some(ty) = self.params[p.index()].ty else {
                        continue;
                    };
                    let id = self.constant(value, ty, &format!("the value of `{}`", param.name));
                    if self.params[p.index()].kind == Kind::Angle
                        && id != self.err
                        && !self.require_angle(id, value, &format!("`{}` is an angle", param.name))
                    {
                        continue;
                    }
                    sets.push((p, id));
                }
                St::Word { key, value, span } => match key.name.as_str() {
                    "rig" => {
                        if !once(self, rig.map(|r| r.1), *span, "`rig`") {
                            continue;
                        }
                        if let Some(r) = self.lookup_kind(value, "rig", |x| {
                            if let Sym::Rig(r) = x { Some(r) } else { None }
                        }) {
                            rig = Some((r, *span));
                        }
                    }
                    _ => {
                        if !once(self, integrator.map(|i| i.1), *span, "`integrator`") {
                            continue;
                        }
                        match Integrator::from_name(&value.name) {
                            Some(i) => integrator = Some((i, *span)),
                            None => {
                                let mut d = Diagnostic::error(
                                    codes::SCENARIO,
                                    value.span,
                                    format!("unknown integrator `{}`", value.name),
                                )
                                .label("not an integrator");
                                d = match suggest(&value.name, Integrator::NAMES.iter().copied()) {
                                    Some(x) => d.hint(format!("did you mean `{x}`?")),
                                    None => d.hint(format!(
                                        "integrators: {}",
                                        Integrator::NAMES
                                            .iter()
                                            .map(|n| format!("`{n}`"))
                                            .collect::<Vec<_>>()
                                            .join(", ")
                                    )),
                                };
                                self.error(d);
                            }
                        }
                    }
                },
                St::Value { key, value, span } => match key.name.as_str() {
                    "step" | "cycle" => {
                        let slot = if key.name == "step" { &step } else { &cycle };
                        if !once(self, slot.map(|x| x.1), *span, &format!("`{}`", key.name)) {
                            continue;
                        }
                        let id = self.constant(
                            value,
                            Ty::scalar(Dim::TIME),
                            &format!(
                                "the {}",
                                if key.name == "step" {
                                    "model step"
                                } else {
                                    "control cycle"
                                }
                            ),
                        );
                        if key.name == "step" {
                            step = Some((id, value.span));
                        } else {
                            cycle = Some((id, value.span));
                        }
                    }
                    other => {
                        let mut d = Diagnostic::error(
                            codes::STATEMENT,
                            key.span,
                            format!("unknown scenario statement `{other}`"),
                        )
                        .label("not a scenario statement");
                        let words = [
                            "step",
                            "cycle",
                            "rig",
                            "integrator",
                            "initial",
                            "set",
                            "forward",
                            "inverse",
                        ];
                        d = match suggest(other, words) {
                            Some(x) => d.hint(format!("did you mean `{x}`?")),
                            None => d.hint("a scenario takes `forward for T;` or `inverse motion M;`, `step`, `cycle`, `rig`, `integrator`, `initial` and `set`"),
                        };
                        self.error(d);
                    }
                },
            }
        }
        let kind = match kind {
            Some((k, _)) => k,
            None => {
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        s.name.span,
                        format!("{owner} says neither `forward` nor `inverse`"),
                    )
                    .label("analysis missing")
                    .hint("add `forward for 10 s;` or `inverse motion NAME;`"),
                );
                ScenarioKind::Forward { duration: self.err }
            }
        };
        let step_id = match step {
            Some((id, _)) => id,
            None => self.num(1e-3, Dim::TIME, model_span),
        };
        let cycle_id = cycle.map_or(step_id, |c| c.0);
        self.deferred
            .push((step_id, Deferred::Positive("the model step", Dim::TIME)));
        if let Some((c, span)) = cycle {
            self.deferred
                .push((c, Deferred::Positive("the control cycle", Dim::TIME)));
            self.step_cycle.push((step_id, c, span, step.map(|s| s.1)));
        }
        Scenario {
            name: s.name.name.clone(),
            span: s.span,
            kind,
            step: step_id,
            cycle: cycle_id,
            rig: rig.map(|r| r.0),
            // Explicit Euler is the default: the scheme the reference results used.
            integrator: integrator.map_or(Integrator::Euler, |i| i.0),
            initial,
            sets,
        }
    }

    fn outputs(&mut self, m: &'a ast::ModelDef) -> Vec<Output> {
        let mut out: Vec<Output> = Vec::new();
        let mut names: HashMap<&'a str, Span> = HashMap::new();
        for item in &m.items {
            let ModelItem::Output(o) = item else { continue };
            if let Some(first) = names.get(o.name.name.as_str()) {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        o.name.span,
                        format!("output `{}` is defined twice", o.name.name),
                    )
                    .label("second definition")
                    .note(first, "first defined here"),
                );
                continue;
            }
            names.insert(&o.name.name, o.name.span);
            let r = self
                .lower(&o.value, &Ctx::OUTPUT)
                .filter(|t| self.runtime_queries_alone(t.id));
            let frame = match &o.frame {
                Some(f) => self.frame(f).unwrap_or(FrameRef::Ground),
                None => FrameRef::Ground,
            };
            let angle = r.is_some_and(|r| self.kind(r.id) == Kind::Angle);
            let expr = self.or_err(r.map(|r| r.id));
            out.push(Output {
                name: o.name.name.clone(),
                span: o.span,
                expr,
                frame,
                angle,
            });
        }
        out
    }

    /// Whether every quantity the runtime fills (`force`/`activation` of a
    /// muscle, `reaction`/`reaction_moment` of a joint: they need static
    /// optimisation or loop forces, which the compiled code does not have)
    /// is a whole output, as the compiler requires; otherwise reports the
    /// first one found inside the expression.
    fn runtime_queries_alone(&mut self, root: ExprId) -> bool {
        let runtime = |ex: &Ex| {
            matches!(
                ex,
                Ex::Query(
                    Query::MuscleForce(_)
                        | Query::Activation(_)
                        | Query::ReactionForce(_)
                        | Query::ReactionMoment(_)
                )
            )
        };
        if runtime(self.exprs.get(root)) {
            return true;
        }
        let has_query = |c: &Checker, id: ExprId| {
            c.flags
                .get(id.index())
                .is_some_and(|f| f & super::expr::QUERY != 0)
        };
        let mut stack = vec![root];
        let mut seen = vec![false; self.exprs.len()];
        while let Some(id) = stack.pop() {
            if seen.get(id.index()).copied().unwrap_or(true) || !has_query(self, id) {
                continue;
            }
            seen[id.index()] = true;
            let ex = self.exprs.get(id);
            if !runtime(ex) {
                stack.extend(ex.operands());
                continue;
            }
            let span = self.exprs.span(id);
            let query = self.src.text(span).to_string();
            let why = match ex {
                Ex::Query(Query::MuscleForce(_) | Query::Activation(_)) => {
                    "a muscle's force and activation come from static optimisation"
                }
                _ => "a joint's reaction needs the muscle tensions and loop forces",
            };
            self.error(
                Diagnostic::error(codes::WRONG_KIND, span, format!("expected `{query}` as a whole output, found it inside an expression"))
                    .label("filled in by the runtime, not computed")
                    .hint(format!(
                        "{why}, which the compiled model does not have; record it on its own with `output NAME = {query};` and combine the recorded channels after the run"
                    )),
            );
            return false;
        }
        true
    }
}
