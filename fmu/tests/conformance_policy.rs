//! The FMU's policies of issue 8 ("FMU policy"), through the exported C
//! functions as an importer calls them:
//!
//! - a solver failure is fmi2Discard: the instance stays usable, its state
//!   unchanged, fmi2LastSuccessfulTime right; a smaller step, SetFMUstate,
//!   Reset or Terminate continue;
//! - a communication step below 1e-17 s with the default solver is taken as
//!   solver 0 takes it;
//! - stale (freed) and made-up component pointers are fmi2Error without a
//!   read of their memory (valgrind runs this binary: tests/sanitize);
//! - no output is non-finite with fmi2OK (an output that cannot be computed
//!   from invalid parameters in initialization mode is an error naming it);
//! - a serialized FMU state cannot carry an instance state the standard
//!   forbids restoring (Fatal, StepInProgress, StepCanceled), even with a
//!   valid checksum, and Reset works afterwards;
//! - parameters outside their declared min/max are refused by fmi2SetReal /
//!   fmi2SetInteger with a message naming the variable and its range.

#[path = "conformance_ffi.rs"]
mod ffi;

use ffi::*;
use model_description::{vr, Causality, Kind, VARIABLES};
use std::ffi::c_char;
use tracked_vehicle::fmi2::serial;
use tracked_vehicle::fmi2::state::{Interface, State};
use tracked_vehicle::model::TrackedVehicle;

fn errors(inst: &Instance) -> Vec<String> {
    inst.env.take().into_iter().filter(|m| m.status == ERROR).map(|m| m.text).collect()
}

fn last_successful_time(inst: &Instance) -> f64 {
    let mut t = f64::NAN;
    assert_eq!(unsafe { fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, &mut t) }, OK);
    t
}

fn set_int(inst: &Instance, v: u32, x: i32) -> fmi2Status {
    unsafe { fmi2SetInteger(inst.c, &v, 1, &x) }
}

/// An instance with solver 0 at its smallest step (h = 1e-7 s): a long
/// communication step needs more internal steps than the solver accepts in
/// one call, a failure of the step, not of the instance.
fn fine_fixed_step() -> Instance {
    let mut inst = Instance::new("discard", true);
    unsafe {
        assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
    }
    assert_eq!(set_int(&inst, vr::SOLVER, 0), OK);
    assert_eq!(inst.set_real(vr::H, 1e-7), OK);
    unsafe { assert_eq!(fmi2ExitInitializationMode(inst.c), OK) };
    assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
    assert_eq!(inst.set_real(vr::OMEGA_R, 2.0), OK);
    assert_eq!(inst.do_step(0.0, 1e-3), OK);
    inst.env.take();
    inst
}

#[test]
fn a_solver_failure_is_a_discard_and_the_instance_stays_usable() {
    let outs = output_vrs();
    let mut inst = fine_fixed_step();
    let before = inst.get_reals(&outs);
    // 10 s at h = 1e-7 s: 1e8 internal steps, above the per-call limit.
    assert_eq!(inst.do_step(1e-3, 10.0), DISCARD);
    let log = inst.env.take();
    assert!(
        log.iter().any(|m| m.status == DISCARD && m.category == "logStatusWarning" && m.text.contains("discarded")),
        "{log:?}"
    );
    assert!(log.iter().all(|m| m.status != ERROR), "{log:?}");
    // State unchanged, last successful time = the start of the failed step.
    assert_eq!(inst.get_reals(&outs), before);
    assert_eq!(last_successful_time(&inst), 1e-3);
    let mut terminated = 1;
    assert_eq!(unsafe { fmi2GetBooleanStatus(inst.c, TERMINATED, &mut terminated) }, OK);
    assert_eq!(terminated, 0);
    // Setting inputs is not allowed in StepFailed (the standard's table) ...
    assert_eq!(inst.set_real(vr::OMEGA_L, 1.0), ERROR);
    assert!(errors(&inst).iter().any(|m| m.contains("Illegal call sequence (instance state is StepFailed)")));
    // ... so start again: a retry with a smaller step from the same point.
    let mut inst = fine_fixed_step();
    assert_eq!(inst.do_step(1e-3, 10.0), DISCARD);
    assert_eq!(inst.do_step(1e-3, 1e-3), OK);
    assert_eq!(last_successful_time(&inst), 2e-3);
    // Back in StepComplete: inputs can be set again.
    assert_eq!(inst.set_real(vr::OMEGA_L, 1.0), OK);
    // The same trajectory as an instance that never failed.
    let mut clean = fine_fixed_step();
    assert_eq!(clean.do_step(1e-3, 1e-3), OK);
    assert_eq!(clean.set_real(vr::OMEGA_L, 1.0), OK);
    assert_eq!(inst.get_reals(&outs), clean.get_reals(&outs));
}

#[test]
fn after_a_discard_set_fmu_state_reset_and_terminate_work() {
    unsafe {
        let mut inst = fine_fixed_step();
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
        assert_eq!(inst.do_step(1e-3, 10.0), DISCARD);
        assert_eq!(fmi2SetFMUstate(inst.c, s), OK);
        assert_eq!(inst.set_real(vr::OMEGA_R, 3.0), OK, "restored to StepComplete");
        assert_eq!(inst.do_step(1e-3, 2e-3), OK);
        assert_eq!(fmi2FreeFMUstate(inst.c, &mut s), OK);

        let mut inst = fine_fixed_step();
        assert_eq!(inst.do_step(1e-3, 10.0), DISCARD);
        assert_eq!(fmi2Terminate(inst.c), OK);

        let mut inst = fine_fixed_step();
        assert_eq!(inst.do_step(1e-3, 10.0), DISCARD);
        assert_eq!(fmi2Reset(inst.c), OK);
        assert_eq!(clean_run(&mut inst), clean_run(&mut Instance::new("fresh", false)));
    }
}

/// Issue 8: with the default solver a step below 1e-17 s was an error that
/// ended the instance (step-size underflow) while solver 0 took it.
#[test]
fn vanishing_steps_are_taken_by_both_solvers() {
    let outs = output_vrs();
    let run = |solver: i32| {
        let mut inst = Instance::new("tiny", true);
        unsafe {
            assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
            assert_eq!(set_int(&inst, vr::SOLVER, solver), OK);
            assert_eq!(fmi2ExitInitializationMode(inst.c), OK);
        }
        assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
        assert_eq!(inst.set_real(vr::OMEGA_R, 2.0), OK);
        let mut t = 0.0;
        for h in [1e-18, 1e-20, 5e-324, 1e-16, 1e-3] {
            assert_eq!(inst.do_step(t, h), OK, "solver {solver}, h = {h:e}: {:?}", inst.env.take());
            t += h;
        }
        assert_eq!(last_successful_time(&inst), t);
        inst.get_reals(&outs)
    };
    let (fixed, default) = (run(0), run(1));
    assert!(fixed.iter().chain(&default).all(|x| x.is_finite()));
    // After 1 ms the two solvers agree to their accuracy.
    for (a, b) in fixed.iter().zip(&default) {
        assert!((a - b).abs() <= 1e-6 * (1.0 + a.abs()), "{a} vs {b}");
    }
}

#[test]
fn stale_and_made_up_components_are_errors_without_a_read() {
    let mut inst = Instance::new("stale", false);
    inst.setup_and_init(0.0);
    let c = inst.c;
    unsafe { fmi2FreeInstance(c) };
    inst.c = std::ptr::null_mut();
    // Every kind of function refuses the freed pointer (valgrind would
    // report any read of the freed instance).
    let mut x = 0.0;
    let mut n = 0;
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let v = vr::X;
    let h = 0.1;
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!(fmi2EnterInitializationMode(c), ERROR);
        assert_eq!(fmi2ExitInitializationMode(c), ERROR);
        assert_eq!(fmi2DoStep(c, 0.0, h, 0), ERROR);
        assert_eq!(fmi2GetReal(c, &v, 1, &mut x), ERROR);
        assert_eq!(fmi2SetReal(c, &vr::OMEGA_L, 1, &h), ERROR);
        assert_eq!(fmi2GetInteger(c, &vr::SOLVER, 1, &mut n), ERROR);
        assert_eq!(fmi2GetFMUstate(c, &mut s), ERROR);
        assert_eq!(fmi2SetDebugLogging(c, 1, 0, std::ptr::null()), ERROR);
        assert_eq!(fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, &mut x), ERROR);
        assert_eq!(fmi2Terminate(c), ERROR);
        assert_eq!(fmi2Reset(c), ERROR);
        fmi2FreeInstance(c); // a second free is a no-op
    }
    assert!(s.is_null());
    // A pointer that never was an instance: refused, its memory untouched.
    let mut junk = vec![0xa5u8; 4096];
    let j = junk.as_mut_ptr() as fmi2Component;
    unsafe {
        assert_eq!(fmi2Reset(j), ERROR);
        assert_eq!(fmi2DoStep(j, 0.0, h, 0), ERROR);
        assert_eq!(fmi2GetReal(j, &v, 1, &mut x), ERROR);
        fmi2FreeInstance(j);
    }
    assert!(junk.iter().all(|&b| b == 0xa5));
    // Other instances are not affected.
    let mut other = Instance::new("other", false);
    assert_eq!(clean_run(&mut other), clean_run(&mut Instance::new("fresh", false)));
}

/// Issue 8: in initialization mode with an invalid parameter the outputs
/// read -inf/NaN with fmi2OK.
#[test]
fn no_output_is_non_finite_with_ok() {
    let mut inst = Instance::new("init", true);
    unsafe {
        assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
    }
    // mu_y = 0 is inside the declared range [0, 5] but leaves no lateral
    // resistance: the signals cannot be computed.
    assert_eq!(inst.set_real(vr::MU_Y, 0.0), OK);
    let mut x = [0.0; 2];
    // The pose follows the parameters and is fine ...
    assert_eq!(unsafe { fmi2GetReal(inst.c, [vr::X, vr::VX].as_ptr(), 2, x.as_mut_ptr()) }, OK);
    assert_eq!(x, [0.0, 0.228]);
    // ... a signal is an error that names it and the reason.
    let mut ay = 0.0;
    assert_eq!(unsafe { fmi2GetReal(inst.c, &vr::AY, 1, &mut ay) }, ERROR);
    let e = errors(&inst);
    assert!(e.iter().any(|m| m.contains("output ay cannot be computed") && m.contains("mu_y")), "{e:?}");
    // Every output of every state of a clean run is finite (checked by
    // get_reals' OK), and with valid parameters in initialization mode too.
    let inst = Instance::new("init-ok", false);
    unsafe {
        assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
    }
    assert!(inst.get_reals(&output_vrs()).iter().all(|x| x.is_finite()));
}

/// Issue 8: a blob edited to say "Fatal" with the checksum recomputed was
/// accepted, and then even fmi2Reset was refused.
#[test]
fn serialized_states_cannot_carry_a_forbidden_instance_state() {
    let mut inst = Instance::new("blob", true);
    inst.setup_and_init(0.0);
    assert_eq!(inst.do_step(0.0, 0.05), OK);
    let blob = unsafe {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
        let mut n = 0;
        assert_eq!(fmi2SerializedFMUstateSize(inst.c, s, &mut n), OK);
        let mut b = vec![0 as c_char; n];
        assert_eq!(fmi2SerializeFMUstate(inst.c, s, b.as_mut_ptr(), n), OK);
        assert_eq!(fmi2FreeFMUstate(inst.c, &mut s), OK);
        b.iter().map(|&x| x as u8).collect::<Vec<u8>>()
    };
    let decoded: serial::InstanceState<TrackedVehicle> =
        serial::open_as(serial::STATE_MAGIC, tracked_vehicle::GUID, &blob).expect("our own blob");
    assert_eq!(decoded.state, State::StepComplete.code());
    for forbidden in [State::Fatal, State::StepInProgress, State::StepCanceled] {
        let mut edited = Vec::new();
        serial::encode_instance(tracked_vehicle::GUID, forbidden, Interface::CoSimulation, &decoded.setup, &decoded.model, &mut edited);
        let mut out: fmi2FMUstate = std::ptr::null_mut();
        let s = unsafe { fmi2DeSerializeFMUstate(inst.c, edited.as_ptr() as *const c_char, edited.len(), &mut out) };
        assert_eq!(s, ERROR, "{forbidden}");
        assert!(out.is_null());
        let e = errors(&inst);
        assert!(e.iter().any(|m| m.contains(&format!("instance state {forbidden}, which cannot be restored"))), "{e:?}");
        // Reset is the way out, and the instance is as good as new.
        assert_eq!(unsafe { fmi2Reset(inst.c) }, OK);
        assert_eq!(clean_run(&mut inst), clean_run(&mut Instance::new("fresh", false)));
    }
    // A Model Exchange state in a Co-Simulation blob, and a Model Exchange
    // blob given to a Co-Simulation instance: refused.
    for (st, interface, what) in [
        (State::EventMode, Interface::CoSimulation, "inconsistent"),
        (State::EventMode, Interface::ModelExchange, "of a Model Exchange instance"),
    ] {
        let mut edited = Vec::new();
        serial::encode_instance(tracked_vehicle::GUID, st, interface, &decoded.setup, &decoded.model, &mut edited);
        let mut out: fmi2FMUstate = std::ptr::null_mut();
        let s = unsafe { fmi2DeSerializeFMUstate(inst.c, edited.as_ptr() as *const c_char, edited.len(), &mut out) };
        assert_eq!(s, ERROR);
        let e = errors(&inst);
        assert!(e.iter().any(|m| m.contains(what)), "{e:?}");
        assert_eq!(unsafe { fmi2Reset(inst.c) }, OK);
    }
    // An initialized model in a state that says "not initialized yet": refused too.
    let mut edited = Vec::new();
    serial::encode_instance(tracked_vehicle::GUID, State::Instantiated, Interface::CoSimulation, &decoded.setup, &decoded.model, &mut edited);
    let mut out: fmi2FMUstate = std::ptr::null_mut();
    let s = unsafe { fmi2DeSerializeFMUstate(inst.c, edited.as_ptr() as *const c_char, edited.len(), &mut out) };
    assert_eq!(s, ERROR);
    assert!(errors(&inst).iter().any(|m| m.contains("inconsistent")));
    // A parameter outside its declared range, checksum recomputed: refused.
    unsafe { assert_eq!(fmi2Reset(inst.c), OK) };
    let mut model = decoded.model.clone();
    model.params.k = 1e-9;
    let mut edited = Vec::new();
    serial::encode_instance(tracked_vehicle::GUID, State::StepComplete, Interface::CoSimulation, &decoded.setup, &model, &mut edited);
    let s = unsafe { fmi2DeSerializeFMUstate(inst.c, edited.as_ptr() as *const c_char, edited.len(), &mut out) };
    assert_eq!(s, ERROR);
    assert!(errors(&inst).iter().any(|m| m.contains("k = 1e-9 is outside its declared range")));
}

type Setter = Box<dyn Fn(&Instance) -> fmi2Status>;

/// Issue 8: `k` below its declared minimum was accepted (and ran 0.5 s per
/// 10-ms step). Every Real and Integer parameter just outside its declared
/// range is refused by the setter, in Instantiated and in initialization
/// mode, with the FMU's message naming the variable and its range; nothing
/// of the call is applied.
#[test]
fn parameters_outside_their_range_are_refused_at_set_time() {
    let mut refused = 0;
    for v in VARIABLES.iter().filter(|v| v.causality == Causality::Parameter) {
        for init_mode in [false, true] {
            let bad: Vec<(String, Setter)> = match v.kind {
                Kind::Real { min, max, .. } => [min.map(|m| m - 0.5 * m.abs().max(1e-3)), max.map(|m| m + 0.5 * m.abs().max(1e-3))]
                    .into_iter()
                    .flatten()
                    .map(|x| {
                        let r = v.value_reference;
                        (format!("{x:?}"), Box::new(move |i: &Instance| unsafe { fmi2SetReal(i.c, &r, 1, &x) }) as Setter)
                    })
                    .collect(),
                Kind::Integer { min, max, .. } => [min.map(|m| m - 1), max.map(|m| m + 1)]
                    .into_iter()
                    .flatten()
                    .map(|x| {
                        let r = v.value_reference;
                        (x.to_string(), Box::new(move |i: &Instance| set_int(i, r, x)) as Setter)
                    })
                    .collect(),
                _ => vec![],
            };
            for (x, set) in bad {
                let inst = Instance::new("range", false);
                if init_mode {
                    unsafe {
                        assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
                        assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
                    }
                }
                assert_eq!(set(&inst), ERROR, "{} = {x}", v.name);
                let e = errors(&inst);
                assert!(
                    e.iter().any(|m| m.contains(&format!("{} = {x} is outside its declared range [", v.name))),
                    "{} = {x}: {e:?}",
                    v.name
                );
                refused += 1;
            }
        }
    }
    assert!(refused >= 2 * 2 * 22, "{refused} refusals");
    // A call with one bad value applies none of them.
    let mut inst = Instance::new("atomic", false);
    let vrs = [vr::M, vr::K];
    let vals = [2.0, 1e-9];
    assert_eq!(unsafe { fmi2SetReal(inst.c, vrs.as_ptr(), 2, vals.as_ptr()) }, ERROR);
    // (getters work in the Error state)
    assert_eq!(inst.get_reals(&[vr::M]), [1.7]);
    unsafe { assert_eq!(fmi2Reset(inst.c), OK) };
    inst.setup_and_init(0.0);
}
