//! The closed-loop stability map (`amb_studies::stability`) checked against two independent
//! references: ROSS's damped Campbell diagram of the same rotor on linear bearings (values in
//! `tests/data/ross_damped_campbell.json`, computed once by `tools/ross_damped_campbell.py`),
//! and the growth rates of the nonlinear plant with the built-in controller in the time domain.

use std::path::Path;

use amb_core::rotor::ModalModel;
use amb_rig::config::load_rig;
use amb_rig::config::parse_sets;
use amb_rig::scenario::Scenario;
use amb_studies::sim::Simulation;
use amb_studies::stability::{LoopModel, Whirl};

const RIG: &str = "hil/rsm.toml";

fn rig_with(sets: &[&str]) -> amb_rig::config::Rig {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load_rig(Path::new(RIG), &parse_sets(&sets).unwrap()).unwrap()
}

/// The rig's rotor on linear bearings of the assigned stiffness and the damping of the ROSS
/// reference (its file says which); no inner damping (ROSS has none).
fn linear_rig(damping: f64) -> amb_rig::config::Rig {
    let mut sets = vec!["inner_damping.log_decrement=0.0".to_string()];
    for (i, k) in [(0, 6.37e5), (1, 9.43e5)] {
        sets.push(format!("bearing[{i}].type=\"linear\""));
        sets.push(format!("bearing[{i}].stiffness={k:?}"));
        sets.push(format!("bearing[{i}].damping={damping:?}"));
    }
    let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
    rig_with(&sets)
}

/// Against ROSS (full Timoshenko FE model, no modal truncation, same mesh): every lateral
/// mode below 100 Hz (modes 1–5) at 0, 5, …, 30 Hz, forward and backward, matched by whirl
/// direction (ROSS's whirl value; at standstill by frequency alone). Frequency within 2 %, log
/// decrement within 5 % (relative). The map's model is the rig's 8-mode basis with the
/// bearing damping projected on it.
#[test]
fn linear_bearings_match_ross_damped_campbell() {
    let text = std::fs::read_to_string("tests/data/ross_damped_campbell.json").unwrap();
    let data: serde_json::Value = serde_json::from_str(&text).unwrap();
    let damping = data["bearing_damping_n_s_per_m"].as_f64().unwrap();
    let rig = linear_rig(damping);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let lm = LoopModel::new(&rig, &model, None).unwrap();
    assert!(!lm.is_sampled(), "linear bearings: a continuous model");
    let mut worst = (0.0f64, 0.0f64);
    for p in data["points"].as_array().unwrap() {
        let speed = p["speed_hz"].as_f64().unwrap();
        let ross: Vec<(f64, f64, f64)> = p["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                (
                    m["frequency_hz"].as_f64().unwrap(),
                    m["log_decrement"].as_f64().unwrap(),
                    m["whirl"].as_f64().unwrap_or(f64::NAN),
                )
            })
            .collect();
        let ours = lm.at_speed(speed);
        for m in ours.modes.iter().filter(|m| m.mode < 5) {
            let wanted = match m.whirl {
                Whirl::Forward => 0.0,
                Whirl::Backward => 1.0,
            };
            let r = ross
                .iter()
                .filter(|r| speed == 0.0 || r.2 == wanted)
                .min_by(|a, b| {
                    (a.0 - m.frequency_hz)
                        .abs()
                        .total_cmp(&(b.0 - m.frequency_hz).abs())
                })
                .unwrap();
            let df = (m.frequency_hz - r.0).abs() / r.0;
            let dl = (m.log_decrement - r.1).abs() / r.1;
            worst = (worst.0.max(df), worst.1.max(dl));
            assert!(
                df < 0.02 && dl < 0.05,
                "{speed} Hz mode {} {:?}: ours {:.3} Hz Λ {:.4}, ROSS {:.3} Hz Λ {:.4}",
                m.mode + 1,
                m.whirl,
                m.frequency_hz,
                m.log_decrement,
                r.0,
                r.1
            );
        }
        assert_eq!(
            ours.modes.iter().filter(|m| m.mode < 5).count(),
            10,
            "{speed} Hz: every mode forward and backward"
        );
    }
    eprintln!(
        "worst relative difference to ROSS: frequency {:.4}, log decrement {:.4}",
        worst.0, worst.1
    );
}

/// The plant's rig for the time-domain checks: ideal amplifier (the map's small-signal
/// model of the relay), no sensor noise, a fine ADC, no unbalance, so that a free whirl of one
/// mode is all there is.
fn quiet_rig(extra: &[&str]) -> amb_rig::config::Rig {
    let mut sets = vec![
        "amplifier={type=\"ideal\",lag_samples=1,max_current=8.0}",
        "sensor[0].noise=0.0",
        "sensor[1].noise=0.0",
        "sensor[0].resolution=1e-12",
        "sensor[1].resolution=1e-12",
        "current_sensor.noise=0.0",
        "unbalance[0].magnitude=0.0",
    ];
    sets.extend_from_slice(extra);
    rig_with(&sets)
}

/// Growth rate of the free whirl of `mode` started as a circular forward (or backward)
/// whirl of 10 µm at its map frequency: least-squares slope of ln|z_k| (z = C₁ + iC₂ of the
/// mode) from 0.1 s (the controller's filters primed, the small share of the other
/// eigenvectors in the start decayed) over 5/|σ| (a decay or growth by e⁵ at the map's rate
/// σ), at most 3 s.
fn simulated_growth(
    rig: &amb_rig::config::Rig,
    speed_hz: f64,
    mode: usize,
    whirl: Whirl,
) -> (f64, f64) {
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let lm = LoopModel::new(rig, &model, None).unwrap();
    let point = lm.at_speed(speed_hz);
    let eig = point
        .modes
        .iter()
        .find(|m| m.mode == mode && m.whirl == whirl)
        .unwrap();
    let w = 2.0 * std::f64::consts::PI * eig.frequency_hz;
    let dir = match whirl {
        Whirl::Forward => 1.0,
        Whirl::Backward => -1.0,
    };
    let (t0, t1) = (0.1, 0.1 + (5.0 / eig.growth_rate_per_s.abs()).min(3.0));
    let mut sim = Simulation::new(rig, &Scenario::constant("whirl", speed_hz, t1)).unwrap();
    let n = model.modes();
    let (mut c1, c2, v1, mut v2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    c1[mode] = 1e-5;
    v2[mode] = dir * w * 1e-5;
    sim.plant.set_modal_state(&c1, &c2, &v1, &v2);
    let (mut sx, mut sy, mut sxx, mut sxy, mut count) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..sim.total_steps() {
        sim.step().unwrap();
        let t = sim.plant.time_s();
        if t >= t0 {
            let (a, b) = sim.plant.modal_coordinates();
            let y = a[mode].hypot(b[mode]).ln();
            sx += t;
            sy += y;
            sxx += t * t;
            sxy += t * y;
            count += 1.0;
        }
    }
    (
        eig.growth_rate_per_s,
        (count * sxy - sx * sy) / (count * sxx - sx * sx),
    )
}

/// The map's Re s of a mode against the slope of ln|z_k| in the nonlinear plant with the
/// built-in controller (discrete, delayed, non-collocated, the inverse force law, the paper's
/// inner-damping algorithm), within 0.05/s + 5 %:
/// * a controller damping of 1000 N·s/m at 15 Hz, where the map finds the first rigid-body
///   mode's forward whirl unstable (above its critical speed inner damping feeds it more than
///   the controller damps it): growth, not decay, the strongest check of the sign;
/// * the hand-picked 3000 N·s/m of the earlier rig with δ = 0.1 at 22 Hz, the first
///   flexural mode's forward whirl above its critical speed (inner damping feeding it), and at
///   5 Hz below it;
/// * the rig's designed controller, δ = 0.1, 22 Hz, the second flexural mode (4) backward;
/// * a first-order current loop of 300 Hz instead of the ideal amplifier (its phase lag in
///   the map's continuous part), 3000 N·s/m, 22 Hz, mode 3 forward.
#[test]
fn growth_rates_match_the_plant() {
    let cases: [(&[&str], f64, usize, Whirl); 5] = [
        (
            &["controller.linear.damping=1000.0"],
            15.0,
            0,
            Whirl::Forward,
        ),
        (
            &[
                "controller.linear.damping=3000.0",
                "inner_damping.log_decrement=0.1",
            ],
            22.0,
            2,
            Whirl::Forward,
        ),
        (
            &[
                "controller.linear.damping=3000.0",
                "inner_damping.log_decrement=0.1",
            ],
            5.0,
            2,
            Whirl::Forward,
        ),
        (
            &["inner_damping.log_decrement=0.1"],
            22.0,
            3,
            Whirl::Backward,
        ),
        (
            &[
                "controller.linear.damping=3000.0",
                "amplifier={type=\"linear\",bandwidth_hz=300.0,inductance=0.03,\
                 resistance=0.5,supply_voltage=100.0,lag_samples=1,max_current=8.0}",
            ],
            22.0,
            2,
            Whirl::Forward,
        ),
    ];
    for (sets, speed, mode, whirl) in cases {
        let rig = quiet_rig(sets);
        let (map, sim) = simulated_growth(&rig, speed, mode, whirl);
        eprintln!(
            "{sets:?} {speed} Hz mode {} {whirl:?}: map {map:+.4}/s, plant {sim:+.4}/s",
            mode + 1
        );
        assert!(
            (sim - map).abs() < 0.05 + 0.05 * map.abs(),
            "{sets:?} {speed} Hz mode {} {whirl:?}: map {map:+.4}/s, plant {sim:+.4}/s",
            mode + 1
        );
    }
}

/// Inner damping acts as the first-harmonic law says: the change of the first flexural
/// mode's forward growth rate when δ goes from 0 to 0.1 is −(δ/2π)·ω_k²/ω·sign(1 − ν/ω) to
/// first order (the hysteretic loss factor δ/π on m·ω_k² of the basis, ω the closed-loop
/// frequency), within 15 % (the loop's mode is not exactly the basis's): negative
/// (stabilizing) below the critical speed, positive above. Controller damping 3000 N·s/m.
#[test]
fn inner_damping_shifts_growth_by_the_first_harmonic_law() {
    let c = "controller.linear.damping=3000.0";
    let with = quiet_rig(&[c, "inner_damping.log_decrement=0.1"]);
    let without = quiet_rig(&[c, "inner_damping.log_decrement=0.0"]);
    let model = ModalModel::build(&with.rotor, with.modes).unwrap();
    let a = LoopModel::new(&with, &model, None).unwrap();
    let b = LoopModel::new(&without, &model, None).unwrap();
    let wk = 2.0 * std::f64::consts::PI * model.frequency_hz(2);
    for speed in [5.0, 25.0] {
        let find = |lm: &LoopModel| {
            *lm.at_speed(speed)
                .modes
                .iter()
                .find(|m| m.mode == 2 && m.whirl == Whirl::Forward)
                .unwrap()
        };
        let (ma, mb) = (find(&a), find(&b));
        let w = 2.0 * std::f64::consts::PI * mb.frequency_hz;
        let nu = 2.0 * std::f64::consts::PI * speed;
        let expected =
            -(0.1 / (2.0 * std::f64::consts::PI)) * wk * wk / w * (1.0 - nu / w).signum();
        let got = ma.growth_rate_per_s - mb.growth_rate_per_s;
        eprintln!("{speed} Hz: shift {got:+.4}/s, first-harmonic {expected:+.4}/s");
        assert!(
            (got - expected).abs() < 0.15 * expected.abs(),
            "{speed} Hz: shift {got:+.4}/s, first-harmonic {expected:+.4}/s"
        );
    }
}

/// `amb-hil stability` through the binary: `--json` holds every mode forward and backward at
/// every speed and agrees with the library; a bad `--speeds` is one line on stderr, exit 2
/// or 1, no panic; `--plot` writes both charts.
#[test]
fn stability_command_prints_the_map() {
    let bin = env!("CARGO_BIN_EXE_amb-hil");
    let dir = std::env::temp_dir().join(format!("amb-hil-stability-{}", std::process::id()));
    let out = std::process::Command::new(bin)
        .args([
            "stability",
            "--rig",
            RIG,
            "--speeds",
            "0:20:10",
            "--json",
            "--plot",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points = json["points"].as_array().unwrap();
    assert_eq!(points.len(), 3);
    let rig = rig_with(&[]);
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let lm = LoopModel::new(&rig, &model, None).unwrap();
    for p in points {
        let speed = p["speed_hz"].as_f64().unwrap();
        let modes = p["modes"].as_array().unwrap();
        assert_eq!(modes.len(), 2 * model.modes(), "{speed} Hz");
        let ours = lm.at_speed(speed);
        for (a, b) in modes.iter().zip(&ours.modes) {
            // serde_json's parser may be one ulp off.
            let f = a["frequency_hz"].as_f64().unwrap();
            assert!(
                (f - b.frequency_hz).abs() < 1e-12 * f,
                "{f} {}",
                b.frequency_hz
            );
        }
    }
    for stem in ["stability_frequency", "stability_log_decrement"] {
        assert!(dir.join(format!("{stem}.png")).exists(), "{stem}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let bad = std::process::Command::new(bin)
        .args(["stability", "--rig", RIG, "--speeds", "0:20"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--speeds"), "{err}");
}

/// The rig's controller damping is what `amb-hil design` derives from the target its file
/// states (ζ ≥ 0.2 for every rigid-body mode at 0 … 25 Hz): the file's value within the
/// bisection's 0.1 % (and its rounding to 1 N·s/m), and at that damping the least rigid-body
/// ζ is the target within 0.002.
#[test]
fn rig_damping_is_the_design_result() {
    let rig = rig_with(&[]);
    let speeds = amb_studies::stability::parse_speeds("0:25:1").unwrap();
    let d = amb_studies::stability::design::design(&rig, 0.2, &speeds).unwrap();
    let c = match rig.controller.as_ref().unwrap().law {
        amb_core::control::Law::Linear {
            damping_n_s_per_m, ..
        } => damping_n_s_per_m,
        amb_core::control::Law::Pid { .. } => panic!("pid"),
    };
    eprintln!("design {} N·s/m, rig {c} N·s/m", d.damping_n_s_per_m);
    assert!(
        (d.damping_n_s_per_m - c).abs() <= 1e-3 * c + 1.0,
        "{d:?} vs {c}"
    );
    assert!((d.rigid_min_zeta - 0.2).abs() < 2e-3, "{d:?}");
    assert!(d.min_zeta > 0.0, "every mode damped: {d:?}");
}

/// ICD §7's worked controller (the C client's PD: k_t = 1.5 MN/m, c = 10 703 N·s/m, the
/// built-in law in that form) has the damping the document states, from this map: rigid-body
/// modes at ζ 0.100 and 0.138, the highest flexural mode at ζ 0.0086, every mode stable at
/// standstill.
#[test]
fn the_icds_worked_controller_has_the_damping_it_states() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sets = parse_sets(&["controller.linear.stiffness=1.5e6".to_string()]).unwrap();
    let rig = load_rig(&root.join("hil/rsm.toml"), &sets).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let lm = LoopModel::new(&rig, &model, None).unwrap();
    let p = lm.at_speed(0.0);
    let mut zetas: Vec<(usize, f64, f64)> = p
        .modes
        .iter()
        .map(|m| (m.mode, m.frequency_hz, m.damping_ratio))
        .collect();
    zetas.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    zetas.dedup_by_key(|z| z.0);
    assert!(zetas.iter().all(|z| z.2 > 0.0), "{zetas:?}");
    let icd = std::fs::read_to_string(root.join("docs/interface.md")).unwrap();
    for (i, z) in [(0, zetas[0].2), (1, zetas[1].2)] {
        let text = format!("{:.2} Hz, ζ {:.3}", zetas[i].1, z);
        assert!(icd.contains(&text), "ICD §7 lacks `{text}`");
    }
    let last = zetas.last().unwrap();
    let text = format!("{:.4} ({:.1} Hz)", last.2, last.1);
    assert!(icd.contains(&text), "ICD §7 lacks `{text}`: {zetas:?}");
}
