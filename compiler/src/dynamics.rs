//! The equations of motion `M q̈ + τc = τg + τl + …` (seed eqs. 2.12–2.18),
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
//! m of [`Frames::motions`] with their spatial axes `s_m` (ground axes,
//! about the ground origin) and `d_mk = ∂amount_m/∂q_k`, so that the
//! column k of body i's Jacobians is `Σ_{m moves i} d_mk s_m`:
//!
//! ```text
//! Î_b  = Σ_{i in subtree(b)} [I_i + m_i (|c_i|² E − c_i c_iᵀ),  m_i c_i,  m_i]   composite inertia about the origin
//! H_mn = s_mᵀ Î_{body(n)} s_n      for m moving body(n) (m an ancestor of n, or n)
//! M    = Σ_n Σ_{m ≤ n} H_mn (d_m d_nᵀ + d_n d_mᵀ) (once for m = n)
//! τ_m  = s_mᵀ Σ_{i in subtree(body(m))} [n_i + c_i × F_i,  F_i],   τ = Σ_m d_m τ_m
//! ```
//!
//! with `(n_i, F_i)` body i's moment about its centre of mass and force
//! (`I ᾱ + ω × I ω, m ā` for τc; `0, m g` for τg). This is the same sum
//! regrouped: it agrees with the body-by-body formula to round-off. Only
//! the upper triangle of M is built; the lower one is the same nodes.

use crate::error::CompileError;
use crate::expr::{ExprId, Graph};
use crate::geometry::{self, Mat3, Vec3};
use crate::kinematics::{BodyMotion, Frames, Twist};
use crate::lower::Lowering;
use hilc_lang::model::FrameRef;

/// Symbolic dynamics terms.
pub(crate) struct Dynamics {
    /// Row-major f×f.
    pub mass_matrix: Vec<ExprId>,
    pub tau_c: Vec<ExprId>,
    pub tau_g: Vec<ExprId>,
}

/// A rigid body's (or a composite's) inertia about the ground origin in
/// ground axes: rotational inertia about the origin, first moment `m c`,
/// mass.
#[derive(Copy, Clone)]
struct SpatialInertia {
    rotational: Mat3,
    moment: Vec3,
    mass: ExprId,
}

impl SpatialInertia {
    fn add(&self, g: &mut Graph, o: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            rotational: geometry::mat_add(g, &self.rotational, &o.rotational),
            moment: geometry::add(g, self.moment, o.moment),
            mass: g.add(self.mass, o.mass),
        }
    }

    /// The momentum `(L_o, p)` of a body moving with twist `s`:
    /// `L_o = I_o w + h × v`, `p = m v − h × w`.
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

fn power(g: &mut Graph, s: &Twist, f: &Twist) -> ExprId {
    s.dot(g, f)
}

/// Adds every body's value into its ancestors' so that entry b holds the
/// sum over b's subtree.
fn subtree_sums<T: Copy>(lw: &mut Lowering, own: Vec<T>, add: impl Fn(&mut Graph, &T, &T) -> T) -> Vec<T> {
    let model = lw.model;
    let mut sums = own;
    for &jid in model.joint_order.iter().rev() {
        let joint = &model.joints[jid.index()];
        if let FrameRef::Body(parent) = joint.parent {
            let (c, p) = (joint.child.index(), parent.index());
            sums[p] = add(&mut lw.graph, &sums[p], &sums[c]);
        }
    }
    sums
}

pub(crate) fn dynamics(lw: &mut Lowering, frames: &Frames, bodies: &[BodyMotion]) -> Result<Dynamics, CompileError> {
    let model = lw.model;
    let f = lw.state.q.len();
    let gravity = lw.vector(model.gravity)?;
    let zero = lw.graph.constant(0.0);

    // Per body: inertia about the origin, and the two force systems about
    // the origin, stored as twists (w: moment, v: force).
    let mut inertias = Vec::with_capacity(bodies.len());
    let mut inertial = Vec::with_capacity(bodies.len());
    let mut weights = Vec::with_capacity(bodies.len());
    for (body, motion) in model.bodies.iter().zip(bodies) {
        let mass = lw.scalar(body.mass)?;
        let inertia_body: Mat3 = lw.matrix(body.inertia)?;
        let g = &mut lw.graph;
        let c = motion.com;
        let inertia = geometry::congruence_symmetric(g, &motion.pose.rotation, &inertia_body);
        // I_o = I + m (|c|² E − c cᵀ), exactly symmetric.
        let cc = geometry::dot(g, c, c);
        let mut rotational = inertia;
        for i in 0..3 {
            for j in i..3 {
                let outer = g.mul(c[i], c[j]);
                let shift = if i == j { g.sub(cc, outer) } else { g.neg(outer) };
                let ms = g.mul(mass, shift);
                let v = g.add(inertia[3 * i + j], ms);
                rotational[3 * i + j] = v;
                rotational[3 * j + i] = v;
            }
        }
        let moment = geometry::scale(g, mass, c);
        inertias.push(SpatialInertia { rotational, moment, mass });

        // Inertial force at q̈ = 0 and moment about the centre of mass.
        let force = geometry::scale(g, mass, motion.com_acceleration_bias);
        let w = motion.angular_velocity;
        let iw = geometry::mat_vec(g, &inertia, w);
        let i_alpha = geometry::mat_vec(g, &inertia, motion.angular_acceleration_bias);
        let gyro = geometry::cross(g, w, iw);
        let torque = geometry::add(g, i_alpha, gyro);
        let cf = geometry::cross(g, c, force);
        inertial.push(Twist { w: geometry::add(g, torque, cf), v: force });
        let weight = geometry::scale(g, mass, gravity);
        weights.push(Twist { w: geometry::cross(g, c, weight), v: weight });
    }
    let composite = subtree_sums(lw, inertias, |g, a, b| a.add(g, b));
    let add_forces = |g: &mut Graph, a: &Twist, b: &Twist| Twist { w: geometry::add(g, a.w, b.w), v: geometry::add(g, a.v, b.v) };
    let inertial = subtree_sums(lw, inertial, add_forces);
    let weights = subtree_sums(lw, weights, add_forces);

    let g = &mut lw.graph;
    let mut upper = vec![zero; f * f];
    let mut tau_c = vec![zero; f];
    let mut tau_g = vec![zero; f];
    for n in &frames.motions {
        let momentum = composite[n.body].apply(g, &n.axis);
        for &mi in &frames.paths[n.body][..=n.depth] {
            let m = &frames.motions[mi];
            let h = power(g, &m.axis, &momentum);
            if mi == frames.paths[n.body][n.depth] {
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
        let c = power(g, &n.axis, &inertial[n.body]);
        let w = power(g, &n.axis, &weights[n.body]);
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
