//! The equations of motion `M q̈ + τc = τg + τl + …` (seed eqs. 2.12–2.18),
//! projected with the body Jacobians:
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
//! effect of driven coordinates. Only the upper triangle of M is built;
//! the lower one is the same nodes.

use crate::error::CompileError;
use crate::expr::ExprId;
use crate::geometry::{self, Mat3, Vec3};
use crate::kinematics::BodyMotion;
use crate::lower::Lowering;

/// Symbolic dynamics terms.
pub(crate) struct Dynamics {
    /// Row-major f×f.
    pub mass_matrix: Vec<ExprId>,
    pub tau_c: Vec<ExprId>,
    pub tau_g: Vec<ExprId>,
}

pub(crate) fn dynamics(lw: &mut Lowering, bodies: &[BodyMotion]) -> Result<Dynamics, CompileError> {
    let model = lw.model;
    let f = lw.state.q.len();
    let gravity = lw.vector(model.gravity)?;
    let zero = lw.graph.constant(0.0);
    let mut mass_matrix = vec![zero; f * f];
    let mut tau_c = vec![zero; f];
    let mut tau_g = vec![zero; f];
    for (body, motion) in model.bodies.iter().zip(bodies) {
        let mass = lw.scalar(body.mass)?;
        let inertia_body: Mat3 = lw.matrix(body.inertia)?;
        let g = &mut lw.graph;
        let inertia = geometry::congruence_symmetric(g, &motion.pose.rotation, &inertia_body);
        let jt = &motion.translational_jacobian;
        let jr = &motion.rotational_jacobian;
        // I·J_R column by column, shared by M.
        let i_jr: Vec<Vec3> = jr.iter().map(|&c| geometry::mat_vec(g, &inertia, c)).collect();
        for a in 0..f {
            for b in a..f {
                let tt = geometry::dot(g, jt[a], jt[b]);
                let mtt = g.mul(mass, tt);
                let rr = geometry::dot(g, jr[a], i_jr[b]);
                let term = g.add(mtt, rr);
                let sum = g.add(mass_matrix[a * f + b], term);
                mass_matrix[a * f + b] = sum;
                mass_matrix[b * f + a] = sum;
            }
        }
        // Generalised inertial force at q̈ = 0 and gravity.
        let m_a = geometry::scale(g, mass, motion.com_acceleration_bias);
        let w = motion.angular_velocity;
        let iw = geometry::mat_vec(g, &inertia, w);
        let i_alpha = geometry::mat_vec(g, &inertia, motion.angular_acceleration_bias);
        let gyro = geometry::cross(g, w, iw);
        let moment = geometry::add(g, i_alpha, gyro);
        let m_g = geometry::scale(g, mass, gravity);
        for k in 0..f {
            let lin = geometry::dot(g, jt[k], m_a);
            let ang = geometry::dot(g, jr[k], moment);
            let c = g.add(lin, ang);
            tau_c[k] = g.add(tau_c[k], c);
            let grav = geometry::dot(g, jt[k], m_g);
            tau_g[k] = g.add(tau_g[k], grav);
        }
    }
    Ok(Dynamics {
        mass_matrix,
        tau_c,
        tau_g,
    })
}
