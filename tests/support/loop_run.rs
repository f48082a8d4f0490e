//! The in-process loop harness of the supervision and fault tests: a `Session` of the
//! emulator (lock-step) and the simulated controller on two threads over the loopback, the RSM rig at its 5 kHz; the summary and the telemetry come back.

// Each test binary uses a part of the harness.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use amb_emu::runtime::sim_controller::{PeerConfig, PeerStats};
use amb_emu::runtime::{LoopConfig, Pacing, Summary};
use amb_emu::session::{Bus, Session};
use amb_emu::telemetry::read_columns;
use amb_rig::config::{load_rig, Source};
use amb_rig::scenario::Scenario;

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

/// Runs the loop in lock-step (the default pacing) against the simulated controller until
/// the scenario ends.
pub fn run(
    name: &str,
    sc: Scenario,
    edit: impl FnOnce(&mut LoopConfig),
    peer_cfg: PeerConfig,
) -> Run {
    let rig = load_rig(&rig_path(), &sc.overrides).unwrap();
    let mut cfg = LoopConfig::new(RATE_HZ);
    cfg.pacing = Pacing::LOCKSTEP;
    cfg.steps = (sc.duration_s * RATE_HZ).round() as u64;
    // As `amb-hil run --scenario`: the drive follows the scenario's speed profile.
    cfg.speed_profile = Some(sc.clone());
    edit(&mut cfg);
    let dir = std::env::temp_dir().join(format!("amb-hil-sup-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut session = Session::new(&rig, &sc, cfg, Bus::Loopback);
    session.controller = PeerConfig {
        lift_off: !sc.levitated,
        ..peer_cfg
    }
    .into();
    session.log = Some(dir.clone());
    session.log_ring_rows = 1 << 18;
    let outcome = session.run().unwrap();
    let (s, peer) = (outcome.summary, outcome.sim_controller.unwrap());
    let (names, cols) = read_columns(&dir.join("telemetry.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Run {
        s,
        names,
        cols,
        peer,
    }
}
