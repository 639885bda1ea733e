//! The worst loop-constraint violation of a motion, before it runs.

use super::InverseRun;
use super::run::motion_step;
use crate::forward::Evaluator;
use hilc_compiler::{CompiledModel, Stage};

/// The worst loop-constraint violation of a motion.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopViolation {
    /// Motion time of the worst sample, s.
    pub time: f64,
    /// Index of the worst constraint (the model's `hold` order).
    pub constraint: usize,
    /// Its residual g_c (m or rad).
    pub residual: f64,
}

/// Evaluates the loop residuals g at every sample of `run.motion` (each
/// computed in turn, none kept) and returns the worst one (`None` for a
/// model without loops). Not real-time.
pub fn worst_loop_violation(model: &CompiledModel, run: &InverseRun) -> Option<LoopViolation> {
    if model.constraint_count() == 0 {
        return None;
    }
    let mut data = model.new_data();
    let mut evaluator = Evaluator::Jit;
    let f = model.free_count();
    let (mut q, mut qd, mut qdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
    let mut worst: Option<LoopViolation> = None;
    for i in 0..run.motion.n_samples() {
        let t = motion_step(run, i, &mut q, &mut qd, &mut qdd);
        data.set_time(t);
        data.set_q(&q);
        data.set_z(&run.measured);
        model.run_stage(Stage::Position, &mut data, evaluator.engine());
        for (c, &g) in model.loop_residual(&data).iter().enumerate() {
            let worse = match &worst {
                None => true,
                Some(w) => !(g.abs() <= w.residual.abs()),
            };
            if worse {
                worst = Some(LoopViolation {
                    time: t,
                    constraint: c,
                    residual: g,
                });
            }
        }
    }
    worst
}
