"""``validate``: run every experiment, write the report, gate on the thresholds.

Exit codes: 0 all within thresholds, 1 an experiment with ``gate: true`` is over a
threshold (the report is still written), 2 a bad input file (nothing written).
"""
from __future__ import annotations

import sys
from pathlib import Path

from .errors import EXIT_BAD_INPUT, EXIT_GATE, EXIT_OK, ExperimentError, InputError
from .experiment import discover, load_experiment


def input_files(paths, experiments, fmu=None, extra=()) -> list:
    """Everything a run reads: the given paths, every metadata and data file, the FMU."""
    out = list(paths) + list(extra) + ([fmu] if fmu else [])
    for e in experiments:
        out.append(e.meta_path)
        out += [s.file for s in (e.inputs, e.pose, e.imu, e.truth) if s is not None]
    return out


def validate(paths, fmu=None, out=None, model=None, progress=None, gate=True, command="validate",
             inputs=()):
    """Load the experiments under ``paths`` (folders or metadata files), compare each
    with the model (an FMU path or a Model callable), and write the report to ``out``.

    Returns ``(summary, comparisons)``.  Raises ExperimentError on a bad file, and
    OutputError on an ``out`` that is not a previous report of ``command`` or that
    holds an input (the paths, the data files, the FMU, or any of ``inputs``), before
    any simulation or writing.
    """
    from .compare import compare, fmu_model
    from .report import check_out, write_report, summary

    paths = list(paths) if isinstance(paths, (list, tuple)) else [paths]
    metas = discover(paths)
    if not metas:
        raise ExperimentError(paths[0], 0, 0,
                              "no experiment metadata files (*.json/*.toml with a 'format' of "
                              "tvharness-experiment/1) found")
    exps = [load_experiment(m) for m in metas]  # every file checked before anything runs
    names = {}
    for e in exps:
        if e.name in names:
            raise ExperimentError(e.meta_path, 1, 0, f"duplicate experiment name '{e.name}' "
                                                     f"(also in {names[e.name]})")
        names[e.name] = e.meta_path
    read = input_files(paths, exps, fmu, inputs)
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
    finally:
        if runner is not None:
            runner.close()
    if not gate:
        for c in comps:
            c.experiment.gate = False
    summ = write_report(out, comps, fmu, command, read) if out is not None else summary(comps, fmu)
    return summ, comps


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
                               inputs=getattr(args, "extra_inputs", ()))
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        print("error: bad input; no report written", file=sys.stderr)
        return EXIT_BAD_INPUT
    except FileNotFoundError as e:
        print(f"error: {e}; no report written", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(table3_markdown(comps))
    print(table_markdown(comps), end="")
    print(f"report: {Path(args.out) / 'report.html'}")
    return gate_exit_code(comps)


def gate_exit_code(comps) -> int:
    """Print every violation (to stderr); 1 if an experiment with gate true is over a threshold."""
    bad = 0
    for c in comps:
        for v in c.violations:
            tag = "FAIL" if c.experiment.gate else "note (report only)"
            if v["value"] is None:
                print(f"{tag}: {c.experiment.name}: {v['metric']} was not computed "
                      f"(threshold {v['threshold']:g})", file=sys.stderr)
            else:
                print(f"{tag}: {c.experiment.name}: {v['metric']} = {v['value']:.5g} > {v['threshold']:g} "
                      f"(over by {v['excess']:.3g}, {100 * v['excess'] / v['threshold'] if v['threshold'] else float('inf'):.0f} %)",
                      file=sys.stderr)
        bad += c.gated_failure
    if bad:
        print(f"gate: {bad} experiment(s) over threshold", file=sys.stderr)
        return EXIT_GATE
    print("gate: all experiments within their thresholds")
    return EXIT_OK
