//! `amb-hil run` through the binary, in real time over the in-process loopback (no CAN, no
//! controller): the run-time control socket (start a fault, trip, status — owner-only, and
//! what it did is in the summary), a rig without `[controller]` (the controller under test is
//! on the bus), a stdout that cannot be written (`/dev/full`: the summary file is there, no
//! panic), a log folder that fills up (the summary counts what was not written), the control
//! socket under idle, overlong and vanished users and an accept error, and flags that are
//! refused with one line and exit 2 (non-finite numbers, lock-step settings without
//! `--lockstep`, an overrun policy with it).

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-cli-run-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The RSM rig copied into `dir` with its DBC path made absolute, edited by `edit`.
fn rig_copy(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("hil/rsm.toml"))
        .unwrap()
        .replace(
            "../dbc/amb-hil-fd.dbc",
            &root().join("dbc/amb-hil-fd.dbc").to_string_lossy(),
        );
    let p = dir.join("rig.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The operator starts a fault and trips the supervision through the control socket while
/// the loop runs; both are in the summary with their steps. The socket is the owner's only
/// and is gone after the run.
#[test]
fn the_control_socket_starts_faults_and_trips() {
    let dir = workdir("control");
    let sc = dir.join("manual.toml");
    std::fs::write(
        &sc,
        "[scenario]\nname = \"manual\"\nduration_s = 2.5\n[speed]\nstart_hz = 0.0\n\
         [initial]\nlevitated = true\n\
         [[fault]]\nname = \"offset\"\nkind = \"sensor.offset\"\ntarget = \"sensor.upper.x\"\n\
         offset_m = 1e-5\n",
    )
    .unwrap();
    let sock = dir.join("ctl").join("rig.sock");
    let mut child = Command::new(BIN)
        .args(["-q", "run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args([
            "--iface",
            "loopback",
            "--startup-grace-s",
            "0",
            "--scenario",
        ])
        .arg(&sc)
        .arg("--control")
        .arg(&sock)
        .arg("--summary")
        .arg(dir.join("summary.json"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let stream = loop {
        if let Ok(s) = UnixStream::connect(&sock) {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no control socket");
        std::thread::sleep(Duration::from_millis(20));
    };
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&sock).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let mut w = stream.try_clone().unwrap();
    let mut r = BufReader::new(stream);
    let mut ask = |line: &str| {
        writeln!(w, "{line}").unwrap();
        let mut a = String::new();
        r.read_line(&mut a).unwrap();
        a.trim().to_string()
    };
    assert_eq!(ask("faults"), "ok: 0: offset (idle)");
    assert_eq!(ask("start offset"), "ok: start `offset` queued");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(ask("faults"), "ok: 0: offset (active)");
    assert_eq!(ask("trip"), "ok: trip queued");
    std::thread::sleep(Duration::from_millis(300));
    let status = ask("status");
    assert!(status.contains("supervisor tripped"), "{status}");
    assert!(ask("clear nope").starts_with("error: no fault"));
    let ok = child.wait().unwrap();
    assert!(ok.success(), "{ok}");
    let s = summary(&dir.join("summary.json"));
    let ev = &s["faults"]["events"][0];
    assert_eq!(
        (ev["fault"].as_u64(), ev["active"].as_bool()),
        (Some(0), Some(true)),
        "{s}"
    );
    let t = &s["supervision"]["trips"][0];
    assert_eq!(t["cause"], "operator");
    assert!(t["step"].as_u64().unwrap() > ev["step"].as_u64().unwrap());
    assert!(!sock.exists(), "the socket is removed at the end");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The emulator plays the rotor for a controller under test: a rig without `[controller]`
/// runs.
#[test]
fn a_rig_without_a_builtin_controller_runs() {
    let dir = workdir("no-controller");
    let rig = rig_copy(&dir, |t| {
        // Drop every [controller…] table, up to the next table of another section.
        let mut skip = false;
        let out: Vec<&str> = t
            .lines()
            .filter(|l| {
                let h = l.trim_start();
                if h.starts_with('[') {
                    skip = h.trim_start_matches('[').starts_with("controller");
                }
                !skip
            })
            .collect();
        let out = out.join("\n");
        assert!(
            !out.contains("[controller") && out.contains("[can]"),
            "{out}"
        );
        out
    });
    let out = Command::new(BIN)
        .args(["-q", "run", "--rig"])
        .arg(&rig)
        .args(["--iface", "loopback", "--duration", "0.05", "--summary"])
        .arg(dir.join("s.json"))
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary(&dir.join("s.json"))["steps"], 250);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A full stdout does not lose the summary and does not panic.
#[test]
fn a_full_stdout_keeps_the_summary_file() {
    let dir = workdir("dev-full");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(BIN)
        .args(["run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--duration", "0.02", "--summary"])
        .arg(dir.join("s.json"))
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("stdout"), "the lost stdout is said: {err}");
    assert_eq!(summary(&dir.join("s.json"))["steps"], 100);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Flags out of their range or in the wrong pacing mode: one line (a flag that needs another:
/// clap's block naming it), exit 2.
#[test]
fn bad_flags_are_one_line_and_exit_2() {
    for (args, says) in [
        (&["--watchdog-ms", "nan"][..], "--watchdog-ms NaN"),
        (
            &["--lockstep", "--lockstep-timeout-ms", "0"][..],
            "--lockstep-timeout-ms 0",
        ),
        (&["--lockstep-timeout-ms", "5"][..], "--lockstep"),
        (&["--lockstep", "--overrun", "skip"][..], "--overrun"),
        (&["--bias-ramp-s=-1"][..], "--bias-ramp-s -1"),
        (&["--safe-state", "drop"][..], "not a safe state"),
        (&["--release", "never"][..], "not a release policy"),
    ] {
        let out = Command::new(BIN)
            .args(["run", "--rig"])
            .arg(root().join("hil/rsm.toml"))
            .args(["--iface", "loopback", "--duration", "0.01"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        // clap's own block when a flag needs another (it names it, with the usage); else
        // one line.
        if !err.contains("the following required arguments were not provided") {
            assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        }
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

/// A closed stdout pipe (the reader went away): the run still ends with status 0, its
/// summary file written, the lost stdout said on stderr.
#[test]
fn a_closed_stdout_pipe_is_not_a_sigpipe_death() {
    let dir = workdir("closed-pipe");
    let mut child = Command::new(BIN)
        .args(["run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--duration", "0.02", "--summary"])
        .arg(dir.join("s.json"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("stdout"), "{err}");
    assert_eq!(summary(&dir.join("s.json"))["steps"], 100);
    let _ = std::fs::remove_dir_all(&dir);
}

/// ISO 14839-2 in `run`'s summary. Each sensor's `peak_displacement_m` is the largest radius
/// √(x² + y²) it read — the telemetry's largest to the last digit, as every step is a row —
/// and its zone is that peak as a fraction of C_min (the smallest touchdown clearance,
/// 250 µm) against 0.3 / 0.4 / 0.5. Without a controller no `DRIVE_CMD` sets a bias, so the
/// coils pull nothing and the vertical rotor stays centred: the sensors read their noise
/// (0.1 µm rms; peaks under 1 µm), zone A.
#[test]
fn run_reports_the_vibration_zone_of_each_sensor() {
    let dir = workdir("zones");
    let out = Command::new(BIN)
        .args(["-q", "run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--levitated", "--duration", "0.2"])
        .args(["--watchdog-ms", "0", "--startup-grace-s", "0"])
        .args(["--heartbeat-missing", "0", "--log"])
        .arg(dir.join("log"))
        .arg("--summary")
        .arg(dir.join("s.json"))
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&dir.join("s.json"));
    let c = s["clearance_m"].as_f64().unwrap();
    assert_eq!(c, 250e-6);
    let (names, cols) =
        amb_emu::telemetry::read_columns(&dir.join("log").join("telemetry.csv")).unwrap();
    let col = |n: &str| &cols[names.iter().position(|x| x == n).unwrap()];
    let peaks = s["peak_displacement_m"].as_object().unwrap();
    assert_eq!(peaks.len(), 2, "{s}");
    for (name, peak) in peaks {
        let peak = peak.as_f64().unwrap();
        let (x, y) = (
            col(&format!("sensor_{name}_x")),
            col(&format!("sensor_{name}_y")),
        );
        let logged = x
            .iter()
            .zip(y)
            .map(|(x, y)| x.hypot(*y))
            .fold(0.0, f64::max);
        assert!(
            (peak - logged).abs() <= 1e-12 * peak,
            "{name}: summary {peak} m, telemetry {logged} m"
        );
        let z = &s["vibration_zones"][name];
        let f = peak / c;
        assert!((z["fraction_of_clearance"].as_f64().unwrap() - f).abs() < 1e-12);
        let zone = match f {
            f if f < 0.3 => "A",
            f if f < 0.4 => "B",
            f if f < 0.5 => "C",
            _ => "D",
        };
        assert_eq!(z["zone"], zone, "{name}: {z}");
        assert_eq!(z["below_cd"], f < 0.5);
        assert!(peak < 1e-6 && zone == "A", "{name}: {z}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A log folder that fills up (a file size limit of 32–64 KiB, `ulimit -f 64` in the shell
/// that starts the binary, SIGXFSZ ignored so a write past it fails with EFBIG as on a full
/// disk): the summary counts what was not written, the counts add up to the rows the loop
/// made, and the file holds exactly the rows counted written. It used to say 0 rows written
/// while the file kept the rows of the block the failing write took part of.
#[test]
fn a_log_that_fills_up_is_counted_in_the_summary() {
    let dir = workdir("log-full");
    let out = Command::new("sh")
        .args([
            "-c",
            "ulimit -f 64 && trap '' XFSZ && exec \"$0\" \"$@\"",
            BIN,
        ])
        .args(["-q", "run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--duration", "0.2", "--log"])
        .arg(dir.join("log"))
        .arg("--summary")
        .arg(dir.join("s.json"))
        .stdout(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("not written"), "{err}");
    let s = summary(&dir.join("s.json"));
    let log = &s["log"];
    let n = |k: &str| log[k].as_u64().unwrap_or_else(|| panic!("log.{k}: {log}"));
    assert_eq!(n("telemetry_rows_produced"), s["steps"].as_u64().unwrap());
    assert_eq!(
        n("telemetry_rows_written") + n("telemetry_rows_not_written"),
        n("telemetry_rows_produced"),
        "{log}"
    );
    assert_eq!(
        n("telemetry_rows_not_written"),
        n("telemetry_lost") + n("telemetry_dropped")
    );
    assert!(
        n("telemetry_rows_not_written") > 0,
        "the limit was hit: {log}"
    );
    let csv = std::fs::read(dir.join("log").join("telemetry.csv")).unwrap();
    let csv_lines = csv.iter().filter(|&&b| b == b'\n').count() as u64;
    assert!(csv.is_empty() || csv.ends_with(b"\n"), "no partial row");
    assert_eq!(csv_lines.saturating_sub(1), n("telemetry_rows_written"));
    assert!(n("telemetry_rows_written") > 0, "the first rows fit: {log}");
    let traffic = std::fs::read(dir.join("log").join("traffic.log")).unwrap();
    let traffic_lines = traffic.iter().filter(|&&b| b == b'\n').count() as u64;
    assert_eq!(traffic_lines, n("traffic_lines_written"));
    assert!(n("traffic_records_not_written") > 0, "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The connection, with failure guards on its reads and writes.
fn control_client(sock: &Path) -> UnixStream {
    let s = UnixStream::connect(sock).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.set_write_timeout(Some(Duration::from_secs(10))).unwrap();
    s
}

fn control_answer(s: &UnixStream) -> String {
    let mut a = String::new();
    BufReader::new(s).read_line(&mut a).unwrap();
    a.trim_end().to_string()
}

/// Waits (a failure guard of 60 s) until the socket at `sock` answers `status`.
fn status_answered(sock: &Path) -> String {
    let t0 = Instant::now();
    loop {
        if let Ok(mut s) = UnixStream::connect(sock) {
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            if writeln!(s, "status").is_ok() {
                return control_answer(&s);
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no control socket");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// What was measured against the control socket while the loop ran: idle connections left
/// `status` unanswered, one 4 MiB line without a newline closed the channel for the rest of
/// the run, and nothing was said. Now idle clients leave room for a `status`, the long line
/// is refused and the next client served, and a removed socket file is created again with
/// an ERROR in the log.
#[test]
fn the_control_socket_survives_its_users_while_the_loop_runs() {
    let dir = workdir("control-survives");
    let sock = dir.join("ctl").join("rig.sock");
    let child = Command::new(BIN)
        .args(["run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--duration", "6", "--control"])
        .arg(&sock)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(status_answered(&sock).starts_with("ok: steps"));
    let idle: Vec<UnixStream> = (0..7).map(|_| control_client(&sock)).collect();
    let mut s = control_client(&sock);
    writeln!(s, "status").unwrap();
    assert!(control_answer(&s).starts_with("ok: steps"));
    drop((idle, s));
    let long = control_client(&sock);
    let mut w = long.try_clone().unwrap();
    let writer = std::thread::spawn(move || w.write_all(&vec![b'a'; 4 << 20]).is_err());
    assert_eq!(
        control_answer(&long),
        "error: a line longer than 4096 bytes; closing"
    );
    drop(long);
    assert!(writer.join().unwrap(), "the server closed its end");
    assert!(status_answered(&sock).starts_with("ok: steps"));
    std::fs::remove_file(&sock).unwrap();
    assert!(status_answered(&sock).starts_with("ok: steps"));
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.lines().any(
            |l| l.contains("ERROR") && l.contains("its socket file is gone; creating it again")
        ),
        "{err}"
    );
    assert!(!sock.exists(), "the socket is removed at the end");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Sets the soft limit of open files of process `pid` (`prlimit(2)`), returns the old one.
fn set_open_files_limit(pid: u32, soft: u64) -> libc::rlimit {
    let mut old = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `old` is a valid out-pointer; reading it first gives the hard limit to keep.
    let got = unsafe { libc::prlimit(pid as i32, libc::RLIMIT_NOFILE, std::ptr::null(), &mut old) };
    assert_eq!(got, 0, "prlimit: {}", std::io::Error::last_os_error());
    let new = libc::rlimit {
        rlim_cur: soft,
        rlim_max: old.rlim_max,
    };
    // SAFETY: `new` is a valid limit of the process.
    let set = unsafe { libc::prlimit(pid as i32, libc::RLIMIT_NOFILE, &new, std::ptr::null_mut()) };
    assert_eq!(set, 0, "prlimit: {}", std::io::Error::last_os_error());
    old
}

/// An accept that fails (the process ran out of file descriptors: its limit lowered while it
/// runs, then clients connect until `accept` says EMFILE) is logged as an ERROR and the
/// listener is created again; once descriptors are free the socket answers.
#[test]
fn an_accept_error_is_logged_and_the_socket_created_again() {
    let dir = workdir("control-accept-error");
    let sock = dir.join("ctl").join("rig.sock");
    let mut child = Command::new(BIN)
        .args(["run", "--rig"])
        .arg(root().join("hil/rsm.toml"))
        .args(["--iface", "loopback", "--duration", "8", "--control"])
        .arg(&sock)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(status_answered(&sock).starts_with("ok: steps"));
    let fds = std::fs::read_dir(format!("/proc/{}/fd", child.id()))
        .unwrap()
        .count() as u64;
    let old = set_open_files_limit(child.id(), fds + 2);
    let mut clients = Vec::new();
    let refused = (0..64).any(|_| match UnixStream::connect(&sock) {
        Ok(s) => {
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            let mut w = s.try_clone().unwrap();
            // A connection left in the backlog of the failed listener is reset or ended.
            let mut a = String::new();
            let answered = writeln!(w, "status").is_ok()
                && BufReader::new(&s).read_line(&mut a).is_ok_and(|n| n > 0);
            clients.push(s);
            !answered
        }
        Err(_) => true,
    });
    assert!(refused, "the descriptors never ran out");
    drop(clients);
    set_open_files_limit(child.id(), old.rlim_cur);
    assert!(status_answered(&sock).starts_with("ok: steps"));
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.lines().any(|l| l.contains("ERROR")
            && l.contains("accept failed")
            && l.contains("creating it again")),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
