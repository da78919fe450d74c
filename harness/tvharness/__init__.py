"""tvharness: validation harness for the TrackedVehicle FMU.

Python API (the commands, :mod:`tvharness.commands`, call the same functions; the rooms
and their rules: ARCHITECTURE.md "The Python side"):

- :func:`tvharness.experiment.load_experiment` -- read one ``tvharness-experiment/1``
- :func:`tvharness.imu.reconstruct` -- IMU log to trajectory ("paper" or "gyro")
- :mod:`tvharness.metrics` -- Eq. (17) and the other metrics
- :class:`tvharness.fmu.Fmu` (one FMU file: ``.cosim()``, ``.model_exchange(params)``),
  :class:`tvharness.fmu.FmuRunner`, :func:`tvharness.fmu.simulate` -- drive the FMU
- :func:`tvharness.compare.compare` -- one experiment against a model
- :func:`tvharness.validate.validate` -- folders of experiments to a report
- :func:`tvharness.generate.generate` -- the shipped synthetic experiments
- :func:`tvharness.manoeuvres.run_manoeuvres` -- the paper's three manoeuvres
- :func:`tvharness.outdir.check_out`, :func:`tvharness.outdir.write_folder` -- output folders
"""
from .errors import ExperimentError
from .experiment import FORMAT, load_experiment

__all__ = ["ExperimentError", "FORMAT", "load_experiment"]
__version__ = "0.1.0"
