//! The non-real-time side of a run: a tokio current-thread runtime on the calling thread
//! serves SIGINT, SIGTERM and SIGHUP (each → the stop flag: the loop ends at its next period
//! and the run writes its summary), logs a status line every second, and tells the supervisor
//! hook ([`Notifier`]): ready once the loop has stepped, the status line, a watchdog ping only
//! when the loop made progress since the last one ([`WatchdogPing`]), stopping. The loop itself
//! runs on its own thread and never awaits; this side only reads [`Live`]'s relaxed atomics.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::notify::Notifier;
use super::{Live, Summary};
use crate::{Error, Result};

/// Status lines (log and `STATUS=`) this often.
pub const STATUS_EVERY: Duration = Duration::from_secs(1);

/// Decides the watchdog pings: one is due only when the loop's step count advanced since the
/// last ping, so a stalled loop (waiting for a controller that fell silent, stuck in a system
/// call) stops the pings and the supervisor's watchdog fires.
#[derive(Debug, Clone, Copy, Default)]
pub struct WatchdogPing {
    pinged_at_steps: u64,
}

impl WatchdogPing {
    /// `steps`: the loop's step count now. `true`: send a ping.
    pub fn ping_due(&mut self, steps: u64) -> bool {
        if steps > self.pinged_at_steps {
            self.pinged_at_steps = steps;
            true
        } else {
            false
        }
    }
}

/// A periodic deadline on the monotonic clock that does not pile up missed ticks.
#[derive(Debug, Clone, Copy)]
struct Every {
    period: Duration,
    next: Instant,
}

impl Every {
    fn new(period: Duration, now: Instant) -> Every {
        Every {
            period,
            next: now + period,
        }
    }

    fn due(&mut self, now: Instant) -> bool {
        if now < self.next {
            return false;
        }
        self.next += self.period;
        if self.next <= now {
            self.next = now + self.period;
        }
        true
    }
}

/// The status line: steps, simulated time, overruns, p99 wake-up latency, frames, trips.
pub fn status_line(live: &Live, rate_hz: f64) -> String {
    let steps = live.steps.load(Ordering::Relaxed);
    let p99_ns = live.latency_p99_ns.load(Ordering::Relaxed);
    // Beyond the histogram's range the p99 is the maximum: said as a bound, not a figure.
    let p99 = if p99_ns > live.latency.range_ns() {
        format!("> {:.1} µs", live.latency.range_ns() as f64 / 1e3)
    } else {
        format!("{:.1} µs", p99_ns as f64 / 1e3)
    };
    format!(
        "steps {steps} ({:.2} s simulated), overruns {}, latency p99 {p99}, \
         frames in {} out {}, watchdog trips {}",
        steps as f64 / rate_hz,
        live.overruns.load(Ordering::Relaxed),
        live.frames_in.load(Ordering::Relaxed),
        live.frames_out.load(Ordering::Relaxed),
        live.watchdog_trips.load(Ordering::Relaxed),
    )
}

/// Runs `loop_fn` on a thread named `amb-hil-rt` and supervises it until it returns.
///
/// The signal handlers are installed before the loop thread starts, so from then on SIGINT,
/// SIGTERM and SIGHUP end the run with a summary instead of killing the process.
pub fn supervise<F>(
    loop_fn: F,
    rate_hz: f64,
    stop: Arc<AtomicBool>,
    live: Arc<Live>,
    notifier: &dyn Notifier,
) -> Result<Summary>
where
    F: FnOnce() -> Result<Summary> + Send + 'static,
{
    use tokio::signal::unix::{signal, SignalKind};
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::Run(format!("cannot start the tokio runtime: {e}")))?;
    let mut signals = Vec::new();
    {
        let _in_runtime = rt.enter();
        for (kind, name) in [
            (SignalKind::interrupt(), "SIGINT"),
            (SignalKind::terminate(), "SIGTERM"),
            (SignalKind::hangup(), "SIGHUP"),
        ] {
            match signal(kind) {
                Ok(s) => signals.push((s, name)),
                Err(e) => tracing::warn!("cannot handle {name}: {e}"),
            }
        }
    }
    let live_loop = live.clone();
    let handle = std::thread::Builder::new()
        .name("amb-hil-rt".into())
        .spawn(move || {
            let r = loop_fn();
            live_loop.done.store(true, Ordering::Release);
            r
        })
        .map_err(|e| Error::Run(format!("cannot start the loop thread: {e}")))?;
    rt.block_on(async {
        for (mut s, name) in signals {
            let stop = stop.clone();
            tokio::spawn(async move {
                while s.recv().await.is_some() {
                    tracing::info!("{name} received: stopping");
                    stop.store(true, Ordering::Relaxed);
                }
            });
        }
        let watchdog = notifier.watchdog_interval();
        let tick = watchdog
            .map_or(Duration::from_millis(50), |w| w / 4)
            .clamp(Duration::from_millis(1), Duration::from_millis(50));
        let t0 = Instant::now();
        let mut status = Every::new(STATUS_EVERY, t0);
        let mut ping = watchdog.map(|w| Every::new(w, t0));
        let mut progress = WatchdogPing::default();
        let (mut ready, mut stopping) = (false, false);
        let mut seen = super::Reported::default();
        while !live.done.load(Ordering::Acquire) {
            tokio::time::sleep(tick).await;
            let now = Instant::now();
            // What the loop decided (trips, releases, mismatches) is logged here, never on
            // the loop thread.
            super::report_events(&live, &mut seen, rate_hz);
            let steps = live.steps.load(Ordering::Relaxed);
            if !ready && steps > 0 {
                ready = true;
                notifier.ready();
            }
            if let Some(p) = ping.as_mut() {
                if p.due(now) && progress.ping_due(steps) {
                    notifier.watchdog();
                }
            }
            if status.due(now) {
                live.refresh();
                let line = status_line(&live, rate_hz);
                tracing::info!("{line}");
                notifier.status(&line);
            }
            if !stopping && stop.load(Ordering::Relaxed) {
                stopping = true;
                notifier.stopping();
            }
        }
        if !stopping {
            notifier.stopping();
        }
        super::report_events(&live, &mut seen, rate_hz);
    });
    handle
        .join()
        .map_err(|_| Error::Run("the loop thread panicked".into()))?
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn pings_only_when_the_step_count_advanced() {
        let mut p = WatchdogPing::default();
        assert!(!p.ping_due(0), "no step yet: no ping");
        assert!(p.ping_due(5));
        assert!(!p.ping_due(5), "stalled: no ping");
        assert!(!p.ping_due(5));
        assert!(p.ping_due(6));
    }

    /// A p99 wake-up latency beyond the histogram's 10 ms range is the maximum: the status
    /// line says it is above the range instead of printing it as a measured figure.
    #[test]
    fn the_status_line_says_a_p99_beyond_the_range() {
        let live = Live::default();
        for _ in 0..100 {
            live.latency.record(30_000);
        }
        live.refresh();
        assert!(
            status_line(&live, 1000.0).contains("latency p99 30.0 µs,"),
            "{}",
            status_line(&live, 1000.0)
        );
        for _ in 0..10 {
            live.latency.record(25_000_000);
        }
        live.refresh();
        let line = status_line(&live, 1000.0);
        assert!(line.contains("latency p99 > 10000.0 µs,"), "{line}");
    }

    #[test]
    fn periodic_deadlines_do_not_pile_up() {
        let t0 = Instant::now();
        let s = Duration::from_secs(1);
        let mut e = Every::new(s, t0);
        assert!(!e.due(t0 + Duration::from_millis(999)));
        assert!(e.due(t0 + s));
        assert!(!e.due(t0 + s));
        // Late by 5 periods: one tick, then the next a full period later.
        assert!(e.due(t0 + 7 * s));
        assert!(!e.due(t0 + 7 * s + Duration::from_millis(999)));
        assert!(e.due(t0 + 8 * s));
    }

    /// Records what the supervisor tells it.
    #[derive(Default)]
    struct Record(Mutex<Vec<String>>);
    impl Notifier for Record {
        fn ready(&self) {
            self.0.lock().unwrap().push("ready".into());
        }
        fn status(&self, line: &str) {
            self.0.lock().unwrap().push(format!("status {line}"));
        }
        fn watchdog_interval(&self) -> Option<Duration> {
            Some(Duration::from_millis(20))
        }
        fn watchdog(&self) {
            self.0.lock().unwrap().push("watchdog".into());
        }
        fn stopping(&self) {
            self.0.lock().unwrap().push("stopping".into());
        }
    }

    /// A loop that steps for a while, stalls, and steps again until stopped: ready after the
    /// first step, pings while it advances and none while it stalls, stopping at the end.
    #[test]
    fn the_supervisor_pings_while_the_loop_advances_and_not_while_it_stalls() {
        let stop = Arc::new(AtomicBool::new(false));
        let live = Arc::new(Live::default());
        let (l, st) = (live.clone(), stop.clone());
        let rec = Arc::new(Record::default());
        let r2 = rec.clone();
        let marks = Arc::new(Mutex::new(Vec::new()));
        let m2 = marks.clone();
        let loop_fn = move || {
            let mut k = 0;
            let mut phase = |ms: u64, step: bool| {
                let t = Instant::now();
                while t.elapsed() < Duration::from_millis(ms) {
                    if step {
                        k += 1;
                        l.steps.store(k, Ordering::Relaxed);
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            };
            phase(300, true);
            m2.lock().unwrap().push(r2.0.lock().unwrap().len());
            phase(400, false);
            m2.lock().unwrap().push(r2.0.lock().unwrap().len());
            phase(500, true);
            st.store(true, Ordering::Relaxed);
            Ok(Summary::default())
        };
        supervise(loop_fn, 1000.0, stop, live, rec.as_ref()).unwrap();
        let ev = rec.0.lock().unwrap().clone();
        let m = marks.lock().unwrap().clone();
        assert_eq!(ev[0], "ready");
        assert_eq!(ev.last().unwrap(), "stopping");
        let pings = |r: &[String]| r.iter().filter(|e| *e == "watchdog").count();
        assert!(pings(&ev[..m[0]]) >= 5, "pings while stepping: {ev:?}");
        // One ping may still be in flight right after the stall began (steps made before it).
        assert!(
            pings(&ev[m[0]..m[1]]) <= 1,
            "pings while stalled: {:?}",
            &ev[m[0]..m[1]]
        );
        assert!(pings(&ev[m[1]..]) >= 5, "pings after the stall: {ev:?}");
        assert!(ev.iter().any(|e| e.starts_with("status steps ")), "{ev:?}");
    }
}
