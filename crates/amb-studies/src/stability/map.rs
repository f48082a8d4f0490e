//! The closed-loop damped Campbell diagram of a rig (`amb-hil stability`): the eigenvalues of
//! [`LoopModel`] over the spin speeds, the zero-damping crossings, the table and the charts.

use std::fmt::Write as _;

use serde::Serialize;

use amb_core::rotor::{ModalModel, ModeKind};
use amb_rig::config::Rig;

use super::{crossings, Crossing, LoopModel, SpeedPoint, Whirl};
use crate::plot::{LineChart, Series, PALETTE};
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

/// Writes `stability_frequency` and `stability_log_decrement` charts into `dir`.
pub fn plot_map(map: &StabilityMap, dir: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let curves = |value: &dyn Fn(&super::ModeEigen) -> f64| -> Vec<Series> {
        let mut out = Vec::new();
        for (k, &color) in PALETTE.iter().enumerate().take(map.basis.len()) {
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
                out.push(Series {
                    name: format!("mode {} {}", k + 1, whirl_name(whirl)),
                    points,
                    color,
                    markers: whirl == Whirl::Backward,
                });
            }
        }
        out
    };
    LineChart {
        title: format!(
            "{}: closed-loop whirl frequencies (damped Campbell)",
            map.rig
        ),
        x_label: "spin speed [Hz]".into(),
        y_label: "whirl frequency [Hz]".into(),
        series: curves(&|m| m.frequency_hz),
    }
    .write(dir, "stability_frequency")?;
    LineChart {
        title: format!("{}: log decrement of every mode (< 0: unstable)", map.rig),
        x_label: "spin speed [Hz]".into(),
        y_label: "log decrement Λ".into(),
        series: curves(&|m| m.log_decrement.clamp(-2.0, 5.0)),
    }
    .write(dir, "stability_log_decrement")?;
    Ok(())
}
