//! Loopback over a real virtual CAN interface: frames written on one SocketCAN socket are read
//! back, intact, on a second socket with receive filters. Needs `vcan0` (see `tests/common`);
//! run through `hil/vcan-test` or `hil/test`.

mod common;

use std::time::Duration;

use socketcan::id::{FdFlags, CAN_EFF_FLAG, CAN_EFF_MASK, CAN_RTR_FLAG, CAN_SFF_MASK};
use socketcan::{
    CanAnyFrame, CanFdFrame, CanFdSocket, CanFilter, CanFrame, EmbeddedFrame, ExtendedId, Frame,
    Id, Socket, SocketOptions, StandardId,
};

/// Generous: inside user-mode Linux every syscall is slow, and the machine may be loaded.
const READ_TIMEOUT: Duration = Duration::from_secs(10);

/// Standard IDs `base..=base | 0xF`, data frames only (the RTR bit is in the mask, not the id).
fn std_filter(base: u16) -> CanFilter {
    CanFilter::new(
        u32::from(base),
        (CAN_SFF_MASK & !0xF) | CAN_EFF_FLAG | CAN_RTR_FLAG,
    )
}

/// Extended IDs `base..=base | 0xFF`, data frames only.
fn ext_filter(base: u32) -> CanFilter {
    CanFilter::new(
        base | CAN_EFF_FLAG,
        (CAN_EFF_MASK & !0xFF) | CAN_EFF_FLAG | CAN_RTR_FLAG,
    )
}

fn open_pair(iface: &str, filters: &[CanFilter]) -> (CanFdSocket, CanFdSocket) {
    let tx = CanFdSocket::open(iface).unwrap_or_else(|e| panic!("open {iface} (tx): {e}"));
    let rx = CanFdSocket::open(iface).unwrap_or_else(|e| panic!("open {iface} (rx): {e}"));
    rx.set_filters(filters).expect("set receive filters");
    (tx, rx)
}

fn read(rx: &CanFdSocket, what: &str) -> CanAnyFrame {
    rx.read_frame_timeout(READ_TIMEOUT)
        .unwrap_or_else(|e| panic!("reading {what} back (timeout {READ_TIMEOUT:?}): {e}"))
}

fn payload(len: usize, seed: u8) -> Vec<u8> {
    (0..len)
        .map(|i| seed.wrapping_add((i as u8).wrapping_mul(37)))
        .collect()
}

#[test]
fn classic_frames_standard_and_extended_ids_all_lengths() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_loopback::classic_frames") else {
        return;
    };
    let (tx, rx) = open_pair(&iface, &[std_filter(0x120), ext_filter(0x1AB_CD00)]);

    let mut sent = Vec::new();
    for len in 0..=8usize {
        let std_id = Id::Standard(StandardId::new(0x120 + len as u16).unwrap());
        let ext_id = Id::Extended(ExtendedId::new(0x1AB_CD00 + len as u32).unwrap());
        for id in [std_id, ext_id] {
            let data = payload(len, len as u8 ^ 0xA5);
            let frame = CanFrame::new(id, &data).expect("classic frame");
            tx.write_frame(&frame).expect("write classic frame");
            sent.push((id, data));
            // Outside the filters: standard 0x220 and extended 0x1AB_CE00 must not arrive.
            let other = if matches!(id, Id::Standard(_)) {
                Id::Standard(StandardId::new(0x220).unwrap())
            } else {
                Id::Extended(ExtendedId::new(0x1AB_CE00).unwrap())
            };
            tx.write_frame(&CanFrame::new(other, &[0xEE]).unwrap())
                .expect("write filtered-out frame");
        }
    }

    for (id, data) in &sent {
        match read(&rx, &format!("{id:?}")) {
            CanAnyFrame::Normal(f) => {
                assert_eq!(f.id(), *id, "id");
                assert_eq!(f.is_extended(), matches!(id, Id::Extended(_)), "IDE bit");
                assert_eq!(f.dlc(), data.len(), "dlc of {id:?}");
                assert_eq!(f.data(), data.as_slice(), "data of {id:?}");
            }
            other => panic!("expected a classic data frame {id:?}, got {other:?}"),
        }
    }
    // Nothing else (the filtered-out frames) may be queued.
    rx.set_nonblocking(true).unwrap();
    if let Ok(extra) = rx.read_frame() {
        panic!("receive filter let through {extra:?}");
    }
}

#[test]
fn fd_frames_64_bytes_with_and_without_brs() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_loopback::fd_frames") else {
        return;
    };
    let (tx, rx) = open_pair(&iface, &[std_filter(0x340), ext_filter(0x0F0_0100)]);

    // (id, length, BRS): CAN FD lengths go 0..=8, 12, 16, 20, 24, 32, 48, 64.
    let cases = [
        (Id::Standard(StandardId::new(0x341).unwrap()), 64, true),
        (Id::Extended(ExtendedId::new(0x0F0_0142).unwrap()), 64, true),
        (Id::Standard(StandardId::new(0x342).unwrap()), 64, false),
        (Id::Extended(ExtendedId::new(0x0F0_0143).unwrap()), 12, true),
        (Id::Standard(StandardId::new(0x343).unwrap()), 8, false),
    ];
    for (n, (id, len, brs)) in cases.iter().enumerate() {
        let data = payload(*len, 0x10 + n as u8);
        let flags = if *brs { FdFlags::BRS } else { FdFlags::empty() };
        let frame = CanFdFrame::with_flags(*id, &data, flags).expect("FD frame");
        assert_eq!(frame.is_brs(), *brs, "BRS as constructed");
        tx.write_frame(&frame).unwrap_or_else(|e| {
            panic!(
                "write CAN FD frame on {iface} (is its MTU 72? `ip link set {iface} mtu 72`): {e}"
            )
        });
    }

    for (n, (id, len, brs)) in cases.iter().enumerate() {
        let data = payload(*len, 0x10 + n as u8);
        match read(&rx, &format!("FD {id:?}")) {
            CanAnyFrame::Fd(f) => {
                assert_eq!(f.id(), *id, "id");
                assert_eq!(f.is_extended(), matches!(id, Id::Extended(_)), "IDE bit");
                assert_eq!(f.len(), *len, "length of {id:?}");
                assert_eq!(f.data(), data.as_slice(), "data of {id:?}");
                assert_eq!(f.is_brs(), *brs, "BRS flag of {id:?}: {:?}", f.flags());
                assert!(!f.is_esi(), "ESI flag of {id:?}: {:?}", f.flags());
            }
            other => panic!("expected a CAN FD frame {id:?}, got {other:?}"),
        }
    }
}
