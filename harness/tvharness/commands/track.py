"""``tvharness track``: closed-loop path tracking, LTV MPC against pure pursuit (docs/track.md)."""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..outdir import check_out, write_folder
from ..track import report as track_report
from ..track import track
from ..track.paths import check_tuning
from ..track.tuning import MPC_KEYS, PP_KEYS, mpc_tuning
from .args import fmu_parameters, parse_assignments, say

DEFAULT_PARAMS = "lateral_law=1"


def add_parser(sub):
    p = sub.add_parser(
        "track", help="closed-loop path tracking: LTV MPC (Model Exchange derivatives, OSQP) vs pure pursuit",
        description="Track each path spec (TOML/JSON, or a CSV of waypoints; format in docs/track.md) with the "
                    "Co-Simulation FMU as the plant, one fmi2DoStep per control period: an LTV MPC whose "
                    "predictions use the FMU's Model Exchange directional derivatives, and a pure-pursuit "
                    "baseline with the same bounds. Writes per path a PNG and a CSV per run, report.md, "
                    "report.html and summary.json to --out.")
    p.add_argument("paths", nargs="+", metavar="PATH_SPEC", help="path spec file(s): .toml, .json or .csv")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu (Co-Simulation and Model Exchange)")
    p.add_argument("--out", required=True, help="report folder (replaced only if a previous track report)")
    p.add_argument("--controllers", default="mpc,pp", help="which: mpc, pp or mpc,pp (default)")
    p.add_argument("--param", default=None, help="FMU parameters for the plant and the predictions, "
                   f"name=value,... over --params (default {DEFAULT_PARAMS}: the lateral law without a yaw dead "
                   "zone, under --params)")
    p.add_argument("--params", default=None, help="a parameter file (params.toml or params.ssv, from calibrate): its "
                   "[parameters] for the plant and the predictions, under --param")
    p.add_argument("--mpc", default=None, help="MPC tuning overrides, e.g. horizon=30,q_lateral=2e4 (keys in "
                   "docs/track.md; over the path spec's [mpc])")
    p.add_argument("--pp", default=None, help="pure-pursuit tuning overrides, e.g. lookahead=0.15")
    p.set_defaults(func=run)


def _controllers(text: str) -> list:
    names = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in names if c not in ("mpc", "pp")]
    if bad or not names:
        raise InputError(f"--controllers {text!r}: give mpc, pp or mpc,pp")
    if len(set(names)) != len(names):
        raise InputError(f"--controllers {text!r}: a controller named twice")
    return names


def _overrides(text, what, keys) -> dict:
    vals = parse_assignments(text, what)
    key = what.lstrip("-").replace("pp", "pure_pursuit")
    return check_tuning(what, {key: vals}, key, keys) if vals else {}


def run(args) -> int:
    import osqp

    controllers = _controllers(args.controllers)
    params = fmu_parameters(args.param, args.params, args.fmu, DEFAULT_PARAMS)
    mpc_over = _overrides(args.mpc, "--mpc", MPC_KEYS)
    pp_over = _overrides(args.pp, "--pp", PP_KEYS)
    inputs = list(args.paths) + [args.fmu] + ([args.params] if args.params else [])
    check_out(args.out, "track", inputs=inputs)
    results = track(args.paths, args.fmu, controllers, params, mpc_over, pp_over,
                    progress=say)
    first = next(iter(results.values()))
    t0 = first[1][0].tuning
    meta = {"fmu": str(args.fmu), "params": params, "params_file": str(args.params) if args.params else None,
            "params_text": (", ".join(f"{k} = {v}" for k, v in params.items()) or "the FMU's start values")
            + (f" ({args.params}'s [parameters] and --param)" if args.params else ""),
            "dt": t0["dt"], "horizon": mpc_tuning({**first[0].mpc, **mpc_over})["horizon"],
            "osqp": getattr(osqp, "__version__", "?"), "controllers": controllers,
            "tuning": {name: {r.controller: r.tuning for r in runs} for name, (_, runs, _) in results.items()}}
    md = {}

    def fill(tmp):
        md["text"] = track_report.write(tmp, results, meta)

    write_folder(args.out, "track", fill, inputs=inputs)
    for name, (path, runs, _) in results.items():
        print(f"{name}:")
        for r in runs:
            m = r.metrics()
            print(f"  {r.label:16s} lateral RMSE {m['rmse_lateral'] * 1e3:7.3g} mm, max {m['max_lateral'] * 1e3:7.3g} mm, "
                  f"solve {m['solve_ms_median']:.2f} ms (median), finished: {'yes' if m['finished'] else 'no'}")
    for t, v, lim, ok in track_report.targets(results):
        print(f"target: {t}: {v:.3g} (limit {lim:g}) {'met' if ok else 'NOT met'}")
    print(f"wrote {Path(args.out) / 'report.md'}, report.html, summary.json, a PNG per path and a CSV per run")
    bad = [(name, r, r.metrics()) for name, (_, runs, _) in results.items() for r in runs
           if r.controller == "mpc" and r.metrics()["qp_failures"]]
    if bad:
        parts = []
        for name, r, m in bad:
            t, st, fb = m["failures"][0]
            parts.append(f"path '{name}': {m['qp_failures']} of {m['steps']} QPs not solved (first at t = {t:.2f} s: "
                         f"{st}; fell back to '{fb}')")
        raise InputError("infeasible MPC problem: " + "; ".join(parts) + f". The runs fell back visibly and the "
                         f"report lists every such period ({Path(args.out) / 'report.md'}); loosen the corridor or "
                         "the bounds, or start closer to the path")
    return 0
