//! The compiled dynamics of random trees against the textbook oracle.
//!
//! Each seed draws a random tree (revolute and prismatic motions about
//! arbitrary axes, fixed placements and orientations, fixed and measured
//! amounts), writes it as `.hil`, checks and compiles it, and compares at
//! random states: r_i, S_i, J_Ti, J_Ri (frame composition and geometric
//! Jacobians), M (CRBA), τc and τg (RNEA), each relative to its own size:
//! `‖a − b‖ ≤ 1e-10 ‖b‖` (Euclidean norm of the vector, Frobenius norm of
//! the matrix). τc alone gets a round-off floor besides: it is a sum of
//! terms of size ~‖M‖ ‖q̇‖² that cancel exactly on some trees (τc ≡ 0 with
//! a single coordinate), where both sides hold nothing but round-off.
//! Across the seeds, every feature the trees are drawn with must occur:
//! revolute and prismatic motions, measured coordinates, fixed amounts,
//! arbitrary axes, branching trees.

use hilc_compiler::{CompiledModel, Data, Engine, compile};
use hilc_lang::check::{CheckOptions, check_text};
use hilc_lang::model::BodyId;
use hilc_tests::reference::{self, RefTree, TreeOptions};
use hilc_tests::rng::Rng;
use std::time::{Duration, Instant};

const SEEDS: u64 = 100;
const STATES: usize = 3;
const TOL: f64 = 1e-10;

/// The largest `‖a − b‖ / ‖b‖` seen per quantity, for the report.
#[derive(Default)]
struct Worst(Vec<(&'static str, f64)>);

impl Worst {
    /// `‖got − expected‖ ≤ TOL · ‖expected‖ + floor`, noting the ratio
    /// under `what` (where the reference is above the floor).
    #[track_caller]
    fn check(
        &mut self,
        what: &'static str,
        detail: &str,
        seed: u64,
        got: &[f64],
        expected: &[f64],
        floor: f64,
    ) {
        assert_eq!(
            got.len(),
            expected.len(),
            "seed {seed}: {what}{detail}: lengths differ"
        );
        let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
        let scale = norm(&mut expected.iter().copied());
        let difference = norm(&mut got.iter().zip(expected).map(|(a, b)| a - b));
        assert!(
            difference <= TOL * scale + floor,
            "seed {seed}: {what}{detail}: ‖difference‖ {difference:e} against ‖reference‖ {scale:e} (floor {floor:e})\n  compiled  {got:?}\n  reference {expected:?}"
        );
        let ratio = if scale > floor {
            difference / scale
        } else {
            0.0
        };
        match self.0.iter_mut().find(|(w, _)| *w == what) {
            Some((_, worst)) => *worst = worst.max(ratio),
            None => self.0.push((what, ratio)),
        }
    }
}

/// How many of the random trees have each feature they are drawn with.
#[derive(Debug, Default)]
struct Features {
    revolute: u32,
    prismatic: u32,
    measured: u32,
    fixed: u32,
    arbitrary_axis: u32,
    branching: u32,
}

impl Features {
    fn count(&mut self, tree: &RefTree) {
        use reference::{Amount, MotionKind};
        let motions = || tree.bodies.iter().flat_map(|b| &b.motions);
        let any = |p: &dyn Fn(&reference::Motion) -> bool| u32::from(motions().any(p));
        self.revolute +=
            any(&|m| m.kind == MotionKind::Rotate && matches!(m.amount, Amount::Free(_)));
        self.prismatic +=
            any(&|m| m.kind == MotionKind::Translate && matches!(m.amount, Amount::Free(_)));
        self.measured += any(&|m| matches!(m.amount, Amount::Measured(_)));
        self.fixed += any(&|m| matches!(m.amount, Amount::Fixed(_)));
        let unit_axes = [
            nalgebra::Vector3::x(),
            nalgebra::Vector3::y(),
            nalgebra::Vector3::z(),
        ];
        self.arbitrary_axis += any(&|m| !unit_axes.contains(&m.axis));
        // Some body (or ground) carries two or more children.
        let parents: Vec<Option<usize>> = tree.bodies.iter().map(|b| b.parent).collect();
        self.branching += u32::from(
            parents
                .iter()
                .any(|p| parents.iter().filter(|q| *q == p).count() >= 2),
        );
    }
}

/// A row-major copy of an nalgebra matrix.
fn row_major(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|r| (0..m.ncols()).map(move |c| m[(r, c)]))
        .collect()
}

fn compile_tree(tree: &RefTree, seed: u64) -> CompiledModel {
    let text = reference::to_hil(tree, &format!("tree{seed}"));
    let (_, out) = check_text(&format!("tree{seed}.hil"), &text, &CheckOptions::default());
    let Some(model) = out.model else {
        panic!(
            "seed {seed}: the random tree does not check:\n{:#?}\n{text}",
            out.diagnostics
        );
    };
    compile(&model).unwrap_or_else(|e| panic!("seed {seed}: compile failed: {e}\n{text}"))
}

/// q, q̇, z̄ at random, and their position in the compiled model's order
/// (the names are `q{k}` and `z{k}`, k the reference's index).
fn set_state(cm: &CompiledModel, data: &mut Data, q: &[f64], qd: &[f64], z: &[f64]) {
    let index = |name: &str| {
        name[1..]
            .parse::<usize>()
            .expect("coordinate names are q{k} / z{k}")
    };
    let names = cm.names();
    let q_c: Vec<f64> = names.free_coords.iter().map(|n| q[index(n)]).collect();
    let qd_c: Vec<f64> = names.free_coords.iter().map(|n| qd[index(n)]).collect();
    let z_c: Vec<f64> = names.measured_coords.iter().map(|n| z[index(n)]).collect();
    data.set_q(&q_c);
    data.set_qd(&qd_c);
    data.set_z(&z_c);
}

#[test]
fn random_trees_match_the_recursive_reference() {
    let opts = TreeOptions::default();
    let mut compile_time = Duration::ZERO;
    let (mut derive, mut jit) = (Duration::ZERO, Duration::ZERO);
    let mut slowest = (Duration::ZERO, 0);
    let mut max_f = 0;
    let mut worst = Worst::default();
    let mut features = Features::default();
    for seed in 0..SEEDS {
        let tree = reference::random_tree(seed, &opts);
        features.count(&tree);
        let start = Instant::now();
        let cm = compile_tree(&tree, seed);
        let took = start.elapsed();
        compile_time += took;
        derive += cm.stats().derive_time + cm.stats().schedule_time;
        jit += cm.stats().jit_time;
        if took > slowest.0 {
            slowest = (took, seed);
        }
        let f = tree.n_free;
        max_f = max_f.max(f);
        assert_eq!(cm.free_count(), f, "seed {seed}");
        // The compiled coordinate order must be the reference's (order of
        // appearance) for the matrices to compare without permutation.
        for (k, name) in cm.names().free_coords.iter().enumerate() {
            assert_eq!(name, &reference::free_name(k), "seed {seed}");
        }
        for (k, name) in cm.names().measured_coords.iter().enumerate() {
            assert_eq!(name, &reference::measured_name(k), "seed {seed}");
        }
        let mut rng = Rng::new(seed ^ 0x5eed);
        let mut data = cm.new_data();
        for _ in 0..STATES {
            let q: Vec<f64> = (0..f)
                .map(|_| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI))
                .collect();
            let qd: Vec<f64> = (0..f).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let z: Vec<f64> = (0..tree.n_measured)
                .map(|_| rng.uniform(-0.1, 0.1))
                .collect();
            set_state(&cm, &mut data, &q, &qd, &z);
            cm.run(&mut data, Engine::Jit);

            let frames = reference::body_frames(&tree, &q, &z);
            let jacobians = reference::jacobians(&tree, &q, &z);
            for (i, body) in tree.bodies.iter().enumerate() {
                let b = cm.body(&data, BodyId(i as u32));
                let (rot, origin) = frames[i];
                let r = rot * body.com + origin;
                let at = format!("[{}]", body.name);
                worst.check("r", &at, seed, b.com_position, r.as_slice(), 0.0);
                let rot_rm: Vec<f64> = (0..3)
                    .flat_map(|r| (0..3).map(move |c| rot[(r, c)]))
                    .collect();
                worst.check("R", &at, seed, b.rotation, &rot_rm, 0.0);
                let (jt, jr) = &jacobians[i];
                worst.check(
                    "J_T",
                    &at,
                    seed,
                    b.translational_jacobian,
                    &row_major(jt),
                    0.0,
                );
                worst.check("J_R", &at, seed, b.rotational_jacobian, &row_major(jr), 0.0);
            }
            let m = reference::crba(&tree, &q, &z);
            worst.check("M", "", seed, cm.mass_matrix(&data), &row_major(&m), 0.0);
            let tc = reference::tau_c(&tree, &q, &qd, &z);
            // Where the Coriolis and centrifugal terms cancel, both sides are
            // round-off of their size ‖M‖ ‖q̇‖² (the difference measured up
            // to 3.5e-16 of it). A τc that does not vanish is at least
            // 3e-5 of that size on these trees, so the floor stays below
            // 1e-10 ‖τc‖ (6e-11 at that smallest, 1e-13 typically).
            let terms = m.norm() * qd.iter().map(|v| v * v).sum::<f64>();
            worst.check(
                "tau_c",
                "",
                seed,
                cm.tau_c(&data),
                tc.as_slice(),
                2e-15 * terms,
            );
            let tg = reference::tau_g(&tree, &q, &z);
            worst.check("tau_g", "", seed, cm.tau_g(&data), tg.as_slice(), 0.0);
        }
    }
    eprintln!(
        "largest ‖compiled − reference‖ / ‖reference‖: {}",
        worst
            .0
            .iter()
            .map(|(w, r)| format!("{w} {r:.2e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!("trees with each feature, of {SEEDS}: {features:?}");
    let Features {
        revolute,
        prismatic,
        measured,
        fixed,
        arbitrary_axis,
        branching,
    } = features;
    for (what, n) in [
        ("revolute motions", revolute),
        ("prismatic motions", prismatic),
        ("measured coordinates", measured),
        ("fixed amounts", fixed),
        ("arbitrary axes", arbitrary_axis),
        ("branching", branching),
    ] {
        assert!(n >= 10, "only {n} of {SEEDS} trees have {what}");
    }
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    eprintln!(
        "{SEEDS} random trees (f up to {max_f}): check + compile {:.0} ms in total ({:.0} ms derivation and \
         scheduling, {:.0} ms code generation), {:.1} ms on average, slowest {:.1} ms (seed {})",
        ms(compile_time),
        ms(derive),
        ms(jit),
        ms(compile_time) / SEEDS as f64,
        ms(slowest.0),
        slowest.1
    );
}
