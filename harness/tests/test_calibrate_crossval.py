"""tvharness crossval (leave one run out): the folds' bookkeeping (every run left out once, never
in its own training set; the other terrains train on all their runs; B_eff and the current
regression fitted per fold on the fold's training runs), one small study through the command on
the shipped sandy-loam runs (the medians are those of the folds, the report and table written),
``calibrate --cross-validate loo``, and bad input (exit 2, nothing written).

Cost: one study of three folds of a one-parameter fit (about 30-60 s on two loaded cores) and
some bookkeeping without simulations."""
import csv
import json
import shutil
import statistics
import subprocess
import sys

import pytest

from tvh_helpers import REPO, built_fmu, fmu_path  # noqa: F401 (fixture)
from tvharness import baselines as bl
from tvharness.calibrate.crossval import fold_setup, load_base, make_folds, medians

DATA = REPO / "data" / "borealtc"
STEMS = ("sandy_loam_02", "sandy_loam_09a", "sandy_loam_09b", "ice_11", "ice_09")


def tv(*args, cwd):
    return subprocess.run([sys.executable, "-m", "tvharness", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cv")
    for stem in STEMS:
        for p in DATA.glob(stem + ".*"):
            shutil.copy(p, d / p.name)
    return d


TWO = '''parameters = ["mu_y", "I"]
[terrains.sandy]
experiments = ["sandy_loam_02.json", "sandy_loam_09a.json"]
test = ["sandy_loam_09b.json"]
[terrains.ice]
experiments = ["ice_11.json"]
test = ["ice_09.json"]
'''


def test_every_run_is_left_out_once_and_never_trains_its_own_fold(runs, fmu_path):
    (runs / "two.toml").write_text(TWO)
    base = load_base(runs / "two.toml", fmu_path, None)
    folds = make_folds(base)
    names = {g: [e.name for e, _, _ in grp] for g, grp in zip(("sandy", "ice"), base.runs)}
    assert sorted(f.left_out for f in folds) == sorted(names["sandy"] + names["ice"])
    for f in folds:
        S = fold_setup(base, f)
        g = S.groups[f.group]
        assert [r.name for r in g.test] == [f.left_out]
        assert f.left_out not in [r.name for r in S.train]
        assert sorted(r.name for r in g.train) == sorted(n for n in names[f.terrain] if n != f.left_out)
        other = S.groups[1 - f.group]
        assert sorted(r.name for r in other.train) == sorted(names[other.name]) and other.test == []
        # the baselines of this fold: fitted on its training runs only
        assert bl.fit_beff(g.train) == pytest.approx(bl.fit_beff([x[1] for x in base.runs[f.group]
                                                                   if x[0].name != f.left_out]))
    # one shared variable (I) and one mu_y per terrain in every fold
    assert [v.key for v in fold_setup(base, folds[0]).variables] == ["mu_y@sandy", "mu_y@ice", "I"]


ONE = '''experiments = ["sandy_loam_02.json", "sandy_loam_09a.json"]
test = ["sandy_loam_09b.json"]
parameters = ["mu_y"]
[objective]
yaw_rate = 1.0
[fit]
starts = 1
max_nfev = 6
'''


@pytest.fixture(scope="module")
def study(runs):
    (runs / "one.toml").write_text(ONE)
    r = tv("crossval", "one.toml", "--fmu", built_fmu(), "--out", "cv", "--no-progress", "--workers", "2", cwd=runs)
    assert "Traceback" not in r.stderr, r.stderr
    return r, runs / "cv"


def test_a_study_scores_each_left_out_run_against_baselines_of_its_own_training_runs(study, runs, fmu_path):
    r, out = study
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["format"] == "tvharness-crossval/1" and s["folds_done"] == s["folds_planned"] == 3
    assert list(s["terrains"]) == ["sandy_loam"]  # the runs' provenance terrain
    base = load_base(runs / "one.toml", fmu_path, None)
    cal = {e.name: tr for e, tr, _ in base.runs[0]}
    for f in s["folds"]:
        train = f["training"]["sandy_loam"]
        assert f["run"] not in train and len(train) == 2
        assert f["B_eff"] == pytest.approx(bl.fit_beff([cal[n] for n in train]), rel=1e-12)
        reg = bl.fit_current_regression([cal[n] for n in train])
        assert f["current_regression"]["L"] == pytest.approx(list(reg["L"]), rel=1e-9)
        sc = f["scores"]
        assert {"FMU calibrated", "B_eff", "current regression"} <= set(sc)
        assert f["parameters"]["mu_y"]["value"] > 0
    # the medians are the folds'
    yaw = [f["scores"]["FMU calibrated"]["rmse_yaw_rate"] for f in s["folds"]]
    beff = [f["scores"]["B_eff"]["rmse_yaw_rate"] for f in s["folds"]]
    m = s["overall"]["yaw_rate"]
    assert m["FMU"] == pytest.approx(statistics.median(yaw)) and m["B_eff"] == pytest.approx(statistics.median(beff))
    assert m["ratio"] == pytest.approx(m["FMU"] / m["B_eff"])
    assert medians([{"scores": f["scores"]} for f in s["folds"]])["current"]["FMU"] == pytest.approx(
        s["overall"]["current"]["FMU"])
    rows = list(csv.DictReader((out / "folds.csv").open()))
    assert [x["run"] for x in rows] == [f["run"] for f in s["folds"]]
    table = (out / "table.md").read_text()
    assert "| sandy_loam | 3 |" in table and "| **all** | 3 |" in table
    page = (out / "report.html").read_text()
    assert "ratios.png" in page and (out / "ratios.png").is_file() and (out / "left_out_sandy_loam.png").is_file()
    assert table.splitlines()[2] in r.stdout


def test_calibrate_cross_validate_loo_is_the_same_study(study, runs, fmu_path):
    _, out = study
    r = tv("calibrate", "one.toml", "--cross-validate", "loo", "--fmu", fmu_path, "--out", "cv", "--no-progress",
           "--workers", "0", cwd=runs)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["folds_done"] == 3 and s["where"] == "this process"


def test_crossval_bad_input_exits_2_and_writes_nothing(runs, fmu_path):
    (runs / "lonely.toml").write_text('experiments = ["sandy_loam_02.json"]\nparameters = ["mu_y"]\n')
    r = tv("crossval", "lonely.toml", "--fmu", fmu_path, "--out", "cv_bad", "--no-progress", cwd=runs)
    assert r.returncode == 2 and "leave-one-out needs at least two runs" in r.stderr, r.stderr
    assert not (runs / "cv_bad").exists()
    mine = runs / "mine"
    mine.mkdir(exist_ok=True)
    (mine / "notes.txt").write_text("mine")
    r = tv("crossval", "one.toml", "--fmu", fmu_path, "--out", "mine", "--no-progress", cwd=runs)
    assert r.returncode == 2 and (mine / "notes.txt").read_text() == "mine" and len(list(mine.iterdir())) == 1


def test_crossval_table_pools_the_studies_of_a_folder(study, runs):
    _, out = study
    r = tv("crossval-table", runs, "--out", runs / "cv_table.md", cwd=runs)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    text = (runs / "cv_table.md").read_text()
    m = s["terrains"]["sandy_loam"]["yaw_rate"]
    assert f"| sandy_loam | 3 | {m['FMU']:.4g} / {m['B_eff']:.4g} |" in text and "| **all** | 3 |" in text
    r = tv("crossval-table", runs / "nothing_here", cwd=runs)
    assert r.returncode == 2 and "no crossval study" in r.stderr
