"""files.<id>.time_map: a log's drifting clock, in the experiment format and from the importer."""
import json

import numpy as np
import pytest

from tvh_helpers import imu_experiment
from tvharness.errors import ExperimentError
from tvharness.experiment import load_experiment


def _with_map(tmp_path, knots, offset=None):
    p = imu_experiment(tmp_path / "e")
    m = json.loads(p.read_text())
    m["files"]["enc"]["time_map"] = knots
    if offset is not None:
        m["files"]["enc"]["time_offset"] = offset
    p.write_text(json.dumps(m, indent=1))
    return p


def test_a_time_map_moves_every_time_of_its_log(tmp_path):
    plain = load_experiment(imu_experiment(tmp_path / "plain"))
    e = load_experiment(_with_map(tmp_path, [[2.0, 0.1], [10.0, -0.3]], offset=0.05))
    t0 = plain.inputs.t
    expect = t0 + 0.05 + np.interp(t0, [2.0, 10.0], [0.1, -0.3])
    assert np.allclose(e.inputs.t, expect, atol=1e-12)
    assert e.time_maps == {"enc": [[2.0, 0.1], [10.0, -0.3]]} and e.time_offsets["enc"] == 0.05
    assert np.array_equal(e.imu.t, plain.imu.t)          # the other log keeps its clock


@pytest.mark.parametrize("knots,says", [
    ([[5.0, 0.1], [3.0, 0.1]], "does not follow"),
    ([[0.0, 0.0], [1.0, -1.5]], "backwards"),
    ([[0.0, 30.0]], "as long as the log"),
    ([["a", 0.1]], "pair"),
    ([], "non-empty"),
])
def test_a_bad_time_map_is_an_error_at_its_key(tmp_path, knots, says):
    with pytest.raises(ExperimentError) as ei:
        load_experiment(_with_map(tmp_path, knots))
    msg = str(ei.value)
    assert "files.enc.time_map" in msg and says in msg
    assert ei.value.line > 1          # the line of the key in the metadata


# --- currents.sense ------------------------------------------------------------

from tvharness.currents import sensed  # noqa: E402


def test_current_sense_reads_the_armature_current_as_the_logger_does():
    i = np.array([3.0, -2.0, 1.0, -4.0])
    w = np.array([1.0, 1.0, -1.0, -1.0])      # motoring, braking, braking, motoring
    assert np.array_equal(sensed(i, w, "signed"), i)
    assert np.array_equal(sensed(i, w, "magnitude"), [3.0, 2.0, 1.0, 4.0])
    assert np.array_equal(sensed(i, w, "motoring"), [3.0, 0.0, 0.0, 4.0])
    with pytest.raises(ValueError):
        sensed(i, w, "bus")


def _with_currents(tmp_path, sense=None):
    p = imu_experiment(tmp_path / "e")
    (p.parent / "cur.csv").write_text("t,il,ir\n" + "".join(f"{t:.2f},{1 + t:.3f},{2 + t:.3f}\n"
                                                             for t in np.arange(0, 12, 0.5)))
    m = json.loads(p.read_text())
    m["files"]["cur"] = {"path": "cur.csv", "units": {"t": "s", "il": "A", "ir": "A"}}
    m["currents"] = {"file": "cur", "time": "t", "left": "il", "right": "ir"}
    if sense is not None:
        m["currents"]["sense"] = sense
    p.write_text(json.dumps(m, indent=1))
    return p


def test_currents_sense_is_read_and_checked(tmp_path):
    assert load_experiment(_with_currents(tmp_path / "a")).current_sense == "signed"
    assert load_experiment(_with_currents(tmp_path / "b", "motoring")).current_sense == "motoring"
    with pytest.raises(ExperimentError) as ei:
        load_experiment(_with_currents(tmp_path / "c", "bus"))
    assert "currents.sense" in str(ei.value) and "magnitude" in str(ei.value)
