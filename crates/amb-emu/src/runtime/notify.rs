//! The hook for a service supervisor: the non-real-time side ([`super::service`]) calls a
//! [`Notifier`] when the loop runs, with a status line every second, with a watchdog ping
//! whenever the loop made progress, and when the run stops. [`SdNotifier`] speaks systemd's
//! `sd_notify` protocol through the `sd-notify` crate (READY=1, STATUS=…, WATCHDOG=1,
//! STOPPING=1 to `$NOTIFY_SOCKET`); [`NoNotifier`] tells nobody. Nothing here runs on the loop
//! thread.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use sd_notify::NotifyState;

/// Told about the life of the run (from the non-real-time side only).
pub trait Notifier: Send + Sync {
    /// The loop runs (its first step is done).
    fn ready(&self) {}
    /// One status line (every second).
    fn status(&self, _line: &str) {}
    /// How often the supervisor wants a sign of life (None: no watchdog).
    fn watchdog_interval(&self) -> Option<Duration> {
        None
    }
    /// A sign of life: the loop advanced since the last one.
    fn watchdog(&self) {}
    /// The run is stopping.
    fn stopping(&self) {}
}

/// Tells nobody.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoNotifier;

impl Notifier for NoNotifier {}

/// systemd's notification protocol (`Type=notify`, `WatchdogSec=`): datagrams to the socket
/// named by `$NOTIFY_SOCKET`; without it every call is a no-op. The watchdog interval is half
/// of `$WATCHDOG_USEC` (as `sd_watchdog_enabled(3)` advises), when that is set for this
/// process (`$WATCHDOG_PID` absent or ours).
#[derive(Debug)]
pub struct SdNotifier {
    watchdog_half: Option<Duration>,
    /// A send failed already (said once; later failures are silent).
    failed: AtomicBool,
}

impl SdNotifier {
    /// Reads `$WATCHDOG_USEC` / `$WATCHDOG_PID`; `$NOTIFY_SOCKET` is read at each send.
    pub fn from_env() -> SdNotifier {
        let watchdog_half = sd_notify::watchdog_enabled()
            .filter(|d| !d.is_zero())
            .map(|d| d / 2);
        if let Some(d) = watchdog_half {
            tracing::debug!(
                "systemd watchdog: a ping every {:.3} s while the loop advances",
                d.as_secs_f64()
            );
        }
        SdNotifier {
            watchdog_half,
            failed: AtomicBool::new(false),
        }
    }

    fn send(&self, state: &[NotifyState]) {
        if let Err(e) = sd_notify::notify(state) {
            if !self.failed.swap(true, Ordering::Relaxed) {
                let socket = std::env::var("NOTIFY_SOCKET").unwrap_or_default();
                tracing::warn!("sd_notify to NOTIFY_SOCKET={socket}: {e} (said once)");
            }
        }
    }
}

impl Notifier for SdNotifier {
    fn ready(&self) {
        self.send(&[NotifyState::Ready]);
    }
    fn status(&self, line: &str) {
        self.send(&[NotifyState::Status(line)]);
    }
    fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog_half
    }
    fn watchdog(&self) {
        self.send(&[NotifyState::Watchdog]);
    }
    fn stopping(&self) {
        self.send(&[NotifyState::Stopping]);
    }
}
