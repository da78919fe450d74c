"""Run the model on an experiment's inputs and compare with its measurements.

A run the FMU refuses (an error status, e.g. a parameter rejected at
initialisation) is a :class:`ModelError` carrying the FMU's own logged message; what
the model prints (an FMU's log through fmpy) is passed on to the ``log`` callable a
line at a time, tagged with the experiment, never swallowed.  A reconstruction the IMU
log cannot support is an ExperimentError at the ``reconstruction`` section.  When
the IMU looks at rest while the tracks are commanded to move, the comparison gets a
warning (shown in the report).
"""
from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import imu as imu_mod
from .errors import ExperimentError, InputError
from .experiment import MOVING_AT_REST_S, Experiment, key_position, metadata_text
from .metrics import check_thresholds, signal_metrics, trajectory_metrics
from .timing import DRIFT_S, experiment_lag

#: model(times, omega_L, omega_R, params=..., t_out=..., interpolation=...) -> structured array
Model = Callable[..., np.ndarray]
OUTPUTS = ("X", "Y", "psi", "vx", "vy", "yaw_rate", "ax", "ay")


@dataclass
class Comparison:
    experiment: Experiment
    t: np.ndarray                       # comparison times
    model: np.ndarray                   # structured array at t
    measured: dict                      # X, Y, psi (may be missing), signals
    reconstruction: imu_mod.Trajectory | None
    metrics: dict
    violations: list = field(default_factory=list)
    truth_error: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)    # the experiment's and the comparison's
    #: reported figures besides the metrics: "time_alignment" (tvharness.timing, the lag left
    #: between the wheel log and the gyro), "baselines" (validate --baselines)
    extra: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return not self.violations

    @property
    def gated_failure(self) -> bool:
        return self.experiment.gate and bool(self.violations)


def fmu_model(runner, progress=None) -> Model:
    """Adapt a :class:`tvharness.fmu.FmuRunner` to the Model signature (``progress``: see
    :meth:`~tvharness.fmu.FmuRunner.run`)."""
    def model(times, omega_L, omega_R, params=None, t_out=None, interpolation="previous"):
        return runner.simulate(times, omega_L, omega_R, params=params, outputs=OUTPUTS,
                               interpolation=interpolation, t_out=t_out, progress=progress)
    return model


def model_params(exp: Experiment) -> dict:
    return dict(exp.parameters)


class ModelError(InputError):
    """The model (the FMU) refused to run an experiment: names it, with the FMU's log."""


def _fmu_refusal(e: Exception, log: str) -> bool:
    """An error status of the FMU (not a bug of the harness): fmpy's FMICallException,
    a failed fmi2DoStep, or anything raised after the FMU logged an error."""
    name = type(e).__name__.lower()
    if "fmi" in name or "fmu" in name or "fmi2" in str(e):  # fmpy's FMICallException, a runner's FmuError
        return True
    return any(line.startswith(("[ERROR]", "[FATAL]")) for line in log.splitlines())


def run_model(exp: Experiment, model: Model, t_out, log=None) -> np.ndarray:
    """``model`` on the experiment's inputs, sampled at ``t_out``.  What it prints (the
    FMU's log through fmpy) goes to ``log`` a line at a time, tagged with the experiment;
    an error status of the FMU becomes a ModelError with that log."""
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            return model(exp.inputs.t, exp.inputs.values["omega_L"], exp.inputs.values["omega_R"],
                         params=model_params(exp), t_out=t_out, interpolation=exp.interpolation)
    except Exception as e:
        log = buf.getvalue()
        if not _fmu_refusal(e, log):
            raise
        lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
        said = "; ".join(lines) if lines else "(the FMU logged nothing)"
        params = ", ".join(f"{k} = {v!r}" for k, v in exp.parameters.items()) or "none"
        raise ModelError(f"{exp.meta_path}: the FMU refused to run experiment '{exp.name}' ({e}). "
                         f"The FMU said: {said}. Vehicle parameters: {params}") from None
    finally:
        for ln in buf.getvalue().splitlines():
            if ln.strip() and log is not None:
                log(f"fmu log ({exp.name}): {ln.strip()}")


def reconstruct(exp: Experiment, **kw):
    """:func:`tvharness.imu.reconstruct` of the experiment's IMU log; its ValueError
    becomes an ExperimentError at the metadata's ``reconstruction`` section."""
    try:
        return imu_mod.reconstruct(**kw)
    except ValueError as e:
        line, col = key_position(metadata_text(exp), "reconstruction")
        raise ExperimentError(exp.meta_path, line, col, f"reconstruction of the IMU log "
                                                         f"{exp.imu.file.name}: {e}") from None


def commanded_motion(exp: Experiment, t0: float, t1: float) -> tuple[float, float]:
    """(seconds of [t0, t1] in which a track is commanded to move, largest |omega| there)."""
    t = exp.inputs.t
    wl, wr = exp.inputs.values["omega_L"], exp.inputs.values["omega_R"]
    n = int(np.clip((t1 - t0) / 1e-3, 2, 20000))
    g = np.linspace(t0, t1, n)
    if exp.interpolation == "linear":
        ul, ur = np.interp(g, t, wl), np.interp(g, t, wr)
    else:
        i = np.clip(np.searchsorted(t, g, side="right") - 1, 0, len(t) - 1)
        ul, ur = wl[i], wr[i]
    u = np.maximum(np.abs(ul), np.abs(ur))
    u = np.where(g >= t[0], u, 0.0)  # before the first input row nothing is commanded
    thr = max(0.05 * float(np.max(np.maximum(np.abs(wl), np.abs(wr)))), 1e-3)
    moving = u > thr
    return float(np.count_nonzero(moving)) * (t1 - t0) / n, float(u.max())


def rest_cross_check(exp: Experiment, recon) -> list[str]:
    """Warnings where the IMU says "at rest" (the stationary window, the final rest)
    while the tracks are commanded to move."""
    out = []
    if not exp.reconstruction.at_rest:
        return out
    windows = [("stationary window", recon.stationary,
                "detected" if exp.reconstruction.stationary == "auto" else "declared")]
    if recon.end_rest is not None:
        windows.append(("final rest", recon.end_rest,
                        "detected" if not isinstance(exp.reconstruction.end_at_rest, list) else "declared"))
    for what, (a, b), how in windows:
        dur, peak = commanded_motion(exp, a, b)
        if dur > MOVING_AT_REST_S:
            out.append(f"{exp.meta_path}: warning: the IMU looks at rest from {a:.3g} to {b:.3g} s ({how} {what}), "
                       f"but the tracks are commanded to move for {dur:.3g} s of it (|omega| up to {peak:.3g} "
                       "rad/s): the bias, gravity and drift removed there are wrong if the vehicle moved; check "
                       "the time bases, or declare reconstruction.stationary / end_at_rest")
    return out


def compare(exp: Experiment, model: Model, log=None) -> Comparison:
    """Drive ``model`` with the experiment's inputs, sample it at the measurement times,
    reconstruct the measured trajectory if it comes from the IMU, compute the metrics
    (``log``: see :func:`run_model`)."""
    t_meas = exp.measurement_times()
    # the model starts at the first input time; compare only where both exist
    t_meas = t_meas[(t_meas >= exp.inputs.t[0])]
    sim = run_model(exp, model, t_meas, log)
    measured: dict = {}
    recon = None
    p = exp.start_values
    metrics: dict = {}
    warnings = list(exp.warnings)

    if exp.imu is not None:
        iv = exp.imu.values
        rc = exp.reconstruction
        recon = reconstruct(
            exp, t=exp.imu.t, ax=iv["ax"], ay=iv["ay"], az=iv.get("az"), gz=iv.get("gz"),
            method=rc.method if "gz" in iv else "paper", stationary=rc.stationary,
            lowpass_hz=rc.lowpass_hz, end_at_rest=rc.end_at_rest,
            gravity_included=exp.gravity_included, psi0=p.get("psi0", 0.0), X0=p.get("X0", 0.0), Y0=p.get("Y0", 0.0),
            gyro_bias=rc.gyro_bias, at_rest=rc.at_rest)
        warnings += rest_cross_check(exp, recon)
        sel = exp.imu.t >= exp.inputs.t[0]
        if exp.trajectory != "imu":
            # signals compared at the imu times: sample the model there too
            sim_imu = run_model(exp, model, exp.imu.t[sel], log)
        else:
            sim_imu = sim
        measured["imu_t"] = exp.imu.t[sel]
        measured["ax"], measured["ay"] = recon.ax_body[sel], recon.ay_body[sel]
        measured["gz"] = None if recon.gz is None else recon.gz[sel]
        measured["model_imu"] = sim_imu
        metrics.update(signal_metrics(measured["gz"], sim_imu["yaw_rate"], measured["ax"], sim_imu["ax"],
                                      measured["ay"], sim_imu["ay"]))

    if exp.trajectory == "pose":
        sel = exp.pose.t >= exp.inputs.t[0]
        measured.update({k: v[sel] for k, v in exp.pose.values.items()})
    elif exp.trajectory == "imu":
        sel = exp.imu.t >= exp.inputs.t[0]
        measured["X"], measured["Y"] = recon.X[sel], recon.Y[sel]
        measured["psi"] = None if recon.psi is None else recon.psi[sel]
    if exp.trajectory != "none":
        metrics.update(trajectory_metrics(measured["X"], measured["Y"], sim["X"], sim["Y"],
                                          measured.get("psi"), sim["psi"]))

    truth_error = {}
    if exp.truth is not None and exp.trajectory != "none":
        tx = np.interp(t_meas, exp.truth.t, exp.truth.values["X"])
        ty = np.interp(t_meas, exp.truth.t, exp.truth.values["Y"])
        e = np.hypot(measured["X"] - tx, measured["Y"] - ty)
        truth_error = {"measurement_vs_truth_rms": float(np.sqrt(np.mean(e * e))),
                       "measurement_vs_truth_max": float(e.max())}
        measured["truth_X"], measured["truth_Y"] = tx, ty

    extra = {}
    if exp.imu is not None and "gz" in exp.imu.values:
        lag = experiment_lag(exp)
        extra["time_alignment"] = lag.as_dict()
        if lag.identifiable and abs(lag.lag) > DRIFT_S:
            warnings.append(f"{exp.meta_path}: warning: after the files' time offsets the gyro still follows the "
                            f"wheel log by {lag.lag:+.2f} s (cross-correlation {lag.correlation:.2f}): a clock "
                            "offset? (files.<id>.time_offset, or tvharness import borealtc)")
        for note in lag.notes:
            warnings.append(f"{exp.meta_path}: warning: time alignment: {note}")
    return Comparison(exp, t_meas, sim, measured, recon, metrics,
                      check_thresholds(metrics, exp.thresholds), truth_error, warnings, extra)
