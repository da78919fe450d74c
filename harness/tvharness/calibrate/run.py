"""``calibrate``: load, check, fit, identify, score, write DIR (see docs/calibrate.md).

Exit codes: 0 the fit converged (DIR written; also when some parameters were not identified,
the status then says "identified k of n", unless ``strict``); 1 the fit did not converge or
failed, or ``strict`` and a parameter was not identified (DIR written with the best point
evaluated, marked so); 2 a bad input (definition, experiment, FMU, option, ``--out``; nothing
run, nothing written); 130 interrupted by Ctrl-C (DIR written with the best point so far when
one was evaluated); 3 a bug.

:func:`setup` reads and checks everything; :func:`make_setup` builds the calibration from
loaded experiments (also a cross-validation fold's, :mod:`.crossval`); :func:`solve` fits and
identifies on any evaluator; :func:`calibrate` is the command's whole run.
"""
from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from ..errors import ExperimentError, InputError
from ..experiment import input_files, load_experiment
from ..fmu import check_fmu
from ..outdir import check_out, write_folder
from ..sweep.spec import SweepError
from . import data as cdata
from .evaluate import Evaluator, RunInputs
from .fit import run_fit
from .identify import Refined, refine
from .priors import load_table, resolve
from .problem import Problem, Var
from .report import prepare_plotting, write_outputs
from .results import group_results
from .spec import CURRENT_OUTPUTS, RUN_PARAMETERS, SpecError, complete_defaults, load_spec, resolve_bounds

EXIT_OK, EXIT_FIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


@dataclass
class Outcome:
    code: int
    out: Any
    fit: object = None
    scores: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)
    refined: Refined | None = None


def _load_runs(spec, fmu) -> list:
    """Per terrain: (training experiments, held-out experiments)."""
    out, names = [], {}
    for g in spec.groups:
        pair = ([], [])
        for kind, paths in ((0, g.experiments), (1, g.test)):
            for p in paths:
                if not p.is_file():
                    raise SpecError(f"{spec.path}: {'experiments' if kind == 0 else 'test'}: {p}: no such file")
                e = load_experiment(p, fmu=fmu)
                if e.name in names:
                    raise ExperimentError(e.meta_path, 1, 0, f"experiment name '{e.name}' is also that of "
                                                             f"{names[e.name]}")
                names[e.name] = e.meta_path
                pair[kind].append(e)
        out.append(pair)
    return out


def vehicle_parameters(spec, train_exps, declared, fixed=None, where_g: str = "") -> dict:
    """The vehicle's parameters common to the training runs (run parameters excluded);
    a SpecError when two training runs disagree on one that is neither free nor fixed."""
    fixed = {**spec.fixed, **(fixed or {})}
    common: dict = {}
    where: dict = {}
    for e in train_exps:
        for k, v in e.parameters.items():
            if k in RUN_PARAMETERS or k in fixed:
                continue
            if k in common and common[k] != v:
                raise SpecError(f"{spec.path}: {where_g}the training runs disagree on {k} ({where[k]}: {common[k]!r}, "
                                f"{e.name}: {v!r}): one calibration is one vehicle on one terrain; set it in "
                                "[fixed] or make it free")
            common[k], where[k] = v, e.name
    # a parameter given by some runs and not others: the others use the FMU's start value
    for e in train_exps:
        for k in list(common):
            if k not in e.parameters and common[k] != declared[k].start:
                raise SpecError(f"{spec.path}: {where_g}{where[k]} sets {k} = {common[k]!r} but {e.name} leaves it "
                                f"at the FMU's {declared[k].start!r}: set it in [fixed] or in both experiments")
    return common


@dataclass
class GroupSetup:
    """One terrain, checked: its runs, vehicle parameters, resolved free parameters, priors."""

    group: Any                 # spec.Group
    index: int
    terrain: str | None
    vehicle_name: str
    exps_train: list
    exps_test: list
    train: list                # CalRun
    test: list
    vehicle: dict              # the training runs' common parameters (not free)
    starts: dict
    free: list                 # spec.Free, bounds resolved for this terrain
    priors: dict               # {name: Prior or None}

    @property
    def name(self) -> str:
        return self.group.name


@dataclass
class Setup:
    """A calibration checked and ready to fit (see the module doc)."""

    spec: Any
    fmu: Any
    declared: dict
    fmu_outputs: tuple
    groups: list
    inputs: list
    margin: float
    outputs: tuple
    variables: list

    @property
    def train(self) -> list:
        return [r for g in self.groups for r in g.train]

    @property
    def train_groups(self) -> list:
        return [g.index for g in self.groups for _ in g.train]

    @property
    def test(self) -> list:
        return [r for g in self.groups for r in g.test]

    @property
    def test_groups(self) -> list:
        return [g.index for g in self.groups for _ in g.test]

    @property
    def exps(self) -> dict:
        return {"train": [e for g in self.groups for e in g.exps_train],
                "test": [e for g in self.groups for e in g.exps_test]}


def setup(spec_path, fmu, out) -> Setup:
    """Read and check everything (definition, FMU, experiments, ``out``) before anything runs."""
    desc = check_fmu(fmu)  # a readable FMU, or InputError naming --fmu
    spec = load_spec(spec_path, fmu)
    loaded = _load_runs(spec, fmu)
    every = [e for tr, te in loaded for e in tr + te]
    inputs = [spec.path] + input_files([], every, fmu)
    if out is not None:
        check_out(out, "calibrate", inputs)
    fit_t = spec.offset_mode == "fit"
    margin = max([cdata.margin_of(e, spec.offset_max, spec.rate_max, fit_t) for tr, _ in loaded for e in tr] or [0.0])
    prepared = [([cdata.prepare(e, spec.sample_hz, cdata.margin_of(e, spec.offset_max, spec.rate_max, fit_t))
                  for e in tr], [cdata.prepare(e, spec.sample_hz, 0.0) for e in te]) for tr, te in loaded]
    return make_setup(spec, fmu, desc.parameters, tuple(desc.outputs), loaded, prepared, inputs, margin)


def terrain_of(spec, group, exps) -> str | None:
    """The priors' terrain of a group: its own ``terrain``, the definition's, the training runs'
    provenance terrain (when they agree), else the group's name."""
    if group.terrain or spec.terrain:
        return group.terrain or spec.terrain
    ts = {str(e.provenance.get("terrain")).lower() for e in exps if e.provenance.get("terrain")}
    if len(ts) > 1:
        raise SpecError(f"{spec.path}: the training runs{' of ' + group.name if group.name else ''} are on "
                        f"different terrains ({', '.join(sorted(ts))}): give each terrain its [terrains.<name>] "
                        "group, or say terrain = \"...\" for the priors")
    return ts.pop() if ts else (group.name or None)


def make_setup(spec, fmu, declared, fmu_outputs, loaded, prepared, inputs, margin) -> Setup:
    """The :class:`Setup` of loaded experiments (``loaded``: per group (train, test) experiments;
    ``prepared``: their CalRuns)."""
    train_all = [r for tr, _ in prepared for r in tr]
    have = set.intersection(*[cdata.available(r) for r in train_all])
    complete_defaults(spec, have, fmu_outputs, tuple(declared))
    for sig in spec.objective:
        lacking = [r.name for r in train_all if sig not in cdata.available(r)]
        if lacking:
            raise SpecError(f"{spec.path}: [objective] {sig}: the training run(s) {', '.join(lacking)} have no "
                            f"measured {sig}")
    table = load_table() if spec.priors_defaults else None
    groups = []
    for i, (g, (etr, ete), (ptr, pte)) in enumerate(zip(spec.groups, loaded, prepared)):
        where = f"[terrains.{g.name}] " if spec.multi else ""
        vehicle = vehicle_parameters(spec, etr, declared, g.fixed, where)  # incl. the free ones' start values
        starts = {n: vehicle.get(n, declared[n].start) for n in spec.names()}
        vehicle = {k: v for k, v in vehicle.items() if k not in spec.names()}
        terrain = terrain_of(spec, g, etr)
        vname = str((etr[0].vehicle or {}).get("name", "")) if etr else ""
        priors = resolve(spec.names(), table, vname, terrain, [spec.priors, g.priors])
        free = copy.deepcopy(spec.free)
        resolve_bounds(spec, starts, declared, priors, free)
        for f in free:
            try:
                declared[f.name].coerce(f.lo), declared[f.name].coerce(f.hi)
            except ValueError as e:
                raise SpecError(f"{spec.path}: {where}[parameters] {e}") from None
        groups.append(GroupSetup(g, i, terrain, vname, etr, ete, ptr, pte, vehicle, starts, free, priors))
    own = all(o in fmu_outputs for o in CURRENT_OUTPUTS)
    want = [o for s in spec.objective for o in cdata.OUTPUTS[s]] + (list(CURRENT_OUTPUTS) if own else [])
    outputs = tuple(dict.fromkeys(cdata.REPORT_OUTPUTS + tuple(want)))
    variables = build_variables(spec, groups, margin)
    return Setup(spec, fmu, declared, tuple(fmu_outputs), groups, inputs, margin, outputs, variables)


def build_variables(spec, groups, margin) -> list:
    """The fit's variables: per free parameter one (shared, or a single terrain) or one per
    terrain; then, when they are fitted, one time offset per training run and a clock rate for
    each whose inputs' time map has a rate (two knots or more)."""
    out = []
    for i, f in enumerate(spec.free):
        if spec.is_shared(f.name):
            f0 = groups[0].free[i]
            for g in groups[1:]:
                if g.free[i].start != f0.start or (g.free[i].lo, g.free[i].hi) != (f0.lo, f0.hi):
                    raise SpecError(f"{spec.path}: {f.name} is shared across the terrains but starts at "
                                    f"{f0.start:g} in [{f0.lo:g}, {f0.hi:g}] on {groups[0].name} and at "
                                    f"{g.free[i].start:g} in [{g.free[i].lo:g}, {g.free[i].hi:g}] on {g.name}: give "
                                    "its start, min and max in [parameters]")
            out.append(Var(f.name, f.name, None, f0.lo, f0.hi, f0.start, f0.log, groups[0].priors.get(f.name),
                           unit=f0.unit, notes=list(f0.notes)))
        else:
            for g in groups:
                fg = g.free[i]
                out.append(Var(f"{f.name}@{g.name}", f.name, g.index, fg.lo, fg.hi, fg.start, fg.log,
                               g.priors.get(f.name), unit=fg.unit, notes=list(fg.notes)))
    if spec.offset_mode == "fit":
        k = 0
        for g in groups:
            for r in g.train:
                out.append(Var(f"offset:{r.name}", "", None, -spec.offset_max, spec.offset_max, 0.0, False, run=k,
                               unit="s"))
                if len(r.time_map) >= 2:
                    out.append(Var(f"rate:{r.name}", "", None, -spec.rate_max, spec.rate_max, 0.0, False, run=k,
                                   unit="s/s", rate=True))
                k += 1
    return out


def job_runs(S: Setup) -> list:
    """What the workers simulate: the training runs (first: the problem's indices), then the held-out ones."""
    return [RunInputs(r.t_in, r.omega_L, r.omega_R, r.interpolation, r.t) for r in S.train + S.test]


def make_problem(S: Setup, ev) -> Problem:
    spec = S.spec
    lam = float(spec.prior_weight) if spec.prior_weight != "estimate" else 1.0
    return Problem(spec, S.train, S.train_groups, ev, S.outputs, S.variables,
                   vehicle=[g.vehicle for g in S.groups], group_fixed=[dict(g.group.fixed) for g in S.groups],
                   lam=lam)


def describe(S: Setup, ev) -> str:
    spec, train = S.spec, S.train
    np_ = sum(1 for v in S.variables if not v.is_offset)
    pri = sum(1 for v in S.variables if v.prior is not None)
    return (f"calibrate: {np_} free variable(s) ({', '.join(v.key for v in S.variables if not v.is_offset)})"
            f"{' and ' + str(sum(1 for v in S.variables if v.is_offset)) + ' time-map variables' if S.margin else ''}"
            f", {pri} with a prior, on "
            f"{len(train)} training run(s) ({sum(r.duration for r in train):.0f} s)"
            f"{' on ' + str(len(S.groups)) + ' terrains' if spec.multi else ''}, {len(S.test)} held out; objective "
            f"{', '.join(f'{k} {v:g}' for k, v in spec.objective.items())}, loss {spec.loss}; {ev.where}")


def solve(S: Setup, ev, log=None) -> Refined:
    """Fit, weigh the prior, find the intervals and the unidentified parameters (:mod:`.identify`)."""
    problem = make_problem(S, ev)
    if log is not None:
        log(describe(S, ev))
    t0, s0 = time.perf_counter(), ev.n_sims
    fit = run_fit(problem)
    first = {"phase": f"fit ({len(fit.starts)} start(s))", "wall_s": round(time.perf_counter() - t0, 3),
             "evaluations": problem.n_eval, "simulations": ev.n_sims - s0}
    if fit.status == "failed" and problem.best.z is None:
        raise InputError(f"calibrate: {fit.message}")
    if fit.status == "interrupted":
        return Refined(problem, fit, interrupted=True, phases=[first])
    out = refine(problem, fit, log)
    out.phases.insert(0, first)
    return out


def exit_code(refined: Refined, strict: bool) -> int:
    st = refined.fit.status
    if refined.interrupted or st == "interrupted":
        return EXIT_INTERRUPTED
    if st != "converged":
        return EXIT_FIT_FAILED
    if strict and len(refined.identified) < len(refined.params):
        return EXIT_FIT_FAILED
    return EXIT_OK


def calibrate(spec_path, fmu, out, workers=None, scheduler=None, connect_timeout=10.0, progress=True,
              log=None, strict=False) -> Outcome:
    """The whole calibration (see the module doc): the :class:`Outcome` (exit code, the
    folder written, the fit, the scores, the summary). ``log``: a callable for the one-line
    description of the fit (default: none); ``progress``: a progress bar on stderr."""
    t_start = time.perf_counter()
    S = setup(spec_path, fmu, out)
    prepare_plotting()
    bar = _progress_bar(S) if progress else None
    ref = {}

    def on_done(n):
        if bar is not None:
            bar.update(n)
            p = ref.get("p")
            if p is not None and math.isfinite(p.best.cost):
                bar.set_postfix_str(f"best cost {p.best.cost:.4g}", refresh=False)

    try:
        try:
            ev = Evaluator(fmu, job_runs(S), S.outputs, workers=workers, scheduler=scheduler,
                           connect_timeout=connect_timeout, on_done=on_done)
        except SweepError as e:
            raise InputError(str(e)) from None
    except BaseException:
        if bar is not None:
            bar.close()
        raise
    try:
        refined = solve(S, ev, log)
        if bar is not None:
            bar.close()
            bar = None
        ctxs, summ = _write(S, ev, refined, strict, out, t_start)
    finally:
        if bar is not None:
            bar.close()
        ev.close_all()
    return Outcome(exit_code(refined, strict), out, refined.fit, ctxs[0]["scores"] if len(ctxs) == 1 else {},
                   summ, refined)


def _write(S: Setup, ev, refined: Refined, strict: bool, out, t_start: float):
    """The results at the best point and DIR. A Ctrl-C while they are made marks the calibration
    interrupted and makes them again in this process (the best point is written); a second one
    gives up (nothing written)."""
    for attempt in (0, 1):
        try:
            ctxs, overall = group_results(S, ev, refined, strict)
            overall["wall_s"] = time.perf_counter() - t_start
            for c in ctxs:
                c["wall_s"] = overall["wall_s"]
            return ctxs, write_outputs(out, S.inputs, ctxs, overall, write_folder)
        except KeyboardInterrupt:
            if attempt:
                raise
            refined.interrupted = True
            refined.fit.status, refined.fit.message = "interrupted", "interrupted (Ctrl-C) while writing the results"
    raise AssertionError("unreachable")  # pragma: no cover


def _progress_bar(S: Setup):
    from tqdm import tqdm

    spec = S.spec
    n_var = len(S.variables)
    n_params = sum(1 for v in S.variables if not v.is_offset)
    per_eval = len(S.train)
    n_est = (1 + spec.max_nfev * (1 + n_var)) * per_eval * spec.starts + n_params * 2 * 2 * 3 * 2 * per_eval
    return tqdm(total=n_est, unit="sim", desc="calibrate", dynamic_ncols=True, file=sys.stderr)
