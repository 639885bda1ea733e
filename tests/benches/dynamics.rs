//! Compile and evaluation benchmark of the symbolic pipeline, in one run:
//! for every shipped model and for random 10- and 20-body trees,
//! - parse + check, derivation + CSE, scheduling and Cranelift times
//!   (median of repeated compilations), total against the 100 ms target;
//! - expression-graph sizes before sharing (as trees) and after (DAG);
//! - time of one evaluation of the dynamics (both stages: M, τc, τg, τl,
//!   Jacobians, …) with the JIT and the interpreter, and the textbook
//!   reference (CRBA for M, RNEA for τc and τg, `tests/src/reference.rs`) on
//!   the same state, as median and p99 per call, with ratios;
//! - a check line per row: each target met or not met (nothing fails).
//!
//! The reference of a shipped model is built from its checked model: every
//! body, joint placement and elementary motion by a free or measured
//! coordinate or by a constant. It evaluates the tree's M, τc and τg only —
//! for a model with loops, muscles, ligaments or contacts the row says what
//! is not compared — and before timing the bench prints how closely the
//! compiled M, τc and τg agree with it. A model with a motion the reference
//! cannot express (a driven coordinate, a `by` amount of coordinates or
//! time) gets no reference column, and the row says why.
//!
//! `cargo bench -p hilc-tests --bench dynamics`; `HILC_BENCH_QUICK=1` for a
//! short run.

use hilc_compiler::{CompiledModel, Engine, compile};
use hilc_driver::{LoadedModel, load_model};
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::eval::eval;
use hilc_lang::model::{self, CoordKind, ExprId, FrameRef, Model, Value};
use hilc_tests::reference::{self, Amount, Motion, RefBody, RefTree, TreeOptions};
use hilc_tests::rng::Rng;
use nalgebra::{Matrix3, Vector3};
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
    Distribution {
        median: at(0.5),
        p99: at(0.99),
        max: times[times.len() - 1],
    }
}

fn median_duration(mut d: Vec<Duration>) -> Duration {
    d.sort();
    d[d.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The textbook reference of a row: the tree, and the names of its free
/// and measured coordinates in its own order (the compiled order may
/// differ).
struct Reference {
    tree: RefTree,
    free: Vec<String>,
    measured: Vec<String>,
    /// What the comparison covers, for the report.
    covers: String,
}

struct Row {
    name: String,
    bodies: usize,
    check: Duration,
    compiled: CompiledModel,
    compile_runs: Vec<(Duration, Duration, Duration)>,
    /// The reference, or why there is none.
    reference: Result<Reference, String>,
}

/// What the final check line needs of a row.
struct Outcome {
    total_ms: f64,
    jit_over_interpreter: f64,
    /// Reference time / JIT time, when there is a reference.
    reference_over_jit: Option<f64>,
}

fn compile_row(
    name: String,
    check_once: &mut dyn FnMut() -> Model,
    repeats: usize,
    reference: Result<Reference, String>,
) -> Row {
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
    Row {
        name,
        bodies: model.bodies.len(),
        check: median_duration(check_times),
        compiled: compiled.expect("compiled"),
        compile_runs,
        reference,
    }
}

/// Prints the compile line of `row`; returns the whole compile time, ms.
fn report_compile(row: &Row) -> f64 {
    let derive = median_duration(row.compile_runs.iter().map(|r| r.0).collect());
    let schedule = median_duration(row.compile_runs.iter().map(|r| r.1).collect());
    let jit = median_duration(row.compile_runs.iter().map(|r| r.2).collect());
    let total = row.check + derive + schedule + jit;
    let s = row.compiled.stats();
    println!(
        "{:<28} {:>3} bodies | check {:>6.2} ms | derive+CSE {:>6.2} ms | schedule {:>5.2} ms | cranelift {:>6.2} ms | total {:>6.2} ms | nodes {:>10} as trees → {:>7} shared",
        row.name,
        row.bodies,
        ms(row.check),
        ms(derive),
        ms(schedule),
        ms(jit),
        ms(total),
        if s.tree_nodes < 1e10 {
            format!("{:.0}", s.tree_nodes)
        } else {
            format!("{:.3e}", s.tree_nodes)
        },
        s.dag_nodes
    );
    ms(total)
}

/// ‖a − b‖∞ / ‖b‖∞ (absolute when b is zero).
fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let scale = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    if scale > 0.0 { diff / scale } else { diff }
}

/// Prints the evaluation line of `row`; returns (JIT / interpreter speed-up,
/// reference time / JIT time).
fn report_eval(row: &Row, samples: usize) -> (f64, Option<f64>) {
    let cm = &row.compiled;
    let mut rng = Rng::new(5);
    let f = cm.free_count();
    let bz = cm.names().measured_coords.len();
    let q: Vec<f64> = cm
        .initial_q()
        .iter()
        .map(|q| q + rng.uniform(-0.5, 0.5))
        .collect();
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
        "{:<28} JIT {:>9.0} ns (p99 {:>9.0}, max {:>9.0}) | interpreter {:>10.0} ns (p99 {:>10.0}) = {:>5.1}× JIT",
        row.name,
        jit.median,
        jit.p99,
        jit.max,
        interp.median,
        interp.p99,
        interp.median / jit.median
    );
    let speedup = interp.median / jit.median;
    let r = match &row.reference {
        Err(why) => {
            println!(" | no reference: {why}");
            return (speedup, None);
        }
        Ok(r) => r,
    };
    // The state in the reference's coordinate order.
    let names = cm.names();
    let free_at: Vec<usize> = names
        .free_coords
        .iter()
        .map(|n| {
            r.free
                .iter()
                .position(|m| m == n)
                .expect("the reference has every free coordinate")
        })
        .collect();
    let mut rq = vec![0.0; f];
    let mut rqd = vec![0.0; f];
    for (i, &k) in free_at.iter().enumerate() {
        rq[k] = q[i];
        rqd[k] = qd[i];
    }
    let mut rz = vec![0.0; bz];
    for (i, n) in names.measured_coords.iter().enumerate() {
        rz[r.measured
            .iter()
            .position(|m| m == n)
            .expect("the reference has every measured coordinate")] = z[i];
    }
    // Same system? The compiled M, τc, τg against the reference's, in the
    // compiled order.
    cm.run(&mut data, Engine::Jit);
    let m_ref = reference::crba(&r.tree, &rq, &rz);
    let c_ref = reference::tau_c(&r.tree, &rq, &rqd, &rz);
    let g_ref = reference::tau_g(&r.tree, &rq, &rz);
    let m_ref: Vec<f64> = (0..f * f)
        .map(|ij| m_ref[(free_at[ij / f], free_at[ij % f])])
        .collect();
    let c_ref: Vec<f64> = free_at.iter().map(|&k| c_ref[k]).collect();
    let g_ref: Vec<f64> = free_at.iter().map(|&k| g_ref[k]).collect();
    let errors = [
        ("M", relative_error(cm.mass_matrix(&data), &m_ref)),
        ("τc", relative_error(cm.tau_c(&data), &c_ref)),
        ("τg", relative_error(cm.tau_g(&data), &g_ref)),
    ];
    let worst = errors.iter().map(|e| e.1).fold(0.0, f64::max);
    let agreement = if worst <= 1e-9 {
        format!("agree to {worst:.1e}")
    } else {
        format!(
            "DIFFER: {}",
            errors
                .iter()
                .map(|(n, e)| format!("{n} {e:.1e}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let timed = measure(samples.min(2000), || {
        black_box(reference::crba(&r.tree, &rq, &rz));
        black_box(reference::tau_c(&r.tree, &rq, &rqd, &rz));
        black_box(reference::tau_g(&r.tree, &rq, &rz));
    });
    println!(
        " | reference {:>9.0} ns (p99 {:>9.0}) = {:>5.1}× JIT | {}: {agreement}",
        timed.median,
        timed.p99,
        timed.median / jit.median,
        r.covers
    );
    (speedup, Some(timed.median / jit.median))
}

// ------------------------------------------------- the reference of a model

/// `R = Rx(a)·Ry(b)·Rz(c)` solved for the body-fixed XYZ angles the
/// reference takes, or `None` if `m` (row-major) is not such a rotation.
fn xyz_angles(m: &[f64; 9]) -> Option<Vector3<f64>> {
    let r = Matrix3::from_row_slice(m);
    // R = [[cb cc, −cb sc, sb], [·, ·, −sa cb], [·, ·, ca cb]].
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    let (a, c) = if b.cos() > 1e-9 {
        ((-r[(1, 2)]).atan2(r[(2, 2)]), (-r[(0, 1)]).atan2(r[(0, 0)]))
    } else {
        // Gimbal lock: only a ± c is determined; take c = 0.
        (r[(2, 1)].atan2(r[(1, 1)]), 0.0)
    };
    let angles = Vector3::new(a, b, c);
    ((reference::xyz_rotation(angles) - r).abs().max() < 1e-12).then_some(angles)
}

/// The reference tree of a checked model: every body with its joint's
/// placements and elementary motions. Motions by a free or measured
/// coordinate or by a constant are what the reference has; the `Err` lists
/// every motion it cannot express.
fn reference_of(loaded: &LoadedModel) -> Result<Reference, String> {
    let model = &loaded.model;
    let params: Vec<Value> = model.params.iter().map(|p| p.value).collect();
    let value = |id: ExprId| eval(&model.exprs, &model.fns, &params, id).ok();
    let scalar = |id: ExprId| match value(id) {
        Some(Value::Scalar(x)) => Some(x),
        _ => None,
    };
    let vec3 = |id: ExprId| match value(id) {
        Some(Value::Vec3(v)) => Some(Vector3::from(v)),
        _ => None,
    };
    let mat3 = |id: ExprId| match value(id) {
        Some(Value::Mat3(m)) => Some(m),
        _ => None,
    };
    let free = model.free_coords();
    let measured = model.measured_coords();
    let mut why = Vec::new();
    // Motions by an expression of coordinates or time, and by a driven
    // coordinate: the reference has neither.
    let (mut by, mut driven) = (Vec::new(), Vec::new());
    let mut bodies: Vec<RefBody> = Vec::new();
    // Body id → index in the reference (joints come ordered from ground).
    let mut index = vec![None; model.bodies.len()];
    for &j in &model.joint_order {
        let joint = model.joint(j);
        let body = model.body(joint.child);
        let parent = match joint.parent {
            FrameRef::Ground => None,
            FrameRef::Body(b) => index[b.index()],
        };
        let mut rb = RefBody::new(&body.name, parent);
        let mut constant = |what: &str, v: Option<()>| {
            if v.is_none() {
                why.push(format!(
                    "joint `{}`: its {what} is not a constant",
                    joint.name
                ));
            }
        };
        let placement = (
            vec3(joint.parent_at),
            mat3(joint.parent_orient).and_then(|m| xyz_angles(&m)),
        );
        constant(
            "parent placement",
            placement.0.zip(placement.1).map(|(at, orient)| {
                rb.parent_at = at;
                rb.parent_orient = orient;
            }),
        );
        let placement = (
            vec3(joint.child_at),
            mat3(joint.child_orient).and_then(|m| xyz_angles(&m)),
        );
        constant(
            "child placement",
            placement.0.zip(placement.1).map(|(at, orient)| {
                rb.child_at = at;
                rb.child_orient = orient;
            }),
        );
        let inertia = (scalar(body.mass), vec3(body.com), mat3(body.inertia));
        constant(
            "body's mass properties",
            match inertia {
                (Some(m), Some(c), Some(i)) => {
                    rb.mass = m;
                    rb.com = c;
                    rb.inertia = Matrix3::from_row_slice(&i);
                    Some(())
                }
                _ => None,
            },
        );
        for m in &joint.motions {
            let text = loaded.sources.text(m.span).trim_end_matches(';').trim();
            let amount = match m.amount {
                model::Amount::Coord(c) => match &model.coord(c).kind {
                    CoordKind::Free { .. } => free.iter().position(|&x| x == c).map(Amount::Free),
                    CoordKind::Measured => {
                        measured.iter().position(|&x| x == c).map(Amount::Measured)
                    }
                    CoordKind::Driven { .. } => {
                        driven.push(format!("`{text}` (joint `{}`)", joint.name));
                        None
                    }
                },
                model::Amount::Fixed(e) => scalar(e).map(Amount::Fixed),
                // A `by` amount of parameters only is a constant.
                model::Amount::By(e) => match scalar(e) {
                    Some(x) => Some(Amount::Fixed(x)),
                    None => {
                        by.push(format!("`{text}` (joint `{}`)", joint.name));
                        None
                    }
                },
            };
            let Some(axis) = vec3(m.axis) else {
                why.push(format!(
                    "`{text}` (joint `{}`): the axis is not a constant",
                    joint.name
                ));
                continue;
            };
            let Some(amount) = amount else { continue };
            rb.motions.push(match m.kind {
                model::MotionKind::Rotate => Motion::rotate(axis, amount),
                model::MotionKind::Translate => Motion::translate(axis, amount),
            });
        }
        index[joint.child.index()] = Some(bodies.len());
        bodies.push(rb);
    }
    if !by.is_empty() {
        why.push(format!(
            "the reference moves by one coordinate or a constant; {} {} by an expression of coordinates or time",
            by.join(", "),
            if by.len() == 1 { "moves" } else { "move" }
        ));
    }
    if !driven.is_empty() {
        why.push(format!(
            "the reference has no rheonomic motions; {} {} driven",
            driven.join(", "),
            if driven.len() == 1 { "is" } else { "are" }
        ));
    }
    let Some(gravity) = vec3(model.gravity) else {
        return Err("gravity is not a constant".into());
    };
    if !why.is_empty() {
        return Err(why.join("; "));
    }
    let mut not_compared = Vec::new();
    let count = |n: usize, one: &str, many: &str| match n {
        0 => None,
        1 => Some(format!("1 {one}")),
        n => Some(format!("{n} {many}")),
    };
    not_compared.extend(count(model.loops.len(), "loop", "loops"));
    not_compared.extend(count(model.muscles.len(), "muscle", "muscles"));
    not_compared.extend(count(model.ligaments.len(), "ligament", "ligaments"));
    not_compared.extend(count(model.contacts.len(), "contact", "contacts"));
    let covers = if not_compared.is_empty() {
        "M, τc, τg (the whole model)".to_string()
    } else {
        format!(
            "M, τc, τg of the tree (not compared: {})",
            not_compared.join(", ")
        )
    };
    Ok(Reference {
        tree: RefTree {
            gravity,
            bodies,
            n_free: free.len(),
            n_measured: measured.len(),
        },
        free: free.iter().map(|&c| model.coord(c).name.clone()).collect(),
        measured: measured
            .iter()
            .map(|&c| model.coord(c).name.clone())
            .collect(),
        covers,
    })
}

fn verdict(met: bool) -> &'static str {
    if met { "met" } else { "not met" }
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
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let load = || load_model(path, &[]).unwrap_or_else(|f| panic!("{}", f.message));
        let reference = reference_of(&load());
        let mut check = || load().model;
        rows.push(compile_row(name, &mut check, repeats, reference));
    }
    for bodies in [10usize, 20] {
        let opts = TreeOptions {
            min_bodies: bodies,
            max_bodies: bodies,
            max_motions: 2,
            ..TreeOptions::default()
        };
        let tree = reference::random_tree(1000 + bodies as u64, &opts);
        let text = reference::to_hil(&tree, &format!("tree{bodies}"));
        let mut check = || {
            let (_, out) = check_text("tree.hil", &text, &CheckOptions::default());
            out.model.expect("random tree checks")
        };
        let reference = Reference {
            free: (0..tree.n_free).map(reference::free_name).collect(),
            measured: (0..tree.n_measured).map(reference::measured_name).collect(),
            covers: "M, τc, τg (the whole model)".to_string(),
            tree,
        };
        rows.push(compile_row(
            format!("random tree, {bodies} bodies"),
            &mut check,
            repeats,
            Ok(reference),
        ));
    }

    println!("== compile (median of {repeats}; target: whole compile of a 10-body model < 100 ms)");
    let totals: Vec<f64> = rows.iter().map(report_compile).collect();
    println!(
        "== evaluation of both stages per call ({samples} samples; targets: JIT ≥ 8× interpreter, faster than the reference; the reference computes only M, τc, τg, the JIT both stages)"
    );
    let outcomes: Vec<Outcome> = rows
        .iter()
        .zip(&totals)
        .map(|(row, &total_ms)| {
            let (jit_over_interpreter, reference_over_jit) = report_eval(row, samples);
            Outcome {
                total_ms,
                jit_over_interpreter,
                reference_over_jit,
            }
        })
        .collect();

    println!(
        "== targets (reported, not enforced; the 100 ms target is stated for a 10-body model)"
    );
    for (row, o) in rows.iter().zip(&outcomes) {
        println!(
            "{:<28} compile {:>7.2} ms < 100 ms: {:<7} | JIT {:>6.1}× interpreter ≥ 8×: {:<7} | JIT faster than the reference: {}",
            row.name,
            o.total_ms,
            verdict(o.total_ms < 100.0),
            o.jit_over_interpreter,
            verdict(o.jit_over_interpreter >= 8.0),
            match o.reference_over_jit {
                Some(r) => format!("{} ({r:.1}×)", verdict(r > 1.0)),
                None => "no reference".to_string(),
            }
        );
    }
}
