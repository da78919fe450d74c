"""The modelDescription.xml written from typed structs (fmi2_description::xml),
round-tripped through fmpy's reader, for both FMUs built from the FMI layer:
dist/TrackedVehicle.fmu ($TV_FMU) and dist/Feedthrough.fmu
($TV_FEEDTHROUGH_FMU).

- fmpy reads every attribute the generator wrote, with the same value
  (compared with an independent parse of the same file by xml.etree);
- fmpy's validator finds no problem;
- the binary agrees with the XML, as fmpy sees both: every start value
  read back from a fresh instance, and every declared min/max is the FMU's
  set-time check (just outside is refused with a message naming the range,
  the bounds themselves are accepted). Both come from the one declaration.
"""

import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _fmus():
    return [
        Path(os.environ.get("TV_FMU", ROOT / "dist" / "TrackedVehicle.fmu")),
        Path(os.environ.get("TV_FEEDTHROUGH_FMU", ROOT / "dist" / "Feedthrough.fmu")),
    ]


@pytest.fixture(params=_fmus(), ids=lambda p: p.stem)
def fmu(request):
    path = request.param
    if not path.is_file():
        pytest.fail(f"FMU not found at {path}: build it with `make fmu`", pytrace=False)
    return str(path)


def _raw(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _float(s):
    return None if s is None else float(s)


def _bool(s):
    return None if s is None else {"true": True, "false": False}[s]


def test_fmpy_reads_what_the_generator_wrote(fmu):
    from fmpy import read_model_description

    md = read_model_description(fmu)
    root = _raw(fmu)
    assert md.fmiVersion == root.get("fmiVersion") == "2.0"
    assert md.guid == root.get("guid")
    assert md.modelName == root.get("modelName")
    assert md.description == root.get("description")
    assert md.generationTool == root.get("generationTool")
    assert md.variableNamingConvention == "flat"
    assert md.numberOfEventIndicators == int(root.get("numberOfEventIndicators"))
    me_el = root.find("ModelExchange")
    assert (md.modelExchange is None) == (me_el is None)
    if me_el is not None:
        me = md.modelExchange
        assert me.modelIdentifier == me_el.get("modelIdentifier")
        # (fmpy 0.3.32 reads completedIntegratorStepNotNeeded into needsCompletedIntegratorStep, inverted.)
        assert me.needsCompletedIntegratorStep == (not _bool(me_el.get("completedIntegratorStepNotNeeded")))
        for attr in ["needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
                     "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate", "canSerializeFMUstate",
                     "providesDirectionalDerivative"]:
            assert getattr(me, attr) == _bool(me_el.get(attr)), attr
        ders = [d.variable.name for d in md.derivatives]
        assert ders == [root.findall("ModelVariables/ScalarVariable")[int(u.get("index")) - 1].get("name")
                        for u in root.findall("ModelStructure/Derivatives/Unknown")]

    cs_el = root.find("CoSimulation")
    cs = md.coSimulation
    assert cs.modelIdentifier == cs_el.get("modelIdentifier")
    for attr in [
        "needsExecutionTool",
        "canHandleVariableCommunicationStepSize",
        "canInterpolateInputs",
        "canBeInstantiatedOnlyOncePerProcess",
        "canNotUseMemoryManagementFunctions",
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
        "providesDirectionalDerivative",
    ]:
        assert getattr(cs, attr) == _bool(cs_el.get(attr)), attr
    assert cs.maxOutputDerivativeOrder == int(cs_el.get("maxOutputDerivativeOrder"))

    de_el = root.find("DefaultExperiment")
    de = md.defaultExperiment
    for attr in ["startTime", "stopTime", "tolerance", "stepSize"]:
        assert _float(getattr(de, attr)) == _float(de_el.get(attr)), attr

    units = root.findall("UnitDefinitions/Unit")
    assert [u.name for u in md.unitDefinitions] == [u.get("name") for u in units]
    for u, el in zip(md.unitDefinitions, units):
        base = el.find("BaseUnit")
        for exp in ["kg", "m", "s", "rad", "A", "K", "mol", "cd"]:
            assert getattr(u.baseUnit, exp) == int(base.get(exp, "0")), (u.name, exp)

    cats = root.findall("LogCategories/Category")
    assert [(c.name, c.description) for c in md.logCategories] == [(c.get("name"), c.get("description")) for c in cats]
    names = [c.name for c in md.logCategories]
    for required in ["logEvents", "logStatusWarning", "logStatusError", "logAll"]:
        assert required in names

    svs = root.findall("ModelVariables/ScalarVariable")
    assert len(md.modelVariables) == len(svs) > 0
    for v, el in zip(md.modelVariables, svs):
        (ty,) = list(el)
        assert v.name == el.get("name")
        assert v.valueReference == int(el.get("valueReference"))
        assert v.description == el.get("description")
        assert v.causality == el.get("causality")
        assert v.variability == el.get("variability")
        if el.get("initial") is not None:  # (absent: fmpy fills in its default)
            assert v.initial == el.get("initial"), v.name
        assert v.type == ty.tag, v.name
        if ty.tag == "Real":
            for attr in ["start", "min", "max"]:
                assert _float(getattr(v, attr)) == _float(ty.get(attr)), (v.name, attr)
            assert v.unit == ty.get("unit"), v.name
        elif ty.tag == "Integer":
            for attr in ["start", "min", "max"]:
                got, want = getattr(v, attr), ty.get(attr)
                assert (None if got is None else int(got)) == (None if want is None else int(want)), (v.name, attr)
        elif ty.tag == "Boolean":
            got = v.start
            assert (None if got is None else str(got).lower() in ("true", "1")) == _bool(ty.get("start")), v.name
    # Value references are unique across types (the declaration's rule).
    refs = [v.valueReference for v in md.modelVariables]
    assert len(set(refs)) == len(refs)

    index = {i + 1: v.name for i, v in enumerate(md.modelVariables)}
    outputs = [int(u.get("index")) for u in root.findall("ModelStructure/Outputs/Unknown")]
    assert [o.variable.name for o in md.outputs] == [index[i] for i in outputs]
    assert [o.variable.name for o in md.outputs] == [v.name for v in md.modelVariables if v.causality == "output"]
    initial = [int(u.get("index")) for u in root.findall("ModelStructure/InitialUnknowns/Unknown")]
    assert [u.variable.name for u in md.initialUnknowns] == [index[i] for i in initial]


def test_fmpy_validates_the_fmu(fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu) == []


@pytest.fixture
def slave(fmu):
    import shutil
    import tempfile

    from conftest import Log
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    d = tempfile.mkdtemp(prefix="md_rt_")
    extract(fmu, d)
    made = []

    def make():
        s = FMU2Slave(
            guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="rt"
        )
        # A logger of our own, kept alive with the slave (fmpy's logger proxy
        # keeps the last logger it was given: its default one may be stale).
        log = Log()
        s.instantiate(callbacks=log.callbacks)
        made.append((s, log))
        s.test_log = log
        return s

    yield md, make
    for s, _ in made:
        s.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


def test_the_binary_starts_at_the_declared_start_values(slave):
    md, make = slave
    s = make()
    for v in md.modelVariables:
        if v.start is None:
            continue
        if v.type == "Real":
            assert s.getReal([v.valueReference]) == [float(v.start)], v.name
        elif v.type == "Integer":
            assert s.getInteger([v.valueReference]) == [int(v.start)], v.name
        elif v.type == "Boolean":
            assert s.getBoolean([v.valueReference]) == [str(v.start).lower() in ("true", "1")], v.name


def test_declared_ranges_are_the_binarys_checks(slave):
    from fmpy.fmi1 import FMICallException

    md, make = slave
    checked = 0
    for v in md.modelVariables:
        if v.causality != "parameter" or v.type not in ("Real", "Integer"):
            continue
        lo, hi = v.min, v.max
        cast = float if v.type == "Real" else int
        setter = "setReal" if v.type == "Real" else "setInteger"
        for bound, outside in [
            (lo, None if lo is None else (cast(lo) - max(abs(cast(lo)), 1e-3) * 0.5 if v.type == "Real" else cast(lo) - 1)),
            (hi, None if hi is None else (cast(hi) + max(abs(cast(hi)), 1e-3) * 0.5 if v.type == "Real" else cast(hi) + 1)),
        ]:
            if bound is None:
                continue
            s = make()
            getattr(s, setter)([v.valueReference], [cast(bound)])  # the bound itself is fine
            with pytest.raises(FMICallException):
                getattr(s, setter)([v.valueReference], [outside])
            assert any(f"{v.name} = " in m and "outside its declared range" in m for m in s.test_log.messages()), (
                v.name,
                s.test_log.records,
            )
            checked += 1
    assert checked >= 2
