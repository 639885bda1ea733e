//! Names: parameters, locals, coordinates, time and the other symbols of
//! the model, frames, and lookups of a name of one kind.

use super::Ctx;
use crate::ast::Ident;
use crate::check::{Checker, R, Sym};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::units::{Dim, lookup_unit};

impl<'a> Checker<'a> {
    pub(crate) fn name(&mut self, id: &'a Ident, cx: &Ctx) -> R {
        let name = id.name.as_str();
        if let Some(l) = cx.locals.iter().rev().find(|l| l.name == name) {
            let ty = l.ty?;
            let r = self.te(Ex::Local(l.slot), ty, id.span)?;
            self.set_kind(r.id, l.kind);
            return Some(r);
        }
        match name {
            "t" => {
                if cx.in_fn || cx.in_param {
                    let (what, fix) = if cx.in_fn {
                        ("a function", "pass the time in as an argument")
                    } else {
                        (
                            "a parameter",
                            "a parameter is a constant; use `t` in a `driven` coordinate or a `by` amount",
                        )
                    };
                    self.error(
                        Diagnostic::error(
                            codes::NOT_CONSTANT,
                            id.span,
                            format!("{what} cannot depend on the time `t`"),
                        )
                        .label("time used here")
                        .hint(fix),
                    );
                    return None;
                }
                return self.te(Ex::Time, Ty::scalar(Dim::TIME), id.span);
            }
            "pi" => {
                return self.te(
                    Ex::Num(std::f64::consts::PI),
                    Ty::scalar(Dim::NONE),
                    id.span,
                );
            }
            "ground" => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        "expected a value, found the frame `ground`",
                    )
                    .label("a frame, not a value"),
                );
                return None;
            }
            _ => {}
        }
        let Some(entry) = self.scope.get(name).copied() else {
            return self.unknown_value(id, cx);
        };
        match entry.sym {
            Sym::Param(p) => {
                let ty = self.params.get(p.index())?.ty?;
                self.te(Ex::Param(p), ty, id.span)
            }
            Sym::Coord(c) => {
                if cx.in_fn || cx.in_param {
                    let (what, fix) = if cx.in_fn {
                        ("a function", format!("pass `{name}` in as an argument"))
                    } else {
                        ("a parameter", "a parameter is a constant; use coordinates in `by` amounts, path points and outputs".to_string())
                    };
                    self.error(
                        Diagnostic::error(
                            codes::NOT_CONSTANT,
                            id.span,
                            format!("{what} cannot depend on the coordinate `{name}`"),
                        )
                        .label("coordinate used here")
                        .hint(fix),
                    );
                    return None;
                }
                let dim = self.coords.get(c.index())?.dim?;
                self.coord_uses.push(c);
                self.te(Ex::Coord(c), Ty::scalar(dim), id.span)
            }
            Sym::Fn(_) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a value, found the function `{name}`"),
                    )
                    .label("a function")
                    .hint(format!("call it: `{name}(…)`")),
                );
                None
            }
            Sym::Table(_) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a value, found the table `{name}`"),
                    )
                    .label("a table")
                    .hint(format!(
                        "spline one of its columns: `spline({name}.COLUMN, x)`"
                    )),
                );
                None
            }
            other => {
                let mut d = Diagnostic::error(
                    codes::WRONG_KIND,
                    id.span,
                    format!("expected a value, found the {} `{name}`", other.kind()),
                )
                .label(format!("a {}", other.kind()))
                .note(entry.span, "defined here");
                d = match other {
                    Sym::Body(_) => d.hint(format!("a point of a body is a marker, `{name}.MARKER`, or `position({name}, [x, y, z] m)` in an output")),
                    Sym::Joint(_) => d.hint(format!("in an output, `reaction({name})` is the joint's reaction force")),
                    Sym::Muscle(_) | Sym::Ligament(_) => d.hint(format!("in an output, `force({name})` is its tension")),
                    _ => d,
                };
                self.error(d);
                None
            }
        }
    }

    fn unknown_value(&mut self, id: &Ident, cx: &Ctx) -> R {
        let locals: Vec<&str> = cx.locals.iter().map(|l| l.name.as_str()).collect();
        let mut extra: Vec<&'a str> = vec!["t", "pi"];
        if cx.in_fn || cx.in_param {
            extra.clear();
            extra.push("pi");
        }
        let mut cands = self.names_where(|s| matches!(s, Sym::Param(_) | Sym::Coord(_)));
        cands.extend(extra);
        let mut all: Vec<&str> = cands.clone();
        all.extend(locals.iter().copied());
        let mut d = Diagnostic::error(
            codes::UNKNOWN_NAME,
            id.span,
            format!("unknown name `{}`", id.name),
        )
        .label("not found in this model");
        if let Some(s) = suggest(&id.name, all.iter().copied()) {
            d = d.hint(format!("did you mean `{s}`?"));
        } else if lookup_unit(&id.name).is_some() {
            d = d.hint(format!(
                "`{}` is a unit; write it after a number, e.g. `1 {}`",
                id.name, id.name
            ));
        }
        self.error(d);
        None
    }

    /// A frame name: `ground` or a body.
    pub(crate) fn frame(&mut self, id: &Ident) -> Option<FrameRef> {
        if id.name == "ground" {
            return Some(FrameRef::Ground);
        }
        match self.scope.get(id.name.as_str()).map(|e| (e.sym, e.span)) {
            Some((Sym::Body(b), _)) => Some(FrameRef::Body(b)),
            Some((other, at)) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        id.span,
                        format!("expected a body, found the {} `{}`", other.kind(), id.name),
                    )
                    .label("not a body")
                    .note(at, "defined here"),
                );
                None
            }
            None => {
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    id.span,
                    format!("unknown body `{}`", id.name),
                )
                .label("no body of this name");
                if let Some(s) =
                    self.suggestion(&id.name, &["ground"], |s| matches!(s, Sym::Body(_)))
                {
                    d = d.hint(s);
                } else {
                    d = d.hint(format!(
                        "declare it: `body {} {{ mass …; inertia …; }}`",
                        id.name
                    ));
                }
                self.error(d);
                None
            }
        }
    }

    /// A name that must be of one kind (`kind` names it for messages).
    pub(crate) fn lookup_kind<T>(
        &mut self,
        id: &Ident,
        kind: &str,
        pick: impl Fn(Sym) -> Option<T>,
    ) -> Option<T> {
        match self.scope.get(id.name.as_str()).map(|e| (e.sym, e.span)) {
            Some((s, at)) => match pick(s) {
                Some(t) => Some(t),
                None => {
                    self.error(
                        Diagnostic::error(
                            codes::WRONG_KIND,
                            id.span,
                            format!("expected a {kind}, found the {} `{}`", s.kind(), id.name),
                        )
                        .label(format!("not a {kind}"))
                        .note(at, "defined here"),
                    );
                    None
                }
            },
            None => {
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    id.span,
                    format!("unknown {kind} `{}`", id.name),
                )
                .label("not found");
                if let Some(s) = self.suggestion(&id.name, &[], |s| pick(s).is_some()) {
                    d = d.hint(s);
                }
                self.error(d);
                None
            }
        }
    }
}
