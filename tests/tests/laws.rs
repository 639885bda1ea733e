//! The passive force laws of `stdlib/ligaments.hil`, compiled inside a
//! model, against the formulas of Blankevoort & Huiskes (1991) as OpenSim
//! implements them (the project's data notes): with ε = (l − l0)/l0 and
//! transition strain ε_t = 2·spread,
//! `F = k ε² / (2 ε_t)` for 0 ≤ ε ≤ ε_t, `F = k (ε − ε_t/2)` above, 0 below,
//! plus damping c·l̇ only while taut (ε > 0) and lengthening.

use hilc_compiler::{CompiledModel, Engine, compile};
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::model::LigamentId;

const K: f64 = 2000.0;
const SPREAD: f64 = 0.03;
const C: f64 = 3.0;
const L0: f64 = 0.1;

/// A ligament from ground along x to a slider whose coordinate x is the
/// ligament's length.
fn model(law: &str) -> CompiledModel {
    let text = format!(
        "import \"stdlib/ligaments.hil\";\nmodel m {{\n  gravity [0, 0, 0] m/s^2;\n  body b {{ mass 1 kg; inertia diag(1, 1, 1) kg*m^2; }}\n  joint j: ground -> b {{ translate x free x = 0.1 m; }}\n  ligament lig {{ path ground [0, 0, 0] m, b [0, 0, 0] m; slack_length {L0} m; law {law}; }}\n}}\n"
    );
    let (_, out) = check_text("laws.hil", &text, &CheckOptions::default());
    let m = out
        .model
        .unwrap_or_else(|| panic!("{:#?}", out.diagnostics));
    compile(&m).expect("compiles")
}

/// Tension at length `l` and lengthening rate `rate`.
fn force(cm: &CompiledModel, l: f64, rate: f64) -> f64 {
    let mut data = cm.new_data();
    data.set_q(&[l]);
    data.set_qd(&[rate]);
    cm.run(&mut data, Engine::Jit);
    cm.ligament(&data, LigamentId(0)).force
}

fn blankevoort_by_hand(strain: f64, strain_rate_positive: bool, length_rate: f64) -> f64 {
    let et = 2.0 * SPREAD;
    let elastic = if strain <= 0.0 {
        0.0
    } else if strain <= et {
        K * strain * strain / (2.0 * et)
    } else {
        K * (strain - et / 2.0)
    };
    let viscous = if strain > 0.0 && strain_rate_positive {
        C * length_rate
    } else {
        0.0
    };
    elastic + viscous
}

#[test]
fn blankevoort_matches_the_formulas_in_every_region() {
    let cm = model(&format!(
        "blankevoort(stiffness = {K} N, spread = {SPREAD}, damping = {C} N*s/m)"
    ));
    for strain in [
        -0.05, -1e-9, 0.0, 1e-4, 0.01, 0.03, 0.059, 0.06, 0.061, 0.1, 0.3,
    ] {
        let l = L0 * (1.0 + strain);
        for rate in [-0.2, 0.0, 0.2] {
            let got = force(&cm, l, rate);
            let expected = blankevoort_by_hand(strain, rate > 0.0, rate);
            assert!(
                (got - expected).abs() <= 1e-12 * expected.abs().max(1.0),
                "ε = {strain}, l̇ = {rate}: {got} vs {expected}"
            );
        }
    }
}

#[test]
fn blankevoort_force_and_slope_are_continuous_at_slack_and_transition() {
    let cm = model(&format!(
        "blankevoort(stiffness = {K} N, spread = {SPREAD}, damping = {C} N*s/m)"
    ));
    let h = 1e-9;
    for strain in [0.0, 2.0 * SPREAD] {
        let l = L0 * (1.0 + strain);
        let (below, at, above) = (
            force(&cm, l - h, 0.0),
            force(&cm, l, 0.0),
            force(&cm, l + h, 0.0),
        );
        // Across 2h the force may change by the slope (≤ k/l0) times 2h, no more.
        assert!(
            (above - below).abs() <= 2.5 * h * K / L0,
            "force jumps at ε = {strain}: {below} → {above}"
        );
        // One-sided slopes (dF/dl) agree: the law is C¹.
        let (left, right) = (
            (at - force(&cm, l - 1e-6, 0.0)) / 1e-6,
            (force(&cm, l + 1e-6, 0.0) - at) / 1e-6,
        );
        let scale = K / L0;
        assert!(
            (left - right).abs() < 1e-2 * scale,
            "slope jumps at ε = {strain}: {left} vs {right}"
        );
    }
    // Slope in the linear region is k per unit strain, k/l0 per metre.
    let slope = (force(&cm, L0 * 1.2 + 1e-6, 0.0) - force(&cm, L0 * 1.2, 0.0)) / 1e-6;
    assert!((slope - K / L0).abs() < 1e-3 * K / L0, "{slope}");
}

#[test]
fn linear_spring_pulls_only_when_stretched() {
    let cm = model("linear_spring(stiffness = 500 N/m, damping = 2 N*s/m)");
    assert_eq!(force(&cm, 0.09, 0.5), 0.0);
    assert!((force(&cm, 0.12, 0.0) - 500.0 * 0.02).abs() < 1e-12);
    assert!((force(&cm, 0.12, -0.5) - (500.0 * 0.02 - 1.0)).abs() < 1e-12);
}
