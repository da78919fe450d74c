"""``tvharness validate``: every experiment against the model, the report, the gate.

Exit codes (tvharness.errors): 0 every gated experiment within its thresholds, 1 an
experiment with ``gate: true`` is over a threshold (the report is still written), 2 a
bad input -- file, value, option, environment, an FMU that refuses the run, an
``--out`` that is not this command's own report (nothing written), 3 an internal error.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .. import refmodel
from ..errors import EXIT_BAD_INPUT, EXIT_GATE, EXIT_OK, InputError
from ..experiment import UNKNOWN_KEYS
from ..report import table3_markdown, table_markdown
from ..validate import validate
from .args import say, warn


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
    p.add_argument("--params", help="a parameter file (params.toml or params.ssv, from calibrate) given to every experiment")
    p.add_argument("--baselines", action="store_true",
                   help="score the kinematic models (B, B_eff, ICR) next to the FMU on every run with a gyro")
    p.add_argument("--unknown-keys", choices=UNKNOWN_KEYS, default="error",
                   help="an unknown key in an experiment's metadata: an error (default) or a warning")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    return report_and_gate(args.paths, args.fmu, args.out, reference_model=args.reference_model,
                           no_gate=args.no_gate, no_progress=args.no_progress, unknown_keys=args.unknown_keys,
                           params=args.params, baselines=args.baselines)


def report_and_gate(paths, fmu, out, reference_model=False, no_gate=False, no_progress=False,
                    unknown_keys="error", params=None, baselines=False, command="validate", inputs=()) -> int:
    """``validate`` (and ``borealtc``, with its own ``command`` and data ``inputs``): run,
    print the tables and the gate's verdict; the exit code."""
    model = refmodel.simulate if reference_model else None
    try:
        summ, comps = validate(paths, fmu=fmu, out=out, model=model, progress=False if no_progress else None,
                               gate=not no_gate, command=command, inputs=inputs, unknown_keys=unknown_keys,
                               params=params, baselines=baselines, warn=warn, log=say)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        print("error: bad input; no report written", file=sys.stderr)
        return EXIT_BAD_INPUT
    t3 = table3_markdown(comps)
    if t3:
        print(t3)
    print(table_markdown(comps), end="")
    for c in comps:
        ta = c.extra.get("time_alignment")
        if ta:
            text = f"{ta['lag_s']:+.2f} s" if ta["identifiable"] else f"not identifiable ({ta.get('reason', '')})"
            print(f"time alignment {c.experiment.name}: the gyro follows the wheel log by {text}")
        b = c.extra.get("baselines")
        if b:
            print(f"baselines {c.experiment.name}: yaw-rate RMSE on their {b['grid_hz']:g}-Hz grid " + ", ".join(
                f"{m} {s['rmse_yaw_rate']:.4f}" for m, s in b["scores"].items()) + " rad/s")
    print(f"report: {Path(out) / 'report.html'}")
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
