//! Lock-step repeats whatever the machine does: every shipped fault scenario rehearsed twice
//! over the in-process loopback — once on a quiet machine, once with two busy-loop processes
//! on the cores — gives bit-identical `telemetry.csv` and the same traffic (the candump
//! lines but for their wall-clock epoch), and no wait timed out. Regression: a 5 ms answer
//! timeout ran out while the controller's thread waited for a core, and the loop stepped
//! without its answer (the commands differed from step 298 on, 103 vs 102 timeouts).

mod common;

use std::path::{Path, PathBuf};

use amb_studies::rehearse::{self, Rehearsal};

#[path = "support/cpu_load.rs"]
mod cpu_load;
use cpu_load::Load;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn rehearse_into(out: &Path) -> rehearse::Outcome {
    let _ = std::fs::remove_dir_all(out);
    let o = rehearse::run(&Rehearsal {
        rig: root().join("hil/rsm.toml"),
        scenarios: vec![root().join("hil/scenarios/faults")],
        iface: "loopback".into(),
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

/// The README quotes this rehearsal (`amb-hil rehearse --iface loopback`, lock-step: it
/// repeats bit for bit) between its `rehearsal-excerpt` markers; a figure that no longer
/// matches fails here. `AMB_HIL_BLESS=1` (`hil/readme-figures`) writes the new excerpt.
fn readme_excerpt_is_this_rehearsal(report: &rehearse::Report) {
    common::readme::check_or_bless("rehearsal-excerpt", &rehearse::excerpt(report));
}

/// The traffic log without the first field, the wall-clock time of the line.
fn traffic(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("traffic.log"))
        .unwrap()
        .lines()
        .map(|l| l.split_once(' ').map_or(l, |(_, rest)| rest).to_string())
        .collect()
}

#[test]
fn every_fault_scenario_repeats_bit_for_bit_under_cpu_load() {
    let base: PathBuf = std::env::temp_dir().join(format!("amb-hil-repeat-{}", std::process::id()));
    let quiet = rehearse_into(&base.join("quiet"));
    let loaded = {
        let _load = Load::start(2);
        rehearse_into(&base.join("loaded"))
    };
    readme_excerpt_is_this_rehearsal(&quiet.report);
    let runs = &quiet.report.last_round;
    assert!(runs.len() >= 5, "{} scenarios", runs.len());
    for (a, b) in runs.iter().zip(&loaded.report.last_round) {
        assert_eq!(a.scenario, b.scenario);
        let (da, db) = (Path::new(&a.dir), Path::new(&b.dir));
        let ta = std::fs::read(da.join("telemetry.csv")).unwrap();
        let tb = std::fs::read(db.join("telemetry.csv")).unwrap();
        assert!(
            ta.len() > 1000,
            "{}: telemetry of {} bytes",
            a.scenario,
            ta.len()
        );
        assert!(
            ta == tb,
            "{}: telemetry.csv differs under load (first difference at byte {})",
            a.scenario,
            ta.iter()
                .zip(&tb)
                .position(|(x, y)| x != y)
                .unwrap_or(ta.len().min(tb.len()))
        );
        assert_eq!(traffic(da), traffic(db), "{}: traffic differs", a.scenario);
        for r in [a, b] {
            let s = r.summary.as_ref().unwrap();
            assert_eq!(s.lockstep_timeouts, 0, "{}", r.scenario);
            assert_eq!(s.lockstep_silent_steps, 0, "{}", r.scenario);
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}
