//! The C types of the FMI 2.0 API (fmi2TypesPlatform.h, fmi2FunctionTypes.h),
//! written by hand. Names follow the standard's headers.
//!
//! Enums that only travel *out* of the FMU (`fmi2Status`) are Rust enums.
//! Enums that come *in* from the importer (`fmi2Type`, `fmi2StatusKind`) are
//! declared as enums for naming, but the exported functions take them as
//! `c_int` and convert with `from_raw`: a C caller may pass any integer, and an
//! out-of-range value in a Rust enum would be undefined behaviour.
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum fmi2Status {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5,
}

/// fmi2NewDiscreteStates' out-argument (Model Exchange).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct fmi2EventInfo {
    pub newDiscreteStatesNeeded: fmi2Boolean,
    pub terminateSimulation: fmi2Boolean,
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    pub nextEventTimeDefined: fmi2Boolean,
    pub nextEventTime: fmi2Real,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum fmi2Type {
    fmi2ModelExchange = 0,
    fmi2CoSimulation = 1,
}

impl fmi2Type {
    pub fn from_raw(v: c_int) -> Option<Self> {
        match v {
            0 => Some(Self::fmi2ModelExchange),
            1 => Some(Self::fmi2CoSimulation),
            _ => None,
        }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum fmi2StatusKind {
    fmi2DoStepStatus = 0,
    fmi2PendingStatus = 1,
    fmi2LastSuccessfulTime = 2,
    fmi2Terminated = 3,
}

impl fmi2StatusKind {
    pub fn from_raw(v: c_int) -> Option<Self> {
        match v {
            0 => Some(Self::fmi2DoStepStatus),
            1 => Some(Self::fmi2PendingStatus),
            2 => Some(Self::fmi2LastSuccessfulTime),
            3 => Some(Self::fmi2Terminated),
            _ => None,
        }
    }
}

/// `fmi2CallbackLogger`: variadic, printf-style. The FMU always passes the
/// message as the single argument of a `"%s"` format, so no text of ours is
/// ever interpreted as a format string.
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    componentEnvironment: fmi2ComponentEnvironment,
    instanceName: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
    ...
);
pub type fmi2CallbackAllocateMemory = unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void;
pub type fmi2CallbackFreeMemory = unsafe extern "C" fn(obj: *mut c_void);
pub type fmi2StepFinished =
    unsafe extern "C" fn(componentEnvironment: fmi2ComponentEnvironment, status: fmi2Status);

/// `fmi2CallbackFunctions`. Function pointers are `Option` so that NULL is a
/// valid bit pattern (nullable-pointer optimisation keeps the C layout).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    pub logger: Option<fmi2CallbackLogger>,
    pub allocateMemory: Option<fmi2CallbackAllocateMemory>,
    pub freeMemory: Option<fmi2CallbackFreeMemory>,
    pub stepFinished: Option<fmi2StepFinished>,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

pub const fmi2TypesPlatform: &std::ffi::CStr = c"default";
pub const fmi2Version: &std::ffi::CStr = c"2.0";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_c() {
        // Five pointer-sized members, no padding, on every platform we build for.
        assert_eq!(
            std::mem::size_of::<fmi2CallbackFunctions>(),
            5 * std::mem::size_of::<*const ()>()
        );
        assert_eq!(
            std::mem::size_of::<fmi2Status>(),
            std::mem::size_of::<c_int>()
        );
        assert_eq!(fmi2Status::fmi2Pending as c_int, 5);
    }

    #[test]
    fn raw_enums_reject_out_of_range() {
        assert_eq!(fmi2Type::from_raw(1), Some(fmi2Type::fmi2CoSimulation));
        assert_eq!(fmi2Type::from_raw(2), None);
        assert_eq!(
            fmi2StatusKind::from_raw(3),
            Some(fmi2StatusKind::fmi2Terminated)
        );
        assert_eq!(fmi2StatusKind::from_raw(-1), None);
    }
}
