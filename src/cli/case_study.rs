//! `amb-hil case-study`: section IV of the paper (inner damping on the RSM rotor) in one
//! command. Two run-ups 0 → 25 Hz at 0.1 Hz/s (δ = 0.05 and δ = 0.10, in parallel), three
//! short constant-10 Hz runs with different amplifier dead zones, figures 1–6 as PNG+SVG and
//! `report.md` setting the paper's statements beside our numbers, with the criteria used.
//!
//! The 10/22/23/25 Hz figures are windows cut from the run-up telemetry around the time the
//! ramp passes those speeds (at 0.1 Hz/s a 1 s trace spans 0.1 Hz, a 4 s spectrum 0.4 Hz);
//! the 25 Hz window is the last second of the ramp (24.9 … 25.0 Hz).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use crate::cli::simulate::{parse_sets, run_scenario, Run};
use crate::config::range::{flag, Range};
use crate::config::{load_rig, Override};
use crate::plot::{LineChart, Series, PALETTE};
use crate::progress::{Mode, Progress};
use crate::rotor::{campbell, ModalModel, ModeKind};
use crate::sim::analysis::{self, TrackedPeak};
use crate::sim::scenario::SpeedSegment;
use crate::sim::sweep::parallel_map;
use crate::sim::Scenario;
use crate::{Error, Result};

/// The two inner-damping log decrements of the paper.
pub const DELTAS: [f64; 2] = [0.05, 0.10];
/// Subcritical speeds of the amplifier check, Hz (6 s constant-speed runs).
pub const SUBCRITICAL_HZ: [f64; 2] = [5.0, 10.0];

/// Amplifier variants of the subcritical check: (label, overrides as `KEY=VALUE`). The first
/// four answer "set by the dead zone" (none, narrower, the rig's, wider); the last is an
/// observation: a dead zone on the control-current command instead of the current error.
pub const AMPLIFIERS: [(&str, &str); 5] = [
    ("ideal amplifier (no dead zone)", "amplifier.type=\"ideal\""),
    ("relay, dead zone 0.05 A", "amplifier.dead_zone=0.05"),
    ("relay, dead zone 0.1 A (rig)", "amplifier.dead_zone=0.1"),
    ("relay, dead zone 0.2 A", "amplifier.dead_zone=0.2"),
    (
        "relay 0.1 A + 0.1 A dead zone on the command",
        "amplifier.input_dead_zone=0.1",
    ),
];

/// Steady displacement of one subcritical run: (largest, rms) radius after 2 s, m.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Steady {
    /// Rotation frequency, Hz.
    pub speed_hz: f64,
    /// Index into `AMPLIFIERS`.
    pub amplifier: usize,
    /// Largest radius after 2 s, m.
    pub peak_m: f64,
    /// Rms radius after 2 s, m.
    pub rms_m: f64,
}

/// Arguments of `amb-hil case-study`.
#[derive(Debug, Args)]
pub struct CaseStudyArgs {
    /// Rig file (TOML), normally `hil/rsm.toml`.
    #[arg(long)]
    pub rig: PathBuf,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Scale of the run-up duration (the ramp rate is 0.1/F Hz/s, so it still ends at
    /// 25 Hz); below 1 for quick looks, 1 for the paper's 250 s.
    #[arg(long, default_value_t = 1.0)]
    pub duration_scale: f64,
    /// Extra rig override for every run, e.g. `--set loop.rate_hz=10000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Sensor whose displacement the figures show.
    #[arg(long, default_value = "upper")]
    pub sensor: String,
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

/// Band in which the first-flexural whirl is sought at rotation frequency `speed_hz`: from
/// its backward-whirl frequency − 2 Hz to its forward-whirl frequency + 2 Hz (Campbell).
pub fn flexural_band(model: &ModalModel, mode: usize, speed_hz: f64) -> (f64, f64) {
    let p = &campbell(model, &[speed_hz])[0];
    (p.backward_hz[mode] - 2.0, p.forward_hz[mode] + 2.0)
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

/// Runs the command.
pub fn run(args: &CaseStudyArgs) -> Result<()> {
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
    let start = Instant::now();
    let jobs = DELTAS.len() + SUBCRITICAL_HZ.len() * AMPLIFIERS.len();
    let progress = Progress::start(
        "case study",
        "runs",
        jobs,
        Mode::detect(crate::cli::quiet()),
    );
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
        for a in 0..AMPLIFIERS.len() {
            cases.push((f, a));
        }
    }
    // 6 s each (the first third dropped), shorter only for quick looks (--duration-scale < 0.1).
    let sub_s = 6.0 * (10.0 * args.duration_scale).clamp(0.1, 1.0);
    let steady = parallel_map(&cases, 2, |&(f, a)| -> Result<Steady> {
        let _job = progress.begin(&format!("{f} Hz, {}", AMPLIFIERS[a].0));
        let mut e = extra.clone();
        e.extend(parse_sets(&[AMPLIFIERS[a].1.to_string()])?);
        let run = run_scenario(&args.rig, &Scenario::constant("sub", f, sub_s), &e, false)?;
        let (peak_m, rms_m) = Traces::of(&run, &args.sensor)?.radius_after(sub_s / 3.0);
        Ok(Steady {
            speed_hz: f,
            amplifier: a,
            peak_m,
            rms_m,
        })
    });
    progress.end();
    let steady = steady.into_iter().collect::<Result<Vec<_>>>()?;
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
    for st in model.stations_of(crate::rotor::StationKind::Sensor) {
        if !sensors.contains(&st.name) {
            sensors.push(st.name.clone());
        }
    }
    let band23 = flexural_band(&model, mode, 23.0);
    let scale = args.duration_scale;
    let mut spec: Vec<SensorSpec> = Vec::new();
    for sensor in &sensors {
        for (run, d) in runs.iter().zip(DELTAS) {
            let t = Traces::of(run, sensor)?;
            let (_, r) = window_at(&t, 23.0, 4.0);
            let speed = mean(t.speed[r.clone()].iter().copied());
            let sp = analysis::spectrum(&t.x[r], t.rate_hz);
            let rot = analysis::peak_in(&sp, speed - EXCLUDE_HZ, speed + EXCLUDE_HZ);
            let flex = distinct_peak(&sp, band23, speed);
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
                |s| flexural_band(&model, mode, s),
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
    LineChart {
        title: "Fig. 5: spectrum of sensor x at 23 Hz (4 s run-up window, Hann)".into(),
        x_label: "frequency [Hz]".into(),
        y_label: "amplitude [µm]".into(),
        series: per_spec(&|s| s.spectrum.clone()),
    }
    .write(out, "fig5_spectrum_23hz")?;
    LineChart {
        title: format!("Fig. 6: first flexural mode ({f_flex:.1} Hz) peak in the sensor x spectra"),
        x_label: "rotation frequency [Hz]".into(),
        y_label: "peak amplitude [µm]".into(),
        series: per_spec(&|s| {
            s.tracked
                .iter()
                .map(|q| (q.speed_hz, q.amplitude))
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
         parallel: {:.1} s wall for everything. First flexural mode: {:.2} Hz on the assigned \
         stiffness (mode {}).\n",
        rig.name,
        rig.loop_rate_hz,
        rig.substeps,
        describe_amplifier(&rig),
        args.sensor,
        0.1 / scale,
        scenario.duration_s,
        wall,
        f_flex,
        mode + 1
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
    let set_by_dz = SUBCRITICAL_HZ
        .iter()
        .all(|&f| st(f, 3) > 1.3 * st(f, 2) && st(f, 0) < 0.67 * st(f, 2));
    verdicts.push(("(a) nearly constant below 15 Hz".to_string(), flat));
    verdicts.push(("(a) set by the amplifier dead zone".to_string(), set_by_dz));
    let _ = writeln!(
        w,
        "## (a) Below 15 Hz the displacement is nearly constant, set by the amplifier dead zone\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig2_oscillations_10hz.png`.\n\n\
         * Bins 1–15 Hz (0.25 Hz), δ = 0.05: median {:.2} µm, largest {:.2} µm at {:.2} Hz \
         (δ = 0.10: median {:.2} µm). Criterion \"nearly constant\": largest ≤ 2 × median → \
         **{}**.\n\
         * Constant-speed runs, {sub_s} s, radius after {:.1} s (δ = 0.05), largest / rms:\n",
        med0 * um,
        max0 * um,
        at_max,
        med1 * um,
        yes(flat),
        sub_s / 3.0,
    );
    let _ = writeln!(
        w,
        "| amplifier | {} |",
        SUBCRITICAL_HZ.map(|f| format!("{f} Hz")).join(" | ")
    );
    let _ = writeln!(w, "|---|{}", "---|".repeat(SUBCRITICAL_HZ.len()));
    for (a, (label, _)) in AMPLIFIERS.iter().enumerate() {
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
    let _ = writeln!(
        w,
        "\nCriterion \"set by the dead zone\" (largest radius, at every speed of the table): \
         the 0.2 A dead zone raises it by > 30 % over the rig's 0.1 A and the ideal amplifier \
         lowers it below 2/3 → **{}**. The last row is not the rig's model: it puts the dead \
         zone on the control-current command (`amplifier.input_dead_zone`), where no control \
         force acts until (k + k_s)·|x| > k_i·0.1 A.\n",
        yes(set_by_dz)
    );
    if !flat {
        let _ = writeln!(
            w,
            "Not reproduced as stated: the model shows the rigid-body resonances (7.5 and \
             8.2 Hz on the assigned stiffness) as a hump in figure 1; away from them the level \
             is close to the median above.\n"
        );
    }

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
    let _ = writeln!(
        w,
        "## (b) In resonance and above, the displacement is larger for δ = 0.10 than for 0.05\n\n\
         Figure: `fig1_displacement_vs_speed.png`, `fig3_oscillations_22hz.png`, \
         `fig4_oscillations_25hz.png`.\n\n\
         * Bins ≥ 15 Hz: mean of δ=0.10/δ=0.05 = {:.2}; δ = 0.10 larger in {} of {} bins; mean \
         level δ = 0.05: {:.2} µm, δ = 0.10: {:.2} µm. Criterion: mean ratio > 1.1 and larger in \
         ≥ 75 % of bins → **{}**.\n",
        ratio,
        larger,
        pairs.len(),
        mean(pairs.iter().map(|p| p.0)) * um,
        mean(pairs.iter().map(|p| p.1)) * um,
        yes(b_ok)
    );

    // (c)
    let _ = writeln!(
        w,
        "## (c) The spectrum at 23 Hz shows the rotation frequency and the first flexural \
         eigenfrequency\n\nFigure: `fig5_spectrum_23hz.png` (4 s window of the run-up centred \
         on 23 Hz; first-flexural band {:.1}–{:.1} Hz, lines within {EXCLUDE_HZ} Hz of the \
         rotation frequency excluded; a line counts if it is a local maximum inside the band).\n",
        band23.0, band23.1
    );
    for sensor in &sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let ok = mine.iter().all(|s| {
            s.rot.is_some_and(|p| p.1 > 3.0 * s.floor)
                && s.flex.is_some_and(|p| p.1 > 3.0 * s.floor)
        });
        for s in &mine {
            let rot = s.rot.map_or("none".to_string(), |p| {
                format!("{:.3} µm at {:.2} Hz", p.1 * um, p.0)
            });
            let flex = s.flex.map_or("no distinct line".to_string(), |p| {
                format!(
                    "{:.3} µm at {:.2} Hz ({:.1} × the median, {:+.2} Hz from {f_flex:.2} Hz)",
                    p.1 * um,
                    p.0,
                    p.1 / s.floor,
                    p.0 - f_flex
                )
            });
            let mut lines: Vec<(f64, f64)> = s
                .spectrum
                .windows(3)
                .filter(|w| w[1].1 > w[0].1 && w[1].1 >= w[2].1)
                .map(|w| w[1])
                .collect();
            lines.sort_by(|a, b| b.1.total_cmp(&a.1));
            let top: Vec<String> = lines
                .iter()
                .take(4)
                .map(|p| format!("{:.2} Hz ({:.3} µm)", p.0, p.1 * um))
                .collect();
            let _ = writeln!(
                w,
                "* {} sensor, δ = {:.2}: rotation line {rot}; first-flexural line {flex}; median \
                 1–50 Hz {:.4} µm; largest lines: {}.",
                s.sensor,
                s.delta,
                s.floor * um,
                top.join(", ")
            );
        }
        let _ = writeln!(
            w,
            "\n{sensor} sensor: criterion both lines above 3 × the median (the flexural one a \
             distinct line in the band) → **{}**.\n",
            yes(ok)
        );
        verdicts.push((
            format!("(c) 23 Hz spectrum, {sensor} sensor: rotation and first flexural"),
            ok,
        ));
    }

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
         Figure: `fig6_first_flexural_peak.png` (4 s windows, hop 1 s at the paper's rate; the \
         largest line in the band backward-whirl − 2 Hz … forward-whirl + 2 Hz of mode {} from \
         the Campbell diagram, lines within {EXCLUDE_HZ} Hz of the rotation frequency excluded; \
         near 14–18 Hz the 1× line sits inside the band and the exclusion removes the mode's own \
         neighbourhood, so read that stretch with care; one 4 s window of a noise-driven line \
         scatters by tens of per cent, hence the means over speed ranges).\n",
        mode + 1
    );
    for sensor in &sensors {
        let mine: Vec<&SensorSpec> = spec.iter().filter(|s| &s.sensor == sensor).collect();
        let early: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 18.5, 19.5)).collect();
        let late: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 24.0, 25.1)).collect();
        let sup: Vec<f64> = mine.iter().map(|s| avg(&s.tracked, 16.5, 25.1)).collect();
        for (i, s) in mine.iter().enumerate() {
            let _ = writeln!(
                w,
                "* {sensor} sensor, δ = {:.2}: mean peak 10–14 Hz {:.3} µm, 18.5–19.5 Hz {:.3} µm, \
                 24–25 Hz {:.3} µm (24–25 / 18.5–19.5 = {:.2}); mean over 16.5–25 Hz {:.3} µm.",
                s.delta,
                avg(&s.tracked, 10.0, 14.0) * um,
                early[i] * um,
                late[i] * um,
                late[i] / early[i],
                sup[i] * um
            );
        }
        let grows_speed = early.iter().zip(&late).all(|(e, l)| *l > 1.2 * e);
        let grows_delta = sup.len() == 2 && sup[1] > 1.2 * sup[0];
        let _ = writeln!(
            w,
            "\n{sensor} sensor: with speed, 24–25 Hz > 1.2 × 18.5–19.5 Hz for both δ → **{}**; \
             with δ, mean over 16.5–25 Hz of δ = 0.10 > 1.2 × δ = 0.05 (ratio {:.2}) → **{}**.\n",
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
    let _ = writeln!(
        w,
        "## Notes\n\n\
         * The controller's computation delay is one sample ({:.0} µs at {} Hz) and the relay \
         switching is resolved in micro-steps of the substep: the figures depend on the polling \
         rate; compare with a run at `--set loop.rate_hz=10000 --set loop.substeps=1`.\n\
         * Every run is one realisation of seeded sensor noise and relay switching; single \
         spectral lines of noise-driven modes scatter by tens of per cent between windows.\n",
        1e6 / rig.loop_rate_hz,
        rig.loop_rate_hz
    );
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
        verdicts: verdicts.clone(),
    };
    let path = out.join("case_study.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))?;

    for (r, d) in runs.iter().zip(DELTAS) {
        println!(
            "run-up δ = {d:.2}: {} steps, {:.1} s simulated in {:.2} s ({:.0}× real time)",
            r.summary.steps, r.summary.simulated_s, r.summary.wall_s, r.summary.real_time_factor
        );
    }
    for (s, ok) in &verdicts {
        println!("  {s}: {}", yes(*ok));
    }
    println!("  wrote {} (report.md, fig1…fig6 .png/.svg)", out.display());
    Ok(())
}

fn yes(b: bool) -> &'static str {
    if b {
        "reproduced"
    } else {
        "not reproduced"
    }
}

/// "relay amplifiers, dead zone 0.1 A" and the like.
fn describe_amplifier(rig: &crate::config::Rig) -> String {
    use crate::plant::amplifier::AmplifierKind;
    match rig.plant_config().map(|p| p.amplifier.kind) {
        Ok(AmplifierKind::Relay { dead_zone_a, .. }) => {
            format!("relay amplifiers with a {dead_zone_a} A dead zone")
        }
        Ok(AmplifierKind::Linear { bandwidth_hz, .. }) => {
            format!("linear amplifiers ({bandwidth_hz} Hz)")
        }
        Ok(AmplifierKind::Ideal) => "ideal amplifiers".into(),
        Err(_) => "?".into(),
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
