"""Parameter files, format ``tvharness-params/1`` (TOML).

``[parameters]`` holds ``name = value`` for every parameter whose calibrated value differs
from the FMU's start value: the vehicle's (from the training experiments and ``[fixed]``)
and the fitted ones. Given as start values, the file alone reproduces the calibrated
model (``validate --params``, ``export-fmu``). Run parameters (the initial state ``V0``,
``X0``, ``Y0``, ``psi0``) are never in it: each experiment keeps its own.

The other tables are provenance and results, read by nobody to run the model:
``[fitted]`` (value, standard error, 95 % interval, bounds, start), ``[current_model]``
(``I = a0 + a1 |F_T|``), ``[time_offsets]``, ``[baselines]`` (the kinematic models fitted
on the same training runs), ``[provenance]`` (training and test runs with content hashes,
FMU and its GUID, objective, date, status, correlation matrix, warnings).
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from .. import textio
from ..errors import ExperimentError, InputError
from ..fmu.variables import parameters as fmu_parameter_table
from ..ssp import check_units, read_ssv
from . import params_schema
from .spec import RUN_PARAMETERS

FORMAT = "tvharness-params/1"


# --------------------------------------------------------------------------- a small TOML writer
def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(int(v))
    if isinstance(v, float):
        v = float(v)  # numpy's float64 is a float with another repr
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):  # an Inline, or a dict inside an array
        return "{ " + ", ".join(f"{_key(k)} = {_scalar(x)}" for k, x in v.items()) + " }"
    if v is None:
        return '"none"'
    if hasattr(v, "item"):  # numpy scalars
        return _scalar(v.item())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def dumps(doc: dict, comments: dict | None = None) -> str:
    """TOML text of ``doc``: scalars first, then tables (dicts of plain values) and arrays of
    tables (lists of dicts); ``comments``: ``{table: text}`` written above each table."""
    comments = comments or {}
    lines = []

    def table(prefix: str, d: dict):
        plain = {k: v for k, v in d.items() if not _is_table(v) and not _is_table_array(v)}
        for k, v in plain.items():
            lines.append(f"{_key(k)} = {_scalar(v)}")
        for k, v in d.items():
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            if _is_table(v):
                lines.append("")
                if name in comments:
                    lines.extend(f"# {c}" for c in comments[name].splitlines())
                lines.append(f"[{name}]")
                table(name, v)
            elif _is_table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{name}]]")
                    table(name, item)

    if "" in comments:
        lines += [f"# {c}" for c in comments[""].splitlines()]
    table("", doc)
    return "\n".join(lines).strip("\n") + "\n"


def _is_table(v) -> bool:
    return isinstance(v, dict) and not isinstance(v, Inline)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(_is_table(x) for x in v)


class Inline(dict):
    """A dict written as an inline table ``{ a = 1, b = 2 }`` (a plain dict is a [table])."""


# --------------------------------------------------------------------------- reading
@dataclass
class ParamsFile:
    path: Path
    parameters: dict
    current_model: tuple | None = None
    baselines: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    fitted: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)


def _read_toml(path: Path) -> dict:
    try:
        return textio.load_document(path, "parameter file", "toml")[0]
    except ExperimentError as e:
        raise InputError(f"--params {e}") from None


def _read_ssv(path: Path) -> dict:
    """An SSV 1.0 parameter set (:func:`tvharness.ssp.read_ssv`) as the document of a
    ``tvharness-params/1`` file: its parameters go through the same checks."""
    ssv = read_ssv(path)
    return {"format": FORMAT, "parameters": ssv["parameters"], "ssv_units": ssv["units"],
            "provenance": {"ssv": {"name": ssv["name"], "path": str(path)}}}


def load_params(path, fmu=None) -> ParamsFile:
    """Read a ``tvharness-params/1`` file, or an SSV 1.0 parameter set (``.ssv``); with
    ``fmu``, every parameter is checked against the FMU's declaration (name, type, range;
    an SSV's units too). InputError naming the file otherwise."""
    path = Path(path)
    data = _read_ssv(path) if path.suffix.lower() == ".ssv" else _read_toml(path)
    if data.get("format") != FORMAT:
        raise InputError(f"--params {path}: not a parameter file (format {data.get('format')!r}, expected "
                         f"'{FORMAT}'; tvharness calibrate writes them)")
    params = data.get("parameters")
    if not isinstance(params, dict):
        raise InputError(f"--params {path}: no [parameters] table")
    params_schema.check(path, data)  # every other table's types: no reader meets a wrong one
    for k, v in params.items():
        if k in RUN_PARAMETERS:
            raise InputError(f"--params {path}: [parameters] {k} describes one run, not the vehicle; remove it")
        if not isinstance(v, (bool, int, float)) or (isinstance(v, float) and not math.isfinite(v)):
            raise InputError(f"--params {path}: [parameters] {k} = {v!r}: a finite number or true/false")
    if fmu is not None:
        known = fmu_parameter_table(fmu)
        check_units(path, data.get("ssv_units", {}), known)   # an SSV's units, before the ranges
        checked = {}
        for k, v in params.items():
            if k not in known:
                raise InputError(f"--params {path}: [parameters] {k}: the FMU {Path(fmu).name} has no such "
                                 f"parameter (it has: {', '.join(known)})")
            try:
                checked[k] = known[k].coerce(v)
            except ValueError as e:
                raise InputError(f"--params {path}: [parameters] {e}") from None
        params = checked
    cm = data.get("current_model")
    current = (float(cm["a0"]), float(cm["a1"])) if isinstance(cm, dict) and "a0" in cm and "a1" in cm else None
    return ParamsFile(path, dict(params), current, data.get("baselines", {}), data.get("provenance", {}),
                      data.get("fitted", {}), data)


def apply(exp, pf: ParamsFile) -> None:
    """Give experiment ``exp`` the file's parameters (over its own vehicle parameters; its
    run parameters V0, X0, Y0, psi0 stay its own)."""
    exp.parameters = {**exp.parameters, **pf.parameters}
    exp.start_values = {**exp.start_values, **pf.parameters}
