"""The fit: bounded least squares with multi-start (or a global stage) on a :class:`Problem`.

The problem (free variables, residuals, priors, the robust loss, the Jacobian) is
:mod:`.problem`'s; the statistics at the best point (intervals from the profile likelihood,
identifiability) are :mod:`.stats`'. :func:`run_fit` runs the definition's starts;
:func:`local_fit` one local fit from a given point (the refits of :mod:`.stats`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .problem import (FAILED_RESIDUAL, FD_STEP, FD_STEP_OFFSET, FIT_RTOL, Best, Problem,  # noqa: F401 (re-exported)
                      fit_current_model, robust_cost, signal_error)


@dataclass
class FitResult:
    names: list                       # the free variables (parameters, then the offsets "offset:<run>")
    theta: dict                       # fitted values (physical), by variable key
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
    current_model: dict | None = None  # {terrain index: (a0, a1)}: the linear current model, when used
    stats: dict = field(default_factory=dict)
    global_stage: dict = field(default_factory=dict)
    identification: dict = field(default_factory=dict)   # tvharness.calibrate.stats.identify's account
    refits: list = field(default_factory=list)   # the local refits after the starts (tvharness.calibrate.identify)
    rates: dict = field(default_factory=dict)    # run name -> fitted clock rate of its inputs (s/s)

    def time_correction(self, run: str):
        """A run's fitted time correction as a task's offset: s, or (s, rate)."""
        d0 = self.offsets.get(run, 0.0)
        return (d0, self.rates[run]) if run in self.rates else d0
    z: np.ndarray | None = None       # the best point in the fit variables


def start_points(problem: Problem, n: int, seed: int) -> list:
    """The definition's start, then ``n - 1`` uniform draws in the bounds (seeded)."""
    rng = np.random.default_rng(seed)
    pts = [problem.z0.copy()]
    for _ in range(n - 1):
        z = rng.uniform(problem.zlo, problem.zhi)
        for j, v in enumerate(problem.vars):
            if v.is_offset:
                z[j] = 0.0  # offsets start at the files' values
        pts.append(z)
    return pts


def _least_squares(problem: Problem, z0, max_nfev: int):
    from scipy.optimize import least_squares

    spec = problem.spec
    return least_squares(problem.fun, z0, jac=problem.jac, bounds=(problem.zlo, problem.zhi),
                         loss=problem.loss(), f_scale=spec.f_scale, max_nfev=max_nfev, method="trf",
                         x_scale=1.0, xtol=1e-4, ftol=1e-4, gtol=1e-6)


def _start_row(problem: Problem, z0, r) -> dict:
    st = "converged" if r.status > 0 else "not converged"
    return {"start": problem.theta(z0), "end": problem.theta(r.x), "end_offsets": problem.offsets(r.x),
            "cost": float(problem.robust_cost(r.fun)), "status": st, "nfev": int(r.nfev), "message": str(r.message)}


def run_fit(problem: Problem, progress=None) -> FitResult:
    """Multi-start bounded least squares (and the global stage when asked). A
    KeyboardInterrupt ends it with status "interrupted" and the best point so far."""
    from scipy.optimize import differential_evolution

    spec = problem.spec
    t0 = time.perf_counter()
    starts = []
    status, message = "failed", "no evaluation finished"
    glob = {}
    best_status = None
    cost0 = math.nan
    r0 = np.zeros(1)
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
            r = _least_squares(problem, z0, spec.max_nfev)
            starts.append(_start_row(problem, z0, r))
            if best_status is None or starts[-1]["cost"] <= min(s["cost"] for s in starts):
                best_status = (starts[-1]["status"], str(r.message))
        status, message = best_status if best_status else ("failed", "no start finished")
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted (Ctrl-C): the best point evaluated so far"
    return _result(problem, status, message, starts, cost0, r0, glob, t0)


def _result(problem, status, message, starts, cost0, r0, glob, t0) -> FitResult:
    b = problem.best
    if b.z is None:
        return FitResult(problem.names, {}, problem.theta(problem.z0), {}, math.inf, cost0, "failed",
                         message, starts, problem.n_eval, problem.ev.n_sims, problem.ev.n_failed,
                         time.perf_counter() - t0, None, {}, glob)
    if status != "interrupted" and starts:
        # the least-squares result is the best evaluated point up to the cache; keep the best
        message = f"{message} (best of {len(starts)} start(s))" if len(starts) > 1 else message
    if not math.isfinite(b.cost) or b.cost >= FAILED_RESIDUAL ** 2 * 0.25 * max(problem.m_data, 1):
        status, message = "failed", "every evaluation failed (simulations refused; see the warnings)"
    return FitResult(problem.names, problem.theta(b.z), problem.theta(problem.z0), problem.offsets(b.z), b.cost,
                     cost0, status, message, starts, problem.n_eval, problem.ev.n_sims, problem.ev.n_failed,
                     time.perf_counter() - t0, b.current_model, {}, glob, z=np.array(b.z), rates=problem.rates(b.z))


def local_fit(problem: Problem, z0, max_nfev: int) -> FitResult:
    """One local least-squares fit from ``z0`` (a refit: after the prior's weight was estimated,
    or without the unidentified parameters). Interruptible like :func:`run_fit`."""
    t0 = time.perf_counter()
    status, message, starts = "failed", "no evaluation finished", []
    cost0, r0 = math.nan, np.zeros(1)
    try:
        (r0,) = problem.evaluate([np.asarray(z0, float)])
        cost0 = problem.robust_cost(r0)
        r = _least_squares(problem, np.asarray(z0, float), max_nfev)
        starts.append(_start_row(problem, z0, r))
        status, message = starts[-1]["status"], str(r.message)
    except KeyboardInterrupt:
        status, message = "interrupted", "interrupted (Ctrl-C): the best point evaluated so far"
    return _result(problem, status, message, starts, cost0, r0, {}, t0)
