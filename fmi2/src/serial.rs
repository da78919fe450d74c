//! The byte format of serialized FMU states: a small versioned, checksummed
//! envelope around a postcard payload (the serde form of the layer's part and
//! of the model).
//!
//! ```text
//! offset  size  field
//!  0       8    magic: b"FMI2STAT" (fmi2SerializeFMUstate) or b"FMI2MODL" (Model::serialize_state)
//!  8       4    format version (u32 LE) = FORMAT_VERSION
//! 12       8    FNV-1a 64 of the GUID the binary was built with (u64 LE)
//! 20       8    n = length of the payload (u64 LE)
//! 28       n    payload: postcard of `InstanceState` (or of the model alone)
//! 28+n     8    checksum of bytes [0, 28+n) (u64 LE): word-wise FNV-1a 64, see [`checksum`]
//! ```
//!
//! Everything is checked on load; any mismatch is an error naming it. The
//! checksum detects every change confined to one 8-byte word (each step of
//! the hash is a bijection), so every single bit flip is refused, and the
//! announced length every truncation; on top of that the payload is validated field by field (an edited
//! blob with a recomputed checksum still cannot carry a non-finite value, a
//! parameter outside its declared range, or an instance state that cannot be
//! restored).

use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::state::{Interface, State};

pub const STATE_MAGIC: &[u8; 8] = b"FMI2STAT";
pub const MODEL_MAGIC: &[u8; 8] = b"FMI2MODL";
/// 3: the payload records the interface type (Model Exchange added).
pub const FORMAT_VERSION: u32 = 3;
pub const HEADER_LEN: usize = 28;
pub const TRAILER_LEN: usize = 8;

/// What the FMI layer stores besides the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
}

impl Default for Setup {
    fn default() -> Self {
        Setup { start_time: 0.0, stop_time: None, tolerance: None }
    }
}

impl Setup {
    /// The rules fmi2SetupExperiment enforces, for a restored setup.
    pub fn check(&self) -> Result<(), String> {
        if !self.start_time.is_finite() {
            return Err(format!("start time {} is not finite", self.start_time));
        }
        if let Some(stop) = self.stop_time {
            if !(stop.is_finite() && stop >= self.start_time) {
                return Err(format!("stop time {stop} is not finite and >= the start time"));
            }
        }
        if let Some(tol) = self.tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return Err(format!("tolerance {tol} is not finite and > 0"));
            }
        }
        Ok(())
    }
}

/// FNV-1a 64 over the bytes (the GUID hash).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The envelope's checksum: FNV-1a 64 over 8-byte little-endian words (the
/// last word zero-padded), then the length. Each step `h = (h ^ w) * P`
/// (P odd) is a bijection of the word and of the state, so any change
/// confined to one word, in particular every single bit flip, changes the
/// sum; eight times fewer multiplications than byte-wise FNV-1a.
pub fn checksum(bytes: &[u8]) -> u64 {
    const P: u64 = 0x0000_0100_0000_01b3;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        h = (h ^ u64::from_le_bytes(w.try_into().unwrap())).wrapping_mul(P);
    }
    let rest = words.remainder();
    if !rest.is_empty() {
        let mut w = [0u8; 8];
        w[..rest.len()].copy_from_slice(rest);
        h = (h ^ u64::from_le_bytes(w)).wrapping_mul(P);
    }
    (h ^ bytes.len() as u64).wrapping_mul(P)
}

/// Append the envelope around the postcard form of `payload` to `out`.
pub fn seal<T: Serialize + ?Sized>(magic: &[u8; 8], guid: &str, payload: &T, out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(magic);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&fnv1a64(guid.as_bytes()).to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes());
    let body = out.len();
    debug_assert_eq!(body - start, HEADER_LEN);
    // Serializing plain data into a Vec cannot fail.
    let mut tail = std::mem::take(out);
    tail = postcard::to_extend(payload, tail).expect("postcard into a Vec");
    *out = tail;
    let n = (out.len() - body) as u64;
    out[body - 8..body].copy_from_slice(&n.to_le_bytes());
    let sum = checksum(&out[start..]);
    out.extend_from_slice(&sum.to_le_bytes());
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// Check the envelope and return the payload bytes.
pub fn open<'a>(magic: &[u8; 8], guid: &str, b: &'a [u8]) -> Result<&'a [u8], String> {
    if b.len() < HEADER_LEN + TRAILER_LEN {
        return Err(format!(
            "serialized FMU state is truncated: {} bytes, a valid one has at least {}",
            b.len(),
            HEADER_LEN + TRAILER_LEN
        ));
    }
    if &b[0..8] != magic {
        return Err(format!(
            "serialized FMU state has a wrong magic number (expected {:?}): not a state of this kind",
            String::from_utf8_lossy(magic)
        ));
    }
    let version = u32::from_le_bytes(b[8..12].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(format!(
            "serialized FMU state has format version {version}, this FMU reads version {FORMAT_VERSION}"
        ));
    }
    if u64_at(b, 12) != fnv1a64(guid.as_bytes()) {
        return Err(format!("serialized FMU state was written by an FMU with another GUID than {guid}"));
    }
    let n = u64_at(b, 20);
    let expected = (HEADER_LEN as u64).checked_add(n).and_then(|x| x.checked_add(TRAILER_LEN as u64));
    if expected != Some(b.len() as u64) {
        return Err(format!(
            "serialized FMU state has {} bytes but its header announces {} payload bytes ({} in total): truncated or corrupted",
            b.len(),
            n,
            expected.map(|e| e.to_string()).unwrap_or_else(|| "overflow".into())
        ));
    }
    let end = HEADER_LEN + n as usize;
    if u64_at(b, end) != checksum(&b[..end]) {
        return Err("serialized FMU state is corrupted: checksum mismatch".into());
    }
    Ok(&b[HEADER_LEN..end])
}

/// [`open`] and decode the payload as a `T` (every byte must be used; the
/// type's own `Deserialize` validates the values).
pub fn open_as<T: DeserializeOwned>(magic: &[u8; 8], guid: &str, b: &[u8]) -> Result<T, String> {
    let payload = open(magic, guid, b)?;
    let (value, rest) =
        postcard::take_from_bytes::<T>(payload).map_err(|e| format!("serialized FMU state is not valid: {e}"))?;
    if !rest.is_empty() {
        return Err(format!("serialized FMU state has {} bytes after its payload", rest.len()));
    }
    Ok(value)
}

/// The instance states an FMU state may carry: those in which this layer's
/// instances can be when fmi2GetFMUstate is called. Never Fatal (no call is
/// allowed in it), StepInProgress or StepCanceled (this FMU has no
/// asynchronous steps, it never enters them).
pub const RESTORABLE: [State; 8] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
    State::EventMode,
    State::ContinuousTimeMode,
];

/// The payload of fmi2SerializeFMUstate, borrowed for writing.
#[derive(Serialize)]
pub struct InstanceStateRef<'a, M> {
    pub state: u16,
    /// [`Interface::code`].
    pub interface: u8,
    pub setup: &'a Setup,
    pub model: &'a M,
}

/// The payload of fmi2SerializeFMUstate, owned for reading.
#[derive(Deserialize)]
pub struct InstanceState<M> {
    pub state: u16,
    pub interface: u8,
    pub setup: Setup,
    pub model: M,
}

/// Decode an fmi2SerializeFMUstate blob: envelope, payload, the instance
/// state (one of [`RESTORABLE`], of the blob's interface type, consistent
/// with whether the model is initialized: `initialized(model)`), the
/// interface type and the setup.
pub fn decode_instance<M: DeserializeOwned>(
    guid: &str,
    b: &[u8],
    initialized: impl Fn(&M) -> bool,
) -> Result<(State, Interface, Setup, M), String> {
    let s: InstanceState<M> = open_as(STATE_MAGIC, guid, b)?;
    let interface = Interface::from_code(s.interface)
        .ok_or_else(|| format!("serialized FMU state has an unknown interface type {}", s.interface))?;
    let state = State::from_code(s.state)
        .filter(|st| RESTORABLE.contains(st))
        .ok_or_else(|| match State::from_code(s.state) {
            Some(st) => format!("serialized FMU state carries the instance state {st}, which cannot be restored"),
            None => format!("serialized FMU state has an unknown instance state {}", s.state),
        })?;
    if !state.belongs_to(interface) {
        return Err(format!("serialized FMU state is inconsistent: instance state {state} in a {interface} instance"));
    }
    let init = initialized(&s.model);
    let consistent = match state {
        State::Instantiated | State::InitializationMode => !init,
        State::StepComplete | State::StepFailed | State::Terminated | State::EventMode | State::ContinuousTimeMode => {
            init
        }
        _ => true,
    };
    if !consistent {
        return Err(format!(
            "serialized FMU state is inconsistent: instance state {state} with a model that is {}initialized",
            if init { "" } else { "not " }
        ));
    }
    s.setup.check().map_err(|e| format!("serialized FMU state has a bad experiment setup: {e}"))?;
    Ok((state, interface, s.setup, s.model))
}

/// Encode an fmi2SerializeFMUstate blob into `out` (cleared first).
pub fn encode_instance<M: Serialize>(
    guid: &str,
    state: State,
    interface: Interface,
    setup: &Setup,
    model: &M,
    out: &mut Vec<u8>,
) {
    out.clear();
    seal(STATE_MAGIC, guid, &InstanceStateRef { state: state.code(), interface: interface.code(), setup, model }, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    const GUID: &str = "{test}";

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct M {
        x: f64,
        init: bool,
    }

    fn sample() -> Vec<u8> {
        let setup = Setup { start_time: 0.5, stop_time: Some(10.0), tolerance: None };
        let mut b = Vec::new();
        encode_instance(GUID, State::StepComplete, Interface::CoSimulation, &setup, &M { x: 1.25, init: true }, &mut b);
        b
    }

    fn decode(b: &[u8]) -> Result<(State, Setup, M), String> {
        decode_instance(GUID, b, |m: &M| m.init).map(|(s, i, setup, m)| {
            assert_eq!(s.belongs_to(i), true);
            (s, setup, m)
        })
    }

    #[test]
    fn round_trip() {
        let b = sample();
        let (s, setup, model) = decode(&b).unwrap();
        assert_eq!(s, State::StepComplete);
        assert_eq!(setup, Setup { start_time: 0.5, stop_time: Some(10.0), tolerance: None });
        assert_eq!(model, M { x: 1.25, init: true });
    }

    #[test]
    fn every_truncation_is_rejected() {
        let b = sample();
        for n in 0..b.len() {
            assert!(decode(&b[..n]).is_err(), "prefix of {n} bytes accepted");
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let b = sample();
        for i in 0..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                assert!(decode(&c).is_err(), "flip of bit {bit} in byte {i} accepted");
            }
        }
    }

    #[test]
    fn messages_name_the_problem() {
        let mut b = sample();
        b[0] = b'X';
        assert!(decode(&b).unwrap_err().contains("magic"));
        let mut b = sample();
        b[8] = 9;
        assert!(decode(&b).unwrap_err().contains("format version 9"));
        let mut b = sample();
        b[12] ^= 1;
        assert!(decode(&b).unwrap_err().contains("GUID"));
        let b = sample();
        assert!(decode(&b[..b.len() - 1]).unwrap_err().contains("truncated"));
        let mut b = sample();
        b[HEADER_LEN] ^= 0x10;
        assert!(decode(&b).unwrap_err().contains("checksum"));
        // A model blob is not an instance blob.
        let mut m = Vec::new();
        seal(MODEL_MAGIC, GUID, &M { x: 0.0, init: false }, &mut m);
        assert!(decode(&m).unwrap_err().contains("magic"));
    }

    /// Blobs edited with the checksum recomputed: the payload itself is
    /// checked.
    #[test]
    fn edited_blobs_with_a_valid_checksum_are_checked() {
        let reseal_as = |state: u16, interface: u8, setup: Setup, init: bool| {
            let mut b = Vec::new();
            let p = InstanceStateRef { state, interface, setup: &setup, model: &M { x: 0.0, init } };
            seal(STATE_MAGIC, GUID, &p, &mut b);
            b
        };
        let reseal = |state: u16, setup: Setup, init: bool| {
            let i = if matches!(State::from_code(state), Some(State::EventMode | State::ContinuousTimeMode)) { 0 } else { 1 };
            reseal_as(state, i, setup, init)
        };
        // The interface type must be known and match the instance state.
        assert!(decode(&reseal_as(State::StepComplete.code(), 7, Setup::default(), true)).unwrap_err().contains("unknown interface"));
        for (st, i) in [(State::StepComplete, 0), (State::StepFailed, 0), (State::EventMode, 1), (State::ContinuousTimeMode, 1)] {
            let e = decode(&reseal_as(st.code(), i, Setup::default(), true)).unwrap_err();
            assert!(e.contains("inconsistent") && e.contains(&st.to_string()), "{e}");
        }
        let ok = Setup::default();
        for st in [State::Fatal, State::StepInProgress, State::StepCanceled] {
            let e = decode(&reseal(st.code(), ok, true)).unwrap_err();
            assert!(e.contains(&format!("instance state {st}, which cannot be restored")), "{e}");
        }
        assert!(decode(&reseal(3, ok, true)).unwrap_err().contains("unknown instance state 3"));
        for st in RESTORABLE {
            let init = !matches!(st, State::Instantiated | State::InitializationMode);
            assert!(decode(&reseal(st.code(), ok, init)).is_ok(), "{st}");
        }
        // The machine state must match the model's.
        assert!(decode(&reseal(State::StepComplete.code(), ok, false)).unwrap_err().contains("inconsistent"));
        assert!(decode(&reseal(State::Instantiated.code(), ok, true)).unwrap_err().contains("inconsistent"));
        // The setup is checked like fmi2SetupExperiment checks it.
        for bad in [
            Setup { start_time: f64::NAN, ..ok },
            Setup { stop_time: Some(-1.0), ..ok },
            Setup { tolerance: Some(0.0), ..ok },
        ] {
            assert!(decode(&reseal(State::StepComplete.code(), bad, true)).unwrap_err().contains("setup"));
        }
        // Trailing bytes inside the payload.
        let mut b = Vec::new();
        seal(STATE_MAGIC, GUID, &(State::StepComplete.code(), 1u8, ok, M { x: 0.0, init: true }, 7u8), &mut b);
        assert!(decode(&b).unwrap_err().contains("after its payload"));
    }
}
