//! The runtime's side of the HiL exchange (docs/theory.md §9.2–§9.5): what a run sends
//! to its rig each cycle, what it takes back, and the safety the runtime
//! enforces whatever the model says.
//!
//! **One cycle** ([`Coupling::exchange`], once per model step — the model
//! step is the robot cycle divided by the scaling factor, so the robot
//! moves `T/h` times slower than the model's time):
//! 1. the command is built from the model's last step: the position
//!    channels' q (rad, m) and q̇ × h/T (the robot's time), the force
//!    channels' f^r;
//! 2. the runtime's checks: a non-finite value → the last good command is
//!    sent again with `HOLD` (flagged; more than `bad_stop` such cycles in
//!    a row stop the run); a position or rate beyond its limit → stop
//!    (safety); a pose step beyond the rate limit (after a hold) and a
//!    force changing faster than its rate limit are rate-limited, a force
//!    or torque beyond its limit is saturated (all flagged); after
//!    `late_hold` late or missing measurements in a row the robot is told
//!    to hold what it last followed;
//! 3. the exchange; a late, non-finite or stale measurement (one answering
//!    a command more than `max_age` cycles older than the one just sent)
//!    leaves the last good one in place (more than `late_stop` in a row
//!    stop the run: watchdog); a lost rig stops the run, so does a rig
//!    reporting `FAULT` (`SEPARATED` is only flagged: the dislocation
//!    threshold decides);
//! 4. the model takes z̄ = displacements − their start-up zero and, with
//!    `torque_feedback`, τ̄f = torques − their tare; a dislocation (the norm
//!    of the translational z̄ beyond the rig's threshold) stops the run.
//!
//! **Start-up** ([`Coupling::start`]): tare (zero force at the rig's home:
//! the mean measured torques become the torque offsets), approach (the
//! position channels move to the model's initial pose along a smooth
//! ramp), load (the force set-points ramp to the model's initial f^r),
//! settle (until the rig reports `SETTLED`, at most `settle_max` cycles),
//! zero (the displacements measured now are z̄ = 0).
//!
//! **Stop** ([`Coupling::stop`]), for every reason but a lost rig: hold the
//! last good command for `hold` seconds, ramp the forces to zero over
//! `ramp` seconds at the held pose, then end the session with the reason.
//!
//! Everything is sized in [`Coupling::connect`]: `exchange` allocates,
//! locks and prints nothing (besides what the rig itself does).

use super::{
    Command, Exchange, Measurement, Rig, RigCounters, RigError, RigSetup, StopCode, command_flags,
    rig_status,
};
use crate::realtime::SHORT_SPIN;
use std::time::{Duration, Instant};

/// Limits the runtime enforces on every channel (robot time, SI).
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// |q| of a rotation position channel, rad.
    pub max_angle: f64,
    /// |q| of a translation position channel, m.
    pub max_translation: f64,
    /// |q̇| of a rotation channel, rad/s.
    pub max_angular_rate: f64,
    /// |q̇| of a translation channel, m/s.
    pub max_linear_rate: f64,
    /// |f^r| along a translation force channel, N.
    pub max_force: f64,
    /// |f^r| about a rotation force channel, N·m.
    pub max_torque: f64,
    /// Change of a force set-point, N/s.
    pub max_force_rate: f64,
    /// Change of a torque set-point, N·m/s.
    pub max_torque_rate: f64,
    /// Late or missing measurements in a row before the robot is told to hold.
    pub late_hold: u32,
    /// Most cycles a measurement may lag the command just sent — the tick
    /// of that command less the tick the measurement answers
    /// ([`Measurement::answers`]) — to be used; an older one is stale and
    /// handled as a late one.
    pub max_age: u32,
    /// … and before the run stops (watchdog).
    pub late_stop: u32,
    /// Non-finite commands in a row before the run stops.
    pub bad_stop: u32,
}

impl Default for Limits {
    /// Safe defaults for a hip or knee on an industrial robot.
    fn default() -> Limits {
        Limits {
            max_angle: 2.7,
            max_translation: 0.02,
            max_angular_rate: 6.0,
            max_linear_rate: 0.2,
            max_force: 6000.0,
            max_torque: 150.0,
            max_force_rate: 60_000.0,
            max_torque_rate: 2000.0,
            late_hold: 3,
            max_age: 2,
            late_stop: 25,
            bad_stop: 10,
        }
    }
}

impl Limits {
    /// The names [`Limits::set`] knows (the keys of a rig block).
    pub const NAMES: &'static [&'static str] = &[
        "max_angle",
        "max_translation",
        "max_angular_rate",
        "max_linear_rate",
        "max_force",
        "max_torque",
        "max_force_rate",
        "max_torque_rate",
        "late_hold",
        "max_age",
        "late_stop",
        "bad_stop",
    ];

    /// Sets limit `name` (SI); an unknown name or a value that is not
    /// positive and finite is an error naming the valid ones.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), RigError> {
        if !(value > 0.0 && value.is_finite()) {
            return Err(RigError::new(format!(
                "limit `{name}` must be positive and finite, found {value}"
            )));
        }
        let count = || value.round().clamp(1.0, f64::from(u32::MAX)) as u32;
        match name {
            "max_angle" => self.max_angle = value,
            "max_translation" => self.max_translation = value,
            "max_angular_rate" => self.max_angular_rate = value,
            "max_linear_rate" => self.max_linear_rate = value,
            "max_force" => self.max_force = value,
            "max_torque" => self.max_torque = value,
            "max_force_rate" => self.max_force_rate = value,
            "max_torque_rate" => self.max_torque_rate = value,
            "late_hold" => self.late_hold = count(),
            "max_age" => self.max_age = count(),
            "late_stop" => self.late_stop = count(),
            "bad_stop" => self.bad_stop = count(),
            _ => {
                return Err(RigError::new(format!(
                    "unknown rig limit `{name}`; the limits are {}",
                    Limits::NAMES.join(", ")
                )));
            }
        }
        Ok(())
    }
}

/// Durations of the start-up and stop sequences.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// Tare cycles at zero force.
    pub tare: u32,
    /// Approach to the initial pose, s.
    pub approach: f64,
    /// Ramp of the forces to their initial values, s.
    pub load: f64,
    /// Most cycles to wait for `SETTLED`.
    pub settle_max: u32,
    /// Hold after the run, s.
    pub hold: f64,
    /// Ramp of the forces to zero, s.
    pub ramp: f64,
}

impl Default for Sequence {
    fn default() -> Sequence {
        Sequence {
            tare: 25,
            approach: 1.0,
            load: 0.5,
            settle_max: 250,
            hold: 0.2,
            ramp: 0.5,
        }
    }
}

impl Sequence {
    /// No start-up or stop cycles: the run starts at once with zero offsets
    /// (a rig that starts in the model's initial state, as the simulated
    /// rigs do in tests comparing HiL with the model alone).
    pub fn immediate() -> Sequence {
        Sequence {
            tare: 0,
            approach: 0.0,
            load: 0.0,
            settle_max: 0,
            hold: 0.0,
            ramp: 0.0,
        }
    }
}

/// How a model's rig block maps onto the exchange (built by the caller
/// from the checked model; the runtime knows no language types).
#[derive(Clone, Debug)]
pub struct RigBinding {
    /// Channel names, units, cycle and torque feedback.
    pub setup: RigSetup,
    /// Free-coordinate index of each position channel.
    pub position: Vec<usize>,
    /// Measured-coordinate index of each force channel.
    pub force: Vec<usize>,
    /// Stop when the norm of the translational z̄ exceeds this, m.
    pub dislocation: Option<f64>,
    pub limits: Limits,
    pub sequence: Sequence,
    /// Model step h, s (the rates sent are q̇ · h / T).
    pub step: f64,
    /// Pace the loop at the cycle against a clock (a real robot).
    pub real_time: bool,
}

/// Bits of the `flags` field of the `/rig` topic.
pub mod rig_flags {
    /// No new measurement arrived in time; the last one was used.
    pub const LATE: u32 = 1;
    /// The robot was told to hold (late measurements, a bad command, a stop).
    pub const HOLD: u32 = 2;
    /// The model's command was not finite and was not sent.
    pub const NOT_FINITE: u32 = 4;
    /// A force or torque set-point was rate-limited.
    pub const RATE_LIMITED: u32 = 8;
    /// A force set-point was saturated at its limit.
    pub const SATURATED: u32 = 16;
    /// The rig reports the implant apart.
    pub const SEPARATED: u32 = 32;
    /// The cycle started after its deadline (real-time pacing).
    pub const DEADLINE_MISS: u32 = 64;
    /// The measurement was not finite and was not used.
    pub const BAD_MEASUREMENT: u32 = 128;
    /// Packets were dropped this cycle, by why (a remote rig's link).
    pub const DROPPED_BAD_CRC: u32 = 256;
    pub const DROPPED_BAD_LENGTH: u32 = 512;
    pub const DROPPED_WRONG_SESSION: u32 = 1024;
    pub const DROPPED_OLD_SEQUENCE: u32 = 2048;
    pub const DROPPED_STRANGER: u32 = 4096;
    pub const DROPPED_OTHER: u32 = 8192;
    pub const DROPPED_OUT_OF_WINDOW: u32 = 16384;
    pub const DROPPED_UNAUTHENTICATED: u32 = 32768;
    /// The measurement answered a command more than `max_age` cycles old
    /// and was not used (also [`LATE`]).
    pub const STALE: u32 = 65536;
    /// A position step was rate-limited.
    pub const POSITION_RATE_LIMITED: u32 = 131072;
}

/// Why the coupling ended a run.
#[derive(Clone, Debug, PartialEq)]
pub enum RigStop {
    /// |z̄| of the translations beyond the rig's threshold, m.
    Dislocation { displacement: f64, threshold: f64 },
    /// A position or rate beyond its limit, or too many bad commands.
    Safety {
        what: &'static str,
        channel: usize,
        value: f64,
        limit: f64,
    },
    /// Too many late or missing measurements in a row.
    Watchdog { late: u32 },
    /// The rig is gone (stopped, unreachable, killed).
    Lost,
    /// The rig reports a fault of its own (`rig_status::FAULT`).
    RigFault,
    /// The rig ended the session with its own stop: its code and reason.
    RigStopped { code: StopCode, reason: String },
    /// The start-up could not take what it needs from the rig (a tare or a
    /// zero without a usable measurement); the text says what happened.
    StartUp(String),
}

impl RigStop {
    pub fn code(&self) -> StopCode {
        match self {
            RigStop::Dislocation { .. } => StopCode::Dislocation,
            RigStop::Safety { .. }
            | RigStop::Watchdog { .. }
            | RigStop::RigFault
            | RigStop::StartUp(_) => StopCode::Safety,
            RigStop::Lost | RigStop::RigStopped { .. } => StopCode::RigLost,
        }
    }
}

impl std::fmt::Display for RigStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RigStop::Dislocation {
                displacement,
                threshold,
            } => write!(
                f,
                "dislocation: |z̄| = {:.3} mm beyond the rig's {:.3} mm",
                displacement * 1e3,
                threshold * 1e3
            ),
            RigStop::Safety {
                what,
                channel,
                value,
                limit,
            } => {
                write!(
                    f,
                    "safety stop: {what} on channel {channel}: {value:.6e} beyond the limit {limit:.6e}"
                )
            }
            RigStop::Watchdog { late } => write!(
                f,
                "safety stop: watchdog, {late} late or missing measurements in a row"
            ),
            RigStop::Lost => write!(f, "rig lost"),
            RigStop::RigFault => write!(f, "safety stop: the rig reports a fault"),
            RigStop::RigStopped { code, reason } => write!(
                f,
                "the rig ended the session with code {} ({}): {reason}",
                *code as u16,
                code.name()
            ),
            RigStop::StartUp(text) => write!(f, "safety stop: start-up failed: {text}"),
        }
    }
}

/// What happened on the link, over a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CouplingStats {
    pub cycles: u64,
    pub late: u64,
    pub held: u64,
    pub not_finite: u64,
    pub saturated: u64,
    pub rate_limited: u64,
    pub bad_measurements: u64,
    /// Measurements not used because they answered a command more than
    /// `max_age` cycles old.
    pub stale: u64,
    /// Largest `tick − tick_echo`.
    pub max_latency_ticks: u64,
    /// Largest exchange time, s.
    pub max_round_trip: f64,
    pub deadline_misses: u64,
    /// Most a cycle started after its deadline, s.
    pub max_lateness: f64,
    pub link: RigCounters,
}

/// The phase a cycle belongs to (the `phase` field of `/rig_sequence`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    Tare = 1,
    Approach = 2,
    Load = 3,
    Settle = 4,
    Hold = 5,
    RampDown = 6,
}

/// A model coupled to a rig for one run.
pub struct Coupling {
    rig: Box<dyn Rig>,
    b: RigBinding,
    command: Command,
    measurement: Measurement,
    /// The last command that passed the checks.
    good: Command,
    z_offset: Vec<f64>,
    torque_offset: Vec<f64>,
    /// z̄ for the model (b_z) and τ̄f (f).
    z: Vec<f64>,
    applied: Vec<f64>,
    /// Per force channel: a translation (N) or a rotation (N·m).
    is_translation: Vec<bool>,
    position_is_translation: Vec<bool>,
    late_in_row: u32,
    bad_in_row: u32,
    tick: u64,
    flags: u32,
    round_trip: f64,
    stats: CouplingStats,
    record: Vec<f64>,
    lost: bool,
    epoch: Option<Instant>,
    /// How long before a deadline the wait stops sleeping.
    spin: Duration,
    cycles_since_epoch: u64,
    /// The link counters after the last cycle.
    link: RigCounters,
    /// Flags raised before the cycle's exchange (a missed deadline).
    pending_flags: u32,
    /// Whether the measurement buffer holds a fresh, finite measurement.
    last_fresh: bool,
    /// The last fresh, finite measurement.
    last_measurement: Measurement,
    /// The first channel whose set-point was rate-limited or saturated
    /// this cycle (for the events: what was limited).
    limited: Limited,
    /// The last measurement that was not finite: on which channel (a
    /// torque if `true`, else a displacement) and what it read.
    last_bad: Option<(bool, usize, f64)>,
}

/// Which set-points a cycle limited, by channel index (first of each).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Limited {
    /// A position channel whose step was rate-limited.
    pub position: Option<usize>,
    /// A force channel whose set-point was rate-limited.
    pub force_rate: Option<usize>,
    /// A force channel whose set-point was saturated.
    pub force_saturated: Option<usize>,
}

impl Coupling {
    /// Opens the session (not real-time) for a model with `f` free and `bz`
    /// measured coordinates.
    pub fn connect(
        mut rig: Box<dyn Rig>,
        binding: RigBinding,
        f: usize,
        bz: usize,
    ) -> Result<Coupling, RigError> {
        let s = &binding.setup;
        if s.position.len() != binding.position.len() || s.force.len() != binding.force.len() {
            return Err(RigError::new(
                "the rig binding's channels and indices disagree",
            ));
        }
        if binding.position.iter().any(|&i| i >= f) || binding.force.iter().any(|&k| k >= bz) {
            return Err(RigError::new(
                "a rig channel names a coordinate the model does not have",
            ));
        }
        if !(s.cycle > 0.0 && s.cycle.is_finite() && binding.step > 0.0 && binding.step.is_finite())
        {
            return Err(RigError::new(
                "the rig cycle and the model step must be positive",
            ));
        }
        rig.connect(s)?;
        let command = Command::new(s);
        let measurement = Measurement::new(s);
        let is_translation = s.force.iter().map(|c| c.unit == "m").collect();
        let position_is_translation = s.position.iter().map(|c| c.unit == "m").collect();
        let width = 3 * s.position.len() + 2 * s.force.len() + s.position.len() + 4;
        Ok(Coupling {
            good: command.clone(),
            command,
            measurement,
            z_offset: vec![0.0; s.force.len()],
            torque_offset: vec![0.0; s.position.len()],
            z: vec![0.0; bz],
            applied: vec![0.0; f],
            is_translation,
            position_is_translation,
            late_in_row: 0,
            bad_in_row: 0,
            tick: 0,
            flags: 0,
            round_trip: 0.0,
            stats: CouplingStats::default(),
            record: vec![0.0; width],
            lost: false,
            epoch: None,
            spin: SHORT_SPIN,
            cycles_since_epoch: 0,
            link: RigCounters::default(),
            pending_flags: 0,
            last_fresh: false,
            last_measurement: Measurement::new(s),
            limited: Limited::default(),
            last_bad: None,
            rig,
            b: binding,
        })
    }

    /// The name of the rig.
    pub fn rig_name(&self) -> String {
        self.rig.name()
    }

    pub fn binding(&self) -> &RigBinding {
        &self.b
    }

    /// z̄ for the model (b_z, measured-coordinate order).
    pub fn measured(&self) -> &[f64] {
        &self.z
    }

    /// τ̄f for the model (f; zero without torque feedback).
    pub fn applied(&self) -> &[f64] {
        &self.applied
    }

    /// Flags of the last cycle ([`rig_flags`]).
    pub fn flags(&self) -> u32 {
        self.flags
    }

    /// The channels the last cycle rate-limited or saturated.
    pub fn limited(&self) -> Limited {
        self.limited
    }

    /// `stop` with what the rig itself said, if it ended the session: a
    /// lost rig that sent a stop becomes [`RigStop::RigStopped`] with its
    /// code and reason. For after the loop (allocates).
    pub fn explain(&self, stop: RigStop) -> RigStop {
        match (stop, self.rig.stop_received()) {
            (RigStop::Lost, Some((code, reason))) => RigStop::RigStopped {
                code,
                reason: reason.to_string(),
            },
            (stop, _) => stop,
        }
    }

    pub fn stats(&self) -> CouplingStats {
        let mut s = self.stats.clone();
        s.link = self.rig.counters();
        s
    }

    /// Field names and units of [`Coupling::record`] (the `/rig` topic).
    pub fn fields(setup: &RigSetup) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let rate = |u: &str| format!("{u}/s");
        let force = |u: &str| {
            if u == "m" {
                "N".to_string()
            } else {
                "N*m".to_string()
            }
        };
        for c in &setup.position {
            out.push((format!("{}_command", c.name), c.unit.clone()));
        }
        for c in &setup.position {
            out.push((format!("{}_rate_command", c.name), rate(&c.unit)));
        }
        for c in &setup.force {
            out.push((format!("{}_force_command", c.name), force(&c.unit)));
        }
        for c in &setup.force {
            out.push((format!("{}_measured", c.name), c.unit.clone()));
        }
        for c in &setup.position {
            out.push((format!("{}_torque_measured", c.name), force(&c.unit)));
        }
        for c in &setup.position {
            out.push((format!("{}_applied", c.name), force(&c.unit)));
        }
        for (n, u) in [
            ("status", "1"),
            ("latency", "1"),
            ("flags", "1"),
            ("round_trip", "s"),
        ] {
            out.push((n.to_string(), u.to_string()));
        }
        out
    }

    /// The values of the last cycle, in [`Coupling::fields`] order: the
    /// command sent, the measurement as received, τ̄f as applied, the rig's
    /// status, `tick − tick_echo`, [`rig_flags`], the exchange time.
    pub fn record(&self) -> &[f64] {
        &self.record
    }

    fn fill_record(&mut self) {
        let (np, nf) = (self.command.positions.len(), self.command.forces.len());
        let r = &mut self.record;
        let mut at = 0;
        for v in self
            .command
            .positions
            .iter()
            .chain(&self.command.rates)
            .chain(&self.command.forces)
        {
            r[at] = *v;
            at += 1;
        }
        for v in self
            .measurement
            .displacements
            .iter()
            .chain(&self.measurement.torques)
        {
            r[at] = *v;
            at += 1;
        }
        for (i, &q) in self.b.position.iter().enumerate().take(np) {
            r[at + i] = self.applied[q];
        }
        at += np;
        debug_assert_eq!(at + 4, 4 * np + 2 * nf + 4);
        r[at] = f64::from(self.measurement.status);
        r[at + 1] = self.command.tick.saturating_sub(self.measurement.tick_echo) as f64;
        r[at + 2] = f64::from(self.flags);
        r[at + 3] = self.round_trip;
    }

    /// Waits for the next cycle's deadline when pacing against a clock (a
    /// no-op otherwise). [`Coupling::exchange`] does not wait: the run loop
    /// calls this first, so that its step time is compute time only.
    pub fn wait_for_cycle(&mut self) {
        self.wait_for_cycle_then(|| {});
    }

    /// Puts the last measurement that was used back in place of one that
    /// is not (stale or unusable); copies, allocates nothing.
    fn restore_last_measurement(&mut self) {
        self.measurement
            .displacements
            .copy_from_slice(&self.last_measurement.displacements);
        self.measurement
            .torques
            .copy_from_slice(&self.last_measurement.torques);
    }

    /// How long before each cycle's deadline [`Self::wait_for_cycle`]
    /// stops sleeping and spins (from [`crate::realtime::RealTime::spin`];
    /// [`SHORT_SPIN`] unless set).
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin.max(SHORT_SPIN);
    }

    /// The spin [`Self::set_spin`] set.
    pub fn spin(&self) -> Duration {
        self.spin
    }

    /// [`Self::wait_for_cycle`], calling `prepare` once shortly before the
    /// cycle is due — [`SHORT_SPIN`] (150 µs) before it, after the sleep
    /// and the spin that follows it ([`Self::set_spin`]), or at once when
    /// the cycle is already due: the moment to warm what
    /// the cycle will touch (the run loops evaluate the model once at the
    /// last step's inputs and warm the recording's ring,
    /// [`crate::record::RecordSink::prepare`]), so that the caches the
    /// sleep let go cold are warm when the step starts. Not called for a
    /// run not paced in real time.
    pub fn wait_for_cycle_then(&mut self, prepare: impl FnOnce()) {
        if !self.b.real_time {
            return;
        }
        let period = Duration::from_secs_f64(self.b.setup.cycle);
        let Some(epoch) = self.epoch else {
            // The first cycle starts the clock.
            self.epoch = Some(Instant::now());
            self.cycles_since_epoch = 1;
            return;
        };
        let deadline = epoch + period.mul_f64(self.cycles_since_epoch as f64);
        self.cycles_since_epoch += 1;
        let now = Instant::now();
        if now > deadline {
            prepare();
            // The last cycle's work ran past this cycle's deadline: counted
            // with how late; more than a cycle late, the clock starts anew
            // (no burst of cycles to catch up).
            let late = (now - deadline).as_secs_f64();
            self.stats.deadline_misses += 1;
            self.stats.max_lateness = self.stats.max_lateness.max(late);
            self.pending_flags |= rig_flags::DEADLINE_MISS;
            if now > deadline + period {
                self.epoch = Some(now);
                self.cycles_since_epoch = 1;
            }
            return;
        }
        // Sleep until `spin` before the deadline (not for less than 50 µs:
        // a sleep that short costs more than it gives), spin to the
        // warm-up, warm up, spin to the deadline.
        if deadline > now + self.spin + Duration::from_micros(50) {
            std::thread::sleep(deadline - now - self.spin);
        }
        while Instant::now() + SHORT_SPIN < deadline {
            std::hint::spin_loop();
        }
        prepare();
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
    }

    /// Sends `self.command` and takes the answer; `Err` only when the rig is lost.
    fn transfer(&mut self) -> Result<Exchange, RigStop> {
        self.command.tick = self.tick;
        self.tick += 1;
        // An in-process rig answers the command it is handed; one across a
        // link overwrites this with the tick its answer names.
        let answers_before = self.measurement.answers;
        self.measurement.answers = self.command.tick;
        let started = Instant::now();
        let got = self.rig.exchange(&self.command, &mut self.measurement);
        if got != Exchange::Fresh {
            self.measurement.answers = answers_before;
        }
        self.round_trip = started.elapsed().as_secs_f64();
        let link = self.rig.counters();
        if link != self.link {
            let rose = |now: u64, before: u64, bit: u32| if now > before { bit } else { 0 };
            let b = &self.link;
            self.flags |= rose(link.bad_crc, b.bad_crc, rig_flags::DROPPED_BAD_CRC)
                | rose(link.bad_length, b.bad_length, rig_flags::DROPPED_BAD_LENGTH)
                | rose(
                    link.wrong_session,
                    b.wrong_session,
                    rig_flags::DROPPED_WRONG_SESSION,
                )
                | rose(
                    link.old_sequence,
                    b.old_sequence,
                    rig_flags::DROPPED_OLD_SEQUENCE,
                )
                | rose(link.stranger, b.stranger, rig_flags::DROPPED_STRANGER)
                | rose(link.other, b.other, rig_flags::DROPPED_OTHER)
                | rose(
                    link.out_of_window,
                    b.out_of_window,
                    rig_flags::DROPPED_OUT_OF_WINDOW,
                )
                | rose(
                    link.unauthenticated,
                    b.unauthenticated,
                    rig_flags::DROPPED_UNAUTHENTICATED,
                );
            self.link = link;
        }
        self.stats.cycles += 1;
        self.stats.max_round_trip = self.stats.max_round_trip.max(self.round_trip);
        match got {
            Exchange::Fresh => {
                let m = &self.measurement;
                let age = self.command.tick.saturating_sub(m.answers);
                let finite = m
                    .displacements
                    .iter()
                    .chain(&m.torques)
                    .all(|v| v.is_finite());
                if !finite {
                    let bad = |v: &[f64]| v.iter().position(|x| !x.is_finite());
                    self.last_bad = bad(&m.displacements)
                        .map(|k| (false, k, m.displacements[k]))
                        .or_else(|| bad(&m.torques).map(|i| (true, i, m.torques[i])));
                }
                if finite && age > u64::from(self.b.limits.max_age) {
                    // An answer to an old command: not used, as a late one.
                    self.restore_last_measurement();
                    self.stats.stale += 1;
                    self.flags |= rig_flags::STALE | rig_flags::LATE;
                    self.late_in_row += 1;
                    Ok(Exchange::Late)
                } else if finite {
                    self.last_fresh = true;
                    self.last_measurement
                        .displacements
                        .copy_from_slice(&m.displacements);
                    self.last_measurement.torques.copy_from_slice(&m.torques);
                    self.late_in_row = 0;
                    let latency = self.command.tick.saturating_sub(m.tick_echo);
                    self.stats.max_latency_ticks = self.stats.max_latency_ticks.max(latency);
                    if m.status & rig_status::SEPARATED != 0 {
                        self.flags |= rig_flags::SEPARATED;
                    }
                    Ok(Exchange::Fresh)
                } else {
                    // Not used: the last good one is put back.
                    self.restore_last_measurement();
                    self.stats.bad_measurements += 1;
                    self.flags |= rig_flags::BAD_MEASUREMENT | rig_flags::LATE;
                    self.late_in_row += 1;
                    Ok(Exchange::Late)
                }
            }
            Exchange::Late => {
                self.stats.late += 1;
                self.flags |= rig_flags::LATE;
                self.late_in_row += 1;
                Ok(Exchange::Late)
            }
            Exchange::Lost => {
                self.lost = true;
                Err(RigStop::Lost)
            }
        }
    }

    /// The measured values as the model sees them, and the dislocation check.
    fn take_measurement(&mut self) -> Result<(), RigStop> {
        for (k, &z) in self.b.force.iter().enumerate() {
            self.z[z] = self.measurement.displacements[k] - self.z_offset[k];
        }
        if self.b.setup.torque_feedback {
            for (i, &q) in self.b.position.iter().enumerate() {
                self.applied[q] = self.measurement.torques[i] - self.torque_offset[i];
            }
        }
        if let Some(threshold) = self.b.dislocation {
            let d2: f64 = self
                .b
                .force
                .iter()
                .zip(&self.is_translation)
                .filter(|(_, t)| **t)
                .map(|(&z, _)| self.z[z] * self.z[z])
                .sum();
            let displacement = d2.sqrt();
            if !(displacement <= threshold) {
                return Err(RigStop::Dislocation {
                    displacement,
                    threshold,
                });
            }
        }
        Ok(())
    }

    /// One cycle of the run at model time `t`: the position channels of
    /// `q`, `qd` and the force channels of the complete reaction `reaction`
    /// (b_z) go out, z̄ and τ̄f come back ([`Coupling::measured`],
    /// [`Coupling::applied`]). See the module docs.
    pub fn exchange(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        reaction: &[f64],
    ) -> Result<(), RigStop> {
        self.flags = std::mem::take(&mut self.pending_flags);
        self.limited = Limited::default();
        let result = self.cycle(t, q, qd, reaction);
        self.fill_record();
        result
    }

    fn cycle(&mut self, t: f64, q: &[f64], qd: &[f64], reaction: &[f64]) -> Result<(), RigStop> {
        let scale = self.b.step / self.b.setup.cycle;
        let cycle = self.b.setup.cycle;
        let l = &self.b.limits;
        let mut finite = true;
        for (i, &k) in self.b.position.iter().enumerate() {
            let (p, v) = (q[k], qd[k] * scale);
            finite &= p.is_finite() && v.is_finite();
            self.command.positions[i] = p;
            self.command.rates[i] = v;
        }
        for (k, &z) in self.b.force.iter().enumerate() {
            let f = reaction[z];
            finite &= f.is_finite();
            self.command.forces[k] = f;
        }
        self.command.time = t;
        self.command.flags = 0;
        let holding = self.late_in_row >= l.late_hold;
        if !finite {
            self.stats.not_finite += 1;
            self.bad_in_row += 1;
            self.flags |= rig_flags::NOT_FINITE;
            if self.bad_in_row > l.bad_stop {
                return Err(RigStop::Safety {
                    what: "non-finite commands",
                    channel: 0,
                    value: f64::NAN,
                    limit: f64::from(l.bad_stop),
                });
            }
        } else {
            self.bad_in_row = 0;
            for i in 0..self.command.positions.len() {
                let (p, v) = (self.command.positions[i], self.command.rates[i]);
                let (max_p, max_v) = if self.position_is_translation[i] {
                    (l.max_translation, l.max_linear_rate)
                } else {
                    (l.max_angle, l.max_angular_rate)
                };
                if p.abs() > max_p {
                    return Err(RigStop::Safety {
                        what: "position limit",
                        channel: i,
                        value: p,
                        limit: max_p,
                    });
                }
                if v.abs() > max_v {
                    return Err(RigStop::Safety {
                        what: "rate limit",
                        channel: i,
                        value: v,
                        limit: max_v,
                    });
                }
                // The step from the last followed pose (after a hold the
                // model may be ahead): at most the rate limit's worth.
                let step = max_v * cycle;
                let last = self.good.positions[i];
                if self.stats.cycles > 0 && (p - last).abs() > step {
                    self.command.positions[i] = last + (p - last).clamp(-step, step);
                    self.flags |= rig_flags::POSITION_RATE_LIMITED;
                    self.limited.position.get_or_insert(i);
                    self.stats.rate_limited += 1;
                }
            }
            for k in 0..self.command.forces.len() {
                let (max_f, max_rate) = if self.is_translation[k] {
                    (l.max_force, l.max_force_rate)
                } else {
                    (l.max_torque, l.max_torque_rate)
                };
                let mut f = self.command.forces[k];
                if f.abs() > max_f {
                    f = f.clamp(-max_f, max_f);
                    self.flags |= rig_flags::SATURATED;
                    self.limited.force_saturated.get_or_insert(k);
                    self.stats.saturated += 1;
                }
                // The first cycle starts from the loaded state.
                if self.stats.cycles > 0 || self.good.forces[k] != 0.0 {
                    let step = max_rate * cycle;
                    let last = self.good.forces[k];
                    if (f - last).abs() > step {
                        f = last + (f - last).clamp(-step, step);
                        self.flags |= rig_flags::RATE_LIMITED;
                        self.limited.force_rate.get_or_insert(k);
                        self.stats.rate_limited += 1;
                    }
                }
                self.command.forces[k] = f;
            }
        }
        if !finite || holding {
            // The robot holds what it was last told to follow.
            self.command.positions.copy_from_slice(&self.good.positions);
            self.command.rates.fill(0.0);
            self.command.forces.copy_from_slice(&self.good.forces);
            self.command.flags |= command_flags::HOLD;
            self.flags |= rig_flags::HOLD;
            self.stats.held += 1;
        } else {
            self.good.positions.copy_from_slice(&self.command.positions);
            self.good.rates.copy_from_slice(&self.command.rates);
            self.good.forces.copy_from_slice(&self.command.forces);
        }
        let got = self.transfer()?;
        if got == Exchange::Late && self.late_in_row > self.b.limits.late_stop {
            return Err(RigStop::Watchdog {
                late: self.late_in_row,
            });
        }
        if got == Exchange::Fresh {
            if self.measurement.status & rig_status::FAULT != 0 {
                return Err(RigStop::RigFault);
            }
            self.take_measurement()?;
        }
        Ok(())
    }

    /// One sequence cycle: `positions`, `rates`, `forces` with `flags`.
    fn sequence_cycle(
        &mut self,
        phase: Phase,
        flags: u32,
        on_cycle: &mut dyn FnMut(&Coupling, Phase),
    ) -> Result<Exchange, RigStop> {
        self.wait_for_cycle();
        self.flags = std::mem::take(&mut self.pending_flags);
        self.limited = Limited::default();
        self.command.flags = flags;
        let got = self.transfer();
        // What the robot was last told: what a stop sequence holds.
        self.good.positions.copy_from_slice(&self.command.positions);
        self.good.rates.fill(0.0);
        self.good.forces.copy_from_slice(&self.command.forces);
        self.fill_record();
        on_cycle(self, phase);
        let got = got?;
        if got == Exchange::Late && self.late_in_row > self.b.limits.late_stop {
            return Err(RigStop::Watchdog {
                late: self.late_in_row,
            });
        }
        if got == Exchange::Fresh
            && self.measurement.status & rig_status::FAULT != 0
            && phase != Phase::Hold
            && phase != Phase::RampDown
        {
            return Err(RigStop::RigFault);
        }
        Ok(got)
    }

    /// The start-up sequence (see the module docs) towards the initial
    /// pose `q0` (f) and the initial reaction `reaction0` (b_z);
    /// `on_cycle` sees every cycle (for recording). Not real-time.
    ///
    /// The target pose and force are checked against the limits before
    /// the first cycle; the approach and the load take long enough for the
    /// rate limits; late answers count towards the watchdog; the robot's
    /// last commanded state is what the stop sequence holds if start-up
    /// fails part-way.
    pub fn start(
        &mut self,
        q0: &[f64],
        reaction0: &[f64],
        on_cycle: &mut dyn FnMut(&Coupling, Phase),
    ) -> Result<(), RigStop> {
        let seq = self.b.sequence.clone();
        let cycle = self.b.setup.cycle;
        let (np, nf) = (self.command.positions.len(), self.command.forces.len());
        let target: Vec<f64> = self.b.position.iter().map(|&k| q0[k]).collect();
        let force: Vec<f64> = self.b.force.iter().map(|&z| reaction0[z]).collect();
        if !target.iter().chain(&force).all(|v| v.is_finite()) {
            return Err(RigStop::Safety {
                what: "non-finite initial state",
                channel: 0,
                value: f64::NAN,
                limit: 0.0,
            });
        }
        self.command.positions.copy_from_slice(&target);
        self.command.forces.copy_from_slice(&force);
        self.check_startup_limits()?;
        let l = self.b.limits.clone();
        // Durations the rate limits allow: the cosine ramp's peak rate is
        // π/2 · |target| / duration, the load ramp's |force| / duration.
        let mut approach = seq.approach;
        for (i, &p) in target.iter().enumerate() {
            let max = if self.position_is_translation[i] {
                l.max_linear_rate
            } else {
                l.max_angular_rate
            };
            approach = approach.max(std::f64::consts::FRAC_PI_2 * p.abs() / max);
        }
        let mut load = seq.load;
        for (k, &f) in force.iter().enumerate() {
            let max = if self.is_translation[k] {
                l.max_force_rate
            } else {
                l.max_torque_rate
            };
            load = load.max(f.abs() / max);
        }
        let startup = seq.tare > 0 || approach > 0.0 || load > 0.0 || seq.settle_max > 0;
        // Tare: at the rig's home, no force.
        self.command.positions.fill(0.0);
        self.command.rates.fill(0.0);
        self.command.forces.fill(0.0);
        let mut torque_sum = vec![0.0; np];
        let mut fresh = 0u32;
        let (late_before, stale_before, bad_before) = (
            self.stats.late,
            self.stats.stale,
            self.stats.bad_measurements,
        );
        for _ in 0..seq.tare {
            if self.sequence_cycle(Phase::Tare, command_flags::STARTUP, on_cycle)?
                == Exchange::Fresh
            {
                fresh += 1;
                for (s, t) in torque_sum.iter_mut().zip(&self.measurement.torques) {
                    *s += t;
                }
            }
        }
        if fresh > 0 {
            for (o, s) in self.torque_offset.iter_mut().zip(&torque_sum) {
                *o = s / f64::from(fresh);
            }
        } else if seq.tare > 0 {
            return Err(RigStop::StartUp(format!(
                "the tare took no usable measurement in its {} cycles ({})",
                seq.tare,
                self.unusable(
                    self.stats.late - late_before,
                    self.stats.stale - stale_before,
                    self.stats.bad_measurements - bad_before
                )
            )));
        }
        // Approach: a smooth (cosine) ramp to the initial pose.
        let n = (approach / cycle).ceil() as u32;
        for k in 1..=n {
            let s = f64::from(k) / f64::from(n);
            let w = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
            let dw = 0.5 * std::f64::consts::PI * (std::f64::consts::PI * s).sin()
                / (f64::from(n) * cycle);
            for i in 0..np {
                self.command.positions[i] = w * target[i];
                self.command.rates[i] = dw * target[i];
            }
            self.sequence_cycle(Phase::Approach, command_flags::STARTUP, on_cycle)?;
        }
        self.command.positions.copy_from_slice(&target);
        self.command.rates.fill(0.0);
        // Load: the forces ramp to their initial values.
        let m = (load / cycle).ceil() as u32;
        for k in 1..=m {
            let s = f64::from(k) / f64::from(m);
            for j in 0..nf {
                self.command.forces[j] = s * force[j];
            }
            self.sequence_cycle(Phase::Load, command_flags::STARTUP, on_cycle)?;
        }
        self.command.forces.copy_from_slice(&force);
        // Settle; then zero the displacements on the last good measurement.
        let mut zero: Option<Vec<f64>> = None;
        let (late_before, stale_before, bad_before) = (
            self.stats.late,
            self.stats.stale,
            self.stats.bad_measurements,
        );
        for _ in 0..seq.settle_max {
            let got = self.sequence_cycle(Phase::Settle, command_flags::STARTUP, on_cycle)?;
            if got == Exchange::Fresh {
                zero = Some(self.measurement.displacements.clone());
                if self.measurement.status & rig_status::SETTLED != 0 {
                    break;
                }
            }
        }
        if startup {
            match zero.or_else(|| {
                self.last_fresh
                    .then(|| self.measurement.displacements.clone())
            }) {
                Some(z) => self.z_offset.copy_from_slice(&z),
                None => {
                    return Err(RigStop::StartUp(format!(
                        "no usable measurement to zero the displacements on in {} settle cycles ({})",
                        seq.settle_max,
                        self.unusable(
                            self.stats.late - late_before,
                            self.stats.stale - stale_before,
                            self.stats.bad_measurements - bad_before
                        )
                    )));
                }
            }
        }
        self.good.positions.copy_from_slice(&target);
        self.good.rates.fill(0.0);
        self.good.forces.copy_from_slice(&force);
        self.late_in_row = 0;
        Ok(())
    }

    /// What the start-up's unusable cycles were, for its error: how many
    /// came late, stale or not finite, and the last non-finite value by
    /// channel name. Not real-time.
    fn unusable(&self, late: u64, stale: u64, bad: u64) -> String {
        let mut text = format!("{late} late, {stale} stale, {bad} not finite");
        if let (true, Some((torque, i, v))) = (bad > 0, self.last_bad) {
            let s = &self.b.setup;
            let (what, channel) = if torque {
                ("torque about", s.position.get(i))
            } else {
                ("displacement along", s.force.get(i))
            };
            let name = channel.map_or("?", |c| c.name.as_str());
            text += &format!("; the last non-finite one measured the {what} `{name}` as {v}");
        }
        text
    }

    fn check_startup_limits(&self) -> Result<(), RigStop> {
        let l = &self.b.limits;
        for (i, &p) in self.command.positions.iter().enumerate() {
            let max = if self.position_is_translation[i] {
                l.max_translation
            } else {
                l.max_angle
            };
            if p.abs() > max {
                return Err(RigStop::Safety {
                    what: "initial position limit",
                    channel: i,
                    value: p,
                    limit: max,
                });
            }
        }
        for (k, &f) in self.command.forces.iter().enumerate() {
            let max = if self.is_translation[k] {
                l.max_force
            } else {
                l.max_torque
            };
            if f.abs() > max {
                return Err(RigStop::Safety {
                    what: "initial force limit",
                    channel: k,
                    value: f,
                    limit: max,
                });
            }
        }
        Ok(())
    }

    /// The stop sequence and the end of the session (see the module docs).
    /// Not real-time.
    pub fn stop(&mut self, code: StopCode, on_cycle: &mut dyn FnMut(&Coupling, Phase)) {
        if self.lost {
            return;
        }
        let seq = self.b.sequence.clone();
        let cycle = self.b.setup.cycle;
        let hold = (seq.hold / cycle).ceil() as u32;
        // Keep going on late answers: only a lost rig ends the sequence.
        self.late_in_row = 0;
        let held = self.good.clone();
        for _ in 0..hold {
            self.command.positions.copy_from_slice(&held.positions);
            self.command.forces.copy_from_slice(&held.forces);
            self.command.rates.fill(0.0);
            if self.sequence_cycle(Phase::Hold, command_flags::HOLD, on_cycle) == Err(RigStop::Lost)
            {
                return;
            }
            self.late_in_row = 0;
        }
        let ramp = (seq.ramp / cycle).ceil() as u32;
        for k in 1..=ramp {
            let s = 1.0 - f64::from(k) / f64::from(ramp);
            self.command.positions.copy_from_slice(&held.positions);
            for (f, g) in self.command.forces.iter_mut().zip(&held.forces) {
                *f = s * g;
            }
            if self.sequence_cycle(
                Phase::RampDown,
                command_flags::RAMP_DOWN | command_flags::HOLD,
                on_cycle,
            ) == Err(RigStop::Lost)
            {
                return;
            }
            self.late_in_row = 0;
        }
        self.rig.disconnect(code);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Channel;
    use std::sync::{Arc, Mutex};

    /// What the scripted rig saw and answers.
    #[derive(Default)]
    struct Log {
        commands: Vec<Command>,
        /// Answers by cycle (default Fresh).
        answers: Vec<(u64, Exchange)>,
        /// Displacement (m) and torque returned, by cycle.
        displacement: Option<Box<dyn Fn(u64) -> f64 + Send>>,
        torque: f64,
        status: u32,
        disconnected: Option<StopCode>,
    }

    struct Scripted(Arc<Mutex<Log>>);

    impl Rig for Scripted {
        fn name(&self) -> String {
            "scripted".into()
        }
        fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
            Ok(())
        }
        fn exchange(&mut self, command: &Command, m: &mut Measurement) -> Exchange {
            let mut log = self.0.lock().unwrap();
            let cycle = log.commands.len() as u64;
            log.commands.push(command.clone());
            let answer = log
                .answers
                .iter()
                .find(|(c, _)| *c == cycle)
                .map_or(Exchange::Fresh, |a| a.1);
            if answer == Exchange::Fresh {
                m.tick_echo = command.tick;
                let d = log.displacement.as_ref().map_or(0.0, |f| f(cycle));
                m.displacements.fill(d);
                m.torques.fill(log.torque);
                m.status = log.status;
            }
            answer
        }
        fn disconnect(&mut self, reason: StopCode) {
            self.0.lock().unwrap().disconnected = Some(reason);
        }
    }

    /// One rotation position channel (q[0]) and one translation force
    /// channel (z[0]), torque feedback, a 1 mm dislocation threshold.
    fn coupled(sequence: Sequence, log: &Arc<Mutex<Log>>) -> Coupling {
        let binding = RigBinding {
            setup: RigSetup {
                cycle: 0.004,
                position: vec![Channel::new("flex", "rad")],
                force: vec![Channel::new("z", "m")],
                torque_feedback: true,
            },
            position: vec![0],
            force: vec![0],
            dislocation: Some(1e-3),
            limits: Limits::default(),
            sequence,
            step: 0.001,
            real_time: false,
        };
        Coupling::connect(Box::new(Scripted(Arc::clone(log))), binding, 1, 1).expect("connects")
    }

    fn sent(log: &Arc<Mutex<Log>>) -> Vec<Command> {
        log.lock().unwrap().commands.clone()
    }

    #[test]
    fn a_cycle_sends_the_last_step_and_feeds_the_measurement_back() {
        let log = Arc::new(Mutex::new(Log {
            torque: -0.4,
            displacement: Some(Box::new(|_| 2e-5)),
            ..Log::default()
        }));
        let mut c = coupled(Sequence::immediate(), &log);
        c.exchange(0.5, &[0.3], &[2.0], &[800.0]).expect("cycle");
        let cmd = &sent(&log)[0];
        assert_eq!(
            (cmd.positions[0], cmd.forces[0], cmd.time, cmd.flags),
            (0.3, 800.0, 0.5, 0)
        );
        // The robot's time runs T/h = 4 times slower.
        assert_eq!(cmd.rates[0], 0.5);
        assert_eq!(c.measured(), [2e-5]);
        assert_eq!(c.applied(), [-0.4]);
        assert_eq!(c.flags(), 0);
    }

    #[test]
    fn a_non_finite_command_is_never_sent_and_too_many_stop_the_run() {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::immediate(), &log);
        c.exchange(0.0, &[0.2], &[0.0], &[500.0]).expect("good");
        c.exchange(0.001, &[f64::NAN], &[0.0], &[500.0])
            .expect("held");
        let cmd = sent(&log)[1].clone();
        assert_eq!(
            (cmd.positions[0], cmd.forces[0]),
            (0.2, 500.0),
            "the last good command again"
        );
        assert_ne!(cmd.flags & command_flags::HOLD, 0);
        assert_ne!(c.flags() & rig_flags::NOT_FINITE, 0);
        let mut stop = None;
        for k in 0..20 {
            if let Err(s) = c.exchange(0.002, &[0.2], &[0.0], &[f64::INFINITY]) {
                stop = Some((k, s));
                break;
            }
        }
        let (k, s) = stop.expect("stops");
        assert_eq!(
            k, 9,
            "bad_stop = 10: ten held cycles in a row (one above, nine here), the eleventh stops"
        );
        assert!(matches!(
            s,
            RigStop::Safety {
                what: "non-finite commands",
                ..
            }
        ));
        assert!(sent(&log).iter().all(|c| {
            c.positions
                .iter()
                .chain(&c.rates)
                .chain(&c.forces)
                .all(|v| v.is_finite())
        }));
    }

    #[test]
    fn limits_stop_saturate_and_rate_limit() {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::immediate(), &log);
        c.exchange(0.0, &[0.1], &[0.0], &[1000.0]).expect("first");
        // +1000 N in one 4 ms cycle is beyond 60 kN/s: 240 N per cycle.
        c.exchange(0.001, &[0.1], &[0.0], &[2000.0])
            .expect("rate-limited");
        assert_eq!(sent(&log)[1].forces[0], 1240.0);
        assert_ne!(c.flags() & rig_flags::RATE_LIMITED, 0);
        // Saturation at 6 kN (reached by rate-limited steps).
        for k in 0..40 {
            c.exchange(0.002 + f64::from(k) * 1e-3, &[0.1], &[0.0], &[9000.0])
                .expect("saturated");
        }
        assert_eq!(sent(&log).last().unwrap().forces[0], 6000.0);
        assert_ne!(c.flags() & rig_flags::SATURATED, 0);
        // A position beyond its limit stops the run; nothing is sent.
        let before = sent(&log).len();
        let s = c
            .exchange(0.1, &[3.0], &[0.0], &[6000.0])
            .expect_err("stops");
        assert!(
            matches!(
                s,
                RigStop::Safety {
                    what: "position limit",
                    channel: 0,
                    ..
                }
            ),
            "{s}"
        );
        assert_eq!(sent(&log).len(), before);
        let s = c
            .exchange(0.1, &[0.1], &[40.0], &[6000.0])
            .expect_err("stops");
        assert!(
            matches!(
                s,
                RigStop::Safety {
                    what: "rate limit",
                    ..
                }
            ),
            "{s}"
        );
    }

    #[test]
    fn the_watchdog_holds_then_stops_and_a_lost_rig_ends_the_run() {
        let answers = (1..40).map(|k| (k, Exchange::Late)).collect();
        let log = Arc::new(Mutex::new(Log {
            answers,
            displacement: Some(Box::new(|_| 1e-5)),
            ..Log::default()
        }));
        let mut c = coupled(Sequence::immediate(), &log);
        let mut result = Ok(());
        let mut cycles = 0;
        while result.is_ok() && cycles < 40 {
            result = c.exchange(0.0, &[0.1], &[0.0], &[100.0]);
            cycles += 1;
        }
        assert_eq!(result, Err(RigStop::Watchdog { late: 26 }));
        assert_eq!(cycles, 27, "one good cycle, then 26 late ones");
        let cmds = sent(&log);
        // Late measurements 1–3: the robot is told to hold from the 4th command on.
        assert!(cmds[..4].iter().all(|c| c.flags & command_flags::HOLD == 0));
        assert!(cmds[4..].iter().all(|c| c.flags & command_flags::HOLD != 0));
        assert_eq!(c.measured(), [1e-5], "the last measurement is kept");
        assert_eq!(c.stats().late, 26);
        // The stop sequence still talks to a rig that answers late…
        c.stop(StopCode::Safety, &mut |_, _| {});
        assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Safety));

        // … but not to a lost one.
        let log = Arc::new(Mutex::new(Log {
            answers: vec![(2, Exchange::Lost)],
            ..Log::default()
        }));
        let mut c = coupled(Sequence::default(), &log);
        let s = c
            .start(&[0.2], &[300.0], &mut |_, _| {})
            .expect_err("lost during start-up");
        assert_eq!(s, RigStop::Lost);
        let n = sent(&log).len();
        c.stop(StopCode::RigLost, &mut |_, _| {});
        assert_eq!(sent(&log).len(), n);
        assert_eq!(log.lock().unwrap().disconnected, None);
    }

    #[test]
    fn a_displacement_beyond_the_threshold_is_a_dislocation() {
        let log = Arc::new(Mutex::new(Log {
            displacement: Some(Box::new(|k| 2e-4 * k as f64)),
            ..Log::default()
        }));
        let mut c = coupled(Sequence::immediate(), &log);
        let mut k = 0;
        let stop = loop {
            if let Err(s) = c.exchange(0.0, &[0.1], &[0.0], &[100.0]) {
                break s;
            }
            k += 1;
        };
        assert_eq!(
            k, 6,
            "cycles 0–5 (up to 1.0 mm) pass; 1.2 mm in cycle 6 is the first beyond 1 mm"
        );
        let RigStop::Dislocation {
            displacement,
            threshold,
        } = stop
        else {
            panic!("{stop}")
        };
        assert!((displacement - 1.2e-3).abs() < 1e-15 && threshold == 1e-3);
        assert_eq!(stop.code(), StopCode::Dislocation);
    }

    #[test]
    fn start_up_tares_approaches_loads_and_zeroes_then_stop_holds_and_ramps_down() {
        let log = Arc::new(Mutex::new(Log {
            torque: 0.25,
            displacement: Some(Box::new(|_| 3e-5)),
            status: rig_status::READY | rig_status::SETTLED,
            ..Log::default()
        }));
        let seq = Sequence {
            tare: 5,
            approach: 0.04,
            load: 0.02,
            settle_max: 10,
            hold: 0.008,
            ramp: 0.016,
        };
        let mut c = coupled(seq, &log);
        let mut phases = Vec::new();
        c.start(&[0.6], &[400.0], &mut |_, p| phases.push(p))
            .expect("starts");
        use Phase::*;
        // 5 tare; the approach stretched from 10 cycles to 40 so that its
        // peak rate π/2 · 0.6 rad / 0.16 s stays under 6 rad/s; 5 load;
        // 1 settle (SETTLED at once).
        assert_eq!(phases.len(), 51);
        assert!(
            phases[..5].iter().all(|p| *p == Tare) && phases[5..45].iter().all(|p| *p == Approach)
        );
        assert!(phases[45..50].iter().all(|p| *p == Load) && phases[50] == Settle);
        let cmds = sent(&log);
        assert!(
            cmds[..5]
                .iter()
                .all(|c| c.positions[0] == 0.0 && c.forces[0] == 0.0)
        );
        assert!(
            cmds[5..45]
                .windows(2)
                .all(|w| w[1].positions[0] > w[0].positions[0]),
            "a monotonic approach"
        );
        assert!(
            cmds[5..45].iter().all(|c| c.rates[0] <= 6.0),
            "within the rate limit"
        );
        assert!(
            cmds[5..45]
                .windows(2)
                .all(|w| (w[1].positions[0] - w[0].positions[0]) <= 6.0 * 0.004)
        );
        assert!((cmds[44].positions[0] - 0.6).abs() < 1e-15 && cmds[44].forces[0] == 0.0);
        assert_eq!(cmds[49].forces[0], 400.0);
        assert!(
            cmds[..51]
                .iter()
                .all(|c| c.flags & command_flags::STARTUP != 0)
        );
        // The tare and the zero: the first run cycle sees τ̄f = 0, z̄ = 0.
        c.exchange(0.0, &[0.6], &[0.0], &[400.0])
            .expect("first cycle");
        assert_eq!(c.applied(), [0.0]);
        assert_eq!(c.measured(), [0.0]);
        let mut phases = Vec::new();
        c.stop(StopCode::Completed, &mut |_, p| phases.push(p));
        assert_eq!(phases, [vec![Hold; 2], vec![RampDown; 4]].concat());
        let cmds = sent(&log);
        let tail = &cmds[cmds.len() - 6..];
        assert!(tail.iter().all(|c| c.flags & command_flags::HOLD != 0));
        assert!(tail[..2].iter().all(|c| c.forces[0] == 400.0));
        assert_eq!(
            tail.iter().skip(2).map(|c| c.forces[0]).collect::<Vec<_>>(),
            [300.0, 200.0, 100.0, 0.0]
        );
        assert!(tail.iter().all(|c| c.positions[0] == 0.6));
        assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Completed));
    }

    #[test]
    fn real_time_pacing_keeps_the_cycle_and_counts_a_late_start() {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::immediate(), &log);
        c.b.real_time = true;
        let t0 = Instant::now();
        for _ in 0..5 {
            c.wait_for_cycle();
            c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
        }
        // Cycles 0..4 start at 0, 4, …, 16 ms.
        let elapsed = t0.elapsed().as_secs_f64();
        assert!((0.016..0.2).contains(&elapsed), "{elapsed}");
        assert_eq!(c.stats().deadline_misses, 0);
        // A step that overruns its cycle makes the next one start late.
        std::thread::sleep(Duration::from_millis(9));
        c.wait_for_cycle();
        let s = c.stats();
        assert_eq!(s.deadline_misses, 1);
        assert!(s.max_lateness > 0.0, "{s:?}");
        c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
        assert_ne!(
            c.flags() & rig_flags::DEADLINE_MISS,
            0,
            "the late cycle is flagged"
        );
    }

    #[test]
    fn a_long_spin_keeps_the_cycle_and_warms_up_shortly_before_each_deadline() {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::immediate(), &log);
        c.b.real_time = true;
        let cycle = Duration::from_secs_f64(c.b.setup.cycle);
        assert_eq!(c.spin(), SHORT_SPIN, "short unless set");
        c.set_spin(crate::realtime::long_spin(cycle));
        assert_eq!(c.spin(), cycle * 9 / 10);
        let before = Instant::now();
        c.wait_for_cycle();
        for k in 1..=5u32 {
            let mut warmed = None;
            c.wait_for_cycle_then(|| warmed = Some(Instant::now()));
            let due = Instant::now();
            let warmed = warmed.expect("the warm-up ran");
            // Deadline k is k cycles after the clock started (at or after
            // `before`): the warm-up no earlier than SHORT_SPIN before it,
            // the wait not over before it.
            assert!(
                warmed + SHORT_SPIN >= before + cycle * k,
                "cycle {k}: warmed too early"
            );
            assert!(
                warmed <= due && due >= before + cycle * k,
                "cycle {k}: the wait ended early"
            );
            c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
        }
        assert!(before.elapsed() < Duration::from_secs(10));
        // A setting shorter than the warm-up's lead is the short spin.
        c.set_spin(Duration::ZERO);
        assert_eq!(c.spin(), SHORT_SPIN);
    }

    #[test]
    fn a_target_beyond_the_limits_is_refused_before_the_robot_moves_and_a_failed_start_holds_where_it_was()
     {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::default(), &log);
        let s = c
            .start(&[3.0], &[100.0], &mut |_, _| {})
            .expect_err("beyond max_angle");
        assert!(
            matches!(
                s,
                RigStop::Safety {
                    what: "initial position limit",
                    ..
                }
            ),
            "{s}"
        );
        assert!(sent(&log).is_empty(), "nothing was sent");
        let s = c
            .start(&[0.5], &[9000.0], &mut |_, _| {})
            .expect_err("beyond max_force");
        assert!(
            matches!(
                s,
                RigStop::Safety {
                    what: "initial force limit",
                    ..
                }
            ),
            "{s}"
        );
        assert!(sent(&log).is_empty());

        // The rig stops answering during the load: the watchdog stops the
        // start-up, and the stop sequence holds the pose and force the robot
        // was last given — not the home pose — and ramps that force down.
        let answers = (40..200).map(|k| (k, Exchange::Late)).collect();
        let log = Arc::new(Mutex::new(Log {
            answers,
            status: rig_status::READY,
            ..Log::default()
        }));
        let seq = Sequence {
            tare: 5,
            approach: 0.1,
            load: 0.4,
            settle_max: 10,
            hold: 0.008,
            ramp: 0.008,
        };
        let mut c = coupled(seq, &log);
        let s = c
            .start(&[0.5], &[1000.0], &mut |_, _| {})
            .expect_err("late answers");
        assert_eq!(s, RigStop::Watchdog { late: 26 });
        let last = sent(&log).last().unwrap().clone();
        assert_eq!(last.positions[0], 0.5);
        assert!(
            last.forces[0] > 0.0 && last.forces[0] < 1000.0,
            "part-way through the load: {}",
            last.forces[0]
        );
        c.stop(s.code(), &mut |_, _| {});
        let cmds = sent(&log);
        let tail = &cmds[cmds.len() - 4..];
        assert!(
            tail.iter()
                .all(|c| c.positions[0] == 0.5 && c.flags & command_flags::HOLD != 0)
        );
        assert_eq!(
            tail[..2].iter().map(|c| c.forces[0]).collect::<Vec<_>>(),
            [last.forces[0]; 2]
        );
        assert_eq!(tail[3].forces[0], 0.0);
        assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Safety));
    }

    #[test]
    fn a_fault_of_the_rig_stops_the_run_and_a_hold_keeps_the_pose_the_robot_followed() {
        let log = Arc::new(Mutex::new(Log {
            status: rig_status::READY,
            ..Log::default()
        }));
        let mut c = coupled(Sequence::immediate(), &log);
        c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("ready");
        log.lock().unwrap().status = rig_status::FAULT;
        assert_eq!(
            c.exchange(0.001, &[0.1], &[0.0], &[100.0]),
            Err(RigStop::RigFault)
        );

        // Late answers: from the 4th command on the robot holds 0.1 rad
        // while the model moves on; the stop sequence holds 0.1 rad too.
        let answers = (1..40).map(|k| (k, Exchange::Late)).collect();
        let log = Arc::new(Mutex::new(Log {
            answers,
            ..Log::default()
        }));
        let mut c = coupled(
            Sequence {
                hold: 0.004,
                ramp: 0.004,
                ..Sequence::immediate()
            },
            &log,
        );
        let mut k = 0;
        while c
            .exchange(0.0, &[0.1 + 0.01 * f64::from(k)], &[0.0], &[100.0])
            .is_ok()
        {
            k += 1;
        }
        let cmds = sent(&log);
        assert!(
            cmds[4..]
                .iter()
                .all(|c| c.positions[0] == cmds[3].positions[0]),
            "held"
        );
        c.stop(StopCode::Safety, &mut |_, _| {});
        let cmds = sent(&log);
        assert!(
            cmds[cmds.len() - 2..]
                .iter()
                .all(|c| c.positions[0] == cmds[3].positions[0])
        );
    }

    #[test]
    fn a_non_finite_measurement_is_never_used_nor_zeroed_on() {
        // NaN on the settle cycles: the zero comes from the last finite one.
        let log = Arc::new(Mutex::new(Log {
            displacement: Some(Box::new(|k| if k >= 3 { f64::NAN } else { 2e-5 })),
            ..Log::default()
        }));
        let seq = Sequence {
            tare: 2,
            approach: 0.0,
            load: 0.0,
            settle_max: 3,
            hold: 0.0,
            ramp: 0.0,
        };
        let mut c = coupled(seq, &log);
        c.start(&[0.0], &[0.0], &mut |_, _| {})
            .expect("starts on the last finite measurement");
        c.exchange(0.0, &[0.0], &[0.0], &[0.0])
            .expect("late, not used");
        assert_eq!(
            c.measured(),
            [0.0],
            "z̄ from the last good measurement, less its zero"
        );
        assert_ne!(c.flags() & rig_flags::BAD_MEASUREMENT, 0);
        // A dislocation check cannot be disabled by NaN.
        let log = Arc::new(Mutex::new(Log {
            displacement: Some(Box::new(|_| f64::NAN)),
            ..Log::default()
        }));
        let mut c = coupled(Sequence::immediate(), &log);
        for _ in 0..5 {
            c.exchange(0.0, &[0.0], &[0.0], &[0.0]).expect("late");
            assert!(c.measured().iter().all(|z| z.is_finite()));
        }
    }

    #[test]
    fn a_failed_tare_names_the_channel_and_what_it_read() {
        // every tare answer carries a NaN torque
        let log = Arc::new(Mutex::new(Log {
            torque: f64::NAN,
            ..Log::default()
        }));
        let seq = Sequence {
            tare: 4,
            ..Sequence::immediate()
        };
        let mut c = coupled(seq.clone(), &log);
        let s = c
            .start(&[0.2], &[100.0], &mut |_, _| {})
            .expect_err("no tare");
        assert_eq!(
            s.to_string(),
            "safety stop: start-up failed: the tare took no usable measurement in its 4 cycles (0 late, 0 stale, 4 not finite; the last non-finite one measured the torque about `flex` as NaN)"
        );
        assert_eq!(s.code(), StopCode::Safety);
        // no answer at all: how many were late, no channel to name
        let answers = (0..4).map(|k| (k, Exchange::Late)).collect();
        let log = Arc::new(Mutex::new(Log {
            answers,
            ..Log::default()
        }));
        let mut c = coupled(seq, &log);
        let s = c
            .start(&[0.2], &[100.0], &mut |_, _| {})
            .expect_err("no tare");
        assert_eq!(
            s.to_string(),
            "safety stop: start-up failed: the tare took no usable measurement in its 4 cycles (4 late, 0 stale, 0 not finite)"
        );
    }

    #[test]
    fn a_limited_position_step_is_told_from_a_limited_force() {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut c = coupled(Sequence::immediate(), &log);
        c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("first");
        // a step of 0.2 rad in one 4 ms cycle: beyond 6 rad/s · 4 ms
        c.exchange(0.001, &[0.3], &[0.0], &[100.0])
            .expect("limited");
        assert_ne!(c.flags() & rig_flags::POSITION_RATE_LIMITED, 0);
        assert_eq!(
            c.flags() & rig_flags::RATE_LIMITED,
            0,
            "no force was limited"
        );
        assert_eq!(
            c.limited(),
            Limited {
                position: Some(0),
                ..Limited::default()
            }
        );
        // a force step beyond 60 kN/s · 4 ms
        c.exchange(0.002, &[0.3], &[0.0], &[1000.0])
            .expect("limited");
        assert_ne!(c.flags() & rig_flags::RATE_LIMITED, 0);
        assert_eq!(c.limited().force_rate, Some(0));
        // the next cycle within the limits clears them
        let last = sent(&log).last().unwrap().clone();
        c.exchange(0.003, &last.positions, &[0.0], &last.forces)
            .expect("clean");
        assert_eq!(c.limited(), Limited::default());
    }

    #[test]
    fn an_answer_older_than_max_age_is_stale_and_held_as_a_late_one() {
        struct Old(u64);
        impl Rig for Old {
            fn name(&self) -> String {
                "old".into()
            }
            fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
                Ok(())
            }
            fn exchange(&mut self, command: &Command, m: &mut Measurement) -> Exchange {
                // answers the command `self.0` cycles back, its value the tick
                m.answers = command.tick.saturating_sub(self.0);
                m.tick_echo = m.answers;
                m.displacements.fill(m.answers as f64 * 1e-6);
                Exchange::Fresh
            }
            fn disconnect(&mut self, _: StopCode) {}
        }
        let binding = |age: u64| {
            let log = Arc::new(Mutex::new(Log::default()));
            let mut b = coupled(Sequence::immediate(), &log).b;
            b.limits.late_stop = 5;
            (Box::new(Old(age)), b)
        };
        // two cycles old: used
        let (rig, b) = binding(2);
        let mut c = Coupling::connect(rig, b, 1, 1).unwrap();
        for k in 0..10 {
            c.exchange(0.0, &[0.1], &[0.0], &[100.0])
                .expect("fresh enough");
            assert_eq!(c.flags() & rig_flags::LATE, 0);
            assert_eq!(c.measured()[0], (k as u64).saturating_sub(2) as f64 * 1e-6);
        }
        assert_eq!(c.stats().stale, 0);
        // three: stale from the 4th cycle on, the last good value held, the
        // robot told to hold, then the watchdog
        let (rig, b) = binding(3);
        let mut c = Coupling::connect(rig, b, 1, 1).unwrap();
        let mut k = 0;
        let stop = loop {
            match c.exchange(0.0, &[0.1], &[0.0], &[100.0]) {
                Ok(()) => {}
                Err(s) => break s,
            }
            if k >= 3 {
                assert_ne!(c.flags() & rig_flags::STALE, 0, "cycle {k}");
                assert_ne!(c.flags() & rig_flags::LATE, 0, "cycle {k}");
                assert_eq!(c.measured()[0], 0.0, "cycle {k}: the answer to tick 0 held");
            }
            k += 1;
        };
        assert_eq!(stop, RigStop::Watchdog { late: 6 });
        let s = c.stats();
        assert_eq!((s.stale, s.late), (6, 0), "{s:?}");
    }
}
