"""heli_bag_recorder: writes the flight to an MCAP bag in rosbag2's layout.

Raw (CDR) subscriptions, written without re-serialising: profile ``ros2``, one ``ros2msg``
schema per type (the root ``.msg`` text followed by every dependency), ``cdr`` channels with
``offered_qos_profiles`` metadata, and the ``rosbag2`` metadata record. ``log_time`` and
``publish_time`` are the message's header stamp (sim time), read straight from the CDR bytes,
so the bag is reproducible. A message repeating the last one of its topic byte for byte (a
lockstep retry: the nodes' encoding is deterministic) is not written twice; anything else on the
wire is, a foreign message with a duplicate stamp included. Chunks are flushed every ``flush_interval_s`` of sim time.

The 3D scene (:mod:`heli_common.ros.scene`): with every ``/heli/pose`` the recorder writes the
``/tf`` derived from it and, a few times a second, the helicopter's markers; ``/trajectory/path``
comes latched from trajectory_node. ``listeners`` (the in-process live view) are called with every
message written, ``(topic, data, stamp_ns)``, after it is in the bag.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool

from heli_bag_recorder.writer import BagWriteError, McapBagWriter
from heli_common.paramspec import ParamSpec
from heli_common.ros import qos, topics
from heli_common.ros.cdr import CdrError, stamp_ns
from heli_common.ros.diagnostics import ThrottledLog
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.msgdefs import message_class
from heli_common.ros.node_main import FatalNodeError, spin_node
from heli_common.ros.ros_params import declare
from heli_common.ros.scene import SceneDeriver

NODE_NAME = "heli_bag_recorder"
RECORDER_SPECS = [
    ParamSpec("output", "str", "flight.mcap", "Bag file to write (.mcap)", read_only=True),
    ParamSpec("flush_interval_s", "float", 1.0, "Sim seconds between chunk flushes (crash safety)", 0.001, 3600.0, read_only=True),
    ParamSpec("flight_info", "str", "", "YAML describing the flight (controller, scenario), stored in the bag's heli_afsmc metadata",
              read_only=True),
]


class HeliBagRecorder(Node):
    def __init__(self, **kwargs) -> None:
        # Read-only parameters only: no parameter services (fewer wait-set entities per spin).
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, RECORDER_SPECS)
        self.bag = McapBagWriter(Path(self.params["output"]))
        self.bag.add_flight_info(self.params["flight_info"])
        self.flush_ns = int(self.params["flush_interval_s"] * 1e9)
        self._next_flush = self.flush_ns
        self.last_stamp: dict[str, int] = {}  # per topic, of the last message written
        self.last_data: dict[str, bytes] = {}
        self.error: str | None = None
        self.subs = []
        for topic in topics.RECORDED:
            typ = topics.TYPES[topic]
            self.bag.add_topic(topic, typ)
            self.subs.append(self.create_subscription(message_class(typ), topic, lambda data, t=topic: self._on_raw(t, data), qos.for_topic(topic),
                                                      raw=True, event_callbacks=qos.subscription_events()))
        self.scene = SceneDeriver()
        self.bag.add_scene_topics()
        # Not part of readiness: latched, so it arrives whenever its publisher and we match.
        self.sub_path = self.create_subscription(message_class(topics.SCENE_TYPES[topics.PATH]), topics.PATH,
                                                 lambda data: self._on_raw(topics.PATH, data), qos.REFERENCE_PATH, raw=True,
                                                 event_callbacks=qos.subscription_events())
        self.listeners: list = []
        self.pub_ready = self.create_publisher(Bool, topics.RECORDER_READY, qos.LATCHED)
        self._ready_timer = self.create_timer(0.02, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.log = ThrottledLog(self)
        self.matches = MatchReporter(self)
        self.domain_guard = DomainGuard(self)

    def _check_ready(self) -> None:
        """Announce (latched) once every recorded topic has a matched publisher, so that a plant
        waiting for the recorder starts only when nothing of the flight can be missed."""
        if all(s.get_publisher_count() >= 1 for s in self.subs):
            self.pub_ready.publish(Bool(data=True))
            self._ready_timer.cancel()

    def _on_raw(self, topic: str, data: bytes) -> None:
        if self.error:
            return
        try:
            ns = self.bag.last_ns if topic in topics.UNSTAMPED else stamp_ns(data)
        except CdrError as exc:  # a foreign publisher's garbage: it has no time to be logged at
            self.log(topic, f"{topic}: not recorded: {exc}")
            return
        if self.last_data.get(topic) == data:
            return  # a retried step (the same bytes again): already recorded
        self.last_data[topic] = data
        self.last_stamp[topic] = ns
        try:
            self._write(topic, data, ns)
            if topic == topics.POSE:
                try:
                    for scene_topic, scene_data, scene_ns in self.scene.from_pose(data):
                        self._write(scene_topic, scene_data, scene_ns)
                except CdrError:
                    pass  # not a PoseStamped: recorded as it came, with no scene
            if ns >= self._next_flush:
                self.bag.flush()
                self._next_flush = ns + self.flush_ns
        except BagWriteError as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)
            raise FatalNodeError(self.error) from exc

    def _write(self, topic: str, data: bytes, ns: int) -> None:
        self.bag.write(topic, data, ns)
        for listener in self.listeners:
            listener(topic, data, ns)

    def destroy_node(self) -> None:
        try:
            self.bag.close()
        except BagWriteError as exc:
            if not self.error:  # the failing write was already reported once
                self.error = str(exc)
                self.get_logger().error(self.error)
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(HeliBagRecorder, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
