//! The plant sections of the rig file: the shipped RSM rig builds a plant with the documented
//! values; incomplete and impossible plant sections give one clear error naming line and key.

use amb_core::plant::amplifier::AmplifierKind;
use amb_core::plant::bearing::BearingKind;
use amb_core::plant::Plant;
use amb_core::rotor::ModalModel;
use amb_rig::config::{Rig, Source};
use amb_rig::Error;

#[test]
fn rsm_rig_builds_a_plant_without_integrator_warnings() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let cfg = rig.plant_config().unwrap();
    assert_eq!(cfg.rate_hz, 5000.0);
    assert_eq!(cfg.substeps, 2);
    assert_eq!(cfg.bearings.len(), 2);
    let BearingKind::Amb(m) = cfg.bearings[1].kind else {
        panic!("upper is an AMB")
    };
    // k_i = 4k·i0/g0² = 300 N/A with k = 6.765e-6·cos 22.5°.
    assert!(
        (m.current_gain_n_per_a() - 300.0).abs() < 0.5,
        "{}",
        m.current_gain_n_per_a()
    );
    assert!(matches!(cfg.amplifier.kind, AmplifierKind::Relay { .. }));
    assert_eq!(cfg.touchdowns.len(), 2);
    assert_eq!(cfg.unbalances.len(), 1);
    assert_eq!(cfg.gravity_m_s2, 0.0, "vertical rotor: no lateral gravity");
    assert!(cfg.inner_damping.is_some());
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let plant = Plant::new(&model, &cfg).unwrap();
    assert_eq!(plant.axes(), 4);
    assert!(plant.warnings().is_empty(), "{:?}", plant.warnings());
}

const ROTOR: &str = r#"[rotor]
orientation = "horizontal"
[[rotor.segment]]
length = 1.0
outer_diameter = 0.05
[[bearing]]
name = "a"
position = 0.1
assigned_stiffness = 1e6
"#;

fn rig(extra_bearing: &str, rest: &str) -> String {
    format!("{ROTOR}{extra_bearing}\n[[bearing]]\nname = \"b\"\nposition = 0.9\nassigned_stiffness = 1e6\ntype = \"linear\"\n\n[model]\nmodes = 3\n{rest}")
}

/// 1-based line of the first occurrence of `needle` (after `after`, if given).
fn line_of(text: &str, needle: &str) -> usize {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} not in the text"));
    text[..at].matches('\n').count() + 1
}

fn config_error(e: Error) -> (usize, String, String) {
    match e {
        Error::Config {
            line, key, message, ..
        } => (line, key, message),
        other => panic!("not a config error: {other}"),
    }
}

/// A rig with an AMB lacking its electromagnet keys is fine for `modes` but not for the plant:
/// the plant error names the bearing's line and the missing key.
#[test]
fn missing_amb_keys_are_reported_when_the_plant_is_needed() {
    let text = rig("", "");
    let r = Rig::from_source(&Source::inline("r.toml", &text)).unwrap();
    let (line, key, message) = config_error(r.plant_config().unwrap_err());
    assert_eq!(
        (line, key.as_str()),
        (line_of(&text, "name = \"a\""), "bearing[0].gap"),
        "{message}"
    );
    assert!(message.contains("missing"));
}

#[test]
fn bad_plant_values_name_line_and_key() {
    let amb = "type = \"amb\"\ngap = 5e-4\nbias_current = 2.0\nforce_constant = 1e-5\n";
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "unknown amplifier type",
            rig(amb, "[amplifier]\ntype = \"magic\"\n"),
            "\"magic\"",
            "amplifier.type",
        ),
        (
            "unknown amplifier key",
            rig(amb, "[amplifier]\ntype = \"relay\"\ngain = 3\n"),
            "gain = 3",
            "amplifier.gain",
        ),
        (
            "bias above max",
            rig(&amb.replace("2.0", "12.0"), ""),
            "bias_current = 12",
            "bearing[0].bias_current",
        ),
        (
            "touchdown clearance not below the gap",
            rig(
                amb,
                "[[touchdown]]\nbearing = \"a\"\nclearance = 6e-4\ncontact_stiffness = 1e8\n",
            ),
            "clearance = 6e-4",
            "touchdown[0].clearance",
        ),
        (
            "touchdown at no bearing",
            rig(
                amb,
                "[[touchdown]]\nbearing = \"z\"\nclearance = 1e-4\ncontact_stiffness = 1e8\n",
            ),
            "bearing = \"z\"",
            "touchdown[0].bearing",
        ),
        (
            "unbalance off the rotor",
            rig(amb, "[[unbalance]]\nposition = 3.0\nmagnitude = 1e-3\n"),
            "position = 3.0",
            "unbalance[0].position",
        ),
        (
            "negative log decrement",
            rig(amb, "[inner_damping]\nlog_decrement = -0.1\n"),
            "log_decrement",
            "inner_damping.log_decrement",
        ),
        (
            "both damping laws",
            rig(
                amb,
                "[inner_damping]\nlog_decrement = 0.1\nchi = 0.05\nalpha = 1.0\n",
            ),
            // At the friction-law key: the one a switching override would have set.
            "chi = 0.05",
            "inner_damping.chi",
        ),
        (
            "bad bearing type",
            rig("type = \"air\"\n", ""),
            "\"air\"",
            "bearing[0].type",
        ),
    ];
    for (what, text, needle, key) in cases {
        let line = line_of(&text, needle);
        let e = Rig::from_source(&Source::inline("r.toml", &text))
            .and_then(|r| r.plant_config().map(|_| ()));
        let (l, k, m) = config_error(e.expect_err(what));
        assert_eq!((l, k.as_str()), (line, key), "{what}: {m}");
    }
}

/// The start-up check of the integrator: the RSM rig at 1 kHz with one substep has modes
/// with ω·h > 0.5 (mode 8, 309 Hz: ω·h = 1.94): reported, the slow modes not. The relay
/// amplifier, whose switching instants are solved in closed form, needs no warning at any rate
/// (its former micro-steps moved the current by 0.17 A > its 0.1 A dead zone at this rate).
#[test]
fn too_slow_a_rate_is_reported_at_start_up() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let mut cfg = rig.plant_config().unwrap();
    cfg.rate_hz = 1000.0;
    cfg.substeps = 1;
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    let plant = Plant::new(&model, &cfg).unwrap();
    let w = plant.warnings();
    assert!(w.iter().any(|m| m.starts_with("mode 8 ")), "{w:?}");
    assert!(!w.iter().any(|m| m.starts_with("mode 1 ")), "{w:?}");
    assert!(!w.iter().any(|m| m.starts_with("relay amplifier")), "{w:?}");
}
