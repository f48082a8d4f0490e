//! `--http` from the command line: `demo --live` prints its URL and ends with SIGTERM;
//! `commission` and `rehearse` serve the panel while they run; a service's journal gets the
//! URL without its token; a non-loopback address is refused before anything runs.

mod common;

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{amb, fresh_dir};
use common::http;

/// A free loopback port (bound, then let go).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .arg("-q")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The first stdout line that starts with `panel:`.
fn panel_line(child: &mut Child) -> String {
    let out = child.stdout.take().unwrap();
    let mut lines = BufReader::new(out).lines();
    loop {
        let line = lines
            .next()
            .expect("the panel line before the end of stdout")
            .unwrap();
        if line.starts_with("panel:") {
            // Keep the rest of stdout drained so the child never blocks on it.
            std::thread::spawn(move || for _ in lines {});
            return line;
        }
    }
}

fn wait(mut child: Child, limit: Duration) -> (i32, String) {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            let mut err = String::new();
            let _ = std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err);
            return (s.code().unwrap_or(-1), err);
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            panic!("did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn demo_live_prints_its_url_serves_and_ends_on_sigterm() {
    let dir = fresh_dir("http", "live");
    let port = free_port().to_string();
    let addr = format!("127.0.0.1:{port}");
    let mut child = spawn(&[
        "demo",
        "--live",
        "--http",
        &addr,
        "--out",
        dir.to_str().unwrap(),
    ]);
    let line = panel_line(&mut child);
    let (a, token) = http::parse_panel_line(&line).unwrap_or_else(|| panic!("{line}"));
    assert_eq!(a.to_string(), addr);
    assert_eq!(token.len(), 64);
    let (c, rig) = http::get_json(a, "/api/rig");
    assert_eq!(c, 200);
    assert_eq!(rig["scenario"], "demo-live");
    assert_eq!(rig["faults"].as_array().unwrap().len(), 3, "{rig}");
    // The loop runs in real time until told.
    let t = Instant::now();
    while http::get_json(a, "/api/status").1["step"]
        .as_u64()
        .unwrap_or(0)
        < 100
    {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the loop did not run"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let (code, err) = wait(child, Duration::from_secs(30));
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("summary.json").exists());
    assert!(
        !dir.join("telemetry.csv").exists(),
        "a live demo records no telemetry"
    );
    assert!(!err.contains(&token), "the token is never logged");
}

#[test]
fn commission_and_rehearse_serve_the_panel_while_they_run() {
    let dir = fresh_dir("http", "commission");
    let port = free_port().to_string();
    let addr = format!("127.0.0.1:{port}");
    let mut child = spawn(&[
        "commission",
        "lift-off",
        "--rig",
        "hil/rsm.toml",
        "--iface",
        "loopback",
        "--lockstep",
        "--out",
        dir.to_str().unwrap(),
        "--http",
        &addr,
    ]);
    let (a, _) = http::parse_panel_line(&panel_line(&mut child)).unwrap();
    let (c, rig) = http::get_json(a, "/api/rig");
    assert_eq!((c, rig["rig"].as_str()), (200, Some("rsm")), "{rig}");
    let (code, err) = wait(child, Duration::from_secs(300));
    assert_eq!(code, 0, "{err}");

    let dir = fresh_dir("http", "rehearse");
    let port = free_port().to_string();
    let addr = format!("127.0.0.1:{port}");
    let mut child = spawn(&[
        "rehearse",
        "--iface",
        "loopback",
        "--scenarios",
        "hil/scenarios/faults/controller.toml",
        "--out",
        dir.to_str().unwrap(),
        "--http",
        &addr,
    ]);
    let (a, _) = http::parse_panel_line(&panel_line(&mut child)).unwrap();
    let (c, faults) = http::get_json(a, "/api/faults");
    assert_eq!(c, 200);
    assert!(!faults.as_array().unwrap().is_empty(), "{faults}");
    let (code, err) = wait(child, Duration::from_secs(600));
    assert_eq!(code, 0, "{err}");
}

/// Under systemd, stdout is the journal: the URL goes there without its token, and names
/// the token file instead (`$JOURNAL_STREAM` = the device and inode of stdout).
#[test]
fn the_journal_gets_the_url_without_the_token() {
    use std::os::unix::fs::MetadataExt;
    let dir = fresh_dir("http", "journal");
    let log = dir.join("stdout");
    let file = std::fs::File::create(&log).unwrap();
    let m = file.metadata().unwrap();
    let port = free_port().to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args([
            "demo",
            "--live",
            "--http",
            &format!("127.0.0.1:{port}"),
            "--out",
        ])
        .arg(&dir)
        .env("JOURNAL_STREAM", format!("{}:{}", m.dev(), m.ino()))
        .env("RUNTIME_DIRECTORY", &dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(file)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let token_file = dir.join("rsm.http-token");
    let t = Instant::now();
    let line = loop {
        let text = std::fs::read_to_string(&log).unwrap();
        if let Some(l) = text.lines().find(|l| l.starts_with("panel:")) {
            break l.to_string();
        }
        assert!(t.elapsed() < Duration::from_secs(60), "no panel line");
        std::thread::sleep(Duration::from_millis(50));
    };
    let token = std::fs::read_to_string(&token_file).unwrap();
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&token_file).unwrap().permissions().mode() & 0o777;
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
    assert!(!line.contains(&token), "{line}");
    assert!(line.contains("rsm.http-token"), "{line}");
    assert_eq!(mode, 0o600);
    assert!(!token_file.exists(), "the token file goes with the run");
}

#[test]
fn a_remote_address_is_refused_before_anything_runs() {
    let (code, _, err) = amb(&["demo", "--live", "--http", "0.0.0.0:8686"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--http-allow-remote"), "{err}");
    let (code, _, err) = amb(&["run", "--rig", "hil/rsm.toml", "--http", "nowhere"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--http nowhere"), "{err}");
}
