//! Calls: arguments bound to parameters, user functions typed against
//! their signatures.

use super::Ctx;
use super::builtins::builtin;
use crate::ast::{self, Ident};
use crate::check::{Checker, QUERIES, R, Sym, builtin_names};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;

impl<'a> Checker<'a> {
    pub(super) fn call(
        &mut self,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let name = func.name.as_str();
        if let Some(b) = builtin(name) {
            return self.builtin(b, func, args, span, cx, d);
        }
        if name == "spline" {
            return self.spline(func, args, span, cx, d);
        }
        if QUERIES.contains(&name) {
            if !cx.queries {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        func.span,
                        format!("`{name}(…)` is only available in an `output`"),
                    )
                    .label("a quantity of the running simulation")
                    .hint(format!("record it with `output NAME = {name}(…);`")),
                );
                return None;
            }
            return self.query(func, args, span, cx, d);
        }
        match self.scope.get(name).map(|e| (e.sym, e.span)) {
            Some((Sym::Fn(f), _)) => self.user_call(f, func, args, span, cx, d),
            Some((other, at)) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        func.span,
                        format!("expected a function, found the {} `{name}`", other.kind()),
                    )
                    .label("not a function")
                    .note(at, "defined here"),
                );
                None
            }
            None => {
                let mut cands = self.names_where(|s| matches!(s, Sym::Fn(_)));
                cands.extend(builtin_names().iter().copied());
                if cx.queries {
                    cands.extend(QUERIES.iter().copied());
                }
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    func.span,
                    format!("unknown function `{name}`"),
                )
                .label("not found");
                if let Some(s) = suggest(name, cands.iter().copied()) {
                    diag = diag.hint(format!("did you mean `{s}`?"));
                } else if name == "blankevoort" || name == "linear_spring" {
                    diag = diag.hint(
                        "it is in the standard library: add `import \"stdlib/ligaments.hil\";`",
                    );
                }
                self.error(diag);
                None
            }
        }
    }

    /// Matches call arguments to parameters: positional first, then by name.
    /// Returns, per parameter from `skip` on, the argument given for it.
    pub(crate) fn bind_args(
        &mut self,
        fname: &str,
        params: &[(String, Option<Ty>, Span)],
        skip: usize,
        args: &'a [ast::Arg],
        span: Span,
        decl: Span,
    ) -> Option<Vec<&'a ast::Arg>> {
        let rest = params.get(skip..).unwrap_or(&[]);
        let mut bound: Vec<Option<&'a ast::Arg>> = vec![None; rest.len()];
        let mut ok = true;
        let mut seen_named = false;
        let mut pos = 0;
        for a in args {
            match &a.name {
                None => {
                    if seen_named {
                        self.error(
                            Diagnostic::error(
                                codes::ARGUMENTS,
                                a.value.span,
                                "expected a named argument, found a positional one",
                            )
                            .label("after a named argument")
                            .hint("give positional arguments first"),
                        );
                        ok = false;
                        continue;
                    }
                    if pos >= rest.len() {
                        self.error(
                            Diagnostic::error(
                                codes::ARGUMENTS,
                                a.value.span,
                                format!(
                                    "`{fname}` takes {} argument{}, found {}",
                                    rest.len(),
                                    if rest.len() == 1 { "" } else { "s" },
                                    args.len()
                                ),
                            )
                            .label("one too many")
                            .note(decl, "declared here"),
                        );
                        return None;
                    }
                    bound[pos] = Some(a);
                    pos += 1;
                }
                Some(n) => {
                    seen_named = true;
                    match rest.iter().position(|(p, _, _)| *p == n.name) {
                        Some(i) if bound[i].is_some() => {
                            self.error(
                                Diagnostic::error(
                                    codes::ARGUMENTS,
                                    n.span,
                                    format!("argument `{}` given twice", n.name),
                                )
                                .label("second time"),
                            );
                            ok = false;
                        }
                        Some(i) => bound[i] = Some(a),
                        None => {
                            let supplied = params
                                .get(..skip)
                                .unwrap_or(&[])
                                .iter()
                                .any(|(p, _, _)| *p == n.name);
                            let mut diag = Diagnostic::error(
                                codes::ARGUMENTS,
                                n.span,
                                format!("`{fname}` has no parameter `{}`", n.name),
                            )
                            .label("unknown argument")
                            .note(decl, "declared here");
                            if supplied {
                                diag = diag.hint(format!(
                                    "`{}` is supplied by the compiler from the element's state",
                                    n.name
                                ));
                            } else if let Some(s) =
                                suggest(&n.name, rest.iter().map(|(p, _, _)| p.as_str()))
                            {
                                diag = diag.hint(format!("did you mean `{s}`?"));
                            }
                            self.error(diag);
                            ok = false;
                        }
                    }
                }
            }
        }
        let missing: Vec<&str> = rest
            .iter()
            .zip(&bound)
            .filter(|(_, b)| b.is_none())
            .map(|((p, _, _), _)| p.as_str())
            .collect();
        if !missing.is_empty() && ok {
            let list: Vec<String> = missing.iter().map(|m| format!("`{m}`")).collect();
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!(
                        "`{fname}` is missing the argument{} {}",
                        if missing.len() == 1 { "" } else { "s" },
                        list.join(", ")
                    ),
                )
                .label(format!(
                    "{} argument{} given, {} expected",
                    args.len(),
                    if args.len() == 1 { "" } else { "s" },
                    rest.len()
                ))
                .note(decl, "declared here")
                .hint(format!(
                    "add {}",
                    missing
                        .iter()
                        .map(|m| format!("`{m} = …`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
            );
            return None;
        }
        if !ok {
            return None;
        }
        bound.into_iter().collect()
    }

    fn user_call(
        &mut self,
        f: FnId,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        let params = self.fns.get(f.index())?.params.clone();
        let decl = self.fns[f.index()].def.name.span;
        let bound = self.bind_args(&func.name, &params, 0, args, span, decl);
        let Some(bound) = bound else {
            for a in args {
                let _ = self.lower_at(&a.value, cx, d);
            }
            return None;
        };
        let mut ids = Vec::with_capacity(bound.len());
        let mut ok = true;
        let def = self.fns[f.index()].def;
        for (i, (a, (pname, pty, _))) in bound.iter().zip(&params).enumerate() {
            let r = self.lower_at(&a.value, cx, d);
            let Some(pty) = pty else {
                ok = false;
                continue;
            };
            let tyname = def
                .params
                .get(i)
                .map(|p| self.text(p.ty.span()))
                .unwrap_or("");
            let label = format!("expected {tyname} for `{pname}`");
            let angle = self.fns[f.index()]
                .angle_params
                .get(i)
                .copied()
                .unwrap_or(false);
            match self.expect_labelled(r, *pty, &a.value, label.clone()) {
                Some(id) if !angle || self.require_angle(id, &a.value, &label) => ids.push(id),
                _ => ok = false,
            }
        }
        if !ok || !self.fns[f.index()].callable {
            return None;
        }
        let ret = self.fns[f.index()].ret?;
        // A call inside a function counts towards that function's size.
        if !cx.in_fn && !self.charge_call(f, span) {
            return None;
        }
        self.te(Ex::Call(f, ids), ret, span)
    }
}
