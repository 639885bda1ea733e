//! Every operation's derivative rule, written once: the partial derivatives
//! ∂n/∂operand of a node as DAG nodes ([`partials`]), and the chain rule
//! that combines them with its operands' derivatives ([`chain`]).
//!
//! Both differentiations of the compiler are this rule with a different
//! seed: [`Graph::diff`] (∂/∂ one input slot: the slot's derivative is 1)
//! and [`crate::derive::derivative::TimeDerivative`] (the total time derivative:
//! each moving slot's derivative is its rate). Leaves and booleans are
//! theirs to seed; everything with operands goes through [`chain`].
//!
//! Guarantees:
//! - A partial is built only for an operand whose derivative is not the
//!   constant 0; a node none of whose operands varies has derivative 0
//!   without building any.
//! - `select`, `min` and `max` are differentiated piecewise (the derivative
//!   of the branch taken), never as a weighted sum of both branches: the
//!   branch not taken may be NaN or ∞ there (`if x > 0 { √x } else { 0 }`)
//!   and must not leak into the derivative. Comparisons are not
//!   differentiated (their derivative is 0 almost everywhere).
//! - A partial that is a reciprocal is kept as its divisor ([`Partial::Over`]),
//!   so `d√a = da / (2√a)` costs one division, as written by hand.

use super::{BinaryOp, ExprId, Graph, Node, UnaryOp};

/// ∂n/∂operand as a DAG node, in the form the chain rule applies it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) enum Partial {
    /// ∂n/∂operand = p: the operand's derivative is multiplied by p.
    Times(ExprId),
    /// ∂n/∂operand = 1/p: the operand's derivative is divided by p.
    Over(ExprId),
}

/// How a node's derivative follows from its operands' derivatives.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) enum Rule {
    /// Derivative 0: a constant, a boolean, or no operand varies.
    Zero,
    /// A leaf input slot: its derivative is the caller's seed.
    Input(u32),
    /// `dn = Σ_i ∂n/∂a_i · da_i`, entry `i` for the `i`-th operand (`None`
    /// where it does not vary).
    Chain([Option<Partial>; 2]),
    /// `dn = if cond { da_then } else { da_otherwise }`, with `then` and
    /// `otherwise` operand positions.
    Piecewise {
        cond: ExprId,
        then: usize,
        otherwise: usize,
    },
}

/// The rule of node `n`. `varies[i]` says whether the derivative of the
/// `i`-th operand (in [`Node::operands`] order) may be non-zero; partials
/// are built only for those.
pub(crate) fn partials(g: &mut Graph, n: ExprId, varies: [bool; 3]) -> Rule {
    if g.is_bool(n) {
        return Rule::Zero;
    }
    let node = *g.node(n);
    let one = |p: Partial| Rule::Chain([Some(p), None]);
    match node {
        Node::Const(_) | Node::Cmp(..) | Node::And(..) | Node::Or(..) | Node::Not(..) => Rule::Zero,
        Node::Input(s) => Rule::Input(s),
        Node::Unary(op, a) => {
            if !varies[0] {
                return Rule::Zero;
            }
            let p = unary_partial(g, op, a, n);
            one(p)
        }
        Node::PowI(a, k) => {
            if !varies[0] {
                return Rule::Zero;
            }
            // d aᵏ = k aᵏ⁻¹ da.
            let p = g.powi(a, k.wrapping_sub(1));
            let kc = g.constant(f64::from(k));
            let kp = g.mul(kc, p);
            one(Partial::Times(kp))
        }
        Node::Spline { spline, deriv, x } => {
            if !varies[0] {
                return Rule::Zero;
            }
            let s = g.spline(spline, x, deriv.saturating_add(1));
            one(Partial::Times(s))
        }
        Node::Select(cond, ..) => {
            if !varies[1] && !varies[2] {
                return Rule::Zero;
            }
            Rule::Piecewise {
                cond,
                then: 1,
                otherwise: 2,
            }
        }
        Node::Binary(op, a, b) => {
            if !varies[0] && !varies[1] {
                return Rule::Zero;
            }
            match op {
                BinaryOp::Min | BinaryOp::Max => {
                    let cond = if op == BinaryOp::Min {
                        g.lt(a, b)
                    } else {
                        g.gt(a, b)
                    };
                    Rule::Piecewise {
                        cond,
                        then: 0,
                        otherwise: 1,
                    }
                }
                _ => {
                    let pa = varies[0].then(|| binary_partial(g, op, a, b, n, 0));
                    let pb = varies[1].then(|| binary_partial(g, op, a, b, n, 1));
                    Rule::Chain([pa, pb])
                }
            }
        }
    }
}

/// ∂op(a)/∂a; `n` is the node `op(a)` itself, reused where the rule has it.
fn unary_partial(g: &mut Graph, op: UnaryOp, a: ExprId, n: ExprId) -> Partial {
    match op {
        UnaryOp::Neg => Partial::Times(g.constant(-1.0)),
        UnaryOp::Sqrt => {
            let two = g.constant(2.0);
            Partial::Over(g.mul(two, n))
        }
        UnaryOp::Sin => Partial::Times(g.cos(a)),
        UnaryOp::Cos => {
            let s = g.sin(a);
            Partial::Times(g.neg(s))
        }
        UnaryOp::Tan => {
            // 1 + tan² a, reusing the node.
            let one = g.constant(1.0);
            let t2 = g.powi(n, 2);
            Partial::Times(g.add(one, t2))
        }
        UnaryOp::Asin | UnaryOp::Acos => {
            let one = g.constant(1.0);
            let a2 = g.powi(a, 2);
            let r = g.sub(one, a2);
            let s = g.sqrt(r);
            Partial::Over(if op == UnaryOp::Asin { s } else { g.neg(s) })
        }
        UnaryOp::Atan => {
            let one = g.constant(1.0);
            let a2 = g.powi(a, 2);
            Partial::Over(g.add(one, a2))
        }
        UnaryOp::Exp => Partial::Times(n),
        UnaryOp::Log => Partial::Over(a),
        UnaryOp::Abs => {
            let zero = g.constant(0.0);
            let c = g.lt(a, zero);
            let (m1, p1) = (g.constant(-1.0), g.constant(1.0));
            Partial::Times(g.select(c, m1, p1))
        }
    }
}

/// ∂op(a, b)/∂a (`which` 0) or ∂/∂b (`which` 1) for an arithmetic `op`
/// (`min` and `max` are piecewise, see [`partials`]); `n` is `op(a, b)`.
fn binary_partial(
    g: &mut Graph,
    op: BinaryOp,
    a: ExprId,
    b: ExprId,
    n: ExprId,
    which: usize,
) -> Partial {
    let first = which == 0;
    match op {
        BinaryOp::Add => Partial::Times(g.constant(1.0)),
        BinaryOp::Sub => Partial::Times(g.constant(if first { 1.0 } else { -1.0 })),
        BinaryOp::Mul => Partial::Times(if first { b } else { a }),
        BinaryOp::Div => {
            if first {
                Partial::Over(b)
            } else {
                // −a/b² = −(a/b)/b, reusing the quotient.
                let q = g.div(n, b);
                Partial::Times(g.neg(q))
            }
        }
        BinaryOp::PowF => {
            if first {
                if let Some(c) = g.as_const(b) {
                    // A constant exponent: c a^(c−1), defined at a = 0.
                    let cm1 = g.constant(c - 1.0);
                    let p = g.powf(a, cm1);
                    let k = g.constant(c);
                    Partial::Times(g.mul(k, p))
                } else {
                    // b a^b / a, reusing the power.
                    let bn = g.mul(b, n);
                    Partial::Times(g.div(bn, a))
                }
            } else {
                let la = g.log(a);
                Partial::Times(g.mul(n, la))
            }
        }
        BinaryOp::Atan2 => {
            // atan2(y, x) with y = a, x = b: ∂/∂y = x/r², ∂/∂x = −y/r².
            let x2 = g.powi(b, 2);
            let y2 = g.powi(a, 2);
            let r2 = g.add(x2, y2);
            if first {
                Partial::Times(g.div(b, r2))
            } else {
                let q = g.div(a, r2);
                Partial::Times(g.neg(q))
            }
        }
        BinaryOp::Min | BinaryOp::Max => {
            // Not reached: `partials` takes these piecewise. A unit partial
            // keeps this total rather than panicking.
            Partial::Times(g.constant(1.0))
        }
    }
}

/// `dn` from the derivatives of `n`'s operands (`operand_derivatives[i]`
/// for the `i`-th operand in [`Node::operands`] order; entries beyond the
/// node's operands are ignored). A leaf's derivative is the caller's seed:
/// for an input slot this returns 0.
pub(crate) fn chain(g: &mut Graph, n: ExprId, operand_derivatives: [ExprId; 3]) -> ExprId {
    let mut varies = [false; 3];
    for (i, _) in g.node(n).operands().enumerate() {
        varies[i] = g.as_const(operand_derivatives[i]) != Some(0.0);
    }
    match partials(g, n, varies) {
        Rule::Zero | Rule::Input(_) => g.constant(0.0),
        Rule::Chain(terms) => {
            let mut sum: Option<ExprId> = None;
            for (&d, partial) in operand_derivatives.iter().zip(terms) {
                let term = match partial {
                    Some(Partial::Times(p)) => g.mul(p, d),
                    Some(Partial::Over(p)) => g.div(d, p),
                    None => continue,
                };
                sum = Some(match sum {
                    Some(s) => g.add(s, term),
                    None => term,
                });
            }
            sum.unwrap_or_else(|| g.constant(0.0))
        }
        Rule::Piecewise {
            cond,
            then,
            otherwise,
        } => g.select(
            cond,
            operand_derivatives[then],
            operand_derivatives[otherwise],
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::derive::derivative::TimeDerivative;
    use crate::ir::expr::SplineId;
    use crate::ir::expr::testgen::{Rng, test_spline};

    /// One operation applied to the inputs `x[0..arity]`, with a sampler
    /// of points inside its domain and away from its kinks.
    struct Case {
        name: &'static str,
        /// The input slots the operation reads as differentiable operands.
        slots: &'static [usize],
        build: fn(&mut Graph, [ExprId; 3]) -> ExprId,
        point: fn(&mut Rng) -> [f64; 3],
    }

    fn any(rng: &mut Rng) -> [f64; 3] {
        [0; 3].map(|_| rng.uniform(-2.0, 2.0))
    }
    fn positive(rng: &mut Rng) -> [f64; 3] {
        [rng.uniform(0.3, 2.0), rng.uniform(0.3, 2.0), 0.0]
    }
    fn unit(rng: &mut Rng) -> [f64; 3] {
        [rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), 0.0]
    }
    /// Operands away from 0 and at least 0.1 apart (the kinks of abs, min
    /// and max), and a select condition of either sign.
    fn apart(rng: &mut Rng) -> [f64; 3] {
        let sign = |rng: &mut Rng| if rng.chance(0.5) { 1.0 } else { -1.0 };
        let a = rng.uniform(0.1, 2.0) * sign(rng);
        let b = a + rng.uniform(0.1, 1.0) * sign(rng);
        [a, b, rng.uniform(-2.0, 2.0)]
    }
    /// Away from the test spline's knots (−1.5 + 0.6 i), inside and beyond.
    fn off_knots(rng: &mut Rng) -> [f64; 3] {
        let x = [-2.2, -1.2, -0.61, 0.05, 0.62, 1.31, 2.4][rng.below(7)];
        [x + rng.uniform(-0.05, 0.05), 0.0, 0.0]
    }

    fn cases() -> Vec<Case> {
        macro_rules! unary {
            ($name:literal, $op:ident, $point:expr) => {
                Case {
                    name: $name,
                    slots: &[0],
                    build: |g, x| g.unary(UnaryOp::$op, x[0]),
                    point: $point,
                }
            };
        }
        macro_rules! binary {
            ($name:literal, $op:ident, $point:expr) => {
                Case {
                    name: $name,
                    slots: &[0, 1],
                    build: |g, x| g.binary(BinaryOp::$op, x[0], x[1]),
                    point: $point,
                }
            };
        }
        macro_rules! spline {
            ($name:literal, $deriv:literal) => {
                Case {
                    name: $name,
                    slots: &[0],
                    // The test registers one spline per graph: id 0.
                    build: |g, x| g.spline(SplineId(0), x[0], $deriv),
                    point: off_knots,
                }
            };
        }
        vec![
            unary!("neg", Neg, any),
            unary!("sqrt", Sqrt, positive),
            unary!("sin", Sin, any),
            unary!("cos", Cos, any),
            unary!("tan", Tan, unit),
            unary!("asin", Asin, unit),
            unary!("acos", Acos, unit),
            unary!("atan", Atan, any),
            unary!("exp", Exp, any),
            unary!("log", Log, positive),
            unary!("abs", Abs, apart),
            binary!("add", Add, any),
            binary!("sub", Sub, any),
            binary!("mul", Mul, any),
            binary!("div", Div, positive),
            binary!("powf", PowF, positive),
            binary!("atan2", Atan2, positive),
            binary!("min", Min, apart),
            binary!("max", Max, apart),
            Case {
                name: "powf by a constant",
                slots: &[0],
                build: |g, x| {
                    let c = g.constant(2.5);
                    g.powf(x[0], c)
                },
                point: positive,
            },
            Case {
                name: "powi 3",
                slots: &[0],
                build: |g, x| g.powi(x[0], 3),
                point: any,
            },
            Case {
                name: "powi -2",
                slots: &[0],
                build: |g, x| g.powi(x[0], -2),
                point: positive,
            },
            Case {
                name: "select",
                slots: &[0, 1],
                build: |g, x| {
                    let zero = g.constant(0.0);
                    let c = g.gt(x[2], zero);
                    g.select(c, x[0], x[1])
                },
                point: apart,
            },
            spline!("spline", 0),
            spline!("spline'", 1),
            spline!("spline''", 2),
            spline!("spline'''", 3),
        ]
    }

    /// Central difference of `e` in input `slot` at `x`, from the numeric
    /// kernel alone.
    fn central_difference(g: &Graph, e: ExprId, x: [f64; 3], slot: usize) -> f64 {
        let h = 1e-6 * x[slot].abs().max(1.0);
        let (mut p, mut m) = (x, x);
        p[slot] += h;
        m[slot] -= h;
        (g.eval(&[e], &p)[0] - g.eval(&[e], &m)[0]) / (2.0 * h)
    }

    /// Every operation's partial derivative in every operand against a
    /// central finite difference; the chain rule with a unit seed,
    /// `Graph::diff` and `TimeDerivative` with a unit rate all build the
    /// very same node from the rule.
    #[test]
    fn every_rule_matches_central_differences_and_both_paths_use_it() {
        let mut rng = Rng::new(11);
        for case in cases() {
            for _ in 0..12 {
                let mut g = Graph::new();
                test_spline(&mut g, &mut rng);
                let x = [0, 1, 2].map(|s| g.input(s));
                let n = (case.build)(&mut g, x);
                assert!(g.node(n).operands().count() > 0, "{}: a leaf", case.name);
                let at = (case.point)(&mut rng);
                for &slot in case.slots {
                    let (zero, one) = (g.constant(0.0), g.constant(1.0));
                    let mut seeded = [zero; 3];
                    for (i, o) in g.node(n).operands().enumerate() {
                        if o == x[slot] {
                            seeded[i] = one;
                        }
                    }
                    let by_rule = chain(&mut g, n, seeded);
                    let by_diff = g.diff(n, slot as u32);
                    let by_time = TimeDerivative::new([(slot as u32, one)]).apply(&mut g, n);
                    assert_eq!(by_rule, by_diff, "{}: ∂/∂x{slot} by diff", case.name);
                    assert_eq!(by_rule, by_time, "{}: ∂/∂x{slot} by D", case.name);

                    let rule = g.eval(&[by_rule], &at)[0];
                    let fd = central_difference(&g, n, at, slot);
                    assert!(
                        (rule - fd).abs() <= 1e-6 * (1.0 + rule.abs()),
                        "{}: ∂/∂x{slot} at {at:?}: rule {rule}, finite difference {fd}",
                        case.name
                    );
                }
            }
        }
    }

    /// A piecewise rule takes the derivative of the branch taken: the other
    /// branch's may be NaN there.
    #[test]
    fn the_branch_not_taken_does_not_leak_into_the_derivative() {
        let mut g = Graph::new();
        let x = g.input(0);
        let zero = g.constant(0.0);
        let c = g.gt(x, zero);
        let root = g.sqrt(x);
        let e = g.select(c, root, zero);
        let d = g.diff(e, 0);
        assert_eq!(g.eval(&[d], &[-1.0])[0], 0.0);
        assert_eq!(g.eval(&[d], &[4.0])[0], 0.25);
    }

    /// No partial is built for an operand that does not vary.
    #[test]
    fn an_operand_that_does_not_vary_gets_no_partial() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let q = g.div(x, y);
        let (zero, one) = (g.constant(0.0), g.constant(1.0));
        assert_eq!(
            partials(&mut g, q, [true, false, false]),
            Rule::Chain([Some(Partial::Over(y)), None])
        );
        let before = g.len();
        assert_eq!(chain(&mut g, q, [zero, zero, zero]), zero);
        let d = chain(&mut g, q, [one, zero, zero]);
        assert_eq!(g.len(), before + 1, "only 1/y is new");
        assert_eq!(g.eval(&[d], &[3.0, 4.0])[0], 0.25);
    }
}
