//! Golden regression: every scenario of every shipped model is run as
//! `hilc run` runs it (checked, compiled, integrated or solved, recorded to
//! MCAP and read back), and its trajectory is compared with `tests/golden/`:
//! the `/state` topic of a forward scenario; `/net_torques`, `/reactions`
//! and `/activations` of an inverse one.
//!
//! A golden file is text: `#` header lines (source, the bless command, the
//! tolerance, the columns with units), then one row per sample with
//! `%.9e`-formatted values, subsampled to at most ~200 rows. A value
//! matches when `|a − b| ≤ tol · (|b| + s)`, `s` the largest magnitude of
//! its column, so that zero crossings do not count as relative blow-ups.
//!
//! The files change only with `HILC_BLESS=1 cargo test -p hilc-tests --test
//! golden`; say in the commit why the trajectory changed.

use hilc_driver::{Job, default_coupling, prepare};
use hilc_runtime::forward::run_forward_coupled;
use hilc_runtime::inverse::run_inverse_coupled;
use hilc_runtime::record::{RecorderConfig, read_recording, start};
use hilc_runtime::run::{Progress, StopReason};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

const DEFAULT_TOLERANCE: f64 = 1e-8;
const MAX_ROWS: usize = 200;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Trajectory {
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
}

/// Runs one scenario and returns its subsampled trajectory (see the module
/// docs for the topics).
fn run_scenario(model: &Path, scenario: &str) -> Trajectory {
    let prepared = prepare(model, Some(scenario), &[])
        .unwrap_or_else(|f| panic!("{}: {}", model.display(), f.message));
    let dir = std::env::temp_dir().join(format!("hilc-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join(format!("{}-{scenario}.mcap", prepared.loaded.model.name));
    // The topics `hilc run` records (each loop row in its own unit).
    let compared = match &prepared.job {
        Job::Forward(_) => &["/state"][..],
        Job::Inverse(_) => &["/net_torques", "/reactions", "/activations"][..],
    };
    // As `hilc run` runs it: against the simulated rig the scenario names.
    let mut coupling = default_coupling(&prepared)
        .unwrap_or_else(|f| panic!("{}: {}", model.display(), f.message));
    let topics = prepared.topics(coupling.as_ref().map(|c| &c.binding().setup));
    let (recorder, mut sink) = start(
        &file,
        topics,
        prepared.metadata.clone(),
        RecorderConfig::default(),
    )
    .expect("recorder");
    let (stop, progress) = (AtomicBool::new(false), Progress::default());
    let summary = match &prepared.job {
        Job::Forward(run) => run_forward_coupled(
            &prepared.compiled,
            run,
            coupling.as_mut(),
            Some(&mut sink),
            &stop,
            &progress,
        ),
        Job::Inverse(run) => run_inverse_coupled(
            &prepared.compiled,
            run,
            coupling.as_mut(),
            Some(&mut sink),
            &stop,
            &progress,
        ),
    };
    drop(sink);
    recorder.finish().expect("recording finishes");
    // A test may end on a dislocation (a result, not a failure); its
    // golden trajectory ends there, and a moved stop shows as a length change.
    assert!(
        matches!(
            summary.reason,
            StopReason::Completed
                | StopReason::Rig(hilc_runtime::rig::coupling::RigStop::Dislocation { .. })
        ),
        "{}/{scenario}: {}",
        model.display(),
        summary.reason
    );
    let recording = read_recording(&file).expect("recording reads back");
    assert!(recording.complete);
    let chosen: Vec<_> = compared
        .iter()
        .filter_map(|name| recording.topics.iter().find(|t| t.topic.name == *name))
        .collect();
    assert!(
        !chosen.is_empty(),
        "{scenario}: none of {compared:?} recorded"
    );
    let n = chosen[0].len();
    assert!(
        chosen
            .iter()
            .all(|t| t.len() == n && t.time_ns == chosen[0].time_ns),
        "{scenario}: topics out of step"
    );
    let every = n.div_ceil(MAX_ROWS).max(1);
    let mut columns = vec!["t [s]".to_string()];
    for t in &chosen {
        let prefix = if chosen.len() > 1 {
            format!("{}.", &t.topic.name[1..])
        } else {
            String::new()
        };
        columns.extend(
            t.topic
                .fields
                .iter()
                .map(|f| format!("{prefix}{} [{}]", f.name, f.unit)),
        );
    }
    let rows = (0..n)
        .filter(|i| i % every == 0 || *i == n - 1)
        .map(|i| {
            let mut row = vec![recording.run_time(chosen[0].time_ns[i])];
            for t in &chosen {
                row.extend_from_slice(t.row(i));
            }
            row
        })
        .collect();
    let _ = std::fs::remove_file(&file);
    Trajectory { columns, rows }
}

fn render(model: &str, scenario: &str, tolerance: f64, t: &Trajectory) -> String {
    let mut s = format!(
        "# golden trajectory of {model}, scenario `{scenario}` (recorded by `hilc run`)\n\
         # regenerate: HILC_BLESS=1 cargo test -p hilc-tests --test golden — and say why in the commit\n\
         # tolerance {tolerance:e}\n# columns: {}\n",
        t.columns.join(", ")
    );
    for row in &t.rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.9e}")).collect();
        s += &cells.join(" ");
        s.push('\n');
    }
    s
}

struct Golden {
    tolerance: f64,
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn parse(text: &str) -> Result<Golden, String> {
    let mut g = Golden {
        tolerance: DEFAULT_TOLERANCE,
        columns: Vec::new(),
        rows: Vec::new(),
    };
    for (n, line) in text.lines().enumerate() {
        if let Some(rest) = line.strip_prefix("# tolerance ") {
            g.tolerance = rest
                .trim()
                .parse()
                .map_err(|_| format!("line {}: bad tolerance", n + 1))?;
        } else if let Some(rest) = line.strip_prefix("# columns: ") {
            g.columns = rest.split(", ").map(str::to_string).collect();
        } else if !line.starts_with('#') && !line.trim().is_empty() {
            let row: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse).collect();
            g.rows
                .push(row.map_err(|_| format!("line {}: not numbers", n + 1))?);
        }
    }
    Ok(g)
}

/// The first difference beyond tolerance, as a message.
fn compare(golden: &Golden, got: &Trajectory) -> Option<String> {
    if golden.columns != got.columns {
        return Some(format!(
            "the channels changed:\n  golden: {}\n  now:    {}",
            golden.columns.join(", "),
            got.columns.join(", ")
        ));
    }
    if golden.rows.len() != got.rows.len() {
        return Some(format!(
            "{} samples in the golden file, {} now",
            golden.rows.len(),
            got.rows.len()
        ));
    }
    let width = golden.columns.len();
    let scale: Vec<f64> = (0..width)
        .map(|c| {
            golden
                .rows
                .iter()
                .map(|r| r.get(c).map_or(0.0, |v| v.abs()))
                .fold(0.0, f64::max)
        })
        .collect();
    for (expected, actual) in golden.rows.iter().zip(&got.rows) {
        for c in 0..width {
            let (b, a) = (expected.get(c).copied().unwrap_or(f64::NAN), actual[c]);
            if !((a - b).abs() <= golden.tolerance * (b.abs() + scale[c])) {
                return Some(format!(
                    "first divergence in `{}` at t = {:.6} s: {a:.9e}, golden {b:.9e} (tolerance {:e})",
                    golden.columns[c], actual[0], golden.tolerance
                ));
            }
        }
    }
    None
}

#[test]
fn every_scenario_of_every_shipped_model_matches_its_golden_trajectory() {
    let bless = std::env::var_os("HILC_BLESS").is_some();
    let mut models: Vec<PathBuf> = std::fs::read_dir(repo().join("models"))
        .expect("models/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .collect();
    models.sort();
    let mut failures = Vec::new();
    let mut checked = 0;
    for model in &models {
        let loaded = hilc_driver::load_model(model, &[])
            .unwrap_or_else(|f| panic!("{}: {}", model.display(), f.message));
        let stem = model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for scenario in &loaded.model.scenarios {
            let name = format!("{stem}__{}.txt", scenario.name);
            let path = repo().join("tests/golden").join(&name);
            let got = run_scenario(model, &scenario.name);
            let shown = format!("models/{stem}.hil");
            let existing = std::fs::read_to_string(&path).ok();
            if bless {
                let tolerance = existing
                    .as_deref()
                    .and_then(|t| parse(t).ok())
                    .map_or(DEFAULT_TOLERANCE, |g| g.tolerance);
                std::fs::write(&path, render(&shown, &scenario.name, tolerance, &got))
                    .expect("write golden file");
                continue;
            }
            checked += 1;
            match existing.as_deref().map(parse) {
                None => failures.push(format!("{name}: no golden file")),
                Some(Err(e)) => failures.push(format!("{name}: {e}")),
                Some(Ok(golden)) => {
                    if let Some(difference) = compare(&golden, &got) {
                        failures.push(format!("{name}: {difference}"));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{}\n\nIf the change is intended, run `HILC_BLESS=1 cargo test -p hilc-tests --test golden` and explain it in the commit.",
        failures.join("\n")
    );
    assert!(bless || checked >= 5, "only {checked} scenarios checked");
}

#[test]
fn a_changed_trajectory_is_reported_with_channel_and_time() {
    let got = Trajectory {
        columns: vec!["t [s]".into(), "x [m]".into()],
        rows: vec![vec![0.0, 1.0], vec![0.5, 2.0]],
    };
    let golden = parse(&render("m.hil", "s", 1e-9, &got)).expect("parses");
    assert!(compare(&golden, &got).is_none());
    let drifted = Trajectory {
        columns: got.columns.clone(),
        rows: vec![vec![0.0, 1.0], vec![0.5, 2.001]],
    };
    let message = compare(&golden, &drifted).expect("a difference");
    assert!(message.contains("`x [m]` at t = 0.500000 s"), "{message}");
    let renamed = Trajectory {
        columns: vec!["t [s]".into(), "y [m]".into()],
        rows: got.rows.clone(),
    };
    assert!(
        compare(&golden, &renamed)
            .expect("a difference")
            .contains("channels changed")
    );
}
