//! What a run records, end to end: a shipped model run through the
//! runtime's run loop into an MCAP file and read back, field by field,
//! against a `Simulation` stepped alongside; the metadata of a `hilc run`
//! file; `--set` and a scenario's `initial` values in what `hilc export`
//! writes; and the file read by decoders that share no code with hilc (the `mcap` crate's
//! reader, the `cdr` crate's serde decoder). Runs paced in real time are
//! in the slow tier (`recording_paced.rs`).

use hilc_driver::{Job, Prepared, default_coupling};
use hilc_runtime::forward::Evaluator;
use hilc_runtime::forward::{ForwardRun, run_forward_coupled};
use hilc_runtime::integrate::Simulation;
use hilc_runtime::inverse::{InverseRun, run_inverse_coupled};
use hilc_runtime::reactions::Reactions;
use hilc_runtime::record::{self, RecorderConfig, Recording};
use hilc_runtime::rig::coupling::{Coupling, Sequence};
use hilc_runtime::rig::sim::{self, SimKind, SimOptions};
use hilc_runtime::rig::{self as rigs, Exchange, Measurement, Rig, RigError, RigSetup, StopCode};
use hilc_runtime::run::{Progress, RecordSteps, RunSummary, StopReason};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::recording_support::{forward_run, model, prepared, record_run, temp_dir, topic};
use crate::support::hilc;

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// Every field of every topic a forward run records, for each step, from a
/// `Simulation` of the same model, integrator and step: evaluate, outputs
/// and reactions, the loops' λ and g, then advance — what the run loop is
/// documented to record. `step_time` (a wall-clock time) is left out.
fn expected_rows(p: &Prepared, run: &ForwardRun) -> BTreeMap<String, (Vec<u64>, Vec<Vec<f64>>)> {
    let model = &p.compiled;
    let mut sim = Simulation::new(model, run.integrator, Evaluator::Jit);
    sim.set_state(run.initial.as_ref().expect("an initial state"));
    let mut reactions = Reactions::new(model);
    let passive = vec![0.0; model.layout().muscles.len()];
    let mut rows: BTreeMap<String, (Vec<u64>, Vec<Vec<f64>>)> = BTreeMap::new();
    let mut add = |topic: &str, t: f64, values: Vec<f64>| {
        let entry = rows.entry(topic.to_string()).or_default();
        entry.0.push((t * 1e9).round() as u64);
        entry.1.push(values);
    };
    let steps = (run.duration / run.step).round() as u64;
    for k in 0..=steps {
        sim.evaluate().expect("the dynamics evaluate");
        sim.evaluate_outputs();
        let multipliers = sim.multipliers().to_vec();
        reactions.complete(model, sim.data_mut(), None, &passive, &multipliers);
        let s = sim.state().clone();
        let t = s.t;
        add(
            "/state",
            t,
            [s.q.as_slice(), &s.qd, sim.accelerations(), &s.z].concat(),
        );
        add("/applied", t, sim.applied().to_vec());
        if !model.names().measured_coords.is_empty() {
            add("/reactions", t, reactions.measured().to_vec());
        }
        if !model.layout().outputs.is_empty() {
            let outputs = (0..model.layout().outputs.len())
                .flat_map(|i| model.output(sim.data(), i).to_vec())
                .collect();
            add("/outputs", t, outputs);
        }
        if model.constraint_count() > 0 {
            add(
                "/loops",
                t,
                [multipliers.as_slice(), model.loop_residual(sim.data())].concat(),
            );
        }
        add("/status", t, vec![sim.constraint_error(), 0.0]);
        if k < steps {
            sim.advance(run.step).expect("a step");
        }
    }
    rows
}

#[test]
fn a_recorded_run_reads_back_bit_for_bit_against_a_simulation_stepped_alongside() {
    let dir = temp_dir("round-trip");
    for (file, scenario, loops) in [("pendulum.hil", "swing", 0), ("fourbar.hil", "swing", 2)] {
        let p = prepared(&model(file), scenario);
        // Two simulated seconds are enough to swing and to fill chunks.
        let run = ForwardRun {
            duration: 2.0,
            ..forward_run(&p)
        };
        let path = dir.join(format!("{file}.mcap"));
        let (summary, stats) = record_run(&p, &run, &path, RecorderConfig::default());
        assert_eq!(summary.reason, StopReason::Completed);
        assert_eq!(
            (summary.steps, stats.dropped, stats.rejected),
            (2000, 0, 0),
            "{file}"
        );
        assert!(stats.chunks > 1, "{file}: {} chunks", stats.chunks);
        assert_eq!(p.compiled.constraint_count(), loops);

        let rec = record::read_recording(&path).expect("reads");
        assert!(rec.complete);
        // The schemas carry the topics' field names and units.
        let topics = p.topics(None);
        assert_eq!(
            rec.topics.iter().map(|t| &t.topic).collect::<Vec<_>>(),
            topics.iter().collect::<Vec<_>>(),
            "{file}"
        );
        let expected = expected_rows(&p, &run);
        assert_eq!(
            rec.topics.len(),
            expected.len(),
            "{file}: every topic is checked"
        );
        for data in &rec.topics {
            let name = &data.topic.name;
            let (times, rows) = &expected[name];
            assert_eq!(&data.time_ns, times, "{file} {name}: times");
            for (i, want) in rows.iter().enumerate() {
                let got = data.row(i);
                if name == "/status" {
                    // step_time: the compute time of the step that led
                    // here (none before the first record).
                    assert!(
                        got[0] >= 0.0 && got[0] < 1.0,
                        "{file}: step_time {}",
                        got[0]
                    );
                    assert_eq!(
                        i == 0,
                        got[0] == 0.0,
                        "{file} row {i}: step_time {}",
                        got[0]
                    );
                    assert_eq!(bits(&got[1..]), bits(want), "{file} /status row {i}");
                } else {
                    assert_eq!(
                        bits(got),
                        bits(want),
                        "{file} {name} row {i}: {got:?} vs {want:?}"
                    );
                }
            }
        }
        let last = rec.events.last().expect("a stop event");
        assert_eq!(
            (last.time_ns, last.text.as_str()),
            (2_000_000_000, "completed")
        );
    }
}

/// A run recording some steps only — every third (0, 3, 6, …), about
/// half chosen at random one by one, or in blocks — records each of those
/// steps' rows as the full run does, times the recorded steps and the
/// unrecorded ones (each as the step before) apart and, when asked, the
/// recorded ones also less their recording work, and still ends with the
/// stop event.
#[test]
fn recording_some_steps_keeps_those_rows_and_times_the_others_apart() {
    let dir = temp_dir("some-steps");
    let p = prepared(&model("fourbar.hil"), "swing");
    let full = ForwardRun {
        duration: 0.5,
        ..forward_run(&p)
    };
    let expected = expected_rows(&p, &full);
    let blocks = |len, complement| RecordSteps::Blocks {
        len,
        seed: 5,
        complement,
    };
    for record_steps in [
        RecordSteps::Every(3),
        blocks(1, false),
        blocks(16, false),
        blocks(16, true),
    ] {
        let out = dir.join("some.mcap");
        let (summary, stats) = record_run(
            &p,
            &ForwardRun {
                record_steps,
                time_recording: true,
                ..full.clone()
            },
            &out,
            RecorderConfig::default(),
        );
        assert_eq!((summary.steps, stats.dropped), (500, 0));
        // States 0..=500 are evaluated, 500 steps timed (each records its
        // state, then advances); the last state records untimed.
        let kept: Vec<usize> = (0..=500)
            .filter(|&k| record_steps.records(k as u64))
            .collect();
        let count = |recorded: bool| {
            (0..500u64)
                .filter(|&k| record_steps.records(k) == recorded && record_steps.settled(k))
                .count() as u64
        };
        let (recorded_settled, unrecorded_settled) = (count(true), count(false));
        if record_steps == RecordSteps::Every(3) {
            // Only the first step records as the one before (there is none).
            assert_eq!(
                (kept.len(), recorded_settled, unrecorded_settled),
                (167, 1, 166)
            );
        } else {
            assert!(
                (150..350).contains(&kept.len()),
                "{record_steps:?}: {} of 501",
                kept.len()
            );
            assert!(
                recorded_settled > 80 && unrecorded_settled > 80,
                "{record_steps:?}: {recorded_settled}, {unrecorded_settled}"
            );
        }
        assert_eq!(summary.step_times.count(), 500);
        assert_eq!(
            summary.recorded_step_times.count(),
            recorded_settled,
            "{record_steps:?}"
        );
        assert_eq!(
            summary.unrecorded_step_times.count(),
            unrecorded_settled,
            "{record_steps:?}"
        );
        // Each recorded step less its recording is shorter than itself, so
        // every quantile of those is at most the recorded steps' one.
        let recorded = &summary.recorded_step_times;
        let less = &summary.step_times_less_recording;
        assert_eq!(less.count(), recorded_settled);
        for p in [0.1, 0.5, 0.9, 0.99, 1.0] {
            assert!(
                less.quantile(p) <= recorded.quantile(p),
                "{record_steps:?} at {p}"
            );
        }
        assert!(less.max() <= recorded.max());
        let rec = record::read_recording(&out).expect("reads");
        for data in &rec.topics {
            let name = &data.topic.name;
            let (times, rows) = &expected[name];
            assert_eq!(times.len(), 501, "{name}");
            assert_eq!(
                data.time_ns,
                kept.iter().map(|&i| times[i]).collect::<Vec<_>>(),
                "{record_steps:?} {name}: times"
            );
            if name != "/status" {
                for (row, &i) in kept.iter().enumerate() {
                    assert_eq!(
                        bits(data.row(row)),
                        bits(&rows[i]),
                        "{record_steps:?} {name} step {i}"
                    );
                }
            }
        }
        assert_eq!(
            rec.events.last().map(|e| e.text.as_str()),
            Some("completed")
        );
    }
    // Unasked, a forward run does not time its recording work.
    let (summary, _) = record_run(&p, &full, &dir.join("all.mcap"), RecorderConfig::default());
    assert_eq!(
        (
            summary.step_times.count(),
            summary.step_times_less_recording.count()
        ),
        (500, 0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A standing leg in inverse dynamics with everything an inverse run
/// records besides its muscles: a loop (λ, g), a ligament, reactions and
/// an output of the time itself (`t`, which `/state` carries only rounded
/// to the nanosecond). Its motion: the three joints swaying.
const SWAYING: &str = r#"
import "stdlib/ligaments.hil";
model swaying {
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
  loop upright: ground -> trunk { hold translate x; }
  muscle soleus { path ground [-0.05, 0.02, 0] m, shank [-0.02, 0.3, 0] m; max_force 3000 N; }
  muscle tibialis { path ground [0.06, 0.02, 0] m, shank [0.02, 0.3, 0] m; max_force 1500 N; }
  muscle vasti { path thigh [0.03, 0.2, 0] m, shank [0.04, 0.05, 0] m; max_force 5000 N; }
  muscle hamstrings { path trunk [-0.06, 0, 0] m, shank [-0.03, 0.38, 0] m; max_force 3000 N; }
  muscle gluteus { path trunk [-0.07, 0.05, 0] m, thigh [-0.03, 0.3, 0] m; max_force 3000 N; }
  muscle iliopsoas { path trunk [0.05, 0.1, 0] m, thigh [0.02, 0.35, 0] m; max_force 2000 N; }
  ligament patellar { path thigh [0.04, 0.02, 0] m, shank [0.04, 0.38, 0] m; ref_strain 0.02; law blankevoort(stiffness = 2000 N, spread = 0.03, damping = 3 N*s/m); }
  output hip_force = reaction(hip);
  output hip_in_thigh = reaction(hip) in thigh;
  output soleus_activation = activation(soleus);
  output vasti_force = force(vasti);
  output clock = t;
  output knee = position(thigh, [0, 0, 0] m) in ground;
  motion swaying "swaying.csv" { ankle_flex = ankle deg; knee_flex = knee deg; hip_flex = hip deg; }
  scenario sway { inverse motion swaying; step 1 ms; }
}
"#;

/// An inverse run records its outputs and ligament tensions from the
/// writer thread (`Prepared::derive`, as `hilc run` does), computed there
/// from the step's records: every topic is what the run records when the
/// step computes them itself, bit for bit but the wall-clock fields — for
/// the swaying leg (loop, ligament, an output of t), every third step of
/// it, and the shipped inverse scenarios on their simulated rigs.
#[test]
fn an_inverse_run_derives_its_outputs_on_the_writer_thread_bit_for_bit() {
    let dir = temp_dir("derived");
    std::fs::write(dir.join("swaying.hil"), SWAYING).expect("model written");
    let mut motion = String::from("time,ankle,knee,hip\n");
    // The loop holds the hip (the trunk's origin) where the initial pose
    // has it in x: 0.43 sin(ankle) + 0.42 sin(ankle + knee) stays as at
    // ankle 5°, knee −12°.
    let held = 0.43 * 5f64.to_radians().sin() + 0.42 * (-7f64).to_radians().sin();
    for i in 0..=120 {
        let t = 0.005 * f64::from(i);
        let w = 2.0 * std::f64::consts::PI * t;
        let ankle = (5.0 + 3.0 * w.sin()).to_radians();
        let knee = ((held - 0.43 * ankle.sin()) / 0.42).asin() - ankle;
        motion += &format!(
            "{t:.3},{:.9},{:.9},{:.9}\n",
            ankle.to_degrees(),
            knee.to_degrees(),
            9.0 + 6.0 * w.sin()
        );
    }
    std::fs::write(dir.join("swaying.csv"), motion).expect("motion written");
    let cases = [
        (dir.join("swaying.hil"), "sway", RecordSteps::ALL),
        (dir.join("swaying.hil"), "sway", RecordSteps::Every(3)),
        (model("thr_lever_out.hil"), "lever_out", RecordSteps::ALL),
        (
            model("thr_hip.hil"),
            "walk_single_support",
            RecordSteps::ALL,
        ),
    ];
    for (file, scenario, record_steps) in cases {
        let mut p = prepared(&file, scenario);
        if let Some(plan) = p.rig.as_mut() {
            plan.binding.sequence = Sequence::immediate();
        }
        let Job::Inverse(run) = &p.job else {
            panic!("{scenario}: expected an inverse scenario")
        };
        let run = InverseRun {
            record_steps,
            ..run.clone()
        };
        let record = |derive: bool, out: &Path| -> (RunSummary, record::RecordStats) {
            let mut coupling = default_coupling(&p).unwrap_or_else(|f| panic!("{}", f.message));
            let topics = p.topics(coupling.as_ref().map(|c| &c.binding().setup));
            let derived = if derive { p.derive() } else { None };
            assert_eq!(
                derived.is_some(),
                derive,
                "{scenario}: the model has outputs to derive"
            );
            let _ = std::fs::remove_file(out);
            let (recorder, mut sink) =
                record::start_deriving(out, topics, Vec::new(), RecorderConfig::default(), derived)
                    .expect("recorder");
            let summary = run_inverse_coupled(
                &p.compiled,
                &run,
                coupling.as_mut(),
                Some(&mut sink),
                &AtomicBool::new(false),
                &Progress::default(),
            );
            drop(sink);
            (summary, recorder.finish().expect("the recording closes"))
        };
        let (in_step, in_step_stats) = record(false, &dir.join("in_step.mcap"));
        let (derived, derived_stats) = record(true, &dir.join("derived.mcap"));
        // (The lever-out manoeuvre ends in the dislocation it provokes.)
        assert!(
            in_step.steps >= 250,
            "{scenario}: {} steps, {}",
            in_step.steps,
            in_step.reason
        );
        assert_eq!(
            (derived.steps, &derived.reason),
            (in_step.steps, &in_step.reason),
            "{scenario}"
        );
        assert_eq!(derived_stats.records, in_step_stats.records, "{scenario}");
        assert_eq!(in_step_stats.derived, 0, "{scenario}");
        let (a, b) = (
            record::read_recording(&dir.join("in_step.mcap")).unwrap(),
            record::read_recording(&dir.join("derived.mcap")).unwrap(),
        );
        assert!(a.complete && b.complete, "{scenario}");
        let names = |r: &Recording| {
            r.topics
                .iter()
                .map(|t| t.topic.name.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(names(&a), names(&b), "{scenario}");
        let recorded = topic(&a, "/state").time_ns.len();
        // The writer made every record of the model's topics (the rig's
        // are pushed as they are) from the sample the step pushed.
        let model_rows: usize = b
            .topics
            .iter()
            .filter(|t| !t.topic.name.starts_with("/rig"))
            .map(|t| t.time_ns.len())
            .sum();
        assert_eq!(derived_stats.derived, model_rows as u64, "{scenario}");
        let expected_rows = (0..in_step.steps)
            .filter(|&k| record_steps.records(k))
            .count();
        assert_eq!(recorded, expected_rows, "{scenario} {record_steps:?}");
        if file.ends_with("swaying.hil") {
            assert!(
                names(&a).iter().any(|n| n == "/ligament_forces")
                    && names(&a).iter().any(|n| n == "/loops"),
                "{:?}",
                names(&a)
            );
            // The ligament is taut and the clock goes on: the rows compared
            // below are not zeros.
            let ligament = topic(&b, "/ligament_forces");
            assert!(
                (0..ligament.time_ns.len()).any(|i| ligament.row(i)[0] > 0.0),
                "{scenario}: the ligament never pulls"
            );
        }
        for (x, y) in a.topics.iter().zip(&b.topics) {
            let name = &x.topic.name;
            assert_eq!(x.time_ns, y.time_ns, "{scenario} {name}");
            if ["/state", "/outputs", "/ligament_forces"].contains(&name.as_str()) {
                assert_eq!(
                    x.time_ns.len(),
                    recorded,
                    "{scenario} {name} {record_steps:?}"
                );
            }
            let wall_clock: Vec<usize> = (0..x.topic.fields.len())
                .filter(|&k| {
                    ["step_time", "round_trip"]
                        .iter()
                        .any(|w| x.topic.fields[k].name.starts_with(w))
                })
                .collect();
            for i in 0..x.time_ns.len() {
                let keep = |row: &[f64]| -> Vec<u64> {
                    row.iter()
                        .enumerate()
                        .filter(|(k, _)| !wall_clock.contains(k))
                        .map(|(_, v)| v.to_bits())
                        .collect()
                };
                assert_eq!(keep(x.row(i)), keep(y.row(i)), "{scenario} {name} row {i}");
            }
        }
        let outputs = topic(&b, "/outputs");
        let clock = outputs.topic.fields.iter().position(|f| f.name == "clock");
        if let Some(k) = clock {
            // t itself, not t rounded to the nanosecond and back.
            let t = |i: usize| {
                run.motion.time(
                    i * if record_steps == RecordSteps::ALL {
                        1
                    } else {
                        3
                    },
                )
            };
            assert!(
                (0..outputs.time_ns.len()).all(|i| outputs.row(i)[k].to_bits() == t(i).to_bits()),
                "{scenario}: /outputs clock is not t"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn loop_rows_carry_newtons_or_newton_metres_and_their_residuals_metres_or_radians() {
    let unit_of = |p: &Prepared, topic: &str, field: &str| -> String {
        let topics = p.topics(None);
        let t = topics
            .iter()
            .find(|t| t.name == topic)
            .unwrap_or_else(|| panic!("`{topic}`"));
        t.fields
            .iter()
            .find(|f| f.name == field)
            .unwrap_or_else(|| panic!("`{topic}` `{field}`"))
            .unit
            .clone()
    };
    // The four-bar's pin holds two translations; a row is named by its
    // loop and its place among the loop's holds.
    let p = prepared(&model("fourbar.hil"), "swing");
    assert_eq!(p.units.loops, ["m", "m"]);
    for k in 0..2 {
        assert_eq!(unit_of(&p, "/loops", &format!("lambda_pin_{k}")), "N");
        assert_eq!(unit_of(&p, "/loops", &format!("residual_pin_{k}")), "m");
    }
    assert_eq!(unit_of(&p, "/status", "constraint_error"), "m");
    // The leg's sagittal loop (`planar(z)`) mixes a translation with
    // rotations: each λ in its own unit, the norm says it mixes them.
    let p = prepared(&model("leg_loop.hil"), "stand");
    assert!(
        p.units.loops.contains(&"m".to_string()) && p.units.loops.contains(&"rad".to_string()),
        "{:?}",
        p.units.loops
    );
    for (k, u) in p.units.loops.iter().enumerate() {
        let want = if u == "m" { "N" } else { "N*m" };
        assert_eq!(
            unit_of(&p, "/loops", &format!("lambda_sagittal_{k}")),
            want,
            "row {k}"
        );
        assert_eq!(
            &unit_of(&p, "/loops", &format!("residual_sagittal_{k}")),
            u,
            "row {k}"
        );
    }
    assert_eq!(unit_of(&p, "/status", "constraint_error"), "m and rad");
    let units: Vec<String> = p
        .topics(None)
        .iter()
        .flat_map(|t| t.fields.iter().map(|f| f.unit.clone()))
        .collect();
    assert!(
        !units.iter().any(|u| u.contains(" or ")),
        "every unit is known: {units:?}"
    );
}

/// The `hilc` metadata record of a recording, by key.
fn metadata(path: &Path) -> BTreeMap<String, String> {
    record::read_recording(path)
        .expect("reads")
        .metadata
        .into_iter()
        .collect()
}

#[test]
fn a_hilc_run_file_names_its_model_source_version_parameters_and_scenario() {
    let dir = temp_dir("metadata");
    let mcap = dir.join("run.mcap");
    let run = |file: &Path, extra: &[&str]| {
        let mut args = vec![
            "run",
            file.to_str().expect("path"),
            "--out",
            mcap.to_str().expect("path"),
            "--force",
        ];
        args.extend(extra);
        let out = hilc(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        metadata(&mcap)
    };
    let meta = run(&model("pendulum.hil"), &["--set", "bob_mass=2 kg"]);
    assert_eq!(meta["hilc_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(meta["model"], "pendulum");
    assert_eq!(meta["scenario"], "swing");
    assert_eq!(meta["integrator"], "rk4");
    assert_eq!(meta["step"], "1e-3 s");
    assert_eq!(meta["duration"], "1e1 s");
    // Every parameter with its value in SI units, the override applied.
    assert_eq!(meta["param.bob_mass"], "2e0 kg");
    assert_eq!(meta["param.rod_length"], "1e0 m");
    let hash = &meta["model_source_hash"];
    let hex = hash
        .strip_prefix("fnv1a64:")
        .unwrap_or_else(|| panic!("{hash}"));
    assert!(
        hex.len() == 16 && hex.chars().all(|c| c.is_ascii_hexdigit()),
        "{hash}"
    );
    // The hash names the source text: the same text hashes the same
    // (whatever the overrides, wherever the file lies), an edited one
    // differently.
    assert_eq!(&run(&model("pendulum.hil"), &[])["model_source_hash"], hash);
    let text = std::fs::read_to_string(model("pendulum.hil")).expect("model");
    let copy = dir.join("copy.hil");
    std::fs::write(&copy, &text).expect("write");
    assert_eq!(&run(&copy, &[])["model_source_hash"], hash);
    let edited = dir.join("pendulum.hil");
    std::fs::write(
        &edited,
        text.replace("param bob_mass = 1 kg;", "param bob_mass = 1.5 kg;"),
    )
    .expect("write");
    let other = run(&edited, &[]);
    assert_ne!(&other["model_source_hash"], hash);
    assert_eq!(other["param.bob_mass"], "1.5e0 kg");
}

#[test]
fn angles_are_labelled_rad_in_the_metadata_and_the_csv_files() {
    let dir = temp_dir("angle-units");
    let text = std::fs::read_to_string(model("pendulum.hil"))
        .expect("model")
        .replace(
            "param rod_length = 1 m;",
            "param rod_length = 1 m;\n  param tilt = 30 deg;\n  param gain = 2;",
        )
        .replace(
            "output angle = theta;",
            "output angle = theta;\n  output swing = [theta, tilt, 0 rad];\n  output sine = gain * sin(theta);",
        );
    let file = dir.join("pendulum.hil");
    std::fs::write(&file, text).expect("write");
    let mcap = dir.join("run.mcap");
    let out = hilc(&[
        "run",
        file.to_str().expect("path"),
        "--out",
        mcap.to_str().expect("path"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta = metadata(&mcap);
    assert_eq!(meta["param.tilt"], format!("{:e} rad", 30f64.to_radians()));
    assert_eq!(meta["param.gain"], "2e0 1");
    let csv_dir = dir.join("csv");
    let out = hilc(&[
        "export",
        mcap.to_str().expect("path"),
        "--csv",
        csv_dir.to_str().expect("path"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = csv(&csv_dir.join("outputs.csv"));
    assert_eq!(
        header,
        [
            "t [s]",
            "angle [rad]",
            "swing_x [rad]",
            "swing_y [rad]",
            "swing_z [rad]",
            "sine [1]"
        ]
    );
    assert!((rows[0][1] - 30f64.to_radians()).abs() < 1e-15);
}

/// The columns of a CSV file `hilc export` wrote: header and rows.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

/// `hilc run FILE --out … ARGS`, then `hilc export --csv`: the first row
/// of `/state` (θ, θ̇, θ̈ of a pendulum).
fn first_pendulum_state(dir: &Path, file: &Path, args: &[&str]) -> [f64; 3] {
    let mcap = dir.join("run.mcap");
    let mut run = vec![
        "run",
        file.to_str().expect("path"),
        "--out",
        mcap.to_str().expect("path"),
        "--force",
    ];
    run.extend(args);
    let out = hilc(&run);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv_dir = dir.join("csv");
    let out = hilc(&[
        "export",
        mcap.to_str().expect("path"),
        "--csv",
        csv_dir.to_str().expect("path"),
        "--force",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = csv(&csv_dir.join("state.csv"));
    assert_eq!(
        header,
        [
            "t [s]",
            "theta [rad]",
            "theta_rate [rad/s]",
            "theta_acceleration [rad/s^2]"
        ]
    );
    assert_eq!(rows[0][0], 0.0);
    [rows[0][1], rows[0][2], rows[0][3]]
}

/// θ̈ of the shipped pendulum at rest at θ: −m g l sin θ / (m l² + I_zz).
fn pendulum_acceleration(mass: f64, length: f64, theta: f64) -> f64 {
    -mass * 9.80665 * length * theta.sin() / (mass * length * length + 0.02)
}

fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

#[test]
fn set_overrides_and_scenario_initial_values_reach_the_recording() {
    let dir = temp_dir("set-initial");
    let pendulum = model("pendulum.hil");
    let theta0 = 30f64.to_radians();
    let [theta, rate, acc] = first_pendulum_state(&dir, &pendulum, &[]);
    assert_eq!((theta, rate), (theta0, 0.0));
    assert_close(acc, pendulum_acceleration(1.0, 1.0, theta0), "θ̈ at l = 1 m");
    // A longer rod swings slower: θ̈ at the same angle is about halved.
    let [theta, _, acc] = first_pendulum_state(
        &dir,
        &pendulum,
        &["--set", "rod_length=2 m", "--set", "bob_mass=3kg"],
    );
    assert_eq!(theta, theta0);
    assert_close(
        acc,
        pendulum_acceleration(3.0, 2.0, theta0),
        "θ̈ at l = 2 m, m = 3 kg",
    );

    // A scenario's `initial` statement sets the first /state row.
    let text = std::fs::read_to_string(&pendulum).expect("model");
    let file = dir.join("released.hil");
    std::fs::write(
        &file,
        text.replace(
            "integrator rk4;",
            "integrator rk4;\n    initial theta = -75 deg;",
        ),
    )
    .expect("write");
    let [theta, rate, acc] = first_pendulum_state(&dir, &file, &[]);
    assert_eq!((theta, rate), ((-75f64).to_radians(), 0.0));
    assert_close(
        acc,
        pendulum_acceleration(1.0, 1.0, (-75f64).to_radians()),
        "θ̈ at −75°",
    );
}

#[test]
fn an_independent_mcap_reader_and_cdr_decoder_read_the_recording() {
    #[derive(serde::Deserialize, Debug, PartialEq)]
    struct State {
        theta: f64,
        theta_rate: f64,
        theta_acceleration: f64,
    }
    #[derive(serde::Deserialize, Debug)]
    struct Event {
        code: u32,
        text: String,
    }
    let dir = temp_dir("independent");
    let mcap = dir.join("pendulum.mcap");
    let out = hilc(&[
        "run",
        model("pendulum.hil").to_str().expect("path"),
        "--out",
        mcap.to_str().expect("path"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ours = record::read_recording(&mcap).expect("reads");
    let state = topic(&ours, "/state");

    let bytes = std::fs::read(&mcap).expect("read");
    let (mut states, mut events) = (Vec::new(), Vec::new());
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.expect("a message");
        let channel = &message.channel;
        let schema = channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(
            (schema.encoding.as_str(), channel.message_encoding.as_str()),
            ("ros2msg", "cdr")
        );
        let text = std::str::from_utf8(&schema.data).expect("UTF-8");
        // ROS 2 message definitions: `TYPE name` lines, comments after `#`.
        let fields: Vec<(&str, &str)> = text
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty())
            .map(|l| l.split_once(' ').expect("`TYPE name`"))
            .collect();
        match channel.topic.as_str() {
            "/state" => {
                assert_eq!(schema.name, "hilc/msg/State");
                assert_eq!(
                    fields,
                    [
                        ("float64", "theta"),
                        ("float64", "theta_rate"),
                        ("float64", "theta_acceleration")
                    ]
                );
                states.push((
                    message.log_time,
                    cdr::deserialize::<State>(&message.data).expect("CDR"),
                ));
            }
            "/events" => {
                assert_eq!(fields, [("uint32", "code"), ("string", "text")]);
                events.push(cdr::deserialize::<Event>(&message.data).expect("CDR"));
            }
            _ => assert!(fields.iter().all(|(ty, _)| *ty == "float64"), "{text}"),
        }
    }
    assert_eq!(states.len(), state.len());
    for (i, (t, s)) in states.iter().enumerate() {
        let row = state.row(i);
        assert_eq!(*t, state.time_ns[i]);
        assert_eq!(
            bits(&[s.theta, s.theta_rate, s.theta_acceleration]),
            bits(row),
            "row {i}"
        );
    }
    let last = events.last().expect("a stop event");
    assert_eq!(
        (last.code, last.text.as_str()),
        (hilc_runtime::run::events::STOP, "completed")
    );
}

/// A rig that answers as the scenario's simulated one for its first
/// `good` exchanges, then measures z̄ = 1e200 m along every force channel:
/// finite, so the coupling passes it on, but out of any model's reach, so
/// the step's dynamics fail after the exchange.
struct FarAfter {
    inner: Box<dyn Rig>,
    good: u64,
    exchanges: u64,
}

impl Rig for FarAfter {
    fn name(&self) -> String {
        format!("far-after-{}:{}", self.good, self.inner.name())
    }
    fn connect(&mut self, setup: &RigSetup) -> Result<(), RigError> {
        self.inner.connect(setup)
    }
    fn exchange(&mut self, command: &rigs::Command, m: &mut Measurement) -> Exchange {
        let got = self.inner.exchange(command, m);
        self.exchanges += 1;
        if self.exchanges > self.good {
            m.displacements.fill(1e200);
        }
        got
    }
    fn disconnect(&mut self, reason: StopCode) {
        self.inner.disconnect(reason)
    }
}

#[test]
fn a_step_whose_dynamics_fail_after_the_exchange_still_records_its_rig_row() {
    let dir = temp_dir("failing-dynamics");
    let good = 40;
    for scenario in ["walk_single_support", "stand"] {
        let mut p = prepared(&model("thr_hip.hil"), scenario);
        let plan = p.rig.as_mut().expect("a rig");
        plan.binding.sequence = Sequence::immediate();
        plan.binding.dislocation = None;
        let kind = SimKind::from_name(&plan.name).expect("a simulated rig");
        let params = plan
            .params
            .iter()
            .filter(|(n, _)| kind.params().contains(&n.as_str()))
            .cloned()
            .collect();
        let inner = sim::create(
            kind,
            &SimOptions {
                params,
                ..SimOptions::default()
            },
        )
        .expect("the sim rig");
        let (f, bz) = (
            p.compiled.free_count(),
            p.compiled.names().measured_coords.len(),
        );
        let rig = FarAfter {
            inner,
            good,
            exchanges: 0,
        };
        let mut coupling =
            Coupling::connect(Box::new(rig), plan.binding.clone(), f, bz).expect("connects");
        let out = dir.join(format!("{scenario}.mcap"));
        let topics = p.topics(Some(&coupling.binding().setup));
        let (recorder, mut sink) =
            record::start(&out, topics, Vec::new(), RecorderConfig::default()).expect("recorder");
        let stop = AtomicBool::new(false);
        let summary = match &p.job {
            Job::Forward(run) => run_forward_coupled(
                &p.compiled,
                run,
                Some(&mut coupling),
                Some(&mut sink),
                &stop,
                &Progress::default(),
            ),
            Job::Inverse(run) => run_inverse_coupled(
                &p.compiled,
                run,
                Some(&mut coupling),
                Some(&mut sink),
                &stop,
                &Progress::default(),
            ),
        };
        drop(sink);
        recorder.finish().expect("the recording closes");
        assert!(
            matches!(summary.reason, StopReason::DynamicsFailed(_)),
            "{scenario}: {}",
            summary.reason
        );
        let cycles = coupling.stats().cycles;
        let rec = record::read_recording(&out).expect("the recording reads back");
        let (state, rig, sequence) = (
            topic(&rec, "/state"),
            topic(&rec, "/rig"),
            topic(&rec, "/rig_sequence"),
        );
        // Every exchange has its row — the start-up's and the stop's on
        // /rig_sequence, the run's on /rig, the failing cycle's too; the
        // failing step has no /state row.
        assert_eq!(
            (rig.time_ns.len() + sequence.time_ns.len()) as u64,
            cycles,
            "{scenario}"
        );
        assert_eq!(rig.time_ns.len(), state.time_ns.len() + 1, "{scenario}");
        assert_eq!(
            &rig.time_ns[..state.time_ns.len()],
            &state.time_ns[..],
            "{scenario}"
        );
        assert!(rig.time_ns.last() > state.time_ns.last(), "{scenario}");
        let measured: Vec<usize> = (0..rig.topic.fields.len())
            .filter(|&k| {
                rig.topic.fields[k].name.ends_with("_measured")
                    && !rig.topic.fields[k].name.ends_with("_torque_measured")
            })
            .collect();
        assert!(!measured.is_empty(), "{scenario}");
        let last = rig.time_ns.len() - 1;
        for i in 0..=last {
            let far = measured.iter().all(|&k| rig.row(i)[k] == 1e200);
            assert_eq!(far, i == last, "{scenario}: /rig row {i} of {}", last + 1);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
