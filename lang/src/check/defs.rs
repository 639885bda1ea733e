//! Types, tables, parameters and functions.
//!
//! Signatures are resolved first, so any call can be typed. Parameters and
//! functions then form one dependency graph (a parameter's value, its
//! `--set` override, a function's `let`s and body); a cycle in it is
//! reported once ([`codes::CYCLE`]) and every definition in it becomes an
//! error sentinel. The rest is typed and evaluated in dependency order, so a
//! parameter's value is known before anything that uses it, and evaluation
//! never meets a cycle. Graph walks are iterative: a chain of thousands of
//! parameters is as safe as a short one.

use super::expr::{Ctx, Kind, Local, SPLINE, type_is_angle};
use super::{Checker, LoadError, Sym, table};
use crate::ast::{self, ExprKind, TypeName};
use crate::diag::{Diagnostic, codes, suggest};
use crate::eval::eval;
use crate::model::*;
use crate::units::{Dim, NAMED_DIMS, TYPE_ALIASES, lookup_unit, unit_words};
use std::collections::HashMap;

/// Every word a signature may use as a type, for suggestions.
fn type_words() -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for (n, _) in NAMED_DIMS.iter().chain(TYPE_ALIASES) {
        v.push((*n).to_string());
        v.push(format!("{n}3"));
    }
    v.extend(["vec3", "rot3", "mat3", "bool"].map(String::from));
    v.extend(unit_words().map(String::from));
    v
}

impl<'a> Checker<'a> {
    /// A type name's type and, for a unit (`deg`, `mm`), its factor to SI;
    /// dimension names have factor 1.
    pub(crate) fn type_of(&mut self, t: &TypeName) -> Option<(f64, Ty)> {
        let u = match t {
            TypeName::One(_) => return Some((1.0, Ty::scalar(Dim::NONE))),
            TypeName::Unit(u) => u,
        };
        if let [f] = u.factors.as_slice()
            && f.power == 1
            && !f.divide
        {
            let name = f.name.as_str();
            let named = |n: &str| {
                NAMED_DIMS
                    .iter()
                    .chain(TYPE_ALIASES)
                    .find(|(w, _)| *w == n)
                    .map(|(_, d)| *d)
            };
            if let Some(d) = named(name) {
                return Some((1.0, Ty::scalar(d)));
            }
            match name {
                "vec3" => return Some((1.0, Ty::vec3(Dim::NONE))),
                "rot3" | "mat3" => return Some((1.0, Ty::mat3(Dim::NONE))),
                "bool" => return Some((1.0, Ty::BOOL)),
                _ => {}
            }
            if let Some(d) = name.strip_suffix('3').and_then(named) {
                return Some((1.0, Ty::vec3(d)));
            }
        }
        let mut factor = 1.0;
        let mut dim = Dim::NONE;
        for f in &u.factors {
            let Some((k, d)) = lookup_unit(&f.name) else {
                let words = type_words();
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_UNIT,
                    f.span,
                    format!("unknown type `{}`", f.name),
                )
                .label("not a dimension name or a unit");
                if let Some(s) = suggest(&f.name, words.iter().map(String::as_str)) {
                    d = d.hint(format!("did you mean `{s}`?"));
                } else {
                    d = d.hint("a type is `1`, a dimension (`length`, `force`, …), `length3`, `vec3`, `rot3`, or a unit such as `N*s/m`");
                }
                self.error(d);
                return None;
            };
            let Some(dp) = d.pow(f.power) else {
                self.error(
                    Diagnostic::error(
                        codes::UNKNOWN_UNIT,
                        f.span,
                        format!("the power of `{}` is too large", f.name),
                    )
                    .label("power too large"),
                );
                return None;
            };
            let kp = k.powi(f.power);
            if f.divide {
                factor /= kp;
                dim = dim.div(dp);
            } else {
                factor *= kp;
                dim = dim.mul(dp);
            }
        }
        Some((factor, Ty::scalar(dim)))
    }

    pub(super) fn defs(&mut self, loader: &mut dyn super::Loader) {
        for f in 0..self.fns.len() {
            self.signature(FnId(f as u32));
        }
        for t in 0..self.tables.len() {
            self.load_table(TableId(t as u32), loader);
        }
        let overrides = self.match_overrides();
        let order = self.dependency_order(&overrides);
        let mut values = self.param_values();
        for node in order {
            if node < self.params.len() {
                self.lower_param(
                    ParamId(node as u32),
                    overrides.get(&node).copied(),
                    &mut values,
                );
            } else {
                self.lower_fn(FnId((node - self.params.len()) as u32));
            }
        }
    }

    fn signature(&mut self, f: FnId) {
        let def = self.fns[f.index()].def;
        let mut ok = true;
        let mut params: Vec<(String, Option<Ty>, ast::Ident)> = Vec::new();
        for p in &def.params {
            let ty = self.type_of(&p.ty).map(|(_, t)| t);
            ok &= ty.is_some();
            if let Some((_, _, first)) = params.iter().find(|(n, _, _)| *n == p.name.name) {
                let first = first.span;
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        p.name.span,
                        format!(
                            "parameter `{}` of `{}` is declared twice",
                            p.name.name, def.name.name
                        ),
                    )
                    .label("second declaration")
                    .note(first, "first declared here"),
                );
                ok = false;
            }
            params.push((p.name.name.clone(), ty, p.name.clone()));
        }
        let ret = self.type_of(&def.ret).map(|(_, t)| t);
        ok &= ret.is_some();
        let slot = &mut self.fns[f.index()];
        slot.params = params
            .iter()
            .map(|(n, t, i)| (n.clone(), *t, i.span))
            .collect();
        slot.angle_params = def.params.iter().map(|p| type_is_angle(&p.ty)).collect();
        slot.ret = ret;
        slot.ret_angle = type_is_angle(&def.ret);
        slot.callable = ok;
        let fd = &mut self.fn_defs[f.index()];
        fd.params = params
            .iter()
            .map(|(n, t, _)| (n.clone(), t.unwrap_or(Ty::scalar(Dim::NONE))))
            .collect();
        fd.ret = ret.unwrap_or(Ty::scalar(Dim::NONE));
    }

    fn load_table(&mut self, t: TableId, loader: &mut dyn super::Loader) {
        let def = self.tables[t.index()].def;
        let mut columns = Vec::new();
        let mut ok = true;
        for (name, ty) in &def.columns {
            if columns
                .iter()
                .any(|(n, _, _): &(String, Option<(f64, Ty)>, _)| *n == name.name)
            {
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        name.span,
                        format!(
                            "column `{}` of table `{}` is declared twice",
                            name.name, def.name.name
                        ),
                    )
                    .label("second declaration"),
                );
                ok = false;
                continue;
            }
            let unit = self.type_of(ty);
            if let Some((_, t)) = unit
                && t.shape != Shape::Scalar
            {
                self.error(
                    Diagnostic::error(
                        codes::SHAPE,
                        ty.span(),
                        format!("expected a unit or a dimension, found {}", t.describe()),
                    )
                    .label("a column holds numbers"),
                );
                ok = false;
                continue;
            }
            ok &= unit.is_some();
            columns.push((name.name.clone(), unit, name.span));
        }
        self.tables[t.index()].columns = columns
            .iter()
            .map(|(n, u, _)| (n.clone(), u.map(|(_, ty)| ty.dim)))
            .collect();
        self.tables[t.index()].angle_columns = def
            .columns
            .iter()
            .filter(|(name, _)| {
                columns
                    .iter()
                    .any(|(n, _, s)| *n == name.name && *s == name.span)
            })
            .map(|(_, ty)| type_is_angle(ty))
            .collect();
        if columns.len() < 2 {
            self.error(
                Diagnostic::error(codes::TABLE, def.name.span, format!("table `{}` needs at least two columns, found {}", def.name.name, columns.len()))
                    .label("declared here")
                    .hint("declare the abscissa first and then the columns to spline over it, e.g. `{ flex: deg; y: mm; }`"),
            );
            return;
        }
        if !ok {
            return;
        }
        let dir = super::files::dir_of(&self.src.file(def.span.file).name).to_string();
        let path = super::files::join(&dir, &def.path.value);
        let text = match loader.load(&path) {
            Ok(text) => text,
            Err(e) => {
                let (message, label) = match e {
                    LoadError::NotFound => {
                        (format!("cannot read table file `{path}`"), "no such file")
                    }
                    LoadError::Unreadable(why) => (
                        format!("cannot read table file `{path}`: {why}"),
                        "this table file",
                    ),
                };
                self.error(
                    Diagnostic::error(codes::TABLE, def.path.span, message)
                        .label(label)
                        .hint("the path is relative to the file that declares the table"),
                );
                return;
            }
        };
        let decl: Vec<(String, f64, Dim)> = columns
            .iter()
            .map(|(n, u, _)| {
                (
                    n.clone(),
                    u.map(|(k, _)| k).unwrap_or(1.0),
                    u.map(|(_, t)| t.dim).unwrap_or(Dim::NONE),
                )
            })
            .collect();
        match table::parse(&text, &decl) {
            Ok(cols) => self.table_data[t.index()].columns = cols,
            Err(e) => {
                let mut d = Diagnostic::error(
                    codes::TABLE,
                    def.path.span,
                    format!(
                        "`{path}`{}: {}",
                        e.line.map(|l| format!(" line {l}")).unwrap_or_default(),
                        e.message
                    ),
                )
                .label("in this table file");
                if let Some(h) = e.hint {
                    d = d.hint(h);
                }
                self.error(d);
            }
        }
    }

    /// Override index by parameter node, after reporting unknown names.
    fn match_overrides(&mut self) -> HashMap<usize, usize> {
        let mut by_param: HashMap<usize, usize> = HashMap::new();
        for (i, o) in self.prog.overrides.iter().enumerate() {
            match self.scope.get(o.name.as_str()).map(|e| e.sym) {
                Some(Sym::Param(p)) => {
                    if by_param.insert(p.index(), i).is_some() {
                        self.error(
                            Diagnostic::error(
                                codes::OVERRIDE,
                                o.span,
                                format!("`{}` is set twice", o.name),
                            )
                            .label("second `--set`")
                            .hint("give each parameter one `--set`"),
                        );
                    }
                }
                other => {
                    let mut d = Diagnostic::error(
                        codes::OVERRIDE,
                        o.span,
                        format!(
                            "`--set {}`: expected a parameter, found {}",
                            o.name,
                            match other {
                                Some(s) => format!("a {} `{}`", s.kind(), o.name),
                                None => "no such name".to_string(),
                            }
                        ),
                    )
                    .label(format!("no parameter `{}` to set", o.name));
                    if let Some(s) = self.suggestion(&o.name, &[], |s| matches!(s, Sym::Param(_))) {
                        d = d.hint(s);
                    } else {
                        let names = self.names_where(|s| matches!(s, Sym::Param(_)));
                        if !names.is_empty() {
                            let shown: Vec<String> =
                                names.iter().take(8).map(|n| format!("`{n}`")).collect();
                            d = d.hint(format!(
                                "parameters: {}{}",
                                shown.join(", "),
                                if names.len() > 8 { ", …" } else { "" }
                            ));
                        }
                    }
                    self.error(d);
                }
            }
        }
        by_param
    }

    /// Nodes (parameters, then functions offset by the parameter count) in
    /// an order where every definition comes after what it uses. Cycles are
    /// reported and left out.
    fn dependency_order(&mut self, overrides: &HashMap<usize, usize>) -> Vec<usize> {
        let np = self.params.len();
        let n = np + self.fns.len();
        let mut edges: Vec<Vec<(usize, crate::source::Span)>> = vec![Vec::new(); n];
        for (v, edge_list) in edges.iter_mut().enumerate() {
            let mut names: Vec<&ast::Ident> = Vec::new();
            let mut locals: Vec<&str> = Vec::new();
            if v < np {
                collect_names(&self.params[v].def.value, &mut names);
                if let Some(o) = overrides
                    .get(&v)
                    .and_then(|&i| self.prog.overrides.get(i))
                    .and_then(|o| o.expr.as_ref())
                {
                    collect_names(o, &mut names);
                }
            } else {
                let def = self.fns[v - np].def;
                locals.extend(def.params.iter().map(|p| p.name.name.as_str()));
                locals.extend(def.lets.iter().map(|l| l.name.name.as_str()));
                for l in &def.lets {
                    collect_names(&l.value, &mut names);
                }
                collect_names(&def.body, &mut names);
            }
            for id in names {
                if locals.contains(&id.name.as_str()) {
                    continue;
                }
                match self.scope.get(id.name.as_str()).map(|e| e.sym) {
                    Some(Sym::Param(p)) => edge_list.push((p.index(), id.span)),
                    Some(Sym::Fn(f)) => edge_list.push((np + f.index(), id.span)),
                    _ => {}
                }
            }
        }
        let mut color = vec![0u8; n];
        let mut cyclic = vec![false; n];
        let mut order = Vec::with_capacity(n);
        for start in 0..n {
            if color[start] != 0 {
                continue;
            }
            color[start] = 1;
            let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
            while let Some(top) = stack.last_mut() {
                let (v, ei) = *top;
                if let Some(&(w, span)) = edges[v].get(ei) {
                    top.1 += 1;
                    match color[w] {
                        0 => {
                            color[w] = 1;
                            stack.push((w, 0));
                        }
                        1 => {
                            let pos = stack.iter().position(|(x, _)| *x == w).unwrap_or(0);
                            let members: Vec<(usize, crate::source::Span)> = stack[pos..]
                                .iter()
                                .map(|(x, e)| {
                                    (
                                        *x,
                                        edges[*x]
                                            .get(e.wrapping_sub(1))
                                            .map(|(_, s)| *s)
                                            .unwrap_or(span),
                                    )
                                })
                                .collect();
                            if !members.iter().all(|(x, _)| cyclic[*x]) {
                                self.report_cycle(&members);
                            }
                            for (x, _) in &members {
                                cyclic[*x] = true;
                            }
                        }
                        _ => {}
                    }
                } else {
                    color[v] = 2;
                    stack.pop();
                    order.push(v);
                }
            }
        }
        for (v, c) in cyclic.iter().enumerate() {
            if *c {
                if v < np {
                    self.params[v].ty = None;
                } else {
                    self.fns[v - np].callable = false;
                }
            }
        }
        order.retain(|v| !cyclic[*v]);
        order
    }

    fn node_name(&self, v: usize) -> (&'a ast::Ident, bool) {
        let np = self.params.len();
        if v < np {
            (&self.params[v].def.name, false)
        } else {
            (&self.fns[v - np].def.name, true)
        }
    }

    /// `members`: the nodes of the cycle in order, each with the span where
    /// it uses the next.
    fn report_cycle(&mut self, members: &[(usize, crate::source::Span)]) {
        let names: Vec<(&ast::Ident, bool)> =
            members.iter().map(|(v, _)| self.node_name(*v)).collect();
        let Some((first, _)) = names.first() else {
            return;
        };
        let all_fns = names.iter().all(|(_, f)| *f);
        let list: Vec<String> = names.iter().map(|(n, _)| format!("`{}`", n.name)).collect();
        let message = match list.len() {
            1 => format!("{} depends on itself", list[0]),
            2 => format!("{} and {} depend on each other", list[0], list[1]),
            _ => format!(
                "{} and {} depend on each other in a cycle",
                list[..list.len() - 1].join(", "),
                list[list.len() - 1]
            ),
        };
        let mut d = Diagnostic::error(codes::CYCLE, first.span, message)
            .label("defined in terms of itself");
        for (k, (_, span)) in members.iter().enumerate() {
            let from = &names[k].0.name;
            let to = &names[(k + 1) % names.len()].0.name;
            d = d.note(*span, format!("`{from}` uses `{to}` here"));
        }
        d = d.hint(if all_fns {
            "functions cannot call themselves, directly or through others"
        } else {
            "give one of them a value that does not depend on the others"
        });
        self.error(d);
    }

    fn lower_param(&mut self, p: ParamId, over: Option<usize>, values: &mut [Value]) {
        let def = self.params[p.index()].def;
        let cx = Ctx::PARAM;
        let declared = match &def.ty {
            Some(t) => match self.type_of(t) {
                Some((_, ty)) => Some(ty),
                None => return,
            },
            None => None,
        };
        let value = self.lower(&def.value, &cx);
        let mut ty = declared;
        let mut id = match (value, declared) {
            (Some(v), Some(want)) => self.expect(Some(v), want, &def.value, None),
            (Some(v), None) => {
                ty = Some(v.ty);
                Some(v.id)
            }
            (None, _) => None,
        };
        let what = format!("parameter `{}`", def.name.name);
        if let Some(i) = id
            && !self.require_const(i, &what)
        {
            id = None;
        }
        // `param ccd: deg = 135;` is not 135 rad.
        let angle_type = def.ty.as_ref().is_some_and(type_is_angle);
        if angle_type
            && let Some(i) = id
            && !self.require_angle(
                i,
                &def.value,
                &format!("`{}` is declared as an angle", def.name.name),
            )
        {
            id = None;
        }
        let mut kind = match id {
            _ if angle_type => Kind::Angle,
            Some(i) => self.kind(i),
            None => Kind::Other,
        };
        let Some(ty) = ty else { return };
        let mut overridden = false;
        if let Some(o) = over.and_then(|i| self.prog.overrides.get(i)) {
            let Some(oe) = o.expr.as_ref() else { return };
            let Some(ov) = self.lower(oe, &cx) else {
                return;
            };
            if ov.ty != ty {
                let shown = self.text(o.span);
                let mut d = Diagnostic::error(
                    codes::OVERRIDE,
                    o.span,
                    if ov.ty.shape == ty.shape {
                        format!(
                            "`--set {}`: expected {}, found {}",
                            o.name,
                            ty.dim.name(),
                            ov.ty.dim.name()
                        )
                    } else {
                        format!(
                            "`--set {}`: expected {}, found {}",
                            o.name,
                            ty.describe(),
                            ov.ty.describe()
                        )
                    },
                )
                .label(format!("`{}` is {}", o.name, ty.describe()))
                .note(def.name.span, "declared here");
                if ov.ty.shape == ty.shape
                    && ov.ty.dim.is_none()
                    && !ty.dim.is_none()
                    && super::expr::is_bare_literal(oe)
                {
                    d = d.hint(format!(
                        "did you mean `--set {}={} {}`?",
                        o.name,
                        shown.trim(),
                        ty.dim.si_unit()
                    ));
                } else {
                    d = d.hint(format!(
                        "give a value of {}, e.g. `--set {}=1 {}`",
                        ty.dim.name(),
                        o.name,
                        ty.dim.si_unit()
                    ));
                }
                self.error(d);
                return;
            }
            if !self.require_const(ov.id, &format!("`--set {}`", o.name)) {
                return;
            }
            if kind == Kind::Angle && self.kind(ov.id) == Kind::Plain {
                let shown = super::expr::without_parens(self.text(o.span).trim());
                let hint = if super::expr::is_bare_literal(oe) {
                    format!("did you mean `--set {}={shown} deg`?", o.name)
                } else {
                    format!(
                        "give the value a unit, `deg` or `rad`, e.g. `--set {}=50deg`",
                        o.name
                    )
                };
                self.error(
                    Diagnostic::error(
                        codes::OVERRIDE,
                        o.span,
                        format!(
                            "`--set {}`: expected an angle, found a number without a unit",
                            o.name
                        ),
                    )
                    .label(format!("`{}` is an angle", o.name))
                    .note(def.name.span, "declared here")
                    .hint(hint),
                );
                return;
            }
            if self.kind(ov.id) == Kind::Angle {
                kind = Kind::Angle;
            }
            id = Some(ov.id);
            overridden = true;
        }
        let Some(id) = id else { return };
        let Ok(value) = eval(&self.exprs, &self.fn_defs, values, id) else {
            return;
        };
        if !value.is_finite() {
            self.error(
                Diagnostic::error(codes::NOT_FINITE, self.exprs.span(id), format!("parameter `{}` is not finite", def.name.name))
                    .label("evaluates to infinity or NaN")
                    .hint("check for a division by zero or an argument out of range (`sqrt` of a negative, `acos` beyond ±1)"),
            );
            return;
        }
        if let Some(v) = values.get_mut(p.index()) {
            *v = value;
        }
        let slot = &mut self.params[p.index()];
        slot.ty = Some(ty);
        slot.expr = id;
        slot.value = value;
        slot.overridden = overridden;
        slot.kind = kind;
    }

    pub(crate) fn param_values(&self) -> Vec<Value> {
        self.params.iter().map(|p| p.value).collect()
    }

    fn lower_fn(&mut self, f: FnId) {
        if !self.fns[f.index()].callable {
            return;
        }
        let def = self.fns[f.index()].def;
        let slot = &self.fns[f.index()];
        let mut locals: Vec<Local> = slot
            .params
            .iter()
            .zip(&slot.angle_params)
            .enumerate()
            .map(|(i, ((n, t, _), angle))| Local {
                name: n.clone(),
                ty: *t,
                slot: i as u32,
                kind: if *angle { Kind::Angle } else { Kind::Other },
            })
            .collect();
        let mut lets = Vec::new();
        let mut flags = 0u8;
        let mut ok = true;
        for l in &def.lets {
            if let Some(prev) = def
                .lets
                .iter()
                .take_while(|x| !std::ptr::eq(*x, l))
                .find(|x| x.name.name == l.name.name)
            {
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        l.name.span,
                        format!("`{}` is bound twice in `{}`", l.name.name, def.name.name),
                    )
                    .label("second `let`")
                    .note(prev.name.span, "first bound here")
                    .hint("give each `let` a name of its own"),
                );
                ok = false;
            }
            let cx = Ctx {
                locals: &locals,
                ..Ctx::FN
            };
            let v = self.lower(&l.value, &cx);
            let slot = locals.len() as u32;
            locals.push(Local {
                name: l.name.name.clone(),
                ty: v.map(|v| v.ty),
                slot,
                kind: v.map_or(Kind::Other, |v| self.kind(v.id)),
            });
            match v {
                Some(v) => {
                    flags |= self.flags[v.id.index()];
                    lets.push(v.id);
                }
                None => {
                    ok = false;
                    lets.push(self.err);
                }
            }
        }
        let cx = Ctx {
            locals: &locals,
            ..Ctx::FN
        };
        let body = self.lower(&def.body, &cx);
        let ret = self.fns[f.index()].ret;
        let body = match (body, ret) {
            (Some(b), Some(r)) => self.expect_labelled(
                Some(b),
                r,
                &def.body,
                format!("`{}` returns {}", def.name.name, r.describe()),
            ),
            _ => None,
        };
        let body = body.filter(|b| {
            !self.fns[f.index()].ret_angle
                || self.require_angle(
                    *b,
                    &def.body,
                    &format!("`{}` returns an angle", def.name.name),
                )
        });
        let Some(body) = body else {
            self.fns[f.index()].callable = false;
            return;
        };
        flags |= self.flags[body.index()];
        if !ok {
            self.fns[f.index()].callable = false;
            return;
        }
        self.fns[f.index()].flags = flags & SPLINE;
        let fd = &mut self.fn_defs[f.index()];
        fd.lets = lets;
        fd.body = body;
        self.size_fn(f);
    }
}

/// Every name and called function in an expression, walked iteratively.
pub(crate) fn collect_names<'e>(e: &'e ast::Expr, out: &mut Vec<&'e ast::Ident>) {
    let mut stack = vec![e];
    while let Some(e) = stack.pop() {
        match &e.kind {
            ExprKind::Number { .. } | ExprKind::Bool(_) => {}
            ExprKind::Name(id) => out.push(id),
            ExprKind::List { items, .. } => stack.extend(items.iter()),
            ExprKind::Call { func, args, .. } => {
                out.push(func);
                stack.extend(args.iter().map(|a| &a.value));
            }
            ExprKind::Field { base, .. } => stack.push(base),
            ExprKind::Unary { operand, .. } => stack.push(operand),
            ExprKind::Binary { lhs, rhs, .. } => {
                stack.push(lhs);
                stack.push(rhs);
            }
            ExprKind::If {
                cond,
                then,
                otherwise,
            } => {
                stack.push(cond);
                stack.push(then);
                stack.push(otherwise);
            }
            ExprKind::Paren(inner) => stack.push(inner),
        }
    }
}
