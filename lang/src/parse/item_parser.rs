//! The driver: items parsed one by one, top level and inside a `model`
//! block, resynchronising after a broken item.

use super::ascii::non_ascii_names;
use super::conv::Conv;
use super::{BOM, HilParser, Rule};
use crate::ast::*;
use crate::diag::{Diagnostic, codes};
use crate::source::{FileId, Span};
use pest::Parser;

pub(super) struct ItemParser<'t> {
    pub(super) file: FileId,
    pub(super) text: &'t str,
    pub(super) diags: Vec<Diagnostic>,
}

impl<'t> ItemParser<'t> {
    pub(super) fn with_base(&self, base: usize) -> Conv {
        Conv {
            file: self.file,
            base,
        }
    }

    /// Skips whitespace and comments from `pos`.
    pub(super) fn skip_trivia(&self, pos: usize) -> usize {
        match HilParser::parse(Rule::trivia, &self.text[pos..]) {
            Ok(mut pairs) => pos + pairs.next().map(|p| p.as_span().end()).unwrap_or(0),
            Err(_) => pos,
        }
    }

    pub(super) fn top_items(&mut self) -> Vec<Item> {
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
    pub(super) fn model_items(&mut self, start: usize) -> (Vec<ModelItem>, usize) {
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
    pub(super) fn recover(&self, pos: usize, top: bool) -> usize {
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
    pub(super) fn item_error(&mut self, lo: usize, hi: usize, e: &pest::error::Error<Rule>) {
        let names = non_ascii_names(self.file, self.text, lo, hi.max(lo));
        if names.is_empty() {
            let d = self.syntax_error(lo, e);
            self.diags.push(d);
        } else {
            self.diags.extend(names);
        }
    }
}
