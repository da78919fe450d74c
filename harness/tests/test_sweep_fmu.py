"""End-to-end sweep tests on the built FMU (TV_FMU, default dist/TrackedVehicle.fmu).

They fail, not skip, when the FMU is missing: `make test` builds it first.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from tvh_helpers import built_fmu, same_rows
from tvharness import sweep as sw
from tvharness.commands import sweep as sweep_command
from tvharness.runner import FmuRunner

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "harness"


@pytest.fixture(scope="module")
def fmu() -> Path:
    return built_fmu()


SPEC = """
[sweep]
duration = 2.0
comm_step = 0.01
samples = 3
seed = 11
[parameters]
mu_y = [0.45, 0.55]
m = { dist = "normal", mean = 1.7, std = 0.1, min = 1.5, max = 1.9 }
[inputs]
manoeuvres = ["forward", "right_turn", "left_turn"]
"""

#: long enough (seconds) that a signal lands in the middle: 240 cases of 10 s at 1-ms steps
SLOW = SPEC.replace("samples = 3", "samples = 40").replace("duration = 2.0", "duration = 10.0") \
           .replace("comm_step = 0.01", 'comm_step = 0.001\nstepping = "comm_step"')


def write_spec(tmp_path: Path, text: str = SPEC, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def cli(capsys):
    """``tvharness sweep ARGS`` in this process: (exit code, stdout, stderr)."""
    from tvharness import cli as tvcli

    def run(*args):
        capsys.readouterr()
        try:
            code = tvcli.main(["sweep", *map(str, args)])
        except SystemExit as e:  # argparse refuses an option
            code = e.code
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, code, out, err)
    return run


def test_sweep_rows_hold_the_final_pose_of_each_case(tmp_path, fmu):
    spec = sw.load_spec(write_spec(tmp_path))
    res = sw.run_sweep(spec, fmu, tmp_path / "r.csv", workers=0, progress=False)
    assert (res.n_cases, res.n_run, res.n_failed, res.n_skipped) == (18, 18, 0, 0)
    rows = sw.read_results(tmp_path / "r.csv")
    assert len(rows) == 18 and all(r["status"] == "ok" for r in rows)
    by = {}
    for r in rows:
        by.setdefault((r["mu_y"], r["m"]), {})[r["manoeuvre"]] = r
    assert len(by) == 6
    for group in by.values():
        f, rt, lt = group["forward"], group["right_turn"], group["left_turn"]
        assert f["X"] > 0.05 and abs(f["Y"]) < 1e-12 and f["psi"] == 0.0
        assert rt["psi"] < 0 < lt["psi"]
        # mirror symmetry of the two turns
        assert lt["X"] == pytest.approx(rt["X"], rel=1e-9, abs=1e-12)
        assert lt["Y"] == pytest.approx(-rt["Y"], rel=1e-9, abs=1e-12)
    # the three sampled masses change the outcome: the rows are not copies of one run
    assert len({g["right_turn"]["psi"] for g in by.values()}) >= 3


def test_reset_reuse_gives_the_same_rows_as_fresh_instances(tmp_path, fmu):
    """One instance reused through fmi2Reset must not carry state between cases."""
    spec = sw.load_spec(write_spec(tmp_path))
    cases = spec.cases()
    with sw.CaseRunner(fmu) as reused:
        rows_reused = [reused.run(c) for c in reversed(cases)][::-1]
    rows_fresh = []
    for c in cases:
        with sw.CaseRunner(fmu) as r:
            rows_fresh.append(r.run(c))
    assert same_rows(rows_reused, rows_fresh)


@pytest.mark.parametrize("solver", [0, 1])
def test_one_step_per_case_against_one_step_per_comm_step(tmp_path, fmu, solver):
    """The fast path (one fmi2DoStep per constant-input case) against the stepped path
    (one per 10 ms): bit for bit with the fixed-step solver; with the default adaptive
    solver within docs/sweep.md's tolerance, 1e-5 x max(1, |value|) (the model contract's
    position accuracy; measured: 3.5e-6 m on 150 random cases over the input envelope)."""
    text = SPEC.replace("[inputs]", f"solver = {solver}\n[inputs]\npairs = [[20.0, -20.0], [-13.5, 7.25]]")
    rows = {}
    for stepping in ("segments", "comm_step"):
        spec = sw.load_spec(write_spec(tmp_path, text.replace("[parameters]", f'stepping = "{stepping}"\n'
                                                                               "[parameters]")))
        sw.run_sweep(spec, fmu, tmp_path / f"{stepping}.csv", workers=0, progress=False)
        rows[stepping] = sw.read_results(tmp_path / f"{stepping}.csv")
    a, b = rows["segments"], rows["comm_step"]
    assert [r["case_id"] for r in a] == [r["case_id"] for r in b] and len(a) == 30  # same ids either way
    if solver == 0:
        assert same_rows(a, b)
    else:
        assert not same_rows(a, b)  # they do differ: the test below measures something
        for ra, rb in zip(a, b):
            for k in ("X", "Y", "psi", "vx", "vy", "yaw_rate", "F_TL", "F_TR"):
                assert abs(ra[k] - rb[k]) <= 1e-5 * max(1.0, abs(rb[k])), (k, ra[k], rb[k])


def test_two_workers_equal_in_process_and_csv_equals_parquet(tmp_path, fmu):
    spec = sw.load_spec(write_spec(tmp_path))
    sw.run_sweep(spec, fmu, tmp_path / "a.parquet", workers=0, progress=False)
    sw.run_sweep(spec, fmu, tmp_path / "b.csv", workers=2, chunk_size=2, progress=False)
    a, b = sw.read_results(tmp_path / "a.parquet"), sw.read_results(tmp_path / "b.csv")
    assert len(a) == 18 and same_rows(a, b)


def test_resume_after_a_partial_run_gives_the_full_result(tmp_path, fmu):
    spec = sw.load_spec(write_spec(tmp_path))
    full = tmp_path / "full.parquet"
    sw.run_sweep(spec, fmu, full, workers=0, progress=False)
    part = tmp_path / "part.parquet"
    r1 = sw.run_sweep(spec, fmu, part, workers=0, limit=7, chunk_size=3, progress=False)
    assert r1.n_run == 7 and len(sw.read_results(part)) == 7
    r2 = sw.run_sweep(spec, fmu, part, workers=2, resume=True, progress=False)
    assert (r2.n_skipped, r2.n_run) == (7, 11)
    assert same_rows(sw.read_results(part), sw.read_results(full))
    r3 = sw.run_sweep(spec, fmu, part, workers=2, resume=True, progress=False)
    assert r3.n_run == 0 and r3.n_skipped == 18


def _children(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def _start_slow_sweep(tmp_path, fmu, out, workers="2"):
    spec_file = write_spec(tmp_path, SLOW)
    env = dict(os.environ, PYTHONPATH=str(HARNESS) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               TMPDIR=str(tmp_path))
    cmd = [sys.executable, "-m", "tvharness.sweep", str(spec_file), "--fmu", str(fmu),
           "--out", str(out), "--workers", workers, "--chunk-size", "2", "--no-progress"]
    # SIGINT as in a terminal even when this test runs in the background (where it is ignored, and
    # the ignored disposition is inherited)
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if out.exists() and out.read_text().count("\n") >= 5:
            return proc, cmd, env, spec_file
        if proc.poll() is not None:
            pytest.fail(f"sweep ended before it could be stopped: {proc.stderr.read()}")
        time.sleep(0.02)
    proc.kill()
    pytest.fail("no rows written within 90 s")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_a_stopped_parent_leaves_no_worker_and_no_temporary_folder(tmp_path, fmu, sig, code):
    """SIGINT, SIGTERM or SIGKILL of the sweep process (not of its group): its workers end
    within seconds (a watchdog in each notices the parent is gone); the rows are kept;
    --resume completes the sweep; the next run leaves no temporary folder."""
    out = tmp_path / "k.csv"
    proc, cmd, env, spec_file = _start_slow_sweep(tmp_path, fmu, out)
    try:
        workers = _children(proc.pid)
        assert len([p for p in workers if "python" in p.name().lower()]) >= 2, workers
        proc.send_signal(sig)
        rc = proc.wait(timeout=30)
        assert rc == code, proc.stderr.read()
        deadline = time.monotonic() + 10
        while _alive(workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(workers), f"workers still alive after {sig!r}: {_alive(workers)}"
        if sig != signal.SIGKILL:
            assert "rerun with --resume" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        for p in _alive(_children(proc.pid)):
            p.kill()
        proc.stdout.close()
        proc.stderr.close()
    kept = sw.read_results(out)
    n_total = sw.load_spec(spec_file).n_cases()
    assert 4 <= len(kept) < n_total
    scratch = tmp_path / f"tvharness-{os.getuid()}"  # tvharness.scratch.base()
    left = [p for p in scratch.iterdir()] if scratch.exists() else []
    if sig == signal.SIGKILL:
        assert left, "a SIGKILLed sweep cannot clean up: its folder is there until the next run"
    else:
        assert not left, left
    # the next run (here: the resume, --limit 0 to keep it short) removes the dead run's folder
    done = subprocess.run(cmd + ["--resume", "--limit", "0"], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not list(scratch.iterdir())


def test_killed_sweep_keeps_its_rows_and_resumes(tmp_path, fmu):
    """SIGKILL the `sweep` command mid-run, then `--resume`: the result equals an uninterrupted run."""
    spec_file = write_spec(tmp_path, SLOW)
    out = tmp_path / "k.csv"
    proc, cmd, env, _ = _start_slow_sweep(tmp_path, fmu, out, workers="1")
    try:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.stdout.close()
        proc.stderr.close()
    kept = sw.read_results(out)
    n_total = sw.load_spec(spec_file).n_cases()
    assert 4 <= len(kept) < n_total
    done = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{n_total - len(kept)} cases run (0 failed), {len(kept)} already done" in done.stdout
    ref = tmp_path / "ref.csv"
    sw.run_sweep(sw.load_spec(spec_file), fmu, ref, workers=2, progress=False)
    assert same_rows(sw.read_results(out), sw.read_results(ref))


def test_a_dying_worker_gives_error_rows_and_is_replaced(tmp_path, fmu):
    spec = sw.load_spec(write_spec(tmp_path, SLOW.replace("samples = 40", "samples = 10")))
    out = tmp_path / "d.csv"
    killed = []

    def kill_one(info):
        def when_rows_come():  # a worker is busy once rows are coming: kill it mid-chunk
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not (out.exists() and out.read_text().count("\n") >= 4):
                time.sleep(0.005)
            os.kill(info["pids"][0], signal.SIGKILL)
            killed.append(info["pids"][0])
        import threading
        threading.Thread(target=when_rows_come, daemon=True).start()

    res = sw.run_sweep(spec, fmu, out, workers=2, chunk_size=2, progress=False, on_start=kill_one)
    n = spec.n_cases()
    assert killed and res.n_run == n and 1 <= res.n_failed <= 4, (killed, res)
    rows = sw.read_results(out)
    bad = [r for r in rows if r["status"] != "ok"]
    assert len(rows) == n and len(bad) == res.n_failed
    assert all(r["status"].startswith("error: WorkerDied: the worker process ended (exit code -9)") for r in bad)
    again = sw.run_sweep(spec, fmu, out, workers=2, resume=True, progress=False)
    assert again.n_run == len(bad) and again.n_failed == 0
    rows = sw.read_results(out)
    assert len(rows) == n and all(r["status"] == "ok" for r in rows)
    assert out.read_text().count("\n") == n + 1  # one line per case: the failed rows were replaced


def test_experiment_rmse(tmp_path, fmu):
    """An experiment made of the model's own output has RMSE 0; a known offset shows up exactly."""
    from fmpy import simulate_fmu

    res = simulate_fmu(str(fmu), stop_time=2.0, output_interval=0.05, fmi_type="CoSimulation",
                       start_values={"omega_L": 4.0, "omega_R": 2.0}, output=["X", "Y", "psi"])
    t = res["time"]
    assert t.size == 41

    def write(name, dx):
        lines = ["time,omega_L,omega_R,X,Y,psi"]
        lines += [f"{float(a)!r},4.0,2.0,{float(x) + dx!r},{float(y)!r},{float(p)!r}"
                  for a, x, y, p in zip(t, res["X"], res["Y"], res["psi"])]
        (tmp_path / f"{name}.csv").write_text("\n".join(lines) + "\n")

    write("same", 0.0)
    write("shifted", 0.01)
    spec = sw.load_spec(write_spec(tmp_path, '[experiments]\nfiles = ["same.csv", "shifted.csv"]\n'))
    sw.run_sweep(spec, fmu, tmp_path / "e.csv", workers=0, progress=False)
    rows = {r["experiment"]: r for r in sw.read_results(tmp_path / "e.csv")}
    assert rows["same"]["status"] == "ok"
    assert rows["same"]["rmse_pos"] < 1e-9
    assert rows["same"]["rmse_psi"] < 1e-9
    assert rows["shifted"]["rmse_X"] == pytest.approx(0.01, rel=1e-6)
    assert rows["shifted"]["rmse_Y"] < 1e-9
    assert rows["shifted"]["X"] == rows["same"]["X"] == pytest.approx(float(res["X"][-1]), abs=1e-9)


def test_an_unknown_or_mistyped_parameter_is_refused_before_any_case_runs(tmp_path, fmu, cli):
    """Was: every case ran and failed ('no_such_thing' in each row). Now the definition is
    checked against the FMU's own variables first: a message, exit 2, no output written."""
    for text, words in (("[parameters]\nno_such_thing = [1.0, 2.0]\n", "no parameter 'no_such_thing'"),
                        ("[parameters]\nm = true\n", "m must be a number"),
                        ("[parameters]\ntraction_law = [0, 0.7]\n", "traction_law must be an integer"),
                        ("[parameters]\nr = 5e-5\n", "outside its declared range"),
                        ("[parameters]\nsolver = { dist = \"uniform\", low = 0, high = 1 }\n", "Real parameter"),
                        ("[parameters]\nm = { dist = \"normal\", mean = 0.01, std = 0.1 }\n", "declared range"),
                        ("[inputs]\nomega_L = [25.0]\n", "omega_L = 25.0 is outside"),
                        ):
        spec = sw.load_spec(write_spec(tmp_path, text))
        with pytest.raises(sw.SweepError) as e:
            sw.run_sweep(spec, fmu, tmp_path / "f.csv", workers=0, progress=False)
        assert words in str(e.value)
        assert not (tmp_path / "f.csv").exists()
        r = cli(write_spec(tmp_path, text), "--fmu", fmu, "--out", tmp_path / "f.csv", "--workers", "0")
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_error_rows_carry_the_fmus_message_and_a_retry_replaces_them(tmp_path, fmu, cli):
    """c = 0 with phi = 0 is within each declared range, but F_max (eq (5)) = 0: the FMU refuses
    at initialisation. The row holds what the FMU logged; the exit code is 1 with the count."""
    spec_file = write_spec(tmp_path, "[sweep]\nduration = 1.0\n[parameters]\nc = 0.0\nphi = [0.0, 0.2]\n")
    out = tmp_path / "e.csv"
    r = cli(spec_file, "--fmu", fmu, "--out", out, "--workers", "0", "--no-progress")
    assert r.returncode == 1, r.stderr
    assert "1 of 2 cases failed" in r.stderr
    bad = [x for x in sw.read_results(out) if x["status"] != "ok"]
    assert len(bad) == 1 and bad[0]["phi"] == 0.0
    assert bad[0]["status"].startswith("error: FmuError: fmi2ExitInitializationMode returned fmi2Error")
    assert "F_max" in bad[0]["status"]  # the FMU's own words
    for _ in range(2):  # resumes retry the failed case; it fails again and replaces its row
        r = cli(spec_file, "--fmu", fmu, "--out", out, "--workers", "0", "--no-progress", "--resume")
        assert r.returncode == 1 and "1 cases run (1 failed), 1 already done" in r.stdout, r.stdout + r.stderr
        assert out.read_text().count("\n") == 3


def test_timed_out_cases_are_retried_and_replaced_on_resume(tmp_path, fmu, cli):
    spec_file = write_spec(tmp_path)
    out = tmp_path / "t.csv"
    for _ in range(2):
        r = cli(spec_file, "--fmu", fmu, "--out", out, "--workers", "0", "--case-timeout", "1e-9", "--no-progress",
                *(["--resume"] if out.exists() else []))
        assert r.returncode == 1 and "18 of 18 cases failed" in r.stderr, r.stderr
    r = cli(spec_file, "--fmu", fmu, "--out", out, "--workers", "2", "--no-progress", "--resume")
    assert r.returncode == 0, r.stderr
    rows = sw.read_results(out)
    assert len(rows) == 18 and all(x["status"] == "ok" for x in rows)
    assert out.read_text().count("\n") == 19


def test_cli_entry_point(tmp_path, fmu):
    import argparse

    ap = argparse.ArgumentParser()
    sweep_command.add_parser(ap.add_subparsers(dest="cmd"))
    spec_file = write_spec(tmp_path)
    ns = ap.parse_args(["sweep", str(spec_file), "--fmu", str(fmu), "--out", str(tmp_path / "c.parquet"),
                        "--workers", "2", "--no-progress"])
    assert ns.func(ns) == 0
    assert len(sw.read_results(tmp_path / "c.parquet")) == 18
    assert ns.func(ns) == 2  # exists, no --resume


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_every_bad_input_is_a_message_with_exit_2(tmp_path, fmu, cli):
    spec = write_spec(tmp_path)
    (tmp_path / "notzip.fmu").write_text("this is not a zip file")
    (tmp_path / "bad.toml").write_text("[sweep\n")
    (tmp_path / "dup.toml").write_text("[sweep]\nseed = 1\nseed = 2\n")
    (tmp_path / "bad.json").write_text("{")
    (tmp_path / "exp.toml").write_text('[experiments]\nfiles = ["nowhere.json"]\n')
    out = tmp_path / "o.csv"
    cases = [
        ((spec, "--fmu", tmp_path / "notzip.fmu"), "not a readable FMU"),
        ((spec, "--fmu", tmp_path / "none.fmu"), "not found"),
        ((tmp_path / "none.toml", "--fmu", fmu), "not found"),
        ((tmp_path / "bad.toml", "--fmu", fmu), "invalid TOML"),
        ((tmp_path / "dup.toml", "--fmu", fmu), "invalid TOML"),
        ((tmp_path / "bad.json", "--fmu", fmu), "invalid JSON"),
        ((tmp_path / "exp.toml", "--fmu", fmu), "nowhere.json: experiment file not found"),
        ((spec, "--fmu", fmu, "--workers", "-1"), "--workers"),
        ((spec, "--fmu", fmu, "--chunk-size", "0"), "--chunk-size"),
        ((spec, "--fmu", fmu, "--chunk-size", "-3"), "--chunk-size"),
        ((spec, "--fmu", fmu, "--samples", "many"), "--samples"),
        ((spec, "--fmu", fmu, "--case-timeout", "inf"), "--case-timeout"),
        ((spec, "--fmu", fmu, "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--scheduler-timeout", "1"),
         "cannot reach the Dask scheduler"),
        ((spec, "--fmu", fmu, "--scheduler", "nonsense://x"), "cannot reach the Dask scheduler"),
    ]
    for args, words in cases:
        t0 = time.monotonic()
        r = cli(*args, "--out", out, "--no-progress")
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert words in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert time.monotonic() - t0 < 60
        assert not out.exists()
    out.write_text("not mine")
    r = cli(spec, "--fmu", fmu, "--out", out, "--no-progress")
    assert r.returncode == 2 and "exists" in r.stderr and out.read_text() == "not mine"


def test_harness_experiment_format(tmp_path, fmu):
    """A `tvharness-experiment/1` run (metadata + CSV): inputs changing between pose samples,
    the experiment's own parameters as the base of each case; the pose made by the harness's
    own runner is matched exactly, and a swept parameter that changes the run shows up in the RMSE."""
    import json

    import numpy as np

    t_in = np.array([0.0, 0.5, 1.25, 2.0])
    wl, wr = np.array([4.0, 4.0, 1.0, 1.0]), np.array([4.0, 2.0, 3.0, 3.0])
    t_pose = np.round(np.arange(0.0, 2.0001, 0.1), 10)
    with FmuRunner(str(fmu)) as r:
        ref = r.simulate(t_in, wl, wr, params={"m": 1.8}, outputs=["X", "Y", "psi"], t_out=t_pose)
    (tmp_path / "inputs.csv").write_text(
        "t,wl,wr\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(t_in, wl, wr)))
    (tmp_path / "pose.csv").write_text(
        "t,x,y,yaw\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r},{float(d)!r}\n"
                                for a, b, c, d in zip(ref["time"], ref["X"], ref["Y"], ref["psi"])))
    meta = {
        "format": "tvharness-experiment/1", "name": "zigzag", "manoeuvre": "zigzag",
        "vehicle": {"parameters": {"m": 1.8}},
        "provenance": {"kind": "synthetic", "recorded_by": "test_sweep_fmu", "licence": "CC0-1.0"},
        "files": {"in": {"path": "inputs.csv", "units": {"t": "s", "wl": "rad/s", "wr": "rad/s"}},
                  "pose": {"path": "pose.csv", "units": {"t": "s", "x": "m", "y": "m", "yaw": "rad"}}},
        "inputs": {"file": "in", "time": "t", "left": "wl", "right": "wr"},
        "pose": {"file": "pose", "time": "t", "X": "x", "Y": "y", "psi": "yaw"},
        "acceptance": {"gate": False},
    }
    (tmp_path / "zigzag.json").write_text(json.dumps(meta))
    spec = sw.load_spec(write_spec(tmp_path, '[parameters]\nmu_y = [0.55, 0.45]\n'
                                             '[experiments]\nfiles = ["zigzag.json"]\n'))
    [e] = spec.experiments
    assert set(np.round(t_in, 12)) <= set(np.round(e.plan.t, 12)) and len(e.plan.out) == t_pose.size
    sw.run_sweep(spec, fmu, tmp_path / "z.csv", workers=0, progress=False)
    rows = {r["mu_y"]: r for r in sw.read_results(tmp_path / "z.csv")}
    assert all(r["m"] == 1.8 and r["status"] == "ok" for r in rows.values())
    assert rows[0.55]["rmse_pos"] < 1e-12 and rows[0.55]["rmse_psi"] < 1e-12
    assert rows[0.55]["X"] == float(ref["X"][-1])
    assert rows[0.45]["rmse_pos"] > 1e-6


def test_case_timeout_stops_a_case_and_the_instance_carries_on(tmp_path, fmu):
    case = sw.Case((("mu_y", 0.5),), 4.0, 2.0, duration=2.0)
    with sw.CaseRunner(fmu, stepping="comm_step") as fresh:
        want = fresh.run(case)
    with sw.CaseRunner(fmu, case_timeout=1e-9) as r:
        with pytest.raises(sw.CaseTimeout, match="at t = 0.01 s of 2 s"):
            r.run(case)
        r.case_timeout = None
        r.stepping = "comm_step"
        assert r.run(case) == want  # reset after an aborted case: nothing carried over
    spec = sw.load_spec(write_spec(tmp_path, "[sweep]\nduration = 2.0\ncase_timeout = 1e-9\n"
                                             "[parameters]\nmu_y = [0.5, 0.6]\n"))
    res = sw.run_sweep(spec, fmu, tmp_path / "t.csv", workers=0, progress=False)
    assert res.n_failed == 2
    assert all(r["status"].startswith("error: CaseTimeout") for r in sw.read_results(tmp_path / "t.csv"))


def test_limit_1_on_a_three_million_sample_definition(tmp_path, fmu, cli):
    """Issue 8: 94 s and 2 GB before the first case. Now the draws are made (3e6 floats) and
    the first case runs; no list of cases is built."""
    spec_file = write_spec(tmp_path, '[sweep]\nduration = 1.0\nsamples = 3000000\n'
                                     '[parameters]\nm = { dist = "uniform", low = 1.5, high = 2.0 }\n')
    r = cli(spec_file, "--fmu", fmu, "--out", tmp_path / "l.csv", "--limit", "1", "--workers", "0", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "1 cases run (0 failed), 0 already done, 3000000 in the sweep" in r.stdout
    [row] = sw.read_results(tmp_path / "l.csv")
    assert row["status"] == "ok" and 1.5 <= row["m"] <= 2.0
