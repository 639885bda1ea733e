//! The real-time paths of the protocol allocate nothing: encoding and
//! decoding commands and measurements, signing and verifying their tags,
//! `UdpRig::exchange` over loopback (fresh, late and lost cycles, with and
//! without a key), `serve` per command (a session of 1000 commands
//! allocates exactly as much as one of 10, with and without a key), and
//! the coupling's cycle with stale answers. A counting global allocator
//! (for this test binary only) watches the calling thread.

use hilc_runtime::rig::coupling::{Coupling, Limits, RigBinding, Sequence};
use hilc_runtime::rig::protocol::{self, Envelope, Key};
use hilc_runtime::rig::udp::{ServeOptions, UdpRig, UdpRigOptions, serve};
use hilc_runtime::rig::{
    Channel, Command, Exchange, Measurement, Rig, RigError, RigSetup, StopCode,
};
use hilc_tests::alloc::allocations_in;
use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Echoes the command; answers `Late` on every 10th tick.
struct Echo;

impl Rig for Echo {
    fn name(&self) -> String {
        "echo".into()
    }
    fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
        Ok(())
    }
    fn exchange(&mut self, c: &Command, m: &mut Measurement) -> Exchange {
        if c.tick % 10 == 9 {
            return Exchange::Late;
        }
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

fn setup() -> RigSetup {
    RigSetup {
        cycle: 0.001,
        position: (0..3)
            .map(|i| Channel::new(format!("q{i}"), "rad"))
            .collect(),
        force: (0..3).map(|i| Channel::new(format!("z{i}"), "m")).collect(),
        torque_feedback: true,
    }
}

/// The counter is shared by every watched thread, so the cases run one
/// after another in one test.
#[test]
fn the_real_time_paths_allocate_nothing() {
    encoding_and_decoding_allocate_nothing();
    exchange_allocates_nothing(None);
    exchange_allocates_nothing(Some(Key::new(&[5; 32]).unwrap()));
    serving_a_command_allocates_nothing(None);
    serving_a_command_allocates_nothing(Some(Key::new(&[6; 40]).unwrap()));
    a_stale_cycle_allocates_nothing();
}

fn encoding_and_decoding_allocate_nothing() {
    let s = setup();
    let mut c = Command::new(&s);
    let mut m = Measurement::new(&s);
    let mut buf = [0u8; 512];
    let key = Key::new(&[3; 32]).unwrap();
    let n = allocations_in(|| {
        for tick in 0..1000u64 {
            c.tick = tick;
            c.positions[0] = tick as f64;
            let env = Envelope {
                session: 1,
                sequence: tick,
                model_time: 0.0,
                timestamp_ns: tick,
            };
            let len = protocol::encode_command(&mut buf, &env, &c).unwrap();
            protocol::sign(&mut buf[..len], &key);
            assert!(protocol::authentic(&buf[..len], &key));
            let p = protocol::decode_packet(&buf[..len]).unwrap();
            protocol::decode_command(&p, &mut c).unwrap();
            let len = protocol::encode_measurement(&mut buf, &env, &m).unwrap();
            let p = protocol::decode_packet(&buf[..len]).unwrap();
            protocol::decode_measurement(&p, &mut m).unwrap();
            // refusals allocate nothing either
            assert!(protocol::decode_packet(&buf[..len - 1]).is_err());
            assert!(protocol::decode_command(&p, &mut c).is_err());
            let _ = protocol::decode_stop(&p);
        }
    });
    assert_eq!(n, 0);
}

fn exchange_allocates_nothing(key: Option<Key>) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    let served_key = key.clone();
    let server = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        let options = ServeOptions {
            max_sessions: Some(1),
            key: served_key,
            ..ServeOptions::default()
        };
        serve(socket, Box::new(Echo), options, &stop)
    });
    let options = UdpRigOptions {
        reply_timeout: Some(Duration::from_millis(2)),
        lost_after: Duration::from_millis(100),
        key,
        ..UdpRigOptions::default()
    };
    let mut rig = UdpRig::new(addr, options);
    rig.connect(&setup()).unwrap();
    let s = setup();
    let mut c = Command::new(&s);
    let mut m = Measurement::new(&s);
    let mut results = [0u32; 3];
    let n = allocations_in(|| {
        for tick in 0..300u64 {
            c.tick = tick;
            c.forces[1] = tick as f64;
            let r = rig.exchange(&c, &mut m);
            results[r as usize] += 1;
        }
    });
    assert_eq!(n, 0, "allocations in 300 exchanges");
    assert!(results[Exchange::Fresh as usize] >= 250, "{results:?}");
    assert!(results[Exchange::Late as usize] >= 30, "{results:?}");
    rig.disconnect(StopCode::Completed);
    server.join().unwrap().unwrap();

    // lost, then lost for good: no allocation either
    let n = allocations_in(|| {
        let mut lost = 0;
        for tick in 300..400u64 {
            c.tick = tick;
            lost += u32::from(rig.exchange(&c, &mut m) == Exchange::Lost);
        }
        assert_eq!(lost, 100);
    });
    assert_eq!(n, 0);
}

/// Allocations of `serve` on its thread for one session of `commands`
/// commands.
fn serve_allocations(commands: u64, key: Option<Key>) -> u64 {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    let served_key = key.clone();
    let server = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        let options = ServeOptions {
            max_sessions: Some(1),
            key: served_key,
            ..ServeOptions::default()
        };
        let rig: Box<dyn Rig> = Box::new(Echo);
        allocations_in(|| {
            serve(socket, rig, options, &stop).unwrap();
        })
    });
    let mut rig = UdpRig::new(
        addr,
        UdpRigOptions {
            reply_timeout: Some(Duration::from_millis(2)),
            key,
            ..UdpRigOptions::default()
        },
    );
    rig.connect(&setup()).unwrap();
    let s = setup();
    let (mut c, mut m) = (Command::new(&s), Measurement::new(&s));
    for tick in 0..commands {
        c.tick = tick;
        rig.exchange(&c, &mut m);
    }
    rig.disconnect(StopCode::Completed);
    server.join().unwrap()
}

fn serving_a_command_allocates_nothing(key: Option<Key>) {
    let short = serve_allocations(10, key.clone());
    let long = serve_allocations(1000, key);
    assert_eq!(short, long, "allocations grow with the commands served");
}

/// Answers the command three cycles back: stale under the default limit.
struct Behind;

impl Rig for Behind {
    fn name(&self) -> String {
        "behind".into()
    }
    fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
        Ok(())
    }
    fn exchange(&mut self, c: &Command, m: &mut Measurement) -> Exchange {
        m.answers = c.tick.saturating_sub(3);
        m.tick_echo = m.answers;
        Exchange::Fresh
    }
    fn disconnect(&mut self, _: StopCode) {}
}

fn a_stale_cycle_allocates_nothing() {
    let limits = Limits {
        late_stop: 10_000,
        ..Limits::default()
    };
    let binding = RigBinding {
        setup: setup(),
        position: vec![0, 1, 2],
        force: vec![0, 1, 2],
        dislocation: None,
        limits,
        sequence: Sequence::immediate(),
        step: 0.001,
        real_time: false,
    };
    let mut c = Coupling::connect(Box::new(Behind), binding, 3, 3).unwrap();
    let n = allocations_in(|| {
        for k in 0..1000 {
            c.exchange(k as f64 * 1e-3, &[0.1; 3], &[0.0; 3], &[10.0; 3])
                .unwrap();
        }
    });
    assert_eq!(n, 0, "allocations in 1000 cycles");
    assert_eq!(c.stats().stale, 997);
}
