//! Pushing a record allocates nothing: a counting global allocator (for this
//! test binary only) watches the pushing thread over 10 000 pushes of
//! 100-field records, events, refused and dropped pushes, while the writer
//! thread runs (and allocates as it likes) next to it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use hilc_runtime::record::{self, RecorderConfig, Topic, TopicId};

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
fn push_allocates_nothing() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("record_alloc");
    std::fs::create_dir_all(&dir).unwrap();
    let wide = Topic::new("/state", (0..100).map(|k| (format!("x{k}"), "rad")));
    let narrow = Topic::new("/status", [("step_time", "s"), ("flags", "1")]);

    // a queue large enough for every push: all are accepted
    let cfg = RecorderConfig {
        queue_capacity: 12_000,
        ..Default::default()
    };
    let (recorder, mut sink) = record::start(
        &dir.join("alloc.mcap"),
        vec![wide.clone(), narrow.clone()],
        Vec::new(),
        cfg,
    )
    .unwrap();
    let mut values = [0.0f64; 100];
    let mut accepted = 0u64;
    let n = allocations_in(|| {
        for i in 0..10_000u64 {
            values[(i % 100) as usize] = i as f64;
            accepted += u64::from(sink.push(TopicId(0), i * 1_000_000, &values));
            accepted += u64::from(sink.push(TopicId(1), i * 1_000_000, &[1e-6, 0.0]));
            if i % 1000 == 0 {
                sink.push_event(
                    i * 1_000_000,
                    1,
                    "watchdog: step 2 ms late, dislocation risk high",
                );
                sink.push(TopicId(1), 0, &values); // refused: wrong width
            }
        }
    });
    assert_eq!(n, 0, "pushing allocated {n} times");
    assert_eq!(accepted, 20_000);
    assert_eq!(sink.rejected(), 10);
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.records, 20_000);

    // a tiny queue with a stalled writer: almost every push is dropped
    let cfg = RecorderConfig {
        queue_capacity: 4,
        poll_interval: std::time::Duration::from_millis(200),
        ..Default::default()
    };
    let (recorder, mut sink) = record::start(
        &dir.join("alloc_full.mcap"),
        vec![wide, narrow],
        Vec::new(),
        cfg,
    )
    .unwrap();
    let n = allocations_in(|| {
        for i in 0..10_000u64 {
            sink.push(TopicId(0), i, &values);
        }
    });
    assert_eq!(n, 0, "dropping allocated {n} times");
    assert!(sink.dropped() > 9_000);
    recorder.finish().unwrap();
}
