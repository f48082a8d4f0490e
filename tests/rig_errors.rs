//! Bad rig files: each gives one clear error naming the file, the line and the key — never a
//! panic — and the binary exits 2 with one line on stderr.

use amb_rig::config::{Rig, Source};
use amb_rig::Error;

const GOOD: &str = r#"[rotor]
orientation = "horizontal"

[[rotor.segment]]
length = 0.5
outer_diameter = 0.05

[[rotor.segment]]
length = 0.5
outer_diameter = 0.06
inner_diameter = 0.02

[[bearing]]
name = "a"
position = 0.1
assigned_stiffness = 1e6

[[bearing]]
name = "b"
position = 0.9
assigned_stiffness = 1e6

[[sensor]]
name = "a"
position = 0.05
bearing = "a"

[model]
modes = 4
"#;

/// Replaces the first occurrence of `from` (which must exist) in the good rig.
fn edit(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

fn error_of(text: &str) -> (usize, String, String) {
    match Rig::from_source(&Source::inline("bad.toml", text)) {
        Err(Error::Config {
            file,
            line,
            key,
            message,
        }) => {
            assert_eq!(file.to_str(), Some("bad.toml"));
            (line, key, message)
        }
        Err(other) => panic!("not a config error: {other}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

#[test]
fn the_good_rig_is_valid() {
    let rig = Rig::from_source(&Source::inline("good.toml", GOOD)).unwrap();
    assert_eq!(rig.rotor.segments.len(), 2);
    assert_eq!(rig.sensors[0].bearing, 0);
    assert_eq!(rig.modes, 4);
}

/// The table: (what is wrong, text, expected line, expected key, a word of the message).
#[test]
fn bad_rig_files_name_line_and_key() {
    let cases: Vec<(&str, String, usize, &str, &str)> = vec![
        ("TOML syntax", edit("length = 0.5\nouter_diameter = 0.05", "length = = 0.5\nouter_diameter = 0.05"), 5, "rotor.segment[0].length", "invalid"),
        ("unknown key", edit("outer_diameter = 0.05", "outer_diameter = 0.05\nlenght = 3"), 7, "rotor.segment[0].lenght", "unknown field"),
        ("missing key", edit("outer_diameter = 0.06\n", ""), 8, "rotor.segment[1].outer_diameter", "missing field"),
        ("negative length", edit("length = 0.5", "length = -0.5"), 5, "rotor.segment[0].length", "-0.5 m is not in 0.001 … 100 m"),
        ("inner ≥ outer", edit("inner_diameter = 0.02", "inner_diameter = 0.06"), 11, "rotor.segment[1].inner_diameter", "less than"),
        ("position off the rotor", edit("position = 0.9", "position = 1.5"), 20, "bearing[1].position", "off the rotor"),
        ("fewer than one mode", edit("modes = 4", "modes = 0"), 29, "model.modes", "0 is not in 1 … 200"),
        ("unknown bearing of a sensor", edit("bearing = \"a\"", "bearing = \"c\""), 26, "sensor[0].bearing", "no [[bearing]]"),
        ("wrong type", edit("assigned_stiffness = 1e6", "assigned_stiffness = \"stiff\""), 16, "bearing[0].assigned_stiffness", "invalid type"),
        ("bad orientation", edit("\"horizontal\"", "\"diagonal\""), 2, "rotor.orientation", "not one of"),
        ("duplicate bearing name", edit("name = \"b\"", "name = \"a\""), 19, "bearing[1].name", "twice"),
        ("unknown section", format!("{GOOD}\n[rotr]\nx = 1\n"), 31, "rotr", "unknown field"),
        ("bad clutch", edit("outer_diameter = 0.05\n", "outer_diameter = 0.05\n[rotor.segment.clutch]\nlateral_stiffness = 1e8\nangular_stiffness = 0\n"), 9, "rotor.segment[0].clutch.angular_stiffness", "0 N·m/rad is not in"),
        ("bad material", format!("{GOOD}\n[rotor.material]\npoisson_ratio = 0.7\n"), 32, "rotor.material.poisson_ratio", "0.7 is not in 0 … 0.49"),
    ];
    assert!(cases.len() >= 8);
    for (what, text, line, key, word) in cases {
        let (l, k, m) = error_of(&text);
        assert_eq!((l, k.as_str()), (line, key), "{what}: {m}");
        assert!(m.contains(word), "{what}: message `{m}` lacks `{word}`");
        assert!(!m.contains('\n'), "{what}: message is one line: {m:?}");
    }
}

/// The binary: a bad rig exits 2 and prints exactly one line naming file, line and key; an
/// unknown flag exits 2 with clap's usage block; a missing file exits 1 with one line.
#[test]
fn binary_reports_one_line_and_exit_code() {
    let dir = std::env::temp_dir().join(format!("amb-hil-rigerr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, edit("modes = 4", "modes = -3")).unwrap();
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_amb-hil"))
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(&["modes", "--rig", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("bad.toml:29: model.modes"), "{err}");
    // An unknown flag is clap's own usage block (the argument, the usage, where help is).
    let out = run(&["modes", "--rig", "x.toml", "--frobnicate"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: unexpected argument '--frobnicate' found"),
        "{err}"
    );
    assert!(err.contains("try 'amb-hil modes --help'"), "{err}");
    let out = run(&["modes", "--rig", "/nonexistent/rig.toml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

/// Every number has a physical range, and the message says the value, the range and the
/// unit: (what, text, line, key, the whole message).
#[test]
fn numbers_out_of_their_physical_range_name_value_range_and_unit() {
    let material = |v: &str| format!("{GOOD}\n[rotor.material]\ndensity = {v}\n");
    let cases: Vec<(&str, String, usize, &str, &str)> = vec![
        (
            "huge density",
            material("1e30"),
            32,
            "rotor.material.density",
            "1e30 kg/m³ is not in 100 … 100000 kg/m³",
        ),
        (
            "NaN density",
            material("nan"),
            32,
            "rotor.material.density",
            "nan kg/m³ is not in 100 … 100000 kg/m³",
        ),
        (
            "infinite density",
            material("inf"),
            32,
            "rotor.material.density",
            "inf kg/m³ is not in 100 … 100000 kg/m³",
        ),
        (
            "huge rate",
            format!("{GOOD}\n[loop]\nrate_hz = 1e12\n"),
            32,
            "loop.rate_hz",
            "1e12 Hz is not in 1 … 100000 Hz",
        ),
        (
            "NaN stiffness",
            edit("assigned_stiffness = 1e6", "assigned_stiffness = nan"),
            16,
            "bearing[0].assigned_stiffness",
            "nan N/m is not in 100 … 1e11 N/m",
        ),
        (
            "too many elements",
            edit(
                "outer_diameter = 0.05",
                "outer_diameter = 0.05\nelements = 5000",
            ),
            7,
            "rotor.segment[0].elements",
            "5000 is not in 1 … 200",
        ),
        (
            "modes beyond the mesh",
            edit(
                "outer_diameter = 0.05",
                "outer_diameter = 0.05\nelements = 1",
            )
            .replace(
                "outer_diameter = 0.06",
                "outer_diameter = 0.06\nelements = 1",
            )
            .replace("modes = 4", "modes = 7"),
            31,
            "model.modes",
            "7 modes but the mesh has only 6 degrees of freedom per plane",
        ),
        (
            "infinite position",
            edit("position = 0.9", "position = inf"),
            20,
            "bearing[1].position",
            "inf m is off the rotor (0 … 1 m)",
        ),
    ];
    for (what, text, line, key, message) in cases {
        let (l, k, m) = error_of(&text);
        assert_eq!((l, k.as_str(), m.as_str()), (line, key, message), "{what}");
    }
}

/// A per-mode list has one value (all modes) or one per kept mode (`[model] modes = 4`).
#[test]
fn per_mode_lists_of_the_wrong_length_are_refused() {
    for (section, key) in [
        (
            "[inner_damping]\nlog_decrement",
            "inner_damping.log_decrement",
        ),
        ("[damping]\nexternal_ratio", "damping.external_ratio"),
    ] {
        // Linear bearings: the plant needs nothing more.
        let amb = GOOD.replace(
            "assigned_stiffness = 1e6\n",
            "assigned_stiffness = 1e6\ntype = \"linear\"\n",
        );
        let rig = |list: &str| {
            let text = format!("{amb}\n{section} = {list}\n");
            Rig::from_source(&Source::inline("bad.toml", &text)).map(|r| r.plant_config())
        };
        assert!(rig("[0.1, 0.1, 0.1, 0.1]").unwrap().is_ok(), "{key}");
        assert!(rig("0.1").unwrap().is_ok(), "{key}");
        for bad in ["[0.1, 0.1]", "[0.1, 0.1, 0.1, 0.1, 0.1]", "[]"] {
            match rig(bad) {
                Err(Error::Config {
                    line,
                    key: k,
                    message,
                    ..
                }) => {
                    assert_eq!((line, k.as_str()), (34, key), "{bad}");
                    assert!(message.contains("for 4 modes: give one value"), "{message}");
                }
                other => panic!("{key} = {bad}: {other:?}"),
            }
        }
        match rig("[0.1, 0.1, nan, 0.1]") {
            Err(Error::Config { message, .. }) => {
                assert!(
                    message.starts_with("mode 3: nan is not in 0 …"),
                    "{message}"
                )
            }
            other => panic!("{key}: {other:?}"),
        }
    }
}

fn rsm() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml")
}

/// An error caused by an override names the override, never a line of the rig file that
/// the user did not write.
#[test]
fn override_errors_name_the_override() {
    use amb_rig::config::{load_rig, Override};
    let flag = |k: &str, v: &str| Override::flag(k, v).unwrap();
    let e = load_rig(&rsm(), &[flag("inner_damping.log_decrament", "0.1")]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--set inner_damping.log_decrament=0.1: unknown field `log_decrament`"),
        "{e}"
    );
    assert_eq!(e.exit_code(), 2);
    let e = load_rig(&rsm(), &[flag("rotor.material.density", "1e30")]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "--set rotor.material.density=1e30: 1e30 kg/m³ is not in 100 … 100000 kg/m³"
    );
    let e = load_rig(&rsm(), &[flag("bearing[7].gap", "1e-3")]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "--set bearing[7].gap=1e-3: `bearing[7]`: the rig has 2"
    );
    let e = load_rig(&rsm(), &[flag("controller.pid.proportional", "1")]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("--set controller.pid.proportional=1: controller.pid.derivative: missing"),
        "{e}"
    );
    // A file value an override of its table made wrong says which override.
    let e = load_rig(&rsm(), &[flag("bearing[0].max_current", "2")]).unwrap_err();
    assert!(e.to_string().contains("hil/rsm.toml:"), "{e}");
    assert!(
        e.to_string()
            .ends_with("bearing[0].bias_current: 3 A is above max_current 2 A (with --set bearing[0].max_current=2)"),
        "{e}"
    );
    // The same values without overrides are fine, and a good override is applied.
    let rig = load_rig(&rsm(), &[flag("bearing[1].gap", "4e-4")]).unwrap();
    let plant = rig.plant_config().unwrap();
    match plant.bearings[1].kind {
        amb_core::plant::bearing::BearingKind::Amb(m) => assert_eq!(m.gap_m, 4e-4),
        other => panic!("{other:?}"),
    }
}

/// A scenario's `[set]`: a dotted key sets a value, a table value replaces the table (the
/// RSM rig's log_decrement law becomes the friction law), and an error names the scenario's
/// line and `set."key"`.
#[test]
fn scenario_set_replaces_tables_and_names_its_line() {
    use amb_core::plant::inner_damping::InnerDampingLaw;
    use amb_rig::config::load_rig;
    use amb_rig::scenario::Scenario;
    let scenario = |set: &str| {
        let text = format!("[scenario]\nduration_s = 1.0\n\n[set]\n{set}\n");
        Scenario::from_source(&Source::inline("hil/scenarios/x.toml", &text)).unwrap()
    };
    let s = scenario("\"inner_damping\" = { chi = 0.02, alpha = 1.5 }\nmodel.seed = 7");
    let rig = load_rig(&rsm(), &s.overrides).unwrap();
    let plant = rig.plant_config().unwrap();
    assert_eq!(
        plant.inner_damping,
        Some(InnerDampingLaw::Friction {
            chi: 0.02,
            alpha: 1.5
        })
    );
    assert_eq!(plant.seed, 7);
    let s = scenario("model.seed = 7\n\"inner_damping.chi\" = 0.1");
    let e = load_rig(&rsm(), &s.overrides).unwrap_err().to_string();
    assert!(
        e.starts_with("hil/scenarios/x.toml:6: set.\"inner_damping.chi\": give log_decrement, or chi and alpha, not both"),
        "{e}"
    );
    // A CAN mapping entry set by the scenario: the mapping's error is the override's.
    let s = scenario("can.map.sensor.upper.x = \"EMU_LOOP.Nope\"");
    let e = load_rig(&rsm(), &s.overrides).unwrap_err().to_string();
    assert_eq!(
        e,
        "hil/scenarios/x.toml:5: set.\"can.map.sensor.upper.x\": message EMU_LOOP has no signal `Nope`"
    );
    let s = scenario("\"inner_damping\" = { chi = 0.02, alpha = 99.0 }");
    let e = load_rig(&rsm(), &s.overrides).unwrap_err().to_string();
    assert_eq!(
        e,
        "hil/scenarios/x.toml:5: set.inner_damping: inner_damping.alpha: 99 is not in 0.1 … 5"
    );
}

/// Bad scenario files: one error naming the file, the line and the key.
#[test]
fn bad_scenario_files_name_line_and_key() {
    use amb_rig::scenario::Scenario;
    let cases = [
        (
            "duration_s = 1e300",
            2,
            "scenario.duration_s",
            "1e300 s is not in 0.001 … 86400 s",
        ),
        (
            "duration_s = nan",
            2,
            "scenario.duration_s",
            "nan s is not in",
        ),
        (
            "duration_s = 1\n[speed]\nstart_hz = inf",
            4,
            "speed.start_hz",
            "inf Hz is not in -2000 … 2000 Hz",
        ),
        (
            "duration_s = 1\n[[speed.segment]]\nto_hz = 10\nrate_hz_per_s = 0",
            5,
            "speed.segment[0].rate_hz_per_s",
            "0 Hz/s is not in",
        ),
        (
            "duration_s = 1\n[[initial.mode]]\nindex = 1\ndisplacement_x = nan",
            5,
            "initial.mode[0].displacement_x",
            "nan m is not in",
        ),
        (
            "duration_s = 1\n[output]\ndecimation = 0",
            4,
            "output.decimation",
            "0 is not in 1 … 1e6",
        ),
        (
            "duration_s = 1\n[set]\n\"a..b\" = 1",
            4,
            "set.\"a..b\"",
            "is not a key",
        ),
        ("duration = 1", 2, "scenario.duration", "unknown field"),
    ];
    for (body, line, key, piece) in cases {
        let text = format!("[scenario]\n{body}\n");
        match Scenario::from_source(&Source::inline("s.toml", &text)) {
            Err(Error::Config {
                file,
                line: l,
                key: k,
                message,
            }) => {
                assert_eq!(file.to_str(), Some("s.toml"));
                assert_eq!((l, k.as_str()), (line, key), "{body}: {message}");
                assert!(
                    message.contains(piece),
                    "{body}: `{message}` lacks `{piece}`"
                );
            }
            other => panic!("{body}: {other:?}"),
        }
    }
}

/// Regression: `--set amplifier.max_current=1.0`, below the RSM's 3 A bias, was accepted and
/// gave contacts (the amplifier saturated every coil below its bias). Now it is refused,
/// naming the override.
#[test]
fn an_amplifier_limit_below_the_bias_is_refused() {
    let rig = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml");
    let o = amb_rig::config::Override::flag("amplifier.max_current", "1.0").unwrap();
    let e = amb_rig::config::load_rig(&rig, &[o])
        .and_then(|r| r.plant_config())
        .unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert_eq!(
        e.to_string(),
        "--set amplifier.max_current=1.0: 1 A is below bearing `lower`'s bias current 3 A: the \
         amplifier could not reach the bias"
    );
    let o = amb_rig::config::Override::flag("amplifier.max_current", "3.0").unwrap();
    assert!(amb_rig::config::load_rig(&rig, &[o])
        .and_then(|r| r.plant_config())
        .is_ok());
}
