//! Symbolic 3-vectors and 3×3 matrices over expression-graph nodes.
//!
//! Every function builds its result through the simplifying constructors
//! of [`Graph`], so products with constant zeros and ones (axes `x`, `y`,
//! `z`, identity placements) fold away and shared subexpressions coincide.
//! Matrices are row-major `[ExprId; 9]`; vectors `[ExprId; 3]`. The order
//! of the sums is fixed (left to right), so the same formula always yields
//! the same nodes.

use crate::ir::expr::{ExprId, Graph};

/// A symbolic 3-vector.
pub type Vec3 = [ExprId; 3];
/// A symbolic 3×3 matrix, row-major.
pub type Mat3 = [ExprId; 9];

/// `[0, 0, 0]`.
pub fn zero_vec(g: &mut Graph) -> Vec3 {
    let z = g.constant(0.0);
    [z; 3]
}

/// The identity matrix.
pub fn identity(g: &mut Graph) -> Mat3 {
    let (z, o) = (g.constant(0.0), g.constant(1.0));
    [o, z, z, z, o, z, z, z, o]
}

/// `a + b`.
pub fn add(g: &mut Graph, a: Vec3, b: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| g.add(a[i], b[i]))
}

/// `a − b`.
pub fn sub(g: &mut Graph, a: Vec3, b: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| g.sub(a[i], b[i]))
}

/// `s · a` for a scalar `s`.
pub fn scale(g: &mut Graph, s: ExprId, a: Vec3) -> Vec3 {
    a.map(|x| g.mul(s, x))
}

/// `a · b = a₀b₀ + a₁b₁ + a₂b₂`.
pub fn dot(g: &mut Graph, a: Vec3, b: Vec3) -> ExprId {
    let p0 = g.mul(a[0], b[0]);
    let p1 = g.mul(a[1], b[1]);
    let p2 = g.mul(a[2], b[2]);
    let s = g.add(p0, p1);
    g.add(s, p2)
}

/// `a × b`.
pub fn cross(g: &mut Graph, a: Vec3, b: Vec3) -> Vec3 {
    std::array::from_fn(|i| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let l = g.mul(a[j], b[k]);
        let r = g.mul(a[k], b[j]);
        g.sub(l, r)
    })
}

/// Euclidean norm `√(a · a)`.
pub fn norm(g: &mut Graph, a: Vec3) -> ExprId {
    let d = dot(g, a, a);
    g.sqrt(d)
}

/// `a / |a|` (the axis normalisation of joints and holds; constant axes
/// fold to constants).
pub fn unit(g: &mut Graph, a: Vec3) -> Vec3 {
    let n = norm(g, a);
    a.map(|x| g.div(x, n))
}

/// `A · v`.
pub fn mat_vec(g: &mut Graph, a: &Mat3, v: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| dot(g, [a[3 * i], a[3 * i + 1], a[3 * i + 2]], v))
}

/// `Aᵀ · v`.
pub fn mat_t_vec(g: &mut Graph, a: &Mat3, v: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| dot(g, [a[i], a[3 + i], a[6 + i]], v))
}

/// `A · B`.
pub fn mat_mul(g: &mut Graph, a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = *a;
    for i in 0..3 {
        for j in 0..3 {
            c[3 * i + j] = dot(
                g,
                [a[3 * i], a[3 * i + 1], a[3 * i + 2]],
                [b[j], b[3 + j], b[6 + j]],
            );
        }
    }
    c
}

/// `Aᵀ`.
pub fn transpose(a: &Mat3) -> Mat3 {
    [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]
}

/// `s · A`, entrywise.
pub fn mat_scale(g: &mut Graph, s: ExprId, a: &Mat3) -> Mat3 {
    a.map(|x| g.mul(s, x))
}

/// `S · I · Sᵀ` for a symmetric `I` (an inertia tensor taken from body to
/// ground axes); only the upper triangle is computed, the result is exactly
/// symmetric.
pub fn congruence_symmetric(g: &mut Graph, s: &Mat3, inertia: &Mat3) -> Mat3 {
    let si = mat_mul(g, s, inertia);
    let mut c = *s;
    for i in 0..3 {
        for j in i..3 {
            let v = dot(
                g,
                [si[3 * i], si[3 * i + 1], si[3 * i + 2]],
                [s[3 * j], s[3 * j + 1], s[3 * j + 2]],
            );
            c[3 * i + j] = v;
            c[3 * j + i] = v;
        }
    }
    c
}

/// Rotation by `angle` about the unit vector `u` (Rodrigues), written as
/// `R = u uᵀ + cos θ (E − u uᵀ) + sin θ [u]×` so that for a coordinate
/// axis the constant entries fold exactly to 0 and 1.
pub fn axis_rotation(g: &mut Graph, u: Vec3, angle: ExprId) -> Mat3 {
    let c = g.cos(angle);
    let s = g.sin(angle);
    let one = g.constant(1.0);
    let mut r = [one; 9];
    for i in 0..3 {
        for j in 0..3 {
            let uu = g.mul(u[i], u[j]);
            let e_minus = if i == j { g.sub(one, uu) } else { g.neg(uu) };
            let cos_part = g.mul(c, e_minus);
            // [u]× row i, column j: ε_{i k j} u_k, i.e. −ε_{i j k} u_k.
            let skew = match (i, j) {
                (0, 1) => g.neg(u[2]),
                (0, 2) => u[1],
                (1, 0) => u[2],
                (1, 2) => g.neg(u[0]),
                (2, 0) => g.neg(u[1]),
                (2, 1) => u[0],
                _ => g.constant(0.0),
            };
            let sin_part = g.mul(s, skew);
            let t = g.add(uu, cos_part);
            r[3 * i + j] = g.add(t, sin_part);
        }
    }
    r
}

/// Rotation about a coordinate axis (`axis` 0, 1, 2 for x, y, z) by
/// `angle`: the elementary rotations `Rx`, `Ry`, `Rz`.
pub fn elementary_rotation(g: &mut Graph, axis: usize, angle: ExprId) -> Mat3 {
    let c = g.cos(angle);
    let s = g.sin(angle);
    let ns = g.neg(s);
    let (z, o) = (g.constant(0.0), g.constant(1.0));
    match axis {
        0 => [o, z, z, z, c, ns, z, s, c],
        1 => [c, z, s, z, o, z, ns, z, c],
        _ => [c, ns, z, s, c, z, z, z, o],
    }
}

/// The axial vector of the skew-symmetric part of `A`:
/// `½ (A₂₁ − A₁₂, A₀₂ − A₂₀, A₁₀ − A₀₁)`. For a rotation by θ about the
/// unit axis n it is `sin θ · n`.
pub fn axial(g: &mut Graph, a: &Mat3) -> Vec3 {
    let half = g.constant(0.5);
    let d0 = g.sub(a[7], a[5]);
    let d1 = g.sub(a[2], a[6]);
    let d2 = g.sub(a[3], a[1]);
    [d0, d1, d2].map(|d| g.mul(half, d))
}
