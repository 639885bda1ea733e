//! Forward dynamics of the shipped models against closed forms and
//! conservation laws:
//! - the pendulum's small-angle period, 2π √(I_O / (m g l));
//! - RK4 conserves the double pendulum's energy (drift < 1e-6 over 10 s);
//! - explicit Euler's energy error is first order (halving h halves it);
//! - the four-bar's loop constraints stay at round-off over 10 s;
//! - the spring–damper oscillator follows its closed form (under- and
//!   overdamped).

use hilc_cli::load_model;
use hilc_compiler::CompiledModel;
use hilc_lang::model::BodyId;
use hilc_runtime::forward::Evaluator;
use hilc_runtime::integrate::{Integrator, Simulation, State};
use std::path::Path;

const G: f64 = 9.80665;

fn model(name: &str) -> CompiledModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models").join(name);
    let loaded = load_model(&path, &[]).unwrap_or_else(|f| panic!("{name}: {}", f.message));
    // The force Jacobians too, for the linear-implicit scheme.
    hilc_compiler::compile_with(&loaded.model, &hilc_compiler::CompileOptions { force_jacobians: true }).expect("compiles")
}

/// Kinetic plus potential energy at the simulation's current state;
/// `masses` in body order.
fn energy(sim: &mut Simulation, masses: &[f64]) -> f64 {
    sim.evaluate().expect("dynamics");
    let cm = sim.model();
    let data = sim.data();
    let f = cm.free_count();
    let m = cm.mass_matrix(data);
    let qd = data.qd();
    let kinetic: f64 = 0.5 * (0..f).map(|i| (0..f).map(|j| qd[i] * m[i * f + j] * qd[j]).sum::<f64>()).sum::<f64>();
    let potential: f64 = masses.iter().enumerate().map(|(i, m)| m * G * cm.body(data, BodyId(i as u32)).com_position[1]).sum();
    kinetic + potential
}

#[test]
fn pendulum_small_angle_period() {
    let cm = model("pendulum.hil");
    let (m, l, izz) = (1.0, 1.0, 0.02);
    let expected = 2.0 * std::f64::consts::PI * ((m * l * l + izz) / (m * G * l)).sqrt();
    let mut sim = Simulation::new(&cm, Integrator::Rk4, Evaluator::Jit);
    sim.set_state(&State { t: 0.0, q: vec![0.01], qd: vec![0.0], z: vec![] });
    let h = 1e-3;
    let mut crossings = Vec::new();
    let mut previous = 0.01;
    while sim.state().t < 6.0 * expected {
        sim.step(h).unwrap();
        let theta = sim.state().q[0];
        if previous > 0.0 && theta <= 0.0 {
            // Linear interpolation of the downward zero crossing.
            crossings.push(sim.state().t - h * theta / (theta - previous));
        }
        previous = theta;
    }
    assert!(crossings.len() >= 5);
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let error = (period - expected).abs() / expected;
    assert!(error < 1e-3, "period {period} s, expected {expected} s (error {error:e})");
    // At 0.01 rad the amplitude correction (θ0²/16 ≈ 6e-6) is far below the bound.
    assert!(error < 2e-5, "period {period} s, expected {expected} s (error {error:e})");
}

#[test]
fn rk4_conserves_the_double_pendulum_energy() {
    let cm = model("double_pendulum.hil");
    let masses = [2.0, 1.0];
    let mut sim = Simulation::new(&cm, Integrator::Rk4, Evaluator::Jit);
    let e0 = energy(&mut sim, &masses);
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        sim.step(1e-3).unwrap();
        if sim.state().t > 0.0 {
            worst = worst.max((energy(&mut sim, &masses) - e0).abs());
        }
    }
    // Relative to the energy scale m g l of the system.
    let scale = 2.0 * G * 0.8 + 1.0 * G * 1.4;
    eprintln!("double pendulum RK4 energy drift: {:e} relative", worst / scale);
    assert!(worst / scale < 1e-6, "energy drift {:e} of {scale} J", worst);
}

/// Energy gained by explicit Euler on the pendulum over 2 s at step `h`.
fn euler_energy_gain(cm: &CompiledModel, h: f64) -> f64 {
    let mut sim = Simulation::new(cm, Integrator::Euler, Evaluator::Jit);
    let e0 = energy(&mut sim, &[1.0]);
    let steps = (2.0 / h).round() as usize;
    for _ in 0..steps {
        sim.step(h).unwrap();
    }
    energy(&mut sim, &[1.0]) - e0
}

#[test]
fn explicit_euler_energy_error_is_first_order() {
    let cm = model("pendulum.hil");
    let coarse = euler_energy_gain(&cm, 1e-3);
    let fine = euler_energy_gain(&cm, 5e-4);
    assert!(coarse > 0.0 && fine > 0.0, "explicit Euler gains energy: {coarse}, {fine}");
    let ratio = coarse / fine;
    eprintln!("explicit Euler energy gain: {coarse:e} J at 1 ms, {fine:e} J at 0.5 ms (ratio {ratio})");
    assert!((ratio - 2.0).abs() <= 0.4, "halving the step changed the energy gain by {ratio} (expected 2 ± 20 %)");
}

#[test]
fn semi_implicit_euler_keeps_the_energy_bounded() {
    let cm = model("pendulum.hil");
    let mut sim = Simulation::new(&cm, Integrator::SemiImplicitEuler, Evaluator::Jit);
    let e0 = energy(&mut sim, &[1.0]);
    let mut worst = 0.0f64;
    for _ in 0..20_000 {
        sim.step(1e-3).unwrap();
        worst = worst.max((energy(&mut sim, &[1.0]) - e0).abs());
    }
    // A symplectic first-order scheme: an O(h) oscillation, no secular growth.
    assert!(worst < 1e-2 * G, "energy error {worst}");
}

#[test]
fn fourbar_loop_constraints_stay_closed_for_ten_seconds() {
    let cm = model("fourbar.hil");
    assert_eq!(cm.constraint_count(), 2);
    let mut sim = Simulation::new(&cm, Integrator::Rk4, Evaluator::Jit);
    let mut worst = 0.0f64;
    let mut crank_travel = 0.0f64;
    let q0 = sim.state().q[0];
    for _ in 0..10_000 {
        sim.step(1e-3).unwrap();
        worst = worst.max(sim.constraint_error());
        crank_travel = crank_travel.max((sim.state().q[0] - q0).abs());
    }
    eprintln!("four-bar: largest ‖g‖ over 10 s {worst:e}");
    assert!(worst < 1e-9, "‖g‖ reached {worst:e}");
    assert!(crank_travel > 0.5, "the linkage should swing under gravity (crank moved {crank_travel} rad)");
    // The projection removes constraint drift, not energy: the closed
    // linkage still conserves its energy to RK4's accuracy.
    let masses = [1.0, 2.0, 1.5];
    let mut sim = Simulation::new(&cm, Integrator::Rk4, Evaluator::Jit);
    let e0 = energy(&mut sim, &masses);
    for _ in 0..10_000 {
        sim.step(1e-3).unwrap();
    }
    let drift = (energy(&mut sim, &masses) - e0).abs();
    eprintln!("four-bar energy drift over 10 s: {drift:e} J");
    assert!(drift < 1e-3 * (2.0 * G * 4.0), "energy drift of the closed linkage {drift} J");
}

/// x(t) of m ẍ + c ẋ + k x = 0 from x(0) = x0, ẋ(0) = 0.
fn oscillator_closed_form(m: f64, c: f64, k: f64, x0: f64, t: f64) -> f64 {
    let omega = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    if zeta < 1.0 {
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        (-zeta * omega * t).exp() * x0 * ((wd * t).cos() + zeta * omega / wd * (wd * t).sin())
    } else {
        let s = omega * (zeta * zeta - 1.0).sqrt();
        let (r1, r2) = (-zeta * omega + s, -zeta * omega - s);
        // A + B = x0, r1 A + r2 B = 0.
        let a = -r2 * x0 / (r1 - r2);
        a * (r1 * t).exp() + (x0 - a) * (r2 * t).exp()
    }
}

#[test]
fn spring_damper_oscillator_matches_its_closed_form() {
    let cm = model("oscillator.hil");
    let (m, k, x0) = (2.0, 800.0, 0.02);
    // ζ = 0.1 (underdamped, the model's default) and ζ = 2.5 (overdamped).
    for c in [8.0, 200.0] {
        let mut sim = Simulation::new(&cm, Integrator::Rk4, Evaluator::Jit);
        sim.data_mut().set_param("damping", &[c]).expect("damping is a parameter input");
        assert_eq!(sim.state().q, [x0]);
        let mut worst = 0.0f64;
        for _ in 0..2000 {
            sim.step(1e-3).unwrap();
            let expected = oscillator_closed_form(m, c, k, x0, sim.state().t);
            worst = worst.max((sim.state().q[0] - expected).abs());
        }
        eprintln!("oscillator c = {c} N·s/m: largest deviation from the closed form {worst:e} m");
        // RK4 at 1 ms: ω h = 0.02, so the error is ~(ω h)⁴ x0 per period.
        assert!(worst < 1e-9, "c = {c}: deviation {worst:e} m");
    }
}

#[test]
fn linear_implicit_euler_is_stable_where_explicit_euler_diverges() {
    let cm = model("oscillator.hil");
    // k = 1e6 N/m on 2 kg: ω h = 0.71 at 1 ms.
    let run = |integrator: Integrator, k: f64, c: f64, h: f64, t_end: f64| -> Vec<(f64, f64)> {
        let mut sim = Simulation::new(&cm, integrator, Evaluator::Jit);
        sim.data_mut().set_param("stiffness", &[k]).unwrap();
        sim.data_mut().set_param("damping", &[c]).unwrap();
        let mut out = Vec::new();
        for _ in 0..(t_end / h).round() as usize {
            if sim.step(h).is_err() {
                break;
            }
            out.push((sim.state().t, sim.state().q[0]));
        }
        out
    };
    let explicit = run(Integrator::Euler, 1e6, 0.0, 1e-3, 1.0);
    let blown_up = explicit.iter().any(|(_, x)| !x.is_finite() || x.abs() > 1.0);
    assert!(blown_up, "explicit Euler at ω h = 0.71 grows without bound");
    let implicit = run(Integrator::LinearImplicitEuler, 1e6, 0.0, 1e-3, 1.0);
    assert_eq!(implicit.len(), 1000);
    let peak_late = implicit[900..].iter().map(|(_, x)| x.abs()).fold(0.0, f64::max);
    assert!(peak_late <= 0.02, "linear-implicit Euler stays bounded (|x| ≤ x0): {peak_late}");

    // On the soft, damped oscillator it converges to the closed form at
    // first order: halving the step halves the error.
    let error = |h: f64| {
        run(Integrator::LinearImplicitEuler, 800.0, 8.0, h, 1.0)
            .iter()
            .map(|(t, x)| (x - oscillator_closed_form(2.0, 8.0, 800.0, 0.02, *t)).abs())
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (error(1e-3), error(5e-4));
    eprintln!("linear-implicit Euler error: {coarse:e} m at 1 ms, {fine:e} m at 0.5 ms");
    assert!(coarse < 1e-3, "error {coarse} m of a 20 mm amplitude");
    assert!((coarse / fine - 2.0).abs() < 0.4, "ratio {}", coarse / fine);
}

#[test]
fn linear_implicit_euler_without_force_jacobians_is_an_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/oscillator.hil");
    let loaded = load_model(&path, &[]).unwrap_or_else(|f| panic!("{}", f.message));
    let lean = hilc_compiler::compile(&loaded.model).expect("compiles");
    let mut sim = Simulation::new(&lean, Integrator::LinearImplicitEuler, Evaluator::Jit);
    assert_eq!(sim.step(1e-3), Err(hilc_runtime::forward::DynamicsError::NoForceJacobians));
}
