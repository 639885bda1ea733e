//! Robustness: random token-level mutations of every model in `models/`
//! and of the language reference examples and diagnostic cases must never
//! make the checker panic. Every error points into a file it knows, at the
//! text it is about (not the empty span at the start of a file that a lost
//! location would give), and a model comes back exactly when there is no
//! error.
//!
//! Half the mutants get numbers scaled, so that many still check and the
//! assembly of the model (topology, physics, scenarios) is fuzzed too; the
//! others get structural edits (`hilc_tests::mutate`). Most cases pass no overrides; one in five
//! passes unusable ones (`body_mass=-1 kg`, `nope=1 +`).
//!
//! The default number of cases keeps the test to a few seconds; set
//! `HILC_FUZZ_CASES=N` for a longer run. The mutations
//! (`hilc_tests::mutate`) come from a fixed seed, so a failure is
//! reproducible; it prints the mutated text.

use hilc_lang::diag::render_all;
use hilc_lang::{CheckOptions, LoadError, Loader, SourceMap, check};
use hilc_tests::mutate::mutate;
use hilc_tests::rng::Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

struct Dir(PathBuf);

impl Loader for Dir {
    fn load(&mut self, path: &str) -> Result<String, LoadError> {
        let p = self.0.join(path);
        if p.is_file() {
            std::fs::read_to_string(p).map_err(|e| LoadError::Unreadable(e.to_string()))
        } else {
            Err(LoadError::NotFound)
        }
    }
}

fn inputs() -> Vec<(String, String, PathBuf)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for dir in [
        root.join("../models"),
        root.join("tests/examples"),
        root.join("tests/diagnostics"),
    ] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "hil"))
            .collect();
        paths.sort();
        for p in paths {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            out.push((name, std::fs::read_to_string(&p).unwrap(), dir.clone()));
        }
    }
    out
}

/// Overrides no model can take: an impossible mass and a broken expression.
fn bad_overrides() -> Vec<(String, String)> {
    vec![
        ("body_mass".into(), "-1 kg".into()),
        ("nope".into(), "1 +".into()),
    ]
}

/// Checks one text; `Ok(true)` if a model came back. An `Err` says which
/// guarantee broke (a panic, a misplaced span, a model despite errors).
fn check_one(
    name: &str,
    text: &str,
    dir: &Path,
    overrides: Vec<(String, String)>,
) -> Result<bool, String> {
    let opts = CheckOptions { overrides };
    let (sources, out) = catch_unwind(AssertUnwindSafe(|| {
        let mut sources = SourceMap::new();
        let root = sources.add(name, text);
        let out = check(&mut sources, root, &mut Dir(dir.to_path_buf()), &opts);
        (sources, out)
    }))
    .map_err(|_| "the checker panicked".to_string())?;
    if out.model.is_some() == out.has_errors() {
        return Err(format!(
            "a model came back: {}, errors: {}",
            out.model.is_some(),
            out.has_errors()
        ));
    }
    for d in &out.diagnostics {
        for (k, span) in std::iter::once(d.span)
            .chain(d.notes.iter().map(|(s, _)| *s))
            .enumerate()
        {
            if span.file.0 as usize >= sources.len() {
                return Err(format!("{}: span in unknown file", d.message));
            }
            let file = sources.file(span.file);
            let len = file.text.len() as u32;
            if !(span.lo <= span.hi && span.hi <= len) {
                return Err(format!(
                    "{}: span {}..{} outside `{}` ({len} bytes)",
                    d.message, span.lo, span.hi, file.name
                ));
            }
            // An empty primary span is a place in the text only at the end
            // ("found the end of the file"); anywhere else, and above all at
            // 0..0, it is a location that got lost.
            let rest = &file.text[(span.lo as usize).min(file.text.len())..];
            let at_end = rest
                .lines()
                .all(|l| l.trim().is_empty() || l.trim_start().starts_with("//"));
            if d.is_error() && k == 0 && span.is_empty() && !at_end {
                return Err(format!(
                    "{}: empty span at {}..{} of `{}`",
                    d.message, span.lo, span.hi, file.name
                ));
            }
        }
    }
    catch_unwind(AssertUnwindSafe(|| render_all(&out.diagnostics, &sources)))
        .map_err(|_| "rendering panicked".to_string())?;
    Ok(out.model.is_some())
}

#[test]
fn mutated_models_never_panic() {
    let cases: usize = std::env::var("HILC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1500);
    let inputs = inputs();
    assert!(!inputs.is_empty());
    // Mutants of inputs that check as they are (models and examples) count
    // towards the share that must still check.
    let valid: Vec<bool> = inputs
        .iter()
        .map(|(name, text, dir)| check_one(name, text, dir, Vec::new()) == Ok(true))
        .collect();
    let mut rng = Rng::new(0x9e37_79b9_7f4a_7c15);
    let (mut plain, mut models) = (0, 0);
    for k in 0..cases {
        let (name, text, dir) = &inputs[k % inputs.len()];
        let mutated = mutate(text, &mut rng);
        let overrides = if k % 5 == 4 {
            bad_overrides()
        } else {
            Vec::new()
        };
        let with_overrides = !overrides.is_empty();
        match check_one(name, &mutated, dir, overrides) {
            Ok(model) => {
                if !with_overrides && valid[k % inputs.len()] {
                    plain += 1;
                    models += usize::from(model);
                }
            }
            Err(why) => panic!(
                "case {k} ({name}{}): {why}\n--- input ---\n{mutated}",
                if with_overrides {
                    ", bad overrides"
                } else {
                    ""
                }
            ),
        }
    }
    eprintln!("{models} of {plain} mutants of valid inputs without overrides checked");
    // The path where a model is assembled and comes back is exercised.
    assert!(
        cases < 100 || models * 5 >= plain,
        "only {models} of {plain} mutants of valid inputs without overrides checked"
    );
}

#[test]
fn unmutated_inputs_check_cleanly_or_with_errors_only_in_bounds() {
    for (name, text, dir) in inputs() {
        for overrides in [Vec::new(), bad_overrides()] {
            let with_overrides = !overrides.is_empty();
            if let Err(why) = check_one(&name, &text, &dir, overrides) {
                panic!("{name}: {why}");
            }
            // The shipped models and the examples check without overrides.
            if !with_overrides && !dir.ends_with("diagnostics") {
                assert_eq!(
                    check_one(&name, &text, &dir, Vec::new()),
                    Ok(true),
                    "{name} checks"
                );
            }
        }
    }
}
