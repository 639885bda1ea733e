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
//! - one cycle's pushes of a real-time loop at 1 kHz (seven records, 196
//!   values, as the THR walking scenario records), the loop's thread under
//!   the real-time settings, against the same spot without them and
//!   against a plain copy of the same words into a local buffer.
//!
//! `HILC_BENCH_PART=throughput,size,latency,cycle` picks parts. Not run by
//! `cargo test`; the numbers depend on the machine.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use hilc_runtime::realtime::{CpuSetAside, DEFAULT_PRIORITY, RealTime};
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
    // The recorder only creates files: each compression's run replaces the last.
    let _ = std::fs::remove_file(path);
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
    let part = |name: &str| {
        std::env::var("HILC_BENCH_PART").map_or(true, |v| v.split(',').any(|p| p.trim() == name))
    };
    if part("throughput") {
        throughput(&dir);
    }
    if part("size") {
        size(&dir);
    }
    if part("latency") {
        latency(&dir);
    }
    if part("cycle") {
        cycle_pushes(&dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn throughput(dir: &Path) {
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
}

fn size(dir: &Path) {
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
}

fn latency(dir: &Path) {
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
}

/// Sleeps until shortly before `deadline`, then spins to it (the
/// coupling's real-time pacing).
fn wait_until(deadline: Instant, mut before: impl FnMut()) {
    let now = Instant::now();
    if deadline > now + Duration::from_micros(200) {
        std::thread::sleep(deadline - now - Duration::from_micros(150));
    }
    before();
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// One cycle's records of a real-time loop at 1 kHz, as the run loops push
/// them: the topics of the THR walking scenario's recording (196 values in
/// seven records), the loop's thread under the real-time settings of a
/// paced run, the writer nudged after each cycle. Timed: the cycle's pushes
/// alone, against the same spot without them and against copying the same
/// words into a local buffer warmed the same way (the floor: a copy with
/// no queue).
fn cycle_pushes(dir: &Path) {
    const WIDTHS: [usize; 7] = [84, 49, 21, 21, 7, 7, 7];
    const CYCLES: usize = 20_000;
    let topics: Vec<Topic> = WIDTHS
        .iter()
        .enumerate()
        .map(|(t, &w)| Topic::new(format!("/t{t}"), (0..w).map(|k| (format!("x{k}"), "1"))))
        .collect();
    let values: Vec<Vec<f64>> = WIDTHS
        .iter()
        .map(|&w| (0..w).map(|k| k as f64 * 0.25).collect())
        .collect();
    println!(
        "\none cycle's pushes at 1 kHz ({} records, {} values), sleep-then-spin pacing, {} cycles, in ns",
        WIDTHS.len(),
        WIDTHS.iter().sum::<usize>(),
        CYCLES
    );
    let aside = CpuSetAside::take(None);
    let (recorder, mut sink) = record::start(
        &dir.join("cycle.mcap"),
        topics,
        Vec::new(),
        RecorderConfig::default(),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let rt = RealTime::enter(DEFAULT_PRIORITY, aside.as_ref().map(CpuSetAside::cpu));
    println!("  loop thread: {}", rt.describe());
    // The kinds of cycle in turn, so that each sees the same machine.
    const KINDS: usize = 4;
    let mut times: [Vec<u64>; KINDS] =
        std::array::from_fn(|_| Vec::with_capacity(CYCLES / KINDS + 1));
    let mut scratch = vec![0u64; WIDTHS.iter().map(|w| w + 2).sum()];
    let start = Instant::now();
    for i in 0..CYCLES {
        let kind = i % KINDS;
        wait_until(start + Duration::from_millis(i as u64 + 1), || {
            if kind == 2 {
                sink.prepare();
            }
            if kind == 3 {
                // As `prepare` warms the ring: a store per cache line.
                scratch.iter_mut().step_by(8).for_each(|w| *w = 0);
                black_box(&scratch);
            }
        });
        // The loop pushes what its step has just computed: values in the
        // cache.
        black_box(values.iter().map(|v| v.iter().sum::<f64>()).sum::<f64>());
        let t0 = Instant::now();
        if kind == 0 {
            black_box(&values);
        } else if kind == 3 {
            let mut at = 0;
            for (t, v) in values.iter().enumerate() {
                scratch[at] = t as u64;
                scratch[at + 1] = i as u64;
                for (d, x) in scratch[at + 2..at + 2 + v.len()].iter_mut().zip(v.iter()) {
                    *d = x.to_bits();
                }
                at += 2 + v.len();
            }
            black_box(&scratch);
        } else {
            for (t, v) in values.iter().enumerate() {
                black_box(sink.push(TopicId(t as u16), i as u64 * 1_000_000, black_box(v)));
            }
        }
        times[kind].push(t0.elapsed().as_nanos() as u64);
        if kind == 1 || kind == 2 {
            sink.nudge();
        }
    }
    drop(rt);
    drop(aside);
    let dropped = sink.dropped();
    drop(sink);
    recorder.finish().unwrap();
    let names = [
        "no recording",
        "pushes",
        "pushes, prepared",
        "copy to a local buffer",
    ];
    for (name, ns) in names.iter().zip(times) {
        let d = distribution(ns);
        println!(
            "  {name:<18} median {:>6}  p99 {:>6}  p99.9 {:>6}  max {:>7}",
            d.median, d.p99, d.p999, d.max
        );
    }
    println!("  dropped: {dropped}");
}
