"""The FMI 3.0 FMU's C API through fmpy's low-level classes (FMU3Slave, FMU3Model), as an
importer misuses it: every call in a wrong state is fmi3Error with "Illegal call sequence"
in the log, the instance is then in Terminated (FMI 3.0 §2.3.1) until fmi3Reset; NaN,
out-of-range parameters and wrong types are refused with a message naming the variable;
FMU states round-trip exactly, edited blobs are refused; the adjoint derivative is the
transposed directional one; a wrong instantiation token is refused with a message.
(The Rust tests of crate tracked_vehicle_fmi3 go further: every function, NULL and freed
pointers, every bit of a blob, a proptest fuzzer of the state machine.)"""

import ctypes
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu3_path() -> str:
    path = Path(os.environ.get("TV_FMU3", ROOT / "dist" / "fmi3" / "TrackedVehicle.fmu"))
    if not path.is_file():
        pytest.fail(f"FMI 3.0 FMU not found at {path}: build it with `make fmi3` (or set TV_FMU3)", pytrace=False)
    return str(path)


@pytest.fixture(scope="session")
def unzip3(fmu3_path):
    from fmpy import extract

    d = tempfile.mkdtemp(prefix="tv_fmu3_")
    extract(fmu3_path, d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def md3(fmu3_path):
    from fmpy import read_model_description

    return read_model_description(fmu3_path)


@pytest.fixture(scope="session")
def vr3(md3):
    return {v.name: v.valueReference for v in md3.modelVariables}


class Log:
    """What the FMU logged (fmi3LogMessageCallback: not variadic, a plain message)."""

    def __init__(self):
        self.records = []

    def __call__(self, env, status, category, message):
        dec = lambda b: b.decode("utf-8", "replace") if b is not None else None
        self.records.append((status, dec(category), dec(message)))

    def errors(self):
        out = [m for s, _, m in self.records if s == 3]
        self.records.clear()
        return out


def make(kind, md3, unzip3, log=None, **kw):
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    cls = FMU3Model if kind == "me" else FMU3Slave
    fmu = cls(guid=kw.pop("token", md3.instantiationToken), unzipDirectory=unzip3,
              modelIdentifier="TrackedVehicle", instanceName="tv3")
    fmu.instantiate(loggingOn=True, logMessage=log or Log(), **kw)
    return fmu


def fails(call, *args):
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as e:
        call(*args)
    return e.value.status


def test_illegal_call_sequences_terminate_until_reset(md3, unzip3, vr3):
    log = Log()
    fmu = make("cs", md3, unzip3, log)
    assert fails(fmu.doStep, 0.0, 0.1) == 3
    assert any("fmi3DoStep: Illegal call sequence (instance state is Instantiated)" in m for m in log.errors())
    # Terminated: no initialization, but getters and reset.
    assert fails(fmu.enterInitializationMode) == 3
    assert any("instance state is Terminated" in m for m in log.errors())
    assert fmu.getFloat64([vr3["m"]]) == [1.7]
    fmu.reset()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    assert fails(fmu.enterEventMode) == 3, "no Event Mode without eventModeUsed"
    assert any("eventModeUsed = false" in m for m in log.errors())
    fmu.freeInstance()
    # Model Exchange functions in a Co-Simulation instance, and the reverse.
    me = make("me", md3, unzip3, log)
    me.enterInitializationMode(startTime=0.0)
    me.exitInitializationMode()
    assert fails(me.fmi3EnterStepMode, me.component) == 3
    assert any("fmi3EnterStepMode is a Co-Simulation function" in m for m in log.errors())
    me.freeInstance()


def test_values_are_refused_with_a_message(md3, unzip3, vr3):
    log = Log()
    fmu = make("cs", md3, unzip3, log)
    assert fails(fmu.setFloat64, [vr3["omega_L"]], [float("nan")]) == 3
    assert any("omega_L = NaN is not a finite number" in m for m in log.errors())
    fmu.reset()
    assert fails(fmu.setFloat64, [vr3["m"], vr3["mu_y"]], [2.0, -1.0]) == 3
    assert any("mu_y = -1.0 is outside its declared range [0.0, 5.0]" in m for m in log.errors())
    fmu.reset()
    assert fmu.getFloat64([vr3["m"]]) == [1.7], "all or nothing"
    # Enumerations are Int64.
    assert fmu.getInt64([vr3["lateral_law"]]) == [1]
    fmu.setInt64([vr3["lateral_law"]], [0])
    assert fmu.getInt64([vr3["lateral_law"]]) == [0]
    assert fails(fmu.setInt64, [vr3["solver"]], [5]) == 3
    assert log.errors()
    fmu.reset()
    assert fails(fmu.getInt32, [vr3["solver"]]) == 3
    assert any("is the Enumeration solver" in m for m in log.errors())
    fmu.reset()
    # time is read-only; the event indicators too.
    assert fmu.getFloat64([vr3["time"]]) == [0.0]
    assert fails(fmu.setFloat64, [vr3["time"]], [1.0]) == 3
    assert any("independent variable" in m for m in log.errors())
    fmu.freeInstance()


def test_a_run_with_fmu_states_and_blobs(md3, unzip3, vr3):
    log = Log()
    fmu = make("cs", md3, unzip3, log)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.setFloat64([vr3["omega_L"], vr3["omega_R"]], [4.0, 2.0])
    fmu.doStep(0.0, 1.0)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)
    assert bytes(blob[:8]) == b"FMI3STAT"
    fmu.doStep(1.0, 1.0)
    want = fmu.getFloat64([vr3["X"], vr3["Y"], vr3["psi"]])
    fmu.setFMUState(fmu.deserializeFMUState(blob))
    fmu.doStep(1.0, 1.0)
    assert fmu.getFloat64([vr3["X"], vr3["Y"], vr3["psi"]]) == want
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 0x04
    assert fails(fmu.deserializeFMUState, bytes(bad)) == 3
    assert any("checksum" in m or "not valid" in m for m in log.errors())
    fmu.freeFMUState(state)
    fmu.freeInstance()


def test_adjoint_is_the_transposed_directional_derivative(md3, unzip3, vr3):
    fmu = make("me", md3, unzip3)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.setFloat64([vr3["omega_L"], vr3["omega_R"]], [4.0, 2.0])
    fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    x = (ctypes.c_double * 6)(0.0, 0.0, 0.0, 0.1, 0.01, 0.3)
    fmu.setContinuousStates(x, 6)
    unknowns = [vr3[f"der({s})"] for s in ("vx", "vy", "yaw_rate")] + [vr3["ax"]]
    knowns = [vr3["vx"], vr3["vy"], vr3["yaw_rate"], vr3["omega_L"], vr3["omega_R"]]
    J = np.array([fmu.getDirectionalDerivative(unknowns, [k], [1.0]) for k in knowns]).T
    seed = [1.0, -0.5, 2.0, 0.25]
    # fmpy's default nSensitivity for the adjoint is len(unknowns): give it (FMI 3.0: one per known).
    adj = fmu.getAdjointDerivative(unknowns, knowns, seed, nSensitivity=len(knowns))
    np.testing.assert_allclose(adj, np.array(seed) @ J, rtol=1e-15, atol=1e-15)
    assert np.any(J != 0)
    log = Log()
    fmu2 = make("me", md3, unzip3, log)
    fmu2.enterInitializationMode(startTime=0.0)
    assert fails(fmu2.getAdjointDerivative, unknowns, knowns, seed) == 3
    assert any("nSensitivity = 4" in m for m in log.errors())
    fmu.freeInstance()
    fmu2.freeInstance()


def test_a_wrong_token_is_refused_with_a_message(md3, unzip3):
    log = Log()
    with pytest.raises(Exception, match="Failed to instantiate"):
        make("cs", md3, unzip3, log, token="{00000000-0000-0000-0000-000000000000}")
    assert any("does not match the token" in m for m in log.errors())
    with pytest.raises(Exception, match="Failed to instantiate"):
        make("cs", md3, unzip3, log, requiredIntermediateVariables=[0])
    assert any("intermediateUpdate" in m for m in log.errors())


def test_event_mode_of_co_simulation(md3, unzip3, vr3):
    fmu = make("cs", md3, unzip3, eventModeUsed=True)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.setFloat64([vr3["omega_L"], vr3["omega_R"]], [4.0, 4.0])
    assert fmu.updateDiscreteStates() == (False, False, False, False, False, 0.0)
    fmu.enterStepMode()
    fmu.doStep(0.0, 10.0)
    x = fmu.getFloat64([vr3["X"]])[0]
    assert abs(x - 0.99363) < 1e-5, x
    fmu.freeInstance()
