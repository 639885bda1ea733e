//! The real-time side of a recording: [`RecordSink`] and the layout of a
//! record in the ring.
//!
//! The ring (an `rtrb` wait-free single-producer single-consumer buffer of
//! `u64` words, allocated once by [`super::start`]) carries records back to
//! back:
//!
//! ```text
//! sample:  [topic index] [time_ns] [value bits × width of the topic]
//! event:   [EVENT_TAG]   [time_ns] [code | text_len << 32] [text, 8 words]
//! ```
//!
//! A record is reserved, filled and committed in one go, so the consumer
//! sees whole records only; if the free space is smaller than the record,
//! nothing is written. Guarantees: pushing never allocates, locks, blocks,
//! makes a system call or prints; a refused record leaves the ring as it
//! was and is counted.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use rtrb::{Consumer, Producer};

use super::{EVENT_TEXT_CAPACITY, TopicId};

/// Words before the values of a sample (topic index, time).
pub(crate) const HEADER_WORDS: usize = 2;
/// Words of an event record.
pub(crate) const EVENT_WORDS: usize = HEADER_WORDS + 1 + EVENT_TEXT_CAPACITY / 8;
/// First word of an event record (never a topic index).
const EVENT_TAG: u64 = u64::MAX;

/// State shared by the sink, the writer thread and the [`super::Recorder`].
#[derive(Debug, Default)]
pub(crate) struct Shared {
    /// Records dropped because the ring was full (written by the sink).
    pub dropped: AtomicU64,
    /// Pushes refused for a wrong topic or width (written by the sink).
    pub rejected: AtomicU64,
    /// Set by the recorder: drain, finalise, stop.
    pub stop: AtomicBool,
    /// Set by the writer when writing failed; nothing more reaches the file.
    pub failed: AtomicBool,
}

// The sink moves into the real-time thread, the recorder may move anywhere.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<RecordSink>();
    send::<super::Recorder>();
};

/// The producer end of a recording, owned by the real-time loop.
///
/// Every method is wait-free and allocation-free: it copies at most
/// `2 + width` words into the preallocated ring and updates counters.
pub struct RecordSink {
    producer: Producer<u64>,
    /// Number of fields of each topic, by [`TopicId`].
    widths: Box<[u16]>,
    dropped: u64,
    rejected: u64,
    shared: Arc<Shared>,
}

impl RecordSink {
    pub(crate) fn new(producer: Producer<u64>, widths: Box<[u16]>, shared: Arc<Shared>) -> Self {
        RecordSink {
            producer,
            widths,
            dropped: 0,
            rejected: 0,
            shared,
        }
    }

    /// Queues one sample of `topic` at `time_ns` (nanoseconds on the run's
    /// clock, written as the message's log and publish time; the CSV export
    /// shows it in seconds). `values` are in the order and units of the
    /// topic's fields.
    ///
    /// Returns `true` if the record was queued. `false` means it was not:
    /// the queue was full (counted in [`Self::dropped`]) or `topic` does not
    /// exist or `values.len()` is not its number of fields (counted in
    /// [`Self::rejected`]). Never blocks.
    #[inline]
    pub fn push(&mut self, topic: TopicId, time_ns: u64, values: &[f64]) -> bool {
        let Some(&width) = self.widths.get(usize::from(topic.0)) else {
            return self.reject();
        };
        if values.len() != usize::from(width) {
            return self.reject();
        }
        match self
            .producer
            .write_chunk_uninit(HEADER_WORDS + values.len())
        {
            Ok(chunk) => {
                let words = [u64::from(topic.0), time_ns]
                    .into_iter()
                    .chain(values.iter().map(|v| v.to_bits()));
                chunk.fill_from_iter(words);
                true
            }
            Err(_) => self.drop_one(),
        }
    }

    /// Queues an event: `code` and `text`, cut to at most
    /// [`EVENT_TEXT_CAPACITY`] bytes at a character boundary. Returns
    /// `false` if the queue was full (counted in [`Self::dropped`]).
    pub fn push_event(&mut self, time_ns: u64, code: u32, text: &str) -> bool {
        let mut len = text.len().min(EVENT_TEXT_CAPACITY);
        while !text.is_char_boundary(len) {
            len -= 1;
        }
        let mut packed = [0u8; EVENT_TEXT_CAPACITY];
        packed[..len].copy_from_slice(&text.as_bytes()[..len]);
        match self.producer.write_chunk_uninit(EVENT_WORDS) {
            Ok(chunk) => {
                let head = [EVENT_TAG, time_ns, u64::from(code) | (len as u64) << 32];
                let text_words = packed
                    .chunks_exact(8)
                    .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])));
                chunk.fill_from_iter(head.into_iter().chain(text_words));
                true
            }
            Err(_) => self.drop_one(),
        }
    }

    /// Like [`Self::push`], but a full queue is not counted as a drop: it
    /// returns `false` and leaves the record to the caller, who may wait for
    /// room (an offline run, where nothing waits on the loop).
    #[inline]
    pub fn try_push(&mut self, topic: TopicId, time_ns: u64, values: &[f64]) -> bool {
        if self.producer.slots() < HEADER_WORDS + values.len() {
            return false;
        }
        self.push(topic, time_ns, values)
    }

    /// Like [`Self::push_event`], but a full queue is not counted as a drop:
    /// it returns `false` and the caller may wait for room.
    pub fn try_push_event(&mut self, time_ns: u64, code: u32, text: &str) -> bool {
        if self.producer.slots() < EVENT_WORDS {
            return false;
        }
        self.push_event(time_ns, code, text)
    }

    /// Records and events dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Pushes refused so far for a wrong topic id or number of values.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Whether the writer has failed (e.g. disk full): from then on nothing
    /// reaches the file and every push ends up dropped once the queue fills.
    pub fn writer_failed(&self) -> bool {
        self.shared.failed.load(Ordering::Relaxed)
    }

    /// Number of fields of `topic`, if it exists.
    pub fn width(&self, topic: TopicId) -> Option<usize> {
        self.widths
            .get(usize::from(topic.0))
            .map(|&w| usize::from(w))
    }

    fn drop_one(&mut self) -> bool {
        self.dropped += 1;
        self.shared.dropped.store(self.dropped, Ordering::Relaxed);
        false
    }

    fn reject(&mut self) -> bool {
        self.rejected += 1;
        self.shared.rejected.store(self.rejected, Ordering::Relaxed);
        false
    }
}

/// One record taken from the ring; a sample's values borrow the writer's
/// scratch buffer.
pub(crate) enum Popped<'a> {
    Sample {
        topic: usize,
        time_ns: u64,
        bits: &'a [u64],
    },
    Event {
        time_ns: u64,
        code: u32,
        text: [u8; EVENT_TEXT_CAPACITY],
        len: usize,
    },
}

/// Takes the next whole record from the ring into `scratch` (at least
/// [`ring_words_per_record`] long), or `None` if the ring is empty.
/// `widths` is the sink's table.
pub(crate) fn pop<'a>(
    consumer: &mut Consumer<u64>,
    widths: &[u16],
    scratch: &'a mut [u64],
) -> Option<Popped<'a>> {
    let tag = {
        let chunk = consumer.read_chunk(1).ok()?;
        chunk.as_slices().0[0]
    };
    let n = if tag == EVENT_TAG {
        EVENT_WORDS
    } else {
        HEADER_WORDS + usize::from(*widths.get(tag as usize)?)
    };
    // The producer commits whole records, so all `n` words are there.
    let chunk = consumer.read_chunk(n).ok()?;
    let (a, b) = chunk.as_slices();
    scratch[..a.len()].copy_from_slice(a);
    scratch[a.len()..n].copy_from_slice(b);
    chunk.commit_all();
    let time_ns = scratch[1];
    if tag == EVENT_TAG {
        let code = scratch[2] as u32;
        let len = ((scratch[2] >> 32) as usize).min(EVENT_TEXT_CAPACITY);
        let mut text = [0u8; EVENT_TEXT_CAPACITY];
        for (bytes, word) in text.chunks_exact_mut(8).zip(&scratch[3..EVENT_WORDS]) {
            bytes.copy_from_slice(&word.to_le_bytes());
        }
        Some(Popped::Event {
            time_ns,
            code,
            text,
            len,
        })
    } else {
        Some(Popped::Sample {
            topic: tag as usize,
            time_ns,
            bits: &scratch[HEADER_WORDS..n],
        })
    }
}

/// Words a ring needs for `capacity` records of `max_width` fields (events
/// included).
pub(crate) fn ring_words_per_record(max_width: usize) -> usize {
    (HEADER_WORDS + max_width).max(EVENT_WORDS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sink(widths: &[u16], words: usize) -> (RecordSink, Consumer<u64>) {
        let (p, c) = rtrb::RingBuffer::new(words);
        (RecordSink::new(p, widths.into(), Arc::default()), c)
    }

    #[test]
    fn records_come_out_whole_and_in_order() {
        let (mut s, mut c) = sink(&[2, 1], 64);
        assert!(s.push(TopicId(0), 10, &[1.0, -2.0]));
        assert!(s.push_event(11, 3, "dislocation détectée"));
        assert!(s.push(TopicId(1), 12, &[f64::NAN]));
        let mut scratch = vec![0; ring_words_per_record(2)];
        match pop(&mut c, &[2, 1], &mut scratch) {
            Some(Popped::Sample {
                topic: 0,
                time_ns: 10,
                bits,
            }) => {
                assert_eq!(bits, &[1.0f64.to_bits(), (-2.0f64).to_bits()])
            }
            _ => panic!("expected the first sample"),
        }
        match pop(&mut c, &[2, 1], &mut scratch) {
            Some(Popped::Event {
                time_ns: 11,
                code: 3,
                text,
                len,
            }) => {
                assert_eq!(&text[..len], "dislocation détectée".as_bytes())
            }
            _ => panic!("expected the event"),
        }
        match pop(&mut c, &[2, 1], &mut scratch) {
            Some(Popped::Sample {
                topic: 1,
                time_ns: 12,
                bits,
            }) => assert_eq!(bits, &[f64::NAN.to_bits()]),
            _ => panic!("expected the second sample"),
        }
        assert!(pop(&mut c, &[2, 1], &mut scratch).is_none());
    }

    #[test]
    fn full_ring_drops_and_counts_wrong_shapes_are_rejected() {
        // room for two 3-word records only
        let (mut s, mut c) = sink(&[1], 7);
        assert!(s.push(TopicId(0), 0, &[0.0]));
        assert!(s.push(TopicId(0), 1, &[1.0]));
        assert!(!s.push(TopicId(0), 2, &[2.0]));
        assert!(!s.push_event(3, 0, "x"));
        assert_eq!(s.dropped(), 2);
        assert!(!s.push(TopicId(0), 4, &[1.0, 2.0]));
        assert!(!s.push(TopicId(5), 4, &[1.0]));
        assert_eq!(s.rejected(), 2);
        let mut scratch = vec![0; ring_words_per_record(1)];
        assert!(matches!(
            pop(&mut c, &[1], &mut scratch),
            Some(Popped::Sample { time_ns: 0, .. })
        ));
        assert!(s.push(TopicId(0), 5, &[5.0]));
        assert!(matches!(
            pop(&mut c, &[1], &mut scratch),
            Some(Popped::Sample { time_ns: 1, .. })
        ));
        assert!(matches!(
            pop(&mut c, &[1], &mut scratch),
            Some(Popped::Sample { time_ns: 5, .. })
        ));
    }

    #[test]
    fn event_text_is_cut_at_a_character_boundary() {
        let (mut s, mut c) = sink(&[1], 64);
        let long = "é".repeat(40); // 80 bytes
        assert!(s.push_event(0, 1, &long));
        let mut scratch = vec![0; ring_words_per_record(1)];
        match pop(&mut c, &[1], &mut scratch) {
            Some(Popped::Event { text, len, .. }) => {
                assert_eq!(&text[..len], "é".repeat(32).as_bytes())
            }
            _ => panic!("expected the event"),
        }
    }
}
