"""Dropped-input counters of a node, published on ``/diagnostics`` and warned about (throttled)."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from heli_common.ros import qos, topics
from heli_common.validation import BadMessageError


class ThrottledLog:
    """A node's log, at most once per ``period_s`` (steady clock) per key, decided before rclpy is
    called: every rclpy log call inspects its caller's frame, about 0.4 ms here even when its own
    throttle then drops the line (and 13-38 ms the first time), which a 500 Hz callback that
    warns on every tick (a clamped actuator) cannot afford."""

    def __init__(self, node: Node, period_s: float = 1.0) -> None:
        self.node, self.period_ns = node, int(period_s * 1e9)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_ns: dict[str, int] = {}

    def __call__(self, key: str, message: str, level: str = "warning") -> None:
        now = self.steady.now().nanoseconds
        last = self._last_ns.get(key)
        if last is not None and now - last < self.period_ns:
            return
        self._last_ns[key] = now
        log = self.node.get_logger()
        # rclpy ties a call site (file, line) to one severity: one call site per level.
        if level == "error":
            log.error(message)
        else:
            log.warning(message)


class InputGuard:
    """Counts refused messages per ``topic: field`` and other events; 1 Hz (wall) on /diagnostics."""

    def __init__(self, node: Node, period_s: float = 1.0, stamp_ns: Callable[[], int] | None = None,
                 extra: Callable[[], dict[str, Any]] | None = None, refusals: Callable[[], dict[str, int]] | None = None) -> None:
        """``stamp_ns``: the sim time to stamp with (default: the node's clock, sim time where it
        uses it); ``extra``: further figures published as a second status, ``<node>: timekeeping``;
        ``refusals``: inputs the node's core refused itself (the estimator's gate), counted with
        the dropped messages under their own names."""
        self.node = node
        self.refusals = refusals
        self.counts: Counter[str] = Counter()
        self.events: Counter[str] = Counter()
        self.stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self.extra = extra
        self.log = ThrottledLog(node)
        self.pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
        node.create_timer(period_s, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def refused(self, topic: str, exc: BadMessageError) -> None:
        key = f"{topic}: {exc.field}"
        self.counts[key] += 1
        self.log(key, f"dropped a message on {topic}: {exc} (dropped {self.counts[key]} so far)")

    def event(self, name: str, message: str | None = None, level: str = "warning") -> None:
        """Count a named event (clamp, failsafe, ...), logging ``message`` throttled."""
        self.events[name] += 1
        if message:
            self.log(f"event: {name}", message, level)

    def publish(self) -> None:
        status = DiagnosticStatus(name=f"{self.node.get_name()}: inputs", hardware_id="heli-afsmc")
        counts = self.counts | (self.refusals() if self.refusals is not None else {})
        bad = sum(counts.values())
        status.level = DiagnosticStatus.WARN if bad or self.events else DiagnosticStatus.OK
        status.message = f"{bad} input message(s) dropped" if bad else "all inputs good"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(counts.items())]
        status.values += [KeyValue(key=f"event: {k}", value=str(v)) for k, v in sorted(self.events.items())]
        statuses = [status]
        if self.extra is not None:
            figures = self.extra()
            statuses.append(DiagnosticStatus(name=f"{self.node.get_name()}: {topics.TIMEKEEPING}", hardware_id="heli-afsmc", level=DiagnosticStatus.OK,
                                             message="how the flight keeps time",
                                             values=[KeyValue(key=k, value=json.dumps(v)) for k, v in figures.items()]))
        arr = DiagnosticArray(status=statuses)
        ns = self.stamp_ns()
        arr.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        self.pub.publish(arr)
