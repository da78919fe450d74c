"""``tvharness calibrate``: fit the FMU's parameters to recorded runs (docs/calibrate.md)."""
from .spec import CalibSpec, SpecError, load_spec  # noqa: F401
