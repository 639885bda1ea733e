//! The examples of the language reference (`docs/language.md`) and of the
//! diagnostic catalogue (`docs/diagnostics.md`), checked where they are
//! written: the documents are the one copy.
//!
//! A fenced block's info string says what it is (the scheme is stated at
//! the top of `docs/language.md`):
//! - `hil` — a whole file; it checks without any diagnostic;
//! - `hil items` — model items, checked inside `model example { … }` after
//!   the document's `hil base` blocks, with the standard library imported;
//! - `hil base` — items every `hil items` block of the document extends;
//! - `broken CODE` — every diagnostic it gives has that code (at least one);
//! - `fixed` — it checks without any diagnostic (the repaired example);
//! - `set=NAME=VALUE` — a `--set` override for the check;
//! - `file=PATH` (any language) — not an example: a file the examples of
//!   the document can import or read as a table.
//!
//! And every code of the catalogue in `src/diag.rs` has its section with a
//! broken and a fixed example: in `docs/diagnostics.md`, or for the
//! import's codes (E06xx, `.osim` examples) in `docs/import.md`.

use hilc_lang::diag::{Diagnostic, render_all};
use hilc_lang::{CheckOptions, LoadError, Loader, SourceMap, check};
use std::collections::HashMap;
use std::path::Path;

/// One fenced block.
struct Block {
    /// The line of the opening fence (1-based), for messages.
    line: usize,
    lang: String,
    attrs: Vec<String>,
    text: String,
}

impl Block {
    fn has(&self, word: &str) -> bool {
        self.attrs.iter().any(|a| a == word)
    }

    /// The value of `key=VALUE` attributes.
    fn values<'a>(&'a self, key: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.attrs
            .iter()
            .filter_map(move |a| a.strip_prefix(key)?.strip_prefix('='))
    }

    /// The code a `broken CODE` block must give.
    fn broken(&self) -> Option<&str> {
        let i = self.attrs.iter().position(|a| a == "broken")?;
        self.attrs.get(i + 1).map(String::as_str)
    }

    fn is_example(&self) -> bool {
        self.lang == "hil" && self.values("file").next().is_none()
    }
}

/// The fenced blocks of a markdown text, in order.
fn blocks(markdown: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in markdown.lines().enumerate() {
        let fence = line.trim_start().strip_prefix("```");
        match (&mut open, fence) {
            (None, Some(info)) => {
                let mut words = info.split_whitespace().map(String::from);
                open = Some(Block {
                    line: i + 1,
                    lang: words.next().unwrap_or_default(),
                    attrs: words.collect(),
                    text: String::new(),
                });
            }
            (Some(_), Some(rest)) if rest.trim().is_empty() => out.extend(open.take()),
            (Some(b), _) => {
                b.text.push_str(line);
                b.text.push('\n');
            }
            (None, None) => {}
        }
    }
    assert!(open.is_none(), "a fenced block is not closed");
    out
}

/// One document: its blocks and the files its examples may read.
struct Doc {
    name: &'static str,
    blocks: Vec<Block>,
    files: HashMap<String, String>,
    base: String,
}

fn doc(name: &'static str) -> Doc {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let blocks = blocks(&text);
    let mut files = HashMap::new();
    let mut base = String::new();
    for b in &blocks {
        for path in b.values("file") {
            files.insert(path.to_string(), b.text.clone());
        }
        if b.is_example() && b.has("base") {
            base.push_str(&b.text);
        }
    }
    Doc {
        name,
        blocks,
        files,
        base,
    }
}

struct Files<'a>(&'a HashMap<String, String>);

impl Loader for Files<'_> {
    fn load(&mut self, path: &str) -> Result<String, LoadError> {
        self.0.get(path).cloned().ok_or(LoadError::NotFound)
    }
}

const KNOWN_ATTRS: &[&str] = &["items", "base", "broken", "fixed"];

/// Checks one example as the document says; returns what went wrong.
fn check_block(doc: &Doc, b: &Block) -> Result<(), String> {
    let at = format!("{}:{}", doc.name, b.line);
    let code_attr = b.broken();
    for a in &b.attrs {
        let known = KNOWN_ATTRS.contains(&a.as_str())
            || a.starts_with("set=")
            || Some(a.as_str()) == code_attr;
        if !known {
            return Err(format!("{at}: unknown attribute `{a}` in the info string"));
        }
    }
    let text = if b.has("items") || b.has("base") {
        let base = if b.has("base") { "" } else { doc.base.as_str() };
        format!(
            "import \"stdlib/ligaments.hil\";\nimport \"stdlib/implant.hil\";\n\nmodel example {{\n{base}{}}}\n",
            b.text
        )
    } else {
        b.text.clone()
    };
    let overrides = b
        .values("set")
        .map(|s| {
            let (n, v) = s.split_once('=').unwrap_or((s, ""));
            (n.to_string(), v.to_string())
        })
        .collect();
    let mut sources = SourceMap::new();
    let root = sources.add("example.hil", text);
    let out = check(
        &mut sources,
        root,
        &mut Files(&doc.files),
        &CheckOptions { overrides },
    );
    let shown = |d: &[Diagnostic]| render_all(d, &sources);
    match code_attr {
        None => {
            if !out.diagnostics.is_empty() || out.model.is_none() {
                return Err(format!(
                    "{at}: expected no diagnostic, found:\n{}",
                    shown(&out.diagnostics)
                ));
            }
        }
        Some(code) => {
            if out.diagnostics.is_empty() || out.diagnostics.iter().any(|d| d.code != code) {
                return Err(format!(
                    "{at}: expected only {code}, found:\n{}",
                    if out.diagnostics.is_empty() {
                        "no diagnostic".to_string()
                    } else {
                        shown(&out.diagnostics)
                    }
                ));
            }
        }
    }
    Ok(())
}

/// Checks every example of a document; at least `min` of them.
fn check_all(doc: &Doc, min: usize) {
    let examples: Vec<&Block> = doc.blocks.iter().filter(|b| b.is_example()).collect();
    let failures: Vec<String> = examples
        .iter()
        .filter_map(|b| check_block(doc, b).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        examples.len() >= min,
        "{}: expected at least {min} examples, found {}",
        doc.name,
        examples.len()
    );
}

#[test]
fn language_reference_examples_check() {
    check_all(&doc("language.md"), 25);
}

#[test]
fn diagnostic_catalogue_examples_give_their_codes() {
    check_all(&doc("diagnostics.md"), 60);
}

/// `(NAME, "E0201")` for every `pub const NAME: &str = "E0201";` of the
/// catalogue in `src/diag.rs`.
fn catalogue() -> Vec<(String, String)> {
    let src = include_str!("../src/diag.rs");
    src.lines()
        .filter_map(|l| {
            let rest = l.trim().strip_prefix("pub const ")?;
            let (name, value) = rest.split_once(": &str = \"")?;
            let code = value.strip_suffix("\";")?;
            Some((name.to_string(), code.to_string()))
        })
        .collect()
}

/// Codes no input can give: the compiler reports them when the checker
/// let through what it should not have (a bug in hilc), so there is no
/// broken example to show.
const NO_INPUT_GIVES: &[&str] = &["E0901"];

/// The page that documents a code, and the language of its examples: the
/// import's codes (E06xx) are located in `.osim` files, so their sections
/// are in `docs/import.md` with `.osim` examples, run by
/// `import/tests/docs.rs`.
fn catalogue_page(code: &str) -> (&'static str, &'static str) {
    if code.starts_with("E06") {
        ("import.md", "osim")
    } else {
        ("diagnostics.md", "hil")
    }
}

/// Code → (first line, line after) of its section.
type Sections = HashMap<String, (usize, usize)>;

/// The `### CODE …` sections of a page, each up to the next heading of
/// level 2 or 3.
fn sections(name: &str, codes: &[(String, String)]) -> Sections {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../docs")
            .join(name),
    )
    .unwrap();
    let mut sections = HashMap::new();
    let mut current: Option<(String, usize)> = None;
    let mut in_fence = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        }
        let heading = !in_fence && (line.starts_with("## ") || line.starts_with("### "));
        if !heading {
            continue;
        }
        if let Some((code, start)) = current.take() {
            sections.insert(code, (start, i + 1));
        }
        if let Some(rest) = line.strip_prefix("### ") {
            let code: String = rest.chars().take(5).collect();
            if name == "import.md" && !code.starts_with("E06") {
                continue;
            }
            assert!(
                codes.iter().any(|(_, c)| *c == code) && catalogue_page(&code).0 == name,
                "{name}:{}: `{code}` is not a code of diag.rs documented here",
                i + 1
            );
            assert!(
                !sections.contains_key(&code),
                "{name}:{}: {code} has two sections",
                i + 1
            );
            current = Some((code, i + 1));
        }
    }
    if let Some((code, start)) = current {
        sections.insert(code, (start, usize::MAX));
    }
    sections
}

#[test]
fn every_code_is_documented_with_a_broken_and_a_fixed_example() {
    let codes = catalogue();
    assert!(codes.len() >= 30, "found {} codes in diag.rs", codes.len());
    let pages: HashMap<&str, (Doc, Sections)> = ["diagnostics.md", "import.md"]
        .into_iter()
        .map(|name| (name, (doc(name), sections(name, &codes))))
        .collect();
    let mut missing = Vec::new();
    for (name, code) in &codes {
        let (page, lang) = catalogue_page(code);
        let (doc, sections) = &pages[page];
        let Some(&(start, end)) = sections.get(code) else {
            missing.push(format!(
                "{code} ({name}): no `### {code}` section in {page}"
            ));
            continue;
        };
        if NO_INPUT_GIVES.contains(&code.as_str()) {
            continue;
        }
        let inside: Vec<&Block> = doc
            .blocks
            .iter()
            .filter(|b| {
                b.lang == lang
                    && b.values("file").next().is_none()
                    && b.line > start
                    && b.line < end
            })
            .collect();
        if !inside.iter().any(|b| b.broken() == Some(code.as_str())) {
            missing.push(format!(
                "{code} ({name}): no `{lang} broken {code}` example in {page}"
            ));
        }
        if !inside.iter().any(|b| b.has("fixed")) {
            missing.push(format!(
                "{code} ({name}): no `{lang} fixed` example in {page}"
            ));
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

/// The reference names every unit word, dimension name, type alias, rig
/// limit and integrator the language knows.
#[test]
fn reference_lists_every_unit_type_rig_limit_and_integrator() {
    use hilc_lang::model::{Integrator, RigLimit};
    use hilc_lang::units::{NAMED_DIMS, TYPE_ALIASES, unit_words};
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/language.md"))
            .unwrap();
    let mut words: Vec<String> = unit_words().map(String::from).collect();
    words.extend(
        NAMED_DIMS
            .iter()
            .chain(TYPE_ALIASES)
            .map(|(n, _)| n.to_string()),
    );
    words.extend(RigLimit::ALL.iter().map(|l| l.name().to_string()));
    words.extend(Integrator::NAMES.iter().map(|n| n.to_string()));
    let missing: Vec<String> = words
        .into_iter()
        .filter(|w| !text.contains(&format!("`{w}`")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/language.md does not name: {}",
        missing.join(", ")
    );
}
