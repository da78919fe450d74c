"""The FMU's description and variables, read from its own ``modelDescription.xml`` (fmpy), once.

The harness keeps no copy of the FMU's variable table: names, types, start values,
ranges, units and causalities come from the FMU being used, so a new parameter in
the Rust table reaches every command without a Python change.

- :func:`read_description` / :func:`describe` / :func:`check_fmu` -- the
  :class:`Description` of an FMU file (fmpy's model description and the variables),
  read once per file and mtime; ``describe`` says :class:`BadFmuError`, ``check_fmu``
  an ``InputError`` naming ``--fmu`` (a command's front door) when it is not an FMU;
- :func:`variables` -- ``{name: Variable}`` of an FMU;
- :func:`parameters`, :func:`outputs`, :func:`inputs` -- by causality, in table order;
- :meth:`Variable.coerce` -- check a value against the variable's type and declared
  ``min``/``max`` and return it as the Python type the FMU takes (``float``, ``int``,
  ``bool``); a bad value raises :class:`ValueError` with a message naming the variable.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import InputError


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str                 # "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
    causality: str            # "parameter" | "input" | "output" | "local" | ...
    variability: str
    start: Any                # as the Python type of `type`, or None
    min: float | int | None
    max: float | int | None
    unit: str | None
    description: str

    def coerce(self, value: Any) -> Any:
        """``value`` as the FMU takes it, or ValueError naming what is wrong.

        Real: an int or float (not a bool), finite, within [min, max].
        Integer/Enumeration: an int (not a bool; a float only when it is integral),
        within [min, max]. Boolean: a bool (or the int 0/1). String: a str.
        """
        n, t = self.name, self.type
        if t == "Real":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{n} must be a number ({self.range_text()}), got {value!r}")
            x = float(value)
            if not math.isfinite(x):
                raise ValueError(f"{n} = {value!r} is not a finite number")
        elif t in ("Integer", "Enumeration"):
            if isinstance(value, bool):
                raise ValueError(f"{n} must be an integer ({self.range_text()}), got {value!r}")
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, int):
                raise ValueError(f"{n} must be an integer ({self.range_text()}), got {value!r}")
            x = value
        elif t == "Boolean":
            if isinstance(value, bool):
                return value
            if isinstance(value, int) and value in (0, 1):
                return bool(value)
            raise ValueError(f"{n} must be true or false, got {value!r}")
        else:
            if not isinstance(value, str):
                raise ValueError(f"{n} must be a string, got {value!r}")
            return value
        if (self.min is not None and x < self.min) or (self.max is not None and x > self.max):
            raise ValueError(f"{n} = {value!r} is outside its declared range {self.range_text()}")
        return x

    def range_text(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        unit = f" {self.unit}" if self.unit else ""
        return f"[{lo}, {hi}]{unit}"


def _convert(type_: str, text):
    if text is None:
        return None
    if type_ == "Real":
        return float(text)
    if type_ in ("Integer", "Enumeration"):
        return int(text)
    if type_ == "Boolean":
        return str(text).lower() in ("true", "1")
    return str(text)


def variables_of(md) -> dict[str, Variable]:
    """``{name: Variable}`` of an fmpy ``ModelDescription``, in its order."""
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        num = v.type in ("Real", "Integer", "Enumeration")
        out[v.name] = Variable(
            name=v.name, value_reference=int(v.valueReference), type=v.type,
            causality=v.causality, variability=v.variability,
            start=_convert(v.type, v.start),
            min=_convert(v.type, v.min) if num else None,
            max=_convert(v.type, v.max) if num else None,
            unit=v.unit if v.type == "Real" else None,
            description=v.description or "")
    return out


@dataclass(frozen=True)
class Description:
    """What an FMU declares: fmpy's ``ModelDescription`` (``md``) and its variables as
    :class:`Variable` objects, read once per file (:func:`describe`). Picklable: a worker
    process gets it from its parent instead of reading the file again."""

    path: str
    md: Any = field(repr=False)
    variables: dict = field(repr=False)

    @property
    def guid(self) -> str:
        return self.md.guid

    def names(self, causality: str, type_: str | None = None) -> list[str]:
        """Names of the variables of ``causality`` (and ``type_``), in table order."""
        return [v.name for v in self.variables.values()
                if v.causality == causality and (type_ is None or v.type == type_)]

    @property
    def outputs(self) -> list[str]:
        return self.names("output")

    @property
    def parameters(self) -> dict[str, Variable]:
        return {v.name: v for v in self.variables.values() if v.causality == "parameter"}

    def require_cosim(self) -> "Description":
        """Itself, or :class:`BadFmuError` when the FMU has no Co-Simulation interface."""
        if self.md.coSimulation is None:
            raise BadFmuError(f"{self.path}: not a co-simulation FMU")
        return self


class BadFmuError(InputError, ValueError):
    """The file is not a usable FMU (missing, not a zip, no co-simulation, no binary for this
    platform, wrong variables): a bad input (exit 2)."""


@lru_cache(maxsize=16)
def _read(path: str, mtime_ns: int, size: int) -> Description:
    from fmpy import read_model_description

    md = read_model_description(path)
    return Description(path, md, variables_of(md))


def read_description(fmu: str | os.PathLike) -> Description:
    """The :class:`Description` of the FMU file ``fmu``: read once per file, path, size and
    modification time (every later call is a cache hit). The exceptions of the file system
    and of fmpy (a damaged zip, bad XML) pass through: see :func:`describe`."""
    p = Path(fmu)
    st = p.stat()
    d = _read(str(p.resolve()), st.st_mtime_ns, st.st_size)
    return d if d.path == str(fmu) else Description(str(fmu), d.md, d.variables)


def describe(fmu) -> Description:
    """:func:`read_description`, or :class:`BadFmuError` naming the file when it is not a
    readable FMU."""
    try:
        return read_description(fmu)
    except Exception as e:  # noqa: BLE001 - a zip error, a bad XML, ...
        raise BadFmuError(f"{fmu}: not a readable FMU ({type(e).__name__}: {e})") from None


def check_fmu(fmu, what: str = "--fmu") -> Description:
    """The FMU's :class:`Description`, or an :class:`~tvharness.errors.InputError` naming the
    option ``what``: no such file, a folder, not a readable FMU (the front door of every
    command that takes an FMU)."""
    p = Path(fmu)
    if not p.is_file():
        raise InputError(f"{what} {fmu}: " + ("is a folder, not an .fmu file" if p.is_dir() else "no such file"))
    try:
        return read_description(p)
    except Exception as e:  # noqa: BLE001 - fmpy: BadZipFile, a missing or broken modelDescription.xml
        raise InputError(f"{what} {fmu}: not a readable FMU ({type(e).__name__}: {e})") from None


def variables(fmu: str | os.PathLike) -> dict[str, Variable]:
    """Every variable of the FMU at ``fmu``, in the order of its modelDescription."""
    return dict(read_description(fmu).variables)


def _by_causality(fmu, causality: str) -> list[Variable]:
    return [v for v in variables(fmu).values() if v.causality == causality]


def parameters(fmu) -> dict[str, Variable]:
    """The parameters (causality ``parameter``), by name, in table order."""
    return {v.name: v for v in _by_causality(fmu, "parameter")}


def outputs(fmu) -> list[str]:
    """Names of the outputs, in table order."""
    return [v.name for v in _by_causality(fmu, "output")]


def inputs(fmu) -> list[str]:
    """Names of the inputs, in table order."""
    return [v.name for v in _by_causality(fmu, "input")]


def start_values(fmu) -> dict[str, Any]:
    """Start value of every parameter."""
    return {n: v.start for n, v in parameters(fmu).items()}


def check_parameters(fmu, params: dict) -> dict:
    """``params`` checked against the FMU's parameters (names, types, declared ranges) and
    coerced; raises ValueError naming the first bad entry (an unknown name lists the known)."""
    known = parameters(fmu)
    out = {}
    for k, val in params.items():
        if k not in known:
            raise ValueError(f"the FMU has no parameter '{k}' (it has: {', '.join(known)})")
        out[k] = known[k].coerce(val)
    return out
