//! The SocketCAN transport: a raw socket (classic or FD), non-blocking, with kernel receive
//! filters, kernel timestamps and the kernel's receive-queue drop counter, received with our
//! own allocation-free `recvmsg(2)`; error frames become typed events; what an open failure
//! means on this machine (`/sys/class/net`).

use std::io;
use std::path::Path;
use std::time::SystemTime;

use ::socketcan::id::{FdFlags, CAN_EFF_FLAG, CAN_EFF_MASK, CAN_RTR_FLAG, CAN_SFF_MASK};
use ::socketcan::{
    CanFdFrame, CanFdSocket, CanFilter, CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Id, Socket,
    SocketOptions, StandardId,
};

use super::*;

fn system_ns(t: SystemTime) -> u64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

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
}
