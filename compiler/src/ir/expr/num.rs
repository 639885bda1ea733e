//! The scalar numerics shared by constant folding, `Graph::eval`, the tape
//! interpreter and the JIT.
//!
//! Guarantee: every operation of the expression language is defined here
//! exactly once, so that folding a constant at graph-construction time, the
//! reference interpreter and JIT-compiled code produce bit-identical results.
//! The rules are:
//! - `+ − × ÷ sqrt abs neg` are single IEEE-754 operations (no fused
//!   multiply-add anywhere);
//! - `powi` is binary exponentiation in one fixed multiplication order
//!   ([`powi`]); the JIT emits the same sequence (see [`powi_steps`]);
//! - `min`/`max` are the comparisons written out ([`min`], [`max`]), not
//!   `f64::min`, whose NaN and signed-zero rules differ from a compare+select;
//! - the transcendental functions go through the `extern "C"` wrappers
//!   below, which the JIT imports as symbols and everything else calls
//!   directly;
//! - comparisons are ordered (false on NaN) except `Ne`, which is
//!   `!(a == b)`; booleans are carried as `1.0`/`0.0` and any non-zero value
//!   (NaN included) counts as true ([`truthy`]).

use super::{BinaryOp, CmpOp, UnaryOp};

/// `sin(x)`, exported for JIT code.
pub extern "C" fn hilc_sin(x: f64) -> f64 {
    x.sin()
}

/// `cos(x)`, exported for JIT code.
pub extern "C" fn hilc_cos(x: f64) -> f64 {
    x.cos()
}

/// `tan(x)`, exported for JIT code.
pub extern "C" fn hilc_tan(x: f64) -> f64 {
    x.tan()
}

/// `asin(x)`, exported for JIT code (NaN outside [−1, 1]).
pub extern "C" fn hilc_asin(x: f64) -> f64 {
    x.asin()
}

/// `acos(x)`, exported for JIT code (NaN outside [−1, 1]).
pub extern "C" fn hilc_acos(x: f64) -> f64 {
    x.acos()
}

/// `atan(x)`, exported for JIT code.
pub extern "C" fn hilc_atan(x: f64) -> f64 {
    x.atan()
}

/// `exp(x)`, exported for JIT code.
pub extern "C" fn hilc_exp(x: f64) -> f64 {
    x.exp()
}

/// Natural logarithm `ln(x)`, exported for JIT code.
pub extern "C" fn hilc_log(x: f64) -> f64 {
    x.ln()
}

/// `atan2(y, x)`: the angle of the point (x, y), in (−π, π].
pub extern "C" fn hilc_atan2(y: f64, x: f64) -> f64 {
    y.atan2(x)
}

/// `a^b` for real exponents (`f64::powf`).
pub extern "C" fn hilc_powf(a: f64, b: f64) -> f64 {
    a.powf(b)
}

/// One step of the fixed `powi` multiplication schedule.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum PowiStep {
    /// `acc ← base` (the first factor; avoids a multiplication by 1).
    InitAcc,
    /// `acc ← acc · base`.
    MulAcc,
    /// `base ← base · base`.
    Square,
}

/// The multiplication schedule of `x^n` for `n ≥ 0` by binary
/// exponentiation (least significant bit first). [`powi`] and the JIT both
/// follow exactly this sequence, which is what makes them agree bit for bit.
/// An empty schedule (n = 0) means the result is `1.0`.
pub fn powi_steps(n: u32) -> Vec<PowiStep> {
    let mut steps = Vec::new();
    let mut n = n;
    let mut have_acc = false;
    while n > 0 {
        if n & 1 == 1 {
            steps.push(if have_acc {
                PowiStep::MulAcc
            } else {
                PowiStep::InitAcc
            });
            have_acc = true;
        }
        n >>= 1;
        if n > 0 {
            steps.push(PowiStep::Square);
        }
    }
    steps
}

/// `x^n` for `n ≥ 0` following [`powi_steps`] (inlined here so the
/// interpreter does not allocate).
fn powi_unsigned(x: f64, n: u32) -> f64 {
    let mut n = n;
    let mut base = x;
    let mut acc: Option<f64> = None;
    while n > 0 {
        if n & 1 == 1 {
            acc = Some(match acc {
                None => base,
                Some(a) => a * base,
            });
        }
        n >>= 1;
        if n > 0 {
            base = base * base;
        }
    }
    acc.unwrap_or(1.0)
}

/// Integer power `x^n` by repeated squaring; for negative `n` it is
/// `1 / x^(−n)` (so `powi(0, −1) = +∞`). `powi(x, 0) = 1` for every x.
pub fn powi(x: f64, n: i32) -> f64 {
    if n < 0 {
        1.0 / powi_unsigned(x, n.unsigned_abs())
    } else {
        powi_unsigned(x, n.unsigned_abs())
    }
}

/// `if a < b { a } else { b }` (so `min(NaN, 1) = 1`, `min(1, NaN) = NaN`).
pub fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `if a > b { a } else { b }`.
pub fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The truth value of an f64 used as a boolean: anything but ±0.
pub fn truthy(v: f64) -> bool {
    v != 0.0
}

/// A boolean as the f64 it is stored as: `1.0` or `0.0`.
pub fn bool_value(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

/// Applies a unary operation.
pub fn unary(op: UnaryOp, x: f64) -> f64 {
    match op {
        UnaryOp::Neg => -x,
        UnaryOp::Sqrt => x.sqrt(),
        UnaryOp::Sin => hilc_sin(x),
        UnaryOp::Cos => hilc_cos(x),
        UnaryOp::Tan => hilc_tan(x),
        UnaryOp::Asin => hilc_asin(x),
        UnaryOp::Acos => hilc_acos(x),
        UnaryOp::Atan => hilc_atan(x),
        UnaryOp::Exp => hilc_exp(x),
        UnaryOp::Log => hilc_log(x),
        UnaryOp::Abs => x.abs(),
    }
}

/// Applies a binary operation (`Atan2` takes `(y, x)`).
pub fn binary(op: BinaryOp, a: f64, b: f64) -> f64 {
    match op {
        BinaryOp::Add => a + b,
        BinaryOp::Sub => a - b,
        BinaryOp::Mul => a * b,
        BinaryOp::Div => a / b,
        BinaryOp::PowF => hilc_powf(a, b),
        BinaryOp::Atan2 => hilc_atan2(a, b),
        BinaryOp::Min => min(a, b),
        BinaryOp::Max => max(a, b),
    }
}

/// Applies a comparison: ordered (false if either side is NaN) except
/// `Ne`, which is `!(a == b)` and therefore true on NaN.
pub fn cmp(op: CmpOp, a: f64, b: f64) -> bool {
    match op {
        CmpOp::Lt => a < b,
        CmpOp::Le => a <= b,
        CmpOp::Gt => a > b,
        CmpOp::Ge => a >= b,
        CmpOp::Eq => a == b,
        CmpOp::Ne => !(a == b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Naive repeated multiplication, exact for small integers.
    fn naive(x: f64, n: u32) -> f64 {
        (0..n).fold(1.0, |acc, _| acc * x)
    }

    #[test]
    fn powi_matches_naive_products_on_exact_values() {
        // Powers of small integers are exact in f64, so any multiplication
        // order gives the same bits.
        for x in [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 0.5] {
            for n in 0..12u32 {
                assert_eq!(powi(x, n as i32), naive(x, n), "x={x} n={n}");
            }
        }
        assert_eq!(powi(2.0, -3), 0.125);
        assert_eq!(powi(0.0, -1), f64::INFINITY);
        assert_eq!(powi(f64::NAN, 0), 1.0);
    }

    #[test]
    fn powi_is_close_to_powf() {
        for &x in &[1.1f64, -0.7, 3.3, 1e-3] {
            for n in -20..=20 {
                let p = powi(x, n);
                let q = x.powf(n as f64);
                assert!(((p - q) / q).abs() < 1e-13, "x={x} n={n}: {p} vs {q}");
            }
        }
    }

    #[test]
    fn powi_steps_count_multiplications() {
        assert!(powi_steps(0).is_empty());
        assert_eq!(powi_steps(1), vec![PowiStep::InitAcc]);
        // 5 = 0b101: init, square, square, mul.
        assert_eq!(
            powi_steps(5),
            vec![
                PowiStep::InitAcc,
                PowiStep::Square,
                PowiStep::Square,
                PowiStep::MulAcc
            ]
        );
    }

    #[test]
    fn min_max_and_comparisons_follow_the_written_rules() {
        assert_eq!(min(1.0, 2.0), 1.0);
        assert_eq!(max(1.0, 2.0), 2.0);
        assert_eq!(min(f64::NAN, 1.0), 1.0);
        assert!(min(1.0, f64::NAN).is_nan());
        assert!(!cmp(CmpOp::Lt, f64::NAN, 1.0));
        assert!(!cmp(CmpOp::Eq, f64::NAN, f64::NAN));
        assert!(cmp(CmpOp::Ne, f64::NAN, f64::NAN));
        assert!(cmp(CmpOp::Ge, 2.0, 2.0));
        assert!(truthy(f64::NAN) && !truthy(-0.0));
    }
}
