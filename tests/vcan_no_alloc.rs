//! The counted real-time loop of `tests/runtime_no_alloc.rs` over a real SocketCAN vcan0: the
//! loop's transport opened as `amb-hil run` opens it (`amb_emu::session::open_transport`: a raw FD
//! socket with the command ids as kernel filters, error frames on, our own `recvmsg(2)` with
//! the kernel timestamp and drop counter), the simulated controller on a second socket of its
//! own; and the same with `[can] bus_timing`, the sends through the `PacedBus` thread and a
//! third socket. No allocation and no `tracing` call on the loop thread through a watchdog
//! trip, its release and two plant faults (`rt_no_alloc::check`); none on the bus thread in
//! its whole life. Needs vcan0 (see `tests/common`); run through `hil/vcan-test` or
//! `hil/test`. Inside user-mode Linux a period costs a few system calls of ~100 µs each: the
//! clock is the manual one, so that costs only wall time (about 10 s a run).

mod common;
#[path = "support/rt_no_alloc.rs"]
mod rt_no_alloc;

use std::sync::Mutex;
use std::time::Duration;

use amb_can::bus_timing::PacedBus;
use amb_can::transport::SocketCan;
use amb_emu::runtime::sim_controller::{Peer, PeerConfig};
use amb_emu::session::open_transport;
use amb_rig::config::Rig;
use rt_no_alloc::{allocations, count_here, counted_run, BUS};

/// The tests share the bus and the counters: one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// How long the controller waits for each sensor frame (a loaded UML may be slow).
const WAIT: Duration = Duration::from_millis(200);

/// The ids the emulator receives (its kernel filter, as `amb-hil run` sets it).
fn command_ids(rig: &Rig) -> Vec<(u32, bool)> {
    rig.can
        .as_ref()
        .unwrap()
        .mapping
        .rx
        .iter()
        .map(|m| (m.plan.id, m.plan.extended))
        .collect()
}

/// The controller's socket, filtered on what it reads.
fn controller_socket(rig: &Rig, iface: &str) -> SocketCan {
    let ids = Peer::new(rig, PeerConfig::default()).unwrap().input_ids();
    SocketCan::open(iface, true, Some(&ids), false).expect("controller socket")
}

/// Over the loop's SocketCAN socket as `amb-hil run` opens it.
#[test]
fn the_real_time_loop_over_socketcan_allocates_nothing() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_no_alloc::socketcan") else {
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (rig, _) = rt_no_alloc::rig_and_scenario();
    assert!(!rig.can.as_ref().unwrap().bus_timing);
    let (mut loop_side, none) = open_transport(&rig, &iface, &command_ids(&rig)).unwrap();
    assert!(none.is_none());
    let mut controller = controller_socket(&rig, &iface);
    let c = counted_run("vcan-socketcan", loop_side.as_mut(), &mut controller, WAIT);
    eprintln!(
        "over {iface}: {} steps, {} frames in, {} out, τ mean {:.0} µs (manual clock)",
        c.summary.steps,
        c.summary.frames_in,
        c.summary.frames_out,
        c.summary.loop_delay.tau_us.mean
    );
    rt_no_alloc::check(&c);
    assert_eq!(c.summary.rx.kernel_drops, 0);
}

/// With `[can] bus_timing = true`: built as `open_transport` builds it (the loop's socket
/// receives, a second socket that receives nothing sends for the bus thread, 256 frames of
/// ring), with the bus thread counted from its start.
#[test]
fn the_real_time_loop_and_the_bus_timing_thread_over_socketcan_allocate_nothing() {
    let Some(iface) = common::vcan::vcan_iface_or_skip("vcan_no_alloc::bus_timing") else {
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (rig, _) = rt_no_alloc::rig_and_scenario();
    let can = rig.can.as_ref().unwrap();
    let rx = SocketCan::open(&iface, can.fd, Some(&command_ids(&rig)), true).expect("rx socket");
    let wire = SocketCan::open(&iface, can.fd, Some(&[]), false).expect("tx socket");
    let bus_allocs = allocations(BUS);
    let mut paced = PacedBus::spawn_with(rx, wire, can.bitrates(), 256, || count_here(BUS))
        .expect("bus thread");
    let mut controller = controller_socket(&rig, &iface);
    let c = counted_run("vcan-paced", &mut paced, &mut controller, WAIT);
    let timing = paced.finish();
    eprintln!(
        "over {iface} with bus timing: {} steps, τ mean {:.0} µs (manual clock), bus: {timing:?}",
        c.summary.steps, c.summary.loop_delay.tau_us.mean
    );
    rt_no_alloc::check(&c);
    assert_eq!(
        allocations(BUS) - bus_allocs,
        0,
        "allocations on the bus thread"
    );
    assert_eq!(timing.queue_full, 0, "{timing:?}");
    assert_eq!(timing.delivered, c.summary.frames_out, "{timing:?}");
}
