//! The operating-system side of a real-time loop: the thread that runs a
//! paced loop locks the process's memory (no page of it swapped out or
//! reclaimed, so no page fault inside a step) and
//! runs under `SCHED_FIFO`, so that no ordinary thread — the recording's
//! writer, a progress printer, another process — can take its CPU while a
//! cycle is due; the writer, for its part, runs as an ordinary thread at
//! a lower priority ([`background`]).
//!
//! Both settings need privileges (`CAP_IPC_LOCK` or a large enough
//! `RLIMIT_MEMLOCK`, `CAP_SYS_NICE` or an `rtprio` limit). Without them the
//! loop runs as an ordinary thread and [`RealTime::problems`] says what was
//! refused, for the run to report. On systems other than Linux nothing
//! changes.

/// The priority a loop asks for by default: above the kernel's threaded
/// interrupts of ordinary devices (50) and below the watchdogs (99).
pub const DEFAULT_PRIORITY: u8 = 80;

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
    #[cfg(target_os = "linux")]
    previous: Option<(libc::c_int, libc::sched_param)>,
}

/// Stack the loop may use, touched once after locking so that its pages
/// are resident before the first step.
#[cfg(target_os = "linux")]
const STACK_PREFAULT: usize = 256 * 1024;

impl RealTime {
    /// Locks memory and, if `priority` is not 0, puts the calling thread
    /// under `SCHED_FIFO` at `priority` (1–99). Never fails: what the system
    /// refused is in [`RealTime::problems`].
    pub fn enter(priority: u8) -> RealTime {
        let mut rt = RealTime {
            priority: None,
            memory_locked: false,
            problems: Vec::new(),
            #[cfg(target_os = "linux")]
            previous: None,
        };
        #[cfg(target_os = "linux")]
        rt.enter_linux(priority);
        #[cfg(not(target_os = "linux"))]
        {
            let _ = priority;
            rt.problems.push("real-time scheduling and memory locking are implemented for Linux only".into());
        }
        rt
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

    /// One line for a report: what is in effect.
    pub fn describe(&self) -> String {
        let scheduling = match self.priority {
            Some(p) => format!("SCHED_FIFO priority {p}"),
            None => "ordinary scheduling".to_string(),
        };
        let memory = if self.memory_locked { "memory locked" } else { "memory not locked" };
        format!("{scheduling}, {memory}")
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
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) } == 0 {
            self.memory_locked = true;
            prefault_stack();
        } else {
            let e = std::io::Error::last_os_error();
            self.problems.push(format!(
                "memory not locked: mlockall failed ({e}); a step may wait for a page fault (needs CAP_IPC_LOCK or `ulimit -l unlimited`)"
            ));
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
        let wanted = libc::sched_param { sched_priority: libc::c_int::from(priority) };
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

    /// Whatever the system grants, the report agrees with it and dropping
    /// the guard gives the thread its previous scheduling back.
    #[test]
    fn entering_and_leaving_restores_the_scheduling() {
        #[cfg(target_os = "linux")]
        let before = unsafe { libc::sched_getscheduler(0) };
        {
            let rt = RealTime::enter(DEFAULT_PRIORITY);
            match rt.priority() {
                Some(p) => {
                    assert_eq!(p, DEFAULT_PRIORITY);
                    #[cfg(target_os = "linux")]
                    assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_FIFO);
                    assert!(rt.describe().contains("SCHED_FIFO priority 80"));
                }
                None => assert!(rt.problems().iter().any(|p| p.contains("SCHED_FIFO") || p.contains("Linux"))),
            }
            assert_eq!(rt.memory_locked(), !rt.problems().iter().any(|p| p.contains("memory not locked") || p.contains("Linux")));
        }
        #[cfg(target_os = "linux")]
        assert_eq!(unsafe { libc::sched_getscheduler(0) }, before);
    }

    /// A thread started by a real-time one inherits `SCHED_FIFO`;
    /// [`background`] makes it ordinary again.
    #[cfg(target_os = "linux")]
    #[test]
    fn background_drops_an_inherited_priority() {
        let rt = RealTime::enter(DEFAULT_PRIORITY);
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

    #[test]
    fn priority_zero_leaves_the_scheduling_alone() {
        let rt = RealTime::enter(0);
        assert_eq!(rt.priority(), None);
        assert!(!rt.problems().iter().any(|p| p.contains("SCHED_FIFO")));
    }
}
