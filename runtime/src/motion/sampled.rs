//! A motion on a time grid — the steps of a run, or the points of a
//! normalised cycle — whose samples are computed when they are asked for,
//! allocation-free, for the real-time loop.
//!
//! A [`Motion`] built from a [`Trajectory`] ([`Trajectory::resample`],
//! [`Trajectory::resample_span`], [`Trajectory::normalise_cycle`]) holds
//! the trajectory's splines, whose knots are at the file's sample rate, and
//! the grid as three numbers (first time, step, count). Sample `i` is the
//! splines evaluated at the grid's time `i` ([`Motion::row_into`]), bit for
//! bit what [`Trajectory::evaluate`] gives there, and [`Motion::sample`]
//! evaluates them at any time in between. So what a motion holds grows
//! with the file's rows and coordinates — 16 B per row (and padding row)
//! and prescribed coordinate ([`Motion::heap_bytes`]) — never with the
//! number of steps: a run at 0.1 ms holds what a run at 1 ms holds.
//!
//! A motion from hand-made samples ([`Motion::from_samples`]) stores them.
//! Between samples `i` and `i + 1` (`s = (t − t_i)/h`), [`Motion::sample`]
//! interpolates q by the cubic Hermite polynomial through `q_i, q_{i+1}`
//! with slopes `q̇_i, q̇_{i+1}`, q̇ likewise with slopes `q̈_i, q̈_{i+1}`, and
//! q̈ linearly: exact at the samples, and exact between them for a cubic q
//! (its q̇ quadratic, its q̈ linear).
//!
//! Guarantees: [`Motion::row_into`] and [`Motion::sample`] allocate, lock
//! and print nothing; `sample` takes any time — outside the grid it holds
//! the first or last sample and says so. Both are O(1) on a uniform grid (the
//! spline's interval from the time, not a search); hand-made samples on an
//! irregular grid take a binary search.

use super::error::{MotionError, MotionErrorKind as K};
use super::trajectory::Trajectory;

/// q, q̇, q̈ of `n_coords` coordinates at `n_samples` increasing times,
/// sample `i` at [`Motion::time`]`(i)`. SI units: rad or m, per s, per s².
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    n_coords: usize,
    source: Source,
    /// The grid step when the times are uniform (to rounding).
    uniform_step: Option<f64>,
}

/// Where the values of a motion come from.
#[derive(Clone, Debug, PartialEq)]
enum Source {
    /// A trajectory's splines, evaluated at the times of `grid`.
    Splines { trajectory: Trajectory, grid: Grid },
    /// Hand-made samples, row-major (`q[i * n_coords + k]` is coordinate
    /// `k` at `times[i]`).
    Samples {
        times: Vec<f64>,
        q: Vec<f64>,
        qd: Vec<f64>,
        qdd: Vec<f64>,
    },
}

/// The sample times of a motion built from a trajectory.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(super) enum Grid {
    /// `n` samples at `start + i · step`, s.
    Steps { start: f64, step: f64, n: usize },
    /// `n ≥ 2` samples at `100 · i/(n − 1)` % of the cycle from `start` to
    /// `end` (s), that is at `start + i/(n − 1) · (end − start)` s.
    Cycle { start: f64, end: f64, n: usize },
}

impl Grid {
    fn len(&self) -> usize {
        match *self {
            Grid::Steps { n, .. } | Grid::Cycle { n, .. } => n,
        }
    }

    /// The fraction of a cycle at its point `i`.
    fn fraction(n: usize, i: usize) -> f64 {
        i as f64 / (n - 1) as f64
    }

    /// Time `i` in the motion's unit: s, or percent of a cycle.
    fn time(&self, i: usize) -> f64 {
        match *self {
            Grid::Steps { start, step, .. } => start + i as f64 * step,
            Grid::Cycle { n, .. } => 100.0 * Grid::fraction(n, i),
        }
    }

    /// Time `i` in seconds of the data.
    fn seconds(&self, i: usize) -> f64 {
        match *self {
            Grid::Steps { start, step, .. } => start + i as f64 * step,
            Grid::Cycle { start, end, n } => start + Grid::fraction(n, i) * (end - start),
        }
    }

    /// A time in the motion's unit in seconds of the data.
    fn to_seconds(self, t: f64) -> f64 {
        match self {
            Grid::Steps { .. } => t,
            Grid::Cycle { start, end, .. } => start + t / 100.0 * (end - start),
        }
    }

    /// The step in the motion's unit, when there are two samples or more.
    fn step(&self) -> Option<f64> {
        match *self {
            Grid::Steps { step, n, .. } => (n >= 2).then_some(step),
            Grid::Cycle { n, .. } => Some(100.0 / (n - 1) as f64),
        }
    }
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
    /// `q`, `qd`, `qdd` of length `times.len() · n_coords`, row-major.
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
        let uniform_step = uniform_step(&times);
        Ok(Motion {
            n_coords,
            source: Source::Samples { times, q, qd, qdd },
            uniform_step,
        })
    }

    /// `trajectory` on `grid` (times inside the trajectory's span).
    pub(super) fn on_grid(trajectory: Trajectory, grid: Grid) -> Motion {
        Motion {
            n_coords: trajectory.n_coords(),
            uniform_step: grid.step(),
            source: Source::Splines { trajectory, grid },
        }
    }

    /// Number of samples (the steps of a run, the points of a cycle); at
    /// least one.
    pub fn n_samples(&self) -> usize {
        match &self.source {
            Source::Splines { grid, .. } => grid.len(),
            Source::Samples { times, .. } => times.len(),
        }
    }

    /// Number of coordinates per sample.
    pub fn n_coords(&self) -> usize {
        self.n_coords
    }

    /// Time of sample `i`: s, or percent of the cycle for
    /// [`Motion::cycle`] motions. A grid's time `i` is `start + i · step`
    /// (not accumulated).
    ///
    /// # Panics
    /// If `i ≥ n_samples`.
    pub fn time(&self, i: usize) -> f64 {
        assert!(i < self.n_samples(), "sample {i} of {}", self.n_samples());
        match &self.source {
            Source::Splines { grid, .. } => grid.time(i),
            Source::Samples { times, .. } => times[i],
        }
    }

    /// The first and the last sample time (same unit as [`Motion::time`]).
    pub fn span(&self) -> (f64, f64) {
        (self.time(0), self.time(self.n_samples() - 1))
    }

    /// Every sample time, computed into a new vector of `n_samples`
    /// values (for tests and offline tools; a loop asks [`Motion::time`]).
    pub fn times(&self) -> Vec<f64> {
        (0..self.n_samples()).map(|i| self.time(i)).collect()
    }

    /// q, q̇, q̈ of sample `i` into the caller's buffers of length
    /// `n_coords`; coordinates the motion does not prescribe are 0.
    /// Allocates nothing.
    ///
    /// # Panics
    /// If `i ≥ n_samples` or a buffer's length is not `n_coords`.
    pub fn row_into(&self, i: usize, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let f = self.n_coords;
        assert!(
            q.len() == f && qd.len() == f && qdd.len() == f,
            "buffers must hold n_coords values"
        );
        assert!(i < self.n_samples(), "sample {i} of {}", self.n_samples());
        match &self.source {
            Source::Splines { trajectory, grid } => {
                trajectory.evaluate(grid.seconds(i), q, qd, qdd)
            }
            Source::Samples {
                q: sq,
                qd: sqd,
                qdd: sqdd,
                ..
            } => {
                let r = i * f..(i + 1) * f;
                q.copy_from_slice(&sq[r.clone()]);
                qd.copy_from_slice(&sqd[r.clone()]);
                qdd.copy_from_slice(&sqdd[r]);
            }
        }
    }

    /// Sample `i` of q, q̇, q̈ as three new vectors (for tests and offline
    /// tools; a loop uses [`Motion::row_into`]).
    ///
    /// # Panics
    /// If `i ≥ n_samples`.
    pub fn row(&self, i: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let f = self.n_coords;
        let (mut q, mut qd, mut qdd) = (vec![0.0; f], vec![0.0; f], vec![0.0; f]);
        self.row_into(i, &mut q, &mut qd, &mut qdd);
        (q, qd, qdd)
    }

    /// Whether coordinate `k` comes from a column (else it is held at 0).
    pub fn prescribed(&self, k: usize) -> bool {
        match &self.source {
            Source::Splines { trajectory, .. } => trajectory.prescribed(k),
            Source::Samples { .. } => k < self.n_coords,
        }
    }

    /// For a normalised cycle, its (start, end) in s of the source data.
    pub fn cycle(&self) -> Option<(f64, f64)> {
        match &self.source {
            Source::Splines {
                grid: Grid::Cycle { start, end, .. },
                ..
            } => Some((*start, *end)),
            _ => None,
        }
    }

    /// The grid step (s or %) when the samples are uniformly spaced.
    pub fn uniform_step(&self) -> Option<f64> {
        self.uniform_step
    }

    /// Bytes the motion holds on the heap: a trajectory's spline knots
    /// (two values per knot and prescribed coordinate, at the file's rate),
    /// or the hand-made samples. Independent of the grid's step.
    pub fn heap_bytes(&self) -> usize {
        match &self.source {
            Source::Splines { trajectory, .. } => trajectory.heap_bytes(),
            Source::Samples { times, q, qd, qdd } => {
                [times, q, qd, qdd]
                    .iter()
                    .map(|v| v.capacity())
                    .sum::<usize>()
                    * size_of::<f64>()
            }
        }
    }

    /// q, q̇, q̈ at time `t` (same unit as [`Motion::time`]) into the
    /// caller's buffers of length `n_coords`: a trajectory's splines at
    /// `t`, hand-made samples interpolated as in the module header. Before
    /// the first sample time (or at NaN) the first sample is held, after the
    /// last one the last. q̇ and q̈ are per second, also for a cycle.
    /// Allocates nothing.
    ///
    /// # Panics
    /// If a buffer's length is not `n_coords`.
    pub fn sample(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> SampleAt {
        let f = self.n_coords;
        assert!(
            q.len() == f && qd.len() == f && qdd.len() == f,
            "buffers must hold n_coords values"
        );
        let n = self.n_samples();
        let (first, last) = self.span();
        if t.is_nan() || t < first {
            self.row_into(0, q, qd, qdd);
            return SampleAt::Before;
        }
        if t > last {
            self.row_into(n - 1, q, qd, qdd);
            return SampleAt::After;
        }
        match &self.source {
            Source::Splines { trajectory, grid } => {
                trajectory.evaluate(grid.to_seconds(t), q, qd, qdd)
            }
            Source::Samples {
                times,
                q: sq,
                qd: sqd,
                qdd: sqdd,
            } => {
                if n == 1 || t == last {
                    self.row_into(n - 1, q, qd, qdd);
                    return SampleAt::Inside;
                }
                let i = interval(times, self.uniform_step, t);
                let (t0, t1) = (times[i], times[i + 1]);
                let h = t1 - t0;
                let s = (t - t0) / h;
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let (a, b) = (i * f, (i + 1) * f);
                for k in 0..f {
                    let (q0, q1) = (sq[a + k], sq[b + k]);
                    let (v0, v1) = (sqd[a + k], sqd[b + k]);
                    let (w0, w1) = (sqdd[a + k], sqdd[b + k]);
                    q[k] = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1;
                    qd[k] = h00 * v0 + h10 * h * w0 + h01 * v1 + h11 * h * w1;
                    qdd[k] = (1.0 - s) * w0 + s * w1;
                }
            }
        }
        SampleAt::Inside
    }
}

/// The `i` with `times[i] ≤ t < times[i + 1]`, for `t` inside the grid
/// and before its last time (at least two times).
fn interval(times: &[f64], uniform_step: Option<f64>, t: f64) -> usize {
    let n = times.len();
    let i = match uniform_step {
        Some(h) => {
            let guess = (((t - times[0]) / h).floor().max(0.0) as usize).min(n - 2);
            // Rounding of the guess can be one off either way.
            if times[guess] > t {
                guess.saturating_sub(1)
            } else if times[guess + 1] <= t {
                (guess + 1).min(n - 2)
            } else {
                guess
            }
        }
        None => times.partition_point(|&x| x <= t).saturating_sub(1),
    };
    i.min(n - 2)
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
