//! Rig-file sections of the plant: the device at each bearing (AMB or linear), amplifiers,
//! sensor channels, touchdown bearings, unbalances, cross-coupled stiffness, inner and
//! external damping, drive and gravity. All SI; angles in degrees where the key says `_deg`.
//!
//! `amb-hil modes` does not need these: a rig without AMB parameters is valid, and
//! [`crate::config::Rig::plant_config`] reports what is missing when a command needs the plant.
//!
//! This file reads the raw sections and builds the plant (`build`, one function per
//! section); `devices.rs` builds the amplifier, the bearings' devices and the sensor channels.

mod devices;

use serde::Deserialize;
use toml::Spanned;

use super::range::{ranges, Range};
use super::Source;
use crate::Result;
use amb_core::plant::bearing::{BearingConfig, BearingKind};
use amb_core::plant::cross_coupling::CrossCoupling;
use amb_core::plant::imbalance::Unbalance;
use amb_core::plant::inner_damping::InnerDampingLaw;
use amb_core::plant::touchdown::TouchdownParams;
use amb_core::plant::{AtStation, DriveConfig, PlantConfig};
use amb_core::rotor::{Segment, StationKind, StationSpec, Support};
use devices::{amplifier, bearings, current_sensor, sensors};

/// Default displacement-sensor resolution (one ADC count), m.
pub const DEFAULT_SENSOR_RESOLUTION_M: f64 = 5e-8;
/// Default displacement-sensor range, ±m.
pub const DEFAULT_SENSOR_RANGE_M: f64 = 1.6e-3;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// A `[[bearing]]`: the modal-basis keys and the device keys of the plant.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBearing {
    pub name: Spanned<String>,
    pub position: Spanned<f64>,
    pub assigned_stiffness: Spanned<f64>,
    #[serde(rename = "type")]
    pub kind: Option<Spanned<String>>,
    pub gap: Option<Spanned<f64>>,
    pub bias_current: Option<Spanned<f64>>,
    pub force_constant: Option<Spanned<f64>>,
    pub turns: Option<Spanned<f64>>,
    pub pole_area: Option<Spanned<f64>>,
    pub pole_angle_deg: Option<Spanned<f64>>,
    pub max_current: Option<Spanned<f64>>,
    pub stiffness: Option<Spanned<f64>>,
    pub damping: Option<Spanned<f64>>,
}

/// A `[[sensor]]`: station keys and its measurement channel.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSensor {
    pub name: Spanned<String>,
    pub position: Spanned<f64>,
    pub bearing: Spanned<String>,
    pub gain: Option<Spanned<f64>>,
    pub offset: Option<Spanned<f64>>,
    pub noise: Option<Spanned<f64>>,
    pub resolution: Option<Spanned<f64>>,
    pub range: Option<Spanned<f64>>,
}

/// `[current_sensor]`: the coil-current measurement channel.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawChannel {
    pub gain: Option<Spanned<f64>>,
    pub offset: Option<Spanned<f64>>,
    pub noise: Option<Spanned<f64>>,
    pub resolution: Option<Spanned<f64>>,
    pub range: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTouchdown {
    pub bearing: Option<Spanned<String>>,
    pub position: Option<Spanned<f64>>,
    pub clearance: Spanned<f64>,
    pub contact_stiffness: Spanned<f64>,
    pub contact_damping: Option<Spanned<f64>>,
    pub friction: Option<Spanned<f64>>,
    pub journal_radius: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawUnbalance {
    pub position: Spanned<f64>,
    pub magnitude: Spanned<f64>,
    pub phase_deg: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCrossCoupling {
    pub position: Spanned<f64>,
    pub stiffness: Spanned<f64>,
}

/// One number or one per mode.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(super) enum OneOrMany {
    One(f64),
    Many(Vec<f64>),
}

impl OneOrMany {
    fn to_vec(&self) -> Vec<f64> {
        match self {
            OneOrMany::One(x) => vec![*x],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawInnerDamping {
    pub enabled: Option<bool>,
    pub log_decrement: Option<Spanned<OneOrMany>>,
    pub chi: Option<Spanned<f64>>,
    pub alpha: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDamping {
    pub external_ratio: Spanned<OneOrMany>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAmplifier {
    #[serde(rename = "type")]
    pub kind: Option<Spanned<String>>,
    pub inductance: Option<Spanned<f64>>,
    pub resistance: Option<Spanned<f64>>,
    pub supply_voltage: Option<Spanned<f64>>,
    pub bandwidth_hz: Option<Spanned<f64>>,
    pub dead_zone: Option<Spanned<f64>>,
    pub hysteresis: Option<Spanned<f64>>,
    pub micro_steps: Option<Spanned<i64>>,
    pub lag_samples: Option<Spanned<i64>>,
    pub input_dead_zone: Option<Spanned<f64>>,
    pub max_current: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawDrive {
    pub max_acceleration_hz_per_s: Spanned<f64>,
}

/// The plant sections of a rig file, as read.
pub(super) struct RawPlant<'a> {
    pub bearings: &'a [RawBearing],
    pub sensors: &'a [RawSensor],
    pub current_sensor: Option<&'a RawChannel>,
    pub touchdown: &'a [RawTouchdown],
    pub unbalance: &'a [RawUnbalance],
    pub cross_coupling: &'a [RawCrossCoupling],
    pub inner_damping: Option<&'a RawInnerDamping>,
    pub damping: Option<&'a RawDamping>,
    pub amplifier: Option<&'a RawAmplifier>,
    pub drive: Option<&'a RawDrive>,
    pub gravity: Option<&'a Spanned<f64>>,
    pub seed: Option<&'a Spanned<i64>>,
}

/// A per-mode list (`log_decrement`, `external_ratio`): one value for every mode, or exactly
/// one per kept mode; each in `range`.
fn per_mode(
    src: &Source,
    v: &Spanned<OneOrMany>,
    key: &str,
    range: Range,
    modes: usize,
) -> Result<Vec<f64>> {
    let list = v.get_ref().to_vec();
    if list.len() != 1 && list.len() != modes {
        return Err(src.error_at(
            v,
            key,
            format!(
                "{} values for {modes} modes: give one value (all modes) or one per mode",
                list.len()
            ),
        ));
    }
    for (i, x) in list.iter().enumerate() {
        range.check(*x).map_err(|m| {
            let what = if list.len() == 1 {
                m
            } else {
                format!("mode {}: {m}", i + 1)
            };
            src.error_at(v, key, what)
        })?;
    }
    Ok(list)
}

/// Outer radius of the rotor at `z_m` (the segment there), m.
fn radius_at(segments: &[Segment], z_m: f64) -> f64 {
    let mut z0 = 0.0;
    for s in segments {
        if z_m <= z0 + s.length_m + 1e-12 {
            return s.outer_diameter_m / 2.0;
        }
        z0 += s.length_m;
    }
    segments.last().map_or(0.0, |s| s.outer_diameter_m / 2.0)
}

/// Force stations the plant elements need in the modal model (named `unbalance0`, …).
pub(super) fn stations(raw: &RawPlant) -> Vec<StationSpec> {
    let mut out = Vec::new();
    for (i, u) in raw.unbalance.iter().enumerate() {
        out.push(StationSpec {
            name: format!("unbalance{i}"),
            kind: StationKind::Force,
            position_m: *u.position.get_ref(),
        });
    }
    for (i, c) in raw.cross_coupling.iter().enumerate() {
        out.push(StationSpec {
            name: format!("cross_coupling{i}"),
            kind: StationKind::Force,
            position_m: *c.position.get_ref(),
        });
    }
    for (i, t) in raw.touchdown.iter().enumerate() {
        if let (None, Some(p)) = (&t.bearing, &t.position) {
            out.push(StationSpec {
                name: format!("touchdown{i}"),
                kind: StationKind::Force,
                position_m: *p.get_ref(),
            });
        }
    }
    out
}

/// Validates the plant sections. `loop_rate_hz` and `substeps` come from `[loop]`, `modes`
/// from `[model]` (per-mode lists have one value or one per mode).
/// The amplifier saturates every coil at its `max_current`: one below an AMB's bias makes the
/// bias unreachable, an error at the key that set it (an override names itself).
fn bias_reachable(
    src: &Source,
    amplifier: Option<&RawAmplifier>,
    bearings: &[BearingConfig],
    max_current_a: f64,
) -> Result<()> {
    let Some(v) = amplifier.and_then(|a| a.max_current.as_ref()) else {
        return Ok(());
    };
    for b in bearings {
        if let BearingKind::Amb(m) = b.kind {
            if m.bias_current_a > max_current_a {
                return Err(src.error_at(
                    v,
                    "amplifier.max_current",
                    format!(
                        "{max_current_a} A is below bearing `{}`'s bias current {} A: the \
                         amplifier could not reach the bias",
                        b.name, m.bias_current_a
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub(super) fn build(
    src: &Source,
    raw: &RawPlant,
    supports: &[Support],
    segments: &[Segment],
    horizontal: bool,
    length_m: f64,
    loop_rate_hz: f64,
    substeps: usize,
    modes: usize,
) -> Result<PlantConfig> {
    // Amplifier first: AMB current limits default to it.
    let amplifier = amplifier(src, raw.amplifier)?;
    let max_current_a = amplifier.max_current_a;
    let bearings = bearings(src, raw.bearings, supports, max_current_a)?;
    bias_reachable(src, raw.amplifier, &bearings, max_current_a)?;
    let sensors = sensors(src, raw.sensors)?;
    let current_sensor = current_sensor(src, raw.current_sensor, max_current_a)?;
    let touchdowns = touchdowns(src, raw.touchdown, supports, segments, &bearings, length_m)?;
    let unbalances = unbalances(src, raw.unbalance, length_m)?;
    let cross_couplings = cross_couplings(src, raw.cross_coupling, length_m)?;
    let inner_damping = inner_damping(src, raw.inner_damping, modes)?;
    let external_damping_ratio = external_damping_ratio(src, raw.damping, modes)?;
    let gravity = gravity_m_s2(src, raw.gravity)?;
    let drive = drive(src, raw.drive)?;
    let seed = seed(src, raw.seed)?;
    Ok(PlantConfig {
        rate_hz: loop_rate_hz,
        substeps,
        bearings,
        amplifier,
        sensors,
        current_sensor,
        unbalances,
        touchdowns,
        cross_couplings,
        // Fault stations are the scenario's business (the fault layer adds them).
        load_stations: vec![],
        fault_unbalances: vec![],
        inner_damping,
        external_damping_ratio,
        gravity_m_s2: if horizontal { gravity } else { 0.0 },
        drive,
        seed,
    })
}

/// The `[[touchdown]]` bearings: clearance (m, below the AMB gap at a bearing), contact
/// stiffness (N/m) and damping (N·s/m), friction coefficient and journal radius (m, default
/// the rotor's radius there).
fn touchdowns(
    src: &Source,
    raw: &[RawTouchdown],
    supports: &[Support],
    segments: &[Segment],
    bearings: &[BearingConfig],
    length_m: f64,
) -> Result<Vec<AtStation<TouchdownParams>>> {
    let mut touchdowns = Vec::new();
    for (i, t) in raw.iter().enumerate() {
        let key = |k: &str| format!("touchdown[{i}].{k}");
        let (kind, station, z) = touchdown_station(src, i, t, supports, length_m)?;
        let clearance_m = src.number(&t.clearance, &key("clearance"), ranges::CLEARANCE_M)?;
        if let Some(BearingKind::Amb(m)) = bearings
            .iter()
            .find(|b| b.name == station && kind == StationKind::Bearing)
            .map(|b| b.kind)
        {
            if clearance_m >= m.gap_m {
                return Err(src.error_at(
                    &t.clearance,
                    &key("clearance"),
                    format!(
                        "{clearance_m} m is not smaller than the AMB gap {} m",
                        m.gap_m
                    ),
                ));
            }
        }
        let journal_default = radius_at(segments, z)
            .clamp(ranges::JOURNAL_RADIUS_M.min, ranges::JOURNAL_RADIUS_M.max);
        touchdowns.push(AtStation {
            kind,
            station,
            element: TouchdownParams {
                clearance_m,
                contact_stiffness_n_per_m: src.number(
                    &t.contact_stiffness,
                    &key("contact_stiffness"),
                    ranges::CONTACT_STIFFNESS_N_PER_M,
                )?,
                contact_damping_n_s_per_m: src.number_or(
                    &t.contact_damping,
                    &key("contact_damping"),
                    0.0,
                    ranges::DAMPING_N_S_PER_M,
                )?,
                friction_coefficient: src.number_or(
                    &t.friction,
                    &key("friction"),
                    0.1,
                    ranges::FRICTION,
                )?,
                journal_radius_m: src.number_or(
                    &t.journal_radius,
                    &key("journal_radius"),
                    journal_default,
                    ranges::JOURNAL_RADIUS_M,
                )?,
            },
        });
    }
    Ok(touchdowns)
}

/// Where `touchdown[i]` sits: at a named bearing or at its own force station
/// (`touchdown<i>`, `position` on the rotor); its station kind, name and axial position, m.
fn touchdown_station(
    src: &Source,
    i: usize,
    t: &RawTouchdown,
    supports: &[Support],
    length_m: f64,
) -> Result<(StationKind, String, f64)> {
    let key = |k: &str| format!("touchdown[{i}].{k}");
    Ok(match (&t.bearing, &t.position) {
        (Some(b), None) => {
            let s = supports
                .iter()
                .find(|s| s.name == *b.get_ref())
                .ok_or_else(|| {
                    src.error_at(
                        b,
                        &key("bearing"),
                        format!("no [[bearing]] named `{}`", b.get_ref()),
                    )
                })?;
            (StationKind::Bearing, s.name.clone(), s.position_m)
        }
        (None, Some(p)) => (
            StationKind::Force,
            format!("touchdown{i}"),
            src.position_on_rotor(p, &key("position"), length_m)?,
        ),
        (Some(b), Some(_)) => {
            return Err(src.error_at(b, &key("bearing"), "give bearing or position, not both"))
        }
        (None, None) => {
            return Err(src.error_at(
                &t.clearance,
                &key("bearing"),
                "missing: give bearing (name) or position (m)",
            ))
        }
    })
}

/// The `[[unbalance]]`s at their force stations (`unbalance<i>`): magnitude, kg·m, and phase
/// (`phase_deg`, kept in rad).
fn unbalances(
    src: &Source,
    raw: &[RawUnbalance],
    length_m: f64,
) -> Result<Vec<AtStation<Unbalance>>> {
    let mut unbalances = Vec::new();
    for (i, u) in raw.iter().enumerate() {
        let key = |k: &str| format!("unbalance[{i}].{k}");
        src.position_on_rotor(&u.position, &key("position"), length_m)?;
        unbalances.push(AtStation {
            kind: StationKind::Force,
            station: format!("unbalance{i}"),
            element: Unbalance {
                magnitude_kg_m: src.number(
                    &u.magnitude,
                    &key("magnitude"),
                    ranges::UNBALANCE_KG_M,
                )?,
                phase_rad: src
                    .number_or(&u.phase_deg, &key("phase_deg"), 0.0, ranges::PHASE_DEG)?
                    .to_radians(),
            },
        });
    }
    Ok(unbalances)
}

/// The `[[cross_coupling]]`s at their force stations (`cross_coupling<i>`): cross-coupled
/// stiffness, N/m.
fn cross_couplings(
    src: &Source,
    raw: &[RawCrossCoupling],
    length_m: f64,
) -> Result<Vec<AtStation<CrossCoupling>>> {
    let mut cross_couplings = Vec::new();
    for (i, c) in raw.iter().enumerate() {
        let key = |k: &str| format!("cross_coupling[{i}].{k}");
        src.position_on_rotor(&c.position, &key("position"), length_m)?;
        cross_couplings.push(AtStation {
            kind: StationKind::Force,
            station: format!("cross_coupling{i}"),
            element: CrossCoupling {
                stiffness_n_per_m: src.number(
                    &c.stiffness,
                    &key("stiffness"),
                    ranges::CROSS_STIFFNESS_N_PER_M,
                )?,
            },
        });
    }
    Ok(cross_couplings)
}

/// `[inner_damping]`: the law (log decrements per mode, or the friction law's chi and
/// alpha); `None` without the section or with `enabled = false`.
fn inner_damping(
    src: &Source,
    raw: Option<&RawInnerDamping>,
    modes: usize,
) -> Result<Option<InnerDampingLaw>> {
    let Some(d) = raw else { return Ok(None) };
    let law = match (&d.log_decrement, &d.chi, &d.alpha) {
        (Some(ld), None, None) => InnerDampingLaw::LogDecrement(per_mode(
            src,
            ld,
            "inner_damping.log_decrement",
            ranges::LOG_DECREMENT,
            modes,
        )?),
        (None, Some(chi), Some(alpha)) => InnerDampingLaw::Friction {
            chi: src.number(chi, "inner_damping.chi", ranges::CHI)?,
            alpha: src.number(alpha, "inner_damping.alpha", ranges::ALPHA)?,
        },
        (Some(ld), chi, alpha) => {
            // At the friction-law key: of two ways to give the law, it is the one
            // that switches (e.g. an override of a rig that has log_decrement).
            let (at, key) = match (chi, alpha) {
                (Some(c), _) => (c.span().start, "inner_damping.chi"),
                (None, Some(a)) => (a.span().start, "inner_damping.alpha"),
                (None, None) => (ld.span().start, "inner_damping.log_decrement"),
            };
            return Err(src.error_at_offset(
                at,
                key,
                "give log_decrement, or chi and alpha, not both (an override that \
                 switches the law sets the table: inner_damping = { chi = …, alpha = … })",
            ));
        }
        (None, Some(v), None) | (None, None, Some(v)) => {
            return Err(src.error_at(v, "inner_damping", "chi and alpha go together"))
        }
        (None, None, None) => InnerDampingLaw::LogDecrement(vec![0.0]),
    };
    Ok(d.enabled.unwrap_or(true).then_some(law))
}

/// `[damping] external_ratio`: the external (modal) damping ratio per mode; empty without
/// the section.
fn external_damping_ratio(
    src: &Source,
    raw: Option<&RawDamping>,
    modes: usize,
) -> Result<Vec<f64>> {
    match raw {
        None => Ok(vec![]),
        Some(d) => per_mode(
            src,
            &d.external_ratio,
            "damping.external_ratio",
            ranges::DAMPING_RATIO,
            modes,
        ),
    }
}

/// `[model] gravity`, m/s² (standard gravity by default).
fn gravity_m_s2(src: &Source, raw: Option<&Spanned<f64>>) -> Result<f64> {
    match raw {
        None => Ok(STANDARD_GRAVITY_M_S2),
        Some(g) => src.number(g, "model.gravity", ranges::GRAVITY_M_S2),
    }
}

/// `[drive]`: the drive's largest speed change, `max_acceleration_hz_per_s` (default 1 Hz/s),
/// kept in rad/s².
fn drive(src: &Source, raw: Option<&RawDrive>) -> Result<DriveConfig> {
    let drive_hz_per_s = match raw {
        None => 1.0,
        Some(d) => src.number(
            &d.max_acceleration_hz_per_s,
            "drive.max_acceleration_hz_per_s",
            ranges::DRIVE_HZ_PER_S,
        )?,
    };
    Ok(DriveConfig {
        max_acceleration_rad_s2: 2.0 * std::f64::consts::PI * drive_hz_per_s,
    })
}

/// `[model] seed`: the seed of the sensor-noise generator (default 1).
fn seed(src: &Source, raw: Option<&Spanned<i64>>) -> Result<u64> {
    match raw {
        None => Ok(1),
        Some(s) => Ok(src.integer(s, "model.seed", ranges::SEED)? as u64),
    }
}
