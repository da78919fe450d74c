"""After the fit: the prior's weight, the intervals, the unidentified parameters (:mod:`.stats`).

:func:`refine` takes the problem and its fit and

1. with priors and ``[priors] weight = "estimate"``: estimates ``lambda`` at the best point and
   refits from there when it changed by more than :data:`.stats.LAMBDA_REFIT`;
2. computes the statistics (Wald) and the profile intervals (posterior and data alone);
3. fixes every parameter the data do not identify at its prior median, refits the others from
   the best point, and goes back to 2 until every remaining parameter is identified (or none is
   left).

It returns the final problem (without the fixed variables), the final fit, and the account of
every free parameter: identified (its value, Wald error, posterior and data-alone intervals, the
factor-3 target) or unidentified (where it was fixed, its data-alone interval when it was judged).
"""
from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .fit import FitResult, local_fit
from .problem import Best
from .stats import LAMBDA_REFIT, Curvature, fixed_value, judge, noise_weight, profiles, wald

#: a refit for the prior's new weight is skipped when it would gain less than this times lambda
NEGLIGIBLE = 0.1


@dataclass
class Refined:
    problem: object
    fit: FitResult
    params: dict = field(default_factory=dict)     # variable key -> account (see the module doc)
    rounds: list = field(default_factory=list)     # what each round did
    weight: dict = field(default_factory=dict)     # the prior's weight: used, estimated, refit
    interrupted: bool = False
    phases: list = field(default_factory=list)     # [{phase, wall_s, evaluations, simulations}]

    @contextmanager
    def phase(self, name: str, problem):
        """Time a phase (its wall time, residual evaluations and simulations)."""
        t0, e0, s0 = time.perf_counter(), problem.n_eval, problem.ev.n_sims
        try:
            yield
        finally:
            self.phases.append({"phase": name, "wall_s": round(time.perf_counter() - t0, 3),
                                "evaluations": problem.n_eval - e0, "simulations": problem.ev.n_sims - s0})

    @property
    def identified(self) -> list:
        return [k for k, a in self.params.items() if a["identified"]]

    def status(self) -> str:
        """converged | identified k of n | not converged | failed | interrupted."""
        st = self.fit.status
        if st != "converged":
            return st
        n, k = len(self.params), len(self.identified)
        return "converged" if k == n else f"identified {k} of {n}"


def _merge(prev: FitResult, new: FitResult, label: str) -> FitResult:
    """``new`` with ``prev``'s history (starts, counts, the first start cost)."""
    for s in new.starts:
        s["label"] = label
    new.refits = prev.refits + new.starts
    new.starts = prev.starts
    new.cost0 = prev.cost0
    new.global_stage = prev.global_stage
    new.wall_s = prev.wall_s + new.wall_s
    return new


def _predicted_gain(problem, res, J, ratio: float) -> float:
    """The cost decrease one Gauss-Newton step predicts when the prior's weight is multiplied by
    ``ratio`` at the point of ``res``, ``J``."""
    m = problem.m_data
    cur = Curvature.at(problem, res, J)
    H = cur.Hd + ratio * (cur.Jp.T @ cur.Jp)
    g = cur.gradient(problem, res, "data") + ratio * (cur.Jp.T @ res[m:])
    dz = np.linalg.lstsq(H, g, rcond=1e-12)[0]
    return 0.5 * float(g @ dz)


def reweight(problem, fit: FitResult, weight) -> tuple[FitResult, dict]:
    """Step 1 (see the module doc): ``(fit, account of the weight)``. The refit is skipped when one
    Gauss-Newton step of the re-weighted objective predicts a gain below :data:`NEGLIGIBLE` lambda
    (a twentieth of a 95 % interval's 1.92: the optimum does not move)."""
    acc = {"mode": weight, "used": problem.lam}
    if not problem.prior_idx or weight != "estimate" or fit.z is None:
        return fit, acc
    res = problem.fun(fit.z)
    nw = noise_weight(problem, res)
    lam = nw["lambda"]
    acc["estimated"] = lam
    if not lam > 0 or abs(math.log(lam / problem.lam)) <= math.log(LAMBDA_REFIT):
        return fit, acc
    gain = _predicted_gain(problem, res, problem.jac(fit.z), lam / problem.lam)
    problem.lam = lam
    problem.best, problem._last = Best(), (None, None)
    acc.update(used=lam, predicted_gain=gain, cost_before=fit.cost)
    if gain < NEGLIGIBLE * lam:
        (r,) = problem.evaluate([fit.z])  # the same simulations (cached): the cost at the new weight
        fit.cost = problem.robust_cost(r)
        fit.current_model = problem.best.current_model
        acc["refit"] = False
        return fit, acc
    new = local_fit(problem, fit.z, problem.spec.max_nfev)
    acc["refit"] = True
    return _merge(fit, new, f"refit with the prior's weight lambda = {lam:.3g}"), acc


def assess(problem, z, known: dict | None = None) -> tuple[dict, dict]:
    """Step 2: ``(statistics, {key: account})`` at ``z``. ``known``: earlier accounts whose
    data-alone intervals are kept (a later round: fixing a parameter leaves the others at least as
    well identified by the data, so only their posterior intervals are recomputed)."""
    known = known or {}
    res = problem.fun(z)
    J = problem.jac(z)
    nw = noise_weight(problem, res)
    lam = nw["lambda"] if nw["lambda"] > 0 else 1.0
    st = wald(problem, z, res, J, lam, nw["inflation"])
    st["s2"] = nw["s2"]
    st["prior_weight"] = problem.lam
    prof = profiles(problem, z, res, J, lam, modes=("post",) if known else ("post", "data"))
    acc = {}
    for j, v in enumerate(problem.vars):
        if v.is_offset:
            continue
        p = prof[v.key]
        data = p["data"] if "data" in p else (*known[v.key]["data_ci95"], *known[v.key]["data_ci95_ends"])
        a = judge(v, v.to_theta(z[j]), p["post"], data)
        a.update(value=v.to_theta(z[j]), std_error=st["std_error"][j], wald_ci95=list(st["wald_ci95"][j]),
                 at_bound=v.key in st["at_bound"])
        if v.prior is not None and not a["data_ci95"][0] <= v.prior.median <= a["data_ci95"][1]:
            a["prior_conflict"] = True  # the prior's median is a value the data alone exclude
        acc[v.key] = a
    st["ci95"] = [acc[k]["ci95"] if k in acc else list(c) for k, c in zip(st["names"], st["wald_ci95"])]
    return st, acc


def refine(problem, fit: FitResult, log=None) -> Refined:
    """Steps 1-3 (see the module doc). A KeyboardInterrupt stops it with what it has."""
    out = Refined(problem, fit)
    try:
        with out.phase("prior weight (and its refit)", problem):
            fit, out.weight = reweight(problem, fit, problem.spec.prior_weight)
        out.fit = fit
        fixed: dict = {}
        while fit.z is not None:
            with out.phase(f"statistics and profiles of {len(problem.free)} parameter(s)", problem):
                st, acc = assess(problem, fit.z, out.params)
            fit.stats = st
            bad = [j for j, v in enumerate(problem.vars) if v.key in acc and not acc[v.key]["identified"]]
            out.rounds.append({"free": [v.key for v in problem.free],
                               "unidentified": [problem.vars[j].key for j in bad]})
            for k, a in acc.items():
                out.params[k] = a
            if not bad:
                break
            values = {}
            for j in bad:
                v = problem.vars[j]
                val, where = fixed_value(v)
                values[j] = val
                fixed[v.key] = dict(out.params[v.key], identified=False, value=val, fixed_at=where,
                                    fit_value=v.to_theta(fit.z[j]))
                if log is not None:
                    clash = " (outside that interval: prior and data disagree)" if out.params[v.key].get(
                        "prior_conflict") else ""
                    log(f"calibrate: {v.key} is not identified by the data (95 % interval from the data alone "
                        f"{a_text(out.params[v.key])}): fixed at {where} {val:.4g}{clash}, refitting the others")
            smaller = problem.without(values)
            z = problem.project(fit.z, smaller)
            problem = smaller
            out.problem = problem
            if not any(not v.is_offset for v in problem.vars):
                fit = _fixed_fit(problem, fit, z)
                out.fit = fit
                break
            with out.phase("refit without " + ", ".join(fixed), problem):
                new = local_fit(problem, z, problem.spec.max_nfev)
            fit = _merge(fit, new, "refit without " + ", ".join(fixed))
            out.fit = fit
        out.params.update(fixed)
    except KeyboardInterrupt:
        out.interrupted = True
        out.fit.status, out.fit.message = "interrupted", "interrupted (Ctrl-C) during the statistics"
    out.problem = problem
    return out


def _fixed_fit(problem, fit: FitResult, z) -> FitResult:
    """Nothing left free (but offsets): the fit is the evaluation at the fixed values."""
    problem.best = Best()
    if len(z):
        new = local_fit(problem, z, problem.spec.max_nfev)
    else:
        (res,) = problem.evaluate([np.zeros(0)])
        new = FitResult([], {}, {}, {}, problem.robust_cost(res), fit.cost0, "converged",
                        "nothing identified: every parameter fixed", [], problem.n_eval, problem.ev.n_sims,
                        problem.ev.n_failed, 0.0, problem.best.current_model, {}, {}, z=np.zeros(0))
    new.stats = {"names": [], "values": [], "std_error": [], "ci95": [], "wald_ci95": [], "correlation": [],
                 "warnings": [], "at_bound": []}
    return _merge(fit, new, "every parameter fixed")


def a_text(a: dict) -> str:
    lo, hi = a["data_ci95"]
    return f"{lo:.3g} … {hi:.3g}"
