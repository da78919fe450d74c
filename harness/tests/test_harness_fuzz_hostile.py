"""Issue 20, case by case: the hostile campaign's failures against the newer commands, each a
test named after it. Every bad input is a message and exit 2 with nothing written or lost
and no traceback; what is valid is accepted. The Dask cases are in
test_harness_fuzz_cluster.py, the sweep's resume cases in test_sweep_fuzz.py, the start
values' integrity in test_harness_fuzz_integrity.py; random damage of the same inputs in
test_harness_fuzz_inputs.py and test_harness_fuzz_params.py."""
from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tvh_helpers import REPO, built_fmu, pose_experiment, previous_report, write_csv  # noqa: F401 (fixture)
from tvharness import cli, scratch
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK

HARNESS = REPO / "harness"
ENV = dict(os.environ, PYTHONPATH=str(HARNESS) + os.pathsep + os.environ.get("PYTHONPATH", ""))
DATA = REPO / "data" / "borealtc"
BIG = "7" * 2_000_000


@pytest.fixture
def fmu():
    return str(built_fmu())


def run(capsys, *args):
    """``tvharness ARGS`` in this process: (exit code, stdout, stderr); never a traceback."""
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err, err
    return code, out, err


def refused(capsys, *args, words=()):
    code, out, err = run(capsys, *args)
    assert code == EXIT_BAD_INPUT, (code, out, err)
    for w in words:
        assert w in err, (w, err)
    return err


def params_file(path: Path, extra: str = "", top: str = "", values: str = "mu_y = 0.5") -> Path:
    path.write_text(f'format = "tvharness-params/1"\n{top}\n[parameters]\n{values}\n{extra}\n')
    return path


def borealtc_logs(folder: Path, n_imu: int = 3000, t0_imu: float = 0.0, scale: float = 1.0) -> tuple[Path, Path]:
    """A BorealTC-like run (imu_00.csv at 100 Hz, pro_00.csv at 6.5 Hz, 30 s, turns) in ``folder``;
    ``scale`` multiplies the IMU's time column (1000: milliseconds written as seconds)."""
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(n_imu) * 0.01
    wz = 0.4 * np.sin(0.5 * t) + 0.2 * np.sin(1.3 * t)
    write_csv(folder / "imu_00.csv", ["time", "wx", "wy", "wz", "ax", "ay", "az"],
              [(f"{(t0_imu + a) * scale:.6f}", 0, 0, f"{w:.5f}", 0.01, 0.0, 9.81) for a, w in zip(t, wz)])
    tp = np.arange(0, 30.0, 1 / 6.5)
    dv = (0.4 * np.sin(0.5 * tp) + 0.2 * np.sin(1.3 * tp)) * 0.555
    write_csv(folder / "pro_00.csv", ["time", "curL", "curR", "velL", "velR"],
              [(f"{a:.6f}", 1.0, 1.0, f"{0.3 - d / 2:.6f}", f"{0.3 + d / 2:.6f}") for a, d in zip(tp, dv)])
    return folder / "imu_00.csv", folder / "pro_00.csv"


def cell(csv_path: Path, line: int, column: int, value: str) -> None:
    """Set one cell (1-based line and column) of a CSV file."""
    lines = csv_path.read_text().splitlines()
    cells = lines[line - 1].split(",")
    cells[column - 1] = value
    lines[line - 1] = ",".join(cells)
    csv_path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- data loss
def test_export_fmu_onto_an_unrelated_fmu_is_refused_without_force(tmp_path, capsys, fmu):
    p = params_file(tmp_path / "p.toml")
    other = tmp_path / "other.fmu"
    other.write_bytes(b"someone's FMU")
    refused(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", other,
            words=["exists and is not a calibrated FMU", "--force"])
    assert other.read_bytes() == b"someone's FMU"
    # an earlier calibrated FMU is replaced; --force replaces anything
    code, _, err = run(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", tmp_path / "cal.fmu")
    assert code == EXIT_OK, err
    code, _, err = run(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", tmp_path / "cal.fmu")
    assert code == EXIT_OK, err
    code, _, err = run(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", other, "--force")
    assert code == EXIT_OK and zipfile.is_zipfile(other), err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["cal.fmu", "other.fmu", "p.toml"]


def _kill_when(proc, ready, sig, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"ended before it could be killed: {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("never got where it should be killed")
        time.sleep(0.02)
    proc.send_signal(sig)
    proc.wait(timeout=60)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_export_fmu_leaves_no_temporary_file(tmp_path, fmu, sig):
    """A kill -9 during the export's check leaves its temporary .fmu only until the next
    export into the folder; SIGTERM leaves nothing (exit 143)."""
    p = params_file(tmp_path / "p.toml", values="h_max = 1e-6")  # a check that takes seconds
    out = tmp_path / "out" / "cal.fmu"
    env = dict(ENV, TMPDIR=str(tmp_path))
    cmd = [sys.executable, "-m", "tvharness", "export-fmu", "--params", str(p), "--fmu", fmu, "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _kill_when(proc, lambda: out.parent.is_dir() and any(".tmp-" in q.name for q in out.parent.iterdir()), sig)
    left = [q.name for q in out.parent.iterdir()]
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and left == [], (proc.returncode, left)
    else:
        assert len(left) == 1 and left[0].startswith(".cal.fmu.tmp-"), left
        p2 = params_file(tmp_path / "p2.toml")
        r = subprocess.run(cmd[:5] + [str(p2)] + cmd[6:], env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert [q.name for q in out.parent.iterdir()] == ["cal.fmu"]


def test_killed_validate_leaves_no_extracted_fmu_after_the_next_run(tmp_path, fmu):
    """The FMU is extracted into the process's scratch space: a kill -9 leaves it only until
    the next tvharness process that needs scratch space; SIGTERM removes it on the way out."""
    params = params_file(tmp_path / "p.toml", values="h_max = 1e-6")
    base = tmp_path / f"tvharness-{os.getuid()}"
    env = dict(ENV, TMPDIR=str(tmp_path))
    for sig in (signal.SIGTERM, signal.SIGKILL):
        cmd = [sys.executable, "-m", "tvharness", "validate", str(REPO / "experiments" / "paper_forward.json"),
               "--fmu", fmu, "--params", str(params), "--out", str(tmp_path / "v"), "--no-progress"]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _kill_when(proc, lambda: any(base.glob("owner-*/fmu-*/binaries")), sig)
        left = list(base.glob("owner-*"))
        if sig == signal.SIGTERM:
            assert proc.returncode == 143 and left == [], left
        else:
            assert left, "a kill -9 cannot clean up: its folder is there until the next run"
    r = subprocess.run(cmd[:4] + ["--help"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    scratch_env = subprocess.run([sys.executable, "-c", "from tvharness import scratch; scratch.folder('x')"],
                                 env=env, capture_output=True, text=True, timeout=60)
    assert scratch_env.returncode == 0, scratch_env.stderr
    assert list(base.glob("owner-*")) == []


def test_refused_calibrate_leaves_no_scratch_folder(tmp_path, capsys, monkeypatch):
    """A calibration refused after its evaluator was made (an FMU without a binary for this
    platform) removes the evaluator's scratch folder."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    nobin = tmp_path / "nobin.fmu"
    _without_binaries(Path(built_fmu()), nobin)
    spec = tmp_path / "cal.toml"
    spec.write_text(f'experiments = ["{DATA / "ice_11.json"}"]\n')
    refused(capsys, "calibrate", spec, "--fmu", nobin, "--out", tmp_path / "out", "--workers", "0", "--no-progress",
            words=["no binary for this platform"])
    owner = scratch.owner().path
    assert [q.name for q in owner.iterdir()] == [".lock"], list(owner.iterdir())
    assert not (tmp_path / "out").exists()


def _without_binaries(src: Path, dst: Path) -> None:
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w") as b:
        for i in a.infolist():
            if not i.filename.startswith("binaries/"):
                b.writestr(i, a.read(i))


# --------------------------------------------------------------------------- invalid output
def _strict_load(path: Path):
    def bad(token):
        raise AssertionError(f"{path}: the token {token} is not JSON")
    return json.loads(path.read_text(), parse_constant=bad)


def test_summary_json_is_strict_json_on_ice_06_with_params_and_baselines(tmp_path, capsys, fmu):
    """The plain valid `validate --params --baselines` of data/borealtc/ice_06.json wrote NaN
    tokens (metrics without data): now null, and the file says what null means."""
    p = params_file(tmp_path / "p.toml")
    code, _, err = run(capsys, "validate", DATA / "ice_06.json", "--fmu", fmu, "--params", p, "--baselines",
                       "--out", tmp_path / "v", "--no-progress")
    assert code == EXIT_OK, err
    s = _strict_load(tmp_path / "v" / "summary.json")
    assert "null" in s and "NaN" in s["null"]
    scores = s["experiments"][0]["baselines"]["scores"]
    assert scores["B_eff"]["rmse_current"] is None  # a kinematic model predicts no current: NaN, now null
    assert isinstance(scores["B_eff"]["rmse_yaw_rate"], float)


def test_every_json_the_harness_writes_goes_through_the_strict_writer():
    """No json.dump/json.dumps in the harness but tvharness.textio's, strict ones
    (allow_nan=False), and those that make ids or TOML strings, not files."""
    pkg = HARNESS / "tvharness"
    allowed = {"textio.py", "sweep/spec.py", "calibrate/params.py"}
    found = []
    for p in sorted(pkg.rglob("*.py")):
        rel = p.relative_to(pkg).as_posix()
        for node in ast.walk(ast.parse(p.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in ("dump", "dumps")
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "json"):
                strict = any(k.arg == "allow_nan" and isinstance(k.value, ast.Constant) and k.value.value is False
                             for k in node.keywords)
                if rel not in allowed and not strict:
                    found.append(f"{rel}:{node.lineno}")
    assert found == [], "write JSON through tvharness.textio.dumps/write_json: " + ", ".join(found)


def test_linearization_json_is_strict_json(tmp_path, capsys, fmu):
    code, _, err = run(capsys, "linearize", "--fmu", fmu, "--at", "u=0.1,omega_L=4,omega_R=4", "--out", tmp_path / "l")
    assert code == EXIT_OK, err
    assert _strict_load(tmp_path / "l" / "linearization.json")["format"] == "tvharness-linearization/1"


# --------------------------------------------------------------------------- tracebacks on user input
@pytest.mark.parametrize("top, extra, words", [
    ("", '[current_model]\na0 = "x"\na1 = 1', "[current_model] a0 = 'x': must be a finite number"),
    ("fitted = 5", "", "fitted = 5: must be a table"),
    ("", "[fitted]\nmu_y = 3", "[fitted] mu_y = 3: must be a table"),
    ("", '[fitted.mu_y]\nvalue = 0.5\nci95 = ["a", "b"]', "[fitted] mu_y.ci95[0] = 'a': must be a number"),
    ('provenance = "x"', "", "provenance = 'x': must be a table"),
    ("", "[baselines]\nicr = 5", "[baselines] icr = 5: must be a table of y_L, y_R, x_ICR"),
    ("", '[baselines]\nB_eff = "wide"', "[baselines] B_eff = 'wide': must be a number"),
    ("", "[provenance]\ntraining = [1]", "[provenance] training[0] = 1: must be a table"),
    ("", "[current_model]\na1 = 1.0", "[current_model]: missing a0"),
])
def test_params_file_with_a_wrongly_typed_table_is_refused(tmp_path, capsys, fmu, top, extra, words):
    p = params_file(tmp_path / "p.toml", extra, top)
    out = previous_report(tmp_path / "v", "previous")
    refused(capsys, "validate", DATA / "ice_06.json", "--fmu", fmu, "--params", p, "--baselines", "--out", out,
            "--no-progress", words=[words])
    assert (out / "report.html").read_text() == "previous"
    refused(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", tmp_path / "c.fmu", words=[words])
    refused(capsys, "linearize", "--fmu", fmu, "--params", p, "--at", "u=0.1", "--out", tmp_path / "l", words=[words])
    assert sorted(q.name for q in tmp_path.iterdir()) == ["p.toml", "v"]


def test_fmu_without_its_linux64_binary_is_exit_2(tmp_path, capsys, fmu):
    nobin = tmp_path / "nobin.fmu"
    _without_binaries(Path(fmu), nobin)
    why = "no binary for this platform"
    spec = tmp_path / "cal.toml"
    spec.write_text(f'experiments = ["{DATA / "ice_11.json"}"]\n')
    refused(capsys, "calibrate", spec, "--fmu", nobin, "--out", tmp_path / "c", "--workers", "0", "--no-progress",
            words=[why])
    refused(capsys, "export-fmu", "--params", params_file(tmp_path / "p.toml"), "--fmu", nobin, "--out",
            tmp_path / "e.fmu", words=[why])
    refused(capsys, "validate", DATA / "ice_06.json", "--fmu", nobin, "--out", tmp_path / "v", "--no-progress",
            words=[why])
    refused(capsys, "linearize", "--fmu", nobin, "--at", "u=0.1", "--out", tmp_path / "l", words=[why])
    refused(capsys, "track", REPO / "paths" / "circle.toml", "--fmu", nobin, "--out", tmp_path / "t", words=[why])
    refused(capsys, "sweep", REPO / "sweeps" / "grid.toml", "--fmu", nobin, "--out", tmp_path / "s.csv",
            "--workers", "0", "--no-progress", words=[why])
    assert sorted(q.name for q in tmp_path.iterdir()) == ["cal.toml", "nobin.fmu", "p.toml"]


def _calibrated_with(tmp_path, capsys, fmu, line: str, name: str = "edited.fmu") -> Path:
    """A calibrated FMU (mu_y = 0.5) whose resources/start_values.toml has ``line`` instead of
    its mu_y line."""
    p = params_file(tmp_path / "p.toml")
    cal = tmp_path / "cal.fmu"
    code, _, err = run(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", cal)
    assert code == EXIT_OK, err
    out = tmp_path / name
    with zipfile.ZipFile(cal) as a, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as b:
        for i in a.infolist():
            data = a.read(i)
            if i.filename == "resources/start_values.toml":
                data = "\n".join(line if ln.startswith("mu_y =") else ln
                                 for ln in data.decode().splitlines()).encode() + b"\n"
            b.writestr(i, data)
    return out


def test_calibrated_fmu_whose_start_values_are_refused_is_exit_2(tmp_path, capsys, fmu):
    bad = _calibrated_with(tmp_path, capsys, fmu, "mu_y = 99.0")
    why = "start_values.toml"
    refused(capsys, "validate", DATA / "ice_06.json", "--fmu", bad, "--out", tmp_path / "v", "--no-progress",
            words=["fmi2Instantiate", why])
    refused(capsys, "linearize", "--fmu", bad, "--at", "u=0.1", "--out", tmp_path / "l", words=[why])
    refused(capsys, "sweep", REPO / "sweeps" / "grid.toml", "--fmu", bad, "--out", tmp_path / "s.csv",
            "--workers", "0", "--no-progress", words=[why])
    refused(capsys, "manoeuvres", "--fmu", bad, "--out", tmp_path / "m", words=[why])
    assert not any((tmp_path / n).exists() for n in ("v", "l", "s.csv", "m"))


DEEP = 100_000


@pytest.mark.parametrize("kind", ["toml", "json"])
def test_deeply_nested_toml_and_json_are_refused(tmp_path, capsys, fmu, kind):
    nest = "[" * DEEP + "]" * DEEP
    moderately = "[" * 40 + "]" * 40  # parses, but deeper than any definition
    for deep in (nest, moderately):
        if kind == "toml":
            exp, params, defn = (f'format = "tvharness-experiment/1"\nx = {deep}\n',
                                 f'format = "tvharness-params/1"\nx = {deep}\n[parameters]\nmu_y = 0.5\n',
                                 f"x = {deep}\n")
        else:
            exp, params, defn = (f'{{"format": "tvharness-experiment/1", "x": {deep}}}', None, f'{{"x": {deep}}}')
        (tmp_path / f"e.{kind}").write_text(exp)
        (tmp_path / f"d.{kind}").write_text(defn)
        refused(capsys, "validate", tmp_path / f"e.{kind}", "--fmu", fmu, "--out", tmp_path / "v", "--no-progress",
                words=["nested"])
        refused(capsys, "sweep", tmp_path / f"d.{kind}", "--fmu", fmu, "--out", tmp_path / "s.csv", "--workers", "0",
                "--no-progress", words=["nested"])
        refused(capsys, "calibrate", tmp_path / f"d.{kind}", "--fmu", fmu, "--out", tmp_path / "c", "--workers", "0",
                words=["nested"])
        refused(capsys, "track", tmp_path / f"d.{kind}", "--fmu", fmu, "--out", tmp_path / "t", words=["nested"])
        if params:
            (tmp_path / "p.toml").write_text(params)
            refused(capsys, "export-fmu", "--params", tmp_path / "p.toml", "--fmu", fmu, "--out", tmp_path / "x.fmu",
                    words=["nested"])
    assert not any((tmp_path / n).exists() for n in ("v", "s.csv", "c", "t", "x.fmu"))


def test_a_2mb_csv_cell_is_refused_naming_its_line(tmp_path, capsys, fmu, pose_experiment):
    meta = pose_experiment()
    cell(meta.parent / "run.csv", 4, 4, BIG)
    refused(capsys, "validate", meta, "--fmu", fmu, "--out", tmp_path / "v", "--no-progress",
            words=["run.csv:4:", "more than 4096 characters"])
    imu, pro = borealtc_logs(tmp_path / "ICE")
    cell(imu, 7, 4, BIG)
    refused(capsys, "import", "borealtc", imu, pro, "--out", tmp_path / "i.json", words=["imu_00.csv:7:"])
    plain = tmp_path / "plain.csv"
    plain.write_text(f"time,omega_L,omega_R,X,Y\n0,1,1,0,0\n0.1,1,1,{BIG},0\n")
    (tmp_path / "s.toml").write_text('[sweep]\nduration = 0.1\n[experiments]\nfiles = ["plain.csv"]\n')
    refused(capsys, "sweep", tmp_path / "s.toml", "--fmu", fmu, "--out", tmp_path / "s.csv", "--workers", "0",
            "--no-progress", words=["plain.csv:3:"])
    (tmp_path / "wp.csv").write_text(f"x,y\n0,0\n1,{BIG}\n")
    refused(capsys, "track", tmp_path / "wp.csv", "--fmu", fmu, "--out", tmp_path / "t", words=["wp.csv:3:"])
    assert not any((tmp_path / n).exists() for n in ("v", "i.json", "s.csv", "t"))


def test_out_below_a_file_is_refused(tmp_path, capsys, fmu, pose_experiment):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    below = afile / "sub"
    meta = pose_experiment()
    imu, pro = borealtc_logs(tmp_path / "ICE")
    spec = tmp_path / "cal.toml"
    spec.write_text(f'experiments = ["{DATA / "ice_11.json"}"]\n')
    why = "is a file, not a folder"
    for args in (["validate", meta, "--fmu", fmu, "--out", below, "--no-progress"],
                 ["calibrate", spec, "--fmu", fmu, "--out", below, "--workers", "0", "--no-progress"],
                 ["export-fmu", "--params", params_file(tmp_path / "p.toml"), "--fmu", fmu, "--out", below / "c.fmu"],
                 ["sweep", REPO / "sweeps" / "grid.toml", "--fmu", fmu, "--out", below / "s.csv", "--workers", "0",
                  "--no-progress"],
                 ["import", "borealtc", imu, pro, "--out", below / "i.json"],
                 ["linearize", "--fmu", fmu, "--at", "u=0.1", "--out", below],
                 ["track", REPO / "paths" / "circle.toml", "--fmu", fmu, "--out", below],
                 ["manoeuvres", "--fmu", fmu, "--out", below],
                 ["generate", "--reference-model", "--out", below],
                 ["export-ssp", "--params", tmp_path / "p.toml", "--fmu", fmu, "--out", below / "x.ssp"],
                 ["crosscheck", "--fmu", fmu, "--fmu3", "none", "--out", below]):
        refused(capsys, *args, words=[why])
    assert afile.read_text() == "mine"


def test_imu_log_of_two_rows_is_refused(tmp_path, capsys, fmu):
    meta = json.loads((DATA / "ice_06.json").read_text())
    imu_rows = (DATA / meta["files"]["imu"]["path"]).read_text().splitlines()[:3]
    (tmp_path / "imu2.csv").write_text("\n".join(imu_rows) + "\n")
    meta["files"]["imu"]["path"] = "imu2.csv"
    meta["files"]["pro"]["path"] = str(DATA / meta["files"]["pro"]["path"])
    (tmp_path / "e.json").write_text(json.dumps(meta))
    refused(capsys, "validate", tmp_path / "e.json", "--fmu", fmu, "--out", tmp_path / "v", "--no-progress",
            words=["imu2.csv:3:1: the IMU log has 2 sample(s)", "at least 10"])
    meta["trajectory"], meta["reconstruction"] = "imu", {"method": "gyro"}  # no low-pass: the rest detection
    (tmp_path / "e.json").write_text(json.dumps(meta))
    refused(capsys, "validate", tmp_path / "e.json", "--fmu", fmu, "--out", tmp_path / "v", "--no-progress",
            words=["the IMU log has 2 sample(s)"])
    imu, pro = borealtc_logs(tmp_path / "ICE", n_imu=2)
    refused(capsys, "import", "borealtc", imu, pro, "--out", tmp_path / "i.json", words=["2 rows", "at least 200"])
    assert not (tmp_path / "v").exists() and not (tmp_path / "i.json").exists()


@pytest.mark.parametrize("args, words", [
    (["--at", "u=1e300,X=1e300"], "beyond any operating point"),
    (["--at", "vy=1e300"], "beyond any operating point"),
    (["--at", "yaw_rate=-1e200"], "beyond any operating point"),
    (["--steady", "omega_L=4,omega_R=3", "--settle", "1e9"], "--settle 1000000000.0: must be"),
    (["--at", "u=0.1", "--dt", "1e300"], "--dt 1e+300: the sample time"),
])
def test_linearize_absurd_point_settle_and_dt_are_refused(tmp_path, capsys, fmu, args, words):
    refused(capsys, "linearize", "--fmu", fmu, *args, "--out", tmp_path / "l", words=[words])
    assert not (tmp_path / "l").exists()


def test_track_at_a_speed_beyond_the_inputs_range_is_refused(tmp_path, capsys, fmu):
    spec = tmp_path / "fast.toml"
    spec.write_text('kind = "line"\nlength = 3\nspeed = 0.6\n[limits]\nomega_min = -30.0\nomega_max = 30.0\n')
    refused(capsys, "track", spec, "--fmu", fmu, "--out", tmp_path / "t",
            words=["beyond the FMU's declared input range", "[-20, 20]"])
    spec.write_text('kind = "line"\nlength = 3\nspeed = 5.0\n')
    refused(capsys, "track", spec, "--fmu", fmu, "--out", tmp_path / "t", words=["unreachable"])
    assert not (tmp_path / "t").exists()


# --------------------------------------------------------------------------- accepted silently
@pytest.mark.parametrize("case, words", [
    ("milliseconds", "milliseconds?"),
    ("epoch", "one clock is epoch seconds"),
    ("no_overlap", "do not overlap in time"),
])
def test_import_clocks_that_look_wrong_are_refused_unless_force(tmp_path, capsys, case, words):
    """Logs in milliseconds declared as seconds, an IMU on epoch seconds beside a relative
    wheel log, logs that do not overlap: exit 2 (nothing written) unless --force."""
    kw = {"milliseconds": dict(scale=1000.0), "epoch": dict(t0_imu=1.7e9), "no_overlap": dict(t0_imu=5000.0)}[case]
    imu, pro = borealtc_logs(tmp_path / "ICE", **kw)
    out = tmp_path / "i.json"
    refused(capsys, "import", "borealtc", imu, pro, "--out", out, words=[words, "--force"])
    assert not out.exists()
    code, _, err = run(capsys, "import", "borealtc", imu, pro, "--out", out, "--force")
    assert code == EXIT_OK and out.exists() and f"warning: --force: " in err, err


@pytest.mark.parametrize("log", ["imu", "pro"])
def test_import_a_damaged_time_cell_is_refused_even_with_force(tmp_path, capsys, log):
    """A huge jump between two rows (the fuzzer's -1e300 in the first time cell made the grids over
    the span exhaust memory): exit 2 naming the rows, with or without --force, nothing written."""
    imu, pro = borealtc_logs(tmp_path / "ICE")
    cell({"imu": imu, "pro": pro}[log], 2, 1, "-1e300")
    out = tmp_path / "i.json"
    for extra in ((), ("--force",)):
        refused(capsys, "import", "borealtc", imu, pro, "--out", out, *extra,
                words=[f"{log}_00.csv", "the time jumps by", "between rows 1 and 2", "damaged time cell"])
    assert not out.exists()


@pytest.mark.parametrize("extra, words", [
    (["--copy", "--imu-decimate", "0"], "--imu-decimate must be an integer from 1 to 10"),
    (["--copy", "--imu-decimate", "11"], "--imu-decimate must be an integer from 1 to 10"),
    (["--imu-decimate", "2"], "--imu-decimate needs --copy"),
])
def test_import_bad_imu_decimate_is_refused(tmp_path, capsys, extra, words):
    imu, pro = borealtc_logs(tmp_path / "ICE")
    out = tmp_path / "out" / "i.json"
    refused(capsys, "import", "borealtc", imu, pro, "--out", out, *extra, words=[words])
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_linearize_alias_and_target_that_disagree_are_refused(tmp_path, capsys, fmu):
    refused(capsys, "linearize", "--fmu", fmu, "--at", "u=0.1,vx=0.2", "--out", tmp_path / "l",
            words=["u = 0.1 and vx = 0.2 name the same state"])
    code, out, err = run(capsys, "linearize", "--fmu", fmu, "--at", "u=0.1,vx=0.1", "--out", tmp_path / "l")
    assert code == EXIT_OK and "vx = 0.1" in out, err


# --------------------------------------------------------------------------- refused wrongly
def test_utf8_bom_and_trailing_blank_lines_are_accepted(tmp_path, capsys, fmu, pose_experiment):
    """An Excel export (a byte-order mark) and trailing blank lines, in every CSV and metadata reader."""
    bom = "\ufeff"
    imu, pro = borealtc_logs(tmp_path / "ICE")
    for f in (imu, pro):
        f.write_text(bom + f.read_text() + "\n\n  \n", encoding="utf-8")
    code, _, err = run(capsys, "import", "borealtc", imu, pro, "--out", tmp_path / "i.json")
    assert code == EXIT_OK, err
    meta = pose_experiment()
    csv_path = meta.parent / "run.csv"
    csv_path.write_text(bom + csv_path.read_text() + "\n\n", encoding="utf-8")
    meta.write_text(bom + meta.read_text(), encoding="utf-8")
    code, _, err = run(capsys, "validate", meta, "--fmu", fmu, "--out", tmp_path / "v", "--no-progress")
    assert code in (0, 1), err
    plain = tmp_path / "plain.csv"
    plain.write_text(bom + "time,omega_L,omega_R,X,Y\n0,1,1,0,0\n0.1,1,1,0.0025,0\n\n \n", encoding="utf-8")
    (tmp_path / "s.toml").write_text(bom + '[sweep]\nduration = 0.1\n[experiments]\nfiles = ["plain.csv"]\n',
                                     encoding="utf-8")
    code, _, err = run(capsys, "sweep", tmp_path / "s.toml", "--fmu", fmu, "--out", tmp_path / "s.csv", "--workers",
                       "0", "--no-progress")
    assert code == EXIT_OK, err
    (tmp_path / "wp.csv").write_text(bom + "x,y\n0,0\n0.5,0\n1.0,0.2\n\n\n", encoding="utf-8")
    p = params_file(tmp_path / "p.toml")
    p.write_text(bom + p.read_text(), encoding="utf-8")
    code, _, err = run(capsys, "linearize", "--fmu", fmu, "--params", p, "--at", "u=0.1", "--out", tmp_path / "l")
    assert code == EXIT_OK, err


# --------------------------------------------------------------------------- no progress
def test_validate_shows_the_progress_of_a_crawling_run(tmp_path, capsys, fmu, monkeypatch):
    from tvharness.fmu import cosim

    monkeypatch.setattr(cosim, "PROGRESS_S", 0.0)  # every step (the real interval: 2 s)
    p = params_file(tmp_path / "p.toml", values="h_max = 1e-4")
    code, _, err = run(capsys, "validate", REPO / "experiments" / "paper_forward.json", "--fmu", fmu, "--params", p,
                       "--out", tmp_path / "v", "--no-progress")
    assert code in (0, 1), err
    lines = [ln for ln in err.splitlines() if ln.startswith("validate: paper_forward: simulated ")]
    assert len(lines) > 10 and lines[-1].split(" of ")[1].startswith("13 s"), lines[-3:]


def test_export_fmu_check_shows_its_progress(tmp_path, capsys, fmu, monkeypatch):
    from tvharness.fmu import cosim

    monkeypatch.setattr(cosim, "PROGRESS_S", 0.0)
    p = params_file(tmp_path / "p.toml", values="h_max = 1e-4")
    code, _, err = run(capsys, "export-fmu", "--params", p, "--fmu", fmu, "--out", tmp_path / "c.fmu")
    assert code == EXIT_OK, err
    assert "export-fmu: checking the calibrated FMU: simulated 1.5 of 3 s" in err
    assert "export-fmu: checking the plain FMU: simulated" in err


def test_sweep_has_a_default_case_timeout(tmp_path, capsys, fmu, monkeypatch):
    """A definition without case_timeout: every case still has a wall-time limit (300 s;
    here shortened), checked on the fast path too (doubling steps)."""
    from tvharness.sweep import spec as sp

    assert sp.DEFAULT_CASE_TIMEOUT == 300.0
    monkeypatch.setattr(sp, "DEFAULT_CASE_TIMEOUT", 0.05)
    (tmp_path / "s.toml").write_text("[sweep]\nduration = 20.0\n[parameters]\nh_max = 1e-6\n")
    code, _, err = run(capsys, "sweep", tmp_path / "s.toml", "--fmu", fmu, "--out", tmp_path / "s.csv", "--workers",
                       "0", "--no-progress")
    assert code == 1, err
    from tvharness import sweep as sw

    [row] = sw.read_results(tmp_path / "s.csv")
    assert row["status"].startswith("error: CaseTimeout: stopped after 0.05 s of wall time"), row["status"]


# --------------------------------------------------------------------------- NaN cells
def test_nan_and_inf_cells_are_named_by_line(tmp_path, capsys, fmu, pose_experiment):
    meta = pose_experiment()
    cell(meta.parent / "run.csv", 5, 2, "nan")
    refused(capsys, "validate", meta, "--fmu", fmu, "--out", tmp_path / "v", "--no-progress",
            words=["run.csv:5:2: NaN or infinite value 'nan'"])
    imu, pro = borealtc_logs(tmp_path / "ICE")
    cell(pro, 9, 4, "inf")
    refused(capsys, "import", "borealtc", imu, pro, "--out", tmp_path / "i.json",
            words=["pro_00.csv:9:4: NaN or infinite value 'inf'"])
    (tmp_path / "plain.csv").write_text("time,omega_L,omega_R,X,Y\n0,1,1,0,0\n0.1,1,-inf,0,0\n")
    (tmp_path / "s.toml").write_text('[sweep]\nduration = 0.1\n[experiments]\nfiles = ["plain.csv"]\n')
    refused(capsys, "sweep", tmp_path / "s.toml", "--fmu", fmu, "--out", tmp_path / "s.csv", "--workers", "0",
            "--no-progress", words=["plain.csv:3:3"])
    (tmp_path / "wp.csv").write_text("x,y\n0,0\n1,nan\n")
    refused(capsys, "track", tmp_path / "wp.csv", "--fmu", fmu, "--out", tmp_path / "t", words=["wp.csv:3:2"])


# --------------------------------------------------------------------------- the same classes in the newer commands
def test_export_ssp_onto_an_unrelated_file_is_refused_and_below_a_file_too(tmp_path, capsys, fmu):
    p = params_file(tmp_path / "p.toml")
    other = tmp_path / "other.ssp"
    other.write_text("someone's notes")
    refused(capsys, "export-ssp", "--params", p, "--fmu", fmu, "--out", other,
            words=["exists and is not an earlier output", "--force"])
    assert other.read_text() == "someone's notes"
    (tmp_path / "afile").write_text("mine")
    refused(capsys, "export-ssp", "--params", p, "--fmu", fmu, "--out", tmp_path / "afile" / "x.ssp",
            words=["is a file, not a folder"])
    for _ in range(2):  # new, then an earlier package replaced
        code, _, err = run(capsys, "export-ssp", "--params", p, "--fmu", fmu, "--out", tmp_path / "pkg.ssp")
        assert code == EXIT_OK, err
    code, _, err = run(capsys, "export-ssp", "--params", p, "--fmu", fmu, "--out", other, "--force")
    assert code == EXIT_OK and zipfile.is_zipfile(other), err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["afile", "other.ssp", "p.toml", "pkg.ssp"]


def test_crosscheck_with_an_fmu_without_its_linux64_binary_is_exit_2(tmp_path, capsys, fmu):
    nobin = tmp_path / "nobin.fmu"
    _without_binaries(Path(fmu), nobin)
    refused(capsys, "crosscheck", "--fmu", nobin, "--fmu3", "none", "--out", tmp_path / "cc",
            words=["no binary for this platform"])
    assert not (tmp_path / "cc").exists()


def test_linearize_steady_shows_the_progress_of_a_slow_settle(tmp_path, capsys, fmu, monkeypatch):
    from tvharness.fmu import cosim

    monkeypatch.setattr(cosim, "PROGRESS_S", 0.0)
    code, _, err = run(capsys, "linearize", "--fmu", fmu, "--steady", "omega_L=4,omega_R=3", "--settle", "10",
                       "--out", tmp_path / "l")
    assert code == EXIT_OK, err
    assert "linearize: settling: simulated 5.12 of 10 s" in err, err
