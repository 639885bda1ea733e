//! Measured motions for inverse dynamics: OpenSim `.mot`/`.sto` and CSV
//! tables in, q, q̇, q̈ of the model's coordinates on the model's step out.
//!
//! ```text
//! text ─► Table::parse ─► Trajectory::new(table, maps, n_coords, smoothing) ─► resample(step) ─────► Motion::row_into(i, q, qd, qdd)
//!         header, labels,   column map × scale, uniform grid at the file's      or normalise_cycle    Motion::sample(t, q, qd, qdd)
//!         checked rows      mean step, Butterworth filtfilt, natural cubic      (0‥100 %): the        the splines evaluated at step i
//!                           spline per coordinate (knots at the file's rate)    splines + a grid      or time t: allocation-free, O(1),
//!                                                                               (start, step, n)      for the real-time loop
//! ```
//!
//! - [`table`]: parsing, both OpenSim header styles and CSV; every malformed
//!   input is a [`MotionError`] with its line and column.
//! - [`trajectory`]: column mapping, smoothing (zero-phase 4th-order
//!   Butterworth, the choice argued there), differentiation, resampling and
//!   cycle normalisation.
//! - [`butterworth`]: the filter, its frequency response and edge padding.
//! - [`spline`]: natural cubic splines with exact derivatives.
//! - [`sampled`]: [`Motion`], a trajectory on a time grid evaluated per
//!   sample (or hand-made samples and their interpolation).
//!
//! Invariants: nothing here reads files (callers hand in the text) or
//! depends on the language crate — the checked model's `motion` block is
//! turned into [`ColumnMap`]s by the caller; no input panics. Parsing,
//! smoothing and the spline fits happen before the loop; a [`Motion`] holds
//! the splines' knots at the file's rate, not its samples, so its memory
//! ([`Motion::heap_bytes`]) grows with the file's rows and not with the
//! number of steps, and sample `i` is computed when asked for — bit for bit
//! [`Trajectory::evaluate`] at the grid time `start + i · step`. In the
//! loop, [`Motion::row_into`] and [`Motion::sample`] allocate, lock and
//! print nothing and cost O(1) per step (the spline interval from the time
//! on its uniform knots).

pub mod butterworth;
pub mod error;
pub mod sampled;
pub mod spline;
pub mod table;
pub mod trajectory;

pub use butterworth::Butterworth;
pub use error::{MotionError, MotionErrorKind};
pub use sampled::{Motion, SampleAt};
pub use table::{Table, TableFormat};
pub use trajectory::{ColumnMap, DEGREE, MIN_SAMPLES, Smoothing, Trajectory};
