//! Time for the loop: a [`Clock`] (monotonic ns) and absolute-deadline sleeping. The real
//! clock is `CLOCK_MONOTONIC` with `clock_nanosleep(TIMER_ABSTIME)`; [`ManualClock`] is for
//! tests (sleeping jumps its time to the deadline). Deadlines are integers and advance by whole
//! periods from the previous deadline ([`Deadline`]), never from "now", so the loop does not
//! drift.

use std::sync::atomic::{AtomicU64, Ordering};

/// Monotonic time, ns, and sleeping until an absolute deadline on the same time line.
pub trait Clock: Send + Sync {
    /// Now, ns.
    fn now_ns(&self) -> u64;
    /// Sleeps until `deadline_ns` (returns at once when it is past). Never spins.
    fn sleep_until(&self, deadline_ns: u64);
}

/// `CLOCK_MONOTONIC`.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

fn to_timespec(ns: u64) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

/// `clock_gettime(id)` in ns (vDSO: no system call, no allocation).
pub fn clock_ns(id: libc::clockid_t) -> u64 {
    let mut ts = to_timespec(0);
    // SAFETY: a valid timespec pointer.
    unsafe { libc::clock_gettime(id, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Wall-clock time (`CLOCK_REALTIME`), ns since the Unix epoch (log timestamps).
pub fn realtime_ns() -> u64 {
    clock_ns(libc::CLOCK_REALTIME)
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        clock_ns(libc::CLOCK_MONOTONIC)
    }

    fn sleep_until(&self, deadline_ns: u64) {
        let ts = to_timespec(deadline_ns);
        loop {
            // SAFETY: valid timespec; no remainder is needed with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            // Interrupted by a signal: sleep again to the same absolute deadline.
            if r != libc::EINTR {
                break;
            }
        }
    }
}

/// A clock for tests: time moves only by [`ManualClock::advance`] or by sleeping.
#[derive(Debug, Default)]
pub struct ManualClock {
    now: AtomicU64,
}

impl ManualClock {
    /// At `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        ManualClock {
            now: AtomicU64::new(start_ns),
        }
    }

    /// Moves time forward by `ns`.
    pub fn advance(&self, ns: u64) {
        self.now.fetch_add(ns, Ordering::Relaxed);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::Relaxed)
    }

    fn sleep_until(&self, deadline_ns: u64) {
        self.now.fetch_max(deadline_ns, Ordering::Relaxed);
    }
}

/// What the loop does when a period's work ends after the next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Count it and keep the deadline grid: the next periods start late and catch up.
    Count,
    /// Count it and skip the missed deadlines: the next wake-up is the first deadline still
    /// ahead (the plant then lags wall time by the skipped periods).
    Skip,
    /// Count it; stop the run with an error once this many overruns happened.
    Abort(u64),
}

impl std::str::FromStr for OverrunPolicy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "count" => Ok(OverrunPolicy::Count),
            "skip" => Ok(OverrunPolicy::Skip),
            _ => match s.strip_prefix("abort:").map(str::parse::<u64>) {
                Some(Ok(n)) if n > 0 => Ok(OverrunPolicy::Abort(n)),
                _ => Err(format!(
                    "`{s}` is not an overrun policy (count, skip, abort:N with N > 0)"
                )),
            },
        }
    }
}

/// What [`Deadline::finish_period`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeriodEnd {
    /// The period overran (its work ended after the next deadline).
    pub overrun: bool,
    /// Deadlines skipped by [`OverrunPolicy::Skip`].
    pub skipped: u64,
    /// [`OverrunPolicy::Abort`] reached its limit.
    pub abort: bool,
}

/// The absolute-deadline grid: `next = previous + period`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadline {
    /// The next wake-up, ns on the loop's clock.
    pub next_ns: u64,
    /// The period, ns.
    pub period_ns: u64,
    /// Overruns so far.
    pub overruns: u64,
    /// Deadlines skipped so far.
    pub skipped: u64,
}

impl Deadline {
    /// A grid whose first deadline is `start_ns + period_ns`.
    pub fn new(start_ns: u64, period_ns: u64) -> Self {
        Deadline {
            next_ns: start_ns + period_ns,
            period_ns: period_ns.max(1),
            overruns: 0,
            skipped: 0,
        }
    }

    /// Called when a period's work is done, at `now_ns`, before sleeping to `next_ns`:
    /// detects an overrun and applies the policy. [`Deadline::advance`] moves to the
    /// following deadline after the wake-up.
    pub fn finish_period(&mut self, now_ns: u64, policy: OverrunPolicy) -> PeriodEnd {
        let mut end = PeriodEnd {
            overrun: now_ns > self.next_ns,
            skipped: 0,
            abort: false,
        };
        if !end.overrun {
            return end;
        }
        self.overruns += 1;
        match policy {
            OverrunPolicy::Count => {}
            OverrunPolicy::Skip => {
                let behind = (now_ns - self.next_ns) / self.period_ns + 1;
                self.next_ns += behind * self.period_ns;
                self.skipped += behind;
                end.skipped = behind;
            }
            OverrunPolicy::Abort(n) => end.abort = self.overruns >= n,
        }
        end
    }

    /// After waking at `next_ns`: the following deadline (previous + period).
    pub fn advance(&mut self) {
        self.next_ns += self.period_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_advance_from_the_previous_deadline_not_from_now() {
        let mut d = Deadline::new(1_000, 100);
        assert_eq!(d.next_ns, 1_100);
        // Woke 30 ns late: the grid stays.
        let e = d.finish_period(1_050, OverrunPolicy::Count);
        assert!(!e.overrun);
        d.advance();
        assert_eq!(d.next_ns, 1_200);
    }

    #[test]
    fn overrun_policies() {
        let mut d = Deadline::new(0, 100);
        // Work of period 1 ended at 350: deadlines 100, 200, 300 are past.
        let e = d.finish_period(350, OverrunPolicy::Count);
        assert!(e.overrun && !e.abort && e.skipped == 0);
        assert_eq!(d.next_ns, 100, "count keeps the grid and catches up");
        let mut d = Deadline::new(0, 100);
        let e = d.finish_period(350, OverrunPolicy::Skip);
        assert_eq!((e.skipped, d.next_ns, d.skipped), (3, 400, 3));
        let mut d = Deadline::new(0, 100);
        assert!(!d.finish_period(150, OverrunPolicy::Abort(2)).abort);
        d.advance();
        assert!(!d.finish_period(150, OverrunPolicy::Abort(2)).abort);
        assert!(d.finish_period(250, OverrunPolicy::Abort(2)).abort);
        assert_eq!(d.overruns, 2);
        assert_eq!(
            "abort:5".parse::<OverrunPolicy>(),
            Ok(OverrunPolicy::Abort(5))
        );
        assert!("abort:0".parse::<OverrunPolicy>().is_err());
        assert_eq!("skip".parse::<OverrunPolicy>(), Ok(OverrunPolicy::Skip));
    }

    #[test]
    fn manual_clock_sleeps_by_jumping() {
        let c = ManualClock::new(10);
        c.sleep_until(5);
        assert_eq!(c.now_ns(), 10);
        c.sleep_until(50);
        assert_eq!(c.now_ns(), 50);
        c.advance(7);
        assert_eq!(c.now_ns(), 57);
    }

    #[test]
    fn monotonic_sleep_reaches_the_deadline() {
        let c = MonotonicClock;
        let t0 = c.now_ns();
        c.sleep_until(t0 + 2_000_000);
        assert!(c.now_ns() >= t0 + 2_000_000);
    }
}
