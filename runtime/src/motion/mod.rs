//! Measured motions for inverse dynamics: OpenSim `.mot`/`.sto` and CSV
//! tables in, q, q̇, q̈ of the model's coordinates on the model's step out.
//!
//! ```text
//! text ─► Table::parse ─► Trajectory::new(table, maps, n_coords, smoothing) ─► resample(step) ─► Motion::sample(t, q, qd, qdd)
//!         header, labels,   column map × scale, uniform grid,                    or normalise_cycle   allocation-free, for the
//!         checked rows      Butterworth filtfilt, natural cubic spline           (0‥100 %)            real-time loop
//! ```
//!
//! - [`table`]: parsing, both OpenSim header styles and CSV; every malformed
//!   input is a [`MotionError`] with its line and column.
//! - [`trajectory`]: column mapping, smoothing (zero-phase 4th-order
//!   Butterworth, the choice argued there), differentiation, resampling and
//!   cycle normalisation.
//! - [`butterworth`]: the filter, its frequency response and edge padding.
//! - [`spline`]: natural cubic splines with exact derivatives.
//! - [`sampled`]: the precomputed [`Motion`] and its interpolation.
//!
//! Invariants: nothing here reads files (callers hand in the text) or
//! depends on the language crate — the checked model's `motion` block is
//! turned into [`ColumnMap`]s by the caller; no input panics; all the work
//! happens before the loop, and [`Motion::sample`] allocates nothing.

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
