"""``tvharness import rosbag`` (issue 18 items 1-3): bags written with rosbags' writers
(ROS 1, ROS 2 sqlite3, ROS 2 MCAP) from the shipped real BorealTC runs give, through
``import rosbag`` + ``validate``, what the CSVs give through ``import borealtc`` +
``validate``; every bad bag is a message naming the topic or the joint, exit 2, nothing
written."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tvh_cli import tvh
from tvh_helpers import REPO, fmu_path  # noqa: F401 (fixture)
from tvh_rosbags import (JOINTS, KINDS, R_HUSKY, BagWriter, bag_path, read_csv, stamp_ns, write_run)

DATA = REPO / "data" / "borealtc"
#: asphalt_00: one constant offset (0.19 s); asphalt_05a: a drifting clock (a time map of 10 knots)
RUNS = ("asphalt_00", "asphalt_05a")


def cli(*args, cwd=None):
    """The command line in a new process (the end-to-end routes)."""
    return subprocess.run([sys.executable, "-m", "tvharness", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def run_columns(run):
    return read_csv(DATA / f"{run}.imu.csv"), read_csv(DATA / f"{run}.pro.csv")


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Each run as a bag of each kind."""
    folder = tmp_path_factory.mktemp("bags")
    out = {}
    for run in RUNS:
        imu, pro = run_columns(run)
        for kind in KINDS:
            out[run, kind] = write_run(bag_path(folder, run, kind), kind, imu, pro)
    return out


def borealtc_csvs(run, folder: Path):
    """The shipped copy as the dataset's own CSV files (imu_XX.csv with the gyro x/y columns
    the copies dropped, as zeros; pro_XX.csv as it is)."""
    imu, pro = run_columns(run)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "imu_00.csv", "w") as f:
        f.write("time,wx,wy,wz,ax,ay,az\n")
        for i in range(len(imu["time"])):
            f.write(",".join(repr(float(imu[c][i])) for c in ("time",)) + ",0,0,"
                    + ",".join(repr(float(imu[c][i])) for c in ("wz", "ax", "ay", "az")) + "\n")
    (folder / "pro_00.csv").write_bytes((DATA / f"{run}.pro.csv").read_bytes())
    return folder / "imu_00.csv", folder / "pro_00.csv"


def yaw_rmse(summary_path) -> dict:
    s = json.loads(Path(summary_path).read_text())
    return {e["name"]: e["metrics"]["rmse_yaw_rate"] for e in s["experiments"]}


def test_one_run_two_routes_one_result(fmu_path, bags, tmp_path):
    """import rosbag + validate == import borealtc + validate (yaw-rate RMSE within 1e-6
    relative), for ROS 1, ROS 2 sqlite3 and ROS 2 MCAP, on a run with one offset and one
    whose wheel clock drifts (a time map)."""
    via_bag, via_csv = tmp_path / "via_bag", tmp_path / "via_csv"
    for run in RUNS:
        imu_csv, pro_csv = borealtc_csvs(run, tmp_path / "csv" / run)
        r = cli("import", "borealtc", imu_csv, pro_csv, "--terrain", "ASPHALT", "--out", via_csv / f"{run}.json",
                "--name", run)
        assert r.returncode == 0, r.stderr
        for kind in KINDS:
            r = cli("import", "rosbag", bags[run, kind], "--preset", "husky", "--terrain", "ASPHALT",
                    "--out", via_bag / f"{run}_{kind}.json", "--name", f"{run}_{kind}")
            assert r.returncode == 0, r.stderr
            assert "motor currents: /status" in r.stdout
    # the same clock decisions: the time map (or the offset) of the wheel log
    for run in RUNS:
        a = json.loads((via_csv / f"{run}.json").read_text())["files"]["pro"]
        for kind in KINDS:
            b = json.loads((via_bag / f"{run}_{kind}.json").read_text())["files"]["pro"]
            assert b.get("time_map") == a.get("time_map") and b["time_offset"] == a["time_offset"], (run, kind)
    assert len(json.loads((via_csv / "asphalt_05a.json").read_text())["files"]["pro"]["time_map"]) >= 3
    for src, rep in ((via_bag, tmp_path / "rep_bag"), (via_csv, tmp_path / "rep_csv")):
        r = cli("validate", src, "--fmu", fmu_path, "--out", rep, "--no-progress")
        assert r.returncode == 0, r.stdout + r.stderr
    got, ref = yaw_rmse(tmp_path / "rep_bag" / "summary.json"), yaw_rmse(tmp_path / "rep_csv" / "summary.json")
    assert len(got) == len(RUNS) * len(KINDS)
    for run in RUNS:
        assert 0.005 < ref[run] < 1.0   # a real, non-zero misfit (the default model, uncalibrated)
        for kind in KINDS:
            assert abs(got[f"{run}_{kind}"] - ref[run]) <= 1e-6 * ref[run], (run, kind, got[f"{run}_{kind}"], ref[run])


def test_list_prints_topics_types_counts_rates(bags):
    r = tvh("import", "rosbag", bags["asphalt_00", "mcap"], "--list")
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines()[2:]}
    n_imu = len(read_csv(DATA / "asphalt_00.imu.csv")["time"])
    assert lines["/imu/data"][1] == "sensor_msgs/msg/Imu" and int(lines["/imu/data"][2]) == n_imu
    assert abs(float(lines["/imu/data"][3]) - 100.0) < 0.5
    assert lines["/joint_states"][1] == "sensor_msgs/msg/JointState" and abs(float(lines["/joint_states"][3]) - 6.5) < 0.1
    assert lines["/status"][1] == "husky_msgs/msg/HuskyStatus"


def test_receive_time_and_generic_options_give_the_same_streams(bags, tmp_path):
    """--time receive (the receive times: the stamps + 2 ms) and the joints, radius and
    currents given one by one instead of the preset: the same CSV columns."""
    bag = bags["asphalt_00", "ros1"]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert tvh("import", "rosbag", bag, "--preset", "husky", "--out", a).returncode == 0
    r = tvh("import", "rosbag", bag, "--imu", "/imu/data", "--joints", "/joint_states", "--wheel-radius", R_HUSKY,
            "--currents", "/status", "--current-fields", "left_driver_current,right_driver_current", "--time",
            "receive", "--current-sense", "magnitude", "--out", b)
    assert r.returncode == 0, r.stderr
    for part in ("imu", "pro"):
        x, y = read_csv(tmp_path / f"a.{part}.csv"), read_csv(tmp_path / f"b.{part}.csv")
        for c in x:
            assert np.allclose(x[c], y[c], rtol=0, atol=2e-9), (part, c)
    meta = json.loads(b.read_text())
    assert meta["provenance"]["import"]["time"] == "receive"
    assert meta["currents"] == {"file": "pro", "time": "time", "left": "curL", "right": "curR", "sense": "magnitude"}
    assert meta["vehicle"]["parameters"]["r"] == R_HUSKY


def test_odometry_gives_the_track_speeds(tmp_path):
    """nav_msgs/Odometry: v -/+ omega B/2 recovers the wheel log's speeds."""
    imu, pro = run_columns("asphalt_00")
    B = 0.555
    path = tmp_path / "odom.bag"
    with BagWriter(path, "ros1") as w:
        for i, t in enumerate(imu["time"]):
            w.add("/imu/data", "sensor_msgs/msg/Imu", stamp_ns(t),
                  w.m.imu(stamp_ns(t), imu["wz"][i], imu["ax"][i], imu["ay"][i], imu["az"][i]))
        T = w.m.ts.types
        for i, t in enumerate(pro["time"]):
            v, om = 0.5 * (pro["velL"][i] + pro["velR"][i]), (pro["velR"][i] - pro["velL"][i]) / B
            z = np.zeros(36)
            pose = T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
                covariance=z)
            tw = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=om)),
                covariance=z)
            msg = w.m.Odometry(header=w.m.header(stamp_ns(t), "odom"), child_frame_id="base_link", pose=pose, twist=tw)
            w.add("/odom", "nav_msgs/msg/Odometry", stamp_ns(t), msg)
    r = tvh("import", "rosbag", path, "--imu", "/imu/data", "--odom", "/odom", "--track-width", B,
            "--param", "r=0.165", "--out", tmp_path / "o.json")
    assert r.returncode == 0, r.stderr
    got = read_csv(tmp_path / "o.pro.csv")
    assert np.allclose(got["velL"], pro["velL"], atol=1e-9) and np.allclose(got["velR"], pro["velR"], atol=1e-9)
    assert "curL" not in got and "currents" not in json.loads((tmp_path / "o.json").read_text())


# --------------------------------------------------------------------------- bad bags
def small_run(n_imu=600):
    imu, pro = run_columns("asphalt_00")
    k = int(np.searchsorted(pro["time"], imu["time"][n_imu - 1]))
    return {c: v[:n_imu] for c, v in imu.items()}, {c: v[:k] for c, v in pro.items()}


def cut_file(path: Path, keep: float) -> Path:
    f = path if path.is_file() else next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * keep)])
    return path


def bad_bag(case, kind, folder: Path) -> tuple[Path, list, str]:
    """(bag, extra options, the word the message must name) of one kind of bad bag."""
    imu, pro = small_run()
    p = bag_path(folder, case, kind)
    if case == "missing_topic":
        with BagWriter(p, kind) as w:
            for i, t in enumerate(imu["time"]):
                w.add("/imu/data", "sensor_msgs/msg/Imu", stamp_ns(t), w.m.imu(stamp_ns(t), 0.0, 0.0, 0.0, 9.8))
        return p, [], "/joint_states"
    if case == "wrong_type":
        with BagWriter(p, kind) as w:
            for i, t in enumerate(pro["time"]):
                w.add("/imu/data", "sensor_msgs/msg/JointState", stamp_ns(t), w.m.joints(stamp_ns(t), JOINTS, [0.0] * 4))
                w.add("/joint_states", "sensor_msgs/msg/JointState", stamp_ns(t), w.m.joints(stamp_ns(t), JOINTS, [1.0] * 4))
        return p, [], "/imu/data"
    if case == "empty":
        with BagWriter(p, kind) as w:
            w.connection("/imu/data", "sensor_msgs/msg/Imu")
            for i, t in enumerate(pro["time"]):
                w.add("/joint_states", "sensor_msgs/msg/JointState", stamp_ns(t), w.m.joints(stamp_ns(t), JOINTS, [1.0] * 4))
        return p, [], "/imu/data"
    if case == "truncated_message":
        with BagWriter(p, kind) as w:
            for i, t in enumerate(imu["time"]):
                raw = w.m.serialize(w.m.imu(stamp_ns(t), 0.0, 0.0, 0.0, 9.8), "sensor_msgs/msg/Imu")
                w.w.write(w.connection("/imu/data", "sensor_msgs/msg/Imu"), stamp_ns(t),
                          raw[:40] if i == 300 else raw)
            for i, t in enumerate(pro["time"]):
                w.add("/joint_states", "sensor_msgs/msg/JointState", stamp_ns(t), w.m.joints(stamp_ns(t), JOINTS, [1.0] * 4))
        return p, [], "/imu/data"
    if case == "truncated_file":
        return cut_file(write_run(p, kind, imu, pro), 0.6), [], str(p.name)
    if case == "unsorted":
        swap = lambda i, topic, ns: ns - 50_000_000 if topic == "/imu/data" and i == 200 else ns  # noqa: E731
        return write_run(p, kind, imu, pro, mutate=swap), [], "/imu/data"
    if case == "duplicate_joint":
        j = ("front_left_wheel", "front_left_wheel", "front_right_wheel", "rear_right_wheel")
        return write_run(p, kind, imu, pro, joints=j), [], "front_left_wheel"
    if case == "joint_of_neither_side":
        j = ("front_left_wheel", "rear_left_wheel", "front_right_wheel", "caster_wheel")
        return write_run(p, kind, imu, pro, joints=j, currents=False), ["--imu", "/imu/data", "--joints",
                                                                        "/joint_states", "--wheel-radius", "0.1"], "caster_wheel"
    if case == "missing_joint":
        j = ("front_left_wheel", "rear_left_wheel", "front_right_wheel", "middle_right_wheel")
        return write_run(p, kind, imu, pro, joints=j), [], "rear_right_wheel"
    raise KeyError(case)


BAD = ("missing_topic", "wrong_type", "empty", "truncated_message", "truncated_file", "unsorted", "duplicate_joint",
       "joint_of_neither_side", "missing_joint")


@pytest.mark.parametrize("kind", KINDS)
def test_bad_bags_name_the_topic_or_joint_and_write_nothing(tmp_path, kind):
    out = tmp_path / "out"
    out.mkdir()
    for case in BAD:
        bag, opts, word = bad_bag(case, kind, tmp_path)
        args = opts or ["--preset", "husky"]
        r = tvh("import", "rosbag", bag, *args, "--out", out / "run.json")
        assert r.returncode == 2, (case, r.stdout, r.stderr)
        assert word in r.stderr and r.stderr.startswith("error: "), (case, r.stderr)
        assert "Traceback" not in r.stderr
        assert list(out.iterdir()) == [], (case, list(out.iterdir()))


def test_an_existing_file_is_not_overwritten(bags, tmp_path):
    out = tmp_path / "run.json"
    out.write_text("{}")
    r = tvh("import", "rosbag", bags["asphalt_00", "ros1"], "--preset", "husky", "--out", out)
    assert r.returncode == 2 and "exists" in r.stderr and out.read_text() == "{}"
    r = tvh("import", "rosbag", bags["asphalt_00", "ros1"], "--preset", "husky", "--out", out, "--force")
    assert r.returncode == 0, r.stderr
    # an earlier import is replaced without --force
    r = tvh("import", "rosbag", bags["asphalt_00", "sqlite3"], "--preset", "husky", "--out", out)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("args, word", [
    (["--out", "x.json"], "--imu"),
    (["--imu", "/imu/data", "--out", "x.json"], "--joints"),
    (["--imu", "/imu/data", "--joints", "/j", "--out", "x.json"], "--wheel-radius"),
    (["--imu", "/imu/data", "--odom", "/o", "--out", "x.json"], "--track-width"),
    (["--preset", "husky", "--left-joints", "a", "--out", "x.json"], "--right-joints"),
    (["--preset", "husky", "--left-joints", "a", "--right-joints", "a", "--out", "x.json"], "both sides"),
    (["--preset", "husky", "--wheel-radius", "-1", "--out", "x.json"], "--wheel-radius"),
    (["--preset", "husky", "--currents", "/c", "--current-fields", "a", "--out", "x.json"], "--current-fields"),
    (["--preset", "husky"], "--out"),
    (["--preset", "husky", "--terrain", "MOON", "--out", "x.json"], "MOON"),
    (["--preset", "husky", "--out", "x.csv"], ".json"),
    (["--preset", "husky", "--param", "r=0.2", "--out", "x.json"], "--wheel-radius"),
])
def test_bad_options_are_clear_errors(bags, tmp_path, args, word):
    r = tvh("import", "rosbag", bags["asphalt_00", "mcap"], *args, cwd=tmp_path)
    assert r.returncode == 2 and word in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_not_a_bag(tmp_path):
    (tmp_path / "x.bag").write_bytes(b"not a bag at all")
    (tmp_path / "folder").mkdir()
    for p, word in ((tmp_path / "x.bag", "x.bag"), (tmp_path / "folder", "metadata.yaml"),
                    (tmp_path / "none.bag", "no such bag")):
        r = tvh("import", "rosbag", p, "--preset", "husky", "--out", tmp_path / "o.json")
        assert r.returncode == 2 and word in r.stderr, r.stderr
    assert not (tmp_path / "o.json").exists()


def test_a_ros2_bag_without_type_definitions(bags, tmp_path):
    """A ROS 2 Humble bag (sqlite3 schema before 4: no message definitions in it) is decoded
    with the standard types and husky_msgs/HuskyStatus: the same streams."""
    import shutil
    import sqlite3

    old = tmp_path / "humble"
    shutil.copytree(bags["asphalt_00", "sqlite3"], old)
    (db,) = old.glob("*.db3")
    c = sqlite3.connect(db)
    c.execute("UPDATE schema SET schema_version = 3")
    c.commit()
    c.close()
    for src, out in ((bags["asphalt_00", "sqlite3"], tmp_path / "new.json"), (old, tmp_path / "old.json")):
        r = tvh("import", "rosbag", src, "--preset", "husky", "--out", out)
        assert r.returncode == 0, r.stderr
    for part in ("imu", "pro"):
        assert (tmp_path / f"old.{part}.csv").read_bytes() == (tmp_path / f"new.{part}.csv").read_bytes()
    assert "curL" in read_csv(tmp_path / "old.pro.csv")
