"""Benchmark (not a test; `make bench` runs it): the 10-s paper manoeuvre
4/2 rad/s through fmpy, Model Exchange with fmpy's CVode against the
Co-Simulation FMU (its own default solver), same output interval (0.01 s and 0.1 s),
medians of interleaved runs. Prints a Markdown table.

    .venv/bin/python tests/bench_model_exchange.py [--fmu dist/TrackedVehicle.fmu] [--runs 7]
"""

import argparse
import statistics
import time

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fmu", default="dist/TrackedVehicle.fmu")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--output-interval", type=float, nargs="+", default=[0.01, 0.1])
    a = ap.parse_args()
    for dt in a.output_interval:
        bench(a, dt)


def bench(a, dt):
    md = read_model_description(a.fmu)
    d = extract(a.fmu)
    u = np.array([(0.0, 4.0, 2.0)], dtype=[("time", float), ("omega_L", float), ("omega_R", float)])
    common = dict(model_description=md, stop_time=10.0, output_interval=dt, input=u, output=["X", "Y", "psi"])
    cases = {
        "CS (default solver, rtol 1e-6)": dict(fmi_type="CoSimulation"),
        "ME, CVode rtol 1e-6": dict(fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-6),
        "ME, CVode rtol 1e-10": dict(fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10),
    }
    times = {k: [] for k in cases}
    final = {}
    for _ in range(a.runs):
        for k, kw in cases.items():
            t0 = time.perf_counter()
            r = simulate_fmu(d, **common, **kw)
            times[k].append(time.perf_counter() - t0)
            final[k] = (r["X"][-1], r["Y"][-1], r["psi"][-1])
    cs = statistics.median(times["CS (default solver, rtol 1e-6)"])
    print(f"\n| 10-s manoeuvre 4/2 via fmpy, output interval {dt:g} s | median wall time (ms) | / CS | final X, Y, psi |")
    print("|---|---|---|---|")
    for k in cases:
        m = statistics.median(times[k])
        print(f"| {k} | {1e3 * m:.1f} | {m / cs:.2f}x | {final[k][0]:.6f}, {final[k][1]:.6f}, {final[k][2]:.6f} |")
    print(f"({a.runs} interleaved runs each, FMU extracted once)")


if __name__ == "__main__":
    main()
