//! Tests of the generic layer against a small mock model (no physics), so
//! the state machine, checks and FMU-state handling are tested on their own.

use crate::instance::{Instance, Sink};
use crate::model::{CoSimulation, Model, ModelError, ModelResult};
use crate::state::State;
use crate::types::{fmi2FMUstate, fmi2Status::*};
use fmi2_description::{declare_variables, BaseType, DefaultExperiment, ModelInfo, Value};
use serde::{Deserialize, Serialize};

declare_variables! {
    inputs: pub struct MockInputs(input, continuous, default) {
        u: f64 = 0.0 => "omega_L" @ OMEGA_L = 0, "input";
    }
    outputs: pub struct MockOutputs(output, continuous, calculated) {
        x: f64 => "X" @ X = 10, "state";
    }
    params: pub struct MockParams(parameter, fixed, exact) {
        r: f64 = 0.025 => "r" @ R = 100, "a parameter without a declared range";
        k: f64 = 1.0 => "k" @ K = 101, "a parameter with a range", min 0.5, max 2.0;
        solver: i32 = 1 => "solver" @ SOLVER = 201, "an integer", min 0, max 1;
        flag: bool = true => "flag" @ FLAG = 300, "a boolean";
    }
}

const INFO: ModelInfo = ModelInfo {
    model_name: "Mock",
    model_identifier: "Mock",
    description: "mock",
    author: "",
    version: "0",
    license: "MIT",
    variables: VARIABLES,
    units: &[],
    log_categories: &[
        ("logEvents", ""),
        ("logStatusWarning", ""),
        ("logStatusError", ""),
        ("logAll", ""),
    ],
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 1.0, tolerance: None, step_size: 0.1 },
    model_exchange: None,
    provides_directional_derivative: false,
};

/// x' = omega_L; parameter r scales nothing but is kept in the state.
/// omega_L * h > 100 → the step is discarded (a smaller one succeeds);
/// omega_L == 13 → the step panics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Mock {
    t: f64,
    x: f64,
    inputs: MockInputs,
    params: MockParams,
    init: bool,
}

impl Mock {
    fn vars<'a>(&'a self, out: &'a MockOutputs) -> Vars<'a> {
        Vars { inputs: &self.inputs, outputs: out, params: &self.params }
    }
    fn get(&self, base: BaseType, v: u32) -> ModelResult<Value> {
        let out = MockOutputs { x: self.x };
        self.vars(&out).get(base, v).ok_or_else(|| crate::model::unknown_value_reference(base, v))
    }
}

impl Model for Mock {
    const INFO: &'static ModelInfo = &INFO;
    const GUID: &'static str = "{mock}";

    fn lookup(base: BaseType, vr: u32) -> Option<&'static fmi2_description::Variable> {
        lookup(base, vr)
    }
    fn new() -> Self {
        Mock { t: 0.0, x: 0.0, inputs: MockInputs::default(), params: MockParams::default(), init: false }
    }
    fn setup_experiment(&mut self, start: f64, _stop: Option<f64>, _tol: Option<f64>) {
        self.t = start;
    }
    fn exit_initialization(&mut self) -> ModelResult<()> {
        if self.params.r <= 0.0 {
            return Err(ModelError::Error("r must be > 0".into()));
        }
        self.init = true;
        Ok(())
    }
    fn initialized(&self) -> bool {
        self.init
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> ModelResult<()> {
        for (o, &v) in out.iter_mut().zip(vrs) {
            *o = self.get(BaseType::Real, v)?.as_real().unwrap();
        }
        Ok(())
    }
    fn get_integer(&mut self, v: u32) -> ModelResult<i32> {
        // Always 7, for any Integer variable.
        self.get(BaseType::Integer, v).map(|_| 7)
    }
    fn get_boolean(&mut self, v: u32) -> ModelResult<bool> {
        Ok(self.get(BaseType::Boolean, v)?.as_boolean().unwrap())
    }
    fn store(&mut self, var: &'static fmi2_description::Variable, x: Value) -> ModelResult<()> {
        let mut o = MockOutputs::default();
        let mut w = VarsMut { inputs: &mut self.inputs, outputs: &mut o, params: &mut self.params };
        w.set(var.kind.base_type(), var.value_reference, x).map_err(ModelError::Error)?;
        Ok(())
    }
}

impl CoSimulation for Mock {
    fn do_step(&mut self, h: f64) -> ModelResult<()> {
        if self.inputs.u * h > 100.0 {
            return Err(ModelError::Discard("too fast".into()));
        }
        if self.inputs.u == 13.0 {
            panic!("unlucky input");
        }
        self.x += self.inputs.u * h;
        self.t += h;
        Ok(())
    }
}

type I = Instance<Mock>;

fn new(logging_on: bool) -> I {
    I::new("test", Sink::Capture(Vec::new()), logging_on)
}

fn initialized() -> I {
    let mut i = new(false);
    assert_eq!(i.setup_experiment(None, 0.0, Some(10.0)), fmi2OK);
    assert_eq!(i.enter_initialization_mode(), fmi2OK);
    assert_eq!(i.exit_initialization_mode(), fmi2OK);
    i
}

fn last_error(i: &I) -> String {
    i.captured()
        .iter()
        .rev()
        .find(|r| r.status == fmi2Error)
        .map(|r| r.message.clone())
        .unwrap_or_default()
}

fn x(i: &mut I) -> f64 {
    let mut v = [f64::NAN];
    assert_eq!(i.get_real(&[vr::X], &mut v), fmi2OK);
    v[0]
}

#[test]
fn do_step_before_initialization_is_an_illegal_call_and_reset_recovers() {
    let mut i = new(false);
    assert_eq!(i.do_step(0.0, 0.1, false), fmi2Error);
    assert!(
        last_error(&i).contains("fmi2DoStep: Illegal call sequence"),
        "{}",
        last_error(&i)
    );
    assert_eq!(i.state, State::Error);
    assert_eq!(i.captured().last().unwrap().category, "logStatusError");
    // In Error: stepping and setting refused, getters allowed.
    assert_eq!(i.enter_initialization_mode(), fmi2Error);
    assert_eq!(i.set_real(&[vr::OMEGA_L], &[1.0]), fmi2Error);
    assert_eq!(x(&mut i), 0.0);
    assert_eq!(i.reset(), fmi2OK);
    assert_eq!(i.state, State::Instantiated);
    assert_eq!(i.enter_initialization_mode(), fmi2OK);
    assert_eq!(i.exit_initialization_mode(), fmi2OK);
    assert_eq!(i.do_step(0.0, 0.1, false), fmi2OK);
}

#[test]
fn setup_experiment_checks() {
    let mut i = new(false);
    assert_eq!(i.setup_experiment(Some(0.0), 0.0, None), fmi2Warning);
    assert_eq!(i.setup.tolerance, None);
    assert_eq!(i.state, State::Instantiated);
    let mut i = new(false);
    assert_eq!(i.setup_experiment(Some(1e-8), 1.0, Some(3.0)), fmi2OK);
    assert_eq!(i.setup.tolerance, Some(1e-8));
    assert_eq!(i.model.time(), 1.0);
    let mut i = new(false);
    assert_eq!(i.setup_experiment(None, 1.0, Some(0.5)), fmi2Error);
    assert!(last_error(&i).contains("stopTime"));
    let mut i = new(false);
    assert_eq!(i.setup_experiment(None, f64::NAN, None), fmi2Error);
}

#[test]
fn exit_initialization_twice() {
    let mut i = initialized();
    assert_eq!(i.exit_initialization_mode(), fmi2Error);
    assert!(last_error(&i).contains("fmi2ExitInitializationMode: Illegal call sequence"));
}

#[test]
fn model_error_in_exit_initialization() {
    let mut i = new(false);
    assert_eq!(i.set_real(&[vr::R], &[-1.0]), fmi2OK);
    i.enter_initialization_mode();
    assert_eq!(i.exit_initialization_mode(), fmi2Error);
    assert!(last_error(&i).contains("r must be > 0"));
    assert_eq!(i.state, State::Error);
}

#[test]
fn causality_and_variability_rules() {
    let mut i = new(false);
    assert_eq!(i.set_real(&[vr::R, vr::OMEGA_L], &[0.5, 2.0]), fmi2OK);
    assert_eq!(i.enter_initialization_mode(), fmi2OK);
    assert_eq!(i.set_real(&[vr::R], &[0.6]), fmi2OK);
    assert_eq!(i.exit_initialization_mode(), fmi2OK);
    assert_eq!(i.set_real(&[vr::OMEGA_L], &[3.0]), fmi2OK);
    assert_eq!(i.set_real(&[vr::R], &[0.7]), fmi2Error);
    assert!(
        last_error(&i).contains("r (value reference 100) is a fixed parameter"),
        "{}",
        last_error(&i)
    );
    let mut j = new(false);
    assert_eq!(j.set_real(&[vr::X], &[1.0]), fmi2Error);
    assert!(last_error(&j).contains("is an output"));
    // All references are checked before any value is applied.
    let mut k = initialized();
    assert_eq!(k.set_real(&[vr::OMEGA_L, vr::R], &[5.0, 1.0]), fmi2Error);
    let mut v = [0.0];
    assert_eq!(k.get_real(&[vr::OMEGA_L], &mut v), fmi2OK);
    assert_eq!(v[0], 0.0);
}

#[test]
fn unknown_value_references_and_wrong_types() {
    let mut i = initialized();
    let mut v = [0.0];
    assert_eq!(i.get_real(&[9999], &mut v), fmi2Error);
    assert!(last_error(&i).contains("unknown value reference 9999"));
    let mut i = initialized();
    let mut n = [0];
    // 100 is a Real, not an Integer.
    assert_eq!(i.get_integer(&[vr::R], &mut n), fmi2Error);
    assert!(last_error(&i).contains("no Integer variable"));
    let mut i = initialized();
    assert_eq!(i.get_integer(&[vr::SOLVER], &mut n), fmi2OK);
    assert_eq!(n[0], 7);
    assert_eq!(i.get_real(&[], &mut []), fmi2OK);
}

#[test]
fn do_step_argument_checks() {
    for (t, h, what) in [
        (0.0, -0.1, "communicationStepSize"),
        (0.0, 0.0, "communicationStepSize"),
        (0.0, f64::NAN, "communicationStepSize"),
        (0.5, 0.1, "differs from the instance time"),
        (f64::INFINITY, 0.1, "currentCommunicationPoint"),
        (0.0, 10.5, "after stopTime"),
    ] {
        let mut i = initialized();
        assert_eq!(i.do_step(t, h, false), fmi2Error, "{t} {h}");
        assert!(last_error(&i).contains(what), "{}", last_error(&i));
        assert_eq!(i.state, State::Error);
    }
    // Exactly to the stop time is fine, also with rounding in the sum.
    let mut i = initialized();
    let mut t = 0.0;
    for _ in 0..100 {
        assert_eq!(i.do_step(t, 0.1, true), fmi2OK, "t = {t}");
        t += 0.1;
    }
}

#[test]
fn discard_goes_to_step_failed() {
    let mut i = initialized();
    i.set_real(&[vr::OMEGA_L], &[1.0]);
    assert_eq!(i.do_step(0.0, 0.5, false), fmi2OK);
    i.set_real(&[vr::OMEGA_L], &[1000.0]);
    assert_eq!(i.do_step(0.5, 0.5, false), fmi2Discard);
    assert_eq!(i.state, State::StepFailed);
    let mut t = 0.0;
    assert_eq!(i.get_real_status(2, &mut t), fmi2OK);
    assert_eq!(t, 0.5);
    let mut b = 1;
    assert_eq!(i.get_boolean_status(3, &mut b), fmi2OK);
    assert_eq!(b, 0);
    assert_eq!(x(&mut i), 0.5);
    // The discard message is a warning, not an error.
    let last = i.captured().last().map(|r| (r.status, r.category.clone()));
    assert_eq!(last, None, "logging is off: nothing but errors is logged");
    // In StepFailed: setters are not allowed (the standard's table) ...
    let mut j = initialized();
    j.set_real(&[vr::OMEGA_L], &[1000.0]);
    assert_eq!(j.do_step(0.0, 0.5, false), fmi2Discard);
    assert_eq!(j.set_real(&[vr::OMEGA_L], &[1.0]), fmi2Error);
    assert!(last_error(&j).contains("fmi2SetReal: Illegal call sequence (instance state is StepFailed)"));
    // ... a step from anywhere but the last successful time is an error ...
    let mut j = initialized();
    j.set_real(&[vr::OMEGA_L], &[1000.0]);
    assert_eq!(j.do_step(0.0, 0.5, false), fmi2Discard);
    assert_eq!(j.do_step(0.5, 0.05, false), fmi2Error);
    assert!(last_error(&j).contains("differs from the instance time"));
    // ... a retry with a smaller step from the same point succeeds (superset).
    assert_eq!(i.do_step(0.5, 0.05, false), fmi2OK);
    assert_eq!(i.state, State::StepComplete);
    assert_eq!(x(&mut i), 50.5);
    assert_eq!(i.get_real_status(2, &mut t), fmi2OK);
    assert_eq!(t, 0.55);
    // Terminate and Reset are allowed after a discard.
    let mut i = initialized();
    i.set_real(&[vr::OMEGA_L], &[1000.0]);
    i.do_step(0.0, 0.5, false);
    assert_eq!(i.terminate(), fmi2OK);
    assert_eq!(i.state, State::Terminated);
    let mut i = initialized();
    i.set_real(&[vr::OMEGA_L], &[1000.0]);
    i.do_step(0.0, 0.5, false);
    assert_eq!(i.reset(), fmi2OK);
    assert_eq!(i.state, State::Instantiated);
}

#[test]
fn discard_then_set_fmu_state_redoes_the_step() {
    unsafe {
        let mut i = initialized();
        i.set_real(&[vr::OMEGA_L], &[1000.0]);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(i.get_fmu_state(&mut s), fmi2OK);
        assert_eq!(i.do_step(0.0, 0.5, false), fmi2Discard);
        assert_eq!(i.set_fmu_state(s), fmi2OK);
        assert_eq!(i.state, State::StepComplete);
        // Back in StepComplete: inputs can be set again, smaller steps run.
        assert_eq!(i.set_real(&[vr::OMEGA_L], &[100.0]), fmi2OK);
        assert_eq!(i.do_step(0.0, 0.5, false), fmi2OK);
        assert_eq!(x(&mut i), 50.0);
        assert_eq!(i.free_fmu_state(&mut s), fmi2OK);
    }
}

#[test]
fn declared_ranges_are_checked_at_set_time_and_sets_are_atomic() {
    let mut i = new(true);
    assert_eq!(i.set_real(&[vr::K], &[2.0]), fmi2OK);
    assert_eq!(i.set_real(&[vr::K], &[0.4]), fmi2Error);
    assert!(
        last_error(&i).contains("fmi2SetReal: k = 0.4 is outside its declared range [0.5, 2.0]"),
        "{}",
        last_error(&i)
    );
    let mut i = new(false);
    assert_eq!(i.set_integer(&[vr::SOLVER], &[2]), fmi2Error);
    assert!(last_error(&i).contains("solver = 2 is outside its declared range [0, 1]"));
    // One bad value: nothing of the call is applied.
    let mut i = new(false);
    assert_eq!(i.set_real(&[vr::R, vr::K], &[0.5, 3.0]), fmi2Error);
    i.reset();
    let mut v = [0.0];
    assert_eq!(i.get_real(&[vr::R], &mut v), fmi2OK);
    assert_eq!(v[0], 0.025);
    // Non-finite values are refused for inputs too, but inputs may leave min/max.
    let mut i = initialized();
    assert_eq!(i.set_real(&[vr::OMEGA_L], &[f64::INFINITY]), fmi2Error);
    let mut i = initialized();
    assert_eq!(i.set_real(&[vr::OMEGA_L], &[1e6]), fmi2OK);
    // Booleans: any non-zero is true.
    let mut i = new(false);
    assert_eq!(i.set_boolean(&[vr::FLAG], &[0]), fmi2OK);
    let mut b = [1];
    assert_eq!(i.get_boolean(&[vr::FLAG], &mut b), fmi2OK);
    assert_eq!(b[0], 0);
    assert_eq!(i.set_boolean(&[vr::FLAG], &[42]), fmi2OK);
    assert_eq!(i.get_boolean(&[vr::FLAG], &mut b), fmi2OK);
    assert_eq!(b[0], 1);
}

#[test]
fn non_finite_outputs_are_never_returned_with_ok() {
    let mut i = initialized();
    i.model.x = f64::NAN;
    let mut v = [0.0];
    assert_eq!(i.get_real(&[vr::X], &mut v), fmi2Error);
    assert!(last_error(&i).contains("X = NaN is not finite"), "{}", last_error(&i));
}

#[test]
fn status_queries() {
    let mut i = initialized();
    let mut s = 0;
    assert_eq!(i.get_status(0, &mut s), fmi2Discard);
    assert_eq!(i.state, State::StepComplete);
    assert_eq!(i.get_status(9, &mut s), fmi2Error);
    assert!(last_error(&i).contains("unknown fmi2StatusKind 9"));
    let mut i = new(false);
    let mut t = 0.0;
    assert_eq!(i.get_real_status(2, &mut t), fmi2Error);
    assert!(last_error(&i).contains("Illegal call sequence"));
}

#[test]
fn cancel_step_and_derivatives_are_refused() {
    let mut i = initialized();
    assert_eq!(i.cancel_step(), fmi2Error);
    assert!(last_error(&i).contains("fmi2CancelStep: Illegal call sequence"));
    let mut i = initialized();
    assert_eq!(i.set_real_input_derivatives(), fmi2Error);
    assert!(last_error(&i).contains("canInterpolateInputs"));
    let mut i = initialized();
    assert_eq!(i.get_real_output_derivatives(), fmi2Error);
    assert!(last_error(&i).contains("maxOutputDerivativeOrder"));
    let mut i = initialized();
    let mut out = [0.0];
    assert_eq!(i.get_directional_derivative(&[vr::X], &[vr::OMEGA_L], &[1.0], &mut out), fmi2Error);
    assert!(last_error(&i).contains("directional derivatives"));
}

#[test]
fn panic_in_model_is_an_error_not_an_abort() {
    let mut i = initialized();
    i.set_real(&[vr::OMEGA_L], &[13.0]);
    assert_eq!(i.do_step(0.0, 0.1, false), fmi2Error);
    assert!(last_error(&i).contains("panic"));
    assert!(last_error(&i).contains("unlucky input"));
    assert_eq!(i.reset(), fmi2OK);
    assert_eq!(x(&mut i), 0.0);
}

#[test]
fn logging_categories() {
    // loggingOn = false: errors still reported, nothing else.
    let mut i = new(false);
    i.exit_initialization_mode();
    assert_eq!(i.captured().len(), 1);
    // Everything off, errors included.
    let mut i = new(false);
    assert_eq!(i.set_debug_logging(false, &[]), fmi2OK);
    i.exit_initialization_mode();
    assert!(i.captured().is_empty());
    // Unknown category refused.
    let mut i = new(false);
    assert_eq!(i.set_debug_logging(true, &["logNonsense"]), fmi2Error);
    assert!(last_error(&i).contains("unknown log category \"logNonsense\""));
    // logAll traces every call.
    let mut i = new(false);
    assert_eq!(i.set_debug_logging(true, &["logAll"]), fmi2OK);
    i.enter_initialization_mode();
    let rec = i.captured().last().unwrap();
    assert_eq!(rec.category, "logAll");
    assert!(rec.message.starts_with("fmi2EnterInitializationMode"));
}

#[test]
fn fmu_state_round_trip_and_recovery_from_error() {
    unsafe {
        let mut i = initialized();
        i.set_real(&[vr::OMEGA_L], &[2.0]);
        i.do_step(0.0, 1.0, false);
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(i.get_fmu_state(&mut s), fmi2OK);
        assert!(!s.is_null());
        i.do_step(1.0, 1.0, false);
        let x2 = x(&mut i);
        // Error, then restore the state taken before it.
        assert_eq!(i.do_step(7.0, 1.0, false), fmi2Error);
        assert_eq!(i.state, State::Error);
        assert_eq!(i.set_fmu_state(s), fmi2OK);
        assert_eq!(i.state, State::StepComplete);
        assert_eq!(x(&mut i), 2.0);
        assert_eq!(i.do_step(1.0, 1.0, false), fmi2OK);
        assert_eq!(x(&mut i), x2);

        // Serialize, corrupt, deserialize.
        let mut n = 0usize;
        assert_eq!(i.serialized_fmu_state_size(s, &mut n), fmi2OK);
        let mut buf = vec![0i8; n];
        assert_eq!(i.serialize_fmu_state(s, buf.as_mut_ptr(), n - 1), fmi2Error);
        assert!(last_error(&i).contains("too small"));
        i.reset();
        assert_eq!(i.serialize_fmu_state(s, buf.as_mut_ptr(), n), fmi2OK);
        let bytes: Vec<u8> = buf.iter().map(|&b| b as u8).collect();
        let mut t: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(i.deserialize_fmu_state(&bytes[..n - 3], &mut t), fmi2Error);
        assert!(t.is_null());
        assert!(last_error(&i).contains("truncated"));
        i.reset();
        let mut bad = bytes.clone();
        bad[60] ^= 4;
        assert_eq!(i.deserialize_fmu_state(&bad, &mut t), fmi2Error);
        assert!(t.is_null());
        i.reset();
        assert_eq!(i.deserialize_fmu_state(&bytes, &mut t), fmi2OK);
        assert_eq!(i.set_fmu_state(t), fmi2OK);
        assert_eq!(i.state, State::StepComplete);
        assert_eq!(i.setup.stop_time, Some(10.0));
        assert_eq!(x(&mut i), 2.0);

        assert_eq!(i.free_fmu_state(&mut s), fmi2OK);
        assert!(s.is_null());
        assert_eq!(i.free_fmu_state(&mut t), fmi2OK);
        // NULL state pointer.
        assert_eq!(i.set_fmu_state(std::ptr::null_mut()), fmi2Error);
    }
}

#[test]
fn fmu_states_belong_to_their_instance_and_die_with_it() {
    unsafe {
        let mut a = initialized();
        let mut b = initialized();
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(a.get_fmu_state(&mut s), fmi2OK);
        // Another instance refuses the pointer without reading through it.
        assert_eq!(b.set_fmu_state(s), fmi2Error);
        assert!(last_error(&b).contains("not a live FMU state of this instance"));
        let mut n = 0usize;
        b.reset();
        assert_eq!(b.serialized_fmu_state_size(s, &mut n), fmi2Error);
        // A freed state is refused the same way.
        let copy = s;
        assert_eq!(a.free_fmu_state(&mut s), fmi2OK);
        assert_eq!(a.set_fmu_state(copy), fmi2Error);
        assert!(last_error(&a).contains("not a live FMU state"));
        // States left live are freed with the instance (valgrind and LSan
        // check the memory in tests/sanitize).
        a.reset();
        let (mut s1, mut s2): (fmi2FMUstate, fmi2FMUstate) = (std::ptr::null_mut(), std::ptr::null_mut());
        assert_eq!(a.get_fmu_state(&mut s1), fmi2OK);
        assert_eq!(a.get_fmu_state(&mut s2), fmi2OK);
        assert_eq!(a.fmu_states_live(), 2);
        drop(a);
    }
}

/// The exported C functions' bodies, where no logger is involved.
mod exports {
    use super::Mock;
    use crate::ffi::*;
    use crate::model::Model;
    use crate::types::{fmi2CallbackFunctions, fmi2Status::*};
    use std::ffi::CStr;
    use std::ptr::null_mut;

    #[test]
    fn version_and_platform() {
        unsafe {
            assert_eq!(CStr::from_ptr(get_version()).to_str().unwrap(), "2.0");
            assert_eq!(CStr::from_ptr(get_types_platform()).to_str().unwrap(), "default");
        }
    }

    #[test]
    fn null_component_is_an_error_everywhere() {
        unsafe {
            assert_eq!(do_step::<Mock>(null_mut(), 0.0, 0.1, 1), fmi2Error);
            assert_eq!(reset::<Mock>(null_mut()), fmi2Error);
            assert_eq!(enter_initialization_mode::<Mock>(null_mut()), fmi2Error);
            assert_eq!(get_real::<Mock>(null_mut(), std::ptr::null(), 0, null_mut()), fmi2Error);
            assert_eq!(set_fmu_state::<Mock>(null_mut(), null_mut()), fmi2Error);
            assert_eq!(get_real_status::<Mock>(null_mut(), 2, null_mut()), fmi2Error);
            free_instance::<Mock>(null_mut());
        }
    }

    #[test]
    fn instantiate_without_callbacks_or_logger_returns_null() {
        let guid = std::ffi::CString::new(<Mock as Model>::GUID).unwrap();
        unsafe {
            let c = instantiate::<Mock>(
                c"x".as_ptr(),
                1,
                guid.as_ptr(),
                std::ptr::null(),
                std::ptr::null(),
                0,
                0,
                false,
            );
            assert!(c.is_null());
            let cb = fmi2CallbackFunctions {
                logger: None,
                allocateMemory: None,
                freeMemory: None,
                stepFinished: None,
                componentEnvironment: null_mut(),
            };
            let c = instantiate::<Mock>(c"x".as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0, false);
            assert!(c.is_null());
        }
    }
}

/// Component pointers are checked against the live-instance set before any
/// dereference.
mod live_instances {
    use super::Mock;
    use crate::ffi::*;
    use crate::instance::Instance;
    use crate::model::Model;
    use crate::registry;
    use crate::types::*;
    use std::ffi::{c_char, c_void, CString};

    unsafe extern "C" fn quiet(_: *mut c_void, _: *const c_char, _: fmi2Status, _: *const c_char, _: *const c_char) {}

    type Fixed = unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char);

    fn callbacks() -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            // SAFETY: called with the five fixed arguments only (see benches).
            logger: Some(unsafe { std::mem::transmute::<Fixed, fmi2CallbackLogger>(quiet) }),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }

    unsafe fn new_instance(cb: &fmi2CallbackFunctions) -> fmi2Component {
        let guid = CString::new(<Mock as Model>::GUID).unwrap();
        let c = instantiate::<Mock>(c"live".as_ptr(), 1, guid.as_ptr(), c"file:///tmp".as_ptr(), cb, 0, 0, false);
        assert!(!c.is_null());
        c
    }

    #[test]
    fn freed_and_made_up_components_are_errors() {
        use fmi2Status::*;
        let cb = callbacks();
        unsafe {
            let c = new_instance(&cb);
            assert!(registry::is_live(c as *const Instance<Mock>));
            assert_eq!(setup_experiment::<Mock>(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            free_instance::<Mock>(c);
            assert!(!registry::is_live(c as *const Instance<Mock>));
            // The stale pointer is refused by every kind of function.
            assert_eq!(enter_initialization_mode::<Mock>(c), fmi2Error);
            assert_eq!(do_step::<Mock>(c, 0.0, 0.1, 0), fmi2Error);
            let mut x = 0.0;
            assert_eq!(get_real::<Mock>(c, &10, 1, &mut x), fmi2Error);
            assert_eq!(reset::<Mock>(c), fmi2Error);
            // A second free is a no-op, not a double free.
            free_instance::<Mock>(c);
            // Memory that never was an instance (all bits set, not zero).
            let mut junk = [u64::MAX; 64];
            let j = junk.as_mut_ptr() as fmi2Component;
            assert_eq!(reset::<Mock>(j), fmi2Error);
            assert_eq!(do_step::<Mock>(j, 0.0, 0.1, 0), fmi2Error);
            free_instance::<Mock>(j);
            assert_eq!(junk, [u64::MAX; 64], "the made-up component was not written to");
        }
    }

    #[test]
    fn instances_are_keyed_by_model_type() {
        let cb = callbacks();
        unsafe {
            let c = new_instance(&cb);
            assert!(registry::is_live(c as *const Instance<Mock>));
            // The same address is not a live instance of another type.
            assert!(!registry::is_live(c as *const u8));
            free_instance::<Mock>(c);
        }
    }
}

/// Start values from the resources folder (a calibrated FMU): the file's
/// checks, and fmi2Instantiate / fmi2Reset with it (crate::start_values).
mod start_value_files {
    use super::Mock;
    use crate::ffi::*;
    use crate::model::Model;
    use crate::start_values::{canonical, parse, values_guid, FILE_NAME};
    use crate::types::*;
    use fmi2_description::Value;
    use std::ffi::{c_char, c_void, CStr, CString};
    use std::sync::Mutex;

    /// A GUID no set of values gives: the files whose values are refused first.
    const CAL: &str = "{calibrated-mock}";

    fn with_guid(guid: &str, body: &str) -> String {
        format!(
            "# test\nformat = \"tvharness-start-values/1\"\nguid = \"{guid}\"\nbase_guid = \"{}\"\n\n[start_values]\n{body}",
            <Mock as Model>::GUID
        )
    }

    fn file(body: &str) -> String {
        with_guid(CAL, body)
    }

    /// The GUID of Mock's binary with these values (the rule export-fmu applies).
    fn guid_of(values: &[(&str, Value)]) -> String {
        let vars: Vec<_> = values
            .iter()
            .map(|(n, v)| (<Mock as Model>::INFO.variables.iter().find(|x| x.name == *n).unwrap(), *v))
            .collect();
        values_guid(<Mock as Model>::GUID, &vars)
    }

    /// A file with the GUID its values give.
    fn good(body: &str, values: &[(&str, Value)]) -> (String, String) {
        let g = guid_of(values);
        (with_guid(&g, body), g)
    }

    #[test]
    fn a_good_file_gives_typed_checked_values() {
        let want = [("k", Value::Real(1.5)), ("r", Value::Real(2.0)), ("solver", Value::Integer(0)), ("flag", Value::Boolean(false))];
        let (text, g) = good("k = 1.5   # a comment\nr = 2\nsolver = 0\nflag = false\n", &want);
        let sv = parse::<Mock>(&text).unwrap();
        assert_eq!(sv.guid, g);
        let got: Vec<(&str, Value)> = sv.values.iter().map(|(v, x)| (v.name, *x)).collect();
        assert_eq!(got, want.to_vec());
        assert!(parse::<Mock>(&good("", &[]).0).unwrap().values.is_empty());
    }

    #[test]
    fn the_guid_covers_every_value_to_the_last_bit() {
        let values = [("k", Value::Real(1.5)), ("solver", Value::Integer(0))];
        let (text, g) = good("k = 1.5\nsolver = 0\n", &values);
        assert!(parse::<Mock>(&text).is_ok());
        // the canonical text: sorted, exact bits; the order in the file does not matter
        let k = <Mock as Model>::INFO.variables.iter().find(|x| x.name == "k").unwrap();
        assert_eq!(canonical(&[(k, Value::Real(1.5))]), "k=r:3ff8000000000000\n");
        assert!(parse::<Mock>(&with_guid(&g, "solver = 0\nk = 1.5\n")).is_ok());
        assert!(parse::<Mock>(&with_guid(&g, "solver = 0\nk = 1.50\n")).is_ok(), "the same number, written otherwise");
        for (edited, why) in [
            ("k = 1.6\nsolver = 0\n", "an edited value"),
            ("k = 1.5000000000000002\nsolver = 0\n", "one bit"),
            ("k = 1.5\nsolver = 1\n", "an edited Integer"),
            ("k = 1.5\n", "a value removed"),
            ("k = 1.5\nsolver = 0\nflag = true\n", "a value added"),
        ] {
            let e = parse::<Mock>(&with_guid(&g, edited)).unwrap_err();
            assert!(e.contains("its values give the GUID") && e.contains(&g), "{why}: {e}");
        }
        // another binary's namespace gives another GUID for the same values
        let vars = [(k, Value::Real(1.5))];
        assert_ne!(values_guid("{other}", &vars), values_guid(<Mock as Model>::GUID, &vars));
    }

    #[test]
    fn every_bad_file_is_refused_with_its_line() {
        let cases: &[(&str, &str)] = &[
            ("nosuch = 1.0\n", "line 7: this binary has no variable \"nosuch\""),
            ("X = 1.0\n", "line 7: X is not a parameter"),
            ("omega_L = 1.0\n", "line 7: omega_L is not a parameter"),
            ("k = 5.0\n", "line 7: k = 5.0 is outside its declared range [0.5, 2.0]"),
            ("solver = 0.5\n", "line 7: solver is a Integer parameter"),
            ("solver = 7\n", "line 7: solver = 7 is outside its declared range"),
            ("flag = 1\n", "line 7: flag is a Boolean parameter"),
            ("k = 1.0\nk = 1.1\n", "line 8: k given twice"),
            ("k = inf\n", "line 7: \"inf\" is not a number"),
            ("k = nan\n", "line 7: \"nan\" is not a number"),
            ("k = 1_0\n", "line 7: \"1_0\" is not a number"),
            ("k = \"1.0\n", "line 7: a string without its closing quote"),
            ("k =\n", "line 7: a key without a value"),
            ("k 1.0\n", "line 7: expected key = value"),
            ("[other]\n", "line 7: unknown table [other]"),
            ("[start_values]\n", "line 7: [start_values] given twice"),
        ];
        for (body, want) in cases {
            let e = parse::<Mock>(&file(body)).unwrap_err();
            assert!(e.contains(want), "{body:?}: {e:?} lacks {want:?}");
        }
        let base = <Mock as Model>::GUID;
        let heads: &[(String, &str)] = &[
            (format!("guid = \"{CAL}\"\nbase_guid = \"{base}\"\n"), "no format line"),
            (format!("format = \"x/1\"\nguid = \"{CAL}\"\nbase_guid = \"{base}\"\n"), "format is \"x/1\""),
            (format!("format = \"tvharness-start-values/1\"\nbase_guid = \"{base}\"\n"), "no guid"),
            (format!("format = \"tvharness-start-values/1\"\nguid = \"{CAL}\"\n"), "no base_guid"),
            (format!("format = \"tvharness-start-values/1\"\nguid = \"{CAL}\"\nbase_guid = \"{{other}}\"\n"),
             "written for the binary with GUID {other}"),
            (format!("format = \"tvharness-start-values/1\"\nguid = \"{base}\"\nbase_guid = \"{base}\"\n"),
             "its guid is the binary's own GUID"),
            (format!("format = \"tvharness-start-values/1\"\nguid = 3\n"), "line 2: guid must be a \"string\""),
            (format!("colour = \"red\"\n"), "line 1: unknown key \"colour\" before [start_values]"),
        ];
        for (text, want) in heads {
            let e = parse::<Mock>(text).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e:?} lacks {want:?}");
        }
    }

    static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());
    /// The two instance tests share LOG: one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

    unsafe extern "C" fn record(_: *mut c_void, _: *const c_char, _: fmi2Status, _: *const c_char, _: *const c_char, msg: *const c_char) {
        LOG.lock().unwrap().push(CStr::from_ptr(msg).to_string_lossy().into_owned());
    }
    type Fixed6 = unsafe extern "C" fn(*mut c_void, *const c_char, fmi2Status, *const c_char, *const c_char, *const c_char);

    fn callbacks() -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            // SAFETY: the layer always calls the logger with the format "%s" and one string.
            logger: Some(unsafe { std::mem::transmute::<Fixed6, fmi2CallbackLogger>(record) }),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }

    fn dir_with(name: &str, text: Option<&str>) -> (std::path::PathBuf, CString) {
        let d = std::env::temp_dir().join(format!("fmi2-start-values-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        if let Some(t) = text {
            std::fs::write(d.join(FILE_NAME), t).unwrap();
        }
        let uri = CString::new(format!("file://{}", d.display())).unwrap();
        (d, uri)
    }

    unsafe fn inst(guid: &str, uri: Option<&CString>, cb: &fmi2CallbackFunctions) -> fmi2Component {
        let g = CString::new(guid).unwrap();
        instantiate::<Mock>(c"sv".as_ptr(), 1, g.as_ptr(), uri.map_or(std::ptr::null(), |u| u.as_ptr()), cb, 0, 0, false)
    }

    fn k_of(c: fmi2Component) -> f64 {
        let mut x = f64::NAN;
        assert_eq!(unsafe { get_real::<Mock>(c, &101, 1, &mut x) }, fmi2Status::fmi2OK);
        x
    }

    #[test]
    fn a_calibrated_fmu_starts_and_resets_at_its_values_and_refuses_the_wrong_guid() {
        let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let cb = callbacks();
        let (text, cal) = good("k = 1.5\n", &[("k", Value::Real(1.5))]);
        let (d, uri) = dir_with("good", Some(&text));
        unsafe {
            let c = inst(&cal, Some(&uri), &cb);
            assert!(!c.is_null(), "{:?}", LOG.lock().unwrap());
            assert_eq!(k_of(c), 1.5, "the start value without any set-up call");
            assert_eq!(set_real::<Mock>(c, &101, 1, &0.75), fmi2Status::fmi2OK);
            assert_eq!(k_of(c), 0.75);
            assert_eq!(reset::<Mock>(c), fmi2Status::fmi2OK);
            assert_eq!(k_of(c), 1.5, "fmi2Reset goes back to the calibrated start value");
            free_instance::<Mock>(c);

            LOG.lock().unwrap().clear();
            assert!(inst(<Mock as Model>::GUID, Some(&uri), &cb).is_null(), "the binary's own GUID with the file");
            let log = LOG.lock().unwrap().join("\n");
            assert!(log.contains(&format!("does not match the GUID {cal:?} of the calibrated")), "{log}");
            drop(log);

            LOG.lock().unwrap().clear();
            assert!(inst(&cal, None, &cb).is_null(), "the calibrated GUID without a resource location");
            let log = LOG.lock().unwrap().join("\n");
            assert!(log.contains("also needs fmuResourceLocation"), "{log}");
        }
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_plain_fmu_is_unchanged_and_a_bad_file_refuses_the_instance() {
        let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let cb = callbacks();
        let (d, uri) = dir_with("plain", None);
        let (d2, bad) = dir_with("bad", Some(&file("k = 5.0\n")));
        unsafe {
            let c = inst(<Mock as Model>::GUID, Some(&uri), &cb);
            assert!(!c.is_null());
            assert_eq!(k_of(c), 1.0);
            free_instance::<Mock>(c);
            LOG.lock().unwrap().clear();
            assert!(inst(CAL, Some(&bad), &cb).is_null());
            let log = LOG.lock().unwrap().join("\n");
            assert!(log.contains("resources/start_values.toml: line 7: k = 5.0 is outside its declared range"), "{log}");
            drop(log);
            // a value edited after the export, within its range: refused, naming the file
            let cal = guid_of(&[("k", Value::Real(1.5))]);
            let (d3, edited) = dir_with("edited", Some(&with_guid(&cal, "k = 1.25\n")));
            LOG.lock().unwrap().clear();
            assert!(inst(&cal, Some(&edited), &cb).is_null());
            let log = LOG.lock().unwrap().join("\n");
            assert!(log.contains("resources/start_values.toml: its values give the GUID"), "{log}");
            let _ = std::fs::remove_dir_all(d3);
        }
        let _ = std::fs::remove_dir_all(d);
        let _ = std::fs::remove_dir_all(d2);
    }
}
