"""Random malformed experiment files (hypothesis): every one is either a valid
experiment or an ExperimentError naming file, line and column; never another
exception. Through the CLI a bad file is exit 2 and leaves an existing report
exactly as it was."""
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import pose_experiment, previous_report  # noqa: F401 (fixture)
from tvharness import cli
from tvharness.errors import EXIT_BAD_INPUT, ExperimentError
from tvharness.experiment import load_experiment

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
# Fixed examples in CI; TV_FUZZ_RANDOM=1 draws fresh ones (make conformance-long).
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"

CELL = st.one_of(
    st.text(max_size=8),
    st.sampled_from(["nan", "NaN", "inf", "-inf", "", " ", "1e999", "0x10", "1,5", "--1", "\x00"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@st.composite
def mutated_csv(draw, text):
    lines = text.splitlines()
    op = draw(st.sampled_from(["drop", "dup", "swap", "cell", "truncate", "empty", "header",
                               "random", "extra_cell", "blank_lines", "bom", "trailing_blank", "huge_cell"]))
    i = draw(st.integers(0, len(lines) - 1))
    j = draw(st.integers(0, len(lines) - 1))
    if op == "drop":
        del lines[i]
    elif op == "dup":
        lines.insert(i, lines[i])
    elif op == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    elif op in ("cell", "header"):
        row = 0 if op == "header" else i
        cells = lines[row].split(",")
        cells[draw(st.integers(0, len(cells) - 1))] = draw(CELL)
        lines[row] = ",".join(cells)
    elif op == "truncate":
        cut = draw(st.integers(0, len(text)))
        return text[:cut]
    elif op == "empty":
        return ""
    elif op == "random":
        return draw(st.text(max_size=200))
    elif op == "extra_cell":
        lines[i] += "," + draw(CELL)
    elif op == "blank_lines":
        lines.insert(i, "")
    elif op == "bom":  # an Excel export (issue 20: refused wrongly)
        return "\ufeff" + text
    elif op == "trailing_blank":
        return text + "\n" * draw(st.integers(1, 3)) + draw(st.sampled_from(["", " ", "\t"]))
    elif op == "huge_cell":  # 2 MB in one cell (issue 20: a traceback in the importers)
        cells = lines[i].split(",")
        cells[draw(st.integers(0, len(cells) - 1))] = "7" * draw(st.sampled_from([5000, 2_000_000]))
        lines[i] = ",".join(cells)
    return "\n".join(lines) + "\n"


JSON_VALUE = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.text(max_size=10),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
    max_leaves=6,
)


@st.composite
def mutated_meta(draw, meta):
    m = json.loads(json.dumps(meta))
    for _ in range(draw(st.integers(1, 3))):
        # walk to a random dict inside the metadata
        node = m
        while True:
            keys = [k for k, v in node.items() if isinstance(v, dict)]
            if not keys or draw(st.booleans()):
                break
            node = node[draw(st.sampled_from(keys))]
        if not node:
            continue
        key = draw(st.sampled_from(sorted(node)))
        if draw(st.booleans()):
            del node[key]
        else:
            node[key] = draw(JSON_VALUE)
    return m


def check_load(meta_path: Path):
    """Either a valid experiment or a well-formed ExperimentError."""
    try:
        e = load_experiment(meta_path)
    except ExperimentError as err:
        assert Path(err.path).name in {"run.csv", "tiny.json"}, err.path
        assert err.line >= 0 and err.column >= 0 and err.message, str(err)
        assert str(err).startswith(f"{err.path}:{err.line}:{err.column}: ")
        return None
    for series in (e.inputs, e.pose):
        if series is not None:
            assert len(series.t) > 0 and all(math.isfinite(x) for x in series.t)
    return e


def check_cli_keeps_report(case_dir: Path, report: Path):
    """A bad experiment: exit 2, the previous report untouched."""
    sentinel = report / "report.html"
    assert cli.main(["validate", str(case_dir), "--reference-model", "--out", str(report),
                     "--no-progress"]) == EXIT_BAD_INPUT
    assert sentinel.read_text() == "previous good report"
    assert sorted(p.name for p in report.parent.iterdir()) == ["exp", "report"]


def _cases(pose_experiment):
    p = pose_experiment()
    return p, (p.parent / "run.csv").read_text(), json.loads(p.read_text())


def _write(d: Path, csv_text: str, meta: dict):
    exp = d / "exp"
    exp.mkdir()
    (exp / "run.csv").write_text(csv_text)
    (exp / "tiny.json").write_text(json.dumps(meta))
    report = previous_report(d / "report", "previous good report")
    return exp, report


def check_case(csv_text: str, meta: dict | str, must_fail: bool = False) -> None:
    """Write one experiment (metadata as a dict, or raw text) and check it."""
    with tempfile.TemporaryDirectory() as d:
        exp, report = _write(Path(d), csv_text, meta if isinstance(meta, dict) else {})
        if isinstance(meta, str):
            (exp / "tiny.json").write_text(meta)
        loaded = check_load(exp / "tiny.json")
        assert not (must_fail and loaded is not None), "a damaged file loaded"
        if loaded is None:
            check_cli_keeps_report(exp, report)


FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=DERANDOMIZE,
                suppress_health_check=[HealthCheck.too_slow])


def test_random_csv_damage(pose_experiment):
    _, csv_text, meta = _cases(pose_experiment)
    FUZZ(given(mutated_csv(csv_text))(lambda bad: check_case(bad, meta)))()


def test_random_metadata_damage(pose_experiment):
    _, csv_text, meta = _cases(pose_experiment)
    FUZZ(given(mutated_meta(meta))(lambda bad: check_case(csv_text, bad)))()


def test_metadata_that_is_not_json(pose_experiment):
    _, csv_text, _ = _cases(pose_experiment)

    @settings(max_examples=EXAMPLES // 2, deadline=None, derandomize=DERANDOMIZE)
    @given(st.text(max_size=300))
    def run(text):
        check_case(csv_text, '{"format": "tvharness-experiment/1", ' + text, must_fail=True)

    run()


def test_bom_and_trailing_blank_lines_change_nothing(pose_experiment):
    """Issue 20 (refused wrongly): a byte-order mark and blank lines at the end of the CSV and
    the metadata load the very same experiment."""
    p, csv_text, meta = _cases(pose_experiment)
    ref = load_experiment(p)
    (p.parent / "run.csv").write_text("\ufeff" + csv_text + "\n\n \n", encoding="utf-8")
    p.write_text("\ufeff" + json.dumps(meta) + "\n\n", encoding="utf-8")
    e = load_experiment(p)
    for a, b in ((ref.inputs, e.inputs), (ref.pose, e.pose)):
        assert np.array_equal(a.t, b.t) and all(np.array_equal(a.values[k], b.values[k]) for k in a.values)
