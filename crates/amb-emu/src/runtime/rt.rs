//! Optional real-time set-up of the loop thread: `SCHED_FIFO` priority, `mlockall`, CPU
//! affinity, and (with a priority) a zero `/dev/cpu_dma_latency` request held for the run,
//! which keeps the CPUs out of deep idle states, as `cyclictest` does. The emulator needs no
//! root: `CAP_SYS_NICE` (or an `RLIMIT_RTPRIO` at least the priority) and `CAP_IPC_LOCK` (or an
//! `RLIMIT_MEMLOCK` large enough) are what it asks for. Each step that the system refuses is
//! reported once, in one warning that names the missing capability or limit and its value,
//! and the run goes on — or, with `require`, the run is refused with one clear error.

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

/// Capability numbers of `<linux/capability.h>`.
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// Whether the calling thread has capability `cap` in its effective set (`/proc` — no
/// libcap); None when that cannot be read.
fn has_capability(cap: u32) -> Option<bool> {
    let status = std::fs::read_to_string("/proc/thread-self/status")
        .or_else(|_| std::fs::read_to_string("/proc/self/status"))
        .ok()?;
    let hex = status.lines().find_map(|l| l.strip_prefix("CapEff:"))?;
    let bits = u64::from_str_radix(hex.trim(), 16).ok()?;
    Some(bits >> cap & 1 == 1)
}

/// The soft limit `res` of this process (None: unlimited or unreadable).
fn soft_limit(res: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: valid out-pointer.
    if unsafe { libc::getrlimit(res, &mut r) } != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    Some(r.rlim_cur)
}

/// What to grant so that `SCHED_FIFO` at `priority` is permitted, given whether the thread
/// has `CAP_SYS_NICE` and its `RLIMIT_RTPRIO` (None: unlimited).
pub fn priority_hint(priority: i32, cap_sys_nice: Option<bool>, rtprio: Option<u64>) -> String {
    let limit = rtprio.map_or("unlimited".to_string(), |r| r.to_string());
    match cap_sys_nice {
        Some(true) => format!(
            "CAP_SYS_NICE is there (RLIMIT_RTPRIO {limit}): the kernel refuses real-time \
             scheduling here anyway (a cgroup without an RT budget, RT throttling set to 0?)"
        ),
        _ => format!(
            "missing CAP_SYS_NICE, and RLIMIT_RTPRIO is {limit} < {priority}: grant the \
             capability (AmbientCapabilities=CAP_SYS_NICE in the unit) or raise the limit \
             (LimitRTPRIO={priority}, `ulimit -r {priority}`, limits.conf rtprio)"
        ),
    }
}

/// What to grant so that `mlockall` succeeds, given `CAP_IPC_LOCK` and `RLIMIT_MEMLOCK`, bytes.
pub fn memlock_hint(cap_ipc_lock: Option<bool>, memlock: Option<u64>) -> String {
    let limit = memlock.map_or("unlimited".to_string(), |b| format!("{} KiB", b / 1024));
    match cap_ipc_lock {
        Some(true) => {
            format!("CAP_IPC_LOCK is there (RLIMIT_MEMLOCK {limit}): not enough memory to lock")
        }
        _ => format!(
            "missing CAP_IPC_LOCK, and RLIMIT_MEMLOCK is {limit}, less than the process \
             maps: grant the capability (AmbientCapabilities=CAP_IPC_LOCK) or raise the limit \
             (LimitMEMLOCK=infinity in the unit, `ulimit -l unlimited`, limits.conf memlock)"
        ),
    }
}

/// Holds what must stay open for the run (the `/dev/cpu_dma_latency` request); drop it at the
/// end.
#[derive(Debug, Default)]
pub struct RtGuard {
    _dma_latency: Option<std::fs::File>,
}

/// Keeps the calling thread (and the threads it starts from now on, which inherit its mask)
/// off `cpu`, the loop's: the service side — the writer, the simulated controller, the
/// operator's and the panel's servers — then never preempts the loop on its CPU. Nothing is
/// changed when `cpu` is the only CPU it may run on, or not one of them. True when the mask
/// now leaves `cpu` out.
pub fn avoid_cpu(cpu: usize) -> bool {
    let size = std::mem::size_of::<libc::cpu_set_t>();
    if cpu >= 8 * size {
        return false;
    }
    // SAFETY: cpu_set_t is plain data, `cpu` is within it (checked above), and both calls
    // take the set's own size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut set) != 0 || !libc::CPU_ISSET(cpu, &set) {
            return false;
        }
        libc::CPU_CLR(cpu, &mut set);
        libc::CPU_COUNT(&set) > 0 && libc::sched_setaffinity(0, size, &set) == 0
    }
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
            let e = os_err("mlockall");
            let hint = memlock_hint(
                has_capability(CAP_IPC_LOCK),
                soft_limit(libc::RLIMIT_MEMLOCK),
            );
            r.refused.push(format!("{e} ({hint})"));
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
            let hint = if rc == libc::EPERM {
                priority_hint(
                    param.sched_priority,
                    has_capability(CAP_SYS_NICE),
                    soft_limit(libc::RLIMIT_RTPRIO),
                )
            } else {
                "the kernel refused the parameters".into()
            };
            r.refused.push(format!(
                "SCHED_FIFO priority {}: {} ({hint})",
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
                "--require-rt: real-time set-up refused: {what}"
            )));
        }
        tracing::warn!("real-time set-up not permitted, running without it: {what}");
    }
    Ok((r, guard))
}

#[cfg(test)]
mod tests {

    /// The service side keeps off the loop's CPU: a thread that avoids CPU k is not allowed
    /// on it, and its child threads inherit that (on a machine with one CPU nothing changes).
    #[test]
    fn a_thread_that_avoids_a_cpu_and_its_children_run_elsewhere() {
        let allowed = |set: &libc::cpu_set_t, k: usize| unsafe { libc::CPU_ISSET(k, set) };
        let mask = || unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            set
        };
        std::thread::spawn(move || {
            let before = mask();
            let cpus: Vec<usize> = (0..64).filter(|&k| allowed(&before, k)).collect();
            let last = *cpus.last().unwrap();
            let avoided = avoid_cpu(last);
            assert_eq!(avoided, cpus.len() > 1, "{cpus:?}");
            let after = mask();
            assert_eq!(allowed(&after, last), cpus.len() == 1);
            let child = std::thread::spawn(mask).join().unwrap();
            assert_eq!(
                allowed(&child, last),
                cpus.len() == 1,
                "the child inherits it"
            );
            assert!(!avoid_cpu(4096), "not a CPU");
        })
        .join()
        .unwrap();
    }

    use super::*;

    #[test]
    fn a_refused_priority_names_the_capability_and_the_limit() {
        let h = priority_hint(80, Some(false), Some(0));
        assert!(h.contains("missing CAP_SYS_NICE"), "{h}");
        assert!(h.contains("RLIMIT_RTPRIO is 0 < 80"), "{h}");
        assert!(h.contains("LimitRTPRIO=80"), "{h}");
        assert!(!h.contains("  "), "one line, no wrapped blanks: {h}");
        let h = priority_hint(80, Some(true), None);
        assert!(
            h.contains("CAP_SYS_NICE is there") && h.contains("unlimited"),
            "{h}"
        );
    }

    #[test]
    fn a_refused_memory_lock_names_the_capability_and_the_limit() {
        let h = memlock_hint(Some(false), Some(8 << 20));
        assert!(h.contains("missing CAP_IPC_LOCK"), "{h}");
        assert!(h.contains("RLIMIT_MEMLOCK is 8192 KiB"), "{h}");
        assert!(h.contains("LimitMEMLOCK=infinity"), "{h}");
        assert!(!h.contains("  "), "one line, no wrapped blanks: {h}");
    }

    #[test]
    fn capabilities_read_from_proc() {
        // Whatever this process has, the bits parse.
        assert!(has_capability(CAP_SYS_NICE).is_some());
        assert!(has_capability(CAP_IPC_LOCK).is_some());
    }
}
