"""heli_foxglove_bridge: serves a running graph to Foxglove over its WebSocket protocol.

For a graph started by hand (README "Running the nodes yourself"): subscribes raw (CDR bytes,
nothing decoded) to every topic the recorder records, derives ``/tf`` and the markers from
``/heli/pose`` as the recorder does (:mod:`heli_common.ros.scene`), and hands every message to a
:class:`~heli_foxglove_bridge.live.LiveView` on ``ws://127.0.0.1:<port>``. An in-process flight
(``heli-afsmc fly --live``) does not start this node: the recorder feeds its live view directly.
Like the recorder it reports how far it has taken the flight on ``/heli/reader_progress``, so a
lockstep flight waits for it rather than let a starved bridge miss poses.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from heli_common.paramspec import ParamSpec
from heli_common.rates import RATE_SPECS
from heli_common.ros import qos, topics
from heli_common.ros.cdr import CdrError, stamp_ns
from heli_common.ros.diagnostics import ThrottledLog
from heli_common.ros.msgdefs import message_class
from heli_common.ros.node_main import FatalNodeError, spin_node
from heli_common.ros.reader_progress import ProgressReport, through_ns
from heli_common.ros.ros_params import declare
from heli_common.ros.scene import SceneDeriver
from heli_foxglove_bridge.live import DEFAULT_PORT, LiveView, StampGaps

NODE_NAME = "heli_foxglove_bridge"
BRIDGE_SPECS = [
    ParamSpec("port", "int", DEFAULT_PORT, "TCP port of the Foxglove WebSocket server on 127.0.0.1 (0: any free port)", 0, 65535,
              read_only=True),
    *(s for s in RATE_SPECS if s.name == "rates.control_hz"),  # /heli/pose's period: a gap in its stamps is a lost pose
]


class HeliFoxgloveBridge(Node):
    def __init__(self, **kwargs) -> None:
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, BRIDGE_SPECS)
        import foxglove

        foxglove.set_log_level("INFO")  # the SDK's word when it drops a slow client's messages ("outbox ... full") reaches the log
        try:
            self.live = LiveView(self.params["port"])
        except Exception as exc:  # the SDK raises its own error types (port in use, ...)
            raise FatalNodeError(f"cannot start the Foxglove server on port {self.params['port']}: {exc}") from exc
        self.scene = SceneDeriver()
        self.newest_ns = 0
        self.last_data: dict[str, bytes] = {}
        self.last_ns: dict[str, int] = {}  # per stamped topic, the newest stamp served
        self.poses = StampGaps(1_000_000_000 // self.params["rates.control_hz"])
        self.subs = []
        for topic in topics.RECORDED:
            self.subs.append(self.create_subscription(message_class(topics.TYPES[topic]), topic, lambda data, t=topic: self._on_raw(t, data),
                                                      qos.for_topic(topic), raw=True, event_callbacks=qos.subscription_events()))
        self.subs.append(self.create_subscription(message_class(topics.SCENE_TYPES[topics.PATH]), topics.PATH,
                                                  lambda data: self._on_raw(topics.PATH, data), qos.REFERENCE_PATH, raw=True,
                                                  event_callbacks=qos.subscription_events()))
        self.log = ThrottledLog(self)
        self.progress = ProgressReport(self, lambda: through_ns(self.last_ns))  # a lockstep flight waits for the live view too
        self.get_logger().info(f"Foxglove WebSocket server at {self.live.url}")

    def _on_raw(self, topic: str, data: bytes) -> None:
        if self.last_data.get(topic) == data:
            return  # a lockstep retry (the same bytes again): served once, as the recorder records it once
        self.last_data[topic] = data
        if topic in topics.UNSTAMPED:  # no header: served at the newest sim time seen, as the recorder logs it
            ns = self.newest_ns
        else:
            try:
                ns = stamp_ns(data)
            except CdrError as exc:
                self.log(topic, f"{topic}: not served: {exc}")
                return
            if topic in topics.FLIGHT_TOPICS:
                self.newest_ns = max(self.newest_ns, ns)
            self.last_ns[topic] = ns
        self.live.log(topic, data, ns)
        if topic == topics.POSE:
            self.poses.seen(ns)
            try:
                for scene_topic, scene_data, scene_ns in self.scene.from_pose(data):
                    self.live.log(scene_topic, scene_data, scene_ns)
            except CdrError:
                pass  # not a PoseStamped: served as it came, with no scene

    def destroy_node(self) -> None:
        if self.poses.missed:
            self.get_logger().warning(f"{self.poses.missed} of {self.poses.missed + self.poses.count} poses of the flight never reached "
                                      "the live view (lost on their way to this node: a process starved of the CPU)")
        self.live.stop()
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(HeliFoxgloveBridge, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
