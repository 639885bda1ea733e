//! The `.osim` examples of `docs/import.md`, run where they are written:
//! each `broken CODE` example gives that code and no other, each `fixed`
//! one imports without a diagnostic into a model that checks and compiles.
//!
//! A fenced block's info string (the scheme is stated in the document):
//! - `osim` — a whole `.osim` file;
//! - `osim model` — the content of `<Model name="example">`, after the
//!   document's `osim base` blocks, in an OpenSim 4 document;
//! - `osim base` — what every `osim model` block extends;
//! - `broken CODE`, `fixed` — as in the language's documents.
//!
//! That every import code has its section with both examples is checked
//! with the rest of the catalogue (`lang/tests/docs.rs`).

use super::support::{fresh_dir, import_text, load_and_compile, options, write};

struct Block {
    line: usize,
    attrs: Vec<String>,
    text: String,
}

impl Block {
    fn has(&self, word: &str) -> bool {
        self.attrs.iter().any(|a| a == word)
    }
    fn broken(&self) -> Option<&str> {
        let i = self.attrs.iter().position(|a| a == "broken")?;
        self.attrs.get(i + 1).map(String::as_str)
    }
}

/// The `osim` blocks of a markdown text, in order.
fn osim_blocks(markdown: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<(Option<Block>, usize)> = None;
    for (i, line) in markdown.lines().enumerate() {
        let fence = line.trim_start().strip_prefix("```");
        match (&mut open, fence) {
            (None, Some(info)) => {
                let mut words = info.split_whitespace().map(String::from);
                let block = (words.next().as_deref() == Some("osim")).then(|| Block {
                    line: i + 1,
                    attrs: words.collect(),
                    text: String::new(),
                });
                open = Some((block, i + 1));
            }
            (Some(_), Some(rest)) if rest.trim().is_empty() => {
                out.extend(open.take().and_then(|(b, _)| b));
            }
            (Some((Some(b), _)), _) => {
                b.text.push_str(line);
                b.text.push('\n');
            }
            _ => {}
        }
    }
    assert!(open.is_none(), "import.md: a fenced block is not closed");
    out
}

#[test]
fn the_import_examples_give_their_codes() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/import.md");
    let markdown = std::fs::read_to_string(path).expect("docs/import.md");
    let blocks = osim_blocks(&markdown);
    let base: String = blocks
        .iter()
        .filter(|b| b.has("base"))
        .map(|b| b.text.as_str())
        .collect();
    let mut failures = Vec::new();
    let mut examples = 0;
    for b in blocks.iter().filter(|b| !b.has("base")) {
        examples += 1;
        let at = format!("import.md:{}", b.line);
        let text = if b.has("model") {
            format!(
                "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"40000\">\n  <Model name=\"example\">\n{base}{}  </Model>\n</OpenSimDocument>\n",
                b.text
            )
        } else {
            b.text.clone()
        };
        let result = super::support::import_diagnostics("example.osim", &text);
        match (b.broken(), b.has("fixed")) {
            (Some(code), false) => {
                let codes = &result.codes;
                if codes.is_empty() || codes.iter().any(|c| *c != code) {
                    failures.push(format!(
                        "{at}: expected only {code}, found:\n{}",
                        result.rendered
                    ));
                }
            }
            (None, true) => match import_text("example.osim", &text, &options("example", None)) {
                Ok(imported) if imported.warnings.is_empty() => {
                    let dir = fresh_dir(&format!("docs-{}", b.line));
                    load_and_compile(&write(&dir, "example", &imported));
                    let _ = std::fs::remove_dir_all(dir);
                }
                _ => failures.push(format!(
                    "{at}: expected no diagnostic, found:\n{}",
                    result.rendered
                )),
            },
            _ => failures.push(format!(
                "{at}: an `osim` example is `broken CODE` or `fixed`"
            )),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(examples >= 16, "import.md: {examples} examples");
}
