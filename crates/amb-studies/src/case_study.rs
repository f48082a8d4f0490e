//! The paper's case study (`amb-hil case-study`): section IV of the paper (inner damping on the RSM rotor) in one
//! command. Two run-ups 0 → 25 Hz at 0.1 Hz/s (δ = 0.05 and δ = 0.10, in parallel), short
//! constant-speed runs at 5 and 10 Hz with the amplifier's dead space varied, the closed-loop
//! stability map of the rig ([`amb_studies::stability`]) for both δ, figures 1–6 as PNG+SVG and
//! `report.md` setting the paper's statements beside our numbers: for each, "criterion …;
//! observed …; verdict", and what the stability map says about it.
//!
//! The 10/22/23/25 Hz figures are windows cut from the run-up telemetry around the time the
//! ramp passes those speeds (at 0.1 Hz/s a 1 s trace spans 0.1 Hz, a 4 s spectrum 0.4 Hz);
//! the 25 Hz window is the last second of the ramp (24.9 … 25.0 Hz).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use amb_core::rotor::{ModalModel, ModeKind};
use amb_rig::config::range::{flag, Range};
use amb_rig::config::{load_rig, parse_sets, Override};
use amb_rig::scenario::{Scenario, SpeedSegment};

use crate::plot::{LineChart, Series, PALETTE};
use crate::progress::{Mode, Progress};
use crate::sim::analysis::{self, TrackedPeak};
use crate::sim::run::{run_scenario, Run};
use crate::sim::sweep::parallel_map;
use crate::stability::{crossings, LoopModel, ModeEigen, SpeedPoint, Whirl};
use crate::{Error, Result};

/// The two inner-damping log decrements of the paper.
pub const DELTAS: [f64; 2] = [0.05, 0.10];
/// Subcritical speeds of the amplifier check, Hz (6 s constant-speed runs).
pub const SUBCRITICAL_HZ: [f64; 2] = [5.0, 10.0];

/// Index of the rig's own amplifier in [`amplifier_variants`].
pub const RIG_AMPLIFIER: usize = 3;

/// Amplifier variants of the subcritical check around the rig's dead space D
/// (`amplifier.input_dead_zone`): (label, overrides as `KEY=VALUE`). Ideal without dead
/// space, the relay without dead space, D/2, the rig's D, 2·D: the paper's "set by the dead
/// space" is a level that follows D.
pub fn amplifier_variants(d_a: f64) -> Vec<(String, Vec<String>)> {
    let dz = |v: f64| format!("amplifier.input_dead_zone={v:?}");
    vec![
        (
            "ideal amplifier, no dead space".into(),
            vec!["amplifier.type=\"ideal\"".into(), dz(0.0)],
        ),
        ("relay, no dead space".into(), vec![dz(0.0)]),
        (
            format!("relay + dead space {:?} A (D/2)", d_a / 2.0),
            vec![dz(d_a / 2.0)],
        ),
        (
            format!("relay + dead space {d_a:?} A (the rig's D)"),
            vec![],
        ),
        (
            format!("relay + dead space {:?} A (2·D)", 2.0 * d_a),
            vec![dz(2.0 * d_a)],
        ),
    ]
}

/// Steady displacement of one subcritical run: (largest, rms) radius after 2 s, m.
#[derive(Debug, Clone, Serialize)]
pub struct Steady {
    /// Rotation frequency, Hz.
    pub speed_hz: f64,
    /// Index into [`amplifier_variants`].
    pub amplifier: usize,
    /// Largest radius after 2 s, m.
    pub peak_m: f64,
    /// Rms radius after 2 s, m.
    pub rms_m: f64,
    /// Why the run stopped early (its plant state diverged), if it did.
    pub fault: Option<String>,
}

/// What a case study is asked to do (`amb-hil case-study`'s flags).
#[derive(Debug, Clone)]
pub struct CaseStudy {
    /// Rig file (TOML), normally `hil/rsm.toml`.
    pub rig: PathBuf,
    /// Output folder (created).
    pub out: PathBuf,
    /// Scale of the run-up duration (the ramp rate is 0.1/F Hz/s, so it still ends at
    /// 25 Hz); below 1 for quick looks, 1 for the paper's 250 s.
    pub duration_scale: f64,
    /// Extra rig override for every run, e.g. `--set loop.rate_hz=10000` (repeatable).
    pub set: Vec<String>,
    /// Sensor whose displacement the figures show.
    pub sensor: String,
    /// How progress is shown on stderr.
    pub progress: Mode,
}

/// The run-up of the case study: 0 → 25 Hz at 0.1/`scale` Hz/s, 250·`scale` s, levitated
/// (the same profile as `hil/scenarios/runup-0.1hz.toml`).
pub fn runup(scale: f64) -> Scenario {
    let mut s = Scenario::constant("runup-0.1hz", 0.0, 250.0 * scale);
    s.description = format!("0 -> 25 Hz at {} Hz/s", 0.1 / scale);
    s.segments = vec![SpeedSegment {
        to_hz: 25.0,
        rate_hz_per_s: Some(0.1 / scale),
        hold_s: 0.0,
    }];
    s
}

/// Columns of one sensor in a run's telemetry: (time, speed, x, y).
pub struct Traces {
    /// Time, s.
    pub t: Vec<f64>,
    /// Rotation frequency, Hz.
    pub speed: Vec<f64>,
    /// Displacement x, m.
    pub x: Vec<f64>,
    /// Displacement y, m.
    pub y: Vec<f64>,
    /// Row rate, Hz.
    pub rate_hz: f64,
}

impl Traces {
    /// Extracts the traces of `sensor` from a run.
    pub fn of(run: &Run, sensor: &str) -> Result<Traces> {
        let col = |name: &str| {
            run.layout
                .columns
                .iter()
                .position(|c| c.0 == name)
                .ok_or_else(|| Error::Run(format!("no telemetry column `{name}`")))
        };
        let (cx, cy) = (
            col(&format!("sensor_{sensor}_x"))?,
            col(&format!("sensor_{sensor}_y"))?,
        );
        let get = |c: usize| run.rows.iter().map(|r| r[c]).collect::<Vec<f64>>();
        let t = get(0);
        let rate_hz = if t.len() > 1 {
            (t.len() - 1) as f64 / (t[t.len() - 1] - t[0])
        } else {
            1.0
        };
        Ok(Traces {
            speed: get(1),
            x: get(cx),
            y: get(cy),
            t,
            rate_hz,
        })
    }

    /// (largest, rms) radius over rows with time ≥ `from_s`, m.
    pub fn radius_after(&self, from_s: f64) -> (f64, f64) {
        let r = analysis::time_window(&self.t, from_s, f64::INFINITY);
        let n = r.len().max(1) as f64;
        let (peak, sq) = self.x[r.clone()]
            .iter()
            .zip(&self.y[r])
            .map(|(x, y)| x.hypot(*y))
            .fold((0.0, 0.0), |(p, s), v| (f64::max(p, v), s + v * v));
        (peak, (sq / n).sqrt())
    }
}

/// The first flexural mode: (0-based index, frequency on the assigned stiffness Hz).
pub fn first_flexural(model: &ModalModel) -> Option<(usize, f64)> {
    (0..model.modes())
        .find(|&k| model.kind(k) == ModeKind::Flexural)
        .map(|k| (k, model.frequency_hz(k)))
}

/// The closed-loop (backward, forward) whirl frequencies of `mode` at `speed_hz`, Hz,
/// interpolated linearly in the stability map `points` (ascending speeds; the end values
/// outside them; NaN where the map has no such eigenvalue).
pub fn closed_loop_hz(points: &[SpeedPoint], mode: usize, speed_hz: f64) -> (f64, f64) {
    let f = |p: &SpeedPoint, w: Whirl| mode_at(p, mode, w).map_or(f64::NAN, |m| m.frequency_hz);
    let i = points.partition_point(|p| p.speed_hz < speed_hz);
    let at = |w: Whirl| match (i.checked_sub(1).map(|j| &points[j]), points.get(i)) {
        (Some(a), Some(b)) if b.speed_hz > a.speed_hz => {
            let t = (speed_hz - a.speed_hz) / (b.speed_hz - a.speed_hz);
            f(a, w) + t * (f(b, w) - f(a, w))
        }
        (_, Some(b)) => f(b, w),
        (Some(a), None) => f(a, w),
        (None, None) => f64::NAN,
    };
    (at(Whirl::Backward), at(Whirl::Forward))
}

/// Band in which the first-flexural whirl is sought at rotation frequency `speed_hz`: from
/// its closed-loop backward-whirl frequency − 2 Hz to its forward-whirl frequency + 2 Hz, from
/// the stability map `points`.
pub fn flexural_band(points: &[SpeedPoint], mode: usize, speed_hz: f64) -> (f64, f64) {
    let (b, f) = closed_loop_hz(points, mode, speed_hz);
    (b - 2.0, f + 2.0)
}

/// What a spectral line at `f_hz` is at rotation frequency `speed_hz`, from the map point
/// `point` at that speed: the rotation line (within [`EXCLUDE_HZ`]), its 2× harmonic, a
/// closed-loop mode (within 0.5 Hz + 3 %: the Hann main lobe of a 4 s window is ±0.5 Hz),
/// or a difference ν − f_mode (a mode's rotating-frame frequency, where the rotating-frame
/// forces of inner damping act); `None` if none of these.
pub fn explain_line(f_hz: f64, speed_hz: f64, point: &SpeedPoint) -> Option<String> {
    if (f_hz - speed_hz).abs() <= EXCLUDE_HZ {
        return Some("1× rotation (unbalance response)".into());
    }
    if (f_hz - 2.0 * speed_hz).abs() <= EXCLUDE_HZ {
        return Some("2× rotation".into());
    }
    let tol = 0.5 + 0.03 * f_hz;
    let near = |g: &dyn Fn(&ModeEigen) -> f64| {
        point
            .modes
            .iter()
            .map(|m| (m, (g(m) - f_hz).abs()))
            .filter(|x| x.1 <= tol)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|x| *x.0)
    };
    if let Some(m) = near(&|m| m.frequency_hz) {
        return Some(format!(
            "mode {} {} whirl (closed loop {:.2} Hz, ζ {:.3})",
            m.mode + 1,
            whirl_word(m.whirl),
            m.frequency_hz,
            m.damping_ratio
        ));
    }
    near(&|m| (speed_hz - m.frequency_hz).abs()).map(|m| {
        format!(
            "ν − f of mode {} {} ({:.2} Hz: its frequency in the rotating frame)",
            m.mode + 1,
            whirl_word(m.whirl),
            (speed_hz - m.frequency_hz).abs()
        )
    })
}

fn whirl_word(w: Whirl) -> &'static str {
    match w {
        Whirl::Forward => "forward",
        Whirl::Backward => "backward",
    }
}

/// Rotation-frequency lines closer than this are not taken for the mode, Hz.
pub const EXCLUDE_HZ: f64 = 0.75;

#[derive(Serialize)]
struct RunFigures {
    delta: f64,
    wall_s: f64,
    real_time_factor: f64,
    steps: u64,
    contact_events: u64,
    fault: Option<String>,
    amplitude_vs_speed: Vec<(f64, f64)>,
}

#[derive(Serialize)]
struct CaseStudyJson {
    rig: String,
    rate_hz: f64,
    substeps: usize,
    duration_scale: f64,
    sensor: String,
    first_flexural_hz: f64,
    runs: Vec<RunFigures>,
    subcritical: Vec<Steady>,
    spectral: Vec<SensorSpec>,
    /// The closed-loop stability map for each δ.
    stability: Vec<Vec<SpeedPoint>>,
    verdicts: Vec<(String, bool)>,
}

/// Spectral figures of one sensor in one run-up.
#[derive(Serialize)]
struct SensorSpec {
    sensor: String,
    delta: f64,
    /// Spectrum at 23 Hz up to 50 Hz: (Hz, m).
    #[serde(skip)]
    spectrum: Vec<(f64, f64)>,
    /// Rotation line at 23 Hz: (Hz, m).
    rot: Option<(f64, f64)>,
    /// Distinct first-flexural line at 23 Hz: (Hz, m).
    flex: Option<(f64, f64)>,
    /// Median amplitude over 1 … 50 Hz, m.
    floor: f64,
    /// The first-flexural peak along the run-up.
    tracked: Vec<TrackedPeak>,
}

/// The largest line of `sp` in `band` farther than `EXCLUDE_HZ` from `speed_hz`, if it is a
/// local maximum with both neighbours inside the band (not the skirt of a line outside).
pub fn distinct_peak(sp: &[(f64, f64)], band: (f64, f64), speed_hz: f64) -> Option<(f64, f64)> {
    let i = (1..sp.len().saturating_sub(1))
        .filter(|&i| {
            let f = sp[i].0;
            f >= band.0 && f <= band.1 && (f - speed_hz).abs() > EXCLUDE_HZ
        })
        .max_by(|&a, &b| sp[a].1.total_cmp(&sp[b].1))?;
    let distinct = sp[i].1 > sp[i - 1].1
        && sp[i].1 > sp[i + 1].1
        && sp[i - 1].0 >= band.0
        && sp[i + 1].0 <= band.1;
    distinct.then_some(sp[i])
}

fn series(name: String, color: usize, points: Vec<(f64, f64)>) -> Series {
    Series {
        name,
        points,
        color: PALETTE[color],
        markers: false,
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The stability map's view of one mode at one speed: "f Hz, ζ, Λ".
fn mode_at(point: &SpeedPoint, mode: usize, whirl: Whirl) -> Option<ModeEigen> {
    point
        .modes
        .iter()
        .find(|m| m.mode == mode && m.whirl == whirl)
        .copied()
}

fn eig_text(m: Option<ModeEigen>) -> String {
    m.map_or("–".into(), |m| {
        format!(
            "{:.2} Hz, ζ {:.4}, Λ {:.4}",
            m.frequency_hz, m.damping_ratio, m.log_decrement
        )
    })
}

/// The map point of `points` nearest to `speed_hz`.
fn point_at(points: &[SpeedPoint], speed_hz: f64) -> &SpeedPoint {
    points
        .iter()
        .min_by(|a, b| {
            (a.speed_hz - speed_hz)
                .abs()
                .total_cmp(&(b.speed_hz - speed_hz).abs())
        })
        .expect("a map has points")
}

/// Speeds of the map in the report, Hz.
const MAP_SPEEDS_HZ: (f64, f64, f64) = (0.0, 25.0, 0.25);

/// Runs the command.
pub fn run(args: &CaseStudy) -> Result<Outcome> {
    flag(
        "--duration-scale",
        args.duration_scale,
        Range::new(1e-3, 10.0, ""),
    )?;
    let extra = parse_sets(&args.set)?;
    let rig = load_rig(&args.rig, &extra)?;
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let (mode, f_flex) = first_flexural(&model)
        .ok_or_else(|| Error::Check("the rig's modal basis has no flexural mode".into()))?;
    let scenario = runup(args.duration_scale);
    let with = |key: &str, v: f64| {
        let mut e = extra.clone();
        e.push(Override::builtin("case study", key, &toml::Value::Float(v)));
        e
    };
    // The closed-loop stability map of the rig for each δ.
    let loops = DELTAS
        .iter()
        .map(|&d| {
            let r = load_rig(&args.rig, &with("inner_damping.log_decrement", d))?;
            LoopModel::new(&r, &model, None)
        })
        .collect::<Result<Vec<_>>>()?;
    let (m0, m1, mstep) = MAP_SPEEDS_HZ;
    let map_speeds: Vec<f64> = (0..=((m1 - m0) / mstep).round() as usize)
        .map(|i| m0 + i as f64 * mstep)
        .collect();
    let maps: Vec<Vec<SpeedPoint>> = loops.iter().map(|l| l.map(&map_speeds)).collect();
    let dead_space_a = rig.plant_config()?.amplifier.input_dead_zone_a;
    let variants = amplifier_variants(dead_space_a);
    let start = Instant::now();
    let jobs = DELTAS.len() + SUBCRITICAL_HZ.len() * variants.len();
    let progress = Progress::start("case study", "runs", jobs, args.progress);
    // The two run-ups side by side, then the subcritical amplifier runs two at a time.
    let runs = parallel_map(&DELTAS, 2, |&d| {
        let _job = progress.begin(&format!("run-up, δ = {d:.2}"));
        run_scenario(
            &args.rig,
            &scenario,
            &with("inner_damping.log_decrement", d),
            false,
        )
    });
    let runs = runs.into_iter().collect::<Result<Vec<_>>>()?;
    let wall = start.elapsed().as_secs_f64();
    let mut cases = Vec::new();
    for &f in &SUBCRITICAL_HZ {
        for a in 0..variants.len() {
            cases.push((f, a));
        }
    }
    // 6 s each (the first third dropped), shorter only for quick looks (--duration-scale < 0.1).
    let sub_s = 6.0 * (10.0 * args.duration_scale).clamp(0.1, 1.0);
    let steady = parallel_map(&cases, 2, |&(f, a)| -> Result<Steady> {
        let _job = progress.begin(&format!("{f} Hz, {}", variants[a].0));
        let mut e = extra.clone();
        e.extend(parse_sets(&variants[a].1)?);
        let run = run_scenario(&args.rig, &Scenario::constant("sub", f, sub_s), &e, false)?;
        let (peak_m, rms_m) = Traces::of(&run, &args.sensor)?.radius_after(sub_s / 3.0);
        Ok(Steady {
            speed_hz: f,
            amplifier: a,
            peak_m,
            rms_m,
            fault: run.summary.fault.map(|f| f.to_string()),
        })
    });
    progress.end();
    let steady = steady.into_iter().collect::<Result<Vec<_>>>()?;
    // The runs whose plant state diverged (each stopped there): named in the report and the
    // command's error, after everything that can be written is.
    let diverged: Vec<String> = runs
        .iter()
        .zip(DELTAS)
        .filter_map(|(r, d)| {
            r.summary.fault.map(|f| {
                format!(
                    "run-up δ = {d:.2} stopped at {:.3} s: {f}",
                    r.summary.simulated_s
                )
            })
        })
        .chain(steady.iter().filter_map(|s| {
            s.fault
                .as_ref()
                .map(|f| format!("{} Hz, {}: {f}", s.speed_hz, variants[s.amplifier].0))
        }))
        .collect();
    let traces = runs
        .iter()
        .map(|r| Traces::of(r, &args.sensor))
        .collect::<Result<Vec<_>>>()?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let name = |d: f64| format!("δ = {d:.2}");
    let um = 1e6;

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
            .map(|(i, (a, d))| series(name(d), i, a.iter().map(|p| (p.0, p.1 * um)).collect()))
            .collect(),
    }
    .write(out, "fig1_displacement_vs_speed")?;

    // Figures 2–4: oscillations at 10, 22, 25 Hz (1 s windows of the run-up).
    let end = traces[0].t.last().copied().unwrap_or(0.0);
    let window_at = |t: &Traces, f: f64, len: f64| {
        let tc = analysis::time_at_speed(&t.t, &t.speed, f).unwrap_or(end);
        let t0 = (tc - 0.5 * len).min(end - len).max(0.0);
        (t0, analysis::time_window(&t.t, t0, t0 + len))
    };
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
                    series(name(d), i, r.map(|k| (t.t[k] - t0, t.x[k] * um)).collect())
                })
                .collect(),
        }
        .write(out, &format!("fig{fig}_oscillations_{f}hz"))?;
    }

    // Figures 5 and 6 for every sensor: the first flexural mode shows much more at some
    // sections than at others (AMB B sits near a node of mode 3 on the RSM rotor).
    let mut sensors = vec![args.sensor.clone()];
    for st in model.stations_of(amb_core::rotor::StationKind::Sensor) {
        if !sensors.contains(&st.name) {
            sensors.push(st.name.clone());
        }
    }
    let scale = args.duration_scale;
    let mut spec: Vec<SensorSpec> = Vec::new();
    for sensor in &sensors {
        for (i, (run, d)) in runs.iter().zip(DELTAS).enumerate() {
            let t = Traces::of(run, sensor)?;
            let (_, r) = window_at(&t, 23.0, 4.0);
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
                |s| flexural_band(&maps[i], mode, s),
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
    // One curve per (sensor, δ), points in µm.
    let per_spec = |points: &dyn Fn(&SensorSpec) -> Vec<(f64, f64)>| -> Vec<Series> {
        spec.iter()
            .enumerate()
            .map(|(i, s)| {
                let pts = points(s).into_iter().map(|p| (p.0, p.1 * um)).collect();
                series(
                    format!("{} {}", s.sensor, name(s.delta)),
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
        * um;
    let mut fig5 = per_spec(&|s| s.spectrum.clone());
    for m in at23
        .modes
        .iter()
        .filter(|m| model.kind(m.mode) == ModeKind::Flexural && m.frequency_hz <= 50.0)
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
                .map(|q| (q.speed_hz, (q.amplitude * um).log10() / um))
                .collect()
        }),
    }
    .write(out, "fig6_first_flexural_peak")?;

    // Statements and criteria.
    let sub = |a: &[(f64, f64)]| -> Vec<f64> {
        a.iter()
            .filter(|p| p.0 > 1.0 && p.0 < 15.0)
            .map(|p| p.1)
            .collect()
    };
    let mut verdicts = Vec::new();
    let mut report = String::new();
    let w = &mut report;
    let _ = writeln!(
        w,
        "# Case study: inner damping on the RSM rotor (paper section IV)\n\n\
         Rig `{}` ({} Hz polling, {} substeps, {}), sensor `{}`. \
         Run-up 0 → 25 Hz at {:.3} Hz/s ({:.0} s simulated) for δ = 0.05 and δ = 0.10, run in \
         parallel: {:.1} s wall for everything. First flexural mode: mode {}, {:.2} Hz on the \
         assigned stiffness; in the closed loop at 23 Hz (stability map, δ = 0.05) {}.\n",
        rig.name,
        rig.loop_rate_hz,
        rig.substeps,
        describe_amplifier(&rig),
        args.sensor,
        0.1 / scale,
        scenario.duration_s,
        wall,
        mode + 1,
        f_flex,
        {
            let (b, f) = closed_loop_hz(&maps[0], mode, 23.0);
            format!("{f:.2} Hz forward and {b:.2} Hz backward")
        }
    );
    let _ = writeln!(
        w,
        "Each finding reads: criterion (fixed before the runs); observed; verdict. The \
         explanations come from the closed-loop stability map (`amb-hil stability`: the \
         linearized rotor, bearings, controller and delays in discrete time, inner damping \
         as its first-harmonic equivalent).\n"
    );
    let _ = writeln!(
        w,
        "| run | steps | wall [s] | real-time factor | contacts | fault |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|");
    for (r, d) in runs.iter().zip(DELTAS) {
        let s = &r.summary;
        let _ = writeln!(
            w,
            "| run-up δ = {d:.2} | {} | {:.2} | {:.0}× | {} | {} |",
            s.steps,
            s.wall_s,
            s.real_time_factor,
            s.contact_events,
            s.fault.map_or("–".to_string(), |f| f.to_string())
        );
    }
    let _ = writeln!(
        w,
        "\nFigures 2–5 are windows of the run-up telemetry, not separate constant-speed runs: \
         1 s traces centred on the time the ramp passes 10 and 22 Hz, the last second of the \
         ramp for 25 Hz, and a 4 s window centred on 23 Hz for the spectrum.\n"
    );
    // The map in brief: the paper's five modes at a few speeds, both δ.
    let _ = writeln!(
        w,
        "### The closed-loop stability map\n\n\
         Frequency, damping ratio ζ and log decrement Λ of the paper's five modes (forward \
         whirl; backward in `case_study.json`), δ = 0.05 / δ = 0.10:\n"
    );
    let _ = writeln!(
        w,
        "| mode | speed | δ = 0.05 | δ = 0.10 |\n|---|---|---|---|"
    );
    for k in 0..model.modes().min(5) {
        for f in [0.0, 10.0, 16.0, 23.0, 25.0] {
            let _ = writeln!(
                w,
                "| {} fwd | {f} Hz | {} | {} |",
                k + 1,
                eig_text(mode_at(point_at(&maps[0], f), k, Whirl::Forward)),
                eig_text(mode_at(point_at(&maps[1], f), k, Whirl::Forward))
            );
        }
    }
    for (map, d) in maps.iter().zip(DELTAS) {
        let c = crossings(map);
        let list: Vec<String> = c
            .iter()
            .map(|c| {
                format!(
                    "mode {} {} at {:.2} Hz ({})",
                    c.mode + 1,
                    whirl_word(c.whirl),
                    c.speed_hz,
                    if c.destabilizes {
                        "unstable above"
                    } else {
                        "stable above"
                    }
                )
            })
            .collect();
        let _ = writeln!(
            w,
            "\nZero-damping crossings 0–25 Hz, δ = {d:.2}: {}.",
            if list.is_empty() {
                "none (every mode stays damped)".to_string()
            } else {
                list.join("; ")
            }
        );
    }
    let _ = writeln!(w);

    // (a)
    let sub0 = sub(&amp[0]);
    let sub1 = sub(&amp[1]);
    let mut s0 = sub0.clone();
    let med0 = median(&mut s0);
    let max0 = sub0.iter().copied().fold(0.0, f64::max);
    let at_max = amp[0]
        .iter()
        .filter(|p| p.0 > 1.0 && p.0 < 15.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(f64::NAN, |p| p.0);
    let mut s1 = sub1.clone();
    let med1 = median(&mut s1);
    let flat = max0 <= 2.0 * med0;
    let st = |f: f64, a: usize| {
        steady
            .iter()
            .find(|s| s.speed_hz == f && s.amplifier == a)
            .map_or(f64::NAN, |s| s.peak_m)
    };
    let set_by_dz = dead_space_a > 0.0
        && SUBCRITICAL_HZ.iter().all(|&f| {
            st(f, 4) > 1.3 * st(f, RIG_AMPLIFIER) && st(f, 1) < 0.67 * st(f, RIG_AMPLIFIER)
        });
    verdicts.push(("(a) nearly constant below 15 Hz".to_string(), flat));
    verdicts.push(("(a) set by the amplifier dead space".to_string(), set_by_dz));
    let _ = writeln!(
        w,
        "## (a) Below 15 Hz the displacement is nearly constant, set by the amplifiers' dead space\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig2_oscillations_10hz.png`.\n\n\
         * Nearly constant — criterion: over the 0.25 Hz bins of 1–15 Hz, largest ≤ 2 × median \
         (δ = 0.05); observed: median {:.2} µm, largest {:.2} µm at {:.2} Hz (δ = 0.10: median \
         {:.2} µm); verdict: **{}**.\n\
         * Set by the dead space — criterion: in constant-speed runs at every speed of the \
         table (largest radius after {:.1} s of {sub_s} s), doubling the dead space raises the \
         level by > 30 % and removing it lowers the level below 2/3; observed: the table; \
         verdict: **{}**.\n",
        med0 * um,
        max0 * um,
        at_max,
        med1 * um,
        yes(flat),
        sub_s / 3.0,
        yes(set_by_dz)
    );
    let _ = writeln!(
        w,
        "| amplifier (largest / rms radius) | {} |",
        SUBCRITICAL_HZ.map(|f| format!("{f} Hz")).join(" | ")
    );
    let _ = writeln!(w, "|---|{}", "---|".repeat(SUBCRITICAL_HZ.len()));
    for (a, (label, _)) in variants.iter().enumerate() {
        let cells: Vec<String> = SUBCRITICAL_HZ
            .iter()
            .map(|&f| {
                steady
                    .iter()
                    .find(|s| s.speed_hz == f && s.amplifier == a)
                    .map_or("–".into(), |s| {
                        format!("{:.2} / {:.2} µm", s.peak_m * um, s.rms_m * um)
                    })
            })
            .collect();
        let _ = writeln!(w, "| {label} | {} |", cells.join(" | "));
    }
    // Explanation: the dead-space offset and the rigid-body resonances.
    let plant = rig.plant_config()?;
    let offsets: Vec<String> = plant
        .bearings
        .iter()
        .filter_map(|b| match (b.kind, &rig.controller) {
            (amb_core::plant::bearing::BearingKind::Amb(mg), Some(c)) => {
                let k = match c.law {
                    amb_core::control::Law::Linear {
                        stiffness_n_per_m, ..
                    } => stiffness_n_per_m.unwrap_or(b.assigned_stiffness_n_per_m),
                    amb_core::control::Law::Pid {
                        proportional_a_per_m,
                        ..
                    } => {
                        mg.current_gain_n_per_a() * proportional_a_per_m
                            - mg.position_stiffness_n_per_m()
                    }
                };
                Some(format!(
                    "{} {:.1} µm",
                    b.name,
                    mg.current_gain_n_per_a() * dead_space_a / k * um
                ))
            }
            _ => None,
        })
        .collect();
    let rigid: Vec<String> = (0..model.modes())
        .filter(|&k| model.kind(k) == ModeKind::RigidBody)
        .map(|k| {
            let m = mode_at(point_at(&maps[0], 0.0), k, Whirl::Forward);
            format!(
                "mode {} {}, amplification 1/(2ζ) ≈ {:.1}",
                k + 1,
                eig_text(m),
                m.map_or(f64::NAN, |m| 0.5 / m.damping_ratio)
            )
        })
        .collect();
    let _ = writeln!(
        w,
        "\nExplanation. Inside the dead space D no control current flows and the bearing is \
         the open magnet's negative stiffness k_s, so the rotor drifts until the command \
         leaves the dead space: |x*| = k_i·D/(k_i·K_p − k_s) = k_i·D/k for the linear law \
         (k_i·K_p = k + k_s), here {} at the bearings — a level that does not depend on \
         speed and is proportional to D, with the relay's switching riding on it. On top of \
         it sits the unbalance response, which the rigid-body resonances amplify: at \
         standstill the map gives {}. The level is flat if the dead-space offset dominates the \
         unbalance response across 1–15 Hz, and humped at the rigid-body frequencies if not.\n",
        offsets.join(", "),
        rigid.join("; ")
    );

    // (b)
    let high = |a: &[(f64, f64)]| -> Vec<(f64, f64)> {
        a.iter().filter(|p| p.0 >= 15.0).copied().collect()
    };
    let (h0, h1) = (high(&amp[0]), high(&amp[1]));
    let pairs: Vec<(f64, f64)> = h0
        .iter()
        .filter_map(|p| h1.iter().find(|q| q.0 == p.0).map(|q| (p.1, q.1)))
        .collect();
    let larger = pairs.iter().filter(|(a, b)| b > a).count();
    let ratio = mean(pairs.iter().map(|(a, b)| b / a));
    let b_ok = !pairs.is_empty() && ratio > 1.1 && larger * 4 >= pairs.len() * 3;
    verdicts.push((
        "(b) larger for δ = 0.10 at and above resonance".to_string(),
        b_ok,
    ));
    let lam = |map: &[SpeedPoint], f: f64| {
        mode_at(point_at(map, f), mode, Whirl::Forward).map_or(f64::NAN, |m| m.log_decrement)
    };
    let _ = writeln!(
        w,
        "## (b) In resonance and above, the displacement is larger for δ = 0.10 than for 0.05\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig3_oscillations_22hz.png`, \
         `fig4_oscillations_25hz.png`.\n\n\
         * Criterion: over the bins ≥ 15 Hz the mean ratio δ=0.10/δ=0.05 > 1.1 and δ = 0.10 \
         larger in ≥ 75 % of bins; observed: mean ratio {:.2}, larger in {} of {} bins, mean \
         level {:.2} µm (δ = 0.05) and {:.2} µm (δ = 0.10); verdict: **{}**.\n\n\
         Explanation. On the synchronous unbalance orbit the rotor does not deform in the \
         rotating frame, so inner damping does nothing to the 1× response; it acts on the \
         non-synchronous whirl of the flexural mode. Above its critical speed the forward \
         first-flexural whirl is slower than the spin and inner damping feeds it: the map's \
         log decrement of mode {} forward at 16 / 23 / 25 Hz is {:.4} / {:.4} / {:.4} for \
         δ = 0.05 and {:.4} / {:.4} / {:.4} for δ = 0.10 (at 10 Hz, below the critical speed: \
         {:.4} and {:.4}). A mode driven by the same broadband excitation (the relay's \
         switching, sensor noise) rings in proportion to 1/√ζ, so the map predicts the \
         first-flexural whirl {:.2} × higher for δ = 0.10 at 23 Hz: the displacement grows \
         with δ by that factor on the share that whirl has of it, and not at all on the 1× \
         orbit and the dead-space offset.\n",
        ratio,
        larger,
        pairs.len(),
        mean(pairs.iter().map(|p| p.0)) * um,
        mean(pairs.iter().map(|p| p.1)) * um,
        yes(b_ok),
        mode + 1,
        lam(&maps[0], 16.0),
        lam(&maps[0], 23.0),
        lam(&maps[0], 25.0),
        lam(&maps[1], 16.0),
        lam(&maps[1], 23.0),
        lam(&maps[1], 25.0),
        lam(&maps[0], 10.0),
        lam(&maps[1], 10.0),
        (lam(&maps[0], 23.0) / lam(&maps[1], 23.0)).sqrt(),
    );

    // (c)
    let (bw23, fw23) = closed_loop_hz(&maps[0], mode, 23.0);
    let _ = writeln!(
        w,
        "## (c) The spectrum at 23 Hz shows the rotation frequency and the first flexural \
         eigenfrequency\n\nFigure: `fig5_spectrum_23hz.png` (4 s window of the run-up centred \
         on 23 Hz; vertical lines: the closed-loop flexural frequencies). The first-flexural \
         reference is the closed-loop whirl of mode {} at 23 Hz from the stability map, \
         {fw23:.2} Hz forward and {bw23:.2} Hz backward; its band is backward − 2 Hz … forward \
         + 2 Hz, lines within {EXCLUDE_HZ} Hz of the rotation frequency excluded, and a line \
         counts if it is a local maximum inside the band.\n",
        mode + 1
    );
    for sensor in &sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let ok = mine.iter().all(|s| {
            s.rot.is_some_and(|p| p.1 > 3.0 * s.floor)
                && s.flex.is_some_and(|p| p.1 > 3.0 * s.floor)
        });
        let _ = writeln!(
            w,
            "* {sensor} sensor — criterion: the rotation line and a distinct first-flexural \
             line both above 3 × the median of 1–50 Hz, for both δ; verdict: **{}**. Observed:",
            yes(ok)
        );
        for s in &mine {
            let di = DELTAS.iter().position(|d| *d == s.delta).unwrap_or(0);
            let point = point_at(&maps[di], 23.0);
            let (bw, fw) = closed_loop_hz(&maps[di], mode, 23.0);
            let rot = s.rot.map_or("none".to_string(), |p| {
                format!(
                    "{:.3} µm at {:.2} Hz ({:.1} × the median)",
                    p.1 * um,
                    p.0,
                    p.1 / s.floor
                )
            });
            let flex = s
                .flex
                .map_or("no distinct line in the band".to_string(), |p| {
                    format!(
                        "{:.3} µm at {:.2} Hz ({:.1} × the median; {:+.2} Hz from the closed-loop \
                     forward {fw:.2} Hz, {:+.2} Hz from the backward {bw:.2} Hz)",
                        p.1 * um,
                        p.0,
                        p.1 / s.floor,
                        p.0 - fw,
                        p.0 - bw
                    )
                });
            let mut lines: Vec<(f64, f64)> = s
                .spectrum
                .windows(3)
                .filter(|w| w[1].1 > w[0].1 && w[1].1 >= w[2].1)
                .map(|w| w[1])
                .collect();
            lines.sort_by(|a, b| b.1.total_cmp(&a.1));
            let speed = s.rot.map_or(23.0, |p| p.0);
            let top: Vec<String> = lines
                .iter()
                .take(4)
                .map(|p| {
                    format!(
                        "{:.2} Hz ({:.3} µm): {}",
                        p.0,
                        p.1 * um,
                        explain_line(p.0, speed, point)
                            .unwrap_or_else(|| "not a line the map explains".into())
                    )
                })
                .collect();
            let _ = writeln!(
                w,
                "  * δ = {:.2}: rotation line {rot}; first-flexural line {flex}; median 1–50 Hz \
                 {:.4} µm. The four largest lines: {}.",
                s.delta,
                s.floor * um,
                top.join("; ")
            );
        }
        verdicts.push((
            format!("(c) 23 Hz spectrum, {sensor} sensor: rotation and first flexural"),
            ok,
        ));
    }
    let _ = writeln!(
        w,
        "\nExplanation. A mode shows at a sensor in proportion to its mode value there: the \
         map's eigenvalue is the same at both sensors, the line heights differ by the mode \
         shape (AMB B and its sensor sit near a node of mode 3 on this rotor). The large lines \
         below the rotation line are the rigid-body modes' closed-loop whirls, heavily damped \
         and therefore broad, so a line may sit a few bins off the eigenvalue (the 9.00 Hz line \
         the upper sensor showed, larger than the rotation line, under the earlier \
         hand-picked damping of 3000 N·s/m is mode 2: the map puts its closed-loop whirl at \
         9.00 Hz there, moved up from the basis's 8.20 Hz by the delay and the \
         non-collocated sensors). A line \
         marked \"not a line the map explains\" comes from what the linear map leaves out: the \
         dead space (inside it the rotor drifts on the magnets' negative stiffness and is \
         pushed back, a cycle whose period depends on its amplitude) and the relay's \
         switching.\n"
    );

    // (d)
    let avg = |p: &[TrackedPeak], lo: f64, hi: f64| {
        mean(
            p.iter()
                .filter(|q| q.speed_hz >= lo && q.speed_hz < hi)
                .map(|q| q.amplitude),
        )
    };
    let _ = writeln!(
        w,
        "## (d) The first-flexural peak grows with rotation frequency and with δ\n\n\
         Figure: `fig6_first_flexural_peak.png` (log scale; 4 s windows, hop 1 s at the \
         paper's rate; the largest line in the band closed-loop backward − 2 Hz … forward + \
         2 Hz of mode {} from the stability map, lines within {EXCLUDE_HZ} Hz of the rotation \
         frequency excluded; near 14–18 Hz the 1× line sits inside the band and the exclusion \
         removes the mode's own neighbourhood, so read that stretch with care; one 4 s window \
         of a noise-driven line scatters by tens of per cent, hence the means over speed \
         ranges).\n",
        mode + 1
    );
    for sensor in &sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let early: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 18.5, 19.5)).collect();
        let late: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 24.0, 25.1)).collect();
        let sup: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 16.5, 25.1)).collect();
        let grows_speed = early.iter().zip(&late).all(|(e, l)| *l > 1.2 * e);
        let grows_delta = sup.len() == 2 && sup[1] > 1.2 * sup[0];
        let obs: Vec<String> = mine
            .iter()
            .enumerate()
            .map(|(i, s)| {
                format!(
                    "δ = {:.2}: mean peak 18.5–19.5 Hz {:.3} µm, 24–25 Hz {:.3} µm (ratio {:.2}), \
                     16.5–25 Hz {:.3} µm",
                    s.delta,
                    early[i] * um,
                    late[i] * um,
                    late[i] / early[i],
                    sup[i] * um
                )
            })
            .collect();
        let _ = writeln!(
            w,
            "* {sensor} sensor, with speed — criterion: mean peak 24–25 Hz > 1.2 × mean peak \
             18.5–19.5 Hz, for both δ; observed: {}; verdict: **{}**.\n\
             * {sensor} sensor, with δ — criterion: mean peak over 16.5–25 Hz for δ = 0.10 > \
             1.2 × for δ = 0.05; observed: ratio {:.2}; verdict: **{}**.",
            obs.join("; "),
            yes(grows_speed),
            sup.get(1).copied().unwrap_or(f64::NAN) / sup[0],
            yes(grows_delta)
        );
        verdicts.push((
            format!("(d) first-flexural peak grows with rotation frequency, {sensor} sensor"),
            grows_speed,
        ));
        verdicts.push((
            format!("(d) first-flexural peak grows with δ, {sensor} sensor"),
            grows_delta,
        ));
    }
    // The first flexural mode under the earlier hand-picked controller damping, for contrast.
    let hand_picked = {
        let mut e = with("inner_damping.log_decrement", DELTAS[0]);
        e.push(Override::builtin(
            "case study",
            "controller.linear.damping",
            &toml::Value::Float(3000.0),
        ));
        load_rig(&args.rig, &e)
            .and_then(|r| LoopModel::new(&r, &model, None))
            .ok()
            .and_then(|l| mode_at(&l.at_speed(23.0), mode, Whirl::Forward))
            .map_or(
                "the rig's law has no linear damping to compare".to_string(),
                |m| {
                    format!(
                        "with the earlier hand-picked 3000 N·s/m its Λ at 23 Hz is {:.3}, see \
                     `amb-hil stability --set controller.linear.damping=3000`",
                        m.log_decrement
                    )
                },
            )
    };
    // What the map predicts for a noise-driven line: amplitude ∝ 1/√(ζ·ω³) of a mode under
    // white force noise (variance ∝ 1/(ζ ω³)); with the same excitation the ratio 25/19 Hz.
    let predicted = |map: &[SpeedPoint]| {
        let (a, b) = (
            mode_at(point_at(map, 19.0), mode, Whirl::Forward),
            mode_at(point_at(map, 25.0), mode, Whirl::Forward),
        );
        match (a, b) {
            (Some(a), Some(b)) if a.damping_ratio > 0.0 && b.damping_ratio > 0.0 => {
                (a.damping_ratio * a.frequency_hz.powi(3)
                    / (b.damping_ratio * b.frequency_hz.powi(3)))
                .sqrt()
            }
            _ => f64::NAN,
        }
    };
    let _ = writeln!(
        w,
        "\nExplanation. The amplitude-independent law of the paper (α = 1) gives inner damping \
         a fixed sign and size above the critical speed: the first-harmonic term is \
         −(δ/2π)·ω·sign(1 − ν/ω), independent of how far above. So in this model the \
         supercritical forward flexural whirl has about the same damping at 19 and at 25 Hz \
         (Λ {:.4} → {:.4} for δ = 0.05, {:.4} → {:.4} for δ = 0.10, the change from the \
         gyroscopic shift and the controller's phase at the new frequency), and a line driven \
         by the same broadband excitation keeps its height: the map predicts a 25/19 Hz ratio \
         of √(ζ₁₉ω₁₉³/(ζ₂₅ω₂₅³)) = {:.2} (δ = 0.05) and {:.2} (δ = 0.10). With δ it grows \
         by √(Λ₀.₀₅/Λ₀.₁₀) = {:.2} at 23 Hz: the designed controller damps mode {} through \
         the bearings (Λ ≈ {:.1}; it has a large share of its strain energy in the \
         supports), far more than inner damping removes (δ = 0.05 more takes {:.3} off Λ), \
         so neither trend can show within the scatter of a noise-driven line. What could \
         make it grow with speed and δ in the paper's setting: a lighter-damped first \
         flexural mode (a controller with less damping there: {}), an \
         excitation that grows with speed (the relay's switching driven by a growing 1× \
         current, or a dead space crossed at the 1× frequency), an amplitude-dependent \
         inner damping (α ≠ 1, eq. 2), or a mode close to zero damping, where a small drift \
         of Λ with speed changes the height by a large factor.\n",
        lam(&maps[0], 19.0),
        lam(&maps[0], 25.0),
        lam(&maps[1], 19.0),
        lam(&maps[1], 25.0),
        predicted(&maps[0]),
        predicted(&maps[1]),
        (lam(&maps[0], 23.0) / lam(&maps[1], 23.0)).sqrt(),
        mode + 1,
        lam(&maps[0], 23.0),
        lam(&maps[0], 23.0) - lam(&maps[1], 23.0),
        hand_picked,
    );
    // ISO 14839-2 at every sensor over each run-up (the summaries' verdicts).
    let _ = writeln!(
        w,
        "## Vibration zones (ISO 14839-2)\n\n\
         Each sensor's largest radius over the run-up against the smallest touchdown clearance \
         C_min, zone limits A/B, B/C, C/D at {} × C_min. {}\n\n\
         | run | sensor | largest radius | × C_min | zone |\n|---|---|---|---|---|",
        amb_rig::zones::VIBRATION_LIMITS
            .map(|l| l.to_string())
            .join(", "),
        amb_rig::zones::VIBRATION_SOURCE
    );
    for (r, d) in runs.iter().zip(DELTAS) {
        for (sensor, v) in &r.summary.vibration_zones {
            let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            let _ = writeln!(
                w,
                "| δ = {d:.2} | {sensor} | {:.1} µm | {:.3} | {} |",
                f("peak_m") * um,
                f("fraction_of_clearance"),
                v["zone"].as_str().unwrap_or("?")
            );
        }
    }
    let _ = writeln!(w);
    let _ = writeln!(
        w,
        "## Notes\n\n\
         * The controller's computation delay is one sample ({:.0} µs at {} Hz) and the \
         forces are held over each half-substep (the relay's switching instants are solved \
         exactly): the figures depend on the polling rate; compare with a run at \
         `--set loop.rate_hz=10000 --set loop.substeps=1`.\n\
         * Every run is one realisation of seeded sensor noise and relay switching; single \
         spectral lines of noise-driven modes scatter by tens of per cent between windows.\n\
         * The stability map linearizes: the relay's band and the dead space are not in it \
         ({}).\n",
        1e6 / rig.loop_rate_hz,
        rig.loop_rate_hz,
        loops[0].amplifier_note
    );
    if !diverged.is_empty() {
        let _ = writeln!(
            w,
            "## Diverged runs\n\n{} of {jobs} runs stopped early: their plant state diverged, \
             so the figures and verdicts that use them are not findings.\n",
            diverged.len()
        );
        for d in &diverged {
            let _ = writeln!(w, "* {d}");
        }
        let _ = writeln!(w);
    }
    let _ = writeln!(w, "## Verdicts\n\n| statement | reproduced |\n|---|---|");
    for (s, ok) in &verdicts {
        let _ = writeln!(w, "| {s} | {} |", yes(*ok));
    }
    let path = out.join("report.md");
    std::fs::write(&path, &report).map_err(|e| Error::io(&path, e))?;

    let json = CaseStudyJson {
        rig: rig.name.clone(),
        rate_hz: rig.loop_rate_hz,
        substeps: rig.substeps,
        duration_scale: scale,
        sensor: args.sensor.clone(),
        first_flexural_hz: f_flex,
        runs: runs
            .iter()
            .zip(DELTAS)
            .enumerate()
            .map(|(i, (r, d))| RunFigures {
                delta: d,
                wall_s: r.summary.wall_s,
                real_time_factor: r.summary.real_time_factor,
                steps: r.summary.steps,
                contact_events: r.summary.contact_events,
                fault: r.summary.fault.map(|f| f.to_string()),
                amplitude_vs_speed: amp[i].clone(),
            })
            .collect(),
        subcritical: steady.clone(),
        spectral: spec,
        stability: maps,
        verdicts: verdicts.clone(),
    };
    let path = out.join("case_study.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))?;

    let mut lines: Vec<String> = runs
        .iter()
        .zip(DELTAS)
        .map(|(r, d)| {
            format!(
                "run-up δ = {d:.2}: {} steps, {:.1} s simulated in {:.2} s ({:.0}× real time)",
                r.summary.steps,
                r.summary.simulated_s,
                r.summary.wall_s,
                r.summary.real_time_factor
            )
        })
        .collect();
    lines.extend(
        verdicts
            .iter()
            .map(|(s, ok)| format!("  {s}: {}", yes(*ok))),
    );
    lines.push(format!(
        "  wrote {} (report.md, fig1…fig6 .png/.svg)",
        out.display()
    ));
    Ok(Outcome {
        lines,
        diverged,
        out: out.clone(),
    })
}

/// What a case study leaves besides its files.
#[derive(Debug)]
pub struct Outcome {
    /// The lines for people: each run-up, each verdict, where the files went.
    pub lines: Vec<String>,
    /// The runs whose plant state diverged, one line each.
    pub diverged: Vec<String>,
    /// The output folder.
    pub out: PathBuf,
}

impl Outcome {
    /// A diverged run is a failed case study (as a diverged `simulate`): one line naming it.
    pub fn result(&self) -> Result<()> {
        match self.diverged.split_first() {
            None => Ok(()),
            Some((first, rest)) => Err(Error::Run(format!(
                "case study: {first}{}; what could be written is in {}",
                if rest.is_empty() {
                    String::new()
                } else {
                    format!(
                        " (and {} more diverged runs, listed in report.md)",
                        rest.len()
                    )
                },
                self.out.display()
            ))),
        }
    }
}

fn yes(b: bool) -> &'static str {
    if b {
        "reproduced"
    } else {
        "not reproduced"
    }
}

/// "relay amplifiers (0.1 A band) with a 0.05 A dead space" and the like.
fn describe_amplifier(rig: &amb_rig::config::Rig) -> String {
    use amb_core::plant::amplifier::AmplifierKind;
    let Ok(a) = rig.plant_config().map(|p| p.amplifier) else {
        return "?".into();
    };
    let kind = match a.kind {
        AmplifierKind::Relay { dead_zone_a, .. } => {
            format!("relay amplifiers ({dead_zone_a} A current-error band)")
        }
        AmplifierKind::Linear { bandwidth_hz, .. } => {
            format!("linear amplifiers ({bandwidth_hz} Hz)")
        }
        AmplifierKind::Ideal => "ideal amplifiers".into(),
    };
    if a.input_dead_zone_a > 0.0 {
        format!(
            "{kind} with a {} A dead space on the command",
            a.input_dead_zone_a
        )
    } else {
        format!("{kind} without dead space")
    }
}

/// Where the figures go in `dir`.
pub fn figure_paths(dir: &Path) -> Vec<PathBuf> {
    [
        "fig1_displacement_vs_speed",
        "fig2_oscillations_10hz",
        "fig3_oscillations_22hz",
        "fig4_oscillations_25hz",
        "fig5_spectrum_23hz",
        "fig6_first_flexural_peak",
    ]
    .iter()
    .map(|s| dir.join(format!("{s}.png")))
    .collect()
}
