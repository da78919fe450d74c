"""``generate``: the shipped synthetic experiments, made by a seeded "virtual
instrumented vehicle".  Same seed, same model -> byte-identical files.

The virtual vehicle is the model itself (the FMU, or tvharness.refmodel when asked)
with documented perturbations, standing in for the paper's real vehicle:

- mass +6 % (logger, battery and wiring on board), yaw inertia +10 %,
- rolling resistance mu_x +15 % and lateral resistance mu_y +10 %,
- DC motors: first-order lag tau = 0.12 s from the commanded to the actual sprocket
  speed, and the right track drags more than the left (Sec. 3 of the paper names it
  as the main source of deviation): the right sprocket turns 3 % slower than
  commanded, the left 0 %.

It carries an MPU6050 (tvharness.mpu6050: datasheet noise and offsets, mount tilt,
16-bit quantisation at ±2 g / ±250 °/s, 50 Hz serial logging with jitter).  Every
run starts with 1 s at rest (so the logger can remove bias and gravity) and ends
with at least 2 s at rest (zero-velocity update); the vehicle starts from rest, so
the metadata sets V0 = 0 (the paper's V0 = 0.228 m/s assumes a rolling start).

Thresholds come from the physics: the nominal model (what the harness checks) is
run on the same inputs; for each gated metric the deviation between nominal model
and the measurement is m_meas and between nominal model and the virtual vehicle's
true path m_true; threshold = 1.5 * max(m_meas, m_true) + 5 mm, rounded up to two
significant digits.  A model that drifts from the physics by more than that margin
fails the gate.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from . import textio
from . import mpu6050
from .compare import compare
from .experiment import FORMAT, load_experiment
from .metrics import trajectory_metrics
from .outdir import check_parent
from .refmodel import PAPER_PARAMETERS

SEED = 20240517
PERTURBATION = {"m": 1.06, "I": 1.10, "mu_x": 1.15, "mu_y": 1.10}
MOTOR_TAU = 0.12
GAIN_L, GAIN_R = 1.00, 0.97
REST_START, REST_END = 1.0, 2.0
ENC_RATE = 6.5
GATED = ("rmse_Y", "final_error", "cross_track_rms")
OUT_DT = 0.002  # grid of the actuator signal driven into the virtual vehicle

#: name -> (manoeuvre, description, [(duration, omega_L, omega_R)], inputs logged)
EXPERIMENTS = {
    "paper_forward": ("forward", "Paper manoeuvre (a): both tracks 4 rad/s for 10 s",
                      [(10.0, 4.0, 4.0)], "commanded", {"rmse_Y": 0.01177}),
    "paper_right": ("right corner", "Paper manoeuvre (b): left 4, right 2 rad/s for 10 s",
                    [(10.0, 4.0, 2.0)], "commanded", {"rmse_Y": 0.0797}),
    "paper_left": ("left corner", "Paper manoeuvre (c): left 2, right 4 rad/s for 10 s",
                   [(10.0, 2.0, 4.0)], "commanded", {"rmse_Y": 0.00734}),
    "stop_and_go": ("stop and go", "Forward 4 rad/s, stop, forward, stop, forward 3 rad/s",
                    [(2.0, 4.0, 4.0), (1.5, 0.0, 0.0), (2.0, 4.0, 4.0), (1.5, 0.0, 0.0), (2.0, 3.0, 3.0)],
                    "commanded", {}),
    "slalom": ("slalom", "Alternating right/left turns (4/2 and 2/4 rad/s); inputs are the "
                         "encoder-measured track surface speeds at 6.5 Hz (m/s), interpolated linearly",
               [(3.0, 4.0, 2.0), (6.0, 2.0, 4.0), (6.0, 4.0, 2.0), (3.0, 2.0, 4.0)], "measured", {}),
}


def schedule(segments):
    """Commanded (t, omega_L, omega_R) rows: rest, segments, rest; ends with the stop time."""
    rows = [(0.0, 0.0, 0.0)]
    t = REST_START
    for d, wl, wr in segments:
        rows.append((t, wl, wr))
        t += d
    rows.append((t, 0.0, 0.0))
    rows.append((t + REST_END, 0.0, 0.0))
    return np.array(rows)


def actuator(t, cmd):
    """Actual sprocket speeds: first-order lag of the commanded steps, gains L/R (exact)."""
    ct, cl, cr = cmd[:, 0], cmd[:, 1] * GAIN_L, cmd[:, 2] * GAIN_R
    out = []
    for c in (cl, cr):
        y = np.zeros_like(t)
        state, tp = 0.0, 0.0
        k = 0
        for j, tj in enumerate(t):
            while k + 1 < len(ct) and ct[k + 1] <= tj:
                state = c[k] + (state - c[k]) * math.exp(-(ct[k + 1] - tp) / MOTOR_TAU)
                tp = ct[k + 1]
                k += 1
            y[j] = c[k] + (state - c[k]) * math.exp(-(tj - tp) / MOTOR_TAU)
        out.append(y)
    return out


def specific_force(t, res):
    """What the accelerometer senses, from the body velocities on the fine grid:
    f = (u' - v r, v' + u r), then the MPU6050's 44 Hz low-pass (2nd-order, causal).

    Computed from the velocities rather than taken from the model's ``ax``/``ay``
    outputs: the FMU holds its inputs over a communication step, so with a stiff
    traction law the vehicle catches up with each held input within a fraction of a
    step and the instantaneous acceleration at the communication points is ~0 while
    the velocity ramps; the sensor's filter sees the average, which this is.
    """
    from scipy.signal import butter, lfilter
    u, v, r = res["vx"], res["vy"], res["yaw_rate"]
    fx = np.gradient(u, t) - v * r
    fy = np.gradient(v, t) + u * r
    dt = float(np.median(np.diff(t)))
    b, a = butter(2, mpu6050.DLPF_HZ / (0.5 / dt))
    return lfilter(b, a, fx), lfilter(b, a, fy)


def _ceil2(x):
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - 1
    return math.ceil(x / 10 ** e - 1e-9) * 10 ** e


def _write_csv(path, header, cols, fmts):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for row in zip(*cols):
            w.writerow([fm % v for fm, v in zip(fmts, row)])


def generate(out, model, model_label: str, seed: int = SEED, names=None, defaults=None) -> list[Path]:
    """Write the synthetic experiments into ``out``; ``model`` follows the
    compare.Model signature; ``defaults`` are the model's parameter values that the
    virtual vehicle perturbs (the FMU's start values; default: the paper's Table 1,
    :data:`tvharness.refmodel.PAPER_PARAMETERS`).  Returns the metadata paths."""
    defaults = PAPER_PARAMETERS if defaults is None else defaults
    out = Path(out)
    check_parent(out)  # not below a file (an OutputError, exit 2)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    # The synthetic runs stand in for the paper's recorded ones: the virtual vehicle and
    # the nominal model use the paper's lateral law (lateral_law = 0; the FMU's default is
    # law 1 since round 2). refmodel implements only that law.
    nominal = {"V0": 0.0, **({"lateral_law": 0} if "lateral_law" in defaults else {})}
    virtual = {**nominal, **{k: defaults[k] * f for k, f in PERTURBATION.items()}}
    for idx, (name, (manoeuvre, desc, segs, logged, paper)) in enumerate(EXPERIMENTS.items()):
        if names and name not in names:
            continue
        rng = np.random.default_rng([seed, idx])
        cmd = schedule(segs)
        T = float(cmd[-1, 0])
        t_act = np.round(np.arange(0.0, T + OUT_DT / 2, OUT_DT), 9)
        aL, aR = actuator(t_act, cmd)
        t_imu = mpu6050.sample_times(T, rng)
        fine = model(t_act, aL, aR, params=virtual, t_out=t_act, interpolation="linear")
        true = {k: np.interp(t_imu, t_act, fine[k]) for k in ("X", "Y", "psi", "yaw_rate")}
        fx, fy = specific_force(t_act, fine)
        errs = mpu6050.draw_errors(rng)
        raw = mpu6050.measure(np.interp(t_imu, t_act, fx), np.interp(t_imu, t_act, fy),
                              true["yaw_rate"], errs, rng)
        files, inputs = _write_logs(out, name, t_imu, raw, true, cmd, logged, T, defaults["r"])
        meta = _metadata(name, manoeuvre, desc, nominal, seed, model_label, errs, files, inputs)
        if paper:
            meta["paper_reference"] = {**paper, "source": "Ruslan et al., Table 3 (real vehicle)"}
        mpath = out / f"{name}.json"
        textio.write_json(mpath, meta, indent=2)
        meta["acceptance"] = _acceptance(mpath, model, model_label)
        textio.write_json(mpath, meta, indent=2)
        written.append(mpath)
    return written


def _write_logs(out: Path, name: str, t_imu, raw, true, cmd, logged: str, T: float, r: float):
    """The run's IMU, true-path and input logs: ``(files section, inputs section)``."""
    files = {}
    _write_csv(out / f"{name}.imu.csv", ["time", "ax", "ay", "az", "gz"],
               [t_imu, raw["ax"], raw["ay"], raw["az"], raw["gz"]],
               ["%.3f", "%.6f", "%.6f", "%.6f", "%.4f"])
    files["imu"] = {"path": f"{name}.imu.csv",
                    "units": {"time": "s", "ax": "g", "ay": "g", "az": "g", "gz": "deg/s"}}
    _write_csv(out / f"{name}.truth.csv", ["time", "X", "Y", "psi"],
               [t_imu, true["X"], true["Y"], true["psi"]], ["%.3f", "%.6f", "%.6f", "%.6f"])
    files["truth"] = {"path": f"{name}.truth.csv",
                      "units": {"time": "s", "X": "m", "Y": "m", "psi": "rad"}}
    if logged == "commanded":
        _write_csv(out / f"{name}.cmd.csv", ["time", "omega_L_cmd", "omega_R_cmd"],
                   [cmd[:, 0], cmd[:, 1], cmd[:, 2]], ["%.3f", "%.4f", "%.4f"])
        files["cmd"] = {"path": f"{name}.cmd.csv",
                        "units": {"time": "s", "omega_L_cmd": "rad/s", "omega_R_cmd": "rad/s"}}
        inputs = {"file": "cmd", "time": "time", "left": "omega_L_cmd", "right": "omega_R_cmd",
                  "source": "commanded", "interpolation": "previous"}
    else:
        t_enc = np.round(np.arange(0.0, T + 1e-9, 1.0 / ENC_RATE), 6)
        eL, eR = actuator(t_enc, cmd)
        q = 2 * math.pi / 360 / (1.0 / ENC_RATE)  # 360-count encoder: speed resolution
        vL = np.round(eL / q) * q * r
        vR = np.round(eR / q) * q * r
        _write_csv(out / f"{name}.enc.csv", ["time", "velL", "velR"], [t_enc, vL, vR],
                   ["%.6f", "%.6f", "%.6f"])
        files["enc"] = {"path": f"{name}.enc.csv", "units": {"time": "s", "velL": "m/s", "velR": "m/s"}}
        inputs = {"file": "enc", "time": "time", "left": "velL", "right": "velR",
                  "source": "measured", "interpolation": "linear"}
    return files, inputs


def _metadata(name, manoeuvre, desc, nominal, seed, model_label, errs, files, inputs) -> dict:
    """The experiment's metadata, before its thresholds."""
    return {
        "format": FORMAT,
        "name": name,
        "manoeuvre": manoeuvre,
        "description": desc + f". Synthetic: 1 s at rest, the manoeuvre, {REST_END:g} s at rest.",
        "vehicle": {"name": "paper mini tracked vehicle (Table 1)", "parameters": nominal,
                    "note": "V0 = 0: the recorded run starts from rest; lateral_law = 0: the paper's "
                            "Coulomb lateral law, with which the paper's runs were modelled"},
        "provenance": {
            "kind": "synthetic",
            "recorded_by": f"tvharness generate --seed {seed} (virtual instrumented vehicle)",
            "licence": "CC0-1.0",
            "virtual_vehicle_model": model_label,
            "seed": seed,
            "method": ("virtual vehicle = the model with perturbations "
                       + ", ".join(f"{k} x{v:g}" for k, v in PERTURBATION.items())
                       + f"; DC motor lag tau = {MOTOR_TAU:g} s; sprocket gains left {GAIN_L:g}, "
                         f"right {GAIN_R:g} (right track drags more); MPU6050 model: "
                         f"{mpu6050.RATE_HZ:g} Hz serial logging, jitter {mpu6050.JITTER_S * 1e3:g} ms, "
                         "ms time stamps, ±2 g / ±250 deg/s 16-bit, datasheet noise density and "
                         "offsets, mount tilt ≤ 1 deg. See tvharness/generate.py, tvharness/mpu6050.py."),
            "imu_errors": {"acc_offset_m_s2": [round(float(x), 6) for x in errs["acc_offset"]],
                           "gyro_offset_rad_s": round(float(errs["gyro_offset"]), 6),
                           "tilt_rad": [round(float(x), 6) for x in errs["tilt"]]},
        },
        "files": files,
        "inputs": inputs,
        "imu": {"file": "imu", "time": "time", "ax": "ax", "ay": "ay", "az": "az", "gz": "gz",
                "gravity": "included"},
        "truth": {"file": "truth", "time": "time", "X": "X", "Y": "Y", "psi": "psi"},
        "trajectory": "imu",
        "reconstruction": {"method": "gyro", "stationary": [0.0, 0.9], "lowpass_hz": 10.0,
                           "end_at_rest": "auto"},
        "acceptance": {"gate": True, "thresholds": {}},
    }


def _acceptance(mpath: Path, model, model_label: str) -> dict:
    """The acceptance section: thresholds from the physics (see the module doc)."""
    exp = load_experiment(mpath)
    c = compare(exp, model)
    tt = exp.truth
    nom = model(exp.inputs.t, exp.inputs.values["omega_L"], exp.inputs.values["omega_R"],
                params=exp.parameters, t_out=tt.t, interpolation=exp.interpolation)
    mt = trajectory_metrics(tt.values["X"], tt.values["Y"], nom["X"], nom["Y"])
    thr, basis = {}, {}
    for k in GATED:
        base = max(c.metrics[k], mt[k])
        thr[k] = _ceil2(1.5 * base + 0.005)
        basis[k] = {"model_vs_measured": round(c.metrics[k], 6), "model_vs_true_path": round(mt[k], 6)}
    return {
        "gate": True, "thresholds": thr,
        "rationale": "threshold = 1.5 * max(nominal model vs measurement, nominal model vs the "
                     "virtual vehicle's true path) + 5 mm, rounded up to 2 significant digits, "
                     "computed by the generator with " + model_label,
        "basis": basis,
    }
