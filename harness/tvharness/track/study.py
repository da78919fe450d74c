"""The closed-loop study (issue 16 item 7, ``tvharness track-study``): on each plant (the FMU
with a calibration's parameters), each path at each speed, the MPC on the FMU, the same MPC
on B_eff kinematics and pure pursuit; the kinematic MPC with every B_eff candidate (the
calibration's, the plant's own, a grid), and the best of them per path and speed, so that the
comparison is with the kinematic controller at its best, never a strawman.

:func:`run_study` runs it (through :func:`tvharness.track.track`, one call per plant and
candidate), :func:`write_study` writes ``table.md``, ``summary.json``, ``rmse_vs_speed.png`` and
per plant the track report of the runs in the table (:mod:`.report`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .. import textio
from . import report as track_report
from . import KinematicSpec, track
from .report import TARGET_KINEMATIC_RATIO, TARGET_KINEMATIC_SPEED

#: the table's controllers: run name -> label
LABELS = {"mpc": "MPC on the FMU", "mpc_kin_cal": "MPC on kinematics, the calibration's B_eff",
          "mpc_kin": "MPC on kinematics, its best B_eff", "pp": "pure pursuit"}


@dataclass
class Plant:
    """A plant of the study: ``params`` (the FMU parameters: a calibration's and the
    tracker's defaults), ``b_eff`` (the calibration's ``[baselines]`` B_eff, m, or None),
    ``source`` (the parameter file)."""

    name: str
    params: dict
    b_eff: float | None
    source: str


@dataclass
class Cell:
    """One plant, path and speed: the runs of the table (``runs``: name -> :class:`~.loop.Run`),
    every kinematic candidate's run (``kin``: [(KinematicSpec description, Run)]), the path and
    the vehicle's :class:`~.plant.Capability`."""

    plant: str
    path: object
    cap: object
    runs: dict = field(default_factory=dict)
    kin: list = field(default_factory=list)

    def ratio(self) -> float:
        """MPC on the FMU's lateral RMSE over the best kinematic MPC's."""
        if "mpc" not in self.runs or "mpc_kin" not in self.runs:
            return math.nan
        return _score(self.runs["mpc"]) / max(_score(self.runs["mpc_kin"]), 1e-15)


def _score(run) -> float:
    """A run's lateral RMSE; a run that did not reach the end is worse than any that did."""
    m = run.metrics()
    return m["rmse_lateral"] if m["finished"] else math.inf


def candidates(texts, plant: Plant) -> list:
    """The kinematic candidates of ``--b-eff`` for ``plant``: 'calibration' (its [baselines]
    B_eff; skipped without one), 'plant', 'unicycle', or a number (m)."""
    out = []
    for t in texts:
        if t == "calibration":
            if plant.b_eff:
                out.append(KinematicSpec(plant.b_eff, "the calibration's [baselines]"))
        elif t in ("plant", "unicycle"):
            out.append(KinematicSpec(None, t))
        else:
            out.append(KinematicSpec(float(t), "grid"))
    return out


def run_study(specs, fmu, plants, speeds, b_eff=("calibration", "plant"), mpc_over=None, pp_over=None,
              disturbance=None, progress=None) -> list:
    """Every :class:`Cell` of the study (plants x paths x speeds), see the module doc."""
    cells = []
    for pl in plants:
        cands = candidates(b_eff, pl)
        common = {"mpc_over": mpc_over, "pp_over": pp_over, "disturbance": disturbance, "speeds": speeds,
                  "keep_predictions": 20}
        say = (lambda m, n=pl.name: progress(f"{n}: {m}")) if progress else None
        res = track(specs, fmu, ("mpc", "pp"), pl.params, models=("fmu", "kinematic"), kinematic=cands[0],
                    progress=say, **common)
        by_name = {}
        for name, (path, runs, cap) in res.items():
            c = Cell(pl.name, path, cap, {r.controller: r for r in runs if r.controller != "mpc_kin"})
            c.kin.append((cands[0], next(r for r in runs if r.controller == "mpc_kin")))
            by_name[name] = c
            cells.append(c)
        for cand in cands[1:]:
            res = track(specs, fmu, ("mpc",), pl.params, models=("kinematic",), kinematic=cand, progress=say,
                        **common)
            for name, (_, runs, _) in res.items():
                by_name[name].kin.append((cand, runs[0]))
        for c in by_name.values():
            best = min(c.kin, key=lambda kr: _score(kr[1]))[1]
            c.runs["mpc_kin"] = best
            cal = [r for k, r in c.kin if k.source == "the calibration's [baselines]"]
            if cal:
                c.runs["mpc_kin_cal"] = cal[0]
    return cells


# --------------------------------------------------------------------------- the report
def _cell_row(c: Cell) -> list:
    m = {k: r.metrics() for k, r in c.runs.items()}

    def err(k):
        if k not in m:
            return "-"
        fin = "" if m[k]["finished"] else f" (not finished: {m[k]['progress']:.0%})"
        return f"{m[k]['rmse_lateral'] * 1e3:.3g} / {m[k]['max_lateral'] * 1e3:.3g}{fin}"

    ratio = c.ratio()
    kin = c.runs.get("mpc_kin")
    return [c.plant, c.path.name.split("@")[0], f"{c.path.speed:g}", err("mpc"), err("mpc_kin"),
            f"{kin.tuning['B_eff']:.3g}" if kin else "-",
            err("mpc_kin_cal"), err("pp"), f"{ratio:.2f}" if math.isfinite(ratio) else "-"]


def _effort_row(c: Cell) -> list:
    m = {k: r.metrics() for k, r in c.runs.items()}
    out = [c.plant, c.path.name.split("@")[0], f"{c.path.speed:g}"]
    for k in ("mpc", "mpc_kin", "pp"):
        out.append(f"{m[k]['rate_rms']:.3g} / {m[k]['steer_rms']:.3g}" if k in m else "-")
    for k in ("mpc", "mpc_kin"):
        out.append(f"{m[k]['solve_ms_median']:.3g} ({m[k]['solve_ms_p95']:.3g})" if k in m else "-")
    sub = c.runs["mpc"].tuning.get("substeps") if "mpc" in c.runs else None
    out.append("-" if sub is None else ("linearised" if sub == 0 else f"{sub} ROS2 steps"))
    return out


def _md(head, rows) -> list:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]


def targets(cells) -> list:
    """``(text, value, limit, met)``: MPC on the FMU over the best kinematic MPC at the target speed."""
    out = []
    for c in cells:
        r = c.ratio()
        if c.path.speed >= TARGET_KINEMATIC_SPEED - 1e-9 and math.isfinite(r):
            out.append((f"{c.plant}, {c.path.name}: MPC on the FMU / MPC on kinematics (best B_eff), lateral RMSE",
                        r, TARGET_KINEMATIC_RATIO, r <= TARGET_KINEMATIC_RATIO))
    return out


def markdown(cells, meta) -> str:
    """table.md: the closed-loop table, efforts and solve times, the kinematic candidates, targets."""
    lines = ["# Closed loop: MPC on the FMU, MPC on kinematics, pure pursuit", "",
             f"FMU `{meta['fmu']}`; plants: " + "; ".join(f"{p['name']} = `{p['source']}`" for p in meta["plants"])
             + f". Control period {meta['dt']:g} s, MPC horizon {meta['horizon']} (both MPCs: the same weights, "
             f"bounds, rate limits and solver); disturbances: {meta['disturbance']}. Errors on the plant's true "
             "state. The kinematic MPC's best B_eff: the lowest lateral RMSE over the candidates "
             f"({', '.join(meta['b_eff'])}) for that plant, path and speed.", "",
             "## Lateral error: RMSE / max [mm]", ""]
    lines += _md(["plant", "path", "speed [m/s]", LABELS["mpc"], LABELS["mpc_kin"], "its B_eff [m]",
                  LABELS["mpc_kin_cal"], LABELS["pp"], "MPC on the FMU / best kinematic MPC"],
                 [_cell_row(c) for c in cells])
    lines += ["", "## Effort and solve time", "",
              "Effort: RMS of the input rate [rad/s^2] / RMS of omega_R - omega_L [rad/s]; solve time per "
              "period, median (p95) [ms], on a shared machine; the MPC on the FMU's nominal rollout (chosen by "
              "the probe, docs/track.md).", ""]
    lines += _md(["plant", "path", "speed [m/s]", "effort: MPC on the FMU", "MPC on kinematics (best)",
                  "pure pursuit", "solve: MPC on the FMU", "MPC on kinematics", "rollout"],
                 [_effort_row(c) for c in cells])
    names = sorted({k.source if k.B_eff is None else f"{k.B_eff:.3g} m ({k.source})" for c in cells
                    for k, _ in c.kin})
    lines += ["", "## The kinematic MPC with every B_eff candidate: lateral RMSE [mm]", ""]
    rows = []
    for c in cells:
        got = {(k.source if k.B_eff is None else f"{k.B_eff:.3g} m ({k.source})"): r for k, r in c.kin}
        rows.append([c.plant, c.path.name.split("@")[0], f"{c.path.speed:g}"]
                    + [(f"{_score(got[n]) * 1e3:.3g}" if math.isfinite(_score(got[n])) else "not finished")
                       if n in got else "-" for n in names])
    lines += _md(["plant", "path", "speed [m/s]"] + names, rows)
    tg = targets(cells)
    if tg:
        lines += ["", f"## Target: at {TARGET_KINEMATIC_SPEED:g} m/s, MPC on the FMU's lateral RMSE <= "
                  f"{TARGET_KINEMATIC_RATIO:g} x the kinematic MPC's", ""]
        lines += _md(["case", "ratio", "limit", "met"],
                     [[t, f"{v:.3g}", f"{lim:g}", "yes" if ok else "**no**"] for t, v, lim, ok in tg])
    lines += ["", "![lateral RMSE against speed](rmse_vs_speed.png)", "",
              "Each plant's runs (paths driven, errors, inputs, one CSV per run): `<plant>/report.md`."]
    return "\n".join(lines) + "\n"


def plot(file, cells) -> None:
    """Lateral RMSE against speed, one panel per plant and path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys((c.plant, c.path.name.split("@")[0]) for c in cells))
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.8), squeeze=False)
    style = {"mpc": ("tab:blue", "-"), "mpc_kin": ("tab:green", "-"), "mpc_kin_cal": ("tab:green", ":"),
             "pp": ("tab:orange", "-")}
    for ax, (pl, pa) in zip(axes[0], keys):
        cs = sorted((c for c in cells if (c.plant, c.path.name.split("@")[0]) == (pl, pa)), key=lambda c: c.path.speed)
        for k, (col, ls) in style.items():
            pts = [(c.path.speed, _score(c.runs[k]) * 1e3) for c in cs if k in c.runs]
            pts = [(v, e) for v, e in pts if math.isfinite(e)]
            if pts:
                ax.plot(*zip(*pts), ls, marker="o", color=col, label=LABELS[k])
        ax.set_yscale("log")
        ax.set_xlabel("speed [m/s]")
        ax.set_title(f"{pl}: {pa}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("lateral RMSE [mm]")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(file, dpi=100)
    plt.close(fig)


def summary(cells, meta) -> dict:
    return {"format": "tvharness-track-study/1", **meta,
            "targets": [{"target": t, "value": v, "limit": lim, "met": ok} for t, v, lim, ok in targets(cells)],
            "cells": [{"plant": c.plant, "path": c.path.name, "speed": c.path.speed, "ratio": c.ratio(),
                       "runs": {k: {**r.metrics(), "tuning": r.tuning} for k, r in c.runs.items()},
                       "kinematic_candidates": [{"B_eff": k.B_eff, "source": k.source, "model": r.tuning["kinematic"],
                                                 "rmse_lateral": r.metrics()["rmse_lateral"],
                                                 "finished": r.metrics()["finished"]} for k, r in c.kin]}
                      for c in cells]}


def write_study(tmp: Path, cells, meta) -> str:
    """The study's files into ``tmp`` (see the module doc); returns table.md's text."""
    for pl in dict.fromkeys(c.plant for c in cells):
        d = tmp / pl
        d.mkdir()
        res = {c.path.name: (c.path, [c.runs[k] for k in ("mpc", "mpc_kin", "pp") if k in c.runs], c.cap)
               for c in cells if c.plant == pl}
        track_report.write(d, res, {**meta, "params_text": f"{pl}'s parameters ({meta['plant_sources'][pl]})"})
    md = markdown(cells, meta)
    (tmp / "table.md").write_text(md, encoding="utf-8")
    plot(tmp / "rmse_vs_speed.png", cells)
    textio.write_json(tmp / "summary.json", summary(cells, meta))  # strict: NaN and infinities null
    return md
