//! Pushing a record allocates nothing: a counting global allocator (for this
//! test binary only) watches the pushing thread over 10 000 pushes of
//! 100-field records, events (a 2 KiB one too), refused and dropped pushes, while the writer
//! thread runs (and allocates as it likes) next to it.

use hilc_runtime::record::{self, RecorderConfig, Topic, TopicId};
use hilc_tests::alloc::allocations_in;

#[test]
fn push_allocates_nothing() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("record_alloc");
    // A fresh folder: the recorder only ever creates a file.
    let _ = std::fs::remove_dir_all(&dir);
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
    let long = "é".repeat(record::EVENT_TEXT_CAPACITY / 2);
    let n = allocations_in(|| {
        for i in 0..10_000u64 {
            values[(i % 100) as usize] = i as f64;
            accepted += u64::from(sink.push(TopicId(0), i * 1_000_000, &values));
            accepted += u64::from(sink.push(TopicId(1), i * 1_000_000, &[1e-6, 0.0]));
            // What a real-time loop does after its pushes, and before the
            // next cycle's.
            sink.nudge();
            sink.prepare();
            if i % 1000 == 0 {
                sink.push_event(
                    i * 1_000_000,
                    1,
                    "watchdog: step 2 ms late, dislocation risk high",
                );
                // an event as long as the longest hilc writes
                sink.push_event(i * 1_000_000, 2, &long);
                sink.push(TopicId(1), 0, &values); // refused: wrong width
            }
        }
    });
    assert_eq!(n, 0, "pushing allocated {n} times");
    assert_eq!(accepted, 20_000);
    assert_eq!(sink.rejected(), 10);
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.records, 20_000);
    assert_eq!(stats.events, 20);
    let events = record::read_recording(&dir.join("alloc.mcap"))
        .unwrap()
        .events;
    assert!(
        events
            .iter()
            .filter(|e| e.code == 2)
            .all(|e| e.text == long)
    );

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
