//! What the tests share: the data folder, an import into a fresh folder,
//! and loading and compiling what it wrote.

use hilc_compiler::{CompileOptions, CompiledModel};
use hilc_driver::{LoadedModel, compile_model, load_model};
use hilc_import::{ImportError, ImportOptions, Imported, Side, import};
use hilc_lang::SourceMap;
use hilc_lang::diag::render_all;
use std::path::{Path, PathBuf};

pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Options for importing `file` as model `stem`.
pub fn options(stem: &str, side: Option<Side>) -> ImportOptions {
    ImportOptions {
        side,
        tables_dir: format!("{stem}_tables"),
        model_name: stem.to_string(),
        source_name: format!("{stem}.osim"),
        ..ImportOptions::default()
    }
}

/// Imports `text` (named `name`); the rendered diagnostics on failure.
pub fn import_text(name: &str, text: &str, options: &ImportOptions) -> Result<Imported, String> {
    let mut sources = SourceMap::new();
    let file = sources.add(name, text);
    import(&sources, file, options).map_err(|e| match e {
        ImportError::Model(d) => render_all(&d, &sources),
        ImportError::Selection(s) => format!("selection: {s}"),
    })
}

/// Warnings rendered against the `.osim` text.
pub fn render_warnings(name: &str, text: &str, imported: &Imported) -> String {
    let mut sources = SourceMap::new();
    sources.add(name, text);
    render_all(&imported.warnings, &sources)
}

/// A new, empty folder for one test's files.
pub fn fresh_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-import-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    dir
}

/// Writes an import's model and tables into `dir`; the model's path.
pub fn write(dir: &Path, stem: &str, imported: &Imported) -> PathBuf {
    let hil = dir.join(format!("{stem}.hil"));
    for t in &imported.tables {
        let path = dir.join(&t.path);
        std::fs::create_dir_all(path.parent().expect("a folder")).expect("the tables folder");
        std::fs::write(&path, &t.text).expect("a table");
    }
    std::fs::write(&hil, &imported.hil).expect("the model");
    hil
}

/// Checks and compiles a written model, failing with what `hilc` would print.
pub fn load_and_compile(hil: &Path) -> (LoadedModel, CompiledModel) {
    let loaded = load_model(hil, &[]).unwrap_or_else(|f| panic!("{}", f.message));
    let compiled = compile_model(&loaded, &CompileOptions::default())
        .unwrap_or_else(|f| panic!("{}", f.message));
    (loaded, compiled)
}

/// Every diagnostic an import of `text` gives, errors and warnings alike.
pub struct Diagnosed {
    pub codes: Vec<&'static str>,
    pub rendered: String,
}

pub fn import_diagnostics(name: &str, text: &str) -> Diagnosed {
    let mut sources = SourceMap::new();
    let file = sources.add(name, text);
    let diagnostics = match import(&sources, file, &options("example", None)) {
        Ok(i) => i.warnings,
        Err(ImportError::Model(d)) => d,
        Err(ImportError::Selection(s)) => {
            return Diagnosed {
                codes: Vec::new(),
                rendered: format!("selection: {s}"),
            };
        }
    };
    Diagnosed {
        codes: diagnostics.iter().map(|d| d.code).collect(),
        rendered: render_all(&diagnostics, &sources),
    }
}
