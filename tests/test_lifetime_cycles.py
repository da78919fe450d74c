"""Instantiate / step / free, thousands of times in one process.

Resident memory must stay flat: the growth over the second half of the
cycles (after allocator warm-up) must be small. The figures are printed
(`pytest -s` shows them).

TV_LIFETIME_CYCLES sets the number of instantiate/free cycles (default
10000, about 5 s); libcosim runs a quarter of them (whole executions), the
load/unload test a tenth (dlopen/dlclose each time).
"""

import os
import zipfile

import psutil
import pytest

CYCLES = int(os.environ.get("TV_LIFETIME_CYCLES", "10000"))
# Growth allowed over the second half of the run: far below what a leak of
# one instance (or one state blob) per cycle would give over 1000+ cycles.
MAX_GROWTH_KB = 2048


def rss_kb():
    return psutil.Process().memory_info().rss // 1024


def check_flat(label, samples):
    """samples: [(cycle, rss_kb)]; compare the middle with the end."""
    mid = samples[len(samples) // 2][1]
    end = samples[-1][1]
    first = samples[0][1]
    print(f"\n{label}: {samples[-1][0]} cycles, RSS after first cycle {first} kB, "
          f"at half {mid} kB, at end {end} kB, growth over second half {end - mid} kB")
    assert end - mid <= MAX_GROWTH_KB, f"{label}: RSS grew by {end - mid} kB over the second half: {samples}"


def test_fmpy_instantiate_step_free_cycles(model_description, unzipdir):
    from fmpy.fmi2 import FMU2Slave

    fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir, modelIdentifier=model_description.coSimulation.modelIdentifier, instanceName="cycle")
    by_name = {v.name: v.valueReference for v in model_description.modelVariables}
    vin = [by_name["omega_L"], by_name["omega_R"]]
    vout = [by_name[n] for n in ["X", "Y", "psi", "vx"]]
    samples = []
    first = None
    step = 0.05
    for i in range(CYCLES):
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t = 0.0
        for k in range(4):
            fmu.setReal(vin, [4.0, 2.0 + k])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            t += step
        # exercise the FMU-state allocations too
        s = fmu.getFMUstate()
        blob = fmu.serializeFMUstate(s)
        s2 = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(s2)
        fmu.freeFMUstate(s)
        fmu.freeFMUstate(s2)
        y = fmu.getReal(vout)
        if first is None:
            first = y
        assert y == first, f"cycle {i}: {y} != {first}"
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)
        if i == 0 or (i + 1) % max(1, CYCLES // 10) == 0:
            samples.append((i + 1, rss_kb()))
    fmu.freeLibrary()
    check_flat("fmpy FMU2Slave instantiate/step/free", samples)


def test_fmpy_load_unload_library_cycles(model_description, unzipdir):
    """The whole importer life: dlopen, instantiate, step, free, dlclose."""
    from fmpy.fmi2 import FMU2Slave

    n = max(10, CYCLES // 10)
    samples = []
    for i in range(n):
        fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir, modelIdentifier=model_description.coSimulation.modelIdentifier, instanceName="load")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
        fmu.terminate()
        fmu.freeInstance()  # also unloads the library
        if i == 0 or (i + 1) % max(1, n // 10) == 0:
            samples.append((i + 1, rss_kb()))
    check_flat("fmpy load/instantiate/free/unload", samples)


def quiet_libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)


def test_libcosim_execution_cycles(fmu_path, model_description, tmp_path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    quiet_libcosim()
    # libcosim unzips the FMU for every execution: a copy with this platform's binary only
    # (the win64 DLL would double the unzip; what is cycled here is the linux64 binary).
    fmu_copy = tmp_path / "TrackedVehicle.fmu"
    with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(fmu_copy, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/") or info.filename.startswith("binaries/linux64/"):
                dst.writestr(info, src.read(info))
    by_name = {v.name: v.valueReference for v in model_description.modelVariables}
    vin = [by_name["omega_L"], by_name["omega_R"]]
    n = max(10, CYCLES // 4)
    samples = []
    first = None
    for i in range(n):
        ex = CosimExecution.from_step_size(step_size=50_000_000)
        slave = CosimLocalSlave(fmu_path=str(fmu_copy), instance_name="tv")
        idx = ex.add_local_slave(local_slave=slave)
        obs = CosimObserver.create_last_value()
        ex.add_observer(observer=obs)
        man = CosimManipulator.create_override()
        ex.add_manipulator(manipulator=man)
        man.slave_real_values(idx, vin, [4.0, 2.0])
        assert ex.step(4)
        x = obs.last_real_values(idx, [by_name["X"]])
        if first is None:
            first = x
        assert x == first
        del man, obs, slave, ex
        if i == 0 or (i + 1) % max(1, n // 10) == 0:
            samples.append((i + 1, rss_kb()))
    check_flat("libcosim execution create/step/destroy", samples)
