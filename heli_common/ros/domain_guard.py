"""One graph per ROS domain: a node that finds a second graph in its domain stops the flight.

Two flights in one domain hear each other's messages: the controllers both answer each plant,
the recorders record both flights, and nothing fails until much later, if at all. So every
flight node runs a :class:`DomainGuard`, which stops the flight (:class:`FatalNodeError`, one
line naming the domain and the foreign node) when it finds

- another node of its own name: every guard announces its node's name and a random instance
  id on :data:`~heli_common.ros.topics.INSTANCES` twice a second, and a guard hearing its own
  name with another id knows a second node of that name is alive. (The ROS graph alone cannot
  tell: a node killed with SIGKILL stays listed until its DDS lease runs out, 2.8 s here (heli_common/config/fastdds.xml), and a
  restarted node would then see its own ghost.)
- a publisher of a topic it owns (one of the flight's topics it publishes) on a node of another
  name: an intruder, a ``bag play``, a node of someone else's graph.
"""

from __future__ import annotations

import os
import socket
import uuid

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType

from heli_common.ros import qos, topics
from heli_common.ros.node_main import FatalNodeError

PERIOD_S = 0.5  # steady seconds between announcements and looks at the graph
# Steady seconds from finding a second graph to stopping: its nodes must hear of ours too, and a
# running graph's nodes were discovered 0.15-3.4 s after a newcomer started here (six tries).
LINGER_S = 5.0
# A node of our name that the graph lists but that never announces itself (an older version, another
# tool) is foreign once listed this long: a node killed with SIGKILL stays listed 2.8 s here (lease 3 s), and
# the margin is for a loaded machine, whose lease checks run late.
GHOST_S = 25.0
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # what the graph calls the node of an endpoint discovered before its node


def foreign_publishers(own: str, endpoints: dict[str, list[str]]) -> list[tuple[str, str]]:
    """``(topic, node)`` for every publisher of an owned topic on a node not named ``own``.

    ``endpoints`` maps each topic the node owns to the fully qualified names of its publishers
    (the node's own included). A publisher whose node is not known yet (discovery lists the
    endpoint before its node's name) is left for a later look: it may be a node of ``own``'s name."""
    return [(topic, name) for topic, names in sorted(endpoints.items()) for name in sorted(set(names))
            if name != own and UNKNOWN_NODE not in name]


class DomainGuard:
    """Announces the node and checks its domain for a second graph (module docstring).

    What it finds becomes ``error`` (one line) :data:`LINGER_S` later; the node's spin loop then
    stops (:func:`raise_if_foreign`: a node process exits 1 with the line, an in-process flight
    stops with it). Until then it goes on announcing, so that the other graph's nodes, whose
    discovery of ours may lag behind ours of theirs, hear of it and stop too. Nothing is raised
    inside a callback: the EventsExecutor would log a traceback."""

    def __init__(self, node) -> None:
        self.node = node
        self.instance = uuid.uuid4().hex
        self.reason: str | None = None
        self.error: str | None = None
        self._found_ns = 0
        self._listed_twice_ns: int | None = None  # since when the graph lists a second node of our name
        self.fqn = node.get_fully_qualified_name()
        self.domain = node.context.get_domain_id()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pub = node.create_publisher(DiagnosticStatus, topics.INSTANCES, qos.DIAGNOSTICS, event_callbacks=qos.publisher_events())
        node.create_subscription(DiagnosticStatus, topics.INSTANCES, self._on_instance, qos.DIAGNOSTICS,
                                 event_callbacks=qos.subscription_events())
        self.hello = DiagnosticStatus(name=self.fqn, hardware_id=self.instance, message=f"pid {os.getpid()} on {socket.gethostname()}")
        self.timer = node.create_timer(PERIOD_S, self._check, clock=self.steady)

    def owned(self) -> list[str]:
        """The flight topics this node publishes."""
        return sorted({p.topic_name for p in self.node.publishers if p.topic_name in topics.FLIGHT_TOPICS})

    def _found(self, what: str) -> None:
        if self.reason is None:
            self.reason = (f"ROS_DOMAIN_ID {self.domain} holds a second graph: {what}; the flight stops "
                           "(one graph per domain: give each flight its own, e.g. --domain free)")
            self._found_ns = self.steady.now().nanoseconds

    def _on_instance(self, msg: DiagnosticStatus) -> None:
        if msg.name == self.fqn and msg.hardware_id != self.instance:
            self._found(f"another node {self.fqn} is running in it ({msg.message})")

    def _check(self) -> None:
        if self.reason is None:
            endpoints = {t: [_fqn(i) for i in self.node.get_publishers_info_by_topic(t)] for t in self.owned()}
            found = foreign_publishers(self.fqn, endpoints)
            if found:
                self._found(", ".join(f"{n} publishes {t}" for t, n in found) + f" (owned by {self.fqn})")
            self._check_listed()
        self.pub.publish(self.hello)
        if self.reason is not None and self.steady.now().nanoseconds - self._found_ns >= LINGER_S * 1e9:
            self.error = self.reason
            self.timer.cancel()


    def _check_listed(self) -> None:
        now = self.steady.now().nanoseconds
        same = sum(1 for name, ns in self.node.get_node_names_and_namespaces() if f"{ns.rstrip('/')}/{name}" == self.fqn)
        if same < 2:
            self._listed_twice_ns = None
        elif self._listed_twice_ns is None:
            self._listed_twice_ns = now
        elif now - self._listed_twice_ns >= GHOST_S * 1e9:
            self._found(f"another node {self.fqn} has been listed in it for {GHOST_S:g} s without announcing itself "
                        "(a graph of another heli-afsmc version, or another tool)")


def raise_if_foreign(node, ended: bool = False) -> None:
    """:class:`FatalNodeError` with the line of ``node``'s guard, once it found a second graph and
    its :data:`LINGER_S` is over; with ``ended`` (the flight's end) as soon as it found one. A
    flight that ends within that linger of the finding (an in-process lockstep flight of a few sim
    seconds takes under a wall second) heard the other graph's messages all the same, and its
    record is not to be trusted."""
    guard = getattr(node, "domain_guard", None)
    line = guard and (guard.error or (guard.reason if ended else None))
    if line:
        raise FatalNodeError(line)


def _fqn(info) -> str:
    ns = info.node_namespace.rstrip("/")
    return f"{ns}/{info.node_name}"
