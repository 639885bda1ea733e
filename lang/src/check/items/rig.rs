//! Rig blocks: the artificial joint, the coordinates the rig commands
//! (`position`) and measures (`force`), torque feedback, the dislocation
//! criterion and the limits.

use crate::ast::{self, ExprKind};
use crate::check::{Checker, CoordDecl, Deferred, Sym};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    pub(super) fn rig(&mut self, r: &'a ast::RigDef) -> Rig {
        let joint = self.lookup_kind(&r.joint, "joint", |s| {
            if let Sym::Joint(j) = s { Some(j) } else { None }
        });
        let mut position: Vec<CoordId> = Vec::new();
        let mut force: Vec<CoordId> = Vec::new();
        let mut listed: HashMap<CoordId, Span> = HashMap::new();
        let mut torque_feedback = false;
        let mut dislocation = None;
        let mut limits = Vec::new();
        let mut seen: HashMap<&'a str, Span> = HashMap::new();
        const KEYS: &[&str] = &["position", "force", "torque_feedback", "dislocation"];
        let rname = &r.name.name;
        for st in &r.stmts {
            let key = st.key.name.as_str();
            if let Some(first) = seen.get(key) {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        st.key.span,
                        format!("`{key}` is given twice in rig `{rname}`"),
                    )
                    .label("second time")
                    .note(first, "first given here")
                    .hint("list all coordinates in one statement"),
                );
                continue;
            }
            seen.insert(key, st.key.span);
            match key {
                "position" | "force" => {
                    let Some(j) = joint else { continue };
                    let want_measured = key == "force";
                    for a in &st.args {
                        let ExprKind::Name(n) = &a.kind else {
                            self.error(
                                Diagnostic::error(
                                    codes::RIG,
                                    a.span,
                                    "expected a coordinate name, found an expression",
                                )
                                .label("not a name"),
                            );
                            continue;
                        };
                        let Some(c) = self.rig_coord(j, n, want_measured) else {
                            continue;
                        };
                        if let Some(first) = listed.get(&c) {
                            let first = *first;
                            self.error(
                                Diagnostic::error(codes::RIG, n.span, format!("rig `{rname}` lists `{}` twice", n.name))
                                    .label("listed again")
                                    .note(first, "first listed here")
                                    .hint("each direction of the joint is either position- or force-controlled, once"),
                            );
                            continue;
                        }
                        listed.insert(c, n.span);
                        if want_measured {
                            force.push(c)
                        } else {
                            position.push(c)
                        }
                    }
                }
                "torque_feedback" => {
                    if let Some(a) = st.args.first() {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                a.span,
                                "`torque_feedback` takes no value",
                            )
                            .label("remove this"),
                        );
                    }
                    torque_feedback = true;
                }
                _ => {
                    let limit = RigLimit::from_name(key);
                    if key != "dislocation" && limit.is_none() {
                        let names = KEYS
                            .iter()
                            .copied()
                            .chain(RigLimit::ALL.iter().map(|l| l.name()));
                        let hint = match suggest(key, names) {
                            Some(s) => format!("did you mean `{s}`?"),
                            None => format!(
                                "a rig block takes `position`, `force`, `torque_feedback`, `dislocation` and the limits {}",
                                RigLimit::ALL
                                    .iter()
                                    .map(|l| format!("`{}`", l.name()))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        };
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                st.key.span,
                                format!("unknown rig statement `{key}`"),
                            )
                            .label("not a rig statement")
                            .hint(hint),
                        );
                        continue;
                    }
                    let [value] = st.args.as_slice() else {
                        self.error(
                            Diagnostic::error(
                                codes::STATEMENT,
                                st.span,
                                format!("expected one value for `{key}`, found {}", st.args.len()),
                            )
                            .label("one value expected")
                            .hint(format!("write `{key} VALUE;`")),
                        );
                        continue;
                    };
                    if key == "dislocation" {
                        let id = self.constant(
                            value,
                            Ty::scalar(Dim::LENGTH),
                            "the dislocation threshold",
                        );
                        self.deferred.push((
                            id,
                            Deferred::Positive("the dislocation threshold", Dim::LENGTH),
                        ));
                        dislocation = Some(id);
                    } else if let Some(limit) = limit {
                        let id = self.constant(value, Ty::scalar(limit.dim()), limit.described());
                        if limit == RigLimit::MaxAngle {
                            self.require_angle(id, value, "`max_angle` is an angle");
                        }
                        self.deferred
                            .push((id, Deferred::Positive(limit.described(), limit.dim())));
                        limits.push((limit, id));
                    }
                }
            }
        }
        if let Some(j) = joint {
            let coords = self.joints[j.index()].coords.clone();
            let jname = self.joints[j.index()].def.name.name.clone();
            let mut missing = Vec::new();
            for c in coords {
                let slot = &self.coords[c.index()];
                if slot.duplicate
                    || matches!(slot.decl, CoordDecl::Driven(_))
                    || listed.contains_key(&c)
                {
                    continue;
                }
                missing.push(c);
            }
            for c in missing {
                let slot = &self.coords[c.index()];
                let measured = matches!(slot.decl, CoordDecl::Measured);
                let (name, at) = (slot.name.name.clone(), slot.name.span);
                self.error(
                    Diagnostic::error(
                        codes::RIG,
                        r.name.span,
                        format!("rig `{rname}` does not cover `{name}` of joint `{jname}`"),
                    )
                    .label(format!(
                        "`{name}` is neither position- nor force-controlled"
                    ))
                    .note(
                        at,
                        format!(
                            "{} coordinate of `{jname}`",
                            if measured { "measured" } else { "free" }
                        ),
                    )
                    .hint(format!(
                        "add `{name}` to `{}`",
                        if measured { "force" } else { "position" }
                    )),
                );
            }
        }
        Rig {
            name: rname.clone(),
            span: r.span,
            joint: joint.unwrap_or(JointId(u32::MAX)),
            position,
            force,
            torque_feedback,
            dislocation,
            limits,
        }
    }

    fn rig_coord(&mut self, j: JointId, n: &ast::Ident, want_measured: bool) -> Option<CoordId> {
        let jname = self.joints[j.index()].def.name.name.clone();
        let list = if want_measured { "force" } else { "position" };
        let c = match self.scope.get(n.name.as_str()).map(|e| e.sym) {
            Some(Sym::Coord(c)) => c,
            _ => {
                let own: Vec<&'a str> = self.joints[j.index()]
                    .coords
                    .iter()
                    .map(|c| self.coords[c.index()].name.name.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    codes::RIG,
                    n.span,
                    format!(
                        "expected a coordinate of joint `{jname}`, found `{}`",
                        n.name
                    ),
                )
                .label("not a coordinate of the joint");
                if let Some(s) = suggest(&n.name, own.iter().copied()) {
                    d = d.hint(format!("did you mean `{s}`?"));
                }
                self.error(d);
                return None;
            }
        };
        let slot = &self.coords[c.index()];
        if slot.joint != j {
            let other = self.joints[slot.joint.index()].def.name.name.clone();
            self.error(
                Diagnostic::error(
                    codes::RIG,
                    n.span,
                    format!(
                        "`{}` is a coordinate of joint `{other}`, not of `{jname}`",
                        n.name
                    ),
                )
                .label("another joint's coordinate")
                .note(slot.name.span, "declared here"),
            );
            return None;
        }
        let (kind, fix) = match slot.decl {
            CoordDecl::Measured if !want_measured => ("measured", "move it to `force`"),
            CoordDecl::Free(_) if want_measured => ("free", "move it to `position`"),
            CoordDecl::Driven(_) => (
                "driven",
                "a driven coordinate follows its expression; the rig controls free and measured ones",
            ),
            _ => return Some(c),
        };
        let at = slot.name.span;
        self.error(
            Diagnostic::error(
                codes::RIG,
                n.span,
                format!(
                    "expected a {} coordinate in `{list}`, found the {kind} coordinate `{}`",
                    if want_measured { "measured" } else { "free" },
                    n.name
                ),
            )
            .label(format!("{kind} coordinate"))
            .note(at, "declared here")
            .hint(fix),
        );
        None
    }
}
