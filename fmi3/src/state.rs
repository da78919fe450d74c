//! The instance states of FMI 3.0 Co-Simulation (standard §4.2) and Model
//! Exchange (§3.2) with the common states (§2.3), and per function the set
//! of states in which the standard allows the call (one mask per function,
//! as in Reference-FMUs' fmi3Functions.c).
//!
//! Entered here: Instantiated, InitializationMode, EventMode (Model
//! Exchange; Co-Simulation when `eventModeUsed`), ContinuousTimeMode (Model
//! Exchange), StepMode (Co-Simulation), Terminated. Never entered, so absent:
//! ConfigurationMode and ReconfigurationMode (no structural parameters),
//! IntermediateUpdateMode (no intermediate updates), ClockActivationMode (no
//! Scheduled Execution). An fmi3Error leaves the instance in Terminated
//! (§2.3.1: "If any function called in super state FMU State Settable
//! returns fmi3Error, the FMU enters state Terminated").

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum State {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    EventMode = 1 << 2,
    ContinuousTimeMode = 1 << 3,
    StepMode = 1 << 4,
    Terminated = 1 << 5,
}

impl State {
    pub const ALL: [State; 6] = [
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::ContinuousTimeMode,
        State::StepMode,
        State::Terminated,
    ];

    pub fn code(self) -> u16 {
        self as u16
    }

    pub fn from_code(code: u16) -> Option<State> {
        State::ALL.into_iter().find(|s| s.code() == code)
    }

    /// Can an instance of this interface type (Co-Simulation with or without
    /// Event Mode) be in this state?
    pub fn belongs_to(self, interface: Interface, event_mode_used: bool) -> bool {
        match self {
            State::ContinuousTimeMode => interface == Interface::ModelExchange,
            State::StepMode => interface == Interface::CoSimulation,
            State::EventMode => interface == Interface::ModelExchange || event_mode_used,
            _ => true,
        }
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// The interface type an instance was created for.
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

    /// The function that creates such an instance.
    pub fn instantiate_function(self) -> &'static str {
        match self {
            Interface::ModelExchange => "fmi3InstantiateModelExchange",
            Interface::CoSimulation => "fmi3InstantiateCoSimulation",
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

/// The standard's allowed calls per state (FMI 3.0 §2.3, §3.2, §4.2), one
/// mask per function. Which variables a setter may change in a state is
/// checked per variable on top of these (the instance's `check_set_value`).
pub mod mask {
    use super::Mask;
    use super::State::*;

    /// Every state an instance can be in: fmi3SetDebugLogging, fmi3Reset,
    /// the six FMU-state functions, fmi3GetNumberOf{ContinuousStates,
    /// EventIndicators} and the dependency queries.
    pub const ANY: Mask = Mask::of(&[Instantiated, InitializationMode, EventMode, ContinuousTimeMode, StepMode, Terminated]);
    pub const ENTER_INITIALIZATION_MODE: Mask = Mask::of(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: Mask = Mask::of(&[InitializationMode]);
    /// Model Exchange from ContinuousTimeMode; Co-Simulation (with Event
    /// Mode) from StepMode.
    pub const ENTER_EVENT_MODE: Mask = Mask::of(&[ContinuousTimeMode, StepMode]);
    pub const TERMINATE: Mask = Mask::of(&[EventMode, ContinuousTimeMode, StepMode]);
    /// fmi3Get{VariableType}: start values in Instantiated, final values in
    /// Terminated (also after an error, for diagnosis).
    pub const GET: Mask = ANY;
    /// fmi3SetFloat32/64 (continuous inputs and states in ContinuousTimeMode).
    pub const SET_FLOAT: Mask = Mask::of(&[Instantiated, InitializationMode, EventMode, ContinuousTimeMode, StepMode]);
    /// The other setters: no continuous variable has these types, so not in
    /// ContinuousTimeMode.
    pub const SET_OTHER: Mask = Mask::of(&[Instantiated, InitializationMode, EventMode, StepMode]);
    pub const GET_DIRECTIONAL_DERIVATIVE: Mask =
        Mask::of(&[InitializationMode, EventMode, ContinuousTimeMode, StepMode, Terminated]);
    pub const GET_ADJOINT_DERIVATIVE: Mask = GET_DIRECTIONAL_DERIVATIVE;
    /// fmi3EnterConfigurationMode (refused: no structural parameters).
    pub const ENTER_CONFIGURATION_MODE: Mask = Mask::of(&[Instantiated, EventMode, StepMode]);
    /// fmi3ExitConfigurationMode: only in (Re)ConfigurationMode, never entered.
    pub const EXIT_CONFIGURATION_MODE: Mask = Mask(0);
    /// The clock functions (refused: no clocks).
    pub const CLOCKS: Mask = Mask::of(&[InitializationMode, EventMode]);
    pub const EVALUATE_DISCRETE_STATES: Mask = Mask::of(&[EventMode]);
    pub const UPDATE_DISCRETE_STATES: Mask = Mask::of(&[EventMode]);

    // ---- Model Exchange ----------------------------------------------------
    pub const ENTER_CONTINUOUS_TIME_MODE: Mask = Mask::of(&[EventMode]);
    pub const COMPLETED_INTEGRATOR_STEP: Mask = Mask::of(&[ContinuousTimeMode]);
    pub const SET_TIME: Mask = Mask::of(&[EventMode, ContinuousTimeMode]);
    pub const SET_CONTINUOUS_STATES: Mask = Mask::of(&[ContinuousTimeMode]);
    /// fmi3GetContinuousStateDerivatives, fmi3GetEventIndicators,
    /// fmi3GetContinuousStates, fmi3GetNominalsOfContinuousStates.
    pub const GET_ME_VALUES: Mask = Mask::of(&[InitializationMode, EventMode, ContinuousTimeMode, Terminated]);

    // ---- Co-Simulation -----------------------------------------------------
    pub const ENTER_STEP_MODE: Mask = Mask::of(&[EventMode]);
    pub const GET_OUTPUT_DERIVATIVES: Mask = Mask::of(&[StepMode, Terminated]);
    pub const DO_STEP: Mask = Mask::of(&[StepMode]);
    /// Scheduled Execution only: never allowed here.
    pub const ACTIVATE_MODEL_PARTITION: Mask = Mask(0);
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
    fn masks_follow_the_standard() {
        use mask::*;
        use State::*;
        // Terminated (also after an error) allows only what §2.3 lists there.
        for m in [GET, ANY, GET_DIRECTIONAL_DERIVATIVE, GET_ME_VALUES, GET_OUTPUT_DERIVATIVES] {
            assert!(m.contains(Terminated));
        }
        for m in [ENTER_INITIALIZATION_MODE, EXIT_INITIALIZATION_MODE, ENTER_EVENT_MODE, TERMINATE, SET_FLOAT,
                  SET_OTHER, DO_STEP, ENTER_STEP_MODE, ENTER_CONTINUOUS_TIME_MODE, UPDATE_DISCRETE_STATES, SET_TIME,
                  SET_CONTINUOUS_STATES, COMPLETED_INTEGRATOR_STEP] {
            assert!(!m.contains(Terminated), "{m:?}");
        }
        // Model Exchange functions never in StepMode; Co-Simulation ones never in ContinuousTimeMode.
        for m in [ENTER_CONTINUOUS_TIME_MODE, COMPLETED_INTEGRATOR_STEP, SET_TIME, SET_CONTINUOUS_STATES, GET_ME_VALUES] {
            assert!(!m.contains(StepMode), "{m:?}");
        }
        for m in [DO_STEP, ENTER_STEP_MODE, GET_OUTPUT_DERIVATIVES] {
            assert!(!m.contains(ContinuousTimeMode), "{m:?}");
        }
        assert!(SET_FLOAT.contains(ContinuousTimeMode) && !SET_OTHER.contains(ContinuousTimeMode));
        assert_eq!(EXIT_CONFIGURATION_MODE, Mask(0));
        for s in State::ALL {
            let both = s.belongs_to(Interface::ModelExchange, false) && s.belongs_to(Interface::CoSimulation, false);
            assert_eq!(both, matches!(s, Instantiated | InitializationMode | Terminated), "{s}");
        }
        assert!(EventMode.belongs_to(Interface::CoSimulation, true));
    }
}
