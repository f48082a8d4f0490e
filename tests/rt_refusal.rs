//! `amb-hil run --rt-priority` without the rights to it: the binary runs under `prlimit`
//! (RLIMIT_MEMLOCK 64 KiB, RLIMIT_RTPRIO 0) and, when the test runs as root, `setpriv` with
//! CAP_SYS_NICE and CAP_IPC_LOCK dropped from the bounding set. The run goes on and says once
//! which capability and which limit are missing; with `--require-rt` it is refused with that
//! same text as its one error line (exit 1).

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");

fn have(tool: &str) -> bool {
    Command::new(tool).arg("--version").output().is_ok()
}

/// The command line that runs `amb-hil ARGS` without the real-time rights; None: skip.
fn unprivileged(args: &[&str]) -> Option<Output> {
    if !(have("prlimit") && have("setpriv")) {
        let why = "SKIPPED: rt_refusal: prlimit/setpriv (util-linux) are missing";
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{why}");
        eprintln!("{why}");
        return None;
    }
    let rig = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
    let mut c = Command::new("prlimit");
    c.args(["--memlock=65536:65536", "--rtprio=0:0"]);
    // SAFETY: plain system call.
    if unsafe { libc::geteuid() } == 0 {
        c.args([
            "setpriv",
            "--inh-caps=-all",
            "--bounding-set=-sys_nice,-ipc_lock",
            "--",
        ]);
    }
    c.arg(BIN)
        .args(["run", "--rig"])
        .arg(&rig)
        .args(["--iface", "loopback", "--levitated", "--rate", "1000"])
        .args(["--duration", "0.2", "--rt-priority", "50"])
        .args(args);
    Some(c.output().expect("run prlimit"))
}

#[test]
fn a_refused_real_time_set_up_names_what_is_missing_once() {
    let Some(out) = unprivileged(&[]) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("real-time set-up not permitted"))
        .collect();
    assert_eq!(warnings.len(), 1, "said once: {err}");
    let w = warnings[0];
    for what in [
        "missing CAP_IPC_LOCK",
        "RLIMIT_MEMLOCK is 64 KiB",
        "missing CAP_SYS_NICE",
        "RLIMIT_RTPRIO is 0 < 50",
    ] {
        assert!(w.contains(what), "`{what}` not in: {w}");
    }
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["rt"]["fifo_priority"], serde_json::Value::Null);
    assert_eq!(s["rt"]["memory_locked"], false);
}

#[test]
fn require_rt_refuses_the_run_with_the_same_reasons() {
    let Some(out) = unprivileged(&["--require-rt"]) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.starts_with("amb-hil: error: --require-rt"), "{last}");
    assert!(
        last.contains("missing CAP_SYS_NICE") && last.contains("missing CAP_IPC_LOCK"),
        "{last}"
    );
}
