//! Projection of a state onto the loop constraints after each step (the
//! drift the Baumgarte terms of [`super::ForwardDynamics`] leave).

use super::DynamicsError;
use super::Evaluator;
use crate::linalg::{cholesky_in_place, cholesky_solve, norm};
use hilc_compiler::{CompiledModel, Data, Stage};

/// Projection of a state onto the loop constraints, after a step.
///
/// Positions: Gauss–Newton steps `q ← q − Gᵀ (G Gᵀ)⁻¹ g` until
/// ‖g‖ ≤ `tolerance` (at most `max_iterations`); velocities: one exact
/// projection `q̇ ← q̇ − Gᵀ (G Gᵀ)⁻¹ ġ` onto `ġ = G q̇ + ∂g/∂t = 0`.
/// Allocation-free over the [`Projection`] workspace.
pub struct Projection {
    f: usize,
    bc: usize,
    /// Whether to project at all (default). Off, [`Projection::project`]
    /// only measures ‖g‖ and the Baumgarte terms alone hold the
    /// constraints — what the drift tests compare against.
    pub enabled: bool,
    pub tolerance: f64,
    pub max_iterations: usize,
    ggt: Vec<f64>,
    g: Vec<f64>,
    g_jac: Vec<f64>,
    mu: Vec<f64>,
    state: Vec<f64>,
}

impl Projection {
    pub fn new(model: &CompiledModel) -> Projection {
        let f = model.free_count();
        let bc = model.constraint_count();
        Projection {
            f,
            bc,
            enabled: true,
            tolerance: 1e-13,
            max_iterations: 5,
            ggt: vec![0.0; bc * bc],
            g: vec![0.0; bc],
            g_jac: vec![0.0; bc * f],
            mu: vec![0.0; bc],
            state: vec![0.0; f],
        }
    }

    /// μ = (G Gᵀ)⁻¹ rhs with G from `self.g_jac`; then `state -= Gᵀ μ`.
    fn correct(&mut self) -> Result<(), DynamicsError> {
        let (f, bc) = (self.f, self.bc);
        for i in 0..bc {
            for k in 0..bc {
                self.ggt[i * bc + k] = (0..f)
                    .map(|j| self.g_jac[i * f + j] * self.g_jac[k * f + j])
                    .sum();
            }
        }
        cholesky_in_place(&mut self.ggt, bc).map_err(DynamicsError::SingularConstraints)?;
        self.mu.copy_from_slice(&self.g);
        cholesky_solve(&self.ggt, bc, &mut self.mu);
        for j in 0..f {
            self.state[j] -= (0..bc)
                .map(|i| self.g_jac[i * f + j] * self.mu[i])
                .sum::<f64>();
        }
        Ok(())
    }

    /// Projects q and then q̇ in `data` onto the constraints (a no-op
    /// without loops). Returns ‖g‖ after the projection and leaves both
    /// stages of `data` evaluated at the projected state. When not
    /// [`Projection::enabled`], leaves the state as it is and returns its ‖g‖.
    pub fn project(
        &mut self,
        model: &CompiledModel,
        data: &mut Data,
        evaluator: &mut Evaluator,
    ) -> Result<f64, DynamicsError> {
        if self.bc == 0 {
            return Ok(0.0);
        }
        model.run_stage(Stage::Position, data, evaluator.engine());
        if !self.enabled {
            let residual = norm(model.loop_residual(data));
            model.run_stage(Stage::Velocity, data, evaluator.engine());
            return if residual.is_finite() {
                Ok(residual)
            } else {
                Err(DynamicsError::NotFinite)
            };
        }
        for _ in 0..self.max_iterations {
            if norm(model.loop_residual(data)) <= self.tolerance {
                break;
            }
            self.g.copy_from_slice(model.loop_residual(data));
            self.g_jac.copy_from_slice(model.loop_jacobian(data));
            self.state.copy_from_slice(data.q());
            self.correct()?;
            data.set_q(&self.state);
            model.run_stage(Stage::Position, data, evaluator.engine());
        }
        let residual = norm(model.loop_residual(data));
        model.run_stage(Stage::Velocity, data, evaluator.engine());
        self.g
            .copy_from_slice(data.slice(model.layout().constraint_rate));
        self.g_jac.copy_from_slice(model.loop_jacobian(data));
        self.state.copy_from_slice(data.qd());
        self.correct()?;
        data.set_qd(&self.state);
        model.run_stage(Stage::Velocity, data, evaluator.engine());
        if residual.is_finite() {
            Ok(residual)
        } else {
            Err(DynamicsError::NotFinite)
        }
    }
}
