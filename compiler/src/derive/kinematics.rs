//! Kinematics of the tree in ground axes: body poses, centre-of-mass
//! positions, Jacobians, velocities and the accelerations at q̈ = 0
//! (seed eqs. 2.3–2.7; docs/theory.md §2).
//!
//! Per joint (in `joint_order`, so a parent is placed first) the child's
//! body frame is
//!
//! ```text
//! T(parent_at) · R(parent_orient) · E1 · … · En · (T(child_at) · R(child_orient))⁻¹
//! ```
//!
//! composed onto the parent's pose, each elementary motion `Ek` a rotation
//! about (Rodrigues) or a translation along the normalised axis `u/|u|` of
//! the frame moved so far, by its amount (a coordinate, a constant, or an
//! expression of coordinates, time and parameters).
//!
//! Per body i, with the total time derivative D of [`crate::derive::derivative`]:
//! - `r_i = o_i + S_i · com_i` (m), `S_i` body → ground;
//! - `J_Ti = ∂r_i/∂q` (3×f) and `J_Ri = ∂ω_i/∂q̇` from the axes of the
//!   motions that move the body (`Frames::motions`): column k is
//!   `Σ_m ∂amount_m/∂q_k · a_m × (r_i − c_m)` (rotations about the axis
//!   `a_m` through `c_m`; `a_m` for translations) and `Σ_m ∂amount_m/∂q_k ·
//!   a_m` over the rotations (a few products per column, where
//!   differentiating `r_i` through the chain of rotations costs a pass over
//!   the chain per coordinate);
//! - `v_i = D r_i = J_Ti q̇ + ∂r_i/∂t`;
//! - `ω_i = ω_parent + Σ_rotations (S_before · u_k) · D(amount_k)`, built
//!   recursively (the rate of a free coordinate is q̇_k, of a measured or
//!   fixed amount 0, of a driven or `by` amount its total derivative);
//! - `ā_i = D v_i`, `ᾱ_i = D ω_i`, so that `v̇_i = J_Ti q̈ + ā_i` and
//!   `ω̇_i = J_Ri q̈ + ᾱ_i` (they contain the rheonomic terms of driven
//!   coordinates).
//!
//! Along the measured coordinates (for the reactions of
//! [`crate::derive::reactions`], which treat z̄ as coordinates): `∂r_i/∂z̄` by
//! differentiation, and `∂ω_i/∂ż̄_k = Σ_rotations (S_before · u) ·
//! ∂amount/∂z̄_k`, accumulated like ω itself (`Frames::measured_rate_jacobians`).

use crate::derive::geometry::{self, Mat3, Vec3};
use crate::derive::lower::Lowering;
use crate::error::CompileError;
use crate::ir::expr::ExprId;
use hilc_lang::model::{Amount, FrameRef, MotionKind};

/// A frame in ground: `x_ground = rotation · x_frame + origin`.
#[derive(Copy, Clone, Debug)]
pub(crate) struct Pose {
    pub origin: Vec3,
    pub rotation: Mat3,
}

/// The symbolic kinematics of one body (ground axes, SI).
#[derive(Clone, Debug)]
pub(crate) struct BodyMotion {
    pub pose: Pose,
    /// Centre of mass r_i.
    pub com: Vec3,
    /// ω_i.
    pub angular_velocity: Vec3,
    /// Columns of J_Ti, one per free coordinate.
    pub translational_jacobian: Vec<Vec3>,
    /// Columns of J_Ri.
    pub rotational_jacobian: Vec<Vec3>,
    /// v_i.
    pub com_velocity: Vec3,
    /// ā_i.
    pub com_acceleration_bias: Vec3,
    /// ᾱ_i.
    pub angular_acceleration_bias: Vec3,
}

/// A rigid velocity (or, in the same shape, a force system) in ground
/// axes, taken at a point P: the angular velocity `w` and the velocity `v`
/// of the moved point at P (for forces: the moment about P and the
/// force). A point `p` moved by it has velocity `v + w × (p − P)`; the
/// power of a force system taken at the same point is `w·n + v·f`.
#[derive(Copy, Clone, Debug)]
pub(crate) struct Twist {
    pub w: Vec3,
    pub v: Vec3,
}

impl Twist {
    /// `self + s · other` (both at the same point).
    pub fn add_scaled(&self, g: &mut crate::ir::expr::Graph, s: ExprId, other: &Twist) -> Twist {
        let w = geometry::scale(g, s, other.w);
        let v = geometry::scale(g, s, other.v);
        Twist {
            w: geometry::add(g, self.w, w),
            v: geometry::add(g, self.v, v),
        }
    }

    /// `self + other` (both at the same point).
    pub fn add(&self, g: &mut crate::ir::expr::Graph, other: &Twist) -> Twist {
        Twist {
            w: geometry::add(g, self.w, other.w),
            v: geometry::add(g, self.v, other.v),
        }
    }

    /// `sᵀ f` of a twist and a force system taken at the same point: the
    /// power of the forces.
    pub fn dot(&self, g: &mut crate::ir::expr::Graph, f: &Twist) -> ExprId {
        let a = geometry::dot(g, self.w, f.w);
        let b = geometry::dot(g, self.v, f.v);
        g.add(a, b)
    }

    /// A force system `(n, f)` taken at Q, taken at P instead: `(n + (Q −
    /// P) × f, f)`, with `d = Q − P`.
    pub fn force_moved(&self, g: &mut crate::ir::expr::Graph, d: Vec3) -> Twist {
        let m = geometry::cross(g, d, self.v);
        Twist {
            w: geometry::add(g, self.w, m),
            v: self.v,
        }
    }
}

/// One elementary motion of the tree whose amount depends on free
/// coordinates (the others add no column to any Jacobian): a rotation
/// about the unit axis `axis` through `point`, or a translation along it,
/// both in ground.
///
/// Everything built on it takes its twist at a point near where it is used
/// ([`MotionAxis::twist_at`]: a centre of mass, a path's first point), so
/// only differences of nearby positions enter and the results do not lose
/// digits when the model sits far from the ground origin.
#[derive(Clone, Debug)]
pub(crate) struct MotionAxis {
    /// The joint's child body: the motion moves its whole subtree.
    pub body: usize,
    /// Its place in `Frames::paths[body]`: the motions before it there are
    /// the ones that move it.
    pub depth: usize,
    pub rotation: bool,
    pub axis: Vec3,
    pub point: Vec3,
    /// `(k, ∂amount/∂q_k)` for every free coordinate the amount depends on.
    pub free: Vec<(usize, ExprId)>,
}

impl MotionAxis {
    /// The rigid velocity a unit rate of the amount gives what it moves,
    /// taken at `p`: `(a, a × (p − c))` for a rotation, `(0, a)` for a
    /// translation.
    pub fn twist_at(&self, g: &mut crate::ir::expr::Graph, p: Vec3) -> Twist {
        if self.rotation {
            let r = geometry::sub(g, p, self.point);
            Twist {
                w: self.axis,
                v: geometry::cross(g, self.axis, r),
            }
        } else {
            Twist {
                w: geometry::zero_vec(g),
                v: self.axis,
            }
        }
    }
}

/// Poses and angular velocities of every body (index = `BodyId`).
pub(crate) struct Frames {
    pub poses: Vec<Pose>,
    pub angular_velocities: Vec<Vec3>,
    /// The motions that depend on free coordinates, parents' before
    /// children's (joint order, then motion order).
    pub motions: Vec<MotionAxis>,
    /// Per body, the indices into `motions` of the motions that move it,
    /// from ground down.
    pub paths: Vec<Vec<usize>>,
    /// Per body, the columns `∂ω_i/∂ż̄_k` (b_z of them, ground axes): the
    /// angular velocity a rate of each measured coordinate would add.
    pub measured_rate_jacobians: Vec<Vec<Vec3>>,
}

impl Frames {
    /// The pose of a frame (ground: identity).
    pub fn pose(&self, lw: &mut Lowering, f: FrameRef) -> Result<Pose, CompileError> {
        match f {
            FrameRef::Ground => Ok(Pose {
                origin: geometry::zero_vec(&mut lw.graph),
                rotation: geometry::identity(&mut lw.graph),
            }),
            FrameRef::Body(b) => self.poses.get(b.index()).copied().ok_or_else(|| {
                CompileError::malformed(format!("body {} does not exist", b.0), lw.model.span)
            }),
        }
    }

    /// A point given in frame `f` (possibly moving: it may depend on
    /// coordinates), in ground.
    pub fn point(&self, lw: &mut Lowering, f: FrameRef, local: Vec3) -> Result<Vec3, CompileError> {
        match f {
            FrameRef::Ground => Ok(local),
            FrameRef::Body(_) => {
                let p = self.pose(lw, f)?;
                let rl = geometry::mat_vec(&mut lw.graph, &p.rotation, local);
                Ok(geometry::add(&mut lw.graph, p.origin, rl))
            }
        }
    }
}

/// Composes every joint onto its parent: body poses and angular
/// velocities.
pub(crate) fn frames(lw: &mut Lowering) -> Result<Frames, CompileError> {
    let model = lw.model;
    let n = model.bodies.len();
    let mut poses: Vec<Option<Pose>> = vec![None; n];
    let mut omegas: Vec<Option<Vec3>> = vec![None; n];
    let mut omegas_z: Vec<Vec<Vec3>> = vec![Vec::new(); n];
    let z_slots = lw.state.z.clone();
    let q_slots = lw.state.q.clone();
    let mut motions: Vec<MotionAxis> = Vec::new();
    let mut paths: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &jid in &model.joint_order {
        let Some(joint) = model.joints.get(jid.index()) else {
            return Err(CompileError::malformed(
                format!("joint {} does not exist", jid.0),
                model.span,
            ));
        };
        let (parent, parent_omega) = match joint.parent {
            FrameRef::Ground => (
                Pose {
                    origin: geometry::zero_vec(&mut lw.graph),
                    rotation: geometry::identity(&mut lw.graph),
                },
                geometry::zero_vec(&mut lw.graph),
            ),
            FrameRef::Body(b) => match (
                poses.get(b.index()).copied().flatten(),
                omegas.get(b.index()).copied().flatten(),
            ) {
                (Some(p), Some(w)) => (p, w),
                _ => {
                    return Err(CompileError::malformed(
                        format!(
                            "joint `{}` comes before the joint that places its parent",
                            joint.name
                        ),
                        joint.span,
                    ));
                }
            },
        };
        let parent_at = lw.vector(joint.parent_at)?;
        let parent_orient = lw.matrix(joint.parent_orient)?;
        let g = &mut lw.graph;
        let mut rotation = geometry::mat_mul(g, &parent.rotation, &parent_orient);
        let at = geometry::mat_vec(g, &parent.rotation, parent_at);
        let mut origin = geometry::add(g, parent.origin, at);
        let mut omega = parent_omega;
        let mut omega_z: Vec<Vec3> = match joint.parent {
            FrameRef::Ground => vec![geometry::zero_vec(&mut lw.graph); z_slots.len()],
            FrameRef::Body(b) => omegas_z[b.index()].clone(),
        };
        let mut path = match joint.parent {
            FrameRef::Ground => Vec::new(),
            FrameRef::Body(b) => paths[b.index()].clone(),
        };
        for motion in &joint.motions {
            let axis = lw.vector(motion.axis)?;
            let amount = match motion.amount {
                Amount::Coord(c) => lw.coord(c, motion.span)?,
                Amount::Fixed(e) | Amount::By(e) => lw.scalar(e)?,
            };
            let u = geometry::unit(&mut lw.graph, axis);
            let axis_ground = geometry::mat_vec(&mut lw.graph, &rotation, u);
            let free: Vec<(usize, ExprId)> = q_slots
                .iter()
                .enumerate()
                .filter_map(|(k, &qs)| {
                    let d = lw.graph.diff(amount, qs);
                    (lw.graph.as_const(d) != Some(0.0)).then_some((k, d))
                })
                .collect();
            if !free.is_empty() {
                path.push(motions.len());
                motions.push(MotionAxis {
                    body: joint.child.index(),
                    depth: path.len() - 1,
                    // A rotation turns about the axis through the frame's
                    // origin.
                    rotation: motion.kind == MotionKind::Rotate,
                    axis: axis_ground,
                    point: origin,
                    free,
                });
            }
            match motion.kind {
                MotionKind::Rotate => {
                    let rate = lw.rate(amount);
                    let g = &mut lw.graph;
                    let w = geometry::scale(g, rate, axis_ground);
                    omega = geometry::add(g, omega, w);
                    for (col, &zs) in omega_z.iter_mut().zip(&z_slots) {
                        let d = g.diff(amount, zs);
                        if g.as_const(d) != Some(0.0) {
                            let w = geometry::scale(g, d, axis_ground);
                            *col = geometry::add(g, *col, w);
                        }
                    }
                    let e = geometry::axis_rotation(g, u, amount);
                    rotation = geometry::mat_mul(g, &rotation, &e);
                }
                MotionKind::Translate => {
                    let g = &mut lw.graph;
                    let d = geometry::scale(g, amount, axis_ground);
                    origin = geometry::add(g, origin, d);
                }
            }
        }
        let child_at = lw.vector(joint.child_at)?;
        let child_orient = lw.matrix(joint.child_orient)?;
        let g = &mut lw.graph;
        // (T(c)·R(c))⁻¹ = R(c)ᵀ·T(−c): S = R·R(c)ᵀ, o_body = o − S·c.
        let body_rotation = geometry::mat_mul(g, &rotation, &geometry::transpose(&child_orient));
        let sc = geometry::mat_vec(g, &body_rotation, child_at);
        let body_origin = geometry::sub(g, origin, sc);
        let Some(slot) = poses.get_mut(joint.child.index()) else {
            return Err(CompileError::malformed(
                format!("joint `{}` places a missing body", joint.name),
                joint.span,
            ));
        };
        *slot = Some(Pose {
            origin: body_origin,
            rotation: body_rotation,
        });
        omegas[joint.child.index()] = Some(omega);
        omegas_z[joint.child.index()] = omega_z;
        paths[joint.child.index()] = path;
    }
    let mut out = Frames {
        poses: Vec::with_capacity(n),
        angular_velocities: Vec::with_capacity(n),
        measured_rate_jacobians: omegas_z,
        motions,
        paths,
    };
    for (i, (p, w)) in poses.into_iter().zip(omegas).enumerate() {
        let (Some(p), Some(w)) = (p, w) else {
            return Err(CompileError::malformed(
                format!("body `{}` is placed by no joint", model.bodies[i].name),
                model.bodies[i].span,
            ));
        };
        out.poses.push(p);
        out.angular_velocities.push(w);
    }
    Ok(out)
}

/// The full kinematics of every body (see the module docs).
pub(crate) fn body_motions(
    lw: &mut Lowering,
    frames: &Frames,
) -> Result<Vec<BodyMotion>, CompileError> {
    let model = lw.model;
    let qd_slots = lw.state.qd.clone();
    let mut out = Vec::with_capacity(model.bodies.len());
    for (i, body) in model.bodies.iter().enumerate() {
        let pose = frames.poses[i];
        let com_local = lw.vector(body.com)?;
        let g = &mut lw.graph;
        let sc = geometry::mat_vec(g, &pose.rotation, com_local);
        let com = geometry::add(g, pose.origin, sc);
        let mut translational_jacobian: Vec<Vec3> = Vec::with_capacity(qd_slots.len());
        let mut rotational_jacobian: Vec<Vec3> = Vec::with_capacity(qd_slots.len());
        let mut columns: Vec<Option<Twist>> = vec![None; qd_slots.len()];
        for &mi in &frames.paths[i] {
            let m = &frames.motions[mi];
            let t = m.twist_at(g, com);
            for &(k, d) in &m.free {
                columns[k] = Some(match columns[k] {
                    None => Twist {
                        w: geometry::scale(g, d, t.w),
                        v: geometry::scale(g, d, t.v),
                    },
                    Some(c) => c.add_scaled(g, d, &t),
                });
            }
        }
        for column in columns {
            match column {
                Some(c) => {
                    translational_jacobian.push(c.v);
                    rotational_jacobian.push(c.w);
                }
                None => {
                    translational_jacobian.push(geometry::zero_vec(g));
                    rotational_jacobian.push(geometry::zero_vec(g));
                }
            }
        }
        let omega = frames.angular_velocities[i];
        let com_velocity = lw.rate_vec(com);
        let com_acceleration_bias = lw.rate_vec(com_velocity);
        let angular_acceleration_bias = lw.rate_vec(omega);
        out.push(BodyMotion {
            pose,
            com,
            angular_velocity: omega,
            translational_jacobian,
            rotational_jacobian,
            com_velocity,
            com_acceleration_bias,
            angular_acceleration_bias,
        });
    }
    Ok(out)
}
