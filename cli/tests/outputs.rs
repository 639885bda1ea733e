//! A run never costs a file: `--out` never replaces an existing file
//! without `--force` nor any file the run reads, two runs with one `--out`
//! never corrupt it, and a run without `--out` still records, to a new
//! file it names.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn hilc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the hilc binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn model_text(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models")
            .join(name),
    )
    .expect("a shipped model")
}

#[test]
fn out_never_replaces_an_input_or_an_existing_file_without_force() {
    let dir = temp_dir("no-clobber");
    let model = dir.join("pendulum.hil");
    let text = model_text("pendulum.hil");
    std::fs::write(&model, &text).expect("write");
    let m = model.to_str().unwrap();

    let out = hilc_in(&dir, &["run", m, "--out", m]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("which this run reads"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&model).unwrap(),
        text,
        "the model is untouched"
    );
    // Nor with --force: an input is never a recording's destination.
    let out = hilc_in(&dir, &["run", m, "--out", "./pendulum.hil", "--force"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&model).unwrap(), text);

    let existing = dir.join("earlier.mcap");
    std::fs::write(&existing, b"an earlier recording").expect("write");
    let e = existing.to_str().unwrap();
    let out = hilc_in(&dir, &["run", m, "--out", e]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("exists; a run never overwrites a file") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(&existing).unwrap(), b"an earlier recording");

    let out = hilc_in(&dir, &["run", m, "--out", e, "--force"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recording = hilc_runtime::record::read_recording(&existing).expect("replaced");
    assert!(recording.complete);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".partial-"))
        .collect();
    assert!(
        leftovers.is_empty(),
        "a finished run leaves no partial file"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn two_runs_with_one_out_leave_one_whole_recording_and_one_says_so() {
    let dir = temp_dir("race");
    let model = dir.join("pendulum.hil");
    std::fs::write(&model, model_text("pendulum.hil")).expect("write");
    let spawn = || {
        Command::new(env!("CARGO_BIN_EXE_hilc"))
            .args(["run", model.to_str().unwrap(), "--out", "s.mcap"])
            .current_dir(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("hilc run starts")
    };
    let (a, b) = (spawn(), spawn());
    let outputs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
    let succeeded = outputs.iter().filter(|o| o.status.success()).count();
    assert_eq!(succeeded, 1, "exactly one run owns `s.mcap`");
    let loser = outputs.iter().find(|o| !o.status.success()).unwrap();
    let err = String::from_utf8_lossy(&loser.stderr);
    assert_eq!(loser.status.code(), Some(2), "{err}");
    assert!(
        err.contains("exists; a run never overwrites a file")
            || err.contains("was created by someone else during the run; the recording is kept as"),
        "{err}"
    );
    let recording = hilc_runtime::record::read_recording(&dir.join("s.mcap")).expect("reads");
    assert!(recording.complete, "the recording under the name is whole");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_without_out_records_to_a_new_file_it_names_unless_told_not_to() {
    let dir = temp_dir("default");
    let model = dir.join("pendulum.hil");
    std::fs::write(&model, model_text("pendulum.hil")).expect("write");
    let m = model.to_str().unwrap();
    let recordings = || -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        v.sort();
        v
    };
    for run in 1..=2 {
        let out = hilc_in(&dir, &["run", m]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let found = recordings();
        assert_eq!(
            found.len(),
            run,
            "each run a new file, none replaced: {found:?}"
        );
        let text = String::from_utf8_lossy(&out.stdout);
        let newest = found
            .iter()
            .find(|p| text.contains(&p.file_name().unwrap().to_string_lossy().into_owned()))
            .unwrap_or_else(|| panic!("the summary names the file: {text}"));
        let name = newest.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with("pendulum_") && name.ends_with(".mcap"),
            "{name}"
        );
        assert!(
            hilc_runtime::record::read_recording(newest)
                .unwrap()
                .complete
        );
    }
    let out = hilc_in(&dir, &["run", m, "--no-record"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("not recorded (--no-record)"));
    assert_eq!(recordings().len(), 2, "--no-record writes nothing");
    let _ = std::fs::remove_dir_all(&dir);
}
