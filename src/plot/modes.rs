//! Mode-shape and Campbell-diagram pictures for `amb-hil modes --plot`.

use std::path::Path;

use super::{LineChart, Series, PALETTE};
use crate::rotor::{CampbellPoint, ModalModel};
use crate::Result;

/// Writes `mode_shapes.{png,svg}` and `campbell.{png,svg}` into `dir`.
pub fn write(dir: &Path, rig: &str, model: &ModalModel, diagram: &[CampbellPoint]) -> Result<()> {
    let shapes = LineChart {
        title: format!("{rig}: mode shapes on the assigned stiffness (Φᵀ M Φ = m I)"),
        x_label: "axial position z [m]".into(),
        y_label: "mode value φ_k [m/m]".into(),
        series: (0..model.modes())
            .map(|k| Series {
                name: format!("mode {} — {:.2} Hz", k + 1, model.frequency_hz(k)),
                points: model
                    .node_z_m
                    .iter()
                    .enumerate()
                    .map(|(i, &z)| (z, model.node_shapes[(i, k)]))
                    .collect(),
                color: PALETTE[k % PALETTE.len()],
                markers: false,
            })
            .collect(),
    };
    shapes.write(dir, "mode_shapes")?;
    let mut series = Vec::new();
    let max_speed = diagram.last().map_or(0.0, |p| p.speed_hz);
    // Modes far above the speed range only flatten the picture: keep those below 3× it.
    let n = (0..model.modes())
        .filter(|&k| model.frequency_hz(k) < 3.0 * max_speed)
        .count()
        .max(2)
        .min(model.modes());
    for k in 0..n {
        let color = PALETTE[k % PALETTE.len()];
        for (label, forward) in [("FW", true), ("BW", false)] {
            series.push(Series {
                name: format!("mode {} {label}", k + 1),
                points: diagram
                    .iter()
                    .map(|p| {
                        let f = if forward {
                            &p.forward_hz
                        } else {
                            &p.backward_hz
                        };
                        (p.speed_hz, f.get(k).copied().unwrap_or(f64::NAN))
                    })
                    .collect(),
                color,
                markers: !forward,
            });
        }
    }
    series.push(Series {
        name: "1× rotation".into(),
        points: vec![(0.0, 0.0), (max_speed, max_speed)],
        color: (120, 120, 120),
        markers: false,
    });
    LineChart {
        title: format!("{rig}: Campbell diagram (FW forward, BW backward whirl)"),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "whirl frequency [Hz]".into(),
        series,
    }
    .write(dir, "campbell")?;
    Ok(())
}
