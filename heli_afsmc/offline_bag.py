"""An offline flight written as the graph's bag: same topics, same encoders, same writer.

The offline engine stays a plain loop with no ROS (``engines/offline.py``); after the flight, its
record is replayed into a :class:`~heli_bag_recorder.writer.McapBagWriter` with the encoders the
nodes publish with (:mod:`heli_common.ros.messages`) and the scene the recorder derives
(:mod:`heli_common.ros.scene`). Per control tick k (stamp ``k * period``): ``/clock``, the plant's
``/heli/pose``, ``/heli/twist``, ``/heli/wind`` at the tick's state, the trajectory node's three
references, and for every tick that was commanded the controller's U and the inverter's Ua; the
final state (tick n) has no command, as in a graph bag. A flight that stopped early ends its bag
at the last state it reached. Since the offline engine and the graph fly bit-identical states and
commands (tests/test_graph.py), the payloads equal the graph's bag (tests/test_offline_bag.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from heli_afsmc.analysis.metrics import FlightRecord
from heli_bag_recorder.writer import McapBagWriter
from heli_common.ros import messages, topics
from heli_common.ros.scene import SceneDeriver, reference_path
from heli_common.scenario import Scenario
from heli_common.signals import ATTITUDE, BODY_RATES, POSITION, VELOCITY
from heli_sim_node.wind import wind_acceleration
from trajectory_node.reference import make_trajectory

FLUSH_EVERY_S = 1.0
"""Sim seconds between chunk flushes, as the recorder's default ``flush_interval_s``."""



def write_offline_bag(path: Path, record: FlightRecord, scenario: Scenario, controller: str, interrupted: bool = False) -> Path:
    """Write ``record`` (an offline flight of ``scenario``, with its physics-rate ``states``) to ``path``;
    ``interrupted``: the flight was stopped by Ctrl-C or SIGTERM (kept in the metadata for the bag's readers).

    Returns the path. Raises ``ValueError`` for an unwritable path and
    :class:`~heli_bag_recorder.writer.BagWriteError` for a failing write (both one-line messages).
    """
    if record.states is None:
        raise ValueError("the record has no plant states (not an offline flight)")
    rates = scenario.rates
    sub = rates.substeps
    period = rates.control_period_ns
    states = record.states[::sub]  # (n + 1, 12): the state at every control tick, the last one included
    n_cmd = len(record.actuators)
    trajectory = make_trajectory(scenario.trajectory)
    n_states = len(states)
    measured = record.measured
    ref = trajectory(np.arange(n_states) * period / 1e9)
    writer = McapBagWriter(Path(path))
    try:
        writer.add_flight_info(yaml.safe_dump({"controller": controller, "engine": "offline", "pace": 0.0,
                                               "scenario": scenario.to_dict()} | ({"interrupted": True} if interrupted else {}),
                                              sort_keys=False))
        for topic in topics.FLIGHT_TOPICS:  # no nodes ran: no diagnostics nor node configurations
            writer.add_topic(topic, topics.TYPES[topic])
        writer.add_scene_topics()
        writer.write(topics.PATH, reference_path(trajectory, scenario.duration_s), 0)
        scene = SceneDeriver()
        flush_ticks = max(1, int(round(FLUSH_EVERY_S * rates.control_hz)))
        zero = (0.0, 0.0, 0.0)
        for k in range(n_states):
            ns = k * period
            s = states[k]
            m = measured[k] if measured is not None and k < len(measured) else s  # the last state was never read
            pose = messages.pose(ns, s[POSITION], s[ATTITUDE])  # the truth: the 3D scene shows where the vehicle is
            writer.write(topics.CLOCK, messages.clock(ns), ns)
            writer.write(topics.POSE, messages.pose(ns, m[POSITION], m[ATTITUDE]), ns)
            writer.write(topics.TWIST, messages.twist(ns, m[VELOCITY], m[BODY_RATES]), ns)
            writer.write(topics.GROUND_TRUTH_POSE, pose, ns)
            writer.write(topics.GROUND_TRUTH_TWIST, messages.twist(ns, s[VELOCITY], s[BODY_RATES]), ns)
            d = np.add(wind_acceleration(ns / 1e9, scenario.wind), record.turbulence[k] if record.turbulence is not None and k < n_cmd else 0.0)
            writer.write(topics.WIND, messages.vector(ns, d), ns)
            for scene_topic, data, scene_ns in scene.from_pose(pose):
                writer.write(scene_topic, data, scene_ns)
            writer.write(topics.REF_POSE, messages.pose(ns, ref.position[:, k], (0.0, 0.0, ref.yaw)), ns)
            if k < n_cmd:
                writer.write(topics.REF_TWIST, messages.twist(ns, ref.velocity[:, k], zero), ns)
                writer.write(topics.REF_ACCEL, messages.accel(ns, ref.acceleration[:, k]), ns)
                writer.write(topics.VIRTUAL_CONTROL, messages.wrench(ns, record.virtual_control[k]), ns)
                writer.write(topics.ACTUATORS, messages.joint(ns, record.actuators[k]), ns)
                if record.actuators_applied is not None:
                    writer.write(topics.ACTUATORS_APPLIED, messages.joint(ns, record.actuators_applied[k]), ns)
            if k % flush_ticks == flush_ticks - 1:
                writer.flush()
    finally:
        writer.close()
    return writer.path
