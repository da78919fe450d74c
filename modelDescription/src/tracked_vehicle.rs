//! The TrackedVehicle FMU's variables: declared once, here.
//!
//! Everything else is generated from this declaration ([`declare_variables!`]):
//! the value references ([`vr`]), the table the XML, the documentation and the
//! FMI layer read ([`VARIABLES`], [`lookup`]), the model's structs with their
//! start values ([`Params`], [`Options`], [`Inputs`], [`Pose`], [`Signals`]),
//! get/set by value reference ([`Vars`], [`VarsMut`]), the range checks (the
//! declared min/max) and the serde derives of the FMU state. Names, units and
//! start values follow docs/model.md (the model contract) and Table 1 of the
//! paper.
//!
//! Adding a parameter: one row below (in `Params` or `Options`), plus its
//! physics (fmu/src/model/rhs.rs) and, if it needs a check beyond its range,
//! a line in `TrackedVehicle::validate` (fmu/src/model/mod.rs).

use fmi2_description::{declare_variables, fmi_enum, DefaultExperiment, ModelExchangeInfo, ModelInfo, Unit};

fmi_enum! {
    /// Shear factor of eq (4) (`traction_law`).
    pub enum TractionLaw {
        /// Janosi–Hanamoto with contact length L = 2l (default).
        JanosiHanamoto = 0,
        /// As printed in the paper.
        AsPrinted = 1,
    }
}

fmi_enum! {
    /// Lateral resistance (`lateral_law`, docs/model.md).
    pub enum LateralLaw {
        /// The paper's Coulomb lateral resistance with the stiction rule of
        /// eq (16) on v and r (eqs (10)–(13)): reproduces the paper; a yaw dead zone.
        Coulomb = 0,
        /// Shear stress developing with the lateral shear displacement of each
        /// contact point (Wong & Chiang 2001), eqs (18)–(23): no stiction on v
        /// and r, continuous in (u, v, r, ω_L, ω_R), no yaw dead zone: the
        /// default (docs/model.md, "Which law is the default").
        ShearDisplacement = 1,
    }
}

fmi_enum! {
    /// How the ground carries the vehicle (`contact`, docs/model.md).
    pub enum Contact {
        /// The paper's continuous track on each side, contact length 2l (default).
        Track = 0,
        /// Skid-steered wheels (Yu et al. 2010): `n_wheels` contact patches of length
        /// `a_w` per side, the shear-displacement law on each patch, eqs (28)-(31).
        Wheels = 1,
    }
}

fmi_enum! {
    /// When Model Exchange chooses the stiction modes (`mode_selection`).
    pub enum ModeSelection {
        /// Frozen between events, chosen in event mode (the FMI 2.0 way; default).
        Events = 0,
        /// Chosen at every evaluation of the right-hand side (no events).
        Pointwise = 1,
    }
}

fmi_enum! {
    /// Integration method (`solver`).
    pub enum SolverKind {
        /// The paper's fixed-step Bogacki–Shampine ode3 with step h.
        FixedBs3 = 0,
        /// The default: converged solution (see the solver docs).
        Default = 1,
    }
}

declare_variables! {
    /// Sprocket speeds (ω_L, ω_R), held over each communication step.
    inputs: pub struct Inputs = InputsOf<f64>(input, continuous, default) {
        omega_l: f64 = 0.0 => "omega_L" @ OMEGA_L = 0,
            "Left sprocket angular speed omega_L, eqs (6)-(7)", unit "rad/s", min -20.0, max 20.0;
        omega_r: f64 = 0.0 => "omega_R" @ OMEGA_R = 1,
            "Right sprocket angular speed omega_R, eqs (6), (8)", unit "rad/s", min -20.0, max 20.0;
    }

    /// The pose and body velocities: the continuous state `[X, Y, psi, u, v, r]`
    /// (Model Exchange: the continuous states, in this order; their start is
    /// computed from X0, Y0, psi0, V0 at initialization).
    pose: pub struct Pose = PoseOf<f64>(output, continuous, calculated) {
        x: f64 => "X" @ X = 10, "Global X position of the centre of gravity, eq (14)", unit "m", depends [X0];
        y: f64 => "Y" @ Y = 11, "Global Y position of the centre of gravity, eq (15)", unit "m", depends [Y0];
        psi: f64 => "psi" @ PSI = 12, "Yaw angle psi, integral of the yaw rate", unit "rad", depends [PSI0];
        vx: f64 => "vx" @ VX = 13, "Body-frame longitudinal velocity u, eq (1)", unit "m/s", depends [V0];
        vy: f64 => "vy" @ VY = 14, "Body-frame lateral velocity v, eq (2)", unit "m/s", depends [];
        yaw_rate: f64 => "yaw_rate" @ YAW_RATE = 15, "Yaw rate r, eq (3)", unit "rad/s", depends [];
    }

    /// The time derivatives of the continuous states (Model Exchange;
    /// fmi2GetDerivatives returns them in this order). `depends`: the inputs,
    /// states and parameters of each equation (the union over both lateral
    /// laws and both traction laws).
    derivatives: pub struct Derivatives = DerivativesOf<f64>(local, continuous, calculated) {
        der_x: f64 => "der(X)" @ DER_X = 30, "Time derivative of X, eq (14): u cos(psi) - v sin(psi)", unit "m/s",
            derivative_of X, depends [PSI, VX, VY];
        der_y: f64 => "der(Y)" @ DER_Y = 31, "Time derivative of Y, eq (15): u sin(psi) + v cos(psi)", unit "m/s",
            derivative_of Y, depends [PSI, VX, VY];
        der_psi: f64 => "der(psi)" @ DER_PSI = 32, "Time derivative of psi: the yaw rate r", unit "rad/s",
            derivative_of PSI, depends [YAW_RATE];
        der_vx: f64 => "der(vx)" @ DER_VX = 33, "Time derivative of u, eq (1): F_x/m + v r", unit "m/s2",
            derivative_of VX, depends [VX, VY, YAW_RATE, OMEGA_L, OMEGA_R, R, A, C, K, MU_X, B, L, M, PHI, G, V_EPS, TRACTION_LAW, COUPLING, CONTACT, A_W];
        der_vy: f64 => "der(vy)" @ DER_VY = 34, "Time derivative of v, eq (2): F_y/m - u r", unit "m/s2",
            derivative_of VY, depends [VX, VY, YAW_RATE, OMEGA_L, OMEGA_R, R, MU_Y, L, M, G, K_Y, V_EPS, LATERAL_LAW, COUPLING, CONTACT, N_WHEELS, A_W];
        der_yaw_rate: f64 => "der(yaw_rate)" @ DER_YAW_RATE = 35, "Time derivative of r, eq (3): M_z/I", unit "rad/s2",
            derivative_of YAW_RATE, depends [VX, VY, YAW_RATE, OMEGA_L, OMEGA_R, R, A, C, K, MU_Y, B, L, I, M, PHI, G, K_Y, V_EPS, R_EPS, TRACTION_LAW, LATERAL_LAW, COUPLING, CONTACT, N_WHEELS, A_W];
    }

    /// Everything the model reports besides the state (from the right-hand
    /// side at the current state and inputs).
    signals: pub struct Signals = SignalsOf<f64>(output, continuous, calculated) {
        ax: f64 => "ax" @ AX = 16,
            "Body-frame longitudinal acceleration F_x/m, eq (1) (accelerometer reading)", unit "m/s2",
            depends [VX, YAW_RATE, OMEGA_L, OMEGA_R, R, A, C, K, MU_X, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W];
        ay: f64 => "ay" @ AY = 17,
            "Body-frame lateral acceleration F_y/m, eq (2) (accelerometer reading)", unit "m/s2",
            depends [VX, VY, YAW_RATE, OMEGA_L, OMEGA_R, R, MU_Y, L, M, G, K_Y, V_EPS, LATERAL_LAW, COUPLING, CONTACT, N_WHEELS, A_W];
        slip_l: f64 => "slip_L" @ SLIP_L = 18,
            "Left track slip i_L, eq (6) (sign fixed, driving positive)", unit "1",
            depends [VX, YAW_RATE, OMEGA_L, R, B, V_EPS];
        slip_r: f64 => "slip_R" @ SLIP_R = 19,
            "Right track slip i_R, eq (6) (sign fixed, driving positive)", unit "1",
            depends [VX, YAW_RATE, OMEGA_R, R, B, V_EPS];
        f_tl: f64 => "F_TL" @ F_TL = 20, "Left tractive force F_T,L, eq (4) (contact = 1: the sum over the left wheels, eq (29))", unit "N",
            depends [VX, YAW_RATE, OMEGA_L, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W];
        f_tr: f64 => "F_TR" @ F_TR = 21, "Right tractive force F_T,R, eq (4) (contact = 1: the sum over the right wheels, eq (29))", unit "N",
            depends [VX, YAW_RATE, OMEGA_R, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W];
        d_s: f64 => "d_s" @ D_S = 22,
            "Offset of the instantaneous centre of rotation d_s, eqs (11)-(13) (contact = 1: l F_y/(mu_y m g), eq (31))", unit "m",
            depends [VX, VY, YAW_RATE, OMEGA_L, OMEGA_R, R, MU_Y, L, M, G, K_Y, V_EPS, LATERAL_LAW, COUPLING, CONTACT, N_WHEELS, A_W];
        current_l: f64 => "current_L" @ CURRENT_L = 23,
            "Left motor armature current I_L, eqs (24)-(26) (positive when the motor drives forward)", unit "A",
            depends [VX, YAW_RATE, OMEGA_L, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W, GEAR_RATIO, ETA_GEAR, K_T, I_0, TAU_C, B_V];
        current_r: f64 => "current_R" @ CURRENT_R = 24,
            "Right motor armature current I_R, eqs (24)-(26) (positive when the motor drives forward)", unit "A",
            depends [VX, YAW_RATE, OMEGA_R, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W, GEAR_RATIO, ETA_GEAR, K_T, I_0, TAU_C, B_V];
        power_l: f64 => "power_L" @ POWER_L = 25,
            "Left motor electrical input power P_L = U_L I_L, eq (27) (negative when regenerating)", unit "W",
            depends [VX, YAW_RATE, OMEGA_L, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W, GEAR_RATIO, ETA_GEAR, K_T, I_0, TAU_C, B_V, R_A];
        power_r: f64 => "power_R" @ POWER_R = 26,
            "Right motor electrical input power P_R = U_R I_R, eq (27) (negative when regenerating)", unit "W",
            depends [VX, YAW_RATE, OMEGA_R, R, A, C, K, B, L, M, PHI, G, V_EPS, TRACTION_LAW, CONTACT, A_W, GEAR_RATIO, ETA_GEAR, K_T, I_0, TAU_C, B_V, R_A];
    }

    /// Physical parameters, Table 1 of the paper.
    params: pub struct Params(parameter, fixed, exact) {
        r: f64 = 0.025 => "r" @ R = 100,
            "Sprocket radius r, eqs (6)-(8), Table 1", unit "m", min 1e-4, max 10.0;
        a: f64 = 0.0068 => "A" @ A = 101,
            "Track contact area A (per track), eq (5), Table 1", unit "m2", min 1e-6, max 100.0;
        c: f64 = 0.6895 => "c" @ C = 102,
            "Apparent soil cohesion c, eq (5), Table 1 (printed value)", unit "Pa", min 0.0, max 1e7;
        k: f64 = 0.006 => "k" @ K = 103,
            "Shear deformation modulus K, eq (4), Table 1 (contact = 1: over the patch length a_w, eq (29))", unit "m", min 1e-6, max 10.0;
        mu_x: f64 = 0.2 => "mu_x" @ MU_X = 104,
            "Longitudinal resistance coefficient mu_x, eq (9), Table 1", unit "1", min 0.0, max 5.0;
        mu_y: f64 = 0.55 => "mu_y" @ MU_Y = 105,
            "Lateral friction coefficient mu_y, eq (10), Table 1 (contact = 1: the coefficient proper, lateral capacity mu_y m g, eq (30))", unit "1", min 0.0, max 5.0;
        b: f64 = 0.0925 => "b" @ B = 106,
            "Half track width b (centre to track), eqs (3), (7)-(8), Table 1", unit "m", min 1e-3, max 10.0;
        l: f64 = 0.1425 => "l" @ L = 107,
            "Half track contact length l, eqs (3), (10)-(13), Table 1", unit "m", min 1e-3, max 10.0;
        i_z: f64 = 0.0345 => "I" @ I = 108,
            "Yaw moment of inertia I, eq (3), Table 1", unit "kg.m2", min 1e-6, max 1e7;
        m: f64 = 1.7 => "m" @ M = 109,
            "Vehicle mass m, eqs (1)-(2), (5), (9)-(10), Table 1", unit "kg", min 1e-3, max 1e6;
        phi: f64 = 0.5934 => "phi" @ PHI = 110,
            "Soil internal friction angle phi, eq (5), Table 1 (contact = 1: per wheel N_w tan(phi), eq (29))", unit "rad", min 0.0, max 1.5;
        g: f64 = 9.81 => "g" @ G = 111,
            "Gravitational acceleration g, eqs (5), (9)-(10)", unit "m/s2", min 0.01, max 100.0;
        v0: f64 = 0.228 => "V0" @ V0 = 112,
            "Initial longitudinal velocity u(0), Table 1", unit "m/s", min -10.0, max 10.0;
        x0: f64 = 0.0 => "X0" @ X0 = 113, "Initial global X position", unit "m", min -1e9, max 1e9;
        y0: f64 = 0.0 => "Y0" @ Y0 = 114, "Initial global Y position", unit "m", min -1e9, max 1e9;
        psi0: f64 = 0.0 => "psi0" @ PSI0 = 115, "Initial yaw angle", unit "rad", min -1e3, max 1e3;
        k_y: f64 = 0.006 => "k_y" @ K_Y = 122,
            "Lateral shear deformation modulus K_y of lateral_law 1, eqs (18)-(19) (not the paper's); start: Table 1's K",
            unit "m", min 1e-6, max 10.0;
        gear_ratio: f64 = 30.0 => "gear_ratio" @ GEAR_RATIO = 123,
            "Gearbox ratio G (motor speed / sprocket speed), eqs (25), (27); start: a guess for the paper's 12-V geared DC motors",
            unit "1", min 1e-3, max 1e4;
        eta_gear: f64 = 0.7 => "eta_gear" @ ETA_GEAR = 124,
            "Gearbox efficiency eta in (0, 1], eq (25): 1/eta when motoring, eta when regenerating; start: a guess",
            unit "1", min 0.01, max 1.0;
        k_t: f64 = 0.01 => "k_t" @ K_T = 125,
            "Motor torque constant k_t (N.m/A, = the back-EMF constant in V.s/rad), eqs (26)-(27); start: a guess",
            unit "N.m/A", min 1e-6, max 100.0;
        r_a: f64 = 2.0 => "R_a" @ R_A = 126,
            "Motor armature resistance R_a, eq (27); start: a guess", unit "Ohm", min 0.0, max 1e4;
        i_0: f64 = 0.1 => "I_0" @ I_0 = 127,
            "Motor no-load current I_0, eq (26); start: a guess", unit "A", min 0.0, max 1e3;
        tau_c: f64 = 0.01 => "tau_c" @ TAU_C = 128,
            "Coulomb loss torque tau_c at the sprocket, eq (24), smoothed by tanh(omega/omega_c), omega_c = v_eps/r; start: a guess",
            unit "N.m", min 0.0, max 1e4;
        b_v: f64 = 1e-4 => "b_v" @ B_V = 129,
            "Viscous loss coefficient b_v at the sprocket, eq (24); start: a guess", unit "N.m.s/rad", min 0.0, max 1e4;
        n_wheels: i32 = 2 => "n_wheels" @ N_WHEELS = 205,
            "Wheels per side under contact = 1, at x_i = l (n - 1 - 2i)/(n - 1) (x_0 = 0 for n = 1), eq (28)",
            min 1, max 8;
        a_w: f64 = 0.05 => "a_w" @ A_W = 130,
            "Contact-patch length a_w of one wheel along x under contact = 1, eqs (28)-(30); start: a guess",
            unit "m", min 1e-4, max 10.0;
    }

    /// Model and solver options.
    options: pub struct Options(parameter, fixed, exact) {
        v_eps: f64 = 0.01 => "v_eps" @ V_EPS = 116,
            "Speed band standing for zero in the slip denominator (eq (6)) and the stiction rule (eq (16))",
            unit "m/s", min 1e-9, max 1.0;
        r_eps: f64 = 0.01 => "r_eps" @ R_EPS = 117,
            "Yaw-rate band standing for zero in the stiction rule of eq (3) (eq (16))",
            unit "rad/s", min 1e-9, max 1.0;
        h: f64 = 0.001 => "h" @ H = 118,
            "Fixed step of solver 0 (the paper's ode3)", unit "s", min 1e-7, max 1.0;
        rtol: f64 = 1e-6 => "rtol" @ RTOL = 119,
            "Relative tolerance of the default solver (fmi2SetupExperiment's tolerance overrides it)",
            unit "1", min 1e-12, max 1e-1;
        atol: f64 = 1e-9 => "atol" @ ATOL = 120,
            "Absolute tolerance of the default solver", unit "1", min 1e-15, max 1e-1;
        h_max: f64 = 0.01 => "h_max" @ H_MAX = 121,
            "Largest step of the default solver (solver 1); steps below it are set by rtol/atol",
            unit "s", min 1e-7, max 10.0;
        traction_law: TractionLaw = TractionLaw::JanosiHanamoto => "traction_law" @ TRACTION_LAW = 200,
            "Shear factor of eq (4): 0 Janosi-Hanamoto with contact length 2l (default), 1 as printed";
        solver: SolverKind = SolverKind::Default => "solver" @ SOLVER = 201,
            "0: the paper's fixed-step Bogacki-Shampine ode3 with step h; 1: the default adaptive solver (converged solution)";
        lateral_law: LateralLaw = LateralLaw::ShearDisplacement => "lateral_law" @ LATERAL_LAW = 202,
            "Lateral resistance: 0 the paper's Coulomb law with stiction, eqs (10)-(13), (16) (reproduces the paper; a yaw dead zone); 1 shear stress developing with the lateral shear displacement along each track, eqs (18)-(23) (not the paper's; default: no dead zone)";
        mode_selection: ModeSelection = ModeSelection::Events => "mode_selection" @ MODE_SELECTION = 203,
            "Model Exchange only: 0 the stiction modes are frozen between events and chosen in event mode (fmi2NewDiscreteStates; for integrators, default); 1 chosen at every evaluation (a piecewise-smooth right-hand side without events, for tools that evaluate it pointwise without event mode, e.g. CasADi's DaeBuilder)";
        contact: Contact = Contact::Track => "contact" @ CONTACT = 204,
            "Ground contact: 0 the paper's continuous track (default); 1 skid-steered wheels, n_wheels patches of length a_w per side, the shear-displacement law on each (eqs (28)-(31), not the paper's; needs lateral_law = 1)";
        coupling: bool = true => "coupling" @ COUPLING = 300,
            "Eqs (1)-(2) are body-frame accelerations (u' = ax + v r, v' = ay - u r); false drops the coupling terms";
    }
}

/// The old name of [`lookup`].
pub use self::lookup as find;

pub const UNITS: &[Unit] = &[
    Unit { name: "m", kg: 0, m: 1, s: 0, rad: 0, a: 0 },
    Unit { name: "m2", kg: 0, m: 2, s: 0, rad: 0, a: 0 },
    Unit { name: "rad", kg: 0, m: 0, s: 0, rad: 1, a: 0 },
    Unit { name: "s", kg: 0, m: 0, s: 1, rad: 0, a: 0 },
    Unit { name: "kg", kg: 1, m: 0, s: 0, rad: 0, a: 0 },
    Unit { name: "kg.m2", kg: 1, m: 2, s: 0, rad: 0, a: 0 },
    Unit { name: "m/s", kg: 0, m: 1, s: -1, rad: 0, a: 0 },
    Unit { name: "m/s2", kg: 0, m: 1, s: -2, rad: 0, a: 0 },
    Unit { name: "rad/s2", kg: 0, m: 0, s: -2, rad: 1, a: 0 },
    Unit { name: "rad/s", kg: 0, m: 0, s: -1, rad: 1, a: 0 },
    Unit { name: "N", kg: 1, m: 1, s: -2, rad: 0, a: 0 },
    Unit { name: "Pa", kg: 1, m: -1, s: -2, rad: 0, a: 0 },
    Unit { name: "1", kg: 0, m: 0, s: 0, rad: 0, a: 0 },
    Unit { name: "A", kg: 0, m: 0, s: 0, rad: 0, a: 1 },
    Unit { name: "W", kg: 1, m: 2, s: -3, rad: 0, a: 0 },
    Unit { name: "Ohm", kg: 1, m: 2, s: -3, rad: 0, a: -2 },
    Unit { name: "N.m", kg: 1, m: 2, s: -2, rad: 0, a: 0 },
    Unit { name: "N.m/A", kg: 1, m: 2, s: -2, rad: 0, a: -1 },
    Unit { name: "N.m.s/rad", kg: 1, m: 2, s: -1, rad: -1, a: 0 },
];

pub const MODEL_NAME: &str = "TrackedVehicle";
pub const MODEL_IDENTIFIER: &str = "TrackedVehicle";
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "Initialization, steps rejected, solver statistics"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors: illegal call sequences, bad arguments, bad values"),
    ("logAll", "Every call into the FMU"),
];

/// Short description of the model (the paper).
pub const DESCRIPTION: &str = "Tracked-vehicle dynamic model (longitudinal, lateral and yaw, \
Janosi-Hanamoto traction) of Ruslan et al., 'Development and validation of tracked vehicle \
dynamic model for model-based path tracking control', eqs (1)-(16) and Table 1";

/// Everything modelDescription.xml is made of.
pub const INFO: ModelInfo = ModelInfo {
    model_name: MODEL_NAME,
    model_identifier: MODEL_IDENTIFIER,
    description: DESCRIPTION,
    author: "TrackedVehicle FMU project (model: Ruslan et al.)",
    version: env!("CARGO_PKG_VERSION"),
    license: "MIT",
    variables: VARIABLES,
    units: UNITS,
    log_categories: LOG_CATEGORIES,
    default_experiment: DefaultExperiment {
        start_time: 0.0,
        stop_time: 10.0,
        // The default solver's relative tolerance.
        tolerance: var::RTOL.real_start(),
        step_size: 0.01,
    },
    // Six event indicators: two per stiction element (u, v, r), see the
    // model's `hybrid` module.
    model_exchange: Some(ModelExchangeInfo { number_of_event_indicators: 6 }),
    provides_directional_derivative: true,
};
