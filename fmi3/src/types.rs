//! The C types of the FMI 3.0 API (fmi3PlatformTypes.h, fmi3FunctionTypes.h),
//! written by hand. Names follow the standard's headers.
//!
//! `fmi3Boolean` is C's `bool`: one byte that a C caller may fill with any
//! value, so every Boolean coming *in* is read as a `u8` (0 false, anything
//! else true) and never as a Rust `bool` (whose other bit patterns are
//! undefined behaviour); Booleans going out are written as 0 or 1. Enums
//! that come in (`fmi3DependencyKind` is the only one) are not used; enums
//! that go out (`fmi3Status`) are Rust enums.
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::ffi::{c_char, c_void};

pub type fmi3Instance = *mut c_void;
pub type fmi3InstanceEnvironment = *mut c_void;
pub type fmi3FMUState = *mut c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Float32 = f32;
pub type fmi3Float64 = f64;
pub type fmi3Int8 = i8;
pub type fmi3UInt8 = u8;
pub type fmi3Int16 = i16;
pub type fmi3UInt16 = u16;
pub type fmi3Int32 = i32;
pub type fmi3UInt32 = u32;
pub type fmi3Int64 = i64;
pub type fmi3UInt64 = u64;
/// C `bool` as it arrives (see the module documentation).
pub type fmi3Boolean = u8;
pub type fmi3Char = c_char;
pub type fmi3String = *const fmi3Char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
/// C `bool` as it arrives.
pub type fmi3Clock = u8;

pub const fmi3True: fmi3Boolean = 1;
pub const fmi3False: fmi3Boolean = 0;

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum fmi3Status {
    fmi3OK = 0,
    fmi3Warning = 1,
    fmi3Discard = 2,
    fmi3Error = 3,
    fmi3Fatal = 4,
}

/// `fmi3DependencyKind` (fmi3GetVariableDependencies, not provided here).
pub type fmi3DependencyKind = i32;
/// `fmi3IntervalQualifier` (clocks, not provided here).
pub type fmi3IntervalQualifier = i32;

/// `fmi3LogMessageCallback`: not variadic in FMI 3.0; the message is a plain
/// string (never a format).
pub type fmi3LogMessageCallback = unsafe extern "C" fn(
    instanceEnvironment: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
);

/// `fmi3IntermediateUpdateCallback` (accepted, never called: this FMU does
/// not provide intermediate updates).
pub type fmi3IntermediateUpdateCallback = unsafe extern "C" fn(
    instanceEnvironment: fmi3InstanceEnvironment,
    intermediateUpdateTime: fmi3Float64,
    intermediateVariableSetRequested: fmi3Boolean,
    intermediateVariableGetAllowed: fmi3Boolean,
    intermediateStepFinished: fmi3Boolean,
    canReturnEarly: fmi3Boolean,
    earlyReturnRequested: *mut fmi3Boolean,
    earlyReturnTime: *mut fmi3Float64,
);

pub type fmi3ClockUpdateCallback = unsafe extern "C" fn(instanceEnvironment: fmi3InstanceEnvironment);
pub type fmi3LockPreemptionCallback = unsafe extern "C" fn();
pub type fmi3UnlockPreemptionCallback = unsafe extern "C" fn();

/// `fmi3Version`.
pub const fmi3Version: &std::ffi::CStr = c"3.0";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_c() {
        assert_eq!(std::mem::size_of::<fmi3Status>(), std::mem::size_of::<std::ffi::c_int>());
        assert_eq!(fmi3Status::fmi3Fatal as i32, 4);
        assert_eq!(std::mem::size_of::<fmi3Boolean>(), std::mem::size_of::<bool>());
        assert_eq!(std::mem::size_of::<Option<fmi3LogMessageCallback>>(), std::mem::size_of::<*const ()>());
    }
}
