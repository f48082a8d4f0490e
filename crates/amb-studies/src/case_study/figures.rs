//! The case study's figures 1–6 and the spectral analysis behind statements (c) and (d).

use super::*;
use crate::plot::{Chart, Curve, Mark, Stroke, Tick};

/// A `len` s window of the run-up centred on the time it passes `f` Hz (the last `len` s for
/// a speed it does not reach; `end`: the run's last time): (start, rows).
fn window_at(t: &Traces, end: f64, f: f64, len: f64) -> (f64, std::ops::Range<usize>) {
    let tc = analysis::time_at_speed(&t.t, &t.speed, f).unwrap_or(end);
    let t0 = (tc - 0.5 * len).min(end - len).max(0.0);
    (t0, analysis::time_window(&t.t, t0, t0 + len))
}

/// The 23 Hz spectra and the tracked first-flexural peak of every sensor for both δ (the
/// figure's sensor first): the figures 5 and 6 and statements (c) and (d) read them.
fn spectra(s: &Study, end: f64) -> Result<(Vec<String>, Vec<SensorSpec>)> {
    let (args, model, mode, maps) = (s.args, &s.model, s.mode, &s.maps);
    let scale = s.args.duration_scale;
    // Figures 5 and 6 for every sensor: the first flexural mode shows much more at some
    // sections than at others (AMB B sits near a node of mode 3 on the RSM rotor).
    let mut sensors = vec![args.sensor.clone()];
    for st in model.stations_of(amb_core::rotor::StationKind::Sensor) {
        if !sensors.contains(&st.name) {
            sensors.push(st.name.clone());
        }
    }
    let mut spec: Vec<SensorSpec> = Vec::new();
    for sensor in &sensors {
        for (i, (run, d)) in s.runs.iter().zip(DELTAS).enumerate() {
            let t = Traces::of(run, sensor)?;
            let (_, r) = window_at(&t, end, 23.0, 4.0);
            let speed = mean(t.speed[r.clone()].iter().copied());
            let sp = analysis::spectrum(&t.x[r], t.rate_hz);
            let rot = analysis::peak_in(&sp, speed - EXCLUDE_HZ, speed + EXCLUDE_HZ);
            let flex = distinct_peak(&sp, flexural_band(&maps[i], mode, speed), speed);
            let mut floor: Vec<f64> = sp
                .iter()
                .filter(|(f, _)| *f >= 1.0 && *f <= 50.0)
                .map(|p| p.1)
                .collect();
            let tracked = analysis::track_peak(
                &t.t,
                &t.speed,
                &t.x,
                t.rate_hz,
                (4.0 * scale.min(1.0), 1.0 * scale.min(1.0)),
                |f| flexural_band(&maps[i], mode, f),
                EXCLUDE_HZ,
            );
            spec.push(SensorSpec {
                sensor: sensor.clone(),
                delta: d,
                floor: median(&mut floor),
                spectrum: sp.into_iter().filter(|p| p.0 <= 50.0).collect(),
                rot,
                flex,
                tracked,
            });
        }
    }
    Ok((sensors, spec))
}

/// Figure 5: the spectra of sensor x at 23 Hz (one per sensor and δ); the closed-loop
/// frequencies of the flexural modes `flexural` as ticks at the top (they are no spectral
/// lines); each spectrum's distinct first-flexural line (statement (c)) circled; and a panel
/// below of the first-flexural `band` (Hz) alone, where that line is not dwarfed by the
/// rotation line.
fn fig5_chart(spec: &[SensorSpec], flexural: &[ModeEigen], mode: usize, band: (f64, f64)) -> Chart {
    let curves = |keep: &dyn Fn(f64) -> bool| -> Vec<Curve> {
        spec.iter()
            .enumerate()
            .map(|(i, s)| {
                let pts = s.spectrum.iter().filter(|p| keep(p.0));
                Curve::line(
                    format!("{} {}", s.sensor, delta_name(s.delta)),
                    PALETTE[i % 4],
                    pts.map(|p| (p.0, p.1 * UM)).collect(),
                )
            })
            .collect()
    };
    let marks: Vec<Mark> = spec
        .iter()
        .filter_map(|s| s.flex)
        .map(|(f, a)| Mark {
            at: (f, a * UM),
            group: format!("first-flexural line (mode {}), statement (c)", mode + 1),
        })
        .collect();
    let ticks = flexural
        .iter()
        .enumerate()
        .map(|(i, m)| Tick {
            x: m.frequency_hz,
            group: format!(
                "mode {} {} {:.2} Hz (closed loop)",
                m.mode + 1,
                whirl_word(m.whirl),
                m.frequency_hz
            ),
            color: PALETTE[4 + i % 4],
        })
        .collect::<Vec<_>>();
    let in_band = |f: f64| f >= band.0 && f <= band.1;
    Chart {
        title: "Fig. 5: spectrum of sensor x at 23 Hz (4 s window, Hann)".into(),
        x_label: "frequency [Hz]".into(),
        y_label: "amplitude [µm]".into(),
        curves: curves(&|_| true),
        marks: marks.clone(),
        ticks: ticks.clone(),
        below: vec![Chart {
            title: format!(
                "the first-flexural band {:.1}–{:.1} Hz alone",
                band.0, band.1
            ),
            x_label: "frequency [Hz]".into(),
            y_label: "amplitude [µm]".into(),
            curves: curves(&in_band),
            marks: marks.into_iter().filter(|m| in_band(m.at.0)).collect(),
            ticks: ticks.into_iter().filter(|t| in_band(t.x)).collect(),
            ..Chart::default()
        }],
        ..Chart::default()
    }
}

/// Figures 1–6 (PNG and SVG in the output folder) and the spectral figures behind (c) and (d).
pub(super) fn write(s: &Study) -> Result<Figures> {
    let args = s.args;
    let mode = s.mode;
    let maps = &s.maps;
    let runs = &s.runs;
    let out = &s.args.out;
    let traces = runs
        .iter()
        .map(|r| Traces::of(r, &args.sensor))
        .collect::<Result<Vec<_>>>()?;
    // Figure 1: displacement vs rotation frequency.
    let amp: Vec<Vec<(f64, f64)>> = traces
        .iter()
        .map(|t| analysis::amplitude_vs_speed(&t.speed, &t.x, &t.y, 0.25))
        .collect();
    // Beside the largest radius (dotted; it holds the static offset of the amplifier's dead
    // space) the synchronous 1× amplitude (solid), as a run-up is read.
    let mut fig1 = Vec::new();
    for (i, ((a, t), d)) in amp.iter().zip(&traces).zip(DELTAS).enumerate() {
        let um = |p: &(f64, f64)| (p.0, p.1 * UM);
        let sync = analysis::synchronous_vs_speed(&t.t, &t.speed, &t.x, &t.y, 0.25);
        fig1.push(
            Curve::line(
                format!("{}, largest radius", delta_name(d)),
                PALETTE[i],
                a.iter().map(um).collect(),
            )
            .with_stroke(Stroke::Dotted),
        );
        fig1.push(Curve::line(
            format!("{}, 1×", delta_name(d)),
            PALETTE[i],
            sync.iter().map(um).collect(),
        ));
    }
    Chart {
        title: format!(
            "Fig. 1: {} AMB sensor, displacement vs rotation frequency",
            args.sensor
        ),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "per 0.25 Hz: largest radius, 1× [µm]".into(),
        curves: fig1,
        ..Chart::default()
    }
    .write(out, "fig1_displacement_vs_speed")?;

    // Figures 2–4: oscillations at 10, 22, 25 Hz (1 s windows of the run-up).
    let end = traces[0].t.last().copied().unwrap_or(0.0);
    let window_at = |t: &Traces, f: f64, len: f64| window_at(t, end, f, len);
    for (fig, f) in [(2, 10.0), (3, 22.0), (4, 25.0)] {
        LineChart {
            title: format!(
                "Fig. {fig}: {} sensor x at {f} Hz (run-up window)",
                args.sensor
            ),
            x_label: "time in window [s]".into(),
            y_label: "displacement x [µm]".into(),
            series: traces
                .iter()
                .zip(DELTAS)
                .enumerate()
                .map(|(i, (t, d))| {
                    let (t0, r) = window_at(t, f, 1.0);
                    series(
                        delta_name(d),
                        i,
                        r.map(|k| (t.t[k] - t0, t.x[k] * UM)).collect(),
                    )
                })
                .collect(),
        }
        .write(out, &format!("fig{fig}_oscillations_{f}hz"))?;
    }

    let (sensors, spec) = spectra(s, end)?;
    // One curve per (sensor, δ), points in µm.
    let per_spec = |points: &dyn Fn(&SensorSpec) -> Vec<(f64, f64)>| -> Vec<Series> {
        spec.iter()
            .enumerate()
            .map(|(i, s)| {
                let pts = points(s).into_iter().map(|p| (p.0, p.1 * UM)).collect();
                series(
                    format!("{} {}", s.sensor, delta_name(s.delta)),
                    i % PALETTE.len(),
                    pts,
                )
            })
            .collect()
    };
    // Figure 5 marks the closed-loop frequencies of the flexural modes at 23 Hz (δ = 0.05).
    let at23 = point_at(&maps[0], 23.0);
    let flexural: Vec<ModeEigen> = at23
        .modes
        .iter()
        .filter(|m| s.model.kind(m.mode) == ModeKind::Flexural && m.frequency_hz <= 50.0)
        .copied()
        .collect();
    let band = maps
        .iter()
        .map(|m| flexural_band(m, mode, 23.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (lo, hi)| {
            (a.min(lo), b.max(hi))
        });
    fig5_chart(&spec, &flexural, mode, band).write(out, "fig5_spectrum_23hz")?;
    LineChart {
        title: format!(
            "Fig. 6: first flexural mode (mode {}) peak in the sensor x spectra, log scale",
            mode + 1
        ),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "peak amplitude [log₁₀ µm]".into(),
        series: per_spec(&|s| {
            s.tracked
                .iter()
                .filter(|q| q.amplitude > 0.0)
                .map(|q| (q.speed_hz, (q.amplitude * UM).log10() / UM))
                .collect()
        }),
    }
    .write(out, "fig6_first_flexural_peak")?;

    Ok(Figures { amp, sensors, spec })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Figure 5 of four synthetic spectra (a floor of 0.01 µm, the rotation line 0.6 µm at
    /// 23 Hz, a first-flexural line 0.05 µm at 15.5 Hz): the title fits the picture (no title
    /// pixel within 20 px of either side); the closed-loop frequencies are ticks, not
    /// vertical lines or curves; every first-flexural line is circled, and in the panel
    /// below, the band 12.8–17 Hz alone, its circle lies in the upper half of the plot (on
    /// the full range it is at a twelfth of the height).
    #[test]
    fn fig5_ticks_the_modes_and_shows_the_first_flexural_line() {
        let spectrum: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let f = k as f64 * 0.25;
                let line = |f0: f64, a: f64| a * (-((f - f0) / 0.3).powi(2)).exp();
                (f, 1e-8 + line(23.0, 6e-7) + line(15.5, 5e-8))
            })
            .collect();
        let spec: Vec<SensorSpec> = ["upper", "lower"]
            .iter()
            .flat_map(|s| DELTAS.map(|d| (s.to_string(), d)))
            .map(|(sensor, delta)| SensorSpec {
                sensor,
                delta,
                spectrum: spectrum.clone(),
                rot: Some((23.0, 6e-7)),
                flex: Some((15.5, 5e-8)),
                floor: 1e-8,
                tracked: vec![],
            })
            .collect();
        let eigen = |whirl, frequency_hz| ModeEigen {
            mode: 2,
            whirl,
            frequency_hz,
            growth_rate_per_s: -1.0,
            damping_ratio: 0.01,
            log_decrement: 0.06,
            share: 1.0,
        };
        let flexural = [eigen(Whirl::Forward, 15.0), eigen(Whirl::Backward, 14.8)];
        let chart = fig5_chart(&spec, &flexural, 2, (12.8, 17.0));
        assert!(chart.vlines.is_empty() && chart.curves.len() == 4);
        assert_eq!(chart.ticks.len(), 2);
        assert_eq!(chart.marks.len(), 4);
        let low = &chart.below[0];
        assert!(low
            .curves
            .iter()
            .all(|c| c.points.iter().all(|p| p.0 >= 12.8 && p.0 <= 17.0)));
        let r = chart.render((1000, chart.height_px())).unwrap();
        let dark = |x: u32, y: u32| {
            let p = r.pixel(x, y);
            p.0 < 100 && p.1 < 100 && p.2 < 100
        };
        let title: Vec<u32> = (0..r.width)
            .filter(|&x| (0..28).any(|y| dark(x, y)))
            .collect();
        assert!(!title.is_empty());
        assert!(
            title[0] >= 20 && *title.last().unwrap() < r.width - 20,
            "title from {} to {}",
            title[0],
            title.last().unwrap()
        );
        let (xs, ys) = &r.layout.below[0].plot;
        let pts = || low.curves.iter().flat_map(|c| c.points.iter().copied());
        let (x0, x1) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
        let (lo, hi) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
        let (y0, y1) = (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo));
        let row = ys.end as f64 - 1.0 - (0.05 - y0) / (y1 - y0) * (ys.len() as f64 - 1.0);
        assert!(
            row < (ys.start + ys.len() as i32 / 2) as f64,
            "circle at row {row}"
        );
        let col = xs.start as f64 + (15.5 - x0) / (x1 - x0) * (xs.len() as f64 - 1.0);
        let ring = (-8..=8)
            .flat_map(|dy| (-8..=8).map(move |dx| (dx, dy)))
            .filter(|&(dx, dy)| dark((col as i32 + dx) as u32, (row as i32 + dy) as u32))
            .count();
        assert!(
            ring > 10,
            "no circle at the first-flexural line ({ring} px)"
        );
    }
}
