//! The FMI 3.0 C interface as an importer sees it: the standard signatures
//! (fmi3FunctionTypes.h) declared here independently of the `fmi3` crate's
//! types, resolved at link time from the `tracked_vehicle_fmi3` rlib, so
//! these tests call the exported symbols exactly as a C importer would.
//! Shared by the tests of this crate (`mod api;`).
#![allow(dead_code, non_snake_case, non_camel_case_types, clippy::too_many_arguments)]

extern crate tracked_vehicle_fmi3;

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;

pub type Inst = *mut c_void;
pub type Env_ = *mut c_void;
pub type State = *mut c_void;
pub type Vr = u32;
pub type Status = i32;
/// C `bool`.
pub type Bool = bool;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

pub type LogMessage = unsafe extern "C" fn(env: Env_, status: Status, category: *const c_char, message: *const c_char);

extern "C" {
    pub fn fmi3GetVersion() -> *const c_char;
    pub fn fmi3SetDebugLogging(i: Inst, on: Bool, n: usize, cats: *const *const c_char) -> Status;
    pub fn fmi3InstantiateModelExchange(
        name: *const c_char,
        token: *const c_char,
        resources: *const c_char,
        visible: Bool,
        logging_on: Bool,
        env: Env_,
        log: Option<LogMessage>,
    ) -> Inst;
    pub fn fmi3InstantiateCoSimulation(
        name: *const c_char,
        token: *const c_char,
        resources: *const c_char,
        visible: Bool,
        logging_on: Bool,
        event_mode_used: Bool,
        early_return_allowed: Bool,
        required: *const Vr,
        n_required: usize,
        env: Env_,
        log: Option<LogMessage>,
        intermediate: *const c_void,
    ) -> Inst;
    pub fn fmi3InstantiateScheduledExecution(
        name: *const c_char,
        token: *const c_char,
        resources: *const c_char,
        visible: Bool,
        logging_on: Bool,
        env: Env_,
        log: Option<LogMessage>,
        clock_update: *const c_void,
        lock: *const c_void,
        unlock: *const c_void,
    ) -> Inst;
    pub fn fmi3FreeInstance(i: Inst);
    pub fn fmi3EnterInitializationMode(i: Inst, tol_defined: Bool, tol: f64, start: f64, stop_defined: Bool, stop: f64) -> Status;
    pub fn fmi3ExitInitializationMode(i: Inst) -> Status;
    pub fn fmi3EnterEventMode(i: Inst) -> Status;
    pub fn fmi3Terminate(i: Inst) -> Status;
    pub fn fmi3Reset(i: Inst) -> Status;
    pub fn fmi3GetFloat32(i: Inst, vr: *const Vr, nvr: usize, v: *mut f32, nv: usize) -> Status;
    pub fn fmi3GetFloat64(i: Inst, vr: *const Vr, nvr: usize, v: *mut f64, nv: usize) -> Status;
    pub fn fmi3GetInt8(i: Inst, vr: *const Vr, nvr: usize, v: *mut i8, nv: usize) -> Status;
    pub fn fmi3GetUInt8(i: Inst, vr: *const Vr, nvr: usize, v: *mut u8, nv: usize) -> Status;
    pub fn fmi3GetInt16(i: Inst, vr: *const Vr, nvr: usize, v: *mut i16, nv: usize) -> Status;
    pub fn fmi3GetUInt16(i: Inst, vr: *const Vr, nvr: usize, v: *mut u16, nv: usize) -> Status;
    pub fn fmi3GetInt32(i: Inst, vr: *const Vr, nvr: usize, v: *mut i32, nv: usize) -> Status;
    pub fn fmi3GetUInt32(i: Inst, vr: *const Vr, nvr: usize, v: *mut u32, nv: usize) -> Status;
    pub fn fmi3GetInt64(i: Inst, vr: *const Vr, nvr: usize, v: *mut i64, nv: usize) -> Status;
    pub fn fmi3GetUInt64(i: Inst, vr: *const Vr, nvr: usize, v: *mut u64, nv: usize) -> Status;
    pub fn fmi3GetBoolean(i: Inst, vr: *const Vr, nvr: usize, v: *mut Bool, nv: usize) -> Status;
    pub fn fmi3GetString(i: Inst, vr: *const Vr, nvr: usize, v: *mut *const c_char, nv: usize) -> Status;
    pub fn fmi3GetBinary(i: Inst, vr: *const Vr, nvr: usize, sizes: *mut usize, v: *mut *const u8, nv: usize) -> Status;
    pub fn fmi3GetClock(i: Inst, vr: *const Vr, nvr: usize, v: *mut Bool) -> Status;
    pub fn fmi3SetFloat32(i: Inst, vr: *const Vr, nvr: usize, v: *const f32, nv: usize) -> Status;
    pub fn fmi3SetFloat64(i: Inst, vr: *const Vr, nvr: usize, v: *const f64, nv: usize) -> Status;
    pub fn fmi3SetInt8(i: Inst, vr: *const Vr, nvr: usize, v: *const i8, nv: usize) -> Status;
    pub fn fmi3SetUInt8(i: Inst, vr: *const Vr, nvr: usize, v: *const u8, nv: usize) -> Status;
    pub fn fmi3SetInt16(i: Inst, vr: *const Vr, nvr: usize, v: *const i16, nv: usize) -> Status;
    pub fn fmi3SetUInt16(i: Inst, vr: *const Vr, nvr: usize, v: *const u16, nv: usize) -> Status;
    pub fn fmi3SetInt32(i: Inst, vr: *const Vr, nvr: usize, v: *const i32, nv: usize) -> Status;
    pub fn fmi3SetUInt32(i: Inst, vr: *const Vr, nvr: usize, v: *const u32, nv: usize) -> Status;
    pub fn fmi3SetInt64(i: Inst, vr: *const Vr, nvr: usize, v: *const i64, nv: usize) -> Status;
    pub fn fmi3SetUInt64(i: Inst, vr: *const Vr, nvr: usize, v: *const u64, nv: usize) -> Status;
    /// `v` as raw bytes: a C caller may pass any byte for a bool.
    pub fn fmi3SetBoolean(i: Inst, vr: *const Vr, nvr: usize, v: *const u8, nv: usize) -> Status;
    pub fn fmi3SetString(i: Inst, vr: *const Vr, nvr: usize, v: *const *const c_char, nv: usize) -> Status;
    pub fn fmi3SetBinary(i: Inst, vr: *const Vr, nvr: usize, sizes: *const usize, v: *const *const u8, nv: usize) -> Status;
    pub fn fmi3SetClock(i: Inst, vr: *const Vr, nvr: usize, v: *const Bool) -> Status;
    pub fn fmi3GetNumberOfVariableDependencies(i: Inst, vr: Vr, n: *mut usize) -> Status;
    pub fn fmi3GetVariableDependencies(
        i: Inst,
        dependent: Vr,
        element_of_dependent: *mut usize,
        independents: *mut Vr,
        element_of_independents: *mut usize,
        kinds: *mut i32,
        n: usize,
    ) -> Status;
    pub fn fmi3GetFMUState(i: Inst, s: *mut State) -> Status;
    pub fn fmi3SetFMUState(i: Inst, s: State) -> Status;
    pub fn fmi3FreeFMUState(i: Inst, s: *mut State) -> Status;
    pub fn fmi3SerializedFMUStateSize(i: Inst, s: State, size: *mut usize) -> Status;
    pub fn fmi3SerializeFMUState(i: Inst, s: State, bytes: *mut u8, size: usize) -> Status;
    pub fn fmi3DeserializeFMUState(i: Inst, bytes: *const u8, size: usize, s: *mut State) -> Status;
    pub fn fmi3GetDirectionalDerivative(
        i: Inst,
        unknowns: *const Vr,
        n_unknowns: usize,
        knowns: *const Vr,
        n_knowns: usize,
        seed: *const f64,
        n_seed: usize,
        sensitivity: *mut f64,
        n_sensitivity: usize,
    ) -> Status;
    pub fn fmi3GetAdjointDerivative(
        i: Inst,
        unknowns: *const Vr,
        n_unknowns: usize,
        knowns: *const Vr,
        n_knowns: usize,
        seed: *const f64,
        n_seed: usize,
        sensitivity: *mut f64,
        n_sensitivity: usize,
    ) -> Status;
    pub fn fmi3EnterConfigurationMode(i: Inst) -> Status;
    pub fn fmi3ExitConfigurationMode(i: Inst) -> Status;
    pub fn fmi3GetIntervalDecimal(i: Inst, vr: *const Vr, nvr: usize, intervals: *mut f64, qualifiers: *mut i32) -> Status;
    pub fn fmi3GetIntervalFraction(i: Inst, vr: *const Vr, nvr: usize, c: *mut u64, r: *mut u64, q: *mut i32) -> Status;
    pub fn fmi3GetShiftDecimal(i: Inst, vr: *const Vr, nvr: usize, shifts: *mut f64) -> Status;
    pub fn fmi3GetShiftFraction(i: Inst, vr: *const Vr, nvr: usize, c: *mut u64, r: *mut u64) -> Status;
    pub fn fmi3SetIntervalDecimal(i: Inst, vr: *const Vr, nvr: usize, intervals: *const f64) -> Status;
    pub fn fmi3SetIntervalFraction(i: Inst, vr: *const Vr, nvr: usize, c: *const u64, r: *const u64) -> Status;
    pub fn fmi3SetShiftDecimal(i: Inst, vr: *const Vr, nvr: usize, shifts: *const f64) -> Status;
    pub fn fmi3SetShiftFraction(i: Inst, vr: *const Vr, nvr: usize, c: *const u64, r: *const u64) -> Status;
    pub fn fmi3EvaluateDiscreteStates(i: Inst) -> Status;
    pub fn fmi3UpdateDiscreteStates(
        i: Inst,
        need_update: *mut Bool,
        terminate: *mut Bool,
        nominals_changed: *mut Bool,
        values_changed: *mut Bool,
        next_defined: *mut Bool,
        next_time: *mut f64,
    ) -> Status;
    pub fn fmi3EnterContinuousTimeMode(i: Inst) -> Status;
    pub fn fmi3CompletedIntegratorStep(i: Inst, no_set_prior: Bool, enter_event_mode: *mut Bool, terminate: *mut Bool) -> Status;
    pub fn fmi3SetTime(i: Inst, t: f64) -> Status;
    pub fn fmi3SetContinuousStates(i: Inst, x: *const f64, n: usize) -> Status;
    pub fn fmi3GetContinuousStateDerivatives(i: Inst, dx: *mut f64, n: usize) -> Status;
    pub fn fmi3GetEventIndicators(i: Inst, z: *mut f64, n: usize) -> Status;
    pub fn fmi3GetContinuousStates(i: Inst, x: *mut f64, n: usize) -> Status;
    pub fn fmi3GetNominalsOfContinuousStates(i: Inst, x: *mut f64, n: usize) -> Status;
    pub fn fmi3GetNumberOfEventIndicators(i: Inst, n: *mut usize) -> Status;
    pub fn fmi3GetNumberOfContinuousStates(i: Inst, n: *mut usize) -> Status;
    pub fn fmi3EnterStepMode(i: Inst) -> Status;
    pub fn fmi3GetOutputDerivatives(i: Inst, vr: *const Vr, nvr: usize, orders: *const i32, v: *mut f64, nv: usize) -> Status;
    pub fn fmi3DoStep(
        i: Inst,
        t: f64,
        h: f64,
        no_set_prior: Bool,
        event_handling_needed: *mut Bool,
        terminate: *mut Bool,
        early_return: *mut Bool,
        last_successful_time: *mut f64,
    ) -> Status;
    pub fn fmi3ActivateModelPartition(i: Inst, clock: Vr, t: f64) -> Status;
}

/// Value references of the FMI 3.0 layer's variables (as the XML has them).
pub const TIME: Vr = 1_000_000;
pub const FIRST_EVENT_INDICATOR: Vr = 1_000_001;

#[derive(Debug, Clone, PartialEq)]
pub struct Msg {
    pub status: Status,
    pub category: String,
    pub text: String,
}

/// The instance environment: what the FMU logged.
#[derive(Default)]
pub struct Env {
    pub log: Mutex<Vec<Msg>>,
}

impl Env {
    pub fn take(&self) -> Vec<Msg> {
        std::mem::take(&mut *self.log.lock().unwrap())
    }
}

pub unsafe fn cstr(p: *const c_char) -> String {
    if p.is_null() {
        "<null>".into()
    } else {
        CStr::from_ptr(p).to_string_lossy().into_owned()
    }
}

pub unsafe extern "C" fn log_message(env: Env_, status: Status, category: *const c_char, message: *const c_char) {
    if env.is_null() {
        return;
    }
    let env = &*(env as *const Env);
    env.log.lock().unwrap().push(Msg { status, category: cstr(category), text: cstr(message) });
}

pub fn token() -> CString {
    CString::new(tracked_vehicle_fmi3::INSTANTIATION_TOKEN).unwrap()
}

/// Which instantiation function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Me,
    Cs,
    CsEventMode,
}

/// An instance with its environment; freed on drop.
pub struct Instance {
    pub i: Inst,
    pub env: Box<Env>,
    pub kind: Kind,
}

unsafe impl Send for Instance {}

impl Instance {
    pub fn new(kind: Kind, logging_on: bool) -> Instance {
        Self::with_resources(kind, logging_on, None)
    }

    pub fn with_resources(kind: Kind, logging_on: bool, resources: Option<&str>) -> Instance {
        Self::try_new(kind, logging_on, resources, &token()).unwrap_or_else(|m| panic!("instantiation failed: {m:?}"))
    }

    /// The instance, or the messages of a failed instantiation.
    pub fn try_new(kind: Kind, logging_on: bool, resources: Option<&str>, token: &CStr) -> Result<Instance, Vec<Msg>> {
        let env = Box::new(Env::default());
        let envp = &*env as *const Env as Env_;
        let res = resources.map(|r| CString::new(r).unwrap());
        let resp = res.as_ref().map_or(std::ptr::null(), |r| r.as_ptr());
        let name = c"tv3";
        let i = unsafe {
            match kind {
                Kind::Me => fmi3InstantiateModelExchange(name.as_ptr(), token.as_ptr(), resp, false, logging_on, envp, Some(log_message)),
                Kind::Cs | Kind::CsEventMode => fmi3InstantiateCoSimulation(
                    name.as_ptr(),
                    token.as_ptr(),
                    resp,
                    false,
                    logging_on,
                    kind == Kind::CsEventMode,
                    false,
                    std::ptr::null(),
                    0,
                    envp,
                    Some(log_message),
                    std::ptr::null(),
                ),
            }
        };
        if i.is_null() {
            Err(env.take())
        } else {
            Ok(Instance { i, env, kind })
        }
    }

    pub fn init(&mut self, start: f64, stop: Option<f64>) {
        unsafe {
            let s = fmi3EnterInitializationMode(self.i, false, 0.0, start, stop.is_some(), stop.unwrap_or(0.0));
            assert_eq!(s, OK, "{:?}", self.env.take());
            assert_eq!(fmi3ExitInitializationMode(self.i), OK, "{:?}", self.env.take());
        }
    }

    pub fn set(&mut self, vr: Vr, v: f64) -> Status {
        unsafe { fmi3SetFloat64(self.i, &vr, 1, &v, 1) }
    }

    pub fn get(&self, vrs: &[Vr]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        let s = unsafe { fmi3GetFloat64(self.i, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len()) };
        assert_eq!(s, OK, "fmi3GetFloat64: {:?}", self.env.take());
        out
    }

    pub fn step(&mut self, t: f64, h: f64) -> (Status, f64) {
        let (mut a, mut b, mut c, mut last) = (true, true, true, f64::NAN);
        let s = unsafe { fmi3DoStep(self.i, t, h, false, &mut a, &mut b, &mut c, &mut last) };
        if s == OK || s == DISCARD {
            assert!(!a && !b && !c, "eventHandlingNeeded/terminate/earlyReturn");
        }
        (s, last)
    }

    pub fn errors(&self) -> Vec<String> {
        self.env.take().into_iter().filter(|m| m.status == ERROR).map(|m| m.text).collect()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if !self.i.is_null() {
            unsafe { fmi3FreeInstance(self.i) };
        }
    }
}

/// Every output's value reference, in table order.
pub fn output_vrs() -> Vec<Vr> {
    model_description::VARIABLES
        .iter()
        .filter(|v| v.causality == model_description::Causality::Output)
        .map(|v| v.value_reference)
        .collect()
}

pub fn state_vrs() -> Vec<Vr> {
    use model_description::vr::*;
    vec![X, Y, PSI, VX, VY, YAW_RATE]
}

pub fn derivative_vrs() -> Vec<Vr> {
    use model_description::vr::*;
    vec![DER_X, DER_Y, DER_PSI, DER_VX, DER_VY, DER_YAW_RATE]
}
