//! Expressions: names resolved, types (shape and dimension) inferred, units
//! converted to SI, lowered into the model's arena.
//!
//! Each lowered node also gets flags saying whether it depends on time,
//! coordinates, splines or queries, so that a context that needs a constant
//! (a mass) or a function of time only (a driven coordinate) can say exactly
//! which name broke the rule. Left-leaning operator chains (`a + b + … + z`,
//! the shape the parser gives) are walked iteratively; all other nesting is
//! bounded by [`MAX_DEPTH`].

use super::{Checker, QUERIES, R, Sym, TE, builtin_names};
use crate::ast::{self, BinaryOp, Expr, ExprKind, Ident, UnaryOp};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::{Dim, angle_power, lookup_unit, unit_words};

/// Deepest nesting (other than left-leaning operator chains) the checker
/// follows; deeper expressions are reported.
pub const MAX_DEPTH: usize = 200;

pub(crate) const TIME: u8 = 1;
pub(crate) const COORD: u8 = 2;
pub(crate) const SPLINE: u8 = 4;
pub(crate) const QUERY: u8 = 8;

/// What a dimensionless quantity is known to be. Internally an angle is a
/// number of radians, so the dimension alone cannot tell `135 deg` from a
/// bare `135`; the kind can, and where an angle is due a [`Kind::Plain`]
/// number is an error ([`Checker::require_angle`]) instead of silently
/// radians. Kinds are tracked for every expression and matter only for
/// dimensionless ones.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub(crate) enum Kind {
    /// Written without a unit: number literals, `pi`, arithmetic of them
    /// (not functions of them: `sin(0.5)` is [`Kind::Other`]) and
    /// parameters defined by such.
    Plain,
    /// An angle: a number with `deg` or `rad`, a rotational coordinate, a
    /// parameter, argument, return value or table column declared as an
    /// angle, `asin`/`acos`/`atan`/`atan2`, and products of an angle with
    /// numbers.
    Angle,
    /// Anything else (`sin(q)`, a ratio of lengths, a strain, a length, …).
    Other,
}

impl Kind {
    /// The kind of `a + b` (also of `min`, `max`, the branches of `if`, the
    /// components of a vector). A plain number beside an angle is reported
    /// where the two meet; the sum is then an angle.
    pub(crate) fn sum(a: Kind, b: Kind) -> Kind {
        match (a, b) {
            _ if a == b => a,
            (Kind::Angle, _) | (_, Kind::Angle) => Kind::Angle,
            _ => Kind::Other,
        }
    }

    /// The kind of `a * b`: an angle times a number is an angle, an angle
    /// squared is not.
    pub(crate) fn product(a: Kind, b: Kind) -> Kind {
        match (a, b) {
            (Kind::Angle, Kind::Angle) => Kind::Other,
            (Kind::Angle, _) | (_, Kind::Angle) => Kind::Angle,
            (Kind::Plain, Kind::Plain) => Kind::Plain,
            _ => Kind::Other,
        }
    }

    /// The kind of `a / b`.
    pub(crate) fn quotient(a: Kind, b: Kind) -> Kind {
        match (a, b) {
            (Kind::Angle, Kind::Angle) | (_, Kind::Angle) => Kind::Other,
            (Kind::Angle, _) => Kind::Angle,
            (Kind::Plain, Kind::Plain) => Kind::Plain,
            _ => Kind::Other,
        }
    }

    /// The kind of a quantity written with `unit`: an angle if the unit holds
    /// the angle once (`deg`, `rad`, `deg/s`), otherwise [`Kind::Other`].
    pub(crate) fn of_unit(unit: &ast::Unit) -> Kind {
        let power: i32 = unit
            .factors
            .iter()
            .map(|f| {
                let p = angle_power(&f.name) * f.power;
                if f.divide { -p } else { p }
            })
            .sum();
        if power == 1 { Kind::Angle } else { Kind::Other }
    }
}

/// Whether a type name declares an angle (`angle`, `angle3`, `deg`, `rad`).
pub(crate) fn type_is_angle(t: &ast::TypeName) -> bool {
    match t {
        ast::TypeName::One(_) => false,
        ast::TypeName::Unit(u) => {
            matches!(u.factors.as_slice(), [f] if f.power == 1 && !f.divide
                && matches!(f.name.as_str(), "angle" | "angle3" | "deg" | "rad"))
        }
    }
}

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

/// A number literal, a list of them or their negation, without a unit: the
/// spelling that gets a "did you mean `0.05 m`?" hint.
pub(crate) fn is_bare_literal(e: &Expr) -> bool {
    let e = strip_sign(e);
    match &e.kind {
        ExprKind::Number { unit: None, .. } => true,
        ExprKind::List { items, unit: None } => {
            items.len() <= 9
                && items
                    .iter()
                    .all(|i| matches!(strip_sign(i).kind, ExprKind::Number { unit: None, .. }))
        }
        _ => false,
    }
}

/// `e` without the minus signs and parentheses around it.
fn strip_sign(mut e: &Expr) -> &Expr {
    loop {
        match &e.kind {
            ExprKind::Unary {
                op: UnaryOp::Neg,
                operand,
            } => e = operand,
            ExprKind::Paren(inner) => e = inner,
            _ => return e,
        }
    }
}

/// The text of a bare literal without its parentheses, so that a unit can
/// follow it: `(135)` → `135`, `-(30)` → `-30`.
pub(crate) fn without_parens(text: &str) -> String {
    text.chars().filter(|c| !matches!(c, '(' | ')')).collect()
}

/// `e` without the parentheses around it.
fn strip_parens(mut e: &Expr) -> &Expr {
    while let ExprKind::Paren(inner) = &e.kind {
        e = inner;
    }
    e
}

/// Whether `e` is written with numbers without units and `pi` alone
/// (`2 * 67.5`, `pi / 2`): a number that names no unit.
fn numbers_only(e: &Expr) -> bool {
    let mut stack = vec![e];
    while let Some(e) = stack.pop() {
        match &e.kind {
            ExprKind::Number { unit: None, .. } => {}
            ExprKind::Name(n) if n.name == "pi" => {}
            ExprKind::Unary { operand, .. } | ExprKind::Paren(operand) => stack.push(operand),
            ExprKind::Binary {
                op: BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div | BinaryOp::Pow,
                lhs,
                rhs,
            } => {
                stack.push(lhs);
                stack.push(rhs);
            }
            ExprKind::List { items, unit: None } => stack.extend(items),
            _ => return false,
        }
    }
    true
}

/// The integer an exponent literal spells (`2`, `-1`, `(3)`), if any.
fn int_literal(e: &Expr) -> Option<i32> {
    let mut sign = 1;
    let mut e = e;
    loop {
        match &e.kind {
            ExprKind::Number {
                value, unit: None, ..
            } if value.fract() == 0.0 && value.abs() <= 64.0 => return Some(sign * *value as i32),
            ExprKind::Unary {
                op: UnaryOp::Neg,
                operand,
            } => {
                sign = -sign;
                e = operand;
            }
            ExprKind::Paren(inner) => e = inner,
            _ => return None,
        }
    }
}

fn shape_word(s: Shape) -> &'static str {
    match s {
        Shape::Scalar => "a scalar",
        Shape::Vec3 => "a 3-vector",
        Shape::Mat3 => "a 3×3 matrix",
        Shape::Bool => "a condition",
    }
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

    /// The kind of a new node, from its operands' kinds.
    fn node_kind(&self, ex: &Ex) -> Kind {
        let k = |id: &ExprId| self.kind(*id);
        match ex {
            Ex::Num(_) => Kind::Plain,
            Ex::Param(p) => self.params.get(p.index()).map_or(Kind::Other, |s| s.kind),
            Ex::Coord(c) => match self.coords.get(c.index()).and_then(|s| s.dim) {
                Some(d) if d.is_none() => Kind::Angle,
                _ => Kind::Other,
            },
            // A vector is an angle (or plain) only if all of it is.
            Ex::Vec3(c) if k(&c[0]) == k(&c[1]) && k(&c[1]) == k(&c[2]) => k(&c[0]),
            Ex::Neg(a) => k(a),
            Ex::Component(a, i) => match self.exprs.get(*a) {
                Ex::Vec3(c) => c.get(*i as usize).map_or(Kind::Other, k),
                _ => k(a),
            },
            Ex::Bin(op, a, b) => match op {
                BinOp::Add | BinOp::Sub => Kind::sum(k(a), k(b)),
                BinOp::Mul => Kind::product(k(a), k(b)),
                BinOp::Div => Kind::quotient(k(a), k(b)),
                BinOp::Pow if k(a) == Kind::Plain && k(b) == Kind::Plain => Kind::Plain,
                _ => Kind::Other,
            },
            Ex::PowI(a, 1) => k(a),
            Ex::PowI(a, _) if k(a) == Kind::Plain => Kind::Plain,
            Ex::Builtin(b, args) => match b {
                Builtin::Asin | Builtin::Acos | Builtin::Atan | Builtin::Atan2 => Kind::Angle,
                Builtin::Abs => args.first().map_or(Kind::Other, k),
                Builtin::Min | Builtin::Max => {
                    args.iter().map(k).reduce(Kind::sum).unwrap_or(Kind::Other)
                }
                // `sin(30)` may be meant: `sin` takes plain numbers too.
                _ => Kind::Other,
            },
            Ex::Call(f, _) => match self.fns.get(f.index()) {
                Some(s) if s.ret_angle => Kind::Angle,
                _ => Kind::Other,
            },
            Ex::If(_, a, b) => Kind::sum(k(a), k(b)),
            Ex::Spline { table, column, .. } => {
                match self
                    .tables
                    .get(table.index())
                    .and_then(|t| t.angle_columns.get(*column as usize))
                {
                    Some(true) => Kind::Angle,
                    _ => Kind::Other,
                }
            }
            _ => Kind::Other,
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

    /// A unit's factor to SI and dimension; reports unknown words.
    pub(crate) fn unit(&mut self, u: &ast::Unit) -> Option<(f64, Dim)> {
        let mut factor = 1.0;
        let mut dim = Dim::NONE;
        let mut ok = true;
        for f in &u.factors {
            let Some((k, d)) = lookup_unit(&f.name) else {
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_UNIT,
                    f.span,
                    format!("unknown unit `{}`", f.name),
                )
                .label("not a unit");
                if let Some(s) = suggest(&f.name, unit_words()) {
                    diag = diag.hint(format!("did you mean `{s}`?"));
                }
                if let Some(e) = self.scope.get(f.name.as_str()) {
                    diag = diag.hint(format!(
                        "`{}` is a {}; multiply with `*` to use it",
                        f.name,
                        e.sym.kind()
                    ));
                } else if suggest(&f.name, unit_words()).is_none() {
                    diag = diag.hint("units: m, cm, mm, kg, g, s, ms, N, Nm, Pa, kPa, MPa, GPa, rad, deg, Hz, combined with `*`, `/`, `^`");
                }
                self.error(diag);
                ok = false;
                continue;
            };
            let Some(dp) = d.pow(f.power) else {
                self.error(
                    Diagnostic::error(
                        codes::UNKNOWN_UNIT,
                        f.span,
                        format!("the power of `{}` is too large", f.name),
                    )
                    .label("power too large"),
                );
                ok = false;
                continue;
            };
            let kp = k.powi(f.power);
            if f.divide {
                factor /= kp;
                dim = dim.div(dp);
            } else {
                factor *= kp;
                dim = dim.mul(dp);
            }
        }
        ok.then_some((factor, dim))
    }

    fn number(&mut self, value: f64, unit: Option<&ast::Unit>, span: Span) -> R {
        let (factor, dim) = match unit {
            Some(u) => self.unit(u)?,
            None => (1.0, Dim::NONE),
        };
        let v = value * factor;
        if !v.is_finite() {
            self.error(
                Diagnostic::error(codes::NOT_FINITE, span, "number too large")
                    .label("beyond the range of a 64-bit float"),
            );
            return None;
        }
        let n = self.te(Ex::Num(v), Ty::scalar(dim), span)?;
        if let Some(u) = unit {
            self.set_kind(n.id, Kind::of_unit(u));
        }
        Some(n)
    }

    /// `r` times a unit of kind `kind` (a call's trailing unit, a list's
    /// unit).
    pub(crate) fn scale(&mut self, r: R, u: Option<(f64, Dim)>, kind: Kind, span: Span) -> R {
        let (r, (k, d)) = (r?, u?);
        if let Ex::Num(v) = self.exprs.get(r.id) {
            let v = *v * k;
            let kind = Kind::product(self.kind(r.id), kind);
            let n = self.te(
                Ex::Num(v),
                Ty {
                    shape: r.ty.shape,
                    dim: r.ty.dim.mul(d),
                },
                span,
            )?;
            self.set_kind(n.id, kind);
            return Some(n);
        }
        if r.ty.shape == Shape::Bool {
            self.error(
                Diagnostic::error(codes::SHAPE, span, "expected a number, found a condition")
                    .label("a condition takes no unit"),
            );
            return None;
        }
        let n = self.num(k, d, span);
        self.set_kind(n, kind);
        self.te(
            Ex::Bin(BinOp::Mul, n, r.id),
            Ty {
                shape: r.ty.shape,
                dim: r.ty.dim.mul(d),
            },
            span,
        )
    }

    pub(crate) fn name(&mut self, id: &'a Ident, cx: &Ctx) -> R {
        let name = id.name.as_str();
        if let Some(l) = cx.locals.iter().rev().find(|l| l.name == name) {
            let ty = l.ty?;
            let r = self.te(Ex::Local(l.slot), ty, id.span)?;
            self.set_kind(r.id, l.kind);
            return Some(r);
        }
        match name {
            "t" => {
                if cx.in_fn || cx.in_param {
                    let (what, fix) = if cx.in_fn {
                        ("a function", "pass the time in as an argument")
                    } else {
                        (
                            "a parameter",
                            "a parameter is a constant; use `t` in a `driven` coordinate or a `by` amount",
                        )
                    };
                    self.error(
                        Diagnostic::error(
                            codes::NOT_CONSTANT,
                            id.span,
                            format!("{what} cannot depend on the time `t`"),
                        )
                        .label("time used here")
                        .hint(fix),
                    );
                    return None;
                }
                return self.te(Ex::Time, Ty::scalar(Dim::TIME), id.span);
            }
            "pi" => {
                return self.te(
                    Ex::Num(std::f64::consts::PI),
                    Ty::scalar(Dim::NONE),
                    id.span,
                );
            }
            "ground" => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        "expected a value, found the frame `ground`",
                    )
                    .label("a frame, not a value"),
                );
                return None;
            }
            _ => {}
        }
        let Some(entry) = self.scope.get(name).copied() else {
            return self.unknown_value(id, cx);
        };
        match entry.sym {
            Sym::Param(p) => {
                let ty = self.params.get(p.index())?.ty?;
                self.te(Ex::Param(p), ty, id.span)
            }
            Sym::Coord(c) => {
                if cx.in_fn || cx.in_param {
                    let (what, fix) = if cx.in_fn {
                        ("a function", format!("pass `{name}` in as an argument"))
                    } else {
                        ("a parameter", "a parameter is a constant; use coordinates in `by` amounts, path points and outputs".to_string())
                    };
                    self.error(
                        Diagnostic::error(
                            codes::NOT_CONSTANT,
                            id.span,
                            format!("{what} cannot depend on the coordinate `{name}`"),
                        )
                        .label("coordinate used here")
                        .hint(fix),
                    );
                    return None;
                }
                let dim = self.coords.get(c.index())?.dim?;
                self.coord_uses.push(c);
                self.te(Ex::Coord(c), Ty::scalar(dim), id.span)
            }
            Sym::Fn(_) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a value, found the function `{name}`"),
                    )
                    .label("a function")
                    .hint(format!("call it: `{name}(…)`")),
                );
                None
            }
            Sym::Table(_) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a value, found the table `{name}`"),
                    )
                    .label("a table")
                    .hint(format!(
                        "spline one of its columns: `spline({name}.COLUMN, x)`"
                    )),
                );
                None
            }
            other => {
                let mut d = Diagnostic::error(
                    codes::WRONG_KIND,
                    id.span,
                    format!("expected a value, found the {} `{name}`", other.kind()),
                )
                .label(format!("a {}", other.kind()))
                .note(entry.span, "defined here");
                d = match other {
                    Sym::Body(_) => d.hint(format!("a point of a body is a marker, `{name}.MARKER`, or `position({name}, [x, y, z] m)` in an output")),
                    Sym::Joint(_) => d.hint(format!("in an output, `reaction({name})` is the joint's reaction force")),
                    Sym::Muscle(_) | Sym::Ligament(_) => d.hint(format!("in an output, `force({name})` is its tension")),
                    _ => d,
                };
                self.error(d);
                None
            }
        }
    }

    fn unknown_value(&mut self, id: &Ident, cx: &Ctx) -> R {
        let locals: Vec<&str> = cx.locals.iter().map(|l| l.name.as_str()).collect();
        let mut extra: Vec<&'a str> = vec!["t", "pi"];
        if cx.in_fn || cx.in_param {
            extra.clear();
            extra.push("pi");
        }
        let mut cands = self.names_where(|s| matches!(s, Sym::Param(_) | Sym::Coord(_)));
        cands.extend(extra);
        let mut all: Vec<&str> = cands.clone();
        all.extend(locals.iter().copied());
        let mut d = Diagnostic::error(
            codes::UNKNOWN_NAME,
            id.span,
            format!("unknown name `{}`", id.name),
        )
        .label("not found in this model");
        if let Some(s) = suggest(&id.name, all.iter().copied()) {
            d = d.hint(format!("did you mean `{s}`?"));
        } else if lookup_unit(&id.name).is_some() {
            d = d.hint(format!(
                "`{}` is a unit; write it after a number, e.g. `1 {}`",
                id.name, id.name
            ));
        }
        self.error(d);
        None
    }

    fn list(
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

    /// A diagnostic for "expected `want`, found `got`" at `at`, with a unit
    /// hint where a bare literal is given a dimension.
    pub(crate) fn mismatch(&self, want: Ty, got: Ty, at: &Expr) -> Diagnostic {
        if want.shape != got.shape {
            let mut d = Diagnostic::error(
                codes::SHAPE,
                at.span,
                format!("expected {}, found {}", want.describe(), got.describe()),
            );
            if want.shape == Shape::Vec3 && got.shape == Shape::Scalar {
                d = d.hint("write a vector as `[x, y, z] UNIT`");
            }
            return d;
        }
        let mut d = Diagnostic::error(
            codes::DIMENSION,
            at.span,
            format!("expected {}, found {}", want.dim.name(), got.dim.name()),
        );
        if got.dim.is_none() && !want.dim.is_none() && is_bare_literal(at) {
            d = d.hint(format!(
                "did you mean `{} {}`?",
                without_parens(self.text(at.span).trim()),
                want.dim.si_unit()
            ));
        } else if let Some(u) = literal_unit(at) {
            let shown = self.text(u.span);
            let of = if got.dim.is_none() {
                "angle (dimensionless)".to_string()
            } else {
                got.dim.name()
            };
            d = d.hint(if want.dim.is_none() {
                format!("`{shown}` is a unit of {of}; an angle takes `deg` or `rad`, a plain number no unit")
            } else {
                format!("`{shown}` is a unit of {of}; {} is measured in `{}`", want.dim.name(), want.dim.si_unit())
            });
        }
        d
    }

    /// Checks `r` against `want`; reports a mismatch (label: "expected …").
    pub(crate) fn expect(
        &mut self,
        r: R,
        want: Ty,
        at: &Expr,
        what: Option<&str>,
    ) -> Option<ExprId> {
        let label = match what {
            Some(w) => format!(
                "expected {} for {w}",
                if want.shape == Shape::Scalar {
                    want.dim.name()
                } else {
                    want.describe()
                }
            ),
            None => format!(
                "expected {}",
                if want.shape == Shape::Scalar {
                    want.dim.name()
                } else {
                    want.describe()
                }
            ),
        };
        self.expect_labelled(r, want, at, label)
    }

    pub(crate) fn expect_labelled(
        &mut self,
        r: R,
        want: Ty,
        at: &Expr,
        label: String,
    ) -> Option<ExprId> {
        let r = r?;
        if r.ty == want {
            return Some(r.id);
        }
        let d = self.mismatch(want, r.ty, at).label(label);
        self.error(d);
        None
    }

    /// Reports a number written without a unit where an angle is due (a
    /// `fixed` rotation, an initial value of a rotational coordinate, an
    /// argument typed `angle`, …): internally an angle is radians, but a
    /// bare `135` must not silently be 135 rad. `at` is `id` as written;
    /// `label` says why an angle is due. A vector written as a list is
    /// checked component by component. True if `id` may stand for an angle.
    pub(crate) fn require_angle(&mut self, id: ExprId, at: &Expr, label: &str) -> bool {
        if self.kind(id) == Kind::Plain {
            let d = self.plain_number(id, at, label);
            self.error(d);
            return false;
        }
        let mut ok = true;
        if let ExprKind::List { items, unit: None } = &strip_parens(at).kind
            && let Ex::Vec3(c) = self.exprs.get(id).clone()
            && items.len() == c.len()
        {
            for (c, it) in c.iter().zip(items) {
                if self.kind(*c) == Kind::Plain {
                    let d = self.plain_number(*c, it, label);
                    self.error(d);
                    ok = false;
                }
            }
        }
        ok
    }

    /// Reports a number without a unit beside an angle (`q + 0.1`,
    /// `q < 45`, the branches of an `if`, the arguments of `min`): it is
    /// then an angle too and must say its unit. True if neither is such.
    pub(crate) fn plain_beside_angle(&mut self, a: TE, a_at: &Expr, b: TE, b_at: &Expr) -> bool {
        let (plain, at, other) = match (self.kind(a.id), self.kind(b.id)) {
            (Kind::Plain, Kind::Angle) => (a.id, a_at, b_at),
            (Kind::Angle, Kind::Plain) => (b.id, b_at, a_at),
            _ => return true,
        };
        let d = self
            .plain_number(plain, at, "expected an angle, like the other side")
            .note(other.span, "this is an angle");
        self.error(d);
        false
    }

    /// "expected an angle, found a number without a unit" at `at` (the
    /// expression as written, of kind [`Kind::Plain`]), with a hint that
    /// gives it a unit.
    pub(crate) fn plain_number(&self, id: ExprId, at: &Expr, label: &str) -> Diagnostic {
        let text = self.text(at.span).trim();
        let list = matches!(strip_sign(at).kind, ExprKind::List { .. })
            && self.exprs.ty(id).shape == Shape::Vec3;
        let message = if list {
            "expected angles, found numbers without a unit"
        } else {
            "expected an angle, found a number without a unit"
        };
        let mut d = Diagnostic::error(codes::DIMENSION, at.span, message).label(label);
        let param = match &strip_parens(at).kind {
            ExprKind::Name(n) => match self.scope.get(n.name.as_str()).map(|e| e.sym) {
                Some(Sym::Param(p)) => self.params.get(p.index()).map(|s| s.def),
                _ => None,
            },
            _ => None,
        };
        if is_bare_literal(at) {
            d = d.hint(format!("did you mean `{} deg`?", without_parens(text)));
        } else if let Some(def) = param {
            let name = &def.name.name;
            d = d.note(
                def.name.span,
                format!("`{name}` is declared without a unit"),
            );
            d = d.hint(if is_bare_literal(&def.value) {
                format!(
                    "declare it with its unit: `param {name} = {} deg;`",
                    self.text(def.value.span).trim()
                )
            } else {
                format!("give `{name}` its unit, `deg` or `rad`, where it is declared")
            });
        } else if numbers_only(at) {
            let shown = match &strip_parens(at).kind {
                ExprKind::Binary {
                    op: BinaryOp::Mul | BinaryOp::Div | BinaryOp::Pow,
                    ..
                } => text.to_string(),
                _ => format!("({text})"),
            };
            let mut names = Vec::new();
            super::defs::collect_names(at, &mut names);
            d = d.hint(if names.iter().any(|n| n.name == "pi") {
                // Written with `pi`, it is meant in radians.
                format!("give it a unit: `{shown} * 1 rad`")
            } else {
                format!("give it a unit: `{shown} * 1 deg`, or `* 1 rad` if it is in radians")
            });
        } else {
            d = d.hint("multiply by `1 deg`, or by `1 rad` if it is in radians");
        }
        d
    }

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

    /// `a op b op c …` as the parser nests it (leaning left), iteratively.
    fn binary_chain(&mut self, e: &'a Expr, cx: &Ctx, d: usize) -> R {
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
        op: BinaryOp,
        l: R,
        lhs: &'a Expr,
        rhs: &'a Expr,
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        if op == BinaryOp::Pow {
            return self.power(l, lhs, rhs, span, cx, d);
        }
        let r = self.lower_at(rhs, cx, d);
        let (l, r) = (l?, r?);
        let num = |t: Ty| t.shape != Shape::Bool;
        let bop = match op {
            BinaryOp::Add => BinOp::Add,
            BinaryOp::Sub => BinOp::Sub,
            BinaryOp::Mul => BinOp::Mul,
            BinaryOp::Div => BinOp::Div,
            BinaryOp::Pow => BinOp::Pow,
            BinaryOp::Lt => BinOp::Lt,
            BinaryOp::Le => BinOp::Le,
            BinaryOp::Gt => BinOp::Gt,
            BinaryOp::Ge => BinOp::Ge,
            BinaryOp::Eq => BinOp::Eq,
            BinaryOp::Ne => BinOp::Ne,
            BinaryOp::And => BinOp::And,
            BinaryOp::Or => BinOp::Or,
        };
        let sym = op.symbol();
        match op {
            BinaryOp::Add
            | BinaryOp::Sub
            | BinaryOp::Lt
            | BinaryOp::Le
            | BinaryOp::Gt
            | BinaryOp::Ge => {
                let comparison = !matches!(op, BinaryOp::Add | BinaryOp::Sub);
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
                self.te(Ex::Bin(bop, l.id, r.id), ty, span)
            }
            BinaryOp::Mul => {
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
            BinaryOp::Div => {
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
            BinaryOp::Eq | BinaryOp::Ne => {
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
                self.te(Ex::Bin(bop, l.id, r.id), Ty::BOOL, span)
            }
            BinaryOp::And | BinaryOp::Or => {
                let a = self.expect(Some(l), Ty::BOOL, lhs, None);
                let b = self.expect(Some(r), Ty::BOOL, rhs, None);
                let (a, b) = (a?, b?);
                self.te(Ex::Bin(bop, a, b), Ty::BOOL, span)
            }
            BinaryOp::Pow => None,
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

    fn field(&mut self, base: &'a Expr, field: &'a Ident, span: Span, cx: &Ctx, d: usize) -> R {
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

    fn call(&mut self, func: &'a Ident, args: &'a [ast::Arg], span: Span, cx: &Ctx, d: usize) -> R {
        let name = func.name.as_str();
        if let Some(b) = builtin(name) {
            return self.builtin(b, func, args, span, cx, d);
        }
        if name == "spline" {
            return self.spline(func, args, span, cx, d);
        }
        if QUERIES.contains(&name) {
            if !cx.queries {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        func.span,
                        format!("`{name}(…)` is only available in an `output`"),
                    )
                    .label("a quantity of the running simulation")
                    .hint(format!("record it with `output NAME = {name}(…);`")),
                );
                return None;
            }
            return self.query(func, args, span, cx, d);
        }
        match self.scope.get(name).map(|e| (e.sym, e.span)) {
            Some((Sym::Fn(f), _)) => self.user_call(f, func, args, span, cx, d),
            Some((other, at)) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        func.span,
                        format!("expected a function, found the {} `{name}`", other.kind()),
                    )
                    .label("not a function")
                    .note(at, "defined here"),
                );
                None
            }
            None => {
                let mut cands = self.names_where(|s| matches!(s, Sym::Fn(_)));
                cands.extend(builtin_names().iter().copied());
                if cx.queries {
                    cands.extend(QUERIES.iter().copied());
                }
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    func.span,
                    format!("unknown function `{name}`"),
                )
                .label("not found");
                if let Some(s) = suggest(name, cands.iter().copied()) {
                    diag = diag.hint(format!("did you mean `{s}`?"));
                } else if name == "blankevoort" || name == "linear_spring" {
                    diag = diag.hint(
                        "it is in the standard library: add `import \"stdlib/ligaments.hil\";`",
                    );
                }
                self.error(diag);
                None
            }
        }
    }

    /// Matches call arguments to parameters: positional first, then by name.
    /// Returns, per parameter from `skip` on, the argument given for it.
    pub(crate) fn bind_args(
        &mut self,
        fname: &str,
        params: &[(String, Option<Ty>, Span)],
        skip: usize,
        args: &'a [ast::Arg],
        span: Span,
        decl: Span,
    ) -> Option<Vec<&'a ast::Arg>> {
        let rest = params.get(skip..).unwrap_or(&[]);
        let mut bound: Vec<Option<&'a ast::Arg>> = vec![None; rest.len()];
        let mut ok = true;
        let mut seen_named = false;
        let mut pos = 0;
        for a in args {
            match &a.name {
                None => {
                    if seen_named {
                        self.error(
                            Diagnostic::error(
                                codes::ARGUMENTS,
                                a.value.span,
                                "expected a named argument, found a positional one",
                            )
                            .label("after a named argument")
                            .hint("give positional arguments first"),
                        );
                        ok = false;
                        continue;
                    }
                    if pos >= rest.len() {
                        self.error(
                            Diagnostic::error(
                                codes::ARGUMENTS,
                                a.value.span,
                                format!(
                                    "`{fname}` takes {} argument{}, found {}",
                                    rest.len(),
                                    if rest.len() == 1 { "" } else { "s" },
                                    args.len()
                                ),
                            )
                            .label("one too many")
                            .note(decl, "declared here"),
                        );
                        return None;
                    }
                    bound[pos] = Some(a);
                    pos += 1;
                }
                Some(n) => {
                    seen_named = true;
                    match rest.iter().position(|(p, _, _)| *p == n.name) {
                        Some(i) if bound[i].is_some() => {
                            self.error(
                                Diagnostic::error(
                                    codes::ARGUMENTS,
                                    n.span,
                                    format!("argument `{}` given twice", n.name),
                                )
                                .label("second time"),
                            );
                            ok = false;
                        }
                        Some(i) => bound[i] = Some(a),
                        None => {
                            let supplied = params
                                .get(..skip)
                                .unwrap_or(&[])
                                .iter()
                                .any(|(p, _, _)| *p == n.name);
                            let mut diag = Diagnostic::error(
                                codes::ARGUMENTS,
                                n.span,
                                format!("`{fname}` has no parameter `{}`", n.name),
                            )
                            .label("unknown argument")
                            .note(decl, "declared here");
                            if supplied {
                                diag = diag.hint(format!(
                                    "`{}` is supplied by the compiler from the element's state",
                                    n.name
                                ));
                            } else if let Some(s) =
                                suggest(&n.name, rest.iter().map(|(p, _, _)| p.as_str()))
                            {
                                diag = diag.hint(format!("did you mean `{s}`?"));
                            }
                            self.error(diag);
                            ok = false;
                        }
                    }
                }
            }
        }
        let missing: Vec<&str> = rest
            .iter()
            .zip(&bound)
            .filter(|(_, b)| b.is_none())
            .map(|((p, _, _), _)| p.as_str())
            .collect();
        if !missing.is_empty() && ok {
            let list: Vec<String> = missing.iter().map(|m| format!("`{m}`")).collect();
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!(
                        "`{fname}` is missing the argument{} {}",
                        if missing.len() == 1 { "" } else { "s" },
                        list.join(", ")
                    ),
                )
                .label(format!(
                    "{} argument{} given, {} expected",
                    args.len(),
                    if args.len() == 1 { "" } else { "s" },
                    rest.len()
                ))
                .note(decl, "declared here")
                .hint(format!(
                    "add {}",
                    missing
                        .iter()
                        .map(|m| format!("`{m} = …`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
            );
            return None;
        }
        if !ok {
            return None;
        }
        bound.into_iter().collect()
    }

    fn user_call(
        &mut self,
        f: FnId,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let params = self.fns.get(f.index())?.params.clone();
        let decl = self.fns[f.index()].def.name.span;
        let bound = self.bind_args(&func.name, &params, 0, args, span, decl);
        let Some(bound) = bound else {
            for a in args {
                let _ = self.lower_at(&a.value, cx, d);
            }
            return None;
        };
        let mut ids = Vec::with_capacity(bound.len());
        let mut ok = true;
        let def = self.fns[f.index()].def;
        for (i, (a, (pname, pty, _))) in bound.iter().zip(&params).enumerate() {
            let r = self.lower_at(&a.value, cx, d);
            let Some(pty) = pty else {
                ok = false;
                continue;
            };
            let tyname = def
                .params
                .get(i)
                .map(|p| self.text(p.ty.span()))
                .unwrap_or("");
            let label = format!("expected {tyname} for `{pname}`");
            let angle = self.fns[f.index()]
                .angle_params
                .get(i)
                .copied()
                .unwrap_or(false);
            match self.expect_labelled(r, *pty, &a.value, label.clone()) {
                Some(id) if !angle || self.require_angle(id, &a.value, &label) => ids.push(id),
                _ => ok = false,
            }
        }
        if !ok || !self.fns[f.index()].callable {
            return None;
        }
        let ret = self.fns[f.index()].ret?;
        self.te(Ex::Call(f, ids), ret, span)
    }

    fn builtin(
        &mut self,
        b: Builtin,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let name = func.name.as_str();
        if let Some(n) = args.iter().find_map(|a| a.name.as_ref()) {
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    n.span,
                    format!("`{name}` takes no named arguments"),
                )
                .label("named argument"),
            );
            return None;
        }
        let arity = match b {
            Builtin::Atan2
            | Builtin::Min
            | Builtin::Max
            | Builtin::Dot
            | Builtin::Cross
            | Builtin::AxisAngle => 2,
            Builtin::Diag => 3,
            _ => 1,
        };
        let vals: Vec<R> = args
            .iter()
            .map(|a| self.lower_at(&a.value, cx, d))
            .collect();
        if args.len() != arity {
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!(
                        "`{name}` takes {arity} argument{}, found {}",
                        if arity == 1 { "" } else { "s" },
                        args.len()
                    ),
                )
                .label(format!("{} given", args.len())),
            );
            return None;
        }
        let vals: Vec<TE> = vals.into_iter().collect::<Option<Vec<_>>>()?;
        let at = |i: usize| &args[i].value;
        let none = Ty::scalar(Dim::NONE);
        let angle_label = format!("`{name}` takes an angle or a dimensionless number");
        let (ids, ty): (Vec<ExprId>, Ty) = match b {
            Builtin::Sin
            | Builtin::Cos
            | Builtin::Tan
            | Builtin::Asin
            | Builtin::Acos
            | Builtin::Atan
            | Builtin::Exp
            | Builtin::Log => {
                let a = self.expect_labelled(Some(vals[0]), none, at(0), angle_label)?;
                (vec![a], none)
            }
            Builtin::RotX | Builtin::RotY | Builtin::RotZ => {
                let a = self.expect_labelled(
                    Some(vals[0]),
                    none,
                    at(0),
                    format!("`{name}` takes an angle"),
                )?;
                if !self.require_angle(a, at(0), &format!("`{name}` takes an angle")) {
                    return None;
                }
                (vec![a], Ty::mat3(Dim::NONE))
            }
            Builtin::Atan2 | Builtin::Min | Builtin::Max => {
                let a = self.expect_labelled(
                    Some(vals[0]),
                    Ty::scalar(vals[0].ty.dim),
                    at(0),
                    format!("`{name}` takes scalars"),
                )?;
                let bb = self.expect_labelled(
                    Some(vals[1]),
                    Ty::scalar(vals[0].ty.dim),
                    at(1),
                    format!(
                        "expected {}, like the first argument",
                        vals[0].ty.dim.name()
                    ),
                )?;
                if b != Builtin::Atan2 && !self.plain_beside_angle(vals[0], at(0), vals[1], at(1)) {
                    return None;
                }
                (
                    vec![a, bb],
                    if b == Builtin::Atan2 {
                        none
                    } else {
                        vals[0].ty
                    },
                )
            }
            Builtin::Sqrt => {
                let a = self.expect_labelled(
                    Some(vals[0]),
                    Ty::scalar(vals[0].ty.dim),
                    at(0),
                    "`sqrt` takes a scalar".into(),
                )?;
                let Some(dim) = vals[0].ty.dim.sqrt() else {
                    self.error(
                        Diagnostic::error(codes::DIMENSION, at(0).span, format!("cannot take the square root of {}", vals[0].ty.dim.name()))
                            .label("its dimension has an odd power")
                            .hint("the square root of a dimensioned quantity needs even powers, e.g. of an area"),
                    );
                    return None;
                };
                (vec![a], Ty::scalar(dim))
            }
            Builtin::Abs => {
                let a = self.expect_labelled(
                    Some(vals[0]),
                    Ty::scalar(vals[0].ty.dim),
                    at(0),
                    "`abs` takes a scalar".into(),
                )?;
                (vec![a], vals[0].ty)
            }
            Builtin::Dot | Builtin::Cross => {
                let x = self.expect_labelled(
                    Some(vals[0]),
                    Ty::vec3(vals[0].ty.dim),
                    at(0),
                    format!("`{name}` takes 3-vectors"),
                )?;
                let y = self.expect_labelled(
                    Some(vals[1]),
                    Ty::vec3(vals[1].ty.dim),
                    at(1),
                    format!("`{name}` takes 3-vectors"),
                )?;
                let dim = vals[0].ty.dim.mul(vals[1].ty.dim);
                (
                    vec![x, y],
                    if b == Builtin::Dot {
                        Ty::scalar(dim)
                    } else {
                        Ty::vec3(dim)
                    },
                )
            }
            Builtin::Norm | Builtin::Unit => {
                let x = self.expect_labelled(
                    Some(vals[0]),
                    Ty::vec3(vals[0].ty.dim),
                    at(0),
                    format!("`{name}` takes a 3-vector"),
                )?;
                (
                    vec![x],
                    if b == Builtin::Norm {
                        Ty::scalar(vals[0].ty.dim)
                    } else {
                        Ty::vec3(Dim::NONE)
                    },
                )
            }
            Builtin::AxisAngle => {
                let x = self.expect_labelled(
                    Some(vals[0]),
                    Ty::vec3(vals[0].ty.dim),
                    at(0),
                    "the axis is a 3-vector".into(),
                )?;
                let a = self.expect_labelled(
                    Some(vals[1]),
                    none,
                    at(1),
                    "the angle of the rotation".into(),
                )?;
                if !self.require_angle(a, at(1), "the angle of the rotation") {
                    return None;
                }
                (vec![x, a], Ty::mat3(Dim::NONE))
            }
            Builtin::Transpose => {
                let x = self.expect_labelled(
                    Some(vals[0]),
                    Ty::mat3(vals[0].ty.dim),
                    at(0),
                    "`transpose` takes a 3×3 matrix".into(),
                )?;
                (vec![x], vals[0].ty)
            }
            Builtin::Diag => {
                let dim = vals
                    .iter()
                    .map(|v| v.ty.dim)
                    .find(|d| !d.is_none())
                    .unwrap_or(Dim::NONE);
                let mut ids = Vec::new();
                for (i, v) in vals.iter().enumerate() {
                    ids.push(self.expect_labelled(
                        Some(*v),
                        Ty::scalar(dim),
                        at(i),
                        format!("expected {}, like the other entries", dim.name()),
                    )?);
                }
                (ids, Ty::mat3(dim))
            }
        };
        self.te(Ex::Builtin(b, ids), ty, span)
    }

    fn spline(
        &mut self,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        if args.len() != 2 || args.iter().any(|a| a.name.is_some()) {
            for a in args {
                let _ = self.lower_at(&a.value, cx, d);
            }
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!("`spline` takes 2 arguments, found {}", args.len()),
                )
                .label("expected `spline(TABLE.COLUMN, x)`")
                .hint("the first argument names a table column, the second is the abscissa value"),
            );
            return None;
        }
        let x = self.lower_at(&args[1].value, cx, d);
        let col = &args[0].value;
        let ExprKind::Field { base, field } = &col.kind else {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    col.span,
                    "expected a table column `TABLE.COLUMN`",
                )
                .label("not a table column")
                .note(func.span, "in this spline"),
            );
            return None;
        };
        let ExprKind::Name(tname) = &base.kind else {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    col.span,
                    "expected a table column `TABLE.COLUMN`",
                )
                .label("not a table column"),
            );
            return None;
        };
        let table = match self.scope.get(tname.name.as_str()).map(|e| e.sym) {
            Some(Sym::Table(t)) => t,
            Some(other) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        tname.span,
                        format!(
                            "expected a table, found the {} `{}`",
                            other.kind(),
                            tname.name
                        ),
                    )
                    .label("not a table"),
                );
                return None;
            }
            None => {
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    tname.span,
                    format!("unknown table `{}`", tname.name),
                )
                .label("not found");
                if let Some(s) = self.suggestion(&tname.name, &[], |s| matches!(s, Sym::Table(_))) {
                    diag = diag.hint(s);
                }
                self.error(diag);
                return None;
            }
        };
        let columns = self.tables.get(table.index())?.columns.clone();
        let Some(k) = columns.iter().position(|(n, _)| *n == field.name) else {
            let mut diag = Diagnostic::error(
                codes::UNKNOWN_NAME,
                field.span,
                format!("table `{}` has no column `{}`", tname.name, field.name),
            )
            .label("unknown column");
            if let Some(s) = suggest(&field.name, columns.iter().map(|(n, _)| n.as_str())) {
                diag = diag.hint(format!("did you mean `{}.{s}`?", tname.name));
            }
            self.error(diag);
            return None;
        };
        if k == 0 {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    field.span,
                    format!("`{}` is the abscissa of table `{}`", field.name, tname.name),
                )
                .label("the first column is what the others are splined over")
                .hint("spline one of the other columns"),
            );
            return None;
        }
        let (x_dim, y_dim) = (columns.first()?.1?, columns.get(k)?.1?);
        let x = self.expect_labelled(
            x,
            Ty::scalar(x_dim),
            &args[1].value,
            format!(
                "expected {}, like the column `{}`",
                x_dim.name(),
                columns[0].0
            ),
        )?;
        let angle_x = self
            .tables
            .get(table.index())
            .and_then(|t| t.angle_columns.first().copied())
            .unwrap_or(false);
        if angle_x
            && !self.require_angle(
                x,
                &args[1].value,
                &format!("expected an angle, like the column `{}`", columns[0].0),
            )
        {
            return None;
        }
        self.te(
            Ex::Spline {
                table,
                column: k as u32,
                x,
            },
            Ty::scalar(y_dim),
            span,
        )
    }

    /// A frame name: `ground` or a body.
    pub(crate) fn frame(&mut self, id: &Ident) -> Option<FrameRef> {
        if id.name == "ground" {
            return Some(FrameRef::Ground);
        }
        match self.scope.get(id.name.as_str()).map(|e| (e.sym, e.span)) {
            Some((Sym::Body(b), _)) => Some(FrameRef::Body(b)),
            Some((other, at)) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a body, found the {} `{}`", other.kind(), id.name),
                    )
                    .label("not a body")
                    .note(at, "defined here"),
                );
                None
            }
            None => {
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    id.span,
                    format!("unknown body `{}`", id.name),
                )
                .label("no body of this name");
                if let Some(s) =
                    self.suggestion(&id.name, &["ground"], |s| matches!(s, Sym::Body(_)))
                {
                    d = d.hint(s);
                } else {
                    d = d.hint(format!(
                        "declare it: `body {} {{ mass …; inertia …; }}`",
                        id.name
                    ));
                }
                self.error(d);
                None
            }
        }
    }

    /// A name that must be of one kind (`kind` names it for messages).
    pub(crate) fn lookup_kind<T>(
        &mut self,
        id: &Ident,
        kind: &str,
        pick: impl Fn(Sym) -> Option<T>,
    ) -> Option<T> {
        match self.scope.get(id.name.as_str()).map(|e| (e.sym, e.span)) {
            Some((s, at)) => match pick(s) {
                Some(t) => Some(t),
                None => {
                    self.error(
                        Diagnostic::error(
                            codes::WRONG_KIND,
                            id.span,
                            format!("expected a {kind}, found the {} `{}`", s.kind(), id.name),
                        )
                        .label(format!("not a {kind}"))
                        .note(at, "defined here"),
                    );
                    None
                }
            },
            None => {
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    id.span,
                    format!("unknown {kind} `{}`", id.name),
                )
                .label("not found");
                if let Some(s) = self.suggestion(&id.name, &[], |s| pick(s).is_some()) {
                    d = d.hint(s);
                }
                self.error(d);
                None
            }
        }
    }

    fn query(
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

fn builtin(name: &str) -> Option<Builtin> {
    Some(match name {
        "sin" => Builtin::Sin,
        "cos" => Builtin::Cos,
        "tan" => Builtin::Tan,
        "asin" => Builtin::Asin,
        "acos" => Builtin::Acos,
        "atan" => Builtin::Atan,
        "atan2" => Builtin::Atan2,
        "sqrt" => Builtin::Sqrt,
        "exp" => Builtin::Exp,
        "log" => Builtin::Log,
        "abs" => Builtin::Abs,
        "min" => Builtin::Min,
        "max" => Builtin::Max,
        "dot" => Builtin::Dot,
        "cross" => Builtin::Cross,
        "norm" => Builtin::Norm,
        "unit" => Builtin::Unit,
        "rotx" => Builtin::RotX,
        "roty" => Builtin::RotY,
        "rotz" => Builtin::RotZ,
        "axis_angle" => Builtin::AxisAngle,
        "transpose" => Builtin::Transpose,
        "diag" => Builtin::Diag,
        _ => return None,
    })
}

/// The unit written on a literal (`3 mm`, `[1, 2, 3] mm`), if any.
fn literal_unit(e: &Expr) -> Option<&ast::Unit> {
    match &strip_sign(e).kind {
        ExprKind::Number { unit: Some(u), .. }
        | ExprKind::List { unit: Some(u), .. }
        | ExprKind::Call { unit: Some(u), .. } => Some(u),
        _ => None,
    }
}
