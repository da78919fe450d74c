"""The fit: residuals, bounded least squares with multi-start (or a global stage), statistics.

Residuals (one per training run, signal and grid point): ``(model - measured) / scale *
sqrt(weight)`` (:data:`tvharness.calibrate.spec.SIGNALS` gives the scales), with the
heading compared as its change from the first grid point, and the motor currents
through the linear current model ``I = a0 + a1 |F_T|`` of each track, whose two
coefficients are fitted by linear least squares on all training runs at every
evaluation (variable projection). scipy's robust loss acts on these residuals with
``f_scale`` in scale units.

Free variables: the free parameters, in log space when their lower bound is > 0 (else
scaled to their range), and, with ``[time_offsets] mode = "fit"``, one input time
offset per training run (s). The Jacobian is by forward differences (``FD_STEP`` in
those variables), all of its simulations in one parallel batch.

Statistics at the best point: the covariance ``s^2 (J^T J)^-1`` of the unweighted
residuals (``s^2`` their mean square with ``m - n`` degrees of freedom), inflated by
the residuals' integrated autocorrelation (samples 0.1 s apart are not independent: the
effective number of samples is ``m / (1 + 2 sum rho_k)``); standard errors, 95 %
intervals, the correlation matrix, and identifiability warnings (|correlation| >
:data:`CORR_WARN`, a parameter at a bound, a singular J^T J).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .spec import SIGNALS

#: forward-difference step in the free variables (log space: 1 %; scaled: 1 % of the range)
FD_STEP = 1e-2
#: ... and for a time offset (s)
FD_STEP_OFFSET = 5e-3
#: the residual given to every point of a failed simulation (in scale units)
FAILED_RESIDUAL = 10.0
#: |correlation| above this: an identifiability warning
CORR_WARN = 0.95
#: the default solver's relative tolerance during the fit (unless [fixed] sets rtol): its error
#: (3e-6 rad/s in yaw on a 73-s run, against 1e-3 of a 1 % parameter step) is far below what the
#: forward differences resolve, and it is 1.6-2x faster than the FMU's 1e-6. The results in the
#: report and the parameter file are at the FMU's own tolerance.
FIT_RTOL = 1e-5


@dataclass
class Best:
    cost: float = math.inf
    z: np.ndarray | None = None
    current_model: tuple | None = None
    evaluations: int = 0


@dataclass
class FitResult:
    names: list                       # the free parameters (then the offsets "offset:<run>")
    theta: dict                       # fitted values (physical)
    theta0: dict                      # start values
    offsets: dict                     # run name -> fitted extra time offset (s); {} when fixed
    cost: float                       # robust cost at the best point
    cost0: float                      # at the start (first start)
    status: str                       # converged | not converged | interrupted | failed
    message: str
    starts: list = field(default_factory=list)   # per start: start and end point (theta), cost, status, nfev
    evaluations: int = 0
    simulations: int = 0
    failed_simulations: int = 0
    wall_s: float = 0.0
    current_model: tuple | None = None
    stats: dict = field(default_factory=dict)
    global_stage: dict = field(default_factory=dict)


class Problem:
    """The calibration problem on the training runs (see the module doc)."""

    def __init__(self, spec, train: list, evaluator, outputs):
        self.spec = spec
        self.train = train
        self.ev = evaluator
        self.outputs = outputs
        self.free = list(spec.free)
        self.fit_offsets = spec.offset_mode == "fit"
        n_off = len(train) if self.fit_offsets else 0
        self.names = [f.name for f in self.free] + [f"offset:{r.name}" for r in train][:n_off]
        lo, hi, z0 = [], [], []
        for f in self.free:
            if f.log:
                lo.append(math.log(f.lo)); hi.append(math.log(f.hi)); z0.append(math.log(f.start))  # noqa: E702
            else:
                lo.append(0.0); hi.append(1.0); z0.append((f.start - f.lo) / (f.hi - f.lo))  # noqa: E702
        for _ in range(n_off):
            lo.append(-spec.offset_max); hi.append(spec.offset_max); z0.append(0.0)  # noqa: E702
        self.zlo, self.zhi, self.z0 = np.array(lo), np.array(hi), np.array(z0)
        self.steps = np.array([FD_STEP] * len(self.free) + [FD_STEP_OFFSET] * n_off)
        self.best = Best()
        self.n_eval = 0
        self.weights = dict(spec.objective)

    # -- the variables -------------------------------------------------------
    def theta(self, z) -> dict:
        out = {}
        for f, v in zip(self.free, z):
            out[f.name] = float(math.exp(v)) if f.log else float(f.lo + v * (f.hi - f.lo))
        return out

    def offsets(self, z) -> dict:
        if not self.fit_offsets:
            return {}
        return {r.name: float(v) for r, v in zip(self.train, z[len(self.free):])}

    def run_params(self, run, theta: dict) -> dict:
        return {"rtol": FIT_RTOL, **run.params, **self.spec.fixed, **theta}

    def tasks(self, z, runs=None, outputs=None):
        runs = self.train if runs is None else runs
        th, off = self.theta(z), self.offsets(z)
        return [(k, self.run_params(r, th), off.get(r.name, 0.0)) for k, r in enumerate(runs)]

    # -- residuals -----------------------------------------------------------
    def residuals_of(self, sims, runs=None, current_model=None):
        """``(residual vector, current model, failed)`` for simulations of ``runs``
        (default: the training runs); ``current_model`` given: not refitted (held-out runs)."""
        runs = self.train if runs is None else runs
        failed = any(isinstance(s, str) for s in sims)
        parts = []
        cm = current_model
        if "currents" in self.weights and cm is None and not failed:
            cm = fit_current_model(runs, sims)
        for r, s in zip(runs, sims):
            for sig, w in self.weights.items():
                e = signal_error(r, s, sig, cm) if not isinstance(s, str) else None
                n = len(r.t) * (2 if sig == "currents" else 1)
                if e is None or not np.all(np.isfinite(e)):
                    parts.append(np.full(n, FAILED_RESIDUAL))
                    failed = True
                else:
                    parts.append(e * (math.sqrt(w) / SIGNALS[sig][0]))
        return np.concatenate(parts) if parts else np.zeros(0), cm, failed

    def robust_cost(self, res) -> float:
        return robust_cost(res, self.spec.loss, self.spec.f_scale)

    def _track(self, z, res, cm):
        c = self.robust_cost(res)
        self.n_eval += 1
        if c < self.best.cost:
            self.best = Best(c, np.array(z, float), cm, self.n_eval)
        return c

    def evaluate(self, zs) -> list:
        """Residual vectors at the points ``zs`` (one parallel batch of simulations)."""
        tasks = []
        for z in zs:
            tasks += self.tasks(z)
        sims = self.ev.run(tasks)
        out = []
        n = len(self.train)
        for i, z in enumerate(zs):
            res, cm, _ = self.residuals_of(sims[i * n:(i + 1) * n])
            self._track(z, res, cm)
            out.append(res)
        return out

    # scipy interface, with a cache so that jac(x) after fun(x) reuses fun's simulations
    def fun(self, z):
        key = tuple(np.round(z, 15))
        if getattr(self, "_last", (None,))[0] == key:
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


def signal_error(run, sim: dict, sig: str, current_model=None):
    """model - measured on the run's grid (None when the run does not have the signal)."""
    m = run.meas
    if sig == "yaw_rate" and "yaw_rate" in m:
        return sim["yaw_rate"] - m["yaw_rate"]
    if sig == "heading" and "heading" in m:
        return (sim["psi"] - sim["psi"][0]) - m["heading"]
    if sig in ("ax", "ay", "X", "Y") and sig in m:
        return sim[sig] - m[sig]
    if sig == "currents" and "current_L" in m and current_model is not None:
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


def robust_cost(res, loss: str, f_scale: float) -> float:
    """0.5 * sum rho((r / f_scale)^2) * f_scale^2, scipy's definition of the cost."""
    z = (np.asarray(res) / f_scale) ** 2
    if loss == "linear":
        rho = z
    elif loss == "soft_l1":
        rho = 2 * (np.sqrt(1 + z) - 1)
    elif loss == "huber":
        rho = np.where(z <= 1, z, 2 * np.sqrt(z) - 1)
    elif loss == "cauchy":
        rho = np.log1p(z)
    elif loss == "arctan":
        rho = np.arctan(z)
    else:  # pragma: no cover - checked by the spec
        raise ValueError(loss)
    return float(0.5 * f_scale ** 2 * np.sum(rho))


def start_points(problem: Problem, n: int, seed: int) -> list:
    """The definition's start, then ``n - 1`` uniform draws in the bounds (seeded)."""
    rng = np.random.default_rng(seed)
    pts = [problem.z0.copy()]
    for _ in range(n - 1):
        z = rng.uniform(problem.zlo, problem.zhi)
        if problem.fit_offsets:
            z[len(problem.free):] = 0.0  # offsets start at the files' values
        pts.append(z)
    return pts


def run_fit(problem: Problem, progress=None) -> FitResult:
    """Multi-start bounded least squares (and the global stage when asked). A
    KeyboardInterrupt ends it with status "interrupted" and the best point so far."""
    from scipy.optimize import differential_evolution, least_squares

    spec = problem.spec
    t0 = time.perf_counter()
    starts = []
    status, message = "failed", "no evaluation finished"
    glob = {}
    best_status = None
    cost0 = math.nan
    try:
        (r0,) = problem.evaluate([problem.z0])
        cost0 = problem.robust_cost(r0)
        points = start_points(problem, spec.starts, spec.seed)
        if spec.method == "global":
            n = len(problem.z0)
            de = differential_evolution(
                problem.cost_batch, list(zip(problem.zlo, problem.zhi)), popsize=spec.popsize,
                maxiter=spec.maxiter, seed=spec.seed, polish=False, vectorized=True, updating="deferred",
                init="latinhypercube", tol=1e-3)
            glob = {"cost": float(de.fun), "generations": int(de.nit), "evaluations": int(de.nfev),
                    "population": spec.popsize * n, "message": str(de.message)}
            points = [np.array(de.x)] + ([problem.z0.copy()] if spec.starts > 1 else [])
        for k, z0 in enumerate(points):
            if progress is not None:
                progress(f"start {k + 1}/{len(points)}")
            r = least_squares(problem.fun, z0, jac=problem.jac, bounds=(problem.zlo, problem.zhi),
                              loss=spec.loss, f_scale=spec.f_scale, max_nfev=spec.max_nfev, method="trf",
                              x_scale=1.0, xtol=1e-4, ftol=1e-4, gtol=1e-6)
            st = "converged" if r.status > 0 else "not converged"
            starts.append({"start": problem.theta(z0), "end": problem.theta(r.x), "end_offsets": problem.offsets(r.x),
                           "cost": float(r.cost), "status": st, "nfev": int(r.nfev), "message": str(r.message)})
            if best_status is None or r.cost <= min(s["cost"] for s in starts):
                best_status = (st, str(r.message))
        status, message = best_status if best_status else ("failed", "no start finished")
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted (Ctrl-C): the best point evaluated so far"
    b = problem.best
    if b.z is None:
        return FitResult(problem.names, {}, problem.theta(problem.z0), {}, math.inf, cost0, "failed",
                         message, starts, problem.n_eval, problem.ev.n_sims, problem.ev.n_failed,
                         time.perf_counter() - t0, None, {}, glob)
    if status != "interrupted" and starts:
        # the least-squares result is the best evaluated point up to the cache; keep the best
        message = f"{message} (best of {len(starts)} start(s))"
    if not math.isfinite(b.cost) or b.cost >= FAILED_RESIDUAL ** 2 * 0.25 * len(r0):
        status, message = "failed", "every evaluation failed (simulations refused; see the warnings)"
    return FitResult(problem.names, problem.theta(b.z), problem.theta(problem.z0), problem.offsets(b.z), b.cost,
                     cost0, status, message, starts, problem.n_eval, problem.ev.n_sims, problem.ev.n_failed,
                     time.perf_counter() - t0, b.current_model, {}, glob)


def statistics(problem: Problem, z, res, J) -> dict:
    """Standard errors, intervals, correlations and identifiability warnings at ``z``
    from the unweighted residuals ``res`` and their Jacobian ``J`` in the free variables."""
    n = len(z)
    m = len(res)
    # Jacobian in physical units: d res / d theta = d res / d z * d z / d theta
    scale = []
    for j in range(n):
        if j < len(problem.free):
            f = problem.free[j]
            th = math.exp(z[j]) if f.log else f.lo + z[j] * (f.hi - f.lo)
            scale.append(1.0 / th if f.log else 1.0 / (f.hi - f.lo))
        else:
            scale.append(1.0)
    Jp = J * np.array(scale)[None, :]
    dof = max(m - n, 1)
    s2 = float(res @ res) / dof
    infl = inflation(problem, res)
    warnings = []
    JtJ = Jp.T @ Jp
    try:
        cond = float(np.linalg.cond(JtJ))
        cov = np.linalg.inv(JtJ) * s2 * infl
        ok = np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0)
    except np.linalg.LinAlgError:
        cond, ok, cov = math.inf, False, np.full((n, n), np.nan)
    if not ok:
        warnings.append("J^T J is singular: at least one parameter has no effect on the residuals "
                        "(not identifiable from these runs and signals)")
        cov = np.full((n, n), np.nan)
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) if ok else np.full(n, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    names = problem.names
    for i in range(n):
        for j in range(i + 1, n):
            if ok and abs(corr[i, j]) > CORR_WARN:
                warnings.append(f"{names[i]} and {names[j]} are strongly correlated ({corr[i, j]:+.3f}): the runs "
                                "determine a combination of them, not each one (more varied runs, or fix one)")
    at_bound = []
    for j in range(n):
        if min(z[j] - problem.zlo[j], problem.zhi[j] - z[j]) < 1e-3 * (problem.zhi[j] - problem.zlo[j]):
            at_bound.append(names[j])
            warnings.append(f"{names[j]} is at its bound: its interval is not meaningful; the data would take "
                            "it further (widen the bound if that is physical, else the model misses something)")
    if ok and cond > 1e12:
        warnings.append(f"J^T J is nearly singular (condition number {cond:.2g}): the parameters are poorly "
                        "identifiable together")
    theta = problem.theta(z)
    vals = [theta[nm] if nm in theta else float(z[j]) for j, nm in enumerate(names)]
    # 95 % intervals: symmetric for parameters fitted on a linear scale (and offsets); for those
    # fitted in log space (lower bound > 0) symmetric in log: theta * exp(+-1.96 se / theta)
    ci = []
    for j, (v, s) in enumerate(zip(vals, se)):
        if not math.isfinite(s):
            ci.append((math.nan, math.nan))
        elif j < len(problem.free) and problem.free[j].log and v > 0:
            w = min(1.96 * s / v, 700.0)  # beyond e^700: not determined at all
            ci.append((v * math.exp(-w), v * math.exp(w)))
        else:
            ci.append((v - 1.96 * s, v + 1.96 * s))
    return {"names": list(names), "values": vals, "std_error": [float(x) for x in se], "ci95": ci,
            "correlation": [[float(x) for x in row] for row in corr], "condition_number": cond,
            "residual_rms": math.sqrt(float(res @ res) / max(m, 1)), "dof": dof,
            "autocorrelation_inflation": infl, "at_bound": at_bound, "warnings": warnings, "samples": m}


def inflation(problem: Problem, res) -> float:
    """1 + 2 sum of the residuals' autocorrelation (per run and signal, up to its first
    negative value), averaged: how many grid samples make one independent one."""
    vals = []
    i = 0
    for r in problem.train:
        for sig in problem.weights:
            n = len(r.t) * (2 if sig == "currents" else 1)
            seg = res[i:i + n]
            i += n
            if sig == "currents":
                segs = [seg[: n // 2], seg[n // 2:]]
            else:
                segs = [seg]
            for x in segs:
                x = x - x.mean()
                d = float(x @ x)
                if len(x) < 10 or d <= 0:
                    continue
                tau = 1.0
                for k in range(1, min(len(x) // 2, 200)):
                    rho = float(x[:-k] @ x[k:]) / d
                    if rho <= 0:
                        break
                    tau += 2 * rho
                vals.append(tau)
    return float(np.mean(vals)) if vals else 1.0
