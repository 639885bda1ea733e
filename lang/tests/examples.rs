//! Every whole-model example of the language reference (copied into
//! `tests/examples/`, with the minimum around fragments) checks without a
//! diagnostic.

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

#[test]
fn language_reference_examples_check() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/examples");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let path = e.path();
        if path.extension().is_none_or(|x| x != "hil") {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let mut sources = SourceMap::new();
        let root = sources.add(name.clone(), std::fs::read_to_string(&path).unwrap());
        let out = check(
            &mut sources,
            root,
            &mut Dir(dir.clone()),
            &CheckOptions::default(),
        );
        assert!(
            out.diagnostics.is_empty() && out.model.is_some(),
            "{name}:\n{}",
            render_all(&out.diagnostics, &sources)
        );
        n += 1;
    }
    assert!(n >= 6, "found {n} examples");
}
