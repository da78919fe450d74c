"""``validate``: every experiment against the model, the report, the gate's verdict.

:func:`validate` loads and checks everything first (experiments, FMU, parameter file,
``--out``), then compares each experiment with the model (:mod:`tvharness.compare`) and
writes the report (:mod:`tvharness.report`). The command, its output and its exit codes
(0 pass, 1 a gated experiment over a threshold, 2 bad input) are
:mod:`tvharness.commands.validate`.
"""
from __future__ import annotations

import math
import sys
import time

from . import baselines as bl
from .calibrate import data as cdata
from .calibrate.evaluate import RunInputs, simulate_task
from .calibrate.params import apply, load_params
from .compare import compare, fmu_model
from .errors import ExperimentError, InputError
from .experiment import check_parameters, discover, input_files, load_experiment
from .fmu import FmuRunner, check_fmu
from .report import summary, write_report
from .outdir import check_out


#: the grid (Hz) on which validate --baselines scores every model (the calibration's default)
BASELINE_GRID_HZ = 10.0


def load_all(paths, fmu=None, unknown_keys="error", params=None, warn=None):
    """The experiments under ``paths``, each checked against the FMU (or the reference
    model), with the parameter file ``params`` applied: ``(experiments, ParamsFile or None,
    skipped-file warnings)``. Raises before anything runs (see :func:`validate`)."""
    paths = list(paths) if isinstance(paths, (list, tuple)) else [paths]
    skipped: list = []
    metas = discover(paths, skipped)
    skipped_text = [f"{p}: warning: skipped: {why}" for p, why in skipped]
    for s in skipped_text:
        warn(s)
    if not metas:
        raise ExperimentError(paths[0], 0, 0,
                              "no experiment metadata files (*.json/*.toml with a 'format' of "
                              "tvharness-experiment/1) found" + (f"; skipped {len(skipped)} (above)" if skipped else ""))
    exps = [load_experiment(m, unknown_keys=unknown_keys) for m in metas]  # every file checked first
    table = check_fmu(fmu).parameters if fmu is not None else None
    pf = None
    if params is not None:
        if fmu is None:
            raise InputError("--params needs --fmu (the parameters are the FMU's)")
        pf = load_params(params, fmu)
        for e in exps:
            apply(e, pf)
    for e in exps:  # names, types and ranges against the FMU's declaration, before anything runs
        check_parameters(e, fmu, table)
    check_names(exps)
    return exps, pf, skipped_text


def check_names(exps) -> None:
    """Every experiment has a name and report file names of its own (ExperimentError)."""
    names, stems = {}, {}
    for e in exps:
        if e.name in names:
            raise ExperimentError(e.meta_path, 1, 0, f"duplicate experiment name '{e.name}' "
                                                     f"(also in {names[e.name]})")
        if e.file_stem in stems:
            raise ExperimentError(e.meta_path, 1, 0, f"experiment name '{e.name}' gives the same report file "
                                                     f"names ('{e.file_stem}_*.png') as '{stems[e.file_stem][0]}' "
                                                     f"in {stems[e.file_stem][1]}: rename one")
        names[e.name] = e.meta_path
        stems[e.file_stem] = (e.name, e.meta_path)


def validate(paths, fmu=None, out=None, model=None, progress=None, gate=True, command="validate",
             inputs=(), unknown_keys="error", warn=None, params=None, baselines=False, log=None):
    """Load the experiments under ``paths`` (folders or metadata files), compare each
    with the model (an FMU path or a Model callable), and write the report to ``out``.

    Returns ``(summary, comparisons)``.  Raises, before any simulation or writing:
    ExperimentError on a bad file or a vehicle parameter the FMU does not declare or
    whose value is out of its type or range; InputError on a bad FMU; OutputError on an
    ``out`` that is not a previous report of ``command`` or that holds an input (the
    paths, the data files, the FMU, or any of ``inputs``).  A run the FMU refuses is a
    compare.ModelError.  Warnings (skipped files, suspicious time columns, a "rest"
    while the tracks are commanded to move, ...) are in the report and each is given to
    ``warn`` (a callable; default: none); what the model printed (an FMU's log through
    fmpy) to ``log``, a line at a time.

    ``params``: a parameter file (``tvharness-params/1``, from ``calibrate``) whose
    ``[parameters]`` are given to every experiment over its own vehicle parameters (its
    run parameters V0, X0, Y0, psi0 stay its own). ``baselines``: score the kinematic
    models (:mod:`tvharness.baselines`) next to the model on every run with a gyro; with
    ``params`` they are the ones fitted on the calibration's training runs (and the FMU's
    currents go through its current model), without it they are fitted on the validated
    runs themselves (in-sample, said so).
    """
    warn = warn or (lambda msg: None)
    exps, pf, skipped_text = load_all(paths, fmu, unknown_keys, params, warn)
    paths = list(paths) if isinstance(paths, (list, tuple)) else [paths]
    read = input_files(paths, exps, fmu, inputs) + ([params] if params is not None else [])
    if out is not None:
        check_out(out, command, read)
    runner = None
    current = {"name": None, "t0": 0.0}
    if model is None:
        runner = FmuRunner(fmu)
        model = fmu_model(runner, progress=lambda t, a, b: log and log(_crawl_line(current, t, a, b)))
    if progress is None:
        progress = len(exps) > 1 and sys.stderr.isatty()
    it = exps
    if progress:
        from tqdm import tqdm
        it = tqdm(exps, desc="validate", unit="exp")
    try:
        comps = []
        for e in it:
            current.update(name=e.name, t0=time.perf_counter())
            comps.append(compare(e, model, log=log))
        if baselines:
            add_baselines(comps, runner, pf)
    finally:
        if runner is not None:
            runner.close()
    for c in comps:
        for w in c.warnings:
            warn(w)
    if not gate:
        for c in comps:
            c.experiment.gate = False
    if out is not None:
        summ = write_report(out, comps, fmu, command, read, skipped=skipped_text)
    else:
        summ = summary(comps, fmu, skipped=skipped_text)
    return summ, comps


def _crawl_line(current: dict, t: float, a: float, b: float) -> str:
    """The progress line of a run that takes long (see FmuRunner.run's ``progress``)."""
    share = (t - a) / (b - a) if b > a else 1.0
    return (f"validate: {current['name']}: simulated {t - a:.4g} of {b - a:.4g} s ({100 * share:.0f} %) in "
            f"{time.perf_counter() - current['t0']:.0f} s")


def add_baselines(comps, runner, pf=None) -> None:
    """``validate --baselines``: every run with a gyro scored for the kinematic models and, with
    ``runner`` (the FMU), the FMU on the same grid (``--reference-model``: the kinematic
    models only)."""
    runs = []
    for c in comps:
        e = c.experiment
        if e.imu is None or "gz" not in e.imu.values:
            continue
        try:
            runs.append((c, cdata.prepare(e, BASELINE_GRID_HZ)))
        except ExperimentError as err:
            c.warnings.append(f"{e.meta_path}: warning: no baselines: {err.message}")
    if not runs:
        return
    if pf is not None and pf.baselines.get("B_eff") is not None:
        fitted = {"B_eff": float(pf.baselines["B_eff"]), "icr": dict(pf.baselines.get("icr", {}))}
        note = (f"B_eff = {fitted['B_eff']:.4g} m and the ICR model fitted on the calibration's training runs "
                f"({', '.join(t.get('name', '?') for t in pf.provenance.get('training', []))}; "
                f"{pf.path.name})")
        if not fitted["icr"]:
            fitted["icr"] = bl.fit_icr([r for _, r in runs], fitted["B_eff"])
    else:
        fitted = bl.fit_baselines([r for _, r in runs])
        note = (f"B_eff = {fitted['B_eff']:.4g} m and the ICR model fitted on these {len(runs)} run(s) themselves "
                "(in-sample: no calibration given; calibrate fits them on training runs and scores held-out ones)")
    cm = pf.current_model if pf is not None else None
    for c, r in runs:
        e = c.experiment
        B = 2 * float(e.start_values.get("b", math.nan))
        preds = bl.baseline_predictions(r, B, fitted)
        if runner is not None:
            # the FMU's own currents when it computes them (as the run's log reads them), else the current model
            own = tuple(o for o in ("current_L", "current_R") if o in runner.outputs)
            sim = simulate_task(runner, RunInputs(r.t_in, r.omega_L, r.omega_R, r.interpolation, r.t),
                                dict(e.parameters), 0.0, ("yaw_rate", "psi", "ay", "F_TL", "F_TR") + own)
            if isinstance(sim, str):
                c.warnings.append(f"{e.meta_path}: warning: baselines: the FMU failed on the grid: {sim}")
            else:
                preds["FMU" + (" (--params)" if pf is not None else "")] = bl.fmu_prediction(sim, cm, r)
        c.extra["baselines"] = {"note": note, "B": B, **fitted, "grid_hz": BASELINE_GRID_HZ, "grid_points": len(r.t),
                                "scores": {m: bl.score(r, p) for m, p in preds.items()}}


