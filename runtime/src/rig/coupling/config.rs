//! What a coupling is set up with: the limits it enforces, the durations
//! of its start-up and stop sequences, and how a model's rig block maps
//! onto the exchange.

use crate::rig::{RigError, RigSetup};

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
    /// ([`crate::rig::Measurement::answers`]) — to be used; an older one is stale and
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
