"""The FMI Compliance Checker (issue 17 items 3 and 4): the FMI 2.0 FMU checked as
Co-Simulation and as Model Exchange, the checker's own summary read (its exit code is 0
whatever it found), and the end state of its runs.

The checker (FMI 1.0/2.0, the one the FMI cross-check rules name) is built by `make
test-checker` from the source beside the repository (../shared/tools/fmu-compliance-checker,
mk/checker.mk), which runs this file with TV_CHECKER set; without it the tests skip.

Its Model Exchange run is explicit Euler with the fixed step -h, events detected at the end
of a step (not located). From the default experiment (V0 = 0.228 m/s, tracks stopped) the
vehicle brakes to rest in 15 ms; it alternated vx = +-0.07 m/s for 10 s before the rest
projection (model::hybrid::event_update, docs/model.md "Coming to rest under explicit
solvers"). X stays off the Co-Simulation result by Euler's own error, about h V0 / 2: the
first 10-ms step alone travels h V0 = 2.28 mm, the vehicle stops after 1.74 mm.
"""

import csv
import os
import re
import subprocess
from pathlib import Path

import pytest

V0 = 0.228  # the default experiment's initial speed (Table 1)


@pytest.fixture(scope="module")
def checker():
    exe = os.environ.get("TV_CHECKER")
    if not exe or not Path(exe).is_file():
        pytest.skip("the FMI Compliance Checker is not built: `make test-checker` builds it from "
                    "../shared/tools/fmu-compliance-checker and runs these tests (skipped without it)")
    return exe


def run(checker, fmu_path, kind, h, tmp_path):
    """One checker run: (warnings, errors, rows of the output CSV as dicts of floats)."""
    out, log = tmp_path / f"{kind}_{h}.csv", tmp_path / f"{kind}_{h}.log"
    unzip = tmp_path / f"unzip_{kind}_{h}"
    unzip.mkdir()
    cmd = [checker, "-k", kind, "-h", repr(h), "-n", "0", "-o", str(out), "-e", str(log), "-t", str(unzip), fmu_path]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    text = log.read_text()
    assert p.returncode == 0, f"{cmd}: exit {p.returncode}\n{text[-3000:]}"
    summary = re.search(r"(\d+) Warning\(s\)\s+(\d+) Error\(s\)", text)
    assert summary, f"no summary in the checker's log:\n{text[-3000:]}"
    with out.open(newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return int(summary.group(1)), int(summary.group(2)), rows, text


def problems(text):
    return [line for line in text.splitlines() if line.startswith(("[WARNING]", "[ERROR]", "[FATAL]"))]


@pytest.fixture(scope="module")
def cs_run(checker, fmu_path, tmp_path_factory):
    return run(checker, fmu_path, "cs", 0.01, tmp_path_factory.mktemp("cs"))


def test_checker_finds_nothing_in_co_simulation(cs_run, fmu_path):
    from fmpy import simulate_fmu

    warnings, errors, rows, text = cs_run
    print(f"checker CS (10-ms steps, 10 s): {warnings} warning(s), {errors} error(s); "
          f"end X = {rows[-1]['X']:.7e} m, vx = {rows[-1]['vx']:g} m/s")
    assert (warnings, errors) == (0, 0), problems(text)
    assert rows[-1]["time"] == pytest.approx(10.0)
    # The checker ran the FMU's own Co-Simulation: fmpy's 10-ms steps give the same numbers.
    ref = simulate_fmu(fmu_path, fmi_type="CoSimulation", stop_time=10.0, output_interval=0.01, output=["X", "vx"])
    assert rows[-1]["X"] == ref["X"][-1] and rows[-1]["vx"] == ref["vx"][-1] == 0.0
    assert 1.7e-3 < rows[-1]["X"] < 1.8e-3


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_checker_model_exchange_finds_nothing_and_comes_to_rest(checker, fmu_path, cs_run, h, tmp_path):
    warnings, errors, rows, text = run(checker, fmu_path, "me", h, tmp_path)
    x_cs = cs_run[2][-1]["X"]
    end = rows[-1]
    at_rest = next(r["time"] for r in rows if r["vx"] == 0.0)
    print(f"checker ME (explicit Euler, h = {h:g} s, 10 s): {warnings} warning(s), {errors} error(s); at rest from "
          f"t = {at_rest:g} s; end vx = {end['vx']:g} m/s, X = {end['X']:.6e} m, X - X_CS = {end['X'] - x_cs:.3e} m")
    assert (warnings, errors) == (0, 0), problems(text)
    assert end["time"] == pytest.approx(10.0)
    assert abs(end["vx"]) <= 1e-6 and end["vy"] == 0.0 and end["yaw_rate"] == 0.0
    # At rest from the end of the braking (15 ms) on, within two steps, and for good.
    assert at_rest <= 0.015 + 2 * h
    assert all(r["vx"] == 0.0 and r["X"] == end["X"] for r in rows if r["time"] >= at_rest)
    # X: Euler's error, not the model's. It is positive and less than one step's travel; at
    # 10 ms the first step alone goes further than the whole stop (so 1e-4 m is out of reach).
    assert 0.0 < end["X"] - x_cs < h * V0
    assert end["X"] >= h * V0
