"""``manoeuvres``: the paper's three manoeuvres (Sec. 3, Fig. 4) for solver 0 (the
paper's fixed-step ode3) and the FMU's default solver.

Forward 4/4, right 4/2, left 2/4 rad/s (omega_L/omega_R), 10 s, V0 = 0.228 m/s, outputs
every 10 ms.  Writes ``<manoeuvre>_solver<k>.csv`` per run, ``manoeuvres_xy.png`` and
``summary.md`` (final X, Y, psi), and prints the summary.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

#: The harness's named constant-input manoeuvres, name -> (omega_L, omega_R) [rad/s]: the
#: paper's three 10-s runs (Sec. 3, Fig. 4) and two more. ``tvharness sweep`` uses the same table.
MANOEUVRES: dict[str, tuple[float, float]] = {
    "forward": (4.0, 4.0),
    "right": (4.0, 2.0),
    "left": (2.0, 4.0),
    "pivot_left": (-2.0, 2.0),
    "stop": (0.0, 0.0),
}
#: other names of the same manoeuvres (the sweep files' names)
ALIASES = {"right_turn": "right", "left_turn": "left"}
#: the paper's three, in its order
PAPER = ("forward", "right", "left")
PAPER_MANOEUVRES = [(n, *MANOEUVRES[n]) for n in PAPER]
DURATION = 10.0
DT_OUT = 0.01


def manoeuvre(name: str) -> tuple[float, float]:
    """(omega_L, omega_R) of a named manoeuvre (KeyError for an unknown name)."""
    return MANOEUVRES[ALIASES.get(name, name)]


def manoeuvre_names() -> list[str]:
    """Every accepted name, sorted."""
    return sorted(set(MANOEUVRES) | set(ALIASES))


def write_csv(path, res):
    names = res.dtype.names
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        for row in res:
            w.writerow([f"{float(v):.9g}" for v in row])


def run_manoeuvres(fmu, out, duration=DURATION, dt=DT_OUT):
    """Run the three manoeuvres for both solvers; returns {(name, solver): structured array}."""
    from .runner import FmuRunner
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 10)
    results = {}
    with FmuRunner(fmu) as r:
        default_solver = r.start_value("solver")
        solvers = [0] + ([default_solver] if default_solver not in (0, None) else [1])
        for name, wl, wr in PAPER_MANOEUVRES:
            for s in solvers:
                res = r.simulate(t, np.full_like(t, wl), np.full_like(t, wr), params={"solver": s})
                results[(name, s)] = res
                write_csv(out / f"{name}_solver{s}.csv", res)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    colors = {"forward": "tab:green", "right": "tab:red", "left": "tab:blue"}
    for (name, s), res in results.items():
        ax.plot(res["X"], res["Y"], "-" if s == 0 else "--", color=colors[name],
                label=f"{name} solver {s}" + (" (paper ode3, h=1 ms)" if s == 0 else " (default)"))
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Paper manoeuvres, 10 s (omega_L/omega_R = 4/4, 4/2, 2/4 rad/s)")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "manoeuvres_xy.png", dpi=110)
    plt.close(fig)
    lines = ["| manoeuvre | omega_L, omega_R [rad/s] | solver | X(10 s) [m] | Y(10 s) [m] | psi(10 s) [rad] |",
             "|---|---|---|---|---|---|"]
    for name, wl, wr in PAPER_MANOEUVRES:
        for s in solvers:
            e = results[(name, s)][-1]
            lines.append(f"| {name} | {wl:g}, {wr:g} | {s} | {e['X']:.5f} | {e['Y']:.5f} | {e['psi']:.5f} |")
    md = "\n".join(lines) + "\n"
    (out / "summary.md").write_text("# Paper manoeuvres: final state\n\n" + md)
    return results, md


def add_parser(sub):
    p = sub.add_parser("manoeuvres", help="run the paper's three manoeuvres for solver 0 and the default solver")
    p.add_argument("--fmu", required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=run)


def run(args) -> int:
    _, md = run_manoeuvres(args.fmu, args.out)
    print(md, end="")
    print(f"wrote {args.out}/manoeuvres_xy.png, {args.out}/summary.md and one CSV per run")
    return 0
