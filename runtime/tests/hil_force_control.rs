//! The force-controlled functional check of the HiL loop (docs/theory.md §10,
//! Kaehler et al.): the oscillator split between model and rig. The rig
//! carries the mass m, the damper c and part of the spring, k_r; the model
//! is the rest of the spring, k_m, and a step load F0 it releases at
//! t_release. Each cycle the model sends the set-point f^r = k_m z̄ + F0(t)
//! (force control); the robot applies −f^r to the rig's mass, building up
//! with its force time constant τ_f; the measured z̄ comes back. Closed
//! loop: m z̈ + c ż + (k_r + k_m) z = −F0(t), i.e. after the release a free
//! oscillation with ω_d = √(k/m − (c/2m)²), k = k_r + k_m.
//!
//! Shown: with an ideal robot the free oscillation has the closed form's
//! frequency and damping (to the loop's discretisation); the force
//! build-up τ_f delays the model's spring — less damping, by k_m τ_f, and a
//! later response (Kaehler et al.: "disturbed by a time constant").

use hilc_runtime::rig::coupling::{Coupling, Limits, RigBinding, Sequence};
use hilc_runtime::rig::sim::{self, RobotConfig, SimKind, SimOptions};
use hilc_runtime::rig::{Channel, RigSetup};

const M: f64 = 2.0;
const C: f64 = 8.0;
const K_RIG: f64 = 400.0;
const K_MODEL: f64 = 400.0;
const F0: f64 = 8.0;
const T: f64 = 1e-3;
const RELEASE: f64 = 3.0;
const CYCLES: usize = 5000;

/// z̄ per cycle of the force-controlled loop with force time constant `tau`.
fn run(tau: f64) -> Vec<f64> {
    let robot = RobotConfig {
        force_time_constant: tau,
        ..RobotConfig::ideal()
    };
    let params = vec![
        ("stiffness".into(), K_RIG),
        ("damping".into(), C),
        ("rig_mass".into(), M),
    ];
    let rig = sim::create(
        SimKind::Oscillator,
        &SimOptions {
            robot,
            params,
            ..SimOptions::default()
        },
    )
    .expect("sim");
    let binding = RigBinding {
        setup: RigSetup {
            cycle: T,
            position: vec![],
            force: vec![Channel::new("z", "m")],
            torque_feedback: false,
        },
        position: vec![],
        force: vec![0],
        dislocation: None,
        limits: Limits::default(),
        sequence: Sequence::immediate(),
        step: T,
        real_time: false,
    };
    let mut c = Coupling::connect(rig, binding, 0, 1).expect("connects");
    let mut z = Vec::with_capacity(CYCLES);
    let mut reaction = [0.0];
    for k in 0..CYCLES {
        let t = k as f64 * T;
        c.exchange(t, &[], &[], &reaction).expect("cycle");
        let zb = c.measured()[0];
        z.push(zb);
        // The model's part of the spring, and the load until its release.
        reaction[0] = K_MODEL * zb + if t < RELEASE { F0 } else { 0.0 };
    }
    z
}

/// Damping and damped frequency fitted to the positive peaks after the
/// release (parabolic peak interpolation, log decrement).
fn fit(z: &[f64]) -> (f64, f64, f64) {
    let first = (RELEASE / T) as usize + 5;
    let peaks: Vec<(f64, f64)> = (first..z.len() - 1)
        .filter(|&i| z[i] > z[i - 1] && z[i] >= z[i + 1] && z[i] > 0.0)
        .map(|i| {
            let (a, b, c) = (z[i - 1], z[i], z[i + 1]);
            let d = 0.5 * (a - c) / (a - 2.0 * b + c);
            ((i as f64 + d) * T, b - 0.25 * (a - c) * d)
        })
        .collect();
    assert!(peaks.len() >= 4, "{} peaks", peaks.len());
    let (p0, pn) = (peaks[0], peaks[peaks.len() - 1]);
    let sigma = (p0.1 / pn.1).ln() / (pn.0 - p0.0);
    let w = std::f64::consts::TAU * (peaks.len() - 1) as f64 / (pn.0 - p0.0);
    (2.0 * M * sigma, w, p0.0)
}

#[test]
fn force_controlled_oscillator_against_the_closed_form() {
    let k = K_RIG + K_MODEL;
    let w_closed = (k / M - (C / (2.0 * M)).powi(2)).sqrt();
    // Before the release the load has settled z at −F0/k (six time
    // constants 2m/c of the step response).
    let z = run(0.0);
    let held = z[(RELEASE / T) as usize - 1];
    assert!(
        (held + F0 / k).abs() < 0.01 * F0 / k,
        "static deflection {held} vs {}",
        -F0 / k
    );
    let (c0, w0, first0) = fit(&z);
    // Ideal robot: the closed form within the loop's discretisation (the
    // model's spring held over a cycle, −k_m T/2, and the rig's own
    // semi-implicit Euler step, which nearly cancels it).
    assert!((c0 - C).abs() < 0.03 * C, "c_eff {c0} vs {C}");
    assert!((w0 / w_closed - 1.0).abs() < 0.01, "ω {w0} vs {w_closed}");
    // The force builds up with τ_f: less damping, by about k_m τ_f, and a
    // later response.
    for tau in [2e-3, 4e-3] {
        let (c_tau, w_tau, first) = fit(&run(tau));
        let expected = c0 - K_MODEL * tau;
        assert!(c_tau < c0, "τ_f = {tau}: damping {c_tau} not below {c0}");
        assert!(
            (c_tau - expected).abs() < 0.25 * K_MODEL * tau,
            "τ_f = {tau}: c_eff {c_tau} vs {expected}"
        );
        assert!(
            (w_tau / w_closed - 1.0).abs() < 0.02,
            "τ_f = {tau}: ω {w_tau} vs {w_closed}"
        );
        assert!(
            first > first0,
            "τ_f = {tau}: the first peak comes later ({first} vs {first0})"
        );
    }
}
