"""Synthetic calibration runs whose truth is known: the FMU simulated with given parameters on the
wheel inputs of shipped BorealTC runs, its yaw rate plus autocorrelated noise written as the gyro.

Each synthetic run is a copy of a shipped run (data/borealtc) with its IMU log replaced: the
FMU's yaw rate on the IMU's 100-Hz clock plus AR(1) noise (standard deviation ``sigma`` rad/s,
correlation time ``tau`` s), level accelerometer (0, 0, g), no low-pass, no gyro bias. The
inputs (wheel log) and the vehicle's parameters in the file (the importer's guesses: the starts)
are the shipped run's; the truth is only in the gyro (and in ``truth.json``, for the tests).
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np

from tvh_helpers import REPO

DATA = REPO / "data" / "borealtc"


def ar1(n: int, dt: float, sigma: float, tau: float, rng) -> np.ndarray:
    """AR(1) noise of standard deviation ``sigma`` and correlation time ``tau`` on ``n`` samples."""
    a = math.exp(-dt / tau) if tau > 0 else 0.0
    e = rng.normal(0.0, sigma * math.sqrt(1 - a * a), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sigma)
    for i in range(1, n):
        x[i] = a * x[i - 1] + e[i]
    return x


def make_run(stem: str, out_dir: Path, truth: dict, fmu, *, sigma=0.01, tau=0.3, seed=0, name=None,
             current_sigma=None) -> Path:
    """A synthetic copy of shipped run ``stem`` in ``out_dir`` (see the module doc); its metadata path.
    ``current_sigma`` (A): the wheel log's currents replaced too, by the FMU's own current outputs
    (``current_L``, ``current_R``, signed) plus white noise of that standard deviation."""
    from tvharness.calibrate import data as cdata
    from tvharness.calibrate.evaluate import RunInputs, simulate_task
    from tvharness.experiment import load_experiment
    from tvharness.fmu import FmuRunner

    out_dir = Path(out_dir)
    name = name or f"synthetic_{stem}"
    shutil.copy(DATA / f"{stem}.pro.csv", out_dir / f"{name}.pro.csv")
    meta = json.loads((DATA / f"{stem}.json").read_text())
    exp = load_experiment(DATA / f"{stem}.json", fmu=fmu)
    run = cdata.prepare(exp, 10.0)
    t_imu = np.round(np.arange(run.t_in[0], run.t_in[-1], 0.01), 6)
    with FmuRunner(fmu) as runner:
        sim = simulate_task(runner, RunInputs(run.t_in, run.omega_L, run.omega_R, run.interpolation, t_imu),
                            {**exp.parameters, **truth}, 0.0, ("yaw_rate",))
        cur = None
        if current_sigma is not None:
            t_pro = np.loadtxt(DATA / f"{stem}.pro.csv", delimiter=",", skiprows=1)[:, 0]
            cur = simulate_task(runner, RunInputs(run.t_in, run.omega_L, run.omega_R, run.interpolation, t_pro),
                                {**exp.parameters, **truth}, 0.0, ("current_L", "current_R"))
            assert not isinstance(cur, str), cur
    assert not isinstance(sim, str), sim
    rng = np.random.default_rng(seed)
    if cur is not None:
        _write_currents(out_dir / f"{name}.pro.csv", cur, current_sigma, rng)
    gz = sim["yaw_rate"] + ar1(len(t_imu), 0.01, sigma, tau, rng)
    with open(out_dir / f"{name}.imu.csv", "w") as f:
        f.write("time,wz,ax,ay,az\n")
        for t, g in zip(t_imu, gz):
            f.write(f"{t:.2f},{g:.7f},0.0,0.0,9.81\n")
    meta["name"] = name
    meta["provenance"] = {**meta["provenance"], "kind": "synthetic",
                          "synthetic": {"truth": truth, "sigma_rad_s": sigma, "tau_s": tau, "seed": seed,
                                        "from": stem}}
    meta["files"]["imu"]["path"] = f"{name}.imu.csv"
    meta["files"]["pro"]["path"] = f"{name}.pro.csv"
    if cur is not None:
        meta["currents"]["sense"] = "signed"
    rc = meta["reconstruction"]
    rc.pop("lowpass_hz", None)
    rc["gyro_bias"] = "none"
    p = out_dir / f"{name}.json"
    p.write_text(json.dumps(meta, indent=1))
    return p


def _write_currents(path: Path, cur: dict, sigma: float, rng) -> None:
    """The wheel log's currents (columns curL, curR) replaced by the FMU's, plus noise."""
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    il, ir = head.index("curL"), head.index("curR")
    out = [lines[0]]
    for k, line in enumerate(lines[1:]):
        f = line.split(",")
        f[il] = f"{cur['current_L'][k] + rng.normal(0, sigma):.3f}"
        f[ir] = f"{cur['current_R'][k] + rng.normal(0, sigma):.3f}"
        out.append(",".join(f))
    path.write_text("\n".join(out) + "\n")
