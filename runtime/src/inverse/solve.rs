//! One step of inverse dynamics with two-stage static optimisation
//! (docs/theory.md §6, seed §3.3.2), given q, q̇, q̈ from a motion.
//!
//! Sign convention: the equations of motion are
//! `M q̈ + τc = τg + τl + τcontact + τ̄f + τm + Gᵀ λc` (seed eq. 2.19, muscles and loop
//! forces on the right-hand side like every applied force). So
//! 1. stage 1 splits the generalised force the motion needs,
//!    `τ_needed = M q̈ + τc − τg − τl − τcontact − τ̄f`, into muscle torques and loop
//!    forces: `[E Gᵀ] [τm; λc] = τ_needed`, `min xᵀ P x`
//!    ([`crate::optimize::LoopRedundancy`]) — seed eqs. 3.12–3.13, with the
//!    right-hand side written so that τm is what the muscles supply;
//! 2. stage 2 recruits the muscles, `R a = τm`, `0 ≤ a ≤ 1`, `min aᵀ O a`,
//!    with `R = Jᵀ B C`: column j is muscle j's moment arms `−∂L_j/∂q`
//!    times its isometric force F_j ([`crate::optimize::ActiveSetSolver`];
//!    an infeasible step falls back to reserve actuators and is flagged);
//! 3. the reactions along the measured coordinates (the artificial joint's
//!    constrained directions, sent to the robot as f^r) complete the
//!    compiled `Q_z` (inertia, gravity, ligaments along z) with the muscle
//!    and loop forces: `f^r = Q_z − Σ_j a_j F_j (−∂L_j/∂z) − G_zᵀ λc` —
//!    the generalised force the implant exerts on the model along each
//!    measured coordinate (N along translations, N·m about rotations).
//!
//! [`InverseDynamics::step`] allocates nothing.

use crate::forward::{DynamicsError, Evaluator};
use crate::linalg::NotPositiveDefinite;
use crate::optimize::{
    ActiveSetSettings, ActiveSetSolver, LoopRedundancy, MuscleModel, MuscleSolution, MuscleStatus,
};
use hilc_compiler::{CompiledModel, Data, Stage};

/// What one inverse-dynamics step found.
#[derive(Clone, Debug)]
pub struct InverseStep {
    /// τ_needed (f): the generalised force the motion needs beyond gravity,
    /// ligaments, contacts and τ̄f (see the module docs) — the net joint
    /// torques of classic inverse dynamics.
    pub net_torques: Vec<f64>,
    /// τm (f): the generalised force the muscles supply.
    pub muscle_torques: Vec<f64>,
    /// λc (b_c): the loop-closure forces.
    pub multipliers: Vec<f64>,
    /// Activations, reserves, status, KKT residual of stage 2.
    pub recruitment: MuscleSolution,
    /// Muscle tensions a_j F_j (n), N.
    pub muscle_forces: Vec<f64>,
    /// f^r (b_z): the reaction of the artificial joint along each measured
    /// coordinate (see the module docs).
    pub reaction: Vec<f64>,
}

/// The workspace of inverse dynamics for one model.
pub struct InverseDynamics {
    f: usize,
    bz: usize,
    n: usize,
    stage1: LoopRedundancy,
    stage2: ActiveSetSolver,
    /// R = Jᵀ B C, f×n row-major.
    torque_per_activation: Vec<f64>,
    needed: Vec<f64>,
    result: InverseStep,
    timing: StepTiming,
}

/// Compute time of the parts of the last [`InverseDynamics::step`], ns.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct StepTiming {
    /// The compiled model: position, velocity and acceleration stages and
    /// the torques the motion needs.
    pub model: f64,
    /// Stage 1, the loop redundancy.
    pub stage1: f64,
    /// Stage 2, the muscle recruitment.
    pub stage2: f64,
    /// The reactions f^r.
    pub reactions: f64,
}

impl InverseDynamics {
    /// Sizes everything for `model`; the recruitment weights O are the
    /// muscles' `weight`s at the parameters of `data`.
    pub fn new(
        model: &CompiledModel,
        data: &mut Data,
        evaluator: &mut Evaluator,
    ) -> InverseDynamics {
        let f = model.free_count();
        let bc = model.constraint_count();
        let bz = model.names().measured_coords.len();
        let n = model.layout().muscles.len();
        model.run_stage(Stage::Position, data, evaluator.engine());
        let weights: Vec<f64> = model
            .layout()
            .muscles
            .iter()
            .map(|m| data.slice(m.weight)[0])
            .map(|w| if w > 0.0 && w.is_finite() { w } else { 1.0 })
            .collect();
        let muscle_model = MuscleModel::new(f, n, &weights, None)
            .unwrap_or_else(|_| MuscleModel::unweighted(f, n));
        InverseDynamics {
            f,
            bz,
            n,
            stage1: LoopRedundancy::new(f, bc),
            stage2: ActiveSetSolver::new(&muscle_model, ActiveSetSettings::default()),
            torque_per_activation: vec![0.0; f * n],
            needed: vec![0.0; f],
            result: InverseStep {
                net_torques: vec![0.0; f],
                muscle_torques: vec![0.0; f],
                multipliers: vec![0.0; bc],
                recruitment: MuscleSolution::new(f, n),
                muscle_forces: vec![0.0; n],
                reaction: vec![0.0; bz],
            },
            timing: StepTiming::default(),
        }
    }

    /// How long the parts of the last step took.
    pub fn last_timing(&self) -> StepTiming {
        self.timing
    }

    /// Solves one step at the state (t, q, q̇, z̄, parameters) and q̈ already
    /// set in `data` (`Data::set_qdd`), with the measured torques τ̄f
    /// (`applied`, f) on the right-hand side.
    /// The last step's result (zeros before the first).
    pub fn last(&self) -> &InverseStep {
        &self.result
    }

    pub fn step(
        &mut self,
        model: &CompiledModel,
        data: &mut Data,
        evaluator: &mut Evaluator,
        applied: &[f64],
    ) -> Result<&InverseStep, DynamicsError> {
        let (f, bz, n) = (self.f, self.bz, self.n);
        let started = std::time::Instant::now();
        model.run(data, evaluator.engine());
        model.run_stage(Stage::Acceleration, data, evaluator.engine());
        let (m, qdd) = (model.mass_matrix(data), data.qdd());
        let (tc, tg, tl) = (model.tau_c(data), model.tau_g(data), model.tau_l(data));
        let contact = model.tau_contact(data);
        for i in 0..f {
            let inertial: f64 = (0..f).map(|j| m[i * f + j] * qdd[j]).sum();
            self.needed[i] = inertial + tc[i] - tg[i] - tl[i] - contact[i] - applied[i];
        }
        let r = &mut self.result;
        r.net_torques.copy_from_slice(&self.needed);
        let t_model = started.elapsed();
        self.stage1
            .solve(
                model.loop_jacobian(data),
                &self.needed,
                &mut r.muscle_torques,
                &mut r.multipliers,
            )
            .map_err(DynamicsError::SingularConstraints)?;
        let t_stage1 = started.elapsed();
        for (j, slots) in model.layout().muscles.iter().enumerate() {
            let arms = data.slice(slots.moment_arms);
            let max_force = data.slice(slots.max_force)[0];
            for i in 0..f {
                self.torque_per_activation[i * n + j] = arms[i] * max_force;
            }
        }
        let status = self.stage2.solve(
            &self.torque_per_activation,
            &r.muscle_torques,
            &mut r.recruitment,
        );
        let t_stage2 = started.elapsed();
        if status == MuscleStatus::NumericalFailure {
            return Err(DynamicsError::SingularConstraints(NotPositiveDefinite {
                row: 0,
                pivot: f64::NAN,
            }));
        }
        // Reactions: Q_z − Σ a_j F_j (−∂L_j/∂z) − G_zᵀ λc.
        r.reaction.copy_from_slice(model.reaction(data));
        for (j, slots) in model.layout().muscles.iter().enumerate() {
            let force = r.recruitment.activations[j] * data.slice(slots.max_force)[0];
            r.muscle_forces[j] = force;
            let arms_z = data.slice(slots.measured_moment_arms);
            for k in 0..bz {
                r.reaction[k] -= force * arms_z[k];
            }
        }
        let g_z = model.loop_jacobian_measured(data);
        for k in 0..bz {
            r.reaction[k] -= (0..r.multipliers.len())
                .map(|c| g_z[c * bz + k] * r.multipliers[c])
                .sum::<f64>();
        }
        let t_end = started.elapsed();
        let ns = |d: std::time::Duration| d.as_secs_f64() * 1e9;
        self.timing = StepTiming {
            model: ns(t_model),
            stage1: ns(t_stage1 - t_model),
            stage2: ns(t_stage2 - t_stage1),
            reactions: ns(t_end - t_stage2),
        };
        if r.reaction
            .iter()
            .chain(&r.muscle_torques)
            .all(|v| v.is_finite())
        {
            Ok(&self.result)
        } else {
            Err(DynamicsError::NotFinite)
        }
    }
}
