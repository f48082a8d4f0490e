//! Mode-shape and Campbell-diagram pictures for `amb-hil modes --plot`: the shapes with the
//! bearing, sensor, disk and touchdown positions marked; forward whirl solid, backward whirl
//! dashed, the 1× line black, the critical speeds (1× crossings) marked and listed.

use std::path::{Path, PathBuf};

use super::{Chart, Curve, Mark, Stroke, VLine};
use crate::Result;
use amb_core::rotor::{campbell, CampbellPoint, ModalModel, StationKind};

/// Colours of the modes, apart from black (the 1× line) and the station marks.
pub const MODE_COLORS: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (23, 190, 207),
    (188, 189, 34),
    (0, 0, 128),
    (128, 0, 0),
    (0, 128, 128),
];

fn mode_color(k: usize) -> (u8, u8, u8) {
    MODE_COLORS[k % MODE_COLORS.len()]
}

/// Colours of the station marks on the mode shapes, apart from the modes' colours.
pub const STATION_COLORS: [(&str, (u8, u8, u8)); 4] = [
    ("bearing", (0, 0, 0)),
    ("sensor", (140, 86, 75)),
    ("disk", (140, 140, 140)),
    ("touchdown", (227, 119, 194)),
];

/// A station to mark on the mode shapes: what it is, its name, its axial position (m).
#[derive(Debug, Clone)]
pub struct Position {
    /// "bearing", "sensor", "disk" or "touchdown".
    pub kind: &'static str,
    /// Station name.
    pub name: String,
    /// Axial position, m.
    pub z_m: f64,
}

/// The bearing, sensor and disk stations of the model, and the touchdown positions given.
pub fn positions(model: &ModalModel, touchdowns: &[(String, f64)]) -> Vec<Position> {
    let mut out = Vec::new();
    for (kind, what) in [
        (StationKind::Bearing, "bearing"),
        (StationKind::Sensor, "sensor"),
        (StationKind::Disk, "disk"),
    ] {
        out.extend(model.stations_of(kind).map(|s| Position {
            kind: what,
            name: s.name.clone(),
            z_m: s.position_m,
        }));
    }
    out.extend(touchdowns.iter().map(|(name, z)| Position {
        kind: "touchdown",
        name: name.clone(),
        z_m: *z,
    }));
    out
}

/// The mode-shape chart: one curve per mode, a dashed vertical line per station.
pub fn shapes_chart(rig: &str, model: &ModalModel, stations: &[Position]) -> Chart {
    let mut vlines = Vec::new();
    for (kind, color) in STATION_COLORS {
        let of: Vec<&Position> = stations.iter().filter(|p| p.kind == kind).collect();
        if of.is_empty() {
            continue;
        }
        let names: Vec<String> = of
            .iter()
            .map(|p| format!("{} {:.2}", p.name, p.z_m))
            .collect();
        let group = format!(
            "{kind}{} at z [m]: {}",
            if of.len() > 1 { "s" } else { "" },
            names.join(", ")
        );
        vlines.extend(of.iter().map(|p| VLine {
            x: p.z_m,
            group: group.clone(),
            color,
        }));
    }
    Chart {
        title: format!("{rig}: mode shapes on the assigned stiffness (Φᵀ M Φ = m I)"),
        x_label: "axial position z [m]".into(),
        y_label: "mode value φ_k [m/m]".into(),
        curves: (0..model.modes())
            .map(|k| {
                Curve::line(
                    format!("mode {}: {:.2} Hz", k + 1, model.frequency_hz(k)),
                    mode_color(k),
                    model
                        .node_z_m
                        .iter()
                        .enumerate()
                        .map(|(i, &z)| (z, model.node_shapes[(i, k)]))
                        .collect(),
                )
            })
            .collect(),
        vlines,
        ..Chart::default()
    }
}

/// A critical speed: where a whirl frequency equals the rotation frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalSpeed {
    /// Rotation (= whirl) frequency, Hz.
    pub speed_hz: f64,
    /// Mode index (0-based) of the branch, in ascending order of whirl frequency.
    pub mode: usize,
    /// Forward whirl (else backward).
    pub forward: bool,
}

fn branch(p: &CampbellPoint, k: usize, forward: bool) -> f64 {
    let f = if forward {
        &p.forward_hz
    } else {
        &p.backward_hz
    };
    f.get(k).copied().unwrap_or(f64::NAN)
}

/// The 1× crossings of the whirl branches in the diagram's speed range, each refined by
/// bisection on f_k(ν) − ν to 1e-6 of the range.
pub fn critical_speeds(model: &ModalModel, diagram: &[CampbellPoint]) -> Vec<CriticalSpeed> {
    let mut out = Vec::new();
    let range = diagram.last().map_or(0.0, |p| p.speed_hz);
    for k in 0..model.modes() {
        for forward in [true, false] {
            for w in diagram.windows(2) {
                let g = |p: &CampbellPoint| branch(p, k, forward) - p.speed_hz;
                let (ga, gb) = (g(&w[0]), g(&w[1]));
                if !(ga.is_finite() && gb.is_finite()) || ga.signum() == gb.signum() || ga == 0.0 {
                    continue;
                }
                let (mut a, mut b, mut g_a) = (w[0].speed_hz, w[1].speed_hz, ga);
                while b - a > 1e-6 * range.max(1e-9) {
                    let m = 0.5 * (a + b);
                    let gm = campbell(model, &[m])
                        .first()
                        .map_or(f64::NAN, |p| branch(p, k, forward) - m);
                    if gm.signum() == g_a.signum() {
                        (a, g_a) = (m, gm);
                    } else {
                        b = m;
                    }
                }
                out.push(CriticalSpeed {
                    speed_hz: 0.5 * (a + b),
                    mode: k,
                    forward,
                });
            }
        }
    }
    out.sort_by(|a, b| a.speed_hz.total_cmp(&b.speed_hz));
    out
}

/// The Campbell chart: per mode a forward (solid) and backward (dashed) branch in the mode's
/// colour, the 1× line in black, the critical speeds as open circles.
pub fn campbell_chart(rig: &str, model: &ModalModel, diagram: &[CampbellPoint]) -> Chart {
    let max_speed = diagram.last().map_or(0.0, |p| p.speed_hz);
    // Modes far above the speed range only flatten the picture: keep those below 3× it.
    let n = (0..model.modes())
        .filter(|&k| model.frequency_hz(k) < 3.0 * max_speed)
        .count()
        .max(2)
        .min(model.modes());
    let mut curves = Vec::new();
    for k in 0..n {
        for (label, forward, stroke) in [
            ("forward", true, Stroke::Solid),
            ("backward", false, Stroke::Dashed),
        ] {
            curves.push(
                Curve::line(
                    format!("mode {}, {label} whirl", k + 1),
                    mode_color(k),
                    diagram
                        .iter()
                        .map(|p| (p.speed_hz, branch(p, k, forward)))
                        .collect(),
                )
                .with_stroke(stroke),
            );
        }
    }
    curves.push(Curve::line(
        "1× rotation",
        (0, 0, 0),
        vec![(0.0, 0.0), (max_speed, max_speed)],
    ));
    let crit: Vec<CriticalSpeed> = critical_speeds(model, diagram)
        .into_iter()
        .filter(|c| c.mode < n)
        .collect();
    Chart {
        title: format!("{rig}: Campbell diagram"),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "whirl frequency [Hz]".into(),
        curves,
        marks: crit
            .iter()
            .map(|c| Mark {
                at: (c.speed_hz, c.speed_hz),
                group: format!(
                    "critical speed {:.2} Hz (mode {}, {})",
                    c.speed_hz,
                    c.mode + 1,
                    if c.forward { "forward" } else { "backward" }
                ),
            })
            .collect(),
        ..Chart::default()
    }
}

/// Writes `mode_shapes.{png,svg}` and `campbell.{png,svg}` into `dir`; returns the paths.
pub fn write(
    dir: &Path,
    rig: &str,
    model: &ModalModel,
    diagram: &[CampbellPoint],
    touchdowns: &[(String, f64)],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    files
        .extend(shapes_chart(rig, model, &positions(model, touchdowns)).write(dir, "mode_shapes")?);
    files.extend(campbell_chart(rig, model, diagram).write(dir, "campbell")?);
    Ok(files)
}
