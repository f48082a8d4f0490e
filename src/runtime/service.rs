//! The non-real-time side of a run: a tokio current-thread runtime on the calling thread
//! serves SIGINT/SIGTERM (→ the stop flag), a status line every second through tracing and the
//! supervisor hook ([`Notifier`]); the loop itself runs on its own thread and never awaits.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use super::notify::Notifier;
use super::{Live, Summary};
use crate::{Error, Result};

/// Runs `loop_fn` on a thread named `amb-hil-rt` and supervises it until it returns.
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
    let live_loop = live.clone();
    let handle = std::thread::Builder::new()
        .name("amb-hil-rt".into())
        .spawn(move || {
            let r = loop_fn();
            live_loop.done.store(true, Ordering::Release);
            r
        })
        .map_err(|e| Error::Run(format!("cannot start the loop thread: {e}")))?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::Run(format!("cannot start the tokio runtime: {e}")))?;
    rt.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        for kind in [SignalKind::interrupt(), SignalKind::terminate()] {
            match signal(kind) {
                Ok(mut s) => {
                    let stop = stop.clone();
                    tokio::spawn(async move {
                        while s.recv().await.is_some() {
                            tracing::info!("signal received: stopping");
                            stop.store(true, Ordering::Relaxed);
                        }
                    });
                }
                Err(e) => tracing::warn!("cannot handle signals: {e}"),
            }
        }
        notifier.ready();
        let mut ticks = 0u32;
        let mut seen = super::Reported::default();
        while !live.done.load(Ordering::Acquire) {
            tokio::time::sleep(Duration::from_millis(50)).await;
            ticks += 1;
            // What the loop decided (trips, releases, mismatches) is logged here, never on
            // the loop thread.
            super::report_events(&live, &mut seen, rate_hz);
            if ticks % 20 == 0 {
                live.refresh();
                let steps = live.steps.load(Ordering::Relaxed);
                let line = format!(
                    "steps {steps} ({:.2} s simulated), overruns {}, latency p99 {:.1} µs, \
                     frames in {} out {}, watchdog trips {}",
                    steps as f64 / rate_hz,
                    live.overruns.load(Ordering::Relaxed),
                    live.latency_p99_ns.load(Ordering::Relaxed) as f64 / 1e3,
                    live.frames_in.load(Ordering::Relaxed),
                    live.frames_out.load(Ordering::Relaxed),
                    live.watchdog_trips.load(Ordering::Relaxed),
                );
                tracing::info!("{line}");
                notifier.status(&line);
            }
        }
        super::report_events(&live, &mut seen, rate_hz);
        notifier.stopping();
    });
    handle
        .join()
        .map_err(|_| Error::Run("the loop thread panicked".into()))?
}
