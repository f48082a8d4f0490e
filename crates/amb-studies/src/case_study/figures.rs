//! The case study's figures 1–6 and the spectral analysis behind statements (c) and (d).

use super::*;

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
    LineChart {
        title: format!(
            "Fig. 1: {} AMB sensor, displacement vs rotation frequency",
            args.sensor
        ),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "largest radius per 0.25 Hz [µm]".into(),
        series: amp
            .iter()
            .zip(DELTAS)
            .enumerate()
            .map(|(i, (a, d))| {
                series(
                    delta_name(d),
                    i,
                    a.iter().map(|p| (p.0, p.1 * UM)).collect(),
                )
            })
            .collect(),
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
    let top = spec
        .iter()
        .flat_map(|s| s.spectrum.iter().map(|p| p.1))
        .fold(0.0, f64::max)
        * UM;
    let mut fig5 = per_spec(&|s| s.spectrum.clone());
    for m in at23
        .modes
        .iter()
        .filter(|m| s.model.kind(m.mode) == ModeKind::Flexural && m.frequency_hz <= 50.0)
    {
        fig5.push(Series {
            name: format!(
                "mode {} {} {:.2} Hz (closed loop)",
                m.mode + 1,
                whirl_word(m.whirl),
                m.frequency_hz
            ),
            points: vec![(m.frequency_hz, 0.0), (m.frequency_hz, top)],
            color: PALETTE[(4 + m.mode) % PALETTE.len()],
            markers: m.whirl == Whirl::Backward,
        });
    }
    LineChart {
        title: "Fig. 5: spectrum of sensor x at 23 Hz (4 s run-up window, Hann); vertical: \
                closed-loop flexural frequencies"
            .into(),
        x_label: "frequency [Hz]".into(),
        y_label: "amplitude [µm]".into(),
        series: fig5,
    }
    .write(out, "fig5_spectrum_23hz")?;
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
