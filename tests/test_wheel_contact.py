"""The wheel contact of issue 16 item 2 (`contact = 1`, docs/model.md eqs (28)-(31)) through
fmpy: declared as an enumeration option with its parameters, refused with lateral law 0,
and Model Exchange (CVode) reproduces the converged Co-Simulation on the paper's turn and a
Husky-like turning stop-and-go, with finite currents and power all along.
"""

import numpy as np
import pytest

OUT = ["X", "Y", "psi", "current_L", "current_R", "power_L", "power_R", "d_s"]
HUSKY = {"m": 50.0, "r": 0.165, "b": 0.2775, "l": 0.256, "I": 5.95, "A": 0.05, "k": 0.025,
         "k_y": 0.025, "V0": 0.0, "a_w": 0.06, "n_wheels": 2}


def test_declared(model_description):
    by = {v.name: v for v in model_description.modelVariables}
    c = by["contact"]
    assert (c.causality, c.variability, c.type, c.start) == ("parameter", "fixed", "Integer", "0")
    assert (c.min, c.max) == ("0", "1")
    n = by["n_wheels"]
    assert (n.type, n.start, n.min, n.max) == ("Integer", "2", "1", "8")
    assert (by["a_w"].unit, by["a_w"].start) == ("m", "0.05")


def test_lateral_law_0_is_refused(fmu_path):
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        simulate_fmu(fmu_path, stop_time=0.1, start_values={"contact": 1, "lateral_law": 0})


def inputs(kind):
    if kind == "paper 4/2":
        return np.array([(0.0, 4.0, 2.0), (10.0, 4.0, 2.0)],
                        dtype=[("time", float), ("omega_L", float), ("omega_R", float)]), {}
    rows = []
    for k in range(10):
        u = (3.0, 1.8) if k % 2 == 0 else (0.0, 0.0)
        if k > 0:
            rows.append((float(k), *rows[-1][1:]))
        rows.append((float(k), *u))
    rows.append((10.0, *rows[-1][1:]))
    return np.array(rows, dtype=[("time", float), ("omega_L", float), ("omega_R", float)]), HUSKY


@pytest.mark.parametrize("kind", ["paper 4/2", "husky stop-and-go"])
def test_model_exchange_agrees_with_converged_cosimulation(fmu_path, kind):
    from fmpy import simulate_fmu

    u, params = inputs(kind)
    start = {"contact": 1, **params}
    cs = simulate_fmu(fmu_path, fmi_type="CoSimulation", stop_time=10.0, output_interval=0.01, input=u,
                      output=OUT, start_values={**start, "rtol": 1e-10, "atol": 1e-13, "h_max": 1e-3})
    me = simulate_fmu(fmu_path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                      stop_time=10.0, output_interval=0.01, input=u, output=OUT, start_values=start)
    for res in (cs, me):
        for k in OUT:
            assert np.all(np.isfinite(res[k])), k
    # on the common output grid (ME has extra rows at the input events)
    t_me = me["time"]
    keep = np.append(t_me[1:] != t_me[:-1], True)
    me = me[keep]
    idx = np.searchsorted(me["time"], cs["time"])
    ok = (idx < len(me)) & np.isclose(me["time"][np.minimum(idx, len(me) - 1)], cs["time"], atol=1e-9, rtol=0)
    assert ok.mean() > 0.99
    a, b = cs[ok], me[idx[ok]]
    err = max(np.max(np.abs(a["X"] - b["X"])), np.max(np.abs(a["Y"] - b["Y"])))
    print(f"wheels {kind}: fmpy CVode ME vs converged CS {err:.2e} m")
    assert err < 1e-5 and np.max(np.abs(a["psi"] - b["psi"])) < 1e-5
    assert abs(cs["psi"][-1]) > 0.05  # it turned
