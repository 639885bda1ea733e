//! What a run loop writes to its recording: records and events pushed as
//! the run's [`Pacing`] wants them (waiting for the writer offline,
//! dropping in real time), on the recording's one clock.
//!
//! **One clock.** A record's log time is the run's time t plus the
//! recording's time offset, `log_time = t + offset` (ns, unsigned). The
//! offset is the least that puts everything a run records at or after 0:
//! a rig's start-up is recorded before the run's first step, one model step
//! per rig cycle (as the run and its stop sequence are), so no viewer
//! shows it over the run. The offset is set before the first record and
//! noted as the recording's first event ([`crate::record::EVENT_TIME_OFFSET`]),
//! from which the reader and the CSV export give back the run's own t.

use super::Pacing;
use super::stats::Mark;
use crate::record::{RecordSink, TopicId, time_offset_text};

/// A run's recording, if it has one: the sink with the run's pacing and
/// the offset of its clock.
pub(crate) struct RunRecording<'s> {
    sink: Option<&'s mut RecordSink>,
    pacing: Pacing,
    /// Added to the run's time t for a record's log time, s (≥ 0).
    offset: f64,
}

impl<'s> RunRecording<'s> {
    pub(crate) fn new(sink: Option<&'s mut RecordSink>, pacing: Pacing) -> RunRecording<'s> {
        RunRecording {
            sink,
            pacing,
            offset: 0.0,
        }
    }

    /// Sets the clock so that the run's time `earliest` (its first step,
    /// or the start of its rig's start-up before it) is recorded at or
    /// after 0, and notes the offset in the recording when it is not 0.
    /// Before the first record (allocates).
    pub(crate) fn start_clock(&mut self, earliest: f64) {
        self.offset = if earliest < 0.0 { -earliest } else { 0.0 };
        if let Some(sink) = self.sink.as_deref_mut().filter(|_| self.offset > 0.0) {
            let ns = time_ns(self.offset);
            sink.push_event_waiting(0, crate::record::EVENT_TIME_OFFSET, &time_offset_text(ns));
        }
    }

    /// The log time of the run's time `t`, ns.
    pub(crate) fn ns(&self, t: f64) -> u64 {
        time_ns(t + self.offset)
    }

    pub(crate) fn is_recording(&self) -> bool {
        self.sink.is_some()
    }

    pub(crate) fn sink(&self) -> Option<&RecordSink> {
        self.sink.as_deref()
    }

    pub(crate) fn sink_mut(&mut self) -> Option<&mut RecordSink> {
        self.sink.as_deref_mut()
    }

    /// Records dropped so far (0 without a recording).
    pub(crate) fn dropped(&self) -> u64 {
        self.sink().map_or(0, RecordSink::dropped)
    }

    /// Whether the writer has failed (a run stops then).
    pub(crate) fn writer_failed(&self) -> bool {
        self.sink().is_some_and(RecordSink::writer_failed)
    }

    /// Now, with the time the pushes have waited for the writer.
    pub(crate) fn mark(&self) -> Mark {
        Mark::now(self.sink())
    }

    /// Pushes a record of topic `topic` at the run's time `t`: in a
    /// real-time run without waiting (a full queue drops and counts),
    /// offline waiting for the writer ([`RecordSink::push_waiting`]).
    pub(crate) fn push(&mut self, topic: TopicId, t: f64, values: &[f64]) {
        self.push_parts(topic, t, &[values]);
    }

    /// [`Self::push`] of a record whose values are `parts` one after the other.
    pub(crate) fn push_parts(&mut self, topic: TopicId, t: f64, parts: &[&[f64]]) {
        let ns = self.ns(t);
        let Some(sink) = self.sink.as_deref_mut() else {
            return;
        };
        match self.pacing {
            Pacing::RealTime => {
                sink.push_parts(topic, ns, parts);
            }
            Pacing::Offline => {
                sink.push_parts_waiting(topic, ns, parts);
            }
        }
    }

    /// Pushes an event as [`Self::push`] pushes a record.
    pub(crate) fn event(&mut self, t: f64, code: u32, text: &str) {
        let ns = self.ns(t);
        let Some(sink) = self.sink.as_deref_mut() else {
            return;
        };
        match self.pacing {
            Pacing::RealTime => {
                sink.push_event(ns, code, text);
            }
            Pacing::Offline => {
                sink.push_event_waiting(ns, code, text);
            }
        }
    }

    /// Pushes an event waiting for room: for outside the loop, where no
    /// deadline is missed by waiting.
    pub(crate) fn event_waiting(&mut self, t: f64, code: u32, text: &str) {
        let ns = self.ns(t);
        if let Some(sink) = self.sink.as_deref_mut() {
            sink.push_event_waiting(ns, code, text);
        }
    }

    /// Offline pushes from here on, whatever the run's pacing: for the rig's
    /// start-up and stop sequences, which have no step to keep.
    pub(crate) fn offline(&mut self) -> RunRecording<'_> {
        RunRecording {
            sink: self.sink.as_deref_mut(),
            pacing: Pacing::Offline,
            offset: self.offset,
        }
    }

    /// Lets the writer take the step's records while the loop waits for
    /// the next cycle (real-time runs; after the step time is taken).
    pub(crate) fn nudge(&mut self) {
        if self.pacing == Pacing::RealTime
            && let Some(s) = self.sink.as_deref_mut()
        {
            s.nudge();
        }
    }
}

/// Nanoseconds of a non-negative time in seconds (0 for a negative one).
fn time_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}
