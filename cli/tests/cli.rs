//! The `hilc` binary as a user runs it: exit codes, what reaches stdout and
//! stderr, the JSON of `hilc eval`, `hilc run` + `hilc export`, progress,
//! Ctrl-C and kill -9. That no mutilated model makes it crash is
//! `mutations.rs`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::hilc;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn model(name: &str) -> String {
    models().join(name).to_string_lossy().into_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn check_accepts_the_shipped_models() {
    for entry in std::fs::read_dir(models()).expect("models/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "hil") {
            let out = hilc(&["check", &path.to_string_lossy()]);
            assert!(
                out.status.success(),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(String::from_utf8_lossy(&out.stdout).contains(": ok"));
        }
    }
}

#[test]
fn a_wrong_model_exits_1_with_located_diagnostics() {
    let dir = temp_dir("wrong");
    let file = dir.join("wrong.hil");
    std::fs::write(&file, "model m {\n  body b { mass 1; inertia diag(1, 1, 1) kg*m^2; }\n  joint j: ground -> b { rotate z free q; }\n}\n")
        .expect("write");
    let out = hilc(&["check", &file.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error[E0201]: expected mass, found dimensionless"),
        "{err}"
    );
    assert!(err.contains("wrong.hil:2:17"), "{err}");
    assert!(err.contains("^"), "{err}");
    assert!(err.contains("hint: did you mean `1 kg`?"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(
        hilc(&["check", "/nonexistent/model.hil"]).status.code(),
        Some(2)
    );
    assert_eq!(hilc(&["frobnicate"]).status.code(), Some(2));
    let out = hilc(&["eval", &model("pendulum.hil"), "--set", "no_equals_sign"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("NAME=VALUE"));
}

#[test]
fn overrides_are_unit_checked() {
    let out = hilc(&["eval", &model("pendulum.hil"), "--set", "rod_length=2 kg"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("E0401") || err.contains("E0201"), "{err}");
    assert!(err.contains("--set rod_length"), "{err}");
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let out = hilc(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("eval prints JSON")
}

#[test]
fn eval_prints_the_tool_contract() {
    let dir = temp_dir("eval");
    let state = dir.join("state.json");
    std::fs::write(
        &state,
        r#"{"t": 0, "q": {"theta": 0.5}, "qd": {"theta": 2.0}}"#,
    )
    .expect("write");
    let v = eval_json(&[
        "eval",
        &model("pendulum.hil"),
        "--state",
        &state.to_string_lossy(),
        "--set",
        "bob_mass=2kg",
    ]);
    assert_eq!(v["coords"], serde_json::json!(["theta"]));
    let m = v["M"][0][0].as_f64().expect("M");
    assert!((m - (2.0 * 1.0 + 0.02)).abs() < 1e-14, "M = {m}");
    let tau_g = v["tau_g"][0].as_f64().expect("tau_g");
    assert!(
        (tau_g + 2.0 * 9.80665 * 0.5f64.sin()).abs() < 1e-12,
        "τg = {tau_g}"
    );
    assert!(v["tau_c"][0].as_f64().expect("tau_c").abs() < 1e-12);
    let bob = &v["bodies"]["bob"];
    assert!((bob["r"][0].as_f64().expect("r") - 0.5f64.sin()).abs() < 1e-15);
    assert_eq!(bob["J_T"].as_array().expect("J_T").len(), 3);
    assert_eq!(bob["R"][2][2].as_f64(), Some(1.0));
    // Keys in the contract's order.
    let keys: Vec<&String> = v.as_object().expect("object").keys().collect();
    let pos = |k: &str| keys.iter().position(|x| *x == k).unwrap_or(usize::MAX);
    assert!(
        pos("coords") < pos("M")
            && pos("M") < pos("tau_c")
            && pos("tau_c") < pos("tau_g")
            && pos("tau_g") < pos("tau_l")
            && pos("tau_l") < pos("bodies")
    );

    let v = eval_json(&["eval", &model("leg_loop.hil")]);
    assert_eq!(v["G"].as_array().expect("G").len(), 3);
    assert!(v["muscles"]["glmax1_r"]["length"].as_f64().expect("length") > 0.0);
    assert_eq!(
        v["muscles"]["glmax1_r"]["JtB"]
            .as_array()
            .expect("JtB")
            .len(),
        9
    );
    let interpreted = eval_json(&["eval", &model("leg_loop.hil"), "--interpret"]);
    assert_eq!(v["M"], interpreted["M"]);
}

#[test]
fn a_bad_state_file_is_a_clear_error() {
    let dir = temp_dir("state");
    for (text, expect) in [
        (r#"{"q": {"thetta": 1}}"#, "did you mean \"theta\""),
        (r#"{"q": {"theta": "one"}}"#, "expected a finite number"),
        (r#"{"speed": 1}"#, "unknown key \"speed\""),
        ("[1, 2", "in the state file"),
    ] {
        let state = dir.join("state.json");
        std::fs::write(&state, text).expect("write");
        let out = hilc(&[
            "eval",
            &model("pendulum.hil"),
            "--state",
            &state.to_string_lossy(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{text}: {err}");
    }
}

#[test]
fn run_records_and_export_writes_csv() {
    let dir = temp_dir("run");
    let mcap = dir.join("fourbar.mcap");
    let out = hilc(&[
        "run",
        &model("fourbar.hil"),
        "--scenario",
        "swing",
        "--out",
        &mcap.to_string_lossy(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("completed after 10000 steps"), "{text}");
    assert!(text.contains("(0 dropped)"), "{text}");
    let csv = dir.join("csv");
    let out = hilc(&[
        "export",
        &mcap.to_string_lossy(),
        "--csv",
        &csv.to_string_lossy(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let state = std::fs::read_to_string(csv.join("state.csv")).expect("state.csv");
    let mut lines = state.lines();
    assert!(
        lines
            .next()
            .expect("header")
            .starts_with("t [s],crank_angle [rad],coupler_angle [rad]")
    );
    assert_eq!(state.lines().count(), 1 + 10_001);
    let first: Vec<&str> = lines.next().expect("row").split(',').collect();
    assert_eq!(first[0], "0.000000000");
    assert!((first[1].parse::<f64>().expect("number") - 60f64.to_radians()).abs() < 1e-15);

    let out = hilc(&["run", &model("fourbar.hil"), "--scenario", "swnig"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("did you mean `swing`?"));
}

/// Starts `hilc run` on a pendulum that would swing for a day (1 ms steps),
/// recording to `out` if given, with `extra` arguments; stdout and stderr
/// piped.
fn spawn_long_run(dir: &Path, out: Option<&Path>, extra: &[&str]) -> std::process::Child {
    let text = std::fs::read_to_string(models().join("pendulum.hil"))
        .expect("model")
        // Long enough to be interrupted; bounded (some 3.6 million steps)
        // should a failed test leave it running.
        .replace("forward for 10 s;", "forward for 3600 s;");
    let file = dir.join("long.hil");
    std::fs::write(&file, text).expect("write");
    let mut args = vec!["run".to_string(), file.to_string_lossy().into_owned()];
    if let Some(out) = out {
        args.extend(["--out".to_string(), out.to_string_lossy().into_owned()]);
    }
    args.extend(extra.iter().map(|a| a.to_string()));
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("hilc run starts")
}

/// The file a run recording to `out` writes while it runs:
/// `NAME.partial-PID.mcap` beside `out`.
fn partial_of(out: &Path, child: &std::process::Child) -> PathBuf {
    let stem = out.file_stem().expect("a name").to_string_lossy();
    out.with_file_name(format!("{stem}.partial-{}.mcap", child.id()))
}

/// [`spawn_long_run`] recording to `out`, once the recording holds `bytes`.
fn start_long_run(dir: &Path, out: &Path, bytes: u64) -> std::process::Child {
    let mut child = spawn_long_run(dir, Some(out), &[]);
    let partial = partial_of(out, &child);
    let started = std::time::Instant::now();
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < bytes {
        if started.elapsed().as_secs() >= 60 {
            // Never leave the run behind a failed test: it would fill the disk.
            let _ = child.kill();
            let _ = child.wait();
            panic!("the recording did not grow");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child
}

/// Reads a progress line `t = T s of D s, N steps, R steps/s` as (T, N, R).
fn progress_line(line: &str) -> Option<(f64, u64, f64)> {
    let rest = line.trim().strip_prefix("t = ")?;
    let (t, rest) = rest.split_once(" s of ")?;
    let (_, rest) = rest.split_once(" s, ")?;
    let (steps, rest) = rest.split_once(" steps, ")?;
    let rate = rest.strip_suffix(" steps/s")?;
    Some((t.parse().ok()?, steps.parse().ok()?, rate.parse().ok()?))
}

/// The `/state` rows of a recording: times strictly increasing, one step
/// apart, values finite.
fn check_rows(recording: &hilc_runtime::record::Recording) -> usize {
    let state = recording
        .topics
        .iter()
        .find(|t| t.topic.name == "/state")
        .expect("/state");
    for i in 0..state.len() {
        assert_eq!(
            state.time_ns[i],
            i as u64 * 1_000_000,
            "row {i} is one step after the previous one"
        );
        assert!(state.row(i).iter().all(|v| v.is_finite()));
    }
    state.len()
}

#[test]
fn a_killed_run_loses_at_most_one_chunk() {
    use std::io::BufRead;
    let dir = temp_dir("kill");
    let out = dir.join("killed.mcap");
    let mut child = spawn_long_run(&dir, Some(&out), &["--progress", "always"]);
    // Progress reports the steps already handed to the recorder; wait for
    // one past 10 s of model time (some 15 chunks), then kill at once.
    let stderr = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut reported = None;
    let mut previous = 0;
    for line in stderr.lines() {
        let line = line.expect("a progress line");
        let (t, steps, rate) =
            progress_line(&line).unwrap_or_else(|| panic!("not a progress line: {line}"));
        assert!(steps >= previous && rate > 0.0, "{line}");
        assert!(
            (t - steps as f64 * 1e-3).abs() < 1e-9,
            "t is the time of the last step recorded: {line}"
        );
        previous = steps;
        if t >= 10.0 {
            child.kill().expect("SIGKILL");
            reported = Some(steps);
            break;
        }
    }
    let _ = child.wait();
    let reported = reported.expect("hilc run reported 10 s of model time");
    // A killed run never gave its recording the name asked for: it is
    // the partial file, under a name that says so.
    assert!(
        !out.exists(),
        "a killed run's recording is not under its final name"
    );
    let partial = partial_of(&out, &child);
    let recording =
        hilc_runtime::record::read_recording(&partial).expect("a killed recording reads");
    assert!(!recording.complete, "no summary after SIGKILL");
    let rows = check_rows(&recording) as u64;

    // What may be lost: the bound of docs/recording.md ("However the run
    // ends"), fewer than chunk_size + one message bytes of the messages
    // queued last. A message is 31 bytes of
    // record, 4 of CDR header and 8 per field; a step is one message per
    // topic.
    let message = |width: usize| 31 + 4 + 8 * width as u64;
    let widths: Vec<usize> = recording
        .topics
        .iter()
        .map(|t| t.topic.fields.len())
        .collect();
    for &w in &widths {
        assert_eq!(message(w), hilc_runtime::record::sample_message_bytes(w));
    }
    let per_step: u64 = widths.iter().map(|&w| message(w)).sum();
    let largest = widths.iter().map(|&w| message(w)).max().expect("topics");
    let state = message(recording.topics[0].topic.fields.len());
    let chunk = hilc_runtime::record::RecorderConfig::default().chunk_size;
    // Every message ending at most chunk + largest bytes before the end of
    // the reported step is on disk; /state opens each step.
    let lost_at_most = (chunk + largest + state).div_ceil(per_step) - 1;
    assert!(
        lost_at_most < 700,
        "one chunk is about {lost_at_most} pendulum steps"
    );
    let last = rows - 1;
    assert!(
        last + lost_at_most >= reported,
        "the recording ends at step {last}, progress had reported step {reported}; at most {lost_at_most} steps (one chunk) may be lost"
    );
}

#[test]
fn progress_is_quiet_when_piped_unless_asked_for() {
    // `auto` (the default) shows progress only on a terminal: piped, a run
    // of more than a second prints nothing on stderr.
    let dir = temp_dir("progress");
    let started = std::time::Instant::now();
    let child = spawn_long_run(&dir, None, &["--progress", "auto"]);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let output = child.wait_with_output().expect("hilc run ends");
    assert!(started.elapsed().as_secs_f64() > 1.5);
    assert!(output.status.success());
    assert!(String::from_utf8_lossy(&output.stdout).contains("interrupted after"));
    assert_eq!(
        String::from_utf8_lossy(&output.stderr),
        "",
        "piped stderr stays empty"
    );

    // `always` shows it piped too, one line each, and at the end the
    // whole run: simulated time, steps and steps/s.
    let out = hilc(&["run", &model("pendulum.hil"), "--progress", "always"]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err
        .lines()
        .last()
        .unwrap_or_else(|| panic!("no progress line: {err:?}"));
    let (t, steps, rate) =
        progress_line(last).unwrap_or_else(|| panic!("not a progress line: {last}"));
    assert!(
        last.starts_with("t = 10.000 s of 10.000 s, 10000 steps, "),
        "{last}"
    );
    assert_eq!((t, steps), (10.0, 10_000));
    assert!(rate > 0.0);

    let out = hilc(&["run", &model("pendulum.hil"), "--progress", "never"]);
    assert!(out.status.success() && out.stderr.is_empty());
    let out = hilc(&["run", &model("pendulum.hil"), "--progress", "sometimes"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("always"));
}

#[test]
fn ctrl_c_ends_a_run_with_a_complete_recording() {
    interrupt_ends_a_run_with_a_complete_recording("-INT");
}

#[test]
fn sigterm_ends_a_run_as_ctrl_c_does() {
    interrupt_ends_a_run_with_a_complete_recording("-TERM");
}

fn interrupt_ends_a_run_with_a_complete_recording(signal: &str) {
    let dir = temp_dir(&format!("interrupt{signal}"));
    let out = dir.join("interrupted.mcap");
    let child = start_long_run(&dir, &out, 300_000);
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let output = child.wait_with_output().expect("hilc run ends");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("interrupted after"), "{text}");
    let recording = hilc_runtime::record::read_recording(&out).expect("reads");
    assert!(recording.complete, "Ctrl-C closes the recording");
    let rows = check_rows(&recording);
    let last = recording.events.last().expect("a stop event");
    assert_eq!(last.text, "interrupted");
    assert_eq!(
        last.time_ns,
        (rows as u64 - 1) * 1_000_000,
        "the stop event is at the last recorded step"
    );
}

/// `models/fourbar.hil` with `extra` added to the model block, written next
/// to the motion files of a test.
fn fourbar_with(dir: &Path, extra: &str) -> String {
    let text = std::fs::read_to_string(models().join("fourbar.hil")).expect("fourbar.hil");
    let end = text.rfind('}').expect("closing brace");
    let path = dir.join("fourbar_inverse.hil");
    std::fs::write(&path, format!("{}{extra}\n}}\n", &text[..end])).expect("write model");
    path.to_string_lossy().into_owned()
}

/// A CSV motion of the crank alone, 60° → 70° over 1 s.
fn crank_motion(dir: &Path) {
    let mut csv = String::from("time,crank_deg\n");
    for k in 0..=20 {
        let t = f64::from(k) * 0.05;
        csv += &format!("{t},{}\n", 60.0 + 10.0 * t);
    }
    std::fs::write(dir.join("crank.csv"), csv).expect("write motion");
}

#[test]
fn an_inverse_scenario_runs_and_records_the_static_optimisation() {
    let dir = temp_dir("inverse");
    let mcap = dir.join("walk.mcap");
    let out = hilc(&[
        "run",
        &model("thr_hip.hil"),
        "--scenario",
        "walk_single_support",
        "--out",
        &mcap.to_string_lossy(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("completed after 401 steps"), "{text}");
    assert!(text.contains("401 steps solved, 0 with reserves"), "{text}");
    let csv = dir.join("csv");
    let out = hilc(&[
        "export",
        &mcap.to_string_lossy(),
        "--csv",
        &csv.to_string_lossy(),
    ]);
    assert!(out.status.success());
    let activations =
        std::fs::read_to_string(csv.join("activations.csv")).expect("activations.csv");
    let header = activations.lines().next().expect("header");
    assert_eq!(header.split(',').count(), 1 + 49, "{header}");
    assert!(header.contains("glut_max1_r [1]"));
    for line in activations.lines().skip(1) {
        for cell in line.split(',').skip(1) {
            let a: f64 = cell.parse().expect("number");
            assert!((0.0..=1.0).contains(&a), "activation {a}");
        }
    }
    for file in [
        "muscle_forces.csv",
        "reactions.csv",
        "net_torques.csv",
        "reserves.csv",
        "loops.csv",
        "status.csv",
        "outputs.csv",
    ] {
        assert_eq!(
            std::fs::read_to_string(csv.join(file))
                .expect(file)
                .lines()
                .count(),
            1 + 401,
            "{file}"
        );
    }
}

#[test]
fn a_motion_that_breaks_a_loop_is_refused_with_the_worst_time_and_constraint() {
    let dir = temp_dir("loop-violation");
    crank_motion(&dir);
    let file = fourbar_with(
        &dir,
        "  motion crank_only \"crank.csv\" { crank_angle = crank_deg deg; }\n  scenario turn { inverse motion crank_only; step 10 ms; }",
    );
    let out = hilc(&["run", &file, "--scenario", "turn"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("motion `crank_only` violates `hold translate"),
        "{err}"
    );
    assert!(err.contains("of loop `pin`"), "{err}");
    // The crank moves away from the closed pose steadily: worst at the end.
    assert!(err.contains("at t = 1.0000 s"), "{err}");
    assert!(err.contains("fourbar_inverse.hil:"), "{err}");
}

#[test]
fn motion_file_mistakes_are_located_diagnostics() {
    let dir = temp_dir("motion-errors");
    crank_motion(&dir);
    // A column the file does not have: located in the model, with a suggestion.
    let file = fourbar_with(
        &dir,
        "  motion m \"crank.csv\" { crank_angle = crank_dge deg; }\n  scenario turn { inverse motion m; step 10 ms; }",
    );
    let out = hilc(&["run", &file, "--scenario", "turn"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("found `crank_dge`") && err.contains("did you mean `crank_deg`?"),
        "{err}"
    );
    assert!(err.contains("fourbar_inverse.hil:"), "{err}");
    // A cell that is not a number: located in the motion file itself.
    std::fs::write(
        dir.join("crank.csv"),
        "time,crank_deg\n0,60\n0.05,6O.5\n0.1,61\n0.15,61.5\n",
    )
    .expect("write");
    let file = fourbar_with(
        &dir,
        "  motion m \"crank.csv\" { crank_angle = crank_deg deg; }\n  scenario turn { inverse motion m; step 10 ms; }",
    );
    let out = hilc(&["run", &file, "--scenario", "turn"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("crank.csv:3:6"), "{err}");
    assert!(err.contains("6O.5"), "{err}");
    // A missing file.
    std::fs::remove_file(dir.join("crank.csv")).expect("remove");
    let out = hilc(&["run", &file, "--scenario", "turn"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot read the motion file"), "{err}");
}
