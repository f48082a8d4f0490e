//! The physics behind the case study's findings on the RSM rig (`hil/rsm.toml`), and the
//! computation of its criteria. These tests assert what the model must do by its own physics
//! (the analytic dead-space offset, the stability map against the plant) — never whether the
//! paper's statement holds: the verdicts themselves are kept in the snapshot
//! `tests/data/case_study_verdicts.json` (checked by `tests/cli_case_study.rs`).
//!
//! Runs: constant speed, 8 s simulated, the first 2 s (the response to the unbalance switched
//! on at full speed) dropped. Measures (upper sensor unless said, radius r = √(x² + y²)):
//! r_max = max r, r_rms = √(mean r²); spectra Hann, amplitude-correct, of x over [2, 8) s.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use amb_core::rotor::ModalModel;
use amb_rig::config::load_rig;
use amb_rig::config::parse_sets;
use amb_rig::scenario::Scenario;
use amb_studies::case_study::{
    amplifier_variants, closed_loop_hz, distinct_peak, explain_line, first_flexural, flexural_band,
    Traces, EXCLUDE_HZ,
};
use amb_studies::sim::analysis;
use amb_studies::sim::run::run_scenario;
use amb_studies::stability::{LoopModel, ModeEigen, SpeedPoint, Whirl};

const SECONDS: f64 = 8.0;
const SETTLE: f64 = 2.0;

fn rig() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

/// One constant-speed run, traces of `sensor` (memoised across the tests of this binary).
fn run_at(speed_hz: f64, sets: &[&str], sensor: &str) -> Arc<Traces> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<Traces>>>> = OnceLock::new();
    let key = format!("{speed_hz} {sets:?} {sensor}");
    let cache = CACHE.get_or_init(Default::default);
    if let Some(t) = cache.lock().unwrap().get(&key) {
        return t.clone();
    }
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let extra = parse_sets(&sets).unwrap();
    let scenario = Scenario::constant("test", speed_hz, SECONDS);
    let r = run_scenario(&rig(), &scenario, &extra, false).unwrap();
    assert!(r.summary.fault.is_none(), "{:?}", r.summary.fault);
    assert_eq!(r.summary.contact_events, 0);
    let t = Arc::new(Traces::of(&r, sensor).unwrap());
    cache.lock().unwrap().insert(key, t.clone());
    t
}

/// The stability map of the rig with `sets`, and the first flexural mode's index.
fn loop_model(sets: &[&str]) -> (LoopModel, usize) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let rig = load_rig(&rig(), &parse_sets(&sets).unwrap()).unwrap();
    let m = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let (k, _) = first_flexural(&m).unwrap();
    (LoopModel::new(&rig, &m, None).unwrap(), k)
}

fn spectrum(t: &Traces) -> Vec<(f64, f64)> {
    let r = analysis::time_window(&t.t, SETTLE, SECONDS + 1.0);
    analysis::spectrum(&t.x[r], t.rate_hz)
}

fn delta(d: f64) -> String {
    format!("inner_damping.log_decrement={d}")
}

/// The dead space D on the command (`amplifier.input_dead_zone`), ideal amplifier, 5 Hz:
/// inside ±D no control current flows and the bearing is the magnet's negative stiffness
/// k_s, so the rotor drifts until the command leaves the dead space, |x*| = k_i·D/k (linear
/// law, k = the assigned stiffness). Asserted: the level follows D — r_rms(2·D)/r_rms(D) within
/// 2 ± 0.5 (D = 0.1 A and 0.2 A, well above the noise and the unbalance response) — and is of
/// the size of x* at the upper bearing (k_i = 300 N/A, k = 9.43e5 N/m): between 0.5 and 2 × x*.
#[test]
fn dead_space_sets_an_offset_proportional_to_it() {
    let ideal = "amplifier.type=\"ideal\"";
    let d1 = run_at(5.0, &[ideal, "amplifier.input_dead_zone=0.1"], "upper").radius_after(SETTLE);
    let d2 = run_at(5.0, &[ideal, "amplifier.input_dead_zone=0.2"], "upper").radius_after(SETTLE);
    let x_star = 300.0 * 0.1 / 9.43e5;
    eprintln!(
        "rms 0.1 A {:.2} µm, 0.2 A {:.2} µm; x* {:.2} µm",
        d1.1 * 1e6,
        d2.1 * 1e6,
        x_star * 1e6
    );
    assert!((d2.1 / d1.1 - 2.0).abs() < 0.5, "{d1:?} {d2:?}");
    assert!(
        d1.1 > 0.5 * x_star && d1.1 < 2.0 * x_star,
        "{d1:?} vs {x_star}"
    );
}

/// The case study's amplifier variants: the rig's own amplifier is the one without
/// overrides, and the others halve, double and remove its dead space.
#[test]
fn amplifier_variants_bracket_the_rigs_dead_space() {
    let v = amplifier_variants(0.05);
    assert_eq!(v.len(), 5);
    assert!(v[amb_studies::case_study::RIG_AMPLIFIER].1.is_empty());
    assert!(v[2].1[0].ends_with("=0.025"));
    assert!(v[4].1[0].ends_with("=0.1"));
    assert!(v[1].1[0].ends_with("=0.0"));
    // Every variant's overrides load.
    for (label, sets) in &v {
        let extra = parse_sets(sets).unwrap();
        load_rig(&rig(), &extra).unwrap_or_else(|e| panic!("{label}: {e}"));
    }
}

/// Inner damping acts on non-synchronous whirl only: on the synchronous unbalance orbit the
/// rotor is static in the rotating frame. With no noise and the ideal amplifier, and every
/// mode damped (the map's least ζ > 0 at 25 Hz for δ = 0.10), the 1× line at the upper sensor
/// at 25 Hz is the same for δ = 0.05 and 0.10 within 3 %.
#[test]
fn inner_damping_leaves_the_synchronous_orbit_alone() {
    let quiet = [
        "amplifier.type=\"ideal\"",
        "amplifier.input_dead_zone=0.0",
        "sensor[0].noise=0.0",
        "sensor[1].noise=0.0",
    ];
    let d10 = delta(0.1);
    let (lm, _) = loop_model(&[&quiet[..], &[d10.as_str()]].concat());
    let least = lm
        .at_speed(25.0)
        .modes
        .iter()
        .map(|m| m.damping_ratio)
        .fold(f64::INFINITY, f64::min);
    assert!(least > 0.0, "a mode is unstable at 25 Hz: ζ {least}");
    let line = |d: f64| {
        let dd = delta(d);
        let t = run_at(25.0, &[&quiet[..], &[dd.as_str()]].concat(), "upper");
        analysis::peak_in(&spectrum(&t), 24.8, 25.2).unwrap().1
    };
    let (a, b) = (line(0.05), line(0.1));
    eprintln!(
        "1× line at 25 Hz: δ 0.05 {:.4} µm, δ 0.10 {:.4} µm",
        a * 1e6,
        b * 1e6
    );
    assert!((b / a - 1.0).abs() < 0.03, "{a} {b}");
}

/// A noise-driven mode rings at its closed-loop frequency: at 23 Hz the first-flexural line
/// at the lower sensor (where mode 3 is observable) is a distinct line in the band and lies
/// within 0.5 Hz + 3 % (the Hann main lobe of the 6 s window is ±0.33 Hz) of the map's
/// forward or backward closed-loop frequency of mode 3.
#[test]
fn first_flexural_line_at_its_closed_loop_frequency() {
    let (lm, k) = loop_model(&[]);
    let t = run_at(23.0, &[], "lower");
    let sp = spectrum(&t);
    let map = lm.map(&[23.0]);
    let band = flexural_band(&map, k, 23.0);
    let (f, a) = distinct_peak(&sp, band, 23.0).expect("a distinct first-flexural line");
    let (bw, fw) = closed_loop_hz(&map, k, 23.0);
    eprintln!(
        "23 Hz lower: line {:.3} µm at {f:.2} Hz; map fwd {fw:.2} bwd {bw:.2}",
        a * 1e6
    );
    let tol = 0.5 + 0.03 * f;
    assert!(
        (f - fw).abs() < tol || (f - bw).abs() < tol,
        "{f} Hz vs {fw} / {bw}"
    );
}

/// A line driven by broadband excitation grows as the mode's damping falls: for white force
/// noise the variance of a mode is ∝ 1/(ζ·ω³), so A(δ = 0.10)/A(δ = 0.05) ≈ √(ζ₀.₀₅/ζ₀.₁₀) at
/// the same speed. Asserted at 22 Hz (lower sensor, the largest line in the first-flexural
/// band): the observed ratio within a factor 2 of the map's (one 6 s window of a noise-driven
/// line scatters by tens of per cent).
#[test]
fn flexural_line_height_follows_the_maps_damping() {
    let speed = 22.0;
    let (l5, k) = loop_model(&[&delta(0.05)]);
    let (l10, _) = loop_model(&[&delta(0.1)]);
    let zeta = |lm: &LoopModel| {
        lm.at_speed(speed)
            .modes
            .iter()
            .find(|m| m.mode == k && m.whirl == Whirl::Forward)
            .unwrap()
            .damping_ratio
    };
    let (z5, z10) = (zeta(&l5), zeta(&l10));
    assert!(z5 > 0.0 && z10 > 0.0, "ζ {z5} {z10}");
    let predicted = (z5 / z10).sqrt();
    let height = |d: f64, lm: &LoopModel| {
        let sp = spectrum(&run_at(speed, &[&delta(d)], "lower"));
        let band = flexural_band(&lm.map(&[speed]), k, speed);
        sp.iter()
            .filter(|(f, _)| *f >= band.0 && *f <= band.1 && (f - speed).abs() > EXCLUDE_HZ)
            .map(|p| p.1)
            .fold(0.0, f64::max)
    };
    let observed = height(0.1, &l10) / height(0.05, &l5);
    eprintln!("ζ {z5:.4} → {z10:.4}: predicted ratio {predicted:.2}, observed {observed:.2}");
    assert!(
        observed > predicted / 2.0 && observed < predicted * 2.0,
        "predicted {predicted}, observed {observed}"
    );
}

fn eig(mode: usize, whirl: Whirl, f: f64) -> ModeEigen {
    ModeEigen {
        mode,
        whirl,
        frequency_hz: f,
        growth_rate_per_s: -1.0,
        damping_ratio: 0.05,
        log_decrement: 0.3,
        share: 1.0,
    }
}

/// The line labels of the report: 1× within `EXCLUDE_HZ`, 2×, a closed-loop mode within
/// 0.5 Hz + 3 %, ν − f of a mode, else none.
#[test]
fn spectral_lines_are_explained_by_the_map() {
    let p = SpeedPoint {
        speed_hz: 23.0,
        modes: vec![
            eig(0, Whirl::Forward, 7.3),
            eig(2, Whirl::Forward, 16.2),
            eig(2, Whirl::Backward, 14.0),
        ],
        other_unstable: vec![],
    };
    assert!(explain_line(23.2, 23.0, &p).unwrap().starts_with("1×"));
    assert!(explain_line(46.1, 23.0, &p).unwrap().starts_with("2×"));
    assert!(explain_line(16.5, 23.0, &p)
        .unwrap()
        .contains("mode 3 forward"));
    assert!(explain_line(7.6, 23.0, &p)
        .unwrap()
        .contains("mode 1 forward"));
    // 23 − 14.0 = 9.0 Hz: mode 3 backward seen in the rotating frame.
    assert!(explain_line(9.0, 23.0, &p)
        .unwrap()
        .contains("ν − f of mode 3 backward"));
    assert!(explain_line(30.0, 23.0, &p).is_none());
}

/// `distinct_peak`: the largest line in the band, away from the rotation line, that is a
/// local maximum with both neighbours inside the band.
#[test]
fn distinct_peak_criterion() {
    let sp: Vec<(f64, f64)> = (0..200)
        .map(|i| {
            let f = i as f64 * 0.25;
            let a = 1.0
                + 50.0 * (-((f - 16.0) / 0.3).powi(2)).exp()
                + 100.0 * (-((f - 23.0) / 0.3).powi(2)).exp();
            (f, a)
        })
        .collect();
    let p = distinct_peak(&sp, (13.0, 19.0), 23.0).unwrap();
    assert_eq!(p.0, 16.0);
    // The band's edge on a falling skirt is not a distinct line.
    assert!(distinct_peak(&sp, (16.5, 19.0), 23.0).is_none());
    // The rotation line is excluded even inside the band.
    assert_eq!(distinct_peak(&sp, (13.0, 25.0), 23.0).unwrap().0, 16.0);
}

/// `closed_loop_hz` interpolates linearly between map points and holds the end values.
#[test]
fn closed_loop_frequency_is_interpolated_in_the_map() {
    let point = |speed: f64, f: f64| SpeedPoint {
        speed_hz: speed,
        modes: vec![eig(2, Whirl::Forward, f), eig(2, Whirl::Backward, f - 1.0)],
        other_unstable: vec![],
    };
    let map = [point(20.0, 16.0), point(21.0, 17.0)];
    let (b, f) = closed_loop_hz(&map, 2, 20.25);
    assert!(
        (f - 16.25).abs() < 1e-12 && (b - 15.25).abs() < 1e-12,
        "{b} {f}"
    );
    assert_eq!(closed_loop_hz(&map, 2, 30.0).1, 17.0);
    assert_eq!(closed_loop_hz(&map, 2, 0.0).1, 16.0);
    assert!(closed_loop_hz(&map, 1, 20.5).0.is_nan());
    assert_eq!(flexural_band(&map, 2, 21.0), (14.0, 19.0));
}
