//! The runtime over a real virtual CAN interface, in lock-step (virtual time: inside user-mode
//! Linux every CAN write + read costs ~100 µs, so nothing here depends on wall-clock speed).
//! Each test spawns the `amb-hil run` emulator and the `amb-hil controller` peer as separate
//! processes on the same interface and reads back their summary and telemetry. The tests share
//! the bus, so they run one at a time (a mutex); every wait is bounded.
//!
//! (a) lift-off from rest (coils off) to centred levitation;
//! (b) run-up to 25 Hz (at 5 Hz/s, shortened from the rig's 1 Hz/s) without touchdown contact;
//! (c) the same rig and scenario offline (`sim::Simulation`) and over vcan0 give the same
//!     traces within a tolerance the DBC resolution implies;
//! (d) the peer killed mid-run: the watchdog trips, the safe state is applied, the rotor lands
//!     on the touchdown bearings; all in the log and the summary.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use amb_emu::telemetry::read_columns;
use amb_rig::config::load_rig;
use amb_rig::scenario::Scenario;
use amb_studies::sim::Simulation;

static BUS: Mutex<()> = Mutex::new(());
const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");
/// Bound of every process wait (UML is slow, the machine may be loaded).
const WAIT: Duration = Duration::from_secs(300);

fn rig_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-vcan-rt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn peer(iface: &str, extra: &[&str], stdout: Stdio) -> Kill {
    let rig = rig_path();
    let mut c = Command::new(BIN);
    c.args(["-q", "controller", "--rig"])
        .arg(&rig)
        .args(["--iface", iface, "--idle-exit-s", "20"])
        .args(extra)
        .stdout(stdout)
        .stderr(Stdio::inherit());
    Kill(c.spawn().expect("spawn amb-hil controller"))
}

fn emulator(iface: &str, dir: &Path, scenario: &Path, extra: &[&str]) -> Kill {
    let rig = rig_path();
    let stderr = std::fs::File::create(dir.join("emulator.stderr")).unwrap();
    let mut c = Command::new(BIN);
    c.args(["run", "--rig"])
        .arg(&rig)
        .args(["--iface", iface, "--lockstep", "--scenario"])
        .arg(scenario)
        .arg("--log")
        .arg(dir)
        .arg("--summary")
        .arg(dir.join("summary.json"))
        .args(extra)
        .stdout(Stdio::null())
        .stderr(stderr);
    Kill(c.spawn().expect("spawn amb-hil run"))
}

fn wait_ok(k: &mut Kill, dir: &Path) -> serde_json::Value {
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = k.0.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < WAIT, "emulator still running after {WAIT:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    let err = std::fs::read_to_string(dir.join("emulator.stderr")).unwrap_or_default();
    assert!(status.success(), "amb-hil run failed: {status}\n{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    eprintln!(
        "steps {} in {:.2} s wall: {:.0} steps/s (lock-step over vcan), tau mean {} µs",
        s["steps"],
        s["wall_s"].as_f64().unwrap(),
        s["steps_per_s"].as_f64().unwrap(),
        s["loop_delay"]["tau_us"]["mean"]
    );
    s
}

struct Traces {
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
}

impl Traces {
    fn read(dir: &Path) -> Traces {
        let (names, cols) = read_columns(&dir.join("telemetry.csv")).unwrap();
        Traces { names, cols }
    }
    fn col(&self, n: &str) -> &[f64] {
        let i = self
            .names
            .iter()
            .position(|h| h == n)
            .unwrap_or_else(|| panic!("no column {n}"));
        &self.cols[i]
    }
    fn sensors(&self) -> Vec<&[f64]> {
        ["lower_x", "lower_y", "upper_x", "upper_y"]
            .iter()
            .map(|s| self.col(&format!("sensor_{s}")))
            .collect()
    }
}

/// The control-current change one flipped 0.05 µm sensor count makes through the damping
/// term of the rig's linear law, c·LSB·rate/k_i, A.
fn count_flip_a() -> f64 {
    let rig = load_rig(&rig_path(), &[]).unwrap();
    let plant = rig.plant_config().unwrap();
    let c = match rig.controller.as_ref().map(|c| c.law) {
        Some(amb_core::control::Law::Linear {
            damping_n_s_per_m, ..
        }) => damping_n_s_per_m,
        other => panic!("the parity test assumes the linear law: {other:?}"),
    };
    let ki = plant
        .bearings
        .iter()
        .find_map(|b| match b.kind {
            amb_core::plant::bearing::BearingKind::Amb(m) => Some(m.current_gain_n_per_a()),
            _ => None,
        })
        .unwrap();
    c * 0.05e-6 * rig.loop_rate_hz / ki
}

/// (a) From rest to centred levitation: the vertical rotor with its coils off rests where the
/// static balance puts it (`Plant::settle`: centred, its only equilibrium with no radial
/// load); the controller's bias ramp starts from zero current; after the 1 s ramp and 1 s
/// more, every sensor within ±(10 µm + 2·x*) over the last 0.5 s and no contact at the end,
/// x* = k_i·D/k the largest offset the rig's dead space D on the command allows (inside it
/// no control current flows and the rotor drifts on the magnets' negative stiffness until
/// the command leaves it; 24 µm at the lower AMB of hil/rsm.toml).
#[test]
fn lift_off_from_the_touchdown_bearings_to_centred_levitation() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("lift_off") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = workdir("lift-off");
    let sc = write(
        &dir,
        "lift-off.toml",
        "[scenario]\nname = \"lift-off\"\nduration_s = 2.0\n[initial]\nlevitated = false\n",
    );
    let _p = peer(&iface, &["--lift-off"], Stdio::null());
    let mut e = emulator(&iface, &dir, &sc, &[]);
    let s = wait_ok(&mut e, &dir);
    assert_eq!(s["steps"], 10_000);
    assert_eq!(s["lockstep_timeouts"], 0);
    assert_eq!(s["watchdog_trips"], 0);
    assert_eq!(s["telemetry_dropped"], 0);
    assert_eq!(s["touchdown_mask_end"], 0);
    let t = Traces::read(&dir);
    let y0 = t.col("sensor_lower_y")[0];
    assert!(y0.abs() < 1e-6, "starts at rest, centred: lower y {y0} m");
    assert_eq!(t.col("bias_lower")[0], 0.0, "the bias ramp starts from 0 A");
    let time = t.col("time");
    let x_star = common::rig::dead_space_offset_m(&rig_path());
    for (k, c) in t.sensors().iter().enumerate() {
        let worst = time
            .iter()
            .zip(c.iter())
            .filter(|(t, _)| **t >= 1.5)
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 10e-6 + 2.0 * x_star,
            "sensor {k}: |x| up to {worst} m after 1.5 s (x* = {x_star} m)"
        );
    }
}

/// (b) Run-up 0 → 25 Hz at 5 Hz/s (the rig's drive limit raised from 1 to 5 Hz/s to keep the
/// test short), 0.5 s hold: no touchdown contact, within ±50 µm, at 25 Hz at the end.
#[test]
fn run_up_to_25_hz_stays_levitated() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("run_up") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = workdir("run-up");
    let sc = write(
        &dir,
        "run-up.toml",
        "[scenario]\nname = \"run-up\"\nduration_s = 5.5\n[speed]\nstart_hz = 0.0\n\
         [[speed.segment]]\nto_hz = 25.0\nrate_hz_per_s = 5.0\nhold_s = 0.5\n\
         [set]\n\"drive.max_acceleration_hz_per_s\" = 5.0\n",
    );
    let _p = peer(
        &iface,
        &["--speed-profile", sc.to_str().unwrap()],
        Stdio::null(),
    );
    let mut e = emulator(&iface, &dir, &sc, &["--telemetry-every", "5"]);
    let s = wait_ok(&mut e, &dir);
    assert_eq!(s["touchdown_contacts"], 0);
    assert_eq!(s["lockstep_timeouts"], 0);
    assert_eq!(s["watchdog_trips"], 0);
    let t = Traces::read(&dir);
    let speed = *t.col("speed").last().unwrap();
    assert!((speed - 25.0).abs() < 0.1, "end speed {speed} Hz");
    for (k, c) in t.sensors().iter().enumerate() {
        let worst = c.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(worst < 50e-6, "sensor {k}: |x| up to {worst} m");
    }
}

/// (c) Offline (`sim::Simulation`) and over vcan0 with the peer, same rig and scenario
/// (levitated, 10 Hz, 0.4 s = 2000 steps), compared step by step. The plant arithmetic is the
/// same; the differences come only from the DBC: commands travel as 1 mA integers (offline
/// they are exact) and the peer reads displacements through the 0.05 µm signal. With ideal
/// amplifiers (`amplifier.type = "ideal"` set by the scenario) a ≤ 0.5 mA command difference
/// moves the rotor by far less than one 0.05 µm count, but where it flips a count the
/// damping term turns that into c × 0.05 µm × 5 kHz / k_i (`count_flip_a`: 8.9 mA for the
/// rig's 10 703 N·s/m and 300 N/A). Stated tolerance: sensors within 2 counts (0.1 µm),
/// commands within two such flips, every step. (With the RSM's relay amplifiers the switching instants move with the command LSB
/// and the traces part by up to ~2 µm and ~20 mA: not a tolerance the DBC implies, so the
/// comparison uses ideal amplifiers.)
#[test]
fn offline_and_over_vcan_give_the_same_traces() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("parity") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = workdir("parity");
    let text = "[scenario]\nname = \"parity\"\nduration_s = 0.4\n[speed]\nstart_hz = 10.0\n\
                [set]\n\"amplifier.type\" = \"ideal\"\n";
    let sc = write(&dir, "parity.toml", text);
    let _p = peer(&iface, &[], Stdio::null());
    let mut e = emulator(&iface, &dir, &sc, &[]);
    let s = wait_ok(&mut e, &dir);
    assert_eq!(s["lockstep_timeouts"], 0);
    let t = Traces::read(&dir);
    let scenario = Scenario::load(&sc).unwrap();
    let rig = load_rig(&rig_path(), &scenario.overrides).unwrap();
    let mut sim = Simulation::new(&rig, &scenario).unwrap();
    let sensors = t.sensors();
    let cmds: Vec<&[f64]> = ["lower_x", "lower_y", "upper_x", "upper_y"]
        .iter()
        .map(|a| t.col(&format!("command_{a}")))
        .collect();
    assert_eq!(sensors[0].len(), 2000);
    let (mut dx, mut di, mut identical) = (0.0f64, 0.0f64, 0usize);
    for k in 0..2000 {
        sim.step().unwrap();
        for (j, c) in sensors.iter().enumerate() {
            let d = (sim.plant.outputs().displacement[j].value - c[k]).abs();
            identical += usize::from(d == 0.0);
            dx = dx.max(d);
        }
        for (a, c) in cmds.iter().enumerate() {
            di = di.max((sim.commands()[a].control_a - c[k]).abs());
        }
    }
    eprintln!(
        "offline vs vcan0: max |Δx| = {dx:e} m, max |Δi| = {di:e} A, {identical} of 8000 \
         sensor values bit-identical"
    );
    assert!(dx <= 0.1e-6 + 1e-12, "sensor traces differ by {dx} m");
    let flip = count_flip_a();
    assert!(
        di <= 2.0 * flip,
        "command traces differ by {di} A (one count flip: {flip} A)"
    );
}

/// (d) The peer is killed (SIGKILL) after 2000 answers: the watchdog trips after 20 ms of
/// loop time without a valid command, the safe state `hold-bias` (control currents 0, bias
/// kept) is applied and the biased magnets' negative stiffness pulls the rotor onto the
/// touchdown bearings. (The default `zero` takes the bias away too; on this vertical rotor
/// that leaves no radial force at all, so nothing would pull it down.)
#[test]
fn peer_killed_mid_run_trips_the_watchdog_and_the_rotor_lands() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("watchdog") else {
        return;
    };
    let _bus = BUS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = workdir("watchdog");
    let sc = write(
        &dir,
        "watchdog.toml",
        "[scenario]\nname = \"watchdog\"\nduration_s = 1.0\n[speed]\nstart_hz = 10.0\n",
    );
    let mut p = peer(&iface, &["--progress-every", "500"], Stdio::piped());
    let mut e = emulator(
        &iface,
        &dir,
        &sc,
        // The default timeout (1 s): only the kill makes the controller gone. (A 5 ms one ran
        // out inside user-mode Linux while the controller was alive but slow to be scheduled.)
        &["--safe-state", "hold-bias"],
    );
    let out = p.0.stdout.take().unwrap();
    let mut lines = BufReader::new(out).lines();
    let t0 = Instant::now();
    loop {
        let l = lines.next().expect("peer stdout closed early").unwrap();
        if l == "answered 2000" {
            break;
        }
        assert!(t0.elapsed() < WAIT, "peer too slow");
    }
    p.0.kill().unwrap();
    let _ = p.0.wait();
    let s = wait_ok(&mut e, &dir);
    assert_eq!(s["watchdog_trips"], 1, "{s}");
    assert_eq!(s["safe_state"], "hold-bias");
    assert!(s["touchdown_contacts"].as_u64().unwrap() >= 1, "{s}");
    // The first wait after the kill times out; the loop takes the controller for gone and
    // steps on without waiting (a silent controller costs one timeout, not one per step).
    assert_eq!(s["lockstep_timeouts"], 1, "{s}");
    assert!(s["lockstep_silent_steps"].as_u64().unwrap() >= 100, "{s}");
    let trip = s["watchdog_first_trip_step"].as_u64().unwrap();
    assert!((2000..3000).contains(&trip), "tripped at step {trip}");
    let log = std::fs::read_to_string(dir.join("emulator.stderr")).unwrap();
    assert!(
        log.contains("watchdog"),
        "no watchdog line in the log:\n{log}"
    );
    let t = Traces::read(&dir);
    let (steps, wd, td) = (t.col("step"), t.col("watchdog"), t.col("touchdown"));
    for k in 0..steps.len() {
        if steps[k] as u64 > trip + 1 {
            assert_eq!(wd[k], 1.0, "watchdog flag at step {}", steps[k]);
            for a in ["lower_x", "lower_y", "upper_x", "upper_y"] {
                assert_eq!(t.col(&format!("command_{a}"))[k], 0.0);
            }
        }
    }
    assert!(
        td.iter().any(|m| *m != 0.0),
        "no touchdown contact in the telemetry"
    );
    let traffic = std::fs::read_to_string(dir.join("traffic.log")).unwrap();
    assert!(traffic.lines().count() > 4000);
}
