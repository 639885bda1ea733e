//! Natural cubic interpolating splines on a uniform grid, evaluated with
//! their first and second derivatives.
//!
//! Through samples `y_i` at `t_i = t₀ + i h` the spline is the C² piecewise
//! cubic with `S(t_i) = y_i` and `S'' = 0` at both ends (natural). On
//! `[t_i, t_{i+1}]`, with `A = (t_{i+1} − t)/h`, `B = 1 − A` and the knot
//! second derivatives `m_i` from the tridiagonal system
//! `m_{i−1} + 4 m_i + m_{i+1} = 6 (y_{i+1} − 2 y_i + y_{i−1}) / h²`:
//!
//! ```text
//! S   = A y_i + B y_{i+1} + ((A³ − A) m_i + (B³ − B) m_{i+1}) h²/6
//! S'  = (y_{i+1} − y_i)/h − (3A² − 1) h m_i / 6 + (3B² − 1) h m_{i+1} / 6
//! S'' = A m_i + B m_{i+1}
//! ```
//!
//! Guarantees: `S'` and `S''` are the exact derivatives of `S`, so
//! positions, velocities and accelerations taken from one spline are
//! consistent; evaluation is O(1) and allocates nothing; outside the grid
//! the spline is held at its end value (no extrapolation).

/// A natural cubic spline through uniformly spaced samples.
#[derive(Clone, Debug, PartialEq)]
pub struct UniformSpline {
    start: f64,
    step: f64,
    values: Vec<f64>,
    second: Vec<f64>,
}

impl UniformSpline {
    /// The spline through `values[i]` at `start + i · step`. Needs
    /// `step > 0` and at least two values (with two it is a straight line).
    ///
    /// # Panics
    /// If `step` is not positive or fewer than two values are given.
    pub fn new(start: f64, step: f64, values: Vec<f64>) -> UniformSpline {
        assert!(
            step > 0.0 && values.len() >= 2,
            "a spline needs a positive step and two values"
        );
        let n = values.len();
        let mut second = vec![0.0; n];
        if n > 2 {
            // Thomas algorithm on the interior unknowns m_1 … m_{n−2}
            // (diagonal 4, off-diagonals 1, m_0 = m_{n−1} = 0).
            let m = n - 2;
            let mut c = vec![0.0; m];
            let mut d = vec![0.0; m];
            let scale = 6.0 / (step * step);
            for k in 0..m {
                let i = k + 1;
                let rhs = scale * (values[i + 1] - 2.0 * values[i] + values[i - 1]);
                let (c_prev, d_prev) = if k == 0 {
                    (0.0, 0.0)
                } else {
                    (c[k - 1], d[k - 1])
                };
                let pivot = 4.0 - c_prev;
                c[k] = 1.0 / pivot;
                d[k] = (rhs - d_prev) / pivot;
            }
            second[m] = d[m - 1];
            for k in (0..m - 1).rev() {
                second[k + 1] = d[k] - c[k] * second[k + 2];
            }
        }
        UniformSpline {
            start,
            step,
            values,
            second,
        }
    }

    /// Time of the first knot.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Time of the last knot.
    pub fn end(&self) -> f64 {
        self.start + (self.values.len() - 1) as f64 * self.step
    }

    /// Bytes the spline holds on the heap: a value and a second derivative
    /// per knot.
    pub fn heap_bytes(&self) -> usize {
        (self.values.capacity() + self.second.capacity()) * size_of::<f64>()
    }

    /// `(S(t), S'(t), S''(t))`; `t` outside the knots is clamped to them.
    pub fn evaluate(&self, t: f64) -> (f64, f64, f64) {
        let n = self.values.len();
        let x = ((t - self.start) / self.step).clamp(0.0, (n - 1) as f64);
        // NaN-safe: a NaN `t` lands on the first interval.
        let i = if x >= 0.0 {
            (x.floor() as usize).min(n - 2)
        } else {
            0
        };
        let b = if x >= 0.0 { x - i as f64 } else { 0.0 };
        let a = 1.0 - b;
        let h = self.step;
        let (y0, y1) = (self.values[i], self.values[i + 1]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        let value = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let slope =
            (y1 - y0) / h - (3.0 * a * a - 1.0) * h * m0 / 6.0 + (3.0 * b * b - 1.0) * h * m1 / 6.0;
        let curvature = a * m0 + b * m1;
        (value, slope, curvature)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_straight_line_exactly() {
        let s = UniformSpline::new(
            1.0,
            0.5,
            (0..9).map(|i| 2.0 + 3.0 * (1.0 + 0.5 * i as f64)).collect(),
        );
        for t in [1.0, 1.3, 2.75, 5.0] {
            let (v, d, dd) = s.evaluate(t);
            assert!((v - (2.0 + 3.0 * t)).abs() < 1e-12);
            assert!((d - 3.0).abs() < 1e-12);
            assert!(dd.abs() < 1e-12);
        }
    }

    /// Three knots by hand: y = (0, 1, 0), h = 1 gives m_1 = 6·(−2)/4 = −3.
    #[test]
    fn three_knots_by_hand() {
        let s = UniformSpline::new(0.0, 1.0, vec![0.0, 1.0, 0.0]);
        assert_eq!(s.second, vec![0.0, -3.0, 0.0]);
        // At t = 0.5: A = B = 0.5, S = 0.5 + (−0.375·(−3))/6 = 0.6875.
        let (v, d, dd) = s.evaluate(0.5);
        assert!((v - 0.6875).abs() < 1e-15);
        // S' = 1 − 0 + (3/4 − 1)(−3)/6 = 1.125; S'' = −1.5.
        assert!((d - 1.125).abs() < 1e-15);
        assert!((dd + 1.5).abs() < 1e-15);
        // Held at the ends.
        assert_eq!(s.evaluate(-1.0).0, 0.0);
        assert_eq!(s.evaluate(9.0).0, 0.0);
    }

    /// The derivatives are those of the curve itself (central differences
    /// of S against S', of S' against S'').
    #[test]
    fn derivatives_are_consistent() {
        let s = UniformSpline::new(
            0.0,
            0.1,
            (0..30)
                .map(|i| (0.37 * i as f64).sin() + 0.01 * (i * i) as f64)
                .collect(),
        );
        let e = 1e-6;
        for t in [0.33, 1.07, 2.51] {
            let (_, d, dd) = s.evaluate(t);
            let fd = (s.evaluate(t + e).0 - s.evaluate(t - e).0) / (2.0 * e);
            let fdd = (s.evaluate(t + e).1 - s.evaluate(t - e).1) / (2.0 * e);
            assert!((fd - d).abs() < 1e-7, "{fd} vs {d}");
            assert!((fdd - dd).abs() < 1e-6, "{fdd} vs {dd}");
        }
    }
}
