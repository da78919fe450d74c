"""Running a sweep: cases on the harness's FMU driver, in local worker processes or on Dask.

- :class:`CaseRunner` runs :class:`~.spec.Case` objects on one
  :class:`tvharness.fmu.FmuRunner` (one FMU instance, ``fmi2Reset`` between
  cases). A constant-input case takes the runner's fast path: ``fmi2DoStep`` calls
  that double (``comm_step``, ``comm_step``, 2, 4, ... ``comm_step``: about log2 of the
  steps, between which the case's wall-time limit is checked) and one read of the
  outputs (``stepping = "segments"``, the default), or one ``fmi2DoStep`` per
  ``comm_step`` (``stepping = "comm_step"``). Every case has a wall-time limit: the
  definition's ``case_timeout``, else :data:`~.spec.DEFAULT_CASE_TIMEOUT`. An
  experiment case is run through the same plan ``validate`` uses.
- Local workers (:class:`LocalPool`): ``spawn``-ed processes, each connected to the
  parent by its own pipe, each loading the FMU the parent extracted once and keeping
  one instance. Cases travel as index ranges of the case space, rows come back as
  columns. A worker notices that its parent is gone (the pipe closes, and a watchdog
  thread polls ``os.getppid()``) and exits: SIGINT, SIGTERM or SIGKILL of the parent
  leave no worker behind. A worker that dies gives its chunk's cases error rows and is
  replaced.
- Dask (``scheduler=``): the same chunks as tasks; the job (FMU bytes, case space) is
  scattered once; each worker process keeps one :class:`CaseRunner` per job.
"""
from __future__ import annotations

import hashlib
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from ..errors import FmuError, InputError
from ..fmu import BadFmuError, CaseTimeout, FmuRunner, Plan, describe
from ..metrics import rmse, wrap
from ..scratch import Scratch
from .results import RowWriter
from .spec import (Case, SweepError, SweepSpec, check_chunk_size, check_spec,
                   load_spec)

MAX_WORKERS = 256
#: worker processes replaced at most this many times per sweep (a crashing FMU)
MAX_RESPAWNS = 20
#: seconds between the workers' checks that their parent is alive
WATCHDOG_S = 0.2


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM: stop, keep the rows written so far."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


# ---------------------------------------------------------------------------
# Cases on the FMU driver
# ---------------------------------------------------------------------------

class CaseRunner:
    """Runs cases on one FMU instance (a :class:`tvharness.fmu.FmuRunner`).

    ``spec`` provides the experiments of experiment cases; ``outputs`` default to all
    of the FMU's outputs. ``run(case)`` returns the case's outputs (final values) and,
    for an experiment, ``rmse_*``; a failure raises (FmuError, CaseTimeout, ValueError).
    """

    def __init__(self, fmu_path, spec: SweepSpec | None = None, case_timeout: float | None = None,
                 stepping: str = "segments", outputs: Sequence[str] | None = None,
                 unzip_dir=None, extracted: bool = False, description=None):
        self.fmu = FmuRunner(fmu_path, instance_name="sweep", unzip_dir=unzip_dir, extracted=extracted,
                             description=description)
        self.outputs = tuple(self.fmu.outputs if outputs is None else outputs)
        self.spec = spec
        self.case_timeout = case_timeout
        self.stepping = stepping

    def close(self) -> None:
        self.fmu.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def run(self, case: Case) -> dict:
        if case.experiment is not None:
            return self._run_experiment(case)
        h = case.comm_step
        if h is not None and self.stepping == "comm_step":
            p = Plan.constant(case.omega_L, case.omega_R, case.duration, comm_step=h)
        elif h is not None and self.case_timeout is not None:  # the timeout checked between doubling steps
            p = Plan.doubling(case.omega_L, case.omega_R, max(1, round(case.duration / h)), h)
        else:  # the stepped run's end, n * comm_step, in one step
            d = case.duration if h is None else max(1, round(case.duration / h)) * h
            p = Plan.constant(case.omega_L, case.omega_R, d)
        return self.fmu.final(p, params=case.params, outputs=self.outputs, timeout=self.case_timeout,
                              merge=False)

    def _run_experiment(self, case: Case) -> dict:
        if self.spec is None:
            raise SweepError(f"experiment {case.experiment!r}: this runner has no sweep definition")
        e = self.spec.experiment(case.experiment)
        if e.digest != case.experiment_digest:
            raise SweepError(f"experiment {case.experiment!r} differs from the one of this case")
        sim = self.fmu.run(e.plan, params=case.params, outputs=("X", "Y", "psi"), timeout=self.case_timeout)
        row = self.fmu.read(self.outputs)
        dX, dY = sim["X"] - e.X, sim["Y"] - e.Y
        row["rmse_X"] = rmse(e.X, sim["X"])
        row["rmse_Y"] = rmse(e.Y, sim["Y"])
        row["rmse_pos"] = rmse((dX * dX + dY * dY) ** 0.5, 0.0)
        row["rmse_psi"] = math.nan if e.psi is None else rmse(wrap(e.psi - sim["psi"]), 0.0)
        return row


def _status(exc: BaseException) -> str:
    return f"error: {type(exc).__name__}: {exc}"


def run_cases(runner: CaseRunner, spec: SweepSpec, indices: Iterable[int], columns: Sequence[str]):
    """Run the cases ``indices`` of ``spec``; their rows as columns ``({column: [...]}, n)``.
    A failing case gives a row with its status (the error and the FMU's message)."""
    cols: dict[str, list] = {c: [] for c in columns}
    n = 0
    for i in indices:
        case = spec.case(i)
        row = case.columns()
        try:
            row.update(runner.run(case))
            row["status"] = "ok"
        except (FmuError, CaseTimeout, ValueError) as exc:
            row["status"] = _status(exc)
        except Exception as exc:  # noqa: BLE001 - reported in the case's row
            row["status"] = _status(exc)
        for c, lst in cols.items():
            lst.append(row.get(c))
        n += 1
    return cols, n


# ---------------------------------------------------------------------------
# The job: what a worker needs
# ---------------------------------------------------------------------------

@dataclass
class Job:
    spec: SweepSpec
    columns: list[str]
    outputs: tuple[str, ...]
    fmu_sha: str
    fmu_path: str | None = None        # local: the FMU file ...
    unzip_dir: str | None = None       # ... and the folder the parent extracted it to
    fmu_bytes: bytes | None = field(default=None, repr=False)  # Dask: the FMU itself
    case_timeout: float | None = None
    stepping: str = "segments"
    description: Any = field(default=None, repr=False)  # the FMU's (model description, variables)

    @property
    def key(self) -> str:
        exps = ",".join(e.digest for e in self.spec.experiments)
        return f"{self.fmu_sha}:{self.case_timeout}:{self.stepping}:{exps}"

    # The two methods a worker calls (locally or on Dask): any job with these methods and
    # the fields above (fmu_sha, fmu_path, unzip_dir, fmu_bytes, description, key) runs on
    # the same pools; tvharness.calibrate uses it for its residual evaluations.
    def make_runner(self, fmu_path, unzip_dir, extracted: bool, description=None) -> "CaseRunner":
        """The worker's runner for this job (one FMU instance)."""
        return CaseRunner(fmu_path, self.spec, self.case_timeout, self.stepping, self.outputs,
                          unzip_dir=unzip_dir, extracted=extracted, description=description)

    def run_chunk(self, runner: "CaseRunner", indices):
        """One chunk of work on the worker's runner: ``(columns, n)``."""
        return run_cases(runner, self.spec, indices, self.columns)


def file_sha(path: Path) -> str:
    """SHA-256 of a file (the FMU's: the key of a job on Dask workers)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------
# Local worker processes
# ---------------------------------------------------------------------------

def _watch_parent(ppid: int) -> None:
    def watch():
        while True:
            time.sleep(WATCHDOG_S)
            if os.getppid() != ppid:
                os._exit(0)
    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_main(conn, ppid: int) -> None:
    """A local worker: get the job, then run index chunks until told to stop or the parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent decides
    if os.getppid() != ppid:
        os._exit(0)
    _watch_parent(ppid)
    try:
        msg = conn.recv()
    except (EOFError, OSError):
        os._exit(0)
    if msg[0] != "job":
        os._exit(1)
    job = msg[1]  # a Job, or any job with make_runner/run_chunk (see Job)
    try:
        runner = job.make_runner(job.fmu_path, job.unzip_dir, True, job.description)
    except BaseException as e:  # noqa: BLE001 - reported to the parent
        try:
            conn.send(("error", _status(e)))
        finally:
            os._exit(1)
    conn.send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            os._exit(0)
        if msg[0] == "stop":
            break
        _, cid, indices = msg
        cols, n = job.run_chunk(runner, indices)
        try:
            conn.send(("rows", cid, cols, n))
        except (EOFError, OSError):
            os._exit(0)
    runner.close()
    conn.close()
    os._exit(0)  # nothing left to flush: skip the interpreter's teardown, the parent is waiting


class _Worker:
    """One worker process. Its arguments are small (the job follows through the pipe), so
    that starting it does not wait for the interpreter to come up: workers boot in parallel."""

    def __init__(self, ctx, job: Job | None):
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True,
                                name="tvharness-sweep-worker")
        self.proc.start()
        child.close()
        self.inflight: dict[int, Sequence[int]] = {}
        self.ready = False
        self.job = job
        self.sent = False

    def send_job(self) -> None:
        """Send the job from a thread: the send blocks until the new interpreter reads it, and
        the parent has its own preparation to do meanwhile. Nothing else is sent to the
        worker before it answers "ready", so the thread is the pipe's only writer until then."""
        if not self.sent and self.job is not None:
            self.sent = True

            def send():
                try:
                    self.conn.send(("job", self.job))
                except (EOFError, OSError):
                    pass  # dead already: noticed through its sentinel
            threading.Thread(target=send, name="tvharness-sweep-job", daemon=True).start()


class LocalPool:
    """``n`` spawned worker processes running chunks of ``job`` (see the module doc)."""

    def __init__(self, n: int, job: Job | None):
        """``job=None`` starts the processes now and sends them the job later
        (:meth:`start_job`): their interpreters boot while the caller prepares the job."""
        import multiprocessing as mp

        self.job = job
        self._ctx = mp.get_context("spawn")
        self.workers = [_Worker(self._ctx, job) for _ in range(n)]
        self.respawns = 0
        self.t_ready = None  # perf_counter() when every worker had reported ready
        for w in self.workers:
            w.send_job()

    def start_job(self, job: Job) -> None:
        """The job of a pool started without one: sent to every worker (once)."""
        if self.job is not None:
            raise RuntimeError("this pool has its job already")
        self.job = job
        for w in self.workers:
            w.job = job
            w.send_job()

    def pids(self) -> list[int]:
        return [w.proc.pid for w in self.workers]

    def run(self, chunks: Iterator[Sequence[int]], take, dead_rows, prefetch: int = 2) -> None:
        """Feed ``chunks`` to the workers; ``take(cols, n)`` for every finished chunk,
        ``dead_rows(indices, why)`` for the chunks of a worker that died."""
        from multiprocessing.connection import wait

        cid = 0
        pending = True

        def feed(w: _Worker):
            nonlocal cid, pending
            while pending and w.ready and len(w.inflight) < prefetch:
                try:
                    ch = next(chunks)
                except StopIteration:
                    pending = False
                    return
                cid += 1
                w.inflight[cid] = ch
                w.conn.send(("run", cid, ch))

        while True:
            busy = [w for w in self.workers if w.inflight or not w.ready]
            if not pending and not busy:
                return
            if not busy and pending:  # every worker idle: should not happen, feed them
                for w in self.workers:
                    feed(w)
                continue
            ready = set(wait([w.conn for w in self.workers] + [w.proc.sentinel for w in self.workers]))
            for w in list(self.workers):
                dead = False
                if w.conn in ready or w.proc.sentinel in ready:
                    try:
                        while w.conn.poll():
                            msg = w.conn.recv()
                            if msg[0] == "ready":
                                w.ready = True
                                if self.t_ready is None and all(x.ready for x in self.workers):
                                    self.t_ready = time.perf_counter()
                            elif msg[0] == "rows":
                                del w.inflight[msg[1]]
                                take(msg[2], msg[3])
                            elif msg[0] == "error":
                                raise SweepError(f"a worker process could not start: {msg[1]}")
                    except (EOFError, OSError):
                        dead = True
                    if w.proc.sentinel in ready and not w.proc.is_alive():
                        dead = True
                if not dead:
                    try:
                        feed(w)
                    except (EOFError, OSError):
                        dead = True
                if dead:
                    w.proc.join(5.0)
                    self._replace(w, dead_rows)

    def _replace(self, w: _Worker, dead_rows) -> None:
        code = w.proc.exitcode
        why = f"the worker process ended (exit code {code}) while running this chunk"
        for ch in w.inflight.values():
            dead_rows(ch, why)
        w.inflight.clear()
        w.conn.close()
        i = self.workers.index(w)
        if self.respawns >= MAX_RESPAWNS:
            raise SweepError(f"worker processes died {self.respawns + 1} times (last exit code {code}); stopped")
        self.respawns += 1
        self.workers[i] = _Worker(self._ctx, self.job)
        self.workers[i].send_job()

    def close(self, graceful: bool) -> None:
        for w in self.workers:
            if graceful and w.proc.is_alive():
                try:
                    w.conn.send(("stop",))
                except (EOFError, OSError):
                    pass
        deadline = time.monotonic() + (5.0 if graceful else 0.0)
        for w in self.workers:
            if graceful:
                w.proc.join(max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.terminate()
        for w in self.workers:
            w.proc.join(2.0)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.conn.close()


# ---------------------------------------------------------------------------
# Dask
# ---------------------------------------------------------------------------

_RUNNERS: dict[str, tuple[Any, Any]] = {}


def loaded_runners() -> int:
    """How many runners this process keeps for Dask jobs (one per job)."""
    return len(_RUNNERS)


def run_chunk(job, indices):
    """A Dask task: run chunk ``indices`` of ``job`` on this process's runner for the job."""
    entry = _RUNNERS.get(job.key)
    if entry is None:
        scratch = Scratch("dask")
        path = scratch.path / f"{job.fmu_sha[:12]}.fmu"
        path.write_bytes(job.fmu_bytes)
        runner = job.make_runner(path, scratch.path / "fmu", False)
        entry = _RUNNERS[job.key] = (runner, scratch)
    return job.run_chunk(entry[0], indices)


#: the loggers of a Dask client: while a command uses the cluster they show warnings and
#: errors without tracebacks (a dead scheduler is the command's own message, exit 2)
DASK_LOGGERS = ("distributed", "tornado", "asyncio")


class _NoTraceback:
    """A logging filter: the record's message, not its traceback."""

    @staticmethod
    def filter(record) -> bool:
        record.exc_info = None
        record.exc_text = None
        record.stack_info = None
        return True


_quiet: dict = {"depth": 0, "levels": {}}


def quiet_dask(on: bool) -> None:
    """Turn the client's logging down (``on``) for the time a command uses the cluster, and
    back (nested calls count)."""
    import logging

    _quiet["depth"] = max(0, _quiet["depth"] + (1 if on else -1))
    if on and _quiet["depth"] == 1:
        for name in DASK_LOGGERS:
            lg = logging.getLogger(name)
            _quiet["levels"][name] = lg.level
            lg.setLevel(logging.WARNING)
            for h in lg.handlers:
                h.addFilter(_NoTraceback)
            lg.addFilter(_NoTraceback)
    elif not on and _quiet["depth"] == 0:
        for name, level in _quiet["levels"].items():
            lg = logging.getLogger(name)
            lg.setLevel(level)
            for h in lg.handlers:
                h.removeFilter(_NoTraceback)
            lg.removeFilter(_NoTraceback)
        _quiet["levels"] = {}


def connect(address: str, timeout: float):
    """A dask.distributed Client of ``address``, or a SweepError within ``timeout`` seconds;
    the client's logging turned down until :func:`close_client`."""
    try:
        from distributed import Client
    except ImportError as e:  # pragma: no cover - pinned in requirements.txt
        raise SweepError(f"--scheduler needs dask.distributed ({e})") from None
    try:
        client = Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise SweepError(f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s "
                         f"({type(e).__name__}: {e})") from None
    quiet_dask(True)
    return client


class ClusterLost(SweepError, InputError):
    """The Dask cluster went away during a run (the scheduler died, or no worker is left):
    a message, exit 2; what was finished is kept."""


#: times a chunk is sent again after the worker running it died, while the cluster has workers
DASK_RETRIES = 2


def _cluster_failure(e: BaseException) -> bool:
    """An exception of the cluster, not of a task: a lost connection, a cancelled future, a
    killed worker (run_chunk itself catches every error of a case)."""
    mod = type(e).__module__ or ""
    return (mod.startswith(("distributed", "tornado", "asyncio")) or isinstance(e, (OSError, TimeoutError))
            or type(e).__name__ in ("CancelledError", "FutureCancelledError", "KilledWorker", "CommClosedError"))


class DaskPool:
    """A job on a ``dask.distributed`` cluster: the job is scattered once, then
    :meth:`run` sends chunks as tasks as often as needed (the workers keep their runner
    for the job between calls). A chunk whose worker died is sent again (up to
    :data:`DASK_RETRIES` times) while the cluster has workers; a cluster that is gone is
    :class:`ClusterLost`."""

    def __init__(self, client, job):
        self.client = client
        try:
            self.n_threads = sum(client.nthreads().values()) or 1
            [self._job] = client.scatter([job], broadcast=True, hash=False)
        except Exception as e:  # noqa: BLE001 - the cluster went away between connect and now
            if not _cluster_failure(e):
                raise
            raise ClusterLost(f"the Dask cluster is not usable ({type(e).__name__}: {e})") from None

    def run(self, chunks: Iterator, take) -> None:
        from distributed import as_completed

        client = self.client
        futs = as_completed()
        inflight = {}

        def submit(ch=None, tries=0) -> bool:
            if ch is None:
                try:
                    ch = next(chunks)
                except StopIteration:
                    return False
            f = client.submit(run_chunk, self._job, ch, pure=False)
            inflight[f] = (ch, tries)
            futs.add(f)
            return True

        try:
            for _ in range(4 * self.n_threads):
                if not submit():
                    break
            for f in futs:
                ch, tries = inflight.pop(f)
                try:
                    cols, n = f.result()
                except Exception as e:  # noqa: BLE001 - sorted below
                    if not _cluster_failure(e):
                        raise
                    if tries < DASK_RETRIES and self.workers_left():
                        submit(ch, tries + 1)
                        continue
                    why = str(e).splitlines()[0] if str(e) else ""
                    raise ClusterLost(f"the Dask cluster failed while running a chunk of {len(ch)} task(s): "
                                      f"{type(e).__name__}: {why}") from None
                take(cols, n)
                submit()
        except ClusterLost:
            self.cancel(list(inflight))
            raise
        except BaseException as e:
            self.cancel(list(inflight))
            if isinstance(e, Exception) and _cluster_failure(e):
                raise ClusterLost(f"the Dask cluster went away ({type(e).__name__}: {e})") from None
            raise

    def workers_left(self) -> bool:
        try:
            return bool(self.client.nthreads())
        except Exception:  # noqa: BLE001 - the scheduler is gone
            return False

    def cancel(self, futures) -> None:
        try:
            self.client.cancel(futures)
        except Exception:  # noqa: BLE001 - the scheduler is gone: nothing to cancel
            pass


def close_client(client, timeout: float = 5.0) -> None:
    """Close a Dask client without waiting long for a scheduler that is gone, and without
    the tracebacks distributed logs about it (the command says what happened)."""
    import logging

    loggers = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.utils",
                                              "distributed.core", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    try:
        for lg in loggers:
            lg.setLevel(logging.CRITICAL + 1)
        client.close(timeout=timeout)
    except Exception:  # noqa: BLE001 - a scheduler that is gone
        pass
    finally:
        for lg, lv in zip(loggers, levels):
            lg.setLevel(lv)
        quiet_dask(False)


def _run_dask(client, job: Job, chunks: Iterator[Sequence[int]], take) -> None:
    DaskPool(client, job).run(chunks, take)  # the caller closes the client (with a timeout)


# ---------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------

@dataclass
class SweepResult:
    out: Path
    n_cases: int
    n_skipped: int
    n_run: int
    n_failed: int
    wall_s: float
    interrupted: bool = False
    signal: int | None = None
    #: seconds from the start until every worker was ready (``ready``) and until the last chunk of
    #: rows came (``last_rows``), and the steady-state rate (``steady_rate``): cases per second
    #: from the first chunk of rows after ``ready`` to the last chunk (NaN if too few chunks)
    timeline: dict = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.n_run / self.wall_s if self.wall_s > 0 else math.nan


def _auto_chunk(n_cases: int, n_parallel: int) -> int:
    """About 8 chunks per worker (load balance at the end), at most 50 cases (progress, loss on a kill)."""
    return max(1, min(50, math.ceil(n_cases / (8 * max(n_parallel, 1)))))


def check_workers(v) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_WORKERS:
        raise SweepError(f"workers must be an integer in [0, {MAX_WORKERS}], got {v!r}")
    return v


def run_sweep(
    spec: SweepSpec | str | os.PathLike,
    fmu: str | os.PathLike,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    chunk_size: int | None = None,
    progress: bool = True,
    limit: int | None = None,
    connect_timeout: float = 10.0,
    on_start=None,
) -> SweepResult:
    """Run every case of ``spec`` that ``out`` does not already hold.

    ``workers``: local worker processes (default: the number of CPUs; 0 runs in this
    process). ``scheduler``: a ``dask.distributed`` scheduler address, used instead of
    the local pool (``connect_timeout`` seconds to reach it). ``limit``: run at most
    this many of the missing cases (then stop, as an interrupted sweep would).
    ``on_start(info)``: called once the workers are started (``info["pids"]``).
    Everything is checked before the first case runs; a bad input is a SweepError.
    """
    fmu = Path(fmu)
    if not fmu.is_file():
        raise SweepError(f"FMU {fmu} not found")
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    check_spec(spec, fmu)
    if workers is None:
        workers = os.cpu_count() or 1
    check_workers(workers)
    chunk_size = chunk_size if chunk_size is not None else spec.chunk_size
    if chunk_size is not None:
        check_chunk_size(chunk_size)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 0):
        raise SweepError(f"limit must be an integer >= 0, got {limit!r}")
    if not (isinstance(connect_timeout, (int, float)) and 0 < connect_timeout < math.inf):
        raise SweepError(f"the scheduler timeout must be a number > 0, got {connect_timeout!r}")
    return _Sweep(spec, fmu, out, workers, scheduler, limit).run(resume, chunk_size, progress, connect_timeout,
                                                                  on_start)


class _Sweep:
    """One run of :func:`run_sweep` (its arguments checked): the pool, the row writer, this
    process's own runner, the progress bar and the counts, and their clean-up."""

    def __init__(self, spec: SweepSpec, fmu: Path, out, workers: int, scheduler, limit):
        self.spec, self.fmu, self.out, self.workers, self.scheduler, self.limit = \
            spec, fmu, out, workers, scheduler, limit
        self.n_cases = spec.n_cases()
        self.t0 = time.perf_counter()
        self.scratch = Scratch("run")
        self.runner = self.writer = self.pool = self.bar = self.client = None
        self.n_run = self.n_failed = self.n_skipped = 0
        self.arrivals: list[tuple[float, int]] = []
        self.columns: list[str] = []

    def run(self, resume, chunk_size, progress, connect_timeout, on_start) -> SweepResult:
        interrupted, signum, ok, lost = False, None, False, None
        try:
            job = self.start(resume, connect_timeout, on_start)
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=self.n_cases, initial=0, unit="case", dynamic_ncols=True, smoothing=0.1,
                                file=sys.stderr)
            chunks = self.chunks(chunk_size)
            if self.client is not None:
                _run_dask(self.client, job, chunks, self.take)
            elif self.pool is not None:
                self.pool.run(chunks, self.take, self.dead_rows)
            else:
                for ch in chunks:
                    self.take(*run_cases(self.runner, self.spec, ch, self.columns))
            ok = True
        except KeyboardInterrupt as e:
            interrupted = True
            signum = getattr(e, "signum", signal.SIGINT)
        except ClusterLost as e:
            lost = e
        finally:
            self.close(ok, interrupted)
        if lost is not None:
            kept = (f"the {self.n_run} rows of this run are kept in {self.out}; --resume continues" if self.n_run
                    else "nothing written by this run")
            raise ClusterLost(f"{lost} ({kept})") from None
        if self.limit == 0:
            self.n_skipped = len(self.writer.done)
        return SweepResult(Path(self.out), self.n_cases, self.n_skipped, self.n_run, self.n_failed,
                           time.perf_counter() - self.t0, interrupted, signum, self.timeline())

    def start(self, resume, connect_timeout, on_start) -> Job:
        """The pool's processes first (their interpreters boot, about 0.2 s, while this one
        extracts the FMU, opens the output and loads its own instance), then the job."""
        spec, fmu = self.spec, self.fmu
        if not self.scheduler and self.workers > 0:
            self.pool = LocalPool(self.workers, None) if self.limit != 0 else None
        from fmpy import extract

        try:
            description = describe(fmu).require_cosim()
            unzip = self.scratch.path / "fmu"
            extract(str(fmu), unzipdir=str(unzip))
        except BadFmuError as e:
            raise SweepError(str(e)) from None
        except Exception as e:  # noqa: BLE001 - a damaged zip
            raise SweepError(f"{fmu}: cannot extract the FMU ({type(e).__name__}: {e})") from None
        outputs = tuple(description.outputs)
        self.columns = columns = spec.columns(outputs)
        if self.scheduler and self.limit != 0:
            self.client = connect(self.scheduler, connect_timeout)
        sha = file_sha(fmu)
        identity = {"fmu_sha256": sha, "fmu_guid": description.guid, "fmu": str(fmu),
                    "definition": spec.source}
        self.writer = RowWriter(self.out, columns, resume=resume, types=spec.column_types(outputs),
                                identity=identity, dry=self.limit == 0, defer=True)
        self.done_mask = self.check_ids()  # before anything is written: a refusal leaves the output as it was
        self.writer.begin()
        job = Job(spec, columns, outputs, sha, fmu_path=str(fmu.resolve()), unzip_dir=str(unzip),
                  case_timeout=spec.timeout, stepping=spec.stepping, description=description)
        if self.client is not None:  # remote workers get the FMU itself
            job.fmu_path = job.unzip_dir = None
            job.fmu_bytes = fmu.read_bytes()
        elif self.pool is not None:
            self.pool.start_job(job)
            if on_start is not None:
                on_start({"pids": self.pool.pids()})
        try:  # this process's own instance: runs the cases with --workers 0, checks the FMU otherwise
            self.runner = CaseRunner(fmu, spec, spec.timeout, spec.stepping, outputs, unzip_dir=unzip,
                                     extracted=True, description=description)
        except (BadFmuError, FmuError) as e:
            raise SweepError(str(e)) from None
        return job

    def check_ids(self):
        """Every row of a resumed output is a case of this definition (a row of another
        definition, or an edited id, is refused before anything runs: SweepError); the
        cases whose row is ``ok`` as a bit mask (None when none is)."""
        done, failed = self.writer.done, self.writer.failed
        if not done and not failed:
            return None
        import numpy as np

        mask = np.zeros(self.n_cases, dtype=bool)
        unseen = set(done) | set(failed)
        for i in range(self.n_cases):
            cid = self.spec.case(i).id
            if cid in done:
                mask[i] = True
            unseen.discard(cid)
        if unseen:
            shown = ", ".join(sorted(unseen)[:3]) + (" ..." if len(unseen) > 3 else "")
            raise SweepError(f"{self.out}: {len(unseen)} of its {len(done) + len(failed)} rows are not cases of this "
                             f"definition ({self.n_cases} cases; case ids {shown}): rows of another definition, or "
                             "edited; --resume only continues the sweep that wrote them: write to a new --out")
        return mask

    def todo(self) -> Iterator[int]:
        """The indices of the cases to run: every case not done, at most ``limit``."""
        mask, limit, n_cases = self.done_mask, self.limit, self.n_cases
        taken = 0
        if mask is None:
            yield from range(n_cases if limit is None else min(n_cases, limit))
            return
        for i in range(n_cases):
            if limit is not None and taken >= limit:
                return
            if mask[i]:
                self.n_skipped += 1
                continue
            taken += 1
            yield i

    def chunks(self, chunk_size) -> Iterator[Sequence[int]]:
        """The cases to run in chunks: ``chunk_size``, or automatic chunks that shrink towards
        the end (each at most a 1/(4 n) share of what is left, at least a tenth of the first),
        so the workers finish together."""
        left = self.n_cases - len(self.writer.done)
        if self.limit is not None:
            left = min(left, self.limit)
        n_par = self.workers if not self.scheduler else 8
        size = chunk_size or _auto_chunk(left, n_par)
        tail = None if chunk_size else (max(1, size // 10), 4 * max(n_par, 1))
        it = self.todo()
        while True:
            want = size if tail is None else max(tail[0], min(size, -(-left // tail[1])))
            block = []
            for i in it:
                block.append(i)
                if len(block) >= want:
                    break
            left -= len(block)
            if not block:
                return
            if block[-1] - block[0] == len(block) - 1:
                yield range(block[0], block[-1] + 1)
            else:
                yield block

    def take(self, cols: dict, n: int) -> None:
        """A finished chunk's rows: written, counted, shown."""
        self.arrivals.append((time.perf_counter() - self.t0, n))
        self.writer.write_columns(cols, n)
        self.n_run += n
        self.n_failed += sum(s != "ok" for s in cols["status"])
        if self.bar is not None:
            self.bar.n = self.n_run + self.n_skipped
            self.bar.refresh()

    def dead_rows(self, indices, why: str) -> None:
        rows = []
        for i in indices:
            row = self.spec.case(i).columns()
            row["status"] = f"error: WorkerDied: {why}"
            rows.append(row)
        self.take({c: [r.get(c) for r in rows] for c in self.columns}, len(rows))

    def close(self, ok: bool, interrupted: bool) -> None:
        """Stop the pool, close the bar, the client, the writer (a failed start writes
        nothing: a resumed output stays as it was), the runner and the scratch folder;
        Ctrl-C is ignored meanwhile."""
        try:
            old = signal.signal(signal.SIGINT, signal.SIG_IGN) if threading.current_thread() is threading.main_thread() else None
        except ValueError:
            old = None
        try:
            if self.pool is not None:
                self.pool.close(graceful=ok)
            if self.bar is not None:
                self.bar.close()
            if self.client is not None:
                close_client(self.client)
            if self.writer is not None:
                if not ok and not interrupted and self.n_run == 0:
                    self.writer.abort()
                else:
                    self.writer.close(complete=ok and self.n_skipped + self.n_run == self.n_cases)
            if self.runner is not None:
                self.runner.close()
            self.scratch.close()
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)

    def timeline(self) -> dict:
        """See :attr:`SweepResult.timeline`."""
        arrivals, pool = self.arrivals, self.pool
        ready = pool.t_ready - self.t0 if pool is not None and pool.t_ready else (arrivals[0][0] if arrivals else 0.0)
        after = [(t, n) for t, n in arrivals if t > ready]
        steady = (sum(n for _, n in after[1:]) / (after[-1][0] - after[0][0])
                  if len(after) > 2 and after[-1][0] > after[0][0] else math.nan)
        return {"ready": ready, "last_rows": arrivals[-1][0] if arrivals else math.nan, "steady_rate": steady}
