//! `amb-hil modes`: the modal basis of a rig — table, JSON and pictures.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use amb_rig::config::range::{flag, Range};
use amb_rig::config::Rig;

/// Range of `--max-speed-hz`: the rotation speeds of the scenario files.
pub const MAX_SPEED_HZ: Range = Range::new(0.1, 2000.0, "Hz");
use amb_core::rotor::{campbell, ModalModel, ModeKind, StationKind};
use amb_rig::{Error, Result};

/// Arguments of `amb-hil modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Rig file (TOML).
    #[arg(long)]
    pub rig: PathBuf,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write mode-shape and Campbell-diagram pictures (PNG and SVG) into this folder.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Highest spin speed of the Campbell diagram, Hz.
    #[arg(long, default_value_t = 30.0)]
    pub max_speed_hz: f64,
}

#[derive(Serialize)]
struct ModeJson {
    index: usize,
    frequency_hz: f64,
    kind: ModeKind,
    support_energy_fraction: f64,
    at_bearings: serde_json::Map<String, serde_json::Value>,
    at_sensors: serde_json::Map<String, serde_json::Value>,
}

#[derive(Serialize)]
struct ModesJson {
    rig: String,
    mass_kg: f64,
    length_m: f64,
    nodes: usize,
    modes: Vec<ModeJson>,
    campbell: Vec<amb_core::rotor::CampbellPoint>,
}

fn values(
    model: &ModalModel,
    kind: StationKind,
    k: usize,
) -> serde_json::Map<String, serde_json::Value> {
    model
        .stations_of(kind)
        .map(|s| (s.name.clone(), serde_json::json!(s.shape[k])))
        .collect()
}

/// Runs the command.
pub fn run(args: &ModesArgs) -> Result<()> {
    flag("--max-speed-hz", args.max_speed_hz, MAX_SPEED_HZ)?;
    let rig = Rig::load(&args.rig)?;
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let speeds: Vec<f64> = (0..=30)
        .map(|i| args.max_speed_hz * i as f64 / 30.0)
        .collect();
    let diagram = campbell(&model, &speeds);
    if let Some(dir) = &args.plot {
        // Touchdown bearings, where the rig has its plant sections (a rotor-only rig has none).
        let touchdowns: Vec<(String, f64)> = rig
            .plant_config()
            .map(|p| {
                p.touchdowns
                    .iter()
                    .filter_map(|t| {
                        let s = model.stations.iter().find(|s| s.name == t.station)?;
                        Some((s.name.clone(), s.position_m))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let files = amb_studies::plot::modes::write(dir, &rig.name, &model, &diagram, &touchdowns)?;
        tracing::info!(
            "wrote {} pictures (mode_shapes, campbell; PNG and SVG) in {}",
            files.len(),
            dir.display()
        );
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let io = |e| Error::io("<stdout>", e);
    if args.json {
        let doc = ModesJson {
            rig: rig.name.clone(),
            mass_kg: model.mass_kg,
            length_m: model.length_m,
            nodes: model.node_z_m.len(),
            modes: (0..model.modes())
                .map(|k| ModeJson {
                    index: k + 1,
                    frequency_hz: model.frequency_hz(k),
                    kind: model.kind(k),
                    support_energy_fraction: model.support_energy_fraction[k],
                    at_bearings: values(&model, StationKind::Bearing, k),
                    at_sensors: values(&model, StationKind::Sensor, k),
                })
                .collect(),
            campbell: diagram,
        };
        let doc = serde_json::to_value(&doc).map_err(|e| Error::io("<stdout>", e.into()))?;
        serde_json::to_writer_pretty(
            &mut out,
            &amb_studies::json::round_json(doc, amb_studies::json::JSON_DIGITS),
        )
        .map_err(|e| Error::io("<stdout>", e.into()))?;
        writeln!(out).map_err(io)?;
        return Ok(());
    }
    writeln!(
        out,
        "rig {}: {:.2} kg, {:.3} m, {} FE nodes, {} modes on the assigned stiffness",
        rig.name,
        model.mass_kg,
        model.length_m,
        model.node_z_m.len(),
        model.modes()
    )
    .map_err(io)?;
    let bearings: Vec<_> = model.stations_of(StationKind::Bearing).collect();
    let sensors: Vec<_> = model.stations_of(StationKind::Sensor).collect();
    let mut header = format!(
        "{:>4} {:>10} {:>10} {:>7}",
        "mode", "f [Hz]", "kind", "E_supp"
    );
    for s in bearings.iter() {
        header.push_str(&format!(" {:>10}", format!("b:{}", s.name)));
    }
    for s in sensors.iter() {
        header.push_str(&format!(" {:>10}", format!("s:{}", s.name)));
    }
    writeln!(out, "{header}").map_err(io)?;
    for k in 0..model.modes() {
        let kind = match model.kind(k) {
            ModeKind::RigidBody => "rigid-body",
            ModeKind::Flexural => "flexural",
        };
        let mut line = format!(
            "{:>4} {:>10.3} {:>10} {:>7.3}",
            k + 1,
            model.frequency_hz(k),
            kind,
            model.support_energy_fraction[k]
        );
        for s in bearings.iter().chain(sensors.iter()) {
            line.push_str(&format!(" {:>10.4}", s.shape[k]));
        }
        writeln!(out, "{line}").map_err(io)?;
    }
    writeln!(
        out,
        "shape values: m of displacement per m of modal coordinate (Φᵀ M Φ = m I); E_supp: share \
         of strain energy in the supports"
    )
    .map_err(io)?;
    Ok(())
}
