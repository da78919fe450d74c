//! The generic FMI 3.0 layer against a small mock model (no physics): the
//! state machine, the error policy, values of every FMI 3.0 type, the
//! layer's variables, FMU states, panics, logging, and (feature `xml`) the
//! FMI 3.0 rules on a table.

use crate::instance::{DiscreteUpdate, Instance, InstanceKind, MeHooks, Sink, StepResult};
use crate::state::{Interface, State};
use crate::types::{fmi3FMUState, fmi3Status::*};
use crate::vr as layer;
use fmi2::model::unknown_value_reference;
use fmi2::{CoSimulation, EventUpdate, Model, ModelError, ModelExchange, ModelResult};
use fmi2_description::{declare_variables, fmi_enum, BaseType, DefaultExperiment, ModelExchangeInfo, ModelInfo, Value, Variable};
use serde::{Deserialize, Serialize};

fmi_enum! {
    /// A switch of the mock.
    pub enum Mode {
        /// Off.
        Off = 0,
        /// On.
        On = 1,
    }
}

declare_variables! {
    inputs: pub struct MockInputs(input, continuous, default) {
        u: f64 = 0.0 => "u" @ U = 0, "input", min -1.0, max 1.0;
    }
    pose: pub struct MockState(output, continuous, calculated) {
        x: f64 => "x" @ X = 10, "state", depends [X0];
    }
    der: pub struct MockDer(local, continuous, calculated) {
        dx: f64 => "der(x)" @ DX = 11, "derivative", derivative_of X, depends [U, K];
    }
    params: pub struct MockParams(parameter, fixed, exact) {
        k: f64 = 1.0 => "k" @ K = 100, "gain", min 0.5, max 2.0;
        x0: f64 = 0.0 => "x0" @ X0 = 101, "start of x";
        n: i32 = 3 => "n" @ N = 200, "an integer", min 1, max 9;
        mode: Mode = Mode::On => "mode" @ MODE = 201, "an enumeration";
        flag: bool = true => "flag" @ FLAG = 300, "a boolean";
    }
    tunables: pub struct MockTunables(parameter, tunable, exact) {
        gain2: f64 = 1.0 => "gain2" @ GAIN2 = 400, "a tunable parameter", min 0.0, max 10.0;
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
    log_categories: &[("logEvents", ""), ("logStatusWarning", ""), ("logStatusError", ""), ("logAll", "")],
    default_experiment: DefaultExperiment { start_time: 0.0, stop_time: 1.0, tolerance: None, step_size: 0.1 },
    model_exchange: Some(ModelExchangeInfo { number_of_event_indicators: 1 }),
    provides_directional_derivative: true,
};

/// x' = k·u·gain2; an event indicator x − 0.5; u·h > 0.5 discards the step;
/// u = 0.13 panics in the step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Mock {
    t: f64,
    x: f64,
    inputs: MockInputs,
    params: MockParams,
    tunables: MockTunables,
    init: bool,
    events: u32,
}

impl Mock {
    fn vars<'a>(&'a self, s: &'a MockState, d: &'a MockDer) -> Vars<'a> {
        Vars { inputs: &self.inputs, pose: s, der: d, params: &self.params, tunables: &self.tunables }
    }
    fn get(&self, base: BaseType, v: u32) -> ModelResult<Value> {
        let (s, d) = (MockState { x: self.x }, MockDer { dx: self.xdot() });
        self.vars(&s, &d).get(base, v).ok_or_else(|| unknown_value_reference(base, v))
    }
    fn xdot(&self) -> f64 {
        self.params.k * self.inputs.u * self.tunables.gain2
    }
}

impl Model for Mock {
    const INFO: &'static ModelInfo = &INFO;
    const GUID: &'static str = "{mock-guid}";

    fn lookup(base: BaseType, vr: u32) -> Option<&'static Variable> {
        lookup(base, vr)
    }
    fn new() -> Self {
        Mock {
            t: 0.0,
            x: 0.0,
            inputs: MockInputs::default(),
            params: MockParams::default(),
            tunables: MockTunables::default(),
            init: false,
            events: 0,
        }
    }
    fn setup_experiment(&mut self, start: f64, _stop: Option<f64>, _tol: Option<f64>) {
        self.t = start;
    }
    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.x = self.params.x0;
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
        Ok(self.get(BaseType::Integer, v)?.as_integer().unwrap())
    }
    fn get_boolean(&mut self, v: u32) -> ModelResult<bool> {
        Ok(self.get(BaseType::Boolean, v)?.as_boolean().unwrap())
    }
    fn store(&mut self, var: &'static Variable, x: Value) -> ModelResult<()> {
        let (mut s, mut d) = (MockState::default(), MockDer::default());
        let mut w = VarsMut { inputs: &mut self.inputs, pose: &mut s, der: &mut d, params: &mut self.params, tunables: &mut self.tunables };
        w.set(var.kind.base_type(), var.value_reference, x).map_err(ModelError::Error)?;
        if var.value_reference == vr::X {
            self.x = s.x;
        }
        Ok(())
    }
    /// d der(x) / d u = k·gain2, d der(x) / d x = 0; x has no derivative as an output.
    fn directional_derivative(&mut self, unknowns: &[u32], knowns: &[u32], seed: &[f64], out: &mut [f64]) -> ModelResult<()> {
        for (o, &un) in out.iter_mut().zip(unknowns) {
            *o = knowns
                .iter()
                .zip(seed)
                .map(|(&k, &s)| if un == vr::DX && k == vr::U { self.params.k * self.tunables.gain2 * s } else if un == vr::X && k == vr::X { s } else { 0.0 })
                .sum();
        }
        Ok(())
    }
}

impl CoSimulation for Mock {
    fn do_step(&mut self, h: f64) -> ModelResult<()> {
        if self.inputs.u * h > 0.5 {
            return Err(ModelError::Discard("too fast".into()));
        }
        if self.inputs.u == 0.13 {
            panic!("unlucky input");
        }
        self.x += self.xdot() * h;
        self.t += h;
        Ok(())
    }
}

impl ModelExchange for Mock {
    fn start_model_exchange(&mut self) -> ModelResult<()> {
        Ok(())
    }
    fn set_time(&mut self, t: f64) {
        self.t = t;
    }
    fn continuous_states(&self, x: &mut [f64]) {
        x[0] = self.x;
    }
    fn set_continuous_states(&mut self, x: &[f64]) -> ModelResult<()> {
        self.x = x[0];
        Ok(())
    }
    fn derivatives(&mut self, dx: &mut [f64]) -> ModelResult<()> {
        dx[0] = self.xdot();
        Ok(())
    }
    fn event_indicators(&mut self, z: &mut [f64]) -> ModelResult<()> {
        z[0] = self.x - 0.5;
        Ok(())
    }
    fn new_discrete_states(&mut self) -> ModelResult<EventUpdate> {
        self.events += 1;
        Ok(EventUpdate::default())
    }
}

type I = Instance<Mock>;

const TOKEN: &str = "{mock-token}";

fn new(interface: Interface, event_mode_used: bool) -> I {
    I::new(Sink::Capture(Vec::new()), true, InstanceKind { interface, event_mode_used }, TOKEN, Some(MeHooks::of()))
}

fn cs() -> I {
    new(Interface::CoSimulation, false)
}

fn initialized(mut i: I) -> I {
    assert_eq!(i.enter_initialization_mode(None, 0.0, Some(10.0)), fmi3OK);
    assert_eq!(i.exit_initialization_mode(), fmi3OK);
    i
}

fn last_error(i: &I) -> String {
    i.captured().iter().rev().find(|r| r.status == fmi3Error).map(|r| r.message.clone()).unwrap_or_default()
}

fn get(i: &mut I, vrs: &[u32]) -> Vec<f64> {
    let mut out = vec![f64::NAN; vrs.len()];
    assert_eq!(i.get_float64(vrs, &mut out), fmi3OK, "{}", last_error(i));
    out
}

#[test]
fn an_error_leaves_the_instance_terminated_and_reset_recovers() {
    let mut i = cs();
    let mut r = StepResult::default();
    assert_eq!(i.do_step(0.0, 0.1, &mut r), fmi3Error);
    assert!(last_error(&i).contains("fmi3DoStep: Illegal call sequence (instance state is Instantiated)"), "{}", last_error(&i));
    assert_eq!(i.state, State::Terminated);
    assert_eq!(i.captured().last().unwrap().category, "logStatusError");
    assert_eq!(i.enter_initialization_mode(None, 0.0, None), fmi3Error);
    assert_eq!(get(&mut i, &[vr::X, vr::K]), [0.0, 1.0]);
    assert_eq!(i.reset(), fmi3OK);
    assert_eq!(i.state, State::Instantiated);
    let mut i = initialized(i);
    assert_eq!(i.state, State::StepMode);
    assert_eq!(i.do_step(0.0, 0.1, &mut r), fmi3OK);
    assert_eq!(r.last_successful_time, 0.1);
}

#[test]
fn initialization_checks_the_experiment() {
    let mut i = cs();
    assert_eq!(i.enter_initialization_mode(Some(0.0), 0.0, None), fmi3Warning);
    assert_eq!(i.setup.tolerance, None);
    assert_eq!(i.state, State::InitializationMode);
    let mut i = cs();
    assert_eq!(i.enter_initialization_mode(None, 1.0, Some(0.5)), fmi3Error);
    assert!(last_error(&i).contains("stopTime"));
    let mut i = cs();
    assert_eq!(i.enter_initialization_mode(None, f64::NAN, None), fmi3Error);
    let mut i = initialized(cs());
    let mut r = StepResult::default();
    assert_eq!(i.do_step(0.0, 11.0, &mut r), fmi3Error);
    assert!(last_error(&i).contains("stopTime"));
    let mut i = initialized(cs());
    assert_eq!(i.do_step(0.5, 0.1, &mut r), fmi3Error);
    assert!(last_error(&i).contains("differs from the instance time"));
}

#[test]
fn a_discard_stays_in_step_mode_and_a_panic_is_an_error() {
    let mut i = initialized(cs());
    assert_eq!(i.set_float64(&[vr::U], &[1.0]), fmi3OK);
    let mut r = StepResult::default();
    assert_eq!(i.do_step(0.0, 1.0, &mut r), fmi3Discard);
    assert_eq!((i.state, r.last_successful_time), (State::StepMode, 0.0));
    assert!(i.captured().iter().any(|m| m.status == fmi3Discard && m.message.contains("too fast")));
    assert_eq!(i.do_step(0.0, 0.25, &mut r), fmi3OK);
    assert_eq!(get(&mut i, &[vr::X]), [0.25]);
    assert_eq!(i.set_float64(&[vr::U], &[0.13]), fmi3OK);
    assert_eq!(i.do_step(0.25, 0.1, &mut r), fmi3Error);
    assert!(last_error(&i).contains("internal error (panic): unlucky input"));
    assert_eq!(i.state, State::Terminated);
}

#[test]
fn values_of_every_type() {
    let mut i = cs();
    let mut n = [0i32];
    assert_eq!(i.get_int32(&[vr::N], &mut n), fmi3OK);
    assert_eq!(n, [3]);
    let mut e = [0i64];
    assert_eq!(i.get_int64(&[vr::MODE], &mut e), fmi3OK);
    assert_eq!(e, [1]);
    assert_eq!(i.get_int32(&[vr::MODE], &mut n), fmi3Error);
    assert!(last_error(&i).contains("is the Enumeration mode"));
    let mut i = cs();
    assert_eq!(i.get_int64(&[vr::N], &mut e), fmi3Error);
    assert!(last_error(&i).contains("is the Int32 n"));
    let mut i = cs();
    assert_eq!(i.set_int64(&[vr::MODE], &[0]), fmi3OK);
    assert_eq!(i.model.params.mode, Mode::Off);
    assert_eq!(i.set_int64(&[vr::MODE], &[2]), fmi3Error);
    let mut i = cs();
    assert_eq!(i.set_int32(&[vr::N], &[10]), fmi3Error);
    assert!(last_error(&i).contains("outside its declared range [1, 9]"));
    let mut i = cs();
    let mut b = [9u8];
    assert_eq!(i.get_boolean(&[vr::FLAG], &mut b), fmi3OK);
    assert_eq!(b, [1]);
    assert_eq!(i.set_boolean(&[vr::FLAG], &[0]), fmi3OK);
    assert!(!i.model.params.flag);
    // All or nothing.
    assert_eq!(i.set_float64(&[vr::K, vr::K], &[1.5, 3.0]), fmi3Error);
    assert_eq!(i.model.params.k, 1.0);
    // Layer variables and nValues.
    let mut i = initialized(cs());
    assert_eq!(get(&mut i, &[layer::TIME, vr::X, layer::FIRST_EVENT_INDICATOR]), [0.0, 0.0, -0.5]);
    let mut two = [0.0; 2];
    assert_eq!(i.get_float64(&[vr::X], &mut two), fmi3Error);
    assert!(last_error(&i).contains("nValues = 2"));
    let mut i = cs();
    assert_eq!(i.get_none(crate::instance::Ty::Float32, &[], 0), fmi3OK);
    assert_eq!(i.get_none(crate::instance::Ty::UInt8, &[vr::X], 1), fmi3Error);
    assert!(last_error(&i).contains("no UInt8 variable"));
}

#[test]
fn which_variables_may_be_set_when() {
    // Step Mode: inputs and tunable parameters; fixed parameters no more.
    let mut i = initialized(cs());
    assert_eq!(i.set_float64(&[vr::U, vr::GAIN2], &[0.2, 2.0]), fmi3OK);
    assert_eq!(i.set_float64(&[vr::K], &[1.5]), fmi3Error);
    assert!(last_error(&i).contains("fixed parameter"));
    // Model Exchange Continuous-Time Mode: continuous inputs and states only.
    let mut i = initialized(new(Interface::ModelExchange, false));
    assert_eq!(i.state, State::EventMode);
    assert_eq!(i.enter_continuous_time_mode(), fmi3OK);
    assert_eq!(i.set_float64(&[vr::U, vr::X], &[0.5, 0.3]), fmi3OK);
    assert_eq!(i.model.x, 0.3);
    assert_eq!(i.set_float64(&[vr::GAIN2], &[2.0]), fmi3Error);
    assert!(last_error(&i).contains("cannot be set in ContinuousTimeMode"));
    // In Co-Simulation a state is an output.
    let mut i = initialized(cs());
    assert_eq!(i.set_float64(&[vr::X], &[1.0]), fmi3Error);
}

#[test]
fn model_exchange_cycle_and_events() {
    let mut i = initialized(new(Interface::ModelExchange, false));
    let mut u = DiscreteUpdate { discrete_states_need_update: true, ..Default::default() };
    assert_eq!(i.update_discrete_states(&mut u), fmi3OK);
    assert_eq!(u, DiscreteUpdate::default());
    assert_eq!(i.model.events, 1);
    assert_eq!(i.enter_continuous_time_mode(), fmi3OK);
    assert_eq!(i.set_time(0.5), fmi3OK);
    assert_eq!(i.set_continuous_states(&[0.7]), fmi3OK);
    let mut z = [0.0];
    assert_eq!(i.get_event_indicators(&mut z), fmi3OK);
    assert!((z[0] - 0.2).abs() < 1e-15);
    assert_eq!(get(&mut i, &[layer::FIRST_EVENT_INDICATOR, layer::TIME]), [z[0], 0.5]);
    let (mut enter, mut term) = (1, 1);
    assert_eq!(i.completed_integrator_step(&mut enter, &mut term), fmi3OK);
    assert_eq!((enter, term), (0, 0));
    assert_eq!(i.enter_event_mode(), fmi3OK);
    assert_eq!(i.state, State::EventMode);
    assert_eq!(i.set_continuous_states(&[0.0]), fmi3Error);
    assert!(last_error(&i).contains("Illegal call sequence"));
    let mut i = initialized(new(Interface::ModelExchange, false));
    assert_eq!(i.enter_continuous_time_mode(), fmi3OK);
    assert_eq!(i.set_continuous_states(&[f64::NAN]), fmi3Error);
    let mut i = initialized(new(Interface::ModelExchange, false));
    let mut x = [0.0; 2];
    assert_eq!(i.get_continuous_states(&mut x), fmi3Error);
    assert!(last_error(&i).contains("1 continuous states"));
}

#[test]
fn directional_and_adjoint_derivatives() {
    let mut i = initialized(new(Interface::ModelExchange, false));
    assert_eq!(i.set_float64(&[vr::GAIN2], &[3.0]), fmi3OK);
    let mut s = [0.0];
    assert_eq!(i.get_directional_derivative(&[vr::DX], &[vr::U], &[2.0], &mut s), fmi3OK);
    assert_eq!(s, [6.0]);
    // Adjoint: sᵀ = seedᵀ J with J = [[3, 0], [0, 1]] over (der(x), x) × (u, x).
    let mut a = [0.0; 2];
    assert_eq!(i.get_adjoint_derivative(&[vr::DX, vr::X], &[vr::U, vr::X], &[2.0, 5.0], &mut a), fmi3OK);
    assert_eq!(a, [6.0, 5.0]);
    assert_eq!(i.get_adjoint_derivative(&[vr::DX], &[vr::K], &[1.0], &mut s), fmi3Error);
    assert!(last_error(&i).contains("not an input or a continuous state"));
    let mut i = initialized(new(Interface::ModelExchange, false));
    assert_eq!(i.get_directional_derivative(&[vr::DX], &[vr::U], &[f64::NAN], &mut s), fmi3Error);
    let mut i = cs();
    assert_eq!(i.get_directional_derivative(&[vr::DX], &[vr::U], &[1.0], &mut s), fmi3Error);
    assert!(last_error(&i).contains("Illegal call sequence"));
}

#[test]
fn co_simulation_event_mode() {
    let mut i = initialized(new(Interface::CoSimulation, true));
    assert_eq!(i.state, State::EventMode);
    let mut u = DiscreteUpdate::default();
    assert_eq!(i.update_discrete_states(&mut u), fmi3OK);
    assert_eq!(i.model.events, 0, "Co-Simulation's event mode does not call the Model Exchange update");
    assert_eq!(i.enter_continuous_time_mode(), fmi3Error);
    let mut i = initialized(new(Interface::CoSimulation, true));
    assert_eq!(i.enter_step_mode(), fmi3OK);
    let mut r = StepResult::default();
    assert_eq!(i.do_step(0.0, 0.1, &mut r), fmi3OK);
    assert_eq!(i.enter_event_mode(), fmi3OK);
    assert_eq!(i.enter_step_mode(), fmi3OK);
}

#[test]
fn fmu_states_restore_the_machine_state() {
    let mut i = initialized(cs());
    assert_eq!(i.set_float64(&[vr::U], &[0.2]), fmi3OK);
    let mut s: fmi3FMUState = std::ptr::null_mut();
    unsafe {
        assert_eq!(i.get_fmu_state(&mut s), fmi3OK);
        let mut r = StepResult::default();
        assert_eq!(i.do_step(0.0, 0.5, &mut r), fmi3OK);
        assert_eq!(i.terminate(), fmi3OK);
        assert_eq!(i.set_fmu_state(s), fmi3OK);
        assert_eq!((i.state, i.model.t), (State::StepMode, 0.0));
        let mut n = 0;
        assert_eq!(i.serialized_fmu_state_size(s, &mut n), fmi3OK);
        let mut blob = vec![0u8; n];
        assert_eq!(i.serialize_fmu_state(s, blob.as_mut_ptr(), n), fmi3OK);
        let mut j = initialized(cs());
        let mut s2: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(j.deserialize_fmu_state(&blob, &mut s2), fmi3OK);
        assert_eq!(j.set_fmu_state(s2), fmi3OK);
        assert_eq!(j.model, i.model);
        // A blob of a Co-Simulation instance with Event Mode is another kind of instance.
        let mut k = new(Interface::CoSimulation, true);
        let mut s3: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(k.deserialize_fmu_state(&blob, &mut s3), fmi3Error);
        assert!(last_error(&k).contains("this instance is Co-Simulation with Event Mode"), "{}", last_error(&k));
        assert_eq!(i.fmu_states_live(), 1);
        assert_eq!(i.free_fmu_state(&mut s), fmi3OK);
        assert_eq!(i.fmu_states_live(), 0);
        assert_eq!(i.set_fmu_state(s), fmi3Error);
    }
}

#[test]
fn logging_follows_logging_on_and_escapes_hashes() {
    let mut i = I::new(Sink::Capture(Vec::new()), false, InstanceKind { interface: Interface::CoSimulation, event_mode_used: false }, TOKEN, Some(MeHooks::of()));
    assert_eq!(i.exit_initialization_mode(), fmi3Error);
    assert!(i.captured().is_empty());
    assert_eq!(i.set_debug_logging(true, &["logStatusError"]), fmi3OK);
    assert_eq!(i.exit_initialization_mode(), fmi3Error);
    assert_eq!(i.captured().len(), 1);
    assert_eq!(i.set_debug_logging(true, &["nope"]), fmi3Error);
    assert_eq!(crate::instance::escape_hashes("a #1# b"), "a ##1## b");
}

#[test]
fn reserved_value_references_are_checked() {
    assert!(layer::reserved_value_references_free(&INFO));
    assert_eq!(layer::special_of(&INFO, layer::TIME), Some(layer::Special::Time));
    assert_eq!(layer::special_of(&INFO, layer::FIRST_EVENT_INDICATOR), Some(layer::Special::EventIndicator(0)));
    assert_eq!(layer::special_of(&INFO, layer::FIRST_EVENT_INDICATOR + 1), None);
    static BAD: [Variable; 1] = [Variable { value_reference: layer::TIME, ..var::U }];
    let bad = ModelInfo { variables: &BAD, ..INFO };
    assert!(!layer::reserved_value_references_free(&bad));
}

#[cfg(feature = "xml")]
mod xml {
    use super::*;
    use crate::xml::{check_rules, ModelDescription};

    #[test]
    fn the_mock_follows_the_rules_and_its_xml_has_the_fmi3_elements() {
        let d = ModelDescription::new(&INFO);
        assert_eq!(check_rules(&d), Vec::<String>::new());
        let x = d.xml();
        for s in [
            "fmiVersion=\"3.0\"",
            "<Float64 name=\"time\" valueReference=\"1000000\"",
            "causality=\"independent\"",
            "<Enumeration name=\"mode\" valueReference=\"201\"",
            "declaredType=\"Mode\"",
            "<EnumerationType name=\"Mode\">",
            "<Item name=\"Off\" value=\"0\" description=\"Off.\"/>",
            "<Int32 name=\"n\" valueReference=\"200\"",
            "<Boolean name=\"flag\"",
            "derivative=\"10\"",
            "<Output valueReference=\"10\" dependencies=\"10\"/>",
            "<ContinuousStateDerivative valueReference=\"11\" dependencies=\"0 100\"/>",
            "<InitialUnknown valueReference=\"10\" dependencies=\"101\"/>",
            "<EventIndicator valueReference=\"1000001\"/>",
            "providesAdjointDerivatives=\"true\"",
            "hasEventMode=\"true\"",
            "providesAdjointDerivatives=\"true\" needsCompletedIntegratorStep=\"true\"/>",
        ] {
            assert!(x.contains(s), "{s} missing in\n{x}");
        }
        assert!(!x.contains("=\"false\""), "only the flags that are true");
        // The token follows the content.
        let t = d.instantiation_token();
        assert!(x.contains(&format!("instantiationToken=\"{t}\"")));
        let mut d2 = d.clone();
        d2.md.description = "another";
        assert_ne!(d2.instantiation_token(), t);
    }

    #[test]
    fn violations_are_reported() {
        static BAD: [Variable; 3] = [
            Variable { name: "time", ..var::U },
            Variable { value_reference: 1000001, ..var::K },
            Variable { kind: fmi2_description::Kind::Integer { start: Some(5), min: None, max: None }, ..var::MODE },
        ];
        let d = ModelDescription::new(&ModelInfo { variables: &BAD, ..INFO });
        let e = check_rules(&d).join("\n");
        assert!(e.contains("time: the FMI 3.0 layer declares a variable of this name"), "{e}");
        assert!(e.contains("value reference of the FMI 3.0 layer"), "{e}");
        assert!(e.contains("mode: start 5 is not an item of Mode"), "{e}");
        let d = ModelDescription::new(&ModelInfo { model_exchange: None, ..INFO });
        assert!(check_rules(&d).join("\n").contains("must declare it"));
    }
}
