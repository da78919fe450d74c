"""Every run before and after at the best point, per terrain: the report's contexts.

:func:`group_results` simulates every run (training and held out, every terrain) with the
experiments' own parameters ("FMU default") and the calibrated ones ("FMU calibrated", at the
FMU's own tolerance), fits the kinematic baselines and the current regression on each terrain's
training runs, scores every model on every run, runs the dead-zone check, and returns one
context per terrain (what :mod:`.report` writes: one params.toml each) and the overall account.
"""
from __future__ import annotations

import datetime
import math
from dataclasses import replace

from .. import baselines as bl
from .identify import Refined
from .problem import fit_current_model
from .spec import RUN_PARAMETERS
from .steady import dead_zone_check


def _view_stats(st: dict, keep: list, rename: dict) -> dict:
    """The statistics of the variables ``keep`` (indices), keys renamed."""
    if not st.get("names"):
        return dict(st)
    out = dict(st)
    for k in ("values", "std_error", "wald_ci95", "ci95"):
        if k in st:
            out[k] = [st[k][i] for i in keep]
    out["names"] = [rename.get(st["names"][i], st["names"][i]) for i in keep]
    corr = st.get("correlation") or []
    out["correlation"] = [[corr[i][j] for j in keep] for i in keep] if corr else []
    out["at_bound"] = [rename.get(n, n) for n in st.get("at_bound", []) if n in [st["names"][i] for i in keep]]
    return out


def group_view(S, refined: Refined, g) -> tuple:
    """(the fit as terrain ``g`` sees it, {parameter: account}, its calibrated parameters)."""
    P, fit = refined.problem, refined.fit
    z = fit.z
    theta = {**P.const[g.index], **(P.group_theta(z, g.index) if z is not None else {})}
    accounts, rename = {}, {}
    for v in S.variables:
        if v.is_offset or not (v.group is None or v.group == g.index):
            continue
        rename[v.key] = v.name
        a = dict(refined.params.get(v.key, {}))
        a.update(key=v.key, shared=v.group is None and S.spec.multi, prior=v.prior, notes=v.notes,
                 lo=v.lo, hi=v.hi, start=v.start, unit=v.unit)
        a.setdefault("value", theta.get(v.name, v.start))
        a.setdefault("identified", True)
        accounts[v.name] = a
    names = (fit.stats or {}).get("names", [])
    run_names = {r.name for r in g.train}
    keep = [i for i, n in enumerate(names)
            if n in rename or (n.split(":", 1)[0] in ("offset", "rate") and n.split(":", 1)[1] in run_names)]
    cm = (fit.current_model or {}).get(g.index) if isinstance(fit.current_model, dict) else fit.current_model
    view = replace(fit, theta={n: a["value"] for n, a in accounts.items()},
                   offsets={k: v for k, v in fit.offsets.items() if k in run_names},
                   rates={k: v for k, v in fit.rates.items() if k in run_names},
                   stats=_view_stats(fit.stats or {}, keep, rename), current_model=cm)
    return view, accounts, theta


def group_results(S, ev, refined: Refined, strict: bool = False) -> tuple[list, dict]:
    """``(contexts, overall)``: see the module doc."""
    spec, fit = S.spec, refined.fit
    interrupted = refined.interrupted or fit.status == "interrupted"
    if interrupted:
        ev.close(graceful=False)
        run_batch = ev.run_here
    else:
        run_batch = ev.run
    runs = S.train + S.test
    groups = S.train_groups + S.test_groups
    views = [group_view(S, refined, g) for g in S.groups]
    before, after = [], []
    for k, (r, gi) in enumerate(zip(runs, groups)):
        g = S.groups[gi]
        base = {**r.params, **spec.fixed, **g.group.fixed}
        before.append((k, base, 0.0))
        after.append((k, {**base, **g.vehicle, **spec.fixed, **g.group.fixed, **views[gi][2]},
                      fit.time_correction(r.name)))
    sims = run_batch(before + after)
    n = len(runs)
    by_run = {r.name: (sims[k], sims[n + k]) for k, r in enumerate(runs)}
    date = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    ctxs = [_context(S, ev, refined, g, views[g.index], by_run, date, interrupted) for g in S.groups]
    overall = {"status": refined.status(), "fit_status": fit.status, "message": fit.message, "date": date,
               "interrupted": interrupted, "strict": strict, "weight": refined.weight, "rounds": refined.rounds,
               "where": ev.where, "variables": [v.key for v in S.variables],
               "phases": refined.phases}
    return ctxs, overall


def _context(S, ev, refined, g, view, by_run, date, interrupted) -> dict:
    """One terrain's report context (the keys :mod:`.report` reads)."""
    spec, declared = S.spec, S.declared
    gfit, accounts, theta = view
    sims_before = [by_run[r.name][0] for r in g.train + g.test]
    sims_after = [by_run[r.name][1] for r in g.train + g.test]
    nt = len(g.train)
    own = "current_L" in S.outputs
    if not own and gfit.current_model is None:
        # currents not in the objective: the current model is fitted afterwards on the training
        # runs (with the calibrated forces), so that the held-out currents are still scored
        gfit.current_model = fit_current_model(g.train, sims_after[:nt])
    cm_before = None if own else fit_current_model(g.train, sims_before[:nt])
    fitted_bl = bl.fit_baselines(g.train)
    B = 2 * float({**g.group.fixed, **spec.fixed}.get("b", g.starts.get("b", g.vehicle.get("b", declared["b"].start))))
    scores, preds = {}, {}
    for r, sb, sa in zip(g.train + g.test, sims_before, sims_after):
        pr = bl.baseline_predictions(r, B, fitted_bl)
        if not isinstance(sb, str):
            pr["FMU default"] = bl.fmu_prediction(sb, cm_before, r)
        if not isinstance(sa, str):
            pr["FMU calibrated"] = bl.fmu_prediction(sa, gfit.current_model, r)
        preds[r.name] = pr
        scores[r.name] = {m: bl.score(r, p) for m, p in pr.items()}
    cal_params = {**g.vehicle, **spec.fixed, **g.group.fixed, **theta}
    r0 = g.train[0].sprocket_r
    steady = dead_zone_check(ev.runner, cal_params, r0)
    steady_default = dead_zone_check(ev.runner, {**g.vehicle, **spec.fixed, **g.group.fixed}, r0)
    param_file = {k: v for k, v in cal_params.items()
                  if k in declared and k not in RUN_PARAMETERS and v != declared[k].start}
    return dict(spec=spec, fmu=S.fmu, train=g.train, test=g.test, exps={"train": g.exps_train, "test": g.exps_test},
                fit=gfit, scores=scores, preds=preds, sims_before=sims_before, sims_after=sims_after,
                baselines=fitted_bl, B=B, steady=steady, steady_default=steady_default, param_file=param_file,
                vehicle=g.vehicle, declared=declared, cm_before=cm_before, where=ev.where, date=date,
                interrupted=interrupted, free=g.free, accounts=accounts, group=g.name, terrain=g.terrain,
                vehicle_name=g.vehicle_name, status=refined.status(), weight=refined.weight,
                rounds=refined.rounds, own_currents=own, multi=spec.multi, phases=refined.phases,
                identified=[n for n, a in accounts.items() if a.get("identified")],
                wall_s=math.nan)
