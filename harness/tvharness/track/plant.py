"""The plant (the Co-Simulation FMU through :class:`tvharness.fmu.FmuRunner`, one
``fmi2DoStep`` per control period) and what both controllers know about the vehicle
from it before a run (:func:`identify`: steady-state gains and limits at the bounds)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..fmu import Plan

#: the plant outputs that are the full state (docs/model.md: [X, Y, psi, u, v, r])
STATE_OUTPUTS = ("X", "Y", "psi", "vx", "vy", "yaw_rate")


class CoSimPlant:
    """The Co-Simulation FMU as the plant: :meth:`reset` starts a run at a pose and speed,
    :meth:`step` holds the inputs over one period and returns the measured state (the
    outputs :data:`STATE_OUTPUTS`: full state feedback, no noise). ``runner``: the
    plant's Co-Simulation instance (:class:`tvharness.fmu.FmuRunner`; its owner closes it)."""

    def __init__(self, runner, params: dict):
        self.runner = runner
        missing = [o for o in STATE_OUTPUTS if o not in self.runner.outputs]
        if missing:
            raise InputError(f"--fmu {runner.fmu_path}: the FMU has no output {', '.join(missing)} "
                             "(the plant's state)")
        self.params = dict(params)

    def value(self, name: str):
        """A parameter's value in the plant: the one set, else the FMU's start value."""
        return self.params.get(name, self.runner.start_value(name))

    def reset(self, pose, speed: float, u0, t_stop: float) -> np.ndarray:
        x0, y0, psi0 = pose
        p = {**self.params, "X0": float(x0), "Y0": float(y0), "psi0": float(psi0), "V0": float(speed)}
        self.runner.start(t_stop, p, u0)
        return self.state()

    def state(self) -> np.ndarray:
        d = self.runner.read(STATE_OUTPUTS)
        return np.array([d[o] for o in STATE_OUTPUTS])

    def step(self, w, dt: float) -> np.ndarray:
        self.runner.step(float(w[0]), float(w[1]), dt)
        return self.state()


#: measurement-noise keys -> the plant outputs (STATE_OUTPUTS) each one perturbs
NOISE_KEYS = {"position": ("X", "Y"), "heading": ("psi",), "speed": ("vx", "vy"), "yaw_rate": ("yaw_rate",)}
NOISE_UNITS = {"position": "m", "heading": "rad", "speed": "m/s", "yaw_rate": "rad/s"}


@dataclass(frozen=True)
class Disturbance:
    """What the controller does not get exactly: ``noise`` (standard deviations of white
    Gaussian measurement noise per :data:`NOISE_KEYS` key, added to the state the
    controller sees; the errors are scored on the true state) and ``latency`` (a fixed input
    delay of that many control periods: the input computed at period k acts from period
    k + latency; before that the plant holds the start input). ``seed`` seeds the noise: every
    controller of a run sees the same noise sequence."""

    noise: dict = field(default_factory=dict)
    latency: int = 0
    seed: int = 0

    def __post_init__(self):
        bad = [k for k in self.noise if k not in NOISE_KEYS]
        if bad:
            raise ValueError(f"unknown noise key {bad[0]!r} (known: {', '.join(NOISE_KEYS)})")
        if any(not (math.isfinite(v) and v >= 0) for v in self.noise.values()):
            raise ValueError("noise standard deviations must be finite and >= 0")
        if not (isinstance(self.latency, int) and self.latency >= 0):
            raise ValueError(f"latency = {self.latency!r}: a whole number of control periods >= 0")

    @property
    def active(self) -> bool:
        return self.latency > 0 or any(v > 0 for v in self.noise.values())

    def describe(self) -> str:
        parts = [f"{k} noise sigma {v:g} {NOISE_UNITS[k]}" for k, v in self.noise.items() if v > 0]
        if self.latency:
            parts.append(f"input latency {self.latency} period(s)")
        return (", ".join(parts) + f" (seed {self.seed})") if parts else "none"

    def start(self, w0):
        """A new run's noise generator and input queue: ``(sensor, delay)``, two callables
        ``sensor(y) -> y_measured`` and ``delay(w) -> w_applied``."""
        rng = np.random.default_rng(self.seed)
        sigma = np.zeros(len(STATE_OUTPUTS))
        for k, v in self.noise.items():
            for o in NOISE_KEYS[k]:
                sigma[STATE_OUTPUTS.index(o)] = v
        queue = [np.asarray(w0, float).copy() for _ in range(self.latency)]

        def sensor(y):
            return y + sigma * rng.standard_normal(len(sigma)) if sigma.any() else y

        def delay(w):
            if not queue:
                return w
            queue.append(np.asarray(w, float).copy())
            return queue.pop(0)

        return sensor, delay


@dataclass(frozen=True)
class Capability:
    """Steady-state facts about the vehicle at a path speed, from the plant FMU itself
    (steady turns of ``settle`` s): ``omega_c`` (rad/s) drives straight at ``speed``;
    ``speed_ratio`` = u / (r_s omega) straight ahead (longitudinal slip); ``yaw_ratio`` =
    steady yaw rate / kinematic yaw rate ``r_s (omega_R - omega_L) / (2 b)`` for a small
    difference; ``kappa_max`` (1/m) the steady curvature with the largest difference the
    bounds allow around ``omega_c``; ``speed_max`` (m/s) straight at ``omega_max``."""

    speed: float
    r_s: float
    b: float
    omega_c: float
    speed_ratio: float
    yaw_ratio: float
    kappa_max: float
    speed_max: float

    def inputs_for(self, speed: float, yaw_rate):
        """``(omega_L, omega_R)`` for a speed and yaw rate(s) through the identified steady-state
        gains (the feed-forward of both controllers)."""
        c = speed / (self.r_s * self.speed_ratio)
        d = np.asarray(yaw_rate, float) * self.b / (self.r_s * self.yaw_ratio)
        return c - d, c + d


def identify(r, params: dict, speed: float, limits: dict, settle: float = 20.0) -> Capability:
    """Steady states of the plant at constant inputs (``r``: a Co-Simulation instance,
    :meth:`tvharness.fmu.FmuRunner.final`)."""
    lo, hi = limits["omega_min"], limits["omega_max"]
    r_s = float(params.get("r", r.start_value("r")))
    b = float(params.get("b", r.start_value("b")))
    outs = ["vx", "yaw_rate"]

    def steady(wl, wr):
        p = {**params, "V0": float(speed)}
        v = r.final(Plan.constant(wl, wr, settle), params=p, outputs=outs)
        return v["vx"], v["yaw_rate"]

    w0 = speed / r_s
    u0, _ = steady(w0, w0)
    if not (u0 > 0):
        raise InputError(f"the vehicle does not move forward at omega = {w0:g} rad/s (u = {u0:g} m/s)")
    ratio = u0 / (r_s * w0)
    wc = speed / (r_s * ratio)
    um, _ = steady(hi, hi)
    d = 0.05
    _, r1 = steady(wc - d, wc + d)
    r_kin = r_s * d / b
    yaw_ratio = r1 / r_kin
    dmax = min(hi - wc, wc - lo)
    if dmax > 0:
        ut, rt = steady(wc - dmax, wc + dmax)
        kmax = abs(rt) / max(abs(ut), 1e-9)
    else:
        kmax = 0.0
    if not (yaw_ratio > 0):
        raise InputError(f"the vehicle does not turn for a small track-speed difference at {speed:g} m/s "
                         f"(yaw rate {r1:g} rad/s at omega = {wc:g} -/+ {d:g} rad/s): a yaw dead zone "
                         "(lateral_law = 0?); the tracker needs lateral_law = 1")
    return Capability(speed, r_s, b, wc, ratio, yaw_ratio, kmax, um)


#: the share of the steady-state limits a path may ask for (the rest is for corrections)
MARGIN = 0.9


def check_reachable(path, cap: Capability) -> None:
    """An :class:`~tvharness.errors.InputError` when the path asks for more speed or
    curvature than the vehicle reaches at the bounds (with :data:`MARGIN`)."""
    lim = path.limits
    where = f"{path.source}: path '{path.name}'"
    if cap.omega_c > lim["omega_max"] or cap.omega_c < lim["omega_min"]:
        raise InputError(f"{where} is unreachable: speed {path.speed:g} m/s needs omega = {cap.omega_c:.3g} rad/s "
                         f"on both tracks, outside the bounds [{lim['omega_min']:g}, {lim['omega_max']:g}] rad/s")
    if path.speed > MARGIN * cap.speed_max:
        raise InputError(f"{where} is unreachable: speed {path.speed:g} m/s is more than {MARGIN:.0%} of the "
                         f"vehicle's top speed {cap.speed_max:.3g} m/s at omega_max = {lim['omega_max']:g} rad/s "
                         "(no margin left to steer): slow down or raise omega_max")
    n = int(round(path.length / 0.001)) + 1
    ka = np.abs(path.kappa[:n])
    i = int(np.argmax(ka))
    if ka[i] > MARGIN * cap.kappa_max:
        raise InputError(f"{where} is unreachable: curvature {ka[i]:.3g} 1/m (radius {1 / ka[i]:.3g} m) at "
                         f"s = {path.s[i]:.3g} m; at {path.speed:g} m/s with omega in [{lim['omega_min']:g}, "
                         f"{lim['omega_max']:g}] rad/s the vehicle turns at most {cap.kappa_max:.3g} 1/m (radius "
                         f"{1 / cap.kappa_max if cap.kappa_max > 0 else math.inf:.3g} m) in a steady turn, and "
                         f"{MARGIN:.0%} of it is allowed: use a larger radius, a lower speed or wider bounds")


#: the probe manoeuvre: each track's change per period in units of PROBE_RATE x rate_max dt (a
#: triangle of the track-speed difference: out, back through the centre to the other side, and back)
PROBE_PATTERN = (1, 1, 1, -1, -1, -1, -1, -1, -1, 1, 1, 1)
#: the probe's share of the rate limit (at the full rate, clipped at the bounds, the probe is harsher
#: than tracking: on the asphalt Husky at 1 m/s it preferred the rollout that then tracked 3x worse)
PROBE_RATE = 0.5


def probe(plant, cap: Capability, limits: dict, dt: float):
    """The plant's response to hard steering (:data:`PROBE_PATTERN` at :data:`PROBE_RATE` of the
    rate limit, within the bounds) from the straight-ahead state at the path speed: ``(Y, W)``, the states
    (:data:`STATE_OUTPUTS`) at each period and the inputs (``W[0]`` held before the first
    period, ``W[k + 1]`` over period k). What :func:`tvharness.track.mpc.choose_substeps` scores
    the predictions on."""
    lo, hi, d = limits["omega_min"], limits["omega_max"], PROBE_RATE * limits["rate_max"] * dt
    w = np.array([cap.omega_c, cap.omega_c])
    Y = [plant.reset((0.0, 0.0, 0.0), cap.speed, w, t_stop=dt * (len(PROBE_PATTERN) + 1))]
    W = [w]
    for sgn in PROBE_PATTERN:
        w = np.clip(w + sgn * d * np.array([-1.0, 1.0]), lo, hi)
        Y.append(plant.step(w, dt))
        W.append(w)
    return np.array(Y), np.array(W)
