//! The JIT against the interpreter and direct f64 arithmetic, bit for bit.

use super::*;
use crate::backend::interp::Interpreter;
use crate::ir::expr::testgen::{Ops, Rng, grow, test_spline};
use crate::ir::expr::{ExprId, Graph};
use crate::ir::tape::{StageSpec, schedule};
use std::time::Instant;

const _: () = {
    const fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<JitProgram>();
};

/// A random multi-stage program over `3 · stages` inputs; returns the
/// graph, the stage specs and the input slots.
fn random_program(
    rng: &mut Rng,
    n_stages: usize,
    nodes_per_stage: usize,
    outputs_per_stage: usize,
) -> (Graph, Vec<StageSpec>) {
    let mut g = Graph::new();
    let splines = [test_spline(&mut g, rng), test_spline(&mut g, rng)];
    let mut pool: Vec<ExprId> = Vec::new();
    let mut bools = Vec::new();
    let mut specs = Vec::new();
    let mut next_out = 1000u32;
    for k in 0..n_stages {
        for s in 0..3 {
            pool.push(g.input((3 * k + s) as u32));
        }
        bools.extend(grow(
            &mut g,
            rng,
            &mut pool,
            nodes_per_stage,
            &splines,
            Ops {
                kinks: true,
                bools: true,
            },
        ));
        let mut outputs = Vec::new();
        for j in 0..outputs_per_stage {
            // The newest node always, so the whole stage is exercised.
            let e = if j == 0 {
                *pool.last().unwrap()
            } else if !bools.is_empty() && rng.chance(0.2) {
                bools[rng.below(bools.len())]
            } else {
                pool[rng.below(pool.len())]
            };
            outputs.push((e, next_out));
            next_out += 1;
        }
        specs.push(StageSpec {
            name: format!("stage{k}"),
            outputs,
        });
    }
    (g, specs)
}

fn random_inputs(rng: &mut Rng, data_len: u32, n_inputs: usize) -> Vec<f64> {
    let mut data = vec![0.0; data_len as usize];
    for v in data.iter_mut().take(n_inputs) {
        *v = rng.uniform(-2.0, 2.0);
    }
    data
}

fn assert_bits_equal(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            x.to_bits() == y.to_bits(),
            "{what}: slot {i}: {x:e} vs {y:e}"
        );
    }
}

#[test]
fn jit_matches_interpreter_and_eval_on_random_programs() {
    let mut rng = Rng::new(0xC0FFEE);
    for trial in 0..300 {
        let n_stages = 1 + rng.below(3);
        let (n_nodes, n_out) = (10 + rng.below(40), 1 + rng.below(5));
        let (g, specs) = random_program(&mut rng, n_stages, n_nodes, n_out);
        let p = schedule(&g, &specs, 500);
        let jit = JitProgram::compile(&p).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let mut interp = Interpreter::new(&p);
        for _ in 0..3 {
            let inputs = random_inputs(&mut rng, p.data_len, 3 * n_stages);
            let mut a = inputs.clone();
            let mut b = inputs.clone();
            // Stage by stage, so a mismatch points at its stage.
            for k in 0..n_stages {
                interp.run_stage(k, &mut a);
                jit.run_stage(k, &mut b);
                assert_bits_equal(&a, &b, &format!("trial {trial} stage {k}"));
            }
            for spec in &specs {
                for &(e, slot) in &spec.outputs {
                    let want = g.eval(&[e], &inputs)[0];
                    assert!(
                        want.to_bits() == b[slot as usize].to_bits(),
                        "trial {trial}: eval {want:e} vs jit {:e}",
                        b[slot as usize]
                    );
                }
            }
        }
    }
}

#[test]
fn chunked_stages_match_unchunked() {
    let mut rng = Rng::new(77);
    for trial in 0..20 {
        let (g, specs) = random_program(&mut rng, 2, 80, 6);
        let p = schedule(&g, &specs, 500);
        let whole = JitProgram::compile(&p).unwrap();
        let chunked = JitProgram::compile_with_chunk_len(&p, 1 + rng.below(20)).unwrap();
        let mut interp = Interpreter::new(&p);
        let inputs = random_inputs(&mut rng, p.data_len, 6);
        let (mut a, mut b, mut c) = (inputs.clone(), inputs.clone(), inputs);
        interp.run_all(&mut a);
        whole.run_all(&mut b);
        chunked.run_all(&mut c);
        assert_bits_equal(&a, &b, &format!("trial {trial} whole"));
        assert_bits_equal(&a, &c, &format!("trial {trial} chunked"));
    }
}

#[test]
fn every_operation_matches_direct_f64_computation() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let s = crate::spline::Spline::natural(&[0.0, 1.0, 2.0, 4.0], &[0.0, 2.0, -1.0, 0.5]).unwrap();
    let s_copy = s.clone();
    let sid = g.add_spline(s);
    let c = g.lt(x, y);
    let nc = g.not(c);
    let le = g.le(x, y);
    let both = g.and(c, le);
    let either = g.or(nc, le);
    let outs: Vec<ExprId> = vec![
        g.add(x, y),
        g.sub(x, y),
        g.mul(x, y),
        g.div(x, y),
        g.neg(x),
        g.sqrt(y),
        g.sin(x),
        g.cos(x),
        g.tan(x),
        g.asin(x),
        g.acos(x),
        g.atan(x),
        g.exp(x),
        g.log(y),
        g.abs(x),
        g.powf(y, x),
        g.atan2(x, y),
        g.min(x, y),
        g.max(x, y),
        g.powi(x, 7),
        g.powi(y, -3),
        c,
        nc,
        both,
        either,
        g.select(c, x, y),
        g.spline(sid, x, 0),
        g.spline(sid, y, 1),
        g.spline(sid, x, 2),
        g.spline(sid, x, 3),
    ];
    let spec = StageSpec {
        name: "ops".into(),
        outputs: outs
            .iter()
            .enumerate()
            .map(|(i, &e)| (e, 2 + i as u32))
            .collect(),
    };
    let p = schedule(&g, &[spec], 100);
    let jit = JitProgram::compile(&p).unwrap();
    for &(a, b) in &[(0.3, 1.7), (-0.6, 0.4), (0.5, 0.5), (-0.25, 3.5)] {
        let mut data = vec![0.0; p.data_len as usize];
        data[0] = a;
        data[1] = b;
        jit.run_all(&mut data);
        let p7 = {
            // x^7 by squaring: x, x², x·x², x⁴, (x·x²)·x⁴.
            let x2 = a * a;
            let acc = a * x2;
            let x4 = x2 * x2;
            acc * x4
        };
        let pm3 = {
            let y2 = b * b;
            1.0 / (b * y2)
        };
        let t = |v: bool| if v { 1.0 } else { 0.0 };
        let want = [
            a + b,
            a - b,
            a * b,
            a / b,
            -a,
            b.sqrt(),
            a.sin(),
            a.cos(),
            a.tan(),
            a.asin(),
            a.acos(),
            a.atan(),
            a.exp(),
            b.ln(),
            a.abs(),
            b.powf(a),
            a.atan2(b),
            if a < b { a } else { b },
            if a > b { a } else { b },
            p7,
            pm3,
            t(a < b),
            t(a >= b),
            t(a < b && a <= b),
            t(a >= b || a <= b),
            if a < b { a } else { b },
            s_copy.eval(a, 0),
            s_copy.eval(b, 1),
            s_copy.eval(a, 2),
            s_copy.eval(a, 3),
        ];
        for (i, w) in want.iter().enumerate() {
            let got = data[2 + i];
            assert!(
                got.to_bits() == w.to_bits(),
                "output {i} at ({a}, {b}): jit {got:e}, direct {w:e}"
            );
        }
    }
}

#[test]
fn nan_and_infinity_propagate_identically() {
    let mut g = Graph::new();
    let x = g.input(0);
    let y = g.input(1);
    let outs = [
        g.div(x, y),
        g.sqrt(x),
        g.log(x),
        g.min(x, y),
        g.max(x, y),
        g.ne(x, y),
        g.eq(x, y),
        g.powi(y, -2),
    ];
    let spec = StageSpec {
        name: "edge".into(),
        outputs: outs
            .iter()
            .enumerate()
            .map(|(i, &e)| (e, 2 + i as u32))
            .collect(),
    };
    let p = schedule(&g, &[spec], 20);
    let jit = JitProgram::compile(&p).unwrap();
    let mut interp = Interpreter::new(&p);
    for &(a, b) in &[
        (-1.0, 0.0),
        (f64::NAN, 1.0),
        (1.0, f64::NAN),
        (f64::INFINITY, f64::INFINITY),
        (0.0, -0.0),
    ] {
        let mut d1 = vec![0.0; p.data_len as usize];
        d1[0] = a;
        d1[1] = b;
        let mut d2 = d1.clone();
        interp.run_all(&mut d1);
        jit.run_all(&mut d2);
        assert_bits_equal(&d1, &d2, &format!("({a}, {b})"));
    }
}

#[test]
fn programs_can_be_shared_across_threads() {
    let mut g = Graph::new();
    let x = g.input(0);
    let s = g.sin(x);
    let p = schedule(
        &g,
        &[StageSpec {
            name: "s".into(),
            outputs: vec![(s, 1)],
        }],
        2,
    );
    let jit = Arc::new(JitProgram::compile(&p).unwrap());
    let handles: Vec<_> = (0..4)
        .map(|i| {
            let jit = Arc::clone(&jit);
            std::thread::spawn(move || {
                let mut data = [i as f64, 0.0];
                jit.run_all(&mut data);
                data[1] == (i as f64).sin()
            })
        })
        .collect();
    for h in handles {
        assert!(h.join().unwrap());
    }
    assert!(jit.code_size() > 0);
    // The raw function pointer computes the same.
    let mut data = [0.5, 0.0];
    // SAFETY: `jit` is alive and the buffer has data_len slots.
    unsafe { (jit.stage_fn(0))(data.as_mut_ptr()) };
    assert_eq!(data[1], 0.5f64.sin());
}

#[test]
fn empty_stages_compile_and_do_nothing() {
    let g = Graph::new();
    let p = schedule(&g, &[StageSpec::default()], 0);
    let jit = JitProgram::compile(&p).unwrap();
    let mut data: [f64; 0] = [];
    jit.run_all(&mut data);
    assert_eq!(jit.num_stages(), 1);
}

#[test]
#[should_panic(expected = "data buffer has")]
fn short_buffers_are_rejected() {
    let mut g = Graph::new();
    let x = g.input(3);
    let s = g.sin(x);
    let p = schedule(
        &g,
        &[StageSpec {
            name: "s".into(),
            outputs: vec![(s, 4)],
        }],
        5,
    );
    let jit = JitProgram::compile(&p).unwrap();
    let mut data = [0.0; 3];
    jit.run_all(&mut data);
}

#[test]
fn errors_display_their_cause() {
    let e = JitError::DataTooLarge { data_len: u32::MAX };
    assert!(e.to_string().contains("too large"));
    let e = JitError::Codegen {
        function: "stage 'x'".into(),
        message: "verifier".into(),
    };
    assert!(e.to_string().contains("stage 'x'") && e.to_string().contains("verifier"));
}

type Mat = [[ExprId; 3]; 3];

fn mat_mul(g: &mut Graph, a: &Mat, b: &Mat) -> Mat {
    let mut out = [[ExprId(0); 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            let mut acc = g.constant(0.0);
            for k in 0..3 {
                let t = g.mul(a[i][k], b[k][j]);
                acc = g.add(acc, t);
            }
            *cell = acc;
        }
    }
    out
}

/// Elementary rotation about axis `axis` by the angle `q`.
fn rot(g: &mut Graph, axis: usize, q: ExprId) -> Mat {
    let (c, s) = (g.cos(q), g.sin(q));
    let ns = g.neg(s);
    let (zero, one) = (g.constant(0.0), g.constant(1.0));
    let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut m = [[zero; 3]; 3];
    m[axis][axis] = one;
    m[i][i] = c;
    m[j][j] = c;
    m[i][j] = ns;
    m[j][i] = s;
    m
}

/// A kinematics-like workload: a chain of bodies, each rotated by three
/// joint angles relative to its parent. Stage 0 outputs the body
/// positions and their Jacobian ∂p/∂q, stage 1 the velocities J q̇,
/// stage 2 the convective accelerations (∂(J q̇)/∂q) q̇.
fn chain_model(bodies: usize) -> (Graph, Vec<StageSpec>, usize) {
    let mut g = Graph::new();
    let n_q = bodies * 3;
    let q: Vec<ExprId> = (0..n_q).map(|i| g.input(i as u32)).collect();
    let qd: Vec<ExprId> = (0..n_q).map(|i| g.input((n_q + i) as u32)).collect();
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    let mut r: Mat = [[zero; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        row[i] = one;
    }
    let mut p = [zero; 3];
    let mut pos = Vec::new();
    for b in 0..bodies {
        for axis in [2, 1, 0] {
            let e = rot(&mut g, axis, q[3 * b + (2 - axis)]);
            r = mat_mul(&mut g, &r, &e);
        }
        let l = [0.3 + 0.01 * b as f64, 0.05, -0.02];
        for (i, pi) in p.iter_mut().enumerate() {
            for (k, &lk) in l.iter().enumerate() {
                let c = g.constant(lk);
                let t = g.mul(r[i][k], c);
                *pi = g.add(*pi, t);
            }
        }
        pos.extend(p);
    }
    let mut vel = Vec::new();
    let mut jac = Vec::new();
    for &pi in &pos {
        let mut v = zero;
        for k in 0..n_q {
            let d = g.diff(pi, k as u32);
            jac.push(d);
            let t = g.mul(d, qd[k]);
            v = g.add(v, t);
        }
        vel.push(v);
    }
    let mut acc = Vec::new();
    for &v in &vel {
        let mut a = zero;
        for k in 0..n_q {
            let d = g.diff(v, k as u32);
            let t = g.mul(d, qd[k]);
            a = g.add(a, t);
        }
        acc.push(a);
    }
    let mut slot = (2 * n_q) as u32;
    let mut outs = |es: &[ExprId]| {
        es.iter()
            .map(|&e| {
                slot += 1;
                (e, slot - 1)
            })
            .collect::<Vec<_>>()
    };
    let mut s0 = outs(&pos);
    s0.extend(outs(&jac));
    let specs = vec![
        StageSpec {
            name: "position".into(),
            outputs: s0,
        },
        StageSpec {
            name: "velocity".into(),
            outputs: outs(&vel),
        },
        StageSpec {
            name: "acceleration".into(),
            outputs: outs(&acc),
        },
    ];
    (g, specs, 2 * n_q)
}

#[test]
fn a_large_program_compiles_quickly_and_matches_the_interpreter() {
    let t0 = Instant::now();
    let (g, specs, n_inputs) = chain_model(10);
    let t_build = t0.elapsed();
    let t1 = Instant::now();
    let p = schedule(&g, &specs, 10_000);
    let t_sched = t1.elapsed();
    let n_inst = p.len();
    assert!(
        n_inst >= 20_000,
        "workload too small: {n_inst} instructions"
    );
    let t2 = Instant::now();
    let jit = JitProgram::compile(&p).unwrap();
    let t_jit = t2.elapsed();
    eprintln!(
        "large program: {} graph nodes, {n_inst} tape instructions ({:?} per stage), \
         graph {t_build:?}, schedule {t_sched:?}, JIT compile {t_jit:?}, {} bytes of code",
        g.len(),
        p.stages.iter().map(|t| t.len()).collect::<Vec<_>>(),
        jit.code_size()
    );
    let mut rng = Rng::new(3);
    let inputs = random_inputs(&mut rng, p.data_len, n_inputs);
    let (mut a, mut b) = (inputs.clone(), inputs);
    Interpreter::new(&p).run_all(&mut a);
    jit.run_all(&mut b);
    assert_bits_equal(&a, &b, "large program");
}
