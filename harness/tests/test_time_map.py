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
