"""Report files and the gate, with a stand-in model (no FMU needed)."""
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tvh_helpers import kinematic_model, pose_experiment  # noqa: F401 (fixture)
from tvharness.errors import EXIT_GATE, EXIT_OK, ExperimentError
from tvharness.commands.validate import gate_exit_code
from tvharness.validate import validate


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
    assert rows[0]["experiment"] == "tiny" and float(rows[0]["rmse_Y [m]"]) < 1e-6 and rows[0]["status"] == "pass"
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
    from tvh_helpers import imu_experiment
    imu_experiment(tmp_path)
    _, comps = validate([tmp_path], out=tmp_path / "r", model=kinematic_model)
    c = comps[0]
    assert c.experiment.trajectory == "imu" and len(c.t) == 1199  # every IMU sample (100 Hz, 0 to 11.98 s)
    assert c.reconstruction.end_rest is not None
    assert c.passed, (c.metrics, c.violations)
    assert c.metrics["rmse_yaw_rate"] < 1e-4 and abs(c.model["psi"][-1]) > 0.5  # it did turn
    assert (tmp_path / "r" / "imu_only_xy.png").is_file()


def test_html_has_units_in_headers_and_readable_provenance(pose_experiment, tmp_path):
    meta = pose_experiment(meta_changes={"provenance": {
        "kind": "real", "recorded_by": "Zoë <lab>", "licence": "CC0-1.0",
        "accuracy": "±2 mm", "sensor": {"rate_hz": 100, "axes": ["x", "y"]}}})
    out = tmp_path / "r"
    validate([meta.parent], out=out, model=kinematic_model)
    page = (out / "report.html").read_text()
    import re
    heads = re.findall(r"<th>(.*?)</th>", page.split("<table id='metrics'>")[1].split("</table>")[0])
    metric_heads = [h for h in heads if "RMSE" in h or "err" in h or "cross-track" in h or "Table 3" in h]
    assert metric_heads and all(re.search(r"\[(m|rad|rad/s|m/s\^2)\]", h) for h in metric_heads), heads
    assert "thresholds (metric ≤ value [unit])" in heads and "rmse_Y ≤ 0.01 m" in page
    assert "±2 mm" in page and "\\u00b1" not in page and '{"kind"' not in page
    assert "<th>sensor.rate_hz</th><td>100</td>" in page and "<td>x, y</td>" in page
    assert "Zoë &lt;lab&gt;" in page
    md = (out / "table.md").read_text()
    assert "RMSE psi, unwrapped [rad]" in md and "Thresholds [unit of each metric]" in md


def _figures(monkeypatch):
    """Record every matplotlib figure the report saves."""
    import matplotlib.figure
    saved = {}
    real = matplotlib.figure.Figure.savefig

    def keep(self, path, *a, **k):
        saved[Path(path).name] = self
        return real(self, path, *a, **k)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return saved


def _legends(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_plots_are_scaled_to_the_measurement_and_mark_the_model_spikes(tmp_path, monkeypatch):
    """paper_right with the FMU: the model's ax jumps to about -15 m/s^2 where the command
    steps; the measured ax stays within 1 m/s^2: the panel is scaled to the measurement and
    the spike is marked (with its peak); every legend gives the panel's RMSE."""
    import shutil
    from tvh_helpers import REPO, built_fmu
    exp = tmp_path / "exp"
    exp.mkdir()
    for f in (REPO / "experiments").glob("paper_right.*"):
        shutil.copy(f, exp)
    saved = _figures(monkeypatch)
    _, comps = validate([exp], fmu=str(built_fmu()), out=tmp_path / "r")
    c = comps[0]
    assert np.abs(c.measured["model_imu"]["ax"]).max() > 10 and np.abs(c.measured["ax"]).max() < 1.5
    fig = saved["paper_right_time.png"]
    panels = {a.get_ylabel(): a for a in fig.axes}
    assert set(panels) == {"X [m]", "Y [m]", "psi [rad]", "yaw rate [rad/s]", "ax [m/s²]", "ay [m/s²]"}
    lo, hi = panels["ax [m/s²]"].get_ylim()
    assert -3 < lo < 0 < hi < 3, (lo, hi)
    notes = [t.get_text() for t in panels["ax [m/s²]"].texts]
    assert any("model beyond the axis" in n and "down to -1" in n for n in notes), notes
    for lab, key in (("X [m]", "rmse_X"), ("Y [m]", "rmse_Y"), ("yaw rate [rad/s]", "rmse_yaw_rate"),
                     ("ax [m/s²]", "rmse_ax"), ("ay [m/s²]", "rmse_ay")):
        assert any(f"RMSE {c.metrics[key]:.3g}" in t for t in _legends(panels[lab])), (lab, _legends(panels[lab]))
    psi_leg = " ".join(_legends(panels["psi [rad]"]))
    assert f"wrapped {c.metrics['rmse_psi']:.3g} rad" in psi_leg and "unwrapped" in psi_leg
    xy = saved["paper_right_xy.png"].axes[0]
    assert any(f"RMSE Y {c.metrics['rmse_Y']:.3g} m" in t for t in _legends(xy))
