//! The paper's section IV findings on the RSM rig (`hil/rsm.toml`: relay amplifiers with a
//! 0.1 A current-error dead zone, linear control law, unbalance 1e-3 kg·m), from short
//! constant-speed runs (8 s simulated; the first 2 s — the response to the unbalance switched
//! on at full speed — are dropped). Each test states the paper's claim, the criterion, and
//! whether the honest model shows it; where it does not, the test pins what the model does
//! show (so a model change that brings the paper's behaviour in makes it fail and the report
//! gets revisited). `amb-hil case-study` makes the same points from the 250 s run-ups.
//!
//! Measures (upper sensor, radius r = √(x² + y²) over t ≥ 2 s):
//! * r_max = max r, r_rms = √(mean r²);
//! * spectra: Hann, amplitude-correct, of x over t ∈ [2, 8) s (0.167 Hz bins);
//! * first-flexural peak A_f: the largest line of that spectrum in
//!   [f_bw − 2 Hz, f_fw + 2 Hz] (backward/forward whirl of mode 3 from the Campbell
//!   diagram, ≈ 13.7 … 17.9 Hz) farther than 0.75 Hz from the rotation frequency.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use amb_hil::cli::case_study::{distinct_peak, first_flexural, flexural_band, Traces, EXCLUDE_HZ};
use amb_hil::cli::simulate::{parse_sets, run_scenario};
use amb_hil::config::load_rig;
use amb_hil::rotor::ModalModel;
use amb_hil::sim::{analysis, Scenario};

const SECONDS: f64 = 8.0;
const SETTLE: f64 = 2.0;

fn rig() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

/// One constant-speed run, upper sensor (memoised across the tests of this binary).
fn run(speed_hz: f64, sets: &[&str]) -> Arc<Traces> {
    run_at(speed_hz, sets, "upper")
}

/// One constant-speed run, traces of `sensor`.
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

fn model() -> &'static (ModalModel, usize) {
    static M: OnceLock<(ModalModel, usize)> = OnceLock::new();
    M.get_or_init(|| {
        let rig = load_rig(&rig(), &[]).unwrap();
        let m = ModalModel::build(&rig.rotor, rig.modes).unwrap();
        let (k, _) = first_flexural(&m).unwrap();
        (m, k)
    })
}

/// (spectrum of x over the settled part, its speed).
fn spectrum(t: &Traces) -> Vec<(f64, f64)> {
    let r = analysis::time_window(&t.t, SETTLE, SECONDS + 1.0);
    analysis::spectrum(&t.x[r], t.rate_hz)
}

/// A_f of a run and the frequency of that line, and whether it is a distinct line: a local
/// maximum of the spectrum, not the edge of the band (where the skirt of the rigid-body lines
/// at 7–9 Hz would be picked up).
fn flexural_peak(t: &Traces, speed_hz: f64) -> (f64, f64, bool) {
    let (m, k) = model();
    let band = flexural_band(m, *k, speed_hz);
    let sp = spectrum(t);
    let (f, a) = sp
        .iter()
        .filter(|(f, _)| *f >= band.0 && *f <= band.1 && (f - speed_hz).abs() > EXCLUDE_HZ)
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    (f, a, distinct_peak(&sp, band, speed_hz).is_some())
}

fn floor(sp: &[(f64, f64)]) -> f64 {
    let mut v: Vec<f64> = sp
        .iter()
        .filter(|p| p.0 >= 1.0 && p.0 <= 50.0)
        .map(|p| p.1)
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn delta(d: f64) -> String {
    format!("inner_damping.log_decrement={d}")
}

/// (a) Paper: below 15 Hz the displacement is almost constant and set by the amplifier dead
/// zone. Model, at 5 Hz: the relay amplifier does raise the largest radius over an ideal
/// amplifier (r_max(relay 0.1 A) > 1.4 · r_max(ideal)) — the switching ripple rides on the
/// unbalance response — but the width of the dead zone does not set it: 0.05 A and 0.2 A give
/// r_max within ±30 % of the rig's 0.1 A and r_rms within ±10 % (the rms is the unbalance
/// response, the same with an ideal amplifier within 15 %). NOT the paper's statement: the
/// dead-zone width is not what sets the level. At 10 Hz the level is already the flank of the
/// rigid-body resonances (7.5 / 8.2 Hz), r_max(10 Hz) > 2 · r_max(5 Hz): not constant.
#[test]
fn a_subcritical_level_and_the_dead_zone() {
    let ideal = run(5.0, &["amplifier.type=\"ideal\""]).radius_after(SETTLE);
    let narrow = run(5.0, &["amplifier.dead_zone=0.05"]).radius_after(SETTLE);
    let rig_ = run(5.0, &[]).radius_after(SETTLE);
    let wide = run(5.0, &["amplifier.dead_zone=0.2"]).radius_after(SETTLE);
    let ten = run(10.0, &[]).radius_after(SETTLE);
    let um = |p: (f64, f64)| format!("{:.2}/{:.2} µm", p.0 * 1e6, p.1 * 1e6);
    eprintln!(
        "5 Hz max/rms: ideal {}, dz 0.05 {}, dz 0.1 {}, dz 0.2 {}; 10 Hz dz 0.1 {}",
        um(ideal),
        um(narrow),
        um(rig_),
        um(wide),
        um(ten)
    );
    assert!(
        rig_.0 > 1.4 * ideal.0,
        "relay ripple: {rig_:?} vs {ideal:?}"
    );
    assert!((rig_.1 / ideal.1 - 1.0).abs() < 0.15);
    for other in [narrow, wide] {
        assert!(
            (other.0 / rig_.0 - 1.0).abs() < 0.3,
            "{other:?} vs {rig_:?}"
        );
        assert!(
            (other.1 / rig_.1 - 1.0).abs() < 0.1,
            "{other:?} vs {rig_:?}"
        );
    }
    assert!(ten.0 > 2.0 * rig_.0, "{ten:?} vs {rig_:?}");
}

/// (b) Paper: in resonance and above, the displacement grows with inner damping.
/// Criterion: r_rms(δ = 0.10) > 1.05 · r_rms(δ = 0.05) at 16 Hz and at 25 Hz.
#[test]
fn b_supercritical_displacement_grows_with_inner_damping() {
    for f in [16.0, 25.0] {
        let a = run(f, &[&delta(0.05)]).radius_after(SETTLE);
        let b = run(f, &[&delta(0.1)]).radius_after(SETTLE);
        eprintln!(
            "{f} Hz: δ 0.05 {:.2}/{:.2} µm, δ 0.10 {:.2}/{:.2} µm",
            a.0 * 1e6,
            a.1 * 1e6,
            b.0 * 1e6,
            b.1 * 1e6
        );
        assert!(b.1 > 1.05 * a.1, "{f} Hz: {b:?} vs {a:?}");
    }
}

/// (c) Paper: the spectrum at 23 Hz shows the rotation frequency and the first flexural
/// eigenfrequency. Criterion for a sensor: the line at 23 Hz (±0.2 Hz) is above 3 × the median
/// amplitude over 1 … 50 Hz, and A_f is a distinct line (local maximum inside the band) above
/// 3 × that median (it sits at 16.7 Hz, ~0.9 Hz above the 15.8 Hz of the assigned-stiffness
/// basis: the closed loop shifts it). Model: holds at the LOWER sensor; at the UPPER sensor (the paper's section,
/// 0.15 m from AMB B, which sits near a node of mode 3) the rotation line is there but no
/// distinct first-flexural line is (the largest line in the band is at its lower edge, the
/// skirt of the rigid-body lines) — pinned as such.
#[test]
fn c_spectrum_at_23hz() {
    let f_flex = model().0.frequency_hz(model().1);
    for sensor in ["upper", "lower"] {
        let t = run_at(23.0, &[], sensor);
        let sp = spectrum(&t);
        let rot = analysis::peak_in(&sp, 22.8, 23.2).unwrap();
        let (ff, fa, distinct) = flexural_peak(&t, 23.0);
        let floor = floor(&sp);
        eprintln!(
            "23 Hz {sensor}: rotation line {:.3} µm at {:.2} Hz, flexural band max {:.3} µm at \
             {ff:.2} Hz (distinct: {distinct}), median {:.4} µm",
            rot.1 * 1e6,
            rot.0,
            fa * 1e6,
            floor * 1e6
        );
        assert!(rot.1 > 3.0 * floor, "{sensor}");
        let shows = distinct && fa > 3.0 * floor;
        if shows {
            assert!((ff - f_flex).abs() < 2.0, "{ff} Hz");
        }
        assert_eq!(
            shows,
            sensor == "lower",
            "{sensor}: {ff} Hz {fa} m {distinct}"
        );
    }
}

/// (d) Paper: the first-flexural peak grows with rotation frequency and with δ.
/// Criteria, at the lower sensor (where mode 3 is observable, see (c)): with δ,
/// A_f(δ = 0.10) > 1.2 · A_f(δ = 0.05) at 19 and at 25 Hz; with speed,
/// A_f(25 Hz) > 1.2 · A_f(19 Hz). Model: with δ holds at both speeds; with speed holds for
/// δ = 0.05 only — for δ = 0.10 the peak is largest just above the critical speed and
/// A_f(25 Hz) < A_f(19 Hz), pinned as such (paper's statement not reproduced for δ = 0.10).
/// A_f of one 6 s window of a noise-driven line scatters by tens of per cent; the margins
/// found were ×1.25 … ×5 (δ) and ×1.75 / ×0.4 (speed).
#[test]
fn d_first_flexural_peak_vs_speed_and_delta() {
    let mut a = HashMap::new();
    for f in [19.0, 25.0] {
        for d in [0.05, 0.1] {
            let p = flexural_peak(&run_at(f, &[&delta(d)], "lower"), f);
            eprintln!(
                "A_f lower at {f} Hz, δ {d}: {:.4} µm at {:.2} Hz (distinct: {})",
                p.1 * 1e6,
                p.0,
                p.2
            );
            a.insert((f as i64, (d * 100.0).round() as i64), p.1);
        }
    }
    for f in [19, 25] {
        assert!(a[&(f, 10)] > 1.2 * a[&(f, 5)], "δ at {f} Hz: {a:?}");
    }
    assert!(a[&(25, 5)] > 1.2 * a[&(19, 5)], "speed, δ 0.05: {a:?}");
    assert!(a[&(25, 10)] < a[&(19, 10)], "speed, δ 0.10: {a:?}");
}
