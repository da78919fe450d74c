"""Table-3-style table, Figure-4-style plots, JSON summary and report.html.

:func:`write_report` writes everything into a temporary folder next to ``out`` and
moves it into place only when all of it has been written, so a failure never leaves
a partial report over a good one.  It replaces only a previous report of the same
command (marked by the file :data:`MARKER`), never an input or a folder holding one
(:func:`check_out`; :func:`write_folder` gives other commands the same guard).
"""
from __future__ import annotations

import csv
import html
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import OutputError
from .metrics import UNITS

COLUMNS = [  # (metric key, header)
    ("rmse_Y", "RMSE Y, Eq. (17) [m]"), ("rmse_X", "RMSE X [m]"), ("rmse_pos", "RMSE pos [m]"),
    ("rmse_psi", "RMSE psi [rad]"), ("final_error", "final err [m]"), ("max_lateral", "max abs(dY) [m]"),
    ("cross_track_rms", "cross-track RMS [m]"), ("rmse_yaw_rate", "RMSE yaw rate [rad/s]"),
    ("rmse_ax", "RMSE ax [m/s^2]"), ("rmse_ay", "RMSE ay [m/s^2]"),
]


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


def rows(comparisons) -> list[dict]:
    out = []
    for c in comparisons:
        e = c.experiment
        row = {"experiment": e.name, "manoeuvre": e.manoeuvre, "provenance": e.provenance["kind"],
               "trajectory from": e.trajectory}
        for k, _ in COLUMNS:
            row[k] = c.metrics.get(k)
        row["paper rmse_Y [m]"] = e.paper_reference.get("rmse_Y")
        row["thresholds"] = "; ".join(f"{k} ≤ {v:g}" for k, v in e.thresholds.items()) or "–"
        row["status"] = status(c)
        out.append(row)
    return out


def table_markdown(comparisons) -> str:
    rs = rows(comparisons)
    used = [(k, h) for k, h in COLUMNS if any(r[k] is not None for r in rs)]
    heads = ["Experiment", "Manoeuvre", "Data", "Trajectory"] + [h for _, h in used] + \
            ["Paper Table 3 [m]", "Thresholds", "Status"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rs:
        cells = [r["experiment"], r["manoeuvre"], r["provenance"], r["trajectory from"]] + \
                [_fmt(r[k]) for k, _ in used] + [_fmt(r["paper rmse_Y [m]"]), r["thresholds"], r["status"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table3_markdown(comparisons) -> str:
    """The paper's Table 3 layout: path and Eq. (17) lateral RMSE, with the paper's value."""
    lines = ["| Path | Data | RMSE Y, Eq. (17) [m] | Paper Table 3 [m] | Threshold [m] | Status |",
             "|---|---|---|---|---|---|"]
    for r in rows(comparisons):
        c = next(x for x in comparisons if x.experiment.name == r["experiment"])
        thr = c.experiment.thresholds.get("rmse_Y")
        lines.append(f"| {r['experiment']} ({r['manoeuvre']}) | {r['provenance']} | {_fmt(r['rmse_Y'])} | "
                     f"{_fmt(r['paper rmse_Y [m]'])} | {_fmt(thr)} | {r['status']} |")
    return "\n".join(lines) + "\n"


def write_table_csv(path, comparisons):
    rs = rows(comparisons)
    keys = list(rs[0].keys()) if rs else []
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        for r in rs:
            w.writerow({k: ("" if v is None else (repr(v) if isinstance(v, float) else v)) for k, v in r.items()})


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_xy(path, c):
    """Figure-4 style: Y against X, measured and model."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    m = c.measured
    if "X" in m:
        label = "measured (IMU, %s)" % c.experiment.reconstruction.method if c.experiment.trajectory == "imu" \
            else "measured (pose)"
        ax.plot(m["X"], m["Y"], "-", color="tab:red", label=label)
    if "truth_X" in m:
        ax.plot(m["truth_X"], m["truth_Y"], ":", color="k", lw=1, label="true path (synthetic)")
    ax.plot(c.model["X"], c.model["Y"], "--", color="tab:blue", label="model (FMU)")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title(f"{c.experiment.name} ({c.experiment.manoeuvre})")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_time(path, c):
    """X, Y, psi against time (trajectory experiments) or yaw rate, ax, ay (IMU signals)."""
    plt = _plt()
    m = c.measured
    panels = []
    if "X" in m:
        panels += [("X", "X [m]", m["X"], c.t, c.model["X"]), ("Y", "Y [m]", m["Y"], c.t, c.model["Y"])]
        panels.append(("psi", "psi [rad]", m.get("psi"), c.t, c.model["psi"]))
    if "model_imu" in m:
        mi = m["model_imu"]
        if m.get("gz") is not None:
            panels.append(("yaw_rate", "yaw rate [rad/s]", m["gz"], m["imu_t"], mi["yaw_rate"]))
        panels += [("ax", "ax [m/s²]", m["ax"], m["imu_t"], mi["ax"]),
                   ("ay", "ay [m/s²]", m["ay"], m["imu_t"], mi["ay"])]
    fig, axs = plt.subplots(len(panels), 1, figsize=(7, 1.9 * len(panels)), sharex=True, squeeze=False)
    for a, (key, lab, meas, t, mod) in zip(axs[:, 0], panels):
        if meas is not None:
            tm = m["imu_t"] if key in ("yaw_rate", "ax", "ay") else c.t
            a.plot(tm, meas, "-", color="tab:red", lw=0.8, label="measured")
        a.plot(t, mod, "--", color="tab:blue", lw=1.2, label="model")
        a.set_ylabel(lab)
        a.grid(True, alpha=0.3)
    axs[0, 0].legend(loc="best", fontsize=8)
    axs[-1, 0].set_xlabel("t [s]")
    axs[0, 0].set_title(c.experiment.name)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def summary(comparisons, fmu=None) -> dict:
    exps = []
    for c in comparisons:
        e = c.experiment
        exps.append({
            "name": e.name, "manoeuvre": e.manoeuvre, "metadata": str(e.meta_path),
            "provenance": e.provenance, "trajectory": e.trajectory,
            "vehicle_parameters": e.parameters, "n_samples": int(len(c.t)),
            "metrics": c.metrics, "metric_units": {k: UNITS[k] for k in c.metrics},
            "thresholds": e.thresholds, "gate": e.gate, "status": status(c),
            "violations": c.violations, "measurement_vs_truth": c.truth_error,
            "paper_reference": e.paper_reference,
            "stationary_window": list(c.reconstruction.stationary) if c.reconstruction else None,
            "end_rest_window": list(c.reconstruction.end_rest) if c.reconstruction and c.reconstruction.end_rest else None,
            "figures": {"xy": f"{e.name}_xy.png" if "X" in c.measured else None,
                        "time": f"{e.name}_time.png"},
        })
    failed = [x["name"] for x in exps if x["status"] == "FAIL"]
    return {"format": "tvharness-report/1", "fmu": str(fmu) if fmu else None,
            "passed": not failed, "failed": failed, "experiments": exps}


def _html(comparisons, summ) -> str:
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>TrackedVehicle validation</title>",
         "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}.FAIL{color:#b00;font-weight:bold}</style>",
         "</head><body><h1>TrackedVehicle FMU validation</h1>",
         f"<p>FMU: {html.escape(str(summ['fmu']))}. Overall: <b>{'PASS' if summ['passed'] else 'FAIL'}</b>. "
         "Files: <a href='table.md'>table.md</a>, <a href='table.csv'>table.csv</a>, "
         "<a href='summary.json'>summary.json</a>.</p><h2>Table 3 style</h2><table>"]
    rs = rows(comparisons)
    keys = ["experiment", "manoeuvre", "provenance", "trajectory from"] + [k for k, _ in COLUMNS] + \
           ["paper rmse_Y [m]", "thresholds", "status"]
    h.append("<tr>" + "".join(f"<th>{html.escape(k)}</th>" for k in keys) + "</tr>")
    for r in rs:
        h.append("<tr>" + "".join(
            f"<td class='{html.escape(str(r[k]))}'>{html.escape(_fmt(r[k]) if isinstance(r[k], float) or r[k] is None else str(r[k]))}</td>"
            for k in keys) + "</tr>")
    h.append("</table>")
    for c, x in zip(comparisons, summ["experiments"]):
        e = c.experiment
        h.append(f"<h2 id='{html.escape(e.name)}'>{html.escape(e.name)}</h2><p>{html.escape(e.description)}</p>")
        h.append(f"<p>Provenance: {html.escape(json.dumps(e.provenance))}</p>")
        if c.violations:
            h.append("<p class='FAIL'>" + "; ".join(
                f"{v['metric']} = {v['value']} &gt; {v['threshold']}" for v in c.violations) + "</p>")
        for key in ("xy", "time"):
            if x["figures"][key]:
                h.append(f"<a href='{x['figures'][key]}'><img src='{x['figures'][key]}' style='max-width:540px'></a>")
    h.append("</body></html>")
    return "\n".join(h)


#: the file that marks a folder as a command's own output (JSON: format, command, files)
MARKER = ".tvharness-output"
MARKER_FORMAT = "tvharness-output/1"


def _resolve(path, what="--out") -> Path:
    try:
        return Path(path).expanduser().resolve()
    except (OSError, RuntimeError) as e:  # RuntimeError: a symlink loop (Python < 3.13)
        raise OutputError(f"{what} {path}: cannot resolve the path ({e})") from None


def _marker(folder: Path) -> dict | None:
    try:
        m = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or m.get("format") != MARKER_FORMAT or not isinstance(m.get("command"), str) \
            or not isinstance(m.get("files"), list):
        return None
    return m


def _legacy_marker(folder: Path) -> dict | None:
    """A report written before the marker existed: summary.json says tvharness-report/1
    and every file in the folder is one the report writes (nothing else is replaced)."""
    try:
        summ = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        figures = [f for e in summ["experiments"] for f in e["figures"].values() if f]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if not isinstance(summ, dict) or summ.get("format") != "tvharness-report/1":
        return None
    files = ["table.md", "table.csv", "summary.json", "report.html"] + [str(f) for f in figures]
    return {"format": MARKER_FORMAT, "command": None, "files": files}


def check_out(out, command: str, inputs=()) -> Path:
    """The resolved ``out`` if ``command`` may (re)place it; else :class:`OutputError`.

    Refused: the current folder or one of its parents; any input (file or folder) of
    the command, a folder containing one, or an ancestor of one; an existing path that
    is not a folder; an existing non-empty folder without this command's marker
    (:data:`MARKER`, written into every report), or with files the command did not
    write.  Nothing but a previous output of the same command is ever replaced.
    """
    if not str(out).strip():
        raise OutputError("--out is empty: give the report folder, e.g. --out out/report")
    res = _resolve(out)
    cwd = _resolve(Path.cwd(), "the current folder")
    if res == cwd or res in cwd.parents:
        raise OutputError(f"--out {out}: is the current folder{'' if res == cwd else ' or one of its parents'}, "
                          "which the report would replace as a whole; give a folder of its own, "
                          "e.g. --out out/report")
    for p in inputs:
        # as given (a symlinked folder) and resolved (the real file)
        for rp in {Path(os.path.abspath(p)), _resolve(p, "input")}:
            for r in {Path(os.path.abspath(out)), res}:
                if r == rp or r in rp.parents:
                    how = "is" if r == rp else "contains"
                    raise OutputError(f"--out {out}: {how} the input {p}, and the report folder is "
                                      "replaced as a whole; write the report somewhere else")
    if res.is_symlink() or (res.exists() and not res.is_dir()):
        raise OutputError(f"--out {out}: exists and is not a folder; refusing to replace it")
    if res.is_dir():
        try:
            entries = sorted(q.name for q in res.iterdir())
        except OSError as e:
            raise OutputError(f"--out {out}: cannot read the existing folder: {e.strerror}") from None
        if entries:
            m = _marker(res)
            if m is None and command in ("validate", "borealtc"):
                m = _legacy_marker(res)
                if m is not None:
                    m["command"] = command
            if m is None:
                raise OutputError(f"--out {out}: the folder exists and is not a previous report of "
                                  f"'tvharness {command}' (it has no {MARKER}); refusing to replace it: "
                                  "choose a new folder, or remove this one yourself")
            if m["command"] != command:
                raise OutputError(f"--out {out}: is a report of 'tvharness {m['command']}', not of "
                                  f"'tvharness {command}'; refusing to replace it")
            foreign = [e for e in entries if e != MARKER and e not in m["files"]]
            if foreign:
                shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
                raise OutputError(f"--out {out}: holds files that 'tvharness {command}' did not write "
                                  f"({shown}); refusing to replace the folder: move them first")
    return res


def write_folder(out, command: str, fill, inputs=()) -> Path:
    """Write a command's output folder atomically and safely.

    ``out`` is checked with :func:`check_out`; ``fill(tmp)`` writes the files into a
    temporary folder next to it; the marker is added and the folder moved into place
    (the previous output, if any, is moved aside and deleted only after the new one is
    in place; on any failure the previous output stays as it was).  An operating-system
    error while writing is an :class:`OutputError` naming the folder.
    """
    res = check_out(out, command, inputs)
    try:
        res.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{res.name}.tmp-", dir=res.parent))
    except OSError as e:
        raise OutputError(f"--out {out}: cannot create the report folder in {res.parent}: "
                          f"{e.strerror or e}") from None
    old = None
    try:
        fill(tmp)
        files = sorted(q.name for q in tmp.iterdir())
        (tmp / MARKER).write_text(json.dumps({"format": MARKER_FORMAT, "command": command, "files": files},
                                             indent=1) + "\n")
        check_out(out, command, inputs)  # again: something may have appeared meanwhile
        if res.exists():
            old = res.parent / f".{res.name}.old-{os.getpid()}"
            os.replace(res, old)
        try:
            os.replace(tmp, res)
        except BaseException:
            if old is not None:
                os.replace(old, res)
                old = None
            raise
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(f"--out {out}: cannot write the report: {e.strerror or e}"
                          + (f" ({e.filename})" if getattr(e, "filename", None) else "")) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return res


def write_report(out, comparisons, fmu=None, command: str = "validate", inputs=()) -> dict:
    """Write the whole report to ``out`` atomically (see :func:`write_folder`: only a
    previous report of the same ``command`` is ever replaced, never one of ``inputs``);
    returns the summary dict."""
    summ = summary(comparisons, fmu)

    def fill(tmp: Path):
        (tmp / "table.md").write_text(
            "# Global coordinate error (Table 3 style)\n\n" + table3_markdown(comparisons)
            + "\n## All metrics\n\n" + table_markdown(comparisons))
        write_table_csv(tmp / "table.csv", comparisons)
        for c in comparisons:
            if "X" in c.measured:
                plot_xy(tmp / f"{c.experiment.name}_xy.png", c)
            plot_time(tmp / f"{c.experiment.name}_time.png", c)
        (tmp / "summary.json").write_text(json.dumps(summ, indent=2, default=float) + "\n")
        (tmp / "report.html").write_text(_html(comparisons, summ))

    write_folder(out, command, fill, inputs)
    return summ
