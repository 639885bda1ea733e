//! A 4th-order Butterworth low-pass, applied forward and backward
//! (filtfilt) for zero phase, with odd-reflection edge padding.
//!
//! Design: the analog prototype's two second-order sections
//! `1 / (s² + s/Q_k + 1)`, `Q_k = 1 / (2 sin((2k−1)π/8))`, mapped by the
//! bilinear transform with the cut-off pre-warped, `K = tan(π f_c / f_s)`:
//!
//! ```text
//! b = K² (1, 2, 1) / (1 + K/Q + K²)      a = (1, 2(K² − 1), 1 − K/Q + K²) / (1 + K/Q + K²)
//! ```
//!
//! One pass has `|H(f)|² = 1 / (1 + (tan(π f/f_s) / tan(π f_c/f_s))⁸)`:
//! unit gain at DC, −3 dB at `f_c`, a fall of 24 dB per octave above.
//! Forward and backward passes square that magnitude and cancel the phase:
//! the combined response is real, 1 at DC, **−6 dB (½) at `f_c`** and
//! −48 dB per octave. The cut-off is not re-scaled to put the combined
//! −3 dB point at `f_c` (the correction some gait texts apply); a `smooth
//! 6 Hz` in a model means the combined gain is ½ at 6 Hz.
//!
//! Edges: the signal is extended at each end by its odd reflection about
//! the end sample (`2 x₀ − x_k`), which continues value and slope, and each
//! pass starts from the sections' steady state for the first extended
//! sample, so start-up transients die out in the padding. Guarantees:
//! sections in transposed direct form II (well conditioned at low
//! `f_c/f_s`); a constant comes back unchanged up to rounding, a straight
//! line up to what is left of its start-up transient after the padding
//! (e⁻¹⁴ of it); no allocation in [`Butterworth::filter_in_place`].

use super::error::{MotionError, MotionErrorKind};

/// One second-order section, `b0 + b1 z⁻¹ + b2 z⁻²` over
/// `1 + a1 z⁻¹ + a2 z⁻²`.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Section {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
}

impl Section {
    /// The low-pass section of quality factor `q` at pre-warped `k`.
    fn low_pass(k: f64, q: f64) -> Section {
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Section {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k * k - 1.0) * norm,
            a2: (1.0 - k / q + k * k) * norm,
        }
    }

    /// The two states of a section at rest under a constant input `x`
    /// (its DC gain is 1, so the output is `x` too).
    fn steady_state(&self, x: f64) -> [f64; 2] {
        let s2 = (self.b2 - self.a2) * x;
        [(self.b1 - self.a1) * x + s2, s2]
    }

    /// Filters `x` in place from state `s`.
    fn run(&self, x: &mut [f64], mut s: [f64; 2]) {
        for v in x {
            let input = *v;
            let output = self.b0 * input + s[0];
            s[0] = self.b1 * input - self.a1 * output + s[1];
            s[1] = self.b2 * input - self.a2 * output;
            *v = output;
        }
    }
}

/// A 4th-order Butterworth low-pass for one sample rate.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Butterworth {
    sections: [Section; 2],
    cutoff_hz: f64,
    sample_rate_hz: f64,
}

impl Butterworth {
    /// Filter order (per pass).
    pub const ORDER: usize = 4;

    /// The low-pass with −3 dB per pass at `cutoff_hz`, for samples at
    /// `sample_rate_hz`. Fails unless `0 < cutoff_hz < sample_rate_hz / 2`.
    pub fn low_pass(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Butterworth, MotionError> {
        let nyquist_hz = 0.5 * sample_rate_hz;
        if !(cutoff_hz > 0.0 && cutoff_hz < nyquist_hz && sample_rate_hz.is_finite()) {
            return Err(MotionError::new(MotionErrorKind::BadCutoff {
                cutoff_hz,
                nyquist_hz,
            }));
        }
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let q = |i: f64| 1.0 / (2.0 * ((2.0 * i - 1.0) * std::f64::consts::PI / 8.0).sin());
        Ok(Butterworth {
            sections: [Section::low_pass(k, q(1.0)), Section::low_pass(k, q(2.0))],
            cutoff_hz,
            sample_rate_hz,
        })
    }

    /// Sample rate, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Samples of odd-reflection padding at each end for a signal of `n`
    /// samples: six periods of the cut-off (the slowest pole of the filter
    /// decays by e⁻¹⁴ over them), at most `n − 1`.
    pub fn pad_length(&self, n: usize) -> usize {
        let period = (self.sample_rate_hz / self.cutoff_hz).ceil() as usize;
        (6 * period).min(n.saturating_sub(1))
    }

    /// One causal pass over `x`, in place, starting from the steady state
    /// for `x[0]`. Allocates nothing.
    pub fn filter_in_place(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        for section in &self.sections {
            section.run(x, section.steady_state(first));
        }
    }

    /// Zero-phase filtering of `x`: same length, gain `|H|²`, no delay.
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        let pad = self.pad_length(x.len());
        let mut y = self.filtfilt_padded(x);
        y.truncate(pad + x.len());
        y.drain(..pad);
        y
    }

    /// As [`Butterworth::filtfilt`] but keeping the filtered padding: the
    /// result has `x.len() + 2 p` samples, `p = pad_length(x.len())`, and
    /// sample `p + i` belongs to `x[i]`.
    pub fn filtfilt_padded(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        if n == 0 {
            return Vec::new();
        }
        let pad = self.pad_length(n);
        let mut y = Vec::with_capacity(n + 2 * pad);
        y.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
        y.extend_from_slice(x);
        y.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
        self.filter_in_place(&mut y);
        y.reverse();
        self.filter_in_place(&mut y);
        y.reverse();
        y
    }
}
