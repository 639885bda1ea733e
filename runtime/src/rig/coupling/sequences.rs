//! The start-up and stop sequences around a run ([`Coupling::start`],
//! [`Coupling::stop`]; see the module docs of [`super`]).

use super::{Coupling, Limited, Phase, RigStop};
use crate::rig::{Exchange, StopCode, command_flags, rig_status};

impl Coupling {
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

    /// The start-up's targets: the position channels' values of `q0` (f)
    /// and the force channels' of `reaction0` (b_z). Allocates.
    fn startup_targets(&self, q0: &[f64], reaction0: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(f64::NAN);
        (
            self.b.position.iter().map(|&k| at(q0, k)).collect(),
            self.b.force.iter().map(|&z| at(reaction0, z)).collect(),
        )
    }

    /// How long the approach to `target` and the load to `force` take, s:
    /// the sequence's durations, longer where the rate limits need it (the
    /// cosine ramp's peak rate is π/2 · |target| / duration, the load
    /// ramp's |force| / duration).
    fn ramp_durations(&self, target: &[f64], force: &[f64]) -> (f64, f64) {
        let (seq, l) = (&self.b.sequence, &self.b.limits);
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
        (approach, load)
    }

    /// The most cycles [`Self::start`] towards `q0` and `reaction0` can
    /// take: the tare's, the approach's, the load's and every settle cycle
    /// (a start-up that settles early takes fewer). Not real-time.
    pub fn startup_cycles_at_most(&self, q0: &[f64], reaction0: &[f64]) -> u64 {
        let (target, force) = self.startup_targets(q0, reaction0);
        let (approach, load) = self.ramp_durations(&target, &force);
        let seq = &self.b.sequence;
        u64::from(seq.tare)
            + ramp_cycles(approach, self.b.setup.cycle)
            + ramp_cycles(load, self.b.setup.cycle)
            + u64::from(seq.settle_max)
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
        let (target, force) = self.startup_targets(q0, reaction0);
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
        let (approach, load) = self.ramp_durations(&target, &force);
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
        let n = u32::try_from(ramp_cycles(approach, cycle)).unwrap_or(u32::MAX);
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
        let m = u32::try_from(ramp_cycles(load, cycle)).unwrap_or(u32::MAX);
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

/// The cycles of a ramp lasting `duration` at `cycle` (whole cycles, the
/// last one reaching the end; 0 for a ramp that takes no time).
fn ramp_cycles(duration: f64, cycle: f64) -> u64 {
    (duration / cycle).ceil() as u64
}
