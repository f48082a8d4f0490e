//! Bus timing model: vcan delivers frames instantly, with no arbitration and no bit timing.
//! `TimedBus` wraps a transport and lets each sent frame reach it only after its wire time at
//! the configured bitrates (worst-case stuffing, [`super::busload`]), one frame on the wire at
//! a time, the lowest identifier first when several wait (CAN arbitration). A rehearsal over
//! vcan0 then sees the latency and the load limits of a real bus.
//!
//! Time is passed in (`advance_to(now_ns)`), so the model itself is deterministic and testable
//! on virtual time. [`PacedBus`] runs it on its own thread against the monotonic clock for a
//! real-time run: the loop hands frames over through a lock-free ring (no lock, no wake-up,
//! no allocation on the loop thread), the thread polls it and puts them on the wire (a second
//! socket) when their modelled last bit has left.

use std::time::{Duration, Instant};

use rtrb::{Consumer, Producer, RingBuffer};

use super::busload::{frame_time_s, Bitrates, FrameSpec};
use super::transport::{RxEvent, SendOutcome, Transport, TransportStats};
use crate::Frame;

/// Figures of the model.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BusTimingStats {
    /// Frames that went onto the (modelled) wire.
    pub delivered: u64,
    /// Frames refused because the queue was full.
    pub queue_full: u64,
    /// Largest number of frames waiting at once.
    pub max_queue: usize,
    /// Largest delay from `send` to delivery, ns.
    pub max_delay_ns: u64,
    /// Time the wire was busy, ns (busy / elapsed = measured bus load).
    pub busy_ns: u64,
}

/// A transport whose sends take their wire time, serialized by identifier priority.
pub struct TimedBus<T> {
    inner: T,
    rates: Bitrates,
    /// Waiting frames with the time they were queued; capacity fixed at construction.
    queue: Vec<(Frame, u64)>,
    capacity: usize,
    /// The frame on the wire and when its last bit leaves.
    on_wire: Option<(Frame, u64, u64)>,
    wire_free_ns: u64,
    now_ns: u64,
    stats: BusTimingStats,
}

/// Arbitration order: the 11 base bits first; at equal base a standard frame wins (its IDE bit
/// is dominant), then the extension bits.
fn priority(f: &Frame) -> (u32, bool, u32) {
    if f.extended {
        (f.id >> 18, true, f.id & 0x3_ffff)
    } else {
        (f.id, false, 0)
    }
}

impl<T: Transport> TimedBus<T> {
    /// Wraps `inner`; at most `capacity` frames wait at once.
    pub fn new(inner: T, rates: Bitrates, capacity: usize) -> Self {
        TimedBus {
            inner,
            rates,
            queue: Vec::with_capacity(capacity.max(1)),
            capacity: capacity.max(1),
            on_wire: None,
            wire_free_ns: 0,
            now_ns: 0,
            stats: BusTimingStats::default(),
        }
    }

    /// The wrapped transport.
    pub fn inner(&self) -> &T {
        &self.inner
    }

    /// The model's figures.
    pub fn timing(&self) -> BusTimingStats {
        self.stats
    }

    /// Wire time of a frame, ns.
    pub fn frame_ns(&self, f: &Frame) -> u64 {
        let spec = FrameSpec {
            extended: f.extended,
            fd: f.fd,
            brs: f.brs,
            len: usize::from(f.len),
        };
        (frame_time_s(&spec, &self.rates) * 1e9).round() as u64
    }

    /// When the model next has something to do (a frame's last bit leaves, or a waiting frame
    /// can start), ns; `None` when idle.
    pub fn next_event_ns(&self) -> Option<u64> {
        if let Some((_, _, done)) = self.on_wire {
            return Some(done);
        }
        self.queue
            .iter()
            .map(|q| q.1)
            .min()
            .map(|t| t.max(self.wire_free_ns))
    }

    /// Moves the model to `now_ns`: frames whose last bit has left by then reach the inner
    /// transport, in wire order. Time never goes back.
    pub fn advance_to(&mut self, now_ns: u64) {
        self.now_ns = self.now_ns.max(now_ns);
        loop {
            if let Some((frame, queued, done)) = self.on_wire {
                if done > self.now_ns {
                    return;
                }
                self.inner.send(&frame);
                self.stats.delivered += 1;
                self.stats.max_delay_ns = self.stats.max_delay_ns.max(done - queued);
                self.on_wire = None;
            }
            // The wire is free from `wire_free_ns`; the next frame starts when it is free and
            // a frame is waiting; among those waiting then, the highest priority wins.
            let Some(earliest) = self.queue.iter().map(|q| q.1).min() else {
                return;
            };
            let start = self.wire_free_ns.max(earliest);
            if start > self.now_ns {
                return;
            }
            let i = (0..self.queue.len())
                .filter(|&i| self.queue[i].1 <= start)
                .min_by_key(|&i| priority(&self.queue[i].0))
                .expect("a frame waits by `start`");
            let (frame, queued) = self.queue.swap_remove(i);
            let duration = self.frame_ns(&frame);
            let done = start + duration;
            self.stats.busy_ns += duration;
            self.wire_free_ns = done;
            self.on_wire = Some((frame, queued, done));
        }
    }
}

impl<T: Transport> Transport for TimedBus<T> {
    /// Queues the frame at the model's current time; it reaches the inner transport after
    /// arbitration and its wire time, on a later [`TimedBus::advance_to`].
    fn send(&mut self, frame: &Frame) -> SendOutcome {
        if self.queue.len() >= self.capacity {
            self.stats.queue_full += 1;
            return SendOutcome::BufferFull;
        }
        self.queue.push((*frame, self.now_ns));
        self.stats.max_queue = self.stats.max_queue.max(self.queue.len());
        SendOutcome::Sent
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        self.inner.try_recv()
    }

    fn stats(&self) -> TransportStats {
        self.inner.stats()
    }

    fn kernel_drops(&self) -> u64 {
        self.inner.kernel_drops()
    }
}

/// How often the delivery thread looks at the ring while frames keep coming, ns. A frame is
/// modelled from the time the loop handed it over (stamped in [`PacedBus::send`]), so however
/// late the thread picks it up it takes its wire time from then; it only reaches the socket
/// late when it is picked up after its modelled last bit (a frame shorter than this wait on
/// an idle bus: at 1 + 8 Mbit/s a 32-byte FD frame takes 78.75 µs).
pub const POLL_NS: u64 = 50_000;

/// After this long without a frame the thread polls every [`POLL_IDLE_NS`] instead, ns (a
/// stopped or very slow loop costs no CPU; the first frame after the pause may reach the
/// socket up to that much late, still modelled from its hand-over).
pub const IDLE_AFTER_NS: u64 = 100_000_000;

/// The idle poll interval, ns.
pub const POLL_IDLE_NS: u64 = 1_000_000;

/// A frame and when the loop handed it over (ns since the [`PacedBus`] was started).
type Handed = (Frame, u64);

/// The bus timing model on its own thread, for real-time runs: `send` stamps the frame and
/// pushes it onto a lock-free single-producer single-consumer ring (`rtrb`, as the writer's:
/// a few atomics on memory allocated at start-up — no mutex, no futex wake-up, no
/// allocation, so the loop thread can neither block on nor inherit the priority problems of
/// this normal-priority thread; a full ring is a counted `BufferFull`). The thread polls the
/// ring (every [`POLL_NS`] while frames come, waking at the model's next event in between),
/// queues each frame in a [`TimedBus`] at its hand-over time on the
/// monotonic clock, and sends it through `tx` (its own socket) when its wire time is over.
/// Receiving goes straight to `rx`.
pub struct PacedBus<R> {
    rx: R,
    to_wire: Option<Producer<Handed>>,
    epoch: Instant,
    thread: Option<std::thread::JoinHandle<BusTimingStats>>,
    sent: u64,
    refused: u64,
}

impl<R: Transport> PacedBus<R> {
    /// Starts the delivery thread; at most `capacity` frames wait in the ring and as many in
    /// the model's queue.
    pub fn spawn<S: Transport + Send + 'static>(
        rx: R,
        tx: S,
        rates: Bitrates,
        capacity: usize,
    ) -> std::io::Result<Self> {
        Self::spawn_with(rx, tx, rates, capacity, || {})
    }

    /// As [`PacedBus::spawn`], with `on_start` run first on the delivery thread (to set its
    /// priority or CPU; the no-allocation tests count its allocations from there on).
    pub fn spawn_with<S: Transport + Send + 'static>(
        rx: R,
        tx: S,
        rates: Bitrates,
        capacity: usize,
        on_start: impl FnOnce() + Send + 'static,
    ) -> std::io::Result<Self> {
        let (to_wire, from_loop) = RingBuffer::<Handed>::new(capacity.max(1));
        let bus = TimedBus::new(tx, rates, capacity);
        let epoch = Instant::now();
        let thread = std::thread::Builder::new()
            .name("amb-hil-bus".into())
            .spawn(move || {
                on_start();
                let now = || epoch.elapsed().as_nanos() as u64;
                let mut sleep_until = |t: u64| {
                    let d = t.saturating_sub(now());
                    if d > 0 {
                        std::thread::sleep(Duration::from_nanos(d));
                    }
                };
                deliver(from_loop, bus, &now, &mut sleep_until)
            })?;
        Ok(PacedBus {
            rx,
            to_wire: Some(to_wire),
            epoch,
            thread: Some(thread),
            sent: 0,
            refused: 0,
        })
    }

    /// Stops the thread after it has delivered what waits; returns the model's figures.
    pub fn finish(mut self) -> BusTimingStats {
        self.stop()
    }

    fn stop(&mut self) -> BusTimingStats {
        self.to_wire = None;
        let mut stats = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        stats.queue_full += self.refused;
        stats
    }
}

/// The delivery thread's work, on a clock and a sleep passed in (so that a test runs it on
/// virtual time): until the loop's end of the ring is gone, take what the loop handed over —
/// each frame into the model at its hand-over time, after the events before it — move the
/// model to now, and sleep until its next event or the next poll. Then deliver what waits
/// and return the model's figures.
fn deliver<T: Transport>(
    mut from_loop: Consumer<Handed>,
    mut bus: TimedBus<T>,
    now: &dyn Fn() -> u64,
    sleep_until: &mut dyn FnMut(u64),
) -> BusTimingStats {
    let mut last_frame_ns = now();
    loop {
        // Read "abandoned" before draining: what was pushed before the loop let go is taken
        // below, and an empty ring after that is final.
        let closed = from_loop.is_abandoned();
        while let Ok((frame, handed_ns)) = from_loop.pop() {
            bus.advance_to(handed_ns);
            bus.send(&frame);
            last_frame_ns = handed_ns;
        }
        let t = now();
        bus.advance_to(t);
        if closed {
            // Finish what is on the wire and queued, then stop.
            while let Some(e) = bus.next_event_ns() {
                sleep_until(e);
                bus.advance_to(now());
            }
            return bus.timing();
        }
        let poll = if t.saturating_sub(last_frame_ns) > IDLE_AFTER_NS {
            POLL_IDLE_NS
        } else {
            POLL_NS
        };
        // Wake for the next poll, or earlier for the model's next event (a frame's last bit).
        sleep_until(bus.next_event_ns().unwrap_or(t + poll).min(t + poll));
    }
}

impl<R> Drop for PacedBus<R> {
    fn drop(&mut self) {
        self.to_wire = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl<R: Transport> Transport for PacedBus<R> {
    /// Stamps the frame (monotonic clock) and pushes it onto the ring: never blocks, locks or
    /// allocates. A full ring is `BufferFull`; a delivery thread that is gone, `Failed`.
    fn send(&mut self, frame: &Frame) -> SendOutcome {
        let Some(ring) = self.to_wire.as_mut().filter(|r| !r.is_abandoned()) else {
            return SendOutcome::Failed;
        };
        let handed_ns = self.epoch.elapsed().as_nanos() as u64;
        match ring.push((*frame, handed_ns)) {
            Ok(()) => {
                self.sent += 1;
                SendOutcome::Sent
            }
            Err(_) => {
                self.refused += 1;
                SendOutcome::BufferFull
            }
        }
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        self.rx.try_recv()
    }

    fn stats(&self) -> TransportStats {
        let mut s = self.rx.stats();
        s.sent = self.sent;
        s.buffer_full += self.refused;
        s
    }

    /// The receiving socket's drops (the loop receives through it).
    fn kernel_drops(&self) -> u64 {
        self.rx.kernel_drops()
    }

    fn wait_readable(&mut self, timeout_ns: u64) -> bool {
        self.rx.wait_readable(timeout_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::loopback_pair;

    const FD: Bitrates = Bitrates {
        nominal: 1e6,
        data: 8e6,
    };

    fn fd(id: u32, len: usize) -> Frame {
        Frame::fd(id, false, true, &vec![0xa5; len]).unwrap()
    }

    fn recv_ids(rx: &mut impl Transport) -> Vec<u32> {
        let mut ids = Vec::new();
        while let Some(RxEvent::Frame(f)) = rx.try_recv() {
            ids.push(f.frame.id);
        }
        ids
    }

    /// A 32-byte FD frame with BRS at 1 + 8 Mbit/s takes 78.75 µs (34 nominal bits at 1 µs +
    /// 357 data bits at 125 ns, `busload`): not delivered at 78 µs, delivered at 79 µs.
    #[test]
    fn a_frame_takes_its_wire_time() {
        let (a, mut b) = loopback_pair(16);
        let mut bus = TimedBus::new(a, FD, 8);
        bus.advance_to(1_000);
        bus.send(&fd(0x100, 32));
        assert_eq!(bus.frame_ns(&fd(0x100, 32)), 78_750);
        bus.advance_to(1_000 + 78_000);
        assert!(recv_ids(&mut b).is_empty());
        bus.advance_to(1_000 + 79_000);
        assert_eq!(recv_ids(&mut b), vec![0x100]);
    }

    /// Frames queued together leave by identifier, lowest first, back to back: the third is
    /// delivered after the sum of the three wire times.
    #[test]
    fn arbitration_serializes_by_priority() {
        let (a, mut b) = loopback_pair(16);
        let mut bus = TimedBus::new(a, FD, 8);
        for id in [0x320, 0x110, 0x310] {
            bus.send(&fd(id, 8));
        }
        let t8 = bus.frame_ns(&fd(0, 8));
        bus.advance_to(3 * t8);
        assert_eq!(recv_ids(&mut b), vec![0x110, 0x310, 0x320]);
        assert_eq!(bus.timing().max_delay_ns, 3 * t8);
        assert_eq!(bus.timing().busy_ns, 3 * t8);
    }

    /// A frame on the wire is not pre-empted: a higher-priority frame queued meanwhile waits.
    #[test]
    fn a_frame_on_the_wire_finishes_first() {
        let (a, mut b) = loopback_pair(16);
        let mut bus = TimedBus::new(a, FD, 8);
        bus.send(&fd(0x300, 32));
        bus.advance_to(10_000);
        bus.send(&fd(0x001, 8));
        bus.advance_to(1_000_000);
        assert_eq!(recv_ids(&mut b), vec![0x300, 0x001]);
    }

    /// On its thread and the real clock: of three frames handed over together, the first
    /// finds the bus idle and goes at once (no pre-emption); the two that wait for it leave
    /// lowest id first. The last arrives no earlier than the sum of the three wire times after
    /// the first send (a lower bound only: sleeping is never early, but may be late).
    #[test]
    fn paced_bus_delivers_in_priority_order_after_the_wire_time() {
        let (rx, _unused) = loopback_pair(16);
        let (tx, mut far) = loopback_pair(16);
        let mut bus = PacedBus::spawn(rx, tx, FD, 8).unwrap();
        let start = std::time::Instant::now();
        for id in [0x320, 0x110, 0x310] {
            assert_eq!(bus.send(&fd(id, 32)), SendOutcome::Sent);
        }
        let stats = bus.finish();
        let elapsed = start.elapsed().as_nanos() as u64;
        assert_eq!(recv_ids(&mut far), vec![0x320, 0x110, 0x310]);
        assert!(elapsed >= 3 * 78_750, "{elapsed} ns");
        assert_eq!(stats.delivered, 3);
    }

    /// The delivery thread on virtual time, picking up late: three frames handed over at 0,
    /// 10 and 20 µs are taken only at 100 µs. Each is modelled from its hand-over, so the
    /// first had the idle bus to itself at 0 and the two that waited for it then leave lowest
    /// id first — not all three by id as if queued together at 100 µs — and the last one's
    /// delay is 3 × 78.75 µs − 10 µs from its own hand-over.
    #[test]
    fn a_frame_is_modelled_from_its_hand_over_however_late_it_is_picked_up() {
        let (a, mut far) = loopback_pair(16);
        let (mut p, c) = RingBuffer::<Handed>::new(8);
        for (id, at) in [(0x320, 0), (0x310, 10_000), (0x110, 20_000)] {
            p.push((fd(id, 32), at)).unwrap();
        }
        drop(p);
        let clock = std::cell::Cell::new(100_000u64);
        let now = || clock.get();
        let mut sleep = |t: u64| clock.set(clock.get().max(t));
        let stats = deliver(c, TimedBus::new(a, FD, 8), &now, &mut sleep);
        assert_eq!(recv_ids(&mut far), vec![0x320, 0x110, 0x310]);
        assert_eq!(stats.delivered, 3);
        assert_eq!(stats.max_delay_ns, 3 * 78_750 - 10_000);
        assert_eq!(clock.get(), 3 * 78_750);
    }

    /// The thread polls the ring every 50 µs, waking exactly at a frame's last bit in between,
    /// and after 100 ms without a frame every 1 ms.
    #[test]
    fn the_thread_sleeps_to_the_next_event_polls_and_backs_off_when_idle() {
        let (a, mut far) = loopback_pair(16);
        let (mut p, c) = RingBuffer::<Handed>::new(8);
        p.push((fd(0x100, 32), 0)).unwrap();
        let mut producer = Some(p);
        let clock = std::cell::Cell::new(0u64);
        let mut sleeps = Vec::new();
        let now = || clock.get();
        let mut sleep = |t: u64| {
            sleeps.push(t - clock.get());
            clock.set(t);
            if t > 150_000_000 {
                producer = None;
            }
        };
        let stats = deliver(c, TimedBus::new(a, FD, 8), &now, &mut sleep);
        assert_eq!(stats.delivered, 1);
        assert_eq!(recv_ids(&mut far), vec![0x100]);
        // A poll, then the rest of the way to the frame's last bit at 78.75 µs.
        assert_eq!(sleeps[..2], [POLL_NS, 78_750 - POLL_NS]);
        // Polls until 100 ms after the hand-over, then idle polls.
        let fast = sleeps[2..].iter().take_while(|d| **d == POLL_NS).count();
        assert_eq!(fast as u64, (IDLE_AFTER_NS - 78_750) / POLL_NS + 1);
        assert!(sleeps.len() > 2 + fast);
        assert!(sleeps[2 + fast..].iter().all(|d| *d == POLL_IDLE_NS));
    }

    /// A delivery thread that is gone makes every send `Failed`; a full ring `BufferFull`,
    /// counted as refused in the transport's and the model's figures.
    #[test]
    fn a_full_ring_refuses_and_a_dead_thread_fails() {
        let (rx, _unused) = loopback_pair(4);
        let (tx, _far) = loopback_pair(4);
        // A 50 kbit/s bus: the first frame occupies it for 14 ms, the rest wait.
        let slow = Bitrates {
            nominal: 50e3,
            data: 50e3,
        };
        let (hold, release) = std::sync::mpsc::channel::<()>();
        let mut bus = PacedBus::spawn_with(rx, tx, slow, 2, move || {
            // Held until the test has filled the ring.
            let _ = release.recv();
        })
        .unwrap();
        let outcomes: Vec<_> = (0..3).map(|k| bus.send(&fd(0x100 + k, 64))).collect();
        assert_eq!(
            outcomes,
            [
                SendOutcome::Sent,
                SendOutcome::Sent,
                SendOutcome::BufferFull
            ]
        );
        assert_eq!(bus.stats().buffer_full, 1);
        drop(hold);
        let stats = bus.finish();
        assert_eq!((stats.delivered, stats.queue_full), (2, 1));

        let (rx, _unused) = loopback_pair(4);
        let (tx, _far) = loopback_pair(4);
        let mut bus = PacedBus::spawn_with(rx, tx, FD, 2, || panic!("the thread dies")).unwrap();
        let t0 = std::time::Instant::now();
        while bus.send(&fd(0x100, 8)) != SendOutcome::Failed {
            assert!(t0.elapsed() < std::time::Duration::from_secs(10));
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// Offered load above 100%: the queue fills and refuses frames, counted.
    #[test]
    fn overload_fills_the_queue() {
        let (a, _b) = loopback_pair(1024);
        let mut bus = TimedBus::new(a, FD, 4);
        let mut refused = 0;
        // One 32-byte frame (78.75 µs) every 50 µs.
        for k in 0..100u64 {
            bus.advance_to(k * 50_000);
            if bus.send(&fd(0x100, 32)) == SendOutcome::BufferFull {
                refused += 1;
            }
        }
        assert!(refused > 0 && bus.timing().queue_full == refused);
        assert_eq!(bus.timing().max_queue, 4);
    }
}
