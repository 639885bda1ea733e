//! Pest pairs → syntax tree: the converter, names and strings, and the
//! top-level items (`import`, `param`, `fn`, `table`; the last three also
//! inside a model).

use super::Rule;
use crate::ast::*;
use crate::source::{FileId, Span};
use pest::iterators::Pair;

/// Converts pairs of a parse that started at byte `base` of the file.
pub(super) struct Conv {
    pub(super) file: FileId,
    pub(super) base: usize,
}

impl Conv {
    pub(super) fn span(&self, pair: &Pair<Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.file, self.base + s.start(), self.base + s.end())
    }

    pub(super) fn ident(&self, pair: Pair<Rule>) -> Ident {
        Ident {
            name: pair.as_str().to_string(),
            span: self.span(&pair),
        }
    }

    pub(super) fn string(&self, pair: Pair<Rule>) -> StrLit {
        let span = self.span(&pair);
        let body = pair
            .into_inner()
            .next()
            .map(|p| p.as_str().to_string())
            .unwrap_or_default();
        StrLit { value: body, span }
    }

    pub(super) fn top_item(&self, pair: Pair<Rule>) -> Item {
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

    pub(super) fn param(&self, pair: Pair<Rule>) -> ParamDef {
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

    pub(super) fn fn_def(&self, pair: Pair<Rule>) -> FnDef {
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

    pub(super) fn table(&self, pair: Pair<Rule>) -> TableDef {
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

    pub(super) fn type_name(&self, pair: Pair<Rule>) -> TypeName {
        let span = self.span(&pair);
        match pair.into_inner().next() {
            Some(u) if u.as_rule() == Rule::unit => TypeName::Unit(self.unit(u)),
            _ => TypeName::One(span),
        }
    }
}
