//! The FMI 2.0 co-simulation C entry points, in the same shared library as [`crate::fmi3`]
//! (the two sets of names do not meet), for the many tools that still import only 2.0.
//!
//! Written by hand from `fmi2FunctionTypes.h` as [`crate::fmi3`] is, over the same
//! [`Instance`]: FMI 2.0's differences are its types (`fmi2Boolean` is an `int`, the seed an
//! `Integer`), its resource location (a `file:` URI), `fmi2SetupExperiment` before
//! initialization, and a variadic, printf-style logger (given the message as one `%s`).
//! Every entry point catches panics; errors are logged and returned as `fmi2Error`.

// The safety contract of every entry point is the standard's: pointers and array lengths as
// fmi2FunctionTypes.h declares them, one instance called from one thread at a time.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::fmi3::{slice, slice_mut, string};
use crate::instance::{token, Instance, RIG_RESOURCE};

/// `fmi2Status`.
pub type Status = c_int;
/// `fmi2OK`.
pub const OK: Status = 0;
/// `fmi2Error`.
pub const ERROR: Status = 3;

/// `fmi2CallbackLogger` (variadic: the message is a printf format).
pub type Logger = Option<
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...),
>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    /// The logger.
    pub logger: Logger,
    /// `allocateMemory` (not used: the FMU allocates for itself).
    pub allocate_memory: *const c_void,
    /// `freeMemory` (not used).
    pub free_memory: *const c_void,
    /// `stepFinished` (not used: `fmi2DoStep` is synchronous).
    pub step_finished: *const c_void,
    /// `componentEnvironment`.
    pub component_environment: *mut c_void,
}

/// What an `fmi2Component` points to.
pub struct Fmu2 {
    name: CString,
    environment: *mut c_void,
    logger: Logger,
    start_time_s: f64,
    instance: Instance,
}

fn log(logger: Logger, env: *mut c_void, name: &CString, message: &str) {
    let Some(logger) = logger else { return };
    let text = CString::new(message.replace('\0', " "))
        .unwrap_or_else(|_| c"(message not printable)".into());
    // SAFETY: the importer's logger, called as fmi2FunctionTypes.h declares it; the message
    // goes through "%s", so no text of ours is read as a format.
    unsafe {
        logger(
            env,
            name.as_ptr(),
            ERROR,
            c"logStatusError".as_ptr(),
            c"%s".as_ptr(),
            text.as_ptr(),
        )
    };
}

fn with(c: *mut c_void, f: impl FnOnce(&mut Fmu2) -> Result<(), String>) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null fmi2Component is a pointer from fmi2Instantiate (Box::into_raw) not
    // yet freed; the importer calls one instance from one thread at a time.
    let fmu = unsafe { &mut *(c as *mut Fmu2) };
    match catch_unwind(AssertUnwindSafe(|| f(fmu))) {
        Ok(Ok(())) => OK,
        Ok(Err(m)) => {
            log(fmu.logger, fmu.environment, &fmu.name, &m);
            ERROR
        }
        Err(_) => {
            let m = "internal error (a panic in the FMU); the instance must be reset";
            log(fmu.logger, fmu.environment, &fmu.name, m);
            ERROR
        }
    }
}

/// The folder of a `file:` URI (`file:///a/b%20c/` → `/a/b c/`).
pub(crate) fn uri_path(uri: &str) -> Result<String, String> {
    let rest = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
        .ok_or_else(|| format!("resource location {uri} is not a file: URI"))?;
    // `file://host/path`: only the local host (empty or `localhost`).
    let rest = rest.strip_prefix("localhost").unwrap_or(rest);
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap_or("");
            if let Ok(b) = u8::from_str_radix(hex, 16) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).map_err(|_| format!("resource location {uri} is not UTF-8"))
}

/// `fmi2GetTypesPlatform`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`: accepted; errors are logged whatever it says.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    _logging_on: c_int,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |_| Ok(()))
}

/// `fmi2Instantiate`: co-simulation only; reads `resources/rig.toml` and checks the GUID.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    _logging_on: c_int,
) -> *mut c_void {
    let made = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the importer's callback structure, or null.
        let (logger, env) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.component_environment),
            None => (None, std::ptr::null_mut()),
        };
        let name = CString::new(string(instance_name)).unwrap_or_default();
        let fail = |m: String| {
            log(logger, env, &name, &m);
            std::ptr::null_mut()
        };
        if fmu_type != 1 {
            return fail("model exchange is not provided: this FMU is co-simulation only".into());
        }
        let dir = match uri_path(&string(fmu_resource_location)) {
            Ok(d) => d,
            Err(m) => return fail(m),
        };
        let path = std::path::Path::new(&dir).join(RIG_RESOURCE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => return fail(format!("{}: {e}", path.display())),
        };
        let given = string(fmu_guid);
        if given != token(&text) {
            return fail(format!(
                "GUID {given} does not match this FMU's {}",
                token(&text)
            ));
        }
        match Instance::new(&text) {
            Ok(instance) => Box::into_raw(Box::new(Fmu2 {
                name: name.clone(),
                environment: env,
                logger,
                start_time_s: 0.0,
                instance,
            })) as *mut c_void,
            Err(m) => fail(m),
        }
    }));
    made.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if c.is_null() {
        return;
    }
    // SAFETY: from Box::into_raw in fmi2Instantiate, freed once by the importer.
    let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
        drop(Box::from_raw(c as *mut Fmu2));
    }));
}

/// `fmi2SetupExperiment`: the start time (this FMU starts at 0).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    with(c, |f| {
        f.start_time_s = start_time;
        Ok(())
    })
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |f| f.instance.enter_initialization_mode(f.start_time_s))
}

/// `fmi2ExitInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |f| f.instance.exit_initialization_mode())
}

/// `fmi2Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |f| f.instance.terminate())
}

/// `fmi2Reset`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |f| {
        f.instance.reset();
        f.start_time_s = 0.0;
        Ok(())
    })
}

/// `fmi2DoStep`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: c_int,
) -> Status {
    with(c, |f| {
        f.instance
            .do_step(current_communication_point, communication_step_size)
    })
}

/// `fmi2GetReal`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *mut f64,
) -> Status {
    // SAFETY: arrays of nvr values.
    with(c, |f| unsafe {
        f.instance.get_f64(slice(vr, nvr), slice_mut(value, nvr))
    })
}

/// `fmi2SetReal`. Allocation-free unless it fails.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *const f64,
) -> Status {
    // SAFETY: arrays of nvr values.
    with(c, |f| unsafe {
        f.instance.set_f64(slice(vr, nvr), slice(value, nvr))
    })
}

/// `fmi2GetInteger`: the seed.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *mut c_int,
) -> Status {
    with(c, |f| {
        // SAFETY: arrays of nvr values.
        let (vr, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            let mut x = [0u64];
            f.instance.get_u64(std::slice::from_ref(r), &mut x)?;
            *o = c_int::try_from(x[0])
                .map_err(|_| format!("value {} does not fit an FMI 2.0 Integer", x[0]))?;
        }
        Ok(())
    })
}

/// `fmi2SetInteger`: the seed (0 … 2³¹ − 1).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *const c_int,
) -> Status {
    with(c, |f| {
        // SAFETY: arrays of nvr values.
        let (vr, v) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        for (r, &x) in vr.iter().zip(v) {
            let x = u64::try_from(x).map_err(|_| format!("seed {x} is negative"))?;
            f.instance.set_u64(std::slice::from_ref(r), &[x])?;
        }
        Ok(())
    })
}

/// `fmi2GetBoolean`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *mut c_int,
) -> Status {
    with(c, |f| {
        // SAFETY: arrays of nvr values.
        let (vr, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        for (r, o) in vr.iter().zip(out.iter_mut()) {
            let mut x = [false];
            f.instance.get_bool(std::slice::from_ref(r), &mut x)?;
            *o = c_int::from(x[0]);
        }
        Ok(())
    })
}

/// `fmi2SetBoolean`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const u32,
    nvr: usize,
    value: *const c_int,
) -> Status {
    with(c, |f| {
        // SAFETY: arrays of nvr values.
        let (vr, v) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        for (r, &x) in vr.iter().zip(v) {
            f.instance.set_bool(std::slice::from_ref(r), &[x != 0])?;
        }
        Ok(())
    })
}

/// `fmi2GetString`: this FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: *mut c_void,
    _vr: *const u32,
    nvr: usize,
    _value: *mut *const c_char,
) -> Status {
    with(c, |_| match nvr {
        0 => Ok(()),
        _ => Err("this FMU has no String variables".into()),
    })
}

/// `fmi2SetString`: this FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: *mut c_void,
    _vr: *const u32,
    nvr: usize,
    _value: *const *const c_char,
) -> Status {
    with(c, |_| match nvr {
        0 => Ok(()),
        _ => Err("this FMU has no String variables".into()),
    })
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` (kind 2) is the plant's time.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, value: *mut f64) -> Status {
    with(c, |f| {
        if kind != 2 || value.is_null() {
            return Err("fmi2GetRealStatus: only fmi2LastSuccessfulTime".into());
        }
        // SAFETY: a valid out-pointer.
        unsafe { *value = f.instance.plant().map_or(0.0, |p| p.time_s()) };
        Ok(())
    })
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` (kind 3) is always false (the FMU never asks
/// to end the simulation; a failure is an error instead).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: *mut c_void,
    kind: c_int,
    value: *mut c_int,
) -> Status {
    with(c, |_| {
        if kind != 3 || value.is_null() {
            return Err("fmi2GetBooleanStatus: only fmi2Terminated".into());
        }
        // SAFETY: a valid out-pointer.
        unsafe { *value = 0 };
        Ok(())
    })
}

/// Functions of capabilities the model description does not claim: refused with a message.
macro_rules! not_provided {
    ($($name:ident($($arg:ident: $ty:ty),*) $what:literal;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not provided (", $what, ").")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            with(c, |_| Err(format!("{} is not provided: {}", stringify!($name), $what)))
        }
    )*};
}

not_provided! {
    fmi2GetFMUstate(s: *mut *mut c_void) "canGetAndSetFMUstate is false";
    fmi2SetFMUstate(s: *mut c_void) "canGetAndSetFMUstate is false";
    fmi2FreeFMUstate(s: *mut *mut c_void) "canGetAndSetFMUstate is false";
    fmi2SerializedFMUstateSize(s: *mut c_void, n: *mut usize) "canSerializeFMUstate is false";
    fmi2SerializeFMUstate(s: *mut c_void, b: *mut c_char, n: usize) "canSerializeFMUstate is false";
    fmi2DeSerializeFMUstate(b: *const c_char, n: usize, s: *mut *mut c_void) "canSerializeFMUstate is false";
    fmi2GetDirectionalDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, dk: *const f64, du: *mut f64) "providesDirectionalDerivative is false";
    fmi2SetRealInputDerivatives(vr: *const u32, nvr: usize, order: *const c_int, v: *const f64) "canInterpolateInputs is false";
    fmi2GetRealOutputDerivatives(vr: *const u32, nvr: usize, order: *const c_int, v: *mut f64) "maxOutputDerivativeOrder is 0";
    fmi2CancelStep() "fmi2DoStep is synchronous";
    fmi2GetStatus(kind: c_int, v: *mut c_int) "fmi2DoStep is synchronous";
    fmi2GetIntegerStatus(kind: c_int, v: *mut c_int) "fmi2DoStep is synchronous";
    fmi2GetStringStatus(kind: c_int, v: *mut *const c_char) "fmi2DoStep is synchronous";
    fmi2EnterEventMode() "co-simulation only";
    fmi2NewDiscreteStates(info: *mut c_void) "co-simulation only";
    fmi2EnterContinuousTimeMode() "co-simulation only";
    fmi2CompletedIntegratorStep(no_set: c_int, event: *mut c_int, terminate: *mut c_int) "co-simulation only";
    fmi2SetTime(t: f64) "co-simulation only";
    fmi2SetContinuousStates(x: *const f64, n: usize) "co-simulation only";
    fmi2GetDerivatives(x: *mut f64, n: usize) "co-simulation only";
    fmi2GetEventIndicators(x: *mut f64, n: usize) "co-simulation only";
    fmi2GetContinuousStates(x: *mut f64, n: usize) "co-simulation only";
    fmi2GetNominalsOfContinuousStates(x: *mut f64, n: usize) "co-simulation only";
}
