//! The rig built into the binary: the RSM rig (`hil/rsm.toml`), the DBC it refers to and the
//! shipped fault scenarios, so that a fresh machine runs the demo, the bench and the rehearsal
//! from the binary alone, from any folder (an installed binary, outside a clone).

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// The RSM rig, embedded.
pub const RSM_RIG: &str = include_str!("../../../hil/rsm.toml");
/// The DBC `hil/rsm.toml` refers to (`../dbc/amb-hil-fd.dbc`).
pub const RSM_DBC: &str = include_str!("../../../dbc/amb-hil-fd.dbc");

/// The rig the commands default to, relative to a clone of the repository.
pub const DEFAULT_RIG: &str = "hil/rsm.toml";
/// The fault scenarios `rehearse` defaults to, relative to a clone.
pub const DEFAULT_FAULT_SCENARIOS: &str = "hil/scenarios/faults";

/// The shipped fault scenarios (and the quake record one of them reads), embedded.
const FAULT_SCENARIOS: [(&str, &str); 6] = [
    (
        "amplifiers.toml",
        include_str!("../../../hil/scenarios/faults/amplifiers.toml"),
    ),
    (
        "bus.toml",
        include_str!("../../../hil/scenarios/faults/bus.toml"),
    ),
    (
        "controller.toml",
        include_str!("../../../hil/scenarios/faults/controller.toml"),
    ),
    (
        "mechanics.toml",
        include_str!("../../../hil/scenarios/faults/mechanics.toml"),
    ),
    (
        "sensors.toml",
        include_str!("../../../hil/scenarios/faults/sensors.toml"),
    ),
    (
        "quake.csv",
        include_str!("../../../hil/scenarios/faults/quake.csv"),
    ),
];

/// `path` as given — or, when it is one of the defaults ([`DEFAULT_RIG`],
/// [`DEFAULT_FAULT_SCENARIOS`]) and not there (outside a clone), the built-in copy, written
/// under `dir` in the repository's layout.
pub fn or_builtin(path: &Path, dir: &Path) -> Result<PathBuf> {
    let default = [DEFAULT_RIG, DEFAULT_FAULT_SCENARIOS]
        .iter()
        .any(|d| path == Path::new(d));
    if path.exists() || !default {
        return Ok(path.to_path_buf());
    }
    materialize(dir)?;
    tracing::info!(
        "{} is not here: the built-in copy, written to {}",
        path.display(),
        dir.join(path).display()
    );
    Ok(dir.join(path))
}

/// The rig at `path` — the built-in one when `path` is [`DEFAULT_RIG`] and not here (read
/// from a temporary copy, removed after reading).
pub fn load_rig_or_builtin(path: &Path) -> Result<crate::config::Rig> {
    if path.exists() || path != Path::new(DEFAULT_RIG) {
        return crate::config::Rig::load(path);
    }
    let dir = std::env::temp_dir().join(format!("amb-hil-builtin-{}", std::process::id()));
    let rig = or_builtin(path, &dir).and_then(|p| crate::config::Rig::load(&p));
    let _ = std::fs::remove_dir_all(&dir);
    rig
}

/// Writes the embedded rig into `dir` as `hil/rsm.toml` beside `dbc/amb-hil-fd.dbc`, and the
/// fault scenarios into `hil/scenarios/faults` (the layout of the repository, which the
/// relative paths inside assume); returns the rig's path.
pub fn materialize(dir: &Path) -> Result<PathBuf> {
    let io = |p: &Path, e: std::io::Error| Error::io(p, e);
    let rig_dir = dir.join("hil");
    let dbc_dir = dir.join("dbc");
    for d in [&rig_dir, &dbc_dir] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let rig = rig_dir.join("rsm.toml");
    std::fs::write(&rig, RSM_RIG).map_err(|e| io(&rig, e))?;
    let dbc = dbc_dir.join("amb-hil-fd.dbc");
    std::fs::write(&dbc, RSM_DBC).map_err(|e| io(&dbc, e))?;
    let faults = dir.join(DEFAULT_FAULT_SCENARIOS);
    std::fs::create_dir_all(&faults).map_err(|e| io(&faults, e))?;
    for (name, text) in FAULT_SCENARIOS {
        let f = faults.join(name);
        std::fs::write(&f, text).map_err(|e| io(&f, e))?;
    }
    Ok(rig)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file of the shipped fault folder is embedded (a new scenario must be added here).
    #[test]
    fn every_shipped_fault_scenario_is_embedded() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hil/scenarios/faults");
        let mut shipped: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        shipped.sort();
        let mut embedded: Vec<String> = FAULT_SCENARIOS.iter().map(|f| f.0.to_string()).collect();
        embedded.sort();
        assert_eq!(shipped, embedded);
    }

    /// Where the defaults are not (this crate's folder is no clone's root), the built-in copies
    /// stand in: a rig that loads, scenarios that load, the quake record beside them; a path
    /// that is not a default is kept as given.
    #[test]
    fn the_defaults_fall_back_to_the_built_in_copies() {
        let dir = std::env::temp_dir().join(format!("amb-builtin-test-{}", std::process::id()));
        assert!(
            !Path::new(DEFAULT_RIG).exists(),
            "run from the crate's folder"
        );
        let rig = or_builtin(Path::new(DEFAULT_RIG), &dir).unwrap();
        assert_eq!(rig, dir.join(DEFAULT_RIG));
        assert_eq!(crate::config::Rig::load(&rig).unwrap().name, "rsm");
        let faults = or_builtin(Path::new(DEFAULT_FAULT_SCENARIOS), &dir).unwrap();
        for (name, _) in FAULT_SCENARIOS {
            let p = faults.join(name);
            if name.ends_with(".toml") {
                crate::scenario::Scenario::load(&p).unwrap();
            } else {
                assert!(p.exists());
            }
        }
        assert_eq!(
            load_rig_or_builtin(Path::new(DEFAULT_RIG)).unwrap().name,
            "rsm"
        );
        let other = Path::new("no/such/rig.toml");
        assert_eq!(or_builtin(other, &dir).unwrap(), other);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
