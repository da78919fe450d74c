"""``tvharness calibrate SPEC --fmu F --out DIR``: the command line (exit codes: see
:mod:`tvharness.calibrate.run`)."""
from __future__ import annotations

import os
import signal
import sys

from ..calibrate.run import calibrate
from ..errors import EXIT_INTERRUPTED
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
    p.set_defaults(func=main)


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(args) -> int:
    old = None
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:
        pass
    try:
        o = calibrate(args.spec, args.fmu, args.out, workers=args.workers, scheduler=args.scheduler,
                      connect_timeout=args.scheduler_timeout, progress=not args.no_progress,
                      log=say)
    except KeyboardInterrupt:
        print("calibrate: interrupted before a point was evaluated; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    s = o.summary
    fit = o.fit
    print(f"calibrate: {fit.status}: {fit.message}")
    print("fitted: " + ", ".join(f"{k} = {v:.5g}" for k, v in fit.theta.items()))
    if len(fit.starts) > 1:
        for i, st in enumerate(fit.starts):
            pt = lambda th: ", ".join(f"{k} {v:.4g}" for k, v in th.items())  # noqa: E731
            print(f"  start {i + 1}: {pt(st['start'])} -> {pt(st.get('end', {}))}: cost {st['cost']:.5g}, "
                  f"{st['status']}")
    for w in s["statistics"].get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    tg = s["targets"]
    m = tg["median_rmse_yaw_rate"]
    if tg["held_out_runs"]:
        print(f"held out ({len(tg['held_out_runs'])} runs), median yaw-rate RMSE: kinematic {m['kinematic']:.4f}, "
              f"B_eff {m['B_eff']:.4f}, FMU default {m['FMU default']:.4f}, FMU calibrated "
              f"{m['FMU calibrated']:.4f} rad/s: calibrated / B_eff = {tg['ratio_to_B_eff']:.3f} "
              f"({'meets' if tg['yaw_target_met'] else 'does NOT meet'} the 0.9 target); median current R² "
              f"{tg['median_r2_current']:.3f} per run, {tg['pooled_r2_current']:.3f} pooled")
    print(f"no dead zone: {'yes' if tg['no_dead_zone'] else 'NO'} (steady yaw rate strictly monotonic in dv)")
    print(f"{s['evaluations']} evaluations, {s['simulations']} simulations, {s['wall_s']:.1f} s ({s['where']})")
    print(f"report: {o.out / 'report.html'}; parameters: {o.out / 'params.toml'}")
    if o.code == 1:
        what = "did not converge" if fit.status == "not converged" else fit.status
        print(f"calibrate: the fit {what} ({fit.message}): the best point is saved in {o.out} (marked so); "
              "more evaluations ([fit] max_nfev), other starts or bounds may help", file=sys.stderr)
    if o.code == EXIT_INTERRUPTED:
        print(f"calibrate: interrupted: the best point so far is saved in {o.out} (marked so)", file=sys.stderr)
    return o.code
