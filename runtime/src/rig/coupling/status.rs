//! What a coupling reports: the flags of a cycle, why it stopped a run,
//! what the link saw over a run, the phase of a sequence cycle.

use crate::rig::{RigCounters, StopCode};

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
