//! Tiny deterministic pseudo-random generator (SplitMix64): the one behind
//! every random test case and bench of the workspace.
//!
//! The test suite must be reproducible from a seed alone and must not depend
//! on the `rand` crate's stream stability across versions, so the generator
//! lives here: SplitMix64 (Steele, Lea & Flood 2014) is a few lines, passes
//! BigCrush for this use, and any 64-bit seed (including 0) is a valid state.
//! (The simulated rigs' sensor noise, needed at run time, has its own in
//! `hilc_runtime::rig::sim::rng`; this crate is what every crate can take as
//! a dev-dependency, the runtime is not.)

use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector4};
use std::f64::consts::PI;

/// SplitMix64 generator: state `s ← s + 0x9E3779B97F4A7C15`, output a
/// bijective mix of `s`. Period 2⁶⁴.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator whose whole stream is determined by `seed`.
    pub fn new(seed: u64) -> Self {
        Rng { state: seed }
    }

    /// Next raw 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = self.state;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^ (x >> 31)
    }

    /// Uniform `f64` in [0, 1), using the top 53 bits so every value is an
    /// exact multiple of 2⁻⁵³.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform `f64` in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }

    /// Uniform integer in [0, n). Panics if `n == 0`.
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0, "Rng::below(0)");
        // Multiply-shift (Lemire) keeps the bias below 2⁻⁶⁴·n, irrelevant here.
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform integer in [lo, hi] (inclusive). Panics if `lo > hi`.
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        assert!(lo <= hi, "Rng::range({lo}, {hi})");
        lo + self.below(hi - lo + 1)
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// A uniformly chosen element of a non-empty slice.
    pub fn choose<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// Standard normal deviate (Box–Muller); used for isotropic directions.
    pub fn normal(&mut self) -> f64 {
        // 1 − u lies in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }

    /// Vector with each component uniform in [a, b).
    pub fn vector(&mut self, a: f64, b: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(a, b), self.uniform(a, b), self.uniform(a, b))
    }

    /// Uniformly distributed direction on the unit sphere (|v| = 1).
    pub fn unit_vector(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.normal(), self.normal(), self.normal());
            let n = v.norm();
            // Reject the (practically impossible) near-zero draw so the
            // normalisation is well conditioned.
            if n > 1e-6 {
                return v / n;
            }
        }
    }

    /// Three angles each uniform in [−π, π) \[rad\], e.g. body-fixed XYZ angles.
    pub fn angles(&mut self) -> Vector3<f64> {
        self.vector(-PI, PI)
    }

    /// Rotation matrix uniformly distributed on SO(3) (Haar measure), from a
    /// normalised 4-D Gaussian quaternion.
    pub fn rotation(&mut self) -> Matrix3<f64> {
        loop {
            let v = Vector4::new(self.normal(), self.normal(), self.normal(), self.normal());
            let n = v.norm();
            if n > 1e-6 {
                let q = nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]);
                return UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .into_inner();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_in_range() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        for _ in 0..1000 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        let mut r = Rng::new(7);
        for _ in 0..10_000 {
            let x = r.uniform(-2.0, 3.0);
            assert!((-2.0..3.0).contains(&x));
            let k = r.range(1, 6);
            assert!((1..=6).contains(&k));
            let u = r.unit_vector();
            assert!((u.norm() - 1.0).abs() < 1e-12);
        }
        let rot = r.rotation();
        assert!((rot.transpose() * rot - Matrix3::identity()).norm() < 1e-12);
        assert!((rot.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn uniform_mean_is_plausible() {
        let mut r = Rng::new(1);
        let n = 100_000;
        let mean = (0..n).map(|_| r.unit()).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    }
}
