"""The calibration definition (TOML or JSON), checked against the FMU before anything runs.

The minimal definition is one line::

    experiments = ["run1.json", "run2.json"]

Everything else has a documented default (docs/calibrate.md)::

    experiments = ["snow_05.json", "snow_00.json"]   # training runs (fitted)
    test = ["snow_06.json"]                          # held-out runs (scored, never fitted)

    [parameters]          # free parameters; default: DEFAULT_FREE (+ mu_x with currents, ax or a pose)
    mu_y = { min = 0.05, max = 3.0 }                 # start: the training runs' value
    k_y = { min = 0.001, max = 2.0, start = 0.05 }
    # or: parameters = ["mu_y", "k_y"]               # default bounds (DEFAULT_BOUNDS)

    [fixed]               # set on every run (over the experiments' own values)
    h_max = 0.01

    [objective]           # signal = weight; each residual is (model - measured) / scale * sqrt(weight)
    yaw_rate = 1.0        # default: yaw_rate 1 only (the current model is then fitted afterwards)
    currents = 0.0
    loss = "soft_l1"      # linear | soft_l1 | huber | cauchy | arctan (scipy's robust losses)
    f_scale = 1.0         # in scale units: residuals beyond it are down-weighted by the robust loss
    sample_hz = 10.0      # the comparison grid

    [time_offsets]        # of each training run's wheel log, on top of its file's time_offset and time_map
    mode = "fixed"        # fixed (default: as the experiment files say) | fit (what the file's clock has:
                          # one offset per run, and a clock rate when its time_map has two knots or more)
    max = 1.0             # s: the bounds of a fitted offset
    max_rate = 0.02       # the bounds of a fitted clock rate (s/s)

    [fit]
    method = "local"      # local: bounded least squares (trust region reflective) | global: differential
                          # evolution first (for non-smooth cases), then least squares from its best
    starts = 3            # local: the start above plus (starts - 1) seeded random ones in the bounds
    max_nfev = 60         # residual evaluations per start (each is one simulation of every training run)
    seed = 0

    terrain = "ice"       # the priors' terrain (default: the training runs' provenance terrain)
    [priors]              # over the shipped table (priors.toml): name = { median =, factor =, source = } |
    mu_y = { median = 0.1, factor = 2, source = "..." }   # { mean =, sd =, source = } | "none"
    defaults = true       # false: the shipped table is left out
    weight = "estimate"   # the prior against the data: "estimate" (the data's noise level) or a number

A multi-terrain definition has ``[terrains.<name>]`` groups instead of ``experiments``/``test``
(each with ``experiments``, ``test``, and optionally ``terrain``, ``[fixed]``, ``[priors]``) and
``shared`` (the free parameters with one value across the terrains; default: every free
parameter that is not a terrain parameter, :data:`TERRAIN_PARAMETERS`). A single-terrain
definition is the one-group case (:attr:`CalibSpec.groups` has one :class:`Group`).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from .. import textio
from ..errors import ExperimentError, InputError
from ..fmu.variables import parameters as fmu_parameter_table
from .priors import parse_entry

#: signals the objective may name, with their scales (one unit of error) and units
SIGNALS = {
    "yaw_rate": (0.1, "rad/s"),
    "heading": (0.1, "rad"),
    "ax": (0.5, "m/s^2"),
    "ay": (0.5, "m/s^2"),
    "currents": (2.0, "A"),
    "X": (0.1, "m"),
    "Y": (0.1, "m"),
}
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
#: the default free parameters for a yaw objective: lateral friction and shear modulus (turning
#: resistance), friction angle and shear modulus of traction (how much the tracks slip under it),
#: yaw inertia (the transients)
DEFAULT_FREE = ("mu_y", "k_y", "phi", "k", "I")
#: added when the objective has currents, ax or a pose: the rolling resistance sets the force
#: (current) when driving straight and the longitudinal acceleration
DEFAULT_FREE_LONGITUDINAL = ("mu_x",)
#: added when the objective has currents and the FMU computes them (outputs current_L, current_R):
#: the drivetrain's torque constant (the current per force: the level) and no-load current (the
#: offset); the currents identify only k_t G eta together, so the gear ratio and efficiency stay
#: as the runs give them (the lead's defaults: docs/calibrate.md)
DEFAULT_FREE_DRIVETRAIN = ("k_t", "I_0")
#: the FMU's outputs of the motor currents (when it has them, the objective's currents are these)
CURRENT_OUTPUTS = ("current_L", "current_R")
#: the default objective when the FMU has current outputs and the training runs measured currents:
#: yaw rate and both currents (scales 0.1 rad/s and 2 A), the currents at weight 0.03: the leave-one-run-out
#: study of docs/calibrate.md ("Ablation"; at weight 1 the currents' 2-A residuals outweigh the yaw rate's
#: and the fit trades yaw rate for them: ice's held-out yaw 1.41x B_eff at weight 1, 0.97x at 0.1, 0.96x at
#: 0.03; the held-out currents hardly change, 0.94x/0.90x/0.91x the regression's)
DEFAULT_OBJECTIVE_CURRENTS = {"yaw_rate": 1.0, "currents": 0.03}
#: the terrain's parameters: one value per terrain in a multi-terrain calibration (the others,
#: the vehicle's, are shared across the terrains unless the definition's `shared` says otherwise)
TERRAIN_PARAMETERS = ("mu_y", "k_y", "phi", "k", "mu_x", "c")
#: default bounds: absolute (lo, hi), or ("x", lo, hi) as factors of the start value
DEFAULT_BOUNDS = {
    "mu_y": (0.02, 3.0), "k_y": (1e-3, 2.0), "phi": (0.02, 1.3), "k": (1e-3, 2.0),
    "I": ("x", 0.2, 5.0), "mu_x": (0.0, 0.5), "b": ("x", 0.5, 2.0), "l": ("x", 0.5, 2.0),
    "m": ("x", 0.5, 2.0), "c": (0.0, 1e5), "A": ("x", 0.2, 5.0),
    # the drivetrain (docs/model.md eqs (24)-(27)); the efficiency's physical range
    "k_t": ("x", 0.2, 5.0), "I_0": ("x", 0.2, 5.0), "gear_ratio": ("x", 0.5, 2.0), "eta_gear": (0.3, 1.0),
    "R_a": ("x", 0.2, 5.0), "tau_c": ("x", 0.1, 10.0), "b_v": ("x", 0.1, 10.0),
}
#: parameters that describe one run, not the vehicle: never free, never in a parameter file
RUN_PARAMETERS = ("V0", "X0", "Y0", "psi0")
MAX_STARTS = 100
MAX_NFEV = 100_000
MAX_OFFSET_S = 10.0

TOP_KEYS = ("experiments", "test", "parameters", "fixed", "objective", "time_offsets", "fit", "description",
            "terrain", "terrains", "shared", "priors")
GROUP_KEYS = ("experiments", "test", "terrain", "fixed", "priors", "description")
PRIOR_OPTIONS = ("defaults", "weight")
OBJECTIVE_OPTIONS = ("loss", "f_scale", "sample_hz")
OFFSET_KEYS = ("mode", "max", "max_rate")
MAX_RATE = 0.05
FIT_KEYS = ("method", "starts", "max_nfev", "seed", "popsize", "maxiter")


@dataclass
class Free:
    name: str
    lo: float
    hi: float
    start: float | None       # None: the training runs' value (the FMU's start value if none gives it)
    log: bool                 # fitted in log space (lo > 0)
    unit: str | None = None
    relative: tuple | None = None  # default bounds as factors of the start value, until resolve_bounds
    given: tuple = (False, False)  # (min, max) given by the definition (else defaults or the prior's)
    notes: list = field(default_factory=list)  # what resolve_bounds changed (for the report)


@dataclass
class Group:
    """One terrain of a calibration: its training and held-out runs, the priors' terrain
    (None: the runs' provenance terrain), its own [fixed] and [priors] (over the definition's)."""

    name: str
    experiments: list
    test: list
    terrain: str | None = None
    fixed: dict = field(default_factory=dict)
    priors: dict = field(default_factory=dict)


@dataclass
class CalibSpec:
    path: Path
    experiments: list[Path]
    test: list[Path]
    free: list[Free]
    fixed: dict
    objective: dict           # signal -> weight
    loss: str = "soft_l1"
    f_scale: float = 1.0
    sample_hz: float = 10.0
    offset_mode: str = "fixed"
    offset_max: float = 1.0
    rate_max: float = 0.02
    method: str = "local"
    starts: int = 3
    max_nfev: int = 60
    seed: int = 0
    popsize: int = 8
    maxiter: int = 15
    defaults_used: list = field(default_factory=list)   # what came from the defaults (for the report)
    text: str = ""
    explicit_params: bool = False     # the definition names its free parameters
    longitudinal_added: bool = False  # complete_defaults added DEFAULT_FREE_LONGITUDINAL already
    groups: list = field(default_factory=list)   # the terrains (one Group for a single-terrain definition)
    multi: bool = False               # a multi-terrain definition ([terrains.<name>])
    shared: list | None = None        # the definition's `shared` (None: the default rule)
    priors_defaults: bool = True      # the shipped table applies
    priors: dict = field(default_factory=dict)   # the definition's [priors]: {name: Prior or None}
    prior_weight: object = "estimate"  # "estimate" or a number (lambda, see tvharness.calibrate.stats)
    terrain: str | None = None        # the definition's `terrain`

    def names(self) -> list[str]:
        return [f.name for f in self.free]

    def is_shared(self, name: str) -> bool:
        """Whether free parameter ``name`` has one value across the terrains."""
        if not self.multi:
            return True
        if self.shared is not None:
            return name in self.shared
        return name not in TERRAIN_PARAMETERS


class SpecError(InputError):
    """A bad calibration definition (exit 2): names the file and the key."""


def _err(path, msg) -> SpecError:
    return SpecError(f"{path}: {msg}")


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _read(path: Path) -> tuple[dict, str]:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise _err(path, f"cannot read the calibration definition ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise _err(path, f"not UTF-8 text (byte {e.start})") from None
    try:  # JSON or TOML, nested at most textio.MAX_DEPTH levels, a table at the top
        data = textio.parse_document(path, text, "json" if path.suffix.lower() == ".json" else "toml",
                                     "calibration definition")
    except ExperimentError as e:
        raise SpecError(str(e)) from None
    return data, text


def _known(path, d: dict, allowed, where: str):
    for k in d:
        if k not in allowed:
            close = difflib.get_close_matches(str(k), list(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise _err(path, f"unknown key '{k}' {where} (known: {', '.join(allowed)}){hint}")


def _paths(path: Path, data: dict, key: str, required: bool, where: str = "") -> list[Path]:
    v = data.get(key, [] if not required else None)
    if v is None:
        raise _err(path, f"{where}missing '{key}': the training experiments, e.g. {key} = [\"run1.json\", "
                         "\"run2.json\"]")
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) and x.strip() for x in v):
        raise _err(path, f"{where}'{key}' must be a list of experiment files (strings)")
    if required and not v:
        raise _err(path, f"{where}'{key}' is empty: give at least one training experiment")
    out = [(path.parent / x).resolve() for x in v]
    seen = set()
    for x, p in zip(v, out):
        if p in seen:
            raise _err(path, f"{where}'{key}' names {x} twice")
        seen.add(p)
    return out


def _terrain(path, d: dict, where: str) -> str | None:
    t = d.get("terrain")
    if t is not None and not (isinstance(t, str) and t.strip()):
        raise _err(path, f"'{where}' must be a terrain name (a string, e.g. \"ice\")")
    return t.strip() if t else None


def _groups(path, data: dict) -> list:
    """The terrains: ``[terrains.<name>]`` groups, or the one group of ``experiments``/``test``."""
    if "terrains" not in data:
        return [Group("", _paths(path, data, "experiments", True), _paths(path, data, "test", False),
                      _terrain(path, data, "terrain"))]
    for k in ("experiments", "test"):
        if k in data:
            raise _err(path, f"'{k}' at the top level and [terrains]: a multi-terrain definition gives each "
                             f"terrain's runs in [terrains.<name>] (experiments, test)")
    tabs = data["terrains"]
    if not isinstance(tabs, dict) or not tabs:
        raise _err(path, "[terrains] must have at least one [terrains.<name>] table (experiments, test)")
    out = []
    for name, g in tabs.items():
        where = f"[terrains.{name}]"
        if not isinstance(g, dict):
            raise _err(path, f"{where} must be a table (experiments, test, terrain, fixed, priors)")
        if not name or not all(ch.isalnum() or ch in "_-" for ch in name):
            raise _err(path, f"{where}: a terrain's name is letters, digits, _ and - (it names its output folder)")
        _known(path, g, GROUP_KEYS, f"in {where}")
        exps = _paths(path, g, "experiments", True, f"{where}: ")
        test = _paths(path, g, "test", False, f"{where}: ")
        _, _, pri = _priors(path, g.get("priors", {}), f"{where} priors", options=False)
        out.append(Group(name, exps, test, _terrain(path, g, f"{where} terrain"), _fixed(path, g), pri))
    return out


def _priors(path, d, where: str, options: bool = True):
    """A ``[priors]`` table: ``(use the shipped table, weight, {name: Prior or None})``."""
    if not isinstance(d, dict):
        raise _err(path, f"{where} must be a table of name = {{ median =, factor =, source = }}")
    defaults, weight = d.get("defaults", True), d.get("weight", "estimate")
    if not options and any(k in d for k in PRIOR_OPTIONS):
        raise _err(path, f"{where}: defaults and weight are options of the definition's [priors], not a terrain's")
    if not isinstance(defaults, bool):
        raise _err(path, f"{where} defaults = {defaults!r}: true or false")
    if not (weight == "estimate" or (_num(weight) and weight > 0)):
        raise _err(path, f"{where} weight = {weight!r}: \"estimate\" or a number > 0")
    out = {}
    for n, v in d.items():
        if n in PRIOR_OPTIONS:
            continue
        try:
            out[n] = parse_entry(n, v, where, "definition")
        except InputError as e:
            raise _err(path, str(e)) from None
    return defaults, weight, out


def _shared(path, data, spec) -> list | None:
    sh = data.get("shared")
    if sh is None:
        return None
    if not spec.multi:
        raise _err(path, "'shared' is for a multi-terrain definition ([terrains.<name>]): a single terrain shares "
                         "everything")
    if not isinstance(sh, list) or not all(isinstance(x, str) for x in sh):
        raise _err(path, "'shared' must be a list of free parameters (strings)")
    for n in sh:
        if n not in spec.names():
            raise _err(path, f"shared: {n} is not a free parameter (free: {', '.join(spec.names())})")
    return list(sh)


def load_spec(path, fmu=None) -> CalibSpec:
    """Read and check a calibration definition; with ``fmu`` also against the FMU's variables
    (:func:`check_against_fmu`). Raises :class:`SpecError`."""
    path = Path(path)
    data, text = _read(path)
    _known(path, data, TOP_KEYS, "at the top level")
    groups = _groups(path, data)
    exps = [p for g in groups for p in g.experiments]
    test = [p for g in groups for p in g.test]
    both = set(exps) & set(test)
    if both:
        raise _err(path, f"{sorted(both)[0].name} is both a training and a test run: a held-out run is never fitted")
    if len(set(exps + test)) != len(exps + test):
        dup = next(p for p in exps + test if (exps + test).count(p) > 1)
        raise _err(path, f"{dup.name} is in two terrains: a run belongs to one")
    defaults_used = []
    weights, explicit_signals, loss, f_scale, hz = _objective(path, data)
    mode, omax, rmax = _time_offsets(path, data)
    method, starts, max_nfev, seed, popsize, maxiter = _fit_options(path, data)
    fixed = _fixed(path, data)
    raw_params = data.get("parameters")
    if raw_params is None:
        defaults_used.append("parameters")
    free = _free(path, raw_params, fixed)
    if not explicit_signals:
        defaults_used.append("objective")
    spec = CalibSpec(path=path, experiments=exps, test=test, free=free, fixed=dict(fixed), objective=weights,
                     loss=loss, f_scale=float(f_scale), sample_hz=float(hz), offset_mode=mode,
                     offset_max=float(omax), rate_max=float(rmax), method=method, starts=starts, max_nfev=max_nfev, seed=seed,
                     popsize=popsize, maxiter=maxiter, defaults_used=defaults_used, text=text,
                     explicit_params=raw_params is not None, groups=groups, multi="terrains" in data)
    spec.priors_defaults, spec.prior_weight, spec.priors = _priors(path, data.get("priors", {}), "[priors]")
    spec.terrain = _terrain(path, data, "terrain")
    spec.shared = _shared(path, data, spec)
    if fmu is not None:
        check_against_fmu(spec, fmu)
    return spec


def _objective(path, data):
    """``[objective]``: ``(weights, signals given?, loss, f_scale, sample_hz)``."""
    obj = data.get("objective", {})
    if not isinstance(obj, dict):
        raise _err(path, "[objective] must be a table")
    _known(path, obj, tuple(SIGNALS) + OBJECTIVE_OPTIONS, "in [objective]")
    weights = {}
    for k, v in obj.items():
        if k in SIGNALS:
            if not _num(v) or v < 0:
                raise _err(path, f"[objective] {k} = {v!r}: a weight must be a finite number >= 0")
            if v > 0:
                weights[k] = float(v)
    explicit_signals = any(k in SIGNALS for k in obj)
    if explicit_signals and not weights:
        raise _err(path, "[objective]: every weight is 0: nothing to fit")
    loss = obj.get("loss", "soft_l1")
    if loss not in LOSSES:
        raise _err(path, f"[objective] loss = {loss!r}: one of {', '.join(LOSSES)}")
    f_scale = obj.get("f_scale", 1.0)
    if not _num(f_scale) or f_scale <= 0:
        raise _err(path, f"[objective] f_scale = {f_scale!r}: a finite number > 0")
    hz = obj.get("sample_hz", 10.0)
    if not _num(hz) or not 0.1 <= hz <= 100:
        raise _err(path, f"[objective] sample_hz = {hz!r}: a number in [0.1, 100] Hz")
    return weights, explicit_signals, loss, f_scale, hz


def _time_offsets(path, data):
    """``[time_offsets]``: ``(mode, max, max_rate)``."""
    off = data.get("time_offsets", {})
    if not isinstance(off, dict):
        raise _err(path, "[time_offsets] must be a table")
    _known(path, off, OFFSET_KEYS, "in [time_offsets]")
    mode = off.get("mode", "fixed")
    if mode not in ("fixed", "fit"):
        raise _err(path, f"[time_offsets] mode = {mode!r}: 'fixed' or 'fit'")
    omax = off.get("max", 1.0)
    if not _num(omax) or not 0 < omax <= MAX_OFFSET_S:
        raise _err(path, f"[time_offsets] max = {omax!r}: a number of seconds in (0, {MAX_OFFSET_S:g}]")
    rmax = off.get("max_rate", 0.02)
    if not _num(rmax) or not 0 < rmax <= MAX_RATE:
        raise _err(path, f"[time_offsets] max_rate = {rmax!r}: a clock rate in (0, {MAX_RATE:g}] (s per s)")
    return mode, omax, rmax


def _fit_options(path, data):
    """``[fit]``: ``(method, starts, max_nfev, seed, popsize, maxiter)``."""
    fit = data.get("fit", {})
    if not isinstance(fit, dict):
        raise _err(path, "[fit] must be a table")
    _known(path, fit, FIT_KEYS, "in [fit]")
    method = fit.get("method", "local")
    if method not in ("local", "global"):
        raise _err(path, f"[fit] method = {method!r}: 'local' or 'global'")

    def intval(key, default, lo, hi):
        v = fit.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise _err(path, f"[fit] {key} = {v!r}: an integer in [{lo}, {hi}]")
        return v

    starts = intval("starts", 3, 1, MAX_STARTS)
    max_nfev = intval("max_nfev", 60, 1, MAX_NFEV)
    seed = intval("seed", 0, 0, 2**32 - 1)
    popsize = intval("popsize", 8, 2, 100)
    maxiter = intval("maxiter", 15, 1, 1000)
    return method, starts, max_nfev, seed, popsize, maxiter


def _fixed(path, data) -> dict:
    """``[fixed]``: parameter = value."""
    fixed = data.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _err(path, "[fixed] must be a table of parameter = value")
    for k, v in fixed.items():
        if not (isinstance(v, (bool, int, float)) and (not isinstance(v, float) or math.isfinite(v))):
            raise _err(path, f"[fixed] {k} = {v!r}: a finite number or true/false")
    return fixed


def _free(path, raw_params, fixed) -> list:
    """The free parameters: ``[parameters]`` as a table or a list of names, or (None) the defaults."""
    free: list[Free] = []
    if raw_params is None:
        specs = {n: {} for n in DEFAULT_FREE}
    elif isinstance(raw_params, list):
        if not raw_params or not all(isinstance(x, str) for x in raw_params):
            raise _err(path, "'parameters' as a list must name parameters (strings)")
        specs = {n: {} for n in raw_params}
        if len(specs) != len(raw_params):
            raise _err(path, "'parameters' names a parameter twice")
    elif isinstance(raw_params, dict):
        if not raw_params:
            raise _err(path, "[parameters] is empty: name at least one free parameter (or leave it out "
                             "for the default set)")
        specs = {}
        for n, v in raw_params.items():
            if isinstance(v, list) and len(v) == 2:
                v = {"min": v[0], "max": v[1]}
            if not isinstance(v, dict):
                raise _err(path, f"[parameters] {n}: give {{min = ..., max = ...[, start = ...]}} or [min, max]")
            _known(path, v, ("min", "max", "start"), f"in [parameters] {n}")
            specs[n] = v
    else:
        raise _err(path, "'parameters' must be a table or a list of names")
    for n, v in specs.items():
        if n in RUN_PARAMETERS:
            raise _err(path, f"[parameters] {n}: describes one run (its initial state), not the vehicle; "
                             "it cannot be fitted across runs")
        if n in fixed:
            raise _err(path, f"{n} is both free ([parameters]) and fixed ([fixed])")
        for key in ("min", "max", "start"):
            if key in v and not _num(v[key]):
                raise _err(path, f"[parameters] {n}.{key} = {v[key]!r}: a finite number")
        free.append(Free(n, v.get("min", math.nan), v.get("max", math.nan), v.get("start"), False,
                         given=("min" in v, "max" in v)))
    return free


def complete_defaults(spec: CalibSpec, runs_have: set, fmu_outputs=(), fmu_parameters=()) -> None:
    """Fill what the definition left to the defaults, once the training runs are known:
    the objective (yaw rate and both currents when the FMU computes currents and every training
    run measured them, :data:`DEFAULT_OBJECTIVE_CURRENTS`; else yaw rate only, the current model
    then fitted afterwards) and, with the default parameter set, mu_x when the objective has
    currents, ax or a pose, and the drivetrain's :data:`DEFAULT_FREE_DRIVETRAIN` (those the FMU
    has) when it fits the FMU's own currents."""
    fmu_currents = all(o in fmu_outputs for o in CURRENT_OUTPUTS)
    if "objective" in spec.defaults_used:
        spec.objective = (dict(DEFAULT_OBJECTIVE_CURRENTS) if fmu_currents and "currents" in runs_have
                          else {"yaw_rate": 1.0})
    if "parameters" in spec.defaults_used and not spec.longitudinal_added:
        add = []
        if any(s in spec.objective for s in ("currents", "ax", "X", "Y")):
            add += list(DEFAULT_FREE_LONGITUDINAL)
        if "currents" in spec.objective and fmu_currents:
            add += [n for n in DEFAULT_FREE_DRIVETRAIN if n in fmu_parameters]
        for n in add:
            if n not in spec.names() and n not in spec.fixed:
                d = DEFAULT_BOUNDS[n]
                if d[0] == "x":
                    spec.free.append(Free(n, math.nan, math.nan, None, False, relative=(d[1], d[2])))
                else:
                    spec.free.append(Free(n, d[0], d[1], None, False))
        spec.longitudinal_added = True


def check_against_fmu(spec: CalibSpec, fmu) -> None:
    """Every free and fixed parameter exists in the FMU, has the right type and lies within
    its declared range; free ones are Real; bounds inside the declared range and lo < hi."""
    try:
        known = fmu_parameter_table(fmu)
    except Exception as e:  # noqa: BLE001
        raise SpecError(f"--fmu {fmu}: not a readable FMU ({type(e).__name__}: {e})") from None

    def var(n, where):
        v = known.get(n)
        if v is None:
            close = difflib.get_close_matches(n, list(known), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise _err(spec.path, f"{where} {n}: the FMU has no parameter '{n}'{hint} (it has: {', '.join(known)})")
        return v

    for where, fixed in [("[fixed]", spec.fixed)] + [(f"[terrains.{g.name}.fixed]", g.fixed) for g in spec.groups]:
        for n, val in fixed.items():
            v = var(n, where)
            try:
                fixed[n] = v.coerce(val)
            except ValueError as e:
                raise _err(spec.path, f"{where} {e}") from None
            if n in spec.names():
                raise _err(spec.path, f"{n} is both free ([parameters]) and fixed ({where})")
    for f in spec.free:
        v = var(f.name, "[parameters]")
        if v.type != "Real":
            raise _err(spec.path, f"[parameters] {f.name}: a {v.type} parameter cannot be fitted (only Real ones); "
                                  "set it in [fixed]")
        f.unit = v.unit
        d = DEFAULT_BOUNDS.get(f.name)
        if math.isnan(f.lo) or math.isnan(f.hi):
            if d is None:
                raise _err(spec.path, f"[parameters] {f.name}: no default bounds for this parameter: give "
                                      "min and max")
            if d[0] != "x":
                lo, hi = d
                f.lo = lo if math.isnan(f.lo) else f.lo
                f.hi = hi if math.isnan(f.hi) else f.hi
            else:
                f.relative = (d[1], d[2])  # resolved against the start value later
        for bound, what in ((f.lo, "min"), (f.hi, "max")):
            if math.isnan(bound):
                continue
            if (v.min is not None and bound < v.min) or (v.max is not None and bound > v.max):
                raise _err(spec.path, f"[parameters] {f.name}.{what} = {bound:g} is outside the FMU's declared range "
                                      f"[{v.min:g}, {v.max:g}] {v.unit or ''}")
        if not math.isnan(f.lo) and not math.isnan(f.hi) and not f.lo < f.hi:
            raise _err(spec.path, f"[parameters] {f.name}: min ({f.lo:g}) must be below max ({f.hi:g})")
        if f.start is not None:
            try:
                v.coerce(f.start)
            except ValueError as e:
                raise _err(spec.path, f"[parameters] {f.name}.start: {e}") from None


def resolve_bounds(spec: CalibSpec, starts: dict, declared: dict, priors: dict | None = None,
                   free: list | None = None) -> None:
    """Fix each free parameter's start (``starts``: the training runs' value) and relative
    bounds (of ``free``, default ``spec.free``); bounds the definition does not give come from
    the parameter's prior when it has hard bounds (``priors``: {name: Prior or None}); a
    lognormal prior needs a lower bound > 0 (one <= 0 is raised to median / factor^3, said in
    the free parameter's notes); the start must lie inside the bounds (SpecError otherwise)."""
    priors = priors or {}
    for f in (spec.free if free is None else free):
        pr = priors.get(f.name)
        if pr is not None:
            v = declared.get(f.name)
            if pr.lo is not None and not f.given[0]:
                f.lo = max(pr.lo, v.min) if v is not None and v.min is not None else pr.lo
            if pr.hi is not None and not f.given[1]:
                f.hi = min(pr.hi, v.max) if v is not None and v.max is not None else pr.hi
        s = float(f.start) if f.start is not None else float(starts[f.name])
        rel = f.relative
        if rel is not None:
            if s <= 0:
                raise _err(spec.path, f"[parameters] {f.name}: the start value {s:g} is not > 0, so the default "
                                      "bounds (factors of it) do not apply: give min and max")
            lo, hi = s * rel[0], s * rel[1]
            v = declared.get(f.name)
            if v is not None:
                lo = max(lo, v.min) if v.min is not None else lo
                hi = min(hi, v.max) if v.max is not None else hi
            f.lo = lo if math.isnan(f.lo) else f.lo
            f.hi = hi if math.isnan(f.hi) else f.hi
            f.relative = None
        if not f.lo < f.hi:
            raise _err(spec.path, f"[parameters] {f.name}: min ({f.lo:g}) must be below max ({f.hi:g})")
        if not f.lo <= s <= f.hi:
            where = "given" if f.start is not None else "the training runs' value"
            raise _err(spec.path, f"[parameters] {f.name}: the start value {s:g} ({where}) is outside the bounds "
                                  f"[{f.lo:g}, {f.hi:g}]: widen the bounds or give a start inside them")
        if pr is not None and pr.kind == "lognormal" and not f.lo > 0:
            lo = pr.median / pr.spread ** 3
            f.notes.append(f"lower bound {f.lo:g} raised to {lo:.3g} (median / factor^3): a lognormal prior "
                           "puts no weight at or below 0")
            f.lo = min(lo, s)
        f.start = s
        f.log = f.lo > 0
        v = declared.get(f.name)
        if v is not None and f.unit is None:
            f.unit = v.unit
