"""``validate``: run every experiment, write the report, gate on the thresholds.

Exit codes (tvharness.errors): 0 every gated experiment within its thresholds, 1 an
experiment with ``gate: true`` is over a threshold (the report is still written), 2 a
bad input -- file, value, option, environment, an FMU that refuses the run, an
``--out`` that is not this command's own report (nothing written), 3 an internal error.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .errors import EXIT_BAD_INPUT, EXIT_GATE, EXIT_OK, ExperimentError, InputError
from .experiment import UNKNOWN_KEYS, check_parameters, discover, load_experiment, parameter_table


def input_files(paths, experiments, fmu=None, extra=()) -> list:
    """Everything a run reads: the given paths, every metadata and data file, the FMU."""
    out = list(paths) + list(extra) + ([fmu] if fmu else [])
    for e in experiments:
        out.append(e.meta_path)
        out += [s.file for s in (e.inputs, e.pose, e.imu, e.currents, e.truth) if s is not None]
    return out


def _stderr_warning(msg: str):
    print(msg if ": warning: " in msg or msg.startswith("warning:") else f"warning: {msg}", file=sys.stderr)


def fmu_parameters(fmu) -> dict:
    """The FMU's parameter table, or an InputError naming ``--fmu`` when it is not an FMU."""
    p = Path(fmu)
    if not p.is_file():
        raise InputError(f"--fmu {fmu}: " + ("is a folder, not an .fmu file" if p.is_dir() else "no such file"))
    try:
        return parameter_table(p)
    except Exception as e:  # fmpy: BadZipFile, a missing or broken modelDescription.xml, ...
        raise InputError(f"--fmu {fmu}: not a readable FMU ({type(e).__name__}: {e})") from None


def validate(paths, fmu=None, out=None, model=None, progress=None, gate=True, command="validate",
             inputs=(), unknown_keys="error", warn=None, params=None, baselines=False):
    """Load the experiments under ``paths`` (folders or metadata files), compare each
    with the model (an FMU path or a Model callable), and write the report to ``out``.

    Returns ``(summary, comparisons)``.  Raises, before any simulation or writing:
    ExperimentError on a bad file or a vehicle parameter the FMU does not declare or
    whose value is out of its type or range; InputError on a bad FMU; OutputError on an
    ``out`` that is not a previous report of ``command`` or that holds an input (the
    paths, the data files, the FMU, or any of ``inputs``).  A run the FMU refuses is a
    compare.ModelError.  Warnings (skipped files, suspicious time columns, a "rest"
    while the tracks are commanded to move, ...) go to ``warn`` (default: stderr) and
    into the report.

    ``params``: a parameter file (``tvharness-params/1``, from ``calibrate``) whose
    ``[parameters]`` are given to every experiment over its own vehicle parameters (its
    run parameters V0, X0, Y0, psi0 stay its own). ``baselines``: score the kinematic
    models (:mod:`tvharness.baselines`) next to the model on every run with a gyro; with
    ``params`` they are the ones fitted on the calibration's training runs (and the FMU's
    currents go through its current model), without it they are fitted on the validated
    runs themselves (in-sample, said so).
    """
    from .compare import compare, fmu_model
    from .report import check_out, write_report, summary

    warn = warn or _stderr_warning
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
    table = fmu_parameters(fmu) if fmu is not None else None
    pf = None
    if params is not None:
        from .calibrate.params import apply, load_params

        if fmu is None:
            raise InputError("--params needs --fmu (the parameters are the FMU's)")
        pf = load_params(params, fmu)
        for e in exps:
            apply(e, pf)
    for e in exps:  # names, types and ranges against the FMU's declaration, before anything runs
        check_parameters(e, fmu, table)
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
    read = input_files(paths, exps, fmu, inputs) + ([params] if params is not None else [])
    if out is not None:
        check_out(out, command, read)
    runner = None
    if model is None:
        from .runner import FmuRunner
        runner = FmuRunner(fmu)
        model = fmu_model(runner)
    if progress is None:
        progress = len(exps) > 1 and sys.stderr.isatty()
    it = exps
    if progress:
        from tqdm import tqdm
        it = tqdm(exps, desc="validate", unit="exp")
    try:
        comps = [compare(e, model) for e in it]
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


def add_baselines(comps, runner, pf=None) -> None:
    """``validate --baselines``: every run with a gyro scored for the kinematic models and, with
    ``runner`` (the FMU), the FMU on the same grid (``--reference-model``: the kinematic
    models only)."""
    import math

    from . import baselines as bl
    from .calibrate import data as cdata
    from .calibrate.evaluate import RunInputs, simulate_task

    runs = []
    for c in comps:
        e = c.experiment
        if e.imu is None or "gz" not in e.imu.values:
            continue
        try:
            runs.append((c, cdata.prepare(e, 10.0)))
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
            sim = simulate_task(runner, RunInputs(r.t_in, r.omega_L, r.omega_R, r.interpolation, r.t),
                                dict(e.parameters), 0.0, ("yaw_rate", "psi", "ay", "F_TL", "F_TR"))
            if isinstance(sim, str):
                c.warnings.append(f"{e.meta_path}: warning: baselines: the FMU failed on the grid: {sim}")
            else:
                preds["FMU" + (" (--params)" if pf is not None else "")] = bl.fmu_prediction(sim, cm)
        c.extra["baselines"] = {"note": note, "B": B, **fitted,
                                "scores": {m: bl.score(r, p) for m, p in preds.items()}}


def add_parser(sub):
    p = sub.add_parser("validate", help="compare the model with recorded experiments; write the "
                                        "report; exit 1 if an experiment is over its threshold")
    p.add_argument("paths", nargs="+", help="experiment folders or metadata files")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--fmu", help="path of TrackedVehicle.fmu")
    g.add_argument("--reference-model", action="store_true",
                   help="use tvharness.refmodel (pure Python, a cross-check) instead of an FMU")
    p.add_argument("--out", required=True, help="report folder: a new one, or a previous report of this "
                                                "command (replaced atomically); never an input's folder")
    p.add_argument("--no-gate", action="store_true", help="report only: never exit 1")
    p.add_argument("--params", help="a parameter file (tvharness-params/1, from calibrate) given to every experiment")
    p.add_argument("--baselines", action="store_true",
                   help="score the kinematic models (B, B_eff, ICR) next to the FMU on every run with a gyro")
    p.add_argument("--unknown-keys", choices=UNKNOWN_KEYS, default="error",
                   help="an unknown key in an experiment's metadata: an error (default) or a warning")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from .report import table3_markdown, table_markdown
    model = None
    if args.reference_model:
        from . import refmodel
        model = refmodel.simulate
    try:
        summ, comps = validate(args.paths, fmu=args.fmu, out=args.out, model=model,
                               progress=False if args.no_progress else None, gate=not args.no_gate,
                               command=getattr(args, "command_name", "validate"),
                               inputs=getattr(args, "extra_inputs", ()),
                               unknown_keys=getattr(args, "unknown_keys", "error"),
                               params=getattr(args, "params", None), baselines=getattr(args, "baselines", False))
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        print("error: bad input; no report written", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(table3_markdown(comps))
    print(table_markdown(comps), end="")
    for c in comps:
        ta = c.extra.get("time_alignment")
        if ta:
            text = f"{ta['lag_s']:+.2f} s" if ta["identifiable"] else f"not identifiable ({ta.get('reason', '')})"
            print(f"time alignment {c.experiment.name}: the gyro follows the wheel log by {text}")
        b = c.extra.get("baselines")
        if b:
            print(f"baselines {c.experiment.name}: yaw-rate RMSE " + ", ".join(
                f"{m} {s['rmse_yaw_rate']:.4f}" for m, s in b["scores"].items()) + " rad/s")
    print(f"report: {Path(args.out) / 'report.html'}")
    return gate_exit_code(comps)


def gate_exit_code(comps) -> int:
    """Print every violation (to stderr) and what the gate decided, precisely: which
    gated experiments passed, which failed, which were over a report-only threshold
    (noted, not gated); 1 if an experiment with gate true is over a threshold."""
    for c in comps:
        for v in c.violations:
            tag = "FAIL" if c.experiment.gate else "note (report only, not gated)"
            if v["value"] is None:
                print(f"{tag}: {c.experiment.name}: {v['metric']} was not computed "
                      f"(threshold {v['threshold']:g})", file=sys.stderr)
            else:
                pct = f"{100 * v['excess'] / v['threshold']:.0f} %" if v["threshold"] else "threshold 0"
                print(f"{tag}: {c.experiment.name}: {v['metric']} = {v['value']:.5g} > {v['threshold']:g} "
                      f"(over by {v['excess']:.3g}, {pct})", file=sys.stderr)
    gated = [c for c in comps if c.experiment.gate and c.experiment.thresholds]
    failed = [c.experiment.name for c in gated if c.violations]
    passed = [c.experiment.name for c in gated if not c.violations]
    noted = [c.experiment.name for c in comps if not c.experiment.gate and c.violations]
    unchecked = [c.experiment.name for c in comps
                 if not (c.experiment.gate and c.experiment.thresholds) and not c.violations]
    parts = []
    if passed:
        parts.append(f"{len(passed)} gated experiment(s) within their thresholds ({', '.join(passed)})")
    if noted:
        parts.append(f"{len(noted)} report-only experiment(s) over a threshold, noted, not gated "
                     f"({', '.join(noted)})")
    if unchecked:
        parts.append(f"{len(unchecked)} experiment(s) not gated ({', '.join(unchecked)})")
    detail = "; ".join(parts)
    if failed:
        print(f"gate: FAILED: {len(failed)} gated experiment(s) over a threshold ({', '.join(failed)})"
              + (f"; {detail}" if detail else ""), file=sys.stderr)
        return EXIT_GATE
    print(f"gate: passed: {detail}" if passed else f"gate: nothing gated: {detail}")
    return EXIT_OK
