//! Pacing a real-time run's cycles: the deadline of each cycle on a
//! [`Clock`], a sleep, a spin, and the warm-up shortly before the deadline.
//! The clock is injectable so that pacing can be tested in virtual time
//! ([`VirtualClock`]); no clock allocates, locks or prints.

use super::{Coupling, rig_flags};
use crate::realtime::SHORT_SPIN;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The clock a coupling paces its cycles and times its round trips by.
/// Called in the real-time step: an implementation allocates, locks and
/// prints nothing.
pub trait Clock: Send {
    /// The time now.
    fn now(&self) -> Instant;
    /// Lets the core go for `d` (at least; the caller spins the rest).
    fn sleep(&self, d: Duration);
    /// Returns once [`Self::now`] has reached `deadline`, without letting
    /// the core go.
    fn spin_until(&self, deadline: Instant);
}

/// The operating system's monotonic clock: [`Instant::now`], a sleep of
/// the thread, a spin loop — what a run on a robot paces by.
#[derive(Copy, Clone, Debug, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now(&self) -> Instant {
        Instant::now()
    }

    fn sleep(&self, d: Duration) {
        std::thread::sleep(d);
    }

    fn spin_until(&self, deadline: Instant) {
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
    }
}

/// Virtual time: it stands still but for a sleep, a spin or
/// [`VirtualClock::advance`], which move it on at once. Clones share one
/// time, so a test keeps a handle on the clock it gives a coupling.
#[derive(Clone, Debug)]
pub struct VirtualClock {
    origin: Instant,
    elapsed_ns: Arc<AtomicU64>,
}

impl Default for VirtualClock {
    fn default() -> VirtualClock {
        VirtualClock::new()
    }
}

impl VirtualClock {
    /// A clock at its origin.
    pub fn new() -> VirtualClock {
        VirtualClock {
            origin: Instant::now(),
            elapsed_ns: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Moves the time on by `d` (work that takes `d`).
    pub fn advance(&self, d: Duration) {
        self.elapsed_ns.fetch_add(nanos(d), Ordering::Relaxed);
    }

    /// The time since the clock's origin.
    pub fn elapsed(&self) -> Duration {
        Duration::from_nanos(self.elapsed_ns.load(Ordering::Relaxed))
    }
}

/// `d` in whole nanoseconds (saturating: some 584 years).
fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

impl Clock for VirtualClock {
    fn now(&self) -> Instant {
        self.origin + self.elapsed()
    }

    fn sleep(&self, d: Duration) {
        self.advance(d);
    }

    fn spin_until(&self, deadline: Instant) {
        let target = nanos(deadline.saturating_duration_since(self.origin));
        self.elapsed_ns.fetch_max(target, Ordering::Relaxed);
    }
}

impl Coupling {
    /// Paces the cycles by `clock` from here on (the monotonic clock unless
    /// set). Before the first cycle: the clock's time starts it.
    pub fn set_clock(&mut self, clock: Box<dyn Clock>) {
        self.clock = clock;
        self.epoch = None;
    }

    /// Waits for the next cycle's deadline when pacing against a clock (a
    /// no-op otherwise). [`Coupling::exchange`] does not wait: the run loop
    /// calls this first, so that its step time is compute time only.
    pub fn wait_for_cycle(&mut self) {
        self.wait_for_cycle_then(|| {});
    }

    /// How long before each cycle's deadline [`Self::wait_for_cycle`]
    /// stops sleeping and spins (from [`crate::realtime::RealTime::spin`];
    /// [`SHORT_SPIN`] unless set).
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin.max(SHORT_SPIN);
    }

    /// The spin [`Self::set_spin`] set.
    pub fn spin(&self) -> Duration {
        self.spin
    }

    /// [`Self::wait_for_cycle`], calling `prepare` once shortly before the
    /// cycle is due — [`SHORT_SPIN`] (150 µs) before it, after the sleep
    /// and the spin that follows it ([`Self::set_spin`]), or at once when
    /// the cycle is already due: the moment to warm what
    /// the cycle will touch (the run loops evaluate the model once at the
    /// last step's inputs and warm the recording's ring,
    /// [`crate::record::RecordSink::prepare`]), so that the caches the
    /// sleep let go cold are warm when the step starts. Not called for a
    /// run not paced in real time.
    pub fn wait_for_cycle_then(&mut self, prepare: impl FnOnce()) {
        if !self.b.real_time {
            return;
        }
        let period = Duration::from_secs_f64(self.b.setup.cycle);
        let Some(epoch) = self.epoch else {
            // The first cycle starts the clock.
            self.epoch = Some(self.clock.now());
            self.cycles_since_epoch = 1;
            return;
        };
        let deadline = epoch + period.mul_f64(self.cycles_since_epoch as f64);
        self.cycles_since_epoch += 1;
        let now = self.clock.now();
        if now > deadline {
            prepare();
            // The last cycle's work ran past this cycle's deadline: counted
            // with how late; more than a cycle late, the clock starts anew
            // (no burst of cycles to catch up).
            let late = (now - deadline).as_secs_f64();
            self.stats.deadline_misses += 1;
            self.stats.max_lateness = self.stats.max_lateness.max(late);
            self.pending_flags |= rig_flags::DEADLINE_MISS;
            if now > deadline + period {
                self.epoch = Some(now);
                self.cycles_since_epoch = 1;
            }
            return;
        }
        // Sleep until `spin` before the deadline (not for less than 50 µs:
        // a sleep that short costs more than it gives), spin to the
        // warm-up, warm up, spin to the deadline.
        if deadline > now + self.spin + Duration::from_micros(50) {
            self.clock.sleep(deadline - now - self.spin);
        }
        self.clock
            .spin_until(deadline.checked_sub(SHORT_SPIN).unwrap_or(now));
        prepare();
        self.clock.spin_until(deadline);
    }
}
