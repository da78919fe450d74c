"""Random damage (hypothesis) to the newer commands' inputs, like test_harness_fuzz_inputs.py
for the experiment files (issue 20): a parameter file's tables (every reader of a table
that was accepted runs on it), the BorealTC logs of ``import borealtc``, the operating
point of ``linearize``. Each is accepted or refused with a message (exit 2), never another
exception, never a traceback, nothing written on a refusal."""
from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tvh_helpers import built_fmu, write_csv
from tvharness import cli
from tvharness.calibrate.params import dumps, load_params
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK, InputError
from tvharness.export import documentation
from tvharness.fmu import read_description

EXAMPLES = int(os.environ.get("TV_HARNESS_FUZZ_EXAMPLES", "120"))
DERANDOMIZE = os.environ.get("TV_FUZZ_RANDOM") != "1"


def fuzz(n):
    return settings(max_examples=max(5, n), deadline=None, derandomize=DERANDOMIZE,
                    suppress_health_check=[HealthCheck.too_slow])


#: a parameter file as calibrate writes it (every table, realistic values, NaN where it writes nan)
DOC = {
    "format": "tvharness-params/1",
    "parameters": {"mu_y": 0.31, "k_y": 0.02, "phi": 0.2},
    "fitted": {"mu_y": {"value": 0.31, "std_error": 0.01, "ci95": [0.29, 0.33], "bounds": [0.05, 1.0],
                        "start": 0.1, "unit": "", "at_bound": False},
               "k_y": {"value": 0.02, "std_error": math.nan, "ci95": [math.nan, math.nan], "bounds": [0.001, 0.2],
                       "start": 0.025, "unit": "m", "at_bound": False}},
    "current_model": {"a0": 2.5, "a1": 0.03, "unit_a0": "A", "unit_a1": "A/N", "model": "I = a0 + a1 * |F_T|"},
    "time_offsets": {"mode": "fixed", "ice_11": {"file": 0.19, "fitted": 0.0}},
    "baselines": {"B": 0.555, "B_eff": 0.9, "icr": {"y_L": 0.5, "y_R": -0.4, "x_ICR": 0.01}, "note": "n"},
    "provenance": {"date": "2025-01-01T00:00:00+00:00", "status": "converged", "message": "ok", "fmu": "f.fmu",
                   "fmu_guid": "{x}", "objective": {"signals": {"yaw_rate": 1.0}, "loss": "soft_l1"},
                   "training": [{"name": "ice_11", "metadata": "ice_11.json", "sha256": "ab", "duration_s": 45.0}],
                   "correlation": {"names": ["mu_y", "k_y"], "matrix": [[1.0, 0.2], [0.2, 1.0]]},
                   "warnings": ["w"]},
}

TOML_VALUE = st.recursive(
    st.one_of(st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
              st.text(max_size=6)),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.sampled_from(["a0", "value", "ci95", "y_L", "x", ""]),
                                                        c, max_size=3),
    max_leaves=5)


@st.composite
def damaged_doc(draw):
    import copy

    d = copy.deepcopy(DOC)
    for _ in range(draw(st.integers(1, 3))):
        node = d
        path = []
        while True:  # down to a random table or array (never the format itself)
            keys = [k for k, v in (node.items() if isinstance(node, dict) else enumerate(node))
                    if isinstance(v, (dict, list)) and v]
            if not keys or (path and draw(st.booleans())):
                break
            k = draw(st.sampled_from(sorted(keys, key=str)))
            path.append(k)
            node = node[k]
        keys = list(node.keys()) if isinstance(node, dict) else list(range(len(node)))
        k = draw(st.sampled_from(keys))
        if draw(st.integers(0, 4)) == 0 and isinstance(node, dict):
            del node[k]
        else:
            node[k] = draw(TOML_VALUE)
    return d


def _readers(pf, declared, path):
    """What reads a parameter file's tables: export-fmu's documentation, validate --baselines."""
    documentation("<html><body><h2>x</h2></body></html>", pf, declared, path)
    if pf.baselines.get("B_eff") is not None:
        float(pf.baselines["B_eff"])
        icr = dict(pf.baselines.get("icr", {}))
        assert not icr or all(isinstance(icr[k], (int, float)) for k in ("y_L", "y_R", "x_ICR"))
        ", ".join(t.get("name", "?") for t in pf.provenance.get("training", []))
    if pf.current_model is not None:
        assert all(math.isfinite(x) for x in pf.current_model)


def test_random_damage_to_a_parameter_files_tables():
    fmu = built_fmu()
    declared = read_description(fmu).parameters
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "p.toml"
        p.write_text(dumps(DOC))
        _readers(load_params(p, fmu), declared, p)  # the undamaged file is read and used

    @fuzz(EXAMPLES)
    @given(damaged_doc())
    def run(d):
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "p.toml"
            try:
                p.write_text(dumps(d))
            except TypeError:
                return  # not writable as TOML (a None)
            try:
                pf = load_params(p, fmu)
            except InputError as e:
                assert str(e).startswith(f"--params {p}"), str(e)
                return
            _readers(pf, declared, p)

    run()


# --------------------------------------------------------------------------- import borealtc
def _logs(folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(2500) * 0.01
    wz = 0.4 * np.sin(0.5 * t)
    write_csv(folder / "imu_00.csv", ["time", "wx", "wy", "wz", "ax", "ay", "az"],
              [(f"{a:.2f}", 0, 0, f"{w:.5f}", 0.01, 0.0, 9.81) for a, w in zip(t, wz)])
    tp = np.arange(0, 25.0, 1 / 6.5)
    dv = 0.4 * np.sin(0.5 * tp) * 0.555
    write_csv(folder / "pro_00.csv", ["time", "curL", "curR", "velL", "velR"],
              [(f"{a:.6f}", 1.0, 1.0, f"{0.3 - d / 2:.6f}", f"{0.3 + d / 2:.6f}") for a, d in zip(tp, dv)])
    return folder / "imu_00.csv", folder / "pro_00.csv"


CELL = st.one_of(st.sampled_from(["nan", "inf", "", " ", "1e999", "0x10", "1,5", "\ufeff1", "7" * 5000]),
                 st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=6))


@st.composite
def damaged_log(draw, text: str):
    lines = text.splitlines()
    op = draw(st.sampled_from(["cell", "header", "drop", "dup", "swap", "truncate", "bom", "blank", "scale_time"]))
    i = draw(st.integers(1, len(lines) - 1))
    if op in ("cell", "header"):
        row = 0 if op == "header" else i
        cells = lines[row].split(",")
        cells[draw(st.integers(0, len(cells) - 1))] = draw(CELL)
        lines[row] = ",".join(cells)
    elif op == "drop":
        del lines[i]
    elif op == "dup":
        lines.insert(i, lines[i])
    elif op == "swap":
        j = draw(st.integers(1, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "truncate":
        return text[:draw(st.integers(0, len(text)))]
    elif op == "bom":
        return "\ufeff" + text
    elif op == "blank":
        lines += [""] * draw(st.integers(1, 3))
    elif op == "scale_time":
        f = draw(st.sampled_from([1000.0, 1e-3, -1.0]))
        off = draw(st.sampled_from([0.0, 1.7e9, 5000.0]))
        lines = [lines[0]] + [",".join([repr(float(r.split(",")[0]) * f + off)] + r.split(",")[1:])
                              for r in lines[1:]]
    return "\n".join(lines) + "\n"


def _cli(*args):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in args])
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue(), err.getvalue()
    return code, err.getvalue()


def test_random_damage_to_the_borealtc_logs_of_an_import():
    with tempfile.TemporaryDirectory() as tmp:
        imu, pro = _logs(Path(tmp) / "ICE")
        texts = {"imu": imu.read_text(), "pro": pro.read_text()}

    @fuzz(EXAMPLES // 4)
    @given(st.sampled_from(["imu", "pro"]), st.data())
    def run(which, data):
        bad = data.draw(damaged_log(texts[which]))
        with tempfile.TemporaryDirectory() as tmp:
            imu, pro = _logs(Path(tmp) / "ICE")
            (imu if which == "imu" else pro).write_text(bad, encoding="utf-8")
            out = Path(tmp) / "i.json"
            code, err = _cli("import", "borealtc", imu, pro, "--out", out)
            assert code in (EXIT_OK, EXIT_BAD_INPUT), err
            assert out.exists() == (code == EXIT_OK), err
            assert sorted(q.name for q in Path(tmp).iterdir()) == (["ICE", "i.json"] if code == EXIT_OK else ["ICE"])

    run()


# --------------------------------------------------------------------------- linearize --at
POINT = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                  st.sampled_from([0.0, -0.0, 1e-300, 0.1, 4.0, 20.0, 25.0, 1e6, 1e7, 1e300, -1e300]))


def test_random_operating_points_of_linearize():
    fmu = built_fmu()
    names = ["X", "Y", "psi", "vx", "vy", "yaw_rate", "u", "v", "r", "omega_L", "omega_R"]

    @fuzz(EXAMPLES // 8)
    @given(st.dictionaries(st.sampled_from(names), POINT, min_size=1, max_size=4),
           st.sampled_from([None, "0.001", "0.1", "3600", "1e4"]))
    def run(at, dt):
        with tempfile.TemporaryDirectory() as tmp:
            args = ["linearize", "--fmu", fmu, "--at", ",".join(f"{k}={v!r}" for k, v in at.items()),
                    "--out", Path(tmp) / "l"] + (["--dt", dt] if dt else [])
            code, err = _cli(*args)
            assert code in (EXIT_OK, EXIT_BAD_INPUT), err
            assert (Path(tmp) / "l").exists() == (code == EXIT_OK), err

    run()
