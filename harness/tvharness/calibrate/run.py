"""``calibrate``: load, check, fit, score, write DIR (see docs/calibrate.md).

Exit codes: 0 the fit converged (DIR written); 1 the fit did not converge or failed
(DIR written with the best point evaluated, marked so); 2 a bad input (definition,
experiment, FMU, option, ``--out``; nothing run, nothing written); 130 interrupted by
Ctrl-C (DIR written with the best point so far when one was evaluated); 3 a bug.
"""
from __future__ import annotations

import datetime
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import baselines as bl
from ..errors import ExperimentError, InputError
from ..experiment import input_files, load_experiment
from ..fmu import check_fmu
from ..outdir import check_out, write_folder
from ..sweep.spec import SweepError
from . import data as cdata
from .evaluate import Evaluator, RunInputs
from .fit import Problem, fit_current_model, run_fit, statistics
from .report import write_outputs
from .spec import RUN_PARAMETERS, SpecError, complete_defaults, load_spec, resolve_bounds
from .steady import dead_zone_check

EXIT_OK, EXIT_FIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


@dataclass
class Outcome:
    code: int
    out: Path | None
    fit: object = None
    scores: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


def _load_runs(spec, fmu):
    exps = {"train": [], "test": []}
    for kind, paths in (("train", spec.experiments), ("test", spec.test)):
        for p in paths:
            if not p.is_file():
                raise SpecError(f"{spec.path}: {'experiments' if kind == 'train' else 'test'}: {p}: no such file")
            exps[kind].append(load_experiment(p, fmu=fmu))
    names = {}
    for e in exps["train"] + exps["test"]:
        if e.name in names:
            raise ExperimentError(e.meta_path, 1, 0, f"experiment name '{e.name}' is also that of {names[e.name]}")
        names[e.name] = e.meta_path
    return exps


def vehicle_parameters(spec, train_exps, declared) -> dict:
    """The vehicle's parameters common to the training runs (run parameters excluded);
    a SpecError when two training runs disagree on one that is neither free nor fixed."""
    common: dict = {}
    where: dict = {}
    for e in train_exps:
        for k, v in e.parameters.items():
            if k in RUN_PARAMETERS or k in spec.fixed:
                continue
            if k in common and common[k] != v:
                raise SpecError(f"{spec.path}: the training runs disagree on {k} ({where[k]}: {common[k]!r}, "
                                f"{e.name}: {v!r}): one calibration is one vehicle on one terrain; set it in "
                                "[fixed] or make it free")
            common[k], where[k] = v, e.name
    # a parameter given by some runs and not others: the others use the FMU's start value
    for e in train_exps:
        for k in list(common):
            if k not in e.parameters and common[k] != declared[k].start:
                raise SpecError(f"{spec.path}: {where[k]} sets {k} = {common[k]!r} but {e.name} leaves it at the "
                                f"FMU's {declared[k].start!r}: set it in [fixed] or in both experiments")
    return common


@dataclass
class Setup:
    """A calibration checked and ready to fit: the definition, the FMU's parameters, the
    experiments and their runs on the comparison grid, what every simulation reads."""

    spec: Any
    fmu: Path
    declared: dict
    exps: dict
    inputs: list
    train: list
    test: list
    margin: float
    vehicle: dict
    starts: dict
    outputs: tuple


def setup(spec_path, fmu, out) -> Setup:
    """Read and check everything (definition, FMU, experiments, ``out``) before anything runs."""
    declared = check_fmu(fmu).parameters  # a readable FMU, or InputError naming --fmu
    spec = load_spec(spec_path, fmu)
    exps = _load_runs(spec, fmu)
    inputs = [spec.path] + input_files([], exps["train"] + exps["test"], fmu)
    check_out(out, "calibrate", inputs)
    margin = spec.offset_max if spec.offset_mode == "fit" else 0.0
    train = [cdata.prepare(e, spec.sample_hz, margin) for e in exps["train"]]
    test = [cdata.prepare(e, spec.sample_hz, 0.0) for e in exps["test"]]
    have = set.intersection(*[cdata.available(r) for r in train])
    complete_defaults(spec, have)
    for sig in spec.objective:
        lacking = [r.name for r in train if sig not in cdata.available(r)]
        if lacking:
            raise SpecError(f"{spec.path}: [objective] {sig}: the training run(s) {', '.join(lacking)} have no "
                            f"measured {sig}")
    vehicle = vehicle_parameters(spec, exps["train"], declared)  # incl. the free ones' start values
    starts = {n: vehicle.get(n, declared[n].start) for n in spec.names()}
    vehicle = {k: v for k, v in vehicle.items() if k not in spec.names()}
    resolve_bounds(spec, starts, declared)
    for f in spec.free:
        try:
            declared[f.name].coerce(f.lo), declared[f.name].coerce(f.hi)
        except ValueError as e:
            raise SpecError(f"{spec.path}: [parameters] {e}") from None
    outputs = tuple(dict.fromkeys(cdata.REPORT_OUTPUTS + tuple(o for s in spec.objective for o in cdata.OUTPUTS[s])))
    return Setup(spec, Path(fmu), declared, exps, inputs, train, test, margin, vehicle, starts, outputs)


def calibrate(spec_path, fmu, out, workers=None, scheduler=None, connect_timeout=10.0, progress=True,
              log=None) -> Outcome:
    """The whole calibration (see the module doc): the :class:`Outcome` (exit code, the
    folder written, the fit, the scores, the summary). ``log``: a callable for the one-line
    description of the fit (default: none); ``progress``: a progress bar on stderr."""
    t_start = time.perf_counter()
    S = setup(spec_path, fmu, out)
    spec, train = S.spec, S.train
    runs = train + S.test
    job_runs = [RunInputs(r.t_in, r.omega_L, r.omega_R, r.interpolation, r.t) for r in runs]
    bar = _progress_bar(S) if progress else None
    problem_ref = {}

    def on_done(n):
        if bar is not None:
            bar.update(n)
            p = problem_ref.get("p")
            if p is not None and math.isfinite(p.best.cost):
                bar.set_postfix_str(f"best cost {p.best.cost:.4g}", refresh=False)

    try:
        try:
            ev = Evaluator(fmu, job_runs, S.outputs, workers=workers, scheduler=scheduler,
                           connect_timeout=connect_timeout, on_done=on_done)
        except SweepError as e:
            raise InputError(str(e)) from None
    except BaseException:
        if bar is not None:
            bar.close()
        raise
    try:
        problem = Problem(spec, train, _TrainView(ev, len(train)), S.outputs)
        problem_ref["p"] = problem
        if log is not None:
            log(f"calibrate: {len(spec.free)} free parameter(s) ({', '.join(spec.names())})"
                f"{' and ' + str(len(train)) + ' time offsets' if S.margin else ''} on {len(train)} training run(s) "
                f"({sum(r.duration for r in train):.0f} s), {len(S.test)} held out; objective "
                f"{', '.join(f'{k} {v:g}' for k, v in spec.objective.items())}, loss {spec.loss}; {ev.where}")
        fit = run_fit(problem)
        if bar is not None:
            bar.close()
            bar = None
        if fit.status == "failed" and problem.best.z is None:
            raise InputError(f"calibrate: {fit.message}")
        ctx = results_at_best(S, ev, problem, fit)
        ctx["wall_s"] = time.perf_counter() - t_start
        summ = write_outputs(out, S.inputs, ctx, write_folder)
    finally:
        if bar is not None:
            bar.close()
        ev.close_all()
    interrupted = fit.status == "interrupted"
    code = EXIT_INTERRUPTED if interrupted else (EXIT_OK if fit.status == "converged" else EXIT_FIT_FAILED)
    return Outcome(code, Path(out), fit, ctx["scores"], summ)


def _progress_bar(S: Setup):
    from tqdm import tqdm

    spec = S.spec
    n_est = (1 + spec.max_nfev * (1 + len(spec.free) + (len(S.train) if S.margin else 0))) * len(S.train)
    return tqdm(total=n_est * spec.starts, unit="sim", desc="calibrate", dynamic_ncols=True, file=sys.stderr)


def results_at_best(S: Setup, ev, problem, fit) -> dict:
    """Every run before and after at the best point, the statistics, the baselines, the
    scores and the dead-zone check: the report's context (see :mod:`.report`)."""
    spec, train, runs = S.spec, S.train, S.train + S.test
    interrupted = fit.status == "interrupted"
    if interrupted:
        ev.close(graceful=False)
        run_batch = ev.run_here
    else:
        run_batch = ev.run
    zb = problem.best.z
    th, offs = fit.theta, fit.offsets
    before = [(k, {**r.params, **spec.fixed}, 0.0) for k, r in enumerate(runs)]
    after = [(k, {**r.params, **spec.fixed, **th}, offs.get(r.name, 0.0)) for k, r in enumerate(runs)]
    sims = run_batch(before + after)
    sims_before, sims_after = sims[:len(runs)], sims[len(runs):]
    problem.ev = _TrainView(_Batch(run_batch), len(train))
    res_best, cm, _ = problem.residuals_of(sims_after[:len(train)])
    if fit.current_model is None:
        # currents not in the objective: the current model is fitted afterwards on the training
        # runs (with the calibrated forces), so that the held-out currents are still scored
        fit.current_model = cm if cm is not None else fit_current_model(train, sims_after[:len(train)])
    J = problem.jac(zb)
    fit.stats = statistics(problem, zb, problem.fun(zb), J)
    fitted_bl = bl.fit_baselines(train)
    declared, vehicle = S.declared, S.vehicle
    # the vehicle's track width (the training runs' b, also when b is free: B is the ideal model's)
    B = 2 * float(spec.fixed.get("b", S.starts.get("b", vehicle.get("b", declared["b"].start))))
    cm_before = fit_current_model(train, sims_before[:len(train)])
    scores, preds = {}, {}
    for k, r in enumerate(runs):
        pr = bl.baseline_predictions(r, B, fitted_bl)
        if not isinstance(sims_before[k], str):
            pr["FMU default"] = bl.fmu_prediction(sims_before[k], cm_before)
        if not isinstance(sims_after[k], str):
            pr["FMU calibrated"] = bl.fmu_prediction(sims_after[k], fit.current_model)
        preds[r.name] = pr
        scores[r.name] = {m: bl.score(r, p) for m, p in pr.items()}
    cal_params = {**vehicle, **spec.fixed, **th}
    steady = dead_zone_check(ev.runner, cal_params, train[0].sprocket_r)
    steady_default = dead_zone_check(ev.runner, {**vehicle, **spec.fixed}, train[0].sprocket_r)
    param_file = {k: v for k, v in cal_params.items()
                  if k in declared and k not in RUN_PARAMETERS and v != declared[k].start}
    return dict(spec=spec, fmu=S.fmu, train=train, test=S.test, exps=S.exps, fit=fit, scores=scores,
                preds=preds, sims_before=sims_before, sims_after=sims_after, baselines=fitted_bl, B=B,
                steady=steady, steady_default=steady_default, param_file=param_file, vehicle=vehicle,
                declared=declared, cm_before=cm_before, where=ev.where, res_best=res_best,
                date=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                interrupted=interrupted)


class _TrainView:
    """The evaluator as the problem sees it: tasks index the training runs, which come first."""

    def __init__(self, ev, n_train):
        self._ev = ev
        self.n_train = n_train

    def run(self, tasks):
        return self._ev.run(tasks)

    @property
    def n_sims(self):
        return getattr(self._ev, "n_sims", 0)

    @property
    def n_failed(self):
        return getattr(self._ev, "n_failed", 0)


class _Batch:
    def __init__(self, fn):
        self.run = fn
        self.n_sims = self.n_failed = 0


def np_float(x):
    return float(np.asarray(x))
