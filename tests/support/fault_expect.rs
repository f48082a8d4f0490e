//! What the shipped fault scenarios must do, whatever carries the frames: the expectations
//! shared by the in-process loop tests (`tests/faults_loop.rs`) and the vcan0 tests through
//! the binaries (`tests/vcan_faults.rs`), read from a run's summary JSON.

/// `hil/scenarios/faults/bus.toml`: the frames each bus fault acted on, counted by the
/// emulator (its own sends: the same over any transport). At 5 kHz: drop 20 % of 0.3 s of
/// EMU_LOOP (seeded), delay all 1500 of 0.3 s, duplicate 0.1 s, 10 ms of counter jumps and of
/// bad CRCs, 4 babble frames per period for 0.3 s, 40 ms without EMU_LOOP.
pub fn bus_frames_affected(summary: &serde_json::Value) {
    let f = |i: usize| {
        summary["faults"]["faults"][i]["frames_affected"]
            .as_u64()
            .unwrap()
    };
    let drop = f(0) as f64 / 1500.0;
    assert!((drop - 0.2).abs() < 0.04, "dropped share {drop}");
    assert_eq!(f(1), 1500, "every EMU_LOOP of the 0.3 s delayed");
    assert_eq!(f(2), 500, "0.1 s of duplicates");
    assert_eq!(
        (f(3), f(4)),
        (50, 50),
        "10 ms of counter jumps, of bad CRCs"
    );
    assert_eq!(f(5), 4 * 1500, "4 babble frames per period");
    assert_eq!(f(6), 200, "40 ms without EMU_LOOP");
}
