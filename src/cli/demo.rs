//! `amb-hil demo`: the emulator and the simulated controller on one machine, no hardware: over
//! vcan0 where it is up, else over the in-process loopback of the same frames (two threads).
//! A lift-off from rest (coils off) and a short run-up on the embedded RSM rig,
//! in lock-step (`--realtime`: on absolute deadlines), with a summary and plots.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;

use crate::can::transport::{SocketCan, Transport};
use crate::config::{load_rig, Override};
use crate::plot::{Chart, Curve, Stroke, PALETTE};
use crate::runtime::clock::MonotonicClock;
use crate::runtime::peer::{Peer, PeerConfig};
use crate::runtime::writer::Writer;
use crate::runtime::{Emulator, Live, LoopConfig};
use crate::sim::scenario::SpeedSegment;
use crate::sim::Scenario;
use crate::{Error, Result};

/// The RSM rig and its DBC, embedded: the demo runs on a fresh machine from the binary alone.
pub const RSM_RIG: &str = include_str!("../../hil/rsm.toml");
/// The DBC `hil/rsm.toml` refers to (`../dbc/amb-hil-fd.dbc`).
pub const RSM_DBC: &str = include_str!("../../dbc/amb-hil-fd.dbc");

/// Arguments of `amb-hil demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (created): summary.json, telemetry.csv, traffic.log, plots. Default:
    /// `amb-hil-demo` in the system's temporary folder (`$TMPDIR`, else `/tmp`), outside any
    /// source tree.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Rig file (default: the embedded RSM rig).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// `auto` (vcan0 if up, else loopback), `loopback` or an interface name.
    #[arg(long, default_value = "auto")]
    pub iface: String,
    /// Real time (absolute deadlines, the controller answering asynchronously) instead of
    /// lock-step; takes the scenario's 4 s of wall time.
    #[arg(long)]
    pub realtime: bool,
}

/// The demo's scenario: 1.5 s lift-off at standstill, run-up to 10 Hz at 5 Hz/s, 0.5 s hold.
pub fn demo_scenario() -> Scenario {
    let mut s = Scenario::constant("demo", 0.0, 4.0);
    s.description = "lift-off from rest, run-up to 10 Hz".into();
    s.levitated = false;
    s.segments = vec![
        SpeedSegment {
            to_hz: 0.0,
            rate_hz_per_s: None,
            hold_s: 1.5,
        },
        SpeedSegment {
            to_hz: 10.0,
            rate_hz_per_s: Some(5.0),
            hold_s: 0.5,
        },
    ];
    s.overrides = vec![Override::builtin(
        "demo scenario",
        "drive.max_acceleration_hz_per_s",
        &toml::Value::Float(5.0),
    )];
    s
}

/// The default output folder: `amb-hil-demo` in the temporary folder.
pub fn default_out() -> PathBuf {
    std::env::temp_dir().join("amb-hil-demo")
}

/// Whether interface `name` exists and is up (`/sys/class/net/NAME/flags`, IFF_UP).
pub(crate) fn iface_up(name: &str) -> bool {
    std::fs::read_to_string(format!("/sys/class/net/{name}/flags"))
        .ok()
        .and_then(|s| u32::from_str_radix(s.trim().trim_start_matches("0x"), 16).ok())
        .is_some_and(|f| f & 1 != 0)
}

fn materialize(out: &Path) -> Result<PathBuf> {
    let io = |p: &Path, e: std::io::Error| Error::io(p, e);
    let rig_dir = out.join("rig").join("hil");
    let dbc_dir = out.join("rig").join("dbc");
    for d in [&rig_dir, &dbc_dir] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let rig = rig_dir.join("rsm.toml");
    std::fs::write(&rig, RSM_RIG).map_err(|e| io(&rig, e))?;
    let dbc = dbc_dir.join("amb-hil-fd.dbc");
    std::fs::write(&dbc, RSM_DBC).map_err(|e| io(&dbc, e))?;
    Ok(rig)
}

/// Runs the command.
pub fn run(args: &DemoArgs) -> Result<()> {
    let wall = Instant::now();
    let out = &args.out.clone().unwrap_or_else(default_out);
    let rig_path = match &args.rig {
        Some(p) => p.clone(),
        None => materialize(out)?,
    };
    let scenario = demo_scenario();
    let rig = load_rig(&rig_path, &scenario.overrides)?;
    let iface = match args.iface.as_str() {
        "auto" if iface_up("vcan0") => "vcan0".to_string(),
        "auto" => "loopback".to_string(),
        other => other.to_string(),
    };
    let mut cfg = LoopConfig::new(rig.loop_rate_hz);
    if !args.realtime {
        cfg.pacing = crate::runtime::Pacing::LOCKSTEP;
    }
    cfg.steps = (scenario.duration_s * rig.loop_rate_hz).round() as u64;
    let mut emu = Emulator::new(&rig, &scenario, cfg, &iface)?;
    let mut peer = Peer::new(
        &rig,
        PeerConfig {
            lift_off: true,
            speed_profile: Some(scenario.clone()),
            ..PeerConfig::default()
        },
    )?;
    let can = rig.can.as_ref().expect("Emulator::new checked [can]");
    let (mut emu_t, mut peer_t): (Box<dyn Transport + Send>, Box<dyn Transport + Send>) =
        if iface == "loopback" {
            let (a, b) = crate::can::transport::loopback_pair(4096);
            (Box::new(a), Box::new(b))
        } else {
            let ids: Vec<(u32, bool)> = can
                .mapping
                .rx
                .iter()
                .map(|m| (m.plan.id, m.plan.extended))
                .collect();
            let open = |ids: &[(u32, bool)]| {
                SocketCan::open(&iface, can.fd, Some(ids), false)
                    .map_err(|e| crate::can::transport::open_error(&iface, &e))
            };
            (Box::new(open(&ids)?), Box::new(open(&peer.input_ids())?))
        };
    tracing::info!(
        iface,
        "demo: emulator and simulated controller, {}, {} s simulated",
        if args.realtime {
            "real time"
        } else {
            "lock-step"
        },
        scenario.duration_s
    );
    let (mut sinks, writer) = Writer::start(out, &emu.telemetry_header(), &iface, 1 << 16)?;
    let stop = Arc::new(AtomicBool::new(false));
    let peer_stop = stop.clone();
    let peer_thread = std::thread::Builder::new()
        .name("amb-hil-peer".into())
        .spawn(move || peer.serve(peer_t.as_mut(), &peer_stop, None, &mut |_| {}))
        .map_err(|e| Error::Run(format!("cannot start the peer thread: {e}")))?;
    let live = Live::default();
    let never = AtomicBool::new(false);
    let result = emu.run(&mut crate::runtime::Io {
        transport: emu_t.as_mut(),
        clock: &MonotonicClock,
        sinks: &mut sinks,
        live: &live,
        stop: &never,
    });
    stop.store(true, Ordering::Relaxed);
    let peer_stats = peer_thread
        .join()
        .map_err(|_| Error::Run("the peer thread panicked".into()))?;
    drop(sinks);
    let written = writer.finish()?;
    let summary = result?;
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))?;
    let plots = plot(out, &out.join("telemetry.csv"))?;
    if !super::quiet() {
        super::print_stdout(&format!(
            "demo: lift-off and run-up to 10 Hz over {iface}, {} steps ({:.1} s simulated) in \
             {:.1} s wall ({:.0} steps/s); controller answered {} frames; touchdown contacts {}, \
             watchdog trips {}\n  wrote {}: summary.json, telemetry.csv ({} rows), traffic.log, \
             pictures {} (PNG, SVG)",
            summary.steps,
            summary.simulated_s,
            wall.elapsed().as_secs_f64(),
            summary.steps_per_s,
            peer_stats.answered,
            summary.touchdown_contacts,
            summary.watchdog_trips,
            out.display(),
            written.telemetry_rows,
            plots.join(", ")
        ));
    }
    Ok(())
}

/// Reads a telemetry CSV back: header names (without units) and columns.
pub fn read_telemetry(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(|h| h.split(" [").next().unwrap_or(h).to_string())
        .collect();
    let mut cols = vec![Vec::new(); names.len()];
    for l in lines {
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.push(v.parse().unwrap_or(f64::NAN));
        }
    }
    Ok((names, cols))
}

/// A telemetry column's name for people: `sensor_upper_x` → "upper sensor, x",
/// `command_lower_y` → "lower AMB y, control", `bias_upper` → "upper AMB, bias",
/// `speed_command` → "speed command".
pub fn person_name(column: &str) -> String {
    let axis = |rest: &str| match rest.rsplit_once('_') {
        Some((place, axis)) => (place.replace('_', " "), format!(" {axis}")),
        None => (rest.replace('_', " "), String::new()),
    };
    if let Some(rest) = column.strip_prefix("sensor_") {
        let (place, axis) = axis(rest);
        return format!("{place} sensor,{axis}");
    }
    if let Some(rest) = column.strip_prefix("command_") {
        let (place, axis) = axis(rest);
        return format!("{place} AMB{axis}, control");
    }
    if let Some(rest) = column.strip_prefix("bias_") {
        return format!("{} AMB, bias", rest.replace('_', " "));
    }
    column.replace('_', " ")
}

/// The demo's pictures from its telemetry: displacement, currents, speed; returns the stems.
fn plot(out: &Path, csv: &Path) -> Result<Vec<&'static str>> {
    let (names, cols) = read_telemetry(csv)?;
    let col = |n: &str| names.iter().position(|h| h == n);
    let Some(ti) = col("time") else {
        return Ok(vec![]);
    };
    let curves = |prefix: &str, scale: f64, first_color: usize| -> Vec<Curve> {
        names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.starts_with(prefix))
            .enumerate()
            .map(|(k, (i, n))| {
                let pts = cols[ti]
                    .iter()
                    .zip(&cols[i])
                    .map(|(t, v)| (*t, v * scale))
                    .collect();
                Curve::line(
                    person_name(n),
                    PALETTE[(first_color + k) % PALETTE.len()],
                    pts,
                )
            })
            .collect()
    };
    let charts = [
        (
            "displacement",
            "Sensor displacement (lift-off, run-up)",
            "displacement [µm]",
            curves("sensor_", 1e6, 2),
        ),
        (
            "currents",
            "Control-current commands and bias",
            "current [A]",
            {
                let mut s = curves("command_", 1.0, 2);
                s.extend(curves("bias_", 1.0, 0));
                s
            },
        ),
        ("speed", "Rotor speed and speed command", "speed [Hz]", {
            let mut s = curves("speed", 1.0, 2);
            for c in s.iter_mut().skip(1) {
                c.stroke = Stroke::Dashed;
            }
            s
        }),
    ];
    let mut stems = Vec::new();
    for (stem, title, y, curves) in charts {
        Chart {
            title: title.into(),
            x_label: "time [s]".into(),
            y_label: y.into(),
            curves,
            ..Chart::default()
        }
        .write(out, stem)?;
        stems.push(stem);
    }
    Ok(stems)
}

#[cfg(test)]
mod tests {
    use super::person_name;

    /// Telemetry columns become names for people in the legends.
    #[test]
    fn columns_are_named_for_people() {
        assert_eq!(person_name("sensor_upper_x"), "upper sensor, x");
        assert_eq!(person_name("command_lower_y"), "lower AMB y, control");
        assert_eq!(person_name("bias_upper"), "upper AMB, bias");
        assert_eq!(person_name("speed_command"), "speed command");
    }
}
