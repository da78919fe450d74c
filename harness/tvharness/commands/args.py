"""What several commands parse the same way: ``name=value`` lists, numbers of seconds,
worker counts, the FMU parameters of ``--param`` and ``--params``; and the two ways a
command writes to the terminal besides its result (:func:`say`, :func:`warn`)."""
from __future__ import annotations

import argparse
import math
import sys

from ..calibrate.params import load_params
from ..errors import InputError
from ..fmu import check_fmu


def say(msg: str) -> None:
    """A line for the user on stderr (progress, notes): stdout is for results."""
    print(msg, file=sys.stderr, flush=True)


def warn(msg: str) -> None:
    """A warning on stderr, prefixed ``warning:`` unless it names its file already."""
    print(msg if ": warning: " in msg or msg.startswith("warning:") else f"warning: {msg}", file=sys.stderr)


def parse_assignments(text: str | None, what: str) -> dict:
    """``"a=1,b=2"`` -> ``{"a": 1.0, "b": 2.0}``; an InputError names a bad item."""
    out: dict = {}
    if text is None:
        return out
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise InputError(f"{what}: '{item}' is not name=value (e.g. {what} u=0.1,omega_L=4)")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k:
            raise InputError(f"{what}: '{item}' has no name before '='")
        try:
            x = float(v)
        except ValueError:
            raise InputError(f"{what}: {k} = '{v}' is not a number") from None
        if not math.isfinite(x):
            raise InputError(f"{what}: {k} = {v} is not a finite number")
        if k in out:
            raise InputError(f"{what}: {k} is given twice")
        out[k] = x
    return out


def parse_params(text: str | None) -> dict:
    """``--param lateral_law=1,m=1.8``: numbers; integral values become ints (Integer and
    Enumeration parameters), the FMU's own check then applies."""
    p = parse_assignments(text, "--param")
    return {k: (int(v) if float(v).is_integer() else v) for k, v in p.items()}


def fmu_parameters(param: str | None, params_file, fmu, default: str = "") -> dict:
    """The FMU parameters of ``--param`` and ``--params``: ``default`` (the command's
    ``--param`` default, used only when ``--param`` is not given), under the parameter
    file's ``[parameters]`` (``tvharness-params/1``, checked against the FMU), under
    ``--param``'s values."""
    base = parse_params(default) if param is None else {}
    from_file = {}
    if params_file is not None:
        check_fmu(fmu)  # the file is checked against the FMU: a clear message when there is none
        from_file = load_params(params_file, fmu).parameters
    return {**base, **from_file, **parse_params(param)}


def calibration_b_eff(params_file) -> float | None:
    """The kinematic baseline's effective track width ``[baselines] B_eff`` (m) of a
    calibration's parameter file (read by the loader of :func:`fmu_parameters`), or None
    when it has none."""
    v = load_params(params_file).baselines.get("B_eff")
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 \
        else None


def seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number of seconds > 0")
    return v


def int_in(lo: int, hi: int):
    """argparse type: an integer in [lo, hi]."""
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is not in [{lo}, {hi}]")
        return v
    return conv
