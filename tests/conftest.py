"""Fixtures for the tests of the built FMU (dist/TrackedVehicle.fmu or $TV_FMU)."""

import os
import shutil
import tempfile
from ctypes import byref
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_path() -> str:
    path = Path(os.environ.get("TV_FMU", ROOT / "dist" / "TrackedVehicle.fmu"))
    if not path.is_file():
        pytest.fail(
            f"FMU not found at {path}: build it with `make fmu` (or set TV_FMU to the .fmu to test)",
            pytrace=False,
        )
    return str(path)


@pytest.fixture(scope="session")
def model_description(fmu_path):
    from fmpy import read_model_description

    return read_model_description(fmu_path)


@pytest.fixture(scope="session")
def unzipdir(fmu_path):
    from fmpy import extract

    d = tempfile.mkdtemp(prefix="tv_fmu_")
    extract(fmu_path, d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def vr(model_description):
    """Value reference by variable name."""
    return {v.name: v.valueReference for v in model_description.modelVariables}


#: every Log ever made: fmpy's native logger proxy is one per process and keeps pointing
#: at the last callbacks registered, so a collected Log would leave it dangling (a segfault
#: when an FMU logs later in the same pytest process, e.g. in the harness tests).
_LOGS_ALIVE: list = []


class Log:
    """A logger for FMU2Slave that keeps every message (formatted by fmpy's
    native proxy, which expands the variadic arguments). Kept alive for the session."""

    def __init__(self):
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        self.records = []  # (instance name, status, category, message)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))
        _LOGS_ALIVE.append(self)

    def _log(self, env, instance_name, status, category, message):
        dec = lambda b: b.decode("utf-8", "replace") if b is not None else None
        self.records.append((dec(instance_name), status, dec(category), dec(message)))

    def messages(self, status=None):
        return [r[3] for r in self.records if status is None or r[1] == status]

    def clear(self):
        self.records.clear()


@pytest.fixture
def make_slave(model_description, unzipdir):
    """make_slave(name="i", logging_on=False) -> (FMU2Slave instantiated, Log).
    Every slave made is freed at the end of the test."""
    from fmpy.fmi2 import FMU2Slave

    made = []

    def make(name="inst", logging_on=False):
        log = Log()
        s = FMU2Slave(
            guid=model_description.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=model_description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        s.instantiate(callbacks=log.callbacks, loggingOn=logging_on)
        made.append(s)
        return s, log

    yield make
    for s in made:
        s.freeInstance()
