//! Static optimisation against independent references: stage 1 against the
//! SVD pseudo-inverse of nalgebra, stage 2's real-time solver against the
//! closed-form minimum-norm solution (bounds inactive), against Clarabel
//! (bounds active, cold and along slowly drifting motions, infeasible steps
//! with reserves) and against hand-solved one- and two-muscle cases.
//!
//! `HILC_QP_CASES=<n>` sets the number of random stage-2 problems (default
//! 1000; as many again are solved along drifting sequences).

use hilc_runtime::optimize::{
    ActiveSetSettings, ActiveSetSolver, ClarabelReference, LoopRedundancy, MuscleModel,
    MuscleSolution, MuscleStatus, kkt_residual,
};
use hilc_tests::rng::Rng;
use nalgebra::{DMatrix, DVector};

/// Uniform integer in [lo, hi] by the modulo of a draw — how these cases
/// were always drawn. (`Rng::range` reduces otherwise, and some of the
/// reserve problems it then draws are ones the Clarabel reference does not
/// solve within its iteration limit or at all.)
fn index(rng: &mut Rng, lo: usize, hi: usize) -> usize {
    lo + (rng.next_u64() % (hi - lo + 1) as u64) as usize
}

fn cases() -> usize {
    std::env::var("HILC_QP_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000)
}

// ---------------------------------------------------------------- stage 1

/// `x = P^{-1/2} pinv(A P^{-1/2}) rhs`, A = [E Gᵀ], by SVD.
fn stage1_reference(
    g: &DMatrix<f64>,
    p_tau: &[f64],
    p_lambda: &[f64],
    rhs: &DVector<f64>,
) -> DVector<f64> {
    let (b, f) = g.shape();
    let mut a = DMatrix::zeros(f, f + b);
    for i in 0..f {
        a[(i, i)] = 1.0;
        for k in 0..b {
            a[(i, f + k)] = g[(k, i)];
        }
    }
    let p_inv_sqrt =
        DVector::from_iterator(f + b, p_tau.iter().chain(p_lambda).map(|p| 1.0 / p.sqrt()));
    let scaled = &a * DMatrix::from_diagonal(&p_inv_sqrt);
    let pinv = scaled.pseudo_inverse(1e-13).unwrap();
    DMatrix::from_diagonal(&p_inv_sqrt) * pinv * rhs
}

#[test]
fn loop_redundancy_matches_the_pseudo_inverse() {
    let mut rng = Rng::new(1);
    for case in 0..500 {
        let f = index(&mut rng, 1, 12);
        let b = index(&mut rng, 0, 6.min(f));
        let weighted = case % 2 == 1;
        let p_tau: Vec<f64> = (0..f)
            .map(|_| {
                if weighted {
                    rng.uniform(0.1, 10.0)
                } else {
                    1.0
                }
            })
            .collect();
        let p_lambda: Vec<f64> = (0..b)
            .map(|_| {
                if weighted {
                    rng.uniform(0.1, 10.0)
                } else {
                    1.0
                }
            })
            .collect();
        let mut g = DMatrix::from_fn(b, f, |_, _| rng.uniform(-2.0, 2.0));
        if case % 7 == 0 && b >= 2 {
            // rank-deficient loop Jacobian: two equal rows
            let row = g.row(0).clone_owned();
            g.set_row(1, &row);
        }
        let rhs = DVector::from_fn(f, |_, _| rng.uniform(-50.0, 50.0));
        let expected = stage1_reference(&g, &p_tau, &p_lambda, &rhs);

        let mut solver = LoopRedundancy::with_weights(&p_tau, &p_lambda).unwrap();
        let g_rows: Vec<f64> = (0..b)
            .flat_map(|k| (0..f).map(move |i| (k, i)))
            .map(|(k, i)| g[(k, i)])
            .collect();
        let (mut tau, mut lambda) = (vec![0.0; f], vec![0.0; b]);
        solver
            .solve(&g_rows, rhs.as_slice(), &mut tau, &mut lambda)
            .unwrap();
        let scale = 1.0 + rhs.amax();
        for i in 0..f {
            assert!(
                (tau[i] - expected[i]).abs() <= 1e-10 * scale,
                "case {case}: τm[{i}] {} vs {}",
                tau[i],
                expected[i]
            );
        }
        for k in 0..b {
            assert!(
                (lambda[k] - expected[f + k]).abs() <= 1e-10 * scale,
                "case {case}: λc[{k}]"
            );
        }
        // the constraint itself
        for i in 0..f {
            let lhs = tau[i] + (0..b).map(|k| g[(k, i)] * lambda[k]).sum::<f64>();
            assert!(
                (lhs - rhs[i]).abs() <= 1e-10 * scale,
                "case {case}: row {i}"
            );
        }
    }
}

#[test]
fn loop_redundancy_by_hand() {
    // τ + λ = 2, min τ² + λ²: τ = λ = 1
    let mut s = LoopRedundancy::new(1, 1);
    let (mut tau, mut lambda) = ([0.0], [0.0]);
    s.solve(&[1.0], &[2.0], &mut tau, &mut lambda).unwrap();
    assert!((tau[0] - 1.0).abs() < 1e-15 && (lambda[0] - 1.0).abs() < 1e-15);

    // τ + 3λ = 10 with Pτ = 1, Pλ = 9: τ = 10/(1 + 9/9) = 5, λ = (3/9)·5
    let mut s = LoopRedundancy::with_weights(&[1.0], &[9.0]).unwrap();
    s.solve(&[3.0], &[10.0], &mut tau, &mut lambda).unwrap();
    assert!((tau[0] - 5.0).abs() < 1e-14 && (lambda[0] - 5.0 / 3.0).abs() < 1e-14);

    // no loops: τm = rhs
    let mut s = LoopRedundancy::new(3, 0);
    let mut tau3 = [0.0; 3];
    s.solve(&[], &[1.0, -2.0, 3.0], &mut tau3, &mut []).unwrap();
    assert_eq!(tau3, [1.0, -2.0, 3.0]);

    assert!(LoopRedundancy::with_weights(&[1.0, 0.0], &[]).is_err());
    assert!(
        LoopRedundancy::new(1, 1)
            .solve(&[f64::NAN], &[1.0], &mut tau, &mut lambda)
            .is_err()
    );
}

// ---------------------------------------------------------------- stage 2

/// R = moment arms (0.5–6 cm, either sign) × maximal force (200–2500 N).
/// `sparse`: each muscle spans 1–3 neighbouring coordinates, as in a limb.
fn random_r(rng: &mut Rng, f: usize, n: usize, sparse: bool) -> Vec<f64> {
    let mut r = vec![0.0; f * n];
    for j in 0..n {
        let force = rng.uniform(200.0, 2500.0);
        let (first, span) = if sparse {
            let span = index(rng, 1, 3.min(f));
            (index(rng, 0, f - span), span)
        } else {
            (0, f)
        };
        for i in first..first + span {
            let arm = rng.uniform(0.005, 0.06)
                * if rng.uniform(0.0, 1.0) < 0.5 {
                    -1.0
                } else {
                    1.0
                };
            r[i * n + j] = arm * force;
        }
    }
    // every coordinate has muscles pulling both ways
    for i in 0..f {
        let row = &r[i * n..(i + 1) * n];
        if !row.iter().any(|v| *v > 0.0) || !row.iter().any(|v| *v < 0.0) {
            let j = index(rng, 0, n - 1);
            let sign = if row.iter().any(|v| *v > 0.0) {
                -1.0
            } else {
                1.0
            };
            r[i * n + j] = sign * rng.uniform(0.01, 0.05) * 1000.0;
        }
    }
    r
}

fn random_weights(rng: &mut Rng, n: usize, unit: bool) -> Vec<f64> {
    (0..n)
        .map(|_| if unit { 1.0 } else { rng.uniform(0.3, 3.0) })
        .collect()
}

/// The support point of the recruitable-torque set in direction v: `R a_v`
/// with `a_v = [Rᵀv > 0]`.
fn support_activations(r: &[f64], f: usize, n: usize, v: &[f64]) -> Vec<f64> {
    (0..n)
        .map(|j| {
            let s: f64 = (0..f).map(|i| r[i * n + j] * v[i]).sum();
            if s > 0.0 { 1.0 } else { 0.0 }
        })
        .collect()
}

fn torques_of(r: &[f64], f: usize, n: usize, a: &[f64]) -> Vec<f64> {
    (0..f)
        .map(|i| (0..n).map(|j| r[i * n + j] * a[j]).sum())
        .collect()
}

/// Feasible torques near the edge of what the muscles can give, so that
/// upper and lower bounds are active: `τ = R (α a_v + (1 − α) ã)`.
fn demanding_torques(rng: &mut Rng, r: &[f64], f: usize, n: usize) -> Vec<f64> {
    let v: Vec<f64> = (0..f).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let support = support_activations(r, f, n, &v);
    let alpha = rng.uniform(0.2, 0.97);
    let a: Vec<f64> = support
        .iter()
        .map(|s| alpha * s + (1.0 - alpha) * rng.uniform(0.0, 1.0))
        .collect();
    torques_of(r, f, n, &a)
}

fn max_diff(x: &[f64], y: &[f64]) -> f64 {
    x.iter()
        .zip(y)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
}

/// Checks the fast solution's KKT residual (recomputed here from the data,
/// not trusted from the solver) against the torque scale.
fn assert_kkt(model: &MuscleModel, r: &[f64], tau: &[f64], sol: &MuscleSolution, what: &str) {
    let k = kkt_residual(model, r, tau, sol);
    assert_eq!(
        k, sol.kkt,
        "{what}: reported KKT residual differs from a recomputation"
    );
    let scale = model.torque_scale(r, tau);
    assert!(k.primal <= 1e-9 * scale, "{what}: primal residual {k:?}");
    assert!(k.bound_violation == 0.0, "{what}: bound violation {k:?}");
    let ymax = sol
        .torque_multipliers
        .iter()
        .fold(0.0f64, |m, y| m.max(y.abs()));
    let stat_scale = 1.0 + ymax * scale + 2.0 * model.reserve_weight() * sol.reserve_norm;
    assert!(
        k.stationarity <= 1e-12 * stat_scale,
        "{what}: stationarity {k:?}"
    );
    assert!(
        k.complementarity <= 1e-12 * stat_scale,
        "{what}: complementarity {k:?}"
    );
}

/// Solves with both solvers and asserts they agree; returns (1 if they
/// differ by more than 1e-8 with the fast solver the more accurate, else 0;
/// iterations of the fast solver).
fn compare(
    fast: &mut ActiveSetSolver,
    reference: &mut ClarabelReference,
    r: &[f64],
    tau: &[f64],
    expect: MuscleStatus,
    what: &str,
) -> (usize, u32) {
    let model = fast.model().clone();
    let (f, n) = (model.coordinates(), model.muscles());
    let mut mine = MuscleSolution::new(f, n);
    let mut theirs = MuscleSolution::new(f, n);
    fast.solve(r, tau, &mut mine);
    reference.solve(r, tau, &mut theirs);
    assert_eq!(
        mine.status, expect,
        "{what}: fast solver status ({} iterations)",
        mine.iterations
    );
    assert_eq!(theirs.status, expect, "{what}: Clarabel status");
    assert_eq!(mine.infeasible, theirs.infeasible, "{what}");
    let d = max_diff(&mine.activations, &theirs.activations);
    let mut mismatch = false;
    // A solved problem has one solution, and the (polished) reference finds
    // it: the two agree to 1e-8, always.
    assert!(
        expect != MuscleStatus::Solved || d <= 1e-8,
        "{what}: activations differ by {d:e} from Clarabel's; KKT {:?} vs {:?}",
        mine.kkt,
        theirs.kkt
    );
    if d > 1e-8 {
        // With reserves (weight ~1e6 × the muscles'), the problem is so
        // ill-conditioned that Clarabel's activations can be off by more
        // than 1e-8. Such a case passes only if the fast solution is the
        // better one: objective no larger, KKT residual no larger, and still
        // within 1e-3.
        let obj = |s: &MuscleSolution| {
            s.activations
                .iter()
                .zip(model.weights())
                .map(|(a, o)| o * a * a)
                .sum::<f64>()
                + model.reserve_weight() * s.reserves.iter().map(|x| x * x).sum::<f64>()
        };
        let (mine_obj, theirs_obj) = (obj(&mine), obj(&theirs));
        assert!(
            d <= if expect == MuscleStatus::Solved {
                1e-5
            } else {
                1e-3
            } && mine_obj <= theirs_obj * (1.0 + 1e-12)
                && mine.kkt.max() <= theirs.kkt.max().max(1e-12),
            "{what}: activations differ by {d:e}; objective {mine_obj:e} vs Clarabel {theirs_obj:e}, KKT {:?} vs {:?}",
            mine.kkt,
            theirs.kkt
        );
        mismatch = true;
    }
    let scale = model.torque_scale(r, tau);
    let dr = max_diff(&mine.reserves, &theirs.reserves);
    assert!(
        dr <= if mismatch { 1e-5 } else { 1e-8 } * scale,
        "{what}: reserves differ by {dr:e} N·m"
    );
    assert_kkt(&model, r, tau, &mine, what);
    (mismatch as usize, mine.iterations)
}

#[test]
fn bounds_inactive_give_the_minimum_norm_solution() {
    let mut rng = Rng::new(2);
    for case in 0..200 {
        let f = index(&mut rng, 5, 9);
        let n = index(&mut rng, 10, 70);
        let o = random_weights(&mut rng, n, case % 3 == 0);
        let mut r = random_r(&mut rng, f, n, false);
        // make a chosen interior point a_c = O⁻¹Rᵀv/2 the minimum-norm one:
        // shift each column along v until r_jᵀv = 2 O_j a_c,j
        let v: Vec<f64> = (0..f).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let vv: f64 = v.iter().map(|x| x * x).sum();
        for j in 0..n {
            let target = 2.0 * o[j] * rng.uniform(0.1, 0.9);
            let now: f64 = (0..f).map(|i| r[i * n + j] * v[i]).sum();
            for i in 0..f {
                r[i * n + j] += (target - now) * v[i] / vv;
            }
        }
        let a_c: Vec<f64> = (0..n)
            .map(|j| (0..f).map(|i| r[i * n + j] * v[i]).sum::<f64>() / (2.0 * o[j]))
            .collect();
        let tau = torques_of(&r, f, n, &a_c);

        // closed form by nalgebra: a = O⁻¹Rᵀ(RO⁻¹Rᵀ)⁻¹τ
        let rm = DMatrix::from_row_slice(f, n, &r);
        let o_inv = DMatrix::from_diagonal(&DVector::from_iterator(n, o.iter().map(|x| 1.0 / x)));
        let normal = &rm * &o_inv * rm.transpose();
        let closed = &o_inv
            * rm.transpose()
            * normal
                .lu()
                .solve(&DVector::from_column_slice(&tau))
                .unwrap();
        assert!(
            max_diff(closed.as_slice(), &a_c) < 1e-9,
            "case {case}: the construction"
        );

        let model = MuscleModel::new(f, n, &o, None).unwrap();
        let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
        let mut sol = MuscleSolution::new(f, n);
        assert_eq!(
            fast.solve(&r, &tau, &mut sol),
            MuscleStatus::Solved,
            "case {case}"
        );
        let d = max_diff(&sol.activations, closed.as_slice());
        assert!(d <= 1e-10, "case {case}: {d:e} from the closed form");
        assert!(
            sol.iterations == 1,
            "case {case}: the cold start is the minimum-norm solution"
        );
        assert_kkt(&model, &r, &tau, &sol, &format!("case {case}"));
    }
}

#[test]
fn active_bounds_match_clarabel() {
    let mut rng = Rng::new(3);
    let (mut with_upper, mut with_lower, mut most_iterations, mut loose_cases) = (0, 0, 0, 0);
    let count = cases();
    for case in 0..count {
        let f = index(&mut rng, 5, 9);
        let n = index(&mut rng, 10, 70);
        let o = random_weights(&mut rng, n, case % 4 == 0);
        let r = random_r(&mut rng, f, n, case % 2 == 0);
        let tau = demanding_torques(&mut rng, &r, f, n);
        let model = MuscleModel::new(f, n, &o, None).unwrap();
        let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
        let mut reference = ClarabelReference::new(&model);
        let (loose, iterations) = compare(
            &mut fast,
            &mut reference,
            &r,
            &tau,
            MuscleStatus::Solved,
            &format!("case {case}"),
        );
        loose_cases += loose;
        most_iterations = most_iterations.max(iterations);
        let mut sol = MuscleSolution::new(f, n);
        fast.solve(&r, &tau, &mut sol);
        with_upper += sol.activations.contains(&1.0) as usize;
        with_lower += sol.activations.contains(&0.0) as usize;
    }
    // the problems really exercise the bounds
    assert!(
        with_lower * 10 >= count * 9,
        "{with_lower} of {count} with a lower bound active"
    );
    assert!(
        with_upper >= count / 2,
        "{with_upper} of {count} with an upper bound active"
    );
    assert!(
        most_iterations <= 30,
        "cold solves took up to {most_iterations} iterations"
    );
    assert_eq!(
        loose_cases, 0,
        "solved problems agree with Clarabel to 1e-8"
    );
}

/// A motion: R and the demanded torques drift smoothly at 1 kHz (moment
/// arms ±10 % at 0.5–2 Hz, demand between 30 % and `peak` of the reach).
fn drifting_sequence(
    rng: &mut Rng,
    f: usize,
    n: usize,
    steps: usize,
    peak: f64,
) -> impl Iterator<Item = (Vec<f64>, Vec<f64>)> + use<> {
    let r0 = random_r(rng, f, n, true);
    let phases: Vec<f64> = (0..f * n + 2 * n + f)
        .map(|_| rng.uniform(0.0, std::f64::consts::TAU))
        .collect();
    let freqs: Vec<f64> = (0..f * n + 2 * n + f)
        .map(|_| rng.uniform(0.5, 2.0))
        .collect();
    (0..steps).map(move |k| {
        let t = k as f64 * 1e-3;
        let wave = |m: usize| (2.0 * std::f64::consts::PI * freqs[m] * t + phases[m]).sin();
        let r: Vec<f64> = (0..f * n).map(|m| r0[m] * (1.0 + 0.1 * wave(m))).collect();
        // direction of demand and how close to the reach it is
        let v: Vec<f64> = (0..f).map(|i| wave(f * n + 2 * n + i)).collect();
        let support = support_activations(&r, f, n, &v);
        let level = 0.3 + (peak - 0.3) * 0.5 * (1.0 + wave(f * n));
        let a: Vec<f64> = (0..n)
            .map(|j| level * support[j] + (1.0 - level) * 0.5 * (1.0 + wave(f * n + n + j)))
            .collect();
        let tau = torques_of(&r, f, n, &a);
        (r, tau)
    })
}

#[test]
fn warm_started_motions_match_clarabel() {
    let mut rng = Rng::new(4);
    let sequences = (cases() / 200).max(5);
    for seq in 0..sequences {
        let f = 5 + seq % 5;
        let n = 70 - 10 * (seq % 4);
        let o = random_weights(&mut rng, n, seq % 2 == 0);
        let model = MuscleModel::new(f, n, &o, None).unwrap();
        let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
        let mut reference = ClarabelReference::new(&model);
        let (mut total, mut steps) = (0u32, 0u32);
        for (k, (r, tau)) in drifting_sequence(&mut rng, f, n, 200, 0.97).enumerate() {
            let (_, iterations) = compare(
                &mut fast,
                &mut reference,
                &r,
                &tau,
                MuscleStatus::Solved,
                &format!("sequence {seq} step {k}"),
            );
            total += iterations;
            steps += 1;
        }
        let mean = total as f64 / steps as f64;
        assert!(
            mean <= 3.0,
            "sequence {seq}: {mean} iterations per warm step"
        );
    }
}

#[test]
fn infeasible_steps_use_reserves_in_both_solvers() {
    let mut rng = Rng::new(5);
    for case in 0..200 {
        let f = index(&mut rng, 5, 9);
        let n = index(&mut rng, 10, 70);
        let o = random_weights(&mut rng, n, case % 2 == 0);
        let r = random_r(&mut rng, f, n, case % 2 == 1);
        // beyond the support point in direction v: outside the reach
        let v: Vec<f64> = (0..f).map(|_| rng.uniform(-1.0, 1.0)).collect();
        let support = support_activations(&r, f, n, &v);
        let factor = rng.uniform(1.2, 3.0);
        let tau: Vec<f64> = torques_of(&r, f, n, &support)
            .iter()
            .map(|t| factor * t)
            .collect();
        let model = MuscleModel::new(f, n, &o, None).unwrap();
        let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
        let mut reference = ClarabelReference::new(&model);
        compare(
            &mut fast,
            &mut reference,
            &r,
            &tau,
            MuscleStatus::InfeasibleWithReserves,
            &format!("case {case}"),
        );
        let mut sol = MuscleSolution::new(f, n);
        fast.solve(&r, &tau, &mut sol);
        assert!(sol.infeasible && sol.reserve_norm > 0.0 && sol.reserve_needed.iter().any(|b| *b));
    }
}

#[test]
fn one_short_coordinate_is_named() {
    // coordinate 0 has two muscles (20 N·m one way, 10 the other), coordinates
    // 1 and 2 are well served; 0 demands 45 N·m
    let (f, n) = (3, 6);
    #[rustfmt::skip]
    let r = [
        20.0, -10.0, 0.0,   0.0,   0.0,  0.0,
        10.0,   0.0, 30.0, -30.0,  0.0,  0.0,
         0.0,   0.0, 0.0,   10.0, 40.0, -40.0,
    ];
    let tau = [45.0, 5.0, -3.0];
    let model = MuscleModel::unweighted(f, n);
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut reference = ClarabelReference::new(&model);
    compare(
        &mut fast,
        &mut reference,
        &r,
        &tau,
        MuscleStatus::InfeasibleWithReserves,
        "short coordinate",
    );
    let mut sol = MuscleSolution::new(f, n);
    fast.solve(&r, &tau, &mut sol);
    assert_eq!(sol.reserve_needed, [true, false, false]);
    // muscle 0 gives coordinate 0 at most 20 N·m: 25 N·m short
    assert!((sol.reserves[0] - 25.0).abs() < 1e-2, "{:?}", sol.reserves);
    assert!((sol.reserve_norm - 25.0).abs() < 1e-2);
    assert_eq!(sol.activations[0], 1.0);
}

#[test]
fn drifting_into_and_out_of_infeasibility() {
    let mut rng = Rng::new(6);
    let (f, n) = (8, 70);
    let o = random_weights(&mut rng, n, false);
    let model = MuscleModel::new(f, n, &o, None).unwrap();
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut reference = ClarabelReference::new(&model);
    let (mut infeasible, mut feasible) = (0, 0);
    for (k, (r, tau)) in drifting_sequence(&mut rng, f, n, 1500, 1.3).enumerate() {
        let mut theirs = MuscleSolution::new(f, n);
        reference.solve(&r, &tau, &mut theirs);
        // leave out steps too close to the edge to call
        let scale = model.torque_scale(&r, &tau);
        let margin = theirs.reserve_norm / scale;
        if theirs.infeasible && margin < 1e-5 {
            continue;
        }
        compare(
            &mut fast,
            &mut reference,
            &r,
            &tau,
            theirs.status,
            &format!("step {k}"),
        );
        if theirs.infeasible {
            infeasible += 1;
        } else {
            feasible += 1;
        }
    }
    assert!(
        infeasible > 100 && feasible > 100,
        "{infeasible} infeasible, {feasible} feasible steps"
    );
}

#[test]
fn muscles_by_hand() {
    // one muscle, moment arm 4 cm, maximal force 1000 N, holding 12 N·m
    let (arm, force) = (0.04, 1000.0);
    let model = MuscleModel::unweighted(1, 1);
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut reference = ClarabelReference::new(&model);
    let mut sol = MuscleSolution::new(1, 1);
    for tau in [12.0, 0.0, 40.0, 1.0] {
        fast.solve(&[arm * force], &[tau], &mut sol);
        assert_eq!(sol.status, MuscleStatus::Solved);
        assert!(
            (sol.activations[0] - tau / (arm * force)).abs() < 1e-15,
            "{tau}: {:?}",
            sol.activations
        );
        let mut theirs = MuscleSolution::new(1, 1);
        reference.solve(&[arm * force], &[tau], &mut theirs);
        assert!((theirs.activations[0] - tau / (arm * force)).abs() < 1e-8);
    }

    // beyond its strength: a = 1 and a 10 N·m reserve
    fast.solve(&[arm * force], &[50.0], &mut sol);
    assert_eq!(sol.status, MuscleStatus::InfeasibleWithReserves);
    assert!(sol.infeasible && sol.reserve_needed == [true]);
    assert_eq!(sol.activations[0], 1.0);
    assert!((sol.reserves[0] - 10.0).abs() < 1e-12);

    // two identical muscles share the torque equally
    let model = MuscleModel::unweighted(1, 2);
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut sol = MuscleSolution::new(1, 2);
    fast.solve(&[arm * force, arm * force], &[12.0], &mut sol);
    assert_eq!(sol.status, MuscleStatus::Solved);
    for a in &sol.activations {
        assert!((a - 0.15).abs() < 1e-15);
    }

    // an antagonist stays off: flexor alone holds a flexing torque
    fast.solve(&[arm * force, -arm * force], &[12.0], &mut sol);
    assert!((sol.activations[0] - 0.3).abs() < 1e-15 && sol.activations[1] == 0.0);
    assert!(sol.bound_multipliers[1] < 0.0);
}

#[test]
fn defined_failures() {
    let model = MuscleModel::unweighted(2, 3);
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut sol = MuscleSolution::new(2, 3);
    let r = [1.0, 2.0, -1.0, 0.5, -0.5, 1.0];
    assert_eq!(
        fast.solve(&r, &[f64::NAN, 0.0], &mut sol),
        MuscleStatus::NumericalFailure
    );
    // recovers on the next, finite step
    assert_eq!(fast.solve(&r, &[0.5, 0.2], &mut sol), MuscleStatus::Solved);

    // no face solve allowed: the iteration bound is reported
    let mut rng = Rng::new(7);
    let (f, n) = (8, 70);
    let r = random_r(&mut rng, f, n, true);
    let tau = demanding_torques(&mut rng, &r, f, n);
    let model = MuscleModel::unweighted(f, n);
    let settings = ActiveSetSettings {
        max_iterations: 0,
        ..Default::default()
    };
    let mut fast = ActiveSetSolver::new(&model, settings);
    let mut sol = MuscleSolution::new(f, n);
    assert_eq!(fast.solve(&r, &tau, &mut sol), MuscleStatus::IterationLimit);
    assert!(sol.activations.iter().all(|a| (0.0..=1.0).contains(a)));
    assert!(sol.kkt.primal > 0.0);

    assert!(MuscleModel::new(2, 2, &[1.0, -1.0], None).is_err());
    assert!(MuscleModel::new(2, 2, &[1.0], None).is_err());
    assert!(MuscleModel::new(2, 2, &[1.0, 1.0], Some(0.0)).is_err());
}
