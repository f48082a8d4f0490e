//! Frame transport behind one trait: SocketCAN (classic or FD socket, kernel receive filters,
//! kernel timestamps, the kernel's receive-queue drop counter, error frames as typed events),
//! an in-process loopback pair and a `candump -l` replay source. The runtime takes a `&mut dyn Transport`, so tests swap the
//! real bus for loopback or a replayed log without changing a line.
//!
//! Per-period contract: [`Transport::send`] never blocks (a full queue is a counted
//! [`SendOutcome`], not an error), [`Transport::try_recv`] never blocks, and the caller bounds
//! how much it drains per period ([`Transport::drain`]). Nothing here allocates per frame.

use std::io::{self, BufRead};
use std::path::Path;
use std::time::{Instant, SystemTime};

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError};
use socketcan::id::{FdFlags, CAN_EFF_FLAG, CAN_EFF_MASK, CAN_RTR_FLAG, CAN_SFF_MASK};
use socketcan::{
    CanFdFrame, CanFdSocket, CanFilter, CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Id, Socket,
    SocketOptions, StandardId,
};

use super::candump::{self, Frame};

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

fn system_ns(t: SystemTime) -> u64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

// ---------------------------------------------------------------- SocketCAN

enum Sock {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// A SocketCAN raw socket, non-blocking, with receive filters, kernel timestamps and the
/// kernel's drop counter (`SO_RXQ_OVFL`), received with our own `recvmsg(2)` so that both
/// control messages are read from each frame without allocation.
pub struct SocketCan {
    sock: Sock,
    stats: TransportStats,
    /// The last `SO_RXQ_OVFL` value seen (the kernel's 32-bit, wrapping counter).
    drops_raw: u32,
    /// Drops accumulated from it (no wrap).
    drops: u64,
}

/// Kernel filter accepting exactly data frames with `id` (and its id kind).
pub fn exact_filter(id: u32, extended: bool) -> CanFilter {
    if extended {
        CanFilter::new(
            id | CAN_EFF_FLAG,
            CAN_EFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG,
        )
    } else {
        CanFilter::new(id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG)
    }
}

/// `ARPHRD_CAN`: the `type` of a CAN interface in `/sys/class/net/NAME/type`.
pub const ARPHRD_CAN: u32 = 280;

/// The CAN interfaces under `sys` (`/sys/class/net`): name and whether it is up, by name.
pub fn can_interfaces(sys: &Path) -> Vec<(String, bool)> {
    let read_num = |p: std::path::PathBuf, radix| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|s| u32::from_str_radix(s.trim().trim_start_matches("0x"), radix).ok())
    };
    let mut out: Vec<(String, bool)> = std::fs::read_dir(sys)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| read_num(e.path().join("type"), 10) == Some(ARPHRD_CAN))
        .map(|e| {
            let up = read_num(e.path().join("flags"), 16).is_some_and(|f| f & 1 != 0);
            (e.file_name().to_string_lossy().into_owned(), up)
        })
        .collect();
    out.sort();
    out
}

/// What to say when interface `iface` could not be opened (`e`), from what `sys`
/// (`/sys/class/net`) shows: an interface that does not exist is said so, with the CAN
/// interfaces that do; one that exists but is down or is not CAN, so.
pub fn open_failure(iface: &str, e: &io::Error, sys: &Path) -> String {
    let cans = can_interfaces(sys);
    let list = if cans.is_empty() {
        "none (`hil/vcan-test CMD` runs a command with vcan0; or `ip link add dev vcan0 type \
         vcan && ip link set vcan0 up`)"
            .to_string()
    } else {
        cans.iter()
            .map(|(n, up)| format!("{n} ({})", if *up { "up" } else { "down" }))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let dir = sys.join(iface);
    if iface.is_empty() || iface.contains('/') || !dir.exists() {
        return format!("does not exist; CAN interfaces here: {list}");
    }
    let kind = std::fs::read_to_string(dir.join("type")).ok();
    if kind.as_deref().map(str::trim) != Some(&ARPHRD_CAN.to_string()) {
        return format!("cannot open: {e}; not a CAN interface (CAN interfaces here: {list})");
    }
    match cans.iter().find(|c| c.0 == iface) {
        Some((_, false)) => format!("cannot open: {e}; it is down (`ip link set {iface} up`)"),
        _ => format!("cannot open: {e}"),
    }
}

/// Whether interface `name` exists and is up (`/sys/class/net/NAME/flags`, IFF_UP).
pub fn iface_up(name: &str) -> bool {
    std::fs::read_to_string(format!("/sys/class/net/{name}/flags"))
        .ok()
        .and_then(|s| u32::from_str_radix(s.trim().trim_start_matches("0x"), 16).ok())
        .is_some_and(|f| f & 1 != 0)
}

/// A CAN interface that could not be opened or set up: names the interface and says why,
/// with a hint.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CAN interface {iface}: {message}")]
pub struct InterfaceError {
    /// The interface, e.g. `can0`.
    pub iface: String,
    /// What failed, with a hint.
    pub message: String,
}

/// [`open_failure`] on this machine's `/sys/class/net`, as an [`InterfaceError`].
pub fn open_error(iface: &str, e: &io::Error) -> InterfaceError {
    InterfaceError {
        iface: iface.to_string(),
        message: open_failure(iface, e, Path::new("/sys/class/net")),
    }
}

impl SocketCan {
    /// Opens `iface` (an FD socket when `fd`), non-blocking. `ids`: receive only these
    /// (id, extended) data frames (`None`: everything). `error_frames`: also receive every
    /// error class as [`RxEvent::Error`]. Kernel receive timestamps and the kernel's
    /// receive-queue drop counter ([`Transport::kernel_drops`]) are switched on.
    pub fn open(
        iface: &str,
        fd: bool,
        ids: Option<&[(u32, bool)]>,
        error_frames: bool,
    ) -> io::Result<SocketCan> {
        let sock = if fd {
            Sock::Fd(CanFdSocket::open(iface)?)
        } else {
            Sock::Classic(CanSocket::open(iface)?)
        };
        let s = SocketCan {
            sock,
            stats: TransportStats::default(),
            drops_raw: 0,
            drops: 0,
        };
        s.with_opts(|o| {
            if let Some(ids) = ids {
                let filters: Vec<CanFilter> =
                    ids.iter().map(|&(id, ext)| exact_filter(id, ext)).collect();
                if filters.is_empty() {
                    o.set_filter_drop_all()?;
                } else {
                    o.set_filters(&filters)?;
                }
            }
            if error_frames {
                o.set_error_filter_accept_all()?;
            }
            o.set_recv_timestamp(true)
        })?;
        s.set_int_option(libc::SO_RXQ_OVFL, 1)?;
        match &s.sock {
            Sock::Classic(c) => c.set_nonblocking(true)?,
            Sock::Fd(f) => f.set_nonblocking(true)?,
        }
        Ok(s)
    }

    /// Sets the socket's receive buffer (`SO_RCVBUF`; the kernel doubles it and applies its
    /// minimum, about 4.6 KiB), bytes. Larger keeps bursts; smaller drops sooner.
    pub fn set_recv_buffer(&self, bytes: usize) -> io::Result<()> {
        self.set_int_option(libc::SO_RCVBUF, i32::try_from(bytes).unwrap_or(i32::MAX))
    }

    fn set_int_option(&self, name: libc::c_int, value: i32) -> io::Result<()> {
        // SAFETY: a valid int option value and its size, on our own socket.
        let rc = unsafe {
            libc::setsockopt(
                self.raw_fd(),
                libc::SOL_SOCKET,
                name,
                (&value as *const i32).cast(),
                std::mem::size_of::<i32>() as libc::socklen_t,
            )
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
    }

    /// One `recvmsg(2)`: the frame bytes into `buf`, the kernel timestamp and the drop counter
    /// from the control messages. Returns the byte count (16: classic, 72: FD).
    fn recv_raw(&mut self, buf: &mut RawFrame) -> io::Result<(usize, Option<u64>)> {
        let mut iov = libc::iovec {
            iov_base: buf.0.as_mut_ptr().cast(),
            iov_len: buf.0.len(),
        };
        let mut ctrl = CtrlBuf([0; CTRL_BYTES]);
        // SAFETY: msghdr is plain data; zeroed is a valid empty header.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl.0.as_mut_ptr().cast();
        msg.msg_controllen = ctrl.0.len() as _;
        // SAFETY: iov and control buffer outlive the call; sizes are theirs.
        let n = unsafe { libc::recvmsg(self.raw_fd(), &mut msg, libc::MSG_DONTWAIT) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        let mut ts = None;
        // SAFETY: walking the control messages the kernel wrote into `ctrl`, with the libc
        // macros, reading each payload unaligned and only when its length covers it.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                let len = (*c).cmsg_len as usize;
                let data = libc::CMSG_DATA(c);
                let ts_len = libc::CMSG_LEN(std::mem::size_of::<libc::timespec>() as u32) as usize;
                let u32_len = libc::CMSG_LEN(4) as usize;
                match ((*c).cmsg_level, (*c).cmsg_type) {
                    (libc::SOL_SOCKET, libc::SCM_TIMESTAMPNS) if len >= ts_len => {
                        let t = std::ptr::read_unaligned(data.cast::<libc::timespec>());
                        ts = Some(t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64);
                    }
                    (libc::SOL_SOCKET, libc::SO_RXQ_OVFL) if len >= u32_len => {
                        let v = std::ptr::read_unaligned(data.cast::<u32>());
                        self.drops += u64::from(v.wrapping_sub(self.drops_raw));
                        self.drops_raw = v;
                    }
                    _ => {}
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        Ok((n as usize, ts))
    }

    fn raw_fd(&self) -> std::os::fd::RawFd {
        use std::os::fd::AsRawFd;
        match &self.sock {
            Sock::Classic(c) => c.as_raw_fd(),
            Sock::Fd(f) => f.as_raw_fd(),
        }
    }

    fn with_opts(&self, f: impl FnOnce(&dyn Opts) -> io::Result<()>) -> io::Result<()> {
        match &self.sock {
            Sock::Classic(c) => f(c),
            Sock::Fd(s) => f(s),
        }
    }
}

/// The socket options used here, object-safe.
trait Opts {
    fn set_filters(&self, f: &[CanFilter]) -> io::Result<()>;
    fn set_filter_drop_all(&self) -> io::Result<()>;
    fn set_error_filter_accept_all(&self) -> io::Result<()>;
    fn set_recv_timestamp(&self, on: bool) -> io::Result<()>;
}

impl<T: SocketOptions> Opts for T {
    fn set_filters(&self, f: &[CanFilter]) -> io::Result<()> {
        SocketOptions::set_filters(self, f)
    }
    fn set_filter_drop_all(&self) -> io::Result<()> {
        SocketOptions::set_filter_drop_all(self)
    }
    fn set_error_filter_accept_all(&self) -> io::Result<()> {
        SocketOptions::set_error_filter_accept_all(self)
    }
    fn set_recv_timestamp(&self, on: bool) -> io::Result<()> {
        SocketOptions::set_recv_timestamp(self, on)
    }
}

fn socketcan_id(id: u32, extended: bool) -> Option<Id> {
    if extended {
        ExtendedId::new(id).map(Id::Extended)
    } else {
        StandardId::new(u16::try_from(id).ok()?).map(Id::Standard)
    }
}

fn send_error(e: &io::Error) -> SendOutcome {
    if e.kind() == io::ErrorKind::WouldBlock {
        SendOutcome::WouldBlock
    } else if e.raw_os_error() == Some(libc::ENOBUFS) {
        SendOutcome::BufferFull
    } else {
        SendOutcome::Failed
    }
}

/// `CAN_MTU` and `CANFD_MTU` of `<linux/can.h>`: bytes of a classic and an FD frame.
const CAN_MTU: usize = 16;
const CANFD_MTU: usize = 72;
/// Error-frame flag of the identifier word, and the mask of its class bits.
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;
/// `CANFD_BRS`, `CANFD_ESI` flags of an FD frame.
const CANFD_BRS: u8 = 0x01;
const CANFD_ESI: u8 = 0x02;

/// A `struct canfd_frame` (or the first 16 bytes: `struct can_frame`), as the kernel writes it.
#[repr(C, align(8))]
struct RawFrame([u8; CANFD_MTU]);

/// Control-message space: `SCM_TIMESTAMPNS` (a timespec) and `SO_RXQ_OVFL` (a u32), with
/// headroom for ones we ignore (a control buffer too small would truncate them: MSG_CTRUNC).
const CTRL_BYTES: usize = 256;
#[repr(C, align(8))]
struct CtrlBuf([u8; CTRL_BYTES]);

/// Our frame from the raw bytes (`n`: 16 classic, 72 FD; identifier word, `len`, FD flags,
/// data). `None` for a size or length the kernel never produces.
fn from_raw(word: u32, len: usize, flags: u8, data: &[u8], n: usize) -> Option<Frame> {
    let extended = word & CAN_EFF_FLAG != 0;
    let id = word & if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
    match n {
        CAN_MTU if word & CAN_RTR_FLAG != 0 => {
            let mut fr = Frame::classic(id, extended, &[])?;
            fr.rtr = true;
            fr.len = len.min(8) as u8;
            Some(fr)
        }
        CAN_MTU => Frame::classic(id, extended, data.get(..len)?),
        CANFD_MTU => {
            let mut fr = Frame::fd(id, extended, flags & CANFD_BRS != 0, data.get(..len)?)?;
            fr.esi = flags & CANFD_ESI != 0;
            Some(fr)
        }
        _ => None,
    }
}

impl Transport for SocketCan {
    fn send(&mut self, f: &Frame) -> SendOutcome {
        let Some(id) = socketcan_id(f.id, f.extended) else {
            return self.stats.count(SendOutcome::Failed);
        };
        let r = match (&self.sock, f.fd) {
            (Sock::Fd(s), true) => {
                let mut flags = FdFlags::empty();
                if f.brs {
                    flags |= FdFlags::BRS;
                }
                if f.esi {
                    flags |= FdFlags::ESI;
                }
                match CanFdFrame::with_flags(id, f.payload(), flags) {
                    Some(fr) => s.write_frame(&fr),
                    None => return self.stats.count(SendOutcome::Failed),
                }
            }
            (sock, false) if !f.rtr => match CanFrame::new(id, f.payload()) {
                Some(fr) => match sock {
                    Sock::Fd(s) => s.write_frame(&fr),
                    Sock::Classic(s) => s.write_frame(&fr),
                },
                None => return self.stats.count(SendOutcome::Failed),
            },
            // FD frame on a classic socket, or a remote frame: not supported.
            _ => return self.stats.count(SendOutcome::Failed),
        };
        let o = match r {
            Ok(()) => SendOutcome::Sent,
            Err(e) => send_error(&e),
        };
        self.stats.count(o)
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        let mut buf = RawFrame([0; CANFD_MTU]);
        let (n, ts) = match self.recv_raw(&mut buf) {
            Ok(x) => x,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => return None,
            Err(_) => {
                self.stats.recv_failed += 1;
                return None;
            }
        };
        let (timestamp_ns, source) = match ts {
            Some(t) => (t, TimeSource::Kernel),
            None => (system_ns(SystemTime::now()), TimeSource::Host),
        };
        let b = &buf.0;
        let word = u32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
        let len = usize::from(b[4]);
        if n == CAN_MTU && word & CAN_ERR_FLAG != 0 {
            self.stats.error_frames += 1;
            let mut data = [0u8; 8];
            data.copy_from_slice(&b[8..16]);
            return Some(RxEvent::Error(ErrorFrame {
                class: word & CAN_ERR_MASK,
                data,
                timestamp_ns,
            }));
        }
        match from_raw(word, len, b[5], &b[8..], n) {
            Some(frame) => {
                self.stats.received += 1;
                Some(RxEvent::Frame(RxFrame {
                    frame,
                    timestamp_ns,
                    source,
                }))
            }
            None => {
                self.stats.recv_failed += 1;
                None
            }
        }
    }

    fn kernel_drops(&self) -> u64 {
        self.drops
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }

    /// `ppoll(2)` on the socket: sleeps in the kernel until a frame arrives or the timeout.
    fn wait_readable(&mut self, timeout_ns: u64) -> bool {
        let mut pfd = libc::pollfd {
            fd: self.raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        n > 0
    }
}

// ---------------------------------------------------------------- loopback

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

// ---------------------------------------------------------------- candump replay

/// Frames of a `candump -l` log, as a receive-only transport. Sends are accepted and dropped
/// (counted as sent). Lines that do not parse (and error-frame lines) are skipped and counted
/// in `recv_failed`. A read error of the log itself (`EIO`, a directory) ends the replay: it
/// is counted once in `recv_failed`, kept for [`Replay::read_error`], and every later
/// `try_recv` is `None` at once — a failing reader is never read again.
///
/// Unpaced (default), every `try_recv` yields the next frame. Paced ([`Replay::paced`]), a
/// frame is yielded only once [`Replay::advance_to`] has moved the replay clock past its log
/// time relative to the first frame: virtual time, so lock-step tests stay deterministic.
pub struct Replay<R> {
    reader: candump::Reader<R>,
    iface: Option<String>,
    paced: bool,
    first_ts_us: Option<u64>,
    now_ns: u64,
    pending: Option<RxFrame>,
    /// The read error that ended the replay.
    read_error: Option<io::Error>,
    stats: TransportStats,
}

impl Replay<io::BufReader<std::fs::File>> {
    /// Opens a log file.
    pub fn open(path: &Path) -> io::Result<Self> {
        Ok(Self::new(io::BufReader::new(std::fs::File::open(path)?)))
    }
}

impl<R: BufRead> Replay<R> {
    /// Replays from a buffered reader.
    pub fn new(reader: R) -> Self {
        Replay {
            reader: candump::Reader::new(reader),
            iface: None,
            paced: false,
            first_ts_us: None,
            now_ns: 0,
            pending: None,
            read_error: None,
            stats: TransportStats::default(),
        }
    }

    /// Yields only lines of interface `name`.
    pub fn only_iface(mut self, name: &str) -> Self {
        self.iface = Some(name.to_owned());
        self
    }

    /// Paces frames by their log time on the clock set with [`Replay::advance_to`].
    pub fn paced(mut self) -> Self {
        self.paced = true;
        self
    }

    /// Sets the replay clock: ns since the first frame of the log.
    pub fn advance_to(&mut self, elapsed_ns: u64) {
        self.now_ns = elapsed_ns;
    }

    /// The read error that ended the replay early, if one did.
    pub fn read_error(&self) -> Option<&io::Error> {
        self.read_error.as_ref()
    }

    /// The next frame of the log; a malformed line is skipped (it was consumed, so the loop
    /// ends with the input), a read error ends the replay.
    fn next_frame(&mut self) -> Option<RxFrame> {
        if self.read_error.is_some() {
            return None;
        }
        loop {
            let line = match self.reader.next_line() {
                Ok(Some(Ok(l))) => l,
                Ok(Some(Err(_))) => {
                    self.stats.recv_failed += 1;
                    continue;
                }
                Err(e) => {
                    self.stats.recv_failed += 1;
                    self.read_error = Some(e);
                    return None;
                }
                Ok(None) => return None,
            };
            if self.iface.as_deref().is_some_and(|i| i != line.iface) {
                continue;
            }
            return Some(RxFrame {
                frame: line.frame,
                timestamp_ns: line.timestamp_us.saturating_mul(1000),
                source: TimeSource::Log,
            });
        }
    }
}

impl<R: BufRead> Transport for Replay<R> {
    fn send(&mut self, _frame: &Frame) -> SendOutcome {
        self.stats.count(SendOutcome::Sent)
    }

    fn try_recv(&mut self) -> Option<RxEvent> {
        let f = match self.pending.take() {
            Some(f) => f,
            None => self.next_frame()?,
        };
        if self.paced {
            let first = *self.first_ts_us.get_or_insert(f.timestamp_ns / 1000);
            let due = (f.timestamp_ns / 1000).saturating_sub(first) * 1000;
            if due > self.now_ns {
                self.pending = Some(f);
                return None;
            }
        }
        self.stats.received += 1;
        Some(RxEvent::Frame(f))
    }

    fn stats(&self) -> TransportStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The open-failure text from a fake `/sys/class/net`: a missing interface lists the CAN
    /// interfaces (type 280) with up/down from IFF_UP, not the Ethernet one; a down CAN
    /// interface says how to bring it up; a non-CAN one says so.
    #[test]
    fn open_failure_says_what_exists() {
        let sys = std::env::temp_dir().join(format!("amb-hil-sysnet-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&sys);
        for (name, kind, flags) in [
            ("vcan0", "280", "0x1"),
            ("can1", "280", "0x1002"),
            ("eth0", "1", "0x1003"),
        ] {
            std::fs::create_dir_all(sys.join(name)).unwrap();
            std::fs::write(sys.join(name).join("type"), format!("{kind}\n")).unwrap();
            std::fs::write(sys.join(name).join("flags"), format!("{flags}\n")).unwrap();
        }
        let e = io::Error::from_raw_os_error(libc::ENODEV);
        assert_eq!(
            open_failure("can9", &e, &sys),
            "does not exist; CAN interfaces here: can1 (down), vcan0 (up)"
        );
        assert!(open_failure("can1", &e, &sys).ends_with("it is down (`ip link set can1 up`)"));
        assert!(open_failure("eth0", &e, &sys).contains("not a CAN interface"));
        assert!(open_failure("vcan0", &e, &sys).starts_with("cannot open: "));
        let none = open_failure("can9", &e, &sys.join("nothing"));
        assert!(
            none.starts_with("does not exist; CAN interfaces here: none"),
            "{none}"
        );
        let _ = std::fs::remove_dir_all(&sys);
    }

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

    #[test]
    fn replay_yields_log_frames_paced_on_virtual_time() {
        let log = "(1700000000.000000) vcan0 100##1AABB\n\
                   garbage\n\
                   (1700000000.000200) vcan1 101#01\n\
                   (1700000000.000400) vcan0 102#0203\n";
        let mut r = Replay::new(log.as_bytes()).only_iface("vcan0").paced();
        let id = |e: Option<RxEvent>| match e {
            Some(RxEvent::Frame(f)) => Some(f.frame.id),
            _ => None,
        };
        assert_eq!(id(r.try_recv()), Some(0x100));
        assert_eq!(id(r.try_recv()), None, "the next one is due at 400 µs");
        r.advance_to(399_000);
        assert_eq!(id(r.try_recv()), None);
        r.advance_to(400_000);
        let Some(RxEvent::Frame(f)) = r.try_recv() else {
            panic!()
        };
        assert_eq!((f.frame.id, f.frame.payload()), (0x102, &[2u8, 3][..]));
        assert_eq!(f.timestamp_ns, 1_700_000_000_000_400_000);
        assert_eq!(f.source, TimeSource::Log);
        assert!(r.try_recv().is_none());
        assert_eq!(r.stats().recv_failed, 1);
        assert_eq!(r.stats().received, 2);
    }

    /// A reader whose every read fails with `EIO`; after `limit` reads it reports the end of
    /// its input, so that a replay which retried the error returns instead of hanging.
    struct FailingReader {
        reads: std::rc::Rc<std::cell::Cell<usize>>,
        limit: usize,
    }

    impl io::Read for FailingReader {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            unreachable!("read through BufRead")
        }
    }

    impl BufRead for FailingReader {
        fn fill_buf(&mut self) -> io::Result<&[u8]> {
            self.reads.set(self.reads.get() + 1);
            if self.reads.get() > self.limit {
                return Ok(&[]);
            }
            Err(io::Error::from_raw_os_error(libc::EIO))
        }
        fn consume(&mut self, _: usize) {}
    }

    /// Regression: a persistent read error made `try_recv` retry forever (unbounded work
    /// inside one period of the loop). It ends the replay after one read, counted once.
    #[test]
    fn replay_read_error_ends_the_replay_after_one_read() {
        let reads = std::rc::Rc::new(std::cell::Cell::new(0));
        let mut r = Replay::new(FailingReader {
            reads: reads.clone(),
            limit: 1000,
        });
        assert!(r.try_recv().is_none());
        assert!(r.try_recv().is_none());
        assert_eq!(r.drain(100, &mut |_| ()), 0);
        assert_eq!(reads.get(), 1, "the failing reader is read once");
        assert_eq!(r.stats().recv_failed, 1);
        assert_eq!(
            r.read_error().and_then(io::Error::raw_os_error),
            Some(libc::EIO)
        );
        assert_eq!(r.stats().received, 0);
    }

    /// A log path that is a directory opens on Linux but every read is `EISDIR`: the replay
    /// ends with that error instead of spinning (on a thread of its own, so that a replay
    /// which spins fails the test after 10 s instead of hanging it).
    #[test]
    fn replay_of_a_directory_ends_with_its_read_error() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut r = Replay::open(&std::env::temp_dir()).unwrap();
            let got = (r.try_recv().is_none(), r.try_recv().is_none());
            let e = r.read_error().and_then(io::Error::raw_os_error);
            let _ = tx.send((got, r.stats().recv_failed, e));
        });
        let (got, failed, e) = rx
            .recv_timeout(std::time::Duration::from_secs(10))
            .expect("the replay of a directory returns");
        assert_eq!(got, (true, true));
        assert_eq!(failed, 1);
        assert_eq!(e, Some(libc::EISDIR));
    }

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
