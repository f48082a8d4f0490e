//! `amb-hil commission lift-off` and `land` over the in-process loopback, lock-step, against
//! the built-in controller of hil/rsm.toml (vertical rotor; relay amplifier as in the rig).
//!
//! The figures are checked against the telemetry file itself, recomputed here from the
//! definitions (src/commission/transient.rs), and against what the physics requires:
//! * lift-off of the vertical rotor: at rest it stands centred (no radial load, the coils'
//!   only equilibrium), so nothing touches at the start and the lift-off ends levitated, no
//!   new contact;
//! * landing: the control goes to zero with the bias held, the magnets' negative stiffness
//!   pulls the rotor onto both catchers (contacts > 0 at each), and with the bias ramped to
//!   zero it rests there: every touchdown bit set at the end, the rotor still, and each
//!   sensor at r between the catcher clearance scaled to the sensor plane for a pure tilt
//!   and for a pure translation (see `landing_rests_on_the_catchers`).

mod common;

use std::path::{Path, PathBuf};

use amb_rig::config::load_rig;
use amb_studies::commission::transient::{
    self, read_trace, Manoeuvre, TransientPlan, SETTLING_BAND_FRACTION,
};

fn rig() -> amb_rig::config::Rig {
    load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        &[],
    )
    .unwrap()
}

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-commission-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Settling recomputed from the telemetry: the time after `start` of the row following the
/// last row at which some sensor is farther than the band from `target(sensor)`.
fn settling_from_csv(
    tr: &transient::Trace,
    start_s: f64,
    band_m: f64,
    target: &dyn Fn(usize) -> (f64, f64),
) -> Option<f64> {
    let n = tr.time_s.len();
    let out_at = |i: usize| {
        (0..tr.sensors.len()).any(|s| {
            let (tx, ty) = target(s);
            (tr.xy_m[s][0][i] - tx).hypot(tr.xy_m[s][1][i] - ty) > band_m
        })
    };
    if out_at(n - 1) {
        return None;
    }
    let first = tr.time_s.iter().position(|&t| t >= start_s).unwrap();
    Some(match (first..n).rev().find(|&i| out_at(i)) {
        None => 0.0,
        Some(i) => tr.time_s[i + 1] - start_s,
    })
}

/// Lift-off (bias ramp `lift_off_ramp_s`, then 1 s): levitated at the end (settled, zone A)
/// without a trip or a contact; the settling time is the one the telemetry gives (to the row:
/// 1/rate); every sensor's peak is the largest r of the telemetry after the start.
#[test]
fn lift_off_levitates_and_the_figures_are_the_telemetry_s() {
    let rig = rig();
    let dir = out("lift-off");
    let plan = TransientPlan {
        iface: "loopback".into(),
        lockstep: true,
        manoeuvre: Manoeuvre::LiftOff,
        land_at_s: 0.0,
        duration_s: transient::default_duration_s(&rig, Manoeuvre::LiftOff),
        panel: None,
    };
    let r = transient::run(&rig, &plan, &dir).unwrap();
    let files = transient::write(&r, &dir).unwrap();
    let o = &r.outcome;
    eprintln!("{o:#?}");
    assert!(o.succeeded, "{o:?}");
    assert_eq!(r.summary.watchdog_trips, 0);
    assert!(o
        .contacts
        .iter()
        .all(|c| c.new_contacts == 0 && !c.at_start));
    let tr = read_trace(&dir.join("telemetry.csv")).unwrap();
    assert_eq!(tr.time_s.len() as u64, r.summary.steps);
    let c = o.clearance_m;
    let n = tr.time_s.len();
    let end = |s: usize| (tr.xy_m[s][0][n - 1], tr.xy_m[s][1][n - 1]);
    let expect = settling_from_csv(&tr, 0.0, SETTLING_BAND_FRACTION * c, &end);
    assert!(expect.is_some());
    assert_eq!(o.settling_s, expect);
    for (s, p) in o.sensors.iter().enumerate() {
        let peak = (0..tr.time_s.len())
            .map(|i| tr.xy_m[s][0][i].hypot(tr.xy_m[s][1][i]))
            .fold(0.0, f64::max);
        assert_eq!(p.peak_m, peak);
    }
    for f in &files {
        assert!(f.exists(), "{}", f.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Landing at 0.5 s: contacts at both catchers, landed, the rotor still at the end (settled:
/// within the band of its end position), no trip. The bearings (and catchers) sit at
/// z_l = 0.365 m and z_u = 4.6 m, the sensors at 0.25 m and 4.75 m: a rigid rotor at r = C on
/// both catchers is at r = C at the sensors if translated, and at most
/// C·|z_s − z_m| / |z_b − z_m| if tilted about the midpoint z_m (both catchers touching on
/// opposite sides): 1.054 C lower, 1.071 C upper. Each sensor's end r lies in
/// [0.97 C, 1.01 × the tilted bound] (the coils off at the end, a vertical rotor has no radial
/// load: it may lie a little off its catchers; 1 % for the shaft's bending).
#[test]
fn landing_rests_on_the_catchers() {
    let rig = rig();
    let dir = out("land");
    let plan = TransientPlan {
        iface: "loopback".into(),
        lockstep: true,
        manoeuvre: Manoeuvre::Land,
        land_at_s: 0.5,
        duration_s: transient::default_duration_s(&rig, Manoeuvre::Land),
        panel: None,
    };
    let r = transient::run(&rig, &plan, &dir).unwrap();
    transient::write(&r, &dir).unwrap();
    let o = &r.outcome;
    eprintln!("{o:#?}");
    assert!(o.succeeded, "{o:?}");
    assert_eq!(r.summary.watchdog_trips, 0);
    for c in &o.contacts {
        assert!(c.new_contacts > 0 && !c.at_start, "{c:?}");
    }
    let tr = read_trace(&dir.join("telemetry.csv")).unwrap();
    let n = tr.time_s.len();
    let end = |s: usize| (tr.xy_m[s][0][n - 1], tr.xy_m[s][1][n - 1]);
    let expect = settling_from_csv(&tr, 0.5, SETTLING_BAND_FRACTION * o.clearance_m, &end);
    assert_eq!(o.settling_s, expect);
    assert!(o.settling_s.is_some());
    let c = o.clearance_m;
    let zm = 0.5 * (0.365 + 4.6);
    let tilt = [(zm - 0.25) / (zm - 0.365), (4.75 - zm) / (4.6 - zm)];
    for (s, t) in o.sensors.iter().zip(tilt) {
        assert!(
            s.end_m >= 0.97 * c && s.end_m <= 1.01 * t * c,
            "{}: {:.2} µm vs C {:.1} µm",
            s.sensor,
            s.end_m * 1e6,
            c * 1e6
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same rig turned horizontal (`--set rotor.orientation="horizontal"`): at rest the rotor
/// lies on both catchers under gravity (both in contact at the start). The rig's built-in
/// controller is a PD law without an integrator or a gravity feed-forward, tuned for the
/// vertical rotor: it does not lift the horizontal one off within the run (observed; the
/// static sag of a PD law is W/k). The command must say so — not levitated, no peak window —
/// rather than report the standstill position as a lift-off.
#[test]
fn horizontal_lift_off_is_reported_as_not_levitated() {
    let o = amb_rig::config::Override::flag("rotor.orientation", "\"horizontal\"").unwrap();
    let rig = load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        &[o],
    )
    .unwrap();
    let dir = out("lift-off-h");
    let plan = TransientPlan {
        iface: "loopback".into(),
        lockstep: true,
        manoeuvre: Manoeuvre::LiftOff,
        land_at_s: 0.0,
        duration_s: transient::default_duration_s(&rig, Manoeuvre::LiftOff),
        panel: None,
    };
    let r = transient::run(&rig, &plan, &dir).unwrap();
    let o = &r.outcome;
    assert!(o.contacts.iter().all(|c| c.at_start && c.at_end), "{o:?}");
    assert_eq!(o.window_start_s, None);
    assert!(!o.succeeded);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The README's lift-off and landing figures (between its `transient-figures` markers) are
/// these runs' — lock-step over the loopback repeats bit for bit; `AMB_HIL_BLESS=1`
/// (`hil/readme-figures`) writes them anew.
#[test]
fn the_readme_quotes_these_transients() {
    let rig = rig();
    let run = |manoeuvre, land_at_s| {
        let plan = TransientPlan {
            iface: "loopback".into(),
            lockstep: true,
            manoeuvre,
            land_at_s,
            duration_s: transient::default_duration_s(&rig, manoeuvre),
            panel: None,
        };
        let dir = out(&format!("readme-{land_at_s}"));
        let o = transient::run(&rig, &plan, &dir).unwrap().outcome;
        let _ = std::fs::remove_dir_all(&dir);
        o
    };
    let (lift, land) = (run(Manoeuvre::LiftOff, 0.0), run(Manoeuvre::Land, 0.5));
    let peak = |o: &transient::Outcome| {
        o.sensors
            .iter()
            .max_by(|a, b| a.peak_m.total_cmp(&b.peak_m))
            .unwrap()
            .clone()
    };
    let ms = |s: Option<f64>| s.map_or("never".to_string(), |s| format!("{s:.2} s"));
    let (lp, dp) = (peak(&lift), peak(&land));
    let onsets: Vec<String> = land
        .contacts
        .iter()
        .map(|c| c.new_contacts.to_string())
        .collect();
    let want = format!(
        "it lifts the vertical rotor with {} new contact onsets, a peak of {:.1} µm at the {} \
         sensor ({:.2}·C_min, ISO 14839-2 zone {}), settled {} after the start; landing at \
         0.5 s, the biased magnets slam it into both catchers (peak {:.2}·C_min at the {} \
         sensor, {:.0} µm beyond where it comes to rest; {} contact onsets at the {} \
         catchers; in contact in the last row: {} of {}) and it settles {} after the \
         command.\n",
        lift.contacts.iter().map(|c| c.new_contacts).sum::<u64>(),
        lp.peak_m * 1e6,
        lp.sensor,
        lp.fraction_of_clearance,
        lp.zone.letter(),
        ms(lift.settling_s),
        dp.fraction_of_clearance,
        dp.sensor,
        (dp.peak_m - dp.end_m) * 1e6,
        onsets.join(" and "),
        land.sensors
            .iter()
            .map(|s| s.sensor.as_str())
            .collect::<Vec<_>>()
            .join(" and "),
        land.contacts.iter().filter(|c| c.at_end).count(),
        land.contacts.len(),
        ms(land.settling_s),
    );
    common::readme::check_or_bless("transient-figures", &want);
}
