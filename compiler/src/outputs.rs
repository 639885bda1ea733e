//! The model's `output` items (LANGUAGE.md, "Outputs"), compiled into the
//! outputs stage.
//!
//! Each output is an expression of coordinates, time and parameters, with
//! queries:
//!
//! ```text
//! position(B, v)      o_B + S_B v            (a point fixed in body B, m)
//! length(muscle|lig)  L                      (path length, m)
//! force(ligament)     F                      (tension from the law, N)
//! force(contact)      F                      (normal force, N; crate::contacts)
//! reaction(J)         F_J with  a_k · F_J = Q_z,k  for J's three measured
//!                     translations, a_k = ∂o_child/∂z̄_k (ground axes):
//!                     F_J = (Q_1 a_2×a_3 + Q_2 a_3×a_1 + Q_3 a_1×a_2) / (a_1 · a_2×a_3)
//! ```
//!
//! `reaction(J)` is the force the joint (the rig, through the implant)
//! exerts on J's child body, from the generalised reactions Q_z of
//! [`crate::reactions`] (same exclusions: no muscle or loop forces); a
//! moment along measured translations does no work, so the three
//! projections determine the force exactly.
//!
//! Shapes: a scalar is 1 slot, a condition 1 slot (1.0/0.0), a vector 3, a
//! matrix 9 (row-major). A vector is expressed in the axes of its
//! `in FRAME` (ground by default): `S_Fᵀ v`; only the axes change, not the
//! origin (a position `in pelvis` is `S_pelvisᵀ p`, p measured from ground's
//! origin). Matrices are not re-expressed. Units: the SI unit of the
//! output's dimension.
//!
//! Filled by the runtime ([`OutputSource::Runtime`]): an output that is
//! exactly `force(muscle)` or `activation(muscle)` — quantities that need
//! static optimisation, which the compiled code does not have. Its slots
//! hold NaN until a runtime writes them.
//!
//! Guarantees: an output the compiler cannot evaluate (such a query inside a
//! larger expression, `reaction` of a joint without three independent
//! measured translations, `reaction_moment`) is a
//! [`CompileError::Unsupported`] with the output's span, at compile time.

use crate::contacts::ContactTerms;
use crate::error::CompileError;
use crate::expr::ExprId;
use crate::geometry::{self, Vec3};
use crate::kinematics::Frames;
use crate::layout::OutputSource;
use crate::lower::{Lowered, Lowering, QueryValues};
use crate::paths::{LigamentTerms, MuscleTerms};
use hilc_lang::model::{Amount, CoordKind, Ex, FrameRef, JointId, Model, MotionKind, Query, Shape};

/// Name, number of slots, SI unit and source of every output, from the
/// checked types alone (the layout is made before anything is lowered).
pub(crate) fn describe(model: &Model) -> Vec<(String, usize, String, OutputSource)> {
    model
        .outputs
        .iter()
        .map(|o| {
            let ty = model.exprs.ty(o.expr);
            let len = match ty.shape {
                Shape::Scalar | Shape::Bool => 1,
                Shape::Vec3 => 3,
                Shape::Mat3 => 9,
            };
            let source = match *model.exprs.get(o.expr) {
                Ex::Query(q @ (Query::MuscleForce(_) | Query::Activation(_))) => {
                    OutputSource::Runtime(q)
                }
                _ => OutputSource::Compiled,
            };
            (o.name.clone(), len, ty.dim.si_unit(), source)
        })
        .collect()
}

/// Lowers every output (see the module docs). `reaction` is Q_z of
/// [`crate::reactions::measured_reactions`]. Per output (in [`describe`]
/// order) its component expressions; empty for one the runtime fills.
pub(crate) fn outputs(
    lw: &mut Lowering,
    frames: &Frames,
    muscles: &[MuscleTerms],
    ligaments: &[LigamentTerms],
    contacts: &[ContactTerms],
    reaction: &[ExprId],
) -> Result<Vec<Vec<ExprId>>, CompileError> {
    let model = lw.model;
    if model.outputs.is_empty() {
        return Ok(Vec::new());
    }
    let mut values = QueryValues {
        poses: frames.poses.iter().map(|p| (p.origin, p.rotation)).collect(),
        ..QueryValues::default()
    };
    for (j, m) in muscles.iter().enumerate() {
        let id = hilc_lang::model::MuscleId(j as u32);
        values.values.insert(Query::MuscleLength(id), Lowered::Scalar(m.path.length));
        let why = format!(
            "`force`/`activation` of muscle `{}` inside an expression (they come from static optimisation; \
             an output that is exactly the query is filled by the runtime)",
            model.muscles[j].name
        );
        values.unsupported.insert(Query::MuscleForce(id), why.clone());
        values.unsupported.insert(Query::Activation(id), why);
    }
    for (j, l) in ligaments.iter().enumerate() {
        let id = hilc_lang::model::LigamentId(j as u32);
        values.values.insert(Query::LigamentLength(id), Lowered::Scalar(l.path.length));
        values.values.insert(Query::LigamentForce(id), Lowered::Scalar(l.force));
    }
    for (j, c) in contacts.iter().enumerate() {
        let id = hilc_lang::model::ContactId(j as u32);
        values.values.insert(Query::ContactForce(id), Lowered::Scalar(c.force));
    }
    // Reactions of the joints the outputs ask for.
    for i in 0..model.exprs.len() {
        let id = hilc_lang::model::ExprId(i as u32);
        match *model.exprs.get(id) {
            Ex::Query(q @ Query::ReactionForce(j)) if !values.values.contains_key(&q) => {
                match joint_reaction_force(lw, frames, j, reaction)? {
                    Ok(force) => {
                        values.values.insert(q, Lowered::Vector(force));
                    }
                    Err(why) => {
                        values.unsupported.insert(q, why);
                    }
                }
            }
            Ex::Query(q @ Query::ReactionMoment(j)) => {
                let name = model.joints.get(j.index()).map_or("?", |x| x.name.as_str());
                values.unsupported.insert(
                    q,
                    format!("`reaction_moment({name})` (only the force along measured translations is compiled)"),
                );
            }
            _ => {}
        }
    }
    lw.queries = Some(values);

    let mut out = Vec::with_capacity(model.outputs.len());
    for (o, (_, len, _, source)) in model.outputs.iter().zip(describe(model)) {
        if source != OutputSource::Compiled {
            out.push(Vec::new());
            continue;
        }
        let lowered = lw.lower(o.expr).map_err(|e| match e {
            CompileError::Unsupported { what, .. } => {
                CompileError::unsupported(format!("{what} in output `{}`", o.name), o.span)
            }
            other => other,
        })?;
        let values: Vec<ExprId> = match lowered {
            Lowered::Scalar(x) => vec![x],
            Lowered::Bool(b) => {
                let g = &mut lw.graph;
                let (one, zero) = (g.constant(1.0), g.constant(0.0));
                vec![g.select(b, one, zero)]
            }
            Lowered::Vector(v) => match o.frame {
                FrameRef::Ground => v.to_vec(),
                f => {
                    let pose = frames.pose(lw, f)?;
                    geometry::mat_t_vec(&mut lw.graph, &pose.rotation, v).to_vec()
                }
            },
            Lowered::Matrix(m) => m.to_vec(),
        };
        if values.len() != len {
            return Err(CompileError::malformed(
                format!("output `{}` has {} components for its type", o.name, values.len()),
                o.span,
            ));
        }
        out.push(values);
    }
    lw.queries = None;
    Ok(out)
}

/// The reaction force of joint `j` on its child from Q_z, or why it cannot
/// be compiled.
fn joint_reaction_force(
    lw: &mut Lowering,
    frames: &Frames,
    j: JointId,
    reaction: &[ExprId],
) -> Result<Result<Vec3, String>, CompileError> {
    let model = lw.model;
    let Some(joint) = model.joints.get(j.index()) else {
        return Err(CompileError::malformed(format!("joint {} does not exist", j.0), model.span));
    };
    let measured: Vec<usize> = joint
        .motions
        .iter()
        .filter(|m| m.kind == MotionKind::Translate)
        .filter_map(|m| match m.amount {
            Amount::Coord(c) if model.coord(c).kind == CoordKind::Measured => Some(model.coord(c).index),
            _ => None,
        })
        .collect();
    if measured.len() != 3 {
        return Ok(Err(format!(
            "`reaction({})`: the force is compiled for a joint with three measured translations, `{}` has {}",
            joint.name,
            joint.name,
            measured.len()
        )));
    }
    let Some(pose) = frames.poses.get(joint.child.index()) else {
        return Err(CompileError::malformed(format!("joint `{}` places a missing body", joint.name), joint.span));
    };
    let origin = pose.origin;
    let mut axes = [[ExprId(0); 3]; 3];
    let mut q = [ExprId(0); 3];
    for (n, &k) in measured.iter().enumerate() {
        let (Some(&slot), Some(&qk)) = (lw.state.z.get(k), reaction.get(k)) else {
            return Err(CompileError::malformed(format!("measured coordinate {k} has no slot"), joint.span));
        };
        axes[n] = origin.map(|c| lw.graph.diff(c, slot));
        q[n] = qk;
    }
    let g = &mut lw.graph;
    let c23 = geometry::cross(g, axes[1], axes[2]);
    let c31 = geometry::cross(g, axes[2], axes[0]);
    let c12 = geometry::cross(g, axes[0], axes[1]);
    let det = geometry::dot(g, axes[0], c23);
    if let Some(d) = g.as_const(det)
        && d.abs() < 1e-12
    {
        return Ok(Err(format!(
            "`reaction({})`: the measured translation axes of `{}` are not independent",
            joint.name, joint.name
        )));
    }
    let t1 = geometry::scale(g, q[0], c23);
    let t2 = geometry::scale(g, q[1], c31);
    let t3 = geometry::scale(g, q[2], c12);
    let s = geometry::add(g, t1, t2);
    let s = geometry::add(g, s, t3);
    Ok(Ok(s.map(|x| g.div(x, det))))
}
