//! The tracked-vehicle model (MODEL.md): parameters, right-hand side, solvers,
//! and the mapping of FMI variables onto them. No FFI, no `unsafe`.
//!
//! - [`params`]: parameters and options (Table 1 start values);
//! - [`rhs`]: the right-hand side, eqs 1–16 as MODEL.md reads them;
//! - [`solver`]: the paper's fixed-step ode3 and the default adaptive
//!   L-stable Rosenbrock 2(3) (see its module doc for the choice and accuracy);
//! - here: [`TrackedVehicle`], its [`Slave`] impl, validation, serialization.

pub mod deriv;
pub mod hybrid;
pub mod lateral;
pub mod params;
pub mod rhs;
pub mod solver;

pub use params::{LateralLaw, Options, Params, SolverKind, TractionLaw};
pub use solver::{SolverMemory, Stats};

use crate::slave::{ModelError, ModelResult, Slave};
use model_description::vr;

/// Continuous state `[X, Y, psi, u, v, r]`.
pub type State = [f64; 6];

/// Everything the model reports besides the state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Signals {
    pub ax: f64,
    pub ay: f64,
    pub slip_l: f64,
    pub slip_r: f64,
    pub f_tl: f64,
    pub f_tr: f64,
    pub d_s: f64,
}

/// One FMU instance's model.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedVehicle {
    pub params: Params,
    pub options: Options,
    /// Sprocket speeds (ω_L, ω_R) (rad/s).
    pub omega: [f64; 2],
    pub state: State,
    pub time: f64,
    /// True once exit_initialization has taken the initial state from the
    /// parameters; before that the state follows the parameters.
    pub initialized: bool,
    /// Memory of the default solver (last step size).
    pub solver_memory: SolverMemory,
    /// Counters of the last do_step (diagnostics; not part of the FMU state).
    pub last_stats: Stats,
}

/// Serialization format tag and size (see [`Slave::serialize`] below).
const SER_MAGIC: &[u8; 8] = b"TVMODEL3";
const SER_F64S: usize = 16 + 6 + 2 + 6 + 1 + 1 + 1;
const SER_FLAGS: usize = 8;
const SER_LEN: usize = 8 + 4 + SER_FLAGS + SER_F64S * 8;

fn positive(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::Error(format!(
            "parameter {name} = {value} must be a finite number > 0"
        )))
    }
}

fn non_negative(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ModelError::Error(format!(
            "parameter {name} = {value} must be a finite number >= 0"
        )))
    }
}

impl TrackedVehicle {
    /// Initial state from the parameters.
    pub fn initial_state(p: &Params) -> State {
        [p.x0, p.y0, p.psi0, p.v0, 0.0, 0.0]
    }

    /// The state the getters report: before initialization it follows the
    /// parameters (X0, Y0, psi0, V0).
    pub fn current_state(&self) -> State {
        if self.initialized {
            self.state
        } else {
            Self::initial_state(&self.params)
        }
    }

    /// Signals (ax, ay, slips, forces, d_s) at the current state and inputs.
    pub fn signals(&self) -> Signals {
        rhs::derivatives(
            &self.params,
            &self.options,
            &self.current_state(),
            self.omega,
        )
        .1
    }

    /// Check parameters and options; the error names the offending one.
    pub fn validate(p: &Params, o: &Options) -> ModelResult<()> {
        positive("r", p.r)?;
        positive("A", p.a)?;
        non_negative("c", p.c)?;
        positive("k", p.k)?;
        non_negative("mu_x", p.mu_x)?;
        positive("mu_y", p.mu_y)?;
        positive("b", p.b)?;
        positive("l", p.l)?;
        positive("I", p.i_z)?;
        positive("m", p.m)?;
        positive("g", p.g)?;
        if !(p.phi.is_finite()
            && p.phi >= 0.0
            && p.phi < std::f64::consts::FRAC_PI_2
            && p.phi.tan().is_finite()
            && p.phi.tan() < 1e12)
        {
            return Err(ModelError::Error(format!(
                "parameter phi = {} must be in [0, pi/2) so that tan(phi) (eq 5) is finite",
                p.phi
            )));
        }
        for (name, v) in [("V0", p.v0), ("X0", p.x0), ("Y0", p.y0), ("psi0", p.psi0)] {
            finite(name, v)?;
        }
        positive("k_y", p.k_y)?;
        positive("v_eps", o.v_eps)?;
        positive("r_eps", o.r_eps)?;
        positive("h", o.h)?;
        positive("h_max", o.h_max)?;
        positive("rtol", o.rtol)?;
        positive("atol", o.atol)?;
        if o.rtol >= 1.0 {
            return Err(ModelError::Error(format!(
                "parameter rtol = {} must be < 1",
                o.rtol
            )));
        }
        let c = rhs::Consts::new(p, o);
        for (name, v) in [("F_max (eq 5)", c.f_max), ("f_y (eq 10)", c.f_y)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::Error(format!(
                    "derived {name} = {v} is not a finite positive number"
                )));
            }
        }
        Ok(())
    }

    /// A model with the given parameters and options, initialized at time 0.
    pub fn with(params: Params, options: Options) -> ModelResult<Self> {
        let mut m = <Self as Slave>::new();
        m.params = params;
        m.options = options;
        m.exit_initialization()?;
        Ok(m)
    }

    /// Run `n` communication steps of size `dt`; before each step the inputs
    /// are set to `omega(t)` (t = the step's start time), after it
    /// `observe(&self)` is called.
    pub fn simulate(
        &mut self,
        dt: f64,
        n: usize,
        mut omega: impl FnMut(f64) -> [f64; 2],
        mut observe: impl FnMut(&Self),
    ) -> ModelResult<()> {
        for _ in 0..n {
            self.omega = omega(self.time);
            self.do_step(dt)?;
            observe(self);
        }
        Ok(())
    }

    fn write_bytes(&self, out: &mut Vec<u8>) {
        let p = &self.params;
        let o = &self.options;
        out.extend_from_slice(SER_MAGIC);
        out.extend_from_slice(&(SER_LEN as u32).to_le_bytes());
        out.extend_from_slice(&[
            o.traction_law as u8,
            o.coupling as u8,
            o.solver as u8,
            self.initialized as u8,
            o.lateral_law as u8,
            0,
            0,
            0,
        ]);
        let vals: [f64; SER_F64S] = [
            p.r,
            p.a,
            p.c,
            p.k,
            p.mu_x,
            p.mu_y,
            p.b,
            p.l,
            p.i_z,
            p.m,
            p.phi,
            p.g,
            p.v0,
            p.x0,
            p.y0,
            p.psi0,
            o.v_eps,
            o.r_eps,
            o.h,
            o.rtol,
            o.atol,
            o.h_max,
            self.omega[0],
            self.omega[1],
            self.state[0],
            self.state[1],
            self.state[2],
            self.state[3],
            self.state[4],
            self.state[5],
            self.time,
            self.solver_memory.h_last,
            p.k_y,
        ];
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn read_bytes(bytes: &[u8]) -> ModelResult<Self> {
        let bad = |why: String| ModelError::Error(format!("cannot restore the model state: {why}"));
        if bytes.len() != SER_LEN {
            return Err(bad(format!("{} bytes, expected {SER_LEN}", bytes.len())));
        }
        if &bytes[..8] != SER_MAGIC {
            return Err(bad("wrong format tag".into()));
        }
        let len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        if len != SER_LEN {
            return Err(bad(format!("recorded length {len}, expected {SER_LEN}")));
        }
        let flags = &bytes[12..12 + SER_FLAGS];
        let traction_law = match flags[0] {
            0 => TractionLaw::JanosiHanamoto,
            1 => TractionLaw::AsPrinted,
            v => return Err(bad(format!("traction_law {v}"))),
        };
        let bool_of = |v: u8, what: &str| match v {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(bad(format!("{what} flag {v}"))),
        };
        let coupling = bool_of(flags[1], "coupling")?;
        let solver = match flags[2] {
            0 => SolverKind::FixedBs3,
            1 => SolverKind::Default,
            v => return Err(bad(format!("solver {v}"))),
        };
        let initialized = bool_of(flags[3], "initialized")?;
        let lateral_law = match flags[4] {
            0 => LateralLaw::Coulomb,
            1 => LateralLaw::ShearDisplacement,
            v => return Err(bad(format!("lateral_law {v}"))),
        };
        if flags[5..].iter().any(|&b| b != 0) {
            return Err(bad("reserved flag bytes are not zero".into()));
        }
        let mut v = [0.0; SER_F64S];
        for (i, chunk) in bytes[12 + SER_FLAGS..].chunks_exact(8).enumerate() {
            v[i] = f64::from_le_bytes(chunk.try_into().unwrap());
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!("value {i} is not finite")));
        }
        let params = Params {
            r: v[0],
            a: v[1],
            c: v[2],
            k: v[3],
            mu_x: v[4],
            mu_y: v[5],
            b: v[6],
            l: v[7],
            i_z: v[8],
            m: v[9],
            phi: v[10],
            g: v[11],
            v0: v[12],
            x0: v[13],
            y0: v[14],
            psi0: v[15],
            k_y: v[32],
        };
        let options = Options {
            traction_law,
            lateral_law,
            coupling,
            v_eps: v[16],
            r_eps: v[17],
            solver,
            h: v[18],
            rtol: v[19],
            atol: v[20],
            h_max: v[21],
        };
        Ok(TrackedVehicle {
            params,
            options,
            omega: [v[22], v[23]],
            state: [v[24], v[25], v[26], v[27], v[28], v[29]],
            time: v[30],
            initialized,
            solver_memory: SolverMemory { h_last: v[31] },
            last_stats: Stats::default(),
        })
    }
}

fn finite(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ModelError::Error(format!(
            "{name} = {value} is not a finite number"
        )))
    }
}

impl Slave for TrackedVehicle {
    fn new() -> Self {
        let params = Params::default();
        TrackedVehicle {
            params,
            options: Options::default(),
            omega: [0.0; 2],
            state: Self::initial_state(&params),
            time: 0.0,
            initialized: false,
            solver_memory: SolverMemory::default(),
            last_stats: Stats::default(),
        }
    }

    fn setup_experiment(
        &mut self,
        start_time: f64,
        _stop_time: Option<f64>,
        tolerance: Option<f64>,
    ) {
        self.time = start_time;
        if let Some(tol) = tolerance {
            self.options.rtol = tol;
        }
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        Self::validate(&self.params, &self.options)?;
        self.state = Self::initial_state(&self.params);
        self.solver_memory = SolverMemory::default();
        self.initialized = true;
        Ok(())
    }

    fn get_real(&self, vr: u32) -> f64 {
        let s = self.current_state();
        let p = &self.params;
        let o = &self.options;
        match vr {
            vr::OMEGA_L => self.omega[0],
            vr::OMEGA_R => self.omega[1],
            vr::X => s[0],
            vr::Y => s[1],
            vr::PSI => s[2],
            vr::VX => s[3],
            vr::VY => s[4],
            vr::YAW_RATE => s[5],
            // Signals from the reported state and the current inputs.
            vr::AX => self.signals().ax,
            vr::AY => self.signals().ay,
            vr::SLIP_L => self.signals().slip_l,
            vr::SLIP_R => self.signals().slip_r,
            vr::F_TL => self.signals().f_tl,
            vr::F_TR => self.signals().f_tr,
            vr::D_S => self.signals().d_s,
            vr::R => p.r,
            vr::A => p.a,
            vr::C => p.c,
            vr::K => p.k,
            vr::MU_X => p.mu_x,
            vr::MU_Y => p.mu_y,
            vr::B => p.b,
            vr::L => p.l,
            vr::I => p.i_z,
            vr::M => p.m,
            vr::PHI => p.phi,
            vr::G => p.g,
            vr::V0 => p.v0,
            vr::X0 => p.x0,
            vr::Y0 => p.y0,
            vr::PSI0 => p.psi0,
            vr::V_EPS => o.v_eps,
            vr::R_EPS => o.r_eps,
            vr::H => o.h,
            vr::RTOL => o.rtol,
            vr::ATOL => o.atol,
            vr::H_MAX => o.h_max,
            vr::K_Y => p.k_y,
            _ => f64::NAN,
        }
    }

    fn get_integer(&self, vr: u32) -> i32 {
        match vr {
            vr::TRACTION_LAW => self.options.traction_law as i32,
            vr::SOLVER => self.options.solver as i32,
            vr::LATERAL_LAW => self.options.lateral_law as i32,
            _ => 0,
        }
    }

    fn get_boolean(&self, vr: u32) -> bool {
        match vr {
            vr::COUPLING => self.options.coupling,
            _ => false,
        }
    }

    fn get_string(&self, _vr: u32) -> &str {
        ""
    }

    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        let name = model_description::find(model_description::BaseType::Real, vr)
            .map(|v| v.name)
            .unwrap_or("?");
        finite(name, value)?;
        let p = &mut self.params;
        let o = &mut self.options;
        match vr {
            vr::OMEGA_L => self.omega[0] = value,
            vr::OMEGA_R => self.omega[1] = value,
            vr::R => p.r = value,
            vr::A => p.a = value,
            vr::C => p.c = value,
            vr::K => p.k = value,
            vr::MU_X => p.mu_x = value,
            vr::MU_Y => p.mu_y = value,
            vr::B => p.b = value,
            vr::L => p.l = value,
            vr::I => p.i_z = value,
            vr::M => p.m = value,
            vr::PHI => p.phi = value,
            vr::G => p.g = value,
            vr::V0 => p.v0 = value,
            vr::X0 => p.x0 = value,
            vr::Y0 => p.y0 = value,
            vr::PSI0 => p.psi0 = value,
            vr::V_EPS => o.v_eps = value,
            vr::R_EPS => o.r_eps = value,
            vr::H => o.h = value,
            vr::RTOL => o.rtol = value,
            vr::ATOL => o.atol = value,
            vr::H_MAX => o.h_max = value,
            vr::K_Y => p.k_y = value,
            _ => {
                return Err(ModelError::Error(format!(
                    "{name} (value reference {vr}) cannot be set"
                )))
            }
        }
        Ok(())
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        match (vr, value) {
            (vr::TRACTION_LAW, 0) => self.options.traction_law = TractionLaw::JanosiHanamoto,
            (vr::TRACTION_LAW, 1) => self.options.traction_law = TractionLaw::AsPrinted,
            (vr::SOLVER, 0) => self.options.solver = SolverKind::FixedBs3,
            (vr::SOLVER, 1) => self.options.solver = SolverKind::Default,
            (vr::LATERAL_LAW, 0) => self.options.lateral_law = LateralLaw::Coulomb,
            (vr::LATERAL_LAW, 1) => self.options.lateral_law = LateralLaw::ShearDisplacement,
            (vr::LATERAL_LAW, v) => return Err(ModelError::Error(format!(
                "lateral_law = {v}: must be 0 (the paper's Coulomb law) or 1 (shear displacement)"
            ))),
            (vr::TRACTION_LAW, v) => {
                return Err(ModelError::Error(format!(
                    "traction_law = {v}: must be 0 (Janosi-Hanamoto) or 1 (as printed)"
                )))
            }
            (vr::SOLVER, v) => {
                return Err(ModelError::Error(format!(
                    "solver = {v}: must be 0 (paper's ode3) or 1 (default)"
                )))
            }
            _ => {
                return Err(ModelError::Error(format!(
                    "integer value reference {vr} cannot be set"
                )))
            }
        }
        Ok(())
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> ModelResult<()> {
        match vr {
            vr::COUPLING => self.options.coupling = value,
            _ => {
                return Err(ModelError::Error(format!(
                    "boolean value reference {vr} cannot be set"
                )))
            }
        }
        Ok(())
    }

    fn set_string(&mut self, vr: u32, _value: &str) -> ModelResult<()> {
        Err(ModelError::Error(format!(
            "string value reference {vr} cannot be set"
        )))
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn do_step(&mut self, step: f64) -> ModelResult<()> {
        if !self.initialized {
            return Err(ModelError::Error(
                "do_step before exit_initialization".into(),
            ));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(ModelError::Error(format!(
                "communication step size {step} must be a finite number > 0"
            )));
        }
        finite("input omega_L", self.omega[0])?;
        finite("input omega_R", self.omega[1])?;
        // Parameters may have been changed since initialization (tunable ones,
        // or through the public fields): check again, it is cheap.
        Self::validate(&self.params, &self.options)?;
        let c = rhs::Consts::new(&self.params, &self.options);
        let mut y = self.state;
        let mut mem = self.solver_memory;
        let result = match self.options.solver {
            SolverKind::FixedBs3 => solver::fixed_bs3(&c, &mut y, self.omega, step, self.options.h),
            SolverKind::Default => {
                let tol = solver::Tolerances::of(&self.options);
                solver::rosenbrock23(&c, &mut y, self.omega, step, &tol, &mut mem)
            }
        };
        let stats = result.map_err(|e| ModelError::Error(format!("at t = {}: {e}", self.time)))?;
        if !y.iter().all(|v| v.is_finite()) {
            return Err(ModelError::Error(format!(
                "at t = {}: the solver produced a non-finite state",
                self.time
            )));
        }
        self.state = y;
        self.solver_memory = mem;
        self.last_stats = stats;
        self.time += step;
        Ok(())
    }

    /// Format: 8-byte tag `TVMODEL3`, u32 total length, 8 flag bytes
    /// (traction_law, coupling, solver, initialized, lateral_law, 3 reserved
    /// zeros), then 33 little-endian f64: 16 params, v_eps, r_eps, h, rtol,
    /// atol, h_max, omega_L, omega_R, the six states, time, the default
    /// solver's last step size, k_y.
    fn serialize(&self, out: &mut Vec<u8>) {
        self.write_bytes(out);
    }

    fn deserialize(&mut self, bytes: &[u8]) -> ModelResult<()> {
        let restored = Self::read_bytes(bytes)?;
        if restored.initialized {
            Self::validate(&restored.params, &restored.options)?;
        }
        *self = restored;
        Ok(())
    }
}
