"""The schema of a ``tvharness-params/1`` file: every table's keys and their types, checked
once when the file is read (:func:`check`), so that no reader of a table (``validate
--params --baselines``, ``export-fmu``'s documentation, ``track``/``linearize --params``)
meets a value of the wrong type. ``[parameters]`` itself is checked by
:func:`tvharness.calibrate.params.load_params` (names, types and ranges against the FMU).

A type is one of: :data:`NUMBER` (an int or float, NaN allowed: a statistic without data
is written ``nan``), :data:`FINITE` (a finite number), :data:`STR`, :data:`BOOL`,
``Array(item, n)`` (``n`` items, or any number when None), ``Table(keys, other=None)``
(the known ``keys`` with their types; other keys allowed with type ``other``, or, with
``other=None``, allowed and not checked: provenance grows). Keys are optional unless
listed in ``Table.required``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError

NUMBER, FINITE, STR, BOOL = "a number", "a finite number", "a string", "true or false"


@dataclass(frozen=True)
class Array:
    item: object
    n: int | None = None


@dataclass(frozen=True)
class Table:
    keys: dict
    other: object = None
    required: tuple = field(default=())


ANY = object()
RUN = Table({"name": STR, "metadata": STR, "sha256": STR, "duration_s": NUMBER})
FITTED = Table({"value": FINITE, "std_error": NUMBER, "ci95": Array(NUMBER, 2), "bounds": Array(NUMBER, 2),
                "start": NUMBER, "unit": STR, "at_bound": BOOL}, other=ANY)
SCHEMA = Table({
    "format": STR,
    "parameters": Table({}, other=ANY),   # load_params checks it against the FMU
    "fitted": Table({}, other=FITTED),
    "current_model": Table({"a0": FINITE, "a1": FINITE, "unit_a0": STR, "unit_a1": STR, "model": STR},
                           other=ANY, required=("a0", "a1")),
    "time_offsets": Table({"mode": STR}, other=Table({"file": NUMBER, "fitted": NUMBER}, other=ANY)),
    "baselines": Table({"B": NUMBER, "B_eff": NUMBER, "note": STR,
                        "icr": Table({"y_L": NUMBER, "y_R": NUMBER, "x_ICR": NUMBER}, other=ANY,
                                     required=("y_L", "y_R", "x_ICR"))}, other=ANY),
    "provenance": Table({
        "date": STR, "status": STR, "message": STR, "fmu": STR, "fmu_guid": STR, "fmu_sha256": STR,
        "spec": STR, "spec_sha256": STR,
        "objective": Table({"signals": Table({}, other=NUMBER), "loss": STR, "f_scale": NUMBER, "sample_hz": NUMBER,
                            "scales": Table({}, other=NUMBER)}, other=ANY),
        "fit": Table({}, other=ANY),
        "cost": NUMBER, "cost_at_start": NUMBER, "evaluations": NUMBER, "simulations": NUMBER, "wall_s": NUMBER,
        "training": Array(RUN), "test": Array(RUN),
        "correlation": Table({"names": Array(STR), "matrix": Array(Array(NUMBER))}, other=ANY),
        "autocorrelation_inflation": NUMBER, "warnings": Array(STR),
    }, other=ANY),
}, other=ANY)


def _is(kind, v) -> bool:
    if kind is ANY:
        return True
    if kind == NUMBER:
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if kind == FINITE:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if kind == STR:
        return isinstance(v, str)
    if kind == BOOL:
        return isinstance(v, bool)
    return False


def _describe(v) -> str:
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _want(kind) -> str:
    if isinstance(kind, Table):
        keys = list(kind.keys)
        return "a table" + (f" of {', '.join(keys[:6])}{', ...' if len(keys) > 6 else ''}" if keys else "")
    if isinstance(kind, Array):
        return (f"an array of {kind.n} " if kind.n else "an array of ") + _want(kind.item).replace("a ", "", 1) + "s"
    return kind


def _check(kind, v, where: str, errors: list) -> None:
    if isinstance(kind, Table):
        if not isinstance(v, dict):
            errors.append((where, f" = {_describe(v)}: must be {_want(kind)}"))
            return
        for k in kind.required:
            if k not in v:
                errors.append((where, f": missing {k}"))
        for k, x in v.items():
            sub = kind.keys.get(k, kind.other)
            if sub is not None and sub is not ANY:
                _check(sub, x, f"{where}.{k}" if where else k, errors)
    elif isinstance(kind, Array):
        if not isinstance(v, list) or (kind.n is not None and len(v) != kind.n):
            errors.append((where, f" = {_describe(v)}: must be {_want(kind)}"))
            return
        for i, x in enumerate(v):
            _check(kind.item, x, f"{where}[{i}]", errors)
    elif not _is(kind, v):
        errors.append((where, f" = {_describe(v)}: must be {kind}"))


def check(path, data: dict) -> None:
    """Every table of the parameter file ``data`` against :data:`SCHEMA`; an InputError
    naming the file and each value of the wrong type (``[table] key = value: must be ...``)."""
    errors: list = []
    _check(SCHEMA, data, "", errors)
    if errors:
        shown = []
        for where, text in errors[:5]:
            table, _, key = where.partition(".")
            shown.append(f"[{table}] {key}{text}" if key else (f"[{table}]{text}" if text.startswith(":")
                                                               else f"{table}{text}"))
        more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
        raise InputError(f"--params {path}: " + "; ".join(shown) + more)
