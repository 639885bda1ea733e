//! The UDP link over loopback: a `UdpRig` against `serve` on a thread, with
//! a fault-injecting proxy between them for loss (random, in bursts),
//! delay, reordering, duplication, corrupted and truncated packets, wrong
//! session ids and strangers. Each case checks the defined reaction: the
//! right counter, `Late` for exactly the cycles that lost their packets,
//! never a stale or duplicate measurement applied, `Lost` when the rig
//! stops, falls silent or goes away — and no panic on either side.
//!
//! The served rig is an echo rig: displacements = forces × 1e-6, torques =
//! −positions, tick and time echoed, so every measurement tells which
//! command it answers.

use hilc_runtime::rig::protocol::{self, MessageType};
use hilc_runtime::rig::udp::{ServeOptions, ServeSummary, UdpRig, UdpRigOptions, serve};
use hilc_runtime::rig::{
    Channel, Command, Exchange, Measurement, Rig, RigCounters, RigError, RigSetup, StopCode,
    rig_status,
};
use hilc_tests::rng::Rng;
use hilc_tests::udp_proxy::{
    Fault, Proxy, Ticks, lose, on_ticks, pass, reorder, reseal, taken, tick_of, twice,
};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

// ------------------------------------------------------------- the echo rig

#[derive(Default)]
struct EchoRig {
    calls: Arc<AtomicU64>,
    refuse: bool,
    /// `exchange` answers `Late` (writing nothing) on these ticks.
    late_on: Option<fn(u64) -> bool>,
    /// `exchange` answers `Lost` from this tick on.
    lost_at: Option<u64>,
}

impl Rig for EchoRig {
    fn name(&self) -> String {
        "echo".into()
    }
    fn connect(&mut self, setup: &RigSetup) -> Result<(), RigError> {
        if self.refuse {
            return Err(RigError::new(format!(
                "echo rig: cannot serve {} force channels",
                setup.force.len()
            )));
        }
        Ok(())
    }
    fn exchange(&mut self, c: &Command, m: &mut Measurement) -> Exchange {
        self.calls.fetch_add(1, Ordering::Relaxed);
        if self.lost_at.is_some_and(|t| c.tick >= t) {
            return Exchange::Lost;
        }
        if self.late_on.is_some_and(|f| f(c.tick)) {
            return Exchange::Late;
        }
        m.tick_echo = c.tick;
        m.time = c.time;
        m.status = rig_status::READY;
        for (d, f) in m.displacements.iter_mut().zip(&c.forces) {
            *d = f * 1e-6;
        }
        for (t, p) in m.torques.iter_mut().zip(&c.positions) {
            *t = -p;
        }
        Exchange::Fresh
    }
    fn disconnect(&mut self, _reason: StopCode) {}
}

fn setup() -> RigSetup {
    RigSetup {
        cycle: 0.002,
        position: vec![
            Channel::new("flexion", "rad"),
            Channel::new("adduction", "rad"),
            Channel::new("rotation", "rad"),
        ],
        force: vec![
            Channel::new("x", "m"),
            Channel::new("y", "m"),
            Channel::new("z", "m"),
        ],
        torque_feedback: true,
    }
}

/// The command of cycle `tick`: values that differ every tick.
fn command_for(tick: u64, c: &mut Command) {
    c.tick = tick;
    c.time = tick as f64 * 0.002;
    for (i, p) in c.positions.iter_mut().enumerate() {
        *p = (tick as f64 * 0.01 + i as f64).sin();
    }
    for (i, r) in c.rates.iter_mut().enumerate() {
        *r = (tick as f64 * 0.01 + i as f64).cos();
    }
    for (k, f) in c.forces.iter_mut().enumerate() {
        *f = 1000.0 * (tick as f64 * 0.02 + k as f64).sin() - 300.0;
    }
}

/// Whether `m` is exactly the echo of the command of its own tick — a
/// measurement mixed from two packets, or corrupted, fails this.
fn consistent(m: &Measurement) -> bool {
    let mut c = Command::new(&setup());
    command_for(m.tick_echo, &mut c);
    m.time.to_bits() == c.time.to_bits()
        && m.displacements
            .iter()
            .zip(&c.forces)
            .all(|(d, f)| d.to_bits() == (f * 1e-6).to_bits())
        && m.torques
            .iter()
            .zip(&c.positions)
            .all(|(t, p)| t.to_bits() == (-p).to_bits())
}

// ------------------------------------------------------------- the server

struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    handle: JoinHandle<Result<ServeSummary, RigError>>,
}

impl Server {
    fn start(rig: EchoRig, options: ServeOptions) -> Server {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = socket.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || serve(socket, Box::new(rig), options, &flag));
        Server { addr, stop, handle }
    }
    fn finish(self) -> ServeSummary {
        self.stop.store(true, Ordering::Relaxed);
        self.handle
            .join()
            .expect("the server does not panic")
            .expect("the server's socket works")
    }
}

fn serve_options() -> ServeOptions {
    ServeOptions {
        session_timeout: Duration::from_secs(2),
        poll: Duration::from_millis(5),
        max_sessions: None,
        key: None,
    }
}

fn client(addr: SocketAddr, reply_ms: u64) -> UdpRig {
    let mut rig = UdpRig::new(
        addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(reply_ms)),
            lost_after: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(2),
            hello_interval: Duration::from_millis(20),
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&setup()).expect("the session opens");
    rig
}

/// One exchange's outcome.
#[derive(Clone, Debug)]
struct Cycle {
    tick: u64,
    result: Exchange,
    measurement: Measurement,
}

fn run(rig: &mut UdpRig, ticks: std::ops::Range<u64>) -> Vec<Cycle> {
    let s = setup();
    let mut c = Command::new(&s);
    let mut m = Measurement::new(&s);
    let mut out = Vec::new();
    for tick in ticks {
        command_for(tick, &mut c);
        let result = rig.exchange(&c, &mut m);
        out.push(Cycle {
            tick,
            result,
            measurement: m.clone(),
        });
        if result == Exchange::Lost {
            break;
        }
    }
    out
}

/// The invariants of every run: a measurement is always one whole echo,
/// tick echoes of fresh cycles strictly increase, a late cycle leaves the
/// measurement as it was, and nothing answers a command not yet sent.
fn check_invariants(cycles: &[Cycle]) {
    let mut last: Option<&Measurement> = None;
    let mut last_echo = None;
    for cy in cycles {
        match cy.result {
            Exchange::Fresh => {
                assert!(
                    consistent(&cy.measurement),
                    "tick {}: a measurement not of one command",
                    cy.tick
                );
                assert!(
                    cy.measurement.tick_echo <= cy.tick,
                    "tick {}: echo from the future",
                    cy.tick
                );
                if let Some(e) = last_echo {
                    assert!(
                        cy.measurement.tick_echo > e,
                        "tick {}: stale or duplicate measurement applied",
                        cy.tick
                    );
                }
                last_echo = Some(cy.measurement.tick_echo);
            }
            Exchange::Late | Exchange::Lost => {
                if let Some(prev) = last {
                    assert_eq!(
                        &cy.measurement, prev,
                        "tick {}: a late cycle changed the measurement",
                        cy.tick
                    );
                }
            }
        }
        last = Some(&cy.measurement);
    }
}

fn fresh_on_time(cy: &Cycle) -> bool {
    cy.result == Exchange::Fresh && cy.measurement.tick_echo == cy.tick
}

fn drops_only(counters: &RigCounters) -> bool {
    counters.bad_crc == 0
        && counters.bad_length == 0
        && counters.wrong_session == 0
        && counters.old_sequence == 0
        && counters.stranger == 0
        && counters.other == 0
}

// ------------------------------------------------------------- cases

#[test]
fn a_clean_link_is_bit_identical_to_the_rig_in_process() {
    let late_on: fn(u64) -> bool = |t| t % 97 == 13;
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            late_on: Some(late_on),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let mut remote = client(server.addr, 50);
    assert_eq!(remote.rig_name(), "echo");
    let mut local = EchoRig {
        late_on: Some(late_on),
        ..EchoRig::default()
    };
    local.connect(&setup()).unwrap();

    let s = setup();
    let (mut c, mut m_remote, mut m_local) =
        (Command::new(&s), Measurement::new(&s), Measurement::new(&s));
    for tick in 0..400 {
        command_for(tick, &mut c);
        let r = remote.exchange(&c, &mut m_remote);
        // in process, a fresh measurement answers the command handed in
        // (the coupling presets `answers` so)
        let answers = m_local.answers;
        m_local.answers = c.tick;
        let l = local.exchange(&c, &mut m_local);
        if l != Exchange::Fresh {
            m_local.answers = answers;
        }
        assert_eq!(r, l, "tick {tick}");
        assert_eq!(m_remote, m_local, "tick {tick}");
        let bits = |m: &Measurement| {
            m.displacements
                .iter()
                .chain(&m.torques)
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&m_remote), bits(&m_local), "tick {tick}");
    }
    let counters = remote.counters();
    remote.disconnect(StopCode::Completed);
    let summary = server.finish();
    assert!(drops_only(&counters), "{counters:?}");
    assert_eq!(counters.sent, 401, "hello + 400 commands");
    assert_eq!(summary.commands, 400);
    assert_eq!(summary.sessions, 1);
    assert_eq!(summary.last_stop, Some(StopCode::Completed));
    assert!(drops_only(&summary.counters), "{:?}", summary.counters);
    assert_eq!(calls.load(Ordering::Relaxed), 400);
}

#[test]
fn random_loss_makes_exactly_the_lost_cycles_late() {
    let server = Server::start(EchoRig::default(), serve_options());
    let dropped = Ticks::default();
    let mut up = Rng::new(7);
    let mut down = Rng::new(11);
    let proxy = Proxy::start(
        server.addr,
        lose(dropped.clone(), move |_| up.chance(0.08)),
        lose(dropped.clone(), move |_| down.chance(0.08)),
    );
    let mut rig = client(proxy.addr, 20);
    let cycles = run(&mut rig, 0..150);
    check_invariants(&cycles);
    let dropped = taken(&dropped);
    assert!(dropped.len() >= 5, "the seeds drop something");
    for cy in &cycles {
        if dropped.contains(&cy.tick) {
            assert_ne!(cy.result, Exchange::Lost);
            assert!(
                !fresh_on_time(cy),
                "tick {}: its packet was dropped",
                cy.tick
            );
        } else {
            assert!(fresh_on_time(cy), "tick {}: {:?}", cy.tick, cy.result);
        }
    }
    assert!(drops_only(&rig.counters()), "{:?}", rig.counters());
    rig.disconnect(StopCode::Completed);
    proxy.close();
    server.finish();
}

#[test]
fn a_burst_of_loss_is_late_then_recovers() {
    let server = Server::start(EchoRig::default(), serve_options());
    let proxy = Proxy::start(
        server.addr,
        pass(),
        lose(Ticks::default(), |t| (40..60).contains(&t)),
    );
    let mut rig = client(proxy.addr, 10);
    let cycles = run(&mut rig, 0..100);
    check_invariants(&cycles);
    for cy in &cycles {
        if (40..60).contains(&cy.tick) {
            assert_eq!(cy.result, Exchange::Late, "tick {}", cy.tick);
            assert_eq!(
                cy.measurement.tick_echo, 39,
                "the last good measurement is held"
            );
        } else {
            assert!(fresh_on_time(cy), "tick {}: {:?}", cy.tick, cy.result);
        }
    }
    rig.disconnect(StopCode::Completed);
    proxy.close();
    server.finish();
}

#[test]
fn delayed_measurements_are_applied_late_and_in_order_then_dropped_as_old() {
    let server = Server::start(EchoRig::default(), serve_options());
    // answers of ticks 20..40 arrive 2.5 reply timeouts late
    let delayed = Box::new(|p: Vec<u8>| match tick_of(&p) {
        Some(t) if (20..40).contains(&t) => vec![(Duration::from_millis(25), p)],
        _ => vec![(Duration::ZERO, p)],
    });
    let proxy = Proxy::start(server.addr, pass(), delayed);
    let mut rig = client(proxy.addr, 10);
    let mut cycles = run(&mut rig, 0..80);
    // the last delayed answers arrive after newer ones were applied
    std::thread::sleep(Duration::from_millis(40));
    cycles.extend(run(&mut rig, 80..82));
    check_invariants(&cycles);
    assert!(cycles[..20].iter().all(fresh_on_time));
    assert!(cycles[20..40].iter().all(|cy| !fresh_on_time(cy)));
    let behind = cycles[20..42]
        .iter()
        .filter(|cy| cy.result == Exchange::Fresh && cy.measurement.tick_echo < cy.tick)
        .count();
    assert!(
        behind >= 5,
        "delayed answers are taken in later cycles ({behind})"
    );
    assert!(
        cycles[45..].iter().all(fresh_on_time),
        "on time again once the delay ends"
    );
    let counters = rig.counters();
    assert!(
        counters.old_sequence >= 1,
        "answers overtaken by newer ones are dropped as old: {counters:?}"
    );
    assert_eq!(
        counters.bad_crc + counters.bad_length + counters.wrong_session + counters.stranger,
        0
    );
    rig.disconnect(StopCode::Completed);
    proxy.close();
    server.finish();
}

#[test]
fn reordered_packets_are_never_applied_after_newer_ones() {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let proxy = Proxy::start(
        server.addr,
        reorder(Ticks::default(), |t| t % 10 == 3),
        reorder(Ticks::default(), |t| t % 10 == 7),
    );
    let mut rig = client(proxy.addr, 10);
    let cycles = run(&mut rig, 0..100);
    check_invariants(&cycles);
    for cy in &cycles {
        let swapped = cy.tick % 10 == 3 || cy.tick % 10 == 7;
        if swapped {
            assert_eq!(cy.result, Exchange::Late, "tick {}", cy.tick);
        } else {
            assert!(fresh_on_time(cy), "tick {}: {:?}", cy.tick, cy.result);
        }
    }
    // the held packets that came after newer ones
    let _ = run(&mut rig, 100..102);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    proxy.close();
    let summary = server.finish();
    assert_eq!(
        counters.old_sequence, 10,
        "measurements of ticks ≡ 7 mod 10 came after newer ones: {counters:?}"
    );
    assert_eq!(
        summary.counters.old_sequence, 10,
        "commands of ticks ≡ 3 mod 10 came after newer ones"
    );
    assert_eq!(
        calls.load(Ordering::Relaxed),
        102 - 10,
        "an old command is never applied"
    );
}

#[test]
fn duplicates_are_dropped_on_both_sides_and_never_applied_twice() {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let proxy = Proxy::start(server.addr, twice(), twice());
    let mut rig = client(proxy.addr, 20);
    let cycles = run(&mut rig, 0..120);
    check_invariants(&cycles);
    assert!(cycles.iter().all(fresh_on_time));
    let _ = run(&mut rig, 120..121);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(20));
    proxy.close();
    let summary = server.finish();
    // the accept is duplicated too (its copy has the same sequence number:
    // `old_sequence`)
    assert!(counters.old_sequence >= 120, "{counters:?}");
    assert_eq!(
        counters.bad_crc + counters.bad_length + counters.wrong_session + counters.stranger,
        0
    );
    // the hello and 121 commands twice; the stop's copy comes after the
    // session ended
    assert_eq!(
        summary.counters.old_sequence,
        1 + 121,
        "{:?}",
        summary.counters
    );
    assert_eq!(summary.counters.wrong_session, 1, "{:?}", summary.counters);
    assert_eq!(
        calls.load(Ordering::Relaxed),
        121,
        "each command applied once"
    );
}

/// Applies `change` to the packets of the ticks `pick` selects.
fn mangle(pick: fn(u64) -> bool, change: fn(&mut Vec<u8>)) -> Fault {
    on_ticks(Ticks::default(), pick, move |p| {
        change(p);
        true
    })
}

fn run_mangled(to_server: Fault, to_client: Fault) -> (Vec<Cycle>, RigCounters, ServeSummary, u64) {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let proxy = Proxy::start(server.addr, to_server, to_client);
    let mut rig = client(proxy.addr, 10);
    let cycles = run(&mut rig, 0..100);
    check_invariants(&cycles);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(10));
    proxy.close();
    let summary = server.finish();
    (cycles, counters, summary, calls.load(Ordering::Relaxed))
}

#[test]
fn corrupted_packets_fail_the_crc_and_their_cycles_are_late() {
    let up: fn(u64) -> bool = |t| t % 11 == 6;
    let down: fn(u64) -> bool = |t| t % 9 == 4;
    let flip: fn(&mut Vec<u8>) = |p| p[60] ^= 0x10;
    let (cycles, counters, summary, calls) = run_mangled(mangle(up, flip), mangle(down, flip));
    for cy in &cycles {
        assert_eq!(
            fresh_on_time(cy),
            !(up(cy.tick) || down(cy.tick)),
            "tick {}: {:?}",
            cy.tick,
            cy.result
        );
    }
    let (n_up, n_down) = (
        (0..100).filter(|&t| up(t)).count() as u64,
        (0..100).filter(|&t| down(t)).count() as u64,
    );
    assert_eq!(summary.counters.bad_crc, n_up);
    // a corrupted command is not answered, so its measurement is never corrupted
    let n_down_answered = (0..100).filter(|&t| down(t) && !up(t)).count() as u64;
    assert_eq!(counters.bad_crc, n_down_answered, "{counters:?}");
    assert_eq!(calls, 100 - n_up);
    assert!(n_down > 0);
}

#[test]
fn truncated_packets_are_refused_for_their_length() {
    let up: fn(u64) -> bool = |t| t % 13 == 5;
    let down: fn(u64) -> bool = |t| t % 8 == 3;
    let cut: fn(&mut Vec<u8>) = |p| {
        let n = p.len() - 5;
        p.truncate(n)
    };
    let (cycles, counters, summary, _) = run_mangled(mangle(up, cut), mangle(down, cut));
    for cy in &cycles {
        assert_eq!(
            fresh_on_time(cy),
            !(up(cy.tick) || down(cy.tick)),
            "tick {}",
            cy.tick
        );
    }
    assert_eq!(
        summary.counters.bad_length,
        (0..100).filter(|&t| up(t)).count() as u64
    );
    assert_eq!(
        counters.bad_length,
        (0..100).filter(|&t| down(t) && !up(t)).count() as u64
    );
}

#[test]
fn packets_of_another_session_are_dropped() {
    let up: fn(u64) -> bool = |t| t % 12 == 2;
    let down: fn(u64) -> bool = |t| t % 10 == 7;
    let other: fn(&mut Vec<u8>) = |p| {
        p[8] ^= 1;
        reseal(p)
    };
    let (cycles, counters, summary, calls) = run_mangled(mangle(up, other), mangle(down, other));
    for cy in &cycles {
        assert_eq!(
            fresh_on_time(cy),
            !(up(cy.tick) || down(cy.tick)),
            "tick {}",
            cy.tick
        );
    }
    let n_up = (0..100).filter(|&t| up(t)).count() as u64;
    assert_eq!(summary.counters.wrong_session, n_up);
    assert_eq!(
        counters.wrong_session,
        (0..100).filter(|&t| down(t) && !up(t)).count() as u64
    );
    assert_eq!(calls, 100 - n_up);
}

#[test]
fn strangers_are_dropped_and_a_second_model_is_told_the_rig_is_busy() {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let mut rig = client(server.addr, 20);
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let local = rig.local_addr().unwrap();
    let s = setup();
    let mut c = Command::new(&s);
    let mut buf = vec![0u8; 2048];
    let mut cycles = Vec::new();
    for tick in 0..60 {
        // a stranger sends a well-formed command of the session to the rig
        // and a well-formed measurement to the model, both "newer"
        let env = protocol::Envelope {
            session: rig.session(),
            sequence: 1_000_000 + tick,
            model_time: 0.0,
            timestamp_ns: 0,
        };
        command_for(tick + 500, &mut c);
        let n = protocol::encode_command(&mut buf, &env, &c).unwrap();
        stranger.send_to(&buf[..n], server.addr).unwrap();
        let mut fake = Measurement::new(&s);
        fake.tick_echo = tick + 1;
        let n = protocol::encode_measurement(&mut buf, &env, &fake).unwrap();
        stranger.send_to(&buf[..n], local).unwrap();
        std::thread::sleep(Duration::from_micros(200));
        cycles.extend(run(&mut rig, tick..tick + 1));
    }
    check_invariants(&cycles);
    assert!(cycles.iter().all(fresh_on_time));

    // a second model while the session is open
    let mut second = UdpRig::new(
        server.addr,
        UdpRigOptions {
            connect_timeout: Duration::from_millis(500),
            ..UdpRigOptions::default()
        },
    );
    let err = second.connect(&setup()).unwrap_err();
    assert!(err.message.contains("refused the session: busy"), "{err}");

    rig.disconnect(StopCode::Completed);
    let summary = server.finish();
    assert_eq!(summary.counters.stranger, 60, "{:?}", summary.counters);
    assert_eq!(
        calls.load(Ordering::Relaxed),
        60,
        "no stranger's command applied"
    );
    // the model's socket is connected: the kernel drops strangers before
    // the model sees them, so nothing of theirs is counted or applied
    assert_eq!(rig.counters().stranger + rig.counters().old_sequence, 0);
}

#[test]
fn a_stop_from_the_rig_is_lost_at_once_and_for_good() {
    let server = Server::start(
        EchoRig {
            lost_at: Some(50),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let mut rig = client(server.addr, 500);
    let start = Instant::now();
    let cycles = run(&mut rig, 0..100);
    assert!(
        start.elapsed() < Duration::from_millis(400),
        "a stop is not waited out"
    );
    check_invariants(&cycles);
    assert_eq!(cycles.len(), 51);
    assert!(cycles[..50].iter().all(fresh_on_time));
    assert_eq!(cycles[50].result, Exchange::Lost);
    assert_eq!(
        rig.stop_received(),
        Some((StopCode::RigLost, "the rig is lost"))
    );
    assert_eq!(run(&mut rig, 51..52)[0].result, Exchange::Lost);
    rig.disconnect(StopCode::RigLost);
    let summary = server.finish();
    assert_eq!(summary.last_stop, Some(StopCode::RigLost));
}

#[test]
fn stopping_the_server_stops_the_session() {
    let server = Server::start(EchoRig::default(), serve_options());
    let mut rig = client(server.addr, 20);
    assert!(run(&mut rig, 0..20).iter().all(fresh_on_time));
    server.stop.store(true, Ordering::Relaxed);
    let summary = server.handle.join().unwrap().unwrap();
    assert_eq!(summary.last_stop, Some(StopCode::Interrupted));
    let cycles = run(&mut rig, 20..30);
    assert_eq!(cycles.last().unwrap().result, Exchange::Lost);
    assert_eq!(
        rig.stop_received().map(|s| s.0),
        Some(StopCode::Interrupted)
    );
}

#[test]
fn silence_is_lost_after_the_configured_time() {
    let server = Server::start(EchoRig::default(), serve_options());
    let silent: fn(u64) -> bool = |t| t >= 30;
    let proxy = Proxy::start(server.addr, pass(), lose(Ticks::default(), silent));
    let lost_after = Duration::from_millis(100);
    let mut rig = UdpRig::new(
        proxy.addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(5)),
            lost_after,
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&setup()).unwrap();
    let s = setup();
    let (mut c, mut m) = (Command::new(&s), Measurement::new(&s));
    let mut last_fresh = Instant::now();
    let mut lost = None;
    for tick in 0..1000 {
        command_for(tick, &mut c);
        match rig.exchange(&c, &mut m) {
            Exchange::Fresh => last_fresh = Instant::now(),
            Exchange::Late => assert!(tick >= 30),
            Exchange::Lost => {
                lost = Some((tick, last_fresh.elapsed()));
                break;
            }
        }
    }
    let (tick, after) = lost.expect("the rig is lost");
    assert!(tick > 30);
    assert!(after >= lost_after, "lost after {after:?}");
    assert!(
        after < lost_after + Duration::from_millis(60),
        "lost only after {after:?}"
    );
    rig.disconnect(StopCode::RigLost);
    proxy.close();
    // the server times the silent session out by itself
    server.finish();
}

#[test]
fn an_unreachable_rig_is_lost_at_once() {
    let server = Server::start(EchoRig::default(), serve_options());
    let proxy = Proxy::start(server.addr, pass(), pass());
    let mut rig = UdpRig::new(
        proxy.addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(20)),
            lost_after: Duration::from_secs(30),
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&setup()).unwrap();
    assert!(run(&mut rig, 0..10).iter().all(fresh_on_time));
    // nobody listens at the rig's address any more
    proxy.close();
    let start = Instant::now();
    let cycles = run(&mut rig, 10..100);
    assert_eq!(cycles.last().unwrap().result, Exchange::Lost);
    assert!(
        start.elapsed() < Duration::from_millis(500),
        "the port-unreachable is seen: {:?}",
        start.elapsed()
    );
    server.finish();
}

#[test]
fn a_rig_that_cannot_serve_rejects_with_its_reason() {
    let server = Server::start(
        EchoRig {
            refuse: true,
            ..EchoRig::default()
        },
        serve_options(),
    );
    let mut rig = UdpRig::new(server.addr, UdpRigOptions::default());
    let err = rig.connect(&setup()).unwrap_err();
    assert!(
        err.message
            .contains("refused the session: echo rig: cannot serve 3 force channels"),
        "{err}"
    );
    assert_eq!(
        rig.exchange(&Command::new(&setup()), &mut Measurement::new(&setup())),
        Exchange::Lost
    );
    let summary = server.finish();
    assert_eq!(summary.sessions, 0);
}

#[test]
fn no_rig_at_the_address_times_out() {
    let nobody = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let mut rig = UdpRig::new(
        nobody,
        UdpRigOptions {
            connect_timeout: Duration::from_millis(200),
            hello_interval: Duration::from_millis(50),
            ..UdpRigOptions::default()
        },
    );
    let start = Instant::now();
    let err = rig.connect(&setup()).unwrap_err();
    assert!(start.elapsed() < Duration::from_millis(600));
    assert!(err.message.contains("no answer to"), "{err}");
}

#[test]
fn sessions_follow_one_another_and_a_late_accept_is_repeated() {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        ServeOptions {
            max_sessions: Some(3),
            ..serve_options()
        },
    );
    for k in 0..2 {
        let mut rig = client(server.addr, 20);
        let cycles = run(&mut rig, 0..50);
        assert!(cycles.iter().all(fresh_on_time), "session {k}");
        rig.disconnect(StopCode::Completed);
    }
    // the first accept of the third session is lost: the repeated hello gets it again
    let mut first = true;
    let lose_first_accept: Fault = Box::new(move |p| {
        let accept = p.get(6..8) == Some(&(MessageType::Accept as u16).to_le_bytes()[..]);
        if accept && std::mem::take(&mut first) {
            vec![]
        } else {
            vec![(Duration::ZERO, p)]
        }
    });
    let proxy = Proxy::start(server.addr, pass(), lose_first_accept);
    let mut rig = client(proxy.addr, 20);
    assert!(run(&mut rig, 0..50).iter().all(fresh_on_time));
    rig.disconnect(StopCode::Completed);
    // the server returns by itself after its third session
    let summary = server.handle.join().unwrap().unwrap();
    proxy.close();
    assert_eq!(summary.sessions, 3);
    assert_eq!(summary.commands, 150);
    assert_eq!(calls.load(Ordering::Relaxed), 150);
}

#[test]
fn garbage_does_not_stop_the_server() {
    let server = Server::start(EchoRig::default(), serve_options());
    let noise = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = Rng::new(99);
    let mut buf = vec![0u8; 4096];
    let mut hello = vec![0u8; 4096];
    let env = protocol::Envelope {
        session: 5,
        sequence: 1,
        model_time: 0.0,
        timestamp_ns: 0,
    };
    let hello_len = protocol::encode_hello(&mut hello, &env, &setup()).unwrap();
    // the session and sequence of every mangled hello the server may take
    let mut valid = Vec::new();
    for i in 0..2000 {
        let packet: &[u8] = if i % 2 == 0 {
            let len = (rng.next_u64() % 300) as usize;
            for b in &mut buf[..len] {
                *b = rng.next_u64() as u8;
            }
            &buf[..len]
        } else {
            // a hello with one byte changed, re-sealed half of the time
            buf[..hello_len].copy_from_slice(&hello[..hello_len]);
            let at = (rng.next_u64() as usize) % hello_len;
            buf[at] ^= (rng.next_u64() as u8) | 1;
            if i % 4 == 1 {
                reseal(&mut buf[..hello_len]);
            }
            if let Ok(p) = protocol::decode_packet(&buf[..hello_len])
                && p.header.kind == MessageType::Hello
                && protocol::decode_hello(&p).is_ok()
                && p.header.envelope.session != 0
            {
                valid.push((p.header.envelope.session, p.header.envelope.sequence));
            }
            &buf[..hello_len]
        };
        noise.send_to(packet, server.addr).unwrap();
        if i % 50 == 49 {
            // within the socket's receive buffer
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    std::thread::sleep(Duration::from_millis(50));
    // a mangled hello may have opened a session for the noise socket: a
    // fresh model then waits for it to time out, so end it with a stop —
    // the session of the last hello taken, with a sequence number just
    // after one of its hellos (the last the server applied is among them)
    if let Some(&(open, _)) = valid.last() {
        let mut seqs: Vec<u64> = valid
            .iter()
            .filter(|(s, _)| *s == open)
            .map(|(_, q)| *q)
            .collect();
        seqs.sort_unstable();
        for q in seqs {
            let stop_env = protocol::Envelope {
                session: open,
                sequence: q.wrapping_add(1),
                model_time: 0.0,
                timestamp_ns: 0,
            };
            let n = protocol::encode_stop(&mut buf, &stop_env, StopCode::Completed, "").unwrap();
            noise.send_to(&buf[..n], server.addr).unwrap();
        }
    }
    std::thread::sleep(Duration::from_millis(20));
    let mut rig = client(server.addr, 20);
    assert!(run(&mut rig, 0..20).iter().all(fresh_on_time));
    rig.disconnect(StopCode::Completed);
    let summary = server.finish();
    let c = summary.counters;
    assert!(c.received >= 2000);
    assert!(
        c.bad_crc + c.bad_length + c.other + c.wrong_session > 1000,
        "{c:?}"
    );
}

// ------------------------------------------------------------- forgeries

/// `p` with its sequence number moved by `ahead`, re-sealed (a forger who
/// sniffed the session: the right session id and CRC, no key).
fn forged(p: &[u8], ahead: u64) -> Vec<u8> {
    let mut q = p.to_vec();
    let seq = u64::from_le_bytes(q[16..24].try_into().unwrap());
    q[16..24].copy_from_slice(&seq.wrapping_add(ahead).to_le_bytes());
    // other values, so that an applied forgery would show
    let at = protocol::HEADER_LEN + 12;
    q[at..at + 8].copy_from_slice(&0.5f64.to_bits().to_le_bytes());
    reseal(&mut q);
    q
}

/// Passes every packet and, after the one of tick `at`, sends `forge` of it.
fn inject(at: u64, forge: fn(&[u8]) -> Vec<u8>) -> Fault {
    Box::new(move |p| {
        let mut out = vec![(Duration::ZERO, p.clone())];
        if tick_of(&p) == Some(at) {
            out.push((Duration::ZERO, forge(&p)));
        }
        out
    })
}

/// A packet on the session's path with a sniffed session id and a sequence
/// number 10⁹ ahead is dropped as beyond the window on either side: the
/// rig applies every real command and no forged one, the model takes every
/// measurement.
#[test]
fn a_forged_packet_far_ahead_is_dropped_and_the_session_goes_on() {
    let calls = Arc::new(AtomicU64::new(0));
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        serve_options(),
    );
    let proxy = Proxy::start(
        server.addr,
        inject(50, |p| forged(p, 1_000_000_000)),
        inject(100, |p| forged(p, 1_000_000_000)),
    );
    let mut rig = client(proxy.addr, 50);
    let cycles = run(&mut rig, 0..200);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(30));
    proxy.close();
    let summary = server.finish();

    check_invariants(&cycles);
    let on_time = cycles.iter().filter(|cy| fresh_on_time(cy)).count();
    assert!(on_time >= 195, "{on_time} of 200 cycles on time");
    assert_eq!(
        calls.load(Ordering::Relaxed),
        200,
        "every real command applied once"
    );
    assert_eq!(summary.commands, 200);
    assert_eq!(
        (
            summary.counters.out_of_window,
            summary.counters.old_sequence
        ),
        (1, 0),
        "{summary:?}"
    );
    assert_eq!(
        (counters.out_of_window, counters.old_sequence),
        (1, 0),
        "{counters:?}"
    );
}

/// The edge of the window: a packet exactly SEQUENCE_WINDOW ahead of the
/// last one applied is taken, one more is not.
#[test]
fn the_window_takes_a_gap_of_1024_and_no_more() {
    let server = Server::start(EchoRig::default(), serve_options());
    let model = UdpSocket::bind("127.0.0.1:0").unwrap();
    model
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut buf = vec![0u8; 4096];
    let env = |sequence| protocol::Envelope {
        session: 77,
        sequence,
        model_time: 0.0,
        timestamp_ns: 0,
    };
    let n = protocol::encode_hello(&mut buf, &env(1), &setup()).unwrap();
    model.send_to(&buf[..n], server.addr).unwrap();
    let (len, _) = model.recv_from(&mut buf).expect("the accept");
    let kind = protocol::decode_packet(&buf[..len]).unwrap().header.kind;
    assert_eq!(kind, MessageType::Accept);
    let mut c = Command::new(&setup());
    // 1 + 1024 is taken (answered), then 1025 + 1025 is not
    for (seq, taken) in [
        (1 + protocol::SEQUENCE_WINDOW, true),
        (2 + 2 * protocol::SEQUENCE_WINDOW, false),
    ] {
        command_for(seq, &mut c);
        let n = protocol::encode_command(&mut buf, &env(seq), &c).unwrap();
        model.send_to(&buf[..n], server.addr).unwrap();
        let answer = model.recv_from(&mut buf);
        assert_eq!(answer.is_ok(), taken, "sequence {seq}");
    }
    let summary = server.finish();
    assert_eq!(summary.commands, 1);
    assert_eq!(summary.counters.out_of_window, 1, "{summary:?}");
}

fn key(byte: u8) -> protocol::Key {
    protocol::Key::new(&[byte; 32]).unwrap()
}

fn keyed_client(addr: SocketAddr, key: protocol::Key) -> UdpRig {
    UdpRig::new(
        addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(50)),
            lost_after: Duration::from_secs(2),
            connect_timeout: Duration::from_millis(300),
            hello_interval: Duration::from_millis(20),
            key: Some(key),
            ..UdpRigOptions::default()
        },
    )
}

/// `p` with its tag zeroed and something changed, CRC renewed: a packet
/// made without the key.
fn untagged(p: &[u8]) -> Vec<u8> {
    let mut q = forged(p, 1);
    let end = q.len() - protocol::CRC_LEN;
    q[end - protocol::TAG_LEN..end].fill(0);
    reseal(&mut q);
    q
}

/// With a key on both sides the session runs as without; a packet without
/// a valid tag, on the session's path with the next sequence number, is
/// dropped and counted on either side and never answered; a model with
/// another key gets no session and no answer at all.
#[test]
fn with_a_key_only_authentic_packets_are_taken_and_others_are_never_answered() {
    let calls = Arc::new(AtomicU64::new(0));
    let options = ServeOptions {
        key: Some(key(1)),
        ..serve_options()
    };
    let server = Server::start(
        EchoRig {
            calls: calls.clone(),
            ..EchoRig::default()
        },
        options,
    );
    let proxy = Proxy::start(server.addr, inject(30, untagged), inject(60, untagged));
    let mut rig = keyed_client(proxy.addr, key(1));
    rig.connect(&setup())
        .expect("the same key opens the session");
    let cycles = run(&mut rig, 0..100);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(30));
    proxy.close();
    check_invariants(&cycles);
    let on_time = cycles.iter().filter(|cy| fresh_on_time(cy)).count();
    assert!(on_time >= 97, "{on_time} of 100 cycles on time");
    assert_eq!(calls.load(Ordering::Relaxed), 100);
    assert_eq!(counters.unauthenticated, 1, "{counters:?}");

    // another key: nothing comes back, and the model says why it may be
    let mut wrong = keyed_client(server.addr, key(2));
    let err = wrong.connect(&setup()).expect_err("no session");
    assert!(
        err.message.contains("no answer") && err.message.contains("same key"),
        "{err}"
    );
    // no key: the hello is not answered either, not even with a reject
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger
        .set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let mut buf = vec![0u8; 4096];
    let env = protocol::Envelope {
        session: 9,
        sequence: 1,
        model_time: 0.0,
        timestamp_ns: 0,
    };
    let n = protocol::encode_hello(&mut buf, &env, &setup()).unwrap();
    stranger.send_to(&buf[..n], server.addr).unwrap();
    assert!(
        stranger.recv_from(&mut buf).is_err(),
        "an answer to a hello without the key"
    );
    let summary = server.finish();
    assert_eq!(summary.sessions, 1, "{summary:?}");
    assert_eq!(summary.commands, 100);
    // the forged command, the wrong key's hellos, the stranger's hello
    assert!(summary.counters.unauthenticated >= 3, "{summary:?}");
    assert_eq!(
        summary.counters.other + summary.counters.stranger,
        0,
        "{summary:?}"
    );
}

/// Both sides number their packets 1, 2, 3, … in each session, the second
/// session of the same server too.
#[test]
fn each_side_numbers_its_packets_from_1_in_every_session() {
    type Seen = Arc<Mutex<Vec<(u64, u64)>>>;
    fn record(seen: Seen) -> Fault {
        Box::new(move |p| {
            if let Ok(packet) = protocol::decode_packet(&p) {
                let e = packet.header.envelope;
                seen.lock().unwrap().push((e.session, e.sequence));
            }
            vec![(Duration::ZERO, p)]
        })
    }
    let (up, down) = (Seen::default(), Seen::default());
    let server = Server::start(EchoRig::default(), serve_options());
    let proxy = Proxy::start(server.addr, record(up.clone()), record(down.clone()));
    let mut sessions = Vec::new();
    for _ in 0..2 {
        let mut rig = client(proxy.addr, 50);
        sessions.push(rig.session());
        run(&mut rig, 0..10);
        rig.disconnect(StopCode::Completed);
        std::thread::sleep(Duration::from_millis(30));
    }
    proxy.close();
    server.finish();
    for (side, seen) in [("model", up), ("rig", down)] {
        let seen = seen.lock().unwrap();
        for &id in &sessions {
            let seqs: Vec<u64> = seen
                .iter()
                .filter(|(s, _)| *s == id)
                .map(|(_, q)| *q)
                .collect();
            let want: Vec<u64> = (1..=seqs.len() as u64).collect();
            assert!(seqs.len() >= 11, "{side}: {seqs:?}");
            assert_eq!(seqs, want, "{side}, session {id:#x}");
        }
    }
}

// ------------------------------------------------------------- the coupling over the link

use hilc_runtime::rig::coupling::{Coupling, Limits, RigBinding, RigStop, Sequence, rig_flags};

fn binding(limits: Limits) -> RigBinding {
    RigBinding {
        setup: setup(),
        position: vec![0, 1, 2],
        force: vec![0, 1, 2],
        dislocation: None,
        limits,
        sequence: Sequence::immediate(),
        step: 0.002,
        real_time: false,
    }
}

/// Runs the coupling for `cycles` cycles with the force of channel 0 equal
/// to the tick (so that each measurement, an echo of a command, tells which
/// one); returns, per cycle, (tick, flags, the tick of the command whose
/// echo the model was given) and how the run ended.
/// Per cycle: (tick, flags, the tick the model's measurement answers).
type Seen = Vec<(u64, u32, u64)>;

fn couple(c: &mut Coupling, cycles: u64) -> (Seen, Result<(), RigStop>) {
    let mut seen = Vec::new();
    for tick in 0..cycles {
        let reaction = [tick as f64, 0.0, 0.0];
        let r = c.exchange(tick as f64 * 0.002, &[0.1; 3], &[0.0; 3], &reaction);
        let answered = (c.measured()[0] * 1e6).round() as u64;
        seen.push((tick, c.flags(), answered));
        if r.is_err() {
            return (seen, r);
        }
    }
    (seen, Ok(()))
}

/// With 20 ms of delay on the rig's answers (about 12 cycles here), every
/// measurement is stale: none drives the model, each is counted, and the
/// watchdog stops the run as for late ones. With a limit above the delay
/// the same answers are used — the limit is what decides.
#[test]
fn measurements_older_than_max_age_never_drive_the_model() {
    let delay = Duration::from_millis(20);
    let delayed = || -> Fault { Box::new(move |p| vec![(delay, p)]) };
    let options = UdpRigOptions {
        reply_timeout: Some(Duration::from_micros(1600)),
        lost_after: Duration::from_secs(2),
        hello_interval: Duration::from_millis(100),
        ..UdpRigOptions::default()
    };

    let server = Server::start(EchoRig::default(), serve_options());
    let proxy = Proxy::start(server.addr, pass(), delayed());
    let rig = UdpRig::new(proxy.addr, options.clone());
    let mut c = Coupling::connect(Box::new(rig), binding(Limits::default()), 3, 3).unwrap();
    let (seen, end) = couple(&mut c, 200);
    let stats = c.stats();
    c.stop(StopCode::Safety, &mut |_, _| {});
    proxy.close();
    server.finish();
    assert_eq!(end, Err(RigStop::Watchdog { late: 26 }), "{stats:?}");
    assert!(stats.stale >= 5, "{stats:?}");
    for &(tick, flags, answered) in &seen {
        assert_ne!(
            flags & rig_flags::LATE,
            0,
            "tick {tick}: a measurement used"
        );
        assert_eq!(
            answered, 0,
            "tick {tick}: the model saw the answer to {answered}"
        );
    }
    assert!(seen.iter().any(|s| s.1 & rig_flags::STALE != 0));

    let server = Server::start(EchoRig::default(), serve_options());
    let proxy = Proxy::start(server.addr, pass(), delayed());
    let rig = UdpRig::new(proxy.addr, options);
    let mut limits = Limits::default();
    limits.set("max_age", 40.0).unwrap();
    limits.set("late_stop", 100.0).unwrap();
    let mut c = Coupling::connect(Box::new(rig), binding(limits), 3, 3).unwrap();
    let (seen, end) = couple(&mut c, 80);
    let stats = c.stats();
    c.stop(StopCode::Completed, &mut |_, _| {});
    proxy.close();
    server.finish();
    assert_eq!(end, Ok(()));
    assert_eq!(stats.stale, 0, "{stats:?}");
    let used: Vec<u64> = seen
        .iter()
        .filter(|s| s.1 & rig_flags::LATE == 0)
        .map(|&(tick, _, answered)| tick - answered)
        .collect();
    assert!(used.len() >= 20, "{used:?}");
    assert!(
        used.iter().all(|&age| age > 2 && age <= 40),
        "ages {used:?}"
    );
}

/// A rig that ends the session itself (its server stopped) is reported
/// with its code and reason, not as lost.
#[test]
fn the_rigs_own_stop_is_reported_with_its_code_and_reason() {
    let server = Server::start(EchoRig::default(), serve_options());
    let rig = UdpRig::new(
        server.addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(50)),
            ..UdpRigOptions::default()
        },
    );
    let mut c = Coupling::connect(Box::new(rig), binding(Limits::default()), 3, 3).unwrap();
    assert_eq!(couple(&mut c, 20).1, Ok(()));
    let summary = server.finish();
    assert_eq!(summary.last_stop, Some(StopCode::Interrupted));
    let (_, end) = couple(&mut c, 20);
    assert_eq!(end, Err(RigStop::Lost));
    let stop = c.explain(RigStop::Lost);
    assert_eq!(
        stop,
        RigStop::RigStopped {
            code: StopCode::Interrupted,
            reason: "the rig's server was stopped".into()
        }
    );
    assert_eq!(
        stop.to_string(),
        "the rig ended the session with code 1 (Interrupted): the rig's server was stopped"
    );
    // other stops are left as they are
    assert_eq!(c.explain(RigStop::RigFault), RigStop::RigFault);
}
