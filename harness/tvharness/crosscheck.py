"""``tvharness crosscheck --out DIR``: the FMU in the FMI cross-check layout.

The FMI cross-check (the Modelica Association's repository of exported FMUs with
reference results, validated by ``fmpy.cross_check.validate_vendor_repo``) keeps each
exported FMU in ``fmus/<FMI version>/<cs|me>/<platform>/<tool>/<tool version>/<model>/``
with

- ``<model>.fmu``: the FMU itself;
- ``<model>_in.csv``: the input signals (``time`` and the FMU's input names);
- ``<model>_ref.opt``: ``StartTime``, ``StopTime``, ``StepSize``, ``RelTol``;
- ``<model>_ref.csv``: the reference result (``time`` and the outputs) of the exporting
  tool's own run of those inputs;
- ``ReadMe.md``: what the run is and how the reference was made.

The run here is the paper's three manoeuvres (Sec. 3, Fig. 4) in one: 10 s forward
(4/4 rad/s), 10 s right (4/2), 10 s left (2/4), each change a step at a communication
point (the time written twice in ``_in.csv``). The reference is fmpy's run of the FMU: Co-Simulation
with the FMU's own solver and a step of :data:`STEP_S`, Model Exchange with CVode
(relative tolerance :data:`REL_TOL`), outputs every :data:`STEP_S`.

FMI 2.0 FMUs go under ``fmus/2.0/.../linux64/``; an FMI 3.0 FMU (``--fmu3``, e.g.
``dist/fmi3/TrackedVehicle.fmu``) under ``fmus/3.0/.../x86_64-linux/`` (FMI 3.0's
platform name). ``<tool>/<tool version>`` is the FMU's ``generationTool``: its first
word and the first version number after it (the model's version when it names none).
"""
from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import numpy as np

from .errors import InputError
from .fmu import check_fmu
from .manoeuvres import MANOEUVRES, PAPER
from .outdir import write_folder

#: seconds per manoeuvre, the communication / output step, CVode's tolerance
SEGMENT_S = 10.0
STEP_S = 0.01
REL_TOL = 1e-6
PLATFORM = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: the cross-check's size limits (fmpy.cross_check.validate_vendor_repo): FMU 10 MB, other files 1 MB
MAX_FMU_BYTES, MAX_FILE_BYTES = 10e6, 1e6


def input_table(inputs=("omega_L", "omega_R")) -> np.ndarray:
    """The input signals: the paper's manoeuvres one after the other, each change a step
    (the time repeated: the cross-check's and fmpy's way of writing a discontinuity)."""
    rows = []
    for k, name in enumerate(PAPER):
        wl, wr = MANOEUVRES[name]
        rows += [(k * SEGMENT_S, wl, wr), ((k + 1) * SEGMENT_S, wl, wr)]
    dtype = [("time", float), (inputs[0], float), (inputs[1], float)]
    return np.array(rows, dtype=dtype)


def tool_of(md) -> tuple[str, str]:
    """``(tool, version)`` folder names from the FMU's ``generationTool``."""
    gen = (md.generationTool or "").strip()
    parts = gen.split(None, 1)
    tool = parts[0] if parts else "tvharness"
    m = re.search(r"\d+(?:\.\d+)*", parts[1]) if len(parts) > 1 else None
    version = m.group(0) if m else (md.version or "0")
    clean = lambda s: re.sub(r"[^A-Za-z0-9._+-]+", "_", s).strip("_") or "unknown"  # noqa: E731
    return clean(tool), clean(version)


def reference(fmu, fmi_type: str, inputs: np.ndarray, outputs: list[str]) -> np.ndarray:
    """fmpy's run of ``fmu`` on ``inputs`` (see the module doc)."""
    from fmpy import simulate_fmu

    stop = float(inputs["time"][-1])
    kw = dict(start_time=0.0, stop_time=stop, output_interval=STEP_S, input=inputs, output=outputs,
              fmi_type=fmi_type, validate=False)
    if fmi_type == "CoSimulation":
        kw["step_size"] = STEP_S
    else:
        kw.update(solver="CVode", relative_tolerance=REL_TOL)
    return simulate_fmu(str(fmu), **kw)


def _write_csv(path: Path, arr: np.ndarray, fmt: str = "%.12g") -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(arr.dtype.names)
        for row in arr:
            w.writerow([fmt % float(v) for v in row])


def _readme(model, fmi_version, kind, platform, tool, version, outputs, md) -> str:
    how = (f"Co-Simulation, the FMU's own solver, communication step {STEP_S:g} s" if kind == "cs" else
           f"Model Exchange, CVode (relative tolerance {REL_TOL:g}), outputs every {STEP_S:g} s")
    return f"""# {model} ({fmi_version}, {kind}, {platform})

{md.description or model}

Exported by {tool} {version} (`generationTool` "{md.generationTool}"), GUID or
instantiation token `{getattr(md, 'guid', None) or getattr(md, 'instantiationToken', '')}`.

## The run

The paper's three manoeuvres in one (Ruslan et al., Sec. 3, Fig. 4), track speeds
`omega_L`/`omega_R` in rad/s: forward 4/4 for {SEGMENT_S:g} s, right 4/2, left 2/4, each change a
step (the time written twice in `{model}_in.csv`); the FMU's default parameters and initial
state (V0 = its start value).

## The reference

`{model}_ref.csv`: {', '.join(outputs)} every {STEP_S:g} s, from fmpy's run of this FMU ({how};
`{model}_ref.opt`). Written by `tvharness crosscheck` (harness/tvharness/crosscheck.py).
"""


def _write_model_dir(d: Path, fmu: Path, md, kind: str, inputs, fmi_version: str) -> dict:
    model = md.coSimulation.modelIdentifier if kind == "cs" else md.modelExchange.modelIdentifier
    model = md.modelName if md.modelName else model
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    ref = reference(fmu, "CoSimulation" if kind == "cs" else "ModelExchange", inputs, outputs)
    d.mkdir(parents=True)
    shutil.copyfile(fmu, d / f"{model}.fmu")
    _write_csv(d / f"{model}_in.csv", inputs, "%.6g")
    _write_csv(d / f"{model}_ref.csv", ref)
    opt = {"StartTime": 0.0, "StopTime": float(inputs["time"][-1]), "StepSize": STEP_S, "RelTol": REL_TOL}
    (d / f"{model}_ref.opt").write_text("".join(f"{k}, {v:g}\n" for k, v in opt.items()))
    tool, version = d.parts[-3], d.parts[-2]
    (d / "ReadMe.md").write_text(_readme(model, fmi_version, kind, d.parts[-4], tool, version, outputs, md))
    sizes = {p.name: p.stat().st_size for p in d.iterdir()}
    for name, size in sizes.items():
        if size > (MAX_FMU_BYTES if name.endswith(".fmu") else MAX_FILE_BYTES):
            raise InputError(f"{d / name}: {size} bytes, over the cross-check's limit")
    return {"folder": d, "rows": len(ref), "sizes": sizes}


def _check_platform(opt, f, ver: str) -> None:
    """The FMU has a binary for this platform (the reference runs are made here)."""
    import fmpy

    here = fmpy.platform if ver == "2.0" else fmpy.platform_tuple
    try:
        # fmpy names an FMI 3.0 FMU's platforms the FMI 2.0 way too (x86_64-linux -> linux64)
        have = fmpy.supported_platforms(str(f))
    except Exception:  # noqa: BLE001 - a damaged archive: check_fmu has read it, fmpy says why later
        return
    if here not in have and fmpy.platform not in have:
        raise InputError(f"{opt} {f}: has no binary for this platform, {here} (its binaries: {', '.join(have) or 'none'}): "
                         "the cross-check's reference runs are made here")


def write_crosscheck(out, fmus) -> list[dict]:
    """The layout (see the module doc) for each FMU of ``fmus`` (``[(option, path)]``, e.g.
    ``[("--fmu", F), ("--fmu3", F3)]``), one folder per interface it has, in ``out``
    (through :func:`tvharness.outdir.write_folder`)."""
    plan = []
    for opt, f in fmus:
        md = check_fmu(f, opt).md
        v = md.fmiVersion.strip()
        ver = "3.0" if v.startswith("3") else "2.0" if v.startswith("2") else None
        if ver is None:
            raise InputError(f"{opt} {f}: FMI {v}: the cross-check layout here is for FMI 2.0 and 3.0")
        if any(ver == p[2] for p in plan):
            raise InputError(f"{opt} {f}: a second FMI {ver} FMU; give one per FMI version")
        kinds = [k for k, it in (("cs", md.coSimulation), ("me", md.modelExchange)) if it is not None]
        _check_platform(opt, f, ver)
        plan.append((Path(f), md, ver, kinds))
    names = {md.modelName for _, md, _, _ in plan}
    made = []

    def fill(tmp: Path):
        for f, md, ver, kinds in plan:
            inputs = [v.name for v in md.modelVariables if v.causality == "input"]
            if len(inputs) != 2:
                raise InputError(f"{f}: {len(inputs)} inputs ({', '.join(inputs)}); the run drives two track speeds")
            table = input_table(tuple(inputs))
            tool, version = tool_of(md)
            for kind in kinds:
                d = tmp / "fmus" / ver / kind / PLATFORM[ver] / tool / version / md.modelName
                made.append({"fmi": ver, "kind": kind, **_write_model_dir(d, f, md, kind, table, ver)})
        (tmp / "README.md").write_text(
            "# FMI cross-check layout\n\nWritten by `tvharness crosscheck` (harness/tvharness/crosscheck.py): "
            + ", ".join(sorted(names)) + ". Each `fmus/<version>/<cs|me>/<platform>/<tool>/<version>/<model>/` "
            "holds the FMU, its inputs, reference options and reference result. Check with\n"
            "`python -m fmpy.cross_check.validate_vendor_repo DIR` (FMI 2.0; FMI 3.0 folders with\n"
            "`fmpy.cross_check.validate_vendor_repo.validate_test_fmu(folder)`).\n")

    write_folder(out, "crosscheck", fill, inputs=[p for p, *_ in plan])
    out = Path(out).resolve()
    for m in made:   # the folders' final place
        m["folder"] = out / Path(*m["folder"].parts[-7:])
    return made
