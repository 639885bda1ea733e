//! Tests of the whole lowering on hand-built models: analytic solutions,
//! finite differences of the compiled quantities, JIT against the
//! interpreter.

use crate::compiled::{CompiledModel, Data, Engine, Stage};
use crate::ir::expr::testgen::Rng;
use crate::tests::model::*;
use hilc_lang::model::*;

const G: f64 = 9.81;
const H: f64 = 1e-6;
const FD_TOL: f64 = 1e-6;

fn pendulum(m: f64, l: f64, izz: f64) -> ModelBuilder {
    let mut b = ModelBuilder::new("pendulum");
    let mass = b.num(m);
    let bob = b.body(
        "bob",
        mass,
        [0.0, -l, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, izz],
    );
    b.joint(
        "pivot",
        FrameRef::Ground,
        bob,
        [0.0; 3],
        [0.0; 3],
        vec![rotate([0.0, 0.0, 1.0], TestAmount::Free("theta", 0.5))],
        [0.0; 3],
        [0.0; 3],
    );
    b
}

fn inertia(rng: &mut Rng) -> [f64; 9] {
    // A diagonal-dominant symmetric tensor with the triangle inequality.
    let (a, b, c) = (
        rng.uniform(0.01, 0.05),
        rng.uniform(0.01, 0.05),
        rng.uniform(0.01, 0.05),
    );
    let (xy, xz, yz) = (
        rng.uniform(-0.003, 0.003),
        rng.uniform(-0.003, 0.003),
        rng.uniform(-0.003, 0.003),
    );
    [b + c, xy, xz, xy, a + c, yz, xz, yz, a + b]
}

/// Three bodies in a branching tree with arbitrary axes, placements,
/// orientations, a fixed and a measured motion.
fn tree3() -> ModelBuilder {
    let mut rng = Rng::new(7);
    let mut b = ModelBuilder::new("tree3");
    let masses = [1.5, 0.8, 2.2].map(|m| b.num(m));
    let b0 = b.body("b0", masses[0], [0.1, -0.2, 0.05], inertia(&mut rng));
    let b1 = b.body("b1", masses[1], [-0.05, 0.15, 0.2], inertia(&mut rng));
    let b2 = b.body("b2", masses[2], [0.2, 0.02, -0.1], inertia(&mut rng));
    b.joint(
        "j0",
        FrameRef::Ground,
        b0,
        [0.1, 0.2, -0.3],
        [0.3, -0.2, 0.5],
        vec![
            rotate([0.0, 0.0, 1.0], TestAmount::Free("q0", 0.1)),
            translate([0.3, -1.0, 0.5], TestAmount::Free("q1", 0.05)),
            rotate([1.0, 2.0, -0.5], TestAmount::Free("q2", -0.2)),
        ],
        [0.05, -0.1, 0.02],
        [-0.4, 0.1, 0.2],
    );
    b.joint(
        "j1",
        FrameRef::Body(b0),
        b1,
        [0.3, -0.1, 0.2],
        [0.1, 0.7, -0.3],
        vec![
            rotate([0.0, 1.0, 0.0], TestAmount::Fixed(0.4)),
            translate([1.0, 0.0, 0.0], TestAmount::Measured("z0")),
            rotate([0.2, 0.5, 1.0], TestAmount::Free("q3", 0.3)),
        ],
        [0.1, 0.0, -0.2],
        [0.0, 0.2, 0.1],
    );
    b.joint(
        "j2",
        FrameRef::Body(b0),
        b2,
        [-0.2, 0.3, 0.1],
        [0.0, 0.0, 0.0],
        vec![
            rotate([1.0, 0.0, 0.0], TestAmount::Free("q4", 0.2)),
            rotate([0.0, 0.0, 1.0], TestAmount::Free("q5", -0.4)),
        ],
        [0.0, -0.25, 0.0],
        [0.2, 0.0, -0.1],
    );
    b
}

/// A pendulum whose pivot is driven along x: `d = a sin(ω t)`.
fn driven_pendulum(m: f64, l: f64, amplitude: f64, omega: f64) -> ModelBuilder {
    let mut b = ModelBuilder::new("driven");
    let mass = b.num(m);
    let bob = b.body("bob", mass, [0.0, -l, 0.0], [0.0; 9]);
    let t = b.ex(Ex::Time, Shape::Scalar);
    let w = b.num(omega);
    let wt = b.bin(BinOp::Mul, w, t, Shape::Scalar);
    let s = b.builtin(Builtin::Sin, vec![wt], Shape::Scalar);
    let a = b.num(amplitude);
    let d = b.bin(BinOp::Mul, a, s, Shape::Scalar);
    b.joint(
        "pivot",
        FrameRef::Ground,
        bob,
        [0.0; 3],
        [0.0; 3],
        vec![
            translate([1.0, 0.0, 0.0], TestAmount::Driven("d", d)),
            rotate([0.0, 0.0, 1.0], TestAmount::Free("theta", 0.3)),
        ],
        [0.0; 3],
        [0.0; 3],
    );
    b
}

fn body_vec(
    cm: &CompiledModel,
    d: &Data,
    i: usize,
    pick: impl Fn(&crate::ir::layout::BodySlots) -> crate::ir::layout::SlotRange,
) -> Vec<f64> {
    d.slice(pick(&cm.layout().bodies[i])).to_vec()
}

/// ω from a rotation's derivative: the axial vector of Ṡ Sᵀ.
fn omega_from(s: &[f64], s_dot: &[f64]) -> [f64; 3] {
    let mut w = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            w[3 * i + j] = (0..3).map(|k| s_dot[3 * i + k] * s[3 * j + k]).sum();
        }
    }
    [
        0.5 * (w[7] - w[5]),
        0.5 * (w[2] - w[6]),
        0.5 * (w[3] - w[1]),
    ]
}

fn column(m: &[f64], rows: usize, cols: usize, k: usize) -> Vec<f64> {
    (0..rows).map(|r| m[r * cols + k]).collect()
}

/// Every generic property at a few random states.
fn check_generic(cm: &CompiledModel, seed: u64, states: usize) {
    let mut rng = Rng::new(seed);
    let f = cm.free_count();
    let mut interp = cm.interpreter();
    for _ in 0..states {
        let s = State::random(cm, &mut rng);
        let d = run(cm, &s);
        // JIT and interpreter agree bit for bit.
        let mut di = cm.new_data();
        di.set_time(s.t);
        di.set_q(&s.q);
        di.set_qd(&s.qd);
        di.set_z(&s.z);
        cm.run(&mut di, Engine::Interpreter(&mut interp));
        for (i, (a, b)) in d.values().iter().zip(di.values()).enumerate() {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "slot {i}: jit {a} vs interpreter {b}"
            );
        }
        // M symmetric positive definite (Cholesky succeeds).
        let m = cm.mass_matrix(&d).to_vec();
        for a in 0..f {
            for b in 0..f {
                assert_eq!(m[a * f + b], m[b * f + a], "M not symmetric");
            }
        }
        assert!(cholesky_ok(&m, f), "M not positive definite: {m:?}");

        for i in 0..cm.names().bodies.len() {
            let jt = body_vec(cm, &d, i, |b| b.translational_jacobian);
            let jr = body_vec(cm, &d, i, |b| b.rotational_jacobian);
            let rot = body_vec(cm, &d, i, |b| b.rotation);
            for k in 0..f {
                let fd = central(
                    cm,
                    |h| s.nudged(k, h),
                    |d| body_vec(cm, d, i, |b| b.com_position),
                    H,
                );
                assert_close(
                    &format!("body {i} J_T column {k}"),
                    &column(&jt, 3, f, k),
                    &fd,
                    FD_TOL,
                );
                let ds = central(
                    cm,
                    |h| s.nudged(k, h),
                    |d| body_vec(cm, d, i, |b| b.rotation),
                    H,
                );
                assert_close(
                    &format!("body {i} J_R column {k}"),
                    &column(&jr, 3, f, k),
                    &omega_from(&rot, &ds),
                    FD_TOL,
                );
            }
            // Velocities and accelerations along the motion (q̈ = 0).
            let v = body_vec(cm, &d, i, |b| b.com_velocity);
            let fd_v = central(
                cm,
                |h| s.advanced(h),
                |d| body_vec(cm, d, i, |b| b.com_position),
                H,
            );
            assert_close(&format!("body {i} v"), &v, &fd_v, FD_TOL);
            let w = body_vec(cm, &d, i, |b| b.angular_velocity);
            let ds = central(
                cm,
                |h| s.advanced(h),
                |d| body_vec(cm, d, i, |b| b.rotation),
                H,
            );
            assert_close(&format!("body {i} ω"), &w, &omega_from(&rot, &ds), FD_TOL);
            let a = body_vec(cm, &d, i, |b| b.com_acceleration_bias);
            let fd_a = central(
                cm,
                |h| s.advanced(h),
                |d| body_vec(cm, d, i, |b| b.com_velocity),
                H,
            );
            assert_close(&format!("body {i} ā"), &a, &fd_a, FD_TOL);
            let al = body_vec(cm, &d, i, |b| b.angular_acceleration_bias);
            let fd_al = central(
                cm,
                |h| s.advanced(h),
                |d| body_vec(cm, d, i, |b| b.angular_velocity),
                H,
            );
            assert_close(&format!("body {i} ᾱ"), &al, &fd_al, FD_TOL);
        }
        // Loops: G = ∂g/∂q, ġ and η̄ along the motion.
        let bc = cm.constraint_count();
        if bc > 0 {
            let gj = cm.loop_jacobian(&d).to_vec();
            let res = cm.layout().constraint_residual;
            for k in 0..f {
                let fd = central(cm, |h| s.nudged(k, h), |d| d.slice(res).to_vec(), H);
                assert_close(
                    &format!("G column {k}"),
                    &column(&gj, bc, f, k),
                    &fd,
                    FD_TOL,
                );
            }
            let rate = d.slice(cm.layout().constraint_rate).to_vec();
            let fd = central(cm, |h| s.advanced(h), |d| d.slice(res).to_vec(), H);
            assert_close("dg/dt", &rate, &fd, FD_TOL);
            let bias = cm.loop_bias(&d).to_vec();
            let rl = cm.layout().constraint_rate;
            let fd = central(cm, |h| s.advanced(h), |d| d.slice(rl).to_vec(), H);
            assert_close("η̄", &bias, &fd, FD_TOL);
        }
        // Paths: moment arms = −∂L/∂q, rates along the motion.
        for j in 0..cm.names().muscles.len() {
            let mu = cm.muscle(&d, MuscleId(j as u32));
            let ls = cm.layout().muscles[j].length;
            for k in 0..f {
                let fd = central(cm, |h| s.nudged(k, h), |d| d.slice(ls).to_vec(), H);
                assert_close(
                    &format!("muscle {j} moment arm {k}"),
                    &[mu.moment_arms[k]],
                    &[-fd[0]],
                    FD_TOL,
                );
            }
            let fd = central(cm, |h| s.advanced(h), |d| d.slice(ls).to_vec(), H);
            assert_close(
                &format!("muscle {j} length rate"),
                &[mu.length_rate],
                &fd,
                FD_TOL,
            );
        }
    }
}

fn cholesky_ok(m: &[f64], n: usize) -> bool {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if d <= 0.0 {
            return false;
        }
        l[j * n + j] = d.sqrt();
        for i in j + 1..n {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / l[j * n + j];
        }
    }
    true
}

/// τc against Lagrange's equations for a scleronomic model:
/// τc_k = Σ_j Ṁ_kj q̇_j − ½ q̇ᵀ (∂M/∂q_k) q̇, and τg against −∂V/∂q with
/// V = −Σ m_i g · r_i.
fn check_lagrange(cm: &CompiledModel, masses: &[f64], gravity: [f64; 3], seed: u64) {
    let mut rng = Rng::new(seed);
    let f = cm.free_count();
    let mm = cm.layout().mass_matrix;
    for _ in 0..3 {
        let s = State::random(cm, &mut rng);
        let d = run(cm, &s);
        let m_dot = central(cm, |h| s.advanced(h), |d| d.slice(mm).to_vec(), H);
        let mut expected = vec![0.0; f];
        for k in 0..f {
            let dm = central(cm, |h| s.nudged(k, h), |d| d.slice(mm).to_vec(), H);
            let mut e = 0.0;
            for a in 0..f {
                e += m_dot[k * f + a] * s.qd[a];
                for b in 0..f {
                    e -= 0.5 * s.qd[a] * dm[a * f + b] * s.qd[b];
                }
            }
            expected[k] = e;
        }
        assert_close("τc (Lagrange)", cm.tau_c(&d), &expected, 1e-5);
        let potential = |d: &Data| {
            let v: f64 = (0..masses.len())
                .map(|i| {
                    let r = body_vec(cm, d, i, |b| b.com_position);
                    -masses[i] * (gravity[0] * r[0] + gravity[1] * r[1] + gravity[2] * r[2])
                })
                .sum();
            vec![v]
        };
        let fd: Vec<f64> = (0..f)
            .map(|k| -central(cm, |h| s.nudged(k, h), potential, H)[0])
            .collect();
        assert_close("τg (potential)", cm.tau_g(&d), &fd, FD_TOL);
    }
}

#[test]
fn pendulum_matches_the_analytic_solution() {
    let (m, l, izz) = (2.0, 0.7, 0.3);
    let cm = pendulum(m, l, izz).compile();
    assert_eq!(cm.names().free_coords, ["theta"]);
    assert_eq!(cm.initial_q(), [0.5]);
    for theta in [-2.0, -0.3, 0.0, 0.5, 1.9] {
        let s = State {
            t: 0.0,
            q: vec![theta],
            qd: vec![1.7],
            z: vec![],
        };
        let d = run(&cm, &s);
        assert_close("M", cm.mass_matrix(&d), &[m * l * l + izz], 1e-15);
        assert_close("τg", cm.tau_g(&d), &[-m * G * l * theta.sin()], 1e-15);
        assert_close("τc", cm.tau_c(&d), &[0.0], 1e-15);
        let bk = cm.body(&d, BodyId(0));
        assert_close(
            "r",
            bk.com_position,
            &[l * theta.sin(), -l * theta.cos(), 0.0],
            1e-15,
        );
        assert_close(
            "J_T",
            bk.translational_jacobian,
            &[l * theta.cos(), l * theta.sin(), 0.0],
            1e-15,
        );
        assert_close("J_R", bk.rotational_jacobian, &[0.0, 0.0, 1.0], 0.0);
    }
    check_generic(&cm, 1, 3);
}

#[test]
fn prismatic_joint_along_an_oblique_axis() {
    let mut b = ModelBuilder::new("slider");
    let mass = b.num(3.0);
    let body = b.body(
        "s",
        mass,
        [0.1, 0.2, 0.3],
        [0.1, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.1],
    );
    b.joint(
        "j",
        FrameRef::Ground,
        body,
        [0.0; 3],
        [0.0; 3],
        vec![translate([1.0, 1.0, 0.0], TestAmount::Free("s", 0.0))],
        [0.0; 3],
        [0.0; 3],
    );
    let cm = b.compile();
    let d = run(
        &cm,
        &State {
            t: 0.0,
            q: vec![0.4],
            qd: vec![2.0],
            z: vec![],
        },
    );
    let u = std::f64::consts::FRAC_1_SQRT_2;
    assert_close("M", cm.mass_matrix(&d), &[3.0], 1e-15);
    assert_close("τg", cm.tau_g(&d), &[-3.0 * G * u], 1e-15);
    assert_close("τc", cm.tau_c(&d), &[0.0], 1e-15);
    assert_close(
        "r",
        cm.body(&d, BodyId(0)).com_position,
        &[0.1 + 0.4 * u, 0.2 + 0.4 * u, 0.3],
        1e-15,
    );
}

#[test]
fn branching_tree_passes_the_finite_difference_checks() {
    let b = tree3();
    let cm = b.compile();
    assert_eq!(cm.names().free_coords, ["q0", "q1", "q2", "q3", "q4", "q5"]);
    assert_eq!(cm.names().measured_coords, ["z0"]);
    check_generic(&cm, 2, 3);
    check_lagrange(&cm, &[1.5, 0.8, 2.2], [0.0, -G, 0.0], 3);
}

#[test]
fn driven_pivot_adds_its_inertial_force() {
    let (m, l, a, w) = (1.3, 0.6, 0.2, 3.0);
    let cm = driven_pendulum(m, l, a, w).compile();
    assert_eq!(cm.names().driven_coords, ["d"]);
    assert_eq!(cm.free_count(), 1);
    for (t, theta, thd) in [(0.0, 0.3, 1.0), (0.4, -1.0, -2.0), (1.3, 2.0, 0.5)] {
        let d = run(
            &cm,
            &State {
                t,
                q: vec![theta],
                qd: vec![thd],
                z: vec![],
            },
        );
        // τc = m l cos θ · d̈ with d̈ = −a ω² sin(ω t).
        let dd = -a * w * w * (w * t).sin();
        assert_close("τc", cm.tau_c(&d), &[m * l * theta.cos() * dd], 1e-14);
        assert_close("M", cm.mass_matrix(&d), &[m * l * l], 1e-15);
        let v = body_vec(&cm, &d, 0, |b| b.com_velocity);
        let dv = a * w * (w * t).cos();
        assert_close(
            "v",
            &v,
            &[dv + l * theta.cos() * thd, l * theta.sin() * thd, 0.0],
            1e-14,
        );
    }
    check_generic(&cm, 4, 3);
}

#[test]
fn loop_constraints_and_their_derivatives() {
    let mut b = tree3();
    // Hold b2 relative to b1: one translation with a target, one rotation
    // about an oblique axis at its initial value, one translation at its
    // initial value.
    let holds = vec![
        b.hold(MotionKind::Translate, [0.0, 1.0, 0.0], Some(0.1)),
        b.hold(MotionKind::Rotate, [1.0, 2.0, 3.0], None),
        b.hold(MotionKind::Translate, [1.0, 0.0, 1.0], None),
        b.hold(MotionKind::Rotate, [0.0, 0.0, 1.0], Some(0.2)),
    ];
    b.add_loop(
        "l",
        FrameRef::Body(BodyId(1)),
        FrameRef::Body(BodyId(2)),
        holds,
    );
    let ground_hold = vec![b.hold(MotionKind::Rotate, [1.0, 0.0, 0.0], None)];
    b.add_loop(
        "g",
        FrameRef::Ground,
        FrameRef::Body(BodyId(2)),
        ground_hold,
    );
    let cm = b.compile();
    assert_eq!(cm.constraint_count(), 5);
    assert_eq!(cm.layout().loops[1].first, 4);
    // Holds without a target vanish in the initial pose.
    let mut d = cm.new_data();
    cm.run(&mut d, Engine::Jit);
    let g = cm.loop_residual(&d);
    for row in [1, 2, 4] {
        assert!(g[row].abs() < 1e-15, "row {row}: {}", g[row]);
    }
    check_generic(&cm, 5, 3);
}

#[test]
fn loop_with_a_driven_coordinate_has_rheonomic_bias() {
    let mut b = driven_pendulum(1.0, 0.5, 0.1, 2.0);
    let holds = vec![b.hold(MotionKind::Translate, [1.0, 0.0, 0.0], None)];
    b.add_loop("x", FrameRef::Ground, FrameRef::Body(BodyId(0)), holds);
    let cm = b.compile();
    check_generic(&cm, 6, 4);
}

#[test]
fn muscle_paths_with_via_and_moving_points() {
    let mut b = tree3();
    let mut path = b.path(&[
        (FrameRef::Ground, [0.2, 0.5, -0.1]),
        (FrameRef::Body(BodyId(0)), [0.1, 0.1, 0.1]),
        (FrameRef::Body(BodyId(0)), [0.2, -0.1, 0.05]),
        (FrameRef::Body(BodyId(2)), [0.0, -0.2, 0.1]),
    ]);
    // A point that moves with q4 in b2: [0.05 q4, 0.1, 0].
    let q4 = b.coord_expr("q4");
    let k = b.num(0.05);
    let x = b.bin(BinOp::Mul, k, q4, Shape::Scalar);
    let y = b.num(0.1);
    let z = b.num(0.0);
    let moving = b.ex(Ex::Vec3([x, y, z]), Shape::Vec3);
    path.push(PathPoint {
        frame: FrameRef::Body(BodyId(2)),
        location: moving,
        when: None,
        span: Default::default(),
    });
    b.muscle("m1", path, 500.0);
    let straight = b.path(&[
        (FrameRef::Body(BodyId(1)), [0.0, 0.1, 0.0]),
        (FrameRef::Body(BodyId(2)), [0.1, 0.0, 0.0]),
    ]);
    b.muscle("m2", straight, 300.0);
    let cm = b.compile();
    let d = run(
        &cm,
        &State {
            t: 0.0,
            q: vec![0.0; 6],
            qd: vec![0.0; 6],
            z: vec![0.0],
        },
    );
    assert_eq!(cm.muscle(&d, MuscleId(1)).max_force, 300.0);
    check_generic(&cm, 7, 3);
}

#[test]
fn conditional_path_points_join_the_active_neighbours() {
    let mut b = pendulum(1.0, 1.0, 0.0);
    let mut path = b.path(&[
        (FrameRef::Ground, [1.0, 0.0, 0.0]),
        (FrameRef::Ground, [1.0, -1.0, 0.0]),
        (FrameRef::Body(BodyId(0)), [0.0, -1.0, 0.0]),
    ]);
    // The via point is on the path only while theta < 0.
    let theta = b.coord_expr("theta");
    let zero = b.num(0.0);
    let cond = b.bin(BinOp::Lt, theta, zero, Shape::Bool);
    path[1].when = Some(cond);
    b.muscle("m", path, 1.0);
    let cm = b.compile();
    for theta in [-0.5, 0.5] {
        let d = run(
            &cm,
            &State {
                t: 0.0,
                q: vec![theta],
                qd: vec![0.0],
                z: vec![],
            },
        );
        let bob = [theta.sin(), -theta.cos()];
        let dist =
            |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let expected = if theta < 0.0 {
            1.0 + dist([1.0, -1.0], bob)
        } else {
            dist([1.0, 0.0], bob)
        };
        assert_close(
            "L",
            &[cm.muscle(&d, MuscleId(0)).length],
            &[expected],
            1e-15,
        );
    }
}

#[test]
fn ligament_force_strain_and_generalised_force() {
    let mut b = tree3();
    let path = b.path(&[
        (FrameRef::Ground, [0.3, 0.4, 0.1]),
        (FrameRef::Body(BodyId(1)), [0.1, -0.1, 0.2]),
    ]);
    let eps = b.num(-0.05);
    b.ligament(
        "slack_at_start",
        path,
        SlackSpec::RefStrain(eps),
        2000.0,
        5.0,
    );
    let path = b.path(&[
        (FrameRef::Body(BodyId(0)), [0.0, 0.2, 0.0]),
        (FrameRef::Body(BodyId(2)), [0.1, 0.1, 0.0]),
    ]);
    let l0 = b.num(0.05);
    b.ligament("short", path, SlackSpec::Length(l0), 1000.0, 2.0);
    let cm = b.compile();
    // Strain in the initial pose is the reference strain.
    let mut d = cm.new_data();
    cm.run(&mut d, Engine::Jit);
    let lig = cm.ligament(&d, LigamentId(0));
    assert!((lig.strain + 0.05).abs() < 1e-14, "strain {}", lig.strain);
    assert_eq!(lig.force, 0.0);
    let mut rng = Rng::new(11);
    let f = cm.free_count();
    for _ in 0..4 {
        let s = State::random(&cm, &mut rng);
        let d = run(&cm, &s);
        let mut tau = vec![0.0; f];
        for j in 0..2 {
            let l = cm.ligament(&d, LigamentId(j));
            let (k, c) = if j == 0 { (2000.0, 5.0) } else { (1000.0, 2.0) };
            let force = if l.length > l.slack_length {
                k * (l.length - l.slack_length) + c * l.length_rate
            } else {
                0.0
            };
            assert_close("F", &[l.force], &[force], 1e-13);
            assert_close(
                "ε",
                &[l.strain],
                &[(l.length - l.slack_length) / l.slack_length],
                1e-14,
            );
            assert_close(
                "ε̇",
                &[l.strain_rate],
                &[l.length_rate / l.slack_length],
                1e-14,
            );
            let ls = cm.layout().ligaments[j as usize].length;
            for (k, t) in tau.iter_mut().enumerate() {
                let fd = central(&cm, |h| s.nudged(k, h), |d| d.slice(ls).to_vec(), H);
                assert_close(
                    "ligament moment arm",
                    &[l.moment_arms[k]],
                    &[-fd[0]],
                    FD_TOL,
                );
                *t += l.force * l.moment_arms[k];
            }
        }
        assert_close("τl", cm.tau_l(&d), &tau, 1e-13);
    }
}

#[test]
fn parameters_are_inputs_and_derived_ones_follow() {
    let mut b = ModelBuilder::new("params");
    let v = b.num(2.0);
    let base = b.param("base_mass", v, Value::Scalar(2.0));
    let base_ref = b.param_ref(base);
    let three = b.num(3.0);
    let derived_expr = b.bin(BinOp::Mul, three, base_ref, Shape::Scalar);
    let derived = b.param("heavy_mass", derived_expr, Value::Scalar(6.0));
    let a = b.num(0.25);
    let angle = b.param("start", a, Value::Scalar(0.25));
    let m0 = b.param_ref(base);
    let m1 = b.param_ref(derived);
    let b0 = b.body("b0", m0, [0.0, -1.0, 0.0], [0.0; 9]);
    let b1 = b.body("b1", m1, [0.0, -1.0, 0.0], [0.0; 9]);
    b.joint(
        "j0",
        FrameRef::Ground,
        b0,
        [0.0; 3],
        [0.0; 3],
        vec![translate([1.0, 0.0, 0.0], TestAmount::Free("x", 0.0))],
        [0.0; 3],
        [0.0; 3],
    );
    b.joint(
        "j1",
        FrameRef::Ground,
        b1,
        [0.0; 3],
        [0.0; 3],
        vec![translate([0.0, 0.0, 1.0], TestAmount::Free("y", 0.0))],
        [0.0; 3],
        [0.0; 3],
    );
    // The initial value of y is the parameter `start`.
    let start = b.param_ref(angle);
    if let CoordKind::Free { initial } = &mut b.m.coords[1].kind {
        *initial = start;
    }
    let cm = b.compile();
    assert_eq!(cm.names().params, ["base_mass", "start"]);
    assert_eq!(cm.initial_q(), [0.0, 0.25]);
    let mut d = cm.new_data();
    assert_eq!(d.q(), [0.0, 0.25]);
    cm.run(&mut d, Engine::Jit);
    assert_eq!(cm.mass_matrix(&d), [2.0, 0.0, 0.0, 6.0]);
    d.set_param("base_mass", &[5.0]).unwrap();
    cm.run(&mut d, Engine::Jit);
    assert_eq!(cm.mass_matrix(&d), [5.0, 0.0, 0.0, 15.0]);
    assert!(d.set_param("heavy_mass", &[1.0]).is_err());
    assert!(d.set_param("base_mass", &[1.0, 2.0]).is_err());
}

#[test]
fn stages_run_separately_and_stats_are_reported() {
    let cm = tree3().compile();
    let stats = cm.stats();
    assert!(stats.tree_nodes > stats.dag_nodes as f64, "{stats}");
    assert_eq!(stats.stage_instructions.len(), Stage::EVERY.len());
    let mut d1 = cm.new_data();
    d1.set_qd(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    cm.run_stage(Stage::Position, &mut d1, Engine::Jit);
    cm.run_stage(Stage::Velocity, &mut d1, Engine::Jit);
    let mut d2 = cm.new_data();
    d2.set_qd(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    cm.run(&mut d2, Engine::Jit);
    // Bit for bit (slots of stages not compiled hold NaN in both).
    let bits =
        |d: &crate::compiled::Data| d.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&d1), bits(&d2));
    // Changing only q̇ needs only the velocity stage.
    d1.set_qd(&[0.0; 6]);
    cm.run_stage(Stage::Velocity, &mut d1, Engine::Jit);
    assert!(cm.tau_c(&d1).iter().all(|&x| x.abs() < 1e-15));
}

#[test]
fn generalised_joint_with_a_spline_path() {
    let mut b = tree3();
    b.m.tables.push(Table {
        name: "path".into(),
        span: Default::default(),
        path: "path.csv".into(),
        columns: vec![
            Column {
                name: "flex".into(),
                dim: hilc_lang::units::Dim::NONE,
                values: vec![-2.0, -1.0, 0.0, 0.5, 1.0, 2.0],
            },
            Column {
                name: "y".into(),
                dim: hilc_lang::units::Dim::LENGTH,
                values: vec![0.0, 0.01, 0.015, 0.02, 0.03, 0.02],
            },
        ],
    });
    let mass = b.num(0.4);
    let patella = b.body(
        "patella",
        mass,
        [0.01, 0.02, 0.0],
        [0.001, 0.0, 0.0, 0.0, 0.002, 0.0, 0.0, 0.0, 0.0025],
    );
    let q4 = b.coord_expr("q4");
    let y = b.ex(
        Ex::Spline {
            table: TableId(0),
            column: 1,
            x: q4,
        },
        Shape::Scalar,
    );
    let half = b.num(0.5);
    let tilt = b.bin(BinOp::Mul, half, q4, Shape::Scalar);
    let tilt = b.builtin(Builtin::Sin, vec![tilt], Shape::Scalar);
    b.joint(
        "pf",
        FrameRef::Body(BodyId(2)),
        patella,
        [0.02, -0.3, 0.0],
        [0.0; 3],
        vec![
            translate([0.0, 1.0, 0.0], TestAmount::By(y)),
            rotate([0.0, 0.0, 1.0], TestAmount::By(tilt)),
        ],
        [0.0; 3],
        [0.0; 3],
    );
    let cm = b.compile();
    assert_eq!(cm.free_count(), 6);
    check_generic(&cm, 12, 3);
    check_lagrange(&cm, &[1.5, 0.8, 2.2, 0.4], [0.0, -G, 0.0], 13);
}

/// A chain of `n` bodies with three free motions per joint about oblique
/// axes (f = 3n): the worst case of the random reference trees.
fn long_chain(n: usize) -> ModelBuilder {
    let mut rng = Rng::new(99);
    let mut b = ModelBuilder::new("chain");
    let names = [
        "q0", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8", "q9", "q10", "q11", "q12", "q13",
        "q14", "q15", "q16", "q17", "q18", "q19", "q20",
    ];
    let mut parent = FrameRef::Ground;
    for i in 0..n {
        let mass = b.num(rng.uniform(0.5, 3.0));
        let r = |rng: &mut Rng| {
            [
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.3, 0.3),
            ]
        };
        let body = b.body(&format!("b{i}"), mass, r(&mut rng), inertia(&mut rng));
        let motions = vec![
            rotate(r(&mut rng), TestAmount::Free(names[3 * i], 0.0)),
            translate(r(&mut rng), TestAmount::Free(names[3 * i + 1], 0.0)),
            rotate(r(&mut rng), TestAmount::Free(names[3 * i + 2], 0.0)),
        ];
        let (pa, po, ca, co) = (r(&mut rng), r(&mut rng), r(&mut rng), r(&mut rng));
        b.joint(&format!("j{i}"), parent, body, pa, po, motions, ca, co);
        parent = FrameRef::Body(body);
    }
    b
}

#[test]
fn long_chain_compiles() {
    let cm = long_chain(6).compile();
    check_generic(&cm, 21, 1);
}
