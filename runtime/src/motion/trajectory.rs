//! From a table to smooth coordinate trajectories: column mapping, unit
//! scaling, zero-phase smoothing, and a natural cubic spline per
//! coordinate from which q, q̇ and q̈ are read at any time.
//!
//! Steps, in order:
//! 1. **Map** every [`ColumnMap`] to its column (an unknown label is an
//!    error with a did-you-mean among the file's labels) and multiply by its
//!    scale (unit factor × sign: `knee_flex = -knee_angle_r deg` has scale
//!    `−π/180`).
//! 2. **Uniform grid**: the samples are placed on the grid of the file's
//!    mean step, `h = (t_last − t_first)/(n − 1)`, by linear interpolation.
//!    For uniformly sampled files this is the identity up to the rounding of
//!    the written times (OpenSim writes 600 Hz times to four decimals).
//! 3. **Smooth** ([`Smoothing::Butterworth`]): filtfilt of a 4th-order
//!    Butterworth low-pass, odd-reflection padding (see [`super::butterworth`]).
//! 4. **Differentiate**: a natural cubic spline through the filtered
//!    samples, padding included (so the spline's own end conditions fall
//!    outside the data); q̇ and q̈ are its exact derivatives.
//!
//! A trajectory on a grid ([`Trajectory::resample`], a normalised cycle) is
//! a [`Motion`] that keeps these splines and evaluates them per sample: no
//! sample is stored, so its memory is the knots', at the file's rate.
//!
//! Why a Butterworth filter and not a smoothing spline: it is the method of
//! the gait-analysis literature the motion files come from (OpenSim's own
//! tools filter IK results this way), its one parameter is the cut-off a
//! model writes (`smooth 6 Hz`) with a known frequency response, and it
//! needs no estimate of the noise variance or cross-validation to choose a
//! smoothing weight. The interpolating spline on top adds no smoothing; it
//! only makes the three signals exact derivatives of one C² curve.
//!
//! Known limit: odd reflection makes the smoothed signal point-symmetric
//! about each end sample, so the smoothed q̈ tends to 0 at the first and
//! last sample. Inverse dynamics within about one cut-off period of either
//! end of a trial should be read with that in mind (pick a cycle inside).

use super::butterworth::Butterworth;
use super::error::{MotionError, MotionErrorKind as K, did_you_mean};
use super::sampled::{Grid, Motion};
use super::spline::UniformSpline;
use super::table::Table;

/// One prescribed coordinate: `q[coordinate] = scale · column` (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnMap {
    /// Index of the coordinate in the model's coordinate order.
    pub coordinate: usize,
    /// Label of the column in the file.
    pub column: String,
    /// Unit factor × sign: SI value per file value (`π/180` for degrees).
    pub scale: f64,
}

impl ColumnMap {
    /// `q[coordinate] = scale · column`.
    pub fn new(coordinate: usize, column: impl Into<String>, scale: f64) -> ColumnMap {
        ColumnMap {
            coordinate,
            column: column.into(),
            scale,
        }
    }
}

/// Radians per degree, the unit factor of an angle column with
/// `inDegrees=yes`.
pub const DEGREE: f64 = std::f64::consts::PI / 180.0;

/// How the samples are smoothed before differentiation.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Smoothing {
    /// None: the spline interpolates the raw samples.
    None,
    /// Zero-phase 4th-order Butterworth low-pass (forward and backward),
    /// combined gain ½ at `cutoff_hz`.
    Butterworth { cutoff_hz: f64 },
}

/// Fewest rows a trajectory is built from.
pub const MIN_SAMPLES: usize = 4;

/// Smooth trajectories of `n_coords` coordinates over the span of a table.
/// Coordinates no map prescribes are held at zero (see
/// [`Trajectory::prescribed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    n_coords: usize,
    splines: Vec<Option<UniformSpline>>,
    start: f64,
    end: f64,
    sample_rate_hz: f64,
}

impl Trajectory {
    /// Maps, smooths and fits `table`'s columns (steps in the module header).
    ///
    /// Errors: unknown column (with a suggestion), coordinate index
    /// ≥ `n_coords` or mapped twice, zero or non-finite scale, fewer than
    /// [`MIN_SAMPLES`] rows, cut-off not below the Nyquist frequency.
    pub fn new(
        table: &Table,
        maps: &[ColumnMap],
        n_coords: usize,
        smoothing: Smoothing,
    ) -> Result<Trajectory, MotionError> {
        let mut columns = Vec::with_capacity(maps.len());
        let mut seen = vec![false; n_coords];
        for map in maps {
            let Some(index) = table.column_index(&map.column) else {
                let suggestion =
                    did_you_mean(&map.column, table.data_labels().iter().map(String::as_str));
                return Err(MotionError::at_line(
                    table.label_line(),
                    K::UnknownColumn {
                        column: map.column.clone(),
                        suggestion,
                    },
                ));
            };
            if map.coordinate >= n_coords {
                return Err(MotionError::new(K::CoordinateOutOfRange {
                    coordinate: map.coordinate,
                    n_coords,
                }));
            }
            if std::mem::replace(&mut seen[map.coordinate], true) {
                return Err(MotionError::new(K::CoordinateMappedTwice {
                    coordinate: map.coordinate,
                }));
            }
            if !(map.scale.is_finite() && map.scale != 0.0) {
                return Err(MotionError::new(K::BadScale {
                    column: map.column.clone(),
                    scale: map.scale,
                }));
            }
            columns.push(index);
        }
        let times = table.times();
        let n = times.len();
        if n < MIN_SAMPLES {
            return Err(MotionError::new(K::TooFewSamples {
                needed: MIN_SAMPLES,
                found: n,
            }));
        }
        let (start, end) = (times[0], times[n - 1]);
        let step = (end - start) / (n - 1) as f64;
        let sample_rate_hz = 1.0 / step;
        let filter = match smoothing {
            Smoothing::None => None,
            Smoothing::Butterworth { cutoff_hz } => {
                Some(Butterworth::low_pass(cutoff_hz, sample_rate_hz)?)
            }
        };
        let mut splines: Vec<Option<UniformSpline>> = vec![None; n_coords];
        for (map, &index) in maps.iter().zip(&columns) {
            let uniform = to_uniform_grid(times, table.column_at(index), start, step, map.scale);
            let spline = match &filter {
                None => UniformSpline::new(start, step, uniform),
                Some(f) => {
                    let pad = f.pad_length(n);
                    UniformSpline::new(start - pad as f64 * step, step, f.filtfilt_padded(&uniform))
                }
            };
            splines[map.coordinate] = Some(spline);
        }
        Ok(Trajectory {
            n_coords,
            splines,
            start,
            end,
            sample_rate_hz,
        })
    }

    /// Number of coordinates (length of every q, q̇, q̈ vector).
    pub fn n_coords(&self) -> usize {
        self.n_coords
    }

    /// Whether coordinate `k` is prescribed by a column (else held at 0).
    pub fn prescribed(&self, k: usize) -> bool {
        self.splines.get(k).is_some_and(Option::is_some)
    }

    /// First time of the data, s.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// Last time of the data, s.
    pub fn end(&self) -> f64 {
        self.end
    }

    /// Rate of the uniform grid the data was placed on, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// q (rad or m), q̇ (per s), q̈ (per s²) at time `t` (s, clamped to the
    /// data span) into the caller's buffers of length `n_coords`.
    /// Allocates nothing.
    ///
    /// # Panics
    /// If a buffer's length is not `n_coords`.
    pub fn evaluate(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        assert!(
            q.len() == self.n_coords && qd.len() == self.n_coords && qdd.len() == self.n_coords
        );
        let t = t.clamp(self.start, self.end);
        for (k, spline) in self.splines.iter().enumerate() {
            (q[k], qd[k], qdd[k]) = spline.as_ref().map_or((0.0, 0.0, 0.0), |s| s.evaluate(t));
        }
    }

    /// The trajectory sampled every `step` seconds over the whole data span
    /// (from the first time; the last sample is the last grid time not
    /// after the data's end). The motion keeps a copy of the splines and
    /// evaluates them when a sample is asked for.
    pub fn resample(&self, step: f64) -> Result<Motion, MotionError> {
        self.resample_span(self.start, self.end, step)
    }

    /// The trajectory sampled every `step` seconds from `start` to at most
    /// `end` (both s, inside the data span, `start ≤ end`).
    pub fn resample_span(&self, start: f64, end: f64, step: f64) -> Result<Motion, MotionError> {
        if !(step.is_finite() && step > 0.0) {
            return Err(MotionError::new(K::BadStep { step }));
        }
        self.check_span(start, end, false)?;
        // Times as start + k·step (not accumulated); a relative slack so
        // that an end an exact number of steps away is included.
        let n = ((end - start) / step + 1e-9).floor() as usize + 1;
        Ok(Motion::on_grid(
            self.clone(),
            Grid::Steps { start, step, n },
        ))
    }

    /// One cycle from `start` to `end` (s) normalised to 0‥100 %: `points`
    /// samples at equal fractions of the cycle, times in percent. q̇ and q̈
    /// stay per second (SI), not per percent. Like [`Trajectory::resample`],
    /// the motion evaluates a copy of the splines.
    pub fn normalise_cycle(
        &self,
        start: f64,
        end: f64,
        points: usize,
    ) -> Result<Motion, MotionError> {
        if points < 2 {
            return Err(MotionError::new(K::BadCyclePoints { points }));
        }
        self.check_span(start, end, true)?;
        Ok(Motion::on_grid(
            self.clone(),
            Grid::Cycle {
                start,
                end,
                n: points,
            },
        ))
    }

    /// Bytes the trajectory holds on the heap: per prescribed coordinate
    /// two values per knot (the samples with their padding, and the
    /// spline's second derivatives), plus one slot per coordinate.
    pub fn heap_bytes(&self) -> usize {
        let slots = self.splines.capacity() * size_of::<Option<UniformSpline>>();
        slots
            + self
                .splines
                .iter()
                .flatten()
                .map(UniformSpline::heap_bytes)
                .sum::<usize>()
    }

    fn check_span(&self, start: f64, end: f64, strict: bool) -> Result<(), MotionError> {
        let slack = 1e-9 * (1.0 + self.end.abs().max(self.start.abs()));
        let ordered = if strict { start < end } else { start <= end };
        if !(ordered && start >= self.start - slack && end <= self.end + slack) {
            return Err(MotionError::new(K::BadSpan {
                start,
                end,
                data_start: self.start,
                data_end: self.end,
            }));
        }
        Ok(())
    }
}

/// `scale · values` linearly interpolated at `start + i·step`, one value per
/// sample of `times`.
fn to_uniform_grid(times: &[f64], values: &[f64], start: f64, step: f64, scale: f64) -> Vec<f64> {
    let n = times.len();
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for i in 0..n {
        let t = if i == n - 1 {
            times[n - 1]
        } else {
            start + i as f64 * step
        };
        while j + 2 < n && times[j + 1] <= t {
            j += 1;
        }
        let w = ((t - times[j]) / (times[j + 1] - times[j])).clamp(0.0, 1.0);
        out.push(scale * ((1.0 - w) * values[j] + w * values[j + 1]));
    }
    out
}
