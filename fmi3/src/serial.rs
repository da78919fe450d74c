//! Serialized FMU states of FMI 3.0 instances: the FMI 2.0 layer's envelope
//! ([`fmi2::serial`]: magic, format version, a hash of the identity, length,
//! postcard payload, checksum), with the magic `FMI3STAT`, the hash of the
//! binary's instantiation token, and a payload of this layer's machine state:
//!
//! ```text
//! state (u16, State::code) | interface (u8) | event_mode_used (bool) | setup | model
//! ```
//!
//! Decoding checks the envelope (every truncation, every single bit flip and
//! a blob of another FMU or kind are refused there) and then the payload:
//! a known state of the blob's interface type, consistent with whether the
//! model is initialized, an experiment setup fmi3EnterInitializationMode
//! would accept.

use fmi2::serial::{open_as, seal, Setup};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::state::{Interface, State};

pub const STATE_MAGIC: &[u8; 8] = b"FMI3STAT";

#[derive(Serialize)]
struct PayloadRef<'a, M> {
    state: u16,
    interface: u8,
    event_mode_used: bool,
    setup: &'a Setup,
    model: &'a M,
}

#[derive(Deserialize)]
struct Payload<M> {
    state: u16,
    interface: u8,
    event_mode_used: bool,
    setup: Setup,
    model: M,
}

/// What a blob restores.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded<M> {
    pub state: State,
    pub interface: Interface,
    pub event_mode_used: bool,
    pub setup: Setup,
    pub model: M,
}

/// Encode into `out` (cleared first).
pub fn encode<M: Serialize>(
    token: &str,
    state: State,
    interface: Interface,
    event_mode_used: bool,
    setup: &Setup,
    model: &M,
    out: &mut Vec<u8>,
) {
    out.clear();
    let p = PayloadRef { state: state.code(), interface: interface.code(), event_mode_used, setup, model };
    seal(STATE_MAGIC, token, &p, out);
}

/// Decode and check a blob (`initialized` tells whether a model has been
/// through fmi3ExitInitializationMode).
pub fn decode<M: DeserializeOwned>(token: &str, b: &[u8], initialized: impl Fn(&M) -> bool) -> Result<Decoded<M>, String> {
    let p: Payload<M> = open_as(STATE_MAGIC, token, b)?;
    let interface = Interface::from_code(p.interface)
        .ok_or_else(|| format!("serialized FMU state has an unknown interface type {}", p.interface))?;
    let state = State::from_code(p.state)
        .ok_or_else(|| format!("serialized FMU state has an unknown instance state {}", p.state))?;
    if interface == Interface::ModelExchange && p.event_mode_used {
        return Err("serialized FMU state is inconsistent: eventModeUsed in a Model Exchange instance".into());
    }
    if !state.belongs_to(interface, p.event_mode_used) {
        return Err(format!(
            "serialized FMU state is inconsistent: instance state {state} in a {interface} instance{}",
            if interface == Interface::CoSimulation { " without Event Mode" } else { "" }
        ));
    }
    let init = initialized(&p.model);
    let consistent = match state {
        State::Instantiated | State::InitializationMode => !init,
        State::EventMode | State::ContinuousTimeMode | State::StepMode => init,
        State::Terminated => true,
    };
    if !consistent {
        return Err(format!(
            "serialized FMU state is inconsistent: instance state {state} with a model that is {}initialized",
            if init { "" } else { "not " }
        ));
    }
    p.setup.check().map_err(|e| format!("serialized FMU state has a bad experiment setup: {e}"))?;
    Ok(Decoded { state, interface, event_mode_used: p.event_mode_used, setup: p.setup, model: p.model })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOKEN: &str = "{token}";

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct M {
        x: f64,
        init: bool,
    }

    fn blob(state: State, interface: Interface, emu: bool, init: bool, setup: Setup) -> Vec<u8> {
        let mut b = Vec::new();
        encode(TOKEN, state, interface, emu, &setup, &M { x: 2.5, init }, &mut b);
        b
    }

    fn dec(b: &[u8]) -> Result<Decoded<M>, String> {
        decode(TOKEN, b, |m: &M| m.init)
    }

    #[test]
    fn round_trip_and_envelope() {
        let setup = Setup { start_time: 1.0, stop_time: Some(4.0), tolerance: Some(1e-8) };
        let b = blob(State::StepMode, Interface::CoSimulation, false, true, setup);
        let d = dec(&b).unwrap();
        assert_eq!((d.state, d.interface, d.event_mode_used, d.setup), (State::StepMode, Interface::CoSimulation, false, setup));
        assert_eq!(d.model, M { x: 2.5, init: true });
        for n in 0..b.len() {
            assert!(dec(&b[..n]).is_err(), "prefix of {n} bytes accepted");
        }
        for i in 0..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                assert!(dec(&c).is_err(), "bit {bit} of byte {i}");
            }
        }
        // Another FMU (token) or an FMI 2.0 blob is refused by the envelope.
        assert!(decode::<M>("{other}", &b, |m| m.init).unwrap_err().contains("another GUID"));
        let mut fmi2_blob = Vec::new();
        fmi2::serial::seal(fmi2::serial::STATE_MAGIC, TOKEN, &1u8, &mut fmi2_blob);
        assert!(dec(&fmi2_blob).unwrap_err().contains("magic"));
    }

    #[test]
    fn payloads_that_cannot_be_restored_are_refused() {
        let ok = Setup::default();
        let e = dec(&blob(State::ContinuousTimeMode, Interface::CoSimulation, false, true, ok)).unwrap_err();
        assert!(e.contains("inconsistent") && e.contains("ContinuousTimeMode"), "{e}");
        assert!(dec(&blob(State::StepMode, Interface::ModelExchange, false, true, ok)).is_err());
        assert!(dec(&blob(State::EventMode, Interface::CoSimulation, false, true, ok)).is_err());
        assert!(dec(&blob(State::EventMode, Interface::CoSimulation, true, true, ok)).is_ok());
        assert!(dec(&blob(State::EventMode, Interface::ModelExchange, true, true, ok)).unwrap_err().contains("eventModeUsed"));
        assert!(dec(&blob(State::StepMode, Interface::CoSimulation, false, false, ok)).unwrap_err().contains("not initialized"));
        assert!(dec(&blob(State::Instantiated, Interface::CoSimulation, false, true, ok)).unwrap_err().contains("inconsistent"));
        for init in [false, true] {
            assert!(dec(&blob(State::Terminated, Interface::ModelExchange, false, init, ok)).is_ok());
        }
        let bad = Setup { stop_time: Some(-1.0), ..ok };
        assert!(dec(&blob(State::StepMode, Interface::CoSimulation, false, true, bad)).unwrap_err().contains("setup"));
        // Unknown codes, resealed with a valid checksum.
        let reseal = |state: u16, interface: u8| {
            let mut b = Vec::new();
            let p = PayloadRef { state, interface, event_mode_used: false, setup: &ok, model: &M { x: 0.0, init: true } };
            seal(STATE_MAGIC, TOKEN, &p, &mut b);
            b
        };
        assert!(dec(&reseal(3, 1)).unwrap_err().contains("unknown instance state 3"));
        assert!(dec(&reseal(State::StepMode.code(), 9)).unwrap_err().contains("unknown interface"));
    }
}
