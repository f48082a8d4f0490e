//! `amb-hil commission sensitivity` over the in-process loopback, lock-step, against the
//! built-in controller (the simulated peer runs the rig's own `[controller]`): the measured
//! sensitivity G_s agrees with the analytic one of the linearized plant and controller
//! (src/commission/model.rs), whatever gains hil/rsm.toml holds.
//!
//! The rig's relay amplifier is replaced by an ideal one (`--set amplifier={ type = "ideal" }`
//! as a user would): the relay's switching band is not linear, the rest is.

mod common;

use amb_rig::config::{load_rig, Override};
use amb_rig::zones::Zone;
use amb_studies::commission::report::{agreement, TOLERANCE_PEAK_DB};
use amb_studies::commission::signal::ExcitationKind;
use amb_studies::commission::{self, Plan};

fn rig() -> amb_rig::config::Rig {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
    let ideal = Override::flag(
        "amplifier",
        "{ type = \"ideal\", lag_samples = 1, max_current = 8.0 }",
    )
    .unwrap();
    load_rig(&path, &[ideal]).unwrap()
}

/// Every AMB axis, multisine 2–2000 Hz, 3 settling + 4 averaged periods of 0.5 s, peak
/// excitation 0.05·C_min (12.5 µm). At every line with γ² ≥ 0.9:
/// |G_meas − G_model| ≤ 4σ + 4 %·max(|G_model|, 1), σ = |G|·√((1 − γ²)/(P·γ²)) the scatter of
/// the mean of P periods under the sensor noise and quantization (no bias: the input is
/// known exactly); the 4 % is the model's error, mostly the inner damping's describing
/// function (exact for one harmonic only; with the inner damping off the largest deviation
/// is 1.7 %). The peak over the lines within 0.5 dB. The rotor stays in zone A and the coils
/// in their linear range, without a trip or a contact; in lock-step τ answers the newest frame.
#[test]
fn loopback_sensitivity_matches_the_analytic_model() {
    let rig = rig();
    let clearance = amb_rig::assembly::min_clearance_m(&rig).unwrap().unwrap();
    let plan = Plan {
        iface: "loopback".into(),
        lockstep: true,
        axes: commission::parse_axes(&rig, "all").unwrap(),
        band_hz: (2.0, 2000.0),
        kind: ExcitationKind::Multisine,
        amplitude_m: commission::DEFAULT_AMPLITUDE_FRACTION * clearance,
        lines: 50,
        settle_periods: 3,
        periods: 4,
        settle_s: 0.5,
        target: Some(Zone::A),
        panel: None,
    };
    let m = commission::measure(&rig, &plan).unwrap();
    assert_eq!(m.axes.len(), 4);
    assert!(m.in_zone_a(), "peak {} m", m.peak_displacement_m);
    assert!(m.in_linear_range(), "peak {} A", m.peak_control_a);
    assert_eq!(m.summary.watchdog_trips, 0);
    assert_eq!(m.summary.touchdown_contacts, 0);
    assert_eq!(m.summary.loop_delay.command_age_periods_max, 0);
    for (a, g) in m.axes.iter().zip(agreement(&m)) {
        let g = g.expect("the rig has a built-in controller");
        assert!(g.lines >= 30, "{}: {} coherent lines", a.name, g.lines);
        assert_eq!(g.outside, 0, "{}: {g:?}", a.name);
        assert!(g.peak_db.abs() <= TOLERANCE_PEAK_DB, "{}: {g:?}", a.name);
        assert!(g.ok());
    }
    // The rotor is axisymmetric at standstill: x and y of a bearing measure the same G_s.
    for b in 0..2 {
        let (x, y) = (&m.axes[2 * b], &m.axes[2 * b + 1]);
        let (px, py) = (x.peak(0.9).unwrap(), y.peak(0.9).unwrap());
        assert!((px.0 / py.0 - 1.0).abs() < 0.05, "{px:?} vs {py:?}");
    }
    // The Bode chart: the zone bands under |G_s|, the legend right of both panels, and the
    // x and y axes of a bearing (the same G_s here) in different strokes, measured and
    // analytic.
    let bode = commission::report::bode_chart(&m);
    assert_eq!(bode.panels[0].bands, commission::report::zone_bands());
    let r = bode.render().unwrap();
    let legend = r.layout.legend.clone().unwrap();
    assert!(r.layout.plots.iter().all(|p| legend.0.start >= p.0.end));
    for panel in &bode.panels {
        let styles: Vec<_> = panel.curves.iter().map(|c| (c.color, c.stroke)).collect();
        for (i, s) in styles.iter().enumerate() {
            assert!(
                !styles[..i].contains(s),
                "{}: style repeated",
                panel.curves[i].name
            );
        }
        for b in ["lower", "upper"] {
            let stroke =
                |name: String| panel.curves.iter().find(|c| c.name == name).unwrap().stroke;
            for what in ["measured", "analytic"] {
                assert_ne!(
                    stroke(format!("{b}.x {what}")),
                    stroke(format!("{b}.y {what}")),
                    "{b} {what}"
                );
            }
        }
    }
    // The files: CSV with a row per axis and line, report.md with a verdict per axis.
    let dir = std::env::temp_dir().join(format!("amb-hil-commission-{}", std::process::id()));
    let files = commission::report::write(&m, &dir).unwrap();
    assert!(files.iter().all(|f| f.exists()));
    let csv = std::fs::read_to_string(dir.join("sensitivity.csv")).unwrap();
    let rows = m.axes.iter().map(|a| a.lines.len()).sum::<usize>();
    assert_eq!(csv.lines().count(), rows + 1);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for a in &m.axes {
        assert!(report.contains(&format!("| {} |", a.name)), "{report}");
    }
    assert!(report.contains("lock-step"));
    let _ = std::fs::remove_dir_all(&dir);
    // The validity sentences state the comparison that holds, whichever way the verdict goes
    // (regression: "268.25 µm < 0.3·C_min = 75.00 µm: NO").
    let valid = commission::report::markdown(&m);
    assert!(
        valid.contains(" µm < 0.3·C_min = ") && valid.contains(" A < bias "),
        "{valid}"
    );
    let mut bad = m.clone();
    bad.peak_displacement_m = 0.4 * bad.clearance_m;
    bad.peak_control_a = bad.bias_a;
    let invalid = commission::report::markdown(&bad);
    assert!(
        invalid.contains(" µm ≥ 0.3·C_min = ")
            && invalid.contains("**NO — measurement not valid**"),
        "{invalid}"
    );
    assert!(
        invalid.contains(" A ≥ bias ") && invalid.contains("**NO — the coils saturated**"),
        "{invalid}"
    );
}

/// An excitation too large for zone A is refused before anything runs (the amplitude rule's
/// hard bound, 0.3·C_min).
#[test]
fn refuses_an_amplitude_beyond_zone_a() {
    let rig = rig();
    let plan = Plan {
        iface: "loopback".into(),
        lockstep: true,
        axes: vec![0],
        band_hz: (5.0, 500.0),
        kind: ExcitationKind::Chirp,
        amplitude_m: 1e-4,
        lines: 10,
        settle_periods: 1,
        periods: 1,
        settle_s: 0.1,
        target: Some(Zone::A),
        panel: None,
    };
    let e = commission::measure(&rig, &plan).unwrap_err().to_string();
    assert!(e.contains("--amplitude"), "{e}");
}

/// `amb-hil simulate` judges each sensor's largest radius by ISO 14839-2: the zone is the one
/// of peak / C_min against 0.3, 0.4, 0.5 (C_min = 250 µm on the RSM rig), with a pass per
/// limit, in `summary.json`; 10 Hz constant speed levitated stays in zone A.
#[test]
fn simulate_reports_the_iso_14839_2_zone_per_sensor() {
    use amb_studies::sim::run::run_scenario;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut sc =
        amb_rig::scenario::Scenario::load(&root.join("hil/scenarios/constant-10hz.toml")).unwrap();
    sc.duration_s = sc.duration_s.min(1.0);
    let run = run_scenario(&root.join("hil/rsm.toml"), &sc, &[], false).unwrap();
    let s = &run.summary;
    assert_eq!(s.clearance_m, Some(2.5e-4));
    assert_eq!(s.vibration_zones.len(), 2);
    for (name, z) in &s.vibration_zones {
        let peak = s.peak_displacement_m[name].as_f64().unwrap();
        let f = peak / 2.5e-4;
        assert!((z["fraction_of_clearance"].as_f64().unwrap() - f).abs() < 1e-12);
        let expect = Zone::of(f, &amb_rig::zones::VIBRATION_LIMITS);
        assert_eq!(z["zone"], serde_json::json!(expect), "{name}: {z}");
        assert_eq!(z["below_ab"], f < 0.3);
        assert_eq!(expect, Zone::A, "{name}: {z}");
    }
}

/// `--excitation sine-sweep` (stepped sine): the lower and upper x axes (x and y measure the
/// same at standstill, above), 30 frequencies log-spaced over 2–2000 Hz, each in blocks of
/// whole periods (leakage-free), settled for at least 2 periods and the rule's time
/// (`commission::line_settle_s`: 0.98 s for the rotor's 7.5 Hz), then 4 blocks averaged;
/// peak excitation 0.05·C_min on every frequency. The same tolerance as the multisine
/// (4σ + 4 %·max(|G_model|, 1) at every line with γ² ≥ 0.9, peak within 0.5 dB), and — one
/// frequency at a time, the whole amplitude on it, and the inner damping's describing function
/// exact for one harmonic — a largest relative deviation no larger than the multisine's of
/// the same axis. Zone A and the linear range hold at every frequency.
#[test]
fn loopback_sine_sweep_matches_the_analytic_model_at_least_as_well_as_the_multisine() {
    let rig = rig();
    let clearance = amb_rig::assembly::min_clearance_m(&rig).unwrap().unwrap();
    let plan = |kind, lines, settle_periods, periods| Plan {
        iface: "loopback".into(),
        lockstep: true,
        axes: commission::parse_axes(&rig, "lower.x,upper.x").unwrap(),
        band_hz: (2.0, 2000.0),
        kind,
        amplitude_m: commission::DEFAULT_AMPLITUDE_FRACTION * clearance,
        lines,
        settle_periods,
        periods,
        settle_s: 0.5,
        target: Some(Zone::A),
        panel: None,
    };
    let sine = commission::measure(&rig, &plan(ExcitationKind::SineSweep, 30, 2, 4)).unwrap();
    let multi = commission::measure(&rig, &plan(ExcitationKind::Multisine, 50, 3, 4)).unwrap();
    assert_eq!(sine.design.lines(), 30);
    assert!(
        (sine.line_settle_s - 0.98).abs() < 0.01,
        "{}",
        sine.line_settle_s
    );
    assert!(sine.in_zone_a(), "peak {} m", sine.peak_displacement_m);
    assert!(sine.in_linear_range(), "peak {} A", sine.peak_control_a);
    assert_eq!(sine.summary.watchdog_trips, 0);
    assert_eq!(sine.summary.touchdown_contacts, 0);
    let (worst_axis, worst) = sine.worst_displacement().unwrap();
    assert_eq!(
        worst.peak_displacement_m, sine.peak_displacement_m,
        "{worst_axis}"
    );
    for a in &sine.axes {
        assert_eq!(a.checks.len(), 30);
    }
    let (ga, gm) = (agreement(&sine), agreement(&multi));
    for ((a, g), m) in sine.axes.iter().zip(ga).zip(gm) {
        let (g, m) = (g.unwrap(), m.unwrap());
        let (peak, at) = a.peak(0.9).unwrap();
        let (model_peak, model_at) = a.model_peak.unwrap();
        eprintln!(
            "{}: sine-sweep largest deviation {:.2} % ({} lines), peak {:.3} at {:.2} Hz \
             (analytic, fine grid: {:.3} at {:.2} Hz), {:+.3} dB; multisine {:.2} %, {:+.3} dB",
            a.name,
            100.0 * g.max_relative,
            g.lines,
            peak,
            at,
            model_peak,
            model_at,
            g.peak_db,
            100.0 * m.max_relative,
            m.peak_db
        );
        assert_eq!(g.lines, 30, "{}: every line coherent: {g:?}", a.name);
        assert!(g.ok(), "{}: {g:?}", a.name);
        assert!(
            g.max_relative <= m.max_relative,
            "{}: {g:?} vs {m:?}",
            a.name
        );
    }
    let report = commission::report::markdown(&sine);
    assert!(report.contains("stepped sine"), "{report}");
    assert!(report.contains("Per frequency"), "{report}");
    readme_quotes_these(&sine, &multi);
}

/// The README's sentence on the stepped sine (between its `sensitivity-figures` markers) is
/// this measurement's — lock-step over the loopback repeats bit for bit; `AMB_HIL_BLESS=1`
/// (`hil/readme-figures`) writes it anew.
fn readme_quotes_these(sine: &commission::Measurement, multi: &commission::Measurement) {
    let (ga, gm) = (agreement(sine), agreement(multi));
    let both = |f: &dyn Fn(usize) -> String| format!("{} and {}", f(0), f(1));
    let pct = |g: &[Option<commission::report::Agreement>], i: usize| {
        format!("{:.2} %", 100.0 * g[i].unwrap().max_relative)
    };
    let db = |i: usize| format!("{:+.3} dB", ga[i].unwrap().peak_db).replace('-', "−");
    let peak = |i: usize| {
        let (p, f) = sine.axes[i].peak(0.9).unwrap();
        format!("{p:.2} at {f:.2} Hz ({})", sine.axes[i].name)
    };
    let model = |i: usize| {
        let (p, f) = sine.axes[i].model_peak.unwrap();
        format!("{p:.2} at {f:.2} Hz")
    };
    let want = format!(
        "largest deviation {} of |G_model| against the multisine's {}; peak on the measured \
         lines {} from the analytic one on the same lines. Measured peaks {} against the \
         analytic {} on a fine grid.\n",
        both(&|i| format!("{} ({})", pct(&ga, i), sine.axes[i].name)),
        both(&|i| pct(&gm, i)),
        both(&db),
        both(&peak),
        both(&model),
    );
    common::readme::check_or_bless("sensitivity-figures", &want);
}
