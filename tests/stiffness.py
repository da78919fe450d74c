"""The model's stiffness (docs/model.md "Stiffness and explicit solvers"): the eigenvalues of
the velocity subsystem's exact Jacobian (the FMU's Model Exchange interface,
fmi2GetDirectionalDerivative; X, Y, psi add three zeros) at typical operating points, for both
lateral laws, and the largest explicit-Euler step that is stable there:
h < min over the eigenvalues of 2 (-Re lambda) / |lambda|^2 (|1 + h lambda| < 1).

    .venv/bin/python tests/stiffness.py --fmu dist/TrackedVehicle.fmu     # prints the table

tests/test_stiffness.py computes the same points and checks them against the closed forms.
"""
from __future__ import annotations

import argparse

import numpy as np

from tvharness.fmu import Fmu
from tvharness.linearize import linearize, operating_point, steady_state

#: Husky-like parameters (tvharness.borealtc.HUSKY's vehicle, docs/model.md "Lateral law 1")
HUSKY = {"m": 50.0, "r": 0.165, "b": 0.2775, "l": 0.256, "I": 5.95, "A": 0.05, "k": 0.025, "k_y": 0.025}

#: (name, parameters, steady inputs or None, point) — the point overrides the steady state
POINTS = [
    ("at rest, tracks stopped", {}, None, {}),
    ("creeping to rest, u = 1e-4 m/s, tracks stopped", {}, None, {"vx": 1e-4}),
    ("braking, u = 0.1 m/s, tracks stopped", {}, None, {"vx": 0.1}),
    ("paper 4/4 (steady)", {}, (4.0, 4.0), {}),
    ("paper 4/2 (steady turn)", {}, (4.0, 2.0), {}),
    ("Husky pivot -2/+2 rad/s (steady)", HUSKY, (-2.0, 2.0), {}),
]


def euler_limit(lam) -> float:
    """The largest h with |1 + h lambda| <= 1 for every eigenvalue (inf when none is negative)."""
    lim = [2.0 * -z.real / abs(z) ** 2 for z in lam if z.real < 0.0]
    return min(lim) if lim else float("inf")


def velocity_eigenvalues(lin) -> np.ndarray:
    """The eigenvalues of the (vx, vy, yaw_rate) block, fastest first."""
    k = [lin.state_names.index(s) for s in ("vx", "vy", "yaw_rate")]
    lam = np.linalg.eigvals(lin.A[np.ix_(k, k)])
    return lam[np.argsort(-np.abs(lam))]


def table(fmu_path: str, points=POINTS, laws=(0, 1)):
    """[(point name, lateral law, velocity eigenvalues, Euler limit, the modes' description)]."""
    rows = []
    with Fmu(fmu_path) as fmu:
        for name, params, steady, at in points:
            for law in laws:
                p = {**params, "lateral_law": law, "V0": 0.0}
                with fmu.model_exchange(p) as model:
                    base = {}
                    if steady:
                        base = steady_state(fmu, *steady, p, 30.0, tuple(model.state_names))
                        base.update(omega_L=steady[0], omega_R=steady[1], X=0.0, Y=0.0, psi=0.0)
                    x, u = operating_point(model, at, base)
                    lin = linearize(model, x, u, name)
                lam = velocity_eigenvalues(lin)
                rows.append((name, law, lam, euler_limit(lam), dict(zip(lin.state_names, lin.x))))
    return rows


def fmt_lam(z) -> str:
    if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
        return f"{z.real:.4g}"
    return f"{z.real:.4g} ± {abs(z.imag):.3g}i"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default="dist/TrackedVehicle.fmu")
    args = ap.parse_args()
    print("| point | lateral law | eigenvalues of (u, v, r) (1/s) | explicit Euler stable for h < |")
    print("|---|---|---|---|")
    seen = set()
    for name, law, lam, h, x in table(args.fmu):
        shown = []
        for z in lam:
            key = (round(z.real, 6), round(abs(z.imag), 6))
            if z.imag < 0 and (round(z.real, 6), round(-z.imag, 6)) in seen:
                continue
            seen.add(key)
            shown.append(fmt_lam(z))
        seen.clear()
        where = "" if "steady" not in name else f" (u = {x['vx']:.4g}, r = {x['yaw_rate']:.4g})"
        print(f"| {name}{where} | {law} | {', '.join(shown)} | {h * 1e3:.3g} ms |")


if __name__ == "__main__":
    main()
