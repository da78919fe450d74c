"""Why the calibrated FMU loses to B_eff on sandy loam's held-out moving turn 09b.

Reproduce (after `make calibrate`): .venv/bin/python docs/figures/sandy_loam_09b.py
Reads out/calibrate/sandy_loam/params.toml and the shipped runs (data/borealtc); prints,
per sandy-loam window, the yaw-rate RMSE of B_eff and of the calibrated FMU split into
bias (mean error after the first 2 s) and the floor (RMSE of the best constant = the
std of the measured yaw rate: every model driven by constant track speeds predicts a
constant), and writes docs/figures/sandy_loam_09b.png.
"""
import sys
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "harness"))
from tvharness.calibrate import data as cdata  # noqa: E402
from tvharness.experiment import load_experiment  # noqa: E402
from tvharness.fmu import FmuRunner, plan  # noqa: E402

FMU = ROOT / "dist/TrackedVehicle.fmu"
P = tomllib.load(open(ROOT / "out/calibrate/sandy_loam/params.toml", "rb"))
theta, B_eff = P["parameters"], P["baselines"]["B_eff"]
NAMES = {"03": "03 pivot (train)", "09a": "09a moving turn (train)", "02": "02 pivot (held out)",
         "13": "13 pivot (held out)", "09b": "09b moving turn (held out)"}
runner = FmuRunner(str(FMU), instance_name="figure")


def simulate(run, params):
    p = plan(run.t_in, run.omega_L, run.omega_R, interpolation=run.interpolation, t_out=run.t)
    return np.array(runner.run(p, params={**run.params, **params}, outputs=("yaw_rate",))["yaw_rate"])


rows, series = [], {}
for n in NAMES:
    run = cdata.prepare(load_experiment(ROOT / f"data/borealtc/sandy_loam_{n}.json", fmu=str(FMU)), 10.0)
    m = run.meas["yaw_rate"]
    vl, vr = run.surface_speeds()
    pred = {"B_eff": (vr - vl) / B_eff, "FMU calibrated": simulate(run, theta)}
    s = run.t >= run.t[0] + 2.0
    row = [NAMES[n], f"{((vl + vr) / 2).mean():.3f}", f"{(vr - vl).mean():.3f}", f"{m[s].mean():.4f}",
           f"{m.std():.4f}"]
    for k, p in pred.items():
        e = p - m
        row += [f"{np.sqrt(np.mean(e ** 2)):.4f}", f"{e[s].mean():+.4f}"]
    rows.append(row)
    series[n] = (run.t, m, pred, (vr - vl).mean())
print("| window | u [m/s] | dv [m/s] | measured mean [rad/s] | floor (std) | B_eff RMSE | B_eff bias "
      "| FMU RMSE | FMU bias |")
print("|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print("| " + " | ".join(r) + " |")

# the tilt: 2-s moving means of the raw IMU (gravity included), yaw rate against g_x/g, g_y/g
print("\ntilt (2-s moving means of the raw IMU): wz = c0 + c1 g_x/g + c2 g_y/g")
for n in NAMES:
    imu = np.genfromtxt(ROOT / f"data/borealtc/sandy_loam_{n}.imu.csv", delimiter=",", names=True)
    k = np.ones(200) / 200
    gx, gy, wz = (np.convolve(imu[c], k, mode="same")[200:-200] for c in ("ax", "ay", "wz"))
    A = np.c_[np.ones_like(gx), gx / 9.81, gy / 9.81]
    c = np.linalg.lstsq(A, wz, rcond=None)[0]
    r2 = 1 - np.sum((wz - A @ c) ** 2) / np.sum((wz - wz.mean()) ** 2)
    tilt = np.degrees(np.arcsin(np.mean(np.hypot(gx, gy)) / 9.81))
    print(f"{NAMES[n]}: tilt {tilt:.1f} deg, c = {c[0]:.3f}, {c[1]:+.2f}, {c[2]:+.2f}, R2 {r2:.2f}")

import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(1, 3, figsize=(16, 4.6))
for n, c in (("09a", "C0"), ("09b", "C3")):
    t, m, pred, _ = series[n]
    ax[0].plot(t, m, color=c, lw=0.8, label=f"measured {n}")
    ax[0].plot(t, pred["B_eff"], "k--", lw=1.2, label="B_eff" if n == "09a" else None)
    ax[0].plot(t, pred["FMU calibrated"], color="C2", lw=1.5, label="FMU calibrated" if n == "09a" else None)
    s = t >= t[0] + 2.0
    ax[0].hlines(m[s].mean(), t[s][0], t[-1], color=c, lw=2.5, label=f"mean {n} {m[s].mean():.3f}")
ax[0].axvline(11.0, color="grey", ls=":")
ax[0].set(title="run 09: one moving turn, the same track speeds\n09a (0-11 s) trained, 09b (11-21 s) held out",
          xlabel="t [s]", ylabel="yaw rate [rad/s]")
ax[0].legend(fontsize=7, loc="lower left")
t, m, pred, _ = series["03"]
ax[1].plot(t, m, color="C0", lw=0.8, label="measured")
ax[1].plot(t, pred["B_eff"], "k--", lw=1.2, label="B_eff")
ax[1].plot(t, pred["FMU calibrated"], color="C2", lw=1.5, label="FMU calibrated")
ax[1].set(title="training pivot 03 (40 s)", xlabel="t [s]", ylabel="yaw rate [rad/s]")
ax[1].legend(fontsize=7)
# yaw rate per track-speed difference in 2-s blocks: the spread within one window
for i, (n, lab) in enumerate(NAMES.items()):
    t, m, pred, dv = series[n]
    blocks = [m[(t >= a) & (t < a + 2)].mean() / dv for a in np.arange(t[0], t[-1] - 1.99, 2.0)]
    ax[2].plot(np.full(len(blocks), i) + np.linspace(-0.15, 0.15, len(blocks)), blocks, "o", ms=4,
               color="C0" if "train" in lab else "C3")
    ax[2].plot([i - 0.3, i + 0.3], [np.mean(m[t >= t[0] + 2]) / dv] * 2, color="k", lw=2)
    ax[2].plot([i - 0.3, i + 0.3], [np.mean(pred["FMU calibrated"][t >= t[0] + 2]) / dv] * 2, color="C2", lw=2)
ax[2].axhline(1 / B_eff, color="k", ls="--", lw=1, label=f"1/B_eff = {1 / B_eff:.3f} 1/m")
ax[2].set_xticks(range(len(NAMES)), [k for k in NAMES], fontsize=8)
ax[2].set(title="yaw rate / dv in 2-s blocks (blue: train, red: held out)\nblack: window mean, green: FMU",
          ylabel="[1/m]")
ax[2].legend(fontsize=7)
fig.tight_layout()
out = ROOT / "docs/figures/sandy_loam_09b.png"
fig.savefig(out, dpi=90)
print(f"wrote {out.relative_to(ROOT)}")
