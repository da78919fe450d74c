"""The sweep on a real dask.distributed cluster: a scheduler and two worker
processes started on loopback, reached through the same code path as
``sweep --scheduler tcp://...``. The rows must equal the local run's, bit for bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tvh_helpers import built_fmu, same_rows
from tvharness import sweep as sw
from tvharness.commands import sweep as sweep_command

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "harness"

SPEC = """
[sweep]
duration = 2.0
comm_step = 0.01
samples = 10
seed = 5
[parameters]
m = { dist = "uniform", low = 1.5, high = 1.9 }
mu_y = [0.45, 0.6]
[inputs]
manoeuvres = ["right_turn", "left_turn"]
"""


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`dask scheduler` + 2 × `dask worker` (1 thread each, separate processes) on 127.0.0.1."""
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(HARNESS) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    logs = []
    procs = []

    def start(args, name):
        log = open(d / f"{name}.log", "w")
        logs.append(log)
        procs.append(subprocess.Popen([sys.executable, "-m", *args], env=env, cwd=d,
                                      stdout=log, stderr=subprocess.STDOUT))

    try:
        start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
               "--no-dashboard", "--scheduler-file", str(sched_file)], "scheduler")
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                pytest.fail("dask scheduler did not start:\n" + (d / "scheduler.log").read_text())
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but be safe against a partial read
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                   "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}",
                   "--local-directory", str(d / f"w{i}")], f"worker{i}")
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
            pids = c.run(os.getpid)
        assert len(set(pids.values())) == 2
        yield address
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
        for log in logs:
            log.close()


def test_dask_sweep_equals_local_sweep(tmp_path, cluster):
    fmu = built_fmu()
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC)
    spec = sw.load_spec(spec_file)
    assert len(spec.cases()) == 40

    local = sw.run_sweep(spec, fmu, tmp_path / "local.parquet", workers=2, progress=False)
    assert local.n_run == 40 and local.n_failed == 0

    # the CLI path, as `python -m tvharness sweep ... --scheduler tcp://...`
    import argparse

    ap = argparse.ArgumentParser()
    sweep_command.add_parser(ap.add_subparsers(dest="cmd"))
    ns = ap.parse_args(["sweep", str(spec_file), "--fmu", str(fmu), "--out", str(tmp_path / "dask.parquet"),
                        "--scheduler", cluster, "--chunk-size", "4", "--no-progress"])
    assert ns.func(ns) == 0

    a, b = sw.read_results(tmp_path / "local.parquet"), sw.read_results(tmp_path / "dask.parquet")
    assert len(b) == 40 and all(r["status"] == "ok" for r in b)
    assert same_rows(a, b)

    # both workers took part, each with one FMU instance kept across its tasks
    from distributed import Client

    def loaded():
        from tvharness import sweep

        return sweep.loaded_runners()

    with Client(cluster, timeout="30s") as c:
        counts = c.run(loaded)
    assert sorted(counts.values()) == [1, 1]

    # resume through the cluster: a partial Dask run completed by a second one
    part = tmp_path / "part.csv"
    r1 = sw.run_sweep(spec, fmu, part, scheduler=cluster, limit=15, chunk_size=5, progress=False)
    r2 = sw.run_sweep(spec, fmu, part, scheduler=cluster, resume=True, chunk_size=5, progress=False)
    assert (r1.n_run, r2.n_skipped, r2.n_run) == (15, 15, 25)
    assert same_rows(sw.read_results(part), a)
