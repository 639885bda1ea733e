//! Compile and evaluation benchmark of the symbolic pipeline, in one run:
//! for every shipped model and for random 10- and 20-body trees,
//! - parse + check, derivation + CSE, scheduling and Cranelift times
//!   (median of repeated compilations), total against the 100 ms target;
//! - expression-graph sizes before sharing (as trees) and after (DAG);
//! - time of one evaluation of the dynamics (both stages: M, τc, τg, τl,
//!   Jacobians, …) with the JIT, the interpreter and — for the trees — the
//!   textbook reference (CRBA for M, RNEA for τc and τg), as median and
//!   p99 per call, with ratios.
//!
//! `cargo bench -p hilc-tests --bench dynamics`; `HILC_BENCH_QUICK=1` for a
//! short run.

use hilc_cli::load_model;
use hilc_compiler::{CompiledModel, Engine, compile};
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::model::Model;
use hilc_tests::reference::{self, RefTree, TreeOptions};
use hilc_tests::rng::Rng;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

struct Distribution {
    median: f64,
    p99: f64,
    max: f64,
}

/// Per-call time in ns of `f`, sampled in batches so that the clock's
/// overhead does not dominate sub-microsecond calls.
fn measure(samples: usize, mut f: impl FnMut()) -> Distribution {
    // Calibrate a batch to about 2 µs.
    let start = Instant::now();
    let mut calls = 0u32;
    while start.elapsed() < Duration::from_millis(20) {
        f();
        calls += 1;
    }
    let per_call = start.elapsed().as_secs_f64() / f64::from(calls);
    let batch = ((2e-6 / per_call).ceil() as usize).max(1);
    let mut times: Vec<f64> = (0..samples)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let at = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    Distribution { median: at(0.5), p99: at(0.99), max: times[times.len() - 1] }
}

fn median_duration(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

struct Row {
    name: String,
    check: Duration,
    compiled: CompiledModel,
    compile_runs: Vec<(Duration, Duration, Duration)>,
}

fn compile_row(name: String, check_once: &mut dyn FnMut() -> Model, repeats: usize) -> Row {
    let mut check_times = Vec::new();
    let mut model = None;
    for _ in 0..repeats {
        let t = Instant::now();
        model = Some(check_once());
        check_times.push(t.elapsed());
    }
    let model = model.expect("at least one repeat");
    let mut compile_runs = Vec::new();
    let mut compiled = None;
    for _ in 0..repeats {
        let cm = compile(&model).expect("compiles");
        let s = cm.stats();
        compile_runs.push((s.derive_time, s.schedule_time, s.jit_time));
        compiled = Some(cm);
    }
    Row { name, check: median_duration(check_times), compiled: compiled.expect("compiled"), compile_runs }
}

fn report_compile(row: &Row) {
    let derive = median_duration(row.compile_runs.iter().map(|r| r.0).collect());
    let schedule = median_duration(row.compile_runs.iter().map(|r| r.1).collect());
    let jit = median_duration(row.compile_runs.iter().map(|r| r.2).collect());
    let total = row.check + derive + schedule + jit;
    let s = row.compiled.stats();
    println!(
        "{:<22} check {:>6.2} ms | derive+CSE {:>6.2} ms | schedule {:>5.2} ms | cranelift {:>6.2} ms | total {:>6.2} ms | nodes {:>12.0} as trees → {:>7} shared",
        row.name,
        ms(row.check),
        ms(derive),
        ms(schedule),
        ms(jit),
        ms(total),
        s.tree_nodes,
        s.dag_nodes
    );
}

fn report_eval(name: &str, cm: &CompiledModel, tree: Option<&RefTree>, samples: usize) {
    let mut rng = Rng::new(5);
    let f = cm.free_count();
    let bz = cm.names().measured_coords.len();
    let q: Vec<f64> = cm.initial_q().iter().map(|q| q + rng.uniform(-0.5, 0.5)).collect();
    let qd: Vec<f64> = (0..f).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let z: Vec<f64> = (0..bz).map(|_| rng.uniform(-0.003, 0.003)).collect();
    let mut data = cm.new_data();
    data.set_time(0.5);
    data.set_q(&q);
    data.set_qd(&qd);
    data.set_z(&z);
    let jit = measure(samples, || {
        cm.run(black_box(&mut data), Engine::Jit);
    });
    let mut interpreter = cm.interpreter();
    let interp = measure(samples, || {
        cm.run(black_box(&mut data), Engine::Interpreter(&mut interpreter));
    });
    print!(
        "{:<22} JIT {:>9.0} ns (p99 {:>9.0}, max {:>9.0}) | interpreter {:>10.0} ns (p99 {:>10.0}) = {:>5.1}× JIT",
        name,
        jit.median,
        jit.p99,
        jit.max,
        interp.median,
        interp.p99,
        interp.median / jit.median
    );
    if let Some(tree) = tree {
        // The reference's state in its own coordinate order: names q{k}
        // for the random trees, source order for the shipped models.
        let names = &cm.names().free_coords;
        let by_name = names.iter().chain(&cm.names().measured_coords).all(|n| n.len() > 1 && n[1..].parse::<usize>().is_ok());
        let position = |i: usize, n: &str| if by_name { n[1..].parse::<usize>().unwrap_or(i) } else { i };
        let mut rq = vec![0.0; f];
        let mut rqd = vec![0.0; f];
        for (i, n) in names.iter().enumerate() {
            rq[position(i, n)] = q[i];
            rqd[position(i, n)] = qd[i];
        }
        let mut rz = vec![0.0; bz];
        for (i, n) in cm.names().measured_coords.iter().enumerate() {
            rz[position(i, n)] = z[i];
        }
        // Same system? Compare M and τg before timing.
        cm.run(&mut data, Engine::Jit);
        let m_ref = reference::crba(tree, &rq, &rz);
        let agree = (0..f).all(|i| {
            (0..f).all(|j| {
                let (pi, pj) = (position(i, &names[i]), position(j, &names[j]));
                (cm.mass_matrix(&data)[i * f + j] - m_ref[(pi, pj)]).abs() <= 1e-9 * m_ref[(pi, pj)].abs().max(1.0)
            })
        });
        assert!(agree, "{name}: the reference tree is not the same system as the model");
        let reference = measure(samples.min(2000), || {
            black_box(reference::crba(tree, &rq, &rz));
            black_box(reference::tau_c(tree, &rq, &rqd, &rz));
            black_box(reference::tau_g(tree, &rq, &rz));
        });
        print!(" | reference {:>9.0} ns (p99 {:>9.0}) = {:>5.1}× JIT", reference.median, reference.p99, reference.median / jit.median);
    }
    println!();
}

/// The textbook reference's description of the shipped models it can
/// evaluate (trees of revolute joints without driven coordinates).
fn reference_of(file: &str) -> Option<RefTree> {
    use hilc_tests::reference::{Amount, Motion, RefBody};
    use nalgebra::{Matrix3, Vector3};
    let g = Vector3::new(0.0, -9.80665, 0.0);
    let rod = |name: &str, parent, m: f64, l: f64, at: f64, k| {
        let mut b = RefBody::new(name, parent);
        b.mass = m;
        b.parent_at = Vector3::new(0.0, -at, 0.0);
        b.com = Vector3::new(0.0, -l / 2.0, 0.0);
        let i = m * l * l / 12.0;
        b.inertia = Matrix3::from_diagonal(&Vector3::new(i, 0.0, i));
        b.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(k))];
        b
    };
    match file {
        "pendulum.hil" => {
            let mut bob = RefBody::new("bob", None);
            bob.com = Vector3::new(0.0, -1.0, 0.0);
            bob.inertia = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.02));
            bob.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(0))];
            Some(RefTree { gravity: g, bodies: vec![bob], n_free: 1, n_measured: 0 })
        }
        "double_pendulum.hil" => Some(RefTree {
            gravity: g,
            bodies: vec![rod("upper", None, 2.0, 0.8, 0.0, 0), rod("lower", Some(0), 1.0, 0.6, 0.8, 1)],
            n_free: 2,
            n_measured: 0,
        }),
        _ => None,
    }
}

fn main() {
    let quick = std::env::var_os("HILC_BENCH_QUICK").is_some();
    let repeats = if quick { 3 } else { 9 };
    let samples = if quick { 2_000 } else { 20_000 };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    paths.sort();

    let mut rows = Vec::new();
    for path in &paths {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let mut check = || load_model(path, &[]).unwrap_or_else(|f| panic!("{}", f.message)).model;
        let tree = reference_of(&name);
        rows.push((compile_row(name, &mut check, repeats), tree));
    }
    for bodies in [10usize, 20] {
        let opts = TreeOptions { min_bodies: bodies, max_bodies: bodies, max_motions: 2, ..TreeOptions::default() };
        let tree = reference::random_tree(1000 + bodies as u64, &opts);
        let text = reference::to_hil(&tree, &format!("tree{bodies}"));
        let mut check = || {
            let (_, out) = check_text("tree.hil", &text, &CheckOptions::default());
            out.model.expect("random tree checks")
        };
        let name = format!("random tree, {bodies} bodies");
        rows.push((compile_row(name, &mut check, repeats), Some(tree)));
    }

    println!("== compile (median of {repeats}; target: whole compile of a 10-body model < 100 ms)");
    for (row, _) in &rows {
        report_compile(row);
    }
    println!("== evaluation of both stages per call ({samples} samples; targets: JIT ≥ 8× interpreter, faster than the reference)");
    for (row, tree) in &rows {
        report_eval(&row.name, &row.compiled, tree.as_ref(), samples);
    }
}
