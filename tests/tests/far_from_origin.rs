//! A model keeps its digits far from the ground origin.
//!
//! M, τc, τg, the Jacobians and the moment arms do not change when the
//! whole model is moved: here by D = (1000, −700, 400) m (random trees) or
//! (1000, −700, 0) m (thr_hip, whose planar loop keeps z). The compiled
//! quantities of the moved model must equal those of the model at the
//! origin to `1e-9` relative — what the rounding of positions of size |D|
//! allows (~|D|/size · 1e-16), not what quantities summed about the
//! origin would give (~(|D|/size)² · 1e-16 ≈ 1e-6 for M at 1 km).

use hilc_compiler::{CompiledModel, Data, Engine, compile};
use hilc_driver::load_model;
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::model::{BodyId, FrameRef, MuscleId};
use hilc_tests::reference::{self, RefTree, TreeOptions};
use hilc_tests::rng::Rng;
use nalgebra::Vector3;
use std::path::Path;

const TOL: f64 = 1e-9;

fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

/// `‖moved − at_origin‖ ≤ TOL ‖at_origin‖ + floor`; returns the relative
/// change where it means something (the quantity above its floor).
#[track_caller]
fn check(what: &str, moved: &[f64], at_origin: &[f64], floor: f64) -> f64 {
    assert_eq!(moved.len(), at_origin.len(), "{what}: lengths differ");
    let scale = norm(at_origin.iter().copied());
    let diff = norm(moved.iter().zip(at_origin).map(|(a, b)| a - b));
    assert!(
        diff <= TOL * scale + floor,
        "{what}: ‖moved − at origin‖ = {diff:e} against ‖at origin‖ = {scale:e}\n  moved     {moved:?}\n  at origin {at_origin:?}"
    );
    if scale > 0.0 && TOL * scale > floor {
        diff / scale
    } else {
        0.0
    }
}

fn compile_text(name: &str, text: &str) -> CompiledModel {
    let (_, out) = check_text(name, text, &CheckOptions::default());
    let Some(model) = out.model else {
        panic!("{name} does not check:\n{:#?}\n{text}", out.diagnostics)
    };
    compile(&model).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn evaluate(cm: &CompiledModel, q: &[f64], qd: &[f64], z: &[f64]) -> Data {
    let mut data = cm.new_data();
    data.set_q(q);
    data.set_qd(qd);
    data.set_z(z);
    cm.run(&mut data, Engine::Jit);
    data
}

#[test]
fn random_trees_moved_a_kilometre_keep_their_dynamics() {
    let offset = Vector3::new(1000.0, -700.0, 400.0);
    let mut worst = [0.0f64; 5];
    for seed in 0..40u64 {
        let tree = reference::random_tree(7000 + seed, &TreeOptions::default());
        let mut moved: RefTree = tree.clone();
        for b in moved.bodies.iter_mut().filter(|b| b.parent.is_none()) {
            b.parent_at += offset;
        }
        let near = compile_text("near.hil", &reference::to_hil(&tree, "near"));
        let far = compile_text("far.hil", &reference::to_hil(&moved, "far"));
        // Both compile the same coordinates in the same order.
        assert_eq!(
            near.names().free_coords,
            far.names().free_coords,
            "seed {seed}"
        );
        let mut rng = Rng::new(seed);
        for _ in 0..3 {
            let f = near.free_count();
            let q: Vec<f64> = (0..f).map(|_| rng.uniform(-1.5, 1.5)).collect();
            let qd: Vec<f64> = (0..f).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let z: Vec<f64> = (0..near.names().measured_coords.len())
                .map(|_| rng.uniform(-0.5, 0.5))
                .collect();
            let (a, b) = (evaluate(&far, &q, &qd, &z), evaluate(&near, &q, &qd, &z));
            let m = near.mass_matrix(&b);
            let mut w = |i: usize, r: f64| worst[i] = worst[i].max(r);
            w(
                0,
                check(&format!("seed {seed}: M"), far.mass_matrix(&a), m, 0.0),
            );
            // τc cancels exactly on some trees (one coordinate): there both
            // sides are round-off of the terms' size ~‖M‖ ‖q̇‖² (|D|-scaled).
            let terms = norm(m.iter().copied()) * qd.iter().map(|v| v * v).sum::<f64>();
            w(
                1,
                check(
                    &format!("seed {seed}: tau_c"),
                    far.tau_c(&a),
                    near.tau_c(&b),
                    1e-12 * terms,
                ),
            );
            w(
                2,
                check(
                    &format!("seed {seed}: tau_g"),
                    far.tau_g(&a),
                    near.tau_g(&b),
                    0.0,
                ),
            );
            for i in 0..tree.bodies.len() {
                let (bf, bn) = (
                    far.body(&a, BodyId(i as u32)),
                    near.body(&b, BodyId(i as u32)),
                );
                w(
                    3,
                    check(
                        &format!("seed {seed}: J_T of body {i}"),
                        bf.translational_jacobian,
                        bn.translational_jacobian,
                        0.0,
                    ),
                );
                w(
                    4,
                    check(
                        &format!("seed {seed}: J_R of body {i}"),
                        bf.rotational_jacobian,
                        bn.rotational_jacobian,
                        0.0,
                    ),
                );
            }
        }
    }
    eprintln!(
        "moved 1.3 km: largest relative change M {:.1e}, τc {:.1e}, τg {:.1e}, J_T {:.1e}, J_R {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

#[test]
fn thr_hip_moved_a_kilometre_keeps_its_dynamics_and_moment_arms() {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let text = std::fs::read_to_string(models.join("thr_hip.hil")).expect("thr_hip.hil reads");
    let anchor = "joint ankle: ground -> tibia {\n    parent at [0, 0, 0] m;";
    assert!(
        text.contains(anchor),
        "thr_hip's ankle is placed at the ground origin"
    );
    let moved_text = text.replace(
        anchor,
        "joint ankle: ground -> tibia {\n    parent at [1000, -700, 0] m;",
    );
    // In a directory of its own whose `data` is the models' data, so its
    // relative paths resolve as the original's do.
    let dir = std::env::temp_dir().join(format!("hilc-far-from-origin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let data = dir.join("data");
    if !data.exists() {
        std::os::unix::fs::symlink(models.join("data"), &data)
            .expect("the data directory is linked");
    }
    let moved_path = dir.join("thr_hip_far.hil");
    std::fs::write(&moved_path, moved_text).expect("the moved model is written");
    let loaded = load_model(&moved_path, &[]);
    let _ = std::fs::remove_dir_all(&dir);
    let far = compile(
        &loaded
            .unwrap_or_else(|_| panic!("the moved thr_hip checks"))
            .model,
    )
    .expect("compiles");
    let near_loaded =
        load_model(&models.join("thr_hip.hil"), &[]).unwrap_or_else(|_| panic!("thr_hip checks"));
    let near = compile(&near_loaded.model).expect("compiles");
    let f = near.free_count();
    let n_muscles = near_loaded.model.muscles.len();
    let off_ground = near_loaded
        .model
        .muscles
        .iter()
        .filter(|m| m.path.iter().all(|p| p.frame != FrameRef::Ground))
        .count();
    assert!(
        n_muscles >= 40 && off_ground >= 30,
        "thr_hip has its muscles, most of them off the foot"
    );
    let mut rng = Rng::new(3);
    let mut worst_arm = 0.0f64;
    for state in 0..5 {
        let q: Vec<f64> = if state == 0 {
            near.initial_q().to_vec()
        } else {
            near.initial_q()
                .iter()
                .map(|q0| q0 + rng.uniform(-0.4, 0.4))
                .collect()
        };
        let qd: Vec<f64> = (0..f).map(|_| rng.uniform(-2.0, 2.0)).collect();
        let z: Vec<f64> = (0..near.names().measured_coords.len())
            .map(|_| rng.uniform(-1e-3, 1e-3))
            .collect();
        let (a, b) = (evaluate(&far, &q, &qd, &z), evaluate(&near, &q, &qd, &z));
        check("thr_hip M", far.mass_matrix(&a), near.mass_matrix(&b), 0.0);
        check("thr_hip tau_c", far.tau_c(&a), near.tau_c(&b), 0.0);
        check("thr_hip tau_g", far.tau_g(&a), near.tau_g(&b), 0.0);
        check(
            "thr_hip G",
            far.loop_jacobian(&a),
            near.loop_jacobian(&b),
            0.0,
        );
        for j in 0..n_muscles {
            // The foot is ground: a muscle from it does not move with the
            // rest of the model.
            if near_loaded.model.muscles[j]
                .path
                .iter()
                .any(|p| p.frame == FrameRef::Ground)
            {
                continue;
            }
            let id = MuscleId(j as u32);
            let (mf, mn) = (far.muscle(&a, id), near.muscle(&b, id));
            check(
                &format!("thr_hip muscle {j} length"),
                &[mf.length],
                &[mn.length],
                0.0,
            );
            // Arms of a few tenths of a millimetre next to ones of
            // centimetres: compared against the largest arm of the muscle.
            let scale = norm(mn.moment_arms.iter().copied());
            worst_arm = worst_arm.max(check(
                &format!("thr_hip muscle {j} moment arms"),
                mf.moment_arms,
                mn.moment_arms,
                1e-12 * scale,
            ));
            check(
                &format!("thr_hip muscle {j} length rate"),
                &[mf.length_rate],
                &[mn.length_rate],
                1e-12,
            );
        }
    }
    eprintln!(
        "thr_hip moved 1.2 km: largest relative change of a muscle's moment arms {worst_arm:.1e}"
    );
}
