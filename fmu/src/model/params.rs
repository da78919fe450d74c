//! Parameters and options of the model, with Table 1 start values (MODEL.md).

use model_description::{by_name, Kind};

/// Physical parameters, Table 1 of the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Sprocket radius r (m).
    pub r: f64,
    /// Track contact area A (m²) (per track).
    pub a: f64,
    /// Apparent cohesion c (Pa).
    pub c: f64,
    /// Shear deformation modulus K (m).
    pub k: f64,
    /// Longitudinal resistance coefficient μx.
    pub mu_x: f64,
    /// Lateral friction coefficient μy.
    pub mu_y: f64,
    /// Half width b (m).
    pub b: f64,
    /// Half contact length l (m).
    pub l: f64,
    /// Yaw inertia I (kg m²).
    pub i_z: f64,
    /// Mass m (kg).
    pub m: f64,
    /// Internal friction angle φ (rad).
    pub phi: f64,
    /// Gravity g (m/s²).
    pub g: f64,
    /// Initial longitudinal speed u(0) (m/s).
    pub v0: f64,
    pub x0: f64,
    pub y0: f64,
    pub psi0: f64,
    /// Lateral shear deformation modulus K_y (m) of lateral law 1 (eqs 18–19
    /// of docs/model.md, not the paper's); unused by law 0.
    pub k_y: f64,
}

/// Shear factor of eq (4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TractionLaw {
    /// Janosi–Hanamoto with contact length L = 2l (default).
    JanosiHanamoto = 0,
    /// As printed in the paper.
    AsPrinted = 1,
}

/// Lateral resistance (docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LateralLaw {
    /// The paper's Coulomb lateral resistance with the stiction rule of
    /// eq (16) on v and r (eqs 10–13): the default.
    Coulomb = 0,
    /// Shear stress developing with the lateral shear displacement of each
    /// contact point (Wong & Chiang 2001), eqs (18)–(23): no stiction on v and
    /// r, continuous in (u, v, r, ω_L, ω_R), no yaw dead zone.
    ShearDisplacement = 1,
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverKind {
    /// The paper's fixed-step Bogacki–Shampine ode3 with step h.
    FixedBs3 = 0,
    /// The default: converged solution (see solver docs).
    Default = 1,
}

/// Model and solver options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    pub traction_law: TractionLaw,
    pub lateral_law: LateralLaw,
    /// Eqs (1)–(2) as body-frame accelerations.
    pub coupling: bool,
    /// Speed band standing for zero (m/s).
    pub v_eps: f64,
    /// Yaw-rate band standing for zero (rad/s).
    pub r_eps: f64,
    pub solver: SolverKind,
    /// Fixed step of solver 0 (s).
    pub h: f64,
    /// Largest step of the default solver (s).
    pub h_max: f64,
    pub rtol: f64,
    pub atol: f64,
}

fn start_real(name: &str) -> f64 {
    match by_name(name).map(|v| v.kind) {
        Some(Kind::Real { start: Some(s), .. }) => s,
        _ => panic!("variable table has no real start value for {name}"),
    }
}

impl Default for Params {
    /// Table 1, read from the variable table so the two cannot disagree.
    fn default() -> Self {
        Params {
            r: start_real("r"),
            a: start_real("A"),
            c: start_real("c"),
            k: start_real("k"),
            mu_x: start_real("mu_x"),
            mu_y: start_real("mu_y"),
            b: start_real("b"),
            l: start_real("l"),
            i_z: start_real("I"),
            m: start_real("m"),
            phi: start_real("phi"),
            g: start_real("g"),
            v0: start_real("V0"),
            x0: start_real("X0"),
            y0: start_real("Y0"),
            psi0: start_real("psi0"),
            k_y: start_real("k_y"),
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            traction_law: TractionLaw::JanosiHanamoto,
            lateral_law: LateralLaw::Coulomb,
            coupling: true,
            v_eps: start_real("v_eps"),
            r_eps: start_real("r_eps"),
            solver: SolverKind::Default,
            h: start_real("h"),
            h_max: start_real("h_max"),
            rtol: start_real("rtol"),
            atol: start_real("atol"),
        }
    }
}
