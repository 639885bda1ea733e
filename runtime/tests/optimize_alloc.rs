//! The real-time static-optimisation paths allocate nothing: a counting
//! global allocator (for this test binary only) watches stage 1 and the
//! stage-2 active-set solver over cold, warm-started, infeasible (reserve),
//! iteration-limited and non-finite steps.

use hilc_runtime::optimize::{
    ActiveSetSettings, ActiveSetSolver, LoopRedundancy, MuscleModel, MuscleSolution, MuscleStatus,
    kkt_residual,
};
use hilc_tests::alloc::allocations_in;

/// A 70-muscle, 8-coordinate R that drifts with `t`: each muscle spans
/// two neighbouring coordinates, moment arms of either sign.
fn moment_arms(t: f64, out: &mut [f64]) {
    let (f, n) = (8, 70);
    out.fill(0.0);
    for j in 0..n {
        let first = j % (f - 1);
        for i in first..first + 2 {
            let sign = if (i + j) % 3 == 0 { -1.0 } else { 1.0 };
            let arm = 0.01 + 0.04 * (((i * 7 + j * 13) % 17) as f64 / 17.0);
            let force = 300.0 + 2000.0 * (((j * 11) % 19) as f64 / 19.0);
            out[i * n + j] = sign * arm * force * (1.0 + 0.1 * (t * (1.0 + 0.01 * j as f64)).sin());
        }
    }
}

/// Torques of the activations `level · (0.5 + 0.5 sin)`: level > 1 may be
/// out of reach.
fn torques(r: &[f64], t: f64, level: f64, out: &mut [f64]) {
    let n = 70;
    for (i, tau) in out.iter_mut().enumerate() {
        *tau = (0..n)
            .map(|j| r[i * n + j] * level * (0.5 + 0.5 * (3.0 * t + j as f64).sin()))
            .sum();
    }
}

#[test]
fn static_optimisation_allocates_nothing() {
    let (f, n, b) = (8, 70, 3);
    let model = MuscleModel::new(f, n, &vec![1.0; n], None).unwrap();
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut limited = ActiveSetSolver::new(
        &model,
        ActiveSetSettings {
            max_iterations: 1,
            ..Default::default()
        },
    );
    let mut sol = MuscleSolution::new(f, n);
    let mut stage1 = LoopRedundancy::new(f, b);
    let g: Vec<f64> = (0..b * f)
        .map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.1)
        .collect();
    let rhs: Vec<f64> = (0..f).map(|i| 10.0 * i as f64 - 30.0).collect();
    let (mut tau_m, mut lambda) = (vec![0.0; f], vec![0.0; b]);
    let mut r = vec![0.0; f * n];
    let mut tau = vec![0.0; f];
    let mut statuses = [0usize; 4];

    let count = allocations_in(|| {
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            stage1.solve(&g, &rhs, &mut tau_m, &mut lambda).unwrap();
            moment_arms(t, &mut r);
            // into and out of reach along the way
            torques(&r, t, 0.4 + 2.6 * (t * 3.0).sin().abs(), &mut tau);
            if k % 100 == 0 {
                fast.reset_warm_start();
            }
            let status = fast.solve(&r, &tau, &mut sol);
            statuses[status as usize] += 1;
            let _ = kkt_residual(&model, &r, &tau, &sol);
            limited.solve(&r, &tau, &mut sol);
        }
        tau[0] = f64::NAN;
        assert_eq!(
            fast.solve(&r, &tau, &mut sol),
            MuscleStatus::NumericalFailure
        );
    });
    assert_eq!(count, 0, "{count} allocations in 2000 steps");
    let solved = statuses[MuscleStatus::Solved as usize];
    let reserves = statuses[MuscleStatus::InfeasibleWithReserves as usize];
    assert!(
        solved > 100 && reserves > 100,
        "both branches exercised: {statuses:?}"
    );
}
