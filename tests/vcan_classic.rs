//! The classic-CAN path end to end: `hil/rsm-classic.toml` (`dbc/amb-hil.dbc`, four 8-byte
//! loop frames from the emulator and two from the controller per period, 1 kHz) with
//! `amb-hil run --lockstep` and `amb-hil controller --lift-off` as separate processes over
//! vcan0. The controller answers once per period, when the last of the four loop frames is in;
//! the emulator steps when both command frames echoing its counter are in (an answer is whole).

#[path = "support/vcan_procs.rs"]
mod vcan_procs;

mod common;

use vcan_procs::{bus, controller_on, emulator_on, lift_off, workdir};

const RIG: &str = "hil/rsm-classic.toml";
const RATE_HZ: f64 = 1000.0;

/// The RSM rotor lifts off from rest on the classic bus and is held: over the last 0.5 s of
/// 1.5 s every sensor within ±20 µm, no trip, the supervisor armed; every frame counter of
/// the receiver but `accepted` zero (no bad kind, length, CRC, counter gap or duplicate, no
/// unknown id, no kernel drop); the controller answered each step once (two command frames per
/// answer: `accepted` ≥ 2 × steps) and said its rate, the emulator's.
#[test]
fn the_classic_rig_lifts_off_and_holds_over_vcan() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("classic") else {
        return;
    };
    let _bus = bus();
    let dir = workdir("classic");
    let sc = lift_off(&dir, 1.5, "");
    let mut c = controller_on(RIG, &iface, &dir, &["--lift-off"]);
    // Lock-step exact: every step waits for its answer (the timeout, 1 s, is for a gone
    // controller).
    let o = emulator_on(RIG, &iface, &dir, &sc, &[]).finish();
    c.proc.signal(libc::SIGTERM);
    assert!(c.proc.wait_exit("amb-hil controller").success());
    let steps = (1.5 * RATE_HZ) as u64;
    o.check_bookkeeping(steps);
    let s = &o.s;
    assert_eq!(s["watchdog_trips"], 0, "{s}");
    assert_eq!(s["supervision"]["state_end"], "armed", "{s}");
    assert_eq!(s["supervision"]["controller_rate_hz"], RATE_HZ, "{s}");
    assert_eq!(s["supervision"]["rate_mismatches"], 0, "{s}");
    let rx = s["rx"].as_object().unwrap();
    assert!(rx["accepted"].as_u64().unwrap() >= 2 * steps, "{rx:?}");
    for (k, v) in rx {
        // The built-in controller's lift-off asks a coil for more than the bias early in its
        // ramp (the amplifier saturates, counted): the law's, not the bus's; the C client
        // (`tests/vcan_c_client.rs`) limits its currents and has none.
        if k != "accepted" && k != "commands_out_of_range" {
            assert_eq!(v, 0, "rx.{k} = {v}: {rx:?}");
        }
    }
    let rows = o.rows(steps - (0.5 * RATE_HZ) as u64, steps + 1);
    assert!(!rows.is_empty());
    for name in [
        "sensor_upper_x",
        "sensor_upper_y",
        "sensor_lower_x",
        "sensor_lower_y",
    ] {
        let col = o.col(name);
        let peak = rows.iter().map(|&k| col[k].abs()).fold(0.0, f64::max);
        eprintln!("{name}: peak {:.2} µm over the last 0.5 s", peak * 1e6);
        assert!(peak <= 20e-6, "{name}: {:.2} µm", peak * 1e6);
    }
    let stopped = o.controller_stopped();
    let answered = stopped["fields"]["answered"].as_u64().unwrap();
    assert!(
        (steps..=steps + 1).contains(&answered),
        "one answer per step: {stopped}"
    );
    assert_eq!(stopped["fields"]["rate_mismatch"], 0, "{stopped}");
}
