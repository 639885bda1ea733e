//! The cost of inlining calls, bounded before anything is inlined.
//!
//! Later stages inline functions: the compiler lowers a body once per list
//! of argument nodes, [`crate::eval`] evaluates it once per list of argument
//! values. Calls repeated with the same arguments (`f(x) + f(x)`) are
//! therefore shared, but a body that calls its callee with different
//! arguments (`f(x + 1) + f(2 * x)`) doubles the work at every level, and
//! 40 such levels would never finish. So the checker counts, for every
//! function, the nodes one inlined call of it creates — its body's nodes
//! plus, for each distinct call in it, the callee's count — and for the
//! model the counts of every call outside a function, all saturating.
//! Whatever crosses [`MAX_INLINED_NODES`] is refused ([`codes::EXPANSION`])
//! at the call that crosses it, before any of it is lowered or evaluated.
//!
//! A node counts roughly as the scalar operations it lowers to: 1, or 15 if it
//! or an operand is a 3-vector (a matrix–vector product), 45 if a 3×3
//! matrix (a matrix product). Two calls in a body are one call when the
//! callee and the arguments are the same expression, node for node:
//! exactly what the compiler's hash-consed graph and the evaluator's
//! values cannot tell apart either. So the count bounds what they create.

use super::Checker;
use crate::diag::{Diagnostic, codes};
use crate::model::{Ex, ExprId, Exprs, FnId, Shape};
use crate::source::Span;
use std::collections::HashMap;

/// Most nodes (in scalar operations) that inlining may create: for one
/// call of any function, and for all the calls of a model together. About
/// five times the whole graph of the largest shipped model, whose calls
/// need less than a hundredth of it.
pub const MAX_INLINED_NODES: u64 = 100_000;

/// What inlining one call of a body creates.
pub(crate) struct BodySize {
    /// The body's own nodes (its `let`s and its value), weighted.
    pub own: u64,
    /// The nodes its distinct calls create, inlined in turn (saturating).
    pub inlined: u64,
    /// The call that brings `inlined` past [`MAX_INLINED_NODES`].
    pub crossing: Option<(ExprId, FnId)>,
    /// The callee that inlines most (to name the chain in a diagnostic).
    pub heaviest: Option<FnId>,
}

/// Counts the nodes under `roots` and the distinct calls among them, each
/// costing `size(callee)`. Iterative, and linear in the nodes under `roots`.
pub(crate) fn body_size(exprs: &Exprs, roots: &[ExprId], size: impl Fn(FnId) -> u64) -> BodySize {
    let mut out = BodySize {
        own: 0,
        inlined: 0,
        crossing: None,
        heaviest: None,
    };
    let mut heaviest = 0;
    // Structurally equal subexpressions get one number, so that equal
    // argument lists compare as equal lists of numbers.
    let mut canon: HashMap<ExprId, u32> = HashMap::new();
    let mut numbers: HashMap<Vec<u64>, u32> = HashMap::new();
    let mut stack: Vec<(ExprId, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
    while let Some((id, operands_done)) = stack.pop() {
        if canon.contains_key(&id) || id.index() >= exprs.len() {
            continue;
        }
        let ex = exprs.get(id);
        if !operands_done {
            stack.push((id, true));
            // Reversed, so that operands are counted in the order written.
            stack.extend(ex.operands().into_iter().rev().map(|o| (o, false)));
            continue;
        }
        out.own = out.own.saturating_add(weight(exprs, id, ex));
        let mut key = node_key(ex, id);
        key.extend(
            ex.operands()
                .iter()
                .map(|o| u64::from(canon.get(o).copied().unwrap_or(u32::MAX))),
        );
        let next = numbers.len() as u32;
        let mut first = false;
        let number = *numbers.entry(key).or_insert_with(|| {
            first = true;
            next
        });
        canon.insert(id, number);
        if let (true, Ex::Call(f, _)) = (first, ex) {
            let cost = size(*f);
            let before = out.inlined;
            out.inlined = out.inlined.saturating_add(cost);
            if before <= MAX_INLINED_NODES && out.inlined > MAX_INLINED_NODES {
                out.crossing = Some((id, *f));
            }
            if cost > heaviest || out.heaviest.is_none() {
                heaviest = cost;
                out.heaviest = Some(*f);
            }
        }
    }
    out
}

/// Roughly the scalar operations a node lowers to.
fn weight(exprs: &Exprs, id: ExprId, ex: &Ex) -> u64 {
    let shape_weight = |e: ExprId| match exprs.ty(e).shape {
        Shape::Scalar | Shape::Bool => 1,
        Shape::Vec3 => 15,
        Shape::Mat3 => 45,
    };
    ex.operands()
        .into_iter()
        .filter(|o| o.index() < exprs.len())
        .map(shape_weight)
        .fold(shape_weight(id), u64::max)
}

/// A node's operator and payload; its operands' numbers follow.
fn node_key(ex: &Ex, id: ExprId) -> Vec<u64> {
    match ex {
        Ex::Num(v) => vec![0, v.to_bits()],
        Ex::Bool(b) => vec![1, u64::from(*b)],
        Ex::Time => vec![2],
        Ex::Param(p) => vec![3, u64::from(p.0)],
        Ex::Coord(c) => vec![4, u64::from(c.0)],
        Ex::Local(i) => vec![5, u64::from(*i)],
        Ex::Vec3(_) => vec![6],
        Ex::Mat3(_) => vec![7],
        Ex::Neg(_) => vec![8],
        Ex::Not(_) => vec![9],
        Ex::Bin(op, _, _) => vec![10, *op as u64],
        Ex::PowI(_, n) => vec![11, u64::from(n.unsigned_abs()), u64::from(*n < 0)],
        Ex::Builtin(b, _) => vec![12, *b as u64],
        Ex::Call(f, _) => vec![13, u64::from(f.0)],
        Ex::Component(_, i) => vec![14, u64::from(*i)],
        Ex::If(..) => vec![15],
        Ex::Spline { table, column, .. } => vec![16, u64::from(table.0), u64::from(*column)],
        // Never in a function body; never shared, to stay an upper bound.
        Ex::Query(_) => vec![17, u64::from(id.0)],
    }
}

impl Checker<'_> {
    /// Counts what one inlined call of `f` creates, now that its body is
    /// lowered; refuses it (not callable) past the limit.
    pub(crate) fn size_fn(&mut self, f: FnId) {
        let def = &self.fn_defs[f.index()];
        let mut roots = def.lets.clone();
        roots.push(def.body);
        let fns = &self.fns;
        let size = body_size(&self.exprs, &roots, |g| {
            fns.get(g.index()).map_or(0, |s| s.inlined_size)
        });
        let slot = &mut self.fns[f.index()];
        slot.inlined_size = size.own.saturating_add(size.inlined);
        slot.heaviest = size.heaviest;
        let Some((call, callee)) = size.crossing else {
            return;
        };
        let name = &self.fn_defs[f.index()].name;
        let d = Diagnostic::error(
            codes::EXPANSION,
            self.exprs.span(call),
            format!("`{name}` would expand to more than {MAX_INLINED_NODES} nodes when inlined"),
        )
        .label(format!(
            "this call of `{}` brings it past the limit",
            self.fn_defs[callee.index()].name
        ))
        .hint(self.chain(f))
        .hint(SHARE_HINT);
        self.error(d);
        self.fns[f.index()].callable = false;
    }

    /// Adds one inlined call of `f` outside any function to the model's
    /// count; refuses it past the limit (reported once).
    pub(crate) fn charge_call(&mut self, f: FnId, span: Span) -> bool {
        let cost = self
            .fns
            .get(f.index())
            .map_or(0, |s| s.inlined_size)
            .saturating_add(1);
        let before = self.inlined_nodes;
        self.inlined_nodes = before.saturating_add(cost);
        if self.inlined_nodes <= MAX_INLINED_NODES {
            return true;
        }
        if before <= MAX_INLINED_NODES {
            let d = Diagnostic::error(
                codes::EXPANSION,
                span,
                format!(
                    "the model's calls would expand to more than {MAX_INLINED_NODES} nodes when inlined"
                ),
            )
            .label(format!(
                "this call of `{}` brings them past the limit",
                self.fn_defs[f.index()].name
            ))
            .hint(self.chain(f))
            .hint(SHARE_HINT);
            self.error(d);
        }
        false
    }

    /// `f` and the callees that inline most, down to a function that calls
    /// none: `f3` → `f2` → `f1` → `f0`, shortened in the middle.
    fn chain(&self, f: FnId) -> String {
        let mut names = Vec::new();
        let mut at = Some(f);
        while let Some(g) = at {
            // Functions do not call themselves (checked before), so the
            // chain ends; the bound only guards a malformed table.
            if names.len() > self.fns.len() {
                break;
            }
            names.push(format!("`{}`", self.fn_defs[g.index()].name));
            at = self.fns.get(g.index()).and_then(|s| s.heaviest);
        }
        let shown = if names.len() > 6 {
            let mut v = names[..3].to_vec();
            v.push("…".to_string());
            v.extend_from_slice(&names[names.len() - 2..]);
            v
        } else {
            names
        };
        format!("the calls that expand most: {}", shown.join(" → "))
    }
}

const SHARE_HINT: &str = "a call is inlined once per distinct list of arguments: compute a repeated value once in a `let` or a `param`, or restructure the functions so that each calls the next with the same arguments";
