"""Metadata for the two BorealTC runs (real data, CC0; see ../shared/data/borealtc/SOURCE.md).

The data are not in the repository: :func:`write_metadata` writes a
``tvharness-experiment/1`` file per run into a folder of your choice, with paths
to the CSV files relative to that folder.  Then ``python -m tvharness validate
<folder> --fmu dist/TrackedVehicle.fmu --out out/borealtc``.

The vehicle is a Clearpath Husky A200 (skid-steer, modelled as a tracked vehicle
with the contact spread over the wheelbase).  Parameter overrides, and which are
guesses:

- m = 50 kg (about 50 kg, SOURCE.md), r = 0.165 m wheel radius (SOURCE.md; only
  converts the logged surface speeds to rad/s), b = 0.2775 m (half of the 0.555 m
  track width, SOURCE.md);
- l = 0.256 m: half the Husky's 0.512 m wheelbase (Clearpath spec sheet value, from memory);
- I = 5.95 kg m^2: a uniform 0.99 x 0.67 m box of 50 kg, m (L^2 + W^2) / 12 (guess);
- A = 0.05 m^2 total contact (guess; F_max = A c + m g tan(phi) barely depends on it);
- k = 0.025 m shear modulus (guess, scaled with the contact length);
- mu_x, mu_y: asphalt 0.05 / 0.60, sandy loam 0.10 / 0.50 (guesses);
- V0 = mean of the first logged velL, velR: the robot is already rolling at t = 0.

There is no ground-truth pose, so the comparison is on the IMU signals (yaw rate,
ax, ay; metrics rmse_yaw_rate, rmse_ax, rmse_ay) and is report-only (gate false).
The robot moves from the first sample, so no window is at rest: bias and gravity
(levelling) come from the whole-run mean of the accelerometer (the run starts and
ends at about the same speed, so its mean acceleration is about zero); the gyro
bias is not removed (a whole-run mean would remove the real net turning).
"""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from .experiment import FORMAT

RUNS = {
    "borealtc_asphalt": ("ASPHALT", "00", {"mu_x": 0.05, "mu_y": 0.60}),
    "borealtc_sandy_loam": ("SANDY_LOAM", "01", {"mu_x": 0.10, "mu_y": 0.50}),
}
HUSKY = {"m": 50.0, "r": 0.165, "b": 0.2775, "l": 0.256, "I": 5.95, "A": 0.05, "k": 0.025}


def default_data_dir(repo_root=None) -> Path:
    """``$TV_BOREALTC`` or ``<repo>/../shared/data/borealtc``."""
    if os.environ.get("TV_BOREALTC"):
        return Path(os.environ["TV_BOREALTC"])
    root = Path(repo_root) if repo_root else Path(__file__).resolve().parents[2]
    return root.parent / "shared" / "data" / "borealtc"


def _first_row(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        return next(r)


def write_metadata(data_dir, out_dir) -> list[Path]:
    data_dir, out_dir = Path(data_dir).resolve(), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (folder, idx, terrain) in RUNS.items():
        imu = data_dir / folder / f"imu_{idx}.csv"
        pro = data_dir / folder / f"pro_{idx}.csv"
        row = _first_row(pro)
        v0 = 0.5 * (float(row["velL"]) + float(row["velR"]))
        rel = lambda p: os.path.relpath(p, out_dir.resolve())
        t_end = None
        with open(imu) as f:
            for line in f:
                pass
            t_end = float(line.split(",")[0])
        meta = {
            "format": FORMAT, "name": name, "manoeuvre": f"teleoperated drive on {folder.lower().replace('_', ' ')}",
            "description": f"BorealTC run {folder}/{idx}: Husky A200, 100 Hz IMU and 6.5 Hz wheel log "
                           "(separate time stamps, shared origin). No ground-truth pose: compared on "
                           "yaw rate and accelerations.",
            "vehicle": {"name": "Clearpath Husky A200 (skid-steer)",
                        "parameters": {**HUSKY, **terrain, "V0": round(v0, 6)},
                        "note": "see tvharness/borealtc.py for which values are guesses"},
            "provenance": {"kind": "real", "recorded_by": "LaRocque et al., BorealTC dataset (Université Laval)",
                           "licence": "CC0-1.0", "source": "github.com/norlab-ulaval/BorealTC data/borealtc",
                           "citation": "arXiv:2403.16877"},
            "files": {
                "imu": {"path": rel(imu), "units": {"time": "s", "wx": "rad/s", "wy": "rad/s", "wz": "rad/s",
                                                     "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2"}},
                "pro": {"path": rel(pro), "units": {"time": "s", "curL": "A", "curR": "A", "velL": "m/s",
                                                     "velR": "m/s"}},
            },
            "inputs": {"file": "pro", "time": "time", "left": "velL", "right": "velR", "source": "measured",
                       "interpolation": "linear"},
            "imu": {"file": "imu", "time": "time", "ax": "ax", "ay": "ay", "az": "az", "gz": "wz",
                    "gravity": "included"},
            "trajectory": "none",
            "reconstruction": {"method": "gyro", "stationary": [0.0, t_end], "at_rest": False,
                               "gyro_bias": "none", "lowpass_hz": 2.0, "end_at_rest": False},
            "acceptance": {"gate": False, "thresholds": {"rmse_yaw_rate": 0.2},
                           "rationale": "report only: guessed vehicle parameters and no pose ground truth; "
                                        "the threshold is informative, never fails CI"},
        }
        p = out_dir / f"{name}.json"
        p.write_text(json.dumps(meta, indent=2, ensure_ascii=False) + "\n")
        paths.append(p)
    return paths


def add_parser(sub):
    p = sub.add_parser("borealtc", help="run the model against the two real BorealTC runs "
                                        "(report only: no pose ground truth, no gate)")
    p.add_argument("--data", default=None,
                   help="the BorealTC folder (default: $TV_BOREALTC or <repo>/../shared/data/borealtc)")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu")
    p.add_argument("--out", required=True, help="report folder: a new one, or a previous report of this "
                                                "command (replaced atomically); never the data's folder")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    """Write the metadata into a temporary folder and validate it, report-only."""
    import argparse
    import sys
    import tempfile

    from . import validate
    from .errors import EXIT_BAD_INPUT

    data = Path(args.data) if args.data else default_data_dir()
    if not (data / "ASPHALT").is_dir():
        print(f"error: no BorealTC data at {data} (expected ASPHALT/ and SANDY_LOAM/)", file=sys.stderr)
        return EXIT_BAD_INPUT
    with tempfile.TemporaryDirectory(prefix="tv-borealtc-") as tmp:
        write_metadata(data, tmp)
        return validate.run(argparse.Namespace(
            paths=[tmp], fmu=args.fmu, reference_model=False, out=args.out,
            no_gate=True, no_progress=args.no_progress, command_name="borealtc", extra_inputs=[data]))
