//! A figure as data, before anything is drawn: the chosen channels of each
//! run in the units shown, grouped into one panel per unit, over time, the
//! normalised cycle or another channel.
//!
//! Guarantees: every point is finite (a NaN, an infinity or a value beyond
//! ±1e200 ends a line and is counted in [`Figure::left_out`]); every range
//! is finite and wider than zero; no series holds more than about
//! [`MAX_POINTS`] points per line, thinned so that each stretch keeps its
//! last value and its extremes.

use std::collections::HashMap;

use hilc_runtime::record::Recording;

use super::channels::Channel;
use super::units::{self, Shown};

/// Most points kept of one line; more than a figure's width resolves.
pub const MAX_POINTS: usize = 2000;

/// Values beyond this magnitude are left out: their range would overflow.
const LARGEST: f64 = 1e200;

/// What the horizontal axis shows, for one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum XAxis {
    /// Model time, s.
    Time,
    /// Time as 0–100 % of the span of the channel's own topic.
    Cycle,
    /// Another channel of the same run, paired by time.
    Channel(Channel),
}

/// One run and what to plot of it.
pub struct RunChoice<'a> {
    /// How the legend names the run.
    pub label: &'a str,
    pub recording: &'a Recording,
    pub y: Vec<Channel>,
    pub x: XAxis,
}

/// A figure: panels stacked over one horizontal axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub x_range: (f64, f64),
    pub panels: Vec<Panel>,
    /// How many runs are overlaid.
    pub runs: usize,
    /// Samples not drawn: not finite, beyond ±1e200, or without an x.
    pub left_out: usize,
    /// Series with nothing to draw, by their legend label.
    pub empty: Vec<String>,
}

/// The series of one unit.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub y_label: String,
    pub y_range: (f64, f64),
    pub series: Vec<Series>,
}

/// One channel of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    /// The run's index, which its marker shows.
    pub run: usize,
    /// Which colour of the palette it is drawn in.
    pub colour: usize,
    /// Lines of finite points; a left-out value starts a new one.
    pub lines: Vec<Vec<(f64, f64)>>,
}

impl Figure {
    /// Points in all lines of all series.
    pub fn points(&self) -> usize {
        self.panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.lines)
            .map(Vec::len)
            .sum()
    }
}

/// The figure of `runs` (`degrees`: angles in deg, see [`units::shown`]).
pub fn build(runs: &[RunChoice<'_>], degrees: bool, title: String) -> Figure {
    let mut panels: Vec<(String, Vec<(String, Series)>)> = Vec::new();
    let mut left_out = 0;
    let mut empty = Vec::new();
    for (run, choice) in runs.iter().enumerate() {
        let rec = choice.recording;
        let x_shown = match choice.x {
            XAxis::Channel(c) => units::shown(c.unit(rec), degrees),
            _ => units::shown("s", false),
        };
        for &channel in &choice.y {
            let shown = units::shown(channel.unit(rec), degrees);
            let (points, missing) = pairs(rec, channel, choice.x, &shown, &x_shown);
            let (lines, dropped) = split_lines(points);
            left_out += missing + dropped;
            let name = channel.name(rec);
            let label = if runs.len() > 1 {
                format!("{name} ({})", choice.label)
            } else {
                name.clone()
            };
            if lines.is_empty() {
                empty.push(label.clone());
            }
            let series = Series {
                label,
                run,
                colour: 0,
                lines: lines.into_iter().map(thin).collect(),
            };
            match panels.iter_mut().find(|(unit, _)| *unit == shown.unit) {
                Some((_, list)) => list.push((name, series)),
                None => panels.push((shown.unit, vec![(name, series)])),
            }
        }
    }
    let panels: Vec<Panel> = panels
        .into_iter()
        .map(|(unit, list)| panel(unit, list, runs.len()))
        .collect();
    let x_values = panels
        .iter()
        .flat_map(|p| &p.series)
        .flat_map(|s| &s.lines)
        .flatten()
        .map(|p| p.0);
    Figure {
        title,
        x_label: x_label(runs, degrees),
        x_range: padded(range(x_values), 0.0),
        panels,
        runs: runs.len(),
        left_out,
        empty,
    }
}

fn x_label(runs: &[RunChoice<'_>], degrees: bool) -> String {
    match runs.first().map(|r| (r.x, r.recording)) {
        Some((XAxis::Channel(c), rec)) => {
            format!(
                "{} [{}]",
                c.name(rec),
                units::shown(c.unit(rec), degrees).unit
            )
        }
        Some((XAxis::Cycle, _)) => "cycle [%]".to_string(),
        _ => "t [s]".to_string(),
    }
}

/// A panel of `unit`: the y label names the channel when it holds one
/// (over every run), else the quantity; colours go by channel, or by run
/// when one channel is overlaid across runs.
fn panel(unit: String, list: Vec<(String, Series)>, runs: usize) -> Panel {
    let mut names: Vec<&str> = Vec::new();
    for (name, _) in &list {
        if !names.contains(&name.as_str()) {
            names.push(name);
        }
    }
    let y_label = match (names.as_slice(), units::quantity(&unit)) {
        ([only], _) => format!("{only} [{unit}]"),
        (_, Some(quantity)) => format!("{quantity} [{unit}]"),
        (_, None) => format!("[{unit}]"),
    };
    let by_run = names.len() == 1 && runs > 1;
    let colours: Vec<usize> = list
        .iter()
        .map(|(name, s)| {
            if by_run {
                s.run
            } else {
                names.iter().position(|n| n == name).unwrap_or(0)
            }
        })
        .collect();
    let series: Vec<Series> = list
        .into_iter()
        .zip(colours)
        .map(|((_, s), colour)| Series { colour, ..s })
        .collect();
    let y_values = series.iter().flat_map(|s| &s.lines).flatten().map(|p| p.1);
    Panel {
        y_label,
        y_range: padded(range(y_values), 0.05),
        series,
    }
}

/// The (x, y) points of `channel` in shown units, and how many of its
/// samples had no x.
fn pairs(
    rec: &Recording,
    channel: Channel,
    x: XAxis,
    shown: &Shown,
    x_shown: &Shown,
) -> (Vec<(f64, f64)>, usize) {
    let y = channel.samples(rec).map(|(t, v)| (t, v * shown.factor));
    match x {
        XAxis::Time => (y.map(|(t, v)| (t as f64 * 1e-9, v)).collect(), 0),
        XAxis::Cycle => {
            let times = &rec.topics[channel.topic].time_ns;
            let first = times.iter().copied().min().unwrap_or(0);
            let last = times.iter().copied().max().unwrap_or(0);
            let span = (last - first) as f64;
            let cycle = |t: u64| {
                if span > 0.0 {
                    100.0 * (t - first) as f64 / span
                } else {
                    0.0
                }
            };
            (y.map(|(t, v)| (cycle(t), v)).collect(), 0)
        }
        XAxis::Channel(xc) if xc.topic == channel.topic => {
            let xs = xc.samples(rec).map(|(_, v)| v * x_shown.factor);
            (xs.zip(y).map(|(xv, (_, v))| (xv, v)).collect(), 0)
        }
        XAxis::Channel(xc) => {
            // Different topics are recorded at the same instants (a
            // forward run's) or not; a sample pairs with the x of its time.
            let mut at: HashMap<u64, f64> = HashMap::new();
            for (t, v) in xc.samples(rec) {
                at.entry(t).or_insert(v * x_shown.factor);
            }
            let mut missing = 0;
            let points = y
                .filter_map(|(t, v)| {
                    let found = at.get(&t).map(|&xv| (xv, v));
                    missing += usize::from(found.is_none());
                    found
                })
                .collect();
            (points, missing)
        }
    }
}

fn drawable(v: f64) -> bool {
    v.is_finite() && v.abs() <= LARGEST
}

/// Lines of drawable points, and how many points were left out.
fn split_lines(points: Vec<(f64, f64)>) -> (Vec<Vec<(f64, f64)>>, usize) {
    let mut lines = Vec::new();
    let mut line = Vec::new();
    let mut left_out = 0;
    for (x, y) in points {
        if drawable(x) && drawable(y) {
            line.push((x, y));
        } else {
            left_out += 1;
            if !line.is_empty() {
                lines.push(std::mem::take(&mut line));
            }
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    (lines, left_out)
}

/// At most about [`MAX_POINTS`] of `line`: where x only grows, each
/// stretch's last point, and its lowest and highest where they lie beyond
/// the line drawn without them (the envelope survives, a smooth curve is
/// drawn through few points); otherwise every k-th point and the last.
fn thin(line: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if line.len() <= MAX_POINTS {
        return line;
    }
    let rising = line.windows(2).all(|w| w[0].0 <= w[1].0);
    if !rising {
        let k = line.len().div_ceil(MAX_POINTS);
        let last = line.len() - 1;
        return line
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k == 0 || *i == last)
            .map(|(_, &p)| p)
            .collect();
    }
    let stretch = line.len().div_ceil(MAX_POINTS / 4);
    let mut out = Vec::with_capacity(MAX_POINTS + 1);
    out.push(line[0]);
    for chunk in line.chunks(stretch) {
        let last = chunk.len() - 1;
        let (mut low, mut high) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[low].1 {
                low = i;
            }
            if p.1 > chunk[high].1 {
                high = i;
            }
        }
        // The straight line from the previous stretch's end to this one's
        // reaches the values between; only an extreme beyond it is kept.
        let from = out.last().map_or(chunk[0].1, |p: &(f64, f64)| p.1);
        let to = chunk[last].1;
        let mut keep = Vec::with_capacity(3);
        if chunk[low].1 < from.min(to) {
            keep.push(low);
        }
        if chunk[high].1 > from.max(to) {
            keep.push(high);
        }
        keep.sort_unstable();
        keep.push(last);
        keep.dedup();
        out.extend(keep.into_iter().map(|i| chunk[i]));
    }
    out
}

/// The least and greatest of `values`, `None` if there are none.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |r, v| match r {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// `range` widened by `margin` of its width on each side; a single value
/// gets a width of its own (5 % of it, or 1 at 0), no values 0–1.
fn padded(range: Option<(f64, f64)>, margin: f64) -> (f64, f64) {
    let Some((lo, hi)) = range else {
        return (0.0, 1.0);
    };
    let width = hi - lo;
    if width > 1e-12 * lo.abs().max(hi.abs()) && width > 0.0 {
        return (lo - margin * width, hi + margin * width);
    }
    let pad = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hilc_runtime::record::{Topic, TopicData};

    /// `/state` with `q` (rad) and `q_rate` (rad/s), `/outputs` with `f`
    /// (N) at times 0, 1, 2, 3 ms, and `/late` with `g` at 2, 3, 4 ms.
    fn recording(q: [f64; 4]) -> Recording {
        let ms = |v: &[u64]| v.iter().map(|t| t * 1_000_000).collect::<Vec<_>>();
        Recording {
            topics: vec![
                TopicData {
                    topic: Topic::new("/state", [("q", "rad"), ("q_rate", "rad/s")]),
                    time_ns: ms(&[0, 1, 2, 3]),
                    values: q.iter().flat_map(|&v| [v, 2.0 * v]).collect(),
                },
                TopicData {
                    topic: Topic::new("/outputs", [("f", "N")]),
                    time_ns: ms(&[0, 1, 2, 3]),
                    values: vec![10.0, 20.0, 30.0, 40.0],
                },
                TopicData {
                    topic: Topic::new("/late", [("g", "N")]),
                    time_ns: ms(&[2, 3, 4]),
                    values: vec![1.0, 2.0, 3.0],
                },
            ],
            ..Recording::default()
        }
    }

    const Q: Channel = Channel { topic: 0, field: 0 };
    const Q_RATE: Channel = Channel { topic: 0, field: 1 };
    const F: Channel = Channel { topic: 1, field: 0 };
    const G: Channel = Channel { topic: 2, field: 0 };

    fn one(rec: &Recording, y: Vec<Channel>, x: XAxis, degrees: bool) -> Figure {
        let runs = [RunChoice {
            label: "a",
            recording: rec,
            y,
            x,
        }];
        build(&runs, degrees, "t".into())
    }

    #[test]
    fn one_panel_per_unit_in_degrees_over_time() {
        let rec = recording([0.0, 0.5, 1.0, 0.5]);
        let fig = one(&rec, vec![Q, F, Q_RATE], XAxis::Time, true);
        let labels: Vec<&str> = fig.panels.iter().map(|p| p.y_label.as_str()).collect();
        assert_eq!(
            labels,
            ["/state.q [deg]", "/outputs.f [N]", "/state.q_rate [deg/s]"]
        );
        assert_eq!(fig.x_label, "t [s]");
        let line = &fig.panels[0].series[0].lines[0];
        assert_eq!(line.len(), 4);
        assert!((line[2].0 - 0.002).abs() < 1e-15);
        assert!((line[2].1 - 180.0 / std::f64::consts::PI).abs() < 1e-12);
        assert!(
            (fig.panels[2].series[0].lines[0][2].1 - 360.0 / std::f64::consts::PI).abs() < 1e-12
        );
        // the time axis spans the samples exactly, the values with 5 % room
        assert_eq!(fig.x_range, (0.0, 0.003));
        let (lo, hi) = fig.panels[1].y_range;
        assert!(
            (lo - 8.5).abs() < 1e-12 && (hi - 41.5).abs() < 1e-12,
            "{lo} {hi}"
        );
    }

    #[test]
    fn cycle_runs_from_0_to_100_percent_of_the_topic() {
        let rec = recording([0.0; 4]);
        let fig = one(&rec, vec![G], XAxis::Cycle, false);
        let xs: Vec<f64> = fig.panels[0].series[0].lines[0]
            .iter()
            .map(|p| p.0)
            .collect();
        assert_eq!(xs, [0.0, 50.0, 100.0]);
        assert_eq!(fig.x_label, "cycle [%]");
    }

    #[test]
    fn another_channel_pairs_by_time_and_samples_without_one_are_counted() {
        let rec = recording([0.1, 0.2, 0.3, 0.4]);
        let fig = one(&rec, vec![G], XAxis::Channel(F), false);
        assert_eq!(fig.panels[0].series[0].lines[0], [(30.0, 1.0), (40.0, 2.0)]);
        assert_eq!(fig.left_out, 1);
        assert_eq!(fig.x_label, "/outputs.f [N]");
        let fig = one(&rec, vec![Q_RATE], XAxis::Channel(Q), true);
        let (x, y) = fig.panels[0].series[0].lines[0][3];
        let deg = 180.0 / std::f64::consts::PI;
        assert!((x - 0.4 * deg).abs() < 1e-12 && (y - 0.8 * deg).abs() < 1e-12);
    }

    #[test]
    fn values_that_cannot_be_drawn_break_the_line() {
        let rec = recording([1.0, f64::NAN, 2.0, f64::INFINITY]);
        let fig = one(&rec, vec![Q], XAxis::Time, false);
        assert_eq!(fig.panels[0].series[0].lines.len(), 2);
        assert_eq!(fig.left_out, 2);
        let rec = recording([f64::NAN; 4]);
        let fig = one(&rec, vec![Q], XAxis::Time, false);
        assert_eq!(fig.empty, ["/state.q"]);
        assert_eq!(fig.panels[0].y_range, (0.0, 1.0));
    }

    #[test]
    fn two_runs_of_one_channel_are_coloured_by_run_and_named_in_the_legend() {
        let (a, b) = (recording([0.0; 4]), recording([1.0; 4]));
        let runs = [("a", &a), ("b", &b)].map(|(label, recording)| RunChoice {
            label,
            recording,
            y: vec![Q],
            x: XAxis::Time,
        });
        let fig = build(&runs, false, "t".into());
        let series = &fig.panels[0].series;
        assert_eq!(series.len(), 2);
        assert_eq!(
            (series[0].label.as_str(), series[0].colour),
            ("/state.q (a)", 0)
        );
        assert_eq!(
            (series[1].label.as_str(), series[1].colour),
            ("/state.q (b)", 1)
        );
        assert_eq!(fig.panels[0].y_label, "/state.q [rad]");
    }

    #[test]
    fn thinning_keeps_the_envelope_and_the_ends() {
        let n = 100_000;
        let line: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                (
                    i as f64,
                    if i == 54_321 {
                        7.0
                    } else {
                        (i as f64 * 0.01).sin()
                    },
                )
            })
            .collect();
        let thinned = thin(line.clone());
        assert!(thinned.len() <= MAX_POINTS + 4, "{}", thinned.len());
        assert_eq!(thinned.first(), line.first());
        assert_eq!(thinned.last(), line.last());
        assert!(thinned.contains(&(54_321.0, 7.0)), "the peak survives");
        assert!(thinned.windows(2).all(|w| w[0].0 < w[1].0), "in order");
    }

    #[test]
    fn ranges_are_never_empty() {
        assert_eq!(padded(None, 0.05), (0.0, 1.0));
        assert_eq!(padded(Some((0.0, 0.0)), 0.05), (-1.0, 1.0));
        assert_eq!(padded(Some((2.0, 2.0)), 0.05), (1.9, 2.1));
        assert_eq!(padded(Some((0.0, 10.0)), 0.1), (-1.0, 11.0));
    }
}
