"""The Model Exchange instance: the right-hand side and its exact Jacobians.

:class:`MeModel` drives the FMU's Model Exchange side (FMI 2.0, the FMU's own C
functions through ctypes, on a :class:`tvharness.fmu.Fmu`): ``x_dot = f(x, u)`` from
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
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..errors import FmuError, FmuRefusedError, InputError
from .core import MODEL_EXCHANGE, WARNING, FmuFile
from .logs import LogSink
from .variables import BadFmuError, check_fmu


class NoModelExchange(InputError):
    """The FMU has no usable Model Exchange interface (or no directional derivatives)."""


def describe_me(fmu):
    """``(fmpy model description, states, derivatives, inputs, outputs)`` of a Model Exchange
    FMU with directional derivatives (each a list of fmpy ScalarVariables), or
    :class:`NoModelExchange` / :class:`~tvharness.errors.InputError` saying why not."""
    md = (fmu.description if isinstance(fmu, FmuFile) else check_fmu(fmu)).md
    if isinstance(fmu, FmuFile):
        fmu = fmu.path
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

    ``fmu``: a :class:`tvharness.fmu.Fmu` (the instance is one of its instances), or the
    path of the FMU file (then the model opens and closes its own). ``params``: parameter
    values set before initialization (checked against the FMU's declared types and
    ranges), e.g. ``{"lateral_law": 1}``. Use as a context manager or call :meth:`close`.
    Not thread-safe (one instance, one thread).
    """

    def __init__(self, fmu, params=None, instance_name: str = "tvharness-me"):
        self.md, st, de, inp, outp = describe_me(fmu)
        if isinstance(fmu, FmuFile):
            self.file, self._own_file = fmu, False
        else:
            self.file, self._own_file = FmuFile(fmu, description=check_fmu(fmu)), True
        self.fmu_path = self.file.path
        self.state_names = [v.name for v in st]
        self.input_names = [v.name for v in inp]
        self.output_names = [v.name for v in outp]
        self.nx, self.nu, self.ny = len(st), len(inp), len(outp)
        self._vars = self.file.variables
        self.component = None
        self.sink = None
        try:
            self.params = self._check_params(params or {})
            self._name = instance_name
            self.sink = LogSink()
            self.log = self.sink.messages
            self._arrays(st, de, inp, outp)
            self._load()
            self._instantiate()
        except BaseException:
            self.close()
            raise

    def _arrays(self, st, de, inp, outp):
        """The value-reference and value arrays of every call, built once."""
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
        try:
            lib = self.file.library("me")
        except BadFmuError as e:  # no binary for this platform, missing symbols
            why = str(e).split("cannot load its binary ", 1)[-1].strip("()")
            raise NoModelExchange(f"--fmu {self.fmu_path}: cannot load its Model Exchange binary ({why})") from None
        for name in ("fmi2Instantiate", "fmi2FreeInstance", "fmi2SetDebugLogging", "fmi2SetupExperiment",
                     "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
                     "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2SetBoolean", *MODEL_EXCHANGE):
            if name in lib.missing:
                raise NoModelExchange(f"--fmu {self.fmu_path}: its binary does not export {name}")
        self._fn = lib.fn
        self._log_cats = self.file.log_categories()

    def _texts(self):
        return self.sink.texts()

    def _check(self, function: str, status: int, where: str = ""):
        if status > WARNING:
            raise FmuError(function, status, self._texts(), where)

    def _instantiate(self):
        f = self._fn
        c = f["fmi2Instantiate"](self._name.encode(), 0, self.md.guid.encode(), self.file.resource_uri(),
                                 ctypes.addressof(self.sink.callbacks), 0, 0)
        if not c:
            raise FmuRefusedError("fmi2Instantiate", None, self._texts(), f"(Model Exchange, {self.fmu_path.name})")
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
        if self.component:
            try:
                self._fn["fmi2Terminate"](self.component)
                self._fn["fmi2FreeInstance"](self.component)
            except Exception:  # noqa: BLE001
                pass
            self.component = None
        if self.sink is not None:
            self.sink.close()
        if self._own_file:
            self.file.close()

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
