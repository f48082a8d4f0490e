//! Prints the worst-case bus load of the default databases for the reference loop rates:
//! `cargo run --example busload_report`. Loop messages (no `GenMsgCycleTime`) are sent once
//! per loop period, the others at their cycle time.

use std::path::Path;

use amb_can::busload::{bus_load, Bitrates, FrameSpec};
use amb_can::Database;

fn frames(db: &Database, loop_hz: f64) -> Vec<(FrameSpec, f64)> {
    db.messages
        .iter()
        .map(|m| {
            let spec = FrameSpec {
                extended: m.extended,
                fd: m.fd,
                brs: m.fd,
                len: m.size_bytes,
            };
            let rate = m.cycle_time_ms.map_or(loop_hz, |ms| 1000.0 / f64::from(ms));
            (spec, rate)
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc");
    let classic = Database::from_file(dir.join("amb-hil.dbc"))?;
    let fd = Database::from_file(dir.join("amb-hil-fd.dbc"))?;
    let rates = [
        ("classic 1 Mbit/s", &classic, 1e6, 1e6),
        ("FD 1 + 5 Mbit/s", &fd, 1e6, 5e6),
        ("FD 1 + 8 Mbit/s", &fd, 1e6, 8e6),
    ];
    println!("database / bit rates            loop rate   load (loop frames + 10 ms status)");
    for (label, db, nominal, data) in rates {
        for hz in [1000.0, 5000.0, 10000.0] {
            let r = Bitrates { nominal, data };
            let all = frames(db, hz);
            let loop_only: Vec<_> = db
                .messages
                .iter()
                .zip(&all)
                .filter(|(m, _)| m.cycle_time_ms.is_none())
                .map(|(_, f)| *f)
                .collect();
            println!(
                "{label:<32} {:>5.0} Hz   {:6.1} %  (loop frames only {:6.1} %)",
                hz,
                100.0 * bus_load(&all, &r),
                100.0 * bus_load(&loop_only, &r)
            );
        }
    }
    Ok(())
}
