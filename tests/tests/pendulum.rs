//! The pendulum against its solution by hand:
//! `M = m l² + I_zz`, `τg = −m g l sin θ`, `τc = 0` (one coordinate), at
//! the shipped parameters, with parameters changed at run time in the
//! compiled code, and with `--set` overrides in the checker.

use hilc_compiler::{CompiledModel, Engine, compile};
use hilc_driver::load_model;
use std::path::Path;

const G: f64 = 9.80665;
const IZZ: f64 = 0.02;

fn pendulum(sets: &[(&str, &str)]) -> CompiledModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum.hil");
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect();
    let loaded = load_model(&path, &sets).unwrap_or_else(|f| panic!("pendulum.hil: {}", f.message));
    compile(&loaded.model).expect("pendulum compiles")
}

/// Checks M, τg, τc and the bob's position over a sweep of θ.
fn check_by_hand(cm: &CompiledModel, data: &mut hilc_compiler::Data, m: f64, l: f64) {
    for k in 0..=40 {
        let theta = -3.0 + 0.15 * k as f64;
        let theta_dot = 0.7 * k as f64 - 10.0;
        data.set_q(&[theta]);
        data.set_qd(&[theta_dot]);
        cm.run(data, Engine::Jit);
        let mass = cm.mass_matrix(data)[0];
        let tau_g = cm.tau_g(data)[0];
        let tau_c = cm.tau_c(data)[0];
        assert!(
            (mass - (m * l * l + IZZ)).abs() <= 1e-14 * mass,
            "M at θ = {theta}: {mass}"
        );
        let expected = -m * G * l * theta.sin();
        assert!(
            (tau_g - expected).abs() <= 1e-13 * (m * G * l),
            "τg at θ = {theta}: {tau_g} vs {expected}"
        );
        assert!(
            tau_c.abs() <= 1e-12 * (m * l * l * theta_dot * theta_dot).max(1.0),
            "τc at θ̇ = {theta_dot}: {tau_c}"
        );
        let r = cm.body(data, hilc_lang::model::BodyId(0)).com_position;
        assert!(
            (r[0] - l * theta.sin()).abs() < 1e-14
                && (r[1] + l * theta.cos()).abs() < 1e-14
                && r[2] == 0.0
        );
    }
}

#[test]
fn mass_and_gravity_torque_match_the_hand_derivation() {
    let cm = pendulum(&[]);
    assert_eq!(cm.names().free_coords, ["theta"]);
    assert!((cm.initial_q()[0] - 30f64.to_radians()).abs() < 1e-15);
    let mut data = cm.new_data();
    check_by_hand(&cm, &mut data, 1.0, 1.0);
}

#[test]
fn parameters_change_at_run_time_without_recompiling() {
    let cm = pendulum(&[]);
    let mut data = cm.new_data();
    data.set_param("bob_mass", &[2.5])
        .expect("bob_mass is an input parameter");
    data.set_param("rod_length", &[0.4])
        .expect("rod_length is an input parameter");
    check_by_hand(&cm, &mut data, 2.5, 0.4);
}

#[test]
fn overrides_are_unit_converted() {
    let cm = pendulum(&[("bob_mass", "500 g"), ("rod_length", "80 cm")]);
    let mut data = cm.new_data();
    check_by_hand(&cm, &mut data, 0.5, 0.8);
}
