"""IMU log -> planar trajectory.

Two methods:

* ``paper``: the paper's way (Sec. 2.2): the accelerometer's x and y readings are
  integrated twice as if they were world-frame X and Y accelerations.  Exact only
  for straight motion along X; in a turn the body axes rotate and this is wrong.
* ``gyro``: what the MPU6050 allows: yaw psi = integral of the gyro z rate, the body
  accelerations rotated into the world frame by psi, then integrated twice.

Both first remove bias and gravity using a stationary window at the start
(declared, or detected), optionally levelling the sensor (a tilted mount puts part
of gravity on x/y: the stationary mean of the 3-axis accelerometer gives the
gravity direction, and the IMU is rotated so that it points down z), optionally
low-pass filter (zero-phase Butterworth), and, when the run ends at rest, remove
the linear velocity drift so that the velocity is zero over the final rest window
(a zero-velocity update).

The accelerometer of a level planar vehicle reads the body-frame specific force
``a_b = (u' - v r, v' + u r)``; the world-frame acceleration is ``R(psi) a_b``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    psi: np.ndarray | None
    vx_world: np.ndarray
    vy_world: np.ndarray
    ax_body: np.ndarray          # bias/gravity removed, levelled, filtered
    ay_body: np.ndarray
    gz: np.ndarray | None        # bias removed, levelled, filtered
    stationary: tuple[float, float]
    end_rest: tuple[float, float] | None


def detect_stationary(t, acc, gyro=None, min_duration=0.2, k=6.0, floor_acc=0.05, floor_gyro=0.01):
    """Length of the initial stationary window.

    The first ``min_duration`` seconds are assumed at rest and give the noise level;
    the window ends at the first sample where a 5-sample moving average of any channel
    departs from the initial mean by more than ``max(k * sigma/sqrt(5), floor)``.
    Returns (t_start, t_end).
    """
    t = np.asarray(t)
    if len(t) < 10:
        raise ValueError(f"the IMU log has {len(t)} samples: too few to find a rest window (at least 10)")
    n0 = max(int(np.searchsorted(t, t[0] + min_duration)), 5)
    chans = [(np.asarray(c), floor_acc) for c in acc]
    if gyro is not None:
        chans.append((np.asarray(gyro), floor_gyro))
    end = len(t) - 1
    for c, floor in chans:
        mu, sd = c[:n0].mean(), c[:n0].std()
        thr = max(k * sd / np.sqrt(5), floor)
        ma = np.convolve(c, np.ones(5) / 5, mode="same")
        idx = np.nonzero(np.abs(ma[2:-2] - mu) > thr)[0]
        if idx.size:
            end = min(end, int(idx[0]) + 2)
    # back off by 2 averaging half-widths to stay before the motion onset
    end = max(n0 - 1, end - 5)
    return float(t[0]), float(t[end])


def detect_end_rest(t, chans, sigmas, window=0.3, k=6.0, floors=None):
    """Final rest window (t_start, t_end), or None when the run does not end at rest.

    ``chans`` are bias-free signals (zero at rest) and ``sigmas`` their noise levels
    (from the initial stationary window).  The rest starts after the last sample where
    a 5-sample moving average of any channel exceeds ``max(k*sigma/sqrt(5), floor)``;
    it must last at least ``window`` seconds.
    """
    t = np.asarray(t)
    floors = floors or [0.05] * len(chans)
    start = 0
    for c, sd, floor in zip(chans, sigmas, floors):
        ma = np.convolve(np.asarray(c), np.ones(5) / 5, mode="same")
        dev = np.nonzero(np.abs(ma) > max(k * sd / np.sqrt(5), floor))[0]
        if dev.size:
            start = max(start, int(dev[-1]) + 3)
    if start >= len(t) or t[-1] - t[start] < window:
        return None
    return float(t[start]), float(t[-1])


def _lowpass(t, x, fc):
    """Zero-phase Butterworth low-pass on a (possibly jittered) time base; a cut-off
    at or above the Nyquist frequency is an error (it used to be skipped silently)."""
    from scipy.signal import butter, sosfiltfilt

    if fc is None:
        return x
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if not 0 < fc < fs / 2:
        raise ValueError(f"low-pass cut-off {fc:g} Hz must be above 0 and below the Nyquist frequency "
                         f"{fs / 2:.4g} Hz (half the {fs:.4g} Hz median sample rate)")
    tu = np.arange(t[0], t[-1] + dt / 2, dt)
    if len(tu) < 10:  # sosfiltfilt pads 3 x 3 samples on each side of a 2nd-order filter
        raise ValueError(f"the IMU log is too short for the {fc:g}-Hz low-pass filter ({len(tu)} samples on its "
                         "grid; at least 10)")
    xu = np.interp(tu, t, x)
    sos = butter(2, fc / (fs / 2), output="sos")
    return np.interp(t, tu, sosfiltfilt(sos, xu))


def _level_rotation(g_vec):
    """Rotation matrix taking the measured gravity direction to +z."""
    g = np.asarray(g_vec, float)
    g = g / np.linalg.norm(g)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(g, z)
    s, c = np.linalg.norm(v), float(g @ z)
    if s < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * ((1 - c) / s**2)


def reconstruct(t, ax, ay, az=None, gz=None, *, method="gyro", stationary="auto",
                lowpass_hz=None, end_at_rest="auto", gravity_included=True, psi0=0.0,
                X0=0.0, Y0=0.0, level=True, gyro_bias="stationary",
                at_rest=True) -> Trajectory:
    """Trajectory from an IMU log (SI units: s, m/s^2, rad/s); see the module doc."""
    from scipy.integrate import cumulative_trapezoid

    t = np.asarray(t, float)
    ax, ay = np.asarray(ax, float), np.asarray(ay, float)
    az = None if az is None else np.asarray(az, float)
    gz = None if gz is None else np.asarray(gz, float)
    if method == "gyro" and gz is None:
        raise ValueError("method 'gyro' needs the gyro z rate")
    if method not in ("gyro", "paper"):
        raise ValueError(f"unknown method {method!r}")

    if stationary == "auto":
        acc3 = [ax, ay] + ([az] if az is not None else [])
        s0, s1 = detect_stationary(t, acc3, gz)
    else:
        s0, s1 = float(stationary[0]), float(stationary[1])
    w = (t >= s0) & (t <= s1)
    if w.sum() < 2:
        raise ValueError(f"stationary window [{s0}, {s1}] s holds fewer than 2 samples")
    ax, ay, gz, sd = _condition(t, w, ax, ay, az, gz, level, gravity_included, gyro_bias, lowpass_hz, at_rest)

    if method == "gyro":
        psi = psi0 + cumulative_trapezoid(gz, t, initial=0.0)
        c, s = np.cos(psi), np.sin(psi)
        awx, awy = c * ax - s * ay, s * ax + c * ay
    else:
        psi = None
        c0, s0_ = np.cos(psi0), np.sin(psi0)
        awx, awy = c0 * ax - s0_ * ay, s0_ * ax + c0 * ay

    vx = cumulative_trapezoid(awx, t, initial=0.0)
    vy = cumulative_trapezoid(awy, t, initial=0.0)

    rest = None
    if end_at_rest is True or end_at_rest == "auto":
        chans, sig, fl = [ax, ay], list(sd[:2]), [0.05, 0.05]
        if gz is not None:
            chans, sig, fl = chans + [gz], sig + [sd[2]], fl + [0.01]
        rest = detect_end_rest(t, chans, sig, floors=fl)
        if rest is None and end_at_rest is True:
            rest = (float(t[max(0, int(np.searchsorted(t, t[-1] - 0.3)))]), float(t[-1]))
    elif end_at_rest not in (False, None):
        rest = (float(end_at_rest[0]), float(end_at_rest[1]))
    if rest is not None:
        # velocity drift: linear in time from the end of the initial rest to the
        # start of the final rest (a constant residual acceleration bias); v = 0 at rest
        r0 = rest[0]
        wr = t >= r0
        if r0 <= s1 and not isinstance(end_at_rest, (bool, str)):
            raise ValueError(f"the final rest window starts at {r0:g} s, before the stationary window "
                             f"ends ({s1:g} s)")
        if wr.any() and r0 > s1:
            for v in (vx, vy):
                v_end = v[wr].mean()
                ramp = np.clip((t - s1) / (r0 - s1), 0.0, 1.0)
                v -= v_end * ramp
                v[wr] = 0.0

    X = X0 + cumulative_trapezoid(vx, t, initial=0.0)
    Y = Y0 + cumulative_trapezoid(vy, t, initial=0.0)
    return Trajectory(t, X, Y, psi, vx, vy, ax, ay, gz, (s0, s1), rest)


def _condition(t, w, ax, ay, az, gz, level, gravity_included, gyro_bias, lowpass_hz, at_rest):
    """Levelled, bias-free, low-passed body signals ``(ax, ay, gz, (sd_ax, sd_ay, sd_gz))``
    (the standard deviations over the stationary window ``w``, before it is zeroed)."""
    # level the sensor with the gravity direction seen at rest, then remove bias
    if level and az is not None and gravity_included:
        Rl = _level_rotation([ax[w].mean(), ay[w].mean(), az[w].mean()])
        a3 = Rl @ np.vstack([ax, ay, az])
        ax, ay = a3[0], a3[1]
        if gz is not None:
            # gyro x/y are not logged in the format; the z rate in the levelled frame is
            # dominated by the z rate (cos of the tilt) -- rescale by it
            gz = gz * Rl[2, 2]
    ax = ax - ax[w].mean()
    ay = ay - ay[w].mean()
    if gz is not None and gyro_bias == "stationary":
        gz = gz - gz[w].mean()
    elif gz is not None and gyro_bias not in ("none", None):
        gz = gz - float(gyro_bias)
    if lowpass_hz:
        ax, ay = _lowpass(t, ax, lowpass_hz), _lowpass(t, ay, lowpass_hz)
        if gz is not None:
            gz = _lowpass(t, gz, lowpass_hz)
    sd = (ax[w].std(), ay[w].std(), gz[w].std() if gz is not None else 0.0)
    # at rest the true signals are zero: zero them exactly in the initial window
    # (unless the window is only a bias-estimation window of a moving vehicle)
    if at_rest:
        ax, ay = np.where(w, 0.0, ax), np.where(w, 0.0, ay)
        if gz is not None:
            gz = np.where(w, 0.0, gz)
    return ax, ay, gz, sd
