//! Reactions along the measured coordinates (docs/theory.md §5.1): the
//! generalised force Q_z the rig must supply along each measured coordinate
//! z̄_k so that z̄ stays where it was measured (ż̄ = z̈̄ = 0) while the free
//! coordinates move with the given q̈.
//!
//! Treating z̄ as coordinates when differentiating, then setting
//! ż̄ = z̈̄ = 0, the equation of motion along z̄_k reads
//!
//! ```text
//! Q_z,k = Σ_i J_Ti,zkᵀ m_i (J_Ti q̈ + ā_i − g)
//!             + J_Ri,zkᵀ (I_i (J_Ri q̈ + ᾱ_i) + ω_i × I_i ω_i)
//!         − τl,zk − τcontact,zk
//! J_Ti,zk = ∂r_i/∂z̄_k,   J_Ri,zk = ∂ω_i/∂ż̄_k,   τl,zk = Σ_l F_l · (−∂L_l/∂z̄_k)
//! τcontact,zk = − Σ_c F_c ∂δ_c/∂z̄_k
//! ```
//!
//! (the `− g` term is `− τg,zk = − Σ_i J_Ti,zkᵀ m_i g`), with I_i the
//! inertia about the centre of mass in ground axes and ā_i, ᾱ_i of
//! [`crate::derive::kinematics`] (driven coordinates included). The contact forces
//! F_c and penetrations δ_c are those of [`crate::derive::contacts`] (with ż̄ = 0 in
//! δ̇), so a plane carried by the rig pressing on a body adds the contact
//! force projected on z̄.
//!
//! Sign convention: Q_z is the generalised force the rig (through the
//! implant) exerts **on the model** along +z̄_k, so that the equations of
//! motion along z̄ hold with Q_z on the right-hand side. A bob hanging from
//! a measured vertical translation at rest needs `Q_z = +m |g|` along up.
//! Units: N for a translation, N·m for a rotation.
//!
//! Not included: muscle forces and loop-closure forces, which need the
//! muscle tensions F_j and the loop forces λc a runtime finds by static
//! optimisation, and applied feedback torques. For the first two
//! the acceleration stage also provides the muscle moment arms along z̄,
//! `−∂L_j/∂z̄` (b_z per muscle), and `G_z = ∂g/∂z̄` (b_c×b_z), so that with
//! `M q̈ + τc = τg + τl + τm + Gᵀ λc` the complete reaction is
//!
//! ```text
//! Q_z,total = Q_z − Σ_j F_j (−∂L_j/∂z̄) − G_zᵀ λc
//! ```
//!
//! Guarantees: Q_z equals the last b_z entries of the textbook inverse
//! dynamics (RNEA) of the same tree with the measured coordinates turned
//! into free ones, evaluated at q̇_z = q̈_z = 0 (tested in
//! `tests/tests/reactions.rs`).

use crate::derive::contacts::ContactTerms;
use crate::derive::geometry::{self, Mat3, Vec3};
use crate::derive::kinematics::{BodyMotion, Frames};
use crate::derive::lower::Lowering;
use crate::derive::paths::{LigamentTerms, MuscleTerms};
use crate::error::CompileError;
use crate::ir::expr::ExprId;

/// `−∂L_j/∂z̄` of every muscle (b_z each) and `G_z = ∂g/∂z̄` (b_c×b_z,
/// row-major) for the loop residuals `residual`: the muscle and loop terms
/// a runtime adds to Q_z (see the module docs).
pub(crate) fn measured_force_directions(
    lw: &mut Lowering,
    muscles: &[MuscleTerms],
    residual: &[ExprId],
) -> (Vec<Vec<ExprId>>, Vec<ExprId>) {
    let z_slots = lw.state.z.clone();
    let g = &mut lw.graph;
    let arms = muscles
        .iter()
        .map(|m| {
            z_slots
                .iter()
                .map(|&s| {
                    let d = g.diff(m.path.length, s);
                    g.neg(d)
                })
                .collect()
        })
        .collect();
    let jacobian = residual
        .iter()
        .flat_map(|&r| z_slots.iter().map(move |&s| (r, s)))
        .map(|(r, s)| g.diff(r, s))
        .collect();
    (arms, jacobian)
}

/// What body i needs to move as it does, per body: the force
/// `m_i (v̇_i − g)` through its centre of mass and the moment
/// `I_i ω̇_i + ω_i × I_i ω_i` about it (ground axes), at the q̈ of the input
/// slots `qdd`.
pub(crate) fn body_wrenches(
    lw: &mut Lowering,
    bodies: &[BodyMotion],
    qdd: &[u32],
) -> Result<Vec<(Vec3, Vec3)>, CompileError> {
    let model = lw.model;
    let gravity = lw.vector(model.gravity)?;
    let qdd: Vec<ExprId> = qdd.iter().map(|&s| lw.graph.input(s)).collect();
    let mut out = Vec::with_capacity(bodies.len());
    for (body, motion) in model.bodies.iter().zip(bodies) {
        let mass = lw.scalar(body.mass)?;
        let inertia_body: Mat3 = lw.matrix(body.inertia)?;
        let g = &mut lw.graph;
        let inertia = geometry::congruence_symmetric(g, &motion.pose.rotation, &inertia_body);
        let mut acc = geometry::sub(g, motion.com_acceleration_bias, gravity);
        let mut alpha = motion.angular_acceleration_bias;
        for (k, &a) in qdd.iter().enumerate() {
            let t = geometry::scale(g, a, motion.translational_jacobian[k]);
            acc = geometry::add(g, acc, t);
            let r = geometry::scale(g, a, motion.rotational_jacobian[k]);
            alpha = geometry::add(g, alpha, r);
        }
        let force = geometry::scale(g, mass, acc);
        let w = motion.angular_velocity;
        let iw = geometry::mat_vec(g, &inertia, w);
        let i_alpha = geometry::mat_vec(g, &inertia, alpha);
        let gyro = geometry::cross(g, w, iw);
        out.push((force, geometry::add(g, i_alpha, gyro)));
    }
    Ok(out)
}

/// Q_z (b_z entries, measured-coordinate order) as expressions of t, q, q̇,
/// q̈, z̄ and the parameters, from each body's `wrenches` ([`body_wrenches`]).
pub(crate) fn measured_reactions(
    lw: &mut Lowering,
    frames: &Frames,
    bodies: &[BodyMotion],
    wrenches: &[(Vec3, Vec3)],
    ligaments: &[LigamentTerms],
    contacts: &[ContactTerms],
) -> Result<Vec<ExprId>, CompileError> {
    let z_slots = lw.state.z.clone();
    let zero = lw.graph.constant(0.0);
    let mut reaction = vec![zero; z_slots.len()];
    if z_slots.is_empty() {
        return Ok(reaction);
    }
    for (i, (motion, (force, moment))) in bodies.iter().zip(wrenches).enumerate() {
        let g = &mut lw.graph;
        // J_T,z and J_R,z: a body that z̄ does not move adds nothing.
        let jt_z: Vec<[ExprId; 3]> = z_slots
            .iter()
            .map(|&s| motion.com.map(|c| g.diff(c, s)))
            .collect();
        let jr_z = &frames.measured_rate_jacobians[i];
        let moves = |v: &[ExprId; 3], g: &crate::ir::expr::Graph| {
            v.iter().any(|&x| g.as_const(x) != Some(0.0))
        };
        if !jt_z.iter().chain(jr_z).any(|v| moves(v, g)) {
            continue;
        }
        for (k, q) in reaction.iter_mut().enumerate() {
            let lin = geometry::dot(g, jt_z[k], *force);
            let ang = geometry::dot(g, jr_z[k], *moment);
            let c = g.add(lin, ang);
            *q = g.add(*q, c);
        }
    }
    // − τl,z = + Σ F_l ∂L_l/∂z̄.
    for l in ligaments {
        for (k, &s) in z_slots.iter().enumerate() {
            let g = &mut lw.graph;
            let dl = g.diff(l.path.length, s);
            if g.as_const(dl) == Some(0.0) {
                continue;
            }
            let c = g.mul(l.force, dl);
            reaction[k] = g.add(reaction[k], c);
        }
    }
    // − τcontact,z = + Σ F_c ∂δ_c/∂z̄.
    for c in contacts {
        for (k, &s) in z_slots.iter().enumerate() {
            let g = &mut lw.graph;
            let dd = g.diff(c.penetration, s);
            if g.as_const(dd) == Some(0.0) {
                continue;
            }
            let push = g.mul(c.force, dd);
            reaction[k] = g.add(reaction[k], push);
        }
    }
    Ok(reaction)
}
