"""``manoeuvres``: the paper's three manoeuvres (Sec. 3, Fig. 4) in three set-ups: the
paper's (solver 0, the fixed-step ode3, with the paper's lateral law 0), the paper's law
solved to convergence (the default solver, law 0), and the FMU's defaults (the default
solver with lateral law 1, the shear-displacement law without a yaw dead zone).

Forward 4/4, right 4/2, left 2/4 rad/s (omega_L/omega_R), 10 s, V0 = 0.228 m/s, outputs
every 10 ms.  Writes ``<manoeuvre>_solver<k>_law<j>.csv`` per run, ``manoeuvres_xy.png``
and ``summary.md`` (final X, Y, psi), and prints the summary.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .fmu import FmuRunner
from .outdir import check_out, write_folder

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


#: (label, parameters) of the three set-ups; `None` values are the FMU's start values
SETUPS = (("paper: ode3 h = 1 ms, law 0", {"solver": 0, "lateral_law": 0}),
          ("paper's law 0, converged", {"solver": None, "lateral_law": 0}),
          ("FMU defaults", {"solver": None, "lateral_law": None}))


def run_manoeuvres(fmu, out, duration=DURATION, dt=DT_OUT):
    """Run the three manoeuvres in the three :data:`SETUPS`; returns
    ``({(name, solver, lateral_law): structured array}, summary markdown)``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    check_out(out, "manoeuvres", inputs=[fmu])  # before the runs: a refused --out costs nothing
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 10)
    results = {}
    setups = []
    with FmuRunner(fmu) as r:
        for label, ps in SETUPS:
            ps = {k: (r.start_value(k) if v is None else v) for k, v in ps.items() if k in r.vars}
            key = (ps.get("solver"), ps.get("lateral_law"))
            if key not in [k for _, k in setups]:
                setups.append((label, key))
                for name, wl, wr in PAPER_MANOEUVRES:
                    res = r.simulate(t, np.full_like(t, wl), np.full_like(t, wr), params=ps)
                    results[(name, *key)] = res
    fig, ax = plt.subplots(figsize=(6.5, 5))
    colors = {"forward": "tab:green", "right": "tab:red", "left": "tab:blue"}
    styles = ["-", ":", "--"]
    for i, (label, key) in enumerate(setups):
        for name, _, _ in PAPER_MANOEUVRES:
            res = results[(name, *key)]
            ax.plot(res["X"], res["Y"], styles[i % 3], color=colors[name], label=f"{name}, {label}")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title("Paper manoeuvres, 10 s (omega_L/omega_R = 4/4, 4/2, 2/4 rad/s)")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    lines = ["| manoeuvre | omega_L, omega_R [rad/s] | set-up | solver | lateral law | X(10 s) [m] | Y(10 s) [m] "
             "| psi(10 s) [rad] |", "|---|---|---|---|---|---|---|---|"]
    for name, wl, wr in PAPER_MANOEUVRES:
        for label, key in setups:
            e = results[(name, *key)][-1]
            lines.append(f"| {name} | {wl:g}, {wr:g} | {label} | {key[0]} | {key[1]} | {e['X']:.5f} | "
                         f"{e['Y']:.5f} | {e['psi']:.5f} |")
    md = "\n".join(lines) + "\n"

    def fill(d: Path):
        for (name, solver, law), res in results.items():
            write_csv(d / f"{name}_solver{solver}_law{law}.csv", res)
        fig.savefig(d / "manoeuvres_xy.png", dpi=110)
        (d / "summary.md").write_text("# Paper manoeuvres: final state\n\n" + md)

    try:
        write_folder(out, "manoeuvres", fill, inputs=[fmu])
    finally:
        plt.close(fig)
    return results, md
