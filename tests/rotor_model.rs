//! Rotor model against the paper's case study, the ROSS reference results and analytic
//! limits of joints: `hil/rsm.toml`, `tests/data/reference/rsm_reference.json`.

use amb_core::rotor::{campbell, Joint, ModalModel, StationKind};
use amb_rig::config::{Rig, Source};

const PAPER_HZ: [f64; 5] = [7.5, 8.2, 15.8, 39.3, 77.5];

fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string("tests/data/reference/rsm_reference.json").unwrap();
    serde_json::from_str(&text).unwrap()
}

fn rsm() -> (Rig, ModalModel) {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    (rig, model)
}

/// The shipped RSM rig: lowest five frequencies within 3% of the paper's
/// 7.5, 8.2, 15.8, 39.3, 77.5 Hz; modes 1–2 rigid-body, 3–5 flexural as the paper says.
#[test]
fn rsm_rig_meets_paper_frequencies() {
    let (_, model) = rsm();
    for (k, target) in PAPER_HZ.iter().enumerate() {
        let f = model.frequency_hz(k);
        assert!(
            (f - target).abs() / target < 0.03,
            "mode {}: {f} Hz vs {target} Hz",
            k + 1
        );
    }
    use amb_core::rotor::ModeKind::*;
    let kinds: Vec<_> = (0..5).map(|k| model.kind(k)).collect();
    assert_eq!(kinds, [RigidBody, RigidBody, Flexural, Flexural, Flexural]);
    assert!(
        (model.mass_kg - 640.0).abs() / 640.0 < 0.02,
        "{} kg",
        model.mass_kg
    );
}

/// Against ROSS 2.3.0 (Timoshenko, 28 elements) on the same geometry: frequencies within
/// 0.1% (our mesh is finer and our shear coefficient is Cowper's), mode values at the AMBs
/// within 1% of the largest, support strain-energy fractions within 0.01.
#[test]
fn rsm_rig_matches_ross_reference() {
    let (_, model) = rsm();
    let r = reference();
    let f_ref = r["frequencies_hz"]["undamped_planar_eigh"]
        .as_array()
        .unwrap();
    for (k, f) in f_ref.iter().enumerate() {
        let f = f.as_f64().unwrap();
        let ours = model.frequency_hz(k);
        assert!(
            (ours - f).abs() / f < 1e-3,
            "mode {}: {ours} vs ROSS {f}",
            k + 1
        );
    }
    let lower = model.station(StationKind::Bearing, "lower").unwrap();
    let upper = model.station(StationKind::Bearing, "upper").unwrap();
    for m in r["mode_shapes"]["at_bearings"].as_array().unwrap() {
        let k = m["mode"].as_u64().unwrap() as usize - 1;
        let (a, b) = (m["phi_A"].as_f64().unwrap(), m["phi_B"].as_f64().unwrap());
        let scale = a.abs().max(b.abs());
        assert!(
            (lower.shape[k] - a).abs() < 0.01 * scale,
            "mode {} at A",
            k + 1
        );
        assert!(
            (upper.shape[k] - b).abs() < 0.01 * scale,
            "mode {} at B",
            k + 1
        );
    }
    for (k, e) in r["bearing_strain_energy_fraction"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let e = e.as_f64().unwrap();
        assert!(
            (model.support_energy_fraction[k] - e).abs() < 0.01,
            "mode {}",
            k + 1
        );
    }
}

/// Campbell diagram against ROSS at 0/10/20/30 Hz: forward and backward whirl of the lowest
/// five modes within 0.1%; at zero speed both equal the planar frequency (to 1e-9).
#[test]
fn campbell_matches_ross_reference() {
    let (_, model) = rsm();
    let r = reference();
    let c = &r["campbell_undamped"];
    let speeds: Vec<f64> = c["speed_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let ours = campbell(&model, &speeds);
    for (i, point) in ours.iter().enumerate() {
        let wd = c["wd_hz"][i].as_array().unwrap();
        for k in 0..5 {
            // ROSS lists each pair as (backward, forward) in ascending order.
            let bw = wd[2 * k].as_f64().unwrap();
            let fw = wd[2 * k + 1].as_f64().unwrap();
            assert!(
                (point.backward_hz[k] - bw).abs() / bw < 1e-3,
                "{} Hz BW {}",
                speeds[i],
                k + 1
            );
            assert!(
                (point.forward_hz[k] - fw).abs() / fw < 1e-3,
                "{} Hz FW {}",
                speeds[i],
                k + 1
            );
            if speeds[i] == 0.0 {
                let f = model.frequency_hz(k);
                assert!((point.forward_hz[k] - f).abs() < 1e-9 * f);
                assert!((point.backward_hz[k] - f).abs() < 1e-9 * f);
            } else {
                assert!(
                    point.forward_hz[k] > point.backward_hz[k],
                    "gyroscopic split"
                );
            }
        }
    }
}

fn two_segment_rig(clutch: Option<(f64, f64)>) -> ModalModel {
    let clutch = clutch
        .map(|(kl, ka)| {
            format!(
                "[rotor.segment.clutch]\nlateral_stiffness = {kl:e}\nangular_stiffness = {ka:e}\n"
            )
        })
        .unwrap_or_default();
    let text = format!(
        r#"
[rotor]
orientation = "horizontal"
[[rotor.segment]]
length = 0.6
outer_diameter = 0.05
elements = 12
{clutch}
[[rotor.segment]]
length = 0.6
outer_diameter = 0.05
elements = 12
[[bearing]]
name = "a"
position = 0.05
assigned_stiffness = 1e7
[[bearing]]
name = "b"
position = 1.15
assigned_stiffness = 1e7
[model]
modes = 4
"#
    );
    let rig = Rig::from_source(&Source::inline("two.toml", &text)).unwrap();
    assert_eq!(
        rig.rotor.segments[0].joint == Joint::Rigid,
        clutch.is_empty(),
        "clutch parsed"
    );
    ModalModel::build(&rig.rotor, rig.modes).unwrap()
}

/// A flexible clutch at mid-span lowers the first bending frequency (which bends the joint
/// most) by more than 5%; stiffnesses 10⁶× the shaft's reproduce the rigid joint within 1e-4.
#[test]
fn flexible_clutch_lowers_joint_modes_and_stiff_clutch_is_rigid() {
    let rigid = two_segment_rig(None);
    let soft = two_segment_rig(Some((1e8, 2e4)));
    let stiff = two_segment_rig(Some((1e16, 1e12)));
    // Mode 1 here is the first bending mode (supports are stiff): it bends the joint.
    assert!(soft.frequency_hz(0) < 0.95 * rigid.frequency_hz(0));
    for k in 0..4 {
        assert!(
            soft.frequency_hz(k) <= rigid.frequency_hz(k) * (1.0 + 1e-9),
            "mode {k}"
        );
        let rel = (stiff.frequency_hz(k) - rigid.frequency_hz(k)).abs() / rigid.frequency_hz(k);
        assert!(rel < 1e-4, "mode {k}: stiff clutch {rel:e} off rigid");
    }
}

/// `amb-hil modes --rig hil/rsm.toml --json`: the documented keys and the paper's targets.
#[test]
fn modes_cli_json_meets_reference_targets() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(["modes", "--rig", "hil/rsm.toml", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((doc["mass_kg"].as_f64().unwrap() - 639.08).abs() < 0.1);
    assert!((doc["length_m"].as_f64().unwrap() - 5.4).abs() < 1e-9);
    let modes = doc["modes"].as_array().unwrap();
    for (k, target) in PAPER_HZ.iter().enumerate() {
        let m = &modes[k];
        assert_eq!(m["index"].as_u64().unwrap() as usize, k + 1);
        let f = m["frequency_hz"].as_f64().unwrap();
        assert!((f - target).abs() / target < 0.03);
        for key in ["upper", "lower"] {
            assert!(m["at_bearings"][key].is_f64(), "at_bearings.{key}");
            assert!(m["at_sensors"][key].is_f64(), "at_sensors.{key}");
        }
    }
    let f: Vec<f64> = modes
        .iter()
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]), "ordered by frequency");
}

/// `--plot` writes PNG and SVG pictures that are real images (PNG signature, SVG text with
/// labels drawn from the embedded font).
#[test]
fn modes_cli_writes_pictures() {
    let dir = std::env::temp_dir().join(format!("amb-hil-plot-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_amb-hil"))
        .args(["modes", "--rig", "hil/rsm.toml", "--plot"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (stem, label) in [
        ("mode_shapes", "axial position"),
        ("campbell", "rotation frequency"),
    ] {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(png.len() > 10_000, "{stem}.png has content");
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains(label), "{stem}.svg");
    }
    std::fs::remove_dir_all(dir).ok();
}
