//! Loop-closure constraints g(q, z̄, t) = 0 and their derivatives (seed
//! eqs. 2.9–2.11).
//!
//! For a loop from frame A to frame B, the relative pose of B in A's axes
//! is `R_rel = S_Aᵀ S_B`, `r_rel = S_Aᵀ (o_B − o_A)` (body-frame origins).
//! Each hold with unit axis u (the written axis normalised, in A's axes)
//! is one scalar constraint:
//!
//! ```text
//! translate, no target:   g = u · (r_rel − r_rel⁰)
//! translate, target c:    g = u · r_rel − c
//! rotate, no target:      g = u · axial(R_rel · R_rel⁰ᵀ)
//! rotate, target θ:       g = u · axial(R_rel · Rot(u, θ)ᵀ)
//! ```
//!
//! where `·⁰` is the expression in the initial pose (q at its initial
//! values, z̄ = 0, t = 0; substituted symbolically, so it stays a function
//! of the parameters) and `axial(A) = ½ (A₂₁ − A₁₂, A₀₂ − A₂₀, A₁₀ − A₀₁)`
//! (for a rotation by φ about n it is sin φ · n). A rotate target is thus
//! an angle about u measured from A's axes.
//!
//! Derivatives, with the total derivative D of [`crate::derive::derivative`]:
//! `G = ∂g/∂q` (b_c × f), `ġ = D g = G q̇ + ∂g/∂t`, and
//! `η̄ = D(D g)` at q̈ = 0. Sign convention: the acceleration-level
//! constraint is `d²g/dt² = G q̈ + η̄ = 0`, i.e. η̄ sits on the same side as
//! G q̈ (η̄ = Ġ q̇ for scleronomic loops, plus the ∂/∂t terms of driven
//! coordinates).

use crate::derive::geometry;
use crate::derive::kinematics::Frames;
use crate::derive::lower::Lowering;
use crate::error::CompileError;
use crate::ir::expr::ExprId;
use hilc_lang::model::MotionKind;
use std::collections::HashMap;

/// The stacked constraints of all loops, one row per hold.
pub(crate) struct Constraints {
    pub residual: Vec<ExprId>,
    /// Row-major b_c × f.
    pub jacobian: Vec<ExprId>,
    pub rate: Vec<ExprId>,
    pub bias: Vec<ExprId>,
}

pub(crate) fn constraints(
    lw: &mut Lowering,
    frames: &Frames,
    initial_pose: &HashMap<u32, ExprId>,
) -> Result<Constraints, CompileError> {
    let residual = residuals(lw, frames, initial_pose)?;
    let mut jacobian = Vec::with_capacity(residual.len() * lw.state.q.len());
    let mut rate = Vec::with_capacity(residual.len());
    let mut bias = Vec::with_capacity(residual.len());
    for &row in &residual {
        jacobian.extend(lw.partials_q(row));
        let r = lw.rate(row);
        rate.push(r);
        bias.push(lw.rate(r));
    }
    Ok(Constraints {
        residual,
        jacobian,
        rate,
        bias,
    })
}

/// The residuals g, one per hold, with the frames placed by `frames` and the
/// references `·⁰` taken through `initial_pose`.
pub(crate) fn residuals(
    lw: &mut Lowering,
    frames: &Frames,
    initial_pose: &HashMap<u32, ExprId>,
) -> Result<Vec<ExprId>, CompileError> {
    let model = lw.model;
    let mut residual = Vec::new();
    for lp in &model.loops {
        let a = frames.pose(lw, lp.from)?;
        let b = frames.pose(lw, lp.to)?;
        let g = &mut lw.graph;
        let at = geometry::transpose(&a.rotation);
        let rel_rotation = geometry::mat_mul(g, &at, &b.rotation);
        let d = geometry::sub(g, b.origin, a.origin);
        let rel_origin = geometry::mat_vec(g, &at, d);
        for hold in &lp.holds {
            let axis = lw.vector(hold.axis)?;
            let target = hold.target.map(|t| lw.scalar(t)).transpose()?;
            let g = &mut lw.graph;
            let u = geometry::unit(g, axis);
            let row = match (hold.kind, target) {
                (MotionKind::Translate, None) => {
                    let r0 = rel_origin.map(|x| g.substitute(x, initial_pose));
                    let d = geometry::sub(g, rel_origin, r0);
                    geometry::dot(g, u, d)
                }
                (MotionKind::Translate, Some(c)) => {
                    let p = geometry::dot(g, u, rel_origin);
                    g.sub(p, c)
                }
                (MotionKind::Rotate, target) => {
                    let reference = match target {
                        None => rel_rotation.map(|x| g.substitute(x, initial_pose)),
                        Some(theta) => geometry::axis_rotation(g, u, theta),
                    };
                    let e = geometry::mat_mul(g, &rel_rotation, &geometry::transpose(&reference));
                    let ax = geometry::axial(g, &e);
                    geometry::dot(g, u, ax)
                }
            };
            residual.push(row);
        }
    }
    Ok(residual)
}
