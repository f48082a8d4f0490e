//! The process harness of the vcan supervision and fault tests: `amb-hil run --lockstep` and
//! `amb-hil controller` as two separate processes on a real virtual CAN interface, their
//! outputs (summary JSON, telemetry CSV, traffic log, the emulator's JSON log lines on stderr)
//! read back, and the bookkeeping every run must satisfy checked in one place.
//!
//! Every wait is bounded ([`WAIT`]); nothing waits on wall-clock time for synchronisation:
//! the tests wait for a process to exit or for a line it prints.

// Each test binary uses a part of the harness.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use amb_emu::telemetry::read_columns;

/// The tests share the bus: one at a time.
static BUS: Mutex<()> = Mutex::new(());
/// The `amb-hil` binary of this build.
pub const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");
/// The RSM rig's polling rate, Hz.
pub const RATE_HZ: f64 = 5000.0;
/// Bound of every wait for a process or a line (UML is slow, the machine may be loaded).
pub const WAIT: Duration = Duration::from_secs(300);

/// Holds the bus for one test.
pub fn bus() -> MutexGuard<'static, ()> {
    BUS.lock().unwrap_or_else(|e| e.into_inner())
}

/// A path of the repository.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A fresh working directory for one test (removed by [`Outcome`] when the test passes). The
/// name has the wall-clock nanoseconds beside the pid: inside UML pids start small, and other
/// UML runs share this machine's /tmp.
pub fn workdir(name: &str) -> PathBuf {
    let ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let d = std::env::temp_dir().join(format!("amb-hil-vcan-{name}-{}-{ns}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `text` to `dir/name`.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The vertical RSM rotor at rest on its touchdown bearings, lifting off, `duration_s` at
/// 5 Hz, with `extra` TOML (faults) — the in-process tests' `lift_off`.
pub fn lift_off(dir: &Path, duration_s: f64, extra: &str) -> PathBuf {
    write(
        dir,
        "scenario.toml",
        &format!(
            "[scenario]\nname = \"t\"\nduration_s = {duration_s}\n[speed]\nstart_hz = 5.0\n\
             [initial]\nlevitated = false\n{extra}"
        ),
    )
}

/// A child process killed (SIGKILL) and reaped when dropped.
pub struct Kill(pub Child);

impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Kill {
    /// Sends `sig` to the process.
    pub fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill(2) on our own child's pid.
        let rc = unsafe { libc::kill(self.0.id() as libc::pid_t, sig) };
        assert_eq!(rc, 0, "kill({}, {sig})", self.0.id());
    }

    /// Waits for the exit, at most [`WAIT`].
    pub fn wait_exit(&mut self, what: &str) -> ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.0.try_wait().unwrap() {
                return s;
            }
            assert!(t0.elapsed() < WAIT, "{what} still running after {WAIT:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Lines of a child's output, copied to `file` and handed over a channel as they come.
fn tee<R: std::io::Read + Send + 'static>(r: R, file: PathBuf) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let mut f = std::fs::File::create(&file).unwrap();
        for l in BufReader::new(r).lines() {
            let Ok(l) = l else { break };
            let _ = writeln!(f, "{l}");
            let _ = tx.send(l);
        }
    });
    rx
}

/// Waits for the first line of `lines` for which `want` holds, at most [`WAIT`]; returns it.
/// Fails at once when the output closes, or when `watch` (the other process, whose end would
/// leave this one waiting) has exited.
pub fn wait_line(
    lines: &Receiver<String>,
    what: &str,
    mut want: impl FnMut(&str) -> bool,
    mut watch: Option<&mut Kill>,
) -> String {
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < WAIT, "no {what} within {WAIT:?}");
        if let Some(k) = watch.as_mut() {
            if let Some(s) = k.0.try_wait().unwrap() {
                panic!("the other process exited ({s}) before {what}");
            }
        }
        match lines.recv_timeout(Duration::from_millis(200)) {
            Ok(l) if want(&l) => return l,
            Ok(_) | Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => panic!("output closed before {what}"),
        }
    }
}

/// The simulated controller process.
pub struct Controller {
    pub proc: Kill,
    /// Its stdout lines (`answered N` with `--progress-every N`).
    pub stdout: Receiver<String>,
}

/// Starts `amb-hil controller` on `iface` (stdout piped, JSON log lines on stderr to
/// `dir/controller.log`).
pub fn controller(iface: &str, dir: &Path, extra: &[&str]) -> Controller {
    controller_on("hil/rsm.toml", iface, dir, extra)
}

/// [`controller`] on the rig `rig` (a path of the repository).
pub fn controller_on(rig: &str, iface: &str, dir: &Path, extra: &[&str]) -> Controller {
    let stderr = std::fs::File::create(dir.join("controller.log")).unwrap();
    let mut c = Command::new(BIN);
    c.args(["--log-format", "json", "controller", "--rig"])
        .arg(repo(rig))
        .args(["--iface", iface, "--idle-exit-s", "20"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(stderr);
    let mut child = c.spawn().expect("spawn amb-hil controller");
    let out: ChildStdout = child.stdout.take().unwrap();
    Controller {
        stdout: tee(out, dir.join("controller.stdout")),
        proc: Kill(child),
    }
}

/// The emulator process.
pub struct Emulator {
    pub proc: Kill,
    /// Its log lines (JSON, one per line).
    pub log: Receiver<String>,
    pub dir: PathBuf,
    started: Instant,
}

/// Starts `amb-hil run --lockstep --lockstep-timeout-ms 5` on `iface` with `scenario`, the
/// log and summary in `dir`, JSON log lines on stderr (copied to `dir/emulator.log`), and
/// `extra` flags (a `--lockstep-timeout-ms` there replaces the 5 ms).
pub fn emulator(iface: &str, dir: &Path, scenario: &Path, extra: &[&str]) -> Emulator {
    emulator_on("hil/rsm.toml", iface, dir, scenario, extra)
}

/// [`emulator`] on the rig `rig` (a path of the repository).
pub fn emulator_on(
    rig: &str,
    iface: &str,
    dir: &Path,
    scenario: &Path,
    extra: &[&str],
) -> Emulator {
    let mut c = Command::new(BIN);
    c.args(["--log-format", "json", "run", "--rig"])
        .arg(repo(rig))
        .args(["--iface", iface, "--lockstep", "--scenario"])
        .arg(scenario)
        .arg("--log")
        .arg(dir)
        .arg("--summary")
        .arg(dir.join("summary.json"))
        .args(extra);
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    let started = Instant::now();
    let mut child = c.spawn().expect("spawn amb-hil run");
    let err: ChildStderr = child.stderr.take().unwrap();
    Emulator {
        log: tee(err, dir.join("emulator.log")),
        proc: Kill(child),
        dir: dir.to_owned(),
        started,
    }
}

/// What a finished run left behind (its directory is removed on drop unless the test fails).
pub struct Outcome {
    pub dir: PathBuf,
    /// The summary JSON.
    pub s: serde_json::Value,
    /// Telemetry column names (units stripped) and columns.
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
    /// The emulator's log records.
    pub log: Vec<serde_json::Value>,
    /// Wall time from spawning the emulator to its exit.
    pub wall: Duration,
}

impl Emulator {
    /// Waits for the exit (bounded), asserts success, reads everything back.
    pub fn finish(mut self) -> Outcome {
        let status = self.proc.wait_exit("amb-hil run");
        let wall = self.started.elapsed();
        // The tee thread ends with the pipe (the channel disconnects): then the file has every
        // line, also those a test already consumed from the channel.
        while self.log.recv_timeout(WAIT).is_ok() {}
        let text = std::fs::read_to_string(self.dir.join("emulator.log")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            status.success(),
            "amb-hil run failed: {status}\n{}",
            lines.join("\n")
        );
        let log = lines
            .iter()
            .map(|l| {
                serde_json::from_str(l).unwrap_or_else(|e| panic!("log line {l:?} not JSON: {e}"))
            })
            .collect();
        let text = std::fs::read_to_string(self.dir.join("summary.json")).expect("summary.json");
        let s: serde_json::Value = serde_json::from_str(&text).unwrap();
        let (names, cols) = read_columns(&self.dir.join("telemetry.csv")).unwrap();
        eprintln!(
            "{}: {} steps in {:.2} s wall ({:.0} steps/s), {} lock-step timeouts",
            self.dir.display(),
            s["steps"],
            wall.as_secs_f64(),
            s["steps_per_s"].as_f64().unwrap_or(0.0),
            s["lockstep_timeouts"]
        );
        Outcome {
            dir: self.dir,
            s,
            names,
            cols,
            log,
            wall,
        }
    }
}

/// Runs the controller (`ctrl` flags) and the emulator (`emu` flags) on `scenario` until the
/// emulator exits, then stops the controller with SIGTERM (it logs its counters and exits 0).
pub fn run(iface: &str, dir: &Path, scenario: &Path, emu: &[&str], ctrl: &[&str]) -> Outcome {
    let mut c = controller(iface, dir, ctrl);
    let o = emulator(iface, dir, scenario, emu).finish();
    c.proc.signal(libc::SIGTERM);
    let status = c.proc.wait_exit("amb-hil controller after SIGTERM");
    assert!(status.success(), "amb-hil controller: {status}");
    o
}

impl Drop for Outcome {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

impl Outcome {
    /// The controller's last log record, `controller peer stopped` with its counters
    /// (`answered`, `rearms`, …): written when it ends on SIGTERM.
    pub fn controller_stopped(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.dir.join("controller.log")).unwrap();
        text.lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|r| r["fields"]["message"] == "controller peer stopped")
            .unwrap_or_else(|| {
                panic!("no `controller peer stopped` in the controller's log:\n{text}")
            })
    }

    /// Telemetry column `name`.
    pub fn col(&self, name: &str) -> &[f64] {
        let i = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.names));
        &self.cols[i]
    }

    /// Row index of step `step`.
    pub fn row(&self, step: u64) -> usize {
        self.col("step")
            .iter()
            .position(|s| *s as u64 == step)
            .unwrap_or_else(|| panic!("no telemetry row for step {step}"))
    }

    /// Rows whose step is in `from..to`.
    pub fn rows(&self, from: u64, to: u64) -> Vec<usize> {
        let step = self.col("step");
        (0..step.len())
            .filter(|&k| (from..to).contains(&(step[k] as u64)))
            .collect()
    }

    /// Plant steps done.
    pub fn steps(&self) -> u64 {
        self.s["steps"].as_u64().unwrap()
    }

    /// Lock-step waits that timed out while the commands applied: the slack of a step figure
    /// that is exact in lock-step (each timeout may move a frame's arrival by one step).
    pub fn timeouts(&self) -> u64 {
        self.s["lockstep_timeouts"].as_u64().unwrap()
    }

    /// The `i`-th trip record of the summary.
    pub fn trip(&self, i: usize) -> &serde_json::Value {
        &self.s["supervision"]["trips"][i]
    }

    /// Log records whose message starts with `prefix`.
    pub fn logged(&self, prefix: &str) -> Vec<&serde_json::Value> {
        self.log
            .iter()
            .filter(|r| {
                r["fields"]["message"]
                    .as_str()
                    .is_some_and(|m| m.starts_with(prefix))
            })
            .collect()
    }

    /// Steps `(on, off)` of fault `i` from the summary's event log (`off` None: never ended).
    pub fn window(&self, i: usize) -> (u64, Option<u64>) {
        let ev = self.s["faults"]["events"].as_array().unwrap();
        let at = |on: bool| {
            ev.iter()
                .find(|e| e["fault"] == i && e["active"] == on)
                .and_then(|e| e["step"].as_u64())
        };
        (
            at(true).unwrap_or_else(|| panic!("fault {i} never activated: {ev:?}")),
            at(false),
        )
    }

    /// The bookkeeping every run must satisfy: ended by its duration after exactly `steps`
    /// steps; one telemetry row per step handed over, none dropped, every one written, whole
    /// (as many fields as the header, each a number) and in step order 1 … steps; the traffic
    /// log written with nothing lost.
    pub fn check_bookkeeping(&self, steps: u64) {
        let s = &self.s;
        assert_eq!(s["ended_by"], "duration", "{s}");
        assert_eq!(self.steps(), steps, "the loop kept stepping to the end");
        self.check_rows();
        assert_eq!(s["telemetry_rows"], steps, "one row per step");
        // Every frame in and every send is one traffic.log line.
        let lines = s["log"]["traffic_lines_written"].as_u64().unwrap();
        let n = |k: &str| s[k].as_u64().unwrap();
        assert_eq!(
            lines,
            n("frames_in") + n("frames_out") + n("send_failures"),
            "{s}"
        );
        assert_eq!(self.traffic().len() as u64, lines, "lines in traffic.log");
    }

    /// The lines of `traffic.log` (candump `-l`: `(time) iface ID#DATA`).
    pub fn traffic(&self) -> Vec<String> {
        std::fs::read_to_string(self.dir.join("traffic.log"))
            .expect("traffic.log")
            .lines()
            .map(str::to_owned)
            .collect()
    }

    /// The telemetry rows are whole and match the summary: `telemetry_rows` = rows in the file
    /// = `log.telemetry_rows_written`, none dropped or lost, every row with the header's field
    /// count, every field a finite number, steps 1, 2, … in order; the traffic log lost nothing.
    pub fn check_rows(&self) {
        let s = &self.s;
        assert_eq!(s["telemetry_dropped"], 0, "{s}");
        assert_eq!(s["traffic_dropped"], 0, "{s}");
        assert_eq!(s["log"]["telemetry_lost"], 0, "{}", s["log"]);
        assert_eq!(s["log"]["traffic_lost"], 0, "{}", s["log"]);
        assert!(s["log"]["error"].is_null(), "{}", s["log"]);
        let text = std::fs::read_to_string(self.dir.join("telemetry.csv")).unwrap();
        assert!(text.ends_with('\n'), "the last row is not whole");
        let mut lines = text.lines();
        let fields = lines.next().unwrap().split(',').count();
        let mut rows = 0u64;
        for (k, l) in lines.enumerate() {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(
                v.len(),
                fields,
                "row {k} has {} of {fields} fields: {l}",
                v.len()
            );
            assert!(
                v.iter().all(|x| x.parse::<f64>().is_ok_and(f64::is_finite)),
                "row {k}: {l}"
            );
            rows += 1;
        }
        assert_eq!(
            rows,
            s["telemetry_rows"].as_u64().unwrap(),
            "rows in the file"
        );
        assert_eq!(s["log"]["telemetry_rows_written"], rows);
        let step = self.col("step");
        assert!(
            step.iter().enumerate().all(|(k, s)| *s == (k + 1) as f64),
            "the rows are steps 1, 2, … in order"
        );
    }

    /// Every trip and release of the summary is in the emulator's log: the last trip line
    /// counts all trips, one trip line per trip names its step, one release line per release
    /// names its step; every fault event is counted in the log's `events` total.
    pub fn check_events_logged(&self) {
        let trips = self.s["supervision"]["trips"].as_array().unwrap();
        let lines = self.logged("supervision: trip at");
        assert_eq!(
            lines
                .last()
                .map_or(0, |l| l["fields"]["trips"].as_u64().unwrap()),
            self.s["watchdog_trips"].as_u64().unwrap(),
            "trips counted in the log: {lines:?}"
        );
        for t in trips {
            assert!(
                lines.iter().any(|l| l["fields"]["step"] == t["step"]),
                "trip at step {} not logged with its step: {lines:?}",
                t["step"]
            );
        }
        let releases = self.logged("supervision: released at");
        for t in trips.iter().filter(|t| !t["released_step"].is_null()) {
            assert!(
                releases
                    .iter()
                    .any(|l| l["fields"]["step"] == t["released_step"]),
                "release at step {} not logged with its step: {releases:?}",
                t["released_step"]
            );
        }
        let events = self.s["faults"]["events"].as_array().unwrap().len() as u64;
        let logged = self
            .logged("fault injection:")
            .last()
            .map_or(0, |l| l["fields"]["events"].as_u64().unwrap());
        assert_eq!(logged, events, "fault events counted in the log");
    }
}
