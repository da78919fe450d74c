"""Bags for the tests, written with rosbags' own writers (ROS 1 .bag; ROS 2 sqlite3 and
MCAP) from a run's CSV columns: ``sensor_msgs/Imu`` on /imu/data, ``sensor_msgs/JointState``
on /joint_states (the Husky's four wheel joints, rad/s = the surface speed / r) and
``husky_msgs/HuskyStatus`` on /status (the motor currents), header stamps = the CSV times
after an epoch; each message's receive time a little later than its stamp."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tvharness.rosbag import HUSKY_STATUS, HUSKY_STATUS_MSG

#: the bags' epoch: stamps are T0 + the CSV times
T0_NS = 1_650_000_000 * 1_000_000_000
R_HUSKY = 0.165
JOINTS = ("front_left_wheel", "rear_left_wheel", "front_right_wheel", "rear_right_wheel")
KINDS = ("ros1", "sqlite3", "mcap")


def typestore(kind: str):
    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(HUSKY_STATUS_MSG, HUSKY_STATUS))
    return ts


def read_csv(path) -> dict:
    a = np.genfromtxt(path, delimiter=",", names=True)
    return {n: np.asarray(a[n], float) for n in a.dtype.names}


def stamp_ns(t: float) -> int:
    return T0_NS + int(round(float(t) * 1e9))


class Messages:
    """Builds and serializes the three message types for one kind of bag."""

    def __init__(self, kind):
        self.kind, self.ts = kind, typestore(kind)
        T = self.ts.types
        self.Time, self.Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
        self.Imu, self.Vec, self.Quat = T["sensor_msgs/msg/Imu"], T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        self.JointState, self.Status = T["sensor_msgs/msg/JointState"], T[HUSKY_STATUS]
        self.Odometry = T["nav_msgs/msg/Odometry"]
        self.seq = 0

    def header(self, ns: int, frame="base_link"):
        t = self.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        if self.kind == "ros1":
            self.seq += 1
            return self.Header(seq=self.seq, stamp=t, frame_id=frame)
        return self.Header(stamp=t, frame_id=frame)

    def serialize(self, msg, typename):
        if self.kind == "ros1":
            return self.ts.serialize_ros1(msg, typename)
        return self.ts.serialize_cdr(msg, typename)

    def imu(self, ns, wz, ax, ay, az):
        z9 = np.zeros(9)
        return self.Imu(header=self.header(ns, "imu_link"), orientation=self.Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                        orientation_covariance=z9, angular_velocity=self.Vec(x=0.0, y=0.0, z=float(wz)),
                        angular_velocity_covariance=z9, linear_acceleration=self.Vec(x=float(ax), y=float(ay), z=float(az)),
                        linear_acceleration_covariance=z9)

    def joints(self, ns, names, vel):
        n = len(names)
        return self.JointState(header=self.header(ns), name=list(names), position=np.zeros(n),
                               velocity=np.asarray(vel, float), effort=np.zeros(n))

    def status(self, ns, curL, curR):
        return self.Status(header=self.header(ns), uptime=0, ros_control_loop_freq=10.0, mcu_and_user_port_current=1.0,
                           left_driver_current=float(curL), right_driver_current=float(curR), battery_voltage=26.0,
                           left_driver_voltage=26.0, right_driver_voltage=26.0, left_driver_temp=30.0,
                           right_driver_temp=30.0, left_motor_temp=30.0, right_motor_temp=30.0, capacity_estimate=400,
                           charge_estimate=0.9, timeout=False, lockout=False, e_stop=False, ros_pause=False,
                           no_battery=False, current_limit=False)


def bag_path(folder: Path, name: str, kind: str) -> Path:
    return folder / (f"{name}_{kind}.bag" if kind == "ros1" else f"{name}_{kind}")


class BagWriter:
    """``with BagWriter(path, kind) as w: w.add(topic, type, receive_ns, msg)``."""

    def __init__(self, path: Path, kind: str):
        self.path, self.kind = Path(path), kind
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if kind == "ros1":
            self.w = Writer1(self.path)
        else:
            self.w = Writer2(self.path, version=9,
                             storage_plugin=StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP)
        self.m = Messages(kind)
        self.conns = {}

    def __enter__(self):
        self.w.open()
        return self

    def __exit__(self, *exc):
        self.w.close()
        return False

    def connection(self, topic, typename):
        if topic not in self.conns:
            self.conns[topic] = self.w.add_connection(topic, typename, typestore=self.m.ts)
        return self.conns[topic]

    def add(self, topic, typename, receive_ns, msg):
        self.w.write(self.connection(topic, typename), int(receive_ns), self.m.serialize(msg, typename))


def write_run(path: Path, kind: str, imu: dict, pro: dict, *, joints=JOINTS, currents=True,
              mutate=None, receive_lag_ns=2_000_000) -> Path:
    """A bag of one run: ``imu`` (time, wz, ax, ay, az) and ``pro`` (time, velL, velR, curL,
    curR) columns. ``mutate(i, topic, ns) -> ns`` may change a message's stamp (unsorted
    stamps). Messages are written in receive-time order."""
    path = Path(path)
    events = []
    for i, t in enumerate(imu["time"]):
        events.append((stamp_ns(t), 0, i))
    for i, t in enumerate(pro["time"]):
        events.append((stamp_ns(t), 1, i))
        if currents:
            events.append((stamp_ns(t), 2, i))
    events.sort()
    with BagWriter(path, kind) as w:
        m = w.m
        for ns, which, i in events:
            topic = ("/imu/data", "/joint_states", "/status")[which]
            st = mutate(i, topic, ns) if mutate else ns
            if which == 0:
                msg = m.imu(st, imu["wz"][i], imu["ax"][i], imu["ay"][i], imu["az"][i])
                w.add(topic, "sensor_msgs/msg/Imu", ns + receive_lag_ns, msg)
            elif which == 1:
                vl, vr = pro["velL"][i] / R_HUSKY, pro["velR"][i] / R_HUSKY
                vel = [vl if "left" in j else vr for j in joints]
                w.add(topic, "sensor_msgs/msg/JointState", ns + receive_lag_ns, m.joints(st, joints, vel))
            else:
                w.add(topic, HUSKY_STATUS, ns + receive_lag_ns, m.status(st, pro["curL"][i], pro["curR"][i]))
    return path
