"""Random damaged sweep definitions (hypothesis), like test_harness_fuzz_inputs.py for the
experiment files: every one is either accepted (a SweepSpec whose cases can be made, exit 0
from the command) or refused with a SweepError message (exit 2, nothing written); never
another exception, never a traceback."""
from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import built_fmu
from tvharness import cli
from tvharness import sweep as sw
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK
from tvharness.sweep import spec as sp

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=DERANDOMIZE,
                suppress_health_check=[HealthCheck.too_slow])

BASE = {
    "sweep": {"duration": 0.5, "comm_step": 0.01, "samples": 2, "seed": 3, "chunk_size": 4},
    "parameters": {"m": {"dist": "normal", "mean": 1.7, "std": 0.1, "min": 1.4, "max": 2.0},
                   "V0": {"dist": "uniform", "low": 0.0, "high": 0.3},
                   "mu_y": [0.45, 0.55], "coupling": True, "solver": [0, 1]},
    "inputs": {"manoeuvres": ["forward", "right_turn"], "pairs": [[1.0, 2.0]], "omega_L": [3.0]},
}
KEYS = ["sweep", "parameters", "inputs", "experiments", "duration", "comm_step", "samples", "seed",
        "chunk_size", "case_timeout", "stepping", "m", "mu_y", "traction_law", "h_max", "omega_L", "omega_R",
        "pairs", "manoeuvres", "files", "dist", "low", "high", "mean", "std", "mu", "median", "sigma", "min",
        "max", "", "nonsense"]
NUMBER = st.one_of(
    st.integers(-3, 20),
    st.sampled_from([0, -1, 2**63, sp.MAX_SAMPLES + 1, sp.MAX_CHUNK + 1, 10**30, 1e-300, -0.0, 1e300, 0.5]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
)
SCALAR = st.one_of(st.none(), st.booleans(), NUMBER, st.text(max_size=8),
                   st.sampled_from(["forward", "pivot_left", "uniform", "normal", "lognormal", "segments",
                                    "comm_step", "many", "nope.csv"]))
ANY = st.recursive(SCALAR, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.sampled_from(KEYS), c,
                                                                                max_size=4), max_leaves=8)
#: plausible values (numbers, short lists of numbers) half of the time, anything otherwise
VALUE = st.one_of(NUMBER, st.lists(NUMBER, min_size=1, max_size=3), ANY)


@st.composite
def mutated(draw):
    d = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 4))):
        node = d
        while True:  # walk to a random table (or list) inside the definition
            subs = [k for k, v in (node.items() if isinstance(node, dict) else enumerate(node))
                    if isinstance(v, (dict, list)) and v]
            if not subs or draw(st.booleans()):
                break
            node = node[draw(st.sampled_from(subs))]
        op = draw(st.sampled_from(["set", "del", "add"]))
        if isinstance(node, list):
            i = draw(st.integers(0, len(node) - 1))
            if op == "del":
                del node[i]
            else:
                node[i] = draw(VALUE)
        elif op == "add" or not node:
            node[draw(st.sampled_from(KEYS))] = draw(VALUE)
        else:
            key = draw(st.sampled_from(sorted(node)))
            if op == "del":
                del node[key]
            else:
                node[key] = draw(VALUE)
    return d


def check_definition(path: Path) -> None:
    fmu = built_fmu()
    try:
        spec = sw.load_spec(path, fmu=fmu)
    except sw.SweepError as e:
        assert str(e), "an empty message"
        accepted = False
    else:
        accepted = True
        n = spec.n_cases()
        assert 1 <= n <= sp.MAX_CASES
        for i in {0, n - 1}:
            c = spec.case(i)
            assert len(c.id) == 16 and all(math.isfinite(float(v)) for _, v in c.params)
    out = path.parent / "out.csv"
    code = cli.main(["sweep", str(path), "--fmu", str(fmu), "--out", str(out), "--workers", "0",
                     "--limit", "0", "--no-progress"])
    # --limit 0 only checks: nothing written either way (issue 20: it wrote a header-only CSV)
    assert code == (EXIT_OK if accepted else EXIT_BAD_INPUT) and not out.exists()
    assert not out.with_name(out.name + ".sweep.json").exists()


def test_random_damage_to_a_json_definition():
    @FUZZ
    @given(mutated())
    def run(d):
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "s.json"
            p.write_text(json.dumps(d))
            check_definition(p)

    run()


TOML = """[sweep]
duration = 0.5
comm_step = 0.01
samples = 2
[parameters]
m = { dist = "normal", mean = 1.7, std = 0.1, min = 1.4, max = 2.0 }
mu_y = [0.45, 0.55]
[inputs]
manoeuvres = ["forward"]
"""


def test_random_text_in_a_toml_definition():
    @settings(max_examples=EXAMPLES // 2, deadline=None, derandomize=DERANDOMIZE,
              suppress_health_check=[HealthCheck.too_slow])
    @given(st.integers(0, len(TOML)), st.text(max_size=40))
    def run(at, text):
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "s.toml"
            p.write_text(TOML[:at] + text + TOML[at:])
            check_definition(p)

    run()


# --------------------------------------------------------------------------- resume (issue 20)
GRID = """[sweep]
duration = 0.2
[parameters]
mu_y = [0.4, 0.5, 0.6]
m = [1.6, 1.8, 2.0]
[inputs]
pairs = [[1.0, 2.0], [2.0, 1.0], [3.0, 3.0], [-1.0, 1.0], [1.0, -1.0], [0.0, 0.0]]
"""


def _grid(tmp_path, text=GRID, name="g.toml"):
    p = Path(tmp_path) / name
    p.write_text(text)
    return p


def _cli(*args):
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in args])
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue(), err.getvalue()
    return code, err.getvalue()


def _partial(tmp_path, n=20, spec=None):
    """A sweep output of ``n`` of the grid's 54 cases (and its record)."""
    spec = spec or _grid(tmp_path)
    out = Path(tmp_path) / "out.csv"
    code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", out, "--workers", "0", "--limit", n,
                     "--no-progress")
    assert code == EXIT_OK, err
    return spec, out


def _ids(out: Path) -> list:
    import csv

    with open(out, newline="") as f:
        return [r[0] for r in list(csv.reader(f))[1:] if r]


def test_resume_refuses_rows_of_another_fmu(tmp_path):
    spec, out = _partial(tmp_path)
    other = tmp_path / "other.fmu"
    other.write_bytes(built_fmu().read_bytes() + b"\0")  # another file: another SHA-256 (a rebuilt FMU)
    before = out.read_bytes()
    code, err = _cli("sweep", spec, "--fmu", other, "--out", out, "--resume", "--workers", "0", "--no-progress")
    assert code == EXIT_BAD_INPUT and "made by another FMU" in err, err
    assert out.read_bytes() == before


def test_resume_refuses_rows_of_another_definition(tmp_path):
    """59 case ids for a grid of 54: the rows of a larger grid are not resumed into it."""
    bigger = _grid(tmp_path, GRID.replace("0.4, 0.5, 0.6", "0.4, 0.5, 0.6, 0.7"), "big.toml")
    _, out = _partial(tmp_path, n=72, spec=bigger)
    before = out.read_bytes()
    code, err = _cli("sweep", _grid(tmp_path), "--fmu", built_fmu(), "--out", out, "--resume", "--workers", "0",
                     "--no-progress")
    assert code == EXIT_BAD_INPUT and "18 of its 72 rows are not cases of this definition (54 cases" in err, err
    assert out.read_bytes() == before
    # the other way round is a valid resume: every row of the smaller grid is a case of the larger
    small = tmp_path / "small"
    small.mkdir()
    _, out2 = _partial(small, n=54)
    code, err = _cli("sweep", bigger, "--fmu", built_fmu(), "--out", out2, "--resume", "--workers", "0",
                     "--no-progress")
    assert code == EXIT_OK, err
    assert len(_ids(out2)) == len(set(_ids(out2))) == 72


def test_resume_refuses_a_made_up_id_marked_ok(tmp_path):
    spec, out = _partial(tmp_path)
    lines = out.read_text().splitlines()
    lines.append("0123456789abcdef" + lines[1][16:])
    out.write_text("\n".join(lines) + "\n")
    code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", out, "--resume", "--workers", "0", "--no-progress")
    assert code == EXIT_BAD_INPUT and "0123456789abcdef" in err and "not cases of this definition" in err, err


def test_resume_of_an_output_without_its_record_is_refused(tmp_path):
    spec, out = _partial(tmp_path)
    out.with_name(out.name + ".sweep.json").unlink()
    code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", out, "--resume", "--workers", "0", "--no-progress")
    assert code == EXIT_BAD_INPUT and "has no record of the FMU that made its rows" in err, err


def test_two_concurrent_resumes_on_one_output_leave_no_duplicated_id(tmp_path):
    """Two `--resume` runs at once on one CSV: one runs, the other is refused (the output is
    locked); every case id once."""
    import subprocess
    import sys

    spec, out = _partial(tmp_path, n=4)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    cmd = [sys.executable, "-m", "tvharness", "sweep", str(spec), "--fmu", str(built_fmu()), "--out", str(out),
           "--resume", "--workers", "1", "--no-progress"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in "ab"]
    res = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    codes = sorted(r[2] for r in res)
    assert codes in ([0, 0], [0, 2]), res
    if codes == [0, 2]:
        assert any("another sweep is writing this output" in r[1] for r in res), res
    ids = _ids(out)
    assert len(ids) == len(set(ids)) == 54


def test_limit_0_writes_nothing(tmp_path):
    spec = _grid(tmp_path)
    out = tmp_path / "new.csv"
    code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", out, "--workers", "0", "--limit", "0",
                     "--no-progress")
    assert code == EXIT_OK and not out.exists() and not list(tmp_path.glob("new.csv*")), err
    _, part = _partial(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.glob("out.csv*")}
    code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", part, "--resume", "--limit", "0", "--workers", "0",
                     "--no-progress")
    assert code == EXIT_OK, err
    assert {p.name: p.read_bytes() for p in tmp_path.glob("out.csv*")} == before


@st.composite
def damaged_rows(draw, lines):
    lines = list(lines)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["dup", "drop", "edit_id", "fail", "ok", "tear", "blank"]))
        i = draw(st.integers(1, len(lines) - 1))
        if op == "dup":
            lines.insert(i, lines[i])
        elif op == "drop" and len(lines) > 2:
            del lines[i]
        elif op == "edit_id":
            lines[i] = draw(st.text("0123456789abcdef", min_size=16, max_size=16)) + lines[i][16:]
        elif op == "fail":
            lines[i] = lines[i].rsplit(",", 1)[0] + ",error: made up"
        elif op == "ok":
            lines[i] = lines[i].rsplit(",", 1)[0] + ",ok"
        elif op == "tear":
            lines[-1] = lines[-1][:draw(st.integers(0, len(lines[-1])))]
        elif op == "blank":
            lines.insert(i, "")
    return lines


def test_random_damage_to_a_resumed_output(tmp_path):
    """A damaged output (rows doubled, dropped, ids edited, statuses changed, a torn line):
    --resume either completes it, exactly one row per case id of the definition, or is
    refused (exit 2) with the output as it was."""
    spec, out = _partial(tmp_path, n=10)
    good = out.read_text().splitlines()
    ids54 = None

    @settings(max_examples=max(10, EXAMPLES // 6), deadline=None, derandomize=DERANDOMIZE,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(damaged_rows(good))
    def run(lines):
        nonlocal ids54
        text = "\n".join(lines) + ("\n" if lines[-1] else "")
        out.write_text(text)
        code, err = _cli("sweep", spec, "--fmu", built_fmu(), "--out", out, "--resume", "--workers", "0",
                         "--no-progress")
        if code == EXIT_BAD_INPUT:
            assert out.read_text() == text, err
            return
        assert code in (EXIT_OK, 1), err
        ids = _ids(out)
        assert len(ids) == len(set(ids)), "a case id twice"
        if ids54 is None:
            ids54 = {sw.load_spec(spec).case(i).id for i in range(54)}
        assert set(ids) == ids54

    run()
