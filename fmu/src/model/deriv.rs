//! Exact derivatives of the right-hand side and of the outputs with respect
//! to the states `[X, Y, psi, u, v, r]` and the inputs `[omega_L, omega_R]`
//! (issue 11, model side): forward-mode automatic differentiation of the
//! generic right-hand side ([`super::rhs::eval_g`]) with `num_dual::Dual64`,
//! never finite differences.
//!
//! - [`directional`]: `J_x dx + J_u du` of the state derivatives and of the
//!   outputs in one dual pass (what `fmi2GetDirectionalDerivative` needs);
//! - [`linearize`]: the full `A = ∂ẋ/∂x`, `B = ∂ẋ/∂u`, `C = ∂y/∂x`,
//!   `D = ∂y/∂u` (eight passes).
//!
//! The derivative is that of the active branch of every piecewise
//! definition at the point (stiction case, `max` of the slip denominator,
//! series or closed form), or of the frozen stiction cases when `frozen` is
//! given (Model Exchange between events, [`super::hybrid`]). At a branch
//! boundary itself it is the one-sided derivative of the branch chosen.

use super::rhs::{eval_g, Consts, Dual64, Regime, Scalar};
use super::{Inputs, Pose, Signals, SignalsOf, State};

/// The continuous states: the declared `pose` group (its order is the state vector's).
pub const N_STATES: usize = Pose::LEN;
pub const N_INPUTS: usize = Inputs::LEN;
/// Outputs: the states, then the signals (the declaration's output rows, in order).
pub const N_OUTPUTS: usize = Pose::LEN + Signals::LEN;
pub const STATE_NAMES: [&str; N_STATES] = Pose::NAMES;
pub const INPUT_NAMES: [&str; N_INPUTS] = Inputs::NAMES;
pub const OUTPUT_NAMES: [&str; N_OUTPUTS] = concat_names(Pose::NAMES, Signals::NAMES);

/// `a` then `b` (const).
pub const fn concat_names<const A: usize, const B: usize, const C: usize>(a: [&'static str; A], b: [&'static str; B]) -> [&'static str; C] {
    assert!(A + B == C);
    let mut out = [""; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

/// `a` then `b` (const).
pub const fn concat_vrs<const A: usize, const B: usize, const C: usize>(a: [u32; A], b: [u32; B]) -> [u32; C] {
    assert!(A + B == C);
    let mut out = [0; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

/// The outputs from the state and the signals of [`super::rhs::VelG`]
/// (order of [`OUTPUT_NAMES`]).
#[inline(always)]
pub fn outputs_of<D: Scalar>(y: &[D; N_STATES], sig: &SignalsOf<D>) -> [D; N_OUTPUTS] {
    let mut o = [D::zero(); N_OUTPUTS];
    o[..N_STATES].copy_from_slice(y);
    o[N_STATES..].copy_from_slice(&sig.to_array());
    o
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{DERIVATIVE_VRS, OUTPUT_VRS, STATE_VRS};
    use model_description::{Causality, VARIABLES};

    #[test]
    fn the_positional_views_are_the_declaration() {
        // Outputs: every causality-output row, in declaration order.
        let outs: Vec<u32> =
            VARIABLES.iter().filter(|v| v.causality == Causality::Output).map(|v| v.value_reference).collect();
        assert_eq!(outs, OUTPUT_VRS);
        let names: Vec<&str> = VARIABLES.iter().filter(|v| v.causality == Causality::Output).map(|v| v.name).collect();
        assert_eq!(names, OUTPUT_NAMES);
        // The state vector: the rows the derivatives are the derivatives of, in order.
        let of: Vec<u32> = DERIVATIVE_VRS
            .iter()
            .map(|&d| model_description::lookup(model_description::BaseType::Real, d).unwrap().derivative_of.unwrap())
            .collect();
        assert_eq!(of, STATE_VRS);
        assert_eq!(STATE_NAMES, ["X", "Y", "psi", "vx", "vy", "yaw_rate"]);
        assert_eq!(INPUT_NAMES, ["omega_L", "omega_R"]);
    }
}
