"""The Co-Simulation instance: the harness's one driver of the FMU's CS interface.

:class:`FmuRunner` instantiates the FMU once (on a :class:`tvharness.fmu.Fmu`: the
file extracted once, its binary loaded once) and reuses the
instance for every run through ``fmi2Reset`` (re-instantiating when the FMU refuses
to reset or a call ended in ``fmi2Fatal``). Every command drives the FMU through it:
``validate`` (via :func:`tvharness.compare.fmu_model`), ``generate``, ``manoeuvres``,
``sweep``, ``calibrate``, ``track`` (the plant), ``linearize`` (steady states) and ``bench``.

A run is *planned*, then *run*:

- :func:`tvharness.fmu.plan.plan` turns input signals and output times into a :class:`Plan`: the
  communication points, the inputs held over each communication step and the points
  where outputs are read. This is the only place where input grids are built.
- :meth:`FmuRunner.run` drives a plan step by step and returns the requested outputs
  at the plan's output points (a numpy structured array with a ``time`` field, like
  ``fmpy.simulate_fmu``); :meth:`FmuRunner.simulate` is ``plan`` + ``run``.
- :meth:`FmuRunner.final` is the fast final-values path: consecutive communication
  steps with the same inputs are merged into one ``fmi2DoStep``, and the outputs are
  read once, at the end. With the paper's fixed-step solver (``solver = 0``) the
  result is bit for bit that of the stepped run; with the default adaptive solver it
  agrees within its error control (see ``docs/sweep.md``, measured in
  ``harness/tests/test_runner.py``).

Input signal convention: ``times`` (strictly increasing, s) and ``omega_L``,
``omega_R`` (rad/s) at those times. ``interpolation='previous'`` holds each value
until the next time (piecewise constant, a commanded step signal); ``'linear'``
interpolates linearly, applied as the value at the midpoint of each communication
step, with steps no longer than ``step`` (default 10 ms). Outputs are sampled exactly
at ``t_out`` (default: ``times``): every output time is a communication point.

The calls go straight to the FMU's C functions through ctypes (the signatures of
:mod:`tvharness.fmu.core`); value-reference and value
arrays are built once per run and outputs are written straight into the result. The
FMU's log messages are captured; a failed call raises
:class:`tvharness.errors.FmuError` naming the function, the status and what the FMU
logged. Parameters are checked (type and declared range, from the FMU's own
modelDescription through :mod:`tvharness.fmu.variables`) before they are set.
"""

from __future__ import annotations

import ctypes
import time as _time
from typing import Any

import numpy as np

from ..errors import FmuError, FmuRefusedError
from .core import FATAL, WARNING, FmuFile
from .logs import LogSink
from .plan import Plan, plan
from .variables import BadFmuError


class CaseTimeout(RuntimeError):
    """A run took longer than its wall-time budget (``timeout`` seconds)."""


#: wall seconds between two calls of a run's ``progress`` callback
PROGRESS_S = 2.0


#: the ctypes type and the FMI setter/getter of each variable type
_KINDS = {"Real": (ctypes.c_double, "fmi2SetReal", "fmi2GetReal"),
          "Integer": (ctypes.c_int, "fmi2SetInteger", "fmi2GetInteger"),
          "Enumeration": (ctypes.c_int, "fmi2SetInteger", "fmi2GetInteger"),
          "Boolean": (ctypes.c_int, "fmi2SetBoolean", "fmi2GetBoolean")}


class FmuRunner:
    """One Co-Simulation instance, run after run (see the module doc).

    ``fmu``: a :class:`tvharness.fmu.Fmu` (the instance is one of its instances; the
    FMU is closed by its owner), or the path of the FMU file (then the runner opens its
    own :class:`~tvharness.fmu.core.FmuFile` with ``unzip_dir``, ``extracted`` and
    ``description`` and closes it with the runner; see there).
    """

    def __init__(self, fmu, instance_name: str = "tvharness", unzip_dir=None,
                 extracted: bool = False, description=None):
        if isinstance(fmu, FmuFile):
            self.file, self._own_file = fmu, False
        else:
            self.file = FmuFile(fmu, unzip_dir=unzip_dir, extracted=extracted, description=description)
            self._own_file = True
        self.fmu_path = self.file.path
        self.component = None
        self.sink = None
        try:
            self.file.description.require_cosim()
            self.md, self.vars = self.file.md, self.file.variables
            self.outputs = self.file.description.outputs
            self._name = instance_name
            self._broken = self._fresh = False
            self._setters: dict[tuple, Any] = {}
            self.sink = LogSink()
            self.log = self.sink.messages
            self._load()
            self._instantiate()
        except BaseException:
            self.close()
            raise

    # -- lifecycle -----------------------------------------------------------
    def _load(self):
        lib = self.file.library("cs")
        need = [n for n in ("fmi2Instantiate", "fmi2DoStep", "fmi2SetReal", "fmi2GetReal") if n in lib.missing]
        if need:
            raise BadFmuError(f"{self.fmu_path}: cannot load its binary (it does not export {', '.join(need)})")
        self._fn = f = lib.fn
        self._do, self._set_real, self._get_real = f["fmi2DoStep"], f["fmi2SetReal"], f["fmi2GetReal"]
        self._log_cats = self.file.log_categories()
        vr = {n: v.value_reference for n, v in self.vars.items()}
        try:
            self._in_vr = (ctypes.c_uint * 2)(vr["omega_L"], vr["omega_R"])
        except KeyError as e:
            raise BadFmuError(f"{self.fmu_path}: no input {e}") from None
        self._in_val = (ctypes.c_double * 2)()

    def _instantiate(self):
        self.sink.clear()
        c = self._fn["fmi2Instantiate"](self._name.encode(), 1, self.md.guid.encode(), self.file.resource_uri(),
                                        ctypes.addressof(self.sink.callbacks), 0, 0)
        if not c:
            raise FmuRefusedError("fmi2Instantiate", None, self._texts(), f"({self.fmu_path.name})")
        self.component = c
        if self._log_cats is not None:
            self._fn["fmi2SetDebugLogging"](c, 1, len(self._log_cats), self._log_cats)
        self._fresh, self._broken = True, False

    def _free(self):
        if self.component:
            try:
                self._fn["fmi2FreeInstance"](self.component)
            except Exception:  # noqa: BLE001
                pass
            self.component = None

    def _begin(self):
        """A fresh instance for the next run: fmi2Reset, or a new instance when needed."""
        self.sink.clear()
        if self._fresh:
            self._fresh = False
            return
        if not self._broken:
            st = self._fn["fmi2Reset"](self.component)
            if st <= WARNING:
                self.sink.clear()
                return
        self._free()
        self._instantiate()
        self._fresh = False

    def close(self):
        if self.component:
            try:
                self._fn["fmi2Terminate"](self.component)
            except Exception:  # noqa: BLE001
                pass
            self._free()
        if self.sink is not None:
            self.sink.close()
        if self._own_file:
            self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- helpers -------------------------------------------------------------
    def _texts(self) -> list[str]:
        return self.sink.texts()

    def _fail(self, function: str, status: int, where: str = ""):
        if status >= FATAL or status < 0:
            self._broken = True
        raise FmuError(function, status, self._texts(), where)

    def _check(self, function: str, status: int, where: str = ""):
        if status > WARNING:
            self._fail(function, status, where)

    @property
    def unzip_dir(self) -> str:
        return self.file.unzip_dir

    def read(self, outputs=None) -> dict:
        """The current values of ``outputs`` (default: all) as ``{name: value}``."""
        names = self._outputs(outputs)
        vr = (ctypes.c_uint * len(names))(*(self.vars[o].value_reference for o in names))
        val = (ctypes.c_double * len(names))()
        self._check("fmi2GetReal", self._get_real(self.component, vr, len(names), val))
        return dict(zip(names, val))

    def get(self, names) -> dict:
        """The current values of any variables (Real, Integer, Enumeration, Boolean) as
        ``{name: value}`` in their Python types."""
        out = {}
        for n in names:
            v = self.vars.get(n)
            if v is None or v.type not in _KINDS:
                raise ValueError(f"the FMU has no Real, Integer or Boolean variable '{n}'")
            ctype, _, getter = _KINDS[v.type]
            vr, val = (ctypes.c_uint * 1)(v.value_reference), (ctype * 1)()
            self._check(getter, self._fn[getter](self.component, vr, 1, val), f"({n})")
            out[n] = bool(val[0]) if v.type == "Boolean" else val[0]
        return out

    def start_value(self, name):
        return self.vars[name].start

    def _setter(self, names: tuple):
        """Per tuple of parameter names: the variables and preallocated vr/value arrays."""
        s = self._setters.get(names)
        if s is None:
            groups: dict[str, list] = {}
            for i, n in enumerate(names):
                v = self.vars.get(n)
                if v is None:
                    known = ", ".join(k for k, x in self.vars.items() if x.causality == "parameter")
                    raise ValueError(f"the FMU has no variable '{n}' (its parameters: {known})")
                if v.causality not in ("parameter", "input"):
                    raise ValueError(f"'{n}' is a {v.causality}, not a parameter")
                if v.type not in _KINDS:
                    raise ValueError(f"'{n}': cannot set a {v.type} variable")
                groups.setdefault(_KINDS[v.type][1], []).append(i)
            ctype = {setter: ct for ct, setter, _ in _KINDS.values()}
            s = ([self.vars[n] for n in names],
                 [(fn, idx, (ctypes.c_uint * len(idx))(*(self.vars[names[i]].value_reference for i in idx)),
                   (ctype[fn] * len(idx))()) for fn, idx in groups.items()])
            self._setters[names] = s
        return s

    def set_parameters(self, params) -> None:
        """Set parameters (a dict or (name, value) pairs) on the current instance, each value
        checked by :meth:`tvharness.variables.Variable.coerce` (ValueError naming it)."""
        items = list(params.items()) if isinstance(params, dict) else list(params)
        if not items:
            return
        variables, groups = self._setter(tuple(n for n, _ in items))
        vals = [var.coerce(v) for var, (_, v) in zip(variables, items)]
        for fname, idx, vr, arr in groups:
            for j, i in enumerate(idx):
                arr[j] = vals[i]
            self._check(fname, self._fn[fname](self.component, vr, len(idx), arr))

    def _start(self, p: Plan, params) -> None:
        self._begin()
        c, f = self.component, self._fn
        self._check("fmi2SetupExperiment", f["fmi2SetupExperiment"](c, 0, 0.0, p.t[0], 1, p.t[-1]))
        if params:
            self.set_parameters(params)
        self._in_val[0], self._in_val[1] = p.u0
        self._check("fmi2SetReal", self._set_real(c, self._in_vr, 2, self._in_val), "(inputs)")
        self._check("fmi2EnterInitializationMode", f["fmi2EnterInitializationMode"](c))
        self._check("fmi2ExitInitializationMode", f["fmi2ExitInitializationMode"](c))

    def _outputs(self, outputs) -> list[str]:
        names = list(self.outputs if outputs is None else outputs)
        if len(set(names)) != len(names):
            raise ValueError(f"outputs named twice: {names}")
        for n in names:
            v = self.vars.get(n)
            if v is None:
                raise ValueError(f"the FMU has no variable '{n}' (its outputs: {', '.join(self.outputs)})")
            if v.type != "Real":
                raise ValueError(f"'{n}' is a {v.type} variable; only Real outputs can be read")
        return names

    # -- the runs ------------------------------------------------------------
    def run(self, p: Plan, params=None, outputs=None, timeout: float | None = None, progress=None):
        """Drive plan ``p`` step by step; the outputs at its output points as a structured
        array (``time`` + one float field per output). ``timeout``: wall seconds, then
        :class:`CaseTimeout` (the instance is reset by the next run). ``progress(t, t0, t1)``:
        called every :data:`PROGRESS_S` wall seconds of a long run with the simulated time
        reached and the plan's span (a run that crawls shows it is alive)."""
        names = self._outputs(outputs)
        m = len(names)
        res = np.zeros(len(p.out), dtype=[("time", float)] + [(o, float) for o in names])
        res["time"] = [p.t[k] for k in p.out]
        ovr = (ctypes.c_uint * m)(*(self.vars[o].value_reference for o in names))
        row = (m + 1) * 8
        base = res.ctypes.data + 8
        ptr = [0] * len(p.t)
        for j, k in enumerate(p.out):
            ptr[k] = base + j * row
        self._start(p, params)
        self._loop(p, ovr, m, ptr, timeout, progress)
        return res

    def final(self, p: Plan, params=None, outputs=None, timeout: float | None = None,
              merge: bool = True, progress=None) -> dict:
        """The outputs at the end of plan ``p`` as ``{name: value}``; with ``merge`` (default)
        consecutive steps of equal inputs are one ``fmi2DoStep`` (see the module doc)."""
        names = self._outputs(outputs)
        m = len(names)
        q = Plan(p.t, p.h, p.omega_L, p.omega_R, p.u0, [len(p.t) - 1])
        if merge:
            q = q.merged()
        ovr = (ctypes.c_uint * m)(*(self.vars[o].value_reference for o in names))
        val = (ctypes.c_double * m)()
        ptr = [0] * len(q.t)
        ptr[-1] = ctypes.addressof(val)
        self._start(q, params)
        self._loop(q, ovr, m, ptr, timeout, progress)
        return dict(zip(names, val))

    def _loop(self, p: Plan, ovr, m: int, ptr: list, timeout, progress=None) -> None:
        c, do, get, put = self.component, self._do, self._get_real, self._set_real
        ivr, ival = self._in_vr, self._in_val
        t, h, uL, uR = p.t, p.h, p.omega_L, p.omega_R
        if ptr[0]:
            self._check("fmi2GetReal", get(c, ovr, m, ptr[0]), f"at t = {t[0]:g} s")
        a, b = p.u0
        clock = _time.perf_counter
        deadline = None if timeout is None else clock() + timeout
        tick = None if progress is None else clock() + PROGRESS_S
        watch = deadline is not None or tick is not None
        for k in range(len(h)):
            if uL[k] != a or uR[k] != b:
                a = ival[0] = uL[k]
                b = ival[1] = uR[k]
                st = put(c, ivr, 2, ival)
                if st:
                    self._check("fmi2SetReal", st, f"(inputs) at t = {t[k]:g} s")
            st = do(c, t[k], h[k], 1)
            if st:
                self._check("fmi2DoStep", st, f"from t = {t[k]:g} s (step {h[k]:g} s)")
            q = ptr[k + 1]
            if q:
                st = get(c, ovr, m, q)
                if st:
                    self._check("fmi2GetReal", st, f"at t = {t[k + 1]:g} s")
            if watch:
                now = clock()
                if deadline is not None and now > deadline:
                    raise CaseTimeout(f"stopped after {timeout:g} s of wall time at t = {t[k + 1]:g} s "
                                      f"of {t[-1] - t[0]:g} s")
                if tick is not None and now > tick:
                    tick = now + PROGRESS_S
                    progress(t[k + 1], t[0], t[-1])

    # -- stepping by hand (a closed loop: tvharness track) ---------------------
    def start(self, t_stop: float, params=None, u0=(0.0, 0.0), t0: float = 0.0) -> None:
        """Begin a run that the caller steps with :meth:`step` (a controller in the loop):
        a fresh instance, ``params`` set, inputs ``u0``, initialized at ``t0``; ``t_stop``
        is the stop time declared to fmi2SetupExperiment (no step may end after it)."""
        self._start(Plan([t0, float(t_stop)], [], [], [], (float(u0[0]), float(u0[1])), []), params)
        self._t = float(t0)

    def step(self, omega_L: float, omega_R: float, h: float) -> float:
        """Hold the inputs over one communication step of ``h`` from the current time (one
        ``fmi2DoStep``); returns the new time. Read outputs with :meth:`read`."""
        c = self.component
        self._in_val[0], self._in_val[1] = omega_L, omega_R
        st = self._set_real(c, self._in_vr, 2, self._in_val)
        if st:
            self._check("fmi2SetReal", st, f"(inputs) at t = {self._t:g} s")
        st = self._do(c, self._t, h, 1)
        if st:
            self._check("fmi2DoStep", st, f"from t = {self._t:g} s (step {h:g} s)")
        self._t += h
        return self._t

    def simulate(self, times, omega_L, omega_R, params=None, outputs=None, step=None,
                 interpolation="previous", t_out=None, t_stop=None, progress=None):
        """One run on the instance (``plan`` + ``run``); a structured array sampled at ``t_out``."""
        return self.run(plan(times, omega_L, omega_R, step=step, interpolation=interpolation,
                             t_out=t_out, t_stop=t_stop), params=params, outputs=outputs, progress=progress)


def simulate(fmu_path, times, omega_L, omega_R, params=None, outputs=None, step=None,
             interpolation="previous", t_out=None, t_stop=None):
    """One run of the FMU (see the module doc); returns a structured array."""
    with FmuRunner(fmu_path) as r:
        return r.simulate(times, omega_L, omega_R, params=params, outputs=outputs, step=step,
                          interpolation=interpolation, t_out=t_out, t_stop=t_stop)
