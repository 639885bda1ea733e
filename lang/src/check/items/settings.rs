//! The model's settings (`gravity`, `muscle_stress`, `activation_weight`,
//! `loop_weight`): each given at most once, a default for each left out.

use crate::ast::{self, ModelItem};
use crate::check::{Checker, Deferred};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::source::Span;
use crate::units::Dim;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    pub(super) fn settings(&mut self, m: &'a ast::ModelDef) -> (ExprId, ExprId, ExprId, ExprId) {
        let mut got: HashMap<&'a str, (Span, ExprId)> = HashMap::new();
        for item in &m.items {
            let ModelItem::Setting(s) = item else {
                continue;
            };
            let key = s.key.name.as_str();
            if let Some((first, _)) = got.get(key) {
                let first = *first;
                self.error(
                    Diagnostic::error(
                        codes::STATEMENT,
                        s.key.span,
                        format!("`{key}` is set twice"),
                    )
                    .label("second setting")
                    .note(first, "first set here")
                    .hint("remove one of them"),
                );
                continue;
            }
            let (want, what) = match key {
                "gravity" => (Ty::vec3(Dim::ACCELERATION), "gravity"),
                "muscle_stress" => (Ty::scalar(Dim::PRESSURE), "the muscle stress"),
                _ => (Ty::scalar(Dim::NONE), "a weight"),
            };
            let id = self.constant(&s.value, want, what);
            // Accepted by the grammar but not (yet) by static optimisation:
            // refused, never silently left at 1.
            let ignored = match key {
                "loop_weight" => Some(
                    "static optimisation weighs loop forces and joint torques alike (P = E, docs/theory.md §6.2); a weight of its own is not supported yet",
                ),
                _ => None,
            };
            if let Some(why) = ignored {
                self.error(
                    Diagnostic::error(
                        codes::UNSUPPORTED,
                        s.key.span,
                        format!("`{key}` has no effect: {why}"),
                    )
                    .label("not used")
                    .hint(format!("remove `{key}`")),
                );
            }
            if key == "muscle_stress" {
                self.deferred
                    .push((id, Deferred::Positive("the muscle stress", Dim::PRESSURE)));
            }
            if key == "activation_weight" {
                // The weight of every muscle that names none: stage 2
                // divides by it.
                self.deferred
                    .push((id, Deferred::Positive("the activation weight", Dim::NONE)));
            }
            got.insert(key, (s.key.span, id));
        }
        let span = m.name.span;
        let gravity = match got.get("gravity") {
            Some((_, id)) => *id,
            None => self.vec_const([0.0, -9.80665, 0.0], Dim::ACCELERATION, span),
        };
        let stress = match got.get("muscle_stress") {
            Some((_, id)) => *id,
            None => self.num(1e6, Dim::PRESSURE, span),
        };
        let aw = match got.get("activation_weight") {
            Some((_, id)) => *id,
            None => self.num(1.0, Dim::NONE, span),
        };
        let lw = match got.get("loop_weight") {
            Some((_, id)) => *id,
            None => self.num(1.0, Dim::NONE, span),
        };
        (gravity, stress, aw, lw)
    }
}
