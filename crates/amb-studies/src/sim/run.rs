//! One offline run of a rig and a scenario with the built-in controller, as fast as the
//! machine allows ([`run_scenario`]): the telemetry (in memory, and streamed to a CSV file),
//! the summary with the ISO 14839-2 zones, and the pictures.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use amb_core::plant::PlantFault;
use amb_core::rotor::StationKind;
use amb_rig::assembly::{controller_of, min_clearance_m};
use amb_rig::config::{load_rig, Override, Rig};
use amb_rig::scenario::Scenario;
use amb_rig::zones::vibration_zone;

use super::analysis;
use super::telemetry::{CsvWriter, SimulationLayout};
use super::Simulation;
use crate::plot::{Chart, Curve, Stroke, VLine, PALETTE};
use crate::{Error, Result};

/// What a run leaves in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SimulationSummary {
    /// Rig name.
    pub rig: String,
    /// Scenario name.
    pub scenario: String,
    /// Plant steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall-clock time of the steps — for `simulate` until `telemetry.csv` is complete
    /// (written alongside by its thread) — not of building the model or the analysis after, s.
    pub wall_s: f64,
    /// simulated_s / wall_s.
    pub real_time_factor: f64,
    /// Polling rate, Hz.
    pub rate_hz: f64,
    /// Largest radius per sensor, m.
    pub peak_displacement_m: serde_json::Map<String, serde_json::Value>,
    /// Per sensor: (rotation frequency bin Hz, largest radius m).
    pub amplitude_vs_speed: serde_json::Map<String, serde_json::Value>,
    /// Smallest touchdown clearance C_min, m (None: no touchdown bearings).
    pub clearance_m: Option<f64>,
    /// Per sensor: its largest radius judged by ISO 14839-2 (zone, pass per limit at 0.3,
    /// 0.4, 0.5·C_min); empty without touchdown bearings.
    pub vibration_zones: serde_json::Map<String, serde_json::Value>,
    /// Touchdown contacts begun.
    pub contact_events: u64,
    /// Why the run stopped early, if it did (its message in `summary.json`).
    #[serde(serialize_with = "message_of")]
    pub fault: Option<PlantFault>,
    /// Start-up warnings of the integrator.
    pub warnings: Vec<String>,
}

/// A plant fault as its message (`null` when there is none).
fn message_of<S: serde::Serializer>(
    f: &Option<PlantFault>,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    match f {
        Some(f) => s.collect_str(f),
        None => s.serialize_none(),
    }
}

/// Loads the rig of an offline run (the scenario's overrides, then `extra`) — refusing a
/// scenario with faults or expectations only the emulator can answer — and checks what the run
/// needs of it beyond the rig file: the plant sections, the built-in controller, the
/// scenario's initial modes against the rig's modes and the telemetry memory. No model is
/// built, so this is cheap.
pub fn prepare(rig_path: &Path, scenario: &Scenario, extra: &[Override]) -> Result<Rig> {
    if let Some(f) = scenario.faults.first() {
        return Err(Error::Config {
            file: f.file.clone(),
            line: f.line,
            key: "fault".into(),
            message: "faults are played by the emulator (`amb-hil run`, `hil/rehearsal`): an \
                      offline run has no bus or controller to fail"
                .into(),
        });
    }
    crate::expect::refuse_emulator_only(&scenario.expectations)?;
    let mut all = scenario.overrides.clone();
    all.extend_from_slice(extra);
    let rig = load_rig(rig_path, &all)?;
    rig.plant_config()?;
    controller_of(&rig)?;
    check_scenario(&rig, scenario)?;
    Ok(rig)
}

/// What a scenario asks of a rig: its initial modes among the rig's modes, its telemetry
/// within memory at the rig's rate.
pub fn check_scenario(rig: &Rig, scenario: &Scenario) -> Result<()> {
    scenario.check_memory(rig.loop_rate_hz)?;
    if let Some(m) = scenario.initial_modes.iter().find(|m| m.mode >= rig.modes) {
        let at = scenario
            .duration_at
            .as_ref()
            .map_or(scenario.name.clone(), |(p, _)| p.display().to_string());
        return Err(Error::Usage(format!(
            "{at}: initial mode {} but the rig keeps {} modes ([model] modes)",
            m.mode + 1,
            rig.modes
        )));
    }
    Ok(())
}

/// The scenario's expectations checked against an offline run's telemetry.
pub fn check_expectations(scenario: &Scenario, run: &Run) -> Result<Vec<crate::expect::Check>> {
    let names: Vec<String> = run.layout.columns.iter().map(|(n, _)| n.clone()).collect();
    let cols: Vec<Vec<f64>> = (0..names.len())
        .map(|c| run.rows.iter().map(|r| r[c]).collect())
        .collect();
    crate::expect::check_offline(
        &scenario.expectations,
        &crate::expect::Telemetry {
            names: &names,
            cols: &cols,
        },
        run.summary.clearance_m,
    )
}

/// A finished run: summary and the telemetry kept in memory (decimated).
pub struct Run {
    /// The summary.
    pub summary: SimulationSummary,
    /// Column layout.
    pub layout: SimulationLayout,
    /// Rows, one per `decimation` steps.
    pub rows: Vec<Vec<f64>>,
}

/// Runs a scenario on a rig (with extra overrides) and returns the run; `progress` draws a
/// progress line on stderr.
pub fn run_scenario(
    rig_path: &Path,
    scenario: &Scenario,
    extra: &[Override],
    progress: bool,
) -> Result<Run> {
    run_scenario_to(rig_path, scenario, extra, progress, None)
}

/// [`run_scenario`], writing the telemetry rows into the CSV file `telemetry` (its folder
/// created) as the run goes, from a writer thread ([`CsvWriter`]); the run's `wall_s` then
/// lasts until that file is complete.
pub fn run_scenario_to(
    rig_path: &Path,
    scenario: &Scenario,
    extra: &[Override],
    progress: bool,
    telemetry: Option<&Path>,
) -> Result<Run> {
    let rig = prepare(rig_path, scenario, extra)?;
    let mut sim = Simulation::new(&rig, scenario)?;
    for w in sim.plant.warnings() {
        tracing::warn!("{w}");
    }
    let layout = SimulationLayout::new(&sim, scenario.modal_telemetry);
    let total = sim.total_steps();
    let decimation = scenario.decimation.max(1) as u64;
    let mut rows = Vec::with_capacity((total / decimation + 1) as usize);
    let mut row = vec![0.0; layout.columns.len()];
    let mut csv = match telemetry {
        None => None,
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
            Some(CsvWriter::create(path, &layout.header(), row.len())?)
        }
    };
    let start = Instant::now();
    let mut fault = None;
    let mut last_progress = Instant::now();
    let mut peaks = vec![0.0f64; rig.sensors.len()];
    // Steps until the next telemetry row (a row at steps 0, N, 2N, …): a count-down instead
    // of a 64-bit division per step.
    let mut until_row = 0;
    for k in 0..total {
        if let Err(e) = sim.step() {
            fault = Some(e);
            break;
        }
        let d = &sim.plant.outputs().displacement;
        for (j, p) in peaks.iter_mut().enumerate() {
            // Squared radius per step (sqrt once at the end): hypot per step cost 3 %.
            let (x, y) = (d[2 * j].value, d[2 * j + 1].value);
            *p = p.max(x * x + y * y);
        }
        if until_row == 0 {
            until_row = decimation;
            layout.fill(&sim, &mut row);
            if let Some(w) = &mut csv {
                w.push(&row);
            }
            rows.push(row.clone());
        }
        until_row -= 1;
        if progress && last_progress.elapsed().as_millis() > 200 {
            last_progress = Instant::now();
            eprint!(
                "\r{}: {:5.1}% of {:.1} s simulated",
                scenario.name,
                100.0 * k as f64 / total as f64,
                scenario.duration_s
            );
        }
    }
    if let Some(w) = csv {
        w.finish()?;
    }
    if progress {
        eprintln!("\r{}: done{:40}", scenario.name, "");
    }
    let wall_s = start.elapsed().as_secs_f64();
    let steps = sim.plant.step_count();
    let simulated_s = sim.plant.time_s();
    let names: Vec<String> = sim
        .model
        .stations_of(StationKind::Sensor)
        .map(|s| s.name.clone())
        .collect();
    let speed: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    let mut peak_displacement_m = serde_json::Map::new();
    let mut amplitude = serde_json::Map::new();
    for (j, name) in names.iter().enumerate() {
        peak_displacement_m.insert(name.clone(), serde_json::json!(peaks[j].sqrt()));
        let x: Vec<f64> = rows.iter().map(|r| r[3 + 2 * j]).collect();
        let y: Vec<f64> = rows.iter().map(|r| r[4 + 2 * j]).collect();
        amplitude.insert(
            name.clone(),
            serde_json::json!(analysis::amplitude_vs_speed(
                &speed,
                &x,
                &y,
                AMPLITUDE_BIN_HZ
            )),
        );
    }
    let clearance_m = min_clearance_m(&rig)?;
    let mut vibration_zones = serde_json::Map::new();
    if let Some(c) = clearance_m {
        for (j, name) in names.iter().enumerate() {
            vibration_zones.insert(
                name.clone(),
                serde_json::json!(vibration_zone(peaks[j].sqrt(), c)),
            );
        }
    }
    let summary = SimulationSummary {
        rig: rig.name.clone(),
        scenario: scenario.name.clone(),
        steps,
        simulated_s,
        wall_s,
        real_time_factor: simulated_s / wall_s.max(1e-9),
        rate_hz: rig.loop_rate_hz,
        peak_displacement_m,
        amplitude_vs_speed: amplitude,
        clearance_m,
        vibration_zones,
        contact_events: sim.plant.contacts_started(),
        fault,
        warnings: sim.plant.warnings().to_vec(),
    };
    Ok(Run {
        summary,
        layout,
        rows,
    })
}

/// Writes `telemetry.csv` (the rows kept in memory, as [`CsvWriter`] writes them) and
/// `summary.json` into `dir`.
pub fn write_run(dir: &Path, run: &Run) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join("telemetry.csv");
    let mut text = run.layout.header().into_bytes();
    text.push(b'\n');
    for r in &run.rows {
        amb_emu::telemetry::format_row(r, &mut text);
    }
    std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
    write_summary(dir, run)
}

/// Writes `summary.json` into `dir` (which exists).
pub fn write_summary(dir: &Path, run: &Run) -> Result<()> {
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&run.summary).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))
}

/// Width of the rotation-frequency bins of the amplitude against speed, Hz.
pub const AMPLITUDE_BIN_HZ: f64 = 0.5;

/// Speed spread below which a run is at constant speed (one amplitude bin), Hz.
pub const CONSTANT_SPEED_HZ: f64 = 0.5;

/// The charts of a run, with their file stems: displacement x and y of each sensor against
/// time, a panel per sensor; amplitude against rotation frequency (the largest radius and
/// the 1× amplitude per bin), or for a run at constant speed (the speed spread
/// below [`CONSTANT_SPEED_HZ`]) the spectrum of each sensor's x over the second half instead;
/// the orbits of the last second, with equal axis scales.
pub fn charts(run: &Run) -> Vec<(&'static str, Chart)> {
    let charts = Charts::of(run);
    let mut out = Vec::new();
    if let Some(chart) = charts.displacement() {
        out.push(("displacement", chart));
    }
    let speed = run.rows.iter().map(|r| r[1]);
    let (lo, hi) = speed.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if hi - lo < CONSTANT_SPEED_HZ && run.rows.len() >= 8 {
        out.push(("spectrum", charts.spectrum(0.5 * (lo + hi))));
    } else {
        out.push(("amplitude_vs_speed", charts.amplitude_vs_speed()));
    }
    out.push(("orbits", charts.orbits()));
    out
}

/// The pictures of one run, a function each; the sensors are named as in its summary.
struct Charts<'a> {
    run: &'a Run,
    names: Vec<&'a str>,
}

/// Micrometres per metre.
const UM: f64 = 1e6;

impl<'a> Charts<'a> {
    fn of(run: &'a Run) -> Self {
        let names = run
            .summary
            .peak_displacement_m
            .keys()
            .map(|s| s.as_str())
            .collect();
        Charts { run, names }
    }

    fn title(&self, what: &str) -> String {
        format!(
            "{} / {}: {what}",
            self.run.summary.rig, self.run.summary.scenario
        )
    }

    fn color(j: usize) -> (u8, u8, u8) {
        PALETTE[2 + j % (PALETTE.len() - 2)]
    }

    /// One panel per sensor with its x and y (a horizontal rotor's sag is in y), x solid and
    /// y dashed and thinner, so neither hides the other where they overlap (a dense trace of
    /// y shows x between its dashes). None without sensors.
    fn displacement(&self) -> Option<Chart> {
        let (run, names, um) = (self.run, &self.names, UM);
        let title = |what: &str| self.title(what);
        let mut panels: Vec<Chart> = names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let axis = |k: usize| -> Vec<(f64, f64)> {
                    run.rows
                        .iter()
                        .map(|r| (r[0], r[3 + 2 * j + k] * um))
                        .collect()
                };
                Chart {
                    title: title(&format!("{name} sensor displacement")),
                    x_label: "time [s]".into(),
                    y_label: "displacement [µm]".into(),
                    curves: vec![
                        Curve::line(format!("{name} sensor, x"), PALETTE[2], axis(0)),
                        Curve {
                            width: 1,
                            ..Curve::line(format!("{name} sensor, y"), PALETTE[3], axis(1))
                                .with_stroke(Stroke::Dashed)
                        },
                    ],
                    ..Chart::default()
                }
            })
            .collect();
        if panels.is_empty() {
            return None;
        }
        let mut first = panels.remove(0);
        first.below = panels;
        Some(first)
    }

    /// The spectrum of each sensor's x over the second half of a run at constant speed.
    fn spectrum(&self, speed_hz: f64) -> Chart {
        let (run, names, um) = (self.run, &self.names, UM);
        let title = |what: &str| self.title(what);
        let color = Self::color;
        let dt = run.rows[1][0] - run.rows[0][0];
        let rate_hz = 1.0 / dt.max(1e-12);
        let half = &run.rows[run.rows.len() / 2..];
        let f_max = (4.0 * speed_hz).max(50.0).min(0.5 * rate_hz);
        Chart {
            title: title(&format!(
                "spectrum of sensor x at {speed_hz:.2} Hz (second half, Hann)"
            )),
            x_label: "frequency [Hz]".into(),
            y_label: "amplitude [µm]".into(),
            curves: names
                .iter()
                .enumerate()
                .map(|(j, name)| {
                    let x: Vec<f64> = half.iter().map(|r| r[3 + 2 * j]).collect();
                    let pts = analysis::spectrum(&x, rate_hz)
                        .into_iter()
                        .filter(|p| p.0 <= f_max)
                        .map(|p| (p.0, p.1 * um))
                        .collect();
                    Curve::line(format!("{name} sensor, x"), color(j), pts)
                })
                .collect(),
            vlines: vec![VLine {
                x: speed_hz,
                group: format!("rotation frequency {speed_hz:.2} Hz"),
                color: (0, 0, 0),
            }],
            ..Chart::default()
        }
    }

    /// Per sensor the largest radius (dotted: it holds the static offset, e.g. of the
    /// amplifier's dead space, or a horizontal rotor's sag) and beside it the 1× amplitude
    /// (solid), as a run-up is read; the ISO 14839-2 zone limits across the speed range.
    fn amplitude_vs_speed(&self) -> Chart {
        let (run, names, um) = (self.run, &self.names, UM);
        let title = |what: &str| self.title(what);
        let color = Self::color;
        let column = |k: usize| -> Vec<f64> { run.rows.iter().map(|r| r[k]).collect() };
        let (time, speed) = (column(0), column(1));
        let mut curves = Vec::new();
        for (j, name) in names.iter().enumerate() {
            let peak = run.summary.amplitude_vs_speed[*name]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()? * um)))
                        .collect()
                })
                .unwrap_or_default();
            let (x, y) = (column(3 + 2 * j), column(4 + 2 * j));
            let sync = analysis::synchronous_vs_speed(&time, &speed, &x, &y, AMPLITUDE_BIN_HZ)
                .into_iter()
                .map(|p| (p.0, p.1 * um))
                .collect();
            curves.push(
                Curve::line(format!("{name} sensor, largest radius"), color(j), peak)
                    .with_stroke(Stroke::Dotted),
            );
            curves.push(Curve::line(format!("{name} sensor, 1×"), color(j), sync));
        }
        let mut chart = Chart {
            title: title("amplitude vs rotation frequency"),
            x_label: "rotation frequency [Hz]".into(),
            y_label: format!("per {AMPLITUDE_BIN_HZ} Hz: largest radius, 1× [µm]"),
            curves,
            ..Chart::default()
        };
        // The ISO 14839-2 zone limits across the speed range.
        let (lo, hi) = chart
            .curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        if let (Some(c), true) = (run.summary.clearance_m, lo < hi) {
            for (k, (name, f)) in ["A/B", "B/C", "C/D"]
                .iter()
                .zip(amb_rig::zones::VIBRATION_LIMITS)
                .enumerate()
            {
                chart.curves.push(
                    Curve::line(
                        format!("ISO 14839-2 {name} {f}·C_min"),
                        [(170, 170, 170), (110, 110, 110), (0, 0, 0)][k],
                        vec![(lo, f * c * um), (hi, f * c * um)],
                    )
                    .with_stroke(Stroke::Dashed),
                );
            }
        }
        chart
    }

    /// The last second of each sensor's (x, y).
    fn orbits(&self) -> Chart {
        let (run, names, um) = (self.run, &self.names, UM);
        let title = |what: &str| self.title(what);
        let color = Self::color;
        let rows_per_s = run.rows.len() as f64 / run.summary.simulated_s.max(1e-9);
        let tail = &run.rows[run
            .rows
            .len()
            .saturating_sub((rows_per_s.ceil() as usize).max(2))..];
        Chart {
            title: title("orbits, last second"),
            x_label: "x [µm]".into(),
            y_label: "y [µm]".into(),
            curves: names
                .iter()
                .enumerate()
                .map(|(j, name)| {
                    let pts = tail
                        .iter()
                        .map(|r| (r[3 + 2 * j] * um, r[4 + 2 * j] * um))
                        .collect();
                    Curve::line(format!("{name} sensor"), color(j), pts)
                })
                .collect(),
            equal_aspect: true,
            ..Chart::default()
        }
    }
}

/// Writes the [`charts`] of a run (PNG and SVG) into `dir`; returns the file stems.
pub fn write_plots(dir: &Path, run: &Run) -> Result<Vec<&'static str>> {
    let mut stems = Vec::new();
    for (stem, chart) in charts(run) {
        chart.write(dir, stem)?;
        stems.push(stem);
    }
    Ok(stems)
}

/// The lines for people: the run, the peaks, where the files went.
pub fn summary_text(s: &SimulationSummary, out: &Path, plots: &[&str]) -> String {
    let mut text = format!(
        "{} / {}: {}, {:.1} s simulated in {:.2} s ({:.0}× real time), {}{}",
        s.rig,
        s.scenario,
        crate::words::count(s.steps, "step"),
        s.simulated_s,
        s.wall_s,
        s.real_time_factor,
        crate::words::count(s.contact_events, "touchdown contact"),
        s.fault
            .as_ref()
            .map(|f| format!(", stopped: {f}"))
            .unwrap_or_default()
    );
    for (name, peak) in &s.peak_displacement_m {
        let zone = s.vibration_zones.get(name).map_or(String::new(), |z| {
            format!(
                " = {:.2}·C_min, ISO 14839-2 zone {}",
                z["fraction_of_clearance"].as_f64().unwrap_or(f64::NAN),
                z["zone"].as_str().unwrap_or("?")
            )
        });
        text.push_str(&format!(
            "\n  {name} sensor: peak radius {:.2} µm{zone}",
            peak.as_f64().unwrap_or(0.0) * 1e6
        ));
    }
    let pictures = if plots.is_empty() {
        String::new()
    } else {
        format!(", pictures {} (PNG, SVG)", plots.join(", "))
    };
    text.push_str(&format!(
        "\n  wrote {}: telemetry.csv, summary.json{pictures}",
        out.display()
    ));
    text
}
