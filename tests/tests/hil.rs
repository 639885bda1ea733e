//! The HiL loop against simulated rigs, as `hilc run` drives it (the
//! scenario's rig block → the exchange → recorded and read back):
//! - the 1-DoF oscillator of Kaehler et al. (docs/theory.md §10) with its
//!   spring–damper on the rig: with a transparent robot and no delay the
//!   HiL trajectory is the pure simulation's; with a dead time of N cycles
//!   the measured force lags the commanded position by exactly N cycles, the
//!   damping drops by k·N·T and the frequency rises as the closed form of a
//!   delayed spring–damper says (c_eff = c − k (N + 1) h with explicit
//!   Euler's own −k h; effective mass m − c T_d + k T_d²/2);
//! - the THR reference model walking against the simulated hip: concentric
//!   loading keeps |z̄| below 0.1 mm, the friction torque comes back.

use hilc_driver::{Job, Prepared, prepare};
use hilc_runtime::forward::Evaluator;
use hilc_runtime::forward::run_forward_coupled;
use hilc_runtime::integrate::{Integrator, Simulation};
use hilc_runtime::inverse::run_inverse_coupled;
use hilc_runtime::record::{RecorderConfig, Recording, read_recording, start};
use hilc_runtime::rig::coupling::Coupling;
use hilc_runtime::rig::sim::{self, RobotConfig, SimKind, SimOptions};
use hilc_runtime::run::{Progress, StopReason};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
}

/// Runs `prepared` coupled to `kind` (seeded `options`), recorded and read back.
fn run_coupled(
    prepared: &Prepared,
    kind: SimKind,
    options: &SimOptions,
    label: &str,
) -> (StopReason, Recording) {
    let plan = prepared.rig.as_ref().expect("the scenario names a rig");
    let mut params: Vec<(String, f64)> = plan
        .params
        .iter()
        .filter(|(n, _)| kind.params().contains(&n.as_str()))
        .cloned()
        .collect();
    params.extend(options.params.iter().cloned());
    let rig = sim::create(
        kind,
        &SimOptions {
            params,
            ..options.clone()
        },
    )
    .expect("the sim builds");
    let cm = &prepared.compiled;
    let mut coupling = Coupling::connect(
        rig,
        plan.binding.clone(),
        cm.free_count(),
        cm.names().measured_coords.len(),
    )
    .expect("connects");
    let file = std::env::temp_dir().join(format!("hilc-hil-{}-{label}.mcap", std::process::id()));
    // As `hilc run` records it: the scenario's topics, then the rig's.
    let topics = prepared.topics(Some(&coupling.binding().setup));
    let (recorder, mut sink) =
        start(&file, topics, Vec::new(), RecorderConfig::default()).expect("recorder");
    let (stop, progress) = (AtomicBool::new(false), Progress::default());
    let summary = match &prepared.job {
        Job::Forward(run) => run_forward_coupled(
            cm,
            run,
            Some(&mut coupling),
            Some(&mut sink),
            &stop,
            &progress,
        ),
        Job::Inverse(run) => run_inverse_coupled(
            cm,
            run,
            Some(&mut coupling),
            Some(&mut sink),
            &stop,
            &progress,
        ),
    };
    drop(sink);
    recorder.finish().expect("recording finishes");
    let recording = read_recording(&file).expect("reads back");
    assert!(recording.complete);
    let _ = std::fs::remove_file(&file);
    (summary.reason, recording)
}

fn topic<'r>(r: &'r Recording, name: &str) -> &'r hilc_runtime::record::TopicData {
    r.topics
        .iter()
        .find(|t| t.topic.name == name)
        .unwrap_or_else(|| panic!("no topic {name}"))
}

fn column(t: &hilc_runtime::record::TopicData, field: &str) -> Vec<f64> {
    let k = t
        .topic
        .fields
        .iter()
        .position(|f| f.name == field)
        .unwrap_or_else(|| panic!("no field {field}"));
    t.rows().map(|(_, row)| row[k]).collect()
}

/// An ideal robot with `dead_time` cycles of delay.
fn robot(dead_time: u32) -> RobotConfig {
    RobotConfig {
        dead_time,
        ..RobotConfig::ideal()
    }
}

const K: f64 = 800.0;
const C: f64 = 8.0;
const M: f64 = 2.0;
const H: f64 = 1e-3;

/// x(t) of the oscillator with its spring–damper in the model (ligament),
/// explicit Euler at 1 ms, from x0 = 20 mm.
fn pure_oscillator() -> Vec<f64> {
    let loaded = hilc_driver::load_model(&model("oscillator.hil"), &[])
        .unwrap_or_else(|f| panic!("{}", f.message));
    let cm = hilc_compiler::compile(&loaded.model).expect("compiles");
    let mut sim = Simulation::new(&cm, Integrator::Euler, Evaluator::Jit);
    let mut x = Vec::new();
    for _ in 0..=2000 {
        sim.evaluate().expect("evaluates");
        x.push(sim.state().q[0]);
        sim.advance(H).expect("steps");
    }
    x
}

/// x(t) and the rig's record of oscillator_hil with `dead_time` cycles.
fn hil_oscillator(dead_time: u32) -> (Vec<f64>, Recording) {
    let prepared = prepare(&model("oscillator_hil.hil"), Some("ring_down"), &[])
        .unwrap_or_else(|f| panic!("{}", f.message));
    let options = SimOptions {
        robot: robot(dead_time),
        params: vec![("stiffness".into(), K), ("damping".into(), C)],
        ..SimOptions::default()
    };
    let (reason, rec) = run_coupled(
        &prepared,
        SimKind::Oscillator,
        &options,
        &format!("osc{dead_time}"),
    );
    assert_eq!(reason, StopReason::Completed, "dead time {dead_time}");
    let x = column(topic(&rec, "/state"), "x");
    (x, rec)
}

/// The damping c and damped frequency ω_d fitted to the positive peaks of
/// `x` (sampled at H): the envelope decays as e^{−c t / 2m}.
fn fit(x: &[f64]) -> (f64, f64) {
    let peaks: Vec<(f64, f64)> = (1..x.len() - 1)
        .filter(|&i| x[i] > x[i - 1] && x[i] >= x[i + 1] && x[i] > 0.0)
        .map(|i| {
            // The parabola through the three samples.
            let (a, b, c) = (x[i - 1], x[i], x[i + 1]);
            let d = 0.5 * (a - c) / (a - 2.0 * b + c);
            ((i as f64 + d) * H, b - 0.25 * (a - c) * d)
        })
        .collect();
    assert!(peaks.len() >= 4, "too few peaks: {}", peaks.len());
    let (first, last) = (peaks[0], peaks[peaks.len() - 1]);
    let periods = (peaks.len() - 1) as f64;
    let sigma = (first.1 / last.1).ln() / (last.0 - first.0);
    (
        2.0 * M * sigma,
        std::f64::consts::TAU * periods / (last.0 - first.0),
    )
}

#[test]
fn oscillator_hil_without_delay_is_the_pure_simulation() {
    let pure = pure_oscillator();
    let (hil, _) = hil_oscillator(0);
    assert_eq!(hil.len(), pure.len());
    let worst = hil
        .iter()
        .zip(&pure)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst <= 1e-12,
        "HiL and pure simulation differ by {worst:e} m"
    );
}

#[test]
fn oscillator_hil_with_dead_time_lags_and_loses_damping_as_the_closed_form_says() {
    let (c_pure, w_pure) = fit(&pure_oscillator());
    // Closed form: ω_d = √(k/m − (c/2m)²); explicit Euler adds −k h to c.
    let w_closed = (K / M - (C / (2.0 * M)).powi(2)).sqrt();
    assert!(
        (w_pure / w_closed - 1.0).abs() < 0.01,
        "ω {w_pure} vs {w_closed}"
    );
    assert!(
        (c_pure - (C - K * H)).abs() < 0.15 * K * H,
        "c_eff of the pure Euler run {c_pure}"
    );
    for n in [1u32, 2, 4] {
        let (x, rec) = hil_oscillator(n);
        let (c_eff, w) = fit(&x);
        // Damping: c − k (N + 1) h, within 15 % of the change k N T.
        let expected = C - K * H * f64::from(n + 1);
        assert!(
            (c_eff - expected).abs() <= 0.15 * K * H * f64::from(n),
            "dead time {n}: c_eff = {c_eff}, closed form {expected}"
        );
        assert!(c_eff < c_pure, "dead time {n}: less damped than without");
        // Frequency: the delayed spring–damper −k x(t − T_d) − c ẋ(t − T_d)
        // ≈ −k x − (c − k T_d) ẋ − (k T_d²/2 − c T_d) ẍ, i.e. a mass
        // m − c T_d + k T_d²/2 and the damping above.
        let td = H * f64::from(n);
        let m_eff = M - C * td + K * td * td / 2.0;
        let w_expected = (K / m_eff - (expected / (2.0 * m_eff)).powi(2)).sqrt();
        assert!(
            (w / w_expected - 1.0).abs() < 0.005,
            "dead time {n}: ω {w} vs {w_expected}"
        );
        // The force measured in cycle j answers the command of cycle j − N.
        let r = topic(&rec, "/rig");
        let (xc, vc, f) = (
            column(r, "x_command"),
            column(r, "x_rate_command"),
            column(r, "x_torque_measured"),
        );
        for j in n as usize..xc.len() {
            let lagged = -K * xc[j - n as usize] - C * vc[j - n as usize];
            assert!(
                (f[j] - lagged).abs() <= 1e-9 * K * 0.02,
                "dead time {n}, cycle {j}: {} vs {lagged}",
                f[j]
            );
        }
        assert!(column(r, "latency").iter().all(|&l| l == f64::from(n)));
    }
}

#[test]
fn walking_on_the_simulated_hip_keeps_the_head_in_the_cup() {
    let prepared = prepare(&model("thr_hip.hil"), Some("walk_single_support"), &[])
        .unwrap_or_else(|f| panic!("{}", f.message));
    let (reason, rec) = run_coupled(
        &prepared,
        SimKind::Thr,
        &SimOptions {
            seed: 3,
            ..SimOptions::default()
        },
        "walk",
    );
    assert_eq!(reason, StopReason::Completed);
    let r = topic(&rec, "/rig");
    let z: Vec<[f64; 3]> = {
        let (a, b, c) = (
            column(r, "z1_measured"),
            column(r, "z2_measured"),
            column(r, "z3_measured"),
        );
        a.iter()
            .zip(&b)
            .zip(&c)
            .map(|((x, y), z)| [*x, *y, *z])
            .collect()
    };
    let worst = z
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-4,
        "|z̄| up to {worst:e} m under concentric loading"
    );
    // The hip is loaded: f^r of several hundred newtons reaches the rig.
    let fy = column(r, "z2_force_command");
    assert!(
        fy.iter().all(|&f| f > 200.0),
        "the joint force presses the cup onto the head"
    );
    // The friction torque (μ |F| r, μ = 0.05, r = 14 mm: ~0.3–1.7 N·m) comes back.
    let tau = column(r, "hip_flex_applied");
    let peak = tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(peak > 0.1 && peak < 3.0, "friction torque up to {peak} N·m");
    let status = column(topic(&rec, "/status"), "flags");
    assert_eq!(status.len(), 401);
    assert!(
        rec.events
            .iter()
            .any(|e| e.text.starts_with("start-up: tare"))
    );
    assert!(rec.events.iter().any(|e| e.text == "completed"));
}

#[test]
fn a_maneuver_past_impingement_levers_the_head_out_and_stops_on_dislocation() {
    use hilc_runtime::rig::coupling::RigStop;
    let prepared = prepare(&model("thr_lever_out.hil"), Some("lever_out"), &[])
        .unwrap_or_else(|f| panic!("{}", f.message));
    let (reason, rec) = run_coupled(&prepared, SimKind::Thr, &SimOptions::default(), "lever-out");
    let StopReason::Rig(RigStop::Dislocation {
        displacement,
        threshold,
    }) = reason
    else {
        panic!("expected a dislocation, found {reason:?}");
    };
    assert!((threshold - 3e-3).abs() < 1e-15 && displacement > threshold);
    // The reason is recorded, then the stop sequence.
    let stop = rec
        .events
        .iter()
        .find(|e| e.code == hilc_runtime::run::events::STOP)
        .expect("a stop event");
    assert!(
        stop.text.starts_with("stopped: dislocation"),
        "{}",
        stop.text
    );
    let hold = rec
        .events
        .iter()
        .find(|e| e.text == "stop: hold")
        .expect("hold");
    assert!(
        hold.time_ns >= stop.time_ns,
        "the stop sequence follows the stop"
    );
    assert!(rec.events.iter().any(|e| e.text == "stop: hold"));
    assert!(
        rec.events
            .iter()
            .any(|e| e.text == "stop: ramp the force down")
    );
    let seq = topic(&rec, "/rig_sequence");
    let forces = column(seq, "z2_force_command");
    assert_eq!(
        *forces.last().expect("ramp"),
        0.0,
        "the force is ramped to zero"
    );
    // Until impingement the head stays seated; then it levers out against
    // a resisting torque far above friction.
    let r = topic(&rec, "/rig");
    let t: Vec<f64> = r.rows().map(|(ns, _)| rec.run_time(ns)).collect();
    let z = |i: usize| {
        let v = [
            column(r, "z1_measured")[i],
            column(r, "z2_measured")[i],
            column(r, "z3_measured")[i],
        ];
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    };
    // (The sitting-up phase loads the hip with up to ~4 kN: the liner's
    // compliance gives ~0.1 mm.)
    let seated = (0..t.len())
        .filter(|&i| t[i] < 2.5)
        .map(z)
        .fold(0.0, f64::max);
    assert!(seated < 1.5e-4, "before impingement |z̄| up to {seated:e} m");
    let torque = |name: &str| column(r, name);
    let (ta, tr) = (
        torque("hip_add_torque_measured"),
        torque("hip_rot_torque_measured"),
    );
    let early = (0..t.len())
        .filter(|&i| t[i] < 2.5)
        .map(|i| ta[i].hypot(tr[i]))
        .fold(0.0, f64::max);
    let late = (0..t.len())
        .filter(|&i| t[i] > 3.0)
        .map(|i| ta[i].hypot(tr[i]))
        .fold(0.0, f64::max);
    assert!(
        late > 3.0 * early.max(0.1),
        "resisting torque {late} N·m after impingement, {early} N·m before"
    );
}

/// One clock: the start-up lies before the run's first step and the stop
/// after its last, so no viewer overlays them; the run keeps its own t,
/// given back through the recording's time offset (its first event) where
/// the start-up needs room before 0 — a forward run from 0 — and 0 where it
/// has room — the walking motion starts after the start-up's span.
#[test]
fn the_start_up_is_recorded_before_the_run_and_the_run_keeps_its_time() {
    use hilc_driver::Job;
    use hilc_runtime::record::EVENT_TIME_OFFSET;
    for (file, scenario, kind, offset) in [
        ("thr_lever_out.hil", "lever_out", SimKind::Thr, true),
        ("thr_hip.hil", "walk_single_support", SimKind::Thr, false),
    ] {
        let prepared =
            prepare(&model(file), Some(scenario), &[]).unwrap_or_else(|f| panic!("{}", f.message));
        let (first_t, step) = match &prepared.job {
            Job::Inverse(run) => (
                run.motion.time(0),
                run.motion.uniform_step().expect("a uniform step"),
            ),
            Job::Forward(run) => (0.0, run.step),
        };
        let (_, rec) = run_coupled(&prepared, kind, &SimOptions::default(), scenario);
        assert_eq!(rec.time_offset_ns > 0, offset, "{scenario}");
        assert_eq!(
            rec.events[0].code == EVENT_TIME_OFFSET,
            offset,
            "{scenario}: {:?}",
            rec.events[0]
        );
        let state = topic(&rec, "/state");
        let (first, last) = (state.time_ns[0], *state.time_ns.last().expect("rows"));
        assert!(
            (rec.run_time(first) - first_t).abs() < 1e-9,
            "{scenario}: the run's t"
        );
        let sequence = topic(&rec, "/rig_sequence");
        let phase = column(sequence, "phase");
        // Phases 1–4 are the start-up's, 5 and 6 the stop's.
        let (start_up, stop): (Vec<_>, Vec<_>) = sequence
            .time_ns
            .iter()
            .zip(&phase)
            .partition(|(_, p)| **p < 5.0);
        assert!(!start_up.is_empty() && !stop.is_empty(), "{scenario}");
        assert!(
            start_up.iter().all(|(ns, _)| **ns < first),
            "{scenario}: start-up over the run"
        );
        assert!(
            stop.iter().all(|(ns, _)| **ns > last),
            "{scenario}: stop over the run"
        );
        // One model step per cycle, ending before the run's first step.
        let step_ns = (step * 1e9).round() as u64;
        for w in start_up.windows(2) {
            assert_eq!(w[1].0 - w[0].0, step_ns, "{scenario}");
        }
        assert!(
            *start_up.last().expect("a cycle").0 + step_ns <= first,
            "{scenario}"
        );
        // With an offset, the start-up begins at the recording's 0.
        assert_eq!(*start_up[0].0 == 0, offset, "{scenario}");
    }
}
