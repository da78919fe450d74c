//! Motor currents and electrical power (issue 16 item 1, docs/model.md eqs
//! (24)–(27)) through the exported C functions: the outputs `current_L`,
//! `current_R`, `power_L`, `power_R` are eqs (24)–(27) of the model's own
//! tractive forces and inputs (Co-Simulation and Model Exchange alike),
//! finite in initialization mode, mirror-symmetric bitwise, of the right
//! sign when driving and when braking, and set by the drivetrain
//! parameters alone (the motion does not change with them). Their exact
//! derivatives and declared dependencies are checked with every other
//! output's in model_exchange.rs and model_derivatives.rs.

#[path = "conformance_ffi.rs"]
mod ffi;

use ffi::*;
use model_description::vr;
use tracked_vehicle::model::Params;

const DT_VRS: [u32; 4] = [vr::CURRENT_L, vr::CURRENT_R, vr::POWER_L, vr::POWER_R];

/// Eqs (24)–(27) written out (the drivetrain parameters' start values unless given).
fn by_hand(p: &Params, v_eps: f64, f_t: f64, omega: f64) -> (f64, f64) {
    let th = (omega * p.r / v_eps).tanh();
    let tau = f_t * p.r + p.tau_c * th + p.b_v * omega;
    let (g, eta) = (p.gear_ratio, p.eta_gear);
    // The two branches of eq (25), blended through omega = 0 by tanh(omega/omega_c).
    let motoring = tau / (g * eta);
    let regen = tau * eta / g;
    let w = 0.5 * (1.0 + th * tau.signum());
    let tau_m = if tau == 0.0 { 0.0 } else { w * motoring + (1.0 - w) * regen };
    let i = tau_m / p.k_t + p.i_0 * th;
    let u = p.r_a * i + p.k_t * g * omega;
    (i, u * i)
}

fn run(inst: &mut Instance, om: [f64; 2], t_end: f64, h: f64, mut each: impl FnMut(&Instance)) {
    let mut t = 0.0;
    assert_eq!(inst.set_real(vr::OMEGA_L, om[0]), OK);
    assert_eq!(inst.set_real(vr::OMEGA_R, om[1]), OK);
    while t < t_end - 1e-12 {
        assert_eq!(inst.do_step(t, h), OK, "{:?}", inst.env.take());
        t += h;
        each(inst);
    }
}

#[test]
fn currents_and_power_are_eqs_24_to_27_of_the_tractive_forces() {
    let p = Params::default();
    for lateral in [0i32, 1] {
        let mut inst = Instance::new("dt", false);
        assert_eq!(unsafe { fmi2SetInteger(inst.c, &vr::LATERAL_LAW, 1, &lateral) }, OK);
        inst.setup_and_init(0.0);
        let mut n = 0;
        run(&mut inst, [4.0, 2.0], 3.0, 0.05, |inst| {
            let y = inst.get_reals(&[vr::F_TL, vr::F_TR, vr::CURRENT_L, vr::CURRENT_R, vr::POWER_L, vr::POWER_R]);
            for (k, (f, om)) in [(y[0], 4.0), (y[1], 2.0)].into_iter().enumerate() {
                let (i, pw) = by_hand(&p, 0.01, f, om);
                assert!((y[2 + k] - i).abs() <= 1e-12 * i.abs().max(1.0), "side {k}: I {} vs {i}", y[2 + k]);
                assert!((y[4 + k] - pw).abs() <= 1e-12 * pw.abs().max(1.0), "side {k}: P {} vs {pw}", y[4 + k]);
            }
            n += 1;
        });
        assert_eq!(n, 60);
    }
}

#[test]
fn straight_run_at_constant_speed_draws_the_rolling_resistance_current() {
    // Paper 4/4 after 10 s (steady, the default solver): each track pulls
    // half the rolling resistance, F_T = mu_x m g / 2, so
    // I = (F_T r + tau_c + b_v omega)/(G eta k_t) + I_0 on both sides, bitwise equal.
    let p = Params::default();
    let mut inst = Instance::new("dt-straight", false);
    inst.setup_and_init(0.0);
    run(&mut inst, [4.0, 4.0], 10.0, 0.1, |_| {});
    let y = inst.get_reals(&[vr::F_TL, vr::F_TR, vr::CURRENT_L, vr::CURRENT_R, vr::POWER_L, vr::POWER_R, vr::AX]);
    assert_eq!((y[0].to_bits(), y[2].to_bits(), y[4].to_bits()), (y[1].to_bits(), y[3].to_bits(), y[5].to_bits()));
    let f_roll = p.mu_x * p.m * p.g / 2.0;
    assert!((y[0] - f_roll).abs() < 1e-6 * f_roll, "steady: F_T {} vs mu_x m g / 2 = {f_roll}", y[0]);
    let expect = (f_roll * p.r + p.tau_c + p.b_v * 4.0) / (p.gear_ratio * p.eta_gear * p.k_t) + p.i_0;
    assert!((y[2] - expect).abs() < 1e-5 * expect, "I {} vs {expect}", y[2]);
    assert!((y[2] - 0.3480595).abs() < 1e-6, "{}", y[2]); // 0.0520925 N.m / (30 x 0.7 x 0.01) + 0.1 A
    let u = p.r_a * y[2] + p.k_t * p.gear_ratio * 4.0;
    assert!((y[4] - u * y[2]).abs() < 1e-12 && y[4] > 0.0);
}

#[test]
fn braking_regenerates_and_reverse_driving_draws_negative_current() {
    // The paper's start: V0 = 0.228 m/s faster than r omega = 0.1 m/s, so the tracks brake
    // (F_T < 0 while omega > 0): the wheels drive the motors, power flows back.
    let mut inst = Instance::new("dt-brake", false);
    inst.setup_and_init(0.0);
    run(&mut inst, [4.0, 4.0], 0.002, 0.002, |_| {});
    let y = inst.get_reals(&[vr::F_TL, vr::CURRENT_L, vr::POWER_L]);
    assert!(y[0] < -1.0 && y[1] < 0.0 && y[2] < 0.0, "braking: F_T {} I {} P {}", y[0], y[1], y[2]);
    // Driving backwards from rest: the motors' torque acts backwards (I < 0), power drawn (P > 0).
    let mut inst = Instance::new("dt-reverse", false);
    assert_eq!(inst.set_real(vr::V0, 0.0), OK);
    inst.setup_and_init(0.0);
    run(&mut inst, [-4.0, -4.0], 0.5, 0.05, |_| {});
    let y = inst.get_reals(&[vr::F_TL, vr::CURRENT_L, vr::POWER_L]);
    assert!(y[0] < 0.0 && y[1] < 0.0 && y[2] > 0.0, "reverse: F_T {} I {} P {}", y[0], y[1], y[2]);
}

#[test]
fn mirror_runs_swap_the_sides_bitwise() {
    let mut a = Instance::new("dt-a", false);
    let mut b = Instance::new("dt-b", false);
    a.setup_and_init(0.0);
    b.setup_and_init(0.0);
    for (k, (l, r)) in [(4.0, 2.0), (6.0, -1.0), (-3.0, 0.0), (0.0, 0.0)].into_iter().enumerate() {
        let t = k as f64 * 0.5;
        for (inst, om) in [(&mut a, [l, r]), (&mut b, [r, l])] {
            assert_eq!(inst.set_real(vr::OMEGA_L, om[0]), OK);
            assert_eq!(inst.set_real(vr::OMEGA_R, om[1]), OK);
            assert_eq!(inst.do_step(t, 0.5), OK);
        }
        let (ya, yb) = (a.get_reals(&DT_VRS), b.get_reals(&DT_VRS));
        assert_eq!(ya.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), [yb[1], yb[0], yb[3], yb[2]].map(f64::to_bits));
    }
}

#[test]
fn finite_in_initialization_mode_and_model_exchange_gives_the_same_values() {
    for me in [false, true] {
        let inst = if me { Instance::new_me("dt-me", false) } else { Instance::new("dt-cs", false) };
        unsafe {
            assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
        }
        let om = [3.0, -1.0];
        let ins = [vr::OMEGA_L, vr::OMEGA_R];
        assert_eq!(unsafe { fmi2SetReal(inst.c, ins.as_ptr(), 2, om.as_ptr()) }, OK);
        let y = inst.get_reals(&DT_VRS);
        assert!(y.iter().all(|x| x.is_finite()), "initialization mode: {y:?}");
        // A change of a drivetrain parameter in initialization mode shows at once.
        let k_t = 0.02;
        assert_eq!(unsafe { fmi2SetReal(inst.c, &vr::K_T, 1, &k_t) }, OK);
        let z = inst.get_reals(&DT_VRS);
        assert!(z.iter().all(|x| x.is_finite()) && z[0] != y[0]);
        unsafe { assert_eq!(fmi2ExitInitializationMode(inst.c), OK) };
        if me {
            unsafe {
                let mut info = EventInfo::default();
                assert_eq!(fmi2NewDiscreteStates(inst.c, &mut info), OK);
                assert_eq!(fmi2EnterContinuousTimeMode(inst.c), OK);
                let x = [0.0, 0.0, 0.3, 0.02, 0.004, -0.2];
                assert_eq!(fmi2SetContinuousStates(inst.c, x.as_ptr(), 6), OK);
            }
            let y = inst.get_reals(&[vr::F_TL, vr::F_TR, vr::CURRENT_L, vr::CURRENT_R, vr::POWER_L, vr::POWER_R]);
            let p = Params { k_t, ..Params::default() };
            for (k, (f, w)) in [(y[0], om[0]), (y[1], om[1])].into_iter().enumerate() {
                let (i, pw) = by_hand(&p, 0.01, f, w);
                assert!((y[2 + k] - i).abs() <= 1e-12 * i.abs().max(1.0), "ME side {k}: {} vs {i}", y[2 + k]);
                assert!((y[4 + k] - pw).abs() <= 1e-12 * pw.abs().max(1.0), "ME side {k}: {} vs {pw}", y[4 + k]);
            }
            assert!(y[2] > 0.0 && y[3] < 0.0, "driving forward left, backward right: {y:?}");
        }
    }
}

#[test]
fn the_drivetrain_parameters_change_the_currents_only() {
    // Same inputs, other drivetrain: the motion and the forces are bitwise the same.
    let outs = output_vrs();
    let mut runs = vec![];
    for (name, value) in [("none", 0.0), ("G", 50.0), ("R_a", 0.5), ("b_v", 0.01)] {
        let mut inst = Instance::new("dt-par", false);
        let vr_ = match name {
            "G" => Some(vr::GEAR_RATIO),
            "R_a" => Some(vr::R_A),
            "b_v" => Some(vr::B_V),
            _ => None,
        };
        if let Some(v) = vr_ {
            assert_eq!(inst.set_real(v, value), OK);
        }
        inst.setup_and_init(0.0);
        let mut ys = vec![];
        run(&mut inst, [4.0, 1.0], 1.0, 0.1, |inst| ys.push(inst.get_reals(&outs)));
        runs.push(ys);
    }
    let is_dt = |k: usize| DT_VRS.contains(&outs[k]);
    for r in &runs[1..] {
        for (a, b) in runs[0].iter().zip(r) {
            for k in 0..outs.len() {
                if is_dt(k) {
                    continue;
                }
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "output {k}");
            }
        }
        // Currents (G) or power (all three) differ.
        let last = |y: &Vec<Vec<f64>>| y.last().unwrap().clone();
        let (a, b) = (last(&runs[0]), last(r));
        let k_pow = outs.iter().position(|&v| v == vr::POWER_L).unwrap();
        assert_ne!(a[k_pow], b[k_pow]);
    }
}
