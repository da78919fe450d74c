"""What a motor-current log measures of the model's armature currents.

The FMU's ``current_L``/``current_R`` are the signed armature currents of the two drive
motors (positive when the motor's torque acts forward; docs/model.md eq (26)). A logger
may record something else of them; the experiment format says which
(``currents.sense``):

- ``signed``: the armature current with the model's sign (default);
- ``magnitude``: its absolute value (a current sensor that reports amperes without a
  direction);
- ``motoring``: its absolute value while the motor drives (its torque and its speed have
  the same sign) and 0 while it brakes (a sensor on the supply side of a driver that does
  not report regenerated current).

:func:`sensed` turns the model's currents into what such a log would show.
"""
from __future__ import annotations

import numpy as np

SENSES = ("signed", "magnitude", "motoring")


def sensed(current, omega, sense: str) -> np.ndarray:
    """The log's reading of the armature current ``current`` (A) of a motor turning its
    sprocket at ``omega`` (rad/s, same shape) under ``sense`` (:data:`SENSES`)."""
    current = np.asarray(current, float)
    if sense == "signed":
        return current
    if sense == "magnitude":
        return np.abs(current)
    if sense == "motoring":
        return np.where(current * np.asarray(omega, float) > 0, np.abs(current), 0.0)
    raise ValueError(f"unknown current sense {sense!r} (one of {', '.join(SENSES)})")
