//! The total time derivative along the motion, as one forward-mode pass
//! over the expression graph.
//!
//! For an expression e(t, q, q̇, z̄, p) the compiler needs
//!
//! ```text
//! D e = Σ_k q̇_k ∂e/∂q_k + ∂e/∂t
//! ```
//!
//! i.e. de/dt along the motion with q̈ = 0 (the accelerations ā, ᾱ, η̄ are
//! defined at q̈ = 0), measured coordinates z̄ at rest (ż̄ = 0) and
//! parameters constant. Driven coordinates are already inlined as
//! expressions of `t`, so their rates arrive through ∂/∂t.
//!
//! Guarantees:
//! - `D` is computed as a directional derivative: each node's derivative is
//!   built once from its operands' derivatives, so the cost is one pass over
//!   the DAG below the roots (not one pass per coordinate as
//!   `Σ_k q̇_k ∂e/∂q_k` would be), and the result of every node is memoised
//!   for the life of the [`TimeDerivative`], so `D` of many roots sharing
//!   subexpressions (all bodies of a chain) only does new work.
//! - The rules are those of [`Graph::diff`], both being the one table of
//!   [`rules`] with a different seed: here each input slot's derivative is
//!   its rate; a select is differentiated piecewise and booleans have
//!   derivative 0.
//! - Iterative, never recursive: arbitrarily deep graphs do not overflow
//!   the stack.

use crate::ir::expr::{ExprId, Graph, Node, rules};
use rustc_hash::{FxHashMap, FxHashSet};

/// The operator `D` for one assignment of rates to input slots.
pub struct TimeDerivative {
    /// Rate of each input slot that moves (q_k → q̇_k, t → 1).
    rates: FxHashMap<u32, ExprId>,
    memo: FxHashMap<ExprId, ExprId>,
}

impl TimeDerivative {
    /// `rates[slot]` is d(input slot)/dt; slots not listed are constant.
    pub fn new(rates: impl IntoIterator<Item = (u32, ExprId)>) -> TimeDerivative {
        TimeDerivative {
            rates: rates.into_iter().collect(),
            memo: FxHashMap::default(),
        }
    }

    /// `D e`.
    pub fn apply(&mut self, g: &mut Graph, e: ExprId) -> ExprId {
        if let Some(&d) = self.memo.get(&e) {
            return d;
        }
        // Collect the not yet differentiated nodes below `e`; ids ascend
        // topologically, so sorting them puts operands first.
        let mut todo = Vec::new();
        let mut seen: FxHashSet<ExprId> = FxHashSet::default();
        let mut stack = vec![e];
        while let Some(n) = stack.pop() {
            if self.memo.contains_key(&n) || !seen.insert(n) {
                continue;
            }
            todo.push(n);
            stack.extend(g.node(n).operands());
        }
        todo.sort_unstable();
        for n in todo {
            let d = self.node_derivative(g, n);
            self.memo.insert(n, d);
        }
        self.memo[&e]
    }

    /// `D` of every entry.
    pub fn apply_all<const N: usize>(&mut self, g: &mut Graph, e: [ExprId; N]) -> [ExprId; N] {
        e.map(|x| self.apply(g, x))
    }

    /// The rule of [`rules`] with each input slot seeded by its rate.
    fn node_derivative(&mut self, g: &mut Graph, n: ExprId) -> ExprId {
        if let Node::Input(s) = *g.node(n) {
            return match self.rates.get(&s) {
                Some(&r) => r,
                None => g.constant(0.0),
            };
        }
        // Operands are already in the memo (they have smaller ids).
        let zero = g.constant(0.0);
        let mut d = [zero; 3];
        for (i, o) in g.node(n).operands().enumerate() {
            d[i] = self.memo[&o];
        }
        rules::chain(g, n, d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// D agrees with Σ q̇_k ∂/∂q_k + ∂/∂t built from `Graph::diff`.
    #[test]
    fn matches_sum_of_partials() {
        let mut g = Graph::new();
        let (t, q0, q1, qd0, qd1, z) = (0, 1, 2, 3, 4, 5);
        let [t_, a, b, _, _, zz] = [t, q0, q1, qd0, qd1, z].map(|s| g.input(s));
        let ab = g.mul(a, b);
        let s = g.sin(ab);
        let tt = g.mul(t_, t_);
        let two = g.constant(2.0);
        let st = g.add(s, tt);
        let e0 = g.add(st, two);
        let sq = g.sqrt(e0);
        let e1 = g.div(sq, zz);
        let e2 = g.atan2(e1, a);
        let one = g.constant(1.0);
        let (rq0, rq1) = (g.input(qd0), g.input(qd1));
        let mut dop = TimeDerivative::new([(q0, rq0), (q1, rq1), (t, one)]);
        let d = dop.apply(&mut g, e2);
        let p0 = g.diff(e2, q0);
        let p1 = g.diff(e2, q1);
        let pt = g.diff(e2, t);
        let s0 = g.mul(rq0, p0);
        let s1 = g.mul(rq1, p1);
        let s01 = g.add(s0, s1);
        let reference = g.add(s01, pt);
        for k in 0..20 {
            let x = f64::from(k);
            let inputs = [
                0.1 * x,
                0.3 + 0.05 * x,
                -0.2 + 0.1 * x,
                0.7,
                -1.3 + 0.1 * x,
                2.0,
            ];
            let v = g.eval(&[d, reference], &inputs);
            assert!((v[0] - v[1]).abs() <= 1e-13 * v[1].abs().max(1.0), "{v:?}");
        }
    }
}
