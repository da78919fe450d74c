"""How close calibrate's profile intervals (one chord Gauss-Newton step for the nuisance) come to
the exact profile likelihood (the nuisance refitted by least squares at every point), on
synthetic runs whose truth is known (harness/tests/tvh_synthetic.py: the FMU with known
parameters on the shipped ice runs' wheel inputs, AR(1) gyro noise).

    .venv/bin/python docs/figures/profile_check.py [--fmu dist/TrackedVehicle.fmu] [--seeds 3]

Prints, per seed and parameter: the truth, the estimate, calibrate's interval, the exact
profile's interval, and whether each covers the truth. docs/calibrate.md quotes its output.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "harness" / "tests"))

from tvh_synthetic import make_run  # noqa: E402
from tvharness.calibrate.evaluate import Evaluator  # noqa: E402
from tvharness.calibrate.identify import assess, reweight  # noqa: E402
from tvharness.calibrate.run import job_runs, make_problem, setup  # noqa: E402
from tvharness.calibrate.fit import run_fit  # noqa: E402
from tvharness.calibrate.stats import HALF_CHI2_95, noise_weight  # noqa: E402

TRUTH = {"mu_y": 0.25, "k_y": 0.011, "I": 6.2}
FIXED = {"phi": 0.14, "k": 0.02, "c": 0.0}
SPEC = '''experiments = ["synthetic_ice_11.json", "synthetic_ice_09.json"]
parameters = ["mu_y", "k_y", "I"]
[fixed]
phi = 0.14
k = 0.02
c = 0.0
[priors]
defaults = false
mu_y = { median = 0.2, factor = 2.0, source = "check" }
k_y = { median = 0.015, factor = 4.0, source = "check" }
I = { median = 5.95, factor = 1.5, min = 2.975, max = 11.9, source = "check" }
[fit]
starts = 1
max_nfev = 40
'''


def exact_profile(P, z, j, lam, side, start_step):
    """The exact profile's end on one side: bisection on the step where the refitted cost rises by
    1.92 lambda (the nuisance refitted by least squares at each point)."""
    from scipy.optimize import least_squares

    O0 = P.robust_cost(P.fun(z))
    others = [i for i in range(len(z)) if i != j]

    def rise(step):
        zj = float(np.clip(z[j] + step, P.zlo[j], P.zhi[j]))

        def f(y):
            q = np.array(z, float)
            q[j] = zj
            q[others] = y
            return P.fun(q)
        r = least_squares(f, z[others], bounds=(P.zlo[others], P.zhi[others]), loss=P.loss(),
                          f_scale=P.spec.f_scale, xtol=1e-6, ftol=1e-8, max_nfev=60)
        return P.robust_cost(r.fun) - O0, zj

    lo, hi = 0.0, side * start_step
    while True:
        d, zj = rise(hi)
        if d >= HALF_CHI2_95 * lam or zj in (P.zlo[j], P.zhi[j]):
            break
        lo, hi = hi, 2 * hi
    if d < HALF_CHI2_95 * lam:
        return zj, "bound"
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        if rise(mid)[0] >= HALF_CHI2_95 * lam:
            hi = mid
        else:
            lo = mid
    return z[j] + 0.5 * (lo + hi), "profile"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default=str(ROOT / "dist" / "TrackedVehicle.fmu"))
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args(argv)
    print("| seed | parameter | truth | estimate | calibrate's 95 % interval | exact profile's | covers (calibrate / exact) |")
    print("|---|---|---|---|---|---|---|")
    for seed in range(a.seeds):
        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            for i, stem in enumerate(("ice_11", "ice_09")):
                make_run(stem, d, {**TRUTH, **FIXED}, a.fmu, sigma=0.01, tau=0.3, seed=1000 * seed + i)
            (d / "c.toml").write_text(SPEC)
            S = setup(d / "c.toml", a.fmu, None)
            ev = Evaluator(a.fmu, job_runs(S), S.outputs, workers=2)
            try:
                P = make_problem(S, ev)
                fit = run_fit(P)
                fit, _ = reweight(P, fit, "estimate")
                z = fit.z
                _, acc = assess(P, z)
                lam = noise_weight(P, P.fun(z))["lambda"]
                for j, v in enumerate(P.vars):
                    ac = acc[v.key]
                    unit = 0.05
                    ends = [exact_profile(P, z, j, lam, s, unit)[0] for s in (-1, 1)]
                    ex = [v.to_theta(e) for e in ends]
                    t = TRUTH[v.name]
                    ci = ac["ci95"]
                    print(f"| {seed} | {v.name} | {t:g} | {ac['value']:.4g} | {ci[0]:.4g} … {ci[1]:.4g} | "
                          f"{ex[0]:.4g} … {ex[1]:.4g} | {'yes' if ci[0] < t < ci[1] else 'no'} / "
                          f"{'yes' if ex[0] < t < ex[1] else 'no'} |")
                    sys.stdout.flush()
            finally:
                ev.close_all()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
