//! Stage 1 of static optimisation: loop redundancy (docs/theory.md §6.2; seed eqs. 3.12–3.13).
//!
//! With closed loops, the generalised force the motion needs beyond the
//! passive and applied forces, `rhs = M q̈ + τc − τg − τl − τcontact − τ̄f`
//! (f; see [`crate::inverse`]), is shared between the muscle
//! torques τm (f) and the loop-closure multipliers λc (b_c):
//! `[E  Gᵀ] [τm; λc] = rhs`, G the b_c×f loop Jacobian. Of all splits the
//! one of least weighted norm `xᵀ P x`, `P = diag(Pτ, Pλ)`, is
//!
//! ```text
//! x = P⁻¹Aᵀ (A P⁻¹ Aᵀ)⁻¹ rhs,  A = [E  Gᵀ],  A P⁻¹ Aᵀ = Pτ⁻¹ + Gᵀ Pλ⁻¹ G   (f×f)
//! w = (Pτ⁻¹ + Gᵀ Pλ⁻¹ G)⁻¹ rhs,   τm = Pτ⁻¹ w,   λc = Pλ⁻¹ G w
//! ```
//!
//! Guarantees: [`LoopRedundancy::solve`] allocates nothing (the f×f matrix
//! and its factor live in the struct). `A P⁻¹ Aᵀ ⪰ Pτ⁻¹ ≻ 0`, so no loop
//! Jacobian, however rank-deficient, makes the Cholesky factorisation fail;
//! it fails only on non-finite input, and says so.

use super::{SetupError, check_weights};
use crate::linalg::{NotPositiveDefinite, cholesky_in_place, cholesky_solve};

/// Stage-1 solver for a model with `coordinates` free coordinates (f) and
/// `constraints` loop-closure equations (b_c), weights fixed at
/// construction, workspace preallocated.
#[derive(Clone, Debug)]
pub struct LoopRedundancy {
    coordinates: usize,
    constraints: usize,
    /// `1 / Pτ_i` (f).
    inv_torque_weights: Vec<f64>,
    /// `1 / Pλ_k` (b_c).
    inv_multiplier_weights: Vec<f64>,
    /// Workspace: `A P⁻¹ Aᵀ` (f×f, row-major), then its Cholesky factor.
    schur: Vec<f64>,
    /// Workspace: `w` (f).
    w: Vec<f64>,
}

impl LoopRedundancy {
    /// The default problem, `P = identity`.
    pub fn new(coordinates: usize, constraints: usize) -> Self {
        Self {
            coordinates,
            constraints,
            inv_torque_weights: vec![1.0; coordinates],
            inv_multiplier_weights: vec![1.0; constraints],
            schur: vec![0.0; coordinates * coordinates],
            w: vec![0.0; coordinates],
        }
    }

    /// Weighted problem: `torque_weights` are Pτ (f entries, one per
    /// coordinate), `multiplier_weights` are Pλ (b_c entries); all must be
    /// finite and positive. The cost is dimensionally consistent when
    /// `Pτ τm²` and `Pλ λc²` have the same unit.
    pub fn with_weights(
        torque_weights: &[f64],
        multiplier_weights: &[f64],
    ) -> Result<Self, SetupError> {
        let (f, b) = (torque_weights.len(), multiplier_weights.len());
        check_weights(torque_weights, f)?;
        check_weights(multiplier_weights, b)?;
        let mut s = Self::new(f, b);
        s.inv_torque_weights = torque_weights.iter().map(|p| 1.0 / p).collect();
        s.inv_multiplier_weights = multiplier_weights.iter().map(|p| 1.0 / p).collect();
        Ok(s)
    }

    /// Number of free coordinates f.
    pub fn coordinates(&self) -> usize {
        self.coordinates
    }

    /// Number of loop-closure equations b_c.
    pub fn constraints(&self) -> usize {
        self.constraints
    }

    /// Solves stage 1 for one step.
    ///
    /// - `loop_jacobian`: G = ∂g/∂q, b_c×f row-major;
    /// - `rhs`: `M q̈ + τc − τg − τl − τcontact − τ̄f` (f, generalised
    ///   forces: N·m or N), what muscles and loops must supply;
    /// - `muscle_torques` (f) receives τm, `multipliers` (b_c) receives λc,
    ///   in the units for which `Gᵀ λc` is a generalised force.
    ///
    /// Allocates nothing. Fails only if the input is not finite.
    pub fn solve(
        &mut self,
        loop_jacobian: &[f64],
        rhs: &[f64],
        muscle_torques: &mut [f64],
        multipliers: &mut [f64],
    ) -> Result<(), NotPositiveDefinite> {
        let (f, b) = (self.coordinates, self.constraints);
        assert_eq!(loop_jacobian.len(), b * f, "loop Jacobian must be b_c×f");
        assert_eq!(rhs.len(), f, "rhs must have f entries");
        assert_eq!(
            muscle_torques.len(),
            f,
            "muscle torques must have f entries"
        );
        assert_eq!(multipliers.len(), b, "multipliers must have b_c entries");

        // lower triangle of Pτ⁻¹ + Gᵀ Pλ⁻¹ G
        for i in 0..f {
            for j in 0..=i {
                let mut s = if i == j {
                    self.inv_torque_weights[i]
                } else {
                    0.0
                };
                for k in 0..b {
                    s += loop_jacobian[k * f + i]
                        * self.inv_multiplier_weights[k]
                        * loop_jacobian[k * f + j];
                }
                self.schur[i * f + j] = s;
            }
        }
        cholesky_in_place(&mut self.schur, f)?;
        self.w.copy_from_slice(rhs);
        cholesky_solve(&self.schur, f, &mut self.w);
        for ((tau, p), w) in muscle_torques
            .iter_mut()
            .zip(&self.inv_torque_weights)
            .zip(&self.w)
        {
            *tau = p * w;
        }
        for k in 0..b {
            let row = &loop_jacobian[k * f..(k + 1) * f];
            let gw: f64 = row.iter().zip(&self.w).map(|(g, w)| g * w).sum();
            multipliers[k] = self.inv_multiplier_weights[k] * gw;
        }
        if muscle_torques
            .iter()
            .chain(multipliers.iter())
            .all(|v| v.is_finite())
        {
            Ok(())
        } else {
            Err(NotPositiveDefinite {
                row: 0,
                pivot: f64::NAN,
            })
        }
    }
}
