"""Leave-one-run-out cross-validation of a calibration definition (``tvharness crossval``).

For each run of each terrain (its training and its held-out runs alike), one *fold*: the
definition's calibration (its free parameters, priors, objective, fit settings, identification)
on every other run (of every terrain: a multi-terrain definition's shared parameters are fitted
on the other terrains' runs too), then the left-out run scored against what a user would fit on
the same training runs instead: the kinematic model with the effective track width B_eff
(yaw rate) and the three-term current regression per side (``I = a + b |v_side| + c |dv|``,
:func:`tvharness.baselines.fit_current_regression`). The folds are independent calibrations:
they run in parallel, one per worker process of the sweep package's pool (each worker runs its
folds' simulations on its own FMU instance), or on a Dask cluster, or in this process.

:func:`load_base` reads and checks everything once; :func:`make_folds` lists the folds;
:func:`run_fold` is one fold (in a worker); :func:`crossval` the whole study;
:func:`summarise` the per-terrain and overall medians.
"""
from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

from .. import baselines as bl
from ..errors import ExperimentError
from ..experiment import input_files, load_experiment
from ..fmu import BadFmuError, FmuRunner, check_fmu, describe
from ..outdir import check_out, write_folder
from ..sweep.execute import DaskPool, LocalPool, connect, file_sha
from ..scratch import Scratch
from . import data as cdata
from .cvreport import medians, summarise, write_crossval  # noqa: F401 (medians: re-exported)
from .evaluate import InProcess
from .problem import fit_current_model
from .results import group_view
from .run import job_runs, make_setup, solve
from .spec import SpecError, load_spec


@dataclass
class Base:
    """What every fold is built from: the definition, the FMU's declarations, every run (its
    experiment, its CalRun as a training run and as a held-out run), per terrain."""

    spec: Any
    fmu: str
    declared: dict
    fmu_outputs: tuple
    runs: list            # per terrain: [(experiment, CalRun for training, CalRun held out)]
    margin: float
    inputs: list


@dataclass
class Fold:
    index: int
    group: int            # the terrain of the left-out run
    terrain: str          # its name (the group's, or the definition's file stem)
    left_out: str         # the left-out run's name
    training: dict = field(default_factory=dict)   # terrain -> the training runs' names


def load_base(spec_path, fmu, out) -> Base:
    """Read and check the definition, the FMU and every run (before anything runs; ``out``
    checked as crossval's output folder)."""
    desc = check_fmu(fmu)
    spec = load_spec(spec_path, fmu)
    fit_t = spec.offset_mode == "fit"
    runs, every, names, margin = [], [], {}, 0.0
    for g in spec.groups:
        grp = []
        for p in g.experiments + g.test:
            if not p.is_file():
                raise SpecError(f"{spec.path}: {p}: no such file")
            e = load_experiment(p, fmu=fmu)
            if e.name in names:
                raise ExperimentError(e.meta_path, 1, 0, f"experiment name '{e.name}' is also that of {names[e.name]}")
            names[e.name] = e.meta_path
            mg = cdata.margin_of(e, spec.offset_max, spec.rate_max, fit_t)
            margin = max(margin, mg)
            tr = cdata.prepare(e, spec.sample_hz, mg)
            grp.append((e, tr, cdata.prepare(e, spec.sample_hz, 0.0) if mg else tr))
            every.append(e)
        if len(grp) < 2:
            raise SpecError(f"{spec.path}: {'terrain ' + g.name + ': ' if g.name else ''}leave-one-out needs at least "
                            f"two runs (experiments and test together), it has {len(grp)}")
        runs.append(grp)
    inputs = [spec.path] + input_files([], every, fmu)
    if out is not None:
        check_out(out, "crossval", inputs)
    return Base(spec, str(fmu), desc.parameters, tuple(desc.outputs), runs, margin, inputs)


def terrain_label(spec, group, exps) -> str:
    """A terrain's name in the tables: the group's, the definition's terrain, the runs' common
    provenance terrain, else the definition's file name."""
    if group.name or spec.terrain:
        return group.name or spec.terrain
    ts = {str(e.provenance.get("terrain", "")).lower() for e in exps}
    return ts.pop() if len(ts) == 1 and "" not in ts else spec.path.stem


def make_folds(base: Base) -> list:
    """One fold per run of every terrain: that run left out, every other run trains."""
    out = []
    gname = [terrain_label(base.spec, g, [x[0] for x in grp]) for g, grp in zip(base.spec.groups, base.runs)]
    for gi, grp in enumerate(base.runs):
        for e, _, _ in grp:
            training = {gname[j]: [x[0].name for x in base.runs[j] if x[0].name != e.name]
                        for j in range(len(base.runs))}
            out.append(Fold(len(out), gi, gname[gi], e.name, training))
    return out


def fold_setup(base: Base, fold: Fold):
    """The fold's calibration: the definition with the left-out run as its terrain's one
    held-out run and every other run for training."""
    spec = copy.deepcopy(base.spec)
    loaded, prepared = [], []
    for gi, grp in enumerate(base.runs):
        keep = [x for x in grp if x[0].name != fold.left_out]
        out = [x for x in grp if x[0].name == fold.left_out]
        loaded.append(([x[0] for x in keep], [x[0] for x in out]))
        prepared.append(([x[1] for x in keep], [x[2] for x in out]))
    for g, (tr, te) in zip(spec.groups, loaded):
        g.experiments, g.test = [e.meta_path for e in tr], [e.meta_path for e in te]
    return make_setup(spec, base.fmu, base.declared, base.fmu_outputs, loaded, prepared, base.inputs, base.margin)


def _series(run, preds) -> dict:
    return {"t": (run.t - run.t[0]).tolist(), "yaw_rate": run.meas["yaw_rate"].tolist(),
            **{m: preds[m]["yaw_rate"].tolist() for m in ("B_eff", "FMU calibrated") if m in preds}}


def score_fold(S, refined, ev, fold: Fold) -> dict:
    """The left-out run scored: the calibrated FMU, B_eff and the current regression (both fitted
    on the fold's training runs), the FMU with the experiments' parameters, the ideal kinematic model."""
    spec = S.spec
    g = S.groups[fold.group]
    r = g.test[0]
    k = len(S.train)  # the job's runs: the training runs, then the one held-out run
    gfit, accounts, theta = group_view(S, refined, g)
    base = {**r.params, **spec.fixed, **g.group.fixed}
    sb, sa = ev.run([(k, base, 0.0), (k, {**base, **g.vehicle, **spec.fixed, **g.group.fixed, **theta}, 0.0)])
    cm = gfit.current_model
    if "current_L" not in S.outputs and cm is None and "current_L" in r.meas:
        # the linear current model, fitted on the fold's training runs with the calibrated forces
        i0 = sum(len(x.train) for x in S.groups[:fold.group])
        tasks = [(i0 + i, {**t.params, **g.vehicle, **spec.fixed, **g.group.fixed, **theta}, 0.0)
                 for i, t in enumerate(g.train)]
        cm = fit_current_model(g.train, ev.run(tasks))
    fitted = bl.fit_baselines(g.train)
    B = 2 * float({**g.vehicle, **r.params}.get("b", S.declared["b"].start))
    preds = bl.baseline_predictions(r, B, fitted)
    for name, sim, c in (("FMU default", sb, None), ("FMU calibrated", sa, cm)):
        if not isinstance(sim, str):
            preds[name] = bl.fmu_prediction(sim, c if "current_L" not in sim else None, r)
    return {"scores": {m: bl.score(r, p) for m, p in preds.items()}, "B_eff": fitted["B_eff"],
            "current_regression": fitted.get("current_regression"), "series": _series(r, preds),
            "parameters": {n: {"value": a["value"], "identified": bool(a.get("identified")),
                               "ci95": a.get("ci95"), "data_ci95": a.get("data_ci95")} for n, a in accounts.items()},
            "errors": [s for s in (sb, sa) if isinstance(s, str)]}


def run_fold(base: Base, fold: Fold, runner) -> dict:
    """One fold on ``runner`` (a worker's FMU instance): the calibration and the left-out run's scores."""
    t0 = time.perf_counter()
    rec = {"fold": fold.index, "terrain": fold.terrain, "run": fold.left_out, "training": fold.training}
    try:
        S = fold_setup(base, fold)
        ev = InProcess(runner, job_runs(S), S.outputs)
        refined = solve(S, ev)
        rec.update(status=refined.status(), fit_status=refined.fit.status, **score_fold(S, refined, ev, fold),
                   simulations=ev.n_sims)
    except Exception as e:  # noqa: BLE001 - one fold's failure is its row, the others go on
        rec.update(status="failed", fit_status="failed", error=f"{type(e).__name__}: {e}", scores={})
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@dataclass
class CrossvalJob:
    """The folds as a job of the sweep package's pools (``make_runner``, ``run_chunk``)."""

    base: Any
    folds: list
    fmu_sha: str
    fmu_path: str | None = None
    unzip_dir: str | None = None
    fmu_bytes: bytes | None = field(default=None, repr=False)
    description: Any = field(default=None, repr=False)
    token: str = field(default_factory=lambda: __import__("uuid").uuid4().hex)

    @property
    def key(self) -> str:
        return f"crossval:{self.fmu_sha}:{self.token}"

    def make_runner(self, fmu_path, unzip_dir, extracted: bool, description=None) -> FmuRunner:
        return FmuRunner(fmu_path, instance_name="crossval", unzip_dir=unzip_dir, extracted=extracted,
                         description=description)

    def run_chunk(self, runner, indices):
        recs = [run_fold(self.base, self.folds[i], runner) for i in indices]
        return {"ids": list(indices), "results": recs}, len(recs)


class FoldPool:
    """The folds' executor: local worker processes, a Dask cluster, or this process."""

    def __init__(self, base: Base, folds: list, workers: int | None, scheduler: str | None, timeout: float):
        from fmpy import extract

        self.scratch = Scratch("crossval")
        self.pool = self.client = self.dask = self.runner = None
        try:
            try:
                desc = describe(base.fmu).require_cosim()
            except BadFmuError as e:
                raise SpecError(str(e)) from None
            unzip = self.scratch.path / "fmu"
            extract(base.fmu, unzipdir=str(unzip))
            job = CrossvalJob(base, folds, file_sha(base.fmu), fmu_path=os.path.abspath(base.fmu),
                              unzip_dir=str(unzip), description=desc)
            workers = min(os.cpu_count() or 1, len(folds)) if workers is None else workers
            if scheduler:
                self.client = connect(scheduler, timeout)
                with open(base.fmu, "rb") as f:
                    djob = CrossvalJob(base, folds, job.fmu_sha, fmu_bytes=f.read(), token=job.token)
                self.dask = DaskPool(self.client, djob)
                self.where = f"Dask scheduler {scheduler} ({self.dask.n_threads} threads)"
            elif workers > 0:
                self.pool = LocalPool(workers, job)
                self.where = f"{workers} local worker process(es), one fold each at a time"
            else:
                self.runner = job.make_runner(base.fmu, unzip, True, desc)
                self.job = job
                self.where = "this process"
        except BaseException:
            self.close(False)
            raise

    def run(self, indices, take) -> None:
        chunks = iter([[i] for i in indices])
        if self.dask is not None:
            self.dask.run(chunks, take)
        elif self.pool is not None:
            def dead(chunk, why):
                take({"ids": list(chunk), "results": [{"fold": i, "status": "failed", "fit_status": "failed",
                                                       "error": f"WorkerDied: {why}", "scores": {}} for i in chunk]},
                     len(chunk))
            self.pool.run(chunks, take, dead, prefetch=1)
        else:
            for ch in chunks:
                take(*self.job.run_chunk(self.runner, ch))

    def close(self, graceful: bool = True) -> None:
        if self.pool is not None:
            self.pool.close(graceful)
            self.pool = None
        if self.client is not None:
            try:
                self.client.close()
            except Exception:  # noqa: BLE001
                pass
            self.client = self.dask = None
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        self.scratch.close()


@dataclass
class CrossvalOutcome:
    code: int
    out: Any
    records: list
    summary: dict
    interrupted: bool = False


def crossval(spec_path, fmu, out, workers=None, scheduler=None, connect_timeout=10.0, progress=True,
             log=None) -> CrossvalOutcome:
    """The whole study (see the module doc), DIR written by :func:`.cvreport.write_crossval`.
    Exit code 0 (every fold ran), 1 (a fold failed), 130 (interrupted: the folds done are
    written, marked so)."""
    t0 = time.perf_counter()
    base = load_base(spec_path, fmu, out)
    folds = make_folds(base)
    pool = FoldPool(base, folds, workers, scheduler, connect_timeout)
    if log is not None:
        log(f"crossval: {len(folds)} folds (leave one run out) over {len(base.runs)} terrain(s) on {pool.where}")
    bar = None
    if progress:
        import sys

        from tqdm import tqdm
        bar = tqdm(total=len(folds), unit="fold", desc="crossval", dynamic_ncols=True, file=sys.stderr)
    recs: dict = {}
    interrupted = False

    def take(cols, n):
        for i, rec in zip(cols["ids"], cols["results"]):
            f = folds[i]
            rec = {"fold": i, "terrain": f.terrain, "run": f.left_out, "training": f.training, **rec}
            recs[i] = rec
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{f.terrain}/{f.left_out}: {rec.get('status')}", refresh=False)

    try:
        pool.run(range(len(folds)), take)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        pool.close(graceful=not interrupted)
    records = [recs[i] for i in sorted(recs)]
    summ = summarise(records, folds)
    summ.update(wall_s=time.perf_counter() - t0, where=pool.where, interrupted=interrupted,
                folds_planned=len(folds), folds_done=len(records), spec=str(base.spec.path), fmu=str(fmu))
    if records:
        write_crossval(out, base.inputs, base, folds, records, summ, write_folder)
    failed = any(r.get("status") == "failed" for r in records)
    code = 130 if interrupted else (1 if failed else 0)
    return CrossvalOutcome(code, out, records, summ, interrupted)
