//! The kernel's receive-queue drop counter over a real virtual CAN interface (`vcan0`, see
//! `tests/common`; run through `hil/vcan-test` or `hil/test`). A reader socket with the
//! smallest receive buffer is flooded by a second socket and read only afterwards: the kernel
//! drops what did not fit, and [`Transport::kernel_drops`] (`SO_RXQ_OVFL`) must count exactly
//! those — frames read + drops = frames sent, and the gaps in the frames' sequence numbers
//! add up to the drops.

mod common;

use std::time::{Duration, Instant};

use amb_can::transport::{RxEvent, SendOutcome, SocketCan, Transport};
use amb_can::Frame;

/// An identifier no other test uses, so the reader's filter sees only this test's frames.
const ID: u32 = 0x7A5;
/// Bound of every wait (user-mode Linux is slow; the machine may be loaded).
const TIMEOUT: Duration = Duration::from_secs(60);

fn frame(seq: u32) -> Frame {
    Frame::classic(ID, false, &seq.to_le_bytes()).unwrap()
}

/// Sends `f`, retrying while the sender's own queue is full (bounded).
fn send(tx: &mut SocketCan, f: &Frame) {
    let t0 = Instant::now();
    loop {
        match tx.send(f) {
            SendOutcome::Sent => return,
            SendOutcome::WouldBlock | SendOutcome::BufferFull => {
                assert!(t0.elapsed() < TIMEOUT, "cannot send");
                std::thread::sleep(Duration::from_millis(1));
            }
            SendOutcome::Failed => panic!("send failed"),
        }
    }
}

/// Reads what is queued now: the sequence numbers in order.
fn read_all(rx: &mut SocketCan, out: &mut Vec<u32>) {
    // vcan delivers from a softirq right after the send: give the last frames a moment.
    std::thread::sleep(Duration::from_millis(200));
    while let Some(e) = rx.try_recv() {
        match e {
            RxEvent::Frame(f) => {
                let p = f.frame.payload();
                out.push(u32::from_le_bytes([p[0], p[1], p[2], p[3]]));
            }
            RxEvent::Error(e) => panic!("error frame {e:?}"),
        }
    }
}

#[test]
fn a_flooded_socket_counts_exactly_the_frames_the_kernel_dropped() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("rx_overflow") else {
        return;
    };
    let mut rx = SocketCan::open(&iface, false, Some(&[(ID, false)]), false).unwrap();
    rx.set_recv_buffer(0).unwrap(); // the kernel's minimum: a handful of frames
    let mut tx = SocketCan::open(&iface, false, Some(&[]), false).unwrap();
    assert_eq!(rx.kernel_drops(), 0);
    let n = 2000u32;
    for seq in 0..n {
        send(&mut tx, &frame(seq));
    }
    let mut got = Vec::new();
    read_all(&mut rx, &mut got);
    assert!(!got.is_empty(), "nothing queued at all");
    let before_last = rx.kernel_drops();
    // Drops after the last queued frame show with the next frame the socket receives.
    send(&mut tx, &frame(n));
    read_all(&mut rx, &mut got);
    assert_eq!(got.last(), Some(&n), "the frame after the flood arrives");
    let drops = rx.kernel_drops();
    eprintln!(
        "sent {} frames, read {}, kernel drops {drops} ({before_last} seen before the last frame)",
        n + 1,
        got.len()
    );
    assert!(
        drops > 0,
        "a {}-frame flood into the minimum buffer drops",
        n
    );
    assert!(drops >= before_last, "the counter is monotonic");
    assert_eq!(
        got.len() as u64 + drops,
        u64::from(n) + 1,
        "read + dropped = sent"
    );
    let gaps: u64 = got
        .windows(2)
        .map(|w| {
            assert!(w[1] > w[0], "in order: {} then {}", w[0], w[1]);
            u64::from(w[1] - w[0] - 1)
        })
        .sum::<u64>()
        + u64::from(got[0]);
    assert_eq!(gaps, drops, "the missing sequence numbers are the drops");
    assert_eq!(rx.stats().received, got.len() as u64);
}
