//! Exporting a recording to CSV, one file per topic.
//!
//! `/state` becomes `state.csv`, `/rig/forces` becomes `rig.forces.csv`
//! (`.` cannot occur in a topic name, so names never collide), events go to
//! `events.csv`. The header row is `t [s]` then each field with its unit,
//! `hip_flex [rad]`; each row is the run's time t of a sample in seconds,
//! written exactly from the nanoseconds (`0.001000000`; the record's time
//! less the recording's time offset, so `-0.250000000` for a start-up
//! cycle before the run, see [`super::EVENT_TIME_OFFSET`]), then its values in the
//! shortest form that reads back to the same float64 (`{:e}`: `1.5e0`,
//! `-2.5e-7`, `NaN`, `inf`). Events: `t [s],code,text`, the text quoted.
//!
//! The recording is streamed: memory does not grow with its length. A
//! killed recording exports its valid prefix, as [`super::read_recording`]
//! reads it; a damaged closed one (a chunk whose CRC fails) is an error
//! naming the chunk unless [`ExportOptions::salvage`], and so is a file
//! that ends before its first chunk.
//!
//! Exports never mix: the CSV files go into a new or empty folder, or, with
//! [`ExportOptions::force`], one whose earlier CSV files are removed first.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::read::{self, Visit};
use super::{EVENT_TIME_OFFSET, EVENTS_TOPIC, Event, RecordError, Topic, parse_time_offset};

/// What [`export_csv`] wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ExportStats {
    /// The files written, topics in file order, `events.csv` last.
    pub files: Vec<PathBuf>,
    /// Data rows written (samples and events, header rows not counted).
    pub rows: u64,
    /// Whether the recording was complete (see [`super::Recording::complete`]).
    pub complete: bool,
    /// With [`ExportOptions::salvage`]: the damage the export stopped at.
    pub damage: Option<String>,
}

/// How [`export_csv`] treats a damaged recording and a folder in use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// Export what precedes a damaged chunk instead of failing.
    pub salvage: bool,
    /// Export into a folder that holds files, removing its `*.csv` first.
    pub force: bool,
}

/// A visitor that writes nothing: the first pass, which finds damage
/// before any file is written.
struct Check;

impl Visit for Check {
    fn topic(&mut self, _: usize, _: &Topic) -> Result<(), RecordError> {
        Ok(())
    }
    fn sample(&mut self, _: usize, _: u64, _: &[f64]) -> Result<(), RecordError> {
        Ok(())
    }
    fn event(&mut self, _: Event) -> Result<(), RecordError> {
        Ok(())
    }
    fn metadata(&mut self, _: &str, _: &BTreeMap<String, String>) {}
}

/// Refuses a folder with files in it, or (`force`) empties it of CSV files.
fn prepare_folder(out_dir: &Path, force: bool) -> Result<(), RecordError> {
    let io = |source| RecordError::Io {
        path: out_dir.to_path_buf(),
        source,
    };
    let Ok(entries) = std::fs::read_dir(out_dir) else {
        return std::fs::create_dir_all(out_dir).map_err(io);
    };
    let entries: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    if entries.is_empty() {
        return Ok(());
    }
    if !force {
        return Err(RecordError::invalid(
            format!(
                "`{}` already holds {} files; an export goes into a new or empty folder, so that no file of another recording is mistaken for this one's",
                out_dir.display(),
                entries.len()
            ),
            Some("name a new folder, or `--force` to remove its CSV files first".into()),
        ));
    }
    for path in entries
        .iter()
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "csv"))
    {
        std::fs::remove_file(path).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(())
}

/// Writes one CSV per topic of the recording at `recording` into `out_dir`
/// (created if missing; see the module for damage and folders in use).
pub fn export_csv(
    recording: &Path,
    out_dir: &Path,
    options: ExportOptions,
) -> Result<ExportStats, RecordError> {
    let first = read::scan(recording, &mut Check)?;
    if !(options.salvage && first.damage.is_some()) {
        first.refuse_damage(recording)?;
    }
    prepare_folder(out_dir, options.force)?;
    let mut export = Export {
        out_dir,
        topics: BTreeMap::new(),
        events: None,
        stats: ExportStats::default(),
        line: String::new(),
        time_offset_ns: 0,
    };
    let end = read::scan(recording, &mut export)?;
    for (_, (path, w)) in std::mem::take(&mut export.topics) {
        finish_file(path, w)?;
    }
    let mut stats = export.stats;
    match export.events {
        Some((path, w)) => finish_file(path, w)?,
        None => {
            // A recording always declares the events channel; an empty file
            // keeps the set of outputs the same for every recording.
            let (path, w) = create_csv(out_dir, EVENTS_TOPIC, "t [s],code,text")?;
            stats.files.push(path.clone());
            finish_file(path, w)?;
        }
    }
    stats.complete = end.complete;
    stats.damage = end.damage;
    Ok(stats)
}

struct Export<'a> {
    out_dir: &'a Path,
    topics: BTreeMap<usize, (PathBuf, BufWriter<File>)>,
    events: Option<(PathBuf, BufWriter<File>)>,
    stats: ExportStats,
    line: String,
    /// The recording's time offset (its first event), ns.
    time_offset_ns: u64,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The CSV file name of a topic: leading `/` dropped, `/` → `.`.
fn file_name(topic: &str) -> String {
    format!("{}.csv", topic.trim_start_matches('/').replace('/', "."))
}

fn create_csv(
    out_dir: &Path,
    topic: &str,
    header: &str,
) -> Result<(PathBuf, BufWriter<File>), RecordError> {
    let path = out_dir.join(file_name(topic));
    let mut w = BufWriter::new(File::create(&path).map_err(io_err(&path))?);
    writeln!(w, "{header}").map_err(io_err(&path))?;
    Ok((path, w))
}

fn finish_file(path: PathBuf, mut w: BufWriter<File>) -> Result<(), RecordError> {
    w.flush().map_err(io_err(&path))
}

/// Appends `time_ns − offset_ns` in seconds, exactly: a sign if negative,
/// whole seconds, `.`, nine digits.
fn push_seconds(line: &mut String, time_ns: u64, offset_ns: u64) {
    use std::fmt::Write as _;
    let (sign, ns) = if time_ns >= offset_ns {
        ("", time_ns - offset_ns)
    } else {
        ("-", offset_ns - time_ns)
    };
    let _ = write!(
        line,
        "{sign}{}.{:09}",
        ns / 1_000_000_000,
        ns % 1_000_000_000
    );
}

impl Visit for Export<'_> {
    fn topic(&mut self, index: usize, topic: &Topic) -> Result<(), RecordError> {
        let mut header = String::from("t [s]");
        for f in &topic.fields {
            header.push_str(&format!(",{} [{}]", f.name, f.unit));
        }
        let (path, w) = create_csv(self.out_dir, &topic.name, &header)?;
        self.stats.files.push(path.clone());
        self.topics.insert(index, (path, w));
        Ok(())
    }

    fn sample(&mut self, index: usize, time_ns: u64, values: &[f64]) -> Result<(), RecordError> {
        use std::fmt::Write as _;
        let Some((path, w)) = self.topics.get_mut(&index) else {
            return Ok(());
        };
        self.line.clear();
        push_seconds(&mut self.line, time_ns, self.time_offset_ns);
        for v in values {
            let _ = write!(self.line, ",{v:e}");
        }
        self.line.push('\n');
        w.write_all(self.line.as_bytes()).map_err(io_err(path))?;
        self.stats.rows += 1;
        Ok(())
    }

    fn event(&mut self, event: Event) -> Result<(), RecordError> {
        if self.events.is_none() {
            let (path, w) = create_csv(self.out_dir, EVENTS_TOPIC, "t [s],code,text")?;
            self.stats.files.push(path.clone());
            self.events = Some((path, w));
        }
        if event.code == EVENT_TIME_OFFSET {
            self.time_offset_ns = parse_time_offset(&event.text).unwrap_or(0);
        }
        let Some((path, w)) = self.events.as_mut() else {
            return Ok(());
        };
        self.line.clear();
        push_seconds(&mut self.line, event.time_ns, self.time_offset_ns);
        self.line.push_str(&format!(
            ",{},\"{}\"\n",
            event.code,
            event.text.replace('"', "\"\"")
        ));
        w.write_all(self.line.as_bytes()).map_err(io_err(path))?;
        self.stats.rows += 1;
        Ok(())
    }

    fn metadata(&mut self, _name: &str, _pairs: &BTreeMap<String, String>) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_times() {
        assert_eq!(file_name("/state"), "state.csv");
        assert_eq!(file_name("/rig/forces"), "rig.forces.csv");
        let mut s = String::new();
        push_seconds(&mut s, 1_000_000, 0);
        assert_eq!(s, "0.001000000");
        s.clear();
        push_seconds(&mut s, 61_234_567_891, 0);
        assert_eq!(s, "61.234567891");
        // Less an offset, before and after the run's time 0.
        s.clear();
        push_seconds(&mut s, 250_000_000, 1_750_000_001);
        assert_eq!(s, "-1.500000001");
        s.clear();
        push_seconds(&mut s, 2_000_000_000, 1_750_000_000);
        assert_eq!(s, "0.250000000");
        // the value format reads back exactly
        for v in [0.1, -2.5e-7, 1e300, f64::MIN_POSITIVE, 1.0 / 3.0] {
            assert_eq!(
                format!("{v:e}").parse::<f64>().unwrap().to_bits(),
                v.to_bits()
            );
        }
    }
}
