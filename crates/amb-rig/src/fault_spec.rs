//! `[[fault]]` entries of a scenario file: what goes wrong, where, when and for how long —
//! validated into [`FaultSpec`]s (errors name the file, the line and the key).
//!
//! ```toml
//! [[fault]]
//! name = "upper x stuck"      # optional; default "<kind> <target>"
//! kind = "sensor.stuck"       # see FaultKind
//! target = "sensor.upper.x"   # what it acts on (kind-dependent)
//! start_s = 2.0               # or at_speed_hz = 15.0; neither: started at run time
//! duration_s = 0.5            # optional; absent: until cleared at run time, or the end
//! value_m = 0.0               # the kind's parameters
//! ```

use serde::Deserialize;
use toml::Spanned;

use amb_core::plant::imbalance::Unbalance;
use amb_core::plant::{AtStation, PlantConfig};
use amb_core::rotor::{ModalModel, StationKind};

use crate::config::Source;
use crate::{Error, Result};

/// Raw `[[fault]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFault {
    name: Option<String>,
    kind: Spanned<String>,
    target: Option<Spanned<String>>,
    start_s: Option<Spanned<f64>>,
    at_speed_hz: Option<Spanned<f64>>,
    duration_s: Option<Spanned<f64>>,
    value_m: Option<Spanned<f64>>,
    offset_m: Option<Spanned<f64>>,
    gain: Option<Spanned<f64>>,
    noise_m: Option<Spanned<f64>>,
    limit_m: Option<Spanned<f64>>,
    share: Option<Spanned<f64>>,
    periods: Option<Spanned<i64>>,
    jump: Option<Spanned<i64>>,
    id: Option<Spanned<i64>>,
    frames_per_period: Option<Spanned<i64>>,
    limit_a: Option<Spanned<f64>>,
    supply_scale: Option<Spanned<f64>>,
    magnitude_kg_m: Option<Spanned<f64>>,
    phase_deg: Option<Spanned<f64>>,
    force_n: Option<Spanned<f64>>,
    direction_deg: Option<Spanned<f64>>,
    amplitude_m_s2: Option<Spanned<f64>>,
    frequency_hz: Option<Spanned<f64>>,
    csv: Option<Spanned<String>>,
    seed: Option<u64>,
}

/// What goes wrong. Sensor kinds act on the readings the controller receives, bus kinds on
/// the frames the emulator sends, `controller.loss` on the frames it receives.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultKind {
    /// `sensor.stuck`: the reading is `value_m` whatever the rotor does.
    SensorStuck {
        /// The stuck-at reading, m.
        value_m: f64,
    },
    /// `sensor.offset`: the reading is off by `offset_m`.
    SensorOffset {
        /// Added to the reading, m.
        offset_m: f64,
    },
    /// `sensor.gain`: the reading is scaled by `gain` (1 = healthy).
    SensorGain {
        /// Factor.
        gain: f64,
    },
    /// `sensor.noise`: a burst of extra Gaussian noise of rms `noise_m`.
    SensorNoise {
        /// Standard deviation, m.
        noise_m: f64,
    },
    /// `sensor.dropout`: the reading is not updated (the last one repeats).
    SensorDropout,
    /// `sensor.saturation`: the reading clips at ±`limit_m`.
    SensorSaturation {
        /// Clip level, m.
        limit_m: f64,
    },
    /// `sensor.sign`: the reading's sign flips (a swapped connector).
    SensorSignFlip,
    /// `bus.drop`: a share of the target message's frames is not sent.
    BusDrop {
        /// Share dropped, 0 … 1 (seeded, reproducible).
        share: f64,
    },
    /// `bus.delay`: the target message's frames go out `periods` periods late.
    BusDelay {
        /// Delay, loop periods (1 … 64).
        periods: usize,
    },
    /// `bus.duplicate`: every frame of the target message is sent twice.
    BusDuplicate,
    /// `bus.counter`: the rolling counter of the target message jumps by `jump` (CRC
    /// resealed, so only the counter check sees it).
    BusCounter {
        /// Added to the counter.
        jump: u64,
    },
    /// `bus.crc`: the CRC byte of the target message's frames is wrong.
    BusCrc,
    /// `bus.stop`: the target message (or every message: target `all`) is not sent.
    BusStop,
    /// `bus.babble`: `frames_per_period` extra frames of id `id` with random payloads every
    /// period (a babbling node on the bus).
    BusBabble {
        /// CAN id (standard).
        id: u32,
        /// Frames per period (1 … 64).
        frames_per_period: usize,
    },
    /// `controller.loss`: the emulator ignores everything the controller sends.
    ControllerLoss,
    /// `coil.open`: one coil (target `coil.<b>.<x|y>.plus|minus`) carries no current.
    CoilOpen,
    /// `amplifier.dead`: the axis's amplifier (target `coil.<b>.<x|y>` or `coil.<b>`) drives
    /// nothing; its coils' currents freewheel to zero.
    AmplifierDead,
    /// `amplifier.limit`: the current limit drops to `limit_a`.
    CurrentLimit {
        /// The reduced limit, A.
        limit_a: f64,
    },
    /// `amplifier.sag`: the supply voltage drops to `supply_scale` of nominal.
    SupplySag {
        /// Share of the nominal supply voltage, 0 … 1.
        supply_scale: f64,
    },
    /// `rotor.unbalance`: an unbalance appears at a station (target `disk.<name>`,
    /// `bearing.<name>` or `sensor.<name>`): a part lost.
    Unbalance {
        /// Mass times eccentricity, kg·m.
        magnitude_kg_m: f64,
        /// Angular position on the rotor, rad.
        phase_rad: f64,
    },
    /// `rotor.impulse`: a force `force_n` at a station in the fixed-frame direction
    /// `direction_deg`, for the fault's duration (default one step): a shock.
    Impulse {
        /// Force while active, N.
        force_n: f64,
        /// Direction from x towards y, rad.
        direction_rad: f64,
    },
    /// `base.excitation`: the frame accelerates (a seismic load): a sine of `amplitude_m_s2`
    /// at `frequency_hz` in `direction_deg`, or a series from `csv` (columns: time s, ax, ay
    /// m/s²; linear between rows; the fault ends with the series).
    BaseExcitation {
        /// Sine: amplitude, m/s², frequency, Hz, direction, rad.
        sine: Option<(f64, f64, f64)>,
        /// Series: (t s, ax, ay), ascending in t.
        series: Vec<(f64, f64, f64)>,
    },
    /// `drive.trip`: the drive lets go of the rotor (no target): the speed command is
    /// ignored and the spin coasts down under the touchdown friction
    /// (`amb_core::plant::faults`, drive trip) — a real machine's drive trips with its
    /// bearings.
    DriveTrip,
    /// `touchdown.rub`: touchdown bearing `touchdown.<k>` is displaced by `offset_m` in the
    /// direction `direction_deg`, closing in on the orbit.
    Rub {
        /// Displacement of the catcher's centre, m.
        offset_m: f64,
        /// Direction from x towards y, rad.
        direction_rad: f64,
    },
}

impl FaultKind {
    /// The kind's name in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::SensorStuck { .. } => "sensor.stuck",
            FaultKind::SensorOffset { .. } => "sensor.offset",
            FaultKind::SensorGain { .. } => "sensor.gain",
            FaultKind::SensorNoise { .. } => "sensor.noise",
            FaultKind::SensorDropout => "sensor.dropout",
            FaultKind::SensorSaturation { .. } => "sensor.saturation",
            FaultKind::SensorSignFlip => "sensor.sign",
            FaultKind::BusDrop { .. } => "bus.drop",
            FaultKind::BusDelay { .. } => "bus.delay",
            FaultKind::BusDuplicate => "bus.duplicate",
            FaultKind::BusCounter { .. } => "bus.counter",
            FaultKind::BusCrc => "bus.crc",
            FaultKind::BusStop => "bus.stop",
            FaultKind::BusBabble { .. } => "bus.babble",
            FaultKind::ControllerLoss => "controller.loss",
            FaultKind::CoilOpen => "coil.open",
            FaultKind::AmplifierDead => "amplifier.dead",
            FaultKind::CurrentLimit { .. } => "amplifier.limit",
            FaultKind::SupplySag { .. } => "amplifier.sag",
            FaultKind::Unbalance { .. } => "rotor.unbalance",
            FaultKind::Impulse { .. } => "rotor.impulse",
            FaultKind::BaseExcitation { .. } => "base.excitation",
            FaultKind::DriveTrip => "drive.trip",
            FaultKind::Rub { .. } => "touchdown.rub",
        }
    }
}

/// When a fault starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trigger {
    /// At this simulated time, s.
    AtTime(f64),
    /// The first time the rotor speed reaches this, Hz.
    AtSpeed(f64),
    /// When the operator starts it at run time.
    Manual,
}

/// One validated `[[fault]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    /// Its name (for logs, the summary and run-time commands).
    pub name: String,
    /// What goes wrong.
    pub kind: FaultKind,
    /// What it acts on (`sensor.upper.x`, `EMU_LOOP`, …; empty when the kind needs none).
    pub target: String,
    /// When it starts.
    pub trigger: Trigger,
    /// How long it lasts, s (None: until cleared, or the end).
    pub duration_s: Option<f64>,
    /// Seed of its random choices (drop, noise, babble).
    pub seed: u64,
    /// The scenario file and the line of its `kind` (for errors found later).
    pub file: std::path::PathBuf,
    /// The line.
    pub line: usize,
}

/// Most `[[fault]]`s per scenario (one bit each in `EMU_STATUS.FaultsActive`).
pub const MAX_FAULTS: usize = 16;

/// Validates the `[[fault]]` array of `src`.
pub fn parse(src: &Source, raw: &[RawFault]) -> Result<Vec<FaultSpec>> {
    if raw.len() > MAX_FAULTS {
        return Err(crate::Error::Config {
            file: src.path.clone(),
            line: 0,
            key: "fault".into(),
            message: format!("{} faults; at most {MAX_FAULTS} per scenario", raw.len()),
        });
    }
    raw.iter()
        .enumerate()
        .map(|(i, f)| parse_one(src, i, f))
        .collect()
}

/// `[[fault]]` number `i`: its kind and parameters, trigger, duration, target and name.
fn parse_one(src: &Source, i: usize, f: &RawFault) -> Result<FaultSpec> {
    let entry = Entry { src, i, f };
    let kind = fault_kind(&entry)?;
    let trigger = trigger(&entry)?;
    let duration_s = duration_s(&entry)?;
    let target = f
        .target
        .as_ref()
        .map(|t| t.get_ref().clone())
        .unwrap_or_default();
    let name = f
        .name
        .clone()
        .unwrap_or_else(|| format!("{} {target}", kind.name()).trim().to_string());
    Ok(FaultSpec {
        name,
        kind,
        target,
        trigger,
        duration_s,
        seed: f.seed.unwrap_or(0x5EED_0000 + i as u64),
        file: src.path.clone(),
        line: src.line_of(f.kind.span().start),
    })
}

/// `[[fault]]` number `i` of a scenario file, as read: its keys are `fault[i].<key>`.
struct Entry<'a> {
    src: &'a Source,
    i: usize,
    f: &'a RawFault,
}

impl Entry<'_> {
    /// The key `fault[i].<k>`.
    fn key(&self, k: &str) -> String {
        format!("fault[{}].{k}", self.i)
    }

    /// A parameter the kind needs, finite and in `lo … hi` `unit`.
    fn need(&self, v: &Option<Spanned<f64>>, k: &str, unit: &str, lo: f64, hi: f64) -> Result<f64> {
        let (src, f) = (self.src, self.f);
        match v {
            None => Err(src.error_at(
                &f.kind,
                &self.key(k),
                format!("{} needs `{k}` ({unit})", f.kind.get_ref()),
            )),
            Some(x) if x.get_ref().is_finite() && (lo..=hi).contains(x.get_ref()) => {
                Ok(*x.get_ref())
            }
            Some(x) => Err(src.error_at(
                x,
                &self.key(k),
                format!("{} {unit} is not in {lo} … {hi} {unit}", x.get_ref()),
            )),
        }
    }

    /// An integer parameter in `lo … hi`; `default` when absent (`None`: the kind needs it).
    fn need_int(
        &self,
        v: &Option<Spanned<i64>>,
        k: &str,
        lo: i64,
        hi: i64,
        default: Option<i64>,
    ) -> Result<i64> {
        let (src, f) = (self.src, self.f);
        match v {
            None => default.ok_or_else(|| {
                src.error_at(
                    &f.kind,
                    &self.key(k),
                    format!("{} needs `{k}`", f.kind.get_ref()),
                )
            }),
            Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref()),
            Some(x) => Err(src.error_at(
                x,
                &self.key(k),
                format!("{} is not in {lo} … {hi}", x.get_ref()),
            )),
        }
    }

    /// An optional angle in −360 … 360°, in rad (0 when absent).
    fn opt_deg(&self, v: &Option<Spanned<f64>>, k: &str) -> Result<f64> {
        match v {
            None => Ok(0.0),
            Some(x) if x.get_ref().is_finite() && x.get_ref().abs() <= 360.0 => {
                Ok(x.get_ref().to_radians())
            }
            Some(x) => Err(self.src.error_at(x, &self.key(k), "must be in −360 … 360°")),
        }
    }
}

/// `fault[i].kind` and the parameters that kind needs (SI; angles given in degrees kept in
/// rad).
fn fault_kind(e: &Entry) -> Result<FaultKind> {
    let f = e.f;
    Ok(match f.kind.get_ref().as_str() {
        "sensor.stuck" => FaultKind::SensorStuck {
            value_m: e.need(&f.value_m, "value_m", "m", -1.0, 1.0)?,
        },
        "sensor.offset" => FaultKind::SensorOffset {
            offset_m: e.need(&f.offset_m, "offset_m", "m", -1.0, 1.0)?,
        },
        "sensor.gain" => FaultKind::SensorGain {
            gain: e.need(&f.gain, "gain", "", -100.0, 100.0)?,
        },
        "sensor.noise" => FaultKind::SensorNoise {
            noise_m: e.need(&f.noise_m, "noise_m", "m", 0.0, 1.0)?,
        },
        "sensor.dropout" => FaultKind::SensorDropout,
        "sensor.saturation" => FaultKind::SensorSaturation {
            limit_m: e.need(&f.limit_m, "limit_m", "m", 0.0, 1.0)?,
        },
        "sensor.sign" => FaultKind::SensorSignFlip,
        "bus.drop" => FaultKind::BusDrop {
            share: e.need(&f.share, "share", "", 0.0, 1.0)?,
        },
        "bus.delay" => FaultKind::BusDelay {
            periods: e.need_int(&f.periods, "periods", 1, 64, None)? as usize,
        },
        "bus.duplicate" => FaultKind::BusDuplicate,
        "bus.counter" => FaultKind::BusCounter {
            jump: e.need_int(&f.jump, "jump", 1, 1 << 16, Some(5))? as u64,
        },
        "bus.crc" => FaultKind::BusCrc,
        "bus.stop" => FaultKind::BusStop,
        "bus.babble" => FaultKind::BusBabble {
            id: e.need_int(&f.id, "id", 0, 0x7FF, Some(0))? as u32,
            frames_per_period: e.need_int(
                &f.frames_per_period,
                "frames_per_period",
                1,
                64,
                Some(4),
            )? as usize,
        },
        "controller.loss" => FaultKind::ControllerLoss,
        "coil.open" => FaultKind::CoilOpen,
        "amplifier.dead" => FaultKind::AmplifierDead,
        "amplifier.limit" => FaultKind::CurrentLimit {
            limit_a: e.need(&f.limit_a, "limit_a", "A", 0.0, 1000.0)?,
        },
        "amplifier.sag" => FaultKind::SupplySag {
            supply_scale: e.need(&f.supply_scale, "supply_scale", "", 0.0, 1.0)?,
        },
        "rotor.unbalance" => FaultKind::Unbalance {
            magnitude_kg_m: e.need(&f.magnitude_kg_m, "magnitude_kg_m", "kg·m", 0.0, 10.0)?,
            phase_rad: e.opt_deg(&f.phase_deg, "phase_deg")?,
        },
        "rotor.impulse" => FaultKind::Impulse {
            force_n: e.need(&f.force_n, "force_n", "N", -1e7, 1e7)?,
            direction_rad: e.opt_deg(&f.direction_deg, "direction_deg")?,
        },
        "base.excitation" => base_excitation(e)?,
        "drive.trip" => FaultKind::DriveTrip,
        "touchdown.rub" => FaultKind::Rub {
            offset_m: e.need(&f.offset_m, "offset_m", "m", -0.1, 0.1)?,
            direction_rad: e.opt_deg(&f.direction_deg, "direction_deg")?,
        },
        other => {
            return Err(e.src.error_at(
                &f.kind,
                &e.key("kind"),
                format!(
                    "`{other}` is not a fault kind (sensor.stuck|offset|gain|noise|dropout|\
                     saturation|sign, bus.drop|delay|duplicate|counter|crc|stop|babble, \
                     controller.loss, coil.open, amplifier.dead|limit|sag, rotor.unbalance|\
                     impulse, base.excitation, drive.trip, touchdown.rub)"
                ),
            ))
        }
    })
}

/// `base.excitation`: a series from `csv` (t s, ax and ay m/s²) or a sine (amplitude m/s²,
/// frequency Hz, direction rad), one of the two.
fn base_excitation(e: &Entry) -> Result<FaultKind> {
    let f = e.f;
    match (&f.csv, &f.amplitude_m_s2) {
        (Some(c), None) => Ok(FaultKind::BaseExcitation {
            sine: None,
            series: read_series(e.src, c, &e.key("csv"))?,
        }),
        (None, Some(_)) => Ok(FaultKind::BaseExcitation {
            sine: Some((
                e.need(&f.amplitude_m_s2, "amplitude_m_s2", "m/s²", 0.0, 1000.0)?,
                e.need(&f.frequency_hz, "frequency_hz", "Hz", 0.0, 10_000.0)?,
                e.opt_deg(&f.direction_deg, "direction_deg")?,
            )),
            series: Vec::new(),
        }),
        _ => Err(e.src.error_at(
            &f.kind,
            &e.key("kind"),
            "base.excitation needs `csv` (a series) or `amplitude_m_s2` and \
             `frequency_hz` (a sine), not both",
        )),
    }
}

/// When the fault starts: at `start_s` (s, ≥ 0), at `at_speed_hz` (Hz, > 0) or, with
/// neither, when started at run time.
fn trigger(e: &Entry) -> Result<Trigger> {
    let (src, f) = (e.src, e.f);
    match (&f.start_s, &f.at_speed_hz) {
        (Some(_), Some(s)) => Err(src.error_at(
            s,
            &e.key("at_speed_hz"),
            "give start_s or at_speed_hz, not both",
        )),
        (Some(t), None) if t.get_ref().is_finite() && *t.get_ref() >= 0.0 => {
            Ok(Trigger::AtTime(*t.get_ref()))
        }
        (Some(t), None) => Err(src.error_at(t, &e.key("start_s"), "must be a time ≥ 0 s")),
        (None, Some(s)) if s.get_ref().is_finite() && *s.get_ref() > 0.0 => {
            Ok(Trigger::AtSpeed(*s.get_ref()))
        }
        (None, Some(s)) => Err(src.error_at(s, &e.key("at_speed_hz"), "must be a speed > 0 Hz")),
        (None, None) => Ok(Trigger::Manual),
    }
}

/// `duration_s`: how long the fault lasts, in 0 … 1e6 s (> 0); `None` when absent (until
/// cleared, or the end).
fn duration_s(e: &Entry) -> Result<Option<f64>> {
    match &e.f.duration_s {
        None => Ok(None),
        Some(d) if d.get_ref().is_finite() && *d.get_ref() > 0.0 && *d.get_ref() <= 1e6 => {
            Ok(Some(*d.get_ref()))
        }
        Some(d) => Err(e
            .src
            .error_at(d, &e.key("duration_s"), "must be in 0 … 1e6 s (> 0)")),
    }
}

/// Most rows of a base-excitation series.
const MAX_SERIES_ROWS: usize = 1_000_000;

/// Reads a base-excitation series: `time_s, ax_m_s2, ay_m_s2` per line (a header line and
/// `#` comments skipped), times ascending, relative to the scenario file.
fn read_series(src: &Source, file: &Spanned<String>, key: &str) -> Result<Vec<(f64, f64, f64)>> {
    let path = src
        .path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(file.get_ref());
    let text = std::fs::read_to_string(&path)
        .map_err(|e| src.error_at(file, key, format!("{}: {e}", path.display())))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .unwrap_or_default();
        let bad = |m: &str| src.error_at(file, key, format!("{}:{}: {m}", path.display(), n + 1));
        match v.as_slice() {
            [] if out.is_empty() => continue, // a header
            [t, ax, ay] if [t, ax, ay].iter().all(|x| x.is_finite()) => {
                if out.last().is_some_and(|l: &(f64, f64, f64)| *t <= l.0) {
                    return Err(bad("times must ascend"));
                }
                if ax.abs() > 1000.0 || ay.abs() > 1000.0 {
                    return Err(bad("acceleration beyond ±1000 m/s²"));
                }
                out.push((*t, *ax, *ay));
            }
            _ => return Err(bad("expected `time_s, ax_m_s2, ay_m_s2`")),
        }
        if out.len() > MAX_SERIES_ROWS {
            return Err(bad("more than 1 000 000 rows"));
        }
    }
    if out.len() < 2 {
        return Err(src.error_at(file, key, format!("{}: fewer than 2 rows", path.display())));
    }
    Ok(out)
}

pub fn spec_error(s: &FaultSpec, message: String) -> Error {
    Error::Config {
        file: s.file.clone(),
        line: s.line,
        key: format!("fault `{}`.target", s.name),
        message,
    }
}

/// The station a `rotor.unbalance` or `rotor.impulse` targets: `disk.<name>`,
/// `bearing.<name>` or `sensor.<name>`.
pub fn station_of(s: &FaultSpec, model: &ModalModel) -> Result<(StationKind, String)> {
    let (kind, name) = match s.target.split_once('.') {
        Some(("disk", n)) => (StationKind::Disk, n),
        Some(("bearing", n)) => (StationKind::Bearing, n),
        Some(("sensor", n)) => (StationKind::Sensor, n),
        _ => {
            return Err(spec_error(
                s,
                format!(
                    "`{}`: a rotor fault targets disk.<name>, bearing.<name> or sensor.<name>",
                    s.target
                ),
            ))
        }
    };
    if model.station(kind, name).is_none() {
        return Err(spec_error(
            s,
            format!("the rotor has no {kind:?} station `{name}`"),
        ));
    }
    Ok((kind, name.to_string()))
}

/// Registers what the plant must size for the faults (fault unbalances, load stations), in
/// `[[fault]]` order; [`FaultSet::new`] finds them by the same order.
pub fn register(specs: &[FaultSpec], model: &ModalModel, cfg: &mut PlantConfig) -> Result<()> {
    for s in specs {
        match s.kind {
            FaultKind::Unbalance {
                magnitude_kg_m,
                phase_rad,
            } => {
                let (kind, station) = station_of(s, model)?;
                cfg.fault_unbalances.push(AtStation {
                    kind,
                    station,
                    element: Unbalance {
                        magnitude_kg_m,
                        phase_rad,
                    },
                });
            }
            FaultKind::Impulse { .. } => cfg.load_stations.push(station_of(s, model)?),
            _ => {}
        }
    }
    Ok(())
}
