//! The rig built into the binary: the RSM rig (`hil/rsm.toml`) and the DBC it refers to, so
//! that a fresh machine runs the demo from the binary alone, from any folder.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// The RSM rig, embedded.
pub const RSM_RIG: &str = include_str!("../../../hil/rsm.toml");
/// The DBC `hil/rsm.toml` refers to (`../dbc/amb-hil-fd.dbc`).
pub const RSM_DBC: &str = include_str!("../../../dbc/amb-hil-fd.dbc");

/// Writes the embedded rig into `dir` as `hil/rsm.toml` beside `dbc/amb-hil-fd.dbc` (the
/// layout of the repository, which the rig's relative DBC path assumes); returns the rig's
/// path.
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
    Ok(rig)
}
