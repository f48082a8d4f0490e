//! `amb-hil run`: the emulator loop against a controller on a CAN interface (or the
//! in-process loopback, with nobody answering: timing figures only). Real-time by default
//! (absolute deadlines); `--lockstep` for virtual time.

use std::path::{Path, PathBuf};

use clap::Args;

use amb_emu::runtime::clock::OverrunPolicy;
use amb_emu::runtime::operator::{self, OperatorSource};
use amb_emu::runtime::rt::RtSetup;
use amb_emu::runtime::writer::LogFigures;
use amb_emu::runtime::{LoopConfig, Pacing, Summary, SupervisionSettings, LOCKSTEP_TIMEOUT_NS};
use amb_emu::session::{Bus, Host, ServiceHost, Session};
use amb_emu::supervision::safe_state::SafeState;
use amb_emu::supervision::ReleasePolicy;
use amb_rig::config::load_rig;
use amb_rig::scenario::Scenario;
use amb_rig::{Error, Result};
use amb_studies::expect;
use amb_studies::junit::RunSuite;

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
    /// Without a scenario: start levitated and centred (default: at rest, coils off — a
    /// horizontal rotor on its touchdown bearings, a vertical one standing centred).
    #[arg(long)]
    pub levitated: bool,
    /// Lock-step (virtual time): each step waits for the controller's answer to its own frame
    /// (matched by the echoed counter), so the run repeats whatever the machine's load.
    #[arg(long)]
    pub lockstep: bool,
    /// Lock-step: a controller that has not answered for this long is taken for gone (counted
    /// in `lockstep_timeouts`; the loop then stops waiting until it answers again), ms
    /// [default: 1000].
    #[arg(long, requires = "lockstep")]
    pub lockstep_timeout_ms: Option<f64>,
    /// Lock-step: wait this long for the controller's first answer, s [default: 10].
    #[arg(long, requires = "lockstep")]
    pub peer_wait_s: Option<f64>,
    /// SCHED_FIFO priority of the loop thread (1–99; also locks memory).
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Pin the loop thread to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Refuse to run when the real-time set-up is not permitted.
    #[arg(long)]
    pub require_rt: bool,
    /// Real time: overrun policy count, skip or abort:N [default: count].
    #[arg(long, conflicts_with = "lockstep")]
    pub overrun: Option<OverrunPolicy>,
    /// Watchdog: trip when no fresh command frame came for this long of loop time, ms (0: off).
    #[arg(long, default_value_t = 20.0)]
    pub watchdog_ms: f64,
    /// A controller that never sends a fresh command trips after this long of loop time, s
    /// (0: never).
    #[arg(long, default_value_t = 2.0)]
    pub startup_grace_s: f64,
    /// The heartbeat counts as lost after this many missing heartbeat frames (0: not
    /// monitored).
    #[arg(long, default_value_t = 5)]
    pub heartbeat_missing: u32,
    /// Largest command counter step still fresh (1: no lost frame tolerated).
    #[arg(long, default_value_t = 3)]
    pub max_counter_delta: u32,
    /// Safe state of a trip: land (per orientation: control 0, then the bias ramps down once
    /// the rotor rests on its touchdown bearings), zero (every coil off at once) or hold-bias.
    #[arg(long, default_value = "land")]
    pub safe_state: SafeState,
    /// `land` on a vertical rotor: longest bias hold before the ramp, s.
    #[arg(long, default_value_t = 1.0)]
    pub land_hold_s: f64,
    /// `land`: duration of the bias ramp to zero, s.
    #[arg(long, default_value_t = 0.5)]
    pub bias_ramp_s: f64,
    /// Release of a trip: latched (until the controller reports `init` or the operator
    /// re-arms, then fresh commands) or auto (fresh commands).
    #[arg(long, default_value = "latched")]
    pub release: ReleasePolicy,
    /// Consecutive fresh commands that release a trip (or complete a re-arm).
    #[arg(long, default_value_t = 10)]
    pub rearm_frames: u32,
    /// Crossover frequency for the phase cost of the loop delay, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub crossover_hz: f64,
    /// Folder for telemetry.csv and traffic.log (candump -l).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// One telemetry row every this many steps (every step by default; a scenario's
    /// `[output] decimation` is `simulate`'s and does not apply here).
    #[arg(long, default_value_t = 1)]
    pub telemetry_every: u64,
    /// Write the summary JSON here too.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Run-time commands (start/clear a fault, rearm, trip, status): `stdin`, `socket`
    /// ($XDG_RUNTIME_DIR/amb-hil/<rig>.sock, owner only) or a socket path.
    #[arg(long, value_name = "stdin|socket|PATH")]
    pub control: Option<String>,
    /// Also write a JUnit XML report here (the run, and one case per `[[expect]]` of the
    /// scenario).
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    #[command(flatten)]
    pub http: super::HttpArgs,
}

/// The summary of `amb-hil run`: the loop's figures and, with `--log`, the writer's.
#[derive(Debug, serde::Serialize)]
struct RunOutput<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    log: Option<LogFigures>,
}

/// Writes the summary JSON to stdout and, when asked, to `path`.
///
/// The file comes first, so a closed or full stdout cannot lose it; a stdout that cannot take
/// the text is said once on stderr, never a panic.
pub fn report<S: serde::Serialize>(summary: &S, path: Option<&Path>) -> Result<()> {
    let text = serde_json::to_string_pretty(summary).map_err(|e| Error::json("summary", e))?;
    if let Some(p) = path {
        std::fs::write(p, format!("{text}\n")).map_err(|e| Error::io(p, e))?;
    }
    // A run's result is its summary file and exit status: a reader of stdout that went away
    // (`amb-hil run … | head`) is said once, not a SIGPIPE death with status 141.
    // SAFETY: changing one signal's disposition; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
    super::print_stdout(&text);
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
    let rig_rate = rig.loop_rate_hz;
    let rig = match args.rate {
        Some(r) => rig.with_loop_rate(r, "--rate")?,
        None => rig,
    };
    if (rig.loop_rate_hz - rig_rate).abs() > 1e-9 * rig_rate {
        tracing::warn!(
            "--rate {} Hz differs from the rig's {rig_rate} Hz: the rig's controller (`amb-hil \
             controller --rig {}`) assumes {rig_rate} Hz; a client must run at {} Hz \
             (EMU_STATUS LoopRate says so)",
            rig.loop_rate_hz,
            args.rig.display(),
            rig.loop_rate_hz
        );
    }
    let rate = rig.loop_rate_hz;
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
    expect::require_telemetry(&init.expectations, args.log.is_some())?;
    let mut cfg = LoopConfig::new(rate);
    cfg.steps = duration.map_or(0, |d| (d * rate).round() as u64);
    cfg.pacing = pacing(args)?;
    cfg.supervision = supervision(args)?;
    cfg.crossover_hz = flag("--crossover-hz", args.crossover_hz, "Hz", 0.001, 1e6)?;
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
    let control = args.control.as_deref().map(|c| match c {
        "stdin" => OperatorSource::Lines {
            commands: Box::new(std::io::BufReader::new(std::io::stdin())),
            answers: Box::new(std::io::stdout()),
        },
        "socket" => OperatorSource::Socket(operator::default_socket(&rig.name)),
        path => OperatorSource::Socket(PathBuf::from(path)),
    });
    if let Some(can) = &rig.can {
        tracing::info!(
            "interface: {}",
            amb_studies::check::interface_line(&rig, can, &iface, args.lockstep)
        );
    }
    let mut session = Session::new(&rig, &init, cfg, Bus::named(&iface));
    session.log = args.log.clone();
    session.panel = args.http.setup(false)?;
    session.host = Host::Service(ServiceHost {
        rt: setup,
        notify_systemd: true,
        operator: control,
    });
    let outcome = session.run()?;
    let (summary, written) = (outcome.summary, outcome.written);
    if let Some(w) = &written {
        tracing::info!(
            rows = w.telemetry_rows,
            frames = w.traffic_lines,
            rows_lost = w.telemetry_lost,
            frames_lost = w.traffic_lost,
            "wrote {}",
            w.files
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for note in summary.range_notes() {
        tracing::warn!("{note}");
    }
    let log = written.as_ref().map(|w| LogFigures::new(&summary, w));
    report(
        &RunOutput {
            summary: &summary,
            log: log.clone(),
        },
        args.summary.as_deref(),
    )?;
    let checks = expect::check_run(&init.expectations, &summary, args.log.as_deref())?;
    let summary_path = args
        .summary
        .as_ref()
        .map_or("stdout".to_string(), |p| p.display().to_string());
    expect::conclude(
        &RunSuite {
            scenario: &init.name,
            scenario_file: &args
                .scenario
                .as_ref()
                .map_or("--".to_string(), |p| p.display().to_string()),
            rig: &args.rig.display().to_string(),
            seed: rig.plant_config().map_or(0, |p| p.seed),
            repeatable: summary.repeatable(),
            completes: "the run completes",
            failure: summary
                .fault
                .map(|f| format!("the run stopped on a plant fault: {f}")),
            checks: &checks,
            system_out: format!("summary: {summary_path}"),
            time_s: summary.wall_s,
        },
        args.junit.as_deref(),
    )?;
    // A log that could not be written is an I/O error naming the file, after the summary.
    if let (Some(w), Some(log)) = (written, log) {
        if let (Some(p), Some(e)) = (w.error_path, w.error) {
            return Err(Error::io(
                p,
                std::io::Error::other(format!(
                    "{e} ({} telemetry rows and {} traffic records not written)",
                    log.telemetry_rows_not_written, log.traffic_records_not_written
                )),
            ));
        }
    }
    Ok(())
}

/// The pacing the flags ask for: lock-step with its timeout and first wait, or real time
/// with its overrun policy.
fn pacing(args: &RunArgs) -> Result<Pacing> {
    Ok(if args.lockstep {
        let timeout_ms = flag(
            "--lockstep-timeout-ms",
            args.lockstep_timeout_ms
                .unwrap_or(LOCKSTEP_TIMEOUT_NS as f64 / 1e6),
            "ms",
            0.01,
            600_000.0,
        )?;
        let wait_s = flag(
            "--peer-wait-s",
            args.peer_wait_s.unwrap_or(10.0),
            "s",
            0.001,
            86_400.0,
        )?;
        Pacing::LockStep {
            timeout_ns: (timeout_ms * 1e6) as u64,
            peer_wait_ns: (wait_s * 1e9) as u64,
        }
    } else {
        Pacing::RealTime {
            overrun: args.overrun.unwrap_or(OverrunPolicy::Count),
        }
    })
}

/// The supervision rules the flags set, in SI units.
fn supervision(args: &RunArgs) -> Result<SupervisionSettings> {
    Ok(SupervisionSettings {
        watchdog_s: flag("--watchdog-ms", args.watchdog_ms, "ms", 0.0, 60_000.0)? * 1e-3,
        startup_grace_s: flag(
            "--startup-grace-s",
            args.startup_grace_s,
            "s",
            0.0,
            86_400.0,
        )?,
        heartbeat_missing_frames: args.heartbeat_missing,
        max_counter_delta: args.max_counter_delta.max(1),
        safe_state: args.safe_state,
        land_hold_s: flag("--land-hold-s", args.land_hold_s, "s", 0.0, 3_600.0)?,
        bias_ramp_s: flag("--bias-ramp-s", args.bias_ramp_s, "s", 0.0, 3_600.0)?,
        release: args.release,
        rearm_frames: args.rearm_frames,
    })
}

/// A flag's number: finite and in `lo … hi` `unit`, else a usage error that says so.
fn flag(name: &str, v: f64, unit: &str, lo: f64, hi: f64) -> Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(Error::Usage(format!(
            "{name} {v}: not in {lo} … {hi} {unit}"
        )))
    }
}
