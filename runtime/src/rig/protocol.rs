//! The binary UDP protocol of `docs/protocol.md` (version 2): packet
//! encoding, decoding and authentication.
//!
//! A packet is a 44-byte header, a payload, a 32-byte authentication tag
//! and a CRC-32 over all of them, little-endian; `docs/protocol.md` gives
//! every offset. The tag is HMAC-SHA-256 under a pre-shared [`Key`] over
//! the header and the payload ([`sign`], [`authentic`]), or zero in a
//! session without a key. This module only
//! turns bytes into values and back — it knows no sockets and no clocks
//! (the caller hands in the session, sequence number and timestamp in an
//! [`Envelope`]); [`super::udp`] holds the two ends of a link.
//!
//! Invariants:
//! - **No panic on any input.** Every decoder returns a [`DecodeError`]
//!   naming the first thing wrong; every encoder a [`EncodeError`].
//! - **Nothing half-written.** A decoder that fails leaves its output
//!   untouched; an encoder that fails leaves the rest of the buffer
//!   unspecified but returns no length.
//! - **No allocation** in [`encode_command`], [`encode_measurement`],
//!   [`decode_packet`], [`decode_command`] and [`decode_measurement`]: the
//!   channel counts of a session are the lengths of the caller's
//!   [`Command`] and [`Measurement`] vectors, and the output lands in them
//!   or in the caller's buffer. Only the handshake ([`decode_hello`])
//!   allocates, to build a [`RigSetup`].
//! - **Bit-exact values.** Every `f64` travels as its raw IEEE-754 bits, so
//!   a decoded value is the encoded one bit for bit. Command and
//!   measurement values, the model time and the cycle must be finite; a
//!   packet carrying a NaN or an infinity there is refused on both sides.
//!
//! Decoding order (so that every packet is classified the same way on every
//! receiver): length of the header → magic → version → declared payload
//! length against the datagram length → CRC → message type → (the
//! receiver: the tag, the session, the sequence window) → payload.

use super::{Command, Measurement, RigSetup, StopCode};
use std::fmt;

/// The first four bytes of every packet.
pub const MAGIC: [u8; 4] = *b"HILC";
/// The protocol version this module speaks.
pub const VERSION: u16 = 2;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 44;
/// Bytes of the authentication tag after the payload (HMAC-SHA-256).
pub const TAG_LEN: usize = 32;
/// Bytes of the trailing CRC-32.
pub const CRC_LEN: usize = 4;
/// Bytes of a packet besides its payload.
pub const OVERHEAD: usize = HEADER_LEN + TAG_LEN + CRC_LEN;
/// The receivers apply a packet only if its sequence number is at most
/// this far ahead of the last one applied from the same sender: more than
/// 1 s of packets at a 1 ms cycle, longer than either side waits in
/// silence before it gives the session up (`docs/protocol.md` §5).
pub const SEQUENCE_WINDOW: u64 = 1024;
/// The fewest bytes a key may have (the output size of SHA-256).
pub const MIN_KEY_LEN: usize = 32;
/// The largest UDP payload over IPv4; no packet is longer.
pub const MAX_PACKET: usize = 65_507;
/// The most channels of one kind a hello may declare.
pub const MAX_CHANNELS: usize = 256;
/// The longest text (name, unit, reason) in bytes of UTF-8.
pub const MAX_TEXT: usize = 1024;

/// Bit 0 of the hello's flags: the measurement carries τ̄f.
pub const HELLO_TORQUE_FEEDBACK: u32 = 1;

/// The message types (header offset 6).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum MessageType {
    /// Model → rig: opens a session (channels, cycle).
    Hello = 1,
    /// Rig → model: the session is open.
    Accept = 2,
    /// Rig → model: the session is refused, with a reason.
    Reject = 3,
    /// Model → rig: one cycle's set-points.
    Command = 4,
    /// Rig → model: one cycle's measurement.
    Measurement = 5,
    /// Either way: the session ends, with a [`StopCode`] and a reason.
    Stop = 6,
    /// Either way: no content; keeps the session alive.
    Heartbeat = 7,
}

impl MessageType {
    pub fn from_u16(v: u16) -> Option<MessageType> {
        Some(match v {
            1 => MessageType::Hello,
            2 => MessageType::Accept,
            3 => MessageType::Reject,
            4 => MessageType::Command,
            5 => MessageType::Measurement,
            6 => MessageType::Stop,
            7 => MessageType::Heartbeat,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            MessageType::Hello => "hello",
            MessageType::Accept => "accept",
            MessageType::Reject => "reject",
            MessageType::Command => "command",
            MessageType::Measurement => "measurement",
            MessageType::Stop => "stop",
            MessageType::Heartbeat => "heartbeat",
        }
    }
}

/// What the sender fills into every header besides the type and length.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Envelope {
    /// The session id (chosen by the model in its hello; never 0).
    pub session: u64,
    /// Per sender and session, increasing by one with every packet sent.
    pub sequence: u64,
    /// Model time, s: of the command (in a command), of the newest command
    /// the rig had received when sending (in a measurement), of the last
    /// command otherwise.
    pub model_time: f64,
    /// The sender's monotonic clock at sending, ns (arbitrary origin).
    pub timestamp_ns: u64,
}

/// A decoded header.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Header {
    pub kind: MessageType,
    pub envelope: Envelope,
}

/// A packet whose header, length and CRC were checked; the payload is not
/// yet decoded.
#[derive(Copy, Clone, Debug)]
pub struct Packet<'a> {
    pub header: Header,
    pub payload: &'a [u8],
}

/// Why a packet was refused.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than a header, a tag and a CRC.
    TooShort { len: usize },
    /// The first four bytes are not `HILC`.
    BadMagic,
    /// Another protocol version.
    BadVersion { version: u16 },
    /// The header's payload length does not match the datagram's length.
    BadLength { declared: u32, actual: usize },
    /// The CRC-32 does not match the header and payload.
    BadCrc { expected: u32, found: u32 },
    /// A message type this version does not define.
    UnknownType { code: u16 },
    /// A valid packet of another type than the decoder's.
    UnexpectedType {
        expected: MessageType,
        found: MessageType,
    },
    /// A command or measurement payload of another size than the session's
    /// channel counts give.
    WrongCounts { expected: usize, found: usize },
    /// A NaN or infinity where only finite values are allowed.
    NonFinite { field: &'static str },
    /// A hello, accept, reject or stop payload that is malformed: cut short,
    /// with bytes left over, or with a field out of range.
    BadPayload { what: &'static str },
    /// A text field that is not UTF-8, is empty where a name is needed, or
    /// is longer than [`MAX_TEXT`].
    BadText { field: &'static str },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DecodeError::TooShort { len } => {
                write!(
                    f,
                    "packet too short: expected at least {OVERHEAD} bytes, found {len}"
                )
            }
            DecodeError::BadMagic => write!(f, "bad magic: expected `HILC`"),
            DecodeError::BadVersion { version } => {
                write!(
                    f,
                    "unsupported protocol version: expected {VERSION}, found {version}"
                )
            }
            DecodeError::BadLength { declared, actual } => write!(
                f,
                "bad length: the header declares {declared} payload bytes, the datagram holds {}",
                actual.saturating_sub(OVERHEAD)
            ),
            DecodeError::BadCrc { expected, found } => {
                write!(
                    f,
                    "bad CRC-32: expected {expected:#010x}, found {found:#010x}"
                )
            }
            DecodeError::UnknownType { code } => write!(f, "unknown message type {code}"),
            DecodeError::UnexpectedType { expected, found } => {
                write!(
                    f,
                    "expected a `{}` message, found `{}`",
                    expected.name(),
                    found.name()
                )
            }
            DecodeError::WrongCounts { expected, found } => write!(
                f,
                "payload does not match the session's channel counts: expected {expected} bytes, found {found}"
            ),
            DecodeError::NonFinite { field } => write!(f, "non-finite value in `{field}`"),
            DecodeError::BadPayload { what } => write!(f, "malformed payload: {what}"),
            DecodeError::BadText { field } => {
                write!(f, "bad text in `{field}`: not UTF-8, empty or too long")
            }
        }
    }
}

impl std::error::Error for DecodeError {}

/// Why a packet could not be encoded.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// The buffer is shorter than the packet.
    BufferTooSmall { needed: usize },
    /// The packet would be longer than [`MAX_PACKET`].
    TooLarge { needed: usize },
    /// A NaN or infinity in a field that must be finite.
    NonFinite { field: &'static str },
    /// `rates` and `positions` of a command differ in length, more than
    /// [`MAX_CHANNELS`] channels, or a text longer than [`MAX_TEXT`] (or an
    /// empty name).
    BadValue { what: &'static str },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferTooSmall { needed } => {
                write!(f, "buffer too small: the packet needs {needed} bytes")
            }
            EncodeError::TooLarge { needed } => {
                write!(
                    f,
                    "packet too large: {needed} bytes, at most {MAX_PACKET} fit one datagram"
                )
            }
            EncodeError::NonFinite { field } => {
                write!(f, "cannot send a non-finite value in `{field}`")
            }
            EncodeError::BadValue { what } => write!(f, "cannot encode: {what}"),
        }
    }
}

impl std::error::Error for EncodeError {}

// ---------------------------------------------------------------- CRC-32

/// CRC-32 (IEEE 802.3, as in Ethernet, zlib and PNG): reflected, initial
/// value and final XOR 0xFFFFFFFF. `crc32(b"123456789") == 0xCBF43926`.
/// `crc32fast` (already in the build for the recorder's compressors):
/// table-driven or SIMD, allocation-free, so fit for the real-time step.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

// ---------------------------------------------------------------- sizes

/// Payload bytes of a command with `positions` position and `forces` force
/// channels: tick, flags, positions, rates, forces.
pub const fn command_payload_len(positions: usize, forces: usize) -> usize {
    8 + 4 + 8 * (2 * positions + forces)
}

/// Payload bytes of a measurement: tick echo, rig time, status, the tick
/// it answers, displacements (one per force channel), torques (one per
/// position channel, zero without torque feedback).
pub const fn measurement_payload_len(positions: usize, forces: usize) -> usize {
    8 + 8 + 4 + 8 + 8 * (forces + positions)
}

/// Bytes of a whole packet with `payload` payload bytes.
pub const fn packet_len(payload: usize) -> usize {
    OVERHEAD + payload
}

// ---------------------------------------------------------------- writing

/// Writes little-endian fields into a slice known to be long enough.
struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        // The caller sized the packet before writing; `get_mut` keeps an
        // arithmetic slip from panicking (the packet would then fail the
        // receiver's CRC instead).
        if let Some(dst) = self.buf.get_mut(self.at..self.at + b.len()) {
            dst.copy_from_slice(b);
        }
        self.at += b.len();
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn text(&mut self, s: &str) {
        self.u16(s.len() as u16);
        self.bytes(s.as_bytes());
    }
}

/// Checks the room for a packet with `payload` payload bytes, writes the
/// header, lets `body` write the payload and appends the CRC. Returns the
/// packet length.
fn write_packet(
    out: &mut [u8],
    kind: MessageType,
    env: &Envelope,
    payload: usize,
    body: impl FnOnce(&mut Writer<'_>),
) -> Result<usize, EncodeError> {
    let needed = packet_len(payload);
    if needed > MAX_PACKET {
        return Err(EncodeError::TooLarge { needed });
    }
    if out.len() < needed {
        return Err(EncodeError::BufferTooSmall { needed });
    }
    if !env.model_time.is_finite() {
        return Err(EncodeError::NonFinite {
            field: "model time",
        });
    }
    let mut w = Writer {
        buf: &mut out[..needed],
        at: 0,
    };
    w.bytes(&MAGIC);
    w.u16(VERSION);
    w.u16(kind as u16);
    w.u64(env.session);
    w.u64(env.sequence);
    w.f64(env.model_time);
    w.u64(env.timestamp_ns);
    w.u32(payload as u32);
    body(&mut w);
    // No key yet: a zero tag ([`sign`] writes the real one).
    let end = HEADER_LEN + payload;
    out[end..end + TAG_LEN].fill(0);
    let crc = crc32(&out[..end + TAG_LEN]);
    out[end + TAG_LEN..needed].copy_from_slice(&crc.to_le_bytes());
    Ok(needed)
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn check_text(s: &str, name: bool) -> Result<(), EncodeError> {
    if s.len() > MAX_TEXT {
        return Err(EncodeError::BadValue {
            what: "a text is longer than 1024 bytes",
        });
    }
    if name && s.is_empty() {
        return Err(EncodeError::BadValue {
            what: "a channel name or unit is empty",
        });
    }
    Ok(())
}

/// Encodes a command packet into `out`; returns its length. The model time
/// of the header is `command.time` (`env.model_time` is ignored).
/// Allocation-free.
pub fn encode_command(
    out: &mut [u8],
    env: &Envelope,
    command: &Command,
) -> Result<usize, EncodeError> {
    let n = command.positions.len();
    if command.rates.len() != n {
        return Err(EncodeError::BadValue {
            what: "a command has not as many rates as positions",
        });
    }
    for (field, v) in [
        ("positions", &command.positions),
        ("rates", &command.rates),
        ("forces", &command.forces),
    ] {
        if !all_finite(v) {
            return Err(EncodeError::NonFinite { field });
        }
    }
    let env = Envelope {
        model_time: command.time,
        ..*env
    };
    write_packet(
        out,
        MessageType::Command,
        &env,
        command_payload_len(n, command.forces.len()),
        |w| {
            w.u64(command.tick);
            w.u32(command.flags);
            for &v in command
                .positions
                .iter()
                .chain(&command.rates)
                .chain(&command.forces)
            {
                w.f64(v);
            }
        },
    )
}

/// Encodes a measurement packet into `out`; returns its length.
/// Allocation-free.
pub fn encode_measurement(
    out: &mut [u8],
    env: &Envelope,
    m: &Measurement,
) -> Result<usize, EncodeError> {
    if !m.time.is_finite() {
        return Err(EncodeError::NonFinite { field: "rig time" });
    }
    for (field, v) in [("displacements", &m.displacements), ("torques", &m.torques)] {
        if !all_finite(v) {
            return Err(EncodeError::NonFinite { field });
        }
    }
    let len = measurement_payload_len(m.torques.len(), m.displacements.len());
    write_packet(out, MessageType::Measurement, env, len, |w| {
        w.u64(m.tick_echo);
        w.f64(m.time);
        w.u32(m.status);
        w.u64(m.answers);
        for &v in m.displacements.iter().chain(&m.torques) {
            w.f64(v);
        }
    })
}

/// Generalised-force unit along a coordinate of unit `unit`: N·m about an
/// angle, N along a length, `J/unit` otherwise (the torque channels of a
/// hello).
pub fn generalised_force_unit(unit: &str) -> String {
    match unit {
        "rad" => "N·m".to_string(),
        "m" => "N".to_string(),
        u => format!("J/{u}"),
    }
}

/// Encodes a hello for `setup` into `out`; the torque channels carry the
/// names of the position channels and [`generalised_force_unit`]s.
pub fn encode_hello(
    out: &mut [u8],
    env: &Envelope,
    setup: &RigSetup,
) -> Result<usize, EncodeError> {
    if !(setup.cycle.is_finite() && setup.cycle > 0.0) {
        return Err(EncodeError::BadValue {
            what: "the cycle must be a positive finite time",
        });
    }
    if setup.position.len() > MAX_CHANNELS || setup.force.len() > MAX_CHANNELS {
        return Err(EncodeError::BadValue {
            what: "more than 256 channels of one kind",
        });
    }
    let torque_units: Vec<String> = if setup.torque_feedback {
        setup
            .position
            .iter()
            .map(|c| generalised_force_unit(&c.unit))
            .collect()
    } else {
        Vec::new()
    };
    let mut len = 8 + 4 + 3 * 2;
    for c in setup.position.iter().chain(&setup.force) {
        check_text(&c.name, true)?;
        check_text(&c.unit, true)?;
        len += 4 + c.name.len() + c.unit.len();
    }
    for (c, u) in setup.position.iter().zip(&torque_units) {
        len += 4 + c.name.len() + u.len();
    }
    let flags = if setup.torque_feedback {
        HELLO_TORQUE_FEEDBACK
    } else {
        0
    };
    write_packet(out, MessageType::Hello, env, len, |w| {
        w.f64(setup.cycle);
        w.u32(flags);
        w.u16(setup.position.len() as u16);
        for c in &setup.position {
            w.text(&c.name);
            w.text(&c.unit);
        }
        w.u16(setup.force.len() as u16);
        for c in &setup.force {
            w.text(&c.name);
            w.text(&c.unit);
        }
        w.u16(torque_units.len() as u16);
        for (c, u) in setup.position.iter().zip(&torque_units) {
            w.text(&c.name);
            w.text(u);
        }
    })
}

/// The content of an accept.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Accept<'a> {
    /// The cycle the rig runs the session at, s (equal to the hello's).
    pub cycle: f64,
    /// The channel counts the rig will exchange (equal to the hello's).
    pub positions: u16,
    pub forces: u16,
    pub torques: u16,
    /// The rig's name for reports.
    pub rig_name: &'a str,
}

/// Encodes an accept into `out`.
pub fn encode_accept(
    out: &mut [u8],
    env: &Envelope,
    accept: &Accept<'_>,
) -> Result<usize, EncodeError> {
    if !(accept.cycle.is_finite() && accept.cycle > 0.0) {
        return Err(EncodeError::BadValue {
            what: "the cycle must be a positive finite time",
        });
    }
    check_text(accept.rig_name, false)?;
    write_packet(
        out,
        MessageType::Accept,
        env,
        8 + 6 + 2 + accept.rig_name.len(),
        |w| {
            w.f64(accept.cycle);
            w.u16(accept.positions);
            w.u16(accept.forces);
            w.u16(accept.torques);
            w.text(accept.rig_name);
        },
    )
}

/// Encodes a reject with `reason` into `out`.
pub fn encode_reject(out: &mut [u8], env: &Envelope, reason: &str) -> Result<usize, EncodeError> {
    check_text(reason, false)?;
    write_packet(out, MessageType::Reject, env, 2 + reason.len(), |w| {
        w.text(reason)
    })
}

/// Encodes a stop with `code` and `reason` into `out`.
pub fn encode_stop(
    out: &mut [u8],
    env: &Envelope,
    code: StopCode,
    reason: &str,
) -> Result<usize, EncodeError> {
    check_text(reason, false)?;
    write_packet(out, MessageType::Stop, env, 2 + 2 + reason.len(), |w| {
        w.u16(code as u16);
        w.text(reason);
    })
}

/// Encodes a heartbeat into `out`.
pub fn encode_heartbeat(out: &mut [u8], env: &Envelope) -> Result<usize, EncodeError> {
    write_packet(out, MessageType::Heartbeat, env, 0, |_| {})
}

// ---------------------------------------------------------------- reading

fn le_u16(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(s) => u16::from_le_bytes([s[0], s[1]]),
        None => 0,
    }
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(s) => u32::from_le_bytes([s[0], s[1], s[2], s[3]]),
        None => 0,
    }
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    match b.get(at..at + 8) {
        Some(s) => u64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]),
        None => 0,
    }
}

fn le_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(le_u64(b, at))
}

/// Checks a datagram's header, length and CRC. Allocation-free.
pub fn decode_packet(datagram: &[u8]) -> Result<Packet<'_>, DecodeError> {
    let len = datagram.len();
    if len < OVERHEAD {
        return Err(DecodeError::TooShort { len });
    }
    if datagram[0..4] != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    let version = le_u16(datagram, 4);
    if version != VERSION {
        return Err(DecodeError::BadVersion { version });
    }
    let declared = le_u32(datagram, 40);
    if declared as usize != len - OVERHEAD {
        return Err(DecodeError::BadLength {
            declared,
            actual: len,
        });
    }
    let end = len - CRC_LEN;
    let expected = crc32(&datagram[..end]);
    let found = le_u32(datagram, end);
    if expected != found {
        return Err(DecodeError::BadCrc { expected, found });
    }
    let code = le_u16(datagram, 6);
    let kind = MessageType::from_u16(code).ok_or(DecodeError::UnknownType { code })?;
    let model_time = le_f64(datagram, 24);
    if !model_time.is_finite() {
        return Err(DecodeError::NonFinite {
            field: "model time",
        });
    }
    Ok(Packet {
        header: Header {
            kind,
            envelope: Envelope {
                session: le_u64(datagram, 8),
                sequence: le_u64(datagram, 16),
                model_time,
                timestamp_ns: le_u64(datagram, 32),
            },
        },
        payload: &datagram[HEADER_LEN..end - TAG_LEN],
    })
}

fn expect_kind(packet: &Packet<'_>, expected: MessageType) -> Result<(), DecodeError> {
    if packet.header.kind != expected {
        return Err(DecodeError::UnexpectedType {
            expected,
            found: packet.header.kind,
        });
    }
    Ok(())
}

/// Checks that the `count` f64 starting at `at` are finite.
fn finite_run(p: &[u8], at: usize, count: usize, field: &'static str) -> Result<(), DecodeError> {
    for k in 0..count {
        if !le_f64(p, at + 8 * k).is_finite() {
            return Err(DecodeError::NonFinite { field });
        }
    }
    Ok(())
}

fn read_run(p: &[u8], at: usize, out: &mut [f64]) {
    for (k, v) in out.iter_mut().enumerate() {
        *v = le_f64(p, at + 8 * k);
    }
}

/// Decodes a command packet into `command`, whose vector lengths are the
/// session's channel counts; `command.time` becomes the header's model
/// time. On error `command` is untouched. Allocation-free.
pub fn decode_command(packet: &Packet<'_>, command: &mut Command) -> Result<(), DecodeError> {
    expect_kind(packet, MessageType::Command)?;
    let (n, m) = (command.positions.len(), command.forces.len());
    let p = packet.payload;
    let expected = command_payload_len(n, m);
    if p.len() != expected || command.rates.len() != n {
        return Err(DecodeError::WrongCounts {
            expected,
            found: p.len(),
        });
    }
    finite_run(p, 12, n, "positions")?;
    finite_run(p, 12 + 8 * n, n, "rates")?;
    finite_run(p, 12 + 16 * n, m, "forces")?;
    command.tick = le_u64(p, 0);
    command.flags = le_u32(p, 8);
    command.time = packet.header.envelope.model_time;
    read_run(p, 12, &mut command.positions);
    read_run(p, 12 + 8 * n, &mut command.rates);
    read_run(p, 12 + 16 * n, &mut command.forces);
    Ok(())
}

/// Decodes a measurement packet into `m`, whose vector lengths are the
/// session's channel counts. On error `m` is untouched. Allocation-free.
pub fn decode_measurement(packet: &Packet<'_>, m: &mut Measurement) -> Result<(), DecodeError> {
    expect_kind(packet, MessageType::Measurement)?;
    let (n, f) = (m.torques.len(), m.displacements.len());
    let p = packet.payload;
    let expected = measurement_payload_len(n, f);
    if p.len() != expected {
        return Err(DecodeError::WrongCounts {
            expected,
            found: p.len(),
        });
    }
    let time = le_f64(p, 8);
    if !time.is_finite() {
        return Err(DecodeError::NonFinite { field: "rig time" });
    }
    finite_run(p, 28, f, "displacements")?;
    finite_run(p, 28 + 8 * f, n, "torques")?;
    m.tick_echo = le_u64(p, 0);
    m.time = time;
    m.status = le_u32(p, 16);
    m.answers = le_u64(p, 20);
    read_run(p, 28, &mut m.displacements);
    read_run(p, 28 + 8 * f, &mut m.torques);
    Ok(())
}

/// Reads the fields of a hello, accept, reject or stop payload, every read
/// bounds-checked.
struct Reader<'a> {
    p: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let s = self
            .p
            .get(self.at..self.at.saturating_add(n))
            .ok_or(DecodeError::BadPayload { what: "cut short" })?;
        self.at += n;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        Ok(le_u16(self.take(2)?, 0))
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(le_u32(self.take(4)?, 0))
    }
    fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(le_f64(self.take(8)?, 0))
    }
    fn text(&mut self, field: &'static str, nonempty: bool) -> Result<&'a str, DecodeError> {
        let len = self.u16()? as usize;
        if len > MAX_TEXT || (nonempty && len == 0) {
            return Err(DecodeError::BadText { field });
        }
        std::str::from_utf8(self.take(len)?).map_err(|_| DecodeError::BadText { field })
    }
    fn end(&self) -> Result<(), DecodeError> {
        if self.at != self.p.len() {
            return Err(DecodeError::BadPayload {
                what: "bytes left over after the last field",
            });
        }
        Ok(())
    }
    fn channels(&mut self) -> Result<Vec<super::Channel>, DecodeError> {
        let count = self.u16()? as usize;
        if count > MAX_CHANNELS {
            return Err(DecodeError::BadPayload {
                what: "more than 256 channels of one kind",
            });
        }
        let mut v = Vec::with_capacity(count);
        for _ in 0..count {
            let name = self.text("channel name", true)?;
            let unit = self.text("channel unit", true)?;
            v.push(super::Channel::new(name, unit));
        }
        Ok(v)
    }
}

/// Decodes a hello into the session's [`RigSetup`]. The torque channel list
/// must be empty or name the position channels in order.
pub fn decode_hello(packet: &Packet<'_>) -> Result<RigSetup, DecodeError> {
    expect_kind(packet, MessageType::Hello)?;
    let mut r = Reader {
        p: packet.payload,
        at: 0,
    };
    let cycle = r.f64()?;
    if !cycle.is_finite() {
        return Err(DecodeError::NonFinite { field: "cycle" });
    }
    if cycle <= 0.0 {
        return Err(DecodeError::BadPayload {
            what: "the cycle is not positive",
        });
    }
    let flags = r.u32()?;
    if flags & !HELLO_TORQUE_FEEDBACK != 0 {
        return Err(DecodeError::BadPayload {
            what: "unknown hello flags",
        });
    }
    let position = r.channels()?;
    let force = r.channels()?;
    let torque = r.channels()?;
    r.end()?;
    let torque_feedback = flags & HELLO_TORQUE_FEEDBACK != 0;
    let expected = if torque_feedback { position.len() } else { 0 };
    if torque.len() != expected || torque.iter().zip(&position).any(|(t, p)| t.name != p.name) {
        return Err(DecodeError::BadPayload {
            what: "the torque channels must be the position channels with torque feedback, none without",
        });
    }
    Ok(RigSetup {
        cycle,
        position,
        force,
        torque_feedback,
    })
}

/// Decodes an accept.
pub fn decode_accept<'a>(packet: &Packet<'a>) -> Result<Accept<'a>, DecodeError> {
    expect_kind(packet, MessageType::Accept)?;
    let mut r = Reader {
        p: packet.payload,
        at: 0,
    };
    let cycle = r.f64()?;
    if !cycle.is_finite() {
        return Err(DecodeError::NonFinite { field: "cycle" });
    }
    let positions = r.u16()?;
    let forces = r.u16()?;
    let torques = r.u16()?;
    let rig_name = r.text("rig name", false)?;
    r.end()?;
    Ok(Accept {
        cycle,
        positions,
        forces,
        torques,
        rig_name,
    })
}

/// Decodes a reject; returns its reason.
pub fn decode_reject<'a>(packet: &Packet<'a>) -> Result<&'a str, DecodeError> {
    expect_kind(packet, MessageType::Reject)?;
    let mut r = Reader {
        p: packet.payload,
        at: 0,
    };
    let reason = r.text("reason", false)?;
    r.end()?;
    Ok(reason)
}

/// Decodes a stop; returns its code and reason. Allocation-free.
pub fn decode_stop<'a>(packet: &Packet<'a>) -> Result<(StopCode, &'a str), DecodeError> {
    expect_kind(packet, MessageType::Stop)?;
    let mut r = Reader {
        p: packet.payload,
        at: 0,
    };
    let code = StopCode::from_u16(r.u16()?).ok_or(DecodeError::BadPayload {
        what: "unknown stop code",
    })?;
    let reason = r.text("reason", false)?;
    r.end()?;
    Ok((code, reason))
}

/// Checks a heartbeat (its payload is empty).
pub fn decode_heartbeat(packet: &Packet<'_>) -> Result<(), DecodeError> {
    expect_kind(packet, MessageType::Heartbeat)?;
    if !packet.payload.is_empty() {
        return Err(DecodeError::BadPayload {
            what: "a heartbeat carries no payload",
        });
    }
    Ok(())
}

// ---------------------------------------------------------------- authentication

type HmacSha256 = hmac::Hmac<sha2::Sha256>;

/// A pre-shared key: every packet of a session carries an HMAC-SHA-256
/// tag under it ([`sign`]), and a receiver with a key applies only packets
/// whose tag it verifies ([`authentic`]). Holds the keyed state, so that
/// signing and verifying allocate nothing.
#[derive(Clone)]
pub struct Key {
    mac: HmacSha256,
    len: usize,
}

impl Key {
    /// A key of `bytes` (the whole content of a key file); at least
    /// [`MIN_KEY_LEN`] bytes.
    pub fn new(bytes: &[u8]) -> Result<Key, super::RigError> {
        use hmac::KeyInit;
        if bytes.len() < MIN_KEY_LEN {
            return Err(super::RigError::new(format!(
                "a key of {} bytes is too short: expected at least {MIN_KEY_LEN}\n  = hint: make one with `head -c 32 /dev/urandom > rig.key && chmod 600 rig.key`",
                bytes.len()
            )));
        }
        let mac = HmacSha256::new_from_slice(bytes)
            .map_err(|_| super::RigError::new("the key cannot key HMAC-SHA-256"))?;
        Ok(Key {
            mac,
            len: bytes.len(),
        })
    }

    /// The tag of `data` (header and payload).
    fn tag(&self, data: &[u8]) -> HmacSha256 {
        use hmac::Mac;
        let mut mac = self.mac.clone();
        mac.update(data);
        mac
    }
}

impl fmt::Debug for Key {
    // never the key itself
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({} bytes)", self.len)
    }
}

impl PartialEq for Key {
    /// Two keys are equal if they tag alike (compared on a fixed text in
    /// constant time; for options that derive `PartialEq`).
    fn eq(&self, other: &Key) -> bool {
        use hmac::Mac;
        let probe = b"hilc key comparison";
        let theirs = other.tag(probe).finalize().into_bytes();
        self.len == other.len && self.tag(probe).verify_slice(&theirs).is_ok()
    }
}

/// Writes the tag of an encoded packet under `key` and renews its CRC.
/// Allocation-free; a slice shorter than a packet is left as it is.
pub fn sign(packet: &mut [u8], key: &Key) {
    use hmac::Mac;
    let len = packet.len();
    if len < OVERHEAD {
        return;
    }
    let (at, end) = (len - CRC_LEN - TAG_LEN, len - CRC_LEN);
    let tag = key.tag(&packet[..at]).finalize().into_bytes();
    packet[at..end].copy_from_slice(&tag);
    let crc = crc32(&packet[..end]);
    packet[end..].copy_from_slice(&crc.to_le_bytes());
}

/// Whether the tag of `datagram` (a packet [`decode_packet`] accepted) is
/// that of its header and payload under `key`, compared in constant time.
/// Allocation-free.
pub fn authentic(datagram: &[u8], key: &Key) -> bool {
    use hmac::Mac;
    let len = datagram.len();
    if len < OVERHEAD {
        return false;
    }
    let (at, end) = (len - CRC_LEN - TAG_LEN, len - CRC_LEN);
    key.tag(&datagram[..at])
        .verify_slice(&datagram[at..end])
        .is_ok()
}

/// Adds one dropped packet to `counters` under the field for `error`:
/// `bad_crc`; `bad_length` for a short, mis-sized or wrong-count packet;
/// `other` for the rest (magic, version, type, values, texts).
pub fn count_drop(counters: &mut super::RigCounters, error: &DecodeError) {
    match error {
        DecodeError::BadCrc { .. } => counters.bad_crc += 1,
        DecodeError::TooShort { .. }
        | DecodeError::BadLength { .. }
        | DecodeError::WrongCounts { .. } => counters.bad_length += 1,
        _ => counters.other += 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
    }

    #[test]
    fn layout_constants() {
        assert_eq!(command_payload_len(3, 3), 12 + 72);
        assert_eq!(measurement_payload_len(3, 3), 28 + 48);
        assert_eq!(packet_len(0), 80);
    }
}
