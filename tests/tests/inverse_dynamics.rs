//! Inverse dynamics with static optimisation against hand calculations:
//! a forearm held horizontal by one muscle (activation m g d / (r F_max)),
//! by two identical muscles (each half), and beyond the muscle's strength
//! (the reserve fallback engages and is flagged); a standing leg and trunk
//! on an artificial hip held still, whose joint reactions, muscle pulls and
//! loop force balance the weight by hand-written statics.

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
        text += &format!(
            "  muscle biceps{k} {{ path ground [0, 0.25, 0] m, forearm [0.05, 0, 0] m; max_force {max_force} N; }}\n"
        );
    }
    text + "}\n"
}

fn run(text: &str) -> (Vec<f64>, MuscleStatus, bool, Vec<f64>) {
    let (_, out) = check_text("elbow.hil", text, &CheckOptions::default());
    let model = out
        .model
        .unwrap_or_else(|| panic!("{:#?}", out.diagnostics));
    let cm = compile(&model).expect("compiles");
    let mut data = cm.new_data();
    let mut evaluator = Evaluator::Jit;
    let mut inverse = InverseDynamics::new(&cm, &mut data, &mut evaluator);
    data.set_q(&[0.0]);
    data.set_qd(&[0.0]);
    data.set_qdd(&[0.0]);
    let step = inverse
        .step(&cm, &mut data, &mut evaluator, &[0.0])
        .expect("solves");
    let r = &step.recruitment;
    (
        r.activations.clone(),
        r.status,
        r.infeasible,
        step.muscle_torques.clone(),
    )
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
    assert!(
        (a[0] - expected).abs() < 1e-10,
        "a = {}, expected {expected}",
        a[0]
    );
}

#[test]
fn two_identical_muscles_share_the_load_equally() {
    let (m, d, f_max) = (2.0, 0.3, 1000.0);
    let (a, status, _, _) = run(&elbow(2, f_max));
    assert_eq!(status, MuscleStatus::Solved);
    let expected = m * G * d / (moment_arm() * f_max) / 2.0;
    for (k, ak) in a.iter().enumerate() {
        assert!(
            (ak - expected).abs() < 1e-10,
            "a{k} = {ak}, expected {expected}"
        );
    }
}

#[test]
fn a_load_beyond_the_muscle_uses_reserves_and_says_so() {
    // F_max 100 N: the muscle can supply r·F = 4.9 N·m of the 5.9 N·m needed.
    let (a, status, infeasible, _) = run(&elbow(1, 100.0));
    assert_eq!(status, MuscleStatus::InfeasibleWithReserves);
    assert!(infeasible);
    assert!(
        (a[0] - 1.0).abs() < 1e-9,
        "the muscle gives all it has: a = {}",
        a[0]
    );
}

/// A planar stance held still: foot on ground (ankle), shank, thigh (knee),
/// trunk on an artificial hip with three measured translations; six muscles,
/// three of them anchored in ground or spanning two joints; the trunk's
/// origin held in x by a loop to ground.
const STANDING: &str = r#"
model standing {
  gravity [0, -9.80665, 0] m/s^2;
  body shank { mass 3.5 kg; com [0.01, 0.22, 0] m; inertia diag(0.05, 0.004, 0.05) kg*m^2; }
  body thigh { mass 8 kg; com [0, 0.2, 0] m; inertia diag(0.1, 0.02, 0.1) kg*m^2; }
  body trunk { mass 30 kg; com [0.02, 0.3, 0] m; inertia diag(1.2, 0.3, 1.1) kg*m^2; }
  joint ankle: ground -> shank { rotate z free ankle_flex = 5 deg; }
  joint knee: shank -> thigh { parent at [0, 0.43, 0] m; rotate z free knee_flex = -12 deg; }
  joint hip: thigh -> trunk {
    parent at [0, 0.42, 0] m;
    translate x measured z1; translate y measured z2; translate z measured z3;
    rotate z free hip_flex = 9 deg;
  }
  loop sway: ground -> trunk { hold translate x; }
  muscle soleus { path ground [-0.05, 0.02, 0] m, shank [-0.02, 0.3, 0] m; max_force 3000 N; }
  muscle tibialis { path ground [0.06, 0.02, 0] m, shank [0.02, 0.3, 0] m; max_force 1500 N; }
  muscle vasti { path thigh [0.03, 0.2, 0] m, shank [0.04, 0.05, 0] m; max_force 5000 N; }
  muscle hamstrings { path trunk [-0.06, 0, 0] m, shank [-0.03, 0.38, 0] m; max_force 3000 N; }
  muscle gluteus { path trunk [-0.07, 0.05, 0] m, thigh [-0.03, 0.3, 0] m; max_force 3000 N; }
  muscle iliopsoas { path trunk [0.05, 0.1, 0] m, thigh [0.02, 0.35, 0] m; max_force 2000 N; }
  output ankle_force = reaction(ankle);
  output hip_force = reaction(hip);
  output hip_moment = reaction_moment(hip);
  output hip_in_thigh = reaction(hip) in thigh;
  output ground_force = reaction(ground);
}
"#;

#[test]
fn static_standing_reactions_and_ground_force_balance_the_weight() {
    use hilc_compiler::{Engine, Stage};
    use hilc_lang::model::BodyId;
    use hilc_runtime::reactions::Reactions;
    use nalgebra::{Matrix3, Vector3};
    let (_, out) = check_text("standing.hil", STANDING, &CheckOptions::default());
    let model = out
        .model
        .unwrap_or_else(|| panic!("{:#?}", out.diagnostics));
    let cm = compile(&model).expect("compiles");
    let names = cm.names().clone();
    let mut data = cm.new_data();
    let mut evaluator = Evaluator::Jit;
    let mut inverse = InverseDynamics::new(&cm, &mut data, &mut evaluator);
    data.set_q(cm.initial_q());
    data.set_qd(&[0.0; 3]);
    data.set_qdd(&[0.0; 3]);
    let step = inverse
        .step(&cm, &mut data, &mut evaluator, &[0.0; 3])
        .expect("solves")
        .clone();
    assert_eq!(step.recruitment.status, MuscleStatus::Solved);
    assert!(
        step.recruitment
            .activations
            .iter()
            .all(|a| (0.0..=1.0).contains(a))
    );
    cm.run_stage(Stage::Outputs, &mut data, Engine::Jit);
    let mut reactions = Reactions::new(&cm);
    reactions.complete(
        &cm,
        &mut data,
        Some(&step.recruitment.activations),
        &step.muscle_forces,
        &step.multipliers,
    );
    let output = |n: &str| {
        Vector3::from_column_slice(
            cm.output(&data, names.outputs.iter().position(|o| o == n).expect(n)),
        )
    };

    // Statics by hand: the pull of each muscle on each of its ends, from
    // the attachment points in ground.
    let pose = |b: &str| {
        let k = BodyId(names.bodies.iter().position(|x| x == b).expect(b) as u32);
        let body = cm.body(&data, k);
        let s = &cm.layout().bodies[k.index()];
        (
            Matrix3::from_row_slice(body.rotation),
            Vector3::from_column_slice(data.slice(s.origin)),
            Vector3::from_column_slice(body.com_position),
        )
    };
    let at = |b: &str, p: [f64; 3]| {
        if b == "ground" {
            return Vector3::from(p);
        }
        let (r, o, _) = pose(b);
        o + r * Vector3::from(p)
    };
    let force = |m: &str| step.muscle_forces[names.muscles.iter().position(|x| x == m).expect(m)];
    // The pull of muscle m on its end (b, p) towards its other end (c, pc).
    let pull = |m: &str, b: &str, p: [f64; 3], c: &str, pc: [f64; 3]| {
        let (a, o) = (at(b, p), at(c, pc));
        ((o - a).normalize() * force(m), a)
    };
    let g = Vector3::new(0.0, -G, 0.0);
    let (m_shank, m_thigh, m_trunk) = (3.5, 8.0, 30.0);
    let weight = (m_shank + m_thigh + m_trunk) * G;
    // The loop holds the trunk's origin in x: λ along +x on the trunk.
    assert_eq!(step.multipliers.len(), 1);
    let sway = Vector3::new(step.multipliers[0], 0.0, 0.0);

    // Whole body: ankle reaction + ground-anchored muscles + loop + gravity = 0.
    let soleus = pull(
        "soleus",
        "shank",
        [-0.02, 0.3, 0.0],
        "ground",
        [-0.05, 0.02, 0.0],
    )
    .0;
    let tibialis = pull(
        "tibialis",
        "shank",
        [0.02, 0.3, 0.0],
        "ground",
        [0.06, 0.02, 0.0],
    )
    .0;
    let residual =
        output("ankle_force") + soleus + tibialis + sway + g * (m_shank + m_thigh + m_trunk);
    assert!(
        residual.norm() <= 1e-9 * weight,
        "whole-body balance off by {residual:?}"
    );
    // The ground force balances the weight.
    let ground = output("ground_force");
    assert!(
        (ground - Vector3::new(0.0, weight, 0.0)).norm() <= 1e-9 * weight,
        "ground force {ground:?}"
    );

    // The trunk: hip reaction + muscles crossing the hip + loop + gravity = 0,
    // forces and moments about the hip point.
    let crossing = [
        pull(
            "hamstrings",
            "trunk",
            [-0.06, 0.0, 0.0],
            "shank",
            [-0.03, 0.38, 0.0],
        ),
        pull(
            "gluteus",
            "trunk",
            [-0.07, 0.05, 0.0],
            "thigh",
            [-0.03, 0.3, 0.0],
        ),
        pull(
            "iliopsoas",
            "trunk",
            [0.05, 0.1, 0.0],
            "thigh",
            [0.02, 0.35, 0.0],
        ),
    ];
    let hip_point = at("thigh", [0.0, 0.42, 0.0]);
    let (_, trunk_origin, trunk_com) = pose("trunk");
    let mut f = output("hip_force") + sway + g * m_trunk;
    let mut n = output("hip_moment")
        + (trunk_origin - hip_point).cross(&sway)
        + (trunk_com - hip_point).cross(&(g * m_trunk));
    for (pull, point) in crossing {
        f += pull;
        n += (point - hip_point).cross(&pull);
    }
    assert!(
        f.norm() <= 1e-9 * weight,
        "trunk force balance off by {f:?}"
    );
    assert!(
        n.norm() <= 1e-9 * weight,
        "trunk moment balance off by {n:?}"
    );

    // f^r along the measured translations (the thigh's axes) is the same
    // force seen from the thigh.
    let (r_thigh, _, _) = pose("thigh");
    let in_thigh = output("hip_in_thigh");
    assert!((in_thigh - r_thigh.transpose() * output("hip_force")).norm() <= 1e-9 * weight);
    assert!(
        (Vector3::from_column_slice(&step.reaction) - in_thigh).norm() <= 1e-9 * weight,
        "f^r {:?} vs {in_thigh:?}",
        step.reaction
    );
    // The runtime's f^r is the step's, to round-off; so an inverse run
    // completes the outputs only, and they are the same as completing
    // everything.
    for (a, b) in reactions.measured().iter().zip(&step.reaction) {
        assert!(
            (a - b).abs() <= 1e-12 * weight,
            "f^r {:?} vs the step's {:?}",
            reactions.measured(),
            step.reaction
        );
    }
    let all: Vec<Vec<f64>> = (0..names.outputs.len())
        .map(|k| cm.output(&data, k).to_vec())
        .collect();
    for k in 0..names.outputs.len() {
        data.output_mut(k).fill(f64::NAN);
    }
    cm.run_stage(Stage::Outputs, &mut data, Engine::Jit);
    Reactions::new(&cm).complete_outputs(
        &mut data,
        Some(&step.recruitment.activations),
        &step.muscle_forces,
        &step.multipliers,
    );
    for (k, want) in all.iter().enumerate() {
        let got = cm.output(&data, k);
        assert_eq!(
            got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{}",
            names.outputs[k]
        );
    }
}
