//! Static-optimisation benchmark (`cargo bench -p hilc-runtime --bench qp`).
//!
//! Per-solve time of one step's quadratic programs on a 70-muscle,
//! 8-coordinate problem whose moment arms and demanded torques drift at
//! 1 kHz like a motion (moment arms ±10 %, demand up to 97 % of what the
//! muscles can give, so bounds are active):
//! - stage 1 (loop redundancy, f = 8, b_c = 3);
//! - stage 2, the active-set solver started cold on every step;
//! - stage 2, the active-set solver warm-started along the motion;
//! - stage 2, Clarabel (the reference) on the same steps.
//!
//! Prints median, p99 and max per solve and the iterations (face solves for
//! the active-set solver, interior-point steps for Clarabel). Not run by
//! `cargo test`; the numbers depend on the machine.

use hilc_tests::rng::Rng;
use std::hint::black_box;
use std::time::Instant;

use hilc_runtime::optimize::{
    ActiveSetSettings, ActiveSetSolver, ClarabelReference, LoopRedundancy, MuscleModel,
    MuscleSolution, MuscleStatus,
};

const F: usize = 8;
const N: usize = 70;
const STEPS: usize = 5000;

/// The steps of the motion: (R, τm) per millisecond.
fn motion(rng: &mut Rng) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut r0 = vec![0.0; F * N];
    for j in 0..N {
        let force = rng.uniform(200.0, 2500.0);
        let span = 1 + (j % 3).min(F - 1);
        let first = ((rng.uniform(0.0, 1.0) * (F - span + 1) as f64) as usize).min(F - span);
        for i in first..first + span {
            let sign = if rng.uniform(0.0, 1.0) < 0.5 {
                -1.0
            } else {
                1.0
            };
            r0[i * N + j] = sign * rng.uniform(0.005, 0.06) * force;
        }
    }
    let waves = F * N + 2 * N + F;
    let phase: Vec<f64> = (0..waves)
        .map(|_| rng.uniform(0.0, std::f64::consts::TAU))
        .collect();
    let freq: Vec<f64> = (0..waves).map(|_| rng.uniform(0.5, 2.0)).collect();
    (0..STEPS)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let wave = |m: usize| (std::f64::consts::TAU * freq[m] * t + phase[m]).sin();
            let r: Vec<f64> = (0..F * N).map(|m| r0[m] * (1.0 + 0.1 * wave(m))).collect();
            let v: Vec<f64> = (0..F).map(|i| wave(F * N + 2 * N + i)).collect();
            let level = 0.3 + 0.67 * 0.5 * (1.0 + wave(F * N));
            let tau = (0..F)
                .map(|i| {
                    (0..N)
                        .map(|j| {
                            let s: f64 = (0..F).map(|l| r[l * N + j] * v[l]).sum();
                            let support = if s > 0.0 { 1.0 } else { 0.0 };
                            let a =
                                level * support + (1.0 - level) * 0.5 * (1.0 + wave(F * N + N + j));
                            r[i * N + j] * a
                        })
                        .sum()
                })
                .collect();
            (r, tau)
        })
        .collect()
}

struct Stats {
    times: Vec<f64>,
    iterations: Vec<u32>,
}

impl Stats {
    fn new() -> Self {
        Self {
            times: Vec::with_capacity(STEPS),
            iterations: Vec::with_capacity(STEPS),
        }
    }

    fn print(&mut self, name: &str) {
        self.times.sort_by(f64::total_cmp);
        let pick = |q: f64| self.times[((self.times.len() - 1) as f64 * q).round() as usize] * 1e6;
        let mean_it = self.iterations.iter().map(|&i| i as f64).sum::<f64>()
            / self.iterations.len().max(1) as f64;
        let max_it = self.iterations.iter().copied().max().unwrap_or(0);
        println!(
            "{name:<34} {:>6} solves  median {:>8.2} µs  p99 {:>8.2} µs  max {:>8.2} µs  iterations mean {:>5.2} max {:>3}",
            self.times.len(),
            pick(0.5),
            pick(0.99),
            self.times.last().copied().unwrap_or(0.0) * 1e6,
            mean_it,
            max_it
        );
    }
}

fn main() {
    let mut rng = Rng::new(2024);
    let steps = motion(&mut rng);
    let weights: Vec<f64> = (0..N).map(|_| rng.uniform(0.5, 2.0)).collect();
    let model = MuscleModel::new(F, N, &weights, None).unwrap();
    println!("static optimisation, f = {F}, n = {N}, {STEPS} steps of a drifting motion at 1 kHz");

    // stage 1
    let b = 3;
    let g: Vec<f64> = (0..b * F).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let mut stage1 = LoopRedundancy::new(F, b);
    let (mut tau_m, mut lambda) = (vec![0.0; F], vec![0.0; b]);
    let mut stats = Stats::new();
    for (_, tau) in &steps {
        let start = Instant::now();
        stage1
            .solve(black_box(&g), black_box(tau), &mut tau_m, &mut lambda)
            .unwrap();
        stats.times.push(start.elapsed().as_secs_f64());
        stats.iterations.push(1);
        black_box(&tau_m);
    }
    stats.print("stage 1 (f = 8, b_c = 3)");

    let mut sol = MuscleSolution::new(F, N);
    let mut solved_statuses = [0usize; 4];

    // stage 2, cold
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut stats = Stats::new();
    for (r, tau) in &steps {
        fast.reset_warm_start();
        let start = Instant::now();
        fast.solve(black_box(r), black_box(tau), &mut sol);
        stats.times.push(start.elapsed().as_secs_f64());
        stats.iterations.push(sol.iterations);
    }
    stats.print("stage 2 active set, cold");

    // stage 2, warm along the motion
    let mut fast = ActiveSetSolver::new(&model, ActiveSetSettings::default());
    let mut stats = Stats::new();
    let mut active = 0usize;
    for (r, tau) in &steps {
        let start = Instant::now();
        fast.solve(black_box(r), black_box(tau), &mut sol);
        stats.times.push(start.elapsed().as_secs_f64());
        stats.iterations.push(sol.iterations);
        solved_statuses[sol.status as usize] += 1;
        active += sol
            .activations
            .iter()
            .filter(|a| **a == 0.0 || **a == 1.0)
            .count();
    }
    stats.print("stage 2 active set, warm");

    // stage 2, Clarabel (every 5th step: it is slow)
    let mut reference = ClarabelReference::new(&model);
    let mut stats = Stats::new();
    for (r, tau) in steps.iter().step_by(5) {
        let start = Instant::now();
        reference.solve(black_box(r), black_box(tau), &mut sol);
        stats.times.push(start.elapsed().as_secs_f64());
        stats.iterations.push(sol.iterations);
    }
    stats.print("stage 2 Clarabel (every 5th step)");

    println!(
        "warm statuses: {} solved, {} with reserves, {} iteration limit, {} numerical failure; {:.1} of {N} activations at a bound on average",
        solved_statuses[MuscleStatus::Solved as usize],
        solved_statuses[MuscleStatus::InfeasibleWithReserves as usize],
        solved_statuses[MuscleStatus::IterationLimit as usize],
        solved_statuses[MuscleStatus::NumericalFailure as usize],
        active as f64 / STEPS as f64
    );
}
