"""Helpers and fixtures for the harness tests.

There is deliberately no conftest.py here: the repository's tests/ has its own, and
its tests do ``from conftest import ...``; two conftest modules would shadow each
other in one pytest run.  Test modules import the fixtures they use from here.
"""
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def kinematic_model(times, omega_L, omega_R, params=None, t_out=None, interpolation="previous"):
    """A stand-in model for tests that need no FMU: a no-slip differential drive."""
    p = {"r": 0.025, "b": 0.0925, "V0": 0.0, **(params or {})}
    times = np.asarray(times, float)
    t_out = times if t_out is None else np.asarray(t_out, float)
    tf = np.unique(np.concatenate([np.arange(times[0], t_out[-1] + 1e-3, 1e-3), t_out]))
    if interpolation == "linear":
        wl, wr = np.interp(tf, times, omega_L), np.interp(tf, times, omega_R)
    else:
        i = np.clip(np.searchsorted(times, tf, side="right") - 1, 0, len(times) - 1)
        wl, wr = np.asarray(omega_L)[i], np.asarray(omega_R)[i]
    u = p["r"] * (wl + wr) / 2
    yr = p["r"] * (wr - wl) / (2 * p["b"])
    from scipy.integrate import cumulative_trapezoid as ct
    psi = ct(yr, tf, initial=0)
    X, Y = ct(u * np.cos(psi), tf, initial=0), ct(u * np.sin(psi), tf, initial=0)
    ax = np.gradient(u, tf)
    res = np.empty(len(t_out), dtype=[(n, float) for n in ("time", "X", "Y", "psi", "vx", "vy", "yaw_rate", "ax", "ay")])
    res["time"] = t_out
    for n, v in (("X", X), ("Y", Y), ("psi", psi), ("vx", u), ("vy", 0 * u), ("yaw_rate", yr),
                 ("ax", ax), ("ay", u * yr)):
        res[n] = np.interp(t_out, tf, v)
    return res


def write_csv(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(str(x) for x in r) + "\n")



def previous_report(folder: Path, text: str) -> Path:
    """A previous `validate` report in ``folder`` (its report.html holds ``text``): one
    that a good run may replace, so that only the bad input keeps it."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.html").write_text(text)
    (folder / ".tvharness-output").write_text(json.dumps(
        {"format": "tvharness-output/1", "command": "validate", "files": ["report.html"]}))
    return folder


def built_fmu() -> Path:
    """The built FMU: $TV_FMU (set by the Makefile), else <repo>/dist/TrackedVehicle.fmu.
    Missing is a failure, not a skip."""
    p = Path(os.environ.get("TV_FMU", REPO / "dist" / "TrackedVehicle.fmu"))
    if not p.is_file():
        pytest.fail(f"FMU {p} not found: build it with `make fmu` (or set TV_FMU); `make test` does both")
    return p


@pytest.fixture
def fmu_path():
    return str(built_fmu())


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal row for row, floats bit for bit (NaN equal to NaN)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if ra.keys() != rb.keys():
            return False
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y or type(x) is not type(y):
                return False
    return True


@pytest.fixture
def pose_experiment(tmp_path):
    """A small valid experiment with a pose log; returns (meta_path, meta dict, writer)."""
    def make(meta_changes=None, rows=None, wL=4.0, wR=4.0, pose_fn=None):
        d = tmp_path / "exp"
        d.mkdir(exist_ok=True)
        t = np.round(np.arange(0, 2.0001, 0.05), 4)
        if rows is None:
            ref = kinematic_model(np.array([0.0]), np.array([wL]), np.array([wR]), t_out=t)
            X, Y, psi = ref["X"], ref["Y"], ref["psi"]
            if pose_fn:
                X, Y, psi = pose_fn(t, X, Y, psi)
            rows = [(f"{a:.4f}", 0.025 * wL, 0.025 * wR, f"{x * 1000:.6f}", f"{y * 1000:.6f}", f"{p:.6f}")
                    for a, x, y, p in zip(t, X, Y, psi)]
        write_csv(d / "run.csv", ["t", "vL", "vR", "X_mm", "Y_mm", "yaw"], rows)
        meta = {
            "format": "tvharness-experiment/1", "name": "tiny", "manoeuvre": "forward",
            "vehicle": {"parameters": {"V0": 0.0}},
            "provenance": {"kind": "synthetic", "recorded_by": "test", "licence": "CC0-1.0"},
            "files": {"run": {"path": "run.csv", "units": {"t": "s", "vL": "m/s", "vR": "m/s",
                                                           "X_mm": "mm", "Y_mm": "mm", "yaw": "rad"}}},
            "inputs": {"file": "run", "time": "t", "left": "vL", "right": "vR", "interpolation": "previous"},
            "pose": {"file": "run", "time": "t", "X": "X_mm", "Y": "Y_mm", "psi": "yaw"},
            "acceptance": {"gate": True, "thresholds": {"rmse_Y": 0.01}},
        }
        for k, v in (meta_changes or {}).items():
            meta[k] = v
        p = d / "tiny.json"
        p.write_text(json.dumps(meta, indent=1))
        return p
    return make


def imu_experiment(folder: Path, meta_changes=None, seed=3) -> Path:
    """A small IMU-only experiment (12 s, 100 Hz IMU with bias and noise, 6.5 Hz encoder
    speeds, at rest for the first and last second) in ``folder``; returns its metadata path.
    ``meta_changes`` replaces top-level keys of the metadata (e.g. "reconstruction")."""
    folder.mkdir(parents=True, exist_ok=True)
    t_enc = np.round(np.arange(0, 12.0, 1 / 6.5), 6)
    ramp = np.clip((t_enc - 1.0) / 2.0, 0, 1) * np.clip((10.0 - t_enc) / 2.0, 0, 1)
    wl, wr = 4.0 * ramp, 3.0 * ramp
    t_imu = np.round(np.arange(0, 11.99, 0.01), 4)
    ref = kinematic_model(t_enc, wl, wr, t_out=t_imu, interpolation="linear")
    rng = np.random.default_rng(seed)
    write_csv(folder / "enc.csv", ["t", "wl", "wr"], zip(t_enc, wl, wr))
    write_csv(folder / "imu.csv", ["t", "acc_x", "acc_y", "gyro_z"],
              zip(t_imu, ref["ax"] + 0.02 + rng.normal(0, 0.003, len(t_imu)),
                  -(ref["ay"] - 0.01 + rng.normal(0, 0.003, len(t_imu))),   # y axis mounted reversed
                  np.rad2deg(ref["yaw_rate"] + 0.002)))
    meta = {
        "format": "tvharness-experiment/1", "name": "imu_only", "manoeuvre": "gentle arc",
        "vehicle": {"parameters": {"V0": 0.0}},
        "provenance": {"kind": "synthetic", "recorded_by": "test", "licence": "CC0-1.0"},
        "files": {"enc": {"path": "enc.csv", "units": {"t": "s", "wl": "rad/s", "wr": "rad/s"}},
                  "imu": {"path": "imu.csv", "units": {"t": "s", "acc_x": "m/s^2", "acc_y": "m/s^2",
                                                       "gyro_z": "deg/s"}}},
        "inputs": {"file": "enc", "time": "t", "left": "wl", "right": "wr", "source": "measured",
                   "interpolation": "linear"},
        "imu": {"file": "imu", "time": "t", "ax": "acc_x", "ay": "-acc_y", "gz": "gyro_z", "gravity": "removed"},
        "reconstruction": {"method": "gyro", "stationary": [0, 0.9], "end_at_rest": "auto"},
        "acceptance": {"gate": True, "thresholds": {"rmse_Y": 0.01, "final_error": 0.02, "rmse_yaw_rate": 1e-3}},
    }
    meta.update(meta_changes or {})
    p = folder / "imu_only.json"
    p.write_text(json.dumps(meta))
    return p
