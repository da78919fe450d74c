//! The instance state machines of FMI 2.0 Co-Simulation (standard §4.2.4,
//! "state machine of calling sequence from master to slave") and Model
//! Exchange (§3.2.3) in one set of states, and, per function, the set of
//! states in which the standard allows the call (one mask per function for
//! both interface types, as in Reference-FMUs' fmi2Functions.c).
//!
//! Common states: Instantiated, InitializationMode, Terminated, Error, Fatal.
//! Co-Simulation only: StepComplete, StepInProgress, StepFailed,
//! StepCanceled. Model Exchange only: EventMode, ContinuousTimeMode. An
//! instance is one interface type (chosen at fmi2Instantiate), so it only
//! ever enters the states of its type; a function of the other type is
//! refused by its mask or, in a common state, by the interface check of the
//! layer.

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
    /// Model Exchange: discrete states are updated (fmi2NewDiscreteStates).
    EventMode = 1 << 9,
    /// Model Exchange: the importer integrates the continuous states.
    ContinuousTimeMode = 1 << 10,
}

impl State {
    pub const ALL: [State; 11] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
        State::EventMode,
        State::ContinuousTimeMode,
    ];

    /// Is this a state an instance of `interface` can be in?
    pub fn belongs_to(self, interface: Interface) -> bool {
        match self {
            State::StepComplete | State::StepInProgress | State::StepFailed | State::StepCanceled => {
                interface == Interface::CoSimulation
            }
            State::EventMode | State::ContinuousTimeMode => interface == Interface::ModelExchange,
            _ => true,
        }
    }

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

/// The interface type of an instance (fmi2Instantiate's fmuType).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
}

impl Interface {
    pub fn code(self) -> u8 {
        match self {
            Interface::ModelExchange => 0,
            Interface::CoSimulation => 1,
        }
    }

    pub fn from_code(code: u8) -> Option<Interface> {
        match code {
            0 => Some(Interface::ModelExchange),
            1 => Some(Interface::CoSimulation),
            _ => None,
        }
    }

    /// The fmi2Type name.
    pub fn fmi_name(self) -> &'static str {
        match self {
            Interface::ModelExchange => "fmi2ModelExchange",
            Interface::CoSimulation => "fmi2CoSimulation",
        }
    }
}

impl fmt::Display for Interface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interface::ModelExchange => "Model Exchange",
            Interface::CoSimulation => "Co-Simulation",
        })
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

/// The standard's tables of allowed calls (FMI 2.0 §3.2.3 for Model
/// Exchange, §4.2.4 for Co-Simulation), one mask per function.
pub mod mask {
    use super::*;

    /// Every state with an instance except Fatal.
    pub const SET_DEBUG_LOGGING: Mask = Mask::of(&[
        Instantiated,
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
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
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SETUP_EXPERIMENT: Mask = Mask::of(&[Instantiated]);
    pub const ENTER_INITIALIZATION_MODE: Mask = Mask::of(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: Mask = Mask::of(&[InitializationMode]);
    pub const TERMINATE: Mask = Mask::of(&[EventMode, ContinuousTimeMode, StepComplete, StepFailed]);
    /// fmi2Get{Real,Integer,Boolean,String}. The standard's table starts at
    /// InitializationMode; Instantiated is added deliberately (a superset: the
    /// model answers with start values / values computed from them), so an
    /// importer may read parameters before initialization.
    pub const GET: Mask = Mask::of(&[
        Instantiated,
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    /// fmi2SetReal; which variables may be set in which of these states is
    /// checked per variable (in ContinuousTimeMode only continuous inputs).
    pub const SET: Mask = Mask::of(&[Instantiated, InitializationMode, EventMode, ContinuousTimeMode, StepComplete]);
    /// fmi2Set{Integer,Boolean,String}: not in ContinuousTimeMode (no
    /// continuous variable has these types).
    pub const SET_NON_REAL: Mask = Mask::of(&[Instantiated, InitializationMode, EventMode, StepComplete]);
    pub const GET_DIRECTIONAL_DERIVATIVE: Mask = Mask::of(&[
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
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

    // ---- Model Exchange ----------------------------------------------------
    pub const ENTER_EVENT_MODE: Mask = Mask::of(&[EventMode, ContinuousTimeMode]);
    pub const NEW_DISCRETE_STATES: Mask = Mask::of(&[EventMode]);
    pub const ENTER_CONTINUOUS_TIME_MODE: Mask = Mask::of(&[EventMode]);
    pub const COMPLETED_INTEGRATOR_STEP: Mask = Mask::of(&[ContinuousTimeMode]);
    pub const SET_TIME: Mask = Mask::of(&[EventMode, ContinuousTimeMode]);
    pub const SET_CONTINUOUS_STATES: Mask = Mask::of(&[ContinuousTimeMode]);
    /// fmi2GetEventIndicators and fmi2GetContinuousStates (Error: for
    /// diagnosis, as the other getters).
    pub const GET_EVENT_INDICATORS: Mask =
        Mask::of(&[InitializationMode, EventMode, ContinuousTimeMode, Terminated, Error]);
    pub const GET_CONTINUOUS_STATES: Mask = GET_EVENT_INDICATORS;
    pub const GET_DERIVATIVES: Mask = Mask::of(&[EventMode, ContinuousTimeMode, Terminated, Error]);
    pub const GET_NOMINALS_OF_CONTINUOUS_STATES: Mask =
        Mask::of(&[Instantiated, EventMode, ContinuousTimeMode, Terminated, Error]);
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
        for i in [Interface::ModelExchange, Interface::CoSimulation] {
            assert_eq!(Interface::from_code(i.code()), Some(i));
        }
        assert_eq!(Interface::from_code(2), None);
    }

    #[test]
    fn model_exchange_masks_follow_the_standard() {
        use mask::*;
        // Only in continuous-time mode.
        for m in [SET_CONTINUOUS_STATES, COMPLETED_INTEGRATOR_STEP] {
            assert_eq!(m, Mask::of(&[ContinuousTimeMode]));
        }
        for m in [NEW_DISCRETE_STATES, ENTER_CONTINUOUS_TIME_MODE] {
            assert_eq!(m, Mask::of(&[EventMode]));
        }
        // No Co-Simulation state in a Model Exchange mask and vice versa.
        let cs = [StepComplete, StepInProgress, StepFailed, StepCanceled];
        for m in [ENTER_EVENT_MODE, NEW_DISCRETE_STATES, ENTER_CONTINUOUS_TIME_MODE, COMPLETED_INTEGRATOR_STEP,
                  SET_TIME, SET_CONTINUOUS_STATES, GET_EVENT_INDICATORS, GET_DERIVATIVES, GET_NOMINALS_OF_CONTINUOUS_STATES] {
            assert!(cs.iter().all(|&s| !m.contains(s)), "{m:?}");
            assert!(!m.contains(Fatal));
        }
        for m in [DO_STEP, CANCEL_STEP, GET_STATUS, SET_REAL_INPUT_DERIVATIVES, GET_REAL_OUTPUT_DERIVATIVES] {
            assert!(!m.contains(EventMode) && !m.contains(ContinuousTimeMode), "{m:?}");
        }
        // Setters of Integers/Booleans/Strings are not allowed in continuous-time mode, fmi2SetReal is.
        assert!(SET.contains(ContinuousTimeMode) && !SET_NON_REAL.contains(ContinuousTimeMode));
        assert!(TERMINATE.contains(EventMode) && TERMINATE.contains(ContinuousTimeMode));
        for s in State::ALL {
            assert_eq!(s.belongs_to(Interface::CoSimulation) && s.belongs_to(Interface::ModelExchange),
                       matches!(s, Instantiated | InitializationMode | Terminated | Error | Fatal), "{s}");
        }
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
