"""Plans: the communication points of a run, the inputs held over each step and where
outputs are read (see :mod:`tvharness.fmu.cosim` for the input convention).

:func:`plan` turns input signals and output times into a :class:`Plan`; this is the
only place where input grids are built. :meth:`Plan.merged` is the fast final-values
path's plan (consecutive steps of equal inputs merged where no output is read).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


#: points closer than this (s) are merged by :func:`plan` (float noise between time bases)
MERGE_EPS = 1e-9
#: most communication points :func:`plan` builds (a memory guard, about 200 MB of arrays)
MAX_POINTS = 5_000_000


@dataclass(frozen=True)
class Plan:
    """Communication points and held inputs of one run.

    ``t[k]`` (k = 0..n) are the communication points, ``h[k]`` (k < n) the step from
    ``t[k]``; ``omega_L[k]``, ``omega_R[k]`` are held over step k; ``u0`` are the
    inputs at initialization; ``out`` are the indices k (increasing) where outputs
    are read. All plain lists of floats.
    """

    t: list
    h: list
    omega_L: list
    omega_R: list
    u0: tuple
    out: list

    @classmethod
    def constant(cls, omega_L: float, omega_R: float, duration: float,
                 comm_step: float | None = None, t0: float = 0.0) -> "Plan":
        """Inputs held for ``duration``: one step, or ``round(duration / comm_step)`` steps of
        ``comm_step`` at the points ``t0 + i * comm_step``. Outputs at the end only."""
        a, b = float(omega_L), float(omega_R)
        if comm_step is None:
            return cls([t0, t0 + duration], [duration], [a], [b], (a, b), [1])
        n = max(1, int(round(duration / comm_step)))
        return cls([t0 + i * comm_step for i in range(n + 1)], [comm_step] * n, [a] * n, [b] * n,
                   (a, b), [n])

    @classmethod
    def doubling(cls, omega_L: float, omega_R: float, n: int, comm_step: float, t0: float = 0.0) -> "Plan":
        """Inputs held over ``n`` communication steps of ``comm_step`` in steps that double:
        ``comm_step``, ``comm_step``, ``2 comm_step``, ``4 comm_step``, ... ending at
        ``n * comm_step`` (every point a multiple of ``comm_step``, as in the stepped plan).
        About log2(n) calls instead of n: a wall-time limit can be checked between them,
        at most about doubling the time it allows. Outputs at the end only."""
        a, b = float(omega_L), float(omega_R)
        k = [0]
        while k[-1] < n:
            k.append(min(n, max(1, 2 * k[-1])))
        t = [t0 + i * comm_step for i in k]
        m = len(k) - 1
        return cls(t, [t[i + 1] - t[i] for i in range(m)], [a] * m, [b] * m, (a, b), [m])

    def merged(self) -> "Plan":
        """The same run with consecutive steps of equal inputs merged where no output is read
        in between (the fast path of :meth:`tvharness.fmu.cosim.FmuRunner.final`)."""
        t, h, uL, uR, out = self.t, self.h, self.omega_L, self.omega_R, set(self.out)
        nt, nh, nl, nr, no = [t[0]], [], [], [], [0] if 0 in out else []
        k, n = 0, len(h)
        while k < n:
            j = k + 1
            while j < n and uL[j] == uL[k] and uR[j] == uR[k] and j not in out:
                j += 1
            nt.append(t[j])
            nh.append(h[k] if j == k + 1 else t[j] - t[k])
            nl.append(uL[k])
            nr.append(uR[k])
            if j in out:
                no.append(len(nt) - 1)
            k = j
        return Plan(nt, nh, nl, nr, self.u0, no)


def _as_1d(name, a):
    x = np.asarray(a, dtype=float)
    if x.ndim != 1 or x.size < 1:
        raise ValueError(f"{name} must be a non-empty 1-D array")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x


def plan(times, omega_L, omega_R, step=None, interpolation="previous", t_out=None,
         t_stop=None) -> Plan:
    """The communication points of a run (see the module doc).

    The points are the output times, the input times inside [t0, t_end], a grid of
    ``step`` when given (default 10 ms for linear interpolation), t0 and t_end, where
    t0 = min(first input time, first output time) and t_end = max(last output time,
    last input time or ``t_stop``). Points closer than 1 ns are merged, output times
    kept. Inputs: held (``previous``) or interpolated at each step's midpoint (``linear``).
    """
    times = _as_1d("times", times)
    wL, wR = _as_1d("omega_L", omega_L), _as_1d("omega_R", omega_R)
    if wL.shape != times.shape or wR.shape != times.shape:
        raise ValueError("times, omega_L, omega_R must be 1-D arrays of equal length")
    if len(times) > 1 and np.any(np.diff(times) <= 0):
        raise ValueError("times must be strictly increasing")
    if interpolation not in ("previous", "linear"):
        raise ValueError("interpolation must be 'previous' or 'linear'")
    t_out = times if t_out is None else _as_1d("t_out", t_out)
    t0 = float(min(times[0], t_out.min()))
    if t_stop is not None and not math.isfinite(t_stop):
        raise ValueError("t_stop must be finite")
    t_end = float(max(t_out.max(), times[-1] if t_stop is None else t_stop))
    if interpolation == "linear" and step is None:
        step = 0.01
    pts = [t_out, times[(times >= t0) & (times <= t_end)], [t0, t_end]]
    if step:
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"step must be a finite number > 0, got {step!r}")
        if (t_end - t0) / step > MAX_POINTS:
            raise ValueError(f"step {step:g} s over {t_end - t0:g} s is more than {MAX_POINTS} points")
        pts.append(np.arange(t0, t_end, step))
    grid = np.unique(np.concatenate([np.asarray(p, float) for p in pts]))
    if grid.size > MAX_POINTS:
        raise ValueError(f"more than {MAX_POINTS} communication points")
    # merge points closer than 1 ns (float noise between time bases), keeping output times
    is_out = np.isin(grid, t_out)
    close = np.nonzero(np.diff(grid) < MERGE_EPS)[0]
    if close.size:
        drop = np.where(is_out[close + 1] & ~is_out[close], close, close + 1)
        drop = drop[~is_out[drop]]
        grid = np.delete(grid, drop)
        is_out = np.delete(is_out, drop)

    def u(t):
        if interpolation == "linear":
            return np.interp(t, times, wL), np.interp(t, times, wR)
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return wL[i], wR[i]

    mids = 0.5 * (grid[:-1] + grid[1:]) if interpolation == "linear" else grid[:-1]
    uL, uR = u(mids)
    a0, b0 = u(np.array([t0]))
    return Plan(grid.tolist(), np.diff(grid).tolist(), uL.tolist(), uR.tolist(),
                (float(a0[0]), float(b0[0])), np.nonzero(is_out)[0].tolist())
