//! Reading a model from disk and checking it: the file-system side of the
//! language front end.

use crate::Failure;
use hilc_lang::check::{CheckOptions, Loader, check};
use hilc_lang::diag::render_all;
use hilc_lang::model::Model;
use hilc_lang::{Diagnostic, Severity, SourceMap};
use std::path::Path;

/// Largest file read as a model, library or table (a guard against reading
/// something that is not a model at all).
const MAX_FILE_BYTES: u64 = 64 << 20;

/// Reads files for imports and tables from disk.
#[derive(Default)]
pub struct FsLoader;

impl Loader for FsLoader {
    fn load(&mut self, path: &str) -> Result<String, String> {
        read_text(Path::new(path))
    }
}

fn read_text(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if meta.is_dir() {
        return Err("it is a directory".to_string());
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(format!("it is larger than {} MiB", MAX_FILE_BYTES >> 20));
    }
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    String::from_utf8(bytes).map_err(|_| "it is not UTF-8 text".to_string())
}

/// A checked model with the sources its diagnostics refer to.
pub struct LoadedModel {
    pub sources: SourceMap,
    pub model: Model,
    /// Warnings (a model with errors is never loaded).
    pub diagnostics: Vec<Diagnostic>,
}

impl LoadedModel {
    /// The warnings as a user sees them (empty if none).
    pub fn warnings_rendered(&self) -> String {
        if self.diagnostics.is_empty() { String::new() } else { render_all(&self.diagnostics, &self.sources) }
    }
}

/// Reads and checks the model in `path` with `--set` overrides. On errors
/// the diagnostics are printed to stderr and the failure has exit status 1.
pub fn load_model(path: &Path, overrides: &[(String, String)]) -> Result<LoadedModel, Failure> {
    let text = read_text(path).map_err(|e| Failure::usage(format!("error: cannot read `{}`: {e}", path.display())))?;
    let mut sources = SourceMap::new();
    let root = sources.add(path.to_string_lossy().into_owned(), text);
    let opts = CheckOptions { overrides: overrides.to_vec() };
    let out = check(&mut sources, root, &mut FsLoader, &opts);
    let has_errors = out.diagnostics.iter().any(|d| d.severity == Severity::Error);
    match out.model {
        Some(model) if !has_errors => Ok(LoadedModel { sources, model, diagnostics: out.diagnostics }),
        _ => {
            eprint!("{}", render_all(&out.diagnostics, &sources));
            Err(Failure::model_errors())
        }
    }
}
