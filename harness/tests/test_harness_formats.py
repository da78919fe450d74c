"""The experiment format: loading, unit conversion, and one clear error per bad-file kind."""
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from tvh_helpers import pose_experiment, previous_report  # noqa: F401 (fixture)
from tvharness.errors import EXIT_BAD_INPUT, ExperimentError
from tvharness.experiment import load_experiment


def test_valid_experiment_loads_and_converts_units(pose_experiment):
    e = load_experiment(pose_experiment(wL=4.0, wR=2.0))
    # surface speeds in m/s are converted with the sprocket radius (0.025 m)
    np.testing.assert_allclose(e.inputs.values["omega_L"], 4.0)
    np.testing.assert_allclose(e.inputs.values["omega_R"], 2.0)
    assert e.pose.values["X"].max() < 1.0  # mm -> m
    assert e.pose.values["X"][-1] > 0.05
    assert e.trajectory == "pose" and e.gate and e.thresholds == {"rmse_Y": 0.01}


def test_toml_metadata(pose_experiment, tmp_path):
    p = pose_experiment()
    meta = json.loads(p.read_text())
    lines = [f'format = "{meta["format"]}"', 'name = "tiny_toml"', 'manoeuvre = "forward"',
             "[vehicle.parameters]", "V0 = 0.0",
             "[provenance]", 'kind = "real"', 'recorded_by = "me"', 'licence = "CC-BY-4.0"',
             "[files.run]", 'path = "run.csv"',
             "[files.run.units]"] + [f'{k} = "{v}"' for k, v in meta["files"]["run"]["units"].items()] + \
            ["[inputs]", 'file = "run"', 'time = "t"', 'left = "vL"', 'right = "vR"',
             "[pose]", 'file = "run"', 'time = "t"', 'X = "X_mm"', 'Y = "Y_mm"',
             "[acceptance]", "gate = false"]
    q = p.parent / "tiny.toml"
    q.write_text("\n".join(lines) + "\n")
    e = load_experiment(q)
    assert e.name == "tiny_toml" and not e.gate and "psi" not in e.pose.values


def _err(path):
    with pytest.raises(ExperimentError) as ei:
        load_experiment(path)
    return ei.value


def _rows_with(pose_experiment, mutate):
    """The valid rows, mutated by ``mutate(rows)``."""
    p = pose_experiment()
    rows = [l.split(",") for l in (p.parent / "run.csv").read_text().splitlines()[1:]]
    mutate(rows)
    return pose_experiment(rows=rows)


def test_error_missing_column(pose_experiment):
    p = pose_experiment(meta_changes={"pose": {"file": "run", "time": "t", "X": "X_mm", "Y": "north"}})
    e = _err(p)
    assert e.path.endswith("run.csv") and e.line == 1 and "missing column 'north'" in str(e)


def test_error_unknown_unit(pose_experiment):
    p = pose_experiment()
    m = json.loads(p.read_text())
    m["files"]["run"]["units"]["vR"] = "furlong/fortnight"
    p.write_text(json.dumps(m))
    e = _err(p)
    assert (e.line, e.column) == (1, 3) and "unknown unit 'furlong/fortnight'" in str(e)
    assert re.match(r".*run\.csv:1:3: unknown unit", str(e))


def test_error_unit_that_is_not_a_string(pose_experiment):
    # found by the hypothesis corpus: this used to be an AttributeError traceback
    p = pose_experiment()
    m = json.loads(p.read_text())
    m["files"]["run"]["units"]["vR"] = None
    p.write_text(json.dumps(m))
    e = _err(p)
    assert e.path.endswith("tiny.json") and "unit of column 'vR' must be a string, got NoneType" in str(e)


def test_error_wrong_dimension(pose_experiment):
    p = pose_experiment()
    m = json.loads(p.read_text())
    m["files"]["run"]["units"]["vL"] = "m"
    p.write_text(json.dumps(m))
    e = _err(p)
    assert (e.line, e.column) == (1, 2) and "used as track speed" in str(e)


def test_error_duplicate_time(pose_experiment):
    def dup(rows):
        rows[5][0] = rows[4][0]
    e = _err(_rows_with(pose_experiment, dup))
    assert (e.line, e.column) == (7, 1) and "duplicate time" in str(e)


def test_error_non_monotonic_time(pose_experiment):
    def back(rows):
        rows[10][0] = "0.01"
    e = _err(_rows_with(pose_experiment, back))
    assert (e.line, e.column) == (12, 1) and "non-monotonic time" in str(e)


def test_error_nan(pose_experiment):
    def nan(rows):
        rows[3][4] = "nan"
    e = _err(_rows_with(pose_experiment, nan))
    assert (e.line, e.column) == (5, 5) and "NaN" in str(e) and "Y_mm" in str(e)


def test_error_not_a_number(pose_experiment):
    def txt(rows):
        rows[2][1] = "fast"
    e = _err(_rows_with(pose_experiment, txt))
    assert (e.line, e.column) == (4, 2) and "not a number: 'fast'" in str(e)


def test_error_empty_file(pose_experiment):
    p = pose_experiment()
    (p.parent / "run.csv").write_text("")
    e = _err(p)
    assert e.path.endswith("run.csv") and e.line == 1 and "empty file" in str(e)
    (p.parent / "run.csv").write_text("t,vL,vR,X_mm,Y_mm,yaw\n")
    e = _err(p)
    assert e.line == 2 and "empty file" in str(e)


def test_error_bad_metadata(pose_experiment):
    p = pose_experiment()
    p.write_text('{"format": "tvharness-experiment/1",\n "name": }')
    e = _err(p)
    assert e.path.endswith("tiny.json") and e.line == 2 and "invalid JSON" in str(e)
    p.write_text(json.dumps({"format": "tvharness-experiment/9"}))
    assert "unsupported format" in str(_err(p))


@pytest.mark.parametrize("kind", ["nan", "unit", "empty"])
def test_cli_bad_input_exit_2_and_good_report_kept(pose_experiment, tmp_path, kind):
    p = pose_experiment()
    out = previous_report(tmp_path / "report", "the good report")
    if kind == "nan":
        lines = (p.parent / "run.csv").read_text().splitlines()
        lines[3] = lines[3].replace(lines[3].split(",")[2], "NaN", 1)
        (p.parent / "run.csv").write_text("\n".join(lines) + "\n")
    elif kind == "unit":
        m = json.loads(p.read_text())
        m["files"]["run"]["units"]["t"] = "fortnight"
        p.write_text(json.dumps(m))
    else:
        (p.parent / "run.csv").write_text("")
    r = subprocess.run([sys.executable, "-m", "tvharness", "validate", str(p.parent), "--fmu",
                        str(tmp_path / "no.fmu"), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == EXIT_BAD_INPUT, r.stderr
    assert re.search(r"run\.csv:\d+:\d+: ", r.stderr), r.stderr
    assert (out / "report.html").read_text() == "the good report"
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted(["exp", "report"])  # no temp left
