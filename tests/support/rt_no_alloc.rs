//! The counted real-time loop of `tests/runtime_no_alloc.rs` and `tests/vcan_no_alloc.rs`: a
//! counting global allocator that counts per *slot* (the loop's thread, the bus-timing thread)
//! and can be paused, a tracing subscriber (the `fmt` layer to a sink, every level, plus a
//! layer that counts the events and spans of a counted thread), and one run of the
//! real-time branch (`Pacing::RealTime`) on the manual clock — a supervision trip, its
//! latched release by the controller's re-arm sequence and two plant faults inside the counted
//! window — over whatever transports the test passes in.
//!
//! The controller is the simulated one (`Peer`), served on the loop's thread between two
//! periods with counting paused: it is not the loop, and running it there keeps the run
//! deterministic (each sensor frame is answered before the next period starts, as a
//! controller that answers within its period would).

// Each test binary uses a part of the harness.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use amb_can::transport::{RxEvent, Transport};
use amb_emu::runtime::clock::ManualClock;
use amb_emu::runtime::sim_controller::{Peer, PeerConfig, PeerStats};
use amb_emu::runtime::writer::{Writer, Written};
use amb_emu::runtime::{Emulator, Io, Live, LoopConfig, Stop, Summary};
use amb_rig::config::{load_rig, Rig, Source};
use amb_rig::scenario::Scenario;

/// Not counted.
pub const NONE: usize = 0;
/// The loop's thread.
pub const LOOP: usize = 1;
/// The bus-timing thread.
pub const BUS: usize = 2;

static ALLOCATIONS: [AtomicUsize; 3] = [const { AtomicUsize::new(0) }; 3];
static EVENTS: [AtomicUsize; 3] = [const { AtomicUsize::new(0) }; 3];

thread_local! {
    static SLOT: Cell<usize> = const { Cell::new(NONE) };
}

fn slot() -> usize {
    // `try_with`: the allocator also runs while thread-locals are torn down.
    SLOT.try_with(|s| s.get()).unwrap_or(NONE)
}

struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS[slot()].fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS[slot()].fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts the calling thread's allocations and tracing events in `slot` from now on
/// ([`NONE`]: stops).
pub fn count_here(slot: usize) {
    SLOT.with(|s| s.set(slot));
}

/// Allocations counted in `slot` so far.
pub fn allocations(slot: usize) -> usize {
    ALLOCATIONS[slot].load(Ordering::SeqCst)
}

/// Tracing events and new spans counted in `slot` so far.
pub fn events(slot: usize) -> usize {
    EVENTS[slot].load(Ordering::SeqCst)
}

/// Counts the events and spans of counted threads.
struct CountEvents;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for CountEvents {
    fn on_event(&self, _: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        EVENTS[slot()].fetch_add(1, Ordering::SeqCst);
    }
    fn on_new_span(
        &self,
        _: &tracing::span::Attributes<'_>,
        _: &tracing::span::Id,
        _: tracing_subscriber::layer::Context<'_, S>,
    ) {
        EVENTS[slot()].fetch_add(1, Ordering::SeqCst);
    }
}

/// Installs, once per process, the global subscriber of `amb-hil`'s kind: the `fmt` layer at
/// every level (writing to a sink) and [`CountEvents`]. With it installed every `tracing` call
/// is enabled, so one on the loop thread would format its message — and be counted.
pub fn install_subscriber() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        use tracing_subscriber::layer::SubscriberExt;
        use tracing_subscriber::Layer;
        let subscriber = tracing_subscriber::registry()
            .with(
                tracing_subscriber::fmt::layer()
                    .with_writer(std::io::sink)
                    .with_filter(tracing_subscriber::filter::LevelFilter::TRACE),
            )
            .with(CountEvents);
        tracing::subscriber::set_global_default(subscriber).expect("one global subscriber");
    });
}

/// The loop rate of the RSM rig, Hz.
pub const RATE_HZ: f64 = 5000.0;
/// Periods before counting starts.
pub const WARM_UP: u64 = 200;
/// Counted periods (0.04 … 0.84 s).
pub const COUNTED: u64 = 4000;

/// At rest on the touchdown bearings, lifting off at 5 Hz; the controller is lost from 0.3 s
/// for 50 ms (the watchdog trips 20 ms later; the trip is latched, the controller re-arms and
/// lifts off again); the current limit of every amplifier drops to 2 A from 0.5 s for 0.1 s;
/// the upper x + coil is open from 0.7 s for 50 ms.
pub const SCENARIO: &str = "\
[scenario]
name = \"no-alloc\"
duration_s = 1.0
[speed]
start_hz = 5.0
[initial]
levitated = false
[[fault]]
kind = \"controller.loss\"
start_s = 0.3
duration_s = 0.05
[[fault]]
kind = \"amplifier.limit\"
target = \"all\"
start_s = 0.5
duration_s = 0.1
limit_a = 2.0
[[fault]]
kind = \"coil.open\"
target = \"coil.upper.x.plus\"
start_s = 0.7
duration_s = 0.05
";

/// The rig and the scenario of the counted run.
pub fn rig_and_scenario() -> (Rig, Scenario) {
    let sc = Scenario::from_source(&Source::inline("no-alloc.toml", SCENARIO)).unwrap();
    (rsm_rig(&sc.overrides), sc)
}

/// The project's rig, `hil/rsm.toml`, with `overrides`.
pub fn rsm_rig(overrides: &[amb_rig::config::Override]) -> Rig {
    load_rig(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
        overrides,
    )
    .unwrap()
}

/// What a counted run found.
pub struct Counted {
    /// Allocations on the loop's thread in the counted periods.
    pub allocations: usize,
    /// Tracing events and spans on the loop's thread in the counted periods.
    pub events: usize,
    pub summary: Summary,
    pub written: Written,
    pub peer: PeerStats,
}

/// Serves the controller until it has answered a sensor frame or `wait` passed (the frames
/// may still be on their way: vcan, the bus-timing thread).
fn serve(peer: &mut Peer, t: &mut dyn Transport, wait: Duration) {
    let until = Instant::now() + wait;
    loop {
        let mut answered = false;
        while let Some(ev) = t.try_recv() {
            if let RxEvent::Frame(f) = ev {
                answered |= peer.on_frame(&f.frame, t);
            }
        }
        let now = Instant::now();
        if answered || now >= until {
            return;
        }
        t.wait_readable((until - now).as_nanos() as u64);
    }
}

/// Runs the real-time branch on the manual clock (each sleep wakes 20 µs after its deadline)
/// for [`WARM_UP`] + [`COUNTED`] periods, the loop over `emulator`, the controller over
/// `controller` (answering each period's sensor frame, waiting for it up to `wait`),
/// telemetry and traffic to the writer thread; counts the loop thread's allocations and
/// tracing events over the last [`COUNTED`] periods.
pub fn counted_run(
    name: &str,
    emulator: &mut dyn Transport,
    controller: &mut dyn Transport,
    wait: Duration,
) -> Counted {
    install_subscriber();
    // The subscriber sees the loop thread: one event while counting is one counted.
    count_here(LOOP);
    let before = events(LOOP);
    tracing::trace!("counted");
    assert_eq!(events(LOOP), before + 1, "the counting layer is installed");
    count_here(NONE);

    let (rig, sc) = rig_and_scenario();
    let mut cfg = LoopConfig::new(RATE_HZ);
    // As `amb-hil run --scenario`: the drive follows the scenario's speed profile; real time
    // (the default pacing), overruns counted.
    cfg.speed_profile = Some(sc.clone());
    assert!(!cfg.pacing.is_lockstep());
    let mut emu = Emulator::new(&rig, &sc, cfg, name).unwrap();
    let mut peer = Peer::new(
        &rig,
        PeerConfig {
            lift_off: true,
            speed_profile: Some(sc.clone()),
            ..PeerConfig::default()
        },
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("amb-hil-{name}-{}", std::process::id()));
    let (mut sinks, writer) = Writer::start(&dir, &emu.telemetry_header(), name, 1 << 16).unwrap();
    let live = Live::default();
    let clock = ManualClock::new(1_000_000_000);
    let late = LateClock {
        inner: &clock,
        late_ns: 20_000,
    };
    let never = AtomicBool::new(false);
    let mut io = Io {
        transport: emulator,
        clock: &late,
        sinks: &mut sinks,
        live: &live,
        stop: &never,
    };
    emu.start(&mut io).unwrap();
    let (mut allocs, mut evs) = (0, 0);
    for k in 0..WARM_UP + COUNTED {
        serve(&mut peer, controller, wait);
        if k >= WARM_UP {
            let (a, e) = (allocations(LOOP), events(LOOP));
            count_here(LOOP);
            assert_eq!(emu.cycle(&mut io).unwrap(), Stop::No);
            count_here(NONE);
            allocs += allocations(LOOP) - a;
            evs += events(LOOP) - e;
        } else {
            assert_eq!(emu.cycle(&mut io).unwrap(), Stop::No);
        }
    }
    let summary = emu.summary(&late, &live);
    drop(sinks);
    let written = writer.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Counted {
        allocations: allocs,
        events: evs,
        summary,
        written,
        peer: peer.stats(),
    }
}

/// `warm_up` periods of `emu` uncounted, then `counted` periods counted as the loop's thread:
/// the allocations and trace events those made. Every period must go on (`Stop::No`).
pub fn counted_cycles(
    emu: &mut Emulator,
    io: &mut Io,
    warm_up: usize,
    counted: usize,
) -> (usize, usize) {
    for _ in 0..warm_up {
        assert_eq!(emu.cycle(io).unwrap(), Stop::No);
    }
    let (a0, e0) = (allocations(LOOP), events(LOOP));
    count_here(LOOP);
    for _ in 0..counted {
        assert_eq!(emu.cycle(io).unwrap(), Stop::No);
    }
    count_here(NONE);
    (allocations(LOOP) - a0, events(LOOP) - e0)
}

/// The manual clock, waking `late_ns` after each deadline (so the latency histogram and the
/// jitter in the status frames have something to record).
struct LateClock<'a> {
    inner: &'a ManualClock,
    late_ns: u64,
}

impl amb_emu::runtime::clock::Clock for LateClock<'_> {
    fn now_ns(&self) -> u64 {
        self.inner.now_ns()
    }
    fn sleep_until(&self, deadline_ns: u64) {
        self.inner.sleep_until(deadline_ns + self.late_ns);
    }
}

/// What every counted run must show: no allocation and no tracing call on the loop thread,
/// the real-time branch with its latency recorded, one trip (`command_timeout`) and its
/// release, the plant faults' starts and ends — all inside the counted window — the
/// controller's commands fresh in most periods, nothing dropped.
pub fn check(c: &Counted) {
    let s = &c.summary;
    let j = serde_json::to_value(s).unwrap();
    assert_eq!(
        c.allocations, 0,
        "allocations on the loop thread in {COUNTED} periods"
    );
    assert_eq!(
        c.events, 0,
        "tracing calls on the loop thread in {COUNTED} periods"
    );
    assert!(!s.lockstep);
    assert_eq!(s.steps, WARM_UP + COUNTED);
    assert_eq!(s.latency_us.count, WARM_UP + COUNTED);
    assert_eq!(s.latency_us.max, 20.0, "{j}");
    assert_eq!(s.watchdog_trips, 1, "{j}");
    let t = &j["supervision"]["trips"][0];
    assert_eq!(t["cause"], "command_timeout", "{j}");
    let window = WARM_UP..WARM_UP + COUNTED;
    let trip = t["step"].as_u64().unwrap();
    let released = t["released_step"].as_u64().expect("released");
    assert!(window.contains(&trip) && window.contains(&released), "{t}");
    assert_eq!(j["supervision"]["state_end"], "armed", "{j}");
    assert_eq!(c.peer.rearms, 1);
    // Controller loss on/off, current limit on/off, coil open on/off.
    let ev = j["faults"]["events"].as_array().unwrap();
    assert_eq!(ev.len(), 6, "{ev:?}");
    for e in ev {
        assert!(window.contains(&e["step"].as_u64().unwrap()), "{e}");
    }
    assert_eq!(s.telemetry_dropped, 0);
    assert_eq!(s.traffic_dropped, 0);
    assert_eq!(s.send_failures, 0);
    assert_eq!(c.written.telemetry_rows, WARM_UP + COUNTED);
    assert!(
        c.peer.answered >= WARM_UP + COUNTED - 10,
        "{}",
        c.peer.answered
    );
    assert!(s.frames_in > COUNTED);
    let ok = j["supervision"]["statuses"]["ok"].as_u64().unwrap();
    assert!(ok > COUNTED / 2, "{}", j["supervision"]["statuses"]);
}
