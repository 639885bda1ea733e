//! The motion of an inverse scenario: the file read, its columns mapped
//! onto the free coordinates, smoothed and resampled at the model step, and
//! refused if it does not close the model's loops. Every error is located
//! in the model or in the motion file itself.

use crate::load::read_text;
use crate::scenario::constant;
use crate::{Failure, LoadedModel};
use hilc_compiler::CompiledModel;
use hilc_lang::diag::{Diagnostic, codes, render, suggest};
use hilc_lang::model::MotionFile;
use hilc_lang::{SourceMap, Span};
use hilc_runtime::integrate::State;
use hilc_runtime::inverse::{InverseRun, worst_loop_violation};
use hilc_runtime::motion::{ColumnMap, MotionError, Smoothing, Table, Trajectory};
use hilc_runtime::run::{Pacing, RecordSteps};

/// Largest ‖g‖ a motion may show at any sample of an inverse run, in the
/// coordinates' SI units (m, rad): far above the round-off of a motion
/// computed on the model, far below a motion of another model.
pub const LOOP_TOLERANCE: f64 = 1e-6;

/// A diagnostic in the model, rendered, as an exit-1 failure.
pub(crate) fn diagnostic(loaded: &LoadedModel, d: Diagnostic) -> Failure {
    Failure::model(render(&d, &loaded.sources).trim_end().to_string())
}

/// A motion-file error, rendered against the file itself when it has a
/// place there (`path:line:col` with the cell underlined).
fn motion_error(loaded: &LoadedModel, mf: &MotionFile, text: &str, e: &MotionError) -> Failure {
    let Some(line) = e.line else {
        let mut d = Diagnostic::error(
            codes::SCENARIO,
            mf.span,
            format!("motion `{}`: {}", mf.name, e.message()),
        )
        .label(format!("reading `{}`", mf.path));
        if let Some(h) = e.hint() {
            d = d.hint(h);
        }
        return diagnostic(loaded, d);
    };
    let mut sources = SourceMap::new();
    let file = sources.add(mf.resolved_path.clone(), text.to_string());
    let start = text
        .split_inclusive('\n')
        .take(line - 1)
        .map(str::len)
        .sum::<usize>();
    let line_text = text[start..]
        .split('\n')
        .next()
        .unwrap_or("")
        .trim_end_matches('\r');
    let (lo, hi) = match e.column {
        Some(col) => {
            let lo = line_text
                .char_indices()
                .nth(col.saturating_sub(1))
                .map_or(line_text.len(), |(i, _)| i);
            let cell = line_text[lo..]
                .find([',', '\t', ' '])
                .unwrap_or(line_text.len() - lo);
            (start + lo, start + lo + cell.max(1))
        }
        None => (start, start + line_text.len().max(1)),
    };
    let mut d = Diagnostic::error(
        codes::SCENARIO,
        Span::new(file, lo, hi.min(text.len()).max(lo)),
        e.message(),
    )
    .label(format!("in motion `{}`", mf.name));
    if let Some(h) = e.hint() {
        d = d.hint(h);
    }
    Failure::model(render(&d, &sources).trim_end().to_string())
}

/// Reads, maps, smooths and resamples the motion of an inverse scenario.
pub(crate) fn inverse_job(
    loaded: &LoadedModel,
    mf: &MotionFile,
    step: f64,
    initial: State,
) -> Result<InverseRun, Failure> {
    let model = &loaded.model;
    let text = read_text(std::path::Path::new(&mf.resolved_path)).map_err(|e| {
        diagnostic(
            loaded,
            Diagnostic::error(
                codes::SCENARIO,
                mf.span,
                format!("cannot read the motion file `{}`: {e}", mf.resolved_path),
            )
            .label(format!("motion `{}`", mf.name))
            .hint("the path is relative to the model file"),
        )
    })?;
    let table = Table::parse(&text).map_err(|e| motion_error(loaded, mf, &text, &e))?;
    let free = model.free_coords();
    let mut maps = Vec::new();
    for m in &mf.maps {
        let Some(index) = free.iter().position(|c| *c == m.coord) else {
            continue;
        };
        let coord = model.coord(m.coord);
        if table.in_degrees() == Some(true) && coord.dim.is_none() && m.scale.abs() == 1.0 {
            return Err(diagnostic(
                loaded,
                Diagnostic::error(
                    codes::DIMENSION,
                    m.span,
                    format!("`{}` would read degrees as radians", m.column),
                )
                .label("no unit on an angle column")
                .hint(format!(
                    "the file's header says `inDegrees=yes`; write `{} = {} deg;`",
                    coord.name, m.column
                )),
            ));
        }
        if table.column_index(&m.column).is_none() {
            let suggestion = suggest(&m.column, table.data_labels().iter().map(String::as_str));
            return Err(diagnostic(
                loaded,
                Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    m.span,
                    format!("expected a column of `{}`, found `{}`", mf.path, m.column),
                )
                .label("no such column")
                .hint(match suggestion {
                    Some(s) => format!("did you mean `{s}`?"),
                    None => format!(
                        "the file has {} columns, e.g. {}",
                        table.data_labels().len(),
                        table
                            .data_labels()
                            .iter()
                            .take(4)
                            .map(|l| format!("`{l}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                }),
            ));
        }
        maps.push(ColumnMap::new(index, m.column.clone(), m.scale));
    }
    let smoothing = match mf.smooth {
        Some(id) => Smoothing::Butterworth {
            cutoff_hz: constant(model, id)?.scalar(),
        },
        None => Smoothing::None,
    };
    let fail = |e: MotionError| {
        let mut d = Diagnostic::error(
            codes::SCENARIO,
            mf.span,
            format!("motion `{}`: {}", mf.name, e.message()),
        )
        .label(format!("`{}`", mf.path));
        if let Some(h) = e.hint() {
            d = d.hint(h);
        }
        diagnostic(loaded, d)
    };
    let trajectory = Trajectory::new(&table, &maps, free.len(), smoothing).map_err(fail)?;
    let samples = (trajectory.end() - trajectory.start()) / step;
    if !(samples <= 1e8) {
        return Err(diagnostic(
            loaded,
            Diagnostic::error(
                codes::SCENARIO,
                mf.span,
                format!(
                    "motion `{}` spans {samples:.3e} model steps; at most 1e8",
                    mf.name
                ),
            )
            .label("this motion")
            .hint("a longer step, or a shorter motion file"),
        ));
    }
    let motion = trajectory.resample(step).map_err(fail)?;
    Ok(InverseRun {
        motion,
        rest: initial.q,
        measured: initial.z,
        loop_tolerance: LOOP_TOLERANCE,
        pacing: Pacing::Offline,
        record_steps: RecordSteps::ALL,
        time_recording: false,
    })
}

/// Refuses a motion that violates the model's loop constraints beyond
/// [`LOOP_TOLERANCE`], naming the worst time and constraint.
pub(crate) fn check_loops(
    loaded: &LoadedModel,
    compiled: &CompiledModel,
    mf: &MotionFile,
    run: &InverseRun,
) -> Result<(), Failure> {
    let Some(worst) = worst_loop_violation(compiled, run) else {
        return Ok(());
    };
    if worst.residual.abs() <= LOOP_TOLERANCE {
        return Ok(());
    }
    let model = &loaded.model;
    // The constraint's loop and hold, in the order the compiler numbers them.
    let mut at = 0;
    let mut place = (mf.span, format!("constraint {}", worst.constraint));
    let mut residual_unit = "";
    for l in &model.loops {
        for h in &l.holds {
            if at == worst.constraint {
                let unit = if h.kind == hilc_lang::model::MotionKind::Translate {
                    "m"
                } else {
                    "rad"
                };
                place = (
                    h.span,
                    format!(
                        "`{}` of loop `{}`",
                        loaded.sources.text(h.span).trim_end_matches(';'),
                        l.name
                    ),
                );
                residual_unit = unit;
            }
            at += 1;
        }
    }
    let d = Diagnostic::error(
        codes::SCENARIO,
        mf.span,
        format!(
            "motion `{}` violates {} by {:.3e} {residual_unit} at t = {:.4} s (tolerance {:.0e})",
            mf.name, place.1, worst.residual, worst.time, LOOP_TOLERANCE
        ),
    )
    .label("this motion")
    .note(place.0, "the constraint")
    .hint("an inverse run needs a motion that closes the model's loops: prescribe coordinates computed on this model (e.g. by inverse kinematics with the same loop)");
    Err(diagnostic(loaded, d))
}
