//! A motion precomputed on a time grid, and its allocation-free
//! interpolation for the real-time loop.
//!
//! Between samples `i` and `i + 1` (`s = (t − t_i)/h`), [`Motion::sample`]
//! interpolates q by the cubic Hermite polynomial through `q_i, q_{i+1}`
//! with slopes `q̇_i, q̇_{i+1}`, q̇ likewise with slopes `q̈_i, q̈_{i+1}`, and
//! q̈ linearly. So it is exact at the samples, and exact between them for a
//! cubic q (its q̇ quadratic, its q̈ linear); for a smooth motion on a 1 ms
//! grid the error is far below the data's own.
//!
//! Guarantees: `sample` allocates, locks and prints nothing and does not
//! fail — outside the grid it holds the first or last sample and says so.
//! Lookup is O(1) on a uniform grid and a binary search otherwise.

use super::error::{MotionError, MotionErrorKind as K};

/// q, q̇, q̈ of `n_coords` coordinates at `n_samples` increasing times,
/// row-major (`q[i * n_coords + k]` is coordinate `k` at `times[i]`).
/// SI units: rad or m, per s, per s².
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    times: Vec<f64>,
    n_coords: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    prescribed: Vec<bool>,
    /// The cycle's (start, end), s, when times are percent of a cycle.
    cycle: Option<(f64, f64)>,
    /// The grid step when the times are uniform (to rounding).
    uniform_step: Option<f64>,
}

/// Where a sampled time fell.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum SampleAt {
    /// Within the grid: interpolated.
    Inside,
    /// Before the first sample: the first sample is held.
    Before,
    /// After the last sample: the last sample is held.
    After,
}

impl Motion {
    /// A motion from hand-made samples (every coordinate prescribed).
    /// Needs at least one sample, strictly increasing finite times, and
    /// `q`, `qd`, `qdd` of length `times.len() · n_coords`.
    pub fn from_samples(
        times: Vec<f64>,
        n_coords: usize,
        q: Vec<f64>,
        qd: Vec<f64>,
        qdd: Vec<f64>,
    ) -> Result<Motion, MotionError> {
        let bad = |reason: String| Err(MotionError::new(K::BadSamples { reason }));
        if times.is_empty() {
            return bad("expected at least one sample, found none".into());
        }
        if let Some(i) =
            (0..times.len()).find(|&i| !times[i].is_finite() || (i > 0 && times[i] <= times[i - 1]))
        {
            return bad(format!(
                "time {i} is not finite or not after the one before"
            ));
        }
        let len = times.len() * n_coords;
        for (name, v) in [("q", &q), ("qd", &qd), ("qdd", &qdd)] {
            if v.len() != len {
                return bad(format!(
                    "expected {len} values in `{name}`, found {}",
                    v.len()
                ));
            }
        }
        Ok(Motion::from_parts(
            times,
            n_coords,
            q,
            qd,
            qdd,
            vec![true; n_coords],
            None,
        ))
    }

    pub(super) fn from_parts(
        times: Vec<f64>,
        n_coords: usize,
        q: Vec<f64>,
        qd: Vec<f64>,
        qdd: Vec<f64>,
        prescribed: Vec<bool>,
        cycle: Option<(f64, f64)>,
    ) -> Motion {
        let uniform_step = uniform_step(&times);
        Motion {
            times,
            n_coords,
            q,
            qd,
            qdd,
            prescribed,
            cycle,
            uniform_step,
        }
    }

    /// Sample times: s, or percent of the cycle for [`Motion::cycle`] motions.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Number of samples.
    pub fn n_samples(&self) -> usize {
        self.times.len()
    }

    /// Number of coordinates per sample.
    pub fn n_coords(&self) -> usize {
        self.n_coords
    }

    /// Positions, row-major `n_samples × n_coords`, rad or m.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Velocities, row-major, per s.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Accelerations, row-major, per s².
    pub fn qdd(&self) -> &[f64] {
        &self.qdd
    }

    /// Row `i` of q, q̇, q̈.
    pub fn row(&self, i: usize) -> (&[f64], &[f64], &[f64]) {
        let r = i * self.n_coords..(i + 1) * self.n_coords;
        (&self.q[r.clone()], &self.qd[r.clone()], &self.qdd[r])
    }

    /// Whether coordinate `k` comes from a column (else it is held at 0).
    pub fn prescribed(&self, k: usize) -> bool {
        self.prescribed.get(k).copied().unwrap_or(false)
    }

    /// For a normalised cycle, its (start, end) in s of the source data.
    pub fn cycle(&self) -> Option<(f64, f64)> {
        self.cycle
    }

    /// The grid step (s or %) when the samples are uniformly spaced.
    pub fn uniform_step(&self) -> Option<f64> {
        self.uniform_step
    }

    /// q, q̇, q̈ at time `t` (same unit as [`Motion::times`]) into the
    /// caller's buffers of length `n_coords`, interpolated as in the module
    /// header. Allocates nothing.
    ///
    /// # Panics
    /// If a buffer's length is not `n_coords`.
    pub fn sample(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> SampleAt {
        let f = self.n_coords;
        assert!(
            q.len() == f && qd.len() == f && qdd.len() == f,
            "buffers must hold n_coords values"
        );
        let n = self.times.len();
        let hold = |i: usize, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]| {
            let r = i * f..(i + 1) * f;
            q.copy_from_slice(&self.q[r.clone()]);
            qd.copy_from_slice(&self.qd[r.clone()]);
            qdd.copy_from_slice(&self.qdd[r]);
        };
        if t.is_nan() || t < self.times[0] {
            hold(0, q, qd, qdd);
            return SampleAt::Before;
        }
        if t > self.times[n - 1] {
            hold(n - 1, q, qd, qdd);
            return SampleAt::After;
        }
        if n == 1 || t == self.times[n - 1] {
            hold(n - 1, q, qd, qdd);
            return SampleAt::Inside;
        }
        let i = self.interval(t);
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        // Slopes in q per time unit: q̇ is per second, a cycle's time unit
        // is a percent of its duration.
        let per_unit = match self.cycle {
            Some((start, end)) => (end - start) / 100.0,
            None => 1.0,
        };
        let hs = h * per_unit;
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let (a, b) = (i * f, (i + 1) * f);
        for k in 0..f {
            let (q0, q1) = (self.q[a + k], self.q[b + k]);
            let (v0, v1) = (self.qd[a + k], self.qd[b + k]);
            let (w0, w1) = (self.qdd[a + k], self.qdd[b + k]);
            q[k] = h00 * q0 + h10 * hs * v0 + h01 * q1 + h11 * hs * v1;
            qd[k] = h00 * v0 + h10 * hs * w0 + h01 * v1 + h11 * hs * w1;
            qdd[k] = (1.0 - s) * w0 + s * w1;
        }
        SampleAt::Inside
    }

    /// The `i` with `times[i] ≤ t < times[i + 1]`, for `t` inside the grid
    /// and before its last time.
    fn interval(&self, t: f64) -> usize {
        let n = self.times.len();
        let i = match self.uniform_step {
            Some(h) => {
                let guess = (((t - self.times[0]) / h).floor().max(0.0) as usize).min(n - 2);
                // Rounding of the guess can be one off either way.
                if self.times[guess] > t {
                    guess.saturating_sub(1)
                } else if self.times[guess + 1] <= t {
                    (guess + 1).min(n - 2)
                } else {
                    guess
                }
            }
            None => self.times.partition_point(|&x| x <= t).saturating_sub(1),
        };
        i.min(n - 2)
    }
}

/// The common step if consecutive times differ from it by less than 1e-9
/// of it.
fn uniform_step(times: &[f64]) -> Option<f64> {
    let n = times.len();
    if n < 2 {
        return None;
    }
    let h = (times[n - 1] - times[0]) / (n - 1) as f64;
    times
        .windows(2)
        .all(|w| ((w[1] - w[0]) - h).abs() <= 1e-9 * h)
        .then_some(h)
}
