//! The instance state machine of FMI 2.0 Co-Simulation (standard §4.2.4,
//! "state machine of calling sequence from master to slave") and, per
//! function, the set of states in which the standard allows the call.
//!
//! Model Exchange adds its own states (EventMode, ContinuousTimeMode) as
//! further bits of [`State`] and its functions' masks here, as in
//! Reference-FMUs' fmi2Functions.c, where one mask per function covers both
//! interface types; the common functions' masks then gain the ME states.

use std::fmt;

/// One state of the Co-Simulation state machine. `StartAndEnd` has no
/// instance, so it has no value here. `StepInProgress` and `StepCanceled`
/// exist for the masks but are never entered: this FMU never returns
/// `fmi2Pending` (no asynchronous steps).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum State {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepComplete = 1 << 2,
    StepInProgress = 1 << 3,
    StepFailed = 1 << 4,
    StepCanceled = 1 << 5,
    Terminated = 1 << 6,
    Error = 1 << 7,
    Fatal = 1 << 8,
}

impl State {
    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub fn code(self) -> u16 {
        self as u16
    }

    pub fn from_code(code: u16) -> Option<State> {
        State::ALL.into_iter().find(|s| s.code() == code)
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// A set of states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask(pub u16);

impl Mask {
    pub const fn of(states: &[State]) -> Mask {
        let mut bits = 0u16;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i] as u16;
            i += 1;
        }
        Mask(bits)
    }

    pub fn contains(self, s: State) -> bool {
        self.0 & s.code() != 0
    }
}

use State::*;

/// The standard's table of allowed calls, one mask per function.
pub mod mask {
    use super::*;

    /// Every state with an instance except Fatal.
    pub const SET_DEBUG_LOGGING: Mask = Mask::of(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepInProgress,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    /// FreeInstance, Reset and the six FMU-state functions.
    pub const FREE_RESET_FMUSTATE: Mask = Mask::of(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SETUP_EXPERIMENT: Mask = Mask::of(&[Instantiated]);
    pub const ENTER_INITIALIZATION_MODE: Mask = Mask::of(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: Mask = Mask::of(&[InitializationMode]);
    pub const TERMINATE: Mask = Mask::of(&[StepComplete, StepFailed]);
    /// fmi2Get{Real,Integer,Boolean,String}. The standard's table starts at
    /// InitializationMode; Instantiated is added deliberately (a superset: the
    /// model answers with start values / values computed from them), so an
    /// importer may read parameters before initialization.
    pub const GET: Mask = Mask::of(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    /// fmi2Set{Real,Integer,Boolean,String}; which variables may be set in
    /// which of these states is checked per variable.
    pub const SET: Mask = Mask::of(&[Instantiated, InitializationMode, StepComplete]);
    pub const GET_DIRECTIONAL_DERIVATIVE: Mask = Mask::of(&[
        InitializationMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SET_REAL_INPUT_DERIVATIVES: Mask =
        Mask::of(&[Instantiated, InitializationMode, StepComplete]);
    pub const GET_REAL_OUTPUT_DERIVATIVES: Mask =
        Mask::of(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    /// The standard's table allows fmi2DoStep in StepComplete only. This
    /// layer also allows it in StepFailed (a documented superset, as
    /// Reference-FMUs, whose instances stay in StepComplete after a
    /// discarded step): a discarded step leaves the model exactly at the
    /// last successful time, so the master may retry from there with a
    /// smaller step without restoring an FMU state first.
    pub const DO_STEP: Mask = Mask::of(&[StepComplete, StepFailed]);
    pub const CANCEL_STEP: Mask = Mask::of(&[StepInProgress]);
    pub const GET_STATUS: Mask = Mask::of(&[StepComplete, StepInProgress, StepFailed, Terminated]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for s in State::ALL {
            assert_eq!(State::from_code(s.code()), Some(s));
        }
        assert_eq!(State::from_code(0), None);
        assert_eq!(State::from_code(3), None);
    }

    #[test]
    fn error_state_allows_only_what_the_standard_lists() {
        let allowed: Vec<Mask> = vec![
            mask::SET_DEBUG_LOGGING,
            mask::FREE_RESET_FMUSTATE,
            mask::GET,
        ];
        for m in allowed {
            assert!(m.contains(Error));
        }
        for m in [
            mask::SETUP_EXPERIMENT,
            mask::ENTER_INITIALIZATION_MODE,
            mask::EXIT_INITIALIZATION_MODE,
            mask::TERMINATE,
            mask::SET,
            mask::DO_STEP,
            mask::CANCEL_STEP,
            mask::GET_STATUS,
        ] {
            assert!(!m.contains(Error), "{m:?}");
        }
        // Nothing is allowed in Fatal.
        for m in [
            mask::SET_DEBUG_LOGGING,
            mask::FREE_RESET_FMUSTATE,
            mask::GET,
            mask::DO_STEP,
        ] {
            assert!(!m.contains(Fatal));
        }
    }
}
