"""Path specs for ``tvharness track`` (format: docs/track.md).

A path spec is a TOML (``.toml``) or JSON (``.json``) file: a ``kind`` and its
parameters, the reference ``speed``, the start pose relative to the path, and the
input bounds both controllers share; or a CSV of waypoints (``.csv``, columns ``x,y``,
everything else at its default). :func:`load_path` reads and checks one and returns
a :class:`TrackPath`: the curve sampled every :data:`DS` metres of arc length with
its heading and curvature, plus a straight extension past the end (the references of
a horizon that looks past the end of the path).

Every problem with the file is a :class:`PathError` (an ``InputError``: exit 2) that
names the file and the key.
"""
from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import textio
from ..errors import InputError
from .tuning import MPC_KEYS, PP_KEYS

#: arc-length spacing of the sampled curve (m)
DS = 0.001
#: length of the straight extension past the end (m): longer than any horizon's preview
EXTENSION = 2.0
#: most samples of one path (a memory guard: 1 km at DS)
MAX_SAMPLES = 1_000_000

KINDS = ("line", "circle", "lane_change", "figure_eight", "waypoints", "polyline")

#: defaults shared by every kind (the paper's speed: r = 0.025 m at 4 rad/s)
DEFAULTS = {"speed": 0.1}
LIMIT_DEFAULTS = {"omega_min": -8.0, "omega_max": 8.0, "rate_max": 20.0}
START_DEFAULTS = {"lateral": 0.0, "heading": 0.0}

#: kind -> {parameter: (default or None when required, lower bound (exclusive), upper bound)}
KIND_PARAMS = {
    "line": {"length": (2.0, 0.0, 1000.0), "heading": (0.0, -math.inf, math.inf)},
    "circle": {"radius": (None, 0.0, 1000.0), "laps": (1.0, 0.0, 100.0), "direction": ("left", None, None)},
    "lane_change": {"offset": (None, -100.0, 100.0), "length": (1.0, 0.0, 1000.0),
                    "before": (1.0, -1e-12, 1000.0), "after": (1.0, -1e-12, 1000.0)},
    "figure_eight": {"size": (None, 0.0, 1000.0), "laps": (1.0, 0.0, 100.0)},
    "waypoints": {"points": (None, None, None), "file": (None, None, None)},
    "polyline": {"points": (None, None, None), "file": (None, None, None), "radius": (None, None, None)},
}
#: the sharpest corner of a polyline (rad of heading change): beyond it the path nearly reverses
MAX_CORNER = math.radians(179.0)
TOP_KEYS = {"kind", "name", "speed", "start", "limits", "mpc", "pure_pursuit", "duration"} 


class PathError(InputError):
    """A path spec that is not a valid path (names the file and what is wrong)."""


@dataclass
class TrackPath:
    """A sampled path: ``s`` (arc length, uniform), ``xy``, ``theta`` (unwrapped tangent
    heading), ``kappa`` (curvature, 1/m, left turns positive); samples past ``length``
    are the straight extension. ``speed`` (m/s), ``start`` (lateral offset m, left
    positive; heading offset rad), ``limits`` (rad/s, rad/s^2), ``mpc`` and
    ``pure_pursuit`` (tuning overrides) and ``duration`` (s, the run's time budget)
    come from the spec."""

    name: str
    kind: str
    source: str
    s: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    length: float
    speed: float
    start: dict
    limits: dict
    mpc: dict = field(default_factory=dict)
    pure_pursuit: dict = field(default_factory=dict)
    duration: float | None = None

    # -- geometry ------------------------------------------------------------
    def at(self, s):
        """``(xy, theta, kappa)`` at arc lengths ``s`` (clipped to the sampled range)."""
        s = np.asarray(s, float)
        i = np.clip(s / DS, 0.0, len(self.s) - 1.000001)
        k = i.astype(int)
        a = (i - k)[..., None]
        xy = self.xy[k] * (1 - a) + self.xy[k + 1] * a
        th = self.theta[k] * (1 - a[..., 0]) + self.theta[k + 1] * a[..., 0]
        return xy, th, self.kappa[np.rint(i).astype(int)]

    def start_pose(self):
        """``(X0, Y0, psi0)`` of the vehicle: the path's start moved ``lateral`` to the left,
        turned by ``heading``."""
        x0, y0 = self.xy[0]
        th = self.theta[0]
        lat = self.start["lateral"]
        return x0 - lat * math.sin(th), y0 + lat * math.cos(th), th + self.start["heading"]

    def max_curvature(self) -> float:
        n = int(round(self.length / DS)) + 1
        return float(np.abs(self.kappa[:n]).max())


class Projector:
    """Progress along a path: the nearest point in a window around the last progress (so
    that a figure-eight's crossing never jumps branches) and the signed lateral error
    (left of the path positive)."""

    def __init__(self, path: TrackPath, s0: float = 0.0, back: float = 0.1, ahead: float = 0.4):
        self.path = path
        self.s = float(s0)
        self.back, self.ahead = back, ahead
        self._first = True

    def __call__(self, x: float, y: float):
        """``(s, lateral error)`` of the point ``(x, y)``; updates the progress."""
        p = self.path
        if self._first:  # the start: search the first metre (a start offset may be large)
            lo, hi = 0, min(len(p.s) - 1, int(1.0 / DS))
            self._first = False
        else:
            lo = max(0, int((self.s - self.back) / DS))
            hi = min(len(p.s) - 1, int((self.s + self.ahead) / DS) + 1)
        seg = p.xy[lo:hi + 1]
        d2 = (seg[:, 0] - x) ** 2 + (seg[:, 1] - y) ** 2
        j = lo + int(np.argmin(d2))
        # refine on the neighbouring segments (linear)
        best = (d2[j - lo], p.s[j], j, 0.0)
        for a, b in ((j - 1, j), (j, j + 1)):
            if a < 0 or b >= len(p.s):
                continue
            pa, pb = p.xy[a], p.xy[b]
            d = pb - pa
            t = min(1.0, max(0.0, ((x - pa[0]) * d[0] + (y - pa[1]) * d[1]) / (d @ d)))
            q = pa + t * d
            dd = (q[0] - x) ** 2 + (q[1] - y) ** 2
            if dd < best[0]:
                best = (dd, p.s[a] + t * DS, a, t)
        _, s, a, t = best
        th = p.theta[a] if a + 1 >= len(p.s) else p.theta[a] * (1 - t) + p.theta[a + 1] * t
        xy, _, _ = p.at(s)
        e = -(x - xy[0]) * math.sin(th) + (y - xy[1]) * math.cos(th)
        self.s = float(s)
        return self.s, float(e)


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------

def _read(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (an Excel export) dropped
    except FileNotFoundError:
        raise PathError(f"{path}: path spec not found") from None
    except IsADirectoryError:
        raise PathError(f"{path}: is a folder, not a path spec") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PathError(f"{path}: cannot read the path spec ({e})") from None
    suf = path.suffix.lower()
    if suf == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise PathError(f"{path}:{e.lineno}:{e.colno}: not valid JSON: {e.msg}") from None
        except RecursionError:
            raise PathError(f"{path}: JSON nested too deeply") from None
    elif suf == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise PathError(f"{path}: not valid TOML: {e}") from None
        except RecursionError:
            raise PathError(f"{path}: TOML nested too deeply") from None
    elif suf == ".csv":
        return {"kind": "waypoints", "points": _read_csv(path, text)}
    else:
        raise PathError(f"{path}: unknown path spec type '{path.suffix}' (use .toml, .json or a .csv of "
                        "waypoints)")
    if not isinstance(data, dict):
        raise PathError(f"{path}: the path spec must be a table (an object), not {type(data).__name__}")
    return data


def _read_csv(path: Path, text: str) -> list:
    try:  # numbered rows: a BOM, blank lines, a 2 MB cell are handled (tvharness.textio)
        numbered = [(n, r) for n, r in textio.csv_rows(path, text.lstrip("\ufeff"), comments=True)
                    if r and not (len(r) == 1 and not r[0].strip())]
    except InputError as e:
        raise PathError(str(e)) from None
    lines = [n for n, _ in numbered]
    rows = [r for _, r in numbered]
    if not rows:
        raise PathError(f"{path}: no waypoints (the CSV is empty)")
    head = [c.strip().lower() for c in rows[0]]
    start = 0
    ix, iy = 0, 1
    if any(h and not _is_number(h) for h in head):
        if "x" not in head or "y" not in head:
            raise PathError(f"{path}:1:1: the header must name the columns x and y (got {', '.join(rows[0])})")
        ix, iy = head.index("x"), head.index("y")
        start = 1
    pts = []
    for n, r in zip(lines[start:], rows[start:]):
        if len(r) <= max(ix, iy):
            raise PathError(f"{path}:{n}:1: expected the columns x and y, got {len(r)} value(s)")
        vals = []
        for i, col in ((ix, "x"), (iy, "y")):
            try:
                v = float(r[i])
            except ValueError:
                raise PathError(f"{path}:{n}:{i + 1}: {col} = '{r[i].strip()}' is not a number") from None
            if not math.isfinite(v):
                raise PathError(f"{path}:{n}:{i + 1}: {col} = {r[i].strip()} is not a finite number")
            vals.append(v)
        pts.append(vals)
    return pts


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _num(where: str, key: str, v, lo=-math.inf, hi=math.inf, lo_open=True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise PathError(f"{where}: '{key}' must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise PathError(f"{where}: '{key}' = {v!r} is not a finite number")
    if (x <= lo if lo_open else x < lo) or x > hi:
        lo_t = "-inf" if lo == -math.inf else f"{lo:g}"
        raise PathError(f"{where}: '{key}' = {v!r} is outside {'(' if lo_open else '['}{lo_t}, {hi:g}]")
    return x


def _table(where: str, data: dict, key: str, defaults: dict, check) -> dict:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise PathError(f"{where}: [{key}] must be a table, got {t!r}")
    unknown = [k for k in t if k not in defaults]
    if unknown:
        raise PathError(f"{where}: [{key}] has no key '{unknown[0]}' (known: {', '.join(defaults)})")
    out = dict(defaults)
    for k, v in t.items():
        out[k] = check(f"{where}: [{key}]", k, v)
    return out


def load_path(spec, name: str | None = None) -> TrackPath:
    """Read, check and sample the path spec file ``spec`` (see the module doc)."""
    path = Path(spec)
    data = _read(path)
    return parse_path(data, where=str(path), base_dir=path.parent, name=name or path.stem)


def parse_path(data: dict, where: str = "path", base_dir=".", name: str = "path") -> TrackPath:
    """A :class:`TrackPath` from a spec's dict (``where`` names it in messages)."""
    kind = data.get("kind")
    if kind is None:
        raise PathError(f"{where}: no 'kind' (one of {', '.join(KINDS)})")
    if kind not in KIND_PARAMS:
        raise PathError(f"{where}: unknown kind {kind!r} (one of {', '.join(KINDS)})")
    params = KIND_PARAMS[kind]
    unknown = [k for k in data if k not in TOP_KEYS and k not in params]
    if unknown:
        raise PathError(f"{where}: unknown key '{unknown[0]}' for kind '{kind}' (its keys: "
                        f"{', '.join(list(params) + sorted(TOP_KEYS - {'kind'}))})")
    name = data.get("name", name)
    if not isinstance(name, str) or not name.strip():
        raise PathError(f"{where}: 'name' must be a non-empty string")
    speed = _num(where, "speed", data.get("speed", DEFAULTS["speed"]), 0.0, 100.0)
    duration = data.get("duration")
    if duration is not None:
        duration = _num(where, "duration", duration, 0.0, 1e5)
    start = _table(where, data, "start", START_DEFAULTS, lambda w, k, v: _num(w, k, v, -1e3, 1e3, False))
    limits = _table(where, data, "limits", LIMIT_DEFAULTS, lambda w, k, v: _num(w, k, v, -1e4, 1e4, False))
    if limits["omega_min"] >= limits["omega_max"]:
        raise PathError(f"{where}: [limits] omega_min = {limits['omega_min']:g} must be below omega_max = "
                        f"{limits['omega_max']:g}")
    if limits["rate_max"] <= 0:
        raise PathError(f"{where}: [limits] rate_max = {limits['rate_max']:g} must be > 0 (rad/s^2)")
    mpc = check_tuning(where, data, "mpc", MPC_KEYS)
    pp = check_tuning(where, data, "pure_pursuit", PP_KEYS)

    kv = {}
    for k, (default, lo, hi) in params.items():
        if k in data:
            kv[k] = data[k]
        elif default is None and kind not in ("waypoints", "polyline"):
            raise PathError(f"{where}: kind '{kind}' needs '{k}'")
        else:
            kv[k] = default
        if lo is not None and kv[k] is not None:
            kv[k] = _num(where, k, kv[k], lo, hi)
    curve = _curve(where, kind, kv, base_dir)
    s, xy, th, ka, length = _sample(where, curve)
    return TrackPath(name=name.strip(), kind=kind, source=where, s=s, xy=xy, theta=th, kappa=ka,
                     length=length, speed=speed, start=start, limits=limits, mpc=mpc, pure_pursuit=pp,
                     duration=duration)


def check_tuning(where, data, key, known: dict) -> dict:
    """The table ``data[key]`` of tuning overrides, each key in ``known`` (``{key: (lo, hi,
    integer?)}``) and its value in range; :class:`PathError` naming ``where`` otherwise."""
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise PathError(f"{where}: [{key}] must be a table, got {t!r}")
    out = {}
    for k, v in t.items():
        if k not in known:
            raise PathError(f"{where}: [{key}] has no key '{k}' (known: {', '.join(known)})")
        lo, hi, integer = known[k]
        if v is None:
            raise PathError(f"{where}: [{key}] '{k}' has no value")
        x = _num(f"{where}: [{key}]", k, v, lo, hi, lo_open=False)
        if integer:
            if not float(x).is_integer():
                raise PathError(f"{where}: [{key}] '{k}' must be an integer, got {v!r}")
            x = int(x)
        out[k] = x
    return out


# ---------------------------------------------------------------------------
# Curves: each kind is a parametric curve t -> (x, y) with its first and second
# derivatives (analytic), sampled finely and resampled uniformly in arc length.
# ---------------------------------------------------------------------------

def _curve(where: str, kind: str, kv: dict, base_dir):
    if kind == "line":
        L, h = kv["length"], kv["heading"]
        c, s = math.cos(h), math.sin(h)
        return (0.0, L, lambda t: (c * t, s * t), lambda t: (c + 0 * t, s + 0 * t),
                lambda t: (0 * t, 0 * t), 2)
    if kind == "circle":
        R, laps, d = kv["radius"], kv["laps"], kv["direction"]
        if d not in ("left", "right"):
            raise PathError(f"{where}: 'direction' must be \"left\" (counter-clockwise) or \"right\", got {d!r}")
        sg = 1.0 if d == "left" else -1.0
        # starts at the origin heading +x; centre (0, sg R)
        return (0.0, 2 * math.pi * laps,
                lambda t: (R * np.sin(t), sg * R * (1 - np.cos(t))),
                lambda t: (R * np.cos(t), sg * R * np.sin(t)),
                lambda t: (-R * np.sin(t), sg * R * np.cos(t)), int(2000 * laps) + 10)
    if kind == "lane_change":
        H, L, a, b = kv["offset"], kv["length"], kv["before"], kv["after"]
        if H == 0:
            raise PathError(f"{where}: 'offset' must not be 0 (a lane change moves sideways; use kind = \"line\")")
        w = math.pi / L

        def y(t):
            u = np.clip(t - a, 0.0, L)
            return H * 0.5 * (1 - np.cos(w * u))

        def dy(t):
            inside = (t > a) & (t < a + L)
            return np.where(inside, H * 0.5 * w * np.sin(w * (t - a)), 0.0)

        def ddy(t):
            inside = (t >= a) & (t <= a + L)
            return np.where(inside, H * 0.5 * w * w * np.cos(w * (t - a)), 0.0)

        return (0.0, a + L + b, lambda t: (t, y(t)), lambda t: (1 + 0 * t, dy(t)), lambda t: (0 * t, ddy(t)), 4000)
    if kind == "figure_eight":
        A, laps = kv["size"], kv["laps"]
        # the lemniscate of Bernoulli (r^2 = A^2 cos 2 theta), from the crossing at the origin
        # heading 45 deg into the right lobe (clockwise), then the left lobe (counter-clockwise):
        # 2A wide, curvature 3 r / A^2 (0 at the crossing, 3/A at the tips), length 5.244 A a lap
        def pos(t):
            d = 1 + np.sin(t) ** 2
            return -A * np.cos(t) / d, -A * np.sin(t) * np.cos(t) / d

        return (math.pi / 2, math.pi / 2 + 2 * math.pi * laps, pos, None, None, int(4000 * laps) + 10)
    P = _points(where, kind, kv, base_dir)
    if kind == "polyline":
        return _polyline(where, P, kv.get("radius"))
    from scipy.interpolate import CubicSpline
    t = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    bc = "natural" if len(P) > 2 else "not-a-knot"
    if len(P) == 2:
        d = (P[1] - P[0]) / t[-1]
        return (0.0, t[-1], lambda u: (P[0, 0] + d[0] * u, P[0, 1] + d[1] * u),
                lambda u: (d[0] + 0 * u, d[1] + 0 * u), lambda u: (0 * u, 0 * u), 2)
    cs = CubicSpline(t, P, bc_type=bc)
    d1, d2 = cs.derivative(1), cs.derivative(2)
    return (0.0, t[-1], lambda u: tuple(cs(u).T), lambda u: tuple(d1(u).T), lambda u: tuple(d2(u).T),
            40 * len(P) + 100)


def _points(where: str, kind: str, kv: dict, base_dir) -> np.ndarray:
    """The points of a ``waypoints`` or ``polyline`` spec (``points`` or a CSV ``file``), checked."""
    pts, f = kv.get("points"), kv.get("file")
    if (pts is None) == (f is None):
        raise PathError(f"{where}: kind '{kind}' needs exactly one of 'points' ([[x, y], ...]) or 'file' "
                        "(a CSV with columns x, y)")
    if f is not None:
        if not isinstance(f, str) or not f:
            raise PathError(f"{where}: 'file' must be the name of a CSV file, got {f!r}")
        fp = Path(base_dir) / f
        try:
            text = fp.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise PathError(f"{where}: 'file' = {f!r}: cannot read {fp} ({getattr(e, 'strerror', None) or e})") from None
        pts = _read_csv(fp, text)
    if not isinstance(pts, list) or not all(isinstance(p, list) and len(p) == 2 for p in pts):
        raise PathError(f"{where}: 'points' must be a list of [x, y] pairs")
    P = np.array([[_num(where, f"points[{i}]", v) for v in p] for i, p in enumerate(pts)], float)
    if len(P) < 2:
        raise PathError(f"{where}: a {kind} path needs at least 2 points, got {len(P)}")
    chord = np.hypot(*np.diff(P, axis=0).T)
    if np.any(chord < 1e-6):
        i = int(np.argmax(chord < 1e-6))
        raise PathError(f"{where}: points {i} and {i + 1} are the same point ({P[i][0]:g}, {P[i][1]:g})")
    return P


def _corner_radii(where: str, radius, n: int) -> np.ndarray:
    """A polyline's ``radius``: one number for every corner or a list of one per corner."""
    if radius is None and n == 0:
        return np.zeros(0)
    if radius is None:
        raise PathError(f"{where}: kind 'polyline' needs 'radius' (m: one for every corner, or a list of "
                        f"one per corner)")
    vals = radius if isinstance(radius, list) else [radius] * n
    if len(vals) != n:
        raise PathError(f"{where}: 'radius' lists {len(vals)} value(s); the polyline has {n} corner(s) (one "
                        "per interior point)")
    return np.array([_num(where, "radius" if not isinstance(radius, list) else f"radius[{i}]", v, 0.0, 1000.0)
                     for i, v in enumerate(vals)], float)


def _polyline(where: str, P: np.ndarray, radius):
    """Straight segments through the points, each corner rounded by a circular arc of its
    radius tangent to both segments: a curve parametrised by its arc length (heading
    continuous, curvature 0 on the straights and +-1/R on the arcs)."""
    d = np.diff(P, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    head = np.arctan2(d[:, 1], d[:, 0])
    R = _corner_radii(where, radius, len(P) - 2)
    turn = (np.diff(head) + math.pi) % (2 * math.pi) - math.pi  # signed heading change at each corner
    for i, a in enumerate(turn):
        if abs(a) > MAX_CORNER:
            raise PathError(f"{where}: the corner at point {i + 1} turns by {math.degrees(abs(a)):.1f} deg "
                            f"(more than {math.degrees(MAX_CORNER):.0f}: the path reverses there)")
    tl = R * np.tan(np.abs(turn) / 2)  # each arc's tangent length along both of its segments
    used = np.concatenate([[0.0], tl]) + np.concatenate([tl, [0.0]])
    for j in np.flatnonzero(used > seg * (1 + 1e-9)):
        raise PathError(f"{where}: segment {j} (points {j} to {j + 1}) is {seg[j]:.4g} m long, but the arcs of "
                        f"its corners need {used[j]:.4g} m of it (radius x tan(turn / 2) at each end): use "
                        "smaller radii or longer segments")
    # elements: (start point, start heading, length, curvature), straights and arcs in turn
    elems = []
    p, th = P[0].astype(float), float(head[0])
    for j in range(len(seg)):
        ls = seg[j] - (tl[j - 1] if j > 0 else 0.0) - (tl[j] if j < len(tl) else 0.0)
        if ls > 0:
            elems.append((p, th, ls, 0.0))
            p = p + ls * np.array([math.cos(th), math.sin(th)])
        if j < len(tl) and turn[j] != 0.0:
            k = math.copysign(1.0 / R[j], turn[j])
            la = R[j] * abs(turn[j])
            elems.append((p, th, la, k))
            p = _arc_point(p, th, k, la)
            th += float(turn[j])
    starts = np.concatenate([[0.0], np.cumsum([e[2] for e in elems])])
    total = float(starts[-1])

    def geom(t):
        t = np.asarray(t, float)
        i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(elems) - 1)
        x, y, h, k = (np.empty_like(t) for _ in range(4))
        for n, (p0, h0, _, kn) in enumerate(elems):
            m = i == n
            u = t[m] - starts[n]
            (x[m], y[m]), h[m], k[m] = _arc_point(p0, h0, kn, u), h0 + kn * u, kn
        return x, y, h, k

    def pos(t):
        x, y, _, _ = geom(t)
        return x, y

    def d1(t):
        _, _, h, _ = geom(t)
        return np.cos(h), np.sin(h)

    def d2(t):
        _, _, h, k = geom(t)
        return -k * np.sin(h), k * np.cos(h)

    return 0.0, total, pos, d1, d2, int(total / DS / 25) + 10


def _arc_point(p0, h0: float, k: float, u):
    """The point ``u`` along a circular arc (a straight line when ``k == 0``) from ``p0`` heading ``h0``."""
    u = np.asarray(u, float)
    if k == 0.0:
        return p0[0] + u * math.cos(h0), p0[1] + u * math.sin(h0)
    return (p0[0] + (np.sin(h0 + k * u) - math.sin(h0)) / k,
            p0[1] - (np.cos(h0 + k * u) - math.cos(h0)) / k)


def _sample(where: str, curve):
    t0, t1, pos, d1, d2, n_hint = curve
    n = max(2000, min(200_000, 50 * n_hint))
    t = np.linspace(t0, t1, n)
    x, y = (np.asarray(a, float) for a in pos(t))
    if d1 is None:  # derivatives by second-order differences on the fine grid
        dx, dy = np.gradient(x, t, edge_order=2), np.gradient(y, t, edge_order=2)
        ddx, ddy = np.gradient(dx, t, edge_order=2), np.gradient(dy, t, edge_order=2)
    else:
        dx, dy = (np.asarray(a, float) for a in d1(t))
        ddx, ddy = (np.asarray(a, float) for a in d2(t))
    sp = np.hypot(dx, dy)
    if np.any(sp < 1e-12):
        raise PathError(f"{where}: the path has a cusp (zero tangent) at parameter {t[np.argmax(sp < 1e-12)]:g}")
    # arc length by the trapezoidal rule of the speed (|dp/dt|), accurate for the fine t grid
    s_t = np.concatenate([[0.0], np.cumsum(0.5 * (sp[1:] + sp[:-1]) * np.diff(t))])
    length = float(s_t[-1])
    if length < 10 * DS:
        raise PathError(f"{where}: the path is {length:g} m long; it must be at least {10 * DS:g} m")
    if length / DS > MAX_SAMPLES:
        raise PathError(f"{where}: the path is {length:g} m long; at most {MAX_SAMPLES * DS:g} m")
    th_t = np.unwrap(np.arctan2(dy, dx))
    ka_t = (dx * ddy - dy * ddx) / sp ** 3
    # a uniform grid of DS; samples beyond the exact end (s > length) are the straight
    # extension from the end point along the end tangent
    s = np.arange(int(math.floor(length / DS)) + 1 + int(round(EXTENSION / DS))) * DS
    inside = s <= length
    ext = np.maximum(s - length, 0.0)
    xy = np.column_stack([np.where(inside, np.interp(s, s_t, x), x[-1] + ext * math.cos(th_t[-1])),
                          np.where(inside, np.interp(s, s_t, y), y[-1] + ext * math.sin(th_t[-1]))])
    theta = np.where(inside, np.interp(s, s_t, th_t), th_t[-1])
    kappa = np.where(inside, np.interp(s, s_t, ka_t), 0.0)
    return s, xy, theta, kappa, length
