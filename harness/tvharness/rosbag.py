"""ROS bags in the experiment format: ``tvharness import rosbag BAG --out FILE.json``.

Reads ROS 1 bags (``.bag``) and ROS 2 bags (a folder with ``metadata.yaml``, or one
``.db3`` / ``.mcap`` file: sqlite3 and MCAP storage) with the ``rosbags`` library (pure
Python, no ROS installation), and writes one ``tvharness-experiment/1`` run: the
metadata ``FILE.json`` and the CSV files beside it, ``FILE.imu.csv`` (100 Hz IMU, or
whatever the bag has), ``FILE.pro.csv`` (track speeds; motor currents when they share
the wheel stream's stamps) and ``FILE.cur.csv`` (motor currents on stamps of their own).

What is read:

- **IMU**: ``sensor_msgs/Imu`` (``angular_velocity``, ``linear_acceleration``; gravity
  included, as the message defines it); the yaw rate is ``angular_velocity.z``.
- **Track speeds**, one of
  - ``sensor_msgs/JointState``: the wheel joints of each side averaged (rad/s) times the
    wheel radius (m/s: the track surface speed, which the experiment divides by the
    vehicle's ``r``); the sides named by ``--left-joints``/``--right-joints``, or, when
    neither is given, by the joint names (``left``/``right`` in the name: a joint whose
    name says neither or both is an error naming it);
  - ``nav_msgs/Odometry``: ``v -/+ omega B / 2`` from ``twist.twist.linear.x`` and
    ``angular.z`` with the track width ``B`` (``--track-width``) the robot's odometry uses.
- **Motor currents** (optional): a topic and two numeric fields (left, right; dotted paths
  into the message), e.g. ``husky_msgs/HuskyStatus`` ``left_driver_current``.
- **Time**: each message's header stamp (default) or the bag's receive time
  (``--time receive``); the stamps of a topic must increase. The origin (time 0 of the
  CSV files) is the earliest first stamp of the streams read; it is recorded. The wheel
  stream's clock against the IMU's is decided as for the CSV importer
  (:func:`tvharness.borealtc.wheel_clock`: the lag, the time map of a drifting clock,
  ``--time-offset``, ``--clock``); the currents' stream gets the wheel stream's map (the
  same motor controller).
- **Vehicle**: ``--preset husky`` gives the Clearpath Husky's topics, joints, wheel
  radius and parameters (those of :mod:`tvharness.borealtc`, with ``--terrain``'s
  guesses); otherwise ``--param`` (any FMU parameter) and the wheel radius as ``r``.

Every bad bag is an :class:`~tvharness.errors.InputError` naming the topic or the joint,
raised before anything is written: a missing topic (the bag's topics listed), a wrong
message type, a topic without messages, a bag that cannot be read or ends inside a
message (truncated), stamps that do not increase, a joint named twice in one message, a
joint of neither side, a field that is not a number.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import borealtc, scratch, textio
from .errors import InputError
from .experiment import FORMAT
from .outdir import check_parent

IMU = "sensor_msgs/msg/Imu"
JOINT_STATE = "sensor_msgs/msg/JointState"
ODOMETRY = "nav_msgs/msg/Odometry"
COMMAND = "tvharness import rosbag"
#: a stream needs at least this many messages
MIN_MESSAGES = 10
#: a long bag reports its reading every this many messages
PROGRESS_EVERY = 50_000

#: husky_msgs/HuskyStatus (Clearpath's husky_msgs; ROS 1 md5 fd724379c53d89ec4629be3b235dc10d): used to
#: decode /status only when the bag carries no definition of its own types (ROS 2 bags before rosbag2 v8)
HUSKY_STATUS_MSG = """std_msgs/Header header
uint32 uptime
float64 ros_control_loop_freq
float64 mcu_and_user_port_current
float64 left_driver_current
float64 right_driver_current
float64 battery_voltage
float64 left_driver_voltage
float64 right_driver_voltage
float64 left_driver_temp
float64 right_driver_temp
float64 left_motor_temp
float64 right_motor_temp
uint16 capacity_estimate
float64 charge_estimate
bool timeout
bool lockout
bool e_stop
bool ros_pause
bool no_battery
bool current_limit
"""
HUSKY_STATUS = "husky_msgs/msg/HuskyStatus"


@dataclass(frozen=True)
class Preset:
    """A robot's topics, joints, wheel radius and vehicle parameters."""

    name: str
    imu: str
    joints: str
    left: tuple
    right: tuple
    radius: float
    currents: str
    current_fields: tuple
    vehicle: dict
    vehicle_name: str


PRESETS = {
    "husky": Preset("husky", "/imu/data", "/joint_states", ("front_left_wheel", "rear_left_wheel"),
                    ("front_right_wheel", "rear_right_wheel"), 0.165, "/status",
                    ("left_driver_current", "right_driver_current"), dict(borealtc.HUSKY),
                    "Clearpath Husky A200 (skid-steer)"),
}


@dataclass
class Selection:
    """What to read from a bag (the command's options, checked by :func:`select`)."""

    imu: str
    wheels: str
    wheel_kind: str                      # "joints" | "odom"
    left: tuple | None = None            # joint names; None: by name ("left"/"right")
    right: tuple | None = None
    radius: float | None = None          # joints: the wheel radius (m)
    track_width: float | None = None     # odom: the track width B (m)
    currents: str | None = None
    current_fields: tuple | None = None
    currents_optional: bool = False      # a preset's currents: used when the bag has them
    time: str = "header"                 # "header" | "receive"
    preset: Preset | None = None


def _names(text, what, noun="joint") -> tuple | None:
    if text is None:
        return None
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        raise InputError(f"{what}: give one or more {noun} names, comma-separated")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(f"{what}: {noun} {dup} is given twice")
    return names


def _positive(x, what) -> float | None:
    if x is None:
        return None
    x = float(x)
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{what} must be a finite number > 0 (m), got {x:g}")
    return x


def select(preset=None, imu=None, joints=None, odom=None, left_joints=None, right_joints=None, wheel_radius=None,
           track_width=None, currents=None, current_fields=None, time="header") -> Selection:
    """The :class:`Selection` of the options (a preset's values under the ones given);
    InputError for a combination that cannot work."""
    p = None
    if preset is not None:
        if preset not in PRESETS:
            raise InputError(f"--preset {preset}: unknown (known: {', '.join(PRESETS)})")
        p = PRESETS[preset]
    if time not in ("header", "receive"):
        raise InputError(f"--time must be 'header' or 'receive', got {time!r}")
    if joints is not None and odom is not None:
        raise InputError("--joints and --odom: give one source of track speeds")
    left, right = _names(left_joints, "--left-joints"), _names(right_joints, "--right-joints")
    if (left is None) != (right is None):
        raise InputError("--left-joints and --right-joints go together (or neither: the sides by the joint names)")
    if left and right and set(left) & set(right):
        raise InputError(f"joint {sorted(set(left) & set(right))[0]} is given for both sides")
    radius, width = _positive(wheel_radius, "--wheel-radius"), _positive(track_width, "--track-width")
    imu = imu or (p.imu if p else None)
    if imu is None:
        raise InputError("no IMU topic: give --imu TOPIC (sensor_msgs/Imu) or --preset (see --list for the topics)")
    if odom is not None:
        if width is None:
            if p is None:
                raise InputError("--odom needs --track-width B (m: the width the robot's odometry uses)")
            width = 2.0 * float(p.vehicle["b"])
        sel = Selection(imu, odom, "odom", track_width=width)
    else:
        topic = joints or (p.joints if p else None)
        if topic is None:
            raise InputError("no track speeds: give --joints TOPIC (sensor_msgs/JointState) or --odom TOPIC "
                             "(nav_msgs/Odometry), or --preset")
        if left is None and p is not None and joints is None:
            left, right = p.left, p.right
        radius = radius or (p.radius if p else None)
        if radius is None:
            raise InputError("--joints needs --wheel-radius R (m): the joints' rad/s times R are the track speeds")
        sel = Selection(imu, topic, "joints", left, right, radius=radius)
    fields = _names(current_fields, "--current-fields", "field")
    if fields is not None and len(fields) != 2:
        raise InputError("--current-fields: two fields, LEFT,RIGHT (e.g. left_driver_current,right_driver_current)")
    if currents is not None:
        if fields is None and p is None:
            raise InputError("--currents needs --current-fields LEFT,RIGHT")
        sel.currents, sel.current_fields = currents, fields or p.current_fields
    elif p is not None:
        sel.currents, sel.current_fields, sel.currents_optional = p.currents, fields or p.current_fields, True
    sel.time, sel.preset = time, p
    return sel


# --------------------------------------------------------------------------- opening and listing
class Bag:
    """An open bag (``with Bag(path) as b``): rosbags' AnyReader, every failure an InputError
    naming the bag."""

    def __init__(self, path):
        self.path = Path(path)
        self.reader = None

    def __enter__(self):
        from rosbags.highlevel import AnyReader, AnyReaderError

        p = self.path
        if not p.exists():
            raise InputError(f"{p}: no such bag")
        if p.is_dir() and not (p / "metadata.yaml").is_file():
            raise InputError(f"{p}: a folder without metadata.yaml: not a ROS 2 bag (give the bag's folder, or "
                             "its .db3 or .mcap file)")
        if p.is_file() and p.suffix.lower() not in (".bag", ".db3", ".mcap"):
            raise InputError(f"{p}: not a ROS bag by its name (.bag: ROS 1; .db3, .mcap or a folder: ROS 2)")
        try:
            self.reader = AnyReader([p], default_typestore=_default_typestore(p.suffix.lower() == ".bag"))
            self.reader.open()
        except (AnyReaderError, OSError, ValueError, KeyError, IndexError, EOFError) as e:
            raise InputError(f"{p}: cannot read the bag ({_reason(e)}): truncated, or not a ROS bag?") from None
        except Exception as e:  # the storage libraries' own errors (apsw, zstd, lz4, the MCAP parser)
            raise InputError(f"{p}: cannot read the bag ({type(e).__name__}: {_reason(e)}): truncated, or not "
                             "a ROS bag?") from None
        return self

    def __exit__(self, *exc):
        try:
            self.reader.close()
        except Exception:  # noqa: BLE001 (closing a broken bag says nothing more)
            pass
        return False

    def topics(self) -> dict:
        """``{topic: (type, count)}``."""
        return {t: (normal_type(i.msgtype or "?"), int(i.msgcount)) for t, i in self.reader.topics.items()}

    def connections(self, topic):
        return [c for c in self.reader.connections if c.topic == topic]


def _reason(e) -> str:
    s = " ".join(str(a) for a in getattr(e, "args", ()) if a) or type(e).__name__
    return s[:300]


def _default_typestore(ros1: bool):
    """The standard message types (and husky_msgs' HuskyStatus) for a bag that carries no
    definitions of its own."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(HUSKY_STATUS_MSG, HUSKY_STATUS))
    return ts


def normal_type(t: str) -> str:
    """``sensor_msgs/Imu`` and ``sensor_msgs/msg/Imu`` alike as the latter."""
    parts = t.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else t


def list_topics(path) -> list[dict]:
    """Every topic of the bag: ``{"topic", "type", "count", "rate_hz", "span_s"}`` (the rate
    from the receive times)."""
    with Bag(path) as b:
        rows = {t: {"topic": t, "type": ty, "count": n, "first": None, "last": None} for t, (ty, n) in b.topics().items()}
        try:
            for conn, ts, _ in b.reader.messages():
                r = rows[conn.topic]
                r["first"] = ts if r["first"] is None else r["first"]
                r["last"] = ts
        except Exception as e:  # noqa: BLE001 (a truncated bag: the third-party readers' own errors)
            raise InputError(f"{b.path}: the bag cannot be read to its end ({_reason(e)}): truncated?") from None
    out = []
    for r in sorted(rows.values(), key=lambda r: r["topic"]):
        span = (r["last"] - r["first"]) * 1e-9 if r["first"] is not None else 0.0
        rate = (r["count"] - 1) / span if span > 0 else math.nan
        out.append({"topic": r["topic"], "type": r["type"], "count": r["count"], "rate_hz": rate, "span_s": span})
    return out


# --------------------------------------------------------------------------- reading the streams
@dataclass
class Stream:
    """One topic's samples: stamps (int ns) and columns."""

    topic: str
    type: str
    stamps: list = field(default_factory=list)
    cols: dict = field(default_factory=dict)

    def add(self, stamp: int, **values):
        self.stamps.append(stamp)
        for k, v in values.items():
            self.cols.setdefault(k, []).append(v)


def _field(msg, path: str, topic: str):
    obj = msg
    for part in path.split("."):
        if not hasattr(obj, part):
            have = [n for n in getattr(type(obj), "__dataclass_fields__", {})]
            raise InputError(f"{topic}: its messages have no field {path!r} (at {part!r}; fields there: "
                             f"{', '.join(have) or 'none'})")
        obj = getattr(obj, part)
    if isinstance(obj, bool) or not isinstance(obj, (int, float, np.integer, np.floating)):
        raise InputError(f"{topic}: field {path!r} is not a number ({type(obj).__name__})")
    return float(obj)


def _stamp(msg, ts: int, topic: str, time: str) -> int:
    if time == "receive":
        return int(ts)
    h = getattr(msg, "header", None)
    st = getattr(h, "stamp", None)
    if st is None:
        raise InputError(f"{topic}: its messages have no header stamp: use --time receive (the bag's receive times)")
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


class _Sides:
    """The left and right joints' indices in a JointState message (cached per name list)."""

    def __init__(self, topic, left, right):
        self.topic, self.left, self.right = topic, left, right
        self.cache = {}

    def indices(self, names: tuple):
        if names in self.cache:
            return self.cache[names]
        seen = set()
        for n in names:
            if n in seen:
                raise InputError(f"{self.topic}: joint {n} appears twice in one message")
            seen.add(n)
        if self.left is None:
            left, right = [], []
            for n in names:
                low = n.lower()
                if ("left" in low) == ("right" in low):
                    raise InputError(f"{self.topic}: joint {n} is of neither side by its name (no 'left' or 'right' "
                                     "in it, or both): name the wheels with --left-joints and --right-joints")
                (left if "left" in low else right).append(n)
            if not left or not right:
                raise InputError(f"{self.topic}: the joints {', '.join(names)} have no "
                                 f"{'left' if not left else 'right'} wheel: give --left-joints and --right-joints")
        else:
            left, right = self.left, self.right
            for n in left + right:
                if n not in seen:
                    raise InputError(f"{self.topic}: joint {n} is not in its messages (they have: "
                                     f"{', '.join(names) or 'none'})")
        idx = ([names.index(n) for n in left], [names.index(n) for n in right])
        self.cache[names] = idx
        return idx


def _wheel_values(msg, topic, sel: Selection, sides: _Sides | None) -> dict:
    if sel.wheel_kind == "odom":
        v, w = float(msg.twist.twist.linear.x), float(msg.twist.twist.angular.z)
        half = 0.5 * sel.track_width
        return {"velL": v - w * half, "velR": v + w * half}
    names = tuple(msg.name)
    il, ir = sides.indices(names)
    vel = np.asarray(msg.velocity, float)
    if len(vel) != len(names):
        raise InputError(f"{topic}: a message has {len(names)} joint names but {len(vel)} velocities")
    return {"velL": float(np.mean(vel[il])) * sel.radius, "velR": float(np.mean(vel[ir])) * sel.radius}


def _imu_values(msg) -> dict:
    w, a = msg.angular_velocity, msg.linear_acceleration
    return {"wx": float(w.x), "wy": float(w.y), "wz": float(w.z), "ax": float(a.x), "ay": float(a.y),
            "az": float(a.z)}


def _check_topic(bag: Bag, topic: str, types: tuple, role: str, optional=False):
    """The connections of ``topic``, of one of ``types``; None for an optional one that is absent."""
    conns = bag.connections(topic)
    if not conns:
        if optional:
            return None
        have = ", ".join(f"{t} ({ty})" for t, (ty, _) in sorted(bag.topics().items())) or "none"
        raise InputError(f"{bag.path}: no topic {topic} ({role}) in the bag; it has: {have}")
    for c in conns:
        if normal_type(c.msgtype) not in types:
            raise InputError(f"{topic}: is {normal_type(c.msgtype)}, expected {' or '.join(types)} ({role})")
    return conns


def read_streams(path, sel: Selection, progress=None) -> dict:
    """``{"imu": Stream, "wheels": Stream, "currents": Stream | None, "topics": {...}}`` from
    the bag (see the module doc); InputError naming the topic or the joint. ``progress(done,
    total)``: called every :data:`PROGRESS_EVERY` messages."""
    with Bag(path) as bag:
        wheel_type = (ODOMETRY,) if sel.wheel_kind == "odom" else (JOINT_STATE,)
        plan = {"imu": (_check_topic(bag, sel.imu, (IMU,), "the IMU"), IMU),
                "wheels": (_check_topic(bag, sel.wheels, wheel_type, "the track speeds"), wheel_type[0])}
        if sel.currents:
            conns = bag.connections(sel.currents)
            types = tuple({normal_type(c.msgtype) for c in conns}) or ("?",)
            if conns or not sel.currents_optional:
                plan["currents"] = (_check_topic(bag, sel.currents, types, "the motor currents"), types[0])
        streams = {k: Stream(topic=c[0].topic, type=t) for k, (c, t) in plan.items()}
        by_conn = {id(c): k for k, (cs, _) in plan.items() for c in cs}
        sides = _Sides(sel.wheels, sel.left, sel.right) if sel.wheel_kind == "joints" else None
        conns = [c for cs, _ in plan.values() for c in cs]
        total = sum(max(int(c.msgcount), 0) for c in conns)
        _read_messages(bag, conns, by_conn, streams, sel, sides, (progress, total))
        topics = bag.topics()
    for s in streams.values():
        _check_stream(s, sel.time)
    return {"imu": streams["imu"], "wheels": streams["wheels"], "currents": streams.get("currents"), "topics": topics}


def _read_messages(bag, conns, by_conn, streams, sel, sides, progress):
    """Decode every message of ``conns`` into ``streams``."""
    last, done = None, 0
    report, total = progress
    gen = bag.reader.messages(connections=conns)
    while True:
        try:
            item = next(gen)
        except StopIteration:
            break
        except Exception as e:  # noqa: BLE001 (the storage readers' own errors on a truncated file)
            where = f" after {len(streams[last].stamps)} message(s) of {streams[last].topic}" if last else ""
            raise InputError(f"{bag.path}: the bag cannot be read to its end{where} ({_reason(e)}): truncated?") from None
        conn, ts, raw = item
        key = by_conn[id(conn)]
        s = streams[key]
        try:
            msg = bag.reader.deserialize(raw, conn.msgtype)
        except Exception as e:  # noqa: BLE001 (a message cut short, or a type the bag does not define)
            raise InputError(f"{s.topic}: message {len(s.stamps) + 1} cannot be decoded as {s.type} "
                             f"({_reason(e)}): a truncated bag?") from None
        stamp = _stamp(msg, ts, s.topic, sel.time)
        if key == "imu":
            s.add(stamp, **_imu_values(msg))
        elif key == "wheels":
            s.add(stamp, **_wheel_values(msg, s.topic, sel, sides))
        else:
            s.add(stamp, curL=_field(msg, sel.current_fields[0], s.topic),
                  curR=_field(msg, sel.current_fields[1], s.topic))
        last, done = key, done + 1
        if report is not None and done % PROGRESS_EVERY == 0:
            report(done, total)


def _check_stream(s: Stream, time: str) -> None:
    n = len(s.stamps)
    if n == 0:
        raise InputError(f"{s.topic}: no messages in the bag")
    if n < MIN_MESSAGES:
        raise InputError(f"{s.topic}: {n} message(s) only (at least {MIN_MESSAGES} are needed)")
    st = np.asarray(s.stamps, np.int64)
    d = np.diff(st)
    if np.any(d <= 0):
        k = int(np.nonzero(d <= 0)[0][0])
        how = "go backwards" if d[k] < 0 else "repeat"
        rel = lambda i: f"{(int(st[i]) - int(st[0])) / 1e9:.9f} s"  # noqa: E731 (from the topic's first stamp)
        raise InputError(f"{s.topic}: the {'header stamps' if time == 'header' else 'receive times'} {how} at message "
                         f"{k + 2} ({rel(k + 1)} after {rel(k)}, counted from its first stamp)"
                         + ("; --time receive uses the bag's receive times" if time == "header" else ""))
    for k, v in s.cols.items():
        a = np.asarray(v, float)
        if not np.all(np.isfinite(a)):
            i = int(np.nonzero(~np.isfinite(a))[0][0])
            raise InputError(f"{s.topic}: {k} of message {i + 1} is not a finite number ({a[i]})")


# --------------------------------------------------------------------------- the import
def _times(stamps, t0: int) -> np.ndarray:
    return (np.asarray(stamps, np.int64) - t0).astype(float) * 1e-9


def import_bag(bag, out, sel: Selection, *, terrain=None, params=None, name=None, time_offset="auto",
               clock="map", force=False, note=None, recorded_by=None, licence=None, current_sense=None,
               progress=None) -> dict:
    """Convert the bag (see the module doc) into ``out`` (``.json``) and its CSV files;
    returns what was decided (as :func:`tvharness.borealtc.import_run` does).
    ``recorded_by``, ``licence``: the provenance (default: the bag's name, "not stated");
    ``current_sense``: the experiment's ``currents.sense`` (default: the format's, signed);
    ``progress``: see :func:`read_streams`."""
    bag, out = Path(bag), Path(out)
    if clock not in ("map", "offset"):
        raise InputError(f"--clock must be 'map' or 'offset', got {clock!r}")
    if out.suffix.lower() != ".json":
        raise InputError(f"--out {out}: the metadata file must end in .json")
    terrain = terrain.upper() if terrain else None
    if terrain is not None and terrain not in borealtc.TERRAINS:
        raise InputError(f"--terrain {terrain}: unknown (known: {'|'.join(borealtc.TERRAINS)})")
    if sel.wheel_kind == "joints" and "r" in (params or {}) and float(params["r"]) != sel.radius:
        raise InputError(f"--param r={params['r']:g}: the track speeds are the joints' rad/s times the wheel radius "
                         f"{sel.radius:g} m, which is the model's r: give --wheel-radius instead")
    targets = _targets(out, bag, force)
    s = read_streams(bag, sel, progress)
    t0 = min(s["imu"].stamps[0], s["wheels"].stamps[0], *([s["currents"].stamps[0]] if s["currents"] else []))
    imu = {"time": _times(s["imu"].stamps, t0), **{k: np.asarray(v, float) for k, v in s["imu"].cols.items()}}
    pro = {"time": _times(s["wheels"].stamps, t0), **{k: np.asarray(v, float) for k, v in s["wheels"].cols.items()}}
    cur = None
    if s["currents"] is not None:
        cur = {"time": _times(s["currents"].stamps, t0), **{k: np.asarray(v, float) for k, v in s["currents"].cols.items()}}
        if s["currents"].stamps == s["wheels"].stamps:   # the same stream's stamps: one wheel log, as in BorealTC
            pro.update(curL=cur["curL"], curR=cur["curR"])
            cur = None
    lag, offset, tmap = borealtc.wheel_clock(pro, imu, time_offset=time_offset, clock=clock)
    tp = tmap.apply(pro["time"]) + offset
    rc = borealtc.reconstruction_settings(imu["time"], tp, pro["velL"], pro["velR"],
                                          {c: imu[c] for c in ("ax", "ay", "az", "wz")})
    vehicle = dict(sel.preset.vehicle) if sel.preset else {}
    if sel.wheel_kind == "joints":
        vehicle["r"] = sel.radius   # the surface speeds were made with it: the model's r must be the same
    if terrain:
        vehicle.update(borealtc.TERRAINS[terrain])
    vehicle.update(params or {})
    vehicle["V0"] = round(0.5 * (float(pro["velL"][0]) + float(pro["velR"][0])), 6)
    name = name or _default_name(bag)
    files = _write_plan(out, imu, pro, cur)
    meta = _metadata(name, bag, sel, s, t0, terrain, vehicle, (lag, offset, tmap, time_offset), rc, files, out, note)
    meta["provenance"].update(recorded_by=recorded_by or f"ROS bag {bag.name}", licence=licence or "not stated")
    if current_sense is not None and "currents" in meta:
        meta["currents"]["sense"] = current_sense
    _write_all(files, out, meta)
    return {"metadata": out.absolute(), "name": name, "lag": lag, "time_offset": offset, "time_map": tmap,
            "gyro_bias": rc["bias"], "auto_check": rc["auto_check"], "reconstruction": rc["note"],
            "duration": float(imu["time"][-1] - imu["time"][0]), "files": targets,
            "counts": {k: len(v.stamps) for k, v in s.items() if isinstance(v, Stream)},
            "currents": "none" if s["currents"] is None else s["currents"].topic}


def _default_name(bag: Path) -> str:
    stem = bag.name if bag.is_dir() else bag.stem
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-") or "rosbag"


def _targets(out: Path, bag: Path, force: bool) -> list:
    """The files the import writes; InputError when one is the bag or in it, or exists and is
    not an earlier import's (without ``force``)."""
    stem = out.name[:-len(".json")]
    paths = [out] + [out.with_name(f"{stem}.{k}.csv") for k in ("imu", "pro", "cur")]
    b = bag.resolve()
    for t in paths:
        r = t.resolve()
        if r == b or b in r.parents:
            raise InputError(f"--out {out}: would write {t} into the bag itself")
        if t.exists() and not force and not _earlier_import(out):
            raise InputError(f"{t}: exists (and is not an earlier import of a bag); remove it or use --force")
    return paths


def _earlier_import(out: Path) -> bool:
    try:
        m = json.loads(out.read_text(encoding="utf-8"))
        return m.get("provenance", {}).get("import", {}).get("command") == COMMAND
    except (OSError, ValueError, AttributeError):
        return False


#: digits of the CSV copies: times to the nanosecond of the stamps, values to 10 significant digits
TIME_FMT, VALUE_FMT = "%.9f", "%.10g"


def _write_plan(out: Path, imu, pro, cur) -> dict:
    stem = out.name[:-len(".json")]
    plan = {"imu": (out.with_name(f"{stem}.imu.csv"), ["time", "wx", "wy", "wz", "ax", "ay", "az"], imu),
            "pro": (out.with_name(f"{stem}.pro.csv"),
                    ["time", "velL", "velR"] + (["curL", "curR"] if "curL" in pro else []), pro)}
    if cur is not None:
        plan["cur"] = (out.with_name(f"{stem}.cur.csv"), ["time", "curL", "curR"], cur)
    return plan


def _csv_text(header, data) -> str:
    cols = [data[h] for h in header]
    fmts = [TIME_FMT] + [VALUE_FMT] * (len(header) - 1)
    lines = [",".join(header)]
    lines += [",".join(f % v for f, v in zip(fmts, row)) for row in zip(*cols)]
    return "\n".join(lines) + "\n"


def _write_all(plan: dict, out: Path, meta: dict) -> None:
    """Every file to a temporary name first (this process's scratch: a killed import's are
    removed by the next one), then all renamed (an error leaves nothing new)."""
    check_parent(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    texts = [(p, _csv_text(h, d)) for p, h, d in plan.values()]
    texts.append((out, textio.dumps(meta, indent=2) + "\n"))
    tmps = []
    try:
        for p, text in texts:
            scratch.clean_siblings(p.parent, p.name)
            tmp = scratch.sibling(p)
            tmp.write_text(text, encoding="utf-8")
            tmps.append((tmp, p))
        for tmp, p in tmps:
            os.replace(tmp, p)
    finally:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)
    stale = out.with_name(out.name[:-len(".json")] + ".cur.csv")
    if "cur" not in plan and stale.exists() and _earlier_import(out):
        stale.unlink()


def _metadata(name, bag, sel, s, t0, terrain, vehicle, clock, rc, plan, out, note) -> dict:
    lag, offset, tmap, time_offset = clock
    rel = {k: os.path.relpath(p.absolute(), out.absolute().parent) for k, (p, _, _) in plan.items()}
    pro_units = {"time": "s", "velL": "m/s", "velR": "m/s", **({"curL": "A", "curR": "A"} if "curL" in plan["pro"][1] else {})}
    files = {"imu": {"path": rel["imu"], "units": {"time": "s", **{c: "rad/s" for c in ("wx", "wy", "wz")},
                                                   **{c: "m/s^2" for c in ("ax", "ay", "az")}}},
             "pro": {"path": rel["pro"], "units": pro_units, "time_offset": offset}}
    if tmap.knots:
        files["pro"]["time_map"] = tmap.as_list()
    if "cur" in plan:
        files["cur"] = {"path": rel["cur"], "units": {"time": "s", "curL": "A", "curR": "A"}, "time_offset": offset}
        if tmap.knots:
            files["cur"]["time_map"] = tmap.as_list()
    how = ("estimated time map (drifting clock)" if tmap.knots else
           "estimated lag" if time_offset == "auto" and lag.identifiable else
           "lag not identifiable: 0" if time_offset == "auto" else "given")
    wheels = (f"{sel.wheels} (nav_msgs/Odometry): v -/+ omega B/2, B = {sel.track_width:g} m"
              if sel.wheel_kind == "odom" else
              f"{sel.wheels} (sensor_msgs/JointState): left {', '.join(sel.left) if sel.left else 'by name'}, right "
              f"{', '.join(sel.right) if sel.right else 'by name'}, averaged, times r = {sel.radius:g} m")
    meta = {
        "format": FORMAT, "name": name,
        "manoeuvre": "recorded drive" + (f" on {terrain.lower().replace('_', ' ')}" if terrain else ""),
        "description": (f"ROS bag {bag.name}: IMU {sel.imu}, track speeds from {sel.wheels}"
                        + (f", motor currents from {s['currents'].topic}" if s["currents"] else "")
                        + "." + (f" {note}" if note else "")),
        "vehicle": {"name": sel.preset.vehicle_name if sel.preset else "from a ROS bag", "parameters": vehicle},
        "provenance": {
            "kind": "real", "recorded_by": "", "licence": "", "terrain": terrain or "not given",
            "original_files": {bag.name: _bag_digest(bag)},
            "conversion": ("ROS bag to CSV: times to 1 ns (the stamps), values to 10 significant digits; IMU "
                           f"{sel.imu}; track speeds {wheels}"),
            "import": {
                "command": COMMAND, "preset": sel.preset.name if sel.preset else None, "time": sel.time,
                "time_origin_ns": int(t0), "topics": {t: {"type": ty, "count": n} for t, (ty, n) in s["topics"].items()},
                "used": {k: {"topic": v.topic, "type": v.type, "messages": len(v.stamps)}
                         for k, v in s.items() if isinstance(v, Stream)},
                "time_offset_s": offset, "time_offset_how": how,
                "time_map": {"how": tmap.how, "knots": tmap.as_list(), "drift_s": round(tmap.drift, 3),
                             "windows": [[round(c, 2), round(lg, 3), round(cr, 3)] for c, lg, cr in tmap.windows]},
                "lag": lag.as_dict(), "reconstruction": rc["note"], "stationary_auto_check": rc["auto_check"],
                "standstills_s": [[round(a, 3), round(b, 3)] for a, b in rc["stills"]],
            },
        },
        "files": files,
        "inputs": {"file": "pro", "time": "time", "left": "velL", "right": "velR", "source": "measured",
                   "interpolation": "linear"},
        "imu": {"file": "imu", "time": "time", "ax": "ax", "ay": "ay", "az": "az", "gz": "wz", "gravity": "included"},
        "trajectory": "none",
        "reconstruction": rc["recon"],
        "acceptance": {"gate": False, "rationale": "report only: real run without a ground-truth pose"},
    }
    if s["currents"] is not None:
        meta["currents"] = {"file": "cur" if "cur" in plan else "pro", "time": "time", "left": "curL", "right": "curR"}
    return meta


def _bag_digest(bag: Path) -> str:
    """SHA-256 of the bag file, or of its folder's files (name and content, sorted)."""
    h = hashlib.sha256()
    files = sorted(p for p in bag.rglob("*") if p.is_file()) if bag.is_dir() else [bag]
    for p in files:
        if bag.is_dir():
            h.update(p.relative_to(bag).as_posix().encode() + b"\0")
        with open(p, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()
