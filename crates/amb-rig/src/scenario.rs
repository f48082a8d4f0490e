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
//! [set]                         # overrides of rig values (dotted keys set one value;
//! "inner_damping.log_decrement" = 0.1    # a table value replaces the whole table:)
//! # "inner_damping" = { chi = 0.02, alpha = 1.5 }
//! [output]
//! decimation = 10               # one telemetry row every N steps
//! modal = false                 # add modal coordinates to the telemetry
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::config::overrides::{check_key, Origin, Override};
use crate::config::range::ranges;
use crate::config::Source;
use crate::{Error, Result};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    scenario: RawMeta,
    speed: Option<RawSpeed>,
    initial: Option<RawInitial>,
    /// Read from the document with its spans (see `overrides`); only checked to be there.
    #[serde(default)]
    set: Option<serde::de::IgnoredAny>,
    output: Option<RawOutput>,
    #[serde(default)]
    fault: Vec<crate::fault_spec::RawFault>,
    #[serde(default)]
    expect: Vec<crate::expect::RawExpect>,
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
    displacement_x: Option<Spanned<f64>>,
    displacement_y: Option<Spanned<f64>>,
    velocity_x: Option<Spanned<f64>>,
    velocity_y: Option<Spanned<f64>>,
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
    /// Rig overrides (dotted key, TOML value, line in the scenario), applied to the rig
    /// document before it is validated.
    pub overrides: Vec<Override>,
    /// One telemetry row every this many steps.
    pub decimation: usize,
    /// Include modal coordinates in the telemetry.
    pub modal_telemetry: bool,
    /// What goes wrong (`[[fault]]`; the emulator plays them, offline runs refuse them).
    pub faults: Vec<crate::fault_spec::FaultSpec>,
    /// What the run must show (`[[expect]]`), checked after it.
    pub expectations: Vec<crate::expect::Expectation>,
    /// The scenario file and the line of `duration_s`, for errors found when the scenario
    /// meets a rig (`None` for built-in scenarios).
    pub duration_at: Option<(PathBuf, usize)>,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        Self::from_source(&Source::read(&resolve(path)?)?)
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
            expectations: vec![],
            duration_at: None,
        }
    }

    /// Telemetry rows of a run at `rate_hz` (one every `decimation` steps, plus the first).
    pub fn telemetry_rows(&self, rate_hz: f64) -> u64 {
        (self.duration_s * rate_hz).round() as u64 / self.decimation.max(1) as u64 + 1
    }

    /// Checks that a run at `rate_hz` keeps at most [`ranges::MAX_TELEMETRY_ROWS`] telemetry
    /// rows in memory; the error names the scenario's `duration_s`.
    pub fn check_memory(&self, rate_hz: f64) -> Result<()> {
        let rows = self.telemetry_rows(rate_hz);
        if rows <= ranges::MAX_TELEMETRY_ROWS {
            return Ok(());
        }
        let message = format!(
            "{} s at {} Hz with output.decimation {} is {rows} telemetry rows; at most {} \
             (raise output.decimation or shorten the run)",
            self.duration_s,
            rate_hz,
            self.decimation,
            ranges::MAX_TELEMETRY_ROWS
        );
        Err(match &self.duration_at {
            Some((file, line)) => Error::Config {
                file: file.clone(),
                line: *line,
                key: "scenario.duration_s".into(),
                message,
            },
            None => Error::Usage(format!("scenario {}: {message}", self.name)),
        })
    }

    /// Validates a scenario text.
    pub fn from_source(src: &Source) -> Result<Scenario> {
        let raw: RawScenario = src.parse()?;
        let d = &raw.scenario.duration_s;
        let duration_s = src.number(d, "scenario.duration_s", ranges::DURATION_S)?;
        let mut segments = Vec::new();
        let mut start_hz = 0.0;
        if let Some(speed) = &raw.speed {
            if let Some(s) = &speed.start_hz {
                start_hz = src.number(s, "speed.start_hz", ranges::SPEED_HZ)?;
            }
            for (i, seg) in speed.segment.iter().enumerate() {
                let key = |k: &str| format!("speed.segment[{i}].{k}");
                let rate = match &seg.rate_hz_per_s {
                    None => None,
                    Some(r) => Some(src.number(r, &key("rate_hz_per_s"), ranges::RAMP_HZ_PER_S)?),
                };
                segments.push(SpeedSegment {
                    to_hz: src.number(&seg.to_hz, &key("to_hz"), ranges::SPEED_HZ)?,
                    rate_hz_per_s: rate,
                    hold_s: src.number_or(&seg.hold_s, &key("hold_s"), 0.0, ranges::HOLD_S)?,
                });
            }
        }
        let mut initial_modes = Vec::new();
        let mut levitated = true;
        if let Some(init) = &raw.initial {
            levitated = init.levitated.unwrap_or(true);
            for (i, m) in init.mode.iter().enumerate() {
                let key = |k: &str| format!("initial.mode[{i}].{k}");
                let idx = src.integer(&m.index, &key("index"), ranges::MODES)?;
                let x = |v: &Option<Spanned<f64>>, k: &str, r| src.number_or(v, &key(k), 0.0, r);
                initial_modes.push(InitialMode {
                    mode: idx as usize - 1,
                    displacement_m: (
                        x(
                            &m.displacement_x,
                            "displacement_x",
                            ranges::MODAL_DISPLACEMENT_M,
                        )?,
                        x(
                            &m.displacement_y,
                            "displacement_y",
                            ranges::MODAL_DISPLACEMENT_M,
                        )?,
                    ),
                    velocity_m_s: (
                        x(&m.velocity_x, "velocity_x", ranges::MODAL_VELOCITY_M_S)?,
                        x(&m.velocity_y, "velocity_y", ranges::MODAL_VELOCITY_M_S)?,
                    ),
                });
            }
        }
        let overrides = match raw.set {
            None => Vec::new(),
            Some(_) => set_overrides(src)?,
        };
        let (decimation, modal_telemetry) = match &raw.output {
            None => (10, false),
            Some(o) => {
                let dec = match &o.decimation {
                    None => 10,
                    Some(v) => src.count(v, "output.decimation", ranges::DECIMATION)?,
                };
                (dec, o.modal.unwrap_or(false))
            }
        };
        let faults = crate::fault_spec::parse(src, &raw.fault)?;
        let name = raw.scenario.name.clone().unwrap_or_else(|| {
            src.path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into())
        });
        Ok(Scenario {
            name,
            description: raw.scenario.description.clone().unwrap_or_default(),
            duration_s,
            start_hz,
            segments,
            levitated,
            initial_modes,
            overrides,
            decimation,
            modal_telemetry,
            expectations: crate::expect::parse(
                src,
                &raw.expect,
                crate::expect::Subject::Scenario {
                    faults: &faults.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
                },
            )?,
            faults,
            duration_at: Some((src.path.clone(), src.line_of(d.span().start))),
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

/// The `[set]` table as overrides, each with its line. Dotted keys and `[set.x]` tables
/// name single values (`model.seed = 3`, `"inner_damping.log_decrement" = 0.1`, quoted keys
/// may hold dots and `[i]` indices); an inline-table value replaces the whole table
/// (`"inner_damping" = { chi = 0.02, alpha = 1.5 }`).
fn set_overrides(src: &Source) -> Result<Vec<Override>> {
    let doc = src.document()?;
    let mut out = Vec::new();
    if let Some(item) = doc.as_table().get("set") {
        match item {
            toml_edit::Item::Table(t) => {
                for (k, v) in t.iter() {
                    collect(src, k, v, &mut out)?;
                }
            }
            toml_edit::Item::Value(toml_edit::Value::InlineTable(t)) => {
                for (k, v) in t.iter() {
                    collect(src, k, &toml_edit::Item::Value(v.clone()), &mut out)?;
                }
            }
            _ => {
                return Err(src.error_at_offset(
                    item.span().map_or(0, |s| s.start),
                    "set",
                    "must be a table of rig keys",
                ))
            }
        }
    }
    Ok(out)
}

fn collect(src: &Source, key: &str, item: &toml_edit::Item, out: &mut Vec<Override>) -> Result<()> {
    match item {
        toml_edit::Item::Table(t) => {
            for (k, v) in t.iter() {
                collect(src, &format!("{key}.{k}"), v, out)?;
            }
            Ok(())
        }
        toml_edit::Item::Value(v) => {
            let span = v.span().unwrap_or(0..0);
            let line = src.line_of(span.start);
            let text = src.text.get(span.clone()).unwrap_or_default().trim();
            let origin = Origin::File {
                path: src.path.clone(),
                line,
            };
            let ov = Override {
                key: key.to_string(),
                text: text.to_string(),
                origin,
            };
            if let Err(m) = check_key(key) {
                return Err(ov.error("", &m));
            }
            out.push(ov);
            Ok(())
        }
        other => Err(src.error_at_offset(
            other.span().map_or(0, |s| s.start),
            &format!("set.{key}"),
            "an array of tables cannot be set; set its elements' keys (`key[i].name`)",
        )),
    }
}

/// Where the scenarios of a clone are, relative to its root.
pub const SCENARIO_DIR: &str = "hil/scenarios";

/// Where an installed binary's scenarios are, relative to the folder of the binary
/// (`hil/install`: `PREFIX/bin/amb-hil`, `PREFIX/share/amb-hil/scenarios`).
pub const INSTALLED_SCENARIO_DIR: &str = "../share/amb-hil/scenarios";

/// The file of `--scenario PATH`: the path itself when it exists, else a name looked up in
/// [`SCENARIO_DIR`] (`runup-0.1hz` → `hil/scenarios/runup-0.1hz.toml`), then in the installed
/// data folder ([`INSTALLED_SCENARIO_DIR`] beside the running binary), so that names work in
/// a clone and from any folder with an installed binary; if none has it, an error that lists
/// the scenarios there.
pub fn resolve(path: &Path) -> Result<std::path::PathBuf> {
    let installed = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.join(INSTALLED_SCENARIO_DIR)));
    let mut dirs = vec![std::path::PathBuf::from(SCENARIO_DIR)];
    dirs.extend(installed);
    resolve_in(path, &dirs)
}

/// [`resolve`] with the folders searched for a name, in order.
pub fn resolve_in(path: &Path, dirs: &[std::path::PathBuf]) -> Result<std::path::PathBuf> {
    if path.exists() {
        return Ok(path.to_path_buf());
    }
    if let Some(name) = path.file_name().and_then(|n| n.to_str()) {
        // A name may hold dots (`runup-0.1hz`): `.toml` is appended, never put in place of
        // what follows the last dot.
        let name = if name.ends_with(".toml") {
            name.to_string()
        } else {
            format!("{name}.toml")
        };
        if let Some(file) = dirs.iter().map(|d| d.join(&name)).find(|f| f.is_file()) {
            return Ok(file);
        }
    }
    // The names of the first folder that has any (a clone's, else the installed ones).
    let listing = dirs.iter().find_map(|dir| {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let p = e.path();
                (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(str::to_string))?
            })
            .collect();
        names.sort();
        (!names.is_empty()).then_some((dir, names))
    });
    let message = match listing {
        None => "no such scenario file".to_string(),
        Some((dir, names)) => format!(
            "no such scenario file, nor one of that name in {}/ ({})",
            dir.display(),
            names.join(", ")
        ),
    };
    // A scenario that is not there is a configuration error (exit 2), like a wrong one.
    Err(Error::Usage(format!("{}: {message}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_is_found_in_the_first_folder_that_has_it() {
        let root = std::env::temp_dir().join(format!("amb-hil-resolve-{}", std::process::id()));
        let (clone, installed) = (root.join("clone"), root.join("installed"));
        std::fs::create_dir_all(&clone).unwrap();
        std::fs::create_dir_all(&installed).unwrap();
        std::fs::write(clone.join("a-0.1hz.toml"), "").unwrap();
        std::fs::write(installed.join("a-0.1hz.toml"), "").unwrap();
        std::fs::write(installed.join("b.toml"), "").unwrap();
        let dirs = [root.join("nowhere"), clone.clone(), installed.clone()];
        let found = |n: &str| resolve_in(Path::new(n), &dirs).unwrap();
        assert_eq!(
            found("a-0.1hz"),
            clone.join("a-0.1hz.toml"),
            "the dot stays"
        );
        assert_eq!(
            found("b"),
            installed.join("b.toml"),
            "the installed folder next"
        );
        assert_eq!(found("b.toml"), installed.join("b.toml"));
        let e = resolve_in(Path::new("c"), &dirs).unwrap_err();
        assert!(
            matches!(e, Error::Usage(_)),
            "a missing scenario is a usage error"
        );
        let e = e.to_string();
        assert!(
            e.contains("c: no such scenario file") && e.contains("(a-0.1hz)"),
            "{e}"
        );
        let e = resolve_in(Path::new("c"), &[root.join("nowhere")]).unwrap_err();
        assert!(e.to_string().ends_with("c: no such scenario file"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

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
