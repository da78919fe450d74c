"""The paths' input bounds against the FMU's declared input range (its validated envelope).

A path's ``[limits] omega_min``/``omega_max`` bound both controllers' track speeds; beyond
the FMU's declared ``min``/``max`` of ``omega_L``/``omega_R`` the FMU still runs, but the
model is not validated there: a path that needs such speeds (a ``speed`` beyond the
inputs' range) is refused before anything runs, with the range and what to change.
"""
from __future__ import annotations

from ..errors import InputError


def check_limits(paths, variables: dict) -> None:
    """Every path's ``[limits]`` within the declared range of both inputs (InputError)."""
    for p in paths:
        for side in ("omega_L", "omega_R"):
            var = variables.get(side)
            if var is None:
                continue
            lo, hi = p.limits["omega_min"], p.limits["omega_max"]
            if (var.min is not None and lo < var.min) or (var.max is not None and hi > var.max):
                raise InputError(f"path '{p.name}': [limits] omega_min = {lo:g}, omega_max = {hi:g} rad/s reach "
                                 f"beyond the FMU's declared input range of {side}, {var.range_text()}: the model is "
                                 f"validated inside it; keep the limits inside (a speed that needs more is beyond "
                                 "the vehicle's inputs)")
