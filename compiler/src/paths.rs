//! Muscle and ligament paths: lengths, moment arms, rates, and ligament
//! forces from their laws.
//!
//! A path is a chain of straight segments through its points, each given
//! in a body (or ground) frame and placed in ground by that frame's pose;
//! a point's location may depend on coordinates (a moving point). A point
//! with `when c` is on the path only while c holds: the length is built as
//!
//! ```text
//! P_0 = p_0,  on_0 = c_0
//! L  += if c_j ∧ on_{j−1} { |p_j − P_{j−1}| } else { 0 }
//! P_j = if c_j { p_j } else { P_{j−1} },  on_j = on_{j−1} ∨ c_j
//! ```
//!
//! so the segments join consecutive active points (unconditional points
//! fold to the plain sum `L = Σ |p_{j+1} − p_j|`).
//!
//! Per path: `moment_arms = −∂L/∂q` (f; the generalised force of a unit
//! tension, `JtB` of the CLI contract) and `L̇ = D L`. Per ligament: slack
//! length l0 (given, or `l0 = L⁰/(1 + ε_ref)` with L⁰ the length in the
//! initial pose, substituted symbolically), strain `ε = (L − l0)/l0`,
//! strain rate `ε̇ = L̇/l0`, tension `F = law(inputs…, args…)` with the
//! law's leading inputs supplied by name, and the generalised force
//! `τl = Σ F · (−∂L/∂q)`.

use crate::error::CompileError;
use crate::expr::ExprId;
use crate::geometry::{self, Vec3};
use crate::kinematics::Frames;
use crate::lower::{Lowered, Lowering};
use hilc_lang::model::{LawInput, PathPoint, SlackSpec};
use std::collections::HashMap;

/// Geometry of one path.
pub(crate) struct PathGeometry {
    pub length: ExprId,
    /// −∂L/∂q_k.
    pub moment_arms: Vec<ExprId>,
    pub length_rate: ExprId,
}

pub(crate) struct MuscleTerms {
    pub path: PathGeometry,
    pub max_force: ExprId,
    pub weight: ExprId,
}

pub(crate) struct LigamentTerms {
    pub path: PathGeometry,
    pub slack_length: ExprId,
    pub strain: ExprId,
    pub strain_rate: ExprId,
    pub force: ExprId,
}

/// The length of a path through `points` placed by `frames`.
pub(crate) fn path_length(lw: &mut Lowering, frames: &Frames, points: &[PathPoint]) -> Result<ExprId, CompileError> {
    let mut length = lw.graph.constant(0.0);
    let mut last: Option<(Vec3, ExprId)> = None;
    for pt in points {
        let local = lw.vector(pt.location)?;
        let p = frames.point(lw, pt.frame, local)?;
        let active = match pt.when {
            Some(c) => lw.boolean(c)?,
            None => lw.graph.constant(1.0),
        };
        let g = &mut lw.graph;
        last = Some(match last {
            None => (p, active),
            Some((prev, on_before)) => {
                let d = geometry::sub(g, p, prev);
                let seg = geometry::norm(g, d);
                let counts = g.and(active, on_before);
                let zero = g.constant(0.0);
                let add = g.select(counts, seg, zero);
                length = g.add(length, add);
                let point = std::array::from_fn(|i| g.select(active, p[i], prev[i]));
                (point, g.or(on_before, active))
            }
        });
    }
    Ok(length)
}

fn path_geometry(lw: &mut Lowering, frames: &Frames, points: &[PathPoint]) -> Result<PathGeometry, CompileError> {
    let length = path_length(lw, frames, points)?;
    let partials = lw.partials_q(length);
    let moment_arms = partials.into_iter().map(|d| lw.graph.neg(d)).collect();
    let length_rate = lw.rate(length);
    Ok(PathGeometry {
        length,
        moment_arms,
        length_rate,
    })
}

pub(crate) fn muscles(lw: &mut Lowering, frames: &Frames) -> Result<Vec<MuscleTerms>, CompileError> {
    let model = lw.model;
    model
        .muscles
        .iter()
        .map(|mu| {
            Ok(MuscleTerms {
                path: path_geometry(lw, frames, &mu.path)?,
                max_force: lw.scalar(mu.max_force)?,
                weight: lw.scalar(mu.weight)?,
            })
        })
        .collect()
}

pub(crate) fn ligaments(
    lw: &mut Lowering,
    frames: &Frames,
    initial_pose: &HashMap<u32, ExprId>,
) -> Result<Vec<LigamentTerms>, CompileError> {
    let model = lw.model;
    let mut out = Vec::with_capacity(model.ligaments.len());
    for lig in &model.ligaments {
        let path = path_geometry(lw, frames, &lig.path)?;
        let slack_length = match lig.slack {
            SlackSpec::Length(e) => lw.scalar(e)?,
            SlackSpec::RefStrain(e) => {
                let eps = lw.scalar(e)?;
                let g = &mut lw.graph;
                let l_initial = g.substitute(path.length, initial_pose);
                let one = g.constant(1.0);
                let den = g.add(one, eps);
                g.div(l_initial, den)
            }
        };
        let g = &mut lw.graph;
        let stretch = g.sub(path.length, slack_length);
        let strain = g.div(stretch, slack_length);
        let strain_rate = g.div(path.length_rate, slack_length);
        let mut args: Vec<Lowered> = lig
            .law
            .inputs
            .iter()
            .map(|i| {
                Lowered::Scalar(match i {
                    LawInput::Strain => strain,
                    LawInput::StrainRate => strain_rate,
                    LawInput::Length => path.length,
                    LawInput::LengthRate => path.length_rate,
                    LawInput::SlackLength => slack_length,
                })
            })
            .collect();
        for &a in &lig.law.args {
            args.push(lw.lower(a)?);
        }
        let force = match lw.call(lig.law.func, args, lig.law.span)? {
            Lowered::Scalar(x) => x,
            _ => {
                return Err(CompileError::malformed(
                    format!("the law of ligament `{}` does not return a scalar", lig.name),
                    lig.law.span,
                ));
            }
        };
        out.push(LigamentTerms {
            path,
            slack_length,
            strain,
            strain_rate,
            force,
        });
    }
    Ok(out)
}

/// τl = Σ_l F_l · (−∂L_l/∂q).
pub(crate) fn ligament_forces(lw: &mut Lowering, ligaments: &[LigamentTerms]) -> Vec<ExprId> {
    let f = lw.state.q.len();
    let g = &mut lw.graph;
    let zero = g.constant(0.0);
    let mut tau = vec![zero; f];
    for l in ligaments {
        for (k, t) in tau.iter_mut().enumerate() {
            let c = g.mul(l.force, l.path.moment_arms[k]);
            *t = g.add(*t, c);
        }
    }
    tau
}
