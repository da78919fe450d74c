//! Hybrid behaviour for Model Exchange (issue 11 item 2, model side):
//! integrating the right-hand side with FROZEN modes (`hybrid::rhs_frozen`,
//! its exact Jacobian `deriv::linearize(.., Some(modes))`) and handling the
//! events signalled by `hybrid::event_indicators` (choosing the modes again
//! with `hybrid::event_update`, which never projects a velocity when the
//! events are located) reproduces the converged co-simulation solution
//! within 1e-5 m and 1e-5 rad, on the paper's manoeuvres, a stop-and-go and
//! a reversal, for both lateral laws and the wheel contact. The integrator is this file's own: an
//! adaptive Rosenbrock 2(3) on all six states with a full 6×6 Jacobian, and
//! event location by bisection of the step.

use tracked_vehicle::model::hybrid::{self, Modes, N_EVENT_INDICATORS};
use tracked_vehicle::model::rhs::{Consts, Mode};
use tracked_vehicle::model::*;
use tracked_vehicle::model::deriv;

mod common;
use common::{grid, Inp};

fn f(c: &Consts, y: &State, om: [f64; 2], m: &Modes) -> State {
    hybrid::rhs_frozen(c, y, om, m).0
}

/// Solve (I − g J) x = b by Gaussian elimination with partial pivoting.
fn solve6(j: &[[f64; 6]; 6], g: f64, b: &State) -> State {
    let mut a = [[0.0; 7]; 6];
    for i in 0..6 {
        for k in 0..6 {
            a[i][k] = if i == k { 1.0 } else { 0.0 } - g * j[i][k];
        }
        a[i][6] = b[i];
    }
    for col in 0..6 {
        let p = (col..6).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap();
        a.swap(col, p);
        for row in col + 1..6 {
            let fac = a[row][col] / a[col][col];
            for k in col..7 {
                a[row][k] -= fac * a[col][k];
            }
        }
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let s: f64 = (i + 1..6).map(|k| a[i][k] * x[k]).sum();
        x[i] = (a[i][6] - s) / a[i][i];
    }
    x
}

/// One Rosenbrock 2(3) step (Shampine & Reichelt's ode23s formulas) with the
/// modes frozen: new state and error estimate (max-norm, scaled).
fn step(c: &Consts, y: &State, om: [f64; 2], m: &Modes, h: f64, rtol: f64, atol: f64) -> (State, f64) {
    const D: f64 = 0.292_893_218_813_452_5;
    const E32: f64 = 7.414_213_562_373_095;
    let jac = deriv::linearize(c, y, om, Some(&m.0)).a;
    let f0 = f(c, y, om, m);
    let k1 = solve6(&jac, D * h, &f0);
    let mut y1 = *y;
    for i in 0..6 {
        y1[i] += 0.5 * h * k1[i];
    }
    let f1 = f(c, &y1, om, m);
    let mut b = [0.0; 6];
    for i in 0..6 {
        b[i] = f1[i] - k1[i];
    }
    let mut k2 = solve6(&jac, D * h, &b);
    for i in 0..6 {
        k2[i] += k1[i];
    }
    let mut yn = *y;
    for i in 0..6 {
        yn[i] += h * k2[i];
    }
    let f2 = f(c, &yn, om, m);
    for i in 0..6 {
        b[i] = f2[i] - E32 * (k2[i] - f1[i]) - 2.0 * (k1[i] - f0[i]);
    }
    let k3 = solve6(&jac, D * h, &b);
    let mut err = 0.0f64;
    for i in 0..6 {
        let e = h / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i]);
        err = err.max(e.abs() / (atol + rtol * y[i].abs().max(yn[i].abs())));
    }
    (yn, err)
}

fn positive(z: &[f64; N_EVENT_INDICATORS]) -> [bool; N_EVENT_INDICATORS] {
    z.map(|x| x > 0.0)
}

struct Run {
    samples: Vec<State>,
    events: usize,
    steps: usize,
}

/// Model Exchange style run: inputs piecewise constant on the 100 ms grid
/// (each grid point is a time event), state events located to 1e-12 s.
fn me_run(c: &Consts, y0: State, inp: Inp, t_end: f64) -> Run {
    let (rtol, atol, h_max) = (1e-9, 1e-12, 0.01);
    let mut y = y0;
    let mut h: f64 = 1e-4;
    let (mut events, mut steps) = (0, 0);
    let mut samples = vec![];
    let n = (t_end / 0.1).round() as usize;
    let mut modes = hybrid::modes_at(c, &y, inp(0.0));
    for k in 0..n {
        let t0 = 0.1 * k as f64;
        let om = inp(t0);
        // The time event of the input step: the FMU's event update. With
        // located events it never projects a velocity (module doc of
        // hybrid: "Coming to rest").
        let (m, projected) = hybrid::event_update(c, &mut y, om, &modes);
        assert!(!projected, "rest projection at a located time event, t = {t0}");
        modes = m;
        let mut t: f64 = 0.0;
        while t < 0.1 * (1.0 - 1e-12) {
            let hh = h.min(0.1 - t);
            let (yn, err) = step(c, &y, om, &modes, hh, rtol, atol);
            assert!(steps < 2_000_000, "too many steps");
            steps += 1;
            let fac = if err == 0.0 { 5.0 } else { (0.8 / err.cbrt()).clamp(0.2, 5.0) };
            if !(err <= 1.0) {
                h = hh * fac.min(0.9);
                continue;
            }
            let z0 = positive(&hybrid::event_indicators(c, &y, om, &modes));
            let z1 = positive(&hybrid::event_indicators(c, &yn, om, &modes));
            if z0 != z1 {
                // Locate the first crossing by bisection of the step length.
                let (mut lo, mut hi) = (0.0, hh);
                while hi - lo > 1e-12 {
                    let mid = 0.5 * (lo + hi);
                    let (ym, _) = step(c, &y, om, &modes, mid, rtol, atol);
                    if positive(&hybrid::event_indicators(c, &ym, om, &modes)) == z0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                y = step(c, &y, om, &modes, hi, rtol, atol).0;
                t += hi;
                let (m, projected) = hybrid::event_update(c, &mut y, om, &modes);
                assert!(!projected, "rest projection at a located state event, t = {}", t0 + t);
                modes = m;
                events += 1;
                assert!(events < 100_000, "Zeno: {events} events");
                continue;
            }
            y = yn;
            t += hh;
            h = (hh * fac).min(h_max);
        }
        samples.push(y);
    }
    Run { samples, events, steps }
}

fn cosim(p: Params, o: Options, inp: Inp, t_end: f64) -> Vec<State> {
    let o = Options { rtol: 1e-10, atol: 1e-13, h_max: 1e-3, ..o };
    let mut m = TrackedVehicle::with(p, o).unwrap();
    let mut out = vec![];
    m.simulate(0.1, (t_end / 0.1).round() as usize, inp, |m| out.push(m.state)).unwrap();
    out
}

fn cases() -> Vec<(&'static str, f64, Inp)> {
    vec![
        ("paper 4/4", 0.228, |_| [4.0, 4.0]),
        ("paper 4/2", 0.228, |_| [4.0, 2.0]),
        ("paper 2/4", 0.228, |_| [2.0, 4.0]),
        ("stop-and-go 0<->1 every 1 s, turning", 0.0, |t| {
            if (grid(t) + 1e-9).floor() as i64 % 2 == 0 { [1.0, 0.6] } else { [0.0, 0.0] }
        }),
        ("reversal 4/3 -> -4/-3 at 3 s", 0.228, |t| if grid(t) < 3.0 { [4.0, 3.0] } else { [-4.0, -3.0] }),
    ]
}

fn check(lateral_law: LateralLaw) {
    check_with(Options { lateral_law, ..Options::default() });
}

fn check_with(o: Options) {
    let lateral_law = o.lateral_law;
    for (name, v0, inp) in cases() {
        let p = Params { v0, ..Params::default() };
        let c = Consts::new(&p, &o);
        let me = me_run(&c, TrackedVehicle::initial_state(&p), inp, 10.0);
        let cs = cosim(p, o, inp, 10.0);
        let (mut ep, mut epsi) = (0.0f64, 0.0f64);
        for (a, b) in me.samples.iter().zip(&cs) {
            ep = ep.max((a[0] - b[0]).abs()).max((a[1] - b[1]).abs());
            epsi = epsi.max((a[2] - b[2]).abs());
        }
        println!("{lateral_law:?} {name}: ME vs co-simulation {ep:.2e} m, {epsi:.2e} rad; {} events, {} steps", me.events, me.steps);
        assert!(ep < 1e-5 && epsi < 1e-5, "{lateral_law:?} {name}: {ep:e} m, {epsi:e} rad");
        if lateral_law == LateralLaw::Coulomb && name.starts_with("stop") {
            assert!(me.events > 10, "the stop-and-go crosses stiction boundaries");
        }
    }
}

#[test]
fn frozen_modes_with_events_reproduce_cosimulation_law_0() {
    check(LateralLaw::Coulomb);
}

#[test]
fn frozen_modes_with_events_reproduce_cosimulation_law_1() {
    check(LateralLaw::ShearDisplacement);
}

#[test]
fn frozen_modes_with_events_reproduce_cosimulation_wheels() {
    check_with(Options { lateral_law: LateralLaw::ShearDisplacement, contact: Contact::Wheels, ..Options::default() });
}

#[test]
fn indicators_are_positive_exactly_while_the_modes_are_valid() {
    // At random points: the indicators of modes_at(x) are >= 0; moving to a
    // point whose modes differ makes one of them <= 0 (and vice versa).
    let c = Consts::new(&Params::default(), &Options::default());
    let mut s = 0x1234_5678_9abc_def1u64;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut changed = 0;
    for _ in 0..20000 {
        let sc = 0.02 * rnd().abs();
        let x: State = [0.0, 0.0, 0.0, sc * rnd(), sc * rnd(), 2.0 * sc * rnd()];
        let om = [4.0 * rnd(), 4.0 * rnd()];
        let m = hybrid::modes_at(&c, &x, om);
        let z = hybrid::event_indicators(&c, &x, om, &m);
        assert!(z.iter().all(|&v| v >= 0.0), "{x:?} {om:?} {m:?} {z:?}");
        let x2: State = [0.0, 0.0, 0.0, x[3] + 0.003 * rnd(), x[4] + 0.003 * rnd(), x[5] + 0.006 * rnd()];
        let m2 = hybrid::modes_at(&c, &x2, om);
        let z2 = hybrid::event_indicators(&c, &x2, om, &m);
        if m2 != m {
            changed += 1;
            assert!(z2.iter().any(|&v| v <= 0.0), "modes changed {m:?} -> {m2:?} but indicators {z2:?}");
        } else {
            assert!(z2.iter().all(|&v| v >= 0.0), "modes unchanged but indicators {z2:?}");
        }
    }
    assert!(changed > 1000, "{changed}");
    // Lateral law 1: no switching element on v and r.
    let c = Consts::new(&Params::default(), &Options { lateral_law: LateralLaw::ShearDisplacement, ..Options::default() });
    let m = hybrid::modes_at(&c, &[0.0, 0.0, 0.0, 0.05, 0.001, 0.1], [4.0, 2.0]);
    assert_eq!((m.0[1].mode, m.0[2].mode), (Mode::Smooth, Mode::Smooth));
    assert_eq!(hybrid::event_indicators(&c, &[0.0, 0.0, 0.0, 0.05, 0.001, 0.1], [4.0, 2.0], &m)[2..], [1.0; 4]);
}
