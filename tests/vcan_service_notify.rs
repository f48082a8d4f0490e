//! The watchdog pings stop when the loop stalls, for real: over a virtual CAN interface
//! (`vcan0`, see `tests/common`; run through `hil/vcan-test` or `hil/test`) the emulator runs
//! in lock-step against the simulated controller (`amb-hil controller`) with a notification
//! socket and `WATCHDOG_USEC` of the test's, and a lock-step timeout far longer than the test.
//! The test then freezes the controller (SIGSTOP): the loop waits for its answer and makes no
//! progress, while the supervisor thread is alive — STATUS= lines keep coming with a step count
//! that does not move, and no WATCHDOG=1 comes. After SIGCONT the pings resume; SIGTERM ends
//! the run with its summary and whole telemetry rows.
//!
//! Only bounds of seconds are asserted: inside user-mode Linux every CAN syscall is slow.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::notify::*;

const WAIT: Duration = Duration::from_secs(120);

/// The step count of a STATUS= line ("STATUS=steps 1234 (…").
fn status_steps(m: &str) -> Option<u64> {
    m.strip_prefix("STATUS=steps ")?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn a_stalled_loop_stops_the_watchdog_pings_and_they_resume_with_it() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("service_notify_stall") else {
        return;
    };
    let dir = workdir("stall");
    let mut ns = NotifySocket::bind(&dir);
    let rig = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil/rsm.toml")
        .display()
        .to_string();
    // A ping every 500 ms while the loop advances.
    let mut emu = start(
        &dir,
        &ns.path,
        1_000_000,
        &[
            "--rig",
            &rig,
            "--iface",
            &iface,
            "--lockstep",
            "--levitated",
            "--lockstep-timeout-ms",
            "60000",
            "--watchdog-ms",
            "0",
            "--telemetry-every",
            "10",
        ],
    );
    let peer = Kill(
        Command::new(BIN)
            .args(["-q", "controller", "--rig", &rig, "--iface", &iface])
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn amb-hil controller"),
    );
    assert!(
        ns.wait_for("READY=1", WAIT).is_some(),
        "no READY=1; stderr:\n{}",
        stderr(&dir)
    );
    let mark = ns.seen.len();
    ns.collect_for(Duration::from_secs(3));
    let pings = ns.count_since(mark, "WATCHDOG=1");
    assert!(pings >= 2, "{pings} pings in 3 s while the loop advances");

    // Freeze the controller: the loop waits for an answer that does not come.
    signal(&peer, libc::SIGSTOP);
    // A ping for the steps made just before the freeze may still be on its way.
    ns.collect_for(Duration::from_millis(1500));
    let mark = ns.seen.len();
    ns.collect_for(Duration::from_secs(3));
    let stalled = &ns.seen[mark..];
    let pings = ns.count_since(mark, "WATCHDOG=1");
    let steps: Vec<u64> = stalled
        .iter()
        .filter_map(|(_, m)| status_steps(m))
        .collect();
    eprintln!("while stalled: {pings} pings, status steps {steps:?}");
    assert_eq!(pings, 0, "pings while the loop stalls: {stalled:?}");
    assert!(
        steps.len() >= 2,
        "the supervisor goes on reporting: {stalled:?}"
    );
    assert!(
        steps.windows(2).all(|w| w[0] == w[1]),
        "the loop made no progress: {steps:?}"
    );

    // Thaw it: the loop goes on and so do the pings.
    signal(&peer, libc::SIGCONT);
    assert!(
        ns.wait_for("WATCHDOG=1", Duration::from_secs(30)).is_some(),
        "no ping after the controller came back"
    );
    signal(&emu, libc::SIGTERM);
    assert!(ns.wait_for("STOPPING=1", WAIT).is_some(), "no STOPPING=1");
    let st = wait_exit(&mut emu, WAIT);
    assert!(st.success(), "exit {st}; stderr:\n{}", stderr(&dir));
    let s = summary(&dir);
    assert_eq!(s["ended_by"], "stopped");
    assert_eq!(
        s["lockstep_timeouts"], 0,
        "the stall was a wait, not a timeout"
    );
    let rows = whole_rows(&dir);
    assert_eq!(
        s["log"]["telemetry_rows_written"].as_u64(),
        Some(rows as u64)
    );
    assert!(steps[0] > 0 && s["steps"].as_u64().unwrap() > steps[0]);
    drop(peer);
    let _ = std::fs::remove_dir_all(&dir);
}
