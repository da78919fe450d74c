"""``tvharness import <source> ...``: converters of public data sets into the experiment format.

Sources: ``borealtc`` (:func:`tvharness.borealtc.import_run`), ``rosbag`` (ROS 1 and ROS 2
bags: :mod:`tvharness.rosbag`).
"""
from __future__ import annotations

import sys

from .. import borealtc, rosbag
from ..errors import InputError
from .args import parse_params, say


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
    b.add_argument("--force", action="store_true",
                   help="overwrite existing files, and import logs whose clocks look wrong (a time step of a second "
                        "or more, logs that do not overlap in time), with a warning")
    b.add_argument("--note", help="a sentence added to the description (e.g. why this window)")
    b.set_defaults(func=run_import)
    add_rosbag_parser(src)


def run_import(args) -> int:
    r = borealtc.import_run(args.imu_csv, args.pro_csv, args.out, name=args.name, terrain=args.terrain, copy=args.copy,
                   window=args.window, time_offset=args.time_offset, clock=args.clock, force=args.force,
                   note=args.note, imu_decimate=args.imu_decimate)
    for d in r["doubts"]:
        print(f"warning: --force: {d}", file=sys.stderr)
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




def add_rosbag_parser(src):
    """``tvharness import rosbag BAG --out FILE.json`` (or ``--list``)."""
    r = src.add_parser("rosbag", help="one ROS bag (ROS 1 .bag; ROS 2 folder, .db3 or .mcap) -> FILE.json",
                       description="Convert a ROS bag into an experiment (docs/formats.md): IMU from "
                                   "sensor_msgs/Imu, track speeds from sensor_msgs/JointState or nav_msgs/Odometry, "
                                   "motor currents from a topic and two fields.")
    r.add_argument("bag", help="the bag: a ROS 1 .bag file, a ROS 2 bag folder (metadata.yaml), or its .db3/.mcap")
    r.add_argument("--list", action="store_true", help="print the bag's topics (type, messages, rate) and stop")
    r.add_argument("--out", help="the experiment metadata file to write (.json); the CSV files go beside it")
    r.add_argument("--preset", choices=sorted(rosbag.PRESETS),
                   help="a robot's topics, joints, wheel radius and parameters (husky: /imu/data, /joint_states "
                        "with front/rear_left/right_wheel, r = 0.165 m, currents from /status when present)")
    r.add_argument("--imu", metavar="TOPIC", help="the sensor_msgs/Imu topic")
    r.add_argument("--joints", metavar="TOPIC", help="the sensor_msgs/JointState topic of the wheels")
    r.add_argument("--left-joints", metavar="A,B", help="the left wheels' joints (default: the joints with "
                                                         "'left' in their name)")
    r.add_argument("--right-joints", metavar="C,D", help="the right wheels' joints (default: 'right' in the name)")
    r.add_argument("--wheel-radius", type=float, metavar="R", help="m: the joints' rad/s times R are the track "
                                                                    "speeds (also the vehicle's r)")
    r.add_argument("--odom", metavar="TOPIC", help="track speeds from a nav_msgs/Odometry topic instead")
    r.add_argument("--track-width", type=float, metavar="B", help="m: with --odom, v -/+ omega B/2")
    r.add_argument("--currents", metavar="TOPIC", help="the motor currents' topic")
    r.add_argument("--current-fields", metavar="LEFT,RIGHT",
                   help="their two fields (dotted paths), e.g. left_driver_current,right_driver_current")
    r.add_argument("--current-sense", choices=("signed", "magnitude", "motoring"),
                   help="what the currents measure (the experiment's currents.sense; default: signed)")
    r.add_argument("--time", choices=("header", "receive"), default="header",
                   help="the messages' header stamps (default) or the bag's receive times")
    r.add_argument("--terrain", help=f"{'|'.join(borealtc.TERRAINS)}: the terrain's guesses of mu_x, mu_y, phi")
    r.add_argument("--param", metavar="NAME=VALUE,...", help="vehicle parameters of the experiment (any FMU "
                                                             "parameter, e.g. m=50,b=0.28,l=0.26)")
    r.add_argument("--name", help="the experiment's name (default: the bag's name)")
    r.add_argument("--time-offset", default="auto",
                   help="seconds added to the wheel stream's time: 'auto' (estimated, default) or a number")
    r.add_argument("--clock", choices=("map", "offset"), default="map",
                   help="with --time-offset auto: 'map' (a drifting clock as a time map, default) or 'offset'")
    r.add_argument("--recorded-by", help="who recorded the bag (provenance; default: the bag's name)")
    r.add_argument("--licence", help="the data's licence, e.g. CC0-1.0 (provenance; default: not stated)")
    r.add_argument("--force", action="store_true", help="overwrite existing files")
    r.add_argument("--note", help="a sentence added to the description")
    r.set_defaults(func=run_rosbag)


def run_rosbag(args) -> int:
    if args.list:
        rows = rosbag.list_topics(args.bag)
        print(f"{args.bag}: {len(rows)} topic(s)")
        w = max([len(r["topic"]) for r in rows] + [5])
        wt = max([len(r["type"]) for r in rows] + [4])
        print(f"  {'topic':<{w}}  {'type':<{wt}}  {'messages':>8}  {'rate':>9}")
        for r in rows:
            rate = f"{r['rate_hz']:.2f} Hz" if r["rate_hz"] == r["rate_hz"] else "-"
            print(f"  {r['topic']:<{w}}  {r['type']:<{wt}}  {r['count']:>8}  {rate:>9}")
        return 0
    if not args.out:
        raise InputError("import rosbag: give --out FILE.json (or --list to see the bag's topics)")
    sel = rosbag.select(args.preset, args.imu, args.joints, args.odom, args.left_joints, args.right_joints,
                        args.wheel_radius, args.track_width, args.currents, args.current_fields, args.time)
    r = rosbag.import_bag(args.bag, args.out, sel, terrain=args.terrain, params=parse_params(args.param),
                          name=args.name, time_offset=args.time_offset, clock=args.clock, force=args.force,
                          note=args.note, recorded_by=args.recorded_by, licence=args.licence,
                          current_sense=args.current_sense,
                          progress=lambda n, total: say(f"import rosbag: {n:,} of {total:,} messages read"))
    counts = ", ".join(f"{k} {n}" for k, n in r["counts"].items())
    print(f"{r['metadata']}: experiment '{r['name']}', {r['duration']:.1f} s ({counts} messages)")
    print(f"  lag of the gyro behind the wheel stream: {r['lag'].text()}")
    tm = r["time_map"]
    if tm.knots:
        print(f"  time map of the wheel stream: {tm.how}; offset {tm.knots[0][1]:+.2f} s at {tm.knots[0][0]:g} s "
              f"to {tm.knots[-1][1]:+.2f} s at {tm.knots[-1][0]:g} s (drift {tm.drift:+.2f} s)")
    else:
        print(f"  time offset of the wheel stream: {r['time_offset']:+.2f} s")
    print(f"  motor currents: {r['currents']}")
    print(f"  reconstruction: {r['reconstruction']}")
    if not tm.knots and (not r["lag"].identifiable or r["lag"].notes):
        print(f"warning: {r['metadata']}: time alignment: {r['lag'].text()}", file=sys.stderr)
    return 0
