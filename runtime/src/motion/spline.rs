//! A measured coordinate's spline: the natural cubic spline of
//! [`hilc_compiler::spline`] on the uniform knots of a motion file,
//! evaluated with its first and second derivatives in one lookup.
//!
//! Guarantees (those of the compiler's spline): the spline interpolates the
//! samples and is C² with `S'' = 0` at both ends; `S'` and `S''` are the
//! exact derivatives of `S`, so positions, velocities and accelerations
//! taken from one spline are consistent; evaluation is O(1) and allocates
//! nothing; outside the grid the spline is held at its end (no
//! extrapolation).

use hilc_compiler::spline::Spline;

/// A natural cubic spline through uniformly spaced samples.
#[derive(Clone, Debug, PartialEq)]
pub struct UniformSpline(Spline);

impl UniformSpline {
    /// The spline through `values[i]` at `start + i · step`. Needs
    /// `step > 0` and at least two finite values (with two it is a straight
    /// line).
    ///
    /// # Panics
    /// If `step` is not positive or fewer than two values are given, or a
    /// value is not finite.
    pub fn new(start: f64, step: f64, values: Vec<f64>) -> UniformSpline {
        match Spline::uniform(start, step, values) {
            Ok(s) => UniformSpline(s),
            Err(e) => panic!("a motion spline needs a positive step and two finite values: {e}"),
        }
    }

    /// Bytes the spline holds on the heap: a value and a second derivative
    /// per knot.
    pub fn heap_bytes(&self) -> usize {
        self.0.heap_bytes()
    }

    /// `(S(t), S'(t), S''(t))`; `t` outside the knots is clamped to them.
    pub fn evaluate(&self, t: f64) -> (f64, f64, f64) {
        let (first, last) = self.0.span();
        self.0.value_slope_curvature(t.clamp(first, last))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three knots by hand: y = (0, 1, 0), h = 1 gives m_1 = 6·(−2)/4 = −3.
    /// At t = 0.5: A = B = 0.5, S = 0.5 + (−0.375·(−3))/6 = 0.6875,
    /// S' = 1 − 0 + (3/4 − 1)(−3)/6 = 1.125, S'' = −1.5.
    #[test]
    fn three_knots_by_hand_and_held_at_the_ends() {
        let s = UniformSpline::new(0.0, 1.0, vec![0.0, 1.0, 0.0]);
        let (v, d, dd) = s.evaluate(0.5);
        assert!((v - 0.6875).abs() < 1e-15);
        assert!((d - 1.125).abs() < 1e-15);
        assert!((dd + 1.5).abs() < 1e-15);
        assert_eq!(s.evaluate(-1.0), s.evaluate(0.0));
        assert_eq!(s.evaluate(9.0), s.evaluate(2.0));
        assert_eq!(s.heap_bytes(), 2 * 3 * 8);
    }
}
