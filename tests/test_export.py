"""heli-afsmc export: one table per topic, columns by message field, t = header stamp in s;
a bag's pose, commands and transforms round-trip exactly through CSV and Parquet."""

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from mcap_ros2.reader import read_ros2_messages

from heli_afsmc.cli import main
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.export import table_name
from heli_afsmc.offline_bag import write_offline_bag
from heli_common.ros import topics
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig

SCENARIO = Scenario(duration_s=2.0)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    rec = fly_scenario(SCENARIO, ControllerConfig.from_file(), "smc").record
    return write_offline_bag(tmp_path_factory.mktemp("b") / "flight.mcap", rec, SCENARIO, "smc")


def _read(path):
    return (pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)).to_pydict()


def _independent(bag, topic):
    """The bag's messages on ``topic`` decoded by mcap_ros2 from the bag's schema text."""
    return [m.ros_msg for m in read_ros2_messages(str(bag), topics=[topic])]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_round_trips_the_bag(bag, tmp_path, fmt, capsys):
    out = tmp_path / fmt
    assert main(["export", str(bag), "--format", fmt, "--out", str(out)]) == 0
    printed = capsys.readouterr().out

    assert sorted(p.name for p in out.iterdir()) == sorted(f"{table_name(t)}.{fmt}" for t in (*topics.FLIGHT_TOPICS, *topics.SCENE_TYPES, topics.NODE_CONFIG))
    pose = _read(out / f"heli_pose.{fmt}")
    msgs = _independent(bag, topics.POSE)
    assert f"{topics.POSE}: {len(msgs)} rows" in printed
    assert list(pose)[:2] == ["t", "header.frame_id"]
    np.testing.assert_array_equal(pose["t"], [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e9 for m in msgs])
    assert set(pose["header.frame_id"]) == {topics.WORLD_FRAME}
    for axis in "xyz":
        np.testing.assert_array_equal(pose[f"pose.position.{axis}"], [getattr(m.pose.position, axis) for m in msgs])
    for axis in "xyzw":
        np.testing.assert_array_equal(pose[f"pose.orientation.{axis}"], [getattr(m.pose.orientation, axis) for m in msgs])
    ua = _read(out / f"heli_actuators.{fmt}")
    joints = _independent(bag, topics.ACTUATORS)
    assert list(ua) == ["t", "position.theta_m", "position.theta_t", "position.a_s", "position.b_s"]
    np.testing.assert_array_equal(np.column_stack([ua[c] for c in list(ua)[1:]]), [list(m.position) for m in joints])
    tf = _read(out / f"tf.{fmt}")
    np.testing.assert_array_equal(tf["transforms.transform.translation.z"], pose["pose.position.z"])
    assert set(tf["transforms.child_frame_id"]) == {topics.BODY_FRAME}
    path = _read(out / f"trajectory_path.{fmt}")
    (path_msg,) = _independent(bag, topics.PATH)
    np.testing.assert_array_equal(path["poses.pose.position.x"], [p.pose.position.x for p in path_msg.poses])
    np.testing.assert_array_equal(path["t"], [(p.header.stamp.sec * 10**9 + p.header.stamp.nanosec) / 1e9 for p in path_msg.poses])
    markers = _read(out / f"heli_markers.{fmt}")
    assert len(markers["t"]) == 4 * len(_independent(bag, topics.MARKERS)) and set(markers["markers.frame_locked"]) == {True}
    clock = _read(out / f"clock.{fmt}")
    assert list(clock) == ["t"] and len(clock["t"]) == len(msgs)


def test_export_of_a_missing_bag_is_one_line(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope.mcap"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("heli-afsmc: error: cannot read") and "nope.mcap" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["export", "metrics", "plot"])
def test_a_bag_with_a_damaged_chunk_is_one_line(bag, tmp_path, capsys, command):
    """A byte changed inside a compressed chunk: found while streaming its messages, reported as
    the bag's damage (one line, exit 2), not as a traceback nor as a table that cannot be written."""
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        chunk = max(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_length)  # one with flight data
    data = bytearray(bag.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 8] = bytes(b ^ 0xFF for b in data[middle:middle + 8])
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    args = {"export": ["export", str(damaged), "--out", str(tmp_path / "o")], "metrics": ["metrics", str(damaged)],
            "plot": ["plot", str(damaged), "--out", str(tmp_path / "p")]}[command]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is damaged" in err[0] and "heli-afsmc recover" in err[0]


def test_a_bag_whose_schema_text_is_damaged_is_one_line(bag, tmp_path, capsys):
    """A schema the generic decoder cannot parse (here a field name made invalid): the export says
    which type, in one line; mcap_ros2's own printout of the bad line stays out of it."""
    data = bytearray(bag.read_bytes())
    at = data.index(b"string ns")  # visualization_msgs/Marker, decoded by the generic path
    data[at:at + 9] = b"string n-"
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    assert main(["export", str(damaged), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "MarkerArray: the bag's schema or messages cannot be decoded" in err[0]
