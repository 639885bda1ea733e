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
//! **Pacing** ([`Coupling::wait_for_cycle_then`]): a real-time run's
//! cycles keep the robot's period by a [`Clock`] — the monotonic clock
//! ([`MonotonicClock`]) unless one is given ([`Coupling::set_clock`]; a
//! test paces by [`VirtualClock`]).
//!
//! Everything is sized in [`Coupling::connect`]: `exchange` allocates,
//! locks and prints nothing (besides what the rig itself does).
//!
//! Files: `config.rs` (limits, sequences, the binding), `status.rs` (flags,
//! stops, statistics, phases), `cycle.rs` (one cycle with its checks),
//! `sequences.rs` (start-up and stop), `pacing.rs` (the clock).
mod config;
mod cycle;
mod pacing;
mod sequences;
mod status;
#[cfg(test)]
mod tests;

pub use config::{Limits, RigBinding, Sequence};
pub use pacing::{Clock, MonotonicClock, VirtualClock};
pub use status::{CouplingStats, Phase, RigStop, rig_flags};

use super::{Command, Measurement, Rig, RigCounters, RigError, RigSetup};
use crate::realtime::SHORT_SPIN;
use std::time::{Duration, Instant};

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
    /// What paces the cycles of a real-time run.
    clock: Box<dyn Clock>,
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
            clock: Box::new(MonotonicClock),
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
}
