//! Penalty contact and the force-controlled step of the implant sims.
//!
//! **Penalty.** A contact of penetration δ (m) and stiffness k (N/m) pushes
//! with k·φ(δ), where φ is the C¹ ramp of transition width w:
//! φ = 0 (δ ≤ 0), δ²/(2w) (0 < δ < w), δ − w/2 (δ ≥ w). The force and its
//! slope are continuous, so the force-controlled step below never sees a
//! kink.
//!
//! **Force control against the compliant support.** One implant part sits
//! on the robot, the other on the support (springs K_s per coordinate,
//! quasi-static). Let Q(z̄) be the generalised force the contact exerts on
//! the child part along the measured coordinates z̄ and K = −∂Q/∂z̄. The
//! support holds the child at s = Q/K_s; the robot moves its part at the
//! admittance rate ṗ = (f − Q)/(K_s τ_f) (f = f^r, the set-point); with
//! z̄ = s − p that is
//!
//!   (K_s + K) ż̄ = −(f − Q)/τ_f,
//!
//! so the contact force obeys Q̇ = K (K_s + K)⁻¹ (f − Q)/τ_f: it builds up
//! towards the set-point with the time constant τ_f (1 + K_s/K) ≈ τ_f for a
//! stiff contact, and where nothing resists (K = 0, the head out of the cup)
//! the parts drift apart along the load at |f|/(K_s τ_f), capped by the
//! robot's speed limit. One sub-step of length h is
//!
//!   Δz̄ = α (K_s + K_sym)⁻¹ (Q(z̄) − f),  α = 1 − e^{−h/τ_f},
//!
//! with K by forward differences and symmetrised. Ideal force control
//! (τ_f = 0) takes α = 1 and K_s scaled down by 10⁻³: a Levenberg-
//! regularised Newton step towards the quasi-static equilibrium Q(z̄) = f,
//! which converges within the sub-steps of one cycle even along the soft
//! directions (a head sliding in its socket). Where K_s + K_sym is not positive definite (the contact
//! softening as a head passes the rim), a diagonal shift makes it so: the
//! step stays a descent direction and never blows up.

/// The C¹ penalty ramp φ(δ) of transition width `w` (m); see the module docs.
pub fn penalty(delta: f64, w: f64) -> f64 {
    if delta <= 0.0 {
        0.0
    } else if delta < w {
        delta * delta / (2.0 * w)
    } else {
        delta - 0.5 * w
    }
}

/// One force-controlled sub-step of the `N` measured coordinates `z`
/// (see the module docs): `f` the set-points, `support` K_s per coordinate,
/// `max_step` the largest |Δz_i|, `fd` the finite-difference steps, `alpha`
/// the gain, `q` the contact's generalised force Q(z). Returns Q(z) − f
/// before the step. Allocates nothing; a non-finite Q leaves `z` unchanged.
#[allow(clippy::needless_range_loop)]
pub fn admittance_step<const N: usize>(
    z: &mut [f64; N],
    f: &[f64; N],
    support: &[f64; N],
    max_step: &[f64; N],
    fd: &[f64; N],
    alpha: f64,
    q: impl Fn(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    let q0 = q(z);
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = q0[i] - f[i];
    }
    if !r.iter().all(|v| v.is_finite()) {
        return r;
    }
    // K = −∂Q/∂z, column by column.
    let mut k = [[0.0; N]; N];
    for j in 0..N {
        let mut zj = *z;
        zj[j] += fd[j];
        let qj = q(&zj);
        for i in 0..N {
            k[i][j] = -(qj[i] - q0[i]) / fd[j];
        }
    }
    // S = D^{-1/2} (K_s + K_sym) D^{-1/2} with D = diag(K_s): unit diagonal
    // for no contact, dimensionless whatever the coordinates' units.
    let mut s = [[0.0; N]; N];
    let mut d = [0.0; N];
    for i in 0..N {
        d[i] = support[i].sqrt();
    }
    for i in 0..N {
        for j in 0..N {
            let sym = 0.5 * (k[i][j] + k[j][i]);
            s[i][j] = sym / (d[i] * d[j]) + if i == j { 1.0 } else { 0.0 };
        }
    }
    let mut b = [0.0; N];
    for i in 0..N {
        b[i] = r[i] / d[i];
    }
    let (mut s_try, mut b_try) = (s, b);
    if solve_spd(&mut s_try, &mut b_try) {
        b = b_try;
    } else {
        // Gershgorin: this shift makes S strictly diagonally dominant.
        let mut shift: f64 = 0.0;
        for i in 0..N {
            let off: f64 = (0..N).filter(|&j| j != i).map(|j| s[i][j].abs()).sum();
            shift = shift.max(off - s[i][i]);
        }
        for (i, row) in s.iter_mut().enumerate() {
            row[i] += shift + 1.0;
        }
        if !solve_spd(&mut s, &mut b) {
            return r;
        }
    }
    for i in 0..N {
        let step = (alpha * b[i] / d[i]).clamp(-max_step[i], max_step[i]);
        if step.is_finite() {
            z[i] += step;
        }
    }
    r
}

/// Solves S x = b in place (x into `b`) by Cholesky; false if S is not
/// numerically positive definite (then `b` is unspecified).
#[allow(clippy::needless_range_loop)] // index loops read as the textbook algorithm
fn solve_spd<const N: usize>(s: &mut [[f64; N]; N], b: &mut [f64; N]) -> bool {
    for j in 0..N {
        let mut dj = s[j][j];
        for k in 0..j {
            dj -= s[j][k] * s[j][k];
        }
        if dj.is_nan() || dj <= 1e-12 || dj.is_infinite() {
            return false;
        }
        let dj = dj.sqrt();
        s[j][j] = dj;
        for i in j + 1..N {
            let mut v = s[i][j];
            for k in 0..j {
                v -= s[i][k] * s[j][k];
            }
            s[i][j] = v / dj;
        }
    }
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= s[i][k] * b[k];
        }
        b[i] = v / s[i][i];
    }
    for i in (0..N).rev() {
        let mut v = b[i];
        for k in i + 1..N {
            v -= s[k][i] * b[k];
        }
        b[i] = v / s[i][i];
    }
    b.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penalty_is_c1() {
        let w = 1e-5;
        let eps = 1e-12;
        assert_eq!(penalty(-1.0, w), 0.0);
        assert!((penalty(w - eps, w) - penalty(w + eps, w)).abs() < 1e-11);
        let slope = |x: f64| (penalty(x + 1e-13, w) - penalty(x - 1e-13, w)) / 2e-13;
        assert!((slope(w) - 1.0).abs() < 1e-3);
        assert!(slope(1e-14).abs() < 1e-3);
        assert_eq!(penalty(1.0, w), 1.0 - 0.5 * w);
    }

    #[test]
    fn linear_spring_force_builds_with_tau_times_series_factor() {
        // Q = −k z; the force Q relaxes to f with τ = τ_f (1 + K_s/k).
        let (k, ks, tau_f, h): (f64, f64, f64, f64) = (2e6, 5e5, 0.02, 1e-4);
        let alpha = -(-h / tau_f).exp_m1();
        let mut z = [0.0];
        let f = [1000.0];
        let tau = tau_f * (1.0 + ks / k);
        let mut t = 0.0;
        let mut t63 = None;
        while t < 0.5 {
            admittance_step(&mut z, &f, &[ks], &[1.0], &[1e-9], alpha, |z| [-k * z[0]]);
            t += h;
            if t63.is_none() && -k * z[0] >= 1000.0 * (1.0 - (-1.0f64).exp()) {
                t63 = Some(t);
            }
        }
        let t63 = t63.unwrap();
        assert!((t63 - tau).abs() < 0.03 * tau, "t63 {t63} τ {tau}");
        assert!((-k * z[0] - 1000.0).abs() < 1e-3);
    }

    #[test]
    fn ideal_step_converges_and_free_drift_is_capped() {
        let k = 6e7;
        let mut z = [0.0, 0.0];
        let q = |z: &[f64; 2]| [-k * z[0], -2.0 * k * z[1]];
        for _ in 0..8 {
            admittance_step(
                &mut z,
                &[3000.0, -100.0],
                &[5e5, 5e5],
                &[1.0, 1.0],
                &[1e-9, 1e-9],
                1.0,
                q,
            );
        }
        assert!((z[0] + 3000.0 / k).abs() < 1e-15, "{}", z[0]);
        assert!((z[1] - 100.0 / (2.0 * k)).abs() < 1e-15);
        // Nothing resists: the coordinate moves along −f at the capped rate.
        let mut z = [0.0];
        let r = admittance_step(&mut z, &[1000.0], &[5e5], &[1e-4], &[1e-9], 1.0, |_| [0.0]);
        assert_eq!(r, [-1000.0]);
        assert_eq!(z, [-1e-4]);
    }

    #[test]
    fn negative_stiffness_is_regularised() {
        let mut z = [0.0, 0.0];
        // K = −∂Q/∂z = [[-1e7, 0], [0, 0]]: softening, not positive definite.
        let q = |z: &[f64; 2]| [1e7 * z[0] + 5.0, 0.0];
        admittance_step(
            &mut z,
            &[0.0, 0.0],
            &[5e5, 5e5],
            &[1.0, 1.0],
            &[1e-9, 1e-9],
            1.0,
            q,
        );
        assert!(z.iter().all(|v| v.is_finite()));
        assert!(z[0] > 0.0, "moves along Q − f");
    }
}
