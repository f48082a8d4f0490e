//! `amb-hil controller`: a process that behaves like AMB controller firmware on the rig's DBC
//! (`amb_emu::runtime::sim_controller::Peer`: the built-in law, lift-off, landing, re-arm;
//! `CTRL_LOOP`, `DRIVE_CMD` and `CTRL_HEARTBEAT` answering `EMU_LOOP`).

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use amb_can::transport::SocketCan;
use amb_emu::runtime::sim_controller::{Misbehaviour, Peer, PeerConfig};
use amb_rig::config::load_rig;
use amb_rig::scenario::Scenario;
use amb_rig::Result;

/// Arguments of `amb-hil controller`.
#[derive(Debug, Args)]
pub struct ControllerArgs {
    /// Rig file (TOML) with [can] and [controller] sections.
    #[arg(long)]
    pub rig: PathBuf,
    /// CAN interface (default: the rig's `[can] interface`).
    #[arg(long)]
    pub iface: Option<String>,
    /// Loop rate, Hz, of the control law (default: the rig's; must match the emulator's).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Computation time added before each answer, µs.
    #[arg(long, default_value_t = 0.0)]
    pub compute_delay_us: f64,
    /// Uniform random extra time 0 … J, µs.
    #[arg(long, default_value_t = 0.0)]
    pub jitter_us: f64,
    /// Lift off first: bias ramp from 0 (the rig's `lift_off_ramp_s`), then levitation.
    #[arg(long)]
    pub lift_off: bool,
    /// Land at this emulator time, s: control currents to zero, bias held until every
    /// touchdown bearing touches (at most 1 s), then ramped to zero (`runtime::peer`).
    #[arg(long, value_name = "S")]
    pub land_at_s: Option<f64>,
    /// Speed command profile (a scenario file's [speed]); default: 0 Hz, drive disabled.
    #[arg(long)]
    pub speed_profile: Option<PathBuf>,
    /// Exit when no frame came for this long after the first one, s (0: never).
    #[arg(long, default_value_t = 0.0)]
    pub idle_exit_s: f64,
    /// Print `answered N` on stdout every N answers (0: never).
    #[arg(long, default_value_t = 0)]
    pub progress_every: u64,
    /// Do not re-arm after the emulator's safe state (ignore its status frame).
    #[arg(long)]
    pub no_rearm: bool,
    /// Rehearsal: after N answers, retransmit the last loop command unchanged (a frozen
    /// controller).
    #[arg(long, value_name = "N")]
    pub freeze_after: Option<u64>,
    /// Rehearsal: after N answers, stop sending the heartbeat.
    #[arg(long, value_name = "N")]
    pub heartbeat_stop_after: Option<u64>,
    /// Rehearsal: send the slow frames (drive, heartbeat) as classic CAN frames.
    #[arg(long)]
    pub classic_slow_frames: bool,
    /// Rehearsal: send the slow frames with a wrong CRC.
    #[arg(long)]
    pub bad_crc_slow_frames: bool,
}

/// Runs the command.
pub fn run(args: &ControllerArgs) -> Result<()> {
    let mut rig = load_rig(&args.rig, &[])?;
    if let Some(r) = args.rate {
        rig = rig.with_loop_rate(r, "--rate")?;
    }
    let speed_profile = match &args.speed_profile {
        Some(p) => Some(Scenario::load(p)?),
        None => None,
    };
    let cfg = PeerConfig {
        compute_delay_ns: (args.compute_delay_us * 1e3) as u64,
        jitter_ns: (args.jitter_us * 1e3) as u64,
        lift_off: args.lift_off,
        speed_profile,
        no_rearm: args.no_rearm,
        misbehave: Misbehaviour {
            freeze_after: args.freeze_after,
            heartbeat_stop_after: args.heartbeat_stop_after,
            classic_slow_frames: args.classic_slow_frames,
            bad_crc_slow_frames: args.bad_crc_slow_frames,
            ..Misbehaviour::default()
        },
    };
    let mut peer = Peer::new(&rig, cfg)?;
    if let Some(t) = args.land_at_s {
        if !(t.is_finite() && t >= 0.0) {
            return Err(amb_rig::Error::Usage(format!(
                "--land-at-s {t}: not a time ≥ 0 s"
            )));
        }
        peer.land_at((t * rig.loop_rate_hz).round() as u64);
    }
    let can = rig.can.as_ref().expect("Peer::new checked [can]");
    let iface = args.iface.clone().unwrap_or_else(|| can.interface.clone());
    let mut t = SocketCan::open(&iface, can.fd, Some(&peer.input_ids()), false)
        .map_err(|e| amb_can::transport::open_error(&iface, &e))?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // The peer has no tokio runtime: a plain flag handler via signal-safe atomics.
        signal_flag(sig, stop.clone());
    }
    tracing::info!(
        iface,
        lift_off = args.lift_off,
        "controller peer: waiting for sensor frames"
    );
    let every = args.progress_every;
    let idle = (args.idle_exit_s > 0.0).then(|| Duration::from_secs_f64(args.idle_exit_s));
    let rate = rig.loop_rate_hz;
    let mut said = false;
    let stats = peer.serve(&mut t, &stop, idle, &mut |s| {
        if s.rate_mismatch > 0 && !said {
            said = true;
            tracing::error!(
                "rate mismatch: the emulator runs at {} Hz (EMU_STATUS LoopRate), this \
                 controller's law is designed for {rate} Hz: not controlling (heartbeat state 4 \
                 fault); start both at one rate (`--rate`)",
                s.emulator_rate_hz
            );
        }
        if every > 0 && s.answered % every == 0 {
            let mut o = std::io::stdout().lock();
            let _ = writeln!(o, "answered {}", s.answered);
            let _ = o.flush();
        }
    });
    tracing::info!(
        answered = stats.answered,
        repeats = stats.repeats,
        sent = stats.sent,
        send_failures = stats.send_failures,
        rejected = stats.rejected,
        rearms = stats.rearms,
        rate_mismatch = stats.rate_mismatch,
        "controller peer stopped"
    );
    Ok(())
}

static STOP_FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

extern "C" fn on_signal(_: libc::c_int) {
    if let Some(f) = STOP_FLAG.get() {
        f.store(true, Ordering::Relaxed);
    }
}

fn signal_flag(sig: libc::c_int, flag: Arc<AtomicBool>) {
    let _ = STOP_FLAG.set(flag);
    // SAFETY: the handler only stores to an atomic (async-signal-safe).
    unsafe {
        libc::signal(
            sig,
            on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t,
        );
    }
}
