//! The hook for a service supervisor: the runtime calls a [`Notifier`] when the loop is ready,
//! with a status line every second, and when it stops. The default does nothing; a systemd
//! `sd_notify` implementation (READY=1, STATUS=…, STOPPING=1, WATCHDOG=1) plugs in here.

/// Told about the life of the run (from the non-real-time side only).
pub trait Notifier: Send + Sync {
    /// The loop runs.
    fn ready(&self) {}
    /// One status line (every second).
    fn status(&self, _line: &str) {}
    /// The loop is stopping.
    fn stopping(&self) {}
}

/// Tells nobody.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoNotifier;

impl Notifier for NoNotifier {}
