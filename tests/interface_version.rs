//! The interface version has one source (`amb_can::version::INTERFACE`) and three places a
//! client reads it, which must say the same: the `VERSION` of both shipped DBCs, the interface
//! control document's header, and `EMU_STATUS` page 4 (`InterfaceMajor`, `InterfaceMinor`) on
//! the bus — read here from the traffic log of a real run (`candump -l` format), on the FD
//! and the classic rig. The supervisor state rides in every loop period too (`EMU_LOOP`,
//! classic `CURRENT_UPPER`), the same value page 0 carries for the same step.

mod common;

use std::collections::HashMap;
use std::path::Path;

use amb_can::candump::parse_line;
use amb_can::version::INTERFACE;
use common::cli::{amb, fresh_dir};

fn repo(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

#[test]
fn the_dbcs_and_the_icd_state_this_version() {
    for dbc in ["dbc/amb-hil-fd.dbc", "dbc/amb-hil.dbc"] {
        let text = std::fs::read_to_string(repo(dbc)).unwrap();
        let first = text.lines().next().unwrap();
        assert_eq!(
            first,
            format!("VERSION \"{}\"", INTERFACE.dbc_version()),
            "{dbc}"
        );
    }
    let icd = std::fs::read_to_string(repo("docs/interface.md")).unwrap();
    let head: String = icd.lines().take(5).collect::<Vec<_>>().join("\n");
    assert!(
        head.contains(&format!(
            "Interface version {}.{}",
            INTERFACE.major, INTERFACE.minor
        )),
        "{head}"
    );
    assert!(
        icd.contains("## 10. Versions"),
        "the policy and changelog section"
    );
}

/// Runs `rig` on the loopback for 0.2 s and returns the logged frames (id, payload).
fn frames(rig: &str, name: &str) -> Vec<(u32, Vec<u8>)> {
    let dir = fresh_dir("interface-version", name);
    let (code, _, err) = amb(&[
        "run",
        "--rig",
        rig,
        "--iface",
        "loopback",
        "--duration",
        "0.2",
        "--log",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let log = std::fs::read_to_string(dir.join("traffic.log")).unwrap();
    log.lines()
        .map(|l| {
            let f = parse_line(l).unwrap().frame;
            (f.id, f.payload().to_vec())
        })
        .collect()
}

fn step_of(p: &[u8]) -> u32 {
    u32::from_le_bytes([p[1], p[2], p[3], p[4]])
}

/// Every `EMU_STATUS` page 4 says this version; the loop frame `loop_id`'s supervisor state
/// (`state_of`) equals that of page 0 for the same period — matched by the step, or by its
/// low byte where the loop frame carries only the counter (`key`).
fn check(
    frames: &[(u32, Vec<u8>)],
    loop_id: u32,
    key: fn(&[u8]) -> u32,
    state_of: fn(&[u8]) -> u8,
    full_step: bool,
) {
    let status: Vec<&Vec<u8>> = frames
        .iter()
        .filter(|f| f.0 == 0x300)
        .map(|f| &f.1)
        .collect();
    let page4: Vec<&&Vec<u8>> = status.iter().filter(|p| p[0] & 0x0F == 4).collect();
    assert!(
        !page4.is_empty(),
        "no page 4 in {} status frames",
        status.len()
    );
    for p in &page4 {
        assert_eq!(
            (u32::from(p[1]), u32::from(p[2])),
            (INTERFACE.major, INTERFACE.minor)
        );
    }
    let by_key: HashMap<u32, u8> = frames
        .iter()
        .filter(|f| f.0 == loop_id)
        .map(|f| (key(&f.1), state_of(&f.1)))
        .collect();
    let mut compared = 0;
    for p in status.iter().filter(|p| p[0] & 0x0F == 0) {
        let k = if full_step {
            step_of(p)
        } else {
            step_of(p) & 0xFF
        };
        if let Some(&s) = by_key.get(&k) {
            assert_eq!(s, p[6] >> 4, "step {}", step_of(p));
            compared += 1;
        }
    }
    assert!(compared >= 5, "{compared} page-0 frames compared");
}

#[test]
fn emu_status_page_4_says_the_version_on_the_fd_rig() {
    // EMU_LOOP: StepCounter bytes 1–4, SupervisorState bits 224–227 (byte 28).
    check(
        &frames("hil/rsm.toml", "fd"),
        0x100,
        step_of,
        |p| p[28] & 0x0F,
        true,
    );
}

#[test]
fn emu_status_page_4_says_the_version_on_the_classic_rig() {
    // CURRENT_UPPER: Counter (the step's low byte) byte 6, SupervisorState bits 32–35.
    check(
        &frames("hil/rsm-classic.toml", "classic"),
        0x102,
        |p| u32::from(p[6]),
        |p| p[4] & 0x0F,
        false,
    );
}
