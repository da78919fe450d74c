"""crossval's output folder: report.html (tables, plots), summary.json, folds.csv, table.md.

``table.md`` is the README's real-data table: per terrain and overall, the median over the
left-out runs of the yaw-rate RMSE of the calibrated FMU and of B_eff (both fitted on the
fold's training runs), their ratio, and the same for the motor currents against the three-term
current regression.
"""
from __future__ import annotations

import csv
import html
import io
import json
import math
import statistics
from pathlib import Path
from urllib.parse import quote

import numpy as np

from ..experiment import file_stem

FORMAT = "tvharness-crossval/1"
#: the issue's targets: median held-out RMSE ratios
TARGET_YAW, TARGET_CURRENT = 0.8, 0.8


def _median(xs):
    xs = [x for x in xs if x is not None and isinstance(x, (int, float)) and math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def _ratio(a, b):
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


def medians(recs) -> dict:
    """Medians over folds: the yaw-rate RMSE of the FMU and of B_eff, their ratio (of the medians)
    and the median of the per-fold ratios; the same for the currents against the regression."""
    def col(model, metric):
        return [r["scores"].get(model, {}).get(metric, math.nan) for r in recs if r.get("scores")]

    fy, by = col("FMU calibrated", "rmse_yaw_rate"), col("B_eff", "rmse_yaw_rate")
    fc, rc = col("FMU calibrated", "rmse_current"), col("current regression", "rmse_current")
    out = {"folds": len(recs), "failed": sum(1 for r in recs if r.get("status") == "failed"),
           "yaw_rate": {"FMU": _median(fy), "B_eff": _median(by)},
           "current": {"FMU": _median(fc), "regression": _median(rc)}}
    out["yaw_rate"]["ratio"] = _ratio(out["yaw_rate"]["FMU"], out["yaw_rate"]["B_eff"])
    out["yaw_rate"]["median_fold_ratio"] = _median([_ratio(a, b) for a, b in zip(fy, by)])
    out["current"]["ratio"] = _ratio(out["current"]["FMU"], out["current"]["regression"])
    out["current"]["median_fold_ratio"] = _median([_ratio(a, b) for a, b in zip(fc, rc)])
    return out


def summarise(recs, folds) -> dict:
    """Per terrain and overall (see :func:`medians`)."""
    terrains = list(dict.fromkeys(f.terrain for f in folds))
    return {"terrains": {t: medians([r for r in recs if r.get("terrain") == t]) for t in terrains},
            "overall": medians(recs)}


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _f(v, d=4) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "–"
    return f"{x:.{d}g}" if math.isfinite(x) else "–"


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def _score(rec, model, metric):
    return rec.get("scores", {}).get(model, {}).get(metric, math.nan)


def fold_rows(records) -> list[dict]:
    out = []
    for r in records:
        fy, by = _score(r, "FMU calibrated", "rmse_yaw_rate"), _score(r, "B_eff", "rmse_yaw_rate")
        fc, rc = _score(r, "FMU calibrated", "rmse_current"), _score(r, "current regression", "rmse_current")
        params = r.get("parameters", {})
        out.append({"fold": r["fold"], "terrain": r["terrain"], "run": r["run"], "status": r.get("status", ""),
                    "training": sum(len(v) for v in r.get("training", {}).values()),
                    "yaw_FMU": fy, "yaw_B_eff": by, "yaw_ratio": fy / by if by > 0 else math.nan,
                    "current_FMU": fc, "current_regression": rc, "current_ratio": fc / rc if rc > 0 else math.nan,
                    "parameters": "; ".join(f"{n} {_f(p['value'])}" if p["identified"] else f"{n} UNIDENTIFIED"
                                            for n, p in params.items()),
                    "wall_s": r.get("wall_s", math.nan), "error": r.get("error", "")})
    return out


def table_markdown(summ) -> str:
    """The README's table (see the module doc)."""
    h = ["| terrain | folds | yaw-rate RMSE FMU / B_eff [rad/s] | ratio (target <= 0.8) | median per-fold ratio "
         "| current RMSE FMU / regression [A] | ratio (target <= 0.8) | median per-fold ratio |",
         "|---|---|---|---|---|---|---|---|"]
    rows = list(summ["terrains"].items()) + [("**all**", summ["overall"])]
    for name, m in rows:
        y, c = m["yaw_rate"], m["current"]
        h.append(f"| {name} | {m['folds']}{' (' + str(m['failed']) + ' failed)' if m['failed'] else ''} | "
                 f"{_f(y['FMU'])} / {_f(y['B_eff'])} | {_f(y['ratio'], 3)} | {_f(y['median_fold_ratio'], 3)} | "
                 f"{_f(c['FMU'])} / {_f(c['regression'])} | {_f(c['ratio'], 3)} | {_f(c['median_fold_ratio'], 3)} |")
    return "\n".join(h) + "\n"


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_ratios(path, rows, terrains) -> None:
    """Per terrain, each left-out run's RMSE ratio: yaw rate (FMU / B_eff) and currents (FMU / regression)."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 0.35 * len(rows) + 1.6), sharey=True)
    labels = [f"{r['terrain']} / {r['run']}" for r in rows]
    y = np.arange(len(rows))
    for ax, key, title, tgt in ((axs[0], "yaw_ratio", "yaw-rate RMSE: FMU / B_eff", TARGET_YAW),
                                (axs[1], "current_ratio", "current RMSE: FMU / regression", TARGET_CURRENT)):
        v = np.array([r[key] for r in rows], float)
        colors = ["tab:green" if x <= tgt else ("tab:orange" if x <= 1 else "tab:red") for x in np.nan_to_num(v, nan=9)]
        ax.barh(y, np.nan_to_num(v, nan=0.0), color=colors)
        ax.axvline(1.0, color="k", lw=0.8)
        ax.axvline(tgt, color="k", lw=0.8, ls="--")
        ax.set_title(title + f" (dashed: target {tgt})", fontsize=9)
        ax.grid(alpha=0.3, axis="x")
        ax.set_xlim(0, max(2.0, float(np.nanmax(v)) * 1.05) if np.any(np.isfinite(v)) else 2.0)
    axs[0].set_yticks(y)
    axs[0].set_yticklabels(labels, fontsize=7)
    axs[0].invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_traces(path, recs) -> None:
    """One terrain's left-out runs: measured yaw rate, B_eff and the calibrated FMU of each fold."""
    plt = _plt()
    recs = [r for r in recs if r.get("series")]
    n = max(len(recs), 1)
    fig, axs = plt.subplots(n, 1, figsize=(10, 1.9 * n + 0.5), squeeze=False)
    for ax, r in zip(axs[:, 0], recs):
        s = r["series"]
        ax.plot(s["t"], s["yaw_rate"], color="0.45", lw=0.9, label="gyro")
        for m, st in (("B_eff", dict(color="tab:blue", ls="--", lw=1.0)), ("FMU calibrated", dict(color="tab:red", lw=1.2))):
            if m in s:
                ax.plot(s["t"], s[m], label=f"{m} (RMSE {_score(r, m, 'rmse_yaw_rate'):.3f})", **st)
        ax.set_title(f"{r['run']} left out ({r.get('status', '')})", fontsize=8)
        ax.set_ylabel("yaw rate [rad/s]", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


CSS = ("body{font-family:sans-serif;max-width:1240px;margin:0 auto;padding:0 12px}table{border-collapse:collapse;"
       "margin:4px 0 10px 0}td,th{border:1px solid #ccc;padding:3px 5px;font-size:12px}th{background:#f4f4f4}"
       "td.num{text-align:right;white-space:nowrap}.ok{color:#070;font-weight:bold}.FAIL{color:#b00;font-weight:bold}"
       ".warn{color:#8a5a00}img{max-width:100%}pre{white-space:pre-wrap;font-size:11px;background:#f8f8f8}")


def _html(summ, rows, figs, spec_text) -> str:
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>TrackedVehicle cross-validation</title>",
         f"<style>{CSS}</style></head><body><h1>Leave-one-run-out cross-validation</h1>",
         f"<p>Definition {_e(summ['spec'])}, FMU {_e(summ['fmu'])}: {summ['folds_done']} of {summ['folds_planned']} "
         f"folds{' (<span class=FAIL>interrupted</span>)' if summ['interrupted'] else ''} on {_e(summ['where'])}, "
         f"{summ['wall_s']:.0f} s. Each fold calibrates on every other run (the definition's settings) and scores "
         "the left-out run against B_eff and the three-term current regression fitted on the same training runs. "
         "<a href='summary.json'>summary.json</a>, <a href='folds.csv'>folds.csv</a>, "
         "<a href='table.md'>table.md</a>.</p><h2>Medians over the left-out runs</h2>",
         "<pre>" + _e(table_markdown(summ)) + "</pre>",
         f"<p><img src='{_e(figs['ratios'])}' alt='RMSE ratios per fold'></p><h2>Folds</h2><table><tr><th>#</th>"
         "<th>terrain</th><th>left out</th><th>training runs</th><th>status</th><th>yaw-rate RMSE FMU / B_eff</th>"
         "<th>ratio</th><th>current RMSE FMU / regression</th><th>ratio</th><th>parameters</th><th>wall [s]</th></tr>"]
    for r in rows:
        cls = "ok" if r["status"] == "converged" else ("warn" if r["status"].startswith("identified") else "FAIL")
        h.append(f"<tr><td>{r['fold'] + 1}</td><td>{_e(r['terrain'])}</td><td>{_e(r['run'])}</td>"
                 f"<td class='num'>{r['training']}</td><td class='{cls}'>{_e(r['status'])}"
                 f"{'<br>' + _e(r['error']) if r['error'] else ''}</td>"
                 f"<td class='num'>{_f(r['yaw_FMU'])} / {_f(r['yaw_B_eff'])}</td><td class='num'>{_f(r['yaw_ratio'], 3)}</td>"
                 f"<td class='num'>{_f(r['current_FMU'])} / {_f(r['current_regression'])}</td>"
                 f"<td class='num'>{_f(r['current_ratio'], 3)}</td><td>{_e(r['parameters'])}</td>"
                 f"<td class='num'>{_f(r['wall_s'], 3)}</td></tr>")
    h.append("</table>")
    for t, fig in figs["traces"].items():
        h.append(f"<h3>{_e(t)}: the left-out runs</h3><p><img src='{_e(quote(fig))}' alt='left-out runs of {_e(t)}'></p>")
    h.append("<h2>Definition</h2><pre>" + _e(spec_text) + "</pre></body></html>")
    return "\n".join(h)


def write_crossval(out, inputs, base, folds, records, summ, write_folder) -> None:
    rows = fold_rows(records)
    terrains = list(summ["terrains"])

    def fill(tmp: Path):
        figs = {"ratios": "ratios.png", "traces": {}}
        plot_ratios(tmp / figs["ratios"], rows, terrains)
        for t in terrains:
            figs["traces"][t] = f"left_out_{file_stem(t)}.png"
            plot_traces(tmp / figs["traces"][t], [r for r in records if r["terrain"] == t])
        buf = io.StringIO()
        w = csv.writer(buf)
        keys = [k for k in rows[0] if k != "parameters"] + ["parameters"]
        w.writerow(keys)
        for r in rows:
            w.writerow([r[k] for k in keys])
        (tmp / "folds.csv").write_text(buf.getvalue(), encoding="utf-8")
        (tmp / "table.md").write_text(table_markdown(summ), encoding="utf-8")
        doc = {"format": FORMAT, **summ, "folds": [{k: v for k, v in r.items() if k != "series"} for r in records]}
        (tmp / "summary.json").write_text(json.dumps(_clean(doc), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "report.html").write_text(_html(summ, rows, figs, base.spec.text), encoding="utf-8")

    write_folder(out, "crossval", fill, inputs)


def combined(dirs) -> dict:
    """The per-terrain and overall medians of several crossval folders (``DIR/summary.json``
    each): their folds pooled (:func:`medians` over all of them)."""
    folds, terrains = [], {}
    for d in dirs:
        s = json.loads((Path(d) / "summary.json").read_text())
        folds += s["folds"]
        for t in s["terrains"]:
            terrains.setdefault(t, []).extend(f for f in s["folds"] if f.get("terrain") == t)
    return {"terrains": {t: medians(fs) for t, fs in terrains.items()}, "overall": medians(folds)}


def folders(folder) -> list:
    """The crossval folders under ``folder`` (each with a summary.json of this format), sorted."""
    out = []
    for p in sorted(Path(folder).glob("*/summary.json")):
        try:
            if json.loads(p.read_text()).get("format") == FORMAT:
                out.append(p.parent)
        except (OSError, ValueError):
            continue
    return out
