"""The motor outputs of issue 16 item 1 through fmpy (docs/model.md eqs (24)-(27)):
`current_L`, `current_R` (A) and `power_L`, `power_R` (W) on the paper's three manoeuvres,
in Co-Simulation and Model Exchange (CVode): declared with their units and dependencies,
finite at every output point, eqs (24)-(27) of the FMU's own tractive forces, the right
signs (both tracks braking at the start, in a turn the outer one driving and the inner one
braking), and on a straight run at constant speed I = (F_T r + tau_c + b_v omega)/(G eta k_t)
+ I_0 on both sides.
"""

import numpy as np
import pytest

DT_OUT = ["current_L", "current_R", "power_L", "power_R"]
FORCES = ["F_TL", "F_TR", "vx"]
MANOEUVRES = {"4/4": (4.0, 4.0), "4/2": (4.0, 2.0), "2/4": (2.0, 4.0)}


def start(md):
    return {v.name: float(v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Real" and v.start is not None}


def by_hand(p, f_t, omega):
    """Eqs (24)-(27) with the parameters p (a dict of start values)."""
    th = np.tanh(omega * p["r"] / p["v_eps"])
    tau = f_t * p["r"] + p["tau_c"] * th + p["b_v"] * omega
    g, eta = p["gear_ratio"], p["eta_gear"]
    w = 0.5 * (1.0 + th * np.sign(tau))  # eq (25): motoring weight, 1 when tau omega >> 0
    tau_m = w * tau / (g * eta) + (1.0 - w) * tau * eta / g
    i = tau_m / p["k_t"] + p["I_0"] * th
    u = p["R_a"] * i + p["k_t"] * g * omega
    return i, u * i


def test_declared_with_units_and_dependencies(model_description):
    md = model_description
    by = {v.name: v for v in md.modelVariables}
    for name, unit in zip(DT_OUT, ["A", "A", "W", "W"]):
        v = by[name]
        assert (v.causality, v.variability, v.type, v.unit) == ("output", "continuous", "Real", unit), name
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["A"].A == 1 and units["W"].kg == 1 and units["W"].m == 2 and units["W"].s == -3
    assert (units["Ohm"].A, units["N.m/A"].A) == (-2, -1)
    for name in ["gear_ratio", "eta_gear", "k_t", "R_a", "I_0", "tau_c", "b_v"]:
        assert by[name].causality == "parameter", name
    out = {o.variable.name: sorted(v.name for v in o.dependencies) for o in md.outputs}
    assert out["current_L"] == sorted(["vx", "yaw_rate", "omega_L"])
    assert out["power_R"] == sorted(["vx", "yaw_rate", "omega_R"])


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("name", list(MANOEUVRES))
def test_paper_manoeuvres_currents_and_power(fmu_path, model_description, fmi_type, name):
    from fmpy import simulate_fmu

    wl, wr = MANOEUVRES[name]
    extra = {"solver": "CVode", "relative_tolerance": 1e-8} if fmi_type == "ModelExchange" else {}
    res = simulate_fmu(fmu_path, fmi_type=fmi_type, stop_time=10.0, output_interval=0.01,
                       start_values={"omega_L": wl, "omega_R": wr}, output=DT_OUT + FORCES, **extra)
    for k in DT_OUT:
        assert np.all(np.isfinite(res[k])), k
    p = start(model_description)
    for side, w in (("L", wl), ("R", wr)):
        i, pw = by_hand(p, res[f"F_T{side}"], w)
        np.testing.assert_allclose(res[f"current_{side}"], i, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(res[f"power_{side}"], pw, rtol=1e-9, atol=1e-12)
        # V0 = 0.228 m/s > r omega: the tracks brake at the start, the wheels drive the
        # motors (negative current): the back-EMF returns k_t G omega |I| of the R_a I^2 drawn.
        i0, p0 = res[f"current_{side}"][0], res[f"power_{side}"][0]
        assert res[f"F_T{side}"][0] < 0 and i0 < 0, side
        assert p0 == pytest.approx(p["R_a"] * i0 ** 2 + p["k_t"] * p["gear_ratio"] * w * i0, rel=1e-12)
        assert p0 < p["R_a"] * i0 ** 2, side
    if wl == wr:
        # Straight at constant speed: each track pulls half the rolling resistance.
        f_t = p["mu_x"] * p["m"] * p["g"] / 2.0
        expect = (f_t * p["r"] + p["tau_c"] + p["b_v"] * wl) / (p["gear_ratio"] * p["eta_gear"] * p["k_t"]) + p["I_0"]
        assert res["current_L"][-1] == res["current_R"][-1]
        assert abs(res["current_L"][-1] - expect) < 1e-5 * expect, (res["current_L"][-1], expect)
        assert res["current_L"][-1] > 0 and res["power_L"][-1] > 0
    else:
        # A steady skid-steered turn: the outer track drives (current and power drawn), the
        # inner one brakes (negative force and current) and returns power.
        outer, inner = ("L", "R") if wl > wr else ("R", "L")
        assert res[f"current_{outer}"][-1] > 0 and res[f"power_{outer}"][-1] > 0
        assert res[f"F_T{inner}"][-1] < 0 and res[f"current_{inner}"][-1] < 0 and res[f"power_{inner}"][-1] < 0
