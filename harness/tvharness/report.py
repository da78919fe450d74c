"""Table-3-style table, Figure-4-style plots, JSON summary and report.html.

:func:`write_report` writes everything into a temporary folder next to ``out`` and
moves it into place only when all of it has been written, so a failure never leaves
a partial report over a good one.  It replaces only a previous report of the same
command (marked by the file :data:`MARKER`), never an input or a folder holding one
(:func:`check_out`; :func:`write_folder` gives other commands the same guard).

report.html fits a 1280-px-wide page (the status column comes second and every
column wraps); every header carries its unit; everything taken from the experiment
files is HTML-escaped, and file names come from the sanitised experiment name
(``Experiment.file_stem``).  The plots are scaled to the measurement: where the
model goes beyond the measured range, its samples are marked at the axis edge with
their peak value, and each panel's legend gives the RMSE of that signal.
"""
from __future__ import annotations

import csv
import html
import math
from pathlib import Path
from urllib.parse import quote

import numpy as np

from . import textio
from .baselines import METRIC_UNITS as BASELINE_UNITS, METRICS as BASELINE_METRICS
from .metrics import UNITS, heading_error_unwrapped
from .outdir import MARKER, MARKER_FORMAT, check_out, write_folder  # noqa: F401 (check_out: the API)

COLUMNS = [  # (metric key, header)
    ("rmse_Y", "RMSE Y, Eq. (17) [m]"), ("rmse_X", "RMSE X [m]"), ("rmse_pos", "RMSE pos [m]"),
    ("rmse_psi", "RMSE psi, wrapped [rad]"), ("rmse_psi_unwrapped", "RMSE psi, unwrapped [rad]"),
    ("final_error", "final err [m]"), ("max_lateral", "max abs(dY) [m]"),
    ("cross_track_rms", "cross-track RMS [m]"), ("rmse_yaw_rate", "RMSE yaw rate [rad/s], at the IMU samples"),
    ("rmse_ax", "RMSE ax [m/s^2], at the IMU samples"), ("rmse_ay", "RMSE ay [m/s^2], at the IMU samples"),
]
PAPER = "paper Table 3 RMSE Y [m]"
THRESHOLDS = "thresholds (metric ≤ value [unit])"


def _fmt(v):
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def status(c) -> str:
    if not c.experiment.gate:
        return "over (report only)" if c.violations else "report only"
    if not c.experiment.thresholds:
        return "no thresholds"
    return "pass" if c.passed else "FAIL"


def _thresholds_text(e) -> str:
    return "; ".join(f"{k} ≤ {v:g} {UNITS.get(k, '')}".rstrip() for k, v in e.thresholds.items()) or "–"


def rows(comparisons) -> list[dict]:
    out = []
    for c in comparisons:
        e = c.experiment
        row = {"experiment": e.name, "status": status(c), "manoeuvre": e.manoeuvre,
               "provenance": e.provenance["kind"], "trajectory from": e.trajectory}
        for k, _ in COLUMNS:
            row[k] = c.metrics.get(k)
        row[PAPER] = e.paper_reference.get("rmse_Y")
        row[THRESHOLDS] = _thresholds_text(e)
        out.append(row)
    return out


def _used(rs):
    return [(k, h) for k, h in COLUMNS if any(r[k] is not None for r in rs)]


def _extra_columns(rs) -> list[str]:
    """The paper's Table 3 column and the thresholds' column, each only when some
    experiment has a value for it (no column of dashes)."""
    return [k for k in (PAPER, THRESHOLDS) if any(r[k] not in (None, "–") for r in rs)]


def overall(comparisons) -> str:
    """``FAIL`` (a gated experiment over a threshold), ``pass`` (every gated experiment
    within its thresholds) or ``report only`` (nothing gated: real runs without a pose,
    ``--no-gate``): never a pass that no gate decided."""
    st = [status(c) for c in comparisons]
    return "FAIL" if "FAIL" in st else ("pass" if "pass" in st else "report only")


def overall_text(comparisons) -> str:
    """:func:`overall` with the counts behind it, for the report's first line."""
    st = [status(c) for c in comparisons]
    n_gated = st.count("pass") + st.count("FAIL")
    n_report = len(st) - n_gated
    o = overall(comparisons)
    if o == "report only":
        return f"report only (no experiment is gated: {len(st)} report-only)"
    detail = f"{st.count('pass')} of {n_gated} gated experiment(s) within their thresholds"
    return f"{o.upper()} ({detail}" + (f"; {n_report} report-only" if n_report else "") + ")"


def _md(text) -> str:
    """A markdown table cell: no pipe, no line break."""
    return str(text).replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def table_markdown(comparisons) -> str:
    rs = rows(comparisons)
    used = _used(rs)
    extra = _extra_columns(rs)
    names = {PAPER: "Paper Table 3 RMSE Y [m]", THRESHOLDS: "Thresholds [unit of each metric]"}
    heads = ["Experiment", "Status", "Manoeuvre", "Data", "Trajectory"] + [h for _, h in used] + \
            [names[k] for k in extra]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rs:
        cells = [r["experiment"], r["status"], r["manoeuvre"], r["provenance"], r["trajectory from"]] + \
                [_fmt(r[k]) for k, _ in used] + [_fmt(r[k]) if k == PAPER else r[k] for k in extra]
        lines.append("| " + " | ".join(_md(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def table3_markdown(comparisons) -> str:
    """The paper's Table 3 layout: path and Eq. (17) lateral RMSE, with the paper's value where
    some experiment has one; only the experiments with a trajectory (an RMSE Y): "" when none."""
    pairs = [(c, r) for c, r in zip(comparisons, rows(comparisons)) if r["rmse_Y"] is not None]
    if not pairs:
        return ""
    paper = any(r[PAPER] is not None for _, r in pairs)
    thr = any("rmse_Y" in c.experiment.thresholds for c, _ in pairs)
    heads = ["Path", "Data", "RMSE Y, Eq. (17) [m]"] + (["Paper Table 3 [m]"] if paper else []) + \
            (["Threshold [m]"] if thr else []) + ["Status"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for c, r in pairs:
        cells = [f"{r['experiment']} ({r['manoeuvre']})", r["provenance"], _fmt(r["rmse_Y"])] + \
                ([_fmt(r[PAPER])] if paper else []) + ([_fmt(c.experiment.thresholds.get("rmse_Y"))] if thr else []) + \
                [r["status"]]
        lines.append("| " + " | ".join(_md(x) for x in cells) + " |")
    return "\n".join(lines) + "\n"


def write_table_csv(path, comparisons):
    """One row per experiment; metric columns named ``<metric> [<unit>]``."""
    rs = rows(comparisons)
    head = {k: (f"{k} [{UNITS[k]}]" if k in UNITS else k) for k in (rs[0].keys() if rs else [])}
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(head.values()), lineterminator="\n")
        w.writeheader()
        for r in rs:
            w.writerow({head[k]: ("" if v is None else (repr(v) if isinstance(v, float) else v))
                        for k, v in r.items()})


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _rmse_label(c, keys, unit) -> str:
    vals = [(lab, c.metrics.get(k)) for k, lab in keys if c.metrics.get(k) is not None]
    if not vals:
        return ""
    return " (RMSE " + ", ".join(f"{lab}{v:.3g} {unit}" for lab, v in vals) + ")"


def scale_to_measurement(ax, meas, t_model, model, unit: str, margin=0.5):
    """Y limits from the measured values (``meas``: arrays); the model may widen them by
    up to ``margin`` of the measured span.  Model samples beyond the limits are marked
    at the axis edge (triangles) and their peak written in the panel.  Returns the
    number of model samples beyond the axis."""
    vals = np.concatenate([np.asarray(m, float).ravel() for m in meas if m is not None])
    vals = vals[np.isfinite(vals)]
    mod = np.asarray(model, float)
    if vals.size == 0:
        return 0
    lo, hi = float(vals.min()), float(vals.max())
    span = max(hi - lo, 1e-3 * max(abs(lo), abs(hi)), 1e-9)
    finite = mod[np.isfinite(mod)]
    mlo = float(finite.min()) if finite.size else lo
    mhi = float(finite.max()) if finite.size else hi
    top, bottom = hi + 0.1 * span, lo - 0.1 * span
    top = max(top, min(mhi, hi + margin * span) + 0.05 * span) if mhi > hi else top
    bottom = min(bottom, max(mlo, lo - margin * span) - 0.05 * span) if mlo < lo else bottom
    ax.set_ylim(bottom, top)
    up, down = mod > top, mod < bottom
    n = int(np.count_nonzero(up) + np.count_nonzero(down))
    if n:
        t_model = np.asarray(t_model, float)
        kw = dict(ls="none", ms=5, color="tab:blue", clip_on=False, zorder=5)
        if up.any():
            ax.plot(t_model[up], np.full(int(up.sum()), top), marker=6, **kw)   # caret up at the top edge
        if down.any():
            ax.plot(t_model[down], np.full(int(down.sum()), bottom), marker=7, **kw)
        peaks = []
        if up.any():
            peaks.append(f"up to {mhi:+.3g}")
        if down.any():
            peaks.append(f"down to {mlo:+.3g}")
        ax.text(0.01, 0.97, f"model beyond the axis at {n} sample{'s' if n > 1 else ''} "
                            f"({', '.join(peaks)} {unit}): ▲▼",
                transform=ax.transAxes, va="top", ha="left", fontsize=7, color="tab:blue",
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="tab:blue", alpha=0.85))
    return n


def plot_xy(path, c):
    """Figure-4 style: Y against X, measured and model, scaled to the measured path
    (the model may widen it by half its extent; beyond that, marked)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    m = c.measured
    if "X" in m:
        label = "measured (IMU, %s)" % c.experiment.reconstruction.method if c.experiment.trajectory == "imu" \
            else "measured (pose)"
        ax.plot(m["X"], m["Y"], "-", color="tab:red", label=label)
    if "truth_X" in m:
        ax.plot(m["truth_X"], m["truth_Y"], ":", color="k", lw=1, label="true path (synthetic)")
    ax.plot(c.model["X"], c.model["Y"], "--", color="tab:blue",
            label="model (FMU)" + _rmse_label(c, [("rmse_Y", "Y "), ("rmse_pos", "pos ")], "m"))
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title(f"{c.experiment.name} ({c.experiment.manoeuvre})", fontsize=10)
    ax.grid(True, alpha=0.3)
    if "X" in m:
        limits = []
        for key in ("X", "Y"):
            vals = np.asarray(m[key], float)
            if "truth_" + key in m:
                vals = np.concatenate([vals, np.asarray(m["truth_" + key], float)])
            lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
            limits.append((lo, hi))
        ext = max(max(h - l for l, h in limits), 0.05)
        box = [(l - 0.5 * ext, h + 0.5 * ext) for l, h in limits]
        mx, my = np.asarray(c.model["X"], float), np.asarray(c.model["Y"], float)
        out = (mx < box[0][0]) | (mx > box[0][1]) | (my < box[1][0]) | (my > box[1][1])
        if out.any():
            pad = 0.1 * ext
            ax.set_xlim(limits[0][0] - pad, limits[0][1] + pad)
            ax.set_ylim(limits[1][0] - pad, limits[1][1] + pad)
            k = int(np.argmax(out))
            ax.text(0.01, 0.01, f"the model leaves the measured area at t = {c.t[k]:.3g} s and reaches "
                                f"X {np.nanmin(mx):+.3g}..{np.nanmax(mx):+.3g}, Y {np.nanmin(my):+.3g}.."
                                f"{np.nanmax(my):+.3g} m", transform=ax.transAxes, fontsize=7, color="tab:blue",
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="tab:blue", alpha=0.85))
            ax.set_aspect("equal", adjustable="box")
        else:
            ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.axis("equal")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_time(path, c):
    """X, Y, psi against time (trajectory experiments) and yaw rate, ax, ay (IMU
    signals); each panel scaled to the measurement, its RMSE in the legend."""
    plt = _plt()
    m = c.measured
    panels = []  # (label, unit, measured, t of measured, t of model, model, metric keys)
    if "X" in m:
        panels += [("X", "m", m["X"], c.t, c.t, c.model["X"], [("rmse_X", "")]),
                   ("Y", "m", m["Y"], c.t, c.t, c.model["Y"], [("rmse_Y", "")])]
        psi_m = m.get("psi")
        if psi_m is not None:
            # unwrapped, on the model's turn at the start: a wrapped log would jump by 2 pi
            psi_m = c.model["psi"] + heading_error_unwrapped(psi_m, c.model["psi"])
        panels.append(("psi", "rad", psi_m, c.t, c.t, c.model["psi"],
                       [("rmse_psi", "wrapped "), ("rmse_psi_unwrapped", "unwrapped ")]))
    if "model_imu" in m:
        mi = m["model_imu"]
        if m.get("gz") is not None:
            panels.append(("yaw rate", "rad/s", m["gz"], m["imu_t"], m["imu_t"], mi["yaw_rate"],
                           [("rmse_yaw_rate", "")]))
        panels += [("ax", "m/s²", m["ax"], m["imu_t"], m["imu_t"], mi["ax"], [("rmse_ax", "")]),
                   ("ay", "m/s²", m["ay"], m["imu_t"], m["imu_t"], mi["ay"], [("rmse_ay", "")])]
    fig, axs = plt.subplots(len(panels), 1, figsize=(7, 1.9 * len(panels)), sharex=True, squeeze=False)
    for a, (lab, unit, meas, tm, t, mod, keys) in zip(axs[:, 0], panels):
        if meas is not None:
            a.plot(tm, meas, "-", color="tab:red", lw=0.8, label="measured")
        a.plot(t, mod, "--", color="tab:blue", lw=1.2, label="model" + _rmse_label(c, keys, unit))
        if meas is not None:
            scale_to_measurement(a, [meas], t, mod, unit)
        a.set_ylabel(f"{lab} [{unit}]")
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=7)
    axs[-1, 0].set_xlabel("t [s]")
    axs[0, 0].set_title(c.experiment.name, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figures(c) -> dict:
    stem = c.experiment.file_stem
    return {"xy": f"{stem}_xy.png" if "X" in c.measured else None, "time": f"{stem}_time.png"}


#: what a null value of summary.json says (strict JSON has no NaN or Infinity)
NULL_MEANS = "a null number is a metric without a value: no data for it (NaN) or infinite"


def summary(comparisons, fmu=None, skipped=()) -> dict:
    exps = []
    for c in comparisons:
        e = c.experiment
        exps.append({
            "name": e.name, "file_stem": e.file_stem, "manoeuvre": e.manoeuvre, "metadata": str(e.meta_path),
            "provenance": e.provenance, "trajectory": e.trajectory,
            "vehicle_parameters": e.parameters, "vehicle_parameter_units": e.parameter_units,
            "parameters_checked_against": e.checked_against, "n_samples": int(len(c.t)),
            "metrics": c.metrics, "metric_units": {k: UNITS[k] for k in c.metrics},
            "thresholds": e.thresholds, "gate": e.gate, "status": status(c),
            "violations": c.violations, "measurement_vs_truth": c.truth_error,
            "paper_reference": e.paper_reference, "warnings": list(c.warnings),
            "stationary_window": list(c.reconstruction.stationary) if c.reconstruction else None,
            "end_rest_window": list(c.reconstruction.end_rest) if c.reconstruction and c.reconstruction.end_rest else None,
            "figures": figures(c),
            **c.extra,
        })
    failed = [x["name"] for x in exps if x["status"] == "FAIL"]
    return {"format": "tvharness-report/1", "null": NULL_MEANS, "fmu": str(fmu) if fmu else None,
            "passed": not failed, "overall": overall(comparisons), "failed": failed, "skipped_files": list(skipped),
            "experiments": exps}


# --------------------------------------------------------------------------- report.html
CSS = """
body{font-family:sans-serif;max-width:1240px;margin:0 auto;padding:0 12px;box-sizing:border-box}
table{border-collapse:collapse;max-width:100%}
td,th{border:1px solid #ccc;padding:3px 5px;font-size:12px;vertical-align:top;overflow-wrap:break-word}
th{background:#f4f4f4;font-weight:600}
td.num{text-align:right;white-space:nowrap}td.status{white-space:nowrap}
td.name{overflow-wrap:anywhere;min-width:7em}td.thr{min-width:11em}
td.st-pass{background:#c8f0c8}td.st-FAIL{background:#f8c0c0;color:#900;font-weight:bold}
td.st-report{background:#dcdcf8}td.st-none{background:#eeeeee}
.FAIL{color:#b00;font-weight:bold}.warn{color:#8a5a00}
table.kv th{text-align:left;white-space:nowrap}
img.fig{max-width:49%;height:auto;vertical-align:top}
"""
STATUS_CLASS = {"pass": "st-pass", "FAIL": "st-FAIL", "report only": "st-report",
                "over (report only)": "st-report", "no thresholds": "st-none"}


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _flatten(d, prefix="") -> list[tuple[str, str]]:
    """(dotted key, readable value) for a nested provenance dict."""
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flatten(v, key + ".") if v else [(key, "–")]
        elif isinstance(v, (list, tuple)):
            out.append((key, ", ".join(_fmt(x) if isinstance(x, float) else str(x) for x in v)))
        else:
            out.append((key, _fmt(v) if isinstance(v, float) else str(v)))
    return out


def _kv_table(pairs) -> str:
    return "<table class='kv'>" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in pairs) + \
        "</table>"


def _html(comparisons, summ) -> str:
    rs = rows(comparisons)
    used = _used(rs)
    h = ["<!doctype html><html><head><meta charset='utf-8'>"
         "<meta name='viewport' content='width=device-width, initial-scale=1'>"
         "<title>TrackedVehicle validation</title>", f"<style>{CSS}</style>",
         "</head><body><h1>TrackedVehicle FMU validation</h1>",
         f"<p>FMU: {_e(summ['fmu'])}. Overall: <b>{_e(overall_text(comparisons))}</b>. "
         "Files: <a href='table.md'>table.md</a>, <a href='table.csv'>table.csv</a>, "
         "<a href='summary.json'>summary.json</a>.</p>"]
    if summ.get("skipped_files"):
        h.append("<p class='warn'>Skipped files:</p><ul class='warn'>" +
                 "".join(f"<li>{_e(s)}</li>" for s in summ["skipped_files"]) + "</ul>")
    h.append("<h2>Metrics (Table 3 style)</h2><table id='metrics'>")
    extra = _extra_columns(rs)
    heads = ["experiment", "status", "manoeuvre", "data", "trajectory from"] + [hd for _, hd in used] + extra
    h.append("<tr>" + "".join(f"<th>{_e(k)}</th>" for k in heads) + "</tr>")
    for c, r in zip(comparisons, rs):
        cells = [f"<td class='name'><a href='#{_e(quote(c.experiment.file_stem))}'>{_e(r['experiment'])}</a></td>",
                 f"<td class='status {STATUS_CLASS.get(r['status'], 'st-none')}'>{_e(r['status'])}</td>"]
        cells += [f"<td>{_e(r[k])}</td>" for k in ("manoeuvre", "provenance", "trajectory from")]
        cells += [f"<td class='num'>{_e(_fmt(r[k]))}</td>" for k, _ in used]
        cells += [f"<td class='num'>{_e(_fmt(r[PAPER]))}</td>" if k == PAPER else f"<td class='thr'>{_e(r[k])}</td>"
                  for k in extra]
        h.append("<tr>" + "".join(cells) + "</tr>")
    h.append("</table>")
    for c, x in zip(comparisons, summ["experiments"]):
        e = c.experiment
        h.append(f"<h2 id='{_e(quote(e.file_stem))}'>{_e(e.name)}</h2>")
        if e.description:
            h.append(f"<p>{_e(e.description)}</p>")
        h.append(f"<p>Status: <b>{_e(x['status'])}</b>; thresholds: {_e(_thresholds_text(e))}.</p>")
        if c.violations:
            h.append("<p class='FAIL'>" + "; ".join(
                _e(f"{v['metric']} = {_fmt(v['value'])} > {v['threshold']:g} {UNITS.get(v['metric'], '')}")
                for v in c.violations) + ("" if e.gate else " (report only, not gated)") + "</p>")
        if c.warnings:
            h.append("<ul class='warn'>" + "".join(f"<li>{_e(w)}</li>" for w in c.warnings) + "</ul>")
        h.append("<h3>Provenance</h3>" + _kv_table(_flatten(e.provenance)))
        if e.parameters:
            h.append("<h3>Vehicle parameters</h3>" + _kv_table(
                [(f"{k} [{e.parameter_units[k]}]" if k in e.parameter_units else k,
                  _fmt(v) if isinstance(v, float) else v) for k, v in e.parameters.items()]))
        ta = c.extra.get("time_alignment")
        if ta:
            text = (f"{ta['lag_s']:+.2f} s (cross-correlation {ta['correlation']:.2f})" if ta["identifiable"]
                    else f"not identifiable: {ta.get('reason', '')}")
            h.append(f"<p>Time alignment (tvharness.timing): after the files' time offsets the gyro follows the "
                     f"wheel log by {_e(text)}.</p>")
        if c.extra.get("baselines"):
            h.append(_baselines_html(c.extra["baselines"]))
        if c.truth_error:
            h.append("<h3>Measurement vs the true path (synthetic run)</h3>" + _kv_table(
                [(f"{k} [m]", _fmt(v)) for k, v in c.truth_error.items()]))
        h.append("<p>")
        for key in ("xy", "time"):
            f = x["figures"][key]
            if f:
                h.append(f"<a href='{_e(quote(f))}'><img class='fig' src='{_e(quote(f))}' "
                         f"alt='{_e(key)} plot of {_e(e.name)}'></a>")
        h.append("</p>")
    h.append("</body></html>")
    return "\n".join(h)


def _fmt_nan(v) -> str:
    return "–" if isinstance(v, float) and not math.isfinite(v) else _fmt(v)


def _baselines_html(b: dict) -> str:
    """The side-by-side table of ``validate --baselines`` for one experiment."""
    models = list(b["scores"])
    grid = (f" Scored on a {b['grid_hz']:g}-Hz grid over the logs' common span ({b['grid_points']} points), "
            "not at the IMU samples of the metrics table: the FMU's yaw-rate RMSE differs between the two."
            if "grid_hz" in b else "")
    h = [f"<h3>Against the kinematic baselines</h3><p>{_e(b['note'])}.{_e(grid)}</p><table><tr><th>metric</th>" +
         "".join(f"<th>{_e(m)}</th>" for m in models) + "</tr>"]
    for k in BASELINE_METRICS:
        h.append(f"<tr><td>{_e(k)} [{_e(BASELINE_UNITS[k])}]</td>" +
                 "".join(f"<td class='num'>{_e(_fmt_nan(b['scores'][m][k]))}</td>" for m in models) + "</tr>")
    h.append("</table>")
    return "".join(h)


def write_report(out, comparisons, fmu=None, command: str = "validate", inputs=(), skipped=()) -> dict:
    """Write the whole report to ``out`` atomically (see :func:`write_folder`: only a
    previous report of the same ``command`` is ever replaced, never one of ``inputs``);
    returns the summary dict."""
    summ = summary(comparisons, fmu, skipped)

    def fill(tmp: Path):
        t3 = table3_markdown(comparisons)
        (tmp / "table.md").write_text(
            ("# Global coordinate error (Table 3 style)\n\n" + t3 + "\n## All metrics\n\n" if t3 else
             "# All metrics\n\n") + table_markdown(comparisons), encoding="utf-8")
        write_table_csv(tmp / "table.csv", comparisons)
        for c in comparisons:
            f = figures(c)
            if f["xy"]:
                plot_xy(tmp / f["xy"], c)
            plot_time(tmp / f["time"], c)
        textio.write_json(tmp / "summary.json", summ, indent=2)  # strict: NaN and infinities null
        (tmp / "report.html").write_text(_html(comparisons, summ), encoding="utf-8")

    write_folder(out, command, fill, inputs)
    return summ
