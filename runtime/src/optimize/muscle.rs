//! Stage 2 of static optimisation: muscle redundancy (docs/theory.md §6.3; seed eqs. 3.14–3.16), the
//! problem, its infeasibility fallback and what a solver returns.
//!
//! With `R = Jᵀ B C` (f×n: column j is muscle j's moment arms about the f
//! coordinates times its maximal force, N·m per unit activation), the
//! activations a (n) of a step solve
//!
//! ```text
//! (hard)     min aᵀ O a            s.t.  R a = τm,          0 ≤ a ≤ 1
//! (reserve)  min aᵀ O a + w rᵀ r   s.t.  R a + r = τm,      0 ≤ a ≤ 1
//! ```
//!
//! O diagonal positive (default identity). When no `a ∈ [0,1]ⁿ` meets the
//! torques the hard problem is infeasible; the fallback is the reserve
//! problem: one reserve actuator r_i (N·m) per coordinate, weight
//! `w = 1e4 · max O` unless given. It is always feasible and strictly
//! convex, so its solution is unique and both solvers must find the same
//! one. A step solved with reserves is flagged (`infeasible`,
//! [`MuscleStatus::InfeasibleWithReserves`]) with the reserve norm and the
//! coordinates that needed reserve, so the torque sent on is never silently
//! wrong.
//!
//! Multiplier convention (both solvers), with `s = Rᵀ y`:
//!
//! ```text
//! stationarity  2 O a − Rᵀ y + z = 0,   (reserve)  2 w r − y = 0
//! z_j > 0 only where a_j = 1 (upper bound), z_j < 0 only where a_j = 0
//! ```
//!
//! [`kkt_residual`] checks a returned solution against these conditions from
//! the problem data alone, sharing nothing with the solvers.

use super::{SetupError, check_weights};

/// The fixed part of a stage-2 problem: sizes and weights. Built once per
/// model; the per-step data (R and τm) are handed to the solvers.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleModel {
    coordinates: usize,
    muscles: usize,
    weights: Vec<f64>,
    reserve_weight: f64,
}

impl MuscleModel {
    /// `coordinates` = f, `muscles` = n, `weights` = diagonal of O (n finite
    /// positive entries, cost per squared activation), `reserve_weight` = w
    /// (cost per (N·m)²; `None` for `1e4 · max O`).
    pub fn new(
        coordinates: usize,
        muscles: usize,
        weights: &[f64],
        reserve_weight: Option<f64>,
    ) -> Result<Self, SetupError> {
        check_weights(weights, muscles)?;
        let max_weight = weights.iter().fold(0.0f64, |m, w| m.max(*w));
        let reserve_weight = reserve_weight.unwrap_or(1e4 * max_weight.max(f64::MIN_POSITIVE));
        check_weights(&[reserve_weight], 1).map_err(|e| match e {
            SetupError::NotPositive { value, .. } => SetupError::NotPositive {
                index: muscles,
                value,
            },
            other => other,
        })?;
        Ok(Self {
            coordinates,
            muscles,
            weights: weights.to_vec(),
            reserve_weight,
        })
    }

    /// The default problem, O = identity, w = 1e4.
    pub fn unweighted(coordinates: usize, muscles: usize) -> Self {
        Self::new(coordinates, muscles, &vec![1.0; muscles], None)
            .expect("identity weights are valid")
    }

    /// Number of coordinates f (rows of R).
    pub fn coordinates(&self) -> usize {
        self.coordinates
    }

    /// Number of muscles n (columns of R).
    pub fn muscles(&self) -> usize {
        self.muscles
    }

    /// Diagonal of O (n).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Reserve weight w.
    pub fn reserve_weight(&self) -> f64 {
        self.reserve_weight
    }

    /// The torque scale of a step, `‖τm‖∞ + maxᵢ Σⱼ |R_ij|` (N·m): the
    /// largest torque in play. Tolerances and the reserve report threshold
    /// are relative to it.
    pub fn torque_scale(&self, torque_per_activation: &[f64], torques: &[f64]) -> f64 {
        let n = self.muscles;
        let reach = (0..self.coordinates)
            .map(|i| {
                torque_per_activation[i * n..(i + 1) * n]
                    .iter()
                    .map(|v| v.abs())
                    .sum::<f64>()
            })
            .fold(0.0f64, f64::max);
        torques.iter().fold(0.0f64, |m, t| m.max(t.abs())) + reach
    }

    pub(crate) fn check_step(&self, torque_per_activation: &[f64], torques: &[f64]) {
        assert_eq!(
            torque_per_activation.len(),
            self.coordinates * self.muscles,
            "R must be f×n"
        );
        assert_eq!(torques.len(), self.coordinates, "τm must have f entries");
    }
}

/// Outcome of one stage-2 solve.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum MuscleStatus {
    /// The hard problem is solved: `R a = τm`, `0 ≤ a ≤ 1`, reserves zero.
    Solved,
    /// The hard problem is infeasible (certified); the reserve problem is
    /// solved instead: `R a + r = τm` with reserves r ≠ 0.
    InfeasibleWithReserves,
    /// The iteration bound was reached (or the iteration stalled at
    /// rounding level). The activations are the last iterate: inside the
    /// bounds, but the torques are met only to `kkt.primal`.
    IterationLimit,
    /// A factorisation failed or the input or an iterate was not finite;
    /// the activations must not be used.
    #[default]
    NumericalFailure,
}

/// How far a returned stage-2 solution is from satisfying the optimality
/// conditions (all ≥ 0, absolute; see the module doc for the convention).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct KktResidual {
    /// `‖2 O a − Rᵀ y + z‖∞` (with reserves also `‖2 w r − y‖∞`), cost per
    /// unit activation.
    pub stationarity: f64,
    /// `‖R a + r − τm‖∞`, N·m.
    pub primal: f64,
    /// `maxⱼ max(−a_j, a_j − 1, 0)`, activation.
    pub bound_violation: f64,
    /// `maxⱼ max(z_j, 0)·(1 − a_j) + max(−z_j, 0)·a_j`: a multiplier on a
    /// bound the activation is not at (or of the wrong sign), cost.
    pub complementarity: f64,
}

impl KktResidual {
    /// The largest of the four residuals.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.bound_violation)
            .max(self.complementarity)
    }
}

/// A stage-2 solution, preallocated by [`MuscleSolution::new`] and filled in
/// place by a solver.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MuscleSolution {
    /// a (n), in [0, 1] unless the status is `NumericalFailure`.
    pub activations: Vec<f64>,
    /// r (f), N·m; zero unless `infeasible`.
    pub reserves: Vec<f64>,
    /// y (f), multipliers of the torque equations, cost per N·m.
    pub torque_multipliers: Vec<f64>,
    /// z (n), multipliers of the bounds (> 0 upper, < 0 lower), cost.
    pub bound_multipliers: Vec<f64>,
    /// Per coordinate: whether its reserve exceeds the report threshold.
    pub reserve_needed: Vec<bool>,
    /// The hard problem was infeasible and reserves were used.
    pub infeasible: bool,
    /// `‖r‖₂`, N·m.
    pub reserve_norm: f64,
    pub status: MuscleStatus,
    /// Iterations of the solver (Newton steps or interior-point steps),
    /// both phases of an infeasible step included.
    pub iterations: u32,
    /// The residual of the returned solution, computed by [`kkt_residual`].
    pub kkt: KktResidual,
}

/// A reserve counts as needed above this fraction of the torque scale
/// ([`MuscleModel::torque_scale`]). Quadratic reserves spread a little
/// residual over every coordinate coupled to a short one; this threshold
/// separates those from the coordinates that are really short.
pub const RESERVE_REPORT_THRESHOLD: f64 = 1e-6;

impl MuscleSolution {
    /// Storage for a problem with f coordinates and n muscles.
    pub fn new(coordinates: usize, muscles: usize) -> Self {
        Self {
            activations: vec![0.0; muscles],
            reserves: vec![0.0; coordinates],
            torque_multipliers: vec![0.0; coordinates],
            bound_multipliers: vec![0.0; muscles],
            reserve_needed: vec![false; coordinates],
            ..Default::default()
        }
    }

    /// Fills the derived fields (`infeasible`, reserve norm and flags, KKT
    /// residual) once a solver has set activations, reserves, multipliers
    /// and status. Shared by both solvers so they report alike.
    pub(crate) fn finish(
        &mut self,
        model: &MuscleModel,
        torque_per_activation: &[f64],
        torques: &[f64],
    ) {
        self.infeasible = self.status == MuscleStatus::InfeasibleWithReserves;
        if !self.infeasible {
            self.reserves.fill(0.0);
        }
        self.reserve_norm = self.reserves.iter().map(|r| r * r).sum::<f64>().sqrt();
        let threshold =
            RESERVE_REPORT_THRESHOLD * model.torque_scale(torque_per_activation, torques);
        for (needed, r) in self.reserve_needed.iter_mut().zip(&self.reserves) {
            *needed = self.infeasible && r.abs() > threshold;
        }
        self.kkt = kkt_residual(model, torque_per_activation, torques, self);
    }
}

/// The KKT residual of `solution` for the step `(R, τm)`, from the problem
/// data alone (reserves are included in stationarity only when the
/// solution is flagged `infeasible`). Allocates nothing.
pub fn kkt_residual(
    model: &MuscleModel,
    torque_per_activation: &[f64],
    torques: &[f64],
    solution: &MuscleSolution,
) -> KktResidual {
    let (f, n) = (model.coordinates, model.muscles);
    let r = torque_per_activation;
    let (a, y, z) = (
        &solution.activations,
        &solution.torque_multipliers,
        &solution.bound_multipliers,
    );
    let mut k = KktResidual::default();
    for j in 0..n {
        let s: f64 = (0..f).map(|i| r[i * n + j] * y[i]).sum();
        k.stationarity = k
            .stationarity
            .max((2.0 * model.weights[j] * a[j] - s + z[j]).abs());
        k.bound_violation = k.bound_violation.max(-a[j]).max(a[j] - 1.0);
        let c = z[j].max(0.0) * (1.0 - a[j]).abs() + (-z[j]).max(0.0) * a[j].abs();
        k.complementarity = k.complementarity.max(c);
    }
    for i in 0..f {
        let reserve = if solution.infeasible {
            solution.reserves[i]
        } else {
            0.0
        };
        let ra: f64 = r[i * n..(i + 1) * n]
            .iter()
            .zip(a)
            .map(|(r, a)| r * a)
            .sum();
        k.primal = k.primal.max((ra + reserve - torques[i]).abs());
        if solution.infeasible {
            let st = (2.0 * model.reserve_weight * reserve - y[i]).abs();
            k.stationarity = k.stationarity.max(st);
        }
    }
    k
}
