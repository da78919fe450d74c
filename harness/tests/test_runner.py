"""tvharness.runner: the one FMU driver (plan -> run, the fast final-values path), its
parameter checks, its errors (FmuError with the FMU's message) and its log capture."""
from __future__ import annotations

import numpy as np
import pytest

from tvh_helpers import built_fmu
from tvharness.errors import FmuError
from tvharness.runner import FmuRunner, Plan, plan


@pytest.fixture(scope="module")
def runner():
    with FmuRunner(built_fmu()) as r:
        yield r


# --- plans -----------------------------------------------------------------

def test_plan_points_inputs_and_outputs():
    p = plan([0.0, 1.0, 2.5], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], t_out=[0.5, 2.0], t_stop=3.0)
    assert p.t == [0.0, 0.5, 1.0, 2.0, 2.5, 3.0]
    assert p.h == list(np.diff(p.t))
    assert p.omega_L == [1.0, 1.0, 2.0, 2.0, 3.0] and p.omega_R == [4.0, 4.0, 5.0, 5.0, 6.0]
    assert p.u0 == (1.0, 4.0) and p.out == [1, 3]
    lin = plan([0.0, 1.0], [0.0, 1.0], [0.0, -1.0], interpolation="linear", step=0.25)
    assert lin.t == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert lin.omega_L == [0.125, 0.375, 0.625, 0.875]  # at the midpoints of the steps
    assert lin.omega_R == [-0.125, -0.375, -0.625, -0.875]


def test_plan_merges_points_closer_than_a_nanosecond_keeping_output_times():
    """The sweep's own grid builder used to keep 0.3 next to 0.30000000000000004 (a 5e-17-s
    step); there is one builder now."""
    t_out = [round(0.1 * k, 10) for k in range(6)]
    p = plan([0.0, 0.5], [1.0, 2.0], [1.0, 2.0], interpolation="linear", t_out=t_out)
    assert min(p.h) > 1e-9
    assert [p.t[k] for k in p.out] == t_out  # the output times themselves are kept exactly
    close = plan([0.0, 1.0, 1.0 + 3e-10, 2.0], [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 4.0],
                 t_out=[0.5, 1.0 + 2e-10, 2.0])
    assert 1.0 + 2e-10 in close.t and 1.0 not in close.t and 1.0 + 3e-10 not in close.t


@pytest.mark.parametrize("args, words", [
    (([0.0, 1.0], [1.0], [1.0, 2.0]), "equal length"),
    (([1.0, 0.0], [1.0, 1.0], [1.0, 1.0]), "strictly increasing"),
    (([0.0, np.nan], [1.0, 1.0], [1.0, 1.0]), "finite"),
    (([], [], []), "non-empty"),
])
def test_bad_plans_are_value_errors(args, words):
    with pytest.raises(ValueError, match=words):
        plan(*args)
    with pytest.raises(ValueError, match="interpolation"):
        plan([0.0], [1.0], [1.0], interpolation="cubic")
    with pytest.raises(ValueError, match="step"):
        plan([0.0, 1.0], [1.0, 1.0], [1.0, 1.0], step=-0.1)
    with pytest.raises(ValueError, match="points"):
        plan([0.0, 1e6], [1.0, 1.0], [1.0, 1.0], step=1e-6)


def test_merged_plan_keeps_input_changes_and_output_points():
    p = plan([0.0, 1.0, 2.0, 3.0], [1.0, 1.0, 2.0, 2.0], [0.0, 0.0, 0.0, 0.0], step=0.1, t_out=[1.5, 3.0])
    q = p.merged()
    assert q.t == [0.0, 1.5, 2.0, 3.0] and q.omega_L == [1.0, 1.0, 2.0] and q.out == [1, 3]
    assert Plan.constant(4.0, 2.0, 10.0).merged() == Plan.constant(4.0, 2.0, 10.0)
    c = Plan.constant(4.0, 2.0, 1.0, comm_step=0.1)
    assert len(c.h) == 10 and c.t[3] == 3 * 0.1 and c.merged().t == [0.0, c.t[-1]]


# --- runs ---------------------------------------------------------------------

def stop_and_go():
    t = np.array([0.0, 1.0, 2.5, 3.0, 5.0])
    return t, np.array([4.0, 0.0, 4.0, -2.0, -2.0]), np.array([4.0, 0.0, 2.0, 2.0, 2.0])


@pytest.mark.parametrize("wl, wr, duration, h", [(4.0, 2.0, 10.0, 0.01), (-20.0, 13.5, 2.0, 0.001),
                                                  (0.0, 0.0, 1.0, 0.05), (7.0, 7.0, 3.0, 0.02)])
def test_one_step_equals_the_stepped_run_bit_for_bit_with_solver_0(runner, wl, wr, duration, h):
    """A held input over whole communication steps of h (a sweep case): the fixed-step solver
    takes the same internal steps either way, so the result is the same to the bit."""
    stepped = runner.final(Plan.constant(wl, wr, duration, comm_step=h), params={"solver": 0}, merge=False)
    fast = runner.final(Plan.constant(wl, wr, duration, comm_step=h), params={"solver": 0})
    assert fast == stepped
    assert list(fast) == runner.outputs


def test_final_values_of_a_piecewise_constant_run_with_solver_0(runner):
    """With steps from a grid (differences of grid points, not whole multiples of h) the
    internal step sizes differ in their last bits: equal to rounding (1e-12)."""
    t, wl, wr = stop_and_go()
    p = plan(t, wl, wr, step=0.01)
    assert len(p.h) == 500
    stepped = runner.run(p, params={"solver": 0})
    fast = runner.final(p, params={"solver": 0})
    assert len(p.merged().h) == 4  # one fmi2DoStep per constant segment
    for k, v in fast.items():
        assert abs(v - stepped[k][-1]) <= 1e-12 * max(1.0, abs(v)), k


def test_final_values_agree_with_the_stepped_run_with_the_default_solver(runner):
    t, wl, wr = stop_and_go()
    p = plan(t, wl, wr, step=0.01)
    stepped = runner.run(p)
    fast = runner.final(p)
    for k, v in fast.items():
        assert abs(v - stepped[k][-1]) <= 1e-5 * max(1.0, abs(v)), k


def test_only_the_requested_outputs_are_read(runner):
    t, wl, wr = stop_and_go()
    res = runner.simulate(t, wl, wr, outputs=["psi", "X"], t_out=[0.5, 4.0])
    assert res.dtype.names == ("time", "psi", "X") and list(res["time"]) == [0.5, 4.0]
    full = runner.simulate(t, wl, wr, t_out=[0.5, 4.0])
    assert np.array_equal(res["X"], full["X"]) and np.array_equal(res["psi"], full["psi"])
    with pytest.raises(ValueError, match="no variable 'Z'"):
        runner.simulate(t, wl, wr, outputs=["Z"])
    with pytest.raises(ValueError, match="twice"):
        runner.simulate(t, wl, wr, outputs=["X", "X"])
    with pytest.raises(ValueError, match="only Real"):
        runner.simulate(t, wl, wr, outputs=["solver"])


@pytest.mark.parametrize("params, words", [
    ({"m": True}, "m must be a number"),
    ({"m": "1.7"}, "m must be a number"),
    ({"traction_law": 0.7}, "traction_law must be an integer"),
    ({"coupling": 2}, "coupling must be true or false"),
    ({"m": -1.0}, "outside its declared range"),
    ({"mass": 2.0}, "no variable 'mass'"),
    ({"X": 1.0}, "is a output, not a parameter"),
])
def test_parameters_are_checked_against_the_fmus_variables(runner, params, words):
    with pytest.raises(ValueError, match=words):
        runner.final(Plan.constant(1.0, 1.0, 0.1), params=params)
    assert runner.final(Plan.constant(1.0, 1.0, 0.1), params={"m": 2, "traction_law": 1.0})["X"] > 0


def test_a_failed_call_is_an_fmu_error_with_the_fmus_message(runner):
    with pytest.raises(FmuError) as e:
        runner.final(Plan.constant(4.0, 2.0, 1.0), params={"c": 0.0, "phi": 0.0})
    err = e.value
    assert isinstance(err, RuntimeError)
    assert err.function == "fmi2ExitInitializationMode" and err.status == 3
    assert any("F_max" in m for m in err.log)
    assert str(err).startswith("fmi2ExitInitializationMode returned fmi2Error; the FMU logged: ")
    assert "F_max (eq (5))" in str(err)
    # the instance carries on: the next run is reset and fine, its log empty
    assert runner.final(Plan.constant(4.0, 2.0, 1.0))["X"] > 0
    assert not runner.log
    # a failure in the middle of a run names the step
    with pytest.raises(FmuError, match="fmi2DoStep from t = 0 s"):
        runner.final(Plan([0.0, 1.0], [float("nan")], [1.0], [1.0], (1.0, 1.0), [1]))


def test_each_runner_keeps_its_own_messages_and_fmpy_still_prints_its_own(runner, capfd):
    runner.final(Plan.constant(4.0, 2.0, 1.0))
    assert not runner.log
    with FmuRunner(built_fmu(), instance_name="other") as other:
        with pytest.raises(FmuError):
            other.final(Plan.constant(4.0, 2.0, 1.0), params={"c": 0.0, "phi": 0.0})
        assert other.log and not runner.log
    # an instance made by fmpy itself, with fmpy's callbacks: its messages are printed as fmpy does
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(built_fmu()))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(built_fmu())),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plain")
    s.instantiate()
    try:
        with pytest.raises(Exception):
            s.doStep(0.0, 0.1)  # before initialization: an illegal call sequence
    finally:
        s.freeInstance()
    assert "Illegal call sequence" in capfd.readouterr().out
