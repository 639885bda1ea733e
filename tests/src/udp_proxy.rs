//! A fault-injecting UDP proxy on loopback for the rig protocol's tests,
//! and the little of a packet it needs to know.
//!
//! The packet view (where the type, the tick and the CRC lie, and the
//! CRC-32 itself) is written from docs/protocol.md §2–§3, not from the
//! runtime's codec, so a test that mangles packets does not trust the code
//! it tests.
//!
//! The client talks to [`Proxy::addr`]; the proxy talks to the server from
//! one socket of its own. Each direction hands every packet to its
//! [`Fault`], which returns the packets that go on, each after its delay.

use std::collections::HashSet;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the proxy does with one packet: the packets that go on for it,
/// each after its delay (none: dropped).
pub type Fault = Box<dyn FnMut(Vec<u8>) -> Vec<(Duration, Vec<u8>)> + Send>;

/// The ticks a fault acted on, shared with the test that reads them.
pub type Ticks = Arc<Mutex<HashSet<u64>>>;

/// The message types whose payload starts with a tick (docs/protocol.md
/// §3): `command` (4) and `measurement` (5, the tick it echoes).
const COMMAND: u16 = 4;
const MEASUREMENT: u16 = 5;
/// The header's length: the payload starts here.
const HEADER_LEN: usize = 44;

/// Every packet goes on at once.
pub fn pass() -> Fault {
    Box::new(|p| vec![(Duration::ZERO, p)])
}

/// Every packet goes on twice.
pub fn twice() -> Fault {
    Box::new(|p: Vec<u8>| vec![(Duration::ZERO, p.clone()), (Duration::ZERO, p)])
}

/// The tick of a command, the tick echo of a measurement; `None` for
/// other packets and for anything too short to tell.
pub fn tick_of(p: &[u8]) -> Option<u64> {
    let kind = u16::from_le_bytes([*p.get(6)?, *p.get(7)?]);
    if kind != COMMAND && kind != MEASUREMENT {
        return None;
    }
    Some(u64::from_le_bytes(
        p.get(HEADER_LEN..HEADER_LEN + 8)?.try_into().ok()?,
    ))
}

/// The IEEE 802.3 CRC-32 (reflected 0xEDB88320, initial and final XOR
/// 0xFFFFFFFF), bit by bit.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Writes a new CRC over a changed packet, so that it is refused for what
/// was changed and not for its CRC. A packet shorter than a CRC is left
/// as it is.
pub fn reseal(p: &mut [u8]) {
    let Some(end) = p.len().checked_sub(4) else {
        return;
    };
    let crc = crc32(&p[..end]);
    p[end..].copy_from_slice(&crc.to_le_bytes());
}

/// A copy of the ticks a fault recorded.
pub fn taken(t: &Ticks) -> HashSet<u64> {
    t.lock().unwrap().clone()
}

/// Applies `change` to the packets of the ticks `pick` selects (a `false`
/// from it drops the packet) and records those ticks in `hit`.
pub fn on_ticks(
    hit: Ticks,
    mut pick: impl FnMut(u64) -> bool + Send + 'static,
    mut change: impl FnMut(&mut Vec<u8>) -> bool + Send + 'static,
) -> Fault {
    Box::new(move |mut p| match tick_of(&p) {
        Some(t) if pick(t) => {
            hit.lock().unwrap().insert(t);
            if change(&mut p) {
                vec![(Duration::ZERO, p)]
            } else {
                vec![]
            }
        }
        _ => vec![(Duration::ZERO, p)],
    })
}

/// Drops the packets of the ticks `pick` selects and records the ticks.
pub fn lose(hit: Ticks, pick: impl FnMut(u64) -> bool + Send + 'static) -> Fault {
    on_ticks(hit, pick, |_| false)
}

/// Holds the packet of a tick `pick` selects and sends it right after the
/// next packet; records the held ticks.
pub fn reorder(held_ticks: Ticks, pick: fn(u64) -> bool) -> Fault {
    let mut held: Option<Vec<u8>> = None;
    Box::new(move |p| match tick_of(&p) {
        Some(t) if pick(t) && held.is_none() => {
            held_ticks.lock().unwrap().insert(t);
            held = Some(p);
            vec![]
        }
        _ => {
            let mut out = vec![(Duration::ZERO, p)];
            out.extend(held.take().map(|h| (Duration::ZERO, h)));
            out
        }
    })
}

/// A UDP proxy on loopback between a client and `server`.
pub struct Proxy {
    /// Where the client sends.
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Proxy {
    /// Forwards what the client sends to `server` through `to_server`, and
    /// what the server answers to the client through `to_client`.
    pub fn start(server: SocketAddr, to_server: Fault, to_client: Fault) -> Proxy {
        let front = UdpSocket::bind("127.0.0.1:0").unwrap();
        let back = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = front.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let client: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let (rx, tx, s, cl) = (
            front.try_clone().unwrap(),
            back.try_clone().unwrap(),
            stop.clone(),
            client.clone(),
        );
        let up = std::thread::spawn(move || {
            forward(rx, tx, s, to_server, move |from| {
                *cl.lock().unwrap() = Some(from);
                Some(server)
            })
        });
        let s = stop.clone();
        let down = std::thread::spawn(move || {
            forward(back, front, s, to_client, move |_| *client.lock().unwrap())
        });
        Proxy {
            addr,
            stop,
            threads: vec![up, down],
        }
    }

    /// Stops forwarding and closes both sockets (what is still delayed is
    /// dropped).
    pub fn close(self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads {
            t.join().expect("the proxy does not panic");
        }
    }
}

/// One direction: receives on `rx`, sends what `fault` lets through on
/// `tx` to `dest(sender)`, the delayed packets when they are due.
fn forward(
    rx: UdpSocket,
    tx: UdpSocket,
    stop: Arc<AtomicBool>,
    mut fault: Fault,
    mut dest: impl FnMut(SocketAddr) -> Option<SocketAddr>,
) {
    let mut pending: Vec<(Instant, Vec<u8>, SocketAddr)> = Vec::new();
    let mut buf = vec![0u8; 65_536];
    rx.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        pending.retain(|(due, bytes, to)| {
            let due = *due <= now;
            if due {
                let _ = tx.send_to(bytes, to);
            }
            !due
        });
        let Ok((len, from)) = rx.recv_from(&mut buf) else {
            continue;
        };
        let Some(to) = dest(from) else { continue };
        for (delay, packet) in fault(buf[..len].to_vec()) {
            if delay.is_zero() {
                let _ = tx.send_to(&packet, to);
            } else {
                pending.push((Instant::now() + delay, packet, to));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_check_value() {
        // docs/protocol.md §2: the CRC of `123456789` is 0xCBF43926.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn the_tick_of_commands_and_measurements_only() {
        let mut p = vec![0u8; 80 + 8];
        p[44..52].copy_from_slice(&1234u64.to_le_bytes());
        for (kind, tick) in [(4u16, Some(1234)), (5, Some(1234)), (1, None), (7, None)] {
            p[6..8].copy_from_slice(&kind.to_le_bytes());
            assert_eq!(tick_of(&p), tick, "type {kind}");
        }
        assert_eq!(tick_of(&p[..50]), None, "too short for a tick");
        assert_eq!(tick_of(&[]), None);
    }

    #[test]
    fn reseal_writes_the_crc_of_what_precedes_it() {
        let mut p: Vec<u8> = (0..40u8).collect();
        reseal(&mut p);
        assert_eq!(p[36..], crc32(&(0..36u8).collect::<Vec<_>>()).to_le_bytes());
        let mut short = vec![1u8, 2, 3];
        reseal(&mut short);
        assert_eq!(short, [1, 2, 3]);
    }
}
