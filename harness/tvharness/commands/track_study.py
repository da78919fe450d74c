"""``tvharness track-study``: the closed-loop table of issue 16 item 7 (docs/track.md)."""
from __future__ import annotations

import time
from pathlib import Path

from ..calibrate.params import load_params
from ..errors import InputError
from ..outdir import check_out, write_folder
from ..track.study import Plant, run_study, targets, write_study
from ..track.tuning import MPC_KEYS, PP_KEYS, mpc_tuning
from .args import calibration_b_eff, fmu_parameters, parse_assignments, say
from .track import DEFAULT_PARAMS, add_disturbance_options, disturbance, overrides, speeds

DEFAULT_SPEEDS = "0.3,0.6,1.0"
DEFAULT_B_EFF = "calibration,plant,0.785,1.11,1.57,2.22,3.14,4.44"


def add_parser(sub):
    p = sub.add_parser(
        "track-study", help="the closed-loop table: MPC on the FMU vs MPC on B_eff kinematics vs pure pursuit, "
                            "per calibrated plant, path and speed",
        description="On each plant (the FMU with a calibration's parameters), every path spec at every speed: "
                    "the LTV MPC predicting with the FMU's Model Exchange derivatives, the same MPC predicting "
                    "with B_eff kinematics (every --b-eff candidate; the table shows the calibration's and the "
                    "best), and pure pursuit. Writes table.md, summary.json, rmse_vs_speed.png and per plant a "
                    "track report to --out.")
    p.add_argument("paths", nargs="+", metavar="PATH_SPEC", help="path spec file(s): .toml, .json or .csv")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu (Co-Simulation and Model Exchange)")
    p.add_argument("--plant", action="append", required=True, metavar="NAME=PARAMS",
                   help="a plant: a name and a calibration's parameter file (tvharness-params/1, e.g. "
                        "ice=out/calibrate/ice/params.toml); repeat for more")
    p.add_argument("--out", required=True, help="report folder (replaced only if a previous track-study report)")
    p.add_argument("--speeds", default=DEFAULT_SPEEDS, help=f"path speeds in m/s (default {DEFAULT_SPEEDS})")
    p.add_argument("--b-eff", default=DEFAULT_B_EFF, help="the kinematic MPC's B_eff candidates: 'calibration' "
                   "(the plant's [baselines] B_eff), 'plant' (its steady state at each speed), 'unicycle' "
                   f"(2 b), numbers in m (default {DEFAULT_B_EFF})")
    p.add_argument("--mpc", default=None, help="MPC tuning overrides for both MPCs (keys in docs/track.md)")
    p.add_argument("--pp", default=None, help="pure-pursuit tuning overrides")
    add_disturbance_options(p)
    p.set_defaults(func=run)


def plants(items, fmu) -> list:
    """``--plant NAME=FILE`` items: each file's [parameters] (under the tracker's defaults, by
    the loader ``validate --params`` uses) and its [baselines] B_eff."""
    out, names = [], set()
    for it in items:
        name, sep, file = (s.strip() for s in it.partition("="))
        if not sep or not name or not file:
            raise InputError(f"--plant {it!r}: give NAME=PARAMS_FILE, e.g. ice=out/calibrate/ice/params.toml")
        if not name.replace("_", "").replace("-", "").isalnum():
            raise InputError(f"--plant {it!r}: the name {name!r} must be letters, digits, '-' or '_' (a folder name)")
        if name in names:
            raise InputError(f"--plant {name}: given twice")
        names.add(name)
        out.append(Plant(name, fmu_parameters(None, file, fmu, DEFAULT_PARAMS), calibration_b_eff(file), file))
    return out


def b_eff_texts(text: str) -> list:
    """``--b-eff``'s candidates, checked."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise InputError("--b-eff: give at least one candidate (calibration, plant, unicycle or a number in m)")
    for t in items:
        if t in ("calibration", "plant", "unicycle"):
            continue
        v = parse_assignments(f"B_eff={t}", "--b-eff")["B_eff"]
        if not 0 < v <= 100:
            raise InputError(f"--b-eff {t}: an effective track width in m, in (0, 100]")
    if len(set(items)) != len(items):
        raise InputError(f"--b-eff {text!r}: a candidate given twice")
    return items


def run(args) -> int:
    import osqp

    pls = plants(args.plant, args.fmu)
    vs = speeds(args.speeds)
    cands = b_eff_texts(args.b_eff)
    if cands[0] == "calibration" and any(p.b_eff is None for p in pls):
        missing = [p.source for p in pls if p.b_eff is None]
        raise InputError(f"--b-eff starts with 'calibration', but {', '.join(missing)} has no [baselines] B_eff")
    mpc_over = overrides(args.mpc, "--mpc", MPC_KEYS)
    pp_over = overrides(args.pp, "--pp", PP_KEYS)
    dist = disturbance(args.noise, args.latency, args.seed)
    for p in pls:
        load_params(p.source)  # the file again, for a clear message before anything runs
    inputs = list(args.paths) + [args.fmu] + [p.source for p in pls]
    check_out(args.out, "track-study", inputs=inputs)
    t0 = time.perf_counter()
    cells = run_study(args.paths, args.fmu, pls, vs, cands, mpc_over, pp_over, dist, progress=say)
    wall = time.perf_counter() - t0
    meta = {"fmu": str(args.fmu), "plants": [{"name": p.name, "source": p.source, "B_eff": p.b_eff,
                                                "params": p.params} for p in pls],
            "plant_sources": {p.name: p.source for p in pls}, "speeds": vs, "b_eff": cands,
            "dt": mpc_tuning(mpc_over)["dt"], "horizon": mpc_tuning(mpc_over)["horizon"],
            "osqp": getattr(osqp, "__version__", "?"), "disturbance": dist.describe(), "wall_s": round(wall, 1)}
    md = {}

    def fill(tmp):
        md["text"] = write_study(tmp, cells, meta)

    write_folder(args.out, "track-study", fill, inputs=inputs)
    text = md["text"]
    print(text[text.index("## Lateral error"):text.index("## Effort")].strip())
    for t, v, lim, ok in targets(cells):
        print(f"target: {t}: {v:.3g} (limit {lim:g}) {'met' if ok else 'NOT met'}")
    print(f"{len(cells)} cells in {wall:.0f} s; wrote {Path(args.out) / 'table.md'}, summary.json, rmse_vs_speed.png "
          f"and a track report per plant")
    return 0
