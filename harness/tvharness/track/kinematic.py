"""The kinematic prediction model of ``--controller-model kinematic``: the same LTV MPC,
predicting with the differential-drive kinematics of an effective track width instead of
the FMU's dynamics.

The track surface speeds ``v_L = r_s omega_L``, ``v_R = r_s omega_R``; the kinematic
velocities ``u_kin = k_u (v_L + v_R) / 2`` (``k_u`` = 1: the unicycle), ``v_kin = 0``,
``r_kin = (v_R - v_L) / B_eff`` (:func:`tvharness.baselines.kinematic`'s model, with
``B_eff`` fitted on real runs by ``calibrate``'s ``[baselines]``, or the plant's own
steady-state value). The model has the FMU's six states so that the MPC, its cost and
its QP are the same: the pose integrates the body velocities, and the velocity states
follow their kinematic values with the time constant :data:`TAU` (1 ms, far below the
0.1-s control period: after one period they *are* the kinematic values, to
``exp(-100)``; the FMU's own fastest velocity modes are of the same order). Whatever
velocities the plant measures, the prediction forgets them within a millisecond: no
yaw lag, no sideslip, no saturation.
"""
from __future__ import annotations

import numpy as np

#: the velocities' time constant (s): the kinematic model's "instantly"
TAU = 1e-3

STATE_NAMES = ("X", "Y", "psi", "vx", "vy", "yaw_rate")


class KinematicModel:
    """``x = (X, Y, psi, vx, vy, yaw_rate)``, ``w = (omega_L, omega_R)``: the interface of
    :class:`tvharness.fmu.MeModel` the MPC uses (``state_names``, ``nx``, ``nu``,
    :meth:`jacobians`, :meth:`jacobians_along`). ``r_s`` the sprocket (wheel) radius (m),
    ``B_eff`` the effective track width (m), ``k_u`` the forward speed per mean track
    speed (1: no longitudinal slip); ``source`` says where ``B_eff`` came from."""

    state_names = list(STATE_NAMES)
    input_names = ["omega_L", "omega_R"]
    nx, nu = 6, 2

    def __init__(self, r_s: float, B_eff: float, k_u: float = 1.0, source: str = ""):
        if not (r_s > 0 and B_eff > 0 and k_u > 0):
            raise ValueError(f"kinematic model: r_s = {r_s}, B_eff = {B_eff}, k_u = {k_u} must be > 0")
        self.r_s, self.B_eff, self.k_u, self.source = float(r_s), float(B_eff), float(k_u), source

    def jacobians_along(self, X, U):
        """``(F, A, B)`` at each point: ``X`` (n, 6), ``U`` (n, 2)."""
        X = np.asarray(X, float)
        U = np.asarray(U, float)
        n = len(X)
        psi, u, v, r = X[:, 2], X[:, 3], X[:, 4], X[:, 5]
        c, s = np.cos(psi), np.sin(psi)
        a = self.k_u * self.r_s / 2
        g = self.r_s / self.B_eff
        F = np.column_stack([u * c - v * s, u * s + v * c, r,
                             (a * (U[:, 0] + U[:, 1]) - u) / TAU, -v / TAU,
                             (g * (U[:, 1] - U[:, 0]) - r) / TAU])
        A = np.zeros((n, 6, 6))
        A[:, 0, 2], A[:, 0, 3], A[:, 0, 4] = -u * s - v * c, c, -s
        A[:, 1, 2], A[:, 1, 3], A[:, 1, 4] = u * c - v * s, s, c
        A[:, 2, 5] = 1.0
        A[:, 3, 3] = A[:, 4, 4] = A[:, 5, 5] = -1.0 / TAU
        B = np.zeros((n, 6, 2))
        B[:, 3, :] = a / TAU
        B[:, 5, 0], B[:, 5, 1] = -g / TAU, g / TAU
        return F, A, B

    def derivatives(self, x, w) -> np.ndarray:
        """``f(x, w)``."""
        psi, u, v, r = x[2], x[3], x[4], x[5]
        c, s = np.cos(psi), np.sin(psi)
        vl, vr = self.r_s * w[0], self.r_s * w[1]
        return np.array([u * c - v * s, u * s + v * c, r, (self.k_u * 0.5 * (vl + vr) - u) / TAU, -v / TAU,
                         ((vr - vl) / self.B_eff - r) / TAU])

    def jacobians(self, x, w, outputs=False):
        """``(f, A, B, None, None)`` at one point (no outputs: the MPC needs none)."""
        F, A, B = self.jacobians_along(np.asarray(x, float)[None, :], np.asarray(w, float)[None, :])
        return F[0], A[0], B[0], None, None

    def close(self) -> None:
        """Nothing to release (the MeModel's interface)."""

    def describe(self) -> str:
        return (f"B_eff = {self.B_eff:.4g} m{f' ({self.source})' if self.source else ''}, "
                f"k_u = {self.k_u:.4g}")
