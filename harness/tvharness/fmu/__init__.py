"""The FMU: one :class:`Fmu` per file, with its Co-Simulation and Model Exchange instances.

- :class:`Fmu` -- the file: its path checked, its ``modelDescription.xml`` read once
  (fmpy; :mod:`.variables`), the archive extracted once, each binary loaded once with
  the ctypes signatures of the FMI 2.0 functions (:mod:`.core`); :meth:`Fmu.cosim` and
  :meth:`Fmu.model_exchange` make instances on it;
- :class:`FmuRunner` (:mod:`.cosim`) -- a Co-Simulation instance, reused run after run
  through ``fmi2Reset``: :meth:`~FmuRunner.run` a :class:`Plan` (:mod:`.plan`),
  :meth:`~FmuRunner.final` values, :meth:`~FmuRunner.start` / :meth:`~FmuRunner.step`
  a closed loop; :func:`simulate` is one run of an FMU file;
- :class:`MeModel` (:mod:`.me`) -- a Model Exchange instance: derivatives and their
  exact Jacobians (``fmi2GetDirectionalDerivative``);
- :mod:`.logs` -- the FMU's log messages, per instance (:class:`LogSink`).

Both instance types also take an FMU file's path (then they open, and close, their own).
A failed FMI call raises :class:`tvharness.errors.FmuError` with the FMU's message.
"""
from ..errors import FmuError
from .core import FmuFile
from .cosim import CaseTimeout, FmuRunner, simulate
from .logs import LogSink
from .me import MeModel, NoModelExchange, describe_me
from .plan import MAX_POINTS, Plan, plan
from .variables import BadFmuError, Description, Variable, check_fmu, describe, read_description


class Fmu(FmuFile):
    """One FMU file and its instances (see the package doc and
    :class:`~tvharness.fmu.core.FmuFile` for the arguments). Close the instances, then the
    Fmu (or use both as context managers)."""

    def cosim(self, instance_name: str = "tvharness") -> FmuRunner:
        """A new Co-Simulation instance on this FMU."""
        return FmuRunner(self, instance_name=instance_name)

    def model_exchange(self, params=None, instance_name: str = "tvharness-me") -> MeModel:
        """A new Model Exchange instance on this FMU, initialized with ``params``."""
        return MeModel(self, params, instance_name=instance_name)


__all__ = ["BadFmuError", "CaseTimeout", "Description", "Fmu", "FmuError", "FmuFile", "FmuRunner", "LogSink",
           "MAX_POINTS", "MeModel", "NoModelExchange", "Plan", "Variable", "check_fmu", "describe",
           "describe_me", "plan", "read_description", "simulate"]
