//! The C reference client (`examples/c-client/amb_client.c`, plain C99 on SocketCAN, written
//! from `docs/interface.md`) built with the system C compiler and run over vcan0 against
//! `amb-hil run --lockstep` on `hil/rsm.toml`: the second client of the interface, independent
//! of the Rust peer, so a rule the document leaves out shows as a failure here.
//!
//! The client is compiled by every `cargo test` run (also where vcan0 is missing or the vcan
//! tests are deferred): warnings are errors, so the example cannot rot. The vcan runs reuse
//! that binary (inside user-mode Linux nothing is compiled).

#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use vcan_procs::{bus, emulator, lift_off, repo, workdir, Kill, RATE_HZ};

/// The client's source.
fn source() -> PathBuf {
    repo("examples/c-client/amb_client.c")
}

/// Compiles the client with `cc -std=c99 -Wall -Wextra -Werror` into the target's test
/// directory, unless a binary newer than the source is there already. Returns its path.
fn build_client() -> PathBuf {
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("c-client");
    std::fs::create_dir_all(&out_dir).unwrap();
    let bin = out_dir.join("amb_client");
    let src = source();
    let newer = |a: &Path, b: &Path| -> bool {
        let m = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        matches!((m(a), m(b)), (Some(x), Some(y)) if x >= y)
    };
    if newer(&bin, &src) {
        return bin;
    }
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let tmp = out_dir.join(format!("amb_client.{}", std::process::id()));
    let out = Command::new(&cc)
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&tmp)
        .arg(&src)
        .arg("-lm")
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler `{cc}`: {e}"));
    assert!(
        out.status.success(),
        "{cc} failed on {}:\n{}",
        src.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    // Atomic replace: a concurrent test binary never runs a half-written client.
    std::fs::rename(&tmp, &bin).unwrap();
    bin
}

/// The counters of the client's last line (`amb_client: answered=N …`).
fn client_counters(text: &str) -> std::collections::HashMap<String, i64> {
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with("amb_client:"))
        .unwrap_or_else(|| panic!("no counter line from the C client:\n{text}"));
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.parse().unwrap()))
        .collect()
}

/// Starts the client on `iface` with `extra` arguments, stdout and stderr to files in `dir`.
fn start_client(iface: &str, dir: &Path, extra: &[&str]) -> Kill {
    let bin = build_client();
    let child = Command::new(bin)
        .arg(iface)
        .args(["--idle-exit-s", "20"])
        .args(extra)
        .stdout(std::fs::File::create(dir.join("client.stdout")).unwrap())
        .stderr(std::fs::File::create(dir.join("client.stderr")).unwrap())
        .stdin(Stdio::null())
        .spawn()
        .expect("spawn the C client");
    Kill(child)
}

/// Stops the client (SIGTERM: it prints its counters and exits 0); returns its output.
fn stop_client(mut c: Kill, dir: &Path) -> (String, String) {
    c.signal(libc::SIGTERM);
    let status = c.wait_exit("the C client after SIGTERM");
    let out = std::fs::read_to_string(dir.join("client.stdout")).unwrap();
    let err = std::fs::read_to_string(dir.join("client.stderr")).unwrap();
    assert!(status.success(), "the C client: {status}\n{out}\n{err}");
    (out, err)
}

/// The client compiles warning-free as C99 with the system compiler.
#[test]
fn the_c_client_compiles_as_c99_without_warnings() {
    let bin = build_client();
    assert!(bin.is_file());
}

/// The C client lifts the RSM rotor off (its own bias ramp, 0.5 s) and holds it (PD with integral
/// action against the amplifier's dead space, ICD §7): over the
/// last half second of 1.2 s every sensor reads within ±20 µm; the supervisor armed it and
/// never tripped; every receive counter of the emulator but `accepted` is zero (no bad kind,
/// length, CRC, counter gap or duplicate, no command out of the amplifier's range); the
/// client rejected nothing, answered each step once (frame 0 is re-sent until answered: the
/// repeats are not answered) and read the emulator's rate from `EMU_STATUS` (5000 Hz, its
/// own). The bias it commanded reached the nominal 3 A.
#[test]
fn the_c_client_lifts_off_and_holds_the_rsm_rotor_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("c client") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("c-client");
    let sc = lift_off(&dir, 1.2, "");
    let client = start_client(&iface, &dir, &[]);
    // Lock-step exact: every step waits for its answer (the timeout, 1 s, is for a gone
    // controller).
    let o = emulator(&iface, &dir, &sc, &[]).finish();
    let (out, err) = stop_client(client, &dir);
    let steps = (1.2 * RATE_HZ) as u64;
    o.check_bookkeeping(steps);
    let s = &o.s;
    assert_eq!(s["watchdog_trips"], 0, "{s}");
    assert_eq!(s["supervision"]["state_end"], "armed", "{s}");
    let rx = s["rx"].as_object().unwrap();
    // One CTRL_LOOP per step, a DRIVE_CMD and a heartbeat every 50.
    assert!(
        rx["accepted"].as_u64().unwrap() >= steps + 2 * (steps / 50),
        "{rx:?}"
    );
    for (k, v) in rx {
        if k != "accepted" {
            assert_eq!(v, 0, "rx.{k} = {v}: {rx:?}");
        }
    }
    let from = steps - (0.5 * RATE_HZ) as u64;
    let rows = o.rows(from, steps + 1);
    assert!(!rows.is_empty());
    for name in [
        "sensor_upper_x",
        "sensor_upper_y",
        "sensor_lower_x",
        "sensor_lower_y",
    ] {
        let col = o.col(name);
        let peak = rows.iter().map(|&k| col[k].abs()).fold(0.0, f64::max);
        eprintln!("{name}: peak {:.2} µm over the last 0.5 s", peak * 1e6);
        assert!(peak <= 20e-6, "{name}: {:.2} µm", peak * 1e6);
    }
    for name in ["bias_upper", "bias_lower"] {
        let b = o.col(name)[*rows.last().unwrap()];
        assert!((b - 3.0).abs() < 1e-9, "{name} = {b} A");
    }
    let touch = o.col("touchdown");
    assert!(rows.iter().all(|&k| touch[k] == 0.0), "touchdown contact");
    let c = client_counters(&out);
    assert_eq!(c["rejected"], 0, "{out}{err}");
    assert_eq!(c["rate_mismatch"], 0, "{out}{err}");
    assert_eq!(c["emulator_rate_hz"], RATE_HZ as i64, "{out}");
    assert_eq!(
        c["emulator_interface_major"],
        i64::from(amb_can::version::INTERFACE.major),
        "EMU_STATUS page 4: {out}"
    );
    // Steps 0 … steps are sent (the last one after the last step); each answered once.
    let answered = c["answered"];
    assert!(
        (steps as i64..=steps as i64 + 1).contains(&answered),
        "one answer per step: {out}"
    );
    assert_eq!(c["state"], 2, "levitating: {out}");
    assert!(c["status"] > 0, "{out}");
}

/// The rate is part of the contract, and both ends say it: the emulator runs at 2500 Hz
/// (`--rate 2500`, warned against: the rig's controller assumes 5000 Hz) while the C client
/// is built for 5000 Hz. The client reads `EMU_STATUS.LoopRate` = 2500, says so and does not
/// control (heartbeat state 4, zero currents); the emulator reads the client's
/// `CTRL_HEARTBEAT.LoopRate` = 5000, logs the mismatch once and counts every heartbeat
/// (`supervision.rate_mismatches` > 0, `controller_rate_hz` 5000).
#[test]
fn a_client_at_another_rate_is_detected_at_both_ends_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("c client rate") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("c-client-rate");
    let sc = lift_off(&dir, 0.2, "");
    let client = start_client(&iface, &dir, &[]);
    let o = emulator(&iface, &dir, &sc, &["--rate", "2500"]).finish();
    let (out, err) = stop_client(client, &dir);
    let s = &o.s;
    assert_eq!(s["supervision"]["controller_rate_hz"], 5000.0, "{s}");
    assert!(
        s["supervision"]["rate_mismatches"].as_u64().unwrap() > 0,
        "{s}"
    );
    assert_eq!(o.logged("rate mismatch").len(), 1, "logged once");
    assert_eq!(
        o.logged("--rate 2500 Hz differs from the rig's 5000 Hz")
            .len(),
        1
    );
    let c = client_counters(&out);
    assert!(c["rate_mismatch"] > 0, "{out}");
    assert_eq!(c["emulator_rate_hz"], 2500, "{out}");
    assert_eq!(c["state"], 4, "fault: {out}");
    assert!(
        err.contains("rate mismatch: the emulator runs at 2500 Hz"),
        "{err}"
    );
    // It commanded nothing: no control current, no bias once it knew.
    let bias = o.col("bias_upper");
    assert_eq!(*bias.last().unwrap(), 0.0);
}

/// The same with the Rust peer: `amb-hil controller` on the rig (5000 Hz) against `run --rate
/// 2500` — it logs the mismatch, answers with zero currents, and the emulator reports it.
#[test]
fn the_rust_peer_at_another_rate_is_detected_at_both_ends_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("peer rate") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("peer-rate");
    let sc = lift_off(&dir, 0.2, "");
    let o = vcan_procs::run(&iface, &dir, &sc, &["--rate", "2500"], &["--lift-off"]);
    let s = &o.s;
    assert_eq!(s["supervision"]["controller_rate_hz"], 5000.0, "{s}");
    assert!(
        s["supervision"]["rate_mismatches"].as_u64().unwrap() > 0,
        "{s}"
    );
    let stopped = o.controller_stopped();
    assert!(
        stopped["fields"]["rate_mismatch"].as_u64().unwrap() > 0,
        "{stopped}"
    );
    let log = std::fs::read_to_string(o.dir.join("controller.log")).unwrap();
    assert!(
        log.contains("rate mismatch: the emulator runs at 2500 Hz"),
        "{log}"
    );
}
