"""The calibration's statistics without an FMU: priors, the profile likelihood, identifiability,
the likelihood's scale, on problems whose answer is known in closed form (a linear model: its
profile is exactly quadratic, so the profile interval must equal the Wald interval), and the
priors table and the definition's [priors] and [terrains] (bad ones refused by name).

Cost: under a second (no FMU, no subprocess)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from tvharness.calibrate import priors as pri
from tvharness.calibrate.identify import assess
from tvharness.calibrate.problem import Problem, Var
from tvharness.calibrate.stats import HALF_CHI2_95, inflation, noise_weight, profiles, wald
from tvharness.errors import InputError

N = 400
T = np.arange(N) * 0.1


class LinearRuns:
    """A stand-in evaluator: 'yaw_rate' = x1 * p1 + x2 * p2 + 0 * p3 on a fixed grid."""

    def __init__(self, x1, x2):
        self.x1, self.x2 = x1, x2
        self.n_sims = self.n_failed = 0

    def run(self, tasks):
        out = []
        for _, p, _ in tasks:
            self.n_sims += 1
            out.append({"yaw_rate": self.x1 * p["p1"] + self.x2 * p["p2"] + 0.0 * p["p3"]})
        return out


def linear_problem(noise, rng, priors=None, bounds1=(-10.0, 10.0), lam=1.0):
    x1 = np.sin(T / 3.0)
    x2 = np.cos(T / 5.0) + 0.3 * x1
    truth = {"p1": 0.7, "p2": -0.4}
    y = x1 * truth["p1"] + x2 * truth["p2"] + noise
    run = SimpleNamespace(name="r", t=T, meas={"yaw_rate": y}, params={})
    spec = SimpleNamespace(objective={"yaw_rate": 1.0}, loss="linear", f_scale=1.0, fixed={}, max_nfev=50,
                           prior_weight="estimate")
    priors = priors or {}
    s1 = 0.0 if bounds1[0] < 0 < bounds1[1] else 0.5 * (bounds1[0] + bounds1[1])
    vs = [Var("p1", "p1", None, bounds1[0], bounds1[1], s1, False, priors.get("p1")),
          Var("p2", "p2", None, -10.0, 10.0, 0.0, False, priors.get("p2")),
          Var("p3", "p3", None, 0.1, 10.0, 1.0, True, priors.get("p3"))]
    return Problem(spec, [run], [0], LinearRuns(x1, x2), ("yaw_rate",), vs, lam=lam), truth


def fitted(problem):
    """The exact optimum (tolerances far below the calibration's, so that the profile rises from it)."""
    from scipy.optimize import least_squares
    r = least_squares(problem.fun, problem.z0, jac=problem.jac, bounds=(problem.zlo, problem.zhi), method="trf",
                      xtol=1e-14, ftol=1e-14, gtol=1e-14, loss=problem.loss())
    return problem.best.z if problem.best.cost <= problem.robust_cost(r.fun) else r.x


def test_the_profile_of_a_linear_model_is_its_wald_interval():
    rng = np.random.default_rng(1)
    P, truth = linear_problem(rng.normal(0, 0.02, N), rng)
    z = fitted(P)
    res, J = P.fun(z), P.jac(z)
    lam = noise_weight(P, res)["lambda"]
    st = wald(P, z, res, J, lam, 1.0)
    prof = profiles(P, z, res, J, lam)
    for j, k in enumerate(("p1", "p2")):
        lo, hi, how_lo, how_hi = prof[k]["post"]
        wl, wh = st["wald_ci95"][j]
        assert (how_lo, how_hi) == ("profile", "profile")
        assert lo == pytest.approx(wl, abs=1e-3 * (wh - wl)) and hi == pytest.approx(wh, abs=1e-3 * (wh - wl))
        assert lo < truth[k] < hi  # and it covers the truth (seeded)
    # p3 has no effect: its profile is flat, its interval from the data alone is its bounds
    lo, hi, a, b = prof["p3"]["data"]
    assert (lo, hi, a, b) == (pytest.approx(0.1), pytest.approx(10.0), "bound", "bound")


def test_the_interval_is_clipped_to_the_bounds():
    rng = np.random.default_rng(2)
    P, _ = linear_problem(rng.normal(0, 0.02, N), rng, bounds1=(0.698, 10.0))  # 0.002 below the truth, 0.7: inside its +-0.003
    z = fitted(P)
    res, J = P.fun(z), P.jac(z)
    prof = profiles(P, z, res, J, noise_weight(P, res)["lambda"])
    lo, hi, how_lo, how_hi = prof["p1"]["post"]
    assert lo == pytest.approx(0.698) and how_lo == "bound" and how_hi == "profile" and hi > 0.7


def test_an_unidentified_parameter_is_fixed_at_its_prior_median_and_the_others_keep_theirs():
    rng = np.random.default_rng(3)
    p3 = pri.Prior("p3", "lognormal", 2.0, 1.5, "test")
    P, truth = linear_problem(rng.normal(0, 0.02, N), rng, priors={"p3": p3})
    z = fitted(P)
    # the prior weighed with the data's noise level (what identify.reweight does), then the optimum again
    P.lam = noise_weight(P, P.fun(z))["lambda"]
    P._last = (None, None)
    z = fitted(P)
    st, acc = assess(P, z)
    assert acc["p1"]["identified"] and acc["p2"]["identified"]
    assert not acc["p3"]["identified"] and acc["p3"]["data_ratio"] == pytest.approx(100.0)
    # with the prior, p3's posterior interval is its prior's (x/÷ 1.5: within x/÷ 3), yet it is not identified
    lo, hi = acc["p3"]["ci95"]
    assert lo == pytest.approx(2.0 / 1.5, rel=0.02) and hi == pytest.approx(2.0 * 1.5, rel=0.02)
    from tvharness.calibrate.fit import FitResult
    from tvharness.calibrate.identify import refine
    fit = FitResult(P.names, P.theta(z), {}, {}, P.robust_cost(P.fun(z)), math.nan, "converged", "", z=z)
    out = refine(P, fit)
    assert out.status() == "identified 2 of 3"
    assert out.params["p3"]["value"] == 2.0 and out.params["p3"]["fixed_at"] == "its prior median"
    assert [v.key for v in out.problem.vars] == ["p1", "p2"] and out.problem.const[0] == {"p3": 2.0}
    assert out.params["p1"]["value"] == pytest.approx(truth["p1"], abs=0.01)


def test_the_prior_weighs_against_the_data_with_the_estimated_noise_level():
    """MAP of a linear model with a normal prior: the closed form (data precision / lambda + prior
    precision) is what the fit finds once lambda = s^2 tau is estimated and the fit redone."""
    rng = np.random.default_rng(4)
    prior = pri.Prior("p1", "normal", 0.5, 0.01, "test")  # a tight prior, 0.2 below the truth
    P, truth = linear_problem(rng.normal(0, 0.05, N), rng, priors={"p1": prior})
    from tvharness.calibrate.fit import local_fit
    from tvharness.calibrate.identify import reweight
    f = local_fit(P, P.z0, 50)
    f, acc = reweight(P, f, "estimate")
    assert acc["refit"] is True or acc["predicted_gain"] < 0.1 * acc["used"]
    lam = P.lam
    # closed form: minimise |A p - y|^2 / (2 lam) * (1/scale^2) + (p1 - 0.5)^2 / (2 sd^2) over p1, p2
    run = P.train[0]
    A = np.column_stack([P.ev.x1, P.ev.x2]) / 0.1
    y = run.meas["yaw_rate"] / 0.1
    H = A.T @ A / lam + np.diag([1 / prior.spread ** 2, 0.0])
    g = A.T @ y / lam + np.array([0.5 / prior.spread ** 2, 0.0])
    exact = np.linalg.solve(H, g)
    th = P.theta(f.z)
    assert th["p1"] == pytest.approx(exact[0], abs=2e-3) and th["p2"] == pytest.approx(exact[1], abs=2e-3)
    # the prior pulls p1 0.2 off the truth, so the residuals are mostly misfit, not noise: lambda (their
    # mean square times their autocorrelation) is far above the noise's (0.05 / 0.1)^2 = 0.25
    assert lam == acc["estimated"] > 1.0


def test_inflation_of_autocorrelated_residuals():
    """AR(1) residuals with correlation rho: the integrated autocorrelation (1 + rho) / (1 - rho)."""
    rng = np.random.default_rng(5)
    rho = 0.8
    e = np.empty(20000)
    e[0] = 0
    for i in range(1, len(e)):
        e[i] = rho * e[i - 1] + rng.normal()
    P = SimpleNamespace(segments=lambda: [(0, "yaw_rate", slice(0, len(e)))])
    assert inflation(P, e) == pytest.approx((1 + rho) / (1 - rho), rel=0.15)


# --- priors -----------------------------------------------------------------------------------

def test_a_lognormal_prior_puts_its_factor_at_1_96_sigma():
    p = pri.Prior("mu_y", "lognormal", 0.5, 2.0, "s")
    assert p.residual(0.5) == 0 and p.residual(1.0) == pytest.approx(1.959964) and p.residual(0.25) == pytest.approx(-1.959964)
    assert p.interval95() == (0.25, 1.0)
    q = pri.Prior("m", "normal", 50.0, 5.0, "s")
    assert q.residual(59.8) == pytest.approx(1.96)


def test_the_shipped_table_gives_every_entry_a_source_and_the_husky_its_geometry():
    t = pri.load_table()
    key, husky = t.vehicle_priors("Clearpath Husky A200 (skid-steer)")
    assert key == "husky_a200"
    assert husky["I"].median == 5.95 and (husky["I"].lo, husky["I"].hi) == (2.975, 11.9)
    assert husky["m"].center == 50.0
    for terrain in ("asphalt", "flooring", "ice", "snow", "sandy_loam"):
        got = t.terrain_priors(terrain.upper())
        assert {"mu_y", "phi", "mu_x", "k", "k_y"} <= set(got), terrain
    for _, (_, entries) in t.vehicles.items():
        assert all(p.source.strip() for p in entries.values())
    for entries in t.terrains.values():
        assert all(p.source.strip() for p in entries.values())
    # ice is slipperier than asphalt (the issue: mu_y 0.8 on ice was not physical)
    assert t.terrain_priors("ice")["mu_y"].median < t.terrain_priors("asphalt")["mu_y"].median


def test_the_definition_overrides_the_table_and_none_removes_an_entry():
    t = pri.load_table()
    mine = {"mu_y": pri.Prior("mu_y", "lognormal", 0.3, 1.2, "mine", origin="definition"), "k": None}
    got = pri.resolve(["mu_y", "k", "I", "phi"], t, "Husky A200", "ice", [mine])
    assert got["mu_y"].source == "mine" and got["k"] is None
    assert got["I"].origin == "vehicle husky_a200" and got["phi"].origin == "terrain ice"
    assert pri.resolve(["I"], None, "Husky A200", "ice", [])["I"] is None  # defaults = false


@pytest.mark.parametrize("entry, message", [
    ({"median": 0.5, "factor": 2.0}, "give its source"),
    ({"median": 0.5, "factor": 1.0, "source": "s"}, "must be > 1"),
    ({"median": -1, "factor": 2.0, "source": "s"}, "must be > 0"),
    ({"mean": 1.0, "source": "s"}, "needs both mean and sd"),
    ({"median": 1.0, "factor": 2.0, "sd": 1.0, "source": "s"}, "either median and factor"),
    ({"median": 1.0, "factor": 2.0, "source": "s", "min": 2.0}, "excludes the prior's centre"),
    ({"median": 1.0, "factr": 2.0, "source": "s"}, "unknown key 'factr'"),
    ("wide", "a prior is"),
])
def test_bad_prior_entries_are_refused_by_name(entry, message):
    with pytest.raises(InputError, match=message):
        pri.parse_entry("mu_y", entry, "[priors]", "definition")


# --- the FMU's own currents -------------------------------------------------------------------

def test_the_fmus_current_outputs_are_the_current_model_as_the_log_senses_them():
    """With outputs current_L/current_R the residuals are those outputs (no fitted a0 + a1 |F_T|),
    read as the run's currents.sense says (here 'motoring': 0 while the motor brakes)."""
    from tvharness.calibrate.data import CalRun
    from tvharness.calibrate.problem import signal_error

    t = np.arange(50) * 0.1
    wl = np.where(t < 2.5, 5.0, -5.0)   # the left sprocket reverses half-way
    run = CalRun("r", None, "", t, wl, np.full_like(t, 5.0), "linear", 0.165, {}, t,
                 {"current_L": np.full_like(t, 3.0), "current_R": np.full_like(t, 3.0)}, current_sense="motoring")
    sim = {"current_L": np.full_like(t, 4.0), "current_R": np.full_like(t, -4.0), "F_TL": np.ones_like(t),
           "F_TR": np.ones_like(t)}
    e = signal_error(run, sim, "currents", current_model=(100.0, 100.0))  # the linear model is not used
    left, right = e[:50], e[50:]
    # left: +4 A while motoring forward (omega > 0), then 4 A against omega < 0: braking, read as 0
    assert np.allclose(left[t < 2.45], 1.0) and np.allclose(left[t > 2.55], -3.0)
    assert np.allclose(right, -3.0)  # -4 A at omega > 0: braking throughout
    run.current_sense = "signed"
    assert np.allclose(signal_error(run, sim, "currents")[50:], -7.0)


def test_the_default_objective_fits_the_currents_when_the_fmu_computes_them(tmp_path):
    from tvharness.calibrate.spec import DEFAULT_FREE, complete_defaults, load_spec

    p = tmp_path / "d.toml"
    p.write_text('experiments = ["a.json"]\n')
    spec = load_spec(p)
    complete_defaults(spec, {"yaw_rate", "currents"}, fmu_outputs=("yaw_rate", "current_L", "current_R"),
                      fmu_parameters=("mu_x", "k_t", "I_0"))
    assert spec.objective == {"yaw_rate": 1.0, "currents": 0.03}
    assert spec.names() == list(DEFAULT_FREE) + ["mu_x", "k_t", "I_0"]
    spec = load_spec(p)
    complete_defaults(spec, {"yaw_rate", "currents"}, fmu_outputs=("yaw_rate", "F_TL", "F_TR"))
    assert spec.objective == {"yaw_rate": 1.0}  # an FMU without current outputs: today's default
    spec = load_spec(p)
    complete_defaults(spec, {"yaw_rate"}, fmu_outputs=("current_L", "current_R"))
    assert spec.objective == {"yaw_rate": 1.0}  # runs without currents


def test_a_terrain_parameters_profile_reoptimises_its_terrain_and_a_shared_ones_everything():
    from tvharness.calibrate.stats import nuisance

    vs = [Var("mu_y@a", "mu_y", 0, 0.1, 1, 0.5, True), Var("mu_y@b", "mu_y", 1, 0.1, 1, 0.5, True),
          Var("I", "I", None, 1, 10, 5, True), Var("k@a", "k", 0, 0.01, 1, 0.1, True),
          Var("offset:r0", "", None, -1, 1, 0, False, run=0), Var("offset:r1", "", None, -1, 1, 0, False, run=1)]
    P = SimpleNamespace(vars=vs, n_groups=2, groups=[0, 1])
    assert list(nuisance(P, 0)) == [3, 4]            # mu_y@a: terrain a's k and its run's offset
    assert list(nuisance(P, 1)) == [5]               # mu_y@b: terrain b's run's offset
    assert list(nuisance(P, 2)) == [0, 1, 3, 4, 5]   # I (shared): everything else
