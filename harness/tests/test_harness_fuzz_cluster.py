"""Issue 20: a Dask scheduler or worker dying mid-run, in `sweep` and `calibrate`.

A cluster of its own per test (a scheduler and two worker processes on loopback, as in
test_sweep_dask.py), killed while the command runs: a dead scheduler is a message and exit 2,
never a traceback (FutureCancelledError, CommClosedError), the sweep's rows kept and
`--resume` completing them; a dead worker is survived (its chunks run again on the other).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tvh_helpers import built_fmu, same_rows
from tvharness import sweep as sw

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "harness"
ENV = dict(os.environ, PYTHONPATH=str(HARNESS) + os.pathsep + os.environ.get("PYTHONPATH", ""))

SLOW = """
[sweep]
duration = 4.0
comm_step = 0.001
stepping = "comm_step"
samples = 12
seed = 5
[parameters]
m = { dist = "uniform", low = 1.5, high = 1.9 }
[inputs]
manoeuvres = ["right_turn", "left_turn"]
"""


class Cluster:
    """A scheduler and ``n`` workers (one thread each, no nanny) on 127.0.0.1."""

    def __init__(self, d: Path, n: int = 2):
        self.d, self.procs, self.logs = d, {}, []
        d.mkdir(parents=True, exist_ok=True)
        sched_file = d / "scheduler.json"
        self.start("scheduler", ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                                 "--no-dashboard", "--scheduler-file", str(sched_file)])
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            if time.monotonic() > deadline or self.procs["scheduler"].poll() is not None:
                self.stop()
                pytest.fail("dask scheduler did not start:\n" + (d / "scheduler.log").read_text())
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(sched_file.read_text())["address"]
        for i in range(n):
            self.start(f"w{i}", ["distributed.cli.dask_worker", self.address, "--nthreads", "1", "--no-nanny",
                                 "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}",
                                 "--local-directory", str(d / f"w{i}")])
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=60)

    def start(self, name, args):
        log = open(self.d / f"{name}.log", "w")
        self.logs.append(log)
        self.procs[name] = subprocess.Popen([sys.executable, "-m", *args], env=ENV, cwd=self.d, stdout=log,
                                            stderr=subprocess.STDOUT)

    def kill(self, name):
        self.procs[name].send_signal(signal.SIGKILL)
        self.procs[name].wait(timeout=30)

    def stop(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
        for p in self.procs.values():
            p.wait(timeout=30)
        for log in self.logs:
            log.close()


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path / "dask")
    yield c
    c.stop()


def _sweep(tmp_path, out, *extra):
    spec = tmp_path / "slow.toml"
    spec.write_text(SLOW)
    cmd = [sys.executable, "-m", "tvharness", "sweep", str(spec), "--fmu", str(built_fmu()), "--out", str(out),
           "--chunk-size", "1", "--no-progress", *extra]
    return spec, cmd, subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_rows(proc, out: Path, n: int, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if out.exists() and out.read_text().count("\n") >= n + 1:
            return
        if proc.poll() is not None:
            pytest.fail(f"the sweep ended before {n} rows: {proc.stderr.read()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"fewer than {n} rows within {timeout:g} s")


def test_sweep_when_the_dask_scheduler_dies_keeps_its_rows_and_exits_2(tmp_path, cluster):
    out = tmp_path / "s.csv"
    spec, cmd, proc = _sweep(tmp_path, out, "--scheduler", cluster.address)
    _wait_rows(proc, out, 2)
    cluster.kill("scheduler")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert "Dask cluster" in err and "--resume continues" in err, err
    kept = sw.read_results(out)
    assert 2 <= len(kept) < 24 and all(r["status"] == "ok" for r in kept)
    # the rows are good: --resume completes them locally, equal to a local run
    done = subprocess.run([c for c in cmd if c not in ("--scheduler", cluster.address)] + ["--resume", "--workers", "2"],
                          env=ENV, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    ref = tmp_path / "ref.csv"
    sw.run_sweep(sw.load_spec(spec), built_fmu(), ref, workers=2, progress=False)
    assert same_rows(sw.read_results(out), sw.read_results(ref))


def test_sweep_when_a_dask_worker_dies_finishes_on_the_other(tmp_path, cluster):
    out = tmp_path / "w.csv"
    _, _, proc = _sweep(tmp_path, out, "--scheduler", cluster.address)
    _wait_rows(proc, out, 2)
    cluster.kill("w0")
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    rows = sw.read_results(out)
    assert len(rows) == 24 and all(r["status"] == "ok" for r in rows), [r["status"] for r in rows]


def test_calibrate_when_the_dask_scheduler_dies_is_exit_2_and_writes_nothing(tmp_path, cluster):
    cal = tmp_path / "cal.toml"
    data = REPO / "data" / "borealtc"
    cal.write_text(f'experiments = ["{data / "ice_11.json"}"]\n[fit]\nmax_nfev = 200\nstarts = 1\n')
    proc = subprocess.Popen([sys.executable, "-m", "tvharness", "calibrate", str(cal), "--fmu", str(built_fmu()),
                             "--out", str(tmp_path / "out"), "--scheduler", cluster.address, "--no-progress"],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # the fit has started when the workers have a runner for the job (a few simulations in)
    from distributed import Client

    def loaded():
        from tvharness import sweep

        return sweep.loaded_runners()

    deadline = time.monotonic() + 180
    with Client(cluster.address, timeout="30s") as c:
        while time.monotonic() < deadline and proc.poll() is None:
            if any(c.run(loaded).values()):
                break
            time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()[1]
    time.sleep(1.0)
    cluster.kill("scheduler")
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert "Dask cluster" in err, err
    assert not (tmp_path / "out").exists()
