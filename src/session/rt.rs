//! The real-time provisions of a live session, each optional: the tick's
//! thread (and the transport's threads on its path, such as the EtherCAT
//! TX/RX loop) at a `SCHED_FIFO` priority and pinned to a CPU, and the
//! process's memory locked (`mlockall`), so that no page fault lands in a
//! tick. Each one the operating system refuses is reported; with
//! `required`, a refusal ends the session before it starts.
//!
//! The tick sleeps to absolute deadlines whatever is asked here
//! ([`crate::device::RealClock`]: `clock_nanosleep` with `TIMER_ABSTIME`).

use std::os::unix::thread::RawPthread;

use crate::error::{Error, Result};

/// What the session asks of the operating system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealTime {
    /// `SCHED_FIFO` at this priority (1–99).
    pub priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub lock_memory: bool,
    /// Pin the tick's threads to this CPU.
    pub cpu: Option<usize>,
    /// A refusal is an error, not a report.
    pub required: bool,
}

impl RealTime {
    /// Whether anything is asked.
    pub fn any(&self) -> bool {
        self.priority.is_some() || self.lock_memory || self.cpu.is_some()
    }

    /// Applies the provisions to the calling thread and `threads`; returns
    /// one line for each provision, applied or refused.
    pub fn apply(&self, threads: &[RawPthread]) -> Result<Vec<String>> {
        // SAFETY: pthread_self has no preconditions.
        let me = unsafe { libc::pthread_self() };
        let all: Vec<RawPthread> = std::iter::once(me).chain(threads.iter().copied()).collect();
        let mut lines = Vec::new();
        let mut outcome =
            |what: String, r: std::result::Result<(), std::io::Error>| -> Result<()> {
                match r {
                    Ok(()) => lines.push(format!("{what}: applied")),
                    Err(e) if self.required => return Err(Error::RealTime { what, source: e }),
                    Err(e) => lines.push(format!("{what}: refused ({e}); going on without it")),
                }
                Ok(())
            };
        if let Some(p) = self.priority {
            let what = format!("SCHED_FIFO priority {p} for {} threads", all.len());
            outcome(what, fifo(&all, p))?;
        }
        if let Some(c) = self.cpu {
            let what = format!("CPU affinity {c} for {} threads", all.len());
            outcome(what, pin(&all, c))?;
        }
        if self.lock_memory {
            // SAFETY: mlockall takes flags only.
            let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
            let r = if r == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            };
            outcome("mlockall".into(), r)?;
        }
        Ok(lines)
    }
}

fn fifo(threads: &[RawPthread], priority: i32) -> std::result::Result<(), std::io::Error> {
    if !(1..=99).contains(&priority) {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    for &t in threads {
        // SAFETY: `t` is a live thread of this process (the caller's, or a
        // transport's that lives as long as its device); `param` is valid.
        let r = unsafe { libc::pthread_setschedparam(t, libc::SCHED_FIFO, &param) };
        if r != 0 {
            return Err(std::io::Error::from_raw_os_error(r));
        }
    }
    Ok(())
}

fn pin(threads: &[RawPthread], cpu: usize) -> std::result::Result<(), std::io::Error> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    // SAFETY: a zeroed cpu_set_t is an empty set; CPU_SET stays within it
    // (checked above); the threads are live, as for `fifo`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        for &t in threads {
            let r = libc::pthread_setaffinity_np(t, std::mem::size_of::<libc::cpu_set_t>(), &set);
            if r != 0 {
                return Err(std::io::Error::from_raw_os_error(r));
            }
        }
    }
    Ok(())
}
