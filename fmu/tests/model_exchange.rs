//! Model Exchange through the exported C functions (issue 11, items 1-3 and
//! the bad-input part): the ME state machine and its messages, the
//! continuous states, derivatives and event indicators, the event update,
//! and the exact directional derivatives (both interfaces) against central
//! differences and against `model::deriv`; the `<ModelStructure>`
//! dependencies declared in the variable table against the model.
//!
//! The long-horizon agreement with the converged co-simulation (fmpy's CVode,
//! fmi-sim) is in tests/test_model_exchange.py; the model-level event
//! handling in model_hybrid.rs.

#[path = "conformance_ffi.rs"]
mod ffi;

use ffi::*;
use model_description::{vr, BaseType, Causality, Kind, Value, VARIABLES};
use tracked_vehicle::model::hybrid::{self, N_EVENT_INDICATORS};
use tracked_vehicle::model::rhs::Consts;
use tracked_vehicle::model::*;
use tracked_vehicle::slave::Model;

const NX: usize = 6;

fn errors(inst: &Instance) -> Vec<String> {
    inst.env.take().into_iter().filter(|m| m.status == ERROR).map(|m| m.text).collect()
}

/// A deterministic pseudo-random stream in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

impl Instance {
    fn me_init(&mut self) {
        self.setup_and_init(0.0);
    }
    fn states(&self) -> [f64; NX] {
        let mut x = [0.0; NX];
        assert_eq!(unsafe { fmi2GetContinuousStates(self.c, x.as_mut_ptr(), NX) }, OK, "{:?}", self.env.take());
        x
    }
    fn derivatives(&self) -> [f64; NX] {
        let mut dx = [0.0; NX];
        assert_eq!(unsafe { fmi2GetDerivatives(self.c, dx.as_mut_ptr(), NX) }, OK, "{:?}", self.env.take());
        dx
    }
    fn indicators(&self) -> [f64; N_EVENT_INDICATORS] {
        let mut z = [0.0; N_EVENT_INDICATORS];
        let s = unsafe { fmi2GetEventIndicators(self.c, z.as_mut_ptr(), N_EVENT_INDICATORS) };
        assert_eq!(s, OK, "{:?}", self.env.take());
        z
    }
    fn set_states(&self, x: &[f64; NX]) {
        assert_eq!(unsafe { fmi2SetContinuousStates(self.c, x.as_ptr(), NX) }, OK, "{:?}", self.env.take());
    }
    /// Event mode, choose the modes at the current point, back to
    /// continuous-time mode.
    fn event(&self) -> EventInfo {
        let mut info = EventInfo::default();
        unsafe {
            assert_eq!(fmi2EnterEventMode(self.c), OK);
            assert_eq!(fmi2NewDiscreteStates(self.c, &mut info), OK, "{:?}", self.env.take());
            assert_eq!(fmi2EnterContinuousTimeMode(self.c), OK);
        }
        info
    }
    fn dd(&self, unknowns: &[u32], knowns: &[u32], seed: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; unknowns.len()];
        let s = unsafe {
            fmi2GetDirectionalDerivative(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                seed.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        assert_eq!(s, OK, "{:?}", self.env.take());
        out
    }
}

#[test]
fn model_exchange_runs_and_the_state_machine_is_the_standards() {
    let mut inst = Instance::new_me("me", true);
    unsafe {
        // Before initialization: states follow the parameters, nominals
        // available in Instantiated, derivatives not yet.
        let mut x = [0.0; NX];
        assert_eq!(fmi2GetNominalsOfContinuousStates(inst.c, x.as_mut_ptr(), NX), OK);
        assert_eq!(fmi2GetDerivatives(inst.c, x.as_mut_ptr(), NX), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("fmi2GetDerivatives: Illegal call sequence (instance state is Instantiated)")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        // Exit of initialization goes to EventMode: no DoStep, no SetContinuousStates yet.
        assert_eq!(fmi2DoStep(inst.c, 0.0, 0.1, 0), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("fmi2DoStep: Illegal call sequence (instance state is EventMode)")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2SetContinuousStates(inst.c, x.as_ptr(), NX), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("Illegal call sequence (instance state is EventMode)")));
        assert_eq!(fmi2Reset(inst.c), OK);
        // The paper's lateral law 0: its stiction modes switch on this start (law 1 has none).
        let coulomb = 0;
        assert_eq!(fmi2SetInteger(inst.c, &vr::LATERAL_LAW, 1, &coulomb), OK);
        inst.me_init();
        let mut info = EventInfo { new_discrete_states_needed: 7, ..EventInfo::default() };
        assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
        assert_eq!(info, EventInfo::default(), "no event iteration, no time event, states unchanged");
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        assert_eq!(inst.states(), [0.0, 0.0, 0.0, 0.228, 0.0, 0.0]);
        // Integrate 1 s of the 4/2 manoeuvre with explicit Euler steps of
        // 0.1 ms, events at indicator sign changes (fmi-sim's scheme).
        assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
        assert_eq!(inst.set_real(vr::OMEGA_R, 2.0), OK);
        inst.event();
        let (h, mut t) = (1e-4, 0.0);
        let mut z0 = inst.indicators();
        let mut events = 0;
        for _ in 0..10_000 {
            let (mut x, dx) = (inst.states(), inst.derivatives());
            for i in 0..NX {
                x[i] += h * dx[i];
            }
            t += h;
            assert_eq!(fmi2SetTime(inst.c, t), OK);
            inst.set_states(&x);
            let (mut enter, mut term) = (7, 7);
            assert_eq!(fmi2CompletedIntegratorStep(inst.c, 1, &mut enter, &mut term), OK);
            assert_eq!((enter, term), (0, 0));
            let z = inst.indicators();
            if z.iter().zip(&z0).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
                inst.event();
                events += 1;
                z0 = inst.indicators();
                assert!(z0.iter().all(|&v| v >= 0.0), "after the event the modes are valid: {z0:?}");
            } else {
                z0 = z;
            }
        }
        assert!(events >= 1, "the start from V0 with omega 4/2 changes a stiction mode");
        let y = inst.get_reals(&[vr::X, vr::Y, vr::PSI, vr::DER_X]);
        let law0 = Options { lateral_law: LateralLaw::Coulomb, ..Options::default() };
        let mut cs = TrackedVehicle::with(Params::default(), law0).unwrap();
        cs.simulate(0.01, 100, |_| [4.0, 2.0], |_| {}).unwrap();
        for k in 0..3 {
            assert!((y[k] - cs.state[k]).abs() < 2e-3, "Euler 0.1 ms vs converged CS after 1 s: {y:?} {:?}", cs.state);
        }
        assert_eq!(y[3], inst.derivatives()[0], "fmi2GetReal(der(X)) is fmi2GetDerivatives[0]");
        // Setters in continuous-time mode: continuous inputs and (superset)
        // continuous states; not parameters, not Integers/Booleans.
        assert_eq!(inst.set_real(vr::X, 5.0), OK);
        assert_eq!(inst.states()[0], 5.0);
        assert_eq!(inst.set_real(vr::M, 2.0), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("Illegal call sequence") && m.contains("variable m")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        let one = 1;
        assert_eq!(fmi2SetInteger(inst.c, &vr::SOLVER, 1, &one), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("fmi2SetInteger: Illegal call sequence (instance state is ContinuousTimeMode)")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        // Arguments: wrong lengths, NULL, non-finite states, time.
        assert_eq!(fmi2GetDerivatives(inst.c, x.as_mut_ptr(), 5), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("nx = 5, but this FMU has 6 continuous states")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        assert_eq!(fmi2GetEventIndicators(inst.c, std::ptr::null_mut(), 6), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("eventIndicators[] is NULL")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        let bad = [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0];
        assert_eq!(fmi2SetContinuousStates(inst.c, bad.as_ptr(), NX), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("x[2] = NaN is not finite")));
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        assert_eq!(fmi2SetTime(inst.c, f64::INFINITY), ERROR);
        assert_eq!(fmi2Reset(inst.c), OK);
        inst.me_init();
        // Co-Simulation-only functions in a common state of an ME instance.
        assert_eq!(fmi2Terminate(inst.c), OK);
        let mut t_last = 0.0;
        assert_eq!(fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, &mut t_last), ERROR);
        assert!(errors(&inst).iter().any(|m| m.contains("fmi2GetRealStatus is a Co-Simulation function")));
    }
}

#[test]
fn model_exchange_functions_are_refused_in_co_simulation_and_traction_law_1_in_model_exchange() {
    let mut cs = Instance::new("cs", true);
    unsafe {
        let mut x = [0.0; NX];
        assert_eq!(fmi2SetupExperiment(cs.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(cs.c), OK);
        assert_eq!(fmi2GetContinuousStates(cs.c, x.as_mut_ptr(), NX), ERROR);
        let e = errors(&cs);
        assert!(e.iter().any(|m| m.contains("fmi2GetContinuousStates is a Model Exchange function; this instance was instantiated with fmuType fmi2CoSimulation")), "{e:?}");
        assert_eq!(fmi2Reset(cs.c), OK);
        cs.setup_and_init(0.0);
        assert_eq!(fmi2EnterEventMode(cs.c), ERROR);
        assert!(errors(&cs).iter().any(|m| m.contains("fmi2EnterEventMode: Illegal call sequence (instance state is StepComplete)")));
    }
    let me = Instance::new_me("me", true);
    unsafe {
        let law1 = 1;
        assert_eq!(fmi2SetInteger(me.c, &vr::TRACTION_LAW, 1, &law1), OK);
        assert_eq!(fmi2SetupExperiment(me.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(me.c), OK);
        assert_eq!(fmi2ExitInitializationMode(me.c), ERROR);
        let e = errors(&me);
        assert!(e.iter().any(|m| m.contains("traction_law = 1 (as printed) is not supported in Model Exchange")), "{e:?}");
    }
}

#[test]
fn fmu_states_of_model_exchange_keep_the_modes_and_the_interface() {
    let mut inst = Instance::new_me("me-state", false);
    inst.me_init();
    assert_eq!(inst.set_real(vr::OMEGA_L, 4.0), OK);
    assert_eq!(inst.set_real(vr::OMEGA_R, 2.0), OK);
    unsafe {
        let mut info = EventInfo::default();
        assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        inst.set_states(&[0.1, 0.2, 0.3, 0.05, 0.001, 0.2]);
        let (dx, z) = (inst.derivatives(), inst.indicators());
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
        let mut n = 0;
        assert_eq!(fmi2SerializedFMUstateSize(inst.c, s, &mut n), OK);
        let mut blob = vec![0 as std::ffi::c_char; n];
        assert_eq!(fmi2SerializeFMUstate(inst.c, s, blob.as_mut_ptr(), n), OK);
        // Somewhere else, then back: the frozen modes come back with the state.
        inst.set_states(&[0.0, 0.0, 0.0, -0.3, 0.0, 0.0]);
        inst.event();
        assert_ne!(inst.derivatives(), dx);
        assert_eq!(fmi2SetFMUstate(inst.c, s), OK);
        assert_eq!((inst.derivatives(), inst.indicators()), (dx, z));
        let other = Instance::new_me("me-other", false);
        let mut s2: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2DeSerializeFMUstate(other.c, blob.as_ptr(), n, &mut s2), OK);
        assert_eq!(fmi2SetFMUstate(other.c, s2), OK);
        assert_eq!((other.derivatives(), other.indicators()), (dx, z));
        // A Co-Simulation instance refuses the Model Exchange blob.
        let cs = Instance::new("cs", true);
        let mut s3: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2DeSerializeFMUstate(cs.c, blob.as_ptr(), n, &mut s3), ERROR);
        assert!(errors(&cs).iter().any(|m| m.contains("of a Model Exchange instance")));
        assert_eq!(fmi2FreeFMUstate(inst.c, &mut s), OK);
    }
}

/// A random point of the validated envelope (|omega| <= 20 rad/s).
fn random_point(rng: &mut Rng) -> ([f64; NX], [f64; 2]) {
    let sc = [1.0, 1.0, 3.0, 0.5, 0.05, 1.0];
    let mut x = [0.0; NX];
    for i in 0..NX {
        x[i] = sc[i] * rng.next();
    }
    (x, [20.0 * rng.next(), 20.0 * rng.next()])
}

const ALL_KNOWNS: [u32; 8] = [vr::X, vr::Y, vr::PSI, vr::VX, vr::VY, vr::YAW_RATE, vr::OMEGA_L, vr::OMEGA_R];

fn unknowns() -> Vec<u32> {
    DERIVATIVE_VRS.iter().chain(OUTPUT_VRS.iter()).copied().collect()
}

/// The values of all unknowns at (x, omega) with the instance's modes as they are.
fn values(inst: &Instance, x: &[f64; NX], om: [f64; 2]) -> Vec<f64> {
    assert_eq!(inst.set_real_many(&INPUT_VRS, &om), OK);
    assert_eq!(inst.set_real_many(&STATE_VRS, x), OK);
    inst.get_reals(&unknowns())
}

fn cs_time(inst: &Instance) -> f64 {
    let mut t = 0.0;
    assert_eq!(unsafe { fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, &mut t) }, OK);
    t
}

impl Instance {
    fn set_real_many(&self, vrs: &[u32], v: &[f64]) -> fmi2Status {
        unsafe { fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
}

/// Checks the C API's Jacobian against Richardson-extrapolated central
/// differences of the same instance. Returns (entries checked, entries
/// skipped as not smooth around the point).
fn check_against_differences(inst: &Instance, x: &[f64; NX], om: [f64; 2], worst: &mut f64) -> (usize, usize) {
    let unk = unknowns();
    let (mut checked, mut skipped) = (0, 0);
    let f0 = values(inst, x, om);
    let cols: Vec<Vec<f64>> = (0..8)
        .map(|j| {
            let mut seed = [0.0; 8];
            seed[j] = 1.0;
            inst.dd(&unk, &ALL_KNOWNS, &seed)
        })
        .collect();
    // Per row, the largest entry (columns scaled by the knowns' magnitudes):
    // an entry far below it is compared relative to it (differences cannot
    // resolve it better).
    let colscale = [1.0, 1.0, 1.0, 0.1, 0.01, 0.1, 1.0, 1.0];
    let rowmax: Vec<f64> =
        (0..unk.len()).map(|i| (0..8).map(|j| (cols[j][i] * colscale[j]).abs()).fold(0.0, f64::max)).collect();
    for (j, &known) in ALL_KNOWNS.iter().enumerate() {
        let exact = &cols[j];
        let scale = if j < NX { [1.0, 1.0, 1.0, 0.1, 0.01, 0.1][j] } else { 1.0 };
        let cd = |h: f64| -> Vec<f64> {
            let (mut xp, mut xm, mut op, mut omm) = (*x, *x, om, om);
            if j < NX {
                xp[j] += h;
                xm[j] -= h;
            } else {
                op[j - NX] += h;
                omm[j - NX] -= h;
            }
            let (fp, fm) = (values(inst, &xp, op), values(inst, &xm, omm));
            fp.iter().zip(&fm).map(|(a, b)| (a - b) / (2.0 * h)).collect()
        };
        let h = 1e-4 * scale;
        let (d1, d2) = (cd(h), cd(h / 2.0));
        for i in 0..unk.len() {
            let rich = (4.0 * d2[i] - d1[i]) / 3.0;
            let mag = exact[i].abs().max(rich.abs()).max(1e-4 * rowmax[i] / colscale[j]).max(1e-9);
            // Smooth around the point: the two step sizes agree.
            if (d1[i] - d2[i]).abs() > 1e-5 * mag {
                skipped += 1;
                continue;
            }
            // Rounding in the differences: a few ulps of the value over h.
            let noise = 1e-14 * f0[i].abs() / h;
            let rel = ((exact[i] - rich).abs() - noise).max(0.0) / mag;
            *worst = worst.max(rel);
            assert!(rel <= 1e-6, "d {:?} / d {known}: exact {} vs differences {rich} (rel {rel:e}) at x {x:?} omega {om:?}", unk[i], exact[i]);
            checked += 1;
        }
    }
    (checked, skipped)
}

#[test]
fn directional_derivatives_through_the_c_api_are_exact_in_both_interfaces() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for lateral in [0i32, 1] {
        let mut me = Instance::new_me("dd-me", false);
        let mut cs = Instance::new("dd-cs", false);
        for inst in [&mut me, &mut cs] {
            assert_eq!(unsafe { fmi2SetInteger(inst.c, &vr::LATERAL_LAW, 1, &lateral) }, OK);
            inst.setup_and_init(0.0);
        }
        unsafe { assert_eq!(fmi2EnterContinuousTimeMode(me.c), OK) };
        let o = Options { lateral_law: if lateral == 0 { LateralLaw::Coulomb } else { LateralLaw::ShearDisplacement }, ..Options::default() };
        let c = Consts::new(&Params::default(), &o);
        let (mut checked, mut skipped, mut worst) = (0, 0, 0.0f64);
        for _ in 0..60 {
            let (x, om) = random_point(&mut rng);
            // ME: the modes chosen at the point, then frozen.
            let _ = values(&me, &x, om);
            me.event();
            let (a, b) = check_against_differences(&me, &x, om, &mut worst);
            checked += a;
            skipped += b;
            // The C API gives model::deriv's exact values, with the frozen modes.
            let modes = hybrid::modes_at(&c, &x, om);
            let lin = deriv::linearize(&c, &x, om, Some(&modes.0));
            let _ = values(&me, &x, om);
            for j in 0..8 {
                let mut seed = [0.0; 8];
                seed[j] = 1.0;
                let d = me.dd(&DERIVATIVE_VRS, &ALL_KNOWNS, &seed);
                for i in 0..NX {
                    let e = if j < NX { lin.a[i][j] } else { lin.b[i][j - NX] };
                    assert!((d[i] - e).abs() <= 1e-12 * e.abs().max(1.0), "A/B[{i}][{j}]: {} vs {e}", d[i]);
                }
            }
            // CS (no way to set its state through the C API): after a step
            // with random inputs, the C API gives model::deriv's values with
            // the modes chosen at the point (what fmi2GetReal returns).
            let t = cs.get_reals(&[vr::X])[0] * 0.0 + cs_time(&cs);
            assert_eq!(cs.set_real(vr::OMEGA_L, om[0]), OK);
            assert_eq!(cs.set_real(vr::OMEGA_R, om[1]), OK);
            assert_eq!(cs.do_step(t, 0.02), OK);
            let xs = cs.get_reals(&STATE_VRS);
            let xs: [f64; NX] = xs.try_into().unwrap();
            let lin = deriv::linearize(&c, &xs, om, None);
            for j in 0..8 {
                let mut seed = [0.0; 8];
                seed[j] = 1.0;
                let d = cs.dd(&unknowns(), &ALL_KNOWNS, &seed);
                for i in 0..NX + deriv::N_OUTPUTS {
                    let e = match (i < NX, j < NX) {
                        (true, true) => lin.a[i][j],
                        (true, false) => lin.b[i][j - NX],
                        (false, true) => lin.c[i - NX][j],
                        (false, false) => lin.d[i - NX][j - NX],
                    };
                    assert!((d[i] - e).abs() <= 1e-12 * e.abs().max(1.0), "CS J[{i}][{j}]: {} vs {e}", d[i]);
                }
            }
        }
        println!("lateral law {lateral}: {checked} Jacobian entries within 1e-6 of central differences (worst {worst:.1e}), {skipped} not smooth around the point");
        assert!(checked as f64 >= 0.9 * (checked + skipped) as f64, "{checked} checked, {skipped} skipped");
    }
}

#[test]
fn directional_derivative_arguments_are_checked() {
    let mut inst = Instance::new("dd-args", true);
    inst.setup_and_init(0.0);
    let mut out = [0.0; 2];
    let s = |c: fmi2Component, u: &[u32], k: &[u32], seed: &[f64], out: &mut [f64]| unsafe {
        fmi2GetDirectionalDerivative(c, u.as_ptr(), u.len(), k.as_ptr(), k.len(), seed.as_ptr(), out.as_mut_ptr())
    };
    for (u, k, seed, msg) in [
        (vec![vr::M], vec![vr::VX], vec![1.0], "m (value reference 109) is not an output or a state derivative"),
        (vec![vr::AX], vec![vr::M], vec![1.0], "m (value reference 109) is not an input or a continuous state"),
        (vec![vr::AX], vec![vr::AX], vec![1.0], "ax (value reference 16) is not an input or a continuous state"),
        (vec![vr::AX], vec![vr::VX], vec![f64::NAN], "dvKnown[0] = NaN is not finite"),
        (vec![9999], vec![vr::VX], vec![1.0], "unknown value reference 9999"),
    ] {
        assert_eq!(s(inst.c, &u, &k, &seed, &mut out), ERROR, "{msg}");
        let e = errors(&inst);
        assert!(e.iter().any(|m| m.contains(msg)), "{msg}: {e:?}");
        assert_eq!(unsafe { fmi2Reset(inst.c) }, OK);
        inst.setup_and_init(0.0);
    }
    let s = unsafe { fmi2GetDirectionalDerivative(inst.c, std::ptr::null(), 2, [vr::VX].as_ptr(), 1, [1.0].as_ptr(), out.as_mut_ptr()) };
    assert_eq!(s, ERROR);
    assert!(errors(&inst).iter().any(|m| m.contains("NULL")));
}

/// The value references the generated `<ModelStructure>` says an unknown
/// depends on in continuous time (states and inputs).
fn declared_ct(v: &model_description::Variable) -> Vec<u32> {
    if STATE_VRS.contains(&v.value_reference) {
        return vec![v.value_reference];
    }
    v.depends.unwrap().iter().copied().filter(|d| STATE_VRS.contains(d) || INPUT_VRS.contains(d)).collect()
}

#[test]
fn declared_dependencies_match_the_jacobian_sparsity() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let rows: Vec<&model_description::Variable> = DERIVATIVE_VRS
        .iter()
        .chain(OUTPUT_VRS.iter())
        .map(|&r| model_description::lookup(BaseType::Real, r).unwrap())
        .collect();
    // seen[i][j]: entry (row i, known j) nonzero somewhere.
    let mut seen = vec![[false; 8]; rows.len()];
    let laws = [
        (LateralLaw::Coulomb, Contact::Track),
        (LateralLaw::ShearDisplacement, Contact::Track),
        (LateralLaw::ShearDisplacement, Contact::Wheels),
    ];
    for (lateral, contact) in laws {
        for coupling in [true, false] {
            let c = Consts::new(&Params::default(), &Options { lateral_law: lateral, coupling, contact, ..Options::default() });
            for _ in 0..3000 {
                let (x, om) = random_point(&mut rng);
                let lin = deriv::linearize(&c, &x, om, None);
                for (i, v) in rows.iter().enumerate() {
                    let declared = declared_ct(v);
                    for (j, &known) in ALL_KNOWNS.iter().enumerate() {
                        let e = match (i < NX, j < NX) {
                            (true, true) => lin.a[i][j],
                            (true, false) => lin.b[i][j - NX],
                            (false, true) => lin.c[i - NX][j],
                            (false, false) => lin.d[i - NX][j - NX],
                        };
                        if e != 0.0 {
                            seen[i][j] = true;
                            assert!(declared.contains(&known), "{} depends on {known} (= {e}) but does not declare it", v.name);
                        }
                    }
                }
            }
        }
    }
    for (i, v) in rows.iter().enumerate() {
        for (j, &known) in ALL_KNOWNS.iter().enumerate() {
            if declared_ct(v).contains(&known) {
                assert!(seen[i][j], "{} declares a dependency on {known} that is zero at every point", v.name);
            }
        }
    }
}

/// InitialUnknowns: an initial value (state, derivative, output) changes
/// with a parameter only if the declaration lists it (directly, or through
/// the start of a state it depends on).
#[test]
fn declared_initialization_dependencies_cover_every_parameter_that_matters() {
    let md = model_description::xml::ModelDescription::new(&model_description::INFO);
    let unknowns: Vec<&model_description::Variable> =
        md.initial_unknown_indices().into_iter().map(|i| &VARIABLES[i - 1]).collect();
    let params: Vec<&model_description::Variable> = VARIABLES.iter().filter(|v| v.causality == Causality::Parameter).collect();
    let base = |m: &mut TrackedVehicle| {
        m.params.v0 = 0.15;
        m.params.psi0 = 0.4;
        m.params.x0 = 1.0;
        m.params.y0 = -2.0;
        m.omega = [3.0, 1.5];
    };
    let eval = |m: &mut TrackedVehicle| -> Vec<f64> {
        assert!(m.exit_initialization().is_ok());
        unknowns.iter().map(|v| m.real(v.value_reference).unwrap()).collect()
    };
    for (lateral, contact) in [(0, Contact::Track), (1, Contact::Track), (1, Contact::Wheels)] {
        let mut m0 = TrackedVehicle::new();
        base(&mut m0);
        m0.options.lateral_law = if lateral == 0 { LateralLaw::Coulomb } else { LateralLaw::ShearDisplacement };
        m0.options.contact = contact;
        let y0 = eval(&mut m0.clone());
        for p in &params {
            let mut m = m0.clone();
            let changed = match p.kind {
                Kind::Real { start: Some(s), max, .. } => {
                    let x = if s == 0.0 { 0.01 } else { s * 1.01 };
                    let x = if max.is_some_and(|mx| x > mx) { s * 0.99 } else { x };
                    m.set_real(p.value_reference, x).is_ok()
                }
                Kind::Integer { max, .. } => {
                    // Another value in range: 0 <-> 1 for the options, a count up (or down at its max).
                    let cur = m.get_integer(p.value_reference).unwrap();
                    let other = if cur <= 1 { 1 - cur } else if max.is_some_and(|mx| cur >= mx) { cur - 1 } else { cur + 1 };
                    m.set_value(BaseType::Integer, p.value_reference, Value::Integer(other)).is_ok()
                }
                Kind::Boolean { .. } => {
                    let cur = m.get_boolean(p.value_reference).unwrap();
                    m.set_value(BaseType::Boolean, p.value_reference, Value::Boolean(!cur)).is_ok()
                }
                _ => false,
            };
            assert!(changed, "{}", p.name);
            if m.options.contact == Contact::Wheels && m.options.lateral_law == LateralLaw::Coulomb {
                // The wheel contact needs lateral law 1 (refused at initialization).
                assert!(m.exit_initialization().is_err(), "{}", p.name);
                continue;
            }
            let y = eval(&mut m);
            let p_index = md.index_of(p.value_reference).unwrap();
            for (k, v) in unknowns.iter().enumerate() {
                if y[k].to_bits() != y0[k].to_bits() {
                    let deps = md.init_dependencies(v).unwrap();
                    assert!(deps.contains(&p_index), "initial {} changes with {} but InitialUnknowns does not list it", v.name, p.name);
                }
            }
        }
    }
}

/// The FMI Compliance Checker's Model Exchange loop (its fmi2_me_sim.c):
/// explicit Euler with the fixed step `h`, fmi2CompletedIntegratorStep after
/// each step, a state event when an indicator's product with its value after
/// the last event is < 0 (detected at the end of the step, not located), the
/// event iteration, the states read again
/// when the FMU says it changed them. Returns the states after every step,
/// the number of events and of events that changed the states.
fn checker_euler(inst: &Instance, h: f64, t_end: f64) -> (Vec<[f64; NX]>, usize, usize) {
    let mut x = inst.states();
    let mut z_prev = inst.indicators();
    let (mut events, mut resets) = (0, 0);
    let mut out = vec![x];
    let n = (t_end / h).round() as usize;
    for k in 1..=n {
        let dx = inst.derivatives();
        assert_eq!(unsafe { fmi2SetTime(inst.c, k as f64 * h) }, OK);
        for i in 0..NX {
            x[i] += h * dx[i];
        }
        inst.set_states(&x);
        let z = inst.indicators();
        let (mut enter, mut term) = (7, 7);
        assert_eq!(unsafe { fmi2CompletedIntegratorStep(inst.c, 1, &mut enter, &mut term) }, OK);
        assert_eq!((enter, term), (0, 0));
        if z.iter().zip(&z_prev).any(|(a, b)| a * b < 0.0) {
            let info = inst.event();
            assert_eq!(info.new_discrete_states_needed, 0, "one pass of the event update suffices");
            events += 1;
            if info.values_changed != 0 {
                resets += 1;
                x = inst.states();
            }
            z_prev = inst.indicators();
        }
        out.push(x);
    }
    (out, events, resets)
}

/// Issue 17 item 4: from the default V0 = 0.228 m/s with stopped tracks, the
/// checker's Euler at h = 10 ms alternated vx = ±0.07 m/s for ever (±5e-3 at
/// 1 ms). The step that jumps across the stiction band is now recognised at
/// its event and the velocity set to 0 where the traction holds the vehicle
/// (hybrid::event_update): vx is exactly 0 from then on. X is off the
/// co-simulation by Euler's own error, less than one step's travel h·V0
/// (the first step alone travels 2.28 mm at 10 ms; the vehicle stops after
/// 1.74 mm): the 1e-4 m of the issue needs h < 0.9 ms, see docs/model.md.
#[test]
fn explicit_euler_without_event_location_comes_to_rest() {
    let v0 = Params::default().v0;
    for law in [0, 1] {
        let mut cs = Instance::new("cs", false);
        let set_law = |inst: &Instance| unsafe {
            let (r, v) = (vr::LATERAL_LAW, law);
            assert_eq!(fmi2SetInteger(inst.c, &r, 1, &v), OK);
        };
        set_law(&cs);
        cs.setup_and_init(0.0);
        for k in 0..100 {
            assert_eq!(cs.do_step(k as f64 * 0.01, 0.01), OK);
        }
        let x_cs = cs.get_reals(&[vr::X])[0];
        assert_eq!(cs.get_reals(&[vr::VX])[0], 0.0, "co-simulation at rest");
        for h in [0.01, 0.001, 1e-4] {
            let mut me = Instance::new_me("me", false);
            set_law(&me);
            me.me_init();
            let mut info = EventInfo::default();
            unsafe {
                assert_eq!(fmi2NewDiscreteStates(me.c, &mut info), OK);
                assert_eq!(info.values_changed, 0, "nothing to project at the initial point");
                assert_eq!(fmi2EnterContinuousTimeMode(me.c), OK);
            }
            let (xs, events, resets) = checker_euler(&me, h, 1.0);
            let last = xs.last().unwrap();
            let rest_from = xs.iter().position(|x| x[3] == 0.0).expect("comes to rest");
            println!(
                "law {law} Euler h = {h}: at rest (vx = 0) from t = {:.4} s, X = {:.6e} m (CS {x_cs:.6e}, \
                 ME - CS = {:.3e} m), {events} events, {resets} with the states changed",
                rest_from as f64 * h,
                last[0],
                last[0] - x_cs
            );
            assert!(xs[rest_from..].iter().all(|x| x[3] == 0.0 && x[4] == 0.0 && x[5] == 0.0 && x[0] == last[0]));
            assert!(rest_from as f64 * h < 0.03, "stops within the braking time (15 ms) and two steps");
            assert_eq!(resets, 1, "one projection");
            assert!(last[0] > x_cs && last[0] - x_cs < h * v0, "X {} vs {x_cs}: Euler's error is below h V0", last[0]);
        }
    }
}

/// Where the traction cannot hold the vehicle, the velocity is not touched:
/// tracks reversed at −4 rad/s (r·ω = −0.1 m/s) from V0 = 0.228 m/s drive
/// the vehicle through zero and backwards under the same Euler.
#[test]
fn explicit_euler_through_a_driven_reversal_is_not_projected() {
    for h in [0.01, 0.001] {
        let mut me = Instance::new_me("me", false);
        assert_eq!(me.set_real_many(&[vr::OMEGA_L, vr::OMEGA_R], &[-4.0, -4.0]), OK);
        me.me_init();
        let mut info = EventInfo::default();
        unsafe {
            assert_eq!(fmi2NewDiscreteStates(me.c, &mut info), OK);
            assert_eq!(fmi2EnterContinuousTimeMode(me.c), OK);
        }
        let (xs, events, resets) = checker_euler(&me, h, 1.0);
        let tail = &xs[xs.len() / 2..];
        let mean_u = tail.iter().map(|x| x[3]).sum::<f64>() / tail.len() as f64;
        println!("reversal, Euler h = {h}: mean vx over the last 0.5 s {mean_u:.4} m/s, {events} events, {resets} projections");
        assert_eq!(resets, 0);
        assert!(mean_u < -0.05, "drives backwards: mean vx {mean_u}");
    }
}

/// A point the importer sets (fmi2SetContinuousStates, event mode: the
/// linearization recipe of the README, CasADi's reference point, the
/// harness's MeModel) is never projected, even where an integrator's step
/// to it would be: only fmi2CompletedIntegratorStep makes it an
/// integrator's step.
#[test]
fn a_point_the_importer_sets_is_not_projected() {
    let mut me = Instance::new_me("me", false);
    me.me_init();
    let mut info = EventInfo::default();
    unsafe {
        assert_eq!(fmi2NewDiscreteStates(me.c, &mut info), OK);
        assert_eq!(fmi2EnterContinuousTimeMode(me.c), OK);
    }
    // Modes now u Sliding(+) (V0 = 0.228 m/s); the point: u = -0.07 m/s,
    // stopped tracks, where the rest holds.
    let x = [0.003, 0.0, 0.0, -0.07, 0.0, 0.0];
    me.set_states(&x);
    let info = me.event();
    assert_eq!(info.values_changed, 0);
    assert_eq!(me.states(), x, "the point the importer set");
    assert!(me.derivatives()[3] > 10.0, "modes chosen there: Sliding(-), braking");
    // The same point as an integrator's step: projected.
    me.set_states(&[0.003, 0.0, 0.0, 0.07, 0.0, 0.0]);
    me.event();
    me.set_states(&x);
    let (mut enter, mut term) = (7, 7);
    assert_eq!(unsafe { fmi2CompletedIntegratorStep(me.c, 1, &mut enter, &mut term) }, OK);
    let info = me.event();
    assert_eq!(info.values_changed, 1);
    assert_eq!(me.states(), [0.003, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(me.derivatives(), [0.0; NX], "at rest, held");
    // The flag is spent by the event update: a second event leaves the state.
    assert_eq!(me.event().values_changed, 0);
}
