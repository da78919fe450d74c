//! The FMI 3.0 binary through its C functions, as an importer calls them:
//! the same numbers as the model's own Co-Simulation and Model Exchange
//! (the same code the FMI 2.0 binary runs), the state machine ("Illegal call
//! sequence" and Terminated after an error), pointers, values, FMU-state
//! blobs, adjoint derivatives, the functions this FMU does not provide, the
//! start values of a calibrated FMU, the logging policy.

mod api;

use api::*;
use model_description::vr;
use std::ffi::{c_char, CString};
use tracked_vehicle::model::TrackedVehicle;
use tracked_vehicle_fmi3::fmi3::fmi2::{CoSimulation, Model, ModelExchange};

fn illegal(inst: &Instance) -> bool {
    inst.env.take().iter().any(|m| m.status == ERROR && m.text.contains("Illegal call sequence"))
}

/// The paper's manoeuvre as fmpy runs it: t_k = k·0.01, steps t_{k+1} − t_k.
fn grid(n: u32, h: f64) -> Vec<f64> {
    (0..=n).map(|k| f64::from(k) * h).collect()
}

#[test]
fn version() {
    assert_eq!(unsafe { cstr(fmi3GetVersion()) }, "3.0");
}

#[test]
fn co_simulation_equals_the_model_bitwise() {
    let outs = output_vrs();
    for (wl, wr) in [(4.0, 4.0), (4.0, 2.0), (2.0, 4.0)] {
        let mut inst = Instance::new(Kind::Cs, false);
        unsafe { assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, true, 10.0), OK) };
        assert_eq!(inst.set(vr::OMEGA_L, wl), OK);
        assert_eq!(inst.set(vr::OMEGA_R, wr), OK);
        unsafe { assert_eq!(fmi3ExitInitializationMode(inst.i), OK) };
        let mut m = TrackedVehicle::new();
        m.setup_experiment(0.0, Some(10.0), None);
        m.set_real(vr::OMEGA_L, wl).unwrap();
        m.set_real(vr::OMEGA_R, wr).unwrap();
        m.exit_initialization().unwrap();
        let t = grid(1000, 0.01);
        let mut want = vec![0.0; outs.len()];
        for k in 0..1000 {
            let (s, last) = inst.step(t[k], t[k + 1] - t[k]);
            assert_eq!(s, OK, "{:?}", inst.env.take());
            m.do_step(t[k + 1] - t[k]).unwrap();
            assert_eq!(last, m.time());
            m.get_real(&outs, &mut want).unwrap();
            let got = inst.get(&outs);
            assert_eq!(got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), "t = {}", t[k + 1]);
        }
        assert_eq!(inst.get(&[TIME])[0], m.time());
    }
}

#[test]
fn co_simulation_with_event_mode_gives_the_same_run() {
    let outs = output_vrs();
    let run = |kind: Kind| -> Vec<u64> {
        let mut inst = Instance::new(kind, false);
        inst.init(0.0, None);
        let mut bits = Vec::new();
        let mut t = 0.0;
        for (k, (wl, wr)) in [(4.0, 4.0), (4.0, 2.0), (-3.0, 3.0), (0.0, 0.0)].into_iter().enumerate() {
            if kind == Kind::CsEventMode {
                unsafe {
                    if k > 0 {
                        assert_eq!(fmi3EnterEventMode(inst.i), OK, "{:?}", inst.env.take());
                    }
                    assert_eq!(inst.set(vr::OMEGA_L, wl), OK);
                    assert_eq!(inst.set(vr::OMEGA_R, wr), OK);
                    let mut f = [true; 5];
                    let mut next = 1.0;
                    let s = fmi3UpdateDiscreteStates(inst.i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next);
                    assert_eq!((s, f), (OK, [false; 5]));
                    assert_eq!(fmi3EnterStepMode(inst.i), OK);
                }
            } else {
                assert_eq!(inst.set(vr::OMEGA_L, wl), OK);
                assert_eq!(inst.set(vr::OMEGA_R, wr), OK);
            }
            for _ in 0..25 {
                assert_eq!(inst.step(t, 0.02).0, OK);
                t += 0.02;
                bits.extend(inst.get(&outs).iter().map(|x| x.to_bits()));
            }
        }
        bits
    };
    assert_eq!(run(Kind::Cs), run(Kind::CsEventMode));
    // Without eventModeUsed, Event Mode cannot be entered.
    let mut inst = Instance::new(Kind::Cs, true);
    inst.init(0.0, None);
    assert_eq!(unsafe { fmi3EnterEventMode(inst.i) }, ERROR);
    assert!(inst.errors().iter().any(|e| e.contains("eventModeUsed = false")));
}

/// An explicit-Euler Model Exchange loop with state events, as a simple
/// importer runs it; `z_sign` changes of the event indicators trigger event
/// mode; the states are read again when the event update says it changed
/// them (the rest projection after fmi3CompletedIntegratorStep, as in FMI
/// 2.0). The same loop on the model's own trait methods. Returns the states'
/// bits, the number of events and of events that changed the states.
fn me_euler_fmi3(wl: f64, wr: f64, h: f64, n: usize) -> (Vec<u64>, usize, usize) {
    let mut inst = Instance::new(Kind::Me, false);
    inst.init(0.0, None);
    let (mut x, mut dx, mut z, mut z0) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
    let (mut events, mut resets) = (0, 0);
    let mut bits = Vec::new();
    unsafe {
        assert_eq!(inst.set(vr::OMEGA_L, wl), OK);
        assert_eq!(inst.set(vr::OMEGA_R, wr), OK);
        let mut f = [false; 5];
        let mut next = 0.0;
        assert_eq!(fmi3UpdateDiscreteStates(inst.i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next), OK);
        assert_eq!(fmi3EnterContinuousTimeMode(inst.i), OK);
        assert_eq!(fmi3GetContinuousStates(inst.i, x.as_mut_ptr(), 6), OK);
        assert_eq!(fmi3GetEventIndicators(inst.i, z0.as_mut_ptr(), 6), OK);
        for k in 0..n {
            assert_eq!(fmi3GetContinuousStateDerivatives(inst.i, dx.as_mut_ptr(), 6), OK, "{:?}", inst.env.take());
            for j in 0..6 {
                x[j] += h * dx[j];
            }
            assert_eq!(fmi3SetTime(inst.i, (k + 1) as f64 * h), OK);
            assert_eq!(fmi3SetContinuousStates(inst.i, x.as_ptr(), 6), OK);
            let (mut enter, mut term) = (true, true);
            assert_eq!(fmi3CompletedIntegratorStep(inst.i, true, &mut enter, &mut term), OK);
            assert!(!enter && !term);
            assert_eq!(fmi3GetEventIndicators(inst.i, z.as_mut_ptr(), 6), OK);
            if z.iter().zip(&z0).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
                events += 1;
                assert_eq!(fmi3EnterEventMode(inst.i), OK);
                assert_eq!(fmi3UpdateDiscreteStates(inst.i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next), OK);
                let changed = std::mem::replace(&mut f[3], false);
                assert_eq!(f, [false; 5]);
                if changed {
                    resets += 1;
                    assert_eq!(fmi3GetContinuousStates(inst.i, x.as_mut_ptr(), 6), OK);
                }
                assert_eq!(fmi3EnterContinuousTimeMode(inst.i), OK);
                assert_eq!(fmi3GetEventIndicators(inst.i, z.as_mut_ptr(), 6), OK);
            }
            z0 = z;
            bits.extend(x.iter().map(|v| v.to_bits()));
        }
    }
    (bits, events, resets)
}

fn me_euler_model(wl: f64, wr: f64, h: f64, n: usize) -> (Vec<u64>, usize, usize) {
    let mut m = TrackedVehicle::new();
    m.setup_experiment(0.0, None, None);
    m.exit_initialization().unwrap();
    m.start_model_exchange().unwrap();
    m.set_real(vr::OMEGA_L, wl).unwrap();
    m.set_real(vr::OMEGA_R, wr).unwrap();
    m.new_discrete_states().unwrap();
    let (mut x, mut dx, mut z, mut z0) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
    m.continuous_states(&mut x);
    m.event_indicators(&mut z0).unwrap();
    let (mut bits, mut events, mut resets) = (Vec::new(), 0, 0);
    for k in 0..n {
        m.derivatives(&mut dx).unwrap();
        for j in 0..6 {
            x[j] += h * dx[j];
        }
        m.set_time((k + 1) as f64 * h);
        m.set_continuous_states(&x).unwrap();
        assert!(!m.completed_integrator_step().unwrap());
        m.event_indicators(&mut z).unwrap();
        if z.iter().zip(&z0).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
            events += 1;
            if m.new_discrete_states().unwrap().values_of_continuous_states_changed {
                resets += 1;
                m.continuous_states(&mut x);
            }
            m.event_indicators(&mut z).unwrap();
        }
        z0 = z;
        bits.extend(x.iter().map(|v| v.to_bits()));
    }
    (bits, events, resets)
}

#[test]
fn model_exchange_equals_the_model_bitwise_with_its_events() {
    // A stop from V0 (stiction events) and a turn.
    for (wl, wr) in [(0.0, 0.0), (4.0, 2.0)] {
        let (a, ea, ra) = me_euler_fmi3(wl, wr, 1e-3, 3000);
        let (b, eb, rb) = me_euler_model(wl, wr, 1e-3, 3000);
        assert_eq!((ea, ra), (eb, rb));
        assert_eq!(a, b, "omega = {wl}/{wr}");
        if wl == 0.0 {
            assert!(ea > 0, "the stop from V0 has stiction events");
            // fmi3CompletedIntegratorStep marked the step: the rest projection, once, and
            // the vehicle at rest (vx = 0 exactly) at the end.
            assert_eq!(ra, 1, "one rest projection");
            assert_eq!(f64::from_bits(a[a.len() - 3]), 0.0, "vx at rest");
        } else {
            assert_eq!(ra, 0, "a driven turn is not projected");
        }
    }
}

#[test]
fn event_indicator_and_time_variables_are_the_layers() {
    let mut inst = Instance::new(Kind::Me, true);
    inst.init(0.5, None);
    let mut n = 0;
    unsafe {
        assert_eq!(fmi3GetNumberOfEventIndicators(inst.i, &mut n), OK);
        assert_eq!(n, 6);
        assert_eq!(fmi3GetNumberOfContinuousStates(inst.i, &mut n), OK);
        assert_eq!(n, 6);
        let mut z = [0.0; 6];
        assert_eq!(fmi3GetEventIndicators(inst.i, z.as_mut_ptr(), 6), OK);
        let vrs: Vec<Vr> = (0..6).map(|k| FIRST_EVENT_INDICATOR + k).chain([TIME, vr::X]).collect();
        let got = inst.get(&vrs);
        assert_eq!(&got[..6], &z);
        assert_eq!(got[6], 0.5);
        // Neither can be set.
        assert_eq!(inst.set(TIME, 1.0), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("independent variable")));
        let mut inst = Instance::new(Kind::Me, true);
        assert_eq!(inst.set(FIRST_EVENT_INDICATOR, 1.0), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("cannot be set")));
        // Wrong array lengths.
        let mut inst = Instance::new(Kind::Me, true);
        inst.init(0.0, None);
        assert_eq!(fmi3GetEventIndicators(inst.i, z.as_mut_ptr(), 5), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("6 event indicators")));
    }
}

/// J (unknowns × knowns) column by column through fmi3GetDirectionalDerivative.
fn jacobian(inst: &Instance, unknowns: &[Vr], knowns: &[Vr]) -> Vec<Vec<f64>> {
    knowns
        .iter()
        .map(|&k| {
            let mut col = vec![0.0; unknowns.len()];
            let s = unsafe {
                fmi3GetDirectionalDerivative(inst.i, unknowns.as_ptr(), unknowns.len(), &k, 1, &1.0, 1, col.as_mut_ptr(), col.len())
            };
            assert_eq!(s, OK, "{:?}", inst.env.take());
            col
        })
        .collect()
}

#[test]
fn adjoint_derivatives_are_the_transposed_directional_ones() {
    let mut inst = Instance::new(Kind::Me, true);
    inst.init(0.0, None);
    unsafe {
        assert_eq!(inst.set(vr::OMEGA_L, 4.0), OK);
        assert_eq!(inst.set(vr::OMEGA_R, 2.5), OK);
        let mut f = [false; 5];
        let mut next = 0.0;
        assert_eq!(fmi3UpdateDiscreteStates(inst.i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut next), OK);
        assert_eq!(fmi3EnterContinuousTimeMode(inst.i), OK);
        let x = [0.1, -0.2, 0.3, 0.08, 0.01, 0.4];
        assert_eq!(fmi3SetContinuousStates(inst.i, x.as_ptr(), 6), OK);
    }
    let mut unknowns = derivative_vrs();
    unknowns.extend([vr::AX, vr::AY, vr::F_TL, vr::D_S]);
    let mut knowns = state_vrs();
    knowns.extend([vr::OMEGA_L, vr::OMEGA_R]);
    let j = jacobian(&inst, &unknowns, &knowns);
    let seed: Vec<f64> = (0..unknowns.len()).map(|i| 0.3 + 0.7 * i as f64 - 0.05 * (i * i) as f64).collect();
    let mut adj = vec![0.0; knowns.len()];
    let s = unsafe {
        fmi3GetAdjointDerivative(inst.i, unknowns.as_ptr(), unknowns.len(), knowns.as_ptr(), knowns.len(), seed.as_ptr(), seed.len(), adj.as_mut_ptr(), adj.len())
    };
    assert_eq!(s, OK, "{:?}", inst.env.take());
    for (c, col) in j.iter().enumerate() {
        let want: f64 = seed.iter().zip(col).map(|(s, v)| s * v).sum();
        assert_eq!(adj[c].to_bits(), want.to_bits(), "known {c}");
    }
    // The Jacobian itself against central differences of the derivatives.
    let dx_at = |x: &[f64; 6]| -> Vec<f64> {
        unsafe {
            assert_eq!(fmi3SetContinuousStates(inst.i, x.as_ptr(), 6), OK);
            let mut dx = [0.0; 6];
            assert_eq!(fmi3GetContinuousStateDerivatives(inst.i, dx.as_mut_ptr(), 6), OK);
            dx.to_vec()
        }
    };
    let x0: [f64; 6] = [0.1, -0.2, 0.3, 0.08, 0.01, 0.4];
    for c in 0..6 {
        let e = 1e-6 * x0[c].abs().max(1e-3);
        let (mut a, mut b) = (x0, x0);
        a[c] += e;
        b[c] -= e;
        let (fa, fb) = (dx_at(&a), dx_at(&b));
        for r in 0..6 {
            let fd = (fa[r] - fb[r]) / (2.0 * e);
            assert!((fd - j[c][r]).abs() <= 1e-5 * (1.0 + fd.abs()), "d der[{r}] / d x[{c}]: fd {fd}, exact {}", j[c][r]);
        }
    }
    // Lengths and kinds are checked.
    let mut one = [0.0];
    let s = unsafe { fmi3GetAdjointDerivative(inst.i, unknowns.as_ptr(), unknowns.len(), knowns.as_ptr(), 1, seed.as_ptr(), 3, one.as_mut_ptr(), 1) };
    assert_eq!(s, ERROR);
    assert!(inst.errors().iter().any(|e| e.contains("nSeed = 3")));
}

#[test]
fn adjoint_in_co_simulation_step_mode() {
    let mut inst = Instance::new(Kind::Cs, true);
    inst.init(0.0, None);
    assert_eq!(inst.set(vr::OMEGA_L, 3.0), OK);
    assert_eq!(inst.set(vr::OMEGA_R, 1.0), OK);
    assert_eq!(inst.step(0.0, 0.5).0, OK);
    let unknowns = [vr::VX, vr::AX, vr::YAW_RATE];
    let knowns = [vr::OMEGA_L, vr::OMEGA_R];
    let j = jacobian(&inst, &unknowns, &knowns);
    let seed = [1.0, -2.0, 0.5];
    let mut adj = [0.0; 2];
    let s = unsafe { fmi3GetAdjointDerivative(inst.i, unknowns.as_ptr(), 3, knowns.as_ptr(), 2, seed.as_ptr(), 3, adj.as_mut_ptr(), 2) };
    assert_eq!(s, OK);
    for c in 0..2 {
        let want: f64 = seed.iter().zip(&j[c]).map(|(s, v)| s * v).sum();
        assert_eq!(adj[c], want);
    }
    assert!(j[1][1] != 0.0, "ax depends on omega_R");
}

#[test]
fn illegal_call_sequences_are_errors_that_terminate() {
    unsafe {
        // Each call is illegal in the state it is made in.
        let cases: Vec<(&str, Kind, u8, fn(Inst) -> Status)> = vec![
            ("DoStep in Instantiated", Kind::Cs, 0, |i| {
                let (mut a, mut b, mut c, mut t) = (false, false, false, 0.0);
                fmi3DoStep(i, 0.0, 0.1, false, &mut a, &mut b, &mut c, &mut t)
            }),
            ("ExitInitializationMode in Instantiated", Kind::Cs, 0, |i| fmi3ExitInitializationMode(i)),
            ("EnterContinuousTimeMode in Instantiated", Kind::Me, 0, |i| fmi3EnterContinuousTimeMode(i)),
            ("Terminate in Instantiated", Kind::Me, 0, |i| fmi3Terminate(i)),
            ("EnterInitializationMode in InitializationMode", Kind::Cs, 1, |i| fmi3EnterInitializationMode(i, false, 0.0, 0.0, false, 0.0)),
            ("SetTime in StepMode", Kind::Cs, 2, |i| fmi3SetTime(i, 1.0)),
            ("EnterStepMode in StepMode", Kind::Cs, 2, |i| fmi3EnterStepMode(i)),
            ("UpdateDiscreteStates in ContinuousTimeMode", Kind::Me, 3, |i| {
                let mut f = [false; 5];
                let mut t = 0.0;
                fmi3UpdateDiscreteStates(i, &mut f[0], &mut f[1], &mut f[2], &mut f[3], &mut f[4], &mut t)
            }),
            ("SetContinuousStates in EventMode", Kind::Me, 2, |i| fmi3SetContinuousStates(i, [0.0; 6].as_ptr(), 6)),
            ("SetInt64 in ContinuousTimeMode", Kind::Me, 3, |i| fmi3SetInt64(i, &200, 1, &0, 1)),
            ("ExitConfigurationMode", Kind::Cs, 0, |i| fmi3ExitConfigurationMode(i)),
            ("ActivateModelPartition", Kind::Cs, 2, |i| fmi3ActivateModelPartition(i, 0, 0.0)),
        ];
        for (what, kind, stage, call) in cases {
            let mut inst = Instance::new(kind, true);
            if stage >= 1 {
                assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, false, 0.0), OK);
            }
            if stage >= 2 {
                assert_eq!(fmi3ExitInitializationMode(inst.i), OK);
            }
            if stage >= 3 {
                assert_eq!(fmi3EnterContinuousTimeMode(inst.i), OK);
            }
            inst.env.take();
            assert_eq!(call(inst.i), ERROR, "{what}");
            assert!(illegal(&inst), "{what}: no 'Illegal call sequence' message");
            // fmi3Error → Terminated: stepping and mode changes are illegal now, getters,
            // FMU states and Reset work.
            assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, false, 0.0), ERROR, "{what}");
            assert!(inst.env.take().iter().any(|m| m.text.contains("instance state is Terminated")), "{what}");
            let _ = inst.get(&[vr::X, vr::V0]);
            let mut st: State = std::ptr::null_mut();
            assert_eq!(fmi3GetFMUState(inst.i, &mut st), OK);
            assert_eq!(fmi3FreeFMUState(inst.i, &mut st), OK);
            assert_eq!(fmi3Reset(inst.i), OK);
            inst.init(0.0, None);
        }
    }
}

#[test]
fn functions_of_the_other_interface_are_refused() {
    unsafe {
        let mut inst = Instance::new(Kind::CsEventMode, true);
        inst.init(0.0, None);
        // Event Mode of Co-Simulation: no Model Exchange functions.
        assert_eq!(fmi3EnterContinuousTimeMode(inst.i), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("is a Model Exchange function") && e.contains("fmi3InstantiateCoSimulation")));
        let inst = Instance::new(Kind::Me, true);
        assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, false, 0.0), OK);
        let mut dx = [0.0; 6];
        assert_eq!(fmi3GetContinuousStateDerivatives(inst.i, dx.as_mut_ptr(), 6), OK, "{:?}", inst.env.take());
        assert_eq!(fmi3ExitInitializationMode(inst.i), OK);
        assert_eq!(fmi3EnterStepMode(inst.i), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("is a Co-Simulation function")));
        let mut n = 0;
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3GetNumberOfContinuousStates(inst.i, &mut n), ERROR);
    }
}

#[test]
fn null_stale_and_foreign_pointers_are_errors_without_a_crash() {
    unsafe {
        let mut x = [0.0; 6];
        let mut st: State = std::ptr::null_mut();
        let vr0 = vr::X;
        // NULL instance.
        assert_eq!(fmi3EnterInitializationMode(std::ptr::null_mut(), false, 0.0, 0.0, false, 0.0), ERROR);
        assert_eq!(fmi3GetFloat64(std::ptr::null_mut(), &vr0, 1, x.as_mut_ptr(), 1), ERROR);
        assert_eq!(fmi3GetFMUState(std::ptr::null_mut(), &mut st), ERROR);
        fmi3FreeInstance(std::ptr::null_mut());
        // A freed instance.
        let inst = Instance::new(Kind::Cs, true);
        let stale = inst.i;
        drop(inst);
        assert_eq!(fmi3GetFloat64(stale, &vr0, 1, x.as_mut_ptr(), 1), ERROR);
        assert_eq!(fmi3Reset(stale), ERROR);
        fmi3FreeInstance(stale);
        // Not an instance at all.
        let mut bogus = [0u64; 64];
        let fake = bogus.as_mut_ptr() as Inst;
        assert_eq!(fmi3Terminate(fake), ERROR);
        fmi3FreeInstance(fake);
        assert!(bogus.iter().all(|&w| w == 0));
        // NULL arrays with a length.
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3GetFloat64(inst.i, std::ptr::null(), 1, x.as_mut_ptr(), 1), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("NULL")));
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3GetFloat64(inst.i, &vr0, 1, std::ptr::null_mut(), 1), ERROR);
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3GetFloat64(inst.i, std::ptr::null(), 0, std::ptr::null_mut(), 0), OK);
        assert_eq!(fmi3SetDebugLogging(inst.i, true, 2, std::ptr::null()), ERROR);
        // A foreign FMU state.
        let mut inst = Instance::new(Kind::Cs, true);
        let other = Instance::new(Kind::Cs, true);
        let mut s2: State = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(other.i, &mut s2), OK);
        assert_eq!(fmi3SetFMUState(inst.i, s2), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("not a live FMU state of this instance")));
        assert_eq!(fmi3SetFMUState(inst.i, bogus.as_mut_ptr() as State), ERROR);
        assert_eq!(fmi3Reset(inst.i), OK);
        inst.init(0.0, None);
        // DoStep's output pointers.
        let (mut a, mut b, mut t) = (false, false, 0.0);
        assert_eq!(fmi3DoStep(inst.i, 0.0, 0.1, false, &mut a, &mut b, std::ptr::null_mut(), &mut t), ERROR);
        // Instantiation arguments.
        let m = Instance::try_new(Kind::Cs, true, None, c"{not-the-token}").err().unwrap();
        assert!(m.iter().any(|m| m.text.contains("does not match the token")), "{m:?}");
        let name = c"x";
        let i = fmi3InstantiateCoSimulation(name.as_ptr(), std::ptr::null(), std::ptr::null(), false, false, false, false, std::ptr::null(), 0, std::ptr::null_mut(), None, std::ptr::null());
        assert!(i.is_null());
        let env = Env::default();
        let envp = &env as *const Env as Env_;
        let tok = token();
        let i = fmi3InstantiateModelExchange(c"  ".as_ptr(), tok.as_ptr(), std::ptr::null(), false, true, envp, Some(log_message));
        assert!(i.is_null());
        assert!(env.take().iter().any(|m| m.text.contains("instanceName is empty")));
        let req = [vr::OMEGA_L];
        let i = fmi3InstantiateCoSimulation(name.as_ptr(), tok.as_ptr(), std::ptr::null(), false, true, false, false, req.as_ptr(), 1, envp, Some(log_message), std::ptr::null());
        assert!(i.is_null());
        assert!(env.take().iter().any(|m| m.text.contains("intermediateUpdate")));
        drop(other);
    }
}

#[test]
fn values_are_checked_by_type_range_and_finiteness() {
    unsafe {
        let mut inst = Instance::new(Kind::Cs, true);
        // NaN, out of range (the message names the range), all or nothing.
        assert_eq!(inst.set(vr::M, f64::NAN), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("not a finite number")));
        let mut inst = Instance::new(Kind::Cs, true);
        let (vrs, vals) = ([vr::M, vr::MU_X], [2.0, 7.0]);
        assert_eq!(fmi3SetFloat64(inst.i, vrs.as_ptr(), 2, vals.as_ptr(), 2), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("mu_x = 7.0 is outside its declared range [0.0, 5.0]")));
        assert_eq!(fmi3Reset(inst.i), OK);
        assert_eq!(inst.get(&[vr::M])[0], 1.7, "the valid value of the refused call was not applied");
        // Inputs may leave their range.
        assert_eq!(inst.set(vr::OMEGA_L, 25.0), OK);
        // nValues must equal nValueReferences.
        let mut two = [0.0; 2];
        assert_eq!(fmi3GetFloat64(inst.i, &vr::X, 1, two.as_mut_ptr(), 2), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("nValues = 2")));
        // Enumerations are Int64; an Int32 read of one says so.
        let inst = Instance::new(Kind::Cs, true);
        let mut e = 9i64;
        assert_eq!(fmi3GetInt64(inst.i, &vr::LATERAL_LAW, 1, &mut e, 1), OK);
        assert_eq!(e, 1);
        assert_eq!(fmi3SetInt64(inst.i, &vr::LATERAL_LAW, 1, &0, 1), OK);
        assert_eq!(fmi3GetInt64(inst.i, &vr::LATERAL_LAW, 1, &mut e, 1), OK);
        assert_eq!(e, 0);
        assert_eq!(fmi3SetInt64(inst.i, &vr::SOLVER, 1, &(1 << 40), 1), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("not one of its declared values")));
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3SetInt64(inst.i, &vr::SOLVER, 1, &7, 1), ERROR);
        let inst = Instance::new(Kind::Cs, true);
        let mut i32v = 0i32;
        assert_eq!(fmi3GetInt32(inst.i, &vr::SOLVER, 1, &mut i32v, 1), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("is the Enumeration solver") && e.contains("no Int32")));
        // Booleans: any non-zero byte is true.
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3SetBoolean(inst.i, &vr::COUPLING, 1, &2u8, 1), OK);
        let mut b = false;
        assert_eq!(fmi3GetBoolean(inst.i, &vr::COUPLING, 1, &mut b, 1), OK);
        assert!(b);
        assert_eq!(fmi3SetBoolean(inst.i, &vr::COUPLING, 1, &0u8, 1), OK);
        assert_eq!(fmi3GetBoolean(inst.i, &vr::COUPLING, 1, &mut b, 1), OK);
        assert!(!b);
        // Types no variable has: empty calls succeed, others are errors.
        assert_eq!(fmi3GetFloat32(inst.i, std::ptr::null(), 0, std::ptr::null_mut(), 0), OK);
        let mut f = 0f32;
        assert_eq!(fmi3GetFloat32(inst.i, &vr::X, 1, &mut f, 1), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("is the Float64 X") && e.contains("no Float32")));
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3SetUInt64(inst.i, &vr::M, 1, &1, 1), ERROR);
        let inst = Instance::new(Kind::Cs, true);
        let mut s: *const c_char = std::ptr::null();
        assert_eq!(fmi3GetString(inst.i, &vr::M, 1, &mut s, 1), ERROR);
        // Fixed parameters only before initialization; outputs never.
        let mut inst = Instance::new(Kind::Cs, true);
        inst.init(0.0, None);
        assert_eq!(inst.set(vr::M, 2.0), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("fixed parameter")));
        let mut inst = Instance::new(Kind::Cs, true);
        assert_eq!(inst.set(vr::X, 1.0), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("is an output")));
        // No non-finite value leaves with fmi3OK.
        let mut inst = Instance::new(Kind::Cs, true);
        inst.init(0.0, None);
        assert_eq!(inst.set(vr::OMEGA_L, f64::INFINITY), ERROR);
    }
}

#[test]
fn fmu_state_blobs_restore_exactly_and_edited_ones_are_refused() {
    unsafe {
        let outs = output_vrs();
        let mut inst = Instance::new(Kind::Cs, true);
        inst.init(0.0, None);
        assert_eq!(inst.set(vr::OMEGA_L, 4.0), OK);
        assert_eq!(inst.set(vr::OMEGA_R, 2.0), OK);
        assert_eq!(inst.step(0.0, 1.0).0, OK);
        let mut st: State = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(inst.i, &mut st), OK);
        let mut n = 0;
        assert_eq!(fmi3SerializedFMUStateSize(inst.i, st, &mut n), OK);
        let mut blob = vec![0u8; n];
        assert_eq!(fmi3SerializeFMUState(inst.i, st, blob.as_mut_ptr(), n), OK);
        assert_eq!(&blob[..8], b"FMI3STAT");
        assert_eq!(inst.step(1.0, 1.0).0, OK);
        let after = inst.get(&outs);
        // Into another instance: the continuation is bitwise the same.
        let mut other = Instance::new(Kind::Cs, true);
        let mut s2: State = std::ptr::null_mut();
        assert_eq!(fmi3DeserializeFMUState(other.i, blob.as_ptr(), n, &mut s2), OK, "{:?}", other.env.take());
        assert_eq!(fmi3SetFMUState(other.i, s2), OK);
        assert_eq!(other.step(1.0, 1.0).0, OK);
        assert_eq!(other.get(&outs), after);
        // Every single-bit flip, every truncation and an extension are refused.
        for k in 0..n {
            for bit in 0..8 {
                let mut b = blob.clone();
                b[k] ^= 1 << bit;
                let mut s3: State = std::ptr::null_mut();
                assert_eq!(fmi3DeserializeFMUState(other.i, b.as_ptr(), n, &mut s3), ERROR, "flip {bit} of byte {k}");
                assert!(s3.is_null());
                assert_eq!(fmi3Reset(other.i), OK);
            }
        }
        for k in 0..n {
            let mut s3: State = std::ptr::null_mut();
            assert_eq!(fmi3DeserializeFMUState(other.i, blob.as_ptr(), k, &mut s3), ERROR, "prefix {k}");
        }
        let mut longer = blob.clone();
        longer.push(0);
        let mut s3: State = std::ptr::null_mut();
        assert_eq!(fmi3DeserializeFMUState(other.i, longer.as_ptr(), n + 1, &mut s3), ERROR);
        // A Co-Simulation blob is not restored in a Model Exchange instance.
        let me = Instance::new(Kind::Me, true);
        let mut s4: State = std::ptr::null_mut();
        assert_eq!(fmi3DeserializeFMUState(me.i, blob.as_ptr(), n, &mut s4), ERROR);
        assert!(me.errors().iter().any(|e| e.contains("Co-Simulation instance")));
        // Serialize with the wrong size.
        assert_eq!(fmi3SerializeFMUState(inst.i, st, blob.as_mut_ptr(), n - 1), ERROR);
        assert_eq!(fmi3Reset(inst.i), OK);
        // An FMU state taken before an error resumes the simulation.
        inst.init(0.0, None);
        let mut before: State = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(inst.i, &mut before), OK);
        assert_eq!(inst.step(5.0, 1.0).0, ERROR);
        assert_eq!(fmi3SetFMUState(inst.i, before), OK);
        assert_eq!(inst.step(0.0, 1.0).0, OK);
        // Freed twice: the second free is of a NULL slot.
        assert_eq!(fmi3FreeFMUState(inst.i, &mut before), OK);
        assert!(before.is_null());
        assert_eq!(fmi3FreeFMUState(inst.i, &mut before), OK);
    }
}

#[test]
fn a_solver_failure_is_a_discard_in_step_mode() {
    let outs = output_vrs();
    let mut inst = Instance::new(Kind::Cs, true);
    unsafe {
        assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, false, 0.0), OK);
        assert_eq!(fmi3SetInt64(inst.i, &vr::SOLVER, 1, &0, 1), OK);
    }
    assert_eq!(inst.set(vr::H, 1e-7), OK);
    unsafe { assert_eq!(fmi3ExitInitializationMode(inst.i), OK) };
    assert_eq!(inst.set(vr::OMEGA_L, 4.0), OK);
    assert_eq!(inst.step(0.0, 1e-3).0, OK);
    let before = inst.get(&outs);
    inst.env.take();
    let (s, last) = inst.step(1e-3, 10.0);
    assert_eq!(s, DISCARD);
    assert_eq!(last, 1e-3, "lastSuccessfulTime is the start of the failed step");
    let log = inst.env.take();
    assert!(log.iter().any(|m| m.status == DISCARD && m.text.contains("discarded")), "{log:?}");
    assert_eq!(inst.get(&outs), before);
    // Still in Step Mode: a smaller step goes through.
    assert_eq!(inst.step(1e-3, 1e-3).0, OK);
}

#[test]
fn what_this_fmu_does_not_provide_is_an_error_with_a_message() {
    unsafe {
        let env = Env::default();
        let envp = &env as *const Env as Env_;
        let tok = token();
        let i = fmi3InstantiateScheduledExecution(c"se".as_ptr(), tok.as_ptr(), std::ptr::null(), false, true, envp, Some(log_message), std::ptr::null(), std::ptr::null(), std::ptr::null());
        assert!(i.is_null());
        assert!(env.take().iter().any(|m| m.status == ERROR && m.text.contains("Scheduled Execution")));
        let calls: Vec<(&str, u8, fn(Inst) -> Status)> = vec![
            ("structural parameters", 0, |i| fmi3EnterConfigurationMode(i)),
            ("no clocks", 1, |i| fmi3GetIntervalDecimal(i, &0, 1, &mut 0.0, &mut 0)),
            ("no clocks", 1, |i| fmi3SetShiftFraction(i, &0, 1, &0, &1)),
            ("output derivatives", 2, |i| fmi3GetOutputDerivatives(i, &10, 1, &1, &mut 0.0, 1)),
            ("providesEvaluateDiscreteStates", 3, |i| fmi3EvaluateDiscreteStates(i)),
            ("per-element dependencies", 0, |i| fmi3GetNumberOfVariableDependencies(i, 10, &mut 0)),
            ("per-element dependencies", 2, |i| {
                fmi3GetVariableDependencies(i, 10, &mut 0, &mut 0, &mut 0, &mut 0, 1)
            }),
        ];
        for (why, stage, call) in calls {
            let inst = Instance::new(if stage == 3 { Kind::CsEventMode } else { Kind::Cs }, true);
            if stage >= 1 {
                assert_eq!(fmi3EnterInitializationMode(inst.i, false, 0.0, 0.0, false, 0.0), OK);
            }
            if stage >= 2 {
                assert_eq!(fmi3ExitInitializationMode(inst.i), OK);
            }
            assert_eq!(call(inst.i), ERROR, "{why}");
            let e = inst.errors();
            assert!(e.iter().any(|m| m.contains(why)), "{why}: {e:?}");
        }
    }
}

#[test]
fn logging_off_is_silent_and_can_be_switched_on() {
    unsafe {
        let inst = Instance::new(Kind::Cs, false);
        assert_eq!(fmi3ExitInitializationMode(inst.i), ERROR);
        assert!(inst.env.take().is_empty(), "loggingOn = false: logMessage must not be called");
        let inst = Instance::new(Kind::Cs, false);
        assert_eq!(fmi3SetDebugLogging(inst.i, true, 0, std::ptr::null()), OK);
        assert_eq!(fmi3ExitInitializationMode(inst.i), ERROR);
        assert!(illegal(&inst));
        let inst = Instance::new(Kind::Cs, false);
        let cats = [c"logStatusError".as_ptr()];
        assert_eq!(fmi3SetDebugLogging(inst.i, true, 1, cats.as_ptr()), OK);
        assert_eq!(fmi3ExitInitializationMode(inst.i), ERROR);
        let log = inst.env.take();
        assert!(log.iter().all(|m| m.category == "logStatusError") && !log.is_empty(), "{log:?}");
        let bad = [c"logNothing".as_ptr()];
        let inst = Instance::new(Kind::Cs, true);
        assert_eq!(fmi3SetDebugLogging(inst.i, true, 1, bad.as_ptr()), ERROR);
        assert!(inst.errors().iter().any(|e| e.contains("unknown log category")));
    }
}

#[test]
fn start_values_of_a_calibrated_fmu_are_read_from_the_resource_path() {
    let dir = std::env::temp_dir().join(format!("tv3-resources-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let own = tracked_vehicle_fmi3::INSTANTIATION_TOKEN;
    // The calibrated FMU's token covers its values (export-fmu's rule, fmi2::start_values::values_guid).
    use tracked_vehicle_fmi3::fmi3::fmi2::{fmi2_description::Value, start_values::values_guid};
    let var = |n: &str| <TrackedVehicle as Model>::INFO.variables.iter().find(|v| v.name == n).unwrap();
    let calibrated = values_guid(own, &[(var("mu_y"), Value::Real(0.61)), (var("lateral_law"), Value::Integer(0))]);
    let calibrated = calibrated.as_str();
    std::fs::write(
        dir.join("start_values.toml"),
        format!("format = \"tvharness-start-values/1\"\nguid = \"{calibrated}\"\nbase_guid = \"{own}\"\n\n[start_values]\nmu_y = 0.61\nlateral_law = 0\n"),
    )
    .unwrap();
    let path = format!("{}/", dir.display());
    let tok = CString::new(calibrated).unwrap();
    let inst = Instance::try_new(Kind::Cs, true, Some(&path), &tok).expect("the calibrated token with its resources");
    assert_eq!(inst.get(&[vr::MU_Y])[0], 0.61);
    let mut e = 9i64;
    assert_eq!(unsafe { fmi3GetInt64(inst.i, &vr::LATERAL_LAW, 1, &mut e, 1) }, OK);
    assert_eq!(e, 0);
    assert_eq!(unsafe { fmi3Reset(inst.i) }, OK);
    assert_eq!(inst.get(&[vr::MU_Y])[0], 0.61, "start values again after fmi3Reset");
    // The binary's own token does not fit the calibrated resources.
    let m = Instance::try_new(Kind::Cs, true, Some(&path), &token()).err().unwrap();
    assert!(m.iter().any(|m| m.text.contains("calibrated modelDescription.xml")), "{m:?}");
    // Without the resources, the calibrated token is refused and says why.
    let m = Instance::try_new(Kind::Cs, true, None, &tok).err().unwrap();
    assert!(m.iter().any(|m| m.text.contains("needs resourcePath")), "{m:?}");
    // A bad file is a clear message, never a panic.
    std::fs::write(dir.join("start_values.toml"), "format = \"tvharness-start-values/1\"\n[start_values]\nm = -3\n").unwrap();
    let m = Instance::try_new(Kind::Cs, true, Some(&path), &tok).err().unwrap();
    assert!(m.iter().any(|m| m.text.contains("resources/start_values.toml")), "{m:?}");
    // A URI is not a path in FMI 3.0: warned about and not used.
    let inst = Instance::try_new(Kind::Cs, true, Some("file:///tmp/"), &token()).unwrap();
    assert!(inst.env.take().iter().any(|m| m.status == WARNING && m.text.contains("URI")));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn hashes_in_messages_are_escaped() {
    let mut inst = Instance::new(Kind::Cs, true);
    // A value reference that is no variable: the message quotes it; no single '#'.
    let mut x = 0.0;
    assert_eq!(unsafe { fmi3GetFloat64(inst.i, &4242, 1, &mut x, 1) }, ERROR);
    let e = inst.errors();
    assert!(e.iter().any(|m| m.contains("4242")), "{e:?}");
    assert!(e.iter().all(|m| m.replace("##", "").find('#').is_none()));
    let _ = inst.set(vr::M, 1.0);
}
