//! The real-time stage-2 solver: a warm-started primal–dual active-set
//! method (Newton on the dual with an exact line search) for
//!
//! ```text
//! min aᵀ O a  s.t.  R a + r = τm,  0 ≤ a ≤ 1      (r ≡ 0 for the hard problem,
//!                                                  cost + w rᵀ r with reserves)
//! ```
//!
//! Because O is diagonal the inner minimisation over the box is explicit:
//! for multipliers y (f) of the torque equations the activations are
//! `a_j(y) = clamp((Rᵀy)_j / 2O_j, 0, 1)` and the reserves `r = y / 2w`.
//! The dual function `d(y) = min_{a∈box, r} L(a, r, y)` is concave and
//! piecewise quadratic with gradient `g(y) = τm − R a(y) − r(y)`, the
//! torque residual. The active set of an iterate is the set of muscles
//! whose clamp is active; on it d is quadratic, and the Newton step solves
//!
//! ```text
//! (M Mᵀ + I / 2w) Δ = g,   M = R_F (2O_F)^{-1/2}      (F the free muscles)
//! ```
//!
//! It is solved through a Householder QR of Mᵀ (|F|×f) rather than by
//! forming M Mᵀ: the face's activations come out as `a_F = (2O_F)^{-1/2} Q z`
//! with z from an f×f triangular (or, with reserves, a stacked 2f×f
//! least-squares) solve, so they never pass through `Rᵀy`, which cancels
//! badly when the reserve multipliers `y = 2 w r` are large.
//!
//! An exact line search along Δ (the slope of d along a line is piecewise
//! linear; its breakpoints are where muscles enter or leave the bounds)
//! makes the method globally convergent, and once the active set is right
//! the full step lands on the optimum, so it terminates in finitely many
//! steps at rounding accuracy. One iteration costs O(n f²); each step is
//! warm-started from the previous step's multipliers, which carry its
//! active set.
//!
//! Infeasibility is certified, not guessed: any v with
//! `vᵀτm > Σ_j max(0, (Rᵀv)_j)` proves that no `a ∈ [0,1]ⁿ` meets the
//! torques (for feasible a, `vᵀτm = Σ_j (Rᵀv)_j a_j` is at most that sum).
//! The solver tests the iterate y and every search direction along which
//! the dual grows without bound; a certified step is then re-solved with
//! reserves, whose dual is strongly concave and always has a maximum.
//!
//! Guarantees: [`ActiveSetSolver::solve`] allocates nothing (every buffer is
//! sized in `new`); it takes at most `max_iterations` Newton steps per phase
//! and always ends with a [`MuscleStatus`]; the returned activations are in
//! [0, 1] except on `NumericalFailure`.

use super::muscle::{MuscleModel, MuscleSolution, MuscleStatus};

/// Knobs of the real-time solver.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ActiveSetSettings {
    /// Face solves (one QR each) allowed per phase (hard problem, reserve
    /// problem).
    pub max_iterations: u32,
    /// A face solution is optimal when its free activations lie in
    /// `[−tol, 1 + tol]` and its bound multipliers have the right sign to
    /// `tol · 2O_j` (plus the rounding of `Rᵀy`).
    pub bound_tolerance: f64,
    /// An infeasibility certificate v counts when
    /// `vᵀτm − Σ_j max(0, (Rᵀv)_j) > certificate_tolerance · scale · ‖v‖₁`.
    pub certificate_tolerance: f64,
    /// Start each solve from the previous step's multipliers.
    pub warm_start: bool,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            bound_tolerance: 1e-10,
            certificate_tolerance: 1e-10,
            warm_start: true,
        }
    }
}

/// Result of one phase (hard or reserve problem).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Phase {
    Converged,
    Infeasible,
    IterationLimit,
    NumericalFailure,
}

const LOWER: u8 = 0;
const FREE: u8 = 1;
const UPPER: u8 = 2;

/// Warm-started stage-2 solver for one model (fixed f, n, O, w).
#[derive(Clone, Debug)]
pub struct ActiveSetSolver {
    model: MuscleModel,
    settings: ActiveSetSettings,
    /// `1 / 2O_j` (n).
    half_inv_weights: Vec<f64>,
    /// Working multipliers y (f).
    y: Vec<f64>,
    /// Multipliers of the last step solved without reserves (f), if any.
    y_hard: Vec<f64>,
    has_hard: bool,
    /// Multipliers of the last step solved with reserves (f), if any.
    y_reserve: Vec<f64>,
    has_reserve: bool,
    /// Workspace: `Rᵀy` (n).
    s: Vec<f64>,
    /// Workspace: bound class of each muscle at y (n).
    class: Vec<u8>,
    /// Workspace: activations of the last face solve / the result (n).
    a: Vec<f64>,
    /// Workspace: `RᵀΔ` (n).
    u: Vec<f64>,
    /// Workspace: Newton direction Δ (f).
    dir: Vec<f64>,
    /// Workspace: free muscle indices (n).
    free: Vec<usize>,
    /// Workspace: Mᵀ and its Householder QR (n×f, first |F| rows used).
    mt: Vec<f64>,
    mt_head: Vec<f64>,
    mt_beta: Vec<f64>,
    /// Workspace: the stacked least-squares matrix [R̂ᵀ; √ρ E] (2f×f).
    stacked: Vec<f64>,
    stacked_head: Vec<f64>,
    stacked_beta: Vec<f64>,
    /// Workspace: right-hand side (2f), torques left to the free muscles
    /// (f), z (f), the face's multipliers (f), Q z (n).
    rhs: Vec<f64>,
    tau_face: Vec<f64>,
    z: Vec<f64>,
    y_face: Vec<f64>,
    qz: Vec<f64>,
    /// Workspace: line-search breakpoints (t, change of slope), ≤ 2n.
    events: Vec<(f64, f64)>,
}

impl ActiveSetSolver {
    /// Allocates every buffer for `model`; `solve` allocates nothing after.
    pub fn new(model: &MuscleModel, settings: ActiveSetSettings) -> Self {
        let (f, n) = (model.coordinates(), model.muscles());
        Self {
            half_inv_weights: model.weights().iter().map(|o| 0.5 / o).collect(),
            model: model.clone(),
            settings,
            y: vec![0.0; f],
            y_hard: vec![0.0; f],
            has_hard: false,
            y_reserve: vec![0.0; f],
            has_reserve: false,
            s: vec![0.0; n],
            class: vec![FREE; n],
            a: vec![0.0; n],
            u: vec![0.0; n],
            dir: vec![0.0; f],
            free: Vec::with_capacity(n),
            mt: vec![0.0; n * f],
            mt_head: vec![0.0; f],
            mt_beta: vec![0.0; f],
            stacked: vec![0.0; 2 * f * f],
            stacked_head: vec![0.0; f],
            stacked_beta: vec![0.0; f],
            rhs: vec![0.0; 2 * f],
            tau_face: vec![0.0; f],
            z: vec![0.0; f],
            y_face: vec![0.0; f],
            qz: vec![0.0; n],
            events: Vec::with_capacity(2 * n),
        }
    }

    pub fn model(&self) -> &MuscleModel {
        &self.model
    }

    pub fn settings(&self) -> &ActiveSetSettings {
        &self.settings
    }

    /// Forgets the previous steps: the next solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.has_hard = false;
        self.has_reserve = false;
    }

    /// Solves stage 2 for one step into `out` (from
    /// [`MuscleSolution::new`] with this model's sizes).
    ///
    /// - `torque_per_activation`: R = JᵀBC, f×n row-major, N·m per unit
    ///   activation;
    /// - `torques`: τm from stage 1 (f), N·m.
    ///
    /// Returns `out.status`. Allocates nothing.
    pub fn solve(
        &mut self,
        torque_per_activation: &[f64],
        torques: &[f64],
        out: &mut MuscleSolution,
    ) -> MuscleStatus {
        let model = &self.model;
        model.check_step(torque_per_activation, torques);
        assert_eq!(
            out.activations.len(),
            model.muscles(),
            "solution sized for another model"
        );
        assert_eq!(
            out.reserves.len(),
            model.coordinates(),
            "solution sized for another model"
        );
        let r = torque_per_activation;
        let scale = model.torque_scale(r, torques);
        let mut iterations = 0u32;
        let finite = r.iter().chain(torques).all(|v| v.is_finite());
        let status = if !finite || !scale.is_finite() {
            self.a.fill(0.0);
            MuscleStatus::NumericalFailure
        } else {
            self.solve_phases(r, torques, scale.max(f64::MIN_POSITIVE), &mut iterations)
        };

        let reserve = status == MuscleStatus::InfeasibleWithReserves;
        let inv_w = if reserve {
            0.5 / self.model.reserve_weight()
        } else {
            0.0
        };
        out.status = status;
        out.iterations = iterations;
        out.torque_multipliers.copy_from_slice(&self.y);
        for (ri, yi) in out.reserves.iter_mut().zip(&self.y) {
            *ri = inv_w * yi;
        }
        for j in 0..self.a.len() {
            let a = self.a[j];
            out.activations[j] = a;
            out.bound_multipliers[j] = if a <= 0.0 || a >= 1.0 {
                self.s[j] - 2.0 * self.model.weights()[j] * a
            } else {
                0.0
            };
        }
        match status {
            MuscleStatus::Solved => {
                self.y_hard.copy_from_slice(&self.y);
                self.has_hard = true;
                self.has_reserve = false;
            }
            MuscleStatus::InfeasibleWithReserves => {
                self.y_reserve.copy_from_slice(&self.y);
                self.has_reserve = true;
            }
            MuscleStatus::IterationLimit => {}
            MuscleStatus::NumericalFailure => self.reset_warm_start(),
        }
        out.finish(&self.model, r, torques);
        out.status
    }

    /// Hard phase, then (if certified infeasible) reserve phase; leaves the
    /// final multipliers in `y`, `s = Rᵀy` and the activations in `a`.
    fn solve_phases(
        &mut self,
        r: &[f64],
        tau: &[f64],
        scale: f64,
        iterations: &mut u32,
    ) -> MuscleStatus {
        let warm = self.settings.warm_start;
        let inv_w = 0.5 / self.model.reserve_weight();

        // The last step needed reserves: if its multipliers still certify
        // infeasibility, skip the hard phase.
        if warm && self.has_reserve {
            self.y.copy_from_slice(&self.y_reserve);
            self.classify(r);
            if self.certifies(tau, scale) {
                return self.reserve_phase(r, tau, scale, inv_w, iterations);
            }
        }
        if warm && self.has_hard {
            self.y.copy_from_slice(&self.y_hard);
            self.classify(r);
        } else {
            // cold: the minimum-norm solution, every muscle free
            self.y.fill(0.0);
            self.s.fill(0.0);
            self.a.fill(0.0);
            self.class.fill(FREE);
        }
        match self.phase(r, tau, scale, 0.0, iterations) {
            Phase::Converged => MuscleStatus::Solved,
            Phase::Infeasible => {
                if warm && self.has_reserve {
                    self.y.copy_from_slice(&self.y_reserve);
                }
                self.classify(r);
                self.reserve_phase(r, tau, scale, inv_w, iterations)
            }
            Phase::IterationLimit => MuscleStatus::IterationLimit,
            Phase::NumericalFailure => MuscleStatus::NumericalFailure,
        }
    }

    fn reserve_phase(
        &mut self,
        r: &[f64],
        tau: &[f64],
        scale: f64,
        inv_w: f64,
        iterations: &mut u32,
    ) -> MuscleStatus {
        match self.phase(r, tau, scale, inv_w, iterations) {
            Phase::Converged => MuscleStatus::InfeasibleWithReserves,
            // the reserve problem is always feasible
            Phase::Infeasible | Phase::NumericalFailure => MuscleStatus::NumericalFailure,
            Phase::IterationLimit => MuscleStatus::IterationLimit,
        }
    }

    /// At the current y: `s = Rᵀy`, the bound class of every muscle and
    /// `a = a(y)`.
    fn classify(&mut self, r: &[f64]) {
        let f = self.model.coordinates();
        let n = self.model.muscles();
        for j in 0..n {
            let s: f64 = (0..f).map(|i| r[i * n + j] * self.y[i]).sum();
            self.s[j] = s;
            let x = s * self.half_inv_weights[j];
            self.class[j] = if x <= 0.0 {
                LOWER
            } else if x >= 1.0 {
                UPPER
            } else {
                FREE
            };
            self.a[j] = x.clamp(0.0, 1.0);
        }
    }

    /// One phase of face solves and line searches on the dual; `inv_w` =
    /// 1/2w, 0 for the hard problem. Expects `s` and `class` for the
    /// starting y.
    fn phase(
        &mut self,
        r: &[f64],
        tau: &[f64],
        scale: f64,
        inv_w: f64,
        iterations: &mut u32,
    ) -> Phase {
        let hard = inv_w == 0.0;
        let f = self.model.coordinates();
        let n = self.model.muscles();
        let mut solves = 0u32;
        loop {
            if hard && self.certifies(tau, scale) {
                return Phase::Infeasible;
            }
            // a degenerate optimum (muscles exactly at a bound, no face
            // multiplier) shows as a vanishing gradient, not as a face
            if self.gradient_norm(r, tau, inv_w) <= 1e-13 * scale {
                return Phase::Converged;
            }
            if solves == self.settings.max_iterations {
                return Phase::IterationLimit;
            }
            solves += 1;
            *iterations += 1;
            if !self.face_solve(r, tau, inv_w, scale) {
                return Phase::NumericalFailure;
            }
            if self.face_is_optimal(r) {
                return Phase::Converged;
            }
            for i in 0..f {
                self.dir[i] = self.y_face[i] - self.y[i];
            }
            for j in 0..n {
                self.u[j] = (0..f).map(|i| r[i * n + j] * self.dir[i]).sum();
            }
            let t = match self.line_search(r, tau, inv_w, scale) {
                None if hard => return Phase::Infeasible,
                None => return Phase::NumericalFailure,
                // no ascent left along Δ at rounding level: stalled
                Some(t) if t <= 0.0 => return Phase::IterationLimit,
                Some(t) => t,
            };
            for (y, d) in self.y.iter_mut().zip(&self.dir) {
                *y += t * d;
            }
            if !self.y.iter().all(|v| v.is_finite()) {
                return Phase::NumericalFailure;
            }
            self.classify(r);
        }
    }

    /// `‖τ − R a(y) − inv_w y‖∞` at the current y.
    fn gradient_norm(&self, r: &[f64], tau: &[f64], inv_w: f64) -> f64 {
        let n = self.model.muscles();
        (0..self.model.coordinates())
            .map(|i| {
                let ra: f64 = r[i * n..(i + 1) * n]
                    .iter()
                    .zip(&self.a)
                    .map(|(r, a)| r * a)
                    .sum();
                (tau[i] - ra - inv_w * self.y[i]).abs()
            })
            .fold(0.0f64, f64::max)
    }

    /// Whether the current y (with `s = Rᵀy`) certifies infeasibility.
    fn certifies(&self, tau: &[f64], scale: f64) -> bool {
        let recession = dot(tau, &self.y) - self.s.iter().map(|s| s.max(0.0)).sum::<f64>();
        let size: f64 = self.y.iter().map(|v| v.abs()).sum();
        size > 0.0 && recession > self.settings.certificate_tolerance * scale * size
    }

    /// The optimum of the dual on the current face (bound classes fixed):
    /// multipliers `y_face` and free activations in `qz` (indexed like
    /// `free`). False if anything is not finite.
    fn face_solve(&mut self, r: &[f64], tau: &[f64], inv_w: f64, scale: f64) -> bool {
        let f = self.model.coordinates();
        let n = self.model.muscles();
        // torques left to the free muscles, and Mᵀ = (2O_F)^{-1/2} R_Fᵀ
        self.tau_face.copy_from_slice(tau);
        self.free.clear();
        for j in 0..n {
            match self.class[j] {
                UPPER => {
                    for i in 0..f {
                        self.tau_face[i] -= r[i * n + j];
                    }
                }
                FREE => {
                    let m = self.free.len();
                    let root = self.half_inv_weights[j].sqrt();
                    for i in 0..f {
                        self.mt[m * f + i] = root * r[i * n + j];
                    }
                    self.free.push(j);
                }
                _ => {}
            }
        }
        let rows = self.free.len();
        let p = householder_qr(&mut self.mt, rows, f, &mut self.mt_head, &mut self.mt_beta);
        // R̂ is p×f (upper trapezoidal) in the first p rows of mt; rows ≥ p are zero
        let diag_max = (0..p)
            .map(|k| self.mt[k * f + k].abs())
            .fold(0.0f64, f64::max);
        let diag_min = (0..p)
            .map(|k| self.mt[k * f + k].abs())
            .fold(f64::INFINITY, f64::min);
        let rhat =
            |mt: &[f64], k: usize, c: usize| if k < p && c >= k { mt[k * f + c] } else { 0.0 };

        let rho = if inv_w > 0.0 {
            inv_w
        } else if p == f && diag_min > 1e-9 * diag_max {
            0.0
        } else {
            // the free muscles do not span the coordinates: a small shift
            // makes the step a finite ascent direction
            let floor = (1e-9 * diag_max).max(1e-12 * scale);
            floor * floor
        };

        if rho == 0.0 {
            // R̂ᵀ z = τ', then R̂ y = z
            for i in 0..f {
                let mut v = self.tau_face[i];
                for k in 0..i {
                    v -= rhat(&self.mt, k, i) * self.z[k];
                }
                self.z[i] = v / self.mt[i * f + i];
            }
            for k in (0..f).rev() {
                let mut v = self.z[k];
                for c in k + 1..f {
                    v -= self.mt[k * f + c] * self.y_face[c];
                }
                self.y_face[k] = v / self.mt[k * f + k];
            }
        } else if inv_w == 0.0 {
            // shifted hard step: (R̂ᵀR̂ + ρE) y = τ' through the QR
            // [R̂; √ρ E] = Q_s R_s (so R̂ᵀR̂ + ρE = R_sᵀR_s), then z = R̂ y
            let root = rho.sqrt();
            for k in 0..f {
                for c in 0..f {
                    self.stacked[k * f + c] = rhat(&self.mt, k, c);
                    self.stacked[(f + k) * f + c] = if k == c { root } else { 0.0 };
                }
            }
            householder_qr(
                &mut self.stacked,
                2 * f,
                f,
                &mut self.stacked_head,
                &mut self.stacked_beta,
            );
            for i in 0..f {
                let mut v = self.tau_face[i];
                for k in 0..i {
                    v -= self.stacked[k * f + i] * self.rhs[k];
                }
                self.rhs[i] = v / self.stacked[i * f + i];
            }
            for k in (0..f).rev() {
                let mut v = self.rhs[k];
                for c in k + 1..f {
                    v -= self.stacked[k * f + c] * self.y_face[c];
                }
                self.y_face[k] = v / self.stacked[k * f + k];
            }
            for k in 0..f {
                self.z[k] = (k..f).map(|c| rhat(&self.mt, k, c) * self.y_face[c]).sum();
            }
        } else {
            // min |R̂ᵀ z − τ'|² + ρ |z|² through the QR of [R̂ᵀ; √ρ E]
            let root = rho.sqrt();
            for i in 0..f {
                for k in 0..f {
                    self.stacked[i * f + k] = rhat(&self.mt, k, i);
                    self.stacked[(f + i) * f + k] = if i == k { root } else { 0.0 };
                }
                self.rhs[i] = self.tau_face[i];
                self.rhs[f + i] = 0.0;
            }
            householder_qr(
                &mut self.stacked,
                2 * f,
                f,
                &mut self.stacked_head,
                &mut self.stacked_beta,
            );
            apply_qt(
                &self.stacked,
                2 * f,
                f,
                f,
                &self.stacked_head,
                &self.stacked_beta,
                &mut self.rhs,
            );
            for k in (0..f).rev() {
                let mut v = self.rhs[k];
                for c in k + 1..f {
                    v -= self.stacked[k * f + c] * self.z[c];
                }
                self.z[k] = v / self.stacked[k * f + k];
            }
            // y = (τ' − R̂ᵀ z) / ρ: the reserve torque over ρ
            for i in 0..f {
                let mut v = self.tau_face[i];
                for k in 0..p.min(i + 1) {
                    v -= rhat(&self.mt, k, i) * self.z[k];
                }
                self.y_face[i] = v / rho;
            }
        }
        // a_F = (2O_F)^{-1/2} Q [z_0..z_{p−1}, 0, …]
        for m in 0..rows {
            self.qz[m] = if m < p { self.z[m] } else { 0.0 };
        }
        apply_q(
            &self.mt,
            rows,
            f,
            p,
            &self.mt_head,
            &self.mt_beta,
            &mut self.qz[..rows],
        );
        for (m, &j) in self.free.iter().enumerate() {
            self.qz[m] *= self.half_inv_weights[j].sqrt();
        }
        self.y_face.iter().all(|v| v.is_finite()) && self.qz[..rows].iter().all(|v| v.is_finite())
    }

    /// Whether the face solution is the optimum: free activations inside
    /// the bounds, muscles at a bound held there by their multiplier. If so
    /// it becomes the result (`y`, `s`, `a`).
    fn face_is_optimal(&mut self, r: &[f64]) -> bool {
        let f = self.model.coordinates();
        let n = self.model.muscles();
        let tol = self.settings.bound_tolerance;
        if self.qz[..self.free.len()]
            .iter()
            .any(|a| *a < -tol || *a > 1.0 + tol)
        {
            return false;
        }
        for j in 0..n {
            if self.class[j] == FREE {
                continue;
            }
            let (mut s, mut size) = (0.0, 0.0);
            for i in 0..f {
                let v = r[i * n + j] * self.y_face[i];
                s += v;
                size += v.abs();
            }
            let slack = tol / self.half_inv_weights[j] + 16.0 * f64::EPSILON * size;
            let held = if self.class[j] == LOWER {
                s <= slack
            } else {
                s >= 1.0 / self.half_inv_weights[j] - slack
            };
            if !held {
                return false;
            }
        }
        self.y.copy_from_slice(&self.y_face);
        for j in 0..n {
            self.s[j] = (0..f).map(|i| r[i * n + j] * self.y[i]).sum();
            self.a[j] = match self.class[j] {
                LOWER => 0.0,
                UPPER => 1.0,
                _ => 0.0,
            };
        }
        for (m, &j) in self.free.iter().enumerate() {
            self.a[j] = self.qz[m].clamp(0.0, 1.0);
        }
        true
    }

    /// Exact line search: the t > 0 maximising d(y + tΔ), the root of the
    /// piecewise-linear, non-increasing slope
    /// `φ'(t) = Δᵀ(τ − R a(t)) − inv_w Δᵀ(y + tΔ)`, `u = RᵀΔ`.
    /// `None` when φ grows without bound along Δ and Δ certifies
    /// infeasibility.
    fn line_search(&mut self, r: &[f64], tau: &[f64], inv_w: f64, scale: f64) -> Option<f64> {
        let (f, n) = (self.model.coordinates(), self.model.muscles());
        // φ'(0) = Δᵀ g(y), g = τ − R a(y) − inv_w y
        let mut slope = 0.0;
        for i in 0..f {
            let ra: f64 = r[i * n..(i + 1) * n]
                .iter()
                .zip(&self.a)
                .map(|(r, a)| r * a)
                .sum();
            slope += self.dir[i] * (tau[i] - ra - inv_w * self.y[i]);
        }
        let base = -inv_w * dot(&self.dir, &self.dir);
        let mut curvature = base;
        let mut free = 0usize;
        self.events.clear();
        for j in 0..n {
            let u = self.u[j];
            if u == 0.0 {
                continue;
            }
            let h = self.half_inv_weights[j];
            let (enter, leave) = {
                // a_j(t) = clamp((s_j + t u_j) h_j): free between these
                let t0 = -self.s[j] / u;
                let t1 = (1.0 / h - self.s[j]) / u;
                if u > 0.0 { (t0, t1) } else { (t1, t0) }
            };
            if leave <= 0.0 {
                continue;
            }
            let k = u * u * h;
            if enter <= 0.0 {
                curvature -= k;
                free += 1;
            } else {
                self.events.push((enter, -k));
            }
            self.events.push((leave, k));
        }
        if slope.is_nan() || slope <= 0.0 {
            // no ascent left along Δ (rounding)
            return Some(0.0);
        }
        self.events.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let mut t = 0.0;
        for &(tb, dk) in &self.events {
            if curvature < 0.0 {
                let root = t - slope / curvature;
                if root <= tb {
                    return Some(root);
                }
            }
            slope += curvature * (tb - t);
            t = tb;
            if dk < 0.0 {
                free += 1;
                curvature += dk;
            } else {
                free -= 1;
                // exact when nothing is free: no drift from the sums
                curvature = if free == 0 { base } else { curvature + dk };
            }
        }
        if curvature < 0.0 {
            return Some(t - slope / curvature);
        }
        // nothing free and no reserves beyond the last breakpoint: φ'
        // stays at φ'(∞) = Δᵀτ − Σ max(u_j, 0)
        let at_infinity = dot(&self.dir, tau) - self.u.iter().map(|u| u.max(0.0)).sum::<f64>();
        let size: f64 = self.dir.iter().map(|v| v.abs()).sum();
        if at_infinity > self.settings.certificate_tolerance * scale * size {
            None
        } else {
            Some(if t > 0.0 { t } else { 1.0 })
        }
    }
}

/// Householder QR of the `rows×cols` row-major matrix `a` in place: R in
/// the upper triangle of the first `p = min(rows, cols)` rows, reflector k
/// as `v = [head[k]; a[k+1.., k]]` with `H_k = E − beta[k] v vᵀ`. Returns p.
fn householder_qr(
    a: &mut [f64],
    rows: usize,
    cols: usize,
    head: &mut [f64],
    beta: &mut [f64],
) -> usize {
    let p = rows.min(cols);
    for k in 0..p {
        let norm = (k..rows)
            .map(|i| a[i * cols + k] * a[i * cols + k])
            .sum::<f64>()
            .sqrt();
        if norm == 0.0 {
            head[k] = 0.0;
            beta[k] = 0.0;
            continue;
        }
        let x0 = a[k * cols + k];
        let alpha = if x0 >= 0.0 { -norm } else { norm };
        let v0 = x0 - alpha;
        // vᵀv = v0² + Σ_{i>k} a_ik²  = 2 norm (norm + |x0|)
        let vv = v0 * v0
            + (k + 1..rows)
                .map(|i| a[i * cols + k] * a[i * cols + k])
                .sum::<f64>();
        let b = 2.0 / vv;
        for c in k + 1..cols {
            let mut w = v0 * a[k * cols + c];
            for i in k + 1..rows {
                w += a[i * cols + k] * a[i * cols + c];
            }
            w *= b;
            a[k * cols + c] -= w * v0;
            for i in k + 1..rows {
                a[i * cols + c] -= w * a[i * cols + k];
            }
        }
        head[k] = v0;
        beta[k] = b;
        a[k * cols + k] = alpha;
    }
    p
}

/// `x ← Q x` for the Q of [`householder_qr`] (`x` has `rows` entries).
fn apply_q(
    a: &[f64],
    rows: usize,
    cols: usize,
    p: usize,
    head: &[f64],
    beta: &[f64],
    x: &mut [f64],
) {
    for k in (0..p).rev() {
        reflect(a, rows, cols, k, head[k], beta[k], x);
    }
}

/// `x ← Qᵀ x` for the Q of [`householder_qr`].
fn apply_qt(
    a: &[f64],
    rows: usize,
    cols: usize,
    p: usize,
    head: &[f64],
    beta: &[f64],
    x: &mut [f64],
) {
    for k in 0..p {
        reflect(a, rows, cols, k, head[k], beta[k], x);
    }
}

fn reflect(a: &[f64], rows: usize, cols: usize, k: usize, v0: f64, b: f64, x: &mut [f64]) {
    if b == 0.0 {
        return;
    }
    let mut w = v0 * x[k];
    for i in k + 1..rows {
        w += a[i * cols + k] * x[i];
    }
    w *= b;
    x[k] -= w * v0;
    for i in k + 1..rows {
        x[i] -= w * a[i * cols + k];
    }
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}
