//! Hybrid behaviour for Model Exchange (issue 11 item 2, model side).
//!
//! A Model Exchange importer integrates the right-hand side with its own
//! solver and needs it smooth between events. The switching elements of the
//! model are the three stiction rules of eq (16) on `u`, `v`, `r` (docs/model.md
//! step 6): their cases jump in value (sliding `F − f sign(w)` versus
//! sticking `−f w/eps` at the band edge). Their discrete modes are
//! [`Modes`]: for each velocity the case and the sign it uses (lateral law 1
//! has no stiction on `v` and `r`: [`Mode::Smooth`]).
//!
//! - [`modes_at`] chooses the modes at a point (event mode, initialization);
//! - [`rhs_frozen`], [`outputs_frozen`], [`directional_frozen`] evaluate
//!   the right-hand side, the outputs and their exact derivatives with the
//!   modes frozen: smooth between events (see below for what remains);
//! - [`event_indicators`]: [`N_EVENT_INDICATORS`] real functions, two per
//!   stiction element, all > 0 while the frozen modes are the ones
//!   [`modes_at`] would choose; one reaching ≤ 0 is an event (then choose
//!   the modes again with [`modes_at`]).
//!
//! - [`event_update`]: the event update (fmi2NewDiscreteStates,
//!   fmi3UpdateDiscreteStates): the modes chosen again, and the **rest
//!   projection** of an integrator step that jumped across a stiction
//!   element's sticking set (see below).
//!
//! # Coming to rest under integrators that do not locate events
//!
//! An integrator that locates events (CVode, the Rosenbrock of
//! `fmu/tests/model_hybrid.rs`) stops at the boundary of the stiction band
//! (`|w| = eps`) and of the sticking set inside it, and the modes chosen
//! there follow the velocity down to rest. A fixed-step explicit one (the
//! FMI Compliance Checker's Euler, fmpy's `Euler`, fmi-sim, Simulink's
//! fixed-step mode) detects the sign change only at the end of its step: from
//! V0 = 0.228 m/s with stopped tracks the vehicle brakes at 14.9 m/s², 0.149
//! m/s per 10-ms step, so the step jumps over the 0.02 m/s wide band, and
//! the traction's stiffness near zero slip (≈ −3.1e4 /s, docs/model.md
//! "Stiffness and explicit solvers") is far beyond Euler's stability: it alternates
//! ±0.07 m/s forever (±5e-3 m/s inside the band at 1 ms).
//!
//! [`event_update`] recognises such a step from the modes that were frozen
//! over it and the point it ended at, element by element (the model calls it
//! only at a point the integrator stepped to, `fmi2CompletedIntegratorStep`,
//! not at one the importer set):
//! - `Sliding(s)` and `s·w < 0`: the velocity changed sign, it crossed the
//!   whole band (an event-locating integrator stops at `s·w = eps` first);
//! - `BreakAway(s)` and `s·(F + f w/eps) < −f`: it crossed the whole
//!   sticking set `|F + f w/eps| ≤ f` (one that locates stops on its edge).
//!
//! Where that element can stick at zero velocity (the stiction rule chooses
//! `Sticking` there, with the other velocities as they are: the traction can
//! hold the vehicle, as at rest with stopped tracks), its velocity is set to
//! 0 and it sticks (a state change at an event: `valuesOfContinuousStatesChanged`).
//! Sticking at `w = 0` has `ẇ = 0` (up to the coupling terms `v r`, `−u r`),
//! so the explicit integrator then stays at rest. Where it cannot stick
//! (a reversal: the traction drives it through zero), nothing is changed.
//! An integrator that locates events never makes such a step, so its
//! results are unchanged (bitwise); Co-Simulation never calls this.
//! Positions are not touched: the distance the integrator's step travelled
//! is its own error (at h = 10 ms the first Euler step alone travels
//! h·V0 = 2.28 mm, where the vehicle stops after 1.74 mm).
//!
//! What is left between events, and why it needs no event: the slip
//! denominator `max(|r ω|, |v_k|, v_eps)` and `|i|` in eq (4) (continuous,
//! with a kink in the derivative: law 0's shear factor is C¹ at zero slip),
//! the breakpoints of lateral law 1 entering or leaving the contact
//! (continuous derivative). Traction law 1 (as printed) jumps at zero slip,
//! a sliding mode (Filippov) that cannot be resolved by finitely many
//! events: it is for reproducing the paper with solver 0, not for Model
//! Exchange.

use super::deriv::{self, Directional, N_OUTPUTS};
pub use super::rhs::Mode;
use super::rhs::{eval_g, signals_re, stiction_indicators, vel_core, Consts, Regime};
use super::{Signals, State};

/// Two indicators per stiction element (u, v, r).
pub const N_EVENT_INDICATORS: usize = 6;

/// The discrete modes: the stiction case of `[u, v, r]` with its sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Modes(pub [Regime; 3]);

impl Modes {
    /// Is every regime one the stiction rule can choose (sign ±1 when
    /// sliding or breaking away, 0 otherwise; Smooth exactly where the
    /// lateral law has no stiction)?
    pub fn check(&self, lateral: super::LateralLaw) -> Result<(), String> {
        for (k, z) in self.0.iter().enumerate() {
            let ok = match z.mode {
                Mode::Sliding | Mode::BreakAway => z.sign == 1 || z.sign == -1,
                Mode::Sticking | Mode::Smooth => z.sign == 0,
            };
            let smooth_expected = k > 0 && lateral == super::LateralLaw::ShearDisplacement;
            if !ok || (z.mode == Mode::Smooth) != smooth_expected {
                return Err(format!("discrete mode {k} = {z:?} is not a mode of this model"));
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Modes {
    /// `u Sliding(+), v Sticking, r BreakAway(-)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, (name, z)) in ["u", "v", "r"].iter().zip(&self.0).enumerate() {
            let sign = match z.sign {
                1 => "(+)",
                -1 => "(-)",
                _ => "",
            };
            write!(f, "{}{name} {:?}{sign}", if k > 0 { ", " } else { "" }, z.mode)?;
        }
        Ok(())
    }
}

/// `ẋ`, the signals and the event indicators in one pass: with the modes
/// frozen (`Some`), or chosen at the point (`None`; the indicators are then
/// those of the chosen modes, all ≥ 0). Returns the modes used.
pub fn eval_all(
    c: &Consts,
    x: &State,
    omega: [f64; 2],
    m: Option<&Modes>,
) -> (State, Signals, [f64; N_EVENT_INDICATORS], Modes) {
    let (f, g) = eval_g(c, x, omega, m.map(|m| &m.0));
    let eps = [c.v_eps, c.v_eps, c.r_eps];
    let mut z = [0.0; N_EVENT_INDICATORS];
    for k in 0..3 {
        let (f_app, cap) = g.stiction_forces[k];
        let p = stiction_indicators(f_app, cap, x[3 + k], eps[k], g.regimes[k]);
        z[2 * k] = p[0];
        z[2 * k + 1] = p[1];
    }
    (f, signals_re(&g.sig), z, Modes(g.regimes))
}

/// The modes the stiction rule chooses at `(x, omega)`.
pub fn modes_at(c: &Consts, x: &State, omega: [f64; 2]) -> Modes {
    Modes(vel_core(c, x[3], x[4], x[5], omega, None).regimes)
}

/// Did the step that ended at `w` jump across the sticking set of a stiction
/// element whose regime was `z` over it (module doc: "Coming to rest")?
/// `f_app`, `cap`: the element's applied force and capacity at the end point.
#[inline]
pub fn jumped_sticking_set(f_app: f64, cap: f64, w: f64, eps: f64, z: Regime) -> bool {
    let s = f64::from(z.sign);
    match z.mode {
        Mode::Sliding => s * w < 0.0,
        Mode::BreakAway => s * (f_app + cap * w / eps) < -cap,
        Mode::Sticking | Mode::Smooth => false,
    }
}

/// The event update at `x` (fmi2NewDiscreteStates, fmi3UpdateDiscreteStates)
/// after a step over which the modes `before` were frozen: the modes chosen
/// at the point ([`modes_at`]), after the rest projection (module doc:
/// "Coming to rest"): the velocity of each element whose step jumped across
/// its sticking set and that can stick at zero velocity is set to 0 in `x`.
/// Returns the modes and whether `x` changed. Without such a step this is
/// [`modes_at`] and `x` is untouched.
pub fn event_update(c: &Consts, x: &mut State, omega: [f64; 2], before: &Modes) -> (Modes, bool) {
    let g = vel_core(c, x[3], x[4], x[5], omega, Some(&before.0));
    let eps = [c.v_eps, c.v_eps, c.r_eps];
    let jumped: [bool; 3] = std::array::from_fn(|k| {
        let (f_app, cap) = g.stiction_forces[k];
        jumped_sticking_set(f_app, cap, x[3 + k], eps[k], before.0[k])
    });
    if !jumped.contains(&true) {
        return (modes_at(c, x, omega), false);
    }
    // Zero every element that jumped; keep the zero only where the element
    // sticks there (an element that cannot stick gets its velocity back, and
    // the others are checked again with it).
    let mut y = *x;
    let mut rest = jumped;
    loop {
        for k in 0..3 {
            y[3 + k] = if rest[k] { 0.0 } else { x[3 + k] };
        }
        let m = modes_at(c, &y, omega);
        let holds: [bool; 3] = std::array::from_fn(|k| !rest[k] || m.0[k].mode == Mode::Sticking);
        if holds == [true; 3] {
            let changed = (3..6).any(|k| y[k].to_bits() != x[k].to_bits());
            *x = y;
            return (m, changed);
        }
        for k in 0..3 {
            rest[k] &= holds[k];
        }
    }
}

/// `ẋ` and the signals with the modes frozen.
pub fn rhs_frozen(c: &Consts, x: &State, omega: [f64; 2], m: &Modes) -> (State, Signals) {
    let (f, g) = eval_g(c, x, omega, Some(&m.0));
    (f, signals_re(&g.sig))
}

/// The outputs (order of [`deriv::OUTPUT_NAMES`]) with the modes frozen.
pub fn outputs_frozen(c: &Consts, x: &State, omega: [f64; 2], m: &Modes) -> [f64; N_OUTPUTS] {
    let (_, g) = eval_g(c, x, omega, Some(&m.0));
    deriv::outputs_of(x, &g.sig)
}

/// Directional derivative with the modes frozen (see [`deriv::directional`]).
pub fn directional_frozen(
    c: &Consts,
    x: &State,
    omega: [f64; 2],
    m: &Modes,
    dx: &State,
    domega: [f64; 2],
) -> Directional {
    deriv::directional(c, x, omega, dx, domega, Some(&m.0))
}

/// Event indicators `[u₁, u₂, v₁, v₂, r₁, r₂]` of the frozen modes (see
/// [`stiction_indicators`]): continuous in the state; all > 0 while the modes
/// are valid.
pub fn event_indicators(
    c: &Consts,
    x: &State,
    omega: [f64; 2],
    m: &Modes,
) -> [f64; N_EVENT_INDICATORS] {
    let g = vel_core(c, x[3], x[4], x[5], omega, Some(&m.0));
    let eps = [c.v_eps, c.v_eps, c.r_eps];
    let mut z = [0.0; N_EVENT_INDICATORS];
    for k in 0..3 {
        let (f_app, cap) = g.stiction_forces[k];
        let p = stiction_indicators(f_app, cap, x[3 + k], eps[k], m.0[k]);
        z[2 * k] = p[0];
        z[2 * k + 1] = p[1];
    }
    z
}
