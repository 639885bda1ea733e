//! Round trip of the UDP rig over loopback (`cargo bench -p hilc-runtime
//! --bench rig_latency`).
//!
//! A `UdpRig` exchanges with `serve` on a thread of this process (an echo
//! rig behind it: 3 position and 3 force channels, torque feedback), paced
//! at a 1 ms and a 4 ms cycle; each exchange's duration — send the command,
//! wait for the measurement answering it — is one round trip. Reports the
//! median, p99 and maximum, and the cycles that came back late. Also the
//! cost of encoding and decoding one command and one measurement.
//!
//! Not run by `cargo test`; the numbers depend on the machine and its load.

use hilc_runtime::rig::protocol::{self, Envelope};
use hilc_runtime::rig::udp::{ServeOptions, UdpRig, UdpRigOptions, serve};
use hilc_runtime::rig::{
    Channel, Command, Exchange, Measurement, Rig, RigError, RigSetup, StopCode,
};
use std::hint::black_box;
use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

struct Echo;

impl Rig for Echo {
    fn name(&self) -> String {
        "echo".into()
    }
    fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
        Ok(())
    }
    fn exchange(&mut self, c: &Command, m: &mut Measurement) -> Exchange {
        m.tick_echo = c.tick;
        m.time = c.time;
        for (d, f) in m.displacements.iter_mut().zip(&c.forces) {
            *d = f * 1e-6;
        }
        for (t, p) in m.torques.iter_mut().zip(&c.positions) {
            *t = -p;
        }
        Exchange::Fresh
    }
    fn disconnect(&mut self, _: StopCode) {}
}

fn setup(cycle: f64) -> RigSetup {
    RigSetup {
        cycle,
        position: ["flexion", "adduction", "rotation"]
            .iter()
            .map(|n| Channel::new(*n, "rad"))
            .collect(),
        force: ["x", "y", "z"]
            .iter()
            .map(|n| Channel::new(*n, "m"))
            .collect(),
        torque_feedback: true,
    }
}

struct Row {
    cycle_ms: f64,
    cycles: usize,
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    late: usize,
}

fn measure(cycle: f64, cycles: usize) -> Row {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    let server = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        serve(
            socket,
            Box::new(Echo),
            ServeOptions {
                max_sessions: Some(1),
                ..ServeOptions::default()
            },
            &stop,
        )
    });
    let s = setup(cycle);
    let mut rig = UdpRig::new(addr, UdpRigOptions::default());
    rig.connect(&s).unwrap();
    let (mut c, mut m) = (Command::new(&s), Measurement::new(&s));
    let period = Duration::from_secs_f64(cycle);
    let mut times = Vec::with_capacity(cycles);
    let mut late = 0;
    let mut next = Instant::now();
    for tick in 0..cycles as u64 {
        c.tick = tick;
        c.time = tick as f64 * cycle;
        c.positions[0] = (tick as f64 * 1e-3).sin();
        c.forces[2] = -500.0 + tick as f64;
        let t0 = Instant::now();
        let r = rig.exchange(&c, &mut m);
        let dt = t0.elapsed();
        match r {
            Exchange::Fresh if m.tick_echo == tick => times.push(dt),
            Exchange::Lost => panic!("the loopback rig was lost"),
            _ => late += 1,
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    rig.disconnect(StopCode::Completed);
    server.join().unwrap().unwrap();
    times.sort();
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let at = |q: f64| {
        times
            .get(((times.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .map_or(f64::NAN, us)
    };
    Row {
        cycle_ms: cycle * 1e3,
        cycles,
        median_us: at(0.5),
        p99_us: at(0.99),
        max_us: times.last().copied().map_or(f64::NAN, us),
        late,
    }
}

fn codec_ns() -> (f64, f64) {
    let s = setup(0.001);
    let mut c = Command::new(&s);
    let mut m = Measurement::new(&s);
    let mut buf = [0u8; 512];
    let n = 200_000;
    let t0 = Instant::now();
    for tick in 0..n {
        c.tick = tick;
        let env = Envelope {
            session: 1,
            sequence: tick,
            model_time: 0.0,
            timestamp_ns: 0,
        };
        let len = protocol::encode_command(&mut buf, &env, black_box(&c)).unwrap();
        let p = protocol::decode_packet(black_box(&buf[..len])).unwrap();
        protocol::decode_command(&p, &mut c).unwrap();
    }
    let command = t0.elapsed().as_secs_f64() * 1e9 / n as f64;
    let t0 = Instant::now();
    for tick in 0..n {
        m.tick_echo = tick;
        let env = Envelope {
            session: 1,
            sequence: tick,
            model_time: 0.0,
            timestamp_ns: 0,
        };
        let len = protocol::encode_measurement(&mut buf, &env, black_box(&m)).unwrap();
        let p = protocol::decode_packet(black_box(&buf[..len])).unwrap();
        protocol::decode_measurement(&p, &mut m).unwrap();
    }
    let measurement = t0.elapsed().as_secs_f64() * 1e9 / n as f64;
    (command, measurement)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken
    let rows = [measure(0.001, 3000), measure(0.004, 1000)];
    println!("UDP rig round trip over loopback (exchange → serve → echo rig → measurement)");
    println!(
        "{:>8} {:>7} {:>11} {:>9} {:>9} {:>6}",
        "cycle", "cycles", "median", "p99", "max", "late"
    );
    for r in &rows {
        println!(
            "{:>6.0} ms {:>7} {:>8.1} µs {:>6.1} µs {:>6.1} µs {:>6}",
            r.cycle_ms, r.cycles, r.median_us, r.p99_us, r.max_us, r.late
        );
    }
    let (command, measurement) = codec_ns();
    println!(
        "encode + decode: command {command:.0} ns, measurement {measurement:.0} ns (3 + 3 channels)"
    );
}
