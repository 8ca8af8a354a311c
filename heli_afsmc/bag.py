"""Read a flight back from a bag: the record the metrics and figures are computed from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from mcap_ros2.reader import read_ros2_messages

from heli_common import topics
from heli_common.metrics import FlightRecord
from heli_common.rotations import euler_from_quaternion
from heli_common.validation import (
    ACTUATOR_MAX_RAD,
    POSITION_MAX_M,
    THRUST_MAX_N,
    TORQUE_MAX_NM,
    BadMessageError,
    check,
    check_quaternion,
)
from heli_inverter_node.inverter import ACTUATOR_NAMES


def _valid(topic: str, msg) -> bool:
    """The nodes' own acceptance test (heli_common.validation) applied to a recorded message."""
    try:
        if topic in (topics.POSE, topics.REF_POSE):
            p, q = msg.pose.position, msg.pose.orientation
            for v in (p.x, p.y, p.z):
                check("position", v, POSITION_MAX_M)
            check_quaternion("orientation", q.x, q.y, q.z, q.w)
        elif topic == topics.ACTUATORS:
            by = dict(zip(msg.name, msg.position))
            for n in ACTUATOR_NAMES:
                check(n, by[n], ACTUATOR_MAX_RAD)
        else:
            w = msg.wrench
            check("force.z", w.force.z, THRUST_MAX_N)
            for v in (w.torque.x, w.torque.y, w.torque.z):
                check("torque", v, TORQUE_MAX_NM)
    except (BadMessageError, KeyError):
        return False
    return True


def _ns(h) -> int:
    return int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)


def flight_info(path: Path | str) -> dict:
    """The ``heli_afsmc`` metadata of a bag (controller, engine, scenario), or {} for a foreign bag."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == "heli_afsmc":
                return yaml.safe_load(m.metadata.get("flight", "")) or {}
    return {}


def read_record(path: Path | str, duration_s: float | None = None) -> FlightRecord:
    """Pose, reference and commands of a bag, matched on stamps (control-rate samples)."""
    pose: dict[int, tuple] = {}
    ref: dict[int, tuple] = {}
    ua: dict[int, list] = {}
    u: dict[int, list] = {}
    want = [topics.POSE, topics.REF_POSE, topics.ACTUATORS, topics.VIRTUAL_CONTROL]
    skipped = 0
    for m in read_ros2_messages(str(path), topics=want):
        msg = m.ros_msg
        t = m.channel.topic
        ns = _ns(msg.header)
        if not _valid(t, msg):
            skipped += 1  # a bad message on the wire (e.g. a foreign publisher): the nodes dropped it too
            continue
        if t == topics.POSE:
            p, q = msg.pose.position, msg.pose.orientation
            pose[ns] = ((p.x, p.y, p.z), euler_from_quaternion(q.x, q.y, q.z, q.w))
        elif t == topics.REF_POSE:
            p = msg.pose.position
            ref[ns] = (p.x, p.y, p.z)
        elif t == topics.ACTUATORS:
            by = dict(zip(msg.name, msg.position))
            ua[ns] = [by[n] for n in ACTUATOR_NAMES]
        else:
            w = msg.wrench
            u[ns] = [w.force.z, w.torque.x, w.torque.y, w.torque.z]
    stamps = sorted(set(pose) & set(ref))
    if not stamps:
        raise ValueError(f"{path}: no matching {topics.POSE} and {topics.REF_POSE} messages")
    # A command stamped at (or after) the last state was never applied: the flight ended there.
    cmd = [s for s in sorted(ua) if s < stamps[-1]]
    return FlightRecord(
        t=np.array(stamps) / 1e9,
        position=np.array([pose[s][0] for s in stamps]),
        attitude=np.array([pose[s][1] for s in stamps]),
        reference=np.array([ref[s] for s in stamps]),
        t_command=np.array(cmd) / 1e9,
        actuators=np.array([ua[s] for s in cmd]).reshape(-1, 4),
        virtual_control=np.array([u[s] for s in sorted(u) if s < stamps[-1]]).reshape(-1, 4),
        duration_s=duration_s,
        skipped_messages=skipped,
    )


def load_flight(path: Path | str) -> tuple[FlightRecord, dict]:
    """The record of a bag and its ``heli_afsmc`` metadata (one read of the bag)."""
    info = flight_info(path)
    return read_record(path, (info.get("scenario") or {}).get("duration_s")), info


def metrics_from_bag(path: Path | str, loaded: tuple[FlightRecord, dict] | None = None) -> dict:
    """metrics.json content recomputed from a bag alone (what ``heli-afsmc metrics`` prints).

    ``loaded``: the bag's :func:`load_flight` result, if the caller has it already."""
    from heli_common.metrics import compute_metrics

    record, info = loaded or load_flight(path)
    m = compute_metrics(record)
    m.update(controller=info.get("controller"), engine=info.get("engine"), scenario=info.get("scenario"), bag=str(path))
    return m
