//! Scenarios (`hil/scenarios/*.toml`): what a run does with a rig — speed profile, duration,
//! initial state, overrides of rig values, telemetry decimation and outputs.
//!
//! ```toml
//! [scenario]
//! name = "runup-0.1hz"
//! duration_s = 250.0
//! [speed]                       # piecewise: start, then segments in order
//! start_hz = 0.0
//! [[speed.segment]]
//! to_hz = 25.0
//! rate_hz_per_s = 0.1           # ramp at this rate (hold at to_hz afterwards)
//! [initial]
//! levitated = true              # start centred with bias on (false: lift off from rest)
//! [[initial.mode]]              # free-decay / whirl runs
//! index = 3                     # 1-based mode number
//! displacement_x = 1e-5         # m of modal coordinate
//! velocity_y = 0.0
//! [set]                         # overrides of rig values
//! "inner_damping.log_decrement" = 0.1
//! [output]
//! decimation = 10               # one telemetry row every N steps
//! modal = false                 # add modal coordinates to the telemetry
//! ```

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::config::Source;
use crate::Result;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    scenario: RawMeta,
    speed: Option<RawSpeed>,
    initial: Option<RawInitial>,
    #[serde(default)]
    set: toml::Table,
    output: Option<RawOutput>,
    #[serde(default)]
    fault: Vec<crate::faults::spec::RawFault>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeta {
    name: Option<String>,
    description: Option<String>,
    duration_s: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpeed {
    start_hz: Option<Spanned<f64>>,
    #[serde(default)]
    segment: Vec<RawSegment>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    to_hz: Spanned<f64>,
    rate_hz_per_s: Option<Spanned<f64>>,
    hold_s: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    levitated: Option<bool>,
    #[serde(default)]
    mode: Vec<RawMode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMode {
    index: Spanned<i64>,
    displacement_x: Option<f64>,
    displacement_y: Option<f64>,
    velocity_x: Option<f64>,
    velocity_y: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    decimation: Option<Spanned<i64>>,
    modal: Option<bool>,
}

/// One piece of the speed profile: ramp to `to_hz` at `rate_hz_per_s` (a step if None), then
/// hold there for `hold_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedSegment {
    /// Target speed, Hz.
    pub to_hz: f64,
    /// Ramp rate, Hz/s (None: jump).
    pub rate_hz_per_s: Option<f64>,
    /// Hold after reaching the target, s.
    pub hold_s: f64,
}

/// An initial modal state of one mode (both directions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialMode {
    /// 0-based mode index.
    pub mode: usize,
    /// (C₁, C₂) displacement, m.
    pub displacement_m: (f64, f64),
    /// (C₁', C₂') velocity, m/s.
    pub velocity_m_s: (f64, f64),
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (`[scenario] name` or the file stem).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Speed at t = 0, Hz.
    pub start_hz: f64,
    /// The speed profile after t = 0.
    pub segments: Vec<SpeedSegment>,
    /// Start levitated and centred (true) or at rest on the touchdown bearings, lifting off.
    pub levitated: bool,
    /// Initial modal states.
    pub initial_modes: Vec<InitialMode>,
    /// Rig overrides (dotted key, TOML value), applied before the rig is validated.
    pub overrides: Vec<(String, toml::Value)>,
    /// One telemetry row every this many steps.
    pub decimation: usize,
    /// Include modal coordinates in the telemetry.
    pub modal_telemetry: bool,
    /// What goes wrong (`[[fault]]`; the emulator plays them, offline runs refuse them).
    pub faults: Vec<crate::faults::FaultSpec>,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        Self::from_source(&Source::read(path)?)
    }

    /// A constant-speed scenario without a file (demos, tests).
    pub fn constant(name: &str, speed_hz: f64, duration_s: f64) -> Scenario {
        Scenario {
            name: name.into(),
            description: String::new(),
            duration_s,
            start_hz: speed_hz,
            segments: vec![],
            levitated: true,
            initial_modes: vec![],
            overrides: vec![],
            decimation: 10,
            modal_telemetry: false,
            faults: vec![],
        }
    }

    /// Validates a scenario text.
    pub fn from_source(src: &Source) -> Result<Scenario> {
        let raw: RawScenario = src.parse()?;
        let d = &raw.scenario.duration_s;
        if !(d.get_ref().is_finite() && *d.get_ref() > 0.0) {
            return Err(src.error_at(d, "scenario.duration_s", "must be a positive number"));
        }
        let mut segments = Vec::new();
        let mut start_hz = 0.0;
        if let Some(speed) = &raw.speed {
            if let Some(s) = &speed.start_hz {
                start_hz = finite(src, s, "speed.start_hz")?;
            }
            for (i, seg) in speed.segment.iter().enumerate() {
                let key = |k: &str| format!("speed.segment[{i}].{k}");
                let rate = match &seg.rate_hz_per_s {
                    None => None,
                    Some(r) if *r.get_ref() > 0.0 && r.get_ref().is_finite() => Some(*r.get_ref()),
                    Some(r) => {
                        return Err(src.error_at(r, &key("rate_hz_per_s"), "must be positive"))
                    }
                };
                let hold_s = match &seg.hold_s {
                    None => 0.0,
                    Some(h) if *h.get_ref() >= 0.0 && h.get_ref().is_finite() => *h.get_ref(),
                    Some(h) => return Err(src.error_at(h, &key("hold_s"), "must be ≥ 0")),
                };
                segments.push(SpeedSegment {
                    to_hz: finite(src, &seg.to_hz, &key("to_hz"))?,
                    rate_hz_per_s: rate,
                    hold_s,
                });
            }
        }
        let mut initial_modes = Vec::new();
        let mut levitated = true;
        if let Some(init) = &raw.initial {
            levitated = init.levitated.unwrap_or(true);
            for (i, m) in init.mode.iter().enumerate() {
                let idx = *m.index.get_ref();
                if idx < 1 {
                    return Err(src.error_at(
                        &m.index,
                        &format!("initial.mode[{i}].index"),
                        "modes count from 1",
                    ));
                }
                initial_modes.push(InitialMode {
                    mode: idx as usize - 1,
                    displacement_m: (
                        m.displacement_x.unwrap_or(0.0),
                        m.displacement_y.unwrap_or(0.0),
                    ),
                    velocity_m_s: (m.velocity_x.unwrap_or(0.0), m.velocity_y.unwrap_or(0.0)),
                });
            }
        }
        let mut overrides = Vec::new();
        flatten("", &raw.set, &mut overrides);
        let (decimation, modal_telemetry) = match &raw.output {
            None => (10, false),
            Some(o) => {
                let dec = match &o.decimation {
                    None => 10,
                    Some(v) if (1..=1_000_000).contains(v.get_ref()) => *v.get_ref() as usize,
                    Some(v) => {
                        return Err(src.error_at(v, "output.decimation", "must be 1 … 1000000"))
                    }
                };
                (dec, o.modal.unwrap_or(false))
            }
        };
        let name = raw.scenario.name.clone().unwrap_or_else(|| {
            src.path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into())
        });
        Ok(Scenario {
            name,
            description: raw.scenario.description.clone().unwrap_or_default(),
            duration_s: *d.get_ref(),
            start_hz,
            segments,
            levitated,
            initial_modes,
            overrides,
            decimation,
            modal_telemetry,
            faults: crate::faults::spec::parse(src, &raw.fault)?,
        })
    }

    /// Speed command at time `t_s`, Hz (piecewise: ramps and holds, then the last target).
    pub fn speed_hz(&self, t_s: f64) -> f64 {
        let mut t0 = 0.0;
        let mut f = self.start_hz;
        for s in &self.segments {
            let ramp = match s.rate_hz_per_s {
                None => 0.0,
                Some(r) => (s.to_hz - f).abs() / r,
            };
            if t_s < t0 + ramp {
                let r = s.rate_hz_per_s.unwrap_or(f64::INFINITY);
                return f + (s.to_hz - f).signum() * r * (t_s - t0);
            }
            t0 += ramp;
            f = s.to_hz;
            if t_s < t0 + s.hold_s {
                return f;
            }
            t0 += s.hold_s;
        }
        f
    }
}

/// `[set]` keys may be dotted TOML tables or quoted dotted strings; both become dotted keys.
fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten(&key, t, out),
            other => out.push((key, other.clone())),
        }
    }
}

fn finite(src: &Source, v: &Spanned<f64>, key: &str) -> Result<f64> {
    if v.get_ref().is_finite() {
        Ok(*v.get_ref())
    } else {
        Err(src.error_at(v, key, "must be a finite number"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_profile_ramps_and_holds() {
        let text = "[scenario]\nduration_s = 300\n[speed]\nstart_hz = 0\n[[speed.segment]]\nto_hz = 25\nrate_hz_per_s = 0.1\nhold_s = 10\n[[speed.segment]]\nto_hz = 5\nrate_hz_per_s = 1\n";
        let s = Scenario::from_source(&Source::inline("s.toml", text)).unwrap();
        assert_eq!(s.speed_hz(0.0), 0.0);
        assert!((s.speed_hz(100.0) - 10.0).abs() < 1e-12);
        assert_eq!(s.speed_hz(255.0), 25.0);
        assert!((s.speed_hz(262.0) - 23.0).abs() < 1e-12);
        assert_eq!(s.speed_hz(290.0), 5.0);
    }

    #[test]
    fn overrides_and_errors() {
        let text = "[scenario]\nduration_s = 1\n[set]\n\"inner_damping.log_decrement\" = 0.1\nmodel.seed = 3\n";
        let s = Scenario::from_source(&Source::inline("s.toml", text)).unwrap();
        assert_eq!(s.overrides.len(), 2);
        let bad = "[scenario]\nduration_s = -1\n";
        let e = Scenario::from_source(&Source::inline("s.toml", bad))
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml:2: scenario.duration_s"), "{e}");
    }
}
