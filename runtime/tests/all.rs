//! Every integration test of this crate in one binary: one link step
//! instead of one per file. Each file is a module of its own; the slow
//! tier, where there is one, is tests/slow.rs.

// The counting allocator watches only the thread a test asks it to
// (`hilc_tests::alloc::allocations_in`), so every module may share it.
#[global_allocator]
static GLOBAL: hilc_tests::alloc::Counting = hilc_tests::alloc::Counting;

mod hil_force_control;
mod motion;
mod motion_alloc;
mod optimize;
mod optimize_alloc;
mod protocol;
mod protocol_alloc;
mod record;
mod record_alloc;
