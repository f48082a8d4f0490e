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

mod figures;
mod report;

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

/// Everything the figures and the verdicts read: the rig, its modal model and stability maps,
/// and the runs.
pub(crate) struct Study<'a> {
    args: &'a CaseStudy,
    rig: amb_rig::config::Rig,
    model: ModalModel,
    /// The first flexural mode (0-based) and its frequency on the assigned stiffness, Hz.
    mode: usize,
    f_flex: f64,
    scenario: Scenario,
    extra: Vec<Override>,
    loops: Vec<LoopModel>,
    maps: Vec<Vec<SpeedPoint>>,
    variants: Vec<(String, Vec<String>)>,
    dead_space_a: f64,
    /// Length of each subcritical run, s.
    sub_s: f64,
    /// Wall time of all the runs, s.
    wall: f64,
    jobs: usize,
    runs: Vec<Run>,
    steady: Vec<Steady>,
    diverged: Vec<String>,
}

/// What the figures computed that the verdicts read.
pub(crate) struct Figures {
    amp: Vec<Vec<(f64, f64)>>,
    sensors: Vec<String>,
    spec: Vec<SensorSpec>,
}

/// The statements and whether each was reproduced.
type Verdicts = Vec<(String, bool)>;

/// µm per m.
const UM: f64 = 1e6;

/// "δ = 0.05".
fn delta_name(d: f64) -> String {
    format!("δ = {d:.2}")
}

/// `extra` and one built-in override `key = v`.
fn with_override(extra: &[Override], key: &str, v: f64) -> Vec<Override> {
    let mut e = extra.to_vec();
    e.push(Override::builtin("case study", key, &toml::Value::Float(v)));
    e
}

/// The log decrement of `mode`'s forward whirl at `f` Hz in `map`.
fn lam(mode: usize, map: &[SpeedPoint], f: f64) -> f64 {
    mode_at(point_at(map, f), mode, Whirl::Forward).map_or(f64::NAN, |m| m.log_decrement)
}

/// Runs the case study: the maps, the runs, the figures, the verdicts, `report.md` and
/// `case_study.json`.
pub fn run(args: &CaseStudy) -> Result<Outcome> {
    let s = prepare_and_run(args)?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let f = figures::write(&s)?;
    let mut report = String::new();
    let mut verdicts = Verdicts::new();
    let w = &mut report;
    report::head(&s, w);
    report::statement_a(&s, &f, w, &mut verdicts)?;
    report::statement_b(&s, &f, w, &mut verdicts);
    report::statement_c(&s, &f, w, &mut verdicts);
    report::statement_d(&s, &f, w, &mut verdicts);
    report::closing(&s, w, &verdicts);
    let path = out.join("report.md");
    std::fs::write(&path, &report).map_err(|e| Error::io(&path, e))?;
    write_json(&s, f, &verdicts)?;
    let mut lines: Vec<String> = s
        .runs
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
            .map(|(st, ok)| format!("  {st}: {}", yes(*ok))),
    );
    lines.push(format!(
        "  wrote {} (report.md, fig1…fig6 .png/.svg)",
        out.display()
    ));
    Ok(Outcome {
        lines,
        diverged: s.diverged,
        out: out.clone(),
    })
}

/// The stability maps for both δ, the two run-ups and the subcritical amplifier runs.
fn prepare_and_run(args: &CaseStudy) -> Result<Study<'_>> {
    flag(
        "--duration-scale",
        args.duration_scale,
        Range::new(1e-3, 10.0, ""),
    )?;
    let extra = parse_sets(&args.set)?;
    let rig = load_rig(&args.rig, &extra)?;
    // Before any of the runs: the figures' sensor must be one of the rig's.
    if !rig.sensors.iter().any(|s| s.name == args.sensor) {
        return Err(Error::Usage(format!(
            "--sensor {}: the rig has no such sensor ({})",
            args.sensor,
            rig.sensors
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let (mode, f_flex) = first_flexural(&model)
        .ok_or_else(|| Error::Check("the rig's modal basis has no flexural mode".into()))?;
    let scenario = runup(args.duration_scale);
    // The closed-loop stability map of the rig for each δ.
    let loops = DELTAS
        .iter()
        .map(|&d| {
            let r = load_rig(
                &args.rig,
                &with_override(&extra, "inner_damping.log_decrement", d),
            )?;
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
            &with_override(&extra, "inner_damping.log_decrement", d),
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
    Ok(Study {
        args,
        rig,
        model,
        mode,
        f_flex,
        scenario,
        extra,
        loops,
        maps,
        variants,
        dead_space_a,
        sub_s,
        wall,
        jobs,
        runs,
        steady,
        diverged,
    })
}

/// `case_study.json`: the figures of every run, the subcritical table, the spectra, the maps
/// and the verdicts.
fn write_json(s: &Study, f: Figures, verdicts: &Verdicts) -> Result<()> {
    let (rig, args, out) = (&s.rig, s.args, &s.args.out);
    let Figures { amp, spec, .. } = f;
    let scale = args.duration_scale;
    let (runs, steady, f_flex, maps) = (&s.runs, &s.steady, s.f_flex, s.maps.clone());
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
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))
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
