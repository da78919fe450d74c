"""Compatibility: the FMU's variables moved to :mod:`tvharness.fmu.variables`. No module
of the harness imports this one."""
from .fmu.variables import (Description, Variable, check_parameters, inputs, outputs,  # noqa: F401
                            parameters, start_values, variables)
