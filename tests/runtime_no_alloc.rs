//! The emulator loop allocates nothing after start-up: a counting global allocator (counting
//! only on the loop's thread, so the peer thread and the writer may allocate) checks thousands
//! of lock-step periods over the in-process loopback, with the simulated controller answering
//! in another thread (late, so the loop blocks in its wait every period) and telemetry plus
//! traffic records going to the writer thread.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use amb_hil::can::transport::loopback_pair;
use amb_hil::config::load_rig;
use amb_hil::runtime::clock::MonotonicClock;
use amb_hil::runtime::peer::{Peer, PeerConfig};
use amb_hil::runtime::writer::Writer;
use amb_hil::runtime::{Emulator, Io, Live, LoopConfig, Pacing, Stop};
use amb_hil::sim::Scenario;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNT_HERE.with(|c| c.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_loop_allocates_nothing_after_start_up() {
    let rig = load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        &[],
    )
    .unwrap();
    let mut scenario = Scenario::constant("no-alloc", 5.0, 1.0);
    scenario.levitated = false;
    let mut cfg = LoopConfig::new(rig.loop_rate_hz);
    cfg.pacing = Pacing::LOCKSTEP;
    let mut emu = Emulator::new(&rig, &scenario, cfg, "loopback").unwrap();
    let mut peer = Peer::new(
        &rig,
        PeerConfig {
            lift_off: true,
            speed_profile: Some(scenario.clone()),
            // The peer answers 20 µs late: the loop blocks in its lock-step wait every
            // period, the path a loaded machine takes only now and then.
            compute_delay_ns: 20_000,
            ..PeerConfig::default()
        },
    )
    .unwrap();
    let (mut a, mut b) = loopback_pair(1024);
    let dir = std::env::temp_dir().join(format!("amb-hil-no-alloc-{}", std::process::id()));
    let (mut sinks, writer) =
        Writer::start(&dir, &emu.telemetry_header(), "loopback", 1 << 16).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let peer_stop = stop.clone();
    let peer_thread = std::thread::spawn(move || peer.serve(&mut b, &peer_stop, None, &mut |_| {}));
    let live = Live::default();
    let clock = MonotonicClock;
    let never = AtomicBool::new(false);
    let mut io = Io {
        transport: &mut a,
        clock: &clock,
        sinks: &mut sinks,
        live: &live,
        stop: &never,
    };
    emu.start(&mut io).unwrap();
    for _ in 0..200 {
        assert_eq!(emu.cycle(&mut io).unwrap(), Stop::No);
    }
    COUNT_HERE.with(|c| c.set(true));
    for _ in 0..3000 {
        assert_eq!(emu.cycle(&mut io).unwrap(), Stop::No);
    }
    COUNT_HERE.with(|c| c.set(false));
    let n = ALLOCATIONS.load(Ordering::SeqCst);
    let s = emu.summary(&clock, &live);
    stop.store(true, Ordering::Relaxed);
    let answered = peer_thread.join().unwrap().answered;
    drop(sinks);
    let written = writer.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(n, 0, "allocations in 3000 loop periods");
    assert_eq!(s.steps, 3200);
    assert_eq!(s.lockstep_timeouts, 0);
    assert!(answered >= 3200, "the peer answered {answered} frames");
    assert_eq!(s.telemetry_dropped, 0);
    assert_eq!(written.telemetry_rows, 3200);
    assert!(written.traffic_lines > 6000);
}
