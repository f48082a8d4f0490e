//! `amb-hil run`: the emulator loop against a controller on a CAN interface (or the
//! in-process loopback, with nobody answering: timing figures only). Real-time by default
//! (absolute deadlines); `--lockstep` for virtual time.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use clap::Args;

use crate::can::bus_timing::PacedBus;
use crate::can::transport::{loopback_pair, SocketCan, Transport};
use crate::config::load_rig;
use crate::config::Rig;
use crate::runtime::clock::{MonotonicClock, OverrunPolicy};
use crate::runtime::notify::NoNotifier;
use crate::runtime::rt::{self, RtSetup};
use crate::runtime::writer::{Sinks, Writer};
use crate::runtime::{service, Emulator, Live, LoopConfig, SafeState, Summary};
use crate::sim::Scenario;
use crate::{Error, Result};

/// Arguments of `amb-hil run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Rig file (TOML) with a [can] section.
    #[arg(long)]
    pub rig: PathBuf,
    /// CAN interface (`can0`, `vcan0`, …) or `loopback` (in-process, no controller); default:
    /// the rig's `[can] interface`.
    #[arg(long)]
    pub iface: Option<String>,
    /// Loop rate, Hz (default: the rig's `[loop] rate_hz`).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Simulated duration, s (default: the scenario's, else until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Scenario (initial state, rig overrides, speed profile the drive follows instead of the
    /// controller's DRIVE_CMD).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Without a scenario: start levitated and centred (default: at rest on the touchdown
    /// bearings; the controller lifts off).
    #[arg(long)]
    pub levitated: bool,
    /// Lock-step (virtual time): one step per matching controller answer.
    #[arg(long)]
    pub lockstep: bool,
    /// Lock-step: wait this long for an answer before stepping anyway (counted), ms.
    #[arg(long, default_value_t = 100.0)]
    pub lockstep_timeout_ms: f64,
    /// Lock-step: wait this long for the controller's first answer, s.
    #[arg(long, default_value_t = 10.0)]
    pub peer_wait_s: f64,
    /// SCHED_FIFO priority of the loop thread (1–99; also locks memory).
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Pin the loop thread to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Refuse to run when the real-time set-up is not permitted.
    #[arg(long)]
    pub require_rt: bool,
    /// Overrun policy: count, skip, abort:N.
    #[arg(long, default_value = "count")]
    pub overrun: OverrunPolicy,
    /// Watchdog: trip when no valid command frame came for this long of loop time, ms (0: off).
    #[arg(long, default_value_t = 20.0)]
    pub watchdog_ms: f64,
    /// Safe state of a trip: zero (control and bias 0) or hold-bias (control 0).
    #[arg(long, default_value = "zero")]
    pub safe_state: SafeState,
    /// Crossover frequency for the phase cost of the loop delay, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub crossover_hz: f64,
    /// Folder for telemetry.csv and traffic.log (candump -l).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// One telemetry row every this many steps.
    #[arg(long, default_value_t = 1)]
    pub telemetry_every: u64,
    /// Write the summary JSON here too.
    #[arg(long)]
    pub summary: Option<PathBuf>,
}

/// Opens `iface` for the emulator (receive filter: the command ids). `loopback` gives an
/// in-process pair; its other end is returned to be kept (or served) by the caller.
pub fn open_transport(
    rig: &Rig,
    iface: &str,
    ids: &[(u32, bool)],
) -> Result<(
    Box<dyn Transport + Send>,
    Option<crate::can::transport::Loopback>,
)> {
    let can = rig.can.as_ref().ok_or_else(|| Error::Config {
        file: rig.path.clone(),
        line: 0,
        key: "can".into(),
        message: "missing: a run over CAN needs a [can] section".into(),
    })?;
    if iface == "loopback" {
        if can.bus_timing {
            tracing::warn!("[can] bus_timing applies to CAN interfaces, not to the loopback");
        }
        let (a, b) = loopback_pair(4096);
        return Ok((Box::new(a), Some(b)));
    }
    let open = |ids: &[(u32, bool)], errors: bool| {
        SocketCan::open(iface, can.fd, Some(ids), errors).map_err(|e| Error::Interface {
            iface: iface.to_string(),
            message: format!(
                "cannot open: {e} (is it up? `hil/vcan-test` or `ip link set {iface} up`)"
            ),
        })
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

/// Writes the summary JSON to stdout and, when asked, to `path`.
///
/// The file comes first, so a closed or full stdout cannot lose it; a stdout that cannot take
/// the text is said once on stderr, never a panic.
pub fn report(summary: &Summary, path: Option<&Path>) -> Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(|e| Error::json("summary", e))?;
    if let Some(p) = path {
        std::fs::write(p, format!("{text}\n")).map_err(|e| Error::io(p, e))?;
    }
    crate::cli::print_stdout(&text);
    Ok(())
}

/// Runs the command.
pub fn run(args: &RunArgs) -> Result<()> {
    let scenario = match &args.scenario {
        Some(p) => Some(Scenario::load(p)?),
        None => None,
    };
    let rig = load_rig(
        &args.rig,
        scenario.as_ref().map_or(&[][..], |s| &s.overrides[..]),
    )?;
    let rate = args.rate.unwrap_or(rig.loop_rate_hz);
    if !(rate.is_finite() && rate > 0.0 && rate <= 100_000.0) {
        return Err(Error::Usage(format!(
            "--rate {rate}: not 0 < rate ≤ 100000 Hz"
        )));
    }
    let duration = args.duration.or(scenario.as_ref().map(|s| s.duration_s));
    if let Some(d) = duration.filter(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(Error::Usage(format!(
            "--duration {d}: not a positive number of seconds"
        )));
    }
    let mut init = scenario
        .clone()
        .unwrap_or_else(|| Scenario::constant("run", 0.0, duration.unwrap_or(1.0)));
    if args.scenario.is_none() {
        init.levitated = args.levitated;
    }
    let mut cfg = LoopConfig::new(rate);
    cfg.steps = duration.map_or(0, |d| (d * rate).round() as u64);
    cfg.lockstep = args.lockstep;
    cfg.lockstep_timeout_ns = (args.lockstep_timeout_ms * 1e6) as u64;
    cfg.peer_wait_ns = (args.peer_wait_s * 1e9) as u64;
    cfg.watchdog_steps = (args.watchdog_ms * 1e-3 * rate).round() as u64;
    cfg.safe_state = args.safe_state;
    cfg.overrun = args.overrun;
    cfg.crossover_hz = args.crossover_hz;
    cfg.speed_profile = scenario;
    cfg.telemetry_every = args.telemetry_every.max(1);
    let iface = args
        .iface
        .clone()
        .or_else(|| rig.can.as_ref().map(|c| c.interface.clone()))
        .unwrap_or_else(|| "vcan0".into());
    let setup = RtSetup {
        priority: args.rt_priority,
        cpu: args.cpu,
        lock_memory: args.rt_priority.is_some(),
        require: args.require_rt,
    };
    let summary = run_emulator(&rig, &init, cfg, &iface, setup, args.log.as_deref())?;
    report(&summary, args.summary.as_deref())?;
    match summary.fault {
        Some(f) => Err(Error::Run(format!("the run stopped on a plant fault: {f}"))),
        None => Ok(()),
    }
}

/// Builds the emulator, opens `iface`, starts the writer (with `log`) and runs the loop on its
/// own thread under the tokio supervisor.
pub fn run_emulator(
    rig: &Rig,
    init: &Scenario,
    cfg: LoopConfig,
    iface: &str,
    setup: RtSetup,
    log: Option<&Path>,
) -> Result<Summary> {
    let rate = cfg.rate_hz;
    let mut emu = Emulator::new(rig, init, cfg, iface)?;
    let ids: Vec<(u32, bool)> = rig
        .can
        .as_ref()
        .map(|c| {
            c.mapping
                .rx
                .iter()
                .map(|m| (m.plan.id, m.plan.extended))
                .collect()
        })
        .unwrap_or_default();
    let (mut transport, other_end) = open_transport(rig, iface, &ids)?;
    // `loopback` without a controller: a slow reader empties the other end every 10 ms (off
    // the loop's thread) so the loop's sends do not fail once the ring is full.
    let sink_stop = Arc::new(AtomicBool::new(false));
    let sink = other_end.map(|mut end| {
        let stop = sink_stop.clone();
        std::thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(10));
                while end.try_recv().is_some() {}
            }
        })
    });
    let (mut sinks, writer) = match log {
        Some(dir) => {
            let (s, w) = Writer::start(dir, &emu.telemetry_header(), iface, 1 << 16)?;
            (s, Some(w))
        }
        None => (Sinks::default(), None),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let live = Arc::new(Live::default());
    let (stop_l, live_l) = (stop.clone(), live.clone());
    let result = service::supervise(
        move || {
            let (report, guard) = rt::apply(&setup)?;
            let r = emu.run(
                transport.as_mut(),
                &MonotonicClock,
                &mut sinks,
                &stop_l,
                &live_l,
            );
            drop(guard);
            drop(sinks);
            r.map(|mut s| {
                s.rt = report;
                s
            })
        },
        rate,
        stop,
        live,
        &NoNotifier,
    );
    sink_stop.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some(h) = sink {
        let _ = h.join();
    }
    if let Some(w) = writer {
        let written = w.finish()?;
        tracing::info!(
            rows = written.telemetry_rows,
            frames = written.traffic_lines,
            "wrote {}",
            written
                .files
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    result
}
