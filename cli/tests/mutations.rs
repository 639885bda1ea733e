//! "Never a crash", through the whole binary: random token-level mutations
//! of every shipped model (`models/*.hil`, with `models/data/` copied
//! alongside so tables and motions resolve) are run through `hilc check`
//! and `hilc eval`, which checks, compiles to native code and evaluates.
//!
//! Every run must exit 0 or 1 — never 101 (a panic), never a signal — and
//! an exit 1 must explain itself with located diagnostics
//! (`file:line:col` and an underline), never a bare message. `check` and
//! `eval` must agree: a model `check` accepts is one `eval` can compile and
//! evaluate.
//!
//! The front end's own mutation test (`lang/tests/mutations.rs`) covers far
//! more cases in-process; this one is sized to finish within about a minute
//! on two cores. `HILC_FUZZ_CASES=N` runs N/10 cases here (and N there).
//! The generator is a fixed-seed xorshift: a failure names its case and
//! prints the mutated text.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DEFAULT_CASES: usize = 360;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn hilc(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the hilc binary runs")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("create the data directory");
    for entry in std::fs::read_dir(from).expect("read models/data") {
        let path = entry.expect("entry").path();
        let target = to.join(path.file_name().expect("a file name"));
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).expect("copy a data file");
        }
    }
}

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

/// Splits text into tokens, keeping whitespace and comments as tokens so
/// that joining them gives the text back.
fn tokens(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let word = |c: char, next: Option<&char>| {
        c.is_alphanumeric() || c == '_' || c == '.' && next.is_some_and(|d| d.is_ascii_digit())
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let start = i;
        if chars[i].is_whitespace() {
            while i < chars.len() && chars[i].is_whitespace() {
                i += 1;
            }
        } else if chars[i] == '/' && chars.get(i + 1) == Some(&'/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if word(chars[i], chars.get(i + 1)) {
            while i < chars.len() && word(chars[i], chars.get(i + 1)) {
                i += 1;
            }
        } else {
            i += 1;
        }
        out.push(chars[start..i].iter().collect());
    }
    out
}

const NUMBERS: &[&str] = &[
    "0", "-1", "2", "0.5", "1e-9", "1e308", "1e400", "-0", "64", "nan",
];
const UNITS: &[&str] = &["m", "mm", "kg", "s", "deg", "rad", "N", "Nm", "Hz", "m/s^2"];
const PUNCT: &[&str] = &[
    "", "[", "]", "(", ")", ";", "{", "}", ",", "^", "*", "-", "/", "->",
];

const FACTORS: &[f64] = &[2.0, 0.5, 10.0, 0.1, -1.0, 0.0, 1e6, 1e-6];

/// Half the mutants get one or two numbers scaled: they mostly stay valid,
/// so that compilation and evaluation see unusual values and not only the
/// checker broken text. The other half get one to three structural edits
/// (tokens deleted, doubled, swapped or replaced).
fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut toks = tokens(text);
    let sig: Vec<usize> = toks
        .iter()
        .enumerate()
        .filter(|(_, t)| !t.trim().is_empty() && !t.starts_with("//"))
        .map(|(i, _)| i)
        .collect();
    let numbers: Vec<usize> = sig
        .iter()
        .copied()
        .filter(|&i| toks[i].parse::<f64>().is_ok())
        .collect();
    let idents: Vec<String> = sig
        .iter()
        .map(|&i| toks[i].clone())
        .filter(|t| t.starts_with(|c: char| c.is_alphabetic() || c == '_'))
        .collect();
    if sig.is_empty() {
        return text.to_string();
    }
    if !numbers.is_empty() && rng.below(2) == 0 {
        for _ in 0..1 + rng.below(2) {
            let n = numbers[rng.below(numbers.len())];
            let v: f64 = toks[n].parse().unwrap_or(1.0);
            toks[n] = format!("{}", v * FACTORS[rng.below(FACTORS.len())]);
        }
        return toks.concat();
    }
    for _ in 0..1 + rng.below(3) {
        let i = sig[rng.below(sig.len())];
        match rng.below(8) {
            0 if !numbers.is_empty() => {
                let n = numbers[rng.below(numbers.len())];
                toks[n] = NUMBERS[rng.below(NUMBERS.len())].to_string();
            }
            1 => toks[i].clear(),
            2 => {
                let t = toks[i].clone();
                toks[i].push(' ');
                toks[i].push_str(&t);
            }
            3 => {
                let j = sig[rng.below(sig.len())];
                toks.swap(i, j);
            }
            4 if !idents.is_empty() => toks[i] = idents[rng.below(idents.len())].clone(),
            5 => toks[i] = UNITS[rng.below(UNITS.len())].to_string(),
            _ => toks[i] = PUNCT[rng.below(PUNCT.len())].to_string(),
        }
    }
    toks.concat()
}

/// Why `stderr` of an exit 1 is not a set of located diagnostics, if it is
/// not: every error has a `--> file:line:col` line right after its header,
/// and something is underlined.
fn unlocated(stderr: &str) -> Option<String> {
    let lines: Vec<&str> = stderr.lines().collect();
    let mut errors = 0;
    for (k, line) in lines.iter().enumerate() {
        if !line.starts_with("error") {
            continue;
        }
        errors += 1;
        if !line.starts_with("error[E") {
            return Some(format!("an error without a code: {line}"));
        }
        let location = lines
            .get(k + 1)
            .and_then(|l| l.trim_start().strip_prefix("--> "));
        let located = location.is_some_and(|at| {
            let mut parts = at.rsplitn(3, ':');
            let col = parts
                .next()
                .is_some_and(|c| c.parse::<usize>().is_ok_and(|c| c > 0));
            let line = parts
                .next()
                .is_some_and(|l| l.parse::<usize>().is_ok_and(|l| l > 0));
            col && line && parts.next().is_some_and(|f| !f.is_empty())
        });
        if !located {
            return Some(format!("no `--> file:line:col` after: {line}"));
        }
    }
    if errors == 0 {
        return Some("exit 1 without an error".to_string());
    }
    let underlined = lines.iter().any(|l| {
        l.split_once(" | ").is_some_and(|(gutter, rest)| {
            gutter.trim().is_empty() && rest.trim_start().starts_with('^')
        })
    });
    if !underlined {
        Some("nothing is underlined".to_string())
    } else {
        None
    }
}

#[test]
fn the_located_check_rejects_bare_messages() {
    let located = "error[E0201]: expected mass, found dimensionless\n --> m.hil:2:17\n  |\n2 |   mass 1;\n  |        ^ expected mass\n\n1 error\n";
    assert_eq!(unlocated(located), None);
    assert!(unlocated("error: cannot compile `m.hil`: not supported").is_some());
    assert!(unlocated("error[E0501]: x\n  |\n").is_some());
    assert!(unlocated(&located.replace('^', "")).is_some());
    assert!(unlocated("").is_some());
}

#[test]
fn mutated_models_never_crash_the_binary() {
    let cases: usize = std::env::var("HILC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .map_or(DEFAULT_CASES, |n: usize| n / 10);
    let dir = std::env::temp_dir().join(format!("hilc-mutations-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy_dir(&models().join("data"), &dir.join("data"));
    let mut inputs: Vec<(String, String)> = std::fs::read_dir(models())
        .expect("models/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "hil"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).expect("read a model"),
            )
        })
        .collect();
    inputs.sort();
    assert!(
        inputs.len() >= 9,
        "expected every shipped model, found {}",
        inputs.len()
    );
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut accepted, mut rejected) = (vec![0usize; inputs.len()], 0);
    for case in 0..cases {
        let m = case % inputs.len();
        let (name, text) = &inputs[m];
        let mutant = mutate(text, &mut rng);
        let file = format!("mutant_{name}");
        std::fs::write(dir.join(&file), &mutant).expect("write the mutant");
        let mut status = Vec::new();
        for command in ["check", "eval"] {
            let out = hilc(&dir, &[command, &file]);
            let stderr = String::from_utf8_lossy(&out.stderr);
            let fail = |why: &str| -> ! {
                panic!(
                    "case {case} ({name}), `hilc {command}`: {why}\n{stderr}\n--- input ---\n{mutant}"
                )
            };
            match out.status.code() {
                Some(0) => {}
                Some(1) => {
                    if let Some(why) = unlocated(&stderr) {
                        fail(&format!("an unlocated error ({why})"));
                    }
                }
                other => fail(&format!("exit {other:?}")),
            }
            status.push(out.status.code());
        }
        // `check` prepares every scenario as `run` would; `eval` only
        // compiles: what `check` accepts, `eval` must accept too.
        assert!(
            status[0] != Some(0) || status[1] == Some(0),
            "case {case} ({name}): `hilc check` accepts what `hilc eval` refuses (exit {:?} vs {:?})\n--- input ---\n{mutant}",
            status[0],
            status[1]
        );
        if status[0] == Some(0) {
            accepted[m] += 1;
        } else {
            rejected += 1;
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "accepted per model: {:?}",
        inputs
            .iter()
            .map(|(n, _)| n.as_str())
            .zip(&accepted)
            .collect::<Vec<_>>()
    );
    let total: usize = accepted.iter().sum();
    assert!(
        total + rejected == cases && rejected > 0,
        "{total} accepted, {rejected} rejected"
    );
    // Valid mutants reach the compiler and the evaluation of each model.
    if cases >= 10 * inputs.len() {
        for ((name, _), n) in inputs.iter().zip(&accepted) {
            assert!(
                *n > 0,
                "no mutant of {name} was accepted, so none was compiled and evaluated"
            );
        }
    }
}
