"""Parameter studies: grids, Monte-Carlo samples, inputs and experiments.

A sweep is declared in a small TOML (or JSON) file (format: ``docs/sweep.md``).
Every case of the sweep is one run of the FMU; it yields one row (the swept
parameters and inputs, the final value of every output, and the RMSE against an
experiment when the case has one). Rows are written to CSV or Parquet as their
chunk finishes, so an interrupted sweep keeps what it has and ``--resume`` runs only
the cases that are missing or failed (a retried case's row replaces its failed one).
Case ids are a hash of the case's content, so the same sweep file gives the same ids.

The package has three parts:

- :mod:`.spec` -- reading and checking definitions (limits included, before any case
  is made), distributions, the lazy case space, case ids;
- :mod:`.execute` -- running cases on :class:`tvharness.fmu.FmuRunner` (the harness's
  one FMU driver, with its fast final-values path), in local worker processes or on
  a Dask cluster;
- :mod:`.results` -- the CSV/Parquet rows and resume bookkeeping;

and the harness's :mod:`tvharness.scratch` (temporary folders owned by a live process,
cleaned by the next run even after a ``kill -9``). The command ``tvharness sweep`` is :mod:`tvharness.commands.sweep`.
"""
from ..fmu import CaseTimeout
from .execute import CaseRunner, Job, LocalPool, SweepResult, loaded_runners, run_cases, run_chunk, run_sweep
from .results import RowWriter, read_results
from .spec import (INPUTS, Case, ExperimentRun, SweepError, SweepSpec, check_spec, load_experiment,
                   load_spec, parse_spec, read_definition, sample_distribution)

__all__ = [
    "Case", "CaseRunner", "CaseTimeout", "ExperimentRun", "INPUTS", "Job", "LocalPool", "RowWriter",
    "SweepError", "SweepResult", "SweepSpec", "check_spec", "load_experiment", "load_spec",
    "loaded_runners", "parse_spec", "read_definition", "read_results", "run_cases", "run_chunk",
    "run_sweep", "sample_distribution",
]
