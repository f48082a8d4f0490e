//! The in-process loopback transport: two connected endpoints over bounded channels, for
//! tests and the loopback bus of `demo`, `rehearse` and `commission`.

use std::time::Instant;

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError};

use super::*;

/// One end of an in-process loopback pair: what one end sends, the other receives.
///
/// Test and demo plumbing (`amb-hil demo` without vcan0, `--iface loopback`, the in-process
/// tests), not for the real-time path: each direction is a crossbeam bounded channel, whose
/// `try_send` takes the channel's waker mutex and wakes the receiving thread with a futex
/// whenever that thread is blocked in [`Transport::wait_readable`] — a lock shared with the
/// other thread, which a real-time loop must not take. On a bench the loop talks to
/// [`SocketCan`] (and, with `[can] bus_timing`, to the lock-free ring of
/// [`PacedBus`](super::bus_timing::PacedBus)).
pub struct Loopback {
    tx: Sender<RxFrame>,
    rx: Receiver<RxFrame>,
    /// A frame taken by [`Transport::wait_readable`], handed out by the next `try_recv`.
    pending: Option<RxFrame>,
    epoch: Instant,
    stats: TransportStats,
}

/// A pair of connected endpoints, each direction a bounded ring of `capacity` frames
/// (allocated here, once). Timestamps: monotonic ns since the pair was made.
pub fn loopback_pair(capacity: usize) -> (Loopback, Loopback) {
    let (a_tx, b_rx) = crossbeam_channel::bounded(capacity.max(1));
    let (b_tx, a_rx) = crossbeam_channel::bounded(capacity.max(1));
    let epoch = Instant::now();
    let end = |tx, rx| Loopback {
        tx,
        rx,
        pending: None,
        epoch,
        stats: TransportStats::default(),
    };
    (end(a_tx, a_rx), end(b_tx, b_rx))
}

impl Transport for Loopback {
    fn send(&mut self, frame: &Frame) -> SendOutcome {
        let rx = RxFrame {
            frame: *frame,
            timestamp_ns: self.epoch.elapsed().as_nanos() as u64,
            source: TimeSource::Host,
        };
        let o = match self.tx.try_send(rx) {
            Ok(()) => SendOutcome::Sent,
            Err(TrySendError::Full(_)) => SendOutcome::BufferFull,
            Err(TrySendError::Disconnected(_)) => SendOutcome::Failed,
        };
        self.stats.count(o)
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        if let Some(f) = self.pending.take() {
            self.stats.received += 1;
            return Some(RxEvent::Frame(f));
        }
        match self.rx.try_recv() {
            Ok(f) => {
                self.stats.received += 1;
                Some(RxEvent::Frame(f))
            }
            Err(TryRecvError::Empty | TryRecvError::Disconnected) => None,
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }

    /// Blocks on the channel (no spinning) until a frame comes or the timeout.
    fn wait_readable(&mut self, timeout_ns: u64) -> bool {
        if self.pending.is_some() {
            return true;
        }
        match self
            .rx
            .recv_timeout(std::time::Duration::from_nanos(timeout_ns))
        {
            Ok(f) => {
                self.pending = Some(f);
                true
            }
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => false,
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => {
                // The other end is gone: nothing will come; do not spin.
                std::thread::sleep(std::time::Duration::from_nanos(timeout_ns.min(1_000_000)));
                false
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u32, b: u8) -> Frame {
        Frame::fd(id, false, true, &[b; 12]).unwrap()
    }

    #[test]
    fn loopback_pair_carries_frames_and_counts_a_full_ring() {
        let (mut a, mut b) = loopback_pair(2);
        assert_eq!(a.send(&frame(0x100, 1)), SendOutcome::Sent);
        assert_eq!(a.send(&frame(0x101, 2)), SendOutcome::Sent);
        assert_eq!(a.send(&frame(0x102, 3)), SendOutcome::BufferFull);
        let mut got = Vec::new();
        assert_eq!(
            b.drain(1, &mut |e| got.push(e)),
            1,
            "the bound per call holds"
        );
        assert_eq!(b.drain(10, &mut |e| got.push(e)), 1);
        assert!(b.try_recv().is_none());
        match got[1] {
            RxEvent::Frame(f) => assert_eq!(f.frame, frame(0x101, 2)),
            e => panic!("{e:?}"),
        }
        assert_eq!(a.stats().buffer_full, 1);
        assert_eq!(b.stats().received, 2);
        assert_eq!(b.send(&frame(0x110, 9)), SendOutcome::Sent);
        assert!(matches!(a.try_recv(), Some(RxEvent::Frame(_))));
        drop(a);
        assert_eq!(b.send(&frame(0x110, 9)), SendOutcome::Failed);
    }
}
