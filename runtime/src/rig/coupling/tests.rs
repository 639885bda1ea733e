//! The coupling against a scripted rig.

use super::*;
use crate::rig::{Channel, Exchange, StopCode, command_flags, rig_status};
use std::sync::{Arc, Mutex};

/// What the scripted rig saw and answers.
#[derive(Default)]
struct Log {
    commands: Vec<Command>,
    /// Answers by cycle (default Fresh).
    answers: Vec<(u64, Exchange)>,
    /// Displacement (m) and torque returned, by cycle.
    displacement: Option<Box<dyn Fn(u64) -> f64 + Send>>,
    torque: f64,
    status: u32,
    disconnected: Option<StopCode>,
}

struct Scripted(Arc<Mutex<Log>>);

impl Rig for Scripted {
    fn name(&self) -> String {
        "scripted".into()
    }
    fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
        Ok(())
    }
    fn exchange(&mut self, command: &Command, m: &mut Measurement) -> Exchange {
        let mut log = self.0.lock().unwrap();
        let cycle = log.commands.len() as u64;
        log.commands.push(command.clone());
        let answer = log
            .answers
            .iter()
            .find(|(c, _)| *c == cycle)
            .map_or(Exchange::Fresh, |a| a.1);
        if answer == Exchange::Fresh {
            m.tick_echo = command.tick;
            let d = log.displacement.as_ref().map_or(0.0, |f| f(cycle));
            m.displacements.fill(d);
            m.torques.fill(log.torque);
            m.status = log.status;
        }
        answer
    }
    fn disconnect(&mut self, reason: StopCode) {
        self.0.lock().unwrap().disconnected = Some(reason);
    }
}

/// One rotation position channel (q[0]) and one translation force
/// channel (z[0]), torque feedback, a 1 mm dislocation threshold.
fn coupled(sequence: Sequence, log: &Arc<Mutex<Log>>) -> Coupling {
    let binding = RigBinding {
        setup: RigSetup {
            cycle: 0.004,
            position: vec![Channel::new("flex", "rad")],
            force: vec![Channel::new("z", "m")],
            torque_feedback: true,
        },
        position: vec![0],
        force: vec![0],
        dislocation: Some(1e-3),
        limits: Limits::default(),
        sequence,
        step: 0.001,
        real_time: false,
    };
    Coupling::connect(Box::new(Scripted(Arc::clone(log))), binding, 1, 1).expect("connects")
}

fn sent(log: &Arc<Mutex<Log>>) -> Vec<Command> {
    log.lock().unwrap().commands.clone()
}

#[test]
fn a_cycle_sends_the_last_step_and_feeds_the_measurement_back() {
    let log = Arc::new(Mutex::new(Log {
        torque: -0.4,
        displacement: Some(Box::new(|_| 2e-5)),
        ..Log::default()
    }));
    let mut c = coupled(Sequence::immediate(), &log);
    c.exchange(0.5, &[0.3], &[2.0], &[800.0]).expect("cycle");
    let cmd = &sent(&log)[0];
    assert_eq!(
        (cmd.positions[0], cmd.forces[0], cmd.time, cmd.flags),
        (0.3, 800.0, 0.5, 0)
    );
    // The robot's time runs T/h = 4 times slower.
    assert_eq!(cmd.rates[0], 0.5);
    assert_eq!(c.measured(), [2e-5]);
    assert_eq!(c.applied(), [-0.4]);
    assert_eq!(c.flags(), 0);
}

#[test]
fn a_non_finite_command_is_never_sent_and_too_many_stop_the_run() {
    let log = Arc::new(Mutex::new(Log::default()));
    let mut c = coupled(Sequence::immediate(), &log);
    c.exchange(0.0, &[0.2], &[0.0], &[500.0]).expect("good");
    c.exchange(0.001, &[f64::NAN], &[0.0], &[500.0])
        .expect("held");
    let cmd = sent(&log)[1].clone();
    assert_eq!(
        (cmd.positions[0], cmd.forces[0]),
        (0.2, 500.0),
        "the last good command again"
    );
    assert_ne!(cmd.flags & command_flags::HOLD, 0);
    assert_ne!(c.flags() & rig_flags::NOT_FINITE, 0);
    let mut stop = None;
    for k in 0..20 {
        if let Err(s) = c.exchange(0.002, &[0.2], &[0.0], &[f64::INFINITY]) {
            stop = Some((k, s));
            break;
        }
    }
    let (k, s) = stop.expect("stops");
    assert_eq!(
        k, 9,
        "bad_stop = 10: ten held cycles in a row (one above, nine here), the eleventh stops"
    );
    assert!(matches!(
        s,
        RigStop::Safety {
            what: "non-finite commands",
            ..
        }
    ));
    assert!(sent(&log).iter().all(|c| {
        c.positions
            .iter()
            .chain(&c.rates)
            .chain(&c.forces)
            .all(|v| v.is_finite())
    }));
}

#[test]
fn limits_stop_saturate_and_rate_limit() {
    let log = Arc::new(Mutex::new(Log::default()));
    let mut c = coupled(Sequence::immediate(), &log);
    c.exchange(0.0, &[0.1], &[0.0], &[1000.0]).expect("first");
    // +1000 N in one 4 ms cycle is beyond 60 kN/s: 240 N per cycle.
    c.exchange(0.001, &[0.1], &[0.0], &[2000.0])
        .expect("rate-limited");
    assert_eq!(sent(&log)[1].forces[0], 1240.0);
    assert_ne!(c.flags() & rig_flags::RATE_LIMITED, 0);
    // Saturation at 6 kN (reached by rate-limited steps).
    for k in 0..40 {
        c.exchange(0.002 + f64::from(k) * 1e-3, &[0.1], &[0.0], &[9000.0])
            .expect("saturated");
    }
    assert_eq!(sent(&log).last().unwrap().forces[0], 6000.0);
    assert_ne!(c.flags() & rig_flags::SATURATED, 0);
    // A position beyond its limit stops the run; nothing is sent.
    let before = sent(&log).len();
    let s = c
        .exchange(0.1, &[3.0], &[0.0], &[6000.0])
        .expect_err("stops");
    assert!(
        matches!(
            s,
            RigStop::Safety {
                what: "position limit",
                channel: 0,
                ..
            }
        ),
        "{s}"
    );
    assert_eq!(sent(&log).len(), before);
    let s = c
        .exchange(0.1, &[0.1], &[40.0], &[6000.0])
        .expect_err("stops");
    assert!(
        matches!(
            s,
            RigStop::Safety {
                what: "rate limit",
                ..
            }
        ),
        "{s}"
    );
}

#[test]
fn the_watchdog_holds_then_stops_and_a_lost_rig_ends_the_run() {
    let answers = (1..40).map(|k| (k, Exchange::Late)).collect();
    let log = Arc::new(Mutex::new(Log {
        answers,
        displacement: Some(Box::new(|_| 1e-5)),
        ..Log::default()
    }));
    let mut c = coupled(Sequence::immediate(), &log);
    let mut result = Ok(());
    let mut cycles = 0;
    while result.is_ok() && cycles < 40 {
        result = c.exchange(0.0, &[0.1], &[0.0], &[100.0]);
        cycles += 1;
    }
    assert_eq!(result, Err(RigStop::Watchdog { late: 26 }));
    assert_eq!(cycles, 27, "one good cycle, then 26 late ones");
    let cmds = sent(&log);
    // Late measurements 1–3: the robot is told to hold from the 4th command on.
    assert!(cmds[..4].iter().all(|c| c.flags & command_flags::HOLD == 0));
    assert!(cmds[4..].iter().all(|c| c.flags & command_flags::HOLD != 0));
    assert_eq!(c.measured(), [1e-5], "the last measurement is kept");
    assert_eq!(c.stats().late, 26);
    // The stop sequence still talks to a rig that answers late…
    c.stop(StopCode::Safety, &mut |_, _| {});
    assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Safety));

    // … but not to a lost one.
    let log = Arc::new(Mutex::new(Log {
        answers: vec![(2, Exchange::Lost)],
        ..Log::default()
    }));
    let mut c = coupled(Sequence::default(), &log);
    let s = c
        .start(&[0.2], &[300.0], &mut |_, _| {})
        .expect_err("lost during start-up");
    assert_eq!(s, RigStop::Lost);
    let n = sent(&log).len();
    c.stop(StopCode::RigLost, &mut |_, _| {});
    assert_eq!(sent(&log).len(), n);
    assert_eq!(log.lock().unwrap().disconnected, None);
}

#[test]
fn a_displacement_beyond_the_threshold_is_a_dislocation() {
    let log = Arc::new(Mutex::new(Log {
        displacement: Some(Box::new(|k| 2e-4 * k as f64)),
        ..Log::default()
    }));
    let mut c = coupled(Sequence::immediate(), &log);
    let mut k = 0;
    let stop = loop {
        if let Err(s) = c.exchange(0.0, &[0.1], &[0.0], &[100.0]) {
            break s;
        }
        k += 1;
    };
    assert_eq!(
        k, 6,
        "cycles 0–5 (up to 1.0 mm) pass; 1.2 mm in cycle 6 is the first beyond 1 mm"
    );
    let RigStop::Dislocation {
        displacement,
        threshold,
    } = stop
    else {
        panic!("{stop}")
    };
    assert!((displacement - 1.2e-3).abs() < 1e-15 && threshold == 1e-3);
    assert_eq!(stop.code(), StopCode::Dislocation);
}

#[test]
fn start_up_tares_approaches_loads_and_zeroes_then_stop_holds_and_ramps_down() {
    let log = Arc::new(Mutex::new(Log {
        torque: 0.25,
        displacement: Some(Box::new(|_| 3e-5)),
        status: rig_status::READY | rig_status::SETTLED,
        ..Log::default()
    }));
    let seq = Sequence {
        tare: 5,
        approach: 0.04,
        load: 0.02,
        settle_max: 10,
        hold: 0.008,
        ramp: 0.016,
    };
    let mut c = coupled(seq, &log);
    let mut phases = Vec::new();
    c.start(&[0.6], &[400.0], &mut |_, p| phases.push(p))
        .expect("starts");
    use Phase::*;
    // 5 tare; the approach stretched from 10 cycles to 40 so that its
    // peak rate π/2 · 0.6 rad / 0.16 s stays under 6 rad/s; 5 load;
    // 1 settle (SETTLED at once).
    assert_eq!(phases.len(), 51);
    assert!(phases[..5].iter().all(|p| *p == Tare) && phases[5..45].iter().all(|p| *p == Approach));
    assert!(phases[45..50].iter().all(|p| *p == Load) && phases[50] == Settle);
    let cmds = sent(&log);
    assert!(
        cmds[..5]
            .iter()
            .all(|c| c.positions[0] == 0.0 && c.forces[0] == 0.0)
    );
    assert!(
        cmds[5..45]
            .windows(2)
            .all(|w| w[1].positions[0] > w[0].positions[0]),
        "a monotonic approach"
    );
    assert!(
        cmds[5..45].iter().all(|c| c.rates[0] <= 6.0),
        "within the rate limit"
    );
    assert!(
        cmds[5..45]
            .windows(2)
            .all(|w| (w[1].positions[0] - w[0].positions[0]) <= 6.0 * 0.004)
    );
    assert!((cmds[44].positions[0] - 0.6).abs() < 1e-15 && cmds[44].forces[0] == 0.0);
    assert_eq!(cmds[49].forces[0], 400.0);
    assert!(
        cmds[..51]
            .iter()
            .all(|c| c.flags & command_flags::STARTUP != 0)
    );
    // The tare and the zero: the first run cycle sees τ̄f = 0, z̄ = 0.
    c.exchange(0.0, &[0.6], &[0.0], &[400.0])
        .expect("first cycle");
    assert_eq!(c.applied(), [0.0]);
    assert_eq!(c.measured(), [0.0]);
    let mut phases = Vec::new();
    c.stop(StopCode::Completed, &mut |_, p| phases.push(p));
    assert_eq!(phases, [vec![Hold; 2], vec![RampDown; 4]].concat());
    let cmds = sent(&log);
    let tail = &cmds[cmds.len() - 6..];
    assert!(tail.iter().all(|c| c.flags & command_flags::HOLD != 0));
    assert!(tail[..2].iter().all(|c| c.forces[0] == 400.0));
    assert_eq!(
        tail.iter().skip(2).map(|c| c.forces[0]).collect::<Vec<_>>(),
        [300.0, 200.0, 100.0, 0.0]
    );
    assert!(tail.iter().all(|c| c.positions[0] == 0.6));
    assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Completed));
}

/// A coupling paced in real time by a virtual clock, and a handle on it.
fn paced(log: &Arc<Mutex<Log>>) -> (Coupling, VirtualClock) {
    let mut c = coupled(Sequence::immediate(), log);
    c.b.real_time = true;
    let clock = VirtualClock::new();
    c.set_clock(Box::new(clock.clone()));
    (c, clock)
}

const MS: Duration = Duration::from_millis(1);

#[test]
fn real_time_pacing_keeps_the_cycle_and_counts_a_late_start() {
    let log = Arc::new(Mutex::new(Log::default()));
    let (mut c, clock) = paced(&log);
    let mut starts = Vec::new();
    for _ in 0..5 {
        c.wait_for_cycle();
        starts.push(clock.elapsed());
        c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
    }
    // The first cycle starts the clock; cycles 1..4 start on the 4 ms grid.
    assert_eq!(starts, [0, 4, 8, 12, 16].map(|k| k * MS));
    assert_eq!(c.stats().deadline_misses, 0);
    // A step that overruns its cycle by 9 ms (at 25 ms) makes the next one
    // (due at 20 ms) start 5 ms late, at once.
    clock.advance(9 * MS);
    c.wait_for_cycle();
    assert_eq!(clock.elapsed(), 25 * MS, "a late cycle does not wait");
    let s = c.stats();
    assert_eq!(s.deadline_misses, 1);
    assert!((s.max_lateness - 0.005).abs() < 1e-12, "{s:?}");
    c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
    assert_ne!(
        c.flags() & rig_flags::DEADLINE_MISS,
        0,
        "the late cycle is flagged"
    );
    // More than a cycle late, the clock starts anew from the late cycle:
    // no burst of cycles to catch up (the next is due at 25 + 4 ms).
    c.wait_for_cycle();
    assert_eq!(clock.elapsed(), 29 * MS);
    c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
    assert_eq!(c.flags() & rig_flags::DEADLINE_MISS, 0, "on time again");
    assert_eq!(c.stats().deadline_misses, 1);
}

#[test]
fn a_long_spin_keeps_the_cycle_and_warms_up_shortly_before_each_deadline() {
    let log = Arc::new(Mutex::new(Log::default()));
    let (mut c, clock) = paced(&log);
    let cycle = Duration::from_secs_f64(c.b.setup.cycle);
    assert_eq!(c.spin(), SHORT_SPIN, "short unless set");
    c.set_spin(crate::realtime::long_spin(cycle));
    assert_eq!(c.spin(), cycle * 9 / 10);
    c.wait_for_cycle();
    for k in 1..=5u32 {
        let mut warmed = None;
        c.wait_for_cycle_then(|| warmed = Some(clock.elapsed()));
        // Deadline k is k cycles after the clock started: the warm-up
        // SHORT_SPIN before it, the wait over at it.
        assert_eq!(warmed, Some(cycle * k - SHORT_SPIN), "cycle {k}");
        assert_eq!(clock.elapsed(), cycle * k, "cycle {k}");
        c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("cycle");
    }
    // A cycle already due warms up at once and does not wait.
    clock.advance(cycle + MS);
    let mut warmed = None;
    c.wait_for_cycle_then(|| warmed = Some(clock.elapsed()));
    assert_eq!(warmed, Some(cycle * 6 + MS));
    // A setting shorter than the warm-up's lead is the short spin.
    c.set_spin(Duration::ZERO);
    assert_eq!(c.spin(), SHORT_SPIN);
}

#[test]
fn a_target_beyond_the_limits_is_refused_before_the_robot_moves_and_a_failed_start_holds_where_it_was()
 {
    let log = Arc::new(Mutex::new(Log::default()));
    let mut c = coupled(Sequence::default(), &log);
    let s = c
        .start(&[3.0], &[100.0], &mut |_, _| {})
        .expect_err("beyond max_angle");
    assert!(
        matches!(
            s,
            RigStop::Safety {
                what: "initial position limit",
                ..
            }
        ),
        "{s}"
    );
    assert!(sent(&log).is_empty(), "nothing was sent");
    let s = c
        .start(&[0.5], &[9000.0], &mut |_, _| {})
        .expect_err("beyond max_force");
    assert!(
        matches!(
            s,
            RigStop::Safety {
                what: "initial force limit",
                ..
            }
        ),
        "{s}"
    );
    assert!(sent(&log).is_empty());

    // The rig stops answering during the load: the watchdog stops the
    // start-up, and the stop sequence holds the pose and force the robot
    // was last given — not the home pose — and ramps that force down.
    let answers = (40..200).map(|k| (k, Exchange::Late)).collect();
    let log = Arc::new(Mutex::new(Log {
        answers,
        status: rig_status::READY,
        ..Log::default()
    }));
    let seq = Sequence {
        tare: 5,
        approach: 0.1,
        load: 0.4,
        settle_max: 10,
        hold: 0.008,
        ramp: 0.008,
    };
    let mut c = coupled(seq, &log);
    let s = c
        .start(&[0.5], &[1000.0], &mut |_, _| {})
        .expect_err("late answers");
    assert_eq!(s, RigStop::Watchdog { late: 26 });
    let last = sent(&log).last().unwrap().clone();
    assert_eq!(last.positions[0], 0.5);
    assert!(
        last.forces[0] > 0.0 && last.forces[0] < 1000.0,
        "part-way through the load: {}",
        last.forces[0]
    );
    c.stop(s.code(), &mut |_, _| {});
    let cmds = sent(&log);
    let tail = &cmds[cmds.len() - 4..];
    assert!(
        tail.iter()
            .all(|c| c.positions[0] == 0.5 && c.flags & command_flags::HOLD != 0)
    );
    assert_eq!(
        tail[..2].iter().map(|c| c.forces[0]).collect::<Vec<_>>(),
        [last.forces[0]; 2]
    );
    assert_eq!(tail[3].forces[0], 0.0);
    assert_eq!(log.lock().unwrap().disconnected, Some(StopCode::Safety));
}

#[test]
fn a_fault_of_the_rig_stops_the_run_and_a_hold_keeps_the_pose_the_robot_followed() {
    let log = Arc::new(Mutex::new(Log {
        status: rig_status::READY,
        ..Log::default()
    }));
    let mut c = coupled(Sequence::immediate(), &log);
    c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("ready");
    log.lock().unwrap().status = rig_status::FAULT;
    assert_eq!(
        c.exchange(0.001, &[0.1], &[0.0], &[100.0]),
        Err(RigStop::RigFault)
    );

    // Late answers: from the 4th command on the robot holds 0.1 rad
    // while the model moves on; the stop sequence holds 0.1 rad too.
    let answers = (1..40).map(|k| (k, Exchange::Late)).collect();
    let log = Arc::new(Mutex::new(Log {
        answers,
        ..Log::default()
    }));
    let mut c = coupled(
        Sequence {
            hold: 0.004,
            ramp: 0.004,
            ..Sequence::immediate()
        },
        &log,
    );
    let mut k = 0;
    while c
        .exchange(0.0, &[0.1 + 0.01 * f64::from(k)], &[0.0], &[100.0])
        .is_ok()
    {
        k += 1;
    }
    let cmds = sent(&log);
    assert!(
        cmds[4..]
            .iter()
            .all(|c| c.positions[0] == cmds[3].positions[0]),
        "held"
    );
    c.stop(StopCode::Safety, &mut |_, _| {});
    let cmds = sent(&log);
    assert!(
        cmds[cmds.len() - 2..]
            .iter()
            .all(|c| c.positions[0] == cmds[3].positions[0])
    );
}

#[test]
fn a_non_finite_measurement_is_never_used_nor_zeroed_on() {
    // NaN on the settle cycles: the zero comes from the last finite one.
    let log = Arc::new(Mutex::new(Log {
        displacement: Some(Box::new(|k| if k >= 3 { f64::NAN } else { 2e-5 })),
        ..Log::default()
    }));
    let seq = Sequence {
        tare: 2,
        approach: 0.0,
        load: 0.0,
        settle_max: 3,
        hold: 0.0,
        ramp: 0.0,
    };
    let mut c = coupled(seq, &log);
    c.start(&[0.0], &[0.0], &mut |_, _| {})
        .expect("starts on the last finite measurement");
    c.exchange(0.0, &[0.0], &[0.0], &[0.0])
        .expect("late, not used");
    assert_eq!(
        c.measured(),
        [0.0],
        "z̄ from the last good measurement, less its zero"
    );
    assert_ne!(c.flags() & rig_flags::BAD_MEASUREMENT, 0);
    // A dislocation check cannot be disabled by NaN.
    let log = Arc::new(Mutex::new(Log {
        displacement: Some(Box::new(|_| f64::NAN)),
        ..Log::default()
    }));
    let mut c = coupled(Sequence::immediate(), &log);
    for _ in 0..5 {
        c.exchange(0.0, &[0.0], &[0.0], &[0.0]).expect("late");
        assert!(c.measured().iter().all(|z| z.is_finite()));
    }
}

#[test]
fn a_failed_tare_names_the_channel_and_what_it_read() {
    // every tare answer carries a NaN torque
    let log = Arc::new(Mutex::new(Log {
        torque: f64::NAN,
        ..Log::default()
    }));
    let seq = Sequence {
        tare: 4,
        ..Sequence::immediate()
    };
    let mut c = coupled(seq.clone(), &log);
    let s = c
        .start(&[0.2], &[100.0], &mut |_, _| {})
        .expect_err("no tare");
    assert_eq!(
        s.to_string(),
        "safety stop: start-up failed: the tare took no usable measurement in its 4 cycles (0 late, 0 stale, 4 not finite; the last non-finite one measured the torque about `flex` as NaN)"
    );
    assert_eq!(s.code(), StopCode::Safety);
    // no answer at all: how many were late, no channel to name
    let answers = (0..4).map(|k| (k, Exchange::Late)).collect();
    let log = Arc::new(Mutex::new(Log {
        answers,
        ..Log::default()
    }));
    let mut c = coupled(seq, &log);
    let s = c
        .start(&[0.2], &[100.0], &mut |_, _| {})
        .expect_err("no tare");
    assert_eq!(
        s.to_string(),
        "safety stop: start-up failed: the tare took no usable measurement in its 4 cycles (4 late, 0 stale, 0 not finite)"
    );
}

#[test]
fn a_limited_position_step_is_told_from_a_limited_force() {
    let log = Arc::new(Mutex::new(Log::default()));
    let mut c = coupled(Sequence::immediate(), &log);
    c.exchange(0.0, &[0.1], &[0.0], &[100.0]).expect("first");
    // a step of 0.2 rad in one 4 ms cycle: beyond 6 rad/s · 4 ms
    c.exchange(0.001, &[0.3], &[0.0], &[100.0])
        .expect("limited");
    assert_ne!(c.flags() & rig_flags::POSITION_RATE_LIMITED, 0);
    assert_eq!(
        c.flags() & rig_flags::RATE_LIMITED,
        0,
        "no force was limited"
    );
    assert_eq!(
        c.limited(),
        Limited {
            position: Some(0),
            ..Limited::default()
        }
    );
    // a force step beyond 60 kN/s · 4 ms
    c.exchange(0.002, &[0.3], &[0.0], &[1000.0])
        .expect("limited");
    assert_ne!(c.flags() & rig_flags::RATE_LIMITED, 0);
    assert_eq!(c.limited().force_rate, Some(0));
    // the next cycle within the limits clears them
    let last = sent(&log).last().unwrap().clone();
    c.exchange(0.003, &last.positions, &[0.0], &last.forces)
        .expect("clean");
    assert_eq!(c.limited(), Limited::default());
}

#[test]
fn an_answer_older_than_max_age_is_stale_and_held_as_a_late_one() {
    struct Old(u64);
    impl Rig for Old {
        fn name(&self) -> String {
            "old".into()
        }
        fn connect(&mut self, _: &RigSetup) -> Result<(), RigError> {
            Ok(())
        }
        fn exchange(&mut self, command: &Command, m: &mut Measurement) -> Exchange {
            // answers the command `self.0` cycles back, its value the tick
            m.answers = command.tick.saturating_sub(self.0);
            m.tick_echo = m.answers;
            m.displacements.fill(m.answers as f64 * 1e-6);
            Exchange::Fresh
        }
        fn disconnect(&mut self, _: StopCode) {}
    }
    let binding = |age: u64| {
        let log = Arc::new(Mutex::new(Log::default()));
        let mut b = coupled(Sequence::immediate(), &log).b;
        b.limits.late_stop = 5;
        (Box::new(Old(age)), b)
    };
    // two cycles old: used
    let (rig, b) = binding(2);
    let mut c = Coupling::connect(rig, b, 1, 1).unwrap();
    for k in 0..10 {
        c.exchange(0.0, &[0.1], &[0.0], &[100.0])
            .expect("fresh enough");
        assert_eq!(c.flags() & rig_flags::LATE, 0);
        assert_eq!(c.measured()[0], (k as u64).saturating_sub(2) as f64 * 1e-6);
    }
    assert_eq!(c.stats().stale, 0);
    // three: stale from the 4th cycle on, the last good value held, the
    // robot told to hold, then the watchdog
    let (rig, b) = binding(3);
    let mut c = Coupling::connect(rig, b, 1, 1).unwrap();
    let mut k = 0;
    let stop = loop {
        match c.exchange(0.0, &[0.1], &[0.0], &[100.0]) {
            Ok(()) => {}
            Err(s) => break s,
        }
        if k >= 3 {
            assert_ne!(c.flags() & rig_flags::STALE, 0, "cycle {k}");
            assert_ne!(c.flags() & rig_flags::LATE, 0, "cycle {k}");
            assert_eq!(c.measured()[0], 0.0, "cycle {k}: the answer to tick 0 held");
        }
        k += 1;
    };
    assert_eq!(stop, RigStop::Watchdog { late: 6 });
    let s = c.stats();
    assert_eq!((s.stale, s.late), (6, 0), "{s:?}");
}
