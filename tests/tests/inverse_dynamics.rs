//! Inverse dynamics with static optimisation against hand calculations:
//! a forearm held horizontal by one muscle (activation m g d / (r F_max)),
//! by two identical muscles (each half), and beyond the muscle's strength
//! (the reserve fallback engages and is flagged).

use hilc_compiler::compile;
use hilc_lang::check::{CheckOptions, check_text};
use hilc_runtime::forward::Evaluator;
use hilc_runtime::inverse::InverseDynamics;
use hilc_runtime::optimize::MuscleStatus;

const G: f64 = 9.80665;

/// A forearm on a hinge about z at the elbow, its load `m` at distance `d`
/// along x, flexor muscles from ground `h` above the elbow to the forearm
/// `ri` from the elbow.
fn elbow(muscles: usize, max_force: f64) -> String {
    let mut text = String::from(
        "model elbow {\n  gravity [0, -9.80665, 0] m/s^2;\n  body forearm { mass 2 kg; com [0.3, 0, 0] m; inertia diag(1e-4, 1e-4, 1e-4) kg*m^2; }\n  joint elbow: ground -> forearm { rotate z free flex; }\n",
    );
    for k in 0..muscles {
        text += &format!("  muscle biceps{k} {{ path ground [0, 0.25, 0] m, forearm [0.05, 0, 0] m; max_force {max_force} N; }}\n");
    }
    text + "}\n"
}

fn run(text: &str) -> (Vec<f64>, MuscleStatus, bool, Vec<f64>) {
    let (_, out) = check_text("elbow.hil", text, &CheckOptions::default());
    let model = out.model.unwrap_or_else(|| panic!("{:#?}", out.diagnostics));
    let cm = compile(&model).expect("compiles");
    let mut data = cm.new_data();
    let mut evaluator = Evaluator::Jit;
    let mut inverse = InverseDynamics::new(&cm, &mut data, &mut evaluator);
    data.set_q(&[0.0]);
    data.set_qd(&[0.0]);
    data.set_qdd(&[0.0]);
    let step = inverse.step(&cm, &mut data, &mut evaluator, &[0.0]).expect("solves");
    let r = &step.recruitment;
    (r.activations.clone(), r.status, r.infeasible, step.muscle_torques.clone())
}

/// The flexors' moment arm at the horizontal pose: r = ri h / √(ri² + h²).
fn moment_arm() -> f64 {
    let (ri, h) = (0.05f64, 0.25f64);
    ri * h / (ri * ri + h * h).sqrt()
}

#[test]
fn one_muscle_holds_the_load_with_the_hand_computed_activation() {
    let (m, d, f_max) = (2.0, 0.3, 1000.0);
    let (a, status, infeasible, tau_m) = run(&elbow(1, f_max));
    assert_eq!(status, MuscleStatus::Solved);
    assert!(!infeasible);
    assert!((tau_m[0] - m * G * d).abs() < 1e-12, "τm = {}", tau_m[0]);
    let expected = m * G * d / (moment_arm() * f_max);
    assert!((a[0] - expected).abs() < 1e-10, "a = {}, expected {expected}", a[0]);
}

#[test]
fn two_identical_muscles_share_the_load_equally() {
    let (m, d, f_max) = (2.0, 0.3, 1000.0);
    let (a, status, _, _) = run(&elbow(2, f_max));
    assert_eq!(status, MuscleStatus::Solved);
    let expected = m * G * d / (moment_arm() * f_max) / 2.0;
    for (k, ak) in a.iter().enumerate() {
        assert!((ak - expected).abs() < 1e-10, "a{k} = {ak}, expected {expected}");
    }
}

#[test]
fn a_load_beyond_the_muscle_uses_reserves_and_says_so() {
    // F_max 100 N: the muscle can supply r·F = 4.9 N·m of the 5.9 N·m needed.
    let (a, status, infeasible, _) = run(&elbow(1, 100.0));
    assert_eq!(status, MuscleStatus::InfeasibleWithReserves);
    assert!(infeasible);
    assert!((a[0] - 1.0).abs() < 1e-9, "the muscle gives all it has: a = {}", a[0]);
}
