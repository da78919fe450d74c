"""The real-data table of the README: one row per calibration folder (``calibrate --out DIR``).

    tvharness calibrate-table out/calibrate [--out out/calibrate/table.md]

Per terrain (folder), on the held-out runs only: the median over those runs of the yaw-rate
RMSE of the ideal kinematic model (B), the kinematic model with the fitted effective track
width (B_eff), the ICR-kinematic model, the FMU with its default (the runs') parameters and
the calibrated FMU; the ratio calibrated / B_eff against the 0.9 target; the same median for
B_eff refitted on each held-out run itself (an in-sample oracle, never fitted or scored: how
much a constant-width model could get on those runs; on windows at constant track speeds the
best any model of the inputs can do) and its ratio to B_eff; the median R^2 of the
calibrated FMU's currents (through the current model fitted on the training runs); whether the
steady yaw rate is strictly monotonic in dv (no dead zone); the fit's status and wall time.
"""
from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from .report import TARGET_RATIO

MODELS = (("kinematic", "B"), ("B_eff", "B_eff"), ("ICR", "ICR"), ("FMU default", "FMU default"),
          ("FMU calibrated", "FMU calibrated"))


def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]  # null in summary.json: no such signal
    return statistics.median(xs) if xs else math.nan


def rows(folder: Path) -> list[dict]:
    """The rows of one calibration folder: one, or one per terrain of a multi-terrain calibration
    (its terrains' sub-folders, named ``<folder>/<terrain>``)."""
    s = json.loads((Path(folder) / "summary.json").read_text())
    if "terrains" not in s:
        return [row(Path(folder))]
    out = []
    for t in s["terrains"]:
        r = row(Path(folder) / t["folder"])
        r["terrain"] = f"{Path(folder).name}/{t['name']}"
        r["wall_s"] = s["wall_s"]
        out.append(r)
    return out


def row(folder: Path) -> dict:
    s = json.loads((folder / "summary.json").read_text())
    held = s["test"]
    med = {label: _median([s["scores"][r][m]["rmse_yaw_rate"] for r in held if m in s["scores"][r]])
           for m, label in MODELS}
    r2 = _median([s["scores"][r]["FMU calibrated"]["r2_current"] for r in held if "FMU calibrated" in s["scores"][r]])
    return {"terrain": folder.name, "train": len(s["training"]), "held_out": len(held), **med,
            "ratio": med["FMU calibrated"] / med["B_eff"] if med["B_eff"] > 0 else math.nan, "r2": r2,
            "oracle": _median([s["targets"].get("median_in_run_B_eff")]),
            "r2_pooled": s["targets"].get("pooled_r2_current") if s["targets"].get("pooled_r2_current") is not None
            else math.nan,
            "no_dead_zone": bool(s["targets"]["no_dead_zone"]), "status": s["status"], "wall_s": s["wall_s"]}


def markdown(rows) -> str:
    h = ["| terrain | runs train / held out | B | B_eff | ICR | FMU default | FMU calibrated | calibrated / B_eff "
         "(target <= 0.8) | B_eff refitted on each held-out run (oracle) / its ratio | current R² per run (median) / pooled | no dead zone | fit | wall |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = lambda x, n=4: "–" if not math.isfinite(x) else f"{x:.{n}f}"  # noqa: E731
        h.append(f"| {r['terrain']} | {r['train']} / {r['held_out']} | " +
                 " | ".join(f(r[k]) for _, k in MODELS) +
                 f" | {f(r['ratio'], 2)} ({'met' if r['ratio'] <= TARGET_RATIO else '**not met**'}) | "
                 f"{f(r['oracle'])} / {f(r['oracle'] / r['B_eff'] if r['B_eff'] > 0 else math.nan, 2)} | "
                 f"{f(r['r2'], 2)} / {f(r['r2_pooled'], 2)} | "
                 f"{'yes' if r['no_dead_zone'] else '**no**'} | {r['status']} | {r['wall_s']:.0f} s |")
    return "\n".join(h) + "\n"


def folders(folder) -> list[Path]:
    """The calibration folders under ``folder`` (each with a summary.json), sorted."""
    return sorted(p.parent for p in Path(folder).glob("*/summary.json"))


def table_text(dirs) -> str:
    """The README's table of the calibrations in ``dirs``, with its caption."""
    return ("Held-out runs only; median over them of the yaw-rate RMSE [rad/s]; every model fitted on "
            "the training runs only.\n\n" + markdown([r for d in dirs for r in rows(d)]))
