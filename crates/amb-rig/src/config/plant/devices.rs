//! The devices of the plant's rig-file sections: the amplifier (`[amplifier]`), the device at
//! each bearing (`[[bearing]]`: an AMB's electromagnet or a linear bearing) and the
//! measurement channels (`[[sensor]]` displacement, `[current_sensor]` coil current).

use toml::Spanned;

use super::{RawAmplifier, RawBearing, RawChannel, RawSensor};
use super::{DEFAULT_SENSOR_RANGE_M, DEFAULT_SENSOR_RESOLUTION_M};
use crate::config::range::{self, ranges, Range};
use crate::config::Source;
use crate::Result;
use amb_core::plant::amb::Electromagnet;
use amb_core::plant::amplifier::{AmplifierConfig, AmplifierKind, Coil};
use amb_core::plant::bearing::{BearingConfig, BearingKind};
use amb_core::plant::sensor::Channel;
use amb_core::plant::SensorConfig;
use amb_core::rotor::Support;

/// A key the section needs: its value in `range`, or a "missing" error at `at` (deferred by
/// the rig until a command needs the plant).
fn required(
    src: &Source,
    v: &Option<Spanned<f64>>,
    key: &str,
    range: Range,
    at: &Spanned<String>,
    why: &str,
) -> Result<f64> {
    match v {
        Some(v) => src.number(v, key, range),
        None => Err(src.error_at(at, key, format!("missing: {why}"))),
    }
}

/// The key `amplifier.<k>` of the `[amplifier]` section.
fn amp_key(k: &str) -> String {
    format!("amplifier.{k}")
}

/// `[amplifier]`: the current limit (A, first: the AMBs' limits default to it), the model,
/// the lag (samples) and the input dead zone (A); every key has a default.
pub(super) fn amplifier(src: &Source, raw: Option<&RawAmplifier>) -> Result<AmplifierConfig> {
    let none = RawAmplifier::default();
    let a = raw.unwrap_or(&none);
    let max_current_a = src.number_or(
        &a.max_current,
        &amp_key("max_current"),
        10.0,
        ranges::CURRENT_A,
    )?;
    let kind = amplifier_kind(src, a)?;
    let lag_samples = match &a.lag_samples {
        None => 0,
        Some(v) => src.count(v, &amp_key("lag_samples"), ranges::LAG_SAMPLES)?,
    };
    Ok(AmplifierConfig {
        kind,
        lag_samples,
        input_dead_zone_a: src.number_or(
            &a.input_dead_zone,
            &amp_key("input_dead_zone"),
            0.0,
            ranges::CURRENT_BAND_A,
        )?,
        max_current_a,
    })
}

/// `amplifier.type`: "ideal" (default), "linear" (bandwidth, Hz, and the coil) or "relay"
/// (dead zone and hysteresis, A, micro-steps per step, and the coil).
fn amplifier_kind(src: &Source, a: &RawAmplifier) -> Result<AmplifierKind> {
    let num = |v: &Option<Spanned<f64>>, key: &str, default: f64, range: Range| {
        src.number_or(v, key, default, range)
    };
    Ok(match a.kind.as_ref().map(|k| k.get_ref().as_str()) {
        None | Some("ideal") => AmplifierKind::Ideal,
        Some("linear") => AmplifierKind::Linear {
            bandwidth_hz: num(
                &a.bandwidth_hz,
                &amp_key("bandwidth_hz"),
                1000.0,
                ranges::BANDWIDTH_HZ,
            )?,
            coil: coil(src, a)?,
        },
        Some("relay") => {
            let dead_zone_a = num(
                &a.dead_zone,
                &amp_key("dead_zone"),
                0.05,
                ranges::CURRENT_BAND_A,
            )?;
            let hysteresis_a = num(
                &a.hysteresis,
                &amp_key("hysteresis"),
                0.0,
                ranges::CURRENT_BAND_A,
            )?;
            let micro_steps = match &a.micro_steps {
                None => 10,
                Some(v) => src.count(v, &amp_key("micro_steps"), ranges::MICRO_STEPS)?,
            };
            AmplifierKind::Relay {
                coil: coil(src, a)?,
                dead_zone_a,
                hysteresis_a,
                micro_steps,
            }
        }
        Some(other) => {
            let k = a.kind.as_ref().expect("matched Some");
            return Err(src.error_at(
                k,
                &amp_key("type"),
                format!("`{other}` is not one of \"ideal\", \"linear\", \"relay\""),
            ));
        }
    })
}

/// The coil a linear or relay amplifier drives: inductance (H), resistance (Ω) and supply
/// voltage (V).
fn coil(src: &Source, a: &RawAmplifier) -> Result<Coil> {
    Ok(Coil {
        inductance_h: src.number_or(
            &a.inductance,
            &amp_key("inductance"),
            0.01,
            ranges::INDUCTANCE_H,
        )?,
        resistance_ohm: src.number_or(
            &a.resistance,
            &amp_key("resistance"),
            0.5,
            ranges::RESISTANCE_OHM,
        )?,
        supply_voltage_v: src.number_or(
            &a.supply_voltage,
            &amp_key("supply_voltage"),
            150.0,
            ranges::SUPPLY_VOLTAGE_V,
        )?,
    })
}

/// The `[[bearing]]` devices, one per support in file order; AMB current limits default to
/// the amplifier's `max_current_a`, A.
pub(super) fn bearings(
    src: &Source,
    raw: &[RawBearing],
    supports: &[Support],
    max_current_a: f64,
) -> Result<Vec<BearingConfig>> {
    let mut bearings = Vec::new();
    for (i, (dev, support)) in raw.iter().zip(supports).enumerate() {
        let kind = bearing_kind(src, i, dev, support, max_current_a)?;
        bearings.push(BearingConfig {
            name: support.name.clone(),
            assigned_stiffness_n_per_m: support.assigned_stiffness_n_per_m,
            kind,
        });
    }
    Ok(bearings)
}

/// `bearing[i].type`: "amb" (default, an electromagnet) or "linear" (stiffness, N/m, default
/// the assigned stiffness, and damping, N·s/m).
fn bearing_kind(
    src: &Source,
    i: usize,
    dev: &RawBearing,
    support: &Support,
    max_current_a: f64,
) -> Result<BearingKind> {
    let key = |k: &str| format!("bearing[{i}].{k}");
    Ok(match dev.kind.as_ref().map(|k| k.get_ref().as_str()) {
        None | Some("amb") => BearingKind::Amb(electromagnet(src, i, dev, max_current_a)?),
        Some("linear") => BearingKind::Linear {
            stiffness_n_per_m: src.number_or(
                &dev.stiffness,
                &key("stiffness"),
                support.assigned_stiffness_n_per_m,
                ranges::BEARING_STIFFNESS_N_PER_M,
            )?,
            damping_n_s_per_m: src.number_or(
                &dev.damping,
                &key("damping"),
                0.0,
                ranges::DAMPING_N_S_PER_M,
            )?,
        },
        Some(other) => {
            let k = dev.kind.as_ref().expect("matched Some");
            return Err(src.error_at(
                k,
                &key("type"),
                format!("`{other}` is not one of \"amb\", \"linear\""),
            ));
        }
    })
}

/// What an AMB needs, in the "missing" errors of its keys.
const AMB_NEEDS: &str =
    "an AMB needs gap, bias_current and force_constant (or turns and pole_area)";

/// The electromagnet of AMB `bearing[i]`: gap (m), bias current (A, at most its current
/// limit, which defaults to `max_current_a`) and force constant (N·m²/A²).
fn electromagnet(
    src: &Source,
    i: usize,
    dev: &RawBearing,
    max_current_a: f64,
) -> Result<Electromagnet> {
    let name = &dev.name;
    let key = |k: &str| format!("bearing[{i}].{k}");
    let why = AMB_NEEDS;
    let gap_m = required(src, &dev.gap, &key("gap"), ranges::GAP_M, name, why)?;
    let bias_current_a = required(
        src,
        &dev.bias_current,
        &key("bias_current"),
        ranges::CURRENT_A,
        name,
        why,
    )?;
    let pole_angle = src.number_or(
        &dev.pole_angle_deg,
        &key("pole_angle_deg"),
        22.5,
        ranges::POLE_ANGLE_DEG,
    )?;
    let k = force_constant(src, i, dev, pole_angle)?;
    let max = src.number_or(
        &dev.max_current,
        &key("max_current"),
        max_current_a,
        ranges::CURRENT_A,
    )?;
    if bias_current_a > max {
        return Err(src.error_at(
            dev.bias_current.as_ref().expect("required"),
            &key("bias_current"),
            format!("{bias_current_a} A is above max_current {max} A"),
        ));
    }
    Ok(Electromagnet {
        force_constant_n_m2_per_a2: k,
        gap_m,
        bias_current_a,
        max_current_a: max,
    })
}

/// The force constant of AMB `bearing[i]` along its axis, N·m²/A²: `force_constant` times the
/// cosine of the pole angle (°), or computed from `turns` and `pole_area` (m²).
fn force_constant(src: &Source, i: usize, dev: &RawBearing, pole_angle_deg: f64) -> Result<f64> {
    let key = |k: &str| format!("bearing[{i}].{k}");
    let cos = pole_angle_deg.to_radians().cos();
    Ok(match (&dev.force_constant, &dev.turns, &dev.pole_area) {
        (Some(f), None, None) => {
            src.number(
                f,
                &key("force_constant"),
                ranges::FORCE_CONSTANT_N_M2_PER_A2,
            )? * cos
        }
        (None, Some(turns), Some(area)) => {
            let k = Electromagnet::force_constant_from_winding(
                src.number(turns, &key("turns"), ranges::TURNS)?,
                src.number(area, &key("pole_area"), ranges::POLE_AREA_M2)?,
                pole_angle_deg.to_radians(),
            );
            ranges::FORCE_CONSTANT_N_M2_PER_A2
                .check(k)
                .map_err(|m| src.error_at(turns, &key("turns"), format!("force constant {m}")))?
        }
        (Some(f), _, _) => {
            return Err(src.error_at(
                f,
                &key("force_constant"),
                "give force_constant or turns and pole_area, not both",
            ))
        }
        _ => {
            return Err(src.error_at(
                &dev.name,
                &key("force_constant"),
                format!("missing: {AMB_NEEDS}"),
            ))
        }
    })
}

/// Ranges of a measurement channel: offset, noise, resolution, range.
struct ChannelRanges {
    offset: Range,
    noise: Range,
    resolution: Range,
    range: Range,
}

/// A measurement channel under `key` (gain; offset, noise, resolution and range in the
/// channel's unit, `resolution` and `range` the defaults of the last two); range /
/// resolution must fit the i32 ADC counts.
fn channel(
    src: &Source,
    c: &RawChannel,
    key: &dyn Fn(&str) -> String,
    resolution: f64,
    range: f64,
    r: &ChannelRanges,
) -> Result<Channel> {
    let num = |v: &Option<Spanned<f64>>, key: &str, default: f64, range: Range| {
        src.number_or(v, key, default, range)
    };
    let ch = Channel {
        gain: num(&c.gain, &key("gain"), 1.0, ranges::GAIN)?,
        offset: num(&c.offset, &key("offset"), 0.0, r.offset)?,
        noise_rms: num(&c.noise, &key("noise"), 0.0, r.noise)?,
        resolution: num(&c.resolution, &key("resolution"), resolution, r.resolution)?,
        range: num(&c.range, &key("range"), range, r.range)?,
    };
    // Readings are i32 ADC counts: range / resolution must fit.
    if ch.range / ch.resolution > ranges::MAX_COUNTS {
        let at = c.range.as_ref().or(c.resolution.as_ref());
        let message = format!(
            "range {} / resolution {} is more than 2³¹ − 1 ADC counts",
            range::num(ch.range),
            range::num(ch.resolution)
        );
        return Err(match at {
            Some(v) => src.error_at(v, &key("range"), message),
            None => src.error_at_offset(0, &key("range"), message),
        });
    }
    Ok(ch)
}

/// The `[[sensor]]` displacement channels, in file order (m).
pub(super) fn sensors(src: &Source, raw: &[RawSensor]) -> Result<Vec<SensorConfig>> {
    let displacement = ChannelRanges {
        offset: ranges::SENSOR_OFFSET_M,
        noise: ranges::SENSOR_NOISE_M,
        resolution: ranges::SENSOR_RESOLUTION_M,
        range: ranges::SENSOR_RANGE_M,
    };
    let mut sensors = Vec::new();
    for (i, s) in raw.iter().enumerate() {
        let key = |k: &str| format!("sensor[{i}].{k}");
        let c = RawChannel {
            gain: s.gain.clone(),
            offset: s.offset.clone(),
            noise: s.noise.clone(),
            resolution: s.resolution.clone(),
            range: s.range.clone(),
        };
        sensors.push(SensorConfig {
            name: s.name.get_ref().clone(),
            channel: channel(
                src,
                &c,
                &key,
                DEFAULT_SENSOR_RESOLUTION_M,
                DEFAULT_SENSOR_RANGE_M,
                &displacement,
            )?,
        });
    }
    Ok(sensors)
}

/// `[current_sensor]`: the coil-current channel (A; default range twice `max_current_a`).
pub(super) fn current_sensor(
    src: &Source,
    raw: Option<&RawChannel>,
    max_current_a: f64,
) -> Result<Channel> {
    let empty = RawChannel::default();
    channel(
        src,
        raw.unwrap_or(&empty),
        &|k| format!("current_sensor.{k}"),
        1e-3,
        2.0 * max_current_a,
        &ChannelRanges {
            offset: ranges::CURRENT_OFFSET_A,
            noise: ranges::CURRENT_NOISE_A,
            resolution: ranges::CURRENT_RESOLUTION_A,
            range: ranges::CURRENT_RANGE_A,
        },
    )
}
