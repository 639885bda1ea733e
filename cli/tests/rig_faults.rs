//! Faults on the link to `hilc rig serve` running as a separate process.
//!
//! - The fault matrix: a `UdpRig` in this process talks to `hilc rig serve
//!   --sim thr --set dead_time=0 --sessions 2` through a fault-injecting UDP
//!   proxy (seeded random loss, bursts of loss, delay, reordering,
//!   duplication, a corrupted byte, truncation, another session's id), or
//!   directly while a stranger sends to the server. Each case checks the
//!   defined reaction (docs/protocol.md §5): `Late` for exactly the cycles
//!   whose packets were lost, a late cycle leaves the measurement as it was,
//!   no duplicate or older packet is ever applied, and every malformed
//!   packet is counted by its receiver — this process's `RigCounters` and
//!   the server's, which it prints when it ends. Then a clean session on the
//!   same server process runs every cycle fresh, and the server ends by
//!   itself with status 0.
//! - The thr sim counts its exchanges: a measurement's rig time is k·T after
//!   the k-th command applied, so each fresh measurement tells exactly how
//!   many commands the server applied — lost, corrupted, old and stranger
//!   commands are seen not to be applied, duplicates not applied twice.
//! - `hilc run models/thr_hip.hil --rig udp://…` end to end, and with the
//!   server killed during the start-up and during the run.
//!
//! Cycles that get no answer cost the reply timeout (30 ms); all others run
//! as fast as loopback answers. A faulted cycle is never on time; of the
//! others a few may miss their reply timeout on a loaded machine (reported
//! on stderr, bounded by `allowed_misses`); the counters are exact.

use hilc_runtime::rig::protocol::{self, Envelope, MessageType};
use hilc_runtime::rig::udp::{UdpRig, UdpRigOptions};
use hilc_runtime::rig::{
    Channel, Command, Exchange, Measurement, Rig, RigCounters, RigSetup, StopCode,
};
use hilc_tests::rng::Rng;
use hilc_tests::udp_proxy::{
    Fault, Proxy, Ticks, lose, on_ticks, pass, reorder, reseal, taken, tick_of, twice,
};
use std::collections::HashSet;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

const HILC: &str = env!("CARGO_BIN_EXE_hilc");
const CYCLE: f64 = 0.002;
const REPLY_MS: u64 = 30;
/// The cycles of the clean session after each faulted one.
const CLEAN: u64 = 50;

// ------------------------------------------------------------- processes

/// A child process, killed when dropped (also when a test fails).
struct Proc(Child);

impl Proc {
    /// Waits at most `limit` for the process to end; its exit code (-1 if
    /// killed by a signal) and the time it took.
    fn wait(&mut self, limit: Duration) -> (i32, Duration) {
        let start = Instant::now();
        loop {
            if let Some(status) = self.0.try_wait().expect("try_wait") {
                return (status.code().unwrap_or(-1), start.elapsed());
            }
            assert!(
                start.elapsed() < limit,
                "the process did not end within {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A running `hilc rig serve --sim thr` and the address it listens on.
struct Server {
    proc: Proc,
    addr: SocketAddr,
}

impl Server {
    fn start(extra: &[&str]) -> Server {
        let child = Process::new(HILC)
            .args(["rig", "serve", "--sim", "thr", "--listen", "127.0.0.1:0"])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("hilc starts");
        let mut proc = Proc(child);
        let mut line = String::new();
        BufReader::new(proc.0.stdout.take().unwrap())
            .read_line(&mut line)
            .expect("the first line");
        let addr = line
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("first line: {line:?}"));
        Server {
            addr: addr.parse().expect("an address"),
            proc,
        }
    }

    /// The matrix's server: no dead time (a measurement echoes the tick it
    /// answers), two sessions (the faulted one and a clean one).
    fn for_matrix() -> Server {
        Server::start(&["--set", "dead_time=0", "--sessions", "2"])
    }

    /// Waits for the server to end by itself (after its `--sessions`): it
    /// must exit 0 without a panic; returns what it reports.
    fn finish(mut self) -> Served {
        let (status, _) = self.proc.wait(Duration::from_secs(5));
        let mut err = String::new();
        self.proc
            .0
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert_eq!(status, 0, "the server failed: {err}");
        assert!(!err.contains("panicked"), "{err}");
        Served::parse(&err)
    }
}

/// The server's closing report: `served S session(s), C command(s);
/// received R, sent N; dropped: …` (eight counts).
#[derive(Debug, Default, PartialEq, Eq)]
struct Served {
    sessions: u64,
    commands: u64,
    c: RigCounters,
}

impl Served {
    fn parse(stderr: &str) -> Served {
        let line = stderr
            .lines()
            .find(|l| l.starts_with("served "))
            .unwrap_or_else(|| panic!("no report: {stderr}"));
        let n: Vec<u64> = line
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|w| w.parse().ok())
            .collect();
        assert_eq!(n.len(), 12, "{line}");
        let c = RigCounters {
            received: n[2],
            sent: n[3],
            bad_crc: n[4],
            bad_length: n[5],
            wrong_session: n[6],
            old_sequence: n[7],
            stranger: n[8],
            other: n[9],
            out_of_window: n[10],
            unauthenticated: n[11],
        };
        Served {
            sessions: n[0],
            commands: n[1],
            c,
        }
    }
}

fn drops(c: &RigCounters) -> [u64; 6] {
    [
        c.bad_crc,
        c.bad_length,
        c.wrong_session,
        c.old_sequence,
        c.stranger,
        c.other,
    ]
}

// ------------------------------------------------------------- the model side

fn hip() -> RigSetup {
    RigSetup {
        cycle: CYCLE,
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

/// The command of cycle `tick`: a slow swing under a varying load.
fn command_for(tick: u64, c: &mut Command) {
    let t = tick as f64 * CYCLE;
    c.tick = tick;
    c.time = t;
    for (i, (p, r)) in c.positions.iter_mut().zip(c.rates.iter_mut()).enumerate() {
        let w = 2.0 + i as f64;
        *p = 0.2 * (w * t).sin();
        *r = 0.2 * w * (w * t).cos();
    }
    let n = c.forces.len();
    for (k, f) in c.forces.iter_mut().enumerate() {
        *f = if k + 1 == n {
            800.0 + 400.0 * (3.0 * t).sin()
        } else {
            20.0 * (5.0 * t + k as f64).sin()
        };
    }
}

fn client(addr: SocketAddr) -> UdpRig {
    let mut rig = UdpRig::new(
        addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(REPLY_MS)),
            lost_after: Duration::from_secs(3),
            hello_interval: Duration::from_millis(200),
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&hip()).expect("the session opens");
    assert_eq!(rig.rig_name(), "sim:thr");
    rig
}

#[derive(Clone, Debug)]
struct Cycle {
    tick: u64,
    result: Exchange,
    m: Measurement,
}

impl Cycle {
    /// Commands the server had applied in this session when it measured.
    fn applied(&self) -> u64 {
        (self.m.time / CYCLE).round() as u64
    }
    fn on_time(&self) -> bool {
        self.result == Exchange::Fresh && self.m.tick_echo == self.tick
    }
}

fn run(rig: &mut UdpRig, ticks: std::ops::Range<u64>) -> Vec<Cycle> {
    let s = hip();
    let (mut c, mut m) = (Command::new(&s), Measurement::new(&s));
    ticks
        .map(|tick| {
            command_for(tick, &mut c);
            let result = rig.exchange(&c, &mut m);
            Cycle {
                tick,
                result,
                m: m.clone(),
            }
        })
        .collect()
}

fn bits(m: &Measurement) -> Vec<u64> {
    let mut v = vec![m.tick_echo, m.time.to_bits(), u64::from(m.status)];
    v.extend(
        m.displacements
            .iter()
            .chain(&m.torques)
            .map(|x| x.to_bits()),
    );
    v
}

/// What holds whatever the fault: never `Lost`; a fresh measurement answers
/// a command already sent, and is newer than the last one taken (tick echo
/// and the server's count of applied commands both grow); a late cycle
/// leaves the measurement bit for bit as it was; and the server applied
/// each command once, except those in `not_applied` (never).
fn check(cycles: &[Cycle], not_applied: &HashSet<u64>) {
    let mut last: Option<&Cycle> = None;
    let mut last_fresh: Option<&Cycle> = None;
    for cy in cycles {
        match cy.result {
            Exchange::Lost => panic!("tick {}: lost", cy.tick),
            Exchange::Fresh => {
                assert!(
                    cy.m.tick_echo <= cy.tick,
                    "tick {}: an echo from the future",
                    cy.tick
                );
                if let Some(p) = last_fresh {
                    assert!(
                        cy.m.tick_echo > p.m.tick_echo,
                        "tick {}: a stale or duplicate measurement applied",
                        cy.tick
                    );
                    assert!(
                        cy.applied() > p.applied(),
                        "tick {}: an older measurement applied",
                        cy.tick
                    );
                }
                let expect = cy.m.tick_echo + 1
                    - not_applied.iter().filter(|&&t| t <= cy.m.tick_echo).count() as u64;
                assert_eq!(
                    cy.applied(),
                    expect,
                    "tick {}: the server applied {} commands up to tick {}",
                    cy.tick,
                    cy.applied(),
                    cy.m.tick_echo
                );
                last_fresh = Some(cy);
            }
            Exchange::Late => {
                if let Some(p) = last {
                    assert_eq!(
                        bits(&cy.m),
                        bits(&p.m),
                        "tick {}: a late cycle changed the measurement",
                        cy.tick
                    );
                }
            }
        }
        last = Some(cy);
    }
}

/// Cycles a loaded machine may miss in `n`: an answer slower than the
/// reply timeout makes its cycle late, and the next faulted one fresh with
/// that answer.
fn allowed_misses(n: usize) -> usize {
    2 + n / 50
}

/// Late exactly on `faulted`, fresh and on time everywhere else — but for
/// a few cycles whose answer took longer than the reply timeout (a
/// scheduling stall, not a fault: such an answer is taken in the next
/// cycle). A faulted cycle is never on time.
fn late_exactly_on(cycles: &[Cycle], faulted: &HashSet<u64>) {
    let mut misses = Vec::new();
    for cy in cycles {
        if faulted.contains(&cy.tick) {
            assert!(
                !cy.on_time(),
                "tick {}: on time although its packet was lost",
                cy.tick
            );
            if cy.result != Exchange::Late {
                misses.push((cy.tick, cy.result, cy.m.tick_echo));
            }
        } else if !cy.on_time() {
            misses.push((cy.tick, cy.result, cy.m.tick_echo));
        }
    }
    if !misses.is_empty() {
        eprintln!("cycles missed by timing (tick, result, echo): {misses:?}");
    }
    assert!(
        misses.len() <= allowed_misses(cycles.len()),
        "too many cycles not as expected: {misses:?}"
    );
}

/// A clean session on the same server (directly, no proxy): every cycle
/// fresh, each command applied once; then the server ends by itself.
fn clean_session_then_finish(server: Server) -> Served {
    let mut rig = client(server.addr);
    let cycles = run(&mut rig, 0..CLEAN);
    check(&cycles, &HashSet::new());
    late_exactly_on(&cycles, &HashSet::new());
    assert_eq!(drops(&rig.counters()), [0; 6], "{:?}", rig.counters());
    rig.disconnect(StopCode::Completed);
    let served = server.finish();
    assert_eq!(served.sessions, 2, "{served:?}");
    served
}

// ------------------------------------------------------------- the proxy

/// One faulted session through the proxy, then a clean one: the cycles of
/// the faulted session, this side's counters and the server's report.
fn through_proxy(
    to_server: Fault,
    to_client: Fault,
    ticks: u64,
) -> (Vec<Cycle>, RigCounters, Served) {
    let server = Server::for_matrix();
    let proxy = Proxy::start(server.addr, to_server, to_client);
    let mut rig = client(proxy.addr);
    let cycles = run(&mut rig, 0..ticks);
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(30));
    proxy.close();
    let served = clean_session_then_finish(server);
    (cycles, counters, served)
}

fn union(a: &HashSet<u64>, b: &HashSet<u64>) -> HashSet<u64> {
    a.union(b).copied().collect()
}

// ------------------------------------------------------------- the matrix

#[test]
fn random_loss_makes_exactly_the_lost_cycles_late() {
    let (up, down) = (Ticks::default(), Ticks::default());
    let (mut r_up, mut r_down) = (Rng::new(7), Rng::new(11));
    let (cycles, counters, served) = through_proxy(
        lose(up.clone(), move |_| r_up.chance(0.04)),
        lose(down.clone(), move |_| r_down.chance(0.04)),
        300,
    );
    let (up, down) = (taken(&up), taken(&down));
    assert!(
        up.len() >= 4 && down.len() >= 4,
        "the seeds lose something: {} {}",
        up.len(),
        down.len()
    );
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    // a lost packet is no malformed one: nothing is counted as dropped
    assert_eq!(drops(&counters), [0; 6], "{counters:?}");
    assert_eq!(drops(&served.c), [0; 6], "{served:?}");
    assert_eq!(served.commands, 300 - up.len() as u64 + CLEAN);
}

#[test]
fn a_burst_of_loss_is_late_throughout_then_recovers() {
    let (up, down) = (Ticks::default(), Ticks::default());
    let (cycles, counters, served) = through_proxy(
        lose(up.clone(), |t| (150..160).contains(&t)),
        lose(down.clone(), |t| (60..90).contains(&t)),
        250,
    );
    let (up, down) = (taken(&up), taken(&down));
    assert_eq!((up.len(), down.len()), (10, 30));
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    // the last good measurement is held through the bursts
    assert!(cycles[60..90].iter().all(|cy| cy.m.tick_echo == 59));
    assert!(cycles[150..160].iter().all(|cy| cy.m.tick_echo == 149));
    // the command after the burst is the 151st the rig applied
    assert_eq!(cycles[160].applied(), 151);
    assert_eq!(drops(&counters), [0; 6], "{counters:?}");
    assert_eq!(drops(&served.c), [0; 6], "{served:?}");
    assert_eq!(served.commands, 250 - 10 + CLEAN);
}

#[test]
fn delayed_measurements_are_taken_later_in_order_and_overtaken_ones_dropped_as_old() {
    // the answers to ticks 100..120 arrive two reply timeouts late
    let delay = Duration::from_millis(2 * REPLY_MS + REPLY_MS / 2);
    let delayed: Fault = Box::new(move |p| match tick_of(&p) {
        Some(t) if (100..120).contains(&t) => vec![(delay, p)],
        _ => vec![(Duration::ZERO, p)],
    });
    let server = Server::for_matrix();
    let proxy = Proxy::start(server.addr, pass(), delayed);
    let mut rig = client(proxy.addr);
    let mut cycles = run(&mut rig, 0..200);
    // the last delayed answers come after newer ones were taken
    std::thread::sleep(delay * 2);
    cycles.extend(run(&mut rig, 200..210));
    let counters = rig.counters();
    rig.disconnect(StopCode::Completed);
    std::thread::sleep(Duration::from_millis(30));
    proxy.close();
    let served = clean_session_then_finish(server);

    check(&cycles, &HashSet::new());
    late_exactly_on(&cycles[..100], &HashSet::new());
    // (a stall longer than the delay could take one on time)
    assert!(cycles[100..120].iter().filter(|cy| cy.on_time()).count() <= allowed_misses(20));
    let behind = cycles[100..120]
        .iter()
        .filter(|cy| cy.result == Exchange::Fresh && cy.m.tick_echo < cy.tick)
        .count();
    assert!(
        behind >= 5,
        "delayed answers are taken in later cycles ({behind})"
    );
    // on time again once the delay ends
    late_exactly_on(&cycles[120..], &HashSet::new());
    assert!(
        counters.old_sequence >= 1 && counters.old_sequence <= 20,
        "answers overtaken by newer ones are dropped as old: {counters:?}"
    );
    // each delayed answer is either taken once or dropped as old
    assert!(
        counters.old_sequence as usize + behind <= 20,
        "{counters:?}"
    );
    assert_eq!(drops(&served.c), [0; 6], "{served:?}");
    assert_eq!(served.commands, 210 + CLEAN);
}

#[test]
fn reordered_packets_are_never_applied_after_newer_ones() {
    let (up, down) = (Ticks::default(), Ticks::default());
    let (cycles, counters, served) = through_proxy(
        reorder(up.clone(), |t| t % 10 == 3),
        reorder(down.clone(), |t| t % 10 == 7),
        202,
    );
    let (up, down) = (taken(&up), taken(&down));
    assert_eq!((up.len(), down.len()), (20, 20));
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    // every held packet came after a newer one and was dropped as old
    assert_eq!(counters.old_sequence, 20, "{counters:?}");
    assert_eq!(served.c.old_sequence, 20, "{served:?}");
    assert_eq!(
        served.commands,
        202 - 20 + CLEAN,
        "an old command is never applied"
    );
}

#[test]
fn duplicates_are_dropped_on_both_sides_and_never_applied_twice() {
    let (cycles, counters, served) = through_proxy(twice(), twice(), 200);
    // each command applied once (`check`)
    check(&cycles, &HashSet::new());
    late_exactly_on(&cycles, &HashSet::new());
    // the copies of the accept and the measurements; the last copy may not
    // have been read yet
    assert!(counters.old_sequence >= 200, "{counters:?}");
    assert_eq!(
        counters.bad_crc + counters.bad_length + counters.wrong_session + counters.stranger,
        0
    );
    // the copies of the hello (and of any hello sent again) and of 200
    // commands; the stop's copy comes after the session ended
    let hellos = counters.sent - 200;
    assert_eq!(served.c.old_sequence, hellos + 200, "{served:?}");
    assert_eq!(served.c.wrong_session, 1, "{served:?}");
    assert_eq!(served.commands, 200 + CLEAN);
}

/// The payload counts of the matrix's measured run: commands that got
/// through changed (`up`), answers changed that were sent (`down` minus
/// the ticks whose command was already changed).
fn counts(up: &HashSet<u64>, down: &HashSet<u64>) -> (u64, u64) {
    (up.len() as u64, down.difference(up).count() as u64)
}

#[test]
fn a_corrupted_byte_fails_the_crc_and_its_cycle_is_late() {
    let (up, down) = (Ticks::default(), Ticks::default());
    // one seeded byte of the payload or the CRC, flipped by a seeded mask
    let flip = |seed| {
        let mut rng = Rng::new(seed);
        move |p: &mut Vec<u8>| {
            let at = 44 + (rng.next_u64() as usize) % (p.len() - 44);
            p[at] ^= (rng.next_u64() as u8) | 1;
            true
        }
    };
    let (cycles, counters, served) = through_proxy(
        on_ticks(up.clone(), |t| t % 11 == 6, flip(3)),
        on_ticks(down.clone(), |t| t % 9 == 4, flip(5)),
        200,
    );
    let (up, down) = (taken(&up), taken(&down));
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    let (n_up, n_down) = counts(&up, &down);
    assert!(n_up > 10 && n_down > 10);
    assert_eq!(served.c.bad_crc, n_up, "{served:?}");
    assert_eq!(counters.bad_crc, n_down, "{counters:?}");
    assert_eq!(served.commands, 200 - n_up + CLEAN);
    assert_eq!(
        counters.bad_crc + counters.bad_length + counters.wrong_session + counters.old_sequence,
        n_down
    );
}

#[test]
fn truncated_packets_are_refused_for_their_length() {
    let (up, down) = (Ticks::default(), Ticks::default());
    // cut by a few bytes, or shorter than a header
    let cut = |p: &mut Vec<u8>| {
        let n = if p[16].is_multiple_of(2) {
            p.len() - 5
        } else {
            30
        };
        p.truncate(n);
        true
    };
    let (cycles, counters, served) = through_proxy(
        on_ticks(up.clone(), |t| t % 13 == 5, cut),
        on_ticks(down.clone(), |t| t % 8 == 3, cut),
        200,
    );
    let (up, down) = (taken(&up), taken(&down));
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    let (n_up, n_down) = counts(&up, &down);
    assert_eq!(served.c.bad_length, n_up, "{served:?}");
    assert_eq!(counters.bad_length, n_down, "{counters:?}");
    assert_eq!(served.c.bad_crc + counters.bad_crc, 0);
    assert_eq!(served.commands, 200 - n_up + CLEAN);
}

#[test]
fn packets_with_another_session_id_are_dropped() {
    let (up, down) = (Ticks::default(), Ticks::default());
    let other = |p: &mut Vec<u8>| {
        p[8] ^= 1;
        reseal(p);
        true
    };
    let (cycles, counters, served) = through_proxy(
        on_ticks(up.clone(), |t| t % 12 == 2, other),
        on_ticks(down.clone(), |t| t % 10 == 7, other),
        200,
    );
    let (up, down) = (taken(&up), taken(&down));
    check(&cycles, &up);
    late_exactly_on(&cycles, &union(&up, &down));
    let (n_up, n_down) = counts(&up, &down);
    assert_eq!(served.c.wrong_session, n_up, "{served:?}");
    assert_eq!(counters.wrong_session, n_down, "{counters:?}");
    assert_eq!(served.c.bad_crc + counters.bad_crc, 0);
    assert_eq!(served.commands, 200 - n_up + CLEAN);
}

#[test]
fn a_strangers_packets_are_dropped_and_its_hello_is_told_busy() {
    let server = Server::for_matrix();
    let mut rig = client(server.addr);
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let model = rig.local_addr().unwrap();
    let s = hip();
    let (mut c, mut fake) = (Command::new(&s), Measurement::new(&s));
    let mut buf = vec![0u8; 4096];
    let mut cycles = Vec::new();
    let mut garbage = Rng::new(42);
    let mut sent = 0;
    for tick in 0..150 {
        // well-formed and "newer" packets of the session, from elsewhere: a
        // command to the rig, a measurement to the model; and noise
        let env = Envelope {
            session: rig.session(),
            sequence: 1_000_000 + tick,
            model_time: 0.0,
            timestamp_ns: 0,
        };
        command_for(tick + 500, &mut c);
        let n = protocol::encode_command(&mut buf, &env, &c).unwrap();
        stranger.send_to(&buf[..n], server.addr).unwrap();
        fake.tick_echo = tick + 1;
        let n = protocol::encode_measurement(&mut buf, &env, &fake).unwrap();
        stranger.send_to(&buf[..n], model).unwrap();
        let n = 1 + (garbage.next_u64() % 200) as usize;
        buf[..n]
            .iter_mut()
            .for_each(|b| *b = garbage.next_u64() as u8);
        stranger.send_to(&buf[..n], server.addr).unwrap();
        sent += 2;
        cycles.extend(run(&mut rig, tick..tick + 1));
    }
    // a stranger's hello is answered: busy
    let env = Envelope {
        session: 99,
        sequence: 1,
        model_time: 0.0,
        timestamp_ns: 0,
    };
    let n = protocol::encode_hello(&mut buf, &env, &hip()).unwrap();
    stranger.send_to(&buf[..n], server.addr).unwrap();
    let (len, from) = stranger
        .recv_from(&mut buf)
        .expect("an answer to the hello");
    assert_eq!(from, server.addr);
    let packet = protocol::decode_packet(&buf[..len]).unwrap();
    assert_eq!(
        (packet.header.kind, packet.header.envelope.session),
        (MessageType::Reject, 99)
    );
    let reason = protocol::decode_reject(&packet).unwrap();
    assert!(
        reason.starts_with("busy: the rig serves a session for"),
        "{reason}"
    );

    // no stranger's command applied (`check`)
    check(&cycles, &HashSet::new());
    late_exactly_on(&cycles, &HashSet::new());
    // the model's socket is connected: the kernel drops strangers before
    // the model sees them
    assert_eq!(drops(&rig.counters()), [0; 6], "{:?}", rig.counters());
    rig.disconnect(StopCode::Completed);
    let served = clean_session_then_finish(server);
    assert_eq!(served.c.stranger, sent, "{served:?}");
    assert_eq!(served.commands, 150 + CLEAN);
}

// ------------------------------------------------------------- hilc run

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-rig-faults-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// `hilc run models/thr_hip.hil --scenario walk_single_support --rig
/// udp://ADDR --out DIR/run.mcap`, its output into files of `dir`.
fn start_run(addr: SocketAddr, dir: &Path) -> Proc {
    start_run_with(addr, dir, &[])
}

/// [`start_run`] with more arguments.
fn start_run_with(addr: SocketAddr, dir: &Path, extra: &[&str]) -> Proc {
    let child = Process::new(HILC)
        .arg("run")
        .arg(models().join("thr_hip.hil"))
        .args([
            "--scenario",
            "walk_single_support",
            "--rig",
            &format!("udp://{addr}"),
            "--out",
        ])
        .arg(dir.join("run.mcap"))
        .args(extra)
        .stdin(Stdio::null())
        .stdout(File::create(dir.join("stdout")).unwrap())
        .stderr(File::create(dir.join("stderr")).unwrap())
        .spawn()
        .expect("hilc starts");
    Proc(child)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `hilc export DIR/run.mcap --csv DIR/csv`: must succeed on a closed
/// recording; returns the directory.
fn export(dir: &Path) -> PathBuf {
    let csv = dir.join("csv");
    let out = Process::new(HILC)
        .arg("export")
        .arg(dir.join("run.mcap"))
        .arg("--csv")
        .arg(&csv)
        .output()
        .expect("hilc runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        !text.contains("was not closed"),
        "the recording is complete: {text}"
    );
    csv
}

/// Data rows of a CSV file (without its header).
fn rows(path: &Path) -> usize {
    read(path).lines().count().saturating_sub(1)
}

/// The first number after `key` in `text`.
fn number_after(text: &str, key: &str) -> u64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {text}"))
        + key.len();
    text[at..]
        .trim_start()
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn hilc_run_over_udp_completes_and_its_recording_reads_back() {
    let dir = temp_dir("run");
    let server = Server::start(&["--sessions", "1"]);
    let mut run = start_run(server.addr, &dir);
    let (status, took) = run.wait(Duration::from_secs(40));
    let out = read(&dir.join("stdout"));
    let err = read(&dir.join("stderr"));
    assert_eq!(status, 0, "{out}\n{err}");
    assert!(
        out.contains("walk_single_support: completed after"),
        "{out}"
    );
    let steps = number_after(&out, "completed after");
    let cycles = number_after(&out, "\nrig:");
    let late = number_after(&out, "cycles,");
    // the start-up and stop sequences are cycles too
    assert!(steps > 300 && cycles > steps + 200, "{out}");
    // (a loaded machine makes some late: the reply timeout is 0.8 cycle)
    eprintln!("hilc run over UDP: {cycles} cycles, {late} late, {took:?}");
    // paced in real time: the run's 401 cycles and the sequences at 8 ms
    assert!(
        took > Duration::from_secs_f64(cycles as f64 * 0.008 * 0.9),
        "{took:?} for {cycles} cycles"
    );
    let served = server.finish();
    assert_eq!(served.sessions, 1);
    // every command reached the rig, a late answer too
    assert_eq!(served.commands, cycles, "{served:?}");
    assert_eq!(drops(&served.c), [0; 6], "{served:?}");

    let csv = export(&dir);
    assert_eq!(
        rows(&csv.join("rig.csv")),
        steps as usize,
        "one /rig record per step"
    );
    assert!(rows(&csv.join("rig_sequence.csv")) > 200);
    let events = read(&csv.join("events.csv"));
    assert!(events.contains("completed"), "{events}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Data rows of a CSV file, 0 if there is none (yet).
fn rows_if_any(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Polls what the running `hilc run` has recorded so far (`hilc export`
/// reads the prefix of an unclosed recording) until `ready` holds for its
/// CSV directory; at most `limit`.
fn wait_for_recording(run: &mut Proc, dir: &Path, limit: Duration, ready: impl Fn(&Path) -> bool) {
    let start = Instant::now();
    let peek = dir.join("peek");
    loop {
        assert!(
            run.0.try_wait().unwrap().is_none(),
            "the run ended early: {}",
            read(&dir.join("stdout"))
        );
        // A running recording is the partial file; `run.mcap` only once
        // the run has ended.
        let _ = Process::new(HILC)
            .arg("export")
            .arg(dir.join(format!("run.partial-{}.mcap", run.0.id())))
            .arg("--csv")
            .arg(&peek)
            .arg("--force")
            .output();
        if ready(&peek) {
            return;
        }
        assert!(
            start.elapsed() < limit,
            "the recording never got there within {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Starts `hilc run` against a server, waits until at least `after` has
/// passed and the recording shows `ready`, and kills the server; the run
/// must end by itself with status 1 within a few seconds, reporting the
/// lost rig, with a complete recording. Returns the CSV directory and the
/// run's stdout.
fn kill_the_rig(after: Duration, ready: impl Fn(&Path) -> bool, name: &str) -> (PathBuf, String) {
    let dir = temp_dir(name);
    let mut server = Server::start(&[]);
    let mut run = start_run(server.addr, &dir);
    std::thread::sleep(after);
    // the model is compiled and the session open before a loaded machine
    // gets there
    wait_for_recording(&mut run, &dir, Duration::from_secs(20), ready);
    server.proc.0.kill().unwrap();
    server.proc.wait(Duration::from_secs(5));
    let (status, took) = run.wait(Duration::from_secs(10));
    let out = read(&dir.join("stdout"));
    let err = read(&dir.join("stderr"));
    assert_eq!(status, 1, "{out}\n{err}");
    // UdpRigOptions::default().lost_after is 0.5 s; the closed port is
    // usually seen at once
    assert!(
        took < Duration::from_secs(3),
        "the run took {took:?} after the rig was killed"
    );
    assert!(out.contains("stopped: rig lost"), "{out}");
    assert!(!err.contains("panicked"), "{err}");
    let csv = export(&dir);
    let events = read(&csv.join("events.csv"));
    assert!(events.contains("rig lost"), "{events}");
    assert!(!events.contains("completed"), "{events}");
    eprintln!("{name}: the run ended {took:?} after the rig was killed");
    (csv, out)
}

#[test]
fn a_rig_killed_during_the_start_up_ends_the_run_with_a_complete_recording() {
    // start-up cycles recorded, the run proper not begun
    let in_start_up = |csv: &Path| {
        rows_if_any(&csv.join("rig_sequence.csv")) > 10 && rows_if_any(&csv.join("rig.csv")) == 0
    };
    let (csv, out) = kill_the_rig(Duration::from_secs(1), in_start_up, "kill-startup");
    assert!(out.contains("rig lost after 0 steps"), "{out}");
    // the start-up cycles up to the kill are recorded
    assert!(rows(&csv.join("rig_sequence.csv")) > 10);
    assert_eq!(rows(&csv.join("rig.csv")), 0);
    let _ = std::fs::remove_dir_all(csv.parent().unwrap());
}

#[test]
fn a_rig_killed_during_the_run_ends_it_with_a_complete_recording() {
    // the start-up takes about 1.75 s of 8 ms cycles, the run 3.2 s: kill
    // it once 50 of its 401 steps are recorded
    let (csv, out) = kill_the_rig(
        Duration::ZERO,
        |csv: &Path| rows_if_any(&csv.join("rig.csv")) >= 50,
        "kill-run",
    );
    let steps = number_after(&out, "rig lost after");
    assert!((50..400).contains(&steps), "{out}");
    // every step's cycle, and the cycle that found the rig gone
    assert_eq!(rows(&csv.join("rig.csv")), steps as usize + 1, "{out}");
    let _ = std::fs::remove_dir_all(csv.parent().unwrap());
}

/// A rig stopped by its operator (Ctrl-C on `hilc rig serve`) during an
/// authenticated run ends the run with the rig's own code and reason, in
/// the summary and in the recording, whose end-of-run link summary is
/// recorded whole.
#[test]
fn a_rig_stopped_during_the_run_is_reported_with_its_code_and_reason() {
    use std::os::unix::fs::PermissionsExt;
    let dir = temp_dir("rig-stop");
    let key = dir.join("rig.key");
    std::fs::write(&key, [0x5a; 48]).unwrap();
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    let key = key.display().to_string();
    let server = Server::start(&["--key", &key]);
    let mut run = start_run_with(server.addr, &dir, &["--key", &key]);
    wait_for_recording(&mut run, &dir, Duration::from_secs(30), |csv: &Path| {
        rows_if_any(&csv.join("rig.csv")) >= 50
    });
    let sent = Process::new("kill")
        .args(["-INT", &server.proc.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let served = server.finish();
    let (status, _) = run.wait(Duration::from_secs(10));
    let out = read(&dir.join("stdout"));
    let err = read(&dir.join("stderr"));
    assert_eq!(status, 1, "{out}\n{err}");
    let reason = "stopped: the rig ended the session with code 1 (Interrupted): the rig's server was stopped";
    assert!(out.contains(reason), "{out}");
    assert!(!out.contains("rig lost"), "{out}");
    assert_eq!(served.c.unauthenticated, 0, "{served:?}");
    let csv = export(&dir);
    let events = read(&csv.join("events.csv"));
    assert!(events.contains(reason), "{events}");
    let link = events
        .lines()
        .find(|l| l.contains("rig link: "))
        .unwrap_or_else(|| panic!("no link summary in {events}"));
    assert!(
        link.len() > 200 && link.contains("unauthenticated") && link.contains("deadlines missed"),
        "the link summary is cut: {link}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
