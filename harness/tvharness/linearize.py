"""Linearisation from the FMU's Model Exchange interface (``tvharness linearize``).

:class:`MeModel` drives the FMU's Model Exchange side (FMI 2.0, through fmpy's loader
and the FMU's own C functions via ctypes): ``x_dot = f(x, u)`` from
``fmi2GetDerivatives`` and the exact Jacobians from ``fmi2GetDirectionalDerivative``
(one call per seed: the FMU differentiates its own right-hand side, never finite
differences here). The state vector is the FMU's continuous states in the order of
``<ModelStructure><Derivatives>``; the inputs are the FMU's inputs (``omega_L``,
``omega_R``); the outputs are all its Real outputs.

At every point, the inputs and states are set in continuous-time mode and then one
event iteration (``fmi2EnterEventMode``, ``fmi2NewDiscreteStates`` until no new
discrete states are needed, ``fmi2EnterContinuousTimeMode``) makes the FMU choose the
discrete modes (the stiction rules' cases, docs/model.md "Hybrid behaviour") that hold
at that point: the derivatives are those of the branch active there.
``update_modes=False`` keeps the modes chosen at the previous point (frozen), which is
what a central difference around a point must use.

:func:`linearize` gives a :class:`Linearization` (``A, B, C, D`` and ``f``) at an
operating point; :meth:`Linearization.discretize` the zero-order-hold ``A_d, B_d``
over a sample time (the matrix exponential of the augmented matrix
``[[A, B], [0, 0]] * dt``, :func:`expm`, which also takes a stack of matrices).
:func:`steady_state` runs the Co-Simulation side (:class:`tvharness.runner.FmuRunner`)
at constant inputs until the velocities settle and returns the states there.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import FmuError, InputError
from . import runner as _runner

#: names of docs/model.md's state symbols -> the FMU variable of that state (``--at u=0.1``)
STATE_ALIASES = {"u": "vx", "v": "vy", "r": "yaw_rate"}

_V, _D, _I, _S = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_size_t
#: the runner's FMI 2.0 signatures plus the Model Exchange functions
_PROTOTYPES = {
    **{k: v for k, v in _runner.PROTOTYPES.items() if k not in ("fmi2Reset", "fmi2DoStep")},
    "fmi2EnterEventMode": ([_V], _I),
    "fmi2NewDiscreteStates": ([_V, _V], _I),
    "fmi2EnterContinuousTimeMode": ([_V], _I),
    "fmi2SetTime": ([_V, _D], _I),
    "fmi2SetContinuousStates": ([_V, _V, _S], _I),
    "fmi2GetContinuousStates": ([_V, _V, _S], _I),
    "fmi2GetDerivatives": ([_V, _V, _S], _I),
    "fmi2GetDirectionalDerivative": ([_V, _V, _S, _V, _S, _V, _V], _I),
}


class NoModelExchange(InputError):
    """The FMU has no usable Model Exchange interface (or no directional derivatives)."""


def _fmu_file(fmu) -> Path:
    p = Path(fmu)
    if p.is_dir():
        raise InputError(f"--fmu {fmu}: is a folder, not an .fmu file")
    if not p.is_file():
        raise InputError(f"--fmu {fmu}: no such file")
    return p


def describe_me(fmu):
    """``(fmpy model description, states, derivatives, inputs, outputs)`` of a Model Exchange
    FMU with directional derivatives (each a list of fmpy ScalarVariables), or
    :class:`NoModelExchange` / :class:`~tvharness.errors.InputError` saying why not."""
    p = _fmu_file(fmu)
    try:
        from fmpy import read_model_description
        md = read_model_description(str(p))
    except Exception as e:  # noqa: BLE001 - not a zip, bad XML, ...
        raise InputError(f"--fmu {fmu}: not a readable FMU ({type(e).__name__}: {e})") from None
    if md.modelExchange is None:
        raise NoModelExchange(f"--fmu {fmu}: the FMU has no Model Exchange interface (it declares "
                              f"{'Co-Simulation only' if md.coSimulation else 'no interface'}); "
                              "linearisation needs <ModelExchange> with providesDirectionalDerivative")
    if not md.modelExchange.providesDirectionalDerivative:
        raise NoModelExchange(f"--fmu {fmu}: its Model Exchange interface does not provide directional "
                              "derivatives (providesDirectionalDerivative is false)")
    derivs = [d.variable for d in md.derivatives]
    states = [d.derivative for d in derivs]
    if not derivs or any(s is None for s in states):
        raise NoModelExchange(f"--fmu {fmu}: declares no continuous states (<Derivatives> is empty "
                              "or a derivative names no state)")
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return md, states, derivs, inputs, outputs


class MeModel:
    """One Model Exchange instance of an FMU: the right-hand side and its exact Jacobians.

    ``params``: parameter values set before initialization (checked against the FMU's
    declared types and ranges), e.g. ``{"lateral_law": 1}``. Use as a context manager or
    call :meth:`close`. Not thread-safe (one instance, one thread).
    """

    def __init__(self, fmu, params=None, instance_name: str = "tvharness-me"):
        import tempfile
        self.fmu_path = _fmu_file(fmu)
        self.md, st, de, inp, outp = describe_me(fmu)
        self.state_names = [v.name for v in st]
        self.input_names = [v.name for v in inp]
        self.output_names = [v.name for v in outp]
        self.nx, self.nu, self.ny = len(st), len(inp), len(outp)
        self._vars = _runner.tv.variables(self.fmu_path)
        self.params = self._check_params(params or {})
        self._name = instance_name
        self._unzip = tempfile.mkdtemp(prefix="tvharness-me-")
        self._model = None
        self.component = None
        self._sink_id = next(_runner._SINK_IDS)
        from collections import deque
        self.log = deque(maxlen=50)
        _runner._SINKS[self._sink_id] = self.log
        u32 = ctypes.c_uint
        self._vr_x = (u32 * self.nx)(*(v.valueReference for v in st))
        self._vr_dx = (u32 * self.nx)(*(v.valueReference for v in de))
        self._vr_u = (u32 * self.nu)(*(v.valueReference for v in inp))
        self._vr_y = (u32 * self.ny)(*(v.valueReference for v in outp))
        self._vr_dxy = (u32 * (self.nx + self.ny))(*(list(self._vr_dx) + list(self._vr_y)))
        self._vr_known = (u32 * (self.nx + self.nu))(*(list(self._vr_x) + list(self._vr_u)))
        self._bx = (ctypes.c_double * self.nx)()
        self._bu = (ctypes.c_double * self.nu)()
        self._bdx = (ctypes.c_double * self.nx)()
        self._by = (ctypes.c_double * self.ny)()
        self._seed = np.zeros(self.nx + self.nu)
        self._seed_p = self._seed.ctypes.data
        self._out = np.zeros(self.nx + self.ny)
        self._out_p = self._out.ctypes.data
        from fmpy.fmi2 import fmi2EventInfo
        self._ei = fmi2EventInfo()
        self._ei_p = ctypes.addressof(self._ei)
        try:
            from fmpy import extract
            extract(str(self.fmu_path), unzipdir=self._unzip)
            self._load()
            self._instantiate()
        except BaseException:
            self.close()
            raise

    # -- lifecycle -------------------------------------------------------------
    def _check_params(self, params: dict) -> dict:
        out = {}
        for k, val in params.items():
            v = self._vars.get(k)
            if v is None or v.causality != "parameter":
                known = ", ".join(n for n, x in self._vars.items() if x.causality == "parameter")
                raise InputError(f"the FMU has no parameter '{k}' (its parameters: {known})")
            try:
                out[k] = v.coerce(val)
            except ValueError as e:
                raise InputError(str(e)) from None
        return out

    def _load(self):
        from fmpy.fmi2 import FMU2Model
        try:
            self._model = FMU2Model(guid=self.md.guid, unzipDirectory=self._unzip,
                                    modelIdentifier=self.md.modelExchange.modelIdentifier,
                                    instanceName=self._name)
        except Exception as e:  # noqa: BLE001 - no binary for this platform, missing symbols
            raise NoModelExchange(f"--fmu {self.fmu_path}: cannot load its Model Exchange binary ({e})") from None
        self._fn = {}
        for name, (args, res) in _PROTOTYPES.items():
            try:
                f = self._model.dll[name]
            except AttributeError:
                raise NoModelExchange(f"--fmu {self.fmu_path}: its binary does not export {name}") from None
            f.argtypes, f.restype = args, res
            self._fn[name] = f
        cats = [c.name for c in (self.md.logCategories or []) if c.name.startswith("logStatus")]
        self._log_cats = (ctypes.c_char_p * len(cats))(*(c.encode() for c in cats)) if cats else None
        self._callbacks = _runner._callbacks(self._sink_id)

    def _texts(self):
        return [f"[{cat}] {text}" if cat else text for _, cat, text in self.log]

    def _check(self, function: str, status: int, where: str = ""):
        if status > _runner.WARNING:
            raise FmuError(function, status, self._texts(), where)

    def _instantiate(self):
        f = self._fn
        uri = Path(self._unzip, "resources").absolute().as_uri().encode()
        c = f["fmi2Instantiate"](self._name.encode(), 0, self.md.guid.encode(), uri,
                                 ctypes.addressof(self._callbacks), 0, 0)
        if not c:
            raise FmuError("fmi2Instantiate", None, self._texts(), "(Model Exchange)")
        self.component = c
        if self._log_cats is not None:
            f["fmi2SetDebugLogging"](c, 1, len(self._log_cats), self._log_cats)
        self._check("fmi2SetupExperiment", f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0))
        try:
            self._set_params(self.params)
            self._check("fmi2EnterInitializationMode", f["fmi2EnterInitializationMode"](c))
            self._check("fmi2ExitInitializationMode", f["fmi2ExitInitializationMode"](c))
            self._event_iteration()
        except FmuError as e:  # the FMU refuses these parameters in Model Exchange
            raise InputError(f"the FMU refused to initialise in Model Exchange with "
                             f"{self.params or 'its start values'}: {e}") from None
        self._in_ct = True

    def _set_params(self, params):
        fn = {"Real": ("fmi2SetReal", ctypes.c_double), "Integer": ("fmi2SetInteger", ctypes.c_int),
              "Enumeration": ("fmi2SetInteger", ctypes.c_int), "Boolean": ("fmi2SetBoolean", ctypes.c_int)}
        for k, val in params.items():
            v = self._vars[k]
            name, ct = fn[v.type]
            vr = (ctypes.c_uint * 1)(v.value_reference)
            arr = (ct * 1)(int(val) if ct is ctypes.c_int else val)
            self._check(name, self._fn[name](self.component, vr, 1, arr), f"(parameter {k})")

    def _event_iteration(self):
        f, c, ei = self._fn, self.component, self._ei
        for _ in range(20):
            ei.newDiscreteStatesNeeded = 0
            self._check("fmi2NewDiscreteStates", f["fmi2NewDiscreteStates"](c, self._ei_p))
            if not ei.newDiscreteStatesNeeded:
                break
        else:
            raise FmuError("fmi2NewDiscreteStates", None, self._texts(), "(no end of the event iteration in 20 calls)")
        self._check("fmi2EnterContinuousTimeMode", f["fmi2EnterContinuousTimeMode"](c))

    def close(self):
        if self._model is not None:
            if self.component:
                try:
                    self._fn["fmi2Terminate"](self.component)
                    self._fn["fmi2FreeInstance"](self.component)
                except Exception:  # noqa: BLE001
                    pass
                self.component = None
            try:
                self._model.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            self._model = None
        _runner._SINKS.pop(self._sink_id, None)
        import shutil
        shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- evaluation ------------------------------------------------------------
    def set_point(self, x, u, update_modes: bool = True) -> None:
        """Set the states ``x`` and inputs ``u``; with ``update_modes``, an event iteration
        lets the FMU choose the discrete modes valid at this point (see the module doc)."""
        f, c = self._fn, self.component
        bx, bu = self._bx, self._bu
        for i in range(self.nx):
            bx[i] = x[i]
        for i in range(self.nu):
            bu[i] = u[i]
        self._check("fmi2SetReal", f["fmi2SetReal"](c, self._vr_u, self.nu, bu), "(inputs)")
        self._check("fmi2SetContinuousStates", f["fmi2SetContinuousStates"](c, bx, self.nx))
        if update_modes:
            self._check("fmi2EnterEventMode", f["fmi2EnterEventMode"](c))
            self._event_iteration()
            if self._ei.valuesOfContinuousStatesChanged:
                self._check("fmi2GetContinuousStates", f["fmi2GetContinuousStates"](c, bx, self.nx))

    def states(self) -> np.ndarray:
        """The FMU's current continuous states."""
        self._check("fmi2GetContinuousStates", self._fn["fmi2GetContinuousStates"](self.component, self._bx, self.nx))
        return np.array(self._bx[:])

    def derivatives(self, x, u, update_modes: bool = True) -> np.ndarray:
        """``f(x, u)``: the state derivatives (``fmi2GetDerivatives``)."""
        self.set_point(x, u, update_modes)
        self._check("fmi2GetDerivatives", self._fn["fmi2GetDerivatives"](self.component, self._bdx, self.nx))
        return np.array(self._bdx[:])

    def outputs(self, x, u, update_modes: bool = True) -> np.ndarray:
        """The Real outputs at ``(x, u)``."""
        self.set_point(x, u, update_modes)
        self._check("fmi2GetReal", self._fn["fmi2GetReal"](self.component, self._vr_y, self.ny, self._by))
        return np.array(self._by[:])

    def jacobians(self, x, u, outputs: bool = True, update_modes: bool = True):
        """``(f, A, B, C, D)`` at ``(x, u)`` (``C, D`` are None without ``outputs``): one
        ``fmi2GetDirectionalDerivative`` per state and per input."""
        nx, nu = self.nx, self.nu
        fdx = self.derivatives(x, u, update_modes)
        ny = self.ny if outputs else 0
        unk = self._vr_dxy if outputs else self._vr_dx
        n_known = nx + nu
        J = np.empty((nx + ny, n_known))
        dd = self._fn["fmi2GetDirectionalDerivative"]
        c, seed, kn = self.component, self._seed, self._vr_known
        for j in range(n_known):
            seed[:] = 0.0
            seed[j] = 1.0
            st = dd(c, unk, nx + ny, kn, n_known, self._seed_p, self._out_p)
            if st:
                self._check("fmi2GetDirectionalDerivative", st)
            J[:, j] = self._out[:nx + ny]
        A, B = J[:nx, :nx], J[:nx, nx:]
        if outputs:
            return fdx, A, B, J[nx:, :nx], J[nx:, nx:]
        return fdx, A, B, None, None

    def jacobians_along(self, X, U):
        """``(F, A, B)`` at each point of a trajectory: ``X`` (n, nx), ``U`` (n, nu) ->
        ``F`` (n, nx), ``A`` (n, nx, nx), ``B`` (n, nx, nu) (the MPC's hot path)."""
        n = len(X)
        F = np.empty((n, self.nx))
        A = np.empty((n, self.nx, self.nx))
        B = np.empty((n, self.nx, self.nu))
        for k in range(n):
            F[k], A[k], B[k], _, _ = self.jacobians(X[k], U[k], outputs=False)
        return F, A, B


# ---------------------------------------------------------------------------
# Matrix exponential (stacked) and zero-order hold
# ---------------------------------------------------------------------------

# Pade [13/13] coefficients and the 1-norm bound below which it is used unscaled
# (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm(M) -> np.ndarray:
    """The matrix exponential of a square matrix or of a stack ``(..., n, n)`` of them.

    Scaling and squaring with the [13/13] Pade approximant (one number of squarings for
    the whole stack: the largest one needs), vectorised over the stack. scipy's
    ``expm`` is ~0.5 ms per 9x9 matrix of norm ~300 (the traction's stiff mode over
    0.1 s); this is ~20x faster on a stack of 20 (measured in docs/track.md); checked
    against scipy in ``harness/tests/test_linearize.py``.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[-1]
    norm = np.abs(M).sum(axis=-2).max() if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    A = M / (2.0 ** s)
    b = _PADE13
    I = np.broadcast_to(np.eye(n), A.shape)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * I)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * I
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


def zoh(A, B, dt: float, f=None):
    """Zero-order-hold discretisation over ``dt``: ``(A_d, B_d)`` or, with the drift ``f``
    (the state derivative at the linearisation point), ``(A_d, B_d, g_d)`` where
    ``x(dt) - x0 = (A_d - I) dx0 + B_d du + g_d`` for ``dx_dot = f + A dx + B du``.
    ``A`` may be a stack ``(n, nx, nx)`` (``B``, ``f`` stacked alike)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample time must be a finite number > 0, got {dt!r}")
    nx, nu = A.shape[-1], B.shape[-1]
    na = nu + (0 if f is None else 1)
    M = np.zeros(A.shape[:-2] + (nx + na, nx + na))
    M[..., :nx, :nx] = A
    M[..., :nx, nx:nx + nu] = B
    if f is not None:
        M[..., :nx, nx + nu] = np.asarray(f, float)
    E = expm(M * dt)
    Ad, Bd = E[..., :nx, :nx], E[..., :nx, nx:nx + nu]
    if f is None:
        return Ad, Bd
    return Ad, Bd, E[..., :nx, nx + nu]


# ---------------------------------------------------------------------------
# Operating points
# ---------------------------------------------------------------------------

@dataclass
class Linearization:
    """The continuous linear model at ``(x, u)``: ``dx_dot = A dx + B du``,
    ``dy = C dx + D du`` (``f`` = x_dot and ``y`` the outputs at the point)."""

    state_names: list
    input_names: list
    output_names: list
    x: np.ndarray
    u: np.ndarray
    f: np.ndarray
    y: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    how: str = ""
    params: dict = field(default_factory=dict)

    def discretize(self, dt: float):
        """``(A_d, B_d)``: zero-order hold over ``dt`` (:func:`zoh`)."""
        return zoh(self.A, self.B, dt)

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def linearize(model: MeModel, x, u, how: str = "") -> Linearization:
    """The :class:`Linearization` of ``model`` at states ``x`` and inputs ``u``."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    f, A, B, C, D = model.jacobians(x, u, outputs=True)
    y = model.outputs(model.states(), u, update_modes=False)
    return Linearization(model.state_names, model.input_names, model.output_names, model.states(), u,
                         f, y, A, B, C, D, how, dict(model.params))


def state_output(name: str) -> str:
    """The Co-Simulation output that carries state ``name`` (the same variable, or the
    docs/model.md symbol's variable: u -> vx, v -> vy, r -> yaw_rate)."""
    return STATE_ALIASES.get(name, name)


def steady_state(fmu, omega_L: float, omega_R: float, params=None, settle: float = 30.0,
                 state_names=("X", "Y", "psi", "vx", "vy", "yaw_rate")) -> dict:
    """The states after ``settle`` seconds at constant inputs from the FMU's initial state
    (the Co-Simulation side, :class:`tvharness.runner.FmuRunner`): ``{state: value}``."""
    outs = [state_output(s) for s in state_names]
    with _runner.FmuRunner(fmu) as r:
        missing = [o for o in outs if o not in r.outputs]
        if missing:
            raise InputError(f"--fmu {fmu}: the Co-Simulation side has no output {', '.join(missing)} "
                             "for the states")
        vals = r.final(_runner.Plan.constant(omega_L, omega_R, settle), params=params, outputs=outs)
    return {s: vals[o] for s, o in zip(state_names, outs)}


# ---------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------

def parse_assignments(text: str, what: str) -> dict:
    """``"a=1,b=2"`` -> ``{"a": 1.0, "b": 2.0}``; an InputError names a bad item."""
    out = {}
    if text is None:
        return out
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise InputError(f"{what}: '{item}' is not name=value (e.g. {what} u=0.1,omega_L=4)")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k:
            raise InputError(f"{what}: '{item}' has no name before '='")
        try:
            x = float(v)
        except ValueError:
            raise InputError(f"{what}: {k} = '{v}' is not a number") from None
        if not math.isfinite(x):
            raise InputError(f"{what}: {k} = {v} is not a finite number")
        if k in out:
            raise InputError(f"{what}: {k} is given twice")
        out[k] = x
    return out


def parse_params(text: str) -> dict:
    """``--param lateral_law=1,m=1.8``: numbers; integral values become ints (Integer and
    Enumeration parameters), the FMU's own check then applies."""
    p = parse_assignments(text, "--param")
    return {k: (int(v) if float(v).is_integer() else v) for k, v in p.items()}


def _point(model: MeModel, at: dict, base: dict):
    """States and inputs from ``base`` (defaults) overridden by ``at``; names resolved."""
    names = {n: ("x", i) for i, n in enumerate(model.state_names)}
    names.update({n: ("u", i) for i, n in enumerate(model.input_names)})
    for alias, target in STATE_ALIASES.items():
        if alias not in names and target in names:
            names[alias] = names[target]
    x = np.zeros(model.nx)
    u = np.zeros(model.nu)
    for src in (base, at):
        for k, v in src.items():
            if k not in names:
                known = ", ".join(list(model.state_names) + list(model.input_names))
                al = ", ".join(f"{a} = {t}" for a, t in STATE_ALIASES.items() if t in model.state_names)
                raise InputError(f"--at: '{k}' is not a state or an input of the FMU (states and inputs: "
                                 f"{known}; aliases {al}; parameters go in --param)")
            kind, i = names[k]
            (x if kind == "x" else u)[i] = v
    return x, u


def _fmt(v: float) -> str:
    return f"{v + 0.0:.6g}"


def _matrix_md(M, rows, cols) -> str:
    lines = ["| | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for r, row in zip(rows, M):
        lines.append(f"| {r} | " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines)


def eigen_table(lin: Linearization, dt: float):
    """Rows ``(i, continuous eigenvalue, time constant or period, discrete eigenvalue, |z|)``."""
    Ad, _ = lin.discretize(dt)
    lc = lin.eigenvalues()
    order = np.argsort(lc.real)
    rows = []
    for i in order:
        lam = lc[i]
        z = np.exp(lam * dt)  # the eigenvalues of A_d are exp(lambda dt)
        tau = (f"{-1.0 / lam.real:.4g} s" if lam.real < 0 else ("integrator" if lam.real == 0 else
               f"unstable, doubling {math.log(2) / lam.real:.4g} s"))
        rows.append((lam, tau, z))
    return rows, np.linalg.eigvals(Ad)


def report_text(lin: Linearization, dt: float) -> str:
    Ad, Bd = lin.discretize(dt)
    rows, zd = eigen_table(lin, dt)
    lines = [f"# Linearisation of {lin.how}", "",
             "Operating point: " + ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(lin.state_names, lin.x)) + "; "
             + ", ".join(f"{n} = {_fmt(v)}" for n, v in zip(lin.input_names, lin.u)),
             "Parameters set: " + (", ".join(f"{k} = {v}" for k, v in lin.params.items()) or "none (start values)"),
             "x_dot at the point: " + ", ".join(f"{_fmt(v)}" for v in lin.f)
             + (" (not an equilibrium: the linear model is about a moving point)" if np.abs(lin.f[3:]).max(initial=0) > 1e-6 else ""),
             "", f"## Eigenvalues (continuous; discrete over dt = {dt:g} s, zero-order hold)", "",
             "| # | lambda (1/s) | time constant | z = exp(lambda dt) | abs(z) |", "|---|---|---|---|---|"]
    for i, (lam, tau, z) in enumerate(rows):
        lines.append(f"| {i + 1} | {_c(lam)} | {tau} | {_c(z)} | {abs(z):.6g} |")
    lines.append("")
    lines.append(f"Eigenvalues of A_d computed directly: {', '.join(_c(z) for z in sorted(zd, key=lambda z: abs(z)))}")
    sx, su, sy = lin.state_names, lin.input_names, lin.output_names
    for title, M, r, c in (("A = df/dx", lin.A, sx, sx), ("B = df/du", lin.B, sx, su),
                           ("C = dy/dx", lin.C, sy, sx), ("D = dy/du", lin.D, sy, su),
                           (f"A_d (dt = {dt:g} s)", Ad, sx, sx), (f"B_d (dt = {dt:g} s)", Bd, sx, su)):
        lines += ["", f"## {title}", "", _matrix_md(M, r, c)]
    return "\n".join(lines) + "\n"


def _c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return _fmt(z.real)
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}j"


def plot_eigenvalues(path, lin: Linearization, dt: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lc = lin.eigenvalues()
    Ad, _ = lin.discretize(dt)
    zd = np.linalg.eigvals(Ad)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.4))
    re = lc.real
    # symmetric log scale: the stiff traction mode is ~1000x the slow ones
    a1.scatter(re, lc.imag, marker="x", color="tab:red", zorder=3)
    a1.set_xscale("symlog", linthresh=1e-2)
    a1.axvline(0, color="k", lw=0.8)
    a1.axhline(0, color="k", lw=0.8)
    a1.set_xlabel("Re lambda [1/s] (symlog)")
    a1.set_ylabel("Im lambda [1/s]")
    a1.set_title("continuous: eig(A)")
    a1.grid(True, alpha=0.3)
    th = np.linspace(0, 2 * np.pi, 400)
    a2.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
    a2.scatter(zd.real, zd.imag, marker="o", facecolors="none", edgecolors="tab:blue", zorder=3)
    a2.set_aspect("equal")
    a2.set_xlim(-1.15, 1.15)
    a2.set_ylim(-1.15, 1.15)
    a2.set_xlabel("Re z")
    a2.set_ylabel("Im z")
    a2.set_title(f"discrete (ZOH, dt = {dt:g} s): eig(A_d)")
    a2.grid(True, alpha=0.3)
    fig.suptitle(lin.how, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def to_json(lin: Linearization, dt: float) -> dict:
    Ad, Bd = lin.discretize(dt)
    ev = lin.eigenvalues()
    zd = np.linalg.eigvals(Ad)
    cpl = lambda a: [[float(z.real), float(z.imag)] for z in a]  # noqa: E731
    return {"format": "tvharness-linearization/1", "how": lin.how, "params": lin.params,
            "states": lin.state_names, "inputs": lin.input_names, "outputs": lin.output_names,
            "x": lin.x.tolist(), "u": lin.u.tolist(), "x_dot": lin.f.tolist(), "y": lin.y.tolist(),
            "A": lin.A.tolist(), "B": lin.B.tolist(), "C": lin.C.tolist(), "D": lin.D.tolist(),
            "dt": dt, "A_d": Ad.tolist(), "B_d": Bd.tolist(),
            "eigenvalues": cpl(ev), "eigenvalues_discrete": cpl(zd)}


def add_parser(sub):
    p = sub.add_parser(
        "linearize", help="A, B, C, D at an operating point and the ZOH A_d, B_d (Model Exchange derivatives)",
        description="Linearise the FMU (its Model Exchange interface, exact directional derivatives) at an "
                    "operating point: --at gives states and inputs (unnamed ones are 0), or --steady gives "
                    "inputs held until the velocities settle (the Co-Simulation side, --settle s); --at then "
                    "overrides single values. Writes linearization.md (table), linearization.json and "
                    "eigenvalues.png to --out.")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu (with Model Exchange)")
    p.add_argument("--at", default=None, help="states and inputs, e.g. u=0.1,r=0.2,omega_L=4,omega_R=3 "
                   "(state names of the FMU or docs/model.md's u, v, r)")
    p.add_argument("--steady", default=None, help="omega_L=4,omega_R=3: the steady state at these inputs "
                   "(pose X = Y = psi = 0 unless --at says otherwise)")
    p.add_argument("--settle", type=float, default=30.0, help="seconds to settle for --steady (default 30)")
    p.add_argument("--dt", type=float, default=0.1, help="sample time of A_d, B_d in s (default 0.1)")
    p.add_argument("--param", default="lateral_law=1", help="parameters, name=value,... "
                   "(default lateral_law=1, the law without a yaw dead zone; '' for the FMU's start values)")
    p.add_argument("--out", required=True, help="output folder (replaced only if a previous linearize output)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .report import write_folder

    if not (math.isfinite(args.dt) and args.dt > 0):
        raise InputError(f"--dt {args.dt}: the sample time must be a finite number > 0")
    if not (math.isfinite(args.settle) and args.settle > 0):
        raise InputError(f"--settle {args.settle}: must be a finite number of seconds > 0")
    at = parse_assignments(args.at, "--at")
    steady = parse_assignments(args.steady, "--steady")
    params = parse_params(args.param)
    if not at and not steady:
        raise InputError("give the operating point: --at name=value,... and/or --steady omega_L=..,omega_R=..")
    describe_me(args.fmu)  # a clear message before anything runs
    with MeModel(args.fmu, params) as model:
        base = {}
        how = f"{Path(args.fmu).name} at "
        if steady:
            bad = [k for k in steady if k not in model.input_names]
            if bad or len(steady) != len(model.input_names):
                raise InputError(f"--steady: give exactly the inputs {', '.join(model.input_names)} "
                                 f"(got {', '.join(steady) or 'none'})")
            ss = steady_state(args.fmu, steady["omega_L"], steady["omega_R"], params, args.settle,
                              tuple(model.state_names))
            base = {**ss, **steady}
            for s in ("X", "Y", "psi"):
                if s in base:
                    base[s] = 0.0
            how += (f"the steady state after {args.settle:g} s at "
                    + ", ".join(f"{k} = {v:g}" for k, v in steady.items()))
            if at:
                how += "; overridden: " + ", ".join(f"{k} = {v:g}" for k, v in at.items())
        else:
            how += "the given point " + ", ".join(f"{k} = {v:g}" for k, v in at.items())
        x, u = _point(model, at, base)
        lin = linearize(model, x, u, how)
    text = report_text(lin, args.dt)

    def fill(tmp: Path):
        (tmp / "linearization.md").write_text(text, encoding="utf-8")
        (tmp / "linearization.json").write_text(json.dumps(to_json(lin, args.dt), indent=1) + "\n",
                                                encoding="utf-8")
        plot_eigenvalues(tmp / "eigenvalues.png", lin, args.dt)

    write_folder(args.out, "linearize", fill, inputs=[args.fmu])
    print(text, end="")
    print(f"wrote {os.path.join(args.out, 'linearization.md')}, linearization.json, eigenvalues.png")
    return 0
