"""Simulations of the calibration's runs, in parallel on the sweep package's pools.

A *task* is one run simulated with one parameter set and one time correction of its
inputs: ``(task id, run index, params, offset)``, ``offset`` in s or ``(offset, rate)``: the
inputs' times ``t`` become ``t + offset + rate (t - t_centre)``. :class:`Evaluator` sends a batch of
tasks to the sweep package's local worker processes (:class:`tvharness.sweep.execute.LocalPool`,
one FMU instance each, reused through ``fmi2Reset``) or to a Dask cluster
(:class:`tvharness.sweep.execute.DaskPool`), or runs them in this process
(``workers=0``), and returns each task's outputs on the run's comparison grid (or the
error that stopped it). The job shipped to the workers (:class:`CalibJob`) holds only
what the simulations need: each run's inputs, grid and the outputs to read.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FmuError, InputError
from ..fmu import BadFmuError, CaseTimeout, FmuRunner, describe, plan
from ..sweep.execute import DaskPool, LocalPool, close_client, connect, file_sha
from ..scratch import Scratch


@dataclass
class RunInputs:
    """What a worker needs to simulate one run."""

    t_in: np.ndarray
    omega_L: np.ndarray
    omega_R: np.ndarray
    interpolation: str
    t_out: np.ndarray
    t_centre: float | None = None   # the clock rate's pivot (default: the middle of the inputs' span)

    def shifted(self, offset) -> np.ndarray:
        """The inputs' times with a fitted offset, or (offset, rate)."""
        if isinstance(offset, tuple):
            d0, d1 = offset
            c = self.t_centre if self.t_centre is not None else 0.5 * float(self.t_in[0] + self.t_in[-1])
            return self.t_in + d0 + d1 * (self.t_in - c) if d1 else self.t_in + d0
        return self.t_in + offset


@dataclass
class CalibJob:
    """A calibration's simulations, in the shape the sweep package's pools run (see
    :class:`tvharness.sweep.execute.Job`: ``make_runner`` and ``run_chunk``)."""

    runs: list
    outputs: tuple
    fmu_sha: str
    fmu_path: str | None = None
    unzip_dir: str | None = None
    fmu_bytes: bytes | None = field(default=None, repr=False)
    description: Any = field(default=None, repr=False)
    token: str = field(default_factory=lambda: __import__("uuid").uuid4().hex)

    @property
    def key(self) -> str:
        return f"calibrate:{self.fmu_sha}:{self.token}"

    def make_runner(self, fmu_path, unzip_dir, extracted: bool, description=None) -> FmuRunner:
        return FmuRunner(fmu_path, instance_name="calibrate", unzip_dir=unzip_dir, extracted=extracted,
                         description=description)

    def run_chunk(self, runner: FmuRunner, tasks):
        ids, results = [], []
        for tid, k, params, offset in tasks:
            ids.append(tid)
            results.append(simulate_task(runner, self.runs[k], params, offset, self.outputs))
        return {"ids": ids, "results": results}, len(ids)


def simulate_task(runner: FmuRunner, run: RunInputs, params: dict, offset, outputs) -> Any:
    """One simulation: ``{output: array on run.t_out}``, or ``"error: ..."``."""
    try:
        p = plan(run.shifted(offset), run.omega_L, run.omega_R, interpolation=run.interpolation, t_out=run.t_out)
        res = runner.run(p, params=params, outputs=outputs)
        return {o: np.array(res[o]) for o in outputs}
    except (FmuError, CaseTimeout, ValueError) as e:
        return f"error: {type(e).__name__}: {e}"
    except Exception as e:  # noqa: BLE001 - reported with the task
        return f"error: {type(e).__name__}: {e}"


class Evaluator:
    """Runs batches of tasks (see the module doc). ``workers``: local processes (default:
    the CPU count; 0: this process); ``scheduler``: a Dask scheduler address instead.
    ``on_done(n)`` is called as simulations finish (the progress bar)."""

    def __init__(self, fmu, runs: list, outputs, workers: int | None = None, scheduler: str | None = None,
                 connect_timeout: float = 10.0, on_done=None):
        from fmpy import extract

        self.fmu = Path(fmu)
        self.on_done = on_done
        self.n_sims = 0
        self.n_failed = 0
        self._pool = self._dask = self._client = self._runner = None
        self._scratch = Scratch("run")
        try:
            try:
                description = describe(self.fmu).require_cosim()
            except BadFmuError as e:
                raise InputError(str(e)) from None
            unzip = self._scratch.path / "fmu"
            extract(str(self.fmu), unzipdir=str(unzip))
            self.job = CalibJob(list(runs), tuple(outputs), file_sha(self.fmu), fmu_path=str(self.fmu.resolve()),
                                unzip_dir=str(unzip), description=description)
            if workers is None:
                workers = os.cpu_count() or 1
            self.workers = workers
            if scheduler:
                self._client = connect(scheduler, connect_timeout)
                job = CalibJob(self.job.runs, self.job.outputs, self.job.fmu_sha, fmu_bytes=self.fmu.read_bytes(),
                               token=self.job.token)
                self._dask = DaskPool(self._client, job)
                self.where = f"Dask scheduler {scheduler} ({self._dask.n_threads} threads)"
            elif workers > 0:
                self._pool = LocalPool(workers, self.job)
                self.where = f"{workers} local worker process(es)"
            else:
                self.where = "this process"
            # this process's own instance: checks the FMU now, runs the tasks with workers=0
            self._runner = self.job.make_runner(self.fmu, unzip, True, description)
        except BaseException:
            self.close_all()  # the scratch folder too: a refused calibration leaves nothing
            raise

    def run(self, tasks) -> list:
        """Results of ``tasks`` (list of ``(run index, params, offset)``), in order."""
        items = [(i, k, p, o) for i, (k, p, o) in enumerate(tasks)]
        out: list = [None] * len(items)

        def take(cols, n):
            for tid, res in zip(cols["ids"], cols["results"]):
                out[tid] = res
                self.n_sims += 1
                if isinstance(res, str):
                    self.n_failed += 1
            if self.on_done is not None:
                self.on_done(n)

        def dead(chunk, why):
            take({"ids": [c[0] for c in chunk], "results": [f"error: WorkerDied: {why}"] * len(chunk)}, len(chunk))

        chunks = iter([[it] for it in items])
        if self._dask is not None:
            self._dask.run(chunks, take)
        elif self._pool is not None:
            self._pool.run(chunks, take, dead)
        else:
            for ch in chunks:
                take(*self.job.run_chunk(self._runner, ch))
        return out

    @property
    def runner(self) -> FmuRunner:
        """This process's own Co-Simulation instance (the FMU checked; the tasks of
        ``workers=0``; after the pool: :meth:`run_here`, the dead-zone check)."""
        return self._runner

    def run_here(self, tasks) -> list:
        """The same in this process (after an interruption, when the pool is gone)."""
        return [simulate_task(self._runner, self.job.runs[k], p, o, self.job.outputs) for k, p, o in tasks]

    def close(self, graceful: bool = True) -> None:
        if self._pool is not None:
            self._pool.close(graceful)
            self._pool = None
        if self._client is not None:
            close_client(self._client)
            self._client = self._dask = None

    def close_all(self) -> None:
        self.close(graceful=True)
        if self._runner is not None:
            self._runner.close()
            self._runner = None
        self._scratch.close()


class InProcess:
    """The :class:`Evaluator`'s interface on an FMU instance that exists already (a worker's,
    running one cross-validation fold): every task in this process."""

    where = "this process"

    def __init__(self, runner: FmuRunner, runs: list, outputs, on_done=None):
        self.job = CalibJob(list(runs), tuple(outputs), "")
        self._runner = runner
        self.on_done = on_done
        self.n_sims = 0
        self.n_failed = 0

    def run(self, tasks) -> list:
        out = []
        for k, p, o in tasks:
            res = simulate_task(self._runner, self.job.runs[k], p, o, self.job.outputs)
            self.n_sims += 1
            self.n_failed += isinstance(res, str)
            out.append(res)
        if self.on_done is not None:
            self.on_done(len(tasks))
        return out

    run_here = run

    @property
    def runner(self) -> FmuRunner:
        return self._runner

    def close(self, graceful: bool = True) -> None:
        pass

    def close_all(self) -> None:
        pass
