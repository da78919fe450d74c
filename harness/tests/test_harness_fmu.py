"""End-to-end with the built FMU (env TV_FMU; missing is a failure, see conftest)."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvh_helpers import REPO, fmu_path  # noqa: F401 (fixture)
from tvharness.errors import EXIT_GATE, EXIT_OK
from tvharness.runner import FmuRunner, simulate

EXPERIMENTS = REPO / "experiments"


def test_runner_paper_forward_and_reuse(fmu_path):
    t = np.round(np.arange(0, 10.0001, 0.05), 6)
    with FmuRunner(fmu_path) as r:
        a = r.simulate(t, np.full_like(t, 4.0), np.full_like(t, 4.0))
        b = r.simulate(t, np.full_like(t, 4.0), np.full_like(t, 2.0))
        c = r.simulate(t, np.full_like(t, 4.0), np.full_like(t, 4.0))  # after fmi2Reset
    np.testing.assert_array_equal(a["time"], t)
    assert 0.95 < a["X"][-1] < 1.03 and np.all(a["Y"] == 0.0)  # docs/model.md: X(10 s) ~ 0.99 m
    assert b["psi"][-1] < 0  # 4/2 turns right
    for k in a.dtype.names:
        np.testing.assert_array_equal(a[k], c[k])


def test_runner_samples_at_irregular_times_and_holds_inputs(fmu_path):
    t_in = np.array([0.0, 1.0, 2.0])
    wl, wr = np.array([0.0, 4.0, 0.0]), np.array([0.0, 4.0, 0.0])
    t_out = np.array([0.0, 0.333, 0.9991, 1.5, 1.987, 3.0])
    res = simulate(fmu_path, t_in, wl, wr, params={"V0": 0.0}, t_out=t_out)
    np.testing.assert_array_equal(res["time"], t_out)
    assert res["X"][2] == 0.0 and res["vx"][2] == 0.0   # at rest until the step at 1 s
    assert res["X"][3] > 0.01 and res["vx"][5] == 0.0   # moved, then stopped again


def test_fmu_agrees_with_the_independent_python_model(fmu_path):
    from tvharness import refmodel
    t = np.round(np.arange(0, 10.0001, 0.1), 6)
    w = (np.full_like(t, 4.0), np.full_like(t, 2.0))
    a = simulate(fmu_path, t, *w, outputs=["X", "Y", "psi"], params={"lateral_law": 0})  # refmodel: law 0
    b = refmodel.simulate(t, *w, outputs=["X", "Y", "psi"])
    # both give the converged solution of docs/model.md's ODE (measured: 5.5e-8 m apart)
    assert np.hypot(a["X"] - b["X"], a["Y"] - b["Y"]).max() < 1e-4
    assert np.abs(a["psi"] - b["psi"]).max() < 1e-4


def test_validate_shipped_experiments_gate_and_tightened_threshold(fmu_path, tmp_path):
    out = tmp_path / "report"
    cmd = [sys.executable, "-m", "tvharness", "validate", str(EXPERIMENTS), "--fmu", fmu_path,
           "--out", str(out), "--no-progress"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == EXIT_OK, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    names = {e["name"] for e in s["experiments"]}
    assert {"paper_forward", "paper_right", "paper_left", "stop_and_go", "slalom"} <= names
    for e in s["experiments"]:
        assert (out / f"{e['name']}_xy.png").is_file() and (out / f"{e['name']}_time.png").is_file()
        assert e["provenance"]["kind"] == "synthetic"
    # the same experiment with a threshold the model cannot meet: exit 1, named and quantified
    exp = tmp_path / "exp"
    exp.mkdir()
    for f in EXPERIMENTS.glob("paper_right.*"):
        shutil.copy(f, exp)
    m = json.loads((exp / "paper_right.json").read_text())
    m["acceptance"]["thresholds"]["rmse_Y"] = 1e-4
    (exp / "paper_right.json").write_text(json.dumps(m))
    r = subprocess.run(cmd[:4] + [str(exp)] + cmd[5:], capture_output=True, text=True)
    assert r.returncode == EXIT_GATE, r.stdout + r.stderr
    assert "FAIL: paper_right: rmse_Y" in r.stderr and "over by" in r.stderr


def test_generator_is_deterministic(fmu_path, tmp_path):
    from tvharness.compare import fmu_model
    from tvharness.generate import generate
    dirs = []
    with FmuRunner(fmu_path) as r:
        for i, seed in enumerate((11, 11, 12)):
            d = tmp_path / f"g{i}"
            generate(d, fmu_model(r), "fmu", seed=seed, names=["paper_left"])
            dirs.append(d)
    files = sorted(p.name for p in dirs[0].iterdir())
    assert files == ["paper_left.cmd.csv", "paper_left.imu.csv", "paper_left.json", "paper_left.truth.csv"]
    for f in files:
        assert (dirs[0] / f).read_bytes() == (dirs[1] / f).read_bytes(), f
    assert (dirs[0] / "paper_left.imu.csv").read_bytes() != (dirs[2] / "paper_left.imu.csv").read_bytes()


def test_manoeuvres_command(fmu_path, tmp_path):
    r = subprocess.run([sys.executable, "-m", "tvharness", "manoeuvres", "--fmu", fmu_path, "--out",
                        str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "manoeuvres_xy.png").is_file() and (tmp_path / "summary.md").is_file()
    csvs = sorted(p.name for p in tmp_path.glob("*.csv"))
    # three set-ups: the paper's (ode3, law 0), law 0 converged, the FMU's defaults (law 1)
    assert len(csvs) == 9 and {"forward_solver0_law0.csv", "forward_solver1_law0.csv",
                               "forward_solver1_law1.csv"} <= set(csvs)
    # the paper's set-up reproduces the README's figures; law 1 turns further (no dead zone)
    assert "| right | 4, 2 | paper: ode3 h = 1 ms, law 0 | 0 | 0 | 0.29125 | -0.50949 | -2.10951 |" in r.stdout
    law1 = [ln for ln in r.stdout.splitlines() if ln.startswith("| right |") and "FMU defaults" in ln]
    assert len(law1) == 1 and float(law1[0].split("|")[-2]) < -2.2


def test_the_reference_models_table_1_is_the_fmus_start_values(fmu_path):
    from tvharness import refmodel
    from tvharness.variables import start_values

    fmu = start_values(fmu_path)
    assert {k: fmu[k] for k in refmodel.PAPER_PARAMETERS} == refmodel.PAPER_PARAMETERS


def _without_guid(b: bytes) -> bytes:
    """The metadata name the FMU that made the data by its GUID: provenance, which stays true
    when a later FMU (another variable table, so another GUID) remakes the same bytes."""
    import re
    return re.sub(rb"GUID \{[0-9a-f-]{36}\}", b"GUID {...}", b)


def test_generate_remakes_the_shipped_experiments(fmu_path, tmp_path):
    """`make experiments` with this harness gives the shipped files byte for byte (but for
    the GUID of the FMU named in their provenance)."""
    r = subprocess.run([sys.executable, "-m", "tvharness", "generate", "--fmu", fmu_path, "--out", str(tmp_path),
                        "--only", "paper_right", "stop_and_go"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for f in sorted(tmp_path.iterdir()):
        assert _without_guid(f.read_bytes()) == _without_guid((EXPERIMENTS / f.name).read_bytes()), f.name
    assert len(list(tmp_path.iterdir())) == 8
