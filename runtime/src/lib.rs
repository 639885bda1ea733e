//! hilc-runtime: the fixed-step loop over a compiled model.
//!
//! - [`forward`]: forward dynamics (accelerations, loops included) and the
//!   run of a forward-dynamics scenario.
//! - [`integrate`]: fixed-step integrators over the forward dynamics.
//! - [`inverse`]: inverse dynamics with both static-optimisation stages and
//!   the reactions, and the run of an inverse-dynamics scenario.
//! - [`linalg`]: small allocation-free dense solves.
//! - [`motion`]: measured motions (OpenSim `.mot`/`.sto`, CSV) smoothed and
//!   differentiated into q, q̇, q̈ on the model's step.
//! - [`optimize`]: static optimisation, loop and muscle redundancy (the per-step QPs).
//! - [`realtime`]: memory locking and `SCHED_FIFO` for the thread of a paced loop.
//! - [`reactions`]: reactions completed with muscle and loop forces; the outputs the runtime owns.
//! - [`record`]: every step of a run to an MCAP file, read back, CSV export.
//! - [`rig`]: the HiL exchange with a robot, simulated rigs, the UDP protocol.
//! - [`run`]: what both run loops share: pacing, progress, stop reasons,
//!   summaries, the recording's layout and clock, the rig exchange.

pub mod forward;
pub mod integrate;
pub mod inverse;
pub mod linalg;
pub mod motion;
pub mod optimize;
pub mod reactions;
pub mod realtime;
pub mod record;
pub mod rig;
pub mod run;
