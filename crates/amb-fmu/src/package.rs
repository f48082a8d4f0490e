//! `amb-hil fmu`: the `.fmu` archive of a rig — `modelDescription.xml` generated from the
//! rig's [`Layout`] (FMI 3.0, or 2.0), the shared library of this crate under
//! `binaries/x86_64-linux/` (2.0: `binaries/linux64/`), and the
//! rig TOML (without its `[can]` section, which names files outside the FMU and which the
//! plant does not use) under `resources/`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use amb_rig::config::{Override, Rig, Source};
use amb_rig::{Error, Result};

use crate::instance::{token, RIG_RESOURCE};
use crate::layout::{fmt_f64, Causality, Layout, Type, Variable, UNITS};

/// The model identifier: the library's name inside the FMU (`amb_fmu.so`).
pub const MODEL_IDENTIFIER: &str = "amb_fmu";

/// The FMI version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi {
    /// FMI 3.0 co-simulation (the default).
    V3,
    /// FMI 2.0 co-simulation, for tools that import only 2.0.
    V2,
}

impl Fmi {
    /// `--fmi 3` or `--fmi 2`.
    pub fn from_major(major: u8) -> Result<Fmi> {
        match major {
            3 => Ok(Fmi::V3),
            2 => Ok(Fmi::V2),
            m => Err(Error::Usage(format!("--fmi {m}: FMI 3 or 2"))),
        }
    }

    /// The platform folder of the library under `binaries/`.
    pub fn platform(self) -> &'static str {
        match self {
            Fmi::V3 => "x86_64-linux",
            Fmi::V2 => "linux64",
        }
    }

    /// "3.0" or "2.0".
    pub fn version(self) -> &'static str {
        match self {
            Fmi::V3 => "3.0",
            Fmi::V2 => "2.0",
        }
    }
}

/// File name of the built shared library, as cargo writes it.
pub const LIBRARY_FILE: &str = "libamb_fmu.so";

/// What [`write_fmu`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// The FMU file.
    pub path: PathBuf,
    /// The rig's name.
    pub rig: String,
    /// Variables in the model description.
    pub variables: usize,
    /// Fixed step (the rig's loop period), s.
    pub step_s: f64,
    /// The FMI version.
    pub fmi: Fmi,
}

/// The shared library that belongs to the running executable: `libamb_fmu.so` beside it
/// (where `cargo build` puts the workspace's libraries), in its `deps/` (where a build of
/// `amb-hil` alone, e.g. by `cargo test`, leaves it) or, for an installed binary in
/// `PREFIX/bin`, in `PREFIX/lib/amb-hil/` (where `hil/install` puts it); the newest of them;
/// `None` when there is none.
pub fn default_library() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    let installed = dir
        .parent()
        .map(|p| p.join("lib/amb-hil").join(LIBRARY_FILE));
    [dir.join(LIBRARY_FILE), dir.join("deps").join(LIBRARY_FILE)]
        .into_iter()
        .chain(installed)
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t)
        .map(|(_, p)| p)
}

/// The rig text the FMU carries: the file at `rig_path` with the `--set` overrides
/// `overrides` written into it and without its `[can]` table, checked to load as a rig with
/// a plant (an error names the file's line or the override, as `simulate` does).
pub fn rig_resource_with(rig_path: &Path, overrides: &[Override]) -> Result<(String, Rig)> {
    let source = Source::read(rig_path)?;
    Rig::from_source(&source.clone().with_overrides(overrides))?.plant_config()?;
    let mut doc: toml_edit::DocumentMut =
        source.text.parse().map_err(|e: toml_edit::TomlError| {
            Error::Usage(format!("{}: {}", rig_path.display(), e.message().trim()))
        })?;
    for ov in overrides {
        amb_rig::config::overrides::apply(doc.as_table_mut(), ov, 0)
            .map_err(|m| ov.error(&ov.key, &m))?;
    }
    doc.remove("can");
    let text = doc.to_string();
    let rig = Rig::from_source(&Source::inline(&rig_path.display().to_string(), &text))?;
    rig.plant_config()?;
    Ok((text, rig))
}

/// [`rig_resource_with`] without overrides.
pub fn rig_resource(rig_path: &Path) -> Result<(String, Rig)> {
    rig_resource_with(rig_path, &[])
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// A variable's FMI causality and variability, the same words in FMI 3.0 and 2.0: parameters
/// are fixed, real signals continuous, integer and Boolean ones discrete.
fn causality_and_variability(v: &Variable) -> (&'static str, &'static str) {
    match (v.causality, v.ty) {
        (Causality::Independent, _) => ("independent", "continuous"),
        (Causality::Parameter, _) => ("parameter", "fixed"),
        (Causality::Input, Type::Float64) => ("input", "continuous"),
        (Causality::Output, Type::Float64) => ("output", "continuous"),
        (Causality::Input, _) => ("input", "discrete"),
        (Causality::Output, _) => ("output", "discrete"),
    }
}

/// The parts of `modelDescription.xml` that FMI 3.0 and 2.0 write alike: the units, the one
/// log category (the error status is `fmi3Error` or `fmi2Error`, by `api`) and the default
/// experiment, one period `step` (s) per step.
fn units_logs_and_experiment(w: &mut String, api: &str, step: &str) {
    // Writing to a String cannot fail.
    let _ = writeln!(w, "  <UnitDefinitions>");
    for (name, base) in UNITS {
        let _ = writeln!(w, r#"    <Unit name="{name}"><BaseUnit {base}/></Unit>"#);
    }
    let _ = writeln!(w, "  </UnitDefinitions>");
    let _ = writeln!(w, "  <LogCategories>");
    let _ = writeln!(
        w,
        r#"    <Category name="logStatusError" description="why a call returned {api}Error"/>"#
    );
    let _ = writeln!(w, "  </LogCategories>");
    let _ = writeln!(
        w,
        r#"  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="{step}"/>"#
    );
}

/// `modelDescription.xml` of `rig` (whose text is `rig_text`) for FMI 3.0 co-simulation.
pub fn model_description(rig: &Rig, rig_text: &str) -> Result<String> {
    let layout = Layout::of(rig)?;
    let step = fmt_f64(layout.step_s);
    let mut x = String::new();
    let w = &mut x;
    // Writing to a String cannot fail.
    let _ = writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        w,
        r#"<fmiModelDescription fmiVersion="3.0" modelName="{}" description="{}" generationTool="amb-hil {}" instantiationToken="{}" variableNamingConvention="flat">"#,
        escape(&rig.name),
        escape(&format!(
            "{} — the plant of amb-hil (flexible rotor on active magnetic bearings); \
             fixed step {step} s, the rig's loop period",
            rig.description
        )),
        env!("CARGO_PKG_VERSION"),
        token(rig_text),
    );
    let _ = writeln!(
        w,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="{step}" hasEventMode="false" canGetAndSetFMUState="false" canSerializeFMUState="false" canBeInstantiatedOnlyOncePerProcess="false"/>"#
    );
    units_logs_and_experiment(w, "fmi3", &step);
    let _ = writeln!(w, "  <ModelVariables>");
    for (vr, v) in layout.variables.iter().enumerate() {
        let element = match v.ty {
            Type::Float64 => "Float64",
            Type::UInt64 => "UInt64",
            Type::Boolean => "Boolean",
        };
        let (causality, variability) = causality_and_variability(v);
        let _ = write!(
            w,
            r#"    <{element} name="{}" valueReference="{vr}" causality="{causality}" variability="{variability}""#,
            escape(&v.name)
        );
        if let Some(unit) = v.unit {
            let _ = write!(w, r#" unit="{unit}""#);
        }
        if let Some(start) = &v.start {
            let _ = write!(w, r#" start="{start}""#);
        }
        let _ = writeln!(w, r#" description="{}"/>"#, escape(&v.description));
    }
    let _ = writeln!(w, "  </ModelVariables>");
    let _ = writeln!(w, "  <ModelStructure>");
    let outputs: Vec<usize> = (0..layout.variables.len())
        .filter(|&i| layout.variables[i].causality == Causality::Output)
        .collect();
    // No output depends directly on an input: a command acts through the amplifier and the
    // rotor over the next step (no algebraic loop with a controller in the importer).
    for vr in &outputs {
        let _ = writeln!(w, r#"    <Output valueReference="{vr}" dependencies=""/>"#);
    }
    for vr in &outputs {
        let _ = writeln!(w, r#"    <InitialUnknown valueReference="{vr}"/>"#);
    }
    let _ = writeln!(w, "  </ModelStructure>");
    let _ = writeln!(w, "</fmiModelDescription>");
    Ok(x)
}

/// `modelDescription.xml` of `rig` (whose text is `rig_text`) for FMI 2.0 co-simulation: the
/// same variables and value references as [`model_description`], the seed an `Integer`.
pub fn model_description_fmi2(rig: &Rig, rig_text: &str) -> Result<String> {
    let layout = Layout::of(rig)?;
    let step = fmt_f64(layout.step_s);
    let mut x = String::new();
    let w = &mut x;
    let _ = writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        w,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" generationTool="amb-hil {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        escape(&rig.name),
        token(rig_text),
        escape(&format!(
            "{} — the plant of amb-hil (flexible rotor on active magnetic bearings); \
             fixed step {step} s, the rig's loop period",
            rig.description
        )),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        w,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false"/>"#
    );
    units_logs_and_experiment(w, "fmi2", &step);
    let _ = writeln!(w, "  <ModelVariables>");
    for (vr, v) in layout.variables.iter().enumerate() {
        let (causality, variability) = causality_and_variability(v);
        let _ = writeln!(
            w,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" causality="{causality}" variability="{variability}" description="{}">"#,
            escape(&v.name),
            escape(&v.description)
        );
        let element = match v.ty {
            Type::Float64 => "Real",
            Type::UInt64 => "Integer",
            Type::Boolean => "Boolean",
        };
        let _ = write!(w, "      <{element}");
        if let Some(unit) = v.unit {
            let _ = write!(w, r#" unit="{unit}""#);
        }
        if let Some(start) = &v.start {
            let _ = write!(w, r#" start="{start}""#);
        }
        let _ = writeln!(w, "/>");
        let _ = writeln!(w, "    </ScalarVariable>");
    }
    let _ = writeln!(w, "  </ModelVariables>");
    let _ = writeln!(w, "  <ModelStructure>");
    // FMI 2.0 names variables by their 1-based index in ModelVariables.
    let outputs: Vec<usize> = (0..layout.variables.len())
        .filter(|&i| layout.variables[i].causality == Causality::Output)
        .map(|i| i + 1)
        .collect();
    let _ = writeln!(w, "    <Outputs>");
    for i in &outputs {
        let _ = writeln!(w, r#"      <Unknown index="{i}" dependencies=""/>"#);
    }
    let _ = writeln!(w, "    </Outputs>");
    let _ = writeln!(w, "    <InitialUnknowns>");
    for i in &outputs {
        let _ = writeln!(w, r#"      <Unknown index="{i}"/>"#);
    }
    let _ = writeln!(w, "    </InitialUnknowns>");
    let _ = writeln!(w, "  </ModelStructure>");
    let _ = writeln!(w, "</fmiModelDescription>");
    Ok(x)
}

/// What [`write_fmu`] writes.
#[derive(Debug, Clone)]
pub struct FmuSpec<'a> {
    /// The rig file.
    pub rig: &'a Path,
    /// `--set` overrides written into the FMU's rig (any key: the variables follow).
    pub overrides: &'a [Override],
    /// The FMU file.
    pub out: &'a Path,
    /// The shared library (`None`: [`default_library`]).
    pub library: Option<&'a Path>,
    /// The FMI version.
    pub fmi: Fmi,
}

/// Writes the FMU of `spec`.
pub fn write_fmu(spec: &FmuSpec) -> Result<Written> {
    let FmuSpec {
        rig: rig_path,
        overrides,
        out,
        library,
        fmi,
    } = *spec;
    let library = match library {
        Some(l) => l.to_path_buf(),
        None => default_library().ok_or_else(|| {
            Error::Usage(format!(
                "no {LIBRARY_FILE} next to this executable: build the workspace \
                 (`cargo build`, which builds crates/amb-fmu) or pass --library"
            ))
        })?,
    };
    let binary = std::fs::read(&library).map_err(|e| Error::io(&library, e))?;
    let (text, rig) = rig_resource_with(rig_path, overrides)?;
    if fmi == Fmi::V2 && Layout::of(&rig)?.seed > i32::MAX as u64 {
        return Err(Error::Usage(format!(
            "{}: [model] seed does not fit an FMI 2.0 Integer (at most {})",
            rig_path.display(),
            i32::MAX
        )));
    }
    let xml = match fmi {
        Fmi::V3 => model_description(&rig, &text)?,
        Fmi::V2 => model_description_fmi2(&rig, &text)?,
    };
    let layout = Layout::of(&rig)?;
    let io = |e: std::io::Error| Error::io(out, e);
    let zip_err = |e: zip::result::ZipError| Error::io(out, std::io::Error::other(e));
    let file = std::fs::File::create(out).map_err(io)?;
    let mut zip = zip::ZipWriter::new(file);
    let deflated = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), xml.as_bytes(), 0o644),
        (
            format!("binaries/{}/{MODEL_IDENTIFIER}.so", fmi.platform()),
            &binary,
            0o755,
        ),
        (format!("resources/{RIG_RESOURCE}"), text.as_bytes(), 0o644),
    ];
    for (name, bytes, mode) in entries {
        zip.start_file(name, deflated.unix_permissions(mode))
            .map_err(zip_err)?;
        zip.write_all(bytes).map_err(io)?;
    }
    zip.finish().map_err(zip_err)?;
    Ok(Written {
        path: out.to_path_buf(),
        rig: rig.name.clone(),
        variables: layout.variables.len(),
        step_s: layout.step_s,
        fmi,
    })
}
