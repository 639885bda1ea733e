//! The compiled dynamics of random trees against the textbook oracle.
//!
//! Each seed draws a random tree (revolute and prismatic motions about
//! arbitrary axes, fixed placements and orientations, fixed and measured
//! amounts), writes it as `.hil`, checks and compiles it, and compares at
//! random states: r_i, S_i, J_Ti, J_Ri (frame composition and geometric
//! Jacobians), M (CRBA), τc and τg (RNEA), entry by entry with
//! `|a − b| ≤ 1e-10 · max(1, |b|)`.

use hilc_compiler::{CompiledModel, Data, Engine, compile};
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::model::BodyId;
use hilc_tests::reference::{self, RefTree, TreeOptions};
use hilc_tests::rng::Rng;
use std::time::{Duration, Instant};

const SEEDS: u64 = 100;
const STATES: usize = 3;
const TOL: f64 = 1e-10;

#[track_caller]
fn assert_close(what: &str, seed: u64, got: &[f64], expected: &[f64]) {
    assert_eq!(got.len(), expected.len(), "seed {seed}: {what}: lengths differ");
    for (i, (a, b)) in got.iter().zip(expected).enumerate() {
        assert!(
            (a - b).abs() <= TOL * b.abs().max(1.0),
            "seed {seed}: {what}[{i}] = {a}, reference {b} (difference {:e})",
            (a - b).abs()
        );
    }
}

/// A row-major copy of an nalgebra matrix.
fn row_major(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)])).collect()
}

fn compile_tree(tree: &RefTree, seed: u64) -> CompiledModel {
    let text = reference::to_hil(tree, &format!("tree{seed}"));
    let (_, out) = check_text(&format!("tree{seed}.hil"), &text, &CheckOptions::default());
    let Some(model) = out.model else {
        panic!("seed {seed}: the random tree does not check:\n{:#?}\n{text}", out.diagnostics);
    };
    compile(&model).unwrap_or_else(|e| panic!("seed {seed}: compile failed: {e}\n{text}"))
}

/// q, q̇, z̄ at random, and their position in the compiled model's order
/// (the names are `q{k}` and `z{k}`, k the reference's index).
fn set_state(cm: &CompiledModel, data: &mut Data, q: &[f64], qd: &[f64], z: &[f64]) {
    let index = |name: &str| name[1..].parse::<usize>().expect("coordinate names are q{k} / z{k}");
    let names = cm.names();
    let q_c: Vec<f64> = names.free_coords.iter().map(|n| q[index(n)]).collect();
    let qd_c: Vec<f64> = names.free_coords.iter().map(|n| qd[index(n)]).collect();
    let z_c: Vec<f64> = names.measured_coords.iter().map(|n| z[index(n)]).collect();
    data.set_q(&q_c);
    data.set_qd(&qd_c);
    data.set_z(&z_c);
}

#[test]
fn random_trees_match_the_recursive_reference() {
    let opts = TreeOptions::default();
    let mut compile_time = Duration::ZERO;
    let (mut derive, mut jit) = (Duration::ZERO, Duration::ZERO);
    let mut slowest = (Duration::ZERO, 0);
    let mut max_f = 0;
    for seed in 0..SEEDS {
        let tree = reference::random_tree(seed, &opts);
        let start = Instant::now();
        let cm = compile_tree(&tree, seed);
        let took = start.elapsed();
        compile_time += took;
        derive += cm.stats().derive_time + cm.stats().schedule_time;
        jit += cm.stats().jit_time;
        if took > slowest.0 {
            slowest = (took, seed);
        }
        let f = tree.n_free;
        max_f = max_f.max(f);
        assert_eq!(cm.free_count(), f, "seed {seed}");
        // The compiled coordinate order must be the reference's (order of
        // appearance) for the matrices to compare without permutation.
        for (k, name) in cm.names().free_coords.iter().enumerate() {
            assert_eq!(name, &reference::free_name(k), "seed {seed}");
        }
        for (k, name) in cm.names().measured_coords.iter().enumerate() {
            assert_eq!(name, &reference::measured_name(k), "seed {seed}");
        }
        let mut rng = Rng::new(seed ^ 0x5eed);
        let mut data = cm.new_data();
        for _ in 0..STATES {
            let q: Vec<f64> = (0..f).map(|_| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)).collect();
            let qd: Vec<f64> = (0..f).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let z: Vec<f64> = (0..tree.n_measured).map(|_| rng.uniform(-0.1, 0.1)).collect();
            set_state(&cm, &mut data, &q, &qd, &z);
            cm.run(&mut data, Engine::Jit);

            let frames = reference::body_frames(&tree, &q, &z);
            let jacobians = reference::jacobians(&tree, &q, &z);
            for (i, body) in tree.bodies.iter().enumerate() {
                let b = cm.body(&data, BodyId(i as u32));
                let (rot, origin) = frames[i];
                let r = rot * body.com + origin;
                assert_close(&format!("r[{}]", body.name), seed, b.com_position, r.as_slice());
                let rot_rm: Vec<f64> = (0..3).flat_map(|r| (0..3).map(move |c| rot[(r, c)])).collect();
                assert_close(&format!("R[{}]", body.name), seed, b.rotation, &rot_rm);
                let (jt, jr) = &jacobians[i];
                assert_close(&format!("J_T[{}]", body.name), seed, b.translational_jacobian, &row_major(jt));
                assert_close(&format!("J_R[{}]", body.name), seed, b.rotational_jacobian, &row_major(jr));
            }
            let m = reference::crba(&tree, &q, &z);
            assert_close("M", seed, cm.mass_matrix(&data), &row_major(&m));
            let tc = reference::tau_c(&tree, &q, &qd, &z);
            assert_close("tau_c", seed, cm.tau_c(&data), tc.as_slice());
            let tg = reference::tau_g(&tree, &q, &z);
            assert_close("tau_g", seed, cm.tau_g(&data), tg.as_slice());
        }
    }
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    eprintln!(
        "{SEEDS} random trees (f up to {max_f}): check + compile {:.0} ms in total ({:.0} ms derivation and \
         scheduling, {:.0} ms code generation), {:.1} ms on average, slowest {:.1} ms (seed {})",
        ms(compile_time),
        ms(derive),
        ms(jit),
        ms(compile_time) / SEEDS as f64,
        ms(slowest.0),
        slowest.1
    );
}
