//! Natural cubic splines through tabulated points (x_i, y_i): the model's
//! `table` lookups, compiled into the expression graph, and the runtime's
//! measured motions (uniform knots at the file's sample rate).
//!
//! On [x_i, x_{i+1}], with h = x_{i+1} − x_i, B = (x − x_i)/h, A = 1 − B
//! and the knot second derivatives M_i,
//!
//! ```text
//! S    = A y_i + B y_{i+1} + ((A³ − A) M_i + (B³ − B) M_{i+1}) h²/6
//! S'   = (y_{i+1} − y_i)/h − (3A² − 1) h M_i/6 + (3B² − 1) h M_{i+1}/6
//! S''  = A M_i + B M_{i+1}
//! S''' = (M_{i+1} − M_i)/h
//! ```
//!
//! where the M_i solve `h_{i−1} M_{i−1} + 2 (h_{i−1} + h_i) M_i + h_i M_{i+1}
//! = 6 ((y_{i+1} − y_i)/h_i − (y_i − y_{i−1})/h_{i−1})` with M_0 = M_n = 0.
//!
//! Guarantees: the spline interpolates every knot, is C² on [x_0, x_n] with
//! zero second derivative at both ends (the "natural" end conditions), and
//! its derivatives are the exact derivatives of its value, so positions,
//! velocities and accelerations taken from one spline agree. Outside the
//! table it continues as the straight line through the end point with the
//! end slope (value and first derivative continuous there, second and third
//! derivative 0); with two points it is exactly the straight line.
//! Evaluation is allocation-free and never panics: derivative orders above
//! 3 give 0, and below that NaN in gives NaN out. Uniform knots
//! ([`Spline::uniform`]) find their interval in O(1), listed ones by binary
//! search.

use std::fmt;

/// Why a table cannot be turned into a spline.
#[derive(Clone, Debug, PartialEq)]
pub enum SplineError {
    /// Fewer than two points.
    TooFewPoints { len: usize },
    /// `xs` and `ys` have different lengths.
    LengthMismatch { xs: usize, ys: usize },
    /// A coordinate is NaN or infinite (for uniform knots, index 0 stands
    /// for the start or the step).
    NonFinite { index: usize },
    /// `xs[index] <= xs[index − 1]` (for uniform knots: a step that is not
    /// positive).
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
                index.saturating_sub(1)
            ),
        }
    }
}

impl std::error::Error for SplineError {}

/// Where the knots lie.
#[derive(Clone, Debug, PartialEq)]
enum Knots {
    /// x_i = start + i · step.
    Uniform { start: f64, step: f64 },
    /// x_i = xs[i], strictly increasing.
    Listed(Vec<f64>),
}

/// A natural cubic spline: the knots, the values y_i and the second
/// derivatives M_i there (see the module docs for the formulas).
#[derive(Clone, Debug, PartialEq)]
pub struct Spline {
    knots: Knots,
    ys: Vec<f64>,
    second: Vec<f64>,
}

impl Spline {
    /// The natural cubic spline through `(xs[i], ys[i])`.
    pub fn natural(xs: &[f64], ys: &[f64]) -> Result<Spline, SplineError> {
        if xs.len() != ys.len() {
            return Err(SplineError::LengthMismatch {
                xs: xs.len(),
                ys: ys.len(),
            });
        }
        check_values(ys)?;
        for (i, x) in xs.iter().enumerate() {
            if !x.is_finite() {
                return Err(SplineError::NonFinite { index: i });
            }
            if i > 0 && *x <= xs[i - 1] {
                return Err(SplineError::NotIncreasing { index: i });
            }
        }
        let h: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
        Ok(Spline {
            second: natural_second_derivatives(&h, ys),
            knots: Knots::Listed(xs.to_vec()),
            ys: ys.to_vec(),
        })
    }

    /// The natural cubic spline through `ys[i]` at `start + i · step`.
    pub fn uniform(start: f64, step: f64, ys: Vec<f64>) -> Result<Spline, SplineError> {
        check_values(&ys)?;
        if !(start.is_finite() && step.is_finite()) {
            return Err(SplineError::NonFinite { index: 0 });
        }
        if !(step > 0.0) {
            return Err(SplineError::NotIncreasing { index: 1 });
        }
        let h = vec![step; ys.len() - 1];
        Ok(Spline {
            second: natural_second_derivatives(&h, &ys),
            knots: Knots::Uniform { start, step },
            ys,
        })
    }

    /// The first and the last knot.
    pub fn span(&self) -> (f64, f64) {
        (self.knot(0), self.knot(self.ys.len() - 1))
    }

    /// Bytes the spline holds on the heap: a value and a second derivative
    /// per knot, and the knots themselves unless they are uniform.
    pub fn heap_bytes(&self) -> usize {
        let knots = match &self.knots {
            Knots::Uniform { .. } => 0,
            Knots::Listed(xs) => xs.capacity(),
        };
        (knots + self.ys.capacity() + self.second.capacity()) * size_of::<f64>()
    }

    /// `d^deriv y / dx^deriv` at `x` for `deriv` in 0..=3; higher orders are
    /// 0. Outside [x_0, x_n] the spline is the tangent line at the nearest
    /// end.
    pub fn eval(&self, x: f64, deriv: u8) -> f64 {
        if deriv > 3 {
            return 0.0;
        }
        if x.is_nan() {
            // S''' is constant per interval: NaN would otherwise pick one.
            return f64::NAN;
        }
        let (x0, xn) = self.span();
        let beyond = if x < x0 {
            Some((x0, self.at(self.interval(x0))))
        } else if x > xn {
            Some((xn, self.at(self.interval(xn))))
        } else {
            None
        };
        if let Some((end, [y, slope, ..])) = beyond {
            return match deriv {
                0 => y + slope * (x - end),
                1 => slope,
                _ => 0.0,
            };
        }
        self.at(self.interval(x))[usize::from(deriv)]
    }

    /// `(S, S', S'')` at `x`, found in one lookup; `x` must lie in
    /// [x_0, x_n] (outside, the end interval's cubic is continued).
    pub fn value_slope_curvature(&self, x: f64) -> (f64, f64, f64) {
        let [y, slope, curvature, _] = self.at(self.interval(x));
        (y, slope, curvature)
    }

    fn knot(&self, i: usize) -> f64 {
        match &self.knots {
            Knots::Uniform { start, step } => start + i as f64 * step,
            Knots::Listed(xs) => xs[i],
        }
    }

    /// The interval of `x` as `(i, B, h)`: x = x_i + B h, the interval
    /// clamped to the table (a NaN `x` lands in interval 0 and stays NaN).
    fn interval(&self, x: f64) -> (usize, f64, f64) {
        let last = self.ys.len() - 2;
        match &self.knots {
            Knots::Uniform { start, step } => {
                let u = (x - start) / step;
                // `as` saturates: below 0 (and NaN) gives 0.
                let i = (u.floor() as usize).min(last);
                (i, u - i as f64, *step)
            }
            Knots::Listed(xs) => {
                let i = xs.partition_point(|&k| k <= x).saturating_sub(1).min(last);
                let h = xs[i + 1] - xs[i];
                (i, (x - xs[i]) / h, h)
            }
        }
    }

    /// `[S, S', S'', S''']` at `x_i + B h`, the formulas of the module docs.
    fn at(&self, (i, b, h): (usize, f64, f64)) -> [f64; 4] {
        let a = 1.0 - b;
        let (y0, y1) = (self.ys[i], self.ys[i + 1]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        let value = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let slope =
            (y1 - y0) / h - (3.0 * a * a - 1.0) * h * m0 / 6.0 + (3.0 * b * b - 1.0) * h * m1 / 6.0;
        [value, slope, a * m0 + b * m1, (m1 - m0) / h]
    }
}

/// At least two values, all finite.
fn check_values(ys: &[f64]) -> Result<(), SplineError> {
    if ys.len() < 2 {
        return Err(SplineError::TooFewPoints { len: ys.len() });
    }
    match ys.iter().position(|y| !y.is_finite()) {
        Some(index) => Err(SplineError::NonFinite { index }),
        None => Ok(()),
    }
}

/// The M_i of the module docs for interval widths `h` (one fewer than
/// `ys`), by the Thomas algorithm: the matrix is strictly diagonally
/// dominant, so no pivoting is needed.
fn natural_second_derivatives(h: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = h.len();
    let mut m = vec![0.0; n + 1];
    if n < 2 {
        return m;
    }
    let slope: Vec<f64> = (0..n).map(|i| (ys[i + 1] - ys[i]) / h[i]).collect();
    // Interior unknowns M_1 … M_{n−1}: forward elimination, then back
    // substitution.
    let k = n - 1;
    let mut diag: Vec<f64> = (1..n).map(|i| 2.0 * (h[i - 1] + h[i])).collect();
    let mut rhs: Vec<f64> = (1..n).map(|i| 6.0 * (slope[i] - slope[i - 1])).collect();
    for j in 1..k {
        // Row j's sub-diagonal and row j−1's super-diagonal are both h[j].
        let w = h[j] / diag[j - 1];
        diag[j] -= w * h[j];
        rhs[j] -= w * rhs[j - 1];
    }
    m[k] = rhs[k - 1] / diag[k - 1];
    for j in (0..k - 1).rev() {
        m[j + 1] = (rhs[j] - h[j + 1] * m[j + 2]) / diag[j];
    }
    m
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

    /// A natural cubic spline in closed form: `c0 + c1 x + Σ_j w_j (x −
    /// x_j)₊³` with `Σ w_j = 0` and `Σ w_j x_j = 0` is C², cubic between the
    /// knots x_j and linear outside them, so its second derivative is 0 at
    /// both ends — the one spline through its values at the knots.
    struct ClosedForm {
        c: [f64; 2],
        knots: Vec<f64>,
        w: Vec<f64>,
    }

    impl ClosedForm {
        /// Weights `w` chosen for all but the last two knots; those two
        /// make both sums vanish.
        fn new(c: [f64; 2], knots: Vec<f64>, free: &[f64]) -> ClosedForm {
            let n = knots.len();
            assert_eq!(free.len(), n - 2);
            let s0: f64 = free.iter().sum();
            let s1: f64 = free.iter().zip(&knots).map(|(w, x)| w * x).sum();
            // w_a + w_b = −s0, w_a x_a + w_b x_b = −s1.
            let (xa, xb) = (knots[n - 2], knots[n - 1]);
            let wb = (-s1 + s0 * xa) / (xb - xa);
            let wa = -s0 - wb;
            let mut w = free.to_vec();
            w.extend([wa, wb]);
            ClosedForm { c, knots, w }
        }

        /// `d^deriv/dx^deriv` at `x`.
        fn eval(&self, x: f64, deriv: u8) -> f64 {
            let base = match deriv {
                0 => self.c[0] + self.c[1] * x,
                1 => self.c[1],
                _ => 0.0,
            };
            let factor = [1.0, 3.0, 6.0, 6.0][usize::from(deriv)];
            let power = 3 - i32::from(deriv);
            base + self
                .knots
                .iter()
                .zip(&self.w)
                .filter(|&(&k, _)| x > k)
                .map(|(&k, &w)| factor * w * (x - k).powi(power))
                .sum::<f64>()
        }

        fn values(&self) -> Vec<f64> {
            self.knots.iter().map(|&x| self.eval(x, 0)).collect()
        }
    }

    fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
        assert!(
            (got - want).abs() <= tol * (1.0 + want.abs()),
            "{what}: {got} vs {want}"
        );
    }

    /// Points between, on and beyond the knots of [−1, 4].
    const PROBES: [f64; 9] = [-2.5, -1.0, -0.3, 0.0, 0.45, 1.7, 3.2, 4.0, 6.0];

    #[test]
    fn reproduces_a_natural_cubic_exactly_on_listed_knots() {
        let knots = vec![-1.0, -0.2, 0.5, 1.0, 2.5, 3.1, 4.0];
        let p = ClosedForm::new([0.4, -1.1], knots.clone(), &[0.8, -1.3, 0.2, 2.0, -0.6]);
        let s = Spline::natural(&knots, &p.values()).unwrap();
        for x in PROBES {
            for d in 0..=3u8 {
                // S''' jumps at the knots: compare it between them only.
                if d == 3 && knots.contains(&x) {
                    continue;
                }
                assert_close(s.eval(x, d), p.eval(x, d), 1e-12, &format!("d{d} at {x}"));
            }
        }
    }

    #[test]
    fn reproduces_a_natural_cubic_exactly_on_uniform_knots() {
        let (start, step) = (-1.0, 0.625);
        let knots: Vec<f64> = (0..9).map(|i| start + f64::from(i) * step).collect();
        let p = ClosedForm::new(
            [-2.0, 0.3],
            knots.clone(),
            &[1.0, -0.5, 0.25, 0.7, -2.0, 0.1, 0.9],
        );
        let s = Spline::uniform(start, step, p.values()).unwrap();
        assert_eq!(s.span(), (-1.0, 4.0));
        for x in PROBES {
            for d in 0..=2u8 {
                assert_close(s.eval(x, d), p.eval(x, d), 1e-12, &format!("d{d} at {x}"));
            }
            let (v, sl, c) = s.value_slope_curvature(x.clamp(-1.0, 4.0));
            let xc = x.clamp(-1.0, 4.0);
            assert_close(v, p.eval(xc, 0), 1e-12, "value");
            assert_close(sl, p.eval(xc, 1), 1e-12, "slope");
            assert_close(c, p.eval(xc, 2), 1e-12, "curvature");
        }
        // The same knots listed give the same spline up to round-off.
        let listed = Spline::natural(&knots, &p.values()).unwrap();
        for x in PROBES {
            assert_close(s.eval(x, 1), listed.eval(x, 1), 1e-13, "listed");
        }
    }

    /// Knots (0,0), (1,1), (2,0) by hand: with M_0 = M_2 = 0 the single
    /// equation is 4 M_1 = 6 (−1 − 1), so M_1 = −3 and on [0, 1]
    /// y = 1.5 t − t³/2.
    #[test]
    fn matches_a_hand_solved_three_point_spline() {
        let s = Spline::natural(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        for t in [0.0, 0.25, 0.5, 0.9] {
            assert_close(s.eval(t, 0), 1.5 * t - 0.5 * t * t * t, 1e-15, "value");
            assert_close(s.eval(t, 1), 1.5 - 1.5 * t * t, 1e-15, "slope");
        }
        assert_close(s.eval(1.0, 2), -3.0, 1e-15, "M_1");
        assert_eq!(s.eval(0.5, 3), -3.0);
    }

    #[test]
    fn is_natural_at_the_ends_and_c2_inside() {
        let xs = [-1.0, 0.0, 0.5, 2.0, 3.5, 4.0];
        let ys = [0.3, -1.0, 2.0, 0.5, 1.5, -0.25];
        let s = Spline::natural(&xs, &ys).unwrap();
        assert!(s.eval(xs[0], 2).abs() < 1e-12);
        assert!(s.eval(xs[5], 2).abs() < 1e-12);
        for (x, y) in xs.iter().zip(&ys) {
            assert_close(s.eval(*x, 0), *y, 1e-12, "knot");
        }
        let eps = 1e-9;
        for &x in &xs[1..5] {
            for d in 0..=2u8 {
                let (l, r) = (s.eval(x - eps, d), s.eval(x + eps, d));
                assert!((l - r).abs() < 1e-6, "d{d} jumps at {x}: {l} vs {r}");
            }
        }
    }

    /// Each derivative against a central difference of the one below it,
    /// inside and beyond the table, on both kinds of knots.
    #[test]
    fn derivatives_match_central_differences() {
        let ys = [0.3, -1.0, 2.0, 0.5, 1.5, -0.25];
        let listed = Spline::natural(&[-1.0, 0.0, 0.5, 2.0, 3.5, 4.0], &ys).unwrap();
        let uniform = Spline::uniform(-1.0, 1.0, ys.to_vec()).unwrap();
        let h = 1e-6;
        for s in [&listed, &uniform] {
            for x in [-1.7, -0.2, 0.3, 1.1, 2.9, 3.7, 5.2] {
                for d in 0..3u8 {
                    let fd = (s.eval(x + h, d) - s.eval(x - h, d)) / (2.0 * h);
                    assert_close(s.eval(x, d + 1), fd, 1e-5, &format!("d{d} at {x}"));
                }
            }
            assert_eq!(s.eval(1.0, 4), 0.0);
        }
    }

    #[test]
    fn two_points_are_a_straight_line() {
        let s = Spline::natural(&[1.0, 3.0], &[1.0, 2.0]).unwrap();
        assert_eq!(s.eval(2.0, 0), 1.5);
        assert_eq!(s.eval(5.0, 0), 3.0);
        assert_eq!(s.eval(-1.0, 0), 0.0);
        assert_eq!(s.eval(2.0, 1), 0.5);
        assert_eq!(s.eval(2.0, 2), 0.0);
    }

    #[test]
    fn nan_in_gives_nan_out() {
        let s = Spline::uniform(0.0, 1.0, vec![0.0, 1.0, 0.0]).unwrap();
        let l = Spline::natural(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        for d in 0..=3 {
            assert!(s.eval(f64::NAN, d).is_nan());
            assert!(l.eval(f64::NAN, d).is_nan());
        }
    }

    #[test]
    fn rejects_bad_tables() {
        use SplineError as E;
        assert_eq!(
            Spline::natural(&[1.0], &[1.0]),
            Err(E::TooFewPoints { len: 1 })
        );
        assert_eq!(
            Spline::natural(&[1.0, 2.0], &[1.0]),
            Err(E::LengthMismatch { xs: 2, ys: 1 })
        );
        assert_eq!(
            Spline::natural(&[1.0, f64::NAN], &[1.0, 2.0]),
            Err(E::NonFinite { index: 1 })
        );
        let e = Spline::natural(&[1.0, 2.0, 2.0], &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(e, E::NotIncreasing { index: 2 });
        assert!(e.to_string().contains("strictly increasing"));
        assert_eq!(
            Spline::uniform(0.0, 1.0, vec![1.0]),
            Err(E::TooFewPoints { len: 1 })
        );
        assert_eq!(
            Spline::uniform(0.0, 0.0, vec![1.0, 2.0]),
            Err(E::NotIncreasing { index: 1 })
        );
        assert_eq!(
            Spline::uniform(0.0, f64::INFINITY, vec![1.0, 2.0]),
            Err(E::NonFinite { index: 0 })
        );
        assert_eq!(
            Spline::uniform(0.0, 1.0, vec![1.0, f64::NAN]),
            Err(E::NonFinite { index: 1 })
        );
    }

    #[test]
    fn heap_bytes_count_what_the_knots_need() {
        let u = Spline::uniform(0.0, 1.0, vec![0.0; 10]).unwrap();
        assert_eq!(u.heap_bytes(), 2 * 10 * 8);
        let xs: Vec<f64> = (0..10).map(f64::from).collect();
        let l = Spline::natural(&xs, &[0.0; 10]).unwrap();
        assert_eq!(l.heap_bytes(), 3 * 10 * 8);
    }

    #[test]
    fn c_entry_point_matches_eval() {
        let s = Spline::natural(&[0.0, 1.0, 2.0, 4.0], &[0.0, 2.0, -1.0, 0.5]).unwrap();
        for d in 0..6u32 {
            // SAFETY: `s` is alive for the call.
            let v = unsafe { hilc_spline_eval(&s, 0.8, d) };
            assert_eq!(v.to_bits(), s.eval(0.8, d as u8).to_bits());
        }
        // SAFETY: null is explicitly allowed.
        assert!(unsafe { hilc_spline_eval(std::ptr::null(), 0.0, 0) }.is_nan());
    }
}
