//! The in-process loop harness of the supervision and fault tests: the emulator
//! (`Emulator::run`, lock-step) and the simulated controller (`Peer`) on two threads over the
//! loopback, the RSM rig at its 5 kHz; the summary and the telemetry come back.

// Each test binary uses a part of the harness.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use amb_hil::can::transport::loopback_pair;
use amb_hil::cli::demo::read_telemetry;
use amb_hil::config::{load_rig, Source};
use amb_hil::runtime::clock::MonotonicClock;
use amb_hil::runtime::peer::{Peer, PeerConfig, PeerStats};
use amb_hil::runtime::writer::Writer;
use amb_hil::runtime::{Emulator, Io, Live, LoopConfig, Pacing, Summary};
use amb_hil::sim::Scenario;

pub const RATE_HZ: f64 = 5000.0;

pub struct Run {
    pub s: Summary,
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
    pub peer: PeerStats,
}

impl Run {
    pub fn col(&self, name: &str) -> &[f64] {
        let i = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.names));
        &self.cols[i]
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::to_value(&self.s).unwrap()
    }
}

pub fn rig_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

/// A scenario file of the repository.
pub fn scenario_file(rel: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// A scenario from TOML text (with `[[fault]]`s where a test needs them).
pub fn scenario(text: &str) -> Scenario {
    Scenario::from_source(&Source::inline("test-scenario.toml", text)).unwrap()
}

/// At rest on the touchdown bearings, lifting off, `duration_s` at 5 Hz.
pub fn lift_off(duration_s: f64, extra: &str) -> Scenario {
    scenario(&format!(
        "[scenario]\nname = \"t\"\nduration_s = {duration_s}\n[speed]\nstart_hz = 5.0\n\
         [initial]\nlevitated = false\n{extra}"
    ))
}

/// Runs the loop in lock-step (2 ms timeout) against the simulated controller until the
/// scenario ends.
pub fn run(
    name: &str,
    sc: Scenario,
    edit: impl FnOnce(&mut LoopConfig),
    peer_cfg: PeerConfig,
) -> Run {
    let rig = load_rig(&rig_path(), &sc.overrides).unwrap();
    let mut cfg = LoopConfig::new(RATE_HZ);
    cfg.pacing = Pacing::LockStep {
        timeout_ns: 2_000_000,
        peer_wait_ns: 20_000_000_000,
    };
    cfg.steps = (sc.duration_s * RATE_HZ).round() as u64;
    // As `amb-hil run --scenario`: the drive follows the scenario's speed profile.
    cfg.speed_profile = Some(sc.clone());
    edit(&mut cfg);
    let mut emu = Emulator::new(&rig, &sc, cfg, "loopback").unwrap();
    let mut peer = Peer::new(
        &rig,
        PeerConfig {
            lift_off: !sc.levitated,
            ..peer_cfg
        },
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("amb-hil-sup-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (mut sinks, writer) =
        Writer::start(&dir, &emu.telemetry_header(), "loopback", 1 << 18).unwrap();
    let (mut a, mut b) = loopback_pair(4096);
    let stop = Arc::new(AtomicBool::new(false));
    let peer_stop = stop.clone();
    let peer_thread = std::thread::spawn(move || peer.serve(&mut b, &peer_stop, None, &mut |_| {}));
    let live = Live::default();
    let never = AtomicBool::new(false);
    let s = emu
        .run(&mut Io {
            transport: &mut a,
            clock: &MonotonicClock,
            sinks: &mut sinks,
            live: &live,
            stop: &never,
        })
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let peer = peer_thread.join().unwrap();
    drop(sinks);
    writer.finish().unwrap();
    let (names, cols) = read_telemetry(&dir.join("telemetry.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Run {
        s,
        names,
        cols,
        peer,
    }
}
