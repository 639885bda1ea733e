//! Tests of the bound on inlining: sizes counted by hand, chains that
//! share their calls accepted, chains that do not refused at the call that
//! crosses the limit.

use super::expansion::body_size;
use super::tests::within;
use super::*;
use crate::diag::codes;
use std::time::Duration;

/// `f0(x) = sin(x)` and `f_i(x) = f_{i-1}(A) + f_{i-1}(B)` for i < `levels`,
/// one function a line, with the model after them.
fn chain(levels: usize, a: &str, b: &str, model_items: &str) -> String {
    let mut text = String::from("fn f0(x: 1) -> 1 { sin(x) }\n");
    for i in 1..levels {
        let p = i - 1;
        text.push_str(&format!("fn f{i}(x: 1) -> 1 {{ f{p}({a}) + f{p}({b}) }}\n"));
    }
    text.push_str(&format!(
        "model p {{\n  body bob {{ mass 1 kg; com [0, -1, 0] m; inertia diag(0, 0, 0) kg*m^2; }}\n  joint pivot: ground -> bob {{ rotate z free theta = 30 deg; }}\n{model_items}\n}}\n"
    ));
    text
}

/// The size of one inlined call of each function, in declaration order
/// (each calls only functions declared before it).
fn sizes(m: &Model) -> Vec<u64> {
    let mut out: Vec<u64> = Vec::new();
    for f in &m.fns {
        let mut roots = f.lets.clone();
        roots.push(f.body);
        let s = body_size(&m.exprs, &roots, |g| out[g.index()]);
        out.push(s.own + s.inlined);
    }
    out
}

fn check_ok(text: &str) -> Model {
    let (sm, out) = check_text("t.hil", text, &CheckOptions::default());
    match out.model {
        Some(m) => m,
        None => panic!("{}", crate::diag::render_all(&out.diagnostics, &sm)),
    }
}

#[test]
fn a_chain_that_repeats_its_arguments_grows_linearly() {
    let text = chain(80, "x", "x", "  output a = f79(theta) * 1 rad;");
    let m = within(Duration::from_secs(10), move || check_ok(&text));
    // f0: `x`, `sin(x)`; f_i: `x`, `f(x)`, `x`, `f(x)`, `+` — and the one
    // distinct call inlines f_{i-1}.
    let got = sizes(&m);
    for (i, s) in got.iter().enumerate() {
        assert_eq!(*s, 2 + 5 * i as u64, "f{i}");
    }
}

#[test]
fn a_node_counts_the_scalar_operations_of_its_shape() {
    let text = format!(
        "fn turn(a: angle) -> rot3 {{ rotx(a) * rotz(a) }}\n{}",
        chain(1, "", "", "  output r = turn(theta) * [1, 0, 0] m;")
    );
    let m = check_ok(&text);
    let turn = m.fns.iter().position(|f| f.name == "turn").unwrap();
    // `a` (1), `rotx(a)` (45), `a` (1), `rotz(a)` (45), the product (45).
    assert_eq!(sizes(&m)[turn], 137);
}

/// Size of one inlined call of f_k in the chain with arguments `x + 1` and
/// `2 * x`: s_0 = 2, s_k = 9 + 2 s_{k-1}, so s_k = 11·2^k − 9.
fn doubling_size(k: u32) -> u64 {
    11 * (1u64 << k) - 9
}

#[test]
fn a_chain_that_changes_its_arguments_is_refused_where_it_crosses_the_limit() {
    let text = chain(40, "x + 1", "2 * x", "  output a = f39(theta) * 1 rad;");
    let (sm, out) = within(Duration::from_secs(10), move || {
        check_text("t.hil", &text, &CheckOptions::default())
    });
    // f_m inlines its callee twice: the second call crosses the limit.
    let m = (1..40)
        .find(|&m| 2 * doubling_size(m - 1) > MAX_INLINED_NODES)
        .unwrap();
    let errors: Vec<_> = out.diagnostics.iter().filter(|d| d.is_error()).collect();
    assert_eq!(errors.len(), 1, "{:?}", out.diagnostics);
    let d = errors[0];
    assert_eq!(d.code, codes::EXPANSION);
    assert_eq!(sm.text(d.span), format!("f{}(2 * x)", m - 1));
    // Line 1 holds f0, so f_m is on line m + 1.
    let (line, _) = sm.file(d.span.file).line_col(d.span.lo as usize);
    assert_eq!(line, m as usize + 1);
    assert!(d.message.contains(&format!("`f{m}`")), "{}", d.message);
    let chain = format!("`f{m}` → `f{}` → `f{}`", m - 1, m - 2);
    assert!(d.hints.iter().any(|h| h.contains(&chain)), "{:?}", d.hints);
}

#[test]
fn the_calls_of_a_model_add_up() {
    // f12 inlines 2·s_11 nodes, within the limit; each call outside a
    // function costs s_12 + 1, and the third such call crosses the limit.
    assert!(2 * doubling_size(11) <= MAX_INLINED_NODES);
    let per_call = doubling_size(12) + 1;
    assert!(2 * per_call <= MAX_INLINED_NODES && 3 * per_call > MAX_INLINED_NODES);
    let outputs = "  output a = f12(theta / 1 rad) * 1 rad;\n  output b = f12(2 * theta / 1 rad) * 1 rad;\n  output c = f12(3 * theta / 1 rad) * 1 rad;";
    let text = chain(13, "x + 1", "2 * x", outputs);
    let (sm, out) = check_text("t.hil", &text, &CheckOptions::default());
    let errors: Vec<_> = out.diagnostics.iter().filter(|d| d.is_error()).collect();
    assert_eq!(errors.len(), 1, "{:?}", out.diagnostics);
    assert_eq!(errors[0].code, codes::EXPANSION);
    assert_eq!(sm.text(errors[0].span), "f12(3 * theta / 1 rad)");
    // Two of them fit.
    let two = chain(
        13,
        "x + 1",
        "2 * x",
        &outputs[..outputs.rfind('\n').unwrap()],
    );
    check_ok(&two);
}
