//! The FMI 2.0 C API (co-simulation) over [`Instance`].
//!
//! Every function is `extern "C"`, unmangled, and named as the standard names it
//! (`fmi2Instantiate`, `fmi2DoStep`, …). None lets a Rust panic cross into the host: each
//! body runs inside `catch_unwind` and a panic becomes `fmi2Fatal` (for the creating call, a
//! null component) with a logged message; an error (a bad parameter, value reference or
//! call) is logged through the host's logger and answered with `fmi2Error`. Nothing aborts the
//! host's process.
//!
//! # Soundness
//!
//! The unsafe code here dereferences what the host passes, and relies only on what the FMI 2.0
//! standard (section 2.1) obliges a host to pass:
//! - `c` is a value `fmi2Instantiate` returned and `fmi2FreeInstance` has not yet been given;
//!   it is `Box::into_raw` of a `Component`, so casting it back gives a valid, aligned, unique
//!   `&mut Component` for the call (the standard forbids calling one instance from two
//!   threads at once). A null `c` is refused before it is dereferenced.
//! - `vr` and `value` point to arrays of `nvr` elements (read for the getters' `vr`, written
//!   for their `value`); null with `nvr > 0` is refused, and `nvr = 0` reads nothing.
//! - every `fmi2String` argument is null or a NUL-terminated string that lives for the call.
//! - the callback functions are valid function pointers for the life of the instance; the
//!   struct holding them is copied at `fmi2Instantiate`, so its storage need not outlive it.
//! - the strings `fmi2GetString` hands out are owned by the component and stay valid until
//!   the next call on it, as the standard requires.
//!
//! (One file because it is one table: every function of the FMI 2.0 co-simulation C API, each a
//! short `extern "C"` wrapper over [`Instance`]; splitting it would scatter the standard's list.)

use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use crate::instance::{FmuError, Instance};
use crate::vars::{Value, VarType};

pub type Fmi2Component = *mut c_void;
pub type Fmi2ComponentEnvironment = *mut c_void;
pub type Fmi2Status = c_int;
pub type Fmi2Boolean = c_int;
pub type Fmi2ValueReference = c_uint;

pub const FMI2_OK: Fmi2Status = 0;
pub const FMI2_DISCARD: Fmi2Status = 2;
pub const FMI2_ERROR: Fmi2Status = 3;
pub const FMI2_FATAL: Fmi2Status = 4;
const FMI2_COSIMULATION: c_int = 1;

/// `fmi2CallbackLogger`: variadic, printf-style (`message` is a format string).
pub type Fmi2Logger = Option<
    unsafe extern "C" fn(
        Fmi2ComponentEnvironment,
        *const c_char,
        Fmi2Status,
        *const c_char,
        *const c_char,
        ...
    ),
>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Fmi2CallbackFunctions {
    pub logger: Fmi2Logger,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status)>,
    pub component_environment: Fmi2ComponentEnvironment,
}

/// What `fmi2Instantiate` returns a pointer to.
struct Component {
    inst: Instance,
    name: CString,
    callbacks: Fmi2CallbackFunctions,
    logging: bool,
    /// The strings of the last `fmi2GetString` (valid until the next call, as FMI requires).
    strings: Vec<CString>,
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Logs `msg` through the host's logger (if it gave one). The message is passed as the
/// argument of a `"%s"` format, so a `%` in it is printed, not interpreted.
fn log_to(cb: &Fmi2CallbackFunctions, name: &CStr, status: Fmi2Status, category: &str, msg: &str) {
    if let Some(logger) = cb.logger {
        let cat = cstring(category);
        let m = cstring(msg);
        // SAFETY: `logger` is the host's valid fmi2CallbackLogger (FMI 2.0 §2.1.5); every
        // pointer passed is a live NUL-terminated string for the duration of the call, and
        // the format "%s" consumes exactly the one `char*` vararg given.
        unsafe {
            logger(
                cb.component_environment,
                name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                m.as_ptr(),
            );
        }
    }
}

impl Component {
    fn log_error(&self, e: &FmuError) {
        log_to(
            &self.callbacks,
            &self.name,
            FMI2_ERROR,
            "logStatusError",
            &e.to_string(),
        );
    }
}

/// Runs `f` on the component behind `c`, turning an error into a logged `fmi2Error` and a
/// panic into a logged `fmi2Fatal`.
fn with_component(
    c: Fmi2Component,
    f: impl FnOnce(&mut Component) -> Result<Fmi2Status, FmuError>,
) -> Fmi2Status {
    if c.is_null() {
        return FMI2_ERROR;
    }
    // SAFETY: a non-null `c` is the live `Box<Component>` pointer fmi2Instantiate returned
    // (see the module's soundness section); the host calls one instance from one thread at a
    // time, so this is the only reference to it during the call.
    let comp = unsafe { &mut *(c as *mut Component) };
    match catch_unwind(AssertUnwindSafe(|| f(comp))) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            comp.log_error(&e);
            FMI2_ERROR
        }
        Err(_) => {
            log_to(
                &comp.callbacks,
                &comp.name,
                FMI2_FATAL,
                "logStatusError",
                "internal error (a panic in railmill's FMU); the instance must be freed",
            );
            FMI2_FATAL
        }
    }
}

/// The `n` elements at `p` as a slice (empty when `n` is 0).
///
/// # Safety
/// `p` must point to `n` initialised elements that live and are not written for the call
/// (the FMI array arguments do), or `n` must be 0.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract above.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// The `n` elements at `p` as a mutable slice (empty when `n` is 0).
///
/// # Safety
/// `p` must point to `n` writable elements, used by nothing else during the call, or `n`
/// must be 0.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract above.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

fn null_array() -> FmuError {
    FmuError::Config("a null array with nvr > 0".into())
}

/// `file:///a/b%20c` → `/a/b c` (the resource location FMI passes is a file URI).
fn uri_to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri
        .strip_prefix("file://localhost/")
        .map(|r| format!("/{r}"))
        .or_else(|| uri.strip_prefix("file:///").map(|r| format!("/{r}")))
        .or_else(|| uri.strip_prefix("file:/").map(|r| format!("/{r}")))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let h = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(h, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    // Windows: /C:/x → C:/x
    let s = String::from_utf8(out).ok()?;
    let s = if s.len() > 2 && s.as_bytes()[2] == b':' {
        s[1..].to_string()
    } else {
        s
    };
    Some(PathBuf::from(s))
}

/// # Safety
/// `p` is null or a NUL-terminated string alive for the call.
unsafe fn str_arg<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the caller's contract above.
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// FMI 2.0 `fmi2Instantiate`: the strings are null or NUL-terminated, `functions` is null or
/// points to a valid `fmi2CallbackFunctions`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    // SAFETY: `functions` is null or valid (the caller's contract); it is copied.
    let callbacks = if functions.is_null() {
        Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        }
    } else {
        unsafe { *functions }
    };
    // SAFETY: the caller's contract on the strings.
    let (name, guid, res) = unsafe {
        (
            str_arg(instance_name).unwrap_or("railmill"),
            str_arg(guid),
            str_arg(resource_location),
        )
    };
    let name_c = cstring(name);
    let fail = |msg: String| -> Fmi2Component {
        log_to(&callbacks, &name_c, FMI2_ERROR, "logStatusError", &msg);
        std::ptr::null_mut()
    };
    if fmu_type != FMI2_COSIMULATION {
        return fail(format!(
            "fmuType {fmu_type}: this FMU is co-simulation only (fmi2CoSimulation = 1)"
        ));
    }
    let Some(guid) = guid else {
        return fail("no GUID given".into());
    };
    let Some(dir) = res.and_then(uri_to_path) else {
        return fail(format!(
            "fmuResourceLocation {res:?} is not a file:// URI of the FMU's resources folder"
        ));
    };
    let made = catch_unwind(AssertUnwindSafe(|| Instance::new(&dir, guid)));
    match made {
        Ok(Ok(inst)) => Box::into_raw(Box::new(Component {
            inst,
            name: name_c.clone(),
            callbacks,
            logging: logging_on != 0,
            strings: Vec::new(),
        })) as Fmi2Component,
        Ok(Err(e)) => fail(e.to_string()),
        Err(_) => fail("internal error (a panic) while instantiating".into()),
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if !c.is_null() {
        // SAFETY: `c` is the `Box<Component>` pointer fmi2Instantiate returned, given here
        // once (FMI: no call on an instance follows fmi2FreeInstance).
        let b = unsafe { Box::from_raw(c as *mut Component) };
        let _ = catch_unwind(AssertUnwindSafe(|| drop(b)));
    }
}

/// # Safety
/// FMI 2.0 `fmi2SetDebugLogging`: `categories` points to `n` strings (or `n` is 0).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    _n: usize,
    _categories: *const *const c_char,
) -> Fmi2Status {
    with_component(c, |comp| {
        comp.logging = logging_on != 0;
        Ok(FMI2_OK)
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: f64,
    _start_time: f64,
    _stop_time_defined: Fmi2Boolean,
    _stop_time: f64,
) -> Fmi2Status {
    with_component(c, |_| Ok(FMI2_OK))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_component(c, |_| Ok(FMI2_OK))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_component(c, |comp| comp.inst.exit_initialization().map(|_| FMI2_OK))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    with_component(c, |_| Ok(FMI2_OK))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    with_component(c, |comp| {
        comp.inst.reset();
        Ok(FMI2_OK)
    })
}

/// Reads `nvr` variables of type `ty` into `out` through `conv`.
fn get_values<T>(
    comp: &mut Component,
    vr: &[Fmi2ValueReference],
    out: &mut [T],
    ty: VarType,
    conv: impl Fn(Value) -> T,
) -> Result<Fmi2Status, FmuError> {
    for (r, o) in vr.iter().zip(out.iter_mut()) {
        *o = conv(comp.inst.get(*r, ty)?);
    }
    Ok(FMI2_OK)
}

fn set_values<T: Copy>(
    comp: &mut Component,
    vr: &[Fmi2ValueReference],
    vals: &[T],
    conv: impl Fn(T) -> Value,
) -> Result<Fmi2Status, FmuError> {
    for (r, v) in vr.iter().zip(vals) {
        comp.inst.set(*r, conv(*v))?;
    }
    Ok(FMI2_OK)
}

macro_rules! getter {
    ($name:ident, $t:ty, $ty:expr, $conv:expr) => {
        /// # Safety
        /// FMI 2.0 getter: `vr` and `value` point to `nvr` elements (see the module's
        /// soundness section).
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> Fmi2Status {
            with_component(c, |comp| {
                // SAFETY: the FMI array contract (module doc); null arrays are refused.
                let (vr, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
                let (Some(vr), Some(out)) = (vr, out) else {
                    return Err(null_array());
                };
                get_values(comp, vr, out, $ty, $conv)
            })
        }
    };
}

macro_rules! setter {
    ($name:ident, $t:ty, $conv:expr) => {
        /// # Safety
        /// FMI 2.0 setter: `vr` and `value` point to `nvr` elements (see the module's
        /// soundness section).
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> Fmi2Status {
            with_component(c, |comp| {
                // SAFETY: the FMI array contract (module doc); null arrays are refused.
                let (vr, vals) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
                let (Some(vr), Some(vals)) = (vr, vals) else {
                    return Err(null_array());
                };
                set_values(comp, vr, vals, $conv)
            })
        }
    };
}

getter!(fmi2GetReal, f64, VarType::Real, |v| match v {
    Value::Real(x) => x,
    _ => f64::NAN,
});
getter!(fmi2GetInteger, c_int, VarType::Integer, |v| match v {
    Value::Integer(x) => x,
    _ => 0,
});
getter!(fmi2GetBoolean, Fmi2Boolean, VarType::Boolean, |v| match v {
    Value::Boolean(x) => c_int::from(x),
    _ => 0,
});
setter!(fmi2SetReal, f64, Value::Real);
setter!(fmi2SetInteger, c_int, Value::Integer);
setter!(fmi2SetBoolean, Fmi2Boolean, |b: c_int| Value::Boolean(
    b != 0
));

/// # Safety
/// FMI 2.0 `fmi2GetString`: `vr` and `value` point to `nvr` elements; the strings written
/// stay valid until the next call on `c`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut *const c_char,
) -> Fmi2Status {
    with_component(c, |comp| {
        // SAFETY: the FMI array contract (module doc); null arrays are refused.
        let (vr, out) = unsafe { (slice(vr, nvr), slice_mut(value, nvr)) };
        let (Some(vr), Some(out)) = (vr, out) else {
            return Err(null_array());
        };
        comp.strings.clear();
        for r in vr {
            let s = match comp.inst.get(*r, VarType::String)? {
                Value::String(s) => s,
                _ => String::new(),
            };
            comp.strings.push(cstring(&s));
        }
        for (o, s) in out.iter_mut().zip(&comp.strings) {
            *o = s.as_ptr();
        }
        Ok(FMI2_OK)
    })
}

/// # Safety
/// FMI 2.0 `fmi2SetString`: `vr` and `value` point to `nvr` elements, each string null or
/// NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const *const c_char,
) -> Fmi2Status {
    with_component(c, |comp| {
        // SAFETY: the FMI array contract (module doc); null arrays are refused.
        let (vr, vals) = unsafe { (slice(vr, nvr), slice(value, nvr)) };
        let (Some(vr), Some(vals)) = (vr, vals) else {
            return Err(null_array());
        };
        for (r, p) in vr.iter().zip(vals) {
            // SAFETY: each string is null or NUL-terminated (the caller's contract).
            let s = unsafe { str_arg(*p) }.ok_or_else(|| FmuError::Value {
                name: format!("value reference {r}"),
                message: "a null or non-UTF-8 string".into(),
            })?;
            comp.inst.set(*r, Value::String(s.to_string()))?;
        }
        Ok(FMI2_OK)
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    with_component(c, |comp| {
        comp.inst
            .do_step(current_communication_point, communication_step_size)
            .map(|_| FMI2_OK)
    })
}

fn unsupported(c: Fmi2Component, what: &'static str) -> Fmi2Status {
    with_component(c, |_| {
        Err(FmuError::Config(format!(
            "{what} is not supported by this FMU (see its modelDescription.xml capabilities)"
        )))
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    unsupported(c, "fmi2CancelStep (steps are synchronous)")
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetFMUstate(c: Fmi2Component, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2GetFMUstate")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetFMUstate(c: Fmi2Component, _s: *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2SetFMUstate")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, _s: *mut *mut c_void) -> Fmi2Status {
    unsupported(c, "fmi2FreeFMUstate")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    _s: *mut c_void,
    _size: *mut usize,
) -> Fmi2Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    _s: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> Fmi2Status {
    unsupported(c, "fmi2SerializeFMUstate")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    _bytes: *const c_char,
    _size: usize,
    _s: *mut *mut c_void,
) -> Fmi2Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _u: *const Fmi2ValueReference,
    _nu: usize,
    _z: *const Fmi2ValueReference,
    _nz: usize,
    _dv: *const f64,
    _dz: *mut f64,
) -> Fmi2Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *const f64,
) -> Fmi2Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> Fmi2Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

macro_rules! status_getter {
    ($name:ident, $t:ty) => {
        #[unsafe(no_mangle)]
        pub extern "C" fn $name(c: Fmi2Component, _kind: c_int, _value: *mut $t) -> Fmi2Status {
            with_component(c, |_| Ok(FMI2_DISCARD))
        }
    };
}
status_getter!(fmi2GetStatus, c_int);
status_getter!(fmi2GetRealStatus, f64);
status_getter!(fmi2GetIntegerStatus, c_int);
status_getter!(fmi2GetBooleanStatus, Fmi2Boolean);
status_getter!(fmi2GetStringStatus, *const c_char);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_uris_become_paths() {
        assert_eq!(
            uri_to_path("file:///tmp/a%20b/resources"),
            Some(PathBuf::from("/tmp/a b/resources"))
        );
        assert_eq!(uri_to_path("file:/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(
            uri_to_path("file://localhost/tmp/x"),
            Some(PathBuf::from("/tmp/x"))
        );
        assert_eq!(uri_to_path("http://x/y"), None);
        assert_eq!(uri_to_path("file:///bad%zz"), None);
    }

    #[test]
    fn null_components_and_arrays_are_errors_not_crashes() {
        assert_eq!(fmi2DoStep(std::ptr::null_mut(), 0.0, 0.001, 0), FMI2_ERROR);
        // SAFETY: a null component is refused before anything is read.
        let s = unsafe {
            fmi2GetReal(
                std::ptr::null_mut(),
                std::ptr::null(),
                3,
                std::ptr::null_mut(),
            )
        };
        assert_eq!(s, FMI2_ERROR);
    }
}
