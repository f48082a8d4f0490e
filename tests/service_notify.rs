//! The service protocol of `amb-hil run`, driven for real: the binary is started with a
//! `NOTIFY_SOCKET` that the test created (a bound `UnixDatagram`, as systemd's) and a
//! `WATCHDOG_USEC`, in real time over the in-process loopback (no CAN needed). It must send
//! READY=1 once the loop runs, STATUS= lines with the loop's figures, WATCHDOG=1 periodically
//! while the loop advances, STOPPING=1, and end cleanly on SIGTERM and on SIGHUP with its
//! summary written and its telemetry flushed as whole rows. (The pings stopping when the
//! loop stalls is `tests/vcan_service_notify.rs`: a stall needs a controller to wait for.)
//!
//! Only bounds of seconds are asserted: the machine may be loaded.

mod support_notify {
    use std::os::unix::net::UnixDatagram;
    use std::path::{Path, PathBuf};
    use std::process::{Child, Command, Stdio};
    use std::time::{Duration, Instant};

    pub const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");

    /// A notification socket bound in `dir`, as the service manager's.
    pub struct NotifySocket {
        pub sock: UnixDatagram,
        pub path: PathBuf,
        /// Every message received so far, in order, with its arrival time.
        pub seen: Vec<(Instant, String)>,
    }

    impl NotifySocket {
        pub fn bind(dir: &Path) -> NotifySocket {
            let path = dir.join("notify.sock");
            let sock = UnixDatagram::bind(&path).expect("bind the notify socket");
            sock.set_read_timeout(Some(Duration::from_millis(100)))
                .unwrap();
            NotifySocket {
                sock,
                path,
                seen: Vec::new(),
            }
        }

        /// Receives for `d`, recording every message.
        pub fn collect_for(&mut self, d: Duration) {
            let t0 = Instant::now();
            while t0.elapsed() < d {
                self.recv_one();
            }
        }

        /// Receives until a message starting with `prefix` arrives (within `d`); returns it.
        pub fn wait_for(&mut self, prefix: &str, d: Duration) -> Option<String> {
            let t0 = Instant::now();
            while t0.elapsed() < d {
                if let Some(m) = self.recv_one() {
                    if m.starts_with(prefix) {
                        return Some(m);
                    }
                }
            }
            None
        }

        fn recv_one(&mut self) -> Option<String> {
            let mut buf = [0u8; 4096];
            match self.sock.recv(&mut buf) {
                Ok(n) => {
                    let m = String::from_utf8_lossy(&buf[..n]).trim_end().to_string();
                    self.seen.push((Instant::now(), m.clone()));
                    Some(m)
                }
                Err(_) => None,
            }
        }

        /// Messages received since index `from` that start with `prefix`.
        pub fn count_since(&self, from: usize, prefix: &str) -> usize {
            self.seen[from..]
                .iter()
                .filter(|(_, m)| m.starts_with(prefix))
                .count()
        }
    }

    pub fn workdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("amb-hil-notify-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Kills the child if the test fails half-way.
    pub struct Kill(pub Child);
    impl Drop for Kill {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    /// Starts `amb-hil run ARGS` with the notify socket and `WATCHDOG_USEC`, logs in `dir`.
    pub fn start(dir: &Path, notify: &Path, watchdog_usec: u64, args: &[&str]) -> Kill {
        let stderr = std::fs::File::create(dir.join("run.stderr")).unwrap();
        let mut c = Command::new(BIN);
        c.arg("run")
            .args(args)
            .arg("--log")
            .arg(dir)
            .arg("--summary")
            .arg(dir.join("summary.json"))
            .env("NOTIFY_SOCKET", notify)
            .env("WATCHDOG_USEC", watchdog_usec.to_string())
            .env_remove("WATCHDOG_PID")
            .stdout(Stdio::null())
            .stderr(stderr);
        Kill(c.spawn().expect("spawn amb-hil run"))
    }

    pub fn signal(k: &Kill, sig: i32) {
        // SAFETY: plain system call on our own child's pid.
        let rc = unsafe { libc::kill(k.0.id() as i32, sig) };
        assert_eq!(rc, 0, "kill({sig})");
    }

    /// Waits (bounded) for the child to exit; its status.
    pub fn wait_exit(k: &mut Kill, d: Duration) -> std::process::ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(s) = k.0.try_wait().unwrap() {
                return s;
            }
            assert!(t0.elapsed() < d, "still running after {d:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn summary(dir: &Path) -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
        serde_json::from_str(&text).expect("summary.json is JSON")
    }

    /// telemetry.csv: a header and whole rows only (every line ends with a newline and has
    /// the header's number of columns, every value parses); returns the number of rows.
    pub fn whole_rows(dir: &Path) -> usize {
        let text = std::fs::read_to_string(dir.join("telemetry.csv")).unwrap();
        assert!(text.ends_with('\n'), "telemetry.csv ends mid-row");
        let mut lines = text.lines();
        let cols = lines.next().unwrap().split(',').count();
        let mut n = 0;
        for (i, l) in lines.enumerate() {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(v.len(), cols, "row {i}: {l}");
            for x in v {
                x.parse::<f64>()
                    .unwrap_or_else(|_| panic!("row {i}: `{x}` is not a number"));
            }
            n += 1;
        }
        n
    }

    pub fn stderr(dir: &Path) -> String {
        std::fs::read_to_string(dir.join("run.stderr")).unwrap_or_default()
    }
}

use std::path::Path;
use std::time::Duration;

use support_notify::*;

fn rig() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil/rsm.toml")
        .display()
        .to_string()
}

/// Generous bound for start-up, shutdown and the first messages on a loaded machine.
const WAIT: Duration = Duration::from_secs(120);

/// READY, STATUS, periodic WATCHDOG while the real-time loop runs; `sig` ends it cleanly.
fn run_until_signal(name: &str, sig: i32) {
    let dir = workdir(name);
    let mut ns = NotifySocket::bind(&dir);
    let rig = rig();
    // 400 ms watchdog: a ping every 200 ms while the loop advances.
    let mut k = start(
        &dir,
        &ns.path,
        400_000,
        &[
            "--rig",
            &rig,
            "--iface",
            "loopback",
            "--levitated",
            "--rate",
            "1000",
        ],
    );
    let ready = ns.wait_for("READY=1", WAIT);
    assert!(ready.is_some(), "no READY=1; stderr:\n{}", stderr(&dir));
    let mark = ns.seen.len();
    ns.collect_for(Duration::from_millis(2500));
    let status = ns.seen[mark..]
        .iter()
        .find(|(_, m)| m.starts_with("STATUS="))
        .map(|(_, m)| m.clone())
        .unwrap_or_else(|| panic!("no STATUS= in 2.5 s: {:?}", ns.seen));
    for word in ["steps ", "overruns ", "latency p99 ", "watchdog trips "] {
        assert!(status.contains(word), "{status}");
    }
    let pings = ns.count_since(mark, "WATCHDOG=1");
    assert!(
        pings >= 3,
        "{pings} WATCHDOG=1 in 2.5 s at a 200 ms interval"
    );
    signal(&k, sig);
    assert!(
        ns.wait_for("STOPPING=1", WAIT).is_some(),
        "no STOPPING=1 after signal {sig}"
    );
    let status = wait_exit(&mut k, WAIT);
    assert!(
        status.success(),
        "exit {status} after signal {sig}; stderr:\n{}",
        stderr(&dir)
    );
    let s = summary(&dir);
    assert_eq!(s["ended_by"], "stopped");
    assert!(s["steps"].as_u64().unwrap() > 0);
    let rows = whole_rows(&dir);
    assert_eq!(
        s["log"]["telemetry_rows_written"].as_u64(),
        Some(rows as u64)
    );
    assert_eq!(s["log"]["telemetry_lost"], 0);
    assert_eq!(s["log"]["error"], serde_json::Value::Null);
    assert_eq!(
        rows as u64 + s["telemetry_dropped"].as_u64().unwrap(),
        s["steps"].as_u64().unwrap(),
        "every step a row, written or counted as dropped"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_ends_a_notifying_run_with_its_summary_and_whole_rows() {
    run_until_signal("term", libc::SIGTERM);
}

/// SIGHUP used to kill the process without a summary; it now ends the run like SIGTERM.
#[test]
fn sighup_ends_the_run_like_sigterm() {
    run_until_signal("hup", libc::SIGHUP);
}

/// Without `NOTIFY_SOCKET` nothing is sent and the run works as before; a `WATCHDOG_PID` of
/// another process switches the watchdog off (sd_watchdog_enabled(3)).
#[test]
fn a_watchdog_for_another_pid_sends_no_pings() {
    let dir = workdir("pid");
    let mut ns = NotifySocket::bind(&dir);
    let rig = rig();
    let stderr_file = std::fs::File::create(dir.join("run.stderr")).unwrap();
    let mut c = std::process::Command::new(BIN);
    c.args(["run", "--rig", &rig, "--iface", "loopback", "--levitated"])
        .args(["--rate", "1000", "--duration", "2"])
        .env("NOTIFY_SOCKET", &ns.path)
        .env("WATCHDOG_USEC", "200000")
        .env("WATCHDOG_PID", "1")
        .stdout(std::process::Stdio::null())
        .stderr(stderr_file);
    let mut k = Kill(c.spawn().unwrap());
    let st = wait_exit(&mut k, WAIT);
    assert!(st.success(), "{}", stderr(&dir));
    ns.collect_for(Duration::from_millis(300));
    assert_eq!(ns.count_since(0, "READY=1"), 1, "{:?}", ns.seen);
    assert_eq!(ns.count_since(0, "WATCHDOG=1"), 0, "{:?}", ns.seen);
    assert_eq!(ns.count_since(0, "STOPPING=1"), 1, "{:?}", ns.seen);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A full disk under the log: the run goes on to its end, the summary says what was lost,
/// and the exit is an I/O error (1) naming the file, after the summary was written.
#[test]
fn a_full_disk_is_an_io_error_after_the_summary() {
    let dir = workdir("full");
    std::os::unix::fs::symlink("/dev/full", dir.join("telemetry.csv")).unwrap();
    let rig = rig();
    let stderr_file = std::fs::File::create(dir.join("run.stderr")).unwrap();
    let mut c = std::process::Command::new(BIN);
    c.args(["run", "--rig", &rig, "--iface", "loopback", "--levitated"])
        .args(["--rate", "1000", "--duration", "1", "--log"])
        .arg(&dir)
        .arg("--summary")
        .arg(dir.join("summary.json"))
        .stdout(std::process::Stdio::null())
        .stderr(stderr_file);
    let mut k = Kill(c.spawn().unwrap());
    let st = wait_exit(&mut k, WAIT);
    let err = stderr(&dir);
    assert_eq!(st.code(), Some(1), "{err}");
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.contains("telemetry.csv") && last.contains("No space left"),
        "the error line names the file: {last}"
    );
    let s = summary(&dir);
    assert_eq!(s["ended_by"], "duration");
    assert_eq!(s["steps"], 1000);
    assert_eq!(s["log"]["telemetry_rows_written"], 0);
    assert_eq!(
        s["log"]["telemetry_lost"].as_u64().unwrap() + s["telemetry_dropped"].as_u64().unwrap(),
        1000
    );
    assert!(s["log"]["traffic_lines_written"].as_u64().unwrap() >= 1000);
    assert!(s["log"]["error"]
        .as_str()
        .unwrap()
        .contains("telemetry.csv"));
    let _ = std::fs::remove_dir_all(&dir);
}
