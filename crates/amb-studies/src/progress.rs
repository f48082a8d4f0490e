//! Progress of long offline work (`sweep`, `case-study`) on stderr: k of N jobs done, the
//! time elapsed and an estimate of the time left. On a terminal one status line and one line
//! per running job, redrawn in place about every second; elsewhere (a log file, CI) a plain
//! line when a job ends, at most every [`PLAIN_EVERY`], and always the last one.
//!
//! Shell side only: the real-time loop never reports here (it has its status thread).

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Least time between two plain (non-terminal) progress lines.
pub const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Nothing (`-q`).
    Off,
    /// A status block redrawn in place (stderr is a terminal).
    Terminal,
    /// Plain lines, one per finished job at most every [`PLAIN_EVERY`].
    Plain,
}

impl Mode {
    /// Terminal when stderr is one, else plain; off when `quiet`.
    pub fn detect(quiet: bool) -> Mode {
        if quiet {
            Mode::Off
        } else if std::io::stderr().is_terminal() {
            Mode::Terminal
        } else {
            Mode::Plain
        }
    }
}

struct State {
    done: usize,
    /// Running jobs: (id, label, start).
    running: Vec<(usize, String, Instant)>,
    next_id: usize,
    /// Lines of the block drawn last (terminal), to move the cursor back over.
    drawn: usize,
    last_plain: Option<Instant>,
    out: Box<dyn Write + Send>,
}

/// Progress of `total` jobs of one command; shared by the worker threads.
pub struct Progress {
    what: String,
    unit: String,
    total: usize,
    mode: Mode,
    start: Instant,
    state: Mutex<State>,
    stop: AtomicBool,
    wake: Condvar,
}

/// The progress of a command while it is shown; dropping it ends it ([`Progress::end`]),
/// also when the command fails half-way.
pub struct Shown(Arc<Progress>);

impl std::ops::Deref for Shown {
    type Target = Progress;
    fn deref(&self) -> &Progress {
        &self.0
    }
}

impl Drop for Shown {
    fn drop(&mut self) {
        self.0.end();
    }
}

/// A running job; it ends when dropped (also on an early return or an error).
pub struct Job<'a>(&'a Progress, usize);

impl Drop for Job<'_> {
    fn drop(&mut self) {
        self.0.finish(self.1);
    }
}

/// `h:mm:ss` or `m:ss`.
pub fn clock(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

impl Progress {
    /// Progress of `total` jobs (`what`: e.g. "sweep", `unit`: e.g. "variants"), shown on
    /// stderr as `mode` says. On a terminal a thread redraws the block every second until
    /// [`Progress::end`] (or the drop of what this returns).
    pub fn start(what: &str, unit: &str, total: usize, mode: Mode) -> Shown {
        Self::with_output(what, unit, total, mode, Box::new(std::io::stderr()))
    }

    /// As [`Progress::start`], writing to `out` (tests).
    pub fn with_output(
        what: &str,
        unit: &str,
        total: usize,
        mode: Mode,
        out: Box<dyn Write + Send>,
    ) -> Shown {
        let p = Arc::new(Progress {
            what: what.to_string(),
            unit: unit.to_string(),
            total,
            mode,
            start: Instant::now(),
            state: Mutex::new(State {
                done: 0,
                running: Vec::new(),
                next_id: 0,
                drawn: 0,
                last_plain: None,
                out,
            }),
            stop: AtomicBool::new(false),
            wake: Condvar::new(),
        });
        if mode == Mode::Terminal {
            let ticker = p.clone();
            // Without the ticker the block is still redrawn at every start and end.
            let _ = std::thread::Builder::new()
                .name("amb-hil-progress".into())
                .spawn(move || ticker.tick());
        }
        Shown(p)
    }

    fn tick(&self) {
        let mut st = self.lock();
        while !self.stop.load(Ordering::Relaxed) {
            self.redraw(&mut st);
            st = match self.wake.wait_timeout(st, Duration::from_secs(1)) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A worker that panicked mid-update leaves counts that are still fine to print.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The status line: `sweep: 3/12 variants done, 0:14 elapsed, ~0:42 left`.
    fn status(&self, done: usize) -> String {
        let elapsed = self.start.elapsed();
        let left = if done == 0 || done >= self.total {
            String::new()
        } else {
            let per_job = elapsed.as_secs_f64() / done as f64;
            let left = Duration::from_secs_f64(per_job * (self.total - done) as f64);
            format!(", ~{} left", clock(left))
        };
        format!(
            "{}: {done}/{} {} done, {} elapsed{left}",
            self.what,
            self.total,
            self.unit,
            clock(elapsed)
        )
    }

    fn redraw(&self, st: &mut State) {
        if self.mode != Mode::Terminal || self.stop.load(Ordering::Relaxed) {
            return;
        }
        let mut text = String::new();
        if st.drawn > 0 {
            // Back to the start of the block, then clear to the end of the screen.
            text.push_str(&format!("\r\x1b[{}A\x1b[J", st.drawn));
        }
        text.push_str(&self.status(st.done));
        text.push('\n');
        for (_, label, t0) in &st.running {
            text.push_str(&format!("  {label}: {}\n", clock(t0.elapsed())));
        }
        st.drawn = 1 + st.running.len();
        let _ = st.out.write_all(text.as_bytes());
        let _ = st.out.flush();
    }

    /// A job begins (`label`: e.g. "variant 7: inner_damping.log_decrement=0.1").
    pub fn begin(&self, label: &str) -> Job<'_> {
        let mut st = self.lock();
        let id = st.next_id;
        st.next_id += 1;
        st.running.push((id, label.to_string(), Instant::now()));
        self.redraw(&mut st);
        Job(self, id)
    }

    fn finish(&self, id: usize) {
        let mut st = self.lock();
        st.running.retain(|r| r.0 != id);
        st.done += 1;
        match self.mode {
            Mode::Off => {}
            Mode::Terminal => self.redraw(&mut st),
            Mode::Plain => {
                let due = st.last_plain.is_none_or(|t| t.elapsed() >= PLAIN_EVERY);
                if due || st.done == self.total {
                    st.last_plain = Some(Instant::now());
                    let line = self.status(st.done) + "\n";
                    let _ = st.out.write_all(line.as_bytes());
                    let _ = st.out.flush();
                }
            }
        }
    }

    /// The work is over: the ticker stops; on a terminal the block is replaced by the final
    /// status line.
    pub fn end(&self) {
        let mut st = self.lock();
        if self.stop.load(Ordering::Relaxed) {
            return;
        }
        if self.mode == Mode::Terminal {
            st.running.clear();
            self.redraw(&mut st);
        }
        self.stop.store(true, Ordering::Relaxed);
        self.wake.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Default)]
    struct Buf(Arc<Mutex<Vec<u8>>>);
    impl Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    impl Buf {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    /// Not a terminal: the first finished job and the last one each print one plain line
    /// (k/N, elapsed, an estimate while jobs remain); no escape codes.
    #[test]
    fn plain_lines_first_and_last() {
        let buf = Buf::default();
        let p = Progress::with_output("sweep", "variants", 3, Mode::Plain, Box::new(buf.clone()));
        for i in 0..3 {
            drop(p.begin(&format!("variant {i}")));
        }
        p.end();
        let text = buf.text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(
            lines[0].starts_with("sweep: 1/3 variants done, 0:00 elapsed, ~0:00 left"),
            "{text}"
        );
        assert_eq!(lines[1], "sweep: 3/3 variants done, 0:00 elapsed");
        assert!(!text.contains('\x1b'));
    }

    /// A terminal: a status line and one line per running job, redrawn in place (cursor up
    /// over the lines drawn before); the end leaves the final status line.
    #[test]
    fn terminal_block_per_running_job() {
        let buf = Buf::default();
        let p = Progress::with_output(
            "case study",
            "runs",
            2,
            Mode::Terminal,
            Box::new(buf.clone()),
        );
        let a = p.begin("run-up δ = 0.05");
        let b = p.begin("run-up δ = 0.10");
        drop(a);
        drop(b);
        p.end();
        let text = buf.text();
        assert!(text.contains("case study: 0/2 runs done"), "{text}");
        assert!(
            text.contains("\n  run-up δ = 0.05: 0:00\n  run-up δ = 0.10: 0:00\n"),
            "{text}"
        );
        assert!(
            text.contains("\x1b[3A\x1b[J"),
            "cursor back over 3 lines: {text:?}"
        );
        assert!(
            text.ends_with("case study: 2/2 runs done, 0:00 elapsed\n"),
            "{text:?}"
        );
    }

    /// Off: nothing at all.
    #[test]
    fn off_is_silent() {
        let buf = Buf::default();
        let p = Progress::with_output("sweep", "variants", 1, Mode::Off, Box::new(buf.clone()));
        drop(p.begin("x"));
        p.end();
        assert!(buf.text().is_empty());
    }

    #[test]
    fn clock_format() {
        assert_eq!(clock(Duration::from_secs(75)), "1:15");
        assert_eq!(clock(Duration::from_secs(3725)), "1:02:05");
    }
}
