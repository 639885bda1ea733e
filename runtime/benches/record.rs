//! Recorder benchmark (`cargo bench -p hilc-runtime --bench record`).
//!
//! Reports, for 100-field records:
//! - sustained throughput: records/s from the first push until `finish`
//!   returns, the pusher retrying whenever the queue is full;
//! - file size per simulated minute at 1 kHz (60 000 records of smooth
//!   signals, and of random bits as the incompressible worst case);
//! - the latency of one `push` while the writer runs, paced at 20 kHz,
//!   against the same loop that does not record (median, p99, p99.9, max).
//!
//! Not run by `cargo test`; the numbers depend on the machine.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use hilc_runtime::record::{self, Compression, RecorderConfig, Topic, TopicId};

const WIDTH: usize = 100;

fn topic() -> Topic {
    Topic::new("/state", (0..WIDTH).map(|k| (format!("x{k}"), "rad")))
}

fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-record-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Smooth, model-like signals: each field a sinusoid of its own frequency.
fn smooth(i: u64, out: &mut [f64; WIDTH]) {
    let t = i as f64 * 1e-3;
    for (k, v) in out.iter_mut().enumerate() {
        *v = (t * (0.5 + k as f64 * 0.13)).sin() * (1.0 + k as f64);
    }
}

/// Random bits: nothing for the compressor to find.
fn noisy(i: u64, out: &mut [f64; WIDTH]) {
    let mut x = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    for v in out.iter_mut() {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        *v = f64::from_bits(x);
    }
}

/// Records `n` rows as fast as the writer takes them; returns (seconds, bytes).
fn record_all(
    path: &Path,
    n: u64,
    compression: Compression,
    fill: fn(u64, &mut [f64; WIDTH]),
) -> (f64, u64) {
    let cfg = RecorderConfig {
        compression,
        ..Default::default()
    };
    let (recorder, mut sink) = record::start(path, vec![topic()], Vec::new(), cfg).unwrap();
    let mut row = [0.0; WIDTH];
    let started = Instant::now();
    for i in 0..n {
        fill(i, &mut row);
        while !sink.push(TopicId(0), i * 1_000_000, &row) {
            std::hint::spin_loop();
        }
    }
    let stats = recorder.finish().unwrap();
    (started.elapsed().as_secs_f64(), stats.bytes)
}

struct Distribution {
    median: u64,
    p99: u64,
    p999: u64,
    max: u64,
}

fn distribution(mut ns: Vec<u64>) -> Distribution {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q) as usize];
    Distribution {
        median: at(0.5),
        p99: at(0.99),
        p999: at(0.999),
        max: *ns.last().unwrap(),
    }
}

/// Runs `body` once per period for `n` periods, spinning in between;
/// collects the nanoseconds each call reports.
fn paced(n: usize, period: Duration, mut body: impl FnMut(u64) -> u64) -> Vec<u64> {
    let mut ns = Vec::with_capacity(n);
    let mut next = Instant::now();
    for i in 0..n {
        next += period;
        ns.push(body(i as u64));
        while Instant::now() < next {
            std::hint::spin_loop();
        }
    }
    ns
}

fn main() {
    let dir = scratch();
    println!("hilc-runtime recorder, {WIDTH}-field records\n");

    println!("sustained throughput (200 000 records, smooth signals)");
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let (secs, bytes) = record_all(&dir.join("throughput.mcap"), 200_000, compression, smooth);
        println!(
            "  {:<5} {:>10.0} records/s  {:>7.1} MB/s written",
            format!("{compression:?}"),
            200_000.0 / secs,
            bytes as f64 / secs / 1e6
        );
    }

    println!("\nfile size per simulated minute at 1 kHz (60 000 records)");
    for (name, fill) in [
        ("smooth", smooth as fn(u64, &mut [f64; WIDTH])),
        ("random", noisy),
    ] {
        for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
            let (_, bytes) = record_all(&dir.join("size.mcap"), 60_000, compression, fill);
            println!(
                "  {name:<6} {:<5} {:>7.2} MB/min",
                format!("{compression:?}"),
                bytes as f64 / 1e6
            );
        }
    }

    println!("\npush latency, paced at 20 kHz for 3 s (60 000 pushes), in ns");
    let n = 60_000;
    let period = Duration::from_micros(50);
    let mut row = [0.0; WIDTH];
    // Only the push is timed; the baseline times the same spot without it
    // (the clock's own cost).
    let baseline = paced(n, period, |i| {
        smooth(i, &mut row);
        let t0 = Instant::now();
        black_box(&row);
        t0.elapsed().as_nanos() as u64
    });
    let cfg = RecorderConfig::default();
    let (recorder, mut sink) =
        record::start(&dir.join("latency.mcap"), vec![topic()], Vec::new(), cfg).unwrap();
    let recording = paced(n, period, |i| {
        smooth(i, &mut row);
        let t0 = Instant::now();
        black_box(sink.push(TopicId(0), i * 50_000, black_box(&row)));
        t0.elapsed().as_nanos() as u64
    });
    let dropped = sink.dropped();
    recorder.finish().unwrap();
    for (name, ns) in [("no recording", baseline), ("push, writer on", recording)] {
        let d = distribution(ns);
        println!(
            "  {name:<16} median {:>6}  p99 {:>6}  p99.9 {:>6}  max {:>7}",
            d.median, d.p99, d.p999, d.max
        );
    }
    println!("  dropped while paced: {dropped}");
    let _ = std::fs::remove_dir_all(&dir);
}
