//! Benchmark of inverse dynamics with static optimisation, in one run:
//! - per step, the whole inverse-dynamics step and its parts — the compiled
//!   model (position, velocity, acceleration stages), stage 1 (loop
//!   redundancy), stage 2 (muscle recruitment, the warm-started active-set
//!   solver), the reactions — median, p99, max;
//! - stage-2 iterations per step;
//! - Clarabel (the reference) on the same stage-2 problems, and how far the
//!   two solutions are apart.
//!
//! Models: `thr_hip` walking (`walk_single_support`, 49 muscles), and the
//! same model with 21 more muscles (copies of existing ones with their
//! points moved 5 mm, so the moment arms differ) — the ≈70-muscle size of
//! the hip configuration.
//!
//! `cargo bench -p hilc --bench inverse`; `HILC_BENCH_QUICK=1` for a short
//! run.

use hilc_compiler::{CompiledModel, Stage};
use hilc_driver::{Job, prepare};
use hilc_runtime::forward::Evaluator;
use hilc_runtime::inverse::{InverseDynamics, InverseRun};
use hilc_runtime::optimize::{ClarabelReference, MuscleModel, MuscleSolution};
use hilc_runtime::reactions::Reactions;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn quantiles(mut ns: Vec<f64>) -> (f64, f64, f64) {
    ns.sort_by(f64::total_cmp);
    let at = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize];
    (at(0.5), at(0.99), ns[ns.len() - 1])
}

fn row(what: &str, ns: Vec<f64>) {
    let (m, p, x) = quantiles(ns);
    println!(
        "  {what:<28} median {:>8.2} µs   p99 {:>8.2} µs   max {:>8.2} µs",
        m * 1e-3,
        p * 1e-3,
        x * 1e-3
    );
}

/// thr_hip with `extra` more muscles: copies of the first ones, every point
/// moved 5 mm along x.
fn augmented(extra: usize) -> PathBuf {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let text = std::fs::read_to_string(models.join("thr_hip.hil")).expect("thr_hip.hil");
    let mut copies = String::new();
    let mut taken = 0;
    let mut rest = text.as_str();
    while taken < extra {
        let Some(start) = rest.find("\n  muscle ") else {
            break;
        };
        let block = &rest[start + 1..];
        let end = block.find("\n  }\n").expect("muscle block end") + 4;
        let muscle = &block[..end];
        let name = muscle["  muscle ".len()..]
            .split_whitespace()
            .next()
            .expect("name");
        let mut copy = muscle.replacen(&format!("muscle {name} "), &format!("muscle {name}_b "), 1);
        // Move every point: `[x, y, z] m` → `[x + 0.005, y, z] m`.
        let mut out = String::new();
        let mut s = copy.as_str();
        while let Some(i) = s.find('[') {
            let j = s[i..].find(',').map(|j| i + j).expect("point");
            let x: f64 = s[i + 1..j].trim().parse().expect("coordinate");
            out += &s[..=i];
            out += &format!("{}", x + 0.005);
            s = &s[j..];
        }
        out += s;
        copy = out;
        copies += &copy;
        copies.push('\n');
        taken += 1;
        rest = &block[end..];
    }
    let at = text.find("\n  output ").expect("outputs");
    let dir = std::env::temp_dir().join(format!("hilc-bench-inverse-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("data/motion")).expect("temp dir");
    std::fs::copy(
        models.join("data/motion/subject01_walk1_single_support_r.mot"),
        dir.join("data/motion/subject01_walk1_single_support_r.mot"),
    )
    .expect("motion");
    let path = dir.join("thr_hip_70.hil");
    std::fs::write(&path, format!("{}\n{copies}{}", &text[..at], &text[at..])).expect("write");
    path
}

fn bench(label: &str, cm: &CompiledModel, run: &InverseRun, rounds: usize) {
    let f = cm.free_count();
    let n = cm.layout().muscles.len();
    println!(
        "{label}: f = {f}, n = {n} muscles, b_c = {}, b_z = {}",
        cm.constraint_count(),
        cm.names().measured_coords.len()
    );
    let mut data = cm.new_data();
    let mut evaluator = Evaluator::Jit;
    data.set_q(&run.rest);
    let mut solver = InverseDynamics::new(cm, &mut data, &mut evaluator);
    let weights: Vec<f64> = cm
        .layout()
        .muscles
        .iter()
        .map(|m| data.slice(m.weight)[0])
        .collect();
    let mut clarabel =
        ClarabelReference::new(&MuscleModel::new(f, n, &weights, None).expect("weights"));
    let mut reference = MuscleSolution::new(f, n);
    let applied = vec![0.0; f];
    let (
        mut whole,
        mut model,
        mut stage1,
        mut stage2,
        mut reactions,
        mut iterations,
        mut clarabel_ns,
    ) = (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut completed = Reactions::new(cm);
    let mut outputs = Vec::new();
    let (mut clarabel_iterations, mut max_gap) = (Vec::new(), 0.0f64);
    let (mut q, mut qd, mut qdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
    let mut r = vec![0.0; f * n];
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
    for round in 0..rounds {
        for i in 0..run.motion.n_samples() {
            run.motion.row_into(i, &mut mq, &mut mqd, &mut mqdd);
            for k in 0..f {
                let on = run.motion.prescribed(k);
                (q[k], qd[k], qdd[k]) = if on {
                    (mq[k], mqd[k], mqdd[k])
                } else {
                    (run.rest[k], 0.0, 0.0)
                };
            }
            data.set_time(run.motion.time(i));
            data.set_q(&q);
            data.set_qd(&qd);
            data.set_qdd(&qdd);
            let started = Instant::now();
            let step = solver
                .step(cm, &mut data, &mut evaluator, &applied)
                .expect("solves");
            whole.push(started.elapsed().as_secs_f64() * 1e9);
            iterations.push(f64::from(step.recruitment.iterations));
            let (activations, torques) = (
                step.recruitment.activations.clone(),
                step.muscle_torques.clone(),
            );
            let (forces, multipliers) = (step.muscle_forces.clone(), step.multipliers.clone());
            let t = solver.last_timing();
            // What only a recorded step of a run adds: the outputs.
            let started = Instant::now();
            cm.run_stage(Stage::Outputs, &mut data, evaluator.engine());
            completed.complete(cm, &mut data, Some(&activations), &forces, &multipliers);
            outputs.push(started.elapsed().as_secs_f64() * 1e9);
            model.push(t.model);
            stage1.push(t.stage1);
            stage2.push(t.stage2);
            reactions.push(t.reactions);
            if round == 0 {
                for (j, slots) in cm.layout().muscles.iter().enumerate() {
                    let (arms, fmax) = (
                        data.slice(slots.moment_arms),
                        data.slice(slots.max_force)[0],
                    );
                    for k in 0..f {
                        r[k * n + j] = arms[k] * fmax;
                    }
                }
                let started = Instant::now();
                clarabel.solve(&r, &torques, &mut reference);
                clarabel_ns.push(started.elapsed().as_secs_f64() * 1e9);
                clarabel_iterations.push(f64::from(reference.iterations));
                let gap = activations
                    .iter()
                    .zip(&reference.activations)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                max_gap = max_gap.max(gap);
            }
        }
    }
    row("whole inverse step", whole);
    row("  compiled model", model);
    row("  stage 1 (loops)", stage1);
    row("  stage 2 (active set, warm)", stage2);
    row("  reactions", reactions);
    row("outputs (recorded steps)", outputs);
    row("stage 2, Clarabel", clarabel_ns);
    let (im, ip, ix) = quantiles(iterations);
    let (cm_, cp, cx) = quantiles(clarabel_iterations);
    println!(
        "  iterations per step: active set median {im} p99 {ip} max {ix}; Clarabel median {cm_} p99 {cp} max {cx}"
    );
    println!("  largest |a_active_set − a_Clarabel| over the motion: {max_gap:.2e}");
}

fn main() {
    let quick = std::env::var_os("HILC_BENCH_QUICK").is_some();
    let rounds = if quick { 3 } else { 50 };
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    for (label, path) in [
        ("thr_hip walk_single_support", models.join("thr_hip.hil")),
        ("thr_hip + 21 muscles", augmented(21)),
    ] {
        let prepared = prepare(&path, Some("walk_single_support"), &[])
            .unwrap_or_else(|f| panic!("{}", f.message));
        let Job::Inverse(run) = &prepared.job else {
            panic!("an inverse scenario")
        };
        bench(label, &prepared.compiled, run, rounds);
    }
}
