//! Sampling a prepared motion allocates nothing: a counting global
//! allocator (for this test binary only) watches 30 000 calls of
//! `Motion::sample` — inside the grid, on samples, before and after it, on
//! a uniform 1 ms grid, on an irregular grid and on a normalised cycle —,
//! `Motion::row_into` and `Motion::time` of every step of a 0.1 ms grid
//! (what the inverse run's loop calls: the splines evaluated per step), of
//! a cycle and of hand-made samples, and `Trajectory::evaluate`, after all
//! preparation is done.

use hilc_runtime::motion::{ColumnMap, DEGREE, Motion, Smoothing, Table, Trajectory};
use hilc_tests::alloc::allocations_in;

#[test]
fn sample_allocates_nothing() {
    let ik = Table::parse(include_str!("data/motion/subject01_walk1_ik.mot")).unwrap();
    let maps = [
        ColumnMap::new(0, "hip_flexion_r", DEGREE),
        ColumnMap::new(1, "knee_angle_r", -DEGREE),
        ColumnMap::new(2, "ankle_angle_r", DEGREE),
    ];
    let trajectory =
        Trajectory::new(&ik, &maps, 4, Smoothing::Butterworth { cutoff_hz: 6.0 }).unwrap();
    let motion = trajectory.resample(0.001).unwrap();
    let fine = trajectory.resample(0.0001).unwrap();
    let cycle = trajectory.normalise_cycle(1.0, 2.1, 101).unwrap();
    let irregular = Motion::from_samples(
        vec![0.0, 0.3, 0.35, 1.0],
        1,
        vec![0.0, 1.0, 2.0, 3.0],
        vec![0.0; 4],
        vec![0.0; 4],
    )
    .unwrap();
    assert!(motion.uniform_step().is_some() && irregular.uniform_step().is_none());

    let (mut q, mut qd, mut qdd) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let (mut q1, mut qd1, mut qdd1) = ([0.0; 1], [0.0; 1], [0.0; 1]);
    let mut checksum = 0.0;
    let n = allocations_in(|| {
        for k in 0..10_000 {
            // 0.4 s … 4.1 s: before, through and after the 0.5 … 4 s grid.
            let t = 0.4 + 3.7 * k as f64 / 9_999.0;
            motion.sample(t, &mut q, &mut qd, &mut qdd);
            checksum += q[1] + qd[1] + qdd[1];
            cycle.sample(k as f64 / 99.0, &mut q, &mut qd, &mut qdd);
            checksum += q[0];
            irregular.sample(t - 0.5, &mut q1, &mut qd1, &mut qdd1);
            checksum += q1[0];
            trajectory.evaluate(t, &mut q, &mut qd, &mut qdd);
            checksum += qdd[2];
        }
        for i in 0..fine.n_samples() {
            fine.row_into(i, &mut q, &mut qd, &mut qdd);
            checksum += fine.time(i) + q[0] + qd[1] + qdd[2];
        }
        for i in 0..cycle.n_samples() {
            cycle.row_into(i, &mut q, &mut qd, &mut qdd);
            checksum += cycle.time(i) + q[0];
        }
        for i in 0..irregular.n_samples() {
            irregular.row_into(i, &mut q1, &mut qd1, &mut qdd1);
            checksum += irregular.time(i) + q1[0];
        }
        let (first, last) = fine.span();
        checksum += last - first;
    });
    assert_eq!(fine.n_samples(), 35_001);
    assert!(checksum.is_finite());
    assert_eq!(n, 0, "sampling allocated {n} times");
}
