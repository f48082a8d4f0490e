//! The bus timing model over a real vcan0 (`[can] bus_timing = true` in `amb-hil run`): frames
//! sent through `PacedBus` leave on their own socket after their modelled wire time, in CAN
//! arbitration order, and a controller-side socket receives them so. Needs vcan0 (see
//! `tests/common`); run through `hil/vcan-test` or `hil/test`.

mod common;

use std::time::{Duration, Instant};

use amb_can::bus_timing::PacedBus;
use amb_can::busload::Bitrates;
use amb_can::transport::{RxEvent, SendOutcome, SocketCan, Transport};
use amb_can::Frame;

/// Four 64-byte FD frames handed over together on a slow modelled bus (50 kbit/s in both
/// phases: 14 ms a frame, far longer than handing the other three over takes even inside
/// user-mode Linux): the first finds the bus idle and goes at once, the three waiting for it
/// leave lowest identifier first; the last cannot arrive before the four wire times have passed
/// since the first send (a lower bound: sleeping and slow syscalls only make it later). Reads
/// wait at most 10 s.
#[test]
fn paced_frames_leave_in_arbitration_order_after_their_wire_time() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_bus_timing::paced") else {
        return;
    };
    let ids = [0x300u32, 0x120, 0x110, 0x200];
    let rx_emulator =
        SocketCan::open(&iface, true, Some(&[(0x7ff, false)]), false).expect("rx socket");
    let tx_wire = SocketCan::open(&iface, true, Some(&[]), false).expect("tx socket");
    let mut controller = SocketCan::open(&iface, true, Some(&ids.map(|i| (i, false))), false)
        .expect("controller socket");
    let rates = Bitrates {
        nominal: 50e3,
        data: 50e3,
    };
    let mut bus = PacedBus::spawn(rx_emulator, tx_wire, rates, 16).expect("delivery thread");
    let start = Instant::now();
    for id in ids {
        let f = Frame::fd(id, false, true, &[0x5a; 64]).unwrap();
        assert_eq!(bus.send(&f), SendOutcome::Sent);
    }
    let stats = bus.finish();
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while got.len() < ids.len() && Instant::now() < deadline {
        match controller.try_recv() {
            Some(RxEvent::Frame(f)) => got.push(f.frame.id),
            Some(_) => {}
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    let elapsed = start.elapsed();
    assert_eq!(got, vec![0x300, 0x110, 0x120, 0x200], "arbitration order");
    assert_eq!(stats.delivered, 4);
    let wire = Duration::from_secs_f64(amb_can::busload::frame_time_s(
        &amb_can::busload::FrameSpec {
            extended: false,
            fd: true,
            brs: true,
            len: 64,
        },
        &rates,
    ));
    assert!(elapsed >= 4 * wire, "{elapsed:?} < 4 × {wire:?}");
}
