//! Bad rig files: each gives one clear error naming the file, the line and the key — never a
//! panic — and the binary exits 2 with one line on stderr.

use amb_hil::config::{Rig, Source};
use amb_hil::Error;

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
/// unknown flag exits 2 with one line; a missing file exits 1 with one line.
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
    let out = run(&["modes", "--rig", "x.toml", "--frobnicate"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    let out = run(&["modes", "--rig", "/nonexistent/rig.toml"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
