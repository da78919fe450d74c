"""TEST-ONLY stand-in for the tracker's model and plant: a smooth skid-steer model
(first-order speed and yaw-rate lags to steady-state gains, and the kinematics) with
its analytic Jacobians. It is NOT the product's model and never used by tvharness
itself: the tracker's predictions come from the FMU's Model Exchange derivatives
(tvharness.linearize.MeModel) and its plant is the Co-Simulation FMU. It lets the MPC's
QP logic be tested without any FMU (and where the model is exact, the MPC must track
almost perfectly)."""
from __future__ import annotations

import math

import numpy as np

from tvharness.track.plant import Capability


class StandInModel:
    state_names = ["X", "Y", "psi", "vx", "vy", "yaw_rate"]
    input_names = ["omega_L", "omega_R"]
    nx, nu = 6, 2

    def __init__(self, r_s=0.025, b=0.0925, k_u=0.98, k_r=0.77, tau_u=0.05, tau_r=0.3):
        self.r_s, self.b, self.k_u, self.k_r, self.tau_u, self.tau_r = r_s, b, k_u, k_r, tau_u, tau_r

    def f(self, x, w):
        X, Y, psi, u, v, r = x
        wl, wr = w
        u_ss = self.k_u * self.r_s * (wl + wr) / 2
        r_ss = self.k_r * self.r_s * (wr - wl) / (2 * self.b)
        return np.array([u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), r,
                         (u_ss - u) / self.tau_u, -v / self.tau_u, (r_ss - r) / self.tau_r])

    def jac(self, x, w):
        X, Y, psi, u, v, r = x
        A = np.zeros((6, 6))
        c, s = math.cos(psi), math.sin(psi)
        A[0, 2], A[0, 3], A[0, 4] = -u * s - v * c, c, -s
        A[1, 2], A[1, 3], A[1, 4] = u * c - v * s, s, c
        A[2, 5] = 1.0
        A[3, 3] = A[4, 4] = -1 / self.tau_u
        A[5, 5] = -1 / self.tau_r
        B = np.zeros((6, 2))
        B[3, :] = self.k_u * self.r_s / 2 / self.tau_u
        g = self.k_r * self.r_s / (2 * self.b) / self.tau_r
        B[5, 0], B[5, 1] = -g, g
        return A, B

    def derivatives(self, x, w):
        return self.f(x, w)

    def jacobians(self, x, w, outputs=False):
        A, B = self.jac(x, w)
        return self.f(x, w), A, B, None, None

    def jacobians_along(self, X, U):
        n = len(X)
        F = np.empty((n, 6))
        A = np.empty((n, 6, 6))
        B = np.empty((n, 6, 2))
        for k in range(n):
            F[k] = self.f(X[k], U[k])
            A[k], B[k] = self.jac(X[k], U[k])
        return F, A, B

    def capability(self, speed):
        wc = speed / (self.r_s * self.k_u)
        return Capability(speed, self.r_s, self.b, wc, self.k_u, self.k_r, 10.0, self.k_u * self.r_s * 8)


class StandInPlant:
    """The stand-in model integrated by RK4 at 1 ms (state order of the FMU's outputs)."""

    def __init__(self, model: StandInModel):
        self.m = model
        self.x = np.zeros(6)

    def reset(self, pose, speed, u0, t_stop):
        self.x = np.array([pose[0], pose[1], pose[2], speed, 0.0, 0.0])
        return self.x.copy()

    def step(self, w, dt):
        n = max(1, int(round(dt / 0.001)))
        h = dt / n
        x, f = self.x, self.m.f
        for _ in range(n):
            k1 = f(x, w)
            k2 = f(x + h / 2 * k1, w)
            k3 = f(x + h / 2 * k2, w)
            k4 = f(x + h * k3, w)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.x = x
        return x.copy()
