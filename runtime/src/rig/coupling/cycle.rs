//! One cycle of a run ([`Coupling::exchange`]): the command from the last
//! step, the runtime's checks on it, the exchange, the measurement checked
//! and handed to the model (see the module docs of [`super`]).

use super::{Coupling, Limited, RigStop, rig_flags};
use crate::rig::{Exchange, command_flags, rig_status};

impl Coupling {
    /// Sends `self.command` and takes the answer; `Err` only when the rig is lost.
    pub(super) fn transfer(&mut self) -> Result<Exchange, RigStop> {
        self.command.tick = self.tick;
        self.tick += 1;
        // An in-process rig answers the command it is handed; one across a
        // link overwrites this with the tick its answer names.
        let answers_before = self.measurement.answers;
        self.measurement.answers = self.command.tick;
        let started = self.clock.now();
        let got = self.rig.exchange(&self.command, &mut self.measurement);
        if got != Exchange::Fresh {
            self.measurement.answers = answers_before;
        }
        self.round_trip = self
            .clock
            .now()
            .saturating_duration_since(started)
            .as_secs_f64();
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
}
