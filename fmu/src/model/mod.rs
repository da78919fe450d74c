//! The tracked-vehicle model (docs/model.md): parameters, right-hand side,
//! solvers, and the model's side of the FMI traits. No FFI, no `unsafe`.
//!
//! - [`params`]: parameters, options, inputs and outputs, generated from the
//!   declaration in the crate `model_description` (Table 1 start values);
//! - [`rhs`]: the right-hand side, eqs (1)–(16) as docs/model.md reads them;
//! - [`solver`]: the paper's fixed-step ode3 and the default adaptive
//!   L-stable Rosenbrock 2(3) (see its module doc for the choice and accuracy);
//! - [`deriv`], [`hybrid`]: exact derivatives; the discrete modes and event
//!   indicators of Model Exchange;
//! - here: [`TrackedVehicle`], its [`Model`]/[`CoSimulation`]/
//!   [`ModelExchange`] impls, validation, the caches of the fast path, the
//!   FMU-state form.
//!
//! # Model Exchange
//!
//! The continuous states are `[X, Y, psi, vx, vy, yaw_rate]`, their
//! derivatives the variables `der(X)` … `der(yaw_rate)`. The discrete state
//! is [`hybrid::Modes`] (the stiction cases of u, v, r): chosen at
//! fmi2ExitInitializationMode and by fmi2NewDiscreteStates, frozen in
//! between, so that the right-hand side, the outputs and their directional
//! derivatives are smooth between events; the six event indicators
//! ([`hybrid::event_indicators`]) change sign where the frozen modes stop
//! being the ones the stiction rule would choose. No time events. At an
//! event after a step that jumped across a sticking set (an integrator that
//! does not locate events), the velocity is set to 0 where the element can
//! stick ([`hybrid::event_update`]: comes to rest under explicit solvers).
//! `mode_selection = 1` chooses the modes at every evaluation instead (for
//! tools that evaluate the right-hand side pointwise and never enter event
//! mode, e.g. CasADi). Traction law 1 (as printed) is refused in Model
//! Exchange: it jumps at zero slip, a sliding mode no finite set of events
//! resolves.
//!
//! # Fast path
//!
//! Parameters are validated and the derived constants ([`rhs::Consts`])
//! computed once per parameter set, not per step: the result is cached with
//! the parameters and options it was computed from, and reused while they are
//! bitwise the same (a key compare of a few nanoseconds, which also catches
//! writes to the public fields). The output signals are computed once per
//! (inputs, state, constants) the same way, when first read: a step and a
//! read of all the outputs cost one right-hand-side evaluation for them,
//! not 7. Nothing allocates on the success paths of get, set and do_step.

pub mod consts;
pub mod deriv;
pub mod drivetrain;
pub mod hybrid;
pub mod lateral;
pub mod params;
pub mod rhs;
pub mod scalar;
pub mod solver;

pub use params::{
    Contact, Derivatives, DerivativesOf, Inputs, InputsOf, LateralLaw, ModeSelection, Options, Params, Pose, PoseOf, Signals,
    SignalsOf, SolverKind, TractionLaw,
};
pub use solver::{SolverMemory, Stats};

use fmi2::model::unknown_value_reference;
use fmi2::{CoSimulation, EventUpdate, Model, ModelError, ModelExchange, ModelResult};
use hybrid::{Modes, N_EVENT_INDICATORS};
use model_description::{self as md, BaseType, ModelInfo, Value, Variable, Vars, VarsMut};
use serde::{Deserialize, Serialize};

/// Continuous state `[X, Y, psi, u, v, r]`: the declared `pose` group in
/// declaration order ([`Pose::from_array`], [`STATE_VRS`]).
pub type State = [f64; Pose::LEN];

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

/// Output signals and state derivatives at (inputs, state, constants, and
/// in Model Exchange the frozen modes) (cache).
#[derive(Debug, Clone, Copy)]
struct SignalCache {
    generation: u64,
    inputs: Inputs,
    state: State,
    modes: Option<Modes>,
    signals: Signals,
    xdot: State,
    /// Event indicators (Model Exchange; NaN in Co-Simulation).
    z: [f64; N_EVENT_INDICATORS],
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
    /// Model Exchange: the discrete state (the stiction modes, frozen
    /// between events); `None` in Co-Simulation and before initialization.
    pub modes: Option<Modes>,
    /// Counters of the last do_step (diagnostics; not part of the FMU state).
    pub last_stats: Stats,
    /// Model Exchange: the current state is one the importer's integrator
    /// stepped to (fmi2CompletedIntegratorStep since the last
    /// fmi2SetContinuousStates and the last event update), not one it set:
    /// only such a point may get the rest projection
    /// ([`hybrid::event_update`]). Not part of the FMU state.
    pub stepped: bool,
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
            && self.modes == o.modes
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
    modes: Option<Modes>,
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
            modes: m.modes,
        }
    }
}

impl From<Saved> for TrackedVehicle {
    /// Unchecked: `Model::check_restored` checks a restored model.
    fn from(s: Saved) -> Self {
        let mut m = TrackedVehicle::new_at(s.params);
        m.options = s.options;
        m.omega = s.inputs.to_array();
        m.state = s.state;
        m.time = s.time;
        m.initialized = s.initialized;
        m.solver_memory = SolverMemory { h_last: s.h_last };
        m.modes = s.modes;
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
        if let Some(m) = &self.modes {
            if !self.initialized {
                return Err("discrete modes in a model that is not initialized".into());
            }
            m.check(self.options.lateral_law)?;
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

fn same_bits(a: &State, b: &State) -> bool {
    a.iter().zip(b).fold(0u64, |acc, (x, y)| acc | (x.to_bits() ^ y.to_bits())) == 0
}

impl TrackedVehicle {
    /// Start values, with the given parameters.
    fn new_at(params: Params) -> Self {
        TrackedVehicle {
            params,
            options: Options::default(),
            omega: Inputs::default().to_array(),
            state: Self::initial_state(&params),
            time: 0.0,
            initialized: false,
            solver_memory: SolverMemory::default(),
            modes: None,
            last_stats: Stats::default(),
            stepped: false,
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
        Inputs::from_array(self.omega)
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
                "parameter phi = {} must be in [0, pi/2) so that tan(phi) (eq (5)) is finite",
                p.phi
            )));
        }
        for (name, v) in [("V0", p.v0), ("X0", p.x0), ("Y0", p.y0), ("psi0", p.psi0)] {
            finite(name, v)?;
        }
        positive("k_y", p.k_y)?;
        // Eqs (24)-(27).
        positive("gear_ratio", p.gear_ratio)?;
        if !(p.eta_gear > 0.0 && p.eta_gear <= 1.0) {
            return Err(ModelError::Error(format!("parameter eta_gear = {} must be in (0, 1] (eq (25))", p.eta_gear)));
        }
        positive("k_t", p.k_t)?;
        for (name, v) in [("R_a", p.r_a), ("I_0", p.i_0), ("tau_c", p.tau_c), ("b_v", p.b_v)] {
            non_negative(name, v)?;
        }
        // Eqs (28)-(31).
        positive("a_w", p.a_w)?;
        if o.contact == Contact::Wheels && o.lateral_law == LateralLaw::Coulomb {
            return Err(ModelError::Error(
                "contact = 1 (wheels) needs lateral_law = 1 (the shear-displacement law on each wheel's \
                 patch, eqs (28)-(31)): the paper's Coulomb law 0 with stiction on v and r (eqs (10)-(13), (16)) \
                 is defined for the continuous track only; set lateral_law = 1, or contact = 0"
                    .into(),
            ));
        }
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
        for (name, v) in [("F_max (eq (5))", c.f_max), ("f_y (eq (10))", c.f_y)] {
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
        if base == BaseType::Real {
            // The continuous states (fmi2SetReal in Model Exchange).
            if let Some(k) = STATE_VRS.iter().position(|&s| s == vr) {
                let Value::Real(v) = x else { return Ok(false) };
                self.state[k] = v;
                self.stepped = false;
                return Ok(true);
            }
        }
        let (mut pose, mut signals, mut derivatives, mut inputs) =
            (Pose::default(), Signals::default(), Derivatives::default(), self.inputs());
        let found = VarsMut {
            inputs: &mut inputs,
            pose: &mut pose,
            derivatives: &mut derivatives,
            signals: &mut signals,
            params: &mut self.params,
            options: &mut self.options,
        }
        .set(base, vr, x)?;
        self.omega = inputs.to_array();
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

    /// The modes the right-hand side is evaluated with: `None` = chosen at
    /// the point (Co-Simulation; Model Exchange with `mode_selection = 1`,
    /// and before initialization), `Some` = the frozen ones.
    fn frozen_modes(&self) -> Option<Modes> {
        match self.options.mode_selection {
            ModeSelection::Events => self.modes,
            ModeSelection::Pointwise => None,
        }
    }

    /// Make sure the signal cache holds the signals, state derivatives (and
    /// in Model Exchange the event indicators) at the current inputs and
    /// state (NaN, with the reason, when the parameters are not valid).
    fn refresh_signals(&mut self) -> ModelResult<()> {
        if let Err(e) = self.ensure_derived() {
            self.signal_cache = None;
            return Err(e);
        }
        let d = self.derived.as_ref().expect("ensured");
        let state = self.current_state();
        let modes = self.frozen_modes();
        if let Some(sc) = &self.signal_cache {
            if sc.generation == d.generation
                && sc.inputs.bits_eq(&self.inputs())
                && same_bits(&sc.state, &state)
                && sc.modes == modes
            {
                return Ok(());
            }
        }
        let (xdot, signals, z) = if self.modes.is_some() {
            // Model Exchange: one generic pass gives the indicators too.
            let (xdot, signals, z, _) = hybrid::eval_all(&d.consts, &state, self.omega, modes.as_ref());
            (xdot, signals, z)
        } else {
            let (xdot, v) = rhs::eval(&d.consts, &state, self.omega);
            (xdot, v.signals, [f64::NAN; N_EVENT_INDICATORS])
        };
        self.signal_cache = Some(SignalCache { generation: d.generation, inputs: self.inputs(), state, modes, signals, xdot, z });
        Ok(())
    }

    fn get_other(&self, base: BaseType, vr: u32) -> ModelResult<Value> {
        let (pose, signals, derivatives) = (Pose::default(), Signals::default(), Derivatives::default());
        let inputs = self.inputs();
        let v = Vars {
            inputs: &inputs,
            pose: &pose,
            derivatives: &derivatives,
            signals: &signals,
            params: &self.params,
            options: &self.options,
        };
        v.get(base, vr).ok_or_else(|| unknown_value_reference(base, vr))
    }

    /// Validated constants, finite inputs (Model Exchange entry points).
    fn consts_checked(&mut self) -> ModelResult<rhs::Consts> {
        finite("input omega_L", self.omega[0])?;
        finite("input omega_R", self.omega[1])?;
        self.ensure_derived()?;
        Ok(self.derived.as_ref().expect("ensured").consts)
    }
}

/// Value references of the continuous states, in state order (the `pose` group).
pub const STATE_VRS: [u32; deriv::N_STATES] = Pose::VRS;
/// Value references of the state derivatives, in state order (the `derivatives` group).
pub const DERIVATIVE_VRS: [u32; deriv::N_STATES] = Derivatives::VRS;
/// Value references of the inputs.
pub const INPUT_VRS: [u32; deriv::N_INPUTS] = Inputs::VRS;
/// Value references of the outputs, in the order of [`deriv::OUTPUT_NAMES`]:
/// the states, then the signals.
pub const OUTPUT_VRS: [u32; deriv::N_OUTPUTS] = deriv::concat_vrs(Pose::VRS, Signals::VRS);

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
        let signals = self.signal_cache.map_or(Signals::splat(f64::NAN), |c| c.signals);
        let derivatives = Derivatives::from_array(self.signal_cache.map_or([f64::NAN; deriv::N_STATES], |c| c.xdot));
        let pose = Pose::from_array(self.current_state());
        let inputs = self.inputs();
        let v = Vars {
            inputs: &inputs,
            pose: &pose,
            derivatives: &derivatives,
            signals: &signals,
            params: &self.params,
            options: &self.options,
        };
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

    /// Exact (forward-mode dual numbers, [`deriv::directional`]): one pass
    /// for the seed over all knowns; with the frozen modes in Model
    /// Exchange, with the modes chosen at the point in Co-Simulation (the
    /// derivative of exactly what fmi2GetReal/fmi2GetDerivatives return).
    fn directional_derivative(&mut self, unknowns: &[u32], knowns: &[u32], seed: &[f64], out: &mut [f64]) -> ModelResult<()> {
        let c = self.consts_checked()?;
        let (mut dx, mut du) = ([0.0; 6], [0.0; 2]);
        for (&vr, &s) in knowns.iter().zip(seed) {
            if let Some(k) = STATE_VRS.iter().position(|&x| x == vr) {
                dx[k] += s;
            } else if let Some(k) = INPUT_VRS.iter().position(|&x| x == vr) {
                du[k] += s;
            } else {
                return Err(ModelError::Error(format!("value reference {vr} is not a state or an input")));
            }
        }
        let frozen = self.frozen_modes();
        let r = deriv::directional(&c, &self.current_state(), self.omega, &dx, du, frozen.as_ref().map(|m| &m.0));
        for (o, &vr) in out.iter_mut().zip(unknowns) {
            *o = if let Some(k) = DERIVATIVE_VRS.iter().position(|&x| x == vr) {
                r.dxdot[k]
            } else if let Some(k) = OUTPUT_VRS.iter().position(|&x| x == vr) {
                r.dy[k]
            } else {
                return Err(ModelError::Error(format!("value reference {vr} is not an output or a derivative")));
            };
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

impl ModelExchange for TrackedVehicle {
    /// Refuses traction law 1 (as printed); chooses the modes at the initial
    /// point.
    fn start_model_exchange(&mut self) -> ModelResult<()> {
        if self.options.traction_law == TractionLaw::AsPrinted {
            return Err(ModelError::Error(
                "traction_law = 1 (as printed) is not supported in Model Exchange: its tractive force jumps at \
                 zero slip, a sliding mode no finite set of events resolves; use traction_law = 0 \
                 (Janosi-Hanamoto) or the Co-Simulation interface"
                    .into(),
            ));
        }
        let c = self.consts_checked()?;
        self.modes = Some(hybrid::modes_at(&c, &self.state, self.omega));
        Ok(())
    }

    fn set_time(&mut self, time: f64) {
        self.time = time;
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.current_state());
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> ModelResult<()> {
        self.state.copy_from_slice(x);
        self.stepped = false;
        Ok(())
    }

    fn derivatives(&mut self, dx: &mut [f64]) -> ModelResult<()> {
        self.consts_checked()?;
        self.refresh_signals()?;
        dx.copy_from_slice(&self.signal_cache.expect("refreshed").xdot);
        Ok(())
    }

    /// Before initialization (no modes yet) and with `mode_selection = 1`:
    /// the indicators of the modes chosen at the point (all >= 0).
    fn event_indicators(&mut self, z: &mut [f64]) -> ModelResult<()> {
        let c = self.consts_checked()?;
        if self.modes.is_none() {
            let (_, _, zz, _) = hybrid::eval_all(&c, &self.current_state(), self.omega, None);
            z.copy_from_slice(&zz);
            return Ok(());
        }
        self.refresh_signals()?;
        z.copy_from_slice(&self.signal_cache.expect("refreshed").z);
        Ok(())
    }

    /// Nominal magnitudes of `[X, Y, psi, vx, vy, yaw_rate]` (m, m, rad,
    /// m/s, m/s, rad/s) for the importer's error control.
    fn nominals(&self, x: &mut [f64]) {
        x.copy_from_slice(&[1.0, 1.0, 1.0, 0.1, 0.01, 0.1]);
    }

    /// Choose the modes at the current point, after the rest projection of
    /// a step that jumped across a sticking set ([`hybrid::event_update`]:
    /// the velocity set to 0, `valuesOfContinuousStatesChanged`). One pass
    /// suffices: the modes chosen at the new point are final, so no event
    /// iteration. Only a point the integrator stepped to is projected
    /// ([`Self::stepped`]): a point the importer set (fmi2SetContinuousStates,
    /// then event mode: the linearization recipe, CasADi's reference) gets
    /// the modes chosen there and nothing else. With `mode_selection = 1`
    /// the frozen modes were not used: nothing to project either.
    fn new_discrete_states(&mut self) -> ModelResult<EventUpdate> {
        let c = self.consts_checked()?;
        let stepped = std::mem::replace(&mut self.stepped, false);
        let (modes, changed) = match (self.modes, self.options.mode_selection) {
            (Some(before), ModeSelection::Events) if self.initialized && stepped => {
                hybrid::event_update(&c, &mut self.state, self.omega, &before)
            }
            _ => (hybrid::modes_at(&c, &self.current_state(), self.omega), false),
        };
        self.modes = Some(modes);
        Ok(EventUpdate { values_of_continuous_states_changed: changed, ..EventUpdate::default() })
    }

    /// fmi2CompletedIntegratorStep / fmi3CompletedIntegratorStep: the current
    /// state is an integrator's step (the FMU declares the call needed). No
    /// step events.
    fn completed_integrator_step(&mut self) -> ModelResult<bool> {
        self.stepped = true;
        Ok(false)
    }

    fn describe_discrete_state(&self) -> String {
        self.modes.map_or_else(|| "no modes".into(), |m| m.to_string())
    }
}
