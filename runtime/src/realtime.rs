//! The operating-system side of a real-time loop: the thread that runs a
//! paced loop locks the process's memory (no page of it swapped out or
//! reclaimed, so no page fault inside a step) and
//! runs under `SCHED_FIFO`, so that no ordinary thread — the recording's
//! writer, a progress printer, another process — can take its CPU while a
//! cycle is due; the writer, for its part, runs as an ordinary thread at
//! a lower priority ([`background`]).
//!
//! The loop can also have a CPU to itself ([`CpuSetAside`]): the process's
//! other threads are kept off it, so the writer's bursts never evict the
//! loop's caches.
//!
//! Locking and `SCHED_FIFO` need privileges (`CAP_IPC_LOCK` or a large enough
//! `RLIMIT_MEMLOCK`, `CAP_SYS_NICE` or an `rtprio` limit). Without them the
//! loop runs as an ordinary thread and [`RealTime::problems`] says what was
//! refused, for the run to report. On systems other than Linux nothing
//! changes.

use std::time::Duration;

/// The priority a loop asks for by default: above the kernel's threaded
/// interrupts of ordinary devices (50) and below the watchdogs (99).
pub const DEFAULT_PRIORITY: u8 = 80;

/// How long before each cycle's deadline a paced loop stops sleeping and
/// spins, when it does not have a CPU to itself: time to wake and to warm
/// the caches for the step (the run loops' warm-up runs in it), the CPU
/// left to others for the rest of the cycle.
pub const SHORT_SPIN: Duration = Duration::from_micros(150);

/// How a paced loop waits for its next cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpinMode {
    /// [`SpinMode::Long`] for a loop under `SCHED_FIFO` on a CPU of its
    /// own, [`SpinMode::Short`] otherwise.
    Auto,
    /// Sleep until [`SHORT_SPIN`] before the deadline, then spin.
    Short,
    /// Sleep a tenth of the cycle (at least 100 µs), spin the rest
    /// ([`long_spin`]).
    Long,
}

/// The spin of [`SpinMode::Long`] for a cycle of `cycle`: all of it but a
/// tenth, at least 100 µs, and never less than [`SHORT_SPIN`]. A core
/// that sleeps for most of a cycle comes back cold — on a virtual machine
/// the host runs others on it, on bare metal it may drop into a deep
/// C-state — and the step after it runs slower and misses more deadlines;
/// one that never sleeps, under `SCHED_FIFO`, meets the kernel's RT
/// throttling (by default `kernel.sched_rt_runtime_us` leaves ordinary
/// threads 5 % of each second, so a loop that takes it all is stopped for
/// up to 50 ms). Sleeping a tenth of every cycle keeps under that.
pub fn long_spin(cycle: Duration) -> Duration {
    let sleep = (cycle / 10).max(Duration::from_micros(100));
    cycle.saturating_sub(sleep).max(SHORT_SPIN)
}

/// The real-time settings of the calling thread while it is held; the
/// previous scheduling is restored and the memory unlocked when it is
/// dropped. Enter it on the thread that runs the loop, after the threads
/// that must not inherit `SCHED_FIFO` (the recording's writer) are started.
#[derive(Debug)]
pub struct RealTime {
    /// The priority granted, if `SCHED_FIFO` was.
    priority: Option<u8>,
    memory_locked: bool,
    problems: Vec<String>,
    /// The CPU the thread runs on alone, if it was pinned.
    cpu: Option<usize>,
    #[cfg(target_os = "linux")]
    previous: Option<(libc::c_int, libc::sched_param)>,
    #[cfg(target_os = "linux")]
    previous_affinity: Option<libc::cpu_set_t>,
}

/// Stack the loop may use, touched once after locking so that its pages
/// are resident before the first step.
#[cfg(target_os = "linux")]
const STACK_PREFAULT: usize = 256 * 1024;

impl RealTime {
    /// Locks memory and, if `priority` is not 0, puts the calling thread
    /// under `SCHED_FIFO` at `priority` (1–99); with `cpu` (from
    /// [`CpuSetAside::cpu`]) the thread runs on that CPU only. Never fails:
    /// what the system refused is in [`RealTime::problems`].
    pub fn enter(priority: u8, cpu: Option<usize>) -> RealTime {
        let mut rt = RealTime::ordinary();
        #[cfg(target_os = "linux")]
        {
            rt.enter_linux(priority);
            if let Some(cpu) = cpu {
                match (affinity(), pin(&[cpu])) {
                    (Ok(before), Ok(())) => {
                        rt.previous_affinity = Some(before);
                        rt.cpu = Some(cpu);
                    }
                    (_, Err(e)) | (Err(e), _) => {
                        rt.problems.push(format!("not pinned to CPU {cpu} ({e})"))
                    }
                }
            }
        }
        #[cfg(not(target_os = "linux"))]
        {
            let _ = (priority, cpu);
            rt.problems.push(
                "real-time scheduling and memory locking are implemented for Linux only".into(),
            );
        }
        rt
    }

    /// Nothing changed (yet): what [`RealTime::enter`] starts from.
    fn ordinary() -> RealTime {
        RealTime {
            priority: None,
            memory_locked: false,
            problems: Vec::new(),
            cpu: None,
            #[cfg(target_os = "linux")]
            previous: None,
            #[cfg(target_os = "linux")]
            previous_affinity: None,
        }
    }

    /// The CPU the loop's thread runs on alone, if pinned.
    pub fn cpu(&self) -> Option<usize> {
        self.cpu
    }

    /// The `SCHED_FIFO` priority in effect, if granted.
    pub fn priority(&self) -> Option<u8> {
        self.priority
    }

    /// Whether every current and future page of the process is locked.
    pub fn memory_locked(&self) -> bool {
        self.memory_locked
    }

    /// What the system refused, one sentence each (empty if all was granted).
    pub fn problems(&self) -> &[String] {
        &self.problems
    }

    /// How long before each deadline a loop at `cycle` under these
    /// settings spins, for `mode`: [`SpinMode::Auto`] spins long only for a
    /// loop that has `SCHED_FIFO` and a CPU of its own (the process's other
    /// threads kept off it: the spin takes nothing from them).
    pub fn spin(&self, mode: SpinMode, cycle: Duration) -> Duration {
        let long = match mode {
            SpinMode::Auto => self.priority.is_some() && self.cpu.is_some(),
            SpinMode::Short => false,
            SpinMode::Long => true,
        };
        if long { long_spin(cycle) } else { SHORT_SPIN }
    }

    /// One line for a report: what is in effect.
    pub fn describe(&self) -> String {
        let scheduling = match self.priority {
            Some(p) => format!("SCHED_FIFO priority {p}"),
            None => "ordinary scheduling".to_string(),
        };
        let memory = if self.memory_locked {
            "memory locked"
        } else {
            "memory not locked"
        };
        match self.cpu {
            Some(cpu) => format!(
                "{scheduling}, {memory}, on CPU {cpu} (the process's other threads kept off it)"
            ),
            None => format!("{scheduling}, {memory}"),
        }
    }

    #[cfg(target_os = "linux")]
    fn enter_linux(&mut self, priority: u8) {
        // Pages are locked as they are faulted in (MCL_ONFAULT), not all at
        // once: a process maps far more than it touches (the checker's deep
        // 512 MiB stack, allocator arenas), and populating all of it would
        // take seconds and as many megabytes. What the loop uses is resident
        // already (its buffers are written before the first step) or is the
        // stack, prefaulted below.
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) } == 0
        {
            self.memory_locked = true;
            prefault_stack();
        } else {
            let e = std::io::Error::last_os_error();
            self.problems.push(format!(
                "memory not locked: mlockall failed ({e}); a step may wait for a page fault (needs CAP_IPC_LOCK or `ulimit -l unlimited`)"
            ));
        }
        // The allocator keeps what it has: no memory handed back to the
        // system (trimming the heap, unmapping large blocks) while the loop
        // runs, since each such unmapping interrupts every CPU the process
        // runs on (a TLB shootdown), the loop's in the middle of a step.
        #[cfg(target_env = "gnu")]
        // SAFETY: mallopt takes integers; glibc applies them to all arenas.
        unsafe {
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
            libc::mallopt(libc::M_MMAP_MAX, 0);
        }
        if priority == 0 {
            return;
        }
        let priority = priority.min(99);
        // SAFETY: sched_getscheduler/sched_getparam read the calling
        // thread's settings into `param`, a valid sched_param.
        let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
        let policy = unsafe { libc::sched_getscheduler(0) };
        if policy >= 0 && unsafe { libc::sched_getparam(0, &mut param) } == 0 {
            self.previous = Some((policy, param));
        }
        let wanted = libc::sched_param {
            sched_priority: libc::c_int::from(priority),
        };
        // SAFETY: `wanted` is a valid sched_param for the call; pid 0 is the
        // calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &wanted) } == 0 {
            self.priority = Some(priority);
        } else {
            let e = std::io::Error::last_os_error();
            self.previous = None;
            self.problems.push(format!(
                "no real-time priority: SCHED_FIFO {priority} refused ({e}); other threads may delay a step (needs CAP_SYS_NICE or an `rtprio` limit)"
            ));
        }
    }
}

impl Drop for RealTime {
    fn drop(&mut self) {
        #[cfg(target_os = "linux")]
        {
            if let Some(mask) = self.previous_affinity.take() {
                let _ = set_affinity(&mask);
            }
            if let Some((policy, param)) = self.previous.take() {
                // SAFETY: restores what sched_get* returned for this thread.
                let _ = unsafe { libc::sched_setscheduler(0, policy, &param) };
            }
            if self.memory_locked {
                // SAFETY: takes no arguments.
                let _ = unsafe { libc::munlockall() };
            }
        }
    }
}

/// A CPU set aside for the loop: the thread that took it, and every thread
/// it starts while it is held (the recording's writer, a progress printer),
/// run on the process's other CPUs, so that none of them shares the loop's
/// core and caches; [`RealTime::enter`] with [`CpuSetAside::cpu`] then puts
/// the loop's thread on it. Dropping it gives the thread its CPUs back.
#[derive(Debug)]
pub struct CpuSetAside {
    cpu: usize,
    #[cfg(target_os = "linux")]
    previous: libc::cpu_set_t,
}

impl CpuSetAside {
    /// Sets a CPU aside for the loop, if the calling thread may run on two
    /// or more: `cpu` if given (and allowed), else of the allowed CPUs the
    /// one that has served the fewest device interrupts so far
    /// (`/proc/interrupts`; disk and network completions on the loop's CPU
    /// would interrupt its steps — the recording's own writes among them),
    /// the last on a tie. `None` (nothing changed) otherwise or off Linux.
    pub fn take(cpu: Option<usize>) -> Option<CpuSetAside> {
        #[cfg(target_os = "linux")]
        {
            let before = affinity().ok()?;
            let cpus: Vec<usize> = (0..libc::CPU_SETSIZE as usize)
                // SAFETY: CPU_ISSET reads the set within its size.
                .filter(|&c| unsafe { libc::CPU_ISSET(c, &before) })
                .collect();
            if cpus.len() < 2 {
                return None;
            }
            let chosen = match cpu {
                Some(c) => cpus.contains(&c).then_some(c)?,
                None => {
                    let load = std::fs::read_to_string("/proc/interrupts")
                        .map(|t| device_interrupts(&t))
                        .unwrap_or_default();
                    let of = |c: usize| load.get(c).copied().unwrap_or(0);
                    *cpus.iter().rev().min_by_key(|&&c| of(c))?
                }
            };
            let others: Vec<usize> = cpus.into_iter().filter(|&c| c != chosen).collect();
            pin(&others).ok()?;
            Some(CpuSetAside {
                cpu: chosen,
                previous: before,
            })
        }
        #[cfg(not(target_os = "linux"))]
        {
            let _ = cpu;
            None
        }
    }

    /// The CPU kept for the loop.
    pub fn cpu(&self) -> usize {
        self.cpu
    }
}

impl Drop for CpuSetAside {
    fn drop(&mut self) {
        #[cfg(target_os = "linux")]
        let _ = set_affinity(&self.previous);
    }
}

/// Device interrupts served per CPU, from the text of `/proc/interrupts`:
/// the numbered lines (devices), not the architecture's own (timer,
/// rescheduling, TLB shootdowns), which every CPU takes alike.
#[cfg_attr(not(target_os = "linux"), allow(dead_code))]
fn device_interrupts(text: &str) -> Vec<u64> {
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cpus: Vec<usize> = header
        .split_whitespace()
        .filter_map(|c| c.strip_prefix("CPU")?.parse().ok())
        .collect();
    let mut load = vec![0u64; cpus.iter().max().map_or(0, |m| m + 1)];
    for line in lines {
        let Some((label, rest)) = line.split_once(':') else {
            continue;
        };
        if label.trim().parse::<u32>().is_err() {
            continue;
        }
        for (&cpu, count) in cpus.iter().zip(rest.split_whitespace()) {
            if let Ok(n) = count.parse::<u64>() {
                load[cpu] += n;
            }
        }
    }
    load
}

/// The calling thread's CPU mask.
#[cfg(target_os = "linux")]
fn affinity() -> std::io::Result<libc::cpu_set_t> {
    // SAFETY: an all-zero cpu_set_t is the empty set; the call writes at
    // most its size.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    if unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) } == 0
    {
        Ok(set)
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(target_os = "linux")]
fn set_affinity(set: &libc::cpu_set_t) -> std::io::Result<()> {
    // SAFETY: `set` is a valid cpu_set_t of the size given.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Lets the calling thread run on `cpus` only.
#[cfg(target_os = "linux")]
fn pin(cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: as in `affinity`; CPU_SET writes within the set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    set_affinity(&set)
}

/// Touches `STACK_PREFAULT` bytes of the stack, so that with memory locked
/// they stay resident.
#[cfg(target_os = "linux")]
#[inline(never)]
fn prefault_stack() {
    let mut block = [0u8; STACK_PREFAULT];
    for k in (0..STACK_PREFAULT).step_by(4096) {
        block[k] = 1;
    }
    std::hint::black_box(&block);
}

/// Makes the calling thread an ordinary one at nice 10, whatever it
/// inherited: the recording's writer calls it first, so that its bursts
/// (encoding, compressing a chunk, the write) give way to the loop. On
/// Linux the nice value belongs to the thread (`setpriority(PRIO_PROCESS,
/// 0, …)` from a thread changes that thread only). Failures change nothing.
pub fn background() {
    #[cfg(target_os = "linux")]
    {
        let ordinary = libc::sched_param { sched_priority: 0 };
        // SAFETY: `ordinary` is a valid sched_param; pid 0 is this thread.
        let _ = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &ordinary) };
        // SAFETY: plain integers.
        let _ = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 10) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long spin sleeps a tenth of the cycle, 100 µs at least, and
    /// spins no less than a short one.
    #[test]
    fn a_long_spin_leaves_a_tenth_of_the_cycle_to_sleep() {
        let us = Duration::from_micros;
        assert_eq!(long_spin(us(1000)), us(900));
        assert_eq!(long_spin(us(4000)), us(3600));
        assert_eq!(long_spin(us(8000)), us(7200));
        assert_eq!(long_spin(us(500)), us(400));
        assert_eq!(long_spin(us(200)), SHORT_SPIN);
        assert_eq!(long_spin(us(50)), SHORT_SPIN);
        let granted = |priority: Option<u8>, cpu: Option<usize>| {
            let mut rt = RealTime::ordinary();
            (rt.priority, rt.cpu) = (priority, cpu);
            rt
        };
        let rt = granted(None, Some(0));
        assert_eq!(
            rt.spin(SpinMode::Auto, us(1000)),
            SHORT_SPIN,
            "no SCHED_FIFO: short"
        );
        assert_eq!(rt.spin(SpinMode::Long, us(1000)), us(900));
        let rt = granted(Some(80), None);
        assert_eq!(
            rt.spin(SpinMode::Auto, us(1000)),
            SHORT_SPIN,
            "no CPU of its own: short"
        );
        let rt = granted(Some(80), Some(1));
        assert_eq!(rt.spin(SpinMode::Auto, us(1000)), us(900));
        assert_eq!(rt.spin(SpinMode::Short, us(1000)), SHORT_SPIN);
    }

    /// Whatever the system grants, the report agrees with it and dropping
    /// the guard gives the thread its previous scheduling back.
    #[test]
    fn entering_and_leaving_restores_the_scheduling() {
        #[cfg(target_os = "linux")]
        let before = unsafe { libc::sched_getscheduler(0) };
        {
            let rt = RealTime::enter(DEFAULT_PRIORITY, None);
            match rt.priority() {
                Some(p) => {
                    assert_eq!(p, DEFAULT_PRIORITY);
                    #[cfg(target_os = "linux")]
                    assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_FIFO);
                    assert!(rt.describe().contains("SCHED_FIFO priority 80"));
                }
                None => assert!(
                    rt.problems()
                        .iter()
                        .any(|p| p.contains("SCHED_FIFO") || p.contains("Linux"))
                ),
            }
            assert_eq!(
                rt.memory_locked(),
                !rt.problems()
                    .iter()
                    .any(|p| p.contains("memory not locked") || p.contains("Linux"))
            );
        }
        #[cfg(target_os = "linux")]
        assert_eq!(unsafe { libc::sched_getscheduler(0) }, before);
    }

    /// A thread started by a real-time one inherits `SCHED_FIFO`;
    /// [`background`] makes it ordinary again.
    #[cfg(target_os = "linux")]
    #[test]
    fn background_drops_an_inherited_priority() {
        let rt = RealTime::enter(DEFAULT_PRIORITY, None);
        let granted = rt.priority().is_some();
        let (inherited, after) = std::thread::spawn(|| {
            let inherited = unsafe { libc::sched_getscheduler(0) };
            background();
            (inherited, unsafe { libc::sched_getscheduler(0) })
        })
        .join()
        .unwrap();
        drop(rt);
        if granted {
            assert_eq!(inherited, libc::SCHED_FIFO);
        }
        assert_eq!(after, libc::SCHED_OTHER);
    }

    /// With a CPU set aside, a thread started meanwhile stays off it, the
    /// loop's thread runs on it alone, and both guards give the CPUs back.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_cpu_set_aside_is_the_loops_alone() {
        let on = |set: &libc::cpu_set_t| -> Vec<usize> {
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| unsafe { libc::CPU_ISSET(c, set) })
                .collect()
        };
        let before = on(&affinity().unwrap());
        let Some(aside) = CpuSetAside::take(None) else {
            assert!(before.len() < 2, "{before:?}");
            return;
        };
        let cpu = aside.cpu();
        assert!(before.contains(&cpu));
        let started = std::thread::spawn(move || on(&affinity().unwrap()))
            .join()
            .unwrap();
        assert!(
            !started.contains(&cpu) && !started.is_empty(),
            "{started:?}"
        );
        {
            let rt = RealTime::enter(0, Some(cpu));
            assert_eq!(rt.cpu(), Some(cpu));
            assert_eq!(on(&affinity().unwrap()), [cpu]);
            assert!(rt.describe().contains(&format!("on CPU {cpu}")));
        }
        assert!(!on(&affinity().unwrap()).contains(&cpu));
        drop(aside);
        assert_eq!(on(&affinity().unwrap()), before);
    }

    #[test]
    fn device_interrupts_are_counted_per_cpu() {
        let text = "           CPU0       CPU1       \n\
                     24:          1          0  IO-APIC   5-edge      ACPI:Ged\n\
                     36:          0    1345733  PCI-MSI  1-edge      virtio1-req.0\n\
                     41:      13278          0  PCI-MSI  1-edge      virtio3-rx\n\
                    LOC:   11289273   14221850   Local timer interrupts\n\
                    ERR:          0\n";
        assert_eq!(device_interrupts(text), [13279, 1345733]);
        assert_eq!(device_interrupts(""), Vec::<u64>::new());
    }

    #[test]
    fn priority_zero_leaves_the_scheduling_alone() {
        let rt = RealTime::enter(0, None);
        assert_eq!(rt.priority(), None);
        assert!(!rt.problems().iter().any(|p| p.contains("SCHED_FIFO")));
    }
}
