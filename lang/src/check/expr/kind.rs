//! Kinds: whether a dimensionless value is an angle or a plain number, and
//! the errors and hints where a plain number stands for an angle.

use super::literals::{is_bare_literal, numbers_only, strip_parens, strip_sign, without_parens};
use crate::ast::{self, BinOp, Expr, ExprKind};
use crate::check::defs::collect_names;
use crate::check::{Checker, Sym, TE};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::units::angle_power;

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

impl<'a> Checker<'a> {
    /// The kind of a new node, from its operands' kinds.
    pub(super) fn node_kind(&self, ex: &Ex) -> Kind {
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
                    op: BinOp::Mul | BinOp::Div | BinOp::Pow,
                    ..
                } => text.to_string(),
                _ => format!("({text})"),
            };
            let mut names = Vec::new();
            collect_names(at, &mut names);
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
}
