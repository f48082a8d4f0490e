//! The emulator loop allocates nothing and calls no `tracing` after start-up: a counting
//! global allocator and a counting tracing layer (`tests/support/rt_no_alloc.rs`, counting
//! only on the loop's thread, so the peer thread and the writer may allocate; the `fmt`
//! subscriber installed at every level, so a `tracing` call would be live) check
//!
//! * thousands of lock-step periods over the in-process loopback, with a commissioning
//!   excitation on, the simulated controller answering in another thread (late, so the loop blocks in its wait every
//!   period) and telemetry plus traffic records going to the writer thread;
//! * the real-time branch on the manual clock through a supervision trip, its latched
//!   release and two plant faults, over the loopback;
//! * the same through the bus-timing model's thread (`PacedBus`), whose whole life is
//!   counted too;
//! * lock-step periods with the live panel serving (`--http`): the loop feeding its ring of
//!   decimated rows and reading its command ring, while four WebSocket clients stream and
//!   others poll `/api/status` and `/metrics` and start and clear a fault.
//!
//! The same counted run over SocketCAN is `tests/vcan_no_alloc.rs`.

#[path = "support/rt_no_alloc.rs"]
mod rt_no_alloc;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use amb_can::bus_timing::PacedBus;
use amb_can::transport::loopback_pair;
use amb_emu::runtime::clock::MonotonicClock;
use amb_emu::runtime::excitation::{Injection, Segment};
use amb_emu::runtime::sim_controller::{Peer, PeerConfig};
use amb_emu::runtime::writer::Writer;
use amb_emu::runtime::{Emulator, Io, Live, LoopConfig, Pacing};
use amb_rig::scenario::Scenario;
use rt_no_alloc::{allocations, count_here, counted_cycles, counted_run, BUS};

/// The counters are per slot, not per test: one test at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn the_loop_allocates_nothing_after_start_up() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    rt_no_alloc::install_subscriber();
    let rig = rt_no_alloc::rsm_rig(&[]);
    let mut scenario = Scenario::constant("no-alloc", 5.0, 1.0);
    scenario.levitated = false;
    let mut cfg = LoopConfig::new(rig.loop_rate_hz);
    cfg.pacing = Pacing::LOCKSTEP;
    let mut emu = Emulator::new(&rig, &scenario, cfg, "loopback").unwrap();
    // A commissioning excitation on two readings inside the counted window, two tables (a
    // period of a multisine or one stepped-sine frequency each; `runtime::excitation`): the
    // loop only indexes its preallocated tables.
    let seg = |reading, start_step, table| Segment {
        reading,
        start_step,
        len: 1200,
        table,
    };
    let table = |n: usize| -> Vec<f64> { (0..n).map(|i| 1e-6 * (0.1 * i as f64).sin()).collect() };
    emu.set_injection(
        Injection::new(
            vec![table(100), table(37)],
            vec![seg(0, 500, 0), seg(3, 1700, 1)],
        )
        .unwrap(),
    );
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
    let (n, ev) = counted_cycles(&mut emu, &mut io, 200, 3000);
    let s = emu.summary(&clock, &live);
    assert_eq!(emu.take_injection().unwrap().recorded(), 2400);
    stop.store(true, Ordering::Relaxed);
    let answered = peer_thread.join().unwrap().answered;
    drop(sinks);
    let written = writer.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(n, 0, "allocations in 3000 loop periods");
    assert_eq!(ev, 0, "tracing calls in 3000 loop periods");
    assert_eq!(s.steps, 3200);
    assert_eq!(s.lockstep_timeouts, 0);
    assert!(answered >= 3200, "the peer answered {answered} frames");
    assert_eq!(s.telemetry_dropped, 0);
    assert_eq!(written.telemetry_rows, 3200);
    assert!(written.traffic_lines > 6000);
}

/// The real-time branch (`Pacing::RealTime`, the default of `amb-hil run`) on the manual
/// clock over the loopback: 4000 counted periods with a watchdog trip, its latched release
/// by the controller's re-arm sequence, a current-limit and an open-coil fault, each start
/// and end inside the window (`rt_no_alloc::check`).
#[test]
fn the_real_time_branch_allocates_nothing_through_a_trip_its_release_and_plant_faults() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (mut a, mut b) = loopback_pair(1024);
    let c = counted_run("rt-loopback", &mut a, &mut b, Duration::ZERO);
    rt_no_alloc::check(&c);
}

/// The same run with the sends through the bus-timing model (`[can] bus_timing`, as
/// `amb-hil run` builds it: `PacedBus` receiving on the loop's end, delivering on a second
/// one) at the rig's 1 + 8 Mbit/s: the loop's `send` is a push onto the lock-free ring, and
/// the delivery thread allocates nothing in its whole life (counted from its first
/// instruction, by `PacedBus::spawn_with`). The controller waits for each sensor frame (its
/// 78.75 µs of wire time and the thread's poll) up to 50 ms.
#[test]
fn the_bus_timing_thread_and_the_loop_through_it_allocate_nothing() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (rig, _) = rt_no_alloc::rig_and_scenario();
    let rates = rig.can.as_ref().unwrap().bitrates();
    // Commands: controller → loop. Sensor frames: loop → bus thread → controller.
    let (rx, mut ctrl_tx) = loopback_pair(1024);
    let (wire, mut ctrl_rx) = loopback_pair(1024);
    let bus_allocs = allocations(BUS);
    let mut paced =
        PacedBus::spawn_with(rx, wire, rates, 256, || count_here(BUS)).expect("bus thread");
    let mut controller = Duplex {
        rx: &mut ctrl_rx,
        tx: &mut ctrl_tx,
    };
    let c = counted_run(
        "rt-paced",
        &mut paced,
        &mut controller,
        Duration::from_millis(50),
    );
    let timing = paced.finish();
    rt_no_alloc::check(&c);
    assert_eq!(
        allocations(BUS) - bus_allocs,
        0,
        "allocations on the bus thread"
    );
    assert_eq!(timing.queue_full, 0, "{timing:?}");
    assert_eq!(timing.delivered, c.summary.frames_out, "{timing:?}");
}

/// The controller's side of the paced bus: it reads what the bus thread delivered and
/// answers on the loop's receive pair.
struct Duplex<'a> {
    rx: &'a mut amb_can::transport::Loopback,
    tx: &'a mut amb_can::transport::Loopback,
}

impl amb_can::transport::Transport for Duplex<'_> {
    fn send(&mut self, frame: &amb_can::Frame) -> amb_can::transport::SendOutcome {
        self.tx.send(frame)
    }
    fn try_recv(&mut self) -> Option<amb_can::transport::RxEvent> {
        self.rx.try_recv()
    }
    fn stats(&self) -> amb_can::transport::TransportStats {
        self.rx.stats()
    }
    fn wait_readable(&mut self, timeout_ns: u64) -> bool {
        self.rx.wait_readable(timeout_ns)
    }
}

/// The loop with the live panel on: its ring of rows fed every 5th step, its command ring
/// read every period, while 4 WebSocket clients stream, a poller reads `/api/status` and
/// `/metrics`, and a fault is started and cleared through the API — 3000 counted lock-step
/// periods without an allocation or a `tracing` call on the loop's thread.
#[test]
fn the_loop_allocates_nothing_with_the_panel_serving_streaming_clients() {
    use amb_emu::panel::{self, PanelConfig, PanelServer, RigView};
    use amb_emu::runtime::operator;
    use futures_util::StreamExt;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    rt_no_alloc::install_subscriber();
    let rig = rt_no_alloc::rsm_rig(&[]);
    let src = amb_rig::config::Source::inline(
        "panel-no-alloc.toml",
        "[scenario]\nname = \"panel\"\nduration_s = 1.0\n[speed]\nstart_hz = 5.0\n\
         [initial]\nlevitated = true\n[[fault]]\nname = \"offset\"\nkind = \"sensor.offset\"\n\
         target = \"sensor.upper.x\"\noffset_m = 5e-6\n",
    );
    let scenario = Scenario::from_source(&src).unwrap();
    let mut cfg = LoopConfig::new(rig.loop_rate_hz);
    cfg.pacing = Pacing::LOCKSTEP;
    let mut emu = Emulator::new(&rig, &scenario, cfg, "loopback").unwrap();
    let mut peer = Peer::new(
        &rig,
        PeerConfig {
            speed_profile: Some(scenario.clone()),
            ..PeerConfig::default()
        },
    )
    .unwrap();
    let (mut a, mut b) = loopback_pair(1024);
    let live = Arc::new(Live::default());
    let (ring, feed) = rtrb::RingBuffer::new(panel::RING_ROWS);
    let mut sinks = amb_emu::runtime::writer::Sinks::default();
    sinks.attach_panel(ring, 5);
    let (rx, tx) = operator::channel(emu.fault_names(), live.clone(), rig.loop_rate_hz);
    emu.attach_operator(rx);
    let mut config = PanelConfig::parse("127.0.0.1:0", false).unwrap();
    config.token_dir =
        Some(std::env::temp_dir().join(format!("amb-hil-na-{}", std::process::id())));
    config.linger = Duration::ZERO;
    let view = RigView {
        rig: "rsm".into(),
        scenario: "panel".into(),
        interface: "2.0".into(),
        rate_hz: rig.loop_rate_hz,
        sample_hz: rig.loop_rate_hz / 5.0,
        clearance_m: None,
        zone_limits_m: Default::default(),
        sensors: vec![],
        bearings: vec![],
        touchdowns: vec![],
        channels: panel::channels_of(&emu.telemetry_header()),
        faults: emu.fault_names(),
        supervision: emu.supervision_view(),
        bitrates: emu.bitrates(),
    };
    let server = PanelServer::start(&config, view, live.clone(), Some(tx), feed).unwrap();
    let (addr, token) = (server.addr(), server.token().to_string());
    let stop = Arc::new(AtomicBool::new(false));
    let peer_stop = stop.clone();
    let peer_thread = std::thread::spawn(move || peer.serve(&mut b, &peer_stop, None, &mut |_| {}));
    // Four streaming clients, counting the rows they get.
    let client_stop = stop.clone();
    let clients = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let url = format!("ws://{addr}/api/stream?rate=60");
            let mut socks = Vec::new();
            for _ in 0..4 {
                socks.push(tokio_tungstenite::connect_async(&url).await.unwrap().0);
            }
            let mut rows = [0usize; 4];
            while !client_stop.load(Ordering::Relaxed) {
                for (k, s) in socks.iter_mut().enumerate() {
                    if let Ok(Some(Ok(m))) =
                        tokio::time::timeout(Duration::from_millis(20), s.next()).await
                    {
                        let v: serde_json::Value =
                            serde_json::from_str(m.to_text().unwrap_or("{}")).unwrap_or_default();
                        rows[k] += v["rows"].as_array().map_or(0, |r| r.len());
                    }
                }
            }
            rows
        })
    });
    let poll_stop = stop.clone();
    let poller = std::thread::spawn(move || {
        let ask = |m: &str, path: &str| {
            use std::io::{Read, Write};
            let mut s = std::net::TcpStream::connect(addr).unwrap();
            let auth = format!("Authorization: Bearer {token}\r\nContent-Length: 0\r\n");
            let extra = if m == "POST" { auth.as_str() } else { "" };
            write!(
                s,
                "{m} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{extra}\r\n"
            )
            .unwrap();
            let mut out = String::new();
            let _ = s.read_to_string(&mut out);
            out
        };
        let mut n = 0;
        while !poll_stop.load(Ordering::Relaxed) {
            assert!(ask("GET", "/api/status").starts_with("HTTP/1.1 200"));
            assert!(ask("GET", "/metrics").starts_with("HTTP/1.1 200"));
            let verb = if n % 2 == 0 { "start" } else { "clear" };
            assert!(ask("POST", &format!("/api/faults/0/{verb}")).starts_with("HTTP/1.1 202"));
            n += 1;
            std::thread::sleep(Duration::from_millis(5));
        }
        n
    });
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
    let (n, ev) = counted_cycles(&mut emu, &mut io, 500, 3000);
    let fault_events = live.fault_events.load(Ordering::Relaxed);
    stop.store(true, Ordering::Relaxed);
    let rows = clients.join().unwrap();
    let polls = poller.join().unwrap();
    peer_thread.join().unwrap();
    server.finish(None);
    assert_eq!(
        n, 0,
        "allocations in 3000 loop periods with the panel serving"
    );
    assert_eq!(ev, 0, "tracing calls in 3000 loop periods");
    assert!(
        rows.iter().all(|&r| r > 0),
        "every client streamed rows: {rows:?}"
    );
    assert!(
        polls > 0 && fault_events > 0,
        "{polls} polls, {fault_events} fault events"
    );
    assert_eq!(live.stream_dropped.load(Ordering::Relaxed), 0);
}
