"""Random ``reconstruction`` sections (hypothesis) on an IMU experiment: every case is
either a valid experiment -- it runs (stand-in model), its metrics are finite and (for
one in ten, the plots being the slow part) the report is replaced -- or an ExperimentError naming the metadata file, line and column,
exit 2 through the CLI, with the previous report exactly as it was."""
import itertools
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import imu_experiment, kinematic_model, previous_report
from tvharness import cli
from tvharness.errors import EXIT_BAD_INPUT, ExperimentError
from tvharness.experiment import load_experiment
from tvharness.validate import validate

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"

NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 6, 10 ** 6),
                   st.floats(-2.0, 14.0))
JUNK = st.one_of(st.none(), st.booleans(), st.text(max_size=8), NUMBER,
                 st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
TIME = st.one_of(st.floats(-1.0, 13.0), st.integers(-1, 13), st.sampled_from([math.nan, math.inf, -math.inf]))
WINDOW = st.one_of(st.lists(TIME, min_size=2, max_size=2), st.lists(TIME, max_size=4))
VALID = {  # values a user may mean, drawn widely (windows anywhere in the log, any cut-off)
    "method": st.sampled_from(["gyro", "paper"]),
    "stationary": st.one_of(st.just("auto"), st.tuples(st.floats(-1.0, 3.0), st.floats(0.0, 12.5)).map(list)),
    "lowpass_hz": st.one_of(st.floats(1e-3, 49.99), st.sampled_from([0.05, 2.0, 10.0, 45.0])),
    "end_at_rest": st.one_of(st.sampled_from(["auto", True, False]),
                             st.tuples(st.floats(0.0, 12.0), st.floats(0.0, 13.0)).map(list)),
    "gyro_bias": st.one_of(st.sampled_from(["stationary", "none"]), st.floats(-0.1, 0.1)),
    "at_rest": st.booleans(),
}
BAD = {  # and values that are wrong in every way
    "method": st.one_of(st.sampled_from(["kalman", "GYRO", ""]), JUNK),
    "stationary": st.one_of(WINDOW, JUNK),
    "lowpass_hz": st.one_of(st.sampled_from([0, -1, 50.0, 1e300, math.nan]), JUNK),
    "end_at_rest": st.one_of(WINDOW, JUNK),
    "gyro_bias": st.one_of(st.sampled_from([math.nan, math.inf, 1e300]), JUNK),
    "at_rest": JUNK,
    "lowpass": JUNK, "Method": JUNK,  # misspelled keys
}


@st.composite
def reconstruction(draw):
    """A plausible section (any subset of the keys), then none, one or two keys damaged."""
    keys = draw(st.lists(st.sampled_from(sorted(VALID)), unique=True, max_size=len(VALID)))
    rc = {k: draw(VALID[k]) for k in keys}
    for k in draw(st.lists(st.sampled_from(sorted(BAD)), unique=True, max_size=2)):
        rc[k] = draw(BAD[k])
    return rc


def check(rc: dict, template: Path, write: bool = True):
    """``write``: a valid case writes its whole report (plots: the slow part), else only
    computes it."""
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        exp = d / "exp"
        shutil.copytree(template, exp)
        meta = json.loads((exp / "imu_only.json").read_text())
        meta["reconstruction"] = rc
        (exp / "imu_only.json").write_text(json.dumps(meta, indent=1))
        report = previous_report(d / "report", "previous good report")
        try:
            load_experiment(exp / "imu_only.json")
            loaded = True
        except ExperimentError as e:
            loaded = False
            assert Path(e.path).name == "imu_only.json" and e.line >= 1 and e.message, str(e)
            assert str(e).startswith(f"{e.path}:{e.line}:{e.column}: ")
        if loaded:
            try:
                _, comps = validate([exp], out=report if write else None, model=kinematic_model, progress=False)
            except ExperimentError as e:  # found only when the IMU log is reconstructed
                assert "reconstruction" in str(e), str(e)
                assert (report / "report.html").read_text() == "previous good report"
                return
            m = comps[0].metrics
            assert m and all(math.isfinite(v) for v in m.values()), (rc, m)
            assert ((report / "report.html").read_text() != "previous good report") == write
        else:
            code = cli.main(["validate", str(exp), "--reference-model", "--out", str(report), "--no-progress"])
            assert code == EXIT_BAD_INPUT
            assert (report / "report.html").read_text() == "previous good report"
            assert sorted(p.name for p in d.iterdir()) == ["exp", "report"]


def test_random_reconstruction_sections(tmp_path):
    template = imu_experiment(tmp_path / "template").parent
    calls = itertools.count()
    run = settings(max_examples=EXAMPLES, deadline=None, derandomize=DERANDOMIZE,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])(
        given(reconstruction())(lambda rc: check(rc, template, write=next(calls) % 10 == 0)))
    run()
