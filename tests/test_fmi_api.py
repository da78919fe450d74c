"""The FMI 2.0 Co-Simulation API of the built FMU, through fmpy's low-level
FMU2Slave: validation, exported symbols, instantiation checks, call sequences,
argument checks, logging, status queries, refused optional functions."""

import math
import shutil
import subprocess
from ctypes import byref, c_int, c_void_p
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CoSimulation, fmi2ModelExchange

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3

# The 10 Model Exchange functions of FMI 2.0 (the FMU has both interfaces).
FMI2_ME_FUNCTIONS = {
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep",
    "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetEventIndicators",
    "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates",
}

# The 25 common and 9 Co-Simulation functions of FMI 2.0.
FMI2_CS_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep",
    "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}


def init(s, stop=None):
    s.setupExperiment(startTime=0.0, stopTime=stop)
    s.enterInitializationMode()
    s.exitInitializationMode()


def run(s, vr, n=50, h=0.01, omegas=(4.0, 2.0)):
    """Steps with the given inputs; returns X, Y, psi at the end."""
    s.setReal([vr["omega_L"], vr["omega_R"]], list(omegas))
    for k in range(n):
        s.doStep(k * h, h)
    return s.getReal([vr["X"], vr["Y"], vr["psi"]])


def fresh_result(make_slave, vr, **kw):
    s, _ = make_slave("reference")
    init(s)
    return run(s, vr, **kw)


def expect_error(call, status=ERROR):
    with pytest.raises(FMICallException) as e:
        call()
    assert e.value.status == status, str(e.value)


# --- the FMU as a whole -------------------------------------------------------

def test_validate_fmu_has_no_problems(fmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu_path) == []


def test_model_description_declares_the_capabilities_the_binary_implements(model_description):
    cs = model_description.coSimulation
    assert cs.modelIdentifier == "TrackedVehicle"
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.canInterpolateInputs
    assert cs.providesDirectionalDerivative
    assert cs.maxOutputDerivativeOrder in (0, None)
    me = model_description.modelExchange
    assert me.modelIdentifier == cs.modelIdentifier
    assert me.providesDirectionalDerivative and me.canGetAndSetFMUstate and me.canSerializeFMUstate
    names = {getattr(c, "name", c) for c in model_description.logCategories}
    assert names >= {"logEvents", "logStatusWarning", "logStatusError", "logAll"}


def test_binary_exports_exactly_the_fmi2_functions(unzipdir):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not installed")
    so = Path(unzipdir, "binaries", "linux64", "TrackedVehicle.so")
    out = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert names == FMI2_CS_FUNCTIONS | FMI2_ME_FUNCTIONS


def test_version_and_platform(make_slave):
    s, _ = make_slave()
    assert s.getVersion() == "2.0"
    assert s.getTypesPlatform() == "default"


# --- fmi2Instantiate -------------------------------------------------------------

def _instantiate_raw(model_description, unzipdir, log, *, kind=fmi2CoSimulation, guid=None, resource=b"", name=b"x", logging_on=0):
    from fmpy.fmi2 import FMU2Slave

    s = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                  modelIdentifier=model_description.coSimulation.modelIdentifier)
    guid = model_description.guid.encode() if guid is None else guid
    c = s.fmi2Instantiate(name, kind, guid, resource, byref(log.callbacks), 0, logging_on)
    return s, c


def test_instantiate_rejects_wrong_guid_and_accepts_both_interfaces(model_description, unzipdir):
    from conftest import Log

    for kw, word in [
        (dict(guid=b"{00000000-0000-0000-0000-000000000000}"), "GUID"),
        (dict(kind=fmi2ModelExchange, resource=b"file:///tmp"), None),
        (dict(kind=7), "unknown fmuType 7"),
        (dict(name=None), "instanceName is NULL"),
        (dict(guid=None, resource=b"file:///tmp"), None),
    ]:
        log = Log()
        s, c = _instantiate_raw(model_description, unzipdir, log, **kw)
        if word is None:
            assert c is not None
            s.fmi2FreeInstance(c)
        else:
            assert c is None, kw
            assert any(word in m for m in log.messages(ERROR)), (kw, log.records)
            assert all(r[2] == "logStatusError" for r in log.records)
        s.freeLibrary()


@pytest.mark.parametrize("resource, warning", [
    (None, "fmuResourceLocation is NULL"),
    (b"http://example.org/r", "not a file: URI"),
    (b"file:///tmp/a%20b/resources", None),
    (b"file:/tmp/resources", None),
])
def test_instantiate_tolerates_odd_resource_locations(model_description, unzipdir, vr, resource, warning):
    from conftest import Log
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    log = Log()
    s, c = _instantiate_raw(model_description, unzipdir, log, resource=resource, logging_on=1)
    try:
        assert c is not None
        warnings = log.messages(WARNING)
        if warning is None:
            assert warnings == []
        else:
            assert any(warning in m for m in warnings), log.records
        # The instance works.
        s.component = c
        init(s)
        s.doStep(0.0, 0.1)
    finally:
        s.fmi2FreeInstance(c)
        s.freeLibrary()


def test_null_component_is_an_error_without_crash(make_slave):
    s, log = make_slave()
    # The raw functions, without fmpy's wrappers.
    assert s._functions["fmi2DoStep"](None, 0.0, 0.1, 1) == ERROR
    for f in ["fmi2EnterInitializationMode", "fmi2Reset", "fmi2Terminate", "fmi2CancelStep"]:
        assert s._functions[f](None) == ERROR
    s._functions["fmi2FreeInstance"](None)  # no-op
    assert log.records == []


# --- call sequences -----------------------------------------------------------------

ILLEGAL = {
    "DoStep in Instantiated": lambda s, vr: s.doStep(0.0, 0.1),
    "DoStep in InitializationMode": lambda s, vr: (s.enterInitializationMode(), s.doStep(0.0, 0.1)),
    "ExitInitializationMode twice": lambda s, vr: (init(s), s.exitInitializationMode()),
    "EnterInitializationMode twice": lambda s, vr: (s.enterInitializationMode(), s.enterInitializationMode()),
    "SetupExperiment in InitializationMode": lambda s, vr: (s.enterInitializationMode(), s.setupExperiment(startTime=0.0)),
    "SetReal on a parameter after init": lambda s, vr: (init(s), s.setReal([vr["m"]], [2.0])),
    "SetInteger on a parameter after init": lambda s, vr: (init(s), s.setInteger([vr["solver"]], [0])),
    "SetBoolean on a parameter after init": lambda s, vr: (init(s), s.setBoolean([vr["coupling"]], [False])),
    "Terminate in Instantiated": lambda s, vr: s.terminate(),
    "DoStep after Terminate": lambda s, vr: (init(s), s.terminate(), s.doStep(0.0, 0.1)),
    "SetReal after Terminate": lambda s, vr: (init(s), s.terminate(), s.setReal([vr["omega_L"]], [1.0])),
    "CancelStep (no asynchronous step)": lambda s, vr: (init(s), s.cancelStep()),
    "GetRealStatus in Instantiated": lambda s, vr: s.getRealStatus(2),
}


@pytest.mark.parametrize("case", ILLEGAL)
def test_illegal_call_sequence_is_refused_then_reset_recovers(make_slave, vr, case):
    s, log = make_slave()
    expect_error(lambda: ILLEGAL[case](s, vr))
    assert any("Illegal call sequence" in m for m in log.messages(ERROR)), log.records
    assert all(r[2] == "logStatusError" for r in log.records if r[1] == ERROR)
    # fmi2Error: the instance is in the Error state; it does not continue...
    expect_error(lambda: init(s))
    # ...but its values can still be read, and Reset brings it back.
    s.getReal([vr["X"]])
    s.reset()
    init(s)
    assert run(s, vr) == fresh_result(make_slave, vr)


def test_legal_sequences_around_parameters_and_inputs(make_slave, vr, model_description):
    s, _ = make_slave()
    start = {v.name: v.start for v in model_description.modelVariables}
    # Getters before initialization give the start values.
    assert s.getReal([vr["m"]]) == [float(start["m"])]
    assert s.getInteger([vr["solver"]]) == [int(start["solver"])]
    assert s.getBoolean([vr["coupling"]]) == [start["coupling"] == "true"]
    s.setReal([vr["m"], vr["omega_L"]], [1.7, 1.0])  # Instantiated: parameters and inputs
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["m"]], [1.7])  # InitializationMode: parameters too
    s.setInteger([vr["solver"]], [int(start["solver"])])
    s.setBoolean([vr["coupling"]], [True])
    s.exitInitializationMode()
    s.setReal([vr["omega_L"], vr["omega_R"]], [2.0, 2.0])  # stepping: inputs
    s.doStep(0.0, 0.1)
    assert s.getReal([vr["omega_L"]]) == [2.0]
    s.terminate()
    s.getReal([vr["X"]])  # getters after Terminate are allowed


def test_outputs_can_never_be_set(make_slave, vr):
    s, log = make_slave()
    expect_error(lambda: s.setReal([vr["X"]], [1.0]))
    assert any("X (value reference" in m and "output" in m for m in log.messages(ERROR))


# --- bad arguments ----------------------------------------------------------------------

BAD = {
    "unknown value reference in GetReal": (lambda s, vr: s.getReal([9999]), "9999"),
    "unknown value reference in SetReal": (lambda s, vr: s.setReal([vr["omega_L"], 4242], [1.0, 1.0]), "4242"),
    "Real reference used as Integer": (lambda s, vr: s.getInteger([vr["omega_L"]]), "no Integer variable"),
    "negative step": (lambda s, vr: s.doStep(0.0, -0.1), "communicationStepSize"),
    "zero step": (lambda s, vr: s.doStep(0.0, 0.0), "communicationStepSize"),
    "NaN step": (lambda s, vr: s.doStep(0.0, math.nan), "communicationStepSize"),
    "wrong communication point": (lambda s, vr: (s.doStep(0.0, 0.1), s.doStep(0.3, 0.1)), "differs from the instance time"),
    "NaN input": (lambda s, vr: s.setReal([vr["omega_L"]], [math.nan]), "omega_L"),
    "step beyond stop time": (lambda s, vr: s.doStep(0.0, 20.0), "stopTime"),
    "unknown log category": (lambda s, vr: s.setDebugLogging(True, ["logNoSuchThing"]), "logNoSuchThing"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_argument_is_an_error_and_reset_recovers(make_slave, vr, case):
    s, log = make_slave()
    init(s, stop=10.0)
    call, word = BAD[case]
    expect_error(lambda: call(s, vr))
    assert any(word in m for m in log.messages(ERROR)), log.records
    expect_error(lambda: s.doStep(0.0, 0.1))  # in the Error state now
    s.reset()
    init(s)
    assert run(s, vr) == fresh_result(make_slave, vr)


def test_null_arrays(make_slave, vr):
    s, log = make_slave()
    init(s)
    get_real = s._functions["fmi2GetReal"]
    assert get_real(s.component, None, 0, None) == OK  # nvr == 0 with NULL is fine
    assert get_real(s.component, None, 1, None) == ERROR
    assert any("NULL" in m for m in log.messages(ERROR))


# --- logging ----------------------------------------------------------------------------

def test_quiet_by_default_errors_always_reported(make_slave, vr):
    s, log = make_slave(logging_on=False)
    init(s)
    run(s, vr, n=5)
    assert log.records == []
    expect_error(lambda: s.getReal([777]))
    assert len(log.records) == 1 and log.records[0][1] == ERROR
    assert log.records[0][0] == "inst"


def test_debug_logging_categories(make_slave, vr):
    s, log = make_slave(logging_on=False)
    s.setDebugLogging(True, ["logAll"])
    init(s)
    traced = [r[3] for r in log.records if r[2] == "logAll"]
    assert any(m.startswith("fmi2EnterInitializationMode") for m in traced)
    assert any(m.startswith("fmi2ExitInitializationMode") for m in traced)
    # Everything off, errors included.
    s.setDebugLogging(False, [])
    log.clear()
    expect_error(lambda: s.getReal([777]))
    assert log.records == []


def test_messages_are_not_format_strings(make_slave):
    s, log = make_slave()
    expect_error(lambda: s.setDebugLogging(True, ["%s%s%n%d"]))
    assert any('"%s%s%n%d"' in m for m in log.messages(ERROR)), log.records


# --- status, refused optional functions ---------------------------------------------

def test_status_queries(make_slave, vr):
    s, _ = make_slave()
    init(s)
    run(s, vr, n=7, h=0.01)
    assert s.getRealStatus(2) == pytest.approx(0.07, abs=1e-15)  # fmi2LastSuccessfulTime
    assert s.getBooleanStatus(3) is False  # fmi2Terminated
    expect_error(lambda: s.getStatus(0), DISCARD)  # fmi2DoStepStatus: no asynchronous step
    expect_error(lambda: s.getStringStatus(1), DISCARD)  # fmi2PendingStatus
    expect_error(lambda: s.getIntegerStatus(0), DISCARD)
    # Discard is not an error: the instance continues.
    s.doStep(0.07, 0.01)


@pytest.mark.parametrize("call, word", [
    (lambda s, vr: s.setRealInputDerivatives([vr["omega_L"]], [1], [0.5]), "canInterpolateInputs"),
    (lambda s, vr: s.getRealOutputDerivatives([vr["X"]], [1]), "maxOutputDerivativeOrder"),
])
def test_unsupported_optional_functions_say_so(make_slave, vr, call, word):
    # (fmi2GetDirectionalDerivative is provided: tests/test_model_exchange.py,
    # tests/test_casadi.py, fmu/tests/model_exchange.rs.)
    s, log = make_slave()
    init(s)
    expect_error(lambda: call(s, vr))
    assert any(word in m for m in log.messages(ERROR)), log.records


def test_get_string_with_no_string_variables(make_slave):
    s, log = make_slave()
    init(s)
    assert s.getString([]) == []
    expect_error(lambda: s.getString([400]))
    assert any("400" in m for m in log.messages(ERROR))
