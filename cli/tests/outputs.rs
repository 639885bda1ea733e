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

/// A closed recording of the pendulum in `dir`, with its bytes.
fn closed_recording(dir: &Path) -> (PathBuf, Vec<u8>) {
    let model = dir.join("pendulum.hil");
    std::fs::write(&model, model_text("pendulum.hil")).expect("write");
    let mcap = dir.join("run.mcap");
    let out = hilc_in(dir, &["run", model.to_str().unwrap(), "--out", "run.mcap"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&mcap).expect("the recording");
    (mcap, bytes)
}

/// Where each chunk record starts: MCAP records are an opcode byte and a
/// little-endian u64 length after the 8-byte magic (opcode 0x06: chunk).
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let (mut at, mut chunks) = (8, Vec::new());
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            chunks.push(at);
        }
        at += 9 + len;
    }
    chunks
}

#[test]
fn export_tells_a_damaged_file_from_a_killed_one() {
    let dir = temp_dir("damaged");
    let (mcap, bytes) = closed_recording(&dir);
    let whole = hilc_in(&dir, &["export", "run.mcap", "--csv", "whole"]);
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    let rows = |d: &str| {
        std::fs::read_to_string(dir.join(d).join("state.csv")).map_or(0, |t| t.lines().count())
    };
    let all_rows = rows("whole");
    assert!(all_rows > 1000, "{all_rows}");

    // One flipped bit in the sixth chunk: its CRC fails in a closed file.
    let mut flipped = bytes.clone();
    let at = chunk_offsets(&bytes)[5] + 200;
    flipped[at] ^= 0x10;
    std::fs::write(dir.join("flipped.mcap"), &flipped).expect("write");
    let out = hilc_in(&dir, &["export", "flipped.mcap", "--csv", "flipped"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("the file is damaged: chunk"), "{err}");
    assert!(
        !dir.join("flipped").join("state.csv").exists(),
        "nothing written"
    );
    let out = hilc_in(
        &dir,
        &["export", "flipped.mcap", "--csv", "salvaged", "--salvage"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("warning: the file is damaged: chunk") && text.contains("--salvage"),
        "{text}"
    );
    let salvaged = rows("salvaged");
    assert!(
        salvaged > 1 && salvaged < all_rows,
        "{salvaged} of {all_rows}"
    );
    assert!(
        text.contains("chunk 6 "),
        "the sixth chunk is named: {text}"
    );

    // A flipped bit between the chunks (a message index) fails the data
    // section's CRC: damage too, though every chunk reads.
    let mut between = bytes.clone();
    let index = chunk_offsets(&bytes)[2] - 100;
    between[index] ^= 0x01;
    std::fs::write(dir.join("between.mcap"), &between).expect("write");
    let out = hilc_in(&dir, &["export", "between.mcap", "--csv", "between"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("damaged outside its chunks"), "{err}");

    // A killed run's file (cut at a chunk's end) is a valid prefix, not damage.
    std::fs::write(dir.join("cut.mcap"), &bytes[..bytes.len() * 2 / 3]).expect("write");
    let out = hilc_in(&dir, &["export", "cut.mcap", "--csv", "cut"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("the recording was not closed"), "{text}");

    // 100 bytes hold no chunk: an error, not "wrote 0 rows".
    std::fs::write(dir.join("short.mcap"), &bytes[..100]).expect("write");
    let out = hilc_in(&dir, &["export", "short.mcap", "--csv", "short"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ends before its first complete chunk"),
        "{err}"
    );
    assert!(
        hilc_runtime::record::read_recording(&mcap)
            .unwrap()
            .complete
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_never_mixes_its_files_with_another_recordings() {
    let dir = temp_dir("mixed");
    let _ = closed_recording(&dir);
    let csv = dir.join("csv");
    std::fs::create_dir(&csv).expect("mkdir");
    std::fs::write(csv.join("activations.csv"), "t [s],other\n0,1\n").expect("write");
    let out = hilc_in(&dir, &["export", "run.mcap", "--csv", "csv"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already holds 1 files") && err.contains("--force"),
        "{err}"
    );
    assert!(!csv.join("state.csv").exists());
    let out = hilc_in(&dir, &["export", "run.mcap", "--csv", "csv", "--force"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(csv.join("state.csv").exists());
    assert!(
        !csv.join("activations.csv").exists(),
        "the other recording's file is gone"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_recording_that_fails_mid_run_stops_the_run_and_says_so() {
    let dir = temp_dir("full");
    let thr = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/thr_hip.hil");
    // A file-size limit of 300 KiB stands in for a full disk: the
    // recorder's write fails part-way through the run.
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -f 300; exec '{}' run '{}' --scenario walk_single_support --out run.mcap",
            env!("CARGO_BIN_EXE_hilc"),
            thr.display()
        ))
        .current_dir(&dir)
        .output()
        .expect("bash runs");
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(2), "{text}{err}");
    // The run stopped early, through its stop sequence, and said why ...
    assert!(
        text.contains("stopped: the recording failed after"),
        "{text}"
    );
    assert!(
        !text.contains("after 401 steps"),
        "it did not run to the end: {text}"
    );
    assert!(
        text.contains("\nrig: "),
        "the rig's statistics are there: {text}"
    );
    // ... and the partial file is kept, under its partial name.
    assert!(
        err.contains("the recording `") && err.contains(".partial-"),
        "{err}"
    );
    assert!(!dir.join("run.mcap").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
