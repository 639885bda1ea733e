//! Cycle jitter of a paced real-time loop against a UDP rig over loopback
//! (`cargo bench -p hilc-runtime --bench cycle_jitter`).
//!
//! The loop runs on absolute deadlines t0 + k·T (T = 4 ms and 1 ms): it
//! sleeps with `std::thread::sleep` until shortly before each deadline,
//! spins on `Instant::now()` for the rest, then does one cycle's work — one
//! exchange of a `UdpRig` with `serve` on a thread of this process (the
//! oscillator sim behind it, ideal robot: one position channel `x` in m,
//! torque feedback) and ~10 µs of simulated model work (a busy loop that
//! computes the next command). Reported per cycle length:
//!
//! - wake-up lateness: the cycle's actual start − its deadline;
//! - period jitter: |start_k − start_{k−1} − T|;
//! - round trip: the duration of each exchange answered in time;
//! - deadline misses: cycles whose work ended after the next deadline, or
//!   whose exchange timed out, per 10⁵ cycles, and how far past the next
//!   deadline the worst one ended.
//!
//! Run first with the default scheduling, then — on Linux, if permitted —
//! with `mlockall(MCL_CURRENT | MCL_FUTURE)` and `SCHED_FIFO` priority 80
//! (set on the loop's thread; the server's thread, started afterwards,
//! inherits it). In a container without the privilege the calls fail and
//! only the default run is made.
//!
//! 2 500 cycles at 4 ms and 10 000 at 1 ms (10 s each); `HILC_BENCH_QUICK=1`
//! runs a tenth of them, and the misses per 10⁵ cycles are then marked as
//! extrapolated. Not run by `cargo test`; the numbers depend on the machine
//! and its load.

use hilc_runtime::realtime::{DEFAULT_PRIORITY, RealTime};
use hilc_runtime::rig::sim::{self, RobotConfig, SimKind, SimOptions};
use hilc_runtime::rig::udp::{ServeOptions, UdpRig, UdpRigOptions, serve};
use hilc_runtime::rig::{Channel, Command, Exchange, Measurement, Rig, RigSetup, StopCode};
use std::hint::black_box;
use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// The coarse sleep ends this long before the deadline; the rest is spun.
const SPIN_BEFORE: Duration = Duration::from_micros(150);
/// The simulated model work of one cycle.
const MODEL_WORK: Duration = Duration::from_micros(10);
/// Cycles run before the measured ones (sockets, caches, page faults).
const WARMUP: u64 = 50;

fn setup(cycle: f64) -> RigSetup {
    RigSetup {
        cycle,
        position: vec![Channel::new("x", "m")],
        force: Vec::new(),
        torque_feedback: true,
    }
}

/// Sleeps until ~`SPIN_BEFORE` before `deadline`, then spins to it.
fn wait_until(deadline: Instant) -> Instant {
    let now = Instant::now();
    if deadline > now + SPIN_BEFORE {
        std::thread::sleep(deadline - now - SPIN_BEFORE);
    }
    loop {
        let now = Instant::now();
        if now >= deadline {
            return now;
        }
        std::hint::spin_loop();
    }
}

/// The model's work: integrates a 1-DoF body on the measured spring force
/// for the next command, then busy-waits until `MODEL_WORK` has passed.
struct Model {
    x: f64,
    v: f64,
}

impl Model {
    fn step(&mut self, t: f64, cycle: f64, force: f64, command: &mut Command) {
        let start = Instant::now();
        // a 1 kg body driven at 2 Hz, pulled back by the rig's force
        let drive = 40.0 * (std::f64::consts::TAU * 2.0 * t).sin();
        self.v += cycle * (drive + force);
        self.x += cycle * self.v;
        // keep it bounded whatever comes back
        self.x = self.x.clamp(-0.1, 0.1);
        self.v = self.v.clamp(-10.0, 10.0);
        command.positions[0] = self.x;
        command.rates[0] = self.v;
        let mut acc = 0.0f64;
        while start.elapsed() < MODEL_WORK {
            acc = black_box(acc.mul_add(0.999_999, 1e-9));
        }
        black_box(acc);
    }
}

/// Median, p99 and maximum of `v` (ns); sorts it.
fn stats(v: &mut [i64]) -> Option<[i64; 3]> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let at = |q: f64| v[((v.len() as f64 - 1.0) * q).round() as usize];
    Some([at(0.5), at(0.99), v[v.len() - 1]])
}

/// One run's results.
struct Run {
    label: String,
    cycles: usize,
    lateness: Option<[i64; 3]>,
    jitter: Option<[i64; 3]>,
    round_trip: Option<[i64; 3]>,
    timeouts: usize,
    misses: usize,
    /// The latest end past the next deadline among the misses, ns.
    worst_ns: Option<i64>,
    /// The cycle at which the link was lost, if it was.
    lost_at: Option<usize>,
}

fn ns(d: Duration) -> i64 {
    d.as_nanos().min(i64::MAX as u128) as i64
}

/// `a − b` in ns, negative if `a` is earlier.
fn diff(a: Instant, b: Instant) -> i64 {
    if a >= b { ns(a - b) } else { -ns(b - a) }
}

fn measure(label: String, cycle: f64, cycles: usize) -> Result<Run, String> {
    let socket = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("cannot bind: {e}"))?;
    let addr = socket
        .local_addr()
        .map_err(|e| format!("no address: {e}"))?;
    let options = SimOptions {
        robot: RobotConfig::ideal(),
        ..SimOptions::default()
    };
    let rig_sim = sim::create(SimKind::Oscillator, &options).map_err(|e| e.message)?;
    let server = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        serve(
            socket,
            rig_sim,
            ServeOptions {
                max_sessions: Some(1),
                ..ServeOptions::default()
            },
            &stop,
        )
    });
    let s = setup(cycle);
    let mut rig = UdpRig::new(addr, UdpRigOptions::default());
    if let Err(e) = rig.connect(&s) {
        // the server ends by itself after its session timeout at the latest
        let _ = server.join();
        return Err(e.message);
    }
    let (mut c, mut m) = (Command::new(&s), Measurement::new(&s));
    let mut model = Model { x: 0.0, v: 0.0 };
    let period = Duration::from_secs_f64(cycle);
    let period_ns = ns(period);

    // written in place (touched now, so no page fault in the loop)
    let mut lateness = vec![i64::MIN; cycles];
    let mut jitter = vec![i64::MIN; cycles];
    let mut round_trip = vec![i64::MIN; cycles];
    let (mut n_jitter, mut n_rt) = (0usize, 0usize);
    let (mut timeouts, mut misses) = (0usize, 0usize);
    let mut worst_ns: Option<i64> = None;
    let mut lost_at = None;

    let total = WARMUP + cycles as u64;
    let t0 = Instant::now() + Duration::from_millis(2);
    let mut prev_start: Option<Instant> = None;
    for k in 0..total {
        let deadline = t0 + period * k as u32;
        let start = wait_until(deadline);
        c.tick = k;
        c.time = k as f64 * cycle;
        let sent = Instant::now();
        let r = rig.exchange(&c, &mut m);
        let back = Instant::now();
        let answered = r == Exchange::Fresh && m.tick_echo == k;
        model.step(c.time + cycle, cycle, m.torques[0], &mut c);
        let end = Instant::now();
        let over = diff(end, deadline + period);

        if k >= WARMUP {
            let i = (k - WARMUP) as usize;
            lateness[i] = diff(start, deadline);
            if let Some(p) = prev_start {
                jitter[n_jitter] = (diff(start, p) - period_ns).abs();
                n_jitter += 1;
            }
            if answered {
                round_trip[n_rt] = diff(back, sent);
                n_rt += 1;
            } else {
                timeouts += 1;
            }
            if !answered || over > 0 {
                misses += 1;
                if over > 0 {
                    worst_ns = Some(worst_ns.map_or(over, |w| w.max(over)));
                }
            }
        }
        prev_start = Some(start);
        if r == Exchange::Lost {
            lost_at = Some(k.saturating_sub(WARMUP) as usize);
            break;
        }
    }
    rig.disconnect(StopCode::Completed);
    match server.join() {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => eprintln!("{label}: the server failed: {e}"),
        Err(_) => eprintln!("{label}: the server thread panicked"),
    }
    let done = lost_at.unwrap_or(cycles);
    // a lost link: the cycles not run count as misses
    misses += cycles - done;
    let mut lateness: Vec<i64> = lateness.into_iter().filter(|&v| v != i64::MIN).collect();
    Ok(Run {
        label,
        cycles,
        lateness: stats(&mut lateness),
        jitter: stats(&mut jitter[..n_jitter]),
        round_trip: stats(&mut round_trip[..n_rt]),
        timeouts,
        misses,
        worst_ns,
        lost_at,
    })
}

fn print_table(runs: &[Run], quick: bool) {
    let w = runs
        .iter()
        .map(|r| r.label.chars().count())
        .max()
        .unwrap_or(0)
        .max(12)
        + 3;
    let head = format!("{:<34}", "");
    let mut line = head.clone();
    for r in runs {
        line += &format!("{:>w$}", r.label);
    }
    println!("{line}");
    let row = |name: &str, f: &dyn Fn(&Run) -> String| {
        let mut line = format!("{name:<34}");
        for r in runs {
            line += &format!("{:>w$}", f(r));
        }
        println!("{line}");
    };
    let us = |v: i64| format!("{:.2} µs", v as f64 / 1e3);
    let stat = |s: &Option<[i64; 3]>, i: usize| s.map_or("—".to_string(), |s| us(s[i]));
    row("cycles", &|r| format!("{}", r.cycles));
    for (name, pick) in [
        (
            "wake-up lateness",
            (|r: &Run| r.lateness) as fn(&Run) -> Option<[i64; 3]>,
        ),
        ("period jitter |period − T|", |r: &Run| r.jitter),
        ("round trip", |r: &Run| r.round_trip),
    ] {
        for (i, q) in ["median", "p99", "max"].iter().enumerate() {
            let label = if i == 0 {
                format!("{name}  {q}")
            } else {
                format!("{:>w$}", q, w = name.chars().count() + 2 + q.len())
            };
            row(&label, &|r| stat(&pick(r), i));
        }
    }
    row("exchange timeouts", &|r| format!("{}", r.timeouts));
    row("deadline misses", &|r| format!("{}", r.misses));
    let mark = if quick { " *" } else { "" };
    row(&format!("missed per 10⁵ cycles{mark}"), &|r| {
        format!("{:.0}", r.misses as f64 * 1e5 / r.cycles as f64)
    });
    row("worst miss: end past next deadline", &|r| {
        r.worst_ns.map_or("—".to_string(), us)
    });
    if runs.iter().any(|r| r.lost_at.is_some()) {
        row("link lost at cycle", &|r| {
            r.lost_at.map_or("—".to_string(), |k| k.to_string())
        });
    }
    if quick {
        println!(
            "* HILC_BENCH_QUICK=1: extrapolated from {} cycles per run",
            runs.iter().map(|r| r.cycles).min().unwrap_or(0)
        );
    }
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken
    let quick = std::env::var("HILC_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0");
    let scale = if quick { 10 } else { 1 };
    let plan = [(0.004, 2500 / scale), (0.001, 10_000 / scale)];
    println!(
        "Paced loop: absolute deadlines, sleep to {} µs before, then spin; per cycle one UdpRig exchange over \
         loopback with `serve` (sim:oscillator, ideal robot, x [m], torque feedback) + {} µs model work; \
         {WARMUP} warm-up cycles not counted; {} CPU(s){}",
        SPIN_BEFORE.as_micros(),
        MODEL_WORK.as_micros(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        if quick {
            "; HILC_BENCH_QUICK=1 (1/10 of the cycles)"
        } else {
            ""
        },
    );
    let mut runs = Vec::new();
    let run_all = |settings: &str, runs: &mut Vec<Run>| {
        for &(cycle, cycles) in &plan {
            let label = format!("{settings}, {:.0} ms", cycle * 1e3);
            match measure(label.clone(), cycle, cycles) {
                Ok(r) => runs.push(r),
                Err(e) => println!("{label}: not measured: {e}"),
            }
        }
    };
    run_all("default", &mut runs);
    // Held to the end: the scheduling and the locked memory stay in effect.
    let rt = RealTime::enter(DEFAULT_PRIORITY, None);
    for problem in rt.problems() {
        println!("real-time settings: {problem}");
    }
    let on = rt.priority().is_some() || rt.memory_locked();
    if !on {
        println!("real-time settings: none in effect; only the default-scheduling runs were made");
    } else {
        println!(
            "real-time settings in effect: {} (the server's thread inherits the scheduling)",
            rt.describe()
        );
        run_all("RT", &mut runs);
    }
    println!();
    print_table(&runs, quick);
    if on {
        println!("RT = {}", rt.describe());
    }
}
