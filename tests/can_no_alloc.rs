//! The per-period CAN work allocates nothing after start-up: filling the emulator values,
//! encoding the loop and status frames (`Endpoint::encode_due`) and accepting command frames
//! (`Endpoint::accept`, incl. unknown IDs and bad lengths), on the RSM rig's FD mapping. A counting global allocator
//! in this test binary (its own process) checks it.

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

use amb_can::mapping::{EmulatorEndpoint, EmulatorValues};
use amb_can::Frame;
use amb_core::plant::sensor::Reading;
use amb_rig::config::Rig;

#[test]
fn tx_encode_and_rx_accept_allocate_nothing() {
    let rig = Rig::load("hil/rsm.toml".as_ref()).unwrap();
    let can = rig.can.as_ref().expect("the RSM rig has a [can] section");
    let mut tx = EmulatorEndpoint::emulator(&can.mapping, rig.loop_rate_hz, can.brs());
    let mut rx = EmulatorEndpoint::emulator(&can.mapping, rig.loop_rate_hz, can.brs());
    let mut values = EmulatorValues::new(rig.sensors.len(), 4);
    let mut frames = vec![Frame::classic(0, false, &[]).unwrap(); tx.max_frames()];
    let displacement = vec![
        Reading {
            value: 1.25e-5,
            counts: 250,
            saturated: false
        };
        4
    ];
    let currents = vec![
        Reading {
            value: 3.1,
            counts: 3100,
            saturated: false
        };
        8
    ];
    // A command frame as the peer would send it: take the ids the RxSet listens to.
    let ids: Vec<(u32, bool)> = rx.input_ids().collect();
    let commands: Vec<Frame> = ids
        .iter()
        .map(|&(id, ext)| Frame::fd(id, ext, true, &[0u8; 12]).unwrap())
        .collect();
    let unknown = Frame::classic(0x7ff, false, &[1, 2, 3]).unwrap();
    let mut sent = 0;
    for step in 0..10u64 {
        values.fill_plant(&displacement, &currents, 100.0, 1.0, step);
        sent += tx.encode_due(&values, step, &mut frames).frames;
    }
    counting_alloc::track_this_thread();
    let before = counting_alloc::allocations();
    for step in 10..10_010u64 {
        values.fill_plant(&displacement, &currents, 100.0, 1.0, step);
        values.touchdown_mask = 1;
        sent += tx.encode_due(&values, step, &mut frames).frames;
        for f in &commands {
            let _ = rx.accept(f);
        }
        let _ = rx.accept(&unknown);
    }
    assert_eq!(
        counting_alloc::allocations() - before,
        0,
        "the per-period CAN work allocated"
    );
    assert!(sent >= 10_000, "frames were encoded: {sent}");
    assert!(rx.stats().unknown_id >= 10_000);
}
