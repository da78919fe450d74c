//! The wheel contact (issue 16 item 2, docs/model.md eqs (28)–(31), `contact
//! = 1`): the numerics contract of docs/model.md "Numerics" as model_lateral.rs
//! asserts it for the track (converged default solver, communication-step
//! independence, rest stays rest, no chatter, mirror symmetry), no yaw dead
//! zone, and the C API in Co-Simulation and Model Exchange (the refused
//! combination with lateral law 0 included).
//!
//! Figures: `cargo test --release -p tracked_vehicle --test model_wheels -- --ignored --nocapture`.

#[path = "conformance_ffi.rs"]
mod ffi;
mod common;

use common::{envelope, grid, max_pos_diff, run, Inp};
use ffi::*;
use model_description::vr;
use tracked_vehicle::model::*;

/// The paper's vehicle on two wheels per side (the start values of n_wheels, a_w).
fn paper() -> Params {
    Params::default()
}

/// Husky-like (model_lateral.rs) on its 2 x 2 wheels at +-wheelbase/2 = +-l, 6-cm patches.
fn husky() -> Params {
    Params {
        m: 50.0,
        r: 0.165,
        b: 0.2775,
        l: 0.256,
        i_z: 5.95,
        a: 0.05,
        k: 0.025,
        k_y: 0.025,
        v0: 0.0,
        n_wheels: 2,
        a_w: 0.06,
        ..Params::default()
    }
}

fn wheels() -> Options {
    Options { contact: Contact::Wheels, ..Options::default() }
}

fn reference() -> Options {
    Options { rtol: 1e-10, atol: 1e-13, h_max: 1e-4, ..wheels() }
}

/// The default solver (h_max 10 ms): within 1e-5 m of the converged
/// reference, and communication steps 1 ms vs 100 ms within 1e-5 m, over 10 s.
fn contract(base: Params, names: &[&str]) {
    let env = envelope();
    for name in names {
        let (_, v0, inp) = *env.iter().find(|c| c.0 == *name).expect(name);
        let p = Params { v0, ..base };
        let r = run(p, reference(), 0.1, 10.0, inp);
        let a = run(p, wheels(), 0.001, 10.0, inp);
        let b = run(p, wheels(), 0.1, 10.0, inp);
        let (e, ab) = (max_pos_diff(&b, &r), max_pos_diff(&a, &b));
        assert!(e < 1e-5 && ab < 1e-5, "{name}: default solver {e:e} m from the reference, 1 ms vs 100 ms comm steps {ab:e} m");
    }
}

#[test]
fn wheels_contract_paper_steps_pivots_ramps_reversals() {
    contract(
        paper(),
        &["paper 4/4", "paper 4/2", "step 20/10", "step 20/-20 pivot", "pivot 5/-5", "ramp 0..20 turn", "turn reversal 6/2 -> -2/-6", "sine +-20"],
    );
}

#[test]
fn wheels_contract_paper_stops_and_standing_still() {
    contract(paper(), &["full stop at 3 s", "turn then stop", "stop-and-go turning", "standing still"]);
}

/// The Husky inside its envelope (|omega| <= 6 rad/s: 1 m/s at r = 0.165 m; the
/// envelope's 20 rad/s would be 3.3 m/s).
#[test]
fn wheels_contract_husky() {
    contract(
        husky(),
        &["paper 4/2", "pivot 5/-5", "turn reversal 6/2 -> -2/-6", "reversal 4 -> -4 at 3 s", "turn then stop", "stop-and-go turning"],
    );
}

#[test]
fn wheels_rest_stays_exactly_rest_and_a_stop_ends_exactly_at_rest() {
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let o = Options { solver, ..wheels() };
        let p = Params { v0: 0.0, x0: 0.3, y0: -1.25, psi0: 0.7, ..paper() };
        let mut m = TrackedVehicle::with(p, o).unwrap();
        let s0 = m.state;
        for dt in [0.01, 0.001, 0.1, 0.0037] {
            m.simulate(dt, 100, |_| [0.0, 0.0], |_| {}).unwrap();
        }
        assert_eq!(m.state.map(f64::to_bits), s0.map(f64::to_bits), "{solver:?}");
    }
    for p in [paper(), husky()] {
        let mut m = TrackedVehicle::with(p, wheels()).unwrap();
        m.simulate(0.01, 300, |_| [4.0, 1.0], |_| {}).unwrap();
        assert!(m.state[3] > 0.01 && m.state[5].abs() > 0.01, "{:?}", m.state);
        m.simulate(0.01, 500, |_| [0.0, 0.0], |_| {}).unwrap();
        assert_eq!(m.state[3..].iter().map(|x| x.to_bits()).collect::<Vec<_>>(), [0u64; 3]);
        let at_rest = m.state;
        m.simulate(0.01, 100, |_| [0.0, 0.0], |_| {}).unwrap();
        assert_eq!(m.state, at_rest);
        let s = m.signals();
        assert_eq!([s.ax, s.ay, s.f_tl, s.f_tr, s.d_s, s.current_l, s.power_r], [0.0; 7]);
    }
}

#[test]
fn wheels_no_chatter_in_steady_driving_and_turning() {
    for p in [paper(), Params { v0: 0.0, ..husky() }] {
        for om in [[4.0, 4.0], [1.0, 1.0], [4.0, 3.0], [1.0, 0.8]] {
            let mut m = TrackedVehicle::with(Params { v0: 0.0, ..p }, wheels()).unwrap();
            let mut tail = vec![];
            m.simulate(0.001, 3000, |_| om, |m| tail.push([m.state[3], m.state[5]])).unwrap();
            let tail = &tail[2000..];
            for k in 0..2 {
                let (lo, hi) = tail.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x[k]), b.max(x[k])));
                assert!(hi - lo < 1e-6 * tail[0][k].abs().max(1e-1), "{om:?}: component {k} varies by {:e} over the last second", hi - lo);
                let d: Vec<f64> = tail.windows(2).map(|w| w[1][k] - w[0][k]).collect();
                let changes = d.windows(2).filter(|w| w[0] * w[1] < 0.0 && w[0].abs().max(w[1].abs()) > 1e-15).count();
                assert!(changes <= 2, "{om:?}: component {k} changes direction {changes} times");
            }
        }
    }
}

#[test]
fn wheels_equal_speeds_go_straight_and_runs_mirror_bitwise() {
    let inp: Inp = |t| {
        let g = grid(t);
        let w = if g < 4.0 { 5.0 * g } else if g < 7.0 { -8.0 } else { 0.0 };
        [w, w]
    };
    for p in [paper(), husky()] {
        let mut m = TrackedVehicle::with(Params { v0: 0.0, ..p }, wheels()).unwrap();
        m.simulate(0.01, 1000, inp, |m| {
            let s = m.state;
            assert!(s[1] == 0.0 && s[2] == 0.0 && s[4] == 0.0 && s[5] == 0.0, "{s:?}");
        })
        .unwrap();
        let f: Inp = |t| if grid(t) < 4.0 { [6.0, 2.0] } else { [-2.0, -6.0] };
        let g: Inp = |t| if grid(t) < 4.0 { [2.0, 6.0] } else { [-6.0, -2.0] };
        for n in [1, 2, 3] {
            let p = Params { n_wheels: n, ..p };
            let mut a = TrackedVehicle::with(p, wheels()).unwrap();
            let mut b = TrackedVehicle::with(p, wheels()).unwrap();
            for _ in 0..600 {
                a.simulate(0.01, 1, f, |_| {}).unwrap();
                b.simulate(0.01, 1, g, |_| {}).unwrap();
                let (sa, sb) = (a.state, b.state);
                assert_eq!((sa[0].to_bits(), sa[3].to_bits()), (sb[0].to_bits(), sb[3].to_bits()));
                for i in [1, 2, 4, 5] {
                    assert_eq!(sa[i].to_bits(), (-sb[i]).to_bits(), "n {n} component {i}");
                }
            }
            assert!(a.state[2].abs() > 0.1);
        }
    }
}

/// Yaw rate after 30 s at constant inputs.
fn steady_yaw(p: Params, om: [f64; 2]) -> (f64, f64) {
    let mut m = TrackedVehicle::with(p, wheels()).unwrap();
    m.simulate(0.1, 300, |_| om, |_| {}).unwrap();
    let c = rhs::Consts::new(&p, &wheels());
    let d = rhs::velocity_rhs(&c, m.state[3], m.state[4], m.state[5], om);
    (m.state[5], d.dvel.iter().fold(0.0f64, |a, x| a.max(x.abs())))
}

#[test]
fn wheels_no_dead_zone_husky_at_0_4_m_per_s() {
    let p = husky();
    let w0 = 0.4 / p.r;
    let mut prev: Option<(f64, f64)> = None;
    let mut dws: Vec<f64> = (-10..=10).map(|k| 0.05 * k as f64).collect();
    dws.extend([-1e-2, -1e-3, 1e-3, 1e-2]);
    dws.sort_by(f64::total_cmp);
    for dw in dws {
        let om = [w0 - 0.5 * dw, w0 + 0.5 * dw];
        let (r, res) = steady_yaw(p, om);
        assert!(res < 1e-9, "dw {dw}: not steady after 30 s ({res:e})");
        if let Some((dp, rp)) = prev {
            assert!(r > rp, "yaw rate not increasing from dw {dp} ({rp:e}) to {dw} ({r:e})");
        }
        if dw != 0.0 {
            let kin = p.r * dw / (2.0 * p.b);
            assert!(r / kin > 0.2 && r / kin < 1.0, "dw {dw}: r {r:e}, kinematic {kin:e}");
            let (m, _) = steady_yaw(p, [om[1], om[0]]);
            assert_eq!((-r).to_bits(), m.to_bits(), "dw {dw}: mirror");
        } else {
            assert_eq!(r, 0.0);
        }
        prev = Some((dw, r));
    }
}

#[test]
fn lateral_law_0_with_wheels_is_refused_with_a_clear_message() {
    let e = TrackedVehicle::with(Params::default(), Options { lateral_law: LateralLaw::Coulomb, ..wheels() }).unwrap_err();
    assert!(e.message().contains("contact = 1 (wheels) needs lateral_law = 1"), "{}", e.message());
    for me in [false, true] {
        let inst = if me { Instance::new_me("w-refused", true) } else { Instance::new("w-refused", true) };
        unsafe {
            assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
            let (zero, one) = (0, 1);
            assert_eq!(fmi2SetInteger(inst.c, &vr::LATERAL_LAW, 1, &zero), OK);
            assert_eq!(fmi2SetInteger(inst.c, &vr::CONTACT, 1, &one), OK);
            assert_eq!(fmi2ExitInitializationMode(inst.c), ERROR);
        }
        let msgs = inst.env.take();
        assert!(
            msgs.iter().any(|m| m.status == ERROR && m.text.contains("fmi2ExitInitializationMode") && m.text.contains("needs lateral_law = 1")),
            "{msgs:?}"
        );
    }
}

/// The C API runs the wheel contact as the Rust API does (Co-Simulation, bitwise), and
/// Model Exchange gives the same derivatives and outputs at the same states.
#[test]
fn wheel_contact_through_the_c_api_in_both_interfaces() {
    let sched: [(f64, f64); 6] = [(4.0, 4.0), (4.0, 2.0), (-3.0, 3.0), (0.0, 0.0), (20.0, 10.0), (-5.0, -5.0)];
    let outs = output_vrs();
    let p = Params { n_wheels: 3, a_w: 0.04, ..Params::default() };
    let o = wheels();
    let mut rust = TrackedVehicle::with(p, o).unwrap();
    let mut cs = Instance::new("w-cs", false);
    let mut me = Instance::new_me("w-me", false);
    for (inst, is_me) in [(&mut cs, false), (&mut me, true)] {
        unsafe {
            assert_eq!(fmi2SetupExperiment(inst.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(inst.c), OK);
            if is_me {
                // The modes chosen at every evaluation, as in Co-Simulation (the states
                // are set from the CS run, not integrated: no event iteration between).
                let pointwise = 1;
                assert_eq!(fmi2SetInteger(inst.c, &vr::MODE_SELECTION, 1, &pointwise), OK);
            }
            let (one, three) = (1, 3);
            assert_eq!(fmi2SetInteger(inst.c, &vr::CONTACT, 1, &one), OK);
            assert_eq!(fmi2SetInteger(inst.c, &vr::N_WHEELS, 1, &three), OK);
            // Finite in initialization mode.
            let y = inst.get_reals(&outs);
            assert!(y.iter().all(|x| x.is_finite()), "{y:?}");
        }
        assert_eq!(inst.set_real(vr::A_W, 0.04), OK);
        unsafe { assert_eq!(fmi2ExitInitializationMode(inst.c), OK, "{:?}", inst.env.take()) };
    }
    unsafe {
        let mut info = EventInfo::default();
        assert_eq!(fmi2NewDiscreteStates(me.c, &mut info), OK);
        assert_eq!(fmi2EnterContinuousTimeMode(me.c), OK);
    }
    let c = rhs::Consts::new(&p, &o);
    let mut t = 0.0;
    let mut r_max = 0.0f64;
    for (k, (l, r)) in sched.iter().enumerate() {
        for _ in 0..10 {
            assert_eq!(cs.set_real(vr::OMEGA_L, *l), OK);
            assert_eq!(cs.set_real(vr::OMEGA_R, *r), OK);
            assert_eq!(cs.do_step(t, 0.05), OK, "{:?}", cs.env.take());
            rust.omega = [*l, *r];
            tracked_vehicle::slave::CoSimulation::do_step(&mut rust, 0.05).unwrap();
            t += 0.05;
            let y = cs.get_reals(&outs);
            let yr: Vec<f64> = outs.iter().map(|&v| rust.real(v).unwrap()).collect();
            assert_eq!(y.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), yr.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), "step {k}");
            assert!(y.iter().all(|x| x.is_finite()));
            // ME at the CS state and inputs: the model's derivatives and outputs.
            let x = rust.state;
            unsafe {
                assert_eq!(fmi2SetContinuousStates(me.c, x.as_ptr(), 6), OK);
                let ins = [vr::OMEGA_L, vr::OMEGA_R];
                assert_eq!(fmi2SetReal(me.c, ins.as_ptr(), 2, [*l, *r].as_ptr()), OK);
                let mut dx = [0.0; 6];
                assert_eq!(fmi2GetDerivatives(me.c, dx.as_mut_ptr(), 6), OK);
                let (d, _) = rhs::eval(&c, &x, [*l, *r]);
                assert_eq!(dx.map(f64::to_bits), d.map(f64::to_bits));
            }
            r_max = r_max.max(rust.state[5].abs());
            let ym = me.get_reals(&outs);
            assert_eq!(ym.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), y.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        }
    }
    assert!(r_max > 0.1, "it turned: {r_max}");
}

/// Figures for docs/model.md (print only).
#[test]
#[ignore]
fn figures() {
    let env = envelope();
    for (pname, base) in [("paper", paper()), ("husky", husky())] {
        for (name, v0, inp) in &env {
            let p = Params { v0: *v0, ..base };
            let r = run(p, reference(), 0.1, 10.0, *inp);
            let a = run(p, wheels(), 0.001, 10.0, *inp);
            let b = run(p, wheels(), 0.01, 10.0, *inp);
            let c = run(p, wheels(), 0.1, 10.0, *inp);
            let last = r.last().unwrap();
            println!(
                "{pname} {name:32} err(10ms) {:.2e} err(100ms) {:.2e} | 1v100 {:.2e} | end X {:.5} Y {:.5} psi {:.5}",
                max_pos_diff(&b, &r),
                max_pos_diff(&c, &r),
                max_pos_diff(&a, &c),
                last[0],
                last[1],
                last[2]
            );
        }
    }
    // Solver work per simulated ms with 1-ms steps (the cost benchmark's manoeuvres).
    let mans: [(&str, f64, Inp); 3] = [
        ("4_2", 0.228, |_| [4.0, 2.0]),
        ("stopgo", 0.0, |t| if ((t + 1e-7).floor() as i64) % 2 == 0 { [1.0, 0.6] } else { [0.0, 0.0] }),
        ("slalom", 0.1, |t| {
            let s = 1.5 * (2.0 * std::f64::consts::PI * t / 4.0).sin();
            [3.0 + s, 3.0 - s]
        }),
    ];
    for (mname, v0, inp) in mans {
        for solver in [SolverKind::FixedBs3, SolverKind::Default] {
            for contact in [Contact::Track, Contact::Wheels] {
                let o = Options { solver, contact, ..Options::default() };
                let mut m = TrackedVehicle::with(Params { v0, ..paper() }, o).unwrap();
                let (mut steps, mut evals) = (0u64, 0u64);
                m.simulate(1e-3, 10_000, inp, |m| {
                    steps += m.last_stats.steps + m.last_stats.rejected;
                    evals += m.last_stats.evals;
                })
                .unwrap();
                println!("{mname} {solver:?} {contact:?}: {:.3} steps/ms, {:.2} evals/ms", steps as f64 / 1e4, evals as f64 / 1e4);
            }
        }
    }
    let p = husky();
    let w0 = 0.4 / p.r;
    for dw in [1e-3, 0.02, 0.1, 0.5, 1.0, 2.0] {
        let om = [w0 - dw / 2.0, w0 + dw / 2.0];
        let (rw, _) = steady_yaw(p, om);
        let mut m = TrackedVehicle::with(p, Options::default()).unwrap();
        m.simulate(0.1, 300, |_| om, |_| {}).unwrap();
        let (rs, _) = steady_yaw(Params { k: 0.0025, k_y: 0.0025, ..p }, om);
        // The track's eq (5) loads each track with m g: the same traction capacity on
        // wheels needs tan(phi) twice as large.
        let (rt, _) = steady_yaw(Params { phi: (2.0 * p.phi.tan()).atan(), ..p }, om);
        println!(
            "husky dw {dw:5}: r wheels {rw:+.4e} (k = k_y = 2.5 mm: {rs:+.4e}; 2 tan phi: {rt:+.4e}) track {:+.4e} kinematic {:+.4e}",
            m.state[5],
            p.r * dw / (2.0 * p.b)
        );
    }
}
