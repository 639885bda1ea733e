//! A run's verdict says everything that went wrong in it: a warning line
//! per kind of trouble, counted over the run, `--strict` to fail on any,
//! and a diverging forward run stopped at the sanity bound.

use std::path::Path;
use std::process::{Command, Output};

fn hilc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .expect("the hilc binary runs")
}

fn model(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn flagged_steps_are_counted_and_warned_and_strict_fails_on_them() {
    let thr = model("thr_hip.hil");
    let args = [
        "run",
        &thr,
        "--scenario",
        "walk_single_support",
        "--no-record",
    ];
    let out = hilc(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Its motion leaves the loop by more than the run's tolerance on most
    // steps: said, with the count and where the recording flags it.
    let line = text
        .lines()
        .find(|l| l.starts_with("warning:") && l.contains("violate the loop constraints"))
        .unwrap_or_else(|| panic!("no loop warning: {text}"));
    assert!(
        line.contains("of 401 steps") && line.contains("`/status` flag 8"),
        "{line}"
    );

    let out = hilc(&[&args[..], &["--strict"]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("`--strict` fails it"), "{err}");

    // A clean run has no warning and passes --strict.
    let out = hilc(&["run", &model("pendulum.hil"), "--no-record", "--strict"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(!text.contains("warning:"), "{text}");
}

#[test]
fn a_diverging_forward_run_stops_at_the_sanity_bound() {
    // Negative damping: the oscillator's amplitude grows as e^(25 t) and
    // stays finite for long after it means anything.
    let out = hilc(&[
        "run",
        &model("oscillator.hil"),
        "--scenario",
        "ring_down",
        "--rig",
        "none",
        "--no-record",
        "--set",
        "damping=-100 N*s/m",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("beyond the sanity bound") && text.contains("the integration diverges"),
        "{text}"
    );
    assert!(!text.contains("completed"), "{text}");
}
