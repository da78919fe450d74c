"""tvharness calibrate / validate --params / export-fmu on the shipped BorealTC runs (data/borealtc),
and its bad inputs: each a clear message and exit 2 (bad input) or 1 (fit failed, best point
saved), never a traceback, never a partially written DIR over a good one.

Cost: one small fit (2 free parameters, one 11-s run, a few evaluations) and a handful of
refused inputs: about 20-40 s in all."""
import hashlib
import json
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from tvh_helpers import REPO, built_fmu, fmu_path  # noqa: F401 (fixture)

DATA = REPO / "data" / "borealtc"
# flooring 02 (25 s: turns and a pivot) identifies mu_y and k_y both; one steady turn (sandy loam 09a) would
# leave them UNIDENTIFIED (one combination of the two sets a steady yaw rate): fixed, the cost unchanged
TRAIN, TEST = "flooring_02", "sandy_loam_09b"


def tv(*args, cwd):
    return subprocess.run([sys.executable, "-m", "tvharness", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def no_traceback(r):
    assert "Traceback" not in r.stderr, r.stderr
    assert "Traceback" not in r.stdout, r.stdout


def digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    for stem in (TRAIN, TEST):
        for p in DATA.glob(stem + ".*"):
            shutil.copy(p, d / p.name)
    return d


# yaw rate only (the default objective adds the currents, and k_t and I_0 to the free parameters: slower)
SMALL = f'''experiments = ["{TRAIN}.json"]
test = ["{TEST}.json"]
parameters = ["mu_y", "k_y"]
[objective]
yaw_rate = 1.0
[fit]
starts = 1
max_nfev = 12
'''


@pytest.fixture(scope="module")
def calibrated(runs):
    fmu_path = str(built_fmu())
    (runs / "small.toml").write_text(SMALL)
    r = tv("calibrate", "small.toml", "--fmu", fmu_path, "--out", "cal", "--no-progress", cwd=runs)
    no_traceback(r)
    return r, runs / "cal"


def test_small_calibration_improves_and_writes_a_reproducible_parameter_file(calibrated):
    r, out = calibrated
    assert r.returncode in (0, 1), r.stderr  # 1: not converged in 12 evaluations (said so, point saved)
    s = json.loads((out / "summary.json").read_text())
    assert s["cost"] < s["cost_at_start"]
    assert set(s["parameters"]) == {"mu_y", "k_y"}
    train = s["scores"][s["training"][0]]
    assert train["FMU calibrated"]["rmse_yaw_rate"] < train["FMU default"]["rmse_yaw_rate"]
    # every model of the cross-validation is scored on the held-out run
    held = s["scores"][s["test"][0]]
    assert {"kinematic", "B_eff", "ICR", "FMU default", "FMU calibrated"} <= set(held)
    assert s["targets"]["no_dead_zone"] in (True, False) and s["steady_yaw"]
    pf = tomllib.loads((out / "params.toml").read_text())
    assert pf["format"] == "tvharness-params/1"
    p = pf["parameters"]
    assert p["mu_y"] == s["parameters"]["mu_y"]["value"] and p["k_y"] == s["parameters"]["k_y"]["value"]
    assert p["m"] == 50.0 and p["b"] == 0.2775  # the vehicle's values too: the file alone reproduces the model
    for k in ("V0", "X0", "Y0", "psi0"):
        assert k not in p
    assert "<html" in (out / "report.html").read_text()[:500].lower()
    # every free parameter is identified (a profile interval around its value, inside its bounds) or
    # unidentified (fixed at its prior median, no estimate); the status counts them
    n_ok = 0
    for name, p in s["parameters"].items():
        if p["status"] == "identified":
            n_ok += 1
            lo, hi = p["ci95"]
            assert p["bounds"][0] <= lo <= p["value"] <= hi <= p["bounds"][1], (name, p)
            assert pf["fitted"][name]["ci95"] == [lo, hi]
        else:
            assert p["status"] == "unidentified" and "ci95" not in p and p["data_ci95"][1] / p["data_ci95"][0] > 1
            assert pf["parameters"][name] == p["value"] and p["fixed_at"] == "its prior median"
    assert s["status"] == ("converged" if n_ok == 2 else f"identified {n_ok} of 2") or s["fit_status"] != "converged"


def test_validate_with_params_and_baselines(calibrated, runs, fmu_path):
    _, out = calibrated
    r = tv("validate", f"{TEST}.json", "--fmu", fmu_path, "--out", "val", "--params", "cal/params.toml",
           "--baselines", "--no-progress", "--no-gate", cwd=runs)
    no_traceback(r)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("baselines "))
    assert "B_eff" in line and "ICR" in line and "FMU (--params)" in line
    s = json.loads((out / "summary.json").read_text())
    rep = json.loads((runs / "val" / "summary.json").read_text())
    b = rep["experiments"][0]["baselines"]
    assert b["B_eff"] == pytest.approx(s["baselines"]["B_eff"])  # fitted on the training run, not this one
    # a real run without a pose, not gated: "report only", never PASS; no columns of dashes
    assert rep["overall"] == "report only" and rep["experiments"][0]["status"] == "report only"
    page = (runs / "val" / "report.html").read_text()
    assert "Overall: <b>report only" in page and "PASS" not in page
    assert "paper Table 3" not in page and "Paper Table 3" not in (runs / "val" / "table.md").read_text()
    assert "Paper Table 3" not in r.stdout and "| Path |" not in r.stdout  # no trajectory: no Table 3
    # two yaw-rate RMSEs of the FMU, each labelled with its grid
    assert b["grid_hz"] == 10.0 and b["grid_points"] > 50
    assert "RMSE yaw rate [rad/s], at the IMU samples" in page and "Scored on a 10-Hz grid" in page
    assert "on their 10-Hz grid" in line


def test_the_multi_start_table_shows_where_each_start_ended(runs, fmu_path):
    (runs / "two.toml").write_text(SMALL.replace("starts = 1\nmax_nfev = 12", "starts = 2\nmax_nfev = 4"))
    r = tv("calibrate", "two.toml", "--fmu", fmu_path, "--out", "two", "--no-progress", "--workers", "1", cwd=runs)
    no_traceback(r)
    assert r.returncode in (0, 1), r.stderr
    s = json.loads((runs / "two" / "summary.json").read_text())
    starts = s["starts"]
    assert len(starts) == 2 and all(set(st["end"]) == {"mu_y", "k_y"} for st in starts)
    assert all(st["end"] != st["start"] for st in starts)  # each start moved
    best = min(starts, key=lambda st: st["cost"])
    fitted = {k: v["value"] for k, v in s["parameters"].items() if v["status"] == "identified"}
    # the result is the best point evaluated: the best start's end (or, after refits -- the prior's
    # weight estimated, an unidentified parameter fixed -- the last refit's end), or a point of its last
    # Jacobian (one forward-difference step away, 1 % in log space)
    end = s["refits"][-1]["end"] if s["refits"] else best["end"]
    assert fitted and {k: end[k] for k in fitted} == pytest.approx(fitted, rel=0.011)
    page = (runs / "two" / "report.html").read_text()
    table = page.split("<h3>Starts</h3>", 1)[1].split("</table>", 1)[0]
    assert "<th>end point</th>" in table and "(best)" in table
    for st in starts:
        assert f"mu_y {st['end']['mu_y']:.3g}" in table
    assert r.stdout.count("  start ") == 2 and " -> " in r.stdout


def test_export_fmu_starts_at_the_calibrated_values(calibrated, runs, fmu_path):
    _, out = calibrated
    r = tv("export-fmu", "--params", "cal/params.toml", "--fmu", fmu_path, "--out", "cal.fmu", cwd=runs)
    no_traceback(r)
    assert r.returncode == 0, r.stderr
    p = tomllib.loads((out / "params.toml").read_text())["parameters"]
    with zipfile.ZipFile(runs / "cal.fmu") as z:
        xml = z.read("modelDescription.xml").decode()
        sv = tomllib.loads(z.read("resources/start_values.toml").decode())
    with zipfile.ZipFile(fmu_path) as z:
        base = z.read("modelDescription.xml").decode()
    import re
    guid = re.search(r'guid="([^"]+)"', xml).group(1)
    assert guid != re.search(r'guid="([^"]+)"', base).group(1) and sv["guid"] == guid
    from fmpy import read_model_description
    md = read_model_description(str(runs / "cal.fmu"))
    starts = {v.name: v.start for v in md.modelVariables}
    assert float(starts["mu_y"]) == p["mu_y"] and float(starts["k_y"]) == p["k_y"]
    # both interfaces start at the calibrated values without any set-up call (resources/start_values.toml)
    from fmpy import simulate_fmu
    for kind in ("CoSimulation", "ModelExchange"):
        res = simulate_fmu(str(runs / "cal.fmu"), fmi_type=kind, stop_time=0.2, output=["mu_y", "k_y"])
        assert res["mu_y"][-1] == p["mu_y"] and res["k_y"][-1] == p["k_y"], kind


# --- bad input ------------------------------------------------------------------------------

def _bad(runs, fmu, name, spec, prepare=None):
    d = runs / ("bad_" + name)
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(runs, d, ignore=shutil.ignore_patterns("bad_*", "cal", "val", "*.fmu"))
    if prepare:
        prepare(d)
    (d / "s.toml").write_text(spec)
    r = tv("calibrate", "s.toml", "--fmu", fmu, "--out", "cal", "--workers", "0", "--no-progress", cwd=d)
    no_traceback(r)
    return r, d


def _edit(d, stem, fn):
    p = d / f"{stem}.json"
    m = json.loads(p.read_text())
    fn(m)
    p.write_text(json.dumps(m))


def test_parameter_not_in_the_fmu(runs, fmu_path):
    r, d = _bad(runs, fmu_path, "param", f'experiments = ["{TRAIN}.json"]\n[parameters]\nnosuch = {{min = 0, max = 1}}\n')
    assert r.returncode == 2 and "no parameter 'nosuch'" in r.stderr
    assert not (d / "cal").exists()


def test_bounds_that_exclude_the_start_value(runs, fmu_path):
    r, d = _bad(runs, fmu_path, "bounds", f'experiments = ["{TRAIN}.json"]\n[parameters]\nmu_y = {{min = 2, max = 3}}\n')
    assert r.returncode == 2 and "outside the bounds [2, 3]" in r.stderr
    assert not (d / "cal").exists()


def test_time_offset_larger_than_the_run(runs, fmu_path):
    def far(d):
        _edit(d, TRAIN, lambda m: m["files"]["pro"].__setitem__("time_offset", 500.0))
    r, _ = _bad(runs, fmu_path, "offset", f'experiments = ["{TRAIN}.json"]\n', far)
    assert r.returncode == 2 and "time_offset = 500 s" in r.stderr and "shorter than the run" in r.stderr
    r, _ = _bad(runs, fmu_path, "offmax", f'experiments = ["{TRAIN}.json"]\n[time_offsets]\nmode = "fit"\nmax = 50\n')
    assert r.returncode == 2 and "[time_offsets] max = 50" in r.stderr


def test_logs_that_do_not_overlap(runs, fmu_path):
    def shift(d):
        src = (d / f"{TRAIN}.pro.csv").read_text().splitlines()
        rows = [src[0]] + [",".join([f"{float(x.split(',')[0]) + 30:.6f}"] + x.split(",")[1:]) for x in src[1:]]
        (d / f"{TRAIN}.pro.csv").write_text("\n".join(rows) + "\n")
    r, _ = _bad(runs, fmu_path, "overlap", f'experiments = ["{TRAIN}.json"]\n', shift)
    assert r.returncode == 2 and "does not overlap" in r.stderr


def test_a_fit_that_does_not_converge_saves_the_best_point_and_exits_1(runs, fmu_path):
    r, d = _bad(runs, fmu_path, "nfev", f'experiments = ["{TRAIN}.json"]\nparameters = ["mu_y"]\n'
                                        '[objective]\nyaw_rate = 1.0\n[fit]\nstarts = 1\nmax_nfev = 1\n')
    assert r.returncode == 1, r.stderr
    assert "did not converge" in r.stderr and "best point is saved" in r.stderr
    pf = tomllib.loads((d / "cal" / "params.toml").read_text())
    assert pf["provenance"]["status"] == "not converged"
    assert "mu_y" in pf["parameters"]


def test_bad_input_never_replaces_a_good_output(calibrated, runs, fmu_path):
    _, out = calibrated
    before = digest(out)
    (runs / "bad_over.toml").write_text(f'experiments = ["{TRAIN}.json"]\n[parameters]\nmu_y = {{min = 2, max = 3}}\n')
    r = tv("calibrate", "bad_over.toml", "--fmu", fmu_path, "--out", "cal", "--workers", "0", "--no-progress", cwd=runs)
    no_traceback(r)
    assert r.returncode == 2
    assert digest(out) == before
    # nor a folder that is not calibrate's output
    other = runs / "not_mine"
    other.mkdir(exist_ok=True)
    (other / "notes.txt").write_text("mine")
    r = tv("calibrate", "small.toml", "--fmu", fmu_path, "--out", "not_mine", "--no-progress", cwd=runs)
    no_traceback(r)
    assert r.returncode == 2 and (other / "notes.txt").read_text() == "mine"


def test_the_minimal_definition_gets_the_documented_defaults(runs, fmu_path):
    from tvharness.calibrate.spec import DEFAULT_FREE, complete_defaults, load_spec, resolve_bounds
    from tvharness import variables as tv

    p = runs / "minimal.toml"
    p.write_text(f'experiments = ["{TRAIN}.json", "{TEST}.json"]\n')
    spec = load_spec(p, fmu_path)
    complete_defaults(spec, {"yaw_rate", "currents", "ay"})
    assert spec.objective == {"yaw_rate": 1.0} and spec.loss == "soft_l1"
    assert tuple(spec.names()) == DEFAULT_FREE
    assert (spec.method, spec.starts, spec.max_nfev, spec.offset_mode) == ("local", 3, 60, "fixed")
    declared = tv.parameters(fmu_path)
    resolve_bounds(spec, {n: declared[n].start for n in spec.names()}, declared)
    for f in spec.free:
        assert f.lo < (f.start if f.start is not None else declared[f.name].start) < f.hi
    # an objective with currents adds the rolling resistance
    p.write_text(f'experiments = ["{TRAIN}.json"]\n[objective]\nyaw_rate = 1.0\ncurrents = 1.0\n')
    spec = load_spec(p, fmu_path)
    complete_defaults(spec, {"yaw_rate", "currents"})
    assert spec.names() == list(DEFAULT_FREE) + ["mu_x"]


def test_in_run_b_eff_oracle_is_the_floor_of_a_constant_input_window(calibrated, runs, fmu_path):
    """The diagnostic in summary.json's targets and the table: B_eff refitted on the held-out run
    itself. On 09b (constant track speeds) it is the best constant, the std of the measured yaw
    rate; it is never worse than B_eff fitted on the training run (same least squares)."""
    import numpy as np

    from tvharness.calibrate import data as cdata
    from tvharness.calibrate.report import in_run_beff_rmse
    from tvharness.calibrate.table import markdown, row
    from tvharness.experiment import load_experiment

    run = cdata.prepare(load_experiment(runs / f"{TEST}.json", fmu=fmu_path), 10.0)
    vl, vr = run.surface_speeds()
    assert np.ptp(vr - vl) < 1e-9  # the premise: a window at constant track speeds
    oracle = in_run_beff_rmse(run)
    assert oracle == pytest.approx(float(np.std(run.meas["yaw_rate"])), rel=1e-3)
    _, out = calibrated
    s = json.loads((out / "summary.json").read_text())
    t = s["targets"]
    assert t["in_run_B_eff_rmse_yaw_rate"][s["test"][0]] == pytest.approx(oracle, rel=1e-9)
    assert t["median_in_run_B_eff"] <= s["scores"][s["test"][0]]["B_eff"]["rmse_yaw_rate"] + 1e-9
    r = row(out)
    assert r["oracle"] == pytest.approx(oracle, rel=1e-9)
    assert f"{oracle:.4f} / {oracle / r['B_eff']:.2f}" in markdown([r])
