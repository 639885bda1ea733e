//! Diagnostic snapshots: what a user sees for each kind of mistake.
//!
//! Every `tests/diagnostics/NAME.hil` is checked and its rendered
//! diagnostics compared with `NAME.txt`. A case may begin with lines
//! `// --set PARAM=VALUE` to pass overrides. Imports and tables are read
//! from `tests/diagnostics/`. Set `HILC_BLESS=1` to rewrite the snapshots.

use hilc_lang::diag::render_all;
use hilc_lang::{CheckOptions, LoadError, Loader, SourceMap, check};
use std::path::{Path, PathBuf};

struct Dir(PathBuf);

impl Loader for Dir {
    fn load(&mut self, path: &str) -> Result<String, LoadError> {
        std::fs::read_to_string(self.0.join(path)).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => LoadError::NotFound,
            _ => LoadError::Unreadable(e.to_string()),
        })
    }
}

fn render(dir: &Path, name: &str, text: &str) -> String {
    let overrides = text
        .lines()
        .map_while(|l| l.strip_prefix("// --set "))
        .filter_map(|l| {
            l.split_once('=')
                .map(|(a, b)| (a.to_string(), b.to_string()))
        })
        .collect();
    let mut sources = SourceMap::new();
    let root = sources.add(name, text);
    let out = check(
        &mut sources,
        root,
        &mut Dir(dir.to_path_buf()),
        &CheckOptions { overrides },
    );
    assert_eq!(
        out.model.is_some(),
        !out.has_errors(),
        "{name}: a model comes back exactly when there is no error"
    );
    render_all(&out.diagnostics, &sources)
}

#[test]
fn diagnostics_match_snapshots() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/diagnostics");
    let bless = std::env::var("HILC_BLESS").is_ok_and(|v| v == "1");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/diagnostics exists")
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "hil")
                && !p
                    .file_stem()
                    .is_some_and(|s| s.to_string_lossy().starts_with("lib_"))
        })
        .collect();
    cases.sort();
    assert!(
        cases.len() >= 20,
        "expected at least 20 cases, found {}",
        cases.len()
    );
    let mut failures = Vec::new();
    for case in &cases {
        let name = case.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(case).unwrap();
        let got = render(&dir, &name, &text);
        assert!(
            got.contains("error"),
            "{name}: every case shows at least one error"
        );
        let snap = case.with_extension("txt");
        if bless {
            std::fs::write(&snap, &got).unwrap();
            continue;
        }
        let want = std::fs::read_to_string(&snap).unwrap_or_default();
        if got != want {
            let first = got
                .lines()
                .zip(want.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(got.lines().count().min(want.lines().count()));
            failures.push(format!(
                "{name}: differs from {} at line {}\n--- expected\n{want}\n--- found\n{got}",
                snap.file_name().unwrap().to_string_lossy(),
                first + 1
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{}\nrun with HILC_BLESS=1 to accept",
        failures.join("\n")
    );
}
