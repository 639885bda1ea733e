//! Smooth point–plane penalty contacts (LANGUAGE.md, "Contacts"): the
//! penetration of a body's point behind a plane, the normal force of a
//! spring–damper that is C¹ in the penetration, and its generalised force.
//!
//! With the plane's unit normal and origin in ground, `n_w = S_plane · n/|n|`
//! and `o_w = r_plane + S_plane · o`, the point `p_w = r_body + S_body · p`,
//! the smoothing length s (m), the stiffness k (N/m) and the damping c
//! (N·s/m):
//!
//! ```text
//! δ   = n_w · (o_w − p_w)                 penetration, m (> 0 behind the plane)
//! δ̇   = D δ                               its rate, m/s (D of crate::derive::derivative)
//! F_e = 0                  for δ ≤ 0
//!       k δ² / (2 s)       for 0 < δ ≤ s  (toe region)
//!       k (δ − s/2)        for δ > s      (linear)
//! F_d = c δ̇ · min(δ/s, 1)  for δ > 0, else 0
//! F   = max(F_e + F_d, 0)                 normal force, N
//! τ_contact = − Σ F ∂δ/∂q                 generalised force (f), right-hand side
//! ```
//!
//! so that `M q̈ + τc = τg + τl + τ_contact + …`. The contact acts on the
//! point's body and on the plane's body alike: both enter δ, and the one
//! derivative ∂δ/∂q distributes the force (and its reaction) over every
//! coordinate that moves either.
//!
//! Built on the graph as `d = max(δ, 0)`, `m = min(d, s)`:
//! `F_e = k (m²/(2s) + d − m)`, `F_d = c δ̇ m/s`, which is the law above
//! piece by piece.
//!
//! Guarantees:
//! - F_e is C¹ in δ: value and slope (0 at δ = 0; k δ/s → k at δ = s) are
//!   continuous at 0 and at s; F_d is continuous (zero at touch-down), so
//!   F is continuous in δ and δ̇ and an integrator sees no jump.
//! - F ≥ 0: a contact pushes, never pulls (a fast separation clips the
//!   damping at zero force instead of gluing the point to the plane).
//! - Out of contact (δ ≤ 0) F, and so τ_contact, are exactly 0.
//!
//! The measured coordinates contribute `−τ_contact,z = + F ∂δ/∂z̄` to the
//! reactions Q_z of [`crate::derive::reactions`], and τ_contact is part of the τ
//! whose Jacobians [`crate::derive::force_jacobians`] derives.

use crate::derive::geometry;
use crate::derive::kinematics::Frames;
use crate::derive::lower::Lowering;
use crate::error::CompileError;
use crate::ir::expr::ExprId;

/// The symbolic terms of one contact (SI).
pub(crate) struct ContactTerms {
    /// δ, m.
    pub penetration: ExprId,
    /// δ̇ = D δ, m/s.
    pub penetration_rate: ExprId,
    /// F ≥ 0, N.
    pub force: ExprId,
}

/// δ = n_w · (o_w − p_w) of contact `c` with the frames placed by `frames`.
pub(crate) fn penetration(
    lw: &mut Lowering,
    frames: &Frames,
    c: &hilc_lang::model::Contact,
) -> Result<ExprId, CompileError> {
    let point_local = lw.vector(c.point)?;
    let point = frames.point(lw, c.point_frame, point_local)?;
    let origin_local = lw.vector(c.plane_origin)?;
    let origin = frames.point(lw, c.plane_frame, origin_local)?;
    let normal_local = lw.vector(c.plane_normal)?;
    let plane = frames.pose(lw, c.plane_frame)?;
    let g = &mut lw.graph;
    let unit = geometry::unit(g, normal_local);
    let normal = geometry::mat_vec(g, &plane.rotation, unit);
    let gap = geometry::sub(g, origin, point);
    Ok(geometry::dot(g, normal, gap))
}

/// δ, δ̇ and F of every contact, in model order (see the module docs).
pub(crate) fn contacts(
    lw: &mut Lowering,
    frames: &Frames,
) -> Result<Vec<ContactTerms>, CompileError> {
    let model = lw.model;
    let mut out = Vec::with_capacity(model.contacts.len());
    for c in &model.contacts {
        let penetration = penetration(lw, frames, c)?;
        let stiffness = lw.scalar(c.stiffness)?;
        let damping = lw.scalar(c.damping)?;
        let smoothing = lw.scalar(c.smoothing)?;
        let penetration_rate = lw.rate(penetration);
        let g = &mut lw.graph;
        let zero = g.constant(0.0);
        let half = g.constant(0.5);
        // d = max(δ, 0), m = min(d, s): the toe part m and the linear part d − m.
        let depth = g.max(penetration, zero);
        let toe = g.min(depth, smoothing);
        let toe2 = g.powi(toe, 2);
        let toe_energy = g.mul(half, toe2);
        let toe_force = g.div(toe_energy, smoothing);
        let linear = g.sub(depth, toe);
        let elastic_per_k = g.add(toe_force, linear);
        let elastic = g.mul(stiffness, elastic_per_k);
        // min(δ/s, 1) for δ > 0, 0 otherwise.
        let engagement = g.div(toe, smoothing);
        let rate_force = g.mul(damping, penetration_rate);
        let viscous = g.mul(rate_force, engagement);
        let total = g.add(elastic, viscous);
        let force = g.max(total, zero);
        out.push(ContactTerms {
            penetration,
            penetration_rate,
            force,
        });
    }
    Ok(out)
}

/// τ_contact = − Σ_c F_c ∂δ_c/∂q (f), right-hand side.
pub(crate) fn contact_forces(lw: &mut Lowering, contacts: &[ContactTerms]) -> Vec<ExprId> {
    let f = lw.state.q.len();
    let zero = lw.graph.constant(0.0);
    let mut tau = vec![zero; f];
    for c in contacts {
        let partials = lw.partials_q(c.penetration);
        let g = &mut lw.graph;
        for (t, d) in tau.iter_mut().zip(partials) {
            if g.as_const(d) == Some(0.0) {
                continue;
            }
            let push = g.mul(c.force, d);
            *t = g.sub(*t, push);
        }
    }
    tau
}
