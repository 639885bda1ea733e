//! The real-time step allocates nothing: over 1000 steps of every shipped
//! model with every integrator (evaluation, the solve for q̈, integration,
//! the loop projection) and the push of the step's record, a counting
//! global allocator sees no allocation on the stepping thread.

use hilc_cli::load_model;

use hilc_runtime::forward::Evaluator;
use hilc_runtime::integrate::{Integrator, Simulation};
use hilc_runtime::record::{RecorderConfig, TopicId, start};
use hilc_runtime::run::{ChannelUnits, topics};
use std::path::Path;
use hilc_tests::alloc::{Counting, allocations_in};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_of_every_model_and_integrator_allocate_nothing() {
    // The counter counts.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![0u8; 16]))) >= 1);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut models: Vec<_> = std::fs::read_dir(&dir)
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    models.sort();
    let out = std::env::temp_dir().join(format!("hilc-alloc-{}.mcap", std::process::id()));
    for path in &models {
        let loaded = load_model(path, &[]).unwrap_or_else(|f| panic!("{}", f.message));
        let cm = hilc_compiler::compile_with(&loaded.model, &hilc_compiler::CompileOptions { force_jacobians: true }).expect("compiles");
        let f = cm.free_count();
        let units = ChannelUnits { free: vec!["rad".into(); f], measured: vec!["m".into(); cm.names().measured_coords.len()] };
        let (recorder, mut sink) = start(&out, topics(&cm, &units), Vec::new(), RecorderConfig::default()).expect("recorder");
        let mut record = vec![0.0; 3 * f + cm.names().measured_coords.len()];
        for integrator in [Integrator::Euler, Integrator::SemiImplicitEuler, Integrator::Rk4, Integrator::LinearImplicitEuler] {
            let mut sim = Simulation::new(&cm, integrator, Evaluator::Jit);
            sim.step(1e-3).expect("first step");
            let during = allocations_in(|| {
                for k in 0..1000u64 {
                    sim.evaluate().expect("evaluate");
                    record[..f].copy_from_slice(&sim.state().q);
                    record[f..2 * f].copy_from_slice(&sim.state().qd);
                    record[2 * f..3 * f].copy_from_slice(sim.accelerations());
                    sink.push(TopicId(0), k * 1_000_000, &record);
                    sim.advance(1e-3).expect("advance");
                }
            });
            assert_eq!(during, 0, "{} with {}: {during} allocations in 1000 steps", path.display(), integrator.name());
        }
        drop(sink);
        recorder.finish().expect("recording");
    }
    let _ = std::fs::remove_file(&out);
}

/// The inverse-dynamics step (model stages, both static-optimisation
/// stages, reactions, the outputs the runtime completes) allocates nothing
/// either, over 1000 steps of a moving pose of every shipped model.
#[test]
fn inverse_steps_of_every_model_allocate_nothing() {
    use hilc_compiler::{Engine, Stage};
    use hilc_runtime::inverse::InverseDynamics;
    use hilc_runtime::reactions::Reactions;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut models: Vec<_> = std::fs::read_dir(&dir)
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    models.sort();
    for path in &models {
        let loaded = load_model(path, &[]).unwrap_or_else(|f| panic!("{}", f.message));
        let cm = hilc_compiler::compile(&loaded.model).expect("compiles");
        let f = cm.free_count();
        let mut data = cm.new_data();
        let mut evaluator = Evaluator::Jit;
        let mut inverse = InverseDynamics::new(&cm, &mut data, &mut evaluator);
        let mut reactions = Reactions::new(&cm);
        let q0 = cm.initial_q().to_vec();
        let (mut q, mut qd, mut qdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
        let applied = vec![0.0; f];
        let mut solved = 0u32;
        let during = allocations_in(|| {
            for k in 0..1000u32 {
                let t = f64::from(k) * 1e-3;
                for i in 0..f {
                    let w = 1.0 + i as f64;
                    q[i] = q0[i] + 0.05 * (w * t).sin();
                    qd[i] = 0.05 * w * (w * t).cos();
                    qdd[i] = -0.05 * w * w * (w * t).sin();
                }
                data.set_time(t);
                data.set_q(&q);
                data.set_qd(&qd);
                data.set_qdd(&qdd);
                // A pose off a model's loop is still a step to solve.
                if let Ok(step) = inverse.step(&cm, &mut data, &mut evaluator, &applied) {
                    solved += 1;
                    let (a, forces, lambda) = (&step.recruitment.activations, &step.muscle_forces, &step.multipliers);
                    cm.run_stage(Stage::Outputs, &mut data, Engine::Jit);
                    reactions.complete(&cm, &mut data, Some(a), forces, lambda);
                }
            }
        });
        assert!(solved > 0, "{}: no step solved", path.display());
        assert_eq!(during, 0, "{}: {during} allocations in 1000 inverse steps", path.display());
    }
}

/// A coupled step allocates nothing: the exchange with every simulated rig
/// (the runtime's checks, the robot, the implant) and the step it feeds,
/// over 1000 cycles.
#[test]
fn coupled_steps_allocate_nothing() {
    use hilc_cli::run::{Job, default_coupling, prepare};
    use hilc_runtime::reactions::Reactions;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    for (file, scenario) in [("thr_hip.hil", "stand"), ("oscillator_hil.hil", "ring_down"), ("leg_loop.hil", "stand")] {
        let prepared = prepare(&dir.join(file), Some(scenario), &[]).unwrap_or_else(|f| panic!("{}", f.message));
        let Job::Forward(run) = &prepared.job else { panic!("a forward scenario") };
        let cm = &prepared.compiled;
        let mut coupling = default_coupling(&prepared).unwrap_or_else(|f| panic!("{}", f.message)).expect("a rig");
        let mut sim = Simulation::new(cm, run.integrator, Evaluator::Jit);
        let mut reactions = Reactions::new(cm);
        let passive = vec![0.0; cm.layout().muscles.len()];
        let mut lambda = vec![0.0; cm.constraint_count()];
        let mut reaction = vec![0.0; cm.names().measured_coords.len()];
        let mut cycles = 0u32;
        let during = allocations_in(|| {
            for _ in 0..1000 {
                let s = sim.state();
                if coupling.exchange(s.t, &s.q, &s.qd, &reaction).is_err() {
                    break;
                }
                sim.set_measured(coupling.measured());
                sim.applied_mut().copy_from_slice(coupling.applied());
                sim.evaluate().expect("evaluate");
                sim.evaluate_outputs();
                lambda.copy_from_slice(sim.multipliers());
                reactions.complete(cm, sim.data_mut(), None, &passive, &lambda);
                reaction.copy_from_slice(reactions.measured());
                sim.advance(run.step).expect("advance");
                cycles += 1;
            }
        });
        assert!(cycles >= 300, "{file}: only {cycles} cycles before the rig stopped");
        assert_eq!(during, 0, "{file}: {during} allocations in {cycles} coupled steps");
    }
}
