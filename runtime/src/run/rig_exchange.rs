//! The rig's side of a coupled run: the exchange of every step with its
//! events and `/rig` row, and the start-up and stop sequences around the
//! run, recorded on `/rig_sequence` — the run loops' one door to the
//! [`Coupling`].
//!
//! Every cycle is one model step on the recording's clock
//! ([`super::recording`]): the start-up's cycles lead up to the run's
//! first step (they end before it), the run's are its steps, the stop's
//! follow its last step.

use super::StopReason;
use super::events;
use super::recording::RunRecording;
use super::topics::RigTopics;
use crate::record::EVENT_TEXT_CAPACITY;
use crate::rig::StopCode;
use crate::rig::coupling::{Coupling, Phase, RigStop, rig_flags};

/// What the model hands the rig in one cycle: its state at `t` and the
/// reactions along the measured coordinates.
pub(crate) struct RigCommand<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub reaction: &'a [f64],
}

/// A run's coupling to its rig, with the topics it records on.
pub(crate) struct RigExchange<'c> {
    coupling: &'c mut Coupling,
    topics: RigTopics,
    /// The rig flags of the last cycle: a cycle records an event for each
    /// flag it newly raises.
    flags_before: u32,
}

impl<'c> RigExchange<'c> {
    pub(crate) fn new(coupling: &'c mut Coupling, topics: RigTopics) -> RigExchange<'c> {
        RigExchange {
            coupling,
            topics,
            flags_before: 0,
        }
    }

    pub(crate) fn coupling(&self) -> &Coupling {
        self.coupling
    }

    pub(crate) fn coupling_mut(&mut self) -> &mut Coupling {
        self.coupling
    }

    /// The run's time the start-up takes at most before the run's first
    /// step, s: its longest sequence towards `q0` (f) and `reaction0`
    /// (b_z), one model step per cycle. Not real-time.
    pub(crate) fn startup_span(&self, q0: &[f64], reaction0: &[f64]) -> f64 {
        self.coupling.startup_cycles_at_most(q0, reaction0) as f64 * self.coupling.binding().step
    }

    /// The start-up towards `q0` and `reaction0`, its cycles recorded on
    /// `/rig_sequence` from the run's time `t_start` on, one model step
    /// per cycle. Not real-time.
    pub(crate) fn start(
        &mut self,
        q0: &[f64],
        reaction0: &[f64],
        rec: &mut RunRecording,
        t_start: f64,
    ) -> Result<(), RigStop> {
        let mut rec = rec.offline();
        let (step, topic) = (self.coupling.binding().step, self.topics.sequence);
        let mut k = 0u64;
        let mut values = vec![0.0; self.coupling.record().len() + 1];
        let mut phase_before = 0.0;
        self.coupling
            .start(q0, reaction0, &mut |c: &Coupling, phase: Phase| {
                let t = t_start + k as f64 * step;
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
                    rec.event(t, events::SEQUENCE, name);
                }
                rec.push(topic, t, &values);
                k += 1;
            })
    }

    /// One cycle of the run: the exchange, then its events. The `/rig`
    /// row goes with the step's other records ([`Self::push_row`]); only a
    /// cycle that ends the run (`sample`: were it to record) pushes its
    /// own here.
    pub(crate) fn cycle(
        &mut self,
        command: RigCommand,
        rec: &mut RunRecording,
        sample: bool,
    ) -> Result<(), RigStop> {
        let RigCommand { t, q, qd, reaction } = command;
        let result = self.coupling.exchange(t, q, qd, reaction);
        if sample && result.is_err() {
            self.push_row(rec, t);
        }
        let flags = self.coupling.flags();
        if rec.is_recording() {
            rig_events(rec, t, self.coupling, flags, self.flags_before);
        }
        self.flags_before = flags;
        result
    }

    /// The `/rig` row of the last cycle, at the run's time `t`.
    pub(crate) fn push_row(&self, rec: &mut RunRecording, t: f64) {
        rec.push(self.topics.rig, t, self.coupling.record());
    }

    /// `reason` with what the rig said if it ended the session itself
    /// (after the loop: allocates).
    pub(crate) fn explain(&self, reason: StopReason) -> StopReason {
        match reason {
            StopReason::Rig(stop) => StopReason::Rig(self.coupling.explain(stop)),
            reason => reason,
        }
    }

    /// The stop sequence, recorded on `/rig_sequence` after the run's end
    /// at `t_end`, one model step per cycle, then what the link saw.
    pub(crate) fn stop(&mut self, code: StopCode, rec: &mut RunRecording, t_end: f64) {
        let mut rec = rec.offline();
        let (step, topic) = (self.coupling.binding().step, self.topics.sequence);
        let mut k = 1u64;
        let mut values = vec![0.0; self.coupling.record().len() + 1];
        let mut phase_before = 0.0;
        self.coupling.stop(code, &mut |c: &Coupling, phase: Phase| {
            let t = t_end + k as f64 * step;
            values[0] = phase as u32 as f64;
            values[1..].copy_from_slice(c.record());
            if values[0] != phase_before {
                phase_before = values[0];
                let name = if phase == Phase::Hold {
                    "stop: hold"
                } else {
                    "stop: ramp the force down"
                };
                rec.event(t, events::SEQUENCE, name);
            }
            rec.push(topic, t, &values);
            k += 1;
        });
        // What the link saw, for the record (after the loop: may allocate).
        if rec.is_recording() {
            let s = self.coupling.stats();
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
            rec.event_waiting(t_end + k as f64 * step, events::RIG, &text);
        }
    }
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
fn rig_events(rec: &mut RunRecording, t: f64, coupling: &Coupling, flags: u32, before: u32) {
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
            rec.event(t, events::RIG, text.as_str());
        }
    }
}

#[cfg(test)]
mod tests {
    /// The events of a limited set-point say which: a position step on a
    /// rig without force channels is no force set-point.
    #[test]
    fn a_limited_set_point_names_its_channel_in_the_events() {
        use super::{RigCommand, RigExchange, RigTopics, RunRecording};
        use crate::record::TopicId;
        use crate::record::{RecorderConfig, read_recording, start};
        use crate::rig::coupling::{Coupling, Limits, RigBinding, Sequence, rig_flags};
        use crate::rig::{
            Channel, Command, Exchange, Measurement, Rig, RigError, RigSetup, StopCode,
        };
        use crate::run::Pacing;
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
        {
            let mut rec = RunRecording::new(Some(&mut sink), Pacing::Offline);
            let topics = RigTopics {
                rig: TopicId(0),
                sequence: TopicId(1),
            };
            let mut exchange = RigExchange::new(&mut c, topics);
            for (k, q) in [0.0, 0.5].into_iter().enumerate() {
                let command = RigCommand {
                    t: k as f64 * 0.004,
                    q: &[q],
                    qd: &[0.0],
                    reaction: &[],
                };
                exchange.cycle(command, &mut rec, false).unwrap();
            }
        }
        assert_ne!(c.flags() & rig_flags::POSITION_RATE_LIMITED, 0);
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
