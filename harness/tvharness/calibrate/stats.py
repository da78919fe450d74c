"""Statistics at the best point: the likelihood's scale, intervals, identifiability.

**The likelihood's scale.** The objective is ``O = C_data + lambda/2 sum p^2`` (robust data cost
in scale units, prior residuals ``p``). The data residuals are not independent (samples 0.1 s
apart; the residuals' integrated autocorrelation ``tau`` says how many make one independent
sample) and their noise level is not the scale unit: ``-log L = C_data / lambda`` with
``lambda = s^2 tau`` (``s^2`` the residuals' mean square, ``m - n`` degrees of freedom). So
``O / lambda`` is the negative log posterior, and a prior weighs as it should against the data's
effective sample count only if the fit weights it with that ``lambda``: with ``[priors] weight =
"estimate"`` (the default) the first fit runs with ``lambda = 1``, then ``lambda`` is estimated at
its end and the fit redone from there when it differs by more than :data:`LAMBDA_REFIT` (a
number given in the definition is used as it is).

**Intervals: the profile likelihood.** For each free parameter (offsets: the Wald interval
only), the 95 % interval is where the profile of ``O / lambda`` rises by ``chi2_1(0.95) / 2 =
1.92`` above its minimum, walked on both sides in the parameter's fit variable (log or scaled)
from the Wald half-width, doubling until the rise passes 1.92 or the bound is reached (the
interval then ends at the bound: clipped), and interpolated in ``sqrt(rise)`` (exact for a
quadratic profile) with one refinement point. At each point the other variables (nuisance) start
on the linear trace of the conditional optimum and get one chord Gauss-Newton step (the optimum's
Jacobian with the point's residuals); in a multi-terrain calibration a terrain parameter's
nuisance is its terrain's variables, the shared ones held at the optimum. Why a profile, not a
bootstrap: 2-3 runs per terrain leave a bootstrap over runs a handful of distinct resamples, each
a whole refit; the profile costs a few evaluations per parameter and follows the nonlinearity
(bounds, saturation) that made the Wald intervals of the issue span 200 decades. The nuisance
step being approximate, the profile lies on or above the exact one: the interval is at most as
wide as the exact profile's.

**Identifiability** is the data's: the same profile without the prior term (the likelihood
alone), around the data's own conditional optimum. A parameter whose data-alone interval is
wider than a factor :data:`UNIDENTIFIED_FACTOR` (upper / lower; for a parameter that can reach 0,
an interval reaching 0), or that reaches both its bounds, is unidentified: fixed at its prior
median (its start without a prior)
and the fit redone without it (:func:`unidentified`). The reported interval of an identified
parameter is the posterior's (prior and data); :data:`TARGET_FACTOR` is the issue's target for it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .priors import Z95

#: chi2 with one degree of freedom at 0.95, halved: the rise of -log L at a 95 % interval's end
HALF_CHI2_95 = 1.920729410347062
#: a data-alone 95 % interval wider than this factor (upper / lower): unidentified
UNIDENTIFIED_FACTOR = 10.0
#: the issue's target: every fitted parameter's 95 % interval within this factor of its value
TARGET_FACTOR = 3.0
#: the prior's weight is re-estimated and the fit redone when lambda changes by more than this factor
LAMBDA_REFIT = 1.5
#: |correlation| above this: an identifiability warning
CORR_WARN = 0.95
#: expansion steps of a profile (multiples of its Wald half-width: 1, 2, 4, ...)
PROFILE_STEPS = 7


def inflation(problem, res) -> float:
    """1 + 2 sum of the residuals' autocorrelation (per run and signal, up to its first
    negative value), averaged: how many grid samples make one independent one."""
    vals = []
    for _, sig, sl in problem.segments():
        seg = res[sl]
        n = len(seg)
        for x in ([seg[: n // 2], seg[n // 2:]] if sig == "currents" else [seg]):
            x = x - x.mean()
            d = float(x @ x)
            if len(x) < 10 or d <= 0:
                continue
            tau = 1.0
            for k in range(1, min(len(x) // 2, 200)):
                r = float(x[:-k] @ x[k:]) / d
                if r <= 0:
                    break
                tau += 2 * r
            vals.append(tau)
    return float(np.mean(vals)) if vals else 1.0


def noise_weight(problem, res) -> dict:
    """``lambda = s^2 tau`` at the residuals ``res`` (see the module doc)."""
    r = np.asarray(res[:problem.m_data])
    n = len(problem.vars)
    s2 = float(r @ r) / max(len(r) - n, 1)
    tau = inflation(problem, r)
    return {"lambda": s2 * tau, "s2": s2, "inflation": tau, "dof": max(len(r) - n, 1)}


def _weights(problem, res) -> np.ndarray:
    """IRLS weights rho'((r / f_scale)^2) of the data residuals."""
    from .problem import rho

    z = (np.asarray(res[:problem.m_data]) / problem.spec.f_scale) ** 2
    return rho(problem.spec.loss, z)[1]


@dataclass
class Curvature:
    """Gauss-Newton Hessians of O at a point, in the fit variables: posterior and data alone."""

    Jd: np.ndarray        # data rows of the Jacobian
    Jp: np.ndarray        # prior rows (already times sqrt(lambda))
    W: np.ndarray         # IRLS weights of the data rows
    H: np.ndarray         # Jd^T W Jd + Jp^T Jp
    Hd: np.ndarray        # Jd^T W Jd

    @classmethod
    def at(cls, problem, res, J):
        m = problem.m_data
        Jd, Jp = J[:m], J[m:]
        W = _weights(problem, res)
        Hd = Jd.T @ (W[:, None] * Jd)
        return cls(Jd, Jp, W, Hd + Jp.T @ Jp, Hd)

    def gradient(self, problem, res, mode: str) -> np.ndarray:
        """dO/dz with the point's residuals and this Jacobian (data alone: mode "data")."""
        m = problem.m_data
        g = self.Jd.T @ (_weights(problem, res) * res[:m])
        if mode == "post" and len(res) > m:
            g = g + self.Jp.T @ res[m:]
        return g


def wald(problem, z, res, J, lam: float, tau: float) -> dict:
    """Standard errors, Wald intervals, the correlation matrix and the warnings at ``z``."""
    n = len(z)
    cur = Curvature.at(problem, res, J)
    warnings = []
    cond, cov_z, ok = _covariance(cur.H, lam)
    if not ok:
        warnings.append("J^T J is singular: at least one parameter has no effect on the residuals "
                        "(not identifiable from these runs and signals; its Wald error is not given)")
    dt = np.array([v.dtheta_dz(x) for v, x in zip(problem.vars, z)])
    cov = cov_z * np.outer(dt, dt)
    se = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    names = problem.names
    for i in range(n):
        for j in range(i + 1, n):
            if math.isfinite(corr[i, j]) and abs(corr[i, j]) > CORR_WARN:
                warnings.append(f"{names[i]} and {names[j]} are strongly correlated ({corr[i, j]:+.3f}): the runs "
                                "determine a combination of them, not each one (more varied runs, or fix one)")
    at_bound = [names[j] for j in range(n)
                if min(z[j] - problem.zlo[j], problem.zhi[j] - z[j]) < 1e-3 * (problem.zhi[j] - problem.zlo[j])]
    for nm in at_bound:
        warnings.append(f"{nm} is at its bound: the data would take it further (widen the bound if that is "
                        "physical, else the model misses something)")
    if ok and cond > 1e12:  # noqa: SIM102
        warnings.append(f"J^T J is nearly singular (condition number {cond:.2g}): the parameters are poorly "
                        "identifiable together")
    vals = [v.to_theta(x) for v, x in zip(problem.vars, z)]
    ci = []
    for v, x, s, sz in zip(problem.vars, vals, se, np.sqrt(np.clip(np.diag(cov_z), 0, None))):
        if not math.isfinite(s):
            ci.append((math.nan, math.nan))
        elif v.log and not v.is_offset:
            w = min(Z95 * float(sz), 700.0)  # symmetric in log space
            ci.append((x * math.exp(-w), x * math.exp(w)))
        else:
            ci.append((x - Z95 * s, x + Z95 * s))
    m = problem.m_data
    return {"names": list(names), "values": vals, "std_error": [float(x) for x in se], "wald_ci95": ci,
            "correlation": [[float(x) for x in row] for row in corr], "condition_number": cond,
            "residual_rms": math.sqrt(float(res[:m] @ res[:m]) / max(m, 1)), "dof": max(m - n, 1),
            "autocorrelation_inflation": tau, "lambda": lam, "at_bound": at_bound, "warnings": warnings,
            "samples": m}


def _covariance(H, lam: float):
    """``(condition number, lam H^-1, invertible)``; a singular H: the variables with (almost) no
    information left out (their rows NaN) and the rest inverted."""
    n = len(H)
    try:
        cond = float(np.linalg.cond(H))
        cov = lam * np.linalg.inv(H)
        if np.all(np.isfinite(cov)) and np.all(np.diag(cov) > 0) and cond < 1e15:
            return cond, cov, True
    except np.linalg.LinAlgError:
        cond = math.inf
    d = np.diag(H)
    keep = np.where(d > 1e-10 * max(float(d.max()) if n else 0.0, 1e-300))[0]
    cov = np.full((n, n), np.nan)
    if len(keep):
        try:
            sub = lam * np.linalg.inv(H[np.ix_(keep, keep)])
            if np.all(np.isfinite(sub)):
                cov[np.ix_(keep, keep)] = sub
        except np.linalg.LinAlgError:
            pass
    return cond, cov, False


@dataclass
class Walker:
    """One side of one parameter's profile (see the module doc)."""

    j: int
    side: int                 # -1 or +1
    mode: str                 # "post" (prior and data) or "data" (the data alone)
    N: np.ndarray             # the nuisance variables
    slope: np.ndarray         # the linear trace: d z_N / d z_j
    unit: float               # the Wald half-width in z_j
    limit: float              # the bound, as a signed step from the optimum
    ref: float = math.nan     # the profile's minimum (the cost it rises from)
    centre: np.ndarray | None = None  # the nuisance at the optimum (data alone: its own optimum)
    pts: list = field(default_factory=list)   # [(step, rise)]
    state: str = "open"       # open | refine | crossed | bound | open-ended
    k: int = 0

    def next_step(self) -> float:
        if self.state == "refine":
            (da, ya), (db, yb) = self.bracket()
            return _interp(da, ya, db, yb, self.threshold)
        s = self.side * self.unit * 2.0 ** self.k
        return max(s, self.limit) if self.side < 0 else min(s, self.limit)

    def bracket(self):
        pts = sorted([(0.0, 0.0)] + self.pts, key=lambda p: abs(p[0]))
        below = [p for p in pts if p[1] < self.threshold]
        above = [p for p in pts if p[1] >= self.threshold]
        a = max(below, key=lambda p: abs(p[0]))
        b = min([p for p in above if abs(p[0]) > abs(a[0])] or above, key=lambda p: abs(p[0]))
        return a, b

    threshold: float = HALF_CHI2_95

    def take(self, step: float, rise: float) -> None:
        self.pts.append((step, max(rise, 0.0)))
        if self.state == "refine":
            self.state = "crossed"
        elif rise >= self.threshold:
            self.state = "refine" if rise > 4 * self.threshold or self.k > 0 else "crossed"
        elif step == self.limit:
            self.state = "bound"
        else:
            self.k += 1
            if self.k >= PROFILE_STEPS:
                self.state = "open-ended"

    def end(self) -> tuple[float, str]:
        """(signed step of the interval's end, how it ended)."""
        if self.state in ("bound", "open-ended"):
            return (self.limit if self.state == "bound" else max(self.pts, key=lambda p: abs(p[0]))[0]), self.state
        (da, ya), (db, yb) = self.bracket()
        return _interp(da, ya, db, yb, self.threshold), "profile"


def _interp(da, ya, db, yb, t) -> float:
    """The step where sqrt(rise) reaches sqrt(t), linear between two points (exact for a quadratic)."""
    sa, sb = math.sqrt(max(ya, 0.0)), math.sqrt(max(yb, 0.0))
    if sb <= sa:
        return db
    return da + (db - da) * (math.sqrt(t) - sa) / (sb - sa)


def nuisance(problem, j: int) -> np.ndarray:
    """The variables re-optimised in variable j's profile (see the module doc)."""
    vj = problem.vars[j]
    idx = []
    for i, v in enumerate(problem.vars):
        if i == j:
            continue
        if vj.group is None or problem.n_groups == 1:
            idx.append(i)
        elif v.is_offset:
            if problem.groups[v.run] == vj.group:
                idx.append(i)
        elif v.group == vj.group:
            idx.append(i)
    return np.array(idx, dtype=int)


def _solve(A, b) -> np.ndarray:
    if A.size == 0:
        return np.zeros(0)
    return np.linalg.lstsq(A, b, rcond=1e-12)[0]


def _walkers(problem, z, cur: Curvature, lam: float, modes) -> list:
    out = []
    for j, v in enumerate(problem.vars):
        if v.is_offset:
            continue
        N = nuisance(problem, j)
        for mode in modes:
            H = cur.H if mode == "post" else cur.Hd
            slope = -_solve(H[np.ix_(N, N)], H[N, j]) if len(N) else np.zeros(0)
            schur = H[j, j] + (H[j, N] @ slope if len(N) else 0.0)
            span = problem.zhi[j] - problem.zlo[j]
            unit = Z95 * math.sqrt(lam / schur) if schur > 0 else span
            unit = min(max(unit, 1e-3 * span), span)
            for side in (-1, 1):
                lim = (problem.zlo[j] if side < 0 else problem.zhi[j]) - z[j]
                out.append(Walker(j, side, mode, N, slope, unit, lim, threshold=HALF_CHI2_95 * lam))
    return out


def _point(problem, z, w: Walker, step: float) -> np.ndarray:
    p = np.array(z, float)
    p[w.j] = z[w.j] + step
    if len(w.N):
        p[w.N] = w.centre + w.slope * step
    return np.clip(p, problem.zlo, problem.zhi)


def _chord(problem, cur: Curvature, p, res, w: Walker) -> np.ndarray:
    if not len(w.N):
        return p
    H = cur.H if w.mode == "post" else cur.Hd
    g = cur.gradient(problem, res, w.mode)
    q = np.array(p, float)
    q[w.N] = p[w.N] - _solve(H[np.ix_(w.N, w.N)], g[w.N])
    return np.clip(q, problem.zlo, problem.zhi)


def _cost(problem, res, mode) -> float:
    return problem.robust_cost(res) if mode == "post" else problem.data_cost(res)


def profiles(problem, z, res, J, lam: float, modes=("post", "data")) -> dict:
    """``{variable key: {mode: (lo, hi, lo_how, hi_how)}}``: the profile intervals (physical units)
    of every free parameter (see the module doc). Longer than 80 lines because the rounds of all
    the walkers (both sides, both modes, every parameter) share each parallel batch."""
    z = np.asarray(z, float)
    cur = Curvature.at(problem, res, J)
    walkers = _walkers(problem, z, cur, lam, modes)
    c_post, c_data = problem.robust_cost(res), problem.data_cost(res)
    # data alone: the nuisance's own conditional optimum at z_j (one chord step from z), per parameter
    centres = {}
    data_js = sorted({w.j for w in walkers if w.mode == "data"})
    if data_js:
        pts = []
        for j in data_js:
            w0 = next(w for w in walkers if w.j == j and w.mode == "data")
            w0.centre = z[w0.N]
            pts.append(_chord(problem, cur, z, res, w0))
        for j, p, r in zip(data_js, pts, problem.evaluate(pts)):
            cd = problem.data_cost(r)
            centres[j] = (p, cd) if cd < c_data else (z, c_data)
    for w in walkers:
        if w.mode == "post":
            w.centre, w.ref = z[w.N], c_post
        else:
            p, cd = centres[w.j]
            w.centre, w.ref = p[w.N], cd
    while True:
        active = [w for w in walkers if w.state in ("open", "refine")]
        if not active:
            break
        steps = [w.next_step() for w in active]
        base = [_point(problem, z, w, s) for w, s in zip(active, steps)]
        rb = problem.evaluate(base)
        corr = [_chord(problem, cur, p, r, w) for w, p, r in zip(active, base, rb)]
        rc = problem.evaluate(corr)
        for w, s, r1, r2 in zip(active, steps, rb, rc):
            c = min(_cost(problem, r1, w.mode), _cost(problem, r2, w.mode))
            if c < w.ref:  # a lower point than the reference: the profile's minimum moves there
                w.ref = c
            w.take(s, c - w.ref)
    out: dict = {}
    for w in walkers:
        v = problem.vars[w.j]
        step, how = w.end()
        zz = min(max(z[w.j] + step, problem.zlo[w.j]), problem.zhi[w.j])
        d = out.setdefault(v.key, {}).setdefault(w.mode, [math.nan, math.nan, "", ""])
        d[0 if w.side < 0 else 1] = v.to_theta(zz)
        d[2 if w.side < 0 else 3] = how
    return {k: {m: tuple(x) for m, x in d.items()} for k, d in out.items()}


def judge(var, value: float, post: tuple, data: tuple) -> dict:
    """One parameter's account: its intervals, identified or not, the factor-3 target."""
    lo_d, hi_d = data[0], data[1]
    # the data exclude no value of the bounds (both ends at a bound): not identified whatever the bounds'
    # ratio (hard bounds [0.5, 2] x an estimate are a factor 4 apart)
    unbounded = data[2] in ("bound", "open-ended") and data[3] in ("bound", "open-ended")
    if var.lo >= 0 or var.log:
        ratio = hi_d / lo_d if lo_d > 0 else math.inf
        unidentified = not ratio <= UNIDENTIFIED_FACTOR or unbounded
    else:  # a signed parameter: unidentified when its data-alone interval spans both bounds
        ratio = math.nan
        unidentified = unbounded
    lo_p, hi_p = post[0], post[1]
    within = bool(lo_p > 0 and value / lo_p <= TARGET_FACTOR and hi_p / value <= TARGET_FACTOR) if value > 0 else False
    return {"ci95": [lo_p, hi_p], "ci95_ends": [post[2], post[3]], "data_ci95": [lo_d, hi_d],
            "data_ci95_ends": [data[2], data[3]], "data_ratio": ratio, "identified": not unidentified,
            "within_factor_3": within}


def fixed_value(var) -> tuple[float, str]:
    """Where an unidentified parameter is fixed: its prior median (inside the bounds), else its start."""
    if var.prior is not None:
        return min(max(var.prior.median, var.lo), var.hi), "its prior median"
    return var.start, "its start value (it has no prior)"
