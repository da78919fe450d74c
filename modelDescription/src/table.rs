//! The variable table of the TrackedVehicle FMU: declared once, here.
//!
//! The FMU (value references, causality checks), the generated
//! `modelDescription.xml` and the documentation all read this table.
//! Names, units and start values follow `MODEL.md` (the model contract) and
//! Table 1 of the paper.

/// FMI 2.0 causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// FMI 2.0 `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// Type and type-specific attributes of a variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Real {
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
        /// Name of a unit in [`UNITS`].
        unit: Option<&'static str>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
    String {
        start: Option<&'static str>,
    },
}

/// The four FMI 2.0 base types, for value-reference lookups.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
}

impl Kind {
    pub const fn base_type(&self) -> BaseType {
        match self {
            Kind::Real { .. } => BaseType::Real,
            Kind::Integer { .. } => BaseType::Integer,
            Kind::Boolean { .. } => BaseType::Boolean,
            Kind::String { .. } => BaseType::String,
        }
    }
}

/// One scalar variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub value_reference: u32,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` means the FMI default for this causality/variability.
    pub initial: Option<Initial>,
    pub kind: Kind,
}

/// A unit definition: name and SI base-unit exponents (kg, m, s, rad).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unit {
    pub name: &'static str,
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub rad: i32,
}

pub const UNITS: &[Unit] = &[
    Unit { name: "m", kg: 0, m: 1, s: 0, rad: 0 },
    Unit { name: "m2", kg: 0, m: 2, s: 0, rad: 0 },
    Unit { name: "rad", kg: 0, m: 0, s: 0, rad: 1 },
    Unit { name: "s", kg: 0, m: 0, s: 1, rad: 0 },
    Unit { name: "kg", kg: 1, m: 0, s: 0, rad: 0 },
    Unit { name: "kg.m2", kg: 1, m: 2, s: 0, rad: 0 },
    Unit { name: "m/s", kg: 0, m: 1, s: -1, rad: 0 },
    Unit { name: "m/s2", kg: 0, m: 1, s: -2, rad: 0 },
    Unit { name: "rad/s", kg: 0, m: 0, s: -1, rad: 1 },
    Unit { name: "N", kg: 1, m: 1, s: -2, rad: 0 },
    Unit { name: "Pa", kg: 1, m: -1, s: -2, rad: 0 },
    Unit { name: "1", kg: 0, m: 0, s: 0, rad: 0 },
];

/// Value references, grouped by base type. Reals 0..=199, Integers 200..,
/// Booleans 300.., Strings 400...
pub mod vr {
    // Inputs
    pub const OMEGA_L: u32 = 0;
    pub const OMEGA_R: u32 = 1;
    // Outputs
    pub const X: u32 = 10;
    pub const Y: u32 = 11;
    pub const PSI: u32 = 12;
    pub const VX: u32 = 13;
    pub const VY: u32 = 14;
    pub const YAW_RATE: u32 = 15;
    pub const AX: u32 = 16;
    pub const AY: u32 = 17;
    pub const SLIP_L: u32 = 18;
    pub const SLIP_R: u32 = 19;
    pub const F_TL: u32 = 20;
    pub const F_TR: u32 = 21;
    pub const D_S: u32 = 22;
    // Parameters: Table 1
    pub const R: u32 = 100;
    pub const A: u32 = 101;
    pub const C: u32 = 102;
    pub const K: u32 = 103;
    pub const MU_X: u32 = 104;
    pub const MU_Y: u32 = 105;
    pub const B: u32 = 106;
    pub const L: u32 = 107;
    pub const I: u32 = 108;
    pub const M: u32 = 109;
    pub const PHI: u32 = 110;
    pub const G: u32 = 111;
    pub const V0: u32 = 112;
    pub const X0: u32 = 113;
    pub const Y0: u32 = 114;
    pub const PSI0: u32 = 115;
    // Model options
    pub const V_EPS: u32 = 116;
    pub const R_EPS: u32 = 117;
    // Solver options
    pub const H: u32 = 118;
    pub const RTOL: u32 = 119;
    pub const ATOL: u32 = 120;
    pub const H_MAX: u32 = 121;
    // Lateral law 1 (shear displacement)
    pub const K_Y: u32 = 122;
    // Integers
    pub const TRACTION_LAW: u32 = 200;
    pub const SOLVER: u32 = 201;
    pub const LATERAL_LAW: u32 = 202;
    // Booleans
    pub const COUPLING: u32 = 300;
}

const fn real(
    name: &'static str,
    value_reference: u32,
    causality: Causality,
    unit: &'static str,
    start: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    description: &'static str,
) -> Variable {
    let (variability, initial) = match causality {
        Causality::Parameter => (Variability::Fixed, Some(Initial::Exact)),
        Causality::Input => (Variability::Continuous, None),
        Causality::Output => (Variability::Continuous, Some(Initial::Calculated)),
        _ => (Variability::Continuous, None),
    };
    Variable {
        name,
        value_reference,
        description,
        causality,
        variability,
        initial,
        kind: Kind::Real { start, min, max, unit: Some(unit) },
    }
}

const fn input(name: &'static str, vr: u32, description: &'static str) -> Variable {
    real(name, vr, Causality::Input, "rad/s", Some(0.0), Some(-20.0), Some(20.0), description)
}

const fn output(name: &'static str, vr: u32, unit: &'static str, description: &'static str) -> Variable {
    real(name, vr, Causality::Output, unit, None, None, None, description)
}

const fn param(
    name: &'static str,
    vr: u32,
    unit: &'static str,
    start: f64,
    min: f64,
    max: f64,
    description: &'static str,
) -> Variable {
    real(name, vr, Causality::Parameter, unit, Some(start), Some(min), Some(max), description)
}

/// Every variable of the FMU, in value-reference order within each type.
pub const VARIABLES: &[Variable] = &[
    input("omega_L", vr::OMEGA_L, "Left sprocket angular speed omega_L, eqs (6)-(7)"),
    input("omega_R", vr::OMEGA_R, "Right sprocket angular speed omega_R, eqs (6), (8)"),
    output("X", vr::X, "m", "Global X position of the centre of gravity, eq (14)"),
    output("Y", vr::Y, "m", "Global Y position of the centre of gravity, eq (15)"),
    output("psi", vr::PSI, "rad", "Yaw angle psi, integral of the yaw rate"),
    output("vx", vr::VX, "m/s", "Body-frame longitudinal velocity u, eq (1)"),
    output("vy", vr::VY, "m/s", "Body-frame lateral velocity v, eq (2)"),
    output("yaw_rate", vr::YAW_RATE, "rad/s", "Yaw rate r, eq (3)"),
    output("ax", vr::AX, "m/s2", "Body-frame longitudinal acceleration F_x/m, eq (1) (accelerometer reading)"),
    output("ay", vr::AY, "m/s2", "Body-frame lateral acceleration F_y/m, eq (2) (accelerometer reading)"),
    output("slip_L", vr::SLIP_L, "1", "Left track slip i_L, eq (6) (sign fixed, driving positive)"),
    output("slip_R", vr::SLIP_R, "1", "Right track slip i_R, eq (6) (sign fixed, driving positive)"),
    output("F_TL", vr::F_TL, "N", "Left tractive force F_T,L, eq (4)"),
    output("F_TR", vr::F_TR, "N", "Right tractive force F_T,R, eq (4)"),
    output("d_s", vr::D_S, "m", "Offset of the instantaneous centre of rotation d_s, eqs (11)-(13)"),
    param("r", vr::R, "m", 0.025, 1e-4, 10.0, "Sprocket radius r, eqs (6)-(8), Table 1"),
    param("A", vr::A, "m2", 0.0068, 1e-6, 100.0, "Track contact area A (per track), eq (5), Table 1"),
    param("c", vr::C, "Pa", 0.6895, 0.0, 1e7, "Apparent soil cohesion c, eq (5), Table 1 (printed value)"),
    param("k", vr::K, "m", 0.006, 1e-6, 10.0, "Shear deformation modulus K, eq (4), Table 1"),
    param("mu_x", vr::MU_X, "1", 0.2, 0.0, 5.0, "Longitudinal resistance coefficient mu_x, eq (9), Table 1"),
    param("mu_y", vr::MU_Y, "1", 0.55, 0.0, 5.0, "Lateral friction coefficient mu_y, eq (10), Table 1"),
    param("b", vr::B, "m", 0.0925, 1e-3, 10.0, "Half track width b (centre to track), eqs (3), (7)-(8), Table 1"),
    param("l", vr::L, "m", 0.1425, 1e-3, 10.0, "Half track contact length l, eqs (3), (10)-(13), Table 1"),
    param("I", vr::I, "kg.m2", 0.0345, 1e-6, 1e7, "Yaw moment of inertia I, eq (3), Table 1"),
    param("m", vr::M, "kg", 1.7, 1e-3, 1e6, "Vehicle mass m, eqs (1)-(2), (5), (9)-(10), Table 1"),
    param("phi", vr::PHI, "rad", 0.5934, 0.0, 1.5, "Soil internal friction angle phi, eq (5), Table 1"),
    param("g", vr::G, "m/s2", 9.81, 0.01, 100.0, "Gravitational acceleration g, eqs (5), (9)-(10)"),
    param("V0", vr::V0, "m/s", 0.228, -10.0, 10.0, "Initial longitudinal velocity u(0), Table 1"),
    param("X0", vr::X0, "m", 0.0, -1e9, 1e9, "Initial global X position"),
    param("Y0", vr::Y0, "m", 0.0, -1e9, 1e9, "Initial global Y position"),
    param("psi0", vr::PSI0, "rad", 0.0, -1e3, 1e3, "Initial yaw angle"),
    param("v_eps", vr::V_EPS, "m/s", 0.01, 1e-9, 1.0, "Speed band standing for zero in the slip denominator (eq 6) and the stiction rule (eq 16)"),
    param("r_eps", vr::R_EPS, "rad/s", 0.01, 1e-9, 1.0, "Yaw-rate band standing for zero in the stiction rule of eq (3) (eq 16)"),
    param("h", vr::H, "s", 0.001, 1e-7, 1.0, "Fixed step of solver 0 (the paper's ode3)"),
    param("rtol", vr::RTOL, "1", 1e-6, 1e-12, 1e-1, "Relative tolerance of the default solver (fmi2SetupExperiment's tolerance overrides it)"),
    param("atol", vr::ATOL, "1", 1e-9, 1e-15, 1e-1, "Absolute tolerance of the default solver"),
    param("h_max", vr::H_MAX, "s", 0.01, 1e-7, 10.0, "Largest step of the default solver (solver 1); steps below it are set by rtol/atol"),
    param("k_y", vr::K_Y, "m", 0.006, 1e-6, 10.0, "Lateral shear deformation modulus K_y of lateral_law 1, eqs (18)-(19) (not the paper's); start: Table 1's K"),
    Variable {
        name: "traction_law",
        value_reference: vr::TRACTION_LAW,
        description: "Shear factor of eq (4): 0 Janosi-Hanamoto with contact length 2l (default), 1 as printed",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        kind: Kind::Integer { start: Some(0), min: Some(0), max: Some(1) },
    },
    Variable {
        name: "solver",
        value_reference: vr::SOLVER,
        description: "0: the paper's fixed-step Bogacki-Shampine ode3 with step h; 1: the default adaptive solver (converged solution)",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        kind: Kind::Integer { start: Some(1), min: Some(0), max: Some(1) },
    },
    Variable {
        name: "lateral_law",
        value_reference: vr::LATERAL_LAW,
        description: "Lateral resistance: 0 the paper's Coulomb law with stiction, eqs (10)-(13), (16) (default); 1 shear stress developing with the lateral shear displacement along each track, eqs (18)-(23) (not the paper's)",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        kind: Kind::Integer { start: Some(0), min: Some(0), max: Some(1) },
    },
    Variable {
        name: "coupling",
        value_reference: vr::COUPLING,
        description: "Eqs (1)-(2) are body-frame accelerations (u' = ax + v r, v' = ay - u r); false drops the coupling terms",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Some(Initial::Exact),
        kind: Kind::Boolean { start: Some(true) },
    },
];

/// Look a variable up by base type and value reference.
pub fn find(base_type: BaseType, value_reference: u32) -> Option<&'static Variable> {
    VARIABLES
        .iter()
        .find(|v| v.value_reference == value_reference && v.kind.base_type() == base_type)
}

/// Look a variable up by name.
pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

pub const MODEL_NAME: &str = "TrackedVehicle";
pub const MODEL_IDENTIFIER: &str = "TrackedVehicle";
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Initialization, steps rejected, solver statistics"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors: illegal call sequences, bad arguments, bad values"),
    ("logAll", "Every call into the FMU"),
];
