//! `hilc plot`: figures of recordings, as SVG or PNG, in pure Rust.
//!
//! The recordings are read with the reader `hilc export` uses
//! ([`hilc_runtime::record::read_recording`]), so a file it refuses is
//! refused here with the same message and a killed run's file is plotted
//! up to its last complete chunk. Channels are named as in
//! [`channels`]; [`presets`] pick them by what they are; [`figure`] turns
//! them into panels in the units shown; [`render`] draws them. The figure
//! is written to a new file, never over an existing one unless `--force`.

mod channels;
mod figure;
mod font;
mod presets;
mod render;
mod units;

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::builder::{PossibleValue, PossibleValuesParser};
use hilc_driver::Failure;
use hilc_runtime::record::{Recording, read_recording};

use crate::print_out;
use channels::{Channel, NotFound};
use figure::{RunChoice, XAxis};
use presets::{PRESETS, Preset};

/// The arguments of `hilc plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// The recordings (`.mcap`) `hilc run` wrote. Several are overlaid on
    /// the same axes, each named in the legend by its file name and drawn
    /// with a marker of its own.
    #[arg(required = true, value_name = "RECORDING")]
    recordings: Vec<PathBuf>,
    /// The figure to write, by its extension: `.svg` (text, scalable) or
    /// `.png` (an image). A new file; required unless `--list`.
    #[arg(long, value_name = "FIGURE", required_unless_present = "list")]
    out: Option<PathBuf>,
    /// The channels to plot, comma-separated or repeated. A channel is
    /// `/TOPIC.FIELD` as Foxglove names it (`/state.theta`), or as `hilc
    /// export` names its CSV file and column (`state.theta`); a field
    /// alone where one topic has it (`theta_rate`); a topic alone for all
    /// its fields (`/outputs`). `--list` shows them. Channels of different
    /// units go to panels of their own.
    #[arg(long, value_delimiter = ',', value_name = "CHANNEL")]
    y: Vec<String>,
    /// The horizontal axis: `time` (model time, s), `cycle` (each
    /// channel's samples from 0 to 100 % of its span — a run as one
    /// cycle) or a channel (`/state.knee_flex`), paired with each plotted
    /// channel by time.
    #[arg(long, default_value = "time", value_name = "time|cycle|CHANNEL")]
    x: String,
    /// A named figure, over `--x` like any channels (`--y` adds to it).
    #[arg(long, value_name = "NAME", value_parser = preset_names())]
    preset: Option<String>,
    /// Angles in degrees (`deg`, `deg/s`, `deg/s^2`) instead of the
    /// recorded radians; every other unit stays SI.
    #[arg(long)]
    deg: bool,
    /// The title; by default the model and scenario the recordings name.
    #[arg(long)]
    title: Option<String>,
    /// The figure's size in pixels, `WIDTHxHEIGHT` (each 200–8000); by
    /// default 1200 wide and 110 + 330 per panel high.
    #[arg(long, value_name = "WxH")]
    size: Option<String>,
    /// Replace an existing `--out` file.
    #[arg(long)]
    force: bool,
    /// Print each recording's channels with their units and the presets
    /// it has channels for; draw nothing.
    #[arg(long)]
    list: bool,
}

fn preset_names() -> PossibleValuesParser {
    PossibleValuesParser::new(
        PRESETS
            .iter()
            .map(|p| PossibleValue::new(p.name).help(p.about)),
    )
}

/// The figure formats, by `--out`'s extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

/// One recording read, and how the legend names it.
struct Run {
    path: PathBuf,
    label: String,
    recording: Recording,
}

/// `hilc plot RECORDING… --out FIGURE [--y …] [--x …] [--preset …]`.
pub fn plot(args: &PlotArgs) -> Result<(), Failure> {
    let target = match (&args.out, args.list) {
        (_, true) => None,
        (Some(out), false) => Some((out.as_path(), check_out(out, args.force)?)),
        (None, false) => return Err(Failure::usage("error: `--out FIGURE` is required")),
    };
    let size = args.size.as_deref().map(parse_size).transpose()?;
    let runs = read_runs(&args.recordings)?;
    let mut notes: Vec<String> = runs
        .iter()
        .filter(|r| !r.recording.complete)
        .map(|r| {
            format!(
                "note: `{}` was not closed (the run was killed); plotted what it holds",
                r.path.display()
            )
        })
        .collect();
    let Some((out, format)) = target else {
        return print_out(list(&runs).trim_end());
    };
    let preset = args.preset.as_deref().and_then(presets::named);
    if preset.is_none() && args.y.iter().all(|y| y.trim().is_empty()) {
        return Err(Failure::usage(format!(
            "error: nothing to plot: name channels with `--y` or a `--preset`\n  = hint: `hilc plot {} --list` lists the channels and presets",
            args.recordings[0].display()
        )));
    }
    let mut choices = Vec::new();
    for run in &runs {
        choices.push(RunChoice {
            label: &run.label,
            recording: &run.recording,
            y: chosen(run, preset, &args.y)?,
            x: x_axis(run, &args.x)?,
        });
    }
    let title = args.title.clone().unwrap_or_else(|| default_title(&runs));
    let fig = figure::build(&choices, args.deg, title);
    if fig.points() == 0 {
        let samples: usize = choices
            .iter()
            .flat_map(|c| c.y.iter().map(|ch| c.recording.topics[ch.topic].len()))
            .sum();
        let why = if samples == 0 {
            "the chosen channels have no samples"
        } else {
            "the chosen channels hold no finite value"
        };
        let mut text = format!("error: nothing to draw: {why}");
        for note in &notes {
            text += "\n";
            text += note;
        }
        return Err(Failure::usage(text));
    }
    let size = size.unwrap_or((1200, (110 + 330 * fig.panels.len() as u32).min(8000)));
    font::register().map_err(|e| Failure::usage(format!("error: {e}")))?;
    let bytes = match format {
        Format::Svg => render::svg(&fig, size).map(String::into_bytes),
        Format::Png => render::png(&fig, size),
    }
    .map_err(|e| Failure::usage(format!("error: cannot draw the figure: {e}")))?;
    write_figure(out, &bytes, args.force)?;
    let series: usize = fig.panels.iter().map(|p| p.series.len()).sum();
    let mut text = format!(
        "wrote {}: {series} series in {} panels, {} points",
        out.display(),
        fig.panels.len(),
        fig.points()
    );
    if fig.left_out > 0 {
        notes.push(format!(
            "note: {} samples left out (not finite, beyond ±1e200, or without an x at their time)",
            fig.left_out
        ));
    }
    for label in &fig.empty {
        notes.push(format!(
            "warning: `{label}` has no finite value: nothing drawn"
        ));
    }
    for note in notes {
        text += "\n";
        text += &note;
    }
    print_out(&text)
}

/// The format `out` asks for, after refusing what cannot be written.
fn check_out(out: &Path, force: bool) -> Result<Format, Failure> {
    let extension = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let format = match extension.as_deref() {
        Some("svg") => Format::Svg,
        Some("png") => Format::Png,
        other => {
            let what = other.map_or("a file without an extension".to_string(), |e| {
                format!("`.{e}` files")
            });
            return Err(Failure::usage(format!(
                "error: `--out {}`: cannot write {what}; a figure is `.svg` or `.png`\n  = hint: for example `--out {}`",
                out.display(),
                out.with_extension("svg").display()
            )));
        }
    };
    if out.is_dir() {
        return Err(Failure::usage(format!(
            "error: `--out {}` is a directory\n  = hint: name a file in it, e.g. `--out {}`",
            out.display(),
            out.join("figure.svg").display()
        )));
    }
    if out.exists() && !force {
        return Err(exists(out));
    }
    Ok(format)
}

fn exists(out: &Path) -> Failure {
    Failure::usage(format!(
        "error: `{}` exists; plot never overwrites a file\n  = hint: another `--out`, e.g. `--out {}`, or `--force` to replace it",
        out.display(),
        crate::output::suggestion(out).display()
    ))
}

/// `1200x800` → (1200, 800), each within 200–8000.
fn parse_size(text: &str) -> Result<(u32, u32), Failure> {
    let parsed = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)))
        .filter(|&(w, h)| (200..=8000).contains(&w) && (200..=8000).contains(&h));
    parsed.ok_or_else(|| {
        Failure::usage(format!(
            "error: `--size {text}`: expected WIDTHxHEIGHT in pixels, each 200–8000\n  = hint: for example `--size 1600x900`"
        ))
    })
}

/// Reads every recording; a run is named by its file name, or by its path
/// where two have the same name.
fn read_runs(paths: &[PathBuf]) -> Result<Vec<Run>, Failure> {
    let stem = |p: &Path| {
        p.file_stem().map_or_else(
            || p.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        )
    };
    let mut runs = Vec::new();
    for path in paths {
        let recording = read_recording(path)
            .map_err(|e| Failure::usage(format!("error: cannot plot `{}`: {e}", path.display())))?;
        let shared = paths.iter().filter(|p| stem(p) == stem(path)).count() > 1;
        runs.push(Run {
            path: path.clone(),
            label: if shared {
                path.display().to_string()
            } else {
                stem(path)
            },
            recording,
        });
    }
    Ok(runs)
}

/// What `--list` prints for every run.
fn list(runs: &[Run]) -> String {
    let mut text = String::new();
    for run in runs {
        let rec = &run.recording;
        text += &format!("{}: {}\n", run.path.display(), describe(rec));
        text += &channels::list(rec);
        let fitting: Vec<&str> = PRESETS
            .iter()
            .filter(|p| p.channels(rec).is_some())
            .map(|p| p.name)
            .collect();
        text += &format!("presets: {}\n\n", fitting.join(", "));
    }
    text
}

fn metadata<'r>(rec: &'r Recording, key: &str) -> Option<&'r str> {
    rec.metadata
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// `model: scenario`, or what of it the metadata has.
fn describe(rec: &Recording) -> String {
    match (metadata(rec, "model"), metadata(rec, "scenario")) {
        (Some(m), Some(s)) => format!("{m}: {s}"),
        (Some(m), None) => m.to_string(),
        (None, Some(s)) => s.to_string(),
        (None, None) => "a recording".to_string(),
    }
}

/// The model and scenario of the runs: one, with the number of runs, when
/// they agree; else each (up to three).
fn default_title(runs: &[Run]) -> String {
    let mut seen: Vec<String> = Vec::new();
    for run in runs {
        let d = describe(&run.recording);
        if !seen.contains(&d) {
            seen.push(d);
        }
    }
    match (seen.as_slice(), runs.len()) {
        ([one], 1) => one.clone(),
        ([one], n) => format!("{one} ({n} runs)"),
        (many, _) if many.len() > 3 => format!("{}, …", many[..3].join(", ")),
        (many, _) => many.join(", "),
    }
}

/// The channels a run plots: the preset's, then `--y`'s, each once.
fn chosen(run: &Run, preset: Option<&Preset>, y: &[String]) -> Result<Vec<Channel>, Failure> {
    let rec = &run.recording;
    let mut out: Vec<Channel> = Vec::new();
    if let Some(preset) = preset {
        let channels = preset.channels(rec).ok_or_else(|| {
            let topics: Vec<String> = rec
                .topics
                .iter()
                .map(|t| format!("`{}`", t.topic.name))
                .collect();
            Failure::usage(format!(
                "error: `--preset {}` plots `{}`, which `{}` does not hold\n  = hint: its topics are {}",
                preset.name,
                preset.topic(),
                run.path.display(),
                topics.join(", ")
            ))
        })?;
        out.extend(channels);
    }
    for spelled in y.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
        for channel in find(run, spelled)? {
            if !out.contains(&channel) {
                out.push(channel);
            }
        }
    }
    Ok(out)
}

/// The channels `spelled` names in `run`, or an error that proposes the
/// nearest names.
fn find(run: &Run, spelled: &str) -> Result<Vec<Channel>, Failure> {
    channels::find(&run.recording, spelled).map_err(|why| {
        Failure::usage(match why {
            NotFound::Missing { closest } => {
                let names: Vec<String> = closest.iter().map(|n| format!("`{n}`")).collect();
                let proposal = match names.as_slice() {
                    [] => String::new(),
                    [one] => format!("did you mean {one}? "),
                    [init @ .., last] => format!("did you mean {} or {last}? ", init.join(", ")),
                };
                format!(
                    "error: `{}` has no channel `{spelled}`\n  = hint: {proposal}`hilc plot {} --list` lists every channel",
                    run.path.display(),
                    run.path.display()
                )
            }
            NotFound::Ambiguous { candidates } => {
                let names: Vec<String> = candidates.iter().map(|n| format!("`{n}`")).collect();
                format!(
                    "error: `{spelled}` is a field of several topics of `{}`: {}\n  = hint: name its topic too, e.g. {}",
                    run.path.display(),
                    names.join(", "),
                    names[0]
                )
            }
        })
    })
}

/// `--x` for `run`: `time`, `cycle` or one channel.
fn x_axis(run: &Run, spelled: &str) -> Result<XAxis, Failure> {
    match spelled.trim() {
        "time" | "t" => Ok(XAxis::Time),
        "cycle" => Ok(XAxis::Cycle),
        spelled => match find(run, spelled)?.as_slice() {
            [one] => Ok(XAxis::Channel(*one)),
            _ => Err(Failure::usage(format!(
                "error: `--x {spelled}` is a topic; the horizontal axis is one channel\n  = hint: one of its fields, e.g. `--x {}`",
                find(run, spelled)?
                    .first()
                    .map(|c| c.name(&run.recording))
                    .unwrap_or_default()
            ))),
        },
    }
}

/// Writes `bytes` to `out`: a new file, or with `force` over an existing
/// one through a temporary name, so that `out` is whole or absent.
fn write_figure(out: &Path, bytes: &[u8], force: bool) -> Result<(), Failure> {
    let failed =
        |e: std::io::Error| Failure::usage(format!("error: cannot write `{}`: {e}", out.display()));
    let write = |path: &Path, create_new: bool| -> std::io::Result<()> {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .create_new(create_new)
            .truncate(true)
            .open(path)?;
        let written = file.write_all(bytes).and_then(|()| file.sync_all());
        if written.is_err() {
            let _ = std::fs::remove_file(path);
        }
        written
    };
    if force {
        let name = out
            .file_name()
            .map_or_else(|| "figure".into(), |n| n.to_string_lossy().into_owned());
        let partial = out.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        write(&partial, true).map_err(failed)?;
        return std::fs::rename(&partial, out).map_err(|e| {
            let _ = std::fs::remove_file(&partial);
            failed(e)
        });
    }
    match write(out, true) {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(exists(out)),
        other => other.map_err(failed),
    }
}
