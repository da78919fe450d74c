"""The calibration problem: free variables, residuals, priors, the robust loss, the Jacobian.

Residuals (one per training run, signal and grid point): ``(model - measured) / scale *
sqrt(weight)`` (:data:`tvharness.calibrate.spec.SIGNALS` gives the scales), with the heading
compared as its change from the first grid point. The motor currents are the FMU's own
outputs ``current_L``, ``current_R`` when it has them; otherwise they go through the linear
current model ``I = a0 + a1 |F_T|`` of each track, whose two coefficients are fitted by linear
least squares on each terrain's training runs at every evaluation (variable projection).
Then one residual per free parameter with a prior (:mod:`.priors`), times ``sqrt(lambda)``
(the prior's weight against the data: see :mod:`.stats`). scipy's robust loss acts on the data
residuals with ``f_scale`` in scale units; the prior residuals stay quadratic (a callable loss:
:meth:`Problem.loss`), so the cost is ``robust data cost + lambda/2 sum prior^2``: the MAP.

Free variables (:class:`Var`): the free parameters, in log space when their lower bound is > 0
(else scaled to their range); in a multi-terrain calibration one per terrain for a terrain
parameter and one for a shared (vehicle) parameter; and, with ``[time_offsets] mode = "fit"``,
one input time offset per training run (s). The Jacobian is by forward differences
(:data:`FD_STEP` in those variables), its simulations in one parallel batch; a simulation whose
parameters and offset were simulated before is taken from a small cache, so that a column of a
terrain's parameter re-simulates only that terrain's runs and an offset's only its run.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .spec import SIGNALS

#: forward-difference step in the free variables (log space: 1 %; scaled: 1 % of the range)
FD_STEP = 1e-2
#: ... and for a time offset (s)
FD_STEP_OFFSET = 5e-3
#: ... and for a clock rate (s/s: 1e-4 moves the ends of a 60-s run by 3 ms)
FD_STEP_RATE = 1e-4
#: the residual given to every point of a failed simulation (in scale units)
FAILED_RESIDUAL = 10.0
#: the default solver's relative tolerance during the fit (unless [fixed] sets rtol): its error
#: (3e-6 rad/s in yaw on a 73-s run, against 1e-3 of a 1 % parameter step) is far below what the
#: forward differences resolve, and it is 1.6-2x faster than the FMU's 1e-6. The results in the
#: report and the parameter file are at the FMU's own tolerance.
FIT_RTOL = 1e-5
#: simulations kept per run (the current point, its Jacobian's, a profile's)
CACHE_PER_RUN = 48


@dataclass
class Var:
    """One free variable of the fit."""

    key: str                  # "mu_y" (shared or single terrain), "mu_y@ice", "offset:<run>", "rate:<run>"
    name: str                 # the FMU parameter ("" for an offset)
    group: int | None         # the terrain (index) it belongs to; None: every terrain
    lo: float
    hi: float
    start: float
    log: bool                 # fitted as ln(theta) (lo > 0), else as (theta - lo) / (hi - lo)
    prior: object = None      # a tvharness.calibrate.priors.Prior, or None (flat within the bounds)
    run: int | None = None    # an offset or rate: the training run (index)
    unit: str | None = None
    notes: list = field(default_factory=list)
    rate: bool = False        # a clock rate of the run's inputs (else, with run, an offset)

    @property
    def is_offset(self) -> bool:
        """A time-map variable of one run (an offset or a rate), not a parameter."""
        return self.run is not None

    def to_z(self, theta: float) -> float:
        if self.is_offset:
            return float(theta)
        return math.log(theta) if self.log else (theta - self.lo) / (self.hi - self.lo)

    def to_theta(self, z: float) -> float:
        if self.is_offset:
            return float(z)
        return float(math.exp(z)) if self.log else float(self.lo + z * (self.hi - self.lo))

    def zbounds(self) -> tuple[float, float]:
        if self.is_offset:
            return self.lo, self.hi
        return (math.log(self.lo), math.log(self.hi)) if self.log else (0.0, 1.0)

    def dtheta_dz(self, z: float) -> float:
        if self.is_offset:
            return 1.0
        return math.exp(z) if self.log else self.hi - self.lo


def rho(loss: str, z):
    """scipy's robust losses: (rho, rho', rho'') of z = (r / f_scale)^2."""
    z = np.asarray(z, float)
    if loss == "linear":
        return np.vstack([z, np.ones_like(z), np.zeros_like(z)])
    if loss == "soft_l1":
        t = 1 + z
        return np.vstack([2 * (t ** 0.5 - 1), t ** -0.5, -0.5 * t ** -1.5])
    if loss == "huber":
        big = z > 1
        zs = np.where(big, z, 1.0)
        return np.vstack([np.where(big, 2 * zs ** 0.5 - 1, z), np.where(big, zs ** -0.5, 1.0),
                          np.where(big, -0.5 * zs ** -1.5, 0.0)])
    if loss == "cauchy":
        return np.vstack([np.log1p(z), 1 / (1 + z), -1 / (1 + z) ** 2])
    if loss == "arctan":
        return np.vstack([np.arctan(z), 1 / (1 + z ** 2), -2 * z / (1 + z ** 2) ** 2])
    raise ValueError(loss)  # pragma: no cover - checked by the spec


def robust_cost(res, loss: str, f_scale: float, m_data: int | None = None) -> float:
    """scipy's cost ``0.5 * sum f_scale^2 rho((r / f_scale)^2)`` of the first ``m_data`` residuals
    (default: all) plus ``0.5 * sum r^2`` of the rest (the priors)."""
    res = np.asarray(res, float)
    m = len(res) if m_data is None else m_data
    z = (res[:m] / f_scale) ** 2
    return float(0.5 * f_scale ** 2 * np.sum(rho(loss, z)[0]) + 0.5 * float(res[m:] @ res[m:]))


def signal_error(run, sim: dict, sig: str, current_model=None):
    """model - measured on the run's grid (None when the run does not have the signal, or the
    currents have neither the FMU's outputs nor a current model)."""
    m = run.meas
    if sig == "yaw_rate" and "yaw_rate" in m:
        return sim["yaw_rate"] - m["yaw_rate"]
    if sig == "heading" and "heading" in m:
        return (sim["psi"] - sim["psi"][0]) - m["heading"]
    if sig in ("ax", "ay", "X", "Y") and sig in m:
        return sim[sig] - m[sig]
    if sig == "currents" and "current_L" in m:
        if "current_L" in sim:  # the FMU's own currents, as the run's log reads them (its currents.sense)
            il, ir = run.sensed(sim["current_L"], sim["current_R"])
            return np.concatenate([il - m["current_L"], ir - m["current_R"]])
        if current_model is not None:
            a0, a1 = current_model
            return np.concatenate([a0 + a1 * np.abs(sim["F_TL"]) - m["current_L"],
                                   a0 + a1 * np.abs(sim["F_TR"]) - m["current_R"]])
    return None


def fit_current_model(runs, sims) -> tuple | None:
    """(a0, a1) of I = a0 + a1 |F_T| by linear least squares over both tracks of every run
    that has currents (None without any)."""
    F, I = [], []
    for r, s in zip(runs, sims):
        if isinstance(s, str) or "current_L" not in r.meas:
            continue
        F += [np.abs(s["F_TL"]), np.abs(s["F_TR"])]
        I += [r.meas["current_L"], r.meas["current_R"]]
    if not F:
        return None
    F, I = np.concatenate(F), np.concatenate(I)
    if not (np.all(np.isfinite(F)) and np.ptp(F) > 0):
        return (float(np.mean(I)), 0.0)
    A = np.column_stack([np.ones_like(F), F])
    (a0, a1), *_ = np.linalg.lstsq(A, I, rcond=None)
    return float(a0), float(a1)


@dataclass
class Best:
    cost: float = math.inf
    z: np.ndarray | None = None
    current_model: dict | None = None   # {group: (a0, a1)} (the linear current model), or None
    evaluations: int = 0


class SimCache:
    """The last :data:`CACHE_PER_RUN` simulations of each run, by their parameters and offset."""

    def __init__(self):
        self.runs: dict = {}
        self.hits = 0

    @staticmethod
    def key(params: dict, offset):
        return (tuple(sorted(params.items())), offset)

    def get(self, k: int, key):
        d = self.runs.get(k)
        if d is not None and key in d:
            d.move_to_end(key)
            self.hits += 1
            return d[key]
        return None

    def put(self, k: int, key, sim) -> None:
        if isinstance(sim, str):
            return
        d = self.runs.setdefault(k, OrderedDict())
        d[key] = sim
        d.move_to_end(key)
        while len(d) > CACHE_PER_RUN:
            d.popitem(last=False)


class Problem:
    """The calibration problem on the training runs (see the module doc).

    ``train``: the training runs (CalRun), ``groups[k]`` the terrain of run k; ``vehicle``:
    each terrain's parameters that are neither free nor the run's own; ``variables``: the free
    :class:`Var` list; ``const``: per terrain, parameters held fixed beyond the definition's
    (the unidentified ones); ``lam``: the prior's weight."""

    def __init__(self, spec, train: list, groups: list, evaluator, outputs, variables: list,
                 vehicle: list | None = None, const: list | None = None, lam: float = 1.0, cache=None,
                 group_fixed: list | None = None):
        self.spec = spec
        self.train = train
        self.groups = list(groups)
        self.n_groups = (max(self.groups) + 1) if self.groups else 1
        self.ev = evaluator
        self.outputs = outputs
        self.vars = list(variables)
        self.vehicle = vehicle or [{} for _ in range(self.n_groups)]
        self.const = const or [{} for _ in range(self.n_groups)]
        self.group_fixed = group_fixed or [{} for _ in range(self.n_groups)]
        self.lam = float(lam)
        self.cache = cache if cache is not None else SimCache()
        self.names = [v.key for v in self.vars]
        self.fit_offsets = any(v.is_offset for v in self.vars)
        zb = [v.zbounds() for v in self.vars]
        self.zlo, self.zhi = np.array([b[0] for b in zb]), np.array([b[1] for b in zb])
        self.z0 = np.array([v.to_z(v.start) for v in self.vars])
        self.steps = np.array([(FD_STEP_RATE if v.rate else FD_STEP_OFFSET) if v.is_offset else FD_STEP
                               for v in self.vars])
        self.prior_idx = [j for j, v in enumerate(self.vars) if v.prior is not None]
        self.best = Best()
        self.n_eval = 0
        self.weights = dict(spec.objective)
        self.own_currents = all(o in outputs for o in ("current_L", "current_R"))
        self.m_data = sum(len(r.t) * (2 if s == "currents" else 1) for r in train for s in self.weights)
        self._last = (None, None)

    # -- the variables -------------------------------------------------------
    @property
    def free(self) -> list:
        """The free parameters' variables (not the offsets)."""
        return [v for v in self.vars if not v.is_offset]

    def theta(self, z) -> dict:
        """``{key: value}`` of the free parameters (physical units)."""
        return {v.key: v.to_theta(x) for v, x in zip(self.vars, z) if not v.is_offset}

    def group_theta(self, z, g: int) -> dict:
        """``{parameter: value}`` of terrain ``g``'s free parameters."""
        return {v.name: v.to_theta(x) for v, x in zip(self.vars, z)
                if not v.is_offset and (v.group is None or v.group == g)}

    def offsets(self, z) -> dict:
        return {self.train[v.run].name: float(x) for v, x in zip(self.vars, z) if v.is_offset and not v.rate}

    def rates(self, z) -> dict:
        return {self.train[v.run].name: float(x) for v, x in zip(self.vars, z) if v.rate}

    def run_params(self, k: int, z) -> dict:
        g = self.groups[k]
        return {"rtol": FIT_RTOL, **self.train[k].params, **self.vehicle[g], **self.spec.fixed,
                **self.group_fixed[g], **self.const[g], **self.group_theta(z, g)}

    def run_offset(self, k: int, z):
        """Run k's fitted time correction: an offset (s), or (offset, rate) when its clock has a rate."""
        d0, d1, has = 0.0, 0.0, False
        for v, x in zip(self.vars, z):
            if v.run == k:
                if v.rate:
                    d1, has = float(x), True
                else:
                    d0 = float(x)
        return (d0, d1) if has else d0

    # -- residuals -----------------------------------------------------------
    def prior_residuals(self, z) -> np.ndarray:
        s = math.sqrt(self.lam)
        return np.array([s * self.vars[j].prior.residual(self.vars[j].to_theta(z[j])) for j in self.prior_idx])

    def data_residuals(self, sims, runs=None, current_model=None, groups=None):
        """``(residual vector, current models {group: (a0, a1)} or None, failed)`` for simulations
        of ``runs`` (default: the training runs); ``current_model`` given: not refitted."""
        runs = self.train if runs is None else runs
        groups = self.groups if groups is None else groups
        failed = any(isinstance(s, str) for s in sims)
        cm = current_model
        if "currents" in self.weights and cm is None and not self.own_currents and not failed:
            cm = {g: fit_current_model([r for r, gg in zip(runs, groups) if gg == g],
                                       [s for s, gg in zip(sims, groups) if gg == g]) for g in set(groups)}
        parts = []
        for r, s, g in zip(runs, sims, groups):
            for sig, w in self.weights.items():
                e = signal_error(r, s, sig, (cm or {}).get(g)) if not isinstance(s, str) else None
                n = len(r.t) * (2 if sig == "currents" else 1)
                if e is None or not np.all(np.isfinite(e)):
                    parts.append(np.full(n, FAILED_RESIDUAL))
                    failed = True
                else:
                    parts.append(e * (math.sqrt(w) / SIGNALS[sig][0]))
        return (np.concatenate(parts) if parts else np.zeros(0)), cm, failed

    def residuals_of(self, sims, z):
        """The full residual vector (data, then priors) of the training runs' ``sims`` at ``z``."""
        res, cm, failed = self.data_residuals(sims)
        return np.concatenate([res, self.prior_residuals(z)]), cm, failed

    def robust_cost(self, res) -> float:
        return robust_cost(res, self.spec.loss, self.spec.f_scale, self.m_data)

    def data_cost(self, res) -> float:
        return robust_cost(np.asarray(res)[:self.m_data], self.spec.loss, self.spec.f_scale)

    def loss(self):
        """The loss for scipy's least_squares: the definition's robust loss by name when there is
        no prior, else a callable that applies it to the data residuals only."""
        if not self.prior_idx:
            return self.spec.loss
        m, name = self.m_data, self.spec.loss

        def fn(z):
            out = np.empty((3, len(z)))
            out[:, :m] = rho(name, z[:m])
            out[0, m:], out[1, m:], out[2, m:] = z[m:], 1.0, 0.0
            return out
        return fn

    def _track(self, z, res, cm):
        c = self.robust_cost(res)
        self.n_eval += 1
        if c < self.best.cost:
            self.best = Best(c, np.array(z, float), cm, self.n_eval)
        return c

    def simulate(self, zs) -> list:
        """The training runs' simulations at each point of ``zs`` (one parallel batch of those the
        cache does not have)."""
        tasks, where, out, pending = [], [], [], {}
        for z in zs:
            row = []
            for k in range(len(self.train)):
                p, o = self.run_params(k, z), self.run_offset(k, z)
                key = SimCache.key(p, o)
                hit = self.cache.get(k, key)
                if hit is None:
                    if (k, key) not in pending:
                        pending[(k, key)] = len(tasks)
                        tasks.append((k, p, o))
                    where.append((len(out), k, pending[(k, key)]))
                row.append(hit)
            out.append(row)
        if tasks:
            sims = self.ev.run(tasks)
            for (k, key), t in pending.items():
                self.cache.put(k, key, sims[t])
            for i, k, t in where:
                out[i][k] = sims[t]
        return out

    def evaluate(self, zs) -> list:
        """Residual vectors at the points ``zs``."""
        out = []
        for z, sims in zip(zs, self.simulate(zs)):
            res, cm, _ = self.residuals_of(sims, z)
            self._track(z, res, cm)
            out.append(res)
        return out

    # scipy interface, with a cache so that jac(x) after fun(x) reuses fun's simulations
    def fun(self, z):
        key = tuple(np.round(z, 15))
        if self._last[0] == key:
            return self._last[1]
        (res,) = self.evaluate([z])
        self._last = (key, res)
        return res

    def jac_points(self, z):
        pts = []
        for j in range(len(z)):
            h = self.steps[j]
            zj = np.array(z, float)
            zj[j] = zj[j] + h if zj[j] + h <= self.zhi[j] else zj[j] - h
            pts.append(zj)
        return pts

    def jac(self, z):
        f0 = self.fun(z)
        pts = self.jac_points(z)
        fs = self.evaluate(pts)
        J = np.empty((len(f0), len(z)))
        for j, (zj, fj) in enumerate(zip(pts, fs)):
            J[:, j] = (fj - f0) / (zj[j] - z[j])
        return J

    def cost_batch(self, Z):
        """Robust costs of the columns of ``Z`` (shape (n, S)): differential evolution's
        vectorised objective, one parallel batch."""
        Z = np.atleast_2d(Z)
        if Z.shape[0] != len(self.z0):
            Z = Z.T
        zs = [Z[:, i] for i in range(Z.shape[1])]
        return np.array([self.robust_cost(r) for r in self.evaluate(zs)])

    def segments(self):
        """``[(run index, signal, slice)]`` of the data residuals."""
        out, i = [], 0
        for k, r in enumerate(self.train):
            for sig in self.weights:
                n = len(r.t) * (2 if sig == "currents" else 1)
                out.append((k, sig, slice(i, i + n)))
                i += n
        return out

    def without(self, fixed: dict) -> "Problem":
        """The same problem with the variables ``fixed`` ({index: value}) held at those values
        (the evaluator, the cache and the counts shared)."""
        const = [dict(c) for c in self.const]
        for j, val in fixed.items():
            v = self.vars[j]
            for g in (range(self.n_groups) if v.group is None else [v.group]):
                const[g][v.name] = float(val)
        keep = [v for j, v in enumerate(self.vars) if j not in fixed]
        p = Problem(self.spec, self.train, self.groups, self.ev, self.outputs, keep, self.vehicle, const,
                    self.lam, self.cache, self.group_fixed)
        p.n_eval = self.n_eval
        return p

    def project(self, z, other: "Problem") -> np.ndarray:
        """``z`` of this problem as a point of ``other`` (a problem with a subset of its variables)."""
        at = {v.key: x for v, x in zip(self.vars, z)}
        return np.array([at[v.key] for v in other.vars])
