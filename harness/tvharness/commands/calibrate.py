"""``tvharness calibrate SPEC --fmu F --out DIR``: the command line (exit codes: see
:mod:`tvharness.calibrate.run`)."""
from __future__ import annotations

import os
import signal
import sys

from ..calibrate.run import calibrate
from ..errors import EXIT_INTERRUPTED
from . import crossval as crossval_command
from .args import int_in, say, seconds


def add_parser(sub):
    p = sub.add_parser("calibrate", help="fit the FMU's parameters to recorded runs; cross-validate against "
                                         "kinematic models on held-out runs; write DIR/params.toml and report.html",
                       description="fit the FMU's parameters to recorded runs (docs/calibrate.md)")
    p.add_argument("spec", help="calibration definition (.toml or .json; docs/calibrate.md); the minimal one is "
                                "experiments = [\"run1.json\", \"run2.json\"]")
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"))
    p.add_argument("--out", required=True, help="output folder: a new one, or an earlier output of calibrate "
                                                "(replaced as a whole, only when complete)")
    p.add_argument("--workers", type=int_in(0, 256), default=None,
                   help="local worker processes for the simulations (default: CPU count; 0 = this process)")
    p.add_argument("--scheduler", default=None, help="a dask.distributed scheduler instead, e.g. tcp://host:8786")
    p.add_argument("--scheduler-timeout", type=seconds, default=10.0)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--strict", action="store_true", help="exit 1 when a free parameter is not identified by the "
                                                         "data (it is fixed at its prior median and reported so)")
    p.add_argument("--cross-validate", choices=["loo"], default=None,
                   help="loo: instead of one calibration, leave-one-run-out cross-validation (as tvharness crossval)")
    p.set_defaults(func=main)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(args) -> int:
    if args.cross_validate == "loo":
        return crossval_command.main(args)
    old = None
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:
        pass
    try:
        o = calibrate(args.spec, args.fmu, args.out, workers=args.workers, scheduler=args.scheduler,
                      connect_timeout=args.scheduler_timeout, progress=not args.no_progress,
                      log=say, strict=args.strict)
    except KeyboardInterrupt:
        print("calibrate: interrupted (before a point was evaluated, or twice): nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    report_summary(o)
    return o.code


def _accounts_text(o) -> list[str]:
    """One line per free parameter: value and interval, or UNIDENTIFIED (never an estimate)."""
    lines = []
    for key, a in o.refined.params.items():
        if a.get("identified"):
            lo, hi = a.get("ci95", (float("nan"), float("nan")))
            lines.append(f"  {key} = {a['value']:.5g}  95 % [{lo:.4g}, {hi:.4g}]"
                         f"{'' if a.get('within_factor_3') else '  (wider than x/÷ 3)'}")
        else:
            lo, hi = a.get("data_ci95", (float("nan"), float("nan")))
            lines.append(f"  {key}: UNIDENTIFIED (data alone: [{lo:.3g}, {hi:.3g}]): fixed at {a.get('fixed_at', '?')} "
                         f"{a['value']:.4g}")
    return lines


def report_summary(o) -> None:
    """What the command prints after a calibration (stdout; warnings on stderr)."""
    s, fit, ref = o.summary, o.fit, o.refined
    status = s["status"]
    print(f"calibrate: {status} (the fit: {fit.status}: {fit.message})")
    for line in _accounts_text(o):
        print(line)
    pt = lambda th: ", ".join(f"{k} {v:.4g}" for k, v in th.items())  # noqa: E731
    if len(fit.starts) > 1:
        for i, st in enumerate(fit.starts):
            print(f"  start {i + 1}: {pt(st['start'])} -> {pt(st.get('end', {}))}: cost {st['cost']:.5g}, "
                  f"{st['status']}")
    for st in fit.refits:
        print(f"  then {st['label']}: -> {pt(st.get('end', {}))}: cost {st['cost']:.5g}, {st['status']}")
    for w in (fit.stats or {}).get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    for t in (s["terrains"] if "terrains" in s else [s]):
        tg = t["targets"]
        m = tg["median_rmse_yaw_rate"]
        name = f"{t['name']}: " if "name" in t else ""
        if tg["held_out_runs"]:
            print(f"{name}held out ({len(tg['held_out_runs'])} runs), median yaw-rate RMSE: kinematic "
                  f"{m['kinematic']:.4f}, B_eff {m['B_eff']:.4f}, FMU default {m['FMU default']:.4f}, FMU calibrated "
                  f"{m['FMU calibrated']:.4f} rad/s: calibrated / B_eff = {tg['ratio_to_B_eff']:.3f}; median current "
                  f"RMSE FMU {tg['median_rmse_current']['FMU calibrated']:.3f} A, regression "
                  f"{tg['median_rmse_current']['current regression']:.3f} A")
        if "no_dead_zone" in tg:
            print(f"{name}no dead zone: {'yes' if tg['no_dead_zone'] else 'NO'} (steady yaw rate strictly monotonic "
                  "in dv)")
    print(f"{s['evaluations']} evaluations, {s['simulations']} simulations, {s['wall_s']:.1f} s ({s['where']})")
    print(f"report: {o.out}/report.html; parameters: " + (f"{o.out}/<terrain>/params.toml" if "terrains" in s
                                                          else f"{o.out}/params.toml"))
    unid = [k for k, a in ref.params.items() if not a.get("identified")]
    if unid and o.code == 1 and fit.status == "converged":
        print(f"calibrate: --strict: {len(unid)} parameter(s) not identified ({', '.join(unid)}): exit 1",
              file=sys.stderr)
    elif o.code == 1:
        what = "did not converge" if fit.status == "not converged" else fit.status
        print(f"calibrate: the fit {what} ({fit.message}): the best point is saved in {o.out} (marked so); "
              "more evaluations ([fit] max_nfev), other starts or bounds may help", file=sys.stderr)
    if o.code == EXIT_INTERRUPTED:
        print(f"calibrate: interrupted: the best point so far is saved in {o.out} (marked so)", file=sys.stderr)
