"""The FMI 3.0 FMU (dist/fmi3/TrackedVehicle.fmu, issue 17) through fmpy and fmi-sim,
against the FMI 2.0 FMU built from the same declaration and model code:

- fmpy's validator finds nothing in either FMU (the FMI 2.0 one now carries the
  reference results too);
- the FMI 3.0 modelDescription.xml has the FMI 2.0 one's variables (value references,
  causality, variability, start, min, max, units, descriptions) as typed FMI 3.0 variables,
  plus what FMI 3.0 requires (time, the event indicators);
- fmpy's Co-Simulation of both FMUs agrees to 1e-12 (it is bitwise equal) on the paper's
  manoeuvres, a stop-and-go and a reversal, with both solvers; fmpy's Model Exchange
  (CVode, rtol 1e-10) to 1e-9 m, with both lateral laws;
- the reference results (FMI-LS-REF) in both FMUs: the manifest as the layered standard
  defines it, every file it names, and fmpy's runs equal to the CSVs;
- fmi-sim 0.7.0 (its `fmi3` feature is a default one) runs the FMI 3.0 FMU in both
  interfaces and agrees with its run of the FMI 2.0 FMU.

The largest differences are printed (pytest -s).
"""

import io
import os
import re
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
T_END = 10.0
DT = 0.01
LS_REF = "extra/org.fmi-standard.fmi-ls-ref"


@pytest.fixture(scope="session")
def fmu3_path() -> str:
    path = Path(os.environ.get("TV_FMU3", ROOT / "dist" / "fmi3" / "TrackedVehicle.fmu"))
    if not path.is_file():
        pytest.fail(f"FMI 3.0 FMU not found at {path}: build it with `make fmi3` (or set TV_FMU3)", pytrace=False)
    return str(path)


#: name -> (input steps [(t, omega_L, omega_R)], V0)
RUNS = {
    "forward 4/4": ([(0.0, 4.0, 4.0)], 0.228),
    "right 4/2": ([(0.0, 4.0, 2.0)], 0.228),
    "left 2/4": ([(0.0, 2.0, 4.0)], 0.228),
    "stop-and-go": ([(float(k), 1.0, 0.6) if k % 2 == 0 else (float(k), 0.0, 0.0) for k in range(10)], 0.0),
    "reversal": ([(0.0, 4.0, 3.0), (3.0, -4.0, -3.0)], 0.228),
}


def inputs(steps):
    """fmpy's input table: each step a repeated time (a time event)."""
    rows = []
    for k, (t, wl, wr) in enumerate(steps):
        if k:
            rows.append((t, steps[k - 1][1], steps[k - 1][2]))
        rows.append((t, wl, wr))
    rows.append((T_END, steps[-1][1], steps[-1][2]))
    return np.array(rows, dtype=[("time", float), ("omega_L", float), ("omega_R", float)])


def outputs_of(path):
    from fmpy import read_model_description

    return [v.name for v in read_model_description(path).modelVariables if v.causality == "output"]


def run(path, name, **kw):
    from fmpy import simulate_fmu

    steps, v0 = RUNS[name]
    start = {"V0": v0, **kw.pop("start_values", {})}
    return simulate_fmu(path, stop_time=T_END, output_interval=DT, input=inputs(steps), start_values=start, **kw)


def max_diff(a, b, names):
    assert len(a) == len(b) and np.array_equal(a["time"], b["time"]), "different output grids"
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in names)


def test_fmpy_validates_both_fmus(fmu3_path, fmu_path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu3_path) == []
    assert validate_fmu(fmu_path) == []


def test_the_fmi3_model_description(fmu3_path):
    from fmpy import read_model_description

    md = read_model_description(fmu3_path)
    assert md.fmiVersion == "3.0"
    assert len(md.instantiationToken) == 38 and md.instantiationToken.startswith("{")
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "TrackedVehicle"
    assert md.scheduledExecution is None
    for itf in (md.modelExchange, md.coSimulation):
        assert itf.canGetAndSetFMUstate and itf.canSerializeFMUstate
        # (fmpy 0.3.32 keeps FMI 2.0's providesDirectionalDerivative and does not read FMI 3.0's
        # providesDirectionalDerivatives: checked in the XML below.)
        assert itf.providesAdjointDerivatives
    assert md.coSimulation.canHandleVariableCommunicationStepSize and md.coSimulation.hasEventMode
    # fmpy then calls fmi3CompletedIntegratorStep, which marks the point for the rest projection.
    assert md.modelExchange.needsCompletedIntegratorStep
    # The attributes as FMI 3.0 spells them, only the flags that are true.
    with zipfile.ZipFile(fmu3_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    flags = {"canGetAndSetFMUState", "canSerializeFMUState", "providesDirectionalDerivatives", "providesAdjointDerivatives"}
    assert set(root.find("ModelExchange").attrib) == {"modelIdentifier", "needsCompletedIntegratorStep"} | flags
    assert root.find("ModelExchange").get("needsCompletedIntegratorStep") == "true"
    assert set(root.find("CoSimulation").attrib) == {"modelIdentifier", "canHandleVariableCommunicationStepSize", "hasEventMode"} | flags
    assert all(root.find(e).get(f) == "true" for e in ("ModelExchange", "CoSimulation") for f in flags)
    v = {x.name: x for x in md.modelVariables}
    assert v["time"].causality == "independent" and v["time"].type == "Float64"
    assert v["omega_L"].type == "Float64" and v["omega_L"].declaredType.unit == "rad/s"
    assert v["traction_law"].type == "Enumeration" and v["traction_law"].declaredType.name == "TractionLaw"
    assert [i.name for i in v["lateral_law"].declaredType.items] == ["Coulomb", "ShearDisplacement"]
    assert v["coupling"].type == "Boolean"
    assert [s.variable.name for s in md.eventIndicators] == [f"eventIndicator[{k}]" for k in range(1, 7)]
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["X", "Y", "psi", "vx", "vy", "yaw_rate"]
    deps = {d.variable.name: sorted(x.name for x in d.dependencies) for d in md.derivatives}
    assert deps["der(X)"] == ["psi", "vx", "vy"]
    out = {o.variable.name: sorted(x.name for x in o.dependencies) for o in md.outputs}
    assert out["X"] == ["X"]
    # FMI 3.0 counts parameters among the knowns: slip_L depends on r, b and v_eps too.
    assert out["slip_L"] == sorted(["vx", "yaw_rate", "omega_L", "r", "b", "v_eps"])
    with zipfile.ZipFile(fmu3_path) as z:
        names = z.namelist()
    assert "binaries/x86_64-linux/TrackedVehicle.so" in names
    assert not [n for n in names if n.startswith("binaries/") and n.split("/")[1] in ("linux64", "win64", "darwin64")]


INT32 = {"n_wheels"}


def test_the_same_declaration_as_the_fmi2_fmu(fmu3_path, fmu_path):
    from fmpy import read_model_description

    m2, m3 = read_model_description(fmu_path), read_model_description(fmu3_path)
    v3 = {v.name: v for v in m3.modelVariables}
    wording = {"fmi2SetupExperiment": "fmi3EnterInitializationMode", "fmi2NewDiscreteStates": "fmi3UpdateDiscreteStates"}
    for a in m2.modelVariables:
        b = v3[a.name]
        assert (b.valueReference, b.causality, b.variability) == (a.valueReference, a.causality, a.variability), a.name
        assert b.start == a.start, a.name
        if b.type == "Enumeration":
            # FMI 2.0's Integer range is the items' values.
            values = [int(i.value) for i in b.declaredType.items]
            assert (str(min(values)), str(max(values))) == (a.min, a.max), a.name
        else:
            assert b.min == a.min and b.max == a.max, a.name
        unit = b.declaredType.unit if b.declaredType is not None and b.type == "Float64" else b.unit
        assert unit == a.unit, a.name
        desc = a.description
        for k, w in wording.items():
            desc = desc.replace(k, w)
        assert b.description == desc, a.name
        # The declaration's integers are enumerations but for n_wheels (a plain Int32).
        kind = {"Real": "Float64", "Boolean": "Boolean"}.get(a.type, "Int32" if a.name in INT32 else "Enumeration")
        assert b.type == kind, a.name
    extra = sorted(set(v3) - {v.name for v in m2.modelVariables})
    assert extra == sorted(["time"] + [f"eventIndicator[{k}]" for k in range(1, 7)])


@pytest.mark.parametrize("solver", [0, 1])
def test_cosimulation_agrees_with_the_fmi2_fmu(fmu3_path, fmu_path, solver):
    names = outputs_of(fmu_path)
    worst = 0.0
    for name in RUNS:
        a = run(fmu_path, name, output=names, start_values={"solver": solver})
        b = run(fmu3_path, name, output=names, start_values={"solver": solver})
        d = max_diff(a, b, names)
        worst = max(worst, d)
        assert d <= 1e-12, f"{name}: {d:e}"
    print(f"FMI 3.0 vs FMI 2.0, Co-Simulation, solver {solver}: largest difference over {len(RUNS)} runs and "
          f"{len(names)} outputs {worst:.1e}")


@pytest.mark.parametrize("lateral_law", [0, 1])
def test_model_exchange_cvode_agrees_with_the_fmi2_fmu(fmu3_path, fmu_path, lateral_law):
    worst = 0.0
    for name in RUNS:
        kw = dict(fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, output=["X", "Y", "psi"],
                  start_values={"lateral_law": lateral_law})
        a, b = run(fmu_path, name, **kw), run(fmu3_path, name, **kw)
        d = max_diff(a, b, ["X", "Y"])
        worst = max(worst, d)
        assert d <= 1e-9, f"{name}: {d:e} m"
    print(f"FMI 3.0 vs FMI 2.0, Model Exchange (CVode 1e-10), lateral law {lateral_law}: largest |dX|, |dY| "
          f"{worst:.1e} m")


@pytest.mark.parametrize("which", ["fmi2", "fmi3"])
def test_reference_results_travel_with_the_fmu(fmu3_path, fmu_path, which):
    path = fmu_path if which == "fmi2" else fmu3_path
    with zipfile.ZipFile(path) as z:
        files = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(files[f"{LS_REF}/fmi-ls-manifest.xml"])
    ns = "{http://fmi-standard.org/fmi-ls-manifest}"
    assert root.tag == "fmiReferences"
    assert root.get(ns + "fmi-ls-name") == "org.fmi-standard.fmi-ls-ref"
    assert root.get(ns + "fmi-ls-version") == "1.0.0-alpha.1"
    assert root.get(ns + "fmi-ls-description") == "Layered Standard providing information on related files included in an FMU."
    related = root.findall("Related")
    roles = sorted(r.get("role") for r in related)
    assert roles == ["document"] + ["result"] * 3 + ["testcase"] * 3
    for r in related:
        target = os.path.normpath(f"{LS_REF}/{r.get('source')}")
        assert target in files, f"{r.get('source')} is not in the FMU"
        assert r.get("description")
    assert b"fmi-ls-ref.html" in files["documentation/index.html"]
    names = outputs_of(path)
    worst = 0.0
    for m, (wl, wr) in {"forward": (4, 4), "right": (4, 2), "left": (2, 4)}.items():
        ref = np.genfromtxt(io.BytesIO(files[f"{LS_REF}/{m}_out.csv"]), delimiter=",", names=True, deletechars="")
        assert list(ref.dtype.names) == ["time"] + names
        inp = np.genfromtxt(io.BytesIO(files[f"{LS_REF}/{m}_in.csv"]), delimiter=",", names=True)
        assert [tuple(r) for r in inp] == [(0.0, wl, wr), (T_END, wl, wr)]
        # The run the page describes: Co-Simulation, defaults, the inputs held, output interval 0.01 s.
        from fmpy import simulate_fmu

        u = np.array([(0.0, wl, wr)], dtype=[("time", float), ("omega_L", float), ("omega_R", float)])
        got = simulate_fmu(path, stop_time=T_END, output_interval=DT, input=u, output=names)
        d = max_diff(got, ref, names)
        worst = max(worst, d)
        assert d <= 1e-12, f"{m}: {d:e}"
    print(f"{which}: fmpy's runs against the shipped reference results: largest difference {worst:.1e}")


def fmi_sim():
    exe = os.environ.get("TV_FMI_SIM") or str(ROOT / "target" / "fmi-sim" / "bin" / "fmi-sim")
    if not Path(exe).is_file():
        pytest.skip("fmi-sim not installed: `make test` builds it into target/fmi-sim (or set TV_FMI_SIM)")
    return exe


def fmi_sim_run(exe, path, mode, h, tmp_path, tag):
    inp = tmp_path / "in.csv"
    inp.write_text("time,omega_L,omega_R\n0.0,4.0,2.0\n10.0,4.0,2.0\n")
    out = tmp_path / f"{tag}.csv"
    cmd = [exe, "-q", "--model", path, "-i", str(inp), "-o", str(out), mode, "--output-interval", repr(h)]
    if mode == "model-exchange":
        cmd += ["-n", "0"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"{cmd}: {p.stderr[-2000:]}"
    return np.genfromtxt(out, delimiter=",", names=True)


def fmu_for_fmi_sim(fmu3_path, tmp_path):
    """A copy of the FMI 3.0 FMU that fmi-sim 0.7.0 reads: its schema crate (fmi-schema 0.8.0,
    src/fmi3/unit.rs) names the BaseUnit's ampere and kelvin attributes `a` and `k`, where the
    FMI 3.0 schema has `A` and `K`, and refuses the standard's `A` ("unknown field"; its FMI 2.0
    schema has `A`). The copy renames the attribute in the XML, nothing else (the instantiation
    token is the FMU's own, so the binary accepts it)."""
    with zipfile.ZipFile(fmu3_path) as z:
        files = {n: z.read(n) for n in z.namelist()}
    xml = files["modelDescription.xml"].decode()
    renamed, n = re.subn(r'(<BaseUnit[^>]*) A="', r'\1 a="', xml)
    assert n == 3, "A, ohm, N.m/A have the ampere (current_L/R, R_a, k_t)"
    assert ' K="' not in renamed
    files["modelDescription.xml"] = renamed.encode()
    copy = tmp_path / "TrackedVehicle_fmi_sim.fmu"
    with zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in files.items():
            z.writestr(n, b)
    return str(copy)


def test_fmi_sim_runs_the_fmi3_fmu_like_the_fmi2_one(fmu3_path, fmu_path, tmp_path):
    exe = fmi_sim()
    fmu3_path = fmu_for_fmi_sim(fmu3_path, tmp_path)
    final = {}
    for mode, h in [("co-simulation", 0.01), ("model-exchange", 1e-3)]:
        a = fmi_sim_run(exe, fmu_path, mode, h, tmp_path, f"fmi2-{mode}")
        b = fmi_sim_run(exe, fmu3_path, mode, h, tmp_path, f"fmi3-{mode}")
        n = min(len(a), len(b))
        assert n >= T_END / h
        d = max(float(np.max(np.abs(a[k][:n] - b[k][:n]))) for k in ("X", "Y", "psi"))
        print(f"fmi-sim {mode} (h = {h}): FMI 3.0 vs FMI 2.0 largest difference {d:.1e}; final X, Y, psi "
              f"{b['X'][n - 1]:.5f}, {b['Y'][n - 1]:.5f}, {b['psi'][n - 1]:.5f}")
        assert d <= 1e-9, f"{mode}: {d:e}"
        final[mode] = (b["X"][n - 1], b["Y"][n - 1], b["psi"][n - 1])
    # Co-Simulation reaches the paper's right turn (README: 0.24918, -0.52090, -2.26544);
    # fmi-sim's explicit Euler at 1 ms is within 0.02 of it (its O(h) error: 2.6e-5 m at 0.2 ms).
    assert np.allclose(final["co-simulation"], (0.24918, -0.52090, -2.26544), atol=1e-5)
    assert np.allclose(final["model-exchange"], final["co-simulation"], atol=2e-2)
