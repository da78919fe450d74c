"""The track report: per path a PNG (the paths driven, lateral error, inputs), one CSV
per run, ``report.md`` and ``report.html`` (tables, targets, QP failures per period) and
``summary.json``."""
from __future__ import annotations

import csv
import html
from pathlib import Path

import numpy as np

from .. import textio

#: the issue's targets (docs/track.md)
TARGET_RMSE_RATIO = 0.5
TARGET_SOLVE_MS = 10.0
#: issue 16 item 7: MPC on the FMU against the same MPC on B_eff kinematics, at 1.0 m/s and above
TARGET_KINEMATIC_RATIO = 0.7
TARGET_KINEMATIC_SPEED = 1.0
COLORS = {"mpc": "tab:blue", "mpc_kin": "tab:green", "pp": "tab:orange"}
#: QP failures listed per run in report.md (all of them are in the CSV)
LIST_FAILURES = 30


def plot_path(file, path, runs) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 5.6))
    ax = fig.add_subplot(1, 2, 1)
    n = int(round(path.length / 0.001)) + 1
    ax.plot(path.xy[:n, 0], path.xy[:n, 1], "-", color="0.6", lw=4, alpha=0.5, label="path")
    for r in runs:
        c = COLORS.get(r.controller, None)
        m = r.metrics()
        ax.plot(r.y[:, 0], r.y[:, 1], "-", color=c, lw=1.3,
                label=f"{r.label}: RMSE {m['rmse_lateral'] * 1e3:.3g} mm, max {m['max_lateral'] * 1e3:.3g} mm")
        for i, (t, xy) in enumerate(r.preds):
            ax.plot(xy[:, 0], xy[:, 1], ".", color=c, ms=2.5, alpha=0.8,
                    label="MPC predictions (every 2 s)" if i == 0 else None)
    x0, y0, _ = path.start_pose()
    ax.plot([x0], [y0], "ko", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title(f"{path.name}: {path.kind}, {path.length:.2f} m at {path.speed:g} m/s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    a2 = fig.add_subplot(2, 2, 2)
    a3 = fig.add_subplot(2, 2, 4, sharex=a2)
    for r in runs:
        c = COLORS.get(r.controller, None)
        a2.plot(r.t, r.e * 1e3, color=c, lw=1, label=r.label)
        a3.plot(r.t, r.w[:, 0], color=c, lw=1, ls="-", label=f"{r.label} omega_L")
        a3.plot(r.t, r.w[:, 1], color=c, lw=1, ls="--", label=f"{r.label} omega_R")
        bad = [k for k, i in enumerate(r.info) if i["fallback"]]
        if bad:
            a2.plot(r.t[bad], r.e[bad] * 1e3, "rx", ms=4, label=f"{r.label}: QP not solved, fallback")
    a2.set_ylabel("lateral error [mm]")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7)
    a3.set_ylabel("track speed [rad/s]")
    a3.set_xlabel("t [s]")
    a3.grid(True, alpha=0.3)
    a3.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(file, dpi=100)
    plt.close(fig)


def write_csv(file, run) -> None:
    with open(file, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", "X", "Y", "psi", "vx", "vy", "yaw_rate", "omega_L", "omega_R", "s", "lateral_error",
                    "t_solve_ms", "t_ref_ms", "t_lin_ms", "t_disc_ms", "t_build_ms", "t_qp_ms", "t_plant_ms",
                    "qp_status", "qp_iter", "sqp_iterations", "linearised_along", "fallback"])
        for k in range(len(run.t)):
            i = run.info[k]
            w.writerow([f"{run.t[k]:.6g}"] + [f"{v:.9g}" for v in run.y[k]] + [f"{v:.9g}" for v in run.w[k]]
                       + [f"{run.s[k]:.9g}", f"{run.e[k]:.9g}"]
                       + [f"{i[n] * 1e3:.4f}" for n in ("t_total", "t_ref", "t_lin", "t_disc", "t_build", "t_qp")]
                       + [f"{run.t_plant[k] * 1e3:.4f}", i["status"], i["iter"], i.get("sqp", 0),
                          ("prediction" if i.get("batched") else "rollout") if "sqp" in i else "",
                          i["fallback"]])


def _row(m) -> list:
    sp = m["split_ms_median"]
    solve = (f"{m['solve_ms_median']:.2f} ({sp['t_ref']:.2f} / {sp['t_lin']:.2f} / {sp['t_disc']:.2f} / "
             f"{sp['t_build']:.2f} / {sp['t_qp']:.2f}); p95 {m['solve_ms_p95']:.2f}, max {m['solve_ms_max']:.2f}"
             if m["controller"].startswith("mpc") else f"{m['solve_ms_median']:.3f}")
    return [m["label"], "yes" if m["finished"] else f"no ({m['progress']:.0%})", f"{m['rmse_lateral'] * 1e3:.3g}",
            f"{m['max_lateral'] * 1e3:.3g}", f"{m['effort_rms']:.3f}", f"{m['steer_rms']:.3f}",
            f"{m['rate_rms']:.3f}", solve, f"{m['plant_ms_median']:.3f}",
            f"{m['qp_failures']}" + (f" ({m['qp_inaccurate']} inaccurate)" if m["qp_inaccurate"] else "")]


HEAD = ["controller", "finished", "lateral RMSE [mm]", "max lateral [mm]", "RMS omega [rad/s]",
        "RMS omega_R - omega_L [rad/s]", "RMS rate [rad/s^2]",
        "solve per step, median [ms] (reference / linearise: FMU calls / discretise / build / QP)", "plant step, median [ms]",
        "QPs not solved"]


def _md_table(rows) -> str:
    out = ["| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def targets(results) -> list:
    """``(text, value, limit, met)`` of the targets that these results can say something about."""
    out = []
    for name, (path, runs, _) in results.items():
        ms = {r.controller: r.metrics() for r in runs}
        if path.kind == "figure_eight" and "mpc" in ms and "pp" in ms:
            ratio = ms["mpc"]["rmse_lateral"] / max(ms["pp"]["rmse_lateral"], 1e-15)
            out.append((f"{name}: MPC lateral RMSE / pure pursuit's", ratio, TARGET_RMSE_RATIO,
                        ratio <= TARGET_RMSE_RATIO))
        if path.speed >= TARGET_KINEMATIC_SPEED - 1e-9 and "mpc" in ms and "mpc_kin" in ms:
            ratio = ms["mpc"]["rmse_lateral"] / max(ms["mpc_kin"]["rmse_lateral"], 1e-15)
            out.append((f"{name}: MPC on the FMU, lateral RMSE / MPC on kinematics'", ratio,
                        TARGET_KINEMATIC_RATIO, ratio <= TARGET_KINEMATIC_RATIO))
    solve = [t for _, (p, runs, _) in results.items() for r in runs if r.controller == "mpc"
             for t in (i["t_total"] * 1e3 for i in r.info)]
    if solve:
        med = float(np.median(solve))
        out.append(("MPC solve time per step, median over every MPC period [ms]", med, TARGET_SOLVE_MS,
                    med <= TARGET_SOLVE_MS))
    return out


def markdown(results, meta) -> str:
    lines = ["# Path tracking: LTV MPC vs pure pursuit", "",
             f"FMU: `{meta['fmu']}`; plant and predictions with {meta['params_text']}; control period "
             f"{meta['dt']:g} s (one fmi2DoStep of the Co-Simulation FMU per period); MPC horizon "
             f"{meta['horizon']} steps; solver OSQP {meta['osqp']}; disturbances: {meta.get('disturbance', 'none')}. "
             "Tuning: docs/track.md. Solve time: the "
             "controller's wall time per period (for the MPC: reference + linearisation along the nominal "
             "trajectory through the FMU's Model Exchange directional derivatives + zero-order-hold "
             "discretisation + building the QP + OSQP's update and solve, per SQP iteration); the medians of the "
             "parts need not add up to the median of the total; the plant step is separate.", ""]
    tg = targets(results)
    if tg:
        lines += ["## Targets", "", "| target | value | limit | met |", "|---|---|---|---|"]
        lines += [f"| {t} | {v:.3g} | {lim:g} | {'yes' if ok else '**no**'} |" for t, v, lim, ok in tg]
        lines.append("")
    for name, (path, runs, cap) in results.items():
        lines += [f"## {name}", "",
                  f"`{path.source}`: {path.kind}, {path.length:.3f} m at {path.speed:g} m/s, start offset "
                  f"{path.start['lateral']:g} m / {path.start['heading']:g} rad; bounds omega in "
                  f"[{path.limits['omega_min']:g}, {path.limits['omega_max']:g}] rad/s, rate "
                  f"{path.limits['rate_max']:g} rad/s^2 (both controllers); max curvature "
                  f"{path.max_curvature():.3g} 1/m (the vehicle: {cap.kappa_max:.3g} 1/m at the bounds).",
                  "", _md_table([_row({**r.metrics(), "label": r.label}) for r in runs]), ""]
        lines += [f"{r.label}'s prediction model: {r.tuning['kinematic']}." for r in runs if "kinematic" in r.tuning]
        lines += [f"![{name}]({name}.png)", ""]
        for r in runs:
            m = r.metrics()
            if m["failures"]:
                lines.append(f"**{r.label}: {m['qp_failures']} of {m['steps']} QPs not solved** (the controller fell "
                             "back: 'previous plan' = the last plan's next input, 'feed-forward' = the path's steady-state inputs, before any plan):")
                lines.append("")
                for t, st, fb in m["failures"][:LIST_FAILURES]:
                    lines.append(f"- t = {t:.2f} s: {st} -> {fb}")
                if len(m["failures"]) > LIST_FAILURES:
                    lines.append(f"- ... and {len(m['failures']) - LIST_FAILURES} more (column qp_status of "
                                 f"{name}_{r.controller}.csv)")
                lines.append("")
    return "\n".join(lines) + "\n"


def html_page(md_text: str, results) -> str:
    # a small, dependency-free rendering of the Markdown report: headings, tables, images, lists
    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>tvharness track</title>",
           "<style>body{font-family:sans-serif;max-width:1300px;margin:1em auto;padding:0 1em}"
           "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #bbb;padding:3px 6px}"
           "img{max-width:100%}</style></head><body>"]
    table = []

    def flush():
        if table:
            out.append("<table>")
            for i, row in enumerate(table):
                tag = "th" if i == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in row) + "</tr>")
            out.append("</table>")
            table.clear()

    for line in md_text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set("-") for c in cells):
                table.append(cells)
            continue
        flush()
        if line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("!["):
            src = line[line.index("(") + 1:line.rindex(")")]
            out.append(f"<p><img src='{html.escape(src)}' alt='{html.escape(src)}'></p>")
        elif line.startswith("- "):
            out.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    flush()
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _inline(text: str) -> str:
    t = html.escape(text)
    import re
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    return t


def summary(results, meta) -> dict:
    return {"format": "tvharness-track/1", **meta,
            "targets": [{"target": t, "value": v, "limit": lim, "met": ok} for t, v, lim, ok in targets(results)],
            "paths": {name: {"source": path.source, "kind": path.kind, "length": path.length, "speed": path.speed,
                             "start": path.start, "limits": path.limits,
                             "capability": cap.__dict__,
                             "runs": [{k: v for k, v in r.metrics().items()} for r in runs]}
                      for name, (path, runs, cap) in results.items()}}


def write(tmp: Path, results, meta) -> str:
    for name, (path, runs, _) in results.items():
        plot_path(tmp / f"{name}.png", path, runs)
        for r in runs:
            write_csv(tmp / f"{name}_{r.controller}.csv", r)
    md = markdown(results, meta)
    (tmp / "report.md").write_text(md, encoding="utf-8")
    (tmp / "report.html").write_text(html_page(md, results), encoding="utf-8")
    textio.write_json(tmp / "summary.json", summary(results, meta))  # strict: NaN and infinities null
    return md
