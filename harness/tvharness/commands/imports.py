"""``tvharness import <source> ...``: converters of public data sets into the experiment format.

Sources: ``borealtc`` (:func:`tvharness.borealtc.import_run`).
"""
from __future__ import annotations

import sys

from .. import borealtc


def add_parser(sub):
    add_import_parser(sub)


def add_import_parser(sub):
    """``tvharness import borealtc IMU_CSV PRO_CSV --out FILE.json``."""
    p = sub.add_parser("import", help="convert recorded runs of a public data set into the experiment format")
    src = p.add_subparsers(dest="source", required=True)
    b = src.add_parser("borealtc", help="one BorealTC run (imu_XX.csv, pro_XX.csv) -> FILE.json")
    b.add_argument("imu_csv", help="the run's imu_XX.csv (100 Hz IMU)")
    b.add_argument("pro_csv", help="the run's pro_XX.csv (wheel speeds and motor currents)")
    b.add_argument("--out", required=True, help="the experiment metadata file to write (.json)")
    b.add_argument("--name", help="the experiment's name (default: borealtc_<terrain>_<XX>, with the window: "
                                  "borealtc_<terrain>_<XX>_<T0>-<T1>s)")
    b.add_argument("--terrain", help=f"{'|'.join(borealtc.TERRAINS)} (default: the files' folder name)")
    b.add_argument("--copy", action="store_true",
                   help="write converted copies of the logs next to FILE.json (fewer digits, the unused "
                        "gyro x/y dropped) instead of pointing at the originals")
    b.add_argument("--imu-decimate", type=int, default=1, metavar="N",
                   help="with --copy: the IMU copy keeps the mean of every N samples (2: 100 -> 50 Hz, half the size)")
    b.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"),
                   help="with --copy: keep only T0..T1 s (the IMU's clock)")
    b.add_argument("--time-offset", default="auto",
                   help="seconds added to the wheel log's time: 'auto' (the estimated lag when identifiable, "
                        "default) or a number")
    b.add_argument("--clock", choices=("map", "offset"), default="map",
                   help="with --time-offset auto: 'map' (default) the wheel log's drifting clock as a time map "
                        "(the lag on 20-s windows; docs/harness.md), 'offset' one constant offset")
    b.add_argument("--force", action="store_true", help="overwrite existing files")
    b.add_argument("--note", help="a sentence added to the description (e.g. why this window)")
    b.set_defaults(func=run_import)


def run_import(args) -> int:
    r = borealtc.import_run(args.imu_csv, args.pro_csv, args.out, name=args.name, terrain=args.terrain, copy=args.copy,
                   window=args.window, time_offset=args.time_offset, clock=args.clock, force=args.force,
                   note=args.note, imu_decimate=args.imu_decimate)
    lag = r["lag"]
    print(f"{r['metadata']}: experiment '{r['name']}', {r['duration']:.1f} s")
    print(f"  lag of the gyro behind the wheel log: {lag.text()}")
    tm = r["time_map"]
    if tm.knots:
        print(f"  time map of the wheel log: {tm.how}; offset {tm.knots[0][1]:+.2f} s at {tm.knots[0][0]:g} s to "
              f"{tm.knots[-1][1]:+.2f} s at {tm.knots[-1][0]:g} s (drift {tm.drift:+.2f} s)")
    else:
        print(f"  time offset of the wheel log: {r['time_offset']:+.2f} s")
    print(f"  reconstruction: {r['reconstruction']}")
    ac = r["auto_check"]
    print(f"  stationary 'auto' would find rest at {ac['window_s'][0]:g} to {ac['window_s'][1]:g} s: "
          f"{ac['verdict']} (wheels turning for {ac['tracks_moving_s']:g} s of it)")
    if not tm.knots and (not lag.identifiable or lag.notes):
        print(f"warning: {r['metadata']}: time alignment: {lag.text()}", file=sys.stderr)
    return 0


