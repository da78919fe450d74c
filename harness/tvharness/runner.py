"""Compatibility: the FMU driver moved to :mod:`tvharness.fmu` (``FmuRunner``, ``Plan``,
``plan``, ``simulate``, ...). No module of the harness imports this one."""
from .fmu import (MAX_POINTS, BadFmuError, CaseTimeout, FmuError, FmuRunner, Plan,  # noqa: F401
                  describe, plan, simulate)
from .fmu.core import COMMON, COSIM, DISCARD, ERROR, FATAL, OK, WARNING  # noqa: F401
