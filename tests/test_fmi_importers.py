"""The built FMU in two importers: fmpy's simulate_fmu (results independent of
the communication step, docs/model.md: within 1e-5 m over 10 s) and libcosim
(libcosimpy, through the FMI Library), which must agree with fmpy to 1e-12."""

import numpy as np
import pytest
from fmpy import simulate_fmu

MANOEUVRES = {
    "straight 4/4": (4.0, 4.0),
    "right turn 4/2": (4.0, 2.0),
    "pivot 3/-3": (3.0, -3.0),
    "left turn 2/4": (2.0, 4.0),
    "standing still": (0.0, 0.0),
}
POSITIONS = ["X", "Y"]


def fmpy_final(fmu_path, omegas, step, stop, start_values=None):
    sv = {"omega_L": omegas[0], "omega_R": omegas[1], **(start_values or {})}
    r = simulate_fmu(fmu_path, start_time=0.0, stop_time=stop, output_interval=step, start_values=sv)
    assert r["time"][-1] == pytest.approx(stop, abs=1e-9)
    return r[-1]


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_results_independent_of_communication_step(fmu_path, manoeuvre):
    omegas = MANOEUVRES[manoeuvre]
    finals = {h: fmpy_final(fmu_path, omegas, h, 10.0) for h in (0.001, 0.01, 0.1)}
    ref = finals[0.001]
    for h, f in finals.items():
        for name in POSITIONS:
            assert abs(f[name] - ref[name]) <= 1e-5, (manoeuvre, h, name, f[name], ref[name])
    if manoeuvre != "standing still":
        assert abs(ref["X"]) + abs(ref["Y"]) + abs(ref["psi"]) > 1e-3  # the vehicle moved


def test_standing_still_stays_exactly_at_rest(fmu_path):
    f = fmpy_final(fmu_path, (0.0, 0.0), 0.01, 10.0, {"V0": 0.0})
    for name in ["X", "Y", "psi", "vx", "vy", "yaw_rate"]:
        assert f[name] == 0.0, name


def libcosim_final(fmu_path, vr, omegas, step, stop, outputs, params=None):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=round(step * 1e9))
    slave = CosimLocalSlave(fmu_path=fmu_path, instance_name="tv")
    idx = ex.add_local_slave(local_slave=slave)
    for name, value in {"omega_L": omegas[0], "omega_R": omegas[1], **(params or {})}.items():
        assert ex.real_initial_value(idx, vr[name], value)
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(obs)
    assert ex.simulate_until(round(stop * 1e9))
    status = ex.status()
    assert status.current_time == round(stop * 1e9)
    names = outputs + list(params or {})
    return dict(zip(names, obs.last_real_values(idx, [vr[n] for n in names])))


@pytest.mark.parametrize("manoeuvre, params", [
    ("right turn 4/2", None),
    ("left turn 2/4", {"m": 2.5, "V0": 0.1}),
])
def test_libcosim_agrees_with_fmpy(fmu_path, vr, model_description, manoeuvre, params):
    pytest.importorskip("libcosimpy")
    outputs = [v.name for v in model_description.modelVariables if v.causality == "output"]
    omegas = MANOEUVRES[manoeuvre]
    cosim = libcosim_final(fmu_path, vr, omegas, 0.001, 2.0, outputs, params)
    ref = fmpy_final(fmu_path, omegas, 0.001, 2.0, params)
    for name in outputs:
        assert np.isfinite(cosim[name])
        assert abs(cosim[name] - ref[name]) <= 1e-12, (name, cosim[name], ref[name])
    assert abs(ref["X"]) > 1e-3
    for name, value in (params or {}).items():
        assert cosim[name] == value  # libcosim's initial values reached the FMU
