//! Fixed-step integration of the forward dynamics.
//!
//! The state `(t, q, q̇)` advances by one step `h` with one of the
//! [`Integrator`]s; measured coordinates z̄ and applied generalised forces
//! are inputs held constant over the step. With loop closures the state is
//! projected back onto the constraints after every step
//! ([`crate::forward::Projection`]), on top of the Baumgarte terms inside
//! the accelerations — so `‖g‖` stays at round-off instead of drifting.
//!
//! [`Simulation::new`] allocates every buffer; [`Simulation::step`]
//! allocates nothing.

use crate::forward::{
    Baumgarte, DynamicsError, Evaluator, ForwardDynamics, Projection, RATE_BOUND, STATE_BOUND,
};
use hilc_compiler::{CompiledModel, Data, Stage};

/// The fixed-step schemes, as a scenario names them (defined with the
/// model; `LinearImplicitEuler` uses
/// [`ForwardDynamics::linear_implicit_accelerations`]).
pub use hilc_compiler::Integrator;

/// The small, recordable state of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Model time, s.
    pub t: f64,
    /// Free coordinates (rad or m).
    pub q: Vec<f64>,
    /// Their rates.
    pub qd: Vec<f64>,
    /// Measured coordinates z̄ (rad or m).
    pub z: Vec<f64>,
}

/// A model being integrated: the state, the model's data buffer and every
/// scratch buffer.
pub struct Simulation<'m> {
    model: &'m CompiledModel,
    data: Data,
    evaluator: Evaluator,
    dynamics: ForwardDynamics,
    projection: Projection,
    integrator: Integrator,
    state: State,
    /// q̈ at the start of the last step.
    qdd: Vec<f64>,
    /// Applied generalised forces (f), held over a step.
    applied: Vec<f64>,
    /// ‖g‖ after the last step.
    constraint_error: f64,
    // Runge–Kutta stages.
    q0: Vec<f64>,
    v0: Vec<f64>,
    kq: [Vec<f64>; 4],
    kv: [Vec<f64>; 4],
    tmp_q: Vec<f64>,
    tmp_v: Vec<f64>,
}

impl<'m> Simulation<'m> {
    /// Starts at t = 0 in the model's initial pose at rest, z̄ = 0.
    pub fn new(
        model: &'m CompiledModel,
        integrator: Integrator,
        evaluator: Evaluator,
    ) -> Simulation<'m> {
        let f = model.free_count();
        let bz = model.names().measured_coords.len();
        let mut data = model.new_data();
        let state = State {
            t: 0.0,
            q: model.initial_q().to_vec(),
            qd: vec![0.0; f],
            z: vec![0.0; bz],
        };
        data.set_time(0.0);
        data.set_q(&state.q);
        data.set_qd(&state.qd);
        data.set_z(&state.z);
        Simulation {
            model,
            data,
            evaluator,
            dynamics: ForwardDynamics::new(model),
            projection: Projection::new(model),
            integrator,
            state,
            qdd: vec![0.0; f],
            applied: vec![0.0; f],
            constraint_error: 0.0,
            q0: vec![0.0; f],
            v0: vec![0.0; f],
            kq: std::array::from_fn(|_| vec![0.0; f]),
            kv: std::array::from_fn(|_| vec![0.0; f]),
            tmp_q: vec![0.0; f],
            tmp_v: vec![0.0; f],
        }
    }

    pub fn model(&self) -> &'m CompiledModel {
        self.model
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the state (q, q̇ of length f, z̄ of length b_z).
    pub fn set_state(&mut self, state: &State) {
        self.state.t = state.t;
        self.state.q.copy_from_slice(&state.q);
        self.state.qd.copy_from_slice(&state.qd);
        self.state.z.copy_from_slice(&state.z);
    }

    /// The model's data buffer, evaluated at the state of the last
    /// [`Simulation::evaluate`] or at the end of the last step.
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Mutable access for parameters (`Data::set_param`).
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }

    /// Sets the measured coordinates z̄ for the next step.
    pub fn set_measured(&mut self, z: &[f64]) {
        self.state.z.copy_from_slice(z);
    }

    /// The applied generalised forces (f) of the current step.
    pub fn applied(&self) -> &[f64] {
        &self.applied
    }

    /// The applied generalised forces (f) for the next step.
    pub fn applied_mut(&mut self) -> &mut [f64] {
        &mut self.applied
    }

    /// q̈ at the start of the last step (or of the last [`Simulation::evaluate`]).
    pub fn accelerations(&self) -> &[f64] {
        &self.qdd
    }

    /// The loop-closure multipliers λ of the last evaluation.
    pub fn multipliers(&self) -> &[f64] {
        self.dynamics.multipliers()
    }

    /// ‖g‖ after the last step.
    pub fn constraint_error(&self) -> f64 {
        self.constraint_error
    }

    /// The Baumgarte gains of the loop constraints (α, β in 1/s), to change
    /// before a step (`α = β = 0` turns them off).
    pub fn baumgarte_mut(&mut self) -> &mut Baumgarte {
        &mut self.dynamics.baumgarte
    }

    /// The projection after each step, to tune or turn off
    /// ([`Projection::enabled`]) before a step.
    pub fn projection_mut(&mut self) -> &mut Projection {
        &mut self.projection
    }

    /// Evaluates the model and q̈ at the current state (as the start of a
    /// step does).
    pub fn evaluate(&mut self) -> Result<(), DynamicsError> {
        let Simulation {
            model,
            data,
            evaluator,
            dynamics,
            state,
            qdd,
            applied,
            ..
        } = self;
        accelerations_at(
            model, data, evaluator, dynamics, applied, state.t, &state.q, &state.qd, &state.z, qdd,
        )
    }

    /// After [`Simulation::evaluate`]: the reactions along the measured
    /// coordinates (acceleration stage, with the q̈ just computed) and the
    /// model's outputs (outputs stage), read with
    /// [`CompiledModel::reaction`] and [`CompiledModel::output`] on
    /// [`Simulation::data`].
    pub fn evaluate_outputs(&mut self) {
        let Simulation {
            model,
            data,
            evaluator,
            qdd,
            ..
        } = self;
        data.set_qdd(qdd);
        model.run_stage(Stage::Acceleration, data, evaluator.engine());
        model.run_stage(Stage::Outputs, data, evaluator.engine());
    }

    /// Advances the state by one step `h` (s): [`Simulation::evaluate`]
    /// then [`Simulation::advance`].
    pub fn step(&mut self, h: f64) -> Result<(), DynamicsError> {
        self.evaluate()?;
        self.advance(h)
    }

    /// Advances the state by one step `h` (s) from the evaluation of
    /// [`Simulation::evaluate`] at the current state (which must have been
    /// the last one: a run records the evaluated state, then advances).
    pub fn advance(&mut self, h: f64) -> Result<(), DynamicsError> {
        let f = self.state.q.len();
        match self.integrator {
            Integrator::Euler => {
                for i in 0..f {
                    self.state.q[i] += h * self.state.qd[i];
                    self.state.qd[i] += h * self.qdd[i];
                }
            }
            Integrator::SemiImplicitEuler => {
                for i in 0..f {
                    self.state.qd[i] += h * self.qdd[i];
                    self.state.q[i] += h * self.state.qd[i];
                }
            }
            Integrator::Rk4 => self.rk4(h)?,
            Integrator::LinearImplicitEuler => {
                // `qdd` keeps the explicit accelerations of the evaluation
                // (what is recorded); the step uses the linearised ones.
                let Simulation {
                    model,
                    data,
                    evaluator,
                    dynamics,
                    applied,
                    tmp_v,
                    state,
                    ..
                } = self;
                dynamics
                    .linear_implicit_accelerations(model, data, evaluator, applied, h, tmp_v)?;
                for i in 0..f {
                    state.qd[i] += h * tmp_v[i];
                    state.q[i] += h * state.qd[i];
                }
            }
        }
        self.state.t += h;
        let Simulation {
            model,
            data,
            evaluator,
            projection,
            state,
            ..
        } = self;
        data.set_time(state.t);
        data.set_q(&state.q);
        data.set_qd(&state.qd);
        data.set_z(&state.z);
        self.constraint_error = projection.project(model, data, evaluator)?;
        if self.model.constraint_count() > 0 {
            self.state.q.copy_from_slice(self.data.q());
            self.state.qd.copy_from_slice(self.data.qd());
        }
        // A diverging run stops here, not first when it overflows.
        for (coordinate, (&q, &qd)) in self.state.q.iter().zip(&self.state.qd).enumerate() {
            for (rate, value, bound) in [(false, q, STATE_BOUND), (true, qd, RATE_BOUND)] {
                if !(value.abs() <= bound) {
                    return Err(DynamicsError::OutOfBounds {
                        coordinate,
                        rate,
                        value,
                    });
                }
            }
        }
        Ok(())
    }

    fn rk4(&mut self, h: f64) -> Result<(), DynamicsError> {
        let f = self.state.q.len();
        let t0 = self.state.t;
        self.q0.copy_from_slice(&self.state.q);
        self.v0.copy_from_slice(&self.state.qd);
        // Stage 1 is the evaluation at the start of the step.
        self.kq[0].copy_from_slice(&self.v0);
        self.kv[0].copy_from_slice(&self.qdd);
        for (stage, (c, weight_from)) in [(0.5, 0usize), (0.5, 1), (1.0, 2)].into_iter().enumerate()
        {
            let k = stage + 1;
            for i in 0..f {
                self.tmp_q[i] = self.q0[i] + c * h * self.kq[weight_from][i];
                self.tmp_v[i] = self.v0[i] + c * h * self.kv[weight_from][i];
            }
            let Simulation {
                model,
                data,
                evaluator,
                dynamics,
                state,
                applied,
                kv,
                tmp_q,
                tmp_v,
                ..
            } = self;
            accelerations_at(
                model,
                data,
                evaluator,
                dynamics,
                applied,
                t0 + c * h,
                tmp_q,
                tmp_v,
                &state.z,
                &mut kv[k],
            )?;
            self.kq[k].copy_from_slice(&self.tmp_v);
        }
        for i in 0..f {
            self.state.q[i] = self.q0[i]
                + h / 6.0
                    * (self.kq[0][i] + 2.0 * self.kq[1][i] + 2.0 * self.kq[2][i] + self.kq[3][i]);
            self.state.qd[i] = self.v0[i]
                + h / 6.0
                    * (self.kv[0][i] + 2.0 * self.kv[1][i] + 2.0 * self.kv[2][i] + self.kv[3][i]);
        }
        Ok(())
    }
}

#[allow(clippy::too_many_arguments)]
fn accelerations_at(
    model: &CompiledModel,
    data: &mut Data,
    evaluator: &mut Evaluator,
    dynamics: &mut ForwardDynamics,
    applied: &[f64],
    t: f64,
    q: &[f64],
    qd: &[f64],
    z: &[f64],
    qdd: &mut [f64],
) -> Result<(), DynamicsError> {
    data.set_time(t);
    data.set_q(q);
    data.set_qd(qd);
    data.set_z(z);
    dynamics.accelerations(model, data, evaluator, applied, qdd)
}
