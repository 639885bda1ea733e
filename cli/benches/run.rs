//! Benchmark of the run loop, in one run:
//! - step compute time (evaluation, q̈, integration, loop projection) per
//!   shipped model and integrator: median, p99, max;
//! - the effect of recording on the step at 1 kHz with 100-field records:
//!   step p99 with and without the recorder (target: < 5 % more);
//! - peak resident memory of `hilc run` per shipped model, and for a run
//!   100× longer (target: < 64 MB, flat over run length).
//!
//! `cargo bench -p hilc --bench run`; `HILC_BENCH_QUICK=1` for a short run.

use hilc_cli::load_model;
use hilc_compiler::CompiledModel;
use hilc_runtime::forward::Evaluator;
use hilc_runtime::integrate::{Integrator, Simulation};
use hilc_runtime::record::{RecorderConfig, Topic, TopicId, start};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn quantiles(mut ns: Vec<f64>) -> (f64, f64, f64) {
    ns.sort_by(f64::total_cmp);
    let at = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize];
    (at(0.5), at(0.99), ns[ns.len() - 1])
}

fn models() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut m: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    m.sort();
    m
}

fn compiled(path: &Path) -> CompiledModel {
    let loaded = load_model(path, &[]).unwrap_or_else(|f| panic!("{}", f.message));
    hilc_compiler::compile_with(&loaded.model, &hilc_compiler::CompileOptions { force_jacobians: true }).expect("compiles")
}

/// Step times of `steps` steps, ns, optionally paced to `period` and
/// pushing a `width`-field record each step.
fn step_times(cm: &CompiledModel, integrator: Integrator, steps: usize, period: Option<Duration>, record: Option<usize>) -> Vec<f64> {
    let mut sim = Simulation::new(cm, integrator, Evaluator::Jit);
    let out = std::env::temp_dir().join(format!("hilc-bench-{}.mcap", std::process::id()));
    let mut recorder = record.map(|width| {
        let topic = Topic::new("/bench", (0..width).map(|k| (format!("v{k}"), "1".to_string())));
        start(&out, vec![topic], Vec::new(), RecorderConfig::default()).expect("recorder")
    });
    let mut values = vec![0.0; record.unwrap_or(0)];
    let mut times = Vec::with_capacity(steps);
    let start_at = Instant::now();
    for k in 0..steps {
        if let Some(p) = period {
            let due = start_at + p * k as u32;
            while Instant::now() < due {
                std::hint::spin_loop();
            }
        }
        let t = Instant::now();
        if sim.step(1e-3).is_err() {
            break;
        }
        if let Some((_, sink)) = recorder.as_mut() {
            let f = sim.state().q.len().min(values.len());
            values[..f].copy_from_slice(&sim.state().q[..f]);
            sink.push(TopicId(0), k as u64 * 1_000_000, &values);
        }
        times.push(t.elapsed().as_secs_f64() * 1e9);
    }
    if let Some((r, sink)) = recorder {
        drop(sink);
        r.finish().expect("finish");
        let _ = std::fs::remove_file(&out);
    }
    times
}

fn peak_memory_mb(model: &Path, longer: bool) -> Option<f64> {
    let dir = std::env::temp_dir().join(format!("hilc-bench-rss-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok()?;
    let mut file = model.to_path_buf();
    if longer {
        // The same model running 100× longer.
        let text = std::fs::read_to_string(model).ok()?;
        let text = text.replace("forward for 10 s;", "forward for 1000 s;").replace("forward for 2 s;", "forward for 200 s;");
        file = model.parent()?.join(format!(".bench-long-{}.hil", std::process::id()));
        std::fs::write(&file, text).ok()?;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(["run", &file.to_string_lossy(), "--out", &dir.join("run.mcap").to_string_lossy()])
        .output()
        .ok()?;
    if longer {
        let _ = std::fs::remove_file(&file);
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("peak resident memory:"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

fn main() {
    let quick = std::env::var_os("HILC_BENCH_QUICK").is_some();
    let steps = if quick { 2_000 } else { 20_000 };
    println!("== step compute time per model and integrator ({steps} steps, 1 ms step)");
    for path in models() {
        let cm = compiled(&path);
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        for integrator in [Integrator::Euler, Integrator::SemiImplicitEuler, Integrator::Rk4, Integrator::LinearImplicitEuler] {
            let (median, p99, max) = quantiles(step_times(&cm, integrator, steps, None, None));
            println!(
                "{name:<22} {:<20} median {:>8.2} µs  p99 {:>8.2} µs  max {:>8.2} µs",
                integrator.name(),
                median * 1e-3,
                p99 * 1e-3,
                max * 1e-3
            );
        }
    }

    let paced = if quick { 1_000 } else { 5_000 };
    println!(
        "== recording at 1 kHz, 100-field records, leg_loop with explicit Euler ({paced} paced steps each, alternating blocks of 250)"
    );
    let leg = compiled(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/leg_loop.hil"));
    let period = Some(Duration::from_millis(1));
    // Alternate short blocks of both conditions so that a change in the
    // machine's load during the run affects both alike.
    let (mut without, mut with) = (Vec::new(), Vec::new());
    for _ in 0..paced / 250 {
        without.extend(step_times(&leg, Integrator::Euler, 250, period, None));
        with.extend(step_times(&leg, Integrator::Euler, 250, period, Some(100)));
    }
    let (m0, p0, x0) = quantiles(without);
    let (m1, p1, x1) = quantiles(with);
    println!("without recording   median {:>7.2} µs  p99 {:>7.2} µs  max {:>8.2} µs", m0 * 1e-3, p0 * 1e-3, x0 * 1e-3);
    println!("with recording      median {:>7.2} µs  p99 {:>7.2} µs  max {:>8.2} µs", m1 * 1e-3, p1 * 1e-3, x1 * 1e-3);
    println!("p99 with / without: {:.3} (target < 1.05)", p1 / p0);

    println!("== peak resident memory of `hilc run` (target < 64 MB, flat over run length)");
    for path in models() {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let short = peak_memory_mb(&path, false);
        let long = if quick { None } else { peak_memory_mb(&path, true) };
        let show = |v: Option<f64>| v.map_or("n/a".to_string(), |m| format!("{m:.1} MB"));
        println!("{name:<22} scenario as written {:>10}   100× longer {:>10}", show(short), show(long));
    }
}
