//! The packet codec of `docs/protocol.md`: round trips of every message,
//! every refusal with its kind, the documented example packet byte for
//! byte, and properties over random input — decoding never panics, any
//! single changed byte is refused, encode → decode is the identity.
//!
//! `HILC_FUZZ_CASES=N` runs N cases per property instead of 512.

use hilc_runtime::rig::protocol::{self, *};
use hilc_runtime::rig::{Channel, Command, Measurement, RigSetup, StopCode};
use proptest::prelude::*;

fn env() -> Envelope {
    Envelope {
        session: 0x1122_3344_5566_7788,
        sequence: 42,
        model_time: 0.125,
        timestamp_ns: 987_654_321,
    }
}

fn hip_setup(torque_feedback: bool) -> RigSetup {
    RigSetup {
        cycle: 0.004,
        position: vec![
            Channel::new("hip_flexion", "rad"),
            Channel::new("hip_adduction", "rad"),
            Channel::new("hip_rotation", "rad"),
        ],
        force: vec![
            Channel::new("head_x", "m"),
            Channel::new("head_y", "m"),
            Channel::new("head_z", "m"),
        ],
        torque_feedback,
    }
}

fn sample_command() -> Command {
    Command {
        tick: 1000,
        time: 4.0,
        positions: vec![0.5, -0.125, 0.25],
        rates: vec![1.0, 0.0, -0.5],
        forces: vec![100.0, -2000.0, 50.0],
        flags: 0,
    }
}

fn sample_measurement() -> Measurement {
    Measurement {
        tick_echo: 999,
        answers: 1000,
        time: 3.996,
        displacements: vec![1e-6, -2.5e-5, 0.0],
        torques: vec![-0.75, 0.125, 3.0],
        status: 3,
    }
}

fn encode(f: impl FnOnce(&mut [u8]) -> Result<usize, EncodeError>) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_PACKET];
    let n = f(&mut buf).expect("encodes");
    buf.truncate(n);
    buf
}

/// Rewrites the CRC after a deliberate change, so the change itself is what
/// the decoder sees (the tag, zero without a key, is not renewed).
fn reseal(packet: &mut [u8]) {
    let end = packet.len() - CRC_LEN;
    let crc = crc32(&packet[..end]);
    packet[end..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn crc32_check_value() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(
        crc32(b"The quick brown fox jumps over the lazy dog"),
        0x414F_A339
    );
}

#[test]
fn command_round_trip_and_layout() {
    let c = sample_command();
    let bytes = encode(|b| encode_command(b, &env(), &c));
    assert_eq!(bytes.len(), packet_len(command_payload_len(3, 3)));
    assert_eq!(&bytes[0..4], b"HILC");
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 2);
    assert_eq!(
        u16::from_le_bytes([bytes[6], bytes[7]]),
        MessageType::Command as u16
    );
    let p = decode_packet(&bytes).unwrap();
    assert_eq!(p.header.kind, MessageType::Command);
    assert_eq!(
        p.header.envelope,
        Envelope {
            model_time: c.time,
            ..env()
        }
    );
    let mut d = Command::new(&hip_setup(false));
    decode_command(&p, &mut d).unwrap();
    assert_eq!(d, c);
}

#[test]
fn measurement_round_trip() {
    let m = sample_measurement();
    let bytes = encode(|b| encode_measurement(b, &env(), &m));
    assert_eq!(bytes.len(), packet_len(measurement_payload_len(3, 3)));
    let p = decode_packet(&bytes).unwrap();
    let mut d = Measurement::new(&hip_setup(true));
    decode_measurement(&p, &mut d).unwrap();
    assert_eq!(d, m);
}

#[test]
fn handshake_messages_round_trip() {
    for tf in [false, true] {
        let setup = hip_setup(tf);
        let bytes = encode(|b| encode_hello(b, &env(), &setup));
        assert_eq!(
            decode_hello(&decode_packet(&bytes).unwrap()).unwrap(),
            setup
        );
    }
    let a = Accept {
        cycle: 0.001,
        positions: 3,
        forces: 3,
        torques: 0,
        rig_name: "sim:thr — bench 2",
    };
    let bytes = encode(|b| encode_accept(b, &env(), &a));
    assert_eq!(decode_accept(&decode_packet(&bytes).unwrap()).unwrap(), a);
    let bytes = encode(|b| encode_reject(b, &env(), "no force channel `head_w`"));
    assert_eq!(
        decode_reject(&decode_packet(&bytes).unwrap()).unwrap(),
        "no force channel `head_w`"
    );
    let bytes = encode(|b| encode_stop(b, &env(), StopCode::Dislocation, "head out of the cup"));
    assert_eq!(
        decode_stop(&decode_packet(&bytes).unwrap()).unwrap(),
        (StopCode::Dislocation, "head out of the cup")
    );
    let bytes = encode(|b| encode_heartbeat(b, &env()));
    assert_eq!(bytes.len(), 80);
    decode_heartbeat(&decode_packet(&bytes).unwrap()).unwrap();
}

#[test]
fn the_hello_carries_torque_channels_with_their_units() {
    let bytes = encode(|b| encode_hello(b, &env(), &hip_setup(true)));
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("N·m"), "torque units in the hello");
}

#[test]
fn every_refusal_has_its_kind() {
    let c = sample_command();
    let good = encode(|b| encode_command(b, &env(), &c));

    assert_eq!(
        decode_packet(&good[..79]).unwrap_err(),
        DecodeError::TooShort { len: 79 }
    );
    assert_eq!(
        decode_packet(&[]).unwrap_err(),
        DecodeError::TooShort { len: 0 }
    );

    let mut p = good.clone();
    p[0] = b'X';
    assert_eq!(decode_packet(&p).unwrap_err(), DecodeError::BadMagic);

    let mut p = good.clone();
    p[4] = 1;
    assert_eq!(
        decode_packet(&p).unwrap_err(),
        DecodeError::BadVersion { version: 1 }
    );

    let mut p = good.clone();
    p.pop();
    assert!(matches!(
        decode_packet(&p).unwrap_err(),
        DecodeError::BadLength { declared: 84, .. }
    ));
    let mut p = good.clone();
    p.push(0);
    assert!(matches!(
        decode_packet(&p).unwrap_err(),
        DecodeError::BadLength { .. }
    ));

    let mut p = good.clone();
    p[60] ^= 0x40;
    assert!(matches!(
        decode_packet(&p).unwrap_err(),
        DecodeError::BadCrc { .. }
    ));
    let mut p = good.clone();
    let last = p.len() - 1;
    p[last] ^= 1;
    assert!(matches!(
        decode_packet(&p).unwrap_err(),
        DecodeError::BadCrc { .. }
    ));

    let mut p = good.clone();
    p[6] = 99;
    reseal(&mut p);
    assert_eq!(
        decode_packet(&p).unwrap_err(),
        DecodeError::UnknownType { code: 99 }
    );

    let mut p = good.clone();
    p[24..32].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
    reseal(&mut p);
    assert_eq!(
        decode_packet(&p).unwrap_err(),
        DecodeError::NonFinite {
            field: "model time"
        }
    );

    let packet = decode_packet(&good).unwrap();
    let mut m = Measurement::new(&hip_setup(false));
    assert_eq!(
        decode_measurement(&packet, &mut m).unwrap_err(),
        DecodeError::UnexpectedType {
            expected: MessageType::Measurement,
            found: MessageType::Command
        }
    );

    // a session with other channel counts
    let mut narrow = Command {
        positions: vec![0.0; 2],
        rates: vec![0.0; 2],
        forces: vec![0.0; 3],
        ..sample_command()
    };
    let before = narrow.clone();
    assert_eq!(
        decode_command(&packet, &mut narrow).unwrap_err(),
        DecodeError::WrongCounts {
            expected: 68,
            found: 84
        }
    );
    assert_eq!(narrow, before, "untouched on error");

    // a non-finite force: refused, and nothing written
    let mut p = good.clone();
    let at = HEADER_LEN + 12 + 8 * 7;
    p[at..at + 8].copy_from_slice(&f64::INFINITY.to_bits().to_le_bytes());
    reseal(&mut p);
    let mut d = Command::new(&hip_setup(false));
    let before = d.clone();
    assert_eq!(
        decode_command(&decode_packet(&p).unwrap(), &mut d).unwrap_err(),
        DecodeError::NonFinite { field: "forces" }
    );
    assert_eq!(d, before);

    // a non-finite displacement
    let mut p = encode(|b| encode_measurement(b, &env(), &sample_measurement()));
    let at = HEADER_LEN + 28;
    p[at..at + 8].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
    reseal(&mut p);
    let mut d = Measurement::new(&hip_setup(false));
    assert_eq!(
        decode_measurement(&decode_packet(&p).unwrap(), &mut d).unwrap_err(),
        DecodeError::NonFinite {
            field: "displacements"
        }
    );
}

#[test]
fn malformed_handshake_payloads_are_refused() {
    // a stop code this version does not know
    let mut p = encode(|b| encode_stop(b, &env(), StopCode::Completed, "done"));
    p[HEADER_LEN] = 77;
    reseal(&mut p);
    assert_eq!(
        decode_stop(&decode_packet(&p).unwrap()).unwrap_err(),
        DecodeError::BadPayload {
            what: "unknown stop code"
        }
    );

    // a reason that is not UTF-8
    let mut p = encode(|b| encode_reject(b, &env(), "ab"));
    p[HEADER_LEN + 2] = 0xFF;
    reseal(&mut p);
    assert_eq!(
        decode_reject(&decode_packet(&p).unwrap()).unwrap_err(),
        DecodeError::BadText { field: "reason" }
    );

    // a text length running past the payload
    let mut p = encode(|b| encode_reject(b, &env(), "ab"));
    p[HEADER_LEN] = 200;
    reseal(&mut p);
    assert_eq!(
        decode_reject(&decode_packet(&p).unwrap()).unwrap_err(),
        DecodeError::BadPayload { what: "cut short" }
    );

    // torque channels that are not the position channels
    let mut setup = hip_setup(true);
    let mut p = encode(|b| encode_hello(b, &env(), &setup));
    let at = p.len() - CRC_LEN - TAG_LEN - 4; // the last byte of the last torque channel's name
    let pos = p[..at].iter().rposition(|&b| b == b'n').unwrap();
    p[pos] = b'N';
    reseal(&mut p);
    assert!(matches!(
        decode_hello(&decode_packet(&p).unwrap()).unwrap_err(),
        DecodeError::BadPayload { .. }
    ));

    // an empty channel name, a non-positive cycle: refused when encoding
    setup.force[0].name.clear();
    assert!(matches!(
        encode_hello(&mut [0; 2048], &env(), &setup),
        Err(EncodeError::BadValue { .. })
    ));
    let setup = RigSetup {
        cycle: 0.0,
        ..hip_setup(false)
    };
    assert!(matches!(
        encode_hello(&mut [0; 2048], &env(), &setup),
        Err(EncodeError::BadValue { .. })
    ));
}

#[test]
fn encoding_refuses_what_a_receiver_would_refuse() {
    let mut c = sample_command();
    assert_eq!(
        encode_command(&mut [0; 100], &env(), &c),
        Err(EncodeError::BufferTooSmall { needed: 164 })
    );
    c.rates[1] = f64::NAN;
    assert_eq!(
        encode_command(&mut [0; 200], &env(), &c),
        Err(EncodeError::NonFinite { field: "rates" })
    );
    c.rates.pop();
    assert!(matches!(
        encode_command(&mut [0; 200], &env(), &c),
        Err(EncodeError::BadValue { .. })
    ));
    let mut m = sample_measurement();
    m.time = f64::INFINITY;
    assert_eq!(
        encode_measurement(&mut [0; 200], &env(), &m),
        Err(EncodeError::NonFinite { field: "rig time" })
    );
    let long = "x".repeat(MAX_TEXT + 1);
    assert!(matches!(
        encode_reject(&mut [0; 2048], &env(), &long),
        Err(EncodeError::BadValue { .. })
    ));
}

#[test]
fn error_texts_say_what_was_expected() {
    assert_eq!(
        DecodeError::BadVersion { version: 7 }.to_string(),
        "unsupported protocol version: expected 2, found 7"
    );
    assert_eq!(
        DecodeError::WrongCounts {
            expected: 68,
            found: 84
        }
        .to_string(),
        "payload does not match the session's channel counts: expected 68 bytes, found 84"
    );
    assert_eq!(
        DecodeError::TooShort { len: 3 }.to_string(),
        "packet too short: expected at least 80 bytes, found 3"
    );
}

// ------------------------------------------------------------- the document

/// The key of the example in `docs/protocol.md`: these 32 ASCII bytes.
const EXAMPLE_KEY: &[u8; 32] = b"hilc example key, 32 bytes long!";

/// The example of `docs/protocol.md`: the command of [`sample_command`] in a
/// session of three position and three force channels, tagged under
/// [`EXAMPLE_KEY`].
fn example_packet() -> Vec<u8> {
    let env = Envelope {
        session: 0x1122_3344_5566_7788,
        sequence: 1001,
        model_time: 0.0,
        timestamp_ns: 4_000_123_456,
    };
    let mut p = encode(|b| encode_command(b, &env, &sample_command()));
    sign(&mut p, &Key::new(EXAMPLE_KEY).unwrap());
    p
}

fn hex_dump(bytes: &[u8]) -> String {
    let mut out = String::new();
    for (row, chunk) in bytes.chunks(16).enumerate() {
        out.push_str(&format!("{:04x} ", row * 16));
        for b in chunk {
            out.push_str(&format!(" {b:02x}"));
        }
        out.push('\n');
    }
    out
}

#[test]
fn the_documented_example_is_what_the_code_sends() {
    let doc_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/protocol.md");
    let doc = std::fs::read_to_string(doc_path).expect("docs/protocol.md");
    let begin = "<!-- example-command-begin -->";
    let end = "<!-- example-command-end -->";
    let (Some(a), Some(b)) = (doc.find(begin), doc.find(end)) else {
        panic!("docs/protocol.md lacks the example markers");
    };
    let block = &doc[a + begin.len()..b];
    let mut documented = Vec::new();
    for line in block.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with("```") {
            continue;
        }
        // `0010  bytes…`: the offset, then hex bytes
        let mut words = line.split_whitespace();
        let offset = usize::from_str_radix(words.next().unwrap(), 16).expect("an offset");
        assert_eq!(offset, documented.len(), "offset column of `{line}`");
        for w in words {
            documented.push(u8::from_str_radix(w, 16).expect("a hex byte"));
        }
    }
    let actual = example_packet();
    assert!(
        documented == actual,
        "docs/protocol.md's example differs from the encoding; the encoding is\n{}",
        hex_dump(&actual)
    );
    let p = decode_packet(&documented).unwrap();
    let mut c = Command::new(&hip_setup(false));
    decode_command(&p, &mut c).unwrap();
    assert_eq!(c, sample_command());
    assert_eq!(p.header.envelope.sequence, 1001);
    assert!(authentic(&documented, &Key::new(EXAMPLE_KEY).unwrap()));
    // the tag is HMAC-SHA-256 of the header and payload, as an adapter
    // computes it from RFC 2104 alone
    let end = documented.len() - CRC_LEN - TAG_LEN;
    assert_eq!(
        &documented[end..end + TAG_LEN],
        hmac_sha256_by_the_book(EXAMPLE_KEY, &documented[..end])
    );
}

/// HMAC-SHA-256 as RFC 2104 defines it, over SHA-256 alone (independent of
/// the `hmac` crate the code uses): H((K ⊕ opad) ‖ H((K ⊕ ipad) ‖ m)) with
/// K padded to the 64-byte block (hashed first if longer).
fn hmac_sha256_by_the_book(key: &[u8], message: &[u8]) -> [u8; 32] {
    use sha2::{Digest, Sha256};
    let mut k = [0u8; 64];
    if key.len() > 64 {
        k[..32].copy_from_slice(&Sha256::digest(key));
    } else {
        k[..key.len()].copy_from_slice(key);
    }
    let pad = |byte: u8| k.iter().map(|b| b ^ byte).collect::<Vec<u8>>();
    let inner = Sha256::new()
        .chain_update(pad(0x36))
        .chain_update(message)
        .finalize();
    let outer = Sha256::new()
        .chain_update(pad(0x5c))
        .chain_update(inner)
        .finalize();
    outer.into()
}

/// RFC 4231 test case 6 (a key longer than the block): the tag function is
/// HMAC-SHA-256 exactly, so an adapter can check its own against it.
#[test]
fn the_tag_is_hmac_sha256() {
    let key = [0xaau8; 131];
    let data = b"Test Using Larger Than Block-Size Key - Hash Key First";
    let want = "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54";
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
    assert_eq!(hex(&hmac_sha256_by_the_book(&key, data)), want);
    // a packet whose header and payload are `data`'s bytes cannot be
    // built, so the crate's tag is compared with the book's on packets
    let k = Key::new(&key).unwrap();
    for p in [
        encode(|b| encode_command(b, &env(), &sample_command())),
        encode(|b| encode_heartbeat(b, &env())),
        encode(|b| encode_stop(b, &env(), StopCode::Safety, "a reason")),
    ] {
        let mut p = p;
        sign(&mut p, &k);
        let end = p.len() - CRC_LEN - TAG_LEN;
        assert_eq!(
            &p[end..end + TAG_LEN],
            hmac_sha256_by_the_book(&key, &p[..end])
        );
        assert!(decode_packet(&p).is_ok(), "the CRC is renewed");
    }
}

#[test]
fn only_a_tag_under_the_same_key_is_authentic() {
    let key = Key::new(&[7u8; 32]).unwrap();
    let other = Key::new(&[8u8; 32]).unwrap();
    let mut p = encode(|b| encode_command(b, &env(), &sample_command()));
    assert!(!authentic(&p, &key), "a zero tag is no tag");
    sign(&mut p, &key);
    assert!(authentic(&p, &key));
    assert!(!authentic(&p, &other));
    // any change to the header, the payload or the tag, CRC renewed: refused
    for at in 0..p.len() - CRC_LEN {
        let mut q = p.clone();
        q[at] ^= 0x01;
        reseal(&mut q);
        assert!(!authentic(&q, &key), "byte {at} changed, still authentic");
    }
    // a short key is refused, with the way to make a good one
    let e = Key::new(&[1u8; 31]).unwrap_err();
    assert!(
        e.message.contains("31 bytes is too short") && e.message.contains("/dev/urandom"),
        "{e}"
    );
    assert!(Key::new(&[1u8; 32]).is_ok());
    // nothing of the key in its debug form
    assert_eq!(format!("{key:?}"), "Key(32 bytes)");
}

// ------------------------------------------------------------- properties

fn cases() -> u32 {
    std::env::var("HILC_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512)
}

fn finite() -> impl Strategy<Value = f64> {
    any::<f64>().prop_filter("finite", |x| x.is_finite())
}

fn envelope() -> impl Strategy<Value = Envelope> {
    (any::<u64>(), any::<u64>(), finite(), any::<u64>()).prop_map(
        |(session, sequence, model_time, timestamp_ns)| Envelope {
            session,
            sequence,
            model_time,
            timestamp_ns,
        },
    )
}

fn command() -> impl Strategy<Value = Command> {
    (0usize..8, 0usize..8).prop_flat_map(|(n, m)| {
        (
            any::<u64>(),
            finite(),
            prop::collection::vec(finite(), n),
            prop::collection::vec(finite(), n),
            prop::collection::vec(finite(), m),
            any::<u32>(),
        )
            .prop_map(|(tick, time, positions, rates, forces, flags)| Command {
                tick,
                time,
                positions,
                rates,
                forces,
                flags,
            })
    })
}

fn measurement() -> impl Strategy<Value = Measurement> {
    (0usize..8, 0usize..8).prop_flat_map(|(n, m)| {
        (
            (any::<u64>(), any::<u64>()),
            finite(),
            prop::collection::vec(finite(), m),
            prop::collection::vec(finite(), n),
            any::<u32>(),
        )
            .prop_map(
                |((tick_echo, answers), time, displacements, torques, status)| Measurement {
                    tick_echo,
                    answers,
                    time,
                    displacements,
                    torques,
                    status,
                },
            )
    })
}

fn text() -> impl Strategy<Value = String> {
    "[a-zA-Z_0-9·µ°é ]{1,24}"
}

fn setup() -> impl Strategy<Value = RigSetup> {
    (
        finite().prop_filter("positive", |c| *c > 0.0),
        prop::collection::vec((text(), text()), 0..6),
        prop::collection::vec((text(), text()), 0..6),
        any::<bool>(),
    )
        .prop_map(|(cycle, p, f, torque_feedback)| RigSetup {
            cycle,
            position: p.into_iter().map(|(n, u)| Channel::new(n, u)).collect(),
            force: f.into_iter().map(|(n, u)| Channel::new(n, u)).collect(),
            torque_feedback,
        })
}

/// Any valid packet, as bytes.
fn valid_packet() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        (envelope(), command()).prop_map(|(e, c)| encode(|b| encode_command(b, &e, &c))),
        (envelope(), measurement()).prop_map(|(e, m)| encode(|b| encode_measurement(b, &e, &m))),
        (envelope(), setup()).prop_map(|(e, s)| encode(|b| encode_hello(b, &e, &s))),
        (envelope(), text(), 0u16..5).prop_map(|(e, name, k)| {
            encode(|b| {
                encode_accept(
                    b,
                    &e,
                    &Accept {
                        cycle: 0.001,
                        positions: k,
                        forces: k,
                        torques: 0,
                        rig_name: &name,
                    },
                )
            })
        }),
        (envelope(), text()).prop_map(|(e, t)| encode(|b| encode_reject(b, &e, &t))),
        (envelope(), 0u16..6, text()).prop_map(|(e, c, t)| encode(|b| encode_stop(
            b,
            &e,
            StopCode::from_u16(c).unwrap(),
            &t
        ))),
        envelope().prop_map(|e| encode(|b| encode_heartbeat(b, &e))),
    ]
}

/// Runs every decoder that applies; returns whether the whole packet was
/// accepted by the decoder of its type (for channel counts 3/3).
fn decode_everything(bytes: &[u8]) -> bool {
    let Ok(p) = decode_packet(bytes) else {
        return false;
    };
    let setup = hip_setup(true);
    let mut c = Command::new(&setup);
    let mut m = Measurement::new(&setup);
    let results = [
        decode_command(&p, &mut c).is_ok(),
        decode_measurement(&p, &mut m).is_ok(),
        decode_hello(&p).is_ok(),
        decode_accept(&p).is_ok(),
        decode_reject(&p).is_ok(),
        decode_stop(&p).is_ok(),
        decode_heartbeat(&p).is_ok(),
    ];
    results.iter().filter(|&&ok| ok).count() <= 1 && results.iter().any(|&ok| ok)
}

#[derive(Clone, Debug)]
enum Mutation {
    Flip { at: usize, xor: u8 },
    Truncate { len: usize },
    Append { bytes: Vec<u8> },
    Insert { at: usize, byte: u8 },
    Remove { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(at, xor)| Mutation::Flip { at, xor }),
        any::<usize>().prop_map(|len| Mutation::Truncate { len }),
        prop::collection::vec(any::<u8>(), 1..16).prop_map(|bytes| Mutation::Append { bytes }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Insert { at, byte }),
        any::<usize>().prop_map(|at| Mutation::Remove { at }),
    ]
}

fn apply(p: &mut Vec<u8>, m: &Mutation) {
    if p.is_empty() {
        return;
    }
    match m {
        Mutation::Flip { at, xor } => {
            let i = at % p.len();
            p[i] ^= xor;
        }
        Mutation::Truncate { len } => p.truncate(len % p.len()),
        Mutation::Append { bytes } => p.extend_from_slice(bytes),
        Mutation::Insert { at, byte } => p.insert(at % p.len(), *byte),
        Mutation::Remove { at } => {
            p.remove(at % p.len());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode_everything(&bytes);
    }

    #[test]
    fn random_bytes_behind_a_valid_header_never_panic(
        kind in 0u16..10, payload in prop::collection::vec(any::<u8>(), 0..300)
    ) {
        // a correct header, length and CRC around random payload bytes:
        // this reaches every payload decoder
        let mut p = Vec::new();
        p.extend_from_slice(b"HILC");
        p.extend_from_slice(&VERSION.to_le_bytes());
        p.extend_from_slice(&kind.to_le_bytes());
        p.extend_from_slice(&[0u8; 32]);
        p.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        p.extend_from_slice(&payload);
        p.extend_from_slice(&[0; TAG_LEN + CRC_LEN]);
        reseal(&mut p);
        let _ = decode_everything(&p);
    }

    #[test]
    fn every_valid_packet_is_accepted(p in valid_packet()) {
        prop_assert!(decode_packet(&p).is_ok());
    }

    #[test]
    fn mutated_packets_never_panic(p in valid_packet(), ms in prop::collection::vec(mutation(), 1..4)) {
        let mut p = p;
        for m in &ms {
            apply(&mut p, m);
        }
        let _ = decode_everything(&p);
    }

    #[test]
    fn any_one_changed_byte_is_refused(p in valid_packet(), at in any::<usize>(), xor in 1u8..=255) {
        let mut q = p.clone();
        let i = at % q.len();
        q[i] ^= xor;
        prop_assert!(decode_packet(&q).is_err(), "byte {} changed, still accepted", i);
    }

    #[test]
    fn any_truncation_is_refused(p in valid_packet(), len in any::<usize>()) {
        let len = len % p.len();
        prop_assert!(decode_packet(&p[..len]).is_err());
    }

    #[test]
    fn commands_round_trip(e in envelope(), c in command()) {
        let mut buf = [0u8; 1024];
        let n = encode_command(&mut buf, &e, &c).unwrap();
        let p = decode_packet(&buf[..n]).unwrap();
        prop_assert_eq!(p.header.envelope, Envelope { model_time: c.time, ..e });
        let mut d = Command { positions: vec![0.0; c.positions.len()], rates: vec![0.0; c.rates.len()], forces: vec![0.0; c.forces.len()], tick: 0, time: 0.0, flags: 0 };
        decode_command(&p, &mut d).unwrap();
        // bit for bit: -0.0 stays -0.0
        prop_assert_eq!(bits(&d.positions), bits(&c.positions));
        prop_assert_eq!(bits(&d.rates), bits(&c.rates));
        prop_assert_eq!(bits(&d.forces), bits(&c.forces));
        prop_assert_eq!(d.time.to_bits(), c.time.to_bits());
        prop_assert_eq!((d.tick, d.flags), (c.tick, c.flags));
    }

    #[test]
    fn measurements_round_trip(e in envelope(), m in measurement()) {
        let mut buf = [0u8; 1024];
        let n = encode_measurement(&mut buf, &e, &m).unwrap();
        let p = decode_packet(&buf[..n]).unwrap();
        prop_assert_eq!(p.header.envelope, e);
        let mut d = Measurement { displacements: vec![0.0; m.displacements.len()], torques: vec![0.0; m.torques.len()], tick_echo: 0, answers: 0, time: 0.0, status: 0 };
        decode_measurement(&p, &mut d).unwrap();
        prop_assert_eq!(bits(&d.displacements), bits(&m.displacements));
        prop_assert_eq!(bits(&d.torques), bits(&m.torques));
        prop_assert_eq!((d.tick_echo, d.answers, d.time.to_bits(), d.status), (m.tick_echo, m.answers, m.time.to_bits(), m.status));
    }

    #[test]
    fn hellos_round_trip(e in envelope(), s in setup()) {
        let bytes = encode(|b| encode_hello(b, &e, &s));
        let p = decode_packet(&bytes).unwrap();
        prop_assert_eq!(decode_hello(&p).unwrap(), s);
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_crc_matches_the_bitwise_definition() {
    // bit-by-bit CRC-32 as the reference for the library's
    fn bitwise(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut x = 0x1234_5678u32;
    let data: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x as u8
        })
        .collect();
    for len in [0, 1, 2, 7, 64, 1000, 4096] {
        assert_eq!(
            protocol::crc32(&data[..len]),
            bitwise(&data[..len]),
            "length {len}"
        );
    }
}
