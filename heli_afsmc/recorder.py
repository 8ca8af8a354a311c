"""heli_bag_recorder: writes the flight to an MCAP bag in rosbag2's layout.

Raw (CDR) subscriptions, written without re-serialising: profile ``ros2``, one ``ros2msg``
schema per type (the root ``.msg`` text followed by every dependency), ``cdr`` channels with
``offered_qos_profiles`` metadata, and the ``rosbag2`` metadata record. ``log_time`` and
``publish_time`` are the message's header stamp (sim time), read straight from the CDR bytes,
so the bag is reproducible. A message repeating the last one of its topic byte for byte (a
lockstep retry: the nodes' encoding is deterministic) is not written twice; anything else on the
wire is, a foreign message with a duplicate stamp included. Chunks are flushed every ``flush_interval_s`` of sim time.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mcap.writer import CompressionType, Writer
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool

from heli_common import qos, topics
from heli_common.cdr import CdrError, stamp_ns
from heli_common.msgdefs import message_class, message_definition
from heli_common.node_main import FatalNodeError, spin_node
from heli_common.paramspec import ParamSpec
from heli_common.ros_params import declare

NODE_NAME = "heli_bag_recorder"
RECORDER_SPECS = [
    ParamSpec("output", "str", "flight.mcap", "Bag file to write (.mcap)", read_only=True),
    ParamSpec("flush_interval_s", "float", 1.0, "Sim seconds between chunk flushes (crash safety)", 0.001, 3600.0, read_only=True),
    ParamSpec("flight_info", "str", "", "YAML describing the flight (controller, scenario), stored in the bag's heli_afsmc metadata",
              read_only=True),
]
QOS_YAML = ("- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
            "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n"
            "    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n")


class BagWriteError(FatalNodeError):
    """The bag cannot be opened or written (unwritable path, full disk)."""


class McapBagWriter:
    """rosbag2-layout MCAP writer for raw CDR messages."""

    def __init__(self, path: Path, chunk_size: int = 256 * 1024) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "wb")
            self._w = Writer(self._f, chunk_size=chunk_size, compression=CompressionType.NONE)
            self._w.start(profile="ros2", library="heli-afsmc")
            self._f.flush()  # fail here, at start, if the medium takes nothing
        except OSError as exc:
            raise ValueError(f"cannot open bag {self.path} for writing: {exc.strerror or exc}") from exc
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns = 0
        self._closed = False

    def add_topic(self, topic: str, type_name: str, depth: int = 500) -> None:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(type_name, "ros2msg", message_definition(type_name).encode())
        self.channels[topic] = self._w.register_channel(
            topic, "cdr", self._schemas[type_name],
            metadata={"offered_qos_profiles": QOS_YAML.format(depth=depth), "topic_type_hash": ""},
        )
        self.counts[topic] = 0

    def write(self, topic: str, data: bytes, ns: int) -> None:
        try:
            self._w.add_message(self.channels[topic], log_time=ns, data=data, publish_time=ns, sequence=self.counts[topic])
        except OSError as exc:
            raise BagWriteError(f"writing bag {self.path} failed: {exc.strerror or exc}") from exc
        self.counts[topic] += 1
        self.first_ns = ns if self.first_ns is None else min(self.first_ns, ns)
        self.last_ns = max(self.last_ns, ns)

    def flush(self) -> None:
        """End the open chunk and push it to the file (what survives a SIGKILL)."""
        try:
            self._w.flush()  # mcap >= 1.2: ends the open chunk
            self._f.flush()
        except OSError as exc:
            raise BagWriteError(f"flushing bag {self.path} failed: {exc.strerror or exc}") from exc

    def add_flight_info(self, text: str) -> None:
        """What was flown (controller, scenario) as a ``heli_afsmc`` metadata record."""
        if text:
            self._w.add_metadata("heli_afsmc", {"flight": text})

    def close(self) -> None:
        """Finish the file (summary, footer). Safe to call twice; a write error is raised once."""
        if self._closed:
            return
        self._closed = True
        try:
            self._w.add_metadata("rosbag2", {"serialized_metadata": self._metadata_yaml()})
            self._w.finish()
            self._f.close()
        except OSError as exc:
            raise BagWriteError(f"finishing bag {self.path} failed: {exc.strerror or exc}") from exc

    def _metadata_yaml(self) -> str:
        first = self.first_ns or 0
        lines = ["rosbag2_bagfile_information:", "  version: 9", "  storage_identifier: mcap",
                 f"  duration:\n    nanoseconds: {self.last_ns - first}",
                 f"  starting_time:\n    nanoseconds_since_epoch: {first}",
                 f"  message_count: {sum(self.counts.values())}", "  topics_with_message_count:"]
        for topic, n in self.counts.items():
            lines += [f"    - topic_metadata:\n        name: {topic}\n        type: {topics.TYPES.get(topic, '')}\n"
                      f"        serialization_format: cdr\n        offered_qos_profiles: []\n        type_description_hash: \"\"\n"
                      f"      message_count: {n}"]
        lines += ["  compression_format: \"\"", "  compression_mode: \"\"", "  relative_file_paths: []", "  files: []",
                  "  custom_data: ~", "  ros_distro: jazzy"]
        return "\n".join(lines) + "\n"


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
        self.ready = False
        self.pub_ready = self.create_publisher(Bool, topics.RECORDER_READY, qos.LATCHED)
        self._ready_timer = self.create_timer(0.02, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check_ready(self) -> None:
        """Announce (latched) once every recorded topic has a matched publisher, so that a plant
        waiting for the recorder starts only when nothing of the flight can be missed."""
        if all(s.get_publisher_count() >= 1 for s in self.subs):
            self.ready = True
            self.pub_ready.publish(Bool(data=True))
            self._ready_timer.cancel()

    def _on_raw(self, topic: str, data: bytes) -> None:
        if self.error:
            return
        try:
            ns = stamp_ns(data)
        except CdrError as exc:  # a foreign publisher's garbage: it has no time to be logged at
            self.get_logger().warn(f"{topic}: not recorded: {exc}", throttle_duration_sec=1.0)
            return
        if self.last_data.get(topic) == data:
            return  # a retried step (the same bytes again): already recorded
        self.last_data[topic] = data
        self.last_stamp[topic] = ns
        try:
            self.bag.write(topic, data, ns)
            if ns >= self._next_flush:
                self.bag.flush()
                self._next_flush = ns + self.flush_ns
        except BagWriteError as exc:
            self.error = str(exc)
            self.get_logger().error(self.error)
            raise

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
