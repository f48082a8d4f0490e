//! The files of a sensitivity measurement: `sensitivity.csv` (one row per axis and line),
//! `bode.png/svg` (magnitude over the ISO 14839-3 zone bands, phase), `coherence.png/svg`,
//! `report.md` (verdict per axis, timing mode, loop delay τ, the comparison with the analytic
//! model, the linear-range and zone-A checks).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::Measurement;
use crate::plot::bode::{Band, LogFrequencyChart, Panel};
use crate::plot::{Curve, Stroke, PALETTE};
use crate::{Error, Result};
use amb_rig::zones::{db, Zone, SENSITIVITY_LIMITS};

/// Lines below this coherence are left out of the peak and the model comparison.
pub const MIN_COHERENCE: f64 = 0.9;

/// The agreement tolerance, in standard deviations of the estimate.
pub const TOLERANCE_SIGMAS: f64 = 4.0;
/// The agreement tolerance, model part, as a fraction of max(|G_model|, 1): the inner
/// damping's describing function is exact for one harmonic only, and a multisine superposes
/// many (with the inner damping off the largest deviation of the RSM rig falls from ~4 % to
/// 1.7 %); below |G_s| = 1 (an anti-resonance) an absolute error of that size matters as
/// little to the margin as it does at |G_s| = 1.
pub const TOLERANCE_RELATIVE: f64 = 0.04;
/// The agreement tolerance of the peak over the measured lines, dB.
pub const TOLERANCE_PEAK_DB: f64 = 0.5;

/// Standard deviation of the estimate at a line from its coherence over P periods: output
/// noise of power σ_n² per period gives γ² ≈ |G·D|²/(|G·D|² + σ_n²), so the mean of P
/// periods scatters by |G|·√((1 − γ²)/(P·γ²)).
pub fn sigma(line: &super::signal::Line, periods: usize) -> f64 {
    let c = line.coherence.clamp(1e-6, 1.0);
    line.g.norm() * ((1.0 - c) / (periods.max(1) as f64 * c)).sqrt()
}

/// How the measurement of one axis compares with the analytic G_s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// Lines compared (coherence ≥ [`MIN_COHERENCE`]).
    pub lines: usize,
    /// Lines outside |G_meas − G_model| ≤ 4σ + 4 %·max(|G_model|, 1).
    pub outside: usize,
    /// Largest |G_meas − G_model|/|G_model| over the compared lines.
    pub max_relative: f64,
    /// Largest |G_meas − G_model| / tolerance (≤ 1: all within).
    pub max_ratio: f64,
    /// Measured peak − analytic peak on the same lines, dB.
    pub peak_db: f64,
}

impl Agreement {
    /// Every line within the tolerance and the peaks within [`TOLERANCE_PEAK_DB`].
    pub fn ok(&self) -> bool {
        self.lines > 0 && self.outside == 0 && self.peak_db.abs() <= TOLERANCE_PEAK_DB
    }
}

/// The agreement per axis (None without a model).
pub fn agreement(m: &Measurement) -> Vec<Option<Agreement>> {
    m.axes
        .iter()
        .map(|a| {
            let model = a.model.as_ref()?;
            let mut ag = Agreement {
                lines: 0,
                outside: 0,
                max_relative: 0.0,
                max_ratio: 0.0,
                peak_db: 0.0,
            };
            for (l, g) in a.lines.iter().zip(model) {
                if l.coherence < MIN_COHERENCE {
                    continue;
                }
                let err = (l.g - g).norm();
                let tol = TOLERANCE_SIGMAS * sigma(l, m.plan.periods)
                    + TOLERANCE_RELATIVE * g.norm().max(1.0);
                ag.lines += 1;
                ag.outside += usize::from(err > tol);
                ag.max_relative = ag.max_relative.max(err / g.norm());
                ag.max_ratio = ag.max_ratio.max(err / tol);
            }
            ag.peak_db = db(a.peak(MIN_COHERENCE)?.0) - db(a.model_peak_on_lines()?.0);
            Some(ag)
        })
        .collect()
}

/// Writes the CSV, the pictures and report.md into `dir`; returns the files written.
pub fn write(m: &Measurement, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut files = Vec::new();
    let mut csv = String::from(
        "axis,frequency_hz,gs_re,gs_im,gs_db,gs_phase_deg,coherence,model_db,model_phase_deg\n",
    );
    for a in &m.axes {
        for (i, l) in a.lines.iter().enumerate() {
            let (md, mp) = a.model.as_ref().map_or((f64::NAN, f64::NAN), |g| {
                (db(g[i].norm()), g[i].arg().to_degrees())
            });
            let _ = writeln!(
                csv,
                "{},{:.6},{:.9e},{:.9e},{:.4},{:.3},{:.6},{:.4},{:.3}",
                a.name,
                l.frequency_hz,
                l.g.re,
                l.g.im,
                db(l.g.norm()),
                l.g.arg().to_degrees(),
                l.coherence,
                md,
                mp
            );
        }
    }
    let p = dir.join("sensitivity.csv");
    std::fs::write(&p, csv).map_err(|e| Error::io(&p, e))?;
    files.push(p);
    files.extend(plots(m, dir)?);
    let p = dir.join("sensitivity.json");
    let text = serde_json::to_string_pretty(&json(m)).map_err(|e| Error::json("sensitivity", e))?;
    std::fs::write(&p, format!("{text}\n")).map_err(|e| Error::io(&p, e))?;
    files.push(p);
    let p = dir.join("report.md");
    std::fs::write(&p, markdown(m)).map_err(|e| Error::io(&p, e))?;
    files.push(p);
    Ok(files)
}

/// A sensitivity chart's two panels: |G_s| in dB over the zone bands, and its phase.
pub fn sensitivity_panels(magnitude_db: Vec<Curve>, phase_deg: Vec<Curve>) -> Vec<Panel> {
    vec![
        Panel {
            y_label: "|G_s| [dB]".into(),
            curves: magnitude_db,
            bands: zone_bands(),
            y_range: None,
        },
        Panel {
            y_label: "phase [deg]".into(),
            curves: phase_deg,
            bands: vec![],
            y_range: Some((-185.0, 185.0)),
        },
    ]
}

/// The ISO 14839-3 zones of the peak sensitivity as bands in dB: A below 3 (9.5 dB), B below
/// 4 (12.0 dB), C below 5 (14.0 dB), D above; each labelled with its limit.
pub fn zone_bands() -> Vec<Band> {
    let [ab, bc, cd] = SENSITIVITY_LIMITS;
    let edges = [f64::NEG_INFINITY, db(ab), db(bc), db(cd), f64::INFINITY];
    let colors = [
        (221, 241, 221),
        (250, 243, 200),
        (252, 224, 196),
        (248, 205, 205),
    ];
    let labels = [
        format!("A: < {ab} ({:.1} dB)", db(ab)),
        format!("B: < {bc} ({:.1} dB)", db(bc)),
        format!("C: < {cd} ({:.1} dB)", db(cd)),
        format!("D: ≥ {cd} ({:.1} dB)", db(cd)),
    ];
    labels
        .into_iter()
        .enumerate()
        .map(|(i, label)| Band {
            name: format!("ISO 14839-3 zone {label}"),
            label,
            lo: edges[i],
            hi: edges[i + 1],
            color: colors[i],
        })
        .collect()
}

/// The Bode chart: |G_s| in dB over the zone bands, and the phase. One colour per control
/// axis; measured as markers, analytic as lines — dots and solid for x, crosses and dashes
/// for y, so the y axis of a bearing (on an axisymmetric rotor the same G_s) does not hide
/// its x.
pub fn bode_chart(m: &Measurement) -> LogFrequencyChart {
    let (mut mag, mut phase) = (vec![], vec![]);
    for (i, a) in m.axes.iter().enumerate() {
        let color = PALETTE[[2, 3, 4, 6, 5, 7][i % 6]];
        let is_y = a.name.ends_with('y');
        let (measured, analytic) = if is_y {
            (Stroke::Crosses, Stroke::Dashed)
        } else {
            (Stroke::Markers, Stroke::Solid)
        };
        let curve = |what: &str, stroke, points| {
            Curve::line(format!("{} {what}", a.name), color, points).with_stroke(stroke)
        };
        let pts = |f: &dyn Fn(&super::signal::Line) -> f64| {
            a.lines
                .iter()
                .map(|l| (l.frequency_hz, f(l)))
                .collect::<Vec<_>>()
        };
        mag.push(curve("measured", measured, pts(&|l| db(l.g.norm()))));
        phase.push(curve(
            "measured",
            measured,
            pts(&|l| l.g.arg().to_degrees()),
        ));
        if let Some(g) = &a.model {
            let f = a.lines.iter().map(|l| l.frequency_hz);
            let db_pts = f.clone().zip(g).map(|(f, g)| (f, db(g.norm()))).collect();
            let deg_pts = f.zip(g).map(|(f, g)| (f, g.arg().to_degrees())).collect();
            mag.push(curve("analytic", analytic, db_pts));
            phase.push(curve("analytic", analytic, deg_pts));
        }
    }
    LogFrequencyChart {
        title: format!(
            "Sensitivity G_s, {} ({})",
            m.rig,
            if m.plan.lockstep {
                "lock-step"
            } else {
                "real time"
            }
        ),
        x_range_hz: frequency_range(m),
        panels: sensitivity_panels(mag, phase),
    }
}

fn frequency_range(m: &Measurement) -> (f64, f64) {
    let f = m.design.frequencies_hz();
    (
        f.first().copied().unwrap_or(1.0),
        f.last().copied().unwrap_or(1.0),
    )
}

fn plots(m: &Measurement, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    files.extend(bode_chart(m).write(dir, "bode")?);
    let coh = m
        .axes
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let color = PALETTE[[2, 3, 4, 6, 5, 7][i % 6]];
            let stroke = if a.name.ends_with('y') {
                Stroke::Dashed
            } else {
                Stroke::Solid
            };
            let pts = a.lines.iter().map(|l| (l.frequency_hz, l.coherence));
            Curve::line(a.name.clone(), color, pts.collect()).with_stroke(stroke)
        })
        .collect();
    let c = LogFrequencyChart {
        title: "Coherence γ² of the sensitivity estimate".into(),
        x_range_hz: frequency_range(m),
        panels: vec![Panel {
            y_label: "γ² [-]".into(),
            curves: coh,
            bands: vec![],
            y_range: Some((0.0, 1.02)),
        }],
    };
    files.extend(c.write(dir, "coherence")?);
    Ok(files)
}

/// The figures of report.md for machines: per axis the measured and analytic peaks, zones,
/// the agreement; the run's mode, τ and the validity checks.
pub fn json(m: &Measurement) -> serde_json::Value {
    let ag = agreement(m);
    let axes: Vec<serde_json::Value> = m
        .axes
        .iter()
        .zip(&ag)
        .map(|(a, g)| {
            let peak = a.peak(MIN_COHERENCE);
            serde_json::json!({
                "axis": a.name,
                "peak": peak.map(|p| p.0),
                "peak_hz": peak.map(|p| p.1),
                "zone": peak.map(|p| Zone::of(p.0, &SENSITIVITY_LIMITS)),
                "meets_target": m.plan.target.map(|t| a.zone().is_some_and(|z| z <= t)),
                "model_peak": a.model_peak.map(|p| p.0),
                "model_peak_hz": a.model_peak.map(|p| p.1),
                "model_zone": a.model_peak.map(|p| Zone::of(p.0, &SENSITIVITY_LIMITS)),
                "linear_amplitude_m": linear_amplitude_m(m, a),
                "agrees": g.map(|g| g.ok()),
                "lines_compared": g.map(|g| g.lines),
                "lines_outside": g.map(|g| g.outside),
                "max_relative_deviation": g.map(|g| g.max_relative),
                "max_tolerance_ratio": g.map(|g| g.max_ratio),
                "peak_difference_db": g.map(|g| g.peak_db),
                "per_step": a.checks.iter().map(|c| serde_json::json!({
                    "frequency_hz": c.frequency_hz,
                    "peak_displacement_m": c.peak_displacement_m,
                    "peak_control_a": c.peak_control_a,
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::json!({
        "rig": m.rig,
        "iface": m.plan.iface,
        "lockstep": m.plan.lockstep,
        "excitation": m.plan.kind,
        "lines": m.design.lines(),
        "duration_s": m.duration_s(),
        "target_zone": m.plan.target,
        "amplitude_m": m.plan.amplitude_m,
        "peak_displacement_m": m.peak_displacement_m,
        "clearance_m": m.clearance_m,
        "in_zone_a": m.in_zone_a(),
        "peak_control_a": m.peak_control_a,
        "in_linear_range": m.in_linear_range(),
        "loop_delay": m.summary.loop_delay,
        "trips": m.summary.watchdog_trips,
        "lockstep_timeouts": m.summary.lockstep_timeouts,
        "touchdown_contacts": m.summary.touchdown_contacts,
        "amplifier_band_a": m.amplifier_band_a,
        "axes": axes,
    })
}

/// The report's text.
pub fn markdown(m: &Measurement) -> String {
    let mut r = String::new();
    let mode = if m.plan.lockstep {
        "**lock-step** (virtual time: the loop steps when the controller's answer has \
         arrived, so the result is exact and repeatable; the bus and the firmware's own \
         timing do not enter)"
    } else {
        "**real time** (absolute deadlines: the result includes the bus latency and the \
         controller's own timing as they were during this run)"
    };
    let _ = writeln!(
        r,
        "# Sensitivity measurement (ISO 14839-3) — rig `{}`\n",
        m.rig
    );
    let _ = writeln!(r, "Made over `{}` in {mode}.\n", m.plan.iface);
    let f = m.design.frequencies_hz();
    let (f_lo, f_hi) = (
        f.first().copied().unwrap_or(0.0),
        f.last().copied().unwrap_or(0.0),
    );
    let d = &m.design;
    if d.kind == super::signal::ExcitationKind::SineSweep {
        let _ = writeln!(
            r,
            "Excitation: stepped sine (`sine-sweep`), peak {:.2} µm added to the sensor signal \
             the controller receives, one axis and one frequency at a time; {} frequencies \
             log-spaced from {f_lo:.2} to {f_hi:.1} Hz at {} Hz, each in blocks of whole \
             periods (at least {} samples, so the single-bin DFT is leakage-free, no window); \
             per frequency a settling time of at least {} periods and at least {:.3} s \
             (ln(1/{}) / (2π·{}·f₁), a closed-loop mode of damping ratio {} at the rotor's \
             lowest natural frequency f₁ decayed to {} %; rounded up to whole blocks), then {} \
             averaged blocks; {:.1} s per axis, {:.1} s in all; rotor at standstill, \
             levitated.\n",
            m.plan.amplitude_m * 1e6,
            d.lines(),
            d.rate_hz,
            super::signal::MIN_BLOCK_SAMPLES,
            m.plan.settle_periods,
            m.line_settle_s,
            super::SETTLE_RESIDUE,
            super::SETTLE_DAMPING_RATIO,
            super::SETTLE_DAMPING_RATIO,
            100.0 * super::SETTLE_RESIDUE,
            d.blocks,
            d.duration_per_axis_s(),
            m.duration_s()
        );
    } else {
        let n = d.steps[0].table_m.len();
        let _ = writeln!(
            r,
            "Excitation: {}, peak {:.2} µm added to the sensor signal the controller receives, \
             one axis at a time; {} lines from {f_lo:.2} to {f_hi:.1} Hz, period {n} samples \
             ({:.3} s at {} Hz), {} settling + {} averaged periods per axis; {:.1} s per axis, \
             {:.1} s in all; rotor at standstill, levitated.\n",
            d.kind.name(),
            m.plan.amplitude_m * 1e6,
            d.lines(),
            n as f64 / d.rate_hz,
            d.rate_hz,
            d.steps[0].settle_blocks,
            d.blocks,
            d.duration_per_axis_s(),
            m.duration_s()
        );
    }
    let _ = writeln!(
        r,
        "## Verdict per axis\n\nZone limits of the peak sensitivity: A/B {} ({:.1} dB), B/C \
         {} ({:.1} dB), C/D {} ({:.1} dB). {} Peak over the lines with coherence \
         γ² ≥ {MIN_COHERENCE}.\n",
        SENSITIVITY_LIMITS[0],
        db(SENSITIVITY_LIMITS[0]),
        SENSITIVITY_LIMITS[1],
        db(SENSITIVITY_LIMITS[1]),
        SENSITIVITY_LIMITS[2],
        db(SENSITIVITY_LIMITS[2]),
        amb_rig::zones::SENSITIVITY_SOURCE
    );
    let dev = agreement(m);
    let _ = writeln!(
        r,
        "| axis | peak \\|G_s\\| measured | at | zone | analytic peak (fine grid) | analytic zone | agreement with the analytic G_s |\n|---|---|---|---|---|---|---|"
    );
    for (a, d) in m.axes.iter().zip(&dev) {
        let (peak, at, zone) = match a.peak(MIN_COHERENCE) {
            Some((g, f)) => (
                format!("{:.2} ({:.1} dB)", g, db(g)),
                format!("{f:.1} Hz"),
                Zone::of(g, &SENSITIVITY_LIMITS).letter().to_string(),
            ),
            None => ("—".into(), "—".into(), "no coherent line".into()),
        };
        let (mp, mz) = match a.model_peak {
            Some((g, f)) => (
                format!("{:.2} ({:.1} dB) at {f:.1} Hz", g, db(g)),
                Zone::of(g, &SENSITIVITY_LIMITS).letter().to_string(),
            ),
            None => ("—".into(), "—".into()),
        };
        let dv = d.map_or("—".into(), |g| {
            format!(
                "{}: {} of {} lines outside, largest deviation {:.1} % ({:.2} of the \
                 tolerance), peak {:+.2} dB",
                if g.ok() { "**agrees**" } else { "**differs**" },
                g.outside,
                g.lines,
                100.0 * g.max_relative,
                g.max_ratio,
                g.peak_db
            )
        });
        let _ = writeln!(
            r,
            "| {} | {peak} | {at} | {zone} | {mp} | {mz} | {dv} |",
            a.name
        );
    }
    match m.plan.target {
        Some(target) => {
            let met = m.axes.iter().all(|a| a.zone().is_some_and(|z| z <= target));
            let _ = writeln!(
                r,
                "\nDesign target: zone {} on every axis — **{}**.",
                target.letter(),
                if met { "met" } else { "not met" }
            );
        }
        None => {
            let _ = writeln!(
                r,
                "\nNo design target was given (`--target`): the zones are stated, not judged."
            );
        }
    }
    if let Some(note) = amplifier_note(m) {
        let _ = writeln!(
            r,
            "\n## Why the measured zone is worse than the analytic one\n\n{note}"
        );
    }
    validity(m, &mut r);
    delay_and_model(m, &mut r);
    r
}

/// The least describing-function gain of the amplifier's band a commissioning line must
/// see for its measurement to count as linear. Ground: the report's peak agreement is 0.5 dB
/// (6 %); a loop gain within 5 % of the linear one keeps the peak within it.
pub const LINEAR_GAIN: f64 = 0.95;

/// The describing function of a dead band of half-width D for a sine of amplitude A ≥ D,
/// as a function of D/A: N = 1 − (2/π)·(asin(D/A) + (D/A)·√(1 − (D/A)²)) (1 for D = 0,
/// 0 for A = D).
pub fn dead_band_gain(d_over_a: f64) -> f64 {
    let x = d_over_a.clamp(0.0, 1.0);
    1.0 - 2.0 / std::f64::consts::PI * (x.asin() + x * (1.0 - x * x).sqrt())
}

/// D/A at which [`dead_band_gain`] is [`LINEAR_GAIN`] (bisection; the gain falls with D/A).
pub fn linear_band_ratio() -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if dead_band_gain(mid) > LINEAR_GAIN {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The excitation amplitude (one line, as the stepped sine plays it) at which axis `a`'s
/// line at its analytic peak commands a current large enough for the amplifier's band
/// ([`Measurement::amplifier_band_a`]) to cost at most 1 − [`LINEAR_GAIN`] of the gain: the
/// current amplitude band/[`linear_band_ratio`] over |H·G_s| there, m. None without a band
/// or an analytic model.
pub fn linear_amplitude_m(m: &Measurement, a: &super::AxisResult) -> Option<f64> {
    (m.amplifier_band_a > 0.0)
        .then_some(())
        .and(a.model_current_a_per_m)
        .map(|k| m.amplifier_band_a / linear_band_ratio() / k)
}

/// Why axes measure a worse zone than the analytic one, when the amplifier has a band (dead
/// space, relay) the linear model drops; None otherwise.
fn amplifier_note(m: &Measurement) -> Option<String> {
    if m.amplifier_band_a <= 0.0 {
        return None;
    }
    let worse: Vec<&super::AxisResult> = m
        .axes
        .iter()
        .filter(|a| {
            let model = a.model_peak.map(|p| Zone::of(p.0, &SENSITIVITY_LIMITS));
            a.zone().zip(model).is_some_and(|(z, mz)| z > mz)
        })
        .collect();
    if worse.is_empty() {
        return None;
    }
    let mut t = format!(
        "On {} the measured zone is worse than the analytic one. The analytic model takes the \
         amplifier as ideal; this rig's has a band of {:.3} A (its input dead space and, for a \
         relay, the current-error band it does not switch in) in which a change of the \
         command does not reach the coil. A line whose commanded current is not well above \
         it meets a smaller loop gain, and the sensitivity near the peak rises. A dead band \
         keeps a sine's describing-function gain ≥ {LINEAR_GAIN} (the peak's 0.5 dB) only \
         for an amplitude ≥ {:.1} × the band, {:.2} A of control current.",
        worse
            .iter()
            .map(|a| a.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        m.amplifier_band_a,
        1.0 / linear_band_ratio(),
        m.amplifier_band_a / linear_band_ratio()
    );
    for a in &worse {
        let (Some(d), Some((g, f))) = (linear_amplitude_m(m, a), a.model_peak) else {
            continue;
        };
        let zone_a = amb_rig::zones::VIBRATION_AB * m.clearance_m / (g + 1.0);
        let current = m.amplifier_band_a / linear_band_ratio();
        let _ = write!(
            t,
            "\n- {}: at the analytic peak ({f:.1} Hz, |H·G_s| = {:.0} A/m) the measurement is \
             linear enough from a stepped sine of {:.1} µm (`--excitation sine-sweep \
             --amplitude {:.1e}`); ISO 14839-2 zone A allows {:.1} µm there \
             (0.3·C_min/(|G_s| + 1)) and the linear range {:.2} A. {}",
            a.name,
            a.model_current_a_per_m.unwrap_or(f64::NAN),
            d * 1e6,
            d,
            zone_a * 1e6,
            m.bias_a,
            if d <= zone_a && current < m.bias_a {
                "It is reachable: measure at that amplitude."
            } else {
                "It is not reachable on this rig: with this amplifier the measured zone is \
                 the amplifier's as much as the controller's; `--set 'amplifier={ type = \
                 \"ideal\", lag_samples = 1, max_current = 8.0 }'` measures the controller \
                 alone."
            }
        );
    }
    Some(t)
}

/// The report's validity section: the excitation stayed in zone A and in the linear range,
/// the supervision did not trip, the sources of the zone limits.
fn validity(m: &Measurement, r: &mut String) {
    let _ = writeln!(r, "\n## Validity of the measurement\n");
    // The comparison printed is the one that holds, so the sentence never contradicts its
    // verdict ("268 µm ≥ 75 µm: NO", not "268 µm < 75 µm: NO").
    let (zone_a, linear) = (m.in_zone_a(), m.in_linear_range());
    let _ = writeln!(
        r,
        "- Rotor in ISO 14839-2 zone A while exciting (largest displacement at a sensor \
         {:.2} µm {} {}·C_min = {:.2} µm): **{}**.",
        m.peak_displacement_m * 1e6,
        if zone_a { "<" } else { "≥" },
        amb_rig::zones::VIBRATION_AB,
        amb_rig::zones::VIBRATION_AB * m.clearance_m * 1e6,
        if zone_a {
            "yes"
        } else {
            "NO — measurement not valid"
        }
    );
    let _ = writeln!(
        r,
        "- Linear range (largest control current {:.3} A {} bias {:.2} A, {}): **{}**.",
        m.peak_control_a,
        if linear { "<" } else { "≥" },
        m.bias_a,
        if linear {
            "both coils conducting"
        } else {
            "a coil's current reached zero"
        },
        if linear {
            "yes"
        } else {
            "NO — the coils saturated"
        }
    );
    if m.design.steps.len() > 1 {
        if let (Some((ad, d)), Some((ac, c))) = (m.worst_displacement(), m.worst_current()) {
            let _ = writeln!(
                r,
                "- Per frequency: the largest displacement {:.2} µm ({ad} at {:.2} Hz), the \
                 largest control current {:.3} A ({ac} at {:.2} Hz) — every frequency is \
                 within both checks when these are.",
                d.peak_displacement_m * 1e6,
                d.frequency_hz,
                c.peak_control_a,
                c.frequency_hz
            );
        }
    }
    let _ = writeln!(
        r,
        "- Amplitude rule: peak excitation ≤ 0.05·C_min = {:.2} µm by default, so that \
         (|G_s| + 1)·d stays below 0.3·C_min for |G_s| up to 5.",
        0.05 * m.clearance_m * 1e6
    );
    let _ = writeln!(r, "- ISO 14839-2: {}", amb_rig::zones::VIBRATION_SOURCE);
    let s = &m.summary;
    let _ = writeln!(
        r,
        "- Supervision: {}, {}, {}.",
        crate::words::count(s.watchdog_trips, "trip"),
        crate::words::count(s.touchdown_contacts, "touchdown contact"),
        crate::words::count(s.lockstep_timeouts, "lock-step timeout")
    );
}

/// The report's loop-delay and analytic-model sections and how to read the files.
fn delay_and_model(m: &Measurement, r: &mut String) {
    let d = &m.summary.loop_delay;
    let _ = writeln!(
        r,
        "\n## Loop delay\n\nτ end to end (loop frame sent → the command echoing its counter \
         seen by the loop): mean {:.1} µs, p99 {}, max {:.1} µs over {} frames; commands \
         applied at most {} period(s) old. Phase it costs at {:.0} Hz: {:.2}° (p99 {:.2}°). In \
         lock-step τ is the controller's round trip in wall time and does not enter the \
         virtual-time loop; the controller's own sample delay is in G_s.",
        d.tau_us.mean,
        d.tau_us.text(d.tau_us.p99),
        d.tau_us.max,
        d.tau_us.count,
        d.command_age_periods_max,
        d.crossover_hz,
        d.phase_cost_deg,
        d.phase_cost_deg_p99
    );
    let _ = writeln!(
        r,
        "\n## Analytic model\n\nThe analytic G_s is that of the rig's own `[controller]` \
         (src/commission/model.rs: the modal plant discretized with a zero-order hold, the \
         controller's law, velocity filter, notches, computation delay and amplifier lag as \
         transfer functions at z = e^{{jωT}}). It is the controller under test only when the \
         controller on the bus is `amb-hil controller` with this rig."
    );
    let _ = writeln!(
        r,
        "\nTolerance: at every line with γ² ≥ {MIN_COHERENCE}, |G_meas − G_model| ≤ \
         {TOLERANCE_SIGMAS}σ + {:.0} %·max(|G_model|, 1), σ = |G|·√((1 − γ²)/(P·γ²)) the scatter of the \
         mean of P periods under output noise (sensor noise, ADC and CAN quantization, the \
         relay's switching); the {:.0} % covers what the linear model leaves out (the inner \
         damping's describing function, exact for one harmonic only, is most of it; the \
         plant's integration error); and the peak over the \
         lines within {TOLERANCE_PEAK_DB} dB. The measured peak can only be as fine as the \
         lines: the analytic peak on a fine grid ({} points per decade) says where the true \
         peak lies.",
        100.0 * TOLERANCE_RELATIVE,
        100.0 * TOLERANCE_RELATIVE,
        super::FINE_POINTS_PER_DECADE
    );
    for n in &m.model_notes {
        let _ = writeln!(r, "- {n}");
    }
    let _ = writeln!(
        r,
        "\n## How to read this\n\n`bode.png`: |G_s| in dB (markers: measured, dots for x \
         and crosses for y; lines: analytic, solid for x and dashed for y) over the zone \
         bands A–D; the peak, usually near the crossover of the loop \
         gain, decides the zone. `coherence.png`: γ² near 1 means the response at that line \
         is the excitation's (noise, drift or a non-linearity lower it). `sensitivity.csv`: \
         every line, measured and analytic."
    );
}

/// Logs each axis's peak |G_s| and zone and the files; warns when a coil current reached
/// zero (the response is not linear).
pub fn announce(m: &Measurement, files: &[PathBuf]) {
    for ax in &m.axes {
        if let Some((g, f)) = ax.peak(MIN_COHERENCE) {
            tracing::info!(
                "{}: peak |G_s| {:.2} ({:.1} dB) at {f:.1} Hz: ISO 14839-3 zone {}",
                ax.name,
                g,
                db(g),
                Zone::of(g, &SENSITIVITY_LIMITS).letter()
            );
        }
    }
    tracing::info!(
        "wrote {}",
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !m.in_linear_range() {
        tracing::warn!(
            "the control current reached {:.2} A ≥ the bias {:.2} A (a coil went to zero): \
             the response is not linear; lower --amplitude",
            m.peak_control_a,
            m.bias_a
        );
    }
}

/// Why the measurement is not valid (None: it is): the rotor left zone A while exciting.
pub fn invalid(m: &Measurement, out: &Path) -> Option<String> {
    (!m.in_zone_a()).then(|| {
        format!(
            "the rotor left zone A while exciting ({:.1} µm ≥ 0.3·C_min): lower --amplitude; \
             the report in {} is not valid",
            m.peak_displacement_m * 1e6,
            out.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dead band's describing function is the first harmonic of the band's output for a
    /// sine: (2/π)∫₀^π max(|A sin θ| − D, 0)·sign·sin θ dθ / A, integrated numerically (10⁵
    /// midpoints) at D/A = 0, 0.04, 0.3 and 0.9; and [`linear_band_ratio`] is where it is
    /// [`LINEAR_GAIN`].
    #[test]
    fn dead_band_gain_is_the_first_harmonic() {
        for ratio in [0.0, 0.04, 0.3, 0.9] {
            let n = 100_000;
            let h: f64 = (0..n)
                .map(|i| {
                    let th = (i as f64 + 0.5) / n as f64 * std::f64::consts::PI;
                    (th.sin() - ratio).max(0.0) * th.sin()
                })
                .sum::<f64>()
                * std::f64::consts::PI
                / n as f64
                * 2.0
                / std::f64::consts::PI;
            assert!((h - dead_band_gain(ratio)).abs() < 1e-6, "{ratio}: {h}");
        }
        assert!((dead_band_gain(linear_band_ratio()) - LINEAR_GAIN).abs() < 1e-9);
    }
}
