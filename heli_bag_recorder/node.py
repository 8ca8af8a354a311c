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

The callbacks only check a message's stamp, drop a repeat and hand it to
:mod:`heli_bag_recorder.recording`, which writes it, the scene, the flushes and zstd: in the
callback, or with ``writer_thread`` on a writer thread (off by default; that module says why).
A write that fails (a full disk) stops the recorder at
its next message (:class:`FatalNodeError`, one line).

The recorder reports on ``/heli/reader_progress`` how far it has taken the flight
(:mod:`heli_common.ros.reader_progress`): a lockstep plant waits for it rather than let the
writers' histories drop what a starved recorder had not yet taken.

With ``end_s`` and ``done_file`` the recorder says, in that file, once it has taken every topic's
last message of the flight (:func:`final_stamp_ns`); the processes engine stops it only then.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool

from heli_bag_recorder.recording import QueuedRecording
from heli_bag_recorder.writer import BagWriteError, McapBagWriter
from heli_common.paramspec import ParamSpec
from heli_common.rates import RATE_SPECS
from heli_common.ros import qos, topics
from heli_common.ros.cdr import CdrError, stamp_ns
from heli_common.ros.diagnostics import ThrottledLog
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.msgdefs import message_class
from heli_common.ros.node_main import FatalNodeError, spin_node
from heli_common.ros.reader_progress import REPORT_PERIOD_S, ProgressReport, through_ns
from heli_common.ros.ros_params import declare

NODE_NAME = "heli_bag_recorder"
RECORDER_SPECS = [
    ParamSpec("output", "str", "flight.mcap", "Bag file to write (.mcap)", read_only=True),
    ParamSpec("flush_interval_s", "float", 1.0, "Sim seconds between chunk flushes (crash safety)", 0.001, 3600.0, read_only=True),
    ParamSpec("writer_thread", "bool", False, "Write the bag on a thread of its own instead of in the callback (off in both engines: "
              "slower, heli_bag_recorder.recording says why)", read_only=True),
    ParamSpec("flight_info", "str", "", "YAML describing the flight (controller, scenario), stored in the bag's heli_afsmc metadata",
              read_only=True),
    ParamSpec("end_s", "float", 0.0, "Sim time of the flight's final state: commands stamped at or after it (the chain's answer to a "
              "state the plant no longer steps) are not recorded, so the bag holds the same ticks however the flight's end races; "
              "0: record every command (a graph started by hand)", 0.0, 1e9, read_only=True),
    ParamSpec("done_file", "str", "", "With end_s: a file the recorder writes once it has taken the flight's last messages (every "
              "state topic's final state, every command topic's last tick or its answer to the final state), so that a supervisor "
              "stops it only then (the processes engine); empty: none", read_only=True),
    *(s for s in RATE_SPECS if s.name == "rates.control_hz"),  # a command topic's last tick is end_s - 1 / control_hz
    ParamSpec("sensor_topics", "str", "", "A sensor suite's topics to record too, comma-separated (the sensors' and the estimator's: "
              + ", ".join(topics.SUITE_TYPES) + ")", read_only=True),
]


def sensor_topics(values: dict) -> tuple[str, ...]:
    """The ``sensor_topics`` parameter's topics; ValueError naming one that is no suite topic."""
    names = tuple(t.strip() for t in values["sensor_topics"].split(",") if t.strip())
    for t in names:
        if t not in topics.SUITE_TYPES:
            raise ValueError(f"sensor_topics: {t!r} is not a sensor suite's topic ({', '.join(topics.SUITE_TYPES)})")
    return names


class _Recorded:
    """One recorded topic: what its callback needs without a lookup by topic name."""

    __slots__ = ("topic", "stamped", "end_ns", "final_ns", "answered_end", "last_data", "last_stamp")

    def __init__(self, topic: str, end_ns: int | None, period_ns: int) -> None:
        self.topic, self.stamped = topic, topic not in topics.UNSTAMPED
        command = topic in topics.COMMANDS
        self.end_ns = end_ns if command else None  # commands from this stamp on are not recorded
        self.final_ns = final_stamp_ns(topic, end_ns, period_ns)
        self.answered_end = False  # a command stamped at or after end_ns came (and was dropped)
        self.last_data: bytes | None = None
        self.last_stamp: int | None = None

    @property
    def complete(self) -> bool:
        """Whether the flight's last message of this topic has been taken (True for a topic not waited for)."""
        if self.final_ns is None or self.answered_end:
            return True
        return self.last_stamp is not None and self.last_stamp >= self.final_ns


def final_stamp_ns(topic: str, end_ns: int | None, period_ns: int) -> int | None:
    """The stamp of a flight's last recorded message on ``topic``, None where no flight end is known
    or the topic's last stamp is not fixed by it.

    The plant's state topics, the reference's and the estimator's end at the final state
    (``end_ns``); a command topic at the last stepped tick, ``end_ns - period_ns`` (a paced tick in
    failsafe has no command, so its answer to the final state, dropped, counts too). A sensor's
    last reading comes when its own rate and delay say, and /heli/node_config has no stamp."""
    if end_ns is None or topic in topics.UNSTAMPED or (topic in topics.SUITE_TYPES and topic not in topics.ESTIMATE_TOPICS):
        return None
    return end_ns - period_ns if topic in topics.COMMANDS else end_ns


class HeliBagRecorder(Node):
    def __init__(self, **kwargs) -> None:
        # Read-only parameters only: no parameter services (fewer wait-set entities per spin).
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, RECORDER_SPECS, check=sensor_topics)
        self.topics = {t: topics.TYPES[t] for t in topics.RECORDED} | {t: topics.SUITE_TYPES[t] for t in sensor_topics(self.params)}
        self.bag = McapBagWriter(Path(self.params["output"]))
        self.bag.add_flight_info(self.params["flight_info"])
        self.error: str | None = None
        self.listeners: list = []
        self.recorded: dict[str, _Recorded] = {}
        self.end_ns = int(round(self.params["end_s"] * 1e9)) or None  # commands from this stamp on are not recorded
        self.period_ns = 1_000_000_000 // self.params["rates.control_hz"]
        for topic, type_name in self.topics.items():
            self.bag.add_topic(topic, type_name)
        self.bag.add_scene_topics()
        self.recording = QueuedRecording(self.bag, int(self.params["flush_interval_s"] * 1e9), self.listeners,
                                         threaded=self.params["writer_thread"])
        self.subs = [self.create_subscription(message_class(type_name), topic, self._receiver(topic), qos.for_topic(topic),
                                              raw=True, event_callbacks=qos.subscription_events()) for topic, type_name in self.topics.items()]
        # Not part of readiness: latched, so it arrives whenever its publisher and we match.
        self.sub_path = self.create_subscription(message_class(topics.SCENE_TYPES[topics.PATH]), topics.PATH,
                                                 self._receiver(topics.PATH), qos.REFERENCE_PATH, raw=True,
                                                 event_callbacks=qos.subscription_events())
        self.pub_ready = self.create_publisher(Bool, topics.RECORDER_READY, qos.LATCHED)
        self.ready = False
        self.done_file = Path(self.params["done_file"]) if self.params["done_file"] and self.end_ns else None
        self.progress = ProgressReport(self, lambda: through_ns(self.last_stamp), own_timer=False)
        # Readiness, progress and the flight's end are not on the control path: a steady look every 20 ms.
        self.create_timer(REPORT_PERIOD_S, self._look, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.log = ThrottledLog(self)
        self.matches = MatchReporter(self)
        self.domain_guard = DomainGuard(self)

    @property
    def last_stamp(self) -> dict[str, int]:
        """Per topic, the stamp of the last message taken (queued to be written)."""
        return {t: r.last_stamp for t, r in self.recorded.items() if r.last_stamp is not None}

    @property
    def last_data(self) -> dict[str, bytes]:
        return {t: r.last_data for t, r in self.recorded.items() if r.last_data is not None}

    def _look(self) -> None:
        if not self.ready:
            self._check_ready()
        self.progress.publish()
        if self.done_file is not None:
            self._check_done()

    def _check_ready(self) -> None:
        """Announce (latched) once every recorded topic has a matched publisher, so that a plant
        waiting for the recorder starts only when nothing of the flight can be missed."""
        if all(s.get_publisher_count() >= 1 for s in self.subs):
            self.pub_ready.publish(Bool(data=True))
            self.ready = True

    @property
    def complete(self) -> bool:
        """Whether every recorded topic's last message of the flight (:func:`final_stamp_ns`) has been taken."""
        return all(t in self.recorded and self.recorded[t].complete for t in self.topics)

    def _check_done(self) -> None:
        """Once the flight's last messages are taken: say so in ``done_file`` (written whole, then renamed)."""
        if not self.complete:
            return
        done, self.done_file = self.done_file, None
        tmp = done.with_name(done.name + ".tmp")
        try:
            tmp.write_text("complete\n")
            tmp.replace(done)
        except OSError as exc:  # its supervisor then waits until its own deadline and says so
            self.get_logger().error(f"cannot write {done}: {exc}")

    def _receiver(self, topic: str):
        """The raw callback of ``topic``: a repeat of its last message byte for byte is dropped, and a
        command stamped at or after ``end_s``; anything else queued with its stamp (None for an unstamped topic: the writer's newest)."""
        rec = self.recorded[topic] = _Recorded(topic, self.end_ns, self.period_ns)
        recording = self.recording
        write = recording.writer(topic)

        def on_raw(data: bytes) -> None:
            if self.error or recording.error:
                self._fail()
                return
            if rec.stamped:
                try:
                    ns = stamp_ns(data)
                except CdrError as exc:  # a foreign publisher's garbage: it has no time to be logged at
                    self.log(topic, f"{topic}: not recorded: {exc}")
                    return
            else:
                ns = None
            if data == rec.last_data:
                return  # a retried step (the same bytes again): already recorded
            if rec.end_ns is not None and ns >= rec.end_ns:
                rec.answered_end = True
                return  # the answer to the final state: no tick of the flight
            rec.last_data, rec.last_stamp = data, ns
            try:
                write(data, ns)
            except BagWriteError as exc:  # written inline: the bag is failed from here on
                recording.error = str(exc)
                self._fail()

        return on_raw

    def _fail(self) -> None:
        """The writer failed: say it once and stop the node (FatalNodeError); later messages are dropped."""
        if self.error:
            return
        self.error = self.recording.error
        self.get_logger().error(self.error)
        raise FatalNodeError(self.error)

    def destroy_node(self) -> None:
        try:
            self.recording.close()
        except BagWriteError as exc:
            if not self.error:
                self.error = str(exc)
                self.get_logger().error(self.error)
        if self.recording.error and not self.error:  # a failed write no callback saw
            self.error = self.recording.error
            self.get_logger().error(self.error)
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(HeliBagRecorder, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
