"""An independent pure-Python implementation of the model contract (docs/model.md).

Not the product -- the FMU is.  It exists so that the harness can be developed and
cross-checked without the FMU: ``simulate`` has the same signature and result as
:func:`tvharness.runner.simulate` (minus the FMU path), integrating the right-hand
side of docs/model.md with scipy's implicit Radau method (the traction law is stiff).
Being a cross-check, it reads nothing from the FMU: its parameter values are the
paper's Table 1 (:data:`PAPER_PARAMETERS`), and ``harness/tests/test_harness_fmu.py``
checks that they are the FMU's start values.
"""
from __future__ import annotations

import math

import numpy as np

#: Table 1 of the paper and the model contract's options (docs/model.md), the reference's own
PAPER_PARAMETERS: dict[str, float] = {
    "r": 0.025, "A": 0.0068, "c": 0.6895, "k": 0.006, "mu_x": 0.2, "mu_y": 0.55,
    "b": 0.0925, "l": 0.1425, "I": 0.0345, "m": 1.7, "phi": 0.5934, "g": 9.81,
    "V0": 0.228, "X0": 0.0, "Y0": 0.0, "psi0": 0.0, "v_eps": 0.01, "r_eps": 0.01,
}


def _shear(i, L, K):
    x = i * L / K
    if x < 1e-4:
        return x / 2 - x * x / 6 + x ** 3 / 24
    return 1.0 - (1.0 - math.exp(-x)) / x


def _shear_printed(i, l, K):
    if i < 1e-6:
        return 0.0 if i == 0 else 1.0 - (K / l) * (1 - i / 2)  # (1-exp(-i))/i -> 1
    return 1.0 - (K / l) / i * (1.0 - math.exp(-i))


def _G(F, f, w, eps):
    if abs(w) >= eps:
        return F - f * math.copysign(1.0, w)
    if abs(F + f * w / eps) <= f:
        return -f * w / eps
    return F - f * math.copysign(1.0, F)


def rhs_factory(p: dict):
    r, A, c, K = p["r"], p["A"], p["c"], p["k"]
    mux, muy, b, l, I, m = p["mu_x"], p["mu_y"], p["b"], p["l"], p["I"], p["m"]
    g, phi, veps, reps = p["g"], p["phi"], p["v_eps"], p["r_eps"]
    law = int(p.get("traction_law", 0))
    coupling = bool(p.get("coupling", True))
    Fmax = A * (c + m * g / A * math.tan(phi))
    R = mux * m * g / 2
    fy = muy * m * g / (2 * l)
    Fcap = 4 * fy * l
    L = 2 * l

    def forces(x, wL, wR):
        _, _, _, u, v, yr = x
        out = []
        for w, vk in ((wL, u - b * yr), (wR, u + b * yr)):
            i = (r * w - vk) / max(abs(r * w), abs(vk), veps)
            s = _shear(abs(i), L, K) if law == 0 else _shear_printed(abs(i), l, K)
            out.append(Fmax * s * math.copysign(1.0, i) if i != 0 else 0.0)
        FTL, FTR = out
        Fx = _G(FTL + FTR, 2 * R, u, veps)
        Fapp = -m * u * yr if coupling else 0.0
        Fy = _G(Fapp, Fcap, v, veps) - Fapp
        ds = Fy / (4 * fy)
        Mr = 2 * fy * (l * l - ds * ds)
        Mz = _G(b * (FTR - FTL), max(Mr, 0.0), yr, reps)
        return Fx / m, Fy / m, Mz / I, FTL, FTR, ds

    def f(t, x, wL, wR):
        X, Y, psi, u, v, yr = x
        ax, ay, rd, *_ = forces(x, wL(t), wR(t))
        ud, vd = (ax + v * yr, ay - u * yr) if coupling else (ax, ay)
        return [u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), yr, ud, vd, rd]

    return f, forces


def simulate(times, omega_L, omega_R, params=None, outputs=None, step=None,
             interpolation="previous", t_out=None) -> np.ndarray:
    from scipy.integrate import solve_ivp

    p = {**PAPER_PARAMETERS, "traction_law": 0, "coupling": True, **(params or {})}
    if p.get("lateral_law", 0) != 0:
        raise ValueError("tvharness.refmodel implements only the paper's lateral law (lateral_law = 0)")
    times = np.asarray(times, float)
    wL, wR = np.asarray(omega_L, float), np.asarray(omega_R, float)
    t_out = times if t_out is None else np.asarray(t_out, float)
    outputs = list(outputs or ("X", "Y", "psi", "vx", "vy", "yaw_rate", "ax", "ay"))
    f, forces = rhs_factory(p)
    x0 = [p["X0"], p["Y0"], p["psi0"], p["V0"], 0.0, 0.0]
    t0, t1 = float(min(times[0], t_out[0])), float(max(times[-1], t_out[-1]))
    if interpolation == "previous":
        seg = np.unique(np.concatenate([[t0], times[(times > t0) & (times < t1)], [t1]]))
    else:
        seg = np.array([t0, t1])
    X = np.empty((len(t_out), 6))
    x = np.array(x0, float)
    for a, bnd in zip(seg[:-1], seg[1:]):
        if interpolation == "previous":
            i = max(int(np.searchsorted(times, a, side="right")) - 1, 0)
            cl, cr = wL[i], wR[i]
            fl, fr = (lambda t, c=cl: c), (lambda t, c=cr: c)
        else:
            fl = lambda t: float(np.interp(t, times, wL))
            fr = lambda t: float(np.interp(t, times, wR))
        sel = (t_out >= a) & ((t_out < bnd) | ((bnd == seg[-1]) & (t_out <= bnd)))
        te = t_out[sel]
        sol = solve_ivp(f, (a, bnd), x, method="Radau", t_eval=te if len(te) else None,
                        args=(fl, fr), rtol=1e-7, atol=1e-10, max_step=0.05)
        if not sol.success:
            raise RuntimeError(sol.message)
        if len(te):
            X[sel] = sol.y.T[-len(te):] if sol.y.shape[1] >= len(te) else sol.y.T
        x = sol.y[:, -1] if not len(te) or te[-1] != bnd else sol.y[:, -1]
        if len(te) and te[-1] != bnd:
            x = solve_ivp(f, (te[-1], bnd), sol.y[:, -1], method="Radau", args=(fl, fr),
                          rtol=1e-7, atol=1e-10).y[:, -1]
    res = np.empty(len(t_out), dtype=[("time", float)] + [(o, float) for o in outputs])
    res["time"] = t_out
    cols = {"X": 0, "Y": 1, "psi": 2, "vx": 3, "vy": 4, "yaw_rate": 5}
    need_f = any(o not in cols for o in outputs)
    if need_f:
        wl = np.interp(t_out, times, wL) if interpolation == "linear" else \
            wL[np.clip(np.searchsorted(times, t_out, side="right") - 1, 0, len(times) - 1)]
        wr = np.interp(t_out, times, wR) if interpolation == "linear" else \
            wR[np.clip(np.searchsorted(times, t_out, side="right") - 1, 0, len(times) - 1)]
        F = np.array([forces(X[k], wl[k], wr[k]) for k in range(len(t_out))])
    fcols = {"ax": 0, "ay": 1, "F_TL": 3, "F_TR": 4, "d_s": 5}
    for o in outputs:
        if o in cols:
            res[o] = X[:, cols[o]]
        elif o in fcols:
            res[o] = F[:, fcols[o]]
        else:
            raise KeyError(f"refmodel has no output '{o}'")
    return res
