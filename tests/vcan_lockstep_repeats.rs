//! Lock-step repeats over a real SocketCAN vcan0 too: the controller-misbehaviour and the bus
//! fault scenarios rehearsed twice over the bus — once quiet, once with two busy-loop
//! processes on the CPU — give bit-identical `telemetry.csv`, with no wait timed out
//! (`tests/lockstep_repeats.rs` does every scenario over the in-process loopback). Inside
//! user-mode Linux every syscall is slow: the comparison is of virtual time only.

#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

#[path = "support/cpu_load.rs"]
mod cpu_load;

use std::path::Path;

use amb_studies::rehearse::{self, Rehearsal};
use cpu_load::Load;
use vcan_procs::{bus, repo, workdir};

fn rehearse_into(iface: &str, out: &Path) -> rehearse::Outcome {
    let o = rehearse::run(&Rehearsal {
        rig: repo("hil/rsm.toml"),
        scenarios: vec![
            repo("hil/scenarios/faults/controller.toml"),
            repo("hil/scenarios/faults/bus.toml"),
        ],
        iface: iface.into(),
        realtime: false,
        rate_hz: None,
        lockstep_timeout_ms: 1000.0,
        minutes: 0.0,
        out: out.to_path_buf(),
        junit: None,
        expectations: true,
        panel: None,
    })
    .expect("the rehearsal runs");
    o.result().expect("every scenario completes");
    o
}

#[test]
fn fault_scenarios_repeat_bit_for_bit_over_vcan_under_cpu_load() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_lockstep_repeats") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("repeat");
    let quiet = rehearse_into(&iface, &dir.join("quiet"));
    let loaded = {
        let _load = Load::start(2);
        rehearse_into(&iface, &dir.join("loaded"))
    };
    for (a, b) in quiet
        .report
        .last_round
        .iter()
        .zip(&loaded.report.last_round)
    {
        let ta = std::fs::read(Path::new(&a.dir).join("telemetry.csv")).unwrap();
        let tb = std::fs::read(Path::new(&b.dir).join("telemetry.csv")).unwrap();
        assert!(ta.len() > 1000, "{}: {} bytes", a.scenario, ta.len());
        assert!(ta == tb, "{}: telemetry.csv differs under load", a.scenario);
        for r in [a, b] {
            assert_eq!(
                r.summary.as_ref().unwrap().lockstep_timeouts,
                0,
                "{}",
                r.scenario
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
