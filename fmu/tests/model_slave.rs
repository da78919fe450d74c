//! The model through the FMI traits (`Model`, `CoSimulation`): outputs in
//! every phase, validation, error paths that leave the state untouched,
//! serialization, reset, the caches of the fast path.

use model_description::{vr, BaseType, Kind, Value, VARIABLES};
use tracked_vehicle::model::*;
use tracked_vehicle::slave::{CoSimulation, Model, ModelError};

const SIGNALS: [u32; 7] = [
    vr::AX,
    vr::AY,
    vr::SLIP_L,
    vr::SLIP_R,
    vr::F_TL,
    vr::F_TR,
    vr::D_S,
];

fn signal_values(s: &Signals) -> [f64; 7] {
    [s.ax, s.ay, s.slip_l, s.slip_r, s.f_tl, s.f_tr, s.d_s]
}

fn outputs_match_rhs(m: &mut TrackedVehicle) {
    let state: State = [vr::X, vr::Y, vr::PSI, vr::VX, vr::VY, vr::YAW_RATE].map(|v| m.real(v).unwrap());
    let omega = [m.real(vr::OMEGA_L).unwrap(), m.real(vr::OMEGA_R).unwrap()];
    let (_, sig) = rhs::derivatives(&m.params, &m.options, &state, omega);
    for (v, expect) in SIGNALS.iter().zip(signal_values(&sig)) {
        assert_eq!(m.real(*v).unwrap(), expect, "vr {v}");
    }
}

#[test]
fn outputs_before_initialization_follow_parameters_and_inputs() {
    let mut m = TrackedVehicle::new();
    m.set_real(vr::X0, 1.5).unwrap();
    m.set_real(vr::Y0, -2.0).unwrap();
    m.set_real(vr::PSI0, 0.25).unwrap();
    m.set_real(vr::V0, 0.1).unwrap();
    m.set_real(vr::OMEGA_L, 4.0).unwrap();
    m.set_real(vr::OMEGA_R, 2.0).unwrap();
    assert_eq!(
        [
            m.real(vr::X).unwrap(),
            m.real(vr::Y).unwrap(),
            m.real(vr::PSI).unwrap(),
            m.real(vr::VX).unwrap()
        ],
        [1.5, -2.0, 0.25, 0.1]
    );
    // r*omega = 0.1 = u on the left track: zero slip; the right track brakes.
    assert_eq!(m.real(vr::SLIP_L).unwrap(), 0.0);
    assert!((m.real(vr::SLIP_R).unwrap() + 0.5).abs() < 1e-15);
    assert!(m.real(vr::F_TR).unwrap() < 0.0 && m.real(vr::AX).unwrap() < 0.0);
    outputs_match_rhs(&mut m);
    // A parameter change is visible at once.
    m.set_real(vr::V0, 0.0).unwrap();
    assert_eq!(m.real(vr::VX).unwrap(), 0.0);
    assert!(m.real(vr::SLIP_L).unwrap() > 0.0);
    outputs_match_rhs(&mut m);
    m.exit_initialization().unwrap();
    assert_eq!(m.real(vr::X).unwrap(), 1.5);
    outputs_match_rhs(&mut m);
}

#[test]
fn outputs_after_steps_match_state_and_current_inputs() {
    for solver in [0, 1] {
        let mut m = TrackedVehicle::new();
        m.set_integer(vr::SOLVER, solver).unwrap();
        m.exit_initialization().unwrap();
        m.set_real(vr::OMEGA_L, 4.0).unwrap();
        m.set_real(vr::OMEGA_R, 2.0).unwrap();
        for _ in 0..50 {
            m.do_step(0.01).unwrap();
            outputs_match_rhs(&mut m);
        }
        assert!((m.time() - 0.5).abs() < 1e-12);
        let before = m.real(vr::F_TL).unwrap();
        m.set_real(vr::OMEGA_L, 0.0).unwrap();
        assert!(
            m.real(vr::F_TL).unwrap() < 0.0 && before > 0.0,
            "signals follow the new input at once"
        );
        outputs_match_rhs(&mut m);
    }
}

#[test]
fn exit_initialization_names_unusable_parameters() {
    let positive = [
        ("r", vr::R),
        ("A", vr::A),
        ("k", vr::K),
        ("b", vr::B),
        ("l", vr::L),
        ("I", vr::I),
        ("m", vr::M),
        ("g", vr::G),
        ("v_eps", vr::V_EPS),
        ("r_eps", vr::R_EPS),
        ("h", vr::H),
        ("rtol", vr::RTOL),
        ("atol", vr::ATOL),
        ("mu_y", vr::MU_Y),
    ];
    // The values are written behind the setters' back (the setters refuse
    // them, see parameters_outside_their_declared_range_are_refused_when_set),
    // so exit_initialization still has to catch them.
    for (name, v) in positive {
        for bad in [0.0, -1.0] {
            let mut m = TrackedVehicle::new();
            assert_eq!(m.set_unchecked(BaseType::Real, v, Value::Real(bad)), Ok(true));
            match m.exit_initialization() {
                Err(ModelError::Error(msg)) => assert!(msg.contains(&format!("parameter {name} =")), "{name}: {msg}"),
                other => panic!("{name} = {bad}: {other:?}"),
            }
            assert!(!m.initialized);
        }
    }
    for (name, v, bad) in [
        ("phi", vr::PHI, std::f64::consts::FRAC_PI_2),
        ("phi", vr::PHI, -0.1),
        ("c", vr::C, -1.0),
        ("mu_x", vr::MU_X, -0.1),
    ] {
        let mut m = TrackedVehicle::new();
        assert_eq!(m.set_unchecked(BaseType::Real, v, Value::Real(bad)), Ok(true));
        match m.exit_initialization() {
            Err(ModelError::Error(msg)) => {
                assert!(msg.contains(&format!("parameter {name} =")), "{msg}")
            }
            other => panic!("{name} = {bad}: {other:?}"),
        }
    }
    // Inside its declared range but still unusable: mu_y = 0 (min 0) gives no
    // lateral resistance at all; refused at initialization, not when set.
    let mut m = TrackedVehicle::new();
    m.set_real(vr::MU_Y, 0.0).unwrap();
    assert!(matches!(m.exit_initialization(), Err(ModelError::Error(msg)) if msg.contains("parameter mu_y =")));
    // Out of range written directly: refused with the declared range.
    let mut m = TrackedVehicle::new();
    m.params.r = 20.0;
    assert!(matches!(m.exit_initialization(),
        Err(ModelError::Error(msg)) if msg.contains("parameter r = 20.0 is outside its declared range [0.0001, 10.0]")));
    // Non-finite values are refused when set.
    let mut m = TrackedVehicle::new();
    assert!(m.set_real(vr::M, f64::NAN).is_err());
    assert!(m.set_real(vr::OMEGA_L, f64::INFINITY).is_err());
    assert_eq!(m.real(vr::M).unwrap(), 1.7);
    // The experiment tolerance overrides rtol, and is validated like it.
    m.setup_experiment(0.0, None, Some(1e-8));
    assert_eq!(m.real(vr::RTOL).unwrap(), 1e-8);
    m.setup_experiment(0.0, None, Some(0.0));
    assert!(matches!(m.exit_initialization(), Err(ModelError::Error(msg)) if msg.contains("rtol")));
    // Start values from the table pass.
    let mut m = TrackedVehicle::new();
    m.exit_initialization().unwrap();
}

/// Issue 8: `k` below its declared minimum was accepted (and ran 0.5 s per
/// 10-ms step); every parameter outside its declared min/max is now refused
/// when set, with a message naming the variable and its range.
#[test]
fn parameters_outside_their_declared_range_are_refused_when_set() {
    for v in VARIABLES {
        let (min, max) = match v.kind {
            Kind::Real { min, max, .. } if v.causality == model_description::Causality::Parameter => (min, max),
            _ => continue,
        };
        for (bound, outside) in [(min, min.map(|m| m - m.abs().max(1e-3) * 0.5)), (max, max.map(|m| m + m.abs().max(1e-3) * 0.5))] {
            let (Some(bound), Some(x)) = (bound, outside) else { continue };
            let mut m = TrackedVehicle::new();
            let before = m.clone();
            let err = m.set_real(v.value_reference, x).unwrap_err();
            let msg = err.message();
            assert!(msg.starts_with(&format!("{} = ", v.name)) && msg.contains("outside its declared range"), "{msg}");
            assert!(msg.contains(&format!("{bound:?}")), "{msg} names the bound {bound:?}");
            assert_eq!(m, before, "{}: a refused value changes nothing", v.name);
            m.set_real(v.value_reference, bound).unwrap();
        }
    }
    let mut m = TrackedVehicle::new();
    let e = m.set_real(vr::K, 1e-7).unwrap_err();
    assert_eq!(e.message(), "k = 1e-7 is outside its declared range [1e-6, 10.0]");
    for (v, bad) in [(vr::TRACTION_LAW, 2), (vr::SOLVER, -1)] {
        let e = m.set_integer(v, bad).unwrap_err();
        assert!(e.message().contains("outside its declared range [0, 1]"), "{e:?}");
    }
    // Outputs cannot be set; unknown references are named.
    assert!(m.set_real(vr::X, 1.0).unwrap_err().message().contains("is an output"));
    assert!(m.set_real(9999, 1.0).unwrap_err().message().contains("9999"));
}

#[test]
fn start_values_are_the_table() {
    let mut m = TrackedVehicle::new();
    for v in VARIABLES {
        if let Kind::Real { start: Some(s), .. } = v.kind {
            assert_eq!(m.real(v.value_reference).unwrap(), s, "{}", v.name);
        }
        if v.kind.base_type() == BaseType::Integer {
            let _ = m.get_integer(v.value_reference).unwrap();
        }
    }
    assert_eq!(m.get_integer(vr::SOLVER).unwrap(), 1);
    assert_eq!(m.get_integer(vr::TRACTION_LAW).unwrap(), 0);
    assert!(m.get_boolean(vr::COUPLING).unwrap());
}

fn stepped() -> TrackedVehicle {
    let mut m = TrackedVehicle::new();
    m.exit_initialization().unwrap();
    m.set_real(vr::OMEGA_L, 4.0).unwrap();
    m.set_real(vr::OMEGA_R, 2.0).unwrap();
    for _ in 0..30 {
        m.do_step(0.01).unwrap();
    }
    m
}

#[test]
fn bad_steps_and_inputs_leave_the_state_unchanged() {
    let mut m = stepped();
    let before = m.clone();
    for step in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(m.do_step(step), Err(ModelError::Error(_))),
            "step {step}"
        );
        assert_eq!(m, before);
    }
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        m.omega[1] = bad;
        let err = m.do_step(0.01).unwrap_err();
        assert!(
            matches!(&err, ModelError::Error(msg) if msg.contains("omega_R")),
            "{err:?}"
        );
        m.omega[1] = before.omega[1];
        assert_eq!(m, before);
    }
    // A solver failure (non-finite values produced) is reported as a
    // discard (issue 8: a smaller step may succeed), state kept.
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let mut m = stepped();
        m.options.solver = solver;
        m.state[3] = 1e308;
        m.state[5] = 1e308;
        let before = m.clone();
        assert!(
            matches!(m.do_step(0.01), Err(ModelError::Discard(_))),
            "{solver:?}"
        );
        assert_eq!(m, before);
    }
    // Absurdly many fixed steps are refused rather than run for hours: a
    // discard too, and a shorter step then runs.
    let mut m = stepped();
    m.options.solver = SolverKind::FixedBs3;
    m.options.h = 1e-7;
    let before = m.clone();
    assert!(matches!(m.do_step(1e3), Err(ModelError::Discard(msg)) if msg.contains("steps")));
    assert_eq!(m, before);
    m.do_step(1e-4).unwrap();
    assert_eq!(m.last_stats.steps, 1000);
    // Before initialization stepping is refused.
    let mut m = TrackedVehicle::new();
    assert!(m.do_step(0.01).is_err());
}

#[test]
fn serialize_restores_bit_for_bit() {
    for solver in [0, 1] {
        let mut m = TrackedVehicle::new();
        m.set_integer(vr::SOLVER, solver).unwrap();
        m.set_real(vr::RTOL, 1e-7).unwrap();
        m.exit_initialization().unwrap();
        m.set_real(vr::OMEGA_L, 6.0).unwrap();
        m.set_real(vr::OMEGA_R, 1.0).unwrap();
        for _ in 0..123 {
            m.do_step(0.0075).unwrap();
        }
        let mut blob = vec![];
        m.serialize_state(&mut blob);
        let run = |m: &mut TrackedVehicle| {
            let mut trace = vec![];
            for k in 0..200 {
                m.set_real(vr::OMEGA_L, if k < 100 { 6.0 } else { -3.0 })
                    .unwrap();
                m.do_step(0.0075).unwrap();
                trace.push((m.state.map(f64::to_bits), m.time.to_bits()));
            }
            trace
        };
        let first = run(&mut m);
        // Restore into a fresh instance with other settings.
        let mut r = TrackedVehicle::new();
        r.set_real(vr::M, 3.0).unwrap();
        r.deserialize_state(&blob).unwrap();
        assert_eq!(r.real(vr::M).unwrap(), 1.7);
        assert_eq!(r.real(vr::RTOL).unwrap(), 1e-7);
        assert_eq!(r.get_integer(vr::SOLVER).unwrap(), solver);
        assert_eq!(run(&mut r), first);
        // And into the same instance.
        m.deserialize_state(&blob).unwrap();
        assert_eq!(run(&mut m), first);
    }
}

#[test]
fn deserialize_rejects_bad_bytes_and_keeps_the_model() {
    let mut m = stepped();
    let mut blob = vec![];
    m.serialize_state(&mut blob);
    let before = m.clone();
    let mut cases: Vec<Vec<u8>> = vec![
        vec![],
        blob[..blob.len() - 1].to_vec(),
        [blob.clone(), vec![0]].concat(),
    ];
    let mut bad_tag = blob.clone();
    bad_tag[0] ^= 1;
    cases.push(bad_tag);
    let mut bad_len = blob.clone();
    bad_len[8] ^= 1;
    cases.push(bad_len);
    for flag in 12..16 {
        let mut b = blob.clone();
        b[flag] = 7;
        cases.push(b);
    }
    let mut nan = blob.clone();
    let at = nan.len() - 8 * 4;
    nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    cases.push(nan);
    for bytes in cases {
        assert!(
            m.deserialize_state(&bytes).is_err(),
            "{} bytes accepted",
            bytes.len()
        );
        assert_eq!(m, before);
    }
}

#[test]
fn fresh_instance_reproduces_a_run_bit_for_bit() {
    let run = || {
        let mut m = TrackedVehicle::new();
        m.setup_experiment(0.0, Some(5.0), None);
        m.exit_initialization().unwrap();
        let mut trace = vec![];
        for k in 0..500 {
            let t = k as f64 * 0.01;
            m.set_real(vr::OMEGA_L, 4.0 * (t * 2.0).sin()).unwrap();
            m.set_real(vr::OMEGA_R, 3.0).unwrap();
            m.do_step(0.01).unwrap();
            trace.push(m.state.map(f64::to_bits));
        }
        trace
    };
    let a = run();
    // Another instance in between, with other settings, shares nothing.
    let mut other = TrackedVehicle::new();
    other.set_real(vr::H, 0.01).unwrap();
    other.exit_initialization().unwrap();
    other.set_real(vr::OMEGA_L, 20.0).unwrap();
    other.do_step(1.0).unwrap();
    assert_eq!(run(), a);
}

#[test]
fn fixed_ode3_communication_points() {
    // 10 ms at h = 1 ms: exactly 10 steps; 10.5 ms: 10 + one shorter.
    let mut m = TrackedVehicle::new();
    m.set_integer(vr::SOLVER, 0).unwrap();
    m.exit_initialization().unwrap();
    m.set_real(vr::OMEGA_L, 4.0).unwrap();
    m.set_real(vr::OMEGA_R, 4.0).unwrap();
    for _ in 0..100 {
        m.do_step(0.01).unwrap();
        assert_eq!(m.last_stats.steps, 10);
    }
    m.do_step(0.0105).unwrap();
    assert_eq!(m.last_stats.steps, 11);
    m.do_step(0.0004).unwrap();
    assert_eq!(m.last_stats.steps, 1);
}

#[test]
fn do_step_rechecks_parameters() {
    let mut m = stepped();
    m.params.m = 0.0;
    let before = m.clone();
    assert!(
        matches!(m.do_step(0.01), Err(ModelError::Error(msg)) if msg.contains("parameter m ="))
    );
    assert_eq!(m, before);
}
