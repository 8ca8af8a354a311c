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
The bag also holds the ``/heli/node_config`` that the nodes flying the same flight announce at
start (:func:`offline_node_configs`: the plant, the controller and the inverter, whose parameters
the offline engine flies), so that it says what flew it as a graph bag does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from heli_afsmc.analysis.metrics import FlightRecord
from heli_bag_recorder.writer import McapBagWriter
from heli_common.paramspec import DEFAULT_PARAMS_FILE, config_document, flatten, load_node_parameters, validate
from heli_common.ros import cdr, messages, topics
from heli_common.ros.scene import SceneDeriver, reference_path
from heli_common.scenario import Scenario
from heli_common.signals import ATTITUDE, BODY_RATES, POSITION, VELOCITY
from heli_sim_node.wind import wind_acceleration
from trajectory_node.commanded import commanded_reference

FLUSH_EVERY_S = 1.0
"""Sim seconds between chunk flushes, as the recorder's default ``flush_interval_s``."""

OFFLINE_NODES = ("heli_sim_node", "heli_controller_node", "heli_inverter_node")
"""The nodes whose parameters the offline engine flies (the trajectory is the scenario's; no recorder runs)."""


def offline_node_configs(scenario: Scenario, controller: str, params_file: Path | str | None = None) -> list[dict]:
    """The ``/heli/node_config`` documents the graph's nodes announce at start for this flight:
    each node's parameters from the params file (default: the package's) with the flight's own
    layered on top (:func:`heli_afsmc.engines.graph.flight_params`, as the graph engines pass
    them), validated by the node's specs."""
    from heli_afsmc.engines.graph import flight_params
    from heli_controller_node.config import CONTROLLER_SPECS
    from heli_inverter_node.config import INVERTER_SPECS
    from heli_sim_node.config import SIM_SPECS

    base = Path(params_file) if params_file is not None else DEFAULT_PARAMS_FILE
    flight = flight_params(scenario, controller, 0.0, None, recorder=False, engine="offline")
    specs = {"heli_sim_node": SIM_SPECS, "heli_controller_node": CONTROLLER_SPECS, "heli_inverter_node": INVERTER_SPECS}
    docs = []
    for node in OFFLINE_NODES:
        values = load_node_parameters(node, base)
        for section in ("/**", node):
            values |= flatten(flight.get(section, {}).get("ros__parameters", {}))
        docs.append(config_document(node, validate(specs[node], values, strict=False), "start", [str(base)]))
    return docs


def write_offline_bag(path: Path, record: FlightRecord, scenario: Scenario, controller: str,
                      params_file: Path | str | None = None, interrupted: bool = False) -> Path:
    """Write ``record`` (an offline flight of ``scenario`` flown with ``params_file``, default the
    package's, with its physics-rate ``states``) to ``path``; ``interrupted``: the flight was
    stopped by Ctrl-C or SIGTERM (kept in the metadata for the bag's readers).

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
    trajectory = commanded_reference(scenario.trajectory, scenario.waypoints, scenario.setpoints, period)
    n_states = len(states)
    # /heli/pose carries what the legacy sensor model measured (the truth without it); with a sensor
    # suite the controller read the estimator, which this bag does not hold (the graph's bag does).
    measured = record.measured if scenario.suite is None else None
    ref = trajectory(np.arange(n_states) * period / 1e9)
    ref_yaw = np.broadcast_to(ref.yaw, (n_states,))  # a constant yaw (the named trajectories: 0) or one per tick
    writer = McapBagWriter(Path(path))
    try:
        writer.add_flight_info(yaml.safe_dump({"controller": controller, "engine": "offline", "pace": 0.0,
                                               "scenario": scenario.to_dict()} | ({"interrupted": True} if interrupted else {}),
                                              sort_keys=False))
        for topic in topics.FLIGHT_TOPICS:  # no nodes ran: no diagnostics
            writer.add_topic(topic, topics.TYPES[topic])
        writer.add_topic(topics.NODE_CONFIG, topics.TYPES[topics.NODE_CONFIG])  # as the recorder registers it
        writer.add_scene_topics()
        for doc in offline_node_configs(scenario, controller, params_file):
            writer.write(topics.NODE_CONFIG, cdr.encode_string(json.dumps(doc)), 0)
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
            writer.write(topics.REF_POSE, messages.pose(ns, ref.position[:, k], (0.0, 0.0, ref_yaw[k])), ns)
            writer.write(topics.REF_TWIST, messages.twist(ns, ref.velocity[:, k], zero), ns)
            writer.write(topics.REF_ACCEL, messages.accel(ns, ref.acceleration[:, k]), ns)
            if k < n_cmd:  # topics.COMMANDS: the final state is answered by the reference, not stepped
                writer.write(topics.VIRTUAL_CONTROL, messages.wrench(ns, record.virtual_control[k]), ns)
                writer.write(topics.ACTUATORS, messages.joint(ns, record.actuators[k]), ns)
                if record.demanded_force is not None:
                    writer.write(topics.DEMANDED_FORCE, messages.vector(ns, record.demanded_force[k]), ns)
                if record.actuators_applied is not None:
                    writer.write(topics.ACTUATORS_APPLIED, messages.joint(ns, record.actuators_applied[k]), ns)
            if k % flush_ticks == flush_ticks - 1:
                writer.flush()
    finally:
        writer.close()
    return writer.path
