"""``tvharness generate``: the shipped synthetic experiments (:mod:`tvharness.generate`)."""
from __future__ import annotations

from .. import refmodel
from ..compare import fmu_model
from ..fmu import FmuRunner
from ..fmu.variables import start_values
from ..generate import SEED, generate


def add_parser(sub):
    p = sub.add_parser("generate", help="(re)make the synthetic experiments with the virtual instrumented vehicle")
    p.add_argument("--fmu", help="the FMU to use as the virtual vehicle and nominal model")
    p.add_argument("--reference-model", action="store_true",
                   help="use tvharness.refmodel (pure Python) instead of an FMU")
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--only", nargs="*", help="experiment names (default: all)")
    p.set_defaults(func=run)


def run(args) -> int:
    defaults = None
    if args.reference_model:
        model, label, runner = refmodel.simulate, "tvharness.refmodel (pure-Python docs/model.md)", None
    else:
        if not args.fmu:
            print("error: give --fmu or --reference-model", flush=True)
            return 2
        runner = FmuRunner(args.fmu)
        model = fmu_model(runner)
        label = f"TrackedVehicle.fmu (GUID {runner.md.guid})"
        defaults = start_values(args.fmu)
    try:
        paths = generate(args.out, model, label, seed=args.seed, names=args.only, defaults=defaults)
    finally:
        if runner is not None:
            runner.close()
    for p in paths:
        print(p)
    return 0
