"""heli_estimator_node: the EKF of :mod:`.ekf` between a sensor suite's messages and the controller.

It reads ``/heli/imu`` and the suite's aiding sensors (``/heli/mocap/pose``, ``/heli/gnss/odometry``,
``/heli/magnetic_field``, ``/heli/pressure``) and ``/clock``; :mod:`.fusion` says when a control
tick can be estimated, and the node publishes the estimate stamped ``t_k``: ``/heli/estimate/pose``,
``/heli/estimate/twist`` (what the controller reads) and ``/heli/odometry`` (``odom`` ->
``base_link``). A reading with a non-finite value, or one the chi-square gate refuses, changes
nothing: the filter counts it, and the counts go out on ``/diagnostics``.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from heli_common.params import NOMINAL
from heli_common.ros import messages, qos, topics
from heli_common.ros.diagnostics import InputGuard
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.msgdefs import message_class
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.ros.sensor_wire import IMU_KIND, SensorWire
from heli_common.validation import BadMessageError
from heli_estimator_node.config import ESTIMATOR_SPECS, NODE_NAME, estimator_setup
from heli_estimator_node.fusion import FusionTicks, Repeat


class HeliEstimatorNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, ESTIMATOR_SPECS, check=estimator_setup)
        suite, rates, state0 = estimator_setup(self.params)
        self.fusion = FusionTicks(suite, rates, NOMINAL.g, state0)
        self.wire = SensorWire(suite)
        self.period_ns = rates.control_period_ns
        self.pubs = [self.create_publisher(t, n, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events()) for t, n in (
            (PoseWithCovarianceStamped, topics.ESTIMATE_POSE), (TwistWithCovarianceStamped, topics.ESTIMATE_TWIST), (Odometry, topics.ODOMETRY))]
        self.last_messages: tuple[bytes, ...] = ()
        self.guard = InputGuard(self, stamp_ns=lambda: max(self.fusion.done, 0) * self.period_ns, refusals=self._refusals)
        self.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK, raw=True, event_callbacks=qos.subscription_events())
        for topic, (kind, decode) in self.wire.decoders.items():
            self.create_subscription(message_class(topics.SUITE_TYPES[topic]), topic, lambda d, t=topic, k=kind, f=decode: self._on_sensor(t, k, f, d),
                                     qos.FLIGHT_DATA, raw=True, event_callbacks=qos.subscription_events())
        messages.load_compiled()
        self.matches = MatchReporter(self, started=lambda: self.fusion.done >= 0)
        self.domain_guard = DomainGuard(self)

    def _refusals(self) -> dict[str, int]:
        return {f"filter: {k}": v for k, v in self.fusion.counters().items() if not k.endswith("_accepted")}

    def _on_clock(self, data: bytes) -> None:
        try:
            k, rem = divmod(messages.clock_ns(data), self.period_ns)
        except BadMessageError as exc:
            self.guard.refused(topics.CLOCK, exc)
            return
        if not rem:
            self._publish(self.fusion.clock(k))

    def _on_sensor(self, topic: str, kind: int, decode, data: bytes) -> None:
        try:
            ns, values = decode(data)
        except BadMessageError as exc:
            self.guard.refused(topic, exc)
            return
        step = self.wire.step_of(ns)
        self._publish(self.fusion.imu(step, values) if kind == IMU_KIND else self.fusion.reading(kind, step, values))

    def _publish(self, due) -> None:
        if due is Repeat.LAST:  # the plant repeated a step: answer it again
            for pub, data in zip(self.pubs, self.last_messages):
                pub.publish(data)
            return
        for e in due:
            ns, x = e.k * self.period_ns, e.state
            v_body, twist_body = e.body_twist()
            self.last_messages = (messages.pose_with_covariance(ns, x[0:3], e.quaternion, e.pose_covariance.ravel()),
                                  messages.twist_with_covariance(ns, x[3:6], x[9:12], e.twist_covariance.ravel()),
                                  messages.odometry(ns, x[0:3], e.quaternion, e.pose_covariance.ravel(), v_body, x[9:12], twist_body.ravel()))
            for pub, data in zip(self.pubs, self.last_messages):
                pub.publish(data)


def main(args=None) -> int:
    return spin_node(HeliEstimatorNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
