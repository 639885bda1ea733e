//! Stage 2 through Clarabel (interior point): the reference the real-time
//! solver is tested against, with the same reserve fallback.
//!
//! The problems of [`super::muscle`] in Clarabel's form
//! `min ½ xᵀ P x + qᵀ x` s.t. `A x + s = b`, `s ∈ K`:
//!
//! ```text
//! hard:     x = a,       P = 2O,           A = [R; −E; E],          b = [τm; 0; 1]
//! reserve:  x = [a; r],  P = diag(2O, 2w), A = [R E; −E 0; E 0],     b = [τm; 0; 1]
//!           K = zero cone (f) × nonnegative cone (2n),  q = 0
//! ```
//!
//! Clarabel's duals z (Px + Aᵀz = 0) map to this crate's convention by
//! `y = −z_eq`, `z_j = z_upper,j − z_lower,j`. A hard problem Clarabel
//! declares (almost) primal infeasible is re-solved with reserves.
//!
//! **Polishing.** An interior-point method approaches the solution from
//! inside the bounds; at a relative gap of 1e-12 an activation near a
//! bound can still be ~1e-6 off. So, as OSQP does, the reference takes the
//! active set Clarabel identifies (activations within δ of a bound) and
//! solves the equality-constrained problem on that face exactly (a dense
//! KKT solve, nalgebra):
//!
//! ```text
//! a_F = O_F⁻¹ R_Fᵀ y / 2,  r = y / (2w),  (R_F O_F⁻¹ R_Fᵀ / 2 [+ I/(2w)]) y = τm − R_U 1
//! ```
//!
//! and keeps the polished point only if it is primal feasible, its bound
//! multipliers have the right signs (`z_j = r_jᵀ y − 2 O_j a_j`, ≤ 0 at the
//! lower bound, ≥ 0 at the upper) and its KKT residual is no larger than
//! Clarabel's; δ is tried from 1e-9 to 1e-5. Nothing of the real-time
//! solver is used: identification by the interior point, then one linear
//! solve (with iterative refinement). Only solved hard problems are
//! polished: the reserve problem's weight makes its face system so
//! ill-conditioned that a polished point is no more accurate than
//! Clarabel's own.
//!
//! Guarantees: none for real time — every solve builds and factors a new
//! problem and allocates. Tolerances are set far below Clarabel's defaults
//! so that it can referee the real-time solver to 1e-8.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::muscle::{MuscleModel, MuscleSolution, MuscleStatus};

/// Stage-2 reference solver for one model.
pub struct ClarabelReference {
    model: MuscleModel,
    settings: DefaultSettings<f64>,
}

impl ClarabelReference {
    /// Reference with tight tolerances (gap and feasibility 1e-12).
    pub fn new(model: &MuscleModel) -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .tol_ktratio(1e-10)
            .build()
            .expect("valid Clarabel settings");
        Self {
            model: model.clone(),
            settings,
        }
    }

    pub fn model(&self) -> &MuscleModel {
        &self.model
    }

    /// Solves stage 2 for one step into `out` (same arguments and meaning as
    /// [`super::ActiveSetSolver::solve`]); `out.iterations` counts
    /// interior-point iterations of both phases. Allocates.
    pub fn solve(
        &mut self,
        torque_per_activation: &[f64],
        torques: &[f64],
        out: &mut MuscleSolution,
    ) -> MuscleStatus {
        self.model.check_step(torque_per_activation, torques);
        let (r, tau) = (torque_per_activation, torques);
        if !(r.iter().chain(tau).all(|v| v.is_finite())) {
            out.status = MuscleStatus::NumericalFailure;
            out.finish(&self.model, r, tau);
            return out.status;
        }
        let (hard_status, hard_iterations) = self.run(r, tau, false, out);
        out.iterations = hard_iterations;
        out.status = match hard_status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => MuscleStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                let (status, iterations) = self.run(r, tau, true, out);
                out.iterations += iterations;
                match status {
                    SolverStatus::Solved | SolverStatus::AlmostSolved => {
                        MuscleStatus::InfeasibleWithReserves
                    }
                    SolverStatus::MaxIterations | SolverStatus::MaxTime => {
                        MuscleStatus::IterationLimit
                    }
                    _ => MuscleStatus::NumericalFailure,
                }
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => MuscleStatus::IterationLimit,
            _ => MuscleStatus::NumericalFailure,
        };
        out.finish(&self.model, r, tau);
        if out.status == MuscleStatus::Solved {
            self.polish(r, tau, out);
        }
        out.status
    }

    /// Replaces `out` by the exact solution on the face Clarabel found, if
    /// that is better (see the module docs).
    fn polish(&self, r: &[f64], tau: &[f64], out: &mut MuscleSolution) {
        use nalgebra::{DMatrix, DVector};
        let (f, n) = (self.model.coordinates(), self.model.muscles());
        let o = self.model.weights();
        let reserves = out.status == MuscleStatus::InfeasibleWithReserves;
        let w = self.model.reserve_weight();
        let mut best = out.kkt.max();
        let mut candidate = out.clone();
        for delta in [1e-9, 1e-8, 1e-7, 1e-6, 1e-5] {
            let a = &out.activations;
            let lower: Vec<bool> = a.iter().map(|&x| x <= delta).collect();
            let upper: Vec<bool> = a.iter().map(|&x| x >= 1.0 - delta).collect();
            let mut normal = DMatrix::<f64>::zeros(f, f);
            let mut rhs = DVector::from_column_slice(tau);
            for j in 0..n {
                if upper[j] {
                    for i in 0..f {
                        rhs[i] -= r[i * n + j];
                    }
                } else if !lower[j] {
                    for i in 0..f {
                        for k in 0..f {
                            normal[(i, k)] += r[i * n + j] * r[k * n + j] / (2.0 * o[j]);
                        }
                    }
                }
            }
            if reserves {
                for i in 0..f {
                    normal[(i, i)] += 1.0 / (2.0 * w);
                }
            }
            let lu = normal.clone().lu();
            let Some(mut y) = lu.solve(&rhs) else {
                continue;
            };
            // Iterative refinement: the reserve problem's system is as
            // ill-conditioned as its weight is large.
            for _ in 0..3 {
                let residual = &rhs - &normal * &y;
                match lu.solve(&residual) {
                    Some(dy) => y += dy,
                    None => break,
                }
            }
            if !y.iter().all(|v| v.is_finite()) {
                continue;
            }
            let ry = |j: usize| (0..f).map(|i| r[i * n + j] * y[i]).sum::<f64>();
            let mut ok = true;
            for j in 0..n {
                let rj = ry(j);
                let (aj, zj) = if lower[j] {
                    (0.0, rj)
                } else if upper[j] {
                    (1.0, rj - 2.0 * o[j])
                } else {
                    (rj / (2.0 * o[j]), 0.0)
                };
                let slack = 1e-10 * (1.0 + rj.abs());
                let sign_ok = if lower[j] {
                    zj <= slack
                } else if upper[j] {
                    zj >= -slack
                } else {
                    true
                };
                ok &= (0.0..=1.0).contains(&aj) && sign_ok;
                candidate.activations[j] = aj;
                candidate.bound_multipliers[j] = zj;
            }
            if !ok {
                continue;
            }
            candidate.torque_multipliers.copy_from_slice(y.as_slice());
            if reserves {
                for i in 0..f {
                    candidate.reserves[i] = y[i] / (2.0 * w);
                }
            }
            candidate.finish(&self.model, r, tau);
            if candidate.kkt.max() <= best {
                best = candidate.kkt.max();
                let status = out.status;
                *out = candidate.clone();
                out.status = status;
            }
        }
    }

    /// Builds and solves one problem; copies its primal and dual solution
    /// into `out` in this crate's convention.
    fn run(
        &self,
        r: &[f64],
        tau: &[f64],
        with_reserves: bool,
        out: &mut MuscleSolution,
    ) -> (SolverStatus, u32) {
        let (f, n) = (self.model.coordinates(), self.model.muscles());
        let vars = if with_reserves { n + f } else { n };
        let rows = f + 2 * n;

        let mut p_diag: Vec<f64> = self.model.weights().iter().map(|o| 2.0 * o).collect();
        if with_reserves {
            p_diag.extend(std::iter::repeat_n(2.0 * self.model.reserve_weight(), f));
        }
        let p = CscMatrix::new(
            vars,
            vars,
            (0..=vars).collect(),
            (0..vars).collect(),
            p_diag,
        );

        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
        for j in 0..n {
            for i in 0..f {
                if r[i * n + j] != 0.0 {
                    rowval.push(i);
                    nzval.push(r[i * n + j]);
                }
            }
            rowval.extend([f + j, f + n + j]);
            nzval.extend([-1.0, 1.0]);
            colptr.push(rowval.len());
        }
        if with_reserves {
            for i in 0..f {
                rowval.push(i);
                nzval.push(1.0);
                colptr.push(rowval.len());
            }
        }
        let a = CscMatrix::new(rows, vars, colptr, rowval, nzval);

        let mut b = Vec::with_capacity(rows);
        b.extend_from_slice(tau);
        b.extend(std::iter::repeat_n(0.0, n));
        b.extend(std::iter::repeat_n(1.0, n));
        let cones = [
            SupportedConeT::ZeroConeT(f),
            SupportedConeT::NonnegativeConeT(2 * n),
        ];
        let q = vec![0.0; vars];

        let Ok(mut solver) = DefaultSolver::new(&p, &q, &a, &b, &cones, self.settings.clone())
        else {
            return (SolverStatus::NumericalError, 0);
        };
        solver.solve();
        let sol = &solver.solution;
        out.activations.copy_from_slice(&sol.x[..n]);
        if with_reserves {
            out.reserves.copy_from_slice(&sol.x[n..n + f]);
        }
        for (y, z) in out.torque_multipliers.iter_mut().zip(&sol.z[..f]) {
            *y = -z;
        }
        for j in 0..n {
            out.bound_multipliers[j] = sol.z[f + n + j] - sol.z[f + j];
        }
        (sol.status, sol.iterations)
    }
}
