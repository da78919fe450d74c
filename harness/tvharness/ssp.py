"""SSP 1.0 (Modelica Association, System Structure and Parameterization): parameter sets
(SSV) and packages (SSP) of the FMU.

- :func:`ssv_text`: an SSV ``ParameterSet`` of FMU parameters, each a ``Real`` with the
  unit of the FMU's declaration (defined in ``Units`` from the modelDescription's
  ``UnitDefinitions``), an ``Integer`` or a ``Boolean``: what ``calibrate`` writes beside
  ``params.toml`` (``params.ssv``);
- :func:`read_ssv`: an SSV's parameters (``{name: value}``) and units, for
  ``--params FILE.ssv`` (``tvharness.calibrate.params.load_params`` applies the same checks
  to them as to a ``params.toml``);
- :func:`write_ssp`: ``export-ssp``: a zipped package, ``SystemStructure.ssd`` with one
  component (the FMU under ``resources/``, its inputs, outputs and parameters as
  connectors) and the SSV under ``resources/`` bound to it (``ParameterBinding``);
- :func:`schema_problems`: a document against the SSP 1.0 schemas that fmpy ships
  (``fmpy/ssp/schema``, BSD-licensed by the Modelica Association Project SSP); every file
  written here is checked against them before it is written.
"""
from __future__ import annotations

import math
import re
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .errors import InputError
from .fmu import check_fmu, read_description
from .outdir import check_out_file, write_file

NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD_NAME = "SystemStructure.ssd"
SCHEMAS = {"ssv": "SystemStructureParameterValues.xsd", "ssd": "SystemStructureDescription.xsd"}
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: the largest SSV this reader takes (bytes)
MAX_SSV_BYTES = 4 << 20


class SspError(RuntimeError):
    """A document written here fails the SSP 1.0 schema (a bug: exit 3)."""


def _num(v) -> str:
    """``repr`` of a float: it reads back to the same double (xs:double takes it)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"not finite: {v}")
    return repr(v)


def _units_xml(names, md, indent: str) -> list[str]:
    """``ssc:Unit`` elements for the unit ``names`` from the modelDescription's definitions."""
    defs = {u.name: u for u in (getattr(md, "unitDefinitions", None) or [])}
    out = []
    for n in sorted(names):
        u = defs.get(n)
        b = getattr(u, "baseUnit", None) if u is not None else None
        attrs = []
        if b is not None:
            for k in BASE_UNITS:
                x = getattr(b, k, 0) or 0
                if int(x):
                    attrs.append(f'{k}="{int(x)}"')
            if float(getattr(b, "factor", 1.0) or 1.0) != 1.0:
                attrs.append(f'factor="{_num(float(b.factor))}"')
            if float(getattr(b, "offset", 0.0) or 0.0) != 0.0:
                attrs.append(f'offset="{_num(float(b.offset))}"')
        out.append(f'{indent}<ssc:Unit name={quoteattr(n)}><ssc:BaseUnit{"".join(" " + a for a in attrs)}/></ssc:Unit>')
    return out


def _typed(var, value, prefix: str) -> str:
    """``<ssv:Real value=... unit=.../>`` (or Integer, Boolean) of ``value`` for the FMU variable."""
    t = var.type
    if t == "Real":
        unit = f" unit={quoteattr(var.unit)}" if var.unit else ""
        return f'<{prefix}:Real value="{_num(float(value))}"{unit}/>'
    if t in ("Integer", "Enumeration"):
        return f'<{prefix}:Integer value="{int(value)}"/>'
    if t == "Boolean":
        return f'<{prefix}:Boolean value="{"true" if value else "false"}"/>'
    raise InputError(f"{var.name}: a {t} parameter cannot go into an SSV here")


def ssv_text(params: dict, fmu, name: str = "parameters", description: str = "") -> str:
    """The SSV 1.0 ParameterSet of ``params`` (FMU parameter names), typed and with units
    from ``fmu``'s modelDescription; checked against the schema."""
    d = read_description(fmu)
    table = d.parameters
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{NS_SSV}" xmlns:ssc="{NS_SSC}" version="1.0" name={quoteattr(name)}'
             + (f" description={quoteattr(description)}" if description else "")
             + ' generationTool="tvharness">',
             "  <ssv:Parameters>"]
    units = set()
    for k in sorted(params):
        if k not in table:
            raise InputError(f"{k}: the FMU {Path(fmu).name} has no such parameter")
        var = table[k]
        if var.type == "Real" and var.unit:
            units.add(var.unit)
        lines.append(f"    <ssv:Parameter name={quoteattr(k)}>{_typed(var, params[k], 'ssv')}</ssv:Parameter>")
    lines.append("  </ssv:Parameters>")
    if units:
        lines += ["  <ssv:Units>", *_units_xml(units, d.md, "    "), "  </ssv:Units>"]
    lines.append("</ssv:ParameterSet>")
    text = "\n".join(lines) + "\n"
    _require_valid(text.encode("utf-8"), "ssv", "the SSV")
    return text


# --------------------------------------------------------------------------- reading
def _parse(data: bytes, what: str):
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False)
    try:
        return etree.fromstring(data, parser)
    except etree.XMLSyntaxError as e:
        raise InputError(f"{what}: not well-formed XML: {e}") from None


def schema_problems(data: bytes, kind: str) -> list[str]:
    """The document's problems against the SSP 1.0 schema ``kind`` (``"ssv"`` or ``"ssd"``)
    shipped with fmpy: ``["line N: message", ...]``, empty when it is valid."""
    from importlib.resources import files

    from lxml import etree

    xsd = files("fmpy.ssp") / "schema" / SCHEMAS[kind]
    schema = etree.XMLSchema(file=str(xsd))
    root = _parse(data, kind.upper())
    if schema.validate(root):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


def _require_valid(data: bytes, kind: str, what: str) -> None:
    problems = schema_problems(data, kind)
    if problems:
        raise SspError(f"{what} written here fails the SSP 1.0 schema: {'; '.join(problems[:5])}")


def read_ssv(path) -> dict:
    """``{"parameters": {name: value}, "units": {name: unit}, "name": set name}`` of an SSV
    1.0 file: valid against the schema, Real (float), Integer (int) and Boolean (bool)
    parameters only, each name once; InputError naming the file (and the parameter)."""
    path = Path(path)
    what = f"--params {path}"
    try:
        if path.stat().st_size > MAX_SSV_BYTES:
            raise InputError(f"{what}: {path.stat().st_size} bytes: larger than an SSV parameter set can sensibly be "
                             f"({MAX_SSV_BYTES >> 20} MiB)")
        data = path.read_bytes()
    except OSError as e:
        raise InputError(f"{what}: cannot read it ({e.strerror or e})") from None
    root = _parse(data, what)
    if root.tag != f"{{{NS_SSV}}}ParameterSet":
        raise InputError(f"{what}: not an SSV parameter set (root element {root.tag}, expected ssv:ParameterSet of "
                         f"{NS_SSV})")
    problems = schema_problems(data, "ssv")
    if problems:
        raise InputError(f"{what}: not a valid SSV 1.0 file: {'; '.join(problems[:5])}")
    params, units = {}, {}
    for p in root.iter(f"{{{NS_SSV}}}Parameter"):
        n = p.get("name")
        if n in params:
            raise InputError(f"{what}: parameter {n} is given twice")
        (el,) = [c for c in p if isinstance(c.tag, str) and c.tag.startswith(f"{{{NS_SSV}}}")]
        kind = el.tag.split("}", 1)[1]
        v = el.get("value")
        if kind == "Real":
            params[n] = float(v)
            if el.get("unit"):
                units[n] = el.get("unit")
        elif kind == "Integer":
            params[n] = int(v)
        elif kind == "Boolean":
            params[n] = v.strip() in ("true", "1")
        else:
            raise InputError(f"{what}: parameter {n} is a {kind}: this FMU's parameters are Real, Integer or Boolean")
    return {"parameters": params, "units": units, "name": root.get("name")}


def check_units(path, units: dict, table: dict) -> None:
    """Each Real's unit in the SSV is the unit the FMU declares for it (no conversion here)."""
    for n, u in units.items():
        var = table.get(n)
        if var is not None and (var.unit or "") != u:
            raise InputError(f"--params {path}: parameter {n} is in {u!r}, the FMU declares it in "
                             f"{var.unit or 'no unit'!r}: convert the value (this reader does not)")


# --------------------------------------------------------------------------- the package
def _connector(var, kind: str) -> str:
    t = var.type
    if t == "Real":
        typ = f"<ssc:Real{' unit=' + quoteattr(var.unit) if var.unit else ''}/>"
    elif t in ("Integer", "Enumeration"):
        typ = "<ssc:Integer/>"
    elif t == "Boolean":
        typ = "<ssc:Boolean/>"
    else:
        typ = "<ssc:String/>"
    return f'        <ssd:Connector name={quoteattr(var.name)} kind="{kind}">{typ}</ssd:Connector>'


def ssd_text(fmu, fmu_entry: str, ssv_entry: str, component: str) -> str:
    """The SSD: one system with one component (the FMU at ``fmu_entry``), its inputs,
    outputs and parameters as connectors, the SSV at ``ssv_entry`` bound to it; units from
    the modelDescription; the FMU's default experiment."""
    d = read_description(fmu)
    md = d.md
    rows, units = [], set()
    for v in md.modelVariables:
        kind = {"input": "input", "output": "output", "parameter": "parameter"}.get(v.causality)
        if kind is None:
            continue
        var = d.variables[v.name]
        rows.append(_connector(var, kind))
        if var.type == "Real" and var.unit:
            units.add(var.unit)
    de = md.defaultExperiment
    exp = ""
    if de is not None and de.startTime is not None:
        stop = f' stopTime="{_num(float(de.stopTime))}"' if de.stopTime is not None else ""
        exp = f'  <ssd:DefaultExperiment startTime="{_num(float(de.startTime))}"{stop}/>'
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" xmlns:ssv="{NS_SSV}" '
             f'version="1.0" name={quoteattr(md.modelName)} generationTool="tvharness">',
             f'  <ssd:System name={quoteattr(md.modelName + "System")}>',
             "    <ssd:Elements>",
             f'      <ssd:Component name={quoteattr(component)} type="application/x-fmu-sharedlibrary" '
             f'source={quoteattr(fmu_entry)}>',
             "        <ssd:Connectors>", *[r.replace("        <", "          <", 1) for r in rows],
             "        </ssd:Connectors>",
             "        <ssd:ParameterBindings>",
             f'          <ssd:ParameterBinding type="application/x-ssp-parameter-set" source={quoteattr(ssv_entry)}/>',
             "        </ssd:ParameterBindings>",
             "      </ssd:Component>",
             "    </ssd:Elements>",
             "  </ssd:System>"]
    if units:
        lines += ["  <ssd:Units>", *_units_xml(units, md, "    "), "  </ssd:Units>"]
    if exp:
        lines.append(exp)
    lines.append("</ssd:SystemStructureDescription>")
    text = "\n".join(lines) + "\n"
    _require_valid(text.encode("utf-8"), "ssd", "the SSD")
    return text


def is_ssp(path) -> bool:
    """Whether ``path`` is an SSP package (a zip with a SystemStructure.ssd): an earlier
    export-ssp output, which may be replaced."""
    try:
        with zipfile.ZipFile(path) as z:
            return SSD_NAME in z.namelist()
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def write_ssp(params: dict, fmu, out, source: str = "", component: str = "vehicle", force: bool = False) -> dict:
    """Write the zipped SSP ``out`` (see the module doc) atomically; returns what is in it."""
    fmu, out = Path(fmu), Path(out)
    check_fmu(fmu)
    if out.resolve() == fmu.resolve():
        raise InputError(f"--out {out}: is the FMU")
    # new, or an earlier SSP package (any other file only with force); not below a file
    check_out_file(out, ".ssp", is_ssp, force, inputs=[source] if source else [])
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", component):
        raise InputError(f"--component {component!r}: a name of letters, digits and _")
    fmu_entry = f"resources/{fmu.name}"
    ssv_entry = "resources/parameters.ssv"
    ssv = ssv_text(params, fmu, name="parameters", description=f"parameters of {component}" +
                   (f" from {Path(source).name}" if source else ""))
    ssd = ssd_text(fmu, fmu_entry, ssv_entry, component)

    def fill(tmp):
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, ssd)
            z.write(fmu, fmu_entry)
            z.writestr(ssv_entry, ssv)

    write_file(out, fill)  # a temporary next to it, renamed into place (tvharness.outdir)
    return {"ssd": SSD_NAME, "fmu": fmu_entry, "ssv": ssv_entry, "parameters": dict(params), "component": component,
            "bytes": out.stat().st_size}
