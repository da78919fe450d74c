"""What users would pick instead of the dynamic model, and one way to score them all.

On a run's comparison grid (:class:`tvharness.calibrate.data.CalRun`), with the track
surface speeds ``v_L``, ``v_R`` (m/s):

- ``kinematic``: the ideal differential drive, yaw rate ``(v_R - v_L) / B`` with the
  vehicle's track width ``B = 2 b``;
- ``B_eff``: the same with an effective track width fitted on the training runs'
  gyro by least squares: ``1/B_eff = sum(dv * gz) / sum(dv^2)``;
- ``ICR``: the kinematic model of Mandow et al. (2007, "Experimental kinematics for
  wheeled skid-steer mobile robots", IROS) with the instantaneous centres of rotation
  of the two tracks at ``y_L``, ``y_R`` and the vehicle's at ``x_ICR``:
  ``omega = (v_R - v_L) / (y_L - y_R)``, ``v_x = (v_R y_L - v_L y_R) / (y_L - y_R)``,
  ``v_y = x_ICR omega``. Fitted on the training runs: ``y_L - y_R`` on the gyro (the
  same least squares as B_eff: the ICR model's yaw rate and heading are those of a B_eff
  model, whatever the ICRs' asymmetry), then ``y_L + y_R`` and ``x_ICR`` on the lateral
  acceleration ``a_y = v_x omega + x_ICR d(omega)/dt`` (linear least squares); it is
  scored on ``a_y`` too.

None of them predicts a force, so none predicts the motor currents; the FMU does (its own
outputs ``current_L``, ``current_R`` when it has them, else through the fitted current model).
What a user would pick for the currents instead is the kinematic regression
``current regression``: per side ``I = a + b |v_side| + c |v_R - v_L|`` (three terms, linear least
squares on the training runs; :func:`fit_current_regression`). :func:`score` computes, per run and model: yaw-rate
RMSE, heading RMSE and final heading error (the heading as its change from the first
grid point, **never wrapped**: a model that turns one revolution too many is 2 pi off),
a_y RMSE, and motor-current RMSE and R^2 where the model predicts currents.
"""
from __future__ import annotations

import math

import numpy as np

#: the fine grid (s) on which kinematic yaw rates are integrated to a heading
FINE_S = 0.01


def _fine(run):
    tf = np.arange(run.t[0], run.t[-1] + FINE_S / 2, FINE_S)
    return tf, run.surface_speeds(tf)


def kinematic(run, B: float) -> dict:
    """Yaw rate, heading and a_y of the differential drive with track width ``B`` (m)."""
    from scipy.integrate import cumulative_trapezoid

    tf, (vl, vr) = _fine(run)
    w = (vr - vl) / B
    psi = cumulative_trapezoid(w, tf, initial=0.0)
    vx = 0.5 * (vl + vr)
    return {"yaw_rate": np.interp(run.t, tf, w), "psi": np.interp(run.t, tf, psi),
            "ay": np.interp(run.t, tf, vx * w)}


def fit_beff(runs) -> float:
    """B_eff (m) by least squares of the gyro on (v_R - v_L) / B_eff over ``runs``."""
    num = den = 0.0
    for r in runs:
        if "yaw_rate" not in r.meas:
            continue
        vl, vr = r.surface_speeds()
        dv = vr - vl
        num += float(dv @ dv)
        den += float(dv @ r.meas["yaw_rate"])
    if den <= 0 or num <= 0:
        return math.nan
    return num / den


def fit_icr(runs, B_eff: float) -> dict:
    """Mandow's ICR parameters y_L, y_R (m, left positive) and x_ICR (m) on ``runs``
    (see the module doc)."""
    rows, rhs = [], []
    for r in runs:
        if "ay" not in r.meas:
            continue
        tf, (vl, vr) = _fine(r)
        w = (vr - vl) / B_eff
        vbar = 0.5 * (vl + vr)
        wd = np.gradient(w, tf)
        rows.append(np.column_stack([np.interp(r.t, tf, 0.5 * w * w), np.interp(r.t, tf, wd)]))
        rhs.append(r.meas["ay"] - np.interp(r.t, tf, vbar * w))
    if not rows or not math.isfinite(B_eff):
        S, x = 0.0, 0.0
    else:
        A, y = np.vstack(rows), np.concatenate(rhs)
        (S, x), *_ = np.linalg.lstsq(A, y, rcond=None)
        S, x = float(S), float(x)
    return {"y_L": 0.5 * (S + B_eff), "y_R": 0.5 * (S - B_eff), "x_ICR": x}


def icr(run, p: dict) -> dict:
    from scipy.integrate import cumulative_trapezoid

    tf, (vl, vr) = _fine(run)
    D = p["y_L"] - p["y_R"]
    w = (vr - vl) / D
    vx = (vr * p["y_L"] - vl * p["y_R"]) / D
    wd = np.gradient(w, tf)
    psi = cumulative_trapezoid(w, tf, initial=0.0)
    return {"yaw_rate": np.interp(run.t, tf, w), "psi": np.interp(run.t, tf, psi),
            "ay": np.interp(run.t, tf, vx * w + p["x_ICR"] * wd)}


def fit_current_regression(runs) -> dict | None:
    """``{"L": (a, b, c), "R": (a, b, c)}`` of ``I = a + b |v_side| + c |v_R - v_L|`` per side by
    linear least squares over ``runs`` (those with currents; None without any)."""
    rows = {"L": ([], []), "R": ([], [])}
    for r in runs:
        if "current_L" not in r.meas:
            continue
        vl, vr = r.surface_speeds()
        dv = np.abs(vr - vl)
        for side, v in (("L", vl), ("R", vr)):
            rows[side][0].append(np.column_stack([np.ones_like(v), np.abs(v), dv]))
            rows[side][1].append(r.meas[f"current_{side}"])
    if not rows["L"][0]:
        return None
    out = {}
    for side, (A, y) in rows.items():
        coef, *_ = np.linalg.lstsq(np.vstack(A), np.concatenate(y), rcond=None)
        out[side] = tuple(float(x) for x in coef)
    return out


def current_regression(run, coef: dict) -> dict:
    """The regression's currents on ``run`` (a prediction with currents only)."""
    vl, vr = run.surface_speeds()
    dv = np.abs(vr - vl)
    return {f"current_{side}": coef[side][0] + coef[side][1] * np.abs(v) + coef[side][2] * dv
            for side, v in (("L", vl), ("R", vr))}


def fmu_prediction(sim: dict, current_model=None, run=None) -> dict:
    """An FMU simulation (outputs on the grid) as a prediction to score: its own currents when
    it has them (as ``run``'s current log reads them: its ``currents.sense``), else through
    ``current_model`` (a0, a1)."""
    out = {"yaw_rate": np.asarray(sim["yaw_rate"]), "psi": np.asarray(sim["psi"]) - sim["psi"][0],
           "ay": np.asarray(sim["ay"])}
    if "current_L" in sim and "current_R" in sim:
        il, ir = np.asarray(sim["current_L"]), np.asarray(sim["current_R"])
        out["current_L"], out["current_R"] = run.sensed(il, ir) if run is not None else (il, ir)
    elif current_model is not None and "F_TL" in sim:
        a0, a1 = current_model
        out["current_L"] = a0 + a1 * np.abs(sim["F_TL"])
        out["current_R"] = a0 + a1 * np.abs(sim["F_TR"])
    return out


def _rmse(e) -> float:
    e = np.asarray(e)
    return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def score(run, pred: dict) -> dict:
    """The metrics of one prediction on one run (see the module doc); NaN where the model
    or the run has no such signal."""
    m = run.meas
    out = {"rmse_yaw_rate": math.nan, "rmse_heading": math.nan, "final_heading_error": math.nan,
           "rmse_ay": math.nan, "rmse_current": math.nan, "r2_current": math.nan}
    if "yaw_rate" in m and "yaw_rate" in pred:
        out["rmse_yaw_rate"] = _rmse(pred["yaw_rate"] - m["yaw_rate"])
        e = pred["psi"] - m["heading"]
        out["rmse_heading"] = _rmse(e)
        out["final_heading_error"] = float(abs(e[-1]))
    if "ay" in m and "ay" in pred:
        out["rmse_ay"] = _rmse(pred["ay"] - m["ay"])
    if "current_L" in m and "current_L" in pred:
        I = np.concatenate([m["current_L"], m["current_R"]])
        P = np.concatenate([pred["current_L"], pred["current_R"]])
        out["rmse_current"] = _rmse(P - I)
        ss = float(np.sum((I - I.mean()) ** 2))
        out["r2_current"] = 1.0 - float(np.sum((P - I) ** 2)) / ss if ss > 0 else math.nan
    return out


#: the models of the comparison, in the order of the report's columns
MODELS = ("kinematic", "B_eff", "ICR", "current regression", "FMU default", "FMU calibrated")
METRICS = ("rmse_yaw_rate", "rmse_heading", "final_heading_error", "rmse_ay", "rmse_current", "r2_current")
METRIC_UNITS = {"rmse_yaw_rate": "rad/s", "rmse_heading": "rad", "final_heading_error": "rad",
                "rmse_ay": "m/s^2", "rmse_current": "A", "r2_current": "1"}


def fit_baselines(train) -> dict:
    """The kinematic baselines fitted on the training runs (the current regression: None when
    they have no currents)."""
    beff = fit_beff(train)
    return {"B_eff": beff, "icr": fit_icr(train, beff), "current_regression": fit_current_regression(train)}


def baseline_predictions(run, B: float, fitted: dict) -> dict:
    """``{model: prediction}`` of the three kinematic models on ``run``."""
    out = {"kinematic": kinematic(run, B)}
    if math.isfinite(fitted.get("B_eff", math.nan)):
        out["B_eff"] = kinematic(run, fitted["B_eff"])
        out["ICR"] = icr(run, fitted["icr"])
    if fitted.get("current_regression") and "current_L" in run.meas:
        out["current regression"] = current_regression(run, fitted["current_regression"])
    return out
