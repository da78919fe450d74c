"""Comparison metrics.  Measured (subscript m) against model (subscript s), both
sampled at the n measurement times t_i.  One line each (docs/harness.md repeats them):

- rmse_Y          = sqrt(1/n * sum (Y_m - Y_s)^2)                 Eq. (17), the paper's figure  [m]
- rmse_X          = sqrt(1/n * sum (X_m - X_s)^2)                                                [m]
- rmse_pos        = sqrt(1/n * sum ((X_m - X_s)^2 + (Y_m - Y_s)^2))   Euclidean position error  [m]
- rmse_psi        = sqrt(1/n * sum wrap(psi_m - psi_s)^2), wrap to (-pi, pi]                   [rad]
- rmse_psi_unwrapped = sqrt(1/n * sum e_i^2), e = unwrap(psi_m) - unwrap(psi_s) less the whole
                    turns of e_0: counts every extra revolution (a full extra turn: e = 2 pi),
                    which the wrapped error hides                                                [rad]
- final_error     = sqrt((X_m - X_s)^2 + (Y_m - Y_s)^2) at the last sample                      [m]
- max_lateral     = max_i |Y_m - Y_s|                                                            [m]
- cross_track_rms = sqrt(1/n * sum d_i^2), d_i = distance from model point i to the measured
                    polyline (time-free: ignores where along the path the vehicle is)            [m]
- cross_track_max = max_i d_i                                                                    [m]
- rmse_yaw_rate   = sqrt(1/n * sum (gz_m - r_s)^2), gyro against model yaw_rate                [rad/s]
- rmse_ax, rmse_ay = same for the (bias-free, levelled) accelerometer against model ax, ay    [m/s^2]
"""
from __future__ import annotations

import numpy as np

UNITS = {
    "rmse_Y": "m", "rmse_X": "m", "rmse_pos": "m", "rmse_psi": "rad", "rmse_psi_unwrapped": "rad", "final_error": "m",
    "max_lateral": "m", "cross_track_rms": "m", "cross_track_max": "m",
    "rmse_yaw_rate": "rad/s", "rmse_ax": "m/s^2", "rmse_ay": "m/s^2",
}


def rmse(a, b) -> float:
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(np.sqrt(np.mean(d * d)))


def wrap(a):
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, float), 2 * np.pi)


def heading_error_unwrapped(psi_m, psi_s) -> np.ndarray:
    """psi_m - psi_s with both unwrapped (np.unwrap: steps below pi between samples), less
    the whole turns of the first sample's difference (the two may count from different
    turns); an extra revolution of either shows as 2 pi."""
    e = np.unwrap(np.asarray(psi_m, float)) - np.unwrap(np.asarray(psi_s, float))
    return e - 2 * np.pi * np.round(e[0] / (2 * np.pi))


def point_to_polyline(px, py, qx, qy, chunk=2048) -> np.ndarray:
    """Distance from each point (px, py) to the polyline through (qx, qy)."""
    px, py = np.asarray(px, float), np.asarray(py, float)
    qx, qy = np.asarray(qx, float), np.asarray(qy, float)
    if len(qx) == 1:
        return np.hypot(px - qx[0], py - qy[0])
    ax, ay = qx[:-1], qy[:-1]
    dx, dy = np.diff(qx), np.diff(qy)
    L2 = dx * dx + dy * dy
    out = np.empty(len(px))
    for s in range(0, len(px), chunk):
        x = px[s:s + chunk, None]
        y = py[s:s + chunk, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(L2 > 0, ((x - ax) * dx + (y - ay) * dy) / np.where(L2 > 0, L2, 1), 0.0)
        u = np.clip(u, 0.0, 1.0)
        ex, ey = ax + u * dx - x, ay + u * dy - y
        out[s:s + chunk] = np.sqrt((ex * ex + ey * ey).min(axis=1))
    return out


def trajectory_metrics(Xm, Ym, Xs, Ys, psi_m=None, psi_s=None) -> dict:
    Xm, Ym, Xs, Ys = (np.asarray(a, float) for a in (Xm, Ym, Xs, Ys))
    dX, dY = Xm - Xs, Ym - Ys
    d = point_to_polyline(Xs, Ys, Xm, Ym)
    out = {
        "rmse_Y": rmse(Ym, Ys),
        "rmse_X": rmse(Xm, Xs),
        "rmse_pos": float(np.sqrt(np.mean(dX * dX + dY * dY))),
        "final_error": float(np.hypot(dX[-1], dY[-1])),
        "max_lateral": float(np.abs(dY).max()),
        "cross_track_rms": float(np.sqrt(np.mean(d * d))),
        "cross_track_max": float(d.max()),
    }
    if psi_m is not None and psi_s is not None:
        e = wrap(np.asarray(psi_m, float) - np.asarray(psi_s, float))
        out["rmse_psi"] = float(np.sqrt(np.mean(e * e)))
        u = heading_error_unwrapped(psi_m, psi_s)
        out["rmse_psi_unwrapped"] = float(np.sqrt(np.mean(u * u)))
    return out


def signal_metrics(gz_m=None, r_s=None, ax_m=None, ax_s=None, ay_m=None, ay_s=None) -> dict:
    out = {}
    if gz_m is not None and r_s is not None:
        out["rmse_yaw_rate"] = rmse(gz_m, r_s)
    if ax_m is not None and ax_s is not None:
        out["rmse_ax"] = rmse(ax_m, ax_s)
    if ay_m is not None and ay_s is not None:
        out["rmse_ay"] = rmse(ay_m, ay_s)
    return out


def check_thresholds(metrics: dict, thresholds: dict) -> list[dict]:
    """Violations: [{metric, value, threshold, excess}] for each metric over its threshold.
    A threshold on a metric that was not computed is a violation too (value None)."""
    bad = []
    for k, thr in thresholds.items():
        v = metrics.get(k)
        if v is None or not np.isfinite(v) or v > thr:
            bad.append({"metric": k, "value": v, "threshold": thr,
                        "excess": None if v is None or not np.isfinite(v) else v - thr})
    return bad
