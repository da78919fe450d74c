"""``tvharness crosscheck --out DIR`` (issue 17 item 5): the FMI cross-check layout, which
fmpy's cross-check validation accepts, and whose reference an importer reproduces from
``_in.csv`` and ``_ref.opt`` alone (fmpy's own comparison, ``validate_result``)."""
import json
import os
from pathlib import Path

import numpy as np
import pytest

from tvh_cli import tvh
from tvh_helpers import REPO, fmu_path  # noqa: F401 (fixture)

FMU3 = Path(os.environ.get("TV_FMU3", REPO / "dist" / "fmi3" / "TrackedVehicle.fmu"))


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    from tvh_helpers import built_fmu

    out = tmp_path_factory.mktemp("xc") / "xc"
    args = ["crosscheck", "--fmu", built_fmu(), "--out", out]
    args += ["--fmu3", FMU3] if FMU3.is_file() else ["--fmu3", "none"]
    r = tvh(*args)
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def model_dirs(out: Path):
    return sorted(p.parent for p in out.glob("fmus/*/*/*/*/*/TrackedVehicle/TrackedVehicle.fmu"))


def test_layout_and_fmpy_accepts_it(layout):
    from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu

    out, _ = layout
    dirs = model_dirs(out)
    rel = {d.relative_to(out).parts[:4] for d in dirs}
    assert ("fmus", "2.0", "cs", "linux64") in rel and ("fmus", "2.0", "me", "linux64") in rel
    for d in dirs:
        names = {p.name for p in d.iterdir()}
        assert names == {"TrackedVehicle.fmu", "TrackedVehicle_in.csv", "TrackedVehicle_ref.csv",
                         "TrackedVehicle_ref.opt", "ReadMe.md"}, names
        assert validate_test_fmu(str(d)) == [], d
    n_fmus, n_results, problems = validate_repo(str(out))
    assert problems == [] and n_fmus == len(dirs)   # it counts the 3.0 folders too (and checks the 2.0 ones)
    opt = dict(line.split(", ") for line in (dirs[0] / "TrackedVehicle_ref.opt").read_text().splitlines())
    assert float(opt["StopTime"]) == 30.0 and float(opt["StepSize"]) == 0.01
    assert json.loads((out / ".tvharness-output").read_text())["command"] == "crosscheck"


def test_fmi3_layout_when_the_fmu_is_there(layout):
    if not FMU3.is_file():
        pytest.skip(f"no FMI 3.0 FMU at {FMU3} (make builds it once the fmi3 work has landed)")
    from fmpy.cross_check.validate_vendor_repo import validate_test_fmu

    out, _ = layout
    d3 = [d for d in model_dirs(out) if d.relative_to(out).parts[1] == "3.0"]
    assert d3 and all(d.relative_to(out).parts[3] == "x86_64-linux" for d in d3)
    for d in d3:
        assert validate_test_fmu(str(d)) == [], d


def test_the_reference_is_reproduced_from_the_inputs(layout):
    """An importer reading _in.csv and _ref.opt (fmpy, each interface) passes fmpy's own
    comparison against _ref.csv; a reference disturbed by 1 cm in X does not."""
    from fmpy import simulate_fmu
    from fmpy.cross_check import validate_result
    from fmpy.cross_check.validate_vendor_repo import read_csv
    from fmpy.util import read_ref_opt_file

    out, _ = layout
    for d in model_dirs(out):
        kind = d.relative_to(out).parts[2]
        ref = read_csv(d / "TrackedVehicle_ref.csv")
        inp = read_csv(d / "TrackedVehicle_in.csv")
        opt = read_ref_opt_file(str(d / "TrackedVehicle_ref.opt"))
        kw = dict(step_size=opt["StepSize"]) if kind == "cs" else dict(solver="CVode", relative_tolerance=opt["RelTol"])
        res = simulate_fmu(str(d / "TrackedVehicle.fmu"), fmi_type="CoSimulation" if kind == "cs" else "ModelExchange",
                           start_time=opt["StartTime"], stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                           input=inp, output=list(ref.dtype.names[1:]), **kw)
        assert validate_result(result=res, reference=ref, t_start=opt["StartTime"], t_stop=opt["StopTime"]) is None, d
        moved = ref.copy()
        moved["X"] = moved["X"] + np.where(moved["time"] > 15.0, 0.5, 0.0)
        assert validate_result(result=res, reference=moved, t_start=opt["StartTime"], t_stop=opt["StopTime"]) is not None
        # the paper's manoeuvres: it drives forward, then turns right, then left
        psi = np.interp([10.0, 20.0, 30.0], ref["time"], ref["psi"])
        assert abs(psi[0]) < 1e-6 and psi[1] < -0.5 and psi[2] > psi[1] + 0.5


def test_refuses_a_folder_it_did_not_write(tmp_path, fmu_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    r = tvh("crosscheck", "--fmu", fmu_path, "--fmu3", "none", "--out", tmp_path / "notes")
    assert r.returncode == 2 and "refusing to replace it" in r.stderr and (tmp_path / "notes" / "todo.txt").is_file()
    r = tvh("crosscheck", "--fmu", tmp_path / "none.fmu", "--out", tmp_path / "x")
    assert r.returncode == 2 and "--fmu" in r.stderr and not (tmp_path / "x").exists()
