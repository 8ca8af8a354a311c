"""rosbag2-layout MCAP writing of raw CDR messages (no ROS runtime needed).

Profile ``ros2``, one ``ros2msg`` schema per type (the root ``.msg`` text followed by every
dependency), ``cdr`` channels with ``offered_qos_profiles`` metadata, and the ``rosbag2``
metadata record; a ``heli_afsmc`` metadata record says what was flown. Chunks are compressed
with zstd (every MCAP reader decompresses them): the flight's doubles repeat their exponents and
the frame strings and headers repeat outright. The file is written by
:class:`~heli_bag_recorder.mcap_writer.ChunkedMcapWriter`, which writes what the MCAP library's
writer writes at a fraction of its cost per message.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from heli_bag_recorder.mcap_writer import ChunkedMcapWriter
from heli_common.ros import topics
from heli_common.ros.msgdefs import message_definition

# rosbag2's QoS enums: durability 1 transient local, 2 volatile; reliability 1 reliable; history 1 keep last.
QOS_YAML = ("- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
            "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n"
            "    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n")


class BagWriteError(RuntimeError):
    """The bag cannot be opened or written (unwritable path, full disk)."""


class McapBagWriter:
    """rosbag2-layout MCAP writer for raw CDR messages."""

    def __init__(self, path: Path, chunk_size: int = 256 * 1024, compression: str = "zstd") -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "wb")
            self._w = ChunkedMcapWriter(self._f, chunk_size=chunk_size, compression=compression)
            self._w.start(profile="ros2", library="heli-afsmc")
            self._f.flush()  # fail here, at start, if the medium takes nothing
        except OSError as exc:
            raise ValueError(f"cannot open bag {self.path} for writing: {exc.strerror or exc}") from exc
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self._closed = False

    def add_topic(self, topic: str, type_name: str, depth: int = 500, latched: bool = False) -> None:
        """Register ``topic``; ``latched``: offered transient-local (a message kept for late joiners)."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(type_name, "ros2msg", message_definition(type_name).encode())
        self.channels[topic] = self._w.register_channel(
            topic, "cdr", self._schemas[type_name],
            metadata={"offered_qos_profiles": QOS_YAML.format(depth=depth, durability=1 if latched else 2), "topic_type_hash": ""},
        )

    def add_scene_topics(self) -> None:
        """Register the 3D view's topics (:data:`heli_common.ros.topics.SCENE_TYPES`), the path latched."""
        for topic, type_name in topics.SCENE_TYPES.items():
            self.add_topic(topic, type_name, **({"depth": 1, "latched": True} if topic == topics.PATH else {}))

    def write(self, topic: str, data: bytes, ns: int) -> None:
        """``data`` on ``topic`` (added before), logged and published at ``ns``, numbered in its topic from 0."""
        try:
            self._w.add_message(self.channels[topic], ns, data)
        except OSError as exc:
            raise self.write_error(exc) from exc

    def message_writer(self, topic: str) -> Callable[[int, bytes], None]:
        """:meth:`write` of ``topic``'s messages as ``(ns, data)``, with no lookup by topic name: for
        a caller that writes every message of a flight. It raises the OSError of a file that takes
        nothing, which :meth:`write_error` turns into the BagWriteError :meth:`write` raises."""
        return partial(self._w.add_message, self.channels[topic])

    def write_error(self, exc: OSError) -> BagWriteError:
        """The one line of a write to this bag that failed with ``exc``."""
        return BagWriteError(f"writing bag {self.path} failed: {exc.strerror or exc}")

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic, every added topic in the order added."""
        written = self._w.message_counts
        return {topic: written.get(channel, 0) for topic, channel in self.channels.items()}

    @property
    def first_ns(self) -> int | None:
        """The earliest stamp written (None before the first message)."""
        return self._w.log_time_span[0]

    @property
    def last_ns(self) -> int:
        """The latest stamp written (0 before the first message)."""
        return self._w.log_time_span[1]

    def flush(self) -> None:
        """End the open chunk and push it to the file (what survives a SIGKILL)."""
        try:
            self._w.flush()  # ends the open chunk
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
            lines += [f"    - topic_metadata:\n        name: {topic}\n        type: {topics.ANY_BAG_TYPES.get(topic, '')}\n"
                      f"        serialization_format: cdr\n        offered_qos_profiles: []\n        type_description_hash: \"\"\n"
                      f"      message_count: {n}"]
        lines += ["  compression_format: \"\"", "  compression_mode: \"\"", "  relative_file_paths: []", "  files: []",
                  "  custom_data: ~", "  ros_distro: jazzy"]
        return "\n".join(lines) + "\n"
