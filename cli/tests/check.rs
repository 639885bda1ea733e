//! `hilc check` accepts exactly what `hilc eval` and `hilc run` can compile,
//! and every model error — found by the checker or, as a safety net, by the
//! compiler — reaches the user as a located diagnostic (`file:line:col`, the
//! span underlined, a hint) with exit status 1.

use hilc_compiler::{CompileError, CompileOptions};
use hilc_driver::{LoadedModel, compile_diagnostic, compile_model};
use hilc_lang::diag::{codes, render_all};
use hilc_lang::model::{BinOp, Ex, Ty};
use hilc_lang::units::Dim;
use hilc_lang::{CheckOptions, Span, check_text};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hilc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .output()
        .expect("the hilc binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-check-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A muscle-driven pendulum; `OUTPUT` is replaced by the outputs under test.
const MODEL: &str = "model m {
  gravity [0, -9.81, 0] m/s^2;
  body femur { mass 8 kg; com [0, -0.2, 0] m; inertia diag(0.1, 0.02, 0.1) kg*m^2; }
  joint hip: ground -> femur { rotate z free hip_flex; }
  muscle iliacus { path ground [0.01, 0.1, 0.02] m, femur [0.01, -0.05, 0.02] m; max_force 400 N; }
  OUTPUT
}
";

fn write(dir: &Path, name: &str, text: &str) -> String {
    let file = dir.join(name);
    std::fs::write(&file, text).expect("write the model");
    file.to_string_lossy().into_owned()
}

#[test]
fn a_runtime_quantity_inside_an_output_is_located_by_check_and_eval() {
    let dir = temp_dir("runtime-query");
    let file = write(
        &dir,
        "doubled.hil",
        &MODEL.replace(
            "OUTPUT",
            "output a = activation(iliacus);\n  output doubled = 2 * activation(iliacus);",
        ),
    );
    for command in ["check", "eval", "compile"] {
        let out = hilc(&[command, &file]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hilc {command}: {err}");
        assert!(err.contains("error[E0104]: expected `activation(iliacus)` as a whole output, found it inside an expression"), "{command}: {err}");
        assert!(err.contains("doubled.hil:7:24"), "{command}: {err}");
        assert!(
            err.contains("|                        ^^^^^^^^^^^^^^^^^^^ filled in by the runtime"),
            "{command}: {err}"
        );
        assert!(
            err.contains("hint: a muscle's force and activation come from static optimisation"),
            "{command}: {err}"
        );
        assert!(
            err.contains("`output NAME = activation(iliacus);`"),
            "{command}: {err}"
        );
        assert!(!err.contains("cannot compile"), "{command}: {err}");
        assert!(out.stdout.is_empty(), "{command}");
    }
}

#[test]
fn what_check_accepts_eval_compiles() {
    let dir = temp_dir("accepted");
    let file = write(
        &dir,
        "alone.hil",
        &MODEL.replace("OUTPUT", "output a = activation(iliacus);\n  output hip = reaction(hip) in femur;\n  output load = norm(reaction(ground)) + length(iliacus) * 1 N/m;"),
    );
    let out = hilc(&["check", &file]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("{file}: ok (1 bodies, 1 free coordinates, 0 scenarios)")
    );
    let out = hilc(&["eval", &file]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("eval prints JSON");
    // The runtime fills `a` and `hip`; the compiled `load` has a value.
    assert!(json["outputs"]["a"].is_null(), "{}", json["outputs"]);
    assert!(
        json["outputs"]["load"]
            .as_f64()
            .is_some_and(|x| x.is_finite() && x > 0.0),
        "{}",
        json["outputs"]
    );
}

#[test]
fn an_unsorted_table_is_located_by_check_and_eval() {
    let dir = temp_dir("table");
    std::fs::write(dir.join("path.csv"), "flex,y\n0,0\n30,-10\n20,-12\n").expect("write the table");
    let file = write(
        &dir,
        "knee.hil",
        "model knee {\n  table pf \"path.csv\" { flex: deg; y: mm; }\n  body patella { mass 0.05 kg; inertia diag(0, 0, 0) kg*m^2; }\n  joint pf_joint: ground -> patella {\n    driven q = 45 deg * (1 - cos(pi * t / 8 s));\n    translate y by spline(pf.y, q);\n  }\n}\n",
    );
    for command in ["check", "eval"] {
        let out = hilc(&[command, &file]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hilc {command}: {err}");
        assert!(
            err.contains("path.csv` line 4: expected `flex` to increase, found 20 after 30"),
            "{command}: {err}"
        );
        assert!(err.contains("knee.hil:2:12"), "{command}: {err}");
        assert!(
            err.contains("^^^^^^^^^^ in this table file"),
            "{command}: {err}"
        );
        assert!(
            err.contains("hint: the first column is the abscissa"),
            "{command}: {err}"
        );
    }
}

/// A run too long for its step (a step mistyped by orders of magnitude)
/// is refused at the scenario's duration, with the range code, by `check`
/// as by `run`.
#[test]
fn a_scenario_of_too_many_steps_is_located_by_check_and_run() {
    let dir = temp_dir("steps");
    let file = write(
        &dir,
        "pendulum.hil",
        "model p {\n  body bob { mass 1 kg; com [0, -1, 0] m; inertia diag(0.1, 0.1, 0.1) kg*m^2; }\n  joint pivot: ground -> bob { rotate z free theta = 30 deg; }\n  scenario swing { forward for 1e7 s; step 1 ms; }\n}\n",
    );
    for command in ["check", "run"] {
        let out = hilc(&[command, &file, "--no-record"][..if command == "run" { 3 } else { 2 }]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hilc {command}: {err}");
        assert!(err.contains("error[E0207]"), "{command}: {err}");
        assert!(
            err.contains("scenario `swing` would take 1.000e10 steps; at most 1e8"),
            "{command}: {err}"
        );
        assert!(err.contains("pendulum.hil:4:32"), "{command}: {err}");
        assert!(
            err.contains("hint: a longer step or a shorter duration"),
            "{command}: {err}"
        );
    }
}

/// A checked model and its sources, as `hilc` loads them.
fn loaded(text: &str) -> LoadedModel {
    let (sources, out) = check_text("m.hil", text, &CheckOptions::default());
    let model = out
        .model
        .unwrap_or_else(|| panic!("the test model checks: {:#?}", out.diagnostics));
    LoadedModel {
        sources,
        model,
        diagnostics: Vec::new(),
    }
}

// The checker refuses what the compiler cannot compile, so the compiler's
// errors are reached by changing a checked model the way a checker bug
// would; they must still come out located.

#[test]
fn an_unsupported_output_from_the_compiler_is_a_located_diagnostic() {
    let mut l = loaded(&MODEL.replace("OUTPUT", "output doubled = activation(iliacus);"));
    let q = l.model.outputs[0].expr;
    let span = l.model.exprs.span(q);
    let two = l
        .model
        .exprs
        .push(Ex::Num(2.0), Ty::scalar(Dim::NONE), span);
    l.model.outputs[0].expr =
        l.model
            .exprs
            .push(Ex::Bin(BinOp::Mul, two, q), Ty::scalar(Dim::NONE), span);
    let failure =
        compile_model(&l, &CompileOptions::default()).expect_err("the compiler refuses the output");
    assert_eq!(failure.status, 1);
    let text = failure.message;
    assert!(text.starts_with("error[E0501]: not supported by the compiler yet: `force`/`activation` of muscle `iliacus` inside an expression"), "{text}");
    assert!(text.contains(" --> m.hil:6:3\n"), "{text}");
    assert!(
        text.contains("  |   ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ not supported"),
        "{text}"
    );
    assert!(
        text.contains("= hint: the runtime fills an output that is exactly `force(MUSCLE)`"),
        "{text}"
    );
}

#[test]
fn a_table_the_splines_cannot_use_is_a_located_diagnostic() {
    let dir = temp_dir("spline");
    std::fs::write(dir.join("path.csv"), "flex,y\n0,0\n30,-10\n60,-12\n").expect("write the table");
    let text = "model knee {\n  table pf \"PATH\" { flex: deg; y: mm; }\n  body patella { mass 0.05 kg; inertia diag(0, 0, 0) kg*m^2; }\n  joint pf_joint: ground -> patella {\n    driven q = 45 deg * (1 - cos(pi * t / 8 s));\n    translate y by spline(pf.y, q);\n  }\n}\n"
        .replace("PATH", &dir.join("path.csv").to_string_lossy());
    let mut sources = hilc_lang::SourceMap::new();
    let root = sources.add("knee.hil", text);
    let out = hilc_lang::check(
        &mut sources,
        root,
        &mut hilc_driver::FsLoader,
        &CheckOptions::default(),
    );
    let mut l = LoadedModel {
        sources,
        model: out.model.expect("the knee checks"),
        diagnostics: Vec::new(),
    };
    l.model.tables[0].columns[0].values[2] = 0.0;
    let failure =
        compile_model(&l, &CompileOptions::default()).expect_err("the compiler refuses the table");
    assert_eq!(failure.status, 1);
    let text = failure.message;
    assert!(text.starts_with("error[E0308]: expected the first column of table `pf` to increase, found row 3 not above row 2"), "{text}");
    assert!(text.contains(" --> knee.hil:6:20\n"), "{text}");
    assert!(
        text.contains("|                    ^^^^^^^^^^^^^^^ interpolates column `y`"),
        "{text}"
    );
    assert!(text.contains("--- the table\n"), "{text}");
    assert!(
        text.contains(
            "= hint: the first column is the abscissa of the splines; sort the rows by it"
        ),
        "{text}"
    );
}

#[test]
fn compile_errors_without_a_place_in_the_model_stay_plain() {
    let l = loaded(&MODEL.replace("OUTPUT", ""));
    let nowhere = CompileError::Malformed {
        what: "x".into(),
        span: Span::default(),
    };
    assert!(compile_diagnostic(&l.model, &l.sources, &nowhere).is_none());
    let outside = CompileError::Malformed {
        what: "x".into(),
        span: Span::new(l.model.span.file, 0, 1 << 20),
    };
    assert!(compile_diagnostic(&l.model, &l.sources, &outside).is_none());
    let inside = CompileError::Malformed {
        what: "body 7 does not exist".into(),
        span: l.model.span,
    };
    let d = compile_diagnostic(&l.model, &l.sources, &inside).expect("a located diagnostic");
    assert_eq!(d.code, codes::INTERNAL);
    let text = render_all(&[d], &l.sources);
    assert!(
        text.contains("internal error: the checked model is inconsistent: body 7 does not exist"),
        "{text}"
    );
    assert!(text.contains(" --> m.hil:1:1\n"), "{text}");
    assert!(text.contains("hint: this is a bug in hilc"), "{text}");
}

/// Runs `hilc` on a thread of its own so that a command that would hang
/// (reading a FIFO, `/dev/zero`) fails the test instead of stalling it.
fn hilc_within(args: &[&str], seconds: u64) -> Output {
    let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the hilc binary runs");
    let started = std::time::Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if started.elapsed().as_secs() >= seconds {
            let _ = child.kill();
            panic!("`hilc {}` did not finish in {seconds} s", args.join(" "));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn files_that_are_not_regular_files_are_refused_at_once() {
    let out = hilc_within(&["check", "/dev/zero"], 20);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cannot read `/dev/zero`: it is not a regular file"),
        "{err}"
    );

    let dir = temp_dir("irregular");
    let fifo = dir.join("pipe.hil");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    std::fs::create_dir(dir.join("folder.hil")).expect("a directory");
    std::fs::write(dir.join("latin1.hil"), b"param x = 1 m; // caf\xe9\n").expect("write");
    for (import, why) in [
        ("/dev/zero", "it is not a regular file"),
        ("pipe.hil", "it is not a regular file"),
        ("folder.hil", "it is a directory"),
        ("latin1.hil", "it is not UTF-8 text"),
    ] {
        let file = write(
            &dir,
            "importer.hil",
            &MODEL
                .replace("model m {", &format!("import \"{import}\";\nmodel m {{"))
                .replace("OUTPUT", ""),
        );
        let out = hilc_within(&["check", &file], 20);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{import}: {err}");
        assert!(
            err.contains(&"cannot read `".to_string()) && err.contains(why),
            "{import}: {err}"
        );
        assert!(!err.contains("cannot find"), "{import}: {err}");
        assert!(err.contains("importer.hil:1:8"), "{import}: {err}");
        // The same reason as when that file is given as the model.
        if import != "/dev/zero" {
            let direct = hilc_within(&["check", &dir.join(import).to_string_lossy()], 20);
            assert!(
                String::from_utf8_lossy(&direct.stderr).contains(why),
                "{import}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_reads_every_file_a_scenario_names_and_binds_its_rig() {
    let dir = temp_dir("scenario-files");
    let inverse = MODEL.replace(
        "OUTPUT",
        "motion walk \"walk.mot\" { hip_flex = hip_flexion_r deg; }\n  scenario gait { inverse motion walk; step 1 ms; }",
    );
    let file = write(&dir, "gait.hil", &inverse);
    let out = hilc(&["check", &file]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "a missing motion file: {err}");
    assert!(err.contains("cannot read the motion file"), "{err}");
    assert!(err.contains("gait.hil:"), "located in the model: {err}");

    // With the file there, `check` maps its columns as `run` does.
    std::fs::write(
        dir.join("walk.mot"),
        "walk\nversion=1\nnRows=5\nnColumns=2\ninDegrees=yes\nendheader\ntime\thip_flexion_r\n0\t1\n0.01\t2\n0.02\t3\n0.03\t4\n0.04\t5\n",
    )
    .expect("write");
    let out = hilc(&["check", &file]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let misspelt = write(
        &dir,
        "gait2.hil",
        &inverse.replace("= hip_flexion_r deg", "= hip_flexon_r deg"),
    );
    let out = hilc(&["check", &misspelt]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("did you mean `hip_flexion_r`?"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bare_number_for_an_angle_parameter_is_refused_with_its_unit_proposed() {
    let thr = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/thr_hip.hil");
    let thr = thr.to_string_lossy();
    for (set, hint) in [
        ("ccd=135", "did you mean `--set ccd=135 deg`?"),
        (
            "cup_inclination=50",
            "did you mean `--set cup_inclination=50 deg`?",
        ),
    ] {
        let out = hilc(&["check", &thr, "--set", set]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "--set {set}: {err}");
        assert!(
            err.contains("expected an angle, found a number without a unit") && err.contains(hint),
            "--set {set}: {err}"
        );
    }
    for set in ["ccd=135deg", "cup_inclination=0.8 rad"] {
        let out = hilc(&["check", &thr, "--set", set]);
        assert!(
            out.status.success(),
            "--set {set}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_file_saved_with_a_byte_order_mark_checks() {
    let dir = temp_dir("bom");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pendulum.hil"),
    )
    .expect("model");
    let file = write(&dir, "pendulum.hil", &format!("\u{feff}{text}"));
    let out = hilc(&["check", &file]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn calls_that_double_eighty_deep_check_and_compile_in_moments() {
    // f79(θ) = f78(θ) + f78(θ) = … : 2^79 paths through 80 functions.
    let mut text = String::from("fn f0(x: 1) -> 1 { sin(x) }\n");
    for i in 1..80 {
        text.push_str(&format!(
            "fn f{i}(x: 1) -> 1 {{ f{}(x) + f{}(x) }}\n",
            i - 1,
            i - 1
        ));
    }
    text.push_str(&MODEL.replace(
        "OUTPUT",
        "param p = f79(0.5);\n  output a = f79(hip_flex) * 1 rad;",
    ));
    let dir = temp_dir("doubling-calls");
    let file = write(&dir, "chain.hil", &text);
    for command in ["check", "compile"] {
        let out = hilc_within_10_s(command, &file);
        assert!(
            out.status.success(),
            "hilc {command}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn calls_that_double_with_new_arguments_forty_deep_are_refused_in_moments() {
    // f39(θ) = f38(θ + 1) + f38(2θ) = … : 2^39 distinct calls, none shared.
    let mut text = String::from("fn f0(x: 1) -> 1 { sin(x) }\n");
    for i in 1..40 {
        let p = i - 1;
        text.push_str(&format!(
            "fn f{i}(x: 1) -> 1 {{ f{p}(x + 1) + f{p}(2 * x) }}\n"
        ));
    }
    text.push_str(&MODEL.replace("OUTPUT", "output a = f39(hip_flex) * 1 rad;"));
    let dir = temp_dir("doubling-new-arguments");
    let file = write(&dir, "chain.hil", &text);
    for command in ["check", "compile"] {
        let out = hilc_within_10_s(command, &file);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hilc {command}: {stderr}");
        assert!(
            stderr.starts_with(&format!("error[{}]", codes::EXPANSION)),
            "hilc {command}: {stderr}"
        );
    }
}

/// `hilc COMMAND FILE`, killed and failed if it takes longer than 10 s.
fn hilc_within_10_s(command: &str, file: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args([command, file])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the hilc binary runs");
    let start = std::time::Instant::now();
    while child.try_wait().expect("waits").is_none() {
        if start.elapsed() > std::time::Duration::from_secs(10) {
            let _ = child.kill();
            panic!("hilc {command} takes longer than 10 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}
