//! Call-sequence and argument fuzzing of the exported FMI 3.0 C functions.
//!
//! A model of the FMI 3.0 state machine of the three kinds of instance this
//! FMU makes (Model Exchange; Co-Simulation with and without Event Mode;
//! FMI 3.0 §2.3, §3.2, §4.2 and the masks of `fmi3::state::mask`) predicts,
//! for every call in every state, what the standard requires:
//!
//! - `Ok`: a legal call with valid arguments returns fmi3OK (or fmi3Warning);
//! - `Err`: an illegal call sequence ("Illegal call sequence" logged), an
//!   unknown value reference or one of another type, a value that may not be
//!   set now, a non-finite value, a parameter outside its range, NULL arrays
//!   with a length, a wrong `nValues`, an edited state blob, a wrong
//!   communication point, a non-positive step, a function this FMU does not
//!   provide: fmi3Error, and the instance is in Terminated afterwards (the
//!   model predicts every later call from there);
//! - `Step`: fmi3OK or fmi3Discard (the solver may give up on an extreme
//!   step; the instance then stays at the start of it);
//! - `Any`: what depends on numbers the model does not predict (inputs or
//!   states set to extreme values): any status but fmi3Fatal, no crash; an
//!   error still leaves Terminated.
//!
//! Every case ends with fmi3Reset, which must succeed, and a clean run of the
//! same instance that must be bitwise equal to a fresh instance's.
//!
//! Case count: `TV_FUZZ_CASES` (default 600); `TV_FUZZ_RANDOM=1` draws a
//! fresh seed (the default seed is fixed, so `make test` is reproducible).

mod api;

use api::*;
use model_description::{vr, BaseType, Causality, Kind as VKind, Variability, VARIABLES};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::ffi::CString;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

static CALLS: AtomicUsize = AtomicUsize::new(0);
static BY_EXPECT: [AtomicUsize; 4] = [AtomicUsize::new(0), AtomicUsize::new(0), AtomicUsize::new(0), AtomicUsize::new(0)];
static ILLEGAL: AtomicUsize = AtomicUsize::new(0);
static STEPS: AtomicUsize = AtomicUsize::new(0);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum St {
    Instantiated,
    Init,
    Event,
    Ctm,
    Step,
    Terminated,
}
use St::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    Pass,
    Fail,
    OkOrDiscard,
    Any,
}

#[derive(Debug, Clone)]
enum Vrs {
    /// Indices into the variables of a type (valid references).
    Valid(Vec<usize>),
    /// Arbitrary references (mostly unknown, some the layer's).
    Raw(Vec<u32>),
    /// A NULL array with a length.
    Null(usize),
}

#[derive(Debug, Clone)]
enum Blob {
    Intact,
    Flip(usize, u8),
    Truncated(usize),
}

#[derive(Debug, Clone)]
enum Op {
    Progress,
    SetDebugLogging { on: bool, cat: u8 },
    EnterInit { tol: Option<f64>, start: f64, stop: Option<f64> },
    ExitInit,
    EnterEventMode,
    Terminate,
    Reset,
    GetFloat64 { vrs: Vrs, extra_value: bool },
    GetOther { ty: u8, vrs: Vrs },
    SetFloat64 { vrs: Vrs, vals: Vec<f64> },
    SetInt64 { vrs: Vrs, vals: Vec<i64> },
    SetBoolean { byte: u8 },
    SetOther { ty: u8, vrs: Vrs },
    DoStep { off: f64, h: f64 },
    UpdateDiscreteStates,
    EnterCtm,
    EnterStepMode,
    CompletedIntegratorStep,
    SetTime { t: f64 },
    SetStates { x: Vec<f64> },
    MeArray { which: u8, n: usize },
    Derivative { adjoint: bool, unknowns: Vec<usize>, knowns: Vec<usize>, seed: f64, bad_len: bool },
    GetState { slot: usize },
    SetState { slot: usize },
    FreeState { slot: usize },
    Serialize { slot: usize },
    Deserialize { slot: usize, blob: Blob },
    Unsupported { which: u8 },
}

fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -5.0..5.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
        1 => prop::sample::select(vec![0.0, -0.0, 1e-300, 0.5, 1.0, 2.0, 25.0, 1e6]),
    ]
}

fn vrs() -> impl Strategy<Value = Vrs> {
    prop_oneof![
        8 => prop::collection::vec(0usize..64, 0..4).prop_map(Vrs::Valid),
        2 => prop::collection::vec(prop_oneof![0u32..400, Just(TIME), FIRST_EVENT_INDICATOR..FIRST_EVENT_INDICATOR + 8], 1..3).prop_map(Vrs::Raw),
        1 => (1usize..3).prop_map(Vrs::Null),
    ]
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        45 => Just(Op::Progress),
        1 => (any::<bool>(), 0u8..6).prop_map(|(on, cat)| Op::SetDebugLogging { on, cat }),
        2 => (prop::option::of(prop_oneof![Just(1e-6), Just(0.0), Just(f64::NAN)]), prop_oneof![Just(0.0), Just(1.0), Just(f64::NAN)], prop::option::of(prop_oneof![Just(5.0), Just(0.5), Just(f64::INFINITY)]))
            .prop_map(|(tol, start, stop)| Op::EnterInit { tol, start, stop }),
        2 => Just(Op::ExitInit),
        2 => Just(Op::EnterEventMode),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        4 => (vrs(), any::<bool>()).prop_map(|(vrs, extra_value)| Op::GetFloat64 { vrs, extra_value }),
        2 => (0u8..6, vrs()).prop_map(|(ty, vrs)| Op::GetOther { ty, vrs }),
        5 => (vrs(), prop::collection::vec(nasty_f64(), 0..4)).prop_map(|(vrs, vals)| Op::SetFloat64 { vrs, vals }),
        2 => (vrs(), prop::collection::vec(prop_oneof![0i64..2, Just(-1i64), Just(7), Just(1 << 40)], 0..3)).prop_map(|(vrs, vals)| Op::SetInt64 { vrs, vals }),
        1 => prop_oneof![Just(0u8), Just(1), Just(2), Just(255)].prop_map(|byte| Op::SetBoolean { byte }),
        1 => (0u8..6, vrs()).prop_map(|(ty, vrs)| Op::SetOther { ty, vrs }),
        4 => (prop_oneof![8 => Just(0.0), 1 => Just(0.5), 1 => Just(f64::NAN)], prop_oneof![6 => 0.001..0.3f64, 1 => Just(0.0), 1 => Just(-0.1), 1 => Just(f64::INFINITY), 1 => Just(3.0)])
            .prop_map(|(off, h)| Op::DoStep { off, h }),
        2 => Just(Op::UpdateDiscreteStates),
        2 => Just(Op::EnterCtm),
        2 => Just(Op::EnterStepMode),
        1 => Just(Op::CompletedIntegratorStep),
        2 => prop_oneof![0.0..2.0f64, Just(f64::NAN)].prop_map(|t| Op::SetTime { t }),
        2 => prop::collection::vec(prop_oneof![8 => -0.5..0.5f64, 1 => Just(f64::NAN), 1 => Just(1e200)], 5..8).prop_map(|x| Op::SetStates { x }),
        3 => (0u8..4, prop_oneof![8 => Just(6usize), 1 => Just(5), 1 => Just(0)]).prop_map(|(which, n)| Op::MeArray { which, n }),
        3 => (any::<bool>(), prop::collection::vec(0usize..22, 1..4), prop::collection::vec(0usize..10, 1..4), prop_oneof![Just(1.0), Just(-0.5), Just(f64::NAN)], prop::bool::weighted(0.1))
            .prop_map(|(adjoint, unknowns, knowns, seed, bad_len)| Op::Derivative { adjoint, unknowns, knowns, seed, bad_len }),
        2 => (0usize..3).prop_map(|slot| Op::GetState { slot }),
        2 => (0usize..3).prop_map(|slot| Op::SetState { slot }),
        1 => (0usize..3).prop_map(|slot| Op::FreeState { slot }),
        2 => (0usize..3).prop_map(|slot| Op::Serialize { slot }),
        2 => (0usize..3, prop_oneof![3 => Just(Blob::Intact), 1 => (0usize..4096, 0u8..8).prop_map(|(i, b)| Blob::Flip(i, b)), 1 => (0usize..4096).prop_map(Blob::Truncated)])
            .prop_map(|(slot, blob)| Op::Deserialize { slot, blob }),
        1 => (0u8..7).prop_map(|which| Op::Unsupported { which }),
    ]
}

/// Variables of an FMI 3.0 type from the table.
fn table(ty: BaseType, enumeration: bool) -> Vec<&'static model_description::Variable> {
    VARIABLES.iter().filter(|v| v.kind.base_type() == ty && v.enumeration.is_some() == enumeration).collect()
}

fn is_state(vr: u32) -> bool {
    VARIABLES.iter().any(|v| v.derivative_of == Some(vr))
}

/// What the importer knows of an FMU state it took.
#[derive(Debug, Clone, Copy)]
struct Snap {
    st: St,
    t: f64,
    stop: Option<f64>,
    extreme: bool,
}

struct Runner {
    inst: Instance,
    st: St,
    t: f64,
    stop: Option<f64>,
    /// Inputs or states were set to values whose consequences are not predicted.
    extreme: bool,
    /// logStatusError is on (errors must say why).
    log_errors: bool,
    slots: [Option<(State, Snap)>; 3],
    blobs: [Option<(Vec<u8>, Snap)>; 3],
    trace: Vec<String>,
}

fn values_ok(s: Status, e: Expect) -> bool {
    match e {
        Expect::Pass => s == OK || s == WARNING,
        Expect::Fail => s == ERROR,
        Expect::OkOrDiscard => s == OK || s == DISCARD,
        Expect::Any => s != FATAL,
    }
}

impl Runner {
    fn new(kind: Kind) -> Runner {
        let inst = Instance::new(kind, true);
        inst.env.take();
        Runner { inst, st: Instantiated, t: 0.0, stop: None, extreme: false, log_errors: true, slots: [None; 3], blobs: [None, None, None], trace: vec![] }
    }

    fn me(&self) -> bool {
        self.inst.kind == Kind::Me
    }

    fn i(&self) -> Inst {
        self.inst.i
    }

    /// Is the call legal in the current state (the mask), and for the
    /// interface? `me_only` / `cs_only` refuse the other interface.
    fn legal(&self, states: &[St]) -> bool {
        states.contains(&self.st)
    }

    fn snap(&self) -> Snap {
        Snap { st: self.st, t: self.t, stop: self.stop, extreme: self.extreme }
    }

    /// Check a call's status against the prediction, then follow it.
    fn outcome(&mut self, s: Status, e: Expect, legal: bool, what: &str) -> Result<bool, TestCaseError> {
        CALLS.fetch_add(1, Ordering::Relaxed);
        let e = if !legal { Expect::Fail } else { e };
        BY_EXPECT[e as usize].fetch_add(1, Ordering::Relaxed);
        self.trace.push(format!("{what} [{:?} in {:?}] -> {s}", e, self.st));
        let log = self.inst.env.take();
        if !values_ok(s, e) {
            return Err(TestCaseError::fail(format!("{what}: status {s}, expected {e:?} in {:?}\nlog: {log:?}\ntrace:\n  {}", self.st, self.trace.join("\n  "))));
        }
        if s == ERROR {
            if self.log_errors && !log.iter().any(|m| m.status == ERROR && m.category == "logStatusError") {
                return Err(TestCaseError::fail(format!("{what}: fmi3Error without a message\ntrace:\n  {}", self.trace.join("\n  "))));
            }
            if !legal {
                ILLEGAL.fetch_add(1, Ordering::Relaxed);
                if self.log_errors && !log.iter().any(|m| m.text.contains("Illegal call sequence")) {
                    return Err(TestCaseError::fail(format!("{what}: no 'Illegal call sequence' in {log:?}\ntrace:\n  {}", self.trace.join("\n  "))));
                }
            }
            self.st = Terminated;
        }
        Ok(s == OK || s == WARNING)
    }

    fn vr_array(&self, v: &Vrs, ty: BaseType, enumeration: bool) -> (Vec<u32>, bool, bool) {
        // (references, all valid variables of the type, null)
        match v {
            Vrs::Valid(idx) => {
                let vars = table(ty, enumeration);
                if vars.is_empty() {
                    return (idx.iter().map(|&i| i as u32 + 100).collect(), idx.is_empty(), false);
                }
                (idx.iter().map(|&i| vars[i % vars.len()].value_reference).collect(), true, false)
            }
            Vrs::Raw(r) => {
                let ok = r.iter().all(|&x| VARIABLES.iter().any(|v| v.value_reference == x && v.kind.base_type() == ty && v.enumeration.is_some() == enumeration));
                (r.clone(), ok, false)
            }
            Vrs::Null(n) => (vec![0; *n], false, true),
        }
    }

    /// May this variable be set to this value now (the layer's rules)?
    fn settable(&self, v: &model_description::Variable, x: model_description::Value) -> bool {
        let init = !matches!(self.st, Instantiated | Init);
        if init && self.me() && is_state(v.value_reference) {
            return model_description::check_value(v, x).is_ok();
        }
        if self.st == Ctm && !(v.causality == Causality::Input && v.variability == Variability::Continuous) {
            return false;
        }
        if init && v.causality == Causality::Parameter && v.variability != Variability::Tunable {
            return false;
        }
        model_description::check_set(v, x).is_ok()
    }

    fn run(&mut self, op: &Op) -> Result<(), TestCaseError> {
        use Expect::*;
        let i = self.i();
        let any_if = |extreme: bool, e: Expect| if extreme { Any } else { e };
        match op {
            Op::Progress => self.progress()?,
            Op::SetDebugLogging { on, cat } => {
                let names = ["logEvents", "logStatusWarning", "logStatusError", "logAll", "logNothing"];
                let (s, e) = if *cat as usize >= names.len() {
                    (unsafe { fmi3SetDebugLogging(i, *on, 0, std::ptr::null()) }, Pass)
                } else {
                    let c = CString::new(names[*cat as usize]).unwrap();
                    let p = [c.as_ptr()];
                    (unsafe { fmi3SetDebugLogging(i, *on, 1, p.as_ptr()) }, if *cat == 4 { Fail } else { Pass })
                };
                let was = self.log_errors;
                let changes_errors = *cat as usize >= names.len() || *cat == 2;
                if e == Fail {
                    self.log_errors = was;
                } else if changes_errors {
                    self.log_errors = *on;
                }
                self.outcome(s, e, true, &format!("fmi3SetDebugLogging({on}, {cat})"))?;
            }
            Op::EnterInit { tol, start, stop } => {
                let s = unsafe { fmi3EnterInitializationMode(i, tol.is_some(), tol.unwrap_or(0.0), *start, stop.is_some(), stop.unwrap_or(0.0)) };
                let valid = start.is_finite() && stop.is_none_or(|x| x.is_finite() && x >= *start);
                let legal = self.legal(&[Instantiated]);
                if self.outcome(s, if valid { Pass } else { Fail }, legal, "fmi3EnterInitializationMode")? {
                    self.st = Init;
                    self.t = *start;
                    self.stop = *stop;
                }
            }
            Op::ExitInit => {
                let s = unsafe { fmi3ExitInitializationMode(i) };
                if self.outcome(s, any_if(self.extreme, Pass), self.legal(&[Init]), "fmi3ExitInitializationMode")? {
                    self.st = if self.inst.kind == Kind::Cs { Step } else { Event };
                }
            }
            Op::EnterEventMode => {
                let s = unsafe { fmi3EnterEventMode(i) };
                let legal = self.legal(&[Ctm, Step]);
                let e = if self.inst.kind == Kind::Cs { Fail } else { Pass };
                if self.outcome(s, e, legal, "fmi3EnterEventMode")? {
                    self.st = Event;
                }
            }
            Op::Terminate => {
                let s = unsafe { fmi3Terminate(i) };
                if self.outcome(s, Pass, self.legal(&[Event, Ctm, Step]), "fmi3Terminate")? {
                    self.st = Terminated;
                }
            }
            Op::Reset => {
                let s = unsafe { fmi3Reset(i) };
                if self.outcome(s, Pass, true, "fmi3Reset")? {
                    (self.st, self.t, self.stop, self.extreme) = (Instantiated, 0.0, None, false);
                }
            }
            Op::GetFloat64 { vrs, extra_value } => {
                let (mut r, mut valid, null) = self.vr_array(vrs, BaseType::Real, false);
                if let Vrs::Raw(raw) = vrs {
                    // The layer's variables are Float64 too.
                    valid = raw.iter().all(|&x| x == TIME || (FIRST_EVENT_INDICATOR..FIRST_EVENT_INDICATOR + 6).contains(&x) || VARIABLES.iter().any(|v| v.value_reference == x && v.kind.base_type() == BaseType::Real));
                    r = raw.clone();
                }
                let nv = r.len() + usize::from(*extra_value);
                let mut out = vec![0.0; nv];
                let p = if null { std::ptr::null() } else { r.as_ptr() };
                let s = unsafe { fmi3GetFloat64(i, p, r.len(), out.as_mut_ptr(), nv) };
                let e = if !valid || null || *extra_value { Fail } else { any_if(self.extreme, Pass) };
                if self.outcome(s, e, true, &format!("fmi3GetFloat64({r:?}, nValues {nv})"))? && e == Pass {
                    if out.iter().any(|x| !x.is_finite()) {
                        return Err(TestCaseError::fail(format!("fmi3GetFloat64 returned a non-finite value with fmi3OK: {out:?}")));
                    }
                    if let Some(k) = r.iter().position(|&x| x == TIME) {
                        prop_assert_eq!(out[k], self.t, "time");
                    }
                }
            }
            Op::GetOther { ty, vrs } => {
                let s;
                let e;
                match ty {
                    0 => {
                        let (r, valid, null) = self.vr_array(vrs, BaseType::Integer, true);
                        let mut out = vec![0i64; r.len()];
                        s = unsafe { fmi3GetInt64(i, if null { std::ptr::null() } else { r.as_ptr() }, r.len(), out.as_mut_ptr(), r.len()) };
                        e = if valid && !null { Pass } else { Fail };
                        if s == OK && out.iter().any(|v| !(0..=1).contains(v)) {
                            return Err(TestCaseError::fail(format!("an enumeration outside its items: {out:?}")));
                        }
                    }
                    1 => {
                        let (r, valid, null) = self.vr_array(vrs, BaseType::Boolean, false);
                        let mut out = vec![false; r.len()];
                        s = unsafe { fmi3GetBoolean(i, if null { std::ptr::null() } else { r.as_ptr() }, r.len(), out.as_mut_ptr(), r.len()) };
                        e = if valid && !null { Pass } else { Fail };
                    }
                    _ => {
                        // Int32, String, Float32, UInt64: no variable has these types.
                        let (r, _, null) = self.vr_array(vrs, BaseType::String, false);
                        let mut buf = vec![0u64; r.len()];
                        let p = if null { std::ptr::null() } else { r.as_ptr() };
                        s = unsafe {
                            match ty {
                                2 => fmi3GetInt32(i, p, r.len(), buf.as_mut_ptr() as *mut i32, r.len()),
                                3 => fmi3GetString(i, p, r.len(), buf.as_mut_ptr() as *mut *const std::ffi::c_char, r.len()),
                                4 => fmi3GetFloat32(i, p, r.len(), buf.as_mut_ptr() as *mut f32, r.len()),
                                _ => fmi3GetUInt64(i, p, r.len(), buf.as_mut_ptr(), r.len()),
                            }
                        };
                        e = if r.is_empty() && !null { Pass } else { Fail };
                    }
                }
                self.outcome(s, e, true, &format!("fmi3Get type {ty} {vrs:?}"))?;
            }
            Op::SetFloat64 { vrs, vals } => {
                let (r, _, null) = self.vr_array(vrs, BaseType::Real, false);
                let mut valid = true;
                let n = r.len().min(vals.len());
                let (r, v) = (&r[..n], &vals[..n]);
                let mut extreme = false;
                if !null {
                    for (&x, &val) in r.iter().zip(v) {
                        match VARIABLES.iter().find(|w| w.value_reference == x && w.kind.base_type() == BaseType::Real) {
                            Some(w) => {
                                valid &= self.settable(w, model_description::Value::Real(val));
                                extreme |= val.abs() > 20.0 && (w.causality == Causality::Input || is_state(x));
                            }
                            None => valid = false,
                        }
                    }
                }
                let s = unsafe { fmi3SetFloat64(i, if null { std::ptr::null() } else { r.as_ptr() }, if null { 1 } else { n }, v.as_ptr(), if null { 1 } else { n }) };
                let legal = self.legal(&[Instantiated, Init, Event, Ctm, Step]);
                let e = if valid && !null { Pass } else { Fail };
                // A parameter change can make the model invalid in ways only it judges (Any from here).
                let param = r.iter().any(|&x| VARIABLES.iter().any(|w| w.value_reference == x && w.causality == Causality::Parameter));
                if self.outcome(s, e, legal, &format!("fmi3SetFloat64({r:?}, {v:?})"))? {
                    self.extreme |= extreme || param;
                }
            }
            Op::SetInt64 { vrs, vals } => {
                let (r, _, null) = self.vr_array(vrs, BaseType::Integer, true);
                let mut valid = true;
                let n = r.len().min(vals.len());
                if !null {
                    for (&x, &val) in r[..n].iter().zip(&vals[..n]) {
                        match VARIABLES.iter().find(|w| w.value_reference == x && w.enumeration.is_some()) {
                            Some(w) => valid &= i32::try_from(val).is_ok_and(|v| self.settable(w, model_description::Value::Integer(v))),
                            None => valid = false,
                        }
                    }
                }
                let s = unsafe { fmi3SetInt64(i, if null { std::ptr::null() } else { r.as_ptr() }, if null { 1 } else { n }, vals.as_ptr(), if null { 1 } else { n }) };
                let legal = self.legal(&[Instantiated, Init, Event, Step]);
                if self.outcome(s, if valid && !null { Pass } else { Fail }, legal, &format!("fmi3SetInt64({:?}, {:?})", &r[..n.min(r.len())], &vals[..n]))? && n > 0 {
                    // Another solver or law: the numbers are the model's business.
                    self.extreme = true;
                }
            }
            Op::SetBoolean { byte } => {
                let s = unsafe { fmi3SetBoolean(i, &vr::COUPLING, 1, byte, 1) };
                let legal = self.legal(&[Instantiated, Init, Event, Step]);
                let e = if matches!(self.st, Instantiated | Init) { Pass } else { Fail };
                if self.outcome(s, e, legal, &format!("fmi3SetBoolean(coupling, {byte})"))? {
                    let mut b = false;
                    let s2 = unsafe { fmi3GetBoolean(i, &vr::COUPLING, 1, &mut b, 1) };
                    self.outcome(s2, Pass, true, "fmi3GetBoolean(coupling)")?;
                    prop_assert_eq!(b, *byte != 0);
                    self.extreme = true;
                }
            }
            Op::SetOther { ty, vrs } => {
                let (r, _, null) = self.vr_array(vrs, BaseType::String, false);
                let buf = vec![0u64; r.len().max(1)];
                let p = if null { std::ptr::null() } else { r.as_ptr() };
                let s = unsafe {
                    match ty {
                        0 => fmi3SetInt32(i, p, r.len(), buf.as_ptr() as *const i32, r.len()),
                        1 => fmi3SetFloat32(i, p, r.len(), buf.as_ptr() as *const f32, r.len()),
                        2 => fmi3SetUInt8(i, p, r.len(), buf.as_ptr() as *const u8, r.len()),
                        3 => fmi3SetInt16(i, p, r.len(), buf.as_ptr() as *const i16, r.len()),
                        _ => fmi3SetUInt64(i, p, r.len(), buf.as_ptr(), r.len()),
                    }
                };
                let states: &[St] = if *ty == 1 { &[Instantiated, Init, Event, Ctm, Step] } else { &[Instantiated, Init, Event, Step] };
                self.outcome(s, if r.is_empty() && !null { Pass } else { Fail }, self.legal(states), &format!("fmi3Set type {ty} {r:?}"))?;
            }
            Op::DoStep { off, h } => {
                let cp = self.t + off;
                let (mut a, mut b, mut c, mut last) = (false, false, false, f64::NAN);
                let s = unsafe { fmi3DoStep(i, cp, *h, false, &mut a, &mut b, &mut c, &mut last) };
                let past_stop = self.stop.is_some_and(|stop| cp + h > stop + 1e-9 * stop.abs().max(1.0));
                let valid = *off == 0.0 && h.is_finite() && *h > 0.0 && !past_stop;
                let e = if valid { any_if(self.extreme, Expect::OkOrDiscard) } else { Fail };
                let ok = self.outcome(s, e, self.legal(&[Step]), &format!("fmi3DoStep({cp}, {h})"))?;
                if ok {
                    STEPS.fetch_add(1, Ordering::Relaxed);
                    prop_assert_eq!(last, cp + h);
                    prop_assert!(!a && !b && !c);
                    self.t = cp + h;
                } else if s == DISCARD {
                    prop_assert_eq!(last, self.t);
                }
            }
            Op::UpdateDiscreteStates => {
                let mut f = [true; 5];
                let mut next = 0.0;
                let s = unsafe { fmi3UpdateDiscreteStates(i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next) };
                if self.outcome(s, any_if(self.extreme, Pass), self.legal(&[Event]), "fmi3UpdateDiscreteStates")? {
                    // The only state change at an event: the rest projection
                    // (hybrid::event_update, Model Exchange after
                    // fmi3CompletedIntegratorStep) sets velocities to exactly 0.
                    let changed = std::mem::replace(&mut f[3], false);
                    prop_assert_eq!(f, [false; 5]);
                    if changed {
                        prop_assert!(self.me(), "states changed in Co-Simulation's Event Mode");
                        let mut x = [0.0; 6];
                        prop_assert_eq!(unsafe { fmi3GetContinuousStates(i, x.as_mut_ptr(), 6) }, OK);
                        prop_assert!(x[3..].contains(&0.0), "states changed but no velocity at rest: {:?}", x);
                    }
                }
            }
            Op::EnterCtm => {
                let s = unsafe { fmi3EnterContinuousTimeMode(i) };
                let e = if self.me() { Pass } else { Fail };
                if self.outcome(s, e, self.legal(&[Event]), "fmi3EnterContinuousTimeMode")? {
                    self.st = Ctm;
                }
            }
            Op::EnterStepMode => {
                let s = unsafe { fmi3EnterStepMode(i) };
                let e = if self.me() { Fail } else { Pass };
                if self.outcome(s, e, self.legal(&[Event]), "fmi3EnterStepMode")? {
                    self.st = Step;
                }
            }
            Op::CompletedIntegratorStep => {
                let (mut a, mut b) = (true, true);
                let s = unsafe { fmi3CompletedIntegratorStep(i, false, &mut a, &mut b) };
                if self.outcome(s, Pass, self.legal(&[Ctm]), "fmi3CompletedIntegratorStep")? {
                    prop_assert!(!a && !b);
                }
            }
            Op::SetTime { t } => {
                let s = unsafe { fmi3SetTime(i, *t) };
                let e = if self.me() && t.is_finite() { Pass } else { Fail };
                if self.outcome(s, e, self.legal(&[Event, Ctm]), &format!("fmi3SetTime({t})"))? {
                    self.t = *t;
                }
            }
            Op::SetStates { x } => {
                let s = unsafe { fmi3SetContinuousStates(i, x.as_ptr(), x.len()) };
                let e = if self.me() && x.len() == 6 && x.iter().all(|v| v.is_finite()) { Pass } else { Fail };
                if self.outcome(s, e, self.legal(&[Ctm]), &format!("fmi3SetContinuousStates({x:?})"))? {
                    self.extreme |= x.iter().any(|v| v.abs() > 1e3);
                }
            }
            Op::MeArray { which, n } => {
                let mut out = vec![0.0; *n];
                let s = unsafe {
                    match which {
                        0 => fmi3GetContinuousStateDerivatives(i, out.as_mut_ptr(), *n),
                        1 => fmi3GetEventIndicators(i, out.as_mut_ptr(), *n),
                        2 => fmi3GetContinuousStates(i, out.as_mut_ptr(), *n),
                        _ => fmi3GetNominalsOfContinuousStates(i, out.as_mut_ptr(), *n),
                    }
                };
                let e = if self.me() && *n == 6 { if *which < 2 { any_if(self.extreme, Pass) } else { Pass } } else { Fail };
                if self.outcome(s, e, self.legal(&[Init, Event, Ctm, Terminated]), &format!("ME array {which} n = {n}"))? && *which == 3 {
                    prop_assert!(out.iter().all(|v| *v > 0.0), "nominals > 0");
                }
            }
            Op::Derivative { adjoint, unknowns, knowns, seed, bad_len } => {
                // Unknowns: outputs (0..13) and derivatives (13..19), 19..22 not allowed (parameters);
                // knowns: inputs (0..2) and states (2..8), 8..10 not allowed.
                let outs = output_vrs();
                let ders = derivative_vrs();
                let (mut u_ok, mut k_ok) = (true, true);
                let u: Vec<Vr> = unknowns
                    .iter()
                    .map(|&k| match k {
                        0..=12 => outs[k],
                        13..=18 => ders[k - 13],
                        _ => {
                            u_ok = false;
                            vr::M
                        }
                    })
                    .collect();
                let states = state_vrs();
                let kn: Vec<Vr> = knowns
                    .iter()
                    .map(|&k| match k {
                        0 => vr::OMEGA_L,
                        1 => vr::OMEGA_R,
                        2..=7 => states[k - 2],
                        _ => {
                            k_ok = false;
                            vr::K
                        }
                    })
                    .collect();
                let (nseed, nsens) = if *adjoint { (u.len(), kn.len()) } else { (kn.len(), u.len()) };
                let nsens = if *bad_len { nsens + 1 } else { nsens };
                let seeds = vec![*seed; nseed];
                let mut out = vec![0.0; nsens];
                let s = unsafe {
                    let f = if *adjoint { fmi3GetAdjointDerivative } else { fmi3GetDirectionalDerivative };
                    f(i, u.as_ptr(), u.len(), kn.as_ptr(), kn.len(), seeds.as_ptr(), nseed, out.as_mut_ptr(), nsens)
                };
                let valid = u_ok && k_ok && seed.is_finite() && !bad_len;
                let e = if valid { if self.st == Init { Any } else { any_if(self.extreme, Pass) } } else { Fail };
                self.outcome(s, e, self.legal(&[Init, Event, Ctm, Step, Terminated]), &format!("partial derivative (adjoint {adjoint}) {u:?} x {kn:?}"))?;
            }
            Op::GetState { slot } => {
                let mut p: State = self.slots[*slot].map_or(std::ptr::null_mut(), |x| x.0);
                let s = unsafe { fmi3GetFMUState(i, &mut p) };
                if self.outcome(s, Pass, true, &format!("fmi3GetFMUState(slot {slot})"))? {
                    self.slots[*slot] = Some((p, self.snap()));
                }
            }
            Op::SetState { slot } => {
                let p = self.slots[*slot].map_or(std::ptr::null_mut(), |x| x.0);
                let s = unsafe { fmi3SetFMUState(i, p) };
                let e = if self.slots[*slot].is_some() { Pass } else { Fail };
                if self.outcome(s, e, true, &format!("fmi3SetFMUState(slot {slot})"))? {
                    let snap = self.slots[*slot].unwrap().1;
                    (self.st, self.t, self.stop, self.extreme) = (snap.st, snap.t, snap.stop, snap.extreme);
                }
            }
            Op::FreeState { slot } => {
                let mut p = self.slots[*slot].map_or(std::ptr::null_mut(), |x| x.0);
                let s = unsafe { fmi3FreeFMUState(i, &mut p) };
                if self.outcome(s, Pass, true, &format!("fmi3FreeFMUState(slot {slot})"))? {
                    prop_assert!(p.is_null());
                    self.slots[*slot] = None;
                }
            }
            Op::Serialize { slot } => {
                let Some((p, snap)) = self.slots[*slot] else {
                    let mut n = 0;
                    let s = unsafe { fmi3SerializedFMUStateSize(i, std::ptr::null_mut(), &mut n) };
                    self.outcome(s, Fail, true, "fmi3SerializedFMUStateSize(NULL)")?;
                    return Ok(());
                };
                let mut n = 0;
                let s = unsafe { fmi3SerializedFMUStateSize(i, p, &mut n) };
                if self.outcome(s, Pass, true, "fmi3SerializedFMUStateSize")? {
                    let mut b = vec![0u8; n];
                    let s = unsafe { fmi3SerializeFMUState(i, p, b.as_mut_ptr(), n) };
                    if self.outcome(s, Pass, true, "fmi3SerializeFMUState")? {
                        self.blobs[*slot] = Some((b, snap));
                    }
                }
            }
            Op::Deserialize { slot, blob } => {
                let Some((bytes, snap)) = self.blobs[*slot].clone() else { return Ok(()) };
                let (b, intact) = match blob {
                    Blob::Intact => (bytes.clone(), true),
                    Blob::Flip(k, bit) => {
                        let mut b = bytes.clone();
                        let k = k % b.len();
                        b[k] ^= 1 << bit;
                        (b, false)
                    }
                    Blob::Truncated(k) => (bytes[..k % bytes.len()].to_vec(), false),
                };
                let mut p: State = std::ptr::null_mut();
                let s = unsafe { fmi3DeserializeFMUState(i, b.as_ptr(), b.len(), &mut p) };
                if self.outcome(s, if intact { Pass } else { Fail }, true, &format!("fmi3DeserializeFMUState({blob:?})"))? {
                    // Into a free slot (the old one is freed first, as an importer would).
                    if let Some((old, _)) = self.slots[*slot] {
                        let mut old = old;
                        let s = unsafe { fmi3FreeFMUState(i, &mut old) };
                        self.outcome(s, Pass, true, "fmi3FreeFMUState(before deserialize)")?;
                    }
                    self.slots[*slot] = Some((p, snap));
                } else {
                    prop_assert!(p.is_null(), "a refused blob left an FMU state");
                }
            }
            Op::Unsupported { which } => {
                let s = unsafe {
                    match which {
                        0 => fmi3EnterConfigurationMode(i),
                        1 => fmi3ExitConfigurationMode(i),
                        2 => fmi3EvaluateDiscreteStates(i),
                        3 => fmi3GetOutputDerivatives(i, &vr::X, 1, &1, &mut 0.0, 1),
                        4 => fmi3ActivateModelPartition(i, 0, self.t),
                        5 => fmi3GetShiftDecimal(i, &0, 1, &mut 0.0),
                        _ => fmi3GetNumberOfVariableDependencies(i, vr::X, &mut 0),
                    }
                };
                self.outcome(s, Fail, true, &format!("unsupported function {which}"))?;
            }
        }
        Ok(())
    }

    /// The next call of a normal simulation from the current state.
    fn progress(&mut self) -> Result<(), TestCaseError> {
        let i = self.i();
        match self.st {
            Instantiated => self.run(&Op::EnterInit { tol: None, start: 0.0, stop: None }),
            Init => self.run(&Op::ExitInit),
            Event if self.me() => {
                self.run(&Op::UpdateDiscreteStates)?;
                self.run(&Op::EnterCtm)
            }
            Event => self.run(&Op::EnterStepMode),
            Ctm => {
                // One explicit Euler step of 10 ms.
                let mut x = [0.0; 6];
                let mut dx = [0.0; 6];
                let s = unsafe { fmi3GetContinuousStates(i, x.as_mut_ptr(), 6) };
                if !self.outcome(s, Expect::Pass, true, "fmi3GetContinuousStates")? {
                    return Ok(());
                }
                let s = unsafe { fmi3GetContinuousStateDerivatives(i, dx.as_mut_ptr(), 6) };
                if !self.outcome(s, if self.extreme { Expect::Any } else { Expect::Pass }, true, "fmi3GetContinuousStateDerivatives")? {
                    return Ok(());
                }
                let x: Vec<f64> = x.iter().zip(&dx).map(|(a, b)| a + 0.01 * b).collect();
                self.run(&Op::SetTime { t: self.t + 0.01 })?;
                self.run(&Op::SetStates { x })
            }
            Step => self.run(&Op::DoStep { off: 0.0, h: 0.05 }),
            Terminated => self.run(&Op::Reset),
        }
    }

    /// Reset, then the clean run must equal a fresh instance's.
    fn finish(mut self) -> Result<(), TestCaseError> {
        for k in 0..3 {
            if let Some((mut p, _)) = self.slots[k].take() {
                let s = unsafe { fmi3FreeFMUState(self.i(), &mut p) };
                prop_assert_eq!(s, OK);
            }
        }
        let s = unsafe { fmi3Reset(self.i()) };
        prop_assert_eq!(s, OK, "fmi3Reset at the end: {:?}", self.inst.env.take());
        let kind = self.inst.kind;
        let got = clean_run(&mut self.inst);
        prop_assert!(got == *reference(kind), "the clean run after fmi3Reset differs from a fresh instance's\ntrace:\n  {}", self.trace.join("\n  "));
        Ok(())
    }
}

/// 1.5 s of driving with changing inputs (both interfaces' way), the
/// outputs after every 50 ms as bits.
fn clean_run(inst: &mut Instance) -> Vec<u64> {
    const SCHEDULE: [(f64, f64); 6] = [(4.0, 4.0), (4.0, 2.0), (-3.0, 3.0), (0.0, 0.0), (20.0, -20.0), (2.0, 4.0)];
    inst.init(0.0, None);
    let outs = output_vrs();
    let mut bits = Vec::new();
    let i = inst.i;
    unsafe {
        if inst.kind == Kind::Me {
            let mut f = [false; 5];
            let mut next = 0.0;
            assert_eq!(fmi3UpdateDiscreteStates(i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next), OK);
            assert_eq!(fmi3EnterContinuousTimeMode(i), OK);
        } else if inst.kind == Kind::CsEventMode {
            assert_eq!(fmi3EnterStepMode(i), OK);
        }
    }
    let (mut x, mut dx) = ([0.0; 6], [0.0; 6]);
    for k in 0..30 {
        let (l, r) = SCHEDULE[k / 5];
        assert_eq!(inst.set(vr::OMEGA_L, l), OK);
        assert_eq!(inst.set(vr::OMEGA_R, r), OK);
        let t = k as f64 * 0.05;
        unsafe {
            if inst.kind == Kind::Me {
                for j in 0..5 {
                    assert_eq!(fmi3GetContinuousStates(i, x.as_mut_ptr(), 6), OK);
                    assert_eq!(fmi3GetContinuousStateDerivatives(i, dx.as_mut_ptr(), 6), OK);
                    for n in 0..6 {
                        x[n] += 0.01 * dx[n];
                    }
                    assert_eq!(fmi3SetTime(i, t + (j + 1) as f64 * 0.01), OK);
                    assert_eq!(fmi3SetContinuousStates(i, x.as_ptr(), 6), OK);
                }
            } else {
                assert_eq!(inst.step(t, 0.05).0, OK, "{:?}", inst.env.take());
            }
        }
        bits.extend(inst.get(&outs).iter().map(|v| v.to_bits()));
    }
    bits
}

fn reference(kind: Kind) -> &'static Vec<u64> {
    static R: [OnceLock<Vec<u64>>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let k = match kind {
        Kind::Me => 0,
        Kind::Cs => 1,
        Kind::CsEventMode => 2,
    };
    R[k].get_or_init(|| clean_run(&mut Instance::new(kind, false)))
}

fn cases(default: u32) -> u32 {
    std::env::var("TV_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn runner(cases: u32) -> TestRunner {
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 2000, ..Config::default() };
    if std::env::var_os("TV_FUZZ_RANDOM").is_some() {
        TestRunner::new(config)
    } else {
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
    }
}

#[test]
fn random_fmi3_call_sequences_follow_the_standard() {
    let mut runner = runner(cases(600));
    let kinds = prop_oneof![Just(Kind::Me), Just(Kind::Cs), Just(Kind::CsEventMode)];
    let result = runner.run(&(kinds, prop::collection::vec(op(), 1..90)), |(kind, ops)| {
        let mut r = Runner::new(kind);
        for op in &ops {
            r.run(op)?;
        }
        r.finish()
    });
    let l = |a: &AtomicUsize| a.load(Ordering::Relaxed);
    println!(
        "fmi3 fuzz: {} FMI calls: {} required OK, {} required Error ({} illegal call sequences), {} OK or Discard, {} left to the FMU; {} successful DoSteps",
        l(&CALLS),
        l(&BY_EXPECT[0]),
        l(&BY_EXPECT[1]),
        l(&ILLEGAL),
        l(&BY_EXPECT[2]),
        l(&BY_EXPECT[3]),
        l(&STEPS)
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}

#[test]
fn the_three_kinds_of_clean_run_are_reproducible() {
    for kind in [Kind::Me, Kind::Cs, Kind::CsEventMode] {
        let a = clean_run(&mut Instance::new(kind, false));
        assert_eq!(&a, reference(kind));
        assert!(a.iter().any(|&b| f64::from_bits(b) != 0.0));
    }
    // Co-Simulation with and without Event Mode: the same numbers.
    assert_eq!(reference(Kind::Cs), reference(Kind::CsEventMode));
    let _ = VKind::Boolean { start: None };
}
