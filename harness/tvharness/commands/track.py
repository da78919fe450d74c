"""``tvharness track``: closed-loop path tracking, LTV MPC against pure pursuit (docs/track.md)."""
from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from ..outdir import check_out, write_folder
from ..track import report as track_report
from ..track import KinematicSpec, track
from ..track.paths import check_tuning
from ..track.plant import NOISE_KEYS, Disturbance
from ..track.tuning import MPC_KEYS, PP_KEYS, mpc_tuning
from .args import calibration_b_eff, fmu_parameters, parse_assignments, say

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
    p.add_argument("--pp", default=None, help="pure-pursuit tuning overrides, e.g. lookahead=0.15,lookahead_gain=0.6 "
                   "(L = max(lookahead, lookahead_gain x forward speed))")
    add_model_options(p)
    add_disturbance_options(p)
    p.add_argument("--speeds", default=None, help="run every path at each of these speeds (m/s), e.g. 0.3,0.6,1.0, "
                   "instead of the spec's speed (the runs are named PATH@SPEED)")
    p.set_defaults(func=run)


def add_model_options(p) -> None:
    """``--controller-model`` and ``--b-eff`` (also ``track-study``'s)."""
    p.add_argument("--controller-model", default="fmu", help="the MPC's prediction model: fmu (the FMU's Model "
                   "Exchange derivatives), kinematic (yaw rate = (v_R - v_L) / B_eff, the same MPC otherwise), "
                   "or fmu,kinematic (both; default fmu)")
    p.add_argument("--b-eff", default=None, help="the kinematic model's effective track width: a number (m), "
                   "'calibration' (the --params file's [baselines] B_eff; the default when it has one), 'plant' "
                   "(the plant's own steady state at each path speed, with its longitudinal slip) or 'unicycle' "
                   "(the track width 2 b; the default without a calibration's B_eff)")


def add_disturbance_options(p) -> None:
    """``--noise``, ``--latency``, ``--seed`` (also ``track-study``'s)."""
    p.add_argument("--noise", default=None, help="measurement noise on the state the controllers see: standard "
                   "deviations, e.g. position=0.01,heading=0.005 (keys position [m], heading [rad], speed [m/s], "
                   "yaw_rate [rad/s]; white, Gaussian, seeded); errors are scored on the true state")
    p.add_argument("--latency", default="0", help="input latency: the input computed at one control period "
                   "reaches the plant this many periods later (a whole number >= 0; default 0)")
    p.add_argument("--seed", default="0", help="the noise's seed (default 0; every controller sees the same noise)")


def _controllers(text: str) -> list:
    names = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in names if c not in ("mpc", "pp")]
    if bad or not names:
        raise InputError(f"--controllers {text!r}: give mpc, pp or mpc,pp")
    if len(set(names)) != len(names):
        raise InputError(f"--controllers {text!r}: a controller named twice")
    return names


def overrides(text, what, keys) -> dict:
    """``--mpc``/``--pp``: tuning overrides, each key known and in range."""
    vals = parse_assignments(text, what)
    key = what.lstrip("-").replace("pp", "pure_pursuit")
    return check_tuning(what, {key: vals}, key, keys) if vals else {}


def controller_models(text: str) -> list:
    """``--controller-model``: ``fmu``, ``kinematic`` or both."""
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names or any(c not in ("fmu", "kinematic") for c in names) or len(set(names)) != len(names):
        raise InputError(f"--controller-model {text!r}: give fmu, kinematic or fmu,kinematic")
    return names


def kinematic_spec(text, params_file, what: str = "--b-eff") -> KinematicSpec:
    """``--b-eff``: a number, 'calibration', 'plant' or 'unicycle' (default: the calibration's
    B_eff when ``params_file`` has one in [baselines], else 'unicycle')."""
    calib = calibration_b_eff(params_file) if params_file else None
    if text is None:
        return KinematicSpec(calib, f"{params_file}'s [baselines]") if calib else KinematicSpec()
    t = text.strip()
    if t == "calibration":
        if not calib:
            raise InputError(f"{what} calibration: " + (f"{params_file} has no [baselines] B_eff" if params_file
                             else "give --params (a calibration's params.toml with [baselines])"))
        return KinematicSpec(calib, f"{params_file}'s [baselines]")
    if t in ("plant", "unicycle"):
        return KinematicSpec(None, t)
    v = parse_assignments(f"B_eff={t}", what)["B_eff"]
    if not 0 < v <= 100:
        raise InputError(f"{what} {t}: an effective track width in m, in (0, 100]")
    return KinematicSpec(v, f"{what} {t}")


def disturbance(noise, latency, seed) -> Disturbance:
    """``--noise``, ``--latency`` and ``--seed`` checked."""
    sig = parse_assignments(noise, "--noise")
    for k, v in sig.items():
        if k not in NOISE_KEYS:
            raise InputError(f"--noise: no key '{k}' (known: {', '.join(NOISE_KEYS)})")
        if v < 0:
            raise InputError(f"--noise: {k} = {v:g}: a standard deviation is >= 0")
    lat = whole(latency, "--latency", 0, 1000)
    sd = whole(seed, "--seed", 0, 2 ** 63 - 1)
    return Disturbance(sig, lat, sd)


def whole(text, what: str, lo: int, hi: int) -> int:
    try:
        v = int(str(text).strip())
    except ValueError:
        raise InputError(f"{what} {text!r}: a whole number") from None
    if not lo <= v <= hi:
        raise InputError(f"{what} {v}: outside [{lo}, {hi}]")
    return v


def speeds(text) -> list | None:
    """``--speeds``: path speeds in m/s (each > 0, at most 100, none twice)."""
    if text is None:
        return None
    vals = [v.strip() for v in text.split(",") if v.strip()]
    out = []
    for v in vals:
        try:
            x = float(v)
        except ValueError:
            raise InputError(f"--speeds: '{v}' is not a number") from None
        if not (math.isfinite(x) and 0 < x <= 100):
            raise InputError(f"--speeds: {v} m/s is outside (0, 100]")
        if x in out:
            raise InputError(f"--speeds: {v} is given twice")
        out.append(x)
    if not out:
        raise InputError("--speeds: give speeds in m/s, e.g. 0.3,0.6,1.0")
    return out


def run(args) -> int:
    import osqp

    controllers = _controllers(args.controllers)
    params = fmu_parameters(args.param, args.params, args.fmu, DEFAULT_PARAMS)
    mpc_over = overrides(args.mpc, "--mpc", MPC_KEYS)
    pp_over = overrides(args.pp, "--pp", PP_KEYS)
    models = controller_models(args.controller_model)
    kin = kinematic_spec(args.b_eff, args.params)
    dist = disturbance(args.noise, args.latency, args.seed)
    vs = speeds(args.speeds)
    inputs = list(args.paths) + [args.fmu] + ([args.params] if args.params else [])
    check_out(args.out, "track", inputs=inputs)
    results = track(args.paths, args.fmu, controllers, params, mpc_over, pp_over,
                    progress=say, models=models, kinematic=kin, disturbance=dist, speeds=vs)
    first = next(iter(results.values()))
    t0 = first[1][0].tuning
    meta = {"fmu": str(args.fmu), "params": params, "params_file": str(args.params) if args.params else None,
            "params_text": (", ".join(f"{k} = {v}" for k, v in params.items()) or "the FMU's start values")
            + (f" ({args.params}'s [parameters] and --param)" if args.params else ""),
            "dt": t0["dt"], "horizon": mpc_tuning({**first[0].mpc, **mpc_over})["horizon"],
            "osqp": getattr(osqp, "__version__", "?"), "controllers": controllers, "controller_models": models,
            "disturbance": dist.describe(),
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
           if r.controller.startswith("mpc") and r.metrics()["qp_failures"]]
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
