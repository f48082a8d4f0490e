//! The rig file's `[can]` section: the shipped rigs load with a complete mapping, and every
//! mistake (unknown signal, wrong direction, missing quantity, unknown unit, FD database on a
//! classic bus, bad role) is one `Error::Config` naming file, line and key.

use std::path::Path;

use amb_can::mapping::{CtrlQuantity, Quantity, SlotKind};
use amb_rig::config::{Rig, Source};
use amb_rig::Error;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The RSM rig's geometry with its `[can]` section replaced by `can` (DBC paths relative to
/// the crate root, where the inline source "lives").
fn rig_with(can: &str) -> String {
    let text = std::fs::read_to_string(root().join("hil/rsm.toml")).unwrap();
    let cut = text.find("\n[can]").unwrap();
    format!("{}\n{can}", &text[..cut])
}

const FD_HEAD: &str = r#"[can]
fd = true
nominal_bitrate = 1_000_000
data_bitrate = 8_000_000
dbc = "dbc/amb-hil-fd.dbc"
"#;

fn rsm_map() -> String {
    let text = std::fs::read_to_string(root().join("hil/rsm.toml")).unwrap();
    let start = text.find("[can.map]").unwrap();
    text[start..].to_string()
}

fn error_of(text: &str) -> (usize, String, String) {
    match Rig::from_source(&Source::inline(
        root().join("bad.toml").to_str().unwrap(),
        text,
    )) {
        Err(Error::Config {
            line, key, message, ..
        }) => (line, key, message),
        Err(other) => panic!("not a config error: {other}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn shipped_rsm_rig_maps_everything() {
    let rig = Rig::load(&root().join("hil/rsm.toml")).unwrap();
    let can = rig.can.expect("[can] section");
    assert_eq!(can.interface, "vcan0");
    assert!(can.fd && can.brs());
    assert_eq!(
        (can.nominal_bitrate, can.data_bitrate),
        (1_000_000, Some(8_000_000))
    );
    let names = |v: &[amb_can::mapping::MappedMessage]| {
        v.iter().map(|m| m.plan.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&can.mapping.tx), ["EMU_LOOP", "EMU_STATUS"]);
    assert_eq!(
        names(&can.mapping.rx),
        ["CTRL_LOOP", "DRIVE_CMD", "CTRL_HEARTBEAT"]
    );
    // Counter and Crc found by name; EchoCounter only in what we receive.
    let kinds =
        |m: &amb_can::mapping::MappedMessage| m.slots.iter().map(|s| s.kind).collect::<Vec<_>>();
    let emu = kinds(&can.mapping.tx[0]);
    assert_eq!(emu[0], SlotKind::Counter);
    assert_eq!(*emu.last().unwrap(), SlotKind::Crc);
    let ctrl = kinds(&can.mapping.rx[0]);
    assert_eq!(ctrl[1], SlotKind::EchoCounter);
    // Rig bearings: lower (0), upper (1); axis = 2·bearing + (x 0, y 1).
    assert_eq!(
        ctrl[2],
        SlotKind::Quantity(Quantity::Ctrl(CtrlQuantity::CoilCommand(2)))
    );
    // EMU_STATUS is multiplexed: its switch selects pages 0–4 (4: the interface version).
    assert_eq!(can.mapping.tx[1].pages, [0, 1, 2, 3, 4]);
    assert_eq!(kinds(&can.mapping.tx[1])[0], SlotKind::MuxSwitch);
    // um → m.
    assert_eq!(can.mapping.tx[0].slots[2].si_per_unit, 1e-6);
}

#[test]
fn dotted_keys_work_like_quoted_ones() {
    let map = rsm_map().replace("\"sensor.upper.x\"", "sensor.upper.x");
    let rig = Rig::from_source(&Source::inline(
        "x.toml",
        &rig_with(&format!("{FD_HEAD}\n{map}")),
    ))
    .unwrap();
    assert_eq!(rig.can.unwrap().mapping.tx.len(), 2);
}

#[test]
fn unknown_signal_names_line_and_key() {
    let map = rsm_map().replace("EMU_LOOP.UpperDispY", "EMU_LOOP.UpperDispZ");
    let text = rig_with(&format!("{FD_HEAD}\n{map}"));
    let (line, key, msg) = error_of(&text);
    assert_eq!(key, "can.map.sensor.upper.y");
    assert_eq!(line, line_of(&text, "EMU_LOOP.UpperDispZ"));
    assert!(msg.contains("no signal `UpperDispZ`"), "{msg}");
}

#[test]
fn wrong_direction_is_refused() {
    let map = rsm_map().replace(
        "\"coil.upper.bias\" = \"DRIVE_CMD.UpperBias\"",
        "\"coil.upper.bias\" = \"EMU_LOOP.UpperCurrentX\"",
    );
    let (_, key, msg) = error_of(&rig_with(&format!("{FD_HEAD}\n{map}")));
    assert_eq!(key, "can.map.coil.upper.bias");
    assert!(msg.contains("sent by EMU"), "{msg}");
    let map = rsm_map().replace(
        "\"rotor.angle\" = \"EMU_LOOP.RotorAngle\"",
        "\"rotor.angle\" = \"DRIVE_CMD.SpeedCmd\"",
    );
    let (_, key, msg) = error_of(&rig_with(&format!("{FD_HEAD}\n{map}")));
    assert_eq!(key, "can.map.rotor.angle");
    assert!(msg.contains("sent by CTRL"), "{msg}");
}

#[test]
fn missing_loop_quantity_is_refused() {
    let map = rsm_map().replace("\"coil.lower.y.command\" = \"CTRL_LOOP.LowerCmdY\"\n", "");
    let text = rig_with(&format!("{FD_HEAD}\n{map}"));
    let (line, key, msg) = error_of(&text);
    assert_eq!(key, "can.map.coil.lower.y.command");
    assert!(line > 1, "{line}");
    assert!(msg.contains("not mapped"), "{msg}");
    let map = rsm_map().replace("\"sensor.lower.x\" = \"EMU_LOOP.LowerDispX\"\n", "");
    let (_, key, _) = error_of(&rig_with(&format!("{FD_HEAD}\n{map}")));
    assert_eq!(key, "can.map.sensor.lower.x");
}

#[test]
fn unknown_unit_and_unknown_quantity() {
    let dir = std::env::temp_dir().join(format!("amb-hil-rig-can-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let dbc = std::fs::read_to_string(root().join("dbc/amb-hil-fd.dbc")).unwrap();
    let odd = dir.join("odd.dbc");
    std::fs::write(&odd, dbc.replacen("\"um\" CTRL", "\"furlong\" CTRL", 1)).unwrap();
    let head = FD_HEAD.replace("dbc/amb-hil-fd.dbc", odd.to_str().unwrap());
    let (_, key, msg) = error_of(&rig_with(&format!("{head}\n{}", rsm_map())));
    assert_eq!(key, "can.map.sensor.upper.x");
    assert!(msg.contains("furlong"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();

    let map = rsm_map().replace("\"sensor.upper.x\"", "\"sensor.middle.x\"");
    let (_, key, msg) = error_of(&rig_with(&format!("{FD_HEAD}\n{map}")));
    assert_eq!(key, "can.map.sensor.middle.x");
    assert!(msg.contains("no [[sensor]] named `middle`"), "{msg}");
}

#[test]
fn fd_database_on_classic_bus_and_bad_bitrates() {
    let head = FD_HEAD
        .replace("fd = true", "fd = false")
        .replace("data_bitrate = 8_000_000\n", "");
    let text = rig_with(&format!("{head}\n{}", rsm_map()));
    let (line, key, msg) = error_of(&text);
    assert_eq!(
        (line, key.as_str()),
        (line_of(&text, "fd = false"), "can.fd")
    );
    assert!(msg.contains("EMU_LOOP"), "{msg}");
    let head = FD_HEAD.replace("1_000_000", "2_000_000");
    let (_, key, _) = error_of(&rig_with(&format!("{head}\n{}", rsm_map())));
    assert_eq!(key, "can.nominal_bitrate");
    let head = FD_HEAD.replace("amb-hil-fd.dbc", "nope.dbc");
    let (_, key, msg) = error_of(&rig_with(&format!("{head}\n{}", rsm_map())));
    assert_eq!(key, "can.dbc");
    assert!(msg.contains("nope.dbc"), "{msg}");
}

#[test]
fn roles_override_and_are_checked() {
    let roles = "\n[can.roles]\n\"EMU_LOOP.Counter\" = \"crc\"\n";
    let text = rig_with(&format!("{FD_HEAD}\n{}{roles}", rsm_map()));
    let (line, key, msg) = error_of(&text);
    assert_eq!(key, "can.roles.\"EMU_LOOP.Counter\"");
    assert_eq!(line, line_of(&text, "= \"crc\""));
    assert!(msg.contains("last byte"), "{msg}");
    // The command message must echo the loop counter: taking its echo away is refused.
    let roles = "\n[can.roles]\n\"CTRL_LOOP.EchoCounter\" = \"none\"\n";
    let (_, _, msg) = error_of(&rig_with(&format!("{FD_HEAD}\n{}{roles}", rsm_map())));
    assert!(msg.contains("no EchoCounter"), "{msg}");
    // `none` on another special signal: the heartbeat then has no rolling counter.
    let roles = "\n[can.roles]\n\"CTRL_HEARTBEAT.Counter\" = \"none\"\n";
    let rig = Rig::from_source(&Source::inline(
        "x.toml",
        &rig_with(&format!("{FD_HEAD}\n{}{roles}", rsm_map())),
    ))
    .unwrap();
    let can = rig.can.unwrap();
    let hb = can
        .mapping
        .rx
        .iter()
        .find(|m| m.plan.name == "CTRL_HEARTBEAT");
    assert_eq!(hb.unwrap().slots[1].kind, SlotKind::Unmapped);
}
