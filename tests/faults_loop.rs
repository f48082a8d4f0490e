//! Fault injection through the real loop, one shipped scenario per class
//! (`hil/scenarios/faults/*.toml`), in lock-step against the simulated controller over the
//! in-process loopback: every fault starts and ends at its step, the loop keeps stepping, the
//! summary counts what each fault did, and the telemetry shows its effect — on the reading
//! the controller received (`sent_*`) next to the plant's own (`sensor_*`), on the coil
//! currents, or on the rotor.

#[path = "support/fault_expect.rs"]
mod fault_expect;
#[path = "support/loop_run.rs"]
mod loop_run;

use amb_emu::runtime::sim_controller::PeerConfig;
use loop_run::{run, scenario_file, Run, RATE_HZ};

/// Steps of fault `i`'s activation and end, from the summary's event log.
fn window(r: &Run, i: usize) -> (u64, u64) {
    let j = r.json();
    let ev = j["faults"]["events"].as_array().unwrap();
    let at = |on: bool| {
        ev.iter()
            .find(|e| e["fault"] == i && e["active"] == on)
            .and_then(|e| e["step"].as_u64())
            .unwrap_or_else(|| panic!("fault {i} has no {on} event: {ev:?}"))
    };
    (at(true), at(false))
}

/// Rows whose step is in `from..to`.
fn rows(r: &Run, from: u64, to: u64) -> Vec<usize> {
    let step = r.col("step");
    (0..step.len())
        .filter(|&k| (from..to).contains(&(step[k] as u64)))
        .collect()
}

fn common(r: &Run, faults: usize) {
    let j = r.json();
    assert_eq!(j["ended_by"], "duration", "{j}");
    assert_eq!(r.s.telemetry_dropped, 0);
    assert_eq!(r.s.telemetry_rows, r.s.steps, "one row per step");
    assert_eq!(r.col("step").len() as u64, r.s.steps, "every row written");
    let f = j["faults"]["faults"].as_array().unwrap();
    assert_eq!(f.len(), faults);
    for (i, x) in f.iter().enumerate() {
        assert_eq!(x["activations"], 1, "fault {i}: {x}");
    }
}

/// Each sensor fault changes what the controller receives — and only that.
#[test]
fn sensor_faults_change_the_reading_the_controller_receives() {
    let r = run(
        "sensors",
        scenario_file("hil/scenarios/faults/sensors.toml"),
        |_| {},
        PeerConfig::default(),
    );
    common(&r, 7);
    let (ux, us) = (r.col("sensor_upper_x"), r.col("sent_upper_x"));
    let (uy, uys) = (r.col("sensor_upper_y"), r.col("sent_upper_y"));
    let (lx, lxs) = (r.col("sensor_lower_x"), r.col("sent_lower_x"));
    let (ly, lys) = (r.col("sensor_lower_y"), r.col("sent_lower_y"));
    // Rows of step k hold the reading of the frame sent at step k, faults of step k − 1 on.
    let win = |i| {
        let (a, b) = window(&r, i);
        rows(&r, a + 1, b + 1)
    };
    assert_eq!(window(&r, 0), (2500, 4000), "0.5 s … 0.8 s at 5 kHz");
    for k in win(0) {
        assert!((us[k] - ux[k] - 20e-6).abs() < 1e-12, "offset at row {k}");
    }
    let d: Vec<f64> = win(1).iter().map(|&k| lxs[k] - lx[k]).collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    assert!((rms / 5e-6 - 1.0).abs() < 0.05, "noise rms {rms}");
    for k in win(2) {
        assert!((uys[k] - 0.8 * uy[k]).abs() < 1e-15);
    }
    let held = win(3);
    assert!(
        held.iter().all(|&k| lxs[k] == lxs[held[0]]),
        "dropout holds"
    );
    assert!(
        held.iter().any(|&k| lx[k] != lx[held[0]]),
        "while the rotor moves"
    );
    for k in win(4) {
        assert!(us[k].abs() <= 30e-6 && uys[k].abs() <= 30e-6);
    }
    for k in win(5) {
        assert_eq!(lys[k], -ly[k]);
    }
    for k in win(6) {
        assert_eq!(us[k], 0.0);
    }
    // Outside every window the controller receives the plant's reading.
    let all: Vec<(u64, u64)> = (0..7).map(|i| window(&r, i)).collect();
    let step = r.col("step");
    for k in 0..step.len() {
        let s = step[k] as u64;
        if all.iter().all(|&(a, b)| s <= a || s > b) {
            assert_eq!((us[k], lys[k]), (ux[k], ly[k]), "row {k}");
        }
    }
    assert_eq!(r.s.watchdog_trips, 0);
}

/// Bus faults: each one's frame count; the controller, deprived of sensor frames for 40 ms,
/// stops answering and the watchdog trips 20 ms into it.
#[test]
fn bus_faults_drop_delay_duplicate_corrupt_babble_and_stop() {
    let r = run(
        "bus",
        scenario_file("hil/scenarios/faults/bus.toml"),
        |_| {},
        PeerConfig::default(),
    );
    common(&r, 7);
    let j = r.json();
    let f = |i: usize| {
        j["faults"]["faults"][i]["frames_affected"]
            .as_u64()
            .unwrap()
    };
    fault_expect::bus_frames_affected(&j);
    let (stop, _) = window(&r, 6);
    let t = &j["supervision"]["trips"][0];
    assert_eq!(t["cause"], "command_timeout", "{j}");
    let trip = t["step"].as_u64().unwrap();
    assert!(
        (stop + 100..stop + 110).contains(&trip),
        "trip at {trip}, stop at {stop}"
    );
    // The emulator's own frames out: loop and status frames, plus duplicates and babble,
    // minus the dropped and stopped ones (and the frames still in the delay line at its end),
    // plus the first loop frame sent again while the controller thread was not yet answering.
    let expected = (r.s.steps + 1) + (r.s.steps / 50 + 1) + f(2) + f(5) - f(0) - f(6) - 2
        + r.s.startup_resends;
    let got = r.s.frames_out;
    assert!(
        (expected..expected + 5).contains(&got),
        "{got} vs {expected}"
    );
}

/// Coil and amplifier faults act on the currents: an open + coil leaves only the − coil
/// (control current −i₋/2 ≤ 0), a dead amplifier's currents freewheel to zero, a 2 A limit
/// on both coils keeps |i_c| = |i₊ − i₋|/2 ≤ 1 A. The measured currents carry the current
/// sensor's noise (2 mA rms per coil, so 1.4 mA on i_c): the bounds allow 7σ, 10 mA.
#[test]
fn amplifier_faults_act_on_the_coil_currents() {
    let r = run(
        "amplifiers",
        scenario_file("hil/scenarios/faults/amplifiers.toml"),
        |_| {},
        PeerConfig::default(),
    );
    common(&r, 4);
    let cur = |n: &str| r.col(&format!("current_{n}")).to_vec();
    let (a, b) = window(&r, 0);
    let ux = cur("upper_x");
    for k in rows(&r, a + 2, b + 1) {
        assert!(
            ux[k] <= 10e-3,
            "upper x control current {} with its + coil open",
            ux[k]
        );
    }
    let (a, b) = window(&r, 1);
    let ly = cur("lower_y");
    // L/R of the RSM coils: the current is gone within 2 ms (the plant's own test checks the
    // exponential).
    let late = rows(&r, a + 10, b + 1);
    let worst = late.iter().map(|&k| ly[k].abs()).fold(0.0, f64::max);
    assert!(worst < 10e-3, "dead amplifier still drives: {worst} A");
    let (a, b) = window(&r, 2);
    for n in ["upper_x", "upper_y", "lower_x", "lower_y"] {
        let c = cur(n);
        for k in rows(&r, a + 2, b + 1) {
            assert!(
                c[k].abs() <= 1.0 + 10e-3,
                "{n}: {} A with both coils at ≤ 2 A",
                c[k]
            );
        }
    }
    assert_eq!(window(&r, 3), (14_000, 16_500));
}

/// Mechanical faults: the part loss starts when the run-up passes 12 Hz (2.0 s: 10 Hz +
/// 1 Hz/s), the recorded series ends with its last row, the shock moves the rotor.
#[test]
fn mechanical_faults_start_by_time_and_by_speed() {
    let r = run(
        "mechanics",
        scenario_file("hil/scenarios/faults/mechanics.toml"),
        |_| {},
        PeerConfig::default(),
    );
    let j = r.json();
    assert_eq!(j["ended_by"], "duration", "{j}");
    assert_eq!(r.s.telemetry_rows, r.s.steps);
    let ev = j["faults"]["events"].as_array().unwrap();
    let on = |i: usize| {
        ev.iter()
            .find(|e| e["fault"] == i && e["active"] == true)
            .and_then(|e| e["step"].as_u64())
            .unwrap()
    };
    let loss = on(1);
    assert!((9_990..10_020).contains(&loss), "part loss at step {loss}");
    let (a, b) = window(&r, 3);
    assert_eq!(a, 13_000);
    assert_eq!(b - a, (0.6 * RATE_HZ) as u64, "the series lasts 0.6 s");
    // The 2 kN, 2 ms shock at 0.5 s moves the upper sensor by more than before it.
    let ux = r.col("sensor_upper_x");
    let amp = |from, to| {
        rows(&r, from, to)
            .iter()
            .map(|&k| ux[k].abs())
            .fold(0.0, f64::max)
    };
    let before = amp(1500, 2500);
    let after = amp(2500, 3500);
    assert!(after > 2.0 * before + 1e-6, "shock: {before} → {after} m");
}

/// The controller falls silent for 100 ms: trip, landing, re-arm by the controller, lift-off
/// again; the rotor levitates at the end.
#[test]
fn controller_loss_trips_lands_rearms_and_lifts_off_again() {
    let r = run(
        "controller",
        scenario_file("hil/scenarios/faults/controller.toml"),
        |_| {},
        PeerConfig::default(),
    );
    common(&r, 1);
    let j = r.json();
    let t = &j["supervision"]["trips"][0];
    assert_eq!(t["cause"], "command_timeout", "{j}");
    assert!(t["released_step"].as_u64().is_some(), "{t}");
    assert_eq!(r.peer.rearms, 1);
    assert!(j["faults"]["faults"][0]["frames_ignored"].as_u64().unwrap() >= 500);
    let x = r.col("sensor_upper_x");
    assert!(
        x.last().unwrap().abs() < 50e-6,
        "re-lifted: {}",
        x.last().unwrap()
    );
}
