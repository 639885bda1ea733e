//! Reading a recording back, including one whose writer was killed.
//!
//! The file is read linearly from the start (never through the summary,
//! which a killed file lacks), chunk CRCs checked before a chunk's records
//! are used. Reading stops at the first record that cannot be read; if the
//! file did not end with its footer, what was read before is returned as a
//! valid prefix and [`Recording::complete`] is `false`. A chunk is used
//! whole or not at all, so a prefix ends at a chunk boundary.
//!
//! Guarantees: values come back bit for bit as pushed, in file order
//! (which is push order); topics come back in [`super::TopicId`] order.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::schema::{self, EVENTS_KEY, TOPIC_INDEX_KEY};
use super::writer::{CLOSING_METADATA_NAME, METADATA_NAME};
use super::{Event, RecordError, Topic};

/// A recording read back by [`read_recording`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// The caller's metadata, sorted by key.
    pub metadata: Vec<(String, String)>,
    /// Every topic with its samples, in [`super::TopicId`] order.
    pub topics: Vec<TopicData>,
    /// Events in file order.
    pub events: Vec<Event>,
    /// Whether the file ends with its summary and footer (the recorder was
    /// finished or dropped); `false` for the prefix of a killed recording.
    pub complete: bool,
    /// Why reading stopped before the end of a file, if it did.
    pub truncation: Option<String>,
    /// Records dropped for a full queue, as the closing metadata says
    /// (`None` if the file has none).
    pub dropped: Option<u64>,
    /// The recording's time offset, ns: a record's `time_ns` is its run's
    /// time t plus this ([`super::EVENT_TIME_OFFSET`]; 0 without one).
    pub time_offset_ns: u64,
}

impl Recording {
    /// The run's time t of a record at `time_ns`, s (negative for what a
    /// run records before its time 0, a rig's start-up).
    pub fn run_time(&self, time_ns: u64) -> f64 {
        (i128::from(time_ns) - i128::from(self.time_offset_ns)) as f64 * 1e-9
    }
}

/// One topic's samples, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicData {
    /// Name and fields, from the channel and its schema.
    pub topic: Topic,
    /// Time of each sample in nanoseconds.
    pub time_ns: Vec<u64>,
    /// `time_ns.len() × fields.len()` values, one row per sample.
    pub values: Vec<f64>,
}

impl TopicData {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_ns.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time_ns.is_empty()
    }

    /// The values of sample `i`, in field order.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.topic.fields.len();
        &self.values[i * w..(i + 1) * w]
    }

    /// Samples as `(time_ns, values)`.
    pub fn rows(&self) -> impl Iterator<Item = (u64, &[f64])> {
        self.time_ns
            .iter()
            .copied()
            .zip(self.values.chunks_exact(self.topic.fields.len().max(1)))
    }
}

/// Reads the recording at `path` (complete, or the valid prefix of a killed
/// one; see the module documentation).
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    let mut collect = Collect::default();
    let end = scan(path, &mut collect)?;
    end.refuse_damage(path)?;
    let mut rec = collect.recording;
    rec.topics = collect.topics.into_values().collect();
    rec.complete = end.complete;
    rec.truncation = end.truncation;
    Ok(rec)
}

/// What [`scan`] finds, in file order.
pub(crate) trait Visit {
    /// A topic; called once per topic, before its samples.
    fn topic(&mut self, index: usize, topic: &Topic) -> Result<(), RecordError>;
    /// One sample of topic `index`.
    fn sample(&mut self, index: usize, time_ns: u64, values: &[f64]) -> Result<(), RecordError>;
    /// One event.
    fn event(&mut self, event: Event) -> Result<(), RecordError>;
    /// A metadata record.
    fn metadata(&mut self, name: &str, pairs: &BTreeMap<String, String>);
}

/// How a [`scan`] ended.
pub(crate) struct ScanEnd {
    pub complete: bool,
    pub truncation: Option<String>,
    /// A closed file (it ends with MCAP's closing magic) that could not be
    /// read to its end: corruption, not a killed writer. Names the chunk.
    pub damage: Option<String>,
    /// No topic was found before the file ended: nothing to read.
    pub empty: bool,
}

impl ScanEnd {
    /// A damaged file, or a file that ends before its first complete
    /// chunk, as an error; a killed writer's valid prefix is not one.
    pub(crate) fn refuse_damage(&self, path: &Path) -> Result<(), RecordError> {
        let format_err = |message: String| RecordError::Format {
            path: path.to_path_buf(),
            message,
        };
        if let Some(damage) = &self.damage {
            return Err(format_err(damage.clone()));
        }
        if self.empty && !self.complete {
            return Err(format_err(format!(
                "the file ends before its first complete chunk ({}): nothing to read",
                self.truncation.as_deref().unwrap_or("truncated")
            )));
        }
        Ok(())
    }
}

/// The 8 bytes every closed MCAP file ends with.
const CLOSING_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Whether the file at `path` ends with [`CLOSING_MAGIC`].
fn ends_closed(file: &mut File) -> std::io::Result<bool> {
    use std::io::{Seek, SeekFrom};
    let len = file.seek(SeekFrom::End(0))?;
    if len < 16 {
        file.seek(SeekFrom::Start(0))?;
        return Ok(false);
    }
    file.seek(SeekFrom::End(-8))?;
    let mut tail = [0u8; 8];
    file.read_exact(&mut tail)?;
    file.seek(SeekFrom::Start(0))?;
    Ok(&tail == CLOSING_MAGIC)
}

enum Channel {
    Samples { index: usize, width: usize },
    Events,
}

/// Walks the file, calling `visit` for everything it finds. Errors of the
/// visitor and I/O errors are returned; an unreadable record ends the walk
/// with `truncation` set.
pub(crate) fn scan(path: &Path, visit: &mut impl Visit) -> Result<ScanEnd, RecordError> {
    let io_err = |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    };
    let format_err = |message: String| RecordError::Format {
        path: path.to_path_buf(),
        message,
    };
    let mut file = File::open(path).map_err(io_err)?;
    let closed = ends_closed(&mut file).map_err(io_err)?;
    // Where reading got to, to name a damaged chunk: chunks read (a chunk
    // is used whole, its CRC checked first) and bytes read.
    let (mut chunks, mut was_in_chunk, mut bytes_read) = (0usize, false, 0u64);
    let mut any_topic = false;
    // The damage is in what lies between or after the chunks (their
    // message indexes, the summary), each chunk's own CRC intact.
    let mut outside_chunks = false;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true),
    );
    let mut schemas: HashMap<u16, Vec<u8>> = HashMap::new();
    let mut channels: HashMap<u16, Channel> = HashMap::new();
    let mut seen_header = false;
    let mut seen_footer = false;
    let mut values = Vec::new();
    let mut truncation = None;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let read = file.read(reader.insert(n)).map_err(io_err)?;
                reader.notify_read(read);
                bytes_read += read as u64;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => {
                outside_chunks = matches!(
                    e,
                    mcap::McapError::BadDataCrc { .. } | mcap::McapError::BadSummaryCrc { .. }
                );
                truncation = Some(e.to_string());
                break;
            }
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => {
                truncation = Some(e.to_string());
                break;
            }
        };
        // Schemas, channels and messages live in chunks, everything else
        // between them: a chunk begins where one of those follows the rest.
        let in_chunk = matches!(
            record,
            Record::Schema { .. } | Record::Channel(_) | Record::Message { .. }
        );
        if in_chunk && !was_in_chunk {
            chunks += 1;
        }
        was_in_chunk = in_chunk;
        match record {
            Record::Header(_) => seen_header = true,
            Record::Footer(_) => seen_footer = true,
            Record::Schema { header, data } => {
                schemas.insert(header.id, data.into_owned());
            }
            Record::Channel(channel) => {
                if channels.contains_key(&channel.id) {
                    continue; // repeated in the summary
                }
                if channel.metadata.contains_key(EVENTS_KEY) {
                    channels.insert(channel.id, Channel::Events);
                } else if let Some(index) = channel.metadata.get(TOPIC_INDEX_KEY) {
                    let index: usize = index.parse().map_err(|_| {
                        format_err(format!("channel `{}` has a bad topic index", channel.topic))
                    })?;
                    let text = schemas.get(&channel.schema_id).ok_or_else(|| {
                        format_err(format!("channel `{}` has no schema", channel.topic))
                    })?;
                    let text = std::str::from_utf8(text).map_err(|_| {
                        format_err(format!("schema of `{}` is not UTF-8", channel.topic))
                    })?;
                    let fields = schema::parse_fields(text)
                        .map_err(|m| format_err(format!("schema of `{}`: {m}", channel.topic)))?;
                    let topic = Topic {
                        name: channel.topic.clone(),
                        fields,
                    };
                    visit.topic(index, &topic)?;
                    any_topic = true;
                    channels.insert(
                        channel.id,
                        Channel::Samples {
                            index,
                            width: topic.fields.len(),
                        },
                    );
                }
            }
            Record::Message { header, data } => match channels.get(&header.channel_id) {
                Some(&Channel::Samples { index, width }) => {
                    values.clear();
                    schema::decode_sample(&data, width, &mut values).ok_or_else(|| {
                        format_err(format!(
                            "a message of topic {index} is not {width} float64 values"
                        ))
                    })?;
                    visit.sample(index, header.log_time, &values)?;
                }
                Some(Channel::Events) => {
                    let (code, text) = schema::decode_event(&data)
                        .ok_or_else(|| format_err("an event message is malformed".into()))?;
                    visit.event(Event {
                        time_ns: header.log_time,
                        code,
                        text,
                    })?;
                }
                None => {}
            },
            Record::Metadata(meta) => visit.metadata(&meta.name, &meta.metadata),
            _ => {}
        }
    }
    if !seen_header {
        return Err(format_err(format!(
            "not an MCAP recording ({})",
            truncation.as_deref().unwrap_or("no header")
        )));
    }
    let damage = match (&truncation, closed) {
        (Some(why), true) if outside_chunks => Some(format!(
            "the file is damaged outside its chunks ({why}); each of its {chunks} chunks passes its own CRC"
        )),
        (Some(why), true) => Some(format!(
            "the file is damaged: chunk {} (before byte {bytes_read}) cannot be read ({why}); {chunks} chunks before it are intact",
            chunks + 1
        )),
        _ => None,
    };
    Ok(ScanEnd {
        complete: seen_footer && truncation.is_none(),
        truncation,
        damage,
        empty: !any_topic,
    })
}

#[derive(Default)]
struct Collect {
    recording: Recording,
    topics: BTreeMap<usize, TopicData>,
}

impl Visit for Collect {
    fn topic(&mut self, index: usize, topic: &Topic) -> Result<(), RecordError> {
        self.topics.insert(
            index,
            TopicData {
                topic: topic.clone(),
                time_ns: Vec::new(),
                values: Vec::new(),
            },
        );
        Ok(())
    }

    fn sample(&mut self, index: usize, time_ns: u64, values: &[f64]) -> Result<(), RecordError> {
        if let Some(data) = self.topics.get_mut(&index) {
            data.time_ns.push(time_ns);
            data.values.extend_from_slice(values);
        }
        Ok(())
    }

    fn event(&mut self, event: Event) -> Result<(), RecordError> {
        if event.code == super::EVENT_TIME_OFFSET {
            self.recording.time_offset_ns = super::parse_time_offset(&event.text).unwrap_or(0);
        }
        self.recording.events.push(event);
        Ok(())
    }

    fn metadata(&mut self, name: &str, pairs: &BTreeMap<String, String>) {
        match name {
            METADATA_NAME => {
                self.recording.metadata =
                    pairs.iter().map(|(k, v)| (k.clone(), v.clone())).collect()
            }
            CLOSING_METADATA_NAME => {
                self.recording.dropped = pairs.get("dropped").and_then(|d| d.parse().ok())
            }
            _ => {}
        }
    }
}
