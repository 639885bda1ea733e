//! The HiL coupling (docs/theory.md §9): what the model and a rig exchange every
//! control cycle, and the [`Rig`] trait every rig implements — a simulated
//! one in this process ([`sim`]) or a remote one over the UDP protocol of
//! `docs/protocol.md` ([`protocol`], [`udp`]).
//!
//! A rig knows channels by name and unit, never the model's internals:
//! - **position channels**: the free coordinates of the artificial joint the
//!   robot follows (position control), with their rates;
//! - **force channels**: the joint's measured coordinates z̄; the command
//!   carries the reaction set-points f^r along them (force control) and the
//!   measurement the displacements z̄ the rig measured;
//! - **torque feedback**: with `torque_feedback`, the measurement carries
//!   the torques τ̄f the rig measured about each position channel.
//!
//! Sign convention of the set-points: `forces[k]` is f^r_k, the generalised
//! force the implant exerts **on the model's child body** along +z̄_k (N
//! along a translation, N·m about a rotation). The robot loads the implant
//! with the opposite, −f^r, so that the implant has to answer with f^r; if
//! it cannot (the head is levered out of the cup), z̄ grows. `torques[i]` is
//! the generalised torque the implant exerts on the child body about +q_i
//! (friction opposes the motion, so it is negative for a positive rate).
//!
//! Timing: every model step is one control cycle with one exchange (the
//! model step is the robot's cycle divided by the scaling factor). The
//! command carries the state the step starts from and the reaction the
//! last step computed; the newest measurement it takes back enters this
//! step's equations (a late or stale one leaves the last good one in place,
//! `coupling`).

pub mod coupling;
pub mod protocol;
pub mod sim;
pub mod udp;

use std::fmt;

/// One exchanged channel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Channel {
    pub name: String,
    /// SI unit (`rad`, `m`, …) of the coordinate.
    pub unit: String,
}

impl Channel {
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Channel {
        Channel {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// What a session exchanges, fixed when it opens (the protocol's hello).
#[derive(Clone, Debug, PartialEq)]
pub struct RigSetup {
    /// The robot's control cycle, s.
    pub cycle: f64,
    /// Position-controlled free coordinates, in command order.
    pub position: Vec<Channel>,
    /// Force-controlled measured coordinates, in command order.
    pub force: Vec<Channel>,
    /// Whether the measurement carries τ̄f about the position channels.
    pub torque_feedback: bool,
}

/// Bits of [`Command::flags`].
pub mod command_flags {
    /// Hold the last good pose and force (the runtime's safe reaction).
    pub const HOLD: u32 = 1;
    /// Ramp the force set-points towards zero (end of a stop sequence).
    pub const RAMP_DOWN: u32 = 2;
    /// Start-up: the command is part of the approach to the initial pose.
    pub const STARTUP: u32 = 4;
}

/// Bits of [`Measurement::status`].
pub mod rig_status {
    /// The rig is ready and follows commands.
    pub const READY: u32 = 1;
    /// The rig has reached the commanded pose and force within tolerance.
    pub const SETTLED: u32 = 2;
    /// The rig detected a fault of its own and holds.
    pub const FAULT: u32 = 4;
    /// The rig saw the implant come apart (e.g. the head out of the cup).
    pub const SEPARATED: u32 = 8;
}

/// The model's side of one cycle. Buffers are sized once by
/// [`Command::new`]; the real-time loop only overwrites them.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// Counts cycles from 0; the rig echoes it back (latency measurement).
    pub tick: u64,
    /// Model time of the values, s.
    pub time: f64,
    /// Desired value of every position channel (SI).
    pub positions: Vec<f64>,
    /// Their rates (SI per second), the robot's velocity feed-forward.
    pub rates: Vec<f64>,
    /// f^r along every force channel (see the module docs).
    pub forces: Vec<f64>,
    /// [`command_flags`].
    pub flags: u32,
}

impl Command {
    pub fn new(setup: &RigSetup) -> Command {
        Command {
            tick: 0,
            time: 0.0,
            positions: vec![0.0; setup.position.len()],
            rates: vec![0.0; setup.position.len()],
            forces: vec![0.0; setup.force.len()],
            flags: 0,
        }
    }
}

/// The rig's side of one cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// The tick of the newest command the rig had applied.
    pub tick_echo: u64,
    /// The tick of the command this measurement answers: the newest the
    /// rig had received when it measured. The coupling presets it to the
    /// tick of the command it hands to [`Rig::exchange`] (an in-process rig
    /// answers that one); a rig across a link writes the tick its answer
    /// names, so that an old answer is known as old (`Limits::max_age`).
    pub answers: u64,
    /// The rig's time of the measurement, s.
    pub time: f64,
    /// z̄ along every force channel (SI).
    pub displacements: Vec<f64>,
    /// τ̄f about every position channel (zero without torque feedback).
    pub torques: Vec<f64>,
    /// [`rig_status`].
    pub status: u32,
}

impl Measurement {
    pub fn new(setup: &RigSetup) -> Measurement {
        Measurement {
            tick_echo: 0,
            answers: 0,
            time: 0.0,
            displacements: vec![0.0; setup.force.len()],
            torques: vec![0.0; setup.position.len()],
            status: 0,
        }
    }
}

/// What one [`Rig::exchange`] got.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Exchange {
    /// A new measurement was written.
    Fresh,
    /// No new measurement arrived in time; the old one is left in place.
    Late,
    /// The rig is gone (its process died, the link closed).
    Lost,
}

/// Why a session ended (the protocol's stop message).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum StopCode {
    Completed = 0,
    Interrupted = 1,
    Dislocation = 2,
    Safety = 3,
    RigLost = 4,
    ModelFailed = 5,
}

impl StopCode {
    /// The code's name in `docs/protocol.md` (`Interrupted`, …).
    pub fn name(self) -> &'static str {
        match self {
            StopCode::Completed => "Completed",
            StopCode::Interrupted => "Interrupted",
            StopCode::Dislocation => "Dislocation",
            StopCode::Safety => "Safety",
            StopCode::RigLost => "RigLost",
            StopCode::ModelFailed => "ModelFailed",
        }
    }

    pub fn from_u16(v: u16) -> Option<StopCode> {
        Some(match v {
            0 => StopCode::Completed,
            1 => StopCode::Interrupted,
            2 => StopCode::Dislocation,
            3 => StopCode::Safety,
            4 => StopCode::RigLost,
            5 => StopCode::ModelFailed,
            _ => return None,
        })
    }
}

/// Link statistics of a rig (all zero for an in-process one).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct RigCounters {
    pub sent: u64,
    pub received: u64,
    /// Packets dropped, by why.
    pub bad_crc: u64,
    pub bad_length: u64,
    pub wrong_session: u64,
    pub old_sequence: u64,
    pub stranger: u64,
    pub other: u64,
    /// A sequence number more than [`protocol::SEQUENCE_WINDOW`] ahead of
    /// the last one applied.
    pub out_of_window: u64,
    /// A tag that is not the packet's under the session's key.
    pub unauthenticated: u64,
}

impl RigCounters {
    /// Every packet dropped, whatever why.
    pub fn dropped(&self) -> u64 {
        self.bad_crc
            + self.bad_length
            + self.wrong_session
            + self.old_sequence
            + self.stranger
            + self.other
            + self.out_of_window
            + self.unauthenticated
    }
}

/// A rig could not be opened or failed outside the real-time loop.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RigError {
    pub message: String,
}

impl RigError {
    pub fn new(message: impl Into<String>) -> RigError {
        RigError {
            message: message.into(),
        }
    }
}

impl fmt::Display for RigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for RigError {}

/// A rig: a robot with its sensors and the implant on it, real or simulated.
pub trait Rig: Send {
    /// A short name for reports (`sim:thr`, `udp://127.0.0.1:5005`).
    fn name(&self) -> String;

    /// Opens a session for `setup` (not real-time: may allocate, block,
    /// handshake). Fails if the rig cannot serve these channels.
    fn connect(&mut self, setup: &RigSetup) -> Result<(), RigError>;

    /// One control cycle: hands `command` to the rig and writes the newest
    /// measurement into `measurement` (sized by [`Measurement::new`]).
    /// Real-time: allocates, locks and prints nothing, and returns within
    /// the cycle.
    fn exchange(&mut self, command: &Command, measurement: &mut Measurement) -> Exchange;

    /// Ends the session with `reason` (not real-time).
    fn disconnect(&mut self, reason: StopCode);

    /// Link statistics so far.
    fn counters(&self) -> RigCounters {
        RigCounters::default()
    }

    /// The stop the rig itself sent, with its reason, if it ended the
    /// session (a remote rig; `None` for one in process).
    fn stop_received(&self) -> Option<(StopCode, &str)> {
        None
    }
}
