//! The FMU's C entry points (`crates/amb-fmu/src/fmi3.rs`, `fmi2.rs`) called in-process as an
//! importer calls them: calls in the wrong state, a communication step that is not a whole
//! number of plant steps, a diverged plant and a touchdown overload each return `fmi3Error`
//! with one logged line (and never panic into the caller); a whole multiple of the step is
//! accepted; the parameters act at instantiation; `amb-hil fmu --set` lands in the FMU's rig.

mod common;

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::Path;
use std::sync::Mutex;

use amb_fmu::fmi3::*;
use amb_fmu::instance::{token, RIG_RESOURCE};
use amb_fmu::layout::Layout;
use amb_rig::config::{Rig, Source};

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// The log so far (a failed test's panic while holding it does not hide it from the others).
fn log() -> std::sync::MutexGuard<'static, Vec<String>> {
    LOG.lock().unwrap_or_else(|e| e.into_inner())
}

unsafe extern "C" fn log_message(
    _env: *mut c_void,
    status: i32,
    _category: *const c_char,
    message: *const c_char,
) {
    let m = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    log().push(format!("[{status}] {m}"));
}

/// The last message logged whose text contains `what` (panics with the log if none).
fn logged(what: &str) -> String {
    let log = log();
    log.iter()
        .rev()
        .find(|m| m.contains(what))
        .cloned()
        .unwrap_or_else(|| panic!("no logged message with `{what}` in {log:?}"))
}

struct Imported {
    ptr: *mut c_void,
    layout: Layout,
}

impl Imported {
    /// Instantiates the FMU of the rig text `text` (resources in a fresh folder, named by
    /// its path, or by a `file:` URI when `name` starts with `uri`).
    fn new(name: &str, text: &str) -> Imported {
        let dir = common::cli::fresh_dir("fmu-api", name);
        std::fs::write(dir.join(RIG_RESOURCE), text).unwrap();
        let c = |s: &str| CString::new(s).unwrap();
        let resources = if name.starts_with("uri") {
            format!("file://{}/", dir.display())
        } else {
            format!("{}/", dir.display())
        };
        let (n, t, r) = (c(name), c(&token(text)), c(&resources));
        let ptr = unsafe {
            fmi3InstantiateCoSimulation(
                n.as_ptr(),
                t.as_ptr(),
                r.as_ptr(),
                false,
                true,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message),
                std::ptr::null(),
            )
        };
        assert!(!ptr.is_null(), "instantiation failed: {:?}", log());
        let layout = Layout::of(&Rig::from_source(&Source::inline("rig", text)).unwrap()).unwrap();
        Imported { ptr, layout }
    }

    fn vr(&self, name: &str) -> u32 {
        self.layout
            .variables
            .iter()
            .position(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable {name}")) as u32
    }

    fn set_f64(&self, name: &str, x: f64) -> i32 {
        unsafe { fmi3SetFloat64(self.ptr, &self.vr(name), 1, &x, 1) }
    }

    fn get_f64(&self, name: &str) -> f64 {
        let mut x = f64::NAN;
        let s = unsafe { fmi3GetFloat64(self.ptr, &self.vr(name), 1, &mut x, 1) };
        assert_eq!(s, OK, "get {name}: {:?}", log());
        x
    }

    fn init(&self) {
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(self.ptr, false, 0.0, 0.0, false, 0.0),
                OK
            );
            assert_eq!(fmi3ExitInitializationMode(self.ptr), OK, "{:?}", log());
        }
    }

    fn step(&self, t: f64, h: f64) -> i32 {
        let (mut a, mut b, mut c, mut last) = (true, true, true, f64::NAN);
        unsafe { fmi3DoStep(self.ptr, t, h, false, &mut a, &mut b, &mut c, &mut last) }
    }
}

impl Drop for Imported {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.ptr) };
    }
}

fn rsm_text() -> String {
    amb_fmu::package::rig_resource(Path::new("hil/rsm.toml"))
        .unwrap()
        .0
}

/// `text` with `key = value` set in `[table]` (or in `[[table]]`'s first entry).
fn with(text: &str, table: &str, key: &str, value: toml_edit::Item) -> String {
    let mut doc: toml_edit::DocumentMut = text.parse().unwrap();
    match &mut doc[table] {
        toml_edit::Item::ArrayOfTables(a) => a.get_mut(0).unwrap()[key] = value,
        t => t[key] = value,
    }
    doc.to_string()
}

/// Wrong state, wrong step, wrong parameter time: refused with a message; a step of three
/// plant periods advances time by exactly three periods.
#[test]
fn calls_in_the_wrong_state_and_odd_steps_are_refused() {
    // Its resources named by a `file:` URI, as FMI 2.0 names them (accepted too).
    let fmu = Imported::new("uri-states", &rsm_text());
    let period = fmu.layout.step_s;
    assert_eq!(fmu.step(0.0, period), ERROR);
    assert!(logged("fmi3DoStep").contains("not allowed in state Instantiated"));
    let mut x = 0.0;
    let s = unsafe { fmi3GetFloat64(fmu.ptr, &fmu.vr("sensor.lower.x"), 1, &mut x, 1) };
    assert_eq!(s, ERROR, "outputs are not readable before initialization");
    fmu.init();
    assert_eq!(fmu.step(0.0, 1.5 * period), ERROR);
    assert!(logged("whole multiple").contains(&format!("{period} s")));
    assert_eq!(fmu.step(0.0, 3.0 * period), OK, "{:?}", log());
    assert_eq!(fmu.get_f64("time"), 3.0 * period);
    assert_eq!(
        fmu.step(0.0, period),
        ERROR,
        "the FMU is at 3 periods, not 0"
    );
    assert!(logged("communication point").contains("but the FMU is at"));
    assert_eq!(fmu.set_f64("initial_speed", 5.0), ERROR);
    assert!(logged("initial_speed").contains("cannot be set in state StepMode"));
    assert_eq!(fmu.set_f64("coil.lower.x.command", f64::NAN), ERROR);
    assert!(logged("not a finite number").contains("coil.lower.x.command"));
    assert_eq!(fmu.set_f64("coil.lower.x.command", 0.5), OK);
    unsafe {
        assert_eq!(fmi3Terminate(fmu.ptr), OK);
        assert_eq!(fmi3Terminate(fmu.ptr), ERROR);
        assert_eq!(fmi3Reset(fmu.ptr), OK);
    }
    // After the reset, the parameters may be set again.
    assert_eq!(fmu.set_f64("initial_speed", 5.0), OK);
}

/// A plant that diverges (a linear bearing far too stiff for one substep, as the CLI tests'
/// `DIVERGING_OVERRIDES`, with a command on the other bearing to seed it) ends `fmi3DoStep` with `fmi3Error` and the plant's message; the
/// instance is then in the error state.
#[test]
fn a_diverged_plant_is_an_error_not_a_crash() {
    let mut text = rsm_text();
    text = with(&text, "bearing", "type", toml_edit::value("linear"));
    text = with(&text, "bearing", "stiffness", toml_edit::value(1e11));
    text = with(&text, "loop", "substeps", toml_edit::value(1));
    text = with(&text, "amplifier", "input_dead_zone", toml_edit::value(0.0));
    // Without catchers, which would stop it first (a touchdown overload, the next test).
    let mut doc: toml_edit::DocumentMut = text.parse().unwrap();
    doc.remove("touchdown");
    let text = doc.to_string();
    let fmu = Imported::new("diverge", &text);
    fmu.init();
    // A command on the remaining AMB seeds the instability (no controller, no noise current).
    assert_eq!(fmu.set_f64("coil.upper.x.command", 0.5), OK);
    let period = fmu.layout.step_s;
    let mut status = OK;
    let mut steps = 0;
    while status == OK && steps < 10_000 {
        status = fmu.step(steps as f64 * period, period);
        steps += 1;
    }
    assert_eq!(status, ERROR, "no divergence in {steps} steps");
    assert!(logged("not finite").starts_with("[3] diverge: at t = "));
    assert_eq!(fmu.step(steps as f64 * period, period), ERROR);
    assert!(logged("fmi3DoStep").contains("state Error"));
}

/// A rotor pushed into a soft catcher (contact stiffness 1e5 N/m; the coil force of the
/// full control current pushes it millimetres deep) is a touchdown overload: `fmi3Error`.
#[test]
fn a_touchdown_overload_is_an_error() {
    let text = with(
        &rsm_text(),
        "touchdown",
        "contact_stiffness",
        toml_edit::value(1e5),
    );
    let fmu = Imported::new("overload", &text);
    fmu.init();
    assert_eq!(fmu.set_f64("coil.lower.x.command", 5.0), OK);
    let period = fmu.layout.step_s;
    let mut status = OK;
    let mut steps = 0;
    while status == OK && steps < 20_000 {
        status = fmu.step(steps as f64 * period, period);
        steps += 1;
    }
    assert_eq!(status, ERROR, "no overload in {steps} steps");
    let m = logged("touchdown overload");
    assert!(m.contains("beyond its clearance 0.00025 m"), "{m}");
}

/// The FMI 2.0 entry points over the same instance: instantiation from a `file:` URI with a
/// space in it, a step that is not a whole number of periods refused, three periods
/// accepted, the seed as an Integer, and calls in the wrong state refused.
#[test]
fn fmi2_entry_points_follow_the_same_rules() {
    use amb_fmu::fmi2;
    let text = rsm_text();
    let dir = common::cli::fresh_dir("fmu-api", "fmi2 space");
    std::fs::write(dir.join(RIG_RESOURCE), &text).unwrap();
    let layout = Layout::of(&Rig::from_source(&Source::inline("rig", &text)).unwrap()).unwrap();
    let vr = |name: &str| {
        layout
            .variables
            .iter()
            .position(|v| v.name == name)
            .unwrap() as u32
    };
    let uri = format!("file://{}/", dir.display()).replace(' ', "%20");
    let c = |s: &str| CString::new(s).unwrap();
    let (n, g, r) = (c("fmi2"), c(&token(&text)), c(&uri));
    let callbacks = fmi2::CallbackFunctions {
        logger: None,
        allocate_memory: std::ptr::null(),
        free_memory: std::ptr::null(),
        step_finished: std::ptr::null(),
        component_environment: std::ptr::null_mut(),
    };
    unsafe {
        let bad = c("{not-the-guid}");
        let refused =
            fmi2::fmi2Instantiate(n.as_ptr(), 1, bad.as_ptr(), r.as_ptr(), &callbacks, 0, 0);
        assert!(refused.is_null(), "a wrong GUID is refused");
        let fmu = fmi2::fmi2Instantiate(n.as_ptr(), 1, g.as_ptr(), r.as_ptr(), &callbacks, 0, 0);
        assert!(!fmu.is_null(), "instantiation from {uri}");
        let period = layout.step_s;
        assert_eq!(fmi2::fmi2DoStep(fmu, 0.0, period, 0), fmi2::ERROR);
        assert_eq!(fmi2::fmi2SetInteger(fmu, &vr("seed"), 1, &-1), fmi2::ERROR);
        assert_eq!(fmi2::fmi2SetInteger(fmu, &vr("seed"), 1, &42), fmi2::OK);
        assert_eq!(
            fmi2::fmi2SetupExperiment(fmu, 0, 0.0, 0.0, 0, 0.0),
            fmi2::OK
        );
        assert_eq!(fmi2::fmi2EnterInitializationMode(fmu), fmi2::OK);
        assert_eq!(fmi2::fmi2ExitInitializationMode(fmu), fmi2::OK);
        let mut seed = 0;
        assert_eq!(
            fmi2::fmi2GetInteger(fmu, &vr("seed"), 1, &mut seed),
            fmi2::OK
        );
        assert_eq!(seed, 42);
        assert_eq!(fmi2::fmi2DoStep(fmu, 0.0, 1.5 * period, 0), fmi2::ERROR);
        assert_eq!(fmi2::fmi2DoStep(fmu, 0.0, 3.0 * period, 0), fmi2::OK);
        let mut t = f64::NAN;
        assert_eq!(fmi2::fmi2GetReal(fmu, &vr("time"), 1, &mut t), fmi2::OK);
        assert_eq!(t, 3.0 * period);
        let mut last = f64::NAN;
        assert_eq!(fmi2::fmi2GetRealStatus(fmu, 2, &mut last), fmi2::OK);
        assert_eq!(last, t);
        let mut on = -1;
        assert_eq!(
            fmi2::fmi2GetBoolean(fmu, &vr("drive.enable"), 1, &mut on),
            fmi2::OK
        );
        assert_eq!(on, 1);
        assert_eq!(fmi2::fmi2Terminate(fmu), fmi2::OK);
        assert_eq!(fmi2::fmi2DoStep(fmu, t, period, 0), fmi2::ERROR);
        fmi2::fmi2FreeInstance(fmu);
    }
}

/// `amb-hil fmu --set` writes the overrides into the FMU's rig: the fixed step follows a
/// changed loop rate, and a bad override is refused naming it, as `simulate` refuses it.
#[test]
fn set_overrides_go_into_the_fmus_rig() {
    let sets = amb_rig::config::parse_sets(&["loop.rate_hz=10000".into()]).unwrap();
    let (text, rig) =
        amb_fmu::package::rig_resource_with(Path::new("hil/rsm.toml"), &sets).unwrap();
    assert_eq!(Layout::of(&rig).unwrap().step_s, 1.0 / 10_000.0);
    let again = Rig::from_source(&Source::inline("rig", &text)).unwrap();
    assert_eq!(again.loop_rate_hz, 10_000.0, "the resource's text has it");
    assert!(!text.contains("[can]"), "the [can] section is left out");
    let bad = amb_rig::config::parse_sets(&["loop.rate_hz=-5".into()]).unwrap();
    let e = amb_fmu::package::rig_resource_with(Path::new("hil/rsm.toml"), &bad).unwrap_err();
    assert!(e.to_string().starts_with("--set loop.rate_hz=-5: "), "{e}");
}

/// The parameters act at instantiation: the same seed gives the same noisy readings, another
/// seed others, `sensor_noise = false` readings of 0 m (the centred rotor moves less than an
/// ADC count in 4 ms);
/// `initial_speed` is where the drive starts from, and the parameters read back.
#[test]
fn parameters_act_at_instantiation() {
    let text = rsm_text();
    let readings = |seed: u64, noise: bool| -> (Vec<f64>, f64) {
        let fmu = Imported::new(&format!("param-{seed}-{noise}"), &text);
        unsafe {
            assert_eq!(fmi3SetUInt64(fmu.ptr, &fmu.vr("seed"), 1, &seed, 1), OK);
            assert_eq!(
                fmi3SetBoolean(fmu.ptr, &fmu.vr("sensor_noise"), 1, &noise, 1),
                OK
            );
        }
        assert_eq!(fmu.set_f64("initial_speed", 12.5), OK);
        assert_eq!(fmu.set_f64("inner_damping.log_decrement", 0.1), OK);
        fmu.init();
        let period = fmu.layout.step_s;
        let mut x = Vec::new();
        for k in 0..20 {
            assert_eq!(fmu.step(k as f64 * period, period), OK);
            x.push(fmu.get_f64("sensor.upper.y"));
        }
        let mut back = 0;
        unsafe { assert_eq!(fmi3GetUInt64(fmu.ptr, &fmu.vr("seed"), 1, &mut back, 1), OK) };
        assert_eq!(back, seed);
        assert_eq!(fmu.get_f64("inner_damping.log_decrement"), 0.1);
        (x, fmu.get_f64("rotor.speed"))
    };
    let (a, speed) = readings(3, true);
    // The speed command is 0 Hz (its start value): the drive slows at the rig's 1 Hz/s for
    // the 20 steps of 0.2 ms.
    let expected = 12.5 - 1.0 * 20.0 * 2e-4;
    assert!(
        (speed - expected).abs() < 1e-9 * expected,
        "speed {speed} Hz, not {expected}"
    );
    assert_eq!(readings(3, true).0, a, "same seed, same readings");
    assert_ne!(readings(4, true).0, a, "another seed, other readings");
    assert!(a.iter().any(|&x| x != 0.0), "noise on: {a:?}");
    let (quiet, _) = readings(3, false);
    // The rotor moves under the unbalance by far less than one ADC count (0.05 µm) in 4 ms.
    assert!(quiet.iter().all(|&x| x == 0.0), "noise off: {quiet:?}");
}
