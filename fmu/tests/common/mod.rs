//! Shared by the model tests: the input envelope |omega| <= 20 rad/s of
//! docs/model.md "Numerics" (steps, ramps, reversals, pivot turns, stops,
//! stop-and-go, standing still).
#![allow(dead_code)]

use tracked_vehicle::model::{Options, Params, State, TrackedVehicle};

pub type Inp = fn(f64) -> [f64; 2];

/// The state every 0.1 s of a run of `t_end` s at steps of `dt` s.
pub fn run(p: Params, o: Options, dt: f64, t_end: f64, inp: Inp) -> Vec<State> {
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

/// The largest difference in X or Y between two runs sampled alike.
pub fn max_pos_diff(a: &[State], b: &[State]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x[0] - y[0]).abs().max((x[1] - y[1]).abs())).fold(0.0, f64::max)
}


/// Inputs piecewise constant on a 100 ms grid, so that communication steps of
/// 1, 10 and 100 ms all see the same input signal.
pub fn grid(t: f64) -> f64 {
    ((t + 1e-7) / 0.1).floor() * 0.1
}

pub fn stop_and_go(t: f64) -> [f64; 2] {
    if (grid(t) + 1e-9).floor() as i64 % 2 == 0 {
        [1.0, 1.0]
    } else {
        [0.0, 0.0]
    }
}

/// The envelope: (name, V0, inputs).
pub fn envelope() -> Vec<(&'static str, f64, Inp)> {
    vec![
        ("paper 4/4", 0.228, |_| [4.0, 4.0]),
        ("paper 4/2", 0.228, |_| [4.0, 2.0]),
        ("step 20/20 from rest", 0.0, |_| [20.0, 20.0]),
        ("step 20/-20 pivot", 0.0, |_| [20.0, -20.0]),
        ("step 20/10", 0.0, |_| [20.0, 10.0]),
        ("ramp 0..20 turn", 0.0, |t| {
            let g = grid(t);
            [2.0 * g, 1.5 * g]
        }),
        ("reversal 4 -> -4 at 3 s", 0.228, |t| {
            if grid(t) < 3.0 {
                [4.0, 4.0]
            } else {
                [-4.0, -4.0]
            }
        }),
        ("turn reversal 6/2 -> -2/-6", 0.0, |t| {
            if grid(t) < 4.0 {
                [6.0, 2.0]
            } else {
                [-2.0, -6.0]
            }
        }),
        ("pivot 5/-5", 0.0, |_| [5.0, -5.0]),
        ("full stop at 3 s", 0.228, |t| {
            if grid(t) < 3.0 {
                [4.0, 4.0]
            } else {
                [0.0, 0.0]
            }
        }),
        ("turn then stop", 0.0, |t| {
            if grid(t) < 3.0 {
                [4.0, 1.0]
            } else {
                [0.0, 0.0]
            }
        }),
        ("stop-and-go 0<->1 every 1 s", 0.0, |t| {
            if (grid(t) + 1e-9).floor() as i64 % 2 == 0 {
                [1.0, 1.0]
            } else {
                [0.0, 0.0]
            }
        }),
        ("stop-and-go turning", 0.0, |t| {
            if (grid(t) + 1e-9).floor() as i64 % 2 == 0 {
                [1.0, 0.3]
            } else {
                [0.0, 0.0]
            }
        }),
        ("sine +-20", 0.0, |t| {
            let g = grid(t);
            [20.0 * (g * 1.3).sin(), 20.0 * (g * 0.7).cos()]
        }),
        ("standing still", 0.0, |_| [0.0, 0.0]),
    ]
}
