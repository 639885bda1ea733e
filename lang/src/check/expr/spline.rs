//! `spline(table, x)`: a table's interpolant at an expression.

use super::Ctx;
use crate::ast::{self, ExprKind, Ident};
use crate::check::{Checker, R, Sym};
use crate::diag::{Diagnostic, codes, suggest};
use crate::model::*;
use crate::source::Span;

impl<'a> Checker<'a> {
    pub(super) fn spline(
        &mut self,
        func: &'a Ident,
        args: &'a [ast::Arg],
        span: Span,
        cx: &Ctx,
        d: usize,
    ) -> R {
        if args.len() != 2 || args.iter().any(|a| a.name.is_some()) {
            for a in args {
                let _ = self.lower_at(&a.value, cx, d);
            }
            self.error(
                Diagnostic::error(
                    codes::ARGUMENTS,
                    span,
                    format!("`spline` takes 2 arguments, found {}", args.len()),
                )
                .label("expected `spline(TABLE.COLUMN, x)`")
                .hint("the first argument names a table column, the second is the abscissa value"),
            );
            return None;
        }
        let x = self.lower_at(&args[1].value, cx, d);
        let col = &args[0].value;
        let ExprKind::Field { base, field } = &col.kind else {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    col.span,
                    "expected a table column `TABLE.COLUMN`",
                )
                .label("not a table column")
                .note(func.span, "in this spline"),
            );
            return None;
        };
        let ExprKind::Name(tname) = &base.kind else {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    col.span,
                    "expected a table column `TABLE.COLUMN`",
                )
                .label("not a table column"),
            );
            return None;
        };
        let table = match self.scope.get(tname.name.as_str()).map(|e| e.sym) {
            Some(Sym::Table(t)) => t,
            Some(other) => {
                self.error(
                    Diagnostic::error(
                        codes::WRONG_KIND,
                        tname.span,
                        format!(
                            "expected a table, found the {} `{}`",
                            other.kind(),
                            tname.name
                        ),
                    )
                    .label("not a table"),
                );
                return None;
            }
            None => {
                let mut diag = Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    tname.span,
                    format!("unknown table `{}`", tname.name),
                )
                .label("not found");
                if let Some(s) = self.suggestion(&tname.name, &[], |s| matches!(s, Sym::Table(_))) {
                    diag = diag.hint(s);
                }
                self.error(diag);
                return None;
            }
        };
        let columns = self.tables.get(table.index())?.columns.clone();
        let Some(k) = columns.iter().position(|(n, _)| *n == field.name) else {
            let mut diag = Diagnostic::error(
                codes::UNKNOWN_NAME,
                field.span,
                format!("table `{}` has no column `{}`", tname.name, field.name),
            )
            .label("unknown column");
            if let Some(s) = suggest(&field.name, columns.iter().map(|(n, _)| n.as_str())) {
                diag = diag.hint(format!("did you mean `{}.{s}`?", tname.name));
            }
            self.error(diag);
            return None;
        };
        if k == 0 {
            self.error(
                Diagnostic::error(
                    codes::WRONG_KIND,
                    field.span,
                    format!("`{}` is the abscissa of table `{}`", field.name, tname.name),
                )
                .label("the first column is what the others are splined over")
                .hint("spline one of the other columns"),
            );
            return None;
        }
        let (x_dim, y_dim) = (columns.first()?.1?, columns.get(k)?.1?);
        let x = self.expect_labelled(
            x,
            Ty::scalar(x_dim),
            &args[1].value,
            format!(
                "expected {}, like the column `{}`",
                x_dim.name(),
                columns[0].0
            ),
        )?;
        let angle_x = self
            .tables
            .get(table.index())
            .and_then(|t| t.angle_columns.first().copied())
            .unwrap_or(false);
        if angle_x
            && !self.require_angle(
                x,
                &args[1].value,
                &format!("expected an angle, like the column `{}`", columns[0].0),
            )
        {
            return None;
        }
        self.te(
            Ex::Spline {
                table,
                column: k as u32,
                x,
            },
            Ty::scalar(y_dim),
            span,
        )
    }
}
