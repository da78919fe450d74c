"""The steady yaw rate against the track-speed difference: no dead zone.

For a parameter set, the vehicle is driven at constant track surface speeds
``u -+ dv/2`` for :data:`SETTLE_S` seconds (starting at ``V0 = u``) and its yaw rate read
at the end and :data:`CHECK_S` seconds earlier (the two must agree: steady). The
check passes when the steady yaw rate is strictly increasing in ``dv`` over
:func:`dv_values` (from ``-dv_max`` to ``dv_max`` through zero, with small differences
of 1, 3 and 10 mm/s on both sides), at each speed (a moving turn and a pivot turn).
"""
from __future__ import annotations

import numpy as np

from ..fmu import Plan

SETTLE_S = 30.0
CHECK_S = 5.0
SPEEDS = (0.3, 0.0)
DV_MAX = 0.2


def dv_values(dv_max: float = DV_MAX) -> np.ndarray:
    small = [1e-3, 3e-3, 1e-2]
    v = set(np.round(np.linspace(-dv_max, dv_max, 21), 12)) | set(small) | {-x for x in small}
    return np.array(sorted(v))


def steady_yaw(runner, params: dict, u: float, dvs, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(yaw rate at SETTLE_S, at SETTLE_S - CHECK_S) for each dv."""
    end, early = [], []
    for dv in dvs:
        wl, wr = (u - dv / 2) / r, (u + dv / 2) / r
        p = Plan([0.0, SETTLE_S - CHECK_S, SETTLE_S], [SETTLE_S - CHECK_S, CHECK_S], [wl, wl], [wr, wr],
                 (wl, wr), [1, 2])
        res = runner.run(p, params={**params, "V0": u}, outputs=("yaw_rate",))
        early.append(res["yaw_rate"][0])
        end.append(res["yaw_rate"][1])
    return np.array(end), np.array(early)


def dead_zone_check(runner, params: dict, r: float, speeds=SPEEDS, dv_max: float = DV_MAX) -> dict:
    """The curves and the verdict (``passed``: strictly increasing at every speed)."""
    dvs = dv_values(dv_max)
    out = {"dv": dvs.tolist(), "speeds": list(speeds), "curves": {}, "monotonic": {}, "unsteady": {}}
    for u in speeds:
        y, y0 = steady_yaw(runner, params, u, dvs, r)
        d = np.diff(y)
        out["curves"][str(u)] = y.tolist()
        out["monotonic"][str(u)] = bool(np.all(d > 0))
        out["min_step"] = min(out.get("min_step", np.inf), float(d.min()))
        out["unsteady"][str(u)] = float(np.max(np.abs(y - y0)))
        small = np.abs(dvs) <= 1.01e-2
        # the smallest slope near zero: r per dv (1/m), against the kinematic 1/(2b)
        out.setdefault("slope_at_zero", {})[str(u)] = float(np.polyfit(dvs[small], y[small], 1)[0])
    out["passed"] = all(out["monotonic"].values())
    return out
