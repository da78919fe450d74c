"""What a calibration compares: each run's inputs and measured signals on one time grid.

:func:`prepare` turns a loaded :class:`tvharness.experiment.Experiment` into a
:class:`CalRun`: the inputs (its file time offsets applied), the comparison grid
(``sample_hz`` over the span where the inputs and every measured signal exist, less
the largest fitted time offset at each end, so that shifted inputs still cover it),
and the measured signals on that grid:

- ``yaw_rate``: the gyro as ``validate`` sees it (levelled, bias removed as the
  experiment's reconstruction section says, low-passed), interpolated;
- ``heading``: the integral of that yaw rate from the first grid point (the model's
  heading is compared as its change from the same point; nothing is wrapped);
- ``ax``, ``ay``: the levelled, bias-free, low-passed accelerometer;
- ``currents``: the two motor currents (linear interpolation of their log);
- ``X``, ``Y``: the pose log, when there is one.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


from ..compare import reconstruct
from ..currents import sensed
from ..errors import ExperimentError

#: FMU outputs each signal needs
OUTPUTS = {"yaw_rate": ("yaw_rate",), "heading": ("psi",), "ax": ("ax",), "ay": ("ay",),
           "currents": ("F_TL", "F_TR"), "X": ("X",), "Y": ("Y",)}
#: outputs the report always wants (plots, baselines)
REPORT_OUTPUTS = ("yaw_rate", "psi", "ax", "ay", "F_TL", "F_TR", "vx")


@dataclass
class CalRun:
    name: str
    meta_path: Path
    digest: str                       # SHA-256 over the metadata and data files
    t_in: np.ndarray                  # input times (file offsets applied)
    omega_L: np.ndarray
    omega_R: np.ndarray
    interpolation: str
    sprocket_r: float                 # m: surface speed = r * omega
    params: dict                      # the experiment's vehicle parameters (checked against the FMU)
    t: np.ndarray                     # the comparison grid
    meas: dict                        # signal -> array on t
    file_offsets: dict = field(default_factory=dict)
    time_map: list = field(default_factory=list)   # the input file's time map ([t, offset] knots), if any
    current_sense: str = "signed"     # what the current log measures of the armature currents (tvharness.currents)
    warnings: list = field(default_factory=list)
    provenance: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def surface_speeds(self, t=None):
        """(v_L, v_R) in m/s on ``t`` (default: the grid), interpolated as the inputs are."""
        t = self.t if t is None else t
        if self.interpolation == "linear":
            wl, wr = np.interp(t, self.t_in, self.omega_L), np.interp(t, self.t_in, self.omega_R)
        else:
            i = np.clip(np.searchsorted(self.t_in, t, side="right") - 1, 0, len(self.t_in) - 1)
            wl, wr = self.omega_L[i], self.omega_R[i]
        return self.sprocket_r * wl, self.sprocket_r * wr

    def omegas(self, t=None):
        """(omega_L, omega_R) in rad/s on ``t`` (default: the grid)."""
        vl, vr = self.surface_speeds(t)
        return vl / self.sprocket_r, vr / self.sprocket_r

    def sensed(self, current_L, current_R):
        """The model's armature currents on the grid as this run's current log reads them."""
        wl, wr = self.omegas()
        return sensed(current_L, wl, self.current_sense), sensed(current_R, wr, self.current_sense)


def content_digest(exp) -> str:
    """SHA-256 of the metadata file and every data file it names (in a fixed order)."""
    h = hashlib.sha256()
    files = [exp.meta_path] + sorted({s.file for s in (exp.inputs, exp.pose, exp.imu, exp.currents, exp.truth)
                                      if s is not None}, key=str)
    for f in files:
        h.update(Path(f).name.encode() + b"\0")
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def prepare(exp, sample_hz: float, margin: float = 0.0, signals=None) -> CalRun:
    """The :class:`CalRun` of a loaded (and parameter-checked) experiment; ``margin``: seconds
    kept free at both ends of the grid (the largest fitted time offset). ExperimentError when
    the logs leave no common span."""
    from scipy.integrate import cumulative_trapezoid

    t_in = exp.inputs.t
    spans = [(float(t_in[0]), float(t_in[-1]))]
    meas_src = {}
    if exp.imu is not None:
        iv, rc = exp.imu.values, exp.reconstruction
        p = exp.start_values
        recon = reconstruct(
            exp, t=exp.imu.t, ax=iv["ax"], ay=iv["ay"], az=iv.get("az"), gz=iv.get("gz"),
            method=rc.method if "gz" in iv else "paper", stationary=rc.stationary, lowpass_hz=rc.lowpass_hz,
            end_at_rest=rc.end_at_rest, gravity_included=exp.gravity_included, psi0=p.get("psi0", 0.0),
            gyro_bias=rc.gyro_bias, at_rest=rc.at_rest)
        spans.append((float(exp.imu.t[0]), float(exp.imu.t[-1])))
        meas_src["ax"] = (exp.imu.t, recon.ax_body)
        meas_src["ay"] = (exp.imu.t, recon.ay_body)
        if recon.gz is not None:
            meas_src["yaw_rate"] = (exp.imu.t, recon.gz)
    if exp.currents is not None:
        spans.append((float(exp.currents.t[0]), float(exp.currents.t[-1])))
        meas_src["currents"] = (exp.currents.t, exp.currents.values["left"], exp.currents.values["right"])
    if exp.pose is not None:
        spans.append((float(exp.pose.t[0]), float(exp.pose.t[-1])))
        meas_src["X"] = (exp.pose.t, exp.pose.values["X"])
        meas_src["Y"] = (exp.pose.t, exp.pose.values["Y"])
    a = max(s[0] for s in spans) + margin
    b = min(s[1] for s in spans) - margin
    dt = 1.0 / sample_hz
    if not b - a >= 10 * dt:
        raise ExperimentError(exp.meta_path, 1, 0, f"experiment '{exp.name}': its logs overlap for "
                                                   f"{max(b - a, 0):.3g} s only (inputs {spans[0][0]:g} to "
                                                   f"{spans[0][1]:g} s" + (f", less {margin:g} s at each end for "
                                                                           "fitted time offsets" if margin else "")
                                                   + "): nothing to calibrate on (do the logs share a time base?)")
    t = a + dt * np.arange(int(math.floor((b - a) / dt + 1e-9)) + 1)
    meas = {}
    for k, src in meas_src.items():
        if k == "currents":
            meas["current_L"] = np.interp(t, src[0], src[1])
            meas["current_R"] = np.interp(t, src[0], src[2])
        else:
            meas[k] = np.interp(t, src[0], src[1])
    if "yaw_rate" in meas_src:
        ti, g = meas_src["yaw_rate"]
        psi = cumulative_trapezoid(g, ti, initial=0.0)
        h = np.interp(t, ti, psi)
        meas["heading"] = h - h[0]
    r = exp.start_values.get("r")
    if not (isinstance(r, (int, float)) and r > 0):
        raise ExperimentError(exp.meta_path, 1, 0, f"experiment '{exp.name}': no sprocket radius r")
    return CalRun(name=exp.name, meta_path=Path(exp.meta_path), digest=content_digest(exp), t_in=np.asarray(t_in),
                  omega_L=np.asarray(exp.inputs.values["omega_L"]), omega_R=np.asarray(exp.inputs.values["omega_R"]),
                  interpolation=exp.interpolation, sprocket_r=float(r), params=dict(exp.parameters), t=t, meas=meas,
                  file_offsets=dict(exp.time_offsets), warnings=list(exp.warnings),
                  time_map=list(getattr(exp, "time_maps", {}).get(input_file_id(exp), [])),
                  current_sense=getattr(exp, "current_sense", "signed"),
                  provenance=dict(exp.provenance))


def input_file_id(exp) -> str | None:
    """The id of the file the inputs (wheel speeds) come from."""
    return ((exp.meta or {}).get("inputs") or {}).get("file")


def has_rate(exp) -> bool:
    """Whether the inputs' clock has a rate: a time map of two knots or more."""
    return len(getattr(exp, "time_maps", {}).get(input_file_id(exp), [])) >= 2


def margin_of(exp, offset_max: float, rate_max: float, fit: bool) -> float:
    """Seconds kept free at each end of a training run's grid for its fitted offset (and rate)."""
    if not fit:
        return 0.0
    t = exp.inputs.t
    return offset_max + (rate_max * 0.5 * float(t[-1] - t[0]) if has_rate(exp) else 0.0)


def available(run: CalRun) -> set:
    """The objective signals this run can be compared on."""
    have = set()
    for s in ("yaw_rate", "heading", "ax", "ay", "X", "Y"):
        if s in run.meas:
            have.add(s)
    if "current_L" in run.meas:
        have.add("currents")
    return have
