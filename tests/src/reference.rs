//! Textbook numeric reference for tree-structured rigid multibody systems.
//!
//! This is the independent oracle the symbolic compiler is checked against:
//! plain frame composition for kinematics, geometric Jacobians built from the
//! joint axes, recursive Newton–Euler (RNEA) for inverse dynamics and the
//! composite-rigid-body algorithm (CRBA) for the mass matrix. It is written
//! for clarity, not speed, and shares no code with `hilc-compiler`.
//!
//! Conventions (they mirror the `.hil` semantics):
//! * Every vector and matrix returned is in ground axes, SI units.
//! * A body's pose in its parent is
//!   `T(parent_at)·R(parent_orient)·E1·…·En·(T(child_at)·R(child_orient))⁻¹`
//!   with `R(a, b, c) = Rx(a)·Ry(b)·Rz(c)` (body-fixed XYZ angles) and each
//!   elementary motion `Ek` a rotation about, or translation along, a unit
//!   axis of the frame moved so far.
//! * Free coordinates `q` (with rates `q̇`, `q̈`) are the generalised
//!   coordinates; measured coordinates `z` only move geometry and have zero
//!   rates.
//! * A joint with several motions is a chain of massless intermediate frames
//!   ("nodes"); only the last node of a joint carries the body.
//!
//! The dynamics are `M(q)·q̈ + c(q, q̇) = τ_g(q) + τ`, with
//! [`crba`] → `M`, [`tau_c`] → `c`, [`tau_g`] → `τ_g` and [`rnea`] → the `τ`
//! needed to produce a given `q̈`.

use crate::rng::Rng;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};
use std::fmt::Write as _;

/// Whether an elementary motion rotates about or translates along its axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionKind {
    /// Rotation by the amount \[rad\] about the axis.
    Rotate,
    /// Translation by the amount \[m\] along the axis.
    Translate,
}

/// Where the magnitude of an elementary motion comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Amount {
    /// Generalised coordinate `q[k]` (has rates `q̇[k]`, `q̈[k]`).
    Free(usize),
    /// Measured input `z[k]`: sets the geometry, rates are zero.
    Measured(usize),
    /// Constant \[rad\] or \[m\].
    Fixed(f64),
}

/// One elementary motion of a joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Rotation or translation.
    pub kind: MotionKind,
    /// Axis in the frame moved so far; need not be unit, it is normalised
    /// (must be non-zero).
    pub axis: Vector3<f64>,
    /// Magnitude: angle \[rad\] or displacement \[m\].
    pub amount: Amount,
}

impl Motion {
    /// Rotation about `axis` by `amount` \[rad\].
    pub fn rotate(axis: Vector3<f64>, amount: Amount) -> Self {
        Motion {
            kind: MotionKind::Rotate,
            axis,
            amount,
        }
    }

    /// Translation along `axis` by `amount` \[m\].
    pub fn translate(axis: Vector3<f64>, amount: Amount) -> Self {
        Motion {
            kind: MotionKind::Translate,
            axis,
            amount,
        }
    }
}

/// A rigid body together with the joint that attaches it to its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct RefBody {
    /// Identifier used by [`to_hil`] (random trees use `b{i}`).
    pub name: String,
    /// `None` = ground; otherwise the index of an *earlier* body.
    pub parent: Option<usize>,
    /// Joint frame origin in the parent body frame \[m\].
    pub parent_at: Vector3<f64>,
    /// Body-fixed XYZ angles of the joint frame in the parent body frame \[rad\].
    pub parent_orient: Vector3<f64>,
    /// Elementary motions, applied in order, each in the frame moved so far.
    pub motions: Vec<Motion>,
    /// Joint frame origin in the child (this) body frame \[m\].
    pub child_at: Vector3<f64>,
    /// Body-fixed XYZ angles of the joint frame in this body frame \[rad\].
    pub child_orient: Vector3<f64>,
    /// Mass \[kg\].
    pub mass: f64,
    /// Centre of mass in the body frame \[m\].
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass in body axes [kg·m²]
    /// (tensor entries, i.e. `inertia[(0, 1)] = −∫ x·y dm`).
    pub inertia: Matrix3<f64>,
}

impl RefBody {
    /// A body with identity placements, no motions (welded), 1 kg, centre of
    /// mass at the body origin and unit inertia; fill in the fields needed.
    pub fn new(name: &str, parent: Option<usize>) -> Self {
        RefBody {
            name: name.to_string(),
            parent,
            parent_at: Vector3::zeros(),
            parent_orient: Vector3::zeros(),
            motions: Vec::new(),
            child_at: Vector3::zeros(),
            child_orient: Vector3::zeros(),
            mass: 1.0,
            com: Vector3::zeros(),
            inertia: Matrix3::identity(),
        }
    }
}

/// A tree of bodies with uniform gravity.
#[derive(Clone, Debug, PartialEq)]
pub struct RefTree {
    /// Gravitational acceleration in ground axes [m/s²].
    pub gravity: Vector3<f64>,
    /// Bodies; each parent precedes its children.
    pub bodies: Vec<RefBody>,
    /// Number of free coordinates `f` (length of `q`, `q̇`, `q̈`).
    pub n_free: usize,
    /// Number of measured coordinates (length of `z`).
    pub n_measured: usize,
}

/// A rigid transform: rotation body→ground and origin in ground \[m\].
pub type Frame = (Matrix3<f64>, Vector3<f64>);

/// Name of free coordinate `k` in `.hil` text: `q{k}`.
pub fn free_name(k: usize) -> String {
    format!("q{k}")
}

/// Name of measured coordinate `k` in `.hil` text: `z{k}`.
pub fn measured_name(k: usize) -> String {
    format!("z{k}")
}

/// `R = Rx(a)·Ry(b)·Rz(c)` for body-fixed XYZ angles `(a, b, c)` \[rad\].
pub fn xyz_rotation(angles: Vector3<f64>) -> Matrix3<f64> {
    let unit = [Vector3::x(), Vector3::y(), Vector3::z()];
    axis_rotation(unit[0], angles[0])
        * axis_rotation(unit[1], angles[1])
        * axis_rotation(unit[2], angles[2])
}

/// Rotation by `angle` \[rad\] about the unit vector `u` (Rodrigues):
/// `R = I + sin θ·[u]× + (1 − cos θ)·[u]×²`.
pub fn axis_rotation(u: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = u.cross_matrix();
    Matrix3::identity() + k * angle.sin() + k * k * (1.0 - angle.cos())
}

/// The unit axis of a motion; a zero axis is a modelling error.
fn unit_axis(m: &Motion) -> Vector3<f64> {
    let n = m.axis.norm();
    assert!(
        n > 0.0 && n.is_finite(),
        "motion axis must be non-zero and finite: {:?}",
        m.axis
    );
    m.axis / n
}

/// One elementary-motion frame after its motion, in ground terms.
#[derive(Clone, Debug)]
struct Node {
    /// Node this one is rigidly attached to before its own motion; `None` = ground.
    parent: Option<usize>,
    kind: MotionKind,
    /// Free coordinate driving the motion, if any (measured and fixed ones
    /// have zero rate and so no column in `M`, `J`).
    coord: Option<usize>,
    /// Unit motion axis in ground axes (unchanged by its own motion).
    axis: Vector3<f64>,
    /// Origin of the frame after the motion, in ground [m]. For a rotation it
    /// is also the point the axis passes through.
    origin: Vector3<f64>,
}

/// Poses of every node and body at one configuration.
struct Kinematics {
    nodes: Vec<Node>,
    /// Body frames (rotation body→ground, origin in ground).
    frames: Vec<Frame>,
    /// Node each body is rigidly attached to (its joint's last motion, or the
    /// parent's carrier for a motionless weld); `None` = welded to ground.
    carrier: Vec<Option<usize>>,
    /// First node of each body's joint (`None` for a weld) and the joint
    /// point, the origin of `T(parent_at)·R(parent_orient)` in ground.
    first_node: Vec<Option<usize>>,
    joint_point: Vec<Vector3<f64>>,
}

fn check_lengths(tree: &RefTree, q: &[f64], z: &[f64]) {
    assert_eq!(q.len(), tree.n_free, "q has the wrong length");
    assert_eq!(z.len(), tree.n_measured, "z has the wrong length");
}

/// Plain frame composition from ground outwards, recording each motion frame.
fn kinematics(tree: &RefTree, q: &[f64], z: &[f64]) -> Kinematics {
    check_lengths(tree, q, z);
    let mut nodes: Vec<Node> = Vec::new();
    let mut frames: Vec<Frame> = Vec::with_capacity(tree.bodies.len());
    let mut carrier: Vec<Option<usize>> = Vec::with_capacity(tree.bodies.len());
    let mut first_node = Vec::with_capacity(tree.bodies.len());
    let mut joint_point = Vec::with_capacity(tree.bodies.len());
    for (i, body) in tree.bodies.iter().enumerate() {
        let (r_parent, o_parent, mut attach) = match body.parent {
            None => (Matrix3::identity(), Vector3::zeros(), None),
            Some(p) => {
                assert!(
                    p < i,
                    "body {i} ({}) has parent {p}, which is not an earlier body",
                    body.name
                );
                (frames[p].0, frames[p].1, carrier[p])
            }
        };
        // Joint frame before any motion: T(parent_at)·R(parent_orient).
        let mut r = r_parent * xyz_rotation(body.parent_orient);
        let mut o = o_parent + r_parent * body.parent_at;
        joint_point.push(o);
        first_node.push((!body.motions.is_empty()).then_some(nodes.len()));
        for m in &body.motions {
            let u = unit_axis(m);
            let s = r * u;
            let (value, coord) = match m.amount {
                Amount::Free(k) => {
                    assert!(k < tree.n_free, "free coordinate {k} out of range");
                    (q[k], Some(k))
                }
                Amount::Measured(k) => {
                    assert!(k < tree.n_measured, "measured coordinate {k} out of range");
                    (z[k], None)
                }
                Amount::Fixed(v) => (v, None),
            };
            match m.kind {
                MotionKind::Rotate => r *= axis_rotation(u, value),
                MotionKind::Translate => o += s * value,
            }
            nodes.push(Node {
                parent: attach,
                kind: m.kind,
                coord,
                axis: s,
                origin: o,
            });
            attach = Some(nodes.len() - 1);
        }
        // Body frame = joint frame · (T(child_at)·R(child_orient))⁻¹
        //            = [r·Rcᵀ, o − r·Rcᵀ·child_at].
        let r_body = r * xyz_rotation(body.child_orient).transpose();
        let o_body = o - r_body * body.child_at;
        frames.push((r_body, o_body));
        carrier.push(attach);
    }
    Kinematics {
        nodes,
        frames,
        carrier,
        first_node,
        joint_point,
    }
}

/// Node indices from `start` up to the root, `start` first.
fn path_to_root(nodes: &[Node], start: Option<usize>) -> Vec<usize> {
    let mut path = Vec::new();
    let mut at = start;
    while let Some(n) = at {
        path.push(n);
        at = nodes[n].parent;
    }
    path
}

/// Pose of every body frame in ground: `(R_i, o_i)` with `x_ground = R_i·x_body + o_i`
/// (`R_i` dimensionless, `o_i` \[m\]).
pub fn body_frames(tree: &RefTree, q: &[f64], z: &[f64]) -> Vec<Frame> {
    kinematics(tree, q, z).frames
}

/// Centre of mass of body `i` in ground: `r_i = R_i·com_i + o_i` \[m\].
pub fn com_position(tree: &RefTree, q: &[f64], z: &[f64], i: usize) -> Vector3<f64> {
    let (r, o) = body_frames(tree, q, z)[i];
    r * tree.bodies[i].com + o
}

/// Geometric Jacobians of every body, `(J_T, J_R)`, each 3×f, such that
/// `v_com,i = J_T,i·q̇` [m/s] and `ω_i = J_R,i·q̇` [rad/s] in ground axes.
///
/// Column k sums, over the motions on the body's path driven by `q[k]`:
/// rotation about unit axis `s` through point `p`: `(s × (r_com − p), s)`;
/// translation along `s`: `(s, 0)`.
pub fn jacobians(tree: &RefTree, q: &[f64], z: &[f64]) -> Vec<(DMatrix<f64>, DMatrix<f64>)> {
    let kin = kinematics(tree, q, z);
    let f = tree.n_free;
    (0..tree.bodies.len())
        .map(|i| {
            let (r, o) = kin.frames[i];
            let r_com = r * tree.bodies[i].com + o;
            let mut jt = DMatrix::zeros(3, f);
            let mut jr = DMatrix::zeros(3, f);
            for n in path_to_root(&kin.nodes, kin.carrier[i]) {
                let node = &kin.nodes[n];
                let Some(k) = node.coord else { continue };
                let s = node.axis;
                let (lin, ang) = match node.kind {
                    MotionKind::Rotate => (s.cross(&(r_com - node.origin)), s),
                    MotionKind::Translate => (s, Vector3::zeros()),
                };
                for row in 0..3 {
                    jt[(row, k)] += lin[row];
                    jr[(row, k)] += ang[row];
                }
            }
            (jt, jr)
        })
        .collect()
}

/// Inertia tensor of body `i` about its centre of mass in ground axes:
/// `I_w = R·I·Rᵀ` [kg·m²].
fn world_inertia(tree: &RefTree, kin: &Kinematics, i: usize) -> Matrix3<f64> {
    let r = kin.frames[i].0;
    r * tree.bodies[i].inertia * r.transpose()
}

/// Recursive Newton–Euler inverse dynamics: the generalised forces
/// `τ = M(q)·q̈ + c(q, q̇) − τ_g(q)` (N for translations, N·m for rotations,
/// length f) that produce accelerations `q̈` under the given `gravity` [m/s²].
///
/// Forward pass (ground outwards, every motion frame, ground axes): angular
/// velocity `ω`, angular acceleration `α` and origin acceleration `a` with
/// the base accelerating at `−g` (so gravity needs no separate term):
/// rotation `ω = ω_p + s·q̇`, `α = α_p + s·q̈ + ω_p × s·q̇`,
/// `a = a_p + α_p × r + ω_p × (ω_p × r)`;
/// translation adds `2·ω_p × s·q̇ + s·q̈` to `a` and leaves `ω`, `α`.
/// Backward pass: body `f = m·a_com`, `n = I_w·α + ω × I_w·ω`, summed to each
/// frame origin; `τ_k += s·n` (rotation) or `s·f` (translation).
pub fn rnea(
    tree: &RefTree,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    z: &[f64],
    gravity: Vector3<f64>,
) -> DVector<f64> {
    newton_euler(tree, q, qd, qdd, z, gravity).0
}

/// The wrench each body's joint transmits from the parent into everything
/// it carries, from the backward pass of [`rnea`]: `(force, moment about
/// the joint point, joint point)` in ground axes [N, N·m, m]; `None` for a
/// body welded without motions.
pub fn joint_wrenches(
    tree: &RefTree,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    z: &[f64],
    gravity: Vector3<f64>,
) -> Vec<Option<JointWrench>> {
    newton_euler(tree, q, qd, qdd, z, gravity).1
}

/// `(force, moment about the joint point, joint point)` in ground axes.
pub type JointWrench = (Vector3<f64>, Vector3<f64>, Vector3<f64>);

fn newton_euler(
    tree: &RefTree,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    z: &[f64],
    gravity: Vector3<f64>,
) -> (DVector<f64>, Vec<Option<JointWrench>>) {
    assert_eq!(qd.len(), tree.n_free, "q̇ has the wrong length");
    assert_eq!(qdd.len(), tree.n_free, "q̈ has the wrong length");
    let kin = kinematics(tree, q, z);
    let nodes = &kin.nodes;
    let n = nodes.len();
    let mut omega = vec![Vector3::zeros(); n];
    let mut alpha = vec![Vector3::zeros(); n];
    let mut acc = vec![Vector3::zeros(); n];
    for (i, node) in nodes.iter().enumerate() {
        let (w_p, al_p, a_p, o_p) = match node.parent {
            None => (
                Vector3::zeros(),
                Vector3::zeros(),
                -gravity,
                Vector3::zeros(),
            ),
            Some(p) => (omega[p], alpha[p], acc[p], nodes[p].origin),
        };
        let (rate, accel) = node.coord.map_or((0.0, 0.0), |k| (qd[k], qdd[k]));
        let s = node.axis;
        // The pre-motion frame is rigid with the parent node, so its origin
        // (equal to this origin for a rotation) moves with the parent.
        let r = node.origin - o_p;
        let a_carried = a_p + al_p.cross(&r) + w_p.cross(&w_p.cross(&r));
        match node.kind {
            MotionKind::Rotate => {
                omega[i] = w_p + s * rate;
                alpha[i] = al_p + s * accel + w_p.cross(&(s * rate));
                acc[i] = a_carried;
            }
            MotionKind::Translate => {
                omega[i] = w_p;
                alpha[i] = al_p;
                // Coriolis and relative acceleration of the sliding origin.
                acc[i] = a_carried + w_p.cross(&(s * rate)) * 2.0 + s * accel;
            }
        }
    }

    // Force and moment (about the node origin) that the parent must transmit
    // into each node's subtree.
    let mut force = vec![Vector3::zeros(); n];
    let mut moment = vec![Vector3::zeros(); n];
    for (b, body) in tree.bodies.iter().enumerate() {
        // Bodies welded to ground exert no generalised force.
        let Some(c) = kin.carrier[b] else { continue };
        let (r, o) = kin.frames[b];
        let d = r * body.com + o - nodes[c].origin;
        let a_com = acc[c] + alpha[c].cross(&d) + omega[c].cross(&omega[c].cross(&d));
        let iw = world_inertia(tree, &kin, b);
        let f = a_com * body.mass;
        let nn = iw * alpha[c] + omega[c].cross(&(iw * omega[c]));
        force[c] += f;
        moment[c] += nn + d.cross(&f);
    }
    let mut tau = DVector::zeros(tree.n_free);
    // Children have larger indices than their parents, so a reverse sweep
    // sees every subtree complete before projecting it.
    for i in (0..n).rev() {
        let node = &nodes[i];
        if let Some(k) = node.coord {
            tau[k] += match node.kind {
                MotionKind::Rotate => node.axis.dot(&moment[i]),
                MotionKind::Translate => node.axis.dot(&force[i]),
            };
        }
        if let Some(p) = node.parent {
            let lever = node.origin - nodes[p].origin;
            let (f, m) = (force[i], moment[i]);
            force[p] += f;
            moment[p] += m + lever.cross(&f);
        }
    }
    let wrenches = kin
        .first_node
        .iter()
        .zip(&kin.joint_point)
        .map(|(first, &p)| {
            first.map(|i| {
                (
                    force[i],
                    moment[i] + (nodes[i].origin - p).cross(&force[i]),
                    p,
                )
            })
        })
        .collect();
    (tau, wrenches)
}

/// Spatial inertia (6×6, ground axes, about the ground origin) of a body of
/// mass `m` [kg] with centre of mass `c` [m] and central inertia `ic`
/// [kg·m²]. It maps the twist `(ω, v_O)` (v_O: velocity of the body point at
/// the ground origin) to the momentum `(L_O, p)`:
/// `[[I_c − m[c]×², m[c]×], [−m[c]×, m·1]]`.
fn spatial_inertia(m: f64, c: Vector3<f64>, ic: Matrix3<f64>) -> Matrix6<f64> {
    let cx = c.cross_matrix();
    let mut s = Matrix6::zeros();
    s.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(ic - cx * cx * m));
    s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * m));
    s.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-cx * m));
    s.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Matrix3::identity() * m));
    s
}

/// Unit twist `(ω, v_O)` of a node's motion in ground axes about the ground
/// origin: rotation about `s` through `p`: `(s, p × s)`; translation: `(0, s)`.
fn motion_twist(node: &Node) -> Vector6<f64> {
    let (w, v) = match node.kind {
        MotionKind::Rotate => (node.axis, node.origin.cross(&node.axis)),
        MotionKind::Translate => (Vector3::zeros(), node.axis),
    };
    Vector6::new(w[0], w[1], w[2], v[0], v[1], v[2])
}

/// Joint-space mass matrix `M(q)` (f×f; kg, kg·m, kg·m² by coordinate kind)
/// by the composite-rigid-body algorithm: backward pass accumulating the
/// composite spatial inertia `I^c` of every motion-frame subtree, then
/// `M[k_i, k_j] += S_jᵀ·I^c_i·S_i` for each node i and each ancestor-or-self j.
pub fn crba(tree: &RefTree, q: &[f64], z: &[f64]) -> DMatrix<f64> {
    let kin = kinematics(tree, q, z);
    let nodes = &kin.nodes;
    let n = nodes.len();
    let mut composite = vec![Matrix6::zeros(); n];
    for (b, body) in tree.bodies.iter().enumerate() {
        let Some(c) = kin.carrier[b] else { continue };
        let (r, o) = kin.frames[b];
        composite[c] += spatial_inertia(body.mass, r * body.com + o, world_inertia(tree, &kin, b));
    }
    // All spatial quantities share the ground origin and axes, so composing
    // a subtree is a plain sum.
    for i in (0..n).rev() {
        if let Some(p) = nodes[i].parent {
            let ci = composite[i];
            composite[p] += ci;
        }
    }
    let mut m = DMatrix::zeros(tree.n_free, tree.n_free);
    for i in 0..n {
        let Some(ki) = nodes[i].coord else { continue };
        let f = composite[i] * motion_twist(&nodes[i]);
        m[(ki, ki)] += motion_twist(&nodes[i]).dot(&f);
        let mut at = nodes[i].parent;
        while let Some(j) = at {
            if let Some(kj) = nodes[j].coord {
                let v = motion_twist(&nodes[j]).dot(&f);
                // Both (i, j) and (j, i) are terms of M; when ki = kj they
                // both land on the diagonal, as the chain rule requires.
                m[(ki, kj)] += v;
                m[(kj, ki)] += v;
            }
            at = nodes[j].parent;
        }
    }
    m
}

/// Velocity-product (Coriolis and centrifugal) forces `c(q, q̇)` (length f):
/// `rnea(q, q̇, 0, z, g = 0)`.
pub fn tau_c(tree: &RefTree, q: &[f64], qd: &[f64], z: &[f64]) -> DVector<f64> {
    let zero = vec![0.0; tree.n_free];
    rnea(tree, q, qd, &zero, z, Vector3::zeros())
}

/// Generalised gravity forces `τ_g(q) = −rnea(q, 0, 0, z, tree.gravity)`
/// (length f), the generalised force gravity exerts: `τ_g = −∂V/∂q`.
pub fn tau_g(tree: &RefTree, q: &[f64], z: &[f64]) -> DVector<f64> {
    let zero = vec![0.0; tree.n_free];
    -rnea(tree, q, &zero, &zero, z, tree.gravity)
}

/// Kinetic energy `T = Σ ½·m_i·|v_i|² + ½·ω_iᵀ·I_w,i·ω_i` \[J\], with the
/// velocities from [`jacobians`].
pub fn kinetic_energy(tree: &RefTree, q: &[f64], qd: &[f64], z: &[f64]) -> f64 {
    let kin = kinematics(tree, q, z);
    let qd = DVector::from_column_slice(qd);
    jacobians(tree, q, z)
        .iter()
        .enumerate()
        .map(|(i, (jt, jr))| {
            let v = jt * &qd;
            let w = jr * &qd;
            let w = Vector3::new(w[0], w[1], w[2]);
            0.5 * tree.bodies[i].mass * v.norm_squared()
                + 0.5 * w.dot(&(world_inertia(tree, &kin, i) * w))
        })
        .sum()
}

/// Gravitational potential energy `V = −Σ m_i·g·r_i` \[J\] (zero at the
/// ground origin).
pub fn potential_energy(tree: &RefTree, q: &[f64], z: &[f64]) -> f64 {
    let frames = body_frames(tree, q, z);
    tree.bodies
        .iter()
        .zip(&frames)
        .map(|(b, (r, o))| -b.mass * tree.gravity.dot(&(r * b.com + o)))
        .sum()
}

/// Shape of the trees drawn by [`random_tree`].
#[derive(Clone, Debug)]
pub struct TreeOptions {
    /// Fewest bodies (≥ 1).
    pub min_bodies: usize,
    /// Most bodies.
    pub max_bodies: usize,
    /// Most elementary motions per joint (each joint gets 1..=this).
    pub max_motions: usize,
    /// Draw some motions as measured coordinates.
    pub measured: bool,
    /// Draw some motions with fixed amounts.
    pub fixed: bool,
    /// Draw some axes as arbitrary non-unit vectors, not only `x`, `y`, `z`.
    pub arbitrary_axes: bool,
}

impl Default for TreeOptions {
    /// 1–6 bodies, 1–3 motions per joint, everything enabled.
    fn default() -> Self {
        TreeOptions {
            min_bodies: 1,
            max_bodies: 6,
            max_motions: 3,
            measured: true,
            fixed: true,
            arbitrary_axes: true,
        }
    }
}

/// A random, physically valid tree, fully determined by `seed`.
///
/// Bodies are named `b{i}`; parents form a chain or a random branching
/// tree; each joint has 1..=`max_motions` motions mixing rotations and
/// translations about `x`, `y`, `z` or arbitrary axes (norm 0.5–2), with
/// free, measured and fixed amounts. Free coordinates are numbered in order
/// of appearance (body order, then motion order), measured ones likewise;
/// there is at least one free coordinate. Placements are non-zero, masses
/// 0.1–10 kg, inertias `R·diag(I1, I2, I3)·Rᵀ` with principal moments that
/// satisfy the triangle inequality (stored exactly symmetric), gravity a
/// random direction of magnitude 9.81 m/s².
///
/// Nothing prevents coincident free axes across joints, so a few seeds may
/// give a (near-)singular `M`; callers that invert `M` should check it.
pub fn random_tree(seed: u64, opts: &TreeOptions) -> RefTree {
    assert!(
        opts.min_bodies >= 1 && opts.min_bodies <= opts.max_bodies,
        "bad body count range"
    );
    assert!(
        opts.max_motions >= 1,
        "each joint needs at least one motion"
    );
    let mut rng = Rng::new(seed);
    let n_bodies = rng.range(opts.min_bodies, opts.max_bodies);
    let chain = rng.chance(0.35);
    let mut bodies = Vec::with_capacity(n_bodies);
    for i in 0..n_bodies {
        let parent = if i == 0 {
            None
        } else if chain {
            Some(i - 1)
        } else {
            // Ground or any earlier body, uniformly.
            rng.below(i + 1).checked_sub(1)
        };
        let n_motions = rng.range(1, opts.max_motions);
        let mut motions: Vec<Motion> = Vec::with_capacity(n_motions);
        while motions.len() < n_motions {
            let kind = if rng.chance(0.65) {
                MotionKind::Rotate
            } else {
                MotionKind::Translate
            };
            let axis = if opts.arbitrary_axes && rng.chance(0.4) {
                rng.unit_vector() * rng.uniform(0.5, 2.0)
            } else {
                *rng.choose(&[Vector3::x(), Vector3::y(), Vector3::z()])
            };
            let p = rng.unit();
            let amount = if opts.measured && p < 0.15 {
                Amount::Measured(0)
            } else if opts.fixed && p < 0.3 {
                Amount::Fixed(match kind {
                    MotionKind::Rotate => rng.uniform(-std::f64::consts::PI, std::f64::consts::PI),
                    MotionKind::Translate => rng.uniform(-0.3, 0.3),
                })
            } else {
                Amount::Free(0)
            };
            // Two consecutive free motions of one kind on one axis would make
            // M singular for no testing benefit; draw again.
            if let Some(prev) = motions.last()
                && prev.kind == kind
                && prev.axis == axis
                && matches!(prev.amount, Amount::Free(_))
                && matches!(amount, Amount::Free(_))
            {
                continue;
            }
            motions.push(Motion { kind, axis, amount });
        }
        let mass = rng.uniform(0.1, 10.0);
        // Principal moments from non-negative second moments (a, b, c):
        // I1 = b + c, I2 = a + c, I3 = a + b always satisfy the triangle
        // inequality; scale with mass for realistic radii of gyration.
        let (a, b, c) = (
            rng.uniform(0.001, 0.05),
            rng.uniform(0.001, 0.05),
            rng.uniform(0.001, 0.05),
        );
        let principal = Matrix3::from_diagonal(&Vector3::new(b + c, a + c, a + b)) * mass;
        let rot = rng.rotation();
        let raw = rot * principal * rot.transpose();
        // (A + Aᵀ)/2 is exactly symmetric in IEEE arithmetic, which matters
        // because `.hil` text carries only the upper triangle.
        let inertia = (raw + raw.transpose()) * 0.5;
        bodies.push(RefBody {
            name: format!("b{i}"),
            parent,
            parent_at: rng.vector(-0.5, 0.5),
            parent_orient: rng.angles(),
            motions,
            child_at: rng.vector(-0.3, 0.3),
            child_orient: rng.angles(),
            mass,
            com: rng.vector(-0.3, 0.3),
            inertia,
        });
    }
    if !bodies
        .iter()
        .flat_map(|b| &b.motions)
        .any(|m| matches!(m.amount, Amount::Free(_)))
    {
        bodies[0].motions[0].amount = Amount::Free(0);
    }
    // Number coordinates in order of appearance.
    let (mut n_free, mut n_measured) = (0, 0);
    for m in bodies.iter_mut().flat_map(|b| b.motions.iter_mut()) {
        match &mut m.amount {
            Amount::Free(k) => {
                *k = n_free;
                n_free += 1;
            }
            Amount::Measured(k) => {
                *k = n_measured;
                n_measured += 1;
            }
            Amount::Fixed(_) => {}
        }
    }
    RefTree {
        gravity: rng.unit_vector() * 9.81,
        bodies,
        n_free,
        n_measured,
    }
}

/// `x` in shortest round-trip scientific notation, always with a decimal
/// point in the mantissa (`1.0e0`, `-3.5e-1`), so the text parses back to
/// the identical `f64`.
pub fn hil_number(x: f64) -> String {
    assert!(
        x.is_finite(),
        "non-finite number {x} cannot be written as .hil"
    );
    let s = format!("{x:e}");
    match s.find('e') {
        Some(pos) if !s[..pos].contains('.') => format!("{}.0{}", &s[..pos], &s[pos..]),
        _ => s,
    }
}

fn hil_vector(v: &Vector3<f64>) -> String {
    format!(
        "[{}, {}, {}]",
        hil_number(v[0]),
        hil_number(v[1]),
        hil_number(v[2])
    )
}

fn hil_axis(v: &Vector3<f64>) -> String {
    if *v == Vector3::x() {
        "x".into()
    } else if *v == Vector3::y() {
        "y".into()
    } else if *v == Vector3::z() {
        "z".into()
    } else {
        hil_vector(v)
    }
}

/// The tree as `.hil` source for model `model_name`: all bodies (mass,
/// centre of mass, inertia `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` as tensor
/// entries about the centre of mass) first, then joint `j{i}` for each body
/// `i`, from `ground` or the parent's name. Free coordinates are written
/// `free q{k}`, measured `measured z{k}`; numbers by [`hil_number`], so the
/// values are carried bit-exactly.
pub fn to_hil(tree: &RefTree, model_name: &str) -> String {
    let mut s = String::new();
    // Writing to a String cannot fail, so the fmt::Results are discarded.
    let _ = writeln!(s, "model {model_name} {{");
    let _ = writeln!(s, "  gravity {} m/s^2;", hil_vector(&tree.gravity));
    for b in &tree.bodies {
        let i = &b.inertia;
        let _ = writeln!(s, "  body {} {{", b.name);
        let _ = writeln!(s, "    mass {} kg;", hil_number(b.mass));
        let _ = writeln!(s, "    com {} m;", hil_vector(&b.com));
        let _ = writeln!(
            s,
            "    inertia [{}, {}, {}, {}, {}, {}] kg*m^2;",
            hil_number(i[(0, 0)]),
            hil_number(i[(1, 1)]),
            hil_number(i[(2, 2)]),
            hil_number(i[(0, 1)]),
            hil_number(i[(0, 2)]),
            hil_number(i[(1, 2)])
        );
        let _ = writeln!(s, "  }}");
    }
    for (j, b) in tree.bodies.iter().enumerate() {
        let parent = b.parent.map_or("ground", |p| tree.bodies[p].name.as_str());
        let _ = writeln!(s, "  joint j{j}: {parent} -> {} {{", b.name);
        let _ = writeln!(
            s,
            "    parent at {} m orient xyz {} rad;",
            hil_vector(&b.parent_at),
            hil_vector(&b.parent_orient)
        );
        for m in &b.motions {
            let verb = match m.kind {
                MotionKind::Rotate => "rotate",
                MotionKind::Translate => "translate",
            };
            let unit = match m.kind {
                MotionKind::Rotate => "rad",
                MotionKind::Translate => "m",
            };
            let amount = match m.amount {
                Amount::Free(k) => format!("free {}", free_name(k)),
                Amount::Measured(k) => format!("measured {}", measured_name(k)),
                Amount::Fixed(v) => format!("fixed {} {unit}", hil_number(v)),
            };
            let _ = writeln!(s, "    {verb} {} {amount};", hil_axis(&m.axis));
        }
        let _ = writeln!(
            s,
            "    child at {} m orient xyz {} rad;",
            hil_vector(&b.child_at),
            hil_vector(&b.child_orient)
        );
        let _ = writeln!(s, "  }}");
    }
    let _ = writeln!(s, "}}");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Rotation3, Unit};
    use std::f64::consts::{FRAC_PI_2, PI};

    const SEEDS: u64 = 60;

    fn opts() -> TreeOptions {
        TreeOptions::default()
    }

    /// The tree with free coordinates merged pairwise (`q_k → q_{k mod m}`,
    /// `m = ⌈f/2⌉`), so one coordinate drives several motions, on one path
    /// or on different branches.
    fn shared(tree: &RefTree) -> RefTree {
        let m = tree.n_free.div_ceil(2);
        let mut t = tree.clone();
        for mo in t.bodies.iter_mut().flat_map(|b| b.motions.iter_mut()) {
            if let Amount::Free(k) = mo.amount {
                mo.amount = Amount::Free(k % m);
            }
        }
        t.n_free = m;
        t
    }

    /// Random trees for the generic checks: `SEEDS` plain ones plus, where
    /// there is something to merge, their shared-coordinate variants.
    fn cases() -> Vec<(u64, RefTree)> {
        let mut out = Vec::new();
        for seed in 0..SEEDS {
            let tree = random_tree(seed, &opts());
            if tree.n_free >= 2 {
                out.push((seed + 1000, shared(&tree)));
            }
            out.push((seed, tree));
        }
        out
    }

    /// Random state of the right dimensions: `(q, q̇, z)`.
    fn state(tree: &RefTree, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut r = Rng::new(seed ^ 0xA5A5_5A5A_0F0F_F0F0);
        let q = (0..tree.n_free).map(|_| r.uniform(-1.5, 1.5)).collect();
        let qd = (0..tree.n_free).map(|_| r.uniform(-1.0, 1.0)).collect();
        let z = (0..tree.n_measured).map(|_| r.uniform(-1.0, 1.0)).collect();
        (q, qd, z)
    }

    fn add(a: &[f64], b: &[f64], h: f64) -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| x + h * y).collect()
    }

    fn unit_vec(n: usize, k: usize) -> Vec<f64> {
        (0..n).map(|i| if i == k { 1.0 } else { 0.0 }).collect()
    }

    /// |a − b| ≤ tol·(1 + scale), with the scale taken from the data so the
    /// tolerance is relative for large entries and absolute near zero.
    fn assert_close_mat(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, what: &str) {
        assert_eq!(a.shape(), b.shape(), "{what}: shapes differ");
        let scale = a.amax().max(b.amax());
        let err = (a - b).amax();
        assert!(
            err <= tol * (1.0 + scale),
            "{what}: error {err:e} (scale {scale:e})\n{a}\n{b}"
        );
    }

    fn assert_close_vec(a: &DVector<f64>, b: &DVector<f64>, tol: f64, what: &str) {
        assert_close_mat(
            &DMatrix::from_column_slice(a.len(), 1, a.as_slice()),
            &DMatrix::from_column_slice(b.len(), 1, b.as_slice()),
            tol,
            what,
        );
    }

    fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
        let err = (a - b).abs();
        assert!(
            err <= tol * (1.0 + a.abs().max(b.abs())),
            "{what}: {a:e} vs {b:e}"
        );
    }

    fn single_body(body: RefBody, gravity: Vector3<f64>, n_free: usize) -> RefTree {
        RefTree {
            gravity,
            bodies: vec![body],
            n_free,
            n_measured: 0,
        }
    }

    #[test]
    fn xyz_angles_and_intrinsic_motions() {
        // Rx(90°)·Ry(90°) sends x to y; the extrinsic order would send it to −z.
        let r = xyz_rotation(Vector3::new(FRAC_PI_2, FRAC_PI_2, 0.0));
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);

        // rotate z 90°, then translate x 1 m: x of the moved frame is ground y.
        let mut b = RefBody::new("b0", None);
        b.motions = vec![
            Motion::rotate(Vector3::z(), Amount::Fixed(FRAC_PI_2)),
            Motion::translate(Vector3::x(), Amount::Fixed(1.0)),
            Motion::rotate(Vector3::new(3.0, 0.0, 0.0), Amount::Free(0)),
        ];
        b.child_at = Vector3::new(0.0, 0.0, 0.5);
        let tree = single_body(b, Vector3::zeros(), 1);
        let (rb, ob) = body_frames(&tree, &[0.0], &[])[0];
        // Body origin is at −child_at in the joint frame, whose axes are
        // ground (y, −x, z) here.
        assert!((ob - Vector3::new(0.0, 1.0, -0.5)).norm() < 1e-12, "{ob}");
        assert!((rb * Vector3::x() - Vector3::y()).norm() < 1e-12);
        let (jt, jr) = &jacobians(&tree, &[0.0], &[])[0];
        assert!((jr.column(0) - DVector::from_column_slice(&[0.0, 1.0, 0.0])).norm() < 1e-12);
        // com at the body origin, 0.5 m below the axis point along z.
        assert!(
            (jt.column(0) - DVector::from_column_slice(&[-0.5, 0.0, 0.0])).norm() < 1e-12,
            "{jt}"
        );
    }

    /// Pose by 4×4 homogeneous products, built with nalgebra's own rotations,
    /// independent of `axis_rotation`/`kinematics`.
    fn homogeneous_pose(tree: &RefTree, q: &[f64], z: &[f64]) -> Vec<Matrix4<f64>> {
        let rot = |axis: Vector3<f64>, angle: f64| {
            Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle).to_homogeneous()
        };
        let xyz = |a: Vector3<f64>| {
            rot(Vector3::x(), a[0]) * rot(Vector3::y(), a[1]) * rot(Vector3::z(), a[2])
        };
        let tr = |v: Vector3<f64>| Matrix4::new_translation(&v);
        let mut out: Vec<Matrix4<f64>> = Vec::new();
        for b in &tree.bodies {
            let mut t = b.parent.map_or(Matrix4::identity(), |p| out[p])
                * tr(b.parent_at)
                * xyz(b.parent_orient);
            for m in &b.motions {
                let v = match m.amount {
                    Amount::Free(k) => q[k],
                    Amount::Measured(k) => z[k],
                    Amount::Fixed(v) => v,
                };
                t *= match m.kind {
                    MotionKind::Rotate => rot(m.axis, v),
                    MotionKind::Translate => tr(m.axis.normalize() * v),
                };
            }
            t *= (tr(b.child_at) * xyz(b.child_orient))
                .try_inverse()
                .unwrap();
            out.push(t);
        }
        out
    }

    #[test]
    fn frames_match_homogeneous_products() {
        for (seed, tree) in cases() {
            let (q, _, z) = state(&tree, seed);
            let frames = body_frames(&tree, &q, &z);
            for (i, t) in homogeneous_pose(&tree, &q, &z).iter().enumerate() {
                let (r, o) = frames[i];
                assert!(
                    (t.fixed_view::<3, 3>(0, 0) - r).amax() < 1e-12,
                    "seed {seed} body {i}"
                );
                assert!(
                    (t.fixed_view::<3, 1>(0, 3) - o).amax() < 1e-12,
                    "seed {seed} body {i}"
                );
                assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
            }
        }
    }

    #[test]
    fn simple_pendulum() {
        let (m, l, izz, g) = (2.5, 0.7, 0.04, 9.81);
        let gravity = Vector3::new(0.0, -g, 0.0);
        let mut a = RefBody::new("b0", None);
        a.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(0))];
        a.mass = m;
        a.com = Vector3::new(0.0, -l, 0.0);
        a.inertia = Matrix3::from_diagonal(&Vector3::new(0.3, 0.2, izz));
        // Same pendulum with the offset in the joint placement and a scaled axis.
        let mut b = a.clone();
        b.com = Vector3::zeros();
        b.child_at = Vector3::new(0.0, l, 0.0);
        b.motions[0].axis = Vector3::new(0.0, 0.0, 2.5);
        for body in [a, b] {
            let tree = single_body(body, gravity, 1);
            for theta in [-2.0, -0.3, 0.0, 0.9, 2.7] {
                let q = [theta];
                let mm = crba(&tree, &q, &[]);
                assert_close(mm[(0, 0)], m * l * l + izz, 1e-12, "M");
                assert_close(
                    tau_g(&tree, &q, &[])[0],
                    -m * g * l * theta.sin(),
                    1e-12,
                    "τg",
                );
                assert_close(tau_c(&tree, &q, &[1.7], &[])[0], 0.0, 1e-12, "c");
                let tau = rnea(&tree, &q, &[1.7], &[0.4], &[], gravity)[0];
                assert_close(
                    tau,
                    (m * l * l + izz) * 0.4 + m * g * l * theta.sin(),
                    1e-12,
                    "τ",
                );
            }
        }
    }

    #[test]
    fn double_pendulum_closed_form() {
        // Spong, Hutchinson & Vidyasagar, planar elbow manipulator: angles
        // from the x axis, gravity along −y.
        let (m1, m2, l1, lc1, lc2, i1, i2, g) = (1.3, 0.8, 0.9, 0.4, 0.35, 0.05, 0.02, 9.81);
        let gravity = Vector3::new(0.0, -g, 0.0);
        let mut b0 = RefBody::new("b0", None);
        b0.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(0))];
        b0.mass = m1;
        b0.com = Vector3::new(lc1, 0.0, 0.0);
        b0.inertia = Matrix3::from_diagonal(&Vector3::new(0.01, 0.03, i1));
        let mut b1 = RefBody::new("b1", Some(0));
        b1.parent_at = Vector3::new(l1, 0.0, 0.0);
        b1.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(1))];
        b1.mass = m2;
        b1.com = Vector3::new(lc2, 0.0, 0.0);
        b1.inertia = Matrix3::from_diagonal(&Vector3::new(0.02, 0.01, i2));
        let tree = RefTree {
            gravity,
            bodies: vec![b0, b1],
            n_free: 2,
            n_measured: 0,
        };
        let mut r = Rng::new(3);
        for _ in 0..20 {
            let q = [r.uniform(-PI, PI), r.uniform(-PI, PI)];
            let qd = [r.uniform(-2.0, 2.0), r.uniform(-2.0, 2.0)];
            let qdd = [r.uniform(-2.0, 2.0), r.uniform(-2.0, 2.0)];
            let (c2, s2) = (q[1].cos(), q[1].sin());
            let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
            let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
            let m22 = m2 * lc2 * lc2 + i2;
            let mm = DMatrix::from_row_slice(2, 2, &[m11, m12, m12, m22]);
            let h = -m2 * l1 * lc2 * s2;
            let c = DVector::from_column_slice(&[
                h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
                -h * qd[0] * qd[0],
            ]);
            let g1 = (m1 * lc1 + m2 * l1) * g * q[0].cos() + m2 * lc2 * g * (q[0] + q[1]).cos();
            let g2 = m2 * lc2 * g * (q[0] + q[1]).cos();
            let gv = DVector::from_column_slice(&[g1, g2]);
            assert_close_mat(&crba(&tree, &q, &[]), &mm, 1e-12, "M");
            assert_close_vec(&tau_c(&tree, &q, &qd, &[]), &c, 1e-12, "c");
            assert_close_vec(&tau_g(&tree, &q, &[]), &(-&gv), 1e-12, "τg");
            let expect = &mm * DVector::from_column_slice(&qdd) + &c + &gv;
            assert_close_vec(
                &rnea(&tree, &q, &qd, &qdd, &[], gravity),
                &expect,
                1e-12,
                "τ",
            );
        }
    }

    #[test]
    fn prismatic_chain() {
        // World axes: b0's joint frame is turned 90° about z, so its x is
        // ground y; b1 slides along b0's [1, 1, 0] = ground [−1, 1, 0]/√2;
        // b2 along z. No rotations, so the axes never change.
        let masses = [1.5, 0.7, 2.2];
        let mut b0 = RefBody::new("b0", None);
        b0.parent_orient = Vector3::new(0.0, 0.0, FRAC_PI_2);
        b0.motions = vec![Motion::translate(Vector3::x(), Amount::Free(0))];
        let mut b1 = RefBody::new("b1", Some(0));
        b1.parent_at = Vector3::new(0.3, -0.2, 0.1);
        b1.motions = vec![Motion::translate(
            Vector3::new(1.0, 1.0, 0.0),
            Amount::Free(1),
        )];
        b1.child_at = Vector3::new(0.1, 0.0, 0.2);
        let mut b2 = RefBody::new("b2", Some(1));
        b2.motions = vec![Motion::translate(
            Vector3::new(0.0, 0.0, 0.4),
            Amount::Free(2),
        )];
        b2.com = Vector3::new(0.2, 0.5, -0.3);
        let mut bodies = vec![b0, b1, b2];
        for (b, m) in bodies.iter_mut().zip(masses) {
            b.mass = m;
        }
        let gravity = Vector3::new(1.0, -9.0, 3.0);
        let tree = RefTree {
            gravity,
            bodies,
            n_free: 3,
            n_measured: 0,
        };
        let axes = [
            Vector3::y(),
            Vector3::new(-1.0, 1.0, 0.0).normalize(),
            Vector3::z(),
        ];
        let below = |k: usize| masses[k..].iter().sum::<f64>();
        let q = [0.3, -0.8, 1.1];
        let mm = crba(&tree, &q, &[]);
        let tg = tau_g(&tree, &q, &[]);
        for i in 0..3 {
            for j in 0..3 {
                assert_close(
                    mm[(i, j)],
                    axes[i].dot(&axes[j]) * below(i.max(j)),
                    1e-12,
                    "M",
                );
            }
            assert_close(tg[i], axes[i].dot(&gravity) * below(i), 1e-12, "τg");
        }
        assert!(tau_c(&tree, &q, &[0.5, -1.0, 2.0], &[]).amax() < 1e-12);
    }

    #[test]
    fn welded_bodies() {
        // b1 has no motions: it rides rigidly on b0. b2 is welded to ground
        // and contributes nothing.
        let (m0, m1, l0, l1) = (1.0, 3.0, 0.5, 0.8);
        let mut b0 = RefBody::new("b0", None);
        b0.motions = vec![Motion::rotate(Vector3::z(), Amount::Free(0))];
        b0.mass = m0;
        b0.com = Vector3::new(0.0, -l0, 0.0);
        let mut b1 = RefBody::new("b1", Some(0));
        b1.parent_at = Vector3::new(0.0, -l1, 0.0);
        b1.mass = m1;
        let b2 = RefBody::new("b2", None);
        let tree = RefTree {
            gravity: Vector3::new(0.0, -9.81, 0.0),
            bodies: vec![b0, b1, b2],
            n_free: 1,
            n_measured: 0,
        };
        let mm = crba(&tree, &[0.4], &[]);
        assert_close(mm[(0, 0)], m0 * l0 * l0 + m1 * l1 * l1 + 2.0, 1e-12, "M");
        assert_close(
            tau_g(&tree, &[0.4], &[])[0],
            -(m0 * l0 + m1 * l1) * 9.81 * 0.4f64.sin(),
            1e-12,
            "τg",
        );
    }

    #[test]
    fn crba_matches_jacobian_sum() {
        for (seed, tree) in cases() {
            let (q, _, z) = state(&tree, seed);
            let frames = body_frames(&tree, &q, &z);
            let mut expect = DMatrix::zeros(tree.n_free, tree.n_free);
            for (i, (jt, jr)) in jacobians(&tree, &q, &z).iter().enumerate() {
                let r = frames[i].0;
                let iw = DMatrix::from_column_slice(
                    3,
                    3,
                    (r * tree.bodies[i].inertia * r.transpose()).as_slice(),
                );
                expect += jt.transpose() * jt * tree.bodies[i].mass + jr.transpose() * iw * jr;
            }
            let m = crba(&tree, &q, &z);
            assert_close_mat(&m, &expect, 1e-12, &format!("seed {seed}"));
            assert_close_mat(&m, &m.transpose(), 1e-14, "symmetry");
        }
    }

    #[test]
    fn rnea_decomposes_into_m_c_and_gravity() {
        let mut r = Rng::new(11);
        for (seed, tree) in cases() {
            let (q, qd, z) = state(&tree, seed);
            let qdd: Vec<f64> = (0..tree.n_free).map(|_| r.uniform(-2.0, 2.0)).collect();
            let zero = vec![0.0; tree.n_free];
            let m = crba(&tree, &q, &z);
            let mq = &m * DVector::from_column_slice(&qdd);
            let pure = rnea(&tree, &q, &zero, &qdd, &z, Vector3::zeros());
            assert_close_vec(
                &pure,
                &mq,
                1e-12,
                &format!("seed {seed}: RNEA(q, 0, q̈, 0) vs M q̈"),
            );
            let full = rnea(&tree, &q, &qd, &qdd, &z, tree.gravity);
            let expect = &mq + tau_c(&tree, &q, &qd, &z) - tau_g(&tree, &q, &z);
            assert_close_vec(&full, &expect, 1e-12, &format!("seed {seed}: full RNEA"));
        }
    }

    /// Angular velocity from `R(t+h)·R(t−h)ᵀ ≈ I + 2h·[ω]×`.
    fn fd_omega(rp: &Matrix3<f64>, rm: &Matrix3<f64>, h: f64) -> Vector3<f64> {
        let a = rp * rm.transpose();
        let k = (a - a.transpose()) * 0.5;
        Vector3::new(k[(2, 1)], k[(0, 2)], k[(1, 0)]) / (2.0 * h)
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let h = 1e-6;
        for (seed, tree) in cases() {
            let (q, qd, z) = state(&tree, seed);
            let (qp, qm) = (add(&q, &qd, h), add(&q, &qd, -h));
            let (fp, fm) = (body_frames(&tree, &qp, &z), body_frames(&tree, &qm, &z));
            let qdv = DVector::from_column_slice(&qd);
            for (i, (jt, jr)) in jacobians(&tree, &q, &z).iter().enumerate() {
                let v_fd =
                    (com_position(&tree, &qp, &z, i) - com_position(&tree, &qm, &z, i)) / (2.0 * h);
                let w_fd = fd_omega(&fp[i].0, &fm[i].0, h);
                let v = jt * &qdv;
                let w = jr * &qdv;
                for k in 0..3 {
                    assert!(
                        (v[k] - v_fd[k]).abs() < 1e-7,
                        "seed {seed} body {i}: v {v} vs {v_fd}"
                    );
                    assert!(
                        (w[k] - w_fd[k]).abs() < 1e-7,
                        "seed {seed} body {i}: ω {w} vs {w_fd}"
                    );
                }
            }
        }
    }

    #[test]
    fn kinetic_energy_is_quadratic_form_of_m() {
        for (seed, tree) in cases() {
            let (q, qd, z) = state(&tree, seed);
            let qdv = DVector::from_column_slice(&qd);
            let quad = 0.5 * qdv.dot(&(crba(&tree, &q, &z) * &qdv));
            assert_close(
                kinetic_energy(&tree, &q, &qd, &z),
                quad,
                1e-12,
                &format!("seed {seed}"),
            );
        }
    }

    #[test]
    fn coriolis_matches_lagrangian_identity() {
        // c = Ṁ·q̇ − ½·∂(q̇ᵀ·M·q̇)/∂q, with both derivatives by central differences.
        let h = 1e-5;
        for (seed, tree) in cases() {
            let (q, qd, z) = state(&tree, seed);
            let f = tree.n_free;
            let qdv = DVector::from_column_slice(&qd);
            let mdot = (crba(&tree, &add(&q, &qd, h), &z) - crba(&tree, &add(&q, &qd, -h), &z))
                / (2.0 * h);
            let mut grad = DVector::zeros(f);
            for k in 0..f {
                let e = unit_vec(f, k);
                let quad = |m: DMatrix<f64>| qdv.dot(&(m * &qdv));
                grad[k] = (quad(crba(&tree, &add(&q, &e, h), &z))
                    - quad(crba(&tree, &add(&q, &e, -h), &z)))
                    / (2.0 * h);
            }
            let expect = mdot * &qdv - grad * 0.5;
            assert_close_vec(
                &tau_c(&tree, &q, &qd, &z),
                &expect,
                1e-7,
                &format!("seed {seed}"),
            );
        }
    }

    #[test]
    fn gravity_is_minus_potential_gradient() {
        let h = 1e-6;
        for (seed, tree) in cases() {
            let (q, qd, z) = state(&tree, seed);
            let f = tree.n_free;
            let grad = DVector::from_iterator(
                f,
                (0..f).map(|k| {
                    let e = unit_vec(f, k);
                    (potential_energy(&tree, &add(&q, &e, h), &z)
                        - potential_energy(&tree, &add(&q, &e, -h), &z))
                        / (2.0 * h)
                }),
            );
            let tg = tau_g(&tree, &q, &z);
            assert_close_vec(&tg, &(-grad), 1e-7, &format!("seed {seed}"));
            // Instantaneous power of gravity: q̇ᵀ·τ_g = −dV/dt.
            let dvdt = (potential_energy(&tree, &add(&q, &qd, h), &z)
                - potential_energy(&tree, &add(&q, &qd, -h), &z))
                / (2.0 * h);
            assert_close(
                DVector::from_column_slice(&qd).dot(&tg),
                -dvdt,
                1e-7,
                &format!("seed {seed} power"),
            );
        }
    }

    #[test]
    fn energy_conserved_in_free_motion() {
        // RK4 on M·q̈ = τ_g − c over 0.1 s with 1 ms steps; the local error
        // is O(dt⁵), so any drift beyond ~1e-8 relative means M, c and τ_g
        // are mutually inconsistent.
        let dt = 1e-3;
        let mut tested = 0;
        for (seed, tree) in cases() {
            let (q0, qd0, z) = state(&tree, seed);
            let m0 = crba(&tree, &q0, &z);
            let eig = m0.clone().symmetric_eigenvalues();
            if eig.min() < 1e-6 * eig.max() {
                continue;
            }
            let accel = |q: &[f64], qd: &[f64]| -> Vec<f64> {
                let rhs = tau_g(&tree, q, &z) - tau_c(&tree, q, qd, &z);
                let chol = crba(&tree, q, &z).cholesky().expect("M positive definite");
                chol.solve(&rhs).as_slice().to_vec()
            };
            let energy = |q: &[f64], qd: &[f64]| {
                kinetic_energy(&tree, q, qd, &z) + potential_energy(&tree, q, &z)
            };
            let (mut q, mut qd) = (q0.clone(), qd0.clone());
            let e0 = energy(&q, &qd);
            let scale = kinetic_energy(&tree, &q, &qd, &z)
                + tree.bodies.iter().map(|b| b.mass * 9.81).sum::<f64>();
            for _ in 0..100 {
                let k1q = qd.clone();
                let k1v = accel(&q, &qd);
                let k2q = add(&qd, &k1v, dt / 2.0);
                let k2v = accel(&add(&q, &k1q, dt / 2.0), &k2q);
                let k3q = add(&qd, &k2v, dt / 2.0);
                let k3v = accel(&add(&q, &k2q, dt / 2.0), &k3q);
                let k4q = add(&qd, &k3v, dt);
                let k4v = accel(&add(&q, &k3q, dt), &k4q);
                for i in 0..q.len() {
                    q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
                    qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
                }
            }
            let drift = (energy(&q, &qd) - e0).abs();
            assert!(
                drift < 1e-8 * scale,
                "seed {seed}: energy drift {drift:e} (scale {scale:e})"
            );
            // The motion must actually have happened for the check to mean anything.
            assert!(
                q.iter().zip(&q0).any(|(a, b)| (a - b).abs() > 1e-3),
                "seed {seed}: no motion"
            );
            tested += 1;
        }
        assert!(
            tested >= SEEDS as usize,
            "only {tested} well-conditioned trees"
        );
    }

    /// The tree with measured coordinate k turned into free coordinate
    /// `n_free + k`, or into the constant `z[k]`.
    fn replace_measured(tree: &RefTree, z: &[f64], promote: bool) -> RefTree {
        let mut t = tree.clone();
        for m in t.bodies.iter_mut().flat_map(|b| b.motions.iter_mut()) {
            if let Amount::Measured(k) = m.amount {
                m.amount = if promote {
                    Amount::Free(tree.n_free + k)
                } else {
                    Amount::Fixed(z[k])
                };
            }
        }
        if promote {
            t.n_free += tree.n_measured;
        }
        t.n_measured = 0;
        t
    }

    #[test]
    fn measured_coordinates_shift_geometry_with_zero_rates() {
        let mut checked = 0;
        for seed in 0..SEEDS {
            let tree = random_tree(seed, &opts());
            if tree.n_measured == 0 {
                continue;
            }
            checked += 1;
            let (q, qd, z) = state(&tree, seed);
            let f = tree.n_free;
            let mut r = Rng::new(seed);
            let qdd: Vec<f64> = (0..f).map(|_| r.uniform(-1.0, 1.0)).collect();
            let tau = rnea(&tree, &q, &qd, &qdd, &z, tree.gravity);
            let m = crba(&tree, &q, &z);

            // Measured value frozen as a constant: identical everything.
            let fixed = replace_measured(&tree, &z, false);
            assert_close_vec(
                &rnea(&fixed, &q, &qd, &qdd, &[], fixed.gravity),
                &tau,
                1e-14,
                "fixed τ",
            );
            assert_close_mat(&crba(&fixed, &q, &[]), &m, 1e-14, "fixed M");

            // Measured value as a free coordinate held at zero rate: the
            // original block of M and the original forces are unchanged.
            let free = replace_measured(&tree, &z, true);
            let ext = |v: &[f64], tail: &[f64]| [v, tail].concat();
            let zeros = vec![0.0; tree.n_measured];
            let (qe, qde, qdde) = (ext(&q, &z), ext(&qd, &zeros), ext(&qdd, &zeros));
            let tau_e = rnea(&free, &qe, &qde, &qdde, &[], free.gravity);
            assert_close_vec(&tau_e.rows(0, f).into_owned(), &tau, 1e-12, "promoted τ");
            assert_close_mat(
                &crba(&free, &qe, &[]).view((0, 0), (f, f)).into_owned(),
                &m,
                1e-12,
                "promoted M",
            );

            // And z does move the geometry.
            let z2: Vec<f64> = z.iter().map(|v| v + 0.3).collect();
            let moved = (0..tree.bodies.len()).any(|i| {
                (com_position(&tree, &q, &z2, i) - com_position(&tree, &q, &z, i)).norm() > 1e-6
            });
            let last = tree.bodies.len() - 1;
            let rot_moved =
                (body_frames(&tree, &q, &z2)[last].0 - body_frames(&tree, &q, &z)[last].0).amax()
                    > 1e-6;
            assert!(moved || rot_moved, "seed {seed}: z had no effect");
        }
        assert!(
            checked >= 10,
            "only {checked} trees with measured coordinates"
        );
    }

    #[test]
    fn random_trees_are_valid_and_varied() {
        let (mut chains, mut branching, mut rot, mut trans, mut odd_axis, mut measured, mut fixed) =
            (0, 0, 0, 0, 0, 0, 0);
        for seed in 0..200 {
            let tree = random_tree(seed, &opts());
            assert_eq!(
                tree,
                random_tree(seed, &opts()),
                "seed {seed} not deterministic"
            );
            let n = tree.bodies.len();
            assert!((1..=6).contains(&n));
            assert!((tree.gravity.norm() - 9.81).abs() < 1e-12);
            assert!(tree.n_free >= 1);
            let (mut nf, mut nm) = (0, 0);
            for (i, b) in tree.bodies.iter().enumerate() {
                assert_eq!(b.name, format!("b{i}"));
                assert!(b.parent.is_none_or(|p| p < i));
                assert!((1..=3).contains(&b.motions.len()));
                assert!((0.1..10.0).contains(&b.mass));
                assert_eq!(
                    b.inertia,
                    b.inertia.transpose(),
                    "inertia must be exactly symmetric"
                );
                let mut p = b.inertia.symmetric_eigenvalues().as_slice().to_vec();
                p.sort_by(f64::total_cmp);
                assert!(
                    p[0] > 0.0 && p[0] + p[1] >= p[2] * (1.0 - 1e-12),
                    "seed {seed}: moments {p:?}"
                );
                assert!(
                    b.parent_at.norm() > 0.0
                        && b.parent_orient.norm() > 0.0
                        && b.child_at.norm() > 0.0
                );
                for m in &b.motions {
                    match m.amount {
                        Amount::Free(k) => {
                            assert_eq!(k, nf, "free coordinates numbered in order");
                            nf += 1;
                        }
                        Amount::Measured(k) => {
                            assert_eq!(k, nm, "measured coordinates numbered in order");
                            nm += 1;
                            measured += 1;
                        }
                        Amount::Fixed(_) => fixed += 1,
                    }
                    match m.kind {
                        MotionKind::Rotate => rot += 1,
                        MotionKind::Translate => trans += 1,
                    }
                    if ![Vector3::x(), Vector3::y(), Vector3::z()].contains(&m.axis) {
                        odd_axis += 1;
                    }
                }
            }
            assert_eq!((nf, nm), (tree.n_free, tree.n_measured));
            if n >= 3 {
                if tree
                    .bodies
                    .iter()
                    .enumerate()
                    .skip(1)
                    .all(|(i, b)| b.parent == Some(i - 1))
                {
                    chains += 1;
                } else {
                    branching += 1;
                }
            }
        }
        for (what, count) in [
            ("chains", chains),
            ("branching", branching),
            ("rotations", rot),
            ("translations", trans),
            ("arbitrary axes", odd_axis),
            ("measured", measured),
            ("fixed", fixed),
        ] {
            assert!(count >= 10, "too few {what}: {count}");
        }
        let plain = TreeOptions {
            measured: false,
            fixed: false,
            arbitrary_axes: false,
            ..opts()
        };
        for seed in 0..50 {
            let t = random_tree(seed, &plain);
            assert_eq!(t.n_measured, 0);
            for m in t.bodies.iter().flat_map(|b| &b.motions) {
                assert!(matches!(m.amount, Amount::Free(_)));
                assert!([Vector3::x(), Vector3::y(), Vector3::z()].contains(&m.axis));
            }
        }
    }

    #[test]
    fn hil_numbers_round_trip_exactly() {
        assert_eq!(hil_number(1.25), "1.25e0");
        assert_eq!(hil_number(1.0), "1.0e0");
        assert_eq!(hil_number(-0.35), "-3.5e-1");
        assert_eq!(hil_number(0.0), "0.0e0");
        let mut r = Rng::new(5);
        for _ in 0..10_000 {
            let x = r.uniform(-10.0, 10.0) * 10f64.powi(r.range(0, 40) as i32 - 20);
            let s = hil_number(x);
            assert!(s.contains('.') && s.contains('e'), "{s}");
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }

    #[test]
    fn to_hil_lists_every_body_and_coordinate() {
        for seed in 0..SEEDS {
            let tree = random_tree(seed, &opts());
            let text = to_hil(&tree, "rig");
            assert!(text.starts_with("model rig {\n  gravity ["), "{text}");
            assert!(text.trim_end().ends_with('}'));
            assert_eq!(text.matches('{').count(), text.matches('}').count());
            let first_joint = text.find("  joint ").unwrap();
            for (i, b) in tree.bodies.iter().enumerate() {
                let decl = text
                    .find(&format!(
                        "  body {} {{\n    mass {} kg;\n",
                        b.name,
                        hil_number(b.mass)
                    ))
                    .unwrap();
                assert!(decl < first_joint, "bodies before joints");
                let parent = b.parent.map_or("ground".to_string(), |p| format!("b{p}"));
                assert!(
                    text.contains(&format!(
                        "  joint j{i}: {parent} -> b{i} {{\n    parent at "
                    )),
                    "joint j{i}"
                );
                assert!(text.contains(&format!("    com {} m;", hil_vector(&b.com))));
                assert!(text.contains(&format!(" [{}, ", hil_number(b.inertia[(0, 0)]))));
            }
            assert_eq!(text.matches("  body ").count(), tree.bodies.len());
            assert_eq!(text.matches("  joint ").count(), tree.bodies.len());
            let motions: usize = tree.bodies.iter().map(|b| b.motions.len()).sum();
            assert_eq!(
                text.matches("    rotate ").count() + text.matches("    translate ").count(),
                motions
            );
            for k in 0..tree.n_free {
                assert_eq!(
                    text.matches(&format!(" free {};", free_name(k))).count(),
                    1,
                    "q{k}"
                );
            }
            for k in 0..tree.n_measured {
                assert_eq!(
                    text.matches(&format!(" measured {};", measured_name(k)))
                        .count(),
                    1,
                    "z{k}"
                );
            }
            assert!(!text.contains(&format!("free {};", free_name(tree.n_free))));
            assert!(!text.contains("--") && !text.contains("NaN") && !text.contains("inf"));
        }
    }

    #[test]
    fn to_hil_exact_layout() {
        let mut b = RefBody::new("b0", None);
        b.mass = 1.25;
        b.parent_at = Vector3::new(0.0, -0.35, 1.0);
        b.motions = vec![
            Motion::rotate(Vector3::new(1.0, 2.0, 0.0), Amount::Free(0)),
            Motion::translate(Vector3::x(), Amount::Measured(0)),
            Motion::rotate(Vector3::z(), Amount::Fixed(0.1)),
            Motion::translate(Vector3::new(0.0, 0.0, -1.0), Amount::Fixed(0.02)),
        ];
        let tree = RefTree {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            bodies: vec![b],
            n_free: 1,
            n_measured: 1,
        };
        let expect = "\
model m {
  gravity [0.0e0, 0.0e0, -9.81e0] m/s^2;
  body b0 {
    mass 1.25e0 kg;
    com [0.0e0, 0.0e0, 0.0e0] m;
    inertia [1.0e0, 1.0e0, 1.0e0, 0.0e0, 0.0e0, 0.0e0] kg*m^2;
  }
  joint j0: ground -> b0 {
    parent at [0.0e0, -3.5e-1, 1.0e0] m orient xyz [0.0e0, 0.0e0, 0.0e0] rad;
    rotate [1.0e0, 2.0e0, 0.0e0] free q0;
    translate x measured z0;
    rotate z fixed 1.0e-1 rad;
    translate [0.0e0, 0.0e0, -1.0e0] fixed 2.0e-2 m;
    child at [0.0e0, 0.0e0, 0.0e0] m orient xyz [0.0e0, 0.0e0, 0.0e0] rad;
  }
}
";
        assert_eq!(to_hil(&tree, "m"), expect);
    }
}
