"""A reader of the whole flight says how far it has got: the stamp through which it has taken
every per-tick topic (:data:`heli_common.ros.topics.TICK_TOPICS`), on
:data:`~heli_common.ros.topics.READER_PROGRESS`. A lockstep plant keeps within a window of the
slowest reader (:class:`heli_sim_node.lockstep.ReaderWindow` says why), so that a reader starved
of the CPU makes the flight wait instead of losing what the writers' histories no longer hold.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from heli_common.ros import qos, topics

REPORT_PERIOD_S = 0.02
"""Wall seconds between reports: at the processes engine's lockstep speed a few tens of ticks,
well inside the plant's window."""


def through_ns(last_stamps: Mapping[str, int | None]) -> int:
    """The stamp through which every per-tick topic has been taken: the oldest of the newest stamps
    of the per-tick topics taken so far (0 before any: the flight's first state)."""
    taken = [ns for t in topics.TICK_TOPICS if (ns := last_stamps.get(t)) is not None]
    return min(taken, default=0)


class ProgressReport:
    """Publishes ``through()`` (a stamp, ns) every :data:`REPORT_PERIOD_S` of wall time when it
    has moved, latched, ``frame_id`` the node's name; the first report goes out at once, so a plant
    knows its reader before its first step. ``own_timer`` False: the node calls :meth:`publish`
    from a steady timer of its own at that period."""

    def __init__(self, node, through: Callable[[], int], own_timer: bool = True) -> None:
        self.through, self.name = through, node.get_name()
        self.pub = node.create_publisher(Header, topics.READER_PROGRESS, qos.LATCHED, event_callbacks=qos.publisher_events())
        self._sent: int | None = None
        self.publish()
        if own_timer:
            node.create_timer(REPORT_PERIOD_S, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        ns = self.through()
        if ns == self._sent:
            return
        self._sent = ns
        self.pub.publish(Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=self.name))
