//! Every shipped model (`models/*.hil`) compiled and checked against
//! itself by independent means at random states:
//! - the JIT and the reference interpreter agree to 1e-14 relative;
//! - J_T and J_R are the derivatives of the positions and orientations
//!   (central finite differences in q);
//! - ā, ᾱ and η̄ are the time derivatives of v, ω and ġ along q(t) = q + t q̇
//!   (central finite differences in time, q̈ = 0, driven coordinates moving);
//! - G = ∂g/∂q, and moment arms = −∂L/∂q for muscles and ligaments;
//! - M is symmetric positive definite.

use hilc_compiler::{CompiledModel, Data, Engine, SlotRange, Stage, compile};
use hilc_driver::load_model;
use hilc_lang::model::{BodyId, LigamentId, MuscleId};
use hilc_runtime::linalg::cholesky_in_place;
use hilc_tests::rng::Rng;
use hilc_tests::shipped_models;
use std::path::Path;

fn compile_file(path: &Path) -> CompiledModel {
    let loaded = load_model(path, &[])
        .unwrap_or_else(|f| panic!("{} does not check: {}", path.display(), f.message));
    compile(&loaded.model).unwrap_or_else(|e| panic!("{} does not compile: {e}", path.display()))
}

/// A random state near the initial pose: t, q, q̇, z̄.
struct State {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    z: Vec<f64>,
}

fn random_state(cm: &CompiledModel, rng: &mut Rng) -> State {
    let f = cm.free_count();
    let bz = cm.names().measured_coords.len();
    State {
        t: rng.uniform(0.0, 3.0),
        q: cm
            .initial_q()
            .iter()
            .map(|q0| q0 + rng.uniform(-0.5, 0.5))
            .collect(),
        qd: (0..f).map(|_| rng.uniform(-2.0, 2.0)).collect(),
        z: (0..bz).map(|_| rng.uniform(-0.004, 0.004)).collect(),
    }
}

fn evaluate(cm: &CompiledModel, data: &mut Data, t: f64, q: &[f64], qd: &[f64], z: &[f64]) {
    data.set_time(t);
    data.set_q(q);
    data.set_qd(qd);
    data.set_z(z);
    cm.run(data, Engine::Jit);
}

fn slice(data: &Data, r: SlotRange) -> Vec<f64> {
    data.slice(r).to_vec()
}

/// `|a − b| ≤ tol · max(scale, |a|, |b|)` entry by entry.
#[track_caller]
fn assert_close(what: &str, got: &[f64], expected: &[f64], tol: f64, scale: f64) {
    assert_eq!(got.len(), expected.len(), "{what}: lengths differ");
    for (i, (a, b)) in got.iter().zip(expected).enumerate() {
        let bound = tol * scale.max(a.abs()).max(b.abs());
        assert!(
            (a - b).abs() <= bound,
            "{what}[{i}]: {a} vs {b} (difference {:e}, bound {bound:e})",
            (a - b).abs()
        );
    }
}

#[test]
fn jit_and_interpreter_agree_on_every_shipped_model() {
    let mut rng = Rng::new(7);
    for path in shipped_models() {
        let cm = compile_file(&path);
        let mut interpreter = cm.interpreter();
        let (mut jit, mut interp) = (cm.new_data(), cm.new_data());
        let outputs = cm.layout().carry_base as usize;
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let s = random_state(&cm, &mut rng);
            for data in [&mut jit, &mut interp] {
                data.set_time(s.t);
                data.set_q(&s.q);
                data.set_qd(&s.qd);
                data.set_z(&s.z);
            }
            cm.run(&mut jit, Engine::Jit);
            cm.run(&mut interp, Engine::Interpreter(&mut interpreter));
            for (i, (a, b)) in jit.values()[..outputs]
                .iter()
                .zip(&interp.values()[..outputs])
                .enumerate()
            {
                // Slots of stages not compiled (force Jacobians by default)
                // hold NaN in both.
                if a.is_nan() && b.is_nan() {
                    continue;
                }
                let scale = a.abs().max(b.abs());
                let diff = (a - b).abs();
                assert!(
                    diff <= 1e-14 * scale,
                    "{}: slot {i}: JIT {a} vs interpreter {b}",
                    path.display()
                );
                if scale > 0.0 {
                    worst = worst.max(diff / scale);
                }
            }
        }
        eprintln!(
            "{}: largest relative JIT–interpreter difference {worst:e}",
            path.display()
        );
    }
}

/// vee(A) of a (nearly) skew-symmetric row-major 3×3 matrix.
fn vee(a: &[f64; 9]) -> [f64; 3] {
    [
        0.5 * (a[7] - a[5]),
        0.5 * (a[2] - a[6]),
        0.5 * (a[3] - a[1]),
    ]
}

/// (Ṡ) Sᵀ for row-major 3×3 matrices.
fn mul_transposed(a: &[f64], b: &[f64]) -> [f64; 9] {
    let mut r = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            r[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * j + k]).sum();
        }
    }
    r
}

#[test]
fn jacobians_are_the_derivatives_of_positions_orientations_and_path_lengths() {
    let mut rng = Rng::new(11);
    let h = 1e-6;
    for path in shipped_models() {
        let cm = compile_file(&path);
        let f = cm.free_count();
        let layout = cm.layout().clone();
        let mut data = cm.new_data();
        let (mut plus, mut minus) = (cm.new_data(), cm.new_data());
        for _ in 0..5 {
            let s = random_state(&cm, &mut rng);
            evaluate(&cm, &mut data, s.t, &s.q, &s.qd, &s.z);
            for k in 0..f {
                let (mut qp, mut qm) = (s.q.clone(), s.q.clone());
                qp[k] += h;
                qm[k] -= h;
                evaluate(&cm, &mut plus, s.t, &qp, &s.qd, &s.z);
                evaluate(&cm, &mut minus, s.t, &qm, &s.qd, &s.z);
                let d = |r: SlotRange| -> Vec<f64> {
                    plus.slice(r)
                        .iter()
                        .zip(minus.slice(r))
                        .map(|(a, b)| (a - b) / (2.0 * h))
                        .collect()
                };
                for (i, body) in layout.bodies.iter().enumerate() {
                    let name = &cm.names().bodies[i];
                    let jt = cm.body(&data, BodyId(i as u32)).translational_jacobian;
                    let column: Vec<f64> = (0..3).map(|row| jt[row * f + k]).collect();
                    assert_close(
                        &format!("{}: J_T of {name}, column {k}", path.display()),
                        &column,
                        &d(body.com_position),
                        1e-6,
                        1.0,
                    );
                    let s_dot: Vec<f64> = d(body.rotation);
                    let omega = vee(&mul_transposed(&s_dot, data.slice(body.rotation)));
                    let jr = cm.body(&data, BodyId(i as u32)).rotational_jacobian;
                    let column: Vec<f64> = (0..3).map(|row| jr[row * f + k]).collect();
                    assert_close(
                        &format!("{}: J_R of {name}, column {k}", path.display()),
                        &column,
                        &omega,
                        1e-6,
                        1.0,
                    );
                }
                let bc = cm.constraint_count();
                if bc > 0 {
                    let g_jac = cm.loop_jacobian(&data);
                    let column: Vec<f64> = (0..bc).map(|row| g_jac[row * f + k]).collect();
                    assert_close(
                        &format!("{}: G column {k}", path.display()),
                        &column,
                        &d(layout.constraint_residual),
                        1e-6,
                        1.0,
                    );
                }
                for (j, m) in layout.muscles.iter().enumerate() {
                    let arm = cm.muscle(&data, MuscleId(j as u32)).moment_arms[k];
                    let fd = -d(m.length)[0];
                    assert_close(
                        &format!("{}: moment arm {j}, coordinate {k}", path.display()),
                        &[arm],
                        &[fd],
                        1e-6,
                        1e-3,
                    );
                }
                for (j, l) in layout.ligaments.iter().enumerate() {
                    let arm = cm.ligament(&data, LigamentId(j as u32)).moment_arms[k];
                    let fd = -d(l.length)[0];
                    assert_close(
                        &format!("{}: ligament arm {j}, coordinate {k}", path.display()),
                        &[arm],
                        &[fd],
                        1e-6,
                        1e-3,
                    );
                }
            }
        }
    }
}

#[test]
fn velocity_products_are_the_time_derivatives_along_the_motion() {
    let mut rng = Rng::new(13);
    let h = 1e-6;
    for path in shipped_models() {
        let cm = compile_file(&path);
        let layout = cm.layout().clone();
        let mut data = cm.new_data();
        let (mut plus, mut minus) = (cm.new_data(), cm.new_data());
        for _ in 0..5 {
            let s = random_state(&cm, &mut rng);
            evaluate(&cm, &mut data, s.t, &s.q, &s.qd, &s.z);
            let qp: Vec<f64> = s.q.iter().zip(&s.qd).map(|(q, v)| q + h * v).collect();
            let qm: Vec<f64> = s.q.iter().zip(&s.qd).map(|(q, v)| q - h * v).collect();
            evaluate(&cm, &mut plus, s.t + h, &qp, &s.qd, &s.z);
            evaluate(&cm, &mut minus, s.t - h, &qm, &s.qd, &s.z);
            let d = |r: SlotRange| -> Vec<f64> {
                plus.slice(r)
                    .iter()
                    .zip(minus.slice(r))
                    .map(|(a, b)| (a - b) / (2.0 * h))
                    .collect()
            };
            for (i, body) in layout.bodies.iter().enumerate() {
                let name = &cm.names().bodies[i];
                let p = path.display();
                assert_close(
                    &format!("{p}: v of {name}"),
                    &slice(&data, body.com_velocity),
                    &d(body.com_position),
                    1e-6,
                    1.0,
                );
                assert_close(
                    &format!("{p}: ā of {name}"),
                    &slice(&data, body.com_acceleration_bias),
                    &d(body.com_velocity),
                    1e-6,
                    1.0,
                );
                assert_close(
                    &format!("{p}: ᾱ of {name}"),
                    &slice(&data, body.angular_acceleration_bias),
                    &d(body.angular_velocity),
                    1e-6,
                    1.0,
                );
            }
            if cm.constraint_count() > 0 {
                let p = path.display();
                assert_close(
                    &format!("{p}: ġ"),
                    &slice(&data, layout.constraint_rate),
                    &d(layout.constraint_residual),
                    1e-6,
                    1.0,
                );
                assert_close(
                    &format!("{p}: η̄"),
                    &slice(&data, layout.constraint_bias),
                    &d(layout.constraint_rate),
                    1e-6,
                    1.0,
                );
            }
            for (j, m) in layout.muscles.iter().enumerate() {
                let p = path.display();
                assert_close(
                    &format!("{p}: dL/dt of muscle {j}"),
                    &slice(&data, m.length_rate),
                    &d(m.length),
                    1e-6,
                    1e-3,
                );
            }
        }
    }
}

#[test]
fn mass_matrices_are_symmetric_positive_definite() {
    let mut rng = Rng::new(17);
    for path in shipped_models() {
        let cm = compile_file(&path);
        let f = cm.free_count();
        let mut data = cm.new_data();
        for _ in 0..50 {
            let s = random_state(&cm, &mut rng);
            evaluate(&cm, &mut data, s.t, &s.q, &s.qd, &s.z);
            let m = cm.mass_matrix(&data).to_vec();
            for i in 0..f {
                for j in 0..f {
                    assert_eq!(
                        m[i * f + j],
                        m[j * f + i],
                        "{}: M not symmetric at ({i}, {j})",
                        path.display()
                    );
                }
            }
            let mut l = m.clone();
            assert!(
                cholesky_in_place(&mut l, f).is_ok(),
                "{}: M not positive definite at q = {:?}",
                path.display(),
                s.q
            );
        }
    }
}

#[test]
fn stages_can_run_one_by_one() {
    // Running the position stage and then the velocity stage gives what
    // running the model does.
    let mut rng = Rng::new(19);
    for path in shipped_models() {
        let cm = compile_file(&path);
        let s = random_state(&cm, &mut rng);
        let (mut whole, mut staged) = (cm.new_data(), cm.new_data());
        evaluate(&cm, &mut whole, s.t, &s.q, &s.qd, &s.z);
        staged.set_time(s.t);
        staged.set_q(&s.q);
        staged.set_qd(&s.qd);
        staged.set_z(&s.z);
        for stage in Stage::ALL {
            cm.run_stage(stage, &mut staged, Engine::Jit);
        }
        // Bit for bit; slots of stages not compiled hold NaN in both.
        let bits = |d: &Data| d.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&whole), bits(&staged), "{}", path.display());
    }
}
