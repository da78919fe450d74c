"""Benchmark (not a test): one calibration of 5 parameters on 3 runs of 60 s (target: under 2 min
on 2 cores).

    .venv/bin/python tests/bench_calibrate.py [--fmu dist/TrackedVehicle.fmu] [--workers N] [--serial]

The three runs are 60-s pieces of the shipped BorealTC asphalt runs (data/borealtc): 05a
(0-60 s) and 01 cut to 135-195 s and 195-255 s, written to a temporary folder (the CSV rows of
the piece, the metadata's levelling window and V0 set to the piece). The definition is the
default one (free mu_y, k_y, phi, k, I with their default bounds; yaw-rate objective, soft_l1;
3 starts of at most 60 evaluations). Prints the wall time of the whole command, of the fit,
the number of evaluations and simulations and the time per simulated second; with --serial
also the same calibration in one process (--workers 0), and the ratio.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data" / "borealtc"
PIECES = [("asphalt_05a", None, None), ("asphalt_01", 135.0, 195.0), ("asphalt_01", 195.0, 255.0)]


def cut(stem: str, t0, t1, dest: Path) -> str:
    meta = json.loads((DATA / f"{stem}.json").read_text())
    if t0 is None:
        for p in DATA.glob(stem + ".*"):
            (dest / p.name).write_bytes(p.read_bytes())
        return f"{stem}.json"
    name = f"{stem}_{t0:g}-{t1:g}"
    for fid, f in meta["files"].items():
        off = float(f.get("time_offset", 0.0))
        src = DATA / f["path"]
        with open(src, newline="") as fh:
            rows = list(csv.reader(fh))
        keep = [rows[0]] + [r for r in rows[1:] if t0 <= float(r[0]) + off <= t1]
        f["path"] = f"{name}.{fid}.csv"
        with open(dest / f["path"], "w", newline="") as fh:
            csv.writer(fh).writerows(keep)
        if fid == meta["inputs"]["file"]:
            h = keep[0]
            first = keep[1]
            v0 = (float(first[h.index(meta["inputs"]["left"])]) + float(first[h.index(meta["inputs"]["right"])])) / 2
    meta["name"] = f"{meta['name']}_bench_{t0:g}-{t1:g}"
    meta["reconstruction"]["stationary"] = [t0, t1]
    meta["vehicle"]["parameters"]["V0"] = v0
    meta["description"] += f" Benchmark piece {t0:g}-{t1:g} s (tests/bench_calibrate.py)."
    (dest / f"{name}.json").write_text(json.dumps(meta, indent=1))
    return f"{name}.json"


def calibrate(d: Path, fmu: str, workers) -> tuple[float, dict]:
    out = d / f"out_w{workers}"
    cmd = [sys.executable, "-m", "tvharness", "calibrate", "bench.toml", "--fmu", fmu, "--out", str(out),
           "--no-progress"] + ([] if workers is None else ["--workers", str(workers)])
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode not in (0, 1):
        sys.exit(f"bench_calibrate: calibrate exited {r.returncode}:\n{r.stderr}")
    return wall, json.loads((out / "summary.json").read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=os.environ.get("TV_FMU", str(REPO / "dist" / "TrackedVehicle.fmu")))
    ap.add_argument("--workers", type=int, default=None, help="default: calibrate's (the CPU count)")
    ap.add_argument("--serial", action="store_true", help="also in one process, for the ratio")
    a = ap.parse_args()
    a.fmu = str(Path(a.fmu).resolve())
    with tempfile.TemporaryDirectory(prefix="bench_calibrate_") as tmp:
        d = Path(tmp)
        names = [cut(s, t0, t1, d) for s, t0, t1 in PIECES]
        (d / "bench.toml").write_text("experiments = [" + ", ".join(f'"{n}"' for n in names) + "]\n")
        runs = []
        for w in [a.workers] + ([0] if a.serial else []):
            wall, s = calibrate(d, a.fmu, w)
            runs.append((w, wall, s))
            print(f"calibrate, 5 parameters ({', '.join(s['parameters'])}) on 3 runs of 60 s, workers "
                  f"{'default' if w is None else w} ({s['where']}): {wall:.1f} s wall (fit {s['fit_wall_s']:.1f} s), "
                  f"{s['evaluations']} evaluations, {s['simulations']} simulations "
                  f"({1e3 * s['fit_wall_s'] / max(s['simulations'], 1):.1f} ms of fit wall time per simulation), "
                  f"status {s['status']}; target < 120 s: {'met' if wall < 120 else 'NOT met'}")
        if len(runs) == 2:
            print(f"parallel / serial wall time: {runs[0][1] / runs[1][1]:.2f}")
        print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
