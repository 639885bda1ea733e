//! Motion files: the recorded motions an `inverse motion` scenario reads.

use crate::ast;
use crate::check::files::{dir_of, join};
use crate::check::{Checker, CoordDecl, Deferred, Sym, dim_word};
use crate::diag::{Diagnostic, codes};
use crate::model::*;
use crate::units::Dim;

impl<'a> Checker<'a> {
    pub(super) fn motion_file(&mut self, mo: &'a ast::MotionDef) -> MotionFile {
        let owner = format!("motion `{}`", mo.name.name);
        let dir = dir_of(&self.src.file(mo.span.file).name).to_string();
        let resolved_path = join(&dir, &mo.path.value);
        let mut maps: Vec<ColumnMap> = Vec::new();
        for m in &mo.maps {
            let Some(c) = self.lookup_kind(&m.coord, "coordinate", |s| {
                if let Sym::Coord(c) = s { Some(c) } else { None }
            }) else {
                continue;
            };
            if let Some(first) = maps.iter().find(|x| x.coord == c) {
                let first = first.span;
                self.error(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        m.coord.span,
                        format!("`{}` is mapped twice in {owner}", m.coord.name),
                    )
                    .label("second mapping")
                    .note(first, "first mapping"),
                );
                continue;
            }
            let slot = &self.coords[c.index()];
            if !matches!(slot.decl, CoordDecl::Free(_)) {
                let kind = if matches!(slot.decl, CoordDecl::Measured) {
                    "measured"
                } else {
                    "driven"
                };
                self.error(
                    Diagnostic::error(
                        codes::SCENARIO,
                        m.coord.span,
                        format!(
                            "expected a free coordinate, found the {kind} coordinate `{}`",
                            m.coord.name
                        ),
                    )
                    .label("a motion prescribes free coordinates")
                    .note(slot.name.span, "declared here"),
                );
                continue;
            }
            let dim = slot.dim.unwrap_or(Dim::NONE);
            let (factor, udim) = match &m.unit {
                Some(u) => match self.unit(u) {
                    Some(x) => x,
                    None => continue,
                },
                None => (1.0, dim),
            };
            if udim != dim {
                let shown = m.unit.as_ref().map(|u| self.text(u.span)).unwrap_or("");
                self.error(
                    Diagnostic::error(
                        codes::DIMENSION,
                        m.unit.as_ref().map_or(m.span, |u| u.span),
                        format!("expected {}, found {}", dim.name(), udim.name()),
                    )
                    .label(format!("`{}` is {}", m.coord.name, dim_word(dim)))
                    .hint(format!(
                        "`{shown}` is a unit of {}; use e.g. `{}`",
                        udim.name(),
                        if dim.is_none() { "deg" } else { "mm" }
                    )),
                );
                continue;
            }
            maps.push(ColumnMap {
                coord: c,
                column: m.column.name.clone(),
                scale: if m.negate { -factor } else { factor },
                span: m.span,
            });
        }
        let props = self.props(&mo.props, &["smooth"], &owner);
        let smooth = props.get("smooth").map(|p| {
            let id = self.constant(&p.value, Ty::scalar(Dim::FREQUENCY), "a smoothing cut-off");
            self.deferred.push((
                id,
                Deferred::Positive("a smoothing cut-off", Dim::FREQUENCY),
            ));
            id
        });
        MotionFile {
            name: mo.name.name.clone(),
            span: mo.span,
            path: mo.path.value.clone(),
            resolved_path,
            maps,
            smooth,
        }
    }
}
