"""What every bag of a flight must hold to open as a 3D scene (graph and offline bags alike)."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from heli_common.ros import topics
from heli_common.ros.scene import MARKER_PERIOD_NS, path_stamps_ns


def check_scene_bag(bag: Path, duration_s: float, control_hz: int, exact_counts: bool = True) -> None:
    """Every topic present with its count (``exact_counts``: the in-process graph's and the offline
    bag's: the final state and its reference, no command for it (topics.COMMANDS); else only the
    scene's); chunks zstd; /tf equals /heli/pose message by message;
    the path spans the flight; every message decodes with mcap_ros2 and rosbags (each parses the
    bag's own schema texts)."""
    n = int(round(duration_s * control_hz))
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
        counts = {summary.channels[c].topic: k for c, k in summary.statistics.channel_message_counts.items()}
        f.seek(0)
        assert {r.compression for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)} == {"zstd"}
    expected_markers = (n * (1_000_000_000 // control_hz)) // MARKER_PERIOD_NS + 1
    expected = {**{t: n for t in topics.FLIGHT_TOPICS}, topics.CLOCK: n + 1, topics.POSE: n + 1, topics.TWIST: n + 1,
                topics.GROUND_TRUTH_POSE: n + 1, topics.GROUND_TRUTH_TWIST: n + 1,
                topics.WIND: n + 1, topics.REF_POSE: n + 1, topics.REF_TWIST: n + 1, topics.REF_ACCEL: n + 1, topics.TF: n + 1,
                topics.MARKERS: expected_markers, topics.PATH: 1}
    # The nodes' own reports (graph bags only) come as the nodes publish them, not once per tick.
    counts = {t: k for t, k in counts.items() if t not in (topics.DIAGNOSTICS, topics.NODE_CONFIG)}
    if exact_counts:
        assert counts == expected
    else:
        assert set(counts) == set(expected)
        assert [counts[t] for t in (topics.POSE, topics.TF, topics.MARKERS, topics.PATH)] == [n + 1, n + 1, expected_markers, 1]
    from mcap_ros2.reader import read_ros2_messages

    poses, tfs = {}, {}
    for m in read_ros2_messages(str(bag)):
        if m.channel.topic == topics.POSE:
            p, q = m.ros_msg.pose.position, m.ros_msg.pose.orientation
            poses[m.log_time_ns] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        elif m.channel.topic == topics.TF:
            (tr,) = m.ros_msg.transforms
            assert (tr.header.frame_id, tr.child_frame_id) == (topics.WORLD_FRAME, topics.BODY_FRAME)
            v, q = tr.transform.translation, tr.transform.rotation
            tfs[m.log_time_ns] = (v.x, v.y, v.z, q.x, q.y, q.z, q.w)
        elif m.channel.topic == topics.PATH:
            assert len(m.ros_msg.poses) == len(path_stamps_ns(duration_s))
            assert m.ros_msg.header.frame_id == topics.WORLD_FRAME
        elif m.channel.topic == topics.MARKERS:
            assert [mk.header.frame_id for mk in m.ros_msg.markers] == [topics.BODY_FRAME] * 4
    assert tfs == poses and len(tfs) == n + 1
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        assert set(topics.SCENE_TYPES) | {topics.POSE} <= {c.topic for c in r.connections} <= set(topics.BAG_TYPES)
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
