//! Call-sequence and argument fuzzing of the exported FMI 2.0 C functions.
//!
//! A model of the FMI 2.0 Co-Simulation state machine (FMI 2.0.x, section
//! 4.2.4, the table of allowed calls; the same masks as the QTronic FMU SDK /
//! Reference-FMUs) predicts, for every call in every state, which status the
//! standard requires:
//!
//! - `Ok`: a legal call with valid arguments must return fmi2OK (or Warning);
//! - `Err`: an illegal call sequence, an unknown value reference, a value
//!   reference of the wrong type, a variable that may not be set now, a NULL
//!   array with n > 0, a truncated state blob, a wrong communication point, a
//!   negative or non-finite step must return fmi2Error — and, with logging on,
//!   log a message with status fmi2Error (for a wrong state: "Illegal call
//!   sequence");
//! - `Any`: what the standard leaves to the FMU (unsupported optional
//!   functions, calls after an error, ...): any status except Fatal/Pending,
//!   and no crash.
//!
//! Where the standard leaves a choice, the FMU's documented policy is
//! required as well (crate `fmi2`, "Decisions"): a parameter outside its
//! declared min/max and any non-finite Real are fmi2Error when set, an input
//! outside its min/max is accepted; fmi2DoStep is accepted in StepFailed
//! (retry after a discard) and a discard leaves every output bitwise as it
//! was, with fmi2LastSuccessfulTime at the start of the failed step; no
//! fmi2GetReal returns a non-finite value with fmi2OK; a serialized state with
//! any byte changed, or bytes added, is refused.
//!
//! After fmi2Error the model is in state `Error` (the standard only allows
//! Reset/Free/Get/FMU-state calls then). Every case ends with fmi2Reset, which
//! must succeed, and a clean run that must be bitwise equal to the clean run
//! of a fresh instance.
//!
//! Case count: `TV_FUZZ_CASES` (default 1000, ~15 s in debug; the long target uses more).
//!
//! The Model Exchange state machine has its own model (at the end of this
//! file, `random_model_exchange_call_sequences_follow_the_standard`, 300
//! cases by default, ~2 s); `tests/sanitize/valgrind.sh` runs it too.

#[path = "conformance_ffi.rs"]
mod ffi;

use ffi::*;
use model_description::{vr, BaseType, Causality, Kind, VARIABLES};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::ffi::{c_char, CString};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

static CALLS: AtomicUsize = AtomicUsize::new(0);
static CASES: AtomicUsize = AtomicUsize::new(0);
/// Calls by predicted outcome: [Ok, Err, Any], and DoSteps that advanced time.
static BY_EXPECT: [AtomicUsize; 3] = [AtomicUsize::new(0), AtomicUsize::new(0), AtomicUsize::new(0)];
static STEPS_DONE: AtomicUsize = AtomicUsize::new(0);
static DISCARDS: AtomicUsize = AtomicUsize::new(0);
static ILLEGAL: AtomicUsize = AtomicUsize::new(0);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum St {
    Instantiated,
    InitMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    /// The FMU made a choice the standard allows but the model cannot follow
    /// (e.g. restoring an FMU state taken in another state): only Reset is
    /// predicted.
    Unknown,
}

use St::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    Ok,
    Err,
    Any,
}

/// How the value-reference array of a Get/Set call is made.
#[derive(Debug, Clone)]
enum Vrs {
    /// Indices into the variables of the call's base type (valid).
    Valid(Vec<usize>),
    /// `n` copies of a valid value reference (large arrays).
    Large(usize, usize),
    /// Arbitrary references, most of them unknown.
    Raw(Vec<u32>),
    /// nvr = 0 with NULL arrays.
    Empty,
    /// NULL arrays with nvr > 0.
    Null(usize),
}

#[derive(Debug, Clone)]
enum Cp {
    /// The current time, as the importer tracks it.
    Exact,
    /// Off by this much.
    Off(f64),
    Value(f64),
}

#[derive(Debug, Clone)]
enum Blob {
    Intact,
    Truncated(usize),
    Extended(usize),
    Corrupted(usize, u8),
    Empty,
    NullPtr,
}

#[derive(Debug, Clone)]
enum Op {
    /// The next step of a normal simulation from the current state.
    Progress,
    /// Before initialization: solver 0 with h = 1e-7 s, so that a DoStep of
    /// 10 s is more internal steps than a call accepts: a discard, at once.
    ArmDiscard,
    SetDebugLogging { on: bool, cats: Vec<u8>, null_with_n: bool },
    SetupExperiment { tol: Option<f64>, start: f64, stop: Option<f64> },
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    Get { ty: u8, vrs: Vrs },
    SetReal { vrs: Vrs, vals: Vec<f64> },
    SetInteger { vrs: Vrs, vals: Vec<i32> },
    SetBoolean { vrs: Vrs, vals: Vec<i32> },
    SetString { vrs: Vrs },
    DoStep { cp: Cp, h: f64, no_prior: bool },
    CancelStep,
    GetStatus { which: u8, kind: i32, null: bool },
    GetState { slot: usize, null: bool },
    SetState { slot: usize },
    FreeState { slot: usize, null: bool },
    Serialize { slot: usize, short: bool },
    Deserialize { slot: usize, blob: Blob },
    InputDerivatives { vrs: Vrs, order: i32, val: f64 },
    OutputDerivatives { vrs: Vrs, order: i32 },
    DirectionalDerivative { vrs: Vrs },
}

fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -25.0f64..25.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-1e308),
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => Just(5e-324),
        1 => Just(20.0),
        1 => Just(-20.0),
        1 => Just(20.000000001),
        1 => any::<f64>(),
    ]
}

fn nasty_i32() -> impl Strategy<Value = i32> {
    prop_oneof![3 => 0..2i32, 1 => Just(-1), 1 => Just(2), 1 => Just(i32::MIN), 1 => Just(i32::MAX), 1 => any::<i32>()]
}

fn vrs() -> impl Strategy<Value = Vrs> {
    prop_oneof![
        6 => prop::collection::vec(0usize..64, 1..6).prop_map(Vrs::Valid),
        1 => (0usize..64, prop_oneof![Just(1000usize), Just(10_000usize)]).prop_map(|(i, n)| Vrs::Large(i, n)),
        2 => prop::collection::vec(
            prop_oneof![0u32..500, Just(u32::MAX), Just(199), Just(401), any::<u32>()], 1..4
        ).prop_map(Vrs::Raw),
        1 => Just(Vrs::Empty),
        1 => (1usize..4).prop_map(Vrs::Null),
    ]
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => prop_oneof![Just(0.001), Just(0.01), Just(0.05), Just(0.1), Just(0.25), Just(1.0), Just(1e-9), Just(1e-6)],
        1 => Just(10.0),
        3 => 1e-4f64..2.0,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => Just(-0.1),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(5e-324),
    ]
}

fn op() -> impl Strategy<Value = Op> {
    let slot = 0usize..3;
    prop_oneof![
        60 => Just(Op::Progress),
        2 => Just(Op::ArmDiscard),
        2 => (any::<bool>(), prop::collection::vec(0u8..6, 0..3), prop::bool::weighted(0.2))
            .prop_map(|(on, cats, null_with_n)| Op::SetDebugLogging { on, cats, null_with_n }),
        2 => (prop::option::of(prop_oneof![Just(1e-6), Just(1e-4), Just(-1.0), Just(f64::NAN), Just(0.0)]),
              prop_oneof![4 => Just(0.0), 1 => Just(-5.5), 1 => Just(1000.0), 1 => Just(f64::NAN), 1 => Just(1e300)],
              prop::option::of(prop_oneof![Just(10.0), Just(-1.0), Just(1e9), Just(f64::NAN)]))
            .prop_map(|(tol, start, stop)| Op::SetupExperiment { tol, start, stop }),
        3 => Just(Op::EnterInit),
        3 => Just(Op::ExitInit),
        2 => Just(Op::Terminate),
        3 => Just(Op::Reset),
        8 => (0u8..4, vrs()).prop_map(|(ty, vrs)| Op::Get { ty, vrs }),
        8 => (vrs(), prop::collection::vec(nasty_f64(), 1..5)).prop_map(|(vrs, vals)| Op::SetReal { vrs, vals }),
        2 => (vrs(), prop::collection::vec(nasty_i32(), 1..5)).prop_map(|(vrs, vals)| Op::SetInteger { vrs, vals }),
        2 => (vrs(), prop::collection::vec(nasty_i32(), 1..5)).prop_map(|(vrs, vals)| Op::SetBoolean { vrs, vals }),
        1 => vrs().prop_map(|vrs| Op::SetString { vrs }),
        10 => (prop_oneof![8 => Just(Cp::Exact), 1 => prop_oneof![Just(1.0), Just(-0.5), Just(1e-3)].prop_map(Cp::Off),
                           1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e300)].prop_map(Cp::Value)],
               step_size(), prop::bool::weighted(0.1))
            .prop_map(|(cp, h, no_prior)| Op::DoStep { cp, h, no_prior }),
        1 => Just(Op::CancelStep),
        2 => (0u8..5, prop_oneof![0..4i32, Just(-1), Just(99)], prop::bool::weighted(0.2))
            .prop_map(|(which, kind, null)| Op::GetStatus { which, kind, null }),
        3 => (slot.clone(), prop::bool::weighted(0.1)).prop_map(|(slot, null)| Op::GetState { slot, null }),
        3 => slot.clone().prop_map(|slot| Op::SetState { slot }),
        2 => (slot.clone(), prop::bool::weighted(0.1)).prop_map(|(slot, null)| Op::FreeState { slot, null }),
        2 => (slot.clone(), prop::bool::weighted(0.15)).prop_map(|(slot, short)| Op::Serialize { slot, short }),
        3 => (slot, prop_oneof![
                3 => Just(Blob::Intact),
                2 => (1usize..200).prop_map(Blob::Truncated),
                1 => (1usize..64).prop_map(Blob::Extended),
                3 => (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Blob::Corrupted(i, x)),
                1 => Just(Blob::Empty),
                1 => Just(Blob::NullPtr),
             ]).prop_map(|(slot, blob)| Op::Deserialize { slot, blob }),
        1 => (vrs(), -1..4i32, nasty_f64()).prop_map(|(vrs, order, val)| Op::InputDerivatives { vrs, order, val }),
        1 => (vrs(), -1..4i32).prop_map(|(vrs, order)| Op::OutputDerivatives { vrs, order }),
        1 => vrs().prop_map(|vrs| Op::DirectionalDerivative { vrs }),
    ]
}

fn vars_of(ty: BaseType) -> Vec<&'static model_description::Variable> {
    VARIABLES.iter().filter(|v| v.kind.base_type() == ty).collect()
}

fn base_type(ty: u8) -> BaseType {
    match ty {
        0 => BaseType::Real,
        1 => BaseType::Integer,
        2 => BaseType::Boolean,
        _ => BaseType::String,
    }
}

/// The concrete array for a `Vrs` and base type, whether every reference is a
/// known variable of that type, and the variables.
struct VrArray {
    refs: Vec<u32>,
    null: bool,
    n: usize,
    all_known: bool,
    vars: Vec<&'static model_description::Variable>,
}

impl VrArray {
    fn ptr(&self) -> *const u32 {
        if self.null {
            std::ptr::null()
        } else {
            self.refs.as_ptr()
        }
    }
}

fn vr_array(v: &Vrs, ty: BaseType) -> VrArray {
    let pool = vars_of(ty);
    let (refs, null, n) = match v {
        Vrs::Valid(ix) if !pool.is_empty() => {
            let r: Vec<u32> = ix.iter().map(|i| pool[i % pool.len()].value_reference).collect();
            let n = r.len();
            (r, false, n)
        }
        // A type without variables (String): an index means an unknown reference.
        Vrs::Valid(ix) => (ix.iter().map(|&i| 400 + i as u32).collect(), false, ix.len()),
        Vrs::Large(i, n) if !pool.is_empty() => (vec![pool[i % pool.len()].value_reference; *n], false, *n),
        Vrs::Large(i, n) => (vec![400 + *i as u32; *n], false, *n),
        Vrs::Raw(r) => (r.clone(), false, r.len()),
        Vrs::Empty => (Vec::new(), true, 0),
        Vrs::Null(n) => (Vec::new(), true, *n),
    };
    let found: Vec<_> = refs.iter().map(|&r| model_description::find(ty, r)).collect();
    let all_known = !null && found.iter().all(|f| f.is_some());
    let vars = found.into_iter().flatten().collect();
    VrArray { refs, null, n, all_known, vars }
}

/// The FMU's set-time check of a Real (its documented policy): finite, and
/// for parameters within the declared min/max.
fn real_accepted(var: &model_description::Variable, x: f64) -> bool {
    match var.kind {
        Kind::Real { min, max, .. } => {
            x.is_finite()
                && (var.causality != Causality::Parameter
                    || (min.is_none_or(|m| x >= m) && max.is_none_or(|m| x <= m)))
        }
        _ => false,
    }
}

/// The same for an Integer parameter.
fn integer_accepted(var: &model_description::Variable, x: i32) -> bool {
    match var.kind {
        Kind::Integer { min, max, .. } => min.is_none_or(|m| x >= m) && max.is_none_or(|m| x <= m),
        _ => true,
    }
}

#[derive(Debug, Clone)]
struct Snapshot {
    st: St,
    t: f64,
    /// Params/inputs were changed from the clean defaults before it was taken.
    dirty: bool,
    /// Not a state of this FMU as predicted (accepted corrupted blob).
    tainted: bool,
    /// Taken while armed for a discard (see Op::ArmDiscard).
    armed: bool,
}

#[derive(Default)]
struct Slot {
    ptr: fmi2FMUstate,
    snap: Option<Snapshot>,
    blob: Option<(Vec<u8>, Snapshot)>,
}

struct Runner {
    inst: Instance,
    st: St,
    t: f64,
    /// A parameter or input was changed: initialisation or steps may fail legitimately.
    dirty: bool,
    /// Values read back need not be finite (NaN accepted, corrupted state restored, ...).
    insane: bool,
    /// A parameter was set (solver step, tolerances, inertia... can make a
    /// simulated second arbitrarily expensive): the case gets a small time budget.
    params_changed: bool,
    /// A DoStep promised noSetFMUStatePriorToCurrentPoint.
    promised: bool,
    /// Solver 0 at h = 1e-7 s is known to be set (Op::ArmDiscard).
    armed: bool,
    /// Debug logging is known to be on for all categories.
    logging: bool,
    /// fmi2SetupExperiment succeeded since Instantiate/Reset (the standard
    /// requires it before fmi2EnterInitializationMode).
    setup: bool,
    slots: Vec<Slot>,
    trace: Vec<String>,
}

fn check_status(s: fmi2Status, e: Expect, what: &str, trace: &[String]) -> Result<(), TestCaseError> {
    let ok = match e {
        Expect::Ok => s == OK || s == WARNING,
        Expect::Err => s == ERROR,
        Expect::Any => (OK..=ERROR).contains(&s),
    };
    if !ok {
        return Err(TestCaseError::fail(format!(
            "{what}: returned status {s}, the standard requires {e:?}\ncall sequence:\n  {}",
            trace.join("\n  ")
        )));
    }
    Ok(())
}

impl Runner {
    fn new() -> Runner {
        Runner {
            inst: Instance::new("fuzz", true),
            st: Instantiated,
            t: 0.0,
            dirty: false,
            insane: false,
            params_changed: false,
            promised: false,
            armed: false,
            logging: true,
            setup: false,
            slots: (0..3).map(|_| Slot::default()).collect(),
            trace: Vec::new(),
        }
    }

    fn c(&self) -> fmi2Component {
        self.inst.c
    }

    /// Every output if fmi2GetReal gives them (not counted as a call of the
    /// sequence). An error moves the predicted state to Error as any error.
    fn try_get_reals(&mut self, vrs: &[u32]) -> Option<Vec<f64>> {
        let mut out = vec![0.0; vrs.len()];
        let s = unsafe { fmi2GetReal(self.inst.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        if s == ERROR && self.st != Unknown {
            self.st = Error;
        }
        (s == OK).then_some(out)
    }

    /// Apply the outcome of a call: check its status, its log, and move the
    /// predicted state.
    fn outcome(&mut self, s: fmi2Status, e: Expect, illegal: bool, what: &str) -> Result<bool, TestCaseError> {
        CALLS.fetch_add(1, Ordering::Relaxed);
        BY_EXPECT[e as usize].fetch_add(1, Ordering::Relaxed);
        if illegal {
            ILLEGAL.fetch_add(1, Ordering::Relaxed);
        }
        self.trace.push(format!("{what} -> {s} (expected {e:?}, state {:?})", self.st));
        let log = self.inst.env.take();
        if let Err(err) = check_status(s, e, what, &self.trace) {
            return Err(TestCaseError::fail(format!("{err}\nFMU log of the last call: {log:?}")));
        }
        if s == ERROR && self.logging {
            let errs: Vec<_> = log.iter().filter(|m| m.status == ERROR).collect();
            prop_assert!(
                !errs.is_empty(),
                "{what} returned fmi2Error without logging an error message (log: {log:?})\n  {}",
                self.trace.join("\n  ")
            );
            prop_assert!(errs.iter().all(|m| m.instance == "fuzz"), "logger got a wrong instance name: {errs:?}");
            if illegal {
                prop_assert!(
                    errs.iter().any(|m| m.text.to_lowercase().contains("illegal call sequence")),
                    "{what} in state {:?}: error message does not say \"Illegal call sequence\": {errs:?}",
                    self.st
                );
            }
        }
        if s == ERROR && self.st != Unknown {
            self.st = Error;
        }
        Ok(s == OK || s == WARNING)
    }

    fn legal(&self, allowed: &[St]) -> (Expect, bool) {
        match self.st {
            Unknown => (Expect::Any, false),
            Error if !allowed.contains(&Error) => (Expect::Any, false),
            Error => (Expect::Any, false),
            s if allowed.contains(&s) => (Expect::Ok, false),
            _ => (Expect::Err, true),
        }
    }

    fn run(&mut self, op: &Op) -> Result<(), TestCaseError> {
        const ALL: [St; 6] = [Instantiated, InitMode, StepComplete, StepFailed, Terminated, Error];
        const GET: [St; 5] = [InitMode, StepComplete, StepFailed, Terminated, Error];
        const SET: [St; 3] = [Instantiated, InitMode, StepComplete];
        const STATUS: [St; 3] = [StepComplete, StepFailed, Terminated];
        let c = self.c();
        unsafe {
            match op {
                Op::Progress => {
                    let next = match self.st {
                        Instantiated if !self.setup => Op::SetupExperiment { tol: None, start: 0.0, stop: None },
                        Instantiated => Op::EnterInit,
                        InitMode => Op::ExitInit,
                        StepComplete if self.armed => Op::DoStep { cp: Cp::Exact, h: 10.0, no_prior: false },
                        StepComplete => Op::DoStep { cp: Cp::Exact, h: 0.05, no_prior: false },
                        // After a discard: retry with a smaller step (the superset).
                        StepFailed => Op::DoStep { cp: Cp::Exact, h: 1e-4, no_prior: false },
                        _ => Op::Reset,
                    };
                    return self.run(&next);
                }
                Op::ArmDiscard => {
                    if !matches!(self.st, Instantiated | InitMode) {
                        return Ok(());
                    }
                    let solver = 0i32;
                    let h = 1e-7f64;
                    let s1 = fmi2SetInteger(c, &vr::SOLVER, 1, &solver);
                    let ok1 = self.outcome(s1, Expect::Ok, false, "fmi2SetInteger(solver = 0)")?;
                    let s2 = fmi2SetReal(c, &vr::H, 1, &h);
                    let ok2 = self.outcome(s2, Expect::Ok, false, "fmi2SetReal(h = 1e-7)")?;
                    self.params_changed = true;
                    self.dirty = true;
                    self.armed = ok1 && ok2;
                }
                Op::SetDebugLogging { on, cats, null_with_n } => {
                    let names: Vec<CString> = cats
                        .iter()
                        .map(|&i| match model_description::LOG_CATEGORIES.get(i as usize) {
                            Some((n, _)) => CString::new(*n).unwrap(),
                            None => CString::new("noSuchCategory").unwrap(),
                        })
                        .collect();
                    let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
                    let (mut e, illegal) = self.legal(&ALL);
                    let bad_name = cats.iter().any(|&i| i as usize >= model_description::LOG_CATEGORIES.len());
                    let (p, n) = if *null_with_n { (std::ptr::null(), 2) } else { (ptrs.as_ptr(), ptrs.len()) };
                    if e == Expect::Ok && *null_with_n {
                        e = Expect::Err;
                    } else if e == Expect::Ok && bad_name {
                        e = Expect::Any;
                    }
                    let s = fmi2SetDebugLogging(c, *on as i32, n, p);
                    let ok = self.outcome(s, e, illegal, &format!("fmi2SetDebugLogging({on}, {cats:?}, null={null_with_n})"))?;
                    if ok {
                        self.logging = *on && n == 0;
                    } else if !illegal {
                        self.logging = false;
                    }
                }
                Op::SetupExperiment { tol, start, stop } => {
                    let (mut e, illegal) = self.legal(&[Instantiated]);
                    let weird = tol.map_or(false, |t| !(t > 0.0))
                        || !start.is_finite()
                        || start.abs() > 1e12
                        || stop.map_or(false, |s| !(s > *start));
                    if e == Expect::Ok && weird {
                        e = Expect::Any;
                    }
                    let s = fmi2SetupExperiment(
                        c,
                        tol.is_some() as i32,
                        tol.unwrap_or(0.0),
                        *start,
                        stop.is_some() as i32,
                        stop.unwrap_or(0.0),
                    );
                    let ok = self.outcome(s, e, illegal, &format!("fmi2SetupExperiment({tol:?}, {start}, {stop:?})"))?;
                    if ok && self.st == Instantiated {
                        self.setup = true;
                        if weird {
                            self.st = Unknown;
                        } else {
                            self.t = *start;
                        }
                    }
                }
                Op::EnterInit => {
                    let (mut e, illegal) = self.legal(&[Instantiated]);
                    if e == Expect::Ok && !self.setup {
                        // The importer broke the rule; what the FMU does is its choice.
                        e = Expect::Any;
                    }
                    let s = fmi2EnterInitializationMode(c);
                    if self.outcome(s, e, illegal, "fmi2EnterInitializationMode")? && self.st == Instantiated {
                        self.st = InitMode;
                    }
                }
                Op::ExitInit => {
                    let (mut e, illegal) = self.legal(&[InitMode]);
                    if e == Expect::Ok && self.dirty {
                        e = Expect::Any;
                    }
                    let s = fmi2ExitInitializationMode(c);
                    if self.outcome(s, e, illegal, "fmi2ExitInitializationMode")? && self.st == InitMode {
                        self.st = StepComplete;
                    }
                }
                Op::Terminate => {
                    let (e, illegal) = self.legal(&[StepComplete, StepFailed]);
                    let s = fmi2Terminate(c);
                    if self.outcome(s, e, illegal, "fmi2Terminate")? && matches!(self.st, StepComplete | StepFailed) {
                        self.st = Terminated;
                    }
                }
                Op::Reset => {
                    let (e, illegal) = self.legal(&ALL);
                    // Reset is the way out of Error and of anything unforeseen.
                    let e = if matches!(self.st, Error | Unknown) { Expect::Ok } else { e };
                    let s = fmi2Reset(c);
                    if self.outcome(s, e, illegal, "fmi2Reset")? {
                        self.st = Instantiated;
                        self.t = 0.0;
                        self.dirty = false;
                        self.insane = false;
                        self.promised = false;
                        self.setup = false;
                        self.params_changed = false;
                        self.armed = false;
                        // Whether Reset keeps the debug-logging setting is not specified.
                        self.logging = false;
                    }
                }
                Op::Get { ty, vrs } => {
                    let ty = base_type(*ty);
                    let a = vr_array(vrs, ty);
                    let (mut e, mut illegal) = self.legal(&GET);
                    if self.st == Instantiated {
                        // Not in the standard's table, but a documented
                        // superset of this FMU (start values readable before
                        // initialisation): either answer is conformant.
                        (e, illegal) = (Expect::Any, false);
                        if a.n > 0 && !a.all_known {
                            e = Expect::Err;
                        }
                    }
                    if e == Expect::Ok && a.n > 0 && !a.all_known {
                        e = Expect::Err;
                    }
                    let n = a.n;
                    let what = format!("fmi2Get{ty:?}({:?}, n={n})", &a.refs[..a.refs.len().min(4)]);
                    let (s, reals) = match ty {
                        BaseType::Real => {
                            let mut v = vec![0.0f64; n];
                            let p = if a.null { std::ptr::null_mut() } else { v.as_mut_ptr() };
                            (fmi2GetReal(c, a.ptr(), n, p), v)
                        }
                        BaseType::Integer => {
                            let mut v = vec![0i32; n];
                            let p = if a.null { std::ptr::null_mut() } else { v.as_mut_ptr() };
                            (fmi2GetInteger(c, a.ptr(), n, p), vec![])
                        }
                        BaseType::Boolean => {
                            let mut v = vec![0i32; n];
                            let p = if a.null { std::ptr::null_mut() } else { v.as_mut_ptr() };
                            let s = fmi2GetBoolean(c, a.ptr(), n, p);
                            if s == OK && !a.null {
                                prop_assert!(v.iter().all(|&b| b == 0 || b == 1), "{what}: boolean not 0/1: {v:?}");
                            }
                            (s, vec![])
                        }
                        BaseType::String => {
                            let mut v: Vec<*const c_char> = vec![std::ptr::null(); n];
                            let p = if a.null { std::ptr::null_mut() } else { v.as_mut_ptr() };
                            let s = fmi2GetString(c, a.ptr(), n, p);
                            if s == OK && !a.null {
                                prop_assert!(v.iter().all(|p| !p.is_null()), "{what}: NULL string returned");
                            }
                            (s, vec![])
                        }
                    };
                    let ok = self.outcome(s, e, illegal, &what)?;
                    // No non-finite value with fmi2OK, in any state (FMU policy).
                    if ok && !a.null {
                        prop_assert!(reals.iter().all(|x| x.is_finite()), "{what}: non-finite value {reals:?} with {s}");
                    }
                }
                Op::SetReal { vrs, vals } => {
                    let a = vr_array(vrs, BaseType::Real);
                    let v: Vec<f64> = (0..a.n).map(|i| vals[i % vals.len()]).collect();
                    let (e, illegal) = self.set_expect(&a);
                    // A value the declaration refuses makes the whole call an
                    // error, once the call is otherwise legal (FMU policy).
                    let e = if e != Expect::Err && !illegal && !a.vars.iter().zip(&v).all(|(var, &x)| real_accepted(var, x)) {
                        Expect::Err
                    } else {
                        e
                    };
                    let p = if a.null { std::ptr::null() } else { v.as_ptr() };
                    let s = fmi2SetReal(c, a.ptr(), a.n, p);
                    let what = format!("fmi2SetReal({:?}, {:?})", &a.refs[..a.refs.len().min(4)], &v[..v.len().min(4)]);
                    if a.vars.iter().any(|v| v.causality == Causality::Parameter) {
                        self.params_changed = true;
                    }
                    let ok = self.outcome(s, e, illegal, &what)?;
                    if ok && a.vars.iter().any(|v| v.causality == Causality::Parameter) {
                        self.armed = false;
                    }
                    if ok && a.n > 0 {
                        self.dirty = true;
                        if v.iter().any(|x| !x.is_finite() || x.abs() > 1e6) {
                            self.insane = true;
                        }
                    }
                }
                Op::SetInteger { vrs, vals } | Op::SetBoolean { vrs, vals } => {
                    let ty = if matches!(op, Op::SetInteger { .. }) { BaseType::Integer } else { BaseType::Boolean };
                    let a = vr_array(vrs, ty);
                    let v: Vec<i32> = (0..a.n).map(|i| vals[i % vals.len()]).collect();
                    let (e, illegal) = self.set_expect(&a);
                    // Integer parameters outside min/max: an error (FMU policy);
                    // booleans other than 0/1: the FMU's choice.
                    let e = if ty == BaseType::Integer
                        && e != Expect::Err
                        && !illegal
                        && !a.vars.iter().zip(&v).all(|(var, &x)| integer_accepted(var, x))
                    {
                        Expect::Err
                    } else if e == Expect::Ok && v.iter().any(|&x| x != 0 && x != 1) {
                        Expect::Any
                    } else {
                        e
                    };
                    let p = if a.null { std::ptr::null() } else { v.as_ptr() };
                    let s = if ty == BaseType::Integer {
                        fmi2SetInteger(c, a.ptr(), a.n, p)
                    } else {
                        fmi2SetBoolean(c, a.ptr(), a.n, p)
                    };
                    let what = format!("fmi2Set{ty:?}({:?}, {:?})", &a.refs[..a.refs.len().min(4)], &v[..v.len().min(4)]);
                    if a.vars.iter().any(|v| v.causality == Causality::Parameter) {
                        self.params_changed = true;
                    }
                    let ok = self.outcome(s, e, illegal, &what)?;
                    if ok && a.vars.iter().any(|v| v.causality == Causality::Parameter) {
                        self.armed = false;
                    }
                    if ok && a.n > 0 {
                        self.dirty = true;
                    }
                }
                Op::SetString { vrs } => {
                    let a = vr_array(vrs, BaseType::String);
                    let strs: Vec<*const c_char> = (0..a.n).map(|_| c"x".as_ptr()).collect();
                    let (e, illegal) = self.set_expect(&a);
                    let p = if a.null { std::ptr::null() } else { strs.as_ptr() };
                    let s = fmi2SetString(c, a.ptr(), a.n, p);
                    self.outcome(s, e, illegal, &format!("fmi2SetString({:?})", &a.refs[..a.refs.len().min(4)]))?;
                }
                Op::DoStep { cp, h, no_prior } => {
                    // StepFailed: the documented superset (retry after a discard).
                    let (mut e, illegal) = self.legal(&[StepComplete, StepFailed]);
                    let t = match cp {
                        Cp::Exact => self.t,
                        Cp::Off(d) => self.t + d,
                        Cp::Value(v) => *v,
                    };
                    if e == Expect::Ok {
                        let cp_ok = t == self.t;
                        if !cp_ok || h.is_nan() || h.is_infinite() || *h < 0.0 {
                            e = Expect::Err;
                        } else if *h == 0.0 || *h < 1e-300 || self.t + h == self.t || self.dirty || self.insane {
                            e = Expect::Any;
                        }
                    }
                    // Bound the simulated time of a case (CI budget); an armed
                    // 10-s step is discarded at once (more than 5e7 steps).
                    let budget = if self.params_changed { 0.05 } else { 30.0 };
                    let instant_discard = self.armed && *h >= 10.0 && h.is_finite();
                    if *h >= 10.0 && !instant_discard {
                        return Ok(());
                    }
                    if e != Expect::Err && h.is_finite() && *h > 0.0 && self.t + h > budget && !instant_discard {
                        return Ok(());
                    }
                    let was = self.st;
                    let stepping = matches!(was, StepComplete | StepFailed);
                    let outs = output_vrs();
                    let before = if stepping { self.try_get_reals(&outs) } else { None };
                    if stepping && before.is_none() {
                        // Outputs not readable (an error now): no step to check.
                        self.inst.env.take();
                        return Ok(());
                    }
                    let s = fmi2DoStep(c, t, *h, *no_prior as i32);
                    let what = format!("fmi2DoStep({t}, {h}, {no_prior})");
                    if s == DISCARD && stepping && e != Expect::Err {
                        CALLS.fetch_add(1, Ordering::Relaxed);
                        DISCARDS.fetch_add(1, Ordering::Relaxed);
                        self.trace.push(format!("{what} -> Discard"));
                        let log = self.inst.env.take();
                        if self.logging {
                            prop_assert!(
                                log.iter().any(|m| m.status == DISCARD && m.category == "logStatusWarning"),
                                "{what} returned fmi2Discard without a warning: {log:?}"
                            );
                        }
                        self.st = StepFailed;
                        // The instance stays where it was (FMU policy).
                        let after = self.try_get_reals(&outs);
                        if let (Some(b), Some(a)) = (&before, &after) {
                            let same = b.iter().zip(a).all(|(x, y)| x.to_bits() == y.to_bits());
                            prop_assert!(same, "{what}: outputs changed by a discarded step: {b:?} -> {a:?}");
                        }
                        let mut lst = f64::NAN;
                        prop_assert_eq!(fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, &mut lst), OK);
                        prop_assert_eq!(lst, self.t, "fmi2LastSuccessfulTime after a discard");
                        self.inst.env.take();
                        return Ok(());
                    }
                    if self.outcome(s, e, illegal, &what)? && stepping {
                        self.st = StepComplete;
                        self.t += h;
                        self.promised |= *no_prior;
                        STEPS_DONE.fetch_add(1, Ordering::Relaxed);
                    }
                }
                Op::CancelStep => {
                    // Only legal in StepInProgress, which a synchronous FMU never enters.
                    let (e, illegal) = self.legal(&[]);
                    let s = fmi2CancelStep(c);
                    self.outcome(s, e, illegal, "fmi2CancelStep")?;
                }
                Op::GetStatus { which, kind, null } => {
                    let (mut e, illegal) = self.legal(&STATUS);
                    if e == Expect::Ok {
                        // fmi2Discard ("cannot return the status") or fmi2Error
                        // for kinds that do not apply are the FMU's choice.
                        e = if *null { Expect::Err } else { Expect::Any };
                    }
                    let mut st_v = 0i32;
                    let mut real_v = 0.0f64;
                    let mut int_v = 0i32;
                    let mut str_v: *const c_char = std::ptr::null();
                    let s = match (which, null) {
                        (0, false) => fmi2GetStatus(c, *kind, &mut st_v),
                        (1, false) => fmi2GetRealStatus(c, *kind, &mut real_v),
                        (2, false) => fmi2GetIntegerStatus(c, *kind, &mut int_v),
                        (3, false) => fmi2GetBooleanStatus(c, *kind, &mut int_v),
                        (_, false) => fmi2GetStringStatus(c, *kind, &mut str_v),
                        (0, true) => fmi2GetStatus(c, *kind, std::ptr::null_mut()),
                        (1, true) => fmi2GetRealStatus(c, *kind, std::ptr::null_mut()),
                        (2, true) => fmi2GetIntegerStatus(c, *kind, std::ptr::null_mut()),
                        (3, true) => fmi2GetBooleanStatus(c, *kind, std::ptr::null_mut()),
                        (_, true) => fmi2GetStringStatus(c, *kind, std::ptr::null_mut()),
                    };
                    // Discard is allowed here; it does not change the state.
                    let s2 = if s == DISCARD { OK } else { s };
                    let was = self.st;
                    let what = format!("fmi2Get{}Status({kind}, null={null}) -> {s}", ["", "Real", "Integer", "Boolean", "String"][(*which).min(4) as usize]);
                    if self.outcome(s2, e, illegal, &what)?
                        && s == OK
                        && *which == 1
                        && *kind == LAST_SUCCESSFUL_TIME
                        && matches!(was, StepComplete | StepFailed)
                    {
                        prop_assert_eq!(real_v, self.t, "fmi2LastSuccessfulTime");
                    }
                }
                Op::GetState { slot, null } => {
                    let (mut e, illegal) = self.legal(&ALL);
                    if e == Expect::Ok && *null {
                        e = Expect::Err;
                    }
                    let sl = &mut self.slots[*slot];
                    let p: *mut fmi2FMUstate = if *null { std::ptr::null_mut() } else { &mut sl.ptr };
                    let s = fmi2GetFMUstate(c, p);
                    let snap = Snapshot { st: self.st, t: self.t, dirty: self.dirty, tainted: self.insane, armed: self.armed };
                    let ok = self.outcome(s, e, illegal, &format!("fmi2GetFMUstate(slot {slot}, null={null})"))?;
                    let sl = &mut self.slots[*slot];
                    if ok && !*null {
                        prop_assert!(!sl.ptr.is_null(), "fmi2GetFMUstate returned OK and a NULL state");
                        sl.snap = Some(snap);
                    } else if !sl.ptr.is_null() {
                        // An existing state that failed to update: unknown content.
                        if let Some(sn) = sl.snap.as_mut() {
                            sn.tainted = true;
                        }
                    }
                }
                Op::SetState { slot } => {
                    let (mut e, illegal) = self.legal(&ALL);
                    let sl = &self.slots[*slot];
                    let ptr = sl.ptr;
                    let snap = sl.snap.clone();
                    if e == Expect::Ok {
                        e = match &snap {
                            None => Expect::Err,
                            Some(sn) if sn.tainted || self.promised => Expect::Any,
                            Some(_) => Expect::Ok,
                        };
                    }
                    let s = fmi2SetFMUstate(c, ptr);
                    let was = self.st;
                    if self.outcome(s, e, illegal, &format!("fmi2SetFMUstate(slot {slot}, null={})", ptr.is_null()))? {
                        match snap {
                            Some(sn) if !sn.tainted && sn.st == was && was != Unknown => {
                                self.t = sn.t;
                                self.dirty = sn.dirty;
                                self.params_changed |= sn.dirty;
                                self.armed = sn.armed;
                            }
                            Some(sn) => {
                                self.st = Unknown;
                                self.insane |= sn.tainted;
                                self.params_changed |= sn.dirty;
                                self.armed = false;
                            }
                            None => {
                                self.st = Unknown;
                                self.armed = false;
                            }
                        }
                    }
                }
                Op::FreeState { slot, null } => {
                    let (e, illegal) = self.legal(&ALL);
                    // A NULL FMUstate is ignored (fmi2OK); a NULL pointer to it is the FMU's call.
                    let e = if *null && e == Expect::Ok { Expect::Any } else { e };
                    let sl = &mut self.slots[*slot];
                    let p: *mut fmi2FMUstate = if *null { std::ptr::null_mut() } else { &mut sl.ptr };
                    let s = fmi2FreeFMUstate(c, p);
                    let ok = self.outcome(s, e, illegal, &format!("fmi2FreeFMUstate(slot {slot}, null={null})"))?;
                    let sl = &mut self.slots[*slot];
                    if ok && !*null {
                        prop_assert!(sl.ptr.is_null(), "fmi2FreeFMUstate returned OK without setting *FMUstate = NULL");
                        sl.snap = None;
                    }
                    if sl.ptr.is_null() {
                        sl.snap = None;
                    }
                }
                Op::Serialize { slot, short } => {
                    let (mut e, illegal) = self.legal(&ALL);
                    let ptr = self.slots[*slot].ptr;
                    if e == Expect::Ok && ptr.is_null() {
                        e = Expect::Err;
                    }
                    let mut size = 0usize;
                    let s = fmi2SerializedFMUstateSize(c, ptr, &mut size);
                    if !self.outcome(s, e, illegal, &format!("fmi2SerializedFMUstateSize(slot {slot})"))? {
                        return Ok(());
                    }
                    if ptr.is_null() {
                        return Ok(());
                    }
                    prop_assert!(size > 0 && size < 1 << 20, "serialized size {size}");
                    let mut buf = vec![0 as c_char; size];
                    let (e, illegal) = self.legal(&ALL);
                    let e = if *short && e == Expect::Ok { Expect::Err } else { e };
                    let n = if *short { size - 1 } else { size };
                    let s = fmi2SerializeFMUstate(c, ptr, buf.as_mut_ptr(), n);
                    if self.outcome(s, e, illegal, &format!("fmi2SerializeFMUstate(slot {slot}, size {n} of {size})"))? && !*short {
                        if let Some(sn) = self.slots[*slot].snap.clone() {
                            let bytes = buf.iter().map(|&b| b as u8).collect();
                            self.slots[*slot].blob = Some((bytes, sn));
                        }
                    }
                }
                Op::Deserialize { slot, blob } => {
                    let (mut e, illegal) = self.legal(&ALL);
                    let Some((bytes, snap)) = self.slots[*slot].blob.clone() else {
                        // Nothing serialized yet: garbage of a plausible size.
                        let junk = vec![0x5au8; 96];
                        let mut out: fmi2FMUstate = std::ptr::null_mut();
                        let e = if e == Expect::Ok { Expect::Any } else { e };
                        let s = fmi2DeSerializeFMUstate(c, junk.as_ptr() as *const c_char, junk.len(), &mut out);
                        self.outcome(s, e, illegal, "fmi2DeSerializeFMUstate(junk)")?;
                        if !out.is_null() {
                            self.replace_slot(*slot, out, Snapshot { st: Unknown, t: 0.0, dirty: true, tainted: true, armed: false });
                        }
                        return Ok(());
                    };
                    let mut data = bytes.clone();
                    let mut null = false;
                    let mut tainted = snap.tainted;
                    match blob {
                        Blob::Intact => {}
                        Blob::Truncated(k) => {
                            data.truncate(bytes.len().saturating_sub(*k));
                            if e == Expect::Ok {
                                e = Expect::Err;
                            }
                        }
                        // Bytes added or one byte changed: refused (the envelope's
                        // length and checksum; FMU policy).
                        Blob::Extended(k) => {
                            data.extend(std::iter::repeat(0xa5).take(*k));
                            tainted = true;
                            if e == Expect::Ok {
                                e = Expect::Err;
                            }
                        }
                        Blob::Corrupted(i, x) => {
                            let i = i % data.len();
                            data[i] ^= x;
                            tainted = true;
                            if e == Expect::Ok {
                                e = Expect::Err;
                            }
                        }
                        Blob::Empty => {
                            data.clear();
                            if e == Expect::Ok {
                                e = Expect::Err;
                            }
                        }
                        Blob::NullPtr => {
                            null = true;
                            if e == Expect::Ok {
                                e = Expect::Err;
                            }
                        }
                    }
                    let mut out: fmi2FMUstate = std::ptr::null_mut();
                    let p = if null { std::ptr::null() } else { data.as_ptr() as *const c_char };
                    let n = if null { bytes.len() } else { data.len() };
                    let s = fmi2DeSerializeFMUstate(c, p, n, &mut out);
                    let ok = self.outcome(s, e, illegal, &format!("fmi2DeSerializeFMUstate(slot {slot}, {blob:?}, {} bytes)", n))?;
                    if ok {
                        prop_assert!(!out.is_null(), "fmi2DeSerializeFMUstate returned OK and a NULL state");
                    }
                    if !out.is_null() {
                        self.replace_slot(*slot, out, Snapshot { tainted, ..snap });
                    }
                }
                Op::InputDerivatives { vrs, order, val } => {
                    let a = vr_array(vrs, BaseType::Real);
                    let (mut e, illegal) = self.legal(&SET);
                    let inputs_only = a.vars.iter().all(|v| v.causality == Causality::Input);
                    if e == Expect::Ok {
                        e = if (a.n > 0 && !a.all_known) || !inputs_only { Expect::Err } else { Expect::Any };
                    }
                    let orders = vec![*order; a.n];
                    let vals = vec![*val; a.n];
                    let (po, pv) = if a.null { (std::ptr::null(), std::ptr::null()) } else { (orders.as_ptr(), vals.as_ptr()) };
                    let s = fmi2SetRealInputDerivatives(c, a.ptr(), a.n, po, pv);
                    let what = format!("fmi2SetRealInputDerivatives({:?}, order {order}, {val})", &a.refs[..a.refs.len().min(4)]);
                    if self.outcome(s, e, illegal, &what)? && a.n > 0 {
                        self.dirty = true;
                        self.insane |= !val.is_finite();
                    }
                }
                Op::OutputDerivatives { vrs, order } => {
                    let a = vr_array(vrs, BaseType::Real);
                    let (mut e, illegal) = self.legal(&[StepComplete, StepFailed, Terminated, Error]);
                    if e == Expect::Ok {
                        e = if a.n > 0 && !a.all_known { Expect::Err } else { Expect::Any };
                    }
                    let orders = vec![*order; a.n];
                    let mut vals = vec![0.0; a.n];
                    let (po, pv) = if a.null { (std::ptr::null(), std::ptr::null_mut()) } else { (orders.as_ptr(), vals.as_mut_ptr()) };
                    let s = fmi2GetRealOutputDerivatives(c, a.ptr(), a.n, po, pv);
                    self.outcome(s, e, illegal, &format!("fmi2GetRealOutputDerivatives({:?}, order {order})", &a.refs[..a.refs.len().min(4)]))?;
                }
                Op::DirectionalDerivative { vrs } => {
                    let a = vr_array(vrs, BaseType::Real);
                    let (mut e, illegal) = self.legal(&GET);
                    if e == Expect::Ok {
                        e = if a.n > 0 && !a.all_known { Expect::Err } else { Expect::Any };
                    }
                    let known = [vr::OMEGA_L];
                    let dk = [1.0];
                    let mut du = vec![0.0; a.n];
                    let pu = if a.null { std::ptr::null_mut() } else { du.as_mut_ptr() };
                    let s = fmi2GetDirectionalDerivative(c, a.ptr(), a.n, known.as_ptr(), 1, dk.as_ptr(), pu);
                    self.outcome(s, e, illegal, &format!("fmi2GetDirectionalDerivative({:?})", &a.refs[..a.refs.len().min(4)]))?;
                }
            }
        }
        Ok(())
    }

    /// Expected status of a Set call in the current state: which variables the
    /// standard lets an importer set where (FMI 2.0 table 4.2.4, notes 1-3).
    fn set_expect(&self, a: &VrArray) -> (Expect, bool) {
        let (e, illegal) = self.legal(&[Instantiated, InitMode, StepComplete]);
        if e != Expect::Ok {
            return (e, illegal);
        }
        if a.n == 0 {
            return (Expect::Ok, false);
        }
        if a.null || !a.all_known {
            return (Expect::Err, false);
        }
        let mut e = Expect::Ok;
        for v in &a.vars {
            let this = match (v.causality, self.st) {
                (Causality::Output | Causality::Local | Causality::CalculatedParameter, _) => Expect::Err,
                // Inputs have no `initial` attribute: setting them before
                // initialisation is allowed by most importers' reading, not all.
                (Causality::Input, Instantiated) => Expect::Any,
                (Causality::Input, _) => Expect::Ok,
                (Causality::Parameter, Instantiated | InitMode) => Expect::Ok,
                // Fixed parameters cannot change after initialisation.
                (Causality::Parameter, _) => {
                    if v.variability == model_description::Variability::Tunable {
                        Expect::Ok
                    } else {
                        Expect::Err
                    }
                }
            };
            e = match (e, this) {
                (_, Expect::Err) | (Expect::Err, _) => Expect::Err,
                (Expect::Any, _) | (_, Expect::Any) => Expect::Any,
                _ => Expect::Ok,
            };
        }
        (e, false)
    }

    fn replace_slot(&mut self, slot: usize, ptr: fmi2FMUstate, snap: Snapshot) {
        let sl = &mut self.slots[slot];
        if !sl.ptr.is_null() {
            let s = unsafe { fmi2FreeFMUstate(self.inst.c, &mut sl.ptr) };
            if s != OK {
                // Leak rather than double-free; valgrind would show it.
                sl.ptr = std::ptr::null_mut();
            }
        }
        sl.ptr = ptr;
        sl.snap = Some(snap);
    }

    /// Reset, clean run, compare with a fresh instance's clean run, free.
    fn finish(mut self) -> Result<(), TestCaseError> {
        let s = unsafe { fmi2Reset(self.c()) };
        self.trace.push(format!("fmi2Reset -> {s}"));
        check_status(s, Expect::Ok, "final fmi2Reset", &self.trace)?;
        self.inst.env.take();
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| clean_run(&mut self.inst)));
        let run = match run {
            Ok(r) => r,
            Err(e) => {
                let msg = e.downcast_ref::<String>().cloned().unwrap_or_default();
                return Err(TestCaseError::fail(format!("clean run after Reset failed: {msg}\n  {}", self.trace.join("\n  "))));
            }
        };
        prop_assert!(
            run == *reference(),
            "clean run after Reset differs from a fresh instance's clean run\n  {}",
            self.trace.join("\n  ")
        );
        for i in 0..self.slots.len() {
            if !self.slots[i].ptr.is_null() {
                let s = unsafe { fmi2FreeFMUstate(self.inst.c, &mut self.slots[i].ptr) };
                prop_assert_eq!(s, OK, "fmi2FreeFMUstate at the end");
            }
        }
        Ok(())
    }
}

fn reference() -> &'static Vec<u64> {
    static R: OnceLock<Vec<u64>> = OnceLock::new();
    R.get_or_init(|| clean_run(&mut Instance::new("reference", false)))
}

fn cases(default: u32) -> u32 {
    std::env::var("TV_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// A test runner: a fixed seed by default, so `make test` is reproducible;
/// `TV_FUZZ_RANDOM=1` draws a fresh seed every run (the long target).
fn runner(config: Config) -> TestRunner {
    if std::env::var_os("TV_FUZZ_RANDOM").is_some() {
        TestRunner::new(config)
    } else {
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
    }
}

fn config(cases: u32) -> Config {
    Config { cases, failure_persistence: None, max_shrink_iters: 2000, ..Config::default() }
}

#[test]
fn random_call_sequences_follow_the_standard() {
    let n = cases(1000);
    let mut runner = runner(config(n));
    let result = runner.run(&prop::collection::vec(op(), 1..80), |ops| {
        CASES.fetch_add(1, Ordering::Relaxed);
        let t0 = std::time::Instant::now();
        let mut r = Runner::new();
        for op in &ops {
            r.run(op)?;
        }
        let trace = if std::env::var_os("TV_FUZZ_SLOW").is_some() { r.trace.clone() } else { vec![] };
        let res = r.finish();
        if !trace.is_empty() && t0.elapsed().as_secs_f64() > 0.5 {
            eprintln!("slow case ({:.1} s):\n  {}", t0.elapsed().as_secs_f64(), trace.join("\n  "));
        }
        res
    });
    let l = |a: &AtomicUsize| a.load(Ordering::Relaxed);
    println!(
        "conformance_fuzz: {} cases (incl. shrinking), {} FMI calls: {} required OK, {} required Error ({} illegal call sequences), {} left to the FMU; {} successful DoSteps, {} discarded",
        l(&CASES),
        l(&CALLS),
        l(&BY_EXPECT[0]),
        l(&BY_EXPECT[1]),
        l(&ILLEGAL),
        l(&BY_EXPECT[2]),
        l(&STEPS_DONE),
        l(&DISCARDS)
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Instantiate with nasty arguments: must return NULL for what the standard
/// forbids (wrong GUID, Model Exchange from a Co-Simulation-only FMU, no
/// callbacks, no instance name) and a working instance otherwise.
#[test]
fn instantiate_with_nasty_arguments() {
    let mut runner = runner(config(cases(64)));
    let strat = (
        0u8..4,                                          // name: ok, null, empty, long
        prop_oneof![Just(1), Just(0), Just(2), Just(-1)], // fmuType
        0u8..4,                                          // guid: ok, null, wrong, truncated
        0u8..3,                                          // resources: uri, null, garbage
        0u8..4,                                          // callbacks: ok, null struct, null logger, null allocator
        prop_oneof![Just(0), Just(1), Just(2), Just(-1)],
    );
    let result = runner.run(&strat, |(name, kind, guid_k, res, cb, flag)| {
        let env = Box::new(Env::default());
        let mut cbs = Box::new(callbacks(&env));
        let long = CString::new("n".repeat(10_000)).unwrap();
        let name_p = match name {
            0 => c"nasty".as_ptr(),
            1 => std::ptr::null(),
            2 => c"".as_ptr(),
            _ => long.as_ptr(),
        };
        let good = guid();
        let trunc = CString::new(&tracked_vehicle::GUID[..tracked_vehicle::GUID.len() / 2]).unwrap();
        let guid_p = match guid_k {
            0 => good.as_ptr(),
            1 => std::ptr::null(),
            2 => c"{00000000-0000-0000-0000-000000000000}".as_ptr(),
            _ => trunc.as_ptr(),
        };
        let res_p = match res {
            0 => c"file:///tmp/resources".as_ptr(),
            1 => std::ptr::null(),
            _ => c"\x01\x02 not a uri".as_ptr(),
        };
        match cb {
            2 => cbs.logger = std::ptr::null(),
            3 => {
                cbs.allocate_memory = std::ptr::null();
                cbs.free_memory = std::ptr::null();
            }
            _ => {}
        }
        let cb_p: *const Callbacks = if cb == 1 { std::ptr::null() } else { &*cbs };
        let c = unsafe { fmi2Instantiate(name_p, kind, guid_p, res_p, cb_p, flag, flag) };
        CALLS.fetch_add(1, Ordering::Relaxed);
        // Both interface types are implemented: any other fmuType fails.
        let must_fail = !(kind == CO_SIMULATION || kind == MODEL_EXCHANGE) || guid_k != 0 || cb == 1 || name == 1;
        if must_fail {
            prop_assert!(c.is_null(), "fmi2Instantiate(name {name}, type {kind}, guid {guid_k}, cb {cb}) must return NULL");
            return Ok(());
        }
        if c.is_null() {
            // Allowed only for what the standard leaves open (empty name, odd
            // resource URI, missing logger or allocator).
            // canNotUseMemoryManagementFunctions = true: NULL allocators must be accepted.
            prop_assert!(name == 2 || res != 0 || cb == 2, "valid fmi2Instantiate returned NULL: {:?}", env.take());
            return Ok(());
        }
        let mut inst = Instance { c, env, callbacks: cbs, name: CString::new("nasty").unwrap() };
        if kind == MODEL_EXCHANGE {
            // A Model Exchange instance: it initializes and integrates (its
            // run is the Model Exchange fuzzer's business).
            inst.setup_and_init(0.0);
            let mut dx = [0.0; 6];
            prop_assert_eq!(unsafe { fmi2GetDerivatives(inst.c, dx.as_mut_ptr(), 6) }, OK);
            return Ok(());
        }
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| clean_run(&mut inst)));
        prop_assert!(run.is_ok(), "instance from fmi2Instantiate(name {name}, res {res}, cb {cb}, flag {flag}) cannot run");
        prop_assert!(run.unwrap() == *reference(), "instance from nasty-but-valid arguments gives a different run");
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Get/Set/serialize round trips: restoring a state and stepping again gives
/// bitwise the same trajectory; a serialized state moved into another
/// instance continues identically.
#[test]
fn fmu_state_round_trips_are_exact() {
    let mut runner = runner(config(cases(24)));
    let strat = (
        prop::collection::vec((-20.0f64..20.0, -20.0f64..20.0), 1..8),
        prop_oneof![Just(0.01), Just(0.05), Just(0.1), 0.001f64..0.2],
        1usize..5,
    );
    let result = runner.run(&strat, |(inputs, h, split)| {
        let outs = output_vrs();
        let run = |inst: &mut Instance, t0: f64, from: usize| -> Vec<u64> {
            let mut t = t0;
            let mut bits = vec![];
            for &(l, r) in &inputs[from.min(inputs.len())..] {
                assert_eq!(inst.set_real(vr::OMEGA_L, l), OK);
                assert_eq!(inst.set_real(vr::OMEGA_R, r), OK);
                for _ in 0..4 {
                    assert_eq!(inst.do_step(t, h), OK, "{:?}", inst.env.take());
                    t += h;
                    bits.extend(inst.get_reals(&outs).iter().map(|x| x.to_bits()));
                }
            }
            bits
        };
        let mut a = Instance::new("a", false);
        a.setup_and_init(0.0);
        let split = split.min(inputs.len());
        // advance to the split point
        let mut t = 0.0;
        for &(l, r) in &inputs[..split] {
            a.set_real(vr::OMEGA_L, l);
            a.set_real(vr::OMEGA_R, r);
            for _ in 0..4 {
                prop_assert_eq!(a.do_step(t, h), OK);
                t += h;
            }
        }
        let mut st: fmi2FMUstate = std::ptr::null_mut();
        unsafe { prop_assert_eq!(fmi2GetFMUstate(a.c, &mut st), OK) };
        let first = run(&mut a, t, split);
        unsafe { prop_assert_eq!(fmi2SetFMUstate(a.c, st), OK) };
        let again = run(&mut a, t, split);
        prop_assert!(first == again, "trajectory after fmi2SetFMUstate differs");
        // serialize, deserialize in another instance
        let mut size = 0;
        unsafe { prop_assert_eq!(fmi2SerializedFMUstateSize(a.c, st, &mut size), OK) };
        let mut buf = vec![0 as c_char; size];
        unsafe { prop_assert_eq!(fmi2SerializeFMUstate(a.c, st, buf.as_mut_ptr(), size), OK) };
        let mut b = Instance::new("b", false);
        b.setup_and_init(0.0);
        let mut st_b: fmi2FMUstate = std::ptr::null_mut();
        unsafe {
            prop_assert_eq!(fmi2DeSerializeFMUstate(b.c, buf.as_ptr(), size, &mut st_b), OK);
            prop_assert_eq!(fmi2SetFMUstate(b.c, st_b), OK);
        }
        let moved = run(&mut b, t, split);
        prop_assert!(first == moved, "trajectory after a serialize/deserialize into another instance differs");
        unsafe {
            prop_assert_eq!(fmi2FreeFMUstate(a.c, &mut st), OK);
            prop_assert_eq!(fmi2FreeFMUstate(b.c, &mut st_b), OK);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Enormous steps, and steps that round away (t + h == t), must return in
/// bounded time: OK, Discard or Error, never a hang; Reset then works. (A
/// step of 1e6 s is not in the list: at the solver's largest step of 1 ms it
/// is a legitimate, if long, computation.)
#[test]
fn enormous_and_vanishing_steps_return() {
    let cases: &[(f64, f64)] = &[(0.0, 1e12), (0.0, 1e300), (0.0, f64::MAX), (1e17, 1.0), (1e300, 1e-3)];
    let (tx, rx) = std::sync::mpsc::channel();
    for &(start, h) in cases {
        let tx = tx.clone();
        std::thread::spawn(move || {
            let mut inst = Instance::new("huge", false);
            inst.setup_and_init(start);
            inst.set_real(vr::OMEGA_L, 4.0);
            inst.set_real(vr::OMEGA_R, 2.0);
            let s = inst.do_step(start, h);
            let finite = inst.get_reals(&output_vrs()).iter().all(|x| x.is_finite());
            let reset = unsafe { fmi2Reset(inst.c) };
            let after = clean_run(&mut inst);
            tx.send((start, h, s, finite, reset, after == *reference())).unwrap();
        });
    }
    drop(tx);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let mut problems = Vec::new();
    let mut done = Vec::new();
    while done.len() < cases.len() {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok((start, h, s, finite, reset, same)) => {
                done.push((start, h));
                if !matches!(s, OK | WARNING | DISCARD | ERROR) {
                    problems.push(format!("DoStep({start}, {h}) -> status {s}"));
                }
                if s == OK && !finite {
                    problems.push(format!("DoStep({start}, {h}) returned OK with non-finite outputs"));
                }
                if reset != OK || !same {
                    problems.push(format!("Reset after DoStep({start}, {h}): status {reset}, clean run identical: {same}"));
                }
            }
            Err(_) => break,
        }
    }
    for &(start, h) in cases {
        if !done.contains(&(start, h)) {
            problems.push(format!("fmi2DoStep({start}, {h}) did not return within 30 s"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Instantiate / step / FMU-state / free cycles in one process (the Rust
/// side of the lifetime tests; under valgrind this is the leak check).
/// TV_CYCLES sets the count (default 1000).
#[test]
fn instantiate_step_free_cycles() {
    let n: usize = std::env::var("TV_CYCLES").ok().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let mut first = None;
    for i in 0..n {
        let mut inst = Instance::new("cycle", i % 2 == 0);
        inst.setup_and_init(0.0);
        let mut t = 0.0;
        for k in 0..3 {
            assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
            assert_eq!(inst.set_real(vr::OMEGA_R, 2.0 + k as f64), OK);
            assert_eq!(inst.do_step(t, 0.05), OK);
            t += 0.05;
        }
        unsafe {
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
            let mut size = 0;
            assert_eq!(fmi2SerializedFMUstateSize(inst.c, s, &mut size), OK);
            let mut buf = vec![0 as c_char; size];
            assert_eq!(fmi2SerializeFMUstate(inst.c, s, buf.as_mut_ptr(), size), OK);
            let mut s2: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2DeSerializeFMUstate(inst.c, buf.as_ptr(), size, &mut s2), OK);
            assert_eq!(fmi2SetFMUstate(inst.c, s2), OK);
            assert_eq!(fmi2FreeFMUstate(inst.c, &mut s), OK);
            // s2 is left for fmi2FreeInstance to free with the instance
            if i % 2 == 1 {
                assert_eq!(fmi2FreeFMUstate(inst.c, &mut s2), OK);
            }
            if i % 3 == 0 {
                assert_eq!(fmi2Terminate(inst.c), OK);
            }
        }
        let x = inst.get_reals(&[vr::X, vr::Y, vr::PSI]);
        match &first {
            None => first = Some(x),
            Some(f) => assert_eq!(&x, f, "cycle {i}"),
        }
    }
    println!("instantiate_step_free_cycles: {n} cycles");
}

// ---- Model Exchange ---------------------------------------------------------------
//
// The same kind of model for the Model Exchange state machine (FMI 2.0.x
// section 3.2.3, the masks of Reference-FMUs' fmi2Functions.c): Instantiated,
// InitializationMode, EventMode, ContinuousTimeMode, Terminated, Error. Every
// call is predicted Ok / Err ("Illegal call sequence" logged for a wrong
// state) / Any; the Co-Simulation functions are illegal in the ME states and
// refused in the common ones. A normal integration (explicit Euler, events at
// indicator sign changes) is interleaved with nasty calls; every case ends
// with fmi2Reset and a clean Model Exchange run that must be bitwise the one
// of a fresh instance.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MeSt {
    Instantiated,
    InitMode,
    EventMode,
    CtMode,
    Terminated,
    Error,
}

#[derive(Debug, Clone)]
enum MeOp {
    /// The next call of a normal simulation.
    Progress,
    EnterInit,
    ExitInit,
    EnterEventMode,
    NewDiscreteStates { null: bool },
    EnterCtMode,
    CompletedStep { null: bool },
    SetTime(f64),
    SetStates { vals: Vec<f64>, n: usize, null: bool },
    GetVec { which: u8, n: usize, null: bool },
    SetInput { vr: u32, val: f64 },
    SetParam,
    DoStep,
    CsStatus,
    Terminate,
    Reset,
    Directional { seed: f64 },
    SaveRestore,
}

fn me_op() -> impl Strategy<Value = MeOp> {
    let n = prop_oneof![6 => Just(6usize), 1 => 0usize..12];
    prop_oneof![
        60 => Just(MeOp::Progress),
        2 => Just(MeOp::EnterInit),
        2 => Just(MeOp::ExitInit),
        3 => Just(MeOp::EnterEventMode),
        3 => prop::bool::weighted(0.1).prop_map(|null| MeOp::NewDiscreteStates { null }),
        3 => Just(MeOp::EnterCtMode),
        2 => prop::bool::weighted(0.1).prop_map(|null| MeOp::CompletedStep { null }),
        2 => nasty_f64().prop_map(MeOp::SetTime),
        4 => (prop::collection::vec(nasty_f64(), 6), n.clone(), prop::bool::weighted(0.1))
            .prop_map(|(vals, n, null)| MeOp::SetStates { vals, n, null }),
        6 => (0u8..4, n, prop::bool::weighted(0.1)).prop_map(|(which, n, null)| MeOp::GetVec { which, n, null }),
        3 => (prop_oneof![Just(vr::OMEGA_L), Just(vr::OMEGA_R), Just(vr::X), Just(vr::AX), Just(vr::DER_X)], nasty_f64())
            .prop_map(|(vr, val)| MeOp::SetInput { vr, val }),
        1 => Just(MeOp::SetParam),
        1 => Just(MeOp::DoStep),
        1 => Just(MeOp::CsStatus),
        1 => Just(MeOp::Terminate),
        2 => Just(MeOp::Reset),
        2 => nasty_f64().prop_map(|seed| MeOp::Directional { seed }),
        2 => Just(MeOp::SaveRestore),
    ]
}

struct MeRunner {
    inst: Instance,
    st: MeSt,
    t: f64,
    setup: bool,
    /// States or inputs far outside the envelope were accepted: the
    /// right-hand side may overflow (then refused as non-finite): Any.
    wild: bool,
    trace: Vec<String>,
}

impl MeRunner {
    fn expect(&self, allowed: &[MeSt]) -> (Expect, bool) {
        if self.st == MeSt::Error {
            (Expect::Any, false)
        } else if allowed.contains(&self.st) {
            (Expect::Ok, false)
        } else {
            (Expect::Err, true)
        }
    }

    /// `e`, or Any for an evaluation at a wild point.
    fn eval_expect(&self, e: Expect) -> Expect {
        if e == Expect::Ok && self.wild {
            Expect::Any
        } else {
            e
        }
    }

    fn outcome(&mut self, s: fmi2Status, e: Expect, illegal: bool, what: &str) -> Result<bool, TestCaseError> {
        CALLS.fetch_add(1, Ordering::Relaxed);
        BY_EXPECT[e as usize].fetch_add(1, Ordering::Relaxed);
        if illegal {
            ILLEGAL.fetch_add(1, Ordering::Relaxed);
        }
        self.trace.push(format!("{what} -> {s} (expected {e:?}, state {:?})", self.st));
        let log = self.inst.env.take();
        check_status(s, e, what, &self.trace).map_err(|err| TestCaseError::fail(format!("{err}\nlog: {log:?}")))?;
        if s == ERROR {
            let errs: Vec<_> = log.iter().filter(|m| m.status == ERROR).collect();
            prop_assert!(!errs.is_empty(), "{what}: fmi2Error without an error message\n  {}", self.trace.join("\n  "));
            if illegal {
                prop_assert!(
                    errs.iter().any(|m| m.text.contains("Illegal call sequence")),
                    "{what} in {:?}: no \"Illegal call sequence\": {errs:?}",
                    self.st
                );
            }
            self.st = MeSt::Error;
        }
        Ok(s == OK || s == WARNING)
    }

    fn run(&mut self, op: &MeOp) -> Result<(), TestCaseError> {
        use MeSt::*;
        const GETTERS: [MeSt; 5] = [InitMode, EventMode, CtMode, Terminated, Error];
        let c = self.inst.c;
        unsafe {
            match op {
                MeOp::Progress => {
                    let next = match self.st {
                        Instantiated if !self.setup => {
                            let s = fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
                            self.setup = self.outcome(s, Expect::Ok, false, "fmi2SetupExperiment")?;
                            return Ok(());
                        }
                        Instantiated => MeOp::EnterInit,
                        InitMode => MeOp::ExitInit,
                        EventMode => MeOp::NewDiscreteStates { null: false },
                        CtMode => {
                            // One Euler step of 1 ms.
                            let (mut x, mut dx) = ([0.0; 6], [0.0; 6]);
                            let s1 = fmi2GetContinuousStates(c, x.as_mut_ptr(), 6);
                            let s2 = fmi2GetDerivatives(c, dx.as_mut_ptr(), 6);
                            if !self.outcome(s1.max(s2), self.eval_expect(Expect::Ok), false, "get x, dx")? {
                                return Ok(());
                            }
                            for i in 0..6 {
                                x[i] += 1e-3 * dx[i];
                            }
                            self.t += 1e-3;
                            let s1 = fmi2SetTime(c, self.t);
                            let s2 = fmi2SetContinuousStates(c, x.as_ptr(), 6);
                            let ok = self.outcome(s1.max(s2), if x.iter().all(|v| v.is_finite()) { Expect::Ok } else { Expect::Err }, false, "Euler step")?;
                            if ok {
                                STEPS_DONE.fetch_add(1, Ordering::Relaxed);
                            }
                            return Ok(());
                        }
                        _ => MeOp::Reset,
                    };
                    return self.run(&next);
                }
                MeOp::EnterInit => {
                    let (mut e, il) = self.expect(&[Instantiated]);
                    if e == Expect::Ok && !self.setup {
                        e = Expect::Any;
                    }
                    if self.outcome(fmi2EnterInitializationMode(c), e, il, "fmi2EnterInitializationMode")? && self.st == Instantiated {
                        self.st = InitMode;
                    }
                }
                MeOp::ExitInit => {
                    let (e, il) = self.expect(&[InitMode]);
                    if self.outcome(fmi2ExitInitializationMode(c), e, il, "fmi2ExitInitializationMode")? && self.st == InitMode {
                        self.st = EventMode;
                    }
                }
                MeOp::EnterEventMode => {
                    let (e, il) = self.expect(&[EventMode, CtMode]);
                    if self.outcome(fmi2EnterEventMode(c), e, il, "fmi2EnterEventMode")? && self.st != Error {
                        self.st = EventMode;
                    }
                }
                MeOp::NewDiscreteStates { null } => {
                    let (mut e, il) = self.expect(&[EventMode]);
                    e = self.eval_expect(e);
                    let mut info = EventInfo::default();
                    let p = if *null { std::ptr::null_mut() } else { &mut info as *mut EventInfo };
                    if e == Expect::Ok && *null {
                        e = Expect::Err;
                    }
                    if self.outcome(fmi2NewDiscreteStates(c, p), e, il, &format!("fmi2NewDiscreteStates(null={null})"))? {
                        // The only state change at an event: the rest projection
                        // (hybrid::event_update) sets velocities to exactly 0.
                        prop_assert_eq!(EventInfo { values_changed: 0, ..info }, EventInfo::default());
                        prop_assert!(info.values_changed == 0 || info.values_changed == 1, "{info:?}");
                        if info.values_changed == 1 {
                            let mut x = [0.0; 6];
                            prop_assert_eq!(fmi2GetContinuousStates(c, x.as_mut_ptr(), 6), OK);
                            prop_assert!(x[3..].contains(&0.0), "states changed but no velocity at rest: {x:?}");
                        }
                    }
                }
                MeOp::EnterCtMode => {
                    let (e, il) = self.expect(&[EventMode]);
                    if self.outcome(fmi2EnterContinuousTimeMode(c), e, il, "fmi2EnterContinuousTimeMode")? && self.st == EventMode {
                        self.st = CtMode;
                    }
                }
                MeOp::CompletedStep { null } => {
                    let (mut e, il) = self.expect(&[CtMode]);
                    if e == Expect::Ok && *null {
                        e = Expect::Err;
                    }
                    let (mut a, mut b) = (7, 7);
                    let pa = if *null { std::ptr::null_mut() } else { &mut a as *mut i32 };
                    if self.outcome(fmi2CompletedIntegratorStep(c, 1, pa, &mut b), e, il, "fmi2CompletedIntegratorStep")? {
                        prop_assert_eq!((a, b), (0, 0));
                    }
                }
                MeOp::SetTime(t) => {
                    let (mut e, il) = self.expect(&[EventMode, CtMode]);
                    if e == Expect::Ok && !t.is_finite() {
                        e = Expect::Err;
                    }
                    if self.outcome(fmi2SetTime(c, *t), e, il, &format!("fmi2SetTime({t})"))? {
                        self.t = *t;
                    }
                }
                MeOp::SetStates { vals, n, null } => {
                    let (mut e, il) = self.expect(&[CtMode]);
                    if e == Expect::Ok && (*n != 6 || (*null && *n > 0) || !vals.iter().all(|v| v.is_finite())) {
                        e = Expect::Err;
                    }
                    let mut v = vals.clone();
                    v.resize((*n).max(6), 0.0);
                    let p = if *null { std::ptr::null() } else { v.as_ptr() };
                    if self.outcome(fmi2SetContinuousStates(c, p, *n), e, il, &format!("fmi2SetContinuousStates({vals:?}, n={n}, null={null})"))? {
                        self.wild |= vals.iter().any(|v| v.abs() > 1e3);
                    }
                }
                MeOp::GetVec { which, n, null } => {
                    let (f, name, allowed, len): (unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status, _, &[MeSt], usize) =
                        match which {
                            0 => (fmi2GetDerivatives, "fmi2GetDerivatives", &[EventMode, CtMode, Terminated, Error], 6),
                            1 => (fmi2GetEventIndicators, "fmi2GetEventIndicators", &GETTERS, 6),
                            2 => (fmi2GetContinuousStates, "fmi2GetContinuousStates", &GETTERS, 6),
                            _ => (fmi2GetNominalsOfContinuousStates, "fmi2GetNominalsOfContinuousStates", &[Instantiated, EventMode, CtMode, Terminated, Error], 6),
                        };
                    let (mut e, il) = self.expect(allowed);
                    if e == Expect::Ok && (*n != len || (*null && *n > 0)) {
                        e = Expect::Err;
                    }
                    if *which < 2 {
                        e = self.eval_expect(e);
                    }
                    // Before initialization the states follow the parameters
                    // and can be computed; with invalid values they may not.
                    let mut v = vec![0.0; (*n).max(1)];
                    let p = if *null { std::ptr::null_mut() } else { v.as_mut_ptr() };
                    if self.outcome(f(c, p, *n), e, il, &format!("{name}(n={n}, null={null})"))? && !*null {
                        prop_assert!(v[..*n].iter().all(|x| x.is_finite()), "{name}: non-finite {v:?}");
                    }
                }
                MeOp::SetInput { vr: r, val } => {
                    let is_input = *r == vr::OMEGA_L || *r == vr::OMEGA_R;
                    let is_state = *r == vr::X;
                    let allowed: &[MeSt] = if is_input {
                        &[Instantiated, InitMode, EventMode, CtMode]
                    } else if is_state {
                        &[EventMode, CtMode]
                    } else {
                        &[]
                    };
                    let (mut e, mut il) = self.expect(&[Instantiated, InitMode, EventMode, CtMode]);
                    if e == Expect::Ok && (!allowed.contains(&self.st) || !val.is_finite()) {
                        e = Expect::Err;
                        il = false;
                    }
                    if self.outcome(fmi2SetReal(c, r, 1, val), e, il, &format!("fmi2SetReal({r}, {val})"))? {
                        self.wild |= val.abs() > 1e3;
                    }
                }
                MeOp::SetParam => {
                    // A fixed parameter: only before initialization.
                    let m = 1.9;
                    let (mut e, il) = self.expect(&[Instantiated, InitMode, EventMode, CtMode]);
                    if e == Expect::Ok && !matches!(self.st, Instantiated | InitMode) {
                        e = Expect::Err;
                    }
                    self.outcome(fmi2SetReal(c, &vr::M, 1, &m), e, il, "fmi2SetReal(m)")?;
                }
                MeOp::DoStep => {
                    // Never legal in a Model Exchange instance.
                    let illegal = self.st != Error;
                    let e = if illegal { Expect::Err } else { Expect::Any };
                    self.outcome(fmi2DoStep(c, self.t, 0.01, 0), e, illegal, "fmi2DoStep")?;
                }
                MeOp::CsStatus => {
                    let mut v = 0.0;
                    let e = if self.st == Error { Expect::Any } else { Expect::Err };
                    let il = self.st != Terminated && self.st != Error;
                    self.outcome(fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, &mut v), e, il, "fmi2GetRealStatus")?;
                }
                MeOp::Terminate => {
                    let (e, il) = self.expect(&[EventMode, CtMode]);
                    if self.outcome(fmi2Terminate(c), e, il, "fmi2Terminate")? && matches!(self.st, EventMode | CtMode) {
                        self.st = Terminated;
                    }
                }
                MeOp::Reset => {
                    if self.outcome(fmi2Reset(c), Expect::Ok, false, "fmi2Reset")? {
                        self.st = Instantiated;
                        self.t = 0.0;
                        self.setup = false;
                        self.wild = false;
                    }
                }
                MeOp::Directional { seed } => {
                    let (mut e, il) = self.expect(&[InitMode, EventMode, CtMode, Terminated, Error]);
                    if e == Expect::Ok && !seed.is_finite() {
                        e = Expect::Err;
                    }
                    if e == Expect::Ok && seed.abs() > 1e300 {
                        e = Expect::Any; // the product may overflow: refused as non-finite
                    }
                    e = self.eval_expect(e);
                    let (u, k) = ([vr::DER_VX, vr::AX], [vr::VX, vr::OMEGA_L]);
                    let (sd, mut out) = ([*seed, 1.0], [0.0; 2]);
                    let s = fmi2GetDirectionalDerivative(c, u.as_ptr(), 2, k.as_ptr(), 2, sd.as_ptr(), out.as_mut_ptr());
                    if self.outcome(s, e, il, &format!("fmi2GetDirectionalDerivative(seed {seed})"))? {
                        prop_assert!(out.iter().all(|x| x.is_finite()));
                    }
                }
                MeOp::SaveRestore => {
                    let (e, il) = self.expect(&[Instantiated, InitMode, EventMode, CtMode, Terminated, Error]);
                    let mut s: fmi2FMUstate = std::ptr::null_mut();
                    if self.outcome(fmi2GetFMUstate(c, &mut s), e, il, "fmi2GetFMUstate")? {
                        let before = self.read_all();
                        let ok = self.outcome(fmi2SetFMUstate(c, s), Expect::Ok, false, "fmi2SetFMUstate")?;
                        prop_assert!(ok);
                        prop_assert_eq!(before, self.read_all(), "a restored state reads the same");
                        self.outcome(fmi2FreeFMUstate(c, &mut s), Expect::Ok, false, "fmi2FreeFMUstate")?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Continuous states and derivatives where the state allows them (bits).
    fn read_all(&self) -> Vec<u64> {
        if !matches!(self.st, MeSt::EventMode | MeSt::CtMode | MeSt::Terminated) {
            return vec![]; // (the getters would be illegal calls)
        }
        let (mut x, mut dx) = ([0.0; 6], [0.0; 6]);
        unsafe {
            let s1 = fmi2GetContinuousStates(self.inst.c, x.as_mut_ptr(), 6);
            let s2 = fmi2GetDerivatives(self.inst.c, dx.as_mut_ptr(), 6);
            self.inst.env.take();
            [s1, s2].iter().map(|&s| s as u64).chain(x.iter().chain(&dx).map(|v| v.to_bits())).collect()
        }
    }
}

/// A clean Model Exchange run: 4/2 manoeuvre for 0.3 s, Euler 1 ms, events
/// at indicator sign changes; the states after every step as bits.
fn me_clean_run(inst: &mut Instance) -> Vec<u64> {
    inst.setup_and_init(0.0);
    let mut bits = Vec::new();
    unsafe {
        assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
        assert_eq!(inst.set_real(vr::OMEGA_R, 2.0), OK);
        let mut info = EventInfo::default();
        assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        let mut z0 = [0.0; 6];
        assert_eq!(fmi2GetEventIndicators(inst.c, z0.as_mut_ptr(), 6), OK);
        for k in 1..=300 {
            let (mut x, mut dx, mut z) = ([0.0; 6], [0.0; 6], [0.0; 6]);
            assert_eq!(fmi2GetContinuousStates(inst.c, x.as_mut_ptr(), 6), OK);
            assert_eq!(fmi2GetDerivatives(inst.c, dx.as_mut_ptr(), 6), OK);
            for i in 0..6 {
                x[i] += 1e-3 * dx[i];
            }
            assert_eq!(fmi2SetTime(inst.c, k as f64 * 1e-3), OK);
            assert_eq!(fmi2SetContinuousStates(inst.c, x.as_ptr(), 6), OK);
            assert_eq!(fmi2GetEventIndicators(inst.c, z.as_mut_ptr(), 6), OK);
            if z.iter().zip(&z0).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
                assert_eq!(fmi2EnterEventMode(inst.c), OK);
                assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
                assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
                assert_eq!(fmi2GetEventIndicators(inst.c, z.as_mut_ptr(), 6), OK);
            }
            z0 = z;
            bits.extend(x.iter().map(|v| v.to_bits()));
        }
    }
    bits
}

#[test]
fn random_model_exchange_call_sequences_follow_the_standard() {
    let reference = me_clean_run(&mut Instance::new_me("me-reference", false));
    let n = cases(300);
    let mut runner = runner(config(n));
    let result = runner.run(&prop::collection::vec(me_op(), 1..60), |ops| {
        CASES.fetch_add(1, Ordering::Relaxed);
        let mut r = MeRunner { inst: Instance::new_me("me-fuzz", true), st: MeSt::Instantiated, t: 0.0, setup: false, wild: false, trace: vec![] };
        for op in &ops {
            r.run(op)?;
        }
        let s = unsafe { fmi2Reset(r.inst.c) };
        prop_assert_eq!(s, OK, "fmi2Reset at the end: {:?}\n  {}", r.inst.env.take(), r.trace.join("\n  "));
        r.inst.env.take();
        prop_assert!(me_clean_run(&mut r.inst) == reference, "after Reset the ME run differs from a fresh instance's");
        Ok(())
    });
    println!("conformance_fuzz (Model Exchange): {} FMI calls so far, {} Euler steps", CALLS.load(Ordering::Relaxed), STEPS_DONE.load(Ordering::Relaxed));
    if let Err(e) = result {
        panic!("{e}");
    }
}
