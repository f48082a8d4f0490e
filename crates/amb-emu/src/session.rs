//! The one wiring of a run. A [`Session`] takes the rig, the scenario, the loop settings, a
//! bus, a controller (the one under test on the bus, or the simulated one on a thread of this
//! process), the log folder and a host, builds the [`Emulator`], runs it and hands back what
//! the run left: the summary, what the writer wrote, the simulated controller's statistics.
//!
//! Every front end builds one: `run`, `demo`, `rehearse`, `commission`, the loop tests. A new
//! front end is a new way of filling a `Session`, never a copy of this wiring.
//!
//! Threads of a session: the loop (the calling thread with [`Host::InProcess`], its own thread
//! under the tokio supervisor with [`Host::Service`]), the writer (with a log), the simulated
//! controller (with [`ControllerSide::Simulated`]), a drain of the loopback's other end (the
//! loopback with nobody answering) and the operator's command threads (with an operator).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use amb_can::bus_timing::PacedBus;
use amb_can::transport::{loopback_pair, Loopback, SocketCan, Transport};
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;

use crate::panel::{self, PanelConfig, PanelServer, RigView, TouchdownView};
use crate::runtime::clock::MonotonicClock;
use crate::runtime::excitation::Injection;
use crate::runtime::notify::{NoNotifier, Notifier, SdNotifier};
use crate::runtime::operator::{self, OperatorServer, OperatorSource};
use crate::runtime::rt::{self, RtSetup};
use crate::runtime::service;
use crate::runtime::sim_controller::{Peer, PeerConfig, PeerStats};
use crate::runtime::writer::{Sinks, Writer, Written};
use crate::runtime::{Emulator, Io, Live, LoopConfig, Summary};
use crate::{Error, Result};

/// Telemetry and traffic rows the writer's rings hold by default (allocated once, at
/// start-up).
pub const LOG_RING_ROWS: usize = 1 << 16;

/// The bus a session runs on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Bus {
    /// The in-process loopback: the same frames, no kernel, no wire.
    Loopback,
    /// A SocketCAN interface (`can0`, `vcan0`, …).
    Can(String),
}

impl Bus {
    /// `loopback`, or an interface name.
    pub fn named(name: &str) -> Bus {
        match name {
            "loopback" => Bus::Loopback,
            other => Bus::Can(other.to_string()),
        }
    }

    /// The name as the command line and the traffic log give it.
    pub fn name(&self) -> &str {
        match self {
            Bus::Loopback => "loopback",
            Bus::Can(iface) => iface,
        }
    }
}

/// Who answers the emulator's frames.
#[derive(Debug, Clone)]
pub enum ControllerSide {
    /// The controller under test, on the bus; nothing in this process answers (on the
    /// loopback: nobody, and a drain thread empties the other end).
    External,
    /// The built-in controller on its own thread of this process, on the other end of the bus.
    Simulated(Box<SimulatedController>),
}

/// The simulated controller of a session.
#[derive(Debug, Clone, Default)]
pub struct SimulatedController {
    /// Its settings.
    pub config: PeerConfig,
    /// Land the rotor from this step on (control to zero, then the bias down).
    pub land_at_step: Option<u64>,
}

impl From<PeerConfig> for ControllerSide {
    fn from(config: PeerConfig) -> ControllerSide {
        ControllerSide::Simulated(Box::new(SimulatedController {
            config,
            land_at_step: None,
        }))
    }
}

/// Where the loop runs.
pub enum Host {
    /// On the calling thread; the session's stop flag ends it.
    InProcess,
    /// On its own thread under the tokio supervisor: SIGINT and SIGTERM stop it, a status line
    /// once a second, systemd notification, real-time set-up and operator commands.
    Service(ServiceHost),
}

/// The settings of [`Host::Service`].
#[derive(Default)]
pub struct ServiceHost {
    /// Real-time set-up of the loop thread.
    pub rt: RtSetup,
    /// Tell systemd (`NOTIFY_SOCKET`): ready, watchdog pings, stopping.
    pub notify_systemd: bool,
    /// Operator commands (fault start/clear, re-arm, trip, status).
    pub operator: Option<OperatorSource>,
}

/// The live panel of a session (`--http`); one per front end, cloned into each of its
/// sessions (a rehearsal's runs share the address and the token).
#[derive(Clone)]
pub struct PanelSetup {
    /// Where and how it listens.
    pub config: PanelConfig,
    /// Called each time it listens: the front end shows its user the URL
    /// ([`PanelServer::url`], the command token in the fragment). The library never logs
    /// the token.
    pub announce: Arc<dyn Fn(&PanelServer) + Send + Sync>,
}

impl std::fmt::Debug for PanelSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PanelSetup")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// What a session leaves behind.
#[derive(Debug)]
pub struct Outcome {
    /// The loop's summary.
    pub summary: Summary,
    /// What the writer wrote (with a log folder); its I/O errors are in it, not an `Err`.
    pub written: Option<Written>,
    /// The simulated controller's statistics (with [`ControllerSide::Simulated`]).
    pub sim_controller: Option<PeerStats>,
    /// The excitation given with [`Session::injection`], with what it recorded.
    pub injection: Option<Injection>,
}

/// One run of the emulator, wired.
pub struct Session<'a> {
    /// The rig.
    pub rig: &'a Rig,
    /// The initial state, the faults and (with `loop_config.speed_profile`) the speed profile.
    pub scenario: &'a Scenario,
    /// Rate, length, pacing, supervision.
    pub loop_config: LoopConfig,
    /// The bus.
    pub bus: Bus,
    /// Who answers.
    pub controller: ControllerSide,
    /// Folder for `telemetry.csv` and `traffic.log` (None: nothing written).
    pub log: Option<PathBuf>,
    /// Rows the writer's rings hold (default [`LOG_RING_ROWS`]).
    pub log_ring_rows: usize,
    /// Where the loop runs.
    pub host: Host,
    /// A commissioning excitation added to the sensor readings.
    pub injection: Option<Injection>,
    /// Set from outside to stop the run at the next period (the service also sets it on a
    /// signal).
    pub stop: Arc<AtomicBool>,
    /// The live panel and its API (None: none).
    pub panel: Option<PanelSetup>,
}

impl<'a> Session<'a> {
    /// A session of `rig` in `scenario`'s initial state on `bus`, against the controller under
    /// test, in process, writing nothing.
    pub fn new(rig: &'a Rig, scenario: &'a Scenario, loop_config: LoopConfig, bus: Bus) -> Self {
        Session {
            rig,
            scenario,
            loop_config,
            bus,
            controller: ControllerSide::External,
            log: None,
            log_ring_rows: LOG_RING_ROWS,
            host: Host::InProcess,
            injection: None,
            stop: Arc::new(AtomicBool::new(false)),
            panel: None,
        }
    }

    /// Checks that the emulator can be built for this session (the rig's `[can]` mapping,
    /// the scenario's faults, the loop settings) without running anything.
    pub fn check(&self) -> Result<()> {
        self.emulator().map(drop)
    }

    fn emulator(&self) -> Result<Emulator> {
        Emulator::new(
            self.rig,
            self.scenario,
            self.loop_config.clone(),
            self.bus.name(),
        )
    }

    /// Runs the session to its end: the loop's steps, a stop, or an error.
    pub fn run(self) -> Result<Outcome> {
        if let Host::Service(ServiceHost {
            rt: RtSetup { cpu: Some(cpu), .. },
            ..
        }) = &self.host
        {
            // Every thread of the service side starts after this and keeps off the loop's
            // CPU (the loop thread then pins itself to it).
            rt::avoid_cpu(*cpu);
        }
        let mut emu = self.emulator()?;
        if let Some(inj) = self.injection {
            emu.set_injection(inj);
        }
        let live = Arc::new(Live::default());
        let rate = self.loop_config.rate_hz;
        let ids = emu.input_ids();
        let (mut transport, other_end) = open_transport(self.rig, self.bus.name(), &ids)?;
        let mut background = Background::default();
        match &self.controller {
            ControllerSide::External => {
                if let Some(end) = other_end {
                    background.drain(end);
                }
            }
            ControllerSide::Simulated(sim) => {
                let mut peer = Peer::new(self.rig, sim.config.clone())?;
                if let Some(step) = sim.land_at_step {
                    peer.land_at(step);
                }
                let peer_t: Box<dyn Transport + Send> = match other_end {
                    Some(end) => Box::new(end),
                    None => Box::new(open_peer(self.rig, self.bus.name(), &peer.input_ids())?),
                };
                background.serve(peer, peer_t)?;
            }
        }
        let (sinks, writer) = match &self.log {
            Some(dir) => {
                let (s, w) = Writer::start(
                    dir,
                    &emu.telemetry_header(),
                    self.bus.name(),
                    self.log_ring_rows,
                )?;
                (s, Some(w))
            }
            None => (Sinks::default(), None),
        };
        let mut sinks = sinks;
        let panel = match self.panel {
            Some(setup) => Some(start_panel(
                setup,
                rate,
                self.rig,
                self.scenario,
                &mut emu,
                &live,
                &mut sinks,
            )?),
            None => None,
        };
        let (result, injection) = match self.host {
            Host::InProcess => {
                let r = emu.run(&mut Io {
                    transport: transport.as_mut(),
                    clock: &MonotonicClock,
                    sinks: &mut sinks,
                    live: &live,
                    stop: &self.stop,
                });
                drop(sinks);
                (r, emu.take_injection())
            }
            Host::Service(host) => {
                let server = match host.operator {
                    Some(source) => {
                        let (rx, tx) = operator::channel(emu.fault_names(), live.clone(), rate);
                        emu.attach_operator(rx);
                        Some(OperatorServer::start(source, tx)?)
                    }
                    None => None,
                };
                let (inj_tx, inj_rx) = std::sync::mpsc::channel();
                let (stop_l, live_l, setup) = (self.stop.clone(), live.clone(), host.rt);
                let notifier: Box<dyn Notifier> = if host.notify_systemd {
                    Box::new(SdNotifier::from_env())
                } else {
                    Box::new(NoNotifier)
                };
                let r = service::supervise(
                    move || {
                        let (report, guard) = rt::apply(&setup)?;
                        let r = emu.run(&mut Io {
                            transport: transport.as_mut(),
                            clock: &MonotonicClock,
                            sinks: &mut sinks,
                            live: &live_l,
                            stop: &stop_l,
                        });
                        drop(guard);
                        drop(sinks);
                        let _ = inj_tx.send(emu.take_injection());
                        r.map(|mut s| {
                            s.rt = report;
                            s
                        })
                    },
                    rate,
                    self.stop.clone(),
                    live,
                    notifier.as_ref(),
                );
                if let Some(s) = server {
                    s.finish();
                }
                (r, inj_rx.try_recv().ok().flatten())
            }
        };
        if let Some(p) = panel {
            let summary = result
                .as_ref()
                .ok()
                .and_then(|s| serde_json::to_string(s).ok());
            p.finish(summary);
        }
        let sim_controller = background.finish()?;
        let written = match writer {
            Some(w) => Some(w.finish()?),
            None => None,
        };
        Ok(Outcome {
            summary: result?,
            written,
            sim_controller,
            injection,
        })
    }
}

/// Starts the panel of `setup`: the loop feeds it decimated rows and takes its commands.
fn start_panel(
    setup: PanelSetup,
    rate: f64,
    rig: &Rig,
    scenario: &Scenario,
    emu: &mut Emulator,
    live: &Arc<Live>,
    sinks: &mut Sinks,
) -> Result<PanelServer> {
    let every = (rate / panel::SAMPLE_HZ).round().max(1.0) as u64;
    let (ring, feed) = rtrb::RingBuffer::new(panel::RING_ROWS);
    sinks.attach_panel(ring, every);
    let (rx, tx) = operator::channel(emu.fault_names(), live.clone(), rate);
    emu.attach_operator(rx);
    let channels = panel::channels_of(&emu.telemetry_header());
    let stations = |prefix: &str| -> Vec<String> {
        channels
            .iter()
            .filter_map(|c| c.name.strip_prefix(prefix)?.strip_suffix("_x"))
            .map(str::to_string)
            .collect()
    };
    let touchdowns: Vec<TouchdownView> = rig
        .plant_config()?
        .touchdowns
        .iter()
        .map(|t| TouchdownView {
            station: t.station.clone(),
            clearance_m: t.element.clearance_m,
        })
        .collect();
    let clearance_m = touchdowns.iter().map(|t| t.clearance_m).reduce(f64::min);
    let zone_limits_m = clearance_m
        .map(|c| {
            ["A/B", "B/C", "C/D"]
                .iter()
                .zip(amb_rig::zones::VIBRATION_LIMITS)
                .map(|(n, f)| (n.to_string(), f * c))
                .collect()
        })
        .unwrap_or_default();
    let view = RigView {
        rig: rig.name.clone(),
        scenario: scenario.name.clone(),
        interface: format!(
            "{}.{}",
            amb_can::version::INTERFACE.major,
            amb_can::version::INTERFACE.minor
        ),
        rate_hz: rate,
        sample_hz: rate / every as f64,
        clearance_m,
        zone_limits_m,
        sensors: stations("sensor_"),
        bearings: stations("command_"),
        touchdowns,
        faults: emu.fault_names(),
        channels,
        supervision: emu.supervision_view(),
        bitrates: emu.bitrates(),
    };
    let server = PanelServer::start(&setup.config, view, live.clone(), Some(tx), feed)?;
    (setup.announce)(&server);
    Ok(server)
}

/// The session's helper threads besides the loop and the writer.
#[derive(Default)]
struct Background {
    stop: Arc<AtomicBool>,
    drain: Option<std::thread::JoinHandle<()>>,
    peer: Option<std::thread::JoinHandle<PeerStats>>,
}

impl Background {
    /// The loopback with nobody answering: a slow reader empties the other end every 10 ms
    /// (off the loop's thread) so the loop's sends do not fail once the ring is full.
    fn drain(&mut self, mut end: Loopback) {
        let stop = self.stop.clone();
        self.drain = Some(std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(10));
                while end.try_recv().is_some() {}
            }
        }));
    }

    /// The simulated controller on its own thread, on `t`.
    fn serve(&mut self, mut peer: Peer, mut t: Box<dyn Transport + Send>) -> Result<()> {
        let stop = self.stop.clone();
        let h = std::thread::Builder::new()
            .name("amb-hil-peer".into())
            .spawn(move || peer.serve(t.as_mut(), &stop, None, &mut |_| {}))
            .map_err(|e| Error::Run(format!("cannot start the simulated controller: {e}")))?;
        self.peer = Some(h);
        Ok(())
    }

    /// Stops and joins the threads; the simulated controller's statistics.
    fn finish(mut self) -> Result<Option<PeerStats>> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.drain.take() {
            let _ = h.join();
        }
        match self.peer.take() {
            Some(h) => h
                .join()
                .map(Some)
                .map_err(|_| Error::Run("the simulated controller's thread panicked".into())),
            None => Ok(None),
        }
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        // An early error return (the writer could not start, …) still ends the threads.
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Opens `iface` for the simulated controller (receive filter: the emulator's ids).
fn open_peer(rig: &Rig, iface: &str, ids: &[(u32, bool)]) -> Result<SocketCan> {
    let can = can_section(rig)?;
    SocketCan::open(iface, can.fd, Some(ids), false).map_err(|e| {
        let mut err = amb_can::transport::open_error(iface, &e);
        err.message = format!("cannot open for the simulated controller: {}", err.message);
        Error::from(err)
    })
}

fn can_section(rig: &Rig) -> Result<&amb_rig::config::CanConfig> {
    rig.can.as_ref().ok_or_else(|| Error::Config {
        file: rig.path.clone(),
        line: 0,
        key: "can".into(),
        message: "missing: a run over CAN needs a [can] section".into(),
    })
}

/// Opens `iface` for the emulator (receive filter: the command ids). `loopback` gives an
/// in-process pair; its other end is returned to be kept (or served) by the caller.
pub fn open_transport(
    rig: &Rig,
    iface: &str,
    ids: &[(u32, bool)],
) -> Result<(Box<dyn Transport + Send>, Option<Loopback>)> {
    let can = can_section(rig)?;
    if iface == "loopback" {
        if can.bus_timing {
            tracing::warn!("[can] bus_timing applies to CAN interfaces, not to the loopback");
        }
        let (a, b) = loopback_pair(4096);
        return Ok((Box::new(a), Some(b)));
    }
    let open = |ids: &[(u32, bool)], errors: bool| {
        SocketCan::open(iface, can.fd, Some(ids), errors)
            .map_err(|e| Error::from(amb_can::transport::open_error(iface, &e)))
    };
    let s = open(ids, true)?;
    if can.bus_timing {
        // Sends go through the bus timing model on its own thread and a second socket that
        // receives nothing; the loop's socket keeps receiving.
        let tx = open(&[], false)?;
        let paced = PacedBus::spawn(s, tx, can.bitrates(), 256)
            .map_err(|e| Error::Run(format!("bus timing model: {e}")))?;
        tracing::info!(
            "bus timing model on: sends take their wire time at {:?} bit/s",
            can.bitrates()
        );
        return Ok((Box::new(paced), None));
    }
    Ok((Box::new(s), None))
}
