"""``tvharness bench``: the Python benchmarks of the FMU (:mod:`tvharness.bench`)."""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
from pathlib import Path

from .. import bench


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("bench", help="benchmark the FMU from Python (runner, fmpy loop, sweep)",
                              description=bench.__doc__.split("\n\n")[0])
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"))
    p.add_argument("--out", default=None, help="write the Markdown tables here (e.g. docs/benchmarks.md)")
    p.add_argument("--repeats", type=int, default=15, help="alternating runs of the per-run benchmarks")
    p.add_argument("--baseline-fmu", default=None,
                   help="a trivial FMU (two Real inputs, Real outputs) as the fmpy loop's baseline")
    p.add_argument("--big-sweep", type=int, default=10000, help="cases of the sweep benchmark (0: skip)")
    p.add_argument("--sweep-repeats", type=int, default=3, help="runs of each sweep configuration, alternating")
    p.add_argument("--sweep-workers", type=int, default=None, help="the parallel worker count (default: CPUs)")
    p.add_argument("--no-stepped", action="store_true", help="skip the stepping = comm_step sweeps")
    p.add_argument("--wait-idle", type=float, default=0.0,
                   help="before each benchmark (and each sweep run) wait up to this many seconds for an idle "
                        "machine (shared machines)")
    p.add_argument("--compare-with", default=None,
                   help="a folder holding another checkout's tvharness package: time its sweep command too")
    p.add_argument("--compare-label", default=None,
                   help="what the other checkout is, for the report (e.g. 'commit 9079c6a')")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    fmu = Path(args.fmu)
    if not fmu.is_file():
        print(f"bench: FMU {fmu} not found (make fmu)", file=sys.stderr)
        return 2
    base = Path(args.baseline_fmu) if args.baseline_fmu else None
    if base is not None and not base.is_file():
        print(f"bench: baseline FMU {base} not found", file=sys.stderr)
        return 2
    if args.compare_with and not (Path(args.compare_with) / "tvharness").is_dir():
        print(f"bench: {args.compare_with} holds no tvharness package", file=sys.stderr)
        return 2
    m = bench.machine()
    m["date"] = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    info = bench.fmu_info(fmu)
    print(f"machine: {m}", file=sys.stderr)
    m["load_before"] = os.getloadavg()[0]
    if args.wait_idle > 0:
        bench.wait_idle(args.wait_idle)
    rs = bench.runner_vs_scipy(fmu, repeats=args.repeats)
    print(f"runner vs scipy: {rs}", file=sys.stderr)
    if args.wait_idle > 0:
        bench.wait_idle(args.wait_idle)
    loop = bench.fmpy_loop(fmu, base, repeats=max(1, args.repeats // 2))
    print(f"fmpy loop: {loop}", file=sys.stderr)
    tp, cli = [], []
    nw = args.sweep_workers or os.cpu_count() or 1
    workers = (1, nw) if nw > 1 else (1,)
    if args.big_sweep > 0:
        steppings = ("segments",) if args.no_stepped else ("segments", "comm_step")
        tp = bench.sweep_throughput(fmu, args.big_sweep, workers, repeats=args.sweep_repeats, seed=2, steppings=steppings,
                              idle_s=args.wait_idle)
        print(f"sweep: {tp}", file=sys.stderr)
        if args.compare_with:
            cli = bench.cli_sweeps(fmu, args.big_sweep, Path(args.compare_with).resolve(), workers,
                             repeats=args.sweep_repeats, seed=2, idle_s=args.wait_idle)
            print(f"cli: {cli}", file=sys.stderr)
    m["load_after"] = os.getloadavg()[0]
    cmd = f"python -m tvharness bench --fmu {args.fmu}" + (f" --out {args.out}" if args.out else "")
    for opt, default in (("repeats", 15), ("baseline_fmu", None), ("big_sweep", 10000), ("sweep_repeats", 3),
                         ("sweep_workers", None), ("wait_idle", 0.0)):
        if getattr(args, opt) != default:
            cmd += f" --{opt.replace('_', '-')} {getattr(args, opt)}"
    if args.no_stepped:
        cmd += " --no-stepped"
    baseline = (f"the same loop on `{base.name}` (a trivial FMU: its first two Real inputs set, 13 reads of its "
                "Real outputs)." if base is not None else
                "the same loop on the same instance with `doStep` replaced by an FMI call of the same depth that "
                "does no model work (`fmi2SetReal` of zero variables) and the 13 outputs replaced by 13 parameters "
                "(stored values: reading them evaluates nothing). Pass `--baseline-fmu` a trivial FMU (a "
                "Feedthrough FMU) to measure against one instead.")
    other = args.compare_label or (str(args.compare_with) if args.compare_with else "")
    if args.compare_with:
        cmd += f" --compare-with {args.compare_with}" + (f" --compare-label '{args.compare_label}'"
                                                         if args.compare_label else "")
    text = bench.render(m, info, rs, loop, tp, cli, args.repeats, cmd, baseline, other)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    return 0
