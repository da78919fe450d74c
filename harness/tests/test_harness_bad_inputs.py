"""One test per class of bad input (issue 8): each is a message naming what is wrong
and where, exit 2, no traceback, and the previous report untouched; what may be right
but is suspicious is a warning naming the file; an internal error says it is one (exit 3).
Through the CLI in-process (cli.main), with the built FMU."""
import html.parser
import json
import os
from pathlib import Path

import numpy as np
import pytest

from tvh_helpers import built_fmu, imu_experiment, kinematic_model, pose_experiment, previous_report  # noqa: F401
from tvharness import cli
from tvharness.errors import EXIT_BAD_INPUT, EXIT_GATE, EXIT_INTERNAL, EXIT_OK
from tvharness.validate import validate

GOOD = "previous good report"


@pytest.fixture
def fmu():
    return str(built_fmu())


def run(capsys, args):
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return code, out, err


def edit(meta_path: Path, change):
    """Apply ``change(meta_dict)`` to a JSON metadata file."""
    m = json.loads(meta_path.read_text())
    change(m)
    meta_path.write_text(json.dumps(m))
    return meta_path


def refused(capsys, tmp_path, exp_dir, fmu, *words, extra=()):
    """exit 2, every word in the message, the previous report exactly as it was."""
    report = previous_report(tmp_path / "report", GOOD)
    code, _, err = run(capsys, ["validate", exp_dir, "--fmu", fmu, "--out", report, "--no-progress", *extra])
    assert code == EXIT_BAD_INPUT, err
    for w in words:
        assert w in err, (w, err)
    assert (report / "report.html").read_text() == GOOD
    assert sorted(p.name for p in report.iterdir()) == [".tvharness-output", "report.html"]
    return err


def accepted(capsys, tmp_path, exp_dir, fmu, extra=()):
    code, out, err = run(capsys, ["validate", exp_dir, "--fmu", fmu, "--out", tmp_path / "ok", "--no-progress",
                                  *extra])
    assert code in (EXIT_OK, EXIT_GATE), err
    return out, err


# --------------------------------------------------------------------------- thresholds
@pytest.mark.parametrize("value,words", [
    (float("nan"), "is NaN, which no value can exceed"), (float("inf"), "finite non-negative"),
    (-0.01, "finite non-negative"), (True, "true/false"), ("0.1", "a string"),
])
def test_threshold_that_cannot_gate(pose_experiment, tmp_path, capsys, fmu, value, words):
    p = edit(pose_experiment(), lambda m: m["acceptance"]["thresholds"].update(rmse_Y=value))
    err = refused(capsys, tmp_path, p.parent, fmu, words, "threshold 'rmse_Y'")
    assert f"{p}:" in err  # file:line:column


def test_threshold_nan_in_toml(pose_experiment, tmp_path, capsys, fmu):
    p = pose_experiment()
    m = json.loads(p.read_text())
    units = "\n".join(f'{k} = "{v}"' for k, v in m["files"]["run"]["units"].items())
    p.unlink()
    (p.parent / "tiny.toml").write_text(f'''format = "tvharness-experiment/1"
name = "tiny"
manoeuvre = "forward"
[vehicle.parameters]
V0 = 0.0
[provenance]
kind = "synthetic"
recorded_by = "test"
licence = "CC0-1.0"
[files.run]
path = "run.csv"
[files.run.units]
{units}
[inputs]
file = "run"
time = "t"
left = "vL"
right = "vR"
[pose]
file = "run"
time = "t"
X = "X_mm"
Y = "Y_mm"
[acceptance]
gate = true
thresholds = {{ rmse_Y = nan }}
''')
    err = refused(capsys, tmp_path, p.parent, fmu, "is NaN")
    assert "tiny.toml:31:16:" in err


# --------------------------------------------------------------------------- names
@pytest.mark.parametrize("name", ["../../escaped", "/tmp/absolute", "a/b\\c", ".hidden", "..", "x' onerror='alert(1)"])
def test_names_are_sanitised_and_escaped(pose_experiment, tmp_path, capsys, fmu, name):
    p = edit(pose_experiment(), lambda m: m.update(name=name))
    out_dir = tmp_path / "ok"
    accepted(capsys, tmp_path, p.parent, fmu)
    written = sorted(q.name for q in out_dir.iterdir())
    pngs = [w for w in written if w.endswith(".png")]
    assert len(pngs) == 2 and all("/" not in w and "\\" not in w and not w.startswith(".") for w in pngs), written
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.parent.glob("*_xy.png"))
    assert not Path("/tmp/absolute_xy.png").exists()

    class Attrs(html.parser.HTMLParser):
        seen = []

        def handle_starttag(self, tag, attrs):
            self.seen += [a for a, _ in attrs]
    a = Attrs()
    a.feed((out_dir / "report.html").read_text())
    assert "onerror" not in a.seen and set(a.seen) <= {"charset", "name", "content", "href", "id", "class",
                                                         "src", "alt"}, set(a.seen)
    s = json.loads((out_dir / "summary.json").read_text())
    assert s["experiments"][0]["name"] == name  # shown as given, only the file names are sanitised


@pytest.mark.parametrize("name,words", [("", "'name' is empty"), ("a\nb", "control character")])
def test_names_that_are_refused(pose_experiment, tmp_path, capsys, fmu, name, words):
    p = edit(pose_experiment(), lambda m: m.update(name=name))
    refused(capsys, tmp_path, p.parent, fmu, words)


def test_names_that_give_the_same_files(pose_experiment, tmp_path, capsys, fmu):
    p = edit(pose_experiment(), lambda m: m.update(name="a/b"))
    (p.parent / "second.json").write_text(p.read_text().replace('"a/b"', '"a_b"'))
    refused(capsys, tmp_path, p.parent, fmu, "same report file names", "rename one")


# --------------------------------------------------------------------------- vehicle parameters
@pytest.mark.parametrize("params,words", [
    ({"m": True}, "m must be a number"),
    ({"traction_law": 0.7}, "traction_law must be an integer"),
    ({"m": -1.0}, "m = -1.0 is outside its declared range"),
    ({"mass": 2.0}, "the FMU has no parameter 'mass' (it has: r, "),
    ({"mu_xx": 0.2}, "the FMU has no parameter 'mu_xx'; did you mean 'mu_x'?"),
    ({"m": "1.7"}, "must be a number or true/false"),
    ({"m": float("nan")}, "not a finite number"),
    ({"coupling": 2}, "coupling must be true or false"),
])
def test_vehicle_parameter_refused(pose_experiment, tmp_path, capsys, fmu, params, words):
    p = edit(pose_experiment(), lambda m: m["vehicle"]["parameters"].update(params))
    err = refused(capsys, tmp_path, p.parent, fmu, words)
    assert f"{p}:" in err


def test_every_fmu_parameter_is_accepted(pose_experiment, tmp_path, capsys, fmu):
    from tvharness.variables import parameters
    starts = {n: v.start for n, v in parameters(fmu).items()}
    assert "h_max" in starts
    p = edit(pose_experiment(), lambda m: m["vehicle"]["parameters"].update(starts))
    accepted(capsys, tmp_path, p.parent, fmu)
    s = json.loads((tmp_path / "ok" / "summary.json").read_text())
    assert s["experiments"][0]["vehicle_parameters"]["h_max"] == starts["h_max"]
    assert s["experiments"][0]["vehicle_parameter_units"]["m"] == "kg"


def test_parameter_the_fmu_rejects_at_initialisation(pose_experiment, tmp_path, fmu):
    """mu_y = 0 is inside the declared range, and the FMU refuses it with a logged error.
    In a process of its own, as a user runs it: fmpy's native logger proxy is one per
    process, and the tests/ fixtures re-point it at loggers that are gone by now."""
    import subprocess
    import sys
    p = edit(pose_experiment(), lambda m: m["vehicle"]["parameters"].update(mu_y=0.0))
    report = previous_report(tmp_path / "report", GOOD)
    r = subprocess.run([sys.executable, "-m", "tvharness", "validate", str(p.parent), "--fmu", fmu, "--out",
                        str(report), "--no-progress"], capture_output=True, text=True)
    assert r.returncode == EXIT_BAD_INPUT and "Traceback" not in r.stderr, r.stderr
    for words in ("the FMU refused to run experiment 'tiny'", "parameter mu_y = 0 must be a finite number > 0",
                  "mu_y = 0.0"):
        assert words in r.stderr, (words, r.stderr)
    assert (report / "report.html").read_text() == GOOD


# --------------------------------------------------------------------------- time bases
def test_logs_that_do_not_overlap_in_time(tmp_path, capsys, fmu):
    p = imu_experiment(tmp_path / "exp")
    lines = (p.parent / "enc.csv").read_text().splitlines()
    shifted = [lines[0]] + [",".join([f"{float(r.split(',')[0]) + 100:.6f}"] + r.split(",")[1:]) for r in lines[1:]]
    (p.parent / "enc.csv").write_text("\n".join(shifted) + "\n")
    refused(capsys, tmp_path, p.parent, fmu, "imu.csv:2:1:", "does not overlap the inputs", "100 to 111.846 s")


def test_time_in_ms_declared_as_s_is_refused_unless_slow_sampling(pose_experiment, tmp_path, capsys, fmu):
    """issue 20: milliseconds declared as seconds were accepted with a warning (exit 0): now
    exit 2 naming the file, line and column, unless the file says it is sampled that slowly."""
    p = pose_experiment()
    lines = (p.parent / "run.csv").read_text().splitlines()
    (p.parent / "run.csv").write_text("\n".join(
        [lines[0]] + [",".join([f"{float(r.split(',')[0]) * 1000:g}"] + r.split(",")[1:]) for r in lines[1:]]) + "\n")
    refused(capsys, tmp_path, p.parent, fmu, "run.csv:2:1: time column 't' (unit 's') steps by 50 s",
            "declare the unit 'ms'", "files.run.slow_sampling = true")
    edit(p, lambda m: m["files"]["run"].update(slow_sampling=True))
    _, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "run.csv:2:1: warning: time column 't' (unit 's') steps by 50 s" in err
    s = json.loads((tmp_path / "ok" / "summary.json").read_text())
    assert any("steps by 50 s" in w for w in s["experiments"][0]["warnings"])
    edit(p, lambda m: m["files"]["run"].update(slow_sampling="yes"))
    refused(capsys, tmp_path, p.parent, fmu, "slow_sampling", "must be true or false")


# --------------------------------------------------------------------------- the reconstruction section
@pytest.mark.parametrize("rc,words", [
    ({"method": "kalman"}, "reconstruction.method must be 'gyro' or 'paper'"),
    ({"stationary": [1.0, 0.5]}, "t_start must be before t_end"),
    ({"stationary": "yes"}, "must be 'auto' or [t_start, t_end]"),
    ({"stationary": [50, 60]}, "holds 0 IMU sample(s)"),
    ({"stationary": [0, float("nan")]}, "must be 'auto' or [t_start, t_end]"),
    ({"lowpass_hz": -1}, "must be a positive number"),
    ({"lowpass_hz": True}, "must be a positive number"),
    ({"lowpass_hz": 80.0}, "at or above the IMU's Nyquist frequency (50 Hz"),
    ({"end_at_rest": "sometimes"}, "must be 'auto' or [t_start, t_end]"),
    ({"stationary": [0, 5], "end_at_rest": [4, 11]}, "must start after the stationary window ends"),
    ({"gyro_bias": "x"}, "gyro_bias must be 'stationary', 'none' or a number"),
    ({"gyro_bias": float("inf")}, "gyro_bias must be"),
    ({"at_rest": "no"}, "key 'at_rest' in 'reconstruction' must be true or false"),
    ({"lowpass": 5}, "unknown key 'lowpass' in 'reconstruction'"),
])
def test_reconstruction_value_refused(tmp_path, capsys, fmu, rc, words):
    p = imu_experiment(tmp_path / "exp")
    edit(p, lambda m: m["reconstruction"].update(rc))
    err = refused(capsys, tmp_path, p.parent, fmu, words)
    assert f"{p}:" in err


def test_reconstruction_without_imu(pose_experiment, tmp_path, capsys, fmu):
    p = edit(pose_experiment(), lambda m: m.update(reconstruction={"method": "gyro"}))
    refused(capsys, tmp_path, p.parent, fmu, "no 'imu' section")


def test_rest_while_commanded_to_move_is_a_warning_in_the_report(tmp_path, capsys, fmu):
    """The declared stationary window runs 2 s into the commanded motion (from 1 s)."""
    p = imu_experiment(tmp_path / "exp")
    edit(p, lambda m: m["reconstruction"].update(stationary=[0, 3.0]))
    _, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "the IMU looks at rest from 0 to 3 s (declared stationary window)" in err
    assert "commanded to move for" in err
    page = (tmp_path / "ok" / "report.html").read_text()
    assert "commanded to move" in page
    # the shipped-like case (window before the motion) says nothing
    edit(p, lambda m: m["reconstruction"].update(stationary=[0, 0.9]))
    _, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "commanded to move" not in err


# --------------------------------------------------------------------------- files
def test_symlink_loops(pose_experiment, tmp_path, capsys, fmu):
    p = pose_experiment()
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    refused(capsys, tmp_path, loop, fmu, "a symbolic link loop")
    # a data file that is a loop
    (p.parent / "run.csv").rename(tmp_path / "run.csv")
    (p.parent / "run.csv").symlink_to(p.parent / "run.csv")
    refused(capsys, tmp_path, p.parent, fmu, "symbolic link loop")
    # a metadata file that is a loop: named as skipped
    (p.parent / "run.csv").unlink()
    (tmp_path / "run.csv").rename(p.parent / "run.csv")
    (p.parent / "other.json").symlink_to(p.parent / "other.json")
    _, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "other.json: warning: skipped: a symbolic link loop" in err


def test_metadata_and_csv_that_are_not_utf8(pose_experiment, tmp_path, capsys, fmu):
    p = edit(pose_experiment(), lambda m: m.update(description="caf\u00e9"))
    p.write_bytes(p.read_text().replace("\\u00e9", "\u00e9").encode("latin-1"))
    refused(capsys, tmp_path, p.parent, fmu, "tiny.json:1:", "not UTF-8 text: byte 0xe9")
    p = pose_experiment()
    csv_path = p.parent / "run.csv"
    lines = csv_path.read_bytes().split(b"\n")
    lines[3] = lines[3] + b"\xff"
    csv_path.write_bytes(b"\n".join(lines))
    refused(capsys, tmp_path, p.parent, fmu, "run.csv:4:", "not UTF-8")


def test_csv_number_with_underscore_or_unicode_digit(pose_experiment, tmp_path, capsys, fmu):
    for cell in ("4_0", "\uff14", "0x10"):
        p = pose_experiment()
        lines = (p.parent / "run.csv").read_text().splitlines()
        cells = lines[5].split(",")
        cells[1] = cell
        lines[5] = ",".join(cells)
        (p.parent / "run.csv").write_text("\n".join(lines) + "\n")
        refused(capsys, tmp_path, p.parent, fmu, f"run.csv:6:2: not a number: '{cell}'")


def test_typo_in_a_top_level_key(pose_experiment, tmp_path, capsys, fmu):
    p = edit(pose_experiment(), lambda m: m.update(acceptanse={"gate": False}))
    refused(capsys, tmp_path, p.parent, fmu, "unknown key 'acceptanse' at the top level", "did you mean 'acceptance'")
    _, err = accepted(capsys, tmp_path, p.parent, fmu, extra=["--unknown-keys", "warn"])
    assert "warning: unknown key 'acceptanse'" in err and "ignored" in err


def test_duplicate_json_key(pose_experiment, tmp_path, capsys, fmu):
    p = pose_experiment()
    p.write_text(p.read_text().replace('"name": "tiny",', '"name": "tiny",\n "name": "other",'))
    refused(capsys, tmp_path, p.parent, fmu, "duplicate key 'name'")


def test_misspelled_or_empty_metadata_files_are_named(pose_experiment, tmp_path, capsys, fmu):
    p = pose_experiment()
    (p.parent / "typo.json").write_text(p.read_text().replace("tvharness-experiment/1", "tvharness-experimnt/1"))
    (p.parent / "empty.toml").write_text("")
    (p.parent / "UPPER.JSON").write_text(p.read_text().replace('"tiny"', '"upper"'))
    _, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "typo.json: warning: skipped: its 'format' is 'tvharness-experimnt/1'" in err
    assert "empty.toml: warning: skipped: an empty file" in err
    s = json.loads((tmp_path / "ok" / "summary.json").read_text())
    assert sorted(e["name"] for e in s["experiments"]) == ["tiny", "upper"]  # .JSON is read too
    assert len(s["skipped_files"]) == 2
    # nothing but skipped files: an error that says so
    (p.parent / "UPPER.JSON").unlink()
    p.unlink()
    refused(capsys, tmp_path, p.parent, fmu, "no experiment metadata files", "skipped 2")


# --------------------------------------------------------------------------- options and environment
def test_bad_fmu_option(pose_experiment, tmp_path, capsys):
    p = pose_experiment()
    refused(capsys, tmp_path, p.parent, tmp_path / "none.fmu", "--fmu", "no such file")
    (tmp_path / "notzip.fmu").write_text("hello")
    refused(capsys, tmp_path, p.parent, tmp_path / "notzip.fmu", "not a readable FMU")


def test_bad_option_is_exit_2(capsys):
    assert cli.main(["validate", "x", "--fmu", "y", "--out", "z", "--unknown-keys", "maybe"]) == EXIT_BAD_INPUT
    assert "invalid choice" in capsys.readouterr().err


def test_missing_package_is_an_environment_error(monkeypatch, capsys):
    from tvharness.commands import validate as v

    def missing(args):
        raise ModuleNotFoundError("No module named 'matplotlib'", name="matplotlib")
    monkeypatch.setattr(v, "run", missing)
    code, _, err = run(capsys, ["validate", "x", "--reference-model", "--out", "y"])
    assert code == EXIT_BAD_INPUT and "package 'matplotlib' is missing" in err


def test_internal_error_says_it_is_one(pose_experiment, tmp_path, monkeypatch, capsys):
    from tvharness import validate

    def bug(*a, **k):
        raise ZeroDivisionError("division by zero")
    monkeypatch.setattr(validate, "compare", bug)  # the comparison validate runs
    p = pose_experiment()
    code = cli.main(["validate", str(p.parent), "--reference-model", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == EXIT_INTERNAL == 3
    assert "internal error (a bug in tvharness, not in your input): ZeroDivisionError" in err
    assert "please report it to" in err and "Traceback" in err  # the details for the bug report
    assert not (tmp_path / "r").exists()


# --------------------------------------------------------------------------- the gate's words
def test_gate_message_after_a_report_only_note(pose_experiment, tmp_path, capsys, fmu):
    p = pose_experiment()
    second = json.loads(p.read_text())
    second.update(name="noted", acceptance={"gate": False, "thresholds": {"rmse_X": 1e-12}})
    (p.parent / "noted.json").write_text(json.dumps(second))
    edit(p, lambda m: m["acceptance"].update(thresholds={"rmse_Y": 1.0}))
    out, err = accepted(capsys, tmp_path, p.parent, fmu)
    assert "note (report only, not gated): noted: rmse_X" in err
    assert "gate: passed: 1 gated experiment(s) within their thresholds (tiny); 1 report-only experiment(s) " \
           "over a threshold, noted, not gated (noted)" in out
    assert "all experiments within their thresholds" not in out + err
