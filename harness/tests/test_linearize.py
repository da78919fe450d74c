"""tvharness.linearize: the FMU's exact Jacobians through Model Exchange, the ZOH
discretisation, the command and its bad inputs."""
import json
import math

import numpy as np
import pytest
import scipy.linalg as sl

from tvharness import cli
from tvharness.errors import InputError
from tvharness.commands.args import parse_assignments
from tvharness.linearize import MeModel, expm, linearize, steady_state, zoh
from tvh_helpers import REPO, built_fmu

LAW1 = {"lateral_law": 1}
#: operating points (states X, Y, psi, vx, vy, yaw_rate; inputs omega_L, omega_R) where the
#: right-hand side is smooth around the point (moving, sliding laterally, turning)
POINTS = [
    ([0.1, -0.2, 0.3, 0.1, 0.002, 0.2], [4.0, 3.0]),
    ([0.0, 0.0, -1.0, 0.0985, -0.0004, 0.1], [3.5, 4.5]),
    ([0.5, 0.5, 2.0, 0.05, 0.001, -0.5], [6.0, 1.0]),
]


@pytest.fixture(scope="module")
def fmu():
    return str(built_fmu())


@pytest.fixture(scope="module")
def model(fmu):
    with MeModel(fmu, LAW1) as m:
        yield m


def central(fun, x, h):
    """Richardson-extrapolated central differences of fun at x, column by column."""
    cols = []
    for j in range(len(x)):
        def d(hh):
            e = np.zeros(len(x))
            e[j] = hh
            return (fun(x + e) - fun(x - e)) / (2 * hh)
        cols.append((4 * d(h[j] / 2) - d(h[j])) / 3)
    return np.column_stack(cols)


def test_the_states_and_inputs_are_the_fmus(model):
    assert model.state_names == ["X", "Y", "psi", "vx", "vy", "yaw_rate"]
    assert model.input_names == ["omega_L", "omega_R"]
    assert "d_s" in model.output_names and "current_L" in model.output_names and model.ny == 17


@pytest.mark.parametrize("x,u", POINTS)
def test_jacobians_match_central_differences_of_the_fmus_derivatives(model, x, u):
    x, u = np.array(x), np.array(u)
    f, A, B, C, D = model.jacobians(x, u)
    assert np.allclose(f, model.derivatives(x, u))
    # the modes stay those chosen at the point (frozen), as for the directional derivatives
    fx = lambda xx: model.derivatives(xx, u, update_modes=False)  # noqa: E731
    fu = lambda uu: model.derivatives(x, uu, update_modes=False)  # noqa: E731
    gx = lambda xx: model.outputs(xx, u, update_modes=False)  # noqa: E731
    gu = lambda uu: model.outputs(x, uu, update_modes=False)  # noqa: E731
    model.set_point(x, u)
    hx = 1e-6 * np.maximum(1.0, np.abs(x))
    hu = 1e-6 * np.maximum(1.0, np.abs(u))
    for exact, approx in ((A, central(fx, x, hx)), (B, central(fu, u, hu)),
                          (C, central(gx, x, hx)), (D, central(gu, u, hu))):
        scale = np.maximum(np.abs(approx), 1.0)
        assert np.max(np.abs(exact - approx) / scale) < 1e-5, (exact, approx)
    # not trivially satisfied: the velocity block is dense and stiff
    assert np.abs(A[3:, 3:]).min() > 1e-3 and np.abs(A[3:, 3:]).max() > 10


def test_jacobian_at_exact_straight_driving(model):
    # No lateral sliding at all (vy = yaw_rate = 0 exactly): lateral law 1's derivative is
    # the elastic shear response to the seed direction (lateral.rs, no_sliding_derivative),
    # not 0: an MPC linearised on a straight path feels the lateral dynamics.
    x, u = np.array([0, 0, 0, 0.0993, 0.0, 0.0]), np.array([4.0, 4.0])
    _, A, _, _, _ = model.jacobians(x, u)
    model.set_point(x, u)
    h = 1e-9
    for j in (4, 5):  # vy, yaw_rate: the columns that were 0
        e = np.zeros(6)
        e[j] = h
        dv = (model.derivatives(x + e, u, update_modes=False) - model.derivatives(x - e, u, update_modes=False)) / (2 * h)
        assert abs(dv[j]) > 1.0, dv  # the lateral dynamics are felt
        assert np.max(np.abs(A[:, j] - dv)) < 1e-3 * np.max(np.abs(dv)), (j, A[:, j], dv)


def test_expm_matches_scipy_on_stiff_and_plain_matrices():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((5, 9, 9))
    M[:, 6:, :] = 0
    M[:, :6, :6] -= np.diag([0, 0, 0, 3000, 500, 80])
    for m in list(M * 0.1) + [rng.standard_normal((4, 4)), 1e-9 * rng.standard_normal((3, 3)), np.zeros((2, 2))]:
        ref = sl.expm(m)
        assert np.max(np.abs(expm(m) - ref)) <= 1e-12 * max(1.0, np.abs(ref).max())
    stacked = expm(M * 0.1)
    assert np.allclose(stacked, [sl.expm(m * 0.1) for m in M], rtol=0, atol=1e-12)


def test_zoh_matches_a_fine_simulation_of_the_linear_model(model):
    x, u = np.array(POINTS[1][0]), np.array(POINTS[1][1])
    lin = linearize(model, x, u)
    dt = 0.1
    Ad, Bd = lin.discretize(dt)
    A, B = lin.A, lin.B
    # RK4 on dx' = A dx + B du from unit initial states (columns of A_d) and unit inputs
    # (columns of B_d); the step resolves the stiffest eigenvalue (|lambda| h < 0.25)
    lam = np.abs(np.linalg.eigvals(A)).max()
    n = int(math.ceil(dt * lam / 0.25))
    h = dt / n
    X = np.hstack([np.eye(6), np.zeros((6, 2))])
    Uin = np.hstack([np.zeros((2, 6)), np.eye(2)])
    f = lambda Z: A @ Z + B @ Uin  # noqa: E731
    for _ in range(n):
        k1 = f(X)
        k2 = f(X + h / 2 * k1)
        k3 = f(X + h / 2 * k2)
        k4 = f(X + h * k3)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.max(np.abs(X[:, :6] - Ad)) < 1e-9
    assert np.max(np.abs(X[:, 6:] - Bd)) < 1e-9
    # and the drift term: x(dt) - x0 for the affine model from dx = 0, du = 0
    _, _, g = zoh(A, B, dt, lin.f)
    Z = np.zeros(6)
    for _ in range(n):
        k1 = A @ Z + lin.f
        k2 = A @ (Z + h / 2 * k1) + lin.f
        k3 = A @ (Z + h / 2 * k2) + lin.f
        k4 = A @ (Z + h * k3) + lin.f
        Z = Z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.max(np.abs(Z - g)) < 1e-9


def test_steady_state_is_an_equilibrium_of_the_velocities(fmu, model):
    ss = steady_state(fmu, 4.0, 3.0, LAW1, settle=20.0)
    x = np.array([0, 0, 0, ss["vx"], ss["vy"], ss["yaw_rate"]])
    f = model.derivatives(x, [4.0, 3.0])
    assert np.abs(f[3:]).max() < 1e-6
    assert ss["yaw_rate"] < -0.05 and 0.08 < ss["vx"] < 0.1  # a right turn at about r 4 rad/s


def test_command_at_a_point_and_at_a_steady_state(fmu, tmp_path, capsys):
    out = tmp_path / "lin"
    assert cli.main(["linearize", "--fmu", fmu, "--at", "u=0.1,r=0.2,v=0.001,omega_L=4,omega_R=3",
                     "--dt", "0.05", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "## Eigenvalues" in text and "## A_d (dt = 0.05 s)" in text
    d = json.loads((out / "linearization.json").read_text())
    assert d["x"] == [0, 0, 0, 0.1, 0.001, 0.2] and d["u"] == [4, 3] and d["dt"] == 0.05
    with MeModel(fmu, LAW1) as m:
        _, A, B, C, D = m.jacobians(np.array(d["x"]), np.array(d["u"]))
    assert np.array_equal(np.array(d["A"]), A) and np.array_equal(np.array(d["D"]), D)
    Ad, Bd = zoh(A, B, 0.05)
    assert np.allclose(d["A_d"], Ad, rtol=0, atol=1e-14)
    ev = np.array(d["eigenvalues"])
    assert sorted(np.round(ev[:, 0], 6)) == sorted(np.round(np.linalg.eigvals(A).real, 6))
    assert (out / "eigenvalues.png").stat().st_size > 10_000
    out2 = tmp_path / "lin2"
    assert cli.main(["linearize", "--fmu", fmu, "--steady", "omega_L=4,omega_R=3", "--settle", "10",
                     "--out", str(out2)]) == 0
    d2 = json.loads((out2 / "linearization.json").read_text())
    assert max(abs(v) for v in d2["x_dot"][3:]) < 1e-6 and d2["x"][:3] == [0, 0, 0]
    assert "steady state after 10 s" in d2["how"]


@pytest.mark.parametrize("args,message", [
    (["--at", "foo=1"], "'foo' is not a state or an input"),
    (["--at", "u=abc"], "u = 'abc' is not a number"),
    (["--at", "u=nan"], "not a finite number"),
    (["--at", "u"], "is not name=value"),
    (["--at", "u=1,u=2"], "u is given twice"),
    (["--at", "m=1"], "parameters go in --param"),
    ([], "give the operating point"),
    (["--steady", "omega_L=4"], "give exactly the inputs"),
    (["--at", "u=0.1", "--dt", "0"], "--dt 0.0: the sample time must be"),
    (["--at", "u=0.1", "--dt", "nan"], "the sample time must be"),
    (["--at", "u=0.1", "--param", "m=-1"], "m = -1 is outside its declared range"),
    (["--at", "u=0.1", "--param", "nosuch=1"], "no parameter 'nosuch'"),
    (["--at", "u=0.1", "--param", "traction_law=1"], "refused to initialise in Model Exchange"),
])
def test_bad_input_is_a_message_and_exit_2(fmu, tmp_path, capsys, args, message):
    assert cli.main(["linearize", "--fmu", fmu, "--out", str(tmp_path / "o")] + args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_missing_fmu_and_fmu_without_model_exchange(tmp_path, capsys):
    assert cli.main(["linearize", "--fmu", str(tmp_path / "none.fmu"), "--at", "u=1", "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    ft = REPO / "dist" / "Feedthrough.fmu"
    assert cli.main(["linearize", "--fmu", str(ft), "--at", "u=1", "--out", str(tmp_path / "o")]) == 2
    assert "has no Model Exchange interface" in capsys.readouterr().err
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    assert cli.main(["linearize", "--fmu", str(bad), "--at", "u=1", "--out", str(tmp_path / "o")]) == 2
    assert "not a readable FMU" in capsys.readouterr().err


def test_parse_assignments():
    assert parse_assignments("a=1, b=-2.5e-3,", "--x") == {"a": 1.0, "b": -0.0025}
    with pytest.raises(InputError):
        parse_assignments("=1", "--x")


def test_a_zero_slope_at_a_non_smooth_point_is_a_warning(fmu, tmp_path, capsys):
    """Law 1 at vy = 0 while turning: the lateral force grows like vy |vy|, so d(vy_dot)/d(vy)
    is 0 there and an 'unstable' eigenvalue follows from it: linearize says so (issue 19)."""
    out = tmp_path / "lin"
    assert cli.main(["linearize", "--fmu", fmu, "--at", "u=0.1,r=0.2,omega_L=4,omega_R=3", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    d = json.loads((out / "linearization.json").read_text())
    assert abs(d["A"][4][4]) < 1e-9 and max(z[0] for z in d["eigenvalues"]) > 1  # the "unstable" eigenvalue
    assert [w for w in d["warnings"] if w.startswith("d(vy_dot)/d(vy) is 0 at vy = 0")], d["warnings"]
    assert "warning: linearize: d(vy_dot)/d(vy) is 0 at vy = 0" in cap.err
    assert "## Warnings: a non-smooth point" in (out / "linearization.md").read_text()
    # where the vehicle slides laterally (the steady turn), nothing to warn about
    out2 = tmp_path / "lin2"
    assert cli.main(["linearize", "--fmu", fmu, "--steady", "omega_L=4,omega_R=3", "--settle", "10",
                     "--out", str(out2)]) == 0
    assert json.loads((out2 / "linearization.json").read_text())["warnings"] == []
    assert "warning" not in capsys.readouterr().err


def _params_file(path, text):
    path.write_text('format = "tvharness-params/1"\n\n[parameters]\n' + text)
    return path


def test_params_file_then_param(fmu, tmp_path, capsys):
    pf = _params_file(tmp_path / "p.toml", "mu_y = 0.5\nm = 2.0\n")
    out = tmp_path / "lin"
    assert cli.main(["linearize", "--fmu", fmu, "--at", "u=0.1,v=0.001,r=0.2,omega_L=4,omega_R=3", "--params", str(pf),
                     "--param", "m=1.9", "--out", str(out)]) == 0
    d = json.loads((out / "linearization.json").read_text())
    assert d["params"] == {"mu_y": 0.5, "m": 1.9}  # --param over the file; --param given: no default
    with MeModel(fmu, {"mu_y": 0.5, "m": 1.9}) as m:
        _, A, _, _, _ = m.jacobians(np.array(d["x"]), np.array(d["u"]))
    assert np.array_equal(np.array(d["A"]), A)
    assert cli.main(["linearize", "--fmu", fmu, "--at", "u=0.1", "--params", str(pf), "--out", str(tmp_path / "l2")]) == 0
    assert json.loads((tmp_path / "l2" / "linearization.json").read_text())["params"] == \
        {"lateral_law": 1, "mu_y": 0.5, "m": 2.0}  # the default under the file
    capsys.readouterr()
    bad = _params_file(tmp_path / "bad.toml", "nope = 1.0\n")
    assert cli.main(["linearize", "--fmu", fmu, "--at", "u=0.1", "--params", str(bad), "--out", str(tmp_path / "l3")]) == 2
    assert "has no such parameter" in capsys.readouterr().err and not (tmp_path / "l3").exists()
