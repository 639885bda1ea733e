//! The fixed-step run loop of an inverse-dynamics scenario (`inverse motion
//! M`): a measured motion in, muscle activations, loop forces and the
//! reactions of the artificial joint out, every step.
//!
//! Per step k (sample k of the motion on the model step, [`InverseRun`]):
//! set t_k and q_k, q̇_k, q̈_k — the motion's splines evaluated at t_k, no
//! sample is stored (coordinates the motion does not prescribe hold their
//! initial value at rest) — and z̄ (held), run
//! [`InverseDynamics::step`] — stage 1, stage 2, reactions — then fill the
//! outputs the runtime owns (`activation(m)`, `force(m)` of a muscle) and
//! record the step. To a recording started with [`step_records`] (as `hilc
//! run` starts one) the step pushes one sample instead, from which the
//! writer thread makes the records, the outputs and the ligaments'
//! tensions computed there, bit for bit the same.
//!
//! Recorded topics ([`inverse_topics`], in [`TopicId`] order): `/state`
//! (q, q̇, q̈, z̄ as in a forward run), `/net_torques` (τ_needed, the
//! generalised force the motion needs, N·m or N), `/muscle_torques` (τm),
//! `/activations` and `/muscle_forces` (one field per muscle), `/reserves`
//! (the reserve actuators' torques, zero unless the step was infeasible),
//! `/ligament_forces` (when the model has ligaments), `/reactions` (f^r
//! along each measured coordinate, muscles and loops included), `/loops`
//! (when the model has loops: λc per constraint row, N for a `hold
//! translate`, N·m for a `hold rotate`, then the motion's residual g per
//! row, m or rad), `/outputs`, and `/status` (step compute time, ‖g‖ of the
//! motion, [`flags`], solver status code, KKT residual, iterations,
//! ‖reserves‖). The `step_time` recorded with step k is the whole compute
//! time of step k − 1 (0 with the first): the motion sample, the rig
//! exchange, both stages of static optimisation, the reactions, the
//! outputs (unless the writer makes them) and the pushes — a step's own is
//! known only once its records are queued, as in a forward run; waits of
//! an offline run for the writer are left out.
//!
//! A step whose stage 2 is infeasible is not an error: its reserves are
//! recorded and flagged ([`flags::RESERVES_USED`]) and the run goes on. A
//! step that cannot be solved at all (a singular loop Jacobian, a non-finite
//! result) ends the run with the reason, like a forward run's failure.
//!
//! Everything is allocated before the first step; the step allocates, locks
//! and prints nothing (`tests/tests/step_allocates_nothing.rs`).

use crate::forward::Evaluator;
use crate::integrate::State;
use crate::inverse::InverseDynamics;
use crate::motion::Motion;
use crate::optimize::MuscleStatus;
use crate::reactions::Reactions;
use crate::record::{
    Derive, PrivateInput, RecordSink, Topic, TopicId, field_name, sample_message_bytes,
};
use crate::rig::coupling::Coupling;
use crate::run::{
    ChannelUnits, InverseSummary, Mark, Pacing, Progress, RecordSteps, RigCommand, RunSummary,
    StepTimes, StopReason, flags, loops_topic, push, push_parts, residual_norm_unit, rig_cycle,
    rig_row_of_failed_step, rig_start, rig_stop, stop_event, time_ns,
};
use hilc_compiler::{CompiledModel, Data, Stage};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// What an inverse run does.
#[derive(Clone, Debug)]
pub struct InverseRun {
    /// The motion on the model's grid (`Trajectory::resample(step)`), in
    /// free-coordinate order; every sample is one step, evaluated from the
    /// motion's splines when the step runs.
    pub motion: Motion,
    /// q of the coordinates the motion does not prescribe (f).
    pub rest: Vec<f64>,
    /// z̄, held over the run (b_z).
    pub measured: Vec<f64>,
    /// Largest ‖g‖ a step may show before it is flagged
    /// ([`flags::LOOP_VIOLATED`]).
    pub loop_tolerance: f64,
    pub pacing: Pacing,
    /// Which steps record their samples, as
    /// [`crate::run::ForwardRun::record_steps`].
    pub record_steps: RecordSteps,
    /// Also time each recorded step's own recording work, as
    /// [`crate::run::ForwardRun::time_recording`].
    pub time_recording: bool,
}

/// Solver status codes of the `/status` topic's `solver` field.
pub fn status_code(status: MuscleStatus) -> f64 {
    match status {
        MuscleStatus::Solved => 0.0,
        MuscleStatus::InfeasibleWithReserves => 1.0,
        MuscleStatus::IterationLimit => 2.0,
        MuscleStatus::NumericalFailure => 3.0,
    }
}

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

/// t_i and q, q̇, q̈ of step `i` into buffers of the free-coordinate count:
/// the motion's sample `i`, the coordinates it does not prescribe at rest
/// (`run.rest`, q̇ = q̈ = 0). Allocates nothing.
fn motion_step(run: &InverseRun, i: usize, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> f64 {
    run.motion.row_into(i, q, qd, qdd);
    for k in 0..q.len() {
        if !run.motion.prescribed(k) {
            (q[k], qd[k], qdd[k]) = (run.rest[k], 0.0, 0.0);
        }
    }
    run.motion.time(i)
}

/// Topic ids of an inverse run, in the order [`inverse_topics`] lays out.
struct Ids {
    state: TopicId,
    net: TopicId,
    muscle_torques: TopicId,
    activations: TopicId,
    forces: TopicId,
    reserves: TopicId,
    ligaments: Option<TopicId>,
    reactions: Option<TopicId>,
    loops: Option<TopicId>,
    outputs: Option<TopicId>,
    status: TopicId,
    rig: TopicId,
    sequence: TopicId,
}

impl Ids {
    fn new(model: &CompiledModel) -> Ids {
        let mut next = 0u16;
        let mut take = |present: bool| {
            present.then(|| {
                next += 1;
                TopicId(next - 1)
            })
        };
        let mut always = || take(true).unwrap_or(TopicId(0));
        let (state, net, muscle_torques, activations, forces, reserves) =
            (always(), always(), always(), always(), always(), always());
        let layout = model.layout();
        let ligaments = take(!layout.ligaments.is_empty());
        let reactions = take(!model.names().measured_coords.is_empty());
        let loops = take(model.constraint_count() > 0);
        let outputs = take(!layout.outputs.is_empty());
        let status = take(true).unwrap_or(TopicId(0));
        let rig = take(true).unwrap_or(TopicId(0));
        let sequence = take(true).unwrap_or(TopicId(0));
        Ids {
            state,
            net,
            muscle_torques,
            activations,
            forces,
            reserves,
            ligaments,
            reactions,
            loops,
            outputs,
            status,
            rig,
            sequence,
        }
    }
}

/// The derivation that writes an inverse run's records on the recording's
/// writer thread (for [`crate::record::start_deriving`]; `hilc run`
/// records inverse runs so): the step pushes one sample on its private
/// input 0 — t, then the values of `/state`, `/net_torques`,
/// `/muscle_torques`, `/activations`, `/muscle_forces`, `/reserves`,
/// `/reactions`, `/loops` and `/status` side by side, as the step has
/// them — and the derivation writes those topics from it, in the order a
/// step pushes them itself, with the two only the recording needs
/// computed there: `/ligament_forces` and `/outputs` (the outputs stage,
/// then the joint reactions, activations and forces the runtime fills).
/// One push in the step instead of a dozen, and none of that work.
///
/// The records are the step's own bit for bit: the values are copied, and
/// the derived ones come from the same compiled code run on a workspace
/// of the derivation's own at the step's t (exact, not the nanoseconds of
/// the record's time), q, q̇, q̈, z̄, activations, muscle forces and
/// multipliers — everything the step computes them from. A run whose sink
/// has that private input, of that width ([`RecordSink::private_topic`]),
/// pushes so; any other records topic by topic itself.
pub fn step_records(model: Arc<CompiledModel>) -> Box<dyn Derive> {
    let (f, bz, bc) = (
        model.free_count(),
        model.names().measured_coords.len(),
        model.constraint_count(),
    );
    let ids = Ids::new(&model);
    let topics = inverse_topics(&model, &ChannelUnits::default());
    let width = |id: TopicId| topics.get(usize::from(id.0)).map_or(0, |t| t.fields.len());
    // The step's sample: t, then the pushed topics in order.
    let mut at = 1;
    let mut take = |n: usize| {
        at += n;
        at - n..at
    };
    let state = take(width(ids.state));
    let pushed = [
        ids.net,
        ids.muscle_torques,
        ids.activations,
        ids.forces,
        ids.reserves,
    ]
    .map(|id| (id, take(width(id))));
    let reactions = take(bz);
    let loops = take(2 * bc);
    let status = take(width(ids.status));
    let mut records = vec![(ids.state, Source::Step(state.clone()))];
    records.extend(pushed.iter().map(|(id, r)| (*id, Source::Step(r.clone()))));
    records.extend(ids.ligaments.map(|id| (id, Source::Ligaments)));
    records.extend(ids.reactions.map(|id| (id, Source::Step(reactions))));
    records.extend(ids.loops.map(|id| (id, Source::Step(loops.clone()))));
    records.extend(ids.outputs.map(|id| (id, Source::Outputs)));
    records.push((ids.status, Source::Step(status)));
    let message_bytes = records
        .iter()
        .map(|(id, _)| sample_message_bytes(width(*id)))
        .sum();
    Box::new(StepRecords {
        data: model.new_data(),
        reactions: Reactions::new(&model),
        ligament_forces: LigamentForces::new(&model),
        step: vec![0.0; at],
        q: 1..1 + f,
        qd: 1 + f..1 + 2 * f,
        qdd: 1 + 2 * f..1 + 3 * f,
        z: 1 + 3 * f..1 + 3 * f + bz,
        activations: pushed[2].1.clone(),
        forces: pushed[3].1.clone(),
        multipliers: loops.start..loops.start + bc,
        records,
        message_bytes,
        model,
    })
}

/// Where a record of [`StepRecords`] comes from.
enum Source {
    /// Values of the step's sample.
    Step(std::ops::Range<usize>),
    Ligaments,
    Outputs,
}

/// See [`step_records`].
struct StepRecords {
    model: Arc<CompiledModel>,
    data: Data,
    reactions: Reactions,
    ligament_forces: LigamentForces,
    /// The last sample: t, then the records' values.
    step: Vec<f64>,
    q: std::ops::Range<usize>,
    qd: std::ops::Range<usize>,
    qdd: std::ops::Range<usize>,
    z: std::ops::Range<usize>,
    activations: std::ops::Range<usize>,
    forces: std::ops::Range<usize>,
    multipliers: std::ops::Range<usize>,
    /// The records it writes, in the order a step pushes them.
    records: Vec<(TopicId, Source)>,
    message_bytes: u64,
}

impl Derive for StepRecords {
    fn inputs(&self) -> Vec<PrivateInput> {
        // None for a step too wide for a record: the loop then pushes the
        // topics itself.
        u16::try_from(self.step.len()).map_or(Vec::new(), |width| {
            vec![PrivateInput {
                width,
                message_bytes: self.message_bytes,
            }]
        })
    }

    fn take(&mut self, input: usize, values: &[f64]) -> usize {
        if input != 0 || values.len() != self.step.len() {
            return 0;
        }
        self.step.copy_from_slice(values);
        // The step's sequence: its model evaluation, then the outputs and
        // what the runtime fills of them.
        let (model, data, step) = (&*self.model, &mut self.data, &self.step);
        data.set_time(step[0]);
        data.set_q(&step[self.q.clone()]);
        data.set_qd(&step[self.qd.clone()]);
        data.set_qdd(&step[self.qdd.clone()]);
        data.set_z(&step[self.z.clone()]);
        model.run(data, Evaluator::Jit.engine());
        model.run_stage(Stage::Acceleration, data, Evaluator::Jit.engine());
        if !model.layout().outputs.is_empty() {
            model.run_stage(Stage::Outputs, data, Evaluator::Jit.engine());
            let (activations, forces, multipliers) = (
                &step[self.activations.clone()],
                &step[self.forces.clone()],
                &step[self.multipliers.clone()],
            );
            self.reactions
                .complete_outputs(data, Some(activations), forces, multipliers);
        }
        self.ligament_forces.fill(model, data);
        self.records.len()
    }

    fn derived(&self, k: usize) -> (TopicId, &[f64]) {
        let (topic, source) = &self.records[k];
        let values = match source {
            Source::Step(r) => &self.step[r.clone()],
            Source::Ligaments => &self.ligament_forces.0,
            Source::Outputs => self.data.slice(self.model.layout().all_outputs),
        };
        (*topic, values)
    }
}

/// The ligaments' tensions, the one record whose values are not side by
/// side somewhere already (the others are pushed from where they are).
struct LigamentForces(Vec<f64>);

impl LigamentForces {
    fn new(model: &CompiledModel) -> LigamentForces {
        LigamentForces(vec![0.0; model.layout().ligaments.len()])
    }

    /// Takes them from `data` (after the step).
    fn fill(&mut self, model: &CompiledModel, data: &Data) -> &[f64] {
        for (l, slots) in model.layout().ligaments.iter().enumerate() {
            self.0[l] = data.slice(slots.force)[0];
        }
        &self.0
    }
}

/// The topics an inverse run records (see the module docs), with the loop
/// rows' units unknown; [`inverse_topics_with_loops`] is the same with them.
pub fn inverse_topics(model: &CompiledModel, units: &ChannelUnits) -> Vec<Topic> {
    inverse_topics_with_loops(model, units, &[])
}

/// The topics an inverse run records (see the module docs); `loop_units`
/// as for [`crate::run::topics_with_loops`].
pub fn inverse_topics_with_loops(
    model: &CompiledModel,
    units: &ChannelUnits,
    loop_units: &[String],
) -> Vec<Topic> {
    let forward = crate::run::topics_with_loops(model, units, loop_units);
    let find = |name: &str| forward.iter().find(|t| t.name == name).cloned();
    let names = model.names();
    let unit = |i: usize| {
        units
            .free
            .get(i)
            .cloned()
            .unwrap_or_else(|| "1".to_string())
    };
    let force_unit = |i: usize| {
        if unit(i) == "m" {
            "N".to_string()
        } else {
            "N*m".to_string()
        }
    };
    let per_coord = |topic: &str| {
        Topic::new(
            topic,
            names
                .free_coords
                .iter()
                .enumerate()
                .map(|(i, n)| (field_name(n), force_unit(i))),
        )
    };
    let muscles = &names.muscles;
    let mut topics = Vec::new();
    topics.extend(find("/state"));
    topics.push(per_coord("/net_torques"));
    topics.push(per_coord("/muscle_torques"));
    topics.push(Topic::new(
        "/activations",
        muscles.iter().map(|m| (field_name(m), "1".to_string())),
    ));
    topics.push(Topic::new(
        "/muscle_forces",
        muscles.iter().map(|m| (field_name(m), "N".to_string())),
    ));
    topics.push(per_coord("/reserves"));
    if !names.ligaments.is_empty() {
        topics.push(Topic::new(
            "/ligament_forces",
            names
                .ligaments
                .iter()
                .map(|l| (field_name(l), "N".to_string())),
        ));
    }
    topics.extend(find("/reactions"));
    if model.constraint_count() > 0 {
        topics.push(loops_topic(model.constraint_count(), loop_units));
    }
    topics.extend(find("/outputs"));
    topics.push(Topic::new(
        "/status",
        [
            ("step_time", "s".to_string()),
            (
                "constraint_error",
                residual_norm_unit(model.constraint_count(), loop_units),
            ),
            ("flags", "1".to_string()),
            ("solver", "1".to_string()),
            ("kkt_residual", "1".to_string()),
            ("iterations", "1".to_string()),
            ("reserve_norm", "N*m".to_string()),
        ]
        .map(|(n, u)| (n.to_string(), u)),
    ));
    topics
}

/// Runs `run` on `model`, recording every step into `sink` (topics from
/// [`inverse_topics`]) if given.
pub fn run_inverse(
    model: &CompiledModel,
    run: &InverseRun,
    sink: Option<&mut RecordSink>,
    stop: &AtomicBool,
    progress: &Progress,
) -> RunSummary {
    run_inverse_coupled(model, run, None, sink, stop, progress)
}

/// [`run_inverse`] coupled to a rig: the start-up sequence towards the
/// motion's first pose and reaction, one exchange per step (the command
/// from the last step; z̄ into the kinematics, τ̄f into the torques the
/// muscles must supply), the stop sequence; topics [`inverse_topics`] then
/// [`crate::run::rig_topics`].
pub fn run_inverse_coupled(
    model: &CompiledModel,
    run: &InverseRun,
    mut coupling: Option<&mut Coupling>,
    mut sink: Option<&mut RecordSink>,
    stop: &AtomicBool,
    progress: &Progress,
) -> RunSummary {
    let f = model.free_count();
    let bz = model.names().measured_coords.len();
    let ids = Ids::new(model);
    let mut data = model.new_data();
    let mut evaluator = Evaluator::Jit;
    data.set_q(&run.rest);
    data.set_z(&run.measured);
    let mut solver = InverseDynamics::new(model, &mut data, &mut evaluator);
    let mut reactions = Reactions::new(model);
    let mut applied = vec![0.0; f];
    let mut measured = run.measured.clone();
    let mut last_reaction = vec![0.0; bz];
    let mut rig_flags_before = 0u32;
    let (mut q, mut qd, mut qdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
    let mut ligament_forces = LigamentForces::new(model);
    let mut status = [0.0; 7];
    // The step's records made by the writer from one sample on this input
    // (`step_records`): t and the pushed topics' values side by side.
    let step_width = {
        let last = solver.last();
        let parts = [
            3 * f + bz,
            f,
            f,
            2 * last.muscle_forces.len(),
            last.recruitment.reserves.len(),
            bz,
            2 * model.constraint_count(),
            status.len(),
        ];
        1 + parts.iter().sum::<usize>()
    };
    let derived = sink.as_deref().and_then(|s| {
        s.private_topic(0)
            .filter(|&id| s.width(id) == Some(step_width))
    });
    let mut times = StepTimes::default();
    let mut unrecorded_times = StepTimes::default();
    let mut recorded_times = StepTimes::default();
    let mut times_less_recording = StepTimes::default();
    // The whole compute time of the last step, for the next one's /status.
    let mut last_step_ns = 0.0;
    let n = run.motion.n_samples();
    let mut steps = 0u64;
    let mut max_constraint_error = 0.0f64;
    let mut tally = InverseSummary::default();
    let mut t = if n > 0 { run.motion.time(0) } else { 0.0 };
    // Recording time starts at the motion's first sample, or at 0 for a
    // motion that starts before 0.
    let time_origin = t.min(0.0);
    let mut early: Option<StopReason> = None;
    if let Some(c) = coupling.as_deref_mut() {
        // The set-point the rig is loaded with: the motion's first step
        // without the rig.
        if n > 0 {
            motion_step(run, 0, &mut q, &mut qd, &mut qdd);
            data.set_time(t);
            data.set_q(&q);
            data.set_qd(&qd);
            data.set_qdd(&qdd);
            match solver.step(model, &mut data, &mut evaluator, &applied) {
                Ok(s) => last_reaction.copy_from_slice(&s.reaction),
                Err(e) => early = Some(StopReason::DynamicsFailed(e)),
            }
        }
        if early.is_none() {
            match rig_start(c, &q, &last_reaction, &mut sink, ids.sequence) {
                Ok(_) => {}
                Err(s) => early = Some(StopReason::Rig(s)),
            }
        }
    }
    let reason = if let Some(r) = early {
        r
    } else {
        loop {
            if steps as usize >= n {
                break StopReason::Completed;
            }
            if stop.load(Ordering::Relaxed) {
                break StopReason::Interrupted;
            }
            if sink.as_deref().is_some_and(RecordSink::writer_failed) {
                break StopReason::RecordingFailed;
            }
            let record = run.record_steps.records(steps);
            if let Some(c) = coupling.as_deref_mut() {
                // While the loop spins on the deadline: the compiled model runs
                // once at the last step's inputs (the step runs it again at its
                // own; the solvers' warm starts are not touched) and, before a
                // step that records, so do the outputs and the gathering of the
                // ligaments' tensions, and the recording's ring is warmed — so
                // that the step starts with its code and data in the cache.
                c.wait_for_cycle_then(|| {
                    model.run(&mut data, evaluator.engine());
                    model.run_stage(Stage::Acceleration, &mut data, evaluator.engine());
                    if let Some(s) = sink.as_deref_mut().filter(|_| record) {
                        if derived.is_none() {
                            let last = solver.last();
                            if ids.outputs.is_some() {
                                model.run_stage(Stage::Outputs, &mut data, evaluator.engine());
                                reactions.complete_outputs(
                                    &mut data,
                                    Some(&last.recruitment.activations),
                                    &last.muscle_forces,
                                    &last.multipliers,
                                );
                            }
                            ligament_forces.fill(model, &data);
                        }
                        s.prepare();
                    }
                });
            }
            let started = Mark::now(sink.as_deref());
            t = motion_step(run, steps as usize, &mut q, &mut qd, &mut qdd);
            if let Some(c) = coupling.as_deref_mut() {
                if let Err(stop) = rig_cycle(
                    c,
                    RigCommand {
                        t: t - time_origin,
                        q: &q,
                        qd: &qd,
                        reaction: &last_reaction,
                    },
                    &mut sink,
                    ids.rig,
                    run.pacing,
                    &mut rig_flags_before,
                    record,
                ) {
                    break StopReason::Rig(stop);
                }
                measured.copy_from_slice(c.measured());
                applied.copy_from_slice(c.applied());
            }
            data.set_time(t);
            data.set_q(&q);
            data.set_qd(&qd);
            data.set_qdd(&qdd);
            data.set_z(&measured);
            let solved = match solver.step(model, &mut data, &mut evaluator, &applied) {
                Ok(s) => s,
                Err(e) => {
                    rig_row_of_failed_step(
                        &mut sink,
                        coupling.as_deref(),
                        run.pacing,
                        ids.rig,
                        t - time_origin,
                        record,
                    );
                    break StopReason::DynamicsFailed(e);
                }
            };
            let constraint_error = model
                .loop_residual(&data)
                .iter()
                .map(|g| g * g)
                .sum::<f64>()
                .sqrt();
            max_constraint_error = max_constraint_error.max(constraint_error);
            last_reaction.copy_from_slice(&solved.reaction);
            let r = &solved.recruitment;
            match r.status {
                MuscleStatus::Solved => tally.solved += 1,
                MuscleStatus::InfeasibleWithReserves => tally.with_reserves += 1,
                MuscleStatus::IterationLimit => tally.iteration_limit += 1,
                MuscleStatus::NumericalFailure => tally.numerical_failures += 1,
            }
            tally.max_kkt = tally.max_kkt.max(r.kkt.max());
            tally.max_reserve_norm = tally.max_reserve_norm.max(r.reserve_norm);
            let mut step_flags = 0u32;
            if r.infeasible {
                step_flags |= flags::RESERVES_USED;
            }
            if r.status == MuscleStatus::IterationLimit {
                step_flags |= flags::SOLVER_LIMIT;
            }
            if !(constraint_error <= run.loop_tolerance) {
                step_flags |= flags::LOOP_VIOLATED;
                tally.loop_violations += 1;
            }
            // The recording's own work: the outputs, which nothing else needs
            // (unless the writer derives them), and the records.
            let recording_started =
                (run.time_recording && sink.is_some()).then(|| Mark::now(sink.as_deref()));
            let status_row = |status: &mut [f64; 7], step_flags: u32| {
                status[0] = last_step_ns * 1e-9;
                status[1] = constraint_error;
                status[2] = f64::from(step_flags);
                status[3] = status_code(r.status);
                status[4] = r.kkt.max();
                status[5] = f64::from(r.iterations);
                status[6] = r.reserve_norm;
            };
            if let (Some(sink), Some(input)) = (sink.as_deref_mut().filter(|_| record), derived) {
                // One sample for the writer to make the step's records of
                // (`step_records`); the drop flag as of the steps before, since
                // this step's records go or stay together.
                if sink.dropped() > 0 {
                    step_flags |= flags::RECORD_DROPPED;
                }
                status_row(&mut status, step_flags);
                let ns = time_ns(t - time_origin);
                let values: [&[f64]; 14] = [
                    &[t],
                    &q,
                    &qd,
                    &qdd,
                    &measured,
                    &solved.net_torques,
                    &solved.muscle_torques,
                    &r.activations,
                    &solved.muscle_forces,
                    &r.reserves,
                    &solved.reaction,
                    &solved.multipliers,
                    model.loop_residual(&data),
                    &status,
                ];
                push_parts(sink, run.pacing, input, ns, &values);
                if let Some(c) = coupling.as_deref() {
                    push(sink, run.pacing, ids.rig, ns, c.record());
                }
            } else if let Some(sink) = sink.as_deref_mut().filter(|_| record) {
                if ids.outputs.is_some() {
                    model.run_stage(Stage::Outputs, &mut data, evaluator.engine());
                    reactions.complete_outputs(
                        &mut data,
                        Some(&r.activations),
                        &solved.muscle_forces,
                        &solved.multipliers,
                    );
                }
                let (ns, pacing) = (time_ns(t - time_origin), run.pacing);
                push_parts(sink, pacing, ids.state, ns, &[&q, &qd, &qdd, &measured]);
                push(sink, pacing, ids.net, ns, &solved.net_torques);
                push(sink, pacing, ids.muscle_torques, ns, &solved.muscle_torques);
                push(sink, pacing, ids.activations, ns, &r.activations);
                push(sink, pacing, ids.forces, ns, &solved.muscle_forces);
                push(sink, pacing, ids.reserves, ns, &r.reserves);
                if let Some(topic) = ids.ligaments {
                    push(sink, pacing, topic, ns, ligament_forces.fill(model, &data));
                }
                if let Some(topic) = ids.reactions {
                    push(sink, pacing, topic, ns, &solved.reaction);
                }
                if let Some(topic) = ids.loops {
                    push_parts(
                        sink,
                        pacing,
                        topic,
                        ns,
                        &[&solved.multipliers, model.loop_residual(&data)],
                    );
                }
                if let Some(topic) = ids.outputs {
                    push(
                        sink,
                        pacing,
                        topic,
                        ns,
                        data.slice(model.layout().all_outputs),
                    );
                }
                if sink.dropped() > 0 {
                    step_flags |= flags::RECORD_DROPPED;
                }
                status_row(&mut status, step_flags);
                push(sink, pacing, ids.status, ns, &status);
                if let Some(c) = coupling.as_deref() {
                    push(sink, pacing, ids.rig, ns, c.record());
                }
            }
            let ended = Mark::now(sink.as_deref());
            let recording_took = recording_started.map(|m| m.until(ended).as_secs_f64() * 1e9);
            steps += 1;
            let ns = started.until(ended).as_secs_f64() * 1e9;
            last_step_ns = ns;
            times.add(ns);
            // Compared, the steps that record or not as the step before.
            let settled = sink.is_some() && run.record_steps.settled(steps - 1);
            if settled && !record {
                unrecorded_times.add(ns);
            }
            if settled && record {
                recorded_times.add(ns);
            }
            if let Some(took) = recording_took.filter(|_| settled && record) {
                times_less_recording.add(ns - took);
            }
            // The step's records are queued: the writer takes them while the
            // loop waits for the next cycle (after the step time is taken).
            if run.pacing == Pacing::RealTime
                && let Some(s) = sink.as_deref_mut().filter(|_| record)
            {
                s.nudge();
            }
            progress.set(steps, t);
        }
    };
    let reason = crate::run::explained(reason, coupling.as_deref());
    let dropped_records = sink.as_deref().map_or(0, RecordSink::dropped);
    stop_event(&mut sink, t - time_origin, &reason);
    if let Some(c) = coupling.as_deref_mut() {
        rig_stop(c, reason.code(), &mut sink, ids.sequence, t - time_origin);
    }
    RunSummary {
        steps,
        time: t,
        reason,
        step_times: times,
        unrecorded_step_times: unrecorded_times,
        recorded_step_times: recorded_times,
        step_times_less_recording: times_less_recording,
        dropped_records,
        max_constraint_error,
        state: State {
            t,
            q,
            qd,
            z: measured,
        },
        inverse: Some(tally),
        rig: coupling.as_deref().map(Coupling::stats),
    }
}
