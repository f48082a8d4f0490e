//! The demo (`amb-hil demo`): the emulator and the simulated controller on one machine, no hardware: over
//! vcan0 where it is up, else over the in-process loopback of the same frames (two threads).
//! A lift-off from rest (coils off) and a short run-up on the embedded RSM rig,
//! in lock-step (`--realtime`: on absolute deadlines), with a summary and plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use amb_can::transport::iface_up;
use amb_emu::runtime::sim_controller::PeerConfig;
use amb_emu::runtime::{LoopConfig, Pacing, Summary};
use amb_emu::session::{Bus, Host, PanelSetup, ServiceHost, Session};
use amb_emu::telemetry::Table;
use amb_rig::builtin;
use amb_rig::config::{load_rig, Override};
use amb_rig::scenario::{Scenario, SpeedSegment};

use crate::plot::{Chart, Curve, Stroke, PALETTE};
use crate::{Error, Result};

/// What a demo is asked to do (`amb-hil demo`'s flags).
#[derive(Debug, Clone, Default)]
pub struct Demo {
    /// Output folder (created); None: [`default_out`].
    pub out: Option<PathBuf>,
    /// Rig file; None: the embedded RSM rig ([`builtin::RSM_RIG`]).
    pub rig: Option<PathBuf>,
    /// `auto` (vcan0 if up, else loopback), `loopback` or an interface name.
    pub iface: String,
    /// Real time instead of lock-step.
    pub realtime: bool,
    /// Run in real time until stopped (SIGINT, SIGTERM), with operator-started faults and no
    /// files but the summary: a run to watch on the panel.
    pub live: bool,
    /// The live panel (`--http`, and always with `live`).
    pub panel: Option<PanelSetup>,
}

/// The faults of `demo --live`, started and cleared from the panel (none starts by itself).
const LIVE_FAULTS: &str = r#"
[scenario]
name = "demo-live faults"
duration_s = 1.0

[[fault]]
name = "upper x offset 20 um"
kind = "sensor.offset"
target = "sensor.upper.x"
offset_m = 20e-6

[[fault]]
name = "lower noise burst 5 um rms"
kind = "sensor.noise"
target = "sensor.lower"
noise_m = 5e-6

[[fault]]
name = "upper x stuck at 0"
kind = "sensor.stuck"
target = "sensor.upper.x"
value_m = 0.0
"#;

/// What a demo left behind.
#[derive(Debug)]
pub struct Outcome {
    /// The loop's summary (also in `summary.json`).
    pub summary: Summary,
    /// The bus it ran on.
    pub iface: String,
    /// The output folder.
    pub out: PathBuf,
    /// Wall time of the whole demo, s.
    pub wall_s: f64,
    /// Frames the simulated controller answered.
    pub answered: u64,
    /// Telemetry rows written.
    pub telemetry_rows: u64,
    /// The pictures' file stems.
    pub plots: Vec<&'static str>,
    /// A `--live` demo (no telemetry, no pictures).
    pub live: bool,
}

impl Outcome {
    /// The line for people.
    pub fn text(&self) -> String {
        let s = &self.summary;
        if self.live {
            return format!(
                "demo --live over {}: {} steps ({:.1} s simulated) in {:.1} s wall; controller \
                 answered {} frames; touchdown contacts {}, watchdog trips {}\n  wrote {}: \
                 summary.json",
                self.iface,
                s.steps,
                s.simulated_s,
                self.wall_s,
                self.answered,
                s.touchdown_contacts,
                s.watchdog_trips,
                self.out.display(),
            );
        }
        format!(
            "demo: lift-off and run-up to 10 Hz over {}, {} steps ({:.1} s simulated) in \
             {:.1} s wall ({:.0} steps/s); controller answered {} frames; touchdown contacts {}, \
             watchdog trips {}\n  wrote {}: summary.json, telemetry.csv ({} rows), traffic.log, \
             pictures {} (PNG, SVG)",
            self.iface,
            s.steps,
            s.simulated_s,
            self.wall_s,
            s.steps_per_s,
            self.answered,
            s.touchdown_contacts,
            s.watchdog_trips,
            self.out.display(),
            self.telemetry_rows,
            self.plots.join(", ")
        )
    }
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

/// Runs the demo: the emulator and the simulated controller on one machine.
pub fn run(args: &Demo) -> Result<Outcome> {
    let wall = Instant::now();
    let out = &args.out.clone().unwrap_or_else(default_out);
    let rig_path = match &args.rig {
        Some(p) => p.clone(),
        None => builtin::materialize(&out.join("rig"))?,
    };
    let mut scenario = demo_scenario();
    if args.live {
        let src = amb_rig::config::Source::inline("demo --live faults", LIVE_FAULTS);
        scenario.faults = Scenario::from_source(&src)?.faults;
        scenario.name = "demo-live".into();
        scenario.description = "lift-off from rest, run-up to 10 Hz, held until stopped".into();
    }
    let rig = load_rig(&rig_path, &scenario.overrides)?;
    let iface = match args.iface.as_str() {
        "auto" if iface_up("vcan0") => "vcan0".to_string(),
        "auto" => "loopback".to_string(),
        other => other.to_string(),
    };
    let mut cfg = LoopConfig::new(rig.loop_rate_hz);
    if !args.realtime && !args.live {
        cfg.pacing = Pacing::LOCKSTEP;
    }
    // Live: no end of its own (0 steps: until stopped).
    cfg.steps = if args.live {
        0
    } else {
        (scenario.duration_s * rig.loop_rate_hz).round() as u64
    };
    tracing::info!(
        iface,
        "demo: emulator and simulated controller, {}, {} s simulated",
        if args.live {
            "real time until stopped"
        } else if args.realtime {
            "real time"
        } else {
            "lock-step"
        },
        scenario.duration_s
    );
    let mut session = Session::new(&rig, &scenario, cfg, Bus::named(&iface));
    session.controller = PeerConfig {
        lift_off: true,
        speed_profile: Some(scenario.clone()),
        ..PeerConfig::default()
    }
    .into();
    if args.live {
        // Watched, not recorded: an open-ended run would fill the disk with telemetry.
        session.host = Host::Service(ServiceHost::default());
    } else {
        session.log = Some(out.clone());
    }
    session.panel = args.panel.clone();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let outcome = session.run()?;
    let summary = outcome.summary;
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::json(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))?;
    let plots = if args.live {
        Vec::new()
    } else {
        plot(out, &out.join("telemetry.csv"))?
    };
    Ok(Outcome {
        summary,
        iface,
        out: out.clone(),
        wall_s: wall.elapsed().as_secs_f64(),
        answered: outcome.sim_controller.map_or(0, |p| p.answered),
        telemetry_rows: outcome.written.map_or(0, |w| w.telemetry_rows),
        plots,
        live: args.live,
    })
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
    let (names, cols) = Table::read(csv)?.into_columns();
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
