//! `amb-hil commission drop` over the in-process loopback, lock-step, against the built-in
//! controller of hil/rsm.toml: at speed, `amplifier.dead` on every axis (or `coil.open` on
//! every coil) and `drive.trip`; the rotor falls onto its catchers and coasts down under
//! their friction (src/commission/drop.rs; the physics in crates/amb-core/src/plant/faults.rs,
//! "Drive trip").
//!
//! * The rig turned horizontal (`--set rotor.orientation="horizontal"`), dropped at t = 0 from
//!   centred levitation at 2 Hz: the rotor falls 0.25 mm onto both catchers, and the impact
//!   exceeds each catcher's static share of the weight (lever rule about the centre of mass
//!   of the rig's segments and disk); it comes to rest on them and stops. Energy: ½·J_p·Ω²
//!   at the drop, all of it dissipated by the friction at the stop — the plant's counter within
//!   0.1 %, ∫−ΣT·Ω dt from the telemetry within 5 % (drop.rs's tolerances). Coast-down: the
//!   journals slide, so the deceleration is that of saturated Coulomb friction on the resting
//!   shares, μ·Σ R_k·W_k/(J_p·√(1 + μ²)) (the friction climbs each journal up its catcher
//!   until F_n and μ·F_n together carry W_k), within 2 % (the first bounces load the
//!   catchers unevenly), and the time to stop is (1 − 0.01)·Ω₀ over it.
//! * The rig as it ships (vertical, no radial load), dropped at 25 Hz — the top of the case
//!   study's run-up — with `coil.open`: the rotor, free, drifts onto the catchers (contacts
//!   at both) and rubs; the spin barely slows in 1 s, and the deceleration is what the
//!   telemetry's torques give (Newton's law for the spin, 1 %), never more than the contacts
//!   allow (Σμ·R·F̄_n/J_p); the energy balance closes.

mod common;

use std::path::{Path, PathBuf};

use amb_core::rotor::ModalModel;
use amb_rig::config::{load_rig, Override, Rig};
use amb_studies::commission::drop::{self, BearingKill, DropPlan, STOP_FRACTION};
use amb_studies::commission::whirl::OrbitWhirl;

fn rig(overrides: &[Override]) -> Rig {
    load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        overrides,
    )
    .unwrap()
}

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("amb-hil-drop-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Each catcher's static share of the weight, N: the rotor as a beam on two supports (the
/// catchers, statically determinate: the lever rule about the centre of mass of the rig's
/// segments and disks, whatever the bending).
fn weight_shares(rig: &Rig, g: f64) -> [f64; 2] {
    let mut z0 = 0.0;
    let (mut m, mut mz) = (0.0, 0.0);
    for s in &rig.rotor.segments {
        let a =
            std::f64::consts::PI / 4.0 * (s.outer_diameter_m.powi(2) - s.inner_diameter_m.powi(2));
        let ms = s.material.density_kg_per_m3 * a * s.length_m;
        m += ms;
        mz += ms * (z0 + 0.5 * s.length_m);
        z0 += s.length_m;
    }
    for d in &rig.rotor.disks {
        m += d.mass_kg;
        mz += d.mass_kg * d.position_m;
    }
    let zc = mz / m;
    let (za, zb) = (rig.bearings[0].position_m, rig.bearings[1].position_m);
    let w = m * g;
    [w * (zb - zc) / (zb - za), w * (zc - za) / (zb - za)]
}

/// The speed picture marks the drop (one mark at the drop time, on the speed curve) and its
/// y axis ends on labelled ticks: below the top of the plot area the tick label's dark text
/// reaches within 8 px of the top edge (before, the axis ended half a tick step above its
/// last label), and the axis starts at 0 for a coast to rest.
fn speed_chart_marks_the_drop_and_labels_its_top(r: &drop::DropRun) {
    let chart = drop::speed_chart(r);
    assert_eq!(chart.marks.len(), 1);
    let at = chart.marks[0].at;
    let t = &r.trace.base.time_s;
    let i = t.iter().position(|&x| x >= r.outcome.drop_s).unwrap();
    assert_eq!(at, (t[i], r.trace.speed_hz[i]));
    let (lo, hi) = chart.y_range.unwrap();
    assert!(lo.abs() < 1e-6, "axis from {lo}");
    let top = r.trace.speed_hz.iter().copied().fold(0.0, f64::max);
    assert!(hi > top, "axis to {hi}, speed to {top}");
    let img = chart.render(amb_studies::plot::SIZE_PX).unwrap();
    let (xs, ys) = &img.layout.plot;
    let dark = (xs.start - 70..xs.start - 6)
        .flat_map(|x| (ys.start - 8..ys.start + 8).map(move |y| (x, y)))
        .filter(|&(x, y)| {
            let p = img.pixel(x as u32, y as u32);
            p.0 < 100 && p.1 < 100 && p.2 < 100
        })
        .count();
    assert!(
        dark > 10,
        "no tick label at the top of the y axis ({dark} px)"
    );
}

#[test]
fn horizontal_drop_lands_stops_and_dissipates_the_spin_energy() {
    let rig = rig(&[Override::flag("rotor.orientation", "\"horizontal\"").unwrap()]);
    let dir = out("horizontal");
    let plan = DropPlan {
        iface: "loopback".into(),
        lockstep: true,
        speed_hz: 2.0,
        drop_at_s: 0.0,
        fault: BearingKill::AmplifierDead,
        duration_s: 1.0,
        panel: None,
    };
    let r = drop::run(&rig, &plan, &dir).unwrap();
    let files = drop::write(&r, &dir).unwrap();
    let o = &r.outcome;
    eprintln!("{o:#?}");
    assert_eq!(r.summary.watchdog_trips, 0);
    assert!(o.on_catchers_at_end, "{o:?}");
    speed_chart_marks_the_drop_and_labels_its_top(&r);
    // Impact above the static share at each catcher.
    let shares = weight_shares(&rig, 9.81);
    let cfg = rig.plant_config().unwrap();
    for (c, share) in o.contacts.iter().zip(shares) {
        eprintln!(
            "touchdown {}: peak {:.0} N, static share {share:.0} N",
            c.touchdown, c.peak_n
        );
        assert!(c.peak_n > share, "{c:?} vs {share} N");
        assert!(c.contacts.at_end && c.contacts.new_contacts > 0, "{c:?}");
    }
    // Energy.
    let jp = ModalModel::build(&rig.rotor, rig.modes)
        .unwrap()
        .polar_inertia_kg_m2;
    let w0 = std::f64::consts::TAU * plan.speed_hz;
    let e = &o.energy;
    assert!(
        (e.at_drop_j - 0.5 * jp * w0 * w0).abs() < 1e-6 * e.at_drop_j,
        "{e:?}"
    );
    assert!(e.balance_closes, "{e:?}");
    assert!(e.balance_error < drop::BALANCE_TOLERANCE_PLANT);
    assert!(e.balance_error_telemetry < drop::BALANCE_TOLERANCE_TELEMETRY);
    // Coast-down: saturated Coulomb friction on the resting shares.
    let mu = cfg.touchdowns[0].element.friction_coefficient;
    let radii: Vec<f64> = cfg
        .touchdowns
        .iter()
        .map(|t| t.element.journal_radius_m)
        .collect();
    assert!(cfg
        .touchdowns
        .iter()
        .all(|t| t.element.friction_coefficient == mu));
    let expected =
        mu * (radii[0] * shares[0] + radii[1] * shares[1]) / (jp * (1.0 + mu * mu).sqrt());
    let c = &o.coast;
    eprintln!(
        "J_p = {jp:.4} kg·m², R = {radii:?} m: decel {:.3} rad/s², expected {expected:.3}, \
         from the torques {:.3}, bound {:.3}; stop {:?} s",
        c.deceleration_rad_s2,
        c.deceleration_from_torque_rad_s2,
        c.deceleration_bound_rad_s2,
        c.time_to_stop_s
    );
    assert!((c.deceleration_rad_s2 - expected).abs() < 0.02 * expected);
    let stop = c.time_to_stop_s.expect("the spin stops within the run");
    let t_expected = (1.0 - STOP_FRACTION) * w0 / expected;
    assert!(
        (stop - t_expected).abs() < 0.02 * t_expected,
        "{stop} vs {t_expected} s"
    );
    assert!(c.speed_at_end_hz >= 0.0 && c.speed_at_end_hz < STOP_FRACTION * plan.speed_hz);
    // Whirl: two windows per sensor, the flag their summary.
    assert_eq!(o.whirl.len(), 2 * rig.sensors.len());
    assert_eq!(
        o.backward_whirl,
        o.whirl.iter().any(|w| w.direction == OrbitWhirl::Backward)
    );
    // Files.
    for f in [
        "report.md",
        "drop.json",
        "drop.csv",
        "telemetry.csv",
        "drop-speed.png",
        "drop-contact.png",
        "drop-orbit.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
        assert!(files.contains(&dir.join(f)), "{f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("drop.json")).unwrap()).unwrap();
    assert_eq!(j["fault"], "amplifier.dead");
    assert_eq!(j["outcome"]["energy"]["balance_closes"], true);
    assert_eq!(
        j["outcome"]["coast"]["time_to_stop_s"].as_f64(),
        c.time_to_stop_s
    );
    let csv = std::fs::read_to_string(dir.join("drop.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    for (row, c) in rows.iter().zip(&o.contacts) {
        assert!((row[1] - c.peak_n).abs() < 1e-5 * c.peak_n);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn vertical_drop_at_speed_rubs_and_slows_as_its_friction_torques_say() {
    let rig = rig(&[]);
    let dir = out("vertical");
    let plan = DropPlan {
        iface: "loopback".into(),
        lockstep: true,
        speed_hz: 25.0,
        drop_at_s: 0.2,
        fault: BearingKill::CoilOpen,
        duration_s: 1.0,
        panel: None,
    };
    let r = drop::run(&rig, &plan, &dir).unwrap();
    drop::write(&r, &dir).unwrap();
    let o = &r.outcome;
    eprintln!("{o:#?}");
    assert_eq!(r.summary.watchdog_trips, 0);
    // The summary's contact onsets are the telemetry's (one row per step): per catcher, the
    // rows whose normal force turns positive, summed.
    let (names, cols) = amb_emu::telemetry::read_columns(&r.telemetry).unwrap();
    let mut onsets = 0u64;
    for (k, name) in names.iter().enumerate() {
        if name.starts_with("touchdown") && name.ends_with("_normal") {
            let f = &cols[k];
            onsets += (1..f.len())
                .filter(|&i| f[i] > 0.0 && f[i - 1] <= 0.0)
                .count() as u64;
        }
    }
    assert!(onsets >= 2, "both catchers touch: {onsets}");
    assert_eq!(r.summary.touchdown_contacts, onsets);
    for c in &o.contacts {
        assert!(c.contacts.new_contacts > 0 && c.peak_n > 0.0, "{c:?}");
    }
    assert!(o.energy.balance_closes, "{:?}", o.energy);
    assert!(o.energy.loss_j > 0.0);
    let c = &o.coast;
    assert_eq!(c.time_to_stop_s, None);
    assert!(c.speed_at_end_hz < plan.speed_hz && c.speed_at_end_hz > 0.9 * plan.speed_hz);
    assert!(
        (c.deceleration_rad_s2 - c.deceleration_from_torque_rad_s2).abs()
            < 0.01 * c.deceleration_rad_s2,
        "{c:?}"
    );
    assert!(
        c.deceleration_rad_s2 <= c.deceleration_bound_rad_s2 * (1.0 + 1e-9),
        "{c:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The first time at or after `from_s` at which catcher `k` carries a load, s.
fn first_contact_s(r: &drop::DropRun, k: usize, from_s: f64) -> Option<f64> {
    let t = &r.trace.base.time_s;
    (0..t.len())
        .find(|&i| t[i] >= from_s && r.trace.normal_n[k][i] > 0.0)
        .map(|i| t[i])
}

/// Each sensor's whirl after the drop, from its last window: "lower: forward, 13.0
/// revolutions in 4.9 s".
fn whirl_words(o: &drop::DropOutcome) -> String {
    let mut last: Vec<&drop::WhirlWindow> = Vec::new();
    for w in &o.whirl {
        match last.iter_mut().find(|l| l.sensor == w.sensor) {
            Some(l) => *l = w,
            None => last.push(w),
        }
    }
    last.iter()
        .map(|w| {
            format!(
                "{}: {}, {:.1} revolutions in {:.1} s",
                w.sensor,
                match w.direction {
                    OrbitWhirl::Forward => "forward",
                    OrbitWhirl::Backward => "backward",
                    OrbitWhirl::None => "no whirl",
                },
                w.revolutions,
                w.to_s - w.from_s
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// README "Commissioning rehearsal", the drops: the figures of both runs it quotes, from
/// this build (`hil/readme-figures` writes them; here they are checked). Lock-step over the
/// loopback repeats bit for bit, so a figure that moves is a change of the model.
#[test]
fn the_readme_quotes_the_drop_figures() {
    let plan = |speed_hz, drop_at_s, duration_s| DropPlan {
        iface: "loopback".into(),
        lockstep: true,
        speed_hz,
        drop_at_s,
        fault: BearingKill::AmplifierDead,
        duration_s,
        panel: None,
    };
    let words = |o: &drop::DropOutcome| {
        let e = &o.energy;
        let c = &o.coast;
        let stop = match c.time_to_stop_s {
            Some(t) => format!("it **stops {t:.1} s** after the drop"),
            None => "it **does not stop** within the run".to_string(),
        };
        (
            format!(
                "{} into friction (balance {:.0e} with the plant's counter, {:.0e} from the \
                 telemetry)",
                if e.dissipated_j >= 1e3 {
                    format!("{:.1} kJ", e.dissipated_j / 1e3)
                } else {
                    format!("{:.0} J", e.dissipated_j)
                },
                e.balance_error,
                e.balance_error_telemetry
            ),
            stop,
            format!(
                "{:.2} → {:.2} Hz, {:.3} rad/s² ({:.2} Hz/s)",
                c.speed_at_drop_hz,
                c.speed_at_end_hz,
                c.deceleration_rad_s2,
                c.deceleration_rad_s2 / std::f64::consts::TAU
            ),
        )
    };
    // As it ships (vertical).
    let vrig = rig(&[]);
    let vplan = plan(25.0, 0.5, 5.0);
    let dir = out("readme-vertical");
    let v = drop::run(&vrig, &vplan, &dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let vo = &v.outcome;
    let (vc0, vc1) = (&vo.contacts[0], &vo.contacts[1]);
    let (ve, vstop, vspeed) = words(vo);
    let first = first_contact_s(&v, 0, vplan.drop_at_s).map_or(f64::NAN, |t| t - vplan.drop_at_s);
    let vertical = format!(
        "* **as it ships (vertical)**, drop at {:.1} s, {:.0} s after it: first contact {:.2} s \
         after the drop; peaks {:.0} N at the lower catcher, {:.0} N at the upper one; RMS {:.0} \
         N and {:.0} N; {} and {} contact onsets; whirl — {}; {}: {}; {}.\n",
        vplan.drop_at_s,
        vplan.duration_s,
        first,
        vc0.peak_n,
        vc1.peak_n,
        vc0.rms_n,
        vc1.rms_n,
        vc0.contacts.new_contacts,
        vc1.contacts.new_contacts,
        whirl_words(vo),
        ve,
        vspeed,
        vstop
    );
    // Turned horizontal, dropped from centred levitation.
    let hrig = rig(&[Override::flag("rotor.orientation", "\"horizontal\"").unwrap()]);
    let hplan = plan(25.0, 0.0, 11.0);
    let dir = out("readme-horizontal");
    let h = drop::run(&hrig, &hplan, &dir).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let ho = &h.outcome;
    let (hc0, hc1) = (&ho.contacts[0], &ho.contacts[1]);
    let shares = weight_shares(&hrig, 9.81);
    let cfg = hrig.plant_config().unwrap();
    let jp = ModalModel::build(&hrig.rotor, hrig.modes)
        .unwrap()
        .polar_inertia_kg_m2;
    let mu = cfg.touchdowns[0].element.friction_coefficient;
    let radii: Vec<f64> = cfg
        .touchdowns
        .iter()
        .map(|t| t.element.journal_radius_m)
        .collect();
    let coulomb =
        mu * (radii[0] * shares[0] + radii[1] * shares[1]) / (jp * (1.0 + mu * mu).sqrt());
    let (he, hstop, hspeed) = words(ho);
    let hits = first_contact_s(&h, 0, 0.0)
        .zip(first_contact_s(&h, 1, 0.0))
        .map_or(f64::NAN, |(a, b)| a.max(b));
    let horizontal = format!(
        "* **turned horizontal**, dropped at t = 0 from centred levitation, {:.0} s: both \
         catchers carry load {:.1} ms later; peaks **{:.1} kN** (lower) and **{:.1} kN** \
         (upper) — {:.1}× and {:.1}× their static shares of the weight, {:.0} N and {:.0} N; RMS \
         after the drop {:.0} N and {:.0} N; whirl — {}; {:.1} kJ at the drop, {}: {}, the \
         saturated Coulomb friction on the resting shares μ·ΣR_k·W_k/(J_p·√(1 + μ²)) = \
         {:.2} rad/s²; {}.\n",
        hplan.duration_s,
        hits * 1e3,
        hc0.peak_n / 1e3,
        hc1.peak_n / 1e3,
        hc0.peak_n / shares[0],
        hc1.peak_n / shares[1],
        shares[0],
        shares[1],
        hc0.rms_n,
        hc1.rms_n,
        whirl_words(ho),
        ho.energy.at_drop_j / 1e3,
        he,
        hspeed,
        coulomb,
        hstop
    );
    common::readme::check_or_bless("drop-figures", &format!("{vertical}{horizontal}"));
}
