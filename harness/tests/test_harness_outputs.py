"""Nothing lost: `validate --out` / `borealtc --out` replace only their own earlier output.

Every refusal is exit 2 with a message naming --out, and leaves every file as it was.
"""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tvh_helpers import built_fmu, kinematic_model, pose_experiment  # noqa: F401 (fixture)
from tvharness import cli, report
from tvharness.errors import EXIT_BAD_INPUT, EXIT_OK, OutputError
from tvharness.validate import validate


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_cli(args, cwd=None):
    """The CLI in a subprocess: (exit code, stderr)."""
    r = subprocess.run([sys.executable, "-m", "tvharness"] + [str(a) for a in args], cwd=cwd,
                       capture_output=True, text=True)
    return r.returncode, r.stderr


def refused(capsys, args) -> str:
    assert cli.main([str(a) for a in args]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "Traceback" not in err and "--out" in err, err
    return err


def test_out_is_the_experiment_folder_or_an_ancestor(pose_experiment, tmp_path, capsys):
    meta = pose_experiment()
    before = snapshot(tmp_path)
    for out in (meta.parent, tmp_path):
        err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", out])
        assert "the input" in err
    # a metadata file given directly: its folder holds it
    refused(capsys, ["validate", meta, "--reference-model", "--out", meta.parent])
    assert snapshot(tmp_path) == before


def test_out_holds_a_data_file_of_the_experiment(pose_experiment, tmp_path, capsys):
    """The metadata lives elsewhere; --out is the folder of its CSV file, with a marker in it."""
    meta = pose_experiment()
    other = tmp_path / "meta"
    other.mkdir()
    m = json.loads(meta.read_text())
    m["files"]["run"]["path"] = "../exp/run.csv"
    (other / "far.json").write_text(json.dumps(m))
    meta.unlink()
    # even a folder that looks like an old report of this command is refused when it holds an input
    (meta.parent / report.MARKER).write_text(json.dumps(
        {"format": report.MARKER_FORMAT, "command": "validate", "files": ["run.csv"]}))
    before = snapshot(tmp_path)
    err = refused(capsys, ["validate", other, "--reference-model", "--out", meta.parent])
    assert "run.csv" in err
    assert snapshot(tmp_path) == before


def test_out_is_a_folder_of_notes_or_the_fmus_folder(pose_experiment, tmp_path, capsys):
    meta = pose_experiment()
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("my notes")
    fmudir = tmp_path / "fmus"
    fmudir.mkdir()
    fmu = fmudir / "TrackedVehicle.fmu"
    shutil.copy(built_fmu(), fmu)
    before = snapshot(tmp_path)
    err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", notes])
    assert "not a previous report" in err
    err = refused(capsys, ["validate", meta.parent, "--fmu", fmu, "--out", fmudir])
    assert "TrackedVehicle.fmu" in err
    assert snapshot(tmp_path) == before


def test_out_is_a_file(pose_experiment, tmp_path, capsys):
    meta = pose_experiment()
    f = tmp_path / "report"
    f.write_text("not a folder")
    err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", f])
    assert "not a folder" in err and f.read_text() == "not a folder"


def test_out_dot_is_a_message_not_a_traceback(pose_experiment, tmp_path):
    meta = pose_experiment()
    (tmp_path / "notes.txt").write_text("keep")
    before = snapshot(tmp_path)
    for out in (".", ".."):
        code, err = run_cli(["validate", meta.parent, "--reference-model", "--out", out], cwd=tmp_path)
        assert code == EXIT_BAD_INPUT and "Traceback" not in err and "current folder" in err, err
    # even inside an old report: replacing the folder the shell is in is refused
    validate([meta.parent], out=tmp_path / "r", model=kinematic_model)
    code, err = run_cli(["validate", meta.parent, "--reference-model", "--out", "."], cwd=tmp_path / "r")
    assert code == EXIT_BAD_INPUT and "current folder" in err, err
    assert {k: v for k, v in snapshot(tmp_path).items() if not k.startswith("r/")} == before


def test_out_that_cannot_be_written(pose_experiment, tmp_path):
    meta = pose_experiment()
    (tmp_path / "afile").write_text("x")
    code, err = run_cli(["validate", meta.parent, "--reference-model", "--out", tmp_path / "afile" / "report"])
    assert code == EXIT_BAD_INPUT and "Traceback" not in err and "cannot" in err, err
    if os.geteuid() != 0:  # root writes anywhere: the file-as-parent case above covers it
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            code, err = run_cli(["validate", meta.parent, "--reference-model", "--out", ro / "report"])
            assert code == EXIT_BAD_INPUT and "Permission denied" in err, err
        finally:
            ro.chmod(0o700)


def test_previous_report_is_replaced_and_only_it(pose_experiment, tmp_path, capsys):
    meta = pose_experiment()
    out = tmp_path / "report"
    out.mkdir()  # an empty folder loses nothing
    validate([meta.parent], out=out, model=kinematic_model)
    marker = json.loads((out / report.MARKER).read_text())
    assert marker["command"] == "validate" and "report.html" in marker["files"]
    (out / "table.md").write_text("stale")
    validate([meta.parent], out=out, model=kinematic_model)
    assert (out / "table.md").read_text() != "stale"
    # a file the user put into the report folder is never deleted
    (out / "my_notes.txt").write_text("mine")
    before = snapshot(out)
    err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", out])
    assert "my_notes.txt" in err and snapshot(out) == before
    (out / "my_notes.txt").unlink()
    # a report of another command is not this command's to replace
    marker["command"] = "borealtc"
    (out / report.MARKER).write_text(json.dumps(marker))
    before = snapshot(out)
    err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", out])
    assert "tvharness borealtc" in err and snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp", "report"]  # no temporary folder left


def test_check_out_is_usable_by_other_commands(tmp_path):
    out = tmp_path / "o"
    written = report.write_folder(out, "manoeuvres", lambda d: (d / "a.csv").write_text("1\n"))
    assert written == out.resolve() and (out / "a.csv").read_text() == "1\n"
    report.write_folder(out, "manoeuvres", lambda d: (d / "b.csv").write_text("2\n"))
    assert sorted(p.name for p in out.iterdir()) == [report.MARKER, "b.csv"]
    with pytest.raises(OutputError, match="not of 'tvharness validate'"):
        report.check_out(out, "validate")
    with pytest.raises(OutputError, match="contains the input"):
        report.check_out(tmp_path, "manoeuvres", inputs=[out / "b.csv"])


BOREALTC = Path(os.environ.get("TV_BOREALTC", Path(__file__).resolve().parents[3] / "shared" / "data" / "borealtc"))


@pytest.mark.skipif(not (BOREALTC / "ASPHALT" / "imu_00.csv").is_file(), reason=f"no BorealTC data at {BOREALTC}")
def test_borealtc_out_is_the_data_folder(tmp_path, capsys):
    """On a copy of the two runs (the shared data are never pointed at)."""
    data = tmp_path / "data"
    for folder, idx in (("ASPHALT", "00"), ("SANDY_LOAM", "01")):
        (data / folder).mkdir(parents=True)
        for kind in ("imu", "pro"):
            shutil.copy(BOREALTC / folder / f"{kind}_{idx}.csv", data / folder)
    # a marker of this very command in the data folder does not make it replaceable
    (data / report.MARKER).write_text(json.dumps(
        {"format": report.MARKER_FORMAT, "command": "borealtc", "files": ["ASPHALT", "SANDY_LOAM"]}))
    before = snapshot(tmp_path)
    for out in (data, data / "ASPHALT", tmp_path):
        err = refused(capsys, ["borealtc", "--data", data, "--fmu", built_fmu(), "--out", out, "--no-progress"])
        assert "the input" in err
    assert snapshot(tmp_path) == before


def test_report_from_before_the_marker_is_recognised(pose_experiment, tmp_path, capsys):
    """`make` on a checkout with an out/report from an older tvharness: replaced, since every
    file in it is one a report writes; with any other file in it, refused."""
    meta = pose_experiment()
    out = tmp_path / "report"
    validate([meta.parent], out=out, model=kinematic_model)
    (out / report.MARKER).unlink()
    validate([meta.parent], out=out, model=kinematic_model)
    assert (out / report.MARKER).is_file()
    (out / report.MARKER).unlink()
    (out / "data.csv").write_text("t\n0\n")
    before = snapshot(out)
    err = refused(capsys, ["validate", meta.parent, "--reference-model", "--out", out])
    assert "data.csv" in err and snapshot(out) == before


def test_report_folder_has_ordinary_permissions(pose_experiment, tmp_path):
    meta = pose_experiment()
    validate([meta.parent], out=tmp_path / "r", model=kinematic_model)
    umask = os.umask(0o022)
    os.umask(umask)
    assert (tmp_path / "r").stat().st_mode & 0o777 == 0o777 & ~umask
