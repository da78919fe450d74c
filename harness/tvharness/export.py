"""``tvharness export-fmu --params DIR/params.toml --out X.fmu``: a calibrated FMU.

The calibrated FMU is the plain FMU (``--fmu``, default ``dist/TrackedVehicle.fmu``)
with the same binaries and

- ``modelDescription.xml``: the start value of every parameter of ``[parameters]`` set to
  the calibrated value (nothing else changes but the ``description`` attribute, which
  says so), and therefore a GUID of its own;
- ``resources/start_values.toml``: the same values, the new GUID and the binary's GUID
  (``base_guid``), read by the binary at ``fmi2Instantiate`` (``fmi2/src/start_values.rs``):
  the instance starts, and resets, at the calibrated values without any set-up call;
- ``documentation/index.html``: a section with the calibration's provenance (training
  runs and their content hashes, objective, date, fitted values with intervals);
  ``documentation/calibration.toml`` (or ``.ssv``): the parameter file itself.

**GUID policy.** The plain FMU's GUID is the UUID v5 of its XML rendered with the
placeholder GUID ``{00000000-0000-0000-0000-000000000000}``, in the namespace UUID v5(URL,
``urn:fmi2:<modelIdentifier>:modelDescription``) -- the rule the Rust build uses
(``fmi2_description::xml::ModelDescription::guid``, :func:`guid_of`); the export checks the
plain FMU against it first (an FMU this project did not build is refused) and refuses an
FMU that is already calibrated. A calibrated FMU's GUID covers its start values
(:func:`values_guid`): the UUID v5, in the namespace UUID v5(URL,
``urn:tvharness:start-values:<the binary's GUID>``), of the canonical text of the values
(:func:`canonical`: one line ``name=r:<the 16 hex digits of the float's bits>``,
``name=i:<integer>`` or ``name=b:true|false`` each, sorted). The binary is not rebuilt:
it accepts its own GUID without ``resources/start_values.toml``; with the file it
recomputes the GUID from the values it read (``fmi2/src/start_values.rs``) and accepts
only that one, and only when the file's ``guid`` says the same and its ``base_guid`` is
its own: a value edited or truncated after the export is an fmi2Instantiate error naming
the file (Co-Simulation and Model Exchange). Different values give different GUIDs; the
same parameter file exported from the same FMU gives the same GUID.

After writing, the export checks its result: ``fmpy.validate_fmu`` finds no problem; an
instance of the new FMU reads the calibrated values before any set-up call; and a run of
it equals, bit for bit, the plain FMU given the same values as start values (a run that
takes long says how far it got).

``--out`` replaces nothing but an earlier calibrated FMU (one with this format's
``resources/start_values.toml``) unless ``force``; the FMU is written to a temporary file
next to it (this process's scratch, :mod:`tvharness.scratch`: a killed export's is removed
by the next one) and renamed into place only when it has passed the check.
"""
from __future__ import annotations

import html
import re
import struct
import uuid
import zipfile
from pathlib import Path

import numpy as np

from .calibrate.params import load_params
from .errors import InputError
from .fmu import FmuRunner, Plan, check_fmu, read_description
from .outdir import check_out_file, write_file

PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
START_VALUES = "resources/start_values.toml"
START_FORMAT = "tvharness-start-values/1"


class ExportError(RuntimeError):
    """The export's own check of its result failed (a bug: exit 3)."""


def guid_of(xml: str) -> str:
    """The GUID the project's rule gives ``xml`` (whatever GUID it carries now)."""
    m = re.search(r'<fmiModelDescription\b[^>]*\bguid="([^"]*)"', xml)
    mid = re.search(r'modelIdentifier="([^"]+)"', xml)
    if m is None or mid is None:
        raise InputError("not an FMI 2.0 modelDescription.xml (no guid or modelIdentifier)")
    body = xml[:m.start(1)] + PLACEHOLDER + xml[m.end(1):]
    ns = uuid.uuid5(uuid.NAMESPACE_URL, f"urn:fmi2:{mid.group(1)}:modelDescription")
    return "{" + str(uuid.uuid5(ns, body)) + "}"


def canonical(values: dict, declared: dict) -> str:
    """The canonical text of start values (see the module doc; the binary's
    ``start_values::canonical``): each value by its declared type, to the last bit."""
    lines = []
    for name, v in values.items():
        kind = declared[name].type
        if kind == "Real":
            lines.append(f"{name}=r:{struct.pack('>d', float(v)).hex()}\n")
        elif kind in ("Integer", "Enumeration"):
            lines.append(f"{name}=i:{int(v)}\n")
        elif kind == "Boolean":
            lines.append(f"{name}=b:{'true' if v else 'false'}\n")
        else:
            raise InputError(f"{name}: a {kind} parameter cannot be a calibrated start value")
    return "".join(sorted(lines))


def values_guid(base_guid: str, values: dict, declared: dict) -> str:
    """The GUID of the calibrated FMU of the binary ``base_guid`` with start ``values``."""
    ns = uuid.uuid5(uuid.NAMESPACE_URL, f"urn:tvharness:start-values:{base_guid}")
    return "{" + str(uuid.uuid5(ns, canonical(values, declared))) + "}"


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def set_start_values(xml: str, values: dict) -> str:
    """``xml`` with the start attribute of each named variable's type element set."""
    for name, value in values.items():
        m = re.search(r'<ScalarVariable\b[^>]*\bname="' + re.escape(name) + r'"[^>]*>', xml)
        if m is None:
            raise InputError(f"the FMU's modelDescription.xml has no variable {name!r}")
        t = re.compile(r"<(Real|Integer|Boolean|Enumeration)\b([^>]*?)(/?)>").search(xml, m.end())
        if t is None:
            raise InputError(f"{name}: no type element in the modelDescription.xml")
        attrs = t.group(2)
        if re.search(r'\bstart="[^"]*"', attrs):
            attrs = re.sub(r'\bstart="[^"]*"', f'start="{_fmt(value)}"', attrs)
        else:
            attrs = attrs + f' start="{_fmt(value)}"'
        xml = xml[:t.start()] + f"<{t.group(1)}{attrs}{t.group(3)}>" + xml[t.end():]
    return xml


def start_values_text(values: dict, guid: str, base_guid: str, source: str) -> str:
    lines = ["# Start values of this calibrated FMU, read by its binary at fmi2Instantiate",
             f"# (fmi2/src/start_values.rs). Written by tvharness export-fmu from {Path(source).name}.",
             f'format = "{START_FORMAT}"', f'guid = "{guid}"', f'base_guid = "{base_guid}"', "",
             "[start_values]"]
    lines += [f"{k} = {_fmt(v)}" for k, v in sorted(values.items())]
    return "\n".join(lines) + "\n"


def _doc_name(params_path) -> str:
    """The parameter file's name inside the FMU: calibration.toml, or calibration.ssv for an SSV."""
    return "calibration.ssv" if Path(params_path).suffix.lower() == ".ssv" else "calibration.toml"


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def documentation(doc_html: str, pf, declared, params_path) -> str:
    """The plain FMU's documentation page with a "Calibration" section."""
    prov = pf.provenance
    rows = []
    for k, v in sorted(pf.parameters.items()):
        f = pf.fitted.get(k, {})
        d = declared.get(k)
        se = f.get("std_error")
        ci = f.get("ci95")
        se_text = f"{se:.3g}" if isinstance(se, float) else ""
        ci_text = f"{ci[0]:.4g} … {ci[1]:.4g}" if isinstance(ci, list) and len(ci) == 2 else ""
        rows.append(f"<tr><td>{_e(k)}</td><td>{_e(_fmt(v))}</td><td>{_e((d.unit or '') if d else '')}</td>"
                    f"<td>{_e(d.start if d else '')}</td><td>{'fitted' if f else 'vehicle / fixed'}</td>"
                    f"<td>{_e(se_text)}</td><td>{_e(ci_text)}</td></tr>")
    runs = lambda key: "".join(  # noqa: E731
        f"<li>{_e(r.get('name'))}: {_e(r.get('metadata'))} (SHA-256 {_e(r.get('sha256'))})</li>"
        for r in prov.get(key, []))
    warn = "".join(f"<li>{_e(w)}</li>" for w in prov.get("warnings", []))
    obj = prov.get("objective", {})
    sec = [
        "<h2 id='calibration'>Calibration</h2>",
        "<p><b>This FMU carries calibrated start values.</b> The start values below override the start "
        "column of the table of variables; the binary reads them from "
        f"<code>{START_VALUES}</code> at fmi2Instantiate and fmi2Reset, so the instance is the calibrated "
        "model without any set-up call. Setting a parameter still overrides it.</p>",
        f"<p>Calibrated {_e(prov.get('date', '?'))} by <code>tvharness calibrate</code> "
        f"({_e(prov.get('status', '?'))}: {_e(prov.get('message', ''))}); definition {_e(prov.get('spec', '?'))}; "
        f"FMU fitted: {_e(prov.get('fmu', '?'))} (GUID {_e(prov.get('fmu_guid', '?'))}); objective "
        f"{_e(', '.join(f'{k} {v}' for k, v in obj.get('signals', {}).items()))}, loss {_e(obj.get('loss', '?'))}; "
        f"parameter file <a href='{_doc_name(params_path)}'>{_doc_name(params_path)}</a> "
        f"({_e(Path(params_path).name)}).</p>",
        "<table><tr><th>parameter</th><th>calibrated start value</th><th>unit</th><th>the plain FMU's</th>"
        "<th>source</th><th>standard error</th><th>95 % interval</th></tr>" + "".join(rows) + "</table>",
        "<p>Training runs:</p><ul>" + runs("training") + "</ul>",
    ]
    if prov.get("test"):
        sec.append("<p>Held-out runs (scored, not fitted):</p><ul>" + runs("test") + "</ul>")
    if warn:
        sec.append("<p>Identifiability warnings of the fit:</p><ul>" + warn + "</ul>")
    block = "\n".join(sec) + "\n"
    i = doc_html.find("<h2")
    if i < 0:
        i = doc_html.rfind("</body>")
    if i < 0:
        return doc_html + block
    return doc_html[:i] + block + doc_html[i:]


def is_calibrated_fmu(path) -> bool:
    """Whether ``path`` is a calibrated FMU (an earlier export): a zip whose
    ``resources/start_values.toml`` says this format."""
    try:
        with zipfile.ZipFile(path) as z:
            return f'format = "{START_FORMAT}"' in z.read(START_VALUES).decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile, ValueError):
        return False


def check_targets(params_path, out: Path, fmu: Path, force: bool) -> None:
    """``out`` may be written (:func:`tvharness.outdir.check_out_file`): an ``.fmu`` name, not
    an input, not a folder, not below a file, and, unless ``force``, either new or an earlier
    calibrated FMU (an InputError otherwise)."""
    if out.resolve() == fmu.resolve():
        raise InputError(f"--out {out}: is the plain FMU itself; write the calibrated one elsewhere")
    check_out_file(out, ".fmu", is_calibrated_fmu, force, inputs=[params_path],
                   ours="a calibrated FMU (an earlier output of export-fmu)")


def export_fmu(params_path, out, fmu="dist/TrackedVehicle.fmu", check: bool = True, force: bool = False,
               progress=None) -> dict:
    """Write the calibrated FMU (see the module doc); returns ``{"guid", "base_guid", "values"}``.
    ``progress(text)``: a line now and then while the check runs long."""
    fmu, out = Path(fmu), Path(out)
    declared = check_fmu(fmu).parameters  # readable, or an InputError naming --fmu
    check_targets(params_path, out, fmu, force)
    pf = load_params(params_path, fmu)
    with zipfile.ZipFile(fmu) as z:
        infos = z.infolist()
        entries = {i.filename: z.read(i.filename) for i in infos}
    if START_VALUES in entries:
        raise InputError(f"--fmu {fmu}: is already a calibrated FMU ({START_VALUES}); export from the plain FMU")
    xml = entries["modelDescription.xml"].decode("utf-8")
    base_guid = re.search(r'<fmiModelDescription\b[^>]*\bguid="([^"]*)"', xml).group(1)
    if guid_of(xml) != base_guid:
        raise InputError(f"--fmu {fmu}: its GUID {base_guid} is not the UUID v5 of its modelDescription.xml: not an "
                         "FMU built by this project's packager, whose binary reads start values from resources/")
    if check:
        _check_binary(fmu, xml, entries)
    new = set_start_values(xml, pf.parameters)
    new = re.sub(r'(<fmiModelDescription\b[^>]*\bdescription=")([^"]*)(")',
                 lambda m: m.group(1) + m.group(2) + " [calibrated start values: see documentation/index.html]"
                 + m.group(3), new, count=1)
    guid = values_guid(base_guid, pf.parameters, declared)  # the GUID covers the values (module doc)
    new = new.replace(f'guid="{base_guid}"', f'guid="{guid}"', 1)
    sv = start_values_text(pf.parameters, guid, base_guid, params_path)
    doc = entries.get("documentation/index.html", b"<html><body></body></html>").decode("utf-8")
    doc = documentation(doc, pf, declared, params_path)

    def fill(tmp):
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            for i in infos:
                data = entries[i.filename]
                if i.filename == "modelDescription.xml":
                    data = new.encode("utf-8")
                elif i.filename == "documentation/index.html":
                    data = doc.encode("utf-8")
                z.writestr(i.filename, data)
            if "documentation/index.html" not in entries:
                z.writestr("documentation/index.html", doc)
            z.writestr(START_VALUES, sv)
            z.writestr(f"documentation/{_doc_name(params_path)}", Path(params_path).read_bytes())
        if check:
            check_export(tmp, fmu, pf.parameters, guid, progress)

    write_file(out, fill)
    return {"guid": guid, "base_guid": base_guid, "values": dict(pf.parameters)}


def _check_binary(fmu: Path, xml: str, entries: dict) -> None:
    """The plain FMU has a Co-Simulation binary for this platform (the check runs it)."""
    mid = re.search(r'<CoSimulation\b[^>]*\bmodelIdentifier="([^"]+)"', xml)
    from fmpy import platform, sharedLibraryExtension

    rel = f"binaries/{platform}/{mid.group(1) if mid else '?'}{sharedLibraryExtension}"
    if rel not in entries:
        have = sorted({n.split("/")[1] for n in entries if n.startswith("binaries/") and n.count("/") >= 2})
        raise InputError(f"--fmu {fmu}: has no binary for this platform, {platform} (no {rel}; its binaries: "
                         f"{', '.join(have) or 'none'}): the export checks the calibrated FMU by running it here")


def check_export(path, plain, values: dict, guid: str, progress=None) -> None:
    """The exported FMU validates, starts at ``values`` and runs like the plain one given them
    (``progress(text)``: a line every few seconds of a run that takes long)."""
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(path))
    if problems:
        raise ExportError(f"fmpy.validate_fmu found problems in the exported FMU: {problems}")
    md = read_description(path).md
    if md.guid != guid:
        raise ExportError(f"the exported modelDescription.xml has GUID {md.guid}, expected {guid}")
    with FmuRunner(path) as r:
        got = r.get(list(values))
        bad = {k: (got.get(k), v) for k, v in values.items() if got.get(k) != v}
        if bad:
            raise ExportError(f"the exported FMU does not start at its calibrated values: {bad}")
        # three 1-s segments of inputs in 0.1-s steps (a slow parameter set shows its progress)
        t = [round(0.1 * k, 10) for k in range(31)]
        p = Plan(t, list(np.diff(t)), [2.0] * 10 + [-1.0] * 10 + [3.0] * 10, [3.0] * 10 + [1.0] * 10 + [2.5] * 10,
                 (2.0, 3.0), list(range(1, 31)))
        a = r.run(p, params={"V0": 0.0}, progress=_progress_of(progress, "the calibrated FMU"))
    with FmuRunner(plain) as r0:
        b = r0.run(p, params={**values, "V0": 0.0}, progress=_progress_of(progress, "the plain FMU"))
    for o in a.dtype.names:
        if not np.array_equal(a[o], b[o], equal_nan=True):
            raise ExportError(f"the exported FMU differs from the plain FMU with the same start values in {o}")


def _progress_of(progress, which: str):
    if progress is None:
        return None
    return lambda t, t0, t1: progress(f"export-fmu: checking {which}: simulated {t - t0:.3g} of {t1 - t0:.3g} s "
                                      "(a slow parameter set: e.g. a small h_max)")
