"""Sweep definitions: reading and checking them, distributions, cases and case ids.

A definition is checked completely, limits included, before any case is made:
first its structure (:func:`parse_spec`, no FMU needed), then against the FMU's
own variables (:func:`check_spec`: names, types, declared ranges). Cases are then
made lazily: :class:`SweepSpec` is an indexable case space (``spec.case(i)``,
``spec.iter_cases()``), so a 3-million-sample definition costs its draws, not a
list of 3 million cases.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .. import experiment as hx
from .. import textio
from ..errors import ExperimentError
from ..fmu import plan as make_plan
from ..fmu.variables import read_description
from ..manoeuvres import manoeuvre, manoeuvre_names

INPUTS = ("omega_L", "omega_R")
DEFAULT_DURATION = 10.0
DEFAULT_COMM_STEP = 0.01
#: the wall seconds a case may take when the definition and --case-timeout say nothing: a
#: case takes milliseconds, so 300 s only stops one that crawls (e.g. h_max = 1e-7)
DEFAULT_CASE_TIMEOUT = 300.0
STEPPINGS = ("segments", "comm_step")

# Limits, checked before any case is made (docs/sweep.md).
MAX_SAMPLES = 10_000_000          # Monte-Carlo draws (8 bytes each per distribution)
MAX_GRID = 1_000_000              # values of one grid list
MAX_CASES = 1_000_000_000         # cases of one definition
MAX_DURATION = 1e6                # s of simulated time per case
MAX_STEPS = 100_000_000           # duration / comm_step
MAX_CHUNK = 100_000               # cases per task
MIN_MASS = 1e-3                   # share of a distribution's mass its truncation must keep

RMSE_COLUMNS = ("rmse_X", "rmse_Y", "rmse_pos", "rmse_psi")
STR_COLUMNS = ("case_id", "status", "manoeuvre", "experiment")


class SweepError(ValueError):
    """A sweep definition, option or output file is not usable (the CLI's exit 2)."""


# ---------------------------------------------------------------------------
# Values
# ---------------------------------------------------------------------------

def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(where: str, v, *, positive=False, allow_inf=False) -> float:
    if not _is_number(v):
        raise SweepError(f"{where} must be a number, got {v!r}")
    x = float(v)
    if math.isnan(x) or (not allow_inf and math.isinf(x)):
        raise SweepError(f"{where} must be a finite number, got {v!r}")
    if positive and not x > 0:
        raise SweepError(f"{where} must be > 0, got {v!r}")
    return x


def _integer(where: str, v, lo: int, hi: int) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise SweepError(f"{where} must be an integer in [{lo}, {hi}], got {v!r}")
    if not lo <= v <= hi:
        raise SweepError(f"{where} must be in [{lo}, {hi}], got {v}")
    return v


def check_chunk_size(v, where="chunk size") -> int:
    return _integer(where, v, 1, MAX_CHUNK)


def _canon(v: Any) -> Any:
    """A JSON-stable form of a case value (floats by repr, so ids are exact)."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str) or v is None:
        return v
    raise SweepError(f"unsupported case value {v!r}")


def _enc(v) -> str:
    """``json.dumps(_canon(v))``, fast."""
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return '"' + repr(float(v)) + '"'  # digits, '.', 'e', '+', '-', 'inf', 'nan': nothing to escape
    if isinstance(v, str):
        return json.dumps(v)
    raise SweepError(f"unsupported case value {v!r}")


_NAMES: dict[str, str] = {}


def _name_json(k: str) -> str:
    j = _NAMES.get(k)
    if j is None:
        j = _NAMES[k] = json.dumps(k)
    return j


def _key(v) -> str:
    return json.dumps(_canon(v))


def _unique(values: list, key=_key) -> list:
    seen, out = set(), []
    for v in values:
        k = key(v)
        if k not in seen:
            seen.add(k)
            out.append(v)
    return out


# ---------------------------------------------------------------------------
# Distributions
# ---------------------------------------------------------------------------

_DISTS = ("uniform", "normal", "lognormal")
_DIST_KEYS = {"dist", "low", "high", "mean", "std", "mu", "median", "sigma", "min", "max"}


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0))) if math.isfinite(z) else (0.0 if z < 0 else 1.0)


def _mass(d: dict, lo: float, hi: float) -> float:
    """Probability of [lo, hi] under distribution ``d`` (untruncated)."""
    kind = d["dist"]
    if kind == "uniform":
        a, b = d["low"], d["high"]
        return max(0.0, min(hi, b) - max(lo, a)) / (b - a)
    if kind == "normal":
        return _phi((hi - d["mean"]) / d["std"]) - _phi((lo - d["mean"]) / d["std"])
    mu = d["mu"] if "mu" in d else math.log(d["median"])
    s = d["sigma"]
    zl = -math.inf if lo <= 0 else (math.log(lo) - mu) / s
    zh = -math.inf if hi <= 0 else (math.log(hi) - mu) / s
    return max(0.0, _phi(zh) - _phi(zl))


def _check_dist(name: str, d: dict) -> dict:
    where = f"[parameters] {name}"
    unknown = set(d) - _DIST_KEYS
    if unknown:
        raise SweepError(f"{where}: unknown keys {sorted(map(str, unknown))} (known: {sorted(_DIST_KEYS)})")
    kind = d.get("dist")
    if kind not in _DISTS:
        raise SweepError(f"{where}: 'dist' must be one of {_DISTS}, got {kind!r}")
    out: dict[str, Any] = {"dist": kind}
    need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("sigma",)}[kind]
    for k in need:
        if k not in d:
            raise SweepError(f"{where}: {kind} needs {' and '.join(repr(x) for x in need)}")
    allowed = set(need) | {"min", "max"} | ({"mu", "median"} if kind == "lognormal" else set())
    extra = set(d) - allowed - {"dist"}
    if extra:
        raise SweepError(f"{where}: {sorted(extra)} do not belong to a {kind} distribution")
    for k in sorted(set(d) - {"dist", "min", "max"}):
        out[k] = _number(f"{where}: {k}", d[k])
    if kind == "uniform" and not out["low"] < out["high"]:
        raise SweepError(f"{where}: uniform needs low < high")
    if kind == "normal" and not out["std"] > 0:
        raise SweepError(f"{where}: normal needs std > 0")
    if kind == "lognormal":
        if ("mu" in out) == ("median" in out):
            raise SweepError(f"{where}: lognormal needs 'mu' or 'median' (one of them) and 'sigma'")
        if not out["sigma"] > 0:
            raise SweepError(f"{where}: lognormal needs sigma > 0")
        if "median" in out and not out["median"] > 0:
            raise SweepError(f"{where}: lognormal needs median > 0")
    lo = _number(f"{where}: min", d.get("min", -math.inf), allow_inf=True)
    hi = _number(f"{where}: max", d.get("max", math.inf), allow_inf=True)
    if not lo < hi:
        raise SweepError(f"{where}: truncation needs min < max")
    if "min" in d:
        out["min"] = d["min"]
    if "max" in d:
        out["max"] = d["max"]
    m = _mass(out, lo, hi)
    if m < MIN_MASS:
        raise SweepError(f"{where}: the truncation [{lo:g}, {hi:g}] keeps {m:.2g} of the distribution's "
                         f"mass (at least {MIN_MASS:g} needed)")
    return out


def sample_distribution(d: dict, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` draws of distribution ``d``, truncated to ``[min, max]`` by rejection.

    Rejection keeps the shape of the distribution inside the range (a truncated
    normal, not a clipped one). Deterministic for a given ``rng`` state.
    """
    kind = d["dist"]
    lo, hi = float(d.get("min", -math.inf)), float(d.get("max", math.inf))

    def draw(k: int) -> np.ndarray:
        if kind == "uniform":
            return rng.uniform(d["low"], d["high"], k)
        if kind == "normal":
            return rng.normal(d["mean"], d["std"], k)
        mu = d["mu"] if "mu" in d else math.log(d["median"])
        return rng.lognormal(mu, d["sigma"], k)

    out = np.empty(0)
    for _ in range(1000):
        x = draw(max(n - out.size, 1) * 2)
        x = x[(x >= lo) & (x <= hi)]
        out = np.concatenate([out, x])
        if out.size >= n:
            return out[:n]
    raise SweepError(f"distribution {d} has (almost) no mass inside [{lo}, {hi}]")


# ---------------------------------------------------------------------------
# Experiments: tvharness.experiment.Experiment, prepared for the runner
# ---------------------------------------------------------------------------

_NUM = re.compile(r"\s*[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\s*")


def load_experiment(path: str | os.PathLike, name: str | None = None):
    """An experiment for a sweep, as a :class:`tvharness.experiment.Experiment`.

    ``.json``/``.toml``: the harness's format, read by :func:`tvharness.experiment.load_experiment`.
    Anything else: a plain CSV with a header holding ``time, omega_L, omega_R, X, Y``
    (``psi`` optional; SI units; ``#`` lines are comments): the inputs held from row to
    row, the pose measured at every row. Only experiments with a measured pose can be
    swept (the rows hold the pose RMSE).
    """
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"{path}: experiment file not found")
    if path.suffix in hx.METADATA_SUFFIXES:
        try:
            e = hx.load_experiment(path)
        except ExperimentError as err:
            raise SweepError(str(err)) from None
        except (OSError, UnicodeDecodeError) as err:
            raise SweepError(f"{path}: {err}") from None
        if e.pose is None:
            raise SweepError(f"{path}: no measured pose (X, Y) to compare with; a sweep compares poses")
        if name:
            e.name = name
        return e
    try:  # a byte-order mark, blank lines, comments, a 2 MB cell: tvharness.textio
        rows = [(i, r) for i, r in textio.csv_rows(path, textio.read_text(path, "experiment file"), comments=True)
                if any(c.strip() for c in r)]
    except ExperimentError as err:
        raise SweepError(str(err)) from None
    if not rows:
        raise SweepError(f"{path}: empty experiment file")
    header = [h.strip() for h in rows[0][1]]
    need = ("time", "omega_L", "omega_R", "X", "Y")
    missing = [c for c in need if c not in header]
    if missing:
        raise SweepError(f"{path}:{rows[0][0]}: experiment needs columns {need}; missing {missing}")
    if len(set(header)) != len(header):
        raise SweepError(f"{path}:{rows[0][0]}: a column is named twice: {header}")
    data = []
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise SweepError(f"{path}:{line}: {len(r)} cells, the header has {len(header)}")
        for j, v in enumerate(r):
            if not _NUM.fullmatch(v):
                raise SweepError(f"{path}:{line}:{j + 1}: {v!r} is not a finite number (column {header[j]!r})")
        data.append([float(v) for v in r])
    if len(data) < 2:
        raise SweepError(f"{path}: experiment needs at least two samples")
    arr = np.array(data, dtype=np.float64)
    col = {h: arr[:, i] for i, h in enumerate(header)}
    t = col["time"]
    if not np.all(np.diff(t) > 0):
        k = int(np.nonzero(np.diff(t) <= 0)[0][0])
        raise SweepError(f"{path}:{rows[k + 2][0]}: time must be strictly increasing")
    pose = {"X": col["X"], "Y": col["Y"]}
    if "psi" in col:
        pose["psi"] = col["psi"]
    return hx.Experiment(
        meta_path=path, name=name or path.stem, manoeuvre="", description=f"plain CSV {path.name}",
        vehicle={}, parameters={}, provenance={"kind": "unknown"},
        inputs=hx.Signals(path, t, {"omega_L": col["omega_L"], "omega_R": col["omega_R"]}),
        input_source="commanded", interpolation="previous",
        pose=hx.Signals(path, t, pose), gate=False)


@dataclass(eq=False)
class ExperimentRun:
    """An experiment (``experiment``, the harness's type) with its run planned: the runner's
    :class:`~tvharness.runner.Plan` (communication points at every input and pose time, as
    ``validate`` runs it) and the measured pose at the plan's output points."""

    experiment: Any
    plan: Any
    X: np.ndarray
    Y: np.ndarray
    psi: np.ndarray | None
    params: tuple
    digest: str

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def duration(self) -> float:
        return float(self.plan.t[-1] - self.plan.t[0])

    @classmethod
    def of(cls, e) -> "ExperimentRun":
        times = np.asarray(e.inputs.t, float)
        wl = np.asarray(e.inputs.values["omega_L"], float)
        wr = np.asarray(e.inputs.values["omega_R"], float)
        t_pose = np.asarray(e.pose.t, float)
        try:
            p = make_plan(times, wl, wr, interpolation=e.interpolation, t_out=t_pose)
        except ValueError as err:
            raise SweepError(f"{e.meta_path}: {err}") from None
        if len(p.out) != t_pose.size:
            raise SweepError(f"{e.meta_path}: pose times must be strictly increasing")
        X, Y = np.asarray(e.pose.values["X"], float), np.asarray(e.pose.values["Y"], float)
        psi = e.pose.values.get("psi")
        psi = None if psi is None else np.asarray(psi, float)
        params = tuple(sorted((str(k), v) for k, v in (e.parameters or {}).items()))
        # The digest (part of every case id) hashes the run as the sweep prepared it since
        # its first version: the grid, the inputs at every grid point, the pose on the grid
        # (NaN where not compared), the compare mask and the experiment's parameters.
        grid = np.asarray(p.t)
        if e.interpolation == "linear":
            last = (float(np.interp(grid[-1], times, wl)), float(np.interp(grid[-1], times, wr)))
        else:
            i = int(np.clip(np.searchsorted(times, grid[-1], side="right") - 1, 0, len(times) - 1))
            last = (float(wl[i]), float(wr[i]))
        cmp = np.zeros(grid.size, dtype=bool)
        cmp[p.out] = True

        def on_grid(v):
            g = np.full(grid.size, np.nan)
            g[p.out] = v
            return g

        h = hashlib.sha256()
        for a in (grid, np.append(p.omega_L, last[0]), np.append(p.omega_R, last[1]), on_grid(X), on_grid(Y),
                  on_grid(psi) if psi is not None else np.empty(0)):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(cmp, dtype=np.bool_).tobytes())
        h.update(json.dumps([[k, _canon(v)] for k, v in params]).encode())
        return cls(e, p, X, Y, psi, params, h.hexdigest()[:16])


# ---------------------------------------------------------------------------
# Cases
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    """One run: parameter start values, inputs, duration and step."""

    params: tuple[tuple[str, Any], ...]
    omega_L: float | None = None
    omega_R: float | None = None
    manoeuvre: str | None = None
    experiment: str | None = None
    experiment_digest: str | None = None
    duration: float = DEFAULT_DURATION
    comm_step: float | None = DEFAULT_COMM_STEP

    @property
    def id(self) -> str:
        """The first 16 hex digits of the SHA-256 of the case's content: the JSON text
        ``json.dumps({"params": [[k, canon(v)], ...], "omega": [canon(omega_L), canon(omega_R)],
        "experiment": digest, "duration": canon(duration), "comm_step": canon(comm_step)},
        sort_keys=True, separators=(",", ":"))`` with floats as their repr (written out
        directly here, the same bytes; harness/tests/test_sweep.py checks it)."""
        ps = ",".join(f"[{_name_json(k)},{_enc(v)}]" for k, v in self.params)
        exp = "null" if self.experiment_digest is None else json.dumps(self.experiment_digest)
        blob = (f'{{"comm_step":{_enc(self.comm_step)},"duration":{_enc(self.duration)},'
                f'"experiment":{exp},"omega":[{_enc(self.omega_L)},{_enc(self.omega_R)}],"params":[{ps}]}}')
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def columns(self) -> dict:
        """The case's own columns of its row."""
        row = {"case_id": self.id}
        row.update(self.params)
        row.update(manoeuvre=self.manoeuvre, omega_L=self.omega_L, omega_R=self.omega_R,
                   experiment=self.experiment, duration=self.duration, comm_step=self.comm_step)
        return row


@dataclass
class SweepSpec:
    """A checked sweep definition and its case space.

    Cases are the product grid points x Monte-Carlo draws x inputs (or experiments), in
    that nesting order, duplicates (same id) left out: ``n_cases()`` of them,
    ``case(i)`` for i < n_cases(), ``iter_cases()`` lazily, ``cases()`` as a list.
    """

    grid: dict[str, list] = field(default_factory=dict)
    dists: dict[str, dict] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    duration: float = DEFAULT_DURATION
    comm_step: float = DEFAULT_COMM_STEP
    #: list of (omega_L, omega_R, manoeuvre-name-or-None)
    inputs: list[tuple[float, float, str | None]] = field(default_factory=lambda: [(0.0, 0.0, None)])
    experiments: list[ExperimentRun] = field(default_factory=list)
    chunk_size: int | None = None
    case_timeout: float | None = None
    stepping: str = "segments"
    #: the definition file it was read from (for the output's record; None when made in Python)
    source: str | None = field(default=None, compare=False)
    _space: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def timeout(self) -> float:
        """The wall seconds a case may take: ``case_timeout``, else :data:`DEFAULT_CASE_TIMEOUT`."""
        return DEFAULT_CASE_TIMEOUT if self.case_timeout is None else self.case_timeout

    def __setattr__(self, name, value):  # a changed definition has a new case space
        if name != "_space":
            object.__setattr__(self, "_space", None)
        object.__setattr__(self, name, value)

    # -- the case space -------------------------------------------------------
    def _build(self) -> tuple:
        if self._space is not None:
            return self._space
        grid_names = sorted(self.grid)
        grid_vals = [_unique(list(self.grid[k])) for k in grid_names]
        dist_names = sorted(self.dists)
        if dist_names:
            if self.samples > MAX_SAMPLES:
                raise SweepError(f"[sweep] samples = {self.samples} is more than {MAX_SAMPLES}")
            rng = np.random.default_rng(self.seed)
            draws = np.column_stack([sample_distribution(self.dists[k], self.samples, rng) for k in dist_names])
            rows = np.ascontiguousarray(draws).view(np.dtype((np.void, draws.dtype.itemsize * draws.shape[1])))
            _, first = np.unique(rows.ravel(), return_index=True)
            if first.size != len(draws):  # equal draws (bit for bit) are the same case
                draws = draws[np.sort(first)]
        else:
            draws = np.empty((1, 0))
        if self.experiments:
            variants = _unique(self.experiments, key=lambda e: e.digest)
        else:
            variants = _unique(self.inputs, key=lambda x: _key(float(x[0])) + _key(float(x[1])))
        sizes = [len(v) for v in grid_vals] + [len(draws), len(variants)]
        n = math.prod(sizes)
        if n > MAX_CASES:
            raise SweepError(f"the definition has {n} cases, more than {MAX_CASES}")
        self._space = (grid_names, grid_vals, dist_names, draws, variants, n)
        return self._space

    def n_cases(self) -> int:
        return self._build()[-1]

    def case(self, i: int) -> Case:
        grid_names, grid_vals, dist_names, draws, variants, n = self._build()
        if not 0 <= i < n:
            raise IndexError(i)
        i, v = divmod(i, len(variants))
        i, d = divmod(i, len(draws))
        p = dict(self.fixed)
        for k in range(len(grid_vals) - 1, -1, -1):
            i, g = divmod(i, len(grid_vals[k]))
            p[grid_names[k]] = grid_vals[k][g]
        p.update(zip(dist_names, draws[d].tolist()))
        if self.experiments:
            e = variants[v]
            return Case(tuple(sorted({**dict(e.params), **p}.items())), experiment=e.name,
                        experiment_digest=e.digest, duration=e.duration, comm_step=None)
        wl, wr, name = variants[v]
        return Case(tuple(sorted(p.items())), omega_L=float(wl), omega_R=float(wr), manoeuvre=name,
                    duration=self.duration, comm_step=self.comm_step)

    def iter_cases(self, start: int = 0) -> Iterator[Case]:
        for i in range(start, self.n_cases()):
            yield self.case(i)

    def cases(self) -> list[Case]:
        """All cases, in a fixed order (memory: one Case each; prefer iter_cases for big sweeps)."""
        return list(self.iter_cases())

    def experiment(self, name: str) -> ExperimentRun:
        for e in self.experiments:
            if e.name == name:
                return e
        raise SweepError(f"experiment {name!r} is not part of this sweep")

    # -- columns ----------------------------------------------------------------
    @property
    def param_names(self) -> list[str]:
        names = set(self.grid) | set(self.dists) | set(self.fixed)
        for e in self.experiments:
            names.update(k for k, _ in e.params)
        return sorted(names)

    def columns(self, outputs) -> list[str]:
        """Columns of the rows; ``outputs`` are the FMU's output names (their final values)."""
        cols = ["case_id"] + self.param_names
        cols += ["manoeuvre", "omega_L", "omega_R", "experiment", "duration", "comm_step"]
        cols += list(outputs)
        if self.experiments:
            cols += list(RMSE_COLUMNS)
        return cols + ["status"]

    def column_types(self, outputs) -> dict[str, str]:
        """Type of each column ("str", "bool", "int" or "float"), from the definition, not the rows,
        so that every part of a Parquet output has the same schema."""
        values: dict[str, list] = {k: list(v) for k, v in self.grid.items()}
        for k, v in self.fixed.items():
            values.setdefault(k, []).append(v)
        for k in self.dists:
            values.setdefault(k, []).append(0.5)
        for e in self.experiments:
            for k, v in e.params:
                values.setdefault(k, []).append(v)
        types = {c: "float" for c in self.columns(outputs)}
        for c in STR_COLUMNS:
            types[c] = "str"
        for k, vs in values.items():
            if all(isinstance(v, bool) for v in vs):
                types[k] = "bool"
            elif all(isinstance(v, int) and not isinstance(v, bool) for v in vs):
                types[k] = "int"
        return types


# ---------------------------------------------------------------------------
# Reading and checking definitions
# ---------------------------------------------------------------------------

def _as_list(v: Any) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


def _table(data: dict, name: str) -> dict:
    v = data.get(name, {})
    if not isinstance(v, dict):
        raise SweepError(f"[{name}] must be a table (a JSON object), got {type(v).__name__}")
    return v


def _input_values(where: str, v) -> list[float]:
    vals = _as_list(v)
    if not vals:
        raise SweepError(f"{where}: empty list")
    if len(vals) > MAX_GRID:
        raise SweepError(f"{where}: {len(vals)} values, more than {MAX_GRID}")
    return [_number(where, x) for x in vals]


def parse_spec(data: dict, base_dir: str | os.PathLike = ".") -> SweepSpec:
    """Build a :class:`SweepSpec` from the dict of a TOML/JSON sweep file; every structural
    problem is a :class:`SweepError` naming the section and key."""
    base_dir = Path(base_dir)
    if not isinstance(data, dict):
        raise SweepError(f"a sweep definition is a table (JSON object), got {type(data).__name__}")
    known = {"sweep", "parameters", "inputs", "experiments"}
    unknown = set(data) - known
    if unknown:
        raise SweepError(f"unknown sections {sorted(map(str, unknown))} (known: {sorted(known)})")
    spec = _sweep_section(_table(data, "sweep"))
    _parameters_section(spec, _table(data, "parameters"))
    combos = _inputs_section(_table(data, "inputs"))
    if combos:
        spec.inputs = combos
    exps = _table(data, "experiments")
    if exps:
        spec.experiments = _experiments_section(exps, base_dir, combos)
    spec.n_cases()  # the draws and the size of the case space, checked now
    return spec


def _sweep_section(s: dict) -> SweepSpec:
    """The ``[sweep]`` table: duration, communication step, samples, seed, chunks, timeout."""
    keys = {"duration", "comm_step", "samples", "seed", "chunk_size", "case_timeout", "stepping"}
    unknown = set(s) - keys
    if unknown:
        raise SweepError(f"[sweep]: unknown keys {sorted(map(str, unknown))} (known: {sorted(keys)})")
    duration = _number("[sweep] duration", s.get("duration", DEFAULT_DURATION), positive=True)
    if duration > MAX_DURATION:
        raise SweepError(f"[sweep] duration = {duration:g} s is more than {MAX_DURATION:g} s")
    comm_step = _number("[sweep] comm_step", s.get("comm_step", DEFAULT_COMM_STEP), positive=True)
    n_steps = duration / comm_step
    if n_steps > MAX_STEPS:
        raise SweepError(f"[sweep] duration / comm_step = {n_steps:.3g} steps, more than {MAX_STEPS}")
    if round(n_steps) < 1 or abs(n_steps - round(n_steps)) > 1e-9 * max(1.0, n_steps):
        raise SweepError("[sweep] duration must be a whole number of comm_step")
    stepping = s.get("stepping", "segments")
    if stepping not in STEPPINGS:
        raise SweepError(f"[sweep] stepping must be one of {STEPPINGS}, got {stepping!r}")
    return SweepSpec(
        samples=_integer("[sweep] samples", s.get("samples", 1), 1, MAX_SAMPLES),
        seed=_integer("[sweep] seed", s.get("seed", 0), 0, 2**63 - 1),
        duration=duration, comm_step=comm_step, stepping=stepping,
        chunk_size=check_chunk_size(s["chunk_size"], "[sweep] chunk_size") if "chunk_size" in s else None,
        case_timeout=(_number("[sweep] case_timeout", s["case_timeout"], positive=True)
                      if "case_timeout" in s else None),
    )


def _parameters_section(spec: SweepSpec, params: dict) -> None:
    """The ``[parameters]`` table into ``spec``: distributions, grids and fixed values."""
    for name, v in params.items():
        where = f"[parameters] {name}"
        if name in INPUTS:
            raise SweepError(f"{where}: {name!r} is not a parameter (put inputs under [inputs])")
        if isinstance(v, dict):
            spec.dists[name] = _check_dist(name, v)
        elif isinstance(v, (list, tuple)):
            if not v:
                raise SweepError(f"{where}: empty grid")
            if len(v) > MAX_GRID:
                raise SweepError(f"{where}: {len(v)} grid values, more than {MAX_GRID}")
            for x in v:
                if not isinstance(x, (bool, int, float)) or (isinstance(x, float) and not math.isfinite(x)):
                    raise SweepError(f"{where}: grid values must be finite numbers or booleans, got {x!r}")
            spec.grid[name] = list(v)
        elif isinstance(v, (bool, int, float)):
            if isinstance(v, float) and not math.isfinite(v):
                raise SweepError(f"{where} must be finite, got {v!r}")
            spec.fixed[name] = v
        else:
            raise SweepError(f"{where}: value must be a number, a boolean, a list or a distribution, got {v!r}")


def _inputs_section(inp: dict) -> list:
    """The ``[inputs]`` table: the input combinations ``(omega_L, omega_R, manoeuvre or None)``."""
    unknown = set(inp) - {"omega_L", "omega_R", "manoeuvres", "pairs"}
    if unknown:
        raise SweepError(f"[inputs]: unknown keys {sorted(map(str, unknown))}")
    combos: list[tuple[float, float, str | None]] = []
    if "omega_L" in inp or "omega_R" in inp:
        wl = _input_values("[inputs] omega_L", inp.get("omega_L", 0.0))
        wr = _input_values("[inputs] omega_R", inp.get("omega_R", 0.0))
        combos += [(a, b, None) for a in wl for b in wr]
    pairs = inp.get("pairs", [])
    if not isinstance(pairs, (list, tuple)):
        raise SweepError("[inputs] pairs must be a list of [omega_L, omega_R] pairs")
    for pair in pairs:
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise SweepError(f"[inputs] pairs must be [omega_L, omega_R] pairs, got {pair!r}")
        combos.append((_number("[inputs] pairs", pair[0]), _number("[inputs] pairs", pair[1]), None))
    for m in _as_list(inp.get("manoeuvres", [])):
        try:
            combos.append((*manoeuvre(m), m))
        except (KeyError, TypeError):
            raise SweepError(f"[inputs] unknown manoeuvre {m!r}; known: {manoeuvre_names()}") from None
    if len(combos) > MAX_GRID:
        raise SweepError(f"[inputs]: {len(combos)} input combinations, more than {MAX_GRID}")
    return combos


def _experiments_section(exps: dict, base_dir: Path, combos: list) -> list:
    """The ``[experiments]`` table: the experiments, loaded and planned."""
    unknown = set(exps) - {"files"}
    if unknown:
        raise SweepError(f"[experiments]: unknown keys {sorted(map(str, unknown))} (known: ['files'])")
    files = _as_list(exps.get("files", []))
    if not files:
        raise SweepError("[experiments] needs files = [...]")
    if not all(isinstance(f, str) and f for f in files):
        raise SweepError("[experiments] files must be file names (strings)")
    if combos:
        raise SweepError("a sweep over experiments takes its inputs from them: drop [inputs]")
    loaded = [load_experiment(base_dir / f) for f in files]
    names = [e.name for e in loaded]
    if len(set(names)) != len(names):
        raise SweepError(f"experiment names must be distinct: {names}")
    return [ExperimentRun.of(e) for e in loaded]


def read_definition(path: str | os.PathLike) -> dict:
    """The dict of a sweep file (``.json``, else TOML; UTF-8 with or without a byte-order mark,
    nested at most :data:`tvharness.textio.MAX_DEPTH` levels); a SweepError names the file
    (and the line and column of a syntax error)."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise SweepError(f"{path}: sweep definition not found")
    try:
        return textio.load_document(path, "sweep definition", "json" if path.suffix == ".json" else "toml")[0]
    except ExperimentError as e:
        raise SweepError(str(e)) from None


def load_spec(path: str | os.PathLike, fmu: str | os.PathLike | None = None, **overrides) -> SweepSpec:
    """Read and check a sweep file; with ``fmu``, also check it against the FMU's variables.
    ``overrides`` replace ``[sweep]`` keys (e.g. ``samples=10``) before the checks."""
    path = Path(path)
    data = read_definition(path)
    if overrides and isinstance(data, dict):
        sweep = data.get("sweep", {})
        data["sweep"] = {**(sweep if isinstance(sweep, dict) else {}), **overrides}
    try:
        spec = parse_spec(data, base_dir=path.parent)
    except SweepError as e:
        raise SweepError(f"{path}: {e}") from None
    spec.source = str(path)
    if fmu is not None:
        check_spec(spec, fmu, where=str(path))
    return spec


def check_spec(spec: SweepSpec, fmu, where: str = "sweep") -> None:
    """Check the definition against the FMU's own variables (names, types, declared ranges)."""
    try:
        d = read_description(fmu)
        known, allv = d.parameters, d.variables
    except Exception as e:  # noqa: BLE001 - not a zip, no modelDescription, ...
        raise SweepError(f"{fmu}: not a readable FMU ({type(e).__name__}: {e})") from None
    for n in INPUTS:
        if n not in allv or allv[n].causality != "input":
            raise SweepError(f"{fmu}: the FMU has no input {n!r}")

    def param(name: str):
        v = known.get(name)
        if v is None:
            raise SweepError(f"{where}: [parameters] {name}: the FMU has no parameter {name!r} "
                             f"(it has: {', '.join(known)})")
        return v

    def coerce(var, value, label):
        try:
            return var.coerce(value)
        except ValueError as e:
            raise SweepError(f"{where}: {label}: {e}") from None

    for name, value in spec.fixed.items():
        coerce(param(name), value, f"[parameters] {name}")
    for name, values in spec.grid.items():
        var = param(name)
        for value in values:
            coerce(var, value, f"[parameters] {name}")
    for name, d in spec.dists.items():
        var = param(name)
        if var.type != "Real":
            raise SweepError(f"{where}: [parameters] {name}: a distribution needs a Real parameter; "
                             f"{name} is {var.type} (use a grid)")
        lo = max(float(d.get("min", -math.inf)), -math.inf if var.min is None else var.min)
        hi = min(float(d.get("max", math.inf)), math.inf if var.max is None else var.max)
        tlo, thi = float(d.get("min", -math.inf)), float(d.get("max", math.inf))
        inside = _mass(d, lo, hi) / max(_mass(d, tlo, thi), 1e-300) if lo < hi else 0.0
        if inside < 1 - 1e-6:
            raise SweepError(f"{where}: [parameters] {name}: {1 - inside:.2g} of the draws would fall outside "
                             f"{name}'s declared range {var.range_text()}; truncate with min/max")
    for wl, wr, _ in spec.inputs:
        coerce(allv["omega_L"], wl, "[inputs] omega_L")
        coerce(allv["omega_R"], wr, "[inputs] omega_R")
    for e in spec.experiments:
        for k, v in e.params:
            coerce(param(k), v, f"experiment {e.name}: parameter {k}")

