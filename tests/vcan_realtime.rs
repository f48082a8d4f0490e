//! The real-time mode of `amb-hil run` (absolute deadlines, not lock-step) over a real
//! virtual CAN interface, at a relaxed rate: 2 kHz instead of the rig's 5 kHz, the emulator
//! and the simulated controller (`amb-hil controller --rate 2000`) as two processes answering
//! each other asynchronously. (Not 500 Hz: the RSM rig's control law does not hold the rotor
//! at 500 Hz, nor at 1 kHz — offline, `amb-hil simulate --set loop.rate_hz=500` of the same
//! lift-off diverges to the sensor range, 1 kHz leaves 0.34 mm of whirl, 2 kHz holds it within
//! 9 µm; a rate the physics needs, not one the runtime does.) Inside user-mode Linux every system call costs ~100 µs and the
//! machine is shared, so nothing here asserts a wall-clock figure: the run completes its
//! duration, the controller's commands are applied (it lifts the rotor off and holds it
//! centred), the loop delay τ is measured, no trip, and the latency and overrun figures are
//! in the summary (printed, for the record). Needs vcan0 (see `tests/common`); run through
//! `hil/vcan-test` or `hil/test`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use amb_emu::telemetry::read_columns;

const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");
/// Bound of every process wait.
const WAIT: Duration = Duration::from_secs(120);
/// The relaxed loop rate, Hz (both processes; see the module doc for why not lower).
const RATE: &str = "2000";
/// The watchdog and the heartbeat timeout, relaxed from 20 ms and 5 × 10 ms to 250 ms: inside
/// user-mode Linux on a shared machine a process wakes up tens of milliseconds late now and
/// then (measured while builds ran: latency p99 and max 26.8 ms, commands up to 24 periods
/// old), and with the default 20 ms the watchdog tripped three times in a 3 s run (500 Hz,
/// `--overrun count`) on those stalls — a correct decision in loop time (`count` runs the
/// missed periods back to back while the controller process waits for the CPU), but about the
/// VM, not about the real-time path. The watchdog in real time is `tests/runtime_realtime.rs`.
const SUPERVISION: [&str; 4] = ["--watchdog-ms", "250", "--heartbeat-missing", "25"];
/// Missed deadlines are skipped (as cyclictest does), not run back to back: with `count`, a
/// stall of the VM (up to 1.4 s measured with a release build running beside it) is followed
/// by hundreds of periods at full speed that the controller process has no CPU to answer,
/// and loop time races ahead of it. With `skip` each period that runs had its deadline, so
/// the controller had its period to answer. The policies themselves are tested on the manual
/// clock (`tests/runtime_realtime.rs`).
const OVERRUN: [&str; 2] = ["--overrun", "skip"];

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn rig_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

/// From rest on the touchdown bearings (coils off), 3 s at 2 kHz in real time: the
/// controller's 1 s bias ramp lifts the rotor off, then it levitates. The command answering
/// sensor frame k is applied at step k + 1 when it arrives within the period, as in
/// lock-step; later, as many periods later (the summary's `command_age_periods_max`).
///
/// Asserted: `ended_by` duration with all 6000 steps; real time (`lockstep` false) at 2 kHz,
/// missed deadlines skipped (`OVERRUN`);
/// τ measured for most periods; no trip (with the watchdog relaxed for the VM: `SUPERVISION`); every sensor within ±50 µm over the last second, no contact at the end
/// and the bias lifted (commands applied); a latency sample per period and the overrun count
/// in the summary. Not asserted: how large latency, τ or overruns are.
#[test]
fn real_time_at_2_khz_with_the_controller_as_its_own_process() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_realtime") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("amb-hil-vcan-realtime-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sc = dir.join("lift-off.toml");
    std::fs::write(
        &sc,
        "[scenario]\nname = \"rt-lift-off\"\nduration_s = 3.0\n[initial]\nlevitated = false\n",
    )
    .unwrap();
    let _peer = Kill(
        Command::new(BIN)
            .args(["-q", "controller", "--rig"])
            .arg(rig_path())
            .args(["--iface", &iface, "--rate", RATE, "--lift-off"])
            .args(["--idle-exit-s", "20"])
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn amb-hil controller"),
    );
    let stderr = std::fs::File::create(dir.join("emulator.stderr")).unwrap();
    let mut emu = Kill(
        Command::new(BIN)
            .args(["run", "--rig"])
            .arg(rig_path())
            .args(["--iface", &iface, "--rate", RATE, "--scenario"])
            .arg(&sc)
            .args(SUPERVISION)
            .args(OVERRUN)
            .arg("--log")
            .arg(&dir)
            .arg("--summary")
            .arg(dir.join("summary.json"))
            .stdout(Stdio::null())
            .stderr(stderr)
            .spawn()
            .expect("spawn amb-hil run"),
    );
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = emu.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < WAIT,
            "amb-hil run still running after {WAIT:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let log = std::fs::read_to_string(dir.join("emulator.stderr")).unwrap_or_default();
    assert!(status.success(), "amb-hil run failed: {status}\n{log}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let (lat, tau, cmp) = (
        &s["latency_us"],
        &s["loop_delay"]["tau_us"],
        &s["compute_us"],
    );
    eprintln!(
        "real time over {iface} at {RATE} Hz: {} steps in {:.2} s wall; latency min {} mean {:.1} \
         p99 {} p99.9 {} max {} µs; overruns {} (periods skipped {}); compute mean {:.1} p99 {} µs; τ mean {:.0} \
         p99 {} max {} µs ({} samples), command age ≤ {} periods; frames in {} out {}; trips {}",
        s["steps"],
        s["wall_s"].as_f64().unwrap(),
        lat["min"],
        lat["mean"].as_f64().unwrap(),
        lat["p99"],
        lat["p999"],
        lat["max"],
        s["overruns"],
        s["skipped_periods"],
        cmp["mean"].as_f64().unwrap(),
        cmp["p99"],
        tau["mean"].as_f64().unwrap(),
        tau["p99"],
        tau["max"],
        tau["count"],
        s["loop_delay"]["command_age_periods_max"],
        s["frames_in"],
        s["frames_out"],
        s["watchdog_trips"],
    );
    // The run completed its duration, in real time at the rate asked for.
    assert_eq!(s["ended_by"], "duration", "{s}");
    assert_eq!(s["steps"], 6000);
    assert_eq!(s["lockstep"], false);
    assert_eq!(s["rate_hz"], 2000.0);
    assert!(s["wall_s"].as_f64().unwrap() >= 2.9, "{}", s["wall_s"]);
    // τ measured: for most sensor frames an answer came back (one that comes after the next
    // frame left still counts; a frame whose answer never came does not).
    let tau_n = tau["count"].as_u64().unwrap();
    assert!(tau_n >= 3000, "τ measured for {tau_n} of 6000 frames");
    assert!(tau["mean"].as_f64().unwrap() > 0.0, "{tau}");
    // No trip with the watchdog and heartbeat given the VM's stalls (see `SUPERVISION`).
    assert_eq!(s["watchdog_trips"], 0, "{}\n{log}", s["supervision"]);
    assert_eq!(s["supervision"]["state_end"], "armed");
    // Latency and overruns reported: one wake-up per period but the last.
    assert!(lat["count"].as_u64().unwrap() >= 5999, "{lat}");
    assert!(s["overruns"].is_u64());
    // The commands were applied: lifted off, centred, off the touchdown bearings.
    assert_eq!(s["touchdown_mask_end"], 0, "{s}");
    let (names, cols) = read_columns(&dir.join("telemetry.csv")).unwrap();
    let col = |n: &str| &cols[names.iter().position(|h| h == n).expect(n)];
    let time = col("time");
    for sensor in ["lower_x", "lower_y", "upper_x", "upper_y"] {
        let c = col(&format!("sensor_{sensor}"));
        let worst = time
            .iter()
            .zip(c.iter())
            .filter(|(t, _)| **t >= 2.0)
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 50e-6,
            "sensor {sensor}: |x| up to {worst} m after 2 s"
        );
    }
    let bias = col("bias_lower");
    assert_eq!(bias[0], 0.0, "the bias ramp starts from 0 A");
    assert!(
        *bias.last().unwrap() > 1.0,
        "bias at the end {} A",
        bias.last().unwrap()
    );
    assert!(col("command_upper_x").iter().any(|c| *c != 0.0));
    let _ = std::fs::remove_dir_all(&dir);
}
