//! The rig file (`hil/*.toml`): one file describes a test rig — rotor, bearings, sensors and
//! the modal model now; electromagnets, amplifiers, controller, loop and CAN as those layers
//! land. Sections a command does not need stay optional.

use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use super::plant::{self, RawBearing, RawSensor};
use super::range::ranges;
use super::Source;
use crate::{Error, Result};
use amb_core::plant::PlantConfig;
use amb_core::rotor::{
    Disk, Joint, Material, Orientation, RotorSpec, Segment, StationKind, StationSpec, Support,
};

/// Default target length of one finite element when `elements` is not given, m.
pub const DEFAULT_ELEMENT_LENGTH_M: f64 = 0.1;

// ---------------------------------------------------------------- raw (serde) types

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRig {
    rig: Option<RawMeta>,
    rotor: RawRotor,
    #[serde(default)]
    bearing: Vec<RawBearing>,
    #[serde(default)]
    sensor: Vec<RawSensor>,
    model: RawModel,
    #[serde(default)]
    touchdown: Vec<plant::RawTouchdown>,
    #[serde(default)]
    unbalance: Vec<plant::RawUnbalance>,
    #[serde(default)]
    cross_coupling: Vec<plant::RawCrossCoupling>,
    inner_damping: Option<plant::RawInnerDamping>,
    damping: Option<plant::RawDamping>,
    amplifier: Option<plant::RawAmplifier>,
    current_sensor: Option<plant::RawChannel>,
    drive: Option<plant::RawDrive>,
    #[serde(rename = "loop")]
    loop_: Option<RawLoop>,
    controller: Option<super::controller::RawController>,
    can: Option<super::can::RawCan>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoop {
    rate_hz: Spanned<f64>,
    substeps: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeta {
    name: Option<String>,
    description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRotor {
    orientation: Spanned<String>,
    material: Option<RawMaterial>,
    segment: Vec<RawSegment>,
    #[serde(default)]
    disk: Vec<RawDisk>,
}

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    youngs_modulus: Option<Spanned<f64>>,
    density: Option<Spanned<f64>>,
    poisson_ratio: Option<Spanned<f64>>,
    shear_modulus: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    /// Free text, for the reader of the file.
    #[serde(rename = "name")]
    _name: Option<String>,
    length: Spanned<f64>,
    outer_diameter: Spanned<f64>,
    inner_diameter: Option<Spanned<f64>>,
    elements: Option<Spanned<i64>>,
    material: Option<RawMaterial>,
    clutch: Option<RawClutch>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawClutch {
    lateral_stiffness: Spanned<f64>,
    angular_stiffness: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDisk {
    name: Option<String>,
    position: Spanned<f64>,
    mass: Spanned<f64>,
    polar_inertia: Spanned<f64>,
    diametral_inertia: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    modes: Spanned<i64>,
    gravity: Option<Spanned<f64>>,
    seed: Option<Spanned<i64>>,
}

// ---------------------------------------------------------------- validated types

/// A displacement sensor of the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSpec {
    /// Name, e.g. `upper`.
    pub name: String,
    /// Axial position, m.
    pub position_m: f64,
    /// Index into [`Rig::bearings`] of the AMB axis pair it serves.
    pub bearing: usize,
}

/// A validated rig file.
#[derive(Debug, Clone)]
pub struct Rig {
    /// Rig name (`[rig] name`, else the file stem).
    pub name: String,
    /// Free text from `[rig] description`.
    pub description: String,
    /// Rotor geometry, supports and stations for the model.
    pub rotor: RotorSpec,
    /// Bearings in file order (the supports of `rotor`, same order).
    pub bearings: Vec<Support>,
    /// Sensors in file order.
    pub sensors: Vec<SensorSpec>,
    /// Eigenmodes kept per transverse direction, n.
    pub modes: usize,
    /// Sensor polling rate = plant step rate, Hz (`[loop] rate_hz`, default 10 kHz).
    pub loop_rate_hz: f64,
    /// Integration substeps per step (`[loop] substeps`, default 1).
    pub substeps: usize,
    /// The `[can]` section (bus, DBC and mapping), validated; `None` when absent.
    pub can: Option<super::can::CanConfig>,
    /// The built-in controller model (`[controller]`, see [`super::controller`]).
    pub controller: Option<amb_core::control::ControllerConfig>,
    /// The plant sections, validated; an error when a section the plant needs is incomplete
    /// (reported by [`Rig::plant_config`], so that `modes` works on a rotor-only rig).
    plant: std::result::Result<PlantConfig, Deferred>,
    /// The file the rig came from (relative paths in it are relative to its folder).
    pub path: std::path::PathBuf,
}

/// A plant error kept until a command needs the plant.
#[derive(Debug, Clone)]
struct Deferred {
    file: std::path::PathBuf,
    line: usize,
    key: String,
    message: String,
}

/// Default sensor polling rate, Hz.
pub const DEFAULT_LOOP_RATE_HZ: f64 = 10_000.0;

impl Rig {
    /// The plant configuration, or the error naming what the rig file lacks for it.
    pub fn plant_config(&self) -> Result<PlantConfig> {
        let mut p = self.plant.clone().map_err(|d| Error::Config {
            file: d.file,
            line: d.line,
            key: d.key,
            message: d.message,
        })?;
        // The loop rate has one home, this rig's `loop_rate_hz` ([`Rig::with_loop_rate`]).
        p.rate_hz = self.loop_rate_hz;
        p.substeps = self.substeps;
        Ok(p)
    }

    /// This rig at another loop rate (a `--rate` flag, named `origin` in errors): the one
    /// place where the rate changes, validated as `[loop] rate_hz` is — its range, and every
    /// rate-dependent value (notches below the new Nyquist frequency).
    pub fn with_loop_rate(&self, rate_hz: f64, origin: &str) -> Result<Rig> {
        super::range::flag(origin, rate_hz, super::range::ranges::LOOP_RATE_HZ)?;
        if let Some(c) = &self.controller {
            let nyquist = 0.5 * rate_hz;
            if let Some((i, n)) = c
                .notches
                .iter()
                .enumerate()
                .find(|(_, n)| n.spec.frequency_hz >= nyquist)
            {
                return Err(Error::Usage(format!(
                    "{origin} {rate_hz}: controller.notch[{i}] at {} Hz is not below the \
                     Nyquist frequency {nyquist} Hz",
                    n.spec.frequency_hz
                )));
            }
        }
        let mut r = self.clone();
        r.loop_rate_hz = rate_hz;
        Ok(r)
    }

    /// Reads and validates a rig file.
    pub fn load(path: &Path) -> Result<Rig> {
        Self::from_source(&Source::read(path)?)
    }

    /// Validates a rig text.
    pub fn from_source(src: &Source) -> Result<Rig> {
        let raw: RawRig = src.parse()?;
        let rotor = &raw.rotor;
        let orientation = orientation(src, rotor)?;
        let base = material(
            src,
            "rotor.material",
            Material::STEEL,
            rotor.material.as_ref(),
        )?;
        let (segments, total_elements) = segments(src, rotor, base)?;
        let length_m: f64 = segments.iter().map(|s| s.length_m).sum();
        let disks = disks(src, rotor, length_m)?;
        let bearings = bearings(src, &raw.bearing, length_m)?;
        let sensors = sensors(src, &raw.sensor, &bearings, length_m)?;
        let modes = modes(src, &raw.model, &segments, total_elements)?;
        let (loop_rate_hz, substeps) = loop_settings(src, raw.loop_.as_ref())?;
        let can = can(src, raw.can.as_ref(), &sensors, &bearings)?;
        let controller = raw
            .controller
            .as_ref()
            .map(|c| super::controller::controller(src, c, &bearings, loop_rate_hz))
            .transpose()?;
        let raw_plant = raw_plant(&raw);
        let stations = stations(&sensors, &raw_plant);
        let plant = plant::build(
            src,
            &raw_plant,
            &bearings,
            &segments,
            orientation == Orientation::Horizontal,
            length_m,
            loop_rate_hz,
            substeps,
            modes,
        );
        let plant = defer_missing(plant)?;
        let (name, description) = name_and_description(src, raw.rig.as_ref());
        Ok(Rig {
            name,
            description,
            rotor: RotorSpec {
                orientation,
                segments,
                disks,
                supports: bearings.clone(),
                stations,
            },
            bearings,
            sensors,
            modes,
            loop_rate_hz,
            substeps,
            plant,
            path: src.path.clone(),
            controller,
            can,
        })
    }
}

/// `rotor.orientation`: "vertical" or "horizontal" (gravity acts laterally).
fn orientation(src: &Source, rotor: &RawRotor) -> Result<Orientation> {
    match rotor.orientation.get_ref().as_str() {
        "vertical" => Ok(Orientation::Vertical),
        "horizontal" => Ok(Orientation::Horizontal),
        other => Err(src.error_at(
            &rotor.orientation,
            "rotor.orientation",
            format!("`{other}` is not one of \"vertical\", \"horizontal\""),
        )),
    }
}

/// The `[[rotor.segment]]`s in file order (lengths and diameters in m, `base` the material
/// where a segment gives none) and the number of finite elements they make.
fn segments(src: &Source, rotor: &RawRotor, base: Material) -> Result<(Vec<Segment>, usize)> {
    if rotor.segment.is_empty() {
        return Err(src.error_at(&rotor.orientation, "rotor.segment", "no segments"));
    }
    let mut segments = Vec::with_capacity(rotor.segment.len());
    let mut total_elements = 0usize;
    for (i, s) in rotor.segment.iter().enumerate() {
        let key = |k: &str| format!("rotor.segment[{i}].{k}");
        let length_m = src.number(&s.length, &key("length"), ranges::SEGMENT_LENGTH_M)?;
        let outer = src.number(
            &s.outer_diameter,
            &key("outer_diameter"),
            ranges::DIAMETER_M,
        )?;
        let inner = inner_diameter(src, i, s, outer)?;
        let elements = match &s.elements {
            // ≤ 100 m / 0.1 m = 1000: the total is checked below.
            None => ((length_m / DEFAULT_ELEMENT_LENGTH_M).ceil() as usize).max(2),
            Some(v) => src.count(v, &key("elements"), ranges::ELEMENTS)?,
        };
        total_elements += elements;
        if total_elements > ranges::MAX_TOTAL_ELEMENTS {
            let at = s
                .elements
                .as_ref()
                .map_or(s.length.span().start, |e| e.span().start);
            return Err(src.error_at_offset(
                at,
                &key("elements"),
                format!(
                    "the rotor would have {total_elements} or more finite elements; at most {} \
                     (the eigen-analysis is dense; set `elements` per segment)",
                    ranges::MAX_TOTAL_ELEMENTS
                ),
            ));
        }
        let mat = material(src, &key("material"), base, s.material.as_ref())?;
        let joint = joint(src, i, s)?;
        segments.push(Segment {
            length_m,
            outer_diameter_m: outer,
            inner_diameter_m: inner,
            elements,
            material: mat,
            joint,
        });
    }
    Ok((segments, total_elements))
}

/// `rotor.segment[i].inner_diameter`, m: the bore, 0 (solid) by default, less than the
/// segment's `outer` diameter.
fn inner_diameter(src: &Source, i: usize, s: &RawSegment, outer: f64) -> Result<f64> {
    let key = |k: &str| format!("rotor.segment[{i}].{k}");
    match &s.inner_diameter {
        None => Ok(0.0),
        Some(v) => {
            let bore = super::Range::new(0.0, ranges::DIAMETER_M.max, "m");
            src.number(v, &key("inner_diameter"), bore)?;
            if *v.get_ref() >= outer {
                return Err(src.error_at(
                    v,
                    &key("inner_diameter"),
                    format!(
                        "{} m is not less than outer_diameter {outer} m",
                        v.get_ref()
                    ),
                ));
            }
            Ok(*v.get_ref())
        }
    }
}

/// How `rotor.segment[i]` joins the next one: rigid, or a flexible clutch (lateral
/// stiffness, N/m, and angular stiffness, N·m/rad).
fn joint(src: &Source, i: usize, s: &RawSegment) -> Result<Joint> {
    let key = |k: &str| format!("rotor.segment[{i}].{k}");
    Ok(match &s.clutch {
        None => Joint::Rigid,
        Some(c) => Joint::Clutch {
            lateral_stiffness_n_per_m: src.number(
                &c.lateral_stiffness,
                &key("clutch.lateral_stiffness"),
                ranges::CLUTCH_LATERAL_N_PER_M,
            )?,
            angular_stiffness_nm_per_rad: src.number(
                &c.angular_stiffness,
                &key("clutch.angular_stiffness"),
                ranges::CLUTCH_ANGULAR_NM_PER_RAD,
            )?,
        },
    })
}

/// The `[[rotor.disk]]`s on a rotor of `length_m`: position (m), mass (kg), polar and
/// diametral inertia (kg·m²).
fn disks(src: &Source, rotor: &RawRotor, length_m: f64) -> Result<Vec<Disk>> {
    let mut disks = Vec::new();
    for (i, d) in rotor.disk.iter().enumerate() {
        let key = |k: &str| format!("rotor.disk[{i}].{k}");
        disks.push(Disk {
            name: d.name.clone().unwrap_or_else(|| format!("disk{i}")),
            position_m: src.position_on_rotor(&d.position, &key("position"), length_m)?,
            mass_kg: src.number(&d.mass, &key("mass"), ranges::DISK_MASS_KG)?,
            polar_inertia_kg_m2: src.number(
                &d.polar_inertia,
                &key("polar_inertia"),
                ranges::DISK_INERTIA_KG_M2,
            )?,
            diametral_inertia_kg_m2: src.number(
                &d.diametral_inertia,
                &key("diametral_inertia"),
                ranges::DISK_INERTIA_KG_M2,
            )?,
        });
    }
    Ok(disks)
}

/// The `[[bearing]]`s as supports of the modal basis: unique name, position (m) and assigned
/// stiffness (N/m); at least one.
fn bearings(src: &Source, raw: &[RawBearing], length_m: f64) -> Result<Vec<Support>> {
    let mut bearings: Vec<Support> = Vec::new();
    for (i, b) in raw.iter().enumerate() {
        let key = |k: &str| format!("bearing[{i}].{k}");
        let name = identifier(src, &b.name, &key("name"))?;
        if bearings.iter().any(|x| x.name == name) {
            return Err(src.error_at(&b.name, &key("name"), format!("`{name}` is used twice")));
        }
        bearings.push(Support {
            name,
            position_m: src.position_on_rotor(&b.position, &key("position"), length_m)?,
            assigned_stiffness_n_per_m: src.number(
                &b.assigned_stiffness,
                &key("assigned_stiffness"),
                ranges::ASSIGNED_STIFFNESS_N_PER_M,
            )?,
        });
    }
    if bearings.is_empty() {
        return Err(src.error_at_offset(
            src.text.len(),
            "bearing",
            "no [[bearing]]: the modal basis needs the assigned stiffness of at least one",
        ));
    }
    Ok(bearings)
}

/// The `[[sensor]]`s: unique name, position (m) and the bearing whose AMB axes they serve.
fn sensors(
    src: &Source,
    raw: &[RawSensor],
    bearings: &[Support],
    length_m: f64,
) -> Result<Vec<SensorSpec>> {
    let mut sensors: Vec<SensorSpec> = Vec::new();
    for (i, s) in raw.iter().enumerate() {
        let key = |k: &str| format!("sensor[{i}].{k}");
        let name = identifier(src, &s.name, &key("name"))?;
        if sensors.iter().any(|x| x.name == name) {
            return Err(src.error_at(&s.name, &key("name"), format!("`{name}` is used twice")));
        }
        let bearing = bearings
            .iter()
            .position(|b| b.name == *s.bearing.get_ref())
            .ok_or_else(|| {
                src.error_at(
                    &s.bearing,
                    &key("bearing"),
                    format!("no [[bearing]] named `{}`", s.bearing.get_ref()),
                )
            })?;
        sensors.push(SensorSpec {
            name,
            position_m: src.position_on_rotor(&s.position, &key("position"), length_m)?,
            bearing,
        });
    }
    Ok(sensors)
}

/// `model.modes`: eigenmodes kept per direction, at most the mesh's degrees of freedom per
/// plane (`total_elements` finite elements over `segments`).
fn modes(
    src: &Source,
    model: &RawModel,
    segments: &[Segment],
    total_elements: usize,
) -> Result<usize> {
    let modes = src.count(&model.modes, "model.modes", ranges::MODES)?;
    // Two DOFs (w, β) per node per plane: a node more than elements, and one more at
    // each flexible clutch (it joins two nodes).
    let clutches = segments[..segments.len() - 1]
        .iter()
        .filter(|s| matches!(s.joint, Joint::Clutch { .. }))
        .count();
    let dofs = 2 * (total_elements + 1 + clutches);
    if modes > dofs {
        return Err(src.error_at(
            &model.modes,
            "model.modes",
            format!("{modes} modes but the mesh has only {dofs} degrees of freedom per plane"),
        ));
    }
    Ok(modes)
}

/// `[loop]`: the sensor polling rate, Hz (default [`DEFAULT_LOOP_RATE_HZ`]), and the
/// integration substeps per step (default 1).
fn loop_settings(src: &Source, raw: Option<&RawLoop>) -> Result<(f64, usize)> {
    match raw {
        None => Ok((DEFAULT_LOOP_RATE_HZ, 1)),
        Some(l) => {
            let rate = src.number(&l.rate_hz, "loop.rate_hz", ranges::LOOP_RATE_HZ)?;
            let substeps = match &l.substeps {
                None => 1,
                Some(v) => src.count(v, "loop.substeps", ranges::SUBSTEPS)?,
            };
            Ok((rate, substeps))
        }
    }
}

/// `[can]`, validated against the rig's sensor and bearing names; `None` when absent.
fn can(
    src: &Source,
    raw: Option<&super::can::RawCan>,
    sensors: &[SensorSpec],
    bearings: &[Support],
) -> Result<Option<super::can::CanConfig>> {
    match raw {
        None => Ok(None),
        Some(c) => {
            let s: Vec<&str> = sensors.iter().map(|s| s.name.as_str()).collect();
            let b: Vec<&str> = bearings.iter().map(|b| b.name.as_str()).collect();
            Ok(Some(super::can::validate(src, c, &s, &b)?))
        }
    }
}

/// The plant sections of `raw`, for [`plant::stations`] and [`plant::build`].
fn raw_plant(raw: &RawRig) -> plant::RawPlant<'_> {
    plant::RawPlant {
        bearings: &raw.bearing,
        sensors: &raw.sensor,
        current_sensor: raw.current_sensor.as_ref(),
        touchdown: &raw.touchdown,
        unbalance: &raw.unbalance,
        cross_coupling: &raw.cross_coupling,
        inner_damping: raw.inner_damping.as_ref(),
        damping: raw.damping.as_ref(),
        amplifier: raw.amplifier.as_ref(),
        drive: raw.drive.as_ref(),
        gravity: raw.model.gravity.as_ref(),
        seed: raw.model.seed.as_ref(),
    }
}

/// The stations of the modal model: the sensors', then the force stations of the plant
/// elements.
fn stations(sensors: &[SensorSpec], raw_plant: &plant::RawPlant) -> Vec<StationSpec> {
    let mut stations: Vec<StationSpec> = sensors
        .iter()
        .map(|s| StationSpec {
            name: s.name.clone(),
            kind: StationKind::Sensor,
            position_m: s.position_m,
        })
        .collect();
    stations.extend(plant::stations(raw_plant));
    stations
}

/// `plant` as the rig keeps it: a "missing" error as [`Deferred`] (reported by
/// [`Rig::plant_config`]), any other error returned now.
fn defer_missing(plant: Result<PlantConfig>) -> Result<std::result::Result<PlantConfig, Deferred>> {
    // A value error in a plant section is an error of the file; only missing sections
    // are deferred until a command needs the plant.
    match plant {
        Ok(p) => Ok(Ok(p)),
        Err(Error::Config {
            file,
            line,
            key,
            message,
        }) if message.starts_with("missing") => Ok(Err(Deferred {
            file,
            line,
            key,
            message,
        })),
        Err(e) => Err(e),
    }
}

/// `[rig] name` (else the file stem, else "rig") and `[rig] description` (else empty).
fn name_and_description(src: &Source, meta: Option<&RawMeta>) -> (String, String) {
    let name = meta
        .and_then(|m| m.name.clone())
        .or_else(|| {
            src.path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "rig".into());
    let description = meta.and_then(|m| m.description.clone()).unwrap_or_default();
    (name, description)
}

fn identifier(src: &Source, v: &Spanned<String>, key: &str) -> Result<String> {
    let s = v.get_ref();
    let ok = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(s.clone())
    } else {
        Err(src.error_at(
            v,
            key,
            format!("`{s}` is not a name (letters, digits, `_`, `-`; used in CAN mappings)"),
        ))
    }
}

fn material(
    src: &Source,
    key: &str,
    base: Material,
    raw: Option<&RawMaterial>,
) -> Result<Material> {
    let Some(raw) = raw else { return Ok(base) };
    let k = |name: &str| format!("{key}.{name}");
    let e = src.number_or(
        &raw.youngs_modulus,
        &k("youngs_modulus"),
        base.youngs_modulus_pa,
        ranges::YOUNGS_MODULUS_PA,
    )?;
    let rho = src.number_or(
        &raw.density,
        &k("density"),
        base.density_kg_per_m3,
        ranges::DENSITY_KG_PER_M3,
    )?;
    let (nu, g) = match (&raw.poisson_ratio, &raw.shear_modulus) {
        (Some(nu), Some(_)) => {
            return Err(src.error_at(
                nu,
                &k("poisson_ratio"),
                "give poisson_ratio or shear_modulus, not both",
            ))
        }
        (Some(nu), None) => {
            let x = src.number(nu, &k("poisson_ratio"), ranges::POISSON_RATIO)?;
            (x, e / (2.0 * (1.0 + x)))
        }
        (None, Some(gv)) => {
            let g = src.number(gv, &k("shear_modulus"), ranges::SHEAR_MODULUS_PA)?;
            // G = E / (2(1 + ν)) must give a Poisson's ratio in its range.
            let nu = e / (2.0 * g) - 1.0;
            if let Err(m) = ranges::POISSON_RATIO.check(nu) {
                return Err(src.error_at(
                    gv,
                    &k("shear_modulus"),
                    format!(
                        "with youngs_modulus {} Pa it gives a Poisson's ratio: {m}",
                        super::range::num(e)
                    ),
                ));
            }
            (nu, g)
        }
        (None, None) => (base.poisson_ratio, e / (2.0 * (1.0 + base.poisson_ratio))),
    };
    Ok(Material {
        youngs_modulus_pa: e,
        shear_modulus_pa: g,
        density_kg_per_m3: rho,
        poisson_ratio: nu,
    })
}
