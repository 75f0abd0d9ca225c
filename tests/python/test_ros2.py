"""`formica export RUN --ros2 DIR` read back with the `rosbags` package:
every message deserialised with the bag's own definitions and with ROS 2
Humble's and Jazzy's (what `ros2 bag play` would decode them with), and
what they say is the run (FORMICA_RUN: a finished run folder; without it
the test writes one; FORMICA_BIN or target/release/formica)."""
import csv
import os
import subprocess
from collections import Counter
from pathlib import Path

import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    run = os.environ.get("FORMICA_RUN")
    if not run:
        run = str(tmp_path_factory.mktemp("ros2") / "run")
        subprocess.run([BIN, "run", "--out", run, "-q", "--no-render"], check=True)
    out = tmp_path_factory.mktemp("ros2") / "bag"
    done = subprocess.run([BIN, "export", run, "--ros2", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return Path(run), out


def test_a_rosbag2_folder_with_metadata_and_one_mcap(bag):
    _, out = bag
    names = sorted(p.name for p in out.iterdir())
    assert len(names) == 2 and "metadata.yaml" in names
    assert any(n.endswith("_0.mcap") for n in names)
    # Exported again into the same folder: the bag is replaced, not added to.
    done = subprocess.run([BIN, "export", str(bag[0]), "--ros2", str(out)], capture_output=True)
    assert done.returncode == 0 and sorted(p.name for p in out.iterdir()) == names


@pytest.mark.parametrize("store", [None, Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY])
def test_every_message_deserialises(bag, store):
    _, out = bag
    ts = get_typestore(store) if store else None
    counts = Counter()
    with AnyReader([out], default_typestore=ts) as r:
        for conn, _, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype) if ts else r.deserialize(raw, conn.msgtype)
            counts[conn.msgtype] += 1
            assert msg.__msgtype__ == conn.msgtype
    for t in ["geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/LaserScan",
              "tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray"]:
        assert counts[t] > 10, (t, counts)


def test_the_messages_say_what_the_run_did(bag):
    run, out = bag
    with open(run / "trace.csv") as f:
        rows = list(csv.DictReader(f))
    at = {(int(r["id"]), round(float(r["t"]) * 1e9)): r for r in rows}
    robots = {int(r["id"]) for r in rows}
    with open(run / "scans.csv") as f:
        scans = {}
        for r in csv.DictReader(f):
            scans.setdefault((int(r["id"]), round(float(r["t"]) * 1e9)), []).append(float(r["distance"]))
    ts = get_typestore(Stores.ROS2_HUMBLE)
    seen = Counter()
    with AnyReader([out], default_typestore=ts) as r:
        for conn, t, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.header.stamp if hasattr(msg, "header") else None
            if conn.msgtype == "geometry_msgs/msg/PoseStamped":
                rid = int(conn.topic.split("/")[2])
                assert stamp.sec * 10**9 + stamp.nanosec == t
                row = at[(rid, t)]
                assert msg.pose.position.x == pytest.approx(float(row["x"]), abs=1e-9)
                assert msg.pose.position.y == pytest.approx(float(row["y"]), abs=1e-9)
                seen["pose"] += 1
            elif conn.msgtype == "sensor_msgs/msg/LaserScan":
                rid = int(conn.topic.split("/")[2])
                assert msg.header.frame_id == f"robot_{rid}"
                assert list(msg.ranges) == pytest.approx(scans[(rid, t)], abs=1e-5)
                seen["scan"] += 1
            elif conn.msgtype == "tf2_msgs/msg/TFMessage":
                assert {x.child_frame_id for x in msg.transforms} == {f"robot_{i}" for i in robots}
                seen["tf"] += 1
            elif conn.msgtype == "visualization_msgs/msg/MarkerArray":
                texts = {m.text for m in msg.markers if m.ns == "ids"}
                assert texts == {str(i) for i in robots}
                assert any(m.ns == "obstacles" for m in msg.markers)
                seen["markers"] += 1
    assert seen["pose"] == len(rows)
    assert seen["scan"] == len(scans)
    assert seen["tf"] > 100 and seen["markers"] > 10


def test_a_folder_holding_something_else_is_refused(bag, tmp_path):
    run, _ = bag
    (tmp_path / "notes.txt").write_text("mine")
    done = subprocess.run([BIN, "export", str(run), "--ros2", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2
    assert "something other than a bag" in done.stderr
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_file_given_as_the_bag_folder_is_refused(bag, tmp_path):
    run, _ = bag
    f = tmp_path / "bag"
    f.write_text("not a folder")
    done = subprocess.run([BIN, "export", str(run), "--ros2", str(f)], capture_output=True, text=True)
    assert done.returncode == 2 and "not a folder" in done.stderr
    assert f.read_text() == "not a folder"
