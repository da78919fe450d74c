//! The FMI 2.0 C interface as an importer sees it: the standard C signatures
//! (fmi2Functions.h, fmi2FunctionTypes.h), declared here independently of the
//! crate's own Rust types, so the conformance tests exercise the exported
//! symbols exactly as a C importer would. The symbols are resolved at link
//! time from the `tracked_vehicle` rlib (`extern crate` below pulls it in).
//!
//! Shared by the `conformance_*` tests through `#[path]`; compiled on its own
//! it is an empty test crate.
#![allow(dead_code, non_snake_case, non_camel_case_types)]

extern crate tracked_vehicle;

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::sync::Mutex;

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2String = *const c_char;
pub type fmi2Byte = c_char;
pub type fmi2Status = c_int;

pub const OK: fmi2Status = 0;
pub const WARNING: fmi2Status = 1;
pub const DISCARD: fmi2Status = 2;
pub const ERROR: fmi2Status = 3;
pub const FATAL: fmi2Status = 4;
pub const PENDING: fmi2Status = 5;

pub const MODEL_EXCHANGE: c_int = 0;
pub const CO_SIMULATION: c_int = 1;

pub const DO_STEP_STATUS: c_int = 0;
pub const PENDING_STATUS: c_int = 1;
pub const LAST_SUCCESSFUL_TIME: c_int = 2;
pub const TERMINATED: c_int = 3;

/// `fmi2CallbackFunctions`. The function pointers are stored as raw pointers:
/// the logger is variadic in C; see [`logger`].
#[repr(C)]
pub struct Callbacks {
    pub logger: *const c_void,
    pub allocate_memory: *const c_void,
    pub free_memory: *const c_void,
    pub step_finished: *const c_void,
    pub component_environment: *mut c_void,
}

extern "C" {
    pub fn fmi2GetTypesPlatform() -> *const c_char;
    pub fn fmi2GetVersion() -> *const c_char;
    pub fn fmi2SetDebugLogging(c: fmi2Component, on: fmi2Boolean, n: usize, cats: *const fmi2String) -> fmi2Status;
    pub fn fmi2Instantiate(
        name: fmi2String,
        kind: c_int,
        guid: fmi2String,
        resources: fmi2String,
        functions: *const Callbacks,
        visible: fmi2Boolean,
        logging_on: fmi2Boolean,
    ) -> fmi2Component;
    pub fn fmi2FreeInstance(c: fmi2Component);
    pub fn fmi2SetupExperiment(
        c: fmi2Component,
        tol_defined: fmi2Boolean,
        tol: fmi2Real,
        start: fmi2Real,
        stop_defined: fmi2Boolean,
        stop: fmi2Real,
    ) -> fmi2Status;
    pub fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2Terminate(c: fmi2Component) -> fmi2Status;
    pub fn fmi2Reset(c: fmi2Component) -> fmi2Status;
    pub fn fmi2GetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Real) -> fmi2Status;
    pub fn fmi2GetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Integer) -> fmi2Status;
    pub fn fmi2GetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2Boolean) -> fmi2Status;
    pub fn fmi2GetString(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *mut fmi2String) -> fmi2Status;
    pub fn fmi2SetReal(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Real) -> fmi2Status;
    pub fn fmi2SetInteger(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Integer) -> fmi2Status;
    pub fn fmi2SetBoolean(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2Boolean) -> fmi2Status;
    pub fn fmi2SetString(c: fmi2Component, vr: *const fmi2ValueReference, n: usize, v: *const fmi2String) -> fmi2Status;
    pub fn fmi2GetFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status;
    pub fn fmi2SetFMUstate(c: fmi2Component, s: fmi2FMUstate) -> fmi2Status;
    pub fn fmi2FreeFMUstate(c: fmi2Component, s: *mut fmi2FMUstate) -> fmi2Status;
    pub fn fmi2SerializedFMUstateSize(c: fmi2Component, s: fmi2FMUstate, size: *mut usize) -> fmi2Status;
    pub fn fmi2SerializeFMUstate(c: fmi2Component, s: fmi2FMUstate, bytes: *mut fmi2Byte, size: usize) -> fmi2Status;
    pub fn fmi2DeSerializeFMUstate(c: fmi2Component, bytes: *const fmi2Byte, size: usize, s: *mut fmi2FMUstate) -> fmi2Status;
    pub fn fmi2GetDirectionalDerivative(
        c: fmi2Component,
        unknown: *const fmi2ValueReference,
        n_unknown: usize,
        known: *const fmi2ValueReference,
        n_known: usize,
        dv_known: *const fmi2Real,
        dv_unknown: *mut fmi2Real,
    ) -> fmi2Status;
    pub fn fmi2SetRealInputDerivatives(
        c: fmi2Component,
        vr: *const fmi2ValueReference,
        n: usize,
        order: *const fmi2Integer,
        v: *const fmi2Real,
    ) -> fmi2Status;
    pub fn fmi2GetRealOutputDerivatives(
        c: fmi2Component,
        vr: *const fmi2ValueReference,
        n: usize,
        order: *const fmi2Integer,
        v: *mut fmi2Real,
    ) -> fmi2Status;
    pub fn fmi2DoStep(c: fmi2Component, t: fmi2Real, h: fmi2Real, no_set_prior: fmi2Boolean) -> fmi2Status;
    pub fn fmi2CancelStep(c: fmi2Component) -> fmi2Status;
    pub fn fmi2GetStatus(c: fmi2Component, kind: c_int, v: *mut fmi2Status) -> fmi2Status;
    pub fn fmi2GetRealStatus(c: fmi2Component, kind: c_int, v: *mut fmi2Real) -> fmi2Status;
    pub fn fmi2GetIntegerStatus(c: fmi2Component, kind: c_int, v: *mut fmi2Integer) -> fmi2Status;
    pub fn fmi2GetBooleanStatus(c: fmi2Component, kind: c_int, v: *mut fmi2Boolean) -> fmi2Status;
    pub fn fmi2GetStringStatus(c: fmi2Component, kind: c_int, v: *mut fmi2String) -> fmi2Status;

    // Model Exchange.
    pub fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2NewDiscreteStates(c: fmi2Component, info: *mut EventInfo) -> fmi2Status;
    pub fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status;
    pub fn fmi2CompletedIntegratorStep(
        c: fmi2Component,
        no_set_prior: fmi2Boolean,
        enter_event_mode: *mut fmi2Boolean,
        terminate: *mut fmi2Boolean,
    ) -> fmi2Status;
    pub fn fmi2SetTime(c: fmi2Component, t: fmi2Real) -> fmi2Status;
    pub fn fmi2SetContinuousStates(c: fmi2Component, x: *const fmi2Real, nx: usize) -> fmi2Status;
    pub fn fmi2GetDerivatives(c: fmi2Component, dx: *mut fmi2Real, nx: usize) -> fmi2Status;
    pub fn fmi2GetEventIndicators(c: fmi2Component, z: *mut fmi2Real, ni: usize) -> fmi2Status;
    pub fn fmi2GetContinuousStates(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status;
    pub fn fmi2GetNominalsOfContinuousStates(c: fmi2Component, x: *mut fmi2Real, nx: usize) -> fmi2Status;

    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

/// fmi2EventInfo.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EventInfo {
    pub new_discrete_states_needed: fmi2Boolean,
    pub terminate_simulation: fmi2Boolean,
    pub nominals_changed: fmi2Boolean,
    pub values_changed: fmi2Boolean,
    pub next_event_time_defined: fmi2Boolean,
    pub next_event_time: fmi2Real,
}

/// One logged message.
#[derive(Debug, Clone, PartialEq)]
pub struct Msg {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub text: String,
}

/// The component environment: what the FMU logged to this importer.
#[derive(Default)]
pub struct Env {
    pub log: Mutex<Vec<Msg>>,
}

impl Env {
    pub fn take(&self) -> Vec<Msg> {
        std::mem::take(&mut *self.log.lock().unwrap())
    }
}

unsafe fn cstr(p: *const c_char) -> String {
    if p.is_null() {
        "<null>".to_string()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

/// The logger. C declares it variadic; on x86-64 System V (and AArch64) the
/// first variadic pointer argument arrives in the register that a sixth
/// fixed argument would use, so a message "%s" with one string argument (the
/// usual way to pass a message safely) can be read as `arg0`. `arg0` is only
/// dereferenced when the format is exactly "%s".
unsafe extern "C" fn logger(
    env: *mut c_void,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
    arg0: *const c_char,
) {
    if env.is_null() {
        return;
    }
    let env = &*(env as *const Env);
    let fmt = cstr(message);
    let text = if fmt == "%s" { cstr(arg0) } else { fmt };
    env.log.lock().unwrap().push(Msg { instance: cstr(instance), status, category: cstr(category), text });
}

unsafe extern "C" fn allocate(n: usize, size: usize) -> *mut c_void {
    calloc(n, size)
}

unsafe extern "C" fn deallocate(p: *mut c_void) {
    free(p)
}

/// Callbacks with a recording logger and the C allocator.
pub fn callbacks(env: &Env) -> Callbacks {
    Callbacks {
        logger: logger as *const c_void,
        allocate_memory: allocate as *const c_void,
        free_memory: deallocate as *const c_void,
        step_finished: std::ptr::null(),
        component_environment: env as *const Env as *mut c_void,
    }
}

pub fn guid() -> CString {
    CString::new(tracked_vehicle::GUID).unwrap()
}

/// An instance with its environment; frees itself on drop.
pub struct Instance {
    pub c: fmi2Component,
    pub env: Box<Env>,
    pub callbacks: Box<Callbacks>,
    pub name: CString,
}

// The FMU promises that an instance may be used from any thread, one thread at
// a time; the conformance tests check that promise.
unsafe impl Send for Instance {}

impl Instance {
    /// A Co-Simulation instance.
    pub fn new(name: &str, logging_on: bool) -> Instance {
        Self::of_type(name, logging_on, CO_SIMULATION)
    }

    /// A Model Exchange instance.
    pub fn new_me(name: &str, logging_on: bool) -> Instance {
        Self::of_type(name, logging_on, MODEL_EXCHANGE)
    }

    pub fn of_type(name: &str, logging_on: bool, fmu_type: c_int) -> Instance {
        let env = Box::new(Env::default());
        let callbacks = Box::new(callbacks(&env));
        let name = CString::new(name).unwrap();
        let guid = guid();
        let c = unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                fmu_type,
                guid.as_ptr(),
                c"file:///tmp".as_ptr(),
                &*callbacks,
                0,
                logging_on as c_int,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate returned NULL: {:?}", env.take());
        Instance { c, env, callbacks, name }
    }

    pub fn setup_and_init(&mut self, start: f64) {
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, start, 0, 0.0), OK, "{:?}", self.env.take());
            assert_eq!(fmi2EnterInitializationMode(self.c), OK, "{:?}", self.env.take());
            assert_eq!(fmi2ExitInitializationMode(self.c), OK, "{:?}", self.env.take());
        }
    }

    pub fn set_real(&mut self, vr: u32, v: f64) -> fmi2Status {
        unsafe { fmi2SetReal(self.c, &vr, 1, &v) }
    }

    pub fn get_reals(&self, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        let s = unsafe { fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        assert_eq!(s, OK, "fmi2GetReal: {:?}", self.env.take());
        out
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmi2DoStep(self.c, t, h, 0) }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if !self.c.is_null() {
            unsafe { fmi2FreeInstance(self.c) };
            self.c = std::ptr::null_mut();
        }
    }
}

/// Every output's value reference, in table order.
pub fn output_vrs() -> Vec<u32> {
    model_description::VARIABLES
        .iter()
        .filter(|v| v.causality == model_description::Causality::Output)
        .map(|v| v.value_reference)
        .collect()
}

/// A deterministic "clean run": the reference trajectory every test compares
/// against. Inputs change every 0.25 s (forward, turn, pivot, reversal, stop);
/// communication step 0.05 s; 2 s. Returns the outputs after every step as
/// raw bits.
pub fn clean_run(inst: &mut Instance) -> Vec<u64> {
    use model_description::vr;
    const SCHEDULE: [(f64, f64); 8] =
        [(4.0, 4.0), (4.0, 2.0), (-3.0, 3.0), (2.0, 4.0), (-4.0, -4.0), (0.0, 0.0), (20.0, -20.0), (0.0, 0.0)];
    inst.setup_and_init(0.0);
    let outs = output_vrs();
    let mut bits = Vec::new();
    let h = 0.05;
    let mut t = 0.0;
    for k in 0..40 {
        let (l, r) = SCHEDULE[k / 5];
        assert_eq!(inst.set_real(vr::OMEGA_L, l), OK);
        assert_eq!(inst.set_real(vr::OMEGA_R, r), OK);
        let s = inst.do_step(t, h);
        assert_eq!(s, OK, "clean run step {k}: {:?}", inst.env.take());
        t += h;
        bits.extend(inst.get_reals(&outs).iter().map(|x| x.to_bits()));
    }
    bits
}

#[test]
fn ffi_declarations_link_and_report_version() {
    let v = unsafe { cstr(fmi2GetVersion()) };
    assert_eq!(v, "2.0");
    let p = unsafe { cstr(fmi2GetTypesPlatform()) };
    assert_eq!(p, "default");
}
