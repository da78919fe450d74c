"""The benchmark measures what it says: the loops drive the model, the baselines do not,
the runner and scipy compute the same manoeuvre, and the report holds the tables. (No
speed assertions here: the figures are printed by `make bench`.)"""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from tvh_helpers import built_fmu
from tvharness import bench
from tvharness.commands import bench as bench_command
from tvharness.runner import FmuRunner, Plan


@pytest.fixture(scope="module")
def fmu():
    return built_fmu()


def test_the_fmpy_loop_runs_the_manoeuvre_and_its_baselines_do_not(fmu):
    inst = bench._FmpyInstance(fmu)
    try:
        u = [4.0, 2.0]
        xy = inst.outputs[:3]  # X, Y, psi
        bench._fmpy_loop(inst, 0.01, u, True, inst.outputs)
        after = inst.s.getReal(xy)
        with FmuRunner(fmu) as r:
            ref = r.final(Plan.constant(4.0, 2.0, 10.0, comm_step=0.01), outputs=("X", "Y", "psi"), merge=False)
        assert after == [ref["X"], ref["Y"], ref["psi"]]  # the whole 10-s right turn
        for reads in (inst.params, inst.outputs):  # the honest and the old baseline: no step taken
            bench._fmpy_loop(inst, 0.01, u, False, reads)
            assert inst.s.getReal(xy) == [0.0, 0.0, 0.0]
        # the honest baseline reads stored values (parameters), not outputs
        names = {v.valueReference: v for v in inst.md.modelVariables}
        assert {names[v].causality for v in inst.params} == {"parameter"}
        assert {names[v].causality for v in inst.outputs} == {"output"} and len(inst.outputs) == 13
    finally:
        inst.close()
    assert ref["psi"] < 0 and ref["X"] > 0


def test_runner_and_scipy_compute_the_same_manoeuvre(fmu):
    r = bench.runner_vs_scipy(fmu, repeats=1)
    assert r["points"] == 1001
    assert r["err_fmu"] < 1e-5 and r["err_lsoda6"] < 1e-5  # both near the converged solution
    assert r["err_lsoda3"] > r["err_lsoda6"]
    assert all(r[k] > 0 for k in ("fmu13", "fmu3", "fmu_final", "lsoda6", "lsoda3"))


def test_bench_command_writes_the_tables(tmp_path, fmu):
    ap = argparse.ArgumentParser()
    bench_command.add_parser(ap.add_subparsers(dest="cmd"))
    out = tmp_path / "benchmarks.md"
    # the only FMU at hand as the "trivial" baseline FMU: the option works with any FMU
    ns = ap.parse_args(["bench", "--fmu", str(fmu), "--out", str(out), "--repeats", "2",
                        "--big-sweep", "12", "--sweep-repeats", "1", "--sweep-workers", "2",
                        "--baseline-fmu", str(fmu)])
    assert ns.func(ns) == 0
    text = out.read_text()
    assert "| `FmuRunner.simulate`, all 13 outputs (default solver) |" in text
    assert "Target (issue 9): the 10-s manoeuvre with 10-ms output" in text
    assert "| 1 ms | 10000 |" in text and "| 10 ms | 1000 |" in text
    assert f"the same loop on `{fmu.name}`" in text
    for stepping in ("segments", "comm_step"):
        assert f"| {stepping} | 1 | 12 | 1 |" in text and f"| {stepping} | 2 | 12 | 1 |" in text
    assert "Target (issue 9): 2 workers at least 1.85× faster than 1" in text
    assert bench.machine()["cpu"] in text


def test_bench_definition_is_a_valid_sweep(fmu):
    from tvharness import sweep as sw

    spec = sw.parse_spec(bench.bench_definition(10))
    sw.check_spec(spec, fmu)
    assert spec.n_cases() == 10 and {c.manoeuvre for c in spec.iter_cases()} == {"right_turn"}
    assert np.all([c.duration == 10.0 and c.comm_step == 0.01 for c in spec.iter_cases()])


def test_missing_fmu_is_an_error(tmp_path):
    ap = argparse.ArgumentParser()
    bench_command.add_parser(ap.add_subparsers(dest="cmd"))
    ns = ap.parse_args(["bench", "--fmu", str(tmp_path / "none.fmu")])
    assert ns.func(ns) == 2
    ns = ap.parse_args(["bench", "--fmu", str(built_fmu()), "--baseline-fmu", str(tmp_path / "none.fmu")])
    assert ns.func(ns) == 2
