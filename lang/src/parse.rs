//! Text → syntax tree, with every syntax error of a file reported.
//!
//! The pest grammar (`grammar.pest`) describes single items. This module
//! drives it item by item — top-level items, and the items inside a `model`
//! block — so that after a syntax error it resynchronises at the end of the
//! broken item (its `;` or its balanced closing `}`) and goes on. The result
//! is the tree of everything that parsed plus one diagnostic per broken item.

use crate::ast::*;
use crate::diag::{Diagnostic, codes};
use crate::source::{FileId, Span};
use pest::Parser;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::OnceLock;

#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
struct HilParser;

/// Deepest bracket nesting accepted; deeper text is reported, not parsed,
/// so that no input can exhaust the stack.
pub const MAX_NESTING: usize = 96;

/// The UTF-8 byte-order mark some editors write at the start of a file.
pub const BOM: char = '\u{feff}';

/// Parses one file. Never fails: returns what parsed and the diagnostics.
/// A byte-order mark at the start of the text is skipped.
pub fn parse_file(file: FileId, text: &str) -> (File, Vec<Diagnostic>) {
    pest::set_error_detail(true);
    let mut p = ItemParser {
        file,
        text,
        diags: Vec::new(),
    };
    if let Some(d) = check_nesting(file, text) {
        return (File { items: Vec::new() }, vec![d]);
    }
    let items = p.top_items();
    (File { items }, p.diags)
}

/// Parses a lone expression (a `--set` value, a test input).
// The diagnostic is the error a user sees, rare and returned once.
#[allow(clippy::result_large_err)]
pub fn parse_expr(file: FileId, text: &str) -> Result<Expr, Diagnostic> {
    pest::set_error_detail(true);
    if let Some(d) = check_nesting(file, text) {
        return Err(d);
    }
    let p = ItemParser {
        file,
        text,
        diags: Vec::new(),
    };
    match HilParser::parse(Rule::expr_only, text) {
        Ok(mut pairs) => {
            let whole = pairs.next().expect("expr_only yields one pair");
            let pair = whole.into_inner().next().expect("an expression");
            Ok(p.with_base(0).expr(pair))
        }
        Err(e) => {
            let mut d = p.syntax_error(0, &e);
            if d.message.contains("found the end of the file") {
                d.message = d
                    .message
                    .replace("found the end of the file", "found the end of the value");
            }
            Err(d)
        }
    }
}

/// Longest chain of operators that nest in the parse tree — `^`, which is
/// right-associative, and runs of prefix `-` / `not` — in one statement.
pub const MAX_CHAIN: usize = 256;

fn too_deep(file: FileId, at: usize, label: String) -> Diagnostic {
    Diagnostic::error(
        codes::TOO_DEEP,
        Span::new(file, at, at + 1),
        "expression nested too deeply",
    )
    .label(label)
    .hint("split the expression with `let` bindings in a `fn`, or into several `param`s")
}

fn check_nesting(file: FileId, text: &str) -> Option<Diagnostic> {
    // `^` in this statement, and the current run of prefix operators.
    let mut powers = 0usize;
    let mut prefix_run = 0usize;
    let mut depth = 0usize;
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i < bytes.len() && !(bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/')) {
                    i += 1;
                }
                i += 1;
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(
                        Diagnostic::error(codes::TOO_DEEP, Span::new(file, i, i + 1), "brackets nested too deeply")
                            .label(format!("more than {MAX_NESTING} levels deep here"))
                            .hint("split the expression with `let` bindings in a `fn`, or into several `param`s"),
                    );
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        // A comment or string left open runs to the end of the text.
        if i >= bytes.len() {
            break;
        }
        match bytes[i] {
            b';' | b'{' | b'}' => powers = 0,
            b'^' => {
                powers += 1;
                if powers > MAX_CHAIN {
                    return Some(too_deep(
                        file,
                        i,
                        format!("more than {MAX_CHAIN} `^` in one statement"),
                    ));
                }
            }
            _ => {}
        }
        // A prefix run: `-` or `not` with only blanks and `(` between them.
        let is_not = bytes[i..].starts_with(b"not")
            && !bytes
                .get(i + 3)
                .is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_');
        if bytes[i] == b'-' || is_not {
            prefix_run += 1;
            if prefix_run > MAX_CHAIN {
                return Some(too_deep(
                    file,
                    i,
                    format!("more than {MAX_CHAIN} prefix operators in a row"),
                ));
            }
            if is_not {
                i += 2;
            }
        } else if !matches!(bytes[i], b' ' | b'\t' | b'\r' | b'\n' | b'(') {
            prefix_run = 0;
        }
        i += 1;
    }
    None
}

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::or_op, Assoc::Left))
            .op(Op::infix(Rule::and_op, Assoc::Left))
            .op(Op::prefix(Rule::not_op))
            .op(Op::infix(Rule::lt, Assoc::Left)
                | Op::infix(Rule::le, Assoc::Left)
                | Op::infix(Rule::gt, Assoc::Left)
                | Op::infix(Rule::ge, Assoc::Left)
                | Op::infix(Rule::eq, Assoc::Left)
                | Op::infix(Rule::ne, Assoc::Left))
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg))
            .op(Op::infix(Rule::pow, Assoc::Right))
    })
}

struct ItemParser<'t> {
    file: FileId,
    text: &'t str,
    diags: Vec<Diagnostic>,
}

/// Converts pairs of a parse that started at byte `base` of the file.
struct Conv {
    file: FileId,
    base: usize,
}

impl<'t> ItemParser<'t> {
    fn with_base(&self, base: usize) -> Conv {
        Conv {
            file: self.file,
            base,
        }
    }

    /// Skips whitespace and comments from `pos`.
    fn skip_trivia(&self, pos: usize) -> usize {
        match HilParser::parse(Rule::trivia, &self.text[pos..]) {
            Ok(mut pairs) => pos + pairs.next().map(|p| p.as_span().end()).unwrap_or(0),
            Err(_) => pos,
        }
    }

    fn top_items(&mut self) -> Vec<Item> {
        let mut items = Vec::new();
        let start = if self.text.starts_with(BOM) {
            BOM.len_utf8()
        } else {
            0
        };
        let mut pos = self.skip_trivia(start);
        while pos < self.text.len() {
            let rest = &self.text[pos..];
            match HilParser::parse(Rule::top_item, rest) {
                Ok(mut pairs) => {
                    let pair = pairs.next().expect("one item");
                    let end = pos + pair.as_span().end();
                    let conv = self.with_base(pos);
                    match pair.as_rule() {
                        Rule::model => {
                            let mut inner = pair.into_inner();
                            let name = conv.ident(inner.next().expect("model name"));
                            let (model_items, close) = self.model_items(end);
                            let span = Span::new(self.file, pos, close);
                            items.push(Item::Model(ModelDef {
                                name,
                                items: model_items,
                                span,
                            }));
                            pos = self.skip_trivia(close);
                            continue;
                        }
                        _ => items.push(conv.top_item(pair)),
                    }
                    pos = self.skip_trivia(end);
                }
                Err(e) => {
                    let next = self.recover(pos, true);
                    self.item_error(pos, next, &e);
                    pos = self.skip_trivia(next);
                }
            }
        }
        items
    }

    /// Items of a model block starting after its `{`; returns them and the
    /// offset just past the closing `}`.
    fn model_items(&mut self, start: usize) -> (Vec<ModelItem>, usize) {
        let mut items = Vec::new();
        let mut pos = self.skip_trivia(start);
        loop {
            if pos >= self.text.len() {
                let at = self.text.len();
                self.diags.push(
                    Diagnostic::error(
                        codes::SYNTAX,
                        Span::new(self.file, at, at),
                        "expected `}`, found the end of the file",
                    )
                    .label("the model block is not closed")
                    .note(
                        Span::new(self.file, start.saturating_sub(1), start),
                        "the block opened here",
                    )
                    .hint("add `}` at the end of the model"),
                );
                return (items, at);
            }
            if self.text[pos..].starts_with('}') {
                return (items, pos + 1);
            }
            match HilParser::parse(Rule::model_item, &self.text[pos..]) {
                Ok(mut pairs) => {
                    let pair = pairs.next().expect("one item");
                    let end = pos + pair.as_span().end();
                    items.push(self.with_base(pos).model_item(pair));
                    pos = self.skip_trivia(end);
                }
                Err(e) => {
                    let next = self.recover(pos, false);
                    self.item_error(pos, next, &e);
                    pos = self.skip_trivia(next);
                }
            }
        }
    }

    /// The end of the broken item at `pos`: just past its first `;` outside
    /// brackets, or past the `}` that closes the brackets it opened. Stops
    /// before a `}` that would close the enclosing block. At top level a
    /// stray `}` is skipped.
    fn recover(&self, pos: usize, top: bool) -> usize {
        let bytes = self.text.as_bytes();
        let mut depth = 0i64;
        let mut i = pos;
        let mut opened = false;
        while i < bytes.len() {
            match bytes[i] {
                b'/' if bytes.get(i + 1) == Some(&b'/') => {
                    while i < bytes.len() && bytes[i] != b'\n' {
                        i += 1;
                    }
                    continue;
                }
                b'/' if bytes.get(i + 1) == Some(&b'*') => {
                    i += 2;
                    while i < bytes.len() && !(bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/'))
                    {
                        i += 1;
                    }
                    i += 2;
                    continue;
                }
                b'"' => {
                    i += 1;
                    while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                        i += 1;
                    }
                }
                b'{' | b'(' | b'[' => {
                    depth += 1;
                    opened = true;
                }
                b'}' | b')' | b']' => {
                    depth -= 1;
                    if depth < 0 {
                        // Closes the enclosing block: stop in front of it,
                        // unless nothing at all was consumed.
                        if top || i == pos {
                            return i + 1;
                        }
                        return i;
                    }
                    if depth == 0 && opened && bytes[i] == b'}' {
                        return i + 1;
                    }
                }
                b';' if depth == 0 => return i + 1,
                _ => {}
            }
            i += 1;
        }
        bytes.len()
    }

    /// Reports the broken item `lo..hi`: its names that are not ASCII if it
    /// has such (the grammar's own message would be about the character
    /// after the first ASCII letters), else the grammar's error.
    fn item_error(&mut self, lo: usize, hi: usize, e: &pest::error::Error<Rule>) {
        let names = non_ascii_names(self.file, self.text, lo, hi.max(lo));
        if names.is_empty() {
            let d = self.syntax_error(lo, e);
            self.diags.push(d);
        } else {
            self.diags.extend(names);
        }
    }

    fn syntax_error(&self, base: usize, e: &pest::error::Error<Rule>) -> Diagnostic {
        let at = base
            + match e.location {
                pest::error::InputLocation::Pos(p) => p,
                pest::error::InputLocation::Span((p, _)) => p,
            };
        let at = at.min(self.text.len());
        let rest = &self.text[at..];
        let found = describe_found(rest);
        let mut expected: Vec<String> = Vec::new();
        if let pest::error::ErrorVariant::ParsingError { positives, .. } = &e.variant {
            for r in positives {
                if let Some(d) = describe_rule(*r) {
                    push_unique(&mut expected, d);
                }
            }
        }
        if let Some(attempts) = e.parse_attempts() {
            for t in attempts.expected_tokens() {
                // Only literal tokens are worth naming; ranges print as `a..z`.
                let token = t.to_string();
                if token != "BUILTIN_RULE"
                    && !token.contains("..")
                    && let Some(d) = describe_literal(&token)
                {
                    push_unique(&mut expected, d);
                }
            }
        }
        expected = simplify_expected(expected);
        let what = match expected.len() {
            0 => "something else".to_string(),
            1 => expected[0].clone(),
            _ => {
                let (last, first) = expected.split_last().expect("non-empty");
                format!("{} or {}", first.join(", "), last)
            }
        };
        let span = Span::new(self.file, at, at + found_len(rest));
        let mut d = Diagnostic::error(
            codes::SYNTAX,
            span,
            format!("expected {what}, found {found}"),
        )
        .label(format!(
            "expected {}",
            if expected.len() == 1 {
                what.as_str()
            } else {
                "something else here"
            }
        ));
        if let Some(h) = syntax_hint(&expected, rest, &self.text[..at]) {
            d = d.hint(h);
        }
        d
    }
}

/// A diagnostic for every word in `text[lo..hi]` (outside comments and
/// strings) that would be a name but holds a character that is not ASCII
/// (`fémur`, `θ`, `5 µm`).
fn non_ascii_names(file: FileId, text: &str, lo: usize, hi: usize) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let Some(part) = text.get(lo..hi) else {
        return out;
    };
    let word_char = |c: char| c.is_alphanumeric() || c == '_';
    let mut chars = part.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        let next = chars.peek().map(|&(_, n)| n);
        if c == '/' && next == Some('/') {
            while chars.next_if(|&(_, n)| n != '\n').is_some() {}
        } else if c == '/' && next == Some('*') {
            chars.next();
            while let Some((_, n)) = chars.next() {
                if n == '*' && chars.next_if(|&(_, m)| m == '/').is_some() {
                    break;
                }
            }
        } else if c == '"' {
            while chars.next_if(|&(_, n)| n != '"' && n != '\n').is_some() {}
            chars.next_if(|&(_, n)| n == '"');
        } else if word_char(c) {
            let mut end = i + c.len_utf8();
            while let Some((j, n)) = chars.next_if(|&(_, n)| word_char(n)) {
                end = j + n.len_utf8();
            }
            // `5µm`: the number is not part of the name.
            let word = part[i..end].trim_start_matches(|d: char| d.is_ascii_digit());
            let start = lo + end - word.len();
            if let Some(bad) = word.chars().find(|c| !c.is_ascii()) {
                out.push(
                    Diagnostic::error(
                        codes::IDENTIFIER,
                        Span::new(file, start, lo + end),
                        format!("expected an ASCII identifier, found `{word}`"),
                    )
                    .label(format!("`{bad}` is not ASCII"))
                    .hint(format!(
                        "identifiers are ASCII letters, digits and `_`; try `{}`",
                        ascii_spelling(word)
                    )),
                );
            }
        }
    }
    out
}

/// `word` spelt in ASCII letters, digits and `_`: accents dropped
/// (`fémur` → `femur`), ligatures and Greek letters written out (`æ` →
/// `ae`, `θ` → `theta`), anything else `_`.
pub fn ascii_spelling(word: &str) -> String {
    let mut out = String::new();
    for c in word.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            out.push(c);
            continue;
        }
        let lower = c.to_lowercase().next().unwrap_or(c);
        let s = match lower {
            'à' | 'á' | 'â' | 'ã' | 'ä' | 'å' | 'ā' | 'ă' | 'ą' => "a",
            'æ' => "ae",
            'ç' | 'ć' | 'č' => "c",
            'ď' | 'đ' | 'ð' => "d",
            'è' | 'é' | 'ê' | 'ë' | 'ē' | 'ė' | 'ę' | 'ě' => "e",
            'ğ' => "g",
            'ì' | 'í' | 'î' | 'ï' | 'ī' | 'į' | 'ı' => "i",
            'ł' | 'ľ' | 'ĺ' => "l",
            'ñ' | 'ń' | 'ň' => "n",
            'ò' | 'ó' | 'ô' | 'õ' | 'ö' | 'ø' | 'ō' | 'ő' => "o",
            'œ' => "oe",
            'ř' | 'ŕ' => "r",
            'ś' | 'š' | 'ş' => "s",
            'ß' => "ss",
            'ť' | 'ţ' => "t",
            'þ' => "th",
            'ù' | 'ú' | 'û' | 'ü' | 'ū' | 'ů' | 'ű' | 'ų' => "u",
            'ý' | 'ÿ' => "y",
            'ź' | 'ż' | 'ž' => "z",
            'µ' => "u",
            'α' => "alpha",
            'β' => "beta",
            'γ' => "gamma",
            'δ' => "delta",
            'ε' => "epsilon",
            'ζ' => "zeta",
            'η' => "eta",
            'θ' => "theta",
            'ι' => "iota",
            'κ' => "kappa",
            'λ' => "lambda",
            'μ' => "mu",
            'ν' => "nu",
            'ξ' => "xi",
            'π' => "pi",
            'ρ' => "rho",
            'σ' | 'ς' => "sigma",
            'τ' => "tau",
            'υ' => "upsilon",
            'φ' => "phi",
            'χ' => "chi",
            'ψ' => "psi",
            'ω' => "omega",
            _ => "_",
        };
        if c.is_uppercase() && s != "_" {
            let mut it = s.chars();
            out.extend(it.next().map(|f| f.to_ascii_uppercase()));
            out.extend(it);
        } else {
            out.push_str(s);
        }
    }
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

fn push_unique(v: &mut Vec<String>, s: String) {
    if !v.contains(&s) {
        v.push(s);
    }
}

/// Keeps messages short: operators that could continue an expression are
/// noise when something else was clearly due.
fn simplify_expected(expected: Vec<String>) -> Vec<String> {
    const NOISE: &[&str] = &[
        "`+`", "`-`", "`*`", "`/`", "`^`", "`<`", "`<=`", "`>`", "`>=`", "`==`", "`!=`", "`and`",
        "`or`", "`.`", "`(`", "a unit",
    ];
    let meaningful: Vec<String> = expected
        .iter()
        .filter(|e| !NOISE.contains(&e.as_str()))
        .cloned()
        .collect();
    let mut out = if meaningful.is_empty() {
        expected
    } else {
        meaningful
    };
    // Tokens that can only start an expression say nothing more than "an expression".
    const STARTS_EXPR: &[&str] = &[
        "`not`", "`[`", "`(`", "`-`", "`true`", "`false`", "`if`", "a number", "a name",
    ];
    if out.iter().any(|e| e == "an expression") {
        out.retain(|e| !STARTS_EXPR.contains(&e.as_str()));
    }
    if out.len() > 6 {
        out.truncate(6);
        out.push("…".to_string());
    }
    out
}

fn syntax_hint(expected: &[String], rest: &str, before: &str) -> Option<String> {
    let word: String = rest
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    if expected.iter().any(|e| e == "`;`") {
        let prev_line_end = before.trim_end();
        if !prev_line_end.ends_with(';') && before.ends_with('\n') || rest.starts_with('}') {
            return Some("statements end with `;`".to_string());
        }
    }
    if rest.starts_with('°') {
        return Some("write degrees as the unit `deg`, e.g. `45 deg`".to_string());
    }
    if !word.is_empty() && is_keyword(&word) && expected.iter().any(|e| e == "a name") {
        return Some(format!("`{word}` is a keyword; try `{word}_`"));
    }
    None
}

fn is_keyword(w: &str) -> bool {
    matches!(
        w,
        "model"
            | "body"
            | "joint"
            | "param"
            | "fn"
            | "import"
            | "let"
            | "if"
            | "else"
            | "and"
            | "or"
            | "not"
            | "in"
            | "on"
            | "true"
            | "false"
    )
}

fn describe_found(rest: &str) -> String {
    let rest = rest.trim_start_matches([' ', '\t']);
    if rest.is_empty() {
        return "the end of the file".to_string();
    }
    let c = rest.chars().next().expect("non-empty");
    if c == '\n' || c == '\r' {
        return "the end of the line".to_string();
    }
    let n = found_len(rest);
    format!("`{}`", &rest[..n])
}

/// Length in bytes of the token at the start of `rest`.
fn found_len(rest: &str) -> usize {
    let mut chars = rest.char_indices();
    match chars.next() {
        None => 0,
        Some((_, c)) if c.is_alphanumeric() || c == '_' => rest
            .char_indices()
            .find(|(_, c)| !(c.is_alphanumeric() || *c == '_' || *c == '.'))
            .map(|(i, _)| i)
            .unwrap_or(rest.len()),
        Some((_, c)) => {
            let two: String = rest.chars().take(2).collect();
            if ["->", "<=", ">=", "==", "!="].contains(&two.as_str()) {
                2
            } else {
                c.len_utf8()
            }
        }
    }
}

fn describe_literal(tok: &str) -> Option<String> {
    if tok.trim().is_empty()
        || tok.starts_with("/") && tok.len() > 1 && (tok.starts_with("//") || tok.starts_with("/*"))
    {
        return None;
    }
    if tok == "\"" {
        return Some("a string".to_string());
    }
    if tok.chars().all(|c| c.is_ascii_digit() || c == '.')
        && !tok.is_empty()
        && tok != "."
        && tok != "1"
    {
        return None;
    }
    match tok {
        "e" | "E" | "+" if false => None,
        "_" => None,
        _ if tok.len() == 1 && tok.chars().all(|c| c.is_ascii_alphabetic()) => None,
        _ => Some(format!("`{tok}`")),
    }
}

fn describe_rule(r: Rule) -> Option<String> {
    let s = match r {
        Rule::semi => "`;`",
        Rule::lbrace => "`{`",
        Rule::rbrace => "`}`",
        Rule::arrow => "`->`",
        Rule::ident | Rule::coord_use => "a name",
        Rule::number | Rule::int => "a number",
        Rule::string | Rule::string_body => "a string",
        Rule::expr
        | Rule::quantity
        | Rule::list
        | Rule::call
        | Rule::paren
        | Rule::if_expr
        | Rule::postfixed
        | Rule::bool_lit
        | Rule::arg => "an expression",
        Rule::unit | Rule::unit_first | Rule::unit_next | Rule::unit_word => "a unit",
        Rule::axis | Rule::axis_name | Rule::axis_vector => "an axis (`x`, `y`, `z` or a vector)",
        Rule::type_name => "a type",
        Rule::free_coord
        | Rule::measured_coord
        | Rule::driven_coord
        | Rule::fixed_amount
        | Rule::by_amount => "`free`, `measured`, `driven`, `fixed` or `by`",
        Rule::import | Rule::fn_def | Rule::param | Rule::table | Rule::model => {
            "an item (`model`, `param`, `fn`, `import`)"
        }
        Rule::body
        | Rule::joint
        | Rule::rig
        | Rule::loop_def
        | Rule::muscle
        | Rule::ligament
        | Rule::contact
        | Rule::motion
        | Rule::scenario
        | Rule::output
        | Rule::setting
        | Rule::setting_kw => "a model item (`body`, `joint`, `muscle`, `output`, …)",
        Rule::marker | Rule::body_prop | Rule::body_kw => "`mass`, `com`, `inertia` or `marker`",
        Rule::placement
        | Rule::placement_kw
        | Rule::motion_stmt
        | Rule::motion_kw
        | Rule::coord_decl => "`parent`, `child`, `rotate`, `translate` or a coordinate",
        Rule::path | Rule::element_law | Rule::element_prop => "`path`, `law` or a property",
        Rule::shorthand => "a joint shorthand",
        Rule::hold | Rule::loop_shorthand => "`hold`",
        Rule::field => "`.`",
        Rule::add => "`+`",
        Rule::sub | Rule::neg => "`-`",
        Rule::mul | Rule::unit_mul => "`*`",
        Rule::div | Rule::unit_div => "`/`",
        Rule::pow | Rule::unit_power => "`^`",
        Rule::lt => "`<`",
        Rule::le => "`<=`",
        Rule::gt => "`>`",
        Rule::ge => "`>=`",
        Rule::eq => "`==`",
        Rule::ne => "`!=`",
        Rule::and_op => "`and`",
        Rule::or_op => "`or`",
        Rule::not_op => "`not`",
        _ => return None,
    };
    Some(s.to_string())
}

impl Conv {
    fn span(&self, pair: &Pair<Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.file, self.base + s.start(), self.base + s.end())
    }

    fn ident(&self, pair: Pair<Rule>) -> Ident {
        Ident {
            name: pair.as_str().to_string(),
            span: self.span(&pair),
        }
    }

    fn string(&self, pair: Pair<Rule>) -> StrLit {
        let span = self.span(&pair);
        let body = pair
            .into_inner()
            .next()
            .map(|p| p.as_str().to_string())
            .unwrap_or_default();
        StrLit { value: body, span }
    }

    fn top_item(&self, pair: Pair<Rule>) -> Item {
        match pair.as_rule() {
            Rule::import => {
                let span = self.span(&pair);
                let path = self.string(pair.into_inner().next().expect("path"));
                Item::Import(Import { path, span })
            }
            Rule::fn_def => Item::Fn(self.fn_def(pair)),
            Rule::param => Item::Param(self.param(pair)),
            Rule::table => Item::Table(self.table(pair)),
            r => unreachable!("top item rule {r:?}"),
        }
    }

    fn model_item(&self, pair: Pair<Rule>) -> ModelItem {
        let span = self.span(&pair);
        match pair.as_rule() {
            Rule::param => ModelItem::Param(self.param(pair)),
            Rule::fn_def => ModelItem::Fn(self.fn_def(pair)),
            Rule::table => ModelItem::Table(self.table(pair)),
            Rule::setting => {
                let mut it = pair.into_inner();
                let key = self.ident(it.next().expect("key"));
                let value = self.expr(it.next().expect("value"));
                ModelItem::Setting(Setting { key, value, span })
            }
            Rule::body => ModelItem::Body(self.body(pair)),
            Rule::joint => ModelItem::Joint(self.joint(pair)),
            Rule::rig => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let joint = self.ident(it.next().expect("joint"));
                let mut stmts = Vec::new();
                for p in it {
                    if p.as_rule() == Rule::rig_stmt {
                        let sspan = self.span(&p);
                        let mut si = p.into_inner();
                        let key = self.ident(si.next().expect("key"));
                        let args = si
                            .filter(|p| p.as_rule() == Rule::expr)
                            .map(|p| self.expr(p))
                            .collect();
                        stmts.push(RigStmt {
                            key,
                            args,
                            span: sspan,
                        });
                    }
                }
                ModelItem::Rig(RigDef {
                    name,
                    joint,
                    stmts,
                    span,
                })
            }
            Rule::loop_def => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let from = self.ident(it.next().expect("from"));
                let _arrow = it.next();
                let to = self.ident(it.next().expect("to"));
                let mut holds = Vec::new();
                let mut shorthands = Vec::new();
                for p in it {
                    match p.as_rule() {
                        Rule::hold => {
                            let hspan = self.span(&p);
                            let mut hi = p.into_inner();
                            let kind = motion_kind(hi.next().expect("kind").as_str());
                            let axis = self.axis(hi.next().expect("axis"));
                            let target =
                                hi.find(|p| p.as_rule() == Rule::expr).map(|p| self.expr(p));
                            holds.push(Hold {
                                kind,
                                axis,
                                target,
                                span: hspan,
                            });
                        }
                        Rule::shorthand => shorthands.push(self.shorthand(p)),
                        Rule::loop_shorthand => shorthands
                            .push(self.shorthand(p.into_inner().next().expect("shorthand"))),
                        _ => {}
                    }
                }
                ModelItem::Loop(LoopDef {
                    name,
                    from,
                    to,
                    holds,
                    shorthands,
                    span,
                })
            }
            Rule::muscle => ModelItem::Muscle(self.element(pair)),
            Rule::ligament => ModelItem::Ligament(self.element(pair)),
            Rule::contact => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let point = self.postfixed(it.next().expect("point"));
                let plane_body = self.ident(it.next().expect("plane body"));
                let origin = self.expr(it.next().expect("origin"));
                let normal = self.expr(it.next().expect("normal"));
                let props = it
                    .filter(|p| p.as_rule() == Rule::element_prop)
                    .map(|p| self.prop(p))
                    .collect();
                ModelItem::Contact(ContactDef {
                    name,
                    point,
                    plane_body,
                    origin,
                    normal,
                    props,
                    span,
                })
            }
            Rule::motion => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let path = self.string(it.next().expect("path"));
                let mut maps = Vec::new();
                let mut props = Vec::new();
                for p in it {
                    match p.as_rule() {
                        Rule::column_map => {
                            let mspan = self.span(&p);
                            let mut negate = false;
                            let mut idents = Vec::new();
                            let mut unit = None;
                            for q in p.into_inner() {
                                match q.as_rule() {
                                    Rule::neg => negate = true,
                                    Rule::ident => idents.push(self.ident(q)),
                                    Rule::unit => unit = Some(self.unit(q)),
                                    _ => {}
                                }
                            }
                            let column = idents.pop().expect("column");
                            let coord = idents.pop().expect("coordinate");
                            maps.push(ColumnMap {
                                coord,
                                negate,
                                column,
                                unit,
                                span: mspan,
                            });
                        }
                        Rule::element_prop => props.push(self.prop(p)),
                        _ => {}
                    }
                }
                ModelItem::Motion(MotionDef {
                    name,
                    path,
                    maps,
                    props,
                    span,
                })
            }
            Rule::scenario => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let stmts = it
                    .filter(|p| p.as_rule() != Rule::lbrace && p.as_rule() != Rule::rbrace)
                    .map(|p| self.scenario_stmt(p))
                    .collect();
                ModelItem::Scenario(ScenarioDef { name, stmts, span })
            }
            Rule::output => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().expect("name"));
                let value = self.expr(it.next().expect("value"));
                let frame = it
                    .find(|p| p.as_rule() == Rule::ident)
                    .map(|p| self.ident(p));
                ModelItem::Output(OutputDef {
                    name,
                    value,
                    frame,
                    span,
                })
            }
            r => unreachable!("model item rule {r:?}"),
        }
    }

    fn scenario_stmt(&self, p: Pair<Rule>) -> ScenarioStmt {
        let span = self.span(&p);
        let rule = p.as_rule();
        let mut it = p.into_inner();
        match rule {
            Rule::sc_inverse => ScenarioStmt::Inverse {
                motion: self.ident(it.next().expect("motion")),
                span,
            },
            Rule::sc_forward => ScenarioStmt::Forward {
                duration: self.expr(it.next().expect("duration")),
                span,
            },
            Rule::sc_initial => {
                let coord = self.ident(it.next().expect("coord"));
                ScenarioStmt::Initial {
                    coord,
                    value: self.expr(it.next().expect("value")),
                    span,
                }
            }
            Rule::sc_set => {
                let param = self.ident(it.next().expect("param"));
                ScenarioStmt::Set {
                    param,
                    value: self.expr(it.next().expect("value")),
                    span,
                }
            }
            Rule::sc_word => {
                let key = self.ident(it.next().expect("key"));
                ScenarioStmt::Word {
                    key,
                    value: self.ident(it.next().expect("value")),
                    span,
                }
            }
            Rule::sc_value => {
                let key = self.ident(it.next().expect("key"));
                ScenarioStmt::Value {
                    key,
                    value: self.expr(it.next().expect("value")),
                    span,
                }
            }
            r => unreachable!("scenario rule {r:?}"),
        }
    }

    fn param(&self, pair: Pair<Rule>) -> ParamDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut ty = None;
        let mut value = None;
        for p in it {
            match p.as_rule() {
                Rule::type_name => ty = Some(self.type_name(p)),
                Rule::expr => value = Some(self.expr(p)),
                _ => {}
            }
        }
        ParamDef {
            name,
            ty,
            value: value.expect("param value"),
            span,
        }
    }

    fn fn_def(&self, pair: Pair<Rule>) -> FnDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut params = Vec::new();
        let mut ret = None;
        let mut lets = Vec::new();
        let mut body = None;
        for p in it {
            match p.as_rule() {
                Rule::fn_param => {
                    let mut pi = p.into_inner();
                    let name = self.ident(pi.next().expect("name"));
                    let ty = self.type_name(pi.next().expect("type"));
                    params.push(FnParam { name, ty });
                }
                Rule::type_name => ret = Some(self.type_name(p)),
                Rule::fn_body => {
                    for b in p.into_inner() {
                        match b.as_rule() {
                            Rule::let_stmt => {
                                let mut li = b.into_inner();
                                let name = self.ident(li.next().expect("name"));
                                let value = self.expr(li.next().expect("value"));
                                lets.push(Let { name, value });
                            }
                            Rule::expr => body = Some(self.expr(b)),
                            _ => {}
                        }
                    }
                }
                _ => {}
            }
        }
        FnDef {
            name,
            params,
            ret: ret.expect("return type"),
            lets,
            body: body.expect("body"),
            span,
        }
    }

    fn table(&self, pair: Pair<Rule>) -> TableDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let path = self.string(it.next().expect("path"));
        let mut columns = Vec::new();
        for p in it {
            if p.as_rule() == Rule::table_col {
                let mut ci = p.into_inner();
                let col = self.ident(ci.next().expect("column"));
                let ty = self.type_name(ci.next().expect("type"));
                columns.push((col, ty));
            }
        }
        TableDef {
            name,
            path,
            columns,
            span,
        }
    }

    fn type_name(&self, pair: Pair<Rule>) -> TypeName {
        let span = self.span(&pair);
        match pair.into_inner().next() {
            Some(u) if u.as_rule() == Rule::unit => TypeName::Unit(self.unit(u)),
            _ => TypeName::One(span),
        }
    }

    fn body(&self, pair: Pair<Rule>) -> BodyDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut props = Vec::new();
        let mut markers = Vec::new();
        for p in it {
            match p.as_rule() {
                Rule::body_prop => props.push(self.prop(p)),
                Rule::marker => {
                    let mspan = self.span(&p);
                    let mut mi = p.into_inner();
                    let name = self.ident(mi.next().expect("name"));
                    let location = self.expr(mi.next().expect("location"));
                    markers.push(Marker {
                        name,
                        location,
                        span: mspan,
                    });
                }
                _ => {}
            }
        }
        BodyDef {
            name,
            props,
            markers,
            span,
        }
    }

    fn prop(&self, pair: Pair<Rule>) -> Prop {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let key = self.ident(it.next().expect("key"));
        let value = self.expr(it.next().expect("value"));
        Prop { key, value, span }
    }

    fn joint(&self, pair: Pair<Rule>) -> JointDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let parent = self.ident(it.next().expect("parent"));
        let _arrow = it.next();
        let child = self.ident(it.next().expect("child"));
        let mut shorthand = None;
        let mut stmts = Vec::new();
        for p in it {
            match p.as_rule() {
                Rule::shorthand => shorthand = Some(self.shorthand(p)),
                Rule::joint_block => {
                    for s in p.into_inner() {
                        let sspan = self.span(&s);
                        match s.as_rule() {
                            Rule::placement => {
                                let mut pi = s.into_inner();
                                let side = if pi.next().expect("side").as_str() == "parent" {
                                    Side::Parent
                                } else {
                                    Side::Child
                                };
                                let at = self.expr(pi.next().expect("at"));
                                let orient = match (pi.next(), pi.next()) {
                                    (Some(seq), Some(angles)) if seq.as_rule() == Rule::ident => {
                                        Some((self.ident(seq), self.expr(angles)))
                                    }
                                    _ => None,
                                };
                                stmts.push(JointStmt::Placement(Placement {
                                    side,
                                    at,
                                    orient,
                                    span: sspan,
                                }));
                            }
                            Rule::motion_stmt => {
                                let mut mi = s.into_inner();
                                let kind = motion_kind(mi.next().expect("kind").as_str());
                                let axis = self.axis(mi.next().expect("axis"));
                                let amount = self.amount(mi.next().expect("amount"));
                                stmts.push(JointStmt::Motion(MotionStmt {
                                    kind,
                                    axis,
                                    amount,
                                    span: sspan,
                                }));
                            }
                            Rule::coord_decl => {
                                let amount =
                                    self.amount(s.into_inner().next().expect("coordinate"));
                                stmts.push(JointStmt::Coord {
                                    amount,
                                    span: sspan,
                                });
                            }
                            _ => {}
                        }
                    }
                }
                _ => {}
            }
        }
        JointDef {
            name,
            parent,
            child,
            shorthand,
            stmts,
            span,
        }
    }

    fn amount(&self, p: Pair<Rule>) -> Amount {
        let rule = p.as_rule();
        let pair_for_use = p.clone();
        let mut it = p.into_inner();
        match rule {
            Rule::free_coord => {
                let name = self.ident(it.next().expect("name"));
                let initial = it.next().map(|e| self.expr(e));
                Amount::Free { name, initial }
            }
            Rule::measured_coord => Amount::Measured {
                name: self.ident(it.next().expect("name")),
            },
            Rule::driven_coord => {
                let name = self.ident(it.next().expect("name"));
                Amount::Driven {
                    name,
                    value: self.expr(it.next().expect("value")),
                }
            }
            Rule::fixed_amount => Amount::Fixed(self.expr(it.next().expect("value"))),
            Rule::by_amount => Amount::By(self.expr(it.next().expect("value"))),
            Rule::coord_use => match it.next() {
                Some(id) => Amount::Use(self.ident(id)),
                None => Amount::Use(self.ident(pair_for_use)),
            },
            r => unreachable!("amount rule {r:?}"),
        }
    }

    fn axis(&self, p: Pair<Rule>) -> AxisSpec {
        let inner = p.into_inner().next().expect("axis");
        match inner.as_rule() {
            Rule::axis_name => self.axis_name(inner),
            Rule::axis_vector => {
                let span = self.span(&inner);
                let items = inner.into_inner().map(|e| self.expr(e)).collect();
                AxisSpec::Vector(Expr {
                    kind: ExprKind::List { items, unit: None },
                    span,
                })
            }
            _ => AxisSpec::Vector(self.expr(inner)),
        }
    }

    fn axis_name(&self, p: Pair<Rule>) -> AxisSpec {
        let s = p.as_str();
        let negative = s.starts_with('-');
        let index = match s.trim_start_matches('-') {
            "x" => 0,
            "y" => 1,
            _ => 2,
        };
        AxisSpec::Named {
            index,
            negative,
            span: self.span(&p),
        }
    }

    fn shorthand(&self, p: Pair<Rule>) -> Shorthand {
        let span = self.span(&p);
        let mut it = p.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut args = Vec::new();
        for a in it {
            if a.as_rule() != Rule::sh_arg {
                continue;
            }
            let mut ai = a.into_inner();
            let first = ai.next().expect("arg");
            match first.as_rule() {
                Rule::axis_name => args.push(ShArg::Axis(self.axis_name(first))),
                Rule::ident => {
                    let name = self.ident(first);
                    let initial = ai.next().map(|e| self.expr(e));
                    args.push(ShArg::Coord { name, initial });
                }
                _ => args.push(ShArg::Expr(self.expr(first))),
            }
        }
        Shorthand { name, args, span }
    }

    fn element(&self, pair: Pair<Rule>) -> ElementDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut paths = Vec::new();
        let mut laws = Vec::new();
        let mut props = Vec::new();
        for p in it {
            let pspan = self.span(&p);
            match p.as_rule() {
                Rule::path => {
                    let mut points = Vec::new();
                    for pt in p.into_inner() {
                        if pt.as_rule() != Rule::path_point {
                            continue;
                        }
                        let ptspan = self.span(&pt);
                        let mut pi = pt.into_inner();
                        let body = self.ident(pi.next().expect("body"));
                        let location = self.expr(pi.next().expect("location"));
                        let when = pi.next().map(|w| self.expr(w));
                        points.push(PathPoint {
                            body,
                            location,
                            when,
                            span: ptspan,
                        });
                    }
                    paths.push((points, pspan));
                }
                Rule::element_law => {
                    let call = p.into_inner().next().expect("call");
                    let cspan = self.span(&call);
                    let mut ci = call.into_inner();
                    let func = self.ident(ci.next().expect("fn"));
                    let args = ci
                        .filter(|a| a.as_rule() == Rule::arg)
                        .map(|a| self.arg(a))
                        .collect();
                    laws.push(LawCall {
                        func,
                        args,
                        span: cspan,
                    });
                }
                Rule::element_prop => props.push(self.prop(p)),
                _ => {}
            }
        }
        ElementDef {
            name,
            paths,
            laws,
            props,
            span,
        }
    }

    fn arg(&self, a: Pair<Rule>) -> Arg {
        let mut name = None;
        let mut value = None;
        for p in a.into_inner() {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::expr => value = Some(self.expr(p)),
                _ => {}
            }
        }
        Arg {
            name,
            value: value.expect("argument value"),
        }
    }

    fn unit(&self, pair: Pair<Rule>) -> Unit {
        let span = self.span(&pair);
        let mut factors = Vec::new();
        let mut divide = false;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::unit_mul => divide = false,
                Rule::unit_div => divide = true,
                Rule::unit_first | Rule::unit_next => {
                    let fspan = self.span(&p);
                    let mut fi = p.into_inner();
                    let name = fi.next().expect("unit name").as_str().to_string();
                    let power = fi
                        .next()
                        .and_then(|pw| pw.into_inner().next())
                        .and_then(|i| i.as_str().parse::<i32>().ok())
                        .unwrap_or(1);
                    factors.push(UnitFactor {
                        name,
                        power,
                        divide,
                        span: fspan,
                    });
                }
                _ => {}
            }
        }
        Unit { factors, span }
    }

    fn expr(&self, pair: Pair<Rule>) -> Expr {
        debug_assert_eq!(pair.as_rule(), Rule::expr);
        pratt()
            .map_primary(|p| self.postfixed(p))
            .map_prefix(|op, rhs| {
                let span = self.span(&op).to(rhs.span);
                let op = if op.as_rule() == Rule::neg {
                    UnaryOp::Neg
                } else {
                    UnaryOp::Not
                };
                Expr {
                    kind: ExprKind::Unary {
                        op,
                        operand: Box::new(rhs),
                    },
                    span,
                }
            })
            .map_infix(|lhs, op, rhs| {
                let span = lhs.span.to(rhs.span);
                let op = match op.as_rule() {
                    Rule::add => BinaryOp::Add,
                    Rule::sub => BinaryOp::Sub,
                    Rule::mul => BinaryOp::Mul,
                    Rule::div => BinaryOp::Div,
                    Rule::pow => BinaryOp::Pow,
                    Rule::lt => BinaryOp::Lt,
                    Rule::le => BinaryOp::Le,
                    Rule::gt => BinaryOp::Gt,
                    Rule::ge => BinaryOp::Ge,
                    Rule::eq => BinaryOp::Eq,
                    Rule::ne => BinaryOp::Ne,
                    Rule::and_op => BinaryOp::And,
                    Rule::or_op => BinaryOp::Or,
                    r => unreachable!("infix rule {r:?}"),
                };
                Expr {
                    kind: ExprKind::Binary {
                        op,
                        lhs: Box::new(lhs),
                        rhs: Box::new(rhs),
                    },
                    span,
                }
            })
            .parse(pair.into_inner())
    }

    fn postfixed(&self, pair: Pair<Rule>) -> Expr {
        let mut it = pair.into_inner();
        let mut e = self.primary(it.next().expect("primary"));
        for f in it {
            let field = self.ident(f.into_inner().next().expect("field name"));
            let span = e.span.to(field.span);
            e = Expr {
                kind: ExprKind::Field {
                    base: Box::new(e),
                    field,
                },
                span,
            };
        }
        e
    }

    fn primary(&self, p: Pair<Rule>) -> Expr {
        let mut span = self.span(&p);
        // Without its optional unit, a quantity, list or call ends at its last
        // character, not after the blanks the parser skipped looking for one.
        let (text, lo, file) = (p.as_str(), span.lo as usize, self.file);
        let closing = |close: char| {
            let end = text.rfind(close).map_or(text.len(), |i| i + 1);
            Span::new(file, lo, lo + end)
        };
        let kind = match p.as_rule() {
            Rule::quantity => {
                let mut it = p.into_inner();
                let num = it.next().expect("number");
                let text = num.as_str().to_string();
                // The grammar admits only digits, a point and an exponent; a
                // literal too large for f64 parses to infinity and is reported
                // by the checker as not finite.
                let value = text.parse::<f64>().unwrap_or(f64::INFINITY);
                let unit = it.next().map(|u| self.unit(u));
                if unit.is_none() {
                    span = self.span(&num);
                }
                ExprKind::Number { value, text, unit }
            }
            Rule::bool_lit => ExprKind::Bool(p.as_str() == "true"),
            Rule::ident => ExprKind::Name(self.ident(p)),
            Rule::paren => {
                ExprKind::Paren(Box::new(self.expr(p.into_inner().next().expect("inner"))))
            }
            Rule::list => {
                let mut items = Vec::new();
                let mut unit = None;
                for q in p.into_inner() {
                    match q.as_rule() {
                        Rule::expr => items.push(self.expr(q)),
                        Rule::unit => unit = Some(self.unit(q)),
                        _ => {}
                    }
                }
                if unit.is_none() {
                    span = closing(']');
                }
                ExprKind::List { items, unit }
            }
            Rule::call => {
                let mut it = p.into_inner();
                let func = self.ident(it.next().expect("fn"));
                let mut args = Vec::new();
                let mut unit = None;
                for q in it {
                    match q.as_rule() {
                        Rule::arg => args.push(self.arg(q)),
                        Rule::unit => unit = Some(self.unit(q)),
                        _ => {}
                    }
                }
                if unit.is_none() {
                    span = closing(')');
                }
                ExprKind::Call { func, args, unit }
            }
            Rule::if_expr => {
                let mut exprs = Vec::new();
                let mut nested = None;
                for q in p.into_inner() {
                    match q.as_rule() {
                        Rule::expr => exprs.push(self.expr(q)),
                        Rule::if_expr => nested = Some(self.primary(q)),
                        _ => {}
                    }
                }
                let mut exprs = exprs.into_iter();
                let cond = exprs.next().expect("condition");
                let then = exprs.next().expect("then");
                let otherwise = nested.or_else(|| exprs.next()).expect("else");
                ExprKind::If {
                    cond: Box::new(cond),
                    then: Box::new(then),
                    otherwise: Box::new(otherwise),
                }
            }
            Rule::postfixed => return self.postfixed(p),
            Rule::expr => return self.expr(p),
            r => unreachable!("primary rule {r:?}"),
        };
        Expr { kind, span }
    }
}

fn motion_kind(s: &str) -> MotionKind {
    if s == "rotate" {
        MotionKind::Rotate
    } else {
        MotionKind::Translate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SourceMap;

    fn parse(text: &str) -> (File, Vec<Diagnostic>, SourceMap) {
        let mut sm = SourceMap::new();
        let f = sm.add("t.hil", text);
        let (file, diags) = parse_file(f, text);
        (file, diags, sm)
    }

    fn expr_str(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Number { text, unit, .. } => match unit {
                Some(u) => format!(
                    "{text}[{}]",
                    u.factors
                        .iter()
                        .map(|f| format!(
                            "{}{}^{}",
                            if f.divide { "/" } else { "" },
                            f.name,
                            f.power
                        ))
                        .collect::<String>()
                ),
                None => text.clone(),
            },
            ExprKind::Bool(b) => b.to_string(),
            ExprKind::Name(i) => i.name.clone(),
            ExprKind::List { items, unit } => format!(
                "[{}]{}",
                items.iter().map(expr_str).collect::<Vec<_>>().join(","),
                unit.as_ref()
                    .map(|u| format!(
                        "[{}]",
                        u.factors
                            .iter()
                            .map(|f| format!("{}^{}", f.name, f.power))
                            .collect::<String>()
                    ))
                    .unwrap_or_default()
            ),
            ExprKind::Call { func, args, .. } => {
                format!(
                    "{}({})",
                    func.name,
                    args.iter()
                        .map(|a| expr_str(&a.value))
                        .collect::<Vec<_>>()
                        .join(",")
                )
            }
            ExprKind::Field { base, field } => format!("{}.{}", expr_str(base), field.name),
            ExprKind::Unary { op, operand } => format!(
                "({}{})",
                if *op == UnaryOp::Neg { "-" } else { "not " },
                expr_str(operand)
            ),
            ExprKind::Binary { op, lhs, rhs } => {
                format!("({} {} {})", expr_str(lhs), op.symbol(), expr_str(rhs))
            }
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                format!(
                    "if {} {{{}}} else {{{}}}",
                    expr_str(cond),
                    expr_str(then),
                    expr_str(otherwise)
                )
            }
            ExprKind::Paren(e) => expr_str(e),
        }
    }

    fn pe(text: &str) -> String {
        let mut sm = SourceMap::new();
        let f = sm.add("e", text);
        match parse_expr(f, text) {
            Ok(e) => expr_str(&e),
            Err(d) => format!("error: {}", d.message),
        }
    }

    #[test]
    fn precedence_and_units() {
        assert_eq!(pe("1 + 2 * 3"), "(1 + (2 * 3))");
        assert_eq!(pe("-x^2"), "(-(x ^ 2))");
        assert_eq!(pe("2^-1"), "(2 ^ (-1))");
        assert_eq!(pe("a^b^c"), "(a ^ (b ^ c))");
        assert_eq!(pe("9.81 m/s^2"), "9.81[m^1/s^2]");
        assert_eq!(pe("5 N*s/m"), "5[N^1s^1/m^1]");
        assert_eq!(pe("2 m * width"), "(2[m^1] * width)");
        assert_eq!(
            pe("45 deg * (1 - cos(pi * t / 10 s))"),
            "(45[deg^1] * (1 - cos(((pi * t) / 10[s^1]))))"
        );
        assert_eq!(pe("not a < b and c"), "((not (a < b)) and c)");
        assert_eq!(
            pe("if x > 0 m { 1 } else { 2 }"),
            "if (x > 0[m^1]) {1} else {2}"
        );
        assert_eq!(
            pe("if a { 1 } else if b { 2 } else { 3 }"),
            "if a {1} else {if b {2} else {3}}"
        );
        assert_eq!(pe("[0, -1, 0] m"), "[0,(-1),0][m^1]");
        assert_eq!(pe("femur.greater_trochanter"), "femur.greater_trochanter");
        assert_eq!(pe("v.x + 1e-3 m"), "(v.x + 1e-3[m^1])");
        assert_eq!(pe("50deg"), "50[deg^1]");
        assert_eq!(pe("diag(1, 2, 3) kg*m^2"), "diag(1,2,3)");
        assert!(
            pe("1 +").starts_with("error: expected an expression"),
            "{}",
            pe("1 +")
        );
        assert!(pe("1 2").starts_with("error: expected"), "{}", pe("1 2"));
        assert!(
            pe("1 +").ends_with("found the end of the value"),
            "{}",
            pe("1 +")
        );
    }

    #[test]
    fn a_whole_model_parses() {
        let (file, diags, _) = parse(
            r#"
import "stdlib/ligaments.hil";
param body_mass = 80 kg;
fn neck_point(ccd: angle, neck_length: length) -> length3 {
  let s = sin(ccd);
  [neck_length * s, -neck_length * cos(ccd), 0 m]
}
model pendulum {
  gravity [0, -9.81, 0] m/s^2;
  body bob { mass 1 kg; com [0, -1, 0] m; inertia diag(0, 0, 0) kg*m^2; marker tip [0, -1, 0] m; }
  joint pivot: ground -> bob {
    parent at [0, 0, 0] m orient xyz [0, 0, 0] deg;
    rotate z free theta = 30 deg;
    translate [1, 0, 0] measured z1;
    rotate x fixed 10 deg;
    driven q3 = 0.5 * t / 1 s;
    rotate y by 0.1 * q3;
  }
  joint ankle: ground -> tibia = universal(z, x, ankle_flex, ankle_add) { parent at [0, 0, 0] m; }
  rig thr on pivot { position theta; force z1; torque_feedback; dislocation 3 mm; }
  loop sagittal: ground -> bob { hold translate z; hold rotate x; }
  loop s2: ground -> bob = planar(z);
  muscle_stress 1.0 MPa;
  muscle m1 { path bob [0, 0, 0] m, ground [0, 1, 0] m when theta < -80 deg; pcsa 13.7 cm^2; }
  ligament pcl { path bob [0, 0, 0] m, ground [0, 1, 0] m; ref_strain -0.24; law blankevoort(stiffness = 9000 N, spread = 0.03, damping = 3 N*s/m); }
  contact seat: bob.tip on plane ground [0, 0.48, 0] m normal [0, 1, 0] { stiffness 2e5 N/m; damping 2e3 N*s/m; smoothing 2 mm; }
  motion knee_bend "data/knee_bend.mot" { ankle_flex = ankle_angle_r deg; knee_flex = -knee_angle_r deg; smooth 6 Hz; }
  scenario s { inverse motion knee_bend; step 1 ms; cycle 8 ms; rig thr; integrator euler; initial theta = 5 deg; set body_mass = 70 kg; forward for 10 s; }
  output hip_force = reaction(pivot) in bob;
  output angle = theta;
}
"#,
        );
        assert!(diags.is_empty(), "{diags:?}");
        assert_eq!(file.items.len(), 4);
        let Item::Model(m) = &file.items[3] else {
            panic!("model expected")
        };
        assert_eq!(m.items.len(), 15);
        let ModelItem::Joint(j) = &m.items[2] else {
            panic!("joint expected")
        };
        assert_eq!(j.stmts.len(), 6);
        assert!(matches!(
            &j.stmts[5],
            JointStmt::Motion(MotionStmt {
                amount: Amount::By(_),
                ..
            })
        ));
        assert!(matches!(
            &j.stmts[4],
            JointStmt::Coord {
                amount: Amount::Driven { .. },
                ..
            }
        ));
    }

    #[test]
    fn every_broken_item_is_reported_and_the_rest_parses() {
        let (file, diags, sm) = parse(
            "model m {\n  body a { mass 1 kg }\n  body b { mass 2 kg; }\n  joint j: ground -> b { rotate z free q = ; }\n  body c { mass 3 kg; }\n}\nparam p = 1 m\n",
        );
        assert_eq!(diags.len(), 3, "{diags:#?}");
        assert!(
            diags[0].message.contains("expected `;`"),
            "{}",
            diags[0].message
        );
        let (line, _) = sm
            .file(diags[1].span.file)
            .line_col(diags[1].span.lo as usize);
        assert_eq!(line, 4);
        let Item::Model(m) = &file.items[0] else {
            panic!()
        };
        assert_eq!(m.items.len(), 2, "bodies b and c survive");
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let text = format!("param p = {}1{};", "(".repeat(5000), ")".repeat(5000));
        let (_, diags, _) = parse(&text);
        assert_eq!(diags.len(), 1);
        assert_eq!(diags[0].code, codes::TOO_DEEP);
    }

    #[test]
    fn long_operator_chains_are_an_error_not_a_crash() {
        for text in [
            format!("param p = 2{};", "^2".repeat(100_000)),
            format!("param p = {}1;", "- ".repeat(100_000)),
            format!("param p = {}true;", "not ".repeat(100_000)),
            format!("param p = {}1{};", "-(".repeat(40), ")".repeat(40)),
        ] {
            let (_, diags, _) = parse(&text);
            if text.contains("-(") {
                assert!(diags.is_empty(), "{diags:?}");
            } else {
                assert_eq!(diags.len(), 1, "{diags:?}");
                assert_eq!(diags[0].code, codes::TOO_DEEP);
            }
        }
        // Long chains that do not nest are fine.
        let (_, diags, _) = parse(&format!("param p = 1{};", " - 1".repeat(10_000)));
        assert!(diags.is_empty(), "{diags:?}");
    }

    #[test]
    fn a_vector_axis_is_followed_by_its_coordinate() {
        let (file, diags, _) = parse(
            "model m { joint j: ground -> b { free q5; rotate [1, 1, 0] q5; translate [0, 1, 0] * 2 fixed 1 m; } }",
        );
        assert!(diags.is_empty(), "{diags:?}");
        let Some(Item::Model(m)) = file.items.first() else {
            panic!("a model")
        };
        let Some(ModelItem::Joint(j)) = m.items.first() else {
            panic!("a joint")
        };
        let motions: Vec<&MotionStmt> = j
            .stmts
            .iter()
            .filter_map(|s| {
                if let JointStmt::Motion(m) = s {
                    Some(m)
                } else {
                    None
                }
            })
            .collect();
        assert!(matches!(
            &motions[0].axis,
            AxisSpec::Vector(Expr {
                kind: ExprKind::List { unit: None, .. },
                ..
            })
        ));
        assert!(matches!(&motions[0].amount, Amount::Use(id) if id.name == "q5"));
        assert!(matches!(
            &motions[1].axis,
            AxisSpec::Vector(Expr {
                kind: ExprKind::Binary { .. },
                ..
            })
        ));
    }

    #[test]
    fn a_byte_order_mark_at_the_start_is_skipped() {
        let text = "\u{feff}model m {\n  body a { mass 1 kg; }\n}\n";
        let (file, diags, _) = parse(text);
        assert!(diags.is_empty(), "{diags:?}");
        assert!(matches!(&file.items[..], [Item::Model(m)] if m.name.name == "m"));
        // A mistake on the first line is located as if the mark were not there.
        let text = "\u{feff}param p = 1 +;";
        let (_, diags, sm) = parse(text);
        let rendered = crate::diag::render_all(&diags, &sm);
        assert!(rendered.contains(" --> t.hil:1:14\n"), "{rendered}");
        assert!(rendered.contains("1 | param p = 1 +;\n"), "{rendered}");
        // Elsewhere it is not whitespace.
        let (_, diags, _) = parse("param p = 1;\n\u{feff}param q = 2;");
        assert_eq!(diags.len(), 1);
    }

    #[test]
    fn a_name_that_is_not_ascii_is_reported_at_the_name() {
        let text = "model m {\n  body fémur { mass 1 kg; } // café\n  param s = 5 µm;\n}\n";
        let (_, diags, sm) = parse(text);
        let found: Vec<(&str, &str, &str)> = diags
            .iter()
            .map(|d| {
                (
                    d.code,
                    sm.text(d.span),
                    d.hints.first().map(String::as_str).unwrap_or(""),
                )
            })
            .collect();
        assert_eq!(
            found,
            [
                (
                    codes::IDENTIFIER,
                    "fémur",
                    "identifiers are ASCII letters, digits and `_`; try `femur`"
                ),
                (
                    codes::IDENTIFIER,
                    "µm",
                    "identifiers are ASCII letters, digits and `_`; try `um`"
                ),
            ]
        );
        assert_eq!(
            diags[0].message,
            "expected an ASCII identifier, found `fémur`"
        );
        // Inside a string or a comment anything goes.
        let (_, diags, _) = parse("import \"café.hil\"; /* ü */ // ß\n");
        assert!(diags.is_empty(), "{diags:?}");
    }

    #[test]
    fn ascii_spellings() {
        assert_eq!(ascii_spelling("fémur"), "femur");
        assert_eq!(ascii_spelling("Übergang"), "Ubergang");
        assert_eq!(ascii_spelling("straße"), "strasse");
        assert_eq!(ascii_spelling("θ_knee"), "theta_knee");
        assert_eq!(ascii_spelling("Ωx"), "Omegax");
        assert_eq!(ascii_spelling("a→b"), "a_b");
        assert_eq!(ascii_spelling("²x"), "_x");
    }

    #[test]
    fn unclosed_model_is_reported() {
        let (_, diags, _) = parse("model m {\n body a { mass 1 kg; }\n");
        assert_eq!(diags.len(), 1);
        assert!(diags[0].message.contains("end of the file"));
    }
}
