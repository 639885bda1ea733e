//! Unit tests of the expression DAG: differentiation against central finite
//! differences, folding against direct f64 arithmetic, hash-consing,
//! simplification, substitution and evaluation.

use super::testgen::{Ops, Rng, grow, squash, test_spline};
use super::*;

/// Central finite difference of `e` in `slot` at `x`.
fn central_difference(g: &Graph, e: ExprId, x: &[f64], slot: usize) -> f64 {
    let h = 1e-6 * x[slot].abs().max(1.0);
    let mut p = x.to_vec();
    let mut m = x.to_vec();
    p[slot] += h;
    m[slot] -= h;
    (g.eval(&[e], &p)[0] - g.eval(&[e], &m)[0]) / (2.0 * h)
}

fn assert_derivatives(g: &mut Graph, e: ExprId, x: &[f64], what: &str) {
    for slot in 0..x.len() {
        let d = g.diff(e, slot as u32);
        let an = g.eval(&[d], x)[0];
        let fd = central_difference(g, e, x, slot);
        let tol = 1e-5 * (1.0 + an.abs().max(fd.abs()));
        assert!(
            (an - fd).abs() <= tol,
            "{what}: d/dx{slot} at {x:?}: symbolic {an}, finite difference {fd}"
        );
    }
}

#[test]
fn every_op_differentiates_like_finite_differences() {
    let mut rng = Rng::new(7);
    for trial in 0..20 {
        let mut g = Graph::new();
        let s = test_spline(&mut g, &mut rng);
        let x = g.input(0);
        let y = g.input(1);
        let pt = [rng.uniform(-1.2, 1.2), rng.uniform(0.3, 1.5)];
        // Each entry is an expression in (x, y) with arguments in domain at
        // the sampled point (y > 0.3, |x| ≤ 1.2).
        let half = g.constant(0.5);
        let cases: Vec<(&str, ExprId)> = vec![
            ("add", g.add(x, y)),
            ("sub", g.sub(x, y)),
            ("mul", g.mul(x, y)),
            ("div", g.div(x, y)),
            ("neg", {
                let m = g.mul(x, y);
                g.neg(m)
            }),
            ("sqrt", g.sqrt(y)),
            ("sin", g.sin(x)),
            ("cos", g.cos(x)),
            ("tan", g.tan(x)),
            ("asin", {
                let t = g.mul(half, x);
                g.asin(t)
            }),
            ("acos", {
                let t = g.mul(half, x);
                g.acos(t)
            }),
            ("atan", g.atan(x)),
            ("exp", g.exp(x)),
            ("log", g.log(y)),
            ("powi3", g.powi(x, 3)),
            ("powi-2", g.powi(y, -2)),
            ("powf", g.powf(y, x)),
            ("powf const", {
                let c = g.constant(2.5);
                g.powf(y, c)
            }),
            ("atan2", g.atan2(x, y)),
            ("atan2 swapped", g.atan2(y, x)),
            ("spline", g.spline(s, x, 0)),
            ("spline d1", g.spline(s, x, 1)),
            ("spline d2", g.spline(s, x, 2)),
            ("spline of y", g.spline(s, y, 0)),
        ];
        for (name, e) in cases {
            assert_derivatives(&mut g, e, &pt, &format!("{name} (trial {trial})"));
        }
    }
}

#[test]
fn piecewise_ops_differentiate_away_from_kinks() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let sx = g.sin(x);
    let cy = g.cos(y);
    let c = g.lt(x, y);
    let cases = vec![
        ("abs", g.abs(sx)),
        ("min", g.min(sx, cy)),
        ("max", g.max(sx, cy)),
        ("select", g.select(c, sx, cy)),
    ];
    let mut rng = Rng::new(11);
    for _ in 0..50 {
        let pt = [rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0)];
        // Skip points within 1e-3 of a kink: |sin x| = 0, sin x = cos y,
        // x = y.
        let (a, b) = (pt[0].sin(), pt[1].cos());
        if a.abs() < 1e-3 || (a - b).abs() < 1e-3 || (pt[0] - pt[1]).abs() < 1e-3 {
            continue;
        }
        for &(name, e) in &cases {
            assert_derivatives(&mut g, e, &pt, name);
        }
    }
}

#[test]
fn random_chains_differentiate_like_finite_differences() {
    let mut rng = Rng::new(2024);
    for trial in 0..40 {
        let mut g = Graph::new();
        let s = test_spline(&mut g, &mut rng);
        let mut pool: Vec<ExprId> = (0..3).map(|i| g.input(i)).collect();
        let kinks = trial % 2 == 1;
        grow(
            &mut g,
            &mut rng,
            &mut pool,
            30,
            &[s],
            Ops {
                kinks,
                bools: false,
            },
        );
        let root = *pool.last().unwrap();
        let pt: Vec<f64> = (0..3).map(|_| rng.uniform(-1.0, 1.0)).collect();
        // With kinks a finite difference can straddle a switch; such a
        // point is detected by a large disagreement of the two one-sided
        // differences and skipped.
        if kinks {
            let v0 = g.eval(&[root], &pt)[0];
            let straddles = (0..3).any(|k| {
                let h = 1e-6;
                let mut p = pt.clone();
                p[k] += h;
                let fwd = (g.eval(&[root], &p)[0] - v0) / h;
                p[k] -= 2.0 * h;
                let bwd = (v0 - g.eval(&[root], &p)[0]) / h;
                (fwd - bwd).abs() > 1e-3 * (1.0 + fwd.abs())
            });
            if straddles {
                continue;
            }
        }
        assert_derivatives(&mut g, root, &pt, &format!("random chain {trial}"));
    }
}

#[test]
fn second_derivatives_match_finite_differences_of_first() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let xy = g.mul(x, y);
    let s = g.sin(xy);
    let e = g.powf(s, y);
    let dx = g.diff(e, 0);
    let pt = [0.7, 1.3];
    assert_derivatives(&mut g, dx, &pt, "d/dx of sin(xy)^y");
}

#[test]
fn derivative_of_inputs_and_constants() {
    let mut g = Graph::new();
    let x = g.input(3);
    let c = g.constant(2.0);
    let dx = g.diff(x, 3);
    let dy = g.diff(x, 4);
    let dc = g.diff(c, 3);
    assert_eq!(g.as_const(dx), Some(1.0));
    assert_eq!(g.as_const(dy), Some(0.0));
    assert_eq!(g.as_const(dc), Some(0.0));
    // A slot whose mask bit collides with x's (3 + 128) is still 0.
    let d = g.diff(x, 131);
    assert_eq!(g.as_const(d), Some(0.0));
    // d/dx (x·x + 2x) = 2x + 2 evaluated at x = 5.
    let xx = g.mul(x, x);
    let tx = g.mul(c, x);
    let e = g.add(xx, tx);
    let de = g.diff(e, 3);
    let mut inputs = vec![0.0; 4];
    inputs[3] = 5.0;
    assert_eq!(g.eval(&[de], &inputs)[0], 12.0);
}

#[test]
fn diff_is_memoised() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let s = g.sin(x);
    let e = g.mul(s, y);
    let d1 = g.diff(e, 0);
    let len = g.len();
    let d2 = g.diff(e, 0);
    assert_eq!(d1, d2);
    assert_eq!(g.len(), len, "a repeated diff must not create nodes");
    // Differentiating an expression sharing `s` reuses ∂s/∂x.
    let two = g.constant(2.0);
    let e2 = g.add(s, two);
    let d3 = g.diff(e2, 0);
    assert_eq!(d3, g.cos(x));
}

#[test]
fn booleans_and_select_conditions_have_no_derivative() {
    let mut g = Graph::new();
    let x = g.input(0);
    let zero = g.constant(0.0);
    let c = g.lt(x, zero);
    let dc = g.diff(c, 0);
    assert_eq!(g.as_const(dc), Some(0.0));
    let nx = g.neg(x);
    let e = g.select(c, nx, x);
    let d = g.diff(e, 0);
    let neg_one = g.constant(-1.0);
    let one = g.constant(1.0);
    assert_eq!(*g.node(d), Node::Select(c, neg_one, one));
}

#[test]
fn constant_folding_equals_direct_f64_evaluation() {
    let mut rng = Rng::new(99);
    for _ in 0..50 {
        let a = rng.uniform(-3.0, 3.0);
        let b = rng.uniform(0.1, 3.0);
        let mut g = Graph::new();
        let ca = g.constant(a);
        let cb = g.constant(b);
        let unary: Vec<(ExprId, f64)> = vec![
            (g.neg(ca), -a),
            (g.sqrt(cb), b.sqrt()),
            (g.sin(ca), a.sin()),
            (g.cos(ca), a.cos()),
            (g.tan(ca), a.tan()),
            (g.asin(cb), b.asin()),
            (g.acos(cb), b.acos()),
            (g.atan(ca), a.atan()),
            (g.exp(ca), a.exp()),
            (g.log(cb), b.ln()),
            (g.abs(ca), a.abs()),
            (g.add(ca, cb), a + b),
            (g.sub(ca, cb), a - b),
            (g.mul(ca, cb), a * b),
            (g.div(ca, cb), a / b),
            (g.powf(cb, ca), b.powf(a)),
            (g.atan2(ca, cb), a.atan2(b)),
            (g.min(ca, cb), if a < b { a } else { b }),
            (g.max(ca, cb), if a > b { a } else { b }),
            (g.powi(ca, 2), a * a),
            (g.powi(ca, 3), a * a * a),
            (g.powi(cb, -1), 1.0 / b),
            (g.powi(ca, 0), 1.0),
            (g.lt(ca, cb), f64::from(u8::from(a < b))),
            (g.ge(ca, cb), f64::from(u8::from(a >= b))),
            (g.eq(ca, ca), 1.0),
            (g.ne(ca, cb), f64::from(u8::from(a != b))),
        ];
        for (i, (e, want)) in unary.into_iter().enumerate() {
            let got = g
                .as_const(e)
                .unwrap_or_else(|| panic!("case {i} did not fold"));
            // NaN (acos/asin of b > 1) compares by NaN-ness.
            assert!(
                got.to_bits() == want.to_bits()
                    || (got.is_nan() && want.is_nan())
                    || (got == 0.0 && want == 0.0),
                "case {i}: folded {got}, direct {want}"
            );
        }
    }
    // powi of larger exponents agrees with powf to rounding.
    let mut g = Graph::new();
    let c = g.constant(1.1);
    let p = g.powi(c, 13);
    assert!((g.as_const(p).unwrap() - 1.1f64.powf(13.0)).abs() < 1e-13);
}

#[test]
fn spline_of_a_constant_folds_to_its_value() {
    let mut g = Graph::new();
    let s = Spline::natural(&[0.0, 1.0, 3.0], &[1.0, -1.0, 2.0]).unwrap();
    let direct = s.eval(0.4, 1);
    let id = g.add_spline(s);
    let c = g.constant(0.4);
    let e = g.spline(id, c, 1);
    assert_eq!(g.as_const(e), Some(direct));
    let x = g.input(0);
    let d4 = g.spline(id, x, 4);
    assert_eq!(g.as_const(d4), Some(0.0));
}

#[test]
fn hash_consing_shares_equal_subexpressions() {
    let mut g = Graph::new();
    let build = |g: &mut Graph| {
        let x = g.input(0);
        let y = g.input(1);
        let s = g.sin(x);
        let p = g.mul(s, y);
        let c = g.constant(3.0);
        g.powf(p, c)
    };
    let a = build(&mut g);
    let n = g.len();
    let b = build(&mut g);
    assert_eq!(a, b);
    assert_eq!(g.len(), n);
    // Constants are compared by bits, with −0 normalised.
    let z = g.constant(0.0);
    assert_eq!(g.constant(-0.0), z);
    assert_eq!(g.as_const(z).unwrap().to_bits(), 0.0f64.to_bits());
    let nan1 = g.constant(f64::NAN);
    assert_eq!(g.constant(f64::NAN), nan1);
}

#[test]
fn commutative_operations_are_canonical() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    assert_eq!(g.add(x, y), g.add(y, x));
    assert_eq!(g.mul(x, y), g.mul(y, x));
    assert_eq!(g.min(x, y), g.min(y, x));
    assert_eq!(g.max(x, y), g.max(y, x));
    assert_eq!(g.eq(x, y), g.eq(y, x));
    assert_eq!(g.ne(x, y), g.ne(y, x));
    let a = g.lt(x, y);
    let b = g.gt(x, y);
    assert_eq!(g.and(a, b), g.and(b, a));
    assert_eq!(g.or(a, b), g.or(b, a));
    // Non-commutative ones keep their order.
    assert_ne!(g.sub(x, y), g.sub(y, x));
    assert_ne!(g.lt(x, y), g.lt(y, x));
    assert_ne!(g.atan2(x, y), g.atan2(y, x));
}

#[test]
fn simplification_identities() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let m1 = g.constant(-1.0);
    let nx = g.neg(x);
    let ny = g.neg(y);
    assert_eq!(g.add(x, zero), x);
    assert_eq!(g.add(zero, x), x);
    assert_eq!(g.sub(x, zero), x);
    assert_eq!(g.sub(zero, x), nx);
    assert_eq!(g.sub(x, x), zero);
    assert_eq!(g.mul(x, one), x);
    assert_eq!(g.mul(one, x), x);
    assert_eq!(g.mul(x, zero), zero);
    assert_eq!(g.mul(x, m1), nx);
    assert_eq!(g.neg(nx), x);
    assert_eq!(g.div(x, one), x);
    assert_eq!(g.div(zero, x), zero);
    let xx = g.div(x, x);
    assert!(
        matches!(g.node(xx), Node::Binary(BinaryOp::Div, ..)),
        "x/x must not fold"
    );
    assert_eq!(g.powi(x, 0), one);
    assert_eq!(g.powi(x, 1), x);
    let c = g.lt(x, y);
    assert_eq!(g.select(one, x, y), x);
    assert_eq!(g.select(zero, x, y), y);
    assert_eq!(g.select(c, x, x), x);
    let xy = g.mul(x, y);
    assert_eq!(g.mul(nx, ny), xy);
    assert_eq!(g.add(x, ny), g.sub(x, y));
    // c1·(c2·x) → (c1c2)·x
    let two = g.constant(2.0);
    let three = g.constant(3.0);
    let six = g.constant(6.0);
    let tx = g.mul(two, x);
    assert_eq!(g.mul(three, tx), g.mul(six, x));
    // Logic with constants.
    assert_eq!(g.and(one, c), c);
    assert_eq!(g.and(c, zero), zero);
    assert_eq!(g.or(zero, c), c);
    assert_eq!(g.or(c, one), one);
    let nc = g.not(c);
    assert_eq!(g.not(nc), c);
    assert_eq!(g.select(nc, x, y), g.select(c, y, x));
    assert!(g.is_bool(c) && g.is_bool(nc) && !g.is_bool(x));
}

#[test]
fn simplified_expressions_evaluate_like_the_originals() {
    // The sign rules are exact in IEEE arithmetic: check them bitwise
    // against direct evaluation.
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let nx = g.neg(x);
    let ny = g.neg(y);
    let e1 = g.mul(nx, y); // −(x·y)
    let e2 = g.div(x, ny); // −(x/y)
    let e3 = g.sub(x, ny); // x + y
    let e4 = g.add(nx, y); // y − x
    let mut rng = Rng::new(5);
    for _ in 0..100 {
        let (a, b) = (rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0));
        let v = g.eval(&[e1, e2, e3, e4], &[a, b]);
        assert_eq!(v[0].to_bits(), ((-a) * b).to_bits());
        assert_eq!(v[1].to_bits(), (a / (-b)).to_bits());
        assert_eq!(v[2].to_bits(), (a - (-b)).to_bits());
        assert_eq!(v[3].to_bits(), ((-a) + b).to_bits());
    }
}

#[test]
fn substitute_replaces_inputs_and_folds() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let z = g.input(2);
    let s = g.sin(x);
    let e = g.mul(s, y);
    let e = g.add(e, z);
    // x ← y + 1.
    let one = g.constant(1.0);
    let y1 = g.add(y, one);
    let map: HashMap<u32, ExprId> = [(0, y1)].into_iter().collect();
    let r = g.substitute(e, &map);
    for &(b, c) in &[(0.3, 2.0), (-1.2, 0.5)] {
        let got = g.eval(&[r], &[0.0, b, c])[0];
        let want = (b + 1.0).sin() * b + c;
        assert_eq!(got.to_bits(), want.to_bits());
    }
    // Substituting constants for every input folds completely.
    let c2 = g.constant(2.0);
    let c3 = g.constant(3.0);
    let c4 = g.constant(4.0);
    let all: HashMap<u32, ExprId> = [(0, c2), (1, c3), (2, c4)].into_iter().collect();
    let k = g.substitute(e, &all);
    assert_eq!(g.as_const(k), Some(2.0f64.sin() * 3.0 + 4.0));
    // Untouched expressions come back unchanged.
    let w = g.input(7);
    assert_eq!(g.substitute(s, &HashMap::from([(7, w)])), s);
}

#[test]
fn eval_handles_booleans_selects_and_splines() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let c = g.lt(x, y);
    let d = g.ge(x, y);
    let both = g.and(c, d);
    let either = g.or(c, d);
    let sel = g.select(c, x, y);
    let s = Spline::natural(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
    let sv = s.eval(0.25, 0);
    let sid = g.add_spline(s);
    let sp = g.spline(sid, x, 0);
    let v = g.eval(&[c, d, both, either, sel, sp], &[0.25, 1.0]);
    assert_eq!(v, vec![1.0, 0.0, 0.0, 1.0, 0.25, sv]);
}

#[test]
fn dag_and_tree_sizes_follow_closed_forms() {
    // e_0 = x, e_{k+1} = e_k · e_k: the DAG has k + 1 nodes, the tree
    // 2^(k+1) − 1.
    let mut g = Graph::new();
    let mut e = g.input(0);
    for k in 1..=40u32 {
        e = g.mul(e, e);
        assert_eq!(g.dag_size(&[e]), k as usize + 1);
        assert_eq!(g.tree_size(&[e]), 2f64.powi(k as i32 + 1) - 1.0);
    }
    // Saturates rather than overflowing.
    for _ in 0..2000 {
        e = g.mul(e, e);
    }
    assert_eq!(g.tree_size(&[e]), f64::INFINITY);
    let x = g.input(0);
    let y = g.input(1);
    let s = g.add(x, y);
    assert_eq!(g.dag_size(&[s, x]), 3);
    assert_eq!(g.tree_size(&[s, x]), 4.0);
}

#[test]
fn very_deep_expressions_do_not_overflow_the_stack() {
    let mut g = Graph::new();
    let x = g.input(0);
    let mut e = x;
    let n = 200_000;
    for i in 0..n {
        let c = g.constant(1.0 + (i % 7) as f64);
        let t = g.mul(c, x);
        e = g.add(e, t);
    }
    let d = g.diff(e, 0);
    // d/dx (x + Σ c_i x) = 1 + Σ c_i.
    let sum: f64 = 1.0 + (0..n).map(|i| 1.0 + (i % 7) as f64).sum::<f64>();
    let v = g.eval(&[d], &[0.5])[0];
    assert!((v - sum).abs() < 1e-6 * sum);
    let y = g.input(1);
    let r = g.substitute(e, &HashMap::from([(0, y)]));
    assert!(g.dag_size(&[r]) > n);
}

#[test]
fn squash_is_bounded_and_smooth() {
    // The test generator's squashing map: independent closed form.
    let mut g = Graph::new();
    let x = g.input(0);
    let s = squash(&mut g, x);
    for &v in &[-10.0, -1.0, 0.0, 0.5, 100.0] {
        let got = g.eval(&[s], &[v])[0];
        assert!((got - v / (1.0 + v * v).sqrt()).abs() < 1e-15);
        assert!(got.abs() < 1.0);
    }
}
