//! Test support (compiled only for tests): the test suite's seeded
//! generator (`hilc_tests::rng`) and a generator of random expression DAGs
//! that use every operation while keeping arguments inside their domains.
//!
//! Guarantee: generated expressions take finite values for inputs in
//! [−2, 2] (domain guards such as `log(x² + ½)` and the smooth squashing
//! map `x / √(1 + x²)` keep every intermediate bounded), so tests can
//! compare evaluators bit for bit and against finite differences.

use super::{CmpOp, ExprId, Graph, SplineId};
use crate::spline::Spline;

/// The test suite's one seeded generator.
pub use hilc_tests::rng::Rng;

/// A smooth map onto (−1, 1): `x / √(1 + x²)`.
pub fn squash(g: &mut Graph, x: ExprId) -> ExprId {
    let x2 = g.mul(x, x);
    let one = g.constant(1.0);
    let d = g.add(one, x2);
    let s = g.sqrt(d);
    g.div(x, s)
}

/// `x² + ½`, a positive argument for `log`, `sqrt`, `powf` bases.
fn positive(g: &mut Graph, x: ExprId) -> ExprId {
    let x2 = g.powi(x, 2);
    let h = g.constant(0.5);
    g.add(x2, h)
}

/// Registers a small spline with `g`.
pub fn test_spline(g: &mut Graph, rng: &mut Rng) -> SplineId {
    let xs: Vec<f64> = (0..6).map(|i| -1.5 + 0.6 * i as f64).collect();
    let ys: Vec<f64> = xs.iter().map(|_| rng.uniform(-1.0, 1.0)).collect();
    let s = Spline::natural(&xs, &ys).expect("valid test table");
    g.add_spline(s)
}

/// Which families of operations the generator may use.
#[derive(Copy, Clone)]
pub struct Ops {
    /// Piecewise operations (abs, min, max, selects); off for derivative
    /// tests that want smooth functions only.
    pub kinks: bool,
    /// Boolean-valued roots (comparisons, logic) in the returned pool.
    pub bools: bool,
}

/// Builds `n` random nodes on top of `pool` (which must start non-empty,
/// with numeric entries) and appends them to it. Returns the boolean nodes
/// created along the way (usable as extra roots).
pub fn grow(
    g: &mut Graph,
    rng: &mut Rng,
    pool: &mut Vec<ExprId>,
    n: usize,
    splines: &[SplineId],
    ops: Ops,
) -> Vec<ExprId> {
    let mut bools = Vec::new();
    for _ in 0..n {
        // Prefer recent nodes so expressions get deep, not just wide.
        let pick = |rng: &mut Rng, pool: &[ExprId]| -> ExprId {
            if rng.chance(0.5) {
                let k = pool.len().min(6);
                pool[pool.len() - 1 - rng.below(k)]
            } else {
                pool[rng.below(pool.len())]
            }
        };
        let a = pick(rng, pool);
        let b = pick(rng, pool);
        let n_ops = if ops.kinks { 24 } else { 19 };
        let e = match rng.below(n_ops) {
            0 => g.add(a, b),
            1 => g.sub(a, b),
            2 => {
                let m = g.mul(a, b);
                squash(g, m)
            }
            3 => {
                let d = positive(g, b);
                g.div(a, d)
            }
            4 => {
                let p = positive(g, a);
                g.sqrt(p)
            }
            5 => g.sin(a),
            6 => g.cos(a),
            7 => {
                let s = squash(g, a);
                let h = g.constant(0.5);
                let t = g.mul(h, s);
                g.tan(t)
            }
            8 | 9 => {
                let s = squash(g, a);
                let k = g.constant(0.9);
                let t = g.mul(k, s);
                if rng.chance(0.5) {
                    g.asin(t)
                } else {
                    g.acos(t)
                }
            }
            10 => g.atan(a),
            11 => {
                let s = squash(g, a);
                g.exp(s)
            }
            12 => {
                let p = positive(g, a);
                g.log(p)
            }
            13 => {
                let base = positive(g, a);
                let ex = squash(g, b);
                g.powf(base, ex)
            }
            14 => {
                let base = positive(g, a);
                let c = g.constant(rng.uniform(-1.5, 2.5));
                g.powf(base, c)
            }
            15 => {
                let k = rng.below(8) as i32 - 3;
                let base = if k < 0 { positive(g, a) } else { squash(g, a) };
                g.powi(base, k)
            }
            16 => {
                // Keep away from the branch cut on the negative x axis.
                let x = positive(g, b);
                g.atan2(a, x)
            }
            17 | 18 => {
                if splines.is_empty() {
                    g.neg(a)
                } else {
                    let s = splines[rng.below(splines.len())];
                    let deriv = rng.below(4) as u8;
                    g.spline(s, a, deriv)
                }
            }
            19 => g.abs(a),
            20 => g.min(a, b),
            21 => g.max(a, b),
            _ => {
                let c = pick(rng, pool);
                let d = pick(rng, pool);
                let cond = random_condition(g, rng, a, b, c);
                if ops.bools {
                    bools.push(cond);
                }
                g.select(cond, c, d)
            }
        };
        pool.push(e);
    }
    bools
}

/// A random boolean over three numeric operands.
fn random_condition(g: &mut Graph, rng: &mut Rng, a: ExprId, b: ExprId, c: ExprId) -> ExprId {
    let ops = [
        CmpOp::Lt,
        CmpOp::Le,
        CmpOp::Gt,
        CmpOp::Ge,
        CmpOp::Eq,
        CmpOp::Ne,
    ];
    let c1 = g.cmp(ops[rng.below(6)], a, b);
    match rng.below(4) {
        0 => c1,
        1 => {
            let c2 = g.cmp(ops[rng.below(6)], b, c);
            g.and(c1, c2)
        }
        2 => {
            let c2 = g.cmp(ops[rng.below(6)], a, c);
            g.or(c1, c2)
        }
        _ => g.not(c1),
    }
}
