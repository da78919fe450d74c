"""tvharness track: path specs, the MPC's QP logic (on a test-only stand-in model), the
closed loop with the FMU (plant: Co-Simulation; predictions: Model Exchange), the report,
and every bad-input class."""
import json
import math

import numpy as np
import pytest

from tvharness import cli
from tvharness.track.paths import DS, PathError, Projector, load_path, parse_path
from tvharness.runner import FmuRunner, Plan
from tvharness.track import track
from tvharness.track.loop import run_closed_loop
from tvharness.track.mpc import Mpc
from tvharness.track.tuning import mpc_tuning
from tvh_helpers import REPO, built_fmu
from tvh_track_standin import StandInModel, StandInPlant

PATHS = REPO / "paths"


@pytest.fixture(scope="module")
def fmu():
    return str(built_fmu())


def spec(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


# -- path specs --------------------------------------------------------------------

def test_the_shipped_paths_and_their_geometry():
    c = load_path(PATHS / "circle.toml")
    assert c.length == pytest.approx(math.pi, rel=1e-6)  # one lap, r = 0.5 m
    assert np.allclose(c.kappa[:int(c.length / DS)], 2.0, atol=1e-6)
    xy, th, _ = c.at(c.length / 2)
    assert np.allclose(xy, [0.0, 1.0], atol=1e-6) and th == pytest.approx(math.pi, abs=1e-6)
    f8 = load_path(PATHS / "figure_eight.toml")
    assert f8.length == pytest.approx(5.244115, rel=1e-5)  # the lemniscate of Bernoulli, a = 1
    assert f8.max_curvature() == pytest.approx(3.0, rel=1e-4)
    lc = load_path(PATHS / "lane_change.toml")
    n = int(lc.length / DS)
    assert lc.xy[n, 1] == pytest.approx(0.3, abs=1e-9) and lc.xy[0, 1] == 0.0
    ln = load_path(PATHS / "line_offset.toml")
    assert ln.start_pose() == pytest.approx((0.0, 0.05, 0.0))
    # past the end: a straight extension along the end tangent
    xy, th, ka = c.at(c.length + 0.5)
    assert np.allclose(xy, [0.5, 0.0], atol=1e-6) and ka == 0.0


def test_waypoints_csv_and_projector(tmp_path):
    f = tmp_path / "wp.csv"
    f.write_text("x,y\n0,0\n1,0\n2,0.5\n3,0.5\n")
    p = load_path(f)
    assert p.kind == "waypoints" and p.length > 3.0
    assert np.allclose(p.xy[0], [0, 0]) and np.allclose(p.at(p.length)[0], [3, 0.5], atol=1e-6)
    line = parse_path({"kind": "line", "length": 1.0})
    pr = Projector(line)
    s, e = pr(0.3, 0.02)
    assert s == pytest.approx(0.3) and e == pytest.approx(0.02)  # left of the path is positive
    assert pr(0.35, -0.01) == pytest.approx((0.35, -0.01))


@pytest.mark.parametrize("text,message", [
    ("kind = \n", "not valid TOML"),
    ("radius = 1\n", "no 'kind'"),
    ("kind = \"spiral\"\n", "unknown kind 'spiral'"),
    ("kind = \"circle\"\n", "kind 'circle' needs 'radius'"),
    ("kind = \"circle\"\nradius = -1\n", "'radius' = -1 is outside"),
    ("kind = \"circle\"\nradius = \"big\"\n", "'radius' must be a number"),
    ("kind = \"circle\"\nradius = 1\ncolour = 2\n", "unknown key 'colour'"),
    ("kind = \"circle\"\nradius = 1\ndirection = \"up\"\n", "'direction' must be"),
    ("kind = \"line\"\nspeed = 0\n", "'speed' = 0 is outside"),
    ("kind = \"line\"\n[limits]\nomega_min = 5\nomega_max = 1\n", "must be below omega_max"),
    ("kind = \"line\"\n[limits]\nrate_max = 0\n", "rate_max = 0 must be > 0"),
    ("kind = \"line\"\n[limits]\nomega = 1\n", "[limits] has no key 'omega'"),
    ("kind = \"line\"\n[mpc]\nhorizon = 2.5\n", "'horizon' must be an integer"),
    ("kind = \"line\"\n[mpc]\nhorizon = 1\n", "'horizon' = 1 is outside"),
    ("kind = \"line\"\n[pure_pursuit]\nlookahead = 0\n", "'lookahead' = 0 is outside"),
    ("kind = \"lane_change\"\noffset = 0\n", "'offset' must not be 0"),
    ("kind = \"waypoints\"\n", "needs exactly one of 'points'"),
    ("kind = \"waypoints\"\npoints = [[0, 0]]\n", "at least 2 points"),
    ("kind = \"waypoints\"\npoints = [[0, 0], [0, 0], [1, 1]]\n", "are the same point"),
    ("kind = \"waypoints\"\npoints = [[0, 0], [1]]\n", "list of [x, y] pairs"),
    ("kind = \"waypoints\"\nfile = \"missing.csv\"\n", "cannot read"),
    ("kind = \"line\"\nlength = 0.005\n", "must be at least"),
])
def test_a_spec_that_is_not_a_valid_path(tmp_path, text, message):
    with pytest.raises(PathError) as e:
        load_path(spec(tmp_path, text))
    assert message in str(e.value) and str(tmp_path) in str(e.value)


@pytest.mark.parametrize("name,text,message", [
    ("p.json", "{\"kind\": \"line\",}", "p.json:1:"),
    ("p.json", "[1, 2]", "must be a table"),
    ("p.csv", "x,y\n0,0\n1,abc\n", "p.csv:3:2: y = 'abc' is not a number"),
    ("p.csv", "a,b\n0,0\n", "must name the columns x and y"),
    ("p.csv", "", "no waypoints"),
    ("p.yaml", "kind: line", "unknown path spec type"),
])
def test_other_formats_bad(tmp_path, name, text, message):
    with pytest.raises(PathError) as e:
        load_path(spec(tmp_path, text, name))
    assert message in str(e.value)


# -- the MPC's QP logic on the test-only stand-in (no FMU) --------------------------

def test_mpc_with_an_exact_model_tracks_and_respects_bounds_and_rates():
    m = StandInModel()
    p = parse_path({"kind": "figure_eight", "size": 1.0, "laps": 0.3,
                    "limits": {"omega_min": 0.0, "omega_max": 6.0, "rate_max": 10.0}})
    cap = m.capability(p.speed)
    run = run_closed_loop(Mpc(m, p, cap, mpc_tuning({})), p, StandInPlant(m), cap, 0.1)
    mt = run.metrics()
    assert mt["finished"] and mt["qp_failures"] == 0
    assert mt["rmse_lateral"] < 2e-4 and mt["max_lateral"] < 1e-3
    assert run.w.min() >= 0.0 and run.w.max() <= 6.0
    assert np.abs(np.diff(run.w, axis=0)).max() <= 10.0 * 0.1 + 1e-9
    # the predictions are the model's: the plan's first predicted state is where the plant goes
    mpc = Mpc(m, p, cap, mpc_tuning({}))
    plant = StandInPlant(m)
    y = plant.reset(p.start_pose(), p.speed, [cap.omega_c] * 2, 10.0)
    mpc.reset(y, [cap.omega_c] * 2)
    for _ in range(5):
        w, _ = mpc(y)
        pred = mpc.pred[1]
        y = plant.step(w, 0.1)
        assert np.max(np.abs(pred - y)) < 5e-5  # OSQP eps 1e-5


def test_an_infeasible_qp_falls_back_visibly():
    m = StandInModel()
    # a corridor of 1 cm around the path, the vehicle starting 3 cm off it: infeasible at first
    p = parse_path({"kind": "line", "length": 0.3, "start": {"lateral": 0.03}, "mpc": {"corridor": 0.01}})
    cap = m.capability(p.speed)
    run = run_closed_loop(Mpc(m, p, cap, mpc_tuning(p.mpc)), p, StandInPlant(m), cap, 0.1)
    st = [i["status"] for i in run.info]
    assert st[0] == "primal infeasible" and run.info[0]["fallback"] == "feed-forward"
    assert any(i["fallback"] == "previous plan" for i in run.info[1:])
    assert run.metrics()["qp_failures"] == sum(1 for i in run.info if i["fallback"])


# -- the runner's stepping API (the plant) ----------------------------------------

def test_runner_steps_by_hand_as_a_planned_run(fmu):
    u = [(4.0, 4.0), (5.0, 3.0), (2.0, 6.0), (4.0, 4.0)]
    with FmuRunner(fmu) as r:
        t = np.arange(len(u) + 1) * 0.1
        res = r.simulate(t[:-1], [a for a, _ in u], [b for _, b in u], t_out=t, params={"lateral_law": 1},
                         outputs=["X", "Y", "psi"])
        r.start(t_stop=1.0, params={"lateral_law": 1}, u0=u[0])
        got = []
        for a, b in u:
            r.step(a, b, 0.1)
            got.append(r.read(["X", "Y", "psi"]))
    # the same run (the communication points differ only by the rounding of t += h)
    for k, g in enumerate(got):
        assert abs(g["X"] - res["X"][k + 1]) < 1e-12 and abs(g["psi"] - res["psi"][k + 1]) < 1e-12
    assert got[-1]["psi"] != got[0]["psi"]


# -- closed loop with the FMU ------------------------------------------------------

def test_both_controllers_track_a_short_path_and_mpc_beats_pure_pursuit(fmu, tmp_path):
    p = spec(tmp_path, "kind = \"lane_change\"\noffset = 0.1\nlength = 0.4\nbefore = 0.1\nafter = 0.2\n", "lc.toml")
    res = track([p], fmu, params={"lateral_law": 1})
    path, runs, cap = res["lc"]
    m = {r.controller: r.metrics() for r in runs}
    for c in ("mpc", "pp"):
        assert m[c]["finished"] and m[c]["max_lateral"] < 2e-3, (c, m[c])  # both track: within 2 mm
    assert m["mpc"]["qp_failures"] == 0
    assert m["mpc"]["rmse_lateral"] < 0.5 * m["pp"]["rmse_lateral"]
    # the plant is the FMU: its outputs at the end are the logged state; the inputs within the bounds
    r = runs[0]
    assert r.y.shape[1] == 6 and np.all(np.abs(r.w) <= 8.0)
    assert cap.yaw_ratio == pytest.approx(0.77, abs=0.02)  # law 1 at 0.1 m/s (docs/model.md table)


def test_command_writes_the_report(fmu, tmp_path, capsys):
    p = spec(tmp_path, "kind = \"circle\"\nradius = 0.5\nlaps = 0.15\n", "arc.toml")
    out = tmp_path / "out"
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "LTV MPC (OSQP)" in text and "pure pursuit" in text
    names = {f.name for f in out.iterdir()}
    assert {"report.md", "report.html", "summary.json", "arc.png", "arc_mpc.csv", "arc_pp.csv"} <= names
    s = json.loads((out / "summary.json").read_text())
    runs = s["paths"]["arc"]["runs"]
    assert [r["controller"] for r in runs] == ["mpc", "pp"] and all(r["finished"] for r in runs)
    assert runs[0]["split_ms_median"]["t_lin"] > 0 and runs[0]["plant_ms_median"] > 0
    md = (out / "report.md").read_text()
    assert "lateral RMSE" in md and "![arc](arc.png)" in md
    assert (out / "arc.png").stat().st_size > 20_000
    # again into the same folder: a previous track report is replaced
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(out), "--controllers", "pp"]) == 0
    assert not (out / "arc_mpc.csv").exists()


def test_params_file_for_the_plant_and_the_predictions(fmu, tmp_path, capsys):
    p = spec(tmp_path, "kind = \"circle\"\nradius = 0.5\nlaps = 0.1\n", "arc.toml")
    pf = tmp_path / "p.toml"
    pf.write_text('format = "tvharness-params/1"\n\n[parameters]\nmu_y = 0.45\n')
    out = tmp_path / "out"
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(out), "--controllers", "pp", "--params", str(pf)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["params"] == {"lateral_law": 1, "mu_y": 0.45} and s["params_file"] == str(pf)
    assert "mu_y = 0.45" in (out / "report.md").read_text()
    capsys.readouterr()
    pf.write_text('format = "tvharness-params/1"\n\n[parameters]\nmu_y = -1.0\n')
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(tmp_path / "o2"), "--params", str(pf)]) == 2
    assert "mu_y" in capsys.readouterr().err and not (tmp_path / "o2").exists()


def test_unreachable_paths_exit_2(fmu, tmp_path, capsys):
    tight = spec(tmp_path, "kind = \"circle\"\nradius = 0.05\n", "tight.toml")
    assert cli.main(["track", str(tight), "--fmu", fmu, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "is unreachable: curvature 20 1/m" in err and "use a larger radius" in err
    fast = spec(tmp_path, "kind = \"line\"\nspeed = 0.19\n", "fast.toml")
    assert cli.main(["track", str(fast), "--fmu", fmu, "--out", str(tmp_path / "o")]) == 2
    assert "top speed" in capsys.readouterr().err
    slow_bounds = spec(tmp_path, "kind = \"line\"\n[limits]\nomega_max = 3\n", "b.toml")
    assert cli.main(["track", str(slow_bounds), "--fmu", fmu, "--out", str(tmp_path / "o")]) == 2
    assert "outside the bounds" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_infeasible_mpc_problem_is_reported_per_step_and_exits_2(fmu, tmp_path, capsys):
    p = spec(tmp_path, "kind = \"line\"\nlength = 0.15\n[start]\nlateral = 0.02\n[mpc]\ncorridor = 0.01\n",
             "corr.toml")
    out = tmp_path / "out"
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(out), "--controllers", "mpc"]) == 2
    err = capsys.readouterr().err
    assert "infeasible MPC problem: path 'corr':" in err and "primal infeasible" in err
    md = (out / "report.md").read_text()
    assert "QPs not solved" in md and "- t = 0.00 s: primal infeasible -> feed-forward" in md
    rows = (out / "corr_mpc.csv").read_text().splitlines()
    assert "primal infeasible" in rows[1] and "feed-forward" in rows[1]


@pytest.mark.parametrize("args,message", [
    (["--controllers", "lqr"], "--controllers 'lqr'"),
    (["--mpc", "horizon=abc"], "horizon = 'abc' is not a number"),
    (["--mpc", "nosuch=1"], "[mpc] has no key 'nosuch'"),
    (["--pp", "lookahead=-1"], "'lookahead' = -1.0 is outside"),
    (["--param", "m=-1"], "m = -1 is outside its declared range"),
    (["--param", "m=-1", "--controllers", "pp"], "--param: m = -1 is outside its declared range"),
    (["--param", "traction_law=1"], "refused to initialise in Model Exchange"),
])
def test_bad_options_exit_2(fmu, tmp_path, capsys, args, message):
    p = PATHS / "circle.toml"
    assert cli.main(["track", str(p), "--fmu", fmu, "--out", str(tmp_path / "o")] + args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bad_fmu_and_bad_spec_exit_2(tmp_path, capsys):
    from tvh_helpers import REPO as R
    p = PATHS / "circle.toml"
    assert cli.main(["track", str(p), "--fmu", str(tmp_path / "x.fmu"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["track", str(p), "--fmu", str(R / "dist" / "Feedthrough.fmu"), "--out", str(tmp_path / "o")]) == 2
    assert "no Model Exchange interface" in capsys.readouterr().err
    bad = spec(tmp_path, "kind = \"spiral\"\n")
    assert cli.main(["track", str(bad), "--fmu", str(built_fmu()), "--out", str(tmp_path / "o")]) == 2
    assert "unknown kind 'spiral'" in capsys.readouterr().err
