//! Lateral law 1 (shear stress developing with the lateral shear
//! displacement, docs/model.md eqs (18)–(23)): no yaw dead zone, and the
//! numerics contract of docs/model.md "Numerics" (converged default solver,
//! communication-step independence, rest stays rest, no chatter, mirror
//! symmetry) against a fine-step reference.
//!
//! Figures: `cargo test --release -p tracked_vehicle --test model_lateral -- --ignored --nocapture`.

use tracked_vehicle::model::*;

mod common;
use common::{envelope, grid, max_pos_diff, run, Inp};

/// Husky-like parameters (issue 10): m = 50 kg, r = 0.165 m, b = 0.2775 m,
/// l = 0.256 m, I = 5.95 kg m², A = 0.05 m², k = k_y = 0.025 m.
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
        ..Params::default()
    }
}

fn law(lateral_law: LateralLaw) -> Options {
    Options {
        lateral_law,
        ..Options::default()
    }
}

fn law1() -> Options {
    law(LateralLaw::ShearDisplacement)
}

/// The converged reference for law 1 (as model_solvers.rs for law 0).
fn reference() -> Options {
    Options {
        rtol: 1e-10,
        atol: 1e-13,
        h_max: 1e-4,
        ..law1()
    }
}

/// Velocities after `t` s at constant inputs from rest, and the largest
/// |u̇|, |v̇|, |ṙ| there.
fn steady(p: Params, o: Options, om: [f64; 2], t: f64) -> ([f64; 3], f64) {
    let mut m = TrackedVehicle::with(p, o).unwrap();
    m.simulate(0.1, (t / 0.1).round() as usize, |_| om, |_| {})
        .unwrap();
    let c = rhs::Consts::new(&p, &o);
    let d = rhs::velocity_rhs(&c, m.state[3], m.state[4], m.state[5], om);
    let res = d.dvel.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    ([m.state[3], m.state[4], m.state[5]], res)
}

/// d(omega) = -0.5 ... 0.5 in steps of 0.05, and the tiny ones.
fn d_omegas() -> Vec<f64> {
    let mut d: Vec<f64> = (-10..=10).map(|k| 0.05 * k as f64).collect();
    d.extend([-1e-2, -1e-3, 1e-3, 1e-2]);
    d.sort_by(f64::total_cmp);
    d
}

fn check_no_dead_zone(name: &str, p: Params, w0: f64) {
    let mut prev: Option<(f64, f64)> = None;
    for dw in d_omegas() {
        let om = [w0 - 0.5 * dw, w0 + 0.5 * dw];
        let (s, res) = steady(p, law1(), om, 30.0);
        let r = s[2];
        assert!(res < 1e-9, "{name} dw {dw}: not steady after 30 s ({res:e})");
        if let Some((dp, rp)) = prev {
            assert!(r > rp, "{name}: yaw rate not increasing from dw {dp} ({rp:e}) to {dw} ({r:e})");
        }
        if dw != 0.0 {
            // A nonzero turn of the right sign, at least a fifth of the
            // kinematic r (omega_R - omega_L) / (2 b).
            let kin = p.r * dw / (2.0 * p.b);
            assert!(r / kin > 0.2 && r / kin < 1.0, "{name} dw {dw}: r {r:e}, kinematic {kin:e}");
            // Mirror: swapping the tracks gives bitwise the opposite turn.
            let (m, _) = steady(p, law1(), [om[1], om[0]], 30.0);
            assert_eq!((-r).to_bits(), m[2].to_bits(), "{name} dw {dw}: mirror");
            assert_eq!(s[0].to_bits(), m[0].to_bits());
        } else {
            assert_eq!(r, 0.0);
        }
        prev = Some((dw, r));
    }
    // The paper's law 0 has the dead zone (what law 1 removes).
    let (s, _) = steady(p, law(LateralLaw::Coulomb), [w0 - 0.01, w0 + 0.01], 30.0);
    assert_eq!(s[2], 0.0, "{name}: law 0 was expected to have a dead zone");
}

#[test]
fn no_dead_zone_husky_at_0_4_m_per_s() {
    let p = husky();
    check_no_dead_zone("husky", p, 0.4 / p.r);
}

#[test]
fn no_dead_zone_paper_vehicle_at_4_rad_per_s() {
    check_no_dead_zone("paper", Params::default(), 4.0);
}

/// Run `t_end` s at communication step `dt`; states every 100 ms.
fn v0_params(v0: f64) -> Params {
    Params {
        v0,
        ..Params::default()
    }
}

/// The default solver (h_max 10 ms) on law 1: within 1e-5 m of the
/// converged reference and communication steps 1 ms vs 100 ms within
/// 1e-5 m, over 10 s, on the envelope cases named.
fn contract(names: &[&str]) {
    let env = envelope();
    for name in names {
        let (_, v0, inp) = *env.iter().find(|c| c.0 == *name).expect(name);
        let p = v0_params(v0);
        let r = run(p, reference(), 0.1, 10.0, inp);
        let a = run(p, law1(), 0.001, 10.0, inp);
        let b = run(p, law1(), 0.1, 10.0, inp);
        let (e, ab) = (max_pos_diff(&b, &r), max_pos_diff(&a, &b));
        assert!(
            e < 1e-5 && ab < 1e-5,
            "{name}: law 1 default solver {e:e} m from the reference, 1 ms vs 100 ms comm steps {ab:e} m"
        );
    }
}

#[test]
fn law1_contract_paper_steps_and_pivots() {
    contract(&["paper 4/4", "paper 4/2", "step 20/10", "step 20/-20 pivot", "pivot 5/-5"]);
}

#[test]
fn law1_contract_ramps_and_reversals() {
    contract(&["ramp 0..20 turn", "reversal 4 -> -4 at 3 s", "turn reversal 6/2 -> -2/-6", "sine +-20"]);
}

#[test]
fn law1_contract_stops_and_standing_still() {
    contract(&[
        "step 20/20 from rest",
        "full stop at 3 s",
        "turn then stop",
        "stop-and-go 0<->1 every 1 s",
        "stop-and-go turning",
        "standing still",
    ]);
}

#[test]
fn law1_rest_stays_exactly_rest_and_a_stop_ends_exactly_at_rest() {
    for solver in [SolverKind::Default, SolverKind::FixedBs3] {
        let o = Options { solver, ..law1() };
        let p = Params { v0: 0.0, x0: 0.3, y0: -1.25, psi0: 0.7, ..Params::default() };
        let mut m = TrackedVehicle::with(p, o).unwrap();
        let s0 = m.state;
        for dt in [0.01, 0.001, 0.1, 0.0037] {
            m.simulate(dt, 100, |_| [0.0, 0.0], |_| {}).unwrap();
        }
        assert_eq!(m.state.map(f64::to_bits), s0.map(f64::to_bits), "{solver:?}");
    }
    // A stop from a turn: u held by its sticking band, v and r decaying
    // through the lateral shear stiffness, all flushed to exactly 0.
    let mut m = TrackedVehicle::with(Params::default(), law1()).unwrap();
    m.simulate(0.01, 300, |_| [4.0, 1.0], |_| {}).unwrap();
    assert!(m.state[3] > 0.01 && m.state[5].abs() > 0.01);
    m.simulate(0.01, 300, |_| [0.0, 0.0], |_| {}).unwrap();
    assert_eq!(m.state[3..].iter().map(|x| x.to_bits()).collect::<Vec<_>>(), [0u64; 3]);
    let at_rest = m.state;
    m.simulate(0.01, 100, |_| [0.0, 0.0], |_| {}).unwrap();
    assert_eq!(m.state, at_rest);
    let s = m.signals();
    assert_eq!([s.ax, s.ay, s.f_tl, s.f_tr, s.d_s], [0.0; 5]);
}

#[test]
fn law1_no_chatter_in_steady_driving_and_turning() {
    // Comm step 1 ms over the third second: u and r settle monotonically.
    for om in [[4.0, 4.0], [1.0, 1.0], [4.0, 3.0], [1.0, 0.8]] {
        let mut m = TrackedVehicle::with(v0_params(0.0), law1()).unwrap();
        let mut tail = vec![];
        m.simulate(0.001, 3000, |_| om, |m| tail.push([m.state[3], m.state[5]])).unwrap();
        let tail = &tail[2000..];
        for k in 0..2 {
            let (lo, hi) = tail.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x[k]), b.max(x[k])));
            assert!(hi - lo < 1e-7, "{om:?}: component {k} varies by {:e} over the last second", hi - lo);
            // monotone: no oscillation
            let d: Vec<f64> = tail.windows(2).map(|w| w[1][k] - w[0][k]).collect();
            let changes = d.windows(2).filter(|w| w[0] * w[1] < 0.0 && w[0].abs().max(w[1].abs()) > 1e-15).count();
            assert!(changes <= 2, "{om:?}: component {k} changes direction {changes} times");
        }
    }
}

#[test]
fn law1_equal_track_speeds_go_straight_and_runs_mirror_bitwise() {
    let inp: Inp = |t| {
        let g = grid(t);
        let w = if g < 4.0 { 5.0 * g } else if g < 7.0 { -8.0 } else { 0.0 };
        [w, w]
    };
    let mut m = TrackedVehicle::with(v0_params(0.0), law1()).unwrap();
    m.simulate(0.01, 1000, inp, |m| {
        let s = m.state;
        assert!(s[1] == 0.0 && s[2] == 0.0 && s[4] == 0.0 && s[5] == 0.0, "{s:?}");
    })
    .unwrap();
    let f: Inp = |t| if grid(t) < 4.0 { [6.0, 2.0] } else { [-2.0, -6.0] };
    let g: Inp = |t| if grid(t) < 4.0 { [2.0, 6.0] } else { [-6.0, -2.0] };
    let mut a = TrackedVehicle::with(Params::default(), law1()).unwrap();
    let mut b = TrackedVehicle::with(Params::default(), law1()).unwrap();
    for _ in 0..600 {
        a.simulate(0.01, 1, f, |_| {}).unwrap();
        b.simulate(0.01, 1, g, |_| {}).unwrap();
        let (sa, sb) = (a.state, b.state);
        assert_eq!((sa[0].to_bits(), sa[3].to_bits()), (sb[0].to_bits(), sb[3].to_bits()));
        for i in [1, 2, 4, 5] {
            assert_eq!(sa[i].to_bits(), (-sb[i]).to_bits(), "component {i}");
        }
    }
    assert!(a.state[2].abs() > 0.1);
}

/// Figures for docs/model.md (print only).
#[test]
#[ignore]
fn figures() {
    let env = envelope();
    let d = law1();
    for (name, v0, inp) in &env {
        let p = v0_params(*v0);
        let r = run(p, reference(), 0.1, 10.0, *inp);
        let a = run(p, d, 0.001, 10.0, *inp);
        let b = run(p, d, 0.01, 10.0, *inp);
        let c = run(p, d, 0.1, 10.0, *inp);
        let last = r.last().unwrap();
        println!(
            "{name:32} err(10ms) {:.2e} err(100ms) {:.2e} | 1v100 {:.2e} | end X {:.5} Y {:.5} psi {:.5}",
            max_pos_diff(&b, &r),
            max_pos_diff(&c, &r),
            max_pos_diff(&a, &c),
            last[0],
            last[1],
            last[2]
        );
    }
    for (name, p, w0) in [("husky", husky(), 0.4 / 0.165), ("paper", Params::default(), 4.0)] {
        for dw in [1e-3, 0.02, 0.05, 0.1, 0.5, 1.0, 2.0] {
            let om = [w0 - dw / 2.0, w0 + dw / 2.0];
            let (s1, _) = steady(p, law1(), om, 30.0);
            let (s0, _) = steady(p, law(LateralLaw::Coulomb), om, 30.0);
            println!(
                "{name} dw {dw:5}: r law0 {:+.4e} law1 {:+.4e} kinematic {:+.4e}",
                s0[2],
                s1[2],
                p.r * dw / (2.0 * p.b)
            );
        }
    }
}
