"""The calibration's output folder: params.toml, report.html, summary.json, table.md/csv, plots.

Written through :func:`tvharness.report.write_folder` (into a temporary folder, moved
into place when complete; only an earlier output of ``calibrate`` is ever replaced).
"""
from __future__ import annotations

import csv
import html
import io
import json
import math
from pathlib import Path
from urllib.parse import quote

import numpy as np

from .. import baselines as bl
from ..experiment import file_stem
from ..fmu.variables import read_description
from ..ssp import ssv_text
from . import params as pfile
from .spec import SIGNALS

SUMMARY_FORMAT = "tvharness-calibration/1"
#: the target of issue 10: held-out yaw-rate RMSE of the calibrated FMU <= this x B_eff's (median)
TARGET_RATIO = 0.8  # issue 16: held-out yaw-rate RMSE <= 0.8 x B_eff
METRIC_HEADS = {"rmse_yaw_rate": "yaw-rate RMSE [rad/s]", "rmse_heading": "heading RMSE [rad]",
                "final_heading_error": "final heading error [rad]", "rmse_ay": "a_y RMSE [m/s²]",
                "rmse_current": "current RMSE [A]", "r2_current": "current R²"}


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _f(v, digits=4) -> str:
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(x):
        return "–"
    return f"{x:.{digits}g}"


def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.median(xs)) if xs else math.nan


def fmu_guid(fmu) -> str:
    return read_description(fmu).guid


def in_run_beff_rmse(run) -> float:
    """Yaw-rate RMSE of the B_eff model refitted on ``run`` itself (an in-sample oracle)."""
    b = bl.fit_beff([run])
    if not math.isfinite(b):
        return math.nan
    return float(bl.score(run, bl.kinematic(run, b))["rmse_yaw_rate"])


def targets(ctx) -> dict:
    """The issue's targets on the held-out runs: yaw-rate ratio to B_eff, no dead zone, currents."""
    test = [r.name for r in ctx["test"]]
    sc = ctx["scores"]
    cal = _median([sc[n].get("FMU calibrated", {}).get("rmse_yaw_rate", math.nan) for n in test])
    beff = _median([sc[n].get("B_eff", {}).get("rmse_yaw_rate", math.nan) for n in test])
    r2 = _median([sc[n].get("FMU calibrated", {}).get("r2_current", math.nan) for n in test])
    ratio = cal / beff if math.isfinite(cal) and math.isfinite(beff) and beff > 0 else math.nan
    oracle = {r.name: in_run_beff_rmse(r) for r in ctx["test"]}
    return {"held_out_runs": test,
            # B_eff refitted on each held-out run itself: a diagnostic of how much any constant-width
            # kinematic model could get there (on a window at constant track speeds: the best any
            # model of those inputs can do); never used in a fit or a score
            "in_run_B_eff_rmse_yaw_rate": oracle, "median_in_run_B_eff": _median(list(oracle.values())),
            "median_rmse_yaw_rate": {"FMU calibrated": cal, "B_eff": beff,
                                     "FMU default": _median([sc[n].get("FMU default", {}).get("rmse_yaw_rate",
                                                                                              math.nan) for n in test]),
                                     "kinematic": _median([sc[n]["kinematic"]["rmse_yaw_rate"] for n in test])},
            "ratio_to_B_eff": ratio, "target_ratio": TARGET_RATIO,
            "yaw_target_met": bool(math.isfinite(ratio) and ratio <= TARGET_RATIO),
            "no_dead_zone": bool(ctx["steady"]["passed"]),
            "median_r2_current": r2, "pooled_r2_current": pooled_r2(ctx, test),
            # the FMU's currents against the three-term kinematic regression fitted on the same runs
            "median_rmse_current": {m: _median([sc[n].get(m, {}).get("rmse_current", math.nan) for n in test])
                                    for m in ("FMU calibrated", "current regression")},
            "current_model": "the FMU's own outputs" if ctx["own_currents"] else "I = a0 + a1 |F_T| (fitted)"}


def pooled_r2(ctx, names) -> float:
    """R^2 of the calibrated FMU's currents over the held-out runs together (per-run R^2 says little
    on a run whose currents hardly vary, e.g. one steady pivot: the pooled one asks whether the
    model tells high-current runs from low-current ones)."""
    runs = {r.name: r for r in ctx["test"] + ctx["train"]}
    I, P = [], []
    for n in names:
        pr = ctx["preds"].get(n, {}).get("FMU calibrated", {})
        m = runs[n].meas
        if "current_L" in pr and "current_L" in m:
            I += [m["current_L"], m["current_R"]]
            P += [pr["current_L"], pr["current_R"]]
    if not I:
        return math.nan
    I, P = np.concatenate(I), np.concatenate(P)
    ss = float(np.sum((I - I.mean()) ** 2))
    return 1.0 - float(np.sum((P - I) ** 2)) / ss if ss > 0 else math.nan


def account_entry(a: dict) -> dict:
    """One free parameter's [fitted] entry: an identified one's value, standard error and intervals
    (posterior: the profile of prior and data; data alone; Wald), or an unidentified one's fixed value
    and its data-alone interval (never printed as an estimate)."""
    pr = a.get("prior")
    d = {"status": "identified" if a.get("identified") else "unidentified"}
    if a.get("identified"):
        d.update(value=a["value"], std_error=a.get("std_error", math.nan),
                 ci95=list(a.get("ci95", [math.nan, math.nan])),
                 ci95_ends=list(a.get("ci95_ends", ["", ""])), data_ci95=list(a.get("data_ci95", [math.nan, math.nan])),
                 wald_ci95=list(a.get("wald_ci95", [math.nan, math.nan])),
                 within_factor_3=bool(a.get("within_factor_3", False)))
    else:
        d.update(value=a["value"], fixed_at=a.get("fixed_at", ""), data_ci95=list(a.get("data_ci95", [math.nan, math.nan])),
                 fit_value=a.get("fit_value", math.nan))
    d.update(bounds=[a["lo"], a["hi"]], start=a["start"], unit=a.get("unit") or "",
             at_bound=bool(a.get("at_bound", False)), shared=bool(a.get("shared", False)))
    if pr is not None:
        d.update(prior=pr.text(), prior_source=pr.source)
    notes = list(a.get("notes") or [])
    if a.get("prior_conflict"):
        notes.append("the prior's median lies outside the data-alone interval: prior and data disagree "
                     "(revisit the prior)")
    if notes:
        d["notes"] = notes
    return d


def _params_doc(ctx) -> tuple[dict, dict]:
    fit, spec, st = ctx["fit"], ctx["spec"], ctx["fit"].stats
    guid = fmu_guid(ctx["fmu"])
    fitted = {n: pfile.Inline(account_entry(a)) for n, a in ctx["accounts"].items()}
    doc = {"format": pfile.FORMAT}
    doc["parameters"] = dict(sorted(ctx["param_file"].items()))
    doc["fitted"] = fitted
    if fit.current_model is not None and not ctx["own_currents"]:
        doc["current_model"] = {"a0": fit.current_model[0], "a1": fit.current_model[1], "unit_a0": "A",
                                "unit_a1": "A/N", "model": "I = a0 + a1 * |F_T| per track"}
    offs = {}
    for r in ctx["train"]:
        d = dict(file=r.file_offsets.get("pro", sum(r.file_offsets.values())), fitted=fit.offsets.get(r.name, 0.0))
        if r.time_map:
            d["time_map"] = [list(k) for k in r.time_map]
        if r.name in fit.rates:
            d["fitted_rate"] = fit.rates[r.name]
        offs[r.name] = pfile.Inline(d)
    doc["time_offsets"] = {"mode": spec.offset_mode, **offs}
    b = ctx["baselines"]
    doc["baselines"] = {"B": ctx["B"], "B_eff": b["B_eff"], "icr": pfile.Inline(b["icr"]),
                        "note": "kinematic models fitted on the same training runs (tvharness.baselines)"}
    if b.get("current_regression"):
        cr = b["current_regression"]
        doc["baselines"]["current_regression"] = pfile.Inline(
            model="I = a + b |v_side| + c |v_R - v_L| per side", L=list(cr["L"]), R=list(cr["R"]))
    corr = st.get("correlation") or []
    prov = {
        "date": ctx["date"], "status": ctx["status"], "fit_status": fit.status, "message": fit.message,
        "identified": f"{len(ctx['identified'])} of {len(ctx['accounts'])}",
        "fmu": str(ctx["fmu"]), "fmu_guid": guid, "fmu_sha256": _sha(ctx["fmu"]),
        "spec": str(spec.path), "spec_sha256": _sha(spec.path),
        "objective": pfile.Inline(signals=dict(spec.objective), loss=spec.loss, f_scale=spec.f_scale,
                                  sample_hz=spec.sample_hz, scales={k: SIGNALS[k][0] for k in spec.objective}),
        "fit": pfile.Inline(method=spec.method, starts=spec.starts, max_nfev=spec.max_nfev, seed=spec.seed),
        "cost": fit.cost, "cost_at_start": fit.cost0, "evaluations": fit.evaluations,
        "simulations": fit.simulations, "wall_s": round(ctx["wall_s"], 2),
        "training": [{"name": r.name, "metadata": _rel(r.meta_path, spec.path), "sha256": r.digest,
                      "duration_s": round(r.duration, 2)} for r in ctx["train"]],
        "test": [{"name": r.name, "metadata": _rel(r.meta_path, spec.path), "sha256": r.digest,
                  "duration_s": round(r.duration, 2)} for r in ctx["test"]],
        "correlation": {"names": st.get("names", []), "matrix": [[round(x, 4) if math.isfinite(x) else x
                                                                 for x in row] for row in corr]},
        "autocorrelation_inflation": st.get("autocorrelation_inflation", math.nan),
        "likelihood_scale": st.get("lambda", math.nan), "prior_weight": ctx["weight"].get("used", math.nan),
        "warnings": st.get("warnings", []),
    }
    if ctx["multi"]:
        prov.update(terrain_group=ctx["group"], shared=[n for n, a in ctx["accounts"].items() if a.get("shared")])
    if ctx["terrain"]:
        prov["terrain"] = ctx["terrain"]
    if not prov["test"]:
        del prov["test"]
    doc["provenance"] = prov
    comments = {
        "": (f"tvharness-params/1: a calibration by `tvharness calibrate` ({ctx['date']}).\n"
             "[parameters] alone reproduces the calibrated model (start values over the FMU's);\n"
             "the other tables are results and provenance."),
        "parameters": "every parameter that differs from the FMU's start value (vehicle, fixed, fitted)",
        "fitted": ("per free parameter: identified (ci95: the posterior profile likelihood's 95 % interval, prior and\n"
                   "data; data_ci95: the data's alone; wald_ci95 and std_error: the Jacobian's, inflated for\n"
                   "autocorrelated residuals) or unidentified (fixed at its prior median; never an estimate)"),
    }
    return doc, comments


def _rel(path, spec_path) -> str:
    """A run's metadata path as the definition names it (relative to the definition's folder)."""
    import os
    return os.path.relpath(Path(path).resolve(), Path(spec_path).resolve().parent)


def _sha(path) -> str:
    import hashlib
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _rows(ctx) -> list[dict]:
    out = []
    for r in ctx["train"] + ctx["test"]:
        role = "train" if r in ctx["train"] else "test"
        for m in bl.MODELS:
            s = ctx["scores"][r.name].get(m)
            if s is None:
                continue
            out.append({"run": r.name, "role": role, "model": m, **{k: s[k] for k in bl.METRICS}})
    return out


def table_markdown(ctx) -> str:
    rows = _rows(ctx)
    h = ["| run | role | model | " + " | ".join(METRIC_HEADS[k] for k in bl.METRICS) + " |",
         "|---|---|---|" + "---|" * len(bl.METRICS)]
    for r in rows:
        h.append(f"| {r['run']} | {r['role']} | {r['model']} | " + " | ".join(_f(r[k]) for k in bl.METRICS) + " |")
    return "\n".join(h) + "\n"


def prepare_plotting() -> None:
    """Import matplotlib now (before a long fit), so that a Ctrl-C never lands in its import (a module
    half imported breaks the report written after the interruption)."""
    _plt()


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


STYLE = {"measured": dict(color="0.45", lw=0.9), "kinematic": dict(color="tab:green", lw=0.8, ls=":"),
         "B_eff": dict(color="tab:blue", lw=1.0, ls="--"), "ICR": dict(color="tab:cyan", lw=0.8, ls="-."),
         "FMU default": dict(color="tab:orange", lw=0.9, ls=":"), "FMU calibrated": dict(color="tab:red", lw=1.2)}


def plot_run(path, ctx, run):
    plt = _plt()
    pr = ctx["preds"][run.name]
    sc = ctx["scores"][run.name]
    t = run.t - run.t[0]
    has_i = "current_L" in run.meas and "current_L" in pr.get("FMU calibrated", {})
    n = 4 if has_i else 3
    fig, axs = plt.subplots(n, 1, figsize=(10, 2.1 * n + 0.4), sharex=True)
    ax = axs[0]
    ax.plot(t, run.meas["yaw_rate"], label="gyro", **STYLE["measured"])
    for m in ("B_eff", "FMU default", "FMU calibrated"):
        if m in pr:
            ax.plot(t, pr[m]["yaw_rate"], label=f"{m} (RMSE {sc[m]['rmse_yaw_rate']:.3f})", **STYLE[m])
    ax.set_ylabel("yaw rate [rad/s]")
    lo, hi = np.percentile(run.meas["yaw_rate"], [0.5, 99.5])
    span = max(hi - lo, 0.05)
    ax.set_ylim(lo - 0.5 * span, hi + 0.5 * span)
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    ax.set_title(f"{run.name} ({'training' if run in ctx['train'] else 'held out'})", fontsize=10)
    ax = axs[1]
    ax.plot(t, run.meas["heading"], label="integrated gyro", **STYLE["measured"])
    for m in ("kinematic", "B_eff", "FMU default", "FMU calibrated"):
        if m in pr:
            ax.plot(t, pr[m]["psi"], label=f"{m} (RMSE {sc[m]['rmse_heading']:.3f}, final "
                                           f"{sc[m]['final_heading_error']:.3f})", **STYLE[m])
    ax.set_ylabel("heading change [rad]\n(not wrapped)")
    h = run.meas["heading"]
    span = max(np.ptp(h), 0.2)
    ax.set_ylim(h.min() - 0.6 * span, h.max() + 0.6 * span)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    k = 2
    if has_i:
        ax = axs[2]
        p = pr["FMU calibrated"]
        ax.plot(t, run.meas["current_L"], color="tab:purple", lw=0.7, alpha=0.6, label="left measured")
        ax.plot(t, run.meas["current_R"], color="tab:brown", lw=0.7, alpha=0.6, label="right measured")
        ax.plot(t, p["current_L"], color="tab:purple", lw=1.3, label="left, calibrated FMU")
        ax.plot(t, p["current_R"], color="tab:brown", lw=1.3, label="right, calibrated FMU")
        ax.set_ylabel("motor current [A]")
        how = "the calibrated FMU's current outputs" if ctx["own_currents"] else \
            "the calibrated FMU's track forces through the current model"
        ax.set_title(f"{how}: RMSE "
                     f"{sc['FMU calibrated']['rmse_current']:.2f} A, R² {sc['FMU calibrated']['r2_current']:.2f}",
                     fontsize=8)
        ax.legend(fontsize=7, loc="upper right", ncol=4)
        k = 3
    ax = axs[k]
    for m in ("B_eff", "FMU calibrated"):
        if m in pr:
            ax.plot(t, pr[m]["yaw_rate"] - run.meas["yaw_rate"], label=f"{m} − gyro", **STYLE[m])
    ax.axhline(0, color="k", lw=0.5)
    ax.set_ylabel("yaw-rate residual\n[rad/s]")
    ax.set_xlabel(f"time from {run.t[0]:.2f} s [s]")
    ax.legend(fontsize=7, loc="upper right")
    for a in axs:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_steady(path, ctx):
    plt = _plt()
    st, st0 = ctx["steady"], ctx["steady_default"]
    dv = np.array(st["dv"])
    fig, axs = plt.subplots(1, len(st["speeds"]), figsize=(10, 3.4))
    for ax, u in zip(np.atleast_1d(axs), st["speeds"]):
        ax.plot(dv, dv / ctx["B"], **STYLE["kinematic"], label=f"kinematic, B = {ctx['B']:.3g} m")
        beff = ctx["baselines"]["B_eff"]
        if math.isfinite(beff):
            ax.plot(dv, dv / beff, **STYLE["B_eff"], label=f"B_eff = {beff:.3g} m")
        ax.plot(dv, st0["curves"][str(u)], marker="o", ms=2, color=STYLE["FMU default"]["color"], lw=0.9,
                ls=":", label="FMU default")
        ax.plot(dv, st["curves"][str(u)], marker="o", ms=2.5, color="tab:red", lw=1.2,
                label=f"FMU calibrated ({'monotonic' if st['monotonic'][str(u)] else 'NOT monotonic'})")
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(("pivot turn" if u == 0 else f"moving at {u:g} m/s") + ": steady yaw rate", fontsize=9)
        ax.set_xlabel("track-speed difference v_R − v_L [m/s]")
        ax.set_ylabel("yaw rate after 30 s [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


CSS = """
body{font-family:sans-serif;max-width:1240px;margin:0 auto;padding:0 12px;box-sizing:border-box}
table{border-collapse:collapse;max-width:100%;margin:4px 0 10px 0}
td,th{border:1px solid #ccc;padding:3px 5px;font-size:12px;vertical-align:top;overflow-wrap:anywhere}
th{background:#f4f4f4;font-weight:600}td.num{text-align:right;white-space:nowrap}
td.best{background:#c8f0c8}td.worse{background:#f8dede}tr.test td.role{background:#dcdcf8}
.FAIL{color:#b00;font-weight:bold}.ok{color:#070;font-weight:bold}.warn{color:#8a5a00}
img.fig{max-width:100%;height:auto}pre{white-space:pre-wrap;font-size:11px;background:#f8f8f8;padding:6px}
td.nw{white-space:nowrap;overflow-wrap:normal}td.src{min-width:14em}
"""


def _html(ctx, summ, figs) -> str:
    fit, spec, tg = ctx["fit"], ctx["spec"], summ["targets"]
    h = ["<!doctype html><html><head><meta charset='utf-8'>"
         "<meta name='viewport' content='width=device-width, initial-scale=1'>"
         "<title>TrackedVehicle calibration</title>", f"<style>{CSS}</style></head><body>",
         "<h1>TrackedVehicle FMU calibration</h1>"]
    st = ctx["status"]
    cls = "ok" if st == "converged" else ("warn" if st.startswith("identified") else "FAIL")
    where = (f"Terrain <b>{_e(ctx['group'])}</b> of a multi-terrain calibration (<a href='../report.html'>the "
             "combined report</a>). ") if ctx["multi"] else ""
    h.append(f"<p>{where}Definition: {_e(spec.path)}. FMU: {_e(ctx['fmu'])} (GUID {_e(summ['fmu_guid'])}). "
             f"Status: <span class='{cls}'>{_e(st)}</span> (the fit: {_e(fit.status)}, {_e(fit.message)}). Robust cost "
             f"{_f(fit.cost0)} at the start → {_f(fit.cost)}; {fit.evaluations} residual evaluations, "
             f"{fit.simulations} simulations ({fit.failed_simulations} failed) on {_e(ctx['where'])}; "
             f"{ctx['wall_s']:.1f} s in all. Files: <a href='params.toml'>params.toml</a> (as SSP 1.0: <a href='params.ssv'>params.ssv</a>), "
             "<a href='summary.json'>summary.json</a>, <a href='table.md'>table.md</a>, "
             "<a href='table.csv'>table.csv</a>.</p>")
    if ctx["interrupted"]:
        h.append("<p class='FAIL'>Interrupted: the parameters are the best point evaluated before the "
                 "interruption, not a converged fit.</p>")
    _html_targets(h, ctx, tg, figs)
    _html_cross_validation(h, ctx, summ)
    _html_parameters(h, ctx, summ)
    _html_runs(h, ctx, figs)
    h.append("<h2>Definition</h2><pre>" + _e(spec.text) + "</pre>")
    h.append("</body></html>")
    return "\n".join(h)




def _html_targets(h, ctx, tg, figs) -> None:
    """The held-out targets and the dead-zone check."""
    m = tg["median_rmse_yaw_rate"]
    h.append("<h2>Held-out runs: the targets</h2>")
    if tg["held_out_runs"]:
        ok = tg["yaw_target_met"]
        h.append(f"<p>Median yaw-rate RMSE over the {len(tg['held_out_runs'])} held-out run(s): calibrated FMU "
                 f"{_f(m['FMU calibrated'])} rad/s, B_eff kinematic {_f(m['B_eff'])} rad/s (fitted on the same "
                 f"training runs), ratio <b>{_f(tg['ratio_to_B_eff'], 3)}</b> (target ≤ {TARGET_RATIO}): "
                 f"<span class='{'ok' if ok else 'FAIL'}'>{'met' if ok else 'NOT met'}</span>. "
                 f"FMU default {_f(m['FMU default'])}, ideal kinematic {_f(m['kinematic'])}. "
                 f"B_eff refitted on each held-out run itself (an in-sample oracle, not a model one could "
                 f"use: how much a constant-width model could get there) {_f(tg['median_in_run_B_eff'])}. "
                 f"Median R² of the motor currents (calibrated FMU, current model from the training runs): "
                 f"{_f(tg['median_r2_current'], 3)} per run, {_f(tg['pooled_r2_current'], 3)} over the held-out "
                 "runs together (no kinematic model predicts currents).</p>")
    else:
        h.append("<p class='warn'>No held-out runs (<code>test = [...]</code>): only the training fit is "
                 "shown, which says nothing about runs the model has not seen.</p>")
    dz = ctx["steady"]
    h.append(f"<p>No dead zone: the steady yaw rate of the calibrated parameters is "
             f"<span class='{'ok' if dz['passed'] else 'FAIL'}'>{'strictly monotonic' if dz['passed'] else 'NOT strictly monotonic'}"
             f"</span> in v_R − v_L through zero at every speed checked "
             f"({', '.join(('pivot' if u == 0 else f'{u:g} m/s') + ': ' + ('yes' if dz['monotonic'][str(u)] else 'no') for u in dz['speeds'])}; "
             f"{len(dz['dv'])} differences from {min(dz['dv']):g} to {max(dz['dv']):g} m/s, smallest ±1 mm/s; "
             f"smallest step {_f(dz['min_step'], 3)} rad/s).</p>")
    h.append(f"<p><img class='fig' src='{_e(figs['steady'])}' alt='steady yaw rate against the track-speed "
             "difference'></p>")


def _html_cross_validation(h, ctx, summ) -> None:
    """Every model's metrics on every run, and where the calibrated FMU loses."""
    h.append("<h2>Cross-validation: every model, fitted on the training runs only</h2>")
    h.append("<p>Kinematic: (v_R − v_L)/B with B = 2b; B_eff: fitted effective track width; ICR: Mandow et al. "
             "(2007), instantaneous centres of rotation fitted on the training runs (its yaw rate and heading are "
             "those of a B_eff model: it differs in a_y); FMU default: the experiments' own parameters "
             "(tvharness/borealtc.py: documented guesses); FMU calibrated: this fit. Heading: the change from "
             "the first sample, never wrapped. Green: the best model of the row; red: the calibrated FMU where a "
             "kinematic model beats it.</p>")
    runs = ctx["train"] + ctx["test"]
    for metric in bl.METRICS:
        h.append(f"<h3>{_e(METRIC_HEADS[metric])}</h3><table><tr><th>run</th><th>role</th>" +
                 "".join(f"<th>{_e(mm)}</th>" for mm in bl.MODELS) + "</tr>")
        for r in runs:
            sc = ctx["scores"][r.name]
            vals = {mm: sc[mm][metric] for mm in bl.MODELS if mm in sc}
            fin = {k: v for k, v in vals.items() if math.isfinite(v)}
            best = (max if metric == "r2_current" else min)(fin, key=fin.get) if fin else None
            role = "train" if r in ctx["train"] else "test"
            cells = []
            for mm in bl.MODELS:
                v = vals.get(mm, math.nan)
                c = "num"
                if mm == best:
                    c += " best"
                elif mm == "FMU calibrated" and metric != "r2_current" and math.isfinite(v) and any(
                        fin.get(k, math.inf) < v for k in ("kinematic", "B_eff", "ICR", "current regression")):
                    c += " worse"
                cells.append(f"<td class='{c}'>{_e(_f(v))}</td>")
            h.append(f"<tr class='{role}'><td>{_e(r.name)}</td><td class='role'>{role}</td>" + "".join(cells) + "</tr>")
        if ctx["test"]:
            meds = [_median([ctx["scores"][r.name].get(mm, {}).get(metric, math.nan) for r in ctx["test"]])
                    for mm in bl.MODELS]
            h.append("<tr><td><b>median, held out</b></td><td></td>" +
                     "".join(f"<td class='num'><b>{_e(_f(v))}</b></td>" for v in meds) + "</tr>")
        h.append("</table>")
    losses = summ["where_it_loses"]
    if losses:
        h.append("<h3>Where the calibrated FMU loses</h3><ul>" + "".join(f"<li>{_e(x)}</li>" for x in losses) +
                 "</ul>")


def _interval(ci, ends=("", "")) -> str:
    lo, hi = ci
    mark = [" (bound)" if e == "bound" else (" (open)" if e == "open-ended" else "") for e in ends]
    return f"{_f(lo)}{mark[0]} … {_f(hi)}{mark[1]}"


def parameters_html(accounts: dict) -> str:
    """The parameter table: identified ones with value, posterior and data-alone intervals and the
    factor-3 target; unidentified ones as UNIDENTIFIED with where they were fixed (no estimate)."""
    h = ["<table><tr><th>name</th><th>unit</th><th>prior</th><th>status</th><th>value</th>"
         "<th>95 % interval (profile: prior and data)</th><th>within x/÷ 3 of the value</th>"
         "<th>95 % interval from the data alone (upper / lower)</th><th>Wald 95 % (std error)</th><th>start</th>"
         "<th>bounds</th><th>note</th></tr>"]
    for n, a in accounts.items():
        d = account_entry(a)
        pr = a.get("prior")
        prior = (f"{_e(pr.text())}<br><small>{_e(pr.source)}</small>" if pr is not None else "none (flat within the "
                 "bounds)")
        ratio = a.get("data_ratio", math.nan)
        data = f"{_interval(d['data_ci95'], a.get('data_ci95_ends', ('', '')))} ({_f(ratio, 3)}x)"
        notes = (["at its bound"] if d["at_bound"] else []) + (["shared by every terrain"] if d["shared"] else []) + \
            list(d.get("notes", []))
        if d["status"] == "identified":
            ok = d["within_factor_3"]
            cells = (f"<td class='ok nw'>identified</td><td class='num'><b>{_e(_f(d['value']))}</b></td>"
                     f"<td class='num'>{_e(_interval(d['ci95'], d['ci95_ends']))}</td>"
                     f"<td class='{'ok' if ok else 'FAIL'}'>{'yes' if ok else 'no'}</td><td class='num'>{_e(data)}</td>"
                     f"<td class='num'>{_e(_interval(d['wald_ci95']))} ({_e(_f(d['std_error'], 2))})</td>")
        else:
            cells = (f"<td class='FAIL nw'>UNIDENTIFIED</td><td class='warn'>fixed at {_e(d['fixed_at'])} "
                     f"{_e(_f(d['value']))}</td><td>–</td><td>–</td><td class='num'>{_e(data)}</td><td>–</td>")
        h.append(f"<tr><td class='nw'>{_e(n)}</td><td class='nw'>{_e(d['unit'])}</td><td class='src'>{prior}</td>{cells}"
                 f"<td class='num'>{_e(_f(d['start']))}</td><td class='num'>{_e(_f(d['bounds'][0]))} … "
                 f"{_e(_f(d['bounds'][1]))}</td><td class='warn'>{_e('; '.join(notes))}</td></tr>")
    h.append("</table>")
    return "".join(h)


def _html_parameters(h, ctx, summ) -> None:
    """The fitted parameters, offsets, current model, statistics, starts, global stage."""
    fit, spec, st = ctx["fit"], ctx["spec"], ctx["fit"].stats
    acc = ctx["accounts"]
    k, n = len(ctx["identified"]), len(acc)
    h.append(f"<h2>Parameters: identified {k} of {n}</h2>")
    if n and not k:
        h.append("<p class='FAIL'>The data identify none of the free parameters: each is fixed at its prior median "
                 "(its start without a prior); the calibrated model is the prior's.</p>")
    h.append("<p>Intervals from the profile likelihood (docs/calibrate.md, \"Intervals\"); a parameter whose "
             "interval from the data alone is wider than a factor 10, or reaches both its bounds, is unidentified: "
             "fixed at its prior median and the fit redone without it. The target: every identified parameter's interval within x/÷ 3 of its "
             "value.</p>")
    h.append(parameters_html(acc))
    w = ctx["weight"]
    if w.get("estimated") is not None:
        h.append(f"<p>The prior's weight against the data: λ = {_f(w.get('used'), 3)} (the data's noise level s² × "
                 f"autocorrelation inflation, estimated {_f(w.get('estimated'), 3)}"
                 f"{'; the fit redone with it' if w.get('refit') else ''}).</p>")
    if spec.offset_mode == "fit":
        rates = ctx["fit"].rates
        h.append("<p>Fitted time corrections of the training runs' inputs (on top of their files' offsets and "
                 "time maps; a clock rate where the file's time map has one): " +
                 ", ".join(f"{_e(k)} {v:+.3f} s" + (f" and rate {rates[k]:+.2e}" if k in rates else "")
                           for k, v in ctx["fit"].offsets.items()) + ".</p>")
    if ctx["own_currents"]:
        h.append("<p>Motor currents: the FMU's own outputs current_L, current_R (docs/model.md eqs (24)-(27)), "
                 "as each run's current log reads them (its currents.sense); no second current model.</p>")
    elif fit.current_model is not None:
        h.append(f"<p>Current model (fitted on the training runs): I = {fit.current_model[0]:.3f} A + "
                 f"{fit.current_model[1]:.4f} A/N · |F_T| per track.</p>")
    h.append(f"<p>The likelihood's scale λ = s² τ = {_f(st.get('lambda'), 3)}: the residuals' mean square s² = "
             f"{_f(st.get('s2'), 3)} (in scale units) times τ = {_f(st.get('autocorrelation_inflation'), 3)}, their "
             f"integrated autocorrelation (the samples are {1 / spec.sample_hz:g} s apart). The profile intervals "
             "end where −log posterior rises by 1.92; the Wald errors are λ (JᵀWJ + prior rows)⁻¹ at the optimum "
             f"(condition number {_f(st.get('condition_number'), 3)}).</p>")
    names = st.get("names", [])
    corr = st.get("correlation", [])
    if names and corr:
        h.append("<h3>Correlation matrix</h3><table><tr><th></th>" + "".join(f"<th>{_e(n)}</th>" for n in names) +
                 "</tr>")
        for n, row in zip(names, corr):
            cells = []
            for x in row:
                bad = math.isfinite(x) and abs(x) > 0.95 and abs(x) < 0.99999
                cells.append(f"<td class='num{' worse' if bad else ''}'>{_e(_f(x, 3))}</td>")
            h.append(f"<tr><th>{_e(n)}</th>" + "".join(cells) + "</tr>")
        h.append("</table>")
    if st.get("warnings"):
        h.append("<p class='warn'>Identifiability:</p><ul class='warn'>" +
                 "".join(f"<li>{_e(w)}</li>" for w in st["warnings"]) + "</ul>")
    if fit.starts:
        h.append(starts_html(fit.starts))
    if fit.refits:
        h.append(refits_html(fit.refits))
    h.append(phases_html(ctx["phases"]))
    if fit.global_stage:
        g = fit.global_stage
        h.append(f"<p>Global stage (differential evolution): cost {_f(g['cost'])} after {g['generations']} "
                 f"generations of {g['population']}, {g['evaluations']} evaluations ({_e(g['message'])}).</p>")


def _html_runs(h, ctx, figs) -> None:
    """A section per run: its files, offsets, warnings and figure."""
    runs = ctx["train"] + ctx["test"]
    h.append("<h2>Runs</h2>")
    for r in runs:
        role = "training" if r in ctx["train"] else "held out"
        h.append(f"<h3 id='{_e(quote(file_stem(r.name)))}'>{_e(r.name)} ({role})</h3>")
        h.append(f"<p>{_e(r.meta_path)}: {r.duration:.1f} s compared; time offsets of its files: "
                 f"{_e(', '.join(f'{k} {v:+.2f} s' for k, v in r.file_offsets.items()) or 'none')}"
                 f"{'; fitted on top: ' + format(ctx['fit'].offsets[r.name], '+.3f') + ' s' if r.name in ctx['fit'].offsets else ''}.</p>")
        for w in r.warnings:
            h.append(f"<p class='warn'>{_e(w)}</p>")
        h.append(f"<p><img class='fig' src='{_e(quote(figs[r.name]))}' alt='signals of {_e(r.name)}'></p>")

def _point_text(theta: dict) -> str:
    return ", ".join(f"{k} {_f(v, 3)}" for k, v in theta.items())


def starts_html(starts: list) -> str:
    """The multi-start table: each start's start point, where it ended, its cost and status
    (the best start's row marked)."""
    best = min(range(len(starts)), key=lambda i: starts[i]["cost"]) if starts else None
    h = ["<h3>Starts</h3><p>Each local fit from its start point to where it ended (the least-squares "
         "solution of that start). The result is the best point evaluated: the end of the best start (marked) or "
         "a point of its last Jacobian, one finite-difference step from it.</p><table><tr><th>#</th><th>start</th>"
         "<th>end point</th><th>cost</th><th>status</th><th>evaluations</th></tr>"]
    for i, s in enumerate(starts):
        end = _point_text(s.get("end", {}))
        if s.get("end_offsets"):
            end += "; offsets " + ", ".join(f"{k} {v:+.3f} s" for k, v in s["end_offsets"].items())
        cls = " class='best'" if i == best else ""
        h.append(f"<tr><td{cls}>{i + 1}{' (best)' if i == best else ''}</td><td>{_e(_point_text(s['start']))}</td>"
                 f"<td>{_e(end)}</td><td class='num'>{_e(_f(s['cost']))}</td><td>{_e(s['status'])}</td>"
                 f"<td class='num'>{s['nfev']}</td></tr>")
    h.append("</table>")
    return "".join(h)


def phases_html(phases: list) -> str:
    """Where the time went: each phase's wall time, evaluations and simulations."""
    if not phases:
        return ""
    h = ["<h3>Where the time went</h3><table><tr><th>phase</th><th>wall [s]</th><th>evaluations</th>"
         "<th>simulations</th></tr>"]
    for p in phases:
        h.append(f"<tr><td>{_e(p['phase'])}</td><td class='num'>{p['wall_s']:.1f}</td><td class='num'>"
                 f"{p['evaluations']}</td><td class='num'>{p['simulations']}</td></tr>")
    h.append("</table>")
    return "".join(h)


def refits_html(refits: list) -> str:
    """The local refits after the starts: with the prior's estimated weight, without the unidentified
    parameters (each from the best point before it; the result is the last one's best point)."""
    h = ["<h3>Refits</h3><p>After the starts, each from the best point before it: the prior's weight "
         "re-estimated, or the unidentified parameters fixed. The result is the last one's best point.</p>"
         "<table><tr><th>refit</th><th>end point</th><th>cost</th><th>status</th><th>evaluations</th></tr>"]
    for s in refits:
        h.append(f"<tr><td>{_e(s.get('label', ''))}</td><td>{_e(_point_text(s.get('end', {})))}</td>"
                 f"<td class='num'>{_e(_f(s['cost']))}</td><td>{_e(s['status'])}</td><td class='num'>{s['nfev']}</td></tr>")
    h.append("</table>")
    return "".join(h)


def where_it_loses(ctx) -> list[str]:
    out = []
    for r in ctx["test"] + ctx["train"]:
        sc = ctx["scores"][r.name]
        c = sc.get("FMU calibrated")
        if c is None:
            out.append(f"{r.name}: the calibrated FMU could not run it")
            continue
        for metric in ("rmse_yaw_rate", "rmse_heading", "final_heading_error", "rmse_current"):
            rivals = ("current regression",) if metric == "rmse_current" else ("kinematic", "B_eff")
            better = [(k, sc[k][metric]) for k in rivals if k in sc and sc[k][metric] < c[metric]]
            if better:
                k, v = min(better, key=lambda kv: kv[1])
                role = "held out" if r in ctx["test"] else "training"
                out.append(f"{r.name} ({role}): {METRIC_HEADS[metric]} {c[metric]:.4g} against {k}'s {v:.4g}")
    return out


def summary(ctx) -> dict:
    fit, st = ctx["fit"], ctx["fit"].stats
    params = {n: account_entry(a) for n, a in ctx["accounts"].items()}
    return {
        "format": SUMMARY_FORMAT, "date": ctx["date"], "spec": str(ctx["spec"].path), "fmu": str(ctx["fmu"]),
        "fmu_guid": fmu_guid(ctx["fmu"]), "status": ctx["status"], "fit_status": fit.status,
        "identified": ctx["identified"], "unidentified": [n for n in ctx["accounts"] if n not in ctx["identified"]],
        "terrain": ctx["terrain"], "group": ctx["group"], "prior_weight": ctx["weight"], "rounds": ctx["rounds"],
        "phases": ctx["phases"], "message": fit.message, "cost": fit.cost,
        "cost_at_start": fit.cost0, "evaluations": fit.evaluations, "simulations": fit.simulations,
        "failed_simulations": fit.failed_simulations, "wall_s": ctx["wall_s"], "where": ctx["where"],
        "fit_wall_s": fit.wall_s, "parameters": params, "parameter_file": ctx["param_file"],
        "current_model": fit.current_model, "time_offsets": fit.offsets, "time_rates": fit.rates,
        "baselines": ctx["baselines"],
        "training": [r.name for r in ctx["train"]], "test": [r.name for r in ctx["test"]],
        "scores": ctx["scores"], "targets": targets(ctx), "where_it_loses": where_it_loses(ctx),
        "steady_yaw": ctx["steady"], "steady_yaw_default": ctx["steady_default"],
        "statistics": {k: v for k, v in st.items()}, "starts": fit.starts, "refits": fit.refits,
        "global_stage": fit.global_stage,
        "objective": ctx["spec"].objective, "loss": ctx["spec"].loss,
    }


def _strict(o):
    """Strict JSON: NaN and infinities (a metric a model has no signal for) as null."""
    if isinstance(o, dict):
        return {k: _strict(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_strict(v) for v in o]
    if isinstance(o, np.ndarray):
        return _strict(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    return str(o)


def fill_terrain(tmp: Path, ctx, summ) -> None:
    """One calibration's (one terrain's) files in the folder ``tmp``."""
    doc, comments = _params_doc(ctx)
    (tmp / "params.toml").write_text(pfile.dumps(doc, comments), encoding="utf-8")
    name = f"calibration {ctx['spec'].path.stem}" + (f" {ctx['group']}" if ctx["multi"] else "")
    (tmp / "params.ssv").write_text(ssv_text(doc["parameters"], ctx["fmu"], name=name,
                                             description="tvharness calibrate: params.toml's [parameters]"),
                                    encoding="utf-8")
    figs = {"steady": "steady_yaw.png"}
    plot_steady(tmp / figs["steady"], ctx)
    for r in ctx["train"] + ctx["test"]:
        figs[r.name] = f"{file_stem(r.name)}.png"
        plot_run(tmp / figs[r.name], ctx, r)
    (tmp / "table.md").write_text("# Cross-validation\n\n" + table_markdown(ctx), encoding="utf-8")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["run", "role", "model"] + [f"{k} [{bl.METRIC_UNITS[k]}]" for k in bl.METRICS])
    for row in _rows(ctx):
        w.writerow([row["run"], row["role"], row["model"]] + [repr(float(row[k])) for k in bl.METRICS])
    (tmp / "table.csv").write_text(buf.getvalue(), encoding="utf-8")
    write_json(tmp / "summary.json", summ)
    (tmp / "report.html").write_text(_html(ctx, summ, figs), encoding="utf-8")


def write_json(path: Path, doc) -> None:
    path.write_text(json.dumps(_strict(doc), indent=1, default=_json_default, allow_nan=False) + "\n",
                    encoding="utf-8")


def write_outputs(out, inputs, ctxs, overall, write_folder) -> dict:
    """DIR: one terrain's files (a single-terrain definition), or one folder per terrain
    (DIR/<terrain>/params.toml, report.html, ...) and the combined report.html and summary.json."""
    summs = [summary(c) for c in ctxs]
    multi = ctxs[0]["multi"]
    combined = multi_summary(ctxs, summs, overall) if multi else None

    def fill(tmp: Path):
        if not multi:
            fill_terrain(tmp, ctxs[0], summs[0])
            return
        for c, sm in zip(ctxs, summs):
            (tmp / c["group"]).mkdir()
            fill_terrain(tmp / c["group"], c, sm)
        write_json(tmp / "summary.json", combined)
        (tmp / "report.html").write_text(multi_html(ctxs, combined), encoding="utf-8")

    write_folder(out, "calibrate", fill, inputs)
    return combined if multi else summs[0]


MULTI_FORMAT = "tvharness-calibration-multi/1"


def multi_summary(ctxs, summs, overall) -> dict:
    """The combined summary of a multi-terrain calibration: per terrain its folder, status, targets
    and parameters; the shared parameters once."""
    fit = ctxs[0]["fit"]
    shared = {n: summs[0]["parameters"][n] for n, a in ctxs[0]["accounts"].items() if a.get("shared")}
    n_all = len(shared) + sum(len([a for a in c["accounts"].values() if not a.get("shared")]) for c in ctxs)
    k_all = len([n for n in shared if shared[n]["status"] == "identified"]) + sum(
        len([n for n, a in c["accounts"].items() if not a.get("shared") and a.get("identified")]) for c in ctxs)
    return {"format": MULTI_FORMAT, "date": overall["date"], "spec": str(ctxs[0]["spec"].path),
            "fmu": str(ctxs[0]["fmu"]), "status": overall["status"] if k_all == n_all or overall["fit_status"] !=
            "converged" else f"identified {k_all} of {n_all}", "fit_status": overall["fit_status"],
            "message": overall["message"], "identified": k_all, "free": n_all, "shared": shared,
            "prior_weight": overall["weight"], "rounds": overall["rounds"], "variables": overall["variables"],
            "phases": overall["phases"],
            "cost": fit.cost, "cost_at_start": fit.cost0, "evaluations": fit.evaluations,
            "simulations": fit.simulations, "wall_s": overall["wall_s"], "where": overall["where"],
            "starts": fit.starts, "refits": fit.refits,
            "terrains": [{"name": c["group"], "terrain": c["terrain"], "folder": c["group"], "status": sm["status"],
                          "training": sm["training"], "test": sm["test"], "targets": sm["targets"],
                          "parameters": {n: p for n, p in sm["parameters"].items() if n not in shared}}
                         for c, sm in zip(ctxs, summs)]}


def multi_html(ctxs, comb) -> str:
    """The combined report of a multi-terrain calibration."""
    st = comb["status"]
    cls = "ok" if st == "converged" else ("warn" if st.startswith("identified") else "FAIL")
    h = ["<!doctype html><html><head><meta charset='utf-8'>"
         "<meta name='viewport' content='width=device-width, initial-scale=1'>"
         "<title>TrackedVehicle multi-terrain calibration</title>", f"<style>{CSS}</style></head><body>",
         "<h1>TrackedVehicle FMU calibration: several terrains, one vehicle</h1>",
         f"<p>Definition: {_e(comb['spec'])}. FMU: {_e(comb['fmu'])}. Status: <span class='{cls}'>{_e(st)}</span> "
         f"(the fit: {_e(comb['fit_status'])}, {_e(comb['message'])}); robust cost {_f(comb['cost_at_start'])} → "
         f"{_f(comb['cost'])}; {comb['evaluations']} evaluations, {comb['simulations']} simulations on "
         f"{_e(comb['where'])}; {comb['wall_s']:.1f} s. <a href='summary.json'>summary.json</a>.</p>",
         "<h2>Terrains</h2><table><tr><th>terrain</th><th>priors' terrain</th><th>runs train / held out</th>"
         "<th>held-out median yaw-rate RMSE: FMU / B_eff</th><th>status</th><th>files</th></tr>"]
    for t in comb["terrains"]:
        m = t["targets"]["median_rmse_yaw_rate"]
        h.append(f"<tr><td>{_e(t['name'])}</td><td>{_e(t['terrain'] or '–')}</td><td class='num'>"
                 f"{len(t['training'])} / {len(t['test'])}</td><td class='num'>{_e(_f(m['FMU calibrated']))} / "
                 f"{_e(_f(m['B_eff']))} ({_e(_f(t['targets']['ratio_to_B_eff'], 3))})</td><td>{_e(t['status'])}</td>"
                 f"<td><a href='{_e(quote(t['folder']))}/report.html'>report</a>, <a href='{_e(quote(t['folder']))}/"
                 "params.toml'>params.toml</a></td></tr>")
    h.append("</table>")
    shared = {n: a for n, a in ctxs[0]["accounts"].items() if a.get("shared")}
    h.append(f"<h2>Shared by every terrain (the vehicle)</h2>{parameters_html(shared) if shared else '<p>none</p>'}")
    for c in ctxs:
        own = {n: a for n, a in c["accounts"].items() if not a.get("shared")}
        h.append(f"<h2>{_e(c['group'])}</h2>" + (parameters_html(own) if own else "<p>no parameter of its own</p>"))
    if ctxs[0]["fit"].starts:
        h.append(starts_html(ctxs[0]["fit"].starts))
    if ctxs[0]["fit"].refits:
        h.append(refits_html(ctxs[0]["fit"].refits))
    h.append(phases_html(comb["phases"]))
    h.append("<h2>Definition</h2><pre>" + _e(ctxs[0]["spec"].text) + "</pre></body></html>")
    return "\n".join(h)
