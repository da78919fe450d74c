//! The tracked-vehicle model (docs/model.md): parameters, right-hand side,
//! solvers, and the model's side of the FMI traits. No FFI, no `unsafe`.
//!
//! - [`params`]: parameters, options, inputs and outputs, generated from the
//!   declaration in the crate `model_description` (Table 1 start values);
//! - [`rhs`]: the right-hand side, eqs 1–16 as docs/model.md reads them;
//! - [`solver`]: the paper's fixed-step ode3 and the default adaptive
//!   L-stable Rosenbrock 2(3) (see its module doc for the choice and accuracy);
//! - here: [`TrackedVehicle`], its [`Model`]/[`CoSimulation`] impls,
//!   validation, the caches of the fast path, the FMU-state form.
//!
//! # Fast path
//!
//! Parameters are validated and the derived constants ([`rhs::Consts`])
//! computed once per parameter set, not per step: the result is cached with
//! the parameters and options it was computed from, and reused while they are
//! bitwise the same (a key compare of a few nanoseconds, which also catches
//! writes to the public fields). The output signals are computed once per
//! (inputs, state, constants) the same way, when first read: a step and a
//! read of 13 outputs cost one right-hand-side evaluation for the outputs,
//! not 7. Nothing allocates on the success paths of get, set and do_step.

pub mod deriv;
pub mod hybrid;
pub mod lateral;
pub mod params;
pub mod rhs;
pub mod solver;

pub use params::{Inputs, LateralLaw, Options, Params, Pose, Signals, SolverKind, TractionLaw};
pub use solver::{SolverMemory, Stats};

use fmi2::model::unknown_value_reference;
use fmi2::{CoSimulation, Model, ModelError, ModelResult};
use model_description::{self as md, BaseType, ModelInfo, Value, Variable, Vars, VarsMut};
use serde::{Deserialize, Serialize};

/// Continuous state `[X, Y, psi, u, v, r]`.
pub type State = [f64; 6];

/// A communication step this small is taken as one ode3 step of exactly its
/// size with the default solver too (as solver 0 takes a step shorter than
/// its h): below ~1e-17 s the adaptive solver's step-size floor would call it
/// an underflow, and one explicit step of 1e-15 s is exact to rounding for
/// this model (its fastest time constants are far above 1e-9 s).
pub const TINY_STEP: f64 = 1e-15;

/// Validated derived constants of one parameter/option set (cache; only
/// successful validations are kept, so the cache is plain data and an FMU
/// state copies it with the model).
#[derive(Debug, Clone, Copy)]
struct Derived {
    params: Params,
    options: Options,
    /// Incremented at every recomputation: the key of the signal cache.
    generation: u64,
    consts: rhs::Consts,
}

/// Output signals at (inputs, state, constants) (cache).
#[derive(Debug, Clone, Copy)]
struct SignalCache {
    generation: u64,
    inputs: Inputs,
    state: State,
    signals: Signals,
}

/// One FMU instance's model.
///
/// The fields are public for reading and for tests; the caches behind the
/// FMI getters and `do_step` are keyed by the values, so writing a field
/// directly is safe too (it is then validated at the next step or read).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "Saved", from = "Saved")]
pub struct TrackedVehicle {
    pub params: Params,
    pub options: Options,
    /// Sprocket speeds (ω_L, ω_R) (rad/s): the inputs `omega_L`, `omega_R`.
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
    derived: Option<Derived>,
    signal_cache: Option<SignalCache>,
    generation: u64,
}

impl PartialEq for TrackedVehicle {
    /// Equality of the model, not of its caches.
    fn eq(&self, o: &Self) -> bool {
        self.params == o.params
            && self.options == o.options
            && self.omega == o.omega
            && self.state == o.state
            && self.time == o.time
            && self.initialized == o.initialized
            && self.solver_memory == o.solver_memory
            && self.last_stats == o.last_stats
    }
}

/// The FMU-state form of the model (what `Model::serialize_state` and
/// fmi2SerializeFMUstate store): everything but the caches and statistics.
#[derive(Serialize, Deserialize)]
struct Saved {
    params: Params,
    options: Options,
    inputs: Inputs,
    state: State,
    time: f64,
    initialized: bool,
    h_last: f64,
}

impl From<TrackedVehicle> for Saved {
    fn from(m: TrackedVehicle) -> Self {
        Saved {
            params: m.params,
            options: m.options,
            inputs: m.inputs(),
            state: m.state,
            time: m.time,
            initialized: m.initialized,
            h_last: m.solver_memory.h_last,
        }
    }
}

impl From<Saved> for TrackedVehicle {
    /// Unchecked: `Model::check_restored` checks a restored model.
    fn from(s: Saved) -> Self {
        let mut m = TrackedVehicle::new_at(s.params);
        m.options = s.options;
        m.omega = [s.inputs.omega_l, s.inputs.omega_r];
        m.state = s.state;
        m.time = s.time;
        m.initialized = s.initialized;
        m.solver_memory = SolverMemory { h_last: s.h_last };
        m
    }
}

impl TrackedVehicle {
    /// A restored model is checked like a set one: every value against its
    /// declaration, the state finite, and an initialized model's parameters
    /// as exit_initialization checks them.
    fn check_saved(&self) -> Result<(), String> {
        self.params.check()?;
        self.options.check()?;
        self.inputs().check()?;
        if let Some(i) = self.state.iter().position(|x| !x.is_finite()) {
            return Err(format!("state component {i} = {} is not finite", self.state[i]));
        }
        if !self.time.is_finite() {
            return Err(format!("time = {} is not finite", self.time));
        }
        let h = self.solver_memory.h_last;
        if !(h.is_finite() && h >= 0.0) {
            return Err(format!("the solver's last step {h} is not finite and >= 0"));
        }
        if self.initialized {
            Self::validate(&self.params, &self.options).map_err(|e| e.message().to_string())?;
        }
        Ok(())
    }
}

fn positive(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::Error(format!("parameter {name} = {value} must be a finite number > 0")))
    }
}

fn non_negative(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ModelError::Error(format!("parameter {name} = {value} must be a finite number >= 0")))
    }
}

fn finite(name: &str, value: f64) -> ModelResult<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ModelError::Error(format!("{name} = {value} is not a finite number")))
    }
}

fn pose_of(s: &State) -> Pose {
    Pose { x: s[0], y: s[1], psi: s[2], vx: s[3], vy: s[4], yaw_rate: s[5] }
}

fn same_bits(a: &State, b: &State) -> bool {
    a.iter().zip(b).fold(0u64, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits())) == 0
}

const NAN_SIGNALS: Signals = Signals {
    ax: f64::NAN,
    ay: f64::NAN,
    slip_l: f64::NAN,
    slip_r: f64::NAN,
    f_tl: f64::NAN,
    f_tr: f64::NAN,
    d_s: f64::NAN,
};

impl TrackedVehicle {
    /// Start values, with the given parameters.
    fn new_at(params: Params) -> Self {
        TrackedVehicle {
            params,
            options: Options::default(),
            omega: {
                let i = Inputs::default();
                [i.omega_l, i.omega_r]
            },
            state: Self::initial_state(&params),
            time: 0.0,
            initialized: false,
            solver_memory: SolverMemory::default(),
            last_stats: Stats::default(),
            derived: None,
            signal_cache: None,
            generation: 0,
        }
    }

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

    /// The inputs as their declared struct.
    pub fn inputs(&self) -> Inputs {
        Inputs { omega_l: self.omega[0], omega_r: self.omega[1] }
    }

    /// Signals (ax, ay, slips, forces, d_s) at the current state and inputs,
    /// computed afresh (the FMI getters use a cache).
    pub fn signals(&self) -> Signals {
        rhs::derivatives(&self.params, &self.options, &self.current_state(), self.omega).1
    }

    /// Check parameters and options and compute the derived constants; the
    /// error names the offending parameter.
    pub fn validated_consts(p: &Params, o: &Options) -> ModelResult<rhs::Consts> {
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
            return Err(ModelError::Error(format!("parameter rtol = {} must be < 1", o.rtol)));
        }
        // The declared ranges (set-time checks cannot see direct writes or
        // the experiment tolerance).
        p.check().and_then(|()| o.check()).map_err(|e| ModelError::Error(format!("parameter {e}")))?;
        let c = rhs::Consts::new(p, o);
        for (name, v) in [("F_max (eq 5)", c.f_max), ("f_y (eq 10)", c.f_y)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::Error(format!("derived {name} = {v} is not a finite positive number")));
            }
        }
        Ok(c)
    }

    /// Check parameters and options; the error names the offending one.
    pub fn validate(p: &Params, o: &Options) -> ModelResult<()> {
        Self::validated_consts(p, o).map(|_| ())
    }

    /// A model with the given parameters and options, initialized at time 0.
    pub fn with(params: Params, options: Options) -> ModelResult<Self> {
        let mut m = Self::new_at(params);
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

    /// One Real by value reference (the Rust form of fmi2GetReal).
    pub fn real(&mut self, vr: u32) -> ModelResult<f64> {
        let mut v = [0.0];
        Model::get_real(self, &[vr], &mut v)?;
        Ok(v[0])
    }

    /// Set a declared variable by value reference without the
    /// declaration's checks (validation happens at the next step or read).
    pub fn set_unchecked(&mut self, base: BaseType, vr: u32, x: Value) -> Result<bool, String> {
        let (mut pose, mut signals, mut inputs) = (Pose::default(), Signals::default(), self.inputs());
        let found = VarsMut {
            inputs: &mut inputs,
            pose: &mut pose,
            signals: &mut signals,
            params: &mut self.params,
            options: &mut self.options,
        }
        .set(base, vr, x)?;
        self.omega = [inputs.omega_l, inputs.omega_r];
        Ok(found)
    }

    /// Make sure `self.derived` holds the validated constants of the current
    /// parameters and options (invalid ones are validated again at each call,
    /// on the error path only).
    fn ensure_derived(&mut self) -> ModelResult<()> {
        if let Some(d) = &self.derived {
            if d.params.bits_eq(&self.params) && d.options.bits_eq(&self.options) {
                return Ok(());
            }
        }
        self.derived = None;
        let consts = Self::validated_consts(&self.params, &self.options)?;
        self.generation += 1;
        self.derived = Some(Derived { params: self.params, options: self.options, generation: self.generation, consts });
        Ok(())
    }

    /// Make sure the signal cache holds the signals at the current inputs and
    /// state (NaN, with the reason, when the parameters are not valid).
    fn refresh_signals(&mut self) -> ModelResult<()> {
        if let Err(e) = self.ensure_derived() {
            self.signal_cache = None;
            return Err(e);
        }
        let d = self.derived.as_ref().expect("ensured");
        let state = self.current_state();
        if let Some(sc) = &self.signal_cache {
            if sc.generation == d.generation && sc.inputs.bits_eq(&self.inputs()) && same_bits(&sc.state, &state) {
                return Ok(());
            }
        }
        let (_, v) = rhs::eval(&d.consts, &state, self.omega);
        self.signal_cache = Some(SignalCache { generation: d.generation, inputs: self.inputs(), state, signals: v.signals });
        Ok(())
    }

    fn get_other(&self, base: BaseType, vr: u32) -> ModelResult<Value> {
        let (pose, signals) = (Pose::default(), Signals::default());
        let inputs = self.inputs();
        let v = Vars { inputs: &inputs, pose: &pose, signals: &signals, params: &self.params, options: &self.options };
        v.get(base, vr).ok_or_else(|| unknown_value_reference(base, vr))
    }
}

impl Model for TrackedVehicle {
    const INFO: &'static ModelInfo = &md::tracked_vehicle::INFO;
    const GUID: &'static str = crate::GUID;

    #[inline]
    fn lookup(base: BaseType, vr: u32) -> Option<&'static Variable> {
        md::lookup(base, vr)
    }

    fn new() -> Self {
        Self::new_at(Params::default())
    }

    fn setup_experiment(&mut self, start_time: f64, _stop_time: Option<f64>, tolerance: Option<f64>) {
        self.time = start_time;
        if let Some(tol) = tolerance {
            self.options.rtol = tol;
        }
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.ensure_derived()?;
        self.state = Self::initial_state(&self.params);
        self.solver_memory = SolverMemory::default();
        self.initialized = true;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.initialized
    }

    fn check_restored(&self) -> ModelResult<()> {
        self.check_saved().map_err(ModelError::Error)
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> ModelResult<()> {
        let signals_ok = self.refresh_signals();
        let signals = self.signal_cache.map_or(NAN_SIGNALS, |c| c.signals);
        let pose = pose_of(&self.current_state());
        let inputs = self.inputs();
        let v = Vars { inputs: &inputs, pose: &pose, signals: &signals, params: &self.params, options: &self.options };
        for (o, &r) in out.iter_mut().zip(vrs) {
            *o = v.get_real(r).ok_or_else(|| unknown_value_reference(BaseType::Real, r))?;
        }
        if let Err(e) = signals_ok {
            if let Some(k) = out.iter().position(|x| x.is_nan()) {
                let name = md::lookup(BaseType::Real, vrs[k]).map_or("?", |v| v.name);
                return Err(ModelError::Error(format!("output {name} cannot be computed: {}", e.message())));
            }
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        self.get_other(BaseType::Integer, vr)?
            .as_integer()
            .ok_or_else(|| unknown_value_reference(BaseType::Integer, vr))
    }

    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        self.get_other(BaseType::Boolean, vr)?
            .as_boolean()
            .ok_or_else(|| unknown_value_reference(BaseType::Boolean, vr))
    }

    fn store(&mut self, var: &'static Variable, value: Value) -> ModelResult<()> {
        match self.set_unchecked(var.kind.base_type(), var.value_reference, value) {
            Ok(true) => Ok(()),
            Ok(false) => Err(unknown_value_reference(var.kind.base_type(), var.value_reference)),
            Err(e) => Err(ModelError::Error(e)),
        }
    }
}

impl CoSimulation for TrackedVehicle {
    /// Errors (fmi2Error): not initialized, a step that is not finite and
    /// positive, non-finite inputs, invalid parameters. A failure of the solver
    /// (step-size underflow, too many internal steps, a non-finite state) is
    /// a discard: the state is unchanged and a smaller step may succeed.
    fn do_step(&mut self, step: f64) -> ModelResult<()> {
        if !self.initialized {
            return Err(ModelError::Error("do_step before exit_initialization".into()));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(ModelError::Error(format!("communication step size {step} must be a finite number > 0")));
        }
        finite("input omega_L", self.omega[0])?;
        finite("input omega_R", self.omega[1])?;
        self.ensure_derived()?;
        let c = match &self.derived {
            Some(d) => &d.consts,
            None => unreachable!("ensure_derived succeeded"),
        };
        let omega = self.omega;
        let mut y = self.state;
        let mut mem = self.solver_memory;
        let result = match self.options.solver {
            SolverKind::FixedBs3 => solver::fixed_bs3(c, &mut y, omega, step, self.options.h),
            SolverKind::Default if step < TINY_STEP => solver::fixed_bs3(c, &mut y, omega, step, step),
            SolverKind::Default => {
                let tol = solver::Tolerances::of(&self.options);
                solver::rosenbrock23(c, &mut y, omega, step, &tol, &mut mem)
            }
        };
        let stats = result.map_err(|e| ModelError::Discard(format!("at t = {}: {e}", self.time)))?;
        if !y.iter().all(|v| v.is_finite()) {
            return Err(ModelError::Discard(format!("at t = {}: the solver produced a non-finite state", self.time)));
        }
        self.state = y;
        self.solver_memory = mem;
        self.last_stats = stats;
        self.time += step;
        Ok(())
    }
}
