"""Pure pursuit, the baseline (Coulter 1992), for a skid-steered vehicle.

Every period ``dt``: the vehicle's progress ``s0`` on the path (the same
:class:`tvharness.paths.Projector` as the MPC's); the lookahead scaled by the measured
forward speed ``u``, ``L = max(lookahead, lookahead_gain * |u|)`` (``lookahead`` the
shortest, in m; ``lookahead_gain`` in s: the time ahead); the goal point on the path at
``s0 + L``; ``alpha`` the angle between the vehicle's heading and the line to
the goal, ``d`` the distance to it; the arc through the goal has curvature
``kappa = 2 sin(alpha) / d``; the commanded yaw rate ``v kappa`` (``v`` the path
speed) becomes track speeds through the plant's identified steady-state gains
(:meth:`.plant.Capability.inputs_for`: the same feed-forward the MPC uses), then is
limited to the rate limits and bounds (the MPC's: rates first, then bounds).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .paths import Projector
from .plant import STATE_OUTPUTS


class PurePursuit:
    name = "pp"
    label = "pure pursuit"

    def __init__(self, path, cap, tuning: dict):
        self.path, self.cap = path, cap
        self.dt = float(tuning["dt"])
        self.L_min = float(tuning["lookahead"])
        self.k_L = float(tuning.get("lookahead_gain", 0.0))
        lim = path.limits
        self.lo, self.hi = lim["omega_min"], lim["omega_max"]
        self.dw = lim["rate_max"] * self.dt
        self.pred = None
        self.reset(None, None)

    def reset(self, x0, w_prev):
        self.proj = Projector(self.path)
        self.w_prev = None if w_prev is None else np.asarray(w_prev, float)

    def __call__(self, y):
        t0 = time.perf_counter()
        X, Y, psi, u = (float(y[STATE_OUTPUTS.index(n)]) for n in ("X", "Y", "psi", "vx"))
        s0, _ = self.proj(X, Y)
        L = max(self.L_min, self.k_L * abs(u))
        (gx, gy), _, _ = self.path.at(s0 + L)
        dx, dy = gx - X, gy - Y
        d = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) - psi
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        kappa = 2.0 * math.sin(alpha) / max(d, 1e-9)
        v = self.path.speed
        wl, wr = self.cap.inputs_for(v, v * kappa)
        w = np.array([float(wl), float(wr)])
        w_prev = self.w_prev if self.w_prev is not None else w
        w = np.clip(np.clip(w, w_prev - self.dw, w_prev + self.dw), self.lo, self.hi)
        self.w_prev = w.copy()
        dt = time.perf_counter() - t0
        return w, {"status": "", "iter": 0, "fallback": "", "t_ref": dt, "t_lin": 0.0, "t_disc": 0.0,
                   "t_build": 0.0, "t_qp": 0.0, "t_total": dt, "s": s0, "lookahead": L}
