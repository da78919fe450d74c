//! No allocation on the fast path (issue 9 item 4): fmi2SetReal,
//! fmi2DoStep, fmi2GetReal (and Get/SetInteger, Get/SetBoolean) through the
//! exported C functions allocate nothing once an instance runs, with both
//! solvers; neither do fmi2GetFMUstate into an existing state and
//! fmi2SetFMUstate, nor the Model Exchange loop. Counted by a global allocator that counts the
//! allocations of the calling thread (the FMU is linked into this test
//! binary, so its allocations go through it).

#[path = "conformance_ffi.rs"]
mod ffi;

use ffi::*;
use model_description::vr;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCS.with(|n| n.get());
    let r = f();
    (ALLOCS.with(|n| n.get()) - before, r)
}

#[test]
fn the_control_loop_allocates_nothing() {
    // Both solvers, the track and the wheel contact.
    for (solver, contact) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let inst = Instance::new("alloc", false);
        unsafe {
            assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
            assert_eq!(fmi2SetInteger(inst.c, &vr::SOLVER, 1, &solver), OK);
            assert_eq!(fmi2SetInteger(inst.c, &vr::CONTACT, 1, &contact), OK);
            assert_eq!(fmi2ExitInitializationMode(inst.c), OK);
        }
        let ins = [vr::OMEGA_L, vr::OMEGA_R];
        let outs = output_vrs();
        let mut y = vec![0.0; outs.len()];
        let (mut n_int, mut n_bool) = (0, 0);
        let mut t = 0.0;
        let mut step = |k: usize| unsafe {
            let u = [4.0, 2.0 + (k % 5) as f64];
            assert_eq!(fmi2SetReal(inst.c, ins.as_ptr(), 2, u.as_ptr()), OK);
            assert_eq!(fmi2DoStep(inst.c, t, 1e-3, 1), OK);
            t += 1e-3;
            assert_eq!(fmi2GetReal(inst.c, outs.as_ptr(), outs.len(), y.as_mut_ptr()), OK);
            assert_eq!(fmi2GetInteger(inst.c, &vr::SOLVER, 1, &mut n_int), OK);
            assert_eq!(fmi2GetBoolean(inst.c, &vr::COUPLING, 1, &mut n_bool), OK);
        };
        // Warm up (first calls may size what is reused later).
        for k in 0..10 {
            step(k);
        }
        let (n, ()) = allocations(|| (10..1010).for_each(&mut step));
        assert_eq!(n, 0, "solver {solver} contact {contact}: {n} allocations in 1000 control loops");
        assert!(y.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn fmu_state_get_and_set_allocate_nothing() {
    let mut inst = Instance::new("alloc-state", false);
    inst.setup_and_init(0.0);
    assert_eq!(inst.do_step(0.0, 0.05), OK);
    unsafe {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
        let mut size = 0;
        assert_eq!(fmi2SerializedFMUstateSize(inst.c, s, &mut size), OK);
        let mut buf = vec![0 as std::ffi::c_char; size];
        let (n, ()) = allocations(|| {
            for _ in 0..100 {
                assert_eq!(fmi2GetFMUstate(inst.c, &mut s), OK);
                assert_eq!(fmi2SetFMUstate(inst.c, s), OK);
                assert_eq!(fmi2SerializeFMUstate(inst.c, s, buf.as_mut_ptr(), size), OK);
                assert_eq!(fmi2DeSerializeFMUstate(inst.c, buf.as_ptr(), size, &mut s), OK);
            }
        });
        assert_eq!(n, 0, "{n} allocations in 100 get/set/serialize/deserialize rounds");
        assert_eq!(fmi2FreeFMUstate(inst.c, &mut s), OK);
    }
}

/// The Model Exchange integration loop (set time, states, inputs; get
/// derivatives, event indicators, outputs; completed step; a directional
/// derivative; an event iteration every 50 steps) allocates nothing.
#[test]
fn the_model_exchange_loop_allocates_nothing() {
    for contact in [0, 1] {
        model_exchange_loop(contact);
    }
}

fn model_exchange_loop(contact: i32) {
    let inst = Instance::new_me("alloc-me", false);
    unsafe {
        assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
        assert_eq!(fmi2SetInteger(inst.c, &vr::CONTACT, 1, &contact), OK);
        assert_eq!(fmi2ExitInitializationMode(inst.c), OK);
    }
    let ins = [vr::OMEGA_L, vr::OMEGA_R];
    let outs = output_vrs();
    let mut y = vec![0.0; outs.len()];
    let ders = [vr::DER_X, vr::DER_Y, vr::DER_PSI, vr::DER_VX, vr::DER_VY, vr::DER_YAW_RATE];
    let knowns = [vr::X, vr::Y, vr::PSI, vr::VX, vr::VY, vr::YAW_RATE, vr::OMEGA_L, vr::OMEGA_R];
    let seed = [0.0, 0.0, 0.1, 1.0, 0.2, 0.3, 1.0, -1.0];
    let (mut x, mut dx, mut z, mut dd) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
    let mut info = EventInfo::default();
    unsafe {
        assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
        assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
    }
    let mut step = |k: usize| unsafe {
        let u = [4.0, 2.0 + (k % 5) as f64 * 0.1];
        assert_eq!(fmi2SetReal(inst.c, ins.as_ptr(), 2, u.as_ptr()), OK);
        assert_eq!(fmi2GetContinuousStates(inst.c, x.as_mut_ptr(), 6), OK);
        assert_eq!(fmi2GetDerivatives(inst.c, dx.as_mut_ptr(), 6), OK);
        for i in 0..6 {
            x[i] += 1e-4 * dx[i];
        }
        assert_eq!(fmi2SetTime(inst.c, k as f64 * 1e-4), OK);
        assert_eq!(fmi2SetContinuousStates(inst.c, x.as_ptr(), 6), OK);
        assert_eq!(fmi2GetEventIndicators(inst.c, z.as_mut_ptr(), 6), OK);
        let (mut enter, mut term) = (0, 0);
        assert_eq!(fmi2CompletedIntegratorStep(inst.c, 1, &mut enter, &mut term), OK);
        assert_eq!(fmi2GetReal(inst.c, outs.as_ptr(), outs.len(), y.as_mut_ptr()), OK);
        let s = fmi2GetDirectionalDerivative(inst.c, ders.as_ptr(), 6, knowns.as_ptr(), 8, seed.as_ptr(), dd.as_mut_ptr());
        assert_eq!(s, OK);
        if k % 50 == 0 {
            assert_eq!(fmi2EnterEventMode(inst.c), OK);
            assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
            assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
        }
    };
    for k in 0..10 {
        step(k);
    }
    let (n, ()) = allocations(|| (10..1010).for_each(&mut step));
    assert_eq!(n, 0, "contact {contact}: {n} allocations in 1000 Model Exchange steps");
    assert!(y.iter().all(|v| v.is_finite()));
}

#[test]
fn the_counter_counts() {
    let (n, v) = allocations(|| vec![1u8; 100]);
    assert_eq!((n, v.len()), (1, 100));
}
