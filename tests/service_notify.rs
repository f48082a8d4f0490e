//! The service protocol of `amb-hil run`, driven for real: the binary is started with a
//! `NOTIFY_SOCKET` that the test created (a bound `UnixDatagram`, as systemd's) and a
//! `WATCHDOG_USEC`, in real time over the in-process loopback (no CAN needed). It must send
//! READY=1 once the loop runs, STATUS= lines with the loop's figures, WATCHDOG=1 periodically
//! while the loop advances, STOPPING=1, and end cleanly on SIGTERM and on SIGHUP with its
//! summary written and its telemetry flushed as whole rows. (The pings stopping when the
//! loop stalls is `tests/vcan_service_notify.rs`: a stall needs a controller to wait for.)
//!
//! Only bounds of seconds are asserted: the machine may be loaded.

mod common;

use std::path::Path;
use std::time::Duration;

use common::notify::*;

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
