//! The equations of motion `M q̈ + τc = τg + τl + …` (seed eqs. 2.12–2.18; docs/theory.md §3),
//!
//! ```text
//! M  = Σ_i m_i J_Tiᵀ J_Ti + J_Riᵀ I_i J_Ri                  (f×f, symmetric)
//! τc = Σ_i J_Tiᵀ m_i ā_i + J_Riᵀ (I_i ᾱ_i + ω_i × I_i ω_i)  (f)
//! τg = Σ_i J_Tiᵀ m_i g                                      (f)
//! ```
//!
//! with `I_i = S_i I_i,body S_iᵀ` the inertia about the centre of mass in
//! ground axes and g the model's gravity. τc holds the Coriolis,
//! centrifugal and gyroscopic terms and, through ā and ᾱ, the inertial
//! effect of driven coordinates.
//!
//! The sums are not built body by body (that costs `Σ_i f_i²` products for
//! bodies moved by `f_i` coordinates, cubic in a chain's length) but in the
//! shape of the composite-rigid-body algorithm, over the elementary motions
//! m of `Frames::motions` with `d_mk = ∂amount_m/∂q_k`, so that column k
//! of body i's Jacobians is `Σ_{m moves i} d_mk s_m`:
//!
//! ```text
//! Î_b  = the inertia of b's subtree about r_b (b's centre of mass)
//! H_mn = s_m(r_b)ᵀ Î_b s_n(r_b),   b = body(n), for m moving b (m = n included)
//! M    = Σ_n Σ_{m ≤ n} H_mn (d_m d_nᵀ + d_n d_mᵀ)   (once for m = n)
//! τ_m  = s_m(r_b)ᵀ Σ_{i in subtree(b)} (n_i + (r_i − r_b) × F_i, F_i),   τ = Σ_m d_m τ_m
//! ```
//!
//! with `s(P)` a motion's twist taken at P (`MotionAxis::twist_at`),
//! `(n_i, F_i)` body i's moment about its centre of mass and force
//! (`I ᾱ + ω × I ω, m ā` for τc; `0, m g` for τg). This is the same sum
//! regrouped: it agrees with the body-by-body formula to round-off. The
//! composites are carried from child to parent by the parallel-axis shift
//! (a body's offset from its parent, not from the ground origin), so no
//! term grows with the model's distance from the origin: M of a model
//! placed 1 km away differs from M at the origin by round-off of the
//! positions alone. Only the upper triangle of M is built; the lower one
//! is the same nodes.

use crate::derive::geometry::{self, Mat3, Vec3};
use crate::derive::kinematics::{BodyMotion, Frames, Twist};
use crate::derive::lower::Lowering;
use crate::error::CompileError;
use crate::ir::expr::{ExprId, Graph};
use hilc_lang::model::FrameRef;

/// Symbolic dynamics terms.
pub(crate) struct Dynamics {
    /// Row-major f×f.
    pub mass_matrix: Vec<ExprId>,
    pub tau_c: Vec<ExprId>,
    pub tau_g: Vec<ExprId>,
}

/// A rigid body's (or a composite's) inertia about a point P in ground
/// axes: rotational inertia about P, first moment `h = m (c − P)`, mass.
#[derive(Copy, Clone)]
struct SpatialInertia {
    rotational: Mat3,
    moment: Vec3,
    mass: ExprId,
}

impl SpatialInertia {
    /// `self + other`, `other` taken at Q and `self` at P, `d = Q − P`:
    /// the parallel-axis shift `h_P = h_Q + m d`,
    /// `I_P = I_Q + (2 d·h_Q + m|d|²) E − (h_Q dᵀ + d h_Qᵀ + m d dᵀ)`,
    /// exactly symmetric.
    fn add_moved(&self, g: &mut Graph, o: &SpatialInertia, d: Vec3) -> SpatialInertia {
        let md = geometry::scale(g, o.mass, d);
        let dh = geometry::dot(g, d, o.moment);
        let dmd = geometry::dot(g, d, md);
        let two_dh = g.add(dh, dh);
        let diag = g.add(two_dh, dmd);
        let mut rotational = self.rotational;
        for i in 0..3 {
            for j in i..3 {
                let a = g.mul(o.moment[i], d[j]);
                let b = g.mul(d[i], o.moment[j]);
                let c = g.mul(d[i], md[j]);
                let ab = g.add(a, b);
                let off = g.add(ab, c);
                let shift = if i == j { g.sub(diag, off) } else { g.neg(off) };
                let moved = g.add(o.rotational[3 * i + j], shift);
                let v = g.add(self.rotational[3 * i + j], moved);
                rotational[3 * i + j] = v;
                rotational[3 * j + i] = v;
            }
        }
        let moved_h = geometry::add(g, o.moment, md);
        SpatialInertia {
            rotational,
            moment: geometry::add(g, self.moment, moved_h),
            mass: g.add(self.mass, o.mass),
        }
    }

    /// The momentum `(L_P, p)` of a body moving with twist `s` taken at the
    /// same point: `L_P = I_P w + h × v`, `p = m v − h × w`.
    fn apply(&self, g: &mut Graph, s: &Twist) -> Twist {
        let iw = geometry::mat_vec(g, &self.rotational, s.w);
        let hv = geometry::cross(g, self.moment, s.v);
        let mv = geometry::scale(g, self.mass, s.v);
        let hw = geometry::cross(g, self.moment, s.w);
        Twist {
            w: geometry::add(g, iw, hv),
            v: geometry::sub(g, mv, hw),
        }
    }
}

/// Adds every body's value into its parent's so that entry b holds the
/// sum over b's subtree, each taken at its body's centre of mass `com[b]`:
/// `add(g, parent's, child's, com[child] − com[parent])`.
fn subtree_sums<T: Copy>(
    lw: &mut Lowering,
    com: &[Vec3],
    own: Vec<T>,
    add: impl Fn(&mut Graph, &T, &T, Vec3) -> T,
) -> Vec<T> {
    let model = lw.model;
    let mut sums = own;
    for &jid in model.joint_order.iter().rev() {
        let joint = &model.joints[jid.index()];
        if let FrameRef::Body(parent) = joint.parent {
            let (c, p) = (joint.child.index(), parent.index());
            let g = &mut lw.graph;
            let d = geometry::sub(g, com[c], com[p]);
            sums[p] = add(g, &sums[p], &sums[c], d);
        }
    }
    sums
}

pub(crate) fn dynamics(
    lw: &mut Lowering,
    frames: &Frames,
    bodies: &[BodyMotion],
) -> Result<Dynamics, CompileError> {
    let model = lw.model;
    let f = lw.state.q.len();
    let gravity = lw.vector(model.gravity)?;
    let zero = lw.graph.constant(0.0);

    // Per body, at its centre of mass: its inertia, and its two force
    // systems (w: moment, v: force).
    let mut inertias = Vec::with_capacity(bodies.len());
    let mut inertial = Vec::with_capacity(bodies.len());
    let mut weights = Vec::with_capacity(bodies.len());
    for (body, motion) in model.bodies.iter().zip(bodies) {
        let mass = lw.scalar(body.mass)?;
        let inertia_body: Mat3 = lw.matrix(body.inertia)?;
        let g = &mut lw.graph;
        let inertia = geometry::congruence_symmetric(g, &motion.pose.rotation, &inertia_body);
        inertias.push(SpatialInertia {
            rotational: inertia,
            moment: geometry::zero_vec(g),
            mass,
        });

        // Inertial force at q̈ = 0 and moment about the centre of mass.
        let force = geometry::scale(g, mass, motion.com_acceleration_bias);
        let w = motion.angular_velocity;
        let iw = geometry::mat_vec(g, &inertia, w);
        let i_alpha = geometry::mat_vec(g, &inertia, motion.angular_acceleration_bias);
        let gyro = geometry::cross(g, w, iw);
        inertial.push(Twist {
            w: geometry::add(g, i_alpha, gyro),
            v: force,
        });
        let weight = geometry::scale(g, mass, gravity);
        weights.push(Twist {
            w: geometry::zero_vec(g),
            v: weight,
        });
    }
    let com: Vec<Vec3> = bodies.iter().map(|b| b.com).collect();
    let composite = subtree_sums(lw, &com, inertias, |g, a, b, d| a.add_moved(g, b, d));
    let add_forces = |g: &mut Graph, a: &Twist, b: &Twist, d: Vec3| {
        let moved = b.force_moved(g, d);
        a.add(g, &moved)
    };
    let inertial = subtree_sums(lw, &com, inertial, add_forces);
    let weights = subtree_sums(lw, &com, weights, add_forces);

    let g = &mut lw.graph;
    let mut upper = vec![zero; f * f];
    let mut tau_c = vec![zero; f];
    let mut tau_g = vec![zero; f];
    for (ni, n) in frames.motions.iter().enumerate() {
        let at = com[n.body];
        let sn = n.twist_at(g, at);
        let momentum = composite[n.body].apply(g, &sn);
        for &mi in &frames.paths[n.body][..=n.depth] {
            let m = &frames.motions[mi];
            let h = if mi == ni {
                sn.dot(g, &momentum)
            } else {
                let sm = m.twist_at(g, at);
                sm.dot(g, &momentum)
            };
            if mi == ni {
                for (a, &(k, dk)) in n.free.iter().enumerate() {
                    for &(l, dl) in &n.free[a..] {
                        let t = scaled2(g, dk, dl, h);
                        let (r, c) = (k.min(l), k.max(l));
                        upper[r * f + c] = g.add(upper[r * f + c], t);
                    }
                }
            } else {
                for &(k, dk) in &m.free {
                    for &(l, dl) in &n.free {
                        let mut t = scaled2(g, dk, dl, h);
                        if k == l {
                            t = g.add(t, t);
                        }
                        let (r, c) = (k.min(l), k.max(l));
                        upper[r * f + c] = g.add(upper[r * f + c], t);
                    }
                }
            }
        }
        let c = sn.dot(g, &inertial[n.body]);
        let w = sn.dot(g, &weights[n.body]);
        for &(k, dk) in &n.free {
            let tc = g.mul(dk, c);
            tau_c[k] = g.add(tau_c[k], tc);
            let tg = g.mul(dk, w);
            tau_g[k] = g.add(tau_g[k], tg);
        }
    }
    let mut mass_matrix = upper;
    for r in 0..f {
        for c in (r + 1)..f {
            mass_matrix[c * f + r] = mass_matrix[r * f + c];
        }
    }
    Ok(Dynamics {
        mass_matrix,
        tau_c,
        tau_g,
    })
}

/// `a · b · h`, with the products by constant ones folded.
fn scaled2(g: &mut Graph, a: ExprId, b: ExprId, h: ExprId) -> ExprId {
    let ab = g.mul(a, b);
    g.mul(ab, h)
}
