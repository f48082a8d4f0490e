//! Frame transport behind one trait: SocketCAN (classic or FD socket, kernel receive filters,
//! kernel timestamps, the kernel's receive-queue drop counter, error frames as typed events),
//! an in-process loopback pair and a `candump -l` replay source. The runtime takes a `&mut dyn Transport`, so tests swap the
//! real bus for loopback or a replayed log without changing a line.
//!
//! Per-period contract: [`Transport::send`] never blocks (a full queue is a counted
//! [`SendOutcome`], not an error), [`Transport::try_recv`] never blocks, and the caller bounds
//! how much it drains per period ([`Transport::drain`]). Nothing here allocates per frame.

mod loopback;
mod replay;
mod socketcan;

pub use loopback::{loopback_pair, Loopback};
pub use replay::Replay;
pub use socketcan::{
    can_interfaces, exact_filter, iface_up, open_error, open_failure, InterfaceError, SocketCan,
    ARPHRD_CAN,
};

use crate::Frame;

/// Where a receive timestamp comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// The kernel's socket-layer arrival time (`SO_TIMESTAMPNS`), ns since the Unix epoch.
    Kernel,
    /// Host clock when the frame was read: wall clock (SocketCAN fallback) or monotonic ns
    /// since the loopback pair was made.
    Host,
    /// The timestamp written in a replayed log, ns since the Unix epoch.
    Log,
}

/// A received data frame and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxFrame {
    /// The frame.
    pub frame: Frame,
    /// Arrival time, ns (see `source`).
    pub timestamp_ns: u64,
    /// Where `timestamp_ns` comes from.
    pub source: TimeSource,
}

/// Error-class bits of a SocketCAN error frame (`<linux/can/error.h>`).
pub mod err_class {
    /// TX timeout (by netdevice driver).
    pub const TX_TIMEOUT: u32 = 0x001;
    /// Lost arbitration; data\[0\] = bit.
    pub const LOST_ARBITRATION: u32 = 0x002;
    /// Controller problems; data\[1\].
    pub const CONTROLLER: u32 = 0x004;
    /// Protocol violations; data\[2\] type, data\[3\] location.
    pub const PROTOCOL: u32 = 0x008;
    /// Transceiver status; data\[4\].
    pub const TRANSCEIVER: u32 = 0x010;
    /// No ACK on transmission.
    pub const NO_ACK: u32 = 0x020;
    /// Bus off.
    pub const BUS_OFF: u32 = 0x040;
    /// Bus error (may flood).
    pub const BUS_ERROR: u32 = 0x080;
    /// Controller restarted.
    pub const RESTARTED: u32 = 0x100;
    /// TX/RX error counters in data\[6\]/data\[7\].
    pub const COUNTERS: u32 = 0x200;
}

/// One condition reported by an error frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// The driver timed out a transmission.
    TxTimeout,
    /// Arbitration lost (bit position, 0 = unspecified).
    LostArbitration {
        /// Bit after which arbitration was lost.
        bit: u8,
    },
    /// Receive error counter reached the warning level (96).
    RxErrorWarning,
    /// Transmit error counter reached the warning level.
    TxErrorWarning,
    /// Receive error counter reached error passive (128).
    RxErrorPassive,
    /// Transmit error counter reached error passive.
    TxErrorPassive,
    /// Controller receive buffer overflow.
    RxOverflow,
    /// Controller transmit buffer overflow.
    TxOverflow,
    /// Back to error active.
    ErrorActive,
    /// Protocol violation (`CAN_ERR_PROT_*` type and location bytes).
    Protocol {
        /// data\[2\].
        kind: u8,
        /// data\[3\].
        location: u8,
    },
    /// Transceiver problem (data\[4\]).
    Transceiver(u8),
    /// No acknowledgement of our frame.
    NoAck,
    /// The controller went bus-off.
    BusOff,
    /// Bus error.
    BusError,
    /// The controller restarted after bus-off.
    Restarted,
}

/// A SocketCAN error frame: class bits and the 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorFrame {
    /// Error-class bits ([`err_class`]).
    pub class: u32,
    /// Error details.
    pub data: [u8; 8],
    /// Arrival time, ns.
    pub timestamp_ns: u64,
}

impl ErrorFrame {
    /// Calls `f` for every condition the frame reports (no allocation).
    pub fn for_each_event(&self, mut f: impl FnMut(BusEvent)) {
        use err_class as c;
        let d = &self.data;
        if self.class & c::TX_TIMEOUT != 0 {
            f(BusEvent::TxTimeout);
        }
        if self.class & c::LOST_ARBITRATION != 0 {
            f(BusEvent::LostArbitration { bit: d[0] });
        }
        if self.class & c::CONTROLLER != 0 {
            for (bit, e) in [
                (0x01, BusEvent::RxOverflow),
                (0x02, BusEvent::TxOverflow),
                (0x04, BusEvent::RxErrorWarning),
                (0x08, BusEvent::TxErrorWarning),
                (0x10, BusEvent::RxErrorPassive),
                (0x20, BusEvent::TxErrorPassive),
                (0x40, BusEvent::ErrorActive),
            ] {
                if d[1] & bit != 0 {
                    f(e);
                }
            }
        }
        if self.class & c::PROTOCOL != 0 {
            f(BusEvent::Protocol {
                kind: d[2],
                location: d[3],
            });
        }
        if self.class & c::TRANSCEIVER != 0 {
            f(BusEvent::Transceiver(d[4]));
        }
        if self.class & c::NO_ACK != 0 {
            f(BusEvent::NoAck);
        }
        if self.class & c::BUS_OFF != 0 {
            f(BusEvent::BusOff);
        }
        if self.class & c::BUS_ERROR != 0 {
            f(BusEvent::BusError);
        }
        if self.class & c::RESTARTED != 0 {
            f(BusEvent::Restarted);
        }
    }

    /// Whether the frame reports `e` (compares the whole event, data included).
    pub fn reports(&self, e: BusEvent) -> bool {
        let mut hit = false;
        self.for_each_event(|x| hit |= x == e);
        hit
    }

    /// TX and RX error counters, when the frame carries them.
    pub fn error_counters(&self) -> Option<(u8, u8)> {
        (self.class & err_class::COUNTERS != 0).then_some((self.data[6], self.data[7]))
    }
}

/// What [`Transport::try_recv`] yields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxEvent {
    /// A data (or remote) frame.
    Frame(RxFrame),
    /// A bus error condition.
    Error(ErrorFrame),
}

/// What happened to a frame handed to [`Transport::send`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendOutcome {
    /// Queued for the bus.
    Sent,
    /// The socket would block (its send buffer is full): dropped, counted.
    WouldBlock,
    /// The driver queue is full (`ENOBUFS`) or the loopback ring is: dropped, counted.
    BufferFull,
    /// Any other failure (interface down, peer gone, invalid frame): dropped, counted.
    Failed,
}

/// Counters of a transport (monotonic).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TransportStats {
    /// Frames sent.
    pub sent: u64,
    /// Sends that would have blocked.
    pub would_block: u64,
    /// Sends refused with a full buffer.
    pub buffer_full: u64,
    /// Other send failures.
    pub send_failed: u64,
    /// Data frames received.
    pub received: u64,
    /// Error frames received.
    pub error_frames: u64,
    /// Receive failures (other than "nothing there"), unparsable log lines.
    pub recv_failed: u64,
}

impl TransportStats {
    fn count(&mut self, o: SendOutcome) -> SendOutcome {
        match o {
            SendOutcome::Sent => self.sent += 1,
            SendOutcome::WouldBlock => self.would_block += 1,
            SendOutcome::BufferFull => self.buffer_full += 1,
            SendOutcome::Failed => self.send_failed += 1,
        }
        o
    }
}

/// A CAN bus endpoint.
pub trait Transport {
    /// Sends one frame without blocking.
    fn send(&mut self, frame: &Frame) -> SendOutcome;
    /// The next received frame or error, without blocking; `None` when nothing is there.
    fn try_recv(&mut self) -> Option<RxEvent>;
    /// The counters.
    fn stats(&self) -> TransportStats;
    /// Blocks until something may be received or `timeout_ns` has passed (never spins);
    /// `true` when something is probably there. The default, for transports without a wait
    /// primitive, sleeps `min(timeout, 50 µs)` and says `true`.
    fn wait_readable(&mut self, timeout_ns: u64) -> bool {
        std::thread::sleep(std::time::Duration::from_nanos(timeout_ns.min(50_000)));
        true
    }
    /// Frames the kernel dropped because this endpoint's receive queue was full (SocketCAN:
    /// `SO_RXQ_OVFL`), monotonic. As the kernel reports it with each received frame, drops
    /// after the last frame read show with the next one. 0 where nothing can be dropped
    /// unseen (loopback counts its refusals at the sender; replay).
    fn kernel_drops(&self) -> u64 {
        0
    }
    /// Receives up to `max` events, calling `f` for each; returns how many.
    fn drain(&mut self, max: usize, f: &mut dyn FnMut(RxEvent)) -> usize {
        let mut n = 0;
        while n < max {
            match self.try_recv() {
                Some(e) => {
                    f(e);
                    n += 1;
                }
                None => break,
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_frames_decode_to_events() {
        let e = ErrorFrame {
            class: err_class::CONTROLLER | err_class::BUS_OFF | err_class::COUNTERS,
            data: [0, 0x30, 0, 0, 0, 0, 200, 130],
            timestamp_ns: 0,
        };
        let mut seen = Vec::new();
        e.for_each_event(|x| seen.push(x));
        assert_eq!(
            seen,
            [
                BusEvent::RxErrorPassive,
                BusEvent::TxErrorPassive,
                BusEvent::BusOff
            ]
        );
        assert!(e.reports(BusEvent::BusOff));
        assert!(!e.reports(BusEvent::NoAck));
        assert_eq!(e.error_counters(), Some((200, 130)));
    }
}
