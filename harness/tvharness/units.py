"""Units accepted in experiment files, and conversion to SI.

Each unit belongs to one dimension; a column's role (time, track speed, position,
acceleration, ...) says which dimensions it may have.  Unknown units are an error.
"""
from __future__ import annotations

import math

G0 = 9.80665  # standard gravity, m/s^2: the unit "g"

#: unit -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "rad/s": ("angular_velocity", 1.0), "deg/s": ("angular_velocity", math.pi / 180),
    "rpm": ("angular_velocity", 2 * math.pi / 60),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3), "cm/s": ("velocity", 1e-2),
    "km/h": ("velocity", 1 / 3.6),
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180),
    "m/s^2": ("acceleration", 1.0), "m/s2": ("acceleration", 1.0), "m/s²": ("acceleration", 1.0),
    "g": ("acceleration", G0), "mg": ("acceleration", G0 * 1e-3),
    "A": ("current", 1.0), "mA": ("current", 1e-3), "V": ("voltage", 1.0),
    "N": ("force", 1.0), "1": ("dimensionless", 1.0), "-": ("dimensionless", 1.0),
    "count": ("dimensionless", 1.0), "degC": ("temperature", 1.0),
}

#: column role -> dimensions it accepts
ROLE_DIMENSIONS = {
    "time": ("time",),
    "track_speed": ("angular_velocity", "velocity"),  # velocity = surface speed, / r
    "position": ("length",),
    "heading": ("angle",),
    "acceleration": ("acceleration",),
    "gyro": ("angular_velocity",),
    "current": ("current",),
}


def lookup(unit: str) -> tuple[str, float] | None:
    return UNITS.get(unit.strip())
