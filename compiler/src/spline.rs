//! Natural cubic splines through tabulated points (x_i, y_i).
//!
//! Guarantees: the spline interpolates every knot, is C² on [x_0, x_n] with
//! zero second derivative at both ends (the "natural" end conditions), and
//! outside the table continues as the straight line through the end point
//! with the end slope (value and first derivative continuous there, second
//! and third derivative 0). With two points it is exactly the straight line.
//! Evaluation never panics: NaN in gives NaN out, derivative orders above 3
//! give 0.

use std::fmt;

/// Why a table cannot be turned into a spline.
#[derive(Clone, Debug, PartialEq)]
pub enum SplineError {
    /// Fewer than two points.
    TooFewPoints { len: usize },
    /// `xs` and `ys` have different lengths.
    LengthMismatch { xs: usize, ys: usize },
    /// A coordinate is NaN or infinite.
    NonFinite { index: usize },
    /// `xs[index] <= xs[index − 1]`.
    NotIncreasing { index: usize },
}

impl fmt::Display for SplineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SplineError::TooFewPoints { len } => {
                write!(f, "a spline needs at least 2 points, got {len}")
            }
            SplineError::LengthMismatch { xs, ys } => {
                write!(
                    f,
                    "a spline needs as many y values as x values ({xs} x, {ys} y)"
                )
            }
            SplineError::NonFinite { index } => {
                write!(f, "spline point {index} is not finite")
            }
            SplineError::NotIncreasing { index } => write!(
                f,
                "spline x values must be strictly increasing (x[{index}] <= x[{}])",
                index - 1
            ),
        }
    }
}

impl std::error::Error for SplineError {}

/// A natural cubic spline. On segment i (x_i ≤ x ≤ x_{i+1}, t = x − x_i)
/// it is `y = c0 + c1 t + c2 t² + c3 t³` with the coefficients in
/// `coeffs[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Spline {
    xs: Vec<f64>,
    coeffs: Vec<[f64; 4]>,
    /// Value and slope at the right end, for extrapolation.
    y_end: f64,
    slope_end: f64,
}

impl Spline {
    /// Builds the natural cubic spline through `(xs[i], ys[i])`.
    ///
    /// The second derivatives M_i at the knots solve the tridiagonal system
    /// `h_{i−1} M_{i−1} + 2 (h_{i−1} + h_i) M_i + h_i M_{i+1} =
    /// 6 ((y_{i+1} − y_i)/h_i − (y_i − y_{i−1})/h_{i−1})` with M_0 = M_n = 0,
    /// solved by the Thomas algorithm (the matrix is strictly diagonally
    /// dominant, so no pivoting is needed).
    pub fn natural(xs: &[f64], ys: &[f64]) -> Result<Spline, SplineError> {
        if xs.len() != ys.len() {
            return Err(SplineError::LengthMismatch {
                xs: xs.len(),
                ys: ys.len(),
            });
        }
        if xs.len() < 2 {
            return Err(SplineError::TooFewPoints { len: xs.len() });
        }
        for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
            if !x.is_finite() || !y.is_finite() {
                return Err(SplineError::NonFinite { index: i });
            }
            if i > 0 && *x <= xs[i - 1] {
                return Err(SplineError::NotIncreasing { index: i });
            }
        }
        let n = xs.len() - 1; // number of segments
        let h: Vec<f64> = (0..n).map(|i| xs[i + 1] - xs[i]).collect();
        let slope: Vec<f64> = (0..n).map(|i| (ys[i + 1] - ys[i]) / h[i]).collect();

        // Interior unknowns M_1 … M_{n−1}; forward elimination then back
        // substitution.
        let mut m = vec![0.0; n + 1];
        if n >= 2 {
            let k = n - 1;
            let mut diag = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            for j in 0..k {
                let i = j + 1;
                diag[j] = 2.0 * (h[i - 1] + h[i]);
                rhs[j] = 6.0 * (slope[i] - slope[i - 1]);
            }
            for j in 1..k {
                // Sub-diagonal of row j is h[j], super-diagonal of row j−1 is h[j].
                let w = h[j] / diag[j - 1];
                diag[j] -= w * h[j];
                rhs[j] -= w * rhs[j - 1];
            }
            m[k] = rhs[k - 1] / diag[k - 1];
            for j in (0..k - 1).rev() {
                m[j + 1] = (rhs[j] - h[j + 1] * m[j + 2]) / diag[j];
            }
        }

        let coeffs: Vec<[f64; 4]> = (0..n)
            .map(|i| {
                let c1 = slope[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
                let c2 = m[i] / 2.0;
                let c3 = (m[i + 1] - m[i]) / (6.0 * h[i]);
                [ys[i], c1, c2, c3]
            })
            .collect();
        let last = coeffs[n - 1];
        let hl = h[n - 1];
        let slope_end = last[1] + hl * (2.0 * last[2] + 3.0 * last[3] * hl);
        Ok(Spline {
            xs: xs.to_vec(),
            coeffs,
            y_end: ys[n],
            slope_end,
        })
    }

    /// The knot abscissae.
    pub fn knots(&self) -> &[f64] {
        &self.xs
    }

    /// `d^deriv y / dx^deriv` at `x` for `deriv` in 0..=3; higher orders are
    /// 0. Outside [x_0, x_n] the spline is the tangent line at the nearest
    /// end.
    pub fn eval(&self, x: f64, deriv: u8) -> f64 {
        if deriv > 3 {
            return 0.0;
        }
        let x0 = self.xs[0];
        let xn = self.xs[self.xs.len() - 1];
        if x < x0 {
            let c = self.coeffs[0];
            return match deriv {
                0 => c[0] + c[1] * (x - x0),
                1 => c[1],
                _ => 0.0,
            };
        }
        if x > xn {
            return match deriv {
                0 => self.y_end + self.slope_end * (x - xn),
                1 => self.slope_end,
                _ => 0.0,
            };
        }
        // First knot strictly greater than x, minus one, clamped so that
        // x = x_n uses the last segment; a NaN x lands in segment 0 and
        // propagates NaN.
        let seg = self
            .xs
            .partition_point(|&k| k <= x)
            .saturating_sub(1)
            .min(self.coeffs.len() - 1);
        let c = self.coeffs[seg];
        let t = x - self.xs[seg];
        match deriv {
            0 => c[0] + t * (c[1] + t * (c[2] + t * c[3])),
            1 => c[1] + t * (2.0 * c[2] + t * 3.0 * c[3]),
            2 => 2.0 * c[2] + 6.0 * c[3] * t,
            _ => 6.0 * c[3],
        }
    }
}

/// C-ABI entry point used by JIT code: `spline.eval(x, deriv)`.
///
/// Returns NaN for a null pointer; derivative orders above 3 give 0.
///
/// # Safety
/// `spline` must be null or point to a live `Spline` for the duration of
/// the call (the JIT passes addresses into an `Arc<[Spline]>` that the
/// compiled program keeps alive).
pub unsafe extern "C" fn hilc_spline_eval(spline: *const Spline, x: f64, deriv: u32) -> f64 {
    // SAFETY: the caller guarantees `spline` is null or valid.
    match unsafe { spline.as_ref() } {
        Some(s) => s.eval(x, u8::try_from(deriv).unwrap_or(u8::MAX)),
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> (Vec<f64>, Vec<f64>) {
        let xs = vec![-1.0, 0.0, 0.5, 2.0, 3.5, 4.0];
        let ys = vec![0.3, -1.0, 2.0, 0.5, 1.5, -0.25];
        (xs, ys)
    }

    #[test]
    fn interpolates_the_knots() {
        let (xs, ys) = table();
        let s = Spline::natural(&xs, &ys).unwrap();
        for (x, y) in xs.iter().zip(&ys) {
            assert!((s.eval(*x, 0) - y).abs() < 1e-12, "at {x}");
        }
    }

    #[test]
    fn is_c2_at_interior_knots_and_natural_at_the_ends() {
        let (xs, ys) = table();
        let s = Spline::natural(&xs, &ys).unwrap();
        let eps = 1e-9;
        for &x in &xs[1..xs.len() - 1] {
            for d in 0..=2u8 {
                let l = s.eval(x - eps, d);
                let r = s.eval(x + eps, d);
                assert!((l - r).abs() < 1e-6, "deriv {d} jumps at {x}: {l} vs {r}");
            }
        }
        assert!(s.eval(xs[0], 2).abs() < 1e-12);
        assert!(s.eval(xs[xs.len() - 1], 2).abs() < 1e-12);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (xs, ys) = table();
        let s = Spline::natural(&xs, &ys).unwrap();
        let h = 1e-6;
        for &x in &[-0.7, -0.2, 0.3, 1.1, 2.9, 3.7] {
            for d in 0..3u8 {
                let fd = (s.eval(x + h, d) - s.eval(x - h, d)) / (2.0 * h);
                let an = s.eval(x, d + 1);
                assert!(
                    (fd - an).abs() < 1e-5 * (1.0 + an.abs()),
                    "d={d} x={x}: {fd} vs {an}"
                );
            }
        }
        assert_eq!(s.eval(1.0, 4), 0.0);
    }

    #[test]
    fn matches_a_hand_solved_three_point_spline() {
        // Knots (0,0), (1,1), (2,0): with M_0 = M_2 = 0 the single equation
        // is 4 M_1 = 6 (−1 − 1), so M_1 = −3 and on [0, 1]
        // y = t·(1 + 1/2) − t³/2.
        let s = Spline::natural(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        for &t in &[0.0, 0.25, 0.5, 0.9] {
            let exact = 1.5 * t - 0.5 * t * t * t;
            assert!((s.eval(t, 0) - exact).abs() < 1e-14);
        }
        assert!((s.eval(1.0, 2) + 3.0).abs() < 1e-14);
    }

    #[test]
    fn reproduces_a_straight_line() {
        let xs = [0.0, 0.7, 1.3, 2.0, 5.0];
        let ys: Vec<f64> = xs.iter().map(|x| 2.0 * x - 1.0).collect();
        let s = Spline::natural(&xs, &ys).unwrap();
        for &x in &[-3.0, 0.1, 1.0, 4.99, 8.0] {
            assert!((s.eval(x, 0) - (2.0 * x - 1.0)).abs() < 1e-12);
            assert!((s.eval(x, 1) - 2.0).abs() < 1e-12);
            assert!(s.eval(x, 2).abs() < 1e-12);
        }
        let two = Spline::natural(&[1.0, 3.0], &[1.0, 2.0]).unwrap();
        assert_eq!(two.eval(2.0, 0), 1.5);
        assert_eq!(two.eval(5.0, 0), 3.0);
        assert_eq!(two.eval(2.0, 1), 0.5);
        assert_eq!(two.eval(2.0, 2), 0.0);
    }

    #[test]
    fn extrapolates_linearly_with_the_end_slope() {
        let (xs, ys) = table();
        let s = Spline::natural(&xs, &ys).unwrap();
        let (x0, xn) = (xs[0], xs[xs.len() - 1]);
        let h = 1e-7;
        let left_slope = (s.eval(x0 + h, 0) - s.eval(x0, 0)) / h;
        let right_slope = (s.eval(xn, 0) - s.eval(xn - h, 0)) / h;
        for &dx in &[0.5, 2.0] {
            let l = s.eval(x0 - dx, 0);
            assert!((l - (ys[0] - dx * left_slope)).abs() < 1e-5);
            let r = s.eval(xn + dx, 0);
            assert!((r - (ys[ys.len() - 1] + dx * right_slope)).abs() < 1e-5);
            assert_eq!(s.eval(x0 - dx, 2), 0.0);
            assert_eq!(s.eval(xn + dx, 3), 0.0);
        }
        // Value and slope are continuous across the ends.
        assert!((s.eval(xn + 1e-12, 0) - s.eval(xn, 0)).abs() < 1e-9);
        assert!((s.eval(xn + 1e-12, 1) - s.eval(xn, 1)).abs() < 1e-9);
        assert!((s.eval(x0 - 1e-12, 1) - s.eval(x0, 1)).abs() < 1e-9);
        assert!(s.eval(f64::NAN, 0).is_nan());
    }

    #[test]
    fn rejects_bad_tables() {
        assert_eq!(
            Spline::natural(&[1.0], &[1.0]),
            Err(SplineError::TooFewPoints { len: 1 })
        );
        assert_eq!(
            Spline::natural(&[1.0, 2.0], &[1.0]),
            Err(SplineError::LengthMismatch { xs: 2, ys: 1 })
        );
        assert_eq!(
            Spline::natural(&[1.0, f64::NAN], &[1.0, 2.0]),
            Err(SplineError::NonFinite { index: 1 })
        );
        let e = Spline::natural(&[1.0, 2.0, 2.0], &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(e, SplineError::NotIncreasing { index: 2 });
        assert!(e.to_string().contains("strictly increasing"));
    }

    #[test]
    fn c_entry_point_matches_eval() {
        let (xs, ys) = table();
        let s = Spline::natural(&xs, &ys).unwrap();
        for d in 0..6u32 {
            // SAFETY: `s` is alive for the call.
            let v = unsafe { hilc_spline_eval(&s, 0.8, d) };
            assert_eq!(v.to_bits(), s.eval(0.8, d.min(255) as u8).to_bits());
        }
        // SAFETY: null is explicitly allowed.
        assert!(unsafe { hilc_spline_eval(std::ptr::null(), 0.0, 0) }.is_nan());
    }
}
