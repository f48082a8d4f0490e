//! Optional real-time set-up of the loop thread: `SCHED_FIFO` priority, `mlockall`, CPU
//! affinity, and (with a priority) a zero `/dev/cpu_dma_latency` request held for the run,
//! which keeps the CPUs out of deep idle states, as `cyclictest` does. Each step that the system refuses (no `CAP_SYS_NICE`, `RLIMIT_MEMLOCK`, no such
//! CPU) is reported once as a warning and the run goes on — or, with `require`, the run is
//! refused with one clear error.

use crate::{Error, Result};

/// What to set up.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtSetup {
    /// `SCHED_FIFO` priority 1 … 99 (None: leave the scheduler alone).
    pub priority: Option<i32>,
    /// Pin the calling thread to this CPU.
    pub cpu: Option<usize>,
    /// Lock current and future memory (`mlockall`); on with a priority.
    pub lock_memory: bool,
    /// Refuse to run when any of it is not permitted.
    pub require: bool,
}

/// What was obtained.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct RtReport {
    /// `SCHED_FIFO` priority in force.
    pub fifo_priority: Option<i32>,
    /// Memory locked.
    pub memory_locked: bool,
    /// CPU pinned to.
    pub cpu: Option<usize>,
    /// `/dev/cpu_dma_latency` held at 0 µs.
    pub dma_latency_zero: bool,
    /// What was refused, in words.
    pub refused: Vec<String>,
}

fn os_err(what: &str) -> String {
    format!("{what}: {}", std::io::Error::last_os_error())
}

/// Holds what must stay open for the run (the `/dev/cpu_dma_latency` request); drop it at the
/// end.
#[derive(Debug, Default)]
pub struct RtGuard {
    _dma_latency: Option<std::fs::File>,
}

/// Applies `s` to the calling thread.
pub fn apply(s: &RtSetup) -> Result<(RtReport, RtGuard)> {
    let mut r = RtReport::default();
    let mut guard = RtGuard::default();
    if let Some(cpu) = s.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against its size below.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if cpu < 8 * std::mem::size_of::<libc::cpu_set_t>() {
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            } else {
                false
            }
        };
        if ok {
            r.cpu = Some(cpu);
        } else {
            r.refused.push(os_err(&format!("CPU affinity {cpu}")));
        }
    }
    if s.lock_memory || s.priority.is_some() {
        // SAFETY: plain system call.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            r.memory_locked = true;
        } else {
            r.refused.push(os_err("mlockall"));
        }
    }
    if let Some(p) = s.priority {
        let param = libc::sched_param {
            sched_priority: p.clamp(1, 99),
        };
        // SAFETY: valid sched_param for the calling thread.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            r.fifo_priority = Some(param.sched_priority);
        } else {
            r.refused.push(format!(
                "SCHED_FIFO priority {}: {}",
                param.sched_priority,
                std::io::Error::from_raw_os_error(rc)
            ));
        }
    }
    if s.priority.is_some() {
        use std::io::Write;
        match std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|()| f))
        {
            Ok(f) => {
                guard._dma_latency = Some(f);
                r.dma_latency_zero = true;
            }
            Err(e) => r.refused.push(format!("/dev/cpu_dma_latency: {e}")),
        }
    }
    if !r.refused.is_empty() {
        let what = r.refused.join("; ");
        if s.require {
            return Err(Error::Run(format!(
                "--require-rt: real-time set-up refused ({what}); run as root or with \
                 CAP_SYS_NICE and a large RLIMIT_MEMLOCK"
            )));
        }
        tracing::warn!("real-time set-up not permitted, running without it: {what}");
    }
    Ok((r, guard))
}
