//! Sampling a prepared motion allocates nothing: a counting global
//! allocator (for this test binary only) watches 30 000 calls of
//! `Motion::sample` — inside the grid, on samples, before and after it, on
//! a uniform 1 ms grid, on an irregular grid and on a normalised cycle —
//! and of `Trajectory::evaluate`, after all preparation is done.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use hilc_runtime::motion::{ColumnMap, DEGREE, Motion, Smoothing, Table, Trajectory};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether allocations on this thread are counted.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` with this thread's allocations counted; returns the count.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    WATCHED.with(|w| w.set(true));
    f();
    WATCHED.with(|w| w.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn sample_allocates_nothing() {
    let ik = Table::parse(include_str!("data/motion/subject01_walk1_ik.mot")).unwrap();
    let maps = [
        ColumnMap::new(0, "hip_flexion_r", DEGREE),
        ColumnMap::new(1, "knee_angle_r", -DEGREE),
        ColumnMap::new(2, "ankle_angle_r", DEGREE),
    ];
    let trajectory =
        Trajectory::new(&ik, &maps, 4, Smoothing::Butterworth { cutoff_hz: 6.0 }).unwrap();
    let motion = trajectory.resample(0.001).unwrap();
    let cycle = trajectory.normalise_cycle(1.0, 2.1, 101).unwrap();
    let irregular = Motion::from_samples(
        vec![0.0, 0.3, 0.35, 1.0],
        1,
        vec![0.0, 1.0, 2.0, 3.0],
        vec![0.0; 4],
        vec![0.0; 4],
    )
    .unwrap();
    assert!(motion.uniform_step().is_some() && irregular.uniform_step().is_none());

    let (mut q, mut qd, mut qdd) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let (mut q1, mut qd1, mut qdd1) = ([0.0; 1], [0.0; 1], [0.0; 1]);
    let mut checksum = 0.0;
    let n = allocations_in(|| {
        for k in 0..10_000 {
            // 0.4 s … 4.1 s: before, through and after the 0.5 … 4 s grid.
            let t = 0.4 + 3.7 * k as f64 / 9_999.0;
            motion.sample(t, &mut q, &mut qd, &mut qdd);
            checksum += q[1] + qd[1] + qdd[1];
            cycle.sample(k as f64 / 99.0, &mut q, &mut qd, &mut qdd);
            checksum += q[0];
            irregular.sample(t - 0.5, &mut q1, &mut qd1, &mut qdd1);
            checksum += q1[0];
            trajectory.evaluate(t, &mut q, &mut qd, &mut qdd);
            checksum += qdd[2];
        }
    });
    assert!(checksum.is_finite());
    assert_eq!(n, 0, "sampling allocated {n} times");
}
