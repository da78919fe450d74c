"""``tvharness track``: closed-loop path tracking around the Co-Simulation FMU as the plant,
a linear time-varying MPC (predictions from the FMU's Model Exchange derivatives, QP by
OSQP) against a pure-pursuit baseline on the same paths (docs/track.md).

- :mod:`.plant` -- the plant (:class:`tvharness.runner.FmuRunner`, one ``fmi2DoStep``
  per period), the steady-state identification both controllers share, reachability;
- :mod:`.mpc` -- the MPC; :mod:`.purepursuit` -- the baseline;
- :mod:`.loop` -- the closed loop and the figures of a run; :mod:`.report` -- the report;
- :mod:`.tuning` -- the tuning defaults and the keys a path spec may override.

Exit codes: 0 done; 2 a bad input: a path spec that is not a valid path, an unreachable
path, an FMU without what the tracker needs, or an infeasible MPC problem (a QP that
OSQP did not solve: the run falls back visibly, the report lists the periods, then the
command exits 2).
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError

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
    p.add_argument("--param", default=DEFAULT_PARAMS, help="FMU parameters for the plant and the predictions, "
                   f"name=value,... (default {DEFAULT_PARAMS}: the lateral law without a yaw dead zone)")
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
    from ..linearize import parse_assignments
    from ..paths import _tuning
    vals = parse_assignments(text, what)
    key = what.lstrip("-").replace("pp", "pure_pursuit")
    return _tuning(what, {key: vals}, key, keys) if vals else {}


def track(specs, fmu, controllers=("mpc", "pp"), params=None, mpc_over=None, pp_over=None,
          keep_predictions: int = 20, progress=None):
    """Run the controllers on each path; ``{name: (TrackPath, [Run], Capability)}``."""
    from ..linearize import MeModel, describe_me
    from ..paths import load_path
    from ..runner import describe
    from .loop import run_closed_loop
    from .mpc import Mpc
    from .plant import CoSimPlant, check_reachable, identify
    from .purepursuit import PurePursuit
    from .tuning import mpc_tuning, pp_tuning

    params = dict(params or {})
    paths = []
    names = set()
    for s in specs:
        p = load_path(s)
        if p.name in names:
            raise InputError(f"{s}: a second path named '{p.name}' (give one a 'name')")
        names.add(p.name)
        paths.append(p)
    fp = Path(fmu)
    if not fp.is_file():
        raise InputError(f"--fmu {fmu}: " + ("is a folder, not an .fmu file" if fp.is_dir() else "no such file"))
    try:
        describe(fp)
    except ValueError as e:
        raise InputError(f"--fmu {fmu}: {e} (the plant is the Co-Simulation interface)") from None
    if "mpc" in controllers:
        describe_me(fmu)
    from .. import variables as tv
    try:
        params = tv.check_parameters(fp, params)
    except ValueError as e:
        raise InputError(f"--param: {e}") from None
    results = {}
    model = MeModel(fmu, params) if "mpc" in controllers else None
    try:
        with CoSimPlant(fmu, params) as plant:
            for p in paths:
                cap = identify(fmu, params, p.speed, p.limits)
                check_reachable(p, cap)
                runs = []
                for c in controllers:
                    if c == "mpc":
                        t = mpc_tuning({**p.mpc, **(mpc_over or {})})
                        ctrl = Mpc(model, p, cap, t)
                    else:
                        t = pp_tuning({**p.pure_pursuit, **(pp_over or {})})
                        ctrl = PurePursuit(p, cap, t)
                    if progress:
                        progress(f"{p.name}: {ctrl.label} ...")
                    run = run_closed_loop(ctrl, p, plant, cap, t["dt"], p.duration,
                                          keep_predictions if c == "mpc" else 0)
                    run.tuning = t
                    runs.append(run)
                results[p.name] = (p, runs, cap)
    finally:
        if model is not None:
            model.close()
    return results


def run(args) -> int:
    import osqp

    from ..linearize import parse_params
    from ..report import write_folder
    from . import report
    from .tuning import MPC_KEYS, PP_KEYS, mpc_tuning

    controllers = _controllers(args.controllers)
    params = parse_params(args.param)
    mpc_over = _overrides(args.mpc, "--mpc", MPC_KEYS)
    pp_over = _overrides(args.pp, "--pp", PP_KEYS)
    from ..report import check_out
    check_out(args.out, "track", inputs=list(args.paths) + [args.fmu])
    results = track(args.paths, args.fmu, controllers, params, mpc_over, pp_over,
                    progress=lambda m: print(m, file=sys.stderr, flush=True))
    first = next(iter(results.values()))
    t0 = first[1][0].tuning
    meta = {"fmu": str(args.fmu), "params": params,
            "params_text": ", ".join(f"{k} = {v}" for k, v in params.items()) or "the FMU's start values",
            "dt": t0["dt"], "horizon": mpc_tuning({**first[0].mpc, **mpc_over})["horizon"],
            "osqp": getattr(osqp, "__version__", "?"), "controllers": controllers,
            "tuning": {name: {r.controller: r.tuning for r in runs} for name, (_, runs, _) in results.items()}}
    md = {}

    def fill(tmp):
        md["text"] = report.write(tmp, results, meta)

    write_folder(args.out, "track", fill, inputs=list(args.paths) + [args.fmu])
    for name, (path, runs, _) in results.items():
        print(f"{name}:")
        for r in runs:
            m = r.metrics()
            print(f"  {r.label:16s} lateral RMSE {m['rmse_lateral'] * 1e3:7.3g} mm, max {m['max_lateral'] * 1e3:7.3g} mm, "
                  f"solve {m['solve_ms_median']:.2f} ms (median), finished: {'yes' if m['finished'] else 'no'}")
    for t, v, lim, ok in report.targets(results):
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
