"""``tvharness manoeuvres``: the paper's three manoeuvres in three set-ups (:mod:`tvharness.manoeuvres`)."""
from __future__ import annotations

from ..manoeuvres import run_manoeuvres


def add_parser(sub):
    p = sub.add_parser("manoeuvres", help="run the paper's three manoeuvres: the paper's set-up, the paper's "
                                          "law converged, and the FMU's defaults")
    p.add_argument("--fmu", required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=run)


def run(args) -> int:
    _, md = run_manoeuvres(args.fmu, args.out)
    print(md, end="")
    print(f"wrote {args.out}/manoeuvres_xy.png, {args.out}/summary.md and one CSV per run")
    return 0
