//! The `[controller]` section of a rig file → [`ControllerConfig`].
//!
//! ```toml
//! [controller]
//! law = "linear"              # "linear" (default) or "pid"
//! delay_samples = 1           # computation delay, samples (default 1)
//! velocity_cutoff_hz = 1000.0 # velocity filter cutoff, Hz (default 1000)
//! lift_off_ramp_s = 1.0       # lift-off bias ramp, s (default 1)
//!
//! [controller.linear]         # f_d = −(k·x + c·v + k_I·∫x), inverse force law
//! stiffness = 6.37e5          # k, N/m (default: each bearing's assigned_stiffness)
//! damping = 3000.0            # c, N·s/m (required)
//! integral = 0.0              # k_I, N/(m·s) (default 0)
//!
//! [controller.pid]            # i_c = −(K_p·x + K_i·∫x + K_d·v)
//! proportional = 6500.0       # K_p, A/m (required)
//! integral = 0.0              # K_i, A/(m·s) (default 0)
//! derivative = 5.0            # K_d, A·s/m (required)
//!
//! [[controller.notch]]        # biquad band-stop on the measured signal
//! frequency_hz = 77.5         # centre, Hz (below the Nyquist frequency of [loop] rate_hz)
//! width_hz = 10.0             # −3 dB width of the full notch, Hz
//! depth_db = 30.0             # attenuation at the centre, dB (default: full notch)
//! bearing = "upper"           # only on this bearing's axes (default: all)
//! ```
//!
//! Both law tables may be present; `law` picks one, and the picked one must be there.

use serde::Deserialize;
use toml::Spanned;

use super::range::{ranges, Range};
use super::Source;
use crate::Result;
use amb_core::control::{ControllerConfig, Law, NotchConfig, NotchSpec};
use amb_core::control::{
    DEFAULT_DELAY_SAMPLES, DEFAULT_LIFT_OFF_RAMP_S, DEFAULT_VELOCITY_CUTOFF_HZ, MAX_DELAY_SAMPLES,
};
use amb_core::rotor::Support;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawController {
    law: Option<Spanned<String>>,
    delay_samples: Option<Spanned<i64>>,
    velocity_cutoff_hz: Option<Spanned<f64>>,
    lift_off_ramp_s: Option<Spanned<f64>>,
    linear: Option<RawLinear>,
    pid: Option<RawPid>,
    #[serde(default)]
    notch: Vec<RawNotch>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLinear {
    stiffness: Option<Spanned<f64>>,
    damping: Spanned<f64>,
    integral: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPid {
    proportional: Spanned<f64>,
    integral: Option<Spanned<f64>>,
    derivative: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNotch {
    frequency_hz: Spanned<f64>,
    width_hz: Spanned<f64>,
    depth_db: Option<Spanned<f64>>,
    bearing: Option<Spanned<String>>,
}

/// Validates `raw` (the `[controller]` table) against the rig's bearings and loop rate.
pub(super) fn controller(
    src: &Source,
    raw: &RawController,
    bearings: &[Support],
    rate_hz: f64,
) -> Result<ControllerConfig> {
    // Where to point errors about the table as a whole: its first header (or the override
    // that made it).
    let offset = src
        .text
        .find("[controller")
        .or_else(|| src.override_offset("controller"))
        .unwrap_or(0);
    let opt = |v: &Option<Spanned<f64>>, key: &str, default: f64, range: Range| {
        src.number_or(v, key, default, range)
    };
    let law_name = raw.law.as_ref().map_or("linear", |l| l.get_ref().as_str());
    let missing = |table: &str| {
        let at = raw.law.as_ref().map_or(offset, |l| l.span().start);
        src.error_at_offset(
            at,
            &format!("controller.{table}"),
            format!("law = \"{table}\" needs a [controller.{table}] table"),
        )
    };
    let law = match law_name {
        "linear" => {
            let l = raw.linear.as_ref().ok_or_else(|| missing("linear"))?;
            Law::Linear {
                stiffness_n_per_m: l
                    .stiffness
                    .as_ref()
                    .map(|k| {
                        src.number(
                            k,
                            "controller.linear.stiffness",
                            ranges::CONTROL_STIFFNESS_N_PER_M,
                        )
                    })
                    .transpose()?,
                damping_n_s_per_m: src.number(
                    &l.damping,
                    "controller.linear.damping",
                    ranges::CONTROL_DAMPING_N_S_PER_M,
                )?,
                integral_n_per_m_s: opt(
                    &l.integral,
                    "controller.linear.integral",
                    0.0,
                    ranges::CONTROL_INTEGRAL_N_PER_M_S,
                )?,
            }
        }
        "pid" => {
            let p = raw.pid.as_ref().ok_or_else(|| missing("pid"))?;
            Law::Pid {
                proportional_a_per_m: src.number(
                    &p.proportional,
                    "controller.pid.proportional",
                    ranges::PID_P_A_PER_M,
                )?,
                integral_a_per_m_s: opt(
                    &p.integral,
                    "controller.pid.integral",
                    0.0,
                    ranges::PID_I_A_PER_M_S,
                )?,
                derivative_a_s_per_m: src.number(
                    &p.derivative,
                    "controller.pid.derivative",
                    ranges::PID_D_A_S_PER_M,
                )?,
            }
        }
        other => {
            let l = raw
                .law
                .as_ref()
                .expect("a law other than the default was given");
            return Err(src.error_at(
                l,
                "controller.law",
                format!("`{other}` is not one of \"linear\", \"pid\""),
            ));
        }
    };
    let delay_samples = match &raw.delay_samples {
        None => DEFAULT_DELAY_SAMPLES,
        Some(v) => src.count(
            v,
            "controller.delay_samples",
            Range::new(0.0, MAX_DELAY_SAMPLES as f64, ""),
        )?,
    };
    let nyquist = 0.5 * rate_hz;
    let velocity_cutoff_hz = opt(
        &raw.velocity_cutoff_hz,
        "controller.velocity_cutoff_hz",
        DEFAULT_VELOCITY_CUTOFF_HZ,
        ranges::CUTOFF_HZ,
    )?;
    let lift_off_ramp_s = opt(
        &raw.lift_off_ramp_s,
        "controller.lift_off_ramp_s",
        DEFAULT_LIFT_OFF_RAMP_S,
        ranges::RAMP_S,
    )?;
    let mut notches = Vec::with_capacity(raw.notch.len());
    for (i, n) in raw.notch.iter().enumerate() {
        let key = |k: &str| format!("controller.notch[{i}].{k}");
        let f = src.number(&n.frequency_hz, &key("frequency_hz"), ranges::NOTCH_HZ)?;
        if f >= nyquist {
            return Err(src.error_at(
                &n.frequency_hz,
                &key("frequency_hz"),
                format!("{f} Hz is not below the Nyquist frequency {nyquist} Hz of [loop] rate_hz"),
            ));
        }
        let depth_db = match &n.depth_db {
            None => f64::INFINITY,
            Some(d) => src.number(d, &key("depth_db"), ranges::NOTCH_DEPTH_DB)?,
        };
        let bearing = match &n.bearing {
            None => None,
            Some(b) if bearings.iter().any(|x| x.name == *b.get_ref()) => Some(b.get_ref().clone()),
            Some(b) => {
                return Err(src.error_at(
                    b,
                    &key("bearing"),
                    format!("no [[bearing]] named `{}`", b.get_ref()),
                ))
            }
        };
        notches.push(NotchConfig {
            spec: NotchSpec {
                frequency_hz: f,
                width_hz: src.number(&n.width_hz, &key("width_hz"), ranges::NOTCH_WIDTH_HZ)?,
                depth_db,
            },
            bearing,
        });
    }
    Ok(ControllerConfig {
        law,
        delay_samples,
        velocity_cutoff_hz,
        notches,
        lift_off_ramp_s,
    })
}

#[cfg(test)]
mod tests {
    use super::super::{Rig, Source};
    use crate::Error;
    use amb_core::control::{ControllerConfig, Law, NotchSpec};

    const BASE: &str = r#"[rotor]
orientation = "horizontal"

[[rotor.segment]]
length = 1.0
outer_diameter = 0.05

[[bearing]]
name = "a"
position = 0.1
assigned_stiffness = 1e6

[[bearing]]
name = "b"
position = 0.9
assigned_stiffness = 1e6

[model]
modes = 4

[loop]
rate_hz = 5000.0
"#;

    fn load(section: &str) -> crate::Result<Option<ControllerConfig>> {
        let text = format!("{BASE}\n{section}");
        Rig::from_source(&Source::inline("c.toml", &text)).map(|r| r.controller)
    }

    fn error(section: &str) -> (usize, String, String) {
        match load(section) {
            Err(Error::Config {
                line, key, message, ..
            }) => (line, key, message),
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    /// Line of the first occurrence of `needle` in BASE + section (1-based).
    fn line_of(section: &str, needle: &str) -> usize {
        let text = format!("{BASE}\n{section}");
        let at = text.find(needle).unwrap();
        text[..at].matches('\n').count() + 1
    }

    #[test]
    fn no_section_no_controller() {
        assert_eq!(load("").unwrap(), None);
    }

    #[test]
    fn defaults_and_full_section() {
        let c = load("[controller.linear]\ndamping = 3000.0\n")
            .unwrap()
            .unwrap();
        assert_eq!(c, ControllerConfig::linear(3000.0));
        let full = r#"[controller]
law = "pid"
delay_samples = 2
velocity_cutoff_hz = 800.0
lift_off_ramp_s = 0.5

[controller.linear]
stiffness = 7e5
damping = 2000.0

[controller.pid]
proportional = 6500.0
integral = 1e4
derivative = 5.0

[[controller.notch]]
frequency_hz = 77.5
width_hz = 10.0
depth_db = 30.0
bearing = "b"

[[controller.notch]]
frequency_hz = 39.3
width_hz = 4.0
"#;
        let c = load(full).unwrap().unwrap();
        assert_eq!(
            c.law,
            Law::Pid {
                proportional_a_per_m: 6500.0,
                integral_a_per_m_s: 1e4,
                derivative_a_s_per_m: 5.0,
            }
        );
        assert_eq!(
            (c.delay_samples, c.velocity_cutoff_hz, c.lift_off_ramp_s),
            (2, 800.0, 0.5)
        );
        assert_eq!(c.notches.len(), 2);
        assert_eq!(c.notches[0].bearing.as_deref(), Some("b"));
        assert_eq!(
            c.notches[1].spec,
            NotchSpec {
                frequency_hz: 39.3,
                width_hz: 4.0,
                depth_db: f64::INFINITY,
            }
        );
    }

    /// Each bad value names its line and dotted key.
    #[test]
    fn errors_name_line_and_key() {
        let s = "[controller]\nlaw = \"pid\"\n";
        let (line, key, msg) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (line_of(s, "law ="), "controller.pid")
        );
        assert!(msg.contains("[controller.pid]"), "{msg}");

        let s = "[controller]\nlaw = \"bang-bang\"\n[controller.linear]\ndamping = 1.0\n";
        let (line, key, _) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (line_of(s, "law ="), "controller.law")
        );

        let s = "[controller]\ndelay_samples = -1\n[controller.linear]\ndamping = 1.0\n";
        let (line, key, _) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (line_of(s, "delay_samples"), "controller.delay_samples")
        );

        let s = "[controller.linear]\ndamping = 1.0\nstiffness = -5.0\n";
        let (line, key, _) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (line_of(s, "stiffness = -5"), "controller.linear.stiffness")
        );

        let s = "[controller.linear]\ndamping = 1.0\n[[controller.notch]]\nfrequency_hz = 50.0\n\
                 width_hz = 5.0\n[[controller.notch]]\nfrequency_hz = 2600.0\nwidth_hz = 5.0\n";
        let (line, key, msg) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (
                line_of(s, "frequency_hz = 2600"),
                "controller.notch[1].frequency_hz"
            )
        );
        assert!(msg.contains("Nyquist"), "{msg}");

        let s = "[controller.linear]\ndamping = 1.0\n[[controller.notch]]\nfrequency_hz = 50.0\n\
                 width_hz = 5.0\nbearing = \"c\"\n";
        let (_, key, _) = error(s);
        assert_eq!(key, "controller.notch[0].bearing");

        let s = "[controller.linear]\ndamping = 1.0\nstifness = 1e6\n";
        let (line, key, _) = error(s);
        assert_eq!(
            (line, key.as_str()),
            (line_of(s, "stifness"), "controller.linear.stifness")
        );
    }
}

#[cfg(test)]
mod rsm {
    use crate::config::Rig;
    use amb_core::control::ControllerConfig;

    /// The linear law with the default stiffness, delay and filter; its damping is the one
    /// `amb-hil design` derives (checked in `tests/stability.rs`).
    #[test]
    fn rsm_rig_has_the_linear_law_with_default_stiffness() {
        let rig =
            Rig::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../hil/rsm.toml").as_ref()).unwrap();
        let c = match rig.controller.as_ref().map(|c| c.law) {
            Some(amb_core::control::Law::Linear {
                damping_n_s_per_m, ..
            }) => damping_n_s_per_m,
            other => panic!("{other:?}"),
        };
        assert_eq!(rig.controller, Some(ControllerConfig::linear(c)));
    }
}
