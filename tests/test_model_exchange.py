"""Model Exchange of the two-interface FMU, through third-party importers
(issue 11 items 1, 4): fmpy's validator, fmpy's CVode and fmi-sim agree with
the converged Co-Simulation solution on the paper's three manoeuvres, a
stop-and-go and a reversal within 1e-5 m and 1e-5 rad, for both lateral laws.

- fmpy: `simulate_fmu(fmi_type='ModelExchange', solver='CVode',
  relative_tolerance=1e-10)`, time events at the input steps, state events
  from the FMU's six event indicators.
- fmi-sim (a pure-Rust importer, `cargo install fmi-sim`; `make test` builds
  it once into target/fmi-sim): its Model Exchange solver is fixed-step
  explicit Euler (events detected at the end of a step, not located), whose
  O(h) error is removed by Richardson extrapolation of two runs (h, h/2).
- The reference: the same FMU's Co-Simulation interface with the default
  solver at rtol 1e-10, atol 1e-13, h_max 1 ms (converged to ~1e-9 m).

About 2 min with the unoptimised fmi-sim `make test` builds (fmi-sim's Euler runs are most of it; 1 min with a release build of fmi-sim).
"""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
OUTPUTS = ["X", "Y", "psi"]
T_END = 10.0
DT = 0.01  # output interval; the comparison grid


def schedule(name):
    """Input steps [(t, omega_L, omega_R), ...] (piecewise constant) and V0."""
    if name == "paper 4/4":
        return [(0.0, 4.0, 4.0)], 0.228
    if name == "paper 4/2":
        return [(0.0, 4.0, 2.0)], 0.228
    if name == "paper 2/4":
        return [(0.0, 2.0, 4.0)], 0.228
    if name == "stop-and-go":
        return [(float(k), *((1.0, 0.6) if k % 2 == 0 else (0.0, 0.0))) for k in range(10)], 0.0
    if name == "reversal":
        return [(0.0, 4.0, 3.0), (3.0, -4.0, -3.0)], 0.228
    raise KeyError(name)


CASES = ["paper 4/4", "paper 4/2", "paper 2/4", "stop-and-go", "reversal"]


def fmpy_input(steps):
    """A structured array with a repeated time at every step (fmpy: a time event)."""
    rows = []
    for i, (t, l, r) in enumerate(steps):
        if i > 0:
            rows.append((t, *steps[i - 1][1:]))
        rows.append((t, l, r))
    rows.append((T_END, *steps[-1][1:]))
    return np.array(rows, dtype=[("time", float), ("omega_L", float), ("omega_R", float)])


def on_grid(res):
    """The rows at the output grid (the last row of each grid time: after the events)."""
    t = res["time"]
    k = np.rint(t / DT)
    on = np.isclose(t, k * DT, atol=1e-9, rtol=0)
    res, k = res[on], k[on]
    last = np.append(k[1:] != k[:-1], True)
    return k[last].astype(int), res[last]


def reference(fmu_path, name, lateral_law):
    from fmpy import simulate_fmu

    steps, v0 = schedule(name)
    return simulate_fmu(
        fmu_path,
        fmi_type="CoSimulation",
        stop_time=T_END,
        output_interval=DT,
        input=fmpy_input(steps),
        output=OUTPUTS,
        start_values={"V0": v0, "lateral_law": lateral_law, "rtol": 1e-10, "atol": 1e-13, "h_max": 1e-3},
    )


def max_errors(a, b):
    ka, ra = on_grid(a)
    kb, rb = on_grid(b)
    common, ia, ib = np.intersect1d(ka, kb, return_indices=True)
    assert len(common) > 0.99 * (T_END / DT), f"only {len(common)} common grid points"
    ep = max(np.max(np.abs(ra[k][ia] - rb[k][ib])) for k in ("X", "Y"))
    epsi = np.max(np.abs(ra["psi"][ia] - rb["psi"][ib]))
    return ep, epsi


def test_fmpy_validates_the_two_interface_fmu(fmu_path, model_description):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu_path) == []
    md = model_description
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "TrackedVehicle"
    assert md.modelExchange.providesDirectionalDerivative and md.coSimulation.providesDirectionalDerivative
    assert md.numberOfEventIndicators == 6
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["X", "Y", "psi", "vx", "vy", "yaw_rate"]
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in states]
    # Dependencies as generated from the table (spot checks; the Rust tests
    # check them all against the model's Jacobian).
    deps = {d.variable.name: sorted(v.name for v in d.dependencies) for d in md.derivatives}
    assert deps["der(X)"] == ["psi", "vx", "vy"]
    assert deps["der(psi)"] == ["yaw_rate"]
    assert deps["der(vx)"] == sorted(["vx", "vy", "yaw_rate", "omega_L", "omega_R"])
    out = {o.variable.name: sorted(v.name for v in o.dependencies) for o in md.outputs}
    assert out["X"] == ["X"]
    assert out["slip_L"] == sorted(["vx", "yaw_rate", "omega_L"])


@pytest.mark.parametrize("lateral_law", [0, 1])
def test_fmpy_cvode_model_exchange_agrees_with_converged_cosimulation(fmu_path, lateral_law):
    from fmpy import simulate_fmu

    for name in CASES:
        steps, v0 = schedule(name)
        me = simulate_fmu(
            fmu_path,
            fmi_type="ModelExchange",
            solver="CVode",
            relative_tolerance=1e-10,
            stop_time=T_END,
            output_interval=DT,
            input=fmpy_input(steps),
            output=OUTPUTS,
            start_values={"V0": v0, "lateral_law": lateral_law},
        )
        ep, epsi = max_errors(me, reference(fmu_path, name, lateral_law))
        print(f"fmpy CVode ME law {lateral_law} {name}: {ep:.2e} m, {epsi:.2e} rad")
        assert ep < 1e-5 and epsi < 1e-5, f"{name}: {ep:e} m, {epsi:e} rad"


def fmi_sim():
    exe = os.environ.get("TV_FMI_SIM") or str(ROOT / "target" / "fmi-sim" / "bin" / "fmi-sim")
    if not Path(exe).is_file():
        exe = shutil.which("fmi-sim")
    if not exe:
        pytest.skip("fmi-sim not installed: `make test` builds it into target/fmi-sim (or set TV_FMI_SIM)")
    return exe


def run_fmi_sim(exe, fmu_path, steps, v0, lateral_law, h, tmp_path):
    inp = tmp_path / "in.csv"
    lines = ["time,omega_L,omega_R"]
    for row in fmpy_input(steps):
        lines.append(",".join(repr(float(x)) for x in row))
    inp.write_text("\n".join(lines) + "\n")
    out = tmp_path / f"out_{h}.csv"
    cmd = [exe, "-q", "--model", fmu_path, "-i", str(inp), "-o", str(out), "model-exchange",
           "--output-interval", repr(h), "-n", "0",
           "--init-values", f"V0={v0}", "--init-values", f"lateral_law={lateral_law}"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"{cmd}: {p.stderr[-2000:]}"
    res = np.genfromtxt(out, delimiter=",", names=True)
    out.unlink()
    return res


@pytest.mark.parametrize("lateral_law", [0, 1])
def test_fmi_sim_model_exchange_agrees_with_converged_cosimulation(fmu_path, lateral_law, tmp_path):
    exe = fmi_sim()
    for name in CASES:
        # The stop-and-go's state events (sticking at every stop) are only
        # detected at the end of an Euler step, an O(h) error that is not
        # smooth in h: smaller steps there.
        h = 5e-5 if name == "stop-and-go" else 2e-4
        steps, v0 = schedule(name)
        coarse = run_fmi_sim(exe, fmu_path, steps, v0, lateral_law, h, tmp_path)
        fine = run_fmi_sim(exe, fmu_path, steps, v0, lateral_law, h / 2, tmp_path)
        kc, rc = on_grid(coarse)
        kf, rf = on_grid(fine)
        common, ic, jf = np.intersect1d(kc, kf, return_indices=True)
        rich = np.zeros(len(common), dtype=[("time", float)] + [(k, float) for k in OUTPUTS])
        rich["time"] = common * DT
        for k in OUTPUTS:
            rich[k] = 2.0 * rf[k][jf] - rc[k][ic]
        ref = reference(fmu_path, name, lateral_law)
        ep, epsi = max_errors(rich, ref)
        ep_fine, _ = max_errors(fine, ref)
        print(f"fmi-sim ME (Euler {h:g}/{h / 2:g} s, extrapolated) law {lateral_law} {name}: "
              f"{ep:.2e} m, {epsi:.2e} rad (h/2 alone {ep_fine:.1e} m)")
        assert ep < 1e-5 and epsi < 1e-5, f"{name}: {ep:e} m, {epsi:e} rad"


FMU3 = Path(os.environ.get("TV_FMU3", ROOT / "dist" / "fmi3" / "TrackedVehicle.fmu"))


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
@pytest.mark.parametrize("h", [0.01, 0.001])
def test_fmpy_euler_comes_to_rest_from_the_default_experiment(fmu_path, fmi, h):
    """Issue 17 item 4: fmpy's Euler (fixed step, events detected at the end of a step, not
    located) from V0 = 0.228 m/s with the tracks stopped: at rest (vx = 0 exactly) within two
    steps of the end of the braking (15 ms), through the rest projection of the event update
    (valuesOfContinuousStatesChanged); before it, vx alternated +-0.07 m/s (h = 10 ms).
    X is off the Co-Simulation by Euler's error, about h V0 / 2 (docs/model.md)."""
    from fmpy import simulate_fmu

    path = fmu_path if fmi == "2.0" else str(FMU3)
    if fmi == "3.0" and not FMU3.is_file():
        pytest.skip(f"no FMI 3.0 FMU at {FMU3} (`make` builds it once the fmi3 crate is there; or set TV_FMU3)")
    out = ["X", "vx", "vy", "yaw_rate"]
    cs = simulate_fmu(fmu_path, fmi_type="CoSimulation", stop_time=1.0, output_interval=0.01, output=out)
    me = simulate_fmu(path, fmi_type="ModelExchange", solver="Euler", step_size=h, output_interval=h,
                      stop_time=1.0, output=out)
    x_cs, end = cs["X"][-1], me[-1]
    # fmpy records an event twice (before and after its update): at rest from the last
    # row with vx != 0 (the event's left limit) on.
    last_moving = np.flatnonzero(me["vx"] != 0.0)[-1]
    at_rest = me["time"][last_moving]
    print(f"fmpy Euler FMI {fmi} h = {h:g} s: at rest from t = {at_rest:g} s, end vx = {end['vx']:g} m/s, "
          f"X = {end['X']:.6e} m, X - X_CS = {end['X'] - x_cs:.3e} m")
    assert cs["vx"][-1] == 0.0 and abs(end["vx"]) <= 1e-6 and end["vy"] == 0.0 and end["yaw_rate"] == 0.0
    assert at_rest <= 0.015 + 2 * h
    rest = me[last_moving + 1:]
    assert rest["time"][0] == at_rest and np.all(rest["X"] == end["X"])
    assert 0.0 < end["X"] - x_cs < h * 0.228
