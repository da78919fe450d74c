"""Report files and the gate, with a stand-in model (no FMU needed)."""
import csv
import json

import numpy as np
import pytest

from tvh_helpers import kinematic_model, pose_experiment  # noqa: F401 (fixture)
from tvharness.errors import EXIT_GATE, EXIT_OK, ExperimentError
from tvharness.validate import gate_exit_code, validate


def test_report_files_written(pose_experiment, tmp_path):
    meta = pose_experiment(wL=4.0, wR=3.0)
    out = tmp_path / "report"
    summ, comps = validate([meta.parent], out=out, model=kinematic_model)
    names = sorted(p.name for p in out.iterdir())
    assert names == [".tvharness-output", "report.html", "summary.json", "table.csv", "table.md", "tiny_time.png", "tiny_xy.png"]
    for png in ("tiny_xy.png", "tiny_time.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / png).stat().st_size > 5000
    html = (out / "report.html").read_text()
    assert "tiny_xy.png" in html and "table.md" in html
    s = json.loads((out / "summary.json").read_text())
    assert s["passed"] and s["experiments"][0]["metrics"]["rmse_Y"] < 1e-6  # pose = the same model
    rows = list(csv.DictReader(open(out / "table.csv")))
    assert rows[0]["experiment"] == "tiny" and float(rows[0]["rmse_Y"]) < 1e-6
    md = (out / "table.md").read_text()
    assert "RMSE Y, Eq. (17) [m]" in md and "| tiny |" in md


def test_gate_fails_when_measurement_drifts(pose_experiment, tmp_path, capsys):
    # the recorded pose drifts 2 cm/s to the left of what the model predicts
    meta = pose_experiment(pose_fn=lambda t, X, Y, psi: (X, Y + 0.02 * t, psi))
    summ, comps = validate([meta.parent], out=tmp_path / "r", model=kinematic_model)
    c = comps[0]
    expected = np.sqrt(np.mean((0.02 * c.t) ** 2))
    assert c.metrics["rmse_Y"] == pytest.approx(expected, rel=1e-3)
    assert not summ["passed"] and summ["failed"] == ["tiny"]
    assert gate_exit_code(comps) == EXIT_GATE
    err = capsys.readouterr().err
    assert "FAIL: tiny: rmse_Y" in err and "> 0.01" in err and "over by" in err
    # the report is still written for a gate failure
    assert (tmp_path / "r" / "report.html").exists()


def test_gate_passes_within_threshold_and_report_only(pose_experiment, tmp_path):
    meta = pose_experiment(pose_fn=lambda t, X, Y, psi: (X, Y + 0.002 * t, psi))
    _, comps = validate([meta.parent], out=None, model=kinematic_model)
    assert comps[0].metrics["rmse_Y"] < 0.01 and gate_exit_code(comps) == EXIT_OK
    meta = pose_experiment(meta_changes={"acceptance": {"gate": False, "thresholds": {"rmse_Y": 1e-9}}},
                           pose_fn=lambda t, X, Y, psi: (X, Y + 0.02 * t, psi))
    summ, comps = validate([meta.parent], out=None, model=kinematic_model)
    assert comps[0].violations and gate_exit_code(comps) == EXIT_OK
    assert summ["passed"] and summ["experiments"][0]["status"] == "over (report only)"


def test_report_replaces_old_one_only_on_success(pose_experiment, tmp_path):
    meta = pose_experiment()
    out = tmp_path / "report"
    validate([meta.parent], out=out, model=kinematic_model)
    (out / "table.md").write_text("old")
    validate([meta.parent], out=out, model=kinematic_model)
    assert (out / "table.md").read_text() != "old"  # replaced as a whole
    (out / "table.md").write_text("old")

    def broken(*a, **k):
        raise RuntimeError("model crashed")
    with pytest.raises(RuntimeError):
        validate([meta.parent], out=out, model=broken)
    assert (out / "table.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp", "report"]


def test_measurement_files_outside_the_experiments_folder(pose_experiment, tmp_path):
    meta = pose_experiment()
    other = tmp_path / "elsewhere" / "meta"
    other.mkdir(parents=True)
    m = json.loads(meta.read_text())
    m["files"]["run"]["path"] = "../../exp/run.csv"
    (other / "far.json").write_text(json.dumps(m))
    _, comps = validate([other], out=None, model=kinematic_model)
    assert comps[0].experiment.inputs.file == (meta.parent / "run.csv").resolve()


def test_duplicate_names_rejected(pose_experiment):
    meta = pose_experiment()
    (meta.parent / "copy.json").write_text(meta.read_text())
    with pytest.raises(ExperimentError, match="duplicate experiment name 'tiny'"):
        validate([meta.parent], out=None, model=kinematic_model)


def test_imu_only_experiment_end_to_end(tmp_path):
    """An IMU log (gravity removed, m/s^2 and deg/s, its own 100 Hz time base) against
    6.5 Hz encoder speeds (rad/s, linear): reconstructed with the gyro method and compared."""
    from tvh_helpers import write_csv
    t_enc = np.round(np.arange(0, 12.0, 1 / 6.5), 6)
    ramp = np.clip((t_enc - 1.0) / 2.0, 0, 1) * np.clip((10.0 - t_enc) / 2.0, 0, 1)
    wl, wr = 4.0 * ramp, 3.0 * ramp
    t_imu = np.round(np.arange(0, 11.99, 0.01), 4)
    ref = kinematic_model(t_enc, wl, wr, t_out=t_imu, interpolation="linear")
    rng = np.random.default_rng(3)
    write_csv(tmp_path / "enc.csv", ["t", "wl", "wr"], zip(t_enc, wl, wr))
    write_csv(tmp_path / "imu.csv", ["t", "acc_x", "acc_y", "gyro_z"],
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
    (tmp_path / "imu_only.json").write_text(json.dumps(meta))
    _, comps = validate([tmp_path], out=tmp_path / "r", model=kinematic_model)
    c = comps[0]
    assert c.experiment.trajectory == "imu" and len(c.t) == len(t_imu)
    assert c.reconstruction.end_rest is not None
    assert c.passed, (c.metrics, c.violations)
    assert c.metrics["rmse_yaw_rate"] < 1e-4 and abs(c.model["psi"][-1]) > 0.5  # it did turn
    assert (tmp_path / "r" / "imu_only_xy.png").is_file()
