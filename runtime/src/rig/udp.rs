//! Both ends of a link over the UDP protocol of `docs/protocol.md`
//! ([`super::protocol`]): [`UdpRig`], the model's side, a [`Rig`] whose
//! robot is behind a socket; and [`serve`], the rig's side, which puts any
//! in-process [`Rig`] (a simulated one, or an adapter to a real robot)
//! behind a socket.
//!
//! Invariants:
//! - [`UdpRig::exchange`] allocates, locks and prints nothing: its buffers
//!   are allocated by [`UdpRig::connect`]; it sends one command, then waits
//!   until the reply deadline at most (never blocking past it) for the
//!   measurement answering that command, keeping the newest valid one.
//! - A received packet is applied only if it comes from the session's peer,
//!   passes [`protocol::decode_packet`] (length, magic, version, CRC),
//!   carries a tag valid under the session's key (with a key:
//!   [`UdpRigOptions::key`], [`ServeOptions::key`]), carries the session
//!   id, has a sequence number greater than the last one applied from that
//!   peer and at most [`protocol::SEQUENCE_WINDOW`] ahead of it, and
//!   decodes for the session's channel counts. Everything else is dropped
//!   and counted in [`RigCounters`], and never answered (but for a hello:
//!   a valid one from another address is told "busy", without naming the
//!   peer); a stale or duplicate packet is never applied.
//! - Each side numbers its packets from 1 in every session.
//! - Over the link a rig's results are bit for bit those of calling it in
//!   process: every `f64` is carried as raw bits, one command gives one
//!   call of [`Rig::exchange`] on the serving side, and an
//!   [`Exchange::Late`] there is a [`Exchange::Late`] here (the server
//!   answers with a heartbeat, which carries no measurement).
//! - [`serve`] allocates only to open a session; its command path is as
//!   allocation-free as the served rig's `exchange`.
//!
//! Waiting: the model's socket is non-blocking. Within a cycle the
//! exchange polls it, spinning for [`UdpRigOptions::spin`] after sending
//! (a loopback or LAN round trip fits in it) and sleeping
//! [`UdpRigOptions::poll_interval`] between polls afterwards, because a
//! socket's receive timeout is only as fine as the kernel's tick (up to
//! 4 ms), far coarser than a 1 ms cycle.

use super::protocol::{self, Accept, DecodeError, Envelope, Key, MessageType, Packet};
use super::{Command, Exchange, Measurement, Rig, RigCounters, RigError, RigSetup, StopCode};
use std::io::ErrorKind;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Every receive buffer holds the largest datagram, so that no datagram is
/// silently cut by the kernel.
const RECV_BUF: usize = 65_536;

/// At most this many datagrams are read in one exchange, so that a flood
/// cannot hold the cycle past its deadline.
const MAX_DATAGRAMS_PER_EXCHANGE: u32 = 1024;

/// How the model's side opens and runs a link.
#[derive(Clone, Debug, PartialEq)]
pub struct UdpRigOptions {
    /// The local address to bind; by default port 0 on the loopback
    /// interface for a loopback rig, on every interface otherwise.
    pub bind: Option<SocketAddr>,
    /// How long [`UdpRig::connect`] waits for an accept in all.
    pub connect_timeout: Duration,
    /// How often the hello is sent again while no answer came.
    pub hello_interval: Duration,
    /// How long after sending a command the exchange waits for its
    /// measurement; by default 0.8 × the cycle.
    pub reply_timeout: Option<Duration>,
    /// With nothing valid from the rig for this long, the exchange reports
    /// [`Exchange::Lost`].
    pub lost_after: Duration,
    /// How long after sending the exchange polls without sleeping.
    pub spin: Duration,
    /// The sleep between two polls after the spin.
    pub poll_interval: Duration,
    /// The pre-shared key: every packet sent is tagged with it and only
    /// packets whose tag verifies are taken (`None`: no authentication,
    /// for a rig on loopback).
    pub key: Option<Key>,
}

impl Default for UdpRigOptions {
    fn default() -> UdpRigOptions {
        UdpRigOptions {
            bind: None,
            connect_timeout: Duration::from_secs(2),
            hello_interval: Duration::from_millis(100),
            reply_timeout: None,
            lost_after: Duration::from_millis(500),
            spin: Duration::from_micros(100),
            poll_interval: Duration::from_micros(50),
            key: None,
        }
    }
}

/// A remote rig over UDP: the model's end of the link.
pub struct UdpRig {
    addr: SocketAddr,
    options: UdpRigOptions,
    link: Option<Link>,
    counters: RigCounters,
    rig_name: String,
    /// The rig's stop (code and reason), when it sent one.
    stop_code: Option<StopCode>,
    stop_reason: String,
}

/// An open session (everything the real-time path touches).
struct Link {
    socket: UdpSocket,
    session: u64,
    epoch: Instant,
    /// Our next sequence number.
    next_seq: u64,
    /// The rig's newest applied sequence number.
    last_seq: u64,
    /// When the last valid packet of the session came.
    last_heard: Instant,
    reply_timeout: Duration,
    lost_after: Duration,
    spin: Duration,
    poll_interval: Duration,
    send: Vec<u8>,
    recv: Vec<u8>,
    /// Set for good on a stop, an unreachable peer or silence.
    lost: bool,
    key: Option<Key>,
}

impl UdpRig {
    /// A rig at `addr`; nothing is opened before [`Rig::connect`].
    pub fn new(addr: SocketAddr, options: UdpRigOptions) -> UdpRig {
        UdpRig {
            addr,
            options,
            link: None,
            counters: RigCounters::default(),
            rig_name: String::new(),
            stop_code: None,
            stop_reason: String::with_capacity(protocol::MAX_TEXT),
        }
    }

    /// The rig's own name from its accept (empty before a session).
    pub fn rig_name(&self) -> &str {
        &self.rig_name
    }

    /// The session id (0 without a session).
    pub fn session(&self) -> u64 {
        self.link.as_ref().map_or(0, |l| l.session)
    }

    /// The local address of the session's socket.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.link.as_ref().and_then(|l| l.socket.local_addr().ok())
    }

    fn bind_addr(&self) -> SocketAddr {
        if let Some(a) = self.options.bind {
            return a;
        }
        let ip = match self.addr.ip() {
            IpAddr::V4(ip) if ip.is_loopback() => IpAddr::V4(Ipv4Addr::LOCALHOST),
            IpAddr::V4(_) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
            IpAddr::V6(ip) if ip.is_loopback() => IpAddr::V6(Ipv6Addr::LOCALHOST),
            IpAddr::V6(_) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
        };
        SocketAddr::new(ip, 0)
    }

    fn io_error(&self, what: &str, e: std::io::Error) -> RigError {
        RigError::new(format!("rig `udp://{}`: cannot {what}: {e}", self.addr))
    }

    /// Waits for the answer to the hello in `link.send[..hello_len]`,
    /// resending it every hello interval.
    fn handshake(
        &mut self,
        link: &mut Link,
        hello_len: usize,
        setup: &RigSetup,
    ) -> Result<(), RigError> {
        let start = Instant::now();
        let timeout = self.options.connect_timeout;
        let interval = self.options.hello_interval.max(Duration::from_millis(1));
        let mut hellos = 0u32;
        loop {
            let now = Instant::now();
            if now.duration_since(start) >= timeout {
                let refused = self.counters.unauthenticated;
                let hint = if refused > 0 {
                    format!(
                        "{refused} answer(s) failed authentication: give the key the rig uses (`--key FILE`)"
                    )
                } else if link.key.is_some() {
                    "is `hilc rig serve` (or the robot's adapter) listening there, with the same key?"
                        .to_string()
                } else {
                    "is `hilc rig serve` (or the robot's adapter) listening there? A rig that listens beyond loopback answers only packets tagged with its key (`--key FILE`)".to_string()
                };
                return Err(RigError::new(format!(
                    "rig `udp://{}`: no answer to {hellos} hello(s) within {:.3} s\n  = hint: {hint}",
                    self.addr,
                    timeout.as_secs_f64()
                )));
            }
            // the sequence number was written by the caller; each resend is
            // a new packet with the next one
            match link.socket.send(&link.send[..hello_len]) {
                Ok(_) => self.counters.sent += 1,
                Err(e) if is_unreachable(&e) => {}
                Err(e) => return Err(self.io_error("send the hello", e)),
            }
            hellos += 1;
            let next_hello = now + interval;
            loop {
                let now = Instant::now();
                let until = next_hello.min(start + timeout);
                if now >= until {
                    break;
                }
                link.socket
                    .set_read_timeout(Some(until - now))
                    .map_err(|e| self.io_error("set a timeout", e))?;
                let (len, from) = match link.socket.recv_from(&mut link.recv) {
                    Ok(r) => r,
                    Err(e) if is_unreachable(&e) => {
                        // nobody listens yet: wait for the next hello
                        std::thread::sleep(until.saturating_duration_since(Instant::now()));
                        break;
                    }
                    Err(e) if is_timeout(&e) => break,
                    Err(e) => return Err(self.io_error("receive", e)),
                };
                self.counters.received += 1;
                if from != self.addr {
                    self.counters.stranger += 1;
                    continue;
                }
                let packet = match protocol::decode_packet(&link.recv[..len]) {
                    Ok(p) => p,
                    Err(e) => {
                        protocol::count_drop(&mut self.counters, &e);
                        continue;
                    }
                };
                if !authentic(&link.recv[..len], link.key.as_ref()) {
                    self.counters.unauthenticated += 1;
                    continue;
                }
                if packet.header.envelope.session != link.session {
                    self.counters.wrong_session += 1;
                    continue;
                }
                if packet.header.envelope.sequence > protocol::SEQUENCE_WINDOW {
                    self.counters.out_of_window += 1;
                    continue;
                }
                match packet.header.kind {
                    MessageType::Accept => {
                        let accept = match protocol::decode_accept(&packet) {
                            Ok(a) => a,
                            Err(e) => {
                                protocol::count_drop(&mut self.counters, &e);
                                continue;
                            }
                        };
                        if let Err(m) = check_accept(&accept, setup) {
                            // the rig opened a session we cannot use: tell it
                            link.next_seq += 1;
                            let env = link.envelope(0.0);
                            if let Ok(n) = protocol::encode_stop(
                                &mut link.send,
                                &env,
                                StopCode::Interrupted,
                                "the accept does not match the hello",
                            ) {
                                seal(&mut link.send[..n], link.key.as_ref());
                                let _ = link.socket.send(&link.send[..n]);
                            }
                            return Err(RigError::new(format!("rig `udp://{}`: {m}", self.addr)));
                        }
                        self.rig_name = accept.rig_name.to_string();
                        link.last_seq = packet.header.envelope.sequence;
                        return Ok(());
                    }
                    MessageType::Reject => {
                        let reason =
                            protocol::decode_reject(&packet).unwrap_or("(unreadable reason)");
                        return Err(RigError::new(format!(
                            "rig `udp://{}` refused the session: {reason}",
                            self.addr
                        )));
                    }
                    MessageType::Stop => {
                        let reason = protocol::decode_stop(&packet)
                            .map(|(_, r)| r)
                            .unwrap_or("(unreadable reason)");
                        return Err(RigError::new(format!(
                            "rig `udp://{}` stopped the session: {reason}",
                            self.addr
                        )));
                    }
                    _ => self.counters.other += 1,
                }
            }
            link.next_seq += 1;
            let env = link.envelope(0.0);
            let len = protocol::encode_hello(&mut link.send, &env, setup)
                .map_err(|e| RigError::new(format!("rig `udp://{}`: {e}", self.addr)))?;
            seal(&mut link.send[..len], link.key.as_ref());
        }
    }
}

/// Tags an encoded packet under `key` (a packet without a key keeps its
/// zero tag).
fn seal(packet: &mut [u8], key: Option<&Key>) {
    if let Some(key) = key {
        protocol::sign(packet, key);
    }
}

/// Whether a decoded datagram may be taken: always without a key, with
/// one if its tag verifies.
fn authentic(datagram: &[u8], key: Option<&Key>) -> bool {
    key.is_none_or(|k| protocol::authentic(datagram, k))
}

/// Whether the accept fits the hello.
fn check_accept(accept: &Accept<'_>, setup: &RigSetup) -> Result<(), String> {
    let torques = if setup.torque_feedback {
        setup.position.len()
    } else {
        0
    };
    if accept.cycle.to_bits() != setup.cycle.to_bits() {
        return Err(format!(
            "the rig accepted a cycle of {} s, the model runs at {} s",
            accept.cycle, setup.cycle
        ));
    }
    let counts = (
        accept.positions as usize,
        accept.forces as usize,
        accept.torques as usize,
    );
    if counts != (setup.position.len(), setup.force.len(), torques) {
        return Err(format!(
            "the rig accepted {}/{}/{} position/force/torque channels, the model asked for {}/{}/{}",
            counts.0,
            counts.1,
            counts.2,
            setup.position.len(),
            setup.force.len(),
            torques
        ));
    }
    Ok(())
}

fn is_unreachable(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::ConnectionRefused
            | ErrorKind::ConnectionReset
            | ErrorKind::HostUnreachable
            | ErrorKind::NetworkUnreachable
    )
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
    )
}

/// A fresh random session id, never 0.
fn new_session_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNT.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    if let Ok(d) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(d.as_nanos());
    }
    h.finish().max(1)
}

impl Link {
    fn envelope(&self, model_time: f64) -> Envelope {
        Envelope {
            session: self.session,
            sequence: self.next_seq,
            model_time,
            timestamp_ns: self.epoch.elapsed().as_nanos() as u64,
        }
    }
}

/// What one received packet meant to the exchange.
enum Got {
    Nothing,
    /// A newer measurement was written; whether it answers this command.
    Measurement {
        answers: bool,
    },
    Stop,
}

impl Rig for UdpRig {
    fn name(&self) -> String {
        format!("udp://{}", self.addr)
    }

    fn connect(&mut self, setup: &RigSetup) -> Result<(), RigError> {
        self.link = None;
        self.stop_code = None;
        self.stop_reason.clear();
        if !(setup.cycle.is_finite() && setup.cycle > 0.0) {
            return Err(RigError::new(format!(
                "rig `udp://{}`: the cycle must be a positive time, found {}",
                self.addr, setup.cycle
            )));
        }
        // As `serve` refuses to listen beyond loopback without a key, the
        // model refuses to command a rig there unauthenticated: before any
        // socket is opened, so no packet leaves.
        if !self.addr.ip().is_loopback() && self.options.key.is_none() {
            return Err(RigError::new(format!(
                "rig `udp://{}`: beyond loopback every packet must be authenticated, and no key is given\n  = hint: give the key the rig uses (`hilc run --key FILE`, `UdpRigOptions::key`); make one with `head -c 32 /dev/urandom > rig.key && chmod 600 rig.key` and give the rig the same file",
                self.addr
            )));
        }
        let socket = UdpSocket::bind(self.bind_addr())
            .map_err(|e| self.io_error("bind a local socket", e))?;
        // connecting filters datagrams from other addresses in the kernel
        // and turns an ICMP port-unreachable into ConnectionRefused
        socket
            .connect(self.addr)
            .map_err(|e| self.io_error("connect the socket", e))?;
        let reply_timeout = self
            .options
            .reply_timeout
            .unwrap_or_else(|| Duration::from_secs_f64(0.8 * setup.cycle));
        let mut link = Link {
            socket,
            session: new_session_id(),
            epoch: Instant::now(),
            next_seq: 1,
            last_seq: 0,
            last_heard: Instant::now(),
            reply_timeout,
            lost_after: self.options.lost_after,
            spin: self.options.spin,
            poll_interval: self.options.poll_interval,
            send: vec![0; protocol::MAX_PACKET],
            recv: vec![0; RECV_BUF],
            lost: false,
            key: self.options.key.clone(),
        };
        let env = link.envelope(0.0);
        let len = protocol::encode_hello(&mut link.send, &env, setup)
            .map_err(|e| RigError::new(format!("rig `udp://{}`: {e}", self.addr)))?;
        seal(&mut link.send[..len], link.key.as_ref());
        self.handshake(&mut link, len, setup)?;
        link.next_seq += 1;
        link.socket
            .set_nonblocking(true)
            .map_err(|e| self.io_error("make the socket non-blocking", e))?;
        link.last_heard = Instant::now();
        self.link = Some(link);
        Ok(())
    }

    fn exchange(&mut self, command: &Command, measurement: &mut Measurement) -> Exchange {
        let Some(link) = self.link.as_mut() else {
            return Exchange::Lost;
        };
        if link.lost {
            return Exchange::Lost;
        }
        let sent_at = Instant::now();
        let deadline = sent_at + link.reply_timeout;
        let env = link.envelope(command.time);
        // a command that cannot be encoded (a non-finite value) is not
        // sent: the rig keeps holding the last one
        if let Ok(len) = protocol::encode_command(&mut link.send, &env, command) {
            seal(&mut link.send[..len], link.key.as_ref());
            link.next_seq += 1;
            match link.socket.send(&link.send[..len]) {
                Ok(_) => self.counters.sent += 1,
                // nobody listens there any more; what is queued may still
                // hold the rig's stop
                Err(e) if is_unreachable(&e) => link.lost = true,
                // a full send queue or the like: this command is lost
                Err(_) => {}
            }
        }
        let mut fresh = false;
        // answered, past the deadline or lost: only what is queued is still read
        let mut done = link.lost;
        let mut budget = MAX_DATAGRAMS_PER_EXCHANGE;
        loop {
            let got = match link.socket.recv_from(&mut link.recv) {
                Ok((len, from)) => receive(
                    link,
                    &mut self.counters,
                    &mut self.stop_code,
                    &mut self.stop_reason,
                    self.addr,
                    len,
                    from,
                    command,
                    measurement,
                ),
                Err(e) if is_unreachable(&e) => {
                    link.lost = true;
                    done = true;
                    continue;
                }
                Err(e) if is_timeout(&e) => {
                    let now = Instant::now();
                    if done || now >= deadline {
                        break;
                    }
                    if now.duration_since(sent_at) >= link.spin {
                        std::thread::sleep(link.poll_interval.min(deadline - now));
                    } else {
                        std::hint::spin_loop();
                    }
                    continue;
                }
                // any other receive error: nothing more this cycle
                Err(_) => break,
            };
            match got {
                Got::Nothing => {}
                Got::Measurement { answers } => {
                    fresh = true;
                    done |= answers;
                }
                Got::Stop => {
                    link.lost = true;
                    return Exchange::Lost;
                }
            }
            budget -= 1;
            if budget == 0 {
                // a flood of datagrams must not hold the cycle
                break;
            }
            done |= Instant::now() >= deadline;
        }
        if link.lost {
            return Exchange::Lost;
        }
        if fresh {
            return Exchange::Fresh;
        }
        if link.last_heard.elapsed() >= link.lost_after {
            link.lost = true;
            return Exchange::Lost;
        }
        Exchange::Late
    }

    fn disconnect(&mut self, reason: StopCode) {
        if let Some(mut link) = self.link.take()
            && !link.lost
        {
            let env = link.envelope(0.0);
            if let Ok(n) = protocol::encode_stop(&mut link.send, &env, reason, stop_text(reason)) {
                seal(&mut link.send[..n], link.key.as_ref());
                let _ = link.socket.send(&link.send[..n]);
                self.counters.sent += 1;
            }
        }
    }

    fn counters(&self) -> RigCounters {
        self.counters
    }

    fn stop_received(&self) -> Option<(StopCode, &str)> {
        self.stop_code.map(|c| (c, self.stop_reason.as_str()))
    }
}

/// Handles one datagram received during an exchange.
#[allow(clippy::too_many_arguments)]
fn receive(
    link: &mut Link,
    counters: &mut RigCounters,
    stop_code: &mut Option<StopCode>,
    stop_reason: &mut String,
    peer: SocketAddr,
    len: usize,
    from: SocketAddr,
    command: &Command,
    measurement: &mut Measurement,
) -> Got {
    counters.received += 1;
    if from != peer {
        counters.stranger += 1;
        return Got::Nothing;
    }
    let packet = match protocol::decode_packet(&link.recv[..len]) {
        Ok(p) => p,
        Err(e) => {
            protocol::count_drop(counters, &e);
            return Got::Nothing;
        }
    };
    if !authentic(&link.recv[..len], link.key.as_ref()) {
        counters.unauthenticated += 1;
        return Got::Nothing;
    }
    let env = packet.header.envelope;
    if env.session != link.session {
        counters.wrong_session += 1;
        return Got::Nothing;
    }
    if env.sequence <= link.last_seq {
        counters.old_sequence += 1;
        return Got::Nothing;
    }
    if env.sequence - link.last_seq > protocol::SEQUENCE_WINDOW {
        counters.out_of_window += 1;
        return Got::Nothing;
    }
    let result: Result<Got, DecodeError> = match packet.header.kind {
        // the rig is gone: nothing of it is applied any more (its stop is
        // still read, for the report)
        MessageType::Measurement if link.lost => return Got::Nothing,
        // it answers this command if it names it (the newest command the
        // rig had received when sending), or reflects it already; a rig
        // with dead time echoes an older tick
        MessageType::Measurement => {
            protocol::decode_measurement(&packet, measurement).map(|()| Got::Measurement {
                answers: measurement.answers == command.tick
                    || measurement.tick_echo >= command.tick,
            })
        }
        MessageType::Heartbeat => protocol::decode_heartbeat(&packet).map(|()| Got::Nothing),
        MessageType::Stop => protocol::decode_stop(&packet).map(|(code, reason)| {
            *stop_code = Some(code);
            stop_reason.clear();
            // within the capacity reserved in `new`: no allocation
            stop_reason.push_str(reason);
            Got::Stop
        }),
        // an accept repeated for a resent hello: the rig only answered
        // twice, nothing was lost or malformed (it still advances the
        // sequence, so its copies are old)
        MessageType::Accept => Ok(Got::Nothing),
        // a type the rig must not send
        _ => {
            counters.other += 1;
            return Got::Nothing;
        }
    };
    match result {
        Ok(got) => {
            link.last_seq = env.sequence;
            link.last_heard = Instant::now();
            got
        }
        Err(e) => {
            protocol::count_drop(counters, &e);
            Got::Nothing
        }
    }
}

/// The reason text sent with a stop.
pub fn stop_text(code: StopCode) -> &'static str {
    match code {
        StopCode::Completed => "completed",
        StopCode::Interrupted => "interrupted",
        StopCode::Dislocation => "dislocation",
        StopCode::Safety => "safety limit",
        StopCode::RigLost => "link lost",
        StopCode::ModelFailed => "model failed",
    }
}

// ---------------------------------------------------------------- serving

/// How [`serve`] runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeOptions {
    /// A session with nothing valid from its model for this long is closed
    /// (the rig is disconnected with [`StopCode::RigLost`]).
    pub session_timeout: Duration,
    /// How often the stop flag and the session timeout are checked while
    /// no packet comes.
    pub poll: Duration,
    /// Return after this many sessions have ended (`None`: serve until the
    /// stop flag).
    pub max_sessions: Option<u64>,
    /// The pre-shared key: only packets whose tag verifies under it are
    /// taken or answered, and every packet sent is tagged (`None`: no
    /// authentication, for loopback).
    pub key: Option<Key>,
}

impl Default for ServeOptions {
    fn default() -> ServeOptions {
        ServeOptions {
            session_timeout: Duration::from_secs(1),
            poll: Duration::from_millis(20),
            max_sessions: None,
            key: None,
        }
    }
}

/// What [`serve`] did.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ServeSummary {
    /// Sessions opened.
    pub sessions: u64,
    /// Commands applied (calls of the rig's `exchange`).
    pub commands: u64,
    pub counters: RigCounters,
    /// How the last session ended.
    pub last_stop: Option<StopCode>,
}

/// The open session of [`serve`].
struct Session {
    peer: SocketAddr,
    id: u64,
    setup: RigSetup,
    command: Command,
    measurement: Measurement,
    last_seq: u64,
    /// Our next sequence number in this session.
    next_seq: u64,
    last_heard: Instant,
    rig_name: String,
}

/// The sending half of the server: one socket, one buffer.
struct Sender {
    socket: UdpSocket,
    buf: Vec<u8>,
    epoch: Instant,
    key: Option<Key>,
}

impl Sender {
    /// Encodes with `encode` under sequence number `*seq` (which then
    /// counts on), tags the packet and sends it to `to`; false if either
    /// failed.
    #[allow(clippy::too_many_arguments)]
    fn send(
        &mut self,
        to: SocketAddr,
        session: u64,
        seq: &mut u64,
        model_time: f64,
        counters: &mut RigCounters,
        encode: impl FnOnce(&mut [u8], &Envelope) -> Result<usize, protocol::EncodeError>,
    ) -> bool {
        let env = Envelope {
            session,
            sequence: *seq,
            model_time,
            timestamp_ns: self.epoch.elapsed().as_nanos() as u64,
        };
        let Ok(len) = encode(&mut self.buf, &env) else {
            return false;
        };
        *seq += 1;
        seal(&mut self.buf[..len], self.key.as_ref());
        match self.socket.send_to(&self.buf[..len], to) {
            Ok(_) => {
                counters.sent += 1;
                true
            }
            Err(_) => false,
        }
    }

    /// Sends a packet of no session of ours (a reject): sequence number 1,
    /// the first of the session it answers.
    fn reply(
        &mut self,
        to: SocketAddr,
        session: u64,
        counters: &mut RigCounters,
        encode: impl FnOnce(&mut [u8], &Envelope) -> Result<usize, protocol::EncodeError>,
    ) -> bool {
        self.send(to, session, &mut 1, 0.0, counters, encode)
    }
}

/// Cuts `s` to at most [`protocol::MAX_TEXT`] bytes on a character boundary.
fn clip(s: &str) -> &str {
    let mut end = s.len().min(protocol::MAX_TEXT);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// Serves `rig` on `socket` (already bound) until `stop` is set or
/// `options.max_sessions` sessions have ended; one session at a time.
///
/// A session opens with a valid hello: the rig is connected for its
/// [`RigSetup`] and an accept goes back (a reject with the rig's error if
/// it cannot serve it, or a busy reject while another model's session is
/// open). Each valid command is one call of the rig's `exchange`, answered
/// by a measurement ([`Exchange::Fresh`]), a heartbeat ([`Exchange::Late`])
/// or a stop ([`Exchange::Lost`], which also ends the session). The session
/// ends with the model's stop, a new hello from the same peer, silence for
/// `options.session_timeout`, or the stop flag (the model is then sent a
/// stop with [`StopCode::Interrupted`]). With `options.key`, a packet whose
/// tag does not verify is counted and dropped without an answer, whatever
/// it is. Refuses a socket bound beyond loopback without a key; otherwise
/// fails only if the socket does.
pub fn serve(
    socket: UdpSocket,
    mut rig: Box<dyn Rig>,
    options: ServeOptions,
    stop: &AtomicBool,
) -> Result<ServeSummary, RigError> {
    let local = socket
        .local_addr()
        .map_err(|e| RigError::new(format!("serve: the socket has no address: {e}")))?;
    let io = |what: &str, e: std::io::Error| {
        RigError::new(format!("serve on {local}: cannot {what}: {e}"))
    };
    if !local.ip().is_loopback() && options.key.is_none() {
        return Err(RigError::new(format!(
            "serve on {local}: beyond loopback every packet must be authenticated\n  = hint: give `ServeOptions::key` (`hilc rig serve --key FILE`)"
        )));
    }
    socket
        .set_nonblocking(false)
        .map_err(|e| io("make the socket blocking", e))?;
    socket
        .set_read_timeout(Some(options.poll.max(Duration::from_millis(1))))
        .map_err(|e| io("set a timeout", e))?;
    let mut recv = vec![0u8; RECV_BUF];
    let mut tx = Sender {
        socket,
        buf: vec![0u8; protocol::MAX_PACKET],
        epoch: Instant::now(),
        key: options.key.clone(),
    };
    let mut summary = ServeSummary::default();
    let mut session: Option<Session> = None;
    let mut ended = 0u64;

    // closes the open session with `code`
    let close = |rig: &mut Box<dyn Rig>,
                 session: &mut Option<Session>,
                 summary: &mut ServeSummary,
                 ended: &mut u64,
                 code: StopCode| {
        if session.take().is_some() {
            rig.disconnect(code);
            summary.last_stop = Some(code);
            *ended += 1;
        }
    };

    loop {
        if stop.load(Ordering::Relaxed) {
            if let Some(s) = session.as_mut() {
                let (peer, id, t) = (s.peer, s.id, s.command.time);
                tx.send(
                    peer,
                    id,
                    &mut s.next_seq,
                    t,
                    &mut summary.counters,
                    |b, e| {
                        protocol::encode_stop(
                            b,
                            e,
                            StopCode::Interrupted,
                            "the rig's server was stopped",
                        )
                    },
                );
            }
            close(
                &mut rig,
                &mut session,
                &mut summary,
                &mut ended,
                StopCode::Interrupted,
            );
            return Ok(summary);
        }
        if session
            .as_ref()
            .is_some_and(|s| s.last_heard.elapsed() >= options.session_timeout)
        {
            close(
                &mut rig,
                &mut session,
                &mut summary,
                &mut ended,
                StopCode::RigLost,
            );
        }
        if session.is_none() && options.max_sessions.is_some_and(|m| ended >= m) {
            return Ok(summary);
        }
        let (len, from) = match tx.socket.recv_from(&mut recv) {
            Ok(r) => r,
            // ICMP errors of earlier sends (some systems report them on
            // unconnected sockets) and timeouts
            Err(e) if is_timeout(&e) || is_unreachable(&e) => continue,
            Err(e) => return Err(io("receive", e)),
        };
        summary.counters.received += 1;
        let datagram = &recv[..len];
        let decoded = protocol::decode_packet(datagram);
        let genuine = authentic(datagram, options.key.as_ref());
        if let Some(s) = &session
            && from != s.peer
        {
            match decoded {
                // another model, with the key if there is one: told that the
                // rig is taken (not by whom)
                Ok(p) if p.header.kind == MessageType::Hello && genuine => {
                    let id = p.header.envelope.session;
                    tx.reply(from, id, &mut summary.counters, |b, e| {
                        protocol::encode_reject(
                            b,
                            e,
                            "busy: the rig serves a session for another model",
                        )
                    });
                }
                Ok(p) if p.header.kind == MessageType::Hello => {
                    summary.counters.unauthenticated += 1
                }
                _ => summary.counters.stranger += 1,
            }
            continue;
        }
        let packet = match decoded {
            Ok(p) => p,
            Err(e) => {
                protocol::count_drop(&mut summary.counters, &e);
                continue;
            }
        };
        if !genuine {
            // never answered, whatever it claims to be
            summary.counters.unauthenticated += 1;
            continue;
        }
        let env = packet.header.envelope;
        let kind = packet.header.kind;
        if session.as_ref().is_some_and(|s| env.session != s.id) {
            if kind == MessageType::Hello {
                // the model opens a new session: the old one is over
                close(
                    &mut rig,
                    &mut session,
                    &mut summary,
                    &mut ended,
                    StopCode::Interrupted,
                );
            } else {
                summary.counters.wrong_session += 1;
                continue;
            }
        }

        let Some(s) = session.as_mut() else {
            if kind == MessageType::Hello {
                if let Some(opened) =
                    open_session(rig.as_mut(), &mut tx, &mut summary, &packet, from)
                {
                    session = Some(opened);
                }
            } else {
                // nothing of an unknown session is applied
                summary.counters.wrong_session += 1;
            }
            continue;
        };

        if env.sequence <= s.last_seq {
            summary.counters.old_sequence += 1;
            continue;
        }
        if env.sequence - s.last_seq > protocol::SEQUENCE_WINDOW {
            summary.counters.out_of_window += 1;
            continue;
        }
        match kind {
            MessageType::Command => {
                if let Err(e) = protocol::decode_command(&packet, &mut s.command) {
                    protocol::count_drop(&mut summary.counters, &e);
                    continue;
                }
                s.last_seq = env.sequence;
                s.last_heard = Instant::now();
                summary.commands += 1;
                let (peer, id, t) = (s.peer, s.id, s.command.time);
                // the measurement answers the command just applied
                let before = s.measurement.answers;
                s.measurement.answers = s.command.tick;
                match rig.exchange(&s.command, &mut s.measurement) {
                    Exchange::Fresh => {
                        let m = &s.measurement;
                        let sent = tx.send(
                            peer,
                            id,
                            &mut s.next_seq,
                            t,
                            &mut summary.counters,
                            |b, e| protocol::encode_measurement(b, e, m),
                        );
                        if !sent {
                            // a non-finite measurement is not sent
                            tx.send(
                                peer,
                                id,
                                &mut s.next_seq,
                                t,
                                &mut summary.counters,
                                protocol::encode_heartbeat,
                            );
                        }
                    }
                    Exchange::Late => {
                        s.measurement.answers = before;
                        tx.send(
                            peer,
                            id,
                            &mut s.next_seq,
                            t,
                            &mut summary.counters,
                            protocol::encode_heartbeat,
                        );
                    }
                    Exchange::Lost => {
                        tx.send(
                            peer,
                            id,
                            &mut s.next_seq,
                            t,
                            &mut summary.counters,
                            |b, e| {
                                protocol::encode_stop(b, e, StopCode::RigLost, "the rig is lost")
                            },
                        );
                        close(
                            &mut rig,
                            &mut session,
                            &mut summary,
                            &mut ended,
                            StopCode::RigLost,
                        );
                    }
                }
            }
            MessageType::Heartbeat => {
                if protocol::decode_heartbeat(&packet).is_ok() {
                    s.last_seq = env.sequence;
                    s.last_heard = Instant::now();
                } else {
                    summary.counters.other += 1;
                }
            }
            MessageType::Stop => match protocol::decode_stop(&packet) {
                Ok((code, _)) => close(&mut rig, &mut session, &mut summary, &mut ended, code),
                Err(e) => protocol::count_drop(&mut summary.counters, &e),
            },
            MessageType::Hello => {
                // the same hello again: our accept was lost
                s.last_seq = env.sequence;
                s.last_heard = Instant::now();
                let (peer, id) = (s.peer, s.id);
                let accept = accept_for(&s.setup, &s.rig_name);
                tx.send(
                    peer,
                    id,
                    &mut s.next_seq,
                    0.0,
                    &mut summary.counters,
                    |b, e| protocol::encode_accept(b, e, &accept),
                );
            }
            MessageType::Accept | MessageType::Reject | MessageType::Measurement => {
                summary.counters.other += 1
            }
        }
    }
}

fn accept_for<'a>(setup: &RigSetup, rig_name: &'a str) -> Accept<'a> {
    Accept {
        cycle: setup.cycle,
        positions: setup.position.len() as u16,
        forces: setup.force.len() as u16,
        torques: if setup.torque_feedback {
            setup.position.len() as u16
        } else {
            0
        },
        rig_name: clip(rig_name),
    }
}

/// Answers a hello from `from`: connects the rig and sends the accept, or a
/// reject.
fn open_session(
    rig: &mut dyn Rig,
    tx: &mut Sender,
    summary: &mut ServeSummary,
    packet: &Packet<'_>,
    from: SocketAddr,
) -> Option<Session> {
    let id = packet.header.envelope.session;
    let setup = match protocol::decode_hello(packet) {
        Ok(s) => s,
        Err(e) => {
            protocol::count_drop(&mut summary.counters, &e);
            let reason = format!("bad hello: {e}");
            tx.reply(from, id, &mut summary.counters, |b, e| {
                protocol::encode_reject(b, e, &reason)
            });
            return None;
        }
    };
    if id == 0 {
        summary.counters.other += 1;
        tx.reply(from, id, &mut summary.counters, |b, e| {
            protocol::encode_reject(b, e, "the session id must not be 0")
        });
        return None;
    }
    if let Err(e) = rig.connect(&setup) {
        let reason = clip(&e.message).to_string();
        tx.reply(from, id, &mut summary.counters, |b, e| {
            protocol::encode_reject(b, e, &reason)
        });
        return None;
    }
    let rig_name = rig.name();
    summary.sessions += 1;
    let mut session = Session {
        peer: from,
        id,
        command: Command::new(&setup),
        measurement: Measurement::new(&setup),
        setup,
        last_seq: packet.header.envelope.sequence,
        // the accept is the session's first packet of ours
        next_seq: 1,
        last_heard: Instant::now(),
        rig_name,
    };
    let accept = accept_for(&session.setup, &session.rig_name);
    tx.send(
        from,
        id,
        &mut session.next_seq,
        0.0,
        &mut summary.counters,
        |b, e| protocol::encode_accept(b, e, &accept),
    );
    Some(session)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Channel;

    fn setup() -> RigSetup {
        RigSetup {
            cycle: 0.004,
            position: vec![Channel::new("flex", "rad")],
            force: vec![],
            torque_feedback: false,
        }
    }

    /// A rig beyond loopback without a key is refused before a socket is
    /// opened (TEST-NET-1 addresses: nothing answers there anyway).
    #[test]
    fn a_remote_rig_without_a_key_is_refused_before_any_packet() {
        for addr in ["192.0.2.10:5005", "[2001:db8::1]:5005"] {
            let mut rig = UdpRig::new(addr.parse().unwrap(), UdpRigOptions::default());
            let e = rig.connect(&setup()).expect_err("refused").to_string();
            assert!(
                e.contains("must be authenticated") && e.contains("--key FILE"),
                "{e}"
            );
            assert_eq!(rig.counters().sent, 0, "{addr}: a packet was sent");
            assert!(rig.local_addr().is_none(), "{addr}: a socket was opened");
        }
    }

    /// On loopback no key is needed: the refusal is for remote rigs only
    /// (nothing listens on the port, so the handshake fails later, for
    /// another reason).
    #[test]
    fn a_loopback_rig_needs_no_key() {
        let options = UdpRigOptions {
            connect_timeout: Duration::from_millis(50),
            ..UdpRigOptions::default()
        };
        let mut rig = UdpRig::new("127.0.0.1:9".parse().unwrap(), options);
        let e = rig
            .connect(&setup())
            .expect_err("no rig listens")
            .to_string();
        assert!(!e.contains("must be authenticated"), "{e}");
    }
}
