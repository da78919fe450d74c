"""Priors (MAP), intervals and identifiability through the FMU, and the multi-terrain calibration:

- synthetic runs whose truth is known (tvh_synthetic: the FMU with known parameters on the wheel
  inputs of shipped ice runs, plus AR(1) gyro noise): the MAP estimate recovers the truth, each
  identified parameter's 95 % interval covers it, the parameter that has no effect (A, with
  cohesion c = 0: F_max = m g tan(phi)) is flagged UNIDENTIFIED and fixed at its prior median,
  ``--strict`` exits 1, the likelihood's scale (noise level, autocorrelation) is the noise's;
- a calibration that identifies nothing still writes its report and says so;
- on the shipped real runs: a tight prior pulls the estimate to its median; a two-terrain
  calibration with a shared I writes one complete params.toml per terrain (export-fmu and
  validate --params take them) and a combined report;
- bad definitions (priors, terrains, shared): exit 2, nothing written.

Cost: four small fits and a few refused inputs, about 1-2 min on two loaded cores."""
import json
import math
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tvh_helpers import REPO, built_fmu, fmu_path  # noqa: F401 (fixture)
from tvh_synthetic import make_run

DATA = REPO / "data" / "borealtc"
# the Husky's wheel contact (the importer's): the lateral capacity mu_y m g below the traction's m g tan(phi), so
# that the pivots turn (with mu_y above tan(phi) they stall and the yaw rate no longer depends on mu_y)
TRUTH = {"mu_y": 0.15, "k_y": 0.011, "I": 6.2}
FIXED = {"phi": 0.2, "k": 0.02, "c": 0.0}
SIGMA, TAU = 0.01, 0.3


def tv(*args, cwd):
    return subprocess.run([sys.executable, "-m", "tvharness", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


def no_traceback(r):
    assert "Traceback" not in r.stderr + r.stdout, r.stderr


SYN_SPEC = '''experiments = ["synthetic_ice_11.json", "synthetic_ice_09.json"]
test = ["synthetic_ice_06.json"]
parameters = [{free}]
[objective]
yaw_rate = 1.0
[fixed]
phi = 0.2
k = 0.02
c = 0.0
[priors]
defaults = false
mu_y = {{ median = 0.2, factor = 2.0, source = "test: Wong Table 1.3's ice, widened" }}
k_y = {{ median = 0.015, factor = 4.0, source = "test" }}
I = {{ median = 5.95, factor = 1.5, min = 2.975, max = 11.9, source = "test: the Husky's box estimate" }}
A = {{ median = 0.05, factor = 2.0, source = "test" }}
[fit]
starts = 1
max_nfev = 40
'''


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    d = tmp_path_factory.mktemp("synthetic")
    fmu = str(built_fmu())
    for i, stem in enumerate(("ice_11", "ice_09", "ice_06")):
        make_run(stem, d, {**TRUTH, **FIXED}, fmu, sigma=SIGMA, tau=TAU, seed=100 + i)
    (d / "cal.toml").write_text(SYN_SPEC.format(free='"mu_y", "k_y", "I", "A"'))
    r = tv("calibrate", "cal.toml", "--fmu", fmu, "--out", "cal", "--no-progress", "--workers", "2", "--strict", cwd=d)
    no_traceback(r)
    return r, d


def test_map_recovers_the_truth_and_the_intervals_cover_it(synthetic):
    r, d = synthetic
    s = json.loads((d / "cal" / "summary.json").read_text())
    assert s["fit_status"] == "converged", r.stderr
    for name, truth in TRUTH.items():
        p = s["parameters"][name]
        assert p["status"] == "identified", (name, p)
        lo, hi = p["ci95"]
        assert lo < truth < hi, (name, truth, p)
        assert abs(math.log(p["value"] / truth)) < 0.15, (name, truth, p["value"])
        assert p["within_factor_3"] is True
        assert p["bounds"][0] <= lo and hi <= p["bounds"][1]  # clipped to the bounds
    # I's default bounds are its prior's hard bounds, [0.5, 2] x the box estimate
    assert s["parameters"]["I"]["bounds"] == [2.975, 11.9]
    # the likelihood's scale is the noise's: s^2 = (sigma / 0.1 rad/s)^2, and the autocorrelation of
    # AR(1) noise sampled at 10 Hz, (1 + rho) / (1 - rho) with rho = exp(-0.1 / tau) = 6.05
    st = s["statistics"]
    assert st["s2"] == pytest.approx((SIGMA / 0.1) ** 2, rel=0.35)
    rho = math.exp(-0.1 / TAU)
    assert 0.6 * (1 + rho) / (1 - rho) < st["autocorrelation_inflation"] < 1.5 * (1 + rho) / (1 - rho)
    # the held-out run: the calibrated FMU, near the truth, beats B_eff (in this regime, pivots that turn,
    # the yaw rate is near the kinematic one: 0.79 measured)
    tg = s["targets"]
    assert tg["ratio_to_B_eff"] < 0.9


def test_an_unidentifiable_parameter_is_flagged_and_fixed_at_its_prior_median(synthetic):
    r, d = synthetic
    s = json.loads((d / "cal" / "summary.json").read_text())
    a = s["parameters"]["A"]
    assert a["status"] == "unidentified" and a["value"] == 0.05 and a["fixed_at"] == "its prior median"
    assert "ci95" not in a and "std_error" not in a  # never an estimate
    lo, hi = a["data_ci95"]
    assert hi / lo > 10
    assert s["status"] == "identified 3 of 4" and s["unidentified"] == ["A"]
    pf = tomllib.loads((d / "cal" / "params.toml").read_text())
    assert pf["parameters"]["A"] == 0.05 and pf["fitted"]["A"]["status"] == "unidentified"
    assert pf["provenance"]["status"] == "identified 3 of 4"
    # the fit was redone without it, and --strict makes it exit 1 (everything written)
    assert any("refit without A" in x["label"] for x in s["refits"])
    assert r.returncode == 1 and "--strict" in r.stderr and "not identified (A)" in r.stderr
    assert "A: UNIDENTIFIED" in r.stdout and "identified 3 of 4" in r.stdout
    page = (d / "cal" / "report.html").read_text()
    assert "UNIDENTIFIED" in page and "identified 3 of 4" in page and "class='ok'>converged" not in page


def test_a_calibration_that_identifies_nothing_still_writes_its_report(synthetic):
    _, d = synthetic
    (d / "none.toml").write_text(SYN_SPEC.format(free='"A"'))
    r = tv("calibrate", "none.toml", "--fmu", built_fmu(), "--out", "none", "--no-progress", "--workers", "1", cwd=d)
    no_traceback(r)
    assert r.returncode == 0, r.stderr  # not --strict: said so, not an error
    s = json.loads((d / "none" / "summary.json").read_text())
    assert s["status"] == "identified 0 of 1" and s["parameters"]["A"]["status"] == "unidentified"
    page = (d / "none" / "report.html").read_text()
    assert "identify none of the free parameters" in page
    assert tomllib.loads((d / "none" / "params.toml").read_text())["parameters"]["A"] == 0.05


# --- the shipped real runs -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def real(tmp_path_factory):
    d = tmp_path_factory.mktemp("real")
    for stem in ("sandy_loam_09a", "sandy_loam_09b", "ice_06", "ice_11"):
        for p in DATA.glob(stem + ".*"):
            shutil.copy(p, d / p.name)
    return d


ONE = '''experiments = ["sandy_loam_09a.json"]
parameters = ["mu_y"]
[objective]
yaw_rate = 1.0
[priors]
weight = 1.0
mu_y = {prior}
[fit]
starts = 1
max_nfev = 10
'''


def test_a_tight_prior_pulls_the_estimate_to_its_median(real, fmu_path):
    got = {}
    for tag, prior in (("flat", '"none"'), ("tight", '{ median = 0.6, factor = 1.05, source = "test" }')):
        (real / f"{tag}.toml").write_text(ONE.format(prior=prior))
        r = tv("calibrate", f"{tag}.toml", "--fmu", fmu_path, "--out", tag, "--no-progress", "--workers", "1", cwd=real)
        no_traceback(r)
        assert r.returncode in (0, 1), r.stderr
        got[tag] = json.loads((real / tag / "summary.json").read_text())["parameters"]["mu_y"]
    # without a prior the data take mu_y far from 0.6 (a moving turn on sandy loam, wheel contact: about 0.15)
    assert abs(math.log(got["flat"]["value"] / 0.6)) > math.log(2) and "prior" not in got["flat"]
    assert abs(math.log(got["tight"]["value"] / 0.6)) < abs(math.log(got["flat"]["value"] / 0.6)) / 3
    assert got["tight"]["prior"] == "lognormal, median 0.6 x/÷ 1.05"


MULTI = '''description = "two terrains, one Husky: I shared"
parameters = ["mu_y", "I"]
[objective]
yaw_rate = 1.0
[terrains.sandy]
experiments = ["sandy_loam_09a.json"]
test = ["sandy_loam_09b.json"]
[terrains.ice]
experiments = ["ice_11.json"]
test = ["ice_06.json"]
[fit]
starts = 1
max_nfev = 12
'''


def test_a_multi_terrain_calibration_shares_the_vehicle_and_writes_a_parameter_file_per_terrain(real, fmu_path):
    (real / "multi.toml").write_text(MULTI)
    r = tv("calibrate", "multi.toml", "--fmu", fmu_path, "--out", "multi", "--no-progress", "--workers", "2", cwd=real)
    no_traceback(r)
    assert r.returncode in (0, 1), r.stderr
    out = real / "multi"
    s = json.loads((out / "summary.json").read_text())
    assert s["format"] == "tvharness-calibration-multi/1"
    assert [t["name"] for t in s["terrains"]] == ["sandy", "ice"]
    assert [t["terrain"] for t in s["terrains"]] == ["sandy_loam", "ice"]  # the priors' terrain, from provenance
    assert set(s["shared"]) == {"I"} and s["variables"] == ["mu_y@sandy", "mu_y@ice", "I"]
    pf = {t: tomllib.loads((out / t / "params.toml").read_text()) for t in ("sandy", "ice")}
    assert pf["sandy"]["parameters"]["I"] == pf["ice"]["parameters"]["I"]  # one vehicle
    assert pf["sandy"]["parameters"]["mu_y"] != pf["ice"]["parameters"]["mu_y"]  # two terrains
    # the terrains' priors: sandy loam's and ice's (the shipped table), the shared I's from the vehicle
    assert pf["ice"]["fitted"]["mu_y"]["prior"].startswith("lognormal, median 0.1 ")
    assert pf["sandy"]["fitted"]["mu_y"]["prior"].startswith("lognormal, median 0.5 ")
    assert pf["ice"]["fitted"]["I"]["shared"] is True
    for t in ("sandy", "ice"):
        assert (out / t / "report.html").is_file() and pf[t]["provenance"]["terrain_group"] == t
    page = (out / "report.html").read_text()
    assert "sandy/report.html" in page and "Shared by every terrain" in page
    # each file is complete: validate --params runs the held-out run with it, export-fmu exports it
    r = tv("validate", "ice_06.json", "--fmu", fmu_path, "--out", "val", "--params", "multi/ice/params.toml",
           "--baselines", "--no-progress", "--no-gate", cwd=real)
    no_traceback(r)
    assert r.returncode == 0, r.stderr
    r = tv("export-fmu", "--params", "multi/sandy/params.toml", "--fmu", fmu_path, "--out", "sandy.fmu", cwd=real)
    no_traceback(r)
    assert r.returncode == 0, r.stderr


# --- bad definitions -----------------------------------------------------------------------------

BAD = [
    ('experiments = ["ice_11.json"]\n[priors]\nmu_y = { median = 0.1, factor = 2 }\n', "give its source"),
    ('experiments = ["ice_11.json"]\n[priors]\nweight = "lots"\n', "weight = 'lots'"),
    ('experiments = ["ice_11.json"]\nshared = ["I"]\n', "'shared' is for a multi-terrain definition"),
    ('experiments = ["ice_11.json"]\n[terrains.ice]\nexperiments = ["ice_06.json"]\n', "'experiments' at the top level"),
    ('[terrains.ice]\ntest = ["ice_06.json"]\n', "[terrains.ice]: missing 'experiments'"),
    ('[terrains.ice]\nexperiments = ["ice_11.json"]\n[terrains.sand]\nexperiments = ["ice_11.json"]\n',
     "is in two terrains"),
    ('parameters = ["mu_y"]\nshared = ["k"]\n[terrains.ice]\nexperiments = ["ice_11.json"]\n',
     "shared: k is not a free parameter"),
    ('[terrains."a b"]\nexperiments = ["ice_11.json"]\n', "a terrain's name is letters"),
]


@pytest.mark.parametrize("spec, message", BAD)
def test_bad_definitions_exit_2_and_write_nothing(real, fmu_path, spec, message):
    (real / "bad.toml").write_text(spec)
    r = tv("calibrate", "bad.toml", "--fmu", fmu_path, "--out", "bad_out", "--workers", "0", "--no-progress", cwd=real)
    no_traceback(r)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert not (real / "bad_out").exists()


def test_a_shared_parameter_must_start_alike_on_every_terrain(real, fmu_path):
    def other_I(d: Path):
        m = json.loads((d / "ice_11.json").read_text())
        m["vehicle"]["parameters"]["I"] = 7.0
        (d / "ice_11b.json").write_text(json.dumps(m).replace('"borealtc_ice_11"', '"borealtc_ice_11b"'))
    other_I(real)
    (real / "bad.toml").write_text(MULTI.replace('experiments = ["ice_11.json"]', 'experiments = ["ice_11b.json"]'))
    r = tv("calibrate", "bad.toml", "--fmu", fmu_path, "--out", "bad_out", "--workers", "0", "--no-progress", cwd=real)
    no_traceback(r)
    assert r.returncode == 2 and "I is shared across the terrains but starts at 5.95" in r.stderr, r.stderr
    assert not (real / "bad_out").exists()


# --- the FMU's own currents (issue 16 item 1) ----------------------------------------------------

def _has_currents(fmu) -> bool:
    from tvharness.fmu import read_description
    return {"current_L", "current_R"} <= set(read_description(fmu).outputs)


CUR_SPEC = '''experiments = ["synthetic_ice_11.json", "synthetic_ice_09.json"]
[parameters]
mu_y = {}
k_y = {}
I = {}
k_t = { min = 0.5, max = 10.0, start = 3.2 }
I_0 = { min = 0.1, max = 8.0, start = 1.5 }
[objective]
yaw_rate = 1.0
currents = 1.0
[fixed]
phi = 0.2
k = 0.02
c = 0.0
gear_ratio = 1.0
eta_gear = 0.8
R_a = 0.3
tau_c = 0.0
b_v = 0.0
[priors]
defaults = false
mu_y = { median = 0.2, factor = 2.0, source = "test" }
k_y = { median = 0.015, factor = 4.0, source = "test" }
I = { median = 5.95, factor = 1.5, min = 2.975, max = 11.9, source = "test" }
k_t = { median = 3.2, factor = 1.5, source = "test: tvharness/borealtc.py's Husky" }
I_0 = { median = 1.5, factor = 2.0, source = "test: tvharness/borealtc.py's Husky" }
[fit]
starts = 1
max_nfev = 40
'''


def test_the_fmus_own_currents_identify_the_drivetrain(tmp_path, fmu_path):
    """Synthetic runs whose yaw rate and currents are the FMU's (known parameters, drivetrain
    included, plus noise): yaw rate and currents fitted jointly through the FMU's current outputs
    (no second current model) recover the truth, k_t and I_0 included."""
    if not _has_currents(fmu_path):
        pytest.skip("SKIPPED: the FMU has no current outputs (current_L, current_R) yet: issue 16 item 1, the "
                    "drivetrain in the FMU")
    # the Husky's drivetrain (tvharness/borealtc.py: G = 1, eta 0.8, R_a 0.3, no losses) with k_t and I_0
    # off its guesses (3.2 N m/A, 1.5 A)
    husky = {"gear_ratio": 1.0, "eta_gear": 0.8, "R_a": 0.3, "tau_c": 0.0, "b_v": 0.0}
    truth = {**TRUTH, "k_t": 2.7, "I_0": 2.2}
    for i, stem in enumerate(("ice_11", "ice_09")):
        make_run(stem, tmp_path, {**truth, **FIXED, **husky}, fmu_path, sigma=SIGMA, tau=TAU, seed=200 + i,
                 current_sigma=0.3)
    (tmp_path / "cur.toml").write_text(CUR_SPEC)
    r = tv("calibrate", "cur.toml", "--fmu", fmu_path, "--out", "cur", "--no-progress", "--workers", "2", cwd=tmp_path)
    no_traceback(r)
    assert r.returncode in (0, 1), r.stderr
    s = json.loads((tmp_path / "cur" / "summary.json").read_text())
    assert s["targets"]["current_model"] == "the FMU's own outputs"
    pf = tomllib.loads((tmp_path / "cur" / "params.toml").read_text())
    assert "current_model" not in pf  # the FMU's outputs are the current model
    for name in ("k_t", "I_0", "mu_y", "I"):
        p = s["parameters"][name]
        assert p["status"] == "identified", (name, p)
        assert p["ci95"][0] < truth[name] < p["ci95"][1], (name, truth[name], p)


REAL_CUR = '''experiments = ["sandy_loam_09a.json", "ice_11.json"]
[parameters]
mu_y = {}
k_t = { min = 0.5, max = 10.0, start = 3.2 }
I_0 = { min = 0.0, max = 8.0, start = 1.5 }
[objective]
yaw_rate = 1.0
currents = 1.0
[fixed]
gear_ratio = 1.0
eta_gear = 0.8
R_a = 0.3
tau_c = 0.0
b_v = 0.0
[fit]
starts = 1
max_nfev = 15
'''


def test_on_the_shipped_runs_the_currents_are_the_fmus_own(real, fmu_path):
    """The objective's currents through the FMU's current outputs (the Husky drivetrain of
    tvharness/borealtc.py, its logs read as magnitudes): no fitted current model, and the fit
    lowers the current residuals from the drivetrain's guesses."""
    if not _has_currents(fmu_path):
        pytest.skip("SKIPPED: the FMU has no current outputs (current_L, current_R) yet: issue 16 item 1")
    for stem in ("sandy_loam_09a", "ice_11"):
        p = real / f"{stem}.json"
        m = json.loads(p.read_text())
        m["currents"]["sense"] = "magnitude"   # what import borealtc now writes
        p.write_text(json.dumps(m))
    (real / "cur.toml").write_text(REAL_CUR.replace('"sandy_loam_09a.json", "ice_11.json"', '"sandy_loam_09a.json"'))
    r = tv("calibrate", "cur.toml", "--fmu", fmu_path, "--out", "cur", "--no-progress", "--workers", "2", cwd=real)
    no_traceback(r)
    assert r.returncode in (0, 1), r.stderr
    s = json.loads((real / "cur" / "summary.json").read_text())
    pf = tomllib.loads((real / "cur" / "params.toml").read_text())
    assert "current_model" not in pf and s["targets"]["current_model"] == "the FMU's own outputs"
    assert s["current_model"] is None
    assert s["cost"] < s["cost_at_start"]  # from the drivetrain's guesses (k_t 3.2 N m/A, I_0 1.5 A)
    sc = s["scores"][s["training"][0]]
    assert math.isfinite(sc["FMU calibrated"]["rmse_current"]) and sc["FMU calibrated"]["rmse_current"] < 5.0
    assert {"k_t", "I_0"} <= set(pf["fitted"]) and pf["fitted"]["k_t"]["prior"].startswith("lognormal, median 3.2")
