//! The closed-loop damped Campbell diagram of a rig (`amb-hil stability`): the eigenvalues of
//! [`LoopModel`] over the spin speeds, the zero-damping crossings, the table and the charts.

use std::fmt::Write as _;

use serde::Serialize;

use amb_core::rotor::{ModalModel, ModeKind};
use amb_rig::config::Rig;

use super::{crossings, Crossing, LoopModel, SpeedPoint, Whirl};
use crate::plot::modes::MODE_COLORS;
use crate::plot::{Chart, Curve, Stroke};
use crate::{Error, Result};

/// The map of a rig with its description, as `--json` prints it.
#[derive(Debug, Serialize)]
pub struct StabilityMap {
    /// Rig name.
    pub rig: String,
    /// Modal-basis frequencies on the assigned stiffness, Hz, and kinds.
    pub basis: Vec<(f64, ModeKind)>,
    /// "sampled at … Hz, … samples of delay" or "continuous".
    pub model: String,
    /// The amplifier as the map models it.
    pub amplifier: String,
    /// Eigenvalues per speed.
    pub points: Vec<SpeedPoint>,
    /// Zero-damping crossings.
    pub crossings: Vec<Crossing>,
}

/// Builds the map of `rig` over `speeds_hz`.
pub fn stability_map(rig: &Rig, speeds_hz: &[f64]) -> Result<StabilityMap> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let lm = LoopModel::new(rig, &model, None)?;
    let points = lm.map(speeds_hz);
    let crossings = crossings(&points);
    Ok(StabilityMap {
        rig: rig.name.clone(),
        basis: (0..model.modes())
            .map(|k| (model.frequency_hz(k), model.kind(k)))
            .collect(),
        model: describe_model(rig, &lm),
        amplifier: lm.amplifier_note.clone(),
        points,
        crossings,
    })
}

fn describe_model(rig: &Rig, lm: &LoopModel) -> String {
    if lm.is_sampled() {
        format!(
            "discrete time at the polling rate {} Hz (zero-order hold, exact), {} sample(s) of \
             delay from reading to held current",
            rig.loop_rate_hz,
            lm.delay_samples()
        )
    } else {
        "continuous time (no AMB: linear bearings only)".into()
    }
}

fn whirl_name(w: Whirl) -> &'static str {
    match w {
        Whirl::Forward => "fwd",
        Whirl::Backward => "bwd",
    }
}

/// The map as text.
pub fn format_map(map: &StabilityMap) -> String {
    let mut w = String::new();
    let _ = writeln!(w, "rig {}: {}", map.rig, map.model);
    let _ = writeln!(w, "amplifier: {}", map.amplifier);
    let basis: Vec<String> = map
        .basis
        .iter()
        .enumerate()
        .map(|(k, (f, kind))| format!("{} {:.2} Hz {:?}", k + 1, f, kind))
        .collect();
    let _ = writeln!(w, "basis: {}", basis.join(", "));
    let _ = writeln!(
        w,
        "per speed and mode: forward | backward whirl — frequency, damping ratio ζ, log decrement Λ"
    );
    for p in &map.points {
        let _ = writeln!(w, "{:7.2} Hz", p.speed_hz);
        let modes = map.basis.len();
        for k in 0..modes {
            let cell = |whirl| {
                p.modes
                    .iter()
                    .find(|m| m.mode == k && m.whirl == whirl)
                    .map_or("            –            ".to_string(), |m| {
                        format!(
                            "{:8.3} Hz ζ {:+.4} Λ {:+.4}",
                            m.frequency_hz, m.damping_ratio, m.log_decrement
                        )
                    })
            };
            let _ = writeln!(
                w,
                "   mode {}  {} | {}",
                k + 1,
                cell(Whirl::Forward),
                cell(Whirl::Backward)
            );
        }
        for (re, f) in &p.other_unstable {
            let _ = writeln!(
                w,
                "   UNSTABLE eigenvalue of no rotor mode: Re s = {re:+.3}/s at {f:+.2} Hz"
            );
        }
    }
    if map.crossings.is_empty() {
        let _ = writeln!(w, "no mode crosses zero damping in this speed range");
    }
    for c in &map.crossings {
        let _ = writeln!(
            w,
            "zero damping: mode {} {} at {:.2} Hz ({})",
            c.mode + 1,
            whirl_name(c.whirl),
            c.speed_hz,
            if c.destabilizes {
                "becomes unstable"
            } else {
                "becomes stable"
            }
        );
    }
    w
}

/// The curves of every mode in `modes` (forward solid, backward markers, in the colours of
/// the Campbell diagram of `modes --plot`, apart from the black 1× line) of one value of the
/// eigenvalues.
fn mode_curves(
    map: &StabilityMap,
    modes: std::ops::Range<usize>,
    value: &dyn Fn(&super::ModeEigen) -> f64,
) -> Vec<Curve> {
    let mut out = Vec::new();
    for k in modes {
        let color = MODE_COLORS[k % MODE_COLORS.len()];
        for whirl in [Whirl::Forward, Whirl::Backward] {
            let points: Vec<(f64, f64)> = map
                .points
                .iter()
                .filter_map(|p| {
                    p.modes
                        .iter()
                        .find(|m| m.mode == k && m.whirl == whirl)
                        .map(|m| (p.speed_hz, value(m)))
                })
                .filter(|p| p.1.is_finite())
                .collect();
            let c = Curve::line(
                format!("mode {} {}", k + 1, whirl_name(whirl)),
                color,
                points,
            );
            out.push(if whirl == Whirl::Backward {
                c.with_stroke(Stroke::Markers)
            } else {
                c
            });
        }
    }
    out
}

/// Name of the synchronous line in the frequency chart.
pub const SYNCHRONOUS: &str = "1× (whirl = spin)";

/// The modes drawn in the low-frequency panel: the rigid-body modes and the first flexural
/// one (every mode up to it), and the top of that panel's axis, Hz (15 % above the highest
/// of their frequencies over the speeds).
pub fn low_modes(map: &StabilityMap) -> (std::ops::Range<usize>, f64) {
    let first_flexural = map
        .basis
        .iter()
        .position(|b| b.1 == ModeKind::Flexural)
        .unwrap_or(map.basis.len().saturating_sub(1));
    let top = map
        .points
        .iter()
        .flat_map(|p| p.modes.iter())
        .filter(|m| m.mode <= first_flexural && m.frequency_hz.is_finite())
        .map(|m| m.frequency_hz)
        .fold(0.0, f64::max);
    (0..first_flexural + 1, 1.15 * top)
}

/// The damped Campbell chart: every mode over the spin speed with the 1× line, and below it
/// a panel of the rigid-body modes and the first flexural one on their own frequency range
/// (on the full range they are squeezed into the bottom strip by the higher modes).
pub fn frequency_chart(map: &StabilityMap) -> Chart {
    let max_speed = map.points.iter().map(|p| p.speed_hz).fold(0.0, f64::max);
    let one_x = || {
        Curve::line(
            SYNCHRONOUS,
            (0, 0, 0),
            vec![(0.0, 0.0), (max_speed, max_speed)],
        )
        .with_stroke(Stroke::Dashed)
    };
    let mut all = mode_curves(map, 0..map.basis.len(), &|m| m.frequency_hz);
    all.push(one_x());
    let (low, top) = low_modes(map);
    let mut few = mode_curves(map, low.clone(), &|m| m.frequency_hz);
    few.push(one_x());
    Chart {
        title: format!(
            "{}: closed-loop whirl frequencies (damped Campbell), all modes",
            map.rig
        ),
        x_label: "spin speed [Hz]".into(),
        y_label: "whirl frequency [Hz]".into(),
        curves: all,
        below: vec![Chart {
            title: format!(
                "rigid-body and first flexural modes (modes 1–{}), 0–{top:.0} Hz",
                low.end
            ),
            x_label: "spin speed [Hz]".into(),
            y_label: "whirl frequency [Hz]".into(),
            curves: few,
            y_range: Some((0.0, top)),
            ..Chart::default()
        }],
        ..Chart::default()
    }
}

/// Writes `stability_frequency` ([`frequency_chart`]) and `stability_log_decrement` charts
/// into `dir`.
pub fn plot_map(map: &StabilityMap, dir: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    frequency_chart(map).write(dir, "stability_frequency")?;
    Chart {
        title: format!("{}: log decrement of every mode (< 0: unstable)", map.rig),
        x_label: "spin speed [Hz]".into(),
        y_label: "log decrement Λ".into(),
        curves: mode_curves(map, 0..map.basis.len(), &|m| {
            m.log_decrement.clamp(-2.0, 5.0)
        }),
        ..Chart::default()
    }
    .write(dir, "stability_log_decrement")?;
    Ok(())
}
