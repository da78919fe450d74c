"""The real BorealTC runs (../shared/data/borealtc, CC0): load and run when present."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvh_helpers import fmu_path  # noqa: F401 (fixture)
from tvharness import borealtc
from tvharness.experiment import load_experiment

# the dataset itself: $TV_BOREALTC, else the shared folder beside the repository (the
# harness never looks there by itself: tvharness borealtc takes --data or $TV_BOREALTC)
DATA = borealtc.default_data_dir() or Path(__file__).resolve().parents[3] / "shared" / "data" / "borealtc"
pytestmark = pytest.mark.skipif(not (DATA / "ASPHALT" / "imu_00.csv").is_file(),
                                reason=f"BorealTC sample not present at {DATA}")


def test_borealtc_loads(tmp_path):
    metas = borealtc.write_metadata(DATA, tmp_path)
    for m in metas:
        e = load_experiment(m)
        assert e.provenance["kind"] == "real" and not e.gate
        assert len(e.imu.t) > 5000 and 300 < len(e.inputs.t) < 400   # 100 Hz and 6.5 Hz
        assert np.all(np.diff(e.imu.t) > 0) and e.inputs.t[-1] > 50
        # surface speeds (m/s) -> sprocket speeds with the 0.165 m wheel
        assert 0.5 < np.median(e.inputs.values["omega_L"]) < 3.5
        assert abs(np.median(e.imu.values["az"]) - 9.8) < 0.3


def test_borealtc_report(fmu_path, tmp_path):
    borealtc.write_metadata(DATA, tmp_path / "meta")
    out = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "tvharness", "validate", str(tmp_path / "meta"), "--fmu",
                        fmu_path, "--out", str(out), "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr       # report only: never a gate failure
    s = json.loads((out / "summary.json").read_text())
    assert "borealtc_asphalt" in r.stdout and (out / "report.html").is_file()
    for e in s["experiments"]:
        m = e["metrics"]
        assert set(m) == {"rmse_yaw_rate", "rmse_ax", "rmse_ay"}
        assert all(np.isfinite(v) for v in m.values())
        assert (out / f"{e['name']}_time.png").is_file()
        # the model follows the gyro better than "no rotation at all" would (asphalt: by half)
        gz = load_experiment(e["metadata"]).imu.values["gz"]
        rms = float(np.sqrt(np.mean(gz ** 2)))
        assert m["rmse_yaw_rate"] < (0.5 if "asphalt" in e["name"] else 1.0) * rms, (m, rms)


def test_borealtc_command(fmu_path, tmp_path):
    out = tmp_path / "report"
    r = subprocess.run([sys.executable, "-m", "tvharness", "borealtc", "--data", str(DATA), "--fmu",
                        fmu_path, "--out", str(out), "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert sorted(e["name"] for e in s["experiments"]) == ["borealtc_asphalt", "borealtc_sandy_loam"]
    assert (out / "borealtc_asphalt_time.png").is_file()


def test_borealtc_command_without_data_is_a_clear_error(fmu_path, tmp_path):
    r = subprocess.run([sys.executable, "-m", "tvharness", "borealtc", "--data", str(tmp_path / "none"),
                        "--fmu", fmu_path, "--out", str(tmp_path / "report")], capture_output=True, text=True)
    assert r.returncode == 2 and "no BorealTC data" in r.stderr
    assert not (tmp_path / "report").exists()


def test_import_maps_a_drifting_clock(tmp_path):
    """FLOORING 09: the wheel log's clock runs fast (its lag falls from about -0.1 s to
    -1.3 s over 130 s): the import writes a time map, and the loaded inputs follow the gyro
    with almost no lag left; `--clock offset` writes one offset as before."""
    from tvharness.timing import experiment_lag
    out = tmp_path / "f09.json"
    r = borealtc.import_run(DATA / "FLOORING" / "imu_09.csv", DATA / "FLOORING" / "pro_09.csv", out)
    m = json.loads(out.read_text())
    knots = m["files"]["pro"]["time_map"]
    assert len(knots) >= 10 and knots[-1][1] - knots[0][1] < -1.0, knots
    assert r["time_map"].knots and m["files"]["pro"]["time_offset"] == 0.0
    e = load_experiment(out)
    left = experiment_lag(e)
    assert left.identifiable and abs(left.lag) < 0.1 and not left.notes, left
    one = borealtc.import_run(DATA / "FLOORING" / "imu_09.csv", DATA / "FLOORING" / "pro_09.csv",
                              tmp_path / "f09c.json", clock="offset")
    m1 = json.loads((tmp_path / "f09c.json").read_text())
    assert "time_map" not in m1["files"]["pro"] and abs(one["time_offset"] + 0.29) < 0.05
