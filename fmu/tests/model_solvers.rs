//! Solver and physics checks on whole runs (docs/model.md "Numerics" and "Checks
//! that follow from the physics").
//!
//! Reference for "converged": the default solver at rtol = 1e-10, atol =
//! 1e-13, h = 0.1 ms (checked against fixed BS3 at h = 1e-6 s in
//! `model_explore.rs`, agreement < 2e-8 m). Kept to modest cost in debug
//! builds: envelope cases are split over several tests.

use tracked_vehicle::model::rhs::{self, Mode};
use tracked_vehicle::model::*;

mod common;
use common::{envelope, grid, max_pos_diff, Inp};

/// The paper's Coulomb lateral law (`lateral_law = 0`): these tests were written for it and
/// keep testing it now that the default is law 1 (law 1 has its own in model_lateral.rs).
fn law0() -> Options {
    Options {
        lateral_law: LateralLaw::Coulomb,
        ..Options::default()
    }
}

fn reference() -> Options {
    Options {
        rtol: 1e-10,
        atol: 1e-13,
        h_max: 1e-4,
        ..law0()
    }
}

/// Run `t_end` seconds at communication step `dt`; states every 100 ms.
fn run(o: Options, v0: f64, dt: f64, t_end: f64, inp: Inp) -> Vec<State> {
    let p = Params {
        v0,
        ..Params::default()
    };
    let mut m = TrackedVehicle::with(p, o).unwrap();
    let n = (t_end / dt).round() as usize;
    let every = (0.1 / dt).round() as usize;
    let mut out = vec![];
    let mut k = 0;
    m.simulate(dt, n, inp, |m| {
        k += 1;
        if k % every == 0 {
            out.push(m.state)
        }
    })
    .unwrap();
    out
}

fn final_state(o: Options, v0: f64, omega: [f64; 2]) -> TrackedVehicle {
    let p = Params {
        v0,
        ..Params::default()
    };
    let mut m = TrackedVehicle::with(p, o).unwrap();
    m.simulate(0.01, 1000, |_| omega, |_| {}).unwrap();
    m
}

/// Largest position difference |dX|, |dY| between two sampled runs.
/// The default solver with its step capped at 1 ms (`h_max = 0.001`): about
/// 10x the steps of the default cap and an order of magnitude more accurate.
fn capped_1ms() -> Options {
    Options {
        h_max: 0.001,
        ..law0()
    }
}

fn check_against_reference(names: &[&str]) {
    let env = envelope();
    for n in names {
        assert!(env.iter().any(|c| c.0 == *n), "no envelope case named {n:?}");
    }
    for (name, v0, inp) in env.into_iter().filter(|c| names.contains(&c.0)) {
        let r = run(reference(), v0, 0.1, 10.0, inp);
        let d = run(capped_1ms(), v0, 0.01, 10.0, inp);
        let e = max_pos_diff(&d, &r);
        assert!(
            e < 2e-6,
            "{name}: default solver differs from the reference by {e:e} m"
        );
    }
}

#[test]
fn converged_on_steps_and_turns() {
    check_against_reference(&["paper 4/2", "step 20/10", "pivot 5/-5"]);
}

#[test]
fn converged_on_reversals_and_stops() {
    check_against_reference(&[
        "turn reversal 6/2 -> -2/-6",
        "full stop at 3 s",
        "turn then stop",
    ]);
}

#[test]
fn converged_on_low_speed_stop_and_go() {
    check_against_reference(&[
        "stop-and-go 0<->1 every 1 s",
        "stop-and-go turning",
        "standing still",
    ]);
}

#[test]
fn converged_on_ramp_and_sine() {
    check_against_reference(&["ramp 0..20 turn", "sine +-20"]);
}

#[test]
fn communication_step_independence() {
    let d = capped_1ms();
    for (name, v0, inp) in envelope() {
        let a = run(d, v0, 0.001, 10.0, inp);
        let b = run(d, v0, 0.01, 10.0, inp);
        let c = run(d, v0, 0.1, 10.0, inp);
        let (ab, bc) = (max_pos_diff(&a, &b), max_pos_diff(&b, &c));
        assert!(
            ab < 1e-6 && bc < 1e-6,
            "{name}: 1 ms vs 10 ms {ab:e} m, 10 ms vs 100 ms {bc:e} m"
        );
    }
}

/// u over the third second of 3 s at constant `omega` from rest (comm 1 ms):
/// (first value, max - min).
fn u_tail(o: Options, omega: f64) -> (f64, f64) {
    let p = Params {
        v0: 0.0,
        ..Params::default()
    };
    let mut m = TrackedVehicle::with(p, o).unwrap();
    let mut us = vec![];
    m.simulate(0.001, 3000, |_| [omega, omega], |m| us.push(m.state[3]))
        .unwrap();
    let tail = &us[2000..];
    let (lo, hi) = tail
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &u| (a.min(u), b.max(u)));
    (tail[0], hi - lo)
}

#[test]
fn no_chatter_at_paper_speed_and_low_speed() {
    // The paper's ode3 at h = 1 ms oscillates (period 2) at 4 rad/s and at
    // 1 rad/s; the default solver settles monotonically.
    for (omega, u_ss) in [(4.0, 0.0993), (1.0, 0.0248)] {
        let (u0, spread) = u_tail(law0(), omega);
        assert!(
            spread < 1e-9,
            "omega {omega}: u varies by {spread} over the last second"
        );
        assert!((u0 - u_ss).abs() < 1e-3, "omega {omega}: u = {u0}");
        // Fixed ode3 at h = 1 ms does chatter (documents why it is not the default).
        let ode3 = Options {
            solver: SolverKind::FixedBs3,
            ..law0()
        };
        let (_, spread) = u_tail(ode3, omega);
        assert!(
            spread > 1e-4,
            "omega {omega}: expected ode3 chatter, spread {spread}"
        );
    }
}

#[test]
fn paper_manoeuvres_default_solver() {
    let d = law0();
    let fwd = final_state(d, 0.228, [4.0, 4.0]);
    assert!(
        (fwd.state[0] - 0.99).abs() < 0.01,
        "forward X = {}",
        fwd.state[0]
    );
    assert_eq!((fwd.state[1], fwd.state[2]), (0.0, 0.0));
    let right = final_state(d, 0.228, [4.0, 2.0]);
    let left = final_state(d, 0.228, [2.0, 4.0]);
    assert!(
        right.state[2] < 0.0 && right.state[1] < 0.0,
        "4/2 turns clockwise: {:?}",
        right.state
    );
    assert_eq!(left.state[0], right.state[0]);
    assert_eq!(left.state[1], -right.state[1]);
    assert_eq!(left.state[2], -right.state[2]);
}

#[test]
fn paper_manoeuvres_fixed_ode3() {
    let f = Options {
        solver: SolverKind::FixedBs3,
        ..law0()
    };
    let d = law0();
    for omega in [[4.0, 4.0], [4.0, 2.0], [2.0, 4.0]] {
        let a = final_state(f, 0.228, omega);
        let b = final_state(d, 0.228, omega);
        // The paper's set-up is close to, but not at, the converged solution.
        let dx = (a.state[0] - b.state[0])
            .abs()
            .max((a.state[1] - b.state[1]).abs());
        assert!(dx < 1e-3, "{omega:?}: ode3 vs default {dx}");
        assert!(
            dx > 1e-7,
            "{omega:?}: ode3 at 1 ms should not be converged ({dx})"
        );
        assert_eq!(a.state[2] < 0.0, omega[0] > omega[1]);
    }
    let fwd = final_state(f, 0.228, [4.0, 4.0]);
    assert!((fwd.state[0] - 0.99).abs() < 0.01);
    assert_eq!((fwd.state[1], fwd.state[2]), (0.0, 0.0));
}

#[test]
fn mirror_symmetry_of_runs() {
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let o = Options {
            solver,
            ..law0()
        };
        let f: Inp = |t| {
            if grid(t) < 4.0 {
                [6.0, 2.0]
            } else {
                [-2.0, -6.0]
            }
        };
        let g: Inp = |t| {
            if grid(t) < 4.0 {
                [2.0, 6.0]
            } else {
                [-6.0, -2.0]
            }
        };
        let mut a = TrackedVehicle::with(Params::default(), o).unwrap();
        let mut b = TrackedVehicle::with(Params::default(), o).unwrap();
        for _ in 0..600 {
            a.omega = f(a.time);
            b.omega = g(b.time);
            a.simulate(0.01, 1, f, |_| {}).unwrap();
            b.simulate(0.01, 1, g, |_| {}).unwrap();
            let (sa, sb) = (a.state, b.state);
            let tol = 1e-12;
            assert!((sa[0] - sb[0]).abs() < tol && (sa[3] - sb[3]).abs() < tol);
            for i in [1, 2, 4, 5] {
                assert!(
                    (sa[i] + sb[i]).abs() < tol,
                    "component {i}: {} vs {}",
                    sa[i],
                    sb[i]
                );
            }
            assert!((a.signals().d_s + b.signals().d_s).abs() < tol);
        }
        assert!(a.state[2].abs() > 0.1, "the test case should turn");
    }
}

#[test]
fn equal_track_speeds_from_rest_go_straight_exactly() {
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let o = Options {
            solver,
            ..law0()
        };
        let inp: Inp = |t| {
            let g = grid(t);
            let w = if g < 4.0 {
                5.0 * g
            } else if g < 7.0 {
                -8.0
            } else {
                0.0
            };
            [w, w]
        };
        let p = Params {
            v0: 0.0,
            ..Params::default()
        };
        let mut m = TrackedVehicle::with(p, o).unwrap();
        m.simulate(0.01, 1000, inp, |m| {
            let s = m.state;
            assert!(
                s[1] == 0.0 && s[2] == 0.0 && s[4] == 0.0 && s[5] == 0.0,
                "{s:?}"
            );
            assert_eq!(m.signals().d_s, 0.0);
        })
        .unwrap();
        assert!(m.state[0].abs() > 0.1);
    }
}

#[test]
fn at_rest_with_zero_input_stays_exactly_at_rest() {
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let o = Options {
            solver,
            ..law0()
        };
        let p = Params {
            v0: 0.0,
            x0: 0.3,
            y0: -1.25,
            psi0: 0.7,
            ..Params::default()
        };
        let mut m = TrackedVehicle::with(p, o).unwrap();
        let s0 = m.state;
        for dt in [0.01, 0.001, 0.1, 0.0037] {
            m.simulate(dt, 100, |_| [0.0, 0.0], |_| {}).unwrap();
        }
        for (i, (a, b)) in m.state.iter().zip(s0).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "component {i}");
        }
    }
}

#[test]
fn braking_to_rest_ends_exactly_at_rest() {
    // Full stop from a turn: the sticking bands capture u, v, r, which are
    // flushed to exactly 0 instead of decaying through subnormals.
    let mut m = TrackedVehicle::with(Params::default(), law0()).unwrap();
    m.simulate(0.01, 300, |_| [4.0, 1.0], |_| {}).unwrap();
    assert!(m.state[3] > 0.01 && m.state[5].abs() > 0.01);
    m.simulate(0.01, 300, |_| [0.0, 0.0], |_| {}).unwrap();
    assert_eq!(
        &m.state[3..].iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        &[0u64; 3]
    );
    let at_rest = m.state;
    m.simulate(0.01, 100, |_| [0.0, 0.0], |_| {}).unwrap();
    assert_eq!(m.state, at_rest);
    let s = m.signals();
    assert_eq!([s.ax, s.ay, s.f_tl, s.f_tr, s.d_s], [0.0; 5]);
}

#[test]
fn steady_turn_icr_offset() {
    let m = final_state(law0(), 0.228, [4.0, 2.0]);
    let [_, _, _, u, _, r] = m.state;
    let c = rhs::Consts::new(&m.params, &m.options);
    let expect = c.m * u * r / (4.0 * c.f_y);
    let d_s = m.signals().d_s;
    assert!(d_s < 0.0 && d_s.abs() < m.params.l);
    assert!(
        (d_s - expect).abs() < 1e-6 * expect.abs(),
        "d_s {d_s} vs m u r/(4 f_y) = {expect}"
    );
    let vr = rhs::velocity_rhs(&c, m.state[3], m.state[4], m.state[5], m.omega);
    assert_eq!(
        vr.modes[1],
        Mode::Sticking,
        "steady turn: lateral soil force holds"
    );
}

#[test]
fn fixed_ode3_is_third_order_on_a_smooth_regime() {
    // Straight run at 20 rad/s from u = 0.3 m/s: every piece of the
    // right-hand side stays on one smooth branch (u sliding, slip denominator
    // r*omega, closed-form shear factor; v = r = 0 exactly).
    let p = Params {
        v0: 0.3,
        ..Params::default()
    };
    let c = rhs::Consts::new(&p, &law0());
    let y0: State = [0.0, 0.0, 0.0, 0.3, 0.0, 0.0];
    let end = |h: f64| {
        let mut y = y0;
        tracked_vehicle::model::solver::fixed_bs3(&c, &mut y, [20.0, 20.0], 0.4, h).unwrap();
        y
    };
    let yref = end(1e-5);
    let hs = [8e-4, 4e-4, 2e-4];
    // X keeps the integrated error of the transient.
    let errs: Vec<f64> = hs.iter().map(|&h| (end(h)[0] - yref[0]).abs()).collect();
    eprintln!("ode3 errors in X at h = {hs:?}: {errs:?}");
    assert!(
        errs[2] > 1e-12,
        "errors should be well above round-off: {errs:?}"
    );
    for k in 0..2 {
        let ratio = errs[k] / errs[k + 1];
        assert!(
            (6.5..9.5).contains(&ratio),
            "error ratio {ratio} (errors {errs:?})"
        );
    }
}

#[test]
fn as_printed_law_runs_with_bounded_cost() {
    // Law 1 jumps at zero slip (s(0+) = 1 - K/l, s(0) = 0): a sliding mode at
    // i = 0. The default solver accepts steps at its floor (1e-5 s) there
    // instead of shrinking the step without end.
    let o = Options {
        traction_law: TractionLaw::AsPrinted,
        ..law0()
    };
    let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
    let mut steps = 0;
    m.simulate(
        0.01,
        30,
        |_| [4.0, 4.0],
        |m| steps += m.last_stats.steps + m.last_stats.rejected,
    )
    .unwrap();
    assert!(steps < 60_000, "{steps} steps for 0.3 s");
    // The tracks end up rolling without slip: u = r omega.
    assert!((m.state[3] - 0.1).abs() < 1e-3, "u = {}", m.state[3]);
    assert!(m.state[0] > 0.03 && m.state[0] < 0.04, "X = {}", m.state[0]);
    assert_eq!((m.state[1], m.state[2]), (0.0, 0.0));
}

#[test]
fn default_agrees_with_fine_fixed_ode3() {
    // Independent reference: the paper's ode3 at h = 10 µs (stable and
    // converged there), 2 s of a turning stop-and-go and of braking.
    let fine = Options {
        solver: SolverKind::FixedBs3,
        h: 1e-5,
        ..law0()
    };
    let cases: [(f64, Inp); 2] = [
        (0.0, |t| {
            if grid(t) < 1.0 {
                [1.0, 0.3]
            } else {
                [0.0, 0.0]
            }
        }),
        (0.228, |t| {
            if grid(t) < 1.0 {
                [6.0, 2.0]
            } else {
                [-2.0, 0.0]
            }
        }),
    ];
    for (v0, inp) in cases {
        let a = run(fine, v0, 0.1, 2.0, inp);
        let b = run(law0(), v0, 0.01, 2.0, inp);
        let e = max_pos_diff(&a, &b);
        eprintln!("default vs ode3(10 µs): {e:e} m");
        assert!(e < 2e-6, "default vs ode3(10 µs): {e:e} m");
    }
}

/// The default (`h_max = 10 ms`, 5x fewer steps than a 1 ms cap) meets the
/// contract on the whole envelope: within 1e-5 m of the converged solution
/// and independent of the communication step to 1e-5 m over 10 s.
#[test]
fn default_step_cap_meets_the_contract() {
    let coarse = law0();
    assert_eq!(coarse.h_max, 0.01);
    for (name, v0, inp) in envelope() {
        let r = run(reference(), v0, 0.1, 10.0, inp);
        let a = run(coarse, v0, 0.001, 10.0, inp);
        let b = run(coarse, v0, 0.1, 10.0, inp);
        let (e, ab) = (max_pos_diff(&b, &r), max_pos_diff(&a, &b));
        assert!(
            e < 1e-5 && ab < 1e-5,
            "{name}: h_max 10 ms is {e:e} m from the reference, 1 ms vs 100 ms comm steps {ab:e} m"
        );
    }
}

/// Issue 8: traction law 1's step floor of the default solver does not
/// follow solver 0's `h` any more: a small `h` costs nothing and changes
/// nothing.
#[test]
fn law1_default_solver_ignores_solver_0_step() {
    let run = |h: f64| {
        let o = Options {
            traction_law: TractionLaw::AsPrinted,
            h,
            ..law0()
        };
        let mut m = TrackedVehicle::with(Params::default(), o).unwrap();
        let mut steps = 0;
        m.simulate(0.01, 20, |_| [4.0, 2.0], |m| steps += m.last_stats.steps + m.last_stats.rejected)
            .unwrap();
        (m.state, steps)
    };
    let (a, na) = run(1e-3);
    let (b, nb) = run(1e-7);
    assert_eq!(a, b);
    assert_eq!(na, nb);
    assert_eq!(
        solver::Tolerances::of(&Options { traction_law: TractionLaw::AsPrinted, h: 1e-7, ..law0() }).h_floor,
        solver::LAW1_H_FLOOR
    );
}
