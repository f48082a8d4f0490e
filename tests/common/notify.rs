//! The service manager's side of the `sd_notify` protocol for the tests: a notification
//! socket bound where the test says (a real `UnixDatagram`, as systemd's), a record of every
//! message with its arrival time, and helpers to start `amb-hil run` with `NOTIFY_SOCKET` and
//! `WATCHDOG_USEC`, signal it, and check what it left behind.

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
