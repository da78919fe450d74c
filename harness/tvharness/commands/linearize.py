"""``tvharness linearize``: A, B, C, D at an operating point and the ZOH A_d, B_d."""
from __future__ import annotations

import math
import os
from pathlib import Path

from .. import textio
from ..errors import InputError
from ..fmu import Fmu, describe_me
from ..linearize import (MAX_DT, MAX_SETTLE, check_discretization, envelope_warnings, linearize, operating_point,
                         plot_eigenvalues, report_text, steady_state, to_json)
from ..outdir import write_folder
from .args import fmu_parameters, parse_assignments, say, warn

#: --param's default: the lateral law without a yaw dead zone
DEFAULT_PARAMS = "lateral_law=1"


def add_parser(sub):
    p = sub.add_parser(
        "linearize", help="A, B, C, D at an operating point and the ZOH A_d, B_d (Model Exchange derivatives)",
        description="Linearise the FMU (its Model Exchange interface, exact directional derivatives) at an "
                    "operating point: --at gives states and inputs (unnamed ones are 0), or --steady gives "
                    "inputs held until the velocities settle (the Co-Simulation side, --settle s); --at then "
                    "overrides single values. Writes linearization.md (table), linearization.json and "
                    "eigenvalues.png to --out.")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu (with Model Exchange)")
    p.add_argument("--at", default=None, help="states and inputs, e.g. u=0.1,r=0.2,omega_L=4,omega_R=3 "
                   "(state names of the FMU or docs/model.md's u, v, r)")
    p.add_argument("--steady", default=None, help="omega_L=4,omega_R=3: the steady state at these inputs "
                   "(pose X = Y = psi = 0 unless --at says otherwise)")
    p.add_argument("--settle", type=float, default=30.0, help="seconds to settle for --steady (default 30)")
    p.add_argument("--dt", type=float, default=0.1, help="sample time of A_d, B_d in s (default 0.1)")
    p.add_argument("--param", default=None, help="parameters, name=value,... over --params "
                   f"(default {DEFAULT_PARAMS}, the law without a yaw dead zone, under --params; '' for the FMU's "
                   "start values)")
    p.add_argument("--params", default=None, help="a parameter file (params.toml or params.ssv, from calibrate): its "
                   "[parameters] are set, under --param")
    p.add_argument("--out", required=True, help="output folder (replaced only if a previous linearize output)")
    p.set_defaults(func=run)


def run(args) -> int:
    if not (math.isfinite(args.dt) and 0 < args.dt <= MAX_DT):
        raise InputError(f"--dt {args.dt}: the sample time must be a number of seconds in (0, {MAX_DT:g}]")
    if not (math.isfinite(args.settle) and 0 < args.settle <= MAX_SETTLE):
        raise InputError(f"--settle {args.settle}: must be a number of seconds in (0, {MAX_SETTLE:g}] (the "
                         "velocities settle within seconds)")
    at = parse_assignments(args.at, "--at")
    steady = parse_assignments(args.steady, "--steady")
    if not at and not steady:
        raise InputError("give the operating point: --at name=value,... and/or --steady omega_L=..,omega_R=..")
    describe_me(args.fmu)  # a clear message before anything runs
    params = fmu_parameters(args.param, args.params, args.fmu, DEFAULT_PARAMS)
    with Fmu(args.fmu) as fmu, fmu.model_exchange(params) as model:
        base = {}
        how = f"{Path(args.fmu).name} at "
        if steady:
            bad = [k for k in steady if k not in model.input_names]
            if bad or len(steady) != len(model.input_names):
                raise InputError(f"--steady: give exactly the inputs {', '.join(model.input_names)} "
                                 f"(got {', '.join(steady) or 'none'})")
            ss = steady_state(fmu, steady["omega_L"], steady["omega_R"], params, args.settle,
                              tuple(model.state_names),
                              progress=lambda t, a, b: say(f"linearize: settling: simulated {t - a:.4g} of {b - a:.4g} s"))
            base = {**ss, **steady}
            for s in ("X", "Y", "psi"):
                if s in base:
                    base[s] = 0.0
            how += (f"the steady state after {args.settle:g} s at "
                    + ", ".join(f"{k} = {v:g}" for k, v in steady.items()))
            if at:
                how += "; overridden: " + ", ".join(f"{k} = {v:g}" for k, v in at.items())
        else:
            how += "the given point " + ", ".join(f"{k} = {v:g}" for k, v in at.items())
        x, u = operating_point(model, at, base)
        lin = linearize(model, x, u, how)
        lin.warnings += envelope_warnings(fmu.variables, lin)
    check_discretization(lin, args.dt)
    text = report_text(lin, args.dt)

    def fill(tmp: Path):
        (tmp / "linearization.md").write_text(text, encoding="utf-8")
        textio.write_json(tmp / "linearization.json", to_json(lin, args.dt))
        plot_eigenvalues(tmp / "eigenvalues.png", lin, args.dt)

    write_folder(args.out, "linearize", fill, inputs=[args.fmu] + ([args.params] if args.params else []))
    for w in lin.warnings:
        warn(f"linearize: {w}")
    print(text, end="")
    print(f"wrote {os.path.join(args.out, 'linearization.md')}, linearization.json, eigenvalues.png")
    return 0
