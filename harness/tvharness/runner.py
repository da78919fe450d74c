"""The harness's one FMU driver.

:class:`FmuRunner` extracts the FMU once, instantiates it once and reuses the
instance for every run through ``fmi2Reset`` (re-instantiating when the FMU refuses
to reset or a call ended in ``fmi2Fatal``). Every command drives the FMU through it:
``validate`` (via :func:`tvharness.compare.fmu_model`), ``generate``, ``manoeuvres``,
``sweep`` and ``bench``.

A run is *planned*, then *run*:

- :func:`plan` turns input signals and output times into a :class:`Plan`: the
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

The calls go straight to the FMU's C functions through ctypes (fmpy extracts the
FMU, reads its modelDescription and loads the library); value-reference and value
arrays are built once per run and outputs are written straight into the result. The
FMU's log messages are captured; a failed call raises
:class:`tvharness.errors.FmuError` naming the function, the status and what the FMU
logged. Parameters are checked (type and declared range, from the FMU's own
modelDescription through :mod:`tvharness.variables`) before they are set.
"""
from __future__ import annotations

import ctypes
import itertools
import math
import os
import shutil
import tempfile
import threading
import time as _time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import variables as tv
from .errors import FmuError

#: fmi2Status values
OK, WARNING, DISCARD, ERROR, FATAL = range(5)


class BadFmuError(ValueError):
    """The file is not a usable FMU (missing, not a zip, no co-simulation, wrong variables)."""


class CaseTimeout(RuntimeError):
    """A run took longer than its wall-time budget (``timeout`` seconds)."""


# ---------------------------------------------------------------------------
# Log messages: fmpy's logger proxy formats the variadic C call, then calls one
# process-wide Python function, which routes each message by the instance's
# componentEnvironment to the list of the runner that owns it.
# ---------------------------------------------------------------------------

_SINKS: dict[int, deque] = {}
_SINK_IDS = itertools.count(1)
_SINK_LOCK = threading.Lock()
_LOGGER = None


def _route(env, instance_name, status, category, message) -> None:
    try:
        sink = _SINKS.get(env or 0)
        text = message.decode("utf-8", "replace") if message else ""
        if sink is not None:
            cat = category.decode("utf-8", "replace") if category else ""
            sink.append((int(status), cat, text))
        else:  # an fmpy instance of someone else: print as fmpy does
            from fmpy.fmi1 import printLogMessage
            printLogMessage(env, instance_name, status, category, message)
    except Exception:  # noqa: BLE001 - never raise into the FMU
        pass


def _callbacks(sink_id: int):
    """A fmi2CallbackFunctions struct whose logger routes to sink ``sink_id``."""
    global _LOGGER
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    with _SINK_LOCK:
        if _LOGGER is None:
            _LOGGER = fmi2CallbackLoggerTYPE(_route)
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = sink_id
    addLoggerProxy(ctypes.byref(cb))
    return cb


# ---------------------------------------------------------------------------
# Plans
# ---------------------------------------------------------------------------

#: points closer than this (s) are merged by :func:`plan` (float noise between time bases)
MERGE_EPS = 1e-9
#: most communication points :func:`plan` builds (a memory guard, about 200 MB of arrays)
MAX_POINTS = 5_000_000


@dataclass(frozen=True)
class Plan:
    """Communication points and held inputs of one run.

    ``t[k]`` (k = 0..n) are the communication points, ``h[k]`` (k < n) the step from
    ``t[k]``; ``omega_L[k]``, ``omega_R[k]`` are held over step k; ``u0`` are the
    inputs at initialization; ``out`` are the indices k (increasing) where outputs
    are read. All plain lists of floats.
    """

    t: list
    h: list
    omega_L: list
    omega_R: list
    u0: tuple
    out: list

    @classmethod
    def constant(cls, omega_L: float, omega_R: float, duration: float,
                 comm_step: float | None = None, t0: float = 0.0) -> "Plan":
        """Inputs held for ``duration``: one step, or ``round(duration / comm_step)`` steps of
        ``comm_step`` at the points ``t0 + i * comm_step``. Outputs at the end only."""
        a, b = float(omega_L), float(omega_R)
        if comm_step is None:
            return cls([t0, t0 + duration], [duration], [a], [b], (a, b), [1])
        n = max(1, int(round(duration / comm_step)))
        return cls([t0 + i * comm_step for i in range(n + 1)], [comm_step] * n, [a] * n, [b] * n,
                   (a, b), [n])

    def merged(self) -> "Plan":
        """The same run with consecutive steps of equal inputs merged where no output is read
        in between (the fast path of :meth:`FmuRunner.final`)."""
        t, h, uL, uR, out = self.t, self.h, self.omega_L, self.omega_R, set(self.out)
        nt, nh, nl, nr, no = [t[0]], [], [], [], [0] if 0 in out else []
        k, n = 0, len(h)
        while k < n:
            j = k + 1
            while j < n and uL[j] == uL[k] and uR[j] == uR[k] and j not in out:
                j += 1
            nt.append(t[j])
            nh.append(h[k] if j == k + 1 else t[j] - t[k])
            nl.append(uL[k])
            nr.append(uR[k])
            if j in out:
                no.append(len(nt) - 1)
            k = j
        return Plan(nt, nh, nl, nr, self.u0, no)


def _as_1d(name, a):
    import numpy as np

    x = np.asarray(a, dtype=float)
    if x.ndim != 1 or x.size < 1:
        raise ValueError(f"{name} must be a non-empty 1-D array")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x


def plan(times, omega_L, omega_R, step=None, interpolation="previous", t_out=None,
         t_stop=None) -> Plan:
    """The communication points of a run (see the module doc).

    The points are the output times, the input times inside [t0, t_end], a grid of
    ``step`` when given (default 10 ms for linear interpolation), t0 and t_end, where
    t0 = min(first input time, first output time) and t_end = max(last output time,
    last input time or ``t_stop``). Points closer than 1 ns are merged, output times
    kept. Inputs: held (``previous``) or interpolated at each step's midpoint (``linear``).
    """
    import numpy as np

    times = _as_1d("times", times)
    wL, wR = _as_1d("omega_L", omega_L), _as_1d("omega_R", omega_R)
    if wL.shape != times.shape or wR.shape != times.shape:
        raise ValueError("times, omega_L, omega_R must be 1-D arrays of equal length")
    if len(times) > 1 and np.any(np.diff(times) <= 0):
        raise ValueError("times must be strictly increasing")
    if interpolation not in ("previous", "linear"):
        raise ValueError("interpolation must be 'previous' or 'linear'")
    t_out = times if t_out is None else _as_1d("t_out", t_out)
    t0 = float(min(times[0], t_out.min()))
    if t_stop is not None and not math.isfinite(t_stop):
        raise ValueError("t_stop must be finite")
    t_end = float(max(t_out.max(), times[-1] if t_stop is None else t_stop))
    if interpolation == "linear" and step is None:
        step = 0.01
    pts = [t_out, times[(times >= t0) & (times <= t_end)], [t0, t_end]]
    if step:
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"step must be a finite number > 0, got {step!r}")
        if (t_end - t0) / step > MAX_POINTS:
            raise ValueError(f"step {step:g} s over {t_end - t0:g} s is more than {MAX_POINTS} points")
        pts.append(np.arange(t0, t_end, step))
    grid = np.unique(np.concatenate([np.asarray(p, float) for p in pts]))
    if grid.size > MAX_POINTS:
        raise ValueError(f"more than {MAX_POINTS} communication points")
    # merge points closer than 1 ns (float noise between time bases), keeping output times
    is_out = np.isin(grid, t_out)
    close = np.nonzero(np.diff(grid) < MERGE_EPS)[0]
    if close.size:
        drop = np.where(is_out[close + 1] & ~is_out[close], close, close + 1)
        drop = drop[~is_out[drop]]
        grid = np.delete(grid, drop)
        is_out = np.delete(is_out, drop)

    def u(t):
        if interpolation == "linear":
            return np.interp(t, times, wL), np.interp(t, times, wR)
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return wL[i], wR[i]

    mids = 0.5 * (grid[:-1] + grid[1:]) if interpolation == "linear" else grid[:-1]
    uL, uR = u(mids)
    a0, b0 = u(np.array([t0]))
    return Plan(grid.tolist(), np.diff(grid).tolist(), uL.tolist(), uR.tolist(),
                (float(a0[0]), float(b0[0])), np.nonzero(is_out)[0].tolist())


# ---------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------

def describe(fmu_path) -> tuple:
    """``(fmpy model description, {name: tvharness.variables.Variable})`` of a co-simulation
    FMU, or :class:`BadFmuError`."""
    try:
        from fmpy import read_model_description
        md = read_model_description(str(fmu_path))
        variables = tv.variables(fmu_path)
    except Exception as e:  # noqa: BLE001 - a zip error, a bad XML, ...
        raise BadFmuError(f"{fmu_path}: not a readable FMU ({type(e).__name__}: {e})") from None
    if md.coSimulation is None:
        raise BadFmuError(f"{fmu_path}: not a co-simulation FMU")
    return md, variables


_V, _D, _I, _S = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_size_t
#: ctypes signatures of the FMI 2.0 functions the runner calls (linearize.py adds Model Exchange's)
PROTOTYPES = {
    "fmi2Instantiate": ([ctypes.c_char_p, _I, ctypes.c_char_p, ctypes.c_char_p, _V, _I, _I], _V),
    "fmi2FreeInstance": ([_V], None),
    "fmi2SetDebugLogging": ([_V, _I, _S, _V], _I),
    "fmi2SetupExperiment": ([_V, _I, _D, _D, _I, _D], _I),
    "fmi2EnterInitializationMode": ([_V], _I),
    "fmi2ExitInitializationMode": ([_V], _I),
    "fmi2Terminate": ([_V], _I),
    "fmi2Reset": ([_V], _I),
    "fmi2SetReal": ([_V, _V, _S, _V], _I),
    "fmi2GetReal": ([_V, _V, _S, _V], _I),
    "fmi2SetInteger": ([_V, _V, _S, _V], _I),
    "fmi2SetBoolean": ([_V, _V, _S, _V], _I),
    "fmi2DoStep": ([_V, _D, _D, _I], _I),
}


class FmuRunner:
    """One FMU, extracted and instantiated once, run after run (see the module doc).

    ``unzip_dir``: extract into this (empty or absent) folder instead of a private
    temporary one; it is removed by :meth:`close` either way, unless ``extracted``:
    then ``unzip_dir`` already holds the extracted FMU (shared with other processes,
    read only) and is left as it is. ``description``: the FMU's ``(model description,
    variables)`` as :func:`describe` returns them, to skip reading them again (a worker
    process gets them from its parent).
    """

    def __init__(self, fmu_path, instance_name: str = "tvharness", unzip_dir=None,
                 extracted: bool = False, description=None):
        self.fmu_path = Path(fmu_path)
        if not self.fmu_path.is_file():
            raise FileNotFoundError(f"FMU not found: {self.fmu_path}")
        self.md, self.vars = describe(self.fmu_path) if description is None else description
        self.outputs = [v.name for v in self.vars.values() if v.causality == "output"]
        self._name = instance_name
        if extracted and unzip_dir is None:
            raise ValueError("extracted=True needs the unzip_dir")
        self._own_unzip = not extracted
        self._unzip = str(unzip_dir) if unzip_dir is not None else tempfile.mkdtemp(prefix="tvharness-fmu-")
        self.slave = None
        self.component = None
        self._broken = False
        self._fresh = False
        self._setters: dict[tuple, Any] = {}
        self._sink_id = next(_SINK_IDS)
        self.log: deque = deque(maxlen=50)
        _SINKS[self._sink_id] = self.log
        try:
            if not extracted:
                from fmpy import extract
                extract(str(self.fmu_path), unzipdir=self._unzip)
            self._load()
            self._instantiate()
        except BaseException:
            self.close()
            raise

    # -- lifecycle -----------------------------------------------------------
    def _load(self):
        from fmpy.fmi2 import FMU2Slave

        try:
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzip,
                                   modelIdentifier=self.md.coSimulation.modelIdentifier,
                                   instanceName=self._name)
        except Exception as e:  # noqa: BLE001 - no binary for this platform, missing symbols
            raise BadFmuError(f"{self.fmu_path}: cannot load its binary ({e})") from None
        dll = self.slave.dll
        self._fn = {}
        for name, (args, res) in PROTOTYPES.items():
            f = dll[name]  # a new function object: fmpy's own prototypes stay as they are
            f.argtypes, f.restype = args, res
            self._fn[name] = f
        f = self._fn
        self._do, self._set_real, self._get_real = f["fmi2DoStep"], f["fmi2SetReal"], f["fmi2GetReal"]
        cats = [c.name for c in (self.md.logCategories or []) if c.name.startswith("logStatus")]
        self._log_cats = (ctypes.c_char_p * len(cats))(*(c.encode() for c in cats)) if cats else None
        self._callbacks = _callbacks(self._sink_id)
        vr = {n: v.value_reference for n, v in self.vars.items()}
        try:
            self._in_vr = (ctypes.c_uint * 2)(vr["omega_L"], vr["omega_R"])
        except KeyError as e:
            raise BadFmuError(f"{self.fmu_path}: no input {e}") from None
        self._in_val = (ctypes.c_double * 2)()

    def _instantiate(self):
        self.log.clear()
        uri = Path(self._unzip, "resources").absolute().as_uri().encode()
        c = self._fn["fmi2Instantiate"](self._name.encode(), 1, self.md.guid.encode(), uri,
                                        ctypes.addressof(self._callbacks), 0, 0)
        if not c:
            raise FmuError("fmi2Instantiate", None, self._texts())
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
        self.log.clear()
        if self._fresh:
            self._fresh = False
            return
        if not self._broken:
            st = self._fn["fmi2Reset"](self.component)
            if st <= WARNING:
                self.log.clear()
                return
        self._free()
        self._instantiate()
        self._fresh = False

    def close(self):
        if self.slave is not None:
            if self.component:
                try:
                    self._fn["fmi2Terminate"](self.component)
                except Exception:  # noqa: BLE001
                    pass
            self._free()
            try:
                self.slave.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            self.slave = None
        _SINKS.pop(self._sink_id, None)
        if self._own_unzip:
            shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- helpers -------------------------------------------------------------
    def _texts(self) -> list[str]:
        return [f"[{cat}] {text}" if cat else text for _, cat, text in self.log]

    def _fail(self, function: str, status: int, where: str = ""):
        if status >= FATAL or status < 0:
            self._broken = True
        raise FmuError(function, status, self._texts(), where)

    def _check(self, function: str, status: int, where: str = ""):
        if status > WARNING:
            self._fail(function, status, where)

    @property
    def unzip_dir(self) -> str:
        return self._unzip

    def read(self, outputs=None) -> dict:
        """The current values of ``outputs`` (default: all) as ``{name: value}``."""
        names = self._outputs(outputs)
        vr = (ctypes.c_uint * len(names))(*(self.vars[o].value_reference for o in names))
        val = (ctypes.c_double * len(names))()
        self._check("fmi2GetReal", self._get_real(self.component, vr, len(names), val))
        return dict(zip(names, val))

    def start_value(self, name):
        return self.vars[name].start

    def _setter(self, names: tuple):
        """Per tuple of parameter names: the variables and preallocated vr/value arrays."""
        s = self._setters.get(names)
        if s is None:
            groups = {"Real": [], "Integer": [], "Boolean": []}
            for i, n in enumerate(names):
                v = self.vars.get(n)
                if v is None:
                    known = ", ".join(k for k, x in self.vars.items() if x.causality == "parameter")
                    raise ValueError(f"the FMU has no variable '{n}' (its parameters: {known})")
                if v.causality not in ("parameter", "input"):
                    raise ValueError(f"'{n}' is a {v.causality}, not a parameter")
                kind = "Integer" if v.type == "Enumeration" else v.type
                if kind not in groups:
                    raise ValueError(f"'{n}': cannot set a {v.type} variable")
                groups[kind].append(i)
            ctype = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
            fn = {"Real": "fmi2SetReal", "Integer": "fmi2SetInteger", "Boolean": "fmi2SetBoolean"}
            s = ([self.vars[n] for n in names],
                 [(fn[k], idx, (ctypes.c_uint * len(idx))(*(self.vars[names[i]].value_reference for i in idx)),
                   (ctype[k] * len(idx))()) for k, idx in groups.items() if idx])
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
    def run(self, p: Plan, params=None, outputs=None, timeout: float | None = None):
        """Drive plan ``p`` step by step; the outputs at its output points as a structured
        array (``time`` + one float field per output). ``timeout``: wall seconds, then
        :class:`CaseTimeout` (the instance is reset by the next run)."""
        import numpy as np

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
        self._loop(p, ovr, m, ptr, timeout)
        return res

    def final(self, p: Plan, params=None, outputs=None, timeout: float | None = None,
              merge: bool = True) -> dict:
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
        self._loop(q, ovr, m, ptr, timeout)
        return dict(zip(names, val))

    def _loop(self, p: Plan, ovr, m: int, ptr: list, timeout) -> None:
        c, do, get, put = self.component, self._do, self._get_real, self._set_real
        ivr, ival = self._in_vr, self._in_val
        t, h, uL, uR = p.t, p.h, p.omega_L, p.omega_R
        if ptr[0]:
            self._check("fmi2GetReal", get(c, ovr, m, ptr[0]), f"at t = {t[0]:g} s")
        a, b = p.u0
        deadline = None if timeout is None else _time.perf_counter() + timeout
        clock = _time.perf_counter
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
            if deadline is not None and clock() > deadline:
                raise CaseTimeout(f"stopped after {timeout:g} s of wall time at t = {t[k + 1]:g} s "
                                  f"of {t[-1] - t[0]:g} s")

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
                 interpolation="previous", t_out=None, t_stop=None):
        """One run on the instance (``plan`` + ``run``); a structured array sampled at ``t_out``."""
        return self.run(plan(times, omega_L, omega_R, step=step, interpolation=interpolation,
                             t_out=t_out, t_stop=t_stop), params=params, outputs=outputs)


def simulate(fmu_path, times, omega_L, omega_R, params=None, outputs=None, step=None,
             interpolation="previous", t_out=None, t_stop=None):
    """One run of the FMU (see the module doc); returns a structured array."""
    with FmuRunner(fmu_path) as r:
        return r.simulate(times, omega_L, omega_R, params=params, outputs=outputs, step=step,
                          interpolation=interpolation, t_out=t_out, t_stop=t_stop)


def fmu_from_env(default="dist/TrackedVehicle.fmu") -> str:
    return os.environ.get("TV_FMU", default)
