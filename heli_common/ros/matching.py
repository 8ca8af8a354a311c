"""Endpoint matching on both sides, announced so that the plant starts only when nothing is lost.

A reliable DDS writer delivers only to readers it has itself matched, and the two sides of a
match are discovered independently: the recorder seeing a publisher (reader side, its
``/heli/recorder/ready``) or the ROS graph listing a subscriber says nothing about whether the
publishing process has matched that reader yet, and a sample published in between never reaches
it. So each node announces, latched on :data:`heli_common.ros.topics.PUBLISHER_MATCHES`, how
many readers each of its flight publishers has matched and how many writers each of its
subscriptions has, and the plant's start condition counts those. A paced flight never publishes a step twice, so what falls in
that gap is lost for good (the failure this guards against: a CI run's bag of a paced
five-process flight began 44 ticks late, at t = 0.088 s).
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from heli_common.ros import qos, topics

POLL_S = 0.02  # wall seconds between looks at the match counts, until sim time starts
WRITER, READER = "writer ", "reader "  # key prefixes: a writer's matched readers, a reader's matched writers


def parse_required(text: str) -> dict[str, int]:
    """``"/topic=count,/topic"`` (the plant's ``require_subscribers``) -> ``{topic: count}``, a
    missing count meaning 1; ValueError naming the item that is not of that form."""
    required = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        topic, _, count = item.partition("=")
        if not topic.startswith("/") or not (count or "1").isdecimal():
            raise ValueError(f"require_subscribers: {item!r} is not /topic=count (e.g. /heli/pose=2)")
        required[topic] = int(count or 1)
    return required


class MatchReporter:
    """Polls the node's publishers and subscriptions of the flight's topics on the steady clock
    and publishes what each has matched (a writer's readers, a reader's writers) whenever a count
    changes; stops once the node's sim time has started (the flight is under way, the start
    decision taken), so it never runs beside the flight. The node's own ``/clock`` reader (its
    sim-time source) is among them."""

    def __init__(self, node, started=None) -> None:
        """``started()``: whether the flight is under way, for a node that does not run on sim time
        (default: its sim time has started)."""
        self.node = node
        self.started = started or (lambda: self.node.get_parameter("use_sim_time").value and self.node.get_clock().now().nanoseconds > 0)
        self.pub = node.create_publisher(DiagnosticStatus, topics.PUBLISHER_MATCHES, qos.LATCHED)
        self._last: list[KeyValue] | None = None
        self.timer = node.create_timer(POLL_S, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _poll(self) -> None:
        flight = topics.FLIGHT_TOPICS + tuple(topics.SUITE_TYPES)
        values = [KeyValue(key=WRITER + p.topic_name, value=str(p.get_subscription_count())) for p in self.node.publishers
                  if p.topic_name in flight]
        values += [KeyValue(key=READER + s.topic_name, value=str(s.get_publisher_count())) for s in self.node.subscriptions
                   if s.topic_name in flight]
        if values != self._last:
            self._last = values
            self.pub.publish(DiagnosticStatus(name=self.node.get_fully_qualified_name(), values=values))
        if self.started():
            self.timer.cancel()


class MatchTable:
    """What the reporters announced: per topic, the fewest readers any reporting writer has
    matched; and whether every reporting reader has matched a writer."""

    def __init__(self) -> None:
        self._by_node: dict[str, dict[str, int]] = {}

    def update(self, status: DiagnosticStatus) -> None:
        try:
            self._by_node[status.name] = {kv.key: int(kv.value) for kv in status.values}
        except ValueError:
            pass  # not a reporter's message: ignored

    def readers_matched(self, topic: str) -> int:
        """Readers matched by the writers of ``topic`` (the fewest over its reporting writers; 0
        while none has reported)."""
        counts = [c[WRITER + topic] for c in self._by_node.values() if WRITER + topic in c]
        return min(counts) if counts else 0

    def every_reader_matched(self) -> bool:
        """Every subscription of every reporting node has matched at least one writer."""
        return all(n >= 1 for c in self._by_node.values() for k, n in c.items() if k.startswith(READER))

    def satisfied(self, required: dict[str, int], own: dict[str, int]) -> bool:
        """Every reporting reader has a writer and every ``required`` topic's writers have matched
        that many readers; ``own`` holds the asking node's writers' counts, asked directly."""
        return self.every_reader_matched() and all(own.get(t, self.readers_matched(t)) >= n for t, n in required.items())
