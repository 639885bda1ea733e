//! The fixed-step run loop of a forward-dynamics scenario.
//!
//! Per step k: evaluate the model and q̈ at (t_k, q_k, q̇_k, z̄_k), record
//! that state (q, q̇, q̈, z̄, loop multipliers and residuals, status),
//! advance to k + 1.
//! The loop stops at the end of the scenario, when `stop` is raised (Ctrl-C)
//! or when the dynamics fail (a singular mass matrix, a non-finite state) —
//! always with the reason in the [`RunSummary`] and, when recording, as the
//! last event of the recording.
//!
//! Everything the loop needs is allocated before the first step: the step
//! allocates, locks and prints nothing (`tests/tests/step_allocates_nothing.rs`
//! counts). Progress leaves through atomics ([`Progress`]) that another
//! thread may read and print.

use crate::forward::DynamicsError;
use crate::integrate::{Integrator, Simulation, State};
use crate::record::{EVENT_TEXT_CAPACITY, RecordSink, Topic, TopicId, field_name};
use crate::rig::StopCode;
use crate::rig::coupling::{Coupling, Phase, RigStop, rig_flags};
use hilc_compiler::CompiledModel;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// What a forward run does.
#[derive(Clone, Debug)]
pub struct ForwardRun {
    /// Model step h, s.
    pub step: f64,
    /// Simulated duration, s.
    pub duration: f64,
    pub integrator: Integrator,
    /// The state at t = 0 (defaults to the model's initial pose at rest).
    pub initial: Option<State>,
    /// How the loop is paced, which decides what a full recorder queue does.
    pub pacing: Pacing,
    /// Which steps record their samples (events always): every scenario
    /// records each ([`RecordSteps::ALL`]).
    pub record_steps: RecordSteps,
    /// Also time each recorded step's own recording work
    /// ([`RunSummary::step_times_less_recording`]), at two clock reads more
    /// per step — every step, recorded or not, so that the two kinds differ
    /// by their recording only. The run bench does; runs otherwise not.
    pub time_recording: bool,
}

/// Which steps of a run record their samples (its events are always
/// recorded).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RecordSteps {
    /// Every `n`-th step, from the first.
    Every(u32),
    /// About half of the steps, in blocks of `len` consecutive steps (the
    /// k-th step in block ⌊k / len⌋), each block chosen by a hash of its
    /// number and `seed` — with `complement`, exactly the blocks the same
    /// seed leaves out, so that two runs, one of each, record every block
    /// once: for comparing steps that record with steps that do not under
    /// the same machine ([`RunSummary::unrecorded_step_times`] against
    /// [`RunSummary::recorded_step_times`]) — a choice no periodic
    /// disturbance can follow, as it can follow an alternation (at 1 kHz
    /// the kernel's 250 Hz tick falls on every fourth cycle at the same
    /// phase, so on one parity of steps only for a whole run). With `len` 1
    /// each step is its own coin toss and the writer works throughout; with
    /// longer blocks it is idle in the blocks that do not record, so the
    /// comparison takes in its work as well.
    Blocks {
        len: u32,
        seed: u64,
        complement: bool,
    },
}

impl RecordSteps {
    /// Every step.
    pub const ALL: RecordSteps = RecordSteps::Every(1);

    /// Whether step `k` (0 for the first) records.
    pub fn records(self, k: u64) -> bool {
        match self {
            RecordSteps::Every(n) => k.is_multiple_of(u64::from(n.max(1))),
            RecordSteps::Blocks {
                len,
                seed,
                complement,
            } => {
                // splitmix64's finaliser of the block number mixed with the
                // seed: the top bit is a fair coin for each block.
                let block = k / u64::from(len.max(1));
                let mut z = seed ^ block.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                ((z ^ (z >> 31)) >> 63 == 1) != complement
            }
        }
    }

    /// Whether step `k` records as the step before it does (or is the
    /// first): the steps a comparison of recorded and unrecorded steps
    /// keeps ([`RunSummary::recorded_step_times`],
    /// [`RunSummary::unrecorded_step_times`]). A step right after one that
    /// recorded may share the machine with the writer still writing that
    /// step's records, and one that starts recording after a pause finds
    /// the writer idle; left out of both sets — the same steps in a run
    /// and in its complement — the two cover the same steps of the run.
    pub fn settled(self, k: u64) -> bool {
        k == 0 || self.records(k) == self.records(k - 1)
    }
}

/// How a run is paced, which decides what the loop does when the recorder
/// falls behind.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// As fast as the computer allows (no rig, or a simulated rig in the
    /// same process): there is no deadline and a complete recording is
    /// worth more than speed, so the loop waits for the writer
    /// ([`RecordSink::push_waiting`]) instead of dropping — and waits, too,
    /// while a chunk's worth of records has not reached the operating
    /// system, which bounds what a SIGKILL loses as docs/recording.md states
    /// (see [`crate::record`]).
    Offline,
    /// Against a clock (a robot): the loop never waits; a record that finds
    /// the queue full is dropped, counted ([`RunSummary::dropped_records`]),
    /// flagged on `/status` ([`flags::RECORD_DROPPED`]) and noted on
    /// `/events` by the writer ([`crate::record::EVENT_RECORDS_DROPPED`]).
    RealTime,
}

/// Units of the recorded channels, which only the checked model knows.
#[derive(Clone, Debug, Default)]
pub struct ChannelUnits {
    /// Unit of each free coordinate (`rad` or `m`), in the compiled order.
    pub free: Vec<String>,
    /// Unit of each measured coordinate.
    pub measured: Vec<String>,
}

/// Progress of a run, written by the loop, readable from any thread.
///
/// Updated once per step after the step's records were handed to the
/// recorder: when [`Progress::time`] reads T, every record of the steps up
/// to T is in the recorder's queue (or was dropped and counted, in a
/// real-time run).
#[derive(Debug, Default)]
pub struct Progress {
    steps: AtomicU64,
    time_bits: AtomicU64,
}

impl Progress {
    /// Steps done so far (the state at [`Progress::time`] is the one after
    /// this many steps).
    pub fn steps(&self) -> u64 {
        self.steps.load(Ordering::Relaxed)
    }
    /// Model time of the last state evaluated and recorded, s.
    pub fn time(&self) -> f64 {
        f64::from_bits(self.time_bits.load(Ordering::Relaxed))
    }
    pub(crate) fn set(&self, steps: u64, t: f64) {
        self.steps.store(steps, Ordering::Relaxed);
        self.time_bits.store(t.to_bits(), Ordering::Relaxed);
    }
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// The scenario's duration was reached.
    Completed,
    /// `stop` was raised (Ctrl-C).
    Interrupted,
    /// The dynamics could not be evaluated at the state reached.
    DynamicsFailed(DynamicsError),
    /// The rig coupling stopped the run (dislocation, safety, rig lost).
    Rig(RigStop),
    /// The recording's writer failed (a full disk, an I/O error): a run
    /// that cannot be documented stops within a step of the writer's
    /// failing, through the rig's stop sequence.
    RecordingFailed,
}

impl StopReason {
    /// The code the rig is told at the end of the session.
    pub fn code(&self) -> StopCode {
        match self {
            StopReason::Completed => StopCode::Completed,
            StopReason::Interrupted => StopCode::Interrupted,
            StopReason::DynamicsFailed(_) => StopCode::ModelFailed,
            StopReason::Rig(s) => s.code(),
            StopReason::RecordingFailed => StopCode::Safety,
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Completed => write!(f, "completed"),
            StopReason::Interrupted => write!(f, "interrupted"),
            StopReason::DynamicsFailed(e) => write!(f, "stopped: {e}"),
            StopReason::Rig(s) => write!(f, "stopped: {s}"),
            StopReason::RecordingFailed => write!(f, "stopped: the recording failed"),
        }
    }
}

/// Event codes of a run (recorded on the events topic).
pub mod events {
    /// The run ended; the text says why.
    pub const STOP: u32 = 1;
    /// Something happened on the rig link (the text names the cycle and
    /// what: a late measurement, a hold, a saturated or rate-limited
    /// set-point, a non-finite command held back, a separation, a missed
    /// deadline).
    pub const RIG: u32 = 2;
    /// A phase of the rig's start-up or stop sequence began.
    pub const SEQUENCE: u32 = 3;
}

/// Status flags of a step (the `flags` field of `/status`).
pub mod flags {
    /// A record of this step or of an earlier one was dropped because the
    /// recorder fell behind (real-time runs only): raised on the step of
    /// the first drop and on every step after it, so a reader of a
    /// recording with drops sees from where on it has gaps.
    pub const RECORD_DROPPED: u32 = 1;
    /// Inverse dynamics: no activations in [0, 1] meet the torques; reserve
    /// actuators supply the rest (recorded on `/reserves`).
    pub const RESERVES_USED: u32 = 2;
    /// Inverse dynamics: the muscle solver stopped at its iteration limit;
    /// the torques are met only to the recorded KKT residual.
    pub const SOLVER_LIMIT: u32 = 4;
    /// Inverse dynamics: the motion violates the loop constraints at this
    /// step beyond the run's tolerance.
    pub const LOOP_VIOLATED: u32 = 8;
}

/// A distribution of step compute times in a fixed log-spaced histogram
/// (no allocation while recording): 200 buckets per decade from 10 ns to
/// 10 s, so a quantile is known to within ±0.6 % (fine enough to tell a
/// 5 % change of a p99 from none).
#[derive(Clone, Debug)]
pub struct StepTimes {
    buckets: [u64; StepTimes::BUCKETS],
    count: u64,
    max_ns: f64,
}

impl Default for StepTimes {
    fn default() -> StepTimes {
        StepTimes {
            buckets: [0; StepTimes::BUCKETS],
            count: 0,
            max_ns: 0.0,
        }
    }
}

impl StepTimes {
    const PER_DECADE: f64 = 200.0;
    const BUCKETS: usize = 1800;

    /// Adds one step time, ns.
    pub fn add(&mut self, ns: f64) {
        let k = if ns <= 10.0 {
            0.0
        } else {
            ((ns / 10.0).log10() * Self::PER_DECADE).floor()
        };
        self.buckets[(k as usize).min(Self::BUCKETS - 1)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// The `p`-quantile (0..1), ns: the geometric middle of its bucket.
    pub fn quantile(&self, p: f64) -> f64 {
        let target = (p * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (k, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= target {
                return (10.0 * 10f64.powf((k as f64 + 0.5) / Self::PER_DECADE)).min(self.max_ns);
            }
        }
        self.max_ns
    }

    pub fn max(&self) -> f64 {
        self.max_ns
    }

    pub fn count(&self) -> u64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::{RecordSteps, StepTimes};

    #[test]
    fn every_nth_records_the_first_step_and_each_nth_after_it() {
        let every_third: Vec<u64> = (0..10)
            .filter(|&k| RecordSteps::Every(3).records(k))
            .collect();
        assert_eq!(every_third, [0, 3, 6, 9]);
        assert!((0..10).all(|k| RecordSteps::ALL.records(k)));
        // 0 means 1.
        assert!((0..10).all(|k| RecordSteps::Every(0).records(k)));
    }

    #[test]
    fn blocks_of_one_record_half_of_every_periodic_class_of_steps() {
        let n = 40_000u64;
        let half = RecordSteps::Blocks {
            len: 1,
            seed: 11,
            complement: false,
        };
        let recorded = (0..n).filter(|&k| half.records(k)).count() as f64;
        assert!(
            (recorded / n as f64 - 0.5).abs() < 0.01,
            "{recorded} of {n}"
        );
        // Whatever period a disturbance has, it falls on recording and
        // non-recording steps alike.
        for period in 2..=8u64 {
            for phase in 0..period {
                let class: Vec<u64> = (phase..n).step_by(period as usize).collect();
                let share =
                    class.iter().filter(|&&k| half.records(k)).count() as f64 / class.len() as f64;
                assert!(
                    (share - 0.5).abs() < 0.03,
                    "period {period}, phase {phase}: {share}"
                );
            }
        }
        // Runs of one kind are as short as a fair coin's.
        let longest = (0..n)
            .fold((0u32, 0u32, None), |(longest, run, last), k| {
                let r = half.records(k);
                let run = if last == Some(r) { run + 1 } else { 1 };
                (longest.max(run), run, Some(r))
            })
            .0;
        assert!(longest < 30, "{longest} steps in a row alike");
        // Another seed, another choice.
        let other = RecordSteps::Blocks {
            len: 1,
            seed: 12,
            complement: false,
        };
        let differ = (0..n)
            .filter(|&k| half.records(k) != other.records(k))
            .count() as f64;
        assert!((differ / n as f64 - 0.5).abs() < 0.02, "{differ}");
    }

    #[test]
    fn longer_blocks_record_whole_blocks_and_a_run_and_its_complement_compare_the_same_steps() {
        let (n, len) = (64_000u64, 64u32);
        let blocks = RecordSteps::Blocks {
            len,
            seed: 5,
            complement: false,
        };
        let complement = RecordSteps::Blocks {
            len,
            seed: 5,
            complement: true,
        };
        let len = u64::from(len);
        // Alike within a block.
        for b in 0..n / len {
            let first = blocks.records(b * len);
            assert!(
                (b * len..(b + 1) * len).all(|k| blocks.records(k) == first),
                "block {b}"
            );
        }
        // About half of the blocks.
        let recorded = (0..n / len).filter(|&b| blocks.records(b * len)).count() as f64;
        assert!(
            (recorded / (n / len) as f64 - 0.5).abs() < 0.07,
            "{recorded} blocks"
        );
        // The complement records every step the run leaves out; both leave
        // the same steps out of the comparison: those that record
        // otherwise than the step before.
        let mut changes = 0;
        for k in 0..n {
            assert_ne!(blocks.records(k), complement.records(k), "step {k}");
            assert_eq!(blocks.settled(k), complement.settled(k), "step {k}");
            let changed = k > 0 && blocks.records(k) != blocks.records(k - 1);
            assert_eq!(blocks.settled(k), !changed, "step {k}");
            if changed {
                assert_eq!(k % len, 0, "a change within a block at {k}");
                changes += 1;
            }
        }
        assert!(changes > 300, "{changes} changes in {} blocks", n / len);
        // Every step recording: all are compared.
        assert!((0..100).all(|k| RecordSteps::ALL.settled(k)));
    }

    #[test]
    fn quantiles_of_the_step_time_histogram() {
        let mut h = StepTimes::default();
        for k in 1..=1000 {
            h.add(f64::from(k) * 10.0); // 10 ns … 10 µs, uniform
        }
        for (p, exact) in [(0.5, 5000.0), (0.99, 9900.0), (0.01, 100.0)] {
            let q = h.quantile(p);
            assert!((q / exact - 1.0).abs() < 0.007, "p{p}: {q} vs {exact}");
        }
        assert_eq!(h.max(), 10_000.0);
        assert_eq!(h.count(), 1000);
        assert_eq!(StepTimes::default().quantile(0.5), 0.0);
    }

    /// The events of a limited set-point say which: a position step on a
    /// rig without force channels is no force set-point.
    #[test]
    fn a_limited_set_point_names_its_channel_in_the_events() {
        use super::{Pacing, rig_events};
        use crate::record::{RecorderConfig, read_recording, start};
        use crate::rig::coupling::{Coupling, Limits, RigBinding, Sequence, rig_flags};
        use crate::rig::{
            Channel, Command, Exchange, Measurement, Rig, RigError, RigSetup, StopCode,
        };
        struct Still;
        impl Rig for Still {
            fn name(&self) -> String {
                "still".into()
            }
            fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
                Ok(())
            }
            fn exchange(&mut self, _: &Command, _: &mut Measurement) -> Exchange {
                Exchange::Fresh
            }
            fn disconnect(&mut self, _: StopCode) {}
        }
        let binding = RigBinding {
            setup: RigSetup {
                cycle: 0.004,
                position: vec![Channel::new("knee_flexion", "rad")],
                force: vec![],
                torque_feedback: false,
            },
            position: vec![0],
            force: vec![],
            dislocation: None,
            limits: Limits::default(),
            sequence: Sequence::immediate(),
            step: 0.004,
            real_time: false,
        };
        let mut c = Coupling::connect(Box::new(Still), binding, 1, 0).unwrap();
        let path = std::env::temp_dir().join(format!("hilc-limited-{}.mcap", std::process::id()));
        let (recorder, mut sink) = start(&path, vec![], vec![], RecorderConfig::default()).unwrap();
        let mut before = 0;
        for (k, q) in [0.0, 0.5].into_iter().enumerate() {
            c.exchange(k as f64 * 0.004, &[q], &[0.0], &[]).unwrap();
            rig_events(&mut sink, Pacing::Offline, k as u64, &c, c.flags(), before);
            before = c.flags();
        }
        assert_ne!(before & rig_flags::POSITION_RATE_LIMITED, 0);
        drop(sink);
        recorder.finish().unwrap();
        let events: Vec<String> = read_recording(&path)
            .unwrap()
            .events
            .into_iter()
            .map(|e| e.text)
            .collect();
        let _ = std::fs::remove_file(&path);
        assert_eq!(
            events,
            ["cycle 2: position step rate-limited (`knee_flexion`)"],
            "{events:?}"
        );
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub steps: u64,
    /// Model time reached, s.
    pub time: f64,
    pub reason: StopReason,
    /// Compute time per step (rig exchange, evaluation, recording,
    /// integration; an offline run's waits for the writer left out), ns.
    pub step_times: StepTimes,
    /// Of those, while a recording ran, the steps that recorded nothing
    /// right after a step that recorded nothing (not every step records,
    /// [`RecordSteps::settled`]); empty otherwise.
    pub unrecorded_step_times: StepTimes,
    /// Of those, the steps that recorded their samples right after a step
    /// that recorded (or first); empty without a recording. The steps in
    /// neither set are those that record otherwise than the step before.
    pub recorded_step_times: StepTimes,
    /// Of the steps in `recorded_step_times`, each one's compute time less the time
    /// its own recording took (the outputs only a recording needs, copying
    /// the step's records into the queue): the same steps, at the same
    /// moments, without their recording work — what recording does to the
    /// caches and to later steps is not taken out. Empty without a
    /// recording, and for a run without `time_recording`
    /// ([`ForwardRun::time_recording`]).
    pub step_times_less_recording: StepTimes,
    /// Records the recorder had to drop.
    pub dropped_records: u64,
    /// Largest ‖g‖ after a step (0 without loops).
    pub max_constraint_error: f64,
    /// The final state.
    pub state: State,
    /// Static-optimisation statistics of an inverse run.
    pub inverse: Option<InverseSummary>,
    /// What happened on the rig link of a coupled run.
    pub rig: Option<crate::rig::coupling::CouplingStats>,
}

/// How the static optimisation of an inverse run went, over all steps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InverseSummary {
    /// Steps whose muscles met the torques within their bounds.
    pub solved: u64,
    /// Steps that needed reserve actuators.
    pub with_reserves: u64,
    /// Steps that stopped at the solver's iteration limit.
    pub iteration_limit: u64,
    /// Largest KKT residual of a step.
    pub max_kkt: f64,
    /// Largest ‖reserves‖ of a step, N·m.
    pub max_reserve_norm: f64,
    /// Steps whose motion violates the loop constraints beyond the run's
    /// tolerance ([`flags::LOOP_VIOLATED`]).
    pub loop_violations: u64,
    /// Steps whose muscle solver failed numerically (solver status 3):
    /// their activations are not to be used.
    pub numerical_failures: u64,
}

/// The topics a forward run records, in [`TopicId`] order, with the loop
/// rows' units unknown (`N or N*m`, `m or rad`); [`topics_with_loops`] is
/// the same with them.
pub fn topics(model: &CompiledModel, units: &ChannelUnits) -> Vec<Topic> {
    topics_with_loops(model, units, &[])
}

/// The topics a forward run records, in [`TopicId`] order:
///
/// - `/state`: every q, q̇, q̈ (free coordinates, `rad`/`m` and their
///   rates), then z̄;
/// - `/applied`: the generalised forces applied from outside along each
///   free coordinate — the torques τ̄f a rig measures and feeds back; zero
///   without one (N·m or N);
/// - `/reactions`: the generalised force along each measured coordinate,
///   when there are any;
/// - `/outputs`: every component of every `output`, when there are any;
/// - `/loops`, when the model has loops: the multiplier `lambda_k` of each
///   constraint row k (`Gᵀ λ` is the loops' generalised force, so λ_k is
///   in N for a row of a `hold translate`, N·m for a `hold rotate`), then
///   each row's residual `residual_k` (m or rad);
/// - `/status`: `step_time`, `constraint_error`, `flags` ([`flags`]).
///
/// `loop_units` gives the unit of each constraint row's residual (`m` or
/// `rad`), in the compiled order (the model's loops, each loop's `hold`s in
/// order); rows it does not cover are shown as `m or rad` (λ: `N or N*m`).
///
/// The record of step k, at t_k, holds the state evaluated at t_k: q, q̇,
/// the q̈ of that evaluation, z̄, τ̄f, f^r, outputs, λ and g at that state.
/// Its `step_time` is the compute time of the step that produced this
/// state, k−1 → k: the rig exchange, the evaluation at t_(k−1), its
/// outputs and records (less any wait of an offline run for the writer),
/// the integration and projection to t_k — only known once that step is
/// over, so it is 0 in the record at t_0. `constraint_error` is ‖g‖ at t_k after the projection, over all
/// rows in their own units: `m` or `rad` when the rows agree, `m and rad`
/// when the model mixes them (the norm then adds metres and radians as
/// numbers; `/loops` has each row in its unit).
pub fn topics_with_loops(
    model: &CompiledModel,
    units: &ChannelUnits,
    loop_units: &[String],
) -> Vec<Topic> {
    let names = model.names();
    let unit = |list: &[String], i: usize| list.get(i).cloned().unwrap_or_else(|| "1".to_string());
    let mut state = Vec::new();
    for (i, n) in names.free_coords.iter().enumerate() {
        state.push((field_name(n), unit(&units.free, i)));
    }
    for (i, n) in names.free_coords.iter().enumerate() {
        state.push((
            field_name(&format!("{n}_rate")),
            format!("{}/s", unit(&units.free, i)),
        ));
    }
    for (i, n) in names.free_coords.iter().enumerate() {
        state.push((
            field_name(&format!("{n}_acceleration")),
            format!("{}/s^2", unit(&units.free, i)),
        ));
    }
    for (i, n) in names.measured_coords.iter().enumerate() {
        state.push((field_name(n), unit(&units.measured, i)));
    }
    let force_unit = |u: String| {
        if u == "rad" {
            "N*m".to_string()
        } else {
            "N".to_string()
        }
    };
    let applied = names
        .free_coords
        .iter()
        .enumerate()
        .map(|(i, n)| (field_name(n), force_unit(unit(&units.free, i))));
    let mut topics = vec![Topic::new("/state", state), Topic::new("/applied", applied)];
    if !names.measured_coords.is_empty() {
        topics.push(Topic::new(
            "/reactions",
            names
                .measured_coords
                .iter()
                .enumerate()
                .map(|(i, n)| (field_name(n), force_unit(unit(&units.measured, i)))),
        ));
    }
    let outputs = &model.layout().outputs;
    if !outputs.is_empty() {
        let mut fields = Vec::new();
        for o in outputs {
            let n = o.slots.len as usize;
            let suffix = |k: usize| match n {
                1 => String::new(),
                3 => ["_x", "_y", "_z"][k].to_string(),
                _ => format!("_{}{}", k / 3, k % 3),
            };
            for k in 0..n {
                fields.push((
                    field_name(&format!("{}{}", o.name, suffix(k))),
                    o.unit.clone(),
                ));
            }
        }
        topics.push(Topic::new("/outputs", fields));
    }
    if model.constraint_count() > 0 {
        topics.push(loops_topic(model.constraint_count(), loop_units));
    }
    topics.push(Topic::new(
        "/status",
        [
            ("step_time", "s".to_string()),
            (
                "constraint_error",
                residual_norm_unit(model.constraint_count(), loop_units),
            ),
            ("flags", "1".to_string()),
        ]
        .map(|(n, u)| (n.to_string(), u)),
    ));
    topics
}

/// `/loops`: `lambda_k` (N or N·m by the row's kind), then `residual_k`
/// (m or rad), for the `rows` constraint rows.
pub(crate) fn loops_topic(rows: usize, loop_units: &[String]) -> Topic {
    let kind = |k: usize| loop_units.get(k).map(String::as_str);
    let lambda = (0..rows).map(|k| {
        let unit = match kind(k) {
            Some("m") => "N",
            Some("rad") => "N*m",
            _ => "N or N*m",
        };
        (format!("lambda_{k}"), unit.to_string())
    });
    let residual = (0..rows).map(|k| {
        let unit = kind(k).unwrap_or("m or rad");
        (format!("residual_{k}"), unit.to_string())
    });
    Topic::new("/loops", lambda.chain(residual).collect::<Vec<_>>())
}

/// The unit of ‖g‖ over `rows` constraint rows (see [`topics_with_loops`]).
pub(crate) fn residual_norm_unit(rows: usize, loop_units: &[String]) -> String {
    let known = |u: &str| loop_units.len() >= rows && loop_units[..rows].iter().all(|x| x == u);
    if rows == 0 || known("m") {
        "m".to_string()
    } else if known("rad") {
        "rad".to_string()
    } else if loop_units.len() >= rows && loop_units[..rows].iter().all(|x| x == "m" || x == "rad")
    {
        "m and rad".to_string()
    } else {
        "m or rad".to_string()
    }
}

/// Pushes a record: in a real-time run without waiting (a full queue
/// drops and counts), offline waiting for the writer
/// ([`RecordSink::push_waiting`]).
pub(crate) fn push(sink: &mut RecordSink, pacing: Pacing, topic: TopicId, ns: u64, values: &[f64]) {
    push_parts(sink, pacing, topic, ns, &[values]);
}

/// [`push`] of a record whose values are `parts` one after the other.
pub(crate) fn push_parts(
    sink: &mut RecordSink,
    pacing: Pacing,
    topic: TopicId,
    ns: u64,
    parts: &[&[f64]],
) {
    match pacing {
        Pacing::RealTime => {
            sink.push_parts(topic, ns, parts);
        }
        Pacing::Offline => {
            sink.push_parts_waiting(topic, ns, parts);
        }
    }
}

/// Pushes an event as [`push`] pushes a record.
pub(crate) fn push_event(sink: &mut RecordSink, pacing: Pacing, ns: u64, code: u32, text: &str) {
    match pacing {
        Pacing::RealTime => {
            sink.push_event(ns, code, text);
        }
        Pacing::Offline => {
            sink.push_event_waiting(ns, code, text);
        }
    }
}

/// The topics a coupled run adds after the model's: `/rig` (every cycle
/// of the run: the command sent, the measurement received, τ̄f applied,
/// status, latency, flags, round trip; model time — the cycle that finds
/// the rig lost or stops the run is recorded too) and `/rig_sequence` (the
/// start-up cycles on their own clock from the first tare cycle, then the
/// stop cycles on the run's clock from its end, with their phase).
pub fn rig_topics(coupling: &Coupling) -> Vec<Topic> {
    let fields = Coupling::fields(&coupling.binding().setup);
    let mut seq = vec![("phase".to_string(), "1".to_string())];
    seq.extend(fields.iter().cloned());
    vec![Topic::new("/rig", fields), Topic::new("/rig_sequence", seq)]
}

/// Text of a stack-allocated event: `cycle N: what` (no allocation), as
/// long as the longest event the recorder keeps.
struct EventText {
    buf: [u8; EVENT_TEXT_CAPACITY],
    len: usize,
}

impl EventText {
    fn new() -> EventText {
        EventText {
            buf: [0; EVENT_TEXT_CAPACITY],
            len: 0,
        }
    }

    fn as_str(&self) -> &str {
        // Cut at a character boundary if the text was longer than the buffer.
        match std::str::from_utf8(&self.buf[..self.len]) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&self.buf[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

impl std::fmt::Write for EventText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let n = s.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Records an event for every rig flag newly raised this cycle; a limited
/// set-point names its channel.
fn rig_events(
    sink: &mut RecordSink,
    pacing: Pacing,
    ns: u64,
    coupling: &Coupling,
    flags: u32,
    before: u32,
) {
    use std::fmt::Write;
    const WHAT: [(u32, &str); 18] = [
        (
            rig_flags::LATE,
            "measurement late or missing; the last one is used",
        ),
        (rig_flags::HOLD, "the robot is told to hold"),
        (
            rig_flags::NOT_FINITE,
            "non-finite command held back; the last good one is sent",
        ),
        (
            rig_flags::POSITION_RATE_LIMITED,
            "position step rate-limited",
        ),
        (rig_flags::RATE_LIMITED, "force set-point rate-limited"),
        (
            rig_flags::SATURATED,
            "force set-point saturated at its limit",
        ),
        (rig_flags::SEPARATED, "the rig reports the implant apart"),
        (rig_flags::DEADLINE_MISS, "cycle started after its deadline"),
        (rig_flags::BAD_MEASUREMENT, "non-finite measurement ignored"),
        (
            rig_flags::STALE,
            "stale measurement ignored: it answers a command older than `max_age` cycles",
        ),
        (rig_flags::DROPPED_BAD_CRC, "packet dropped: bad CRC"),
        (rig_flags::DROPPED_BAD_LENGTH, "packet dropped: bad length"),
        (
            rig_flags::DROPPED_WRONG_SESSION,
            "packet dropped: wrong session",
        ),
        (
            rig_flags::DROPPED_OLD_SEQUENCE,
            "packet dropped: old or duplicate sequence number",
        ),
        (
            rig_flags::DROPPED_STRANGER,
            "packet dropped: from a stranger",
        ),
        (rig_flags::DROPPED_OTHER, "packet dropped: malformed"),
        (
            rig_flags::DROPPED_OUT_OF_WINDOW,
            "packet dropped: sequence number beyond the window",
        ),
        (
            rig_flags::DROPPED_UNAUTHENTICATED,
            "packet dropped: not authenticated by the key",
        ),
    ];
    let setup = &coupling.binding().setup;
    let limited = coupling.limited();
    let cycle = coupling.stats().cycles;
    for (bit, what) in WHAT {
        if flags & bit != 0 && before & bit == 0 {
            let mut text = EventText::new();
            let _ = write!(text, "cycle {cycle}: {what}");
            let channel = match bit {
                rig_flags::POSITION_RATE_LIMITED => limited.position.map(|i| &setup.position[i]),
                rig_flags::RATE_LIMITED => limited.force_rate.map(|k| &setup.force[k]),
                rig_flags::SATURATED => limited.force_saturated.map(|k| &setup.force[k]),
                _ => None,
            };
            if let Some(c) = channel {
                let _ = write!(text, " (`{}`)", c.name);
            }
            push_event(sink, pacing, ns, events::RIG, text.as_str());
        }
    }
}

/// The start-up of a coupled run with its cycles recorded on
/// `/rig_sequence` (topic `seq_topic`).
pub(crate) fn rig_start(
    coupling: &mut Coupling,
    q0: &[f64],
    reaction0: &[f64],
    sink: &mut Option<&mut RecordSink>,
    seq_topic: TopicId,
) -> Result<u64, RigStop> {
    let mut k = 0u64;
    let mut values = vec![0.0; coupling.record().len() + 1];
    let mut phase_before = 0.0;
    let cycle = coupling.binding().setup.cycle;
    let result = coupling.start(q0, reaction0, &mut |c: &Coupling, phase: Phase| {
        if let Some(sink) = sink.as_deref_mut() {
            let ns = time_ns(k as f64 * cycle);
            values[0] = phase as u32 as f64;
            values[1..].copy_from_slice(c.record());
            if values[0] != phase_before {
                phase_before = values[0];
                let name = match phase {
                    Phase::Tare => "start-up: tare",
                    Phase::Approach => "start-up: approach to the initial pose",
                    Phase::Load => "start-up: load to the initial force",
                    _ => "start-up: settle",
                };
                push_event(sink, Pacing::Offline, ns, events::SEQUENCE, name);
            }
            push(sink, Pacing::Offline, seq_topic, ns, &values);
        }
        k += 1;
    });
    result.map(|()| k)
}

/// The stop sequence of a coupled run, recorded on `/rig_sequence` from
/// the run's end at `t_end` on the run's clock, one model step per cycle.
pub(crate) fn rig_stop(
    coupling: &mut Coupling,
    code: StopCode,
    sink: &mut Option<&mut RecordSink>,
    seq_topic: TopicId,
    t_end: f64,
) {
    let mut k = 1u64;
    let mut values = vec![0.0; coupling.record().len() + 1];
    // One model step per cycle, as in the run.
    let step = coupling.binding().step;
    let mut phase_before = 0.0;
    coupling.stop(code, &mut |c: &Coupling, phase: Phase| {
        if let Some(sink) = sink.as_deref_mut() {
            let ns = time_ns(t_end + k as f64 * step);
            values[0] = phase as u32 as f64;
            values[1..].copy_from_slice(c.record());
            if values[0] != phase_before {
                phase_before = values[0];
                let name = if phase == Phase::Hold {
                    "stop: hold"
                } else {
                    "stop: ramp the force down"
                };
                push_event(sink, Pacing::Offline, ns, events::SEQUENCE, name);
            }
            push(sink, Pacing::Offline, seq_topic, ns, &values);
        }
        k += 1;
    });
    // What the link saw, for the record (after the loop: may allocate).
    if let Some(sink) = sink.as_deref_mut() {
        let s = coupling.stats();
        let l = &s.link;
        let text = format!(
            "rig link: {} cycles, {} late, {} stale, {} held; packets sent {}, received {}, dropped {} bad CRC, {} bad length, {} wrong session, {} old, {} beyond the window, {} unauthenticated, {} stranger, {} other; {} deadlines missed",
            s.cycles,
            s.late,
            s.stale,
            s.held,
            l.sent,
            l.received,
            l.bad_crc,
            l.bad_length,
            l.wrong_session,
            l.old_sequence,
            l.out_of_window,
            l.unauthenticated,
            l.stranger,
            l.other,
            s.deadline_misses
        );
        let ns = time_ns(t_end + k as f64 * step);
        sink.push_event_waiting(ns, events::RIG, &text);
    }
}

/// What the model hands the rig in one cycle: its state at `t` and the
/// reactions along the measured coordinates.
pub(crate) struct RigCommand<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub reaction: &'a [f64],
}

/// One cycle of a coupled run: the exchange, then its events. The `/rig`
/// record goes with the step's other records; only a cycle that ends the
/// run (`sample`: were it to record) pushes its own here.
pub(crate) fn rig_cycle(
    coupling: &mut Coupling,
    command: RigCommand,
    sink: &mut Option<&mut RecordSink>,
    rig_topic: TopicId,
    pacing: Pacing,
    flags_before: &mut u32,
    sample: bool,
) -> Result<(), RigStop> {
    let RigCommand { t, q, qd, reaction } = command;
    let result = coupling.exchange(t, q, qd, reaction);
    if let Some(sink) = sink.as_deref_mut() {
        let ns = time_ns(t);
        if sample && result.is_err() {
            push(sink, pacing, rig_topic, ns, coupling.record());
        }
        rig_events(sink, pacing, ns, coupling, coupling.flags(), *flags_before);
    }
    *flags_before = coupling.flags();
    result
}

/// The `/rig` row of a cycle whose step fails before its records are
/// pushed (the dynamics failed), when the step was to record: every cycle
/// of a run is recorded, the one that ends it too.
pub(crate) fn rig_row_of_failed_step(
    sink: &mut Option<&mut RecordSink>,
    coupling: Option<&Coupling>,
    pacing: Pacing,
    rig_topic: TopicId,
    t: f64,
    record: bool,
) {
    if let (Some(sink), Some(c), true) = (sink.as_deref_mut(), coupling, record) {
        push(sink, pacing, rig_topic, time_ns(t), c.record());
    }
}

/// `reason` with what the rig said if it ended the session itself (after
/// the loop: allocates).
pub(crate) fn explained(reason: StopReason, coupling: Option<&Coupling>) -> StopReason {
    match (reason, coupling) {
        (StopReason::Rig(stop), Some(c)) => StopReason::Rig(c.explain(stop)),
        (reason, _) => reason,
    }
}

/// The run's last word: why it ended, at model time `t` (after the loop:
/// formatting may allocate, and waiting for room costs no deadline).
pub(crate) fn stop_event(sink: &mut Option<&mut RecordSink>, t: f64, reason: &StopReason) {
    if let Some(sink) = sink.as_deref_mut() {
        let message = reason.to_string();
        sink.push_event_waiting(time_ns(t), events::STOP, &message);
    }
}

pub(crate) fn time_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// A moment of a step, with the time the sink's pushes had waited for the
/// writer by then (an offline run's waits are left out of compute times).
#[derive(Clone, Copy)]
pub(crate) struct Mark {
    at: Instant,
    waited: Duration,
}

impl Mark {
    pub(crate) fn now(sink: Option<&RecordSink>) -> Mark {
        Mark {
            at: Instant::now(),
            waited: sink.map_or(Duration::ZERO, RecordSink::waited),
        }
    }

    /// The compute time from `self` to `later`: the time between, less
    /// the waits for the writer.
    pub(crate) fn until(self, later: Mark) -> Duration {
        later
            .at
            .saturating_duration_since(self.at)
            .saturating_sub(later.waited.saturating_sub(self.waited))
    }
}

/// Runs `run` on `model`, recording every step into `sink` (topics from
/// [`topics`]) if given.
pub fn run_forward(
    model: &CompiledModel,
    run: &ForwardRun,
    sink: Option<&mut RecordSink>,
    stop: &AtomicBool,
    progress: &Progress,
) -> RunSummary {
    run_forward_coupled(model, run, None, sink, stop, progress)
}

/// [`run_forward`] coupled to a rig: the start-up sequence, one exchange
/// per step (the command from the last step; z̄ and τ̄f into this step's
/// equations), the stop sequence; topics [`topics`] then [`rig_topics`].
pub fn run_forward_coupled(
    model: &CompiledModel,
    run: &ForwardRun,
    mut coupling: Option<&mut Coupling>,
    mut sink: Option<&mut RecordSink>,
    stop: &AtomicBool,
    progress: &Progress,
) -> RunSummary {
    let mut sim = Simulation::new(model, run.integrator, crate::forward::Evaluator::Jit);
    if let Some(initial) = &run.initial {
        sim.set_state(initial);
    }
    let bz = model.names().measured_coords.len();
    let bc = model.constraint_count();
    let has_loops = bc > 0;
    // Topic ids in the order `topics` lays them out.
    let applied_topic = TopicId(1);
    let mut next_topic = 2u16;
    let mut take = |present: bool| {
        present.then(|| {
            next_topic += 1;
            TopicId(next_topic - 1)
        })
    };
    let reactions_topic = take(bz > 0);
    let outputs_topic = take(!model.layout().outputs.is_empty());
    let loops_topic = take(has_loops);
    let status_topic = take(true).unwrap_or(TopicId(0));
    let rig_topic = take(true).unwrap_or(TopicId(0));
    let seq_topic = take(true).unwrap_or(TopicId(0));
    let mut reactions = crate::reactions::Reactions::new(model);
    let passive = vec![0.0; model.layout().muscles.len()];
    let mut multipliers = vec![0.0; bc];
    let mut status = [0.0; 3];
    let mut times = StepTimes::default();
    let mut unrecorded_times = StepTimes::default();
    let mut recorded_times = StepTimes::default();
    let mut times_less_recording = StepTimes::default();
    let steps_total = (run.duration / run.step).round() as u64;
    let mut steps = 0u64;
    let mut max_constraint_error = 0.0f64;
    let mut last_step_ns = 0.0;
    // The reaction of the last step, the force set-point of the next cycle.
    let mut last_reaction = vec![0.0; bz];
    let mut rig_flags_before = 0u32;
    let mut early: Option<StopReason> = None;
    if let Some(c) = coupling.as_deref_mut() {
        match sim.evaluate() {
            Ok(()) => {
                sim.evaluate_outputs();
                multipliers.copy_from_slice(sim.multipliers());
                reactions.complete(model, sim.data_mut(), None, &passive, &multipliers);
                last_reaction.copy_from_slice(reactions.measured());
                match rig_start(c, &sim.state().q, &last_reaction, &mut sink, seq_topic) {
                    Ok(_) => {}
                    Err(s) => early = Some(StopReason::Rig(s)),
                }
            }
            Err(e) => early = Some(StopReason::DynamicsFailed(e)),
        }
    }
    let reason = if let Some(r) = early {
        r
    } else {
        loop {
            let record = run.record_steps.records(steps);
            if let Some(c) = coupling.as_deref_mut() {
                // While the loop spins on the deadline: the model is evaluated
                // once at the last step's state and inputs (the step evaluates
                // it again at its own, so nothing depends on it) and the
                // recording's ring is warmed, so that the step starts with its
                // code and data in the cache.
                c.wait_for_cycle_then(|| {
                    let _ = sim.evaluate();
                    if let Some(s) = sink.as_deref_mut().filter(|_| record) {
                        s.prepare();
                    }
                });
            }
            let started = Mark::now(sink.as_deref());
            if let Some(c) = coupling.as_deref_mut() {
                let s = sim.state();
                if let Err(stop) = rig_cycle(
                    c,
                    RigCommand {
                        t: s.t,
                        q: &s.q,
                        qd: &s.qd,
                        reaction: &last_reaction,
                    },
                    &mut sink,
                    rig_topic,
                    run.pacing,
                    &mut rig_flags_before,
                    record,
                ) {
                    break StopReason::Rig(stop);
                }
                sim.set_measured(c.measured());
                sim.applied_mut().copy_from_slice(c.applied());
            }
            if let Err(e) = sim.evaluate() {
                rig_row_of_failed_step(
                    &mut sink,
                    coupling.as_deref(),
                    run.pacing,
                    rig_topic,
                    sim.state().t,
                    record,
                );
                break StopReason::DynamicsFailed(e);
            }
            let t = sim.state().t;
            // The recording's own work starts here: with a rig the outputs and
            // reactions are needed for the next command, without one only for
            // the records.
            let timed = sink.is_some() && run.time_recording;
            let mut recording_started =
                (timed && coupling.is_none()).then(|| Mark::now(sink.as_deref()));
            if coupling.is_some()
                || (record
                    && sink.is_some()
                    && (reactions_topic.is_some() || outputs_topic.is_some()))
            {
                sim.evaluate_outputs();
                // Forward dynamics has no muscle activations: the muscles
                // are passive; the loops carry the forward multipliers.
                multipliers.copy_from_slice(sim.multipliers());
                reactions.complete(model, sim.data_mut(), None, &passive, &multipliers);
                last_reaction.copy_from_slice(reactions.measured());
            }
            if coupling.is_some() {
                recording_started = timed.then(|| Mark::now(sink.as_deref()));
            }
            if let Some(sink) = sink.as_deref_mut().filter(|_| record) {
                let s = sim.state();
                let ns = time_ns(t);
                push_parts(
                    sink,
                    run.pacing,
                    TopicId(0),
                    ns,
                    &[&s.q, &s.qd, sim.accelerations(), &s.z],
                );
                push(sink, run.pacing, applied_topic, ns, sim.applied());
                if let Some(topic) = reactions_topic {
                    push(sink, run.pacing, topic, ns, reactions.measured());
                }
                if let Some(topic) = outputs_topic {
                    push(
                        sink,
                        run.pacing,
                        topic,
                        ns,
                        sim.data().slice(model.layout().all_outputs),
                    );
                }
                if let Some(topic) = loops_topic {
                    push_parts(
                        sink,
                        run.pacing,
                        topic,
                        ns,
                        &[sim.multipliers(), model.loop_residual(sim.data())],
                    );
                }
                status[0] = last_step_ns * 1e-9;
                status[1] = sim.constraint_error();
                status[2] = if sink.dropped() > 0 {
                    f64::from(flags::RECORD_DROPPED)
                } else {
                    0.0
                };
                push(sink, run.pacing, status_topic, ns, &status);
                if let Some(c) = coupling.as_deref() {
                    push(sink, run.pacing, rig_topic, ns, c.record());
                }
            }
            let recording_took =
                recording_started.map(|m| m.until(Mark::now(sink.as_deref())).as_secs_f64() * 1e9);
            // The state at t is evaluated and its records are queued.
            progress.set(steps, t);
            if steps >= steps_total {
                break StopReason::Completed;
            }
            if stop.load(Ordering::Relaxed) {
                break StopReason::Interrupted;
            }
            if sink.as_deref().is_some_and(RecordSink::writer_failed) {
                break StopReason::RecordingFailed;
            }
            if let Err(e) = sim.advance(run.step) {
                break StopReason::DynamicsFailed(e);
            }
            // The step count, not the accumulated time, decides the end: no
            // round-off in t can add or lose a step.
            steps += 1;
            max_constraint_error = max_constraint_error.max(sim.constraint_error());
            // Compute time: what the step took, less its waits for the writer.
            last_step_ns = started.until(Mark::now(sink.as_deref())).as_secs_f64() * 1e9;
            times.add(last_step_ns);
            // Compared, the steps that record or not as the step before.
            let settled = sink.is_some() && run.record_steps.settled(steps - 1);
            if settled && !record {
                unrecorded_times.add(last_step_ns);
            }
            if settled && record {
                recorded_times.add(last_step_ns);
            }
            if let Some(took) = recording_took.filter(|_| settled && record) {
                times_less_recording.add(last_step_ns - took);
            }
            // The step's records are queued: the writer takes them while the
            // loop waits for the next cycle (after the step time is taken).
            if run.pacing == Pacing::RealTime
                && let Some(s) = sink.as_deref_mut().filter(|_| record)
            {
                s.nudge();
            }
        }
    };
    let reason = explained(reason, coupling.as_deref());
    let dropped_records = sink.as_deref().map_or(0, RecordSink::dropped);
    stop_event(&mut sink, sim.state().t, &reason);
    if let Some(c) = coupling.as_deref_mut() {
        rig_stop(c, reason.code(), &mut sink, seq_topic, sim.state().t);
    }
    RunSummary {
        steps,
        time: sim.state().t,
        reason,
        step_times: times,
        unrecorded_step_times: unrecorded_times,
        recorded_step_times: recorded_times,
        step_times_less_recording: times_less_recording,
        dropped_records,
        max_constraint_error,
        state: sim.state().clone(),
        inverse: None,
        rig: coupling.as_deref().map(Coupling::stats),
    }
}
