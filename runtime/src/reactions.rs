//! Completing the reactions with what only a runtime knows — the muscle
//! tensions F_j and the loop forces λc — and writing the outputs the
//! runtime owns ([`OutputSource::Runtime`]).
//!
//! - Measured coordinates (the artificial joint's constrained directions):
//!   `f^r = Q_z − Σ_j F_j (−∂L_j/∂z̄) − G_zᵀ λc` (`hilc_compiler::reactions`).
//! - Any joint named by a `reaction(J)` / `reaction_moment(J)` output:
//!   `w = W − Σ_j F_j (−∂L_j/∂ε) − G_εᵀ λc`, the wrench the parent exerts
//!   on everything the joint carries, force then moment about the joint
//!   point in the joint's axes (`compiler/src/joint_reactions.rs`); the
//!   output is `transform · w` in its own frame.
//!
//! In a forward run the muscles are passive (F = 0) and λc are the forward
//! dynamics' multipliers; in an inverse run both come from static
//! optimisation. Not included: applied torques τ̄f and reserve actuators.
//!
//! [`Reactions::complete`] allocates nothing.

use hilc_compiler::{CompiledModel, Data, OutputSource, RuntimeQuantity};

/// The completed wrenches of one model's joint reactions.
pub struct Reactions {
    /// 6 per entry of `Layout::joint_reactions`.
    wrenches: Vec<f64>,
    /// f^r (b_z).
    measured: Vec<f64>,
}

impl Reactions {
    pub fn new(model: &CompiledModel) -> Reactions {
        Reactions {
            wrenches: vec![0.0; 6 * model.layout().joint_reactions.len()],
            measured: vec![0.0; model.names().measured_coords.len()],
        }
    }

    /// Completes every reaction at the state in `data` (after the
    /// acceleration and outputs stages) with the muscle tensions `forces`
    /// (n, N) and loop forces `multipliers` (b_c), and writes every output
    /// the runtime owns: joint reactions, and — when `activations` is given
    /// — `activation(m)` and `force(m)`.
    pub fn complete(
        &mut self,
        model: &CompiledModel,
        data: &mut Data,
        activations: Option<&[f64]>,
        forces: &[f64],
        multipliers: &[f64],
    ) {
        let layout = model.layout();
        let bz = self.measured.len();
        self.measured.copy_from_slice(model.reaction(data));
        if tensed(forces) {
            for (slots, &f) in layout.muscles.iter().zip(forces) {
                for (m, a) in self.measured.iter_mut().zip(data.slice(slots.measured_moment_arms)) {
                    *m -= f * a;
                }
            }
        }
        let g_z = model.loop_jacobian_measured(data);
        for (c, lambda) in multipliers.iter().enumerate() {
            for k in 0..bz {
                self.measured[k] -= g_z[c * bz + k] * lambda;
            }
        }
        self.complete_outputs(model, data, activations, forces, multipliers);
    }

    /// [`Self::complete`] without f^r along the measured coordinates
    /// ([`Self::measured`] is left as it was): the joint reactions and the
    /// outputs the runtime owns only, for a run that has f^r already (an
    /// inverse step computes it for the rig).
    pub fn complete_outputs(
        &mut self,
        model: &CompiledModel,
        data: &mut Data,
        activations: Option<&[f64]>,
        forces: &[f64],
        multipliers: &[f64],
    ) {
        let layout = model.layout();
        let tensed = tensed(forces);
        for (r, slots) in layout.joint_reactions.iter().enumerate() {
            let w = &mut self.wrenches[6 * r..6 * r + 6];
            w.copy_from_slice(data.slice(slots.wrench));
            if tensed {
                // Σ_j F_j · arms_j, six sums side by side (a vector
                // register's worth), then taken from W.
                let mut pull = [0.0f64; 6];
                for (arms, &f) in data.slice(slots.muscle_arms).chunks_exact(6).zip(forces) {
                    for (p, a) in pull.iter_mut().zip(arms) {
                        *p += f * a;
                    }
                }
                for (w, p) in w.iter_mut().zip(pull) {
                    *w -= p;
                }
            }
            let g = data.slice(slots.constraint_jacobian);
            for (c, lambda) in multipliers.iter().enumerate() {
                for k in 0..6 {
                    w[k] -= g[6 * c + k] * lambda;
                }
            }
        }
        for (o, out) in layout.outputs.iter().enumerate() {
            let OutputSource::Runtime(q) = out.source else { continue };
            match q {
                RuntimeQuantity::JointReaction { reaction, moment, transform } => {
                    let Some(w) = self.wrenches.get(6 * reaction..6 * reaction + 6) else { continue };
                    let part = if moment { &w[3..] } else { &w[..3] };
                    let mut value = [0.0; 3];
                    let t = data.slice(transform);
                    for (row, v) in value.iter_mut().enumerate() {
                        *v = (0..3).map(|c| t[3 * row + c] * part[c]).sum();
                    }
                    data.output_mut(o).copy_from_slice(&value);
                }
                RuntimeQuantity::Activation(m) => {
                    if let Some(a) = activations.and_then(|a| a.get(m)) {
                        data.output_mut(o).fill(*a);
                    }
                }
                RuntimeQuantity::MuscleForce(m) => {
                    if activations.is_some()
                        && let Some(f) = forces.get(m)
                    {
                        data.output_mut(o).fill(*f);
                    }
                }
            }
        }
    }

    /// f^r along each measured coordinate, completed (b_z; N or N·m) by the
    /// last [`Self::complete`].
    pub fn measured(&self) -> &[f64] {
        &self.measured
    }

    /// The completed wrench of entry `r` of `Layout::joint_reactions`:
    /// force (N) then moment about the joint point (N·m), joint axes.
    pub fn wrench(&self, r: usize) -> &[f64] {
        &self.wrenches[6 * r..6 * r + 6]
    }
}

/// Whether any muscle pulls: without tension (a forward run's passive
/// muscles) the muscles add nothing; with it, every muscle's term is added,
/// a tension of zero included (no branch per muscle to mispredict).
fn tensed(forces: &[f64]) -> bool {
    forces.iter().any(|&f| f != 0.0)
}
