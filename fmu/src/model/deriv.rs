//! Exact derivatives of the right-hand side and of the outputs with respect
//! to the states `[X, Y, psi, u, v, r]` and the inputs `[omega_L, omega_R]`
//! (issue 11, model side): forward-mode automatic differentiation of the
//! generic right-hand side ([`super::rhs::eval_g`]) with `num_dual::Dual64`,
//! never finite differences.
//!
//! - [`directional`]: `J_x dx + J_u du` of the state derivatives and of the
//!   13 outputs in one dual pass (what `fmi2GetDirectionalDerivative` needs);
//! - [`linearize`]: the full `A = ∂ẋ/∂x`, `B = ∂ẋ/∂u`, `C = ∂y/∂x`,
//!   `D = ∂y/∂u` (eight passes).
//!
//! The derivative is that of the active branch of every piecewise
//! definition at the point (stiction case, `max` of the slip denominator,
//! series or closed form), or of the frozen stiction cases when `frozen` is
//! given (Model Exchange between events, [`super::hybrid`]). At a branch
//! boundary itself it is the one-sided derivative of the branch chosen.

use super::rhs::{eval_g, Consts, Dual64, Regime, Scalar};
use super::State;

pub const N_STATES: usize = 6;
pub const N_INPUTS: usize = 2;
/// Outputs in the order of the variable table.
pub const N_OUTPUTS: usize = 13;
pub const STATE_NAMES: [&str; N_STATES] = ["X", "Y", "psi", "vx", "vy", "yaw_rate"];
pub const INPUT_NAMES: [&str; N_INPUTS] = ["omega_L", "omega_R"];
pub const OUTPUT_NAMES: [&str; N_OUTPUTS] = [
    "X", "Y", "psi", "vx", "vy", "yaw_rate", "ax", "ay", "slip_L", "slip_R", "F_TL", "F_TR", "d_s",
];

/// Outputs `[X, Y, psi, vx, vy, yaw_rate, ax, ay, slip_L, slip_R, F_TL, F_TR,
/// d_s]` from the state and the signals of [`super::rhs::VelG`].
#[inline(always)]
pub fn outputs_of<D: Scalar>(y: &[D; 6], sig: &[D; 7]) -> [D; N_OUTPUTS] {
    [
        y[0], y[1], y[2], y[3], y[4], y[5], sig[0], sig[1], sig[2], sig[3], sig[4], sig[5], sig[6],
    ]
}

/// Value and directional derivative at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Directional {
    /// `ẋ`.
    pub xdot: State,
    /// Outputs.
    pub y: [f64; N_OUTPUTS],
    /// `A dx + B du`.
    pub dxdot: State,
    /// `C dx + D du`.
    pub dy: [f64; N_OUTPUTS],
}

/// Directional derivative of the state derivatives and the outputs at
/// `(x, omega)` along `(dx, domega)`: one forward-mode pass.
pub fn directional(
    c: &Consts,
    x: &State,
    omega: [f64; 2],
    dx: &State,
    domega: [f64; 2],
    frozen: Option<&[Regime; 3]>,
) -> Directional {
    let mut xd = [Dual64::from(0.0); 6];
    for i in 0..6 {
        xd[i] = Dual64::new(x[i], dx[i]);
    }
    let od = [
        Dual64::new(omega[0], domega[0]),
        Dual64::new(omega[1], domega[1]),
    ];
    let (f, g) = eval_g(c, &xd, od, frozen);
    let y = outputs_of(&xd, &g.sig);
    Directional {
        xdot: f.map(|d| d.re),
        y: y.map(|d| d.re),
        dxdot: f.map(|d| d.eps),
        dy: y.map(|d| d.eps),
    }
}

/// Continuous-time linearization at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearization {
    pub xdot: State,
    pub y: [f64; N_OUTPUTS],
    /// `a[i][j] = ∂ẋ_i/∂x_j`.
    pub a: [[f64; N_STATES]; N_STATES],
    /// `b[i][j] = ∂ẋ_i/∂u_j`.
    pub b: [[f64; N_INPUTS]; N_STATES],
    /// `c[i][j] = ∂y_i/∂x_j`.
    pub c: [[f64; N_STATES]; N_OUTPUTS],
    /// `d[i][j] = ∂y_i/∂u_j`.
    pub d: [[f64; N_INPUTS]; N_OUTPUTS],
}

/// `A, B, C, D` at `(x, omega)`: one pass per state and input.
pub fn linearize(
    c: &Consts,
    x: &State,
    omega: [f64; 2],
    frozen: Option<&[Regime; 3]>,
) -> Linearization {
    let mut out = Linearization {
        xdot: [0.0; 6],
        y: [0.0; N_OUTPUTS],
        a: [[0.0; 6]; 6],
        b: [[0.0; 2]; 6],
        c: [[0.0; 6]; N_OUTPUTS],
        d: [[0.0; 2]; N_OUTPUTS],
    };
    for j in 0..N_STATES + N_INPUTS {
        let mut dx = [0.0; 6];
        let mut du = [0.0; 2];
        if j < N_STATES {
            dx[j] = 1.0;
        } else {
            du[j - N_STATES] = 1.0;
        }
        let r = directional(c, x, omega, &dx, du, frozen);
        if j == 0 {
            out.xdot = r.xdot;
            out.y = r.y;
        }
        for i in 0..N_STATES {
            if j < N_STATES {
                out.a[i][j] = r.dxdot[i];
            } else {
                out.b[i][j - N_STATES] = r.dxdot[i];
            }
        }
        for i in 0..N_OUTPUTS {
            if j < N_STATES {
                out.c[i][j] = r.dy[i];
            } else {
                out.d[i][j - N_STATES] = r.dy[i];
            }
        }
    }
    out
}
