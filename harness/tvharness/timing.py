"""Time alignment of a run's logs: the lag between the wheel (input) log and the IMU.

A run logged by two devices (BorealTC: encoders and motor currents at about 6.5 Hz, the
IMU at 100 Hz) may carry two clocks that do not agree. The track-speed difference
``v_R - v_L`` (or ``omega_R - omega_L``) drives the yaw rate, so the lag is estimated
as the peak of the normalised cross-correlation of the two signals on a common grid:

    c(L) = corr( dv(t), gz(t + L) ),   L in [-max_lag, max_lag]

``L > 0``: the gyro follows the wheel log by ``L`` seconds; adding ``L`` to the wheel
log's time column (``files.<id>.time_offset`` of the experiment format) aligns them.
The vehicle's own yaw response (tens of milliseconds for the Husky) and the wheel log's
sample period are part of ``L``; the calibration can fit the offsets instead
(``[time_offsets] mode = "fit"``).

The estimate says when it is not identifiable: a track-speed difference that hardly
varies (a straight run, one constant pivot turn: the correlation has nothing to lock
on), a weak peak, a peak at the end of the search range, or a flat peak. It also
estimates the lag on each half of the run: two halves that disagree by more than
:data:`DRIFT_S` mean that the clocks drift and one offset cannot align the whole run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: search range (s)
MAX_LAG_S = 2.0
#: grid step (s)
GRID_S = 0.01
#: below this standard deviation of the speed difference (m/s or rad/s) nothing can be aligned
MIN_DV_STD = 0.01
#: the peak correlation needed to trust the lag
MIN_CORRELATION = 0.5
#: a peak flatter than this (the lags within 0.02 of the peak span more than this, s) is not trusted
MAX_PEAK_WIDTH_S = 0.8
#: halves that disagree by more than this (s) mean drifting clocks
DRIFT_S = 0.3


@dataclass
class LagEstimate:
    """The lag between two logs (see the module doc); ``lag`` is None when not identifiable."""

    lag: float | None
    correlation: float              # the peak correlation (NaN without one)
    correlation_at_zero: float      # the correlation without any shift
    identifiable: bool
    reason: str = ""                # why not identifiable ("" when it is)
    halves: tuple = (None, None)    # the lag on the first and on the second half (None: not identifiable)
    span: tuple = (math.nan, math.nan)  # the common time span used (s)
    notes: list = field(default_factory=list)

    @property
    def drift(self) -> float | None:
        a, b = self.halves
        return None if a is None or b is None else b - a

    def as_dict(self) -> dict:
        d = {"lag_s": self.lag, "identifiable": self.identifiable, "correlation": _r(self.correlation),
             "correlation_at_zero": _r(self.correlation_at_zero),
             "lag_first_half_s": self.halves[0], "lag_second_half_s": self.halves[1],
             "span_s": [_r(self.span[0]), _r(self.span[1])]}
        if self.reason:
            d["reason"] = self.reason
        if self.notes:
            d["notes"] = list(self.notes)
        return d

    def text(self) -> str:
        if not self.identifiable:
            return f"not identifiable: {self.reason}"
        s = f"{self.lag:+.2f} s (correlation {self.correlation:.2f}, {self.correlation_at_zero:.2f} unshifted)"
        if self.notes:
            s += "; " + "; ".join(self.notes)
        return s


def _r(x):
    return None if x is None or not math.isfinite(x) else round(float(x), 4)


def _xcorr(a: np.ndarray, b: np.ndarray, kmax: int) -> np.ndarray:
    """Normalised correlation of a[i] with b[i + k] for k = -kmax..kmax (over the overlap)."""
    n = len(a)
    out = np.full(2 * kmax + 1, np.nan)
    for j, k in enumerate(range(-kmax, kmax + 1)):
        if k >= 0:
            x, y = a[: n - k], b[k:]
        else:
            x, y = a[-k:], b[: n + k]
        if len(x) < 10:
            continue
        x = x - x.mean()
        y = y - y.mean()
        d = math.sqrt(float(x @ x) * float(y @ y))
        if d > 0:
            out[j] = float(x @ y) / d
    return out


def _estimate(t, dv, gz, max_lag, dt) -> tuple[float | None, float, float, str]:
    """(lag, peak correlation, correlation at 0, reason) on a common grid."""
    if len(t) < 20:
        return None, math.nan, math.nan, "the logs overlap for too short a time"
    sd = float(np.std(dv))
    if sd < MIN_DV_STD:
        return None, math.nan, math.nan, (f"the track-speed difference hardly varies (std {sd:.3g}): a straight "
                                          "run or one steady turn gives the correlation nothing to lock on")
    kmax = int(round(max_lag / dt))
    c = _xcorr(dv, gz, kmax)
    c0 = c[kmax]
    if not np.any(np.isfinite(c)):
        return None, math.nan, c0, "the gyro does not vary"
    j = int(np.nanargmax(c))
    peak = float(c[j])
    lag = (j - kmax) * dt
    if peak < MIN_CORRELATION:
        return None, peak, c0, (f"the correlation peaks at only {peak:.2f} (< {MIN_CORRELATION}): the yaw rate "
                                "does not follow the track-speed difference closely enough")
    if j in (0, len(c) - 1):
        return None, peak, c0, f"the correlation peaks at the end of the search range (±{max_lag:g} s)"
    near = np.nonzero(np.nan_to_num(c, nan=-2.0) >= peak - 0.02)[0]
    width = (near.max() - near.min()) * dt
    if width > MAX_PEAK_WIDTH_S:
        return None, peak, c0, (f"the correlation peak is flat: lags over {width:.2f} s are within 0.02 of "
                                "its top")
    # parabolic refinement of the peak between grid points
    y0, y1, y2 = c[j - 1], c[j], c[j + 1]
    den = y0 - 2 * y1 + y2
    if np.isfinite(den) and den < 0:
        lag += 0.5 * (y0 - y2) / den * dt
    return round(lag, 3), peak, c0, ""


def estimate_lag(t_wheel, dv, t_gyro, gz, max_lag: float = MAX_LAG_S, dt: float = GRID_S,
                 window=None) -> LagEstimate:
    """The lag of the gyro behind the wheel log (see the module doc).

    ``t_wheel``, ``dv``: the wheel log's times and track-speed difference (right minus
    left, any unit); ``t_gyro``, ``gz``: the IMU's times and yaw rate. ``window``:
    ``(t0, t1)`` to restrict the estimate to. Both are put on a grid of ``dt`` over
    their common span (linear interpolation).
    """
    tw, dv = np.asarray(t_wheel, float), np.asarray(dv, float)
    tg, gz = np.asarray(t_gyro, float), np.asarray(gz, float)
    t0, t1 = max(tw[0], tg[0]), min(tw[-1], tg[-1])
    if window is not None:
        t0, t1 = max(t0, window[0]), min(t1, window[1])
    if not t1 - t0 > 2 * max_lag:
        return LagEstimate(None, math.nan, math.nan, False,
                           f"the logs overlap for {max(t1 - t0, 0):.3g} s only (need more than {2 * max_lag:g} s)",
                           span=(t0, t1))
    t = np.arange(t0, t1, dt)
    a = np.interp(t, tw, dv)
    b = np.interp(t, tg, gz)
    lag, peak, c0, why = _estimate(t, a, b, max_lag, dt)
    halves = []
    mid = len(t) // 2
    for sl in (slice(0, mid), slice(mid, None)):
        h = _estimate(t[sl], a[sl], b[sl], max_lag, dt) if len(t[sl]) > 4 * max_lag / dt else (None,)
        halves.append(h[0])
    est = LagEstimate(lag, peak, c0, lag is not None, why, tuple(halves), (float(t0), float(t1)))
    if est.identifiable and est.drift is not None and abs(est.drift) > DRIFT_S:
        est.notes.append(f"the clocks drift: the lag is {halves[0]:+.2f} s on the first half and {halves[1]:+.2f} s "
                         f"on the second; one offset cannot align the whole run")
    return est


def experiment_lag(exp, use_offsets: bool = True) -> LagEstimate:
    """The lag between an experiment's inputs and its gyro as loaded (with its time offsets
    applied: what is left to align), or without them (``use_offsets=False``)."""
    if exp.imu is None or "gz" not in exp.imu.values:
        return LagEstimate(None, math.nan, math.nan, False, "the experiment has no gyro (imu.gz)")
    t_in = exp.inputs.t
    t_g = exp.imu.t
    if not use_offsets:
        t_in = t_in - _offset_of(exp, exp.inputs.file)
        t_g = t_g - _offset_of(exp, exp.imu.file)
    dv = exp.inputs.values["omega_R"] - exp.inputs.values["omega_L"]
    return estimate_lag(t_in, dv, t_g, exp.imu.values["gz"])


def _offset_of(exp, path) -> float:
    files = exp.meta.get("files", {})
    for fid, off in exp.time_offsets.items():
        fm = files.get(fid, {})
        if isinstance(fm, dict) and exp.meta_path.parent.joinpath(fm.get("path", "")).resolve() == path.resolve():
            return off
    return 0.0


# ---------------------------------------------------------------------------
# Time maps: a drifting clock, offset as a piecewise-linear function of time

#: windows of the time map (s) and their hop
MAP_WINDOW_S = 20.0
MAP_HOP_S = 5.0
#: a knot whose lag is this far (s) from its neighbours' median is dropped (a false peak)
MAP_OUTLIER_S = 0.3
#: clocks never drift faster than this (s per s) between knots; a steeper pair is smoothed away
MAP_MAX_RATE = 0.05


@dataclass
class TimeMap:
    """``offset(t)`` of a log's clock: piecewise linear through ``knots`` ``[(t, offset), ...]``
    (``t`` in the log's own clock), held constant before the first and after the last knot.
    One knot is a constant offset; none is no offset."""

    knots: list
    how: str = ""
    windows: list = field(default_factory=list)   # [(centre, lag, correlation)] of every identifiable window

    def offset(self, t):
        t = np.asarray(t, float)
        if not self.knots:
            return np.zeros_like(t)
        kt = np.array([k[0] for k in self.knots], float)
        ko = np.array([k[1] for k in self.knots], float)
        return np.interp(t, kt, ko)

    def apply(self, t):
        """The times on the reference clock."""
        t = np.asarray(t, float)
        return t + self.offset(t)

    @property
    def constant(self) -> float | None:
        """The offset when it is one constant, else None."""
        if not self.knots:
            return 0.0
        offs = {round(float(k[1]), 9) for k in self.knots}
        return float(self.knots[0][1]) if len(offs) == 1 else None

    @property
    def drift(self) -> float:
        """The offset's change from the first knot to the last (s)."""
        return float(self.knots[-1][1] - self.knots[0][1]) if len(self.knots) > 1 else 0.0

    def as_list(self) -> list:
        return [[round(float(a), 3), round(float(b), 3)] for a, b in self.knots]


def check_time_map(knots, span=None) -> str | None:
    """Why ``knots`` is not a valid time map (None when it is): a list of ``[t, offset]``
    pairs of finite numbers, ``t`` strictly increasing, the mapped times increasing
    (no steeper drift than :data:`MAP_MAX_RATE`... is not required: only monotonic), each
    offset shorter than ``span`` when given."""
    if not isinstance(knots, list) or not knots:
        return "must be a non-empty list of [t, offset] pairs (s)"
    pts = []
    for i, k in enumerate(knots):
        if (not isinstance(k, list) or len(k) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in k)):
            return f"knot {i + 1} must be a pair [t, offset] of finite numbers (s), got {k!r}"
        pts.append((float(k[0]), float(k[1])))
    for i in range(1, len(pts)):
        dt = pts[i][0] - pts[i - 1][0]
        if dt <= 0:
            return f"knot {i + 1}: its time {pts[i][0]:g} s does not follow {pts[i - 1][0]:g} s"
        if dt + pts[i][1] - pts[i - 1][1] <= 0:
            return (f"knots {i} and {i + 1}: the offset falls faster than time runs "
                    f"({pts[i - 1][1]:g} s to {pts[i][1]:g} s in {dt:g} s): the mapped times would go backwards")
    if span is not None:
        for t, off in pts:
            if abs(off) >= span:
                return (f"the offset {off:g} s at t = {t:g} s is as long as the log itself ({span:g} s): "
                        "a time map aligns two logs of one run (a unit mistake? ms for s?)")
    return None


def estimate_time_map(t_wheel, dv, t_gyro, gz, window=None, win: float = MAP_WINDOW_S,
                      hop: float = MAP_HOP_S) -> TimeMap:
    """The wheel log's clock against the gyro's as a :class:`TimeMap`.

    The lag (:func:`estimate_lag`) on windows of ``win`` seconds every ``hop`` seconds;
    the identifiable ones, each replaced by the median of itself and its neighbours and
    dropped when it still differs from that median by more than :data:`MAP_OUTLIER_S`,
    are the knots (at the windows' centres; two more at the span's ends, extrapolated at
    the mean rate between the outer knots). Fewer than two knots: the lag of the whole span as one constant
    offset when it is identifiable (the map of a short run or a run with one turning
    episode), else no offset."""
    tw, tg = np.asarray(t_wheel, float), np.asarray(t_gyro, float)
    t0, t1 = max(tw[0], tg[0]), min(tw[-1], tg[-1])
    if window is not None:
        t0, t1 = max(t0, window[0]), min(t1, window[1])
    wins = []
    a = t0
    while a + win <= t1 + 1e-9:
        e = estimate_lag(tw, dv, tg, gz, window=(a, a + win))
        if e.identifiable:
            wins.append((a + 0.5 * win, float(e.lag), float(e.correlation)))
        a += hop
    knots = _robust_knots(wins)
    if len(knots) >= 2:
        # the ends of the span (within half a window of the outer knots): the mean rate
        rate = (knots[-1][1] - knots[0][1]) / (knots[-1][0] - knots[0][0])
        if knots[0][0] > t0:
            knots.insert(0, [float(t0), knots[0][1] - rate * (knots[0][0] - t0)])
        if knots[-1][0] < t1:
            knots.append([float(t1), knots[-1][1] + rate * (t1 - knots[-1][0])])
        return TimeMap(knots, f"{len(knots)} knots from {len(wins)} identifiable windows of {win:g} s "
                              "(the span's ends at the mean rate)", wins)
    whole = estimate_lag(tw, dv, tg, gz, window=window)
    if whole.identifiable:
        return TimeMap([(0.5 * (t0 + t1), float(whole.lag))], "one offset: the lag of the whole span", wins)
    return TimeMap([], f"not identifiable: {whole.reason}", wins)


def _robust_knots(wins) -> list:
    """Median-of-three smoothed window lags without outliers, as knots (centre, lag)."""
    if len(wins) < 2:
        return []
    c = np.array([w[0] for w in wins])
    lag = np.array([w[1] for w in wins])
    med = np.array([np.median(lag[max(0, i - 1): i + 2]) for i in range(len(lag))])
    keep = np.abs(lag - med) <= MAP_OUTLIER_S
    c, med = c[keep], med[keep]
    if len(c) < 2:
        return []
    # a clock cannot jump: pairs steeper than MAP_MAX_RATE are pulled to their mean
    out = [[float(c[0]), float(med[0])]]
    for ci, mi in zip(c[1:], med[1:]):
        prev_t, prev_o = out[-1]
        lim = MAP_MAX_RATE * (ci - prev_t)
        out.append([float(ci), float(np.clip(mi, prev_o - lim, prev_o + lim))])
    return out
