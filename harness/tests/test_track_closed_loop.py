"""tvharness track, issue 16 item 7: polyline paths, the kinematic prediction model, noise and
latency, pure pursuit's speed-scaled lookahead, the MPC's nonlinear rollout and its probe,
``--controller-model``, ``--speeds``, ``track-study`` and their bad inputs."""
import json
import math

import numpy as np
import pytest

from tvharness import cli
from tvharness.track import KinematicSpec, track
from tvharness.track.kinematic import KinematicModel
from tvharness.track.loop import run_closed_loop
from tvharness.track.mpc import Mpc, choose_substeps, one_step
from tvharness.track.paths import DS, PathError, load_path, parse_path
from tvharness.track.plant import Capability, Disturbance, probe
from tvharness.track.purepursuit import PurePursuit
from tvharness.track.tuning import mpc_tuning, pp_tuning
from tvh_helpers import built_fmu
from tvh_track_standin import StandInModel, StandInPlant

#: a Husky on ice as `make calibrate` fitted it on 2026-12-18 (test inputs, rounded; not results)
HUSKY_ICE = {"lateral_law": 1, "m": 50.0, "r": 0.165, "b": 0.2775, "l": 0.256, "A": 0.05, "I": 19.7,
             "k": 0.0139, "k_y": 0.008, "mu_x": 0.02, "mu_y": 1.54, "phi": 0.636}
HUSKY_LIMITS = "[limits]\nomega_min = -12.0\nomega_max = 12.0\nrate_max = 30.0\n"


@pytest.fixture(scope="module")
def fmu():
    return str(built_fmu())


def spec(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


# -- polyline paths -----------------------------------------------------------------

def test_polyline_straights_joined_by_arcs_of_the_given_radii():
    p = parse_path({"kind": "polyline", "points": [[0, 0], [3, 0], [3, 3], [0, 3]], "radius": [1.0, 0.5]})
    # two 90-degree corners: each arc cuts R tan(45) = R from both of its segments and adds R pi/2
    assert p.length == pytest.approx(9.0 - 2 * 1.0 - 2 * 0.5 + (1.0 + 0.5) * math.pi / 2, rel=1e-9)
    n = int(round(p.length / DS))
    k = p.kappa[:n]
    assert np.isclose(k, 1.0).sum() * DS == pytest.approx(math.pi / 2, abs=3 * DS)   # radius 1 m, left
    assert np.isclose(k, 2.0).sum() * DS == pytest.approx(math.pi / 4, abs=3 * DS)   # radius 0.5 m, left
    # the first arc starts where the first straight ends (3 - R), tangentially; the end point and heading
    assert p.kappa[int(round(1.95 / DS))] == 0.0 and p.kappa[int(round(2.05 / DS))] == pytest.approx(1.0)
    assert np.allclose(p.xy[n], [0.0, 3.0], atol=2e-3) and p.theta[n] == pytest.approx(math.pi, abs=1e-6)
    assert np.max(np.abs(np.diff(p.theta[:n]))) < 2.0 * DS + 1e-9  # the heading is continuous
    steps = np.hypot(*np.diff(p.xy[:n], axis=0).T)
    assert np.allclose(steps, DS, rtol=1e-3)  # sampled uniformly in arc length
    right = parse_path({"kind": "polyline", "points": [[0, 0], [2, 0], [2, -2]], "radius": 0.5})
    assert right.kappa[:int(right.length / DS)].min() == pytest.approx(-2.0)


@pytest.mark.parametrize("extra,message", [
    ({}, "needs 'radius'"),
    ({"radius": [0.5]}, "'radius' lists 1 value(s); the polyline has 2 corner(s)"),
    ({"radius": 0}, "'radius' = 0 is outside"),
    ({"radius": [0.5, "big"]}, "'radius[1]' must be a number"),
    ({"radius": 2.0}, "segment 0 (points 0 to 1) is 1 m long, but the arcs of its corners need 2 m"),
    ({"radius": [0.4, 0.7]}, "segment 1 (points 1 to 2) is 1 m long, but the arcs of its corners need 1.1 m"),
])
def test_polyline_errors(extra, message):
    with pytest.raises(PathError) as e:
        parse_path({"kind": "polyline", "points": [[0, 0], [1, 0], [1, 1], [2, 1]], **extra}, where="pl.toml")
    assert message in str(e.value) and "pl.toml" in str(e.value)


def test_polyline_reversal_and_points():
    with pytest.raises(PathError, match="turns by 180.0 deg"):
        parse_path({"kind": "polyline", "points": [[0, 0], [1, 0], [0, 0]], "radius": 0.1})
    with pytest.raises(PathError, match="are the same point"):
        parse_path({"kind": "polyline", "points": [[0, 0], [1, 0], [1, 0], [2, 0]], "radius": 0.1})
    line = parse_path({"kind": "polyline", "points": [[0, 0], [2, 0]]})  # no corner: no radius needed
    assert line.length == pytest.approx(2.0)


def test_the_shipped_husky_paths():
    from tvh_helpers import REPO
    c = load_path(REPO / "paths" / "husky" / "corners.toml")
    assert c.kind == "polyline" and c.max_curvature() == pytest.approx(2.0)  # its tightest corner: 0.5 m
    s = load_path(REPO / "paths" / "husky" / "slalom.toml")
    assert s.kind == "waypoints" and 1.0 < s.max_curvature() < 2.0
    assert c.limits["omega_max"] == 12.0 and s.limits["rate_max"] == 30.0


# -- the kinematic prediction model ---------------------------------------------------

def test_kinematic_model_is_the_differential_drive_of_B_eff():
    m = KinematicModel(0.165, 0.9, k_u=0.98)
    x = np.array([0.3, -0.2, 0.4, 0.5, 0.01, 0.3])
    w = np.array([3.0, 4.5])
    f, A, B, _, _ = m.jacobians(x, w)
    assert np.allclose(f, m.derivatives(x, w), rtol=1e-12, atol=0)
    # the Jacobians against central differences of f
    for j in range(6):
        d = np.zeros(6)
        d[j] = 1e-6
        assert np.allclose(A[:, j], (m.derivatives(x + d, w) - m.derivatives(x - d, w)) / 2e-6, atol=1e-4)
    for j in range(2):
        d = np.zeros(2)
        d[j] = 1e-6
        assert np.allclose(B[:, j], (m.derivatives(x, w + d) - m.derivatives(x, w - d)) / 2e-6, atol=1e-3)
    # the velocities it settles to: u = k_u (v_L + v_R) / 2, v = 0, r = (v_R - v_L) / B_eff
    xs = x.copy()
    for _ in range(200):
        xs = one_step(m, xs, w, w, 1e-3, 1)
    assert xs[3] == pytest.approx(0.98 * 0.165 * 7.5 / 2, rel=1e-6)
    assert xs[5] == pytest.approx(0.165 * 1.5 / 0.9, rel=1e-6) and abs(xs[4]) < 1e-9
    with pytest.raises(ValueError):
        KinematicModel(0.165, 0.0)


def test_kinematic_spec_sources():
    cap = Capability(0.5, 0.165, 0.2775, 3.0, 0.99, 0.74, 5.0, 1.9)
    assert KinematicSpec(0.87, "cal").model(cap).B_eff == 0.87
    pl = KinematicSpec(None, "plant").model(cap)
    assert pl.B_eff == pytest.approx(2 * 0.2775 / 0.74) and pl.k_u == 0.99
    uni = KinematicSpec().model(cap)
    assert uni.B_eff == pytest.approx(0.555) and uni.k_u == 1.0


# -- noise and latency ------------------------------------------------------------------

class Recorder:
    """A controller that commands a known sequence and records what it saw."""
    name, label, pred = "rec", "recorder", None

    def __init__(self, seq):
        self.seq, self.k, self.seen = seq, 0, []

    def reset(self, x0, w_prev):
        self.k = 0

    def __call__(self, y):
        self.seen.append(np.array(y))
        w = self.seq[min(self.k, len(self.seq) - 1)]
        self.k += 1
        return np.array(w, float), {"status": "", "iter": 0, "fallback": "", "t_total": 0.0, "t_ref": 0.0,
                                    "t_lin": 0.0, "t_disc": 0.0, "t_build": 0.0, "t_qp": 0.0}


class LoggingPlant(StandInPlant):
    def reset(self, pose, speed, u0, t_stop):
        self.applied = []
        return super().reset(pose, speed, u0, t_stop)

    def step(self, w, dt):
        self.applied.append(np.array(w))
        return super().step(w, dt)


def test_latency_delays_the_inputs_by_whole_periods_and_noise_is_seeded():
    m = StandInModel()
    p = parse_path({"kind": "line", "length": 0.2})
    cap = m.capability(p.speed)
    seq = [(4.0 + k, 4.0 - k) for k in range(30)]
    runs = {}
    for lat in (0, 2):
        plant = LoggingPlant(m)
        run_closed_loop(Recorder(seq), p, plant, cap, 0.1, disturbance=Disturbance({}, lat, 0))
        runs[lat] = np.array(plant.applied)
    w0 = [cap.omega_c, cap.omega_c]
    assert np.allclose(runs[2][:2], [w0, w0]) and np.array_equal(runs[2][2:], runs[0][:len(runs[2]) - 2])
    # noise: what the controller sees is the true state plus seeded Gaussian noise; the errors are true
    seen = {}
    for seed in (1, 1, 2):
        plant, rec = StandInPlant(m), Recorder([(4.0, 4.0)])
        run = run_closed_loop(rec, p, plant, cap, 0.1, disturbance=Disturbance({"position": 0.01, "yaw_rate": 0.1},
                                                                               0, seed))
        seen.setdefault(seed, []).append((np.array(rec.seen), run))
    (a, ra), (b, _) = seen[1]
    assert np.array_equal(a, b) and not np.array_equal(a, seen[2][0][0])
    noise = a - ra.y  # the run logs the true state
    assert 0.005 < noise[:, 0].std() < 0.02 and 0.05 < noise[:, 5].std() < 0.2 and np.all(noise[:, 2] == 0)
    with pytest.raises(ValueError):
        Disturbance({"colour": 1.0})
    with pytest.raises(ValueError):
        Disturbance({}, -1)
    assert Disturbance({"heading": 0.01}, 1, 3).describe() == "heading noise sigma 0.01 rad, input latency 1 period(s) (seed 3)"


# -- pure pursuit's lookahead -----------------------------------------------------------

def test_pure_pursuit_lookahead_scales_with_speed():
    p = parse_path({"kind": "line", "length": 5.0})
    cap = Capability(0.5, 0.165, 0.2775, 3.0, 1.0, 0.8, 5.0, 1.9)
    pp = PurePursuit(p, cap, pp_tuning({"lookahead": 0.2, "lookahead_gain": 0.6}))
    for u, L in ((0.1, 0.2), (0.5, 0.3), (1.0, 0.6)):
        pp.reset(None, None)
        _, info = pp(np.array([0.0, 0.05, 0.0, u, 0.0, 0.0]))
        assert info["lookahead"] == pytest.approx(L)
    fixed = PurePursuit(p, cap, pp_tuning({"lookahead": 0.2}))
    assert fixed(np.array([0.0, 0.05, 0.0, 1.0, 0.0, 0.0]))[1]["lookahead"] == 0.2  # the default: no scaling


# -- the nonlinear rollout and its probe (stand-ins) --------------------------------------

class SaturatingStandIn(StandInModel):
    """The stand-in with a yaw rate that saturates in the track-speed difference (as traction does):
    where the linearised rollout's one-step predictions of an input step are poor."""

    r_max = 0.3

    def f(self, x, w):
        out = super().f(x, w)
        g = self.k_r * self.r_s / (2 * self.b)
        out[5] = (self.r_max * math.tanh(g * (w[1] - w[0]) / self.r_max) - x[5]) / self.tau_r
        return out

    def jac(self, x, w):
        A, B = super().jac(x, w)
        g = self.k_r * self.r_s / (2 * self.b)
        s = 1 - math.tanh(g * (w[1] - w[0]) / self.r_max) ** 2
        B[5, 0], B[5, 1] = -g * s / self.tau_r, g * s / self.tau_r
        return A, B


def test_ros2_rollout_and_the_probe_choose_the_better_prediction():
    m = SaturatingStandIn(tau_r=0.1)
    plant = StandInPlant(m)
    cap = m.capability(0.1)
    Y, W = probe(plant, cap, {"omega_min": -8.0, "omega_max": 8.0, "rate_max": 20.0}, 0.1)
    assert len(Y) == len(W) == 13 and np.ptp(W[:, 1] - W[:, 0]) > 5.0  # it steered both ways
    # ROS2 sub-steps predict the plant (RK4 at 1 ms) far better than the linearisation at the input before
    err = {s: max(np.max(np.abs(one_step(m, Y[k], W[k], W[k + 1], 0.1, s) - Y[k + 1])) for k in range(12))
           for s in (0, 4, 8)}
    assert err[8] < err[4] < 0.2 * err[0], err
    best, scores = choose_substeps(m, Y, W, 0.1)
    assert best == 8 and scores[8] < scores[0]
    # on the stand-in without saturation both are as good (within 1 %): the cheaper, linearised, wins
    lin = StandInModel()
    Y2, W2 = probe(StandInPlant(lin), lin.capability(0.1), {"omega_min": -8.0, "omega_max": 8.0,
                                                            "rate_max": 20.0}, 0.1)
    assert choose_substeps(lin, Y2, W2, 0.1)[0] == 0


def test_mpc_with_the_nonlinear_rollout_tracks_an_exact_model():
    m = SaturatingStandIn()
    m.r_max = 0.6  # twice the figure-eight's largest yaw rate: saturating, not saturated
    p = parse_path({"kind": "figure_eight", "size": 1.0, "laps": 0.3,
                    "limits": {"omega_min": 0.0, "omega_max": 6.0, "rate_max": 10.0}})
    cap = m.capability(p.speed)
    res = {}
    for s in (0, 4):
        run = run_closed_loop(Mpc(m, p, cap, mpc_tuning({"substeps": s})), p, StandInPlant(m), cap, 0.1)
        res[s] = run.metrics()
        assert res[s]["finished"] and res[s]["qp_failures"] == 0
        assert run.w.min() >= 0.0 and run.w.max() <= 6.0
    assert res[4]["rmse_lateral"] < 2e-4 and res[4]["rmse_lateral"] <= 1.05 * res[0]["rmse_lateral"]
    # with the rollout through the model itself, the plan's first predicted state comes true
    mpc = Mpc(m, p, cap, mpc_tuning({"substeps": 4}))
    plant = StandInPlant(m)
    y = plant.reset(p.start_pose(), p.speed, [cap.omega_c] * 2, 10.0)
    mpc.reset(y, [cap.omega_c] * 2)
    for _ in range(5):
        w, _ = mpc(y)
        pred = mpc.pred[1]
        y = plant.step(w, 0.1)
        assert np.max(np.abs(pred - y)) < 5e-5


# -- with the FMU -----------------------------------------------------------------------

def test_husky_corner_mpc_on_the_fmu_beats_the_kinematic_mpc(fmu, tmp_path):
    p = spec(tmp_path, "kind = \"polyline\"\npoints = [[0, 0], [1.5, 0], [1.5, 1.5]]\nradius = 0.5\n"
             "speed = 0.6\n" + HUSKY_LIMITS, "corner.toml")
    res = track([p], fmu, ("mpc", "pp"), HUSKY_ICE, models=("fmu", "kinematic"),
                kinematic=KinematicSpec(None, "plant"), pp_over={"lookahead": 0.25, "lookahead_gain": 0.3})
    _, runs, cap = res["corner"]
    m = {r.controller: r.metrics() for r in runs}
    t = {r.controller: r.tuning for r in runs}
    assert [r.controller for r in runs] == ["mpc", "mpc_kin", "pp"] and all(x["finished"] for x in m.values())
    assert t["mpc"]["substeps"] == 8 and t["mpc_kin"]["substeps"] == 8  # the probe: the nonlinear rollout, both
    assert t["mpc_kin"]["B_eff"] == pytest.approx(2 * 0.2775 / cap.yaw_ratio)
    assert m["mpc"]["rmse_lateral"] < 0.7 * m["mpc_kin"]["rmse_lateral"], (m["mpc"], m["mpc_kin"])
    assert m["mpc"]["max_lateral"] < 0.01


def test_command_controller_models_speeds_noise_latency(fmu, tmp_path, capsys):
    p = spec(tmp_path, "kind = \"polyline\"\npoints = [[0, 0], [0.3, 0], [0.3, 0.3]]\nradius = 0.15\n", "pl.toml")
    pf = spec(tmp_path, 'format = "tvharness-params/1"\n\n[parameters]\nmu_y = 0.55\n\n[baselines]\nB_eff = 0.25\n',
              "params.toml")
    out = tmp_path / "out"
    args = ["track", str(p), "--fmu", fmu, "--out", str(out), "--params", str(pf), "--controller-model",
            "fmu,kinematic", "--speeds", "0.05,0.1", "--mpc", "delay=1", "--noise", "position=0.0005", "--latency", "1",
            "--seed", "7"]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "pl@0.05:" in text and "pl@0.1:" in text and "LTV MPC, kinematic (OSQP)" in text
    s = json.loads((out / "summary.json").read_text())
    assert set(s["paths"]) == {"pl@0.05", "pl@0.1"} and s["controller_models"] == ["fmu", "kinematic"]
    assert s["paths"]["pl@0.1"]["speed"] == 0.1 and s["paths"]["pl@0.05"]["capability"]["speed"] == 0.05
    assert [r["controller"] for r in s["paths"]["pl@0.1"]["runs"]] == ["mpc", "mpc_kin", "pp"]
    kin = s["tuning"]["pl@0.1"]["mpc_kin"]
    assert kin["delay"] == 1 and s["tuning"]["pl@0.1"]["mpc"]["delay"] == 1
    assert kin["B_eff"] == 0.25 and "params.toml's [baselines]" in kin["kinematic"]
    assert s["tuning"]["pl@0.1"]["mpc"]["substeps"] == 0  # the paper's vehicle: the probe keeps it linearised
    assert "position noise sigma 0.0005 m, input latency 1 period(s) (seed 7)" in s["disturbance"]
    md = (out / "report.md").read_text()
    assert "prediction model: B_eff = 0.25 m" in md and "input latency 1 period(s)" in md
    assert {"pl@0.1_mpc_kin.csv", "pl@0.1.png"} <= {f.name for f in out.iterdir()}
    # the same seed: the same runs, bit for bit (time, state, inputs, progress, error; not the timings)
    def states(f):
        return [r.split(",")[:11] for r in (out / f).read_text().splitlines()]

    first = {f: states(f) for f in ("pl@0.1_mpc.csv", "pl@0.1_mpc_kin.csv", "pl@0.1_pp.csv")}
    assert cli.main(args) == 0
    assert all(states(f) == v for f, v in first.items())
    assert cli.main(args[:-1] + ["8"]) == 0  # another seed, other noise: another run
    assert states("pl@0.1_pp.csv") != first["pl@0.1_pp.csv"]
    # --b-eff plant: the plant's own steady state
    assert cli.main(args[:-8] + ["--controllers", "mpc", "--b-eff", "plant", "--speeds", "0.1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    cap = s["paths"]["pl@0.1"]["capability"]
    assert s["tuning"]["pl@0.1"]["mpc_kin"]["B_eff"] == pytest.approx(2 * cap["b"] / cap["yaw_ratio"])


@pytest.mark.parametrize("args,message", [
    (["--controller-model", "dynamic"], "--controller-model 'dynamic': give fmu, kinematic or fmu,kinematic"),
    (["--controller-model", "fmu,fmu"], "--controller-model 'fmu,fmu'"),
    (["--b-eff", "calibration"], "--b-eff calibration: give --params"),
    (["--b-eff", "-1"], "--b-eff -1: an effective track width in m"),
    (["--b-eff", "wide"], "B_eff = 'wide' is not a number"),
    (["--noise", "colour=1"], "--noise: no key 'colour'"),
    (["--noise", "position=-0.1"], "--noise: position = -0.1: a standard deviation is >= 0"),
    (["--latency", "1.5"], "--latency '1.5': a whole number"),
    (["--latency", "-1"], "--latency -1: outside [0, 1000]"),
    (["--seed", "x"], "--seed 'x': a whole number"),
    (["--speeds", "0"], "--speeds: 0 m/s is outside (0, 100]"),
    (["--speeds", "0.1,abc"], "--speeds: 'abc' is not a number"),
    (["--speeds", "0.1,0.1"], "--speeds: 0.1 is given twice"),
    (["--pp", "lookahead_gain=-1"], "'lookahead_gain' = -1.0 is outside"),
    (["--mpc", "substeps=2.5"], "'substeps' must be an integer"),
])
def test_bad_new_options_exit_2(fmu, tmp_path, capsys, args, message):
    from tvh_helpers import REPO
    out = tmp_path / "o"
    assert cli.main(["track", str(REPO / "paths" / "circle.toml"), "--fmu", fmu, "--out", str(out)] + args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not out.exists()


def test_the_kinematic_target_is_reported_at_1_m_s(fmu, tmp_path):
    from tvharness.track.report import targets
    p = spec(tmp_path, "kind = \"line\"\nlength = 1.5\nspeed = 1.0\n[start]\nlateral = 0.05\n" + HUSKY_LIMITS, "l.toml")
    res = track([p], fmu, ("mpc",), HUSKY_ICE, models=("fmu", "kinematic"), kinematic=KinematicSpec(None, "plant"))
    tg = [t for t in targets(res) if "kinematics" in t[0]]
    ms = {r.controller: r.metrics() for r in res["l"][1]}
    assert len(tg) == 1 and tg[0][1] == pytest.approx(ms["mpc"]["rmse_lateral"] / ms["mpc_kin"]["rmse_lateral"])
    assert tg[0][2] == 0.7


# -- track-study -------------------------------------------------------------------------

def test_track_study_writes_the_table_with_the_best_kinematic_candidate(fmu, tmp_path, capsys):
    p = spec(tmp_path, "kind = \"polyline\"\npoints = [[0, 0], [0.3, 0], [0.3, 0.3]]\nradius = 0.15\n", "pl.toml")
    pf = spec(tmp_path, 'format = "tvharness-params/1"\n\n[parameters]\nmu_y = 0.55\n\n[baselines]\nB_eff = 0.25\n',
              "params.toml")
    out = tmp_path / "study"
    assert cli.main(["track-study", str(p), "--fmu", fmu, "--plant", f"paper={pf}", "--speeds", "0.1",
                     "--b-eff", "calibration,plant,0.4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| paper | pl | 0.1 |" in text and "cells in" in text
    s = json.loads((out / "summary.json").read_text())
    (cell,) = s["cells"]
    cands = cell["kinematic_candidates"]
    assert [c["B_eff"] for c in cands] == [0.25, None, 0.4] and cands[1]["source"] == "plant"
    best = min(c["rmse_lateral"] for c in cands)
    assert cell["runs"]["mpc_kin"]["rmse_lateral"] == best
    assert cell["runs"]["mpc_kin_cal"]["rmse_lateral"] == cands[0]["rmse_lateral"]
    assert cell["ratio"] == pytest.approx(cell["runs"]["mpc"]["rmse_lateral"] / best)
    md = (out / "table.md").read_text()
    assert "## Lateral error: RMSE / max [mm]" in md and "0.4 m (grid)" in md and "rmse_vs_speed.png" in md
    assert (out / "rmse_vs_speed.png").stat().st_size > 10_000
    assert {"report.md", "pl@0.1.png", "pl@0.1_mpc_kin.csv"} <= {f.name for f in (out / "paper").iterdir()}


@pytest.mark.parametrize("plant,extra,message", [
    ("paper", [], "--plant 'paper': give NAME=PARAMS_FILE"),
    ("a b={pf}", [], "must be letters, digits"),
    ("x={missing}", [], "cannot read the parameter file"),
    ("x={nobl}", [], "has no [baselines] B_eff"),
    ("x={pf}", ["--b-eff", ""], "--b-eff: give at least one candidate"),
    ("x={pf}", ["--b-eff", "plant,plant"], "a candidate given twice"),
    ("x={pf}", ["--speeds", "-1"], "--speeds: -1 m/s is outside"),
])
def test_track_study_bad_inputs_exit_2(fmu, tmp_path, capsys, plant, extra, message):
    from tvh_helpers import REPO
    pf = spec(tmp_path, 'format = "tvharness-params/1"\n\n[parameters]\n\n[baselines]\nB_eff = 0.25\n', "pf.toml")
    nobl = spec(tmp_path, 'format = "tvharness-params/1"\n\n[parameters]\n', "nobl.toml")
    plant = plant.format(pf=pf, nobl=nobl, missing=tmp_path / "missing.toml")
    out = tmp_path / "o"
    assert cli.main(["track-study", str(REPO / "paths" / "circle.toml"), "--fmu", fmu, "--plant", plant,
                     "--out", str(out)] + extra) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not out.exists()


def test_mpc_delay_compensates_a_known_input_latency():
    m = StandInModel()
    p = parse_path({"kind": "figure_eight", "size": 1.0, "laps": 0.3,
                    "limits": {"omega_min": 0.0, "omega_max": 6.0, "rate_max": 10.0}})
    cap = m.capability(p.speed)
    rmse = {}
    for lat, delay in ((0, 0), (2, 2), (2, 0)):
        run = run_closed_loop(Mpc(m, p, cap, mpc_tuning({"delay": delay})), p, StandInPlant(m), cap, 0.1,
                              disturbance=Disturbance({}, lat, 0))
        assert run.metrics()["finished"]
        rmse[lat, delay] = run.metrics()["rmse_lateral"]
    # the exact model carried through the two inputs in flight: as good as without latency
    assert rmse[2, 2] < 2e-4 and rmse[2, 2] < 1.5 * rmse[0, 0] + 2e-5
    assert rmse[2, 0] > 1.3 * rmse[2, 2]  # uncompensated, the same latency costs
